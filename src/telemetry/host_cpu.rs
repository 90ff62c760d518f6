//! The machine's CPU time over a window, from the aggregate `cpu` line of `/proc/stat`: how
//! much of it the machine's own work used, how much was idle, and how much a hypervisor took
//! away (steal: time a virtual CPU wanted to run and the host ran something else).
//!
//! A soak reads it when its measured window opens and when it closes
//! ([`crate::soak::SoakReport::host_cpu`]), so that a soak whose wake-ups were late while the
//! host took the CPUs says so by a figure (docs/performance.md, "Session 13"). Not on the
//! real-time thread: the soak supervisor, a separate process, reads the file.
//!
//! **Busy time is derived, not read.** On a tickless kernel with tick-based accounting (this
//! VM: `CONFIG_NO_HZ_IDLE`, `CONFIG_TICK_CPU_ACCOUNTING`, 250 Hz) idle time is accounted
//! from the idle periods' own clock, but user and system time are sampled: each scheduler
//! tick charges its whole 4 ms to whatever runs at that instant. A loop that runs a part of
//! every millisecond aliases against that sample. In 20 s soaks of the same settings the
//! counters held 3503 of the window's 4000 ticks in one run and 5500 in another, where the
//! idle time left 15 % for the rest both times. So the window's CPU time is its wall time on
//! every CPU, and what is not idle is busy or stolen; [`HostCpuShare::busy_counted_pct`]
//! keeps what the user and system counters said.
//!
//! **Steal and idle overlap.** A halted virtual CPU that an interrupt wakes and the host does
//! not run yet is idle to the guest and steal to the host, both. The soaks of 2026-12-18 show
//! it: the not-idle share stayed at 15-16 % whether the host stole 0.1 % or 6 %. So busy lies
//! between
//! `not idle - steal` ([`HostCpuShare::busy_pct`]) and `not idle`
//! ([`HostCpuShare::not_idle_pct`]), and the steal's share of the time the CPUs wanted to run
//! between [`HostCpuShare::steal_of_wanted_min_pct`] and
//! [`HostCpuShare::steal_of_wanted_pct`].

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

/// The counters of the `cpu` line that we use, in the file's order (guest time is already
/// inside `user` and `nice`).
const FIELDS: [&str; 8] = [
    "user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal",
];

/// The machine's CPU time since boot, by kind, in clock ticks (`USER_HZ`, all CPUs
/// together), and how many CPUs the file lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    /// User and nice time (guest time inside).
    pub user_ticks: u64,
    /// System, hard and soft interrupt time.
    pub system_ticks: u64,
    /// Idle time.
    pub idle_ticks: u64,
    /// Time idle with I/O outstanding (Linux may let it go backwards).
    pub iowait_ticks: u64,
    /// Time the hypervisor ran something else while a virtual CPU wanted to run.
    pub steal_ticks: u64,
    /// The `cpuN` lines: the CPUs the counters are summed over.
    pub cpus: u32,
}

impl CpuTimes {
    /// The counters of the aggregate `cpu` line of `/proc/stat`'s text `stat`, and its
    /// `cpuN` lines counted.
    pub fn parse(stat: &str) -> Result<Self, HostCpuError> {
        let line = stat
            .lines()
            .find(|l| label(l) == "cpu")
            .ok_or(HostCpuError::NoCpuLine)?;
        let mut values = line.split_whitespace().skip(1);
        let mut v = [0u64; 8];
        for (i, (t, name)) in v.iter_mut().zip(FIELDS).enumerate() {
            *t = values
                .next()
                .and_then(|x| x.parse().ok())
                .ok_or(HostCpuError::BadField { index: i + 1, name })?;
        }
        let [user, nice, system, idle, iowait, irq, softirq, steal] = v;
        let is_cpu_n = |l: &&str| {
            label(l)
                .strip_prefix("cpu")
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        };
        Ok(CpuTimes {
            user_ticks: user + nice,
            system_ticks: system + irq + softirq,
            idle_ticks: idle,
            iowait_ticks: iowait,
            steal_ticks: steal,
            cpus: stat.lines().filter(is_cpu_n).count() as u32,
        })
    }

    /// The counters now, from [`PROC_STAT`].
    pub fn read() -> Result<Self, HostCpuError> {
        let text = std::fs::read_to_string(PROC_STAT).map_err(|e| HostCpuError::Read {
            path: PROC_STAT.into(),
            reason: e.to_string(),
        })?;
        Self::parse(&text)
    }

