//! The real-time loop body allocates and frees nothing per tick after warm-up: with the
//! in-memory IPC exactly zero, with iceoryx2 exactly one allocation and one free per loaned
//! sample (iceoryx2 0.10's own reference-counted sample state, see docs/realtime.md "Real-time rules").
//!
//! The measured window is the loop as it runs on the rig: a command sample arrives every tick
//! (every fifth one with one invalid entry, so the reject path runs too), a new fault schedule
//! is swapped in half way, and shadow mode publishes both models. Over the in-memory IPC each
//! is run for every plant of [`PLANTS`] (gt-fuel alone, the three-actuator rig, and gt-fuel
//! beside each seed system); over iceoryx2 for gt-fuel and the three-actuator rig; with a spin
//! before the deadline for gt-fuel. One receive of the window overruns by 2.5
//! periods, so the catch-up steps (and their records) run in it too. Over the window
//! `getrusage(RUSAGE_THREAD)` must show no minor page fault and no voluntary context switch
//! beyond the one sleep per wake-up.
//!
//! Memory the loop writes is touched before the window (rings cycled once, histograms reset,
//! every iceoryx2 sample slot written by a warm-up of 200 wake-ups), as `mlockall` does on the
//! rig: a first touch is the page fault the window must not see.

use std::sync::atomic::{AtomicBool, Ordering};

use ehas_hil::config::HilConfig;
use ehas_hil::faults::{FaultInjectors, FaultSchedule};
use ehas_hil::ipc::{memory, CommandSource, FeedbackSink, IpcError};
use ehas_hil::rt::clock::{monotonic_ns, thread_usage, ThreadUsage};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::rt::looper::{LoopChannels, LoopSettings, RtLoop, SharedCounters};
use ehas_hil::telemetry::tick::{ActuatorTick, PlantTick};
use ehas_hil::telemetry::{ring, tick_ring, Consumer, HistSet, Producer, TickConsumer};
use ehas_hil::wire::{CommandFrame as Command, FeedbackFrame as Feedback, ShadowFrame as Shadow};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::Heap;

const PERIOD_NS: u64 = 1_000_000;
const WARMUP: u64 = 200;
const WINDOW: u64 = 1000;
/// The wake-up (counted from the window's start) at which the new fault schedule is offered.
const SWAP_AT: u64 = WINDOW / 2;
/// The wake-up (counted from the window's start) whose receive overruns by [`STALL_NS`], so
/// that the next wake-up catches up.
const STALL_AT: u64 = WINDOW / 4;
/// How long that receive spins on the clock: 2.5 periods, so the next wake-up is at least 1.5
/// periods late and runs at least one catch-up step (each handed off unpublished).
const STALL_NS: u64 = 5 * PERIOD_NS / 2;

/// The plants measured: gt-fuel alone, the three-actuator rig, and gt-fuel beside each seed
/// system: an actuator with lines (`moc_lines`, on a coarser grid: [`LINES_RIG_SETS`]), its
/// flapper-nozzle twin (seed 004), the rudder servo (seed 001) and the on/off valve actuator
/// (seed 003).
const PLANTS: &[&str] = &[
    "hil-config/gt-fuel.toml",
    "hil-config/rigs/three-actuators.toml",
    LINES_RIG,
    "hil-config/rigs/fuel-and-ehsv.toml",
    "hil-config/rigs/fuel-and-rudder.toml",
    "hil-config/rigs/fuel-and-onoff.toml",
];

/// The rig with a line actuator.
const LINES_RIG: &str = "hil-config/rigs/gt-fuel-lines.toml";

/// Its line actuator at 50 us substeps with 20 + 10 + 10 reaches (a*dt = 55.9 mm): the same
/// code paths at a cost that keeps a debug build inside the 1 ms tick.
const LINES_RIG_SETS: [&str; 4] = [
    "actuator.fmv-lines.simulation.reference_dt_s=5e-5",
    "actuator.fmv-lines.lines.supply.length_m=1.118",
    "actuator.fmv-lines.lines.head.length_m=0.559",
    "actuator.fmv-lines.lines.rod.length_m=0.559",
];

fn config(file: &str, prefix: &str) -> HilConfig {
    let mut sets = vec![format!("ipc.service_prefix=\"{prefix}\"")];
    if file == LINES_RIG {
        sets.extend(LINES_RIG_SETS.iter().map(|s| s.to_string()));
    }
    HilConfig::load(std::path::Path::new(file), &sets).expect("config")
}

