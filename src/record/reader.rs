//! The reader: validates the header, then yields frames until the end, a cut or a bad frame.

use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::Path;

use super::checksum::{crc32, header_crc32};
use super::format::{
    decode_tick, decoding, tick_payload_bytes, MetaFrame, RecordingHeader, TickFrame, Trailer,
    FAULT_CHANGE_FIXED_BYTES, FORMAT_VERSION, FORMAT_VERSIONS_READ, FRAME_PREFIX_BYTES,
    HEADER_PREFIX_BYTES, MAGIC, MAX_FRAME_LEN, MAX_HEADER_LEN, TRAILER_PAYLOAD_BYTES,
};
use super::v1::{self, FrameBodyV1, RecordingHeaderV1, TICK_PAYLOAD_BYTES_V1};
use super::v2::{decode_tick_v2, tick_payload_bytes_v2};
use super::RecordError;
use crate::wire::frame::MAX_ACTUATORS;

/// Where and why reading stopped early on a damaged frame.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct CorruptFrame {
    /// Frame index (0-based, every frame counted).
    pub index: u64,
    /// Byte offset of the frame in the file.
    pub offset: u64,
    /// What is wrong.
    pub reason: String,
}

/// How far reading got. Final once the frame iterator has ended.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ReadStatus {
    /// Tick frames read so far.
    pub frames: u64,
    /// Bytes of the header and of the good frames.
    pub bytes_read: u64,
    /// The file ends inside a frame (the partial frame is ignored).
    pub truncated: bool,
    /// Bytes after the last good frame that were not used (a partial frame, or everything
    /// from a corrupt frame on).
    pub bytes_ignored: u64,
    /// The frame that stopped reading, if one was damaged.
    pub corrupt: Option<CorruptFrame>,
    /// The trailer, if the writer finished cleanly.
    pub trailer: Option<Trailer>,
    /// Fault schedule changes read so far and not yet taken: `(at_tick, schedule TOML)`.
    pub fault_changes: Vec<(u64, String)>,
    /// Every fault schedule change read so far (kept for summaries).
    pub fault_changes_seen: u64,
    /// Whether the end was reached (cleanly, at a cut or at a bad frame).
    pub done: bool,
}

/// An open recording of any format this build reads: the header (format 1 converted to the
/// shape of formats 2 and 3), then frames on demand, each a [`TickFrame`] of ABI 3 entries
/// (format 1 and 2 converted, see [`super::v1`] and [`super::v2`]).
pub struct Recording {
    header: RecordingHeader,
    format_version: u32,
    /// The only legal payload length of a tick frame of this file.
    tick_payload: usize,
    src: Box<dyn Read + Send>,
    next_index: u64,
    status: ReadStatus,
    buf: Vec<u8>,
}

