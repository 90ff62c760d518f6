//! The non-real-time side of a run: drains the record ring into the sink, merges the
//! histograms, answers fault-control requests, publishes the status, logs the periodic report
//! lines and sends the sd_notify keep-alive.

use std::sync::atomic::Ordering;

use super::RunSink;
use crate::rt::looper::SharedCounters;
use crate::telemetry::tick::TickRecord;
use crate::telemetry::{summary, Consumer, HistSet, Producer};
use crate::wire::{Status, ABI_VERSION};

/// The histograms merged on the non-real-time side.
pub(super) struct Merged {
    pub(super) cumulative: HistSet,
    pub(super) interval: HistSet,
}

/// Drains the record ring into the sink (fault changes first where a tick swapped) and merges
/// the histogram sets that came back, returning them emptied.
pub(super) fn drain_all(
    rings: &mut (
        Consumer<TickRecord>,
        Consumer<Box<HistSet>>,
        Producer<Box<HistSet>>,
    ),
    merged: &mut Merged,
    pending_faults: &mut std::collections::VecDeque<String>,
    fault_counts: &mut FaultCounts,
    sink: &mut dyn RunSink,
) {
    let (rec_rx, hist_full_rx, hist_empty_tx) = rings;
    while let Some(r) = rec_rx.pop() {
        // every swap's record reaches the ring (the loop only swaps when it has room), so the
        // accepted schedules pair with the marked records in order; the sink gets each change
        // with its tick and places it by tick even if it must drop the record itself
        if r.fault_swap {
            fault_counts.applied += 1;
            let toml = pending_faults.pop_front().unwrap_or_default();
            sink.fault_change(r.feedback.tick, &toml);
        }
        sink.record(&r);
    }
    while let Some(mut h) = hist_full_rx.pop() {
        merged.cumulative.add(&h);
        merged.interval.add(&h);
        h.reset();
        let _ = hist_empty_tx.push(h);
    }
}

/// Fault schedule changes seen by the non-real-time side.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct FaultCounts {
    pub(super) applied: u64,
    pub(super) rejected: u64,
}

pub(super) fn status_of(c: &SharedCounters, h: &HistSet, state: u32, f: FaultCounts) -> Status {
    let ld = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
    let q = |h: &hdrhistogram::Histogram<u64>, p: f64| {
        if h.is_empty() {
            0
        } else {
            h.value_at_quantile(p)
        }
    };
    Status {
        version: ABI_VERSION,
        state,
        ticks: ld(&c.ticks),
        misses_late_wakeup: ld(&c.misses_late_wakeup),
        misses_compute_overrun: ld(&c.misses_compute_overrun),
        commands_received: ld(&c.commands_applied),
        commands_rejected: ld(&c.commands_rejected),
        watchdog_trips: ld(&c.watchdog_trips),
        wakeup_p99_ns: q(&h.wakeup, 0.99),
        wakeup_max_ns: h.wakeup.max(),
        compute_p99_ns: q(&h.compute, 0.99),
        compute_max_ns: h.compute.max(),
        records_dropped: ld(&c.records_dropped),
        fault_changes_applied: f.applied,
        fault_changes_rejected: f.rejected,
        misses_late_response: ld(&c.misses_late_response),
        response_p99_ns: q(&h.response, 0.99),
        response_max_ns: h.response.max(),
    }
}

/// How many wake-ups the real-time thread records into one histogram set before it hands it
/// to the non-real-time side: a quarter of the report interval, at most a second, at least
/// one wake-up. So every periodic log line has several sets merged into it, whatever
/// `telemetry.report_interval_s` is (a swap once a second left every other line of a
/// half-second interval without samples).
pub fn histogram_swap_wakeups(period_ns: u64, report_interval_s: f64) -> u64 {
    let every_ns = (report_interval_s * 1e9 / 4.0).min(1e9);
    (every_ns / period_ns.max(1) as f64).floor().max(1.0) as u64
}

/// The text of a periodic log line for the interval histograms `h` and the counters: the
/// percentiles of wake-up lateness and compute time, or "no samples" for a histogram that
/// received none in the interval (never a line of zeros that reads like a perfect tick).
pub fn interval_line(c: &SharedCounters, h: &HistSet) -> String {
    let pct = |name: &str, hist: &hdrhistogram::Histogram<u64>| {
        if hist.is_empty() {
            format!("{name} us: no samples")
        } else {
            let s = summary(hist);
            format!(
                "{name} us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}",
                s.p50_us, s.p99_us, s.p999_us, s.max_us
            )
        }
    };
    let ld = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
    format!(
        "ticks {} | {} | {} | misses os {} ours {} | commands {} rejected {} | watchdog {}{}",
        ld(&c.ticks),
        pct("wake-up late", &h.wakeup),
        pct("compute", &h.compute),
        ld(&c.misses_late_wakeup),
        ld(&c.misses_compute_overrun),
        ld(&c.commands_applied),
        ld(&c.commands_rejected),
        ld(&c.watchdog_trips),
        if ld(&c.stale) == 1 { " (STALE)" } else { "" }
    )
}

pub(super) fn log_interval(c: &SharedCounters, h: &HistSet) {
    tracing::info!("{}", interval_line(c, h));
}
