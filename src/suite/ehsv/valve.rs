//! E1-E3: the valve stage alone, full form at its substep, gt-fuel's `GPF` (spec 6).

use super::{push, rel, Judge, SuiteReport};
use crate::model::valve::flapper_nozzle::{EhsvParams, FlapperNozzleValve};
use crate::model::PlantFaults;

/// The spool trace of the full form under `i(t)` (`t` at the middle of each substep), from
/// the valve `v` as given; one sample `(t_end, XS, XF)` per substep.
pub(super) fn run(mut v: FlapperNozzleValve, n: usize, i: impl Fn(f64) -> f64) -> Vec<[f64; 3]> {
    let h = v.params().substep_s;
    v.set_step(h);
    let f = PlantFaults::default();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        v.step(i((k as f64 + 0.5) * h), &f);
        out.push([(k + 1) as f64 * h, v.spool_m(), v.flapper_m()]);
    }
    out
}

fn at_rest(e: EhsvParams) -> FlapperNozzleValve {
    FlapperNozzleValve::with_params(e, e.substep_s)
}

fn no_hys(mut e: EhsvParams) -> EhsvParams {
    e.hysteresis_ma = 0.0;
    e
}

/// The first time `XS` crosses `level` (rising), interpolated, s.
pub(super) fn crossing(tr: &[[f64; 3]], level: f64) -> f64 {
    let mut prev = [0.0, f64::NAN, 0.0];
    for s in tr {
        if prev[1] < level && s[1] >= level {
            return prev[0] + (level - prev[1]) / (s[1] - prev[1]) * (s[0] - prev[0]);
        }
        prev = *s;
    }
    f64::NAN
}

/// The current at which a ramp of `rate` mA/s from rest first moves the spool, mA.
fn breakaway_ma(e: EhsvParams, rate: f64, to_ma: f64) -> f64 {
    let n = (to_ma / rate / e.substep_s) as usize;
    let tr = run(at_rest(e), n, |t| rate * t);
    tr.iter()
        .find(|s| s[1] != 0.0)
        .map(|s| rate * s[0])
        .unwrap_or(f64::NAN)
}

/// `XS` where a +-12 mA triangle of `hz` crosses 0 mA falling, after one period, um.
fn triangle_at_zero_um(e: EhsvParams, hz: f64) -> f64 {
    let per = 1.0 / hz;
    let tri = move |t: f64| {
        let ph = (t / per).fract();
        12.0 * if ph < 0.25 {
            4.0 * ph
        } else if ph < 0.75 {
            2.0 - 4.0 * ph
        } else {
            4.0 * ph - 4.0
        }
    };
    let n = (1.5 * per / e.substep_s).round() as usize;
    let tr = run(at_rest(e), n, tri);
    // the falling zero crossing of the second half period: t = 1.5 periods (end of run)
    tr.last().map(|s| s[1] * 1e6).unwrap_or(f64::NAN)
}

/// E1: static gain, breakaway threshold, triangle loop width.
pub(super) fn e1(r: &mut SuiteReport, e: EhsvParams, quick: bool) {
    let mut off = no_hys(e);
    (off.spool_fs_n, off.spool_fd_n) = (0.0, 0.0);
    let tr = run(at_rest(off), 5000, |_| 10.0);
    let gain = tr.last().map(|s| s[1] / 10.0 * 1e6).unwrap_or(f64::NAN);
    push(
        r,
        "E1",
        "static gain, friction off (50 ms at 10 mA)",
        "um/mA",
        gain,
        rel(25.0, 1e-9),
    );
    let th = breakaway_ma(no_hys(e), 0.2, 0.2);
    push(
        r,
        "E1",
        "breakaway, 0.2 mA/s ramp from rest, hys 0",
        "mA",
        th,
        rel(0.0553, 0.02),
    );
    let th = breakaway_ma(e, 0.2, 0.3);
    push(
        r,
        "E1",
        "breakaway from rest, hys 0.05",
        "mA",
        th,
        rel(0.1053, 0.02),
    );
    let hz = [(1.0, 4.244), (0.05, 2.057)];
    for (f, spec) in hz.iter().take(if quick { 1 } else { 2 }) {
        let x = triangle_at_zero_um(e, *f).abs();
        let q = format!("XS at i = 0 (falling), +-12 mA triangle {f} Hz, hys 0.05");
        push(r, "E1", &q, "um", x, rel(*spec, 0.02));
    }
}

