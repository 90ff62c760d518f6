//! Issue 15 part 1: recordings as MCAP (`ehas-hil export --mcap`, `replay --resimulate
//! --mcap`). The files are read back with the `mcap` crate (counts per channel against the
//! recording's frames, message fields against their schemas, metadata and attachments) and
//! with Python's `mcap` and `jsonschema` packages (tools/mcap_check.py: every message
//! validated against its schema, every value equal to `inspect --csv`). The Python tests
//! provision a virtualenv under target/ from tools/requirements.txt when it is missing (PyPI
//! must be reachable the first time).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{TestRig, PLANT};
use ehas_hil::record::{Recorder, Recording};

const GOLDEN_F2: &str = "tests/golden/recordings/format2-fault-change.ehr";
const GOLDEN_SUBSET: &str = "tests/golden/recordings/format2-subset.ehr";
const GOLDEN_F1: &str = "tests/golden/recordings/format1-fault-change.ehr";
/// Format 3 (ABI 3: the lever input, PWM phase, valve openings and rod position).
const GOLDEN_F3: &str = "tests/golden/recordings/format3-noise.ehr";
/// Format 3 made by this model version (5): re-simulates bit for bit.
const GOLDEN_M5: &str = "tests/golden/recordings/format3-model5-noise.ehr";
/// The subset recording (vsv's feedback left out) of model version 5.
const GOLDEN_M5_SUBSET: &str = "tests/golden/recordings/format3-model5-subset.ehr";
/// A fault change (an internal leak on fmv from tick 7) of model version 5.
const GOLDEN_M5_FAULTS: &str = "tests/golden/recordings/format3-model5-fault-change.ehr";

/// Runs the binary: exit code, stdout, stderr.
fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(PLANT).args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn export(rec: &Path, out: &Path) -> (i32, String, String) {
    run(&["export", &s(rec), "--mcap", &s(out)])
}

/// Every message of an MCAP file, read with the `mcap` crate: (topic, log time, JSON).
fn messages(bytes: &[u8]) -> Vec<(String, u64, serde_json::Value)> {
    mcap::MessageStream::new(bytes)
        .expect("an MCAP file")
        .map(|m| {
            let m = m.expect("a message");
            assert_eq!(m.channel.message_encoding, "json");
            let v = serde_json::from_slice(&m.data).expect("JSON");
            (m.channel.topic.clone(), m.log_time, v)
        })
        .collect()
}

/// The schema of every topic, decoded: topic -> (schema name, JSON schema).
fn schemas(bytes: &[u8]) -> BTreeMap<String, (String, serde_json::Value)> {
    let summary = mcap::Summary::read(bytes)
        .expect("readable")
        .expect("a summary section");
    summary
        .channels
        .values()
        .map(|c| {
            let sc = c.schema.as_ref().expect("every channel has a schema");
            assert_eq!(sc.encoding, "jsonschema", "{}", c.topic);
            let v: serde_json::Value = serde_json::from_slice(&sc.data).expect("schema is JSON");
            (c.topic.clone(), (sc.name.clone(), v))
        })
        .collect()
}

/// The ticks of a recording's frames and its fault changes.
fn recording_ticks(path: &Path) -> (Vec<u64>, u64, Recording) {
    let mut r = Recording::open(Path::new(path)).expect("open");
    let mut ticks = Vec::new();
    let mut changes = 0;
    while let Some(f) = r.next_tick() {
        match f {
            Ok(f) => ticks.push(f.plant.feedback.tick),
            Err(_) => break,
        }
        changes += r.take_fault_changes().len() as u64;
    }
    changes += r.take_fault_changes().len() as u64;
    (ticks, changes, r)
}

/// A message's properties are exactly its schema's, each of the schema's type.
fn check_against_schema(topic: &str, m: &serde_json::Value, schema: &serde_json::Value) {
    let props = schema["properties"].as_object().expect("properties");
    let obj = m.as_object().expect("an object");
    let mut keys: Vec<&String> = obj.keys().collect();
    let mut want: Vec<&String> = props.keys().collect();
    keys.sort();
    want.sort();
    assert_eq!(
        keys, want,
        "{topic}: message fields against schema properties"
    );
    for (k, v) in obj {
        let ty = &props[k]["type"];
        let ok = match ty.as_str() {
            Some("integer") => v.is_u64() || v.is_i64(),
            Some("string") => v.is_string(),
            _ => v.is_number() || v.is_null(), // ["number", "null"]
        };
        assert!(ok, "{topic}.{k} = {v} is not of type {ty}");
    }
}

