//! The fixed-period loop: absolute deadlines on CLOCK_MONOTONIC, the overrun policy, the
//! timing histograms and the hand-off of records to the non-real-time side.
//!
//! Nothing here allocates, locks, logs or does I/O other than the IPC and the sleep: the
//! histograms are bounded, the rings pre-sized, the counters atomics.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::clock::{
    monotonic_ns, set_timer_slack_ns, thread_cpu_ns, thread_usage, wait_for_deadline, Monotonic,
    ThreadUsage,
};
use super::engine::{Engine, Received, TickOutcome};
use crate::config::OverrunPolicy;
use crate::faults::FaultInjectors;
use crate::ipc::{CommandSource, FeedbackSink, IpcError};
use crate::model::ModelInvalid;
use crate::telemetry::tick::{ActuatorTick, MissCause, PlantTick, RxKind};
use crate::telemetry::{Consumer, HistSet, Producer, TickProducer};
use crate::wire::frame::CommandHeader;
use crate::wire::{CommandEntry, CommandFrame};

/// Loop settings (from the configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Period, ns.
    pub period_ns: u64,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// Catch-up: most extra steps per wake-up.
    pub max_catch_up_ticks: u32,
    /// Stop after this many missed cycles (0: never).
    pub halt_after_misses: u64,
    /// Hand the histograms over every this many wake-ups.
    pub swap_every_wakeups: u64,
    /// Stop after this many ticks (`None`: run until stopped).
    pub max_ticks: Option<u64>,
}

/// Counters shared with the non-real-time side (relaxed atomics: no locks).
#[derive(Debug, Default)]
pub struct SharedCounters {
    /// Model steps executed.
    pub ticks: AtomicU64,
    /// Wake-ups.
    pub wakeups: AtomicU64,
    /// Missed cycles from late wake-ups (the OS).
    pub misses_late_wakeup: AtomicU64,
    /// Missed cycles from compute overruns (ours).
    pub misses_compute_overrun: AtomicU64,
    /// Of the missed cycles above, those where the feedback went out after the next deadline
    /// (counted in the OS's or our column by the same rule).
    pub misses_late_response: AtomicU64,
    /// Valid commands applied.
    pub commands_applied: AtomicU64,
    /// Commands rejected.
    pub commands_rejected: AtomicU64,
    /// Watchdog trips.
    pub watchdog_trips: AtomicU64,
    /// Whether the watchdog is tripped now (0/1).
    pub stale: AtomicU64,
    /// Tick records dropped because the ring was full.
    pub records_dropped: AtomicU64,
    /// IPC errors (publish or receive failures).
    pub ipc_errors: AtomicU64,
    /// Models that went invalid (non-finite or out of bounds).
    pub models_invalid: AtomicU64,
    /// The first invalid value, [`ModelInvalid::to_words`] (valid once `models_invalid` > 0).
    pub model_invalid_words: [AtomicU64; 5],
    /// The index of the actuator whose model went invalid first (valid once `models_invalid`
    /// > 0).
    pub model_invalid_actuator: AtomicU64,
    /// Per actuator, in the plant's order (empty from `Default`: see
    /// [`SharedCounters::for_plant`]).
    pub per_actuator: Box<[ActuatorShared]>,
}

/// One actuator's counters shared with the non-real-time side.
#[derive(Debug, Default)]
pub struct ActuatorShared {
    /// Command entries applied.
    pub commands_applied: AtomicU64,
    /// Command entries rejected.
    pub commands_rejected: AtomicU64,
    /// Watchdog trips.
    pub watchdog_trips: AtomicU64,
    /// Whether its watchdog is tripped now (0/1).
    pub stale: AtomicU64,
    /// Its models that went invalid.
    pub models_invalid: AtomicU64,
}

impl SharedCounters {
    /// Counters for a plant of `actuators` actuators (allocated here, before the loop runs).
    pub fn for_plant(actuators: usize) -> Self {
        SharedCounters {
            per_actuator: (0..actuators).map(|_| ActuatorShared::default()).collect(),
            ..SharedCounters::default()
        }
    }

    /// Stores the engine's counters (plant and per actuator): relaxed stores, no locks.
    #[inline]
    pub fn store_engine(&self, engine: &Engine) {
        let c = engine.counters();
        self.ticks.store(engine.ticks(), Ordering::Relaxed);
        self.commands_applied
            .store(c.commands_applied, Ordering::Relaxed);
        self.commands_rejected
            .store(c.commands_rejected, Ordering::Relaxed);
        self.watchdog_trips
            .store(c.watchdog_trips, Ordering::Relaxed);
        self.stale.store(engine.stale() as u64, Ordering::Relaxed);
        for (i, a) in self.per_actuator.iter().enumerate() {
            if i >= engine.actuator_count() {
                break;
            }
            let k = engine.actuator_counters(i);
            a.commands_applied
                .store(k.commands_applied, Ordering::Relaxed);
            a.commands_rejected
                .store(k.commands_rejected, Ordering::Relaxed);
            a.watchdog_trips.store(k.watchdog_trips, Ordering::Relaxed);
            a.stale
                .store(engine.actuator_stale(i) as u64, Ordering::Relaxed);
            a.models_invalid.store(k.models_invalid, Ordering::Relaxed);
        }
    }

