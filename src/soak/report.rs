//! The soak's verdict and its text: the threshold checks against the plant's and the
//! controller's reports, and the report a person reads.

use super::{Check, ControllerReport, SoakReport};
use crate::config::SoakSettings;
use crate::record::RecordingOutcome;
use crate::server::RunReport;
use crate::telemetry::Summary;

/// A histogram figure of the plant's report (NaN when the histogram is missing).
fn hist_field(plant: &RunReport, name: &str, field: fn(&Summary) -> f64) -> f64 {
    plant.histogram(name).map(field).unwrap_or(f64::NAN)
}

pub(super) fn checks(t: &SoakSettings, plant: &RunReport, ctl: &ControllerReport) -> Vec<Check> {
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
pub(super) fn recording_trouble(rec: Option<&RecordingOutcome>) -> bool {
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
