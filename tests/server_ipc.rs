//! The plant as a separate process over real iceoryx2 shared memory.

mod common;

use std::time::Duration;

use common::{wait_for, TestRig, V1Client};
use ehas_hil::wire::v1::{Command, ABI_VERSION};
use ehas_hil::wire::{self};

const T: Duration = Duration::from_secs(20);

fn cmd(seq: u64, current_ma: f64) -> Command {
    Command {
        version: ABI_VERSION,
        flags: 0,
        sequence: seq,
        send_time_ns: ehas_hil::rt::clock::monotonic_ns(),
        current_ma,
        load_n: 0.0,
        supply_pa: 0.0,
        return_pa: 0.0,
    }
}

#[test]
fn closed_loop_reaches_the_reference_and_shutdown_writes_the_report() {
    let rig = TestRig::new("closedloop");
    let mut plant = rig.spawn_plant("plant", &[], &[]);
    // the example controller follows closed-step (10 -> 40 mm), 1500 feedback samples
    let mut ctl = rig.spawn_controller("ctl", &["--max-feedback", "1500"]);
    let watch = ehas_hil::ipc::iox::StatusWatcher::connect(&rig.config(&[]), "status-watch", T)
        .expect("status service");
    assert_eq!(
        ctl.wait(Duration::from_secs(60)),
        Some(0),
        "controller failed: {}",
        ctl.stderr_text()
    );
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("ctl/controller.json")).expect("controller.json"),
    )
    .expect("json");
    let pos = report["final_position_m"].as_f64().expect("final position");
    assert!(
        (pos - 0.040).abs() < 0.0005,
        "closed loop settled at {pos} m, not 0.040 m"
    );
    assert!(
        report["round_trip"]["count"].as_u64().unwrap_or(0) > 1000,
        "{report}"
    );

    // a status sample from the run (published about once a second) taken after the first
    // histogram hand-over has surely been merged (the RT thread hands over at most a second
    // apart, i.e. every 1000 ticks at most: a sample beyond 2000 ticks carries percentiles)
    let mut status = None;
    let t0 = std::time::Instant::now();
    while t0.elapsed() < T {
        match watch.newest().expect("status") {
            Some(s) if s.ticks > 2000 => {
                status = Some(s);
                break;
            }
            _ => std::thread::sleep(Duration::from_millis(50)),
        }
    }
    let status = status.expect("a status sample beyond tick 2000");
    plant.signal(libc::SIGTERM);
    assert_eq!(
        plant.wait(T),
        Some(0),
        "plant exit: {}",
        plant.stderr_text()
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert!(summary["ticks"].as_u64().unwrap_or(0) >= 1500, "{summary}");
    assert!(
        summary["commands_applied"].as_u64().unwrap_or(0) >= 1000,
        "{summary}"
    );
    let hgrm = std::fs::read_to_string(rig.dir.join("plant/wakeup_latency.hgrm")).expect("hgrm");
    assert!(
        hgrm.contains("Percentile") && hgrm.contains("#[Max"),
        "{hgrm}"
    );
    assert!(
        plant.stdout_text().contains("missed cycles:"),
        "final report printed"
    );
    // the response time (feedback out - tick deadline): one sample per published feedback,
    // in summary.json and its own .hgrm, and the status service carried it
    let response = summary["histograms"]
        .as_array()
        .and_then(|hs| hs.iter().find(|h| h[0] == "response"))
        .expect("a response histogram");
    assert_eq!(response[1]["count"], summary["wakeups"], "{summary}");
    assert!(summary["misses_late_response"].is_u64(), "{summary}");
    let hgrm = std::fs::read_to_string(rig.dir.join("plant/response.hgrm")).expect("hgrm");
    assert!(hgrm.contains("#[Max"), "{hgrm}");
    assert!(
        status.response_max_ns > 0 && status.response_p99_ns <= status.response_max_ns,
        "{status:?}"
    );
}

