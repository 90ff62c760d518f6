//! E4-E7 and E9: thesis mode in closed loop (spec 2.4: `i_k = GAP e_k + GAI I_k`, sampled at
//! the exact tick instants, held over the tick, anti-windup `|GAI I| <= CorM`).

use super::{push, rel, Judge, SuiteError, SuiteReport};
use crate::model::ehsv_thesis::ThesisModel;
use crate::model::sensors::Backlash;
use crate::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs};

/// One sample of a closed-loop run: time, jack (relative to the start), velocity, spool,
/// flapper, current, P12.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Sample {
    /// Time, s.
    pub t: f64,
    /// Jack position from the start, m.
    pub xj: f64,
    /// Jack velocity, m/s.
    pub vj: f64,
    /// Spool, m.
    pub xs: f64,
    /// Flapper, m.
    pub xf: f64,
    /// Current command, mA.
    pub i: f64,
    /// Load pressure, Pa.
    pub p12: f64,
}

/// A closed-loop case.
#[derive(Clone, Copy)]
pub(super) struct Case<'a> {
    pub kind: ModelKind,
    pub hys_ma: f64,
    pub gai: f64,
    pub backlash_m: f64,
    pub seconds: f64,
    pub cmd: &'a dyn Fn(f64) -> f64,
    pub load: &'a dyn Fn(f64) -> f64,
    /// Start at rest here (m from the initial position; the integral at 0).
    pub start_m: f64,
}

const GAP: f64 = 2000.0;
const TICK: f64 = 1e-3;

/// Runs a case; samples at every substep (reference) or tick (real-time form).
pub(super) fn closed_loop(p: &Params, c: &Case<'_>) -> Vec<Sample> {
    let mut p = p.clone();
    if let Some(s) = p.ehsv.as_mut() {
        s.valve.hysteresis_ma = c.hys_ma;
    }
    let mut m = ThesisModel::new(c.kind, &p);
    let x0 = 0.5 * p.stroke_m;
    let inputs = PlantInputs::at_rest(&p);
    m.reset(&InitialState::at(x0 + c.start_m), &inputs);
    let cor = m.valve().params().cor_max_ma;
    let (sub, h) = match c.kind {
        ModelKind::Reference => {
            let h = m.valve().params().substep_s;
            ((TICK / h).round() as usize, h)
        }
        ModelKind::Simplified => (1, TICK),
    };
    let ticks = (c.seconds / TICK).round() as usize;
    let (mut integ, mut play) = (0.0, Backlash::default());
    let mut out = Vec::with_capacity(ticks * sub + 1);
    out.push(Sample {
        xj: c.start_m,
        ..Sample::default()
    });
    for k in 0..ticks {
        let t = k as f64 * TICK;
        let x = m.outputs().position_m - x0;
        let fb = if c.backlash_m > 0.0 {
            play.apply(Some(c.backlash_m), x)
        } else {
            x
        };
        let e = (c.cmd)(t) - fb;
        integ += e * TICK;
        if c.gai > 0.0 {
            integ = integ.clamp(-cor / c.gai, cor / c.gai);
        }
        let i = (GAP * e + c.gai * integ).clamp(-cor, cor);
        let inp = PlantInputs {
            current_ma: i,
            load_n: (c.load)(t),
            ..inputs
        };
        for j in 0..sub {
            let o = m.step(&inp, h);
            out.push(Sample {
                t: t + (j + 1) as f64 * h,
                xj: o.position_m - x0,
                vj: o.velocity_m_s,
                xs: m.valve().spool_m(),
                xf: m.valve().flapper_m(),
                i,
                p12: m.p12_pa(),
            });
        }
    }
    out
}

/// The first time after `from` the jack crosses `level` in the direction of `sign`, s
/// (interpolated between samples).
pub(super) fn cross(tr: &[Sample], from: f64, level: f64, sign: f64) -> f64 {
    for w in tr.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.t > from && (a.xj - level) * sign < 0.0 && (b.xj - level) * sign >= 0.0 {
            return a.t + (level - a.xj) / (b.xj - a.xj) * (b.t - a.t);
        }
    }
    f64::NAN
}

fn none(_: f64) -> f64 {
    0.0
}

