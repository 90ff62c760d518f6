//! `ehas-hil run`: the plant server. A dedicated real-time thread runs the loop; the
//! non-real-time side (tokio, current thread) handles signals, drains the record ring, merges
//! the histograms, logs periodic reports, publishes the status and writes the final report.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::config::{HilConfig, OverrunPolicy};
use crate::faults::{FaultInjector, FaultSchedule};
use crate::ipc::iox::{cleanup_dead_nodes, IoxFaultControl, IoxPlant, IoxStatusPublisher};
use crate::ipc::IpcError;
use crate::rt::engine::{Engine, PlantMode};
use crate::rt::looper::{LoopChannels, LoopExit, LoopSettings, RtLoop, SharedCounters};
use crate::rt::setup::{self, SetupReport};
use crate::telemetry::tick::TickRecord;
use crate::telemetry::{ring, summary, HistSet};
use crate::wire::{FAULT_ACK_APPLIED, FAULT_ACK_BUSY, FAULT_ACK_REJECTED};

mod nrt;
mod report;

use nrt::{drain_all, log_interval, status_of, FaultCounts, Merged};
pub use nrt::{histogram_swap_wakeups, interval_line};
pub use report::{report_text, write_report, RunReport};

/// Server errors.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// IPC set-up failed (includes "another plant is running").
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The record sink could not start (e.g. the recording file).
    #[error("{0}")]
    Sink(String),
    /// Strict real-time set-up failed.
    #[error(transparent)]
    Setup(#[from] setup::SetupError),
    /// Writing a report failed.
    #[error("writing {path}: {reason}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The real-time thread could not be started or died.
    #[error("real-time thread: {0}")]
    Thread(String),
    /// The async runtime could not start.
    #[error("tokio runtime: {0}")]
    Runtime(String),
    /// The reference model cannot step one tick within its budget.
    #[error("{file}: {err}")]
    Budget {
        /// The configuration file.
        file: String,
        /// The measurement.
        err: crate::rt::engine::StepBudgetError,
    },
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Which model is the plant.
    pub mode: PlantMode,
    /// Stop after this long (`None`: until SIGINT/SIGTERM).
    pub duration: Option<Duration>,
    /// Where the final report (`summary.json`, `*.hgrm`) goes (`None`: not written).
    pub out_dir: Option<PathBuf>,
    /// The fault schedule in force from tick 0 (replaceable while running over
    /// `<prefix>/fault-control`).
    pub faults: FaultSchedule,
}

