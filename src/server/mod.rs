//! `ehas-hil run`: the plant server. A dedicated real-time thread runs the loop
//! (`rt_thread` starts it); the non-real-time side (`nrt`: tokio, current thread) handles
//! signals, drains the record ring, merges the histograms, logs periodic reports, publishes
//! the status and answers fault-control requests; `report` writes the final report.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::config::HilConfig;
use crate::faults::FaultSchedule;
use crate::ipc::iox::cleanup_dead_nodes;
use crate::ipc::IpcError;
use crate::rt::engine::PlantMode;
use crate::rt::looper::{LoopExit, SharedCounters};
use crate::rt::setup;
use crate::telemetry::tick::{ActuatorTick, PlantTick};

mod nrt;
mod report;
mod rt_thread;

pub use nrt::{histogram_swap_wakeups, interval_line};
use nrt::{Nrt, NrtPorts};
pub use report::{report_text, write_report, ActuatorReport, RunReport};
use rt_thread::RtThread;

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
    /// Where the final report (`summary.json`, `*.hgrm`, `*.hdr`) and the interval log
    /// (`latency.hlog`) go (`None`: not written).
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
    fn record(&mut self, plant: &PlantTick, actuators: &[ActuatorTick]);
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
    fn record(&mut self, _: &PlantTick, _: &[ActuatorTick]) {}
    fn fault_change(&mut self, _: u64, _: &str) {}
}

/// Runs the plant server until the duration passes or a signal arrives.
///
/// The order of the start-up steps matters: the non-RT thread's scheduling and the signal
/// handlers come before anything else, the budget check before any service is opened, the
/// real-time thread reports its set-up before the sink starts, its loop starts (the first
/// feedback) only once the non-real-time ports exist too, so a client that sees feedback can
/// reach status and fault control, and READY=1 goes out then, just before the non-real-time
/// loop runs.
pub fn run(
    cfg: &HilConfig,
    opts: &RunOptions,
    sink: &mut dyn RunSink,
) -> Result<RunReport, ServerError> {
    keep_this_thread_below_the_loop(cfg);
    // The runtime, and with it the SIGTERM and SIGINT handlers, come first: from here on a
    // stop is caught, whenever it arrives (during set-up, or the moment READY=1 is sent), and
    // ends in the orderly shutdown that writes the report. A signal that arrives before the
    // loop polls these streams is kept and seen at its first poll. The real-time thread,
    // started later, blocks every signal, so the handlers run on this thread.
    let (runtime, mut signals) = nrt::runtime_and_signals()?;
    let dead = check_budget_and_clean_up(cfg, opts.mode)?;
    let n = cfg.actuators.len();
    let (rt_ends, nrt_ends) = rt_thread::rings(&cfg.server.telemetry, n);
    log_tick_ring(cfg);
    let counters = Arc::new(SharedCounters::for_plant(n));
    let dma_guard = rt_thread::hold_cpu_dma_latency(&cfg.server.rt)?;
    let (rt, setup_report) = start_rt_and_sink(cfg, opts, rt_ends, &counters, sink)?;
    let started = Instant::now();
    let (mut rt, ports) = create_nrt_ports(cfg, opts.mode, rt)?;
    // every service exists now: the loop may start publishing, then READY=1
    rt.release();
    let mut nrt = Nrt::new(
        cfg,
        nrt_ends,
        ports,
        &counters,
        nrt::notify_ready(cfg),
        sink,
    );
    nrt.interval_log = opts.out_dir.as_deref().and_then(open_interval_log);
    let report_every = Duration::from_secs_f64(cfg.server.telemetry.report_interval_s);
    nrt.serve(&runtime, &mut signals, opts.duration, report_every, &rt);
    let (exit, recording) = shut_down(rt, &mut nrt, dma_guard)?;
    final_report(
        cfg,
        opts,
        report::RunEnd {
            exit: exit.unwrap_or(LoopExit::Stopped),
            wall_s: started.elapsed().as_secs_f64(),
            counters: &counters,
            dead_nodes_cleaned: dead,
            setup: &setup_report,
            histograms: &nrt.merged.cumulative,
            recording,
        },
    )
}

/// The final report of the run that left `end`, written to the output directory if there is
/// one.
fn final_report(
    cfg: &HilConfig,
    opts: &RunOptions,
    end: report::RunEnd<'_>,
) -> Result<RunReport, ServerError> {
    let histograms = end.histograms;
    let report = report::build(cfg, opts.mode, end);
    if let Some(dir) = &opts.out_dir {
        write_report(dir, &report, histograms)?;
    }
    Ok(report)
}

/// Before any thread starts: only the loop thread may run at the loop's priority (a failure
/// is a warning).
fn keep_this_thread_below_the_loop(cfg: &HilConfig) {
    match setup::keep_non_rt_thread_below(cfg.server.rt.priority) {
        Ok(Some(m)) => tracing::info!("{m}"),
        Ok(None) => {}
        Err(m) => tracing::warn!("{m}"),
    }
}

