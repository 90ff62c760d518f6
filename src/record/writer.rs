//! The writer: buffered, append-only, never damages more than the tail frame.

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

use super::checksum::{crc32, header_crc32};
use super::format::{
    encode_tick, encoding, MetaFrame, RecordingHeader, TickFrame, Trailer, FORMAT_VERSION,
    FRAME_PREFIX_BYTES, MAGIC, MAX_FRAME_LEN, MAX_HEADER_LEN,
};
use super::RecordError;
use crate::telemetry::tick::{ActuatorTick, PlantTick};

/// Bytes buffered before a write to the OS (about 220 tick frames).
const BUF_CAPACITY: usize = 64 << 10;

/// What a recorder wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct RecorderStats {
    /// Tick frames written completely (accepted by the OS).
    pub frames_written: u64,
    /// Tick frames lost after a write error (every frame from the failed write on).
    pub frames_dropped: u64,
    /// Tick records dropped upstream by the real-time ring, as reported by
    /// [`Recorder::dropped_upstream`].
    pub dropped_upstream: u64,
    /// Bytes written (header, frames and trailer), as accepted by the OS.
    pub bytes: u64,
    /// Whether the trailer frame was written.
    pub trailer_written: bool,
}

/// Writes a recording. Runs on the non-real-time drain thread: [`Recorder::write`] encodes
/// into a reused 64 KiB buffer (no allocation per frame after warm-up) and writes it to the OS
/// when full.
///
/// On the first write error (disk full, EIO) the recorder fails for good: that write and every
/// later frame count as dropped ([`Recorder::dropped`]), nothing more is written (so the file
/// holds a prefix of the stream: complete frames and at most one partial frame at the tail,
/// which readers skip), and [`Recorder::finish`] returns the error with the counts.
pub struct Recorder {
    /// The header written (the actuators and which feedback is recorded shape every tick).
    header: RecordingHeader,
    out: Box<dyn Write + Send>,
    sync: Option<File>,
    path: String,
    buf: Vec<u8>,
    /// End offsets in `buf` of the tick frames it holds.
    ends: Vec<usize>,
    stats: RecorderStats,
    error: Option<String>,
    finished: bool,
}

impl Recorder {
    /// Creates `path` and writes the header to it. Refuses to overwrite an existing file
    /// (a recording is evidence: nothing is lost by accident). Fails if the header cannot be
    /// written (e.g. `/dev/full`, a full disk); a file it created is then removed, so a
    /// recording that could not start leaves no empty file behind.
    ///
    /// An existing character device (`/dev/null`, `/dev/full`) or FIFO (a pipe to another
    /// program) is opened as it is; opening a FIFO waits for its reader.
    pub fn create(path: &Path, header: &RecordingHeader) -> Result<Recorder, RecordError> {
        let name = path.display().to_string();
        let is_device = std::fs::metadata(path)
            .map(|m| {
                use std::os::unix::fs::FileTypeExt;
                m.file_type().is_char_device() || m.file_type().is_fifo()
            })
            .unwrap_or(false);
        let file = if is_device {
            std::fs::OpenOptions::new().write(true).open(path)
        } else {
            std::fs::OpenOptions::new().write(true).create_new(true).open(path)
        }
        .map_err(|e| {
            let what = if e.kind() == std::io::ErrorKind::AlreadyExists {
                format!("creating recording {name}: it exists already (not overwritten; remove it or choose another name)")
            } else {
                format!("creating recording {name}")
            };
            RecordError::io(what, e)
        })?;
        let sync = file.try_clone().ok();
        let mut r = Recorder::with_writer(Box::new(file), name, header);
        r.sync = sync;
        if let Err(e) = r.write_header(header) {
            if !is_device {
                r.finished = true; // nothing more to write on drop
                drop(r);
                let _ = std::fs::remove_file(path);
            }
            return Err(e);
        }
        Ok(r)
    }

    /// The path given to [`Recorder::create`] (`<writer>` for [`Recorder::from_writer`]).
    pub fn path(&self) -> &str {
        &self.path
    }

    /// A recorder on any writer (tests, pipes). The writer should not buffer by itself: the
    /// counts of frames written are the bytes it accepts.
    pub fn from_writer(
        out: Box<dyn Write + Send>,
        header: &RecordingHeader,
    ) -> Result<Recorder, RecordError> {
        let mut r = Recorder::with_writer(out, "<writer>".into(), header);
        r.write_header(header)?;
        Ok(r)
    }

