//! The checks of suite `onoff`, scenario by scenario (spec 003 section 6).

use super::sim::{self, Sample};
use crate::model::{Params, PlantInputs, PwmCommand};
use crate::suite::{Check, Judge, SuiteError, SuiteReport};

const SPEC: &str = "spec 003 6";
const MS: i64 = 1_000_000;

fn rel(spec: f64, rel: f64) -> Judge {
    Judge::Relative { spec, rel }
}

fn push(r: &mut SuiteReport, sc: &str, q: &str, unit: &str, ours: f64, j: Judge, src: &str) {
    r.checks.push(Check::new(sc, q, unit, ours, j).source(src));
}

/// S1: hold, steady states, float.
pub fn s1(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    let src = &format!("{SPEC} S1, derived");
    s1_hold(r, p, src);
    s1_steady(r, p, 1, (25.342, 27.430), src);
    s1_steady(r, p, 2, (-24.798, 24.586), src);
    s1_float(r, p, src);
    Ok(())
}

/// S1 hold: both valves off for 0.2 s, P1 stays at rest and the piston does not move.
fn s1_hold(r: &mut SuiteReport, p: &Params, src: &str) {
    let s = sim::run(p, 0.2, sim::pulse(p, 0, 0, 0));
    let last = s[s.len() - 1];
    push(
        r,
        "S1 hold",
        "P1 at rest",
        "bar g",
        last.p1_bar,
        Judge::Within {
            spec: 26.0,
            abs: 1e-6,
        },
        src,
    );
    push(
        r,
        "S1 hold",
        "|x| after 0.2 s",
        "mm",
        last.x_m.abs() * 1e3,
        Judge::AtMost(0.0),
        src,
    );
}

/// S1 valve `valve` on: the steady velocity (mm/s) and P1 (bar g) against the spec's pair
/// `spec`, each within 0.1 %.
fn s1_steady(r: &mut SuiteReport, p: &Params, valve: u32, spec: (f64, f64), src: &str) {
    let sc = &format!("S1 valve {valve} on");
    let (v, p1) = sim::steady(p, valve);
    push(
        r,
        sc,
        "steady velocity",
        "mm/s",
        v * 1e3,
        rel(spec.0, 0.001),
        src,
    );
    push(r, sc, "steady P1", "bar g", p1, rel(spec.1, 0.001), src);
}

/// The last sample of 0.5 s with valve bits `bits` under a 200 N external load.
fn under_load(p: &Params, bits: u32) -> Sample {
    let rest = PlantInputs::at_rest(p);
    let s = sim::run(p, 0.5, move |_, _| PlantInputs {
        valve_bits: bits,
        load_n: 200.0,
        ..rest
    });
    s[s.len() - 1]
}

/// S1 float: both on; under an external load the piston moves (held, it would not).
fn s1_float(r: &mut SuiteReport, p: &Params, src: &str) {
    let (float, hold) = (under_load(p, 3), under_load(p, 0));
    let between = float.p1_bar > 0.0 && float.p1_bar < 52.0;
    push(
        r,
        "S1 float",
        "P1 between reservoir and supply",
        "-",
        f64::from(u8::from(between)),
        Judge::Holds(between),
        src,
    );
    let free = float.v_m_s.abs() > 1e-3 && hold.v_m_s == 0.0;
    push(
        r,
        "S1 float",
        "velocity at 0.5 s under 200 N (held: 0)",
        "mm/s",
        float.v_m_s * 1e3,
        Judge::Holds(free),
        src,
    );
}

const S2_MS: [f64; 12] = [
    2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0,
];
const S2_X: [f64; 12] = [
    0.0, 0.0, 0.052, 0.094, 0.112, 0.140, 0.177, 0.310, 0.426, 0.710, 1.213, 2.472,
];
const S2_X227: [f64; 12] = [
    0.0, 0.0, 0.052, 0.094, 0.113, 0.141, 0.175, 0.306, 0.436, 0.708, 1.215, 2.475,
];
const S2_PEAK: [f64; 12] = [
    26.00, 26.45, 27.70, 28.40, 28.97, 29.74, 29.99, 29.99, 29.99, 29.99, 29.99, 29.99,
];

