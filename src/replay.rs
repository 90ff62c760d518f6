//! Replay of recordings: re-simulation (the recorded commands through the model again) and
//! playback (the recorded feedback published again on the plant's services).

use std::time::Duration;

use crate::config::{ConfigError, HilConfig};
use crate::faults::{FaultInjectors, FaultSchedule};
use crate::ipc::FeedbackSink;
use crate::record::{RecordError, Recording};
use crate::rt::clock::{monotonic_ns, sleep_until_ns};
use crate::rt::engine::{Engine, PlantMode};
use crate::telemetry::tick::{RxKind, TickRecord};
use crate::wire::v1::Feedback;
use crate::wire::{self};

/// Replay errors.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading the recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The recorded or overridden configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The recording cannot be replayed as asked.
    #[error("{0}")]
    Unsupported(String),
    /// IPC failed (playback).
    #[error(transparent)]
    Ipc(#[from] crate::ipc::IpcError),
}

/// Re-simulation options.
#[derive(Debug, Clone, Default)]
pub struct ResimOptions {
    /// `--set` overrides on the recorded configuration (a what-if).
    pub sets: Vec<String>,
    /// A fault schedule replacing the recorded one and its changes (a what-if).
    pub faults: Option<FaultSchedule>,
    /// Pace the ticks at the recorded period (else as fast as possible).
    pub realtime: bool,
}

/// The first difference between recorded and re-simulated feedback.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FirstDiff {
    /// Tick.
    pub tick: u64,
    /// Feedback field.
    pub field: &'static str,
    /// Recorded value (as text, exact).
    pub recorded: String,
    /// Re-simulated value.
    pub resimulated: String,
}

/// Result of a re-simulation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ResimReport {
    /// Ticks re-simulated.
    pub ticks: u64,
    /// Whether the recorded configuration and faults were used unchanged.
    pub as_recorded: bool,
    /// Whether every feedback field (but the publish time) matched bit for bit.
    pub identical: bool,
    /// The first difference, if any.
    pub first_diff: Option<FirstDiff>,
    /// Largest |position difference|, m.
    pub max_position_diff_m: f64,
    /// Largest |head pressure difference|, Pa.
    pub max_p_head_diff_pa: f64,
    /// Largest |rod pressure difference|, Pa.
    pub max_p_rod_diff_pa: f64,
    /// Fault schedule changes applied from the recording.
    pub fault_changes: u64,
    /// Whether the file was cut short (re-simulated up to its last complete frame).
    pub truncated: bool,
}

fn f64_diff(field: &'static str, a: f64, b: f64) -> Option<(&'static str, String, String)> {
    (a.to_bits() != b.to_bits()).then(|| (field, format!("{a:?}"), format!("{b:?}")))
}

fn u_diff(field: &'static str, a: u64, b: u64) -> Option<(&'static str, String, String)> {
    (a != b).then(|| (field, a.to_string(), b.to_string()))
}

/// The first field (in ABI order) where two feedback samples differ, ignoring the publish time.
pub fn feedback_diff(a: &Feedback, b: &Feedback) -> Option<(&'static str, String, String)> {
    u_diff("version", a.version as u64, b.version as u64)
        .or_else(|| u_diff("status", a.status as u64, b.status as u64))
        .or_else(|| u_diff("tick", a.tick, b.tick))
        .or_else(|| u_diff("sim_time_ns", a.sim_time_ns, b.sim_time_ns))
        .or_else(|| u_diff("command_sequence", a.command_sequence, b.command_sequence))
        .or_else(|| {
            u_diff(
                "command_send_time_ns",
                a.command_send_time_ns,
                b.command_send_time_ns,
            )
        })
        .or_else(|| f64_diff("position_m", a.position_m, b.position_m))
        .or_else(|| f64_diff("velocity_m_s", a.velocity_m_s, b.velocity_m_s))
        .or_else(|| f64_diff("p_head_pa", a.p_head_pa, b.p_head_pa))
        .or_else(|| f64_diff("p_rod_pa", a.p_rod_pa, b.p_rod_pa))
        .or_else(|| f64_diff("supply_pa", a.supply_pa, b.supply_pa))
        .or_else(|| f64_diff("return_pa", a.return_pa, b.return_pa))
        .or_else(|| {
            f64_diff(
                "lagged_current_ma",
                a.lagged_current_ma,
                b.lagged_current_ma,
            )
        })
        .or_else(|| {
            f64_diff(
                "current_applied_ma",
                a.current_applied_ma,
                b.current_applied_ma,
            )
        })
        .or_else(|| f64_diff("load_n", a.load_n, b.load_n))
        .or_else(|| u_diff("fault_mask", a.fault_mask, b.fault_mask))
        .or_else(|| {
            u_diff(
                "commands_rejected",
                a.commands_rejected,
                b.commands_rejected,
            )
        })
        .or_else(|| u_diff("deadline_misses", a.deadline_misses, b.deadline_misses))
}