    fn with_writer(out: Box<dyn Write + Send>, path: String, header: &RecordingHeader) -> Recorder {
        Recorder {
            header: header.clone(),
            out,
            sync: None,
            path,
            buf: Vec::with_capacity(BUF_CAPACITY + MAX_FRAME_LEN),
            ends: Vec::with_capacity(BUF_CAPACITY / 64),
            stats: RecorderStats::default(),
            error: None,
            finished: false,
        }
    }

    fn write_header(&mut self, header: &RecordingHeader) -> Result<(), RecordError> {
        header.check().map_err(RecordError::Encode)?;
        let block = bincode::encode_to_vec(header, encoding())
            .map_err(|e| RecordError::Encode(e.to_string()))?;
        if block.len() > MAX_HEADER_LEN {
            return Err(RecordError::Encode(format!(
                "the header is {} bytes, over the {MAX_HEADER_LEN}-byte limit",
                block.len()
            )));
        }
        self.buf.extend_from_slice(&MAGIC);
        self.buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        self.buf
            .extend_from_slice(&(block.len() as u32).to_le_bytes());
        self.buf
            .extend_from_slice(&header_crc32(FORMAT_VERSION, &block).to_le_bytes());
        self.buf.extend_from_slice(&block);
        self.flush_buf();
        match &self.error {
            Some(e) => Err(RecordError::Io {
                context: format!("writing the recording header to {}", self.path),
                source: io::Error::other(e.clone()),
            }),
            None => Ok(()),
        }
    }

    /// The header written.
    pub fn header(&self) -> &RecordingHeader {
        &self.header
    }

    /// Appends one tick frame: the plant's part and one part per actuator, in the header's
    /// order (the feedback entries of actuators whose feedback is not recorded are left out).
    /// After a write error this only counts the frame as dropped; a count of actuators other
    /// than the header's is an encoding error (the recorder fails).
    pub fn write(&mut self, plant: &PlantTick, actuators: &[ActuatorTick]) {
        self.push(true, |buf, h| encode_tick(buf, plant, actuators, h));
    }

    /// [`Recorder::write`] of a [`TickFrame`].
    pub fn write_frame(&mut self, f: &TickFrame) {
        self.write(&f.plant, &f.actuators);
    }

    /// Appends a fault schedule change that applies from `at_tick` (write it just before that
    /// tick's frame). It is not a tick frame: the counts of frames written and dropped are of
    /// tick frames only.
    pub fn write_fault_change(&mut self, at_tick: u64, faults_toml: &str) {
        let body = MetaFrame::FaultChange {
            at_tick,
            faults_toml: faults_toml.to_string(),
        };
        self.push(false, |buf, _| encode_meta(buf, &body));
    }

    /// Buffers one frame; after a write error it only counts dropped tick frames.
    fn push(
        &mut self,
        is_tick: bool,
        body: impl FnOnce(&mut Vec<u8>, &RecordingHeader) -> Result<(), String>,
    ) {
        if self.error.is_none() {
            match self.append(body) {
                Ok(()) => {
                    if is_tick {
                        self.ends.push(self.buf.len());
                    }
                    if self.buf.len() >= BUF_CAPACITY {
                        self.flush_buf();
                    }
                    return;
                }
                Err(e) => self.fail(e.to_string()),
            }
        }
        if is_tick {
            self.stats.frames_dropped += 1;
        }
    }

    /// Encodes a frame at the end of the buffer (length and crc patched in afterwards).
    fn append(
        &mut self,
        body: impl FnOnce(&mut Vec<u8>, &RecordingHeader) -> Result<(), String>,
    ) -> Result<(), RecordError> {
        let start = self.buf.len();
        self.buf.extend_from_slice(&[0u8; FRAME_PREFIX_BYTES]);
        let res = body(&mut self.buf, &self.header);
        let len = self.buf.len() - start - FRAME_PREFIX_BYTES;
        let res = res.map_err(RecordError::Encode).and_then(|_| {
            if len > MAX_FRAME_LEN {
                Err(RecordError::Encode(format!("frame of {len} bytes")))
            } else {
                Ok(())
            }
        });
        if res.is_err() {
            self.buf.truncate(start);
            return res;
        }
        let crc = crc32(&self.buf[start + FRAME_PREFIX_BYTES..]);
        self.buf[start..start + 4].copy_from_slice(&(len as u32).to_le_bytes());
        self.buf[start + 4..start + 8].copy_from_slice(&crc.to_le_bytes());
        Ok(())
    }

