//! The machine's CPU time over a window, from the aggregate `cpu` line of `/proc/stat`: how
//! much of it the machine's own work used, how much was idle, and how much a hypervisor took
//! away (steal: time a virtual CPU wanted to run and the host ran something else).
//!
//! A soak reads it at the start and at the end of its measured window
//! ([`crate::soak::SoakReport::host_cpu`]), so that a report whose wake-up lateness is the
//! host's says so by a figure: on a shared virtual machine the same binary and settings give
//! wake-up p99s from 70 us to 2 ms on different nights (docs/performance.md, "Session 13").
//! Not on the real-time thread: the soak supervisor reads the file, a separate process.

use serde::{Deserialize, Serialize};

/// Where Linux keeps the counters.
pub const PROC_STAT: &str = "/proc/stat";

/// Why the CPU counters could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HostCpuError {
    /// The file could not be read (not Linux, or no `/proc`).
    #[error("{path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The text has no aggregate `cpu` line.
    #[error("no aggregate `cpu` line")]
    NoCpuLine,
    /// A counter of the `cpu` line is missing or not a whole number.
    #[error("the `cpu` line's field {index} ({name}) is missing or not a whole number")]
    BadField {
        /// 1-based position after the `cpu` label.
        index: usize,
        /// What the field counts.
        name: &'static str,
    },
}

/// The eight counters of the `cpu` line that we use, in clock ticks since boot, in the
/// file's order (guest time is already inside `user` and `nice`).
const FIELDS: [&str; 8] = [
    "user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal",
];

/// The machine's CPU time since boot, by kind, in clock ticks (`USER_HZ`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    /// `user`, `nice`, `system`, `idle`, `iowait`, `irq`, `softirq`, `steal`.
    pub ticks: [u64; 8],
}

impl CpuTimes {
    /// The counters of the aggregate `cpu` line of `/proc/stat`'s text `stat`.
    pub fn parse(stat: &str) -> Result<Self, HostCpuError> {
        let line = stat
            .lines()
            .find(|l| l.split_whitespace().next() == Some("cpu"))
            .ok_or(HostCpuError::NoCpuLine)?;
        let mut values = line.split_whitespace().skip(1);
        let mut ticks = [0u64; 8];
        for (i, (t, name)) in ticks.iter_mut().zip(FIELDS).enumerate() {
            *t = values
                .next()
                .and_then(|v| v.parse().ok())
                .ok_or(HostCpuError::BadField { index: i + 1, name })?;
        }
        Ok(CpuTimes { ticks })
    }

    /// The counters now, from [`PROC_STAT`].
    pub fn read() -> Result<Self, HostCpuError> {
        let text = std::fs::read_to_string(PROC_STAT).map_err(|e| HostCpuError::Read {
            path: PROC_STAT.into(),
            reason: e.to_string(),
        })?;
        Self::parse(&text)
    }

    /// The shares of the CPU time from `earlier` to `self` (counters that went backwards,
    /// which Linux does not do, count as zero).
    pub fn since(&self, earlier: &CpuTimes) -> HostCpuShare {
        let mut d = [0u64; 8];
        for ((d, now), then) in d.iter_mut().zip(self.ticks).zip(earlier.ticks) {
            *d = now.saturating_sub(then);
        }
        let total: u64 = d.iter().sum();
        let pct = |n: u64| {
            if total == 0 {
                0.0
            } else {
                100.0 * n as f64 / total as f64
            }
        };
        let [user, nice, system, idle, iowait, irq, softirq, steal] = d;
        let busy = user + nice + system + irq + softirq;
        let wanted = busy + steal;
        HostCpuShare {
            busy_pct: pct(busy),
            idle_pct: pct(idle + iowait),
            steal_pct: pct(steal),
            steal_of_wanted_pct: if wanted == 0 {
                0.0
            } else {
                100.0 * steal as f64 / wanted as f64
            },
            ticks: total,
        }
    }
}

