//! `ehas-hil replay`: re-simulate a recording from its commands (bit-for-bit check per
//! actuator and for the plant, or a what-if), or publish its feedback on the plant's services
//! (playback, every actuator or the chosen ones).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args;

use ehas_hil::config::HilConfig;
use ehas_hil::export::{ExportError, McapExport};
use ehas_hil::faults::FaultSchedule;
use ehas_hil::fdl::{FdlSettings, PlantFdl};
use ehas_hil::record::{CsvExport, RecordError, Recorder, Recording, RecordingHeader};
use ehas_hil::replay;
use ehas_hil::wire::frame::FeedbackEntry;

use super::common::{check_output, create_output, same_file, EXIT_FAILED, EXIT_OK};

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The recording.
    file: PathBuf,
    /// Re-simulate from the recorded commands.
    #[arg(long, conflicts_with = "playback")]
    resimulate: bool,
    /// Publish the recorded feedback.
    #[arg(long)]
    playback: bool,
    /// Override a key of the recorded configuration (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Re-simulate with this fault schedule instead of the recorded one.
    #[arg(long, requires = "resimulate")]
    faults: Option<PathBuf>,
    /// Re-simulation: pace at the recorded period instead of as fast as possible.
    #[arg(long)]
    realtime: bool,
    /// Playback speed factor (1 = recorded rate; 0 = as fast as possible).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Playback: publish each sample only after the client acknowledged the previous one.
    #[arg(long)]
    lockstep: bool,
    /// Lockstep: how long to wait for an acknowledgement, s.
    #[arg(long, default_value_t = 5.0)]
    ack_timeout_s: f64,
    /// Playback: mark the feedback with FB_PLAYBACK (off: indistinguishable from live).
    #[arg(long)]
    mark: bool,
    /// Re-simulation: write the re-simulated run as a new recording.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Re-simulation: write the re-simulated run as CSV (never over an existing file unless
    /// `--force`, never over the recording).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Re-simulation: run the example fault detector (src/fdl.rs, default settings) on the
    /// re-simulated feedback and print its detections; with a path, also write them as JSON
    /// (never over an existing file unless `--force`, never over the recording).
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    fdl: Option<String>,
    /// Re-simulation: write the re-simulated run as MCAP (Foxglove, PlotJuggler; every
    /// actuator's feedback and, in shadow mode, the shadow comparison; never over an existing
    /// file).
    #[arg(long, value_name = "OUT.mcap")]
    mcap: Option<PathBuf>,
    /// Only these actuators (comma-separated names, or repeated): playback publishes their
    /// entries (the others' are zero), the fault detector watches them, the CSV has their
    /// rows. Default: every actuator.
    #[arg(long = "actuator", value_delimiter = ',', value_name = "NAME")]
    actuators: Vec<String>,
    /// Overwrite an existing `--csv` or `--fdl` file (a recording given to `--out` is never
    /// overwritten).
    #[arg(long)]
    force: bool,
}

/// Runs `replay`.
pub fn run(a: ReplayArgs) -> Result<i32> {
    check_outputs(&a)?;
    let mut rec = open_checked(&a.file)?;
    if a.playback {
        return playback(&a, &mut rec);
    }
    if !a.resimulate {
        bail!("say --resimulate or --playback");
    }
    resimulate(&a, &mut rec)
}

/// Refuses an output that would be lost or would destroy the input, before any work.
fn check_outputs(a: &ReplayArgs) -> Result<()> {
    if let Some(p) = &a.csv {
        check_output(p, &a.file, a.force)?;
    }
    if let Some(p) = a.fdl.as_deref().filter(|p| !p.is_empty()) {
        check_output(Path::new(p), &a.file, a.force)?;
    }
    if let Some(p) = &a.mcap {
        super::export::check_mcap(p, &a.file)?;
    }
    if let Some(p) = a.out.as_ref().filter(|p| same_file(p, &a.file)) {
        // (any other existing file is refused by Recorder::create: never overwritten)
        bail!(
            "{}: that is the input recording; it is never overwritten",
            p.display()
        );
    }
    Ok(())
}