    /// Writes the buffer to the OS. On error, counts the frames that made it completely and
    /// drops the rest.
    fn flush_buf(&mut self) {
        if self.buf.is_empty() || self.error.is_some() {
            return;
        }
        let mut done = 0usize;
        let mut err = None;
        while done < self.buf.len() {
            match self.out.write(&self.buf[done..]) {
                Ok(0) => {
                    err = Some(io::Error::from(io::ErrorKind::WriteZero));
                    break;
                }
                Ok(n) => done += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    err = Some(e);
                    break;
                }
            }
        }
        if err.is_none() {
            if let Err(e) = self.out.flush() {
                err = Some(e);
            }
        }
        self.stats.bytes += done as u64;
        let complete = self.ends.iter().filter(|&&end| end <= done).count();
        self.stats.frames_written += complete as u64;
        self.stats.frames_dropped += (self.ends.len() - complete) as u64;
        self.buf.clear();
        self.ends.clear();
        if let Some(e) = err {
            self.fail(format!("writing {}: {e}", self.path));
        }
    }

    fn fail(&mut self, reason: String) {
        if self.error.is_none() {
            tracing::error!(%reason, "recording failed; later frames are counted as dropped");
            self.error = Some(reason);
        }
    }

    /// Writes buffered frames to the OS now (e.g. once a second, so a crash loses little).
    pub fn flush(&mut self) {
        self.flush_buf();
    }

    /// Records how many tick records the real-time ring dropped (the server's
    /// `records_dropped`); written in the trailer by [`Recorder::finish`].
    pub fn dropped_upstream(&mut self, n: u64) {
        self.stats.dropped_upstream = n;
    }

    /// Tick frames dropped so far because of a write error.
    pub fn dropped(&self) -> u64 {
        self.stats.frames_dropped
    }

    /// The first write error, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Counts so far (frames still in the buffer are not counted yet).
    pub fn stats(&self) -> RecorderStats {
        self.stats
    }

    /// Writes the trailer, flushes and syncs. `Err(WriteFailed)` (with the counts) if any
    /// write failed; the file is then readable up to its last complete frame.
    pub fn finish(mut self) -> Result<RecorderStats, RecordError> {
        self.finished = true;
        self.flush_buf();
        if self.error.is_none() {
            let trailer = Trailer {
                frames: self.stats.frames_written,
                dropped_upstream: self.stats.dropped_upstream,
                end_monotonic_ns: crate::rt::clock::monotonic_ns(),
            };
            match self.append(|buf, _| encode_meta(buf, &MetaFrame::End(trailer))) {
                Ok(()) => {
                    self.flush_buf();
                    self.stats.trailer_written = self.error.is_none();
                }
                Err(e) => self.fail(e.to_string()),
            }
        }
        if self.error.is_none() {
            if let Some(f) = &self.sync {
                // EINVAL: a file that cannot be synced (a pipe, a character device)
                match f.sync_data() {
                    Err(e) if e.raw_os_error() != Some(libc::EINVAL) => {
                        self.fail(format!("syncing {}: {e}", self.path))
                    }
                    _ => {}
                }
            }
        }
        match self.error.take() {
            None => Ok(self.stats),
            Some(reason) => Err(RecordError::WriteFailed {
                reason,
                stats: self.stats,
            }),
        }
    }
}

/// Appends a trailer or fault change payload.
fn encode_meta(buf: &mut Vec<u8>, m: &MetaFrame) -> Result<(), String> {
    bincode::encode_into_std_write(m, buf, encoding())
        .map(|_| ())
        .map_err(|e| e.to_string())
}

impl Drop for Recorder {
    /// A recorder dropped without [`Recorder::finish`] still writes its buffered frames (no
    /// trailer), so the file stays readable.
    fn drop(&mut self) {
        if !self.finished {
            self.flush_buf();
        }
    }
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("stats", &self.stats)
            .field("error", &self.error)
            .finish()
    }
}
