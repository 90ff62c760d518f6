//! Byte layout of format 3: magic, version, header block, frames. Formats 1 and 2 (read only)
//! are in [`super::v1`] and [`super::v2`].

use bincode::config::{Configuration, Fixint, Limit, LittleEndian, NoLimit};

use super::checksum::fnv1a64;
use crate::telemetry::tick::{ActuatorTick, PlantTick, RxKind};
use crate::wire::frame::{
    ActuatorDescription, CommandEntry, FeedbackEntry, PlantDescription, HYDRAULICS_ALGEBRAIC,
    HYDRAULICS_STIFF, MAX_ACTUATORS, MECHANICS_RIGID_PISTON, MODE_REFERENCE, MODE_SHADOW,
    MODE_SIMPLIFIED,
};

/// The first 8 bytes of every recording.
pub const MAGIC: [u8; 8] = *b"EHASREC\0";
/// The format version this build writes (3: the ABI 3 entries).
pub const FORMAT_VERSION: u32 = 3;
/// Every format version this build reads.
pub const FORMAT_VERSIONS_READ: [u32; 3] = [1, 2, 3];
/// Bytes before the header block: magic (8), version (4), block length (4), block crc32 (4).
pub const HEADER_PREFIX_BYTES: usize = 20;
/// Bytes before each frame payload: payload length (4), payload crc32 (4).
pub const FRAME_PREFIX_BYTES: usize = 8;
/// Largest header block accepted (the configuration and fault schedule texts live in it).
pub const MAX_HEADER_LEN: usize = 4 << 20;
/// Largest frame payload accepted; a larger length field is corruption, never an allocation.
/// (A tick of [`MAX_ACTUATORS`] actuators, every feedback recorded, is 15 774 bytes.)
pub const MAX_FRAME_LEN: usize = 64 << 10;
/// Bytes of the [`PlantTick`] in a tick frame (fixed-width encoding makes it constant).
pub const PLANT_TICK_BYTES: usize = 154;
/// Bytes of one actuator's part of a tick frame when its feedback is recorded
/// ([`ActuatorTick`]: rx 4, command entry 80, applied inputs 32, feedback entry 128).
pub const ACTUATOR_TICK_BYTES: usize = 244;
/// Bytes of a feedback entry, left out for an actuator whose feedback is not recorded.
pub const FEEDBACK_ENTRY_BYTES: usize = 128;
/// Payload bytes of a trailer frame (variant 1): the only legal length for it.
pub(crate) const TRAILER_PAYLOAD_BYTES: usize = 28;
/// Payload bytes of a fault change frame (variant 2) before its text: variant (4), tick (8),
/// text length (8).
pub(crate) const FAULT_CHANGE_FIXED_BYTES: usize = 20;

/// Payload bytes of a format-3 tick frame (variant 0) of `actuators` actuators, `recorded` of
/// them with their feedback: the only legal length for a tick frame of that file (format 2:
/// [`super::v2::tick_payload_bytes_v2`]).
pub const fn tick_payload_bytes(actuators: usize, recorded: usize) -> usize {
    4 + PLANT_TICK_BYTES
        + actuators * (ACTUATOR_TICK_BYTES - FEEDBACK_ENTRY_BYTES)
        + recorded * FEEDBACK_ENTRY_BYTES
}

/// The bincode configuration of the format: standard, little-endian, fixed-width integers
/// (enum variant indices are u32, lengths u64, `bool` one byte, `f64` its IEEE bits).
pub fn encoding() -> Configuration<LittleEndian, Fixint, NoLimit> {
    bincode::config::standard().with_fixed_int_encoding()
}

/// The same encoding with a decode limit (bounds any allocation a length field asks for).
pub(crate) fn decoding<const N: usize>() -> Configuration<LittleEndian, Fixint, Limit<N>> {
    encoding().with_limit::<N>()
}

