//! Byte layout: magic, version, header block, frames.

use bincode::config::{Configuration, Fixint, Limit, LittleEndian, NoLimit};

use super::checksum::fnv1a64;
use crate::telemetry::tick::TickRecord;

/// The first 8 bytes of every recording.
pub const MAGIC: [u8; 8] = *b"EHASREC\0";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// Bytes before the header block: magic (8), version (4), block length (4), block crc32 (4).
pub const HEADER_PREFIX_BYTES: usize = 20;
/// Bytes before each frame payload: payload length (4), payload crc32 (4).
pub const FRAME_PREFIX_BYTES: usize = 8;
/// Largest header block accepted (the configuration and fault schedule texts live in it).
pub const MAX_HEADER_LEN: usize = 4 << 20;
/// Largest frame payload accepted; a larger length field is corruption, never an allocation.
pub const MAX_FRAME_LEN: usize = 64 << 10;
/// Size of one tick frame on disk, prefix included (fixed-width encoding makes it constant):
/// 8 + 4 (variant) + 290 (the record).
pub const TICK_FRAME_BYTES: usize = 302;
/// Payload bytes of a tick frame (variant 0): the only legal length for it.
pub(crate) const TICK_PAYLOAD_BYTES: usize = TICK_FRAME_BYTES - FRAME_PREFIX_BYTES;
/// Payload bytes of a trailer frame (variant 1): the only legal length for it.
pub(crate) const TRAILER_PAYLOAD_BYTES: usize = 28;
/// Payload bytes of a fault change frame (variant 2) before its text: variant (4), tick (8),
/// text length (8).
pub(crate) const FAULT_CHANGE_FIXED_BYTES: usize = 20;

/// The bincode configuration of the format: standard, little-endian, fixed-width integers
/// (enum variant indices are u32, lengths u64, `bool` one byte, `f64` its IEEE bits).
pub fn encoding() -> Configuration<LittleEndian, Fixint, NoLimit> {
    bincode::config::standard().with_fixed_int_encoding()
}

/// The same encoding with a decode limit (bounds any allocation a length field asks for).
pub(crate) fn decoding<const N: usize>() -> Configuration<LittleEndian, Fixint, Limit<N>> {
    encoding().with_limit::<N>()
}

/// The header block: what produced the recording and the exact configuration it ran with.
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode, serde::Serialize)]
pub struct RecordingHeader {
    /// The ehas-hil version that wrote the file (`CARGO_PKG_VERSION`).
    pub ehas_hil_version: String,
    /// Plant mode: `simplified`, `reference` or `shadow`.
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
}

impl RecordingHeader {
    /// A header for a recording starting now: fills the version, the clocks and both hashes.
    pub fn new(
        plant_mode: &str,
        tick_ns: u64,
        config_toml: String,
        faults_toml: String,
        notes: String,
    ) -> RecordingHeader {
        let start_unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        RecordingHeader {
            ehas_hil_version: env!("CARGO_PKG_VERSION").to_string(),
            plant_mode: plant_mode.to_string(),
            tick_ns,
            start_monotonic_ns: crate::rt::clock::monotonic_ns(),
            start_unix_s,
            config_hash: fnv1a64(config_toml.as_bytes()),
            config_toml,
            faults_hash: fnv1a64(faults_toml.as_bytes()),
            faults_toml,
            notes,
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

/// The payload of one frame.
// A short-lived value (encoded or decoded, then unpacked); boxing the tick would allocate per
// frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode)]
pub enum FrameBody {
    /// One tick (variant 0).
    Tick(TickRecord),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_frame_size_is_constant() {
        let mut r = TickRecord::default();
        let a = bincode::encode_to_vec(FrameBody::Tick(r), encoding()).unwrap();
        r.deadline_ns = u64::MAX;
        r.command_rx.current_ma = f64::NAN;
        r.feedback.tick = u64::MAX;
        let b = bincode::encode_to_vec(FrameBody::Tick(r), encoding()).unwrap();
        assert_eq!(a.len(), b.len());
        assert_eq!(a.len() + FRAME_PREFIX_BYTES, TICK_FRAME_BYTES);
        assert!(a.len() <= MAX_FRAME_LEN);
    }

    /// The payload offsets documented in docs/recording.md "Recording".
    #[test]
    fn documented_payload_offsets() {
        let mut r = TickRecord {
            deadline_ns: 0x0102_0304_0506_0708,
            published: true,
            commands_drained: 0xAABB_CCDD,
            ..TickRecord::default()
        };
        r.rx = crate::telemetry::tick::RxKind::Rejected;
        r.command_rx.current_ma = 1.5;
        r.applied.current_ma = -2.5;
        r.feedback.tick = 77;
        r.feedback.deadline_misses = 99;
        r.cpu_ns = 0x1122_3344;
        r.fault_swap = true;
        let b = bincode::encode_to_vec(FrameBody::Tick(r), encoding()).unwrap();
        let u64_at = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        assert_eq!(&b[0..4], &[0, 0, 0, 0]);
        assert_eq!(u64_at(4), r.deadline_ns);
        assert_eq!(&b[48..52], &2u32.to_le_bytes());
        assert_eq!(b[52], 1);
        assert_eq!(&b[53..57], &0xAABB_CCDDu32.to_le_bytes());
        assert_eq!(f64_at(81), 1.5);
        assert_eq!(f64_at(113), -2.5);
        assert_eq!(u64_at(145 + 8), 77);
        assert_eq!(u64_at(145 + 136), 99);
        assert_eq!(&b[289..293], &0x1122_3344u32.to_le_bytes());
        assert_eq!(b[293], 1);
        assert_eq!(b.len(), 294);
        let t = bincode::encode_to_vec(FrameBody::End(Trailer::default()), encoding()).unwrap();
        assert_eq!(t.len(), 28);
        assert_eq!(&t[0..4], &1u32.to_le_bytes());
    }

    #[test]
    fn header_hashes() {
        let h = RecordingHeader::new(
            "simplified",
            1_000_000,
            "a = 1\n".into(),
            String::new(),
            String::new(),
        );
        assert!(h.config_hash_ok() && h.faults_hash_ok());
        assert_eq!(h.faults_hash, 0xcbf2_9ce4_8422_2325);
        assert_eq!(h.ehas_hil_version, env!("CARGO_PKG_VERSION"));
    }
}
