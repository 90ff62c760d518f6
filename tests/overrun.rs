//! The overrun policies: a tick that burns 5.5 ms of CPU (a compute overrun, ours) makes the
//! loop miss at least five cycles; `skip` steps once per wake-up, `catch_up` runs the missed
//! steps, and `halt_after_misses` stops the loop. A tick that blocks in our code is ours too;
//! a tick whose feedback goes out after the next deadline is a miss even when the next
//! wake-up is on time; catch-up applies a late command at the step where it arrived.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use ehas_hil::config::{HilConfig, OverrunPolicy};
use ehas_hil::ipc::{CommandSource, FeedbackSink, IpcError};
use ehas_hil::rt::clock::{monotonic_ns, thread_cpu_ns};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::rt::looper::{LoopExit, LoopSettings, RtLoop, SharedCounters};
use ehas_hil::telemetry::tick::{MissCause, TickRecord};
use ehas_hil::telemetry::HistSet;
use ehas_hil::wire::v1::Command;
use ehas_hil::wire::{CommandFrame, FeedbackFrame, ShadowFrame};

#[path = "support/loop_rig.rs"]
mod loop_rig;

/// What the receive of the chosen wake-up does.
#[derive(Clone, Copy)]
enum Stall {
    /// Burns this much thread CPU time, ns.
    Burn(u64),
    /// Blocks (sleeps) this long, ns: a voluntary context switch inside our work.
    Block(u64),
}

/// IPC that stalls on the receive of one chosen wake-up, and can hand out one command on the
/// receive after it (`send_ago_ns` before that receive, or with send time 0).
struct SlowOnce {
    calls: u64,
    burn_at: u64,
    stall: Stall,
    command_after: Option<Option<u64>>,
}

/// The sequence number of the command [`SlowOnce`] hands out.
const LATE_SEQ: u64 = 77;

impl CommandSource for SlowOnce {
    fn take_newest(&mut self) -> Result<(Option<CommandFrame>, u32), IpcError> {
        self.calls += 1;
        if self.calls == self.burn_at {
            match self.stall {
                Stall::Burn(ns) => {
                    let t0 = thread_cpu_ns();
                    while thread_cpu_ns() - t0 < ns {
                        std::hint::spin_loop();
                    }
                }
                Stall::Block(ns) => std::thread::sleep(std::time::Duration::from_nanos(ns)),
            }
        }
        if self.calls == self.burn_at + 1 {
            if let Some(ago) = self.command_after {
                let send_time_ns = ago.map_or(0, |a| monotonic_ns() - a);
                let c = Command {
                    version: ehas_hil::wire::v1::ABI_VERSION,
                    sequence: LATE_SEQ,
                    send_time_ns,
                    current_ma: 1.0,
                    ..Command::default()
                };
                return Ok((Some(c.to_frame()), 1));
            }
        }
        Ok((None, 0))
    }
}

impl FeedbackSink for SlowOnce {
    fn publish(&mut self, _: &FeedbackFrame) -> Result<(), IpcError> {
        Ok(())
    }
    fn publish_shadow(&mut self, _: &ShadowFrame) -> Result<(), IpcError> {
        Ok(())
    }
}

fn run(
    policy: OverrunPolicy,
    halt_after: u64,
    max_ticks: u64,
) -> (LoopExit, Engine, SharedCounters, Vec<TickRecord>) {
    run_with(policy, halt_after, max_ticks, Stall::Burn(5_500_000), None).0
}

type Run = (LoopExit, Engine, SharedCounters, Vec<TickRecord>);

fn run_with(
    policy: OverrunPolicy,
    halt_after: u64,
    max_ticks: u64,
    stall: Stall,
    command_after: Option<Option<u64>>,
) -> (Run, HistSet) {
    run_spinning(policy, halt_after, max_ticks, stall, command_after, 0)
}