/// Opens the recording and checks the hashes of its configuration and fault schedule.
fn open_checked(file: &Path) -> Result<Recording> {
    let rec = Recording::open(file)?;
    if !rec.header().config_hash_ok() {
        bail!(
            "{}: the embedded configuration does not match its hash",
            file.display()
        );
    }
    if !rec.header().faults_hash_ok() {
        bail!(
            "{}: the embedded fault schedule does not match its hash",
            file.display()
        );
    }
    Ok(rec)
}

/// `--playback`: the recorded feedback on the plant's services, at the chosen pace.
fn playback(a: &ReplayArgs, rec: &mut Recording) -> Result<i32> {
    let speed = a.speed;
    if !speed.is_finite() || speed < 0.0 {
        bail!("--speed {speed}: must be >= 0 (0: as fast as possible)");
    }
    let pace = if a.lockstep {
        replay::Pace::Lockstep(Duration::from_secs_f64(a.ack_timeout_s.max(0.001)))
    } else if speed == 0.0 {
        replay::Pace::Unpaced
    } else {
        replay::Pace::Speed(speed)
    };
    let opts = replay::PlaybackOptions {
        sets: a.sets.clone(),
        pace,
        mark: a.mark,
        actuators: (!a.actuators.is_empty()).then(|| a.actuators.clone()),
    };
    let r = replay::playback(rec, &opts)?;
    println!(
        "playback: {} samples published in {:.2} s (actuators {}){}",
        r.published,
        r.wall_s,
        r.actuators.join(", "),
        if r.truncated {
            " (file cut short: played up to its last complete frame)"
        } else {
            ""
        }
    );
    Ok(EXIT_OK)
}

/// `--resimulate`: the recorded commands through the model again, into the optional outputs
/// (a new recording, CSV, the example fault detector), then the verdict.
fn resimulate(a: &ReplayArgs, rec: &mut Recording) -> Result<i32> {
    let chosen = chosen_actuators(a, rec)?;
    let what_if = what_if_faults(a, rec)?;
    let opts = replay::ResimOptions {
        sets: a.sets.clone(),
        faults: what_if.clone(),
        realtime: a.realtime,
    };
    let mut outputs = ResimOutputs::open(a, rec, what_if.as_ref(), chosen.as_deref())?;
    let report = replay::resimulate_each(rec, &opts, &mut |t| outputs.write_tick(t))?;
    let fdl = outputs.finish(a, rec)?;
    print_verdict(&report);
    if let Some(path) = &a.fdl {
        report_fdl(&fdl.detections, &fdl.watched, report.ticks, path, a)?;
    }
    Ok(if report.as_recorded && !report.identical {
        EXIT_FAILED
    } else {
        EXIT_OK
    })
}

/// The `--faults` what-if schedule (checked against the recording's actuators), if any.
fn what_if_faults(a: &ReplayArgs, rec: &Recording) -> Result<Option<FaultSchedule>> {
    let Some(p) = &a.faults else {
        return Ok(None);
    };
    let tick_s = rec.header().tick_ns as f64 * 1e-9;
    let names: Vec<String> = rec
        .header()
        .actuators
        .iter()
        .map(|x| x.name.clone())
        .collect();
    let s = FaultSchedule::load(p, tick_s)?;
    s.check_targets(&p.display().to_string(), &names)?;
    Ok(Some(s))
}

/// The outputs a re-simulation writes its ticks into, each optional: `--out` (a new
/// recording), `--csv`, `--mcap`, `--fdl` (the example fault detector's findings).
struct ResimOutputs {
    recording: Option<Recorder>,
    csv: Option<CsvExport<BufWriter<File>>>,
    /// The first CSV write error (the export stops mattering after it; reported at the end).
    csv_err: Option<RecordError>,
    mcap: Option<McapExport<BufWriter<File>>>,
    /// The first MCAP write error.
    mcap_err: Option<ExportError>,
    fdl: Option<PlantFdl>,
    /// The detector's findings so far, as the `--fdl` JSON lists them.
    detections: Vec<serde_json::Value>,
    /// The feedback entries of the tick (reused).
    entries: Vec<FeedbackEntry>,
}

