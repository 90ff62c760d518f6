//! The rudder servo of seed 001 (spec 001-rudder-servo.md): analytic checks of its parts, the
//! load-time stability check, and the determinism of both forms.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::hydraulics::laminar_turbulent::BorutzkyOrifice;
use ehas_hil::model::rudder::stability;
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs};

const LD4: &str = "hil-config/rudder-servo-skydrol-ld4.toml";

fn load(sets: &[&str]) -> Result<HilConfig, ehas_hil::config::ConfigError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(Path::new(LD4), &sets)
}

fn ld4() -> Params {
    load(&[])
        .unwrap_or_else(|e| panic!("{e}"))
        .first()
        .params
        .clone()
}

fn orifice(w: f64) -> BorutzkyOrifice {
    BorutzkyOrifice::new(0.61, w, 9.33, 1000.57, 1.14e-5)
}

#[test]
fn orifice_laminar_limit_is_linear_with_the_papers_coefficient() {
    let o = orifice(2.8e-4);
    let a = 2e-3;
    // 4 cturb^2 w^2 a / (rho nu Rt), spec 2.2
    let k = 4.0 * 0.61f64.powi(2) * 2.8e-4f64.powi(2) * a / (1000.57 * 1.14e-5 * 9.33);
    for dp in [1e-6, 1e-4, 1e-3] {
        let q = o.flow(dp, a);
        let dist = 1.0 - q / (k * dp);
        let first_order = dp / (4.0 * o.transition_pa());
        assert!(
            (dist / first_order - 1.0).abs() < 0.01,
            "dp {dp}: {dist} vs {first_order}"
        );
    }
}

#[test]
fn orifice_turbulent_limit_is_the_root_law() {
    for w in [2.8e-4, 5e-5] {
        let o = orifice(w);
        let a = 2e-3;
        for dp in [1e6, 1e7, 2e7] {
            let turb = 0.61 * w * a * (2.0 * dp / 1000.57f64).sqrt();
            let dist = 1.0 - o.flow(dp, a) / turb;
            let first_order = o.transition_velocity_m_s() / (2.0 * dp / 1000.57f64).sqrt();
            assert!((dist / first_order - 1.0).abs() < 0.01, "w {w} dp {dp}");
        }
    }
}

#[test]
fn orifice_is_continuous_and_smooth_through_the_transition() {
    let o = orifice(2.8e-4);
    let a = 1e-3;
    let tr = o.transition_pa();
    // continuity: no jump across dP_tr or zero (neighbouring values converge)
    for x in [-tr, 0.0, tr] {
        let (l, r) = (o.flow(x - 1e-9, a), o.flow(x + 1e-9, a));
        assert!(
            (l - r).abs() < 1e-9 * (1.0 + o.flow(tr, a).abs()),
            "jump at {x}"
        );
    }
    // smooth: the slope changes gradually (finite differences either side agree)
    let h = 1e-4 * tr;
    for x in [0.5 * tr, tr, 2.0 * tr] {
        let left = (o.flow(x, a) - o.flow(x - h, a)) / h;
        let right = (o.flow(x + h, a) - o.flow(x, a)) / h;
        assert!((left / right - 1.0).abs() < 1e-3, "kink at {x}");
    }
    // at dP_tr the flow lies between the asymptotes, below both
    let q = o.flow(tr, a);
    assert!(q < o.laminar_flow(tr, a) && q < o.turbulent_flow(tr, a));
}

#[test]
fn static_lever_gain_is_ki_over_kf_in_both_forms() {
    let p = ld4();
    let r = p.rudder.expect("rudder set");
    let gain = r.linkage.ki / r.linkage.kf;
    assert!((gain - 0.10381).abs() < 5e-6, "spec 2.1: {gain}");
    for kind in [ModelKind::Reference, ModelKind::Simplified] {
        let mut m = AnyPlant::new(kind, &p);
        let mut u = PlantInputs::at_rest(&p);
        m.reset(&InitialState::at(0.5 * p.stroke_m), &u);
        for xi in [0.05, -0.08] {
            u.lever_input_m = xi;
            let mut o = m.outputs();
            for _ in 0..600 {
                o = m.step(&u, p.tick_s);
            }
            let xm = o.position_m - 0.5 * p.stroke_m;
            assert!(
                (xm / xi - gain).abs() < 2e-3 * gain,
                "{kind:?} xi {xi}: xm/xi = {}",
                xm / xi
            );
        }
    }
}

