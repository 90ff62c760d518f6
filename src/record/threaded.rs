//! A recorder on its own thread: the caller hands records over without ever waiting for the
//! disk, so a stalled disk cannot hold up what runs beside the recording (the plant's
//! keep-alive, its status service, the drain of the real-time ring).

use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::format::TickFrame;
use super::writer::{Recorder, RecorderStats};
use super::RecordError;
use crate::telemetry::tick::{ActuatorTick, PlantTick};

/// Ticks the writer queue holds by default (about 16 s at 1 kHz): a disk may stall this long
/// before records are dropped. Bounded further by [`QUEUE_BYTES`].
pub const DEFAULT_QUEUE_RECORDS: usize = 16 * 1024;

/// Most bytes of tick frames the writer queue holds (64 MiB): at 64 actuators (15.8 kB a
/// tick in format 3) the queue holds 4 252 ticks, about 4 s at 1 kHz.
pub const QUEUE_BYTES: usize = 64 << 20;

/// How often buffered frames are written to the OS while records keep coming.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// What the writer thread is told besides the records. Never dropped (unbounded, and rare).
enum Control {
    /// A fault schedule change from `at_tick` on.
    FaultChange(u64, String),
    /// Records lost before the recorder: the real-time ring's and the queue's.
    Dropped { upstream: u64, queue: u64 },
}

/// How a recording ended: the `recording` object of `summary.json` and of the soak report.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct RecordingOutcome {
    /// The recording file.
    pub path: String,
    /// Whether every write succeeded (the file is complete, trailer included). Records
    /// dropped before the recorder (`dropped_ring`, `dropped_queue`) do not make it fail;
    /// they are counted.
    pub ok: bool,
    /// The first write error, if one happened.
    pub error: Option<String>,
    /// Tick frames written completely.
    pub frames_written: u64,
    /// Tick frames lost to the write error.
    pub dropped_write: u64,
    /// Tick records the writer queue could not take (the disk too slow for too long).
    pub dropped_queue: u64,
    /// Tick records the real-time ring dropped (the non-real-time side too slow).
    pub dropped_ring: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Whether the trailer was written.
    pub trailer_written: bool,
}

impl RecordingOutcome {
    /// Every record lost, for any reason.
    pub fn dropped_total(&self) -> u64 {
        self.dropped_write + self.dropped_queue + self.dropped_ring
    }

    /// The one-line summary of the final report.
    pub fn line(&self) -> String {
        if self.ok {
            format!(
                "recording: {} frames ({} bytes), {} dropped ({} writer queue, {} ring) -> {}",
                self.frames_written,
                self.bytes,
                self.dropped_total(),
                self.dropped_queue,
                self.dropped_ring,
                self.path
            )
        } else {
            format!(
                "recording FAILED: {}; {} frames written (readable), {} dropped ({} after the error, {} writer queue, {} ring) -> {}",
                self.error.as_deref().unwrap_or("unknown error"),
                self.frames_written,
                self.dropped_total(),
                self.dropped_write,
                self.dropped_queue,
                self.dropped_ring,
                self.path
            )
        }
    }
}

/// A [`Recorder`] running on a thread of its own, fed through a bounded queue.
///
/// [`RecorderThread::record`] never blocks: when the queue is full (the disk stalls) the
/// record is dropped and counted ([`RecorderThread::dropped`]). Fault schedule changes go
/// through a separate unbounded channel and are never dropped; the writer puts each one just
/// before the first record written with a tick at or after its `at_tick`, so a change whose
/// own tick record was dropped is still recorded at the right tick.
pub struct RecorderThread {
    records: Option<SyncSender<TickFrame>>,
    /// Actuator vectors the writer has finished with, for reuse (no allocation per tick once
    /// the queue has cycled).
    free: Receiver<Vec<ActuatorTick>>,
    /// How many ticks the queue holds.
    capacity: usize,
    control: Sender<Control>,
    handle: Option<JoinHandle<Result<RecorderStats, RecordError>>>,
    dropped: u64,
    path: String,
}

impl RecorderThread {
    /// Moves `rec` onto a new thread (`ehas-recorder`) with a queue of `queue_records` ticks,
    /// at most [`QUEUE_BYTES`] of tick frames ([`RecorderThread::capacity`]).
    pub fn spawn(rec: Recorder, queue_records: usize) -> Result<RecorderThread, RecordError> {
        let path = rec.path().to_string();
        let per_tick = rec.header().tick_frame_bytes().max(1);
        let capacity = queue_records.min(QUEUE_BYTES / per_tick).max(1);
        let (tx, rx) = mpsc::sync_channel::<TickFrame>(capacity);
        let (ctl_tx, ctl_rx) = mpsc::channel::<Control>();
        let (free_tx, free_rx) = mpsc::channel::<Vec<ActuatorTick>>();
        let handle = std::thread::Builder::new()
            .name("ehas-recorder".into())
            .spawn(move || writer_loop(rec, rx, ctl_rx, free_tx))
            .map_err(|e| RecordError::io("starting the recorder thread", e))?;
        Ok(RecorderThread {
            records: Some(tx),
            free: free_rx,
            capacity,
            control: ctl_tx,
            handle: Some(handle),
            dropped: 0,
            path,
        })
    }

