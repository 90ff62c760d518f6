//! The rudder servo of seed 001 driven through the engine, as an external controller drives
//! it (ABI 3): the command entry's `lever_input_m` moves the input lever, the levers close the
//! loop inside the plant, and the feedback entry carries the surface (`position_m`), the rod
//! stroke (`rod_position_m`), both chamber pressures and the spool opening
//! (`valve_opening_1`). Both forms and shadow mode, in the fuel-and-rudder rig next to the
//! gt-fuel actuator (which it does not disturb).

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::rt::engine::{Engine, PlantMode, Received};
use ehas_hil::wire::{self, CommandFrame, FeedbackEntry};

const RIG: &str = "hil-config/rigs/fuel-and-rudder.toml";
const GT_FUEL: &str = "hil-config/gt-fuel.toml";
/// The surface command: 10 mm from neutral (spec R2's step).
const STEP_M: f64 = 0.010;

fn load(path: &str) -> HilConfig {
    HilConfig::load(Path::new(path), &[]).expect("loads")
}

/// The rudder's index in the rig, its stroke and the lever input for `STEP_M`.
fn rudder(cfg: &HilConfig) -> (usize, f64, f64) {
    let (i, a) = cfg.actuator("rudder").expect("the rig has a rudder");
    let ru = a.params.rudder.expect("a [rudder] section");
    let neutral = 0.5 * a.params.stroke_m;
    let xi = ru
        .lever_for_position_m(&a.params, neutral + STEP_M)
        .expect("lever mode");
    (i, a.params.stroke_m, xi)
}

/// Sample `seq`: fmv at `fmv_ma`, the rudder's lever at `xi` with `rudder_ma` on its
/// (ignored) current.
fn sample(seq: u64, fmv_ma: f64, xi: f64, rudder_ma: f64) -> CommandFrame {
    let mut c = CommandFrame::default();
    c.header.count = 2;
    c.header.sequence = seq;
    c.header.send_time_ns = seq;
    c.entries[0].current_ma = fmv_ma;
    c.entries[1].current_ma = rudder_ma;
    c.entries[1].lever_input_m = xi;
    c
}

/// `ticks` ticks of the rig with the lever at `xi`; every tick's rudder feedback.
fn run(mode: PlantMode, ticks: u64, xi: f64, rudder_ma: f64) -> (Vec<FeedbackEntry>, Engine) {
    let cfg = load(RIG);
    let mut e = Engine::new(&cfg, mode);
    let mut fb = Vec::new();
    for k in 1..=ticks {
        let out = e.tick(Some(&sample(k, 2.0, xi, rudder_ma)), false);
        assert_eq!(out.received, Received::Applied, "tick {k}");
        let a = &out.actuators[1];
        assert_eq!(
            a.inputs.lever_input_m, xi,
            "tick {k}: the lever reaches the plant"
        );
        let f = out.feedback.entries[1];
        // the feedback is the model's: surface, rod, pressures, spool
        assert_eq!(f.position_m.to_bits(), a.truth.position_m.to_bits());
        assert_eq!(f.rod_position_m.to_bits(), a.truth.rod_position_m.to_bits());
        assert_eq!(f.p_head_pa.to_bits(), a.truth.p_head_pa.to_bits());
        assert_eq!(f.p_rod_pa.to_bits(), a.truth.p_rod_pa.to_bits());
        assert_eq!(
            f.valve_opening_1.to_bits(),
            a.truth.valve_opening_1.to_bits()
        );
        assert_eq!(f.status & wire::FB_MODEL_INVALID, 0, "tick {k}");
        fb.push(f);
    }
    (fb, e)
}

