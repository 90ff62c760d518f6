//! The flapper-nozzle servovalve (seed 004) in the real-time engine: a gt-fuel actuator with
//! it (use A) and thesis mode run in every plant mode; shadow mode's reference is the same
//! parameter set's reference form, bit for bit; a run is deterministic with the EHSV wear
//! faults scheduled; the rig puts it beside a current-lag actuator; the ABI 3 feedback carries
//! the valve's spool and flapper openings and the rod position in both uses.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::{FaultSchedule, FAULT_HYSTERESIS_GROWTH, FAULT_PILOT_CONTAMINATION};
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Plant, PlantInputs};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::wire::{self, CommandFrame};

fn load(file: &str) -> HilConfig {
    HilConfig::load(Path::new(file), &[]).expect("loads")
}

/// A P controller on the LVDT reading towards a square wave of +-`amp_m` about `x0`.
fn command(k: u64, x_read: f64, x0: f64, amp_m: f64) -> CommandFrame {
    let reference = x0
        + if (k / 300).is_multiple_of(2) {
            amp_m
        } else {
            -amp_m
        };
    let mut c = CommandFrame::default();
    c.header.count = 1;
    c.header.sequence = k + 1;
    c.entries[0].current_ma = (2000.0 * (reference - x_read)).clamp(-12.0, 12.0);
    c
}

/// Runs `ticks` of closed loop; the feedback entries and the applied inputs.
fn run(
    cfg: &HilConfig,
    mode: PlantMode,
    faults: &FaultSchedule,
    ticks: u64,
    amp_m: f64,
) -> (
    Vec<wire::FeedbackEntry>,
    Vec<PlantInputs>,
    Vec<wire::ShadowEntry>,
) {
    let mut e = Engine::with_faults(cfg, mode, faults);
    let x0 = cfg.actuators[0].initial_position_m;
    let mut x = x0;
    let (mut fb, mut inputs, mut sh) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..ticks {
        let c = command(k, x, x0, amp_m);
        let out = e.tick(Some(&c), false);
        let f = out.feedback.entries[0];
        x = f.position_m;
        fb.push(f);
        inputs.push(out.actuators[0].inputs);
        if let Some(s) = &out.shadow {
            sh.push(s.entries[0]);
        }
    }
    assert!(e.model_invalid().is_none(), "{:?}", e.model_invalid());
    (fb, inputs, sh)
}

/// hil-config/faults/ehsv-wear.toml's kinds, sooner.
const WEAR: &str = r#"
seed = 4
[[fault]]
kind = "pilot_contamination"
at_s = 1.0
ramp_s = 1.0
magnitude = 0.9
[[fault]]
kind = "hysteresis_growth"
at_s = 2.5
magnitude = 0.15
[[fault]]
kind = "null_bias_drift"
at_s = 3.0
magnitude = 0.2
[[fault]]
kind = "torque_motor_noise"
at_s = 3.5
magnitude = 0.1
"#;

#[test]
fn both_uses_run_in_every_mode_and_the_shadow_is_the_reference_form() {
    let wear = FaultSchedule::from_toml_str("wear.toml", WEAR, 1e-3).expect("schedule");
    for (file, amp) in [
        ("hil-config/gt-fuel-ehsv.toml", 0.003),
        ("hil-config/ehsv-thesis.toml", 0.005),
    ] {
        let cfg = load(file);
        let p = &cfg.actuators[0].params;
        let e = Engine::new(&cfg, PlantMode::Shadow);
        assert_eq!(
            e.description().actuators[0].valve_kind,
            wire::VALVE_FLAPPER_NOZZLE,
            "{file}"
        );
        let (fb, inputs, sh) = run(&cfg, PlantMode::Shadow, &wear, 4000, amp);
        assert_eq!(sh.len(), fb.len());
        // the shadow is the reference form, stepped with the same inputs
        let mut r = AnyPlant::new(ModelKind::Reference, p);
        r.reset(
            &InitialState::at(cfg.actuators[0].initial_position_m),
            &PlantInputs::at_rest(p),
        );
        let mut worst = 0.0f64;
        for (k, (i, s)) in inputs.iter().zip(&sh).enumerate() {
            let mut inj = ehas_hil::faults::FaultInjector::new(&wear, 1e-3);
            r.set_faults(&inj.plant_faults(k as u64));
            let o = r.step(i, p.tick_s);
            assert_eq!(
                o.position_m.to_bits(),
                s.reference_position_m.to_bits(),
                "{file} tick {k}"
            );
            worst = worst.max((s.simplified_position_m - s.reference_position_m).abs());
        }
        // the loop follows the square wave in both forms, and they agree to a fraction of it
        let x0 = cfg.actuators[0].initial_position_m;
        assert!(
            (fb[290].position_m - (x0 + amp)).abs() < 0.1 * amp,
            "{file}: {}",
            fb[290].position_m
        );
        assert!(worst < 0.1 * amp, "{file}: simplified vs reference {worst}");
        // the wear faults are flagged while they act
        assert_ne!(fb[1500].fault_mask & FAULT_PILOT_CONTAMINATION, 0, "{file}");
        assert_ne!(fb[3900].fault_mask & FAULT_HYSTERESIS_GROWTH, 0, "{file}");
        assert_eq!(fb[900].fault_mask, 0, "{file}");
        // deterministic: the same run, the same bits
        for mode in [PlantMode::Simplified, PlantMode::Reference] {
            let (a, _, _) = run(&cfg, mode, &wear, 3000, amp);
            let (b, _, _) = run(&cfg, mode, &wear, 3000, amp);
            assert!(a.iter().zip(&b).all(|(x, y)| x == y), "{file} {mode:?}");
        }
    }
}