#[test]
fn natural_frequencies_are_the_specs() {
    // spec 6: with the valve held at null (spool test mode) the coupled modes are 38.3 Hz
    // (zeta 0.053) and 374 Hz; the tanh friction row -1.58e5 1/s
    let p = load(&["rudder.linkage.command=\"spool\""])
        .unwrap()
        .first()
        .params
        .clone();
    let st = stability::check(&p, &p.rudder.unwrap()).unwrap();
    let hz: Vec<f64> = st
        .eigenvalues
        .iter()
        .filter(|e| e.im > 0.0)
        .map(|e| e.hz())
        .collect();
    assert!(hz.iter().any(|f| (f - 38.3).abs() < 0.2), "{hz:?}");
    assert!(hz.iter().any(|f| (f - 374.0).abs() < 2.0), "{hz:?}");
    let fastest = st.eigenvalues.iter().map(|e| e.re).fold(0.0, f64::min);
    assert!((fastest / -1.58e5 - 1.0).abs() < 0.005, "{fastest}");
}

#[test]
fn an_unstable_linkage_is_refused_with_its_ring_frequency() {
    let e = load(&["rudder.linkage.feedback_from=\"surface\""])
        .unwrap_err()
        .to_string();
    assert!(e.contains("rudder.linkage.feedback_from"), "{e}");
    assert!(e.contains("would ring at 37.5 Hz"), "{e}");
    // allowed on request (R3), and the paper preset's w is stable
    assert!(load(&[
        "rudder.linkage.feedback_from=\"surface\"",
        "rudder.linkage.allow_unstable=true"
    ])
    .is_ok());
    assert!(load(&["rudder.preset=\"paper\""]).is_ok());
    let e = load(&[
        "rudder.preset=\"paper\"",
        "rudder.valve.area_gradient_m=7e-5",
    ])
    .unwrap_err();
    assert!(e.to_string().contains("would ring at"), "{e}");
}

#[test]
fn a_reference_step_beyond_rk4_stability_is_refused() {
    // the tanh friction's -1.58e5 1/s needs h < 2.785/1.58e5 = 17.6 us
    let e = load(&["simulation.reference_dt_s=2e-5"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("simulation.reference_dt_s") && e.contains("diverge"),
        "{e}"
    );
    assert!(load(&["simulation.reference_dt_s=5e-6"]).is_ok());
    // forward Euler amplifies the lightly damped 374 Hz mode at any practical step
    let e = load(&[
        "simulation.integrator=\"euler\"",
        "simulation.reference_dt_s=2e-6",
    ])
    .unwrap_err();
    assert!(e.to_string().contains("euler"), "{e}");
}

#[test]
fn bad_rudder_keys_are_refused_naming_file_key_and_value() {
    for (set, key) in [
        ("rudder.linkage.ki=0", "rudder.linkage.ki"),
        ("rudder.valve.cturb=1.5", "rudder.valve.cturb"),
        (
            "rudder.valve.area_gradient_m=-1e-4",
            "rudder.valve.area_gradient_m",
        ),
        ("rudder.stop.upper_m=0.05", "rudder.stop.upper_m"),
        ("cylinder.area_rod_m2=3e-4", "cylinder.area_rod_m2"),
        (
            "rudder.fluid.kinematic_viscosity_m2_s=0",
            "rudder.fluid.kinematic_viscosity_m2_s",
        ),
    ] {
        let e = load(&[set]).unwrap_err().to_string();
        assert!(e.contains(LD4) && e.contains(key), "{set}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    let e = load(&["rudder.linkage.feedback_from=\"elsewhere\""])
        .unwrap_err()
        .to_string();
    assert!(e.contains("feedback_from"), "{e}");
}

#[test]
fn both_forms_are_deterministic_and_the_resolved_file_round_trips() {
    let cfg = load(&["rudder.preset=\"paper\""]).unwrap();
    let again =
        HilConfig::from_text("roundtrip", &cfg.to_toml(), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cfg.actuators[0].params, again.actuators[0].params);
    let p = &cfg.first().params;
    for kind in [ModelKind::Reference, ModelKind::Simplified] {
        let run = || {
            let mut m = AnyPlant::new(kind, p);
            let mut u = PlantInputs::at_rest(p);
            m.reset(&InitialState::at(0.5 * p.stroke_m), &u);
            let mut out = Vec::new();
            for k in 0..300 {
                u.lever_input_m = if k > 10 { 0.0963 } else { 0.0 };
                out.push(m.step(&u, p.tick_s));
            }
            out
        };
        let (a, b) = (run(), run());
        assert!(a
            .iter()
            .zip(&b)
            .all(|(x, y)| x.position_m.to_bits() == y.position_m.to_bits()
                && x.p_head_pa.to_bits() == y.p_head_pa.to_bits()));
        assert!(
            a[299].position_m > 0.5 * p.stroke_m + 1e-3,
            "{kind:?} moved"
        );
        assert!(a[299].valve_opening_1 > 0.0 && a[299].valve_opening_1 <= 1.0);
    }
}
