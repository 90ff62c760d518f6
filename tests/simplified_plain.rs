//! The simplified tick's common case against its general form (issue 13, point 2).
//!
//! `Plant::step` of the simplified model runs a short path when the valve is proportional, the
//! step is the lag's, no leakage is in effect and neither chamber is below the floor, and the
//! general tick otherwise ([`SimplifiedModel::step_general`]). This test steps two models of
//! the same parameters, one through `step` and one through `step_general` alone, and checks
//! every output of every tick bit for bit, through every way out of the common case: both
//! stops, reversals, a closed valve, an aiding load beyond the floor, leakage faults coming
//! and going (where leakage is solved), and a tick of another length; for gt-fuel as
//! shipped, with the paper's load (no friction term) and with leakage configured but not
//! solved.

use ehas_hil::model::params::FrictionCompensation;
use ehas_hil::model::{InitialState, Params, Plant, PlantFaults, PlantInputs, SimplifiedModel};

#[path = "common/setup.rs"]
mod setup;
use setup::params_of as params;

/// Faults that change every few ticks, with leakage on one tick in five.
fn faults_at(k: u32) -> PlantFaults {
    let s = f64::from((k / 40) % 5);
    PlantFaults {
        valve_gain_factor: 1.0 - 0.05 * s,
        extra_null_bias_ma: 0.1 * s - 0.2,
        friction_factor: 1.0 + 0.1 * s,
        supply_drop_pa: 2.0e5 * s,
        extra_leak_internal_m3_s_pa: if (k / 40) % 5 == 4 { 1e-12 } else { 0.0 },
        ..PlantFaults::default()
    }
}

/// A command that saturates both ways, reverses, closes the valve and drives into both stops.
fn current_at(k: u32) -> f64 {
    match (k / 150) % 5 {
        0 => 30.0,
        1 => -4.0 + 0.01 * f64::from(k % 150),
        2 => -30.0,
        3 => 0.0,
        _ => 6.0,
    }
}

/// A load that is mostly opposing, and on some ticks aids the motion beyond what the fluid
/// can hold (a chamber at the floor).
fn load_at(k: u32) -> f64 {
    match k % 11 {
        0 => -4.0e5,
        1 => 4.0e5,
        j => 300.0 * f64::from(j),
    }
}

/// What the run went through, counted from the general model's outputs.
#[derive(Debug, Default)]
struct Covered {
    at_stop: u32,
    moving: u32,
    floored: u32,
    leaking: u32,
    other_step: u32,
}

/// Steps `p` through both paths for 3000 ticks, comparing every output, and checks that the
/// run left the common case every way.
fn run_both_paths(p: &Params, what: &str, leak_solved: bool) {
    let mut fast = SimplifiedModel::new(p);
    let mut general = SimplifiedModel::new(p);
    let rest = PlantInputs::at_rest(p);
    let init = InitialState::at(0.5 * p.stroke_m);
    fast.reset(&init, &rest);
    general.reset(&init, &rest);
    let mut seen = Covered::default();
    for k in 0..3000 {
        let f = faults_at(k);
        fast.set_faults(&f);
        general.set_faults(&f);
        let inputs = PlantInputs {
            current_ma: current_at(k),
            load_n: load_at(k),
            ..rest
        };
        let dt = if k % 97 == 50 {
            0.5 * p.tick_s
        } else {
            p.tick_s
        };
        let a = fast.step(&inputs, dt);
        let b = general.step_general(&inputs, dt);
        assert_eq!(
            a.field_bits(),
            b.field_bits(),
            "{what}, tick {k}: {a:?} vs {b:?}"
        );
        assert_eq!(fast.branch(), general.branch(), "{what}, tick {k}");
        seen.at_stop += u32::from(b.at_retract_stop || b.at_extend_stop);
        seen.moving += u32::from(b.velocity_m_s != 0.0);
        seen.floored += u32::from(b.at_pressure_floor);
        seen.leaking += u32::from(b.q_leak_internal_m3_s != 0.0);
        seen.other_step += u32::from(dt != p.tick_s);
    }
    let c = &seen;
    assert!(
        c.at_stop > 0 && c.moving > 0 && c.floored > 0 && c.other_step > 0,
        "{what}: the run must leave the common case every way: {c:?}"
    );
    // with leakage solved, the leak faults put it in effect; unsolved, never
    assert_eq!(
        c.leaking > 0,
        leak_solved,
        "{what}: ticks with a leak flow: {c:?}"
    );
}

#[test]
fn the_common_case_path_gives_the_general_ticks_bits() {
    run_both_paths(&params("gt-fuel.toml"), "gt-fuel", true);
}

/// The other configurations the short path takes (`simplified/plain.rs`'s unit test checks
/// that it does): the paper's load (no friction term: the previous velocity is not read),
/// and leakage configured but not solved (`simplified_leakage = false`: every tick is the
/// common case, leak faults included, its flows without leakage terms).
#[test]
fn the_common_case_path_gives_the_general_ticks_bits_with_paper_friction_or_unsolved_leakage() {
    let mut paper = params("gt-fuel.toml");
    paper.friction_compensation = FrictionCompensation::Paper;
    run_both_paths(&paper, "paper friction", true);
    let mut unsolved = params("gt-fuel.toml");
    unsolved.leak_internal_m3_s_pa = 2e-12;
    unsolved.leak_external_m3_s_pa = 1e-13;
    unsolved.simplified_leakage = false;
    run_both_paths(&unsolved, "leakage configured, not solved", false);
}