    /// How many ticks the writer queue holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Hands one tick (the plant's part and every actuator's, in the plant's order) to the
    /// writer; drops and counts it if the queue is full.
    pub fn record(&mut self, plant: &PlantTick, actuators: &[ActuatorTick]) {
        let mut v = self
            .free
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(actuators.len()));
        v.clear();
        v.extend_from_slice(actuators);
        let frame = TickFrame {
            plant: *plant,
            actuators: v,
        };
        let sent = match self.records.as_ref() {
            Some(tx) => match tx.try_send(frame) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => false,
            },
            None => false,
        };
        if !sent {
            if self.dropped == 0 {
                tracing::warn!(
                    path = %self.path,
                    "the recording's writer queue is full (the disk is too slow): records are dropped and counted"
                );
            }
            self.dropped += 1;
        }
    }

    /// The fault schedule changed from tick `at_tick` on (empty text: cleared). Never dropped.
    pub fn fault_change(&mut self, at_tick: u64, faults_toml: &str) {
        let _ = self
            .control
            .send(Control::FaultChange(at_tick, faults_toml.to_string()));
    }

    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The recording file.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Ends the recording: the writer writes what is queued, the trailer (`dropped_ring`: the
    /// real-time ring's drops, counted with the queue's) and syncs; waits for it.
    pub fn finish(mut self, dropped_ring: u64) -> RecordingOutcome {
        let _ = self.control.send(Control::Dropped {
            upstream: dropped_ring,
            queue: self.dropped,
        });
        self.records = None; // the writer ends once it has written the queue
        let res = match self.handle.take().map(JoinHandle::join) {
            Some(Ok(res)) => res,
            Some(Err(_)) | None => Err(RecordError::Encode(
                "the recorder thread panicked".to_string(),
            )),
        };
        let mut o = RecordingOutcome {
            path: self.path.clone(),
            dropped_queue: self.dropped,
            dropped_ring,
            ..RecordingOutcome::default()
        };
        match res {
            Ok(s) => {
                o.ok = true;
                o.frames_written = s.frames_written;
                o.dropped_write = s.frames_dropped;
                o.bytes = s.bytes;
                o.trailer_written = s.trailer_written;
            }
            Err(RecordError::WriteFailed { reason, stats }) => {
                o.error = Some(reason);
                o.frames_written = stats.frames_written;
                o.dropped_write = stats.frames_dropped;
                o.bytes = stats.bytes;
            }
            Err(e) => o.error = Some(e.to_string()),
        }
        o
    }
}

impl Drop for RecorderThread {
    /// Dropped without [`RecorderThread::finish`]: the writer still writes what it holds.
    fn drop(&mut self) {
        self.records = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl std::fmt::Debug for RecorderThread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecorderThread")
            .field("path", &self.path)
            .field("dropped", &self.dropped)
            .finish()
    }
}

/// Fault changes waiting for the first record at or after their tick (kept in tick order;
/// changes for the same tick keep their order).
#[derive(Default)]
struct PendingFaults {
    q: VecDeque<(u64, String)>,
    dropped: Option<(u64, u64)>,
}

impl PendingFaults {
    fn take(&mut self, ctl: &Receiver<Control>) {
        while let Ok(c) = ctl.try_recv() {
            match c {
                Control::FaultChange(at, toml) => {
                    let i = self.q.partition_point(|(t, _)| *t <= at);
                    self.q.insert(i, (at, toml));
                }
                Control::Dropped { upstream, queue } => self.dropped = Some((upstream, queue)),
            }
        }
    }

    /// Writes the changes due at or before `tick` (all of them with `u64::MAX`).
    fn write_due(&mut self, rec: &mut Recorder, tick: u64) {
        while self.q.front().is_some_and(|(t, _)| *t <= tick) {
            if let Some((at, toml)) = self.q.pop_front() {
                rec.write_fault_change(at, &toml);
            }
        }
    }
}

fn writer_loop(
    mut rec: Recorder,
    rx: Receiver<TickFrame>,
    ctl: Receiver<Control>,
    free: Sender<Vec<ActuatorTick>>,
) -> Result<RecorderStats, RecordError> {
    let mut pending = PendingFaults::default();
    let mut last_flush = Instant::now();
    loop {
        match rx.recv_timeout(FLUSH_EVERY) {
            Ok(f) => {
                // a change is sent before the record of its tick: it is visible here
                pending.take(&ctl);
                pending.write_due(&mut rec, f.plant.feedback.tick);
                rec.write_frame(&f);
                let _ = free.send(f.actuators); // the caller may have gone: then it is freed
                if last_flush.elapsed() >= FLUSH_EVERY {
                    rec.flush();
                    last_flush = Instant::now();
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                rec.flush();
                last_flush = Instant::now();
            }
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    pending.take(&ctl);
    // changes whose records never came (dropped, or the run ended first) are kept too
    pending.write_due(&mut rec, u64::MAX);
    if let Some((upstream, queue)) = pending.dropped {
        rec.dropped_upstream(upstream + queue);
    }
    rec.finish()
}
