//! Suite `gt-fuel`: the figures `ehas-model.md` section 7 gives for the default actuator.
//!
//! `open-step` (from 25 mm at rest, +5 mA from 10 ms, no load): in steady extension at
//! t = 0.1 s both models sit on the algebraic solution with friction and the ambient force on
//! the rod (about 0.09880 m/s, PH 18.67 bar, PR 25.48 bar); the piston reaches the 50 mm stop
//! before 0.5 s, where PH goes to Ps and PR to PL. "About" is read as 0.5 % on the velocity
//! and 0.05 bar on the pressures (the spec prints four significant digits).

use std::path::Path;

use super::{Check, Judge, SuiteError, SuiteOptions, SuiteReport};
use crate::config::HilConfig;
use crate::model::{AnyPlant, ModelKind};
use crate::scenario::{self, Scenario, Trace};

const SET: &str = "hil-config/gt-fuel.toml";
const OPEN_STEP: &str = "hil-config/scenarios/open-step.toml";
const SOURCE: &str = "ehas-model.md 7 (2026-12-15)";

/// Runs the suite.
pub fn run(opts: &SuiteOptions) -> Result<SuiteReport, SuiteError> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let cfg = HilConfig::load(Path::new(SET), &[])?;
    let sc = Scenario::load(Path::new(OPEN_STEP), &cfg)?;
    let mut report = SuiteReport::new(
        "gt-fuel",
        "gt-fuel EHAS, open-step figures of ehas-model.md section 7",
    );
    let mut traces = Vec::new();
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let mut plant = AnyPlant::new(kind, &cfg.first().params);
        let trace = scenario::run(&mut plant, kind, kind.as_str(), &cfg, &sc, &mut |_, _| {})
            .map_err(|e| SuiteError::Model(e.to_string()))?;
        open_step_checks(&mut report, kind.as_str(), &trace, &cfg);
        traces.push(trace);
    }
    let plot = opts.out_dir.join("gt-fuel-open-step.svg");
    let refs: Vec<&Trace> = traces.iter().collect();
    crate::validate::plot(&plot, "gt-fuel open-step: simplified and reference", &refs)
        .map_err(|e| SuiteError::Plot(e.to_string()))?;
    report.plots.push(plot);
    Ok(report)
}

/// The open-step figures of one model's trace.
fn open_step_checks(r: &mut SuiteReport, model: &str, t: &Trace, cfg: &HilConfig) {
    let p = &cfg.first().params;
    let at = |t_s: f64| {
        t.rows
            .iter()
            .min_by(|a, b| (a.t_s - t_s).abs().total_cmp(&(b.t_s - t_s).abs()))
            .map(|row| row.out)
            .unwrap_or_default()
    };
    let steady = at(0.1);
    let scen = format!("open-step ({model})");
    let mut push = |q: &str, unit: &str, ours: f64, judge: Judge| {
        r.checks
            .push(Check::new(&scen, q, unit, ours, judge).source(SOURCE));
    };
    push(
        "velocity at 0.1 s",
        "m/s",
        steady.velocity_m_s,
        Judge::Relative {
            spec: 0.09880,
            rel: 0.005,
        },
    );
    push(
        "PH at 0.1 s",
        "bar",
        steady.p_head_pa * 1e-5,
        Judge::Within {
            spec: 18.67,
            abs: 0.05,
        },
    );
    push(
        "PR at 0.1 s",
        "bar",
        steady.p_rod_pa * 1e-5,
        Judge::Within {
            spec: 25.48,
            abs: 0.05,
        },
    );
    let reached = t
        .rows
        .iter()
        .find(|row| row.out.at_extend_stop)
        .map(|row| row.t_s);
    push(
        "time to reach the 50 mm stop",
        "s",
        reached.unwrap_or(f64::NAN),
        Judge::AtMost(0.5),
    );
    let end = t.rows.last().map(|row| row.out).unwrap_or_default();
    push(
        "PH - Ps at the stop (end of run)",
        "bar",
        (end.p_head_pa - p.supply_pa) * 1e-5,
        Judge::Within {
            spec: 0.0,
            abs: 0.05,
        },
    );
    push(
        "PR - PL at the stop (end of run)",
        "bar",
        (end.p_rod_pa - p.return_pa) * 1e-5,
        Judge::Within {
            spec: 0.0,
            abs: 0.05,
        },
    );
}