    /// Books `misses` missed cycles under `cause` (nothing for [`MissCause::None`]), and one
    /// late response among them when `late_response`.
    #[inline]
    fn book_misses(&self, cause: MissCause, misses: u64, late_response: bool) {
        let column = match cause {
            MissCause::LateWakeup => &self.misses_late_wakeup,
            MissCause::ComputeOverrun => &self.misses_compute_overrun,
            MissCause::None => return,
        };
        column.fetch_add(misses, Ordering::Relaxed);
        if late_response {
            self.misses_late_response.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Publishes the engine's model-validity state (the first invalid value once, then the
    /// count): a few relaxed loads per tick, a handful of stores once.
    #[inline]
    pub fn note_model_invalid(&self, first: &ModelInvalid, actuator: usize, models_invalid: u64) {
        if self.models_invalid.load(Ordering::Relaxed) == models_invalid {
            return;
        }
        if self.models_invalid.load(Ordering::Relaxed) == 0 {
            for (slot, w) in self.model_invalid_words.iter().zip(first.to_words()) {
                slot.store(w, Ordering::Relaxed);
            }
            self.model_invalid_actuator
                .store(actuator as u64, Ordering::Relaxed);
        }
        self.models_invalid.store(models_invalid, Ordering::Release);
    }

    /// The first invalid value published, if any.
    pub fn model_invalid(&self) -> Option<ModelInvalid> {
        if self.models_invalid.load(Ordering::Acquire) == 0 {
            return None;
        }
        let w = &self.model_invalid_words;
        let ld = |i: usize| w[i].load(Ordering::Relaxed);
        Some(ModelInvalid::from_words([
            ld(0),
            ld(1),
            ld(2),
            ld(3),
            ld(4),
        ]))
    }
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopExit {
    /// The stop flag was set.
    Stopped,
    /// `max_ticks` were run.
    TickLimit,
    /// `halt_after_misses` was reached.
    HaltedOnMisses,
    /// A model went invalid and `rt.on_model_invalid` is `halt` (that tick was published).
    ModelInvalid,
}

/// The non-real-time ends the loop talks to.
pub struct LoopChannels {
    /// Whole ticks out (one [`PlantTick`] and N [`ActuatorTick`]s each).
    pub records: TickProducer,
    /// Full histogram sets out.
    pub hist_full: Producer<Box<HistSet>>,
    /// Empty histogram sets back in.
    pub hist_empty: Consumer<Box<HistSet>>,
    /// New fault injectors in (one per actuator, built off the real-time thread), swapped in
    /// at a tick boundary.
    pub faults_in: Option<Consumer<Box<FaultInjectors>>>,
    /// Replaced injectors out, to be dropped off the real-time thread.
    pub faults_out: Option<Producer<Box<FaultInjectors>>>,
}

/// The loop's state, created before the thread goes real-time.
pub struct RtLoop {
    settings: LoopSettings,
    hist: Box<HistSet>,
    spin_ns: u64,
}

impl RtLoop {
    /// Prepares the loop with its first histogram set (no spin before the deadlines).
    pub fn new(settings: LoopSettings, hist: Box<HistSet>) -> Self {
        RtLoop {
            settings,
            hist,
            spin_ns: 0,
        }
    }

    /// Spins on the clock for the last `spin_ns` before each deadline instead of sleeping
    /// through them (`rt.spin_before_deadline_us`; 0: one sleep to the deadline), see
    /// [`wait_for_deadline`]. The wake-up lateness stays measured against the deadline: with a
    /// spin it is the spin's last clock reading past it, plus whatever the sleep overran the
    /// spin by (or a preemption during the spin). The per-wake-up `getrusage` runs inside the
    /// spin, off the path from the wake-up to the feedback. A spin of a whole period or more
    /// never sleeps (the configuration allows at most half a period).
    pub fn with_spin_before_deadline_ns(mut self, spin_ns: u64) -> Self {
        self.spin_ns = spin_ns;
        self
    }

    /// Runs until stopped. `io` is the plant's IPC; `stop` is polled every wake-up.
    pub fn run<Io: CommandSource + FeedbackSink>(
        &mut self,
        engine: &mut Engine,
        io: &mut Io,
        ch: &mut LoopChannels,
        counters: &SharedCounters,
        stop: &AtomicBool,
    ) -> LoopExit {
        // iceoryx2 messages logged on this thread while the loop runs are counted, not written
        let _rt_log = crate::ipc::log::RealTimeSection::enter();
        let period = self.period_ns();
        // a sleep must block exactly when its deadline is ahead (see `blame`)
        set_timer_slack_ns(1);
        let mut st = LoopState::start(period);
        let exit = loop {
            if let Some(exit) = self.exit_before_wake_up(engine, stop) {
                break exit;
            }
            if let Some(exit) = self.serve_wake_up(&mut st, engine, io, ch, counters) {
                break exit;
            }
        };
        st.judge_last_late_response(engine, counters, period);
        // hand over what is left
        self.swap_histograms(ch);
        exit
    }

    /// One wake-up of the loop: waits for the deadline, then 1. receives, 2. steps the model
    /// (catching up), 3. publishes, then books the wake-up and 4. records its timings and
    /// hands its tick off. Moves `st` on to the next deadline; `Some` when the loop ends after
    /// this tick ([`RtLoop::exit_after_tick`]).
    #[inline]
    fn serve_wake_up<Io: CommandSource + FeedbackSink>(
        &mut self,
        st: &mut LoopState,
        engine: &mut Engine,
        io: &mut Io,
        ch: &mut LoopChannels,
        counters: &SharedCounters,
    ) -> Option<LoopExit> {
        let period = self.period_ns();
        let w = st.wake_up(io, self.spin_ns, period);
        engine.deadline_misses = st.misses_total;
        // 1. receive
        // borrowed from the result, not moved out of it (a command frame is 5 KB)
        let taken = io.take_newest();
        let rx = Rx::of(&taken, counters);
        let fault_swap = swap_faults_at_boundary(engine, ch);
        // 2. step
        let stepped = self.step(engine, ch, counters, &w, &rx, fault_swap);
        // 3. publish
        let sent = publish(engine, io, counters);
        let judged = self.book_wake_up(st, &w, counters);
        // 4. timings and hand-off
        let out = engine.outcome();
        record_timings(&mut self.hist, &w, &rx, &stepped, &sent, out);
        let plant = last_record(&w, &rx, &stepped, &sent, &judged, out);
        let cmd_last = rx.taken_by(stepped.last_has_cmd);
        hand_off(&mut ch.records, counters, &plant, out, cmd_last);
        counters.store_engine(engine);
        counters.wakeups.store(st.wakeups, Ordering::Relaxed);
        let every = self.settings.swap_every_wakeups;
        if every > 0 && st.wakeups.is_multiple_of(every) {
            self.swap_histograms(ch);
        }
        st.advance(&w, &sent, judged.cpu_ns, period);
        self.exit_after_tick(engine, counters, st.misses_total)
    }

    /// Steps the model for wake-up `w`: one step, plus with [`OverrunPolicy::CatchUp`] an
    /// extra one per missed cycle (at most `max_catch_up_ticks`). The deadline the wake-up
    /// serves is the latest one passed; step i of n stands for deadline
    /// `served - (n - 1 - i) * period`, and the command goes in at the step whose deadline is
    /// the first at or after its arrival (its send time, [`catch_up_step`]), as if it had been
    /// received on time; the steps before it keep the previous command. Each step but the
    /// last is handed off at once, unpublished ([`hand_off_catch_up`]); the first record
    /// handed off carries `fault_swap`.
    #[inline]
    fn step(
        &self,
        engine: &mut Engine,
        ch: &mut LoopChannels,
        counters: &SharedCounters,
        w: &WakeUp,
        rx: &Rx,
        mut fault_swap: bool,
    ) -> Stepped {
        let s = &self.settings;
        let steps = 1 + match s.overrun {
            OverrunPolicy::CatchUp => w.missed.min(s.max_catch_up_ticks as u64),
            OverrunPolicy::Skip => 0,
        };
        let (cmd, period) = (rx.cmd, self.period_ns());
        let apply_at = cmd.map_or(0, |c| {
            catch_up_step(c.header.send_time_ns, w.wake_ns, w.served_ns, steps, period)
        });
        let overrun = w.misses_now > 0;
        engine.tick(if apply_at == 0 { cmd } else { None }, overrun);
        for i in 1..steps {
            let swap = std::mem::take(&mut fault_swap);
            hand_off_catch_up(&mut ch.records, counters, w, rx, engine.outcome(), swap);
            engine.tick(if apply_at == i { cmd } else { None }, true);
        }
        Stepped {
            last_has_cmd: apply_at + 1 == steps,
            fault_swap,
            t_step_ns: monotonic_ns(),
        }
    }

    /// The bookkeeping of wake-up `w`, after its feedback is out: whose its misses are
    /// ([`blame`], booked in `counters`), the wake-up lateness and period histograms, and the
    /// tick's thread CPU time (the CPU clock's one reading per tick).
    #[inline]
    fn book_wake_up(
        &mut self,
        st: &mut LoopState,
        w: &WakeUp,
        counters: &SharedCounters,
    ) -> Judged {
        let cause = blame(
            w.missed,
            w.late_response,
            st.prev.as_ref(),
            w.deadline_ns,
            w.switched,
            self.period_ns(),
        );
        counters.book_misses(cause, w.misses_now, w.late_response);
        self.hist.wakeup.saturating_record(w.lateness_ns.max(1));
        if st.wakeups > 1 {
            self.hist
                .period
                .saturating_record(w.wake_ns.saturating_sub(st.prev_wake_ns).max(1));
        }
        st.prev_wake_ns = w.wake_ns;
        let cpu_now = thread_cpu_ns();
        let cpu_ns = cpu_now.saturating_sub(st.cpu_mark_ns);
        st.cpu_mark_ns = cpu_now;
        Judged { cause, cpu_ns }
    }

    /// The period, ns (at least 1).
    #[inline]
    fn period_ns(&self) -> u64 {
        self.settings.period_ns.max(1)
    }

    /// Whether the loop ends before the next wake-up: the stop flag is set
    /// ([`LoopExit::Stopped`]), or `max_ticks` were run ([`LoopExit::TickLimit`]).
    #[inline]
    fn exit_before_wake_up(&self, engine: &Engine, stop: &AtomicBool) -> Option<LoopExit> {
        if stop.load(Ordering::Relaxed) {
            return Some(LoopExit::Stopped);
        }
        match self.settings.max_ticks {
            Some(max) if engine.ticks() >= max => Some(LoopExit::TickLimit),
            _ => None,
        }
    }

    /// Whether the loop ends after a tick was handed off: a model went invalid (published to
    /// `counters` first) and the engine asks to halt on it ([`LoopExit::ModelInvalid`]), or
    /// `halt_after_misses` missed cycles were reached ([`LoopExit::HaltedOnMisses`]).
    #[inline]
    fn exit_after_tick(
        &self,
        engine: &Engine,
        counters: &SharedCounters,
        misses_total: u64,
    ) -> Option<LoopExit> {
        if let Some(first) = engine.model_invalid() {
            let which = engine.model_invalid_actuator().unwrap_or(0);
            counters.note_model_invalid(&first, which, engine.counters().models_invalid);
            if engine.halt_requested() {
                return Some(LoopExit::ModelInvalid);
            }
        }
        let halt = self.settings.halt_after_misses;
        (halt > 0 && misses_total >= halt).then_some(LoopExit::HaltedOnMisses)
    }

    /// Sends the current histograms out and continues with an empty set, if one is back and
    /// the outgoing ring has room (only this thread pushes, so room now means room at push).
    fn swap_histograms(&mut self, ch: &mut LoopChannels) {
        if ch.hist_full.is_full() {
            return;
        }
        if let Some(empty) = ch.hist_empty.pop() {
            let full = std::mem::replace(&mut self.hist, empty);
            let pushed = ch.hist_full.push(full);
            debug_assert!(pushed);
        }
    }
}

/// What the loop carries from one wake-up to the next.
struct LoopState {
    /// The deadline the next wake-up is for, CLOCK_MONOTONIC ns.
    deadline_ns: u64,
    /// The last wake-up (the loop's start before the first), ns.
    prev_wake_ns: u64,
    /// The thread's `getrusage` at the last wake-up.
    prev_usage: ThreadUsage,
    /// The thread CPU clock's last reading, ns. It is read once per tick, after its work (a
    /// system call of about 1 us, kept off the path from wake-up to publish): each tick's CPU
    /// time runs from the previous reading, so it covers the sleep before the work too (a
    /// few microseconds).
    cpu_mark_ns: u64,
    /// The previous tick's work, judged at the next wake-up (its context switches are known
    /// only then).
    prev: Option<PrevTick>,
    /// Missed cycles so far.
    misses_total: u64,
    /// Wake-ups so far.
    wakeups: u64,
}

/// What one wake-up found on the clock.
#[derive(Debug, Clone, Copy)]
struct WakeUp {
    /// The deadline it was for, ns.
    deadline_ns: u64,
    /// When it woke, ns.
    wake_ns: u64,
    /// What `getrusage` counted on the thread since the previous wake-up.
    switched: ThreadUsage,
    /// How late it woke, ns.
    lateness_ns: u64,
    /// Whole cycles slept through.
    missed: u64,
    /// The previous tick's feedback went out after the deadline it had to meet.
    late_response: bool,
    /// Missed cycles booked at this wake-up: `missed`, plus one for a late response.
    misses_now: u64,
    /// The deadline it serves: the latest one passed, ns.
    served_ns: u64,
}

impl LoopState {
    /// The state at the loop's start, `period_ns` before the first deadline: the clock, then
    /// `getrusage`, then the thread CPU clock.
    fn start(period_ns: u64) -> Self {
        let start = monotonic_ns();
        let prev_usage = thread_usage();
        let cpu_mark_ns = thread_cpu_ns();
        LoopState {
            deadline_ns: start + period_ns,
            prev_wake_ns: start,
            prev_usage,
            cpu_mark_ns,
            prev: None,
            misses_total: 0,
            wakeups: 0,
        }
    }

    /// Waits for the deadline and counts the wake-up and its misses. The one `getrusage` per
    /// tick (switches since the last wake-up) sits between the sleep and the work: after the
    /// wake-up reading, or inside the spin when there is one (`spin_ns` > 0). With a spin the
    /// publish is readied there too (its sample loaned, the ports touched), off the path from
    /// the deadline to the feedback.
    #[inline]
    fn wake_up<Io: FeedbackSink>(&mut self, io: &mut Io, spin_ns: u64, period_ns: u64) -> WakeUp {
        let deadline = self.deadline_ns;
        let (wake, usage) = wait_for_deadline(&mut Monotonic, deadline, spin_ns, || {
            let usage = thread_usage();
            if spin_ns > 0 {
                io.prepare();
            }
            usage
        });
        let switched = usage.since(&self.prev_usage);
        self.prev_usage = usage;
        self.wakeups += 1;
        let lateness = wake.saturating_sub(deadline);
        let missed = lateness / period_ns;
        let late_response = self.prev.is_some_and(|p| p.late_response);
        let misses_now = missed + late_response as u64;
        self.misses_total += misses_now;
        WakeUp {
            deadline_ns: deadline,
            wake_ns: wake,
            switched,
            lateness_ns: lateness,
            missed,
            late_response,
            misses_now,
            served_ns: deadline + missed * period_ns,
        }
    }

    /// Moves on past wake-up `w`, whose publish gave `sent` (`cpu_ns` of thread CPU time): the
    /// next deadline keeps the phase, skipping the cycles already missed, and the tick is kept
    /// to be judged at the next wake-up.
    #[inline]
    fn advance(&mut self, w: &WakeUp, sent: &Sent, cpu_ns: u64, period_ns: u64) {
        self.deadline_ns = w.served_ns + period_ns;
        self.prev = Some(PrevTick {
            wall_ns: sent.end_ns.saturating_sub(w.wake_ns),
            cpu_ns,
            end_ns: sent.end_ns,
            // published after the deadline it had to meet (the next one)
            late_response: sent.t_fb_ns > self.deadline_ns,
        });
    }

    /// After the loop: the last tick's late response, if any, is judged now (no sleep since
    /// its work) and booked, in `counters` and the engine's miss count.
    fn judge_last_late_response(
        &self,
        engine: &mut Engine,
        counters: &SharedCounters,
        period_ns: u64,
    ) {
        if let Some(p) = self.prev.filter(|p| p.late_response) {
            let switched = thread_usage().since(&self.prev_usage);
            let cause = blame(0, true, Some(&p), self.deadline_ns, switched, period_ns);
            counters.book_misses(cause, 1, true);
            engine.deadline_misses = self.misses_total + 1;
        }
    }
}

/// The command taken at one wake-up.
#[derive(Debug, Clone, Copy)]
struct Rx<'a> {
    /// The newest command sample, if one came.
    cmd: Option<&'a CommandFrame>,
    /// How many samples were taken.
    drained: u32,
    /// When receiving ended, ns.
    t_rx_ns: u64,
}

impl<'a> Rx<'a> {
    /// The command in what `take_newest` gave (borrowed, not moved: a command frame is 5 KB),
    /// with the clock read after it; a receive error counts as an IPC error and nothing
    /// received.
    #[inline]
    fn of(
        taken: &'a Result<(Option<CommandFrame>, u32), IpcError>,
        counters: &SharedCounters,
    ) -> Self {
        let (cmd, drained) = match taken {
            Ok((c, n)) => (c.as_ref(), *n),
            Err(_) => {
                counters.ipc_errors.fetch_add(1, Ordering::Relaxed);
                (None, 0)
            }
        };
        Rx {
            cmd,
            drained,
            t_rx_ns: monotonic_ns(),
        }
    }

    /// The command, for a step that `took` it (else none).
    #[inline]
    fn taken_by(&self, took: bool) -> Option<&'a CommandFrame> {
        self.cmd.filter(|_| took)
    }

    /// The command's header and the drain count as the record of a step carries them: zero
    /// unless the step `took` the command (the header zero too when none came).
    #[inline]
    fn record_of(&self, took: bool) -> (CommandHeader, u32) {
        let header = self
            .taken_by(took)
            .map_or_else(CommandHeader::default, |c| c.header);
        (header, if took { self.drained } else { 0 })
    }
}

/// Swaps in a new fault schedule at this tick boundary, if one came: only when the old
/// injectors can be handed back (never freed here) and the tick marking the swap can be
/// handed off (only this thread pushes, so room now is room at push): a swap never lands on
/// a dropped tick. `true` when swapped.
#[inline]
fn swap_faults_at_boundary(engine: &mut Engine, ch: &mut LoopChannels) -> bool {
    let (Some(fin), Some(fout)) = (ch.faults_in.as_mut(), ch.faults_out.as_mut()) else {
        return false;
    };
    if fout.is_full() || !ch.records.has_room() {
        return false;
    }
    let Some(mut next) = fin.pop() else {
        return false;
    };
    engine.swap_faults(&mut next);
    let _ = fout.push(next);
    true
}

/// What the model steps of one wake-up leave for its last record.
#[derive(Debug, Clone, Copy)]
struct Stepped {
    /// The last step took the command.
    last_has_cmd: bool,
    /// The fault swap is still to be marked (no catch-up record carried it).
    fault_swap: bool,
    /// When the steps ended, ns.
    t_step_ns: u64,
}

/// Hands off the step just run as a catch-up record of wake-up `w` (not published; the
/// command and its drain count only when that step took it), ending now. A full ring drops it
/// and counts it.
#[inline]
fn hand_off_catch_up(
    ring: &mut TickProducer,
    counters: &SharedCounters,
    w: &WakeUp,
    rx: &Rx,
    out: &TickOutcome,
    fault_swap: bool,
) {
    let has_cmd = out.received != Received::Nothing;
    let (command, commands_drained) = rx.record_of(has_cmd);
    let plant = PlantTick {
        deadline_ns: w.deadline_ns,
        wake_ns: w.wake_ns,
        end_ns: monotonic_ns(),
        rx: out.received.rx_kind(),
        published: false,
        commands_drained,
        fault_swap,
        command,
        feedback: out.feedback.header,
        ..PlantTick::default()
    };
    hand_off(ring, counters, &plant, out, rx.taken_by(has_cmd));
}

/// [`push_tick`], counting a dropped tick in `counters`.
#[inline]
fn hand_off(
    ring: &mut TickProducer,
    counters: &SharedCounters,
    plant: &PlantTick,
    out: &TickOutcome,
    command: Option<&CommandFrame>,
) {
    if !push_tick(ring, plant, out, command) {
        counters.records_dropped.fetch_add(1, Ordering::Relaxed);
    }
}

/// What the publish of one wake-up gave.
#[derive(Debug, Clone, Copy)]
struct Sent {
    /// The feedback was published (a failed publish is recorded as not published).
    published: bool,
    /// When the feedback was out (its publish returned), ns.
    t_fb_ns: u64,
    /// When publishing ended (the shadow too), ns: the end of the tick's work.
    end_ns: u64,
}

/// Publishes the last step's feedback, stamped with the clock just before, then the shadow
/// comparison if there is one; each failure counts as an IPC error (the error is Copy:
/// nothing to free).
#[inline]
fn publish<Io: FeedbackSink>(engine: &mut Engine, io: &mut Io, counters: &SharedCounters) -> Sent {
    engine.stamp_publish_time(monotonic_ns());
    let out = engine.outcome();
    let published = io.publish(&out.feedback).is_ok();
    if !published {
        counters.ipc_errors.fetch_add(1, Ordering::Relaxed);
    }
    let t_fb_ns = monotonic_ns();
    if let Some(sh) = &out.shadow {
        if io.publish_shadow(sh).is_err() {
            counters.ipc_errors.fetch_add(1, Ordering::Relaxed);
        }
    }
    Sent {
        published,
        t_fb_ns,
        end_ns: monotonic_ns(),
    }
}

/// How the bookkeeping judged one wake-up.
#[derive(Debug, Clone, Copy)]
struct Judged {
    /// Whose its misses are.
    cause: MissCause,
    /// The tick's thread CPU time, ns (see [`LoopState::cpu_mark_ns`]).
    cpu_ns: u64,
}

/// Records the timings of wake-up `w` (its last step's outcome `out`): the three phases, the
/// compute time, the response the device under test sees (feedback out, minus the deadline
/// served) and, when the last step applied a command, that command's age at the wake-up.
#[inline]
fn record_timings(
    h: &mut HistSet,
    w: &WakeUp,
    rx: &Rx,
    stepped: &Stepped,
    sent: &Sent,
    out: &TickOutcome,
) {
    let (wake, t_rx, t_step, end) = (w.wake_ns, rx.t_rx_ns, stepped.t_step_ns, sent.end_ns);
    h.phase_receive
        .saturating_record(t_rx.saturating_sub(wake).max(1));
    h.phase_step
        .saturating_record(t_step.saturating_sub(t_rx).max(1));
    h.phase_publish
        .saturating_record(end.saturating_sub(t_step).max(1));
    h.compute.saturating_record(end.saturating_sub(wake).max(1));
    let response = sent.t_fb_ns.saturating_sub(w.served_ns);
    h.response.saturating_record(response.max(1));
    let fbh = out.feedback.header;
    if fbh.command_send_time_ns != 0 && out.received == Received::Applied {
        h.command_age
            .saturating_record(wake.saturating_sub(fbh.command_send_time_ns).max(1));
    }
}

/// The record of wake-up `w`'s last step (`out`), the one published: its timings, misses and
/// their cause, and the command and its drain count when that step took it.
#[inline]
fn last_record(
    w: &WakeUp,
    rx: &Rx,
    stepped: &Stepped,
    sent: &Sent,
    judged: &Judged,
    out: &TickOutcome,
) -> PlantTick {
    let (t_step, end, took) = (stepped.t_step_ns, sent.end_ns, stepped.last_has_cmd);
    let (command, commands_drained) = rx.record_of(took);
    PlantTick {
        deadline_ns: w.deadline_ns,
        wake_ns: w.wake_ns,
        end_ns: end,
        receive_ns: sat32(rx.t_rx_ns - w.wake_ns),
        step_ns: sat32(t_step - rx.t_rx_ns),
        publish_ns: sat32(end - t_step),
        missed_before: sat32(w.missed),
        miss_cause: judged.cause,
        rx: if took {
            out.received.rx_kind()
        } else {
            RxKind::None
        },
        published: sent.published,
        commands_drained,
        cpu_ns: sat32(judged.cpu_ns),
        fault_swap: stepped.fault_swap,
        command,
        feedback: out.feedback.header,
    }
}

/// Hands one whole tick to the non-real-time side: `plant`, and each actuator's part from the
/// engine's outcome (`command`: the sample as received, when this tick took it). `false`
/// when the ring has no room (the tick is dropped whole; [`hand_off`] counts it).
#[inline]
fn push_tick(
    ring: &mut TickProducer,
    plant: &PlantTick,
    out: &TickOutcome,
    command: Option<&CommandFrame>,
) -> bool {
    let n = command.map_or(0, |c| (c.header.count as usize).min(out.actuators.len()));
    let parts = out.actuators.iter().enumerate().map(|(i, a)| ActuatorTick {
        rx: a.received.rx_kind(),
        command: match command {
            Some(c) if i < n => c.entries[i],
            _ => CommandEntry::default(),
        },
        applied: (&a.inputs).into(),
        feedback: out.feedback.entries[i],
    });
    ring.push_tick(plant, parts)
}

/// The previous tick's work, as the next wake-up judges it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PrevTick {
    /// Wall time of its work, wake-up to the end of publishing, ns.
    pub wall_ns: u64,
    /// Thread CPU time of its work, ns (read once per tick after the work: from the previous
    /// tick's reading, so the sleep before the work is in it too).
    pub cpu_ns: u64,
    /// When its work ended, CLOCK_MONOTONIC ns.
    pub end_ns: u64,
    /// Its feedback went out after the deadline it had to meet (the next one).
    pub late_response: bool,
}

