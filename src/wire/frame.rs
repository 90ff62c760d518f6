//! ABI 3: one command sample and one feedback sample per tick for the whole plant.
//!
//! Each sample is a fixed header followed by a fixed-size array of [`MAX_ACTUATORS`] entries,
//! one per actuator in the plant's order; `count` in the header says how many are in use (the
//! rest are zero and ignored). A fixed array rather than an iceoryx2 slice keeps every payload
//! one plain `repr(C)` struct of known size, which a C or Python ctypes client declares once,
//! with no dynamic length to negotiate; the cost is a 4-6 KiB sample at 1 kHz, which shared
//! memory moves without copying. Names, indices and kinds of the actuators are published once
//! on the description service ([`PlantDescription`]), so a client resolves a name to an index
//! at start-up and then reads `entries[index]`.
//!
//! Rules as for every payload: fixed-width fields, natural alignment, no implicit padding, type
//! names ending in `_v<N>` with N the ABI version in which the layout last changed: `_v3` for
//! the entries ABI 3 grew ([`CommandEntry`], [`FeedbackEntry`]) and the frames that hold them,
//! `_v2` for the layouts ABI 3 left as they were (headers, shadow, description). ABI 2's
//! entries are in [`super::v2`], for recordings of format 2.

use iceoryx2::prelude::*;

/// Most actuators one plant can have (the length of every entry array).
pub const MAX_ACTUATORS: usize = 64;

/// Bytes of an actuator name in [`ActuatorDescription`] (UTF-8, zero-padded, no terminator
/// needed when all are used).
pub const ACTUATOR_NAME_BYTES: usize = 32;

/// Command entry flag: `supply_pa` overrides the configured supply pressure.
pub const CMD_SUPPLY_OVERRIDE: u32 = 1 << 0;
/// Command entry flag: `return_pa` overrides the configured return pressure.
pub const CMD_RETURN_OVERRIDE: u32 = 1 << 1;
/// Command entry flag: drive an on/off valve pair by the raw bits of `valve_bits`.
pub const CMD_VALVE_BITS: u32 = 1 << 2;
/// Command entry flag: drive an on/off valve pair by the PWM descriptor (`pwm_*` fields).
pub const CMD_PWM: u32 = 1 << 3;
/// Every command entry flag this version defines (others are rejected).
pub const CMD_KNOWN_FLAGS: u32 =
    CMD_SUPPLY_OVERRIDE | CMD_RETURN_OVERRIDE | CMD_VALVE_BITS | CMD_PWM;

/// `pwm_direction` code: both valves on for the whole period (`pwm_duty` ignored).
pub const PWM_FLOAT: i32 = 2;

/// The command header. 32 bytes.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::CommandHeader_v2")]
pub struct CommandHeader {
    /// Layout version, [`super::ABI_VERSION`].
    pub version: u32,
    /// Entries in use, `0..=` the plant's actuator count; entries past it are not commanded
    /// this sample (those actuators keep their last command, and their watchdog runs).
    pub count: u32,
    /// Sequence number chosen by the controller (echoed in the feedback header).
    pub sequence: u64,
    /// CLOCK_MONOTONIC time of sending, ns (echoed).
    pub send_time_ns: u64,
    /// Zero.
    pub reserved: u64,
}

