//! Offline validation: simplified against reference on a scenario (spec section 7 metrics),
//! and the SVG plot of the paper's Figs. 5-7 (simplified over reference).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::config::{ConfigError, HilConfig};
use crate::model::{AnyPlant, ModelKind};
use crate::scenario::{self, ChosenSet, ParameterSetError, Scenario, SetOrigin, Thresholds, Trace};

/// Metrics of one model against the reference (spec section 7).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// The step the errors are expressed against, m.
    pub step_m: f64,
    /// Position RMS error, m.
    pub position_rms_m: f64,
    /// Position max absolute error, m.
    pub position_max_m: f64,
    /// Position RMS error, % of the step.
    pub position_rms_pct: f64,
    /// Position max error, % of the step.
    pub position_max_pct: f64,
    /// Peak |velocity| of the model under test, m/s.
    pub peak_velocity_m_s: f64,
    /// Peak |velocity| of the reference, m/s.
    pub reference_peak_velocity_m_s: f64,
    /// Peak-velocity error, % of the reference's peak (signed: positive = faster).
    pub peak_velocity_pct: f64,
    /// The instant the steady-state pressures are compared, s.
    pub steady_at_s: f64,
    /// Head pressure difference at `steady_at_s`, Pa.
    pub steady_p_head_err_pa: f64,
    /// Rod pressure difference at `steady_at_s`, Pa.
    pub steady_p_rod_err_pa: f64,
    /// Larger of the two, % of the supply pressure.
    pub steady_pressure_pct: f64,
    /// Settling time of the model under test, s (`NaN`: did not settle).
    pub settling_time_s: f64,
    /// Settling time of the reference, s.
    pub reference_settling_time_s: f64,
    /// Absolute settling-time difference, s.
    pub settling_diff_s: f64,
}

/// The time after which the position stays within `band_m` of its final value (NaN if the
/// trace ends outside the band, which cannot happen, or is empty).
fn settling_time(trace: &Trace, band_m: f64) -> f64 {
    let Some(last) = trace.rows.last() else {
        return f64::NAN;
    };
    let fin = last.out.position_m;
    let mut t_settle = trace.rows[0].t_s;
    for r in &trace.rows {
        if (r.out.position_m - fin).abs() > band_m {
            t_settle = r.t_s;
        }
    }
    t_settle
}

