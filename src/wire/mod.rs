//! The frozen IPC ABI: `#[repr(C)]` payloads exchanged over iceoryx2 shared memory.
//!
//! Rules: fixed-width fields only, natural alignment with no implicit padding (every struct is
//! a multiple of 8 bytes and every field sits at a multiple of its size), explicit iceoryx2
//! type names that carry the layout version, and a `version` field first. The same layouts are
//! mirrored in `tools/ehas_hil_abi.h` (C) and `tools/ehas_hil_abi.py` (Python ctypes); a test
//! checks the mirrors against these definitions. Time stamps are CLOCK_MONOTONIC nanoseconds
//! on the plant's machine.
//!
//! Changing a layout means a new version number and a new type name: old clients then fail to
//! open the service (iceoryx2 compares the type name, size and alignment) instead of reading
//! garbage.

pub mod frame;
pub mod layout;

use iceoryx2::prelude::*;

/// Layout version of every payload in this module.
pub const ABI_VERSION: u32 = 1;

/// Command flag: `supply_pa` overrides the configured supply pressure.
pub const CMD_SUPPLY_OVERRIDE: u32 = 1 << 0;
/// Command flag: `return_pa` overrides the configured return pressure.
pub const CMD_RETURN_OVERRIDE: u32 = 1 << 1;
/// Every command flag this version defines (others are rejected).
pub const CMD_KNOWN_FLAGS: u32 = CMD_SUPPLY_OVERRIDE | CMD_RETURN_OVERRIDE;

/// A controller's command to the plant (service `<prefix>/command`). 56 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | must be [`ABI_VERSION`] |
/// | 4 | u32 | flags | - | [`CMD_SUPPLY_OVERRIDE`], [`CMD_RETURN_OVERRIDE`] |
/// | 8 | u64 | sequence | - | increasing per command; echoed in the feedback |
/// | 16 | u64 | send_time_ns | ns | CLOCK_MONOTONIC at send; echoed in the feedback |
/// | 24 | f64 | current_ma | mA | servovalve torque-motor current, positive extends |
/// | 32 | f64 | load_n | N | external load, positive opposes extension |
/// | 40 | f64 | supply_pa | Pa | supply pressure (absolute), used with its flag |
/// | 48 | f64 | return_pa | Pa | return pressure (absolute), used with its flag |
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::Command_v1")]
pub struct Command {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// `CMD_*` flags.
    pub flags: u32,
    /// Sequence number chosen by the controller (echoed).
    pub sequence: u64,
    /// CLOCK_MONOTONIC time of sending, ns (echoed).
    pub send_time_ns: u64,
    /// Servovalve current, mA.
    pub current_ma: f64,
    /// External load, N.
    pub load_n: f64,
    /// Supply pressure override, Pa (with [`CMD_SUPPLY_OVERRIDE`]).
    pub supply_pa: f64,
    /// Return pressure override, Pa (with [`CMD_RETURN_OVERRIDE`]).
    pub return_pa: f64,
}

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

/// The plant's feedback (service `<prefix>/feedback`), published every tick, then the event
/// `<prefix>/feedback-ready` is notified. 144 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | [`ABI_VERSION`] |
/// | 4 | u32 | status | - | `FB_*` flags |
/// | 8 | u64 | tick | - | tick index since start (0-based) |
/// | 16 | u64 | sim_time_ns | ns | simulated time at the end of this tick |
/// | 24 | u64 | publish_time_ns | ns | CLOCK_MONOTONIC just before publishing |
/// | 32 | u64 | command_sequence | - | sequence of the command applied (0: none) |
/// | 40 | u64 | command_send_time_ns | ns | its send time (0: none) |
/// | 48 | f64 | position_m | m | LVDT position, 0 = retracted |
/// | 56 | f64 | velocity_m_s | m/s | piston velocity |
/// | 64 | f64 | p_head_pa | Pa | head-end pressure transducer (absolute) |
/// | 72 | f64 | p_rod_pa | Pa | rod-end pressure transducer (absolute) |
/// | 80 | f64 | supply_pa | Pa | supply pressure applied |
/// | 88 | f64 | return_pa | Pa | return pressure applied |
/// | 96 | f64 | lagged_current_ma | mA | servovalve lagged current |
/// | 104 | f64 | current_applied_ma | mA | current applied (after validation and watchdog) |
/// | 112 | f64 | load_n | N | external load applied |
/// | 120 | u64 | fault_mask | - | active fault kinds (bit per kind, see the fault docs) |
/// | 128 | u64 | commands_rejected | - | commands rejected since start |
/// | 136 | u64 | deadline_misses | - | missed cycles since start |
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::Feedback_v1")]
pub struct Feedback {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// `FB_*` flags.
    pub status: u32,
    /// Tick index since start.
    pub tick: u64,
    /// Simulated time at the end of this tick, ns.
    pub sim_time_ns: u64,
    /// CLOCK_MONOTONIC just before publishing, ns.
    pub publish_time_ns: u64,
    /// Sequence of the command applied (0: none yet).
    pub command_sequence: u64,
    /// Send time of the command applied, ns (0: none yet).
    pub command_send_time_ns: u64,
    /// LVDT position, m.
    pub position_m: f64,
    /// Piston velocity, m/s.
    pub velocity_m_s: f64,
    /// Head-end pressure, Pa.
    pub p_head_pa: f64,
    /// Rod-end pressure, Pa.
    pub p_rod_pa: f64,
    /// Supply pressure applied, Pa.
    pub supply_pa: f64,
    /// Return pressure applied, Pa.
    pub return_pa: f64,
    /// Servovalve lagged current, mA.
    pub lagged_current_ma: f64,
    /// Current applied this tick, mA.
    pub current_applied_ma: f64,
    /// External load applied, N.
    pub load_n: f64,
    /// Active fault kinds, one bit per kind.
    pub fault_mask: u64,
    /// Commands rejected since start.
    pub commands_rejected: u64,
    /// Missed cycles since start.
    pub deadline_misses: u64,
}

