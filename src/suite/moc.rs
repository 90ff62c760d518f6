//! Suite `moc`: lines that carry pressure waves (seed 000,
//! `../shared/design/seed-systems/000-pipeline-moc.md` section 5, "spec 000"), on
//! `hil-config/gt-fuel-lines.toml` (and `gt-fuel.toml` where the spec's scenario has no
//! lines).
//!
//! The figures come from [`crate::model::lines::scenarios`]; this file judges them with the
//! spec's tolerances and draws the plots: the head line's pressure along the line over time
//! at an engage (a heat map), and the usual traces of the open step with lines beside the
//! lumped reference. M5 and M8 are reported, not judged (the spec sets no threshold for M5
//! and leaves M8's inputs open). M8 and the cyclic case (several engage / move / closure
//! cycles in a row) live in `suite/moc_cycles.rs`.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::{moc_cycles, Check, Judge, SuiteError, SuiteOptions, SuiteReport};
use crate::config::HilConfig;
use crate::model::lines::{lumped_reference_params, scenarios as sc, LinesModel};
use crate::model::{AnyPlant, ModelKind, Params, ReferenceModel};
use crate::scenario::{self, Scenario, Trace};

const LINES_SET: &str = "hil-config/gt-fuel-lines.toml";
const GT_SET: &str = "hil-config/gt-fuel.toml";
const OPEN_STEP: &str = "hil-config/scenarios/open-step.toml";

fn push(r: &mut SuiteReport, scen: &str, q: &str, unit: &str, ours: f64, j: Judge, src: &str) {
    r.checks
        .push(Check::new(scen, q, unit, ours, j).source(src));
}

fn rel(spec: f64, rel: f64) -> Judge {
    Judge::Relative { spec, rel }
}

/// Runs the suite.
pub fn run(opts: &SuiteOptions) -> Result<SuiteReport, SuiteError> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let lines_cfg = HilConfig::load(Path::new(LINES_SET), &[])?;
    let gt_cfg = HilConfig::load(Path::new(GT_SET), &[])?;
    let lp = lines_cfg.first().params.clone();
    let gp = gt_cfg.first().params.clone();
    let missing = || SuiteError::Model(format!("{LINES_SET} has no [lines]"));
    let mut r = SuiteReport::new(
        "moc",
        "lines carrying pressure waves (seed 000, method of characteristics), spec 000 section 5",
    );
    m1(&mut r);
    m2(&mut r, &lp).ok_or_else(missing)?;
    m3(&mut r, &lp).ok_or_else(missing)?;
    m4(&mut r, &gp);
    m5(&mut r, &lp).ok_or_else(missing)?;
    m6(&mut r, &lp).ok_or_else(missing)?;
    m7(&mut r, &gp, &lp).ok_or_else(missing)?;
    convergence(&mut r, &lp, opts.quick).ok_or_else(missing)?;
    let m8_plot = moc_cycles::m8(&mut r, &lp, &opts.out_dir).ok_or_else(missing)??;
    let cyclic_plot =
        moc_cycles::cycles(&mut r, &lp, opts.quick, &opts.out_dir).ok_or_else(missing)??;
    r.plots
        .push(heat_map(&opts.out_dir, &lp).ok_or_else(missing)??);
    r.plots.push(traces(&opts.out_dir, &lines_cfg)?);
    r.plots.push(m8_plot);
    r.plots.push(cyclic_plot);
    Ok(r)
}

fn m1(r: &mut SuiteReport) {
    let src = "spec 000 5 M1, derived (moc_check.py)";
    for (u0, p0, amp) in [(2.0, 5e6, 1.7978), (5.9, 7e6, 5.3034)] {
        let j = sc::m1_joukowsky(u0, p0);
        let s = format!("M1 u0 {u0} m/s");
        push(
            r,
            &s,
            "surge at the valve",
            "MPa",
            j.surge_pa * 1e-6,
            rel(amp, 0.01),
            src,
        );
        let dep = j.depression_pa * 1e-6;
        push(
            r,
            &s,
            "depression at the valve",
            "MPa",
            dep,
            rel(amp, 0.01),
            src,
        );
        push(
            r,
            &s,
            "period",
            "ms",
            j.period_s * 1e3,
            rel(3.560, 1e-3),
            src,
        );
        let dev = j.max_error_pa / j.joukowsky_pa;
        push(
            r,
            &s,
            "deviation from the square wave / rho a' u0",
            "-",
            dev,
            Judge::AtMost(1e-9),
            src,
        );
        let arr = j.arrival_steps as f64;
        let w = Judge::Within {
            spec: j.reaches as f64,
            abs: 1.0,
        };
        push(
            r,
            &s,
            "steps until the wave reaches the reservoir",
            "steps",
            arr,
            w,
            "spec 000 4: one reach per step",
        );
    }
}