/// The distance between the smallest and the largest of `xs` (`-inf` when empty).
fn span(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in xs {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    hi - lo
}

/// The step the errors are expressed against, m: the scenario's `step_m`, else the span of
/// the reference's position reference (of its position in open loop), else 1.
fn step_of(scenario: &Scenario, reference: &Trace) -> f64 {
    scenario.step_m.unwrap_or_else(|| {
        let refs: Vec<f64> = reference
            .rows
            .iter()
            .map(|r| r.reference_m)
            .filter(|x| x.is_finite())
            .collect();
        let s = if refs.is_empty() {
            span(reference.rows.iter().map(|r| r.out.position_m))
        } else {
            span(refs.into_iter())
        };
        if s > 0.0 {
            s
        } else {
            1.0
        }
    })
}

/// The position errors and the peak velocities over the first `n` rows of both traces.
struct TraceErrors {
    /// Position RMS error, m.
    rms_m: f64,
    /// Position max absolute error, m.
    max_m: f64,
    /// Peak |velocity| of the model under test, m/s.
    peak_v_m_s: f64,
    /// Peak |velocity| of the reference, m/s.
    reference_peak_v_m_s: f64,
}

/// Compares the first `n` rows of `test` and `reference`.
fn trace_errors(test: &Trace, reference: &Trace, n: usize) -> TraceErrors {
    let (mut se, mut emax) = (0.0_f64, 0.0_f64);
    let (mut vpk, mut vpk_ref) = (0.0_f64, 0.0_f64);
    for i in 0..n {
        let e = test.rows[i].out.position_m - reference.rows[i].out.position_m;
        se += e * e;
        emax = emax.max(e.abs());
        vpk = vpk.max(test.rows[i].out.velocity_m_s.abs());
        vpk_ref = vpk_ref.max(reference.rows[i].out.velocity_m_s.abs());
    }
    TraceErrors {
        rms_m: if n > 0 { (se / n as f64).sqrt() } else { 0.0 },
        max_m: emax,
        peak_v_m_s: vpk,
        reference_peak_v_m_s: vpk_ref,
    }
}

/// The row where the steady-state pressures are compared (of the first `n`, the one nearest
/// the scenario's `steady_at_s`, default its end), and that instant, s.
fn steady_row(scenario: &Scenario, reference: &Trace, n: usize) -> (usize, f64) {
    let steady_at_s = scenario.steady_at_s.unwrap_or(scenario.duration_s);
    let dt = if n > 1 {
        reference.rows[1].t_s - reference.rows[0].t_s
    } else {
        1.0
    };
    let k = ((steady_at_s / dt).round() as usize).min(n.saturating_sub(1));
    (k, steady_at_s)
}

/// Computes the metrics of `test` against `reference` (same scenario, same tick).
pub fn metrics(scenario: &Scenario, test: &Trace, reference: &Trace) -> Metrics {
    let n = test.rows.len().min(reference.rows.len());
    let step_m = step_of(scenario, reference);
    let e = trace_errors(test, reference, n);
    let (k, steady_at_s) = steady_row(scenario, reference, n);
    let (a, b) = (&test.rows[k].out, &reference.rows[k].out);
    let eh = a.p_head_pa - b.p_head_pa;
    let er = a.p_rod_pa - b.p_rod_pa;
    let band = scenario.settle_band_pct / 100.0 * step_m;
    let ts = settling_time(test, band);
    let tr = settling_time(reference, band);
    let (vpk, vpk_ref) = (e.peak_v_m_s, e.reference_peak_v_m_s);
    Metrics {
        step_m,
        position_rms_m: e.rms_m,
        position_max_m: e.max_m,
        position_rms_pct: 100.0 * e.rms_m / step_m,
        position_max_pct: 100.0 * e.max_m / step_m,
        peak_velocity_m_s: vpk,
        reference_peak_velocity_m_s: vpk_ref,
        peak_velocity_pct: if vpk_ref > 0.0 {
            100.0 * (vpk - vpk_ref) / vpk_ref
        } else {
            0.0
        },
        steady_at_s,
        steady_p_head_err_pa: eh,
        steady_p_rod_err_pa: er,
        steady_pressure_pct: 100.0 * eh.abs().max(er.abs()) / b.supply_pa.max(1.0),
        settling_time_s: ts,
        reference_settling_time_s: tr,
        settling_diff_s: (ts - tr).abs(),
    }
}

/// One threshold exceeded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Failure {
    /// Threshold name.
    pub name: &'static str,
    /// Measured value.
    pub value: f64,
    /// The limit.
    pub limit: f64,
}

/// The thresholds `m` exceeds.
pub fn check(m: &Metrics, t: &Thresholds) -> Vec<Failure> {
    let mut f = Vec::new();
    let mut test = |name: &'static str, value: f64, limit: Option<f64>| {
        if let Some(limit) = limit {
            if value.is_nan() || value > limit {
                f.push(Failure { name, value, limit });
            }
        }
    };
    test("position_rms_pct", m.position_rms_pct, t.position_rms_pct);
    test("position_max_pct", m.position_max_pct, t.position_max_pct);
    test(
        "peak_velocity_pct",
        m.peak_velocity_pct.abs(),
        t.peak_velocity_pct,
    );
    test(
        "steady_pressure_pct",
        m.steady_pressure_pct,
        t.steady_pressure_pct,
    );
    test("settling_time_s", m.settling_diff_s, t.settling_time_s);
    f
}