/// A pulse of bits `b` from 10 ms lasting `ms`, run to 0.4 s.
pub fn pulse_run(p: &Params, b: u32, ms: f64) -> Vec<Sample> {
    let off = 10 * MS + (ms * 1e6).round() as i64;
    sim::run(p, 0.4, sim::pulse(p, b, 10 * MS, off))
}

fn x_check(r: &mut SuiteReport, sc: &str, q: &str, ours_mm: f64, spec_mm: f64) {
    let j = if spec_mm == 0.0 {
        Judge::Within {
            spec: 0.0,
            abs: 1e-6,
        }
    } else {
        rel(spec_mm, 0.02)
    };
    push(r, sc, q, "mm", ours_mm, j, &format!("{SPEC} S2, derived"));
}

/// S2: single extension pulses, both mass readings; the paper's pulse-length statement.
pub fn s2(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    let p227 = sim::params_at(1e-5, &["cylinder.mass_kg=22.7"])?;
    let finals: Vec<f64> = S2_MS
        .into_iter()
        .enumerate()
        .map(|(i, ms)| s2_pulse(r, p, &p227, i, ms))
        .collect();
    s2_linearity(r, &finals);
    s2_after_closing(r, p);
    mass_readings(r)
}

/// S2 pulse `i` of `S2_MS` (`ms` long): its final x and peak P1 against the spec, and its
/// final x at 22.7 kg (`p227`) where the spec gives a different figure; returns the final x,
/// mm.
fn s2_pulse(r: &mut SuiteReport, p: &Params, p227: &Params, i: usize, ms: f64) -> f64 {
    let s = pulse_run(p, 1, ms);
    let x = s[s.len() - 1].x_m * 1e3;
    x_check(r, &format!("S2 {ms} ms"), "final x", x, S2_X[i]);
    let peak = s.iter().map(|q| q.p1_bar).fold(f64::MIN, f64::max);
    push(
        r,
        &format!("S2 {ms} ms"),
        "peak P1",
        "bar g",
        peak,
        rel(S2_PEAK[i], 0.01),
        &format!("{SPEC} S2, derived"),
    );
    if S2_X227[i] != S2_X[i] {
        let s = pulse_run(p227, 1, ms);
        x_check(
            r,
            &format!("S2 {ms} ms, 22.7 kg"),
            "final x",
            s[s.len() - 1].x_m * 1e3,
            S2_X227[i],
        );
    }
    x
}

/// The paper's Fig. 11-12 on the final positions `finals_mm` of the `S2_MS` pulses: linear
/// in pulse length for long pulses (slope = the steady speed), not for short ones (mass not
/// yet at constant velocity).
fn s2_linearity(r: &mut SuiteReport, finals_mm: &[f64]) {
    let slope = (finals_mm[11] - finals_mm[10]) / 50.0 * 1e3; // mm/s
    let linear = (slope - 25.342).abs() < 0.02 * 25.342;
    push(
        r,
        "S2 paper Fig. 11",
        "long pulses linear: slope 50-100 ms",
        "mm/s",
        slope,
        Judge::Holds(linear),
        "paper Sec. 4 (Fig. 11)",
    );
    let short = finals_mm[6] / (10.0 - 2.0) * 1e3;
    let nonlinear = (short - slope).abs() > 0.1 * slope;
    push(
        r,
        "S2 paper Fig. 12",
        "short pulses not: x/(T_on - 2 ms) at 10 ms",
        "mm/s",
        short,
        Judge::Holds(nonlinear),
        "paper Sec. 4 (Fig. 12)",
    );
}

/// S2 50 ms pulse after valve 1 closes: the back-swing and the lowest P1, both reported.
fn s2_after_closing(r: &mut SuiteReport, p: &Params) {
    let s = pulse_run(p, 1, 50.0);
    let peak_x = s.iter().map(|q| q.x_m).fold(f64::MIN, f64::max);
    push(
        r,
        "S2 50 ms",
        "back-swing",
        "mm",
        (peak_x - s[s.len() - 1].x_m) * 1e3,
        Judge::Report { spec: Some(0.044) },
        &format!("{SPEC} S2, derived"),
    );
    let min_after = s
        .iter()
        .filter(|q| q.t_ns > 60 * MS)
        .map(|q| q.p1_bar)
        .fold(f64::MAX, f64::min);
    push(
        r,
        "S2 50 ms",
        "min P1 after closing",
        "bar g",
        min_after,
        Judge::Report { spec: None },
        "spec S2: 22.3-24.6 for 10-100 ms",
    );
}

