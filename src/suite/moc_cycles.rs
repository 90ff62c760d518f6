//! Suite `moc`, its last two parts: M8, the paper's nondimensional streamline with the
//! Eq. 26 throttle controller (report only, spec 000 5 M8), and cyclic operation (issue 12:
//! several engage / move / closure cycles in a row), with their plots.

use std::path::{Path, PathBuf};

use super::plot::{stacked_panels, Panel, Series};
use super::{Check, Judge, SuiteError, SuiteReport};
use crate::model::lines::cyclic::{cyclic, ClosureJump, CycleFigures, CycleSpec, CyclicRun};
use crate::model::lines::streamline::{self as st, ControlledStroke, M8};
use crate::model::Params;

fn push(r: &mut SuiteReport, scen: &str, q: &str, unit: &str, ours: f64, j: Judge, src: &str) {
    r.checks
        .push(Check::new(scen, q, unit, ours, j).source(src));
}

fn report(spec: Option<f64>) -> Judge {
    Judge::Report { spec }
}

/// One reported or judged row: quantity, unit, figure, judge, source.
type Row<'a> = (&'a str, &'a str, f64, Judge, &'a str);

fn rows(r: &mut SuiteReport, scen: &str, rows: &[Row<'_>]) {
    for &(q, unit, x, j, src) in rows {
        push(r, scen, q, unit, x, j, src);
    }
}

/// M8: reports the unit step's delay and both controlled strokes; draws the plot.
pub(super) fn m8(
    r: &mut SuiteReport,
    p: &Params,
    dir: &Path,
) -> Option<Result<PathBuf, SuiteError>> {
    let m = st::m8(p, 10)?;
    let d = &m.unit_step;
    let src = "spec 000 5 M8: report only";
    let fig13 = "paper Fig. 13: < 0.004 (incompressible, inertial load only)";
    let intro = "paper, Introduction: compressibility delay < 3 % of the stroke time";
    let fig27 = "paper Fig. 27: pressure drop where relative velocity > 1";
    let u_pk = d.peak_relative_velocity * m.streamline.u_lim_m_s;
    let loss = st::XI_SA * p.density_kg_m3 * u_pk * u_pk * 0.5 * 1e-5;
    let dip = (p.supply_pa - d.inlet_min_pa) * 1e-5;
    let none = report(None);
    rows(
        r,
        "M8 streamline, unit step",
        &[
            ("steady piston velocity v_ss", "m/s", d.v_ss_m_s, none, src),
            (
                "stroke time T_s = H / v_ss",
                "ms",
                d.stroke_time_s * 1e3,
                none,
                src,
            ),
            (
                "delay t_d behind the ideal ramp",
                "ms",
                d.delay_s * 1e3,
                none,
                src,
            ),
            (
                "t_d / T_s",
                "-",
                d.relative_delay,
                report(Some(0.004)),
                fig13,
            ),
            (
                "t_d / T_s (against < 3 %)",
                "-",
                d.relative_delay,
                report(Some(0.03)),
                intro,
            ),
            (
                "peak line velocity / u_lim",
                "-",
                d.peak_relative_velocity,
                report(Some(1.0)),
                fig27,
            ),
            ("valve-inlet dip below Ps", "bar", dip, none, src),
            (
                "inlet loss xi_sa rho u^2 / 2 at the peak line velocity",
                "bar",
                loss,
                none,
                "spec 000 2.4, 3: xi_sa 0.05",
            ),
        ],
    );
    let u_lim = m.streamline.u_lim_m_s;
    controlled(r, "M8 Eq. 26, k per T_s", &m.per_stroke_time, u_lim);
    controlled(r, "M8 Eq. 26, k per L_s/a", &m.per_wave_time, u_lim);
    r.notes.push(m8_note(&m, p));
    load_reading(r, p)?;
    let path = dir.join("moc-m8-streamline.svg");
    Some(m8_plot(&path, &m, p.stroke_m).map(|()| path))
}

fn m8_note(m: &M8, p: &Params) -> String {
    let s = &m.streamline;
    format!(
        "M8 streamline: L_s {:.2} m (supply line {:.2} m, valve to inlet {:.2} m), pipe area \
         AH/50 = {:.3e} m^2, p_c {:.2} bar, u_lim {:.3} m/s, unit step {} mA (lag and dead band \
         bypassed), from x = {:.1} mm",
        s.length_m,
        st::F1 * s.length_m,
        (st::F_IP - st::F1) * s.length_m,
        s.pipe_area_m2,
        s.p_c_pa * 1e-5,
        s.u_lim_m_s,
        p.valve_i_max_ma,
        s.x0_m * 1e3
    )
}

/// M8 with `xi_pk` read as a load pressure (spec 000 3's alternative): the delay and the
/// settled throttle band, reversal and line velocity of both readings of `k`.
fn load_reading(r: &mut SuiteReport, p: &Params) -> Option<()> {
    let m = st::m8_on(st::streamline_load_reading(p)?, 10)?;
    let s = "M8 xi_pk as load pressure";
    let intro = "paper, Introduction: compressibility delay < 3 % of the stroke time";
    let d = m.unit_step.relative_delay;
    push(r, s, "t_d / T_s", "-", d, report(Some(0.03)), intro);
    let u_lim = m.streamline.u_lim_m_s;
    for (k, c) in [("T_s", &m.per_stroke_time), ("L_s/a", &m.per_wave_time)] {
        let fig24 = "paper Fig. 24: between 12 % and 26 %";
        let (lo, hi) = c.settled_band;
        push(
            r,
            s,
            &format!("k per {k}: throttle, lowest (second half)"),
            "-",
            lo,
            report(Some(0.12)),
            fig24,
        );
        push(
            r,
            s,
            &format!("k per {k}: throttle, highest (second half)"),
            "-",
            hi,
            report(Some(0.26)),
            fig24,
        );
        let fig26 = "paper Fig. 26: a small reversal at the beginning";
        push(
            r,
            s,
            &format!("k per {k}: backward travel from the start"),
            "um",
            c.reversal_m * 1e6,
            report(None),
            fig26,
        );
        let fig25 = "paper Fig. 25: line velocity always above zero once started";
        let u = c.u_min_settled_m_s / u_lim;
        push(
            r,
            s,
            &format!("k per {k}: lowest line velocity / u_lim (second half)"),
            "-",
            u,
            report(None),
            fig25,
        );
    }
    Some(())
}

fn controlled(r: &mut SuiteReport, s: &str, c: &ControlledStroke, u_lim: f64) {
    let src = "spec 000 5 M8: report only";
    let fig24 = "paper Fig. 24: between 12 % and 26 %";
    let fig26 = "paper Fig. 26: a small reversal at the beginning";
    let fig25 = "paper Fig. 25: line velocity always above zero once started";
    let (lo, hi) = c.settled_band;
    let (none, p12, p26) = (report(None), report(Some(0.12)), report(Some(0.26)));
    rows(
        r,
        s,
        &[
            (
                "relative time unit of k",
                "ms",
                c.time_unit_s * 1e3,
                none,
                src,
            ),
            ("throttle, lowest", "-", c.throttle_band.0, p12, fig24),
            ("throttle, highest", "-", c.throttle_band.1, p26, fig24),
            ("throttle, lowest (second half)", "-", lo, p12, fig24),
            ("throttle, highest (second half)", "-", hi, p26, fig24),
            (
                "sign changes of u - u_lim",
                "-",
                c.switches as f64,
                none,
                src,
            ),
            ("lowest piston velocity", "m/s", c.v_min_m_s, none, fig26),
            (
                "backward travel from the start",
                "um",
                c.reversal_m * 1e6,
                none,
                fig26,
            ),
            (
                "lowest line velocity / u_lim",
                "-",
                c.u_min_m_s / u_lim,
                none,
                fig25,
            ),
            (
                "lowest line velocity / u_lim (second half)",
                "-",
                c.u_min_settled_m_s / u_lim,
                none,
                fig25,
            ),
            (
                "peak line velocity / u_lim",
                "-",
                c.peak_relative_velocity,
                none,
                src,
            ),
            ("stroke covered in one T_s", "-", c.travel, none, src),
        ],
    );
}

/// The cyclic case: per-cycle figures reported, the Joukowsky step of every closure, the
/// conserved ring of the closed supply line, the steady velocities and the repeatability
/// judged; draws the plot.
pub(super) fn cycles(
    r: &mut SuiteReport,
    p: &Params,
    quick: bool,
    dir: &Path,
) -> Option<Result<PathBuf, SuiteError>> {
    let spec = CycleSpec::default_for_gt_fuel(if quick { 3 } else { 5 });
    let run = cyclic(p, &spec, 20)?;
    for (i, c) in run.cycles.iter().enumerate() {
        cycle_checks(r, &format!("cyclic {}", i + 1), c, p, &spec);
    }
    repeatability(r, &run);
    cycle_note(r, &run);
    let path = dir.join("moc-cyclic.svg");
    Some(cyclic_plot(&path, &run).map(|()| path))
}

fn cycle_checks(r: &mut SuiteReport, s: &str, c: &CycleFigures, p: &Params, spec: &CycleSpec) {
    let rep = "issue 12: cyclic operation, report";
    let bar = |x: f64| x * 1e-5;
    let none = report(None);
    let dip = bar(p.supply_pa - c.engage_inlet_min_pa);
    let rec = format!(
        "recovery to within {} % of Ps after the engage",
        spec.recovery_band * 100.0
    );
    let peak = bar(c.closure_rod.peak_pa);
    rows(
        r,
        s,
        &[
            (
                "engage peak, head valve end",
                "bar",
                bar(c.engage_peak_pa),
                none,
                rep,
            ),
            (
                "valve-inlet dip below Ps at the engage",
                "bar",
                dip,
                none,
                rep,
            ),
            (&rec, "ms", c.engage_recovery_s * 1e3, none, rep),
            (
                "rod valve-end peak after the closure",
                "bar",
                peak,
                none,
                rep,
            ),
            (
                "valve-inlet ring at the next engage",
                "bar",
                bar(c.residual_inlet_pa),
                none,
                rep,
            ),
        ],
    );
    cycle_judged(r, s, c);
}

/// What each cycle must do by spec 000's equations.
fn cycle_judged(r: &mut SuiteReport, s: &str, c: &CycleFigures) {
    let jk = "spec 000 2.3: a closure steps the valve end by B |Q| (Joukowsky)";
    let lossless =
        "spec 000 4: lossless Courant-1 line closed at the valve: period 4L/a', no decay";
    let steady = "spec 000 5 M3, M7: the steady state does not depend on the history";
    let step = |j: &ClosureJump| Judge::Relative {
        spec: j.joukowsky_pa * 1e-6,
        rel: 1e-3,
    };
    let jv = |v: f64| Judge::Relative { spec: v, rel: 1e-3 };
    let ring = c.closed_ring_last_pa / c.closed_ring_first_pa;
    let ring_j = Judge::Within {
        spec: 1.0,
        abs: 1e-6,
    };
    let (cr, ch) = (&c.closure_rod, &c.closure_head);
    let (ve, vr) = (c.extend_velocity_m_s, c.retract_velocity_m_s);
    rows(
        r,
        s,
        &[
            (
                "closure after extending: rod-line step",
                "MPa",
                cr.jump_pa * 1e-6,
                step(cr),
                jk,
            ),
            (
                "closure after retracting: head-line step",
                "MPa",
                ch.jump_pa * 1e-6,
                step(ch),
                jk,
            ),
            (
                "closed supply line: ring last / first period",
                "-",
                ring,
                ring_j,
                lossless,
            ),
            (
                "velocity at the end of the extension",
                "m/s",
                ve,
                jv(0.09880),
                steady,
            ),
            (
                "velocity at the end of the retraction",
                "m/s",
                vr,
                jv(-0.07181),
                steady,
            ),
        ],
    );
}

fn repeatability(r: &mut SuiteReport, run: &CyclicRun) {
    let n = run.cycles.len();
    if n < 2 {
        return;
    }
    let (a, b) = (&run.cycles[n - 2], &run.cycles[n - 1]);
    let d = |x: f64, y: f64| (x - y).abs() / y.abs();
    let s = "cyclic, last two cycles";
    let src = "periodic once the engage transients have died (autonomous equations, same inputs)";
    for (q, x) in [
        (
            "engage peak: relative difference",
            d(a.engage_peak_pa, b.engage_peak_pa),
        ),
        (
            "valve-inlet lowest: relative difference",
            d(a.engage_inlet_min_pa, b.engage_inlet_min_pa),
        ),
        (
            "rod peak after closure: relative difference",
            d(a.closure_rod.peak_pa, b.closure_rod.peak_pa),
        ),
    ] {
        push(r, s, q, "-", x, Judge::AtMost(0.01), src);
    }
    let drift = (b.end_position_m - a.end_position_m) * 1e6;
    push(
        r,
        s,
        "position drift per cycle",
        "um",
        drift,
        report(None),
        "issue 12: report",
    );
}

fn cycle_note(r: &mut SuiteReport, run: &CyclicRun) {
    let s = &run.spec;
    let mut t = format!(
        "cyclic operation (+-{} mA, {} / {} / {} / {} ms extend / closed / retract / closed, lag \
         bypassed): cycle | engage peak bar | inlet lowest bar | recovery ms | rod peak bar | \
         closed ring bar | end x mm",
        s.current_ma,
        s.extend_s * 1e3,
        s.closed_after_extend_s * 1e3,
        s.retract_s * 1e3,
        s.closed_after_retract_s * 1e3
    );
    for (i, c) in run.cycles.iter().enumerate() {
        t.push_str(&format!(
            "; {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3}",
            i + 1,
            c.engage_peak_pa * 1e-5,
            c.engage_inlet_min_pa * 1e-5,
            c.engage_recovery_s * 1e3,
            c.closure_rod.peak_pa * 1e-5,
            c.closed_ring_first_pa * 1e-5,
            c.end_position_m * 1e3
        ));
    }
    r.notes.push(t);
}

fn m8_plot(path: &Path, m: &M8, stroke_m: f64) -> Result<(), SuiteError> {
    let ts = m.unit_step.stroke_time_s;
    let u_lim = m.streamline.u_lim_m_s;
    let names = ["unit step", "Eq. 26, k per T_s", "Eq. 26, k per L_s/a"];
    let of = |f: &dyn Fn(&st::StreamlineSample) -> f64, i: usize| -> Series {
        let v = m.traces[i].iter().map(|o| (o.t_s / ts, f(o))).collect();
        (names[i].to_string(), v)
    };
    let x = (0..3).map(|i| of(&|o| o.x_m / stroke_m, i)).collect();
    let u = (0..3).map(|i| of(&|o| o.u_m_s / u_lim, i)).collect();
    let th = (0..3).map(|i| of(&|o| o.throttle, i)).collect();
    let panel = |caption: &str, series| Panel {
        caption: caption.to_string(),
        x_desc: "relative time t / T_s",
        series,
    };
    let panels = [
        panel("M8: relative piston position x / H", x),
        panel("M8: supply-line velocity at the valve / u_lim", u),
        panel("M8: relative throttle xi_r", th),
    ];
    stacked_panels(path, None, &panels)
}

fn cyclic_plot(path: &Path, run: &CyclicRun) -> Result<(), SuiteError> {
    let sm = &run.samples;
    let line = |name: &str,
                f: &dyn Fn(&crate::model::lines::cyclic::CyclicSample) -> f64|
     -> Series { (name.to_string(), sm.iter().map(|o| (o.t_s, f(o))).collect()) };
    let p = vec![
        line("valve inlet", &|o| o.p_inlet_pa * 1e-5),
        line("head chamber", &|o| o.p_chambers_pa.0 * 1e-5),
        line("rod chamber", &|o| o.p_chambers_pa.1 * 1e-5),
    ];
    let x = vec![line("position", &|o| o.x_m * 1e3)];
    let panels = [
        Panel::over_time("cyclic operation: pressures, bar", p),
        Panel::over_time("cyclic operation: position, mm", x),
    ];
    stacked_panels(path, None, &panels)
}