/// E2: steps (linear and flapper on its stop) and the small-signal response.
pub(super) fn e2(r: &mut SuiteReport, e: EhsvParams) {
    for (hys, fin_mm) in [(0.0, 0.2493), (0.05, 0.2481)] {
        let mut p = e;
        p.hysteresis_ma = hys;
        // a step from a held 0 mA: the play sits at 0, so the rise loses hys (spec 2.1; a
        // fresh valve's play would start at the first input, 10 mA, and lose nothing)
        let mut v = at_rest(p);
        v.set_rest_state(0.0, 0.0);
        let tr = run(v, 5000, |_| 10.0);
        let end = tr.last().map(|s| s[1]).unwrap_or(f64::NAN);
        let scen = format!("E2 0 -> 10 mA, hys {hys}");
        push(r, &scen, "final XS", "mm", end * 1e3, rel(fin_mm, 0.01));
        push(
            r,
            &scen,
            "t10",
            "ms",
            crossing(&tr, 0.1 * end) * 1e3,
            rel(0.44, 0.01),
        );
        push(
            r,
            &scen,
            "t90",
            "ms",
            crossing(&tr, 0.9 * end) * 1e3,
            rel(4.13, 0.01),
        );
    }
    let big = |p: EhsvParams| {
        let mut v = at_rest(p);
        v.set_rest_state(-0.30e-3, -12.0);
        run(v, 5000, |_| 12.0)
    };
    let p = no_hys(e);
    let tr = big(p);
    let end = tr.last().map(|s| s[1]).unwrap_or(f64::NAN);
    push(
        r,
        "E2 -12 -> +12 mA",
        "final XS",
        "mm",
        end * 1e3,
        rel(0.2993, 0.01),
    );
    push(
        r,
        "E2 -12 -> +12 mA",
        "t to 80 % of final",
        "ms",
        crossing(&tr, 0.8 * end) * 1e3,
        rel(4.16, 0.01),
    );
    let mut s = p;
    (s.xf_max_m, s.gpf_pa_per_m) = (30e-6, 6.3e6 / 30e-6);
    let tr = big(s);
    let end = tr.last().map(|s| s[1]).unwrap_or(f64::NAN);
    let on_stop = tr.iter().filter(|x| x[2].abs() >= s.xf_max_m).count() as f64 * s.substep_s;
    let scen = "E2 -12 -> +12 mA, XFM 30 um";
    push(
        r,
        scen,
        "time on the flapper stop",
        "ms",
        on_stop * 1e3,
        rel(1.91, 0.02),
    );
    push(r, scen, "final XS", "mm", end * 1e3, rel(0.2997, 0.01));
    push(
        r,
        scen,
        "t to 80 % of final",
        "ms",
        crossing(&tr, 0.8 * end) * 1e3,
        rel(4.85, 0.01),
    );
    let mut lin = p;
    (lin.spool_fs_n, lin.spool_fd_n) = (0.0, 0.0);
    for (hz, g, ph) in [
        (10.0, 0.994, -6.9),
        (50.0, 0.883, -32.1),
        (100.0, 0.686, -54.8),
        (200.0, 0.431, -81.2),
    ] {
        let (gain, phase) = response(lin, hz);
        let scen = format!("E2 small signal {hz} Hz");
        push(r, &scen, "|XS/i| / (GM/KW)", "-", gain, rel(g, 0.01));
        push(r, &scen, "phase", "deg", phase, rel(ph, 0.01));
    }
}

/// Gain over `GM/KW` and phase (deg) of a 0.5 mA sine at `hz`, projected over 10 periods.
fn response(e: EhsvParams, hz: f64) -> (f64, f64) {
    let (amp, w) = (0.5, 2.0 * std::f64::consts::PI * hz);
    let per = (1.0 / hz / e.substep_s).round() as usize;
    let settle = per * ((0.05 * hz).ceil() as usize);
    let tr = run(at_rest(e), settle + 10 * per, |t| amp * (w * t).sin());
    let (mut c, mut s) = (0.0, 0.0);
    for x in &tr[settle..] {
        c += x[1] * (w * x[0]).cos();
        s += x[1] * (w * x[0]).sin();
    }
    let n = (10 * per) as f64;
    let (re, im) = (2.0 * s / n, 2.0 * c / n);
    let g = (re * re + im * im).sqrt() / (amp * e.gm_n_per_ma / e.kw_n_per_m);
    (g, im.atan2(re).to_degrees())
}

/// E3: contamination sweep (threshold, settled XS, tau_sv in both readings; K_intas = 1).
pub(super) fn e3(r: &mut SuiteReport, e: EhsvParams) {
    let rows = [
        (0.0, 0.055, 0.2493, 1.919, 1.92),
        (0.5, 0.111, 0.2486, 1.921, 3.84),
        (0.8, 0.277, 0.2465, 1.926, 9.60),
        (0.9, 0.553, 0.2431, 1.935, 19.2),
    ];
    for (k, th, xs, tau_d, tau_u) in rows {
        let mut p = no_hys(e);
        p.k_intas = k;
        let scen = format!("E3 K_intas {k}");
        let got = breakaway_ma(p, 1.0, 2.0 * th);
        push(
            r,
            &scen,
            "breakaway, 1 mA/s ramp from rest",
            "mA",
            got,
            rel(th, 0.02),
        );
        let tr = run(at_rest(p), 20_000, |_| 10.0);
        let end = tr.last().map(|s| s[1] * 1e3).unwrap_or(f64::NAN);
        push(r, &scen, "settled XS, 0 -> 10 mA", "mm", end, rel(xs, 0.01));
        push(
            r,
            &scen,
            "tau_sv (u on damping)",
            "ms",
            p.tau_sv_s(k) * 1e3,
            rel(tau_d, 0.01),
        );
        p.intas_on_damping = false;
        let tr = run(at_rest(p), 20_000, |_| 10.0);
        let end2 = tr.last().map(|s| s[1] * 1e3).unwrap_or(f64::NAN);
        push(
            r,
            &scen,
            "settled XS, drive-only reading",
            "mm",
            end2,
            rel(xs, 0.01),
        );
        push(
            r,
            &scen,
            "tau_sv (drive only)",
            "ms",
            p.tau_sv_s(k) * 1e3,
            rel(tau_u, 0.01),
        );
    }
    let mut p = no_hys(e);
    p.k_intas = 1.0;
    let tr = run(at_rest(p), 5000, |_| 12.0);
    let moved = tr.iter().any(|s| s[1] != 0.0);
    push(
        r,
        "E3 K_intas 1",
        "spool never moves (12 mA, 50 ms)",
        "-",
        f64::from(!moved),
        Judge::Holds(!moved),
    );
}