/// The plant mode named in a recording header.
pub fn mode_of(name: &str) -> Result<PlantMode, ReplayError> {
    PlantMode::from_name(name).ok_or_else(|| {
        ReplayError::Unsupported(format!("unknown plant mode {name:?} in the recording"))
    })
}

/// Feeds the recorded commands into the model tick by tick. `on_tick` receives every
/// re-simulated record (the recorded one with the new inputs and feedback).
pub fn resimulate(
    rec: &mut Recording,
    opts: &ResimOptions,
    on_tick: &mut dyn FnMut(&TickRecord),
) -> Result<ResimReport, ReplayError> {
    let h = rec.header().clone();
    let cfg = HilConfig::from_text("<recorded configuration>", &h.config_toml, &opts.sets)?;
    let mode = mode_of(&h.plant_mode)?;
    let recorded_faults = if h.faults_toml.trim().is_empty() {
        FaultSchedule::empty()
    } else {
        FaultSchedule::from_toml_str("<recorded fault schedule>", &h.faults_toml, cfg.tick_s())?
    };
    let schedule = opts.faults.clone().unwrap_or(recorded_faults);
    let mut engine = Engine::with_faults(&cfg, mode, &schedule);
    let tick_ns = engine.tick_ns();
    let mut report = ResimReport {
        ticks: 0,
        as_recorded: opts.sets.is_empty() && opts.faults.is_none(),
        identical: true,
        first_diff: None,
        max_position_diff_m: 0.0,
        max_p_head_diff_pa: 0.0,
        max_p_rod_diff_pa: 0.0,
        fault_changes: 0,
        truncated: false,
    };
    let start = monotonic_ns();
    while let Some(frame) = rec.next_tick() {
        let r = frame?;
        let k = r.feedback.tick;
        if k < engine.ticks() {
            return Err(ReplayError::Unsupported(format!(
                "the recording goes back from tick {} to tick {k} ({}); re-simulation needs every tick once, in order",
                engine.ticks().saturating_sub(1),
                if k + 1 == engine.ticks() { "a duplicated frame" } else { "ticks out of order" }
            )));
        }
        if k != engine.ticks() {
            return Err(ReplayError::Unsupported(format!(
                "the recording skips from tick {} to tick {k} (frames dropped while recording); re-simulation needs every tick",
                engine.ticks()
            )));
        }
        for (at, toml) in rec.take_fault_changes() {
            report.fault_changes += 1;
            if opts.faults.is_some() {
                continue; // a what-if schedule replaces the recorded ones
            }
            let sched = if toml.trim().is_empty() {
                FaultSchedule::empty()
            } else {
                FaultSchedule::from_toml_str(
                    &format!("<fault change at tick {at}>"),
                    &toml,
                    cfg.tick_s(),
                )?
            };
            // shim until format 2 (helper D): a format-1 recording is one actuator
            let mut next = FaultInjectors::new(&sched, &cfg.actuator_names(), cfg.tick_s());
            engine.swap_faults(&mut next);
        }
        if opts.realtime {
            sleep_until_ns(start + (k + 1) * tick_ns);
        }
        // shim until format 2 (helper D): the v1 command goes in as a one-entry sample, and
        // actuator 0's entry comes back as the v1 feedback
        let cmd = (r.rx != RxKind::None).then(|| r.command_rx.to_frame());
        engine.deadline_misses = r.feedback.deadline_misses;
        let overrun = r.feedback.status & wire::FB_OVERRUN != 0;
        let out = engine.tick(cmd.as_ref(), overrun);
        let mut fb = Feedback::from_frame(&out.feedback.header, &out.feedback.entries[0]);
        let applied = out.actuators[0].inputs;
        fb.publish_time_ns = r.feedback.publish_time_ns;
        if let Some((field, a, b)) = feedback_diff(&r.feedback, &fb) {
            if report.identical {
                report.identical = false;
                report.first_diff = Some(FirstDiff {
                    tick: k,
                    field,
                    recorded: a,
                    resimulated: b,
                });
            }
        }
        report.max_position_diff_m = report
            .max_position_diff_m
            .max((fb.position_m - r.feedback.position_m).abs());
        report.max_p_head_diff_pa = report
            .max_p_head_diff_pa
            .max((fb.p_head_pa - r.feedback.p_head_pa).abs());
        report.max_p_rod_diff_pa = report
            .max_p_rod_diff_pa
            .max((fb.p_rod_pa - r.feedback.p_rod_pa).abs());
        report.ticks += 1;
        let mut nr = r;
        nr.applied = applied;
        nr.feedback = fb;
        nr.fault_swap = false;
        on_tick(&nr);
    }
    report.truncated = rec.status().truncated;
    Ok(report)
}