/// Counts per channel equal the recording's frames (the feedback channels only where the
/// feedback is recorded), the fault changes are on `/faults`, every message matches its
/// schema, the ticks are the recording's in order, log times follow the recording's clock, and
/// the configuration and fault schedule are there as metadata and attachments.
#[test]
fn an_export_has_one_message_per_frame_and_channel() {
    let rig = TestRig::new("mcap-counts");
    for golden in [GOLDEN_F3, GOLDEN_F2, GOLDEN_SUBSET, GOLDEN_F1] {
        let out = rig.dir.join(
            Path::new(golden)
                .with_extension("mcap")
                .file_name()
                .unwrap(),
        );
        let (code, stdout, stderr) = export(Path::new(golden), &out);
        assert_eq!(code, 0, "{golden}: {stdout}{stderr}");
        assert!(stderr.is_empty(), "{stderr}");
        let (ticks, changes, rec) = recording_ticks(Path::new(golden));
        let h = rec.header().clone();
        let bytes = std::fs::read(&out).expect("read");
        let msgs = messages(&bytes);
        let sch = schemas(&bytes);
        let mut per_topic: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
        for (topic, _, m) in &msgs {
            check_against_schema(topic, m, &sch[topic.as_str()].1);
            per_topic
                .entry(topic)
                .or_default()
                .push(m["tick"].as_u64().expect("tick"));
        }
        let mut expected = vec!["/timing", "/command", "/feedback"];
        let names: Vec<String> = h.actuators.iter().map(|a| a.name.clone()).collect();
        let cmd: Vec<String> = names
            .iter()
            .map(|n| format!("/actuators/{n}/command"))
            .collect();
        let fb: Vec<String> = h
            .actuators
            .iter()
            .filter(|a| a.feedback_recorded)
            .map(|a| format!("/actuators/{}/feedback", a.name))
            .collect();
        expected.extend(cmd.iter().map(String::as_str));
        expected.extend(fb.iter().map(String::as_str));
        for t in &expected {
            assert_eq!(per_topic.get(t), Some(&ticks), "{golden}: {t}");
        }
        assert_eq!(
            per_topic.get("/faults").map_or(0, |v| v.len() as u64),
            changes,
            "{golden}: fault changes"
        );
        assert_eq!(
            changes > 0,
            golden != GOLDEN_SUBSET && golden != GOLDEN_F3,
            "{golden}: fault changes"
        );
        assert_eq!(
            per_topic.len(),
            expected.len() + usize::from(changes > 0),
            "{golden}: {:?}",
            per_topic.keys()
        );
        // a subset recording has no feedback channel for the actuator left out
        if golden == GOLDEN_SUBSET {
            assert!(!per_topic.contains_key("/actuators/vsv/feedback"));
        }
        // ABI 3's fields are in the messages, as layout.rs has them (the rod position is
        // recorded as it was, noise-free)
        if golden == GOLDEN_F3 {
            let fb = msgs
                .iter()
                .find(|(t, _, m)| t == "/actuators/rudder/feedback" && m["tick"] == 100)
                .expect("rudder feedback");
            assert!(fb.2["rod_position_m"].as_f64().expect("rod position") > 0.0);
            assert!(fb.2["valve_opening_1"].is_number(), "{}", fb.2);
            let cmd = msgs
                .iter()
                .find(|(t, _, m)| t == "/actuators/rudder/command" && m["tick"] == 100)
                .expect("rudder command");
            assert!(cmd.2["lever_input_m"].is_number(), "{}", cmd.2);
            assert!(cmd.2["pwm_phase"].is_number(), "{}", cmd.2);
        }
        // log times: the recording's clock (deadline) on Unix time from its start
        let first = msgs
            .iter()
            .find(|(t, _, _)| t == "/timing")
            .expect("timing");
        let want = (h.start_unix_s * 1e9) as u64
            + first.2["deadline_ns"]
                .as_u64()
                .expect("deadline")
                .saturating_sub(h.start_monotonic_ns);
        assert_eq!(first.1, want, "{golden}: log time of the first tick");
        let times: Vec<u64> = msgs
            .iter()
            .filter(|(t, _, _)| t == "/timing")
            .map(|x| x.1)
            .collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{golden}");
        check_metadata(&bytes, &h, ticks.len() as u64);
    }
}

