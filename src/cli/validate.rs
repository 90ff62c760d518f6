//! `ehas-hil validate`: both models on a scenario (on the parameter set it names, or `-c`),
//! the metrics table against the thresholds, the SVG plot; exit 1 when a metric exceeds its
//! threshold. `--all`: every scenario of a folder, each on its own set, in one table.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use ehas_hil::model::{FrictionCompensation, ModelKind};
use ehas_hil::scenario::{self, Scenario};
use ehas_hil::validate;

use super::common::{load_for_scenario, ScenarioConfigArgs, EXIT_FAILED, EXIT_OK};
use super::simulate::{select_actuators, simulate_one, with_suffix, write_csv};

#[derive(Args, Debug)]
pub struct ValidateArgs {
    #[command(flatten)]
    cfg: ScenarioConfigArgs,
    /// Scenario file (TOML).
    #[arg(
        long,
        short = 's',
        default_value = "hil-config/scenarios/closed-step.toml",
        conflicts_with = "all"
    )]
    scenario: PathBuf,
    /// Run a validation suite instead: a system's specified scenarios, each figure against
    /// the spec's value and tolerance (`--suite list` names them; `all` runs every one);
    /// exits 1 if any check fails.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["all", "csv", "actuators"])]
    suite: Option<String>,
    /// With --suite: the folder for the suite's plots.
    #[arg(long, default_value = "out/suite", requires = "suite")]
    out: PathBuf,
    /// With --suite: the shorter runs a suite offers (the checks stay the same).
    #[arg(long, requires = "suite")]
    quick: bool,
    /// Run every scenario (*.toml) of --dir, each against its own parameter set, and print
    /// one table; exits 1 if any fails, 2 if any model goes invalid.
    #[arg(long)]
    all: bool,
    /// The folder of --all.
    #[arg(long, default_value = "hil-config/scenarios", requires = "all")]
    dir: PathBuf,
    /// With --all or --suite: print the results as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Output SVG plot.
    #[arg(long, default_value = "out/validate.svg")]
    plot: PathBuf,
    /// Override or add a threshold, e.g. `--threshold position_rms_pct=0.5` (repeatable).
    #[arg(long = "threshold", value_name = "NAME=VALUE")]
    thresholds: Vec<String>,
    /// Also write both traces as CSV next to the plot.
    #[arg(long, conflicts_with = "all")]
    csv: bool,
    /// The actuator to validate, by name (repeatable; default: every actuator of the plant,
    /// each alone on its own parameter set; the plot and CSV files get its name).
    #[arg(long = "actuator", value_name = "NAME", conflicts_with = "all")]
    actuators: Vec<String>,
}

/// Runs `validate`.
pub fn run(a: ValidateArgs) -> Result<i32> {
    if let Some(name) = &a.suite {
        return super::suite::run(name, &a.out, a.quick, a.json);
    }
    let ValidateArgs {
        cfg,
        scenario,
        all,
        dir,
        json,
        plot,
        thresholds,
        csv,
        actuators,
        ..
    } = a;
    let overrides =
        scenario::Thresholds::parse_overrides(&thresholds).map_err(anyhow::Error::msg)?;
    if all {
        refuse_a_rig_for_all(cfg.config.as_deref(), &cfg.sets)?;
        let results = validate::validate_all(
            &dir,
            cfg.config.as_deref(),
            &cfg.sets,
            &overrides,
            &mut |i, n, file, set| {
                eprintln!("[{}/{n}] {} on {}", i + 1, file.display(), set.describe())
            },
        )?;
        if json {
            println!("{}", serde_json::to_string_pretty(&results)?);
        } else {
            print!("{}", validate::all_table(&results));
        }
        return Ok(results.exit_code());
    }
    let plant = load_for_scenario(&cfg, &scenario)?;
    let several = plant.actuators.len() > 1;
    let mut code = EXIT_OK;
    for i in select_actuators(&plant, &actuators)? {
        let cfg = plant.single(i);
        let plot = if several {
            plot_for(&plot, &plant.actuators[i].name)
        } else {
            plot.clone()
        };
        if several {
            println!("actuator {}:", plant.actuators[i].name);
        }
        code = code.max(validate_one(&cfg, &scenario, &overrides, &plot, csv)?);
    }
    Ok(code)
}

/// `out/validate.svg` for actuator `name` -> `out/validate.name.svg`.
/// `--all -c FILE` runs every scenario on that one set: a rig of several actuators would
/// silently be its first actuator, so it is refused in one line naming what to do instead.
fn refuse_a_rig_for_all(config: Option<&std::path::Path>, sets: &[String]) -> Result<()> {
    let Some(path) = config else {
        return Ok(());
    };
    let plant = ehas_hil::config::HilConfig::load(path, sets)?;
    if plant.actuators.len() > 1 {
        anyhow::bail!(
            "{}: validate --all runs every scenario on one parameter set, and this rig has {} actuators ({}); give a parameter set with -c, or validate one scenario on the rig with -s SCENARIO -c {} [--actuator NAME]",
            path.display(),
            plant.actuators.len(),
            plant.actuator_names().join(", "),
            path.display()
        );
    }
    Ok(())
}

fn plot_for(plot: &std::path::Path, name: &str) -> PathBuf {
    let stem = plot
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "validate".into());
    let ext = plot
        .extension()
        .map(|e| e.to_string_lossy().to_string())
        .unwrap_or_else(|| "svg".into());
    plot.with_file_name(format!("{stem}.{name}.{ext}"))
}

/// Validates one actuator (a one-actuator plant) on a scenario: the table, the plot, the
/// verdict as an exit code.
fn validate_one(
    cfg: &ehas_hil::config::HilConfig,
    scenario: &std::path::Path,
    overrides: &[(String, f64)],
    plot: &std::path::Path,
    csv: bool,
) -> Result<i32> {
    let sc = Scenario::load(scenario, cfg)?;
    let limits = sc.thresholds.with_overrides(overrides);
    let reference = simulate_one(ModelKind::Reference, cfg, &sc)?;
    let mut simp = simulate_one(ModelKind::Simplified, cfg, &sc)?;
    let configured = cfg.first().params.friction_compensation;
    let other = match configured {
        FrictionCompensation::PreviousVelocity => FrictionCompensation::Paper,
        FrictionCompensation::Paper => FrictionCompensation::PreviousVelocity,
    };
    let mut alt_cfg = cfg.clone();
    alt_cfg.actuators[0].params.friction_compensation = other;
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
        cfg.first().params.integrator.as_str(),
        cfg.first().params.reference_dt_s,
        sc.ticks(cfg.tick_s()),
        cfg.tick_s()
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
        sc.name,
        cfg.first().params.name
    );
    validate::plot(plot, &title, &[&reference, &simp, &alt])?;
    println!("plot -> {}", plot.display());
    if csv {
        for t in [&reference, &simp] {
            let p = with_suffix(
                plot,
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