/// [`run_with`] with the loop spinning for the last `spin_ns` before each deadline.
fn run_spinning(
    policy: OverrunPolicy,
    halt_after: u64,
    max_ticks: u64,
    stall: Stall,
    command_after: Option<Option<u64>>,
    spin_ns: u64,
) -> (Run, HistSet) {
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).expect("config");
    let mut engine = Engine::new(&cfg, PlantMode::Simplified);
    let (mut ch, mut ends) = loop_rig::channels(10_000);
    let _ = ends.hist_empty.push(Box::new(HistSet::new(1_000_000_000)));
    let settings = LoopSettings {
        overrun: policy,
        max_catch_up_ticks: 10,
        halt_after_misses: halt_after,
        ..loop_rig::settings(1_000_000, max_ticks)
    };
    let counters = SharedCounters::default();
    let stop = AtomicBool::new(false);
    let mut io = SlowOnce {
        calls: 0,
        burn_at: 20,
        stall,
        command_after,
    };
    let mut lp = RtLoop::new(settings, Box::new(HistSet::new(1_000_000_000)))
        .with_spin_before_deadline_ns(spin_ns);
    let exit = lp.run(&mut engine, &mut io, &mut ch, &counters, &stop);
    let mut recs = Vec::new();
    while let Some(r) = ends.pop() {
        recs.push(r);
    }
    let mut hist = HistSet::new(1_000_000_000);
    while let Some(h) = ends.hist_full.pop() {
        hist.add(&h);
    }
    ((exit, engine, counters, recs), hist)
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

#[test]
fn a_tick_that_blocks_in_receive_is_ours() {
    // 5 ms asleep inside receive: almost no CPU time, but the thread blocked in our code
    let ((_, _, c, recs), _) = run_with(OverrunPolicy::Skip, 0, 60, Stall::Block(5_000_000), None);
    let after = &recs[20];
    assert!(after.missed_before >= 3, "{after:?}");
    assert!(
        (recs[19].cpu_ns as u64) < 1_000_000,
        "the blocked tick used little CPU: {}",
        recs[19].cpu_ns
    );
    assert_eq!(
        after.miss_cause,
        MissCause::ComputeOverrun,
        "blocking in our own code is ours, not a late wake-up"
    );
    assert!(
        c.misses_compute_overrun.load(Ordering::Relaxed) >= after.missed_before as u64,
        "ours: {}",
        c.misses_compute_overrun.load(Ordering::Relaxed)
    );
}

#[test]
fn feedback_after_the_next_deadline_is_a_miss() {
    // 1.3 ms asleep inside receive: the wake-up was on time, the feedback went out after the
    // next deadline, and the next wake-up (0.3 ms late) misses no whole cycle
    let ((_, engine, c, recs), hist) =
        run_with(OverrunPolicy::Skip, 0, 60, Stall::Block(1_300_000), None);
    let slow = &recs[19];
    let response = slow.feedback.publish_time_ns - slow.deadline_ns;
    assert!(response > 1_000_000, "response {response} ns");
    assert_eq!(
        recs[20].miss_cause,
        MissCause::ComputeOverrun,
        "the late feedback is a miss, and ours: {:?}",
        recs[20]
    );
    let late = c.misses_late_response.load(Ordering::Relaxed);
    assert!(late >= 1, "late responses {late}");
    assert!(c.misses_compute_overrun.load(Ordering::Relaxed) >= 1);
    assert!(
        engine.deadline_misses >= 1,
        "the feedback's deadline_misses counts it"
    );
    assert_ne!(recs[20].feedback.status & ehas_hil::wire::FB_OVERRUN, 0);
    // the response histogram has one sample per published feedback, the slow one included
    assert_eq!(hist.response.len(), c.wakeups.load(Ordering::Relaxed));
    assert!(hist.response.max() >= 1_300_000, "{}", hist.response.max());
}

