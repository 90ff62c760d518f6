//! Replay of recordings: re-simulation (the recorded commands through the model again, every
//! actuator of the plant, with a bit-for-bit verdict per actuator and for the plant) and
//! playback (the recorded feedback published again on the plant's services, every actuator or
//! the chosen ones). Recordings of format 1 (one actuator, ABI 1) replay too.

use std::time::Duration;

use crate::config::{ConfigError, HilConfig};
use crate::faults::{FaultInjectors, FaultSchedule};
use crate::ipc::FeedbackSink;
use crate::record::{v1, RecordError, Recording, RecordingHeader, TickFrame};
use crate::rt::clock::{monotonic_ns, sleep_until_ns};
use crate::rt::engine::{Engine, PlantMode, TickOutcome};
use crate::telemetry::tick::{ActuatorTick, RxKind};
use crate::wire::frame::{CommandFrame, FeedbackEntry, FeedbackFrame, FeedbackHeader, ShadowFrame};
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
    /// The actuator whose entry differs (`None`: the plant's feedback header).
    pub actuator: Option<String>,
    /// Feedback field.
    pub field: &'static str,
    /// Recorded value (as text, exact).
    pub recorded: String,
    /// Re-simulated value.
    pub resimulated: String,
}

/// One actuator's part of the verdict.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActuatorVerdict {
    /// Index in the plant.
    pub index: usize,
    /// Name.
    pub name: String,
    /// Whether its feedback is in the recording (if not, it was re-simulated from its commands
    /// but there is nothing to compare it with).
    pub feedback_recorded: bool,
    /// Its first difference, if any.
    pub first_diff: Option<FirstDiff>,
    /// Largest |position difference|, m.
    pub max_position_diff_m: f64,
    /// Largest |head pressure difference|, Pa.
    pub max_p_head_diff_pa: f64,
    /// Largest |rod pressure difference|, Pa.
    pub max_p_rod_diff_pa: f64,
}

impl ActuatorVerdict {
    fn add(&mut self, rec: &FeedbackEntry, new: &FeedbackEntry) {
        self.max_position_diff_m = self
            .max_position_diff_m
            .max((new.position_m - rec.position_m).abs());
        self.max_p_head_diff_pa = self
            .max_p_head_diff_pa
            .max((new.p_head_pa - rec.p_head_pa).abs());
        self.max_p_rod_diff_pa = self
            .max_p_rod_diff_pa
            .max((new.p_rod_pa - rec.p_rod_pa).abs());
    }
}

/// Result of a re-simulation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ResimReport {
    /// Ticks re-simulated.
    pub ticks: u64,
    /// Format version of the recording.
    pub format_version: u32,
    /// Whether the recorded configuration and faults were used unchanged.
    pub as_recorded: bool,
    /// Whether every recorded feedback field (but the publish time) matched bit for bit.
    pub identical: bool,
    /// The first difference anywhere (plant header or an actuator), if any.
    pub first_diff: Option<FirstDiff>,
    /// The first difference in the plant's feedback header.
    pub plant_first_diff: Option<FirstDiff>,
    /// Per actuator, in the plant's order.
    pub actuators: Vec<ActuatorVerdict>,
    /// Largest |position difference| over the actuators, m.
    pub max_position_diff_m: f64,
    /// Largest |head pressure difference|, Pa.
    pub max_p_head_diff_pa: f64,
    /// Largest |rod pressure difference|, Pa.
    pub max_p_rod_diff_pa: f64,
    /// Fault schedule changes applied from the recording.
    pub fault_changes: u64,
    /// Whether the file was cut short (re-simulated up to its last complete frame).
    pub truncated: bool,
    /// The model version the recording names (0: not recorded, format 1).
    pub recorded_model_version: u32,
    /// This build's model version.
    pub model_version: u32,
    /// When the two differ: both versions and the model changes between them
    /// ([`model_version_note`]), the likely explanation of a difference.
    pub model_note: Option<String>,
}

fn f64_diff(field: &'static str, a: f64, b: f64) -> Option<(&'static str, String, String)> {
    (a.to_bits() != b.to_bits()).then(|| (field, format!("{a:?}"), format!("{b:?}")))
}

