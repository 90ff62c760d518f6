//! Format 1 (read only): recordings made before format 2 (ABI 1, one actuator, no model
//! version). Their header and frames are decoded here and converted to the format-2 types, so
//! every reader of recordings sees one kind of [`TickFrame`]: a format-1 file is a plant of one
//! actuator whose feedback is recorded. The byte layout is in docs/recording.md "Format 1".

use super::format::{RecordedActuator, RecordingHeader, TickFrame, Trailer};
use crate::telemetry::tick::{ActuatorTick, MissCause, PlantTick, RxKind};
use crate::wire::frame::{
    CommandEntry, CommandHeader, FeedbackEntry, FeedbackHeader, HYDRAULICS_ALGEBRAIC,
    HYDRAULICS_STIFF, MECHANICS_RIGID_PISTON, MODE_REFERENCE, MODE_SHADOW, MODE_SIMPLIFIED,
    VALVE_PROPORTIONAL,
};
use crate::wire::v1::{Command, Feedback};

/// One tick of a one-actuator plant on ABI 1, as format 1 records it (the real-time thread
/// pushed it before ABI 2).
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
    pub applied: crate::telemetry::AppliedInputs,
    /// The feedback of this tick (as published).
    pub feedback: Feedback,
    /// Thread CPU time of the tick's work (receive to publish), ns: what the loop used to
    /// tell its own overruns from the OS's.
    pub cpu_ns: u32,
    /// A new fault injector was swapped in at the start of this tick (the recorder writes the
    /// schedule just before this frame).
    pub fault_swap: bool,
}

/// Size of one format-1 tick frame on disk, prefix included: 8 + 4 (variant) + 290 (the
/// record).
pub const TICK_FRAME_BYTES_V1: usize = 302;
/// Payload bytes of a format-1 tick frame (variant 0): the only legal length for it.
pub(crate) const TICK_PAYLOAD_BYTES_V1: usize = TICK_FRAME_BYTES_V1 - super::FRAME_PREFIX_BYTES;

/// The format-1 header block, fields in their order on disk.
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode)]
pub struct RecordingHeaderV1 {
    /// The ehas-hil version that wrote the file.
    pub ehas_hil_version: String,
    /// Plant mode: `simplified`, `reference` or `shadow`.
    pub plant_mode: String,
    /// Tick period, ns.
    pub tick_ns: u64,
    /// CLOCK_MONOTONIC when the recording started, ns.
    pub start_monotonic_ns: u64,
    /// Wall-clock start, Unix seconds.
    pub start_unix_s: f64,
    /// The full resolved configuration.
    pub config_toml: String,
    /// FNV-1a 64 of `config_toml`.
    pub config_hash: u64,
    /// The fault schedule TOML (empty when none).
    pub faults_toml: String,
    /// FNV-1a 64 of `faults_toml`.
    pub faults_hash: u64,
    /// Free-form notes.
    pub notes: String,
}

/// The payload of one format-1 frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode)]
pub enum FrameBodyV1 {
    /// One tick (variant 0).
    Tick(TickRecord),
    /// The end-of-recording counters (variant 1).
    End(Trailer),
    /// A fault schedule change (variant 2).
    FaultChange {
        /// First tick the new schedule applies to.
        at_tick: u64,
        /// The new schedule.
        faults_toml: String,
    },
}

/// The `name` key of a configuration text (the actuator's name in a format-1 file: a plain
/// parameter set is one actuator named by it).
fn config_name(config_toml: &str) -> String {
    toml::from_str::<toml::Table>(config_toml)
        .ok()
        .and_then(|t| t.get("name").and_then(|v| v.as_str()).map(str::to_string))
        .unwrap_or_else(|| "actuator".to_string())
}

/// The mode code of a plant mode name.
pub(crate) fn mode_code(plant_mode: &str) -> u32 {
    match plant_mode {
        "reference" => MODE_REFERENCE,
        "shadow" => MODE_SHADOW,
        "simplified" => MODE_SIMPLIFIED,
        _ => 0,
    }
}

