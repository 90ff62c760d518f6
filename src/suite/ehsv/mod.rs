//! Suite `ehsv`: the two-stage flapper-nozzle servovalve of seed 004, scenarios E1-E9 of
//! `shared/design/seed-systems/004-flapper-nozzle-ehsv.md` section 6 ("spec").
//!
//! E1-E3 run the valve stage alone (its full form at 10 us, gt-fuel's `GPF`); E4-E7 and E9
//! thesis mode (`hil-config/ehsv-thesis.toml`) in closed loop with the P(I) controller of
//! spec 2.4 sampled at the 1 ms tick; E8 use (A), `hil-config/gt-fuel-ehsv.toml` on gt-fuel's
//! `open-step` and `closed-step` scenarios. Tolerances are the spec's: 1 % on times and
//! positions, 2 % where friction decides. The spec's figures are derived (its scripts), not
//! the thesis's; the thesis prints none of them.

mod plot;
mod thesis;
mod valve;

use std::path::Path;

use super::{Check, Judge, SuiteError, SuiteOptions, SuiteReport};
use crate::config::HilConfig;
use crate::model::valve::flapper_nozzle::EhsvParams;
use crate::model::{AnyPlant, ModelKind, Params};
use crate::scenario::{self, Scenario, Trace};

/// The use (A) parameter set.
pub const USE_A_SET: &str = "hil-config/gt-fuel-ehsv.toml";
/// The thesis-mode parameter set.
pub const THESIS_SET: &str = "hil-config/ehsv-thesis.toml";
const SPEC: &str = "spec 004 6";

/// Runs the suite.
pub fn run(opts: &SuiteOptions) -> Result<SuiteReport, SuiteError> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let a = HilConfig::load(Path::new(USE_A_SET), &[])?;
    let b = HilConfig::load(Path::new(THESIS_SET), &[])?;
    let mut r = SuiteReport::new(
        "ehsv",
        "flapper-nozzle servovalve (seed 004): valve E1-E3, thesis mode E4-E7, E9, use (A) E8",
    );
    let e = valve_params(&a.first().params)?;
    valve::e1(&mut r, e, opts.quick);
    valve::e2(&mut r, e);
    valve::e3(&mut r, e);
    let pb = &b.first().params;
    let step5 = thesis::e4(&mut r, pb)?;
    thesis::e5(&mut r, pb)?;
    thesis::e6(&mut r, pb)?;
    thesis::e6_compressible(&mut r, pb)?;
    thesis::e7(&mut r, pb)?;
    e8(&mut r, &a)?;
    thesis::e9(&mut r, pb, opts.quick)?;
    thesis::e9_friction(&mut r, pb)?;
    let path = opts.out_dir.join("ehsv-e4-step5.svg");
    plot::spool_flapper_jack(
        &path,
        "EHSV thesis mode, E4 5 mm step (reference form, hys 0)",
        &step5,
    )?;
    r.plots.push(path);
    r.notes.push(
        "figures are the spec's derived targets (its scripts at 1 us); the thesis prints none"
            .into(),
    );
    Ok(r)
}

/// The EHSV parameters of a loaded set.
fn valve_params(p: &Params) -> Result<EhsvParams, SuiteError> {
    p.ehsv
        .map(|s| s.valve)
        .ok_or_else(|| SuiteError::Model(format!("{} has no [ehsv] section", p.name)))
}

/// Adds a check.
fn push(r: &mut SuiteReport, scen: &str, q: &str, unit: &str, ours: f64, judge: Judge) {
    r.checks
        .push(Check::new(scen, q, unit, ours, judge).source(SPEC));
}

/// `Relative` with `rel`.
fn rel(spec: f64, rel: f64) -> Judge {
    Judge::Relative { spec, rel }
}

/// The row of `t` nearest `t_s`.
fn at(t: &Trace, t_s: f64) -> crate::model::PlantOutputs {
    t.rows
        .iter()
        .min_by(|a, b| (a.t_s - t_s).abs().total_cmp(&(b.t_s - t_s).abs()))
        .map(|row| row.out)
        .unwrap_or_default()
}

/// E8: use (A) on gt-fuel's open-step (steady extension at 5 mA) in both models, and the
/// closed-step position RMS against the current-lag valve.
fn e8(r: &mut SuiteReport, a: &HilConfig) -> Result<(), SuiteError> {
    let lag = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[])?;
    let open = Scenario::load(Path::new("hil-config/scenarios/open-step.toml"), a)?;
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let t = run_scenario(a, &open, kind)?;
        let s = at(&t, 0.1);
        let scen = format!("E8 open-step ({})", kind.as_str());
        push(
            r,
            &scen,
            "velocity at 0.1 s",
            "m/s",
            s.velocity_m_s,
            rel(0.09925, 0.01),
        );
        push(
            r,
            &scen,
            "PH at 0.1 s",
            "bar",
            s.p_head_pa * 1e-5,
            rel(18.68, 0.01),
        );
        push(
            r,
            &scen,
            "PR at 0.1 s",
            "bar",
            s.p_rod_pa * 1e-5,
            rel(25.48, 0.01),
        );
    }
    let closed = Scenario::load(Path::new("hil-config/scenarios/closed-step.toml"), a)?;
    let ours = run_scenario(a, &closed, ModelKind::Reference)?;
    let theirs = run_scenario(&lag, &closed, ModelKind::Reference)?;
    let n = ours.rows.len().min(theirs.rows.len()).max(1);
    let ss: f64 = ours
        .rows
        .iter()
        .zip(&theirs.rows)
        .map(|(x, y)| (x.out.position_m - y.out.position_m).powi(2))
        .sum();
    push(
        r,
        "E8 closed-step (reference)",
        "position RMS, EHSV - current lag",
        "mm",
        (ss / n as f64).sqrt() * 1e3,
        Judge::Report { spec: None },
    );
    Ok(())
}

/// One model of `cfg` on `sc`.
fn run_scenario(cfg: &HilConfig, sc: &Scenario, kind: ModelKind) -> Result<Trace, SuiteError> {
    let mut plant = AnyPlant::new(kind, &cfg.first().params);
    scenario::run(&mut plant, kind, kind.as_str(), cfg, sc, &mut |_, _| {})
        .map_err(|e| SuiteError::Model(e.to_string()))
}