/// The machine's CPU time over a window, in % of all its CPUs' time then.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HostCpuShare {
    /// Used by the machine's own work (user, nice, system, interrupts), %.
    pub busy_pct: f64,
    /// Idle, waiting for I/O included, %.
    pub idle_pct: f64,
    /// Taken by the hypervisor for other work while a virtual CPU wanted to run, %.
    pub steal_pct: f64,
    /// The steal in % of the time the CPUs wanted to run (busy plus steal): the share of
    /// the machine's own work that waited for the host.
    pub steal_of_wanted_pct: f64,
    /// Clock ticks the shares are of (all CPUs together; `USER_HZ`, 100 a second on Linux).
    pub ticks: u64,
}

impl HostCpuShare {
    /// The report's line.
    pub fn line(&self) -> String {
        format!(
            "host CPU over the window: steal {:.2} %, busy {:.1} %, idle {:.1} % of all CPUs' time ({} ticks of /proc/stat); the steal is {:.1} % of the time they wanted to run (time the hypervisor ran other work instead)",
            self.steal_pct, self.busy_pct, self.idle_pct, self.ticks, self.steal_of_wanted_pct
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEFORE: &str = "cpu  419336 0 28718 137364 1277 0 444 2638 0 0\n\
                          cpu0 193913 0 13660 86780 442 0 267 1363 0 0\n\
                          intr 1 2 3\n";
    const AFTER: &str = "cpu  419536 10 28818 137864 1377 50 444 2738 0 0\n";

    #[test]
    fn shares_of_a_window() {
        let a = CpuTimes::parse(BEFORE).expect("before");
        let b = CpuTimes::parse(AFTER).expect("after");
        assert_eq!(a.ticks, [419336, 0, 28718, 137364, 1277, 0, 444, 2638]);
        let s = b.since(&a);
        // 200 + 10 + 100 + 500 + 100 + 50 + 0 + 100
        assert_eq!(s.ticks, 1060);
        assert!((s.busy_pct - 100.0 * 360.0 / 1060.0).abs() < 1e-12);
        assert!((s.idle_pct - 100.0 * 600.0 / 1060.0).abs() < 1e-12);
        assert!((s.steal_pct - 100.0 * 100.0 / 1060.0).abs() < 1e-12);
        assert!((s.busy_pct + s.idle_pct + s.steal_pct - 100.0).abs() < 1e-9);
        assert!((s.steal_of_wanted_pct - 100.0 * 100.0 / 460.0).abs() < 1e-12);
        assert!(s.line().contains("steal 9.43 %"), "{}", s.line());
        assert!(s.line().contains("21.7 % of the time"), "{}", s.line());
    }

    #[test]
    fn an_empty_window_and_a_counter_that_went_back_are_zero() {
        let a = CpuTimes::parse(AFTER).expect("after");
        let s = a.since(&a);
        assert_eq!(
            (s.ticks, s.steal_pct, s.busy_pct, s.steal_of_wanted_pct),
            (0, 0.0, 0.0, 0.0)
        );
        let b = CpuTimes::parse(BEFORE).expect("before");
        assert_eq!(b.since(&a).ticks, 0);
    }

    #[test]
    fn a_bad_cpu_line_names_the_field() {
        assert_eq!(
            CpuTimes::parse("cpu0 1 2 3\n"),
            Err(HostCpuError::NoCpuLine)
        );
        let e = CpuTimes::parse("cpu  1 2 3 4 5 6 7\n").expect_err("no steal");
        assert_eq!(
            e,
            HostCpuError::BadField {
                index: 8,
                name: "steal"
            }
        );
        assert!(e.to_string().contains("field 8 (steal)"), "{e}");
        let e = CpuTimes::parse("cpu  1 x 3 4 5 6 7 8\n").expect_err("not a number");
        assert!(e.to_string().contains("field 2 (nice)"), "{e}");
    }

    #[test]
    fn this_machine_has_the_counters() {
        let a = CpuTimes::read().expect("/proc/stat");
        assert!(a.ticks.iter().sum::<u64>() > 0, "{a:?}");
        assert!(a.ticks[3] > 0, "no idle time since boot: {a:?}");
    }
}