/// Playback pacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// At the recorded tick period divided by this speed factor (1 = real time).
    Speed(f64),
    /// As fast as possible.
    Unpaced,
    /// Each sample only after the client acknowledged the previous one (`<prefix>/ack`),
    /// waiting at most this long.
    Lockstep(Duration),
}

/// Playback options.
#[derive(Debug, Clone)]
pub struct PlaybackOptions {
    /// `--set` overrides on the recorded configuration (the service prefix, typically).
    pub sets: Vec<String>,
    /// Pacing.
    pub pace: Pace,
    /// Set [`wire::FB_PLAYBACK`] in the published status (off: indistinguishable from live).
    pub mark: bool,
}

/// Result of a playback.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PlaybackReport {
    /// Samples published.
    pub published: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Whether the file was cut short.
    pub truncated: bool,
}

/// Publishes the recorded feedback on the recorded (or overridden) services, as the live plant
/// did: every published frame, in order, with a fresh publish time.
pub fn playback(
    rec: &mut Recording,
    opts: &PlaybackOptions,
) -> Result<PlaybackReport, ReplayError> {
    let h = rec.header().clone();
    let cfg = HilConfig::from_text("<recorded configuration>", &h.config_toml, &opts.sets)?;
    let mut io = crate::ipc::iox::IoxPlant::create(&cfg, false)?;
    // clients resolve actuators from the description, as they do on a live plant
    let mode = mode_of(&h.plant_mode).unwrap_or(crate::rt::engine::PlantMode::Simplified);
    let description = Engine::new(&cfg, mode).description();
    let status = crate::ipc::iox::IoxStatusPublisher::create(&cfg, &description)?;
    let acks = match opts.pace {
        Pace::Lockstep(_) => Some(crate::ipc::iox::AckSubscriber::create(&cfg)?),
        _ => None,
    };
    if let (Pace::Lockstep(timeout), Some(a)) = (opts.pace, acks.as_ref()) {
        // lockstep: nothing is published before the client under test listens
        let wait = timeout.max(Duration::from_secs(30));
        if !a.wait_for_client(wait) {
            return Err(ReplayError::Unsupported(format!(
                "lockstep: no client acknowledging on {}/ack within {:.0} s",
                cfg.server.ipc.service_prefix,
                wait.as_secs_f64()
            )));
        }
    }
    let tick_ns = h.tick_ns.max(1);
    let start = monotonic_ns();
    let mut n = 0u64;
    while let Some(frame) = rec.next_tick() {
        let r = frame?;
        if !r.published {
            continue;
        }
        match opts.pace {
            Pace::Speed(s) => {
                sleep_until_ns(start + ((n + 1) as f64 * tick_ns as f64 / s.max(1e-6)) as u64)
            }
            Pace::Unpaced | Pace::Lockstep(_) => {}
        }
        // shim until format 2 (helper D): the v1 feedback goes out as a one-entry frame
        let mut fb = r.feedback;
        if opts.mark {
            fb.status |= wire::FB_PLAYBACK;
        }
        fb.publish_time_ns = monotonic_ns();
        let (header, entry) = fb.to_frame();
        let mut frame = wire::FeedbackFrame {
            header,
            ..wire::FeedbackFrame::default()
        };
        frame.entries[0] = entry;
        status.serve_late_subscribers();
        io.publish(&frame)?;
        n += 1;
        if let (Pace::Lockstep(timeout), Some(a)) = (opts.pace, acks.as_ref()) {
            if !a.wait_for(fb.tick, timeout)? {
                return Err(ReplayError::Unsupported(format!(
                    "lockstep: no acknowledgement of tick {} within {:.1} s on {}/ack",
                    fb.tick,
                    timeout.as_secs_f64(),
                    cfg.server.ipc.service_prefix
                )));
            }
        }
    }
    Ok(PlaybackReport {
        published: n,
        wall_s: (monotonic_ns() - start) as f64 * 1e-9,
        truncated: rec.status().truncated,
    })
}