#[test]
fn feedback_echoes_the_applied_command_and_rejects_invalid_ones() {
    let rig = TestRig::new("echo");
    let _plant = rig.spawn_plant("plant", &[], &[]);
    let ctl = rig.connect("echo-test");
    let first = wait_for(&ctl, T, |_| true).expect("feedback");
    assert_ne!(
        first.status & wire::FB_NO_COMMAND_YET,
        0,
        "no command yet: {first:?}"
    );

    let c = cmd(41, 2.0);
    ctl.send1(&c).expect("send");
    let fb = wait_for(&ctl, T, |f| f.command_sequence == 41).expect("echo of 41");
    assert_eq!(fb.command_send_time_ns, c.send_time_ns, "send time echoed");
    assert_eq!(fb.current_applied_ma, 2.0);
    assert_eq!(fb.status & wire::FB_NO_COMMAND_YET, 0);
    assert_eq!(fb.version, ABI_VERSION);
    let base_rejected = fb.commands_rejected;

    // invalid commands: never applied, counted, flagged; the plant keeps its tick
    let mut bad_version = cmd(42, 3.0);
    bad_version.version = 99;
    let mut bad_flags = cmd(46, 3.0);
    bad_flags.flags = 1 << 7;
    let mut bad_pressure = cmd(47, 3.0);
    bad_pressure.flags = wire::CMD_RETURN_OVERRIDE;
    bad_pressure.return_pa = 8.0e6; // above the supply
    for (i, bad) in [
        cmd(43, f64::NAN),
        cmd(44, f64::INFINITY),
        cmd(45, 1.0e6),
        bad_version,
        bad_flags,
        bad_pressure,
    ]
    .iter()
    .enumerate()
    {
        let before = wait_for(&ctl, T, |_| true).expect("feedback").tick;
        ctl.send1(bad).expect("send");
        let fb = wait_for(&ctl, T, |f| f.commands_rejected > base_rejected + i as u64)
            .expect("rejection counted");
        assert_eq!(
            fb.command_sequence, 41,
            "bad command {i} was applied: {fb:?}"
        );
        assert_eq!(fb.current_applied_ma, 2.0);
        assert!(fb.tick > before, "the plant kept its tick");
        // the rejecting tick carries the flag; later ticks do not
        let later = wait_for(&ctl, T, |f| f.tick > fb.tick).expect("next tick");
        assert_eq!(later.status & wire::FB_COMMAND_REJECTED, 0);
    }
    // pressure overrides that are valid are applied
    let mut ok = cmd(50, 1.0);
    ok.flags = wire::CMD_SUPPLY_OVERRIDE;
    ok.supply_pa = 5.0e6;
    ctl.send1(&ok).expect("send");
    let fb = wait_for(&ctl, T, |f| f.command_sequence == 50).expect("echo 50");
    assert_eq!(fb.supply_pa, 5.0e6);
}

#[test]
fn watchdog_trips_when_the_controller_is_killed_and_clears_for_a_new_one() {
    let rig = TestRig::new("watchdog");
    let _plant = rig.spawn_plant(
        "plant",
        &["watchdog.timeout_s=0.05", "watchdog.action=\"null\""],
        &[],
    );
    let watch = rig.connect("watchdog-watch");
    let mut ctl1 = rig.spawn_controller("ctl1", &["--repeat"]);
    let live =
        wait_for(&watch, T, |f| f.command_sequence > 50).expect("controller 1 drives the plant");
    assert_eq!(live.status & wire::FB_STALE_COMMAND, 0);
    ctl1.signal(libc::SIGKILL);
    assert_eq!(ctl1.wait(T), None, "killed by a signal");
    let stale =
        wait_for(&watch, T, |f| f.status & wire::FB_STALE_COMMAND != 0).expect("watchdog trips");
    assert_eq!(stale.current_applied_ma, 0.0, "null action applies 0 mA");
    let _ctl2 = rig.spawn_controller("ctl2", &["--repeat"]);
    // controller 2 numbers its commands from 1 again: recovery is a fresh command, not a bigger number
    let back = wait_for(&watch, T, |f| {
        f.status & wire::FB_STALE_COMMAND == 0 && f.tick > stale.tick
    })
    .expect("watchdog clears when a new controller starts");
    assert!(back.command_sequence >= 1);
}

