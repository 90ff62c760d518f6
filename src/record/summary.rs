//! `inspect`: the summary of a recording, as text or JSON, and the CSV export.

use std::fmt::Write as _;
use std::io::{BufWriter, Write};

use super::format::{Trailer, FORMAT_VERSION};
use super::reader::{CorruptFrame, Recording};
use super::RecordError;
use crate::telemetry::tick::{MissCause, RxKind, TickRecord};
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

/// What a recording holds (the `inspect` report). Serializes to JSON.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct RecordingSummary {
    /// Format version of the file.
    pub format_version: u32,
    /// ehas-hil version that wrote it.
    pub ehas_hil_version: String,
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
    /// Ticks with a new valid command applied.
    pub commands_applied: u64,
    /// Ticks with a rejected command.
    pub commands_rejected: u64,
    /// Ticks whose feedback has `FB_STALE_COMMAND` (watchdog).
    pub watchdog_stale_ticks: u64,
    /// Union of every `fault_mask` seen.
    pub fault_mask_union: u64,
    /// The bits of `fault_mask_union`.
    pub fault_bits: Vec<u32>,
    /// Their fault kind names (`faults::fault_kind_name`).
    pub fault_names: Vec<String>,
    /// Ticks with any fault active.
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

impl Recording {
    /// Reads the remaining frames and summarizes the recording. A damaged or cut file gives a
    /// summary of its good part, with the reason in `corrupt`, `truncated` or `io_error`.
    pub fn summary(&mut self) -> RecordingSummary {
        let h = self.header().clone();
        let mut s = RecordingSummary {
            format_version: FORMAT_VERSION,
            ehas_hil_version: h.ehas_hil_version.clone(),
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
        };
        let mut first_deadline = None;
        let mut last_end = 0u64;
        let mut prev_phases = [0u32; 3];
        let tick_s = h.tick_ns as f64 * 1e-9;
        while let Some(r) = self.next_tick() {
            for (at, toml) in self.take_fault_changes() {
                s.fault_changes.push(fault_change_info(at, &toml, tick_s));
            }
            let r = match r {
                Ok(r) => r,
                Err(RecordError::CorruptFrame { .. }) => break,
                Err(e) => {
                    s.io_error = Some(e.to_string());
                    break;
                }
            };
            let tick = r.feedback.tick;
            if let Some(prev) = s.last_tick {
                if tick <= prev {
                    if tick == prev {
                        s.ticks_duplicated += 1;
                    } else {
                        s.ticks_backwards += 1;
                    }
                    s.first_out_of_order.get_or_insert(OutOfOrder {
                        frame: s.ticks,
                        tick,
                        after_tick: prev,
                    });
                }
                s.tick_gaps += tick.saturating_sub(prev).saturating_sub(1);
            } else {
                s.first_tick = Some(tick);
                first_deadline = Some(r.deadline_ns);
            }
            s.last_tick = Some(tick);
            last_end = r.end_ns;
            s.ticks += 1;
            s.published += r.published as u64;
            match r.miss_cause {
                MissCause::None => {}
                MissCause::LateWakeup => s.missed_late_wakeup += r.missed_before as u64,
                MissCause::ComputeOverrun => {
                    s.missed_compute_overrun += r.missed_before as u64;
                    // the previous frame is the tick that overran
                    let longest = (0..3).max_by_key(|&i| prev_phases[i]).unwrap_or(1);
                    s.overrun_by_phase[longest] += r.missed_before as u64;
                }
            }
            prev_phases = [r.receive_ns, r.step_ns, r.publish_ns];
            s.max_wake_late_us = s.max_wake_late_us.max(wake_late_us(&r));
            s.max_compute_us = s
                .max_compute_us
                .max(r.end_ns.saturating_sub(r.wake_ns) as f64 / 1e3);
            match r.rx {
                RxKind::None => {}
                RxKind::Applied => s.commands_applied += 1,
                RxKind::Rejected => s.commands_rejected += 1,
            }
            s.watchdog_stale_ticks += (r.feedback.status & FB_STALE_COMMAND != 0) as u64;
            s.fault_mask_union |= r.feedback.fault_mask;
            s.fault_ticks += (r.feedback.fault_mask != 0) as u64;
        }
        // changes after the last tick frame (its record was lost, or the file ends there)
        for (at, toml) in self.take_fault_changes() {
            s.fault_changes.push(fault_change_info(at, &toml, tick_s));
        }
        if let (Some(a), Some(b)) = (s.first_tick, s.last_tick) {
            s.duration_s = (b.saturating_sub(a) + 1) as f64 * h.tick_ns as f64 / 1e9;
        }
        if let Some(d) = first_deadline {
            s.wall_s = last_end.saturating_sub(d) as f64 / 1e9;
        }
        s.fault_bits = (0..64)
            .filter(|b| s.fault_mask_union >> b & 1 == 1)
            .collect();
        s.fault_names = crate::faults::fault_mask_names(s.fault_mask_union)
            .map(str::to_string)
            .collect();
        let st = self.status();
        s.truncated = st.truncated;
        s.bytes_read = st.bytes_read;
        s.bytes_ignored = st.bytes_ignored;
        s.corrupt = st.corrupt.clone();
        s.trailer = st.trailer;
        s.frames_dropped_upstream = st.trailer.map(|t| t.dropped_upstream);
        s
    }
}