/// A step to `x` at 10 ms.
fn step_to(x: f64) -> impl Fn(f64) -> f64 {
    move |t| if t >= 0.01 - 1e-12 { x } else { 0.0 }
}

fn case<'a>(kind: ModelKind, hys: f64, cmd: &'a dyn Fn(f64) -> f64, seconds: f64) -> Case<'a> {
    Case {
        kind,
        hys_ma: hys,
        gai: 0.0,
        backlash_m: 0.0,
        seconds,
        cmd,
        load: &none,
        start_m: 0.0,
    }
}

/// E4: the Chapter 5 steps and ramps. Returns the 5 mm step (reference, hys 0) for the plot.
pub(super) fn e4(r: &mut SuiteReport, p: &Params) -> Result<Vec<Sample>, SuiteError> {
    let keep = e4_steps(r, p);
    e4_ramps(r, p);
    Ok(keep)
}

/// One model's E4 steps: (model, hys, [(step in m, t90 in ms, t98 in ms, peak velocity in
/// mm/s; NaN: not judged)]).
type E4Steps = (ModelKind, f64, [(f64, f64, f64, f64); 3]);

/// E4's step figures of the spec.
const E4_STEPS: [E4Steps; 3] = [
    (
        ModelKind::Reference,
        0.0,
        [
            (5e-3, 16.02, 24.07, 456.7),
            (1e-3, 15.81, 23.40, 92.2),
            (0.5e-3, 15.67, 22.84, 46.0),
        ],
    ),
    (
        ModelKind::Reference,
        0.05,
        [
            (5e-3, 15.80, 23.02, 458.7),
            (1e-3, 14.90, 19.93, 94.0),
            (0.5e-3, 14.14, 17.87, 47.3),
        ],
    ),
    (
        ModelKind::Simplified,
        0.0,
        [
            (5e-3, 16.19, 24.37, f64::NAN),
            (1e-3, 15.85, 23.46, f64::NAN),
            (0.5e-3, 15.68, 22.88, f64::NAN),
        ],
    ),
];

/// E4's steps of 5, 1 and 0.5 mm: t90, t98, the peak velocity and (5 mm, reference) the final
/// offset; returns the reference's 5 mm trace without hysteresis, for the plot.
fn e4_steps(r: &mut SuiteReport, p: &Params) -> Vec<Sample> {
    let mut keep = Vec::new();
    for (kind, hys, rows) in E4_STEPS {
        for (x, t90, t98, vpk) in rows {
            let cmd = step_to(x);
            let tr = closed_loop(p, &case(kind, hys, &cmd, 0.2));
            let scen = format!("E4 step {} mm ({}, hys {hys})", x * 1e3, kind.as_str());
            let c90 = (cross(&tr, 0.01, 0.9 * x, 1.0) - 0.01) * 1e3;
            let c98 = (cross(&tr, 0.01, 0.98 * x, 1.0) - 0.01) * 1e3;
            push(r, &scen, "t90 from the step", "ms", c90, rel(t90, 0.01));
            push(r, &scen, "t98 from the step", "ms", c98, rel(t98, 0.02));
            if vpk.is_finite() {
                let v = tr.iter().map(|s| s.vj).fold(0.0, f64::max) * 1e3;
                push(r, &scen, "peak velocity", "mm/s", v, rel(vpk, 0.01));
            }
            if kind == ModelKind::Reference && x == 5e-3 {
                let off = tr.last().map(|s| s.xj - x).unwrap_or(f64::NAN) * 1e6;
                let spec = if hys == 0.0 { 2.3 } else { 27.3 };
                push(
                    r,
                    &scen,
                    "final offset",
                    "um",
                    off,
                    Judge::Within {
                        spec,
                        abs: 0.02 * 25.0,
                    },
                );
                if hys == 0.0 {
                    keep = tr;
                }
            }
        }
    }
    keep
}

