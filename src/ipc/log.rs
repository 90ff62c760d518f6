//! iceoryx2's log messages, routed so that the real-time thread never writes them.
//!
//! iceoryx2 logs through one process-wide logger; its default writes to stderr from whichever
//! thread logs, the real-time thread included (a failed connection update inside `receive` or
//! `send` logs there). [`install`] replaces it, before iceoryx2 logs anything, with one that
//! forwards to `tracing` on every other thread (to stderr where no `tracing` subscriber is set,
//! as iceoryx2's console logger did) and, inside a [`RealTimeSection`], only counts
//! the message: no formatting, no allocation, no I/O. The count is reported at shutdown
//! ([`suppressed_on_real_time`]).

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2_log::{Log, LogLevel};

thread_local! {
    // const-initialised, no destructor: reading it never allocates or registers anything
    static ON_REAL_TIME_THREAD: Cell<bool> = const { Cell::new(false) };
}

static SUPPRESSED: AtomicU64 = AtomicU64::new(0);

struct PlantLogger;

impl Log for PlantLogger {
    fn log(
        &self,
        level: LogLevel,
        origin: std::fmt::Arguments<'_>,
        message: std::fmt::Arguments<'_>,
    ) {
        if ON_REAL_TIME_THREAD.with(Cell::get) {
            SUPPRESSED.fetch_add(1, Ordering::Relaxed);
            return;
        }
        if !tracing::dispatcher::has_been_set() {
            // a program without a tracing subscriber (a tool) still sees iceoryx2's messages,
            // as it did with iceoryx2's console logger
            eprintln!("iceoryx2 {level:?}: {origin} {message}");
            return;
        }
        match level {
            LogLevel::Trace => tracing::trace!(target: "iceoryx2", "{origin} {message}"),
            LogLevel::Debug => tracing::debug!(target: "iceoryx2", "{origin} {message}"),
            LogLevel::Info => tracing::info!(target: "iceoryx2", "{origin} {message}"),
            LogLevel::Warn => tracing::warn!(target: "iceoryx2", "{origin} {message}"),
            LogLevel::Error | LogLevel::Fatal => {
                tracing::error!(target: "iceoryx2", "{origin} {message}")
            }
        }
    }
}

static LOGGER: PlantLogger = PlantLogger;

/// Makes iceoryx2 log through the plant's logger. Call before iceoryx2 is used (every node
/// and configuration made by [`super::services::create_node`] and
/// [`super::services::iceoryx2_config`] does); later calls do nothing. Returns whether the
/// plant's logger is in force (`false`: iceoryx2 had logged, or another logger was set,
/// before the first call).
pub fn install() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| iceoryx2_log::set_logger(&LOGGER))
}

/// Messages iceoryx2 logged inside a [`RealTimeSection`] and that were therefore dropped.
pub fn suppressed_on_real_time() -> u64 {
    SUPPRESSED.load(Ordering::Relaxed)
}

/// While it lives, iceoryx2 messages logged on this thread are counted, not written. The
/// real-time loop holds one for its whole run.
#[derive(Debug)]
pub struct RealTimeSection {
    was: bool,
    // tied to the thread it marks
    _not_send: std::marker::PhantomData<*const ()>,
}

impl RealTimeSection {
    /// Marks the calling thread as real-time until the section is dropped.
    #[inline]
    pub fn enter() -> Self {
        let was = ON_REAL_TIME_THREAD.with(|f| f.replace(true));
        RealTimeSection {
            was,
            _not_send: std::marker::PhantomData,
        }
    }
}

impl Drop for RealTimeSection {
    #[inline]
    fn drop(&mut self) {
        ON_REAL_TIME_THREAD.with(|f| f.set(self.was));
    }
}