impl RecordingHeaderV1 {
    /// The format-2 view: model version 0 (unknown), one actuator named by the configuration's
    /// `name`, its feedback recorded.
    pub fn into_v2(self) -> RecordingHeader {
        let mode = mode_code(&self.plant_mode);
        let actuator = RecordedActuator {
            name: config_name(&self.config_toml),
            valve_kind: VALVE_PROPORTIONAL,
            hydraulics_kind: if mode == MODE_REFERENCE {
                HYDRAULICS_STIFF
            } else {
                HYDRAULICS_ALGEBRAIC
            },
            mechanics_kind: MECHANICS_RIGID_PISTON,
            mode,
            feedback_recorded: true,
        };
        RecordingHeader {
            ehas_hil_version: self.ehas_hil_version,
            model_version: 0,
            plant_mode: self.plant_mode,
            tick_ns: self.tick_ns,
            start_monotonic_ns: self.start_monotonic_ns,
            start_unix_s: self.start_unix_s,
            config_toml: self.config_toml,
            config_hash: self.config_hash,
            faults_toml: self.faults_toml,
            faults_hash: self.faults_hash,
            notes: self.notes,
            actuators: vec![actuator],
        }
    }
}

/// A format-1 tick as a [`TickFrame`] of one actuator. Exact: [`to_v1`] gives the record
/// back. Format 1 had one status word; it is the plant's (header) and the actuator's (entry).
/// The command's version stays as recorded (1 for a valid ABI-1 command).
pub fn from_v1(r: &TickRecord) -> TickFrame {
    let c = &r.command_rx;
    let f = &r.feedback;
    let plant = PlantTick {
        deadline_ns: r.deadline_ns,
        wake_ns: r.wake_ns,
        end_ns: r.end_ns,
        receive_ns: r.receive_ns,
        step_ns: r.step_ns,
        publish_ns: r.publish_ns,
        missed_before: r.missed_before,
        miss_cause: r.miss_cause,
        rx: r.rx,
        published: r.published,
        commands_drained: r.commands_drained,
        cpu_ns: r.cpu_ns,
        fault_swap: r.fault_swap,
        command: CommandHeader {
            version: c.version,
            count: (r.rx != RxKind::None) as u32,
            sequence: c.sequence,
            send_time_ns: c.send_time_ns,
            reserved: 0,
        },
        feedback: FeedbackHeader {
            version: f.version,
            status: f.status,
            tick: f.tick,
            sim_time_ns: f.sim_time_ns,
            publish_time_ns: f.publish_time_ns,
            command_sequence: f.command_sequence,
            command_send_time_ns: f.command_send_time_ns,
            deadline_misses: f.deadline_misses,
            count: 1,
            reserved: 0,
        },
    };
    let actuator = ActuatorTick {
        rx: r.rx,
        command: CommandEntry {
            flags: c.flags,
            current_ma: c.current_ma,
            load_n: c.load_n,
            supply_pa: c.supply_pa,
            return_pa: c.return_pa,
            ..CommandEntry::default()
        },
        applied: r.applied,
        feedback: FeedbackEntry {
            status: f.status,
            reserved: 0,
            position_m: f.position_m,
            velocity_m_s: f.velocity_m_s,
            p_head_pa: f.p_head_pa,
            p_rod_pa: f.p_rod_pa,
            supply_pa: f.supply_pa,
            return_pa: f.return_pa,
            lagged_current_ma: f.lagged_current_ma,
            current_applied_ma: f.current_applied_ma,
            load_n: f.load_n,
            fault_mask: f.fault_mask,
            commands_rejected: f.commands_rejected,
            // not in format 1: zero (docs/recording.md "Format 2 and 1")
            ..FeedbackEntry::default()
        },
    };
    TickFrame {
        plant,
        actuators: vec![actuator],
    }
}

/// The ABI-1 feedback of actuator `entry` of a plant's feedback header: what a one-actuator
/// plant published on ABI 1 (the status is the plant's).
pub fn feedback_v1(h: &FeedbackHeader, e: &FeedbackEntry) -> Feedback {
    // the wire's conversion, with the header's own version and status kept as recorded
    Feedback {
        version: h.version,
        status: h.status,
        ..Feedback::from_frame(h, e)
    }
}

/// The format-1 record of a one-actuator frame (`None` for any other count): the inverse of
/// [`from_v1`].
pub fn to_v1(f: &TickFrame) -> Option<TickRecord> {
    let [a] = f.actuators.as_slice() else {
        return None;
    };
    let p = &f.plant;
    Some(TickRecord {
        deadline_ns: p.deadline_ns,
        wake_ns: p.wake_ns,
        end_ns: p.end_ns,
        receive_ns: p.receive_ns,
        step_ns: p.step_ns,
        publish_ns: p.publish_ns,
        missed_before: p.missed_before,
        miss_cause: p.miss_cause,
        rx: p.rx,
        published: p.published,
        commands_drained: p.commands_drained,
        command_rx: Command {
            version: p.command.version,
            flags: a.command.flags,
            sequence: p.command.sequence,
            send_time_ns: p.command.send_time_ns,
            current_ma: a.command.current_ma,
            load_n: a.command.load_n,
            supply_pa: a.command.supply_pa,
            return_pa: a.command.return_pa,
        },
        applied: a.applied,
        feedback: feedback_v1(&p.feedback, &a.feedback),
        cpu_ns: p.cpu_ns,
        fault_swap: p.fault_swap,
    })
}