/// The P1 ringing frequency while valve 1 is open: the inverse of the time between the first
/// two local maxima of `P1` after the poppet is fully open (`from_ns`) and before `to_ns`.
fn ringing_hz(s: &[Sample], from_ns: i64, to_ns: i64) -> f64 {
    let w: Vec<&Sample> = s
        .iter()
        .filter(|q| q.t_ns >= from_ns && q.t_ns <= to_ns)
        .collect();
    let peaks: Vec<i64> = w
        .windows(3)
        .filter(|q| q[1].p1_bar > q[0].p1_bar && q[1].p1_bar >= q[2].p1_bar)
        .map(|q| q[1].t_ns)
        .collect();
    match peaks.as_slice() {
        [a, b, ..] => 1e9 / (b - a) as f64,
        _ => f64::NAN,
    }
}

/// The mass question (spec 1.1, S2): the three readings of the moving mass side by side on
/// the 50 ms pulse, the figures that would tell them apart in the paper's Fig. 9-10 (the
/// pressure ringing frequency and the back-swing; the final position barely changes).
fn mass_readings(r: &mut SuiteReport) -> Result<(), SuiteError> {
    for (kg, natural_hz) in [(1.9, 151.65), (22.7, 43.87), (24.6, 42.15)] {
        let p = sim::params_at(1e-5, &[&format!("cylinder.mass_kg={kg}")])?;
        let s = pulse_run(&p, 1, 50.0);
        let sc = format!("S2 50 ms, mass {kg} kg");
        // valve 1 fully open from 10 + 4 + 2 ms, closing from 60 + 2 ms
        let hz = ringing_hz(&s, 16 * MS, 62 * MS);
        push(
            r,
            &sc,
            "P1 ringing, valve open (spec: undamped natural)",
            "Hz",
            hz,
            Judge::Report {
                spec: Some(natural_hz),
            },
            "spec 003 2.4, derived",
        );
        let peak_x = s.iter().map(|q| q.x_m).fold(f64::MIN, f64::max);
        let back = (peak_x - s[s.len() - 1].x_m) * 1e3;
        push(
            r,
            &sc,
            "back-swing",
            "mm",
            back,
            Judge::Report {
                spec: (kg == 24.6).then_some(0.044),
            },
            match kg {
                1.9 => "spec S2: none at 1.9 kg",
                24.6 => "spec 003 6 S2, derived",
                _ => "-",
            },
        );
    }
    Ok(())
}

/// S3: single retraction pulses.
pub fn s3(r: &mut SuiteReport, p: &Params) {
    let src = &format!("{SPEC} S3, derived");
    for (ms, spec) in [(10.0, -0.172), (50.0, -1.187), (100.0, -2.418)] {
        let s = pulse_run(p, 2, ms);
        push(
            r,
            &format!("S3 {ms} ms"),
            "final x",
            "mm",
            s[s.len() - 1].x_m * 1e3,
            rel(spec, 0.02),
            src,
        );
        if ms == 50.0 {
            let min = s.iter().map(|q| q.p1_bar).fold(f64::MAX, f64::min);
            push(
                r,
                "S3 50 ms",
                "lowest P1",
                "bar g",
                min,
                Judge::Report { spec: Some(22.07) },
                src,
            );
        }
    }
}

