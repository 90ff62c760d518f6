//! The fixed-size record of one tick, pushed by the real-time thread for the recorder and the
//! non-real-time reports.

use crate::model::PlantInputs;
use crate::wire::v1::{Command, Feedback};

/// Why cycles were missed before a tick.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    bincode::Encode,
    bincode::Decode,
)]
#[repr(u8)]
pub enum MissCause {
    /// No cycle missed.
    #[default]
    None = 0,
    /// The OS's: the previous tick's work ended before this deadline and the wake-up came
    /// late, or the work ran into the deadline only because the CPU was taken away from it
    /// (no voluntary context switch inside it, less than a period of thread CPU time).
    LateWakeup = 1,
    /// Ours: the previous tick's work ran into this deadline and blocked inside (a voluntary
    /// context switch: a futex, a page fault, an iceoryx2 retry), or took a period or more
    /// in thread CPU time and in wall time (our code, or iceoryx2's on our thread;
    /// `receive_ns`/`step_ns`/`publish_ns` of that tick say which phase).
    ComputeOverrun = 2,
}

/// What arrived on the command service in a tick.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    bincode::Encode,
    bincode::Decode,
)]
#[repr(u8)]
pub enum RxKind {
    /// Nothing new.
    #[default]
    None = 0,
    /// A valid command, applied.
    Applied = 1,
    /// A command that was rejected.
    Rejected = 2,
}

/// One tick, as the real-time thread saw it.
#[derive(Debug, Clone, Copy, PartialEq, Default, bincode::Encode, bincode::Decode)]
pub struct TickRecord {
    /// The deadline this tick was scheduled for, CLOCK_MONOTONIC ns.
    pub deadline_ns: u64,
    /// When the thread woke up, ns.
    pub wake_ns: u64,
    /// When the tick's work ended (after publishing), ns.
    pub end_ns: u64,
    /// Receive phase, ns.
    pub receive_ns: u32,
    /// Step phase, ns.
    pub step_ns: u32,
    /// Publish phase, ns.
    pub publish_ns: u32,
    /// Cycles missed just before this tick.
    pub missed_before: u32,
    /// Why they were missed (and why the previous tick's feedback was late, if it was: a late
    /// response is a missed cycle too, judged at this wake-up).
    pub miss_cause: MissCause,
    /// What arrived on the command service.
    pub rx: RxKind,
    /// Whether this step's feedback was published (catch-up steps are not).
    pub published: bool,
    /// Samples drained from the command service this tick.
    pub commands_drained: u32,
    /// The newest command as received (all zero when none arrived).
    pub command_rx: Command,
    /// The inputs the plant was stepped with (after validation and the watchdog).
    pub applied: PlantInputs,
    /// The feedback of this tick (as published).
    pub feedback: Feedback,
    /// Thread CPU time of the tick's work (receive to publish), ns: what the loop used to
    /// tell its own overruns from the OS's.
    pub cpu_ns: u32,
    /// A new fault injector was swapped in at the start of this tick (the recorder writes the
    /// schedule just before this frame).
    pub fault_swap: bool,
}

/// One tick of the whole plant as the real-time thread saw it (ABI 2): the timing and the
/// headers; each actuator's part follows as an [`ActuatorTick`], in the plant's order.
#[derive(Debug, Clone, Copy, PartialEq, Default, bincode::Encode, bincode::Decode)]
pub struct PlantTick {
    /// The deadline this tick was scheduled for, CLOCK_MONOTONIC ns.
    pub deadline_ns: u64,
    /// When the thread woke up, ns.
    pub wake_ns: u64,
    /// When the tick's work ended (after publishing), ns.
    pub end_ns: u64,
    /// Receive phase, ns.
    pub receive_ns: u32,
    /// Step phase, ns.
    pub step_ns: u32,
    /// Publish phase, ns.
    pub publish_ns: u32,
    /// Cycles missed just before this tick.
    pub missed_before: u32,
    /// Why they were missed.
    pub miss_cause: MissCause,
    /// What arrived on the command service: `Applied` when a sample arrived and every entry
    /// in it was applied, `Rejected` when the sample or any entry was rejected.
    pub rx: RxKind,
    /// Whether this step's feedback was published (catch-up steps are not).
    pub published: bool,
    /// Samples drained from the command service this tick.
    pub commands_drained: u32,
    /// Thread CPU time of the tick's work (receive to publish), ns.
    pub cpu_ns: u32,
    /// A new fault injector was swapped in at the start of this tick.
    pub fault_swap: bool,
    /// The header of the newest command sample as received (zero when none arrived).
    pub command: crate::wire::frame::CommandHeader,
    /// The feedback header of this tick (as published).
    pub feedback: crate::wire::frame::FeedbackHeader,
}

/// One actuator's part of a [`PlantTick`].
#[derive(Debug, Clone, Copy, PartialEq, Default, bincode::Encode, bincode::Decode)]
pub struct ActuatorTick {
    /// What happened to this actuator's command entry this tick.
    pub rx: RxKind,
    /// The entry as received (zero when none arrived for this actuator).
    pub command: crate::wire::frame::CommandEntry,
    /// The inputs this actuator was stepped with (after validation and the watchdog).
    pub applied: PlantInputs,
    /// This actuator's feedback entry (as published).
    pub feedback: crate::wire::frame::FeedbackEntry,
}