/// Whose fault the misses found at a wake-up are: `missed` whole cycles slept through, plus
/// one if the previous tick's feedback went out late (`late_response`).
///
/// `deadline_ns` is the deadline this wake-up was for, `switched` what `getrusage` counted on
/// this thread since the previous wake-up, `prev` the previous tick's work.
///
/// - When the previous tick's work ended before this deadline, the thread then slept (one
///   voluntary switch) and the wake-up came late: the OS's ([`MissCause::LateWakeup`]).
/// - Otherwise the work itself ran into this deadline, so the sleep returned at once (the
///   loop sets its thread's timer slack to 1 ns: with Linux's default 50 us slack a sleep for
///   a deadline just passed still blocks) and every voluntary switch since the last wake-up
///   happened inside our work: if there was one, the
///   thread blocked in our code (a futex, a page fault, an iceoryx2 retry, a sleep) and the
///   miss is ours ([`MissCause::ComputeOverrun`]). Ours too when the work ran a whole period
///   both in thread CPU time and in wall time (CPU-bound). What remains is a tick that was
///   only preempted (involuntary switches, or a VM stall): the OS's.
pub fn blame(
    missed: u64,
    late_response: bool,
    prev: Option<&PrevTick>,
    deadline_ns: u64,
    switched: ThreadUsage,
    period_ns: u64,
) -> MissCause {
    if missed == 0 && !late_response {
        return MissCause::None;
    }
    let Some(p) = prev else {
        return MissCause::LateWakeup; // before the first tick: only the OS ran
    };
    if p.end_ns < deadline_ns {
        return MissCause::LateWakeup;
    }
    if switched.voluntary_switches > 0 || p.cpu_ns.min(p.wall_ns) >= period_ns {
        MissCause::ComputeOverrun
    } else {
        MissCause::LateWakeup
    }
}

