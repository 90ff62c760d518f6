//! The non-real-time side of a run: the signal handlers and the tokio runtime, then the loop
//! that drains the record ring into the sink, merges the histograms, answers fault-control
//! requests, publishes the status, logs the periodic report lines and sends the sd_notify
//! keep-alive.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use tokio::signal::unix::Signal;

use super::rt_thread::RtThread;
use super::{RunSink, ServerError};
use crate::config::{HilConfig, ModelInvalidAction};
use crate::faults::FaultInjectors;
use crate::ipc::iox::{IoxFaultControl, IoxStatusPublisher};
use crate::notify::Notifier;
use crate::rt::looper::SharedCounters;
use crate::telemetry::tick::ActuatorTick;
use crate::telemetry::{summary, Consumer, HistSet, IntervalLog, Producer, TickConsumer};
use crate::wire::{Status, ABI_VERSION, FAULT_ACK_APPLIED, FAULT_ACK_BUSY, FAULT_ACK_REJECTED};

/// SIGTERM and SIGINT, caught from the moment they are created.
pub(super) struct Signals {
    term: Signal,
    int: Signal,
}

/// The current-thread runtime and, with it, the SIGTERM and SIGINT handlers. A signal that
/// arrives before the loop polls them is kept and seen at its first poll.
pub(super) fn runtime_and_signals() -> Result<(tokio::runtime::Runtime, Signals), ServerError> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| ServerError::Runtime(e.to_string()))?;
    let signals = {
        let _in_runtime = runtime.enter();
        use tokio::signal::unix::{signal, SignalKind};
        let term = signal(SignalKind::terminate())
            .map_err(|e| ServerError::Runtime(format!("SIGTERM handler: {e}")))?;
        let int = signal(SignalKind::interrupt())
            .map_err(|e| ServerError::Runtime(format!("SIGINT handler: {e}")))?;
        Signals { term, int }
    };
    Ok((runtime, signals))
}

/// The non-real-time side's ends of the rings.
pub(super) struct NrtEnds {
    /// Whole ticks from the loop.
    pub(super) records: TickConsumer,
    /// Full histogram sets from the loop.
    pub(super) hist_full: Consumer<Box<HistSet>>,
    /// Emptied histogram sets back to the loop.
    pub(super) hist_empty: Producer<Box<HistSet>>,
    /// New fault injectors to the loop.
    pub(super) faults_new: Producer<Box<FaultInjectors>>,
    /// Replaced fault injectors back from the loop (dropped here).
    pub(super) faults_old: Consumer<Box<FaultInjectors>>,
}

/// The non-real-time side's own iceoryx2 ports: the status publisher and fault control.
pub(super) struct NrtPorts {
    status: IoxStatusPublisher,
    fault_control: IoxFaultControl,
}

impl NrtPorts {
    /// Creates both ports, fault control before status (the status publisher also publishes
    /// the plant's `description`).
    pub(super) fn create(
        cfg: &HilConfig,
        description: &crate::wire::PlantDescription,
    ) -> Result<NrtPorts, ServerError> {
        // fault control first: a client that has seen the status service may rely on the
        // fault-control service being there too
        let fault_control = IoxFaultControl::create(cfg)?;
        Ok(NrtPorts {
            status: IoxStatusPublisher::create(cfg, description)?,
            fault_control,
        })
    }
}

/// Sends READY=1 to systemd (when started under it) and returns the notifier for the
/// keep-alive and STOPPING=1.
pub(super) fn notify_ready(cfg: &HilConfig) -> Option<Notifier> {
    let notifier = Notifier::from_env();
    if let Some(n) = &notifier {
        let msg = format!("READY=1\nSTATUS=serving {}", cfg.server.ipc.service_prefix);
        if let Err(e) = n.send(&msg) {
            tracing::warn!("sd_notify READY: {e}");
        }
    }
    notifier
}

/// The state of the non-real-time side.
pub(super) struct Nrt<'a> {
    ends: NrtEnds,
    ports: NrtPorts,
    /// The histograms merged so far.
    pub(super) merged: Merged,
    /// The TOML of accepted schedules not yet swapped in, in order (empty: cleared).
    pending_faults: VecDeque<String>,
    /// The request ids waiting for their schedule to be swapped in, in order.
    awaiting_ack: VecDeque<u32>,
    fault_counts: FaultCounts,
    counters: Arc<SharedCounters>,
    notifier: Option<Notifier>,
    last_ticks: u64,
    invalid_logged: bool,
    on_model_invalid: ModelInvalidAction,
    tick_s: f64,
    names: Vec<String>,
    /// The actuator parts of the tick being drained (allocated once).
    parts: Vec<ActuatorTick>,
    sink: &'a mut dyn RunSink,
    /// The interval log (`latency.hlog`) of a run with an output directory.
    pub(super) interval_log: Option<IntervalLog>,
}

