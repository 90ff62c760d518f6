//! `ehas-hil soak` and `ehas-hil demo`: the plant and the example controller as separate
//! processes over real shared memory, closing the loop on a position-reference profile, then
//! one report (text, JSON, `.hgrm`, SVG) with pass/fail thresholds.
//!
//! [`run`] is the whole soak: `children` starts the two processes and stops them in order,
//! `watch` times the window and reads the host's CPU time over it, `report` applies the
//! thresholds and writes the text, `plots` draws the histograms and the demo's response.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::config::HilConfig;
use crate::ipc::client::FeedbackWait;
use crate::rt::engine::PlantMode;
use crate::server::RunReport;
use crate::telemetry::host_cpu::HostCpuShare;
use crate::telemetry::Summary;

mod children;
mod plots;
mod report;
#[cfg(test)]
mod tests;
mod watch;

use children::{spawn_controller, spawn_plant, stop_both};
pub use plots::{plot_latency, plot_response, read_hgrm, read_trace_rows, response_span_s};
use report::checks;
pub use report::report_text;
use watch::watch;

/// Soak errors.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// A process could not be started or failed.
    #[error("{0}")]
    Process(String),
    /// A report file is missing or unreadable.
    #[error("{path}: {reason}")]
    Report {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
}

/// What to run.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    /// Parameter file.
    pub config: PathBuf,
    /// `--set` overrides, passed to both processes.
    pub sets: Vec<String>,
    /// Closed-loop scenario the controller follows (repeated).
    pub scenario: PathBuf,
    /// How long the controller runs.
    pub duration: Duration,
    /// Plant mode.
    pub mode: PlantMode,
    /// Output directory.
    pub out: PathBuf,
    /// Extra arguments for the plant's `run` (e.g. `--record FILE`).
    pub plant_args: Vec<String>,
    /// Ask the controller for a CSV trace (`controller/trace.csv`).
    pub trace: bool,
    /// Per-actuator scenarios for the controller (`NAME=FILE`, its `--actuator-scenario`).
    pub actuator_scenarios: Vec<String>,
    /// How the controller waits for feedback (its `--wait` and `--poll-interval-us`).
    pub controller_wait: FeedbackWait,
}

/// One threshold check.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What is checked.
    pub name: &'static str,
    /// Measured value.
    pub value: f64,
    /// Limit.
    pub limit: f64,
    /// Whether it passed.
    pub pass: bool,
}

/// The controller's report (`controller/controller.json`), written by `ehas-hil controller
/// --out` and read back by the soak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Feedback samples received.
    pub feedback_received: u64,
    /// Commands sent.
    pub commands_sent: u64,
    /// Plant ticks whose feedback the controller never saw (it was overwritten first).
    pub feedback_ticks_skipped: u64,
    /// Feedback samples flagged stale.
    pub stale_feedback: u64,
    /// Round trip from command send to the first feedback that echoes it.
    pub round_trip: Summary,
    /// RMS tracking error, m.
    pub tracking_rms_m: f64,
    /// Largest tracking error, m.
    pub tracking_max_m: f64,
    /// The last reference, m.
    pub final_reference_m: f64,
    /// The last measured position, m.
    pub final_position_m: f64,
    /// Wall-clock duration, s.
    pub wall_s: f64,
    /// Per actuator (the fields above are over every actuator; the final values the first
    /// actuator's).
    #[serde(default)]
    pub actuators: Vec<ActuatorTracking>,
    /// How it waited for feedback: `event` (blocked on `feedback-ready`) or `poll` (no
    /// listener; a report without the field is from before the choice, `event`).
    #[serde(default = "event_wait")]
    pub wait: String,
    /// With `poll`: the polls that found no new sample (0 with `event`).
    #[serde(default)]
    pub empty_polls: u64,
}

/// The wait of a controller report that does not name one.
fn event_wait() -> String {
    "event".into()
}

/// One actuator's tracking, in the controller's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorTracking {
    /// The actuator's name.
    pub name: String,
    /// RMS tracking error, m.
    pub tracking_rms_m: f64,
    /// Largest tracking error, m.
    pub tracking_max_m: f64,
    /// The last reference, m.
    pub final_reference_m: f64,
    /// The last measured position, m.
    pub final_position_m: f64,
}

/// The soak report (also written as `soak.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Requested duration, s.
    pub duration_s: f64,
    /// Plant summary (`plant/summary.json`).
    pub plant: RunReport,
    /// Controller summary (`controller/controller.json`).
    pub controller: ControllerReport,
    /// Threshold checks.
    pub checks: Vec<Check>,
    /// Whether every check passed.
    pub pass: bool,
    /// The machine's CPU time over the measured window (`/proc/stat`), steal included: how
    /// much of the wake-up lateness a hypervisor may own. `None` where the counters cannot
    /// be read or the window never opened. Evidence, not a threshold.
    pub host_cpu: Option<HostCpuShare>,
}

/// Reads a JSON report into its type; a missing, unreadable or ill-formed file is an error
/// naming it.
pub fn read_report<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, SoakError> {
    let err = |reason: String| SoakError::Report {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| err(e.to_string()))
}

/// Runs the soak; returns the report (the caller decides the exit code from `pass`).
pub fn run(cfg: &HilConfig, opts: &SoakOptions) -> Result<SoakReport, SoakError> {
    let exe =
        std::env::current_exe().map_err(|e| SoakError::Process(format!("current_exe: {e}")))?;
    std::fs::create_dir_all(&opts.out).map_err(|e| SoakError::Report {
        path: opts.out.display().to_string(),
        reason: e.to_string(),
    })?;
    let sets: Vec<String> = opts
        .sets
        .iter()
        .flat_map(|s| ["--set".to_string(), s.clone()])
        .collect();
    let mut plant = spawn_plant(opts, &exe, &sets)?;
    // `ehas-hil controller`: always next to the plant
    let mut ctl = spawn_controller(opts, &exe, &sets)?;
    let watched = watch(cfg, opts, &mut plant, &mut ctl)?;
    stop_both(&opts.out, &mut plant, &mut ctl, watched.ctl_ended_early)?;
    write_report(cfg, opts, watched.host_cpu)
}

/// Reads both reports, applies the thresholds, writes `soak.json` (with `host_cpu`, the
/// machine's CPU time over the window) and the latency plot.
fn write_report(
    cfg: &HilConfig,
    opts: &SoakOptions,
    host_cpu: Option<HostCpuShare>,
) -> Result<SoakReport, SoakError> {
    let plant: RunReport = read_report(&opts.out.join("plant/summary.json"))?;
    let controller: ControllerReport = read_report(&opts.out.join("controller/controller.json"))?;
    let checks = checks(&cfg.server.soak, &plant, &controller);
    let pass = checks.iter().all(|c| c.pass);
    let report = SoakReport {
        duration_s: opts.duration.as_secs_f64(),
        plant,
        controller,
        checks,
        pass,
        host_cpu,
    };
    let json = serde_json::to_string_pretty(&report).map_err(|e| SoakError::Report {
        path: "soak.json".into(),
        reason: e.to_string(),
    })?;
    let jp = opts.out.join("soak.json");
    std::fs::write(&jp, json).map_err(|e| SoakError::Report {
        path: jp.display().to_string(),
        reason: e.to_string(),
    })?;
    let _ = plot_latency(&opts.out);
    Ok(report)
}