/// Reads until `buf` is full or the source ends; returns the bytes read.
fn read_full(src: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match src.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn escape(bytes: &[u8]) -> String {
    format!("\"{}\"", bytes.escape_ascii())
}

/// Whether a frame the file ends inside could be a real one cut short: tick and trailer
/// frames have one fixed length each, a fault change `FAULT_CHANGE_FIXED_BYTES` plus its text.
/// `head` is the part of the payload that is there. `Some(reason)` when the declared length
/// cannot be right (a damaged length field, not a cut).
fn illegal_partial(len: usize, head: &[u8], tick_payload: usize) -> Option<String> {
    if head.len() < 4 {
        // the kind is not known yet: any length some kind can have
        return (len != tick_payload
            && len != TRAILER_PAYLOAD_BYTES
            && len < FAULT_CHANGE_FIXED_BYTES)
            .then(|| format!("declared payload length {len} is not the length of any frame kind"));
    }
    let fixed = |kind: &str, want: usize| {
        (len != want).then(|| {
            format!(
                "declared payload length {len} for a {kind} frame, which is always {want} bytes"
            )
        })
    };
    match u32_at(head, 0) {
        0 => fixed("tick", tick_payload),
        1 => fixed("trailer", TRAILER_PAYLOAD_BYTES),
        2 if len < FAULT_CHANGE_FIXED_BYTES => Some(format!(
            "declared payload length {len} for a fault change frame, which needs at least {FAULT_CHANGE_FIXED_BYTES} bytes"
        )),
        2 if head.len() >= FAULT_CHANGE_FIXED_BYTES => {
            let text = u64::from_le_bytes(head[12..20].try_into().unwrap_or([0xFF; 8]));
            let want = (FAULT_CHANGE_FIXED_BYTES as u64).saturating_add(text);
            (want != len as u64).then(|| {
                format!("declared payload length {len} for a fault change frame whose text needs {want} bytes")
            })
        }
        2 => None,
        v => Some(format!("unknown frame kind {v} (declared payload length {len})")),
    }
}

/// What a file type is, for an error message.
pub(crate) fn file_kind(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// Opens `path` for reading if it is a regular file. Opened non-blocking (so a FIFO does not
/// block the open), checked on the open descriptor (no race with a rename), then switched back
/// to blocking reads.
fn open_regular(path: &Path) -> Result<File, RecordError> {
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::OpenOptionsExt;
    let name = path.display().to_string();
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| RecordError::io(format!("opening {name}"), e))?;
    let t = file
        .metadata()
        .map_err(|e| RecordError::io(format!("opening {name}"), e))?
        .file_type();
    if !t.is_file() {
        return Err(RecordError::NotRegular {
            path: name,
            kind: file_kind(t),
        });
    }
    // SAFETY: fcntl on a descriptor this function owns; no memory is passed.
    let fd = file.as_raw_fd();
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 || unsafe { libc::fcntl(fd, libc::F_SETFL, flags & !libc::O_NONBLOCK) } < 0 {
        return Err(RecordError::io(
            format!("opening {name}"),
            io::Error::last_os_error(),
        ));
    }
    Ok(file)
}

impl Recording {
    /// Opens a file and reads its header.
    ///
    /// Only a regular file is read: a FIFO, socket, device or directory is refused with
    /// [`RecordError::NotRegular`] (a FIFO would block the reader until someone writes to it).
    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        let name = path.display().to_string();
        let file = open_regular(path)?;
        Recording::from_reader(Box::new(BufReader::with_capacity(64 << 10, file))).map_err(|e| {
            match e {
                RecordError::Io { context, source } => RecordError::Io {
                    context: format!("{context} in {name}"),
                    source,
                },
                e => e,
            }
        })
    }

    /// Reads the header from any source.
    pub fn from_reader(mut src: Box<dyn Read + Send>) -> Result<Recording, RecordError> {
        let mut pre = [0u8; HEADER_PREFIX_BYTES];
        let n = read_full(&mut *src, &mut pre)
            .map_err(|e| RecordError::io("reading the recording header", e))?;
        let m = n.min(MAGIC.len());
        if pre[..m] != MAGIC[..m] || n == 0 {
            return Err(if n == 0 {
                RecordError::TruncatedHeader {
                    len: 0,
                    need: HEADER_PREFIX_BYTES as u64,
                }
            } else {
                RecordError::BadMagic {
                    found: escape(&pre[..m]),
                }
            });
        }
        let version = if n >= 12 { u32_at(&pre, 8) } else { 0 };
        if n >= 12 && !FORMAT_VERSIONS_READ.contains(&version) {
            return Err(RecordError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        if n < HEADER_PREFIX_BYTES {
            return Err(RecordError::TruncatedHeader {
                len: n as u64,
                need: HEADER_PREFIX_BYTES as u64,
            });
        }
        let len = u32_at(&pre, 12) as usize;
        let crc = u32_at(&pre, 16);
        if len > MAX_HEADER_LEN {
            return Err(RecordError::CorruptHeader {
                reason: format!("header length {len} exceeds the {MAX_HEADER_LEN}-byte limit"),
            });
        }
        // read_to_end on a bounded `take` grows with the data, so a corrupt length on a short
        // file allocates no more than the file holds.
        let mut block = Vec::new();
        (&mut src)
            .take(len as u64)
            .read_to_end(&mut block)
            .map_err(|e| RecordError::io("reading the recording header", e))?;
        if block.len() < len {
            return Err(RecordError::TruncatedHeader {
                len: (HEADER_PREFIX_BYTES + block.len()) as u64,
                need: (HEADER_PREFIX_BYTES + len) as u64,
            });
        }
        let actual = header_crc32(version, &block);
        if actual != crc {
            return Err(RecordError::CorruptHeader {
                reason: format!("checksum mismatch (stored {crc:#010x}, computed {actual:#010x})"),
            });
        }
        let header = match decode_header(version, &block, len) {
            Ok(h) => h,
            Err(reason) => return Err(RecordError::CorruptHeader { reason }),
        };
        let (n, recorded) = (header.actuators.len(), header.recorded_count());
        let tick_payload = match version {
            1 => TICK_PAYLOAD_BYTES_V1,
            2 => tick_payload_bytes_v2(n, recorded),
            _ => tick_payload_bytes(n, recorded),
        };
        Ok(Recording {
            header,
            format_version: version,
            tick_payload,
            src,
            next_index: 0,
            status: ReadStatus {
                bytes_read: (HEADER_PREFIX_BYTES + len) as u64,
                ..ReadStatus::default()
            },
            buf: Vec::with_capacity(1024),
        })
    }

    /// The header (of a format-1 file: converted, see [`super::v1`]).
    pub fn header(&self) -> &RecordingHeader {
        &self.header
    }

    /// The format version of the file (1, 2 or 3).
    pub fn format_version(&self) -> u32 {
        self.format_version
    }

    /// How far reading got (final once [`Recording::frames`] has ended).
    pub fn status(&self) -> &ReadStatus {
        &self.status
    }

    /// Takes the fault schedule changes read so far (each was written just before the frame of
    /// its `at_tick`, so after reading frame `k` every change with `at_tick <= k` is here).
    pub fn take_fault_changes(&mut self) -> Vec<(u64, String)> {
        std::mem::take(&mut self.status.fault_changes)
    }

    /// The next tick frame (`None` at the end); fault changes before it are collected.
    pub fn next_tick(&mut self) -> Option<Result<TickFrame, RecordError>> {
        let mut f = TickFrame::default();
        self.next_frame(&mut f).map(|r| r.map(|()| f))
    }

    /// The next tick frame into `frame` (its buffers reused): `None` at the end.
    pub fn next_tick_into(&mut self, frame: &mut TickFrame) -> Option<Result<(), RecordError>> {
        self.next_frame(frame)
    }

    /// The tick frames from where reading is. Ends at the end of the file, silently at a cut
    /// (see [`ReadStatus::truncated`]), or after yielding one error (I/O or a corrupt frame).
    pub fn frames(&mut self) -> Frames<'_> {
        Frames { rec: self }
    }

    /// All remaining tick frames; an error if a frame is corrupt or the source fails.
    pub fn read_all(&mut self) -> Result<Vec<TickFrame>, RecordError> {
        self.frames().collect()
    }

    /// Counts what is left after a stop (bounded memory: streamed into a sink).
    fn ignore_rest(&mut self, already: u64) {
        let rest = io::copy(&mut self.src, &mut io::sink()).unwrap_or(0);
        self.status.bytes_ignored = already + rest;
        self.status.done = true;
    }

    fn corrupt(&mut self, already: u64, reason: String) -> RecordError {
        let c = CorruptFrame {
            index: self.next_index,
            offset: self.status.bytes_read,
            reason,
        };
        self.ignore_rest(already);
        let err = RecordError::CorruptFrame {
            index: c.index,
            offset: c.offset,
            reason: c.reason.clone(),
        };
        self.status.corrupt = Some(c);
        err
    }

    fn next_frame(&mut self, frame: &mut TickFrame) -> Option<Result<(), RecordError>> {
        loop {
            if self.status.done {
                return None;
            }
            let mut pre = [0u8; FRAME_PREFIX_BYTES];
            let n = match read_full(&mut *self.src, &mut pre) {
                Ok(n) => n,
                Err(e) => return Some(Err(self.io_error(e))),
            };
            if n == 0 {
                self.status.done = true;
                return None;
            }
            if n < FRAME_PREFIX_BYTES {
                self.status.truncated = true;
                self.status.bytes_ignored = n as u64;
                self.status.done = true;
                return None;
            }
            let len = u32_at(&pre, 0) as usize;
            let crc = u32_at(&pre, 4);
            if len == 0 || len > MAX_FRAME_LEN {
                let reason = format!("payload length {len} outside 1..={MAX_FRAME_LEN}");
                return Some(Err(self.corrupt(n as u64, reason)));
            }
            self.buf.resize(len, 0);
            let got = match read_full(&mut *self.src, &mut self.buf) {
                Ok(g) => g,
                Err(e) => return Some(Err(self.io_error(e))),
            };
            if got < len {
                // a cut, unless the length field cannot be right: then it is the damage
                if let Some(reason) = illegal_partial(len, &self.buf[..got], self.tick_payload) {
                    let reason = format!("{reason}; the file ends {got} bytes into the payload");
                    return Some(Err(self.corrupt((n + got) as u64, reason)));
                }
                self.status.truncated = true;
                self.status.bytes_ignored = (n + got) as u64;
                self.status.done = true;
                return None;
            }
            let frame_bytes = (FRAME_PREFIX_BYTES + len) as u64;
            let actual = crc32(&self.buf);
            if actual != crc {
                let reason =
                    format!("checksum mismatch (stored {crc:#010x}, computed {actual:#010x})");
                return Some(Err(self.corrupt(frame_bytes, reason)));
            }
            let body = match self.decode_body(len, frame) {
                Ok(b) => b,
                Err(reason) => return Some(Err(self.corrupt(frame_bytes, reason))),
            };
            self.next_index += 1;
            self.status.bytes_read += frame_bytes;
            match body {
                Body::Tick => {
                    self.status.frames += 1;
                    return Some(Ok(()));
                }
                Body::End(t) => self.status.trailer = Some(t),
                Body::FaultChange(at_tick, faults_toml) => {
                    self.status.fault_changes.push((at_tick, faults_toml));
                    self.status.fault_changes_seen += 1;
                }
            }
        }
    }

    /// Decodes the payload in `self.buf` (`len` bytes, checksum good); a tick into `frame`.
    fn decode_body(&self, len: usize, frame: &mut TickFrame) -> Result<Body, String> {
        let b = &self.buf[..len];
        if self.format_version == 1 {
            return match bincode::decode_from_slice::<FrameBodyV1, _>(
                b,
                decoding::<MAX_FRAME_LEN>(),
            ) {
                Ok((_, used)) if used != len => Err(format!("{} unused payload bytes", len - used)),
                Ok((FrameBodyV1::Tick(r), _)) => {
                    *frame = v1::from_v1(&r);
                    Ok(Body::Tick)
                }
                Ok((FrameBodyV1::End(t), _)) => Ok(Body::End(t)),
                Ok((
                    FrameBodyV1::FaultChange {
                        at_tick,
                        faults_toml,
                    },
                    _,
                )) => Ok(Body::FaultChange(at_tick, faults_toml)),
                Err(e) => Err(format!("undecodable payload: {e}")),
            };
        }
        if len >= 4 && u32_at(b, 0) == 0 {
            if len != self.tick_payload {
                return Err(format!(
                    "a tick frame of {len} payload bytes; this recording's are {} ({} actuators, {} with feedback)",
                    self.tick_payload,
                    self.header.actuators.len(),
                    self.header.recorded_count()
                ));
            }
            let decode = if self.format_version == 2 {
                decode_tick_v2
            } else {
                decode_tick
            };
            return decode(b, &self.header, frame)
                .map(|()| Body::Tick)
                .map_err(|e| format!("undecodable payload: {e}"));
        }
        match bincode::decode_from_slice::<MetaFrame, _>(b, decoding::<MAX_FRAME_LEN>()) {
            Ok((_, used)) if used != len => Err(format!("{} unused payload bytes", len - used)),
            Ok((MetaFrame::End(t), _)) => Ok(Body::End(t)),
            Ok((
                MetaFrame::FaultChange {
                    at_tick,
                    faults_toml,
                },
                _,
            )) => Ok(Body::FaultChange(at_tick, faults_toml)),
            Ok((MetaFrame::Tick, _)) => Err("an empty tick frame".to_string()),
            Err(e) => Err(format!("undecodable payload: {e}")),
        }
    }

    fn io_error(&mut self, e: io::Error) -> RecordError {
        self.status.done = true;
        RecordError::io(
            format!(
                "reading frame {} at byte offset {}",
                self.next_index, self.status.bytes_read
            ),
            e,
        )
    }
}

impl std::fmt::Debug for Recording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recording")
            .field("header", &self.header)
            .field("status", &self.status)
            .finish()
    }
}