impl<'a> Nrt<'a> {
    /// The non-real-time side over its ends of the rings and its ports.
    pub(super) fn new(
        cfg: &HilConfig,
        ends: NrtEnds,
        ports: NrtPorts,
        counters: &Arc<SharedCounters>,
        notifier: Option<Notifier>,
        sink: &'a mut dyn RunSink,
    ) -> Nrt<'a> {
        let t = &cfg.server.telemetry;
        Nrt {
            ends,
            ports,
            merged: Merged {
                cumulative: HistSet::new(t.histogram_max_ns),
                interval: HistSet::new(t.histogram_max_ns),
            },
            pending_faults: VecDeque::new(),
            awaiting_ack: VecDeque::new(),
            fault_counts: FaultCounts::default(),
            counters: Arc::clone(counters),
            notifier,
            last_ticks: 0,
            invalid_logged: false,
            on_model_invalid: cfg.server.rt.on_model_invalid,
            tick_s: cfg.tick_s(),
            names: cfg.actuator_names(),
            parts: Vec::with_capacity(cfg.actuators.len()),
            sink,
            interval_log: None,
        }
    }

    /// Serves until a signal, the duration or the end of the loop; then sends STOPPING=1.
    pub(super) fn serve(
        &mut self,
        runtime: &tokio::runtime::Runtime,
        signals: &mut Signals,
        duration: Option<Duration>,
        report_every: Duration,
        rt: &RtThread,
    ) {
        // keep-alive at half systemd's watchdog period, only while the loop makes progress
        let keepalive_every = self
            .notifier
            .as_ref()
            .and_then(|n| n.watchdog())
            .map(|w| w / 2)
            .unwrap_or(Duration::from_secs(3600));
        runtime.block_on(async {
            let mut drain = tokio::time::interval(Duration::from_millis(20));
            // fault-control requests and their answers: a change is answered within a few ms
            let mut fault_poll = tokio::time::interval(Duration::from_millis(2));
            fault_poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            let mut report = tokio::time::interval(report_every);
            let mut status = tokio::time::interval(Duration::from_secs(1));
            let mut keepalive = tokio::time::interval(keepalive_every);
            report.tick().await;
            let deadline = duration.map(|d| tokio::time::Instant::now() + d);
            loop {
                let until_deadline = async {
                    match deadline {
                        Some(d) => tokio::time::sleep_until(d).await,
                        None => std::future::pending::<()>().await,
                    }
                };
                tokio::select! {
                    _ = signals.int.recv() => { tracing::info!("SIGINT: stopping"); break; }
                    _ = signals.term.recv() => { tracing::info!("SIGTERM: stopping"); break; }
                    _ = until_deadline => { break; }
                    _ = drain.tick() => {
                        self.ports.status.serve_late_subscribers();
                        self.drain();
                        self.log_model_invalid_once();
                        if rt.is_finished() { break; }
                    }
                    _ = fault_poll.tick() => {
                        self.ack_swapped_faults();
                        self.take_fault_request();
                    }
                    _ = status.tick() => self.publish_status(1),
                    _ = report.tick() => {
                        log_interval(&self.counters, &self.merged.interval, &self.names);
                        self.write_interval_log();
                        self.merged.interval.reset();
                    }
                    _ = keepalive.tick() => self.keep_alive(),
                }
            }
        });
        if let Some(n) = &self.notifier {
            let _ = n.send("STOPPING=1");
        }
    }

    /// Appends the interval histograms to the interval log, if there is one; a write error
    /// is logged and ends the log (never the run).
    pub(super) fn write_interval_log(&mut self) {
        if let Some(log) = self.interval_log.as_mut() {
            if let Err(e) = log.write_interval(&self.merged.interval) {
                tracing::warn!("interval log: {e}; no more intervals are written");
            }
        }
    }

    /// Drains the rings into the sink and the merged histograms.
    pub(super) fn drain(&mut self) {
        drain_all(
            &mut self.ends,
            &mut self.merged,
            &mut self.pending_faults,
            &mut self.fault_counts,
            &mut self.parts,
            self.sink,
        );
    }

    /// Publishes the status (`state` 1: running, 2: stopped).
    pub(super) fn publish_status(&self, state: u32) {
        let _ = self.ports.status.publish(&status_of(
            &self.counters,
            &self.merged.cumulative,
            state,
            self.fault_counts,
        ));
    }

    /// Tells the sink the run is over: what goes into the report's `recording`.
    pub(super) fn finish_sink(&mut self) -> Option<crate::record::RecordingOutcome> {
        self.sink
            .finish(self.counters.records_dropped.load(Ordering::Relaxed))
    }

    /// Logs the first invalid model value once, with what the plant does about it.
    fn log_model_invalid_once(&mut self) {
        if self.invalid_logged {
            return;
        }
        if let Some(e) = self.counters.model_invalid() {
            self.invalid_logged = true;
            match self.on_model_invalid {
                ModelInvalidAction::Halt => tracing::error!(
                    "{e}: stopping the plant (rt.on_model_invalid = \"halt\")"
                ),
                ModelInvalidAction::Hold => tracing::error!("{e}: holding the last valid state, flagged FB_MODEL_INVALID (rt.on_model_invalid = \"hold\")"),
            }
        }
    }

    /// Old injectors come back (and are dropped here, not on the RT thread) once the RT
    /// thread swapped the new one in: answers the request that asked for it.
    fn ack_swapped_faults(&mut self) {
        while let Some(old) = self.ends.faults_old.pop() {
            let id = self.awaiting_ack.pop_front().unwrap_or(0);
            let at = old.replaced_at_tick().unwrap_or(0);
            if let Err(e) = self.ports.fault_control.ack(FAULT_ACK_APPLIED, id, at) {
                tracing::warn!("fault-ack: {e}");
            }
        }
    }

    /// Takes one fault-control request: hands an accepted schedule to the loop (answered
    /// when it is swapped in), answers a rejected one or one the loop has no room for now.
    fn take_fault_request(&mut self) {
        let Some((id, req)) = self.ports.fault_control.take() else {
            return;
        };
        let now = self.counters.ticks.load(Ordering::Relaxed);
        let result = match req {
            Ok(schedule) => {
                let toml = schedule.to_toml();
                let next = Box::new(FaultInjectors::new(&schedule, &self.names, self.tick_s));
                if self.ends.faults_new.try_push(next).is_ok() {
                    tracing::info!(
                        events = schedule.events().len(),
                        "fault schedule accepted; applies at the next tick boundary"
                    );
                    self.pending_faults.push_back(if schedule.is_empty() {
                        String::new()
                    } else {
                        toml
                    });
                    self.awaiting_ack.push_back(id);
                    None
                } else {
                    tracing::warn!("fault schedule dropped: previous changes not yet applied");
                    Some(FAULT_ACK_BUSY)
                }
            }
            Err(e) => {
                self.fault_counts.rejected += 1;
                tracing::warn!("fault schedule rejected: {e}");
                Some(FAULT_ACK_REJECTED)
            }
        };
        if let Some(r) = result {
            if let Err(e) = self.ports.fault_control.ack(r, id, now) {
                tracing::warn!("fault-ack: {e}");
            }
        }
    }

    /// The sd_notify keep-alive, withheld while the loop makes no progress.
    fn keep_alive(&mut self) {
        if let Some(n) = self.notifier.as_ref().filter(|n| n.watchdog().is_some()) {
            let ticks = self.counters.ticks.load(Ordering::Relaxed);
            if ticks > self.last_ticks {
                if let Err(e) = n.send("WATCHDOG=1") {
                    tracing::warn!("sd_notify WATCHDOG: {e}");
                }
            } else {
                tracing::warn!(
                    ticks,
                    "the real-time loop made no progress: watchdog keep-alive withheld"
                );
            }
            self.last_ticks = ticks;
        }
    }
}