/// E4's ramps of 0.5, 0.1 and 0.05 m/s: the reference's tracking lag at 0.2 s.
fn e4_ramps(r: &mut SuiteReport, p: &Params) {
    for (slope, lag0, lag5) in [
        (0.5, 4.479, 4.504),
        (0.1, 0.881, 0.906),
        (0.05, 0.442, 0.467),
    ] {
        for (hys, lag) in [(0.0, lag0), (0.05, lag5)] {
            let cmd = move |t: f64| {
                if t >= 0.01 - 1e-12 {
                    slope * (t - 0.01)
                } else {
                    0.0
                }
            };
            let tr = closed_loop(p, &case(ModelKind::Reference, hys, &cmd, 0.2));
            let s = tr.last().copied().unwrap_or_default();
            let scen = format!("E4 ramp {slope} m/s (reference, hys {hys})");
            push(
                r,
                &scen,
                "tracking lag at 0.2 s",
                "mm",
                (cmd(s.t) - s.xj) * 1e3,
                rel(lag, 0.01),
            );
        }
    }
}

/// E5's external load: 8000 N opposing extension from 0.1 s, N.
fn load_from_0_1_s(t: f64) -> f64 {
    if t >= 0.1 - 1e-12 {
        8000.0
    } else {
        0.0
    }
}

/// E5: hold at 5 mm, 8000 N opposing at 0.1 s, P only and PI; and 8000 N opposing or
/// favouring from the 5 mm step on (P only).
pub(super) fn e5(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    for kind in [ModelKind::Reference, ModelKind::Simplified] {
        for (hys, droop) in [(0.0, 81.9), (0.05, 131.9)] {
            e5_load_step(r, p, kind, hys, droop);
        }
    }
    let aj = p.ehsv.and_then(|s| s.thesis).map_or(f64::NAN, |t| t.aj_m2);
    let fdj = p.ehsv.and_then(|s| s.thesis).map_or(f64::NAN, |t| t.fdj_n);
    for (name, f) in [("opposing", 8000.0), ("favouring", -8000.0)] {
        for hys in [0.0, 0.05] {
            e5_during_step(r, p, name, f, hys, aj, fdj);
        }
    }
    for (hys, peak, back_s) in [(0.0, 72.1, 0.33), (0.05, 94.3, 0.23)] {
        e5_pi(r, p, hys, peak, back_s);
    }
    Ok(())
}

/// Spec 004 E5 (thesis Sec. 5.4), P only: after the 5 mm step, 8000 N at 0.1 s; the droop
/// (81.9 um at hys 0, 131.9 um at 0.05 mA) and `P12` from 0.40 to 15.60 MPa.
fn e5_load_step(r: &mut SuiteReport, p: &Params, kind: ModelKind, hys: f64, droop: f64) {
    let cmd = step_to(5e-3);
    let c = Case {
        load: &load_from_0_1_s,
        ..case(kind, hys, &cmd, 0.4)
    };
    let tr = closed_loop(p, &c);
    let before = sample_at(&tr, 0.1).xj;
    let end = tr.last().copied().unwrap_or_default();
    let scen = format!("E5 load step, P ({}, hys {hys})", kind.as_str());
    push(
        r,
        &scen,
        "droop",
        "um",
        (before - end.xj) * 1e6,
        rel(droop, 0.02),
    );
    push(
        r,
        &scen,
        "P12 after",
        "MPa",
        end.p12 * 1e-6,
        rel(15.60, 0.01),
    );
    push(
        r,
        &scen,
        "P12 before",
        "MPa",
        sample_at(&tr, 0.0999).p12 * 1e-6,
        Judge::Within {
            spec: 0.40,
            abs: 0.02,
        },
    );
}