/// The fault detector's part of a finished re-simulation.
struct FdlFindings {
    /// The detections, as the `--fdl` JSON lists them.
    detections: Vec<serde_json::Value>,
    /// The actuators it watched.
    watched: Vec<String>,
}

impl ResimOutputs {
    /// Creates the outputs `a` asks for (in the order `--out`, `--csv`, `--mcap`, `--fdl`),
    /// for the actuators `chosen` (`None`: all) where an output can choose.
    fn open(
        a: &ReplayArgs,
        rec: &Recording,
        what_if: Option<&FaultSchedule>,
        chosen: Option<&[usize]>,
    ) -> Result<ResimOutputs> {
        let recording = match &a.out {
            Some(p) => Some(resim_recorder(a, rec, what_if, p)?),
            None => None,
        };
        let csv = match &a.csv {
            Some(p) => Some(resim_csv(a, rec, chosen, p)?),
            None => None,
        };
        let mcap = match &a.mcap {
            Some(p) => Some(resim_mcap(a, rec, what_if, p)?),
            None => None,
        };
        let fdl = match &a.fdl {
            Some(_) => Some(resim_fdl(a, rec, chosen)?),
            None => None,
        };
        Ok(ResimOutputs {
            recording,
            csv,
            csv_err: None,
            mcap,
            mcap_err: None,
            fdl,
            detections: Vec::new(),
            entries: Vec::new(),
        })
    }

    /// One re-simulated tick into every output.
    fn write_tick(&mut self, t: replay::ResimTick<'_>) {
        let f = t.frame;
        if let Some(x) = self.mcap.as_mut() {
            for (at, toml) in t.fault_changes {
                x.fault_change(*at, toml);
            }
            if let Err(e) = x.write_frame(f, t.shadow) {
                self.mcap_err.get_or_insert(e);
            }
        }
        if let Some(d) = self.fdl.as_mut() {
            self.entries.clear();
            self.entries.extend(f.actuators.iter().map(|x| x.feedback));
            let detections = &mut self.detections;
            d.update(&f.plant.feedback, &self.entries, |_, name, hit| {
                detections.push(serde_json::json!({
                    "actuator": name,
                    "kind": hit.kind.as_str(),
                    "tick": hit.tick,
                    "onset_tick": hit.onset_tick,
                    "residual_pa": hit.residual_pa,
                }));
            });
        }
        if let Some(n) = self.recording.as_mut() {
            n.write_frame(f);
        }
        if let Some(w) = self.csv.as_mut() {
            if let Err(e) = w.write_frame(f) {
                self.csv_err.get_or_insert(e);
            }
        }
    }

    /// After the last tick: the first CSV error, else the MCAP export finished (its report
    /// printed; removed if it failed), the CSV and the new recording closed. Returns the fault
    /// detector's findings.
    fn finish(self, a: &ReplayArgs, rec: &Recording) -> Result<FdlFindings> {
        if let Some(e) = self.csv_err {
            return Err(e.into());
        }
        if let (Some(x), Some(p)) = (self.mcap, &a.mcap) {
            let st = rec.status();
            let res = match self.mcap_err {
                Some(e) => Err(e),
                None => x.finish(st.truncated, st.bytes_ignored, None),
            };
            match res {
                Ok(r) => {
                    super::export::print_report(&r, &a.file, p);
                }
                Err(e) => {
                    // a half-written MCAP file has no summary: do not leave it behind
                    let _ = std::fs::remove_file(p);
                    return Err(e).with_context(|| format!("{}", p.display()));
                }
            }
        }
        if let Some(w) = self.csv {
            w.finish()?;
        }
        if let Some(n) = self.recording {
            n.finish()?;
        }
        let watched = self
            .fdl
            .as_ref()
            .map(|d| d.actuators().map(|(_, n)| n.to_string()).collect())
            .unwrap_or_default();
        Ok(FdlFindings {
            detections: self.detections,
            watched,
        })
    }
}