/// S4: sensitivity to supply pressure and orifice turns; the paper's monotone statements.
pub fn s4(r: &mut SuiteReport) -> Result<(), SuiteError> {
    let src = &format!("{SPEC} S4, derived");
    let mut travel = Vec::new();
    for (bar, spec) in [(35.0, 18.99), (52.0, 25.34), (70.0, 31.39)] {
        let ps = format!("pressure.supply_pa={:e}", bar * 1e5 + sim::P_AMB);
        let sc = &format!("S4 Ps {bar} bar");
        travel.push(s4_case(r, sc, &[&ps], spec, src)?);
    }
    farther_per_pulse(r, "13", "higher Ps", &travel);
    let mut travel = Vec::new();
    for (n, spec) in [(0.25, 25.34), (0.5, 45.91), (0.75, 56.80), (1.0, 61.36)] {
        let (a, b) = (
            format!("orifice.turns_1={n}"),
            format!("orifice.turns_2={n}"),
        );
        let sc = &format!("S4 N {n} turns");
        travel.push(s4_case(r, sc, &[&a, &b], spec, src)?);
    }
    farther_per_pulse(r, "14", "more turns", &travel);
    Ok(())
}

/// One S4 case, the parameter set with overrides `sets`: its steady velocity with valve 1 on
/// against `spec_mm_s` (1 %); returns the final x (m) of a 20 ms pulse.
fn s4_case(
    r: &mut SuiteReport,
    sc: &str,
    sets: &[&str],
    spec_mm_s: f64,
    src: &str,
) -> Result<f64, SuiteError> {
    let p = sim::params_at(1e-5, sets)?;
    let (v, _) = sim::steady(&p, 1);
    push(
        r,
        sc,
        "steady velocity",
        "mm/s",
        v * 1e3,
        rel(spec_mm_s, 0.01),
        src,
    );
    let s = pulse_run(&p, 1, 20.0);
    Ok(s[s.len() - 1].x_m)
}

/// The paper's Fig. `fig` statement that a 20 ms pulse goes farther with each step of a
/// sweep (`more`: what grows): holds when the final positions `travel_m` strictly rise.
fn farther_per_pulse(r: &mut SuiteReport, fig: &str, more: &str, travel_m: &[f64]) {
    let up = travel_m.windows(2).all(|w| w[1] > w[0]);
    push(
        r,
        &format!("S4 paper Fig. {fig}"),
        &format!("{more}, farther per 20 ms pulse"),
        "mm",
        travel_m[travel_m.len() - 1] * 1e3,
        Judge::Holds(up),
        &format!("paper Sec. 4 (Fig. {fig})"),
    );
}

/// S5 duties, %.
pub const S5_DUTY: [f64; 12] = [
    5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 95.0, 100.0,
];
const S5_V: [f64; 12] = [
    0.0, 0.453, 3.438, 5.711, 8.114, 10.593, 13.149, 15.787, 18.453, 21.040, 22.368, 25.342,
];
const S5_D: [f64; 12] = [
    0.0, 0.009, 0.073, 0.211, 0.276, 0.313, 0.314, 0.280, 0.224, 0.179, 0.126, 0.004,
];

/// The S5 figures of one 33 Hz run from t_0 = 10 ms: (v_avg m/s, D m).
pub fn pwm_figures(p: &Params, cmd: impl FnMut(i64, &Sample) -> PlantInputs) -> (f64, f64) {
    let period: f64 = 1e9 / 33.0;
    let t0 = 10 * MS;
    let ta = t0 + (3.0 * period).round() as i64;
    let tb = t0 + (15.0 * period).round() as i64;
    let s = sim::run(p, tb as f64 * 1e-9 + 1e-4, cmd);
    sim::slope_and_fluctuation(&s, ta, tb)
}

fn descriptor(duty: f64) -> PwmCommand {
    PwmCommand {
        duty,
        hz: 33.0,
        direction: 1,
        phase: 0.0,
    }
}

/// The velocity reached with valve 1 on, mm/s (S1's figure), that S5 judges against.
const S5_VMAX_MM_S: f64 = 25.342;

/// S5: the duty sweep at 33 Hz; the paper's fluctuation statement.
pub fn s5(r: &mut SuiteReport, p: &Params) {
    let src = &format!("{SPEC} S5, derived");
    let mut ds = Vec::new();
    let mut vs = Vec::new();
    for (i, duty) in S5_DUTY.into_iter().enumerate() {
        let (v, d_um) = s5_duty(r, p, i, duty, src);
        ds.push(d_um);
        vs.push(v);
    }
    s5_paper(r, &vs, &ds);
}

