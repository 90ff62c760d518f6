//! An actuator with lines (`moc_lines`, seed 000) in the real-time server: the engine steps
//! the line model as the plant and, in shadow mode, the lumped reference beside it; `soak`
//! runs it with a recording, and `replay --resimulate` reproduces it bit for bit.

mod common;

use std::path::Path;
use std::process::Command;

use common::{loosen_soak, soak_passes, PLANT};
use ehas_hil::config::HilConfig;
use ehas_hil::model::lines::{lumped_reference_params, LinesModel};
use ehas_hil::model::{InitialState, Plant, PlantInputs, ReferenceModel};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::wire::{CommandFrame, HYDRAULICS_MOC_LINES};

/// The line actuator on a coarser grid (50 us, 20 + 10 + 10 reaches) so that a debug build
/// keeps up with the 1 ms tick; the code paths are those of the default grid.
const COARSE: [&str; 4] = [
    "simulation.reference_dt_s=5e-5",
    "lines.supply.length_m=1.118",
    "lines.head.length_m=0.559",
    "lines.rod.length_m=0.559",
];

#[test]
fn shadow_mode_steps_the_lumped_reference_beside_the_line_model() {
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel-lines.toml"), &[]).expect("loads");
    let p = &cfg.actuators[0].params;
    let mut e = Engine::new(&cfg, PlantMode::Shadow);
    assert_eq!(
        e.description().actuators[0].hydraulics_kind,
        HYDRAULICS_MOC_LINES
    );
    let mut lines = LinesModel::new(p, p.lines.as_ref().expect("lines"));
    let lumped_p = lumped_reference_params(p);
    let mut lumped = ReferenceModel::new(&lumped_p);
    let init = InitialState::at(cfg.actuators[0].initial_position_m);
    lines.reset(&init, &PlantInputs::at_rest(p));
    lumped.reset(&init, &PlantInputs::at_rest(p));
    let mut s = CommandFrame::default();
    s.header.count = 1;
    let mut differs = false;
    for k in 0..60u64 {
        s.header.sequence = k + 1;
        s.entries[0].current_ma = if k >= 10 { 5.0 } else { 0.0 };
        let o = e.tick(Some(&s), false);
        let inputs = PlantInputs {
            current_ma: s.entries[0].current_ma,
            ..PlantInputs::at_rest(p)
        };
        let a = lines.step(&inputs, p.tick_s);
        let b = lumped.step(&inputs, p.tick_s);
        assert_eq!(
            o.actuators[0].truth, a,
            "tick {k}: the plant is the line model"
        );
        let sh = o.shadow.as_ref().expect("shadow").entries[0];
        assert_eq!(
            sh.reference_position_m.to_bits(),
            b.position_m.to_bits(),
            "tick {k}"
        );
        assert_eq!(
            sh.reference_p_head_pa.to_bits(),
            b.p_head_pa.to_bits(),
            "tick {k}"
        );
        assert_eq!(sh.simplified_position_m.to_bits(), a.position_m.to_bits());
        differs |= a.p_head_pa != b.p_head_pa;
    }
    assert!(
        differs,
        "the lines add something the lumped model does not show"
    );
}

