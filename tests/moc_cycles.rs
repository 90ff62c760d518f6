//! M8 (the paper's streamline with the Eq. 26 throttle controller, report only) and cyclic
//! operation of the line actuator: what can fail about the model, not the paper's numbers
//! (the `moc` suite reports those, tests/suite_moc.rs).

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::lines::cyclic::{cyclic, CycleSpec};
use ehas_hil::model::lines::streamline::*;
use ehas_hil::model::lines::LineFriction;
use ehas_hil::model::Params;

fn params() -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel-lines.toml");
    HilConfig::load(&path, &[]).expect("loads").actuators[0]
        .params
        .clone()
}

#[test]
fn eq26_closes_above_the_limit_opens_below_and_stays_in_0_1() {
    let c = ThrottleControl {
        rate_per_s: 0.14 / 0.2,
        u_lim_m_s: 7.0,
    };
    let h = 1e-5;
    assert_eq!(c.next(0.5, 8.0, h), 0.5 - 0.7 * h);
    assert_eq!(c.next(0.5, 6.0, h), 0.5 + 0.7 * h);
    assert_eq!(c.next(0.5, 7.0, h), 0.5);
    assert_eq!(c.next(1.0, 6.0, h), 1.0);
    assert_eq!(c.next(0.0, 8.0, h), 0.0);
}

#[test]
fn m8_streamline_has_the_papers_proportions() {
    let p = params();
    let s = streamline(&p).expect("lines");
    let sup = s.lines.supply.expect("supply line");
    assert!((sup.length_m / s.length_m - F1).abs() < 1e-12);
    assert!((s.lines.head.length_m / s.length_m - (F_IP - F1)).abs() < 1e-12);
    assert!((p.area_head_m2 / s.pipe_area_m2 - AREA_RATIO).abs() < 1e-9);
    assert!((s.lines.head.area_m2() - s.pipe_area_m2).abs() < 1e-15);
    assert!((sup.area_m2() - s.pipe_area_m2).abs() < 1e-15);
    let rel_pc = (s.p_c_pa - p.return_pa) / (p.supply_pa - p.return_pa);
    assert!((rel_pc - XI_PK).abs() < 1e-12);
}

#[test]
fn m8_unit_step_lags_the_ideal_ramp_by_a_positive_finite_delay() {
    let p = params();
    let s = streamline(&p).expect("lines");
    let tr = run_streamline(&s, None, 1.0, 10).expect("runs");
    let d = unit_step_delay(&s, &tr).expect("reaches 0.6 of the stroke");
    assert!(d.delay_s.is_finite() && d.delay_s > 0.0, "{d:?}");
    assert!(d.relative_delay > 0.0 && d.relative_delay < 0.1, "{d:?}");
    // the delay is read where the motion is steady
    assert!(d.v_spread < 0.01, "{d:?}");
    // the unit step is the full opening: the line runs above u_lim (relative velocity > 1)
    assert!(d.peak_relative_velocity > 1.0, "{d:?}");
    assert!((d.stroke_time_s * d.v_ss_m_s - p.stroke_m).abs() < 1e-12);
}

#[test]
fn m8_controller_changes_the_throttle_at_its_rate_and_holds_the_line_velocity() {
    let p = params();
    let s = streamline(&p).expect("lines");
    let unit = s.length_m / s.lines.head.wave_speed_m_s;
    let c = ThrottleControl {
        rate_per_s: K_THROTTLE / unit,
        u_lim_m_s: s.u_lim_m_s,
    };
    let tr = run_streamline(&s, Some(c), 0.1, 10).expect("runs");
    let dt = tr[1].t_s - tr[0].t_s;
    for w in tr.windows(2) {
        let dth = (w[1].throttle - w[0].throttle).abs();
        assert!(dth <= c.rate_per_s * dt * (1.0 + 1e-9), "{w:?}");
        assert!((0.0..=1.0).contains(&w[1].throttle));
    }
    let f = controlled_figures(&s, &tr, unit).expect("figures");
    // it closes the throttle from the unit step, and stays open
    assert!(f.throttle_band.0 < 0.9 && f.throttle_band.0 > 0.0, "{f:?}");
    assert!(f.switches > 2, "{f:?}");
    // the bang-bang holds the line velocity at u_lim once started
    for o in &tr[tr.len() / 2..] {
        assert!((o.u_m_s / s.u_lim_m_s - 1.0).abs() < 0.05, "{o:?}");
    }
    // unlike the unit step, whose line runs above u_lim
    let free = run_streamline(&s, None, 0.1, 10).expect("runs");
    let last = free.last().expect("samples");
    assert!(last.u_m_s > 1.2 * s.u_lim_m_s, "{last:?}");
}