/// Which of `steps` model steps run at one wake-up gets a command sent at `send_time_ns`:
/// step `i` stands for deadline `served_ns - (steps - 1 - i) * period_ns`, and the command
/// goes in at the first step whose deadline is at or after its arrival, as if it had been
/// received on time. A send time of 0, or one after the wake-up (a clock the plant cannot
/// trust), counts as arriving at the wake-up: the last step.
pub fn catch_up_step(
    send_time_ns: u64,
    wake_ns: u64,
    served_ns: u64,
    steps: u64,
    period_ns: u64,
) -> u64 {
    let last = steps.saturating_sub(1);
    let arrival = if send_time_ns == 0 || send_time_ns > wake_ns {
        wake_ns
    } else {
        send_time_ns
    };
    let first_deadline = served_ns.saturating_sub(last * period_ns);
    if arrival <= first_deadline {
        return 0;
    }
    (arrival - first_deadline)
        .div_ceil(period_ns.max(1))
        .min(last)
}

/// The most catch-up steps that fit in one period for a model whose step takes `step_ns`
/// (measured): all `1 + n` steps of a wake-up must fit in `budget_pct` percent of the period,
/// so `n = floor(period * budget_pct / 100 / step_ns) - 1`, never above `requested`.
pub fn catch_up_bound(requested: u32, period_ns: u64, step_ns: u64, budget_pct: u64) -> u32 {
    let budget = period_ns.saturating_mul(budget_pct) / 100;
    let fit = budget / step_ns.max(1);
    (fit.saturating_sub(1).min(u32::MAX as u64) as u32).min(requested)
}