fn u_diff(field: &'static str, a: u64, b: u64) -> Option<(&'static str, String, String)> {
    (a != b).then(|| (field, a.to_string(), b.to_string()))
}

/// The first field (in ABI-1 order) where two ABI-1 feedback samples differ, ignoring the
/// publish time.
pub fn feedback_diff(a: &Feedback, b: &Feedback) -> Option<(&'static str, String, String)> {
    u_diff("version", a.version as u64, b.version as u64).or_else(|| feedback_diff_v1_values(a, b))
}

/// [`feedback_diff`] without the version (a re-simulation's is ABI 3's).
fn feedback_diff_v1_values(a: &Feedback, b: &Feedback) -> Option<(&'static str, String, String)> {
    u_diff("status", a.status as u64, b.status as u64)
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

/// The first field (in ABI order) where two feedback headers differ, ignoring the publish time
/// (and the version when `ignore_version`: a format-1 recording's is 1).
pub fn header_diff(
    a: &FeedbackHeader,
    b: &FeedbackHeader,
    ignore_version: bool,
) -> Option<(&'static str, String, String)> {
    (if ignore_version {
        None
    } else {
        u_diff("version", a.version as u64, b.version as u64)
    })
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
    .or_else(|| u_diff("deadline_misses", a.deadline_misses, b.deadline_misses))
    .or_else(|| u_diff("count", a.count as u64, b.count as u64))
}

/// A feedback entry field's value as a comparison sees it: an integer, or a float compared by
/// its bits.
#[derive(Debug, Clone, Copy)]
enum Value {
    U(u64),
    F(f64),
}

/// One field of [`FeedbackEntry`] for the comparison: its name, the first recording format
/// that holds it (a format-2 file did not record ABI 3's fields, which read as zero) and how
/// to read it.
struct EntryField {
    name: &'static str,
    since_format: u32,
    get: fn(&FeedbackEntry) -> Value,
}

const fn field(
    name: &'static str,
    since_format: u32,
    get: fn(&FeedbackEntry) -> Value,
) -> EntryField {
    EntryField {
        name,
        since_format,
        get,
    }
}

/// Every field of [`FeedbackEntry`] a re-simulation compares, in ABI order (the one list: the
/// reserved words are not compared).
const ENTRY_FIELDS: &[EntryField] = &[
    field("status", 1, |e| Value::U(e.status as u64)),
    field("position_m", 1, |e| Value::F(e.position_m)),
    field("velocity_m_s", 1, |e| Value::F(e.velocity_m_s)),
    field("p_head_pa", 1, |e| Value::F(e.p_head_pa)),
    field("p_rod_pa", 1, |e| Value::F(e.p_rod_pa)),
    field("supply_pa", 1, |e| Value::F(e.supply_pa)),
    field("return_pa", 1, |e| Value::F(e.return_pa)),
    field("lagged_current_ma", 1, |e| Value::F(e.lagged_current_ma)),
    field("current_applied_ma", 1, |e| Value::F(e.current_applied_ma)),
    field("load_n", 1, |e| Value::F(e.load_n)),
    field("fault_mask", 1, |e| Value::U(e.fault_mask)),
    field("commands_rejected", 1, |e| Value::U(e.commands_rejected)),
    field("valve_opening_1", 3, |e| Value::F(e.valve_opening_1)),
    field("valve_opening_2", 3, |e| Value::F(e.valve_opening_2)),
    field("rod_position_m", 3, |e| Value::F(e.rod_position_m)),
];

/// The first field (in ABI order) where two feedback entries of one actuator differ, of the
/// fields a recording of `format` holds.
pub fn entry_diff(
    a: &FeedbackEntry,
    b: &FeedbackEntry,
    format: u32,
) -> Option<(&'static str, String, String)> {
    ENTRY_FIELDS
        .iter()
        .filter(|f| f.since_format <= format)
        .find_map(|f| match ((f.get)(a), (f.get)(b)) {
            (Value::U(x), Value::U(y)) => u_diff(f.name, x, y),
            (Value::F(x), Value::F(y)) => f64_diff(f.name, x, y),
            _ => None,
        })
}

/// What a re-simulation should say about the model versions: `None` when the recording names
/// this build's model version; otherwise a sentence naming both versions and the changes
/// between them ([`crate::model::version::MODEL_CHANGES`]) as the likely explanation of a
/// difference. A format-1 recording (version 0) names no version: the changes made on or
/// after the day it was recorded are the candidates.
pub fn model_version_note(recorded: u32, start_unix_s: f64) -> Option<String> {
    use crate::model::version::{changes_between, MODEL_CHANGES, MODEL_VERSION};
    if recorded == MODEL_VERSION {
        return None;
    }
    let list = |it: &mut dyn Iterator<Item = &crate::model::version::ModelChange>| {
        let v: Vec<String> = it
            .map(|c| format!("v{} ({}): {}", c.version, c.date, c.what))
            .collect();
        if v.is_empty() {
            "none known".to_string()
        } else {
            v.join("; ")
        }
    };
    Some(if recorded == 0 {
        let day = unix_day(start_unix_s);
        let mut since = MODEL_CHANGES.iter().filter(|c| c.date >= day.as_str());
        format!(
            "the recording does not name its model version (format 1); it was made on {day} and this is model version {MODEL_VERSION}: the model changes made on or after that day are {}",
            list(&mut since)
        )
    } else if recorded > MODEL_VERSION {
        format!(
            "the recording was made by model version {recorded}, newer than this build's {MODEL_VERSION}: its changes are not known here"
        )
    } else {
        format!(
            "the recording was made by model version {recorded}, this is model version {MODEL_VERSION}; the model changes between them: {}",
            list(&mut changes_between(recorded, MODEL_VERSION))
        )
    })
}

/// The UTC date (`YYYY-MM-DD`) of a Unix time.
fn unix_day(unix_s: f64) -> String {
    let days = if unix_s.is_finite() && unix_s > 0.0 {
        (unix_s / 86_400.0).floor() as i64
    } else {
        0
    };
    // civil from days (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}-{m:02}-{d:02}")
}

/// The plant mode named in a recording header.
pub fn mode_of(name: &str) -> Result<PlantMode, ReplayError> {
    PlantMode::from_name(name).ok_or_else(|| {
        ReplayError::Unsupported(format!("unknown plant mode {name:?} in the recording"))
    })
}

/// The command sample a recorded tick received (`None` when nothing arrived): the recorded
/// header and every actuator's entry. An older format's command version (1 in format 1, 2 in
/// format 2: the ABI it was recorded on) becomes ABI 3's, any other version one that ABI 3
/// rejects too (0), so the same commands are applied or rejected.
pub fn command_of(f: &TickFrame, format_version: u32) -> Option<CommandFrame> {
    if f.plant.rx == RxKind::None {
        return None;
    }
    let mut c = CommandFrame {
        header: f.plant.command,
        ..CommandFrame::default()
    };
    let recorded_abi = match format_version {
        1 => Some(wire::v1::ABI_VERSION),
        2 => Some(wire::v2::ABI_VERSION),
        _ => None,
    };
    if let Some(v) = recorded_abi {
        c.header.version = if c.header.version == v {
            wire::ABI_VERSION
        } else {
            0
        };
    }
    if format_version == 1 {
        c.header.count = 1;
    }
    for (e, a) in c.entries.iter_mut().zip(&f.actuators) {
        *e = a.command;
    }
    Some(c)
}

/// Loads a fault schedule text of a recording (empty: none).
fn schedule_of(label: &str, toml: &str, tick_s: f64) -> Result<FaultSchedule, ReplayError> {
    Ok(if toml.trim().is_empty() {
        FaultSchedule::empty()
    } else {
        FaultSchedule::from_toml_str(label, toml, tick_s)?
    })
}

/// Feeds the recorded commands of every actuator into the plant tick by tick and compares the
/// feedback with the recorded one, per actuator (only where it was recorded) and for the plant's
/// header. `on_tick` receives every re-simulated tick (the recorded one with the new inputs,
/// rx and feedback).
pub fn resimulate(
    rec: &mut Recording,
    opts: &ResimOptions,
    on_tick: &mut dyn FnMut(&TickFrame),
) -> Result<ResimReport, ReplayError> {
    resimulate_each(rec, opts, &mut |t| on_tick(t.frame))
}

/// One re-simulated tick as [`resimulate_each`] hands it over.
#[derive(Debug, Clone, Copy)]
pub struct ResimTick<'a> {
    /// The recorded tick with the new inputs, rx and feedback.
    pub frame: &'a TickFrame,
    /// The shadow comparison of this tick (when any actuator runs in shadow mode).
    pub shadow: Option<&'a ShadowFrame>,
    /// The recorded fault schedule changes applied just before this tick, `(at_tick,
    /// schedule TOML)` (none with a what-if schedule, which replaces them).
    pub fault_changes: &'a [(u64, String)],
}

