//! The `ehas-hil` command: the real-time plant server (`run`) and the tools around it:
//! offline simulation and validation, soak and demo, replay, `inspect`, live fault control
//! (`faults`), the example controller and the resolved configuration (`config`).

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};

use ehas_hil::config::HilConfig;
use ehas_hil::faults::FaultSchedule;
use ehas_hil::model::{AnyPlant, FrictionCompensation, ModelKind};
use ehas_hil::record::{Recorder, RecorderThread, Recording, RecordingHeader, RecordingOutcome};
use ehas_hil::replay;
use ehas_hil::rt::engine::PlantMode;
use ehas_hil::scenario::{self, Scenario, Trace};
use ehas_hil::server;
use ehas_hil::soak;
use ehas_hil::telemetry::tick::TickRecord;
use ehas_hil::validate;
use ehas_hil::wire::FaultControl;

/// Writes what the server drains into a recording, created once the plant owns its services.
/// The writes happen on the recorder's own thread: a stalled disk never holds up the server's
/// non-real-time loop (keep-alive, status, ring drain).
struct RecorderSink {
    path: PathBuf,
    header: RecordingHeader,
    rec: Option<RecorderThread>,
}

impl server::RunSink for RecorderSink {
    fn start(&mut self) -> Result<(), String> {
        let rec = Recorder::create(&self.path, &self.header).map_err(|e| e.to_string())?;
        self.rec = Some(
            RecorderThread::spawn(rec, ehas_hil::record::DEFAULT_QUEUE_RECORDS)
                .map_err(|e| e.to_string())?,
        );
        Ok(())
    }
    fn record(&mut self, r: &TickRecord) {
        if let Some(rec) = self.rec.as_mut() {
            rec.record(r);
        }
    }
    fn fault_change(&mut self, at_tick: u64, faults_toml: &str) {
        if let Some(rec) = self.rec.as_mut() {
            rec.fault_change(at_tick, faults_toml);
        }
    }
    fn finish(&mut self, records_dropped: u64) -> Option<RecordingOutcome> {
        self.rec.take().map(|r| r.finish(records_dropped))
    }
}

/// The example controller of tools/, also reachable as `ehas-hil controller` so that soak and
/// demo always find it next to the plant.
#[path = "../tools/controller.rs"]
mod controller;

