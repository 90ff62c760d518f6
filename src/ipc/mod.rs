//! The plant's two IPC needs as small traits ([`CommandSource`], [`FeedbackSink`]), with an
//! iceoryx2 implementation for the rig and an in-memory one ([`memory`]) for tests and offline
//! runs.
//!
//! The iceoryx2 side, by job:
//! * [`services`]: the service names under the prefix, the rig's iceoryx2 configuration and
//!   node, and the port builders both sides share;
//! * [`plant`]: the plant's ports ([`plant::IoxPlant`] on the real-time thread, the status
//!   publisher, the lockstep-playback acknowledgements);
//! * [`plant_lock`]: one plant per service prefix, an flock whose file goes with the plant;
//! * [`client`]: the client library (controller connection, status watcher, newest-sample
//!   subscriber, acknowledgement publisher);
//! * [`fault_control`]: the fault-control request and its acknowledgement, both ends;
//! * [`log`]: iceoryx2's log messages, kept off the real-time thread;
//! * [`iox`]: the paths of before the split, re-exported.
//!
//! Errors on the real-time path are [`PortError`]s: `Copy` values built from iceoryx2's own
//! `Copy` error enums, so that a failing receive or publish neither allocates nor frees. The
//! errors of set-up and of the client helpers, which run off the real-time thread, may carry
//! text ([`IpcError`]).

pub mod client;
pub mod fault_control;
pub mod iox;
pub mod log;
pub mod memory;
pub mod plant;
pub mod plant_lock;
pub mod services;

use crate::wire::{CommandFrame, CommandHeader, FeedbackFrame, ShadowFrame};

/// Most publishers the command service admits (controllers, the soak driver, tests).
pub const COMMAND_MAX_PUBLISHERS: usize = 8;

/// The plant's command subscriber buffer, per publisher: 1, the latest value wins (with safe
/// overflow a publisher's new sample replaces its unread one).
pub const COMMAND_BUFFER: usize = 1;

/// Most command samples the plant takes from its subscriber in one tick: every publisher's
/// buffer, plus one more per publisher for a sample that lands while the plant drains (or is
/// left behind by a publisher that just disconnected). A controller that floods the command
/// service cannot keep the plant receiving: what is not taken this tick waits for the next.
pub const MAX_COMMANDS_PER_TICK: u32 = (COMMAND_MAX_PUBLISHERS * (COMMAND_BUFFER + 1)) as u32;

/// The port an error happened on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    /// `<prefix>/command`.
    Command,
    /// `<prefix>/feedback`.
    Feedback,
    /// `<prefix>/feedback-ready`.
    FeedbackReady,
    /// `<prefix>/shadow`.
    Shadow,
    /// `<prefix>/status`.
    Status,
    /// `<prefix>/ack`.
    Ack,
    /// `<prefix>/ack-ready`.
    AckReady,
    /// `<prefix>/fault-control`.
    FaultControl,
    /// `<prefix>/description`.
    Description,
}

impl Port {
    /// The service's name under the prefix.
    pub fn as_str(self) -> &'static str {
        match self {
            Port::Command => "command",
            Port::Feedback => "feedback",
            Port::FeedbackReady => "feedback-ready",
            Port::Shadow => "shadow",
            Port::Status => "status",
            Port::Ack => "ack",
            Port::AckReady => "ack-ready",
            Port::FaultControl => "fault-control",
            Port::Description => "description",
        }
    }
}

/// What failed on a port: iceoryx2's own error, kept as the `Copy` value it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortFailure {
    /// `Subscriber::receive`.
    Receive(iceoryx2::port::ReceiveError),
    /// `Publisher::send_copy`.
    Send(iceoryx2::port::SendError),
    /// `Notifier::notify`.
    Notify(iceoryx2::port::notifier::NotifierNotifyError),
    /// `Listener::timed_wait`.
    Wait(iceoryx2::port::listener::ListenerWaitError),
}

