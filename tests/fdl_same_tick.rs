//! An injected internal leak is flagged by the example fault detector live, in playback and
//! in re-simulation, at the same tick.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use common::{wait_for, TestRig, PLANT};

const FDL: &str = env!("CARGO_BIN_EXE_ehas-hil-fdl");

fn leak_tick(json_path: &std::path::Path) -> (u64, u64) {
    let text = std::fs::read_to_string(json_path)
        .unwrap_or_else(|e| panic!("{}: {e}", json_path.display()));
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let d = v["detections"]
        .as_array()
        .and_then(|a| a.iter().find(|d| d["kind"] == "internal_leakage"))
        .unwrap_or_else(|| {
            panic!(
                "no internal_leakage detection in {}: {text}",
                json_path.display()
            )
        });
    (
        d["tick"].as_u64().expect("tick"),
        d["onset_tick"].as_u64().expect("onset"),
    )
}

fn fdl(rig: &TestRig, tag: &str, extra: &[&str]) -> std::process::Child {
    let mut cmd = Command::new(FDL);
    for s in rig.sets() {
        cmd.args(["--set", &s]);
    }
    cmd.args([
        "--node-name",
        &format!("fdl-{tag}"),
        "--idle-exit-s",
        "3",
        "--out",
    ])
    .arg(rig.dir.join(format!("{tag}.json")))
    .args(extra)
    .stdin(Stdio::null())
    .stdout(std::fs::File::create(rig.dir.join(format!("{tag}.fdl.out"))).expect("file"))
    .stderr(std::fs::File::create(rig.dir.join(format!("{tag}.fdl.err"))).expect("file"));
    cmd.spawn().expect("spawn fdl")
}

fn wait_child(c: &mut std::process::Child, what: &str) {
    let st = c.wait().expect("wait");
    assert!(st.success(), "{what} failed: {st}");
}

#[test]
fn leak_is_flagged_at_the_same_tick_live_in_playback_and_in_resimulation() {
    let rig = TestRig::new("fdltick");
    // the leak starts at 2.0 s, while the piston rests at 10 mm; the 10 -> 30 mm step at 2.5 s
    // moves it and the detector confirms the leak then
    let faults = rig.dir.join("leak.toml");
    std::fs::write(
        &faults,
        "[[fault]]\nkind = \"internal_leakage\"\nat_s = 2.0\nmagnitude = 5.0e-12\n",
    )
    .expect("write");
    let rec = rig.dir.join("live.ehr");

    // live
    let mut plant = rig.spawn_plant(
        "plant",
        &[],
        &[
            "--record",
            &rec.display().to_string(),
            "--faults",
            &faults.display().to_string(),
        ],
    );
    let watch = rig.connect("fdltick-watch");
    wait_for(&watch, Duration::from_secs(20), |_| true).expect("plant up");
    let mut live = fdl(&rig, "live", &[]);
    let mut ctl = rig.spawn_controller(
        "ctl",
        &[
            "--scenario",
            "hil-config/scenarios/demo-steps.toml",
            "--max-feedback",
            "3300",
        ],
    );
    assert_eq!(
        ctl.wait(Duration::from_secs(60)),
        Some(0),
        "{}",
        ctl.stderr_text()
    );
    plant.signal(libc::SIGTERM);
    assert_eq!(
        plant.wait(Duration::from_secs(30)),
        Some(0),
        "{}",
        plant.stderr_text()
    );
    wait_child(&mut live, "live fdl");
    let (t_live, onset_live) = leak_tick(&rig.dir.join("live.json"));
    assert!(
        t_live > 2000,
        "detected after the onset at tick 2000: {t_live}"
    );

    // playback, in lockstep with the detector's acknowledgements
    let player = Command::new(PLANT)
        .args([
            "replay",
            &rec.display().to_string(),
            "--playback",
            "--lockstep",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("player");
    let mut pb = fdl(&rig, "playback", &["--ack"]);
    let out = player.wait_with_output().expect("player");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    wait_child(&mut pb, "playback fdl");
    let (t_pb, onset_pb) = leak_tick(&rig.dir.join("playback.json"));

    // re-simulation, with the same detector on the re-simulated feedback
    let resim_json = rig.dir.join("resim.json");
    let out = Command::new(PLANT)
        .args([
            "replay",
            &rec.display().to_string(),
            "--resimulate",
            "--fdl",
        ])
        .arg(&resim_json)
        .output()
        .expect("resimulate");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("IDENTICAL"), "{text}");
    let (t_rs, onset_rs) = leak_tick(&resim_json);

    assert_eq!((t_live, onset_live), (t_pb, onset_pb), "live vs playback");
    assert_eq!(
        (t_live, onset_live),
        (t_rs, onset_rs),
        "live vs re-simulation"
    );
}
