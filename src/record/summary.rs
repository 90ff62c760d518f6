//! `inspect`: the summary of a recording (the plant and every actuator), as text or JSON, and
//! the CSV export (one row per tick and actuator, with the `csv` crate; columns from one list,
//! [`CSV_COLUMNS`]).

use std::fmt::Write as _;
use std::io::Write;

use super::format::{RecordedActuator, RecordingHeader, TickFrame, Trailer};
use super::reader::{CorruptFrame, ReadStatus, Recording};
use super::RecordError;
use crate::telemetry::tick::{ActuatorTick, MissCause, PlantTick, RxKind};
use crate::wire::FB_STALE_COMMAND;

/// One fault schedule change recorded while running (a `FaultChange` frame).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct FaultChangeInfo {
    /// First tick the new schedule applies to.
    pub at_tick: u64,
    /// Whether every fault was cleared (an empty schedule).
    pub cleared: bool,
    /// Number of events in the new schedule.
    pub events: u64,
    /// The events: `kind from tick N` (`until tick M` when it ends).
    pub what: Vec<String>,
    /// FNV-1a 64 of the schedule text, `0x` + 16 hex digits.
    pub faults_hash: String,
    /// Why the recorded text does not load as a schedule, if it does not.
    pub error: Option<String>,
}

/// The first tick frame out of order (a tick repeated or lower than the one before it).
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize)]
pub struct OutOfOrder {
    /// Tick frame number (0-based, tick frames only).
    pub frame: u64,
    /// Its tick.
    pub tick: u64,
    /// The tick of the frame before it.
    pub after_tick: u64,
}

/// One actuator of a recording: what the header says of it and what its frames hold.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ActuatorSummary {
    /// Index in the plant (the entry index of every frame).
    pub index: usize,
    /// Name, kinds, mode and whether its feedback is recorded, from the header.
    #[serde(flatten)]
    pub described: RecordedActuator,
    /// Ticks whose command entry for this actuator was applied.
    pub commands_applied: u64,
    /// Ticks whose command entry for this actuator was rejected.
    pub commands_rejected: u64,
    /// Ticks whose feedback has `FB_STALE_COMMAND` (watchdog; feedback recorded only).
    pub watchdog_stale_ticks: u64,
    /// Union of every `fault_mask` of this actuator (feedback recorded only).
    pub fault_mask_union: u64,
    /// The bits of `fault_mask_union`.
    pub fault_bits: Vec<u32>,
    /// Their fault kind names.
    pub fault_names: Vec<String>,
    /// Ticks with any fault active on this actuator.
    pub fault_ticks: u64,
    /// Smallest and largest position, m (feedback recorded only; `None` before any frame).
    pub position_range_m: Option<(f64, f64)>,
}

