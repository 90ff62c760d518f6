//! The frozen IPC ABI: `#[repr(C)]` payloads exchanged over iceoryx2 shared memory.
//!
//! Rules: fixed-width fields only, natural alignment with no implicit padding (every struct is
//! a multiple of 8 bytes and every field sits at a multiple of its size), explicit iceoryx2
//! type names that carry the layout version, and a `version` field first. The same layouts are
//! mirrored in `tools/ehas_hil_abi.h` (C) and `tools/ehas_hil_abi.py` (Python ctypes); a test
//! checks the mirrors against these definitions. Time stamps are CLOCK_MONOTONIC nanoseconds
//! on the plant's machine.
//!
//! Changing a layout means a new version number and a new type name for that payload and every
//! payload that contains it: old clients then fail to open the service (iceoryx2 compares the
//! type name, size and alignment) instead of reading garbage. A payload keeps the `_v<N>` of
//! the version its layout last changed in (ABI 3 changed the entries and frames only), while
//! its `version` field carries [`ABI_VERSION`].

pub mod frame;
pub mod layout;
pub mod v1;
pub mod v2;

use iceoryx2::prelude::*;

pub use frame::{
    ActuatorDescription, CommandEntry, CommandFrame, CommandHeader, FeedbackEntry, FeedbackFrame,
    FeedbackHeader, PlantDescription, ShadowEntry, ShadowFrame, ACTUATOR_NAME_BYTES,
    CMD_KNOWN_FLAGS, CMD_PWM, CMD_RETURN_OVERRIDE, CMD_SUPPLY_OVERRIDE, CMD_VALVE_BITS,
    HYDRAULICS_ALGEBRAIC, HYDRAULICS_STIFF, MAX_ACTUATORS, MECHANICS_RIGID_PISTON, MODE_REFERENCE,
    MODE_SHADOW, MODE_SIMPLIFIED, PWM_FLOAT, VALVE_PROPORTIONAL,
};
pub use layout::{layouts, FieldLayout};

/// Layout version of every payload on the wire (ABI 3: one command and one feedback sample
/// per tick for the whole plant, [`frame`]; ABI 3 grew the command entry by the lever input
/// and the PWM phase and the feedback entry by the valve openings and the rod position). A
/// command sample of another version is rejected whole. ABI 2's entries are in [`v2`], for
/// recordings of format 2; ABI 1's one-actuator payloads in [`v1`], for those of format 1.
pub const ABI_VERSION: u32 = 3;

/// Feedback status: no valid command for longer than the watchdog timeout (or none yet).
pub const FB_STALE_COMMAND: u32 = 1 << 0;
/// Feedback status: the piston is at the retracted stop.
pub const FB_AT_RETRACT_STOP: u32 = 1 << 1;
/// Feedback status: the piston is at the extended stop.
pub const FB_AT_EXTEND_STOP: u32 = 1 << 2;
/// Feedback status: at least one injected fault is active (see `fault_mask`).
pub const FB_FAULT_ACTIVE: u32 = 1 << 3;
/// Feedback status: this tick follows one or more missed deadlines.
pub const FB_OVERRUN: u32 = 1 << 4;
/// Feedback status: a command received this tick was rejected (not applied).
pub const FB_COMMAND_REJECTED: u32 = 1 << 5;
/// Feedback status: no command has been received yet since the plant started.
pub const FB_NO_COMMAND_YET: u32 = 1 << 6;
/// Feedback status: this feedback is played back from a recording, not live.
pub const FB_PLAYBACK: u32 = 1 << 7;
/// Feedback status (latched): a model went non-finite or left its physical bounds; the state
/// published is the last valid one (see `rt.on_model_invalid`).
pub const FB_MODEL_INVALID: u32 = 1 << 8;
/// Feedback status: a chamber pressure is held at the pressure floor (cavitation: an aiding
/// load beyond what the fluid can hold), in either model.
pub const FB_CAVITATION: u32 = 1 << 9;