/// Where the non-real-time side delivers what the loop produced (the recorder plugs in here).
pub trait RunSink {
    /// Called once the plant owns its services (the plant lock is held, the RT thread is
    /// ready) and before the first record: open files here, so a second plant that is about
    /// to be refused never touches the first one's output. An error stops the plant.
    fn start(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// One tick record, in tick order. Must not wait for I/O: it is called on the thread that
    /// also sends the sd_notify keep-alive and the status (a recorder writes on a thread of its
    /// own, see [`crate::record::RecorderThread`]).
    fn record(&mut self, r: &TickRecord);
    /// The fault schedule changed from tick `at_tick` on (called just before that tick's
    /// record); `faults_toml` is empty when every fault was cleared. Must not wait for I/O.
    fn fault_change(&mut self, at_tick: u64, faults_toml: &str);
    /// Called once after the last record, before the final report is written:
    /// `records_dropped` is the real-time ring's count. What it returns goes into the report
    /// (`recording` in `summary.json`).
    fn finish(&mut self, _records_dropped: u64) -> Option<crate::record::RecordingOutcome> {
        None
    }
}

/// A sink that keeps nothing.
pub struct NoSink;

impl RunSink for NoSink {
    fn record(&mut self, _: &TickRecord) {}
    fn fault_change(&mut self, _: u64, _: &str) {}
}

/// Runs the plant server until the duration passes or a signal arrives.
pub fn run(
    cfg: &HilConfig,
    opts: &RunOptions,
    sink: &mut dyn RunSink,
) -> Result<RunReport, ServerError> {
    // before any thread starts: only the loop thread may run at the loop's priority
    match setup::keep_non_rt_thread_below(cfg.server.rt.priority) {
        Ok(Some(m)) => tracing::info!("{m}"),
        Ok(None) => {}
        Err(m) => tracing::warn!("{m}"),
    }
    // The runtime, and with it the SIGTERM and SIGINT handlers, come first: from here on a
    // stop is caught, whenever it arrives (during set-up, or the moment READY=1 is sent), and
    // ends in the orderly shutdown that writes the report. A signal that arrives before the
    // loop below polls these streams is kept and seen at its first poll. The real-time thread,
    // started later, blocks every signal, so the handlers run on this thread.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| ServerError::Runtime(e.to_string()))?;
    let (mut sigterm, mut sigint) = {
        let _in_runtime = runtime.enter();
        use tokio::signal::unix::{signal, SignalKind};
        let term = signal(SignalKind::terminate())
            .map_err(|e| ServerError::Runtime(format!("SIGTERM handler: {e}")))?;
        let int = signal(SignalKind::interrupt())
            .map_err(|e| ServerError::Runtime(format!("SIGINT handler: {e}")))?;
        (term, int)
    };
    // before any service is opened: a reference model that cannot keep up is a configuration error
    crate::rt::engine::check_step_budget(cfg, opts.mode).map_err(|err| ServerError::Budget {
        file: cfg.source.clone(),
        err,
    })?;
    let dead = cleanup_dead_nodes(cfg)?;
    if dead > 0 {
        tracing::info!(dead, "removed the resources of dead iceoryx2 nodes");
    }
    let t = &cfg.server.telemetry;
    let rt = cfg.server.rt.clone();
    let period_ns = (cfg.params.tick_s * 1e9).round() as u64;

    let (rec_tx, rec_rx) = ring::<TickRecord>(t.ring_capacity);
    let (hist_full_tx, hist_full_rx) = ring::<Box<HistSet>>(4);
    let (mut hist_empty_tx, hist_empty_rx) = ring::<Box<HistSet>>(4);
    for _ in 0..3 {
        let _ = hist_empty_tx.push(Box::new(HistSet::new(t.histogram_max_ns)));
    }
    let first = Box::new(HistSet::new(t.histogram_max_ns));
    let mut rings = (rec_rx, hist_full_rx, hist_empty_tx);
    let (mut faults_tx, faults_rx) = ring::<Box<FaultInjector>>(4);
    let (faults_old_tx, mut faults_old_rx) = ring::<Box<FaultInjector>>(8);
    let initial_faults = opts.faults.clone();
    let mut merged = Merged {
        cumulative: HistSet::new(t.histogram_max_ns),
        interval: HistSet::new(t.histogram_max_ns),
    };

    let stop = Arc::new(AtomicBool::new(false));
    let counters = Arc::new(SharedCounters::default());

    let dma_guard = if rt.cpu_dma_latency {
        match setup::hold_cpu_dma_latency() {
            Ok(g) => Some(g),
            Err(m) => {
                if rt.strict {
                    return Err(setup::SetupError(m).into());
                }
                tracing::warn!("{m}");
                None
            }
        }
    } else {
        None
    };

    // catch-up may run only as many extra steps as fit in a period for this model
    let mut catch_up_warning = None;
    let mut max_catch_up_ticks = rt.max_catch_up_ticks;
    if rt.overrun == OverrunPolicy::CatchUp {
        let probe = Engine::with_faults(cfg, opts.mode, &opts.faults);
        let step_ns = crate::rt::looper::measure_step_ns(&probe, 20);
        let bound = crate::rt::looper::catch_up_bound(
            max_catch_up_ticks,
            period_ns,
            step_ns,
            crate::rt::looper::CATCH_UP_BUDGET_PCT,
        );
        if bound < max_catch_up_ticks {
            catch_up_warning = Some(format!(
                "rt.max_catch_up_ticks = {max_catch_up_ticks} lowered to {bound}: a {} model step takes {:.1} us, and a wake-up's steps must fit in {}% of the {:.0} us period",
                opts.mode.as_str(),
                step_ns as f64 / 1e3,
                crate::rt::looper::CATCH_UP_BUDGET_PCT,
                period_ns as f64 / 1e3
            ));
            max_catch_up_ticks = bound;
        }
    }
    let settings = LoopSettings {
        period_ns,
        overrun: rt.overrun,
        max_catch_up_ticks,
        halt_after_misses: rt.halt_after_misses,
        swap_every_wakeups: histogram_swap_wakeups(period_ns, t.report_interval_s),
        max_ticks: None,
    };
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<SetupReport, ServerError>>();
    let thread_cfg = cfg.clone();
    let thread_stop = Arc::clone(&stop);
    let thread_counters = Arc::clone(&counters);
    let mode = opts.mode;
    let stack = rt.prefault_stack_bytes + 2 * 1024 * 1024;
    let handle = std::thread::Builder::new()
        .name("ehas-rt".into())
        .stack_size(stack)
        .spawn(move || -> Option<LoopExit> {
            let report = match setup::apply_to_current_thread(&thread_cfg.server.rt) {
                Ok(r) => r,
                Err(e) => {
                    let _ = ready_tx.send(Err(e.into()));
                    return None;
                }
            };
            let mut io = match IoxPlant::create(&thread_cfg, mode == PlantMode::Shadow) {
                Ok(io) => io,
                Err(e) => {
                    let _ = ready_tx.send(Err(e.into()));
                    return None;
                }
            };
            let mut engine = Engine::with_faults(&thread_cfg, mode, &initial_faults);
            let mut lp = RtLoop::new(settings, first);
            let mut ch = LoopChannels {
                records: rec_tx,
                hist_full: hist_full_tx,
                hist_empty: hist_empty_rx,
                faults_in: Some(faults_rx),
                faults_out: Some(faults_old_tx),
            };
            let _ = ready_tx.send(Ok(report));
            Some(lp.run(
                &mut engine,
                &mut io,
                &mut ch,
                &thread_counters,
                &thread_stop,
            ))
        })
        .map_err(|e| ServerError::Thread(e.to_string()))?;

    let setup_report = match ready_rx.recv() {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => {
            let _ = handle.join();
            return Err(e);
        }
        Err(_) => {
            let _ = handle.join();
            return Err(ServerError::Thread(
                "exited before reporting its set-up".into(),
            ));
        }
    };
    if let Err(e) = sink.start() {
        stop.store(true, Ordering::Relaxed);
        let _ = handle.join();
        return Err(ServerError::Sink(e));
    }
    let mut setup_report = setup_report;
    setup_report.warnings.extend(catch_up_warning);
    for w in &setup_report.warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(
        mode = mode.as_str(),
        period_us = period_ns as f64 / 1000.0,
        prefix = %cfg.server.ipc.service_prefix,
        sched_fifo = setup_report.sched_fifo,
        memory_locked = setup_report.memory_locked,
        "plant running"
    );

    let started = Instant::now();
    // The non-real-time side's ports and runtime; if any fails, stop the RT thread first.
    let nrt = (|| -> Result<_, ServerError> {
        let status_pub = IoxStatusPublisher::create(cfg)?;
        let fault_control = IoxFaultControl::create(cfg)?;
        Ok((status_pub, fault_control))
    })();
    let (status_pub, fault_control) = match nrt {
        Ok(x) => x,
        Err(e) => {
            stop.store(true, Ordering::Relaxed);
            let _ = handle.join();
            return Err(e);
        }
    };
    let mut pending_faults: std::collections::VecDeque<String> = std::collections::VecDeque::new();
    let mut fault_counts = FaultCounts::default();
    let tick_s = cfg.params.tick_s;
    let report_every = Duration::from_secs_f64(cfg.server.telemetry.report_interval_s);
    let duration = opts.duration;
    let counters_nrt = Arc::clone(&counters);
    let stop_nrt = Arc::clone(&stop);
    let notifier = crate::notify::Notifier::from_env();
    if let Some(n) = &notifier {
        let msg = format!("READY=1\nSTATUS=serving {}", cfg.server.ipc.service_prefix);
        if let Err(e) = n.send(&msg) {
            tracing::warn!("sd_notify READY: {e}");
        }
    }
    // keep-alive at half systemd's watchdog period, only while the loop makes progress
    let keepalive_every = notifier
        .as_ref()
        .and_then(|n| n.watchdog())
        .map(|w| w / 2)
        .unwrap_or(Duration::from_secs(3600));
    let mut last_ticks = 0u64;
    let mut invalid_logged = false;

    runtime.block_on(async {
        let mut drain = tokio::time::interval(Duration::from_millis(20));
        // fault-control requests and their answers: a change is answered within a few ms
        let mut fault_poll = tokio::time::interval(Duration::from_millis(2));
        fault_poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut awaiting_ack: std::collections::VecDeque<u32> = std::collections::VecDeque::new();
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
                _ = sigint.recv() => { tracing::info!("SIGINT: stopping"); break; }
                _ = sigterm.recv() => { tracing::info!("SIGTERM: stopping"); break; }
                _ = until_deadline => { break; }
                _ = drain.tick() => {
                    drain_all(&mut rings, &mut merged, &mut pending_faults, &mut fault_counts, sink);
                    if !invalid_logged {
                        if let Some(e) = counters_nrt.model_invalid() {
                            invalid_logged = true;
                            match rt.on_model_invalid {
                                crate::config::ModelInvalidAction::Halt => tracing::error!("{e}: stopping the plant (rt.on_model_invalid = \"halt\")"),
                                crate::config::ModelInvalidAction::Hold => tracing::error!("{e}: holding the last valid state, flagged FB_MODEL_INVALID (rt.on_model_invalid = \"hold\")"),
                            }
                        }
                    }
                    if handle.is_finished() { break; }
                }
                _ = fault_poll.tick() => {
                    // old injectors come back (and are dropped here, not on the RT thread) once
                    // the RT thread swapped the new one in: answer the request that asked for it
                    while let Some(old) = faults_old_rx.pop() {
                        let id = awaiting_ack.pop_front().unwrap_or(0);
                        let at = old.replaced_at_tick().unwrap_or(0);
                        if let Err(e) = fault_control.ack(FAULT_ACK_APPLIED, id, at) {
                            tracing::warn!("fault-ack: {e}");
                        }
                    }
                    if let Some((id, req)) = fault_control.take() {
                        let now = counters_nrt.ticks.load(Ordering::Relaxed);
                        let result = match req {
                            Ok(schedule) => {
                                let toml = schedule.to_toml();
                                let next = Box::new(FaultInjector::new(&schedule, tick_s));
                                if faults_tx.try_push(next).is_ok() {
                                    tracing::info!(events = schedule.events().len(), "fault schedule accepted; applies at the next tick boundary");
                                    pending_faults.push_back(if schedule.is_empty() { String::new() } else { toml });
                                    awaiting_ack.push_back(id);
                                    None
                                } else {
                                    tracing::warn!("fault schedule dropped: previous changes not yet applied");
                                    Some(FAULT_ACK_BUSY)
                                }
                            }
                            Err(e) => {
                                fault_counts.rejected += 1;
                                tracing::warn!("fault schedule rejected: {e}");
                                Some(FAULT_ACK_REJECTED)
                            }
                        };
                        if let Some(r) = result {
                            if let Err(e) = fault_control.ack(r, id, now) {
                                tracing::warn!("fault-ack: {e}");
                            }
                        }
                    }
                }
                _ = status.tick() => {
                    let _ = status_pub.publish(&status_of(&counters_nrt, &merged.cumulative, 1, fault_counts));
                }
                _ = report.tick() => {
                    log_interval(&counters_nrt, &merged.interval);
                    merged.interval.reset();
                }
                _ = keepalive.tick() => {
                    if let Some(n) = notifier.as_ref().filter(|n| n.watchdog().is_some()) {
                        let ticks = counters_nrt.ticks.load(Ordering::Relaxed);
                        if ticks > last_ticks {
                            if let Err(e) = n.send("WATCHDOG=1") {
                                tracing::warn!("sd_notify WATCHDOG: {e}");
                            }
                        } else {
                            tracing::warn!(ticks, "the real-time loop made no progress: watchdog keep-alive withheld");
                        }
                        last_ticks = ticks;
                    }
                }
            }
        }
    });
    if let Some(n) = &notifier {
        let _ = n.send("STOPPING=1");
    }
    stop_nrt.store(true, Ordering::Relaxed);
    let exit = handle
        .join()
        .map_err(|_| ServerError::Thread("panicked".into()))?;
    let suppressed = crate::ipc::log::suppressed_on_real_time();
    if suppressed > 0 {
        tracing::warn!(
            suppressed,
            "iceoryx2 logged messages on the real-time thread; they were counted, not written"
        );
    }
    drain_all(
        &mut rings,
        &mut merged,
        &mut pending_faults,
        &mut fault_counts,
        sink,
    );
    let _ = status_pub.publish(&status_of(&counters, &merged.cumulative, 2, fault_counts));
    drop(dma_guard);
    let recording = sink.finish(counters.records_dropped.load(Ordering::Relaxed));

    let c = &counters;
    let ld = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
    let report = RunReport {
        config: cfg.source.clone(),
        mode,
        period_ns,
        overrun: rt.overrun,
        wall_s: started.elapsed().as_secs_f64(),
        exit: format!("{:?}", exit.unwrap_or(LoopExit::Stopped)),
        ticks: ld(&c.ticks),
        wakeups: ld(&c.wakeups),
        misses_late_wakeup: ld(&c.misses_late_wakeup),
        misses_compute_overrun: ld(&c.misses_compute_overrun),
        misses_late_response: ld(&c.misses_late_response),
        commands_applied: ld(&c.commands_applied),
        commands_rejected: ld(&c.commands_rejected),
        watchdog_trips: ld(&c.watchdog_trips),
        records_dropped: ld(&c.records_dropped),
        ipc_errors: ld(&c.ipc_errors),
        models_invalid: ld(&c.models_invalid),
        model_invalid: c.model_invalid(),
        on_model_invalid: rt.on_model_invalid,
        dead_nodes_cleaned: dead,
        sched_fifo: setup_report.sched_fifo,
        memory_locked: setup_report.memory_locked,
        cpu_dma_latency: rt.cpu_dma_latency
            && setup_report
                .warnings
                .iter()
                .all(|w| !w.contains("cpu_dma_latency")),
        warnings: setup_report.warnings.clone(),
        histograms: merged
            .cumulative
            .all()
            .iter()
            .map(|(n, h)| (n.to_string(), summary(h)))
            .collect(),
        recording,
    };
    if let Some(dir) = &opts.out_dir {
        write_report(dir, &report, &merged.cumulative)?;
    }
    Ok(report)
}