/// What a recording holds (the `inspect` report). Serializes to JSON.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct RecordingSummary {
    /// Format version of the file.
    pub format_version: u32,
    /// ehas-hil version that wrote it.
    pub ehas_hil_version: String,
    /// Model version that made it (0: not recorded, format 1).
    pub model_version: u32,
    /// Every actuator, in the plant's order.
    pub actuators: Vec<ActuatorSummary>,
    /// Plant mode.
    pub plant_mode: String,
    /// Tick period, ns.
    pub tick_ns: u64,
    /// Wall-clock start, Unix seconds.
    pub start_unix_s: f64,
    /// Notes from the header.
    pub notes: String,
    /// FNV-1a 64 of the configuration TOML as stored, `0x` + 16 hex digits.
    pub config_hash: String,
    /// Whether the stored hash matches the embedded configuration text.
    pub config_hash_ok: bool,
    /// Bytes of the embedded configuration text.
    pub config_bytes: u64,
    /// FNV-1a 64 of the fault schedule TOML as stored.
    pub faults_hash: String,
    /// Whether the stored hash matches the embedded fault schedule text.
    pub faults_hash_ok: bool,
    /// Whether a fault schedule is embedded (non-empty text).
    pub has_fault_schedule: bool,
    /// Tick frames read.
    pub ticks: u64,
    /// First tick index (`feedback.tick`).
    pub first_tick: Option<u64>,
    /// Last tick index.
    pub last_tick: Option<u64>,
    /// Tick indices missing between consecutive frames (records lost before the file).
    pub tick_gaps: u64,
    /// Frames whose tick equals the one before it.
    pub ticks_duplicated: u64,
    /// Frames whose tick is lower than the one before it.
    pub ticks_backwards: u64,
    /// The first frame out of order, if any.
    pub first_out_of_order: Option<OutOfOrder>,
    /// The fault schedule changes, in file order.
    pub fault_changes: Vec<FaultChangeInfo>,
    /// Simulated duration covered, s: (last - first + 1) ticks.
    pub duration_s: f64,
    /// Wall time covered, s: first deadline to last end of tick.
    pub wall_s: f64,
    /// Frames whose feedback was published (catch-up steps are not).
    pub published: u64,
    /// Missed cycles caused by late wake-ups (the OS): sum of `missed_before`.
    pub missed_late_wakeup: u64,
    /// Missed cycles caused by compute overruns (ours).
    pub missed_compute_overrun: u64,
    /// Of those, the cycles whose overrunning tick spent longest in each phase:
    /// `[receive (iceoryx2), step (the model), publish (iceoryx2)]`.
    pub overrun_by_phase: [u64; 3],
    /// Largest wake-up lateness, us.
    pub max_wake_late_us: f64,
    /// Largest tick compute time (wake-up to end), us.
    pub max_compute_us: f64,
    /// Ticks with a new command sample, every entry applied.
    pub commands_applied: u64,
    /// Ticks with a rejected command sample or entry.
    pub commands_rejected: u64,
    /// Ticks whose plant status has `FB_STALE_COMMAND` (the watchdog of any actuator).
    pub watchdog_stale_ticks: u64,
    /// Union of every recorded actuator's `fault_mask`.
    pub fault_mask_union: u64,
    /// The bits of `fault_mask_union`.
    pub fault_bits: Vec<u32>,
    /// Their fault kind names (`faults::fault_kind_name`).
    pub fault_names: Vec<String>,
    /// Ticks with any fault active on a recorded actuator.
    pub fault_ticks: u64,
    /// The file ends inside a frame.
    pub truncated: bool,
    /// Bytes of the header and the good frames.
    pub bytes_read: u64,
    /// Bytes after the last good frame that were not used.
    pub bytes_ignored: u64,
    /// The damaged frame that stopped reading.
    pub corrupt: Option<CorruptFrame>,
    /// An I/O error that stopped reading.
    pub io_error: Option<String>,
    /// The trailer (present when the writer finished cleanly).
    pub trailer: Option<Trailer>,
    /// Records the real-time ring dropped, when the trailer says.
    pub frames_dropped_upstream: Option<u64>,
}

fn hex(h: u64) -> String {
    format!("{h:#018x}")
}

/// `text` with every control character escaped (`\n`, `\u{1b}`, ...): what a recording's
/// header holds is shown as text, never as terminal control sequences.
pub fn printable(text: &str) -> String {
    let mut o = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            o.extend(c.escape_default());
        } else {
            o.push(c);
        }
    }
    o
}

/// Describes a recorded fault schedule change.
fn fault_change_info(at_tick: u64, toml: &str, tick_s: f64) -> FaultChangeInfo {
    let mut info = FaultChangeInfo {
        at_tick,
        faults_hash: hex(super::checksum::fnv1a64(toml.as_bytes())),
        ..FaultChangeInfo::default()
    };
    if toml.trim().is_empty() {
        info.cleared = true;
        return info;
    }
    match crate::faults::FaultSchedule::from_toml_str(
        &format!("<fault change at tick {at_tick}>"),
        toml,
        tick_s,
    ) {
        Ok(sched) => {
            info.cleared = sched.is_empty();
            info.events = sched.events().len() as u64;
            info.what = sched
                .events()
                .iter()
                .map(|e| match e.end_tick {
                    Some(end) => format!(
                        "{} from tick {} until tick {end}",
                        e.kind.name(),
                        e.start_tick
                    ),
                    None => format!("{} from tick {}", e.kind.name(), e.start_tick),
                })
                .collect();
        }
        Err(e) => info.error = Some(e.to_string()),
    }
    info
}

