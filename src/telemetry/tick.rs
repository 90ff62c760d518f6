//! The fixed-size record of one tick, pushed by the real-time thread for the recorder and the
//! non-real-time reports: a [`PlantTick`] and one [`ActuatorTick`] per actuator.

use crate::model::PlantInputs;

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

/// The format-1 (ABI 1) record of one tick, kept to read format-1 recordings: it lives with
/// the format-1 reader in [`crate::record::v1`].
pub use crate::record::v1::TickRecord;

/// One tick of the whole plant as the real-time thread saw it (ABI 3): the timing and the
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
    /// Thread CPU time of the tick's work (receive to publish), ns: the thread CPU clock is
    /// read once per tick after the work, so this runs from the previous tick's reading and
    /// includes the sleep before the work (a few microseconds).
    pub cpu_ns: u32,
    /// A new fault injector was swapped in at the start of this tick.
    pub fault_swap: bool,
    /// The header of the newest command sample as received (zero when none arrived).
    pub command: crate::wire::frame::CommandHeader,
    /// The feedback header of this tick (as published).
    pub feedback: crate::wire::frame::FeedbackHeader,
}

/// The inputs every valve kind has, as recorded per actuator and tick: the recorded subset of
/// [`PlantInputs`] (its bincode encoding is that of the recording formats 1 and 2; the
/// kind-specific inputs, on/off bits, PWM and lever input, are in the recorded command entry).
#[derive(Debug, Clone, Copy, PartialEq, Default, bincode::Encode, bincode::Decode)]
pub struct AppliedInputs {
    /// Current applied, mA.
    pub current_ma: f64,
    /// Load applied, N.
    pub load_n: f64,
    /// Supply pressure applied, Pa absolute.
    pub supply_pa: f64,
    /// Return pressure applied, Pa absolute.
    pub return_pa: f64,
}

impl From<&PlantInputs> for AppliedInputs {
    fn from(i: &PlantInputs) -> Self {
        AppliedInputs {
            current_ma: i.current_ma,
            load_n: i.load_n,
            supply_pa: i.supply_pa,
            return_pa: i.return_pa,
        }
    }
}

impl AppliedInputs {
    /// As plant inputs, the kind-specific fields at their defaults.
    pub fn to_inputs(&self) -> PlantInputs {
        PlantInputs {
            current_ma: self.current_ma,
            load_n: self.load_n,
            supply_pa: self.supply_pa,
            return_pa: self.return_pa,
            ..PlantInputs::default()
        }
    }
}

/// One actuator's part of a [`PlantTick`].
#[derive(Debug, Clone, Copy, PartialEq, Default, bincode::Encode, bincode::Decode)]
pub struct ActuatorTick {
    /// What happened to this actuator's command entry this tick.
    pub rx: RxKind,
    /// The entry as received (zero when none arrived for this actuator).
    pub command: crate::wire::frame::CommandEntry,
    /// The inputs this actuator was stepped with (after validation and the watchdog).
    pub applied: AppliedInputs,
    /// This actuator's feedback entry (as published).
    pub feedback: crate::wire::frame::FeedbackEntry,
}
