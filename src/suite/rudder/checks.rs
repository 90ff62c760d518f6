//! The rudder suite's scenarios and their checks (spec section 7; `sim` runs them).

use super::sim::{argmax, at, crossing, first, max_over, p2p, params, Rec, Run, FLUIDS};
use crate::model::hydraulics::laminar_turbulent::BorutzkyOrifice;
use crate::model::mechanics::linkage::{FeedbackFrom, InputReference, LinkageCommand};
use crate::model::rudder::{stability, RudderParams};
use crate::model::{ModelKind, Params};
use crate::suite::{Check, Judge, SuiteError, SuiteOptions, SuiteReport};

const SPEC: &str = "spec 001 rev 2026-12-15";
const LD4: &str = "hil-config/rudder-servo-skydrol-ld4.toml";
const PAPER: &str = "rudder.preset=\"paper\"";

fn push(r: &mut SuiteReport, sc: &str, q: &str, unit: &str, ours: f64, j: Judge, src: &str) {
    r.checks
        .push(Check::new(sc, q, unit, ours, j).source(&format!("{SPEC} {src}")));
}

fn rel(spec: f64, rel: f64) -> Judge {
    Judge::Relative { spec, rel }
}

fn rudder_of(p: &Params) -> Result<RudderParams, SuiteError> {
    p.rudder
        .ok_or_else(|| SuiteError::Model("not a rudder servo set".into()))
}

/// The commanded surface position `y_m` as a lever input, m.
fn lever_for(p: &Params, y_m: f64) -> Result<f64, SuiteError> {
    let l = rudder_of(p)?.linkage;
    Ok(l.kf / l.ki * y_m)
}

/// `Judge::Within` in one line: within `abs` of `spec`.
fn within(spec: f64, abs: f64) -> Judge {
    Judge::Within { spec, abs }
}

/// Pushes a qualitative row: unit `-`, figure 1 or 0, judged [`Judge::Holds`].
fn holds(r: &mut SuiteReport, sc: &str, q: &str, h: bool, src: &str) {
    push(r, sc, q, "-", h as u8 as f64, Judge::Holds(h), src);
}

/// The `--set` overrides as the owned strings [`params`] takes.
fn owned(sets: &[&str]) -> Vec<String> {
    sets.iter().map(|s| s.to_string()).collect()
}

/// The servo's orifice law with area gradient `w_m` (LD-4 viscosity, 1.14e-5 m^2/s).
fn ld4_orifice(p: &Params, ru: &RudderParams, w_m: f64) -> BorutzkyOrifice {
    BorutzkyOrifice::new(
        ru.cturb,
        w_m,
        ru.transition_reynolds,
        p.density_kg_m3,
        1.14e-5,
    )
}

/// R0: the algebra of the orifice law and of the rest state.
pub fn r0(r: &mut SuiteReport) -> Result<(), SuiteError> {
    let p = params(LD4, &[])?;
    let ru = rudder_of(&p)?;
    for w in [2.8e-4, 5e-5] {
        let o = ld4_orifice(&p, &ru, w);
        let a = ru.linkage.xv_max_m;
        let sc = format!("R0 w={w:e}");
        r0_asymptotes(r, &sc, &o, &p, a, w);
        r0_forms(r, &sc, &o, a);
    }
    r0_printed(r, &ld4_orifice(&p, &ru, 2.8e-4));
    r0_rest(r, &p)
}

/// R0 (spec 7, R0): `Q_B`'s relative distances from the laminar line at 1e-3 Pa and from the
/// turbulent law at 10 MPa, against the first-order formulas and the printed 1.1e-3 / 6.1e-3.
fn r0_asymptotes(r: &mut SuiteReport, sc: &str, o: &BorutzkyOrifice, p: &Params, a: f64, w: f64) {
    let dp_tr = o.transition_pa();
    let dp = 1e-3;
    let lam = 1.0 - o.flow(dp, a) / o.laminar_flow(dp, a);
    push(
        r,
        sc,
        "laminar distance at 1e-3 Pa",
        "-",
        lam,
        rel(dp / (4.0 * dp_tr), 0.01),
        "R0 (|dP|/(4 dP_tr))",
    );
    let dp = 1e7;
    let tur = 1.0 - o.flow(dp, a) / o.turbulent_flow(dp, a);
    let first_order = o.transition_velocity_m_s() / (2.0 * dp / p.density_kg_m3).sqrt();
    push(
        r,
        sc,
        "turbulent distance at 10 MPa",
        "-",
        tur,
        rel(first_order, 0.01),
        "R0 (u_t/sqrt(2|dP|/rho))",
    );
    let printed = if w == 2.8e-4 { 1.1e-3 } else { 6.1e-3 };
    push(
        r,
        sc,
        "turbulent distance, printed",
        "-",
        tur,
        rel(printed, 0.05),
        "R0 (2 digits)",
    );
}

/// R0 (spec 7, R0 and 2.2): the closed form equals the printed difference form where the
/// latter keeps its digits (`|dP|` > 100 `dP_tr`); `Q_B` odd, monotone, `Q_B(0) = 0`.
fn r0_forms(r: &mut SuiteReport, sc: &str, o: &BorutzkyOrifice, a: f64) {
    let dp_tr = o.transition_pa();
    let mut worst: f64 = 0.0;
    for k in 0..40 {
        let dp = 10f64.powf(k as f64 / 4.0);
        let (q, d) = (o.flow(dp, a), o.flow_difference_form(dp, a));
        if dp > 100.0 * dp_tr {
            worst = worst.max((q - d).abs() / q);
        }
    }
    push(
        r,
        sc,
        "closed vs difference form",
        "-",
        worst,
        Judge::AtMost(1e-9),
        "R0",
    );
    let odd = (0..200).all(|k| {
        let dp = (k as f64 - 100.0).powi(5);
        o.flow(dp, a) == -o.flow(-dp, a) && o.flow(dp + 1.0, a) > o.flow(dp, a)
    }) && o.flow(0.0, a) == 0.0;
    holds(r, sc, "Q_B odd, monotone, Q_B(0) = 0", odd, "R0");
}