/// Every feedback status flag by name, for the ABI mirrors' check.
pub const FEEDBACK_FLAGS: &[(&str, u32)] = &[
    ("FB_STALE_COMMAND", FB_STALE_COMMAND),
    ("FB_AT_RETRACT_STOP", FB_AT_RETRACT_STOP),
    ("FB_AT_EXTEND_STOP", FB_AT_EXTEND_STOP),
    ("FB_FAULT_ACTIVE", FB_FAULT_ACTIVE),
    ("FB_OVERRUN", FB_OVERRUN),
    ("FB_COMMAND_REJECTED", FB_COMMAND_REJECTED),
    ("FB_NO_COMMAND_YET", FB_NO_COMMAND_YET),
    ("FB_PLAYBACK", FB_PLAYBACK),
    ("FB_MODEL_INVALID", FB_MODEL_INVALID),
    ("FB_CAVITATION", FB_CAVITATION),
];

/// Plant status, published about once a second by the non-real-time side (service
/// `<prefix>/status`). 136 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | [`ABI_VERSION`] |
/// | 4 | u32 | state | - | 1 running, 2 stopping |
/// | 8 | u64 | ticks | - | ticks executed |
/// | 16 | u64 | misses_late_wakeup | - | missed cycles caused by late wake-ups (the OS) |
/// | 24 | u64 | misses_compute_overrun | - | missed cycles caused by compute overruns (ours) |
/// | 32 | u64 | commands_received | - | valid commands applied |
/// | 40 | u64 | commands_rejected | - | commands rejected |
/// | 48 | u64 | watchdog_trips | - | transitions into the stale state |
/// | 56 | u64 | wakeup_p99_ns | ns | wake-up lateness p99 since start |
/// | 64 | u64 | wakeup_max_ns | ns | wake-up lateness max since start |
/// | 72 | u64 | compute_p99_ns | ns | compute time p99 since start |
/// | 80 | u64 | compute_max_ns | ns | compute time max since start |
/// | 88 | u64 | records_dropped | - | telemetry records dropped (ring full) |
/// | 96 | u64 | fault_changes_applied | - | fault schedule changes applied while running |
/// | 104 | u64 | fault_changes_rejected | - | fault schedule changes rejected (invalid) |
/// | 112 | u64 | misses_late_response | - | of the missed cycles, feedback published after the next deadline |
/// | 120 | u64 | response_p99_ns | ns | response time (feedback out - tick deadline) p99 since start |
/// | 128 | u64 | response_max_ns | ns | response time max since start |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::Status_v2")]
pub struct Status {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// 1 running, 2 stopping.
    pub state: u32,
    /// Ticks executed.
    pub ticks: u64,
    /// Missed cycles from late wake-ups.
    pub misses_late_wakeup: u64,
    /// Missed cycles from compute overruns.
    pub misses_compute_overrun: u64,
    /// Valid commands applied.
    pub commands_received: u64,
    /// Commands rejected.
    pub commands_rejected: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Wake-up lateness p99, ns.
    pub wakeup_p99_ns: u64,
    /// Wake-up lateness max, ns.
    pub wakeup_max_ns: u64,
    /// Compute time p99, ns.
    pub compute_p99_ns: u64,
    /// Compute time max, ns.
    pub compute_max_ns: u64,
    /// Telemetry records dropped.
    pub records_dropped: u64,
    /// Fault schedule changes applied while running.
    pub fault_changes_applied: u64,
    /// Fault schedule changes rejected.
    pub fault_changes_rejected: u64,
    /// Of the missed cycles, those where the feedback went out after the next deadline.
    pub misses_late_response: u64,
    /// Response time (feedback published minus the tick's deadline) p99, ns.
    pub response_p99_ns: u64,
    /// Response time max, ns.
    pub response_max_ns: u64,
}

/// A client's acknowledgement of a feedback sample (service `<prefix>/ack`), used by
/// `replay --playback --lockstep`: the player publishes the next recorded sample only after the
/// client under test acknowledged the previous one. A live plant ignores it. 16 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | [`ABI_VERSION`] |
/// | 4 | u32 | reserved | - | 0 |
/// | 8 | u64 | tick | - | the `FeedbackHeader.tick` processed |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::Ack_v2")]
pub struct Ack {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// The feedback tick processed.
    pub tick: u64,
}