/// One actuator as a recording names it: what the plant described at start-up, and whether
/// its feedback entries are in the tick frames.
#[derive(
    Debug, Clone, PartialEq, Eq, Default, bincode::Encode, bincode::Decode, serde::Serialize,
)]
pub struct RecordedActuator {
    /// The actuator's name (its index is its place in the header's list).
    pub name: String,
    /// `VALVE_*` code (`crate::wire::frame`).
    pub valve_kind: u32,
    /// `HYDRAULICS_*` code of the model that is the plant.
    pub hydraulics_kind: u32,
    /// `MECHANICS_*` code.
    pub mechanics_kind: u32,
    /// `MODE_*` code.
    pub mode: u32,
    /// Whether this actuator's feedback entry is recorded in every tick frame (its command,
    /// applied inputs and `rx` always are: replay needs them).
    pub feedback_recorded: bool,
}

impl RecordedActuator {
    /// From the plant's description of the actuator.
    pub fn from_description(d: &ActuatorDescription, feedback_recorded: bool) -> Self {
        RecordedActuator {
            name: d.name_str().unwrap_or("").to_string(),
            valve_kind: d.valve_kind,
            hydraulics_kind: d.hydraulics_kind,
            mechanics_kind: d.mechanics_kind,
            mode: d.mode,
            feedback_recorded,
        }
    }

    /// Every actuator of `d`; the feedback of all of them recorded (`subset` `None`) or only
    /// of those named in `subset`. An unknown name is an error naming the actuators there are.
    pub fn select(
        d: &PlantDescription,
        subset: Option<&[String]>,
    ) -> Result<Vec<RecordedActuator>, String> {
        let n = (d.count as usize).min(MAX_ACTUATORS);
        let all: Vec<&ActuatorDescription> = d.actuators[..n].iter().collect();
        if let Some(names) = subset {
            for s in names {
                if d.index_of(s).is_none() {
                    let known: Vec<&str> =
                        all.iter().map(|a| a.name_str().unwrap_or("?")).collect();
                    return Err(format!(
                        "--record-actuators: no actuator named {s:?} (the plant has {})",
                        known.join(", ")
                    ));
                }
            }
        }
        Ok(all
            .iter()
            .map(|a| {
                let on = subset
                    .is_none_or(|names| names.iter().any(|s| Some(s.as_str()) == a.name_str()));
                RecordedActuator::from_description(a, on)
            })
            .collect())
    }

    /// `proportional`, ... (`kind N` for a code this build does not know).
    pub fn valve_kind_name(&self) -> String {
        match crate::model::ValveKind::from_code(self.valve_kind) {
            Some(k) => k.as_str().into(),
            None => format!("kind {}", self.valve_kind),
        }
    }

    /// `algebraic` or `stiff` (`kind N` otherwise).
    pub fn hydraulics_kind_name(&self) -> String {
        match self.hydraulics_kind {
            HYDRAULICS_ALGEBRAIC => "algebraic".into(),
            HYDRAULICS_STIFF => "stiff".into(),
            k => format!("kind {k}"),
        }
    }

    /// `rigid_piston` (`kind N` otherwise).
    pub fn mechanics_kind_name(&self) -> String {
        match self.mechanics_kind {
            MECHANICS_RIGID_PISTON => "rigid_piston".into(),
            k => format!("kind {k}"),
        }
    }

    /// `simplified`, `reference` or `shadow` (`mode N` otherwise).
    pub fn mode_name(&self) -> String {
        match self.mode {
            MODE_SIMPLIFIED => "simplified".into(),
            MODE_REFERENCE => "reference".into(),
            MODE_SHADOW => "shadow".into(),
            k => format!("mode {k}"),
        }
    }
}

/// The header block: what produced the recording, the model version, the exact configuration
/// it ran with and the actuators (with which of them have their feedback recorded).
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode, serde::Serialize)]
pub struct RecordingHeader {
    /// The ehas-hil version that wrote the file (`CARGO_PKG_VERSION`).
    pub ehas_hil_version: String,
    /// The model version that made it ([`crate::model::version::MODEL_VERSION`]); 0 for a
    /// format-1 file (it does not say).
    pub model_version: u32,
    /// Plant mode of the run (`--model`): `simplified`, `reference` or `shadow`; each
    /// actuator's own mode is in `actuators`.
    pub plant_mode: String,
    /// Tick period, ns.
    pub tick_ns: u64,
    /// CLOCK_MONOTONIC when the recording started, ns (the frames' time stamps use this clock).
    pub start_monotonic_ns: u64,
    /// Wall-clock time when the recording started, Unix seconds.
    pub start_unix_s: f64,
    /// The full resolved configuration (`HilConfig::to_toml`), loadable again.
    pub config_toml: String,
    /// FNV-1a 64 of the bytes of `config_toml`.
    pub config_hash: u64,
    /// The fault schedule TOML (empty when none).
    pub faults_toml: String,
    /// FNV-1a 64 of the bytes of `faults_toml`.
    pub faults_hash: u64,
    /// Free-form notes (command line, operator, rig).
    pub notes: String,
    /// The plant's actuators in its order (the order of the entries of every tick frame).
    pub actuators: Vec<RecordedActuator>,
}