/// R0 (spec 7, R0 and 2.2): the printed laminar distance 2.1e-5 and `dP_tr` = 12.13 Pa of
/// LD-4 at w = 2.8e-4.
fn r0_printed(r: &mut SuiteReport, printed: &BorutzkyOrifice) {
    push(
        r,
        "R0",
        "laminar distance at 1e-3 Pa, printed",
        "-",
        1e-3 / (4.0 * printed.transition_pa()),
        rel(2.1e-5, 0.05),
        "R0",
    );
    push(
        r,
        "R0",
        "dP_tr LD-4 w=2.8e-4",
        "Pa",
        printed.transition_pa(),
        within(12.13, 0.005),
        "2.2",
    );
}

/// R0 (spec 7, R0): at rest `P1 = P2 = (Ps + Pr)/2` exactly and unchanged (reference), and
/// the simplified form keeps `P1 + P2 = Ps + Pr` through a 10 mm step.
fn r0_rest(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    let recs = Run::new(LD4, &[], 0.0, 0.1).go(ModelKind::Reference)?;
    let mid = 0.5 * (p.supply_pa + p.return_pa);
    let exact = recs
        .iter()
        .all(|x| x.p1 == mid && x.p2 == mid && x.xm == 0.0);
    holds(r, "R0", "rest: P1 = P2 = (Ps+Pr)/2, unchanged", exact, "R0");
    let step = Run::new(LD4, &[], lever_for(p, 0.01)?, 0.2).go(ModelKind::Simplified)?;
    let sum = step
        .iter()
        .all(|x| x.p1 + x.p2 == p.supply_pa + p.return_pa || x.xr.abs() >= 0.5 * p.stroke_m);
    holds(r, "R0", "simplified P1 + P2 = Ps + Pr", sum, "R0");
    Ok(())
}

