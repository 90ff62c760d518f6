//! Recordings as MCAP files for Foxglove and PlotJuggler (`ehas-hil export --mcap`, `replay
//! --resimulate --mcap`): one channel per stream, JSON messages with JSON-schema schemas (both
//! tools decode them without a plugin), log times from the recording's own clock, the
//! configuration and the fault schedule as metadata and attachments. Layout of the file:
//! docs/recording.md "MCAP export".
//!
//! Channels (topic: message):
//!
//! | topic | one message per | fields |
//! |---|---|---|
//! | `/timing` | tick | [`json::TIMING_FIELDS`] and `tick` |
//! | `/command` | tick | `tick`, `rx`, `commands_drained`, the `CommandHeader` as received |
//! | `/feedback` | tick | the `FeedbackHeader` as published |
//! | `/actuators/<name>/command` | tick | `tick`, `rx`, the `CommandEntry` as received, the applied inputs ([`json::APPLIED_FIELDS`]) |
//! | `/actuators/<name>/feedback` | tick, when its feedback is recorded | `tick`, the `FeedbackEntry` |
//! | `/actuators/<name>/shadow` | tick, shadow mode (re-simulation only: not recorded) | `tick`, the `ShadowEntry` |
//! | `/faults` | fault schedule change | `tick` (the first tick it applies to), `faults_toml` |
//!
//! The ABI payloads' fields come from the one table of `src/wire/layout.rs` ([`json`](mod@json)).

pub mod json;

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use serde_json::{json, Map, Value};

use crate::record::{Recording, RecordingHeader, TickFrame};
use crate::wire::frame::{
    CommandEntry, CommandHeader, FeedbackEntry, FeedbackHeader, ShadowEntry, ShadowFrame,
    MAX_ACTUATORS,
};
use json::{FlatPayload, JsonLayoutError};

