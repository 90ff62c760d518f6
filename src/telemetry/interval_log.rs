//! HdrHistogram's own serialisation of the loop's timings: each histogram as a compressed V2
//! blob (`<name>.hdr`, what Java's `encodeIntoCompressedByteBuffer` writes and
//! `decodeFromCompressedByteBuffer` reads), and an interval log (`latency.hlog`) with one
//! histogram per metric for every `telemetry.report_interval_s`, so latency can be plotted
//! against time (`ehas-hil latency plot`).
//!
//! Units: every value is in nanoseconds, as recorded (the `.hgrm` text reports are in
//! microseconds). In the interval log, the start and length of each interval are in seconds
//! since the log's `StartTime`/`BaseTime` (the moment the server began serving), and the
//! per-interval maximum column is in nanoseconds too (no `MaxValueDivisor`).
//!
//! Everything here runs on the non-real-time side: encoding allocates.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use hdrhistogram::serialization::interval_log::{
    IntervalLogIterator, IntervalLogWriterBuilder, LogEntry, Tag,
};
use hdrhistogram::serialization::{Deserializer, Serializer, V2DeflateSerializer};
use hdrhistogram::Histogram;

use super::hist::HistSet;

/// The interval log's file name in a run's output directory.
pub const INTERVAL_LOG_FILE: &str = "latency.hlog";

/// The file extension of a compressed V2 histogram (`wakeup_latency.hdr`).
pub const V2_EXTENSION: &str = "hdr";

/// What went wrong writing or reading HdrHistogram's serialised forms.
#[derive(Debug, thiserror::Error)]
pub enum HistLogError {
    /// A file could not be created, written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// A histogram could not be encoded (V2 with deflate).
    #[error("encoding a V2 histogram: {0}")]
    Encode(String),
    /// A `.hdr` file (or bytes) is not a V2 histogram.
    #[error("{path}: not a V2 histogram: {reason}")]
    Decode {
        /// The file.
        path: String,
        /// The decoder's reason.
        reason: String,
    },
    /// An interval of an interval log does not hold a V2 histogram.
    #[error("{path}: interval {index} (0 = the first): not a V2 histogram: {reason}")]
    DecodeInterval {
        /// The file.
        path: String,
        /// Which interval line, counted from 0.
        index: usize,
        /// The decoder's reason.
        reason: String,
    },
    /// A line of an interval log could not be parsed.
    #[error("{path}: not an interval log at byte {offset}")]
    Parse {
        /// The file.
        path: String,
        /// Where the parser stopped.
        offset: usize,
    },
}

/// `h` as a compressed V2 histogram (HdrHistogram's `V2CompressedEncoding`).
pub fn encode_v2(h: &Histogram<u64>) -> Result<Vec<u8>, HistLogError> {
    let mut out = Vec::new();
    V2DeflateSerializer::new()
        .serialize(h, &mut out)
        .map_err(|e| HistLogError::Encode(format!("{e:?}")))?;
    Ok(out)
}

/// A histogram from V2 bytes (compressed or not); `path` names the source in an error.
pub fn decode_v2(bytes: &[u8], path: &Path) -> Result<Histogram<u64>, HistLogError> {
    let mut r = bytes;
    Deserializer::new()
        .deserialize(&mut r)
        .map_err(|e| HistLogError::Decode {
            path: path.display().to_string(),
            reason: format!("{e:?}"),
        })
}

/// Writes one `<name>.hdr` (compressed V2) per histogram of `set` into `dir`.
pub fn write_v2_files(dir: &Path, set: &HistSet) -> Result<(), HistLogError> {
    for (name, h) in set.all() {
        let p = dir.join(format!("{name}.{V2_EXTENSION}"));
        std::fs::write(&p, encode_v2(h)?).map_err(|source| HistLogError::Io {
            path: p.display().to_string(),
            source,
        })?;
    }
    Ok(())
}

/// The interval log writer of a run: created when the server starts serving, handed the
/// interval histograms at every report (before they are reset), closed with the last,
/// partial interval after the loop has stopped. The sum of a metric's intervals is then its
/// whole-run histogram.
pub struct IntervalLog {
    path: PathBuf,
    out: BufWriter<File>,
    serializer: V2DeflateSerializer,
    started: Instant,
    interval_start: Duration,
    failed: bool,
}

impl std::fmt::Debug for IntervalLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IntervalLog")
            .field("path", &self.path)
            .field("interval_start", &self.interval_start)
            .finish()
    }
}