/// [`resimulate`], with the shadow comparison and the fault changes of every tick.
pub fn resimulate_each(
    rec: &mut Recording,
    opts: &ResimOptions,
    on_tick: &mut dyn FnMut(ResimTick<'_>),
) -> Result<ResimReport, ReplayError> {
    let h = rec.header().clone();
    let format = rec.format_version();
    let (mut engine, tick_s) = replay_engine(&h, opts)?;
    let names: Vec<String> = engine.actuator_names().to_vec();
    let tick_ns = engine.tick_ns();
    let mut report = ResimReport::before_the_first_tick(&h, format, opts);
    let start = monotonic_ns();
    let mut f = TickFrame::default();
    let mut out_frame = TickFrame::default();
    let mut applied_changes = Vec::new();
    while let Some(res) = rec.next_tick_into(&mut f) {
        res?;
        let k = f.plant.feedback.tick;
        check_next_tick(k, engine.ticks())?;
        applied_changes.clear();
        for (at, toml) in rec.take_fault_changes() {
            report.fault_changes += 1;
            if opts.faults.is_none() {
                // else a what-if schedule replaces the recorded ones
                swap_in_fault_change(&mut engine, &names, tick_s, at, &toml)?;
                applied_changes.push((at, toml));
            }
        }
        if opts.realtime {
            sleep_until_ns(start + (k + 1) * tick_ns);
        }
        let (out, fb) = tick_as_recorded(&mut engine, &f, format);
        compare(&mut report, k, format, &f, &fb, out.feedback.active());
        report.ticks += 1;
        fill_resimulated_frame(&mut out_frame, &f, out, fb);
        on_tick(ResimTick {
            frame: &out_frame,
            shadow: out.shadow.as_ref(),
            fault_changes: &applied_changes,
        });
    }
    report.finish(rec.status().truncated);
    Ok(report)
}

/// The engine a recording is re-simulated on, and its tick (s): the recorded configuration
/// with `opts`' overrides, the recorded plant mode, the recorded fault schedule or `opts`'
/// what-if one. `Err` when the configuration does not give the recorded actuators.
fn replay_engine(h: &RecordingHeader, opts: &ResimOptions) -> Result<(Engine, f64), ReplayError> {
    let cfg = HilConfig::from_text("<recorded configuration>", &h.config_toml, &opts.sets)?;
    let mode = mode_of(&h.plant_mode)?;
    let tick_s = cfg.tick_s();
    let recorded_faults = schedule_of("<recorded fault schedule>", &h.faults_toml, tick_s)?;
    let schedule = opts.faults.clone().unwrap_or(recorded_faults);
    let engine = Engine::with_faults(&cfg, mode, &schedule);
    check_same_actuators(h, engine.actuator_names())?;
    Ok((engine, tick_s))
}

/// `Err` unless the engine's actuators `names` are the recording's, in its order.
fn check_same_actuators(h: &RecordingHeader, names: &[String]) -> Result<(), ReplayError> {
    let recorded_names: Vec<&str> = h.actuators.iter().map(|a| a.name.as_str()).collect();
    if names
        .iter()
        .map(String::as_str)
        .ne(recorded_names.iter().copied())
    {
        return Err(ReplayError::Unsupported(format!(
            "the recording names the actuators [{}], its configuration gives [{}]: re-simulation needs the same plant",
            recorded_names.join(", "),
            names.join(", ")
        )));
    }
    Ok(())
}

/// `Err` unless the recorded tick `k` is the one the engine runs next (`next`): a recording
/// re-simulates only with every tick once, in order.
fn check_next_tick(k: u64, next: u64) -> Result<(), ReplayError> {
    if k < next {
        return Err(ReplayError::Unsupported(format!(
            "the recording goes back from tick {} to tick {k} ({}); re-simulation needs every tick once, in order",
            next.saturating_sub(1),
            if k + 1 == next { "a duplicated frame" } else { "ticks out of order" }
        )));
    }
    if k != next {
        return Err(ReplayError::Unsupported(format!(
            "the recording skips from tick {next} to tick {k} (frames dropped while recording); re-simulation needs every tick"
        )));
    }
    Ok(())
}

/// Swaps the recorded fault schedule change `toml` (made at tick `at`) into the engine.
fn swap_in_fault_change(
    engine: &mut Engine,
    names: &[String],
    tick_s: f64,
    at: u64,
    toml: &str,
) -> Result<(), ReplayError> {
    let sched = schedule_of(&format!("<fault change at tick {at}>"), toml, tick_s)?;
    let mut next = FaultInjectors::new(&sched, names, tick_s);
    engine.swap_faults(&mut next);
    Ok(())
}

/// Runs the engine's next tick on the recorded tick `f`'s command, deadline misses and
/// overrun; its outcome and its feedback header with the recorded publish time (which is
/// not compared).
fn tick_as_recorded<'e>(
    engine: &'e mut Engine,
    f: &TickFrame,
    format: u32,
) -> (&'e TickOutcome, FeedbackHeader) {
    let cmd = command_of(f, format);
    engine.deadline_misses = f.plant.feedback.deadline_misses;
    let overrun = f.plant.feedback.status & wire::FB_OVERRUN != 0;
    let out = engine.tick(cmd.as_ref(), overrun);
    let mut fb: FeedbackHeader = out.feedback.header;
    fb.publish_time_ns = f.plant.feedback.publish_time_ns;
    (out, fb)
}