/// Spec 004 E5, "opposing" and "favouring" during the 5 mm step (thesis Fig. 5.37-5.40;
/// 8000 N, + opposes extension, on with the command at 10 ms, so it acts while the jack
/// moves). The spec prints no figure; what it does state is the P-only standing balance
/// (spec 2.5, E5): the jack stops under its dynamic friction `FD_J` against its last motion,
/// so `P12 = (F + FD_J*s)/AJ` with `s` the sign of the last motion (the favouring load carries
/// the jack past the command and it settles retracting: the overshoot is reported).
fn e5_during_step(
    r: &mut SuiteReport,
    p: &Params,
    name: &str,
    f: f64,
    hys: f64,
    aj: f64,
    fdj: f64,
) {
    let cmd = step_to(5e-3);
    let during = move |t: f64| if t >= 0.01 - 1e-12 { f } else { 0.0 };
    let c = Case {
        load: &during,
        ..case(ModelKind::Reference, hys, &cmd, 0.4)
    };
    let tr = closed_loop(p, &c);
    let end = tr.last().copied().unwrap_or_default();
    let last = tr.iter().rev().find(|s| s.vj != 0.0).map_or(0.0, |s| s.vj);
    let scen = format!("E5 load {name} during the 5 mm step, P (reference, hys {hys})");
    push(
        r,
        &scen,
        "P12 at rest = (F + FD_J*sign(last motion))/AJ",
        "MPa",
        end.p12 * 1e-6,
        rel((f + fdj * last.signum()) / aj * 1e-6, 0.01),
    );
    let reported = [
        (
            "peak beyond the command",
            "um",
            (tr.iter().map(|s| s.xj).fold(f64::MIN, f64::max) - 5e-3) * 1e6,
        ),
        (
            "standing offset from the command",
            "um",
            (end.xj - 5e-3) * 1e6,
        ),
        (
            "t90 from the step",
            "ms",
            (cross(&tr, 0.01, 0.9 * 5e-3, 1.0) - 0.01) * 1e3,
        ),
    ];
    for (q, unit, ours) in reported {
        push(r, &scen, q, unit, ours, Judge::Report { spec: None });
    }
}

