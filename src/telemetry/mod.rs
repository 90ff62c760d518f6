//! Telemetry: the per-tick record, the SPSC ring that carries records and histograms off the
//! real-time thread, and the histogram reports.

pub mod hist;
pub mod ring;
pub mod tick;

pub use hist::{percentile_distribution, summary, HistSet, Summary, HIST_NAMES};
pub use ring::{ring, tick_ring, tick_ring_bytes, Consumer, Producer, TickConsumer, TickProducer};
