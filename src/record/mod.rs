//! Recordings of runs: the file format (3, and 2 and 1 read only), the writer (non-real-time drain
//! thread), the reader, the `inspect` summary and the CSV export. The byte layout is
//! documented in docs/recording.md "Recording".
//!
//! A file is a header followed by frames:
//!
//! ```text
//! magic "EHASREC\0" | u32 format version | u32 len | u32 crc32 | bincode(RecordingHeader)
//!                    (format 3: the crc32 covers the version and the block; 1, 2: the block)
//! frame:  u32 payload_len | u32 crc32(payload) | payload                 (repeated)
//! tick payload (format 3): u32 0 | PlantTick | per actuator: rx, command entry, applied
//!                          inputs, feedback entry (only for actuators whose feedback is recorded)
//!                          (format 2: the same with ABI 2's shorter entries)
//! ```
//!
//! Integers are little-endian; bincode 2.0.1 uses the standard configuration with fixed-width
//! integers ([`encoding`]), so every tick frame of a file has the same size
//! ([`RecordingHeader::tick_frame_bytes`]). The file is append-only and every prefix of a valid
//! file is readable: a reader stops at the last complete frame and says how many bytes it
//! ignored. Every reader sees [`TickFrame`]s of ABI 3 entries, whatever the format ([`v1`]
//! converts format 1, [`v2`] format 2).

mod checksum;
mod format;
mod reader;
mod summary;
mod threaded;
pub mod v1;
pub mod v2;
mod writer;

pub use checksum::{crc32, crc32_of_parts, fnv1a64, header_crc32};
pub use format::{
    encoding, tick_payload_bytes, RecordedActuator, RecordingHeader, TickFrame, Trailer,
    ACTUATOR_TICK_BYTES, FEEDBACK_ENTRY_BYTES, FORMAT_VERSION, FORMAT_VERSIONS_READ,
    FRAME_PREFIX_BYTES, HEADER_PREFIX_BYTES, MAGIC, MAX_FRAME_LEN, MAX_HEADER_LEN,
    PLANT_TICK_BYTES,
};
pub use reader::{CorruptFrame, Frames, ReadStatus, Recording};
pub use summary::{
    csv_header, export_csv, printable, summary_text, summary_text_for, ActuatorSummary, CsvColumn,
    CsvExport, CsvRow, FaultChangeInfo, OutOfOrder, RecordingSummary, CSV_COLUMNS,
};
pub use threaded::{RecorderThread, RecordingOutcome, DEFAULT_QUEUE_RECORDS, QUEUE_BYTES};
pub use v1::v1_record;
pub use writer::{Recorder, RecorderStats};

/// Errors of the recording writer and reader. Every message is one line.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// An I/O error (opening, reading, writing), with what was being done.
    #[error("{context}: {source}")]
    Io {
        /// What was being done, including the path when there is one.
        context: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The input is not a regular file (a FIFO, socket, device or directory).
    #[error("{path} is {kind}, not a regular file: a recording is read from a regular file")]
    NotRegular {
        /// The path given.
        path: String,
        /// What it is (`a FIFO`, `a directory`, ...).
        kind: &'static str,
    },
    /// The file does not start with [`MAGIC`].
    #[error(
        "not an ehas-hil recording: the file starts with {found} instead of the magic \"EHASREC\\0\""
    )]
    BadMagic {
        /// The first bytes found, escaped.
        found: String,
    },
    /// The format version is not one this build reads.
    #[error(
        "unsupported recording format version {found}: ehas-hil {} reads versions 1 to {supported}",
        env!("CARGO_PKG_VERSION")
    )]
    UnsupportedVersion {
        /// The version in the file.
        found: u32,
        /// The newest version this build reads ([`FORMAT_VERSION`]; it reads
        /// [`FORMAT_VERSIONS_READ`]).
        supported: u32,
    },
    /// The file ends inside the header.
    #[error(
        "truncated recording: the file ends at byte {len}, inside the header ({need} bytes needed)"
    )]
    TruncatedHeader {
        /// Bytes available.
        len: u64,
        /// Bytes the header needs (at least).
        need: u64,
    },
    /// The header block is damaged (length over the limit, checksum mismatch, undecodable).
    #[error("corrupt recording header: {reason}")]
    CorruptHeader {
        /// What is wrong.
        reason: String,
    },
    /// A frame is damaged; the frames before it are good.
    #[error("corrupt frame {index} at byte offset {offset}: {reason}")]
    CorruptFrame {
        /// Frame index (0-based, counting every frame including a trailer).
        index: u64,
        /// Byte offset of the frame's length field in the file.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// Encoding a value failed (not expected for the fixed-size types recorded).
    #[error("encoding a recording frame: {0}")]
    Encode(String),
    /// The recorder could not write everything: the file is readable up to its last complete
    /// frame, and `stats` says how many frames made it and how many were dropped.
    #[error(
        "recording write failed: {reason} ({} frames written, {} dropped)",
        stats.frames_written,
        stats.frames_dropped
    )]
    WriteFailed {
        /// The first error.
        reason: String,
        /// What was written.
        stats: RecorderStats,
    },
}

impl RecordError {
    pub(crate) fn io(context: impl Into<String>, source: std::io::Error) -> RecordError {
        RecordError::Io {
            context: context.into(),
            source,
        }
    }
}