fn fault_bits(mask: u64) -> (Vec<u32>, Vec<String>) {
    (
        (0..64).filter(|b| mask >> b & 1 == 1).collect(),
        crate::faults::fault_mask_names(mask)
            .map(str::to_string)
            .collect(),
    )
}

impl ActuatorSummary {
    fn add(&mut self, a: &ActuatorTick) {
        match a.rx {
            RxKind::None => {}
            RxKind::Applied => self.commands_applied += 1,
            RxKind::Rejected => self.commands_rejected += 1,
        }
        if !self.described.feedback_recorded {
            return;
        }
        let f = &a.feedback;
        self.watchdog_stale_ticks += (f.status & FB_STALE_COMMAND != 0) as u64;
        self.fault_mask_union |= f.fault_mask;
        self.fault_ticks += (f.fault_mask != 0) as u64;
        let (lo, hi) = self
            .position_range_m
            .unwrap_or((f.position_m, f.position_m));
        self.position_range_m = Some((lo.min(f.position_m), hi.max(f.position_m)));
    }
}

impl Recording {
    /// Reads the remaining frames and summarizes the recording. A damaged or cut file gives a
    /// summary of its good part, with the reason in `corrupt`, `truncated` or `io_error`.
    pub fn summary(&mut self) -> RecordingSummary {
        let mut s = RecordingSummary::of_header(self.format_version(), self.header());
        let tick_s = s.tick_ns as f64 * 1e-9;
        let mut scan = TickScan::default();
        let mut f = TickFrame::default();
        while let Some(res) = self.next_tick_into(&mut f) {
            self.add_fault_changes(&mut s, tick_s);
            match res {
                Ok(()) => {}
                Err(RecordError::CorruptFrame { .. }) => break,
                Err(e) => {
                    s.io_error = Some(e.to_string());
                    break;
                }
            }
            s.add_tick(&f, &mut scan);
        }
        // changes after the last tick frame (its record was lost, or the file ends there)
        self.add_fault_changes(&mut s, tick_s);
        s.finish(&scan);
        s.add_read_status(self.status());
        s
    }

    /// Moves the fault schedule changes read since the last call into `s`.
    fn add_fault_changes(&mut self, s: &mut RecordingSummary, tick_s: f64) {
        for (at, toml) in self.take_fault_changes() {
            s.fault_changes.push(fault_change_info(at, &toml, tick_s));
        }
    }
}

/// What [`Recording::summary`] carries from one tick frame to the next besides the summary.
#[derive(Default)]
struct TickScan {
    /// The first frame's tick deadline, ns (the start of the wall time covered).
    first_deadline_ns: Option<u64>,
    /// The last frame's end of tick, ns.
    last_end_ns: u64,
    /// The previous frame's receive, step and publish times, ns: a compute overrun reported
    /// by a frame is counted against the longest phase of the frame before it.
    prev_phases_ns: [u32; 3],
}

impl RecordingSummary {
    /// The summary of a recording's header, before any frame is read.
    fn of_header(format_version: u32, h: &RecordingHeader) -> Self {
        RecordingSummary {
            format_version,
            ehas_hil_version: h.ehas_hil_version.clone(),
            model_version: h.model_version,
            actuators: h
                .actuators
                .iter()
                .enumerate()
                .map(|(index, a)| ActuatorSummary {
                    index,
                    described: a.clone(),
                    ..ActuatorSummary::default()
                })
                .collect(),
            plant_mode: h.plant_mode.clone(),
            tick_ns: h.tick_ns,
            start_unix_s: h.start_unix_s,
            notes: h.notes.clone(),
            config_hash: hex(h.config_hash),
            config_hash_ok: h.config_hash_ok(),
            config_bytes: h.config_toml.len() as u64,
            faults_hash: hex(h.faults_hash),
            faults_hash_ok: h.faults_hash_ok(),
            has_fault_schedule: !h.faults_toml.is_empty(),
            ..RecordingSummary::default()
        }
    }