/// Index within its wake-up's steps of the step that applied the late command, and the index
/// where it arrived: the first step whose deadline is at or after its send time.
fn applied_and_expected(recs: &[TickRecord], send_time_ns: Option<u64>) -> (usize, usize) {
    let first = recs
        .iter()
        .position(|r| r.feedback.command_sequence == LATE_SEQ)
        .expect("the command was applied");
    let wake = recs[first].wake_ns;
    let group: Vec<&TickRecord> = recs.iter().filter(|r| r.wake_ns == wake).collect();
    let start = recs.iter().position(|r| r.wake_ns == wake).unwrap_or(0);
    let main = group.last().expect("a published step");
    assert!(
        main.published && group.len() >= 4,
        "catch-up steps: {}",
        group.len()
    );
    let period = 1_000_000u64;
    let steps = group.len() as u64;
    let served = main.deadline_ns + main.missed_before as u64 * period;
    let send = send_time_ns.unwrap_or(main.wake_ns);
    let expected = (0..steps)
        .position(|i| served - (steps - 1 - i) * period >= send)
        .unwrap_or(steps as usize - 1);
    (first - start, expected)
}

#[test]
fn catch_up_applies_a_late_command_where_it_arrived() {
    // 5.5 ms stall, then a command sent 2.5 ms before the wake-up: it arrived during the
    // stall, so it belongs to the middle of the missed steps, not to the oldest one
    let ((_, _, _, recs), _) = run_with(
        OverrunPolicy::CatchUp,
        0,
        60,
        Stall::Block(5_500_000),
        Some(Some(2_500_000)),
    );
    let r = recs
        .iter()
        .find(|r| r.feedback.command_sequence == LATE_SEQ)
        .expect("applied");
    let send = r.feedback.command_send_time_ns;
    let (applied, expected) = applied_and_expected(&recs, Some(send));
    assert!(expected > 0, "sent after the oldest missed deadline");
    assert_eq!(applied, expected, "applied at the step where it arrived");

    // without a send time, it arrived at the wake-up: the newest step (the published one)
    let ((_, _, _, recs), _) = run_with(
        OverrunPolicy::CatchUp,
        0,
        60,
        Stall::Block(5_500_000),
        Some(None),
    );
    let (applied, expected) = applied_and_expected(&recs, None);
    let wake = recs
        .iter()
        .find(|r| r.feedback.command_sequence == LATE_SEQ)
        .map(|r| r.wake_ns);
    let steps = recs.iter().filter(|r| Some(r.wake_ns) == wake).count();
    assert_eq!(expected, steps - 1);
    assert_eq!(applied, expected, "applied at the wake-up's own step");
    let main = recs
        .iter()
        .rfind(|r| Some(r.wake_ns) == wake)
        .expect("main");
    assert_eq!(main.rx, ehas_hil::telemetry::tick::RxKind::Applied);
    assert_eq!(main.command_rx.sequence, LATE_SEQ, "recorded where applied");
}

#[test]
fn with_a_spin_the_blame_is_the_same() {
    // the getrusage then runs inside the spin, still between the sleep and the work: a tick
    // that blocks is ours, and so is one that burns a period of CPU
    for (stall, what) in [
        (Stall::Block(5_000_000), "blocked"),
        (Stall::Burn(5_500_000), "burnt"),
    ] {
        let ((_, _, c, recs), hist) =
            run_spinning(OverrunPolicy::Skip, 0, 60, stall, None, 200_000);
        let after = &recs[20];
        assert!(after.missed_before >= 3, "{what}: {after:?}");
        assert_eq!(after.miss_cause, MissCause::ComputeOverrun, "{what}: ours");
        assert!(
            c.misses_compute_overrun.load(Ordering::Relaxed) >= after.missed_before as u64,
            "{what}: counted as ours"
        );
        // every wake-up came at or after its deadline (the spin never returns early)
        assert!(recs.iter().all(|r| r.wake_ns >= r.deadline_ns), "{what}");
        assert_eq!(hist.wakeup.len(), c.wakeups.load(Ordering::Relaxed));
    }
}