fn settings(ticks: u64) -> LoopSettings {
    LoopSettings {
        period_ns: PERIOD_NS,
        overrun: ehas_hil::config::OverrunPolicy::CatchUp,
        max_catch_up_ticks: 3,
        halt_after_misses: 0,
        swap_every_wakeups: 100,
        max_ticks: Some(ticks),
    }
}

/// A histogram set whose buckets have all been written once (no first touch in the window).
fn touched_hist() -> Box<HistSet> {
    let mut h = Box::new(HistSet::new(1_000_000_000));
    h.reset();
    h
}

/// The loop's channels, pre-touched, and the ends the test keeps.
struct Rig {
    ch: LoopChannels,
    records: TickConsumer,
    _hist_full: Consumer<Box<HistSet>>,
    _hist_empty: Producer<Box<HistSet>>,
    faults_tx: Producer<Box<FaultInjectors>>,
    _faults_old: Consumer<Box<FaultInjectors>>,
}

fn rig(actuators: usize) -> Rig {
    let cap = (WARMUP + WINDOW) as usize * 5; // every step of both runs, catch-up included
    let (mut rec_tx, mut rec_rx) = tick_ring(cap, actuators);
    // every slot written once
    let mut parts = Vec::with_capacity(actuators);
    for _ in 0..cap {
        assert!(rec_tx.push_tick(&PlantTick::default(), std::iter::empty()));
    }
    while rec_rx.pop_tick(&mut parts).is_some() {}
    let (full_tx, full_rx) = ring::<Box<HistSet>>(32);
    let (mut empty_tx, empty_rx) = ring::<Box<HistSet>>(32);
    for _ in 0..32 {
        let _ = empty_tx.push(touched_hist());
    }
    let (faults_tx, faults_rx) = ring::<Box<FaultInjectors>>(4);
    let (faults_old_tx, faults_old_rx) = ring::<Box<FaultInjectors>>(4);
    Rig {
        ch: LoopChannels {
            records: rec_tx,
            hist_full: full_tx,
            hist_empty: empty_rx,
            faults_in: Some(faults_rx),
            faults_out: Some(faults_old_tx),
        },
        records: rec_rx,
        _hist_full: full_rx,
        _hist_empty: empty_tx,
        faults_tx,
        _faults_old: faults_old_rx,
    }
}

/// Fault injectors built off the real-time thread: sensor faults on the last actuator,
/// active from tick 0.
fn injector(cfg: &HilConfig) -> Box<FaultInjectors> {
    let last = cfg
        .actuators
        .last()
        .map(|a| a.name.clone())
        .unwrap_or_default();
    let text = format!(
        "seed = 3\n[[fault]]\nactuator = \"{last}\"\nkind = \"noise\"\ntarget = \"lvdt\"\nat_tick = 0\nmagnitude = 2.0e-5\n\
         [[fault]]\nactuator = \"{last}\"\nkind = \"bias\"\ntarget = \"pressure_head\"\nat_tick = 0\nmagnitude = 1.0e4\n"
    );
    let s = FaultSchedule::from_toml_str("test", &text, cfg.tick_s()).expect("schedule");
    Box::new(FaultInjectors::new(&s, &cfg.actuator_names(), cfg.tick_s()))
}

/// How commands reach the plant's command source.
trait Send1 {
    fn send1(&mut self, c: &Command);
}

impl Send1 for Producer<Command> {
    fn send1(&mut self, c: &Command) {
        assert!(self.push(*c), "command ring full");
    }
}

impl Send1 for ehas_hil::ipc::iox::IoxController {
    fn send1(&mut self, c: &Command) {
        self.send(c).expect("send");
    }
}

/// The plant's IO with a controller driving it: before every receive a new command sample is
/// sent (every fifth one with a NaN current in one entry, to be rejected for that actuator),
/// at one chosen receive new fault injectors are handed to the loop (a box moved through a
/// ring: no allocation), and at another the receive spins on the clock for [`STALL_NS`] (a
/// compute overrun: the next wake-up catches up).
struct Driven<'a, Io, S> {
    io: Io,
    sender: S,
    actuators: usize,
    seq: u64,
    calls: u64,
    swap_at: u64,
    stall_at: u64,
    faults: Option<(&'a mut Producer<Box<FaultInjectors>>, Box<FaultInjectors>)>,
}

