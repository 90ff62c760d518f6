//! What a test needs to run `RtLoop` without a server: the loop's channels with their
//! non-real-time ends kept by the test, and plain loop settings (skip policy, no catch-up, no
//! halt, no histogram hand-over, a tick limit) for a test to adjust with struct update syntax.
#![allow(dead_code)]

use ehas_hil::config::OverrunPolicy;
use ehas_hil::rt::looper::{LoopChannels, LoopSettings};
use ehas_hil::telemetry::tick::{ActuatorTick, PlantTick, TickRecord};
use ehas_hil::telemetry::{ring, tick_ring, Consumer, HistSet, Producer, TickConsumer};

/// The non-real-time ends of [`channels`].
pub struct Ends {
    /// Whole ticks the loop pushed.
    pub records: TickConsumer,
    /// The actuator parts of the last tick popped.
    pub parts: Vec<ActuatorTick>,
    /// Histogram sets the loop handed over.
    pub hist_full: Consumer<Box<HistSet>>,
    /// Where empty histogram sets go back to the loop.
    pub hist_empty: Producer<Box<HistSet>>,
}

impl Ends {
    /// The oldest whole tick, with its actuator parts in `self.parts`.
    pub fn pop_tick(&mut self) -> Option<PlantTick> {
        self.records.pop_tick(&mut self.parts)
    }

    /// The oldest tick as the one-actuator record of before (its first actuator).
    pub fn pop(&mut self) -> Option<TickRecord> {
        let p = self.pop_tick()?;
        Some(ehas_hil::record::v1_record(&p, &self.parts[0]))
    }
}

/// Loop channels with a ring of `records` ticks of a one-actuator plant and no fault-injector
/// rings.
pub fn channels(records: usize) -> (LoopChannels, Ends) {
    channels_for(records, 1)
}

/// Loop channels with a ring of `records` ticks of `actuators` actuators.
pub fn channels_for(records: usize, actuators: usize) -> (LoopChannels, Ends) {
    let (rec_tx, rec_rx) = tick_ring(records, actuators);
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
        parts: Vec::with_capacity(actuators),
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