impl IntervalLog {
    /// Creates (truncates) `dir/latency.hlog` and writes its header: a comment naming the
    /// metrics and units, `StartTime` and `BaseTime` (now), the column legend.
    pub fn create_in(dir: &Path) -> Result<IntervalLog, HistLogError> {
        let path = dir.join(INTERVAL_LOG_FILE);
        let io = |source| HistLogError::Io {
            path: path.display().to_string(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let file = File::create(&path).map_err(io)?;
        let mut out = BufWriter::new(file);
        let mut serializer = V2DeflateSerializer::new();
        let now = SystemTime::now();
        IntervalLogWriterBuilder::new()
            .add_comment("[Histogram log format version 1.3]")
            .add_comment("[ehas-hil interval log: one histogram per metric and report interval]")
            .add_comment(&format!(
                "[tags: {}; values in ns]",
                super::hist::HIST_NAMES.join(" ")
            ))
            .with_start_time(now)
            .with_base_time(now)
            .begin_log_with(&mut out, &mut serializer)
            .map_err(io)?;
        writeln!(
            out,
            "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\""
        )
        .and_then(|_| out.flush())
        .map_err(io)?;
        Ok(IntervalLog {
            path,
            out,
            serializer,
            started: Instant::now(),
            interval_start: Duration::ZERO,
            failed: false,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends the interval from the previous call (or the start) until now: one line per
    /// histogram of `set`, tagged with its name, then flushes, so the log is readable while
    /// the run goes on. After a write error the log stops (the error is returned once).
    pub fn write_interval(&mut self, set: &HistSet) -> Result<(), HistLogError> {
        let now = self.started.elapsed();
        self.write_interval_at(set, now)
    }

    /// [`IntervalLog::write_interval`] with the interval's end given (time since the start),
    /// for tests and replays.
    pub fn write_interval_at(&mut self, set: &HistSet, end: Duration) -> Result<(), HistLogError> {
        if self.failed {
            return Ok(());
        }
        let start = self.interval_start;
        let length = end.saturating_sub(start);
        let r = self.write_lines(set, start, length);
        self.interval_start = end.max(start);
        if r.is_err() {
            self.failed = true;
        }
        r
    }

    fn write_lines(
        &mut self,
        set: &HistSet,
        start: Duration,
        length: Duration,
    ) -> Result<(), HistLogError> {
        let path = self.path.display().to_string();
        let mut w = IntervalLogWriterBuilder::new()
            .begin_log_with(&mut self.out, &mut self.serializer)
            .map_err(|source| HistLogError::Io {
                path: path.clone(),
                source,
            })?;
        for (name, h) in set.all() {
            w.write_histogram(h, start, length, Tag::new(name))
                .map_err(|e| match e {
                    hdrhistogram::serialization::interval_log::IntervalLogWriterError::IoError(
                        source,
                    ) => HistLogError::Io {
                        path: path.clone(),
                        source,
                    },
                    other => HistLogError::Encode(other.to_string()),
                })?;
        }
        self.out
            .flush()
            .map_err(|source| HistLogError::Io { path, source })
    }
}

/// One interval histogram read back from an interval log.
#[derive(Debug, Clone)]
pub struct LoggedInterval {
    /// The metric (the line's tag; empty when untagged).
    pub tag: String,
    /// Start of the interval, s since the log's base time.
    pub start_s: f64,
    /// Length of the interval, s.
    pub length_s: f64,
    /// The histogram (values in ns).
    pub hist: Histogram<u64>,
}

/// Reads every interval histogram of an interval log's text, in file order.
pub fn read_interval_log(bytes: &[u8], path: &Path) -> Result<Vec<LoggedInterval>, HistLogError> {
    let mut out = Vec::new();
    let mut deserializer = Deserializer::new();
    let mut decoded = Vec::new();
    for entry in IntervalLogIterator::new(bytes) {
        let entry = entry.map_err(|e| match e {
            hdrhistogram::serialization::interval_log::LogIteratorError::ParseError { offset } => {
                HistLogError::Parse {
                    path: path.display().to_string(),
                    offset,
                }
            }
        })?;
        let LogEntry::Interval(ilh) = entry else {
            continue;
        };
        let index = out.len();
        let bad = |reason: String| HistLogError::DecodeInterval {
            path: path.display().to_string(),
            index,
            reason,
        };
        decoded.clear();
        {
            use base64::Engine as _;
            base64::engine::general_purpose::STANDARD
                .decode_vec(ilh.encoded_histogram(), &mut decoded)
                .map_err(|e| bad(format!("base64: {e}")))?;
        }
        let mut r = &decoded[..];
        let hist: Histogram<u64> = deserializer
            .deserialize(&mut r)
            .map_err(|e| bad(format!("{e:?}")))?;
        out.push(LoggedInterval {
            tag: ilh
                .tag()
                .map(|t| t.as_str().to_string())
                .unwrap_or_default(),
            start_s: ilh.start_timestamp().as_secs_f64(),
            length_s: ilh.duration().as_secs_f64(),
            hist,
        });
    }
    Ok(out)
}

/// Reads an interval log file (see [`read_interval_log`]).
pub fn read_interval_log_file(path: &Path) -> Result<Vec<LoggedInterval>, HistLogError> {
    let bytes = std::fs::read(path).map_err(|source| HistLogError::Io {
        path: path.display().to_string(),
        source,
    })?;
    read_interval_log(&bytes, path)
}

/// One point of a latency-over-time plot: a metric's interval, summarised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalPoint {
    /// End of the interval, s since the log's base time.
    pub end_s: f64,
    /// Samples in the interval.
    pub count: u64,
    /// Median, us.
    pub p50_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// Maximum, us.
    pub max_us: f64,
}

/// The intervals of metric `tag` that hold samples, in time order, as p50/p99/max in us.
pub fn interval_series(intervals: &[LoggedInterval], tag: &str) -> Vec<IntervalPoint> {
    let mut pts: Vec<IntervalPoint> = intervals
        .iter()
        .filter(|i| i.tag == tag && !i.hist.is_empty())
        .map(|i| {
            let us = |v: u64| v as f64 / 1000.0;
            IntervalPoint {
                end_s: i.start_s + i.length_s,
                count: i.hist.len(),
                p50_us: us(i.hist.value_at_quantile(0.5)),
                p99_us: us(i.hist.value_at_quantile(0.99)),
                max_us: us(i.hist.max()),
            }
        })
        .collect();
    pts.sort_by(|a, b| a.end_s.total_cmp(&b.end_s));
    pts
}

/// The tags of an interval log, in order of first appearance.
pub fn tags(intervals: &[LoggedInterval]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for i in intervals {
        if !out.contains(&i.tag) {
            out.push(i.tag.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v2_blobs_round_trip_every_count() {
        let mut set = HistSet::new(10_000_000);
        for v in 1..=5000u64 {
            set.compute.saturating_record(v * 37);
        }
        set.compute.saturating_record(50_000_000_000); // saturates into the top
        let bytes = encode_v2(&set.compute).expect("encode");
        let back = decode_v2(&bytes, Path::new("mem")).expect("decode");
        assert_eq!(back, set.compute);
        assert_eq!(back.len(), 5001);
        assert!(decode_v2(&bytes[..bytes.len() / 2], Path::new("cut")).is_err());
    }

    #[test]
    fn an_interval_log_reads_back_with_its_counts_times_and_tags() {
        let dir = std::env::temp_dir().join(format!("ehas-hlog-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut log = IntervalLog::create_in(&dir).expect("create");
        let mut set = HistSet::new(10_000_000);
        let mut whole = HistSet::new(10_000_000);
        for k in 0..3u64 {
            set.reset();
            for v in 0..(100 * (k + 1)) {
                set.wakeup.saturating_record(1_000 + v * (k + 1));
                set.response.saturating_record(900_000 + v);
            }
            whole.add(&set);
            log.write_interval_at(&set, Duration::from_millis(500 * (k + 1)))
                .expect("write");
        }
        let got = read_interval_log_file(log.path()).expect("read");
        assert_eq!(got.len(), 3 * crate::telemetry::HIST_NAMES.len());
        let wake: Vec<&LoggedInterval> = got.iter().filter(|i| i.tag == "wakeup_latency").collect();
        assert_eq!(
            wake.iter().map(|i| i.hist.len()).collect::<Vec<_>>(),
            [100, 200, 300]
        );
        assert_eq!(
            wake.iter()
                .map(|i| (i.start_s, i.length_s))
                .collect::<Vec<_>>(),
            [(0.0, 0.5), (0.5, 0.5), (1.0, 0.5)]
        );
        // the last interval is the very histogram written, bucket for bucket
        assert_eq!(wake[2].hist, set.wakeup);
        // the intervals add up to the whole run
        let mut sum = HistSet::new(10_000_000);
        for i in got.iter().filter(|i| i.tag == "response") {
            sum.response.add(&i.hist).expect("same bounds");
        }
        assert_eq!(sum.response, whole.response);
        // empty metrics are logged as empty intervals
        assert!(got
            .iter()
            .filter(|i| i.tag == "compute")
            .all(|i| i.hist.is_empty()));
        // a damaged line is an error naming the file
        let mut text = std::fs::read(log.path()).expect("read bytes");
        text.extend_from_slice(b"Tag=compute,9.000,0.500,1.0,@@@@\n");
        let e = read_interval_log(&text, Path::new("bad.hlog")).expect_err("damaged");
        assert!(e.to_string().contains("bad.hlog"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