#[test]
fn m8_runs_are_deterministic() {
    let p = params();
    let s = streamline(&p).expect("lines");
    let c = ThrottleControl {
        rate_per_s: 30.0,
        u_lim_m_s: s.u_lim_m_s,
    };
    let bits = || {
        run_streamline(&s, Some(c), 0.03, 7)
            .expect("runs")
            .iter()
            .flat_map(|o| [o.x_m.to_bits(), o.throttle.to_bits(), o.u_m_s.to_bits()])
            .collect::<Vec<u64>>()
    };
    assert_eq!(bits(), bits());
}

#[test]
fn cyclic_closures_step_by_joukowsky_and_the_closed_supply_line_keeps_its_ring() {
    let p = params();
    let spec = CycleSpec::default_for_gt_fuel(2);
    let run = cyclic(&p, &spec, 50).expect("lines");
    assert_eq!(run.cycles.len(), 2);
    for c in &run.cycles {
        for j in [c.closure_rod, c.closure_head] {
            assert!(j.joukowsky_pa > 1e6, "{c:?}");
            assert!((j.jump_pa / j.joukowsky_pa - 1.0).abs() < 1e-3, "{c:?}");
        }
        assert!(c.closed_ring_first_pa > 1e5, "{c:?}");
        assert!(
            (c.closed_ring_last_pa / c.closed_ring_first_pa - 1.0).abs() < 1e-6,
            "{c:?}"
        );
        assert!(c.engage_recovery_s.is_finite() && c.engage_recovery_s > 0.0);
        assert!(
            (c.extend_velocity_m_s / 0.09880 - 1.0).abs() < 1e-3,
            "{c:?}"
        );
    }
    // the second engage starts from the pressures the first cycle left: a different surge
    let (a, b) = (&run.cycles[0], &run.cycles[1]);
    assert!(
        (a.engage_peak_pa - b.engage_peak_pa).abs() > 1e5,
        "{a:?} {b:?}"
    );
}

#[test]
fn cyclic_ring_decays_with_line_friction() {
    let mut p = params();
    p.lines.as_mut().expect("lines").friction = LineFriction::Laminar {
        kinematic_viscosity_m2_s: 2e-6,
    };
    let spec = CycleSpec {
        cycles: 1,
        ..CycleSpec::default_for_gt_fuel(1)
    };
    let run = cyclic(&p, &spec, 50).expect("lines");
    let c = &run.cycles[0];
    assert!(
        c.closed_ring_last_pa < 0.999 * c.closed_ring_first_pa,
        "{c:?}"
    );
}

#[test]
fn inlet_loss_drops_the_steady_pressure_by_xi_rho_u2_over_2() {
    use ehas_hil::model::lines::scenarios::{open_step, run};
    use ehas_hil::model::lines::{LineId, LinesModel};
    use ehas_hil::model::{InitialState, Plant};
    let mut p = params();
    let xi = 20.0;
    p.lines.as_mut().expect("lines").inlet_loss = xi;
    let l = p.lines.clone().expect("lines");
    let mut m = LinesModel::new(&p, &l);
    let tr = run(
        &mut m,
        &p,
        &InitialState::at(0.025),
        p.tick_s,
        200,
        &open_step,
    );
    let o = tr.last().expect("ran");
    let head = m.line(LineId::Head).expect("head line");
    let n = head.reaches();
    let u = head.flows_m3_s()[n] / head.area_m2();
    let drop = head.pressures_pa()[n] - o.p_head_pa;
    let want = xi * p.density_kg_m3 * u * u / 2.0;
    assert!(want > 1e5, "{want}");
    assert!((drop / want - 1.0).abs() < 1e-3, "{drop} vs {want}");
    // the loss slows the extension against the lossless lines (0.09880 m/s, spec M3)
    assert!(o.velocity_m_s < 0.0985 && o.velocity_m_s > 0.09, "{o:?}");
    m.reset(
        &InitialState::at(0.025),
        &ehas_hil::model::PlantInputs::at_rest(&p),
    );
    assert_eq!(m.outputs().velocity_m_s, 0.0);
}

#[test]
fn inlet_loss_is_validated_with_its_key() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel-lines.toml");
    let e = HilConfig::load(&path, &["lines.inlet_loss=-0.1".to_string()])
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("lines.inlet_loss") && e.contains("-0.1"), "{e}");
    let ok = HilConfig::load(&path, &["lines.inlet_loss=0.05".to_string()]).expect("loads");
    let l = ok.actuators[0].params.lines.as_ref().expect("lines");
    assert_eq!(l.inlet_loss, 0.05);
}
