//! `ehas-hil simulate`: one model, or both, on a scenario, written as a CSV trace (one row per
//! tick). Also home of the offline run and CSV writing that `validate` shares.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;

use ehas_hil::config::HilConfig;
use ehas_hil::model::{AnyPlant, ModelKind};
use ehas_hil::scenario::{self, Scenario, Trace};

use super::common::{load_for_scenario, ScenarioConfigArgs, EXIT_OK};

// The options of `simulate` (its help text is the doc comment of `Command::Simulate`).
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    cfg: ScenarioConfigArgs,
    /// Scenario file (TOML).
    #[arg(
        long,
        short = 's',
        default_value = "hil-config/scenarios/open-step.toml"
    )]
    scenario: PathBuf,
    /// Which model: simplified, reference or both.
    #[arg(long, short = 'm', default_value = "simplified")]
    model: ModelChoice,
    /// Output CSV. With `--model both`, `NAME.simplified.csv` and `NAME.reference.csv`; on a
    /// plant of several actuators, one file per actuator, `NAME.<actuator>.csv`.
    #[arg(long, short = 'o', default_value = "out/trace.csv")]
    out: PathBuf,
    /// The actuator to simulate, by name (repeatable; default: every actuator of the plant,
    /// each alone on its own parameter set).
    #[arg(long = "actuator", value_name = "NAME")]
    actuators: Vec<String>,
}

/// The indices of the actuators `names` of `cfg` (every one when `names` is empty), in the
/// plant's order; an unknown name is an error that lists the plant's.
pub fn select_actuators(cfg: &HilConfig, names: &[String]) -> Result<Vec<usize>> {
    if names.is_empty() {
        return Ok((0..cfg.actuators.len()).collect());
    }
    let mut out = Vec::with_capacity(names.len());
    for n in names {
        match cfg.actuator(n) {
            Some((i, _)) if !out.contains(&i) => out.push(i),
            Some(_) => {}
            None => anyhow::bail!(
                "--actuator {n}: {} has no actuator {n:?} (it has {})",
                cfg.source,
                cfg.actuator_names().join(", ")
            ),
        }
    }
    out.sort_unstable();
    Ok(out)
}

/// `simulate --model`: one model, or both run one after the other, each on its own (not
/// [`ehas_hil::rt::engine::PlantMode::Shadow`], where the reference runs beside the plant on
/// the plant's inputs); hence its own enum, mapped onto [`ModelKind`] here only. (No doc
/// comments on the variants: the help lists the values as before.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModelChoice {
    Simplified,
    Reference,
    Both,
}

impl ModelChoice {
    /// The models to run, in order.
    fn kinds(self) -> &'static [ModelKind] {
        match self {
            ModelChoice::Simplified => &[ModelKind::Simplified],
            ModelChoice::Reference => &[ModelKind::Reference],
            ModelChoice::Both => &[ModelKind::Simplified, ModelKind::Reference],
        }
    }
}

/// Runs `simulate`.
pub fn run(a: SimulateArgs) -> Result<i32> {
    let SimulateArgs {
        cfg,
        scenario,
        model,
        out,
        actuators,
    } = a;
    let plant = load_for_scenario(&cfg, &scenario)?;
    let chosen = select_actuators(&plant, &actuators)?;
    let several = plant.actuators.len() > 1;
    for i in chosen {
        // each actuator alone: the one-actuator plant of its parameter set
        let cfg = plant.single(i);
        let name = &plant.actuators[i].name;
        let sc = Scenario::load(&scenario, &cfg)?;
        let kinds = model.kinds();
        let base = if several {
            with_suffix(&out, name)
        } else {
            out.clone()
        };
        for kind in kinds {
            let trace = simulate_one(*kind, &cfg, &sc)?;
            let path = if kinds.len() > 1 {
                with_suffix(&base, kind.as_str())
            } else {
                base.clone()
            };
            write_csv(&path, &trace)?;
            let label = if several {
                format!("{name} {}", kind.as_str())
            } else {
                kind.as_str().to_string()
            };
            println!("{label}: {} rows -> {}", trace.rows.len(), path.display());
        }
    }
    Ok(EXIT_OK)
}

/// A progress line on stderr, at most twice a second, for runs longer than a second.
struct Progress {
    label: String,
    start: Instant,
    last: Instant,
    tty: bool,
    shown: bool,
}

impl Progress {
    fn new(label: &str) -> Self {
        let now = Instant::now();
        Progress {
            label: label.to_string(),
            start: now,
            last: now,
            tty: std::io::stderr().is_terminal(),
            shown: false,
        }
    }
    fn update(&mut self, done: u64, total: u64, tick_s: f64) {
        let now = Instant::now();
        let finished = done >= total;
        if now.duration_since(self.start).as_secs_f64() < 1.0 && !self.shown {
            return;
        }
        if !finished
            && now.duration_since(self.last).as_secs_f64() < if self.tty { 0.5 } else { 5.0 }
        {
            return;
        }
        if finished && !self.shown {
            return;
        }
        self.last = now;
        self.shown = true;
        let wall = now.duration_since(self.start).as_secs_f64();
        let sim = done as f64 * tick_s;
        let line = format!(
            "{}: {:5.1}%  {:.2} of {:.2} s simulated, {:.1} s wall ({:.1}x real time)",
            self.label,
            100.0 * done as f64 / total.max(1) as f64,
            sim,
            total as f64 * tick_s,
            wall,
            if wall > 0.0 { sim / wall } else { 0.0 }
        );
        if self.tty {
            eprint!("\r{line}");
            if finished {
                eprintln!();
            }
        } else {
            eprintln!("{line}");
        }
    }
}

/// Runs one model on a scenario offline, with a progress line for long runs.
pub fn simulate_one(kind: ModelKind, cfg: &HilConfig, sc: &Scenario) -> Result<Trace> {
    let mut plant = AnyPlant::new(kind, &cfg.first().params);
    let mut progress = Progress::new(&format!("{} {}", kind.as_str(), sc.name));
    let tick = cfg.tick_s();
    scenario::run(&mut plant, kind, kind.as_str(), cfg, sc, &mut |d, t| {
        progress.update(d, t, tick)
    })
    .map_err(|e| {
        anyhow::anyhow!(
            "scenario {}: {e} (t = {} s; simulation.integrator = {}, reference_dt_s = {})",
            sc.name,
            (e.tick + 1) as f64 * tick,
            cfg.first().params.integrator.as_str(),
            cfg.first().params.reference_dt_s
        )
    })
}

/// Writes a trace as CSV, creating the directory.
pub fn write_csv(path: &Path, trace: &Trace) -> Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
    }
    let f = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::new(f);
    trace
        .write_csv(&mut w)
        .with_context(|| format!("writing {}", path.display()))?;
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// `out/trace.csv` with suffix `reference` -> `out/trace.reference.csv`.
pub fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "trace".into());
    path.with_file_name(format!("{stem}.{suffix}.csv"))
}