/// Before any service is opened: refuses a reference model that cannot keep up (a
/// configuration error), then removes what dead iceoryx2 nodes left; returns how many.
fn check_budget_and_clean_up(cfg: &HilConfig, mode: PlantMode) -> Result<u64, ServerError> {
    crate::rt::engine::check_step_budget(cfg, mode).map_err(|err| ServerError::Budget {
        file: cfg.source.clone(),
        err,
    })?;
    let dead = cleanup_dead_nodes(cfg)?;
    if dead > 0 {
        tracing::info!(dead, "removed the resources of dead iceoryx2 nodes");
    }
    Ok(dead)
}

/// Logs the size of the tick ring.
fn log_tick_ring(cfg: &HilConfig) {
    let n = cfg.actuators.len();
    tracing::info!(
        actuators = n,
        ticks = cfg.server.telemetry.ring_capacity,
        mib = crate::telemetry::tick_ring_bytes(cfg.server.telemetry.ring_capacity, n) as f64
            / (1024.0 * 1024.0),
        "tick ring: telemetry.ring_capacity ticks x (1 + actuators) slots"
    );
}

/// Starts the real-time thread (set up, its loop waiting for [`RtThread::release`]), then the
/// sink (stopping the thread if the sink fails), and logs that the plant runs.
fn start_rt_and_sink(
    cfg: &HilConfig,
    opts: &RunOptions,
    rt_ends: rt_thread::RtEnds,
    counters: &Arc<SharedCounters>,
    sink: &mut dyn RunSink,
) -> Result<(RtThread, setup::SetupReport), ServerError> {
    let stop = Arc::new(AtomicBool::new(false));
    let (settings, catch_up_warning) = rt_thread::loop_settings(cfg, opts);
    let (rt, mut setup_report) = RtThread::start(
        cfg,
        opts.mode,
        &opts.faults,
        settings,
        rt_ends,
        &stop,
        counters,
    )?;
    if let Err(e) = sink.start() {
        rt.abort();
        return Err(ServerError::Sink(e));
    }
    setup_report.warnings.extend(catch_up_warning);
    log_running(cfg, opts.mode, &setup_report);
    Ok((rt, setup_report))
}

/// The non-real-time side's ports (status, fault control); if they fail, the real-time
/// thread is stopped first.
fn create_nrt_ports(
    cfg: &HilConfig,
    mode: PlantMode,
    rt: RtThread,
) -> Result<(RtThread, NrtPorts), ServerError> {
    let description = crate::rt::engine::Engine::new(cfg, mode).description();
    match NrtPorts::create(cfg, &description) {
        Ok(p) => Ok((rt, p)),
        Err(e) => {
            rt.abort();
            Err(e)
        }
    }
}

/// The interval log in `dir` (`None`, with a warning, if it cannot be created).
fn open_interval_log(dir: &std::path::Path) -> Option<crate::telemetry::IntervalLog> {
    crate::telemetry::IntervalLog::create_in(dir)
        .map_err(|e| tracing::warn!("interval log: {e}; not written"))
        .ok()
}

/// The orderly end of a run: stops and joins the real-time thread, drains what it left,
/// writes the last (partial) interval, publishes the stopped status, releases
/// `/dev/cpu_dma_latency` and finishes the sink. Returns why the loop ended and the
/// recording's outcome.
fn shut_down(
    rt: RtThread,
    nrt: &mut Nrt<'_>,
    dma_guard: Option<setup::DmaLatencyGuard>,
) -> Result<(Option<LoopExit>, Option<crate::record::RecordingOutcome>), ServerError> {
    rt.stop();
    let exit = rt.join()?;
    let suppressed = crate::ipc::log::suppressed_on_real_time();
    if suppressed > 0 {
        tracing::warn!(
            suppressed,
            "iceoryx2 logged messages on the real-time thread; they were counted, not written"
        );
    }
    nrt.drain();
    // the last, partial interval: the log's intervals add up to the whole run
    nrt.write_interval_log();
    nrt.publish_status(2);
    drop(dma_guard);
    Ok((exit, nrt.finish_sink()))
}

/// Logs the set-up warnings and the line that says the plant runs.
fn log_running(cfg: &HilConfig, mode: PlantMode, setup_report: &setup::SetupReport) {
    for w in &setup_report.warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(
        mode = mode.as_str(),
        actuators = %cfg.actuator_names().join(","),
        period_us = rt_thread::period_ns(cfg) as f64 / 1000.0,
        prefix = %cfg.server.ipc.service_prefix,
        sched_fifo = setup_report.sched_fifo,
        memory_locked = setup_report.memory_locked,
        "plant running"
    );
}