/// Shadow-mode comparison (service `<prefix>/shadow`, only with `--model shadow`): the
/// simplified plant and the stiff reference run side by side on the same inputs. 88 bytes.
///
/// | offset | type | field | unit | meaning |
/// |---|---|---|---|---|
/// | 0 | u32 | version | - | [`ABI_VERSION`] |
/// | 4 | u32 | reserved | - | 0 |
/// | 8 | u64 | tick | - | tick index (same as the feedback) |
/// | 16 | f64 | simplified_position_m | m | simplified model (the plant) |
/// | 24 | f64 | simplified_velocity_m_s | m/s | |
/// | 32 | f64 | simplified_p_head_pa | Pa | |
/// | 40 | f64 | simplified_p_rod_pa | Pa | |
/// | 48 | f64 | reference_position_m | m | stiff reference model |
/// | 56 | f64 | reference_velocity_m_s | m/s | |
/// | 64 | f64 | reference_p_head_pa | Pa | |
/// | 72 | f64 | reference_p_rod_pa | Pa | |
/// | 80 | f64 | position_diff_m | m | simplified - reference |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::Shadow_v1")]
pub struct Shadow {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Tick index.
    pub tick: u64,
    /// Simplified model position, m.
    pub simplified_position_m: f64,
    /// Simplified model velocity, m/s.
    pub simplified_velocity_m_s: f64,
    /// Simplified model head pressure, Pa.
    pub simplified_p_head_pa: f64,
    /// Simplified model rod pressure, Pa.
    pub simplified_p_rod_pa: f64,
    /// Reference model position, m.
    pub reference_position_m: f64,
    /// Reference model velocity, m/s.
    pub reference_velocity_m_s: f64,
    /// Reference model head pressure, Pa.
    pub reference_p_head_pa: f64,
    /// Reference model rod pressure, Pa.
    pub reference_p_rod_pa: f64,
    /// Position difference, simplified - reference, m.
    pub position_diff_m: f64,
}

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
#[type_name("ehas_hil::Status_v1")]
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
/// | 8 | u64 | tick | - | the `Feedback.tick` processed |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::Ack_v1")]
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
#[type_name("ehas_hil::FaultControl_v1")]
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
#[type_name("ehas_hil::FaultAck_v1")]
pub struct FaultAck {
    /// Layout version, [`ABI_VERSION`].
    pub version: u32,
    /// `FAULT_ACK_*`.
    pub result: u32,
    /// The request's `request_id`.
    pub request_id: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Applied: the first tick run with the new schedule (`Feedback.tick` of the first
    /// feedback that shows it). Otherwise: ticks run so far.
    pub tick: u64,
}

/// One field of a payload layout, for the documentation tables and the mirror checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name.
    pub name: &'static str,
    /// Byte offset.
    pub offset: usize,
    /// C type (`uint32_t`, `uint64_t`, `double`).
    pub c_type: &'static str,
}

macro_rules! layout {
    ($t:ty, $($f:ident : $c:literal),* $(,)?) => {
        &[$(FieldLayout { name: stringify!($f), offset: std::mem::offset_of!($t, $f), c_type: $c }),*]
    };
}

