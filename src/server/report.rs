//! The final report of a run: [`RunReport`] (`summary.json`), the `.hgrm` files and the text
//! printed at the end.

use std::path::Path;

use serde::{Deserialize, Serialize};

use std::sync::atomic::{AtomicU64, Ordering};

use super::ServerError;
use crate::config::{HilConfig, OverrunPolicy};
use crate::rt::engine::PlantMode;
use crate::rt::looper::{LoopExit, SharedCounters};
use crate::rt::setup::SetupReport;
use crate::telemetry::{percentile_distribution, summary, HistSet, Summary};

/// The final report of a run: `summary.json`, read back by `soak` through the same type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Configuration file.
    pub config: String,
    /// Plant mode.
    pub mode: PlantMode,
    /// Period, ns.
    pub period_ns: u64,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// Wall-clock duration, s.
    pub wall_s: f64,
    /// Why the loop ended.
    pub exit: String,
    /// Model steps executed.
    pub ticks: u64,
    /// Wake-ups.
    pub wakeups: u64,
    /// Missed cycles from late wake-ups (the OS).
    pub misses_late_wakeup: u64,
    /// Missed cycles from compute overruns (ours).
    pub misses_compute_overrun: u64,
    /// Of the missed cycles, those where the feedback went out after the next deadline
    /// (counted in the two above by the same blame rule).
    pub misses_late_response: u64,
    /// Valid commands applied.
    pub commands_applied: u64,
    /// Commands rejected.
    pub commands_rejected: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Tick records dropped (ring full).
    pub records_dropped: u64,
    /// IPC errors.
    pub ipc_errors: u64,
    /// Models that went non-finite or out of bounds (0 in a healthy run).
    pub models_invalid: u64,
    /// The first invalid model value: tick, model, variable, value and bounds.
    pub model_invalid: Option<crate::model::ModelInvalid>,
    /// What the plant did about it (`rt.on_model_invalid`).
    pub on_model_invalid: crate::config::ModelInvalidAction,
    /// Dead iceoryx2 nodes cleaned at start-up.
    pub dead_nodes_cleaned: u64,
    /// SCHED_FIFO in force.
    pub sched_fifo: bool,
    /// Memory locked.
    pub memory_locked: bool,
    /// /dev/cpu_dma_latency held.
    pub cpu_dma_latency: bool,
    /// Set-up warnings.
    pub warnings: Vec<String>,
    /// Histogram summaries by name (us).
    pub histograms: Vec<(String, Summary)>,
    /// How the recording ended (`--record`; `None`: no recording).
    pub recording: Option<crate::record::RecordingOutcome>,
    /// Per actuator, in the plant's order (the plant's counters above are their sums).
    #[serde(default)]
    pub actuators: Vec<ActuatorReport>,
    /// The actuator whose model went invalid first (with `model_invalid`).
    #[serde(default)]
    pub model_invalid_actuator: Option<String>,
}

/// One actuator's part of the final report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorReport {
    /// Its name.
    pub name: String,
    /// Its mode.
    pub mode: PlantMode,
    /// Command entries applied.
    pub commands_applied: u64,
    /// Command entries rejected.
    pub commands_rejected: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Its models that went invalid.
    pub models_invalid: u64,
}

impl RunReport {
    /// The summary of the histogram `name` (as in [`crate::telemetry::HIST_NAMES`]).
    pub fn histogram(&self, name: &str) -> Option<&Summary> {
        self.histograms
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s)
    }
}

/// What the run left for its report.
pub(super) struct RunEnd<'a> {
    /// Why the loop ended.
    pub(super) exit: LoopExit,
    /// Wall-clock duration from the start of serving, s.
    pub(super) wall_s: f64,
    /// The loop's counters.
    pub(super) counters: &'a SharedCounters,
    /// Dead iceoryx2 nodes cleaned at start-up.
    pub(super) dead_nodes_cleaned: u64,
    /// The real-time thread's set-up (with the start-up warnings).
    pub(super) setup: &'a SetupReport,
    /// The cumulative histograms.
    pub(super) histograms: &'a HistSet,
    /// How the recording ended.
    pub(super) recording: Option<crate::record::RecordingOutcome>,
}

