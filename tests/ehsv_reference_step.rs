//! The stiff reference model with the flapper-nozzle valve (gt-fuel-ehsv) at an integrator
//! step longer than the valve's own substep: the valve stays the full first stage (flapper
//! and spool at `ehsv.substep_s`), whatever `ehsv.tick_form` chooses for the simplified
//! model, and the middle of each step is the substeps' own spool position. Before, at any
//! step of two substeps or more (every step of ros4, RK4 at 20 us and up) the reference
//! model silently ran the reduced valve (the quasi-static flapper), 0.19 bar off on `sine`.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::valve::flapper_nozzle::{EhsvParams, FlapperNozzleValve};
use ehas_hil::model::{Integrator, PlantFaults};
use ehas_hil::scenario::Scenario;

#[path = "common/reference_run.rs"]
mod reference_run;
use reference_run::{Run, Stepping};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn ehsv() -> HilConfig {
    HilConfig::load(&root().join("hil-config/gt-fuel-ehsv.toml"), &[]).expect("loads")
}

/// Runs the reference model with `integrator` at `dt_s` through `sc`, one model step a tick
/// ([`reference_run::run`]): the outputs at every tick, and whether a stop or a stick/slip
/// switch happened in the tick that ended there.
fn run(c: &HilConfig, sc: &Scenario, integrator: Integrator, dt_s: f64) -> Run {
    let mut p = c.actuators[0].params.clone();
    (p.integrator, p.reference_dt_s) = (integrator, dt_s);
    reference_run::run(c, sc, &p, Stepping::Tick)
}

/// Largest position (m) and pressure (Pa) difference, outside the tick of an event in either
/// run and the tick after it.
fn largest_difference(a: &Run, b: &Run) -> (f64, f64) {
    let (a_rows, b_rows) = (&a.trace.rows, &b.trace.rows);
    assert_eq!(a_rows.len(), b_rows.len());
    let (mut dx, mut dp) = (0.0f64, 0.0f64);
    for k in 0..a_rows.len() {
        let near_event = (k.saturating_sub(1)..=k).any(|j| a.events[j] || b.events[j]);
        if near_event {
            continue;
        }
        let (x, y) = (&a_rows[k].out, &b_rows[k].out);
        dx = dx.max((x.position_m - y.position_m).abs());
        dp = dp
            .max((x.p_head_pa - y.p_head_pa).abs())
            .max((x.p_rod_pa - y.p_rod_pa).abs());
    }
    (dx, dp)
}

/// The smooth shipped scenarios. Where the spool sticks and slips (`table`) or the piston hits
/// a stop (`open-step`), the 10 us RK4 itself is 0.08-0.17 bar from the 1 us one a few ticks
/// after the event: the spool's friction mode is decided per valve substep, so the two runs'
/// spools stick at different instants; that is the valve's discretisation, not the
/// integrator's, and is left out here.
#[test]
fn longer_steps_keep_the_full_valve_and_match_a_1_us_rk4() {
    let c = ehsv();
    for name in ["sine", "ramp", "chirp"] {
        let path = root().join(format!("hil-config/scenarios/{name}.toml"));
        let sc = Scenario::load(&path, &c).expect("scenario loads");
        let fine = run(&c, &sc, Integrator::Rk4, 1e-6);
        // the shipped RK4 step (one valve substep per step) and ros4, whose own step control
        // ([simulation.ros4]) takes 2 to 16 steps a tick, so 6 to 50 valve substeps a step
        for (integrator, dt_s) in [(Integrator::Rk4, 1e-5), (Integrator::Ros4, 1e-5)] {
            let (dx, dp) = largest_difference(&fine, &run(&c, &sc, integrator, dt_s));
            let step = match integrator {
                Integrator::Ros4 => "its own steps".to_string(),
                _ => format!("{:.1} us", dt_s * 1e6),
            };
            eprintln!(
                "{name}, {} at {step}: {:.3} um, {:.4} bar",
                integrator.as_str(),
                dx * 1e6,
                dp * 1e-5
            );
            // issue 13's accuracy goal for a validation model
            assert!(
                dx <= 1e-6 && dp <= 0.05e5,
                "{name}, {integrator:?} at {dt_s:e} s"
            );
        }
    }
}

#[test]
fn the_full_form_at_a_longer_step_is_its_substeps_bit_for_bit_with_the_true_middle() {
    let e = EhsvParams::defaults(6.3e6); // tick_form "reduced", the shipped default
    let f = PlantFaults::default();
    let mut full = FlapperNozzleValve::with_params(e, 1e-5);
    let mut long = FlapperNozzleValve::with_params(e, 8e-5);
    assert!(
        long.is_reduced(),
        "the simplified model's choice at 8 substeps"
    );
    long.set_step_full(8e-5);
    assert!(!long.is_reduced());
    for k in 0..200 {
        let i = if k < 100 { 8.0 } else { -3.0 };
        let [start, middle, end] = long.advance_with_midpoint(i, &f);
        let s0 = full.flow_number(&f);
        let mut mid = 0.0;
        for j in 1..=8 {
            full.step(i, &f);
            if j == 4 {
                mid = full.flow_number(&f);
            }
        }
        assert_eq!(
            long.spool_m().to_bits(),
            full.spool_m().to_bits(),
            "step {k}"
        );
        assert_eq!(start.to_bits(), s0.to_bits(), "step {k}");
        assert_eq!(
            middle.to_bits(),
            mid.to_bits(),
            "step {k}: the middle substep's"
        );
        assert_eq!(end.to_bits(), full.flow_number(&f).to_bits(), "step {k}");
    }
}