/// One actuator's command. 80 bytes (ABI 2's 64 and `lever_input_m`, `pwm_phase`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::CommandEntry_v3")]
pub struct CommandEntry {
    /// `CMD_*` flags.
    pub flags: u32,
    /// On/off valve bits with [`CMD_VALVE_BITS`]: bit 0 valve 1 (extend), bit 1 valve 2
    /// (retract).
    pub valve_bits: u32,
    /// Servovalve (torque-motor) current, mA, positive extends.
    pub current_ma: f64,
    /// External load, N, positive opposes extension.
    pub load_n: f64,
    /// Supply pressure override (absolute), Pa, with [`CMD_SUPPLY_OVERRIDE`].
    pub supply_pa: f64,
    /// Return pressure override (absolute), Pa, with [`CMD_RETURN_OVERRIDE`].
    pub return_pa: f64,
    /// PWM duty, 0..=1, with [`CMD_PWM`].
    pub pwm_duty: f64,
    /// PWM frequency, Hz (> 0), with [`CMD_PWM`].
    pub pwm_hz: f64,
    /// PWM direction with [`CMD_PWM`]: +1 pulses valve 1, -1 valve 2, 0 neither,
    /// [`PWM_FLOAT`] both on.
    pub pwm_direction: i32,
    /// Zero.
    pub reserved: u32,
    /// Input-lever displacement, m: read by the actuators whose loop is closed by a lever
    /// linkage (the command of a lever-closed servo), ignored by every other kind. No flag:
    /// it is always read by the kinds that take it (0 = lever at its neutral point). Must be
    /// finite.
    pub lever_input_m: f64,
    /// PWM phase with [`CMD_PWM`], a fraction of a period in `[0, 1)`: the PWM grid's first
    /// boundary is delayed by `pwm_phase / pwm_hz` from the tick the descriptor takes effect
    /// (0: at once, the semantics of ABI 2).
    pub pwm_phase: f64,
}

/// The controller's command for the whole plant (service `<prefix>/command`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[repr(C)]
#[type_name("ehas_hil::CommandFrame_v3")]
pub struct CommandFrame {
    /// Version, count, sequence, send time.
    pub header: CommandHeader,
    /// One entry per actuator, in the plant's order.
    pub entries: [CommandEntry; MAX_ACTUATORS],
}

impl Default for CommandFrame {
    fn default() -> Self {
        CommandFrame {
            header: CommandHeader {
                version: super::ABI_VERSION,
                ..CommandHeader::default()
            },
            entries: [CommandEntry::default(); MAX_ACTUATORS],
        }
    }
}

impl CommandFrame {
    /// The entries in use (`count`, clamped to [`MAX_ACTUATORS`]).
    pub fn active(&self) -> &[CommandEntry] {
        &self.entries[..(self.header.count as usize).min(MAX_ACTUATORS)]
    }
}

/// The feedback header. 64 bytes.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::FeedbackHeader_v2")]
pub struct FeedbackHeader {
    /// Layout version, [`super::ABI_VERSION`].
    pub version: u32,
    /// Plant-wide `FB_*` bits: the OR of every entry's status, plus [`super::FB_OVERRUN`]
    /// and [`super::FB_PLAYBACK`].
    pub status: u32,
    /// Plant tick this feedback belongs to (0-based).
    pub tick: u64,
    /// Simulated time at the end of this tick, ns (`(tick + 1) * tick_ns`).
    pub sim_time_ns: u64,
    /// CLOCK_MONOTONIC time of publishing, ns.
    pub publish_time_ns: u64,
    /// `sequence` of the newest command sample applied (0: none yet).
    pub command_sequence: u64,
    /// `send_time_ns` of that sample.
    pub command_send_time_ns: u64,
    /// Missed cycles since start.
    pub deadline_misses: u64,
    /// Entries in use: the plant's actuator count.
    pub count: u32,
    /// Zero.
    pub reserved: u32,
}

/// One actuator's feedback. 128 bytes (ABI 2's 96 and the valve openings, the rod
/// position and a reserved word).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::FeedbackEntry_v3")]
pub struct FeedbackEntry {
    /// `FB_*` bits of this actuator.
    pub status: u32,
    /// Zero.
    pub reserved: u32,
    /// LVDT position, m (0 = fully retracted), after sensor faults.
    pub position_m: f64,
    /// Piston velocity, m/s.
    pub velocity_m_s: f64,
    /// Head-chamber pressure transducer, Pa (absolute), after sensor faults.
    pub p_head_pa: f64,
    /// Rod-chamber pressure transducer, Pa (absolute), after sensor faults.
    pub p_rod_pa: f64,
    /// Supply pressure in effect, Pa.
    pub supply_pa: f64,
    /// Return pressure in effect, Pa.
    pub return_pa: f64,
    /// Valve stage state as an equivalent current, mA (the proportional valve's lagged
    /// current).
    pub lagged_current_ma: f64,
    /// Current applied this tick (after watchdog action), mA.
    pub current_applied_ma: f64,
    /// Load applied this tick, N.
    pub load_n: f64,
    /// Active fault bits of this actuator.
    pub fault_mask: u64,
    /// Command entries of this actuator rejected since start.
    pub commands_rejected: u64,
    /// The valve stage's first opening, a signed fraction of full opening (-1..=1); what it
    /// is depends on the valve kind (the proportional valve's effective current over its
    /// saturation current; docs/abi.md lists each kind's).
    pub valve_opening_1: f64,
    /// The valve stage's second opening (0 for kinds with one), e.g. the second valve of an
    /// on/off pair.
    pub valve_opening_2: f64,
    /// Rod position relative to the cylinder body, m, the model's value (no sensor fault
    /// applies to it): equal to the true position unless the actuator's output is not the rod
    /// (a surface on a linkage).
    pub rod_position_m: f64,
    /// Zero.
    pub reserved2: u64,
}