#[test]
fn a_second_plant_on_the_same_services_fails_clearly() {
    let rig = TestRig::new("second");
    let rec = rig.dir.join("first.ehr");
    let rec_s = rec.display().to_string();
    let other = rig.dir.join("second.ehr");
    let mut first = rig.spawn_plant("plant1", &[], &["--record", &rec_s]);
    let watch = rig.connect("second-watch");
    wait_for(&watch, T, |_| true).expect("first plant is up");
    // same services, another recording file: refused by the plant lock, creates no file
    let mut second = rig.spawn_plant("plant2", &[], &["--record", &other.display().to_string()]);
    let code = second.wait(T);
    assert_ne!(code, Some(0), "a second plant must not run");
    let err = second.stderr_text();
    assert!(err.contains("another plant is already serving"), "{err}");
    assert!(
        !other.exists(),
        "a refused plant leaves no recording behind"
    );
    // same recording file: refused too, and the first plant's recording is not touched
    let mut third = rig.spawn_plant("plant3", &[], &["--record", &rec_s]);
    assert_ne!(third.wait(T), Some(0));
    assert!(
        third.stderr_text().contains("exists already"),
        "{}",
        third.stderr_text()
    );
    // the first one is still serving
    let a = wait_for(&watch, T, |_| true).expect("feedback").tick;
    assert!(wait_for(&watch, T, |f| f.tick > a).is_some());
    first.signal(libc::SIGTERM);
    assert_eq!(first.wait(T), Some(0), "{}", first.stderr_text());
    let mut r = ehas_hil::record::Recording::open(&rec).expect("the first recording opens");
    let frames = r.read_all().expect("every frame reads");
    assert!(
        frames.len() > 10 && !r.status().truncated,
        "{} frames",
        frames.len()
    );
}

#[test]
fn a_killed_plant_is_replaced_without_restarting_the_controller() {
    let rig = TestRig::new("restart");
    let mut p1 = rig.spawn_plant("plant1", &[], &[]);
    let watch = rig.connect("restart-watch");
    wait_for(&watch, T, |f| f.tick > 300).expect("plant 1 up for a while");
    p1.signal(libc::SIGKILL);
    assert_eq!(p1.wait(T), None);
    // a new plant cleans up the dead one's resources and takes over the services
    let _p2 = rig.spawn_plant("plant2", &[], &[]);
    watch.cleanup_dead_nodes();
    // plant 1 never published a tick below 300 after we started watching: a low tick is plant 2
    let fb = wait_for(&watch, Duration::from_secs(30), |f| f.tick < 200)
        .expect("feedback from the new plant");
    assert!(fb.tick < 200, "tick counter restarted with the new plant");
}

#[test]
fn shadow_mode_publishes_both_models() {
    let rig = TestRig::new("shadow");
    let mut plant = rig.spawn_plant("plant", &[], &["--model", "shadow", "--duration", "4s"]);
    let watch = rig.connect("shadow-watch");
    let shadow = watch.shadow_subscriber().expect("shadow service");
    let mut ctl = rig.spawn_controller("ctl", &["--max-feedback", "800"]);
    // mid-transient of the closed-step (10 -> 40 mm): both models move, and differ a little
    let fb = wait_for(&watch, T, |f| f.position_m > 0.025).expect("moving");
    let sh = (0..200)
        .find_map(|_| {
            let _ = watch.wait1(Duration::from_millis(50));
            shadow.newest().ok().flatten().filter(|s| s.tick >= fb.tick)
        })
        .expect("shadow samples");
    assert_eq!(sh.version, wire::ABI_VERSION);
    assert_eq!(
        (sh.count, sh.shadow_mask),
        (1, 1),
        "one actuator, in shadow mode"
    );
    let sh = sh.entries[0];
    assert!(
        sh.reference_position_m > 0.015,
        "the reference model moves too: {sh:?}"
    );
    assert_eq!(
        sh.position_diff_m,
        sh.simplified_position_m - sh.reference_position_m
    );
    assert!(
        sh.position_diff_m.abs() < 0.002,
        "models agree to 2 mm: {sh:?}"
    );
    assert_ne!(
        sh.reference_p_head_pa, sh.simplified_p_head_pa,
        "two different models"
    );
    assert_eq!(
        ctl.wait(Duration::from_secs(60)),
        Some(0),
        "{}",
        ctl.stderr_text()
    );
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary"),
    )
    .expect("json");
    assert_eq!(s["mode"], "shadow");
}

