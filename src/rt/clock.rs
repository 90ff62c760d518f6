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

/// The two things the loop's wait needs from a clock: reading CLOCK_MONOTONIC and an absolute
/// sleep. [`Monotonic`] is the real one; a test drives [`wait_for_deadline`] with its own.
pub trait WaitClock {
    /// The time now, ns.
    fn now_ns(&mut self) -> u64;
    /// Sleeps until the time reaches `t_ns` (at once if it has); never returns early.
    fn sleep_until_ns(&mut self, t_ns: u64);
}

/// CLOCK_MONOTONIC: [`monotonic_ns`] (vDSO, no system call) and [`sleep_until_ns`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Monotonic;

impl WaitClock for Monotonic {
    #[inline]
    fn now_ns(&mut self) -> u64 {
        monotonic_ns()
    }
    #[inline]
    fn sleep_until_ns(&mut self, t_ns: u64) {
        sleep_until_ns(t_ns)
    }
}

/// Waits for `deadline_ns` and returns the wake-up time (the first clock reading at or after
/// the deadline, never one before it) with what `between` returned.
///
/// `spin_ns` = 0 is one sleep to the deadline, then one clock reading, then `between`.
/// With `spin_ns` > 0 the thread sleeps until `deadline_ns - spin_ns` (not at all when that
/// has passed), runs `between`, then spins on the clock (vDSO reads, no system call) until the
/// deadline, so the thread is already running at the deadline: the timer interrupt, the
/// wake-up and the switch-in (the wake-up lateness) happen inside the margin, and the CPU
/// cannot go idle just before the tick. `between` runs once in either case, after the sleep
/// and before the wake-up reading returns: what must sit between the sleep's context switch
/// and the work (the loop's `getrusage`) goes there, and with a spin it costs the tick
/// nothing when it fits in the spin.
#[inline]
pub fn wait_for_deadline<C: WaitClock, R>(
    clock: &mut C,
    deadline_ns: u64,
    spin_ns: u64,
    between: impl FnOnce() -> R,
) -> (u64, R) {
    if spin_ns == 0 {
        clock.sleep_until_ns(deadline_ns);
        let wake = clock.now_ns();
        return (wake, between());
    }
    let sleep_to = deadline_ns.saturating_sub(spin_ns);
    if clock.now_ns() < sleep_to {
        clock.sleep_until_ns(sleep_to);
    }
    let r = between();
    loop {
        let now = clock.now_ns();
        if now >= deadline_ns {
            return (now, r);
        }
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;
    use std::rc::Rc;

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

    /// A clock that advances `read_ns` per reading and sleeps to its target plus `oversleep_ns`,
    /// keeping a log of what was asked of it. `now` is shared so that a test's `between` can
    /// see when it ran.
    struct FakeClock {
        now: Rc<Cell<u64>>,
        read_ns: u64,
        oversleep_ns: u64,
        reads: u64,
        sleeps: Vec<u64>,
    }

    impl FakeClock {
        fn at(now: u64, read_ns: u64, oversleep_ns: u64) -> Self {
            FakeClock {
                now: Rc::new(Cell::new(now)),
                read_ns,
                oversleep_ns,
                reads: 0,
                sleeps: Vec::new(),
            }
        }
    }

    impl WaitClock for FakeClock {
        fn now_ns(&mut self) -> u64 {
            self.reads += 1;
            self.now.set(self.now.get() + self.read_ns);
            self.now.get()
        }
        fn sleep_until_ns(&mut self, t_ns: u64) {
            self.sleeps.push(t_ns);
            if t_ns > self.now.get() {
                self.now.set(t_ns + self.oversleep_ns);
            }
        }
    }

    #[test]
    fn no_spin_is_one_sleep_to_the_deadline() {
        let d = 1_000_000;
        for start in [0, d - 1_000, d, d + 500_000] {
            let mut c = FakeClock::at(start, 30, 7_000);
            let now = Rc::clone(&c.now);
            let (wake, between_at) = wait_for_deadline(&mut c, d, 0, || now.get());
            assert_eq!(c.sleeps, vec![d], "start {start}: today's one sleep");
            assert_eq!(c.reads, 1, "start {start}: one reading, after the sleep");
            assert_eq!(
                between_at, wake,
                "start {start}: between runs after that reading"
            );
            if start < d {
                assert_eq!(wake, d + 7_000 + 30, "the sleep's lateness is seen");
            } else {
                assert_eq!(wake, start + 30, "a deadline passed: at once");
            }
        }
    }

    #[test]
    fn a_spin_sleeps_to_its_margin_and_never_returns_before_the_deadline() {
        let d = 10_000_000;
        for spin in [1, 50_000, 100_000, 200_000, 500_000] {
            let starts = [
                0,
                d - 2 * spin,
                d - spin - 31,
                d - spin,
                d - spin / 2,
                d - 1,
                d,
                d + 3,
            ];
            for start in starts {
                for oversleep in [0, 1_000, spin / 2, spin, 3 * spin] {
                    for read in [1, 30, 700] {
                        let case =
                            format!("spin {spin} start {start} over {oversleep} read {read}");
                        let mut c = FakeClock::at(start, read, oversleep);
                        let now = Rc::clone(&c.now);
                        let (wake, between_at) = wait_for_deadline(&mut c, d, spin, || now.get());
                        // one sleep to the margin when the margin was ahead, none otherwise
                        let ahead = start + read < d - spin;
                        let expect: &[u64] = if ahead { &[d - spin] } else { &[] };
                        assert_eq!(c.sleeps, expect, "{case}");
                        let after_sleep = if ahead {
                            d - spin + oversleep
                        } else {
                            start + read
                        };
                        assert_eq!(
                            between_at, after_sleep,
                            "{case}: between right after the sleep"
                        );
                        assert!(wake >= d, "{case}: woke at {wake}, before the deadline");
                        // the first reading at or after the deadline: the one before it was
                        // earlier than the deadline, or there was none in the spin
                        assert!(
                            wake - read < d || wake == after_sleep + read,
                            "{case}: spun past the deadline to {wake}"
                        );
                    }
                }
            }
        }
    }
}