/// The plant's feedback for one tick (service `<prefix>/feedback`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bincode::Encode, bincode::Decode)]
#[repr(C)]
#[type_name("ehas_hil::FeedbackFrame_v3")]
pub struct FeedbackFrame {
    /// Tick, times, echoed sequence, plant status.
    pub header: FeedbackHeader,
    /// One entry per actuator, in the plant's order.
    pub entries: [FeedbackEntry; MAX_ACTUATORS],
}

impl Default for FeedbackFrame {
    fn default() -> Self {
        FeedbackFrame {
            header: FeedbackHeader {
                version: super::ABI_VERSION,
                ..FeedbackHeader::default()
            },
            entries: [FeedbackEntry::default(); MAX_ACTUATORS],
        }
    }
}

impl FeedbackFrame {
    /// The entries in use (`count`, clamped to [`MAX_ACTUATORS`]).
    pub fn active(&self) -> &[FeedbackEntry] {
        &self.entries[..(self.header.count as usize).min(MAX_ACTUATORS)]
    }
}

/// One actuator's shadow comparison: the simplified model beside the stiff reference, on the
/// same inputs. 72 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::ShadowEntry_v2")]
pub struct ShadowEntry {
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
    /// simplified - reference position, m.
    pub position_diff_m: f64,
}

/// The shadow comparison of every actuator in shadow mode (service `<prefix>/shadow`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::ShadowFrame_v2")]
pub struct ShadowFrame {
    /// Layout version, [`super::ABI_VERSION`].
    pub version: u32,
    /// Entries in use: the plant's actuator count.
    pub count: u32,
    /// Plant tick.
    pub tick: u64,
    /// Bit i set: actuator i runs in shadow mode and `entries[i]` is valid.
    pub shadow_mask: u64,
    /// Zero.
    pub reserved: u64,
    /// One entry per actuator (zero where its bit in `shadow_mask` is clear).
    pub entries: [ShadowEntry; MAX_ACTUATORS],
}

impl Default for ShadowFrame {
    fn default() -> Self {
        ShadowFrame {
            version: super::ABI_VERSION,
            count: 0,
            tick: 0,
            shadow_mask: 0,
            reserved: 0,
            entries: [ShadowEntry::default(); MAX_ACTUATORS],
        }
    }
}

/// Valve stage kind code in [`ActuatorDescription::valve_kind`]: proportional current-lag
/// servovalve.
pub const VALVE_PROPORTIONAL: u32 = 1;
/// Hydraulics kind code: algebraic chamber pressures at the tick (simplified model).
pub const HYDRAULICS_ALGEBRAIC: u32 = 1;
/// Hydraulics kind code: chamber pressure ODEs at substeps (stiff reference).
pub const HYDRAULICS_STIFF: u32 = 2;
/// Mechanics kind code: rigid piston with hybrid stick-slip friction and inelastic stops.
pub const MECHANICS_RIGID_PISTON: u32 = 1;
/// Mode code in [`ActuatorDescription::mode`]: simplified model is the plant.
pub const MODE_SIMPLIFIED: u32 = 1;
/// Mode code: the stiff reference model is the plant.
pub const MODE_REFERENCE: u32 = 2;
/// Mode code: simplified is the plant, the reference runs beside it (shadow service).
pub const MODE_SHADOW: u32 = 3;

