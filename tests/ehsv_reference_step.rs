//! The stiff reference model with the flapper-nozzle valve (gt-fuel-ehsv) at an integrator
//! step longer than the valve's own substep: the valve stays the full first stage (flapper
//! and spool at `ehsv.substep_s`), whatever `ehsv.tick_form` chooses for the simplified
//! model, and the middle of each step is the substeps' own spool position. Before, at any
//! step of two substeps or more (every step of ros4, RK4 at 20 us and up) the reference
//! model silently ran the reduced valve (the quasi-static flapper), 0.19 bar off on `sine`.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::valve::flapper_nozzle::{EhsvParams, FlapperNozzleValve};
use ehas_hil::model::{Integrator, Plant, PlantFaults, PlantOutputs, ReferenceModel};
use ehas_hil::scenario::{Drive, PiController, Scenario};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn ehsv() -> HilConfig {
    HilConfig::load(&root().join("hil-config/gt-fuel-ehsv.toml"), &[]).expect("loads")
}

/// Runs the reference model with `integrator` at `dt_s` through `sc`; the outputs at every
/// tick, and whether a stop or a stick/slip switch happened in the tick that ended there.
fn run(
    c: &HilConfig,
    sc: &Scenario,
    integrator: Integrator,
    dt_s: f64,
) -> Vec<(PlantOutputs, bool)> {
    let mut p = c.actuators[0].params.clone();
    (p.integrator, p.reference_dt_s) = (integrator, dt_s);
    let tick = p.tick_s;
    let mut m = ReferenceModel::new(&p);
    m.reset(&sc.initial, &sc.environment_at(c, 0.0));
    let mut ctl = PiController::for_drive(&sc.drive, p.valve_i_max_ma);
    let mut out = m.outputs();
    let mut rows = vec![(out, false)];
    for k in 0..sc.ticks(tick) {
        let t = k as f64 * tick;
        let mut inp = sc.environment_at(c, t);
        let reference_m = sc.reference_at(t).unwrap_or(f64::NAN);
        inp.current_ma = match (&sc.drive, ctl.as_mut()) {
            (Drive::OpenLoop { current_ma }, _) => current_ma.value_at(t),
            (Drive::ClosedLoop { .. }, Some(pi)) => pi.update(reference_m, out.position_m, tick),
            (Drive::ClosedLoop { .. }, None) => 0.0,
        };
        let o = m.step(&inp, tick);
        let switched = m.located_events() > 0
            || o.at_retract_stop != out.at_retract_stop
            || o.at_extend_stop != out.at_extend_stop
            || (o.velocity_m_s == 0.0) != (out.velocity_m_s == 0.0);
        out = o;
        rows.push((out, switched));
    }
    rows
}

/// Largest position (m) and pressure (Pa) difference, outside the tick of an event in either
/// run and the tick after it.
fn largest_difference(a: &[(PlantOutputs, bool)], b: &[(PlantOutputs, bool)]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    let (mut dx, mut dp) = (0.0f64, 0.0f64);
    for k in 0..a.len() {
        let near_event = (k.saturating_sub(1)..=k).any(|j| a[j].1 || b[j].1);
        if near_event {
            continue;
        }
        let (x, y) = (&a[k].0, &b[k].0);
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