/// Real-time hardware-in-the-loop plant server for a fuel-actuated electro-hydraulic actuator.
#[derive(Parser, Debug)]
#[command(name = "ehas-hil", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options shared by every command that loads a configuration.
#[derive(Args, Debug, Clone)]
struct ConfigArgs {
    /// Parameter set (TOML).
    #[arg(long, short = 'c', default_value = "hil-config/gt-fuel.toml")]
    config: PathBuf,
    /// Override a configuration key, e.g. `--set valve.zeta=0.5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

/// The configuration options of `simulate` and `validate`: the parameter set defaults to the
/// one the scenario names (`parameter_set`); an explicit `-c` wins.
#[derive(Args, Debug, Clone)]
struct ScenarioConfigArgs {
    /// Parameter set (TOML). Default: the scenario's `parameter_set`, else
    /// hil-config/gt-fuel.toml. An explicit -c wins over the scenario's set.
    #[arg(long, short = 'c')]
    config: Option<PathBuf>,
    /// Override a configuration key, e.g. `--set valve.zeta=0.5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

/// Loads the parameter set for a scenario (`-c` if given, else the scenario's own) and says
/// on stdout which one and why.
fn load_for_scenario(cfg: &ScenarioConfigArgs, scenario: &Path) -> Result<HilConfig> {
    let (c, chosen) = scenario::load_parameter_set(scenario, cfg.config.as_deref(), &cfg.sets)?;
    println!("{}", chosen.describe());
    Ok(c)
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one model, or both, on a scenario and write a CSV trace (one row per tick).
    Simulate {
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
        /// Output CSV. With `--model both`, `NAME.simplified.csv` and `NAME.reference.csv`.
        #[arg(long, short = 'o', default_value = "out/trace.csv")]
        out: PathBuf,
    },
    /// Run both models on a scenario, print the metrics table and write the SVG plot; exits
    /// non-zero when a metric exceeds its threshold. With --all: every scenario of a folder,
    /// each against its own parameter set, in one table.
    Validate {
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
        /// Run every scenario (*.toml) of --dir, each against its own parameter set, and print
        /// one table; exits 1 if any fails, 2 if any model goes invalid.
        #[arg(long)]
        all: bool,
        /// The folder of --all.
        #[arg(long, default_value = "hil-config/scenarios", requires = "all")]
        dir: PathBuf,
        /// With --all: print the results as JSON instead of the table.
        #[arg(long, requires = "all")]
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
    },
    /// Serve the plant in real time over iceoryx2 until SIGINT/SIGTERM (or --duration).
    Run {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Which model is the plant: simplified, reference (stiff, substeps) or shadow (both).
        #[arg(long, short = 'm', default_value = "simplified")]
        model: PlantMode,
        /// Stop after this long (e.g. 30s, 10m, 1h); default: run until stopped.
        #[arg(long, value_parser = parse_duration)]
        duration: Option<Duration>,
        /// Directory for the final report (summary.json and one .hgrm per histogram).
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// Record every tick to this file (see README "Recording").
        #[arg(long)]
        record: Option<PathBuf>,
        /// Fault schedule in force from the start (TOML, see hil-config/faults/).
        #[arg(long)]
        faults: Option<PathBuf>,
    },
    /// Summarise a recording (duration, ticks, misses, faults, config hash); optionally export
    /// it as CSV or the summary as JSON.
    Inspect {
        /// The recording.
        file: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        /// Export every frame as CSV to this file (never over an existing file unless `--force`,
        /// never over the recording).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Overwrite an existing `--csv` file.
        #[arg(long)]
        force: bool,
    },
    /// Change the fault schedule of a running plant (applied at the next tick boundary).
    Faults {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// `apply FILE` replaces the schedule; `clear` removes every fault.
        #[arg(value_parser = ["apply", "clear"])]
        action: String,
        /// The schedule for `apply`.
        file: Option<PathBuf>,
    },
    /// Replay a recording: `--resimulate` feeds its commands to the model again (bit-for-bit
    /// check, or a what-if with `--set`/`--faults`); `--playback` publishes its feedback on
    /// the plant's services.
    Replay {
        /// The recording.
        file: PathBuf,
        /// Re-simulate from the recorded commands.
        #[arg(long, conflicts_with = "playback")]
        resimulate: bool,
        /// Publish the recorded feedback.
        #[arg(long)]
        playback: bool,
        /// Override a key of the recorded configuration (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Re-simulate with this fault schedule instead of the recorded one.
        #[arg(long, requires = "resimulate")]
        faults: Option<PathBuf>,
        /// Re-simulation: pace at the recorded period instead of as fast as possible.
        #[arg(long)]
        realtime: bool,
        /// Playback speed factor (1 = recorded rate; 0 = as fast as possible).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Playback: publish each sample only after the client acknowledged the previous one.
        #[arg(long)]
        lockstep: bool,
        /// Lockstep: how long to wait for an acknowledgement, s.
        #[arg(long, default_value_t = 5.0)]
        ack_timeout_s: f64,
        /// Playback: mark the feedback with FB_PLAYBACK (off: indistinguishable from live).
        #[arg(long)]
        mark: bool,
        /// Re-simulation: write the re-simulated run as a new recording.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Re-simulation: write the re-simulated run as CSV (never over an existing file unless
        /// `--force`, never over the recording).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Re-simulation: run the example fault detector (src/fdl.rs, default settings) on the
        /// re-simulated feedback and print its detections; with a path, also write them as JSON
        /// (never over an existing file unless `--force`, never over the recording).
        #[arg(long, num_args = 0..=1, default_missing_value = "")]
        fdl: Option<String>,
        /// Overwrite an existing `--csv` or `--fdl` file (a recording given to `--out` is never
        /// overwritten).
        #[arg(long)]
        force: bool,
    },
    /// Soak test: the plant and the example controller as separate processes over real shared
    /// memory, closed loop on a repeating reference profile; prints and writes the report
    /// (JSON, .hgrm, SVG latency plot) and exits non-zero past the `[soak]` thresholds.
    Soak {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// How long (e.g. 60s, 10m, 1h).
        #[arg(long, value_parser = parse_duration, default_value = "60s")]
        duration: Duration,
        /// Closed-loop scenario the controller follows, repeated.
        #[arg(
            long,
            short = 's',
            default_value = "hil-config/scenarios/closed-step.toml"
        )]
        scenario: PathBuf,
        /// Which model is the plant.
        #[arg(long, short = 'm', default_value = "simplified")]
        model: PlantMode,
        /// Output directory.
        #[arg(long, default_value = "out/soak")]
        out: PathBuf,
        /// Also record every tick of the plant to this file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Fault schedule for the plant (TOML).
        #[arg(long)]
        faults: Option<PathBuf>,
    },
    /// Demo: start the plant and the example controller, run a step sequence for a few
    /// seconds, show the response (table and SVG) and the latency summary.
    Demo {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// How long.
        #[arg(long, value_parser = parse_duration, default_value = "5s")]
        duration: Duration,
        /// Closed-loop scenario (a step sequence).
        #[arg(
            long,
            short = 's',
            default_value = "hil-config/scenarios/demo-steps.toml"
        )]
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
    },
    /// The example controller (the same program as the `ehas-hil-controller` binary).
    Controller(controller::Args),
    /// Print the fully resolved configuration (after `--set`) as TOML.
    Config {
        #[command(flatten)]
        cfg: ConfigArgs,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModelChoice {
    Simplified,
    Reference,
    Both,
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn load(cfg: &ConfigArgs) -> Result<HilConfig> {
    Ok(HilConfig::load(&cfg.config, &cfg.sets)?)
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

fn simulate_one(kind: ModelKind, cfg: &HilConfig, sc: &Scenario) -> Result<Trace> {
    let mut plant = AnyPlant::new(kind, &cfg.params);
    let mut progress = Progress::new(&format!("{} {}", kind.as_str(), sc.name));
    let tick = cfg.params.tick_s;
    scenario::run(&mut plant, kind, kind.as_str(), cfg, sc, &mut |d, t| {
        progress.update(d, t, tick)
    })
    .map_err(|e| {
        anyhow::anyhow!(
            "scenario {}: {e} (t = {} s; simulation.integrator = {}, reference_dt_s = {})",
            sc.name,
            (e.tick + 1) as f64 * tick,
            cfg.params.integrator.as_str(),
            cfg.params.reference_dt_s
        )
    })
}

fn write_csv(path: &Path, trace: &Trace) -> Result<()> {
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

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "trace".into());
    path.with_file_name(format!("{stem}.{suffix}.csv"))
}

fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Simulate {
            cfg,
            scenario,
            model,
            out,
        } => {
            let cfg = load_for_scenario(&cfg, &scenario)?;
            let sc = Scenario::load(&scenario, &cfg)?;
            let kinds: &[ModelKind] = match model {
                ModelChoice::Simplified => &[ModelKind::Simplified],
                ModelChoice::Reference => &[ModelKind::Reference],
                ModelChoice::Both => &[ModelKind::Simplified, ModelKind::Reference],
            };
            for kind in kinds {
                let trace = simulate_one(*kind, &cfg, &sc)?;
                let path = if kinds.len() > 1 {
                    with_suffix(&out, kind.as_str())
                } else {
                    out.clone()
                };
                write_csv(&path, &trace)?;
                println!(
                    "{}: {} rows -> {}",
                    kind.as_str(),
                    trace.rows.len(),
                    path.display()
                );
            }
            Ok(0)
        }
        Command::Validate {
            cfg,
            scenario,
            all,
            dir,
            json,
            plot,
            thresholds,
            csv,
        } => {
            let overrides =
                scenario::Thresholds::parse_overrides(&thresholds).map_err(anyhow::Error::msg)?;
            if all {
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
            let cfg = load_for_scenario(&cfg, &scenario)?;
            let sc = Scenario::load(&scenario, &cfg)?;
            let limits = sc.thresholds.with_overrides(&overrides);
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
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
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
                Ok(0)
            } else {
                for f in &failures {
                    println!("FAIL: {} = {:.4} exceeds {}", f.name, f.value, f.limit);
                }
                Ok(1)
            }
        }
        Command::Run {
            cfg,
            model,
            duration,
            out,
            record,
            faults,
        } => {
            let cfg = load(&cfg)?;
            let schedule = match &faults {
                Some(p) => FaultSchedule::load(p, cfg.params.tick_s)?,
                None => FaultSchedule::empty(),
            };
            let opts = server::RunOptions {
                mode: model,
                duration,
                out_dir: Some(out.clone()),
                faults: schedule.clone(),
            };
            // a run whose model went invalid exits 1 (halted or held: its physics is not trustworthy)
            let mut model_invalid = false;
            let code = match &record {
                None => {
                    let report = server::run(&cfg, &opts, &mut server::NoSink)?;
                    print!("{}", server::report_text(&report));
                    model_invalid |= report.model_invalid.is_some();
                    0
                }
                Some(path) => {
                    let header = RecordingHeader::new(
                        model.as_str(),
                        (cfg.params.tick_s * 1e9).round() as u64,
                        cfg.to_toml(),
                        if schedule.is_empty() {
                            String::new()
                        } else {
                            schedule.to_toml()
                        },
                        std::env::args().collect::<Vec<_>>().join(" "),
                    );
                    if path.exists()
                        && !path
                            .metadata()
                            .map(|m| m.file_type().is_char_device() || m.file_type().is_fifo())
                            .unwrap_or(false)
                    {
                        bail!("{}: exists already (a recording is never overwritten; remove it or choose another name)", path.display());
                    }
                    let mut sink = RecorderSink {
                        path: path.clone(),
                        header,
                        rec: None,
                    };
                    let report = server::run(&cfg, &opts, &mut sink)?;
                    // the report's last line says how the recording ended
                    print!("{}", server::report_text(&report));
                    model_invalid |= report.model_invalid.is_some();
                    match &report.recording {
                        Some(r) if !r.ok => {
                            eprintln!("error: {}", r.line());
                            1
                        }
                        Some(r) if r.dropped_total() > 0 => 1,
                        Some(_) => 0,
                        None => bail!("the recording was never started"),
                    }
                }
            };
            println!(
                "report -> {}/summary.json (+ .hgrm histograms)",
                out.display()
            );
            Ok(if model_invalid { code.max(1) } else { code })
        }
        Command::Inspect {
            file,
            json,
            csv,
            force,
        } => {
            if let Some(out) = &csv {
                check_output(out, &file, force)?;
            }
            let mut rec = Recording::open(&file)?;
            let summary = rec.summary();
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{}", ehas_hil::record::summary_text(&summary));
            }
            if let Some(out) = csv {
                let mut rec = Recording::open(&file)?;
                let mut w = BufWriter::new(create_output(&out, &file, force)?);
                let n = ehas_hil::record::export_csv(&mut rec, &mut w)?;
                w.flush()?;
                println!("csv: {n} rows -> {}", out.display());
            }
            // a damaged file is an error for scripts too (a cut one is not: a crash cuts files)
            if let Some(c) = &summary.corrupt {
                eprintln!(
                    "error: {}: corrupt frame {} at byte offset {}: {}",
                    file.display(),
                    c.index,
                    c.offset,
                    c.reason
                );
                return Ok(1);
            }
            if let Some(e) = &summary.io_error {
                eprintln!(
                    "error: {}: {}",
                    file.display(),
                    ehas_hil::record::printable(e)
                );
                return Ok(1);
            }
            Ok(0)
        }
        Command::Faults {
            cfg: cargs,
            action,
            file,
        } => {
            let cfg = load(&cargs)?;
            let req = if action == "clear" {
                FaultControl::new(ehas_hil::wire::FAULT_OP_CLEAR, "")
            } else {
                let Some(path) = file else {
                    bail!("faults apply needs a schedule file");
                };
                // validate here first, so a bad file is reported to the operator, not only logged
                FaultSchedule::load(&path, cfg.params.tick_s)?;
                let text = std::fs::read_to_string(&path)
                    .with_context(|| format!("reading {}", path.display()))?;
                FaultControl::new(ehas_hil::wire::FAULT_OP_REPLACE, &text)
            };
            let Some(req) = req else {
                bail!(
                    "the schedule is longer than {} bytes",
                    ehas_hil::wire::FAULT_CONTROL_TEXT_BYTES
                );
            };
            let ack = ehas_hil::ipc::iox::send_fault_control(&cfg, &req, Duration::from_secs(10))?;
            match ack.result {
                ehas_hil::wire::FAULT_ACK_APPLIED => {
                    let what = if action == "clear" {
                        "cleared"
                    } else {
                        "applied"
                    };
                    println!(
                        "{}: fault schedule {what} from tick {}",
                        cfg.server.ipc.service_prefix, ack.tick
                    );
                    Ok(0)
                }
                ehas_hil::wire::FAULT_ACK_BUSY => {
                    eprintln!("error: the plant is still applying an earlier change; nothing changed, try again");
                    Ok(1)
                }
                _ => {
                    eprintln!("error: the plant rejected the schedule (see its log)");
                    Ok(1)
                }
            }
        }
        Command::Replay {
            file,
            resimulate,
            playback,
            sets,
            faults,
            realtime,
            speed,
            lockstep,
            ack_timeout_s,
            mark,
            out,
            csv,
            fdl,
            force,
        } => {
            // refuse an output that would be lost or would destroy the input, before any work
            if let Some(p) = &csv {
                check_output(p, &file, force)?;
            }
            if let Some(p) = fdl.as_deref().filter(|p| !p.is_empty()) {
                check_output(Path::new(p), &file, force)?;
            }
            if let Some(p) = out.as_ref().filter(|p| same_file(p, &file)) {
                // (any other existing file is refused by Recorder::create: never overwritten)
                bail!(
                    "{}: that is the input recording; it is never overwritten",
                    p.display()
                );
            }
            let mut rec = Recording::open(&file)?;
            if !rec.header().config_hash_ok() {
                bail!(
                    "{}: the embedded configuration does not match its hash",
                    file.display()
                );
            }
            if !rec.header().faults_hash_ok() {
                bail!(
                    "{}: the embedded fault schedule does not match its hash",
                    file.display()
                );
            }
            if playback {
                if !speed.is_finite() || speed < 0.0 {
                    bail!("--speed {speed}: must be >= 0 (0: as fast as possible)");
                }
                let pace = if lockstep {
                    replay::Pace::Lockstep(Duration::from_secs_f64(ack_timeout_s.max(0.001)))
                } else if speed == 0.0 {
                    replay::Pace::Unpaced
                } else {
                    replay::Pace::Speed(speed)
                };
                let r = replay::playback(&mut rec, &replay::PlaybackOptions { sets, pace, mark })?;
                println!(
                    "playback: {} samples published in {:.2} s{}",
                    r.published,
                    r.wall_s,
                    if r.truncated {
                        " (file cut short: played up to its last complete frame)"
                    } else {
                        ""
                    }
                );
                return Ok(0);
            }
            if !resimulate {
                bail!("say --resimulate or --playback");
            }
            let tick_s = rec.header().tick_ns as f64 * 1e-9;
            let what_if = match &faults {
                Some(p) => Some(FaultSchedule::load(p, tick_s)?),
                None => None,
            };
            let opts = replay::ResimOptions {
                sets: sets.clone(),
                faults: what_if.clone(),
                realtime,
            };
            let mut new_rec = match &out {
                Some(p) => {
                    let h = rec.header();
                    let cfg =
                        HilConfig::from_text("<recorded configuration>", &h.config_toml, &sets)?;
                    let faults_toml = match &what_if {
                        Some(s) => s.to_toml(),
                        None => h.faults_toml.clone(),
                    };
                    let header = RecordingHeader::new(
                        &h.plant_mode,
                        h.tick_ns,
                        cfg.to_toml(),
                        faults_toml,
                        format!("re-simulation of {}", file.display()),
                    );
                    Some(Recorder::create(p, &header)?)
                }
                None => None,
            };
            let mut csv_w = match &csv {
                Some(p) => {
                    let mut w = BufWriter::new(create_output(p, &file, force)?);
                    writeln!(w, "{}", ehas_hil::record::CSV_COLUMNS.join(","))?;
                    Some(w)
                }
                None => None,
            };
            let mut csv_err = None;
            let mut detector = match &fdl {
                Some(_) => {
                    let h = rec.header();
                    let cfg =
                        HilConfig::from_text("<recorded configuration>", &h.config_toml, &sets)?;
                    Some(ehas_hil::fdl::Detector::new(
                        &cfg.params,
                        ehas_hil::fdl::FdlSettings::default(),
                        cfg.params.tick_s,
                    ))
                }
                None => None,
            };
            let mut detections = Vec::new();
            let report = replay::resimulate(&mut rec, &opts, &mut |r| {
                if let Some(d) = detector.as_mut() {
                    if let Some(hit) = d.update(&r.feedback) {
                        detections.push(serde_json::json!({
                            "kind": hit.kind.as_str(),
                            "tick": hit.tick,
                            "onset_tick": hit.onset_tick,
                            "residual_pa": hit.residual_pa,
                        }));
                    }
                }
                if let Some(n) = new_rec.as_mut() {
                    n.write(r);
                }
                if let Some(w) = csv_w.as_mut() {
                    if let Err(e) = ehas_hil::record::write_csv_row(w, r) {
                        csv_err.get_or_insert(e);
                    }
                }
            })?;
            if let Some(e) = csv_err {
                return Err(e.into());
            }
            if let Some(mut w) = csv_w {
                w.flush()?;
            }
            if let Some(n) = new_rec {
                n.finish()?;
            }
            println!(
                "re-simulated {} ticks{}",
                report.ticks,
                if report.truncated {
                    " (file cut short: up to its last complete frame)"
                } else {
                    ""
                }
            );
            match (&report.first_diff, report.as_recorded) {
                (None, true) => println!("IDENTICAL: every feedback field of every tick matches the recording bit for bit"),
                (None, false) => println!("identical to the recording despite the what-if"),
                (Some(d), _) => println!(
                    "{}: first difference at tick {} in {}: recorded {} re-simulated {}",
                    if report.as_recorded { "DIFFERENT" } else { "what-if" },
                    d.tick,
                    d.field,
                    d.recorded,
                    d.resimulated
                ),
            }
            if let Some(path) = &fdl {
                for d in &detections {
                    println!(
                        "fdl: {} confirmed at tick {} (onset tick {}), residual {:.3} bar",
                        d["kind"].as_str().unwrap_or("?"),
                        d["tick"],
                        d["onset_tick"],
                        d["residual_pa"].as_f64().unwrap_or(f64::NAN) * 1e-5
                    );
                }
                if detections.is_empty() {
                    println!("fdl: no detection");
                }
                if !path.is_empty() {
                    let json =
                        serde_json::json!({ "detections": detections, "samples": report.ticks });
                    let mut f = create_output(Path::new(path), &file, force)?;
                    f.write_all(serde_json::to_string_pretty(&json)?.as_bytes())
                        .with_context(|| format!("writing {path}"))?;
                }
            }
            if report.first_diff.is_some() {
                println!(
                    "largest differences: position {:.6} mm, PH {:.4} bar, PR {:.4} bar",
                    report.max_position_diff_m * 1e3,
                    report.max_p_head_diff_pa * 1e-5,
                    report.max_p_rod_diff_pa * 1e-5
                );
            }
            Ok(if report.as_recorded && !report.identical {
                1
            } else {
                0
            })
        }
        Command::Soak {
            cfg: cargs,
            duration,
            scenario,
            model,
            out,
            record,
            faults,
        } => {
            let cfg = load(&cargs)?;
            let mut plant_args = Vec::new();
            if let Some(r) = &record {
                plant_args.extend(["--record".to_string(), r.display().to_string()]);
            }
            if let Some(f) = &faults {
                FaultSchedule::load(f, cfg.params.tick_s)?; // report a bad file here, not in the plant's log
                plant_args.extend(["--faults".to_string(), f.display().to_string()]);
            }
            let opts = soak::SoakOptions {
                config: cargs.config.clone(),
                sets: cargs.sets.clone(),
                scenario,
                duration,
                mode: model,
                out: out.clone(),
                plant_args,
                trace: false,
            };
            let report = soak::run(&cfg, &opts)?;
            print!("{}", soak::report_text(&report));
            println!(
                "report -> {}/soak.json, latency plot -> {}/latency.svg",
                out.display(),
                out.display()
            );
            Ok(if report.pass { 0 } else { 1 })
        }
        Command::Demo {
            cfg: cargs,
            duration,
            scenario,
            out,
        } => {
            let cfg = load(&cargs)?;
            let sc = Scenario::load(&scenario, &cfg)?;
            println!(
                "demo: plant (simplified model, 1 kHz) and example controller as two processes over iceoryx2, {} for {:.0} s",
                sc.description,
                duration.as_secs_f64()
            );
            let opts = soak::SoakOptions {
                config: cargs.config.clone(),
                sets: cargs.sets.clone(),
                scenario: scenario.clone(),
                duration,
                mode: PlantMode::Simplified,
                out: out.clone(),
                plant_args: Vec::new(),
                trace: true,
            };
            let report = soak::run(&cfg, &opts)?;
            let rows = soak::plot_response(
                &out.join("controller/trace.csv"),
                &out.join("response.svg"),
                &format!("ehas-hil demo: {}", sc.description),
            )
            .map_err(|e| anyhow::anyhow!(e))?;
            println!(
                "{:>8} {:>14} {:>14} {:>12}",
                "t (s)", "reference (mm)", "position (mm)", "current (mA)"
            );
            let mut next = 0.0;
            for r in &rows {
                if r[0] + 1e-9 >= next {
                    println!(
                        "{:>8.2} {:>14.2} {:>14.2} {:>12.2}",
                        r[0],
                        r[1] * 1e3,
                        r[2] * 1e3,
                        r[4]
                    );
                    next += 0.25;
                }
            }
            print!("{}", soak::report_text(&report));
            println!(
                "response plot -> {}/response.svg, latency plot -> {}/latency.svg",
                out.display(),
                out.display()
            );
            Ok(0)
        }
        Command::Controller(args) => {
            controller::run(args)?;
            Ok(0)
        }
        Command::Config { cfg } => {
            let cfg = load(&cfg)?;
            print!("{}", cfg.to_toml());
            Ok(0)
        }
    }
}