fn m2(r: &mut SuiteReport, p: &Params) -> Option<()> {
    let src = "spec 000 5 M2, derived (moc_engage.py)";
    let cases = [
        ("5 mA, p_c 16.22 bar, 5 mm", 5.0, None, None, 47.07, 4.043),
        (
            "5 mA, p_c 7.00 bar, 5 mm",
            5.0,
            Some(7.0e5),
            None,
            41.43,
            4.513,
        ),
        ("10 mA, p_c 16.22 bar, 5 mm", 10.0, None, None, 58.98, 5.605),
        (
            "5 mA, p_c 16.22 bar, 8 mm",
            5.0,
            None,
            Some(8e-3),
            31.78,
            5.220,
        ),
    ];
    for (name, i, pc, d, jump, q) in cases {
        let w = sc::m2_engage(p, i, pc, d)?;
        let s = format!("M2 {name}");
        push(
            r,
            &s,
            "valve-end jump",
            "bar",
            w.jump_pa * 1e-5,
            rel(jump, 1e-3),
            src,
        );
        push(r, &s, "Q*", "L/min", w.q_m3_s * 6e4, rel(q, 1e-3), src);
        if pc.is_none() {
            let held = w.held_pa * 1e-5;
            let j = rel(w.jump_pa * 1e-5, 1e-3);
            push(
                r,
                &s,
                "valve end until the reflection (2L/a')",
                "bar",
                held,
                j,
                "spec 000 5 M2: exact until 2L/a'",
            );
        }
    }
    let w = sc::m2_engage(p, 5.0, None, None)?;
    let j = Judge::Within {
        spec: 89.0,
        abs: 1.0,
    };
    push(
        r,
        "M2 5 mA, p_c 16.22 bar, 5 mm",
        "steps from the jump to the chamber",
        "steps",
        w.arrival_steps as f64,
        j,
        "spec 000 5 M2: 0.890 ms, N = 89 steps",
    );
    Some(())
}

fn m3(r: &mut SuiteReport, p: &Params) -> Option<()> {
    let src = "spec 000 5 M3 (ehas-model.md 7)";
    let s = sc::m3_steady(p)?;
    let m = "M3 open-step, lossless lines";
    push(
        r,
        m,
        "velocity at 0.2 s",
        "m/s",
        s.velocity_m_s,
        rel(0.09880, 1e-3),
        src,
    );
    push(
        r,
        m,
        "PH at 0.2 s",
        "bar",
        s.p_head_pa * 1e-5,
        rel(18.67, 1e-3),
        src,
    );
    push(
        r,
        m,
        "PR at 0.2 s",
        "bar",
        s.p_rod_pa * 1e-5,
        rel(25.48, 1e-3),
        src,
    );
    Some(())
}

fn m4(r: &mut SuiteReport, p: &Params) {
    let src = "spec 000 5 M4, derived (ehas_ref.py)";
    let a = sc::m4_reference_offset(p, p.return_pa);
    let s = "M4 reference, PH = PR = PL";
    push(
        r,
        s,
        "motion before the step",
        "um",
        a.pre_step_motion_m * 1e6,
        rel(4.46, 0.2),
        src,
    );
    push(
        r,
        s,
        "PH at the step",
        "bar",
        a.pressures_at_step_pa.0 * 1e-5,
        rel(5.51, 0.01),
        src,
    );
    push(
        r,
        s,
        "PR at the step",
        "bar",
        a.pressures_at_step_pa.1 * 1e-5,
        rel(8.34, 0.01),
        src,
    );
    push(
        r,
        s,
        "offset at 0.2 s",
        "um",
        a.offset_m * 1e6,
        rel(-13.95, 0.2),
        src,
    );
    let b = sc::m4_reference_offset(p, p.ambient_pa);
    let s = "M4 reference, PH = PR = p_amb";
    let j = Judge::Within {
        spec: 0.0,
        abs: 1e-3,
    };
    push(
        r,
        s,
        "motion before the step",
        "um",
        b.pre_step_motion_m * 1e6,
        j,
        src,
    );
    push(
        r,
        s,
        "offset at 0.2 s",
        "um",
        b.offset_m * 1e6,
        rel(-28.87, 0.2),
        src,
    );
    for (name, x) in [("PL", &a), ("p_amb", &b)] {
        let s = format!("M4 reference, {name}");
        let frac = x.offset_m.abs() / p.stroke_m;
        push(
            r,
            &s,
            "|offset| / stroke",
            "-",
            frac,
            Judge::AtMost(0.01),
            "paper Fig. 15: < 1 %",
        );
        push(
            r,
            &s,
            "velocity at 0.2 s",
            "m/s",
            x.velocity_m_s,
            rel(0.09880, 1e-3),
            src,
        );
    }
}

