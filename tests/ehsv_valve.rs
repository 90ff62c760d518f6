//! The flapper-nozzle servovalve stage (seed 004) against its analytic figures: static gain
//! with friction off (exact), breakaway threshold, small-signal frequency response (spec 6,
//! E1-E2), the reduced form against the full one, the faults, determinism.

use ehas_hil::model::valve::flapper_nozzle::{EhsvParams, EhsvTickForm, FlapperNozzleValve};
use ehas_hil::model::PlantFaults;

const H: f64 = 1e-5;

fn gt_fuel() -> EhsvParams {
    EhsvParams::defaults(6.3e6)
}

fn frictionless(mut e: EhsvParams) -> EhsvParams {
    (e.spool_fs_n, e.spool_fd_n, e.hysteresis_ma) = (0.0, 0.0, 0.0);
    e
}

/// Runs the full form at 10 us for `n` substeps with current `i(t)` (t at the substep's
/// middle); calls `see(t_end, valve)` after each.
fn run_full(
    e: EhsvParams,
    n: usize,
    i: impl Fn(f64) -> f64,
    mut see: impl FnMut(f64, &FlapperNozzleValve),
) {
    let mut v = FlapperNozzleValve::with_params(e, H);
    let f = PlantFaults::default();
    for k in 0..n {
        v.step(i((k as f64 + 0.5) * H), &f);
        see((k + 1) as f64 * H, &v);
    }
}

#[test]
fn static_gain_with_friction_off_is_exact_in_both_forms() {
    let e = frictionless(gt_fuel());
    for i in [-11.0, -3.0, 0.5, 7.0, 10.0] {
        let mut xs = 0.0;
        run_full(e, 20_000, |_| i, |_, v| xs = v.spool_m());
        let want = e.gm_n_per_ma / e.kw_n_per_m * i;
        assert!(
            (xs - want).abs() <= 1e-12 * want.abs(),
            "full: {i} mA: {xs} vs {want}"
        );
        let mut v = FlapperNozzleValve::with_params(e, 1e-3);
        assert!(v.is_reduced());
        for _ in 0..200 {
            v.step(i, &PlantFaults::default());
        }
        assert!(
            (v.spool_m() - want).abs() <= 1e-12 * want.abs(),
            "reduced: {i} mA"
        );
    }
}

/// The current at which a slow ramp from rest first moves the spool, mA.
fn breakaway_ma(e: EhsvParams, rate_ma_s: f64) -> f64 {
    let mut at = f64::NAN;
    let n = (0.7 / rate_ma_s / H) as usize;
    run_full(
        e,
        n,
        |t| rate_ma_s * t,
        |t, v| {
            if at.is_nan() && v.spool_m().abs() > 0.0 {
                at = rate_ma_s * t;
            }
        },
    );
    at
}

#[test]
fn breakaway_threshold_matches_the_formula() {
    let mut e = gt_fuel();
    e.hysteresis_ma = 0.0;
    let want = e.threshold_ma(0.0);
    assert!((want - 0.0553).abs() < 5e-4, "formula {want}");
    let got = breakaway_ma(e, 0.2);
    assert!(
        (got - want).abs() <= 0.02 * want,
        "ramp from rest: {got} mA vs {want} mA"
    );
    // with the default hysteresis the play adds hys (spec E1: 0.1053 mA)
    let got = breakaway_ma(gt_fuel(), 0.2);
    assert!(
        (got - (want + 0.05)).abs() <= 0.02 * (want + 0.05),
        "with hys: {got}"
    );
    // contamination raises it as 1/u (spec E3: 0.111 / 0.277 / 0.553 mA)
    for (k, spec) in [(0.5, 0.111), (0.8, 0.277), (0.9, 0.553)] {
        let mut c = e;
        c.k_intas = k;
        let got = breakaway_ma(c, 1.0);
        assert!(
            (got - spec).abs() <= 0.02 * spec,
            "K_intas {k}: {got} vs {spec}"
        );
    }
}

/// Gain (over GM/KW) and phase (deg) of XS for a small sine at `hz`, by projection over
/// whole periods after the transient.
fn response(e: EhsvParams, hz: f64) -> (f64, f64) {
    let amp = 0.5;
    let w = 2.0 * std::f64::consts::PI * hz;
    let per = (1.0 / hz / H).round() as usize;
    let settle = per * ((0.05 * hz).ceil() as usize);
    let meas = per * 10;
    let (mut c, mut s) = (0.0, 0.0);
    let mut k = 0usize;
    run_full(
        e,
        settle + meas,
        |t| amp * (w * t).sin(),
        |t, v| {
            k += 1;
            if k > settle {
                c += v.spool_m() * (w * t).cos();
                s += v.spool_m() * (w * t).sin();
            }
        },
    );
    let (re, im) = (2.0 * s / meas as f64, 2.0 * c / meas as f64);
    let g = (re * re + im * im).sqrt() / (amp * e.gm_n_per_ma / e.kw_n_per_m);
    (g, im.atan2(re).to_degrees())
}

#[test]
fn small_signal_response_matches_the_spec_table_within_one_percent() {
    let e = frictionless(gt_fuel());
    for (hz, gain, phase) in [
        (10.0, 0.994, -6.9),
        (50.0, 0.883, -32.1),
        (100.0, 0.686, -54.8),
        (200.0, 0.431, -81.2),
    ] {
        let (g, p) = response(e, hz);
        println!("{hz} Hz: gain {g:.4} phase {p:.2}");
        assert!(
            (g - gain).abs() <= 0.01 * gain,
            "{hz} Hz gain {g} vs {gain}"
        );
        assert!(
            (p - phase).abs() <= 0.01 * phase.abs(),
            "{hz} Hz phase {p} vs {phase}"
        );
    }
}
