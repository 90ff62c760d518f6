//! The on/off valve actuator (seed 003) in the real-time server: next to a gt-fuel actuator
//! in one plant (`hil-config/rigs/fuel-and-onoff.toml`), its commands validated per actuator,
//! one form in every plant mode, in a soak with a recording, and replayed bit for bit.

mod common;

use std::path::Path;
use std::process::Command;

use common::{loosen_soak, soak_passes, PLANT};
use ehas_hil::config::HilConfig;
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Plant, PlantInputs, PwmCommand};
use ehas_hil::rt::engine::{Engine, PlantMode, Received, Rejection};
use ehas_hil::wire::{self, CommandFrame};

const RIG: &str = "hil-config/rigs/fuel-and-onoff.toml";

fn rig() -> HilConfig {
    HilConfig::load(Path::new(RIG), &[]).expect("rig loads")
}

fn frame(f: impl Fn(&mut CommandFrame)) -> CommandFrame {
    let mut c = CommandFrame::default();
    c.header.count = 2;
    f(&mut c);
    c
}

fn pwm(c: &mut CommandFrame, duty: f64, hz: f64, dir: i32) {
    let e = &mut c.entries[1];
    e.flags = wire::CMD_PWM;
    (e.pwm_duty, e.pwm_hz, e.pwm_direction) = (duty, hz, dir);
}

#[test]
fn the_onoff_actuator_has_one_form_in_every_mode() {
    let cfg = rig();
    for mode in [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ] {
        let e = Engine::new(&cfg, mode);
        let d = e.description();
        assert_eq!(d.actuators[1].valve_kind, wire::VALVE_ON_OFF_PAIR);
        assert_eq!(d.actuators[1].hydraulics_kind, wire::HYDRAULICS_ONE_CHAMBER);
        assert_eq!(
            d.actuators[1].mechanics_kind,
            wire::MECHANICS_KARNOPP_PISTON
        );
        assert_eq!(d.actuators[1].mode, wire::MODE_REFERENCE, "{mode:?}");
        assert_eq!(d.actuators[0].valve_kind, wire::VALVE_PROPORTIONAL);
    }
    // an explicit simplified or shadow mode of its own is refused, in one line
    let text = std::fs::read_to_string(RIG).expect("rig");
    let text = text.replace(
        "parameters = \"../onoff-pwm.toml\"",
        "parameters = \"../onoff-pwm.toml\"\nmode = \"shadow\"",
    );
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("onoff-shadow-{}.toml", std::process::id()));
    let here = std::env::current_dir().expect("cwd").join("hil-config/");
    std::fs::write(&path, text.replace("../", &here.display().to_string())).expect("write");
    let err = HilConfig::load(&path, &[])
        .expect_err("refused")
        .to_string();
    let _ = std::fs::remove_file(&path);
    assert!(
        err.contains("actuator[1].mode") && err.contains("one form"),
        "{err}"
    );
    assert!(!err.contains('\n'));
}