/// A port operation that failed. `Copy`, with no heap data: safe to create, return and drop
/// on the real-time thread. It is formatted (`Display`) only where it is reported, off that
/// thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{}: {}", port.as_str(), DisplayFailure(*failure))]
pub struct PortError {
    /// Which port.
    pub port: Port,
    /// What failed.
    pub failure: PortFailure,
}

struct DisplayFailure(PortFailure);

impl std::fmt::Display for DisplayFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            PortFailure::Receive(e) => write!(f, "receive failed ({e:?})"),
            PortFailure::Send(e) => write!(f, "send failed ({e:?})"),
            PortFailure::Notify(e) => write!(f, "notify failed ({e:?})"),
            PortFailure::Wait(e) => write!(f, "wait failed ({e:?})"),
        }
    }
}

impl PortError {
    /// A failed receive on `port`.
    pub fn receive(port: Port, e: iceoryx2::port::ReceiveError) -> Self {
        PortError {
            port,
            failure: PortFailure::Receive(e),
        }
    }
    /// A failed send on `port`.
    pub fn send(port: Port, e: iceoryx2::port::SendError) -> Self {
        PortError {
            port,
            failure: PortFailure::Send(e),
        }
    }
    /// A failed notify on `port`.
    pub fn notify(port: Port, e: iceoryx2::port::notifier::NotifierNotifyError) -> Self {
        PortError {
            port,
            failure: PortFailure::Notify(e),
        }
    }
    /// A failed wait on `port`.
    pub fn wait(port: Port, e: iceoryx2::port::listener::ListenerWaitError) -> Self {
        PortError {
            port,
            failure: PortFailure::Wait(e),
        }
    }
}

/// IPC errors, one line each.
///
/// On the real-time path only [`IpcError::Port`] is ever built (a `Copy` [`PortError`], no
/// allocation); the variants with text belong to set-up and to client helpers.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcError {
    /// Setting up a node, service or port failed.
    #[error("{what}: {detail}")]
    Setup {
        /// What was being set up.
        what: String,
        /// The underlying error.
        detail: String,
    },
    /// Another plant already serves these services.
    #[error("another plant is already serving {prefix} ({detail}); stop it, or give this one another ipc.service_prefix")]
    PlantAlreadyRunning {
        /// The service prefix.
        prefix: String,
        /// How it was detected.
        detail: String,
    },
    /// A port operation failed (the real-time path's error: no allocation).
    #[error(transparent)]
    Port(#[from] PortError),
    /// Receiving failed (client side: a timeout, a missing peer).
    #[error("receive: {0}")]
    Receive(String),
    /// Publishing failed (client side: no subscriber).
    #[error("publish: {0}")]
    Publish(String),
}

/// Whether command sample `a` supersedes sample `b`: the later send time (`send_time_ns`,
/// CLOCK_MONOTONIC, comparable across controllers on one host) wins; at the same send time
/// (a client that does not stamp its commands sends 0) the higher sequence number wins; at
/// both equal, `a`, the one received later.
#[inline]
pub fn supersedes(a: &CommandHeader, b: &CommandHeader) -> bool {
    (a.send_time_ns, a.sequence) >= (b.send_time_ns, b.sequence)
}

/// Takes up to `max` samples from `next` (which returns `Ok(None)` when nothing is left) and
/// keeps the newest by [`supersedes`], not the last one taken: the order in which a
/// subscriber visits its publishers says nothing about which command is newer. Returns the
/// newest and how many samples were taken; stops at the first error.
#[inline]
pub fn drain_newest<E>(
    max: u32,
    mut next: impl FnMut() -> Result<Option<CommandFrame>, E>,
) -> Result<(Option<CommandFrame>, u32), E> {
    let mut newest: Option<CommandFrame> = None;
    let mut n = 0;
    while n < max {
        match next()? {
            Some(c) => {
                n += 1;
                if newest
                    .as_ref()
                    .is_none_or(|b| supersedes(&c.header, &b.header))
                {
                    newest = Some(c);
                }
            }
            None => break,
        }
    }
    Ok((newest, n))
}

