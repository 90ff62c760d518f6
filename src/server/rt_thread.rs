//! Start-up of the real-time thread: the loop settings (with the catch-up bound for this
//! model), the rings between the two sides, the thread itself (real-time set-up, the plant's
//! iceoryx2 ports, the engine) and the handshake that reports its set-up before the loop runs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::thread::JoinHandle;

use super::nrt::NrtEnds;
use super::{RunOptions, ServerError};
use crate::config::{HilConfig, OverrunPolicy, RtSettings, TelemetrySettings};
use crate::faults::{FaultInjectors, FaultSchedule};
use crate::ipc::iox::IoxPlant;
use crate::rt::engine::{Engine, PlantMode};
use crate::rt::looper::{self, LoopChannels, LoopExit, LoopSettings, RtLoop, SharedCounters};
use crate::rt::setup::{self, DmaLatencyGuard, SetupReport};
use crate::telemetry::{ring, tick_ring, HistSet};

/// Holds `/dev/cpu_dma_latency` when `rt.cpu_dma_latency` asks for it: a failure stops a
/// strict plant and is a warning otherwise.
pub(super) fn hold_cpu_dma_latency(
    rt: &RtSettings,
) -> Result<Option<DmaLatencyGuard>, ServerError> {
    if !rt.cpu_dma_latency {
        return Ok(None);
    }
    match setup::hold_cpu_dma_latency() {
        Ok(g) => Ok(Some(g)),
        Err(m) if rt.strict => Err(setup::SetupError(m).into()),
        Err(m) => {
            tracing::warn!("{m}");
            Ok(None)
        }
    }
}

