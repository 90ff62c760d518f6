//! The real-time loop body allocates nothing per tick after warm-up: with the in-memory IPC
//! exactly zero, with iceoryx2 exactly one per published sample (iceoryx2 0.10's own
//! reference-counted sample state, see README "Real-time rules").

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::memory;
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::rt::looper::{LoopChannels, LoopSettings, RtLoop, SharedCounters};
use ehas_hil::telemetry::{ring, HistSet};
use ehas_hil::wire::{Command, ABI_VERSION};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

fn count<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let (r, heap) = counting_alloc::count(f);
    (r, heap.allocs)
}

fn config(prefix: &str) -> HilConfig {
    let sets = vec![
        format!("ipc.service_prefix=\"{prefix}\""),
        "telemetry.ring_capacity=100000".to_string(),
    ];
    HilConfig::load(std::path::Path::new("hil-config/gt-fuel.toml"), &sets).expect("config")
}

fn settings(ticks: u64) -> LoopSettings {
    LoopSettings {
        period_ns: 1_000_000,
        overrun: ehas_hil::config::OverrunPolicy::CatchUp,
        max_catch_up_ticks: 3,
        halt_after_misses: 0,
        swap_every_wakeups: 100,
        max_ticks: Some(ticks),
    }
}

fn channels() -> (
    LoopChannels,
    Vec<ehas_hil::telemetry::Consumer<Box<HistSet>>>,
) {
    let (rec_tx, _rec_rx) = ring(100_000);
    let (full_tx, full_rx) = ring::<Box<HistSet>>(8);
    let (mut empty_tx, empty_rx) = ring::<Box<HistSet>>(8);
    for _ in 0..8 {
        let _ = empty_tx.push(Box::new(HistSet::new(1_000_000_000)));
    }
    std::mem::forget(_rec_rx); // keep the consumer alive; the ring is sized for the run
    std::mem::forget(empty_tx);
    (
        LoopChannels {
            records: rec_tx,
            hist_full: full_tx,
            hist_empty: empty_rx,
            faults_in: None,
            faults_out: None,
        },
        vec![full_rx],
    )
}

#[test]
fn counting_allocator_counts() {
    let (_, n) = count(|| std::hint::black_box(vec![1u8; 64]));
    assert_eq!(n, 1, "the counter must see a Vec allocation");
}

#[test]
fn loop_with_memory_ipc_allocates_nothing_per_tick() {
    let cfg = config("unused/memory");
    for mode in [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ] {
        let mut engine = Engine::new(&cfg, mode);
        let (mut io_src, mut io_sink, mut ctl) = memory::channel(4096);
        struct Io<'a>(
            &'a mut memory::MemoryCommandSource,
            &'a mut memory::MemoryFeedbackSink,
        );
        impl ehas_hil::ipc::CommandSource for Io<'_> {
            fn take_newest(&mut self) -> Result<(Option<Command>, u32), ehas_hil::ipc::IpcError> {
                self.0.take_newest()
            }
        }
        impl ehas_hil::ipc::FeedbackSink for Io<'_> {
            fn publish(
                &mut self,
                f: &ehas_hil::wire::Feedback,
            ) -> Result<(), ehas_hil::ipc::IpcError> {
                self.1.publish(f)
            }
            fn publish_shadow(
                &mut self,
                s: &ehas_hil::wire::Shadow,
            ) -> Result<(), ehas_hil::ipc::IpcError> {
                self.1.publish_shadow(s)
            }
        }
        // commands queued up front: the loop drains one batch per tick
        for i in 0..200u64 {
            let _ = ctl.commands.push(Command {
                version: ABI_VERSION,
                sequence: i + 1,
                current_ma: 2.0,
                ..Command::default()
            });
        }
        let (mut ch, _keep) = channels();
        let counters = SharedCounters::default();
        let stop = AtomicBool::new(false);
        let mut lp = RtLoop::new(settings(100), Box::new(HistSet::new(1_000_000_000)));
        let mut io = Io(&mut io_src, &mut io_sink);
        lp.run(&mut engine, &mut io, &mut ch, &counters, &stop); // warm-up
        let mut lp = RtLoop::new(settings(1100), Box::new(HistSet::new(1_000_000_000)));
        let ((), n) = count(|| {
            lp.run(&mut engine, &mut io, &mut ch, &counters, &stop);
        });
        let ticks = engine.ticks() - 100;
        assert!(ticks >= 1000, "ran {ticks} ticks");
        assert_eq!(n, 0, "{mode:?}: {n} allocations over {ticks} ticks");
        drop(ctl);
    }
}

#[test]
fn loop_with_iceoryx2_allocates_one_per_published_sample() {
    let prefix = format!("test/noalloc-{}", std::process::id());
    let cfg = config(&prefix);
    let stop = Arc::new(AtomicBool::new(false));
    let cfg_rt = cfg.clone();
    let rt = std::thread::spawn(move || {
        let mut io = ehas_hil::ipc::iox::IoxPlant::create(&cfg_rt, false).expect("plant ports");
        let mut engine = Engine::new(&cfg_rt, PlantMode::Simplified);
        let (mut ch, _keep) = channels();
        let counters = SharedCounters::default();
        let stop = AtomicBool::new(false);
        let mut lp = RtLoop::new(settings(300), Box::new(HistSet::new(1_000_000_000)));
        lp.run(&mut engine, &mut io, &mut ch, &counters, &stop); // warm-up (controller connects)
        let mut lp = RtLoop::new(settings(1300), Box::new(HistSet::new(1_000_000_000)));
        let ((), n) = count(|| {
            lp.run(&mut engine, &mut io, &mut ch, &counters, &stop);
        });
        let wakeups = counters.wakeups.load(Ordering::Relaxed);
        (n, wakeups, engine.counters().commands_applied)
    });
    // a controller in another thread sends commands while the loop runs
    let ctl =
        ehas_hil::ipc::iox::IoxController::connect(&cfg, "noalloc-ctl", Duration::from_secs(10))
            .expect("connect");
    let mut seq = 0;
    while !rt.is_finished() {
        if let Ok(Some(_fb)) = ctl.wait_feedback(Duration::from_millis(50)) {
            seq += 1;
            let _ = ctl.send(&Command {
                version: ABI_VERSION,
                sequence: seq,
                current_ma: 1.0,
                ..Command::default()
            });
        }
    }
    stop.store(true, Ordering::Relaxed);
    let (n, wakeups, applied) = rt.join().expect("rt thread");
    assert!(applied > 100, "the loop received commands ({applied})");
    // one publish per wake-up; the second run counted wakeups from its own start
    assert_eq!(n, wakeups, "allocations {n} != published samples {wakeups}");
}
