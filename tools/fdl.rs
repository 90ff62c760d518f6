//! Example fault-detection client (FDL) for ehas-hil: watches the plant's feedback over
//! iceoryx2 and flags internal leakage and supply loss with `ehas_hil::fdl::Detector`, on
//! every actuator of the plant it is configured for (`--actuator NAME`, default all), each with
//! its own parameters (`ehas_hil::fdl::PlantFdl`).
//!
//! Written to be copied. The steps a monitor on a rig needs, in order:
//!
//! 1. load the parameter set or rig (each actuator's areas, dead band, nominal supply; the
//!    tick, service prefix, the iceoryx2 settings file) exactly as the plant does;
//! 2. open the plant's `<prefix>/feedback` service and subscribe with a buffer of
//!    `FEEDBACK_BUFFER` (64) samples, so that a monitor delayed by up to 64 ticks still sees
//!    every tick (the controller, which only wants the newest sample, uses a buffer of 1);
//! 3. block on the `<prefix>/feedback-ready` event, then drain every buffered sample in order;
//! 4. feed each sample to the detector, print each detection, and with `--ack` acknowledge each
//!    sample on `<prefix>/ack` (lockstep playback waits for it; a live plant ignores it);
//! 5. stop on `--max-ticks`, `--duration-s`, `--idle-exit-s`, SIGINT or SIGTERM, and write the
//!    `--out` JSON report.
//!
//! Monitoring only: it never publishes commands. Run it beside a controller
//! (`ehas-hil-controller`) or against `ehas-hil replay --playback`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use iceoryx2::prelude::*;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::fault_mask_names;
use ehas_hil::fdl::{Detection, FdlSettings, PlantFdl};
use ehas_hil::ipc::iox::{create_node, AckPublisher, ServiceNames, FEEDBACK_BUFFER};
use ehas_hil::wire::frame::{FeedbackEntry, FeedbackHeader};

/// Example fault detector: flags internal leakage (pressure relation) and supply loss.
#[derive(Parser, Debug)]
#[command(name = "ehas-hil-fdl", version, about)]
struct Args {
    /// Parameter set or rig of the plant (areas, dead band, nominal supply, service prefix,
    /// iceoryx2).
    #[arg(long, short = 'c', default_value = "hil-config/gt-fuel.toml")]
    config: PathBuf,
    /// Watch only these actuators (comma-separated names, or repeated); default: every one.
    #[arg(long = "actuator", value_delimiter = ',', value_name = "NAME")]
    actuators: Vec<String>,
    /// Override a configuration key (as for the plant), e.g. `ipc.service_prefix="rig/1"`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Publish an `Ack` on `<prefix>/ack` after each sample (lockstep playback).
    #[arg(long)]
    ack: bool,
    /// Write a JSON report (detections, samples, first/last tick, gaps) to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop once this many plant ticks have been covered (from the first sample seen).
    #[arg(long)]
    max_ticks: Option<u64>,
    /// Stop after this many seconds of wall time.
    #[arg(long)]
    duration_s: Option<f64>,
    /// Stop when no feedback arrives for this many seconds (default: wait forever).
    #[arg(long)]
    idle_exit_s: Option<f64>,
    /// How long to wait for the plant's services to appear, s.
    #[arg(long, default_value_t = 10.0)]
    connect_timeout_s: f64,
    /// iceoryx2 node name.
    #[arg(long, default_value = "ehas-hil-fdl")]
    node_name: String,
    /// Expected supply pressure, Pa (default: the parameter set's `pressure.supply_pa`).
    #[arg(long)]
    expected_supply_pa: Option<f64>,
    /// Pressure-relation threshold, Pa (default: `FdlSettings::default()`).
    #[arg(long)]
    residual_threshold_pa: Option<f64>,
    /// Persistence time, s (default: `FdlSettings::default()`).
    #[arg(long)]
    persistence_s: Option<f64>,
    /// Supply-drop threshold, Pa (default: `FdlSettings::default()`).
    #[arg(long)]
    supply_drop_threshold_pa: Option<f64>,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// One detection as reported (printed and in the JSON).
#[derive(serde::Serialize)]
struct Reported {
    /// The actuator it was confirmed on.
    actuator: String,
    kind: &'static str,
    tick: u64,
    onset_tick: u64,
    /// Simulated time at the end of the confirming tick, s.
    time_s: f64,
    residual_pa: f64,
    /// The faults actually active at that tick (the truth, for scoring).
    active_faults: Vec<&'static str>,
}

#[derive(serde::Serialize)]
struct Report {
    /// The actuators watched.
    actuators: Vec<String>,
    detections: Vec<Reported>,
    samples: u64,
    first_tick: Option<u64>,
    last_tick: Option<u64>,
    /// Jumps of more than one tick between consecutive samples.
    gaps: u64,
    /// Ticks never seen between the first and the last sample.
    missed_ticks: u64,
    /// Times the tick went backwards (a restarted plant or playback): the detector restarts.
    restarts: u64,
    acks_sent: u64,
    wall_s: f64,
}

fn main() -> Result<()> {
    let args = Args::parse();
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }

    // 1. The parameter set: the same file (and --set overrides) the plant runs with.
    let cfg = HilConfig::load(&args.config, &args.sets)?;
    let mut settings = FdlSettings::default();
    if let Some(v) = args.residual_threshold_pa {
        settings.residual_threshold_pa = v;
    }
    if let Some(v) = args.persistence_s {
        settings.persistence_s = v;
    }
    if let Some(v) = args.supply_drop_threshold_pa {
        settings.supply_drop_threshold_pa = v;
    }
    let tick_s = cfg.tick_s();
    // the actuators to watch, by their index in the plant (the configuration's order is the
    // plant's: the entry index of each in the feedback)
    for n in &args.actuators {
        if !cfg.actuators.iter().any(|a| &a.name == n) {
            return Err(anyhow!(
                "--actuator {n:?}: {} has no such actuator ({})",
                args.config.display(),
                cfg.actuator_names().join(", ")
            ));
        }
    }
    let watched =
        |name: &str| args.actuators.is_empty() || args.actuators.iter().any(|n| n == name);
    let new_detector = || {
        let mut d = PlantFdl::new(
            cfg.actuators
                .iter()
                .enumerate()
                .filter(|(_, a)| watched(&a.name))
                .map(|(i, a)| (i, a.name.as_str(), &a.params)),
            settings,
            tick_s,
        );
        if let Some(ps) = args.expected_supply_pa {
            for (_, _, det) in d.detectors_mut() {
                det.set_expected_supply_pa(ps);
            }
        }
        d
    };
    let mut detector = new_detector();
    let watched_names: Vec<String> = detector.actuators().map(|(_, n)| n.to_string()).collect();