/// Share of the period the steps of one wake-up may use, percent (the rest is left for a
/// late wake-up, receiving and publishing): the same share as the start-up budget check's,
/// [`super::engine::STEP_BUDGET_FRACTION`].
pub const CATCH_UP_BUDGET_PCT: u64 = (super::engine::STEP_BUDGET_FRACTION * 100.0) as u64;

/// Measures one model step of `engine`'s model (on a copy, off the real-time thread): the
/// median of `samples` timed ticks after as many warm-up ticks, ns (at least 1).
pub fn measure_step_ns(engine: &Engine, samples: usize) -> u64 {
    let t = super::engine::time_ticks(engine, None, samples, samples);
    t[t.len() / 2]
}

#[inline]
fn sat32(v: u64) -> u32 {
    v.min(u32::MAX as u64) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 1_000_000;

    fn switches(voluntary: u64, involuntary: u64) -> ThreadUsage {
        ThreadUsage {
            voluntary_switches: voluntary,
            involuntary_switches: involuntary,
            ..ThreadUsage::default()
        }
    }

    #[test]
    fn blame_tells_blocking_from_preemption() {
        let d = 10 * P; // the deadline of this wake-up
        let quick = PrevTick {
            wall_ns: 50_000,
            cpu_ns: 40_000,
            end_ns: d - P + 50_000,
            late_response: false,
        };
        // a genuinely late wake-up: the work ended in time, the thread slept (one voluntary
        // switch, or more if it was woken spuriously), the OS woke it two periods late
        for v in [1, 2] {
            assert_eq!(
                blame(2, false, Some(&quick), d, switches(v, 3), P),
                MissCause::LateWakeup
            );
        }
        // nothing missed: no cause
        assert_eq!(
            blame(0, false, Some(&quick), d, switches(1, 0), P),
            MissCause::None
        );
        // the work ran into the deadline and blocked inside (the sleep did not block)
        let blocked = PrevTick {
            wall_ns: 5 * P,
            cpu_ns: 30_000,
            end_ns: d + 4 * P,
            late_response: true,
        };
        assert_eq!(
            blame(4, true, Some(&blocked), d, switches(1, 0), P),
            MissCause::ComputeOverrun
        );
        // the same wall time without a voluntary switch and little CPU: only preempted
        assert_eq!(
            blame(4, true, Some(&blocked), d, switches(0, 5), P),
            MissCause::LateWakeup
        );
        // CPU-bound for a period: ours even when also preempted
        let burning = PrevTick {
            cpu_ns: 5 * P,
            ..blocked
        };
        assert_eq!(
            blame(4, true, Some(&burning), d, switches(0, 5), P),
            MissCause::ComputeOverrun
        );
        // a late response alone (the next wake-up missed no whole cycle) is blamed the same way
        let late = PrevTick {
            wall_ns: 1_300_000,
            cpu_ns: 20_000,
            end_ns: d + 300_000,
            late_response: true,
        };
        assert_eq!(
            blame(0, true, Some(&late), d, switches(1, 0), P),
            MissCause::ComputeOverrun
        );
        assert_eq!(
            blame(0, true, Some(&late), d, switches(0, 2), P),
            MissCause::LateWakeup
        );
        // before any tick only the OS ran
        assert_eq!(
            blame(3, false, None, d, switches(0, 0), P),
            MissCause::LateWakeup
        );
    }

    #[test]
    fn a_late_command_goes_in_where_it_arrived() {
        let served = 100 * P; // deadlines 96..=100 ms, 5 steps
        let wake = served + 300_000;
        assert_eq!(catch_up_step(96 * P - 1, wake, served, 5, P), 0);
        assert_eq!(catch_up_step(96 * P, wake, served, 5, P), 0);
        assert_eq!(catch_up_step(96 * P + 1, wake, served, 5, P), 1);
        assert_eq!(catch_up_step(98 * P + 500_000, wake, served, 5, P), 3);
        assert_eq!(catch_up_step(served + 1, wake, served, 5, P), 4);
        // no send time, or one from a clock ahead of ours: arrived at the wake-up
        assert_eq!(catch_up_step(0, wake, served, 5, P), 4);
        assert_eq!(catch_up_step(wake + 1, wake, served, 5, P), 4);
        // one step: always that one
        assert_eq!(catch_up_step(1, wake, served, 1, P), 0);
    }

    #[test]
    fn catch_up_is_bounded_by_what_fits_in_a_period() {
        // 0.2 us steps: the requested 10 fit
        assert_eq!(catch_up_bound(10, P, 200, 50), 10);
        // 150 us steps: 500 us hold 3 steps, so 2 extra
        assert_eq!(catch_up_bound(10, P, 150_000, 50), 2);
        // a step longer than the budget: no catch-up
        assert_eq!(catch_up_bound(10, P, 600_000, 50), 0);
        // the reference model at its substeps: whatever the request, the steps fit
        let cfg =
            crate::config::HilConfig::load(std::path::Path::new("hil-config/gt-fuel.toml"), &[])
                .expect("config");
        let engine = Engine::new(&cfg, crate::rt::engine::PlantMode::Reference);
        let step = measure_step_ns(&engine, 5);
        let n = catch_up_bound(1_000_000, P, step, CATCH_UP_BUDGET_PCT);
        assert!(n < 1_000_000);
        assert!(
            (n as u64 + 1) * step <= P * CATCH_UP_BUDGET_PCT / 100,
            "{n} x {step} ns"
        );
        assert_eq!(engine.ticks(), 0, "measured on a copy");
    }
}