/// The final report of a run of `cfg` in `mode`.
pub(super) fn build(cfg: &HilConfig, mode: PlantMode, end: RunEnd<'_>) -> RunReport {
    let rt = &cfg.server.rt;
    let c = end.counters;
    let ld = |a: &AtomicU64| a.load(Ordering::Relaxed);
    RunReport {
        config: cfg.source.clone(),
        mode,
        period_ns: super::rt_thread::period_ns(cfg),
        overrun: rt.overrun,
        wall_s: end.wall_s,
        exit: format!("{:?}", end.exit),
        ticks: ld(&c.ticks),
        wakeups: ld(&c.wakeups),
        misses_late_wakeup: ld(&c.misses_late_wakeup),
        misses_compute_overrun: ld(&c.misses_compute_overrun),
        misses_late_response: ld(&c.misses_late_response),
        commands_applied: ld(&c.commands_applied),
        commands_rejected: ld(&c.commands_rejected),
        watchdog_trips: ld(&c.watchdog_trips),
        records_dropped: ld(&c.records_dropped),
        ipc_errors: ld(&c.ipc_errors),
        models_invalid: ld(&c.models_invalid),
        model_invalid: c.model_invalid(),
        on_model_invalid: rt.on_model_invalid,
        dead_nodes_cleaned: end.dead_nodes_cleaned,
        sched_fifo: end.setup.sched_fifo,
        memory_locked: end.setup.memory_locked,
        cpu_dma_latency: rt.cpu_dma_latency
            && end
                .setup
                .warnings
                .iter()
                .all(|w| !w.contains("cpu_dma_latency")),
        warnings: end.setup.warnings.clone(),
        histograms: end
            .histograms
            .all()
            .iter()
            .map(|(n, h)| (n.to_string(), summary(h)))
            .collect(),
        recording: end.recording,
        actuators: cfg
            .actuators
            .iter()
            .zip(c.per_actuator.iter())
            .map(|(a, k)| ActuatorReport {
                name: a.name.clone(),
                mode: a.mode_or(mode),
                commands_applied: ld(&k.commands_applied),
                commands_rejected: ld(&k.commands_rejected),
                watchdog_trips: ld(&k.watchdog_trips),
                models_invalid: ld(&k.models_invalid),
            })
            .collect(),
        model_invalid_actuator: c.model_invalid().and_then(|_| {
            let i = ld(&c.model_invalid_actuator) as usize;
            cfg.actuators.get(i).map(|a| a.name.clone())
        }),
    }
}

/// Writes `summary.json` and one `.hgrm` per histogram into `dir`.
pub fn write_report(dir: &Path, report: &RunReport, h: &HistSet) -> Result<(), ServerError> {
    let werr = |p: &Path, e: &dyn std::fmt::Display| ServerError::Write {
        path: p.display().to_string(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| werr(dir, &e))?;
    let json = serde_json::to_string_pretty(report).map_err(|e| werr(dir, &e))?;
    let p = dir.join("summary.json");
    std::fs::write(&p, json).map_err(|e| werr(&p, &e))?;
    for (name, hist) in h.all() {
        let p = dir.join(format!("{name}.hgrm"));
        std::fs::write(&p, percentile_distribution(hist)).map_err(|e| werr(&p, &e))?;
    }
    Ok(())
}

/// The final report as text.
pub fn report_text(r: &RunReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "ehas-hil run: {} mode, {} ticks in {:.1} s ({} wake-ups), exit {}",
        r.mode.as_str(),
        r.ticks,
        r.wall_s,
        r.wakeups,
        r.exit
    );
    let _ = writeln!(
        s,
        "missed cycles: {} late wake-up (OS), {} compute overrun (ours), of which {} late responses; commands applied {}, rejected {}; watchdog trips {}; records dropped {}",
        r.misses_late_wakeup, r.misses_compute_overrun, r.misses_late_response, r.commands_applied, r.commands_rejected, r.watchdog_trips, r.records_dropped
    );
    if r.actuators.len() > 1 {
        for a in &r.actuators {
            let _ = writeln!(
                s,
                "actuator {} ({}): commands applied {}, rejected {}; watchdog trips {}{}",
                a.name,
                a.mode.as_str(),
                a.commands_applied,
                a.commands_rejected,
                a.watchdog_trips,
                if a.models_invalid > 0 {
                    format!("; MODELS INVALID {}", a.models_invalid)
                } else {
                    String::new()
                }
            );
        }
    }
    if let Some(e) = &r.model_invalid {
        let which = match (&r.model_invalid_actuator, r.actuators.len() > 1) {
            (Some(n), true) => format!("actuator {n}: "),
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "MODEL INVALID: {which}{e}; {} (rt.on_model_invalid = \"{}\"); models invalid {}",
            match r.on_model_invalid {
                crate::config::ModelInvalidAction::Halt => "the plant stopped after publishing it",
                crate::config::ModelInvalidAction::Hold => "the last valid state was held",
            },
            r.on_model_invalid.as_str(),
            r.models_invalid
        );
    }
    let _ = writeln!(
        s,
        "{:<16} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "histogram (us)", "p50", "p99", "p99.9", "max", "count"
    );
    for (n, h) in &r.histograms {
        let _ = writeln!(
            s,
            "{:<16} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10}",
            n, h.p50_us, h.p99_us, h.p999_us, h.max_us, h.count
        );
    }
    if let Some(rec) = &r.recording {
        let _ = writeln!(s, "{}", rec.line());
    }
    s
}