/// Where the plant gets its commands.
pub trait CommandSource {
    /// Takes what was received since the last call, at most a bounded number of samples per
    /// call (for iceoryx2 [`MAX_COMMANDS_PER_TICK`]), and returns the newest command by send
    /// time and sequence ([`drain_newest`]), with the number of samples taken (older ones are
    /// superseded: latest value wins). On the real-time path an error is an
    /// [`IpcError::Port`].
    fn take_newest(&mut self) -> Result<(Option<CommandFrame>, u32), IpcError>;
}

/// Where the plant sends its feedback.
pub trait FeedbackSink {
    /// Publishes one feedback sample and signals that it is ready. An error means the sample
    /// is not (or not entirely) published; on the real-time path it is an [`IpcError::Port`].
    fn publish(&mut self, feedback: &FeedbackFrame) -> Result<(), IpcError>;
    /// Publishes the shadow comparison (when any actuator runs in shadow mode).
    fn publish_shadow(&mut self, shadow: &ShadowFrame) -> Result<(), IpcError>;
    /// Readies the next [`FeedbackSink::publish`] ahead of its deadline (the loop calls it at
    /// the start of its spin, `rt.spin_before_deadline_us`): for iceoryx2 the feedback
    /// sample is loaned then, and the ports' memory is touched, so that the tick after the
    /// deadline finds them in cache. Nothing by default.
    fn prepare(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(seq: u64, sent: u64) -> CommandFrame {
        let mut f = CommandFrame::default();
        f.header.sequence = seq;
        f.header.send_time_ns = sent;
        f
    }

    #[test]
    fn the_newest_by_send_time_wins_not_the_last_received() {
        let samples = [c(7, 500), c(3, 900), c(8, 700)];
        let mut it = samples.iter().copied();
        let (newest, n) = drain_newest::<()>(10, || Ok(it.next())).unwrap();
        assert_eq!(n, 3);
        assert_eq!(
            newest,
            Some(c(3, 900)),
            "the latest send time, from another publisher"
        );
    }

    #[test]
    fn at_the_same_send_time_the_higher_sequence_wins_then_the_later_one() {
        let samples = [c(5, 0), c(9, 0), c(6, 0)];
        let mut it = samples.iter().copied();
        let (newest, _) = drain_newest::<()>(10, || Ok(it.next())).unwrap();
        assert_eq!(newest, Some(c(9, 0)));
        let mut a = c(4, 10);
        a.entries[0].current_ma = 1.0;
        let mut b = c(4, 10);
        b.entries[0].current_ma = 2.0;
        let samples = [a, b];
        let mut it = samples.iter().copied();
        let (newest, _) = drain_newest::<()>(10, || Ok(it.next())).unwrap();
        assert_eq!(
            newest.map(|x| x.entries[0].current_ma),
            Some(2.0),
            "a tie goes to the later one"
        );
    }

    #[test]
    fn a_source_that_never_runs_dry_is_drained_a_bounded_number_of_times() {
        let mut calls = 0u64;
        let (newest, n) = drain_newest::<()>(MAX_COMMANDS_PER_TICK, || {
            calls += 1;
            Ok(Some(c(calls, calls)))
        })
        .unwrap();
        assert_eq!(n, MAX_COMMANDS_PER_TICK);
        assert_eq!(calls, MAX_COMMANDS_PER_TICK as u64);
        assert_eq!(newest.map(|x| x.header.sequence), Some(calls));
    }

    #[test]
    fn port_errors_are_copy_and_say_where() {
        fn copy<T: Copy>(t: T) -> (T, T) {
            (t, t)
        }
        let e = PortError::receive(
            Port::Command,
            iceoryx2::port::ReceiveError::ExceedsMaxBorrows,
        );
        let (a, b) = copy(e);
        assert_eq!(a, b);
        assert_eq!(
            IpcError::from(a).to_string(),
            "command: receive failed (ExceedsMaxBorrows)"
        );
    }
}