/// One actuator as the plant describes it. 48 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::ActuatorDescription_v2")]
pub struct ActuatorDescription {
    /// Name, UTF-8, zero-padded.
    pub name: [u8; ACTUATOR_NAME_BYTES],
    /// `VALVE_*` code.
    pub valve_kind: u32,
    /// `HYDRAULICS_*` code of the model that is the plant.
    pub hydraulics_kind: u32,
    /// `MECHANICS_*` code.
    pub mechanics_kind: u32,
    /// `MODE_*` code.
    pub mode: u32,
}

impl ActuatorDescription {
    /// The name as text (up to the first zero byte; `None` if not UTF-8).
    pub fn name_str(&self) -> Option<&str> {
        let n = self
            .name
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(ACTUATOR_NAME_BYTES);
        std::str::from_utf8(&self.name[..n]).ok()
    }

    /// Writes `name` (at most [`ACTUATOR_NAME_BYTES`] bytes; `None` if longer).
    pub fn set_name(&mut self, name: &str) -> Option<()> {
        let b = name.as_bytes();
        if b.len() > ACTUATOR_NAME_BYTES {
            return None;
        }
        self.name = [0; ACTUATOR_NAME_BYTES];
        self.name[..b.len()].copy_from_slice(b);
        Some(())
    }
}

/// The plant's actuators, published once at start-up with history 1 (service
/// `<prefix>/description`), so a client that starts later still gets it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::PlantDescription_v2")]
pub struct PlantDescription {
    /// Layout version, [`super::ABI_VERSION`].
    pub version: u32,
    /// Actuators in the plant.
    pub count: u32,
    /// Plant tick period, ns.
    pub tick_ns: u64,
    /// One entry per actuator, in the plant's order (index = entry index everywhere).
    pub actuators: [ActuatorDescription; MAX_ACTUATORS],
}

impl Default for PlantDescription {
    fn default() -> Self {
        PlantDescription {
            version: super::ABI_VERSION,
            count: 0,
            tick_ns: 0,
            actuators: [ActuatorDescription::default(); MAX_ACTUATORS],
        }
    }
}

impl PlantDescription {
    /// The index of the actuator called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.actuators[..(self.count as usize).min(MAX_ACTUATORS)]
            .iter()
            .position(|a| a.name_str() == Some(name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, size_of};

    #[test]
    fn frame_sizes() {
        assert_eq!(size_of::<CommandHeader>(), 32);
        assert_eq!(size_of::<CommandEntry>(), 80);
        assert_eq!(size_of::<CommandFrame>(), 32 + 80 * MAX_ACTUATORS);
        assert_eq!(size_of::<FeedbackHeader>(), 64);
        assert_eq!(size_of::<FeedbackEntry>(), 128);
        assert_eq!(size_of::<FeedbackFrame>(), 64 + 128 * MAX_ACTUATORS);
        assert_eq!(size_of::<ShadowEntry>(), 72);
        assert_eq!(size_of::<ShadowFrame>(), 32 + 72 * MAX_ACTUATORS);
        assert_eq!(size_of::<ActuatorDescription>(), 48);
        assert_eq!(size_of::<PlantDescription>(), 16 + 48 * MAX_ACTUATORS);
        for a in [
            align_of::<CommandFrame>(),
            align_of::<FeedbackFrame>(),
            align_of::<ShadowFrame>(),
            align_of::<PlantDescription>(),
        ] {
            assert_eq!(a, 8);
        }
    }

    #[test]
    fn names_resolve_to_indices() {
        let mut d = PlantDescription {
            count: 2,
            ..PlantDescription::default()
        };
        d.actuators[0].set_name("fmv").expect("fits");
        d.actuators[1].set_name("vsv").expect("fits");
        d.actuators[2].set_name("ghost").expect("fits");
        assert_eq!(d.index_of("vsv"), Some(1));
        assert_eq!(d.index_of("ghost"), None, "past count");
        assert!(d.actuators[0].set_name(&"x".repeat(33)).is_none());
        let mut full = ActuatorDescription::default();
        full.set_name(&"y".repeat(32)).expect("fits exactly");
        assert_eq!(full.name_str().map(str::len), Some(32));
    }
}