/// S5 duty `i` of `S5_DUTY` (`duty` %): its v_avg and fluctuation D against the spec; returns
/// (v_avg m/s, D um).
fn s5_duty(r: &mut SuiteReport, p: &Params, i: usize, duty: f64, src: &str) -> (f64, f64) {
    let (v, d) = pwm_figures(p, sim::pwm_from(p, 10 * MS, descriptor(duty / 100.0)));
    let sc = format!("S5 {duty} %");
    push(
        r,
        &sc,
        "v_avg",
        "mm/s",
        v * 1e3,
        Judge::Within {
            spec: S5_V[i],
            abs: 0.02 * S5_VMAX_MM_S,
        },
        src,
    );
    let d_um = d * 1e6;
    let tol = (0.1 * S5_D[i] * 1e3).max(2.0);
    push(
        r,
        &sc,
        "fluctuation D",
        "um",
        d_um,
        Judge::Within {
            spec: S5_D[i] * 1e3,
            abs: tol,
        },
        src,
    );
    (v, d_um)
}

/// The paper's statements on the S5 sweep (Fig. 16-17), from its v_avg `vs_m_s` and
/// fluctuations `ds_um`, one per duty of `S5_DUTY`.
fn s5_paper(r: &mut SuiteReport, vs_m_s: &[f64], ds_um: &[f64]) {
    let up = vs_m_s.windows(2).all(|w| w[1] >= w[0]);
    push(
        r,
        "S5 paper Fig. 16",
        "v_avg rises with duty",
        "-",
        f64::from(u8::from(up)),
        Judge::Holds(up),
        "paper Sec. 4 (Fig. 16)",
    );
    let imax = ds_um
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    let mid = (40.0..=70.0).contains(&S5_DUTY[imax]);
    push(
        r,
        "S5 paper Fig. 17",
        "D greatest in the middle range: duty of max D",
        "%",
        S5_DUTY[imax],
        Judge::Holds(mid),
        "paper Sec. 4 (Fig. 17)",
    );
    push(
        r,
        "S5 paper Fig. 16",
        "v(90 %)/v_max (paper: max above 80 %)",
        "-",
        vs_m_s[9] * 1e3 / S5_VMAX_MM_S,
        Judge::Report { spec: Some(1.0) },
        "paper Sec. 4; not reproduced (spec S5)",
    );
}

/// S6: raw bits at 1 kHz quantise the duty to 1/30, the descriptor does not.
pub fn s6(r: &mut SuiteReport, p: &Params) {
    let src = &format!("{SPEC} S6");
    let duties = [0.400, 0.405, 0.410, 0.415, 0.420, 0.425, 0.430];
    let raw: Vec<f64> = duties
        .iter()
        .map(|&d| pwm_figures(p, sim::raw_pwm_from(p, 10 * MS, d, 30)).0)
        .collect();
    let desc: Vec<f64> = duties
        .iter()
        .map(|&d| pwm_figures(p, sim::pwm_from(p, 10 * MS, descriptor(d))).0)
        .collect();
    let distinct = |v: &[f64]| 1 + v.windows(2).filter(|w| w[1] != w[0]).count();
    let raw_steps = distinct(&raw);
    push(
        r,
        "S6 raw bits",
        "distinct v_avg over duty 40.0-43.0 %",
        "-",
        raw_steps as f64,
        Judge::AtMost(2.0),
        src,
    );
    let rising = desc.windows(2).all(|w| w[1] > w[0]);
    push(
        r,
        "S6 descriptor",
        "v_avg strictly rising over 40.0-43.0 %",
        "-",
        distinct(&desc) as f64,
        Judge::Holds(rising),
        src,
    );
    let step = pwm_figures(p, sim::raw_pwm_from(p, 10 * MS, 13.0 / 30.0, 30)).0
        - pwm_figures(p, sim::raw_pwm_from(p, 10 * MS, 12.0 / 30.0, 30)).0;
    push(
        r,
        "S6 raw bits",
        "velocity step per 1/30 duty",
        "mm/s",
        step * 1e3,
        Judge::Relative {
            spec: 0.84,
            rel: 0.05,
        },
        src,
    );
}

