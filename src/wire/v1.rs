//! ABI 1: the one-actuator payloads of before ABI 2 (`Command_v1`, `Feedback_v1`,
//! `Shadow_v1`). No service carries them any more; they are kept so that recordings of format
//! 1, whose frames hold them, stay readable, and they convert to and from the ABI 3 frames of
//! one actuator ([`Command::to_frame`], [`Feedback::from_frame`]).

use iceoryx2::prelude::*;

use super::frame::{CommandEntry, CommandFrame, CommandHeader, FeedbackEntry, FeedbackHeader};

/// Layout version of the payloads in this module.
pub const ABI_VERSION: u32 = 1;

/// Command flag (ABI 1): `supply_pa` overrides the configured supply pressure.
pub const CMD_SUPPLY_OVERRIDE: u32 = 1 << 0;
/// Command flag (ABI 1): `return_pa` overrides the configured return pressure.
pub const CMD_RETURN_OVERRIDE: u32 = 1 << 1;
/// Every command flag ABI 1 defined.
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

impl Command {
    /// The ABI 3 command sample of a one-actuator plant that means the same: version 1 maps
    /// to [`super::ABI_VERSION`] (any other version to 0, which the engine rejects as this one
    /// was rejected), and the fields go to entry 0. Flags are carried as they are: ABI 2's
    /// extra bits are the on/off valve's, which a proportional valve rejects, as ABI 1 rejected
    /// every unknown bit.
    pub fn to_frame(&self) -> CommandFrame {
        let mut f = CommandFrame {
            header: CommandHeader {
                version: if self.version == ABI_VERSION {
                    super::ABI_VERSION
                } else {
                    0
                },
                count: 1,
                sequence: self.sequence,
                send_time_ns: self.send_time_ns,
                reserved: 0,
            },
            ..CommandFrame::default()
        };
        f.entries[0] = CommandEntry {
            flags: self.flags,
            current_ma: self.current_ma,
            load_n: self.load_n,
            supply_pa: self.supply_pa,
            return_pa: self.return_pa,
            ..CommandEntry::default()
        };
        f
    }
}

impl Feedback {
    /// The ABI 1 feedback of one actuator's entry under an ABI 3 header: the entry's status
    /// with the plant-wide bits of the header ([`super::FB_OVERRUN`], [`super::FB_PLAYBACK`]),
    /// the header's timing and sequence numbers, and the entry's values. For a one-actuator
    /// plant this is exactly what ABI 1 published.
    pub fn from_frame(h: &FeedbackHeader, e: &FeedbackEntry) -> Feedback {
        Feedback {
            version: ABI_VERSION,
            status: e.status | (h.status & (super::FB_OVERRUN | super::FB_PLAYBACK)),
            tick: h.tick,
            sim_time_ns: h.sim_time_ns,
            publish_time_ns: h.publish_time_ns,
            command_sequence: h.command_sequence,
            command_send_time_ns: h.command_send_time_ns,
            position_m: e.position_m,
            velocity_m_s: e.velocity_m_s,
            p_head_pa: e.p_head_pa,
            p_rod_pa: e.p_rod_pa,
            supply_pa: e.supply_pa,
            return_pa: e.return_pa,
            lagged_current_ma: e.lagged_current_ma,
            current_applied_ma: e.current_applied_ma,
            load_n: e.load_n,
            fault_mask: e.fault_mask,
            commands_rejected: e.commands_rejected,
            deadline_misses: h.deadline_misses,
        }
    }

    /// The ABI 3 header and entry this feedback stands for (the inverse of
    /// [`Feedback::from_frame`] for a one-actuator plant; the entry's status is the plant's).
    pub fn to_frame(&self) -> (FeedbackHeader, FeedbackEntry) {
        (
            FeedbackHeader {
                version: super::ABI_VERSION,
                status: self.status,
                tick: self.tick,
                sim_time_ns: self.sim_time_ns,
                publish_time_ns: self.publish_time_ns,
                command_sequence: self.command_sequence,
                command_send_time_ns: self.command_send_time_ns,
                deadline_misses: self.deadline_misses,
                count: 1,
                reserved: 0,
            },
            FeedbackEntry {
                status: self.status & !(super::FB_OVERRUN | super::FB_PLAYBACK),
                reserved: 0,
                position_m: self.position_m,
                velocity_m_s: self.velocity_m_s,
                p_head_pa: self.p_head_pa,
                p_rod_pa: self.p_rod_pa,
                supply_pa: self.supply_pa,
                return_pa: self.return_pa,
                lagged_current_ma: self.lagged_current_ma,
                current_applied_ma: self.current_applied_ma,
                load_n: self.load_n,
                fault_mask: self.fault_mask,
                commands_rejected: self.commands_rejected,
                // ABI 1 had no valve openings and no rod position: zero, not recorded
                ..FeedbackEntry::default()
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_type_names() {
        assert_eq!(std::mem::size_of::<Command>(), 56);
        assert_eq!(std::mem::size_of::<Feedback>(), 144);
        assert_eq!(std::mem::size_of::<Shadow>(), 88);
        // SAFETY of the call: type_name is a plain accessor generated by the derive.
        assert_eq!(unsafe { Command::type_name() }, "ehas_hil::Command_v1");
        assert_eq!(unsafe { Feedback::type_name() }, "ehas_hil::Feedback_v1");
    }

    #[test]
    fn feedback_round_trips_through_the_frame() {
        let f = Feedback {
            version: ABI_VERSION,
            status: super::super::FB_OVERRUN | super::super::FB_AT_EXTEND_STOP,
            tick: 7,
            position_m: 0.01,
            commands_rejected: 3,
            deadline_misses: 2,
            ..Feedback::default()
        };
        let (h, e) = f.to_frame();
        assert_eq!(Feedback::from_frame(&h, &e), f);
        let c = Command {
            version: 9,
            current_ma: 1.0,
            ..Command::default()
        };
        assert_eq!(
            c.to_frame().header.version,
            0,
            "a wrong version stays wrong"
        );
    }
}