    /// Counts one tick frame: its order, its timing, its commands, watchdog and faults.
    fn add_tick(&mut self, f: &TickFrame, scan: &mut TickScan) {
        let r = &f.plant;
        self.add_tick_order(r, scan);
        self.ticks += 1;
        self.published += r.published as u64;
        self.add_timing(r, scan);
        match r.rx {
            RxKind::None => {}
            RxKind::Applied => self.commands_applied += 1,
            RxKind::Rejected => self.commands_rejected += 1,
        }
        self.watchdog_stale_ticks += (r.feedback.status & FB_STALE_COMMAND != 0) as u64;
        let mut mask = 0;
        for (a, sum) in f.actuators.iter().zip(self.actuators.iter_mut()) {
            sum.add(a);
            if sum.described.feedback_recorded {
                mask |= a.feedback.fault_mask;
            }
        }
        self.fault_mask_union |= mask;
        self.fault_ticks += (mask != 0) as u64;
    }

    /// The frame's tick against the one before it (gaps, repeats, steps back), before
    /// `ticks` counts the frame.
    fn add_tick_order(&mut self, r: &PlantTick, scan: &mut TickScan) {
        let tick = r.feedback.tick;
        if let Some(prev) = self.last_tick {
            if tick <= prev {
                if tick == prev {
                    self.ticks_duplicated += 1;
                } else {
                    self.ticks_backwards += 1;
                }
                self.first_out_of_order.get_or_insert(OutOfOrder {
                    frame: self.ticks,
                    tick,
                    after_tick: prev,
                });
            }
            self.tick_gaps += tick.saturating_sub(prev).saturating_sub(1);
        } else {
            self.first_tick = Some(tick);
            scan.first_deadline_ns = Some(r.deadline_ns);
        }
        self.last_tick = Some(tick);
        scan.last_end_ns = r.end_ns;
    }

    /// The frame's missed cycles by cause, its wake-up lateness and compute time.
    fn add_timing(&mut self, r: &PlantTick, scan: &mut TickScan) {
        match r.miss_cause {
            MissCause::None => {}
            MissCause::LateWakeup => self.missed_late_wakeup += r.missed_before as u64,
            MissCause::ComputeOverrun => {
                self.missed_compute_overrun += r.missed_before as u64;
                // the previous frame is the tick that overran
                let prev = scan.prev_phases_ns;
                let longest = (0..3).max_by_key(|&i| prev[i]).unwrap_or(1);
                self.overrun_by_phase[longest] += r.missed_before as u64;
            }
        }
        scan.prev_phases_ns = [r.receive_ns, r.step_ns, r.publish_ns];
        self.max_wake_late_us = self.max_wake_late_us.max(wake_late_us(r));
        self.max_compute_us = self
            .max_compute_us
            .max(r.end_ns.saturating_sub(r.wake_ns) as f64 / 1e3);
    }

    /// After the last frame: the durations covered and the fault bits with their names.
    fn finish(&mut self, scan: &TickScan) {
        if let (Some(a), Some(b)) = (self.first_tick, self.last_tick) {
            self.duration_s = (b.saturating_sub(a) + 1) as f64 * self.tick_ns as f64 / 1e9;
        }
        if let Some(d) = scan.first_deadline_ns {
            self.wall_s = scan.last_end_ns.saturating_sub(d) as f64 / 1e9;
        }
        (self.fault_bits, self.fault_names) = fault_bits(self.fault_mask_union);
        for a in &mut self.actuators {
            (a.fault_bits, a.fault_names) = fault_bits(a.fault_mask_union);
        }
    }

    /// How reading ended: cut, damaged, the bytes used and ignored, the trailer.
    fn add_read_status(&mut self, st: &ReadStatus) {
        self.truncated = st.truncated;
        self.bytes_read = st.bytes_read;
        self.bytes_ignored = st.bytes_ignored;
        self.corrupt = st.corrupt.clone();
        self.trailer = st.trailer;
        self.frames_dropped_upstream = st.trailer.map(|t| t.dropped_upstream);
    }
}

fn wake_late_us(r: &PlantTick) -> f64 {
    (r.wake_ns as i128 - r.deadline_ns as i128) as f64 / 1e3
}

