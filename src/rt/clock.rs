//! CLOCK_MONOTONIC time and absolute sleeps (`clock_nanosleep` with `TIMER_ABSTIME`).
//!
//! The plant owns the clock: deadlines are absolute, so a late wake-up never shifts the phase
//! of later ones (a relative sleep would drift).

#[inline]
fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; both clocks used here always exist on Linux.
    unsafe {
        libc::clock_gettime(clock, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// CLOCK_MONOTONIC now, in nanoseconds.
#[inline]
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// CPU time consumed by the calling thread (CLOCK_THREAD_CPUTIME_ID), in nanoseconds: the
/// time it actually ran, excluding preemption (on a VM, a host stall may still be booked to
/// the thread that was running). A system call, not vDSO: read it sparingly.
#[inline]
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// The calling thread's resource counters that tell blocking from preemption
/// (`getrusage(RUSAGE_THREAD)`): one system call, read once per wake-up by the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ThreadUsage {
    /// Voluntary context switches (`ru_nvcsw`): the thread blocked (a sleep, a futex, I/O).
    pub voluntary_switches: u64,
    /// Involuntary context switches (`ru_nivcsw`): the scheduler took the CPU away.
    pub involuntary_switches: u64,
    /// Minor page faults (`ru_minflt`): pages mapped in without I/O.
    pub minor_faults: u64,
    /// Major page faults (`ru_majflt`): pages read from disk.
    pub major_faults: u64,
}

impl ThreadUsage {
    /// What changed from `earlier` to `self` (saturating: counters only grow).
    #[inline]
    pub fn since(&self, earlier: &ThreadUsage) -> ThreadUsage {
        ThreadUsage {
            voluntary_switches: self
                .voluntary_switches
                .saturating_sub(earlier.voluntary_switches),
            involuntary_switches: self
                .involuntary_switches
                .saturating_sub(earlier.involuntary_switches),
            minor_faults: self.minor_faults.saturating_sub(earlier.minor_faults),
            major_faults: self.major_faults.saturating_sub(earlier.major_faults),
        }
    }
}

/// The calling thread's [`ThreadUsage`] now (all zero if the kernel refuses, which Linux
/// does not for `RUSAGE_THREAD`).
#[inline]
pub fn thread_usage() -> ThreadUsage {
    // SAFETY: an all-zero rusage is a valid value of this plain C struct.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid, writable rusage; RUSAGE_THREAD reports on the calling thread.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
    if rc != 0 {
        return ThreadUsage::default();
    }
    let n = |v: libc::c_long| v.max(0) as u64;
    ThreadUsage {
        voluntary_switches: n(ru.ru_nvcsw),
        involuntary_switches: n(ru.ru_nivcsw),
        minor_faults: n(ru.ru_minflt),
        major_faults: n(ru.ru_majflt),
    }
}

/// Sets the calling thread's timer slack (`PR_SET_TIMERSLACK`), ns (at least 1: 0 would
/// restore the default). Linux lets a SCHED_OTHER thread's timers expire up to the slack late
/// (50 us by default; SCHED_FIFO threads have none), and with a slack a sleep for a deadline
/// that passed less than the slack ago still blocks. With 1 ns a sleep blocks exactly when its
/// deadline is in the future, which is what the loop's blame rule relies on. Returns whether
/// the kernel accepted it.
pub fn set_timer_slack_ns(ns: u64) -> bool {
    let ns = ns.max(1) as libc::c_ulong;
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument and touches no memory of ours.
    unsafe {
        libc::prctl(
            libc::PR_SET_TIMERSLACK,
            ns,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        ) == 0
    }
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it has). Retries
/// when a signal interrupts the sleep, so it never returns early.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_never_returns_early() {
        let start = monotonic_ns();
        let deadline = start + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
        // a deadline in the past returns at once without error
        sleep_until_ns(start);
    }

    #[test]
    fn a_blocking_sleep_is_a_voluntary_switch() {
        assert!(set_timer_slack_ns(1));
        let before = thread_usage();
        sleep_until_ns(monotonic_ns() + 2_000_000);
        let d = thread_usage().since(&before);
        assert!(d.voluntary_switches >= 1, "{d:?}");
        // a deadline in the past does not block, even one that passed 5 us ago (with the
        // default 50 us slack of a SCHED_OTHER thread it would)
        let before = thread_usage();
        for _ in 0..100 {
            sleep_until_ns(monotonic_ns().saturating_sub(1_000_000));
            sleep_until_ns(monotonic_ns().saturating_sub(5_000));
        }
        let d = thread_usage().since(&before);
        assert!(d.voluntary_switches <= 1, "{d:?}");
    }
}