/// The MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The MCAP schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Errors of the export. Every message is one line.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Writing the MCAP file failed.
    #[error("writing MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A payload's table cannot be exported (a layout.rs change the export does not take).
    #[error("{0}")]
    Layout(#[from] JsonLayoutError),
    /// Encoding a message failed.
    #[error("encoding a JSON message: {0}")]
    Json(#[from] serde_json::Error),
    /// Flushing the output at the end failed.
    #[error("writing MCAP: {0}")]
    Io(#[from] std::io::Error),
}

/// The recording's clock mapped to Unix time: MCAP log times are Unix ns, the recording's
/// time stamps CLOCK_MONOTONIC ns; a time stamp `t` logs at `start_unix + (t - start_mono)`.
#[derive(Debug, Clone, Copy)]
struct Clock {
    start_unix_ns: u64,
    start_mono_ns: u64,
}

impl Clock {
    fn of(h: &RecordingHeader) -> Clock {
        let unix = h.start_unix_s * 1e9;
        Clock {
            start_unix_ns: if unix.is_finite() && unix > 0.0 {
                unix as u64
            } else {
                0
            },
            start_mono_ns: h.start_monotonic_ns,
        }
    }

    fn log_ns(&self, mono_ns: u64) -> u64 {
        self.start_unix_ns
            .saturating_add(mono_ns.saturating_sub(self.start_mono_ns))
    }
}

/// The flat ABI payloads the messages are made of.
struct Payloads {
    command_header: FlatPayload<CommandHeader>,
    command_entry: FlatPayload<CommandEntry>,
    feedback_header: FlatPayload<FeedbackHeader>,
    feedback_entry: FlatPayload<FeedbackEntry>,
    shadow_entry: FlatPayload<ShadowEntry>,
}

impl Payloads {
    fn new() -> Result<Payloads, JsonLayoutError> {
        Ok(Payloads {
            command_header: FlatPayload::new("CommandHeader")?,
            command_entry: FlatPayload::new("CommandEntry")?,
            feedback_header: FlatPayload::new("FeedbackHeader")?,
            feedback_entry: FlatPayload::new("FeedbackEntry")?,
            shadow_entry: FlatPayload::new("ShadowEntry")?,
        })
    }
}

/// One channel: its id, topic and how many messages went to it.
#[derive(Debug, Clone)]
struct Channel {
    id: u16,
    topic: String,
    messages: u64,
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExportReport {
    /// Tick frames exported.
    pub frames: u64,
    /// Fault schedule changes exported.
    pub fault_changes: u64,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// The input was cut short inside a frame (exported up to its last complete frame).
    pub truncated: bool,
    /// Bytes of the input after its last good frame.
    pub bytes_ignored: u64,
    /// Why reading stopped before the end (a corrupt frame or a read error): the frames
    /// before it were exported.
    pub stopped: Option<String>,
}

/// An MCAP export in progress: the schemas, channels, metadata and attachments are written at
/// creation, then one message per channel and tick ([`McapExport::write_frame`]).
pub struct McapExport<W: Write + Seek> {
    w: mcap::Writer<W>,
    header: RecordingHeader,
    clock: Clock,
    p: Payloads,
    timing: Channel,
    command: Channel,
    feedback: Channel,
    faults: Channel,
    actuator_command: Vec<Channel>,
    actuator_feedback: Vec<Option<Channel>>,
    shadow: Vec<Option<Channel>>,
    shadow_schema: u16,
    pending_faults: Vec<(u64, String)>,
    frames: u64,
    fault_changes: u64,
    last_log_ns: u64,
}

fn schema_bytes(v: &Value) -> Result<Vec<u8>, ExportError> {
    Ok(serde_json::to_vec_pretty(v)?)
}

impl<W: Write + Seek> McapExport<W> {
    /// Starts the export of a recording with this header into `out`: `source` says what the
    /// frames are (`recording` or `re-simulation`), `format_version` the input's format.
    pub fn new(
        out: W,
        header: &RecordingHeader,
        format_version: u32,
        source: &str,
    ) -> Result<Self, ExportError> {
        let p = Payloads::new()?;
        let opts = mcap::WriteOptions::new()
            .profile("")
            .library(format!("ehas-hil {}", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(out)?;
        let schemas = Schemas::write(&mut w, &p)?;
        let none = BTreeMap::new();
        let add = |w: &mut mcap::Writer<W>, schema, topic: String, meta: &BTreeMap<_, _>| {
            w.add_channel(schema, &topic, MESSAGE_ENCODING, meta)
                .map(|id| Channel {
                    id,
                    topic,
                    messages: 0,
                })
        };
        let timing = add(&mut w, schemas.timing, "/timing".into(), &none)?;
        let command = add(&mut w, schemas.command, "/command".into(), &none)?;
        let feedback = add(&mut w, schemas.feedback, "/feedback".into(), &none)?;
        let faults = add(&mut w, schemas.faults, "/faults".into(), &none)?;
        let mut actuator_command = Vec::new();
        let mut actuator_feedback = Vec::new();
        for (i, a) in header.actuators.iter().enumerate() {
            let meta = actuator_meta(i, &a.name);
            let topic = format!("/actuators/{}/command", a.name);
            actuator_command.push(add(&mut w, schemas.actuator_command, topic, &meta)?);
            actuator_feedback.push(match a.feedback_recorded {
                true => {
                    let topic = format!("/actuators/{}/feedback", a.name);
                    Some(add(&mut w, schemas.actuator_feedback, topic, &meta)?)
                }
                false => None,
            });
        }
        let clock = Clock::of(header);
        write_header_records(&mut w, header, format_version, source, clock)?;
        Ok(McapExport {
            w,
            header: header.clone(),
            clock,
            p,
            timing,
            command,
            feedback,
            faults,
            shadow: vec![None; actuator_command.len()],
            actuator_command,
            actuator_feedback,
            shadow_schema: schemas.shadow,
            pending_faults: Vec::new(),
            frames: 0,
            fault_changes: 0,
            last_log_ns: clock.start_unix_ns,
        })
    }

    /// A fault schedule change: from tick `at_tick` on, the schedule is `faults_toml`. It is
    /// written with the log time of the next frame (the frame of `at_tick`).
    pub fn fault_change(&mut self, at_tick: u64, faults_toml: &str) {
        self.pending_faults.push((at_tick, faults_toml.to_string()));
    }

    /// One tick: its timing, command and feedback messages, and the shadow comparison of the
    /// actuators whose bit is set in `shadow` (when there is one).
    pub fn write_frame(
        &mut self,
        f: &TickFrame,
        shadow: Option<&ShadowFrame>,
    ) -> Result<(), ExportError> {
        let log = self.clock.log_ns(f.plant.deadline_ns);
        self.last_log_ns = log;
        self.flush_faults(log)?;
        let tick = f.plant.feedback.tick;
        let mut m = Map::new();
        m.insert("tick".into(), json!(tick));
        for t in json::TIMING_FIELDS {
            m.insert(t.name.into(), (t.value)(&f.plant));
        }
        write_msg(&mut self.w, &mut self.timing, log, log, &m)?;

        let sent = match f.plant.command.send_time_ns {
            0 => log,
            t => self.clock.log_ns(t),
        };
        let mut m = tick_map(tick);
        m.insert("rx".into(), json!(json::rx_code(f.plant.rx)));
        m.insert("commands_drained".into(), json!(f.plant.commands_drained));
        self.p
            .command_header
            .add_fields(&f.plant.command, "", &mut m);
        write_msg(&mut self.w, &mut self.command, log, sent, &m)?;

        let published = match f.plant.published {
            true => self.clock.log_ns(f.plant.feedback.publish_time_ns),
            false => log,
        };
        let mut m = Map::new();
        self.p
            .feedback_header
            .add_fields(&f.plant.feedback, "", &mut m);
        write_msg(&mut self.w, &mut self.feedback, log, published, &m)?;

        for (i, a) in f.actuators.iter().enumerate() {
            let Some(ch) = self.actuator_command.get_mut(i) else {
                break;
            };
            let mut m = tick_map(tick);
            m.insert("rx".into(), json!(json::rx_code(a.rx)));
            self.p.command_entry.add_fields(&a.command, "", &mut m);
            for x in json::APPLIED_FIELDS {
                m.insert(x.name.into(), (x.value)(&a.applied));
            }
            write_msg(&mut self.w, ch, log, sent, &m)?;
            if let Some(Some(ch)) = self.actuator_feedback.get_mut(i) {
                let mut m = tick_map(tick);
                self.p.feedback_entry.add_fields(&a.feedback, "", &mut m);
                write_msg(&mut self.w, ch, log, published, &m)?;
            }
        }
        if let Some(s) = shadow {
            self.write_shadow(tick, log, s)?;
        }
        self.frames += 1;
        Ok(())
    }

    fn write_shadow(&mut self, tick: u64, log: u64, s: &ShadowFrame) -> Result<(), ExportError> {
        let n = self.shadow.len().min(MAX_ACTUATORS);
        for i in (0..n).filter(|i| s.shadow_mask & (1u64 << i) != 0) {
            if self.shadow[i].is_none() {
                let name = self.header.actuators[i].name.clone();
                let topic = format!("/actuators/{name}/shadow");
                let meta = actuator_meta(i, &name);
                let id = self
                    .w
                    .add_channel(self.shadow_schema, &topic, MESSAGE_ENCODING, &meta)?;
                self.shadow[i] = Some(Channel {
                    id,
                    topic,
                    messages: 0,
                });
            }
            let mut m = tick_map(tick);
            self.p.shadow_entry.add_fields(&s.entries[i], "", &mut m);
            if let Some(ch) = self.shadow[i].as_mut() {
                write_msg(&mut self.w, ch, log, log, &m)?;
            }
        }
        Ok(())
    }

    fn flush_faults(&mut self, log: u64) -> Result<(), ExportError> {
        for (at, toml) in std::mem::take(&mut self.pending_faults) {
            let m = json!({"tick": at, "faults_toml": toml});
            let Value::Object(m) = m else { continue };
            write_msg(&mut self.w, &mut self.faults, log, log, &m)?;
            self.fault_changes += 1;
        }
        Ok(())
    }

    /// Writes what is pending, the export's own metadata (`export`: frames, how the input
    /// ended) and the summary; returns the counts. `truncated`, `bytes_ignored` and `stopped`
    /// describe how reading the input ended.
    pub fn finish(
        mut self,
        truncated: bool,
        bytes_ignored: u64,
        stopped: Option<String>,
    ) -> Result<ExportReport, ExportError> {
        self.flush_faults(self.last_log_ns)?;
        let mut messages = BTreeMap::new();
        let mut all = vec![&self.timing, &self.command, &self.feedback, &self.faults];
        all.extend(self.actuator_command.iter());
        all.extend(self.actuator_feedback.iter().flatten());
        all.extend(self.shadow.iter().flatten());
        for c in all {
            messages.insert(c.topic.clone(), c.messages);
        }
        let report = ExportReport {
            frames: self.frames,
            fault_changes: self.fault_changes,
            messages,
            truncated,
            bytes_ignored,
            stopped,
        };
        let mut meta = BTreeMap::new();
        meta.insert("frames".to_string(), report.frames.to_string());
        meta.insert("fault_changes".into(), report.fault_changes.to_string());
        meta.insert("truncated".into(), report.truncated.to_string());
        meta.insert("bytes_ignored".into(), report.bytes_ignored.to_string());
        meta.insert("stopped".into(), report.stopped.clone().unwrap_or_default());
        self.w.write_metadata(&mcap::records::Metadata {
            name: "export".into(),
            metadata: meta,
        })?;
        self.w.finish()?;
        self.w.into_inner().flush()?;
        Ok(report)
    }
}

fn tick_map(tick: u64) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("tick".into(), json!(tick));
    m
}

fn actuator_meta(index: usize, name: &str) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("actuator".to_string(), name.to_string());
    m.insert("index".to_string(), index.to_string());
    m
}

fn write_msg<W: Write + Seek>(
    w: &mut mcap::Writer<W>,
    ch: &mut Channel,
    log_ns: u64,
    publish_ns: u64,
    m: &Map<String, Value>,
) -> Result<(), ExportError> {
    let data = serde_json::to_vec(m)?;
    let header = mcap::records::MessageHeader {
        channel_id: ch.id,
        sequence: ch.messages as u32,
        log_time: log_ns,
        publish_time: publish_ns,
    };
    w.write_to_known_channel(&header, &data)?;
    ch.messages += 1;
    Ok(())
}

/// The schema ids of the channels.
struct Schemas {
    timing: u16,
    command: u16,
    feedback: u16,
    faults: u16,
    actuator_command: u16,
    actuator_feedback: u16,
    shadow: u16,
}

impl Schemas {
    /// The JSON schemas of every channel, made from the same tables as the messages.
    fn write<W: Write + Seek>(
        w: &mut mcap::Writer<W>,
        p: &Payloads,
    ) -> Result<Schemas, ExportError> {
        let mut add = |name: &str, doc: &str, props: Map<String, Value>| {
            let s = json::object_schema(name, doc, props);
            schema_bytes(&s).and_then(|b| Ok(w.add_schema(name, SCHEMA_ENCODING, &b)?))
        };
        let mut t = Map::new();
        json::tick_property(&mut t);
        for f in json::TIMING_FIELDS {
            t.insert(f.name.into(), f.property());
        }
        let timing = add("ehas_hil.Timing", "One tick's timing.", t)?;

        let mut c = Map::new();
        json::tick_property(&mut c);
        json::rx_property(&mut c, "the sample");
        c.insert(
            "commands_drained".into(),
            json!({"type": "integer", "minimum": 0, "maximum": u32::MAX,
                   "description": "samples drained from the command service this tick"}),
        );
        p.command_header.add_properties("", &mut c);
        let command = add(
            "ehas_hil.CommandHeader",
            "The command sample's header as received this tick (zero when none arrived).",
            c,
        )?;

        let mut f = Map::new();
        json::tick_property(&mut f);
        p.feedback_header.add_properties("", &mut f);
        let feedback = add(
            "ehas_hil.FeedbackHeader",
            "The plant's feedback header as published this tick.",
            f,
        )?;

        let mut x = Map::new();
        json::tick_property(&mut x);
        x.insert(
            "faults_toml".into(),
            json!({"type": "string", "description": "the new fault schedule, TOML (empty: no faults)"}),
        );
        let faults = add(
            "ehas_hil.FaultChange",
            "The fault schedule was replaced while running; it applies from tick `tick` on.",
            x,
        )?;

        let mut ac = Map::new();
        json::tick_property(&mut ac);
        json::rx_property(&mut ac, "this actuator's entry");
        p.command_entry.add_properties("", &mut ac);
        for a in json::APPLIED_FIELDS {
            ac.insert(a.name.into(), a.property());
        }
        let actuator_command = add(
            "ehas_hil.CommandEntry",
            "One actuator's command entry as received (zero when none arrived) and the inputs it was stepped with.",
            ac,
        )?;

        let mut af = Map::new();
        json::tick_property(&mut af);
        p.feedback_entry.add_properties("", &mut af);
        let actuator_feedback = add(
            "ehas_hil.FeedbackEntry",
            "One actuator's feedback entry as published.",
            af,
        )?;

        let mut s = Map::new();
        json::tick_property(&mut s);
        p.shadow_entry.add_properties("", &mut s);
        let shadow = add(
            "ehas_hil.ShadowEntry",
            "One actuator's shadow comparison: the simplified model beside the stiff reference.",
            s,
        )?;
        Ok(Schemas {
            timing,
            command,
            feedback,
            faults,
            actuator_command,
            actuator_feedback,
            shadow,
        })
    }
}

/// The recording's header as metadata (`recording`, `configuration`) and its configuration
/// and fault schedule as attachments (`config.toml`, `faults.toml`).
fn write_header_records<W: Write + Seek>(
    w: &mut mcap::Writer<W>,
    h: &RecordingHeader,
    format_version: u32,
    source: &str,
    clock: Clock,
) -> Result<(), ExportError> {
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put("source", source.to_string());
    put("format_version", format_version.to_string());
    put("ehas_hil_version", h.ehas_hil_version.clone());
    put("model_version", h.model_version.to_string());
    put("plant_mode", h.plant_mode.clone());
    put("tick_ns", h.tick_ns.to_string());
    put("start_monotonic_ns", h.start_monotonic_ns.to_string());
    put("start_unix_s", format!("{:?}", h.start_unix_s));
    put("config_hash", format!("{:016x}", h.config_hash));
    put("faults_hash", format!("{:016x}", h.faults_hash));
    put("notes", h.notes.clone());
    let names: Vec<String> = h.actuators.iter().map(|a| a.name.clone()).collect();
    put("actuators", names.join(","));
    for (i, a) in h.actuators.iter().enumerate() {
        put(
            &format!("actuator.{i}"),
            format!(
                "{} valve={} hydraulics={} mechanics={} mode={} feedback_recorded={}",
                a.name,
                a.valve_kind_name(),
                a.hydraulics_kind_name(),
                a.mechanics_kind_name(),
                a.mode_name(),
                a.feedback_recorded
            ),
        );
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "recording".into(),
        metadata: m,
    })?;
    let mut c = BTreeMap::new();
    c.insert("config_toml".to_string(), h.config_toml.clone());
    c.insert("faults_toml".to_string(), h.faults_toml.clone());
    w.write_metadata(&mcap::records::Metadata {
        name: "configuration".into(),
        metadata: c,
    })?;
    let start = clock.start_unix_ns;
    let mut attach = |name: &str, text: &str| {
        w.attach(&mcap::Attachment {
            log_time: start,
            create_time: start,
            name: name.to_string(),
            media_type: "application/toml".into(),
            data: Cow::Borrowed(text.as_bytes()),
        })
    };
    attach("config.toml", &h.config_toml)?;
    if !h.faults_toml.trim().is_empty() {
        attach("faults.toml", &h.faults_toml)?;
    }
    Ok(())
}

/// Exports the remaining frames of `rec` (with its fault changes) into `out`. A cut input is
/// exported up to its last complete frame, a corrupt one up to the frame before the damage
/// ([`ExportReport::truncated`], [`ExportReport::stopped`]); the MCAP file is complete in
/// either case.
pub fn export_recording<W: Write + Seek>(
    rec: &mut Recording,
    out: W,
) -> Result<ExportReport, ExportError> {
    let header = rec.header().clone();
    let mut x = McapExport::new(out, &header, rec.format_version(), "recording")?;
    let mut frame = TickFrame::default();
    let mut stopped = None;
    while let Some(res) = rec.next_tick_into(&mut frame) {
        if let Err(e) = res {
            stopped = Some(e.to_string());
            break;
        }
        for (at, toml) in rec.take_fault_changes() {
            x.fault_change(at, &toml);
        }
        x.write_frame(&frame, None)?;
    }
    for (at, toml) in rec.take_fault_changes() {
        x.fault_change(at, &toml);
    }
    let st = rec.status();
    let (truncated, ignored) = (st.truncated, st.bytes_ignored);
    x.finish(truncated, ignored, stopped)
}