#[test]
fn invalid_onoff_commands_are_rejected_for_that_actuator_only() {
    let cfg = rig();
    let mut e = Engine::new(&cfg, PlantMode::Simplified);
    let cases: Vec<(CommandFrame, Rejection)> = vec![
        (frame(|c| pwm(c, 1.2, 33.0, 1)), Rejection::ValveCommand),
        (frame(|c| pwm(c, -0.1, 33.0, 1)), Rejection::ValveCommand),
        (frame(|c| pwm(c, 0.5, 500.0, 1)), Rejection::ValveCommand), // 2 ms < 4 ms
        (frame(|c| pwm(c, 0.5, 33.0, 7)), Rejection::ValveCommand),
        (frame(|c| pwm(c, f64::NAN, 33.0, 1)), Rejection::NotFinite),
        // ABI 3's phase: a fraction of a period in [0, 1)
        (
            frame(|c| {
                pwm(c, 0.5, 33.0, 1);
                c.entries[1].pwm_phase = 1.0;
            }),
            Rejection::ValveCommand,
        ),
        (
            frame(|c| {
                pwm(c, 0.5, 33.0, 1);
                c.entries[1].pwm_phase = -0.25;
            }),
            Rejection::ValveCommand,
        ),
        (
            frame(|c| {
                pwm(c, 0.5, 33.0, 1);
                c.entries[1].pwm_phase = f64::INFINITY;
            }),
            Rejection::NotFinite,
        ),
        (
            frame(|c| {
                c.entries[1].flags = wire::CMD_VALVE_BITS;
                c.entries[1].valve_bits = 4;
            }),
            Rejection::ValveCommand,
        ),
        (
            frame(|c| {
                pwm(c, 0.5, 33.0, 1);
                c.entries[1].flags |= wire::CMD_VALVE_BITS;
            }),
            Rejection::ValveCommand,
        ),
        (
            frame(|c| {
                c.entries[0].flags = wire::CMD_PWM;
                c.entries[0].pwm_hz = 33.0;
            }),
            Rejection::ValveKind,
        ),
    ];
    for (i, (c, why)) in cases.iter().enumerate() {
        let out = e.tick(Some(c), false);
        assert_eq!(out.received, Received::Rejected(*why), "case {i}");
        let bad = usize::from(c.entries[0].flags == 0);
        assert!(
            matches!(out.actuators[bad].received, Received::Rejected(_)),
            "case {i}"
        );
        assert_eq!(
            out.actuators[1 - bad].received,
            Received::Applied,
            "case {i}: the other"
        );
    }
    assert_eq!(e.actuator_counters(1).commands_rejected, 10);
    assert_eq!(e.actuator_counters(0).commands_rejected, 1);
    // with float forbidden, both valves on is refused
    let cfg = HilConfig::load(
        Path::new(RIG),
        &["actuator.onoff.valve.allow_float=false".into()],
    )
    .expect("rig");
    let mut e = Engine::new(&cfg, PlantMode::Simplified);
    let out = e.tick(Some(&frame(|c| pwm(c, 0.5, 33.0, wire::PWM_FLOAT))), false);
    assert_eq!(
        out.actuators[1].received,
        Received::Rejected(Rejection::ValveCommand)
    );
    let out = e.tick(Some(&frame(|c| pwm(c, 0.5, 33.0, 1))), false);
    assert_eq!(out.actuators[1].received, Received::Applied);
}

#[test]
fn in_the_engine_the_onoff_actuator_is_its_model_with_the_commands_mapped() {
    let cfg = rig();
    let mut e = Engine::new(&cfg, PlantMode::Shadow);
    let p = &cfg.actuators[1].params;
    let mut m = AnyPlant::new(ModelKind::Simplified, p);
    m.reset(
        &InitialState::at(cfg.actuators[1].initial_position_m),
        &PlantInputs::at_rest(p),
    );
    // the PWM phase of ABI 3: a quarter period, then 0.6 of one (a new grid at a boundary)
    let phase = |k: u64| if k < 150 { 0.25 } else { 0.6 };
    let mut seen = [false; 2];
    for k in 0..600u64 {
        let (duty, bits) = ((k % 97) as f64 / 97.0, (k / 50 % 3) as u32);
        let c = frame(|c| {
            if k < 300 {
                pwm(c, duty, 41.0, if k < 150 { 1 } else { -1 });
                c.entries[1].pwm_phase = phase(k);
            } else {
                c.entries[1].flags = wire::CMD_VALVE_BITS;
                c.entries[1].valve_bits = bits;
            }
        });
        let out = e.tick(Some(&c), false);
        let inputs = PlantInputs {
            valve_bits: if k < 300 { 0 } else { bits },
            pwm: (k < 300).then_some(PwmCommand {
                duty,
                hz: 41.0,
                direction: if k < 150 { 1 } else { -1 },
                phase: phase(k),
            }),
            ..PlantInputs::at_rest(p)
        };
        assert_eq!(out.actuators[1].inputs, inputs, "tick {k}");
        let o = m.step(&inputs, cfg.tick_s());
        assert_eq!(out.actuators[1].truth, o, "tick {k}");
        let f = &out.feedback.entries[1];
        assert_eq!(f.position_m.to_bits(), o.position_m.to_bits());
        // ABI 3's feedback: the poppet openings (Kvout) and the rod position, the model's
        assert_eq!(f.valve_opening_1.to_bits(), o.valve_opening_1.to_bits());
        assert_eq!(f.valve_opening_2.to_bits(), o.valve_opening_2.to_bits());
        assert_eq!(f.rod_position_m.to_bits(), o.position_m.to_bits());
        assert!((0.0..=1.0).contains(&f.valve_opening_1), "tick {k}");
        assert!((0.0..=1.0).contains(&f.valve_opening_2), "tick {k}");
        seen[0] |= f.valve_opening_1 > 0.5;
        seen[1] |= f.valve_opening_2 > 0.5;
    }
    assert!(seen[0] && seen[1], "both poppets opened: {seen:?}");
    assert!(
        e.outcome().actuators[1].truth.position_m != 0.075,
        "it moved"
    );
}