    // 2. An iceoryx2 node with the rig's iceoryx2 settings (the plant's must match), then the
    //    plant's services. `open()`, never `create()`: a monitor must not create the feedback
    //    service (it would give a second plant room to publish). Retry while the plant starts.
    let node = create_node(&cfg, &args.node_name)?;
    let names = ServiceNames::new(&cfg.server.ipc.service_prefix);
    let fb_name = ServiceName::new(&names.feedback).map_err(|e| anyhow!("{e:?}"))?;
    let ready_name = ServiceName::new(&names.feedback_ready).map_err(|e| anyhow!("{e:?}"))?;
    let started = Instant::now();
    let (fb_service, ready_service) = loop {
        let fb = node
            .service_builder(&fb_name)
            .publish_subscribe::<ehas_hil::wire::FeedbackFrame>()
            .open();
        let ev = node.service_builder(&ready_name).event().open();
        match (fb, ev) {
            (Ok(fb), Ok(ev)) => break (fb, ev),
            (fb, ev) => {
                if started.elapsed().as_secs_f64() >= args.connect_timeout_s
                    || STOP.load(Ordering::Relaxed)
                {
                    return Err(anyhow!(
                        "cannot open {} / {} (is the plant running with this prefix and \
                         iceoryx2 config?): {:?} {:?}",
                        names.feedback,
                        names.feedback_ready,
                        fb.err(),
                        ev.err()
                    ));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    };
    // The buffer: every tick is kept until we take it (the service allows up to 64).
    let subscriber = fb_service
        .subscriber_builder()
        .buffer_size(FEEDBACK_BUFFER)
        .create()
        .map_err(|e| anyhow!("subscriber {}: {e:?}", names.feedback))?;
    let listener = ready_service
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("listener {}: {e:?}", names.feedback_ready))?;

    // Optional acknowledgements on `<prefix>/ack` (and its `-ready` event, which the player
    // blocks on), created or opened with the attributes the player uses.
    let acks = if args.ack {
        Some(AckPublisher::create(
            &cfg,
            &format!("{}-ack", args.node_name),
        )?)
    } else {
        None
    };
    eprintln!(
        "fdl: watching {} on {} (threshold {:.2} bar, persistence {} ticks, supply drop {:.1} bar)",
        names.feedback,
        detector_names(&detector).join(", "),
        settings.residual_threshold_pa * 1e-5,
        detector
            .detectors()
            .next()
            .map(|(_, _, d)| d.persistence_ticks())
            .unwrap_or(0),
        settings.supply_drop_threshold_pa * 1e-5
    );

    let mut report = Report {
        actuators: watched_names,
        detections: Vec::new(),
        samples: 0,
        first_tick: None,
        last_tick: None,
        gaps: 0,
        missed_ticks: 0,
        restarts: 0,
        acks_sent: 0,
        wall_s: 0.0,
    };
    let start = Instant::now();
    let mut last_sample_at = Instant::now();
    'run: while !STOP.load(Ordering::Relaxed) {
        if args
            .duration_s
            .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            break;
        }
        if args
            .idle_exit_s
            .is_some_and(|s| last_sample_at.elapsed().as_secs_f64() >= s)
        {
            eprintln!(
                "fdl: no feedback for {:?}, stopping",
                last_sample_at.elapsed()
            );
            break;
        }
        // 3. Drain every sample buffered so far, oldest first.
        loop {
            let sample = match subscriber.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => return Err(anyhow!("receiving feedback: {e:?}")),
            };
            let frame = *sample.payload();
            drop(sample); // return the slot to the plant at once
            let fb = frame.header;
            if (fb.count as usize) < cfg.actuators.len() {
                return Err(anyhow!(
                    "the plant publishes {} actuators, {} configures {}: not the same plant",
                    fb.count,
                    args.config.display(),
                    cfg.actuators.len()
                ));
            }
            last_sample_at = Instant::now();

            // Bookkeeping: gaps (missed ticks) and restarts (the tick went backwards).
            match report.last_tick {
                Some(last) if fb.tick <= last => {
                    eprintln!(
                        "fdl: tick went back from {last} to {}: restarting the detector",
                        fb.tick
                    );
                    report.restarts += 1;
                    detector = new_detector();
                    report.first_tick = None;
                }
                Some(last) if fb.tick > last + 1 => {
                    report.gaps += 1;
                    report.missed_ticks += fb.tick - last - 1;
                }
                _ => {}
            }
            let first = *report.first_tick.get_or_insert(fb.tick);
            report.last_tick = Some(fb.tick);
            report.samples += 1;

            // 4. The detectors (pure, allocation-free), one per watched actuator on its own
            //    entry; print what they confirm.
            let entries = frame.active();
            detector.update(&fb, entries, |i, name, d| {
                let r = reported(name, d, &fb, &entries[i]);
                println!(
                    "fdl: tick {} (t = {:.3} s): {}: {} (residual {:+.3} bar, onset tick {}; active faults: [{}])",
                    r.tick,
                    r.time_s,
                    r.actuator,
                    r.kind,
                    r.residual_pa * 1e-5,
                    r.onset_tick,
                    r.active_faults.join(", ")
                );
                report.detections.push(r);
            });
            // Acknowledge after processing, so lockstep playback never runs ahead of us.
            if let Some(a) = &acks {
                a.ack(fb.tick)?;
                report.acks_sent += 1;
            }
            if args
                .max_ticks
                .is_some_and(|n| fb.tick.saturating_sub(first) + 1 >= n)
            {
                break 'run;
            }
        }
        // Block until the plant notifies the next feedback (or 100 ms pass, to check the stop
        // conditions). iceoryx2 0.10: the callback comes first, then the timeout.
        listener
            .timed_wait(|_event_id| {}, Duration::from_millis(100))
            .map_err(|e| anyhow!("waiting on {}: {e:?}", names.feedback_ready))?;
    }
    report.wall_s = start.elapsed().as_secs_f64();

    // 5. Summary and report.
    eprintln!(
        "fdl: {} samples, ticks {}, {} gaps ({} ticks missed), {} detections",
        report.samples,
        match (report.first_tick, report.last_tick) {
            (Some(a), Some(b)) => format!("{a}..={b}"),
            _ => "none".to_string(),
        },
        report.gaps,
        report.missed_ticks,
        report.detections.len()
    );
    if let Some(path) = &args.out {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// A detection confirmed on actuator `name` by the sample of header `fb` and entry `e` (so
/// `d.tick == fb.tick`).
fn reported(name: &str, d: &Detection, fb: &FeedbackHeader, e: &FeedbackEntry) -> Reported {
    Reported {
        actuator: name.to_string(),
        kind: d.kind.as_str(),
        tick: d.tick,
        onset_tick: d.onset_tick,
        time_s: fb.sim_time_ns as f64 * 1e-9,
        residual_pa: d.residual_pa,
        active_faults: fault_mask_names(e.fault_mask).collect(),
    }
}

/// The names of the actuators a [`PlantFdl`] watches.
fn detector_names(d: &PlantFdl) -> Vec<&str> {
    d.actuators().map(|(_, n)| n).collect()
}
