//! The soak's watch over its window: when the window opens, the progress line, the plant
//! still running, the controller ending early, and the host's CPU time over the window.

use std::io::IsTerminal;
use std::path::Path;
use std::time::{Duration, Instant};

use super::children::Guard;
use super::{SoakError, SoakOptions};
use crate::config::HilConfig;
use crate::ipc::iox::StatusWatcher;
use crate::telemetry::host_cpu::{clock_ticks_per_s, CpuTimes, HostCpuShare};

/// What [`watch`] saw: whether the controller ended on its own (its exit status) and the
/// machine's CPU time over the measured window.
pub(super) struct Watched {
    pub(super) ctl_ended_early: Option<std::process::ExitStatus>,
    pub(super) host_cpu: Option<HostCpuShare>,
}

/// How long the soak waits for the controller's first command before it times the run anyway.
const WINDOW_START_WAIT: Duration = Duration::from_secs(30);

/// Watches the run, with a progress line, until the measured window has passed or the
/// controller ended on its own, and reads the machine's CPU time at both ends of the window; a
/// plant that exits is an error.
pub(super) fn watch(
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
    // the machine's CPU counters at that instant
    let mut cpu_at_start: Option<CpuTimes> = None;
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
            window_start = Some(Instant::now());
            cpu_at_start = CpuTimes::read().ok();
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
    let host_cpu = cpu_at_start
        .zip(window_start)
        .and_then(|(c, at)| host_cpu_since(&c, at));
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

/// The machine's CPU time from `start`, the counters read at `at`, to now; `None` when the
/// counters cannot be read.
fn host_cpu_since(start: &CpuTimes, at: Instant) -> Option<HostCpuShare> {
    let end = CpuTimes::read().ok()?;
    Some(end.since(start, at.elapsed().as_secs_f64(), clock_ticks_per_s()))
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