/// The histograms merged on the non-real-time side.
pub(super) struct Merged {
    pub(super) cumulative: HistSet,
    pub(super) interval: HistSet,
}

/// Drains the record ring into the sink (fault changes first where a tick swapped) and merges
/// the histogram sets that came back, returning them emptied.
fn drain_all(
    ends: &mut NrtEnds,
    merged: &mut Merged,
    pending_faults: &mut VecDeque<String>,
    fault_counts: &mut FaultCounts,
    parts: &mut Vec<ActuatorTick>,
    sink: &mut dyn RunSink,
) {
    while let Some(r) = ends.records.pop_tick(parts) {
        // every swap's tick reaches the ring (the loop only swaps when it has room), so the
        // accepted schedules pair with the marked ticks in order; the sink gets each change
        // with its tick and places it by tick even if it must drop the tick itself
        if r.fault_swap {
            fault_counts.applied += 1;
            let toml = pending_faults.pop_front().unwrap_or_default();
            sink.fault_change(r.feedback.tick, &toml);
        }
        sink.record(&r, parts);
    }
    while let Some(mut h) = ends.hist_full.pop() {
        merged.cumulative.add(&h);
        merged.interval.add(&h);
        h.reset();
        let _ = ends.hist_empty.push(h);
    }
}

/// Fault schedule changes seen by the non-real-time side.
#[derive(Debug, Default, Clone, Copy)]
struct FaultCounts {
    applied: u64,
    rejected: u64,
}