/// Spec 004 E5-PI (`GAI` = 2.0e4, from rest at the 5 mm command): the droop peaks at
/// 72.1 / 94.3 um about 20 ms after the load step and is back within 10 um by 0.33 / 0.23 s.
fn e5_pi(r: &mut SuiteReport, p: &Params, hys: f64, peak: f64, back_s: f64) {
    let hold = |_: f64| 5e-3;
    let c = Case {
        load: &load_from_0_1_s,
        gai: 2.0e4,
        start_m: 5e-3,
        ..case(ModelKind::Reference, hys, &hold, 0.6)
    };
    let tr = closed_loop(p, &c);
    let (t_pk, d_pk) = tr
        .iter()
        .filter(|s| s.t >= 0.1)
        .map(|s| (s.t, 5e-3 - s.xj))
        .fold((0.0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
    let scen = format!("E5-PI (GAI 2e4, hys {hys})");
    push(r, &scen, "peak droop", "um", d_pk * 1e6, rel(peak, 0.02));
    push(
        r,
        &scen,
        "time of the peak after the load",
        "ms",
        (t_pk - 0.1) * 1e3,
        Judge::Report { spec: Some(20.0) },
    );
    // "back within 10 um by": the first sample after the peak inside the band
    let back = tr
        .iter()
        .find(|s| s.t > t_pk && (5e-3 - s.xj).abs() <= 10e-6)
        .map_or(f64::NAN, |s| s.t);
    push(
        r,
        &scen,
        "back within 10 um (time from start)",
        "s",
        back,
        rel(back_s, 0.02),
    );
}

/// The sample nearest `t`.
pub(super) fn sample_at(tr: &[Sample], t: f64) -> Sample {
    tr.iter()
        .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
        .copied()
        .unwrap_or_default()
}

/// E6 (i): the real-time form against the reference form on the six E4 commands.
pub(super) fn e6(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    type Cmd = Box<dyn Fn(f64) -> f64>;
    let ramp = |s: f64| -> Cmd {
        Box::new(move |t: f64| {
            if t >= 0.01 - 1e-12 {
                s * (t - 0.01)
            } else {
                0.0
            }
        })
    };
    let cmds: [(&str, Cmd); 6] = [
        ("step 5 mm", Box::new(step_to(5e-3))),
        ("step 1 mm", Box::new(step_to(1e-3))),
        ("step 0.5 mm", Box::new(step_to(0.5e-3))),
        ("ramp 0.5 m/s", ramp(0.5)),
        ("ramp 0.1 m/s", ramp(0.1)),
        ("ramp 0.05 m/s", ramp(0.05)),
    ];
    for (name, cmd) in cmds.iter() {
        let full = closed_loop(p, &case(ModelKind::Reference, 0.0, cmd.as_ref(), 0.2));
        let rt = closed_loop(p, &case(ModelKind::Simplified, 0.0, cmd.as_ref(), 0.2));
        let sub = (full.len() - 1) / (rt.len() - 1).max(1);
        let ticks: Vec<Sample> = full.iter().step_by(sub.max(1)).copied().collect();
        let n = rt.len().min(ticks.len());
        let (mut ex, mut ev) = (0.0, 0.0);
        for k in 1..n {
            ex += (rt[k].xj - ticks[k].xj).abs();
            let va = (rt[k].xj - rt[k - 1].xj) / TICK;
            let vb = (ticks[k].xj - ticks[k - 1].xj) / TICK;
            ev += (va - vb).abs();
        }
        let m = (n - 1).max(1) as f64;
        let scen = format!("E6 {name} (1 ms vs 10 us)");
        push(r, &scen, "MAE(XJ)", "um", ex / m * 1e6, Judge::AtMost(5.0));
        push(
            r,
            &scen,
            "MAE(XJ') tick-averaged",
            "m/s",
            ev / m,
            Judge::AtMost(1.5e-3),
        );
    }
    Ok(())
}

/// E6 (ii): thesis mode (incompressible, the reference form with `MJ`) against use (A), the
/// same EHSV and jack geometry feeding EHAS's compressible reference cylinder (the set's
/// `[cylinder]`, `[fluid]`, `[friction]`, `[valve]` sections), on the six E4 commands, `hys` 0,
/// compared at the ticks as E6 (i). Reported, not judged: the spec expects differences of the
/// order of the thesis's compressible row (MAE(XJ) 0.17-0.21 mm, MAE(XJ') 0.012-0.021 m/s).
pub(super) fn e6_compressible(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    let mut pa = p.clone();
    let s = pa
        .ehsv
        .as_mut()
        .ok_or_else(|| SuiteError::Model(format!("{} has no [ehsv] section", p.name)))?;
    s.thesis = None;
    s.valve.hysteresis_ma = 0.0;
    let ramp = |s: f64| {
        move |t: f64| {
            if t >= 0.01 - 1e-12 {
                s * (t - 0.01)
            } else {
                0.0
            }
        }
    };
    let cmds: [(&str, &dyn Fn(f64) -> f64); 6] = [
        ("step 5 mm", &step_to(5e-3)),
        ("step 1 mm", &step_to(1e-3)),
        ("step 0.5 mm", &step_to(0.5e-3)),
        ("ramp 0.5 m/s", &ramp(0.5)),
        ("ramp 0.1 m/s", &ramp(0.1)),
        ("ramp 0.05 m/s", &ramp(0.05)),
    ];
    for (name, cmd) in cmds {
        let full = closed_loop(p, &case(ModelKind::Reference, 0.0, cmd, 0.2));
        let sub = ((TICK / (full[1].t - full[0].t)).round() as usize).max(1);
        let ticks: Vec<f64> = full.iter().step_by(sub).map(|s| s.xj).collect();
        let a = use_a_loop(&pa, cmd, 0.2);
        let n = a.len().min(ticks.len());
        let (mut ex, mut ev) = (0.0, 0.0);
        for k in 1..n {
            ex += (a[k] - ticks[k]).abs();
            ev += ((a[k] - a[k - 1]) - (ticks[k] - ticks[k - 1])).abs() / TICK;
        }
        let m = (n - 1).max(1) as f64;
        let scen = format!("E6(ii) {name} (thesis mode vs use (A) compressible)");
        push(
            r,
            &scen,
            "MAE(XJ) (thesis compressible row 0.17-0.21 mm)",
            "mm",
            ex / m * 1e3,
            Judge::Report { spec: None },
        );
        push(
            r,
            &scen,
            "MAE(XJ') tick-averaged (row 0.012-0.021 m/s)",
            "m/s",
            ev / m,
            Judge::Report { spec: None },
        );
    }
    Ok(())
}

/// The closed loop of spec 2.4 (P only) on the use (A) reference plant of `p`: the jack
/// position from the start at every tick, m.
fn use_a_loop(p: &Params, cmd: &dyn Fn(f64) -> f64, seconds: f64) -> Vec<f64> {
    let mut plant = AnyPlant::new(ModelKind::Reference, p);
    let x0 = 0.5 * p.stroke_m;
    let inputs = PlantInputs::at_rest(p);
    plant.reset(&InitialState::at(x0), &inputs);
    let cor = p.ehsv.map_or(12.0, |s| s.valve.cor_max_ma);
    let ticks = (seconds / TICK).round() as usize;
    let mut out = Vec::with_capacity(ticks + 1);
    out.push(0.0);
    let mut x = 0.0;
    for k in 0..ticks {
        let e = cmd(k as f64 * TICK) - x;
        let inp = PlantInputs {
            current_ma: (GAP * e).clamp(-cor, cor),
            ..inputs
        };
        x = plant.step(&inp, TICK).position_m - x0;
        out.push(x);
    }
    out
}

/// E7: the Chapter 6 step to -10 mm (reference form).
pub(super) fn e7(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    for (hys, xs_min, t90) in [(0.0, -0.298, 19.1), (0.05, -0.297, 19.0)] {
        let cmd = step_to(-0.01);
        let tr = closed_loop(p, &case(ModelKind::Reference, hys, &cmd, 0.3));
        let scen = format!("E7 step -10 mm (hys {hys})");
        let sat = tr.iter().filter(|s| s.i <= -12.0).count() as f64 * 1e-5 * 1e3;
        push(
            r,
            &scen,
            "time at -12 mA",
            "ms",
            sat,
            Judge::Within {
                spec: 9.0,
                abs: 1.0,
            },
        );
        let xs = tr.iter().map(|s| s.xs).fold(0.0, f64::min) * 1e3;
        push(r, &scen, "spool minimum", "mm", xs, rel(xs_min, 0.01));
        let xf = tr.iter().map(|s| s.xf.abs()).fold(0.0, f64::max) * 1e6;
        push(
            r,
            &scen,
            "flapper peak (below its 60 um stop)",
            "um",
            xf,
            rel(31.0, 0.02),
        );
        let v = tr.iter().map(|s| -s.vj).fold(0.0, f64::max);
        push(r, &scen, "peak jack speed", "m/s", v, rel(0.66, 0.01));
        let c = (cross(&tr, 0.01, -0.009, -1.0) - 0.01) * 1e3;
        push(r, &scen, "t90 from the step", "ms", c, rel(t90, 0.01));
    }
    Ok(())
}

/// E9: backlash in the feedback, 1 mm step, 4 s, the last 2 s evaluated.
pub(super) fn e9(r: &mut SuiteReport, p: &Params, quick: bool) -> Result<(), SuiteError> {
    let cmd = step_to(1e-3);
    // (name, hys, backlash, GAI, rest offset or half amplitude in um, period in s; NaN: at rest)
    let rows: &[(&str, f64, f64, f64, f64, f64)] = &[
        ("P, backlash 0.1 mm", 0.0, 0.1e-3, 0.0, 52.3, f64::NAN),
        ("P, backlash 0.1 mm", 0.05, 0.1e-3, 0.0, 77.3, f64::NAN),
        ("PI, backlash 0.1 mm", 0.0, 0.1e-3, 2.0e4, -50.0, f64::NAN),
        ("PI, backlash 0", 0.0, 0.0, 2.0e4, 6.5, 0.22),
        ("PI, backlash 0", 0.05, 0.0, 2.0e4, 31.6, 0.41),
        ("PI, backlash 0.1 mm", 0.05, 0.1e-3, 2.0e4, 92.0, 0.21),
        ("PI, backlash 0.2 mm", 0.0, 0.2e-3, 2.0e4, -100.0, f64::NAN),
        ("PI, backlash 0.2 mm", 0.05, 0.2e-3, 2.0e4, 149.0, 0.24),
    ];
    for &(name, hys, bl, gai, spec, period) in rows.iter().take(if quick { 2 } else { rows.len() })
    {
        let c = Case {
            gai,
            backlash_m: bl,
            ..case(ModelKind::Reference, hys, &cmd, 4.0)
        };
        let tr = closed_loop(p, &c);
        e9_row(r, &format!("E9 {name} (hys {hys})"), &tr, spec, period);
    }
    Ok(())
}

/// One row of E9 on the trace `tr` of a 1 mm step, judged over its last 2 s: at rest
/// (`period` NaN) the offset from the command against `spec` and no limit cycle, else the
/// limit cycle's half amplitude against `spec` and its period.
fn e9_row(r: &mut SuiteReport, scen: &str, tr: &[Sample], spec: f64, period: f64) {
    let tail: Vec<&Sample> = tr.iter().filter(|s| s.t >= 2.0).collect();
    let (lo, hi) = tail
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), s| (a.min(s.xj), b.max(s.xj)));
    if period.is_nan() {
        let end = tr.last().map(|s| s.xj - 1e-3).unwrap_or(f64::NAN) * 1e6;
        push(
            r,
            scen,
            "rest offset from the command",
            "um",
            end,
            rel(spec, 0.02),
        );
        push(
            r,
            scen,
            "no limit cycle (span of the last 2 s)",
            "um",
            (hi - lo) * 1e6,
            Judge::AtMost(1.0),
        );
    } else {
        push(
            r,
            scen,
            "limit-cycle half amplitude",
            "um",
            0.5 * (hi - lo) * 1e6,
            rel(spec, 0.02),
        );
        // the spec prints two digits: half a unit of the last one
        let per = cycle_period(&tail, 0.5 * (lo + hi));
        push(
            r,
            scen,
            "limit-cycle period",
            "s",
            per,
            Judge::Within {
                spec: period,
                abs: 0.006,
            },
        );
    }
}

