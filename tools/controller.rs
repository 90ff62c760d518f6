//! Example external controller for ehas-hil: a P/PI position loop over iceoryx2.
//!
//! Written to be copied. It is the smallest complete controller a rig engineer needs:
//!
//! 1. connect to the plant's services (`IoxController::connect`), which reads the plant's
//!    description: its actuators' names and entry indices;
//! 2. wait for the next feedback sample and take the newest: blocked on the `feedback-ready`
//!    event (`--wait event`, the default), or polling the feedback subscriber with a short
//!    sleep between polls (`--wait poll`: no listener, so the plant's notify makes no system
//!    call);
//! 3. for every actuator, compute the current from a position reference (a scenario file's
//!    `reference_m` profile, evaluated on the plant's simulated time: the same scenario for
//!    every actuator, or one per actuator with `--actuator-scenario NAME=FILE`); an actuator
//!    whose loop is closed by levers (the rudder servo, a `[rudder]` section) gets the lever
//!    input that settles it at the reference instead (`lever_input_m`, current 0);
//! 4. publish one `CommandFrame` for the whole plant with an increasing sequence number and
//!    the CLOCK_MONOTONIC send time, which the plant echoes back so the round trip can be
//!    measured.
//!
//! It prints (and with `--out` writes as JSON and `.hgrm`) the round trip from command send
//! to the first feedback that echoes it, and the tracking error.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use hdrhistogram::Histogram;

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::client::{FeedbackWait, WaitMode};
use ehas_hil::ipc::iox::IoxController;
use ehas_hil::rt::clock::monotonic_ns;
use ehas_hil::scenario::{Drive, PiController, Scenario};
use ehas_hil::soak::{ActuatorTracking, ControllerReport};
use ehas_hil::telemetry::{percentile_distribution, summary};
use ehas_hil::wire::FB_STALE_COMMAND;

/// Example P/PI position controller for the ehas-hil plant.
#[derive(Parser, Debug)]
#[command(name = "ehas-hil-controller", version, about)]
pub struct Args {
    /// Parameter set or rig of the plant (for the service prefix, the actuators, their valve
    /// limits and the iceoryx2 config).
    #[arg(long, short = 'c', default_value = "hil-config/gt-fuel.toml")]
    config: PathBuf,
    /// Override a configuration key (as for the plant).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Closed-loop scenario whose `reference_m` profile and gains to follow.
    #[arg(
        long,
        short = 's',
        default_value = "hil-config/scenarios/closed-step.toml"
    )]
    scenario: PathBuf,
    /// A scenario for one actuator of a multi-actuator plant instead of `--scenario`
    /// (repeatable): `NAME=FILE`.
    #[arg(long = "actuator-scenario", value_name = "NAME=FILE")]
    actuator_scenarios: Vec<String>,
    /// Repeat the reference profile every scenario duration (for soaks).
    #[arg(long)]
    repeat: bool,
    /// Stop after this many seconds of wall time (default: until SIGINT/SIGTERM).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Stop after this many feedback samples.
    #[arg(long)]
    max_feedback: Option<u64>,
    /// Stop (with an error) when no feedback arrives for this many seconds; a warning is
    /// printed every 5 s of silence either way.
    #[arg(long)]
    idle_exit_s: Option<f64>,
    /// How long to wait for the plant to appear, s.
    #[arg(long, default_value_t = 10.0)]
    connect_timeout_s: f64,
    /// How to wait for each feedback sample: `event` blocks on `<prefix>/feedback-ready`;
    /// `poll` creates no listener and polls the feedback subscriber, sleeping
    /// `--poll-interval-us` between polls (the plant's notify then makes no system call).
    #[arg(long, value_enum, value_name = "MODE", default_value_t = WaitMode::Event, hide_possible_values = true)]
    wait: WaitMode,
    /// With `--wait poll`: the sleep between two polls that found no new sample, us (the
    /// OS's timer slack, 50 us for a normal thread, comes on top); 0 spins on a whole CPU.
    #[arg(long, value_name = "US", default_value_t = 200)]
    poll_interval_us: u64,
    /// iceoryx2 node name (unique per controller instance helps when reading node lists).
    #[arg(long, default_value = "ehas-hil-controller")]
    node_name: String,
    /// Write `controller.json` and `round_trip.hgrm` into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a CSV trace (one row per feedback: time, reference, position, current) here: the
    /// first actuator's; on a plant of several, each actuator's also in `NAME.<actuator>.csv`.
    #[arg(long)]
    trace: Option<PathBuf>,
}