fn m5(r: &mut SuiteReport, p: &Params) -> Option<()> {
    let src = "spec 000 5 M5: report, no threshold";
    for (name, p0) in [("PL", p.return_pa), ("p_amb", p.ambient_pa)] {
        let x = sc::m5_lines_offset(p, p0)?;
        let s = format!("M5 lines, PH = PR = {name}");
        let none = Judge::Report { spec: None };
        push(
            r,
            &s,
            "head surge above steady",
            "bar",
            x.head_surge_pa * 1e-5,
            none,
            src,
        );
        let dip = (p.supply_pa - x.inlet_min_pa) * 1e-5;
        push(r, &s, "valve-inlet dip below Ps", "bar", dip, none, src);
        push(r, &s, "offset at 0.2 s", "um", x.offset_m * 1e6, none, src);
        let frac = x.offset_m.abs() / p.stroke_m;
        push(
            r,
            &s,
            "|offset| / stroke",
            "-",
            frac,
            Judge::AtMost(0.01),
            "spec 000 5 M5: bounded as in M4",
        );
        push(
            r,
            &s,
            "velocity at 0.2 s",
            "m/s",
            x.velocity_m_s,
            rel(0.09880, 1e-3),
            "spec 000 5 M5: steady state as M3",
        );
    }
    Some(())
}

fn m6(r: &mut SuiteReport, p: &Params) -> Option<()> {
    let src = "spec 000 5 M6, derived";
    let c = sc::m6_closure(p)?;
    let s = "M6 closure from +5 mA";
    push(
        r,
        s,
        "head-line velocity",
        "m/s",
        c.head_line_velocity_m_s,
        rel(5.03, 5e-3),
        src,
    );
    push(
        r,
        s,
        "rho a' u (head line)",
        "MPa",
        c.head_expansion_pa * 1e-6,
        rel(4.52, 5e-3),
        src,
    );
    push(
        r,
        s,
        "relative velocity rho a u/(Ps - PL)",
        "-",
        c.relative_velocity,
        rel(0.714, 5e-3),
        src,
    );
    let exp_gt_ph = Judge::Holds(c.head_expansion_pa > c.p_head_pa);
    push(
        r,
        s,
        "expansion exceeds PH",
        "-",
        f64::from(u8::from(c.head_expansion_pa > c.p_head_pa)),
        exp_gt_ph,
        src,
    );
    push(
        r,
        s,
        "vapour cavity in the head line",
        "-",
        f64::from(u8::from(c.cavitated)),
        Judge::Holds(c.cavitated),
        src,
    );
    let j = Judge::Within {
        spec: 0.0,
        abs: 1.0,
    };
    push(
        r,
        s,
        "lowest head valve-end pressure (p_vap 0)",
        "Pa",
        c.head_valve_min_pa,
        j,
        src,
    );
    let surge = c.rod_surge_pa * 1e-6;
    push(
        r,
        s,
        "rod valve-end surge",
        "MPa",
        surge,
        rel(c.rod_surge_expected_pa * 1e-6, 1e-4),
        "B_rod Q_rod before the closure (Joukowsky)",
    );
    push(
        r,
        s,
        "head chamber peak after (collapse)",
        "bar",
        c.head_peak_pa * 1e-5,
        Judge::Report { spec: None },
        "spec 000 5 M6: report",
    );
    Some(())
}