/// The ABI-1 view of a plant tick and one of its actuators, as a live one-actuator plant of
/// ABI 1 would have recorded it (versions as ABI 1 numbers them; for tests that compare with
/// the records of before). Unlike [`to_v1`] this is not the inverse of [`from_v1`].
pub fn v1_record(p: &PlantTick, a: &ActuatorTick) -> TickRecord {
    let mut feedback = crate::wire::v1::Feedback::from_frame(&p.feedback, &a.feedback);
    feedback.version = crate::wire::v1::ABI_VERSION;
    let command_rx = if p.rx == RxKind::None {
        crate::wire::v1::Command::default()
    } else {
        crate::wire::v1::Command {
            version: if p.command.version == crate::wire::ABI_VERSION {
                crate::wire::v1::ABI_VERSION
            } else {
                p.command.version
            },
            flags: a.command.flags,
            sequence: p.command.sequence,
            send_time_ns: p.command.send_time_ns,
            current_ma: a.command.current_ma,
            load_n: a.command.load_n,
            supply_pa: a.command.supply_pa,
            return_pa: a.command.return_pa,
        }
    };
    TickRecord {
        deadline_ns: p.deadline_ns,
        wake_ns: p.wake_ns,
        end_ns: p.end_ns,
        receive_ns: p.receive_ns,
        step_ns: p.step_ns,
        publish_ns: p.publish_ns,
        missed_before: p.missed_before,
        miss_cause: p.miss_cause,
        rx: p.rx,
        published: p.published,
        commands_drained: p.commands_drained,
        command_rx,
        applied: a.applied,
        feedback,
        cpu_ns: p.cpu_ns,
        fault_swap: p.fault_swap,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversion_is_exact_both_ways() {
        let mut r = TickRecord {
            deadline_ns: 11,
            wake_ns: 12,
            end_ns: 13,
            receive_ns: 14,
            step_ns: 15,
            publish_ns: 16,
            missed_before: 2,
            miss_cause: MissCause::ComputeOverrun,
            rx: RxKind::Rejected,
            published: true,
            commands_drained: 3,
            cpu_ns: 17,
            fault_swap: true,
            ..TickRecord::default()
        };
        r.command_rx = Command {
            version: 9,
            flags: 0xF0,
            sequence: 5,
            send_time_ns: 6,
            current_ma: f64::from_bits(0x7ff8_dead_beef_0001),
            load_n: -1.0,
            supply_pa: 2.0,
            return_pa: 3.0,
        };
        r.applied.current_ma = 0.25;
        r.feedback.tick = 42;
        r.feedback.status = 0x3ff;
        r.feedback.position_m = -0.0;
        r.feedback.deadline_misses = 8;
        r.feedback.commands_rejected = 7;
        let f = from_v1(&r);
        assert_eq!(f.plant.command.count, 1);
        assert_eq!(f.actuators[0].feedback.status, 0x3ff);
        let back = to_v1(&f).expect("one actuator");
        assert_eq!(
            bincode::encode_to_vec(back, super::super::encoding()).unwrap(),
            bincode::encode_to_vec(r, super::super::encoding()).unwrap(),
            "bit for bit"
        );
        let mut two = f.clone();
        two.actuators.push(ActuatorTick::default());
        assert!(to_v1(&two).is_none());
    }

    #[test]
    fn the_header_names_one_actuator_by_the_configuration() {
        let h = RecordingHeaderV1 {
            ehas_hil_version: "0.1.0".into(),
            plant_mode: "reference".into(),
            tick_ns: 1_000_000,
            start_monotonic_ns: 0,
            start_unix_s: 0.0,
            config_toml: "name = \"gt-fuel\"\n[valve]\nzeta = 0.7\n".into(),
            config_hash: 0,
            faults_toml: String::new(),
            faults_hash: 0,
            notes: String::new(),
        }
        .into_v2();
        assert_eq!(h.model_version, 0);
        assert_eq!(h.actuators.len(), 1);
        assert_eq!(h.actuators[0].name, "gt-fuel");
        assert_eq!(h.actuators[0].hydraulics_kind, HYDRAULICS_STIFF);
        assert_eq!(h.actuators[0].mode_name(), "reference");
        assert!(h.feedback_recorded(0));
    }
}