impl Args {
    /// How the controller waits for feedback, from `--wait` and `--poll-interval-us`.
    fn feedback_wait(&self) -> FeedbackWait {
        self.wait
            .with_interval(Duration::from_micros(self.poll_interval_us))
    }
}

/// One actuator's position loop.
struct Loop {
    name: String,
    /// Its entry index in the plant's samples (from the description).
    index: usize,
    reference_m: ehas_hil::scenario::Profile,
    duration_s: f64,
    pi: PiController,
    /// A lever-closed actuator (the rudder servo of seed 001): the reference goes out as
    /// the lever input that settles the surface there, the current stays 0.
    lever: Option<ehas_hil::model::rudder::RudderParams>,
    /// Its parameters (the stroke the lever mapping needs).
    params: ehas_hil::model::Params,
    se: f64,
    emax: f64,
    last_ref: f64,
    last_pos: f64,
    /// An on/off valve actuator: commanded by a PWM descriptor instead of a current.
    pwm: bool,
}

/// The PWM law for an on/off valve actuator (spec 003 S7): within 0.1 mm, both valves off;
/// else 33 Hz PWM of the valve that reduces the error, duty `min(1, 0.2 + 100/m |e|)` (the
/// plant latches a new descriptor at its next period boundary). Writes the entry; returns
/// the signed duty (traced in the current column).
fn pwm_command(e: &mut ehas_hil::wire::CommandEntry, error_m: f64) -> f64 {
    use ehas_hil::wire::CMD_PWM;
    let dir = if error_m.abs() <= 1e-4 {
        0
    } else if error_m > 0.0 {
        1
    } else {
        -1
    };
    e.flags |= CMD_PWM;
    e.pwm_hz = 33.0;
    e.pwm_direction = dir;
    e.pwm_duty = if dir == 0 {
        0.0
    } else {
        (0.2 + 100.0 * error_m.abs()).min(1.0)
    };
    e.pwm_duty * f64::from(dir)
}

static STOP: AtomicBool = AtomicBool::new(false);

/// How long without feedback before the controller cleans up after dead iceoryx2 nodes.
const CLEANUP_AFTER_SILENCE: Duration = Duration::from_millis(100);

/// How often, while the silence lasts, it cleans up again.
const CLEANUP_EVERY: Duration = Duration::from_millis(200);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

#[allow(dead_code)] // also compiled into `ehas-hil controller`, which calls `run`
fn main() -> Result<()> {
    run(Args::parse())
}

/// Runs the controller until its duration, feedback count or a signal ends it.
pub fn run(args: Args) -> Result<()> {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let cfg = HilConfig::load(&args.config, &args.sets)?;
    let mut loops = build_loops(&args, &cfg)?;
    let ctl = connect(&args, &cfg, &mut loops)?;
    let start = Instant::now();
    let mut tally = Tally::new()?;
    follow(&args, &cfg, &ctl, &mut loops, &mut tally, start)?;
    let report = tally.report(&loops, start, &ctl);
    print_report(&report);
    if let Some(path) = &args.trace {
        write_traces(path, &cfg, loops.len(), &tally.trace)?;
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(
            dir.join("controller.json"),
            serde_json::to_string_pretty(&report)?,
        )?;
        std::fs::write(
            dir.join("round_trip.hgrm"),
            percentile_distribution(&tally.rtt),
        )?;
    }
    Ok(())
}

/// One loop per actuator, each on its own parameter set and scenario (`--scenario`, or the
/// actuator's `--actuator-scenario NAME=FILE`); an `--actuator-scenario` naming no actuator
/// of the plant is an error.
fn build_loops(args: &Args, cfg: &HilConfig) -> Result<Vec<Loop>> {
    let mut loops: Vec<Loop> = Vec::with_capacity(cfg.actuators.len());
    for (i, a) in cfg.actuators.iter().enumerate() {
        let path = match args
            .actuator_scenarios
            .iter()
            .filter_map(|s| s.split_once('='))
            .find(|(n, _)| *n == a.name)
        {
            Some((_, p)) => PathBuf::from(p),
            None => args.scenario.clone(),
        };
        let sc = Scenario::load(&path, &cfg.single(i))?;
        let Drive::ClosedLoop { reference_m, .. } = &sc.drive else {
            bail!(
                "{}: the controller follows a closed_loop scenario (drive.mode = \"closed_loop\")",
                path.display()
            );
        };
        let reference_m = reference_m.clone();
        // P or PI with the scenario's gains, saturated at the valve's full opening
        // an on/off valve actuator follows the reference with its PWM law (the gains unused)
        let Some(pi) = PiController::for_drive(&sc.drive, a.params.valve_i_max_ma) else {
            bail!("{}: no controller in this scenario", path.display());
        };
        loops.push(Loop {
            name: a.name.clone(),
            index: i,
            reference_m,
            duration_s: sc.duration_s,
            pi,
            lever: a
                .params
                .rudder
                .filter(|r| r.lever_for_position_m(&a.params, 0.0).is_some()),
            params: a.params.clone(),
            se: 0.0,
            emax: 0.0,
            last_ref: f64::NAN,
            last_pos: f64::NAN,
            pwm: a.params.onoff.is_some(),
        });
    }
    for (n, _) in args
        .actuator_scenarios
        .iter()
        .filter_map(|s| s.split_once('='))
    {
        if cfg.actuator(n).is_none() {
            bail!(
                "--actuator-scenario {n}=...: the plant has no actuator {n:?} (it has {})",
                cfg.actuator_names().join(", ")
            );
        }
    }
    Ok(loops)
}