impl RecordingHeader {
    /// A header for a recording starting now: fills the versions, the clocks and both hashes.
    /// `actuators` as [`RecordedActuator::select`] gives them.
    pub fn new(
        plant_mode: &str,
        tick_ns: u64,
        config_toml: String,
        faults_toml: String,
        notes: String,
        actuators: Vec<RecordedActuator>,
    ) -> RecordingHeader {
        let start_unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        RecordingHeader {
            ehas_hil_version: env!("CARGO_PKG_VERSION").to_string(),
            model_version: crate::model::version::MODEL_VERSION,
            plant_mode: plant_mode.to_string(),
            tick_ns,
            start_monotonic_ns: crate::rt::clock::monotonic_ns(),
            start_unix_s,
            config_hash: fnv1a64(config_toml.as_bytes()),
            config_toml,
            faults_hash: fnv1a64(faults_toml.as_bytes()),
            faults_toml,
            notes,
            actuators,
        }
    }

    /// Whether `config_hash` is the hash of `config_toml`.
    pub fn config_hash_ok(&self) -> bool {
        fnv1a64(self.config_toml.as_bytes()) == self.config_hash
    }

    /// Whether `faults_hash` is the hash of `faults_toml`.
    pub fn faults_hash_ok(&self) -> bool {
        fnv1a64(self.faults_toml.as_bytes()) == self.faults_hash
    }

    /// The recorded configuration, validated again (for replay).
    pub fn config(&self) -> Result<crate::config::HilConfig, crate::config::ConfigError> {
        let file = "<recording header>";
        let table = crate::config::parse_toml(file, &self.config_toml)?;
        crate::config::HilConfig::from_table(file, &table, &Default::default())
    }

    /// Whether actuator `i` has its feedback recorded.
    pub fn feedback_recorded(&self, i: usize) -> bool {
        self.actuators.get(i).is_some_and(|a| a.feedback_recorded)
    }

    /// The index of the actuator called `name`.
    pub fn actuator_index(&self, name: &str) -> Option<usize> {
        self.actuators.iter().position(|a| a.name == name)
    }

    /// Actuators whose feedback is recorded.
    pub fn recorded_count(&self) -> usize {
        self.actuators
            .iter()
            .filter(|a| a.feedback_recorded)
            .count()
    }

    /// Bytes of one format-3 tick frame of this recording on disk, prefix included.
    pub fn tick_frame_bytes(&self) -> usize {
        FRAME_PREFIX_BYTES + tick_payload_bytes(self.actuators.len(), self.recorded_count())
    }

    /// Why the writer cannot write frames for this header, if it cannot.
    pub(crate) fn check(&self) -> Result<(), String> {
        if self.actuators.is_empty() || self.actuators.len() > MAX_ACTUATORS {
            return Err(format!(
                "a recording names 1 to {MAX_ACTUATORS} actuators, this header {}",
                self.actuators.len()
            ));
        }
        Ok(())
    }
}

/// End-of-recording counters, written as the last frame by [`super::Recorder::finish`] when
/// every frame before it was written. A file without one was cut short (or its writer
/// failed); readers do not need it.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, bincode::Encode, bincode::Decode, serde::Serialize,
)]
pub struct Trailer {
    /// Tick frames written before the trailer.
    pub frames: u64,
    /// Tick records lost before the recorder saw them: dropped by the real-time ring, or by
    /// the writer queue of [`super::RecorderThread`] when the disk was too slow.
    pub dropped_upstream: u64,
    /// CLOCK_MONOTONIC at the end, ns.
    pub end_monotonic_ns: u64,
}

