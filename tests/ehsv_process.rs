//! The flapper-nozzle servovalve (seed 004) in the real-time server as separate processes: a
//! gt-fuel actuator with it runs in `run` in shadow mode with the EHSV wear faults scheduled,
//! closed loop with the example controller, and its recording replays bit for bit; thesis
//! mode and use (A) each pass a short soak (loose timing limits: this checks the plumbing, not
//! this machine's timing).

mod common;

use std::process::Command;
use std::time::Duration;

use common::{loosen_soak, soak_passes, TestRig, PLANT};

const T: Duration = Duration::from_secs(60);

fn output(args: &[&str]) -> (i32, String) {
    let out = Command::new(PLANT).args(args).output().expect("runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

#[test]
fn ehsv_actuator_runs_in_shadow_mode_with_wear_faults_and_replays_bit_for_bit() {
    let rig = TestRig::new("ehsv-run");
    let rec = rig.dir.join("live.ehr");
    let rec_s = rec.display().to_string();
    let set = "hil-config/gt-fuel-ehsv.toml";
    let mut plant = rig.spawn_plant(
        "plant",
        &[],
        &[
            "-c",
            set,
            "-m",
            "shadow",
            "--duration",
            "4s",
            "--record",
            &rec_s,
            "--faults",
            "hil-config/faults/ehsv-wear.toml",
        ],
    );
    let mut ctl = rig.spawn_controller("ctl", &["-c", set, "--repeat", "--idle-exit-s", "2"]);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    let _ = ctl.wait(T);
    let (code, text) = output(&["inspect", &rec_s]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("flapper_nozzle valve") && text.contains("mode shadow"),
        "{text}"
    );
    assert!(
        text.contains("pilot_contamination"),
        "the wear fault acted: {text}"
    );
    assert!(
        !text.contains("commands       0 applied"),
        "closed loop: {text}"
    );
    let out = rig.dir.join("resim.ehr").display().to_string();
    let (code, text) = output(&["replay", &rec_s, "--resimulate", "--out", &out]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("IDENTICAL"), "{text}");
    // a what-if on the EHSV's own key differs
    let (code, text) = output(&[
        "replay",
        &rec_s,
        "--resimulate",
        "--set",
        "ehsv.spool_fs_n=0.15",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("what-if: first difference at tick"), "{text}");
}

#[test]
fn both_uses_pass_a_short_soak() {
    for (tag, set, model) in [
        ("use-a", "hil-config/gt-fuel-ehsv.toml", "shadow"),
        ("thesis", "hil-config/ehsv-thesis.toml", "reference"),
    ] {
        let rig = TestRig::new(&format!("ehsv-soak-{tag}"));
        let mut cmd = Command::new(PLANT);
        cmd.args(["soak", "-c", set, "-m", model, "--duration", "3s", "--out"])
            .arg(&rig.dir)
            .args(["--set", &rig.sets()[0]]);
        let (_, r) = soak_passes(tag, loosen_soak(&mut cmd), &rig.dir);
        assert_eq!(r["pass"], true, "{tag}: {r}");
        assert!(
            r["plant"]["ticks"].as_u64().unwrap_or(0) > 1000,
            "{tag}: {r}"
        );
    }
}