fn bits_text(bits: &[u32], names: &[String]) -> String {
    bits.iter()
        .zip(names)
        .map(|(b, n)| format!("{b} {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One actuator's line of the summary.
fn actuator_text(o: &mut String, a: &ActuatorSummary) {
    let d = &a.described;
    let _ = writeln!(
        o,
        "actuator {} {}: {} valve, {} hydraulics, {} mechanics, mode {}; feedback {}",
        a.index,
        printable(&d.name),
        printable(&d.valve_kind_name()),
        printable(&d.hydraulics_kind_name()),
        printable(&d.mechanics_kind_name()),
        printable(&d.mode_name()),
        if d.feedback_recorded {
            "recorded"
        } else {
            "not recorded"
        }
    );
    let _ = writeln!(
        o,
        "  commands     {} applied, {} rejected{}",
        a.commands_applied,
        a.commands_rejected,
        if d.feedback_recorded {
            format!("; watchdog stale in {} ticks", a.watchdog_stale_ticks)
        } else {
            String::new()
        }
    );
    if d.feedback_recorded {
        let _ = writeln!(
            o,
            "  faults       mask union {:#x} [{}], active in {} ticks",
            a.fault_mask_union,
            bits_text(&a.fault_bits, &a.fault_names),
            a.fault_ticks
        );
        if let Some((lo, hi)) = a.position_range_m {
            let _ = writeln!(o, "  position     {:.3} to {:.3} mm", lo * 1e3, hi * 1e3);
        }
    }
}

/// The summary for people (the `inspect` output), every actuator listed.
pub fn summary_text(s: &RecordingSummary) -> String {
    summary_text_for(s, None)
}

/// The summary for people; with `only`, of the plant and that actuator (`inspect --actuator`).
pub fn summary_text_for(s: &RecordingSummary, only: Option<usize>) -> String {
    let mut o = String::new();
    identity_text(&mut o, s);
    run_text(&mut o, s);
    faults_text(&mut o, s);
    for a in &s.actuators {
        if only.is_none_or(|i| i == a.index) {
            actuator_text(&mut o, a);
        }
    }
    file_text(&mut o, s);
    o
}

/// The summary's lines on what the file is: format, writer, model version, plant mode, tick,
/// actuators, start, configuration and fault schedule hashes, notes.
fn identity_text(o: &mut String, s: &RecordingSummary) {
    let ok = |b: bool| if b { "ok" } else { "MISMATCH" };
    let model = match s.model_version {
        0 => "model version not recorded".to_string(),
        v => format!("model version {v}"),
    };
    let _ = writeln!(
        o,
        "recording format v{}, written by ehas-hil {}, {model}, plant mode {}, tick {} ns",
        s.format_version,
        printable(&s.ehas_hil_version),
        printable(&s.plant_mode),
        s.tick_ns
    );
    let recorded = s
        .actuators
        .iter()
        .filter(|a| a.described.feedback_recorded)
        .count();
    let _ = writeln!(
        o,
        "actuators      {} ({} with feedback recorded): {}",
        s.actuators.len(),
        recorded,
        s.actuators
            .iter()
            .map(|a| printable(&a.described.name))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(o, "started        {:.3} (unix s)", s.start_unix_s);
    let _ = writeln!(
        o,
        "config         hash {} ({}, {} bytes of TOML)",
        s.config_hash,
        ok(s.config_hash_ok),
        s.config_bytes
    );
    if s.has_fault_schedule {
        let _ = writeln!(
            o,
            "fault schedule hash {} ({})",
            s.faults_hash,
            ok(s.faults_hash_ok)
        );
    } else {
        let _ = writeln!(o, "fault schedule none");
    }
    if !s.notes.is_empty() {
        let _ = writeln!(o, "notes          {}", printable(&s.notes));
    }
}

/// The summary's lines on how the run went: duration, tick order, missed cycles, commands.
fn run_text(o: &mut String, s: &RecordingSummary) {
    let ticks = match (s.first_tick, s.last_tick) {
        (Some(a), Some(b)) => format!("{} ticks ({a}..={b})", s.ticks),
        _ => "0 ticks".to_string(),
    };
    let _ = writeln!(
        o,
        "duration       {:.3} s simulated, {:.3} s wall, {ticks}, {} published, {} missing",
        s.duration_s, s.wall_s, s.published, s.tick_gaps
    );
    match &s.first_out_of_order {
        None => {
            let _ = writeln!(o, "tick order     increasing");
        }
        Some(f) => {
            let _ = writeln!(
                o,
                "tick order     OUT OF ORDER: {} duplicated, {} backwards (first: frame {} has tick {} after tick {})",
                s.ticks_duplicated, s.ticks_backwards, f.frame, f.tick, f.after_tick
            );
        }
    }
    let _ = writeln!(
        o,
        "missed cycles  {} late wake-up (OS), {} compute overrun (ours: {} in receive, {} in the model step, {} in publish); max lateness {:.1} us, max compute {:.1} us",
        s.missed_late_wakeup,
        s.missed_compute_overrun,
        s.overrun_by_phase[0],
        s.overrun_by_phase[1],
        s.overrun_by_phase[2],
        s.max_wake_late_us,
        s.max_compute_us
    );
    let _ = writeln!(
        o,
        "commands       {} applied, {} rejected; watchdog stale in {} ticks",
        s.commands_applied, s.commands_rejected, s.watchdog_stale_ticks
    );
}

/// The summary's lines on the faults: the mask union, the ticks with a fault, every schedule
/// change.
fn faults_text(o: &mut String, s: &RecordingSummary) {
    let _ = writeln!(
        o,
        "faults         mask union {:#x} [{}], active in {} ticks",
        s.fault_mask_union,
        bits_text(&s.fault_bits, &s.fault_names),
        s.fault_ticks
    );
    if s.fault_changes.is_empty() {
        let _ = writeln!(o, "fault changes  none");
    }
    for c in &s.fault_changes {
        let what = if let Some(e) = &c.error {
            format!("unreadable schedule: {}", printable(e))
        } else if c.cleared {
            "every fault cleared".to_string()
        } else {
            format!(
                "{} event{}: {}",
                c.events,
                if c.events == 1 { "" } else { "s" },
                c.what.join(", ")
            )
        };
        let _ = writeln!(
            o,
            "fault change   at tick {}: {what} (hash {})",
            c.at_tick, c.faults_hash
        );
    }
}

/// The summary's lines on how the file ends: bytes read, complete or not, records dropped.
fn file_text(o: &mut String, s: &RecordingSummary) {
    let end = if let Some(c) = &s.corrupt {
        format!(
            "CORRUPT at frame {} (byte offset {}): {}; {} bytes ignored",
            c.index, c.offset, c.reason, s.bytes_ignored
        )
    } else if let Some(e) = &s.io_error {
        format!("read error: {}", printable(e))
    } else if s.truncated {
        format!(
            "TRUNCATED: last frame incomplete, {} bytes ignored",
            s.bytes_ignored
        )
    } else if s.trailer.is_some() {
        "complete (trailer present)".to_string()
    } else {
        "ends on a frame boundary without a trailer (writer did not finish)".to_string()
    };
    let _ = writeln!(o, "file           {} bytes read; {end}", s.bytes_read);
    match s.frames_dropped_upstream {
        Some(d) => {
            let _ = writeln!(
                o,
                "dropped        {d} records upstream (real-time ring or writer queue full)"
            );
        }
        None => {
            let _ = writeln!(o, "dropped        unknown (no trailer)");
        }
    }
}

/// What one CSV row is made from: a tick's plant part and one actuator's part.
pub struct CsvRow<'a> {
    /// The plant's part.
    pub plant: &'a PlantTick,
    /// The actuator's part.
    pub actuator: &'a ActuatorTick,
    /// The actuator as the header names it.
    pub described: &'a RecordedActuator,
}

/// One CSV column: its name (unit in the name) and how its cell is made. Feedback columns are
/// empty for an actuator whose feedback is not recorded.
pub struct CsvColumn {
    /// Header name.
    pub name: &'static str,
    /// Whether the value comes from the actuator's feedback entry.
    pub feedback: bool,
    /// The cell.
    pub cell: fn(&CsvRow<'_>) -> String,
}

/// f64 with `{:?}`: shortest exact round trip, exponent for very small or large values,
/// `NaN` and `inf` spelled so.
fn f(v: f64) -> String {
    format!("{v:?}")
}

fn us(ns: u32) -> String {
    f(ns as f64 / 1e3)
}

const fn col(name: &'static str, cell: fn(&CsvRow<'_>) -> String) -> CsvColumn {
    CsvColumn {
        name,
        feedback: false,
        cell,
    }
}

const fn fb(name: &'static str, cell: fn(&CsvRow<'_>) -> String) -> CsvColumn {
    CsvColumn {
        name,
        feedback: true,
        cell,
    }
}

/// The CSV columns, in order: one row per tick frame and actuator (docs/recording.md "CSV").
pub const CSV_COLUMNS: &[CsvColumn] = &[
    col("t_s", |r| f(r.plant.feedback.sim_time_ns as f64 / 1e9)),
    col("tick", |r| r.plant.feedback.tick.to_string()),
    col("actuator", |r| r.described.name.clone()),
    col("wake_late_us", |r| f(wake_late_us(r.plant))),
    col("compute_us", |r| {
        f(r.plant.end_ns.saturating_sub(r.plant.wake_ns) as f64 / 1e3)
    }),
    col("receive_us", |r| us(r.plant.receive_ns)),
    col("step_us", |r| us(r.plant.step_ns)),
    col("publish_us", |r| us(r.plant.publish_ns)),
    col("missed_before", |r| r.plant.missed_before.to_string()),
    col("miss_cause", |r| {
        match r.plant.miss_cause {
            MissCause::None => "none",
            MissCause::LateWakeup => "late_wakeup",
            MissCause::ComputeOverrun => "compute_overrun",
        }
        .to_string()
    }),
    col("published", |r| (r.plant.published as u8).to_string()),
    col("plant_rx", |r| rx_name(r.plant.rx)),
    col("commands_drained", |r| r.plant.commands_drained.to_string()),
    col("cmd_sequence", |r| r.plant.command.sequence.to_string()),
    col("cmd_send_time_ns", |r| {
        r.plant.command.send_time_ns.to_string()
    }),
    col("rx", |r| rx_name(r.actuator.rx)),
    col("cmd_flags", |r| r.actuator.command.flags.to_string()),
    col("cmd_valve_bits", |r| {
        r.actuator.command.valve_bits.to_string()
    }),
    col("cmd_current_ma", |r| f(r.actuator.command.current_ma)),
    col("cmd_load_n", |r| f(r.actuator.command.load_n)),
    col("cmd_supply_pa", |r| f(r.actuator.command.supply_pa)),
    col("cmd_return_pa", |r| f(r.actuator.command.return_pa)),
    col("cmd_pwm_duty", |r| f(r.actuator.command.pwm_duty)),
    col("cmd_pwm_hz", |r| f(r.actuator.command.pwm_hz)),
    col("cmd_pwm_direction", |r| {
        r.actuator.command.pwm_direction.to_string()
    }),
    col("cmd_pwm_phase", |r| f(r.actuator.command.pwm_phase)),
    col("cmd_lever_input_m", |r| f(r.actuator.command.lever_input_m)),
    col("applied_current_ma", |r| f(r.actuator.applied.current_ma)),
    col("applied_load_n", |r| f(r.actuator.applied.load_n)),
    col("applied_supply_pa", |r| f(r.actuator.applied.supply_pa)),
    col("applied_return_pa", |r| f(r.actuator.applied.return_pa)),
    fb("position_m", |r| f(r.actuator.feedback.position_m)),
    fb("velocity_m_s", |r| f(r.actuator.feedback.velocity_m_s)),
    fb("p_head_pa", |r| f(r.actuator.feedback.p_head_pa)),
    fb("p_rod_pa", |r| f(r.actuator.feedback.p_rod_pa)),
    fb("supply_pa", |r| f(r.actuator.feedback.supply_pa)),
    fb("return_pa", |r| f(r.actuator.feedback.return_pa)),
    fb("lagged_current_ma", |r| {
        f(r.actuator.feedback.lagged_current_ma)
    }),
    fb("current_applied_ma", |r| {
        f(r.actuator.feedback.current_applied_ma)
    }),
    fb("fb_load_n", |r| f(r.actuator.feedback.load_n)),
    fb("valve_opening_1", |r| {
        f(r.actuator.feedback.valve_opening_1)
    }),
    fb("valve_opening_2", |r| {
        f(r.actuator.feedback.valve_opening_2)
    }),
    fb("rod_position_m", |r| f(r.actuator.feedback.rod_position_m)),
    col("fb_command_sequence", |r| {
        r.plant.feedback.command_sequence.to_string()
    }),
    col("plant_status", |r| r.plant.feedback.status.to_string()),
    fb("status", |r| r.actuator.feedback.status.to_string()),
    fb("stale", |r| {
        ((r.actuator.feedback.status & FB_STALE_COMMAND != 0) as u8).to_string()
    }),
    fb("fault_mask", |r| r.actuator.feedback.fault_mask.to_string()),
    fb("commands_rejected_total", |r| {
        r.actuator.feedback.commands_rejected.to_string()
    }),
    col("deadline_misses_total", |r| {
        r.plant.feedback.deadline_misses.to_string()
    }),
    col("deadline_ns", |r| r.plant.deadline_ns.to_string()),
];

fn rx_name(rx: RxKind) -> String {
    match rx {
        RxKind::None => "none",
        RxKind::Applied => "applied",
        RxKind::Rejected => "rejected",
    }
    .to_string()
}

/// The CSV header line's names.
pub fn csv_header() -> Vec<&'static str> {
    CSV_COLUMNS.iter().map(|c| c.name).collect()
}

/// A CSV export in progress (the header line is written at creation): rows of every actuator,
/// or of one.
pub struct CsvExport<W: Write> {
    w: csv::Writer<W>,
    actuators: Vec<RecordedActuator>,
    only: Option<Vec<usize>>,
    cells: Vec<String>,
    rows: u64,
}

fn csv_err(e: csv::Error) -> RecordError {
    match e.into_kind() {
        csv::ErrorKind::Io(e) => RecordError::io("writing CSV", e),
        k => RecordError::io("writing CSV", std::io::Error::other(format!("{k:?}"))),
    }
}

impl<W: Write> CsvExport<W> {
    /// Writes the header line to `w`; rows for the actuators of `header`, or only for actuator
    /// `only`.
    pub fn new(w: W, header: &RecordingHeader, only: Option<usize>) -> Result<Self, RecordError> {
        Self::for_actuators(w, header, only.map(|i| vec![i]))
    }

    /// Writes the header line to `w`; rows for the actuators of `header`, or only for those
    /// of index in `only`.
    pub fn for_actuators(
        w: W,
        header: &RecordingHeader,
        only: Option<Vec<usize>>,
    ) -> Result<Self, RecordError> {
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(w);
        w.write_record(csv_header()).map_err(csv_err)?;
        Ok(CsvExport {
            w,
            actuators: header.actuators.clone(),
            only,
            cells: Vec::with_capacity(CSV_COLUMNS.len()),
            rows: 0,
        })
    }

    /// One row per actuator (or the chosen one) of `frame`.
    pub fn write_frame(&mut self, frame: &TickFrame) -> Result<(), RecordError> {
        for (i, (a, d)) in frame.actuators.iter().zip(&self.actuators).enumerate() {
            if self.only.as_ref().is_some_and(|o| !o.contains(&i)) {
                continue;
            }
            let row = CsvRow {
                plant: &frame.plant,
                actuator: a,
                described: d,
            };
            self.cells.clear();
            for c in CSV_COLUMNS {
                self.cells.push(if c.feedback && !d.feedback_recorded {
                    String::new()
                } else {
                    (c.cell)(&row)
                });
            }
            self.w.write_record(&self.cells).map_err(csv_err)?;
            self.rows += 1;
        }
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes; returns the rows written.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.w
            .flush()
            .map_err(|e| RecordError::io("writing CSV", e))?;
        Ok(self.rows)
    }
}

/// Writes the remaining frames as CSV (a header line of [`CSV_COLUMNS`], one row per tick
/// frame and actuator, or only actuator `only`) and returns the rows written. A cut file
/// exports its complete frames; a corrupt frame ends the export with its error after the good
/// rows.
pub fn export_csv(
    rec: &mut Recording,
    w: &mut dyn Write,
    only: Option<usize>,
) -> Result<u64, RecordError> {
    let header = rec.header().clone();
    let mut out = CsvExport::new(std::io::BufWriter::new(w), &header, only)?;
    let mut frame = TickFrame::default();
    while let Some(res) = rec.next_tick_into(&mut frame) {
        if let Err(e) = res {
            out.finish()?;
            return Err(e);
        }
        out.write_frame(&frame)?;
    }
    out.finish()
}
