//! Record a live run, then replay it: bit-identical re-simulation, identical recordings of
//! the same inputs, fault changes while running, and damaged files at the command line.

mod common;

use std::process::Command;
use std::time::Duration;

use common::{wait_for, TestRig, PLANT};
use ehas_hil::record::Recording;
use ehas_hil::telemetry::tick::TickRecord;

const T: Duration = Duration::from_secs(30);

fn frames(path: &std::path::Path) -> Vec<TickRecord> {
    Recording::open(path)
        .expect("open")
        .read_all()
        .expect("frames")
}

/// Everything of a frame except its timings (wall-clock and CPU times, publish time).
fn untimed(r: &TickRecord) -> TickRecord {
    let mut r = *r;
    (r.deadline_ns, r.wake_ns, r.end_ns) = (0, 0, 0);
    (r.receive_ns, r.step_ns, r.publish_ns, r.cpu_ns) = (0, 0, 0, 0);
    r.feedback.publish_time_ns = 0;
    r
}

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(PLANT).args(args).output().expect("runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

/// A live recording with a controller, a fault schedule from the start and one change of it
/// while running.
fn record_live(rig: &TestRig) -> std::path::PathBuf {
    let rec = rig.dir.join("live.ehr");
    let rec_s = rec.display().to_string();
    let mut plant = rig.spawn_plant(
        "plant",
        &[],
        &[
            "--record",
            &rec_s,
            "--faults",
            "hil-config/faults/sensor-faults.toml",
        ],
    );
    let watch = rig.connect("rec-watch");
    let mut ctl = rig.spawn_controller("ctl", &["--repeat", "--max-feedback", "2500"]);
    wait_for(&watch, T, |f| f.tick > 500 && f.command_sequence > 0).expect("running");
    // change the faults while running: an internal leak replaces the sensor faults
    let mut sets = Vec::new();
    for s in rig.sets() {
        sets.push("--set".to_string());
        sets.push(s);
    }
    let mut args = vec!["faults".to_string()];
    args.extend(sets);
    args.extend([
        "apply".to_string(),
        "hil-config/faults/internal-leak.toml".to_string(),
    ]);
    let args_ref: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, text) = run(&args_ref);
    assert_eq!(code, 0, "{text}");
    let leak = wait_for(&watch, T, |f| {
        f.fault_mask & ehas_hil::faults::FAULT_INTERNAL_LEAKAGE != 0
    })
    .expect("the new schedule took effect");
    assert_eq!(
        leak.fault_mask & ehas_hil::faults::FAULT_SENSOR_MASK,
        0,
        "the old schedule is gone"
    );
    assert_eq!(
        ctl.wait(Duration::from_secs(60)),
        Some(0),
        "{}",
        ctl.stderr_text()
    );
    plant.signal(libc::SIGTERM);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    assert!(
        plant.stdout_text().contains("recorded "),
        "{}",
        plant.stdout_text()
    );
    rec
}