/// One row of [`table`]: its label, the cell of one column, its threshold.
type TableRow = (&'static str, fn(&Metrics) -> String, Option<f64>);

/// The peak velocities of the model and of the reference, mm/s.
fn peak_velocity_cell(m: &Metrics) -> String {
    format!(
        "{:.2} [{:.2}]",
        m.peak_velocity_m_s * 1e3,
        m.reference_peak_velocity_m_s * 1e3
    )
}

/// The steady head and rod pressure differences, bar.
fn steady_pressures_cell(m: &Metrics) -> String {
    format!(
        "{:+.3} / {:+.3}",
        m.steady_p_head_err_pa * 1e-5,
        m.steady_p_rod_err_pa * 1e-5
    )
}

/// The settling times of the model and of the reference and their difference, ms.
fn settling_cell(m: &Metrics) -> String {
    format!(
        "{:.0} [{:.0}] {:.0}",
        m.settling_time_s * 1e3,
        m.reference_settling_time_s * 1e3,
        m.settling_diff_s * 1e3
    )
}

/// The rows of [`table`], in order, with the thresholds of `t`.
fn table_rows(t: &Thresholds) -> [TableRow; 10] {
    [
        ("step (mm)", |m| format!("{:.3}", m.step_m * 1e3), None),
        (
            "position RMS error (mm)",
            |m| format!("{:.4}", m.position_rms_m * 1e3),
            None,
        ),
        (
            "position RMS error (% of step)",
            |m| format!("{:.3}", m.position_rms_pct),
            t.position_rms_pct,
        ),
        (
            "position max error (mm)",
            |m| format!("{:.4}", m.position_max_m * 1e3),
            None,
        ),
        (
            "position max error (% of step)",
            |m| format!("{:.3}", m.position_max_pct),
            t.position_max_pct,
        ),
        ("peak velocity (mm/s) [ref]", peak_velocity_cell, None),
        (
            "peak-velocity error (%)",
            |m| format!("{:+.3}", m.peak_velocity_pct),
            t.peak_velocity_pct,
        ),
        ("steady dPH / dPR (bar)", steady_pressures_cell, None),
        (
            "steady pressure error (% of Ps)",
            |m| format!("{:.3}", m.steady_pressure_pct),
            t.steady_pressure_pct,
        ),
        (
            "settling time (ms) [ref] diff",
            settling_cell,
            t.settling_time_s.map(|x| x * 1e3),
        ),
    ]
}

/// The metrics table: one column per simplified variant, with the thresholds.
pub fn table(columns: &[(&str, Metrics)], t: &Thresholds) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let lim = |x: Option<f64>| x.map(|v| format!("{v}")).unwrap_or_else(|| "-".into());
    let _ = write!(s, "{:<34}", "metric (simplified vs reference)");
    for (name, _) in columns {
        let _ = write!(s, " {name:>22}");
    }
    let _ = writeln!(s, " {:>10}", "threshold");
    for (label, f, limit) in table_rows(t) {
        let _ = write!(s, "{label:<34}");
        for (_, m) in columns {
            let _ = write!(s, " {:>22}", f(m));
        }
        let _ = writeln!(s, " {:>10}", lim(limit));
    }
    s
}

/// How one scenario of [`validate_all`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// Every threshold met.
    Pass,
    /// A threshold exceeded.
    Fail,
    /// A model went invalid (non-finite or out-of-bounds state): no metrics.
    Invalid,
}

impl Outcome {
    /// Upper-case label for the table.
    pub fn label(self) -> &'static str {
        match self {
            Outcome::Pass => "PASS",
            Outcome::Fail => "FAIL",
            Outcome::Invalid => "INVALID",
        }
    }
}