impl<Io: CommandSource, S: Send1> CommandSource for Driven<'_, Io, S> {
    fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError> {
        self.calls += 1;
        self.seq += 1;
        let mut c = Command::default();
        c.header.count = self.actuators as u32;
        c.header.sequence = self.seq;
        c.header.send_time_ns = monotonic_ns();
        for (i, e) in c.entries[..self.actuators].iter_mut().enumerate() {
            e.current_ma = (self.seq % 7) as f64 - 3.0 + i as f64 * 0.5;
        }
        if self.seq.is_multiple_of(5) {
            // the invalid entry: the middle one of three (the only one of one)
            c.entries[self.actuators / 2].current_ma = f64::NAN;
        }
        self.sender.send1(&c);
        if self.calls == self.stall_at {
            let until = monotonic_ns() + STALL_NS;
            while monotonic_ns() < until {
                std::hint::spin_loop();
            }
        }
        if self.calls == self.swap_at {
            if let Some((tx, inj)) = self.faults.take() {
                assert!(tx.push(inj), "fault ring full");
            }
        }
        self.io.take_newest()
    }
}

impl<Io: FeedbackSink, S> FeedbackSink for Driven<'_, Io, S> {
    fn publish(&mut self, f: &Feedback) -> Result<(), IpcError> {
        self.io.publish(f)
    }
    fn publish_shadow(&mut self, s: &Shadow) -> Result<(), IpcError> {
        self.io.publish_shadow(s)
    }
    fn prepare(&mut self) {
        self.io.prepare()
    }
}

/// SCHED_FIFO for the calling thread while alive, as on the rig, when allowed (root or
/// CAP_SYS_NICE); back to SCHED_OTHER on drop.
struct Fifo(bool);

impl Fifo {
    fn enter() -> Fifo {
        let p = libc::sched_param { sched_priority: 10 };
        // SAFETY: a valid sched_param for the calling thread (pid 0).
        Fifo(unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } == 0)
    }
}

impl Drop for Fifo {
    fn drop(&mut self) {
        if self.0 {
            let p = libc::sched_param { sched_priority: 0 };
            // SAFETY: as above.
            unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &p) };
        }
    }
}

/// What one measured window showed.
struct Window {
    heap: Heap,
    usage: ThreadUsage,
    wakeups: u64,
    applied: u64,
    rejected: u64,
    ticks: u64,
    fault_swaps: u64,
    /// Wake-ups whose preceding sleep may not have blocked: the previous tick's work ended
    /// within 50 us of (or after) the time it slept to (the deadline, less any spin).
    sleeps_maybe_not_blocking: u64,
    /// The window ran at SCHED_FIFO (nothing of lower priority could delay a sleep's start).
    sched_fifo: bool,
    records: Vec<(PlantTick, Vec<ActuatorTick>)>,
    actuators: usize,
}

/// Runs the loop until it has woken [`WARMUP`] times. Wake-ups are counted, not ticks: each
/// wake-up publishes a sample, and the window must find every sample slot of the iceoryx2
/// services written once. On a loaded machine the warm-up (not at SCHED_FIFO) wakes late and
/// catches up, up to 4 ticks a wake-up: 200 ticks were then fewer publishes than a service has
/// slots, and the window's first publishes touched fresh shared-memory pages (13 minor faults
/// at load 9, each in the first 13 ms, 8304 bytes apart).
fn warm_up<Io, S>(
    engine: &mut Engine,
    ch: &mut LoopChannels,
    drv: &mut Driven<'_, Io, S>,
    spin_ns: u64,
) where
    Io: CommandSource + FeedbackSink,
    S: Send1,
{
    let stop = AtomicBool::new(false);
    let mut woken = 0;
    while woken < WARMUP {
        let counters = SharedCounters::default();
        let ticks = engine.ticks() + (WARMUP - woken);
        let mut lp =
            RtLoop::new(settings(ticks), touched_hist()).with_spin_before_deadline_ns(spin_ns);
        lp.run(engine, drv, ch, &counters, &stop);
        woken += counters.wakeups.load(Ordering::Relaxed);
    }
}