/// E9's friction variants of the PI baseline (backlash 0, `hys` 0): with `FS_sv` = `FD_sv`
/// the hunting stops ("it settles"), with `FS_J` = `FD_J` it goes on ("it still hunts"). Both
/// are judged on the span of the last 2 s, the 1 um line E9 uses for "no limit cycle".
pub(super) fn e9_friction(r: &mut SuiteReport, p: &Params) -> Result<(), SuiteError> {
    let cmd = step_to(1e-3);
    for (name, settles) in [("FS_sv = FD_sv", true), ("FS_J = FD_J", false)] {
        let mut q = p.clone();
        let s = q
            .ehsv
            .as_mut()
            .ok_or_else(|| SuiteError::Model(format!("{} has no [ehsv] section", p.name)))?;
        if settles {
            s.valve.spool_fd_n = s.valve.spool_fs_n;
        } else {
            let t = s
                .thesis
                .as_mut()
                .ok_or_else(|| SuiteError::Model(format!("{} has no [thesis] section", p.name)))?;
            t.fdj_n = t.fsj_n;
        }
        let c = Case {
            gai: 2.0e4,
            ..case(ModelKind::Reference, 0.0, &cmd, 4.0)
        };
        let tr = closed_loop(&q, &c);
        let tail: Vec<&Sample> = tr.iter().filter(|s| s.t >= 2.0).collect();
        let (lo, hi) = tail
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), s| (a.min(s.xj), b.max(s.xj)));
        let span = (hi - lo) * 1e6;
        let scen = format!("E9 PI, backlash 0, {name} (hys 0)");
        if settles {
            push(
                r,
                &scen,
                "settles (span of the last 2 s)",
                "um",
                span,
                Judge::AtMost(1.0),
            );
        } else {
            push(
                r,
                &scen,
                "still hunts (span of the last 2 s)",
                "um",
                span,
                Judge::AtLeast(1.0),
            );
            push(
                r,
                &scen,
                "limit-cycle period",
                "s",
                cycle_period(&tail, 0.5 * (lo + hi)),
                Judge::Report { spec: None },
            );
        }
    }
    Ok(())
}

/// The mean period of the upward crossings of `mid`, s.
fn cycle_period(tail: &[&Sample], mid: f64) -> f64 {
    let ups: Vec<f64> = tail
        .windows(2)
        .filter(|w| w[0].xj < mid && w[1].xj >= mid)
        .map(|w| w[1].t)
        .collect();
    match (ups.first(), ups.last()) {
        (Some(a), Some(b)) if ups.len() > 1 => (b - a) / (ups.len() - 1) as f64,
        _ => f64::NAN,
    }
}