/// One scenario of [`validate_all`]: the configured simplified model against the reference.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScenarioResult {
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file.
    pub file: String,
    /// The parameter set it ran against.
    pub parameter_set: String,
    /// Where that set came from: `scenario` (its `parameter_set`), `-c` or `default`.
    pub parameter_set_from: &'static str,
    /// Pass, fail or invalid.
    pub outcome: Outcome,
    /// The thresholds applied (the scenario's, with `--threshold` overrides).
    pub thresholds: Thresholds,
    /// The metrics (absent when a model went invalid).
    pub metrics: Option<Metrics>,
    /// The thresholds exceeded.
    pub failures: Vec<Failure>,
    /// Why a model went invalid.
    pub error: Option<String>,
}

/// Every scenario of a folder, each against its own parameter set.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AllResults {
    /// One entry per scenario, in file-name order.
    pub scenarios: Vec<ScenarioResult>,
    /// How many passed.
    pub passed: usize,
    /// How many exceeded a threshold.
    pub failed: usize,
    /// How many had a model go invalid.
    pub invalid: usize,
}

impl AllResults {
    /// The process exit code: 2 if any model went invalid, else 1 if any threshold was
    /// exceeded, else 0.
    pub fn exit_code(&self) -> i32 {
        if self.invalid > 0 {
            2
        } else if self.failed > 0 {
            1
        } else {
            0
        }
    }
}