/// S7: the closed loop, three controller settings.
pub fn s7(r: &mut SuiteReport, p: &Params) {
    let src = &format!("{SPEC} S7, derived");
    s7_dead_band_100um(r, p, src);
    s7_dead_band_50um(r, p, src);
    s7_no_offset(r, p, src);
}

/// The target of S7's closed loop, m.
const S7_TARGET_M: f64 = 0.01;

/// The spec's S7 "error", xa - r at the end of the run `s` (negative: short of the target), um.
fn s7_error_um(s: &[Sample]) -> f64 {
    (s[s.len() - 1].x_m - S7_TARGET_M) * 1e6
}

/// S7, dead band 0.1 mm: when the rod enters +-0.2 mm of the target, and the error at 1.5 s.
fn s7_dead_band_100um(r: &mut SuiteReport, p: &Params, src: &str) {
    let s = sim::closed_loop(p, 1.5, S7_TARGET_M, 1e-4, 0.2);
    let enter = s
        .iter()
        .find(|q| q.t_ns > 10 * MS && (q.x_m - S7_TARGET_M).abs() <= 2e-4)
        .map_or(f64::NAN, Sample::t_s);
    push(
        r,
        "S7 db 0.1 mm",
        "enters +-0.2 mm",
        "s",
        enter,
        rel(0.803, 0.02),
        src,
    );
    push(
        r,
        "S7 db 0.1 mm",
        "xa - r at 1.5 s",
        "um",
        s7_error_um(&s),
        rel(-68.0, 0.02),
        src,
    );
}

/// S7, dead band 0.05 mm: the error at 1.5 s and the peak overshoot.
fn s7_dead_band_50um(r: &mut SuiteReport, p: &Params, src: &str) {
    let s = sim::closed_loop(p, 1.5, S7_TARGET_M, 5e-5, 0.2);
    push(
        r,
        "S7 db 0.05 mm",
        "xa - r at 1.5 s",
        "um",
        s7_error_um(&s),
        rel(46.6, 0.02),
        src,
    );
    let over = s
        .iter()
        .map(|q| q.x_m - S7_TARGET_M)
        .fold(f64::MIN, f64::max)
        * 1e6;
    push(
        r,
        "S7 db 0.05 mm",
        "peak overshoot",
        "um",
        over,
        rel(61.6, 0.02),
        src,
    );
}

/// S7 without the duty offset: the rod creeps, its error at 1.5 s.
fn s7_no_offset(r: &mut SuiteReport, p: &Params, src: &str) {
    let s = sim::closed_loop(p, 1.5, S7_TARGET_M, 1e-4, 0.0);
    push(
        r,
        "S7 no offset",
        "xa - r at 1.5 s (creeps)",
        "mm",
        s7_error_um(&s) * 1e-3,
        rel(-0.96, 0.02),
        src,
    );
}

/// Spec section 3: the real-time step (RK4 at 100 us) against a fine one.
pub fn step_size(r: &mut SuiteReport, quick: bool) -> Result<(), SuiteError> {
    let fine_h = if quick { 1e-5 } else { 1e-6 };
    let src = &format!("spec 003 3 (against {} us)", fine_h * 1e6);
    let fine = sim::params_at(fine_h, &[])?;
    let rt = sim::params_at(1e-4, &[])?;
    let end = |p: &Params, pwm: bool| {
        let s = if pwm {
            let t_end = 10e-3 + 15.0 / 33.0;
            sim::run(p, t_end, sim::pwm_from(p, 10 * MS, descriptor(0.4)))
        } else {
            pulse_run(p, 1, 50.0)
        };
        s[s.len() - 1].x_m
    };
    let e_pulse = (end(&rt, false) - end(&fine, false)).abs() * 1e6;
    push(
        r,
        "step 100 us",
        "50 ms pulse: final x error",
        "um",
        e_pulse,
        Judge::AtMost(1.0),
        src,
    );
    let e_pwm = (end(&rt, true) - end(&fine, true)).abs() * 1e6;
    push(
        r,
        "step 100 us",
        "15 periods 40 %: final x error",
        "um",
        e_pwm,
        Judge::AtMost(10.0),
        src,
    );
    Ok(())
}
