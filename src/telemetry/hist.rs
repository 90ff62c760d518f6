//! Bounded HDR histograms of the loop's timings, and their text and JSON reports.
//!
//! Histograms are created once with fixed bounds (`new_with_bounds`, no auto-resize), so
//! recording on the real-time thread never allocates: values beyond the top saturate into it.
//!
//! Values are recorded in nanoseconds; the text reports here ([`summary`],
//! [`percentile_distribution`], the `.hgrm` files) are in microseconds. HdrHistogram's binary
//! forms of the same histograms (`.hdr` V2 files, the `latency.hlog` interval log) keep the
//! nanoseconds: see [`super::interval_log`].

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// The timing histograms the loop records, all in nanoseconds.
#[derive(Debug, Clone)]
pub struct HistSet {
    /// Wake-up lateness: now - deadline at wake-up (as cyclictest measures it).
    pub wakeup: Histogram<u64>,
    /// Period: time between successive wake-ups.
    pub period: Histogram<u64>,
    /// Compute time of the whole tick (wake-up to after publishing).
    pub compute: Histogram<u64>,
    /// Compute phase: draining and validating commands.
    pub phase_receive: Histogram<u64>,
    /// Compute phase: the model step(s), faults and sensors.
    pub phase_step: Histogram<u64>,
    /// Compute phase: publishing the feedback and notifying.
    pub phase_publish: Histogram<u64>,
    /// Age of the command applied: wake-up time - the command's send time.
    pub command_age: Histogram<u64>,
    /// Response time: when the feedback was out (its publish returned) minus the deadline
    /// of the tick it answers: what the device under test sees. Above one period, the
    /// feedback missed the next deadline.
    pub response: Histogram<u64>,
}

/// Names of the histograms, in [`HistSet::all`] order.
pub const HIST_NAMES: [&str; 8] = [
    "wakeup_latency",
    "period",
    "compute",
    "phase_receive",
    "phase_step",
    "phase_publish",
    "command_age",
    "response",
];

impl HistSet {
    /// Creates the set with values from 1 ns to `max_ns` at 3 significant digits.
    pub fn new(max_ns: u64) -> Self {
        let h = || {
            Histogram::<u64>::new_with_bounds(1, max_ns.max(2), 3)
                .unwrap_or_else(|_| Histogram::<u64>::new(3).unwrap_or_else(|_| unreachable!()))
        };
        HistSet {
            wakeup: h(),
            period: h(),
            compute: h(),
            phase_receive: h(),
            phase_step: h(),
            phase_publish: h(),
            command_age: h(),
            response: h(),
        }
    }

    /// All histograms with their names.
    pub fn all(&self) -> [(&'static str, &Histogram<u64>); 8] {
        [
            (HIST_NAMES[0], &self.wakeup),
            (HIST_NAMES[1], &self.period),
            (HIST_NAMES[2], &self.compute),
            (HIST_NAMES[3], &self.phase_receive),
            (HIST_NAMES[4], &self.phase_step),
            (HIST_NAMES[5], &self.phase_publish),
            (HIST_NAMES[6], &self.command_age),
            (HIST_NAMES[7], &self.response),
        ]
    }

    fn all_mut(&mut self) -> [&mut Histogram<u64>; 8] {
        [
            &mut self.wakeup,
            &mut self.period,
            &mut self.compute,
            &mut self.phase_receive,
            &mut self.phase_step,
            &mut self.phase_publish,
            &mut self.command_age,
            &mut self.response,
        ]
    }

    /// Empties every histogram (keeps the buckets: no allocation).
    pub fn reset(&mut self) {
        for h in self.all_mut() {
            h.reset();
        }
    }

    /// Adds `other` (same bounds) into this set.
    pub fn add(&mut self, other: &HistSet) {
        for (dst, (_, src)) in self.all_mut().into_iter().zip(other.all()) {
            // same bounds by construction: addition cannot fail or resize
            let _ = dst.add(src);
        }
    }
}

/// Percentile summary of one histogram, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Median, us.
    pub p50_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// 99.9th percentile, us.
    pub p999_us: f64,
    /// Maximum, us.
    pub max_us: f64,
    /// Mean, us.
    pub mean_us: f64,
}

/// The percentile summary of `h` (ns values reported in us).
pub fn summary(h: &Histogram<u64>) -> Summary {
    let us = |v: u64| v as f64 / 1000.0;
    if h.is_empty() {
        return Summary {
            count: 0,
            p50_us: 0.0,
            p99_us: 0.0,
            p999_us: 0.0,
            max_us: 0.0,
            mean_us: 0.0,
        };
    }
    Summary {
        count: h.len(),
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
        mean_us: h.mean() / 1000.0,
    }
}

/// HdrHistogram's percentile-distribution text (`.hgrm`), values in microseconds, as written
/// by `outputPercentileDistribution` (5 ticks per half distance), so the usual HdrHistogram
/// plotters read it.
pub fn percentile_distribution(h: &Histogram<u64>) -> String {
    use std::fmt::Write as _;
    let scale = 1000.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    if !h.is_empty() {
        let mut cum = 0u64;
        for v in h.iter_quantiles(5) {
            let q = v.quantile_iterated_to();
            let value = h.highest_equivalent(v.value_iterated_to()) as f64 / scale;
            cum += v.count_since_last_iteration();
            if q < 1.0 {
                let _ = writeln!(s, "{value:12.3} {q:2.12} {cum:10} {:14.2}", 1.0 / (1.0 - q));
            } else {
                let _ = writeln!(s, "{value:12.3} {q:2.12} {cum:10}");
            }
        }
    }
    let mean = if h.is_empty() { 0.0 } else { h.mean() / scale };
    let sd = if h.is_empty() { 0.0 } else { h.stdev() / scale };
    let _ = writeln!(s, "#[Mean    = {mean:12.3}, StdDeviation   = {sd:12.3}]");
    let _ = writeln!(
        s,
        "#[Max     = {:12.3}, Total count    = {:12}]",
        h.max() as f64 / scale,
        h.len()
    );
    let _ = writeln!(
        s,
        "#[Buckets = {:12}, SubBuckets     = {:12}]",
        h.buckets(),
        h.distinct_values()
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturates_without_resizing_and_summarises() {
        let mut set = HistSet::new(1_000_000);
        for v in 1..=1000u64 {
            set.wakeup.saturating_record(v * 1000);
        }
        set.wakeup.saturating_record(5_000_000_000); // beyond the bound: saturates
        assert_eq!(set.wakeup.len(), 1001);
        assert!(set.wakeup.max() <= 1_001_000);
        let s = summary(&set.wakeup);
        assert!((s.p50_us - 500.0).abs() < 2.0, "{s:?}");
        let text = percentile_distribution(&set.wakeup);
        assert!(text.contains("Value") && text.contains("#[Max"));
        let counts: Vec<u64> = text
            .lines()
            .skip(2)
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .nth(2)
                    .and_then(|c| c.parse().ok())
                    .unwrap_or(0)
            })
            .collect();
        assert!(
            counts.windows(2).all(|w| w[0] <= w[1]),
            "cumulative counts rise"
        );
        assert_eq!(counts.last(), Some(&1001));
        let last_data = text
            .lines()
            .rfind(|l| !l.starts_with('#') && !l.trim().is_empty())
            .unwrap_or("");
        assert!(last_data.contains("1.000000000000"), "{last_data}");
        let mut other = HistSet::new(1_000_000);
        other.add(&set);
        assert_eq!(other.wakeup.len(), 1001);
        other.reset();
        assert!(other.wakeup.is_empty());
    }
}