/// One tick of the whole plant as a recording holds it: the plant's part and one part per
/// actuator in the plant's order (what [`super::Recording`] yields for every format; a
/// format-1 file is a plant of one actuator). The feedback entry of an actuator whose feedback
/// is not recorded ([`RecordingHeader::feedback_recorded`]) is all zero.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickFrame {
    /// Timing, what arrived, the command and feedback headers.
    pub plant: PlantTick,
    /// One part per actuator.
    pub actuators: Vec<ActuatorTick>,
}

/// The frames that are not ticks, by their variant index (0 is the tick, encoded by hand:
/// its length depends on the header).
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode)]
pub(crate) enum MetaFrame {
    /// Placeholder of variant 0 (a tick frame is never decoded through this type).
    Tick,
    /// The end-of-recording counters (variant 1).
    End(Trailer),
    /// The fault schedule changed while running (variant 2): from tick `at_tick` on, the
    /// schedule is `faults_toml` (empty: no faults). Written just before that tick's frame.
    FaultChange {
        /// First tick the new schedule applies to.
        at_tick: u64,
        /// The new schedule, as `FaultSchedule::to_toml` writes it.
        faults_toml: String,
    },
}

/// Appends the payload of a format-3 tick frame: variant 0, the plant tick, then per actuator
/// `rx`, command entry, applied inputs and (when `recorded[i]`) the feedback entry.
pub(crate) fn encode_tick(
    out: &mut Vec<u8>,
    plant: &PlantTick,
    actuators: &[ActuatorTick],
    header: &RecordingHeader,
) -> Result<(), String> {
    if actuators.len() != header.actuators.len() {
        return Err(format!(
            "a tick of {} actuators for a recording of {}",
            actuators.len(),
            header.actuators.len()
        ));
    }
    let e =
        |r: Result<usize, bincode::error::EncodeError>| r.map(|_| ()).map_err(|e| e.to_string());
    e(bincode::encode_into_std_write(0u32, out, encoding()))?;
    e(bincode::encode_into_std_write(plant, out, encoding()))?;
    for (a, d) in actuators.iter().zip(&header.actuators) {
        e(bincode::encode_into_std_write(a.rx, out, encoding()))?;
        e(bincode::encode_into_std_write(a.command, out, encoding()))?;
        e(bincode::encode_into_std_write(a.applied, out, encoding()))?;
        if d.feedback_recorded {
            e(bincode::encode_into_std_write(a.feedback, out, encoding()))?;
        }
    }
    Ok(())
}

/// Decodes one value from the front of `b`, advancing it.
pub(crate) fn take<T: bincode::Decode<()>>(b: &mut &[u8]) -> Result<T, String> {
    let (v, used) = bincode::decode_from_slice::<T, _>(b, decoding::<MAX_FRAME_LEN>())
        .map_err(|e| e.to_string())?;
    *b = &b[used..];
    Ok(v)
}