/// Errors of [`validate_all`] before any simulation (a bad folder, scenario or set).
#[derive(Debug, thiserror::Error)]
pub enum AllError {
    /// The folder cannot be listed.
    #[error("{dir}: cannot list scenarios: {reason}")]
    Dir {
        /// The folder.
        dir: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The folder holds no `*.toml` scenario.
    #[error("{dir}: no scenario (*.toml) in this folder")]
    Empty {
        /// The folder.
        dir: String,
    },
    /// A scenario's parameter set cannot be chosen or loaded.
    #[error(transparent)]
    Set(#[from] ParameterSetError),
    /// A scenario file is invalid.
    #[error(transparent)]
    Scenario(#[from] ConfigError),
}

/// One scenario of [`validate_all`], loaded: its file, parameter set (and where that came
/// from) and the scenario.
type LoadedScenario = (PathBuf, HilConfig, ChosenSet, Scenario);

/// Lists and loads every scenario of `dir` with its parameter set, before any simulation.
fn load_all(
    dir: &Path,
    explicit: Option<&Path>,
    sets: &[String],
) -> Result<Vec<LoadedScenario>, AllError> {
    let files = scenario::scenario_files(dir).map_err(|e| AllError::Dir {
        dir: dir.display().to_string(),
        reason: e.to_string(),
    })?;
    if files.is_empty() {
        return Err(AllError::Empty {
            dir: dir.display().to_string(),
        });
    }
    let mut loaded = Vec::with_capacity(files.len());
    for f in &files {
        let (cfg, chosen) = scenario::load_parameter_set(f, explicit, sets)?;
        let sc = Scenario::load(f, &cfg)?;
        loaded.push((f.clone(), cfg, chosen, sc));
    }
    Ok(loaded)
}

/// Runs the scenario on model `kind`; an invalid model's error tells when and with which
/// integrator settings.
fn run_model(kind: ModelKind, cfg: &HilConfig, sc: &Scenario) -> Result<Trace, String> {
    let params = &cfg.first().params;
    let mut plant = AnyPlant::new(kind, params);
    scenario::run(&mut plant, kind, kind.as_str(), cfg, sc, &mut |_, _| {}).map_err(|e| {
        format!(
            "{e} (t = {} s; simulation.integrator = {}, reference_dt_s = {})",
            (e.tick + 1) as f64 * params.tick_s,
            params.integrator.as_str(),
            params.reference_dt_s
        )
    })
}

/// What one scenario gave: its outcome, metrics, failures and error.
type Judged = (Outcome, Option<Metrics>, Vec<Failure>, Option<String>);

/// Runs the reference, then the simplified model, and judges the metrics by `thresholds`.
fn run_and_judge(cfg: &HilConfig, sc: &Scenario, thresholds: &Thresholds) -> Judged {
    let traces = run_model(ModelKind::Reference, cfg, sc)
        .and_then(|r| run_model(ModelKind::Simplified, cfg, sc).map(|s| (r, s)));
    match traces {
        Ok((reference, simplified)) => {
            let m = metrics(sc, &simplified, &reference);
            let failures = check(&m, thresholds);
            let outcome = if failures.is_empty() {
                Outcome::Pass
            } else {
                Outcome::Fail
            };
            (outcome, Some(m), failures, None)
        }
        Err(e) => (Outcome::Invalid, None, Vec::new(), Some(e)),
    }
}

/// The name a result gives the origin of its parameter set.
fn origin_name(origin: SetOrigin) -> &'static str {
    match origin {
        SetOrigin::Explicit => "-c",
        SetOrigin::Scenario => "scenario",
        SetOrigin::Default => "default",
    }
}

/// Runs one loaded scenario, its thresholds with `overrides`.
fn run_scenario(loaded: LoadedScenario, overrides: &[(String, f64)]) -> ScenarioResult {
    let (file, cfg, chosen, sc) = loaded;
    let thresholds = sc.thresholds.with_overrides(overrides);
    let (outcome, metrics, failures, error) = run_and_judge(&cfg, &sc, &thresholds);
    ScenarioResult {
        scenario: sc.name.clone(),
        file: file.display().to_string(),
        parameter_set: chosen.path.display().to_string(),
        parameter_set_from: origin_name(chosen.origin),
        outcome,
        thresholds,
        metrics,
        failures,
        error,
    }
}

/// Runs every scenario (`*.toml`) of `dir` against its own parameter set (or `explicit`, the
/// `-c` set, for all of them), `sets` applied to each set and `overrides` to each scenario's
/// thresholds. `on_start(index, count, file, set)` is called before each scenario. Every
/// scenario and set is loaded first, so a bad file fails before any simulation.
pub fn validate_all(
    dir: &Path,
    explicit: Option<&Path>,
    sets: &[String],
    overrides: &[(String, f64)],
    on_start: &mut dyn FnMut(usize, usize, &Path, &ChosenSet),
) -> Result<AllResults, AllError> {
    let loaded = load_all(dir, explicit, sets)?;
    let n = loaded.len();
    let mut results = AllResults {
        scenarios: Vec::with_capacity(n),
        passed: 0,
        failed: 0,
        invalid: 0,
    };
    for (i, one) in loaded.into_iter().enumerate() {
        on_start(i, n, &one.0, &one.2);
        let r = run_scenario(one, overrides);
        match r.outcome {
            Outcome::Pass => results.passed += 1,
            Outcome::Fail => results.failed += 1,
            Outcome::Invalid => results.invalid += 1,
        }
        results.scenarios.push(r);
    }
    Ok(results)
}

/// One metric column of [`all_table`].
struct AllColumn {
    /// Its heading.
    heading: &'static str,
    /// The metric shown.
    metric: fn(&Metrics) -> f64,
    /// Its threshold, if the scenario sets one.
    limit: fn(&Thresholds) -> Option<f64>,
    /// The factor the metric and its threshold are shown multiplied by (1e3: s as ms).
    scale: f64,
}

impl AllColumn {
    /// The cell of one scenario: `value <= limit` when met, `value > limit` when exceeded
    /// (or not a number), the value alone without a limit, `-` without metrics.
    fn cell(&self, r: &ScenarioResult) -> String {
        let Some(m) = &r.metrics else {
            return "-".into();
        };
        let v = (self.metric)(m);
        let shown = format!("{:.3}", v * self.scale);
        match (self.limit)(&r.thresholds) {
            None => shown,
            Some(limit) => {
                let l = limit * self.scale;
                if v.is_nan() || v > limit {
                    format!("{shown} > {l}")
                } else {
                    format!("{shown} <= {l}")
                }
            }
        }
    }
}

/// The metric columns of [`all_table`], in order.
fn all_columns() -> [AllColumn; 5] {
    let col = |heading, metric, limit, scale| AllColumn {
        heading,
        metric,
        limit,
        scale,
    };
    [
        col(
            "position RMS %",
            |m| m.position_rms_pct,
            |t| t.position_rms_pct,
            1.0,
        ),
        col(
            "position max %",
            |m| m.position_max_pct,
            |t| t.position_max_pct,
            1.0,
        ),
        col(
            "peak velocity %",
            |m| m.peak_velocity_pct.abs(),
            |t| t.peak_velocity_pct,
            1.0,
        ),
        col(
            "steady pressure %",
            |m| m.steady_pressure_pct,
            |t| t.steady_pressure_pct,
            1.0,
        ),
        col(
            "settling diff ms",
            |m| m.settling_diff_s,
            |t| t.settling_time_s,
            1e3,
        ),
    ]
}

/// The width of a column: its widest entry, at least its heading's.
fn column_width(entries: impl Iterator<Item = usize>, heading: &str) -> usize {
    entries.max().unwrap_or(0).max(heading.len())
}

/// The table of [`validate_all`]: one row per scenario (its parameter set, each thresholded
/// metric as `value <= limit` when met, `value > limit` when exceeded, the value alone when
/// the scenario sets no limit), then the failures, the invalid runs and a summary line.
pub fn all_table(results: &AllResults) -> String {
    use std::fmt::Write as _;
    let mut s = all_rows(results);
    for r in &results.scenarios {
        for f in &r.failures {
            let _ = writeln!(
                s,
                "FAIL {}: {} = {:.4} exceeds {}",
                r.scenario, f.name, f.value, f.limit
            );
        }
        if let Some(e) = &r.error {
            let _ = writeln!(s, "INVALID {}: {e}", r.scenario);
        }
    }
    let _ = writeln!(
        s,
        "{} scenarios: {} pass, {} fail, {} invalid (simplified model in its configured form against the reference)",
        results.scenarios.len(),
        results.passed,
        results.failed,
        results.invalid
    );
    s
}

/// The heading and one row per scenario of [`all_table`], its columns aligned.
fn all_rows(results: &AllResults) -> String {
    use std::fmt::Write as _;
    let rows = &results.scenarios;
    let cols = all_columns();
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| cols.iter().map(|c| c.cell(r)).collect())
        .collect();
    let w_sc = column_width(rows.iter().map(|r| r.scenario.len()), "scenario");
    let w_set = column_width(rows.iter().map(|r| r.parameter_set.len()), "parameter set");
    let widths: Vec<usize> = cols
        .iter()
        .enumerate()
        .map(|(i, c)| column_width(cells.iter().map(|row| row[i].len()), c.heading))
        .collect();
    let mut s = String::new();
    let _ = write!(s, "{:<w_sc$}  {:<w_set$}", "scenario", "parameter set");
    for (c, w) in cols.iter().zip(&widths) {
        let _ = write!(s, "  {:>w$}", c.heading);
    }
    let _ = writeln!(s, "  result");
    for (r, row) in rows.iter().zip(&cells) {
        let _ = write!(s, "{:<w_sc$}  {:<w_set$}", r.scenario, r.parameter_set);
        for (cell, w) in row.iter().zip(&widths) {
            let _ = write!(s, "  {cell:>w$}");
        }
        let _ = writeln!(s, "  {}", r.outcome.label());
    }
    s
}

/// Errors writing the plot.
#[derive(Debug, thiserror::Error)]
#[error("cannot write plot {path}: {reason}")]
pub struct PlotError {
    /// The output file.
    pub path: String,
    /// Why.
    pub reason: String,
}

/// Writes an SVG of position, position error, velocity, both chamber pressures and current,
/// each trace in `traces` overlaid (the first is drawn as the reference).
pub fn plot(path: &Path, title: &str, traces: &[&Trace]) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| plot_error(path, e);
    let root = SVGBackend::new(path, (1100, 1500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(&e))?;
    let panels = root.split_evenly((6, 1));
    let t_end = traces
        .iter()
        .filter_map(|t| t.rows.last())
        .map(|r| r.t_s)
        .fold(0.0, f64::max)
        .max(1e-3);
    let panel = |area: &PlotArea, label: &str, series: &[PlotSeries], colour_offset: usize| {
        draw_panel(area, label, series, colour_offset, t_end).map_err(|e| err(&e))
    };
    // Panel 1: position; panel 2: position error against the first trace; then the others.
    let [(label, get), others @ ..] = plot_quantities();
    panel(&panels[0], label, &quantity_series(traces, get), 0)?;
    panel(
        &panels[1],
        "position error (mm)",
        &position_error_series(traces),
        1,
    )?;
    for ((label, get), area) in others.iter().zip(&panels[2..]) {
        panel(area, label, &quantity_series(traces, *get), 0)?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// A [`PlotError`] for `path`.
fn plot_error(path: &Path, e: &dyn std::fmt::Display) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// One panel of [`plot`].
type PlotArea<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// One line of a panel: its legend and its points (t in s, value).
type PlotSeries = (String, Vec<(f64, f64)>);

/// A quantity of a trace row in the unit its panel shows.
type PlotGet = fn(&crate::scenario::TraceRow) -> f64;

/// The colours of a panel's lines, taken in turn (the reference's first: blue).
const PLOT_COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];

/// The quantities [`plot`] draws a panel of each, with their panel labels, in order.
fn plot_quantities() -> [(&'static str, PlotGet); 5] {
    [
        ("position (mm)", |r| r.out.position_m * 1e3),
        ("velocity (mm/s)", |r| r.out.velocity_m_s * 1e3),
        ("head pressure PH (bar)", |r| r.out.p_head_pa * 1e-5),
        ("rod pressure PR (bar)", |r| r.out.p_rod_pa * 1e-5),
        ("lagged current (mA)", |r| r.out.lagged_current_ma),
    ]
}

/// One line per trace, named after its model: `get` of every row against time.
fn quantity_series(traces: &[&Trace], get: PlotGet) -> Vec<PlotSeries> {
    traces
        .iter()
        .map(|t| {
            (
                t.model.to_string(),
                t.rows.iter().map(|r| (r.t_s, get(r))).collect(),
            )
        })
        .collect()
}

/// One line per trace after the first: its position minus the first's, mm, row by row.
fn position_error_series(traces: &[&Trace]) -> Vec<PlotSeries> {
    let base = traces[0];
    traces[1..]
        .iter()
        .map(|t| {
            (
                format!("{} - {}", t.model, base.model),
                t.rows
                    .iter()
                    .zip(&base.rows)
                    .map(|(a, b)| (a.t_s, (a.out.position_m - b.out.position_m) * 1e3))
                    .collect(),
            )
        })
        .collect()
}

/// The y range of a panel: the finite values of every series, padded by 8 % (0 to 1 when
/// there are none).
fn y_range(series: &[PlotSeries]) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts) in series {
        for (_, y) in pts {
            if y.is_finite() {
                lo = lo.min(*y);
                hi = hi.max(*y);
            }
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9 + hi.abs() * 1e-6);
    (lo - pad)..(hi + pad)
}

/// Draws one panel: `series` over 0 to `t_end` s with its legend; the series' colours start
/// at `colour_offset` in [`PLOT_COLOURS`] (offset 0: the first is the thick reference).
fn draw_panel(
    area: &PlotArea,
    label: &str,
    series: &[PlotSeries],
    colour_offset: usize,
    t_end: f64,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(70)
        .caption(label, ("sans-serif", 16))
        .build_cartesian_2d(0.0..t_end, y_range(series))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = PLOT_COLOURS[(i + colour_offset) % PLOT_COLOURS.len()];
        let width = if i + colour_offset == 0 { 3 } else { 1 };
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(width)))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
}
