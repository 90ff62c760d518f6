//! Real-time set-up of the loop thread: SCHED_FIFO, CPU affinity, mlockall, a pre-faulted
//! stack and /dev/cpu_dma_latency. Each step that is not permitted is reported with what failed
//! and how to grant it; `strict` turns that into an error.

use std::fs::File;
use std::io::Write;

use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ScheduleParams,
    ThreadPriority, ThreadSchedulePolicy,
};

use crate::config::RtSettings;

/// What the set-up achieved (and what it could not).
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct SetupReport {
    /// SCHED_FIFO at the configured priority is in force.
    pub sched_fifo: bool,
    /// The thread is pinned as configured (or no pinning was asked for).
    pub affinity: bool,
    /// mlockall succeeded (or was not asked for).
    pub memory_locked: bool,
    /// /dev/cpu_dma_latency is held at 0 (or was not asked for).
    pub dma_latency: bool,
    /// Every asynchronous signal is blocked on the thread ([`block_signals`]).
    pub signals_blocked: bool,
    /// One line per step that failed: what, why, and how to grant it.
    pub warnings: Vec<String>,
}

/// Errors of a strict set-up.
#[derive(Debug, thiserror::Error)]
#[error("real-time set-up failed (rt.strict = true): {0}")]
pub struct SetupError(pub String);

/// Holds /dev/cpu_dma_latency open at 0 for as long as it lives.
#[derive(Debug)]
pub struct DmaLatencyGuard {
    _file: File,
}

/// Opens /dev/cpu_dma_latency and writes a 0 latency request (held until the guard drops).
pub fn hold_cpu_dma_latency() -> Result<DmaLatencyGuard, String> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| format!("/dev/cpu_dma_latency: {e} (needs root or write access to the device; set rt.cpu_dma_latency = false to skip)"))?;
    f.write_all(&0i32.to_ne_bytes())
        .map_err(|e| format!("/dev/cpu_dma_latency: write: {e}"))?;
    Ok(DmaLatencyGuard { _file: f })
}

/// Locks all current and future memory of the process (call before the loop starts).
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: mlockall has no memory-safety preconditions.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        let e = std::io::Error::last_os_error();
        Err(format!(
            "mlockall: {e} (raise RLIMIT_MEMLOCK: `ulimit -l unlimited`, LimitMEMLOCK=infinity in the systemd unit, or CAP_IPC_LOCK)"
        ))
    }
}

/// Touches `bytes` of stack below the current frame so that later use never page-faults.
#[inline(never)]
pub fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    fn touch(remaining: usize) {
        let mut buf = [0u8; CHUNK];
        // volatile write so the compiler keeps the page touch
        // SAFETY: writes inside a live local array.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr(), 1) };
        std::hint::black_box(&mut buf);
        if remaining > CHUNK {
            touch(remaining - CHUNK);
        }
    }
    if bytes > 0 {
        touch(bytes);
    }
}

/// Signals that stay unblocked on the real-time thread: the synchronous fault signals, which
/// the kernel raises on the faulting thread itself. Blocking them would not keep them away
/// (Linux kills the process when one arrives blocked) but would lose Rust's stack-overflow
/// message, which runs from the SIGSEGV handler.
pub const SYNCHRONOUS_SIGNALS: [libc::c_int; 5] = [
    libc::SIGSEGV,
    libc::SIGBUS,
    libc::SIGFPE,
    libc::SIGILL,
    libc::SIGTRAP,
];

/// Blocks every asynchronous signal on the calling thread (all but [`SYNCHRONOUS_SIGNALS`]),
/// so that SIGTERM, SIGINT, SIGCHLD, SIGPIPE, the real-time signals and the rest are delivered
/// to another thread of the process: a handler never runs on the loop's thread and never
/// interrupts its sleep. Threads it spawns afterwards inherit the mask.
pub fn block_signals() -> Result<(), String> {
    // SAFETY: sigset_t is plain data initialised by sigfillset before use; pthread_sigmask
    // only reads it, and a null old-set pointer is allowed.
    let rc = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigfillset(&mut set);
        for sig in SYNCHRONOUS_SIGNALS {
            libc::sigdelset(&mut set, sig);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut())
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "blocking signals on the real-time thread: {}",
            std::io::Error::from_raw_os_error(rc)
        ))
    }
}