#[test]
fn the_lever_input_moves_the_surface_to_its_static_gain_in_both_forms() {
    let cfg = load(RIG);
    let (i, stroke, xi) = rudder(&cfg);
    assert_eq!(i, 1);
    // the static gain ki/kf = 0.10381 (spec 2.1): 10 mm of surface is 0.0963 m of lever
    assert!((xi - 0.0963).abs() < 1e-4, "{xi}");
    let target = 0.5 * stroke + STEP_M;
    for mode in [PlantMode::Simplified, PlantMode::Reference] {
        let (fb, e) = run(mode, 400, xi, 0.0);
        let d = e.description().actuators[1];
        let (hyd, mech) = match mode {
            PlantMode::Reference => (wire::HYDRAULICS_LT_STIFF, wire::MECHANICS_LINKAGE),
            _ => (wire::HYDRAULICS_LT_ALGEBRAIC, wire::MECHANICS_LINKAGE),
        };
        assert_eq!(
            (d.hydraulics_kind, d.mechanics_kind),
            (hyd, mech),
            "{mode:?}"
        );
        // the spool saturates (opens fully), the rod moves, the spool closes again
        let sat = fb.iter().position(|f| f.valve_opening_1 == 1.0);
        assert!(
            sat.is_some_and(|k| k < 5),
            "{mode:?}: spool saturates at once"
        );
        // while the spool is open, chamber 1 drives the extension against the surface's
        // ground damper: on average over the stroke (the reference form's 38 Hz ringing
        // swings the load pressure both ways about that mean)
        let moving = &fb[10..80];
        let pl = moving.iter().map(|f| f.p_head_pa - f.p_rod_pa).sum::<f64>() / 70.0;
        let v = moving.iter().map(|f| f.velocity_m_s).sum::<f64>() / 70.0;
        assert!(pl > 1e5 && v > 0.05, "{mode:?}: mean PL {pl} Pa, v {v} m/s");
        let last = fb.last().copied().expect("ticks");
        assert!(last.valve_opening_1.abs() < 0.01, "{mode:?}: {last:?}");
        assert!(
            (last.position_m - target).abs() < 2e-5,
            "{mode:?}: surface {} against {target}",
            last.position_m
        );
        assert!(
            (last.rod_position_m - target).abs() < 2e-5,
            "{mode:?}: rod {} against {target}",
            last.rod_position_m
        );
        // surface and rod differ while moving in the reference form (the structure's
        // compliance), never in the rigid simplified form without compliance
        let apart = fb
            .iter()
            .map(|f| (f.position_m - f.rod_position_m).abs())
            .fold(0.0, f64::max);
        match mode {
            PlantMode::Reference => assert!(apart > 1e-6, "{apart}"),
            _ => assert_eq!(apart, 0.0),
        }
        // back to neutral: the lever at 0 returns the surface
        let mut e = e;
        let mut f = FeedbackEntry::default();
        for k in 401..=800 {
            f = e
                .tick(Some(&sample(k, 2.0, 0.0, 0.0)), false)
                .feedback
                .entries[1];
        }
        assert!(
            (f.position_m - 0.5 * stroke).abs() < 2e-5 && f.valve_opening_1.abs() < 0.01,
            "{mode:?}: {f:?}"
        );
    }
}

#[test]
fn the_rudder_ignores_the_current_and_leaves_its_neighbour_alone() {
    let cfg = load(RIG);
    let (_, _, xi) = rudder(&cfg);
    for mode in [PlantMode::Simplified, PlantMode::Reference] {
        // a current on the rudder's entry changes nothing: its loop is the levers'
        let (a, _) = run(mode, 200, xi, 0.0);
        let (b, _) = run(mode, 200, xi, 7.0);
        assert!(a.iter().zip(&b).all(|(x, y)| {
            x.position_m.to_bits() == y.position_m.to_bits()
                && x.rod_position_m.to_bits() == y.rod_position_m.to_bits()
                && x.p_head_pa.to_bits() == y.p_head_pa.to_bits()
        }));
        // the fmv next to the moving rudder is the fmv alone, bit for bit
        let mut rig = Engine::new(&cfg, mode);
        let mut alone = Engine::new(&load(GT_FUEL), mode);
        for k in 1..=200 {
            let r = rig
                .tick(Some(&sample(k, 2.0, xi, 0.0)), false)
                .feedback
                .entries[0];
            let mut c = sample(k, 2.0, 0.0, 0.0);
            c.header.count = 1;
            c.entries[1] = Default::default();
            let s = alone.tick(Some(&c), false).feedback.entries[0];
            assert_eq!(r.position_m.to_bits(), s.position_m.to_bits(), "tick {k}");
            assert_eq!(r.p_head_pa.to_bits(), s.p_head_pa.to_bits(), "tick {k}");
        }
    }
}