/// Connects to the plant and resolves every loop's entry index once, from the plant's own
/// description.
fn connect(args: &Args, cfg: &HilConfig, loops: &mut [Loop]) -> Result<IoxController> {
    let ctl = IoxController::connect_waiting(
        cfg,
        &args.node_name,
        Duration::from_secs_f64(args.connect_timeout_s),
        args.feedback_wait(),
    )
    .context("connecting to the plant")?;
    for l in loops.iter_mut() {
        l.index = ctl.index_of(&l.name)?.with_context(|| {
            format!(
                "the plant on {} has no actuator {:?} (is it running another configuration?)",
                cfg.server.ipc.service_prefix, l.name
            )
        })?;
    }
    eprintln!(
        "controller: connected to {} ({} actuator{}), waiting by {}",
        cfg.server.ipc.service_prefix,
        loops.len(),
        if loops.len() == 1 { "" } else { "s" },
        match ctl.feedback_wait() {
            FeedbackWait::Event => "the feedback-ready event".to_string(),
            FeedbackWait::Poll { interval } => format!("polling every {} us", interval.as_micros()),
        }
    );
    Ok(ctl)
}

/// One row of the trace: plant time, actuator index, reference, position, velocity, current.
type TraceRow = (f64, usize, f64, f64, f64, f64);

/// What the control loop counts: feedback, commands, round trips, the trace.
struct Tally {
    rtt: Histogram<u64>,
    seq: u64,
    last_measured_seq: u64,
    t0_ns: Option<u64>,
    last_tick: Option<u64>,
    n_fb: u64,
    skipped: u64,
    stale: u64,
    n_err: u64,
    trace: Vec<TraceRow>,
}

impl Tally {
    fn new() -> Result<Self> {
        Ok(Tally {
            rtt: Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)?,
            seq: 0,
            last_measured_seq: 0,
            t0_ns: None,
            last_tick: None,
            n_fb: 0,
            skipped: 0,
            stale: 0,
            n_err: 0,
            trace: Vec::new(),
        })
    }

    /// The report of the run that started at `start`, on the connection `ctl`.
    fn report(&self, loops: &[Loop], start: Instant, ctl: &IoxController) -> ControllerReport {
        let (se, emax) = loops
            .iter()
            .fold((0.0, 0.0f64), |(s, m), l| (s + l.se, m.max(l.emax)));
        let samples = self.n_err * loops.len() as u64;
        let rms = |se: f64, n: u64| if n > 0 { (se / n as f64).sqrt() } else { 0.0 };
        ControllerReport {
            feedback_received: self.n_fb,
            commands_sent: self.seq,
            feedback_ticks_skipped: self.skipped,
            stale_feedback: self.stale,
            round_trip: summary(&self.rtt),
            tracking_rms_m: rms(se, samples),
            tracking_max_m: emax,
            final_reference_m: loops[0].last_ref,
            final_position_m: loops[0].last_pos,
            wall_s: start.elapsed().as_secs_f64(),
            actuators: loops
                .iter()
                .map(|l| ActuatorTracking {
                    name: l.name.clone(),
                    tracking_rms_m: rms(l.se, self.n_err),
                    tracking_max_m: l.emax,
                    final_reference_m: l.last_ref,
                    final_position_m: l.last_pos,
                })
                .collect(),
            wait: ctl.feedback_wait().name().to_string(),
            empty_polls: ctl.empty_polls(),
        }
    }
}

