//! `ehas-hil soak` and `ehas-hil demo`: the plant and the example controller as separate
//! processes over real shared memory, closing the loop on a position-reference profile, then
//! one report (text, JSON, `.hgrm`, SVG) with pass/fail thresholds.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{HilConfig, SoakSettings};
use crate::ipc::client::FeedbackWait;
use crate::ipc::iox::StatusWatcher;
use crate::record::RecordingOutcome;
use crate::rt::engine::PlantMode;
use crate::server::RunReport;
use crate::telemetry::host_cpu::{clock_ticks_per_s, CpuTimes, HostCpuShare};
use crate::telemetry::Summary;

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

/// What [`watch`] saw: whether the controller ended on its own (its exit status) and the
/// machine's CPU time over the measured window.
struct Watched {
    ctl_ended_early: Option<std::process::ExitStatus>,
    host_cpu: Option<HostCpuShare>,
}

struct Guard(Option<Child>);
impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// How much longer than the soak the controller may run on its own, should the soak fail to
/// stop it (the soak normally stops it right after the plant).
const CONTROLLER_GRACE: Duration = Duration::from_secs(60);

/// How long the soak waits for the controller's first command before it times the run anyway.
const WINDOW_START_WAIT: Duration = Duration::from_secs(30);

/// Sends SIGTERM to `child` and waits (up to 30 s) for it to exit.
fn stop_child(child: &mut Child, what: &str) -> Result<std::process::ExitStatus, SoakError> {
    // SAFETY: kill(2) on our own child, which has not been reaped yet.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let t = Instant::now();
    loop {
        if let Some(st) = child
            .try_wait()
            .map_err(|e| SoakError::Process(format!("{what}: {e}")))?
        {
            return Ok(st);
        }
        if t.elapsed() > Duration::from_secs(30) {
            return Err(SoakError::Process(format!(
                "the {what} did not stop within 30 s of SIGTERM"
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn log_file(path: &Path) -> Result<std::fs::File, SoakError> {
    std::fs::File::create(path).map_err(|e| SoakError::Report {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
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

/// A histogram figure of the plant's report (NaN when the histogram is missing).
fn hist_field(plant: &RunReport, name: &str, field: fn(&Summary) -> f64) -> f64 {
    plant.histogram(name).map(field).unwrap_or(f64::NAN)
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

/// Starts the plant (`ehas-hil run`), its output in `<out>/plant*`.
fn spawn_plant(opts: &SoakOptions, exe: &Path, sets: &[String]) -> Result<Guard, SoakError> {
    let mut plant = Command::new(exe);
    plant
        .arg("run")
        .arg("--config")
        .arg(&opts.config)
        .args(sets)
        .arg("--model")
        .arg(opts.mode.as_str())
        .arg("--out")
        .arg(opts.out.join("plant"))
        .args(&opts.plant_args)
        .stdin(Stdio::null())
        .stdout(log_file(&opts.out.join("plant.log"))?)
        .stderr(log_file(&opts.out.join("plant.err"))?);
    Ok(Guard(Some(plant.spawn().map_err(|e| {
        SoakError::Process(format!("starting the plant: {e}"))
    })?)))
}

/// Starts the example controller on the repeating scenario, its output in `<out>/controller*`.
fn spawn_controller(opts: &SoakOptions, exe: &Path, sets: &[String]) -> Result<Guard, SoakError> {
    let mut ctl = Command::new(exe);
    ctl.arg("controller")
        .arg("--config")
        .arg(&opts.config)
        .args(sets)
        .arg("--scenario")
        .arg(&opts.scenario)
        .args(
            opts.actuator_scenarios
                .iter()
                .flat_map(|a| ["--actuator-scenario", a.as_str()]),
        )
        .arg("--repeat")
        // a safety net only: the soak stops the controller itself, after the plant (see below)
        .arg("--duration-s")
        .arg(format!(
            "{}",
            opts.duration.as_secs_f64() + CONTROLLER_GRACE.as_secs_f64()
        ))
        .arg("--out")
        .arg(opts.out.join("controller"))
        .args(wait_args(opts.controller_wait));
    if opts.trace {
        ctl.arg("--trace")
            .arg(opts.out.join("controller/trace.csv"));
        let _ = std::fs::create_dir_all(opts.out.join("controller"));
    }
    ctl.stdin(Stdio::null())
        .stdout(log_file(&opts.out.join("controller.log"))?)
        .stderr(log_file(&opts.out.join("controller.err"))?);
    Ok(Guard(Some(ctl.spawn().map_err(|e| {
        SoakError::Process(format!("starting the controller: {e}"))
    })?)))
}

/// The controller's arguments for `wait`: `--wait event`, or `--wait poll --poll-interval-us N`.
fn wait_args(wait: FeedbackWait) -> Vec<String> {
    let mut v = vec!["--wait".to_string(), wait.name().to_string()];
    if let FeedbackWait::Poll { interval } = wait {
        v.extend([
            "--poll-interval-us".to_string(),
            interval.as_micros().to_string(),
        ]);
    }
    v
}

/// Watches the run, with a progress line, until the measured window has passed or the
/// controller ended on its own, and reads the machine's CPU time at both ends of the window; a
/// plant that exits is an error.
fn watch(
    cfg: &HilConfig,
    opts: &SoakOptions,
    plant: &mut Guard,
    ctl: &mut Guard,
) -> Result<Watched, SoakError> {
    // progress from the plant's status service
    let watcher = StatusWatcher::connect(cfg, "ehas-hil-soak", Duration::from_secs(10)).ok();
    let start = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let every = if tty {
        Duration::from_secs(1)
    } else {
        Duration::from_secs(10)
    };
    let mut last = Instant::now();
    let mut latest: Option<crate::wire::Status> = None;
    // when the controller's first command reached the plant (as the status service reports it)
    let mut window_start: Option<Instant> = None;
    let mut cpu_at_start: Option<(CpuTimes, Instant)> = None;
    // The measured window is the plant's run while the controller commands it. It closes by
    // stopping the plant while the controller still runs, so the plant never sees the
    // silence after the controller's end (which its watchdog would count as a trip); a
    // controller that stops early is still seen, and every trip up to then counts.
    let ctl_ended_early = loop {
        if let Some(c) = ctl.0.as_mut() {
            if let Some(st) = c
                .try_wait()
                .map_err(|e| SoakError::Process(format!("controller: {e}")))?
            {
                ctl.0 = None;
                break Some(st);
            }
        }
        if let Some(s) = watcher.as_ref().and_then(|w| w.newest().ok().flatten()) {
            latest = Some(s);
        }
        if window_start.is_none()
            && (latest.is_some_and(|s| s.commands_received > 0)
                || watcher.is_none()
                || start.elapsed() >= WINDOW_START_WAIT)
        {
            // no status, or no command for that long: time the run from here, the controller's
            // silence shows in the report
            let now = Instant::now();
            window_start = Some(now);
            cpu_at_start = CpuTimes::read().ok().map(|c| (c, now));
        }
        if window_start.is_some_and(|w| w.elapsed() >= opts.duration) {
            break None;
        }
        plant_still_runs(plant, &opts.out)?;
        if last.elapsed() >= every {
            last = Instant::now();
            let el = start.elapsed().as_secs_f64();
            let line = progress_line(el, opts.duration.as_secs_f64(), latest.as_ref());
            if tty {
                eprint!("\r{line}");
            } else {
                eprintln!("{line}");
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let host_cpu = cpu_at_start.and_then(host_cpu_since);
    if tty {
        eprintln!();
    }
    Ok(Watched {
        ctl_ended_early,
        host_cpu,
    })
}

/// An error with the last line of the plant's stderr if the plant (its output in `out`) has
/// exited.
fn plant_still_runs(plant: &mut Guard, out: &Path) -> Result<(), SoakError> {
    let Some(p) = plant.0.as_mut() else {
        return Ok(());
    };
    match p.try_wait() {
        Ok(None) => Ok(()),
        Ok(Some(st)) => {
            let err = std::fs::read_to_string(out.join("plant.err")).unwrap_or_default();
            Err(SoakError::Process(format!(
                "the plant exited early ({st}): {}",
                err.lines().last().unwrap_or("")
            )))
        }
        Err(e) => Err(SoakError::Process(format!("plant: {e}"))),
    }
}

/// The machine's CPU time from `start` (the counters and when they were read) to now; `None`
/// when the counters cannot be read.
fn host_cpu_since((start, at): (CpuTimes, Instant)) -> Option<HostCpuShare> {
    let end = CpuTimes::read().ok()?;
    Some(end.since(&start, at.elapsed().as_secs_f64(), clock_ticks_per_s()))
}

/// Stops the plant (its final report written), then the controller (which writes its report
/// on SIGTERM), unless it ended already with `ctl_ended_early`; `out` is the soak's folder.
fn stop_both(
    out: &Path,
    plant: &mut Guard,
    ctl: &mut Guard,
    ctl_ended_early: Option<std::process::ExitStatus>,
) -> Result<(), SoakError> {
    // stop the plant the way an operator would, and let it write its final report
    if let Some(p) = plant.0.as_mut() {
        let st = stop_child(p, "plant")?;
        plant.0 = None;
        // exit 1 with a report whose recording failed or dropped records: the checks below
        // report it (the soak fails on a failed recording)
        let recording_trouble = st.code() == Some(1)
            && read_report::<RunReport>(&out.join("plant/summary.json"))
                .map(|p| recording_trouble(p.recording.as_ref()))
                .unwrap_or(false);
        if !st.success() && !recording_trouble {
            return Err(SoakError::Process(format!("the plant exited with {st}")));
        }
    }
    // then the controller, which writes its report on SIGTERM
    let ctl_status = match (ctl_ended_early, ctl.0.as_mut()) {
        (Some(st), _) => st,
        (None, Some(c)) => stop_child(c, "controller")?,
        (None, None) => {
            return Err(SoakError::Process(
                "the controller disappeared before it was stopped".into(),
            ))
        }
    };
    ctl.0 = None;
    if !ctl_status.success() {
        let err = std::fs::read_to_string(out.join("controller.err")).unwrap_or_default();
        return Err(SoakError::Process(format!(
            "the controller exited with {ctl_status}: {}",
            err.lines().last().unwrap_or("")
        )));
    }
    Ok(())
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

/// The progress line of a soak at `el` of `total` seconds.
fn progress_line(el: f64, total: f64, latest: Option<&crate::wire::Status>) -> String {
    match latest {
        Some(s) => format!(
            "soak: {:5.1}% {:.0}/{:.0} s | ticks {} | misses os {} ours {} (late responses {}) | wake-up p99 {:.1} us max {:.1} us | response p99 {:.1} us max {:.1} us | commands {} rejected {}",
            100.0 * el / total,
            el,
            total,
            s.ticks,
            s.misses_late_wakeup,
            s.misses_compute_overrun,
            s.misses_late_response,
            s.wakeup_p99_ns as f64 / 1e3,
            s.wakeup_max_ns as f64 / 1e3,
            s.response_p99_ns as f64 / 1e3,
            s.response_max_ns as f64 / 1e3,
            s.commands_received,
            s.commands_rejected
        ),
        None => format!("soak: {:5.1}% {el:.0}/{total:.0} s", 100.0 * el / total),
    }
}

fn checks(t: &SoakSettings, plant: &RunReport, ctl: &ControllerReport) -> Vec<Check> {
    let ticks = (plant.ticks as f64).max(1.0);
    let period_us = plant.period_ns as f64 / 1e3;
    let late = plant.misses_late_wakeup as f64;
    let ours = plant.misses_compute_overrun as f64;
    let c = |name, value: f64, limit: f64| Check {
        name,
        value,
        limit,
        pass: value <= limit,
    };
    let mut v = vec![
        c(
            "compute overruns (ours)",
            ours,
            t.max_compute_overruns as f64,
        ),
        c(
            "late wake-up misses (% of ticks)",
            100.0 * late / ticks,
            t.max_late_wakeup_pct,
        ),
        c(
            "wake-up lateness p99 (us)",
            hist_field(plant, "wakeup_latency", |s| s.p99_us),
            t.max_wakeup_p99_us,
        ),
        // the feedback must be out before the next deadline: a response above one period
        // is a late response (counted as a miss above as well). The response includes the
        // wake-up lateness, so the limit is never stricter than the wake-up one.
        c(
            "response time p99 (us)",
            hist_field(plant, "response", |s| s.p99_us),
            period_us.max(t.max_wakeup_p99_us),
        ),
        c(
            "controller round trip p99 (us)",
            ctl.round_trip.p99_us,
            t.max_round_trip_p99_us,
        ),
        c(
            "tracking RMS (mm)",
            ctl.tracking_rms_m * 1e3,
            t.max_tracking_rms_mm,
        ),
    ];
    // a recording that failed (disk full) or lost records fails the soak: its evidence is
    // incomplete (value: records lost, plus one for a failed write)
    if let Some(rec) = &plant.recording {
        let lost = rec.dropped_total() + !rec.ok as u64;
        v.push(c("recording failures and drops", lost as f64, 0.0));
    }
    v
}

/// Whether the plant's `recording` report says it failed or lost records.
fn recording_trouble(rec: Option<&RecordingOutcome>) -> bool {
    rec.is_some_and(|r| !r.ok || r.dropped_total() > 0)
}

/// The recording line of the soak report, from the plant's `summary.json`.
fn recording_line(rec: &RecordingOutcome) -> String {
    let dropped = rec.dropped_total();
    if rec.ok {
        format!(
            "recording: {} frames, {dropped} dropped -> {}",
            rec.frames_written, rec.path
        )
    } else {
        format!(
            "recording FAILED: {}; {} frames written (readable), {dropped} dropped -> {}",
            rec.error.as_deref().unwrap_or("unknown error"),
            rec.frames_written,
            rec.path
        )
    }
}

/// The report as text.
pub fn report_text(r: &SoakReport) -> String {
    use std::fmt::Write as _;
    let p = &r.plant;
    let c = &r.controller;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "soak: {:.0} s, {} ticks ({} wake-ups), missed cycles {} late wake-up (OS) + {} compute overrun (ours), of which {} late responses, commands {} rejected {}, watchdog trips {}, records dropped {}",
        r.duration_s,
        p.ticks,
        p.wakeups,
        p.misses_late_wakeup,
        p.misses_compute_overrun,
        p.misses_late_response,
        p.commands_applied,
        p.commands_rejected,
        p.watchdog_trips,
        p.records_dropped
    );
    let _ = writeln!(
        s,
        "{:<26} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "latency (us)", "p50", "p99", "p99.9", "max", "count"
    );
    let row = |s: &mut String, name: &str, v: &Summary| {
        let _ = writeln!(
            s,
            "{name:<26} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10}",
            v.p50_us, v.p99_us, v.p999_us, v.max_us, v.count
        );
    };
    for (name, h) in &p.histograms {
        row(&mut s, name, h);
    }
    row(&mut s, "controller round trip", &c.round_trip);
    let _ = writeln!(
        s,
        "tracking error: RMS {:.3} mm, max {:.3} mm; controller skipped {} feedback ticks, waited by {} ({} empty polls)",
        c.tracking_rms_m * 1e3,
        c.tracking_max_m * 1e3,
        c.feedback_ticks_skipped,
        c.wait,
        c.empty_polls
    );
    if let Some(rec) = &p.recording {
        let _ = writeln!(s, "{}", recording_line(rec));
    }
    match &r.host_cpu {
        Some(h) => {
            let _ = writeln!(s, "{}", h.line());
        }
        None => {
            let _ = writeln!(
                s,
                "host CPU over the window: not read (no /proc/stat, or the window never opened)"
            );
        }
    }
    for k in &r.checks {
        let _ = writeln!(
            s,
            "{} {:<36} {:>12.3} (limit {})",
            if k.pass { "PASS" } else { "FAIL" },
            k.name,
            k.value,
            k.limit
        );
    }
    s
}

/// Reads `(percentile, value_us)` points from a `.hgrm` percentile distribution.
pub fn read_hgrm(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let v: f64 = it.next()?.parse().ok()?;
            let p: f64 = it.next()?.parse().ok()?;
            Some((p, v))
        })
        .collect()
}

/// Writes `latency.svg`: latency against percentile (log scale of 1/(1-p)), as the usual
/// HdrHistogram plotters draw it, for wake-up, compute, response, command age and the round
/// trip.
pub fn plot_latency(out: &Path) -> Result<(), String> {
    let series = [
        ("wake-up lateness", out.join("plant/wakeup_latency.hgrm")),
        ("compute", out.join("plant/compute.hgrm")),
        ("response", out.join("plant/response.hgrm")),
        ("command age", out.join("plant/command_age.hgrm")),
        (
            "controller round trip",
            out.join("controller/round_trip.hgrm"),
        ),
    ];
    let data: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(n, p)| {
            (
                *n,
                read_hgrm(p)
                    .into_iter()
                    .filter(|(q, _)| *q < 1.0)
                    .map(|(q, v)| (1.0 / (1.0 - q), v.max(0.1)))
                    .collect(),
            )
        })
        .collect();
    let xmax = data
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.0))
        .fold(10.0, f64::max);
    let ymax = data
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.1))
        .fold(10.0, f64::max);
    let path = out.join("latency.svg");
    let root = SVGBackend::new(&path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption("ehas-hil soak: latency by percentile", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((1.0..xmax * 1.5).log_scale(), (0.1..ymax * 2.0).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("percentile, as 1/(1-p): 10 = 90 %, 100 = 99 %, 1000 = 99.9 %")
        .y_desc("latency (us)")
        .draw()
        .map_err(|e| e.to_string())?;
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
    ];
    for (i, (name, pts)) in data.iter().enumerate() {
        let col = colours[i % colours.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// The time axis of `response.svg`, s: up to the latest time in the trace (not its last row,
/// which need not be the latest), at least 1 ms.
pub fn response_span_s(rows: &[[f64; 5]]) -> f64 {
    rows.iter()
        .map(|r| r[0])
        .filter(|t| t.is_finite())
        .fold(1e-3, f64::max)
}

/// The rows of the controller's CSV trace (`t_s, reference, position, velocity, current`;
/// header skipped), read with the `csv` crate. A row that is not five numbers is skipped (a
/// trace cut short by a stop ends in a partial row).
pub fn read_trace_rows(trace_csv: &Path) -> Result<Vec<[f64; 5]>, String> {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(trace_csv)
        .map_err(|e| format!("{}: {e}", trace_csv.display()))?;
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let Ok(rec) = rec else { continue };
        let v: Vec<f64> = rec.iter().filter_map(|c| c.parse().ok()).collect();
        if let [t, r, x, v, i] = v[..] {
            rows.push([t, r, x, v, i]);
        }
    }
    Ok(rows)
}

/// Writes `response.svg` from the controller's trace: reference and position, and current.
pub fn plot_response(
    trace_csv: &Path,
    out_svg: &Path,
    title: &str,
) -> Result<Vec<[f64; 5]>, String> {
    let rows = read_trace_rows(trace_csv)?;
    let t_end = response_span_s(&rows);
    let root = SVGBackend::new(out_svg, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let (top, bottom) = root.split_vertically(450);
    let ymax = rows.iter().map(|r| r[1].max(r[2])).fold(0.0, f64::max) * 1e3 * 1.1 + 1.0;
    let mut c1 = ChartBuilder::on(&top)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .caption("position (mm)", ("sans-serif", 16))
        .build_cartesian_2d(0.0..t_end, 0.0..ymax)
        .map_err(|e| e.to_string())?;
    c1.configure_mesh()
        .x_desc("plant time (s)")
        .draw()
        .map_err(|e| e.to_string())?;
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    c1.draw_series(LineSeries::new(
        rows.iter().map(|r| (r[0], r[1] * 1e3)),
        orange.stroke_width(2),
    ))
    .map_err(|e| e.to_string())?
    .label("reference")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange.stroke_width(2)));
    c1.draw_series(LineSeries::new(
        rows.iter().map(|r| (r[0], r[2] * 1e3)),
        blue.stroke_width(2),
    ))
    .map_err(|e| e.to_string())?
    .label("LVDT position")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2)));
    c1.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    let (imin, imax) = rows
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), r| (a.min(r[4]), b.max(r[4])));
    let mut c2 = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .caption("controller current (mA)", ("sans-serif", 16))
        .build_cartesian_2d(0.0..t_end, (imin - 1.0)..(imax + 1.0))
        .map_err(|e| e.to_string())?;
    c2.configure_mesh()
        .x_desc("plant time (s)")
        .draw()
        .map_err(|e| e.to_string())?;
    c2.draw_series(LineSeries::new(
        rows.iter().map(|r| (r[0], r[4])),
        RGBColor(44, 160, 44).stroke_width(2),
    ))
    .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ModelInvalid, ModelKind, StateVar};

    fn summary_us(p99_us: f64) -> Summary {
        Summary {
            count: 1000,
            p50_us: 1.0,
            p99_us,
            p999_us: p99_us,
            max_us: p99_us,
            mean_us: 1.0,
        }
    }

    fn plant(response_p99_us: f64) -> RunReport {
        RunReport {
            config: "x.toml".into(),
            mode: PlantMode::Simplified,
            period_ns: 1_000_000,
            overrun: crate::config::OverrunPolicy::Skip,
            wall_s: 1.0,
            exit: "Stopped".into(),
            ticks: 1000,
            wakeups: 1000,
            misses_late_wakeup: 0,
            misses_compute_overrun: 0,
            misses_late_response: 0,
            commands_applied: 990,
            commands_rejected: 0,
            watchdog_trips: 0,
            records_dropped: 0,
            ipc_errors: 0,
            models_invalid: 0,
            model_invalid: None,
            on_model_invalid: crate::config::ModelInvalidAction::Halt,
            dead_nodes_cleaned: 0,
            sched_fifo: false,
            memory_locked: false,
            cpu_dma_latency: false,
            warnings: vec![],
            histograms: vec![
                ("wakeup_latency".into(), summary_us(50.0)),
                ("response".into(), summary_us(response_p99_us)),
            ],
            recording: None,
            actuators: vec![],
            model_invalid_actuator: None,
        }
    }

    fn controller() -> ControllerReport {
        ControllerReport {
            feedback_received: 1000,
            commands_sent: 1000,
            feedback_ticks_skipped: 0,
            stale_feedback: 0,
            round_trip: summary_us(10.0),
            tracking_rms_m: 0.0,
            tracking_max_m: 0.0,
            final_reference_m: 0.01,
            final_position_m: 0.01,
            wall_s: 1.0,
            actuators: Vec::new(),
            wait: "poll".into(),
            empty_polls: 7,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ehas-soak-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("scratch dir");
        d
    }

    /// A shell that appends `who` to `order` on SIGTERM and exits; returned once its trap is
    /// set (it says so on stdout, which this reads).
    fn term_recorder(who: &str, order: &Path) -> Child {
        use std::io::BufRead as _;
        let script = format!(
            "trap 'echo {who} >> \"{}\"; exit 0' TERM; echo ready; while :; do sleep 0.01; done",
            order.display()
        );
        let mut c = Command::new("sh")
            .args(["-c", &script])
            .stdout(Stdio::piped())
            .spawn()
            .expect("sh starts");
        let mut line = String::new();
        let out = c.stdout.take().expect("stdout");
        std::io::BufReader::new(out)
            .read_line(&mut line)
            .expect("ready line");
        assert_eq!(line, "ready\n");
        c
    }

    #[test]
    fn the_soak_stops_the_plant_before_the_controller() {
        // the other order leaves the plant a silence at the end of the run, which its
        // watchdog takes for a stalled controller: tests/soak.rs's trip count relies on this
        let dir = scratch("stop-order");
        let order = dir.join("order");
        let mut plant = Guard(Some(term_recorder("plant", &order)));
        let mut ctl = Guard(Some(term_recorder("controller", &order)));
        stop_both(&dir, &mut plant, &mut ctl, None).expect("both stop");
        assert!(plant.0.is_none() && ctl.0.is_none());
        let text = std::fs::read_to_string(&order).expect("order file");
        assert_eq!(text, "plant\ncontroller\n");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_response_beyond_the_period_fails_the_soak() {
        let t = crate::config::ServerSettings::defaults("x").soak;
        let ctl = controller();
        let find = |cs: &[Check]| {
            cs.iter()
                .find(|c| c.name == "response time p99 (us)")
                .cloned()
                .expect("a response check")
        };
        let ok = find(&checks(&t, &plant(300.0), &ctl));
        assert!(ok.pass && ok.limit == 1000.0, "{ok:?}");
        let late = find(&checks(&t, &plant(1200.0), &ctl));
        assert!(!late.pass, "{late:?}");
    }

    /// The plant's `summary.json`, as `write_report` writes it, reads back into the same
    /// `RunReport`, recording and invalid-model report included (a non-finite value, written
    /// as `null`, comes back as NaN).
    #[test]
    fn the_plant_summary_reads_back_into_its_report_type() {
        let dir = scratch("summary");
        let mut r = plant(300.0);
        r.model_invalid = Some(ModelInvalid {
            tick: 7,
            model: ModelKind::Reference,
            variable: StateVar::PHeadPa,
            value: f64::NAN,
            low: -1.0e5,
            high: 4.0e7,
        });
        r.recording = Some(RecordingOutcome {
            path: "run.hrec".into(),
            ok: false,
            error: Some("disk full".into()),
            frames_written: 12,
            dropped_write: 3,
            dropped_queue: 0,
            dropped_ring: 1,
            bytes: 4096,
            trailer_written: false,
        });
        let hist = crate::telemetry::HistSet::new(1_000_000);
        crate::server::write_report(&dir, &r, &hist).expect("write");
        let back: RunReport = read_report(&dir.join("summary.json")).expect("typed read");
        let invalid = back.model_invalid.expect("model_invalid read back");
        assert!(invalid.value.is_nan(), "{invalid:?}");
        assert_eq!(
            (invalid.tick, invalid.low, invalid.high),
            (7, -1.0e5, 4.0e7)
        );
        let (mut a, mut b) = (back.clone(), r.clone());
        a.model_invalid = None;
        b.model_invalid = None;
        assert_eq!(a, b);
        assert!(recording_trouble(back.recording.as_ref()));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A report that is not the plant's (a field missing) is an error naming the file, not
    /// a soak whose checks quietly read NaN.
    #[test]
    fn a_plant_summary_without_a_field_is_an_error_naming_the_file() {
        let dir = scratch("partial");
        let p = dir.join("summary.json");
        let mut v = serde_json::to_value(plant(300.0)).expect("json");
        v.as_object_mut().expect("object").remove("ticks");
        std::fs::write(&p, v.to_string()).expect("write");
        let err = read_report::<RunReport>(&p).expect_err("a missing field");
        let msg = err.to_string();
        assert!(
            msg.contains("summary.json") && msg.contains("ticks"),
            "{msg}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A controller report written before the wait mode existed (no `wait`, no
    /// `empty_polls`) reads as an event-waiting controller's.
    #[test]
    fn a_controller_report_without_its_wait_reads_as_event() {
        let dir = scratch("controller-old");
        let p = dir.join("controller.json");
        let mut v = serde_json::to_value(controller()).expect("json");
        let o = v.as_object_mut().expect("object");
        o.remove("wait");
        o.remove("empty_polls");
        std::fs::write(&p, v.to_string()).expect("write");
        let r = read_report::<ControllerReport>(&p).expect("typed read");
        assert_eq!((r.wait.as_str(), r.empty_polls), ("event", 0));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The controller's report round-trips through its type.
    #[test]
    fn the_controller_report_reads_back_into_its_type() {
        let dir = scratch("controller");
        let p = dir.join("controller.json");
        let c = controller();
        std::fs::write(&p, serde_json::to_string_pretty(&c).expect("json")).expect("write");
        assert_eq!(read_report::<ControllerReport>(&p).expect("typed read"), c);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
