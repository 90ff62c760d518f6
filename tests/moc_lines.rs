//! The line model (seed 000, `moc_lines`): the spec's analytic checks (M1, M2), the steady
//! state (M3), the closure (M6), the `[lines]` validation, and determinism. The whole spec
//! list with its tolerances is the `moc` suite (tests/suite_moc.rs).

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::lines::scenarios::*;
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs};

fn load(name: &str, sets: &[&str]) -> Result<HilConfig, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config")
        .join(name);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(&path, &sets).map_err(|e| e.to_string())
}

fn params(name: &str) -> Params {
    load(name, &[]).expect("loads").actuators[0].params.clone()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn m1_joukowsky_square_wave_is_exact() {
    for (u0, p0, amp) in [(2.0, 5e6, 1.7978e6), (5.9, 7e6, 5.3034e6)] {
        let j = m1_joukowsky(u0, p0);
        assert!(rel(j.surge_pa, amp) < 1e-4, "{j:?}");
        assert!(rel(j.depression_pa, amp) < 1e-4, "{j:?}");
        assert!(j.max_error_pa <= 1e-9 * p0, "{j:?}");
        assert!((j.period_s - 3.560e-3).abs() < 1e-9, "{j:?}");
        assert_eq!(j.arrival_steps, j.reaches, "{j:?}");
    }
}

#[test]
fn m2_first_engage_wave_matches_the_root() {
    let p = params("gt-fuel-lines.toml");
    for (i_ma, p_c, d, jump_bar, q_l_min) in [
        (5.0, None, None, 47.07, 4.043),
        (5.0, Some(7.0e5), None, 41.43, 4.513),
        (10.0, None, None, 58.98, 5.605),
        (5.0, None, Some(8e-3), 31.78, 5.220),
    ] {
        let w = m2_engage(&p, i_ma, p_c, d).expect("lines");
        assert!(rel(w.jump_pa / 1e5, jump_bar) < 1e-3, "{w:?}");
        assert!(rel(w.q_m3_s * 6e4, q_l_min) < 1e-3, "{w:?}");
        // the valve end holds its value until the reflection returns
        assert!(rel(w.held_pa, w.jump_pa) < 1e-3 || p_c.is_some(), "{w:?}");
    }
    let w = m2_engage(&p, 5.0, None, None).expect("lines");
    assert_eq!(w.reaches, 89);
    assert!(w.arrival_steps.abs_diff(89) <= 1, "{w:?}");
}

#[test]
fn m3_lossless_lines_keep_the_algebraic_steady_state() {
    let s = m3_steady(&params("gt-fuel-lines.toml")).expect("lines");
    assert!(rel(s.velocity_m_s, 0.09880) < 1e-3, "{s:?}");
    assert!(rel(s.p_head_pa, 18.67e5) < 1e-3, "{s:?}");
    assert!(rel(s.p_rod_pa, 25.48e5) < 1e-3, "{s:?}");
}

#[test]
fn m6_closure_surges_the_rod_line_and_cavitates_the_head_line() {
    let c = m6_closure(&params("gt-fuel-lines.toml")).expect("lines");
    assert!(rel(c.head_line_velocity_m_s, 5.03) < 5e-3, "{c:?}");
    assert!(rel(c.head_expansion_pa, 4.52e6) < 5e-3, "{c:?}");
    assert!(rel(c.relative_velocity, 0.714) < 5e-3, "{c:?}");
    assert!(rel(c.rod_surge_pa, c.rod_surge_expected_pa) < 1e-6, "{c:?}");
    assert!(c.head_expansion_pa > c.p_head_pa);
    assert!(c.cavitated && c.head_valve_min_pa == 0.0, "{c:?}");
}

#[test]
fn shorter_lines_converge_to_the_lumped_reference() {
    let p = params("gt-fuel-lines.toml");
    let rows: Vec<_> = [(1.0, 89), (0.2, 18), (0.05, 10)]
        .into_iter()
        .map(|(l, n)| convergence_row(&p, l, n).expect("lines"))
        .collect();
    for w in rows.windows(2) {
        assert!(
            w[1].max_position_diff_m < 0.5 * w[0].max_position_diff_m,
            "{rows:?}"
        );
        assert!(
            w[1].max_p_head_diff_pa < 0.5 * w[0].max_p_head_diff_pa,
            "{rows:?}"
        );
    }
}

#[test]
fn lines_plant_is_deterministic_and_chosen_by_the_parameter_set() {
    let p = params("gt-fuel-lines.toml");
    let mut a = AnyPlant::new(ModelKind::Simplified, &p);
    assert_eq!(a.kind_codes().0, ehas_hil::wire::HYDRAULICS_MOC_LINES);
    let mut b = a.clone();
    let run = |m: &mut AnyPlant| {
        m.reset(&InitialState::at(0.02), &PlantInputs::at_rest(&p));
        (0..60)
            .map(|k| {
                let i = PlantInputs {
                    current_ma: if k > 5 { 6.0 } else { 0.0 },
                    ..PlantInputs::at_rest(&p)
                };
                m.step(&i, p.tick_s).position_m.to_bits()
            })
            .collect::<Vec<u64>>()
    };
    assert_eq!(run(&mut a), run(&mut b));
}

#[test]
fn lines_config_is_validated_with_the_keys_named() {
    let cfg = load("gt-fuel-lines.toml", &[]).expect("loads");
    let l = cfg.actuators[0].params.lines.as_ref().expect("lines on");
    assert_eq!(l.head.length_m, 1.0);
    let e = load("gt-fuel-lines.toml", &["lines.head.length_m=0.06"]).unwrap_err();
    assert!(
        e.contains("lines.head.length_m") && e.contains("Courant"),
        "{e}"
    );
    assert!(!e.contains('\n'), "{e}");
    let e = load("gt-fuel-lines.toml", &["lines.rod.length_m=0.004"]).unwrap_err();
    assert!(
        e.contains("lines.rod.length_m") && e.contains("half a reach"),
        "{e}"
    );
    let e = load("gt-fuel-lines.toml", &["simulation.reference_dt_s=2e-6"]).unwrap_err();
    assert!(
        e.contains("lines.*.length_m") && e.contains("reference_dt_s") && e.contains("budget"),
        "{e}"
    );
    let e = load("gt-fuel-lines.toml", &["lines.friction=\"laminar\""]).unwrap_err();
    assert!(e.contains("lines.kinematic_viscosity_m2_s"), "{e}");
    let e = load("gt-fuel-lines.toml", &["lines.max_wave_speed_adjust=0.3"]).unwrap_err();
    assert!(e.contains("lines.max_wave_speed_adjust"), "{e}");
    // the lines' chambers are stepped by RK4: another integrator is refused, not ignored
    for i in ["euler", "ros4"] {
        let set = format!("simulation.integrator=\"{i}\"");
        let e = load("gt-fuel-lines.toml", &[&set]).unwrap_err();
        assert!(
            e.contains("simulation.integrator") && e.contains(i) && e.contains("[lines]"),
            "{e}"
        );
    }
    let off = load("gt-fuel-lines.toml", &["lines.enabled=false"]).expect("loads");
    assert!(off.actuators[0].params.lines.is_none());
    load(
        "gt-fuel-lines.toml",
        &["lines.enabled=false", "simulation.integrator=\"euler\""],
    )
    .expect("without lines the stiff model takes euler");
    // the resolved file round-trips
    let text = cfg.to_toml();
    let back = HilConfig::from_text("round-trip", &text, &[]).expect("reloads");
    assert_eq!(back.actuators[0].params, cfg.actuators[0].params);
}

#[test]
fn friction_damps_the_closure_wave() {
    let p = params("gt-fuel-lines.toml");
    let mut q = p.clone();
    q.lines.as_mut().expect("lines").friction = ehas_hil::model::lines::LineFriction::Laminar {
        kinematic_viscosity_m2_s: 2e-6,
    };
    // with laminar friction the steady state keeps the line drop: slower than lossless
    let lossless = m3_steady(&p).expect("lines");
    let viscous = m3_steady(&q).expect("lines");
    assert!(viscous.velocity_m_s < lossless.velocity_m_s, "{viscous:?}");
    assert!(
        viscous.velocity_m_s > 0.9 * lossless.velocity_m_s,
        "{viscous:?}"
    );
}