/// Decodes a format-3 tick payload (variant 0 included) into `frame`.
pub(crate) fn decode_tick(
    payload: &[u8],
    header: &RecordingHeader,
    frame: &mut TickFrame,
) -> Result<(), String> {
    let mut b = payload;
    let variant: u32 = take(&mut b)?;
    if variant != 0 {
        return Err(format!("variant {variant} is not a tick"));
    }
    frame.plant = take(&mut b)?;
    frame.actuators.clear();
    for d in &header.actuators {
        let rx: RxKind = take(&mut b)?;
        let command: CommandEntry = take(&mut b)?;
        let applied = take(&mut b)?;
        let feedback: FeedbackEntry = if d.feedback_recorded {
            take(&mut b)?
        } else {
            FeedbackEntry::default()
        };
        frame.actuators.push(ActuatorTick {
            rx,
            command,
            applied,
            feedback,
        });
    }
    if !b.is_empty() {
        return Err(format!("{} unused payload bytes", b.len()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(n: usize, recorded: &[usize]) -> RecordingHeader {
        let actuators = (0..n)
            .map(|i| RecordedActuator {
                name: format!("a{i}"),
                feedback_recorded: recorded.contains(&i),
                ..RecordedActuator::default()
            })
            .collect();
        RecordingHeader::new(
            "simplified",
            1_000_000,
            "a = 1\n".into(),
            String::new(),
            String::new(),
            actuators,
        )
    }

    /// The sizes of the contract types in the format: a change of any of them is a new format
    /// version (old files would no longer decode).
    #[test]
    fn part_sizes_are_the_documented_ones() {
        let size = |v: Vec<u8>| v.len();
        let enc = |x: &dyn Fn(&mut Vec<u8>)| {
            let mut v = Vec::new();
            x(&mut v);
            size(v)
        };
        assert_eq!(
            enc(&|v| {
                bincode::encode_into_std_write(PlantTick::default(), v, encoding()).unwrap();
            }),
            PLANT_TICK_BYTES
        );
        assert_eq!(
            enc(&|v| {
                bincode::encode_into_std_write(ActuatorTick::default(), v, encoding()).unwrap();
            }),
            ACTUATOR_TICK_BYTES
        );
        assert_eq!(
            enc(&|v| {
                bincode::encode_into_std_write(FeedbackEntry::default(), v, encoding()).unwrap();
            }),
            FEEDBACK_ENTRY_BYTES
        );
        assert!(tick_payload_bytes(MAX_ACTUATORS, MAX_ACTUATORS) <= MAX_FRAME_LEN);
        assert_eq!(tick_payload_bytes(MAX_ACTUATORS, MAX_ACTUATORS), 15_774);
        let t = bincode::encode_to_vec(MetaFrame::End(Trailer::default()), encoding()).unwrap();
        assert_eq!(t.len(), TRAILER_PAYLOAD_BYTES);
        assert_eq!(&t[0..4], &1u32.to_le_bytes());
        let f = bincode::encode_to_vec(
            MetaFrame::FaultChange {
                at_tick: 3,
                faults_toml: "x".into(),
            },
            encoding(),
        )
        .unwrap();
        assert_eq!(f.len(), FAULT_CHANGE_FIXED_BYTES + 1);
    }

    /// The payload offsets documented in docs/recording.md "Frames".
    #[test]
    fn documented_payload_offsets() {
        let h = header(3, &[0, 2]);
        let mut plant = PlantTick {
            deadline_ns: 0x0102_0304_0506_0708,
            rx: RxKind::Rejected,
            published: true,
            commands_drained: 0xAABB_CCDD,
            cpu_ns: 0x1122_3344,
            fault_swap: true,
            ..PlantTick::default()
        };
        plant.command.sequence = 55;
        plant.feedback.tick = 77;
        plant.feedback.deadline_misses = 99;
        plant.feedback.count = 3;
        let mut acts = [ActuatorTick::default(); 3];
        for (i, a) in acts.iter_mut().enumerate() {
            a.rx = RxKind::Applied;
            a.command.current_ma = 1.5 + i as f64;
            a.applied.current_ma = -2.5 - i as f64;
            a.feedback.position_m = 0.25 + i as f64;
            a.feedback.commands_rejected = 10 + i as u64;
            a.command.lever_input_m = 0.003 * (i + 1) as f64;
            a.command.pwm_phase = 0.5;
            a.feedback.valve_opening_1 = -0.75;
            a.feedback.valve_opening_2 = 0.125;
            a.feedback.rod_position_m = 0.5 + i as f64;
        }
        let mut b = Vec::new();
        encode_tick(&mut b, &plant, &acts, &h).unwrap();
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let u64_at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        assert_eq!(u32_at(0), 0);
        assert_eq!(u64_at(4), plant.deadline_ns);
        assert_eq!(u32_at(48), 2);
        assert_eq!(b[52], 1);
        assert_eq!(u32_at(53), 0xAABB_CCDD);
        assert_eq!(u32_at(57), 0x1122_3344);
        assert_eq!(b[61], 1);
        assert_eq!(u64_at(62 + 8), 55);
        assert_eq!(u64_at(94 + 8), 77);
        assert_eq!(u64_at(94 + 48), 99);
        assert_eq!(u32_at(94 + 56), 3);
        // actuator 0 at 158 (recorded: 244 bytes), 1 at 402 (not: 116), 2 at 518
        for (i, start) in [(0usize, 158usize), (1, 402), (2, 518)] {
            assert_eq!(u32_at(start), 1, "actuator {i} rx");
            assert_eq!(f64_at(start + 4 + 8), 1.5 + i as f64);
            assert_eq!(f64_at(start + 4 + 64), 0.003 * (i + 1) as f64);
            assert_eq!(f64_at(start + 4 + 72), 0.5);
            assert_eq!(f64_at(start + 84), -2.5 - i as f64);
            if i != 1 {
                assert_eq!(f64_at(start + 116 + 8), 0.25 + i as f64);
                assert_eq!(u64_at(start + 116 + 88), 10 + i as u64);
                assert_eq!(f64_at(start + 116 + 96), -0.75);
                assert_eq!(f64_at(start + 116 + 104), 0.125);
                assert_eq!(f64_at(start + 116 + 112), 0.5 + i as f64);
                assert_eq!(u64_at(start + 116 + 120), 0);
            }
        }
        assert_eq!(b.len(), 518 + 244);
    }

    #[test]
    fn a_tick_round_trips_with_a_subset_and_has_the_fixed_length() {
        let h = header(3, &[0, 2]);
        let mut plant = PlantTick {
            deadline_ns: u64::MAX,
            fault_swap: true,
            ..PlantTick::default()
        };
        plant.feedback.tick = 7;
        let acts: Vec<ActuatorTick> = (0..3)
            .map(|i| {
                let mut a = ActuatorTick {
                    rx: RxKind::Applied,
                    ..ActuatorTick::default()
                };
                a.command.current_ma = i as f64 + 0.5;
                a.applied.load_n = -(i as f64);
                a.feedback.position_m = f64::from_bits(0x7ff8_0000_0000_0001); // a NaN payload
                a.feedback.commands_rejected = i;
                a
            })
            .collect();
        let mut buf = Vec::new();
        encode_tick(&mut buf, &plant, &acts, &h).unwrap();
        assert_eq!(buf.len(), tick_payload_bytes(3, 2));
        assert_eq!(buf.len() + FRAME_PREFIX_BYTES, h.tick_frame_bytes());
        let mut back = TickFrame::default();
        decode_tick(&buf, &h, &mut back).unwrap();
        assert_eq!(back.plant, plant);
        for (i, (a, b)) in acts.iter().zip(&back.actuators).enumerate() {
            assert_eq!((a.rx, a.command, a.applied), (b.rx, b.command, b.applied));
            if i == 1 {
                assert_eq!(b.feedback, FeedbackEntry::default(), "not recorded");
            } else {
                assert_eq!(b.feedback.position_m.to_bits(), 0x7ff8_0000_0000_0001);
                assert_eq!(b.feedback.commands_rejected, i as u64);
            }
        }
        // a header of another subset does not decode it
        assert!(decode_tick(&buf, &header(3, &[0]), &mut back).is_err());
        assert!(encode_tick(&mut buf, &plant, &acts[..2], &h).is_err());
    }

    #[test]
    fn header_hashes_and_model_version() {
        let h = header(1, &[0]);
        assert!(h.config_hash_ok() && h.faults_hash_ok());
        assert_eq!(h.faults_hash, 0xcbf2_9ce4_8422_2325);
        assert_eq!(h.ehas_hil_version, env!("CARGO_PKG_VERSION"));
        assert_eq!(h.model_version, crate::model::version::MODEL_VERSION);
        assert!(h.check().is_ok());
        assert!(header(0, &[]).check().is_err());
    }

    #[test]
    fn select_a_subset_by_name() {
        let mut d = PlantDescription {
            count: 3,
            ..PlantDescription::default()
        };
        for (i, n) in ["fmv", "vsv", "rudder"].iter().enumerate() {
            d.actuators[i].set_name(n).unwrap();
        }
        let all = RecordedActuator::select(&d, None).unwrap();
        assert!(all.iter().all(|a| a.feedback_recorded));
        let sub = RecordedActuator::select(&d, Some(&["rudder".to_string()])).unwrap();
        assert_eq!(
            sub.iter().map(|a| a.feedback_recorded).collect::<Vec<_>>(),
            [false, false, true]
        );
        let err = RecordedActuator::select(&d, Some(&["vvs".to_string()])).unwrap_err();
        assert!(
            err.contains("\"vvs\"") && err.contains("fmv, vsv, rudder"),
            "{err}"
        );
    }
}