/// Iterator over the tick frames of a [`Recording`].
pub struct Frames<'a> {
    rec: &'a mut Recording,
}

impl Iterator for Frames<'_> {
    type Item = Result<TickFrame, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.rec.next_tick()
    }
}

/// A decoded frame (a tick's content goes to the caller's [`TickFrame`]).
enum Body {
    Tick,
    End(Trailer),
    FaultChange(u64, String),
}

/// Decodes a header block of format `version` (`len` bytes, checksum good), format 1
/// converted to the shape of formats 2 and 3 (one header type).
fn decode_header(version: u32, block: &[u8], len: usize) -> Result<RecordingHeader, String> {
    let unused = |used: usize| format!("{} unused bytes at the end of the block", len - used);
    let header = if version == 1 {
        match bincode::decode_from_slice::<RecordingHeaderV1, _>(
            block,
            decoding::<MAX_HEADER_LEN>(),
        ) {
            Ok((h, used)) if used == len => h.into_v2(),
            Ok((_, used)) => return Err(unused(used)),
            Err(e) => return Err(format!("undecodable: {e}")),
        }
    } else {
        match bincode::decode_from_slice::<RecordingHeader, _>(block, decoding::<MAX_HEADER_LEN>())
        {
            Ok((h, used)) if used == len => h,
            Ok((_, used)) => return Err(unused(used)),
            Err(e) => return Err(format!("undecodable: {e}")),
        }
    };
    if header.actuators.is_empty() || header.actuators.len() > MAX_ACTUATORS {
        return Err(format!(
            "{} actuators named (1 to {MAX_ACTUATORS} expected)",
            header.actuators.len()
        ));
    }
    Ok(header)
}
