//! What a test needs to run `RtLoop` without a server: the loop's channels with their
//! non-real-time ends kept by the test, and plain loop settings (skip policy, no catch-up, no
//! halt, no histogram hand-over, a tick limit) for a test to adjust with struct update syntax.
#![allow(dead_code)]

use ehas_hil::config::OverrunPolicy;
use ehas_hil::rt::looper::{LoopChannels, LoopSettings};
use ehas_hil::telemetry::tick::TickRecord;
use ehas_hil::telemetry::{ring, Consumer, HistSet, Producer};

/// The non-real-time ends of [`channels`].
pub struct Ends {
    /// Tick records the loop pushed.
    pub records: Consumer<TickRecord>,
    /// Histogram sets the loop handed over.
    pub hist_full: Consumer<Box<HistSet>>,
    /// Where empty histogram sets go back to the loop.
    pub hist_empty: Producer<Box<HistSet>>,
}

/// Loop channels with a record ring of `records` entries and no fault-injector rings.
pub fn channels(records: usize) -> (LoopChannels, Ends) {
    let (rec_tx, rec_rx) = ring::<TickRecord>(records);
    let (full_tx, full_rx) = ring::<Box<HistSet>>(4);
    let (empty_tx, empty_rx) = ring::<Box<HistSet>>(4);
    let ch = LoopChannels {
        records: rec_tx,
        hist_full: full_tx,
        hist_empty: empty_rx,
        faults_in: None,
        faults_out: None,
    };
    let ends = Ends {
        records: rec_rx,
        hist_full: full_rx,
        hist_empty: empty_tx,
    };
    (ch, ends)
}

/// A loop of `period_ns` that stops after `max_ticks` ticks.
pub fn settings(period_ns: u64, max_ticks: u64) -> LoopSettings {
    LoopSettings {
        period_ns,
        overrun: OverrunPolicy::Skip,
        max_catch_up_ticks: 0,
        halt_after_misses: 0,
        swap_every_wakeups: 0,
        max_ticks: Some(max_ticks),
    }
}