#[test]
fn real_time_set_up_failures_warn_or_fail_when_strict() {
    let rig = TestRig::new("rtsetup");
    // CPU 4000 does not exist here: pinning fails
    let mut warn = rig.spawn_plant("warn", &["rt.cpu_affinity=[4000]"], &["--duration", "1s"]);
    assert_eq!(
        warn.wait(T),
        Some(0),
        "a warning, not an error: {}",
        warn.stderr_text()
    );
    let err = warn.stderr_text();
    assert!(
        err.contains("CPU affinity [4000]") && err.contains("WARN"),
        "{err}"
    );
    let mut strict = rig.spawn_plant(
        "strict",
        &["rt.cpu_affinity=[4000]", "rt.strict=true"],
        &["--duration", "1s"],
    );
    assert_ne!(strict.wait(T), Some(0));
    let err = strict.stderr_text();
    assert!(
        err.contains("real-time set-up failed (rt.strict = true): CPU affinity [4000]"),
        "{err}"
    );
}

/// The signal mask of thread `tid` of process `pid` (`SigBlk` in /proc).
fn blocked_signals(pid: i32, tid: &str) -> u64 {
    let status =
        std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/status")).expect("thread status");
    let hex = status
        .lines()
        .find_map(|l| l.strip_prefix("SigBlk:"))
        .expect("SigBlk line")
        .trim();
    u64::from_str_radix(hex, 16).expect("hex mask")
}

#[test]
fn the_real_time_thread_blocks_every_asynchronous_signal() {
    let rig = TestRig::new("sigmask");
    let mut plant = rig.spawn_plant("plant", &[], &[]);
    let watch = rig.connect("sigmask-watch");
    wait_for(&watch, T, |_| true).expect("plant up");
    let pid = plant.pid();
    let rt_tid = std::fs::read_dir(format!("/proc/{pid}/task"))
        .expect("tasks")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .find(|tid| {
            std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/comm"))
                .is_ok_and(|c| c.trim() == "ehas-rt")
        })
        .expect("a thread named ehas-rt");
    let bit = |sig: i32| 1u64 << (sig - 1);
    let rt = blocked_signals(pid, &rt_tid);
    for (name, sig) in [
        ("SIGHUP", libc::SIGHUP),
        ("SIGINT", libc::SIGINT),
        ("SIGQUIT", libc::SIGQUIT),
        ("SIGUSR1", libc::SIGUSR1),
        ("SIGPIPE", libc::SIGPIPE),
        ("SIGALRM", libc::SIGALRM),
        ("SIGTERM", libc::SIGTERM),
        ("SIGCHLD", libc::SIGCHLD),
        ("SIGWINCH", libc::SIGWINCH),
        ("SIGRTMIN", libc::SIGRTMIN()),
        ("SIGRTMAX", libc::SIGRTMAX()),
    ] {
        assert_ne!(
            rt & bit(sig),
            0,
            "{name} is not blocked on ehas-rt: {rt:#x}"
        );
    }
    // the fault signals stay deliverable (the kernel raises them on the faulting thread)
    assert_eq!(rt & bit(libc::SIGSEGV), 0, "{rt:#x}");
    // and the main thread, which handles SIGTERM/SIGINT, does not block them
    let main = blocked_signals(pid, &pid.to_string());
    assert_eq!(
        main & (bit(libc::SIGTERM) | bit(libc::SIGINT)),
        0,
        "{main:#x}"
    );
    plant.signal(libc::SIGTERM);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
}

#[test]
fn catch_up_is_bounded_by_what_fits_in_a_period_for_the_model() {
    // 1000 extra reference-model steps (100 substeps each) cannot fit in 1 ms: the plant
    // lowers the setting at start-up and says so in the log and the report
    let rig = TestRig::new("catchupbound");
    let mut plant = rig.spawn_plant(
        "plant",
        &["rt.overrun=\"catch_up\"", "rt.max_catch_up_ticks=1000"],
        &["--model", "reference", "--duration", "1s"],
    );
    assert_eq!(plant.wait(T), Some(0), "plant: {}", plant.stderr_text());
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary.json"),
    )
    .expect("json");
    let warning = summary["warnings"]
        .as_array()
        .and_then(|w| {
            w.iter()
                .filter_map(|w| w.as_str())
                .find(|w| w.contains("rt.max_catch_up_ticks = 1000 lowered to"))
        })
        .unwrap_or_else(|| panic!("no catch-up warning: {summary}"))
        .to_string();
    assert!(warning.contains("reference model step"), "{warning}");
    assert!(plant.stderr_text().contains("lowered to"), "logged");
}