/// Fills `frame` with the recorded tick `f` as re-simulated: the new rx, feedback header
/// `fb`, applied inputs and feedback entries of `out`, the recorded commands.
fn fill_resimulated_frame(
    frame: &mut TickFrame,
    f: &TickFrame,
    out: &TickOutcome,
    fb: FeedbackHeader,
) {
    frame.plant = f.plant;
    frame.plant.rx = out.received.rx_kind();
    frame.plant.feedback = fb;
    frame.plant.fault_swap = false;
    frame.actuators.clear();
    for (i, a) in out.actuators.iter().enumerate() {
        frame.actuators.push(ActuatorTick {
            rx: a.received.rx_kind(),
            command: f.actuators.get(i).map(|x| x.command).unwrap_or_default(),
            applied: (&a.inputs).into(),
            feedback: out.feedback.entries[i],
        });
    }
}

impl ResimReport {
    /// The report of `h`'s recording (of format `format`) before its first tick: nothing
    /// compared, nothing different yet.
    fn before_the_first_tick(h: &RecordingHeader, format: u32, opts: &ResimOptions) -> Self {
        ResimReport {
            ticks: 0,
            format_version: format,
            as_recorded: opts.sets.is_empty() && opts.faults.is_none(),
            identical: true,
            first_diff: None,
            plant_first_diff: None,
            actuators: h
                .actuators
                .iter()
                .enumerate()
                .map(|(index, a)| ActuatorVerdict {
                    index,
                    name: a.name.clone(),
                    feedback_recorded: a.feedback_recorded,
                    first_diff: None,
                    max_position_diff_m: 0.0,
                    max_p_head_diff_pa: 0.0,
                    max_p_rod_diff_pa: 0.0,
                })
                .collect(),
            max_position_diff_m: 0.0,
            max_p_head_diff_pa: 0.0,
            max_p_rod_diff_pa: 0.0,
            fault_changes: 0,
            truncated: false,
            recorded_model_version: h.model_version,
            model_version: crate::model::version::MODEL_VERSION,
            model_note: model_version_note(h.model_version, h.start_unix_s),
        }
    }