#[test]
fn the_rig_holds_a_current_lag_and_a_flapper_nozzle_actuator() {
    let cfg = load("hil-config/rigs/fuel-and-ehsv.toml");
    let e = Engine::new(&cfg, PlantMode::Shadow);
    let d = e.description();
    assert_eq!(d.count, 2);
    assert_eq!(d.actuators[0].valve_kind, wire::VALVE_PROPORTIONAL);
    assert_eq!(d.actuators[1].valve_kind, wire::VALVE_FLAPPER_NOZZLE);
    let mut e = Engine::new(&cfg, PlantMode::Simplified);
    let mut c = CommandFrame::default();
    c.header.count = 2;
    let mut last = e.tick(Some(&c), false).clone();
    c.entries[0].current_ma = 5.0;
    c.entries[1].current_ma = 5.0;
    for k in 1..100 {
        c.header.sequence = k + 1;
        last = e.tick(Some(&c), false).clone();
    }
    let (lag, ehsv) = (last.actuators[0].truth, last.actuators[1].truth);
    // spec E8: the EHSV has no dead band and loses only hys and its friction offset
    assert!(
        ehsv.velocity_m_s > lag.velocity_m_s,
        "{} vs {}",
        ehsv.velocity_m_s,
        lag.velocity_m_s
    );
    assert!(
        (ehsv.valve_opening_1 - (5.0 - 0.05 - 0.0277) / 12.0).abs() < 1e-3,
        "{}",
        ehsv.valve_opening_1
    );
    // the flapper holds the spool's sliding friction: XF = FD_sv/(ASV GPF), over XFM
    let xf = 0.10 / (1.35e-5 * 1.05e11) / 6.0e-5;
    assert!(
        (ehsv.valve_opening_2 - xf).abs() < 0.02 * xf,
        "flapper {} vs {xf}",
        ehsv.valve_opening_2
    );
    // ABI 3: the feedback entry carries these openings and the rod position
    let fb = last.feedback.entries[1];
    assert_eq!(fb.valve_opening_1.to_bits(), ehsv.valve_opening_1.to_bits());
    assert_eq!(fb.valve_opening_2.to_bits(), ehsv.valve_opening_2.to_bits());
    assert_eq!(fb.rod_position_m.to_bits(), ehsv.position_m.to_bits());
    // and the current-lag actuator's first opening is its own (effective current over 12 mA)
    let fl = last.feedback.entries[0];
    assert!(
        (fl.valve_opening_1 - (5.0 - 0.1) / 12.0).abs() < 1e-3,
        "{}",
        fl.valve_opening_1
    );
    assert_eq!(fl.valve_opening_2, 0.0);
}

#[test]
fn thesis_mode_feedback_carries_the_spool_and_flapper_openings_and_the_rod() {
    let cfg = load("hil-config/ehsv-thesis.toml");
    for mode in [PlantMode::Simplified, PlantMode::Reference] {
        let mut e = Engine::new(&cfg, mode);
        let mut c = CommandFrame::default();
        c.header.count = 1;
        c.entries[0].current_ma = 5.0;
        let mut last = e.tick(Some(&c), false).clone();
        for k in 1..50 {
            c.header.sequence = k + 1;
            last = e.tick(Some(&c), false).clone();
        }
        let (t, fb) = (last.actuators[0].truth, last.feedback.entries[0]);
        assert!(
            t.velocity_m_s > 0.1,
            "{mode:?}: the jack extends, {}",
            t.velocity_m_s
        );
        assert_eq!(
            fb.valve_opening_1.to_bits(),
            t.valve_opening_1.to_bits(),
            "{mode:?}"
        );
        assert_eq!(
            fb.valve_opening_2.to_bits(),
            t.valve_opening_2.to_bits(),
            "{mode:?}"
        );
        assert_eq!(
            fb.rod_position_m.to_bits(),
            t.position_m.to_bits(),
            "{mode:?}"
        );
        // settled spool (GM/KW)(i - sliding offset 0.0084 mA) over XSM = 0.3 mm: the play
        // starts at the first input (spec 2.1), 5 mA here, so it takes no hys off
        let xs = 0.025e-3 * (5.0 - 0.0084) / 3.0e-4;
        assert!(
            (fb.valve_opening_1 - xs).abs() < 1e-3,
            "{mode:?}: spool opening {} vs {xs}",
            fb.valve_opening_1
        );
        // the flapper holds the sliding friction, a small fraction of its gap
        assert!(
            fb.valve_opening_2 > 0.0 && fb.valve_opening_2 < 0.05,
            "{mode:?}: {}",
            fb.valve_opening_2
        );
    }
}