/// The surface-feedback stability threshold in `w` (bisection on the eigenvalues), m.
fn threshold_w(p: &Params, ru: &RudderParams) -> f64 {
    let unstable = |w: f64| {
        let mut x = *ru;
        x.area_gradient_m = w;
        stability::check(p, &x)
            .map(|s| !s.is_stable())
            .unwrap_or(true)
    };
    let (mut lo, mut hi): (f64, f64) = (1e-5, 1e-3);
    for _ in 0..40 {
        let mid = (lo * hi).sqrt();
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The linearised modes (spec 6) and the stability thresholds (spec 5, 8.1).
pub fn modes(r: &mut SuiteReport) -> Result<(), SuiteError> {
    let p = params(LD4, &[])?;
    let ru = rudder_of(&p)?;
    modes_open_loop(r, &p, &ru)?;
    modes_rod_relative(r, &p, &ru);
    for ((fluid, file), spec_w) in FLUIDS.iter().zip([6.7e-5, 6.5e-5, 6.0e-5]) {
        modes_surface(r, fluid, file, spec_w)?;
    }
    Ok(())
}

/// The eigenvalues of the open-loop (spool-commanded) linearisation, spec 6 table (the
/// coupled rows): the 38.3 Hz load mode and its damping ratio, the 374 Hz piston-on-Km mode,
/// the -1.58e5 1/s tanh-friction and the -556 1/s gripped-body eigenvalues.
fn modes_open_loop(r: &mut SuiteReport, p: &Params, ru: &RudderParams) -> Result<(), SuiteError> {
    let mut open = *ru;
    open.linkage.command = LinkageCommand::Spool;
    let st = stability::check(p, &open).ok_or_else(|| SuiteError::Model("eigenvalues".into()))?;
    let osc: Vec<_> = st.eigenvalues.iter().filter(|e| e.im > 0.0).collect();
    let real: Vec<_> = st.eigenvalues.iter().filter(|e| e.im == 0.0).collect();
    let by_hz = |lo: f64, hi: f64| osc.iter().find(|e| e.hz() > lo && e.hz() < hi).copied();
    if let (Some(load), Some(link)) = (by_hz(20.0, 60.0), by_hz(200.0, 600.0)) {
        modes_oscillating(r, load, link);
    } else {
        holds(r, "modes", "load and link modes found", false, "6");
    }
    let fastest = real.iter().map(|e| e.re).fold(0.0, f64::min);
    push(
        r,
        "modes",
        "tanh friction eigenvalue",
        "1/s",
        fastest,
        rel(-1.58e5, 0.005),
        "6",
    );
    let slow = real
        .iter()
        .map(|e| e.re)
        .filter(|&x| x < -100.0 && x > -1e4)
        .fold(f64::NAN, f64::min);
    push(
        r,
        "modes",
        "gripped body eigenvalue",
        "1/s",
        slow,
        rel(-556.0, 0.005),
        "6",
    );
    Ok(())
}

/// The two oscillating modes of spec 6's table: the load on the mount (38.3 Hz, damping
/// ratio 0.053, friction gripping) and the piston on Km (374 Hz).
fn modes_oscillating(r: &mut SuiteReport, load: &stability::Eigen, link: &stability::Eigen) {
    let zeta = |e: &stability::Eigen| -e.re / e.re.hypot(e.im);
    push(
        r,
        "modes",
        "load on the mount",
        "Hz",
        load.hz(),
        rel(38.3, 0.005),
        "6 (coupled, gripping)",
    );
    push(
        r,
        "modes",
        "load mode damping ratio",
        "-",
        zeta(load),
        rel(0.053, 0.02),
        "6",
    );
    push(
        r,
        "modes",
        "piston on Km",
        "Hz",
        link.hz(),
        rel(374.0, 0.005),
        "6",
    );
}

/// Spec 5 and 8.1: the default (rod_relative) closed loop is stable, and stays so for
/// w = 2.8e-4, 5e-4 and 1e-3 m.
fn modes_rod_relative(r: &mut SuiteReport, p: &Params, ru: &RudderParams) {
    let def = stability::check(p, ru)
        .map(|s| s.is_stable())
        .unwrap_or(false);
    holds(r, "stability", "default (rod_relative) stable", def, "5");
    let mut rod = *ru;
    let rod_ok = [2.8e-4, 5e-4, 1e-3].iter().all(|&w| {
        rod.area_gradient_m = w;
        stability::check(p, &rod)
            .map(|s| s.is_stable())
            .unwrap_or(false)
    });
    holds(
        r,
        "stability",
        "rod_relative stable up to w = 1e-3",
        rod_ok,
        "5, 8.1",
    );
}

/// Spec 5: the surface-feedback stability threshold in `w` of one fluid (6.7e-5, 6.5e-5,
/// 6.0e-5 m); for LD-4 also the onset frequency (8.1, 37.5 Hz) and the threshold with the
/// input taken on the body (2.1, 6.0e-5 m).
fn modes_surface(
    r: &mut SuiteReport,
    fluid: &str,
    file: &str,
    spec_w: f64,
) -> Result<(), SuiteError> {
    let pf = params(file, &[])?;
    let mut s = rudder_of(&pf)?;
    s.linkage.feedback_from = FeedbackFrom::Surface;
    let w = threshold_w(&pf, &s);
    push(
        r,
        "stability",
        &format!("surface threshold w, {fluid}"),
        "m",
        w,
        rel(spec_w, 0.015),
        "5 (2 digits)",
    );
    if fluid == "LD-4" {
        s.area_gradient_m = w * 1.0001;
        let e = stability::check(&pf, &s)
            .map(|x| x.least_stable())
            .unwrap_or_default();
        push(
            r,
            "stability",
            "onset frequency, LD-4",
            "Hz",
            e.hz(),
            rel(37.5, 0.01),
            "8.1",
        );
        s.linkage.input_reference = InputReference::Body;
        push(
            r,
            "stability",
            "surface threshold w, LD-4, input on body",
            "m",
            threshold_w(&pf, &s),
            rel(6.0e-5, 0.015),
            "2.1",
        );
    }
    Ok(())
}

/// The steady rod speed under the `d0 v` load (spec R1), m/s.
fn v_star(p: &Params, ru: &RudderParams, load: bool) -> f64 {
    let o = ru.orifice(p);
    let ap = ru.mechanics.area_m2;
    let d0 = if load {
        ru.mechanics.ground_damping_n_s_per_m
    } else {
        0.0
    };
    let mut v = 0.1;
    for _ in 0..100 {
        v = o.flow(
            0.5 * (p.supply_pa - p.return_pa - d0 * v / ap),
            ru.linkage.xv_max_m,
        ) / ap;
    }
    v
}

/// R1's overrides: spool commanded directly (feedback off), piston friction off (`d0` stays).
const R1_BASE: [&str; 3] = [
    "rudder.linkage.command=\"spool\"",
    "rudder.friction.coulomb_n=0",
    "rudder.friction.viscous_n_s_per_m=0",
];

/// One area gradient of R1: the run, its mean-speed window and the spec's figures
/// (500B-4, LD-4, Skydrol 5).
struct R1Case {
    /// Area gradient, m.
    w: f64,
    /// Mean-speed window start, s.
    t1: f64,
    /// Mean-speed window end, s.
    t2: f64,
    /// Run length, s.
    t_end: f64,
    /// `v*` under the `d0 v` load, mm/s.
    v: [f64; 3],
    /// Zero-load speed, mm/s.
    v0: [f64; 3],
    /// Speed ratios LD-4/500B-4 and 5/500B-4.
    ratio: [f64; 2],
}

/// Spec 7 R1's two area gradients (the quick form runs the first only).
const R1_CASES: [R1Case; 2] = [
    R1Case {
        w: 2.8e-4,
        t1: 0.07,
        t2: 0.17,
        t_end: 0.18,
        v: [96.75, 99.65, 101.00],
        v0: [97.23, 100.16, 101.53],
        ratio: [1.0300, 1.0440],
    },
    R1Case {
        w: 5e-5,
        t1: 0.2,
        t2: 0.9,
        t_end: 0.9,
        v: [17.26, 17.78, 18.04],
        v0: [17.27, 17.80, 18.06],
        ratio: [1.0303, 1.0454],
    },
];

/// R1: the open-loop spool step, three fluids, both area gradients; then the stop.
pub fn r1(r: &mut SuiteReport, opts: &SuiteOptions) -> Result<(), SuiteError> {
    for c in &R1_CASES {
        r1_gradient(r, c)?;
        if opts.quick {
            break;
        }
    }
    r1_stop(r)
}

/// R1 at one area gradient: each fluid's speeds (spec 7 R1), then the fluid ratios of the
/// reference mean speeds (within 0.1 % of 1.0300, 1.0440 or 1.0303, 1.0454).
fn r1_gradient(r: &mut SuiteReport, c: &R1Case) -> Result<(), SuiteError> {
    let wset = format!("rudder.valve.area_gradient_m={:e}", c.w);
    let mut sets: Vec<&str> = R1_BASE.to_vec();
    sets.push(&wset);
    let mut speeds = [0.0; 3];
    for (k, (fluid, file)) in FLUIDS.iter().enumerate() {
        let p = params(file, &owned(&sets))?;
        let ru = rudder_of(&p)?;
        let sc = format!("R1 w={:e} {fluid}", c.w);
        let vs = r1_fixed_point(r, &sc, &p, &ru, c.v[k], c.v0[k]);
        let run = Run::new(file, &sets, ru.linkage.xv_max_m, c.t_end);
        speeds[k] = r1_runs(r, &sc, &run, vs, c)?;
    }
    let sc = format!("R1 w={:e}", c.w);
    for (k, name) in [(1, "speed ratio LD-4/500B-4"), (2, "speed ratio 5/500B-4")] {
        let ratio = speeds[k] / speeds[0];
        push(r, &sc, name, "-", ratio, rel(c.ratio[k - 1], 0.001), "R1");
    }
    Ok(())
}

/// R1's fixed point `v*` under the `d0 v` load and the zero-load speed against the spec's
/// figures (mm/s, within 0.0051); returns `v*`, m/s.
fn r1_fixed_point(
    r: &mut SuiteReport,
    sc: &str,
    p: &Params,
    ru: &RudderParams,
    spec_v: f64,
    spec_v0: f64,
) -> f64 {
    let vs = v_star(p, ru, true);
    push(
        r,
        sc,
        "v* (fixed point)",
        "mm/s",
        vs * 1e3,
        within(spec_v, 0.0051),
        "R1",
    );
    push(
        r,
        sc,
        "zero-load speed",
        "mm/s",
        v_star(p, ru, false) * 1e3,
        within(spec_v0, 0.0051),
        "R1",
    );
    vs
}

/// R1's runs: the reference mean rod speed over the window within 0.15 % of `v*`, the
/// simplified speed within 1e-6 of `v*` from the third tick; returns the mean, m/s.
fn r1_runs(
    r: &mut SuiteReport,
    sc: &str,
    run: &Run,
    vs: f64,
    c: &R1Case,
) -> Result<f64, SuiteError> {
    let (t1, t2) = (c.t1, c.t2);
    let rec = run.go(ModelKind::Reference)?;
    let mean = (at(&rec, t2, |x| x.xr) - at(&rec, t1, |x| x.xr)) / (t2 - t1);
    push(
        r,
        sc,
        &format!("reference mean rod speed {t1}-{t2} s"),
        "mm/s",
        mean * 1e3,
        rel(vs * 1e3, 0.0015),
        "R1 (within 0.15 % of v*)",
    );
    let simp = run.go(ModelKind::Simplified)?;
    let dev = simp
        .iter()
        .filter(|x| x.t_s >= 0.013 - 1e-9 && x.t_s <= t2)
        .map(|x| (x.vm / vs - 1.0).abs())
        .fold(0.0, f64::max);
    push(
        r,
        sc,
        "simplified |v/v* - 1| from 3rd tick",
        "-",
        dev,
        Judge::AtMost(1e-6),
        "R1",
    );
    Ok(mean)
}

/// R1's stop (spec 7 R1, end): the static penetration of the dead-headed rod, 1.0143 mm
/// within 1 %, and the formula `Ap (Ps - Pr) / Kc` itself.
fn r1_stop(r: &mut SuiteReport) -> Result<(), SuiteError> {
    let p = params(LD4, &owned(&R1_BASE))?;
    let rec = Run::new(LD4, &R1_BASE, 2e-3, 0.5).go(ModelKind::Reference)?;
    let pen = rec.last().map(|x| x.xr).unwrap_or(f64::NAN) - 0.5 * p.stroke_m;
    let expect = p.area_head_m2 * (p.supply_pa - p.return_pa) / 1e7;
    push(
        r,
        "R1 stop",
        "static penetration",
        "mm",
        pen * 1e3,
        rel(1.0143, 0.01),
        "R1",
    );
    push(
        r,
        "R1 stop",
        "Ap (Ps - Pr) / Kc",
        "mm",
        expect * 1e3,
        rel(1.0143, 1e-4),
        "R1",
    );
    Ok(())
}

/// The R2 figures of one run.
struct R2 {
    t: [f64; 3],
    vmax: f64,
    plmax: f64,
    t_close: f64,
    v_zero: f64,
    pl_p2p: f64,
}

fn r2_figures(rec: &[Rec], step_s: f64, y_m: f64) -> R2 {
    let c = |f: f64| (crossing(rec, step_s, f * y_m, |x| x.xm) - step_s) * 1e3;
    let t_close = first(rec, step_s, |x| x.xv.abs() < 0.01);
    let t_peak = argmax(rec, |x| x.vm);
    let v_zero = first(rec, t_peak, |x| x.vm <= 0.0);
    R2 {
        t: [c(0.1), c(0.5), c(0.9)],
        vmax: max_over(rec, 0.0, f64::INFINITY, |x| x.vm) * 1e3,
        plmax: max_over(rec, 0.0, f64::INFINITY, |x| x.pl) * 1e-6,
        t_close: (t_close - step_s) * 1e3,
        v_zero: (v_zero - step_s) * 1e3,
        pl_p2p: p2p(rec, t_close, t_close + 0.1, |x| x.pl) * 1e-6,
    }
}

/// One R2 variant: its overrides, run lengths and the spec's figures.
struct R2Variant {
    /// `default` or `paper`.
    name: &'static str,
    /// Its `--set` overrides.
    sets: &'static [&'static str],
    /// Length of the 10 mm run, s.
    t_end: f64,
    /// Length of the to-stop run, s.
    t_stop: f64,
    /// Per fluid: t10, t50, t90 (ms), peak surface speed (mm/s), max PL (MPa), t_close,
    /// first vm zero (ms), PL p2p (MPa), to-stop t90 (ms).
    table: [[f64; 9]; 3],
    /// t90 ratios 500B-4/LD-4 and 500B-4/Skydrol 5, and their relative tolerance.
    ratios: [f64; 3],
    /// The `paper` preset (its claims are all judged; the quick form skips its to-stop runs).
    paper: bool,
}

/// Spec 7 R2's two variants: the table and the claim metrics, derived.
const R2_VARIANTS: [R2Variant; 2] = [
    R2Variant {
        name: "default",
        sets: &[],
        t_end: 0.5,
        t_stop: 0.5,
        table: [
            [12.2, 52.4, 93.9, 171.7, 2.937, 131.1, 108.4, 1.158, 167.3],
            [12.1, 50.0, 91.7, 176.6, 3.008, 126.6, 105.0, 1.582, 162.5],
            [12.0, 49.1, 90.6, 179.0, 2.962, 125.0, 103.7, 1.720, 160.3],
        ],
        ratios: [1.0249, 1.0370, 0.003],
        paper: false,
    },
    R2Variant {
        name: "paper",
        sets: &[PAPER],
        t_end: 1.0,
        t_stop: 1.6,
        table: [
            [60.7, 292.1, 525.2, 31.7, 0.822, 730.3, 659.2, 0.127, 934.1],
            [59.1, 283.3, 509.8, 32.6, 0.843, 713.2, 642.1, 0.136, 906.6],
            [58.3, 279.2, 502.4, 33.1, 0.857, 704.5, 633.8, 0.152, 893.5],
        ],
        ratios: [1.0301, 1.0439, 0.005],
        paper: true,
    },
];

/// R2: the paper's closed-loop step, three fluids, default and `paper`; the R2 traces.
pub fn r2(r: &mut SuiteReport, opts: &SuiteOptions) -> Result<Vec<(String, Vec<Rec>)>, SuiteError> {
    let mut traces = Vec::new();
    for v in &R2_VARIANTS {
        let to_stop = !opts.quick || !v.paper;
        let mut figs = Vec::new();
        for (k, (fluid, file)) in FLUIDS.iter().enumerate() {
            let (rec, f) = r2_fluid(r, v, k, fluid, file, to_stop)?;
            traces.push((format!("{} {fluid}", v.name), rec));
            figs.push(f);
        }
        let sc = format!("R2 {}", v.name);
        r2_rise_times(r, &sc, v, &figs);
        if v.paper {
            r2_paper_claims(r, &sc, &figs);
        } else {
            let h = figs[1].plmax > figs[2].plmax && figs[2].plmax > figs[0].plmax;
            holds(
                r,
                &sc,
                "max PL LD-4 > Skydrol 5 > 500B-4 (not the paper's)",
                h,
                "R2 note",
            );
        }
    }
    Ok(traces)
}

/// R2 of one fluid: the 10 mm step against the spec's table and claim metrics, then (if
/// `to_stop`) the to-stop t90; returns the run and its figures.
fn r2_fluid(
    r: &mut SuiteReport,
    v: &R2Variant,
    k: usize,
    fluid: &str,
    file: &str,
    to_stop: bool,
) -> Result<(Vec<Rec>, R2), SuiteError> {
    let p = params(file, &owned(v.sets))?;
    let rec = Run::new(file, v.sets, lever_for(&p, 0.010)?, v.t_end).go(ModelKind::Reference)?;
    let f = r2_figures(&rec, 0.010, 0.010);
    let sc = format!("R2 {} {fluid}", v.name);
    let s = &v.table[k];
    r2_table(r, &sc, &f, s);
    r2_claim_metrics(r, &sc, &f, s);
    if to_stop {
        let y = 0.017793;
        let long = Run::new(file, v.sets, 0.1714, v.t_stop).go(ModelKind::Reference)?;
        let t90 = (crossing(&long, 0.010, 0.9 * y, |x| x.xm) - 0.010) * 1e3;
        push(
            r,
            &sc,
            "to-stop (xi 0.1714) t90",
            "ms",
            t90,
            rel(s[8], 0.02),
            "R2 (2 %)",
        );
    }
    Ok((rec, f))
}

/// Spec 7 R2's table: t10/t50/t90 of `xm` within 2 %, peak surface speed and max PL
/// within 5 %.
fn r2_table(r: &mut SuiteReport, sc: &str, f: &R2, s: &[f64; 9]) {
    for (i, name) in ["t10 of xm", "t50 of xm", "t90 of xm"].iter().enumerate() {
        push(r, sc, name, "ms", f.t[i], rel(s[i], 0.02), "R2 table (2 %)");
    }
    push(
        r,
        sc,
        "peak surface speed",
        "mm/s",
        f.vmax,
        rel(s[3], 0.05),
        "R2 table (5 %)",
    );
    push(
        r,
        sc,
        "max PL",
        "MPa",
        f.plmax,
        rel(s[4], 0.05),
        "R2 table (5 %)",
    );
}

/// Spec 7 R2's claim metrics within 5 %: spool closing `t_close`, first `vm <= 0` after
/// the peak, PL peak to peak over `t_close` + 100 ms.
fn r2_claim_metrics(r: &mut SuiteReport, sc: &str, f: &R2, s: &[f64; 9]) {
    push(
        r,
        sc,
        "spool closing t_close",
        "ms",
        f.t_close,
        rel(s[5], 0.05),
        "R2 claims (5 %)",
    );
    push(
        r,
        sc,
        "first vm <= 0 after peak",
        "ms",
        f.v_zero,
        rel(s[6], 0.05),
        "R2 claims (5 %)",
    );
    push(
        r,
        sc,
        "PL p2p over t_close + 100 ms",
        "MPa",
        f.pl_p2p,
        rel(s[7], 0.05),
        "R2 claims (5 %)",
    );
}

/// Whether `g` falls strictly from 500B-4 through LD-4 to Skydrol 5.
fn descending(figs: &[R2], g: fn(&R2) -> f64) -> bool {
    g(&figs[0]) > g(&figs[1]) && g(&figs[1]) > g(&figs[2])
}

/// Spec 7 R2, pass: the rise-time ordering 500B-4 > LD-4 > Skydrol 5 and the variant's
/// t90 ratios (default 1.0249, 1.0370 within 0.3 %; `paper` 1.0301, 1.0439 within 0.5 %).
fn r2_rise_times(r: &mut SuiteReport, sc: &str, v: &R2Variant, figs: &[R2]) {
    let t90 = descending(figs, |f| f.t[2]);
    holds(
        r,
        sc,
        "rise time 500B-4 > LD-4 > Skydrol 5",
        t90,
        "R2 (paper's claim)",
    );
    let q = v.ratios;
    push(
        r,
        sc,
        "t90 ratio 500B-4/LD-4",
        "-",
        figs[0].t[2] / figs[1].t[2],
        rel(q[0], q[2]),
        "R2",
    );
    push(
        r,
        sc,
        "t90 ratio 500B-4/Skydrol 5",
        "-",
        figs[0].t[2] / figs[2].t[2],
        rel(q[1], q[2]),
        "R2",
    );
}

/// Spec 7 R2 (section 1's claims) in the `paper` preset: max PL and the PL peak to peak
/// after closing largest for Skydrol 5, `t_close` and the first `vm` zero latest for 500B-4.
fn r2_paper_claims(r: &mut SuiteReport, sc: &str, figs: &[R2]) {
    let claims = [
        (
            "max PL: Skydrol 5 > LD-4 > 500B-4",
            descending(figs, |f| -f.plmax),
        ),
        (
            "PL p2p after closing: Skydrol 5 > LD-4 > 500B-4",
            descending(figs, |f| -f.pl_p2p),
        ),
        (
            "t_close: 500B-4 latest, Skydrol 5 earliest",
            descending(figs, |f| f.t_close),
        ),
        (
            "first vm zero: 500B-4 latest, Skydrol 5 earliest",
            descending(figs, |f| f.v_zero),
        ),
    ];
    for (q, h) in claims {
        holds(r, sc, q, h, "R2 (paper's claims)");
    }
}

/// Frequency of the oscillation of `xm` over `[t0, t1]` from its upward mean crossings, Hz.
fn ring_hz(rec: &[Rec], t0: f64, t1: f64) -> f64 {
    let w: Vec<&Rec> = rec.iter().filter(|x| x.t_s >= t0 && x.t_s <= t1).collect();
    let mean = w.iter().map(|x| x.xm).sum::<f64>() / w.len().max(1) as f64;
    let ups: Vec<f64> = w
        .windows(2)
        .filter(|p| p[0].xm < mean && p[1].xm >= mean)
        .map(|p| p[1].t_s)
        .collect();
    match (ups.first(), ups.last()) {
        (Some(a), Some(b)) if ups.len() > 1 => (ups.len() - 1) as f64 / (b - a),
        _ => f64::NAN,
    }
}

/// R3's overrides: the feedback from the surface (Eq. 14 as printed), allowed although the
/// load-time check finds it unstable.
const R3_SURFACE: [&str; 2] = [
    "rudder.linkage.feedback_from=\"surface\"",
    "rudder.linkage.allow_unstable=true",
];

/// R3: the surface-feedback stability regression.
pub fn r3(r: &mut SuiteReport, opts: &SuiteOptions) -> Result<(), SuiteError> {
    let p = params(LD4, &[])?;
    let xi = lever_for(&p, 0.010)?;
    r3_unstable(r, xi)?;
    r3_paper(r, xi)?;
    if !opts.quick {
        for (w, spec) in [(6e-5, 22.0), (7e-5, 320.0)] {
            r3_near_threshold(r, xi, w, spec)?;
        }
    }
    r3_rigid(r, xi)
}

/// Spec 7 R3 at w = 2.8e-4: the surface feedback must not settle (derived: about 6 mm peak
/// to peak after 0.45 s, at about 40 Hz, the spool saturating both ways).
fn r3_unstable(r: &mut SuiteReport, xi: f64) -> Result<(), SuiteError> {
    let sc = "R3 surface w=2.8e-4";
    let rec = Run::new(LD4, &R3_SURFACE, xi, 0.5).go(ModelKind::Reference)?;
    let pp = p2p(&rec, 0.45, 0.5, |x| x.xm) * 1e3;
    push(
        r,
        sc,
        "xm p2p 0.45-0.5 s",
        "mm",
        pp,
        Judge::AtLeast(1.0),
        "R3 (must not settle; derived about 6)",
    );
    push(
        r,
        sc,
        "xm p2p 0.45-0.5 s (spec about 6)",
        "mm",
        pp,
        Judge::Report { spec: Some(6.0) },
        "R3",
    );
    push(
        r,
        sc,
        "ring frequency 0.3-0.5 s",
        "Hz",
        ring_hz(&rec, 0.3, 0.5),
        Judge::Report { spec: Some(40.0) },
        "R3 (about 40)",
    );
    let sat = rec.iter().any(|x| x.t_s > 0.3 && x.xv >= 1.0)
        && rec.iter().any(|x| x.t_s > 0.3 && x.xv <= -1.0);
    holds(r, sc, "spool saturating both ways", sat, "R3");
    Ok(())
}

/// Spec 7 R3 with the `paper` preset (w = 5e-5): it settles (derived: 10.001 mm at 1.6 s,
/// 2.3 um peak to peak residual over 1.4-1.6 s).
fn r3_paper(r: &mut SuiteReport, xi: f64) -> Result<(), SuiteError> {
    let sc = "R3 surface w=5e-5";
    let paper = Run::new(LD4, &[PAPER], xi, 1.6).go(ModelKind::Reference)?;
    let end = at(&paper, 1.6, |x| x.xm) * 1e3;
    push(r, sc, "xm at 1.6 s", "mm", end, within(10.001, 0.01), "R3");
    let res = p2p(&paper, 1.4, 1.6, |x| x.xm) * 1e6;
    push(
        r,
        sc,
        "residual p2p 1.4-1.6 s",
        "um",
        res,
        Judge::AtMost(10.0),
        "R3 (settles; derived 2.3)",
    );
    push(
        r,
        sc,
        "residual p2p 1.4-1.6 s (spec 2.3)",
        "um",
        res,
        Judge::Report { spec: Some(2.3) },
        "R3",
    );
    Ok(())
}

/// Spec 7 R3 near the threshold (full form only): the peak to peak at 1.0-1.2 s reported
/// beside the derived figure (22 um marginal at 6e-5, 0.32 mm at 7e-5), and growing at 7e-5.
fn r3_near_threshold(r: &mut SuiteReport, xi: f64, w: f64, spec: f64) -> Result<(), SuiteError> {
    let ws = format!("rudder.valve.area_gradient_m={w:e}");
    let sets = [R3_SURFACE[0], R3_SURFACE[1], ws.as_str()];
    let rec = Run::new(LD4, &sets, xi, 1.2).go(ModelKind::Reference)?;
    let late = p2p(&rec, 1.0, 1.2, |x| x.xm) * 1e6;
    push(
        r,
        &format!("R3 surface w={w:e}"),
        "xm p2p 1.0-1.2 s",
        "um",
        late,
        Judge::Report { spec: Some(spec) },
        "R3",
    );
    if w == 7e-5 {
        let grows = late > p2p(&rec, 0.8, 1.0, |x| x.xm) * 1e6;
        holds(r, "R3 surface w=7e-5", "p2p growing", grows, "R3");
    }
    Ok(())
}

/// Spec 7 R3 with rigid structure (Kb = 3.4e8, Km = 1.98e9 N/m): the surface feedback
/// settles at w = 2.8e-4.
fn r3_rigid(r: &mut SuiteReport, xi: f64) -> Result<(), SuiteError> {
    let rigid = [
        R3_SURFACE[0],
        R3_SURFACE[1],
        "rudder.body.mount_stiffness_n_per_m=3.4e8",
        "rudder.surface.link_stiffness_n_per_m=1.98e9",
    ];
    let rec = Run::new(LD4, &rigid, xi, 0.5).go(ModelKind::Reference)?;
    let pp = p2p(&rec, 0.4, 0.5, |x| x.xm) * 1e3;
    push(
        r,
        "R3 surface rigid",
        "xm p2p 0.4-0.5 s",
        "mm",
        pp,
        Judge::AtMost(0.05),
        "R3 (settles)",
    );
    Ok(())
}

/// R4: the simplified form against the reference, rod stroke `xr`.
pub fn r4(r: &mut SuiteReport) -> Result<(), SuiteError> {
    let p = params(LD4, &[])?;
    let run = Run::new(LD4, &[], lever_for(&p, 0.010)?, 0.5);
    let reff = run.go(ModelKind::Reference)?;
    let simp = run.go(ModelKind::Simplified)?;
    let y = 0.010;
    let pairs: Vec<(&Rec, &Rec)> = simp
        .iter()
        .map(|s| (s, &reff[(s.t_s / 1e-4).round() as usize]))
        .collect();
    r4_rod(r, &pairs, &simp, &reff, y);
    r4_reported(r, &pairs, &simp, &reff, y);
    Ok(())
}

/// The RMS and the largest error of the simplified `xr` against `g` of the reference at the
/// same instants, % of the step `y`.
fn r4_errors(pairs: &[(&Rec, &Rec)], g: fn(&Rec) -> f64, y: f64) -> (f64, f64) {
    let e: Vec<f64> = pairs
        .iter()
        .map(|(s, q)| (s.xr - g(q)) / y * 100.0)
        .collect();
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    (rms, e.iter().fold(0.0f64, |m, x| m.max(x.abs())))
}

/// The settling time: the last exit of `g` from +-2 % of the step `y`, s.
fn settle_s(rec: &[Rec], g: fn(&Rec) -> f64, y: f64) -> f64 {
    rec.iter()
        .rev()
        .find(|x| (g(x) - y).abs() > 0.02 * y)
        .map(|x| x.t_s)
        .unwrap_or(0.0)
}

/// Spec 7 R4, judged on the rod stroke `xr`: RMS <= 1 %, max <= 3 %, settling within 10 ms
/// (derived 0.15 %, 0.53 %, 1 ms).
fn r4_rod(r: &mut SuiteReport, pairs: &[(&Rec, &Rec)], simp: &[Rec], reff: &[Rec], y: f64) {
    let (rms, mx) = r4_errors(pairs, |x| x.xr, y);
    push(
        r,
        "R4",
        "xr RMS error",
        "% of step",
        rms,
        Judge::AtMost(1.0),
        "R4 (derived 0.15)",
    );
    push(
        r,
        "R4",
        "xr max error",
        "% of step",
        mx,
        Judge::AtMost(3.0),
        "R4 (derived 0.53)",
    );
    let ds = (settle_s(simp, |x| x.xr, y) - settle_s(reff, |x| x.xr, y)).abs() * 1e3;
    push(
        r,
        "R4",
        "settling time difference (xr)",
        "ms",
        ds,
        Judge::AtMost(10.0),
        "R4 (derived 1)",
    );
}

/// Spec 7 R4, reported, not judged: the simplified `xr` against the reference surface `xm`
/// (0.89 % RMS, 4.3 % max) and the steady PL of both forms (0.005 and 0 MPa).
fn r4_reported(r: &mut SuiteReport, pairs: &[(&Rec, &Rec)], simp: &[Rec], reff: &[Rec], y: f64) {
    let (rms_m, mx_m) = r4_errors(pairs, |x| x.xm, y);
    push(
        r,
        "R4",
        "simplified xr vs reference xm RMS",
        "% of step",
        rms_m,
        Judge::Report { spec: Some(0.89) },
        "R4",
    );
    push(
        r,
        "R4",
        "simplified xr vs reference xm max",
        "% of step",
        mx_m,
        Judge::Report { spec: Some(4.3) },
        "R4",
    );
    push(
        r,
        "R4",
        "steady PL reference",
        "MPa",
        at(reff, 0.5, |x| x.pl) * 1e-6,
        Judge::Report { spec: Some(0.005) },
        "R4",
    );
    push(
        r,
        "R4",
        "steady PL simplified",
        "MPa",
        at(simp, 0.5, |x| x.pl) * 1e-6,
        Judge::Report { spec: Some(0.0) },
        "R4",
    );
}

/// R5: the stop and the collision.
pub fn r5(r: &mut SuiteReport) -> Result<(), SuiteError> {
    let p = params(LD4, &[])?;
    let h = 0.5 * p.stroke_m;
    let run = Run::new(LD4, &[], lever_for(&p, 0.020)?, 0.5);
    let rec = run.go(ModelKind::Reference)?;
    let t_hit = r5_contact(r, &rec, h);
    r5_dead_headed(r, &rec, h, t_hit);
    let s = run.go(ModelKind::Simplified)?;
    let sl = s.last().copied().unwrap_or_default();
    let clamp = sl.xr == h && sl.p1 == p.supply_pa && sl.p2 == p.return_pa;
    holds(
        r,
        "R5 20 mm simplified",
        "clamped at stroke/2, dead-headed",
        clamp,
        "R5",
    );
    r5_short(r, h)?;
    r5_touch(r, h)
}

/// Spec 7 R5, 20 mm command: the rod meets the stop 180.0 ms after the step and the
/// penetration peaks at 1.0146 mm; returns the contact time, s.
fn r5_contact(r: &mut SuiteReport, rec: &[Rec], h: f64) -> f64 {
    let t_hit = first(rec, 0.010, |x| x.xr > h);
    push(
        r,
        "R5 20 mm",
        "contact after the step",
        "ms",
        (t_hit - 0.010) * 1e3,
        rel(180.0, 0.02),
        "R5",
    );
    push(
        r,
        "R5 20 mm",
        "peak penetration",
        "mm",
        (max_over(rec, 0.0, 1.0, |x| x.xr) - h) * 1e3,
        rel(1.0146, 0.01),
        "R5",
    );
    t_hit
}

/// Spec 7 R5, 20 mm command, dead-headed: it settles 1.0143 mm in (`Ap (Ps - Pr) / Kc`)
/// at PL 20.700 MPa, without rebound after the contact at `t_hit`, spool at `+xmax`.
fn r5_dead_headed(r: &mut SuiteReport, rec: &[Rec], h: f64, t_hit: f64) {
    let last = rec.last().copied().unwrap_or_default();
    push(
        r,
        "R5 20 mm",
        "final penetration",
        "mm",
        (last.xr - h) * 1e3,
        rel(1.0143, 0.01),
        "R5",
    );
    push(
        r,
        "R5 20 mm",
        "final PL",
        "MPa",
        last.pl * 1e-6,
        within(20.700, 0.001),
        "R5",
    );
    let stays = rec.iter().filter(|x| x.t_s > t_hit).all(|x| x.xr > h);
    holds(r, "R5 20 mm", "no rebound after contact", stays, "R5");
    holds(r, "R5 20 mm", "spool at +xmax", last.xv == 1.0, "R5");
}

/// Spec 7 R5, R2's to-stop command `xi = 0.1714 m`: stops short of the stop (max `xr`
/// 17.795 mm, no contact).
fn r5_short(r: &mut SuiteReport, h: f64) -> Result<(), SuiteError> {
    let short = Run::new(LD4, &[], 0.1714, 0.5).go(ModelKind::Reference)?;
    let mx = max_over(&short, 0.0, 1.0, |x| x.xr);
    push(
        r,
        "R5 xi 0.1714",
        "max xr",
        "mm",
        mx * 1e3,
        within(17.795, 0.002),
        "R5",
    );
    holds(r, "R5 xi 0.1714", "no contact", mx < h, "R5");
    Ok(())
}

/// Spec 7 R5, `xi = 0.1715 m`: touches the stop 224.6 ms after the step and rests 2.8 um
/// in, spool at null.
fn r5_touch(r: &mut SuiteReport, h: f64) -> Result<(), SuiteError> {
    let touch = Run::new(LD4, &[], 0.1715, 0.5).go(ModelKind::Reference)?;
    let t_t = first(&touch, 0.010, |x| x.xr > h);
    push(
        r,
        "R5 xi 0.1715",
        "touches after the step",
        "ms",
        (t_t - 0.010) * 1e3,
        rel(224.6, 0.02),
        "R5",
    );
    let tl = touch.last().copied().unwrap_or_default();
    push(
        r,
        "R5 xi 0.1715",
        "rests in the stop",
        "um",
        (tl.xr - h) * 1e6,
        within(2.8, 0.5),
        "R5",
    );
    push(
        r,
        "R5 xi 0.1715",
        "spool at null",
        "-",
        tl.xv,
        within(0.0, 0.01),
        "R5",
    );
    Ok(())
}