/// Runs the warm-up and the measured window with the same driver (so the window takes no
/// path, and touches no stack page, the warm-up did not), and measures the window.
fn measure<Io, S>(engine: &mut Engine, rig: &mut Rig, io: Io, sender: S, cfg: &HilConfig) -> Window
where
    Io: CommandSource + FeedbackSink,
    S: Send1,
{
    measure_spinning(engine, rig, io, sender, cfg, 0)
}

/// [`measure`] with the loop spinning for the last `spin_ns` before each deadline.
fn measure_spinning<Io, S>(
    engine: &mut Engine,
    rig: &mut Rig,
    io: Io,
    sender: S,
    cfg: &HilConfig,
    spin_ns: u64,
) -> Window
where
    Io: CommandSource + FeedbackSink,
    S: Send1,
{
    let stop = AtomicBool::new(false);
    let (warm_inj, window_inj) = (injector(cfg), injector(cfg));
    // the warm-up swaps a schedule too, half way, and overruns once a quarter of the way
    let n = cfg.actuators.len();
    let mut drv = Driven {
        io,
        sender,
        actuators: n,
        seq: 0,
        calls: 0,
        swap_at: WARMUP / 2,
        stall_at: WARMUP / 4,
        faults: Some((&mut rig.faults_tx, warm_inj)),
    };
    warm_up(engine, &mut rig.ch, &mut drv, spin_ns);
    let mut parts = Vec::with_capacity(n);
    while rig.records.pop_tick(&mut parts).is_some() {}
    let before = engine.counters();
    let ticks0 = engine.ticks();
    let Driven {
        io, sender, seq, ..
    } = drv;
    let mut drv = Driven {
        io,
        sender,
        actuators: n,
        seq,
        calls: 0,
        swap_at: SWAP_AT,
        stall_at: STALL_AT,
        faults: Some((&mut rig.faults_tx, window_inj)),
    };
    let counters = SharedCounters::default();
    let mut lp = RtLoop::new(settings(ticks0 + WINDOW), touched_hist())
        .with_spin_before_deadline_ns(spin_ns);
    let fifo = Fifo::enter();
    let u0 = thread_usage();
    let ((), heap) = counting_alloc::count(|| {
        lp.run(engine, &mut drv, &mut rig.ch, &counters, &stop);
    });
    let usage = thread_usage().since(&u0);
    let sched_fifo = fifo.0;
    drop(fifo);
    let after = engine.counters();
    let mut records = Vec::new();
    while let Some(r) = rig.records.pop_tick(&mut parts) {
        records.push((r, parts.clone()));
    }
    let sleeps_maybe_not_blocking = records
        .iter()
        .map(|(r, _)| r)
        .filter(|r| r.published)
        .filter(|r| {
            let served = r.deadline_ns + r.missed_before as u64 * PERIOD_NS;
            r.end_ns + 50_000 + spin_ns >= served + PERIOD_NS
        })
        .count() as u64;
    Window {
        heap,
        usage,
        wakeups: counters.wakeups.load(Ordering::Relaxed),
        applied: after.commands_applied - before.commands_applied,
        rejected: after.commands_rejected - before.commands_rejected,
        ticks: engine.ticks() - ticks0,
        fault_swaps: records.iter().filter(|(r, _)| r.fault_swap).count() as u64,
        sleeps_maybe_not_blocking,
        sched_fifo,
        records,
        actuators: n,
    }
}