    /// The shares of the CPU time from `earlier` to `self`, `wall_s` seconds apart, with
    /// `ticks_per_s` clock ticks a second (`USER_HZ`: [`clock_ticks_per_s`]). The window's CPU
    /// time is `wall_s * ticks_per_s * cpus`, or the idle and steal time if that is more.
    /// Idle counts with its I/O wait (together, since I/O wait may go backwards).
    pub fn since(&self, earlier: &CpuTimes, wall_s: f64, ticks_per_s: f64) -> HostCpuShare {
        let idle = (self.idle_ticks + self.iowait_ticks)
            .saturating_sub(earlier.idle_ticks + earlier.iowait_ticks) as f64;
        let steal = self.steal_ticks.saturating_sub(earlier.steal_ticks) as f64;
        let counted_busy = (self.user_ticks + self.system_ticks)
            .saturating_sub(earlier.user_ticks + earlier.system_ticks)
            as f64;
        let window = (wall_s * ticks_per_s * f64::from(self.cpus)).max(idle + steal);
        let pct = |n: f64, of: f64| if of > 0.0 { 100.0 * n / of } else { 0.0 };
        let not_idle = window - idle;
        HostCpuShare {
            busy_pct: pct(not_idle - steal, window),
            not_idle_pct: pct(not_idle, window),
            idle_pct: pct(idle, window),
            steal_pct: pct(steal, window),
            steal_of_wanted_pct: pct(steal, not_idle),
            steal_of_wanted_min_pct: pct(steal, not_idle + steal),
            busy_counted_pct: pct(counted_busy, window),
            ticks: window.round() as u64,
            cpus: self.cpus,
        }
    }
}

/// The first word of a `/proc/stat` line: what it counts.
fn label(line: &str) -> &str {
    line.split_whitespace().next().unwrap_or("")
}

/// `USER_HZ`, the clock ticks a second of `/proc/stat` (`sysconf(_SC_CLK_TCK)`; 100 where
/// it cannot be read, Linux's value on x86 and ARM).
pub fn clock_ticks_per_s() -> f64 {
    // SAFETY: sysconf(3) reads a constant and has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 {
        t as f64
    } else {
        100.0
    }
}

/// The machine's CPU time over a window, in % of all its CPUs' time then (wall time times
/// CPUs). Steal may overlap idle (the module's note), so busy and the steal's share of the
/// wanted time are given as bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HostCpuShare {
    /// Busy at the least: neither idle nor stolen, %. The three shares `busy`, `idle` and
    /// `steal` sum to 100.
    pub busy_pct: f64,
    /// Not idle, %: busy plus steal, or busy alone where the steal lay inside idle (busy at
    /// the most).
    pub not_idle_pct: f64,
    /// Idle, waiting for I/O included, %.
    pub idle_pct: f64,
    /// Taken by the hypervisor for other work while a virtual CPU wanted to run, %.
    pub steal_pct: f64,
    /// The steal in % of the not-idle time: its share of the time the CPUs wanted to run, at
    /// the most (steal outside idle).
    pub steal_of_wanted_pct: f64,
    /// The same at the least (steal inside idle): the steal over not-idle plus steal, %.
    pub steal_of_wanted_min_pct: f64,
    /// What the user and system counters say of the busy time, %: sampled at the scheduler's
    /// tick, so a 1 kHz loop's share can be far off either way (the module's note).
    pub busy_counted_pct: f64,
    /// Clock ticks (`USER_HZ`) the shares are of: the window's wall time times the CPUs, or
    /// its idle and steal time if that is more.
    pub ticks: u64,
    /// The CPUs.
    pub cpus: u32,
}

