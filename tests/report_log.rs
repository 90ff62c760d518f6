//! The periodic log line of `run`: never a line of all-zero percentiles (issue 7, item 21).
//!
//! The real-time thread hands its histograms to the non-real-time side every
//! `histogram_swap_wakeups` wake-ups; the log line every `telemetry.report_interval_s` shows
//! what was merged since the last line. With a swap once a second and a line every half
//! second, every other line had no samples and printed zeros.

use std::process::Command;

use ehas_hil::rt::looper::SharedCounters;
use ehas_hil::server::{histogram_swap_wakeups, interval_line};
use ehas_hil::telemetry::HistSet;

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

/// Swap instants (in ns since the loop's start) inside `[from, to)`.
fn swaps_in(from: u64, to: u64, every_ns: u64) -> u64 {
    to.div_ceil(every_ns) - from.div_ceil(every_ns)
}

#[test]
fn every_report_interval_receives_several_histogram_swaps() {
    for period_ns in [100_000u64, 250_000, 1_000_000, 10_000_000] {
        for report_s in [0.05, 0.1, 0.25, 0.5, 0.75, 1.0, 2.5, 5.0, 60.0] {
            let every_ns = histogram_swap_wakeups(period_ns, report_s) * period_ns;
            let report_ns = (report_s * 1e9) as u64;
            if report_ns < 4 * period_ns {
                continue; // a line more often than every few ticks cannot hold several swaps
            }
            // report windows at any phase against the swaps: each holds at least 3
            for k in 0..200u64 {
                let from = k * report_ns + k * 7_919; // drift the phase a little every window
                let n = swaps_in(from, from + report_ns, every_ns);
                assert!(
                    n >= 3,
                    "period {period_ns} ns, report every {report_s} s: window {k} holds {n} swaps (swap every {every_ns} ns)"
                );
            }
            assert!(every_ns <= 1_000_000_000, "a swap at least once a second");
        }
    }
    // the old cadence (once a second) left every other half-second window empty
    let old_every = 1_000_000_000u64;
    assert_eq!(swaps_in(500_000_001, 1_000_000_000, old_every), 0);
}

#[test]
fn an_interval_without_samples_says_so_instead_of_printing_zeros() {
    let c = SharedCounters::default();
    let mut h = HistSet::new(1_000_000_000);
    let line = interval_line(&c, &h, &[]);
    assert!(
        line.contains("wake-up late us: no samples") && line.contains("compute us: no samples"),
        "{line}"
    );
    assert!(!line.contains("p50 0.0"), "{line}");
    h.wakeup.saturating_record(12_000);
    h.compute.saturating_record(5_000);
    let line = interval_line(&c, &h, &[]);
    assert!(line.contains("wake-up late us p50 12.0"), "{line}");
    assert!(line.contains("compute us p50 5.0"), "{line}");
}

#[test]
fn on_a_plant_of_several_actuators_the_line_names_the_stale_and_the_rejecting_ones() {
    use std::sync::atomic::Ordering;
    let names: Vec<String> = ["fmv", "vsv", "rudder"].map(String::from).to_vec();
    let c = SharedCounters::for_plant(3);
    c.per_actuator[1].stale.store(1, Ordering::Relaxed);
    c.per_actuator[2]
        .commands_rejected
        .store(4, Ordering::Relaxed);
    c.commands_rejected.store(4, Ordering::Relaxed);
    let line = interval_line(&c, &HistSet::new(1_000_000_000), &names);
    assert!(line.contains("rejected 4 (rudder 4)"), "{line}");
    assert!(line.ends_with("(STALE: vsv)"), "{line}");
    // one actuator: the line of before
    let one = SharedCounters::for_plant(1);
    one.stale.store(1, Ordering::Relaxed);
    let line = interval_line(&one, &HistSet::new(1_000_000_000), &names[..1]);
    assert!(line.ends_with("watchdog 0 (STALE)"), "{line}");
}

#[test]
fn a_half_second_report_interval_prints_percentiles_on_every_line() {
    let out = Command::new(PLANT)
        .args(["run", "--duration", "3s", "--set"])
        .arg(format!(
            "ipc.service_prefix=\"test/report-log-{}\"",
            std::process::id()
        ))
        .args(["--set", "telemetry.report_interval_s=0.5"])
        .env("RUST_LOG", "info")
        .output()
        .expect("plant runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("wake-up late us"))
        .collect();
    assert!(lines.len() >= 4, "too few periodic lines:\n{stderr}");
    for l in &lines {
        assert!(
            !l.contains("no samples") && !l.contains("p50 0.0 p99 0.0"),
            "a periodic line without samples:\n{stderr}"
        );
    }
}