#[test]
fn soak_with_lines_in_shadow_mode_replays_bit_for_bit() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-moc-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let rec = dir.join("soak.ehr");
    let prefix = format!(
        "ipc.service_prefix=\"test/moc-soak-{}\"",
        std::process::id()
    );
    let mut cmd = Command::new(PLANT);
    cmd.args([
        "soak",
        "-c",
        "hil-config/gt-fuel-lines.toml",
        "--model",
        "shadow",
    ])
    .args(["--duration", "3s", "--out"])
    .arg(&dir)
    .arg("--record")
    .arg(&rec)
    .args(["--set", &prefix]);
    for s in &COARSE {
        cmd.args(["--set", s]);
    }
    let (_, r) = soak_passes("moc", loosen_soak(&mut cmd), &dir);
    assert_eq!(r["pass"], true, "{r}");
    assert!(r["plant"]["ticks"].as_u64().unwrap_or(0) > 1000, "{r}");
    let resim = Command::new(PLANT)
        .args(["replay"])
        .arg(&rec)
        .arg("--resimulate")
        .output()
        .expect("replay runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&resim.stdout),
        String::from_utf8_lossy(&resim.stderr)
    );
    assert_eq!(resim.status.code(), Some(0), "{text}");
    assert!(text.contains("IDENTICAL"), "{text}");
    // a what-if on the lines: another wave speed changes what the plant does
    let whatif = Command::new(PLANT)
        .args(["replay"])
        .arg(&rec)
        .args(["--resimulate", "--set", "lines.head.diameter_m=8e-3"])
        .output()
        .expect("replay runs");
    let text = String::from_utf8_lossy(&whatif.stdout).to_string()
        + &String::from_utf8_lossy(&whatif.stderr);
    assert!(text.contains("what-if: first difference at tick"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// ABI 3 for the line kind: the feedback's first valve opening is the proportional stage's
/// effective current over its saturation current (signed, following the command), the second
/// is 0 (one valve), and the rod position is the piston's, also under an LVDT bias that moves
/// the published position; the lever input reaches the inputs and changes nothing.
#[test]
fn abi_3_feedback_of_the_line_kind_carries_its_opening_and_rod_position() {
    let sets: Vec<String> = COARSE.iter().map(|s| s.to_string()).collect();
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel-lines.toml"), &sets).expect("loads");
    let p = cfg.actuators[0].params.clone();
    let faults = ehas_hil::faults::FaultSchedule::from_toml_str(
        "<test>",
        "[[fault]]\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 0\nmagnitude = 0.001\n",
        cfg.tick_s(),
    )
    .expect("schedule");
    let mut e = Engine::with_faults(&cfg, PlantMode::Reference, &faults);
    let mut plain = Engine::new(&cfg, PlantMode::Reference);
    let mut s = CommandFrame::default();
    s.header.count = 1;
    let (mut max_open, mut min_open) = (0.0_f64, 0.0_f64);
    for k in 0..120u64 {
        s.header.sequence = k + 1;
        s.entries[0].current_ma = match k {
            0..=9 => 0.0,
            10..=59 => 5.0,
            _ => -5.0,
        };
        s.entries[0].lever_input_m = 0.003;
        let o = e.tick(Some(&s), false).clone();
        let a = &o.actuators[0];
        let f = &o.feedback.entries[0];
        let t = &a.truth;
        assert_eq!(a.inputs.lever_input_m, 0.003, "tick {k}");
        let lagged = t.lagged_current_ma;
        let db = p.valve_deadband_ma;
        let eff = if lagged > db {
            lagged - db
        } else if lagged < -db {
            lagged + db
        } else {
            0.0
        };
        let expected = eff.clamp(-p.valve_i_max_ma, p.valve_i_max_ma) / p.valve_i_max_ma;
        assert!(
            (f.valve_opening_1 - expected).abs() <= 1e-12,
            "tick {k}: {} vs {expected}",
            f.valve_opening_1
        );
        assert!(f.valve_opening_1.abs() <= 1.0, "tick {k}");
        assert_eq!(f.valve_opening_2, 0.0, "tick {k}: one valve");
        assert_eq!(
            f.rod_position_m.to_bits(),
            t.position_m.to_bits(),
            "tick {k}"
        );
        assert_eq!(
            f.position_m,
            t.position_m + 0.001,
            "tick {k}: the LVDT bias"
        );
        max_open = max_open.max(f.valve_opening_1);
        min_open = min_open.min(f.valve_opening_1);
        // the lever input is not read by this kind: the plant is the one without it
        s.entries[0].lever_input_m = 0.0;
        let q = plain.tick(Some(&s), false);
        assert_eq!(q.actuators[0].truth, *t, "tick {k}");
    }
    assert!(max_open > 0.3, "+5 mA opens the valve: {max_open}");
    assert!(min_open < -0.3, "-5 mA opens it the other way: {min_open}");
}