impl HostCpuShare {
    /// The report's line.
    pub fn line(&self) -> String {
        format!(
            "host CPU over the window: steal {:.2} %, busy {:.1}-{:.1} %, idle {:.1} % of {} CPUs' time ({} ticks; the sampled counters say busy {:.1} %); the steal is {:.1}-{:.1} % of the time they wanted to run (time the hypervisor ran other work instead; the guest counts some of it as idle)",
            self.steal_pct,
            self.busy_pct,
            self.not_idle_pct,
            self.idle_pct,
            self.cpus,
            self.ticks,
            self.busy_counted_pct,
            self.steal_of_wanted_min_pct,
            self.steal_of_wanted_pct
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEFORE: &str = "cpu  419336 0 28718 137364 1277 0 444 2638 0 0\n\
                          cpu0 193913 0 13660 86780 442 0 267 1363 0 0\n\
                          cpu1 225423 0 15058 50584 835 0 177 1275 0 0\n\
                          intr 1 2 3\n";
    // 2 s later on 2 CPUs: 400 ticks; the counters hold 370 of them
    const AFTER: &str = "cpu  419396 10 28748 137564 1327 0 444 2658 0 0\n\
                         cpu0 1 2 3 4 5 6 7 8 0 0\n\
                         cpu1 1 2 3 4 5 6 7 8 0 0\n";

    #[test]
    fn shares_of_a_window() {
        let a = CpuTimes::parse(BEFORE).expect("before");
        let b = CpuTimes::parse(AFTER).expect("after");
        assert_eq!(
            a,
            CpuTimes {
                user_ticks: 419336,
                system_ticks: 28718 + 444,
                idle_ticks: 137364,
                iowait_ticks: 1277,
                steal_ticks: 2638,
                cpus: 2
            }
        );
        let s = b.since(&a, 2.0, 100.0);
        // counted: busy 60 + 10 + 30 = 100, idle 200 + 50 = 250, steal 20; not idle 150,
        // busy 130 (steal outside idle) to 150 (inside)
        assert_eq!((s.ticks, s.cpus), (400, 2));
        assert!((s.busy_pct - 100.0 * 130.0 / 400.0).abs() < 1e-12, "{s:?}");
        assert!((s.busy_counted_pct - 25.0).abs() < 1e-12);
        assert!((s.idle_pct - 100.0 * 250.0 / 400.0).abs() < 1e-12);
        assert!((s.steal_pct - 5.0).abs() < 1e-12);
        assert!((s.not_idle_pct - 100.0 * 150.0 / 400.0).abs() < 1e-12);
        assert!((s.steal_of_wanted_pct - 100.0 * 20.0 / 150.0).abs() < 1e-12);
        assert!((s.steal_of_wanted_min_pct - 100.0 * 20.0 / 170.0).abs() < 1e-12);
        assert!((s.busy_pct + s.idle_pct + s.steal_pct - 100.0).abs() < 1e-9);
        let line = s.line();
        assert!(line.contains("steal 5.00 %, busy 32.5-37.5 %"), "{line}");
        assert!(line.contains("is 11.8-13.3 % of the time"), "{line}");
        assert!(
            line.contains("the sampled counters say busy 25.0 %"),
            "{line}"
        );
    }

    #[test]
    fn idle_and_steal_beyond_the_wall_time_set_the_window() {
        let a = CpuTimes::parse(BEFORE).expect("before");
        let b = CpuTimes::parse(AFTER).expect("after");
        // a window timed short: its 270 idle and steal ticks are the window, busy none
        let s = b.since(&a, 1.0, 100.0);
        assert_eq!(s.ticks, 270);
        assert_eq!(s.busy_pct, 0.0);
        assert!((s.busy_counted_pct - 100.0 * 100.0 / 270.0).abs() < 1e-12);
        // counters that say more busy time than the wall time holds do not stretch it
        let busier = CpuTimes {
            user_ticks: b.user_ticks + 1000,
            ..b
        };
        let s = busier.since(&a, 2.0, 100.0);
        assert_eq!(s.ticks, 400);
        assert!((s.busy_pct - 100.0 * 130.0 / 400.0).abs() < 1e-12, "{s:?}");
        assert!((s.busy_counted_pct - 100.0 * 1100.0 / 400.0).abs() < 1e-12);
    }

    #[test]
    fn an_empty_window_and_iowait_that_went_back() {
        let a = CpuTimes::parse(AFTER).expect("after");
        let s = a.since(&a, 0.0, 100.0);
        assert_eq!(
            (s.ticks, s.steal_pct, s.busy_pct, s.steal_of_wanted_pct),
            (0, 0.0, 0.0, 0.0)
        );
        // I/O wait 10 lower, idle 30 higher: 20 idle ticks, not 30
        let later = CpuTimes {
            idle_ticks: a.idle_ticks + 30,
            iowait_ticks: a.iowait_ticks - 10,
            ..a
        };
        let s = later.since(&a, 0.1, 100.0);
        assert_eq!(s.ticks, 20);
        assert!((s.idle_pct - 100.0).abs() < 1e-12, "{s:?}");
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
        let lines = "cpu  1 2 3 4 5 6 7 8\ncpu0 1\ncpu12 1\ncpux 1\ncpu 1\ncpufreq 2\n";
        assert_eq!(
            CpuTimes::parse(lines).map(|c| c.cpus),
            Ok(2),
            "cpu0 and cpu12"
        );
        let e = CpuTimes::parse("cpu  1 x 3 4 5 6 7 8\n").expect_err("not a number");
        assert!(e.to_string().contains("field 2 (nice)"), "{e}");
    }

    #[test]
    fn this_machine_has_the_counters() {
        let a = CpuTimes::read().expect("/proc/stat");
        assert!(a.idle_ticks > 0, "no idle time since boot: {a:?}");
        let cpus = std::thread::available_parallelism().map_or(0, |n| n.get()) as u32;
        assert!(a.cpus >= cpus && cpus > 0, "{a:?}, {cpus} CPUs available");
        assert_eq!(clock_ticks_per_s(), 100.0, "USER_HZ");
    }
}