    /// After the last tick: the plant's largest differences (over its actuators') and whether
    /// the file was `truncated`.
    fn finish(&mut self, truncated: bool) {
        for a in &self.actuators {
            self.max_position_diff_m = self.max_position_diff_m.max(a.max_position_diff_m);
            self.max_p_head_diff_pa = self.max_p_head_diff_pa.max(a.max_p_head_diff_pa);
            self.max_p_rod_diff_pa = self.max_p_rod_diff_pa.max(a.max_p_rod_diff_pa);
        }
        self.truncated = truncated;
    }
}

/// Compares one re-simulated tick with the recorded one: a format-1 recording in its ABI-1
/// view (one feedback, one status word), a format-2 or 3 recording header by header and entry
/// by entry (the entries whose feedback is recorded, the fields the format holds).
fn compare(
    report: &mut ResimReport,
    tick: u64,
    format: u32,
    rec: &TickFrame,
    new_header: &FeedbackHeader,
    new_entries: &[FeedbackEntry],
) {
    let first = |who: Option<&str>, (field, a, b): (&'static str, String, String)| FirstDiff {
        tick,
        actuator: who.map(str::to_string),
        field,
        recorded: a,
        resimulated: b,
    };
    let mut diffs: Vec<(Option<usize>, FirstDiff)> = Vec::new();
    if format == 1 {
        if let (Some(r), Some(n)) = (rec.actuators.first(), new_entries.first()) {
            let a = v1::feedback_v1(&rec.plant.feedback, &r.feedback);
            let b = v1::feedback_v1(new_header, n);
            if let Some(d) = feedback_diff_v1_values(&a, &b) {
                diffs.push((Some(0), first(Some(&report.actuators[0].name), d)));
            }
            report.actuators[0].add(&r.feedback, n);
        }
    } else {
        if report.plant_first_diff.is_none() {
            // a format-2 recording's header says version 2, its re-simulation's 3: the same
            let mut recorded = rec.plant.feedback;
            if format == 2 && recorded.version == wire::v2::ABI_VERSION {
                recorded.version = wire::ABI_VERSION;
            }
            if let Some(d) = header_diff(&recorded, new_header, false) {
                diffs.push((None, first(None, d)));
            }
        }
        for (i, (r, n)) in rec.actuators.iter().zip(new_entries).enumerate() {
            let v = &mut report.actuators[i];
            if !v.feedback_recorded {
                continue;
            }
            v.add(&r.feedback, n);
            if v.first_diff.is_none() {
                if let Some(d) = entry_diff(&r.feedback, n, format) {
                    let name = v.name.clone();
                    diffs.push((Some(i), first(Some(&name), d)));
                }
            }
        }
    }
    for (who, d) in diffs {
        report.identical = false;
        if report.first_diff.is_none() {
            report.first_diff = Some(d.clone());
        }
        match who {
            None => report.plant_first_diff = Some(d),
            Some(i) => {
                report.actuators[i].first_diff.get_or_insert(d);
            }
        }
    }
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
    /// Only these actuators' entries (by name); the others are published as zero entries.
    /// `None`: every actuator, which needs every actuator's feedback in the recording.
    pub actuators: Option<Vec<String>>,
}