fn reversal_checks(r: &mut SuiteReport, s: &str, x: &sc::Reversal, spec: [f64; 4], tol_bar: f64) {
    let src = "spec 000 2.1(c) and 5 M7, derived";
    let w = |v: f64| Judge::Within {
        spec: v,
        abs: tol_bar,
    };
    push(
        r,
        s,
        "PH extending",
        "bar",
        x.extend.p_head_pa * 1e-5,
        w(spec[0]),
        src,
    );
    push(
        r,
        s,
        "PR extending",
        "bar",
        x.extend.p_rod_pa * 1e-5,
        w(spec[1]),
        src,
    );
    push(
        r,
        s,
        "PH retracting",
        "bar",
        x.retract.p_head_pa * 1e-5,
        w(spec[2]),
        src,
    );
    push(
        r,
        s,
        "PR retracting",
        "bar",
        x.retract.p_rod_pa * 1e-5,
        w(spec[3]),
        src,
    );
}

fn m7(r: &mut SuiteReport, gp: &Params, lp: &Params) -> Option<()> {
    let src = "spec 000 5 M7, derived";
    let with = [18.67, 25.48, 34.11, 60.24];
    let x = sc::m7_simplified(gp);
    reversal_checks(r, "M7 simplified, friction", &x, with, 0.01);
    push(
        r,
        "M7 simplified, friction",
        "velocity extending",
        "m/s",
        x.extend.velocity_m_s,
        rel(0.09880, 1e-3),
        src,
    );
    push(
        r,
        "M7 simplified, friction",
        "velocity retracting",
        "m/s",
        x.retract.velocity_m_s,
        rel(-0.07181, 1e-3),
        src,
    );
    let x = sc::m7_simplified(&sc::frictionless(gp));
    reversal_checks(
        r,
        "M7 simplified, no friction",
        &x,
        [16.22, 26.36, 36.12, 59.52],
        0.01,
    );
    let x = sc::m7_reversal(&mut ReferenceModel::new(gp), gp);
    reversal_checks(r, "M7 reference, friction", &x, with, 0.05);
    let x = sc::m7_reversal(&mut LinesModel::new(lp, lp.lines.as_ref()?), lp);
    reversal_checks(r, "M7 lines, friction", &x, with, 0.05);
    let sym = sc::symmetric(gp);
    let x = sc::m7_simplified(&sym);
    let s = "M7 simplified, AR = AH, friction";
    let jump = ((x.extend.p_head_pa - x.extend.p_rod_pa)
        - (x.retract.p_head_pa - x.retract.p_rod_pa))
        * 1e-5;
    push(
        r,
        s,
        "jump of PH - PR",
        "bar",
        jump,
        Judge::Within {
            spec: 5.03,
            abs: 0.01,
        },
        src,
    );
    let sum = ((x.extend.p_head_pa + x.extend.p_rod_pa)
        - (x.retract.p_head_pa + x.retract.p_rod_pa))
        * 1e-5;
    push(
        r,
        s,
        "change of PH + PR",
        "bar",
        sum,
        Judge::Within {
            spec: 0.0,
            abs: 0.01,
        },
        src,
    );
    let x = sc::m7_simplified(&sc::frictionless(&sym));
    let s = "M7 simplified, AR = AH, no friction";
    let jump = (x.extend.p_head_pa - x.retract.p_head_pa) * 1e-5;
    push(
        r,
        s,
        "jump of PH",
        "bar",
        jump,
        Judge::Within {
            spec: 0.0,
            abs: 0.01,
        },
        src,
    );
    Some(())
}

fn convergence(r: &mut SuiteReport, p: &Params, quick: bool) -> Option<()> {
    let full: &[(f64, usize)] = &[
        (1.0, 89),
        (0.5, 45),
        (0.2, 18),
        (0.1, 10),
        (0.05, 10),
        (0.02, 10),
    ];
    let short: &[(f64, usize)] = &[(1.0, 89), (0.2, 18), (0.05, 10)];
    let rows: Vec<sc::ConvergenceRow> = (if quick { short } else { full })
        .iter()
        .map(|&(l, n)| sc::convergence_row(p, l, n))
        .collect::<Option<_>>()?;
    let src = "issue 12: converges to the lumped reference as L -> 0";
    let mut table = String::from(
        "convergence to the lumped reference (open step, 0.1 s): L m | reaches | h us | max |dx| um | max |dPH| bar",
    );
    for row in &rows {
        let s = format!("L -> 0: L = {} m", row.length_m);
        let none = Judge::Report { spec: None };
        push(
            r,
            &s,
            "max |x_lines - x_lumped|",
            "um",
            row.max_position_diff_m * 1e6,
            none,
            src,
        );
        table.push_str(&format!(
            "; {} | {} | {:.3} | {:.3} | {:.4}",
            row.length_m,
            row.reaches,
            row.h_s * 1e6,
            row.max_position_diff_m * 1e6,
            row.max_p_head_diff_pa * 1e-5
        ));
    }
    let falls = rows.windows(2).all(|w| {
        w[1].max_position_diff_m < w[0].max_position_diff_m
            && w[1].max_p_head_diff_pa < w[0].max_p_head_diff_pa
    });
    push(
        r,
        "L -> 0",
        "differences fall with every shorter line",
        "-",
        f64::from(u8::from(falls)),
        Judge::Holds(falls),
        src,
    );
    let last = rows.last()?;
    let frac = last.max_position_diff_m / rows[0].max_position_diff_m;
    push(
        r,
        "L -> 0",
        "max |dx| shortest / longest",
        "-",
        frac,
        Judge::AtMost(0.05),
        src,
    );
    r.notes.push(table);
    Some(())
}