/// The loop's settings, and the warning to log when catch-up had to be bounded: catch-up may
/// run only as many extra steps as fit in a period for this model.
pub(super) fn loop_settings(cfg: &HilConfig, opts: &RunOptions) -> (LoopSettings, Option<String>) {
    let rt = &cfg.server.rt;
    let period_ns = period_ns(cfg);
    let mut catch_up_warning = None;
    let mut max_catch_up_ticks = rt.max_catch_up_ticks;
    if rt.overrun == OverrunPolicy::CatchUp {
        let probe = Engine::with_faults(cfg, opts.mode, &opts.faults);
        let step_ns = looper::measure_step_ns(&probe, 20);
        let bound = looper::catch_up_bound(
            max_catch_up_ticks,
            period_ns,
            step_ns,
            looper::CATCH_UP_BUDGET_PCT,
        );
        if bound < max_catch_up_ticks {
            catch_up_warning = Some(format!(
                "rt.max_catch_up_ticks = {max_catch_up_ticks} lowered to {bound}: a {} model step takes {:.1} us, and a wake-up's steps must fit in {}% of the {:.0} us period",
                opts.mode.as_str(),
                step_ns as f64 / 1e3,
                looper::CATCH_UP_BUDGET_PCT,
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
        swap_every_wakeups: super::histogram_swap_wakeups(
            period_ns,
            cfg.server.telemetry.report_interval_s,
        ),
        max_ticks: None,
    };
    (settings, catch_up_warning)
}

/// The loop period, ns.
pub(super) fn period_ns(cfg: &HilConfig) -> u64 {
    (cfg.tick_s() * 1e9).round() as u64
}

/// The loop's ends of the rings, with the first histogram set it records into.
pub(super) struct RtEnds {
    channels: LoopChannels,
    first: Box<HistSet>,
}

/// The rings between the two sides, all allocated here (before the thread goes real-time):
/// whole ticks of a plant of `actuators` actuators, full and empty histogram sets (three
/// empties in circulation beside the one the loop holds), new fault injectors and the
/// replaced ones.
pub(super) fn rings(t: &TelemetrySettings, actuators: usize) -> (RtEnds, NrtEnds) {
    let (rec_tx, rec_rx) = tick_ring(t.ring_capacity, actuators);
    let (hist_full_tx, hist_full_rx) = ring::<Box<HistSet>>(4);
    let (mut hist_empty_tx, hist_empty_rx) = ring::<Box<HistSet>>(4);
    for _ in 0..3 {
        let _ = hist_empty_tx.push(Box::new(HistSet::new(t.histogram_max_ns)));
    }
    let first = Box::new(HistSet::new(t.histogram_max_ns));
    let (faults_tx, faults_rx) = ring::<Box<FaultInjectors>>(4);
    let (faults_old_tx, faults_old_rx) = ring::<Box<FaultInjectors>>(8);
    let rt = RtEnds {
        channels: LoopChannels {
            records: rec_tx,
            hist_full: hist_full_tx,
            hist_empty: hist_empty_rx,
            faults_in: Some(faults_rx),
            faults_out: Some(faults_old_tx),
        },
        first,
    };
    let nrt = NrtEnds {
        records: rec_rx,
        hist_full: hist_full_rx,
        hist_empty: hist_empty_tx,
        faults_new: faults_tx,
        faults_old: faults_old_rx,
    };
    (rt, nrt)
}

/// The running real-time thread.
pub(super) struct RtThread {
    handle: JoinHandle<Option<LoopExit>>,
    stop: Arc<AtomicBool>,
    /// Lets the loop start ([`RtThread::release`]); dropped unused, the thread ends instead.
    go: Option<mpsc::Sender<()>>,
}

impl RtThread {
    /// Starts the thread and waits for its set-up report. The thread applies the real-time
    /// set-up to itself, creates the plant's ports and the engine, reports, then runs the loop
    /// until `stop`. A set-up that fails is returned here (the thread has ended).
    pub(super) fn start(
        cfg: &HilConfig,
        mode: PlantMode,
        faults: &FaultSchedule,
        settings: LoopSettings,
        ends: RtEnds,
        stop: &Arc<AtomicBool>,
        counters: &Arc<SharedCounters>,
    ) -> Result<(RtThread, SetupReport), ServerError> {
        let (ready_tx, ready_rx) = mpsc::channel::<Result<SetupReport, ServerError>>();
        let (go_tx, go_rx) = mpsc::channel::<()>();
        let thread_cfg = cfg.clone();
        let initial_faults = faults.clone();
        let thread_stop = Arc::clone(stop);
        let thread_counters = Arc::clone(counters);
        let stack = cfg.server.rt.prefault_stack_bytes + 2 * 1024 * 1024;
        let handle = std::thread::Builder::new()
            .name("ehas-rt".into())
            .stack_size(stack)
            .spawn(move || -> Option<LoopExit> {
                let RtEnds {
                    mut channels,
                    first,
                } = ends;
                let (mut io, mut engine, mut lp) =
                    match set_up(&thread_cfg, mode, &initial_faults, settings, first) {
                        Ok((report, parts)) => {
                            let _ = ready_tx.send(Ok(report));
                            parts
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Err(e));
                            return None;
                        }
                    };
                // the loop starts once every other service of the plant exists, so a client that
                // sees feedback can also reach status, fault control and its acks
                if go_rx.recv().is_err() {
                    return None;
                }
                Some(lp.run(
                    &mut engine,
                    &mut io,
                    &mut channels,
                    &thread_counters,
                    &thread_stop,
                ))
            })
            .map_err(|e| ServerError::Thread(e.to_string()))?;
        let thread = RtThread {
            handle,
            stop: Arc::clone(stop),
            go: Some(go_tx),
        };
        match ready_rx.recv() {
            Ok(Ok(report)) => Ok((thread, report)),
            Ok(Err(e)) => {
                let _ = thread.handle.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.handle.join();
                Err(ServerError::Thread(
                    "exited before reporting its set-up".into(),
                ))
            }
        }
    }

    /// Starts the loop (the thread waits after its set-up until this is called).
    pub(super) fn release(&mut self) {
        if let Some(go) = self.go.take() {
            let _ = go.send(());
        }
    }

    /// Whether the loop has ended on its own (halt, model invalid, ...).
    pub(super) fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Asks the loop to stop (it ends at its next wake-up).
    pub(super) fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// Waits for the thread: why the loop ended (`None`: it never ran).
    pub(super) fn join(self) -> Result<Option<LoopExit>, ServerError> {
        self.handle
            .join()
            .map_err(|_| ServerError::Thread("panicked".into()))
    }

    /// Stops the loop and waits for it, on an error path of the start-up.
    pub(super) fn abort(mut self) {
        self.go = None; // a thread still waiting to start ends here
        self.stop();
        let _ = self.handle.join();
    }
}

/// The thread's own set-up, in order: real-time scheduling and memory, then the plant's
/// iceoryx2 ports, then the engine and the loop state.
fn set_up(
    cfg: &HilConfig,
    mode: PlantMode,
    faults: &FaultSchedule,
    settings: LoopSettings,
    first: Box<HistSet>,
) -> Result<(SetupReport, (IoxPlant, Engine, RtLoop)), ServerError> {
    let report = setup::apply_to_current_thread(&cfg.server.rt)?;
    let engine = Engine::with_faults(cfg, mode, faults);
    let io = IoxPlant::create(cfg, engine.has_shadow())?;
    let spin_ns = cfg.server.rt.spin_before_deadline_us * 1_000;
    let lp = RtLoop::new(settings, first).with_spin_before_deadline_ns(spin_ns);
    Ok((report, (io, engine, lp)))
}