#[test]
fn shadow_mode_runs_the_rudders_own_reference_form_beside_the_simplified() {
    let cfg = load(RIG);
    let (_, stroke, xi) = rudder(&cfg);
    let mut e = Engine::new(&cfg, PlantMode::Shadow);
    assert!(e.has_shadow());
    let mut worst: f64 = 0.0;
    let mut last = None;
    for k in 1..=400 {
        let out = e.tick(Some(&sample(k, 2.0, xi, 0.0)), false);
        let sh = out.shadow.expect("a shadow frame each tick");
        assert_ne!(sh.shadow_mask & 0b10, 0, "the rudder is shadowed");
        let s = sh.entries[1];
        assert_eq!(
            s.simplified_position_m.to_bits(),
            out.feedback.entries[1].position_m.to_bits(),
            "the simplified form is the plant"
        );
        assert_eq!(
            s.position_diff_m,
            s.simplified_position_m - s.reference_position_m
        );
        worst = worst.max(s.position_diff_m.abs());
        last = Some(s);
    }
    let s = last.expect("ticks");
    // spec R4: the simplified rod against the reference surface is off by 4.3 % of the step
    // at most (the 38 Hz structural ringing the simplified form does not have)
    assert!(worst > 0.0 && worst < 0.06 * STEP_M, "{worst}");
    let target = 0.5 * stroke + STEP_M;
    assert!((s.reference_position_m - target).abs() < 2e-5, "{s:?}");
    assert!((s.simplified_position_m - target).abs() < 2e-5, "{s:?}");
}

#[test]
fn the_rudder_run_is_deterministic_bit_for_bit() {
    let cfg = load(RIG);
    let (_, _, xi) = rudder(&cfg);
    for mode in [PlantMode::Simplified, PlantMode::Reference] {
        let (a, _) = run(mode, 300, xi, 0.0);
        let (b, _) = run(mode, 300, xi, 0.0);
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(format!("{x:?}"), format!("{y:?}"), "{mode:?} tick {k}");
        }
    }
}

/// A stale command with the watchdog's `null` or `fail_safe` puts the rudder's input lever at
/// neutral (its current is ignored, so acting on the current alone would hold the surface
/// where the last lever put it): the surface centres. `hold` keeps the last lever. The fmv
/// beside it gets the action on its current as before.
#[test]
fn a_stale_lever_command_centres_the_surface_unless_the_watchdog_holds() {
    for (action, extra, centres, fmv_ma) in [
        ("\"hold\"", None, false, 2.0),
        ("\"null\"", None, true, 0.0),
        (
            "\"fail_safe\"",
            Some("watchdog.fail_safe_current_ma=-3.5"),
            true,
            -3.5,
        ),
    ] {
        let a = format!("watchdog.action={action}");
        let mut sets = vec!["watchdog.timeout_s=0.01".to_string(), a];
        sets.extend(extra.map(String::from));
        let cfg = HilConfig::load(Path::new(RIG), &sets).expect("loads");
        let (_, stroke, xi) = rudder(&cfg);
        let neutral = 0.5 * stroke;
        let mut e = Engine::new(&cfg, PlantMode::Simplified);
        for k in 1..=400 {
            let out = e.tick(Some(&sample(k, 2.0, xi, 0.0)), false);
            assert_eq!(out.received, Received::Applied, "tick {k}");
        }
        let held = e.outcome().feedback.entries[1].position_m;
        assert!((held - (neutral + STEP_M)).abs() < 2e-5, "{action}: {held}");
        // the controller goes quiet: 10 ticks to the trip, then 390 stale ticks
        let mut last = None;
        for k in 1..=400 {
            let out = e.tick(None, false);
            let stale = out.feedback.entries[1].status & wire::FB_STALE_COMMAND != 0;
            assert_eq!(stale, k >= 10, "{action}: tick {k} of silence");
            let lever = out.actuators[1].inputs.lever_input_m;
            let expect = if stale && centres { 0.0 } else { xi };
            assert_eq!(lever, expect, "{action}: lever at tick {k} of silence");
            if stale {
                assert_eq!(out.actuators[0].inputs.current_ma, fmv_ma, "{action}: fmv");
            }
            last = Some(out.feedback.entries[1]);
        }
        let f = last.expect("ticks");
        let goal = if centres { neutral } else { neutral + STEP_M };
        assert!(
            (f.position_m - goal).abs() < 2e-5 && f.valve_opening_1.abs() < 0.01,
            "{action}: surface {} against {goal}",
            f.position_m
        );
    }
}
