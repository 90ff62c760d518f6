//! `soak` and `demo` run the plant and the controller as two processes and report.

use std::process::Command;
use std::time::{Duration, Instant};

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::StatusWatcher;
use ehas_hil::record::Recording;
use ehas_hil::telemetry::tick::RxKind;
use ehas_hil::wire::FB_STALE_COMMAND;

mod common;
use common::{loosen_soak, soak_passes, status_until};

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

fn prefix(name: &str) -> String {
    format!("ipc.service_prefix=\"test/{name}-{}\"", std::process::id())
}

#[test]
fn soak_reports_and_exits_by_its_thresholds() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cmd = Command::new(PLANT);
    cmd.args(["soak", "--duration", "3s", "--out"])
        .arg(&dir)
        .args(["--set", &prefix("soak")]);
    let (stdout, r) = soak_passes("soak", loosen_soak(&mut cmd), &dir);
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
    // the machine's CPU time over the window: the window's 3 s (and the last 50 ms poll) on
    // every CPU, whatever the counters missed, shared out among busy, idle and steal
    let host = &r["host_cpu"];
    let cpus = host["cpus"].as_u64().unwrap_or(0) as f64;
    let hz = ehas_hil::telemetry::host_cpu::clock_ticks_per_s();
    let window_s = host["ticks"].as_u64().unwrap_or(0) as f64 / (hz * cpus);
    assert!((2.99..3.2).contains(&window_s), "{window_s} s: {host}");
    let shares: f64 = ["busy_pct", "idle_pct", "steal_pct"]
        .iter()
        .map(|k| host[*k].as_f64().unwrap_or(f64::NAN))
        .sum();
    assert!((shares - 100.0).abs() < 1e-6, "{host}");
    assert!(
        host["busy_pct"].as_f64().unwrap_or(0.0) > 0.0,
        "a soak that used no CPU: {host}"
    );
    assert!(
        stdout.contains("host CPU over the window: steal"),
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
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-demo-{}", std::process::id()));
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
    // the 40 mm step of demo-steps (at 0.5 s) is reached within 0.5 s: the table's first row
    // at or after t = 1.00 s. Its rows are the feedback the controller received, the first at
    // or after each quarter second; a controller process the OS did not run for a while (a
    // loaded machine) leaves a gap in them, so the row may come well after 1.00 s, but it is
    // before the next step (1.5 s) and 0.5 s after this one
    let rows: Vec<Vec<f64>> = stdout
        .lines()
        .map(|l| {
            l.split_whitespace()
                .map_while(|c| c.parse().ok())
                .collect::<Vec<f64>>()
        })
        .filter(|r| r.len() >= 3)
        .collect();
    let at_1s = rows
        .iter()
        .find(|r| r[0] >= 1.0)
        .filter(|r| r[0] < 1.5)
        .cloned()
        .unwrap_or_else(|| panic!("a row from t = 1.00 s to 1.50 s in\n{stdout}"));
    assert_eq!(at_1s[1], 40.0, "reference");
    assert!((at_1s[2] - 40.0).abs() < 0.5, "position {at_1s:?}");
    assert!(std::fs::read_to_string(dir.join("response.svg"))
        .expect("svg")
        .contains("LVDT position"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pid of the `ehas-hil controller` child of `parent`, once it exists.
fn controller_child(parent: u32, timeout: Duration) -> Option<i32> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        for e in std::fs::read_dir("/proc").ok()?.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
            // "pid (comm) state ppid ...": the comm may hold spaces, so split after ')'
            let ppid = stat
                .rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().nth(1))
                .and_then(|p| p.parse::<u32>().ok());
            let cmdline = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            let is_ctl = cmdline.split(|b| *b == 0).any(|a| a == b"controller");
            if ppid == Some(parent) && is_ctl {
                return Some(pid);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

#[test]
fn soak_counts_a_real_watchdog_trip_and_none_after_the_controller_ends() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-soak-stall-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let pfx = prefix("soak-stall");
    let mut cmd = Command::new(PLANT);
    let rec = dir.join("run.ehr");
    cmd.args(["soak", "--duration", "6s", "--out"])
        .arg(&dir)
        .arg("--record")
        .arg(&rec)
        .args(["--set", &pfx]);
    loosen_soak(&mut cmd);
    let soak = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("soak starts");
    let cfg = HilConfig::load(
        std::path::Path::new("hil-config/gt-fuel.toml"),
        std::slice::from_ref(&pfx),
    )
    .expect("config");
    let w = StatusWatcher::connect(&cfg, "soak-stall-test", Duration::from_secs(20))
        .expect("plant status");
    let ctl = controller_child(soak.id(), Duration::from_secs(20)).expect("controller process");
    // The controller at SCHED_FIFO, below the plant, when this test may set it (root or
    // CAP_SYS_NICE). A loaded machine otherwise can leave it unscheduled for the watchdog's
    // 50 ms just before the soak stops the plant: a real trip with no command after it, which
    // the last assertions would take for the silence after the controller's end. The stall
    // this test makes (SIGSTOP) does not depend on it; without the permission the test runs
    // as before (and may see such a trip at a load of 8 or more).
    let p = libc::sched_param { sched_priority: 1 };
    // SAFETY: sched_setscheduler(2) on a process of this test's soak, with a valid sched_param.
    let _ = unsafe { libc::sched_setscheduler(ctl, libc::SCHED_FIFO, &p) };
    status_until(&w, Duration::from_secs(20), |s| s.commands_received > 0)
        .expect("the controller commands the plant");
    // freeze the controller inside the measured window until the plant reports the trip
    // SAFETY: kill(2) on a process of this test's soak.
    unsafe { libc::kill(ctl, libc::SIGSTOP) };
    let tripped = status_until(&w, Duration::from_secs(20), |s| s.watchdog_trips >= 1);
    // SAFETY: as above.
    unsafe { libc::kill(ctl, libc::SIGCONT) };
    assert!(tripped.is_some(), "the plant never reported the stall");
    let out = soak.wait_with_output().expect("soak ends");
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
    // Tick by tick from the recording: the trips (entries into the stale state) and the last
    // tick a command arrived. On this shared machine the controller may also stall on its
    // own, so the count is not known in advance; what is known: the stall is counted, the
    // plant's count is the recording's, and no trip follows the controller's last command
    // (the end of the run is inside the window, not silence after it). That last check alone
    // does not bite when the stop order is reversed on a quiet machine (the silence is then
    // under the watchdog's 50 ms): the order itself is the unit test
    // `soak::tests::the_soak_stops_the_plant_before_the_controller`.
    let mut recording = Recording::open(&rec).expect("recording");
    let (mut trips, mut last_trip, mut last_cmd, mut stale) = (0u64, None, None, false);
    for f in recording.frames() {
        let f = f.expect("frame");
        let now_stale = f.plant.feedback.status & FB_STALE_COMMAND != 0;
        if now_stale && !stale {
            trips += 1;
            last_trip = Some(f.plant.feedback.tick);
        }
        stale = now_stale;
        if f.plant.rx == RxKind::Applied {
            last_cmd = Some(f.plant.feedback.tick);
        }
    }
    let plant_trips = r["plant"]["watchdog_trips"].as_u64().expect("trips");
    assert!(plant_trips >= 1, "the stall was not counted: {r}");
    assert_eq!(plant_trips, trips, "plant count vs the recording");
    assert!(
        last_trip < last_cmd,
        "a trip at tick {last_trip:?} after the last command at {last_cmd:?}"
    );
    assert!(!stale, "the run ended with the watchdog tripped");
    let _ = std::fs::remove_dir_all(&dir);
}