fn check_metadata(bytes: &[u8], h: &ehas_hil::record::RecordingHeader, frames: u64) {
    let summary = mcap::Summary::read(bytes).expect("read").expect("summary");
    let meta: BTreeMap<String, BTreeMap<String, String>> = summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(bytes, i).expect("metadata");
            (m.name, m.metadata)
        })
        .collect();
    assert_eq!(meta["configuration"]["config_toml"], h.config_toml);
    assert_eq!(meta["configuration"]["faults_toml"], h.faults_toml);
    assert_eq!(meta["recording"]["plant_mode"], h.plant_mode);
    assert_eq!(meta["recording"]["tick_ns"], h.tick_ns.to_string());
    assert_eq!(meta["export"]["frames"], frames.to_string());
    assert_eq!(meta["export"]["truncated"], "false");
    let att: BTreeMap<String, Vec<u8>> = summary
        .attachment_indexes
        .iter()
        .map(|i| {
            let a = mcap::read::attachment(bytes, i).expect("attachment");
            (a.name, a.data.into_owned())
        })
        .collect();
    assert_eq!(att["config.toml"], h.config_toml.as_bytes());
    if h.faults_toml.trim().is_empty() {
        assert!(!att.contains_key("faults.toml"));
    } else {
        assert_eq!(att["faults.toml"], h.faults_toml.as_bytes());
    }
}

/// The output is never overwritten (a one-line error, the file untouched), nor the input.
#[test]
fn an_existing_file_is_never_overwritten() {
    let rig = TestRig::new("mcap-exists");
    let out = rig.dir.join("taken.mcap");
    std::fs::write(&out, b"keep me").expect("write");
    let (code, _, stderr) = export(Path::new(GOLDEN_F2), &out);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("exists already"), "{stderr}");
    assert_eq!(std::fs::read(&out).expect("read"), b"keep me");
    let (code, _, stderr) = run(&["replay", GOLDEN_F2, "--resimulate", "--mcap", &s(&out)]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("exists already"), "{stderr}");
    assert_eq!(std::fs::read(&out).expect("read"), b"keep me");
    let copy = rig.dir.join("in.ehr");
    std::fs::copy(GOLDEN_F2, &copy).expect("copy");
    let (code, _, stderr) = export(&copy, &copy);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(
        std::fs::read(&copy).expect("read"),
        std::fs::read(GOLDEN_F2).expect("read")
    );
}

fn count(bytes: &[u8], topic: &str) -> usize {
    messages(bytes)
        .iter()
        .filter(|(t, _, _)| t == topic)
        .count()
}