#[test]
fn record_then_replay() {
    let rig = TestRig::new("replay");
    let rec = record_live(&rig);
    let mut opened = Recording::open(&rec).expect("open");
    let live = opened.read_all().expect("frames");
    assert!(live.len() > 2500, "{} frames", live.len());
    let trailer = opened
        .status()
        .trailer
        .expect("a complete recording has its trailer");
    assert_eq!(
        trailer.frames,
        live.len() as u64,
        "the trailer counts tick frames only"
    );
    assert_eq!(
        opened.status().fault_changes_seen,
        1,
        "one schedule change recorded"
    );
    assert!(
        live.iter().any(|r| r.fault_swap),
        "the change is marked in the recording"
    );

    // inspect: one summary, the faults named
    let (code, text) = run(&["inspect", &rec.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("internal_leakage") && text.contains("lvdt"),
        "{text}"
    );

    // re-simulation with the recorded configuration: bit for bit, and says so
    let r1 = rig.dir.join("resim1.ehr");
    let r2 = rig.dir.join("resim2.ehr");
    for out in [&r1, &r2] {
        let (code, text) = run(&[
            "replay",
            &rec.display().to_string(),
            "--resimulate",
            "--out",
            &out.display().to_string(),
        ]);
        assert_eq!(code, 0, "{text}");
        assert!(text.contains("IDENTICAL"), "{text}");
    }
    // two recordings of the same inputs are identical, timing fields aside
    let (a, b) = (frames(&r1), frames(&r2));
    assert_eq!(a.len(), live.len());
    for ((x, y), l) in a.iter().zip(&b).zip(&live) {
        assert_eq!(untimed(x), untimed(y));
        assert_eq!(untimed(x).feedback, untimed(l).feedback);
    }

    // a what-if: another valve damping answers what the plant would have done
    let (code, text) = run(&[
        "replay",
        &rec.display().to_string(),
        "--resimulate",
        "--set",
        "valve.zeta=0.3",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("what-if: first difference at tick"), "{text}");

    // a truncated copy: inspect says so, replay runs up to the last complete frame
    let bytes = std::fs::read(&rec).expect("read");
    let cut = rig.dir.join("cut.ehr");
    std::fs::write(&cut, &bytes[..bytes.len() - 1000]).expect("write");
    let (code, text) = run(&["inspect", &cut.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(text.to_lowercase().contains("truncated"), "{text}");
    let (code, text) = run(&["replay", &cut.display().to_string(), "--resimulate"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("IDENTICAL") && text.contains("cut short"),
        "{text}"
    );

    // a corrupted byte in the middle and a wrong version: clear errors, no panic
    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x40;
    let bad_p = rig.dir.join("bad.ehr");
    std::fs::write(&bad_p, &bad).expect("write");
    let (code, text) = run(&["replay", &bad_p.display().to_string(), "--resimulate"]);
    assert_ne!(code, 0);
    assert!(
        text.contains("corrupt frame") && !text.contains("panicked"),
        "{text}"
    );
    let mut v = bytes;
    v[8] = 9; // format version
    let v_p = rig.dir.join("v9.ehr");
    std::fs::write(&v_p, &v).expect("write");
    let (code, text) = run(&["inspect", &v_p.display().to_string()]);
    assert_ne!(code, 0);
    assert!(
        text.contains("version") && !text.contains("panicked"),
        "{text}"
    );
}

#[test]
fn a_writer_that_falls_behind_drops_counted_frames_and_the_loop_keeps_its_tick() {
    let rig = TestRig::new("droprec");
    // a 16-record ring drained every 20 ms cannot hold 20 ticks: records are dropped, counted
    let rec = rig.dir.join("drops.ehr");
    let mut plant = rig.spawn_plant(
        "plant",
        &["telemetry.ring_capacity=16"],
        &["--record", &rec.display().to_string(), "--duration", "1s"],
    );
    let code = plant.wait(T);
    let out = plant.stdout_text();
    assert_eq!(code, Some(1), "dropped frames make the run exit 1: {out}");
    assert!(
        out.contains("dropped") && !out.contains(" 0 dropped"),
        "{out}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary"),
    )
    .expect("json");
    let dropped = summary["records_dropped"].as_u64().unwrap_or(0);
    let ticks = summary["ticks"].as_u64().unwrap_or(0);
    assert!(
        dropped > 0 && ticks > 800,
        "the loop kept its tick: {summary}"
    );
    // the file reads to its end; the missing ticks are visible; re-simulation says why it stops
    let (code, text) = run(&["inspect", &rec.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains(&format!("{dropped} records upstream")),
        "{text}"
    );
    let (code, text) = run(&["replay", &rec.display().to_string(), "--resimulate"]);
    assert_ne!(code, 0);
    assert!(text.contains("frames dropped while recording"), "{text}");
}