/// Parses `500ms`, `30s`, `10m`, `2h` or a bare number of seconds.
/// Whether `a` and `b` name the same file (same device and inode, links followed).
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Refuses an output file that is the input, or that exists already (unless `force`). A
/// character device (`/dev/stdout`, `/dev/null`) is always accepted.
fn check_output(out: &Path, input: &Path, force: bool) -> Result<()> {
    if same_file(out, input) {
        bail!(
            "{}: that is the input recording {}; it is never overwritten",
            out.display(),
            input.display()
        );
    }
    match std::fs::metadata(out) {
        Ok(m) if m.file_type().is_char_device() => Ok(()),
        Ok(_) if !force => bail!(
            "{}: exists already (not overwritten; remove it, choose another name or pass --force)",
            out.display()
        ),
        _ => Ok(()),
    }
}

/// Opens an output file after [`check_output`]: created new, or truncated with `force`.
fn create_output(out: &Path, input: &Path, force: bool) -> Result<File> {
    check_output(out, input, force)?;
    let is_device = std::fs::metadata(out)
        .map(|m| m.file_type().is_char_device())
        .unwrap_or(false);
    let mut o = std::fs::OpenOptions::new();
    o.write(true);
    if is_device {
        // as it is
    } else if force {
        o.create(true).truncate(true);
    } else {
        o.create_new(true);
    }
    o.open(out)
        .with_context(|| format!("creating {}", out.display()))
}

fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let (num, mult) = if let Some(n) = s.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = s.strip_suffix('m') {
        (n, 60.0)
    } else if let Some(n) = s.strip_suffix('h') {
        (n, 3600.0)
    } else {
        (s, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a duration (examples: 500ms, 30s, 10m, 1h)"))?;
    if !v.is_finite() || v <= 0.0 || v * mult > 30.0 * 86400.0 {
        return Err(format!("{s:?}: a duration must be > 0 and at most 30 days"));
    }
    Ok(Duration::from_secs_f64(v * mult))
}