/// The silence of the plant: when feedback last came, when dead nodes were last cleaned up,
/// when to warn next.
struct Silence {
    last_feedback: Instant,
    last_cleanup: Instant,
    next_warning: f64,
}

impl Silence {
    fn new() -> Self {
        Silence {
            last_feedback: Instant::now(),
            last_cleanup: Instant::now(),
            next_warning: 5.0,
        }
    }

    /// Feedback came.
    fn heard(&mut self) {
        self.last_feedback = Instant::now();
        self.next_warning = 5.0;
    }

    /// A wake-up without a new sample (a silence): the plant may have been killed. Cleans up
    /// after dead nodes so that its restart is seen, warns every 5 s, and gives up after
    /// `idle_exit_s`.
    fn quiet(&mut self, ctl: &IoxController, idle_exit_s: Option<f64>) -> Result<()> {
        // Never while feedback flows: the clean-up reads every node's files on the machine,
        // which took 40-80 ms a call in a debug build on a loaded machine, longer than the
        // plant's watchdog (50 ms by default), so a clean-up every 200 ms of a running loop
        // tripped it several times a second.
        if self.last_feedback.elapsed() >= CLEANUP_AFTER_SILENCE
            && self.last_cleanup.elapsed() >= CLEANUP_EVERY
        {
            ctl.cleanup_dead_nodes();
            self.last_cleanup = Instant::now();
        }
        let silent = self.last_feedback.elapsed().as_secs_f64();
        if idle_exit_s.is_some_and(|t| silent >= t) {
            bail!("no feedback from the plant for {silent:.1} s");
        }
        if silent >= self.next_warning {
            eprintln!("controller: no feedback for {silent:.0} s (is the plant running? same user and iceoryx2 config?)");
            self.next_warning += 5.0;
        }
        Ok(())
    }
}

/// The control loop: waits for each feedback sample, answers every new tick with one command
/// frame, until a signal, `--duration-s` or `--max-feedback` ends it.
fn follow(
    args: &Args,
    cfg: &HilConfig,
    ctl: &IoxController,
    loops: &mut [Loop],
    tally: &mut Tally,
    start: Instant,
) -> Result<()> {
    let tick_s = cfg.tick_s();
    let mut cmd = ctl.command_frame()?;
    let mut silence = Silence::new();
    while !STOP.load(Ordering::Relaxed) {
        if let Some(d) = args.duration_s {
            if start.elapsed().as_secs_f64() >= d {
                break;
            }
        }
        if args.max_feedback.is_some_and(|m| tally.n_fb >= m) {
            break;
        }
        let Some(fb) = ctl.wait_feedback(Duration::from_millis(100))? else {
            silence.quiet(ctl, args.idle_exit_s)?;
            continue;
        };
        silence.heard();
        if !tally.take(&fb, monotonic_ns()) {
            continue; // already answered this tick
        }
        let t0 = tally.t0_ns.unwrap_or(fb.header.sim_time_ns);
        // the trace keeps the plant time since the first feedback (it never wraps, so a plot
        // of it spans the whole run); the reference repeats on it with --repeat
        let t_plant = (fb.header.sim_time_ns - t0) as f64 / 1e9;
        for l in loops.iter_mut() {
            let mut t = (fb.header.sim_time_ns - t0) as f64 * 1e-9;
            if args.repeat {
                t %= l.duration_s;
            }
            let current = l.command(&fb, &mut cmd, t, tick_s);
            if args.trace.is_some() {
                let (r, x) = (l.last_ref, l.last_pos);
                let v = fb.entries[l.index].velocity_m_s;
                tally.trace.push((t_plant, l.index, r, x, v, current));
            }
        }
        tally.seq += 1;
        cmd.header.sequence = tally.seq;
        cmd.header.send_time_ns = monotonic_ns();
        ctl.send(&cmd)?;
    }
    Ok(())
}