/// The checks every window must pass, whatever the IPC.
fn check_window(w: &Window, what: &str) {
    assert!(w.ticks >= WINDOW, "{what}: ran {} ticks", w.ticks);
    // a sample arrived at every wake-up, and each entry was either applied or rejected
    let n = w.actuators as u64;
    assert_eq!(
        w.applied + w.rejected,
        w.wakeups * n,
        "{what}: a command entry per actuator per wake-up"
    );
    assert!(
        w.rejected >= w.wakeups / 5 - 1 && w.rejected <= w.wakeups / 5 + 1,
        "{what}: the reject path ran, one entry of every fifth sample ({} rejected)",
        w.rejected
    );
    assert!(
        w.records
            .iter()
            .map(|(r, _)| r)
            .filter(|r| r.published)
            .all(|r| r.commands_drained == 1 || r.rx == ehas_hil::telemetry::tick::RxKind::None),
        "{what}: one command drained per tick"
    );
    assert!(
        w.records.iter().all(|(_, a)| a.len() == w.actuators),
        "{what}: every tick carries every actuator"
    );
    // more steps than wake-ups only by catch-up (a failed publish is unpublished too, so the
    // handed-off record alone would not show it)
    assert!(
        w.ticks > w.wakeups && w.records.iter().any(|(r, _)| !r.published),
        "{what}: the catch-up path ran ({} steps in {} wake-ups, a step handed off unpublished)",
        w.ticks,
        w.wakeups
    );
    assert_eq!(
        w.fault_swaps, 1,
        "{what}: the fault schedule was swapped in the window"
    );
    assert!(
        w.records
            .last()
            .is_some_and(|(_, a)| a.last().is_some_and(|x| x.feedback.fault_mask != 0)),
        "{what}: the swapped-in faults are active"
    );
    assert_eq!(
        w.usage.minor_faults, 0,
        "{what}: minor page faults in the window: {:?}",
        w.usage
    );
    assert_eq!(w.usage.major_faults, 0, "{what}: {:?}", w.usage);
    // one voluntary switch per wake-up (its sleep), none inside the work; a sleep whose
    // deadline had already passed (this machine ran the tick late) returns without one
    assert!(
        w.usage.voluntary_switches <= w.wakeups,
        "{what}: {} voluntary context switches for {} wake-ups: the loop blocked in its work",
        w.usage.voluntary_switches,
        w.wakeups
    );
    // A sleep returns without a switch only when it starts at or past its deadline: after a
    // tick that ended late (from the records), or when the thread was preempted between its
    // work and the sleep (each such preemption is an involuntary switch). At SCHED_FIFO (when
    // allowed) the latter is rare; on a quiet machine the count is exactly the wake-ups. A
    // VM's host can also stall the thread there without any switch the guest sees: 1 % is
    // allowed for that. (The upper bound above, the one that catches blocking, is exact.)
    let floor = w
        .wakeups
        .saturating_sub(w.sleeps_maybe_not_blocking)
        .saturating_sub(w.usage.involuntary_switches)
        .saturating_sub(w.wakeups / 100);
    assert!(
        w.usage.voluntary_switches >= floor,
        "{what}: {} voluntary context switches for {} wake-ups ({} late, {:?}, SCHED_FIFO {})",
        w.usage.voluntary_switches,
        w.wakeups,
        w.sleeps_maybe_not_blocking,
        w.usage,
        w.sched_fifo
    );
}

#[test]
fn counting_allocator_counts_allocations_and_frees() {
    let ((), heap) = counting_alloc::count(|| drop(std::hint::black_box(vec![1u8; 64])));
    assert_eq!(
        heap,
        Heap {
            allocs: 1,
            frees: 1
        },
        "the counter must see a Vec come and go"
    );
}

#[test]
fn loop_with_memory_ipc_allocates_nothing_per_tick() {
    for (file, mode) in PLANTS.iter().flat_map(|f| {
        [
            PlantMode::Simplified,
            PlantMode::Reference,
            PlantMode::Shadow,
        ]
        .map(|m| (*f, m))
    }) {
        over_memory(file, mode, 0);
    }
}

/// One window of `file` in `mode` over the in-memory IPC, the loop spinning for the last
/// `spin_ns` before each deadline: the window's checks, no heap event, a feedback per wake-up.
fn over_memory(file: &str, mode: PlantMode, spin_ns: u64) {
    let cfg = config(file, "unused/memory");
    let mut engine = Engine::new(&cfg, mode);
    let n = 4096;
    let (mut src, mut sink, mut ctl) = memory::channel(n);
    // touch every slot of the three memory rings once
    for _ in 0..n {
        assert!(ctl.commands.push(Command::default()));
        sink.publish(&Feedback::default()).expect("memory");
        sink.publish_shadow(&Shadow::default()).expect("memory");
    }
    let _ = src.take_newest();
    while ctl.feedback.pop().is_some() {}
    while ctl.shadow.pop().is_some() {}
    struct Io<'a>(
        &'a mut memory::MemoryCommandSource,
        &'a mut memory::MemoryFeedbackSink,
    );
    impl CommandSource for Io<'_> {
        fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError> {
            self.0.take_newest()
        }
    }
    impl FeedbackSink for Io<'_> {
        fn publish(&mut self, f: &Feedback) -> Result<(), IpcError> {
            self.1.publish(f)
        }
        fn publish_shadow(&mut self, s: &Shadow) -> Result<(), IpcError> {
            self.1.publish_shadow(s)
        }
    }
    let mut rig = rig(cfg.actuators.len());
    let w = measure_spinning(
        &mut engine,
        &mut rig,
        Io(&mut src, &mut sink),
        &mut ctl.commands,
        &cfg,
        spin_ns,
    );
    let what = format!("{file} {mode:?} over memory, spin {spin_ns} ns");
    check_window(&w, &what);
    assert_eq!(
        w.heap,
        Heap::default(),
        "{what}: heap events over {} ticks",
        w.ticks
    );
    // the feedback went out, one per wake-up (popped here, off the loop's thread)
    let mut published = 0;
    while ctl.feedback.pop().is_some() {
        published += 1;
    }
    assert!(
        published >= w.wakeups,
        "{what}: {published} feedback samples"
    );
}