/// A file cut inside a frame exports its complete frames, says so on stderr and exits 0 (a
/// crash cuts files, as `inspect` has it); a damaged frame exports the frames before it and
/// exits 1.
#[test]
fn a_cut_or_damaged_input_exports_up_to_its_last_good_frame() {
    let rig = TestRig::new("mcap-cut");
    let bytes = std::fs::read(GOLDEN_F3).expect("read");
    let frame = Recording::open(Path::new(GOLDEN_F3))
        .expect("open")
        .header()
        .tick_frame_bytes();
    // cut in the middle of the 101st frame from the end
    let cut = rig.dir.join("cut.ehr");
    std::fs::write(&cut, &bytes[..bytes.len() - 100 * frame - frame / 2]).expect("write");
    let (ticks, _, _) = recording_ticks(&cut);
    assert!(ticks.len() > 100);
    let out = rig.dir.join("cut.mcap");
    let (code, stdout, stderr) = export(&cut, &out);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stderr.contains("cut short"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    let m = std::fs::read(&out).expect("read");
    assert_eq!(count(&m, "/timing"), ticks.len());
    assert_eq!(count(&m, "/actuators/vsv/feedback"), ticks.len());

    // a bit flipped in the payload of frame 50 (its crc no longer matches)
    let r = Recording::open(Path::new(GOLDEN_F3)).expect("open");
    let start = r.status().bytes_read as usize;
    let bad = rig.dir.join("bad.ehr");
    let mut b = bytes.clone();
    let at = start + 50 * frame + 8 + 20;
    // (frame 50 is the 51st tick frame: the file has no fault change frame before it)
    b[at] ^= 0x10;
    std::fs::write(&bad, &b).expect("write");
    let out = rig.dir.join("bad.mcap");
    let (code, stdout, stderr) = export(&bad, &out);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(stderr.contains("corrupt frame 50"), "{stderr}");
    let m = std::fs::read(&out).expect("read");
    assert_eq!(count(&m, "/timing"), 50);
    assert_eq!(count(&m, "/actuators/rudder/command"), 50);
}

/// A copy of `from` with its header's plant mode set to `mode` (frames and fault changes
/// unchanged; shadow mode runs the simplified model as the plant, so a re-simulation of a
/// simplified recording in shadow mode is still identical).
fn with_mode(from: &Path, to: &Path, mode: &str) {
    let mut r = Recording::open(from).expect("open");
    let mut h = r.header().clone();
    h.plant_mode = mode.into();
    let mut w = Recorder::create(to, &h).expect("create");
    while let Some(f) = r.next_tick() {
        let f = f.expect("frame");
        for (at, toml) in r.take_fault_changes() {
            w.write_fault_change(at, &toml);
        }
        w.write_frame(&f);
    }
    w.finish().expect("finish");
}

/// `replay --resimulate --mcap`: every actuator's feedback (also where the recording left it
/// out), the fault change, and in shadow mode one shadow channel per actuator, a message per
/// tick; the re-simulation itself is still identical.
#[test]
fn resimulation_exports_feedback_faults_and_shadow() {
    let rig = TestRig::new("mcap-resim");
    // (format 3: a format-2 file copied into format 3 keeps its feedback's ABI 2 version, which
    // a re-simulation on ABI 3 does not reproduce)
    let shadow = rig.dir.join("shadow.ehr");
    with_mode(Path::new(GOLDEN_M5), &shadow, "shadow");
    let out = rig.dir.join("resim.mcap");
    let (code, stdout, stderr) = run(&["replay", &s(&shadow), "--resimulate", "--mcap", &s(&out)]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("IDENTICAL"), "{stdout}");
    let (ticks, changes, _) = recording_ticks(&shadow);
    let bytes = std::fs::read(&out).expect("read");
    let sch = schemas(&bytes);
    let msgs = messages(&bytes);
    for n in ["fmv", "vsv", "rudder"] {
        for stream in ["command", "feedback", "shadow"] {
            let t = format!("/actuators/{n}/{stream}");
            let got: Vec<u64> = msgs
                .iter()
                .filter(|(x, _, _)| *x == t)
                .map(|(_, _, m)| m["tick"].as_u64().expect("tick"))
                .collect();
            assert_eq!(got, ticks, "{t}");
        }
    }
    assert_eq!(count(&bytes, "/faults") as u64, changes);
    for (topic, _, m) in &msgs {
        check_against_schema(topic, m, &sch[topic.as_str()].1);
    }
    // the shadow entries are the re-simulated ones: simplified = feedback's model position
    let fb = msgs
        .iter()
        .find(|(t, _, m)| t == "/actuators/fmv/feedback" && m["tick"] == 200)
        .expect("feedback");
    let sh = msgs
        .iter()
        .find(|(t, _, m)| t == "/actuators/fmv/shadow" && m["tick"] == 200)
        .expect("shadow");
    assert!(sh.2["reference_position_m"].as_f64().expect("f64") > 0.0);
    assert!(
        fb.2["position_m"].as_f64().is_some() && sh.2["simplified_position_m"].as_f64().is_some()
    );
    // the fault change of a recording, re-simulated as it is
    let out = rig.dir.join("faults.mcap");
    let (code, stdout, stderr) = run(&[
        "replay",
        GOLDEN_M5_FAULTS,
        "--resimulate",
        "--mcap",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("IDENTICAL"), "{stdout}");
    let (_, changes, _) = recording_ticks(Path::new(GOLDEN_M5_FAULTS));
    assert_eq!(changes, 1);
    assert_eq!(count(&std::fs::read(&out).expect("read"), "/faults"), 1);
    // a subset recording re-simulates every actuator's feedback, so all three are exported
    let out = rig.dir.join("subset.mcap");
    let (code, stdout, stderr) = run(&[
        "replay",
        GOLDEN_M5_SUBSET,
        "--resimulate",
        "--mcap",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let bytes = std::fs::read(&out).expect("read");
    let (ticks, _, _) = recording_ticks(Path::new(GOLDEN_M5_SUBSET));
    assert_eq!(count(&bytes, "/actuators/vsv/feedback"), ticks.len());
    assert_eq!(count(&bytes, "/actuators/vsv/shadow"), 0);
}

/// The tests with Python run one at a time (one provisions the venv while the other waits).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A virtualenv with tools/requirements.txt installed (made on first use).
fn python() -> PathBuf {
    common::python_venv(
        "py-venv-mcap",
        "tools/requirements.txt",
        "import mcap, jsonschema",
    )
}

/// tools/mcap_check.py on `mcap` (against `csv` if given): exit code and its JSON.
fn py_check(py: &Path, mcap: &Path, csv: Option<&Path>) -> (i32, serde_json::Value) {
    let mut c = Command::new(py);
    c.arg("tools/mcap_check.py").arg(mcap);
    if let Some(csv) = csv {
        c.arg("--csv").arg(csv);
    }
    let out = c.output().expect("python");
    let text = String::from_utf8_lossy(&out.stdout);
    let v = serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("{e}: {text}\n{}", String::from_utf8_lossy(&out.stderr)));
    (out.status.code().unwrap_or(-1), v)
}

/// Python's `mcap` reads what the crate wrote: per channel one message per frame, every
/// message valid against its JSON schema (`jsonschema`, draft 7), every value of `inspect
/// --csv` equal to the message's, exactly; the configuration as metadata and attachment.
#[test]
fn python_reads_the_export_and_its_values_equal_inspect_csv() {
    let _serial = one_at_a_time();
    let py = python();
    let rig = TestRig::new("mcap-python");
    for golden in [GOLDEN_F3, GOLDEN_F2, GOLDEN_SUBSET, GOLDEN_F1] {
        let stem = Path::new(golden).file_stem().unwrap().to_string_lossy();
        let out = rig.dir.join(format!("{stem}.mcap"));
        let csv = rig.dir.join(format!("{stem}.csv"));
        assert_eq!(export(Path::new(golden), &out).0, 0);
        let (code, o, e) = run(&["inspect", golden, "--csv", &s(&csv)]);
        assert_eq!(code, 0, "{o}{e}");
        let (code, v) = py_check(&py, &out, Some(&csv));
        assert_eq!(code, 0, "{golden}: {v}");
        assert_eq!(v["invalid"], serde_json::json!([]), "{golden}");
        assert_eq!(v["mismatches"], serde_json::json!([]), "{golden}");
        let (ticks, _, rec) = recording_ticks(Path::new(golden));
        let h = rec.header();
        assert_eq!(v["messages"]["/timing"], ticks.len() as u64);
        for a in &h.actuators {
            let t = format!("/actuators/{}/command", a.name);
            assert_eq!(v["messages"][&t], ticks.len() as u64, "{t}");
        }
        // every CSV cell but the keys and the derived stale flag was compared
        let mut r = csv::Reader::from_path(&csv).expect("csv");
        let names = r.headers().expect("header").clone();
        let mut cells = 0u64;
        for row in r.records() {
            let row = row.expect("row");
            cells += row
                .iter()
                .zip(&names)
                .filter(|(c, n)| !c.is_empty() && !["tick", "actuator", "stale"].contains(n))
                .count() as u64;
        }
        assert!(cells > 10_000, "{cells}");
        assert_eq!(v["compared"], cells, "{golden}");
        assert_eq!(v["metadata"]["configuration"]["config_toml"], h.config_toml);
        assert_eq!(v["attachments"]["config.toml"], h.config_toml);
    }
    // the check can fail: another recording's CSV does not match
    let other = rig.dir.join("format2-subset.csv");
    let (code, v) = py_check(
        &py,
        &rig.dir.join("format2-fault-change.mcap"),
        Some(&other),
    );
    assert_eq!(code, 1, "{v}");
    assert_ne!(v["mismatches"], serde_json::json!([]));
}

/// The re-simulation's MCAP against its own `--csv` (the same frames), shadow channels
/// validated against their schema by Python.
#[test]
fn python_reads_a_resimulation_with_shadow() {
    let _serial = one_at_a_time();
    let py = python();
    let rig = TestRig::new("mcap-python-resim");
    let shadow = rig.dir.join("shadow.ehr");
    with_mode(Path::new(GOLDEN_M5), &shadow, "shadow");
    let out = rig.dir.join("resim.mcap");
    let csv = rig.dir.join("resim.csv");
    let (code, o, e) = run(&[
        "replay",
        &s(&shadow),
        "--resimulate",
        "--mcap",
        &s(&out),
        "--csv",
        &s(&csv),
    ]);
    assert_eq!(code, 0, "{o}{e}");
    let (code, v) = py_check(&py, &out, Some(&csv));
    assert_eq!(code, 0, "{v}");
    let (ticks, _, _) = recording_ticks(&shadow);
    assert_eq!(
        v["messages"]["/actuators/rudder/shadow"],
        ticks.len() as u64
    );
    assert_eq!(
        v["schemas"]["/actuators/rudder/shadow"],
        "ehas_hil.ShadowEntry"
    );
    assert_eq!(v["metadata"]["recording"]["source"], "re-simulation");
}
