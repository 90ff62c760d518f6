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

/// A 1 ms stage of either tick form.
fn at_tick(e: EhsvParams, form: EhsvTickForm) -> FlapperNozzleValve {
    let mut e = e;
    e.tick_form = form;
    FlapperNozzleValve::with_params(e, 1e-3)
}

#[test]
fn substeps_at_the_tick_are_the_full_form_bit_for_bit_and_reduced_is_close() {
    let e = gt_fuel();
    let f = PlantFaults::default();
    let mut full = FlapperNozzleValve::with_params(e, H);
    let mut sub = at_tick(e, EhsvTickForm::Substeps);
    let mut red = at_tick(e, EhsvTickForm::Reduced);
    assert!(!sub.is_reduced() && red.is_reduced());
    let mut worst = 0.0f64;
    for k in 0..40 {
        let i = if k < 20 { 10.0 } else { -4.0 };
        for _ in 0..100 {
            full.step(i, &f);
        }
        sub.step(i, &f);
        red.step(i, &f);
        assert_eq!(
            sub.spool_m().to_bits(),
            full.spool_m().to_bits(),
            "tick {k}"
        );
        worst = worst.max((red.spool_m() - full.spool_m()).abs());
    }
    // the quasi-static flapper's lag error (spec 5: the full stage's dominant pole is at
    // 1.70 ms behind 0.2 ms of lag, against tau_sv = 1.92 ms): 12 um at worst here, 3.4 %
    // of the 0.35 mm swing (E6 bounds what it does to a closed loop)
    assert!(worst < 0.05 * 0.35e-3, "reduced vs full: {worst}");
    assert!(worst > 1e-7, "the two forms are different models");
    assert!(
        (red.spool_m() - full.spool_m()).abs() < 1e-6,
        "settled alike"
    );
}

#[test]
fn contamination_fault_raises_the_threshold_not_the_gain() {
    let mut e = gt_fuel();
    e.hysteresis_ma = 0.0;
    let faults = PlantFaults {
        pilot_contamination: 0.5,
        ..PlantFaults::default()
    };
    let ramp_breakaway = |f: &PlantFaults| {
        let mut v = FlapperNozzleValve::with_params(e, H);
        (1..=100_000)
            .find(|k| {
                v.step(1.0 * *k as f64 * H, f);
                v.spool_m() != 0.0
            })
            .map(|k| k as f64 * H)
            .unwrap_or(f64::NAN)
    };
    let healthy = ramp_breakaway(&PlantFaults::default());
    let dirty = ramp_breakaway(&faults);
    assert!(
        (dirty / healthy - 2.0).abs() < 0.03,
        "{healthy} -> {dirty} mA"
    );
    // the steady spool position stays (mechanical feedback): within the friction offset
    let mut v = FlapperNozzleValve::with_params(e, 1e-3);
    for _ in 0..100 {
        v.step(10.0, &faults);
    }
    assert!((v.spool_m() - 0.25e-3).abs() < 3e-6, "{}", v.spool_m());
}

#[test]
fn hysteresis_growth_offset_and_noise_faults() {
    let e = frictionless(gt_fuel());
    let settle = |f: &PlantFaults, i: f64| {
        let mut v = FlapperNozzleValve::with_params(e, 1e-3);
        v.step(0.0, f);
        for _ in 0..100 {
            v.step(i, f);
        }
        v.spool_m()
    };
    let g = e.gm_n_per_ma / e.kw_n_per_m;
    let hys = PlantFaults {
        extra_hysteresis_ma: 0.2,
        ..PlantFaults::default()
    };
    assert!(
        (settle(&hys, 5.0) - g * 4.8).abs() < 1e-12,
        "the play costs 0.2 mA rising"
    );
    let ofs = PlantFaults {
        extra_null_bias_ma: 0.3,
        ..PlantFaults::default()
    };
    let v = FlapperNozzleValve::with_params(e, 1e-3);
    assert_eq!(v.command_ma(5.0, &ofs), 5.3);
    let noisy = PlantFaults {
        tm_noise_ma_rms: 0.5,
        ..PlantFaults::default()
    };
    let run = |seed: u64| {
        let mut p = e;
        p.noise_seed = seed;
        let mut v = FlapperNozzleValve::with_params(p, 1e-3);
        (0..2000)
            .map(|_| {
                v.step(0.0, &noisy);
                v.effective_current_ma()
            })
            .collect::<Vec<f64>>()
    };
    let (a, b, c) = (run(1), run(1), run(2));
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "same seed, same bits"
    );
    assert!(a != c, "another seed, other noise");
    let rms = (a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64).sqrt();
    assert!((rms - 0.5).abs() < 0.05, "rms {rms}");
}