/// The head line's pressure (bar) along the line (x, m) over time (y, ms) at the engage from
/// PH = PR = PL with +5 mA: `frames` rows.
fn heat_map(dir: &Path, p: &Params) -> Option<Result<PathBuf, SuiteError>> {
    let every = 5;
    let frames = 160;
    let rows = sc::head_line_waterfall(p, p.return_pa, frames, every)?;
    let len = p.lines.as_ref()?.head.length_m;
    let path = dir.join("moc-head-line-heat-map.svg");
    Some(draw_heat_map(&path, &rows, len, every as f64 * p.reference_dt_s).map(|()| path))
}

fn draw_heat_map(path: &Path, rows: &[Vec<f64>], len_m: f64, dt_s: f64) -> Result<(), SuiteError> {
    let e = |x: &dyn std::fmt::Display| SuiteError::Plot(format!("{}: {x}", path.display()));
    let (lo, hi) = rows
        .iter()
        .flatten()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    let n = rows.first().map_or(1, |r| r.len().max(2) - 1);
    let t_end = rows.len() as f64 * dt_s * 1e3;
    let root = SVGBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("head line pressure at engage (PH = PR = PL, +5 mA): {:.1} .. {:.1} bar, blue .. red", lo * 1e-5, hi * 1e-5),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..len_m, 0.0..t_end)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("position along the line from the valve, m")
        .y_desc("time, ms")
        .draw()
        .map_err(|x| e(&x))?;
    let dx = len_m / n as f64;
    let cells = rows.iter().enumerate().flat_map(|(k, row)| {
        row.iter().enumerate().map(move |(i, &pv)| {
            let f = ((pv - lo) / (hi - lo).max(1.0)).clamp(0.0, 1.0);
            let c = HSLColor((1.0 - f) * 0.66, 0.9, 0.5);
            let (x0, t0) = (i as f64 * dx - 0.5 * dx, k as f64 * dt_s * 1e3);
            Rectangle::new(
                [(x0.max(0.0), t0), ((x0 + dx).min(len_m), t0 + dt_s * 1e3)],
                c.filled(),
            )
        })
    });
    chart.draw_series(cells).map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The usual traces of the open step: the line model beside the lumped reference.
fn traces(dir: &Path, cfg: &HilConfig) -> Result<PathBuf, SuiteError> {
    let sc_open = Scenario::load(Path::new(OPEN_STEP), cfg)?;
    let model_err = |e: crate::model::ModelInvalid| SuiteError::Model(e.to_string());
    let mut lines = AnyPlant::new(ModelKind::Reference, &cfg.first().params);
    let a = scenario::run(
        &mut lines,
        ModelKind::Reference,
        "moc_lines",
        cfg,
        &sc_open,
        &mut |_, _| {},
    )
    .map_err(model_err)?;
    let mut lumped_cfg = cfg.clone();
    lumped_cfg.actuators[0].params = lumped_reference_params(&cfg.first().params);
    let mut lumped = AnyPlant::new(ModelKind::Reference, &lumped_cfg.first().params);
    let b = scenario::run(
        &mut lumped,
        ModelKind::Reference,
        "lumped reference",
        &lumped_cfg,
        &sc_open,
        &mut |_, _| {},
    )
    .map_err(model_err)?;
    let path = dir.join("moc-open-step.svg");
    let refs: Vec<&Trace> = vec![&a, &b];
    crate::validate::plot(
        &path,
        "gt-fuel-lines open-step: lines (MOC) and the lumped reference",
        &refs,
    )
    .map_err(|e| SuiteError::Plot(e.to_string()))?;
    Ok(path)
}
