//! The fixed-period loop: absolute deadlines on CLOCK_MONOTONIC, the overrun policy, the
//! timing histograms and the hand-off of records to the non-real-time side.
//!
//! Nothing here allocates, locks, logs or does I/O other than the IPC and the sleep: the
//! histograms are bounded, the rings pre-sized, the counters atomics.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::clock::{monotonic_ns, sleep_until_ns, thread_cpu_ns};
use super::engine::{Engine, Received};
use crate::config::OverrunPolicy;
use crate::faults::FaultInjector;
use crate::ipc::{CommandSource, FeedbackSink};
use crate::model::ModelInvalid;
use crate::telemetry::tick::{MissCause, RxKind, TickRecord};
use crate::telemetry::{Consumer, HistSet, Producer};
use crate::wire::Command;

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
}

impl SharedCounters {
    /// Publishes the engine's model-validity state (the first invalid value once, then the
    /// count): a few relaxed loads per tick, a handful of stores once.
    #[inline]
    pub fn note_model_invalid(&self, first: &ModelInvalid, models_invalid: u64) {
        if self.models_invalid.load(Ordering::Relaxed) == models_invalid {
            return;
        }
        if self.models_invalid.load(Ordering::Relaxed) == 0 {
            for (slot, w) in self.model_invalid_words.iter().zip(first.to_words()) {
                slot.store(w, Ordering::Relaxed);
            }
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
    /// Tick records out.
    pub records: Producer<TickRecord>,
    /// Full histogram sets out.
    pub hist_full: Producer<Box<HistSet>>,
    /// Empty histogram sets back in.
    pub hist_empty: Consumer<Box<HistSet>>,
    /// New fault injectors in (built off the real-time thread), swapped in at a tick boundary.
    pub faults_in: Option<Consumer<Box<FaultInjector>>>,
    /// Replaced injectors out, to be dropped off the real-time thread.
    pub faults_out: Option<Producer<Box<FaultInjector>>>,
}

/// The loop's state, created before the thread goes real-time.
pub struct RtLoop {
    settings: LoopSettings,
    hist: Box<HistSet>,
}

impl RtLoop {
    /// Prepares the loop with its first histogram set.
    pub fn new(settings: LoopSettings, hist: Box<HistSet>) -> Self {
        RtLoop { settings, hist }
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
        let s = self.settings;
        // iceoryx2 messages logged on this thread while the loop runs are counted, not written
        let _rt_log = crate::ipc::log::RealTimeSection::enter();
        let period = s.period_ns.max(1);
        let start = monotonic_ns();
        let mut deadline = start + period;
        let mut prev_wake = start;
        let mut prev_compute = 0u64;
        let mut misses_total = 0u64;
        let mut wakeups = 0u64;
        let exit = loop {
            if stop.load(Ordering::Relaxed) {
                break LoopExit::Stopped;
            }
            if let Some(max) = s.max_ticks {
                if engine.ticks() >= max {
                    break LoopExit::TickLimit;
                }
            }
            sleep_until_ns(deadline);
            let wake = monotonic_ns();
            wakeups += 1;
            let lateness = wake.saturating_sub(deadline);
            let missed = lateness / period;
            let cpu_start = thread_cpu_ns();
            // Ours when the previous tick's own work took a whole period or more both in thread
            // CPU time and in wall time: CPU time below a period means we were preempted (the
            // OS's), and on a VM a host stall can be booked as CPU time larger than the wall
            // time it spanned, which is not ours either. Otherwise the OS woke us late.
            let cause = if missed == 0 {
                MissCause::None
            } else if prev_compute >= period {
                MissCause::ComputeOverrun
            } else {
                MissCause::LateWakeup
            };
            match cause {
                MissCause::LateWakeup => {
                    counters
                        .misses_late_wakeup
                        .fetch_add(missed, Ordering::Relaxed);
                }
                MissCause::ComputeOverrun => {
                    counters
                        .misses_compute_overrun
                        .fetch_add(missed, Ordering::Relaxed);
                }
                MissCause::None => {}
            }
            misses_total += missed;
            engine.deadline_misses = misses_total;
            self.hist.wakeup.saturating_record(lateness.max(1));
            if wakeups > 1 {
                self.hist
                    .period
                    .saturating_record(wake.saturating_sub(prev_wake).max(1));
            }
            prev_wake = wake;

            // 1. receive
            let (cmd, drained) = match io.take_newest() {
                Ok(x) => x,
                Err(_) => {
                    counters.ipc_errors.fetch_add(1, Ordering::Relaxed);
                    (None, 0)
                }
            };
            let t_rx = monotonic_ns();

            // a new fault schedule takes effect at this tick boundary
            let mut fault_swap = false;
            if let (Some(fin), Some(fout)) = (ch.faults_in.as_mut(), ch.faults_out.as_mut()) {
                // only swap when the old injector can be handed back (never freed here) and
                // the record marking the swap can be handed off (only this thread pushes, so
                // room now is room at push): a swap never lands on a dropped record
                if !fout.is_full() && !ch.records.is_full() {
                    if let Some(mut next) = fin.pop() {
                        engine.swap_faults(&mut next);
                        let _ = fout.push(next);
                        fault_swap = true;
                    }
                }
            }

            // 2. step (catch-up: extra steps for the missed cycles)
            let steps = 1 + match s.overrun {
                OverrunPolicy::CatchUp => missed.min(s.max_catch_up_ticks as u64),
                OverrunPolicy::Skip => 0,
            };
            let mut out = engine.tick(cmd.as_ref(), missed > 0);
            for _ in 1..steps {
                let mut rec = TickRecord {
                    deadline_ns: deadline,
                    wake_ns: wake,
                    end_ns: monotonic_ns(),
                    applied: out.inputs,
                    feedback: out.feedback,
                    published: false,
                    ..TickRecord::default()
                };
                if out.received != Received::Nothing {
                    rec.rx = rx_kind(out.received);
                    rec.command_rx = cmd.unwrap_or_default();
                    rec.commands_drained = drained;
                }
                rec.fault_swap = std::mem::take(&mut fault_swap);
                if !ch.records.push(rec) {
                    counters.records_dropped.fetch_add(1, Ordering::Relaxed);
                }
                out = engine.tick(None, true);
            }
            let t_step = monotonic_ns();

            // 3. publish
            let mut fb = out.feedback;
            fb.publish_time_ns = monotonic_ns();
            // a failed publish is recorded as not published (the error is Copy: nothing to free)
            let published = io.publish(&fb).is_ok();
            if !published {
                counters.ipc_errors.fetch_add(1, Ordering::Relaxed);
            }
            if let Some(sh) = &out.shadow {
                if io.publish_shadow(sh).is_err() {
                    counters.ipc_errors.fetch_add(1, Ordering::Relaxed);
                }
            }
            let end = monotonic_ns();
            let cpu_ns = thread_cpu_ns().saturating_sub(cpu_start);

            // 4. timings and hand-off
            let h = &mut self.hist;
            h.phase_receive
                .saturating_record(t_rx.saturating_sub(wake).max(1));
            h.phase_step
                .saturating_record(t_step.saturating_sub(t_rx).max(1));
            h.phase_publish
                .saturating_record(end.saturating_sub(t_step).max(1));
            h.compute.saturating_record(end.saturating_sub(wake).max(1));
            if fb.command_send_time_ns != 0 && out.received == Received::Applied {
                h.command_age
                    .saturating_record(wake.saturating_sub(fb.command_send_time_ns).max(1));
            }
            let rec = TickRecord {
                deadline_ns: deadline,
                wake_ns: wake,
                end_ns: end,
                receive_ns: sat32(t_rx - wake),
                step_ns: sat32(t_step - t_rx),
                publish_ns: sat32(end - t_step),
                missed_before: sat32(missed),
                miss_cause: cause,
                rx: if steps == 1 {
                    rx_kind(out.received)
                } else {
                    RxKind::None
                },
                published,
                commands_drained: if steps == 1 { drained } else { 0 },
                command_rx: if steps == 1 {
                    cmd.unwrap_or(Command::default())
                } else {
                    Command::default()
                },
                applied: out.inputs,
                feedback: fb,
                cpu_ns: sat32(cpu_ns),
                fault_swap,
            };
            if !ch.records.push(rec) {
                counters.records_dropped.fetch_add(1, Ordering::Relaxed);
            }
            let c = engine.counters();
            counters.ticks.store(engine.ticks(), Ordering::Relaxed);
            counters.wakeups.store(wakeups, Ordering::Relaxed);
            counters
                .commands_applied
                .store(c.commands_applied, Ordering::Relaxed);
            counters
                .commands_rejected
                .store(c.commands_rejected, Ordering::Relaxed);
            counters
                .watchdog_trips
                .store(c.watchdog_trips, Ordering::Relaxed);
            counters
                .stale
                .store(engine.stale() as u64, Ordering::Relaxed);
            if s.swap_every_wakeups > 0 && wakeups.is_multiple_of(s.swap_every_wakeups) {
                self.swap_histograms(ch);
            }
            prev_compute = cpu_ns.min(end.saturating_sub(wake));
            // next deadline: keep the phase, skipping the cycles already missed
            deadline += period * (missed + 1);
            if let Some(first) = engine.model_invalid() {
                counters.note_model_invalid(&first, c.models_invalid);
                if engine.halt_requested() {
                    break LoopExit::ModelInvalid;
                }
            }
            if s.halt_after_misses > 0 && misses_total >= s.halt_after_misses {
                break LoopExit::HaltedOnMisses;
            }
        };
        // hand over what is left
        self.swap_histograms(ch);
        exit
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

#[inline]
fn sat32(v: u64) -> u32 {
    v.min(u32::MAX as u64) as u32
}

#[inline]
fn rx_kind(r: Received) -> RxKind {
    match r {
        Received::Nothing => RxKind::None,
        Received::Applied => RxKind::Applied,
        Received::Rejected(_) => RxKind::Rejected,
    }
}