/// Result of a playback.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PlaybackReport {
    /// Samples published.
    pub published: u64,
    /// The actuators whose entries were published, in the plant's order.
    pub actuators: Vec<String>,
    /// Wall time, s.
    pub wall_s: f64,
    /// Whether the file was cut short.
    pub truncated: bool,
}

/// Which actuators a playback publishes (a mask by index): every one, or the named ones;
/// each must have its feedback recorded.
pub fn playback_selection(
    h: &crate::record::RecordingHeader,
    names: Option<&[String]>,
) -> Result<Vec<bool>, ReplayError> {
    let all: Vec<&str> = h.actuators.iter().map(|a| a.name.as_str()).collect();
    let mut on = vec![names.is_none(); h.actuators.len()];
    if let Some(names) = names {
        for n in names {
            let i = h.actuator_index(n).ok_or_else(|| {
                ReplayError::Unsupported(format!(
                    "--actuator {n:?}: the recording has no such actuator ({})",
                    all.join(", ")
                ))
            })?;
            on[i] = true;
        }
    }
    let missing: Vec<&str> = h
        .actuators
        .iter()
        .zip(&on)
        .filter(|(a, on)| **on && !a.feedback_recorded)
        .map(|(a, _)| a.name.as_str())
        .collect();
    if !missing.is_empty() {
        let recorded: Vec<&str> = h
            .actuators
            .iter()
            .filter(|a| a.feedback_recorded)
            .map(|a| a.name.as_str())
            .collect();
        return Err(ReplayError::Unsupported(format!(
            "playback publishes recorded feedback, and the feedback of {} is not in the recording: choose actuators with --actuator (recorded: {})",
            missing.join(", "),
            if recorded.is_empty() { "none".to_string() } else { recorded.join(",") }
        )));
    }
    Ok(on)
}