impl Tally {
    /// Counts a feedback sample received at `now_ns`: false for a tick already answered.
    /// Books skipped ticks, stale feedback, the round trip of the first feedback that echoes
    /// a command sent, and the plant time the reference runs on.
    fn take(&mut self, fb: &ehas_hil::wire::FeedbackFrame, now_ns: u64) -> bool {
        let h = fb.header;
        if self.last_tick == Some(h.tick) {
            return false;
        }
        self.n_fb += 1;
        if let Some(lt) = self.last_tick {
            if h.tick > lt + 1 {
                self.skipped += h.tick - lt - 1;
            }
        }
        self.last_tick = Some(h.tick);
        if h.status & FB_STALE_COMMAND != 0 {
            self.stale += 1;
        }
        // round trip: first feedback that echoes a command we sent
        if h.command_sequence > self.last_measured_seq
            && h.command_sequence <= self.seq
            && h.command_send_time_ns > 0
        {
            let rtt = now_ns.saturating_sub(h.command_send_time_ns).max(1);
            self.rtt.saturating_record(rtt);
            self.last_measured_seq = h.command_sequence;
        }
        // the reference runs on the plant's simulated time, from the first feedback seen
        // (a restarted plant counts its time from 0 again: the reference then starts over)
        if !matches!(self.t0_ns, Some(t0) if t0 <= h.sim_time_ns) {
            self.t0_ns = Some(h.sim_time_ns);
        }
        self.n_err += 1;
        true
    }
}

impl Loop {
    /// This actuator's command for the feedback `fb` at reference time `t`, written into its
    /// entry of `cmd`: the current (PI, or the PWM law's signed duty), or for a lever-closed
    /// actuator its lever (current 0). Books the tracking error. Returns the current.
    fn command(
        &mut self,
        fb: &ehas_hil::wire::FeedbackFrame,
        cmd: &mut ehas_hil::wire::CommandFrame,
        t: f64,
        tick_s: f64,
    ) -> f64 {
        let x = fb.entries[self.index].position_m;
        let r = self.reference_m.value_at(t);
        let e = r - x;
        self.se += e * e;
        self.emax = self.emax.max(e.abs());
        self.last_ref = r;
        self.last_pos = x;
        let entry = &mut cmd.entries[self.index];
        let current = match &self.lever {
            Some(ru) => {
                // the levers close the loop inside the plant: command the lever
                entry.lever_input_m = ru.lever_for_position_m(&self.params, r).unwrap_or(0.0);
                0.0
            }
            None if self.pwm => pwm_command(entry, e),
            None => self.pi.update(r, x, tick_s),
        };
        if !self.pwm {
            entry.current_ma = current;
        }
        current
    }
}

/// Prints the report's summary line, and one line per actuator on a plant of several.
fn print_report(report: &ControllerReport) {
    println!(
        "controller: {} feedback, {} commands, {} ticks skipped | round trip us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} | tracking RMS {:.3} mm max {:.3} mm | final ref {:.3} mm pos {:.3} mm | wait {} ({} empty polls)",
        report.feedback_received,
        report.commands_sent,
        report.feedback_ticks_skipped,
        report.round_trip.p50_us,
        report.round_trip.p99_us,
        report.round_trip.p999_us,
        report.round_trip.max_us,
        report.tracking_rms_m * 1e3,
        report.tracking_max_m * 1e3,
        report.final_reference_m * 1e3,
        report.final_position_m * 1e3,
        report.wait,
        report.empty_polls
    );
    if report.actuators.len() > 1 {
        for a in &report.actuators {
            println!(
                "controller: {} tracking RMS {:.3} mm max {:.3} mm | final ref {:.3} mm pos {:.3} mm",
                a.name,
                a.tracking_rms_m * 1e3,
                a.tracking_max_m * 1e3,
                a.final_reference_m * 1e3,
                a.final_position_m * 1e3
            );
        }
    }
}

/// The first actuator's trace at `path` (the columns of before, what `demo` and `soak`
/// read); on a plant of several, every actuator's also at `path.NAME.csv`.
fn write_traces(
    path: &std::path::Path,
    cfg: &HilConfig,
    n_loops: usize,
    trace: &[TraceRow],
) -> Result<()> {
    let names = cfg.actuator_names();
    let mut files = vec![(path.to_path_buf(), 0usize)];
    if n_loops > 1 {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "trace".into());
        files.extend(
            names
                .iter()
                .enumerate()
                .map(|(k, n)| (path.with_file_name(format!("{stem}.{n}.csv")), k)),
        );
    }
    for (file, k) in files {
        use std::io::Write as _;
        let mut w = std::io::BufWriter::new(
            std::fs::File::create(&file).with_context(|| format!("creating {}", file.display()))?,
        );
        writeln!(w, "t_s,reference_m,position_m,velocity_m_s,current_ma")?;
        for (t, _, r, x, v, i) in trace.iter().filter(|row| row.1 == k) {
            let t = ehas_hil::scenario::csv_time_s(*t);
            writeln!(w, "{t},{r},{x},{v},{i}")?;
        }
        w.flush()?;
    }
    Ok(())
}
