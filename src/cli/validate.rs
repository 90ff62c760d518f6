//! `ehas-hil validate`: both models on a scenario, the metrics table against the thresholds,
//! the SVG plot; exit 1 when a metric exceeds its threshold.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

use ehas_hil::model::{FrictionCompensation, ModelKind};
use ehas_hil::scenario::Scenario;
use ehas_hil::validate;

use super::common::{load, ConfigArgs, EXIT_FAILED, EXIT_OK};
use super::simulate::{simulate_one, with_suffix, write_csv};

#[derive(Args, Debug)]
pub struct ValidateArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
    /// Scenario file (TOML).
    #[arg(
        long,
        short = 's',
        default_value = "hil-config/scenarios/closed-step.toml"
    )]
    scenario: PathBuf,
    /// Output SVG plot.
    #[arg(long, default_value = "out/validate.svg")]
    plot: PathBuf,
    /// Override or add a threshold, e.g. `--threshold position_rms_pct=0.5` (repeatable).
    #[arg(long = "threshold", value_name = "NAME=VALUE")]
    thresholds: Vec<String>,
    /// Also write both traces as CSV next to the plot.
    #[arg(long)]
    csv: bool,
}

/// Runs `validate`.
pub fn run(a: ValidateArgs) -> Result<i32> {
    let ValidateArgs {
        cfg,
        scenario,
        plot,
        thresholds,
        csv,
    } = a;
    let cfg = load(&cfg)?;
    let sc = Scenario::load(&scenario, &cfg)?;
    let mut limits = sc.thresholds.clone();
    for t in &thresholds {
        let Some((name, value)) = t.split_once('=') else {
            bail!("--threshold {t}: expected NAME=VALUE");
        };
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .with_context(|| format!("--threshold {t}: {value:?} is not a number >= 0"))?;
        limits
            .set(name.trim(), v)
            .map_err(|e| anyhow::anyhow!("--threshold {t}: {e}"))?;
    }
    let reference = simulate_one(ModelKind::Reference, &cfg, &sc)?;
    let mut simp = simulate_one(ModelKind::Simplified, &cfg, &sc)?;
    let configured = cfg.params.friction_compensation;
    let other = match configured {
        FrictionCompensation::PreviousVelocity => FrictionCompensation::Paper,
        FrictionCompensation::Paper => FrictionCompensation::PreviousVelocity,
    };
    let mut alt_cfg = cfg.clone();
    alt_cfg.params.friction_compensation = other;
    let mut alt = simulate_one(ModelKind::Simplified, &alt_cfg, &sc)?;
    let name_of = |f: FrictionCompensation| match f {
        FrictionCompensation::PreviousVelocity => "simplified (comp.)",
        FrictionCompensation::Paper => "simplified (paper)",
    };
    simp.model = name_of(configured);
    alt.model = name_of(other);
    let m = validate::metrics(&sc, &simp, &reference);
    let m_alt = validate::metrics(&sc, &alt, &reference);
    println!(
        "scenario {} ({}), config {}, reference {} at {} s, {} ticks of {} s",
        sc.name,
        sc.description,
        cfg.source,
        cfg.params.integrator.as_str(),
        cfg.params.reference_dt_s,
        sc.ticks(cfg.params.tick_s),
        cfg.params.tick_s
    );
    print!(
        "{}",
        validate::table(
            &[(&format!("{} *", simp.model), m), (alt.model, m_alt)],
            &limits
        )
    );
    println!("(* is the configured form; thresholds apply to it)");
    if let Some(dir) = plot.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
    }
    let title = format!(
        "{}: simplified over reference ({})",
        sc.name, cfg.params.name
    );
    validate::plot(&plot, &title, &[&reference, &simp, &alt])?;
    println!("plot -> {}", plot.display());
    if csv {
        for t in [&reference, &simp] {
            let p = with_suffix(
                &plot,
                if t.model == "reference" {
                    "reference"
                } else {
                    "simplified"
                },
            );
            write_csv(&p, t)?;
            println!("csv -> {}", p.display());
        }
    }
    let failures = validate::check(&m, &limits);
    if failures.is_empty() {
        println!("PASS: every threshold met");
        Ok(EXIT_OK)
    } else {
        for f in &failures {
            println!("FAIL: {} = {:.4} exceeds {}", f.name, f.value, f.limit);
        }
        Ok(EXIT_FAILED)
    }
}
