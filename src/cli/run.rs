//! `ehas-hil run`: the real-time plant server over iceoryx2 until SIGINT/SIGTERM (or
//! `--duration`), optionally recording every tick.

use std::os::unix::fs::FileTypeExt;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Result};
use clap::Args;

use ehas_hil::faults::FaultSchedule;
use ehas_hil::record::{Recorder, RecorderThread, RecordingHeader, RecordingOutcome};
use ehas_hil::rt::engine::PlantMode;
use ehas_hil::server;
use ehas_hil::telemetry::tick::{ActuatorTick, PlantTick};

use super::common::{load, parse_duration, ConfigArgs, EXIT_FAILED, EXIT_OK};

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
    fn record(&mut self, plant: &PlantTick, actuators: &[ActuatorTick]) {
        if let Some(rec) = self.rec.as_mut() {
            rec.record(plant, actuators);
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

#[derive(Args, Debug)]
pub struct RunArgs {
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
    /// Record every tick to this file (see docs/recording.md "Recording").
    #[arg(long)]
    record: Option<PathBuf>,
    /// Fault schedule in force from the start (TOML, see hil-config/faults/).
    #[arg(long)]
    faults: Option<PathBuf>,
}

/// Runs `run`.
pub fn run(a: RunArgs) -> Result<i32> {
    let RunArgs {
        cfg,
        model,
        duration,
        out,
        record,
        faults,
    } = a;
    let cfg = load(&cfg)?;
    let schedule = match &faults {
        Some(p) => {
            let s = FaultSchedule::load(p, cfg.tick_s())?;
            s.check_targets(&p.display().to_string(), &cfg.actuator_names())?;
            s
        }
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
            EXIT_OK
        }
        Some(path) => {
            let header = RecordingHeader::new(
                model.as_str(),
                (cfg.tick_s() * 1e9).round() as u64,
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
                    EXIT_FAILED
                }
                Some(r) if r.dropped_total() > 0 => EXIT_FAILED,
                Some(_) => EXIT_OK,
                None => bail!("the recording was never started"),
            }
        }
    };
    println!(
        "report -> {}/summary.json (+ .hgrm histograms)",
        out.display()
    );
    Ok(if model_invalid {
        code.max(EXIT_FAILED)
    } else {
        code
    })
}
