//! The example fault detector on every actuator of a three-actuator plant: an internal leak
//! injected on one actuator (fmv) is flagged on that actuator only, at the same tick live, in
//! re-simulation of the recording (bit-identical for the plant and each actuator) and in
//! playback of the chosen actuators.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use common::{TestRig, PLANT};

const FDL: &str = env!("CARGO_BIN_EXE_ehas-hil-fdl");
const RIG: &str = "hil-config/rigs/three-actuators.toml";

/// (actuator, kind, tick, onset tick) of every detection in a JSON report.
fn detections(json_path: &std::path::Path) -> Vec<(String, String, u64, u64)> {
    let text = std::fs::read_to_string(json_path)
        .unwrap_or_else(|e| panic!("{}: {e}", json_path.display()));
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["detections"]
        .as_array()
        .expect("detections")
        .iter()
        .map(|d| {
            (
                d["actuator"].as_str().expect("actuator").to_string(),
                d["kind"].as_str().expect("kind").to_string(),
                d["tick"].as_u64().expect("tick"),
                d["onset_tick"].as_u64().expect("onset"),
            )
        })
        .collect()
}

fn fdl(rig: &TestRig, tag: &str, extra: &[&str]) -> std::process::Child {
    let mut cmd = Command::new(FDL);
    cmd.args(["-c", RIG]);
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
fn a_leak_on_one_actuator_is_flagged_on_it_only_live_in_resimulation_and_in_playback() {
    let rig = TestRig::new("fdlplant");
    // the leak on fmv starts at 2.0 s, while the pistons rest; the step at 2.5 s moves them
    let faults = rig.dir.join("leak.toml");
    std::fs::write(
        &faults,
        "[[fault]]\nactuator = \"fmv\"\nkind = \"internal_leakage\"\nat_s = 2.0\nmagnitude = 5.0e-12\n",
    )
    .expect("write");
    let rec = rig.dir.join("live.ehr");
    let rec_s = rec.display().to_string();

    // live: the detector on every actuator of the plant
    let mut plant = rig.spawn_plant(
        "plant",
        &[],
        &[
            "-c",
            RIG,
            "--record",
            &rec_s,
            "--faults",
            &faults.display().to_string(),
        ],
    );
    let mut live = fdl(&rig, "live", &[]);
    let mut ctl = rig.spawn_controller(
        "ctl",
        &[
            "-c",
            RIG,
            "--scenario",
            "hil-config/scenarios/demo-steps.toml",
            "--max-feedback",
            "3300",
        ],
    );
    assert_eq!(
        ctl.wait(Duration::from_secs(90)),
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
    let live_d = detections(&rig.dir.join("live.json"));
    assert_eq!(live_d.len(), 1, "only the leaking actuator: {live_d:?}");
    let (who, kind, t_live, onset_live) = live_d[0].clone();
    assert_eq!((who.as_str(), kind.as_str()), ("fmv", "internal_leakage"));
    assert!(t_live > 2000, "after the onset at tick 2000: {t_live}");

    // re-simulation: bit for bit for the plant and each actuator, the same detection
    let resim_json = rig.dir.join("resim.json");
    let out = Command::new(PLANT)
        .args(["replay", &rec_s, "--resimulate", "--fdl"])
        .arg(&resim_json)
        .output()
        .expect("resimulate");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    for line in [
        "of 3 actuators",
        "IDENTICAL",
        "plant           feedback header identical",
        "actuator fmv: identical",
        "actuator vsv: identical",
        "actuator rudder: identical",
        "fdl: watching fmv, vsv, rudder",
    ] {
        assert!(text.contains(line), "{line}: {text}");
    }
    assert_eq!(detections(&resim_json), live_d, "live vs re-simulation");

    // playback of two of the actuators, in lockstep with the detector watching those two
    let player = Command::new(PLANT)
        .args([
            "replay",
            &rec_s,
            "--playback",
            "--lockstep",
            "--actuator",
            "fmv,rudder",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("player");
    let mut pb = fdl(&rig, "playback", &["--ack", "--actuator", "fmv,rudder"]);
    let out = player.wait_with_output().expect("player");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("(actuators fmv, rudder)"),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    wait_child(&mut pb, "playback fdl");
    assert_eq!(
        detections(&rig.dir.join("playback.json")),
        vec![(who, kind, t_live, onset_live)],
        "live vs playback"
    );
}