/// The `--csv` export of a re-simulation, of the actuators `chosen` (`None`: all).
fn resim_csv(
    a: &ReplayArgs,
    rec: &Recording,
    chosen: Option<&[usize]>,
    path: &Path,
) -> Result<CsvExport<BufWriter<File>>> {
    let w = BufWriter::new(create_output(path, &a.file, a.force)?);
    // re-simulation computes every actuator's feedback, also of those whose feedback the
    // recording left out: the CSV carries all of it
    let mut resimulated = rec.header().clone();
    for x in &mut resimulated.actuators {
        x.feedback_recorded = true;
    }
    Ok(CsvExport::for_actuators(
        w,
        &resimulated,
        chosen.map(<[usize]>::to_vec),
    )?)
}

/// The example fault detector of `--fdl` on every chosen actuator (`None`: all), each with
/// its own parameters from the recorded configuration (with `--set`).
fn resim_fdl(a: &ReplayArgs, rec: &Recording, chosen: Option<&[usize]>) -> Result<PlantFdl> {
    let h = rec.header();
    let cfg = HilConfig::from_text("<recorded configuration>", &h.config_toml, &a.sets)?;
    Ok(PlantFdl::new(
        cfg.actuators
            .iter()
            .enumerate()
            .filter(|(i, _)| chosen.is_none_or(|c| c.contains(i)))
            .map(|(i, x)| (i, x.name.as_str(), &x.params)),
        FdlSettings::default(),
        cfg.tick_s(),
    ))
}