impl Send1 for &mut Producer<Command> {
    fn send1(&mut self, c: &Command) {
        (**self).send1(c)
    }
}

#[test]
fn loop_with_iceoryx2_allocates_one_per_loaned_sample() {
    for (k, file, mode, samples_per_tick) in [
        (0, PLANTS[0], PlantMode::Simplified, 2),
        (0, PLANTS[0], PlantMode::Shadow, 3),
        (1, PLANTS[1], PlantMode::Simplified, 2),
        (1, PLANTS[1], PlantMode::Shadow, 3),
    ] {
        let prefix = format!("test/noalloc-{}-{k}-{}", std::process::id(), mode.as_str());
        let cfg = config(file, &prefix);
        let shadow = mode == PlantMode::Shadow;
        // the plant's ports, and the controller's, on the loop's own thread: the controller
        // sends one command per tick from inside the receive (see `Driven`)
        let io = ehas_hil::ipc::iox::IoxPlant::create(&cfg, shadow).expect("plant ports");
        let ctl = ehas_hil::ipc::iox::IoxController::connect(
            &cfg,
            "noalloc-ctl",
            std::time::Duration::from_secs(10),
        )
        .expect("connect");
        let shadow_sub = if shadow {
            Some(ctl.shadow_subscriber().expect("shadow subscriber"))
        } else {
            None
        };
        let mut engine = Engine::new(&cfg, mode);
        let mut rig = rig(cfg.actuators.len());
        let w = measure(&mut engine, &mut rig, io, ctl, &cfg);
        let what = format!("{file} {mode:?} over iceoryx2");
        check_window(&w, &what);
        // per wake-up: the command loaned by the controller, the feedback, (the shadow)
        let samples = w.wakeups * samples_per_tick;
        assert_eq!(
            w.heap,
            Heap {
                allocs: samples,
                frees: samples
            },
            "{what}: one allocation and one free per loaned sample ({} wake-ups)",
            w.wakeups
        );
        drop(shadow_sub);
    }
}

#[test]
fn loop_with_a_spin_before_the_deadline_allocates_nothing_more() {
    // the spin (clock readings) and the getrusage inside it add nothing to the heap, no page
    // fault and no context switch beyond the one sleep per wake-up, now to the spin's start
    let spin_ns = 200_000;
    over_memory(PLANTS[0], PlantMode::Simplified, spin_ns);
    over_memory(PLANTS[0], PlantMode::Shadow, spin_ns);

    // over iceoryx2: one allocation per loaned sample, as without the spin
    let prefix = format!("test/noalloc-spin-{}", std::process::id());
    let cfg = config(PLANTS[0], &prefix);
    let io = ehas_hil::ipc::iox::IoxPlant::create(&cfg, false).expect("plant ports");
    let ctl = ehas_hil::ipc::iox::IoxController::connect(
        &cfg,
        "noalloc-spin-ctl",
        std::time::Duration::from_secs(10),
    )
    .expect("connect");
    let mut engine = Engine::new(&cfg, PlantMode::Simplified);
    let mut rig = rig(1);
    let w = measure_spinning(&mut engine, &mut rig, io, ctl, &cfg, spin_ns);
    check_window(&w, "gt-fuel spinning over iceoryx2");
    let samples = w.wakeups * 2;
    assert_eq!(
        w.heap,
        Heap {
            allocs: samples,
            frees: samples
        },
        "one allocation and one free per loaned sample ({} wake-ups)",
        w.wakeups
    );
}