/// Publishes the recorded feedback on the recorded (or overridden) services, as the live plant
/// did: every published frame, in order, with a fresh publish time, the plant's description
/// published first (so clients resolve the actuators' names as on the live plant). Entries of
/// actuators not chosen are zero.
pub fn playback(
    rec: &mut Recording,
    opts: &PlaybackOptions,
) -> Result<PlaybackReport, ReplayError> {
    let h = rec.header().clone();
    let selected = playback_selection(&h, opts.actuators.as_deref())?;
    let cfg = HilConfig::from_text("<recorded configuration>", &h.config_toml, &opts.sets)?;
    let mut io = crate::ipc::iox::IoxPlant::create(&cfg, false)?;
    // clients resolve actuators from the description, as they do on a live plant
    let mode = mode_of(&h.plant_mode).unwrap_or(PlantMode::Simplified);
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
    let mut f = TickFrame::default();
    let mut frame = FeedbackFrame::default();
    while let Some(res) = rec.next_tick_into(&mut f) {
        res?;
        if !f.plant.published {
            continue;
        }
        match opts.pace {
            Pace::Speed(s) => {
                sleep_until_ns(start + ((n + 1) as f64 * tick_ns as f64 / s.max(1e-6)) as u64)
            }
            Pace::Unpaced | Pace::Lockstep(_) => {}
        }
        frame.header = f.plant.feedback;
        // a format-1 recording's feedback goes out as ABI 2 (its entry status without the
        // plant's bits, as a live plant publishes it)
        frame.header.version = wire::ABI_VERSION;
        frame.header.count = f.actuators.len() as u32;
        for (i, (a, on)) in f.actuators.iter().zip(&selected).enumerate() {
            frame.entries[i] = if *on {
                let mut e = a.feedback;
                if rec.format_version() == 1 {
                    e.status &= !(wire::FB_OVERRUN | wire::FB_PLAYBACK);
                }
                e
            } else {
                FeedbackEntry::default()
            };
        }
        if opts.mark {
            frame.header.status |= wire::FB_PLAYBACK;
        }
        frame.header.publish_time_ns = monotonic_ns();
        status.serve_late_subscribers();
        io.publish(&frame)?;
        n += 1;
        if let (Pace::Lockstep(timeout), Some(a)) = (opts.pace, acks.as_ref()) {
            let t = frame.header.tick;
            if !a.wait_for(t, timeout)? {
                return Err(ReplayError::Unsupported(format!(
                    "lockstep: no acknowledgement of tick {t} within {:.1} s on {}/ack",
                    timeout.as_secs_f64(),
                    cfg.server.ipc.service_prefix
                )));
            }
        }
    }
    Ok(PlaybackReport {
        published: n,
        actuators: h
            .actuators
            .iter()
            .zip(&selected)
            .filter(|(_, on)| **on)
            .map(|(a, _)| a.name.clone())
            .collect(),
        wall_s: (monotonic_ns() - start) as f64 * 1e-9,
        truncated: rec.status().truncated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one field list covers ABI 3's fields for a format-3 recording, and leaves them out
    /// for the older formats (which read them as zero); every listed field is compared.
    #[test]
    fn entry_diff_covers_the_fields_the_format_holds() {
        let a = FeedbackEntry {
            position_m: 0.01,
            rod_position_m: 0.01,
            ..FeedbackEntry::default()
        };
        for (field, f) in [
            (
                "valve_opening_1",
                (|e| e.valve_opening_1 = 0.5) as fn(&mut FeedbackEntry),
            ),
            ("valve_opening_2", |e| e.valve_opening_2 = -0.5),
            ("rod_position_m", |e| e.rod_position_m = 0.02),
        ] {
            let mut b = a;
            f(&mut b);
            assert_eq!(entry_diff(&a, &b, 3).map(|d| d.0), Some(field));
            assert_eq!(entry_diff(&a, &b, 2), None, "not in format 2");
        }
        let mut b = a;
        b.commands_rejected = 1;
        assert_eq!(
            entry_diff(&a, &b, 2).map(|d| d.0),
            Some("commands_rejected")
        );
        assert_eq!(entry_diff(&a, &a, 3), None);
        // the list names every field of the entry but the reserved words, once
        let names: Vec<&str> = ENTRY_FIELDS.iter().map(|f| f.name).collect();
        let table = crate::wire::layout::layouts();
        let entry = table.iter().find(|p| p.name == "FeedbackEntry").unwrap();
        let abi: Vec<&str> = entry
            .fields
            .iter()
            .map(|f| f.name)
            .filter(|n| !n.starts_with("reserved"))
            .collect();
        assert_eq!(names, abi);
    }

    /// A format-2 command of ABI 2 (version 2) is applied again on re-simulation; a
    /// format-3 one of version 2 (an ABI 2 client) stays rejected.
    #[test]
    fn recorded_command_versions_map_to_abi_3() {
        let mut f = TickFrame::default();
        f.plant.rx = RxKind::Applied;
        f.plant.command.count = 1;
        f.actuators.push(ActuatorTick::default());
        for (format, recorded, replayed) in [
            (1, 1, wire::ABI_VERSION),
            (1, 2, 0),
            (2, 2, wire::ABI_VERSION),
            (2, 3, 0),
            (3, 3, 3),
            (3, 2, 2),
        ] {
            f.plant.command.version = recorded;
            let c = command_of(&f, format).expect("a command");
            assert_eq!(
                c.header.version, replayed,
                "format {format} version {recorded}"
            );
        }
    }

    #[test]
    fn dates_and_model_notes() {
        assert_eq!(unix_day(0.0), "1970-01-01");
        assert_eq!(unix_day(1_797_486_845.4), "2026-12-17");
        assert_eq!(unix_day(951_782_400.0), "2000-02-29");
        let v = crate::model::version::MODEL_VERSION;
        assert_eq!(model_version_note(v, 0.0), None);
        let n = model_version_note(2, 0.0).unwrap();
        assert!(
            n.contains("model version 2") && n.contains("ambient pressure on the rod"),
            "{n}"
        );
        assert!(
            !n.contains("v2 (2026-12-12)"),
            "only the changes after version 2: {n}"
        );
        // a day after the last change (v5, 2026-12-18): none since
        let n = model_version_note(0, 1_797_659_645.4).unwrap();
        assert!(
            n.contains("made on 2026-12-19") && n.ends_with("none known"),
            "{n}"
        );
        // the day of the last change: that change may be in it or not, so it is named
        let n = model_version_note(0, 1_797_573_245.4).unwrap();
        assert!(
            n.contains("made on 2026-12-18") && n.contains(&format!("v{v} (2026-12-18)")),
            "{n}"
        );
        let n = model_version_note(0, 1_797_000_000.0).unwrap(); // 2026-12-11
        assert!(
            n.contains("v1 (2026-12-12)") && n.contains("v3 (2026-12-15)"),
            "{n}"
        );
        assert!(model_version_note(v + 1, 0.0).unwrap().contains("newer"));
    }
}