fn wake_late_us(r: &TickRecord) -> f64 {
    (r.wake_ns as i128 - r.deadline_ns as i128) as f64 / 1e3
}

/// The summary for people (the `inspect` output).
pub fn summary_text(s: &RecordingSummary) -> String {
    let mut o = String::new();
    let ok = |b: bool| if b { "ok" } else { "MISMATCH" };
    let _ = writeln!(
        o,
        "recording format v{}, written by ehas-hil {}, plant mode {}, tick {} ns",
        s.format_version,
        printable(&s.ehas_hil_version),
        printable(&s.plant_mode),
        s.tick_ns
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
    let bits: Vec<String> = s
        .fault_bits
        .iter()
        .zip(&s.fault_names)
        .map(|(b, n)| format!("{b} {n}"))
        .collect();
    let _ = writeln!(
        o,
        "faults         mask union {:#x} [{}], active in {} ticks",
        s.fault_mask_union,
        bits.join(", "),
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
    o
}

/// The CSV columns, units in the names.
pub const CSV_COLUMNS: [&str; 37] = [
    "t_s",
    "tick",
    "wake_late_us",
    "compute_us",
    "receive_us",
    "step_us",
    "publish_us",
    "missed_before",
    "miss_cause",
    "published",
    "rx",
    "commands_drained",
    "cmd_sequence",
    "cmd_send_time_ns",
    "cmd_flags",
    "cmd_current_ma",
    "cmd_load_n",
    "cmd_supply_pa",
    "cmd_return_pa",
    "applied_current_ma",
    "applied_load_n",
    "applied_supply_pa",
    "applied_return_pa",
    "position_m",
    "velocity_m_s",
    "p_head_pa",
    "p_rod_pa",
    "supply_pa",
    "return_pa",
    "lagged_current_ma",
    "fb_command_sequence",
    "status",
    "stale",
    "fault_mask",
    "commands_rejected_total",
    "deadline_misses_total",
    "deadline_ns",
];

fn csv_row(o: &mut String, r: &TickRecord) {
    let c = &r.command_rx;
    let a = &r.applied;
    let f = &r.feedback;
    let miss = match r.miss_cause {
        MissCause::None => "none",
        MissCause::LateWakeup => "late_wakeup",
        MissCause::ComputeOverrun => "compute_overrun",
    };
    let rx = match r.rx {
        RxKind::None => "none",
        RxKind::Applied => "applied",
        RxKind::Rejected => "rejected",
    };
    let us = |ns: u32| ns as f64 / 1e3;
    o.clear();
    // f64 with {:?}: shortest exact round trip, exponent for very small or large values.
    let _ = writeln!(
        o,
        "{:?},{},{:?},{:?},{:?},{:?},{:?},{},{miss},{},{rx},{},{},{},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{},{},{},{},{},{}",
        f.sim_time_ns as f64 / 1e9,
        f.tick,
        wake_late_us(r),
        r.end_ns.saturating_sub(r.wake_ns) as f64 / 1e3,
        us(r.receive_ns),
        us(r.step_ns),
        us(r.publish_ns),
        r.missed_before,
        r.published as u8,
        r.commands_drained,
        c.sequence,
        c.send_time_ns,
        c.flags,
        c.current_ma,
        c.load_n,
        c.supply_pa,
        c.return_pa,
        a.current_ma,
        a.load_n,
        a.supply_pa,
        a.return_pa,
        f.position_m,
        f.velocity_m_s,
        f.p_head_pa,
        f.p_rod_pa,
        f.supply_pa,
        f.return_pa,
        f.lagged_current_ma,
        f.command_sequence,
        f.status,
        (f.status & FB_STALE_COMMAND != 0) as u8,
        f.fault_mask,
        f.commands_rejected,
        f.deadline_misses,
        r.deadline_ns,
    );
}

/// Writes one frame as a CSV row (columns [`CSV_COLUMNS`], newline included).
pub fn write_csv_row(w: &mut dyn Write, r: &TickRecord) -> Result<(), RecordError> {
    let mut line = String::with_capacity(512);
    csv_row(&mut line, r);
    w.write_all(line.as_bytes())
        .map_err(|e| RecordError::io("writing CSV", e))
}

/// Writes the remaining frames as CSV (a header line of [`CSV_COLUMNS`], one row per tick
/// frame) and returns the rows written. A cut file exports its complete frames; a corrupt
/// frame ends the export with its error after the good rows.
pub fn export_csv(rec: &mut Recording, w: &mut dyn Write) -> Result<u64, RecordError> {
    let mut w = BufWriter::new(w);
    let werr = |e| RecordError::io("writing CSV", e);
    writeln!(w, "{}", CSV_COLUMNS.join(",")).map_err(werr)?;
    let mut line = String::with_capacity(512);
    let mut rows = 0u64;
    for r in rec.frames() {
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                w.flush().map_err(werr)?;
                return Err(e);
            }
        };
        csv_row(&mut line, &r);
        w.write_all(line.as_bytes()).map_err(werr)?;
        rows += 1;
    }
    w.flush().map_err(werr)?;
    Ok(rows)
}
