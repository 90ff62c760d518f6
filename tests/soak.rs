//! `soak` and `demo` run the plant and the controller as two processes and report.

use std::process::Command;

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

fn prefix(name: &str) -> String {
    format!("ipc.service_prefix=\"test/{name}-{}\"", std::process::id())
}

#[test]
fn soak_reports_and_exits_by_its_thresholds() {
    let dir = std::env::temp_dir().join(format!("ehas-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // generous limits: this checks the plumbing, not this machine's timing
    let loose = [
        "soak.max_compute_overruns=1000000",
        "soak.max_late_wakeup_pct=100",
        "soak.max_wakeup_p99_us=1e9",
        "soak.max_round_trip_p99_us=1e9",
        "soak.max_tracking_rms_mm=1000",
    ];
    let mut cmd = Command::new(PLANT);
    cmd.args(["soak", "--duration", "3s", "--out"])
        .arg(&dir)
        .args(["--set", &prefix("soak")]);
    for l in loose {
        cmd.args(["--set", l]);
    }
    let out = cmd.output().expect("soak runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("soak.json")).expect("soak.json"))
            .expect("json");
    assert_eq!(r["pass"], true);
    assert!(r["plant"]["ticks"].as_u64().unwrap_or(0) > 1000, "{r}");
    assert!(
        r["controller"]["round_trip"]["count"].as_u64().unwrap_or(0) > 1000,
        "{r}"
    );
    assert!(
        stdout.contains("controller round trip") && stdout.contains("late wake-up (OS)"),
        "{stdout}"
    );
    let svg = std::fs::read_to_string(dir.join("latency.svg")).expect("latency.svg");
    assert!(svg.contains("<svg") && svg.contains("wake-up lateness"));
    assert!(
        stdout.contains("response time p99 (us)") && stdout.contains("late responses"),
        "{stdout}"
    );
    for f in [
        "plant/wakeup_latency.hgrm",
        "plant/compute.hgrm",
        "plant/response.hgrm",
        "controller/round_trip.hgrm",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }

    // a threshold no run can meet fails the soak with exit code 1
    let out = Command::new(PLANT)
        .args(["soak", "--duration", "2s", "--out"])
        .arg(dir.join("strict"))
        .args([
            "--set",
            &prefix("soak-strict"),
            "--set",
            "soak.max_tracking_rms_mm=0",
        ])
        .output()
        .expect("soak runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("FAIL tracking RMS"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_shows_the_step_response() {
    let dir = std::env::temp_dir().join(format!("ehas-demo-{}", std::process::id()));
    let out = Command::new(PLANT)
        .args(["demo", "--duration", "3s", "--out"])
        .arg(&dir)
        .args(["--set", &prefix("demo")])
        .output()
        .expect("demo runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // the 40 mm step of demo-steps is reached within 0.5 s
    let at_1s: Vec<f64> = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("1.00 "))
        .map(|l| {
            l.split_whitespace()
                .filter_map(|c| c.parse().ok())
                .collect()
        })
        .expect("a row at t = 1.00 s");
    assert_eq!(at_1s[1], 40.0, "reference");
    assert!((at_1s[2] - 40.0).abs() < 0.5, "position {at_1s:?}");
    assert!(std::fs::read_to_string(dir.join("response.svg"))
        .expect("svg")
        .contains("LVDT position"));
    let _ = std::fs::remove_dir_all(&dir);
}