/// Name, iceoryx2 type name, size and field layout of every payload (for tests and docs).
pub fn layouts() -> [(&'static str, &'static str, usize, &'static [FieldLayout]); 5] {
    [
        (
            "Command",
            "ehas_hil::Command_v1",
            std::mem::size_of::<Command>(),
            layout!(Command, version: "uint32_t", flags: "uint32_t", sequence: "uint64_t",
                send_time_ns: "uint64_t", current_ma: "double", load_n: "double",
                supply_pa: "double", return_pa: "double"),
        ),
        (
            "Feedback",
            "ehas_hil::Feedback_v1",
            std::mem::size_of::<Feedback>(),
            layout!(Feedback, version: "uint32_t", status: "uint32_t", tick: "uint64_t",
                sim_time_ns: "uint64_t", publish_time_ns: "uint64_t", command_sequence: "uint64_t",
                command_send_time_ns: "uint64_t", position_m: "double", velocity_m_s: "double",
                p_head_pa: "double", p_rod_pa: "double", supply_pa: "double", return_pa: "double",
                lagged_current_ma: "double", current_applied_ma: "double", load_n: "double",
                fault_mask: "uint64_t", commands_rejected: "uint64_t", deadline_misses: "uint64_t"),
        ),
        (
            "Shadow",
            "ehas_hil::Shadow_v1",
            std::mem::size_of::<Shadow>(),
            layout!(Shadow, version: "uint32_t", reserved: "uint32_t", tick: "uint64_t",
                simplified_position_m: "double", simplified_velocity_m_s: "double",
                simplified_p_head_pa: "double", simplified_p_rod_pa: "double",
                reference_position_m: "double", reference_velocity_m_s: "double",
                reference_p_head_pa: "double", reference_p_rod_pa: "double",
                position_diff_m: "double"),
        ),
        (
            "Status",
            "ehas_hil::Status_v1",
            std::mem::size_of::<Status>(),
            layout!(Status, version: "uint32_t", state: "uint32_t", ticks: "uint64_t",
                misses_late_wakeup: "uint64_t", misses_compute_overrun: "uint64_t",
                commands_received: "uint64_t", commands_rejected: "uint64_t",
                watchdog_trips: "uint64_t", wakeup_p99_ns: "uint64_t", wakeup_max_ns: "uint64_t",
                compute_p99_ns: "uint64_t", compute_max_ns: "uint64_t", records_dropped: "uint64_t",
                fault_changes_applied: "uint64_t", fault_changes_rejected: "uint64_t",
                misses_late_response: "uint64_t", response_p99_ns: "uint64_t",
                response_max_ns: "uint64_t"),
        ),
        (
            "Ack",
            "ehas_hil::Ack_v1",
            std::mem::size_of::<Ack>(),
            layout!(Ack, version: "uint32_t", reserved: "uint32_t", tick: "uint64_t"),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_alignment_and_no_padding() {
        assert_eq!(std::mem::size_of::<Command>(), 56);
        assert_eq!(std::mem::size_of::<Feedback>(), 144);
        assert_eq!(std::mem::size_of::<Shadow>(), 88);
        assert_eq!(std::mem::size_of::<Status>(), 136);
        assert_eq!(std::mem::size_of::<Ack>(), 16);
        assert_eq!(
            std::mem::size_of::<FaultControl>(),
            16 + FAULT_CONTROL_TEXT_BYTES
        );
        assert_eq!(std::mem::offset_of!(FaultControl, text), 16);
        let c = FaultControl::new(FAULT_OP_REPLACE, "[[fault]]").expect("fits");
        assert_eq!(c.text(), Some("[[fault]]"));
        assert!(
            FaultControl::new(FAULT_OP_REPLACE, &"x".repeat(FAULT_CONTROL_TEXT_BYTES + 1))
                .is_none()
        );
        assert_eq!(std::mem::align_of::<Command>(), 8);
        assert_eq!(std::mem::align_of::<Feedback>(), 8);
        for (name, _, size, fields) in layouts() {
            // contiguous fields: each starts where the previous ended (no hidden padding)
            let mut end = 0;
            for f in fields {
                assert_eq!(f.offset, end, "{name}.{} is not contiguous", f.name);
                end += if f.c_type == "uint32_t" { 4 } else { 8 };
            }
            assert_eq!(end, size, "{name} has trailing padding");
        }
    }

    #[test]
    fn type_names_carry_the_version() {
        use iceoryx2::prelude::ZeroCopySend;
        for (name, tn, _, _) in layouts() {
            assert!(tn.ends_with(&format!("_v{ABI_VERSION}")), "{name}: {tn}");
        }
        // SAFETY of the call: type_name is a plain accessor generated by the derive.
        assert_eq!(unsafe { Command::type_name() }, "ehas_hil::Command_v1");
        assert_eq!(unsafe { Feedback::type_name() }, "ehas_hil::Feedback_v1");
    }
}