/// Largest fault schedule text a [`FaultControl`] carries, bytes.
pub const FAULT_CONTROL_TEXT_BYTES: usize = 8192;

/// Fault-control operation: replace the schedule with `text`.
pub const FAULT_OP_REPLACE: u32 = 1;
/// Fault-control operation: clear every fault.
pub const FAULT_OP_CLEAR: u32 = 2;

/// A request to change the fault schedule of a running plant (service
/// `<prefix>/fault-control`, non-real-time side). The text is a fault schedule TOML (the
/// format of `hil-config/faults/`), UTF-8, `text_len` bytes; its times count from the plant's
/// start, and events already due start at the next tick boundary. 8208 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | [`ABI_VERSION`] |
/// | 4 | u32 | op | - | [`FAULT_OP_REPLACE`] or [`FAULT_OP_CLEAR`] |
/// | 8 | u32 | text_len | bytes | length of the schedule text |
/// | 12 | u32 | request_id | - | echoed in the [`FaultAck`] (0: the client wants no ack) |
/// | 16 | `u8[8192]` | text | - | fault schedule TOML |
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::FaultControl_v2")]
pub struct FaultControl {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// [`FAULT_OP_REPLACE`] or [`FAULT_OP_CLEAR`].
    pub op: u32,
    /// Bytes of `text` used.
    pub text_len: u32,
    /// Chosen by the client, echoed in the plant's [`FaultAck`] (was `reserved`, always 0:
    /// same offset and size).
    pub request_id: u32,
    /// Fault schedule TOML, UTF-8.
    pub text: [u8; FAULT_CONTROL_TEXT_BYTES],
}

impl FaultControl {
    /// A request with `op` and `text` (`None` when the text is longer than the payload holds).
    pub fn new(op: u32, text: &str) -> Option<FaultControl> {
        let bytes = text.as_bytes();
        if bytes.len() > FAULT_CONTROL_TEXT_BYTES {
            return None;
        }
        let mut c = FaultControl {
            version: ABI_VERSION,
            op,
            text_len: bytes.len() as u32,
            request_id: 0,
            text: [0; FAULT_CONTROL_TEXT_BYTES],
        };
        c.text[..bytes.len()].copy_from_slice(bytes);
        Some(c)
    }

    /// The schedule text, if it is valid UTF-8 within bounds.
    pub fn text(&self) -> Option<&str> {
        let n = self.text_len as usize;
        if n > FAULT_CONTROL_TEXT_BYTES {
            return None;
        }
        std::str::from_utf8(&self.text[..n]).ok()
    }
}

/// [`FaultAck::result`]: the schedule is in force from `tick` on.
pub const FAULT_ACK_APPLIED: u32 = 1;
/// [`FaultAck::result`]: the request was invalid (the plant logs why); nothing changed.
pub const FAULT_ACK_REJECTED: u32 = 2;
/// [`FaultAck::result`]: earlier changes are still waiting for a tick boundary; nothing
/// changed, try again.
pub const FAULT_ACK_BUSY: u32 = 3;

/// The plant's answer to a [`FaultControl`] request (service `<prefix>/fault-ack`, with the
/// event `<prefix>/fault-ack-ready` notified after each), published by its non-real-time side
/// as soon as the real-time thread has swapped the new schedule in (or the request was
/// refused). 24 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | [`ABI_VERSION`] |
/// | 4 | u32 | result | - | [`FAULT_ACK_APPLIED`], [`FAULT_ACK_REJECTED`] or [`FAULT_ACK_BUSY`] |
/// | 8 | u32 | request_id | - | the request's `request_id` |
/// | 12 | u32 | reserved | - | 0 |
/// | 16 | u64 | tick | - | applied: the first tick run with the new schedule; otherwise the ticks run so far |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::FaultAck_v2")]
pub struct FaultAck {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// `FAULT_ACK_*`.
    pub result: u32,
    /// The request's `request_id`.
    pub request_id: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Applied: the first tick run with the new schedule (`FeedbackHeader.tick` of the first
    /// feedback that shows it). Otherwise: ticks run so far.
    pub tick: u64,
}