/// Applies the settings to the calling thread. Returns what worked; with `strict`, the first
/// failure is an error instead of a warning.
///
/// First of all it blocks every asynchronous signal on the thread ([`block_signals`]).
pub fn apply_to_current_thread(s: &RtSettings) -> Result<SetupReport, SetupError> {
    let mut rep = SetupReport::default();
    let fail = |rep: &mut SetupReport, msg: String| -> Result<(), SetupError> {
        if s.strict {
            Err(SetupError(msg))
        } else {
            rep.warnings.push(msg);
            Ok(())
        }
    };

    match block_signals() {
        Ok(()) => rep.signals_blocked = true,
        Err(m) => fail(&mut rep, m)?,
    }

    let prio = ThreadPriority::from_posix(ScheduleParams {
        sched_priority: s.priority as libc::c_int,
    });
    match set_thread_priority_and_policy(
        thread_native_id(),
        prio,
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        Ok(()) => rep.sched_fifo = true,
        Err(e) => fail(
            &mut rep,
            format!(
                "SCHED_FIFO priority {}: {e:?} (grant CAP_SYS_NICE, or RLIMIT_RTPRIO >= {}: `ulimit -r {}`, LimitRTPRIO={} in the systemd unit)",
                s.priority, s.priority, s.priority, s.priority
            ),
        )?,
    }

    if s.cpu_affinity.is_empty() {
        rep.affinity = true;
    } else {
        // SAFETY: cpu_set_t is plain data; CPU_SET indexes inside it for cpu < CPU_SETSIZE.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in &s.cpu_affinity {
                if c < libc::CPU_SETSIZE as usize {
                    libc::CPU_SET(c, &mut set);
                }
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            rep.affinity = true;
        } else {
            let e = std::io::Error::last_os_error();
            fail(
                &mut rep,
                format!(
                    "CPU affinity {:?}: {e} (are those CPUs online and in the cgroup's cpuset?)",
                    s.cpu_affinity
                ),
            )?;
        }
    }

    if s.lock_memory {
        match lock_memory() {
            Ok(()) => rep.memory_locked = true,
            Err(m) => fail(&mut rep, m)?,
        }
    } else {
        rep.memory_locked = true;
    }
    prefault_stack(s.prefault_stack_bytes);
    Ok(rep)
}

/// Keeps the calling (non-real-time) thread below the loop: when it runs SCHED_FIFO or
/// SCHED_RR at `rt_priority` or above (a unit's `CPUSchedulingPolicy=fifo`, `chrt -f`), it is
/// switched to SCHED_OTHER, so the tokio side (signals, telemetry drain, reports) and every
/// thread it starts later never compete with the loop thread at the loop's own priority.
/// Call on the main thread before any other thread is started. Returns what it did (`Ok(None)`:
/// nothing to do), or a message when the switch was refused.
pub fn keep_non_rt_thread_below(rt_priority: u8) -> Result<Option<String>, String> {
    // SAFETY: sched_getscheduler/sched_getparam on the calling thread (pid 0), with a valid
    // out-pointer.
    let (policy, prio) = unsafe {
        let policy = libc::sched_getscheduler(0);
        let mut p: libc::sched_param = std::mem::zeroed();
        let rc = libc::sched_getparam(0, &mut p);
        (policy, if rc == 0 { p.sched_priority } else { 0 })
    };
    let realtime = policy == libc::SCHED_FIFO || policy == libc::SCHED_RR;
    if !realtime || prio < rt_priority as libc::c_int {
        return Ok(None);
    }
    let name = if policy == libc::SCHED_FIFO {
        "SCHED_FIFO"
    } else {
        "SCHED_RR"
    };
    // SAFETY: sched_setscheduler on the calling thread with a valid parameter (priority 0, as
    // SCHED_OTHER requires).
    let rc = unsafe {
        let p = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &p)
    };
    if rc == 0 {
        Ok(Some(format!(
            "the non-real-time thread was started at {name} {prio} (the loop's priority is {rt_priority}): switched to SCHED_OTHER; only the loop thread runs real-time"
        )))
    } else {
        Err(format!(
            "the non-real-time thread runs at {name} {prio}, not below the loop's {rt_priority}, and could not be switched to SCHED_OTHER: {}",
            std::io::Error::last_os_error()
        ))
    }
}
