//! Telemetry: the per-tick record, the SPSC ring that carries records and histograms off the
//! real-time thread, the histogram reports, HdrHistogram's own serialisation (V2 blobs and the
//! interval log), and the machine's CPU time over a soak's window (`host_cpu`).

pub mod hist;
pub mod host_cpu;
pub mod interval_log;
pub mod ring;
pub mod tick;

pub use hist::{percentile_distribution, summary, HistSet, Summary, HIST_NAMES};
pub use interval_log::{
    interval_series, read_interval_log_file, HistLogError, IntervalLog, IntervalPoint,
    LoggedInterval, INTERVAL_LOG_FILE,
};
pub use ring::{ring, tick_ring, tick_ring_bytes, Consumer, Producer, TickConsumer, TickProducer};
pub use tick::AppliedInputs;