/// The indices of the `--actuator` names (`None`: every actuator); an unknown name is an
/// error listing the recording's actuators.
fn chosen_actuators(a: &ReplayArgs, rec: &Recording) -> Result<Option<Vec<usize>>> {
    if a.actuators.is_empty() {
        return Ok(None);
    }
    let h = rec.header();
    let mut v = Vec::new();
    for n in &a.actuators {
        match h.actuator_index(n) {
            Some(i) => v.push(i),
            None => bail!(
                "--actuator {n:?}: {} has no such actuator ({})",
                a.file.display(),
                h.actuators
                    .iter()
                    .map(|x| ehas_hil::record::printable(&x.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
    v.sort_unstable();
    v.dedup();
    Ok(Some(v))
}

/// The `--mcap` export of a re-simulation: the header of its `--out` recording.
fn resim_mcap(
    a: &ReplayArgs,
    rec: &Recording,
    what_if: Option<&FaultSchedule>,
    path: &Path,
) -> Result<McapExport<BufWriter<File>>> {
    let mut header = resim_header(a, rec, what_if)?;
    // the frames keep the recorded time stamps: log them on the recording's clock
    header.start_monotonic_ns = rec.header().start_monotonic_ns;
    header.start_unix_s = rec.header().start_unix_s;
    // re-simulation computes every actuator's feedback: the export carries all of it
    for x in &mut header.actuators {
        x.feedback_recorded = true;
    }
    let out = super::export::create_mcap(path, &a.file)?;
    Ok(McapExport::new(
        out,
        &header,
        rec.format_version(),
        "re-simulation",
    )?)
}

/// The `--out` recording of a re-simulation: the recorded configuration (with `--set`) and
/// fault schedule (or the what-if one).
fn resim_recorder(
    a: &ReplayArgs,
    rec: &Recording,
    what_if: Option<&FaultSchedule>,
    path: &Path,
) -> Result<Recorder> {
    Ok(Recorder::create(path, &resim_header(a, rec, what_if)?)?)
}

/// The header of a re-simulation's outputs: the recorded configuration (with `--set`), fault
/// schedule (or the what-if one) and clock.
fn resim_header(
    a: &ReplayArgs,
    rec: &Recording,
    what_if: Option<&FaultSchedule>,
) -> Result<RecordingHeader> {
    let h = rec.header();
    let cfg = HilConfig::from_text("<recorded configuration>", &h.config_toml, &a.sets)?;
    let faults_toml = match what_if {
        Some(s) => s.to_toml(),
        None => h.faults_toml.clone(),
    };
    let header = RecordingHeader::new(
        &h.plant_mode,
        h.tick_ns,
        cfg.to_toml(),
        faults_toml,
        format!("re-simulation of {}", a.file.display()),
        h.actuators.clone(),
    );
    Ok(header)
}

/// How many ticks were re-simulated, and whether they match the recording: the plant's
/// feedback header and every actuator, and the model versions when they differ.
fn print_verdict(report: &replay::ResimReport) {
    println!(
        "re-simulated {} ticks of {} actuator{}{}",
        report.ticks,
        report.actuators.len(),
        if report.actuators.len() == 1 { "" } else { "s" },
        if report.truncated {
            " (file cut short: up to its last complete frame)"
        } else {
            ""
        }
    );
    let model_changed = report.model_note.is_some();
    match (&report.first_diff, report.as_recorded) {
        (None, true) => println!(
            "IDENTICAL: every feedback field of every tick matches the recording bit for bit"
        ),
        (None, false) => {
            let unseen: Vec<&str> = report
                .actuators
                .iter()
                .filter(|a| !a.feedback_recorded)
                .map(|a| a.name.as_str())
                .collect();
            if unseen.is_empty() {
                println!("identical to the recording despite the what-if");
            } else {
                // a what-if on an actuator whose feedback was not recorded has nothing to
                // differ from: say so instead of calling it identical
                println!(
                    "identical to the recording despite the what-if, for the actuators whose feedback is recorded; {} not recorded, so a change there cannot be compared (--csv writes its re-simulated feedback)",
                    unseen.join(", ")
                );
            }
        }
        (Some(d), _) => println!(
            "{}: first difference at tick {} in {} {}: recorded {} re-simulated {}",
            match (report.as_recorded, model_changed) {
                (false, _) => "what-if",
                (true, true) => "DIFFERENT (recorded by another model version, see below)",
                (true, false) => "DIFFERENT",
            },
            d.tick,
            d.actuator
                .as_deref()
                .map(|n| format!("actuator {n}"))
                .unwrap_or_else(|| "the plant's feedback header".to_string()),
            d.field,
            d.recorded,
            d.resimulated
        ),
    }
    if report.format_version >= 2 {
        match &report.plant_first_diff {
            None => println!("  plant           feedback header identical"),
            Some(d) => println!(
                "  plant           first difference at tick {} in {}: recorded {} re-simulated {}",
                d.tick, d.field, d.recorded, d.resimulated
            ),
        }
    }
    for v in &report.actuators {
        let name = ehas_hil::record::printable(&v.name);
        if !v.feedback_recorded {
            println!("  actuator {name}: feedback not recorded (its commands were re-simulated, nothing to compare)");
            continue;
        }
        match &v.first_diff {
            None => println!("  actuator {name}: identical"),
            Some(d) => println!(
                "  actuator {name}: first difference at tick {} in {}: recorded {} re-simulated {}; largest differences: position {:.6} mm, PH {:.4} bar, PR {:.4} bar",
                d.tick,
                d.field,
                d.recorded,
                d.resimulated,
                v.max_position_diff_m * 1e3,
                v.max_p_head_diff_pa * 1e-5,
                v.max_p_rod_diff_pa * 1e-5
            ),
        }
    }
    if let Some(note) = &report.model_note {
        if report.first_diff.is_some() {
            println!("model: {note}; the likely explanation of the difference");
        } else {
            println!("model: {note}; none of them shows in this run");
        }
    }
}

/// The fault detector's findings: one line each (or "no detection"), and the JSON file when
/// `--fdl FILE` named one.
fn report_fdl(
    detections: &[serde_json::Value],
    watched: &[String],
    samples: u64,
    path: &str,
    a: &ReplayArgs,
) -> Result<()> {
    println!("fdl: watching {}", watched.join(", "));
    for d in detections {
        println!(
            "fdl: {}: {} confirmed at tick {} (onset tick {}), residual {:.3} bar",
            d["actuator"].as_str().unwrap_or("?"),
            d["kind"].as_str().unwrap_or("?"),
            d["tick"],
            d["onset_tick"],
            d["residual_pa"].as_f64().unwrap_or(f64::NAN) * 1e-5
        );
    }
    if detections.is_empty() {
        println!("fdl: no detection");
    }
    if !path.is_empty() {
        let json = serde_json::json!({
            "actuators": watched,
            "detections": detections,
            "samples": samples,
        });
        let mut f = create_output(Path::new(path), &a.file, a.force)?;
        f.write_all(serde_json::to_string_pretty(&json)?.as_bytes())
            .with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}