#[test]
fn it_soaks_beside_gt_fuel_and_replays_bit_for_bit() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-onoff-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let rec = dir.join("rec.ehr");
    let mut cmd = Command::new(PLANT);
    cmd.args(["soak", "-c", RIG, "--duration", "3s", "--out"])
        .arg(&dir)
        .arg("--record")
        .arg(&rec)
        .args([
            "--actuator-scenario",
            "onoff=hil-config/scenarios/onoff/steps.toml",
        ])
        .args([
            "--set",
            &format!(
                "ipc.service_prefix=\"test/onoff-soak-{}\"",
                std::process::id()
            ),
        ]);
    let (_, r) = soak_passes("onoff", loosen_soak(&mut cmd), &dir);
    let onoff = r["controller"]["actuators"]
        .as_array()
        .and_then(|a| a.iter().find(|x| x["name"] == "onoff"))
        .expect("onoff tracked")
        .clone();
    // a piston that did not follow the 75 -> 77 mm steps would be about 2 mm off all along
    let rms = onoff["tracking_rms_m"].as_f64().unwrap_or(1.0);
    assert!(rms < 1.5e-3, "onoff tracking RMS {rms} m: {onoff}");
    assert_eq!(r["plant"]["commands_rejected"].as_u64(), Some(0), "{r}");
    let out = Command::new(PLANT)
        .arg("replay")
        .arg(&rec)
        .arg("--resimulate")
        .output()
        .expect("replay runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("IDENTICAL") && text.contains("actuator onoff: identical"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_scheduled_valve_fault_is_live_and_in_the_feedback() {
    use ehas_hil::faults::{FaultSchedule, FAULT_VALVE_1_STUCK_CLOSED};
    let cfg = rig();
    let s = FaultSchedule::from_toml_str(
        "f",
        "[[fault]]\nactuator = \"onoff\"\nkind = \"valve_1_stuck_closed\"\nat_tick = 100\nmagnitude = 1\n",
        cfg.tick_s(),
    )
    .expect("schedule");
    let mut e = Engine::with_faults(&cfg, PlantMode::Simplified, &s);
    let c = frame(|c| {
        c.entries[1].flags = wire::CMD_VALVE_BITS;
        c.entries[1].valve_bits = 1;
    });
    let mut x_at_100 = 0.0;
    for k in 0..300 {
        let out = e.tick(Some(&c), false);
        let fb = out.feedback.entries[1];
        assert_eq!(
            fb.fault_mask & FAULT_VALVE_1_STUCK_CLOSED != 0,
            k >= 100,
            "tick {k}"
        );
        assert_eq!(
            out.feedback.entries[0].fault_mask, 0,
            "the other actuator is healthy"
        );
        if k == 100 {
            x_at_100 = out.actuators[1].truth.position_m;
        }
        // the feedback's poppet opening: fully open (held bit, past the 6 ms opening), then
        // shut by the fault at once
        if (10..100).contains(&k) {
            assert_eq!(fb.valve_opening_1, 1.0, "tick {k}");
        } else if k >= 100 {
            assert_eq!(fb.valve_opening_1, 0.0, "tick {k}");
        }
        assert_eq!(fb.valve_opening_2, 0.0, "tick {k}");
    }
    let x = e.outcome().actuators[1].truth.position_m;
    assert!(x_at_100 > 0.075, "it extended before the fault");
    // valve 1 closed from tick 100: the piston stops within the closing ramp and swing
    assert!(x - x_at_100 < 2e-4 && e.outcome().actuators[1].truth.velocity_m_s == 0.0);
}