fn status_of(c: &SharedCounters, h: &HistSet, state: u32, f: FaultCounts) -> Status {
    let ld = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
    let q = |h: &hdrhistogram::Histogram<u64>, p: f64| {
        if h.is_empty() {
            0
        } else {
            h.value_at_quantile(p)
        }
    };
    Status {
        version: ABI_VERSION,
        state,
        ticks: ld(&c.ticks),
        misses_late_wakeup: ld(&c.misses_late_wakeup),
        misses_compute_overrun: ld(&c.misses_compute_overrun),
        commands_received: ld(&c.commands_applied),
        commands_rejected: ld(&c.commands_rejected),
        watchdog_trips: ld(&c.watchdog_trips),
        wakeup_p99_ns: q(&h.wakeup, 0.99),
        wakeup_max_ns: h.wakeup.max(),
        compute_p99_ns: q(&h.compute, 0.99),
        compute_max_ns: h.compute.max(),
        records_dropped: ld(&c.records_dropped),
        fault_changes_applied: f.applied,
        fault_changes_rejected: f.rejected,
        misses_late_response: ld(&c.misses_late_response),
        response_p99_ns: q(&h.response, 0.99),
        response_max_ns: h.response.max(),
    }
}

/// How many wake-ups the real-time thread records into one histogram set before it hands it
/// to the non-real-time side: a quarter of the report interval, at most a second, at least
/// one wake-up. So every periodic log line has several sets merged into it, whatever
/// `telemetry.report_interval_s` is (a swap once a second left every other line of a
/// half-second interval without samples).
pub fn histogram_swap_wakeups(period_ns: u64, report_interval_s: f64) -> u64 {
    let every_ns = (report_interval_s * 1e9 / 4.0).min(1e9);
    (every_ns / period_ns.max(1) as f64).floor().max(1.0) as u64
}

/// The text of a periodic log line for the interval histograms `h` and the counters: the
/// percentiles of wake-up lateness and compute time, or "no samples" for a histogram that
/// received none in the interval (never a line of zeros that reads like a perfect tick). On a
/// plant of several actuators (`names`, in the plant's order), the ones with rejected entries
/// and the stale ones by name.
pub fn interval_line(c: &SharedCounters, h: &HistSet, names: &[String]) -> String {
    let pct = |name: &str, hist: &hdrhistogram::Histogram<u64>| {
        if hist.is_empty() {
            format!("{name} us: no samples")
        } else {
            let s = summary(hist);
            format!(
                "{name} us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}",
                s.p50_us, s.p99_us, s.p999_us, s.max_us
            )
        }
    };
    let ld = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
    // on a plant of several actuators, say which are stale and which had entries rejected
    let several = c.per_actuator.len() > 1;
    let stale = if !several {
        if ld(&c.stale) == 1 { " (STALE)" } else { "" }.to_string()
    } else {
        let which: Vec<String> = names
            .iter()
            .zip(c.per_actuator.iter())
            .filter(|(_, a)| ld(&a.stale) == 1)
            .map(|(n, _)| n.clone())
            .collect();
        if which.is_empty() {
            String::new()
        } else {
            format!(" (STALE: {})", which.join(", "))
        }
    };
    let rejected: Vec<String> = if several {
        names
            .iter()
            .zip(c.per_actuator.iter())
            .filter(|(_, a)| ld(&a.commands_rejected) > 0)
            .map(|(n, a)| format!("{n} {}", ld(&a.commands_rejected)))
            .collect()
    } else {
        Vec::new()
    };
    format!(
        "ticks {} | {} | {} | misses os {} ours {} | commands {} rejected {}{} | watchdog {}{}",
        ld(&c.ticks),
        pct("wake-up late", &h.wakeup),
        pct("compute", &h.compute),
        ld(&c.misses_late_wakeup),
        ld(&c.misses_compute_overrun),
        ld(&c.commands_applied),
        ld(&c.commands_rejected),
        if rejected.is_empty() {
            String::new()
        } else {
            format!(" ({})", rejected.join(", "))
        },
        ld(&c.watchdog_trips),
        stale
    )
}

fn log_interval(c: &SharedCounters, h: &HistSet, names: &[String]) {
    tracing::info!("{}", interval_line(c, h, names));
}
