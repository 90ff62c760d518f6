//! The overrun policies: a tick that burns 5.5 ms of CPU (a compute overrun, ours) makes the
//! loop miss at least five cycles; `skip` steps once per wake-up, `catch_up` runs the missed
//! steps, and `halt_after_misses` stops the loop.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use ehas_hil::config::{HilConfig, OverrunPolicy};
use ehas_hil::ipc::{CommandSource, FeedbackSink, IpcError};
use ehas_hil::rt::clock::thread_cpu_ns;
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::rt::looper::{LoopChannels, LoopExit, LoopSettings, RtLoop, SharedCounters};
use ehas_hil::telemetry::tick::{MissCause, TickRecord};
use ehas_hil::telemetry::{ring, Consumer, HistSet};
use ehas_hil::wire::{Command, Feedback, Shadow};

/// IPC that burns CPU on the receive of one chosen wake-up.
struct SlowOnce {
    calls: u64,
    burn_at: u64,
}

impl CommandSource for SlowOnce {
    fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError> {
        self.calls += 1;
        if self.calls == self.burn_at {
            let t0 = thread_cpu_ns();
            while thread_cpu_ns() - t0 < 5_500_000 {
                std::hint::spin_loop();
            }
        }
        Ok((None, 0))
    }
}

impl FeedbackSink for SlowOnce {
    fn publish(&mut self, _: &Feedback) -> Result<(), IpcError> {
        Ok(())
    }
    fn publish_shadow(&mut self, _: &Shadow) -> Result<(), IpcError> {
        Ok(())
    }
}

fn run(
    policy: OverrunPolicy,
    halt_after: u64,
    max_ticks: u64,
) -> (LoopExit, Engine, SharedCounters, Vec<TickRecord>) {
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).expect("config");
    let mut engine = Engine::new(&cfg, PlantMode::Simplified);
    let (rec_tx, mut rec_rx) = ring::<TickRecord>(10_000);
    let (full_tx, _full_rx) = ring::<Box<HistSet>>(4);
    let (mut empty_tx, empty_rx): (_, Consumer<Box<HistSet>>) = ring::<Box<HistSet>>(4);
    let _ = empty_tx.push(Box::new(HistSet::new(1_000_000_000)));
    let mut ch = LoopChannels {
        records: rec_tx,
        hist_full: full_tx,
        hist_empty: empty_rx,
        faults_in: None,
        faults_out: None,
    };
    let settings = LoopSettings {
        period_ns: 1_000_000,
        overrun: policy,
        max_catch_up_ticks: 10,
        halt_after_misses: halt_after,
        swap_every_wakeups: 0,
        max_ticks: Some(max_ticks),
    };
    let counters = SharedCounters::default();
    let stop = AtomicBool::new(false);
    let mut io = SlowOnce {
        calls: 0,
        burn_at: 20,
    };
    let mut lp = RtLoop::new(settings, Box::new(HistSet::new(1_000_000_000)));
    let exit = lp.run(&mut engine, &mut io, &mut ch, &counters, &stop);
    let mut recs = Vec::new();
    while let Some(r) = rec_rx.pop() {
        recs.push(r);
    }
    (exit, engine, counters, recs)
}

#[test]
fn skip_catch_up_and_halt() {
    // skip: one step per wake-up; the burning tick's successor reports >= 5 missed cycles, ours
    let (exit, engine, c, recs) = run(OverrunPolicy::Skip, 0, 100);
    assert_eq!(exit, LoopExit::TickLimit);
    assert_eq!(
        engine.ticks(),
        c.wakeups.load(Ordering::Relaxed),
        "one step per wake-up"
    );
    let after = &recs[20]; // wake-up 21 follows the burning wake-up 20
    assert!(
        after.missed_before >= 4,
        "a 5.5 ms tick starting on time misses the next four deadlines: {after:?}"
    );
    assert_eq!(
        after.miss_cause,
        MissCause::ComputeOverrun,
        "5.5 ms of our CPU is ours"
    );
    assert!(c.misses_compute_overrun.load(Ordering::Relaxed) >= 4);
    assert!(recs.iter().all(|r| r.published));
    assert_ne!(after.feedback.status & ehas_hil::wire::FB_OVERRUN, 0);

    // catch_up: the missed cycles are stepped at once, unpublished, so simulated time keeps pace
    let (exit, engine, c, recs) = run(OverrunPolicy::CatchUp, 0, 100);
    assert_eq!(exit, LoopExit::TickLimit);
    let wakeups = c.wakeups.load(Ordering::Relaxed);
    let extra = recs.iter().filter(|r| !r.published).count() as u64;
    assert!(extra >= 4, "catch-up steps: {extra}");
    assert_eq!(engine.ticks(), wakeups + extra);
    assert_eq!(recs.len() as u64, engine.ticks(), "a record per model step");
    for (k, r) in recs.iter().enumerate() {
        assert_eq!(r.feedback.tick, k as u64, "every tick recorded in order");
    }

    // halt after 3 missed cycles
    let (exit, engine, _, _) = run(OverrunPolicy::Skip, 3, 1000);
    assert_eq!(exit, LoopExit::HaltedOnMisses);
    assert!(
        engine.ticks() < 100,
        "stopped at the overrun, after {} ticks",
        engine.ticks()
    );
}
