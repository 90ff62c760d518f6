//! A three-actuator plant end to end over iceoryx2 (ABI 2): the description resolves names to
//! indices for a client that connects late too, one command sample reaches every actuator and
//! a bad entry is rejected for its actuator only, one feedback sample carries all three, the
//! example controller drives every actuator, and the final report lists each one.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::TestRig;
use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::IoxController;
use ehas_hil::rt::clock::monotonic_ns;
use ehas_hil::wire::{self, FeedbackFrame};

const RIG: &str = "hil-config/rigs/three-actuators.toml";
const T: Duration = Duration::from_secs(30);

fn rig_cfg(rig: &TestRig) -> HilConfig {
    HilConfig::load(Path::new(RIG), &rig.sets()).expect("rig")
}

fn connect(cfg: &HilConfig, who: &str) -> IoxController {
    IoxController::connect(cfg, who, Duration::from_secs(20)).expect("connect")
}

/// Feedback until `pred` holds (or `timeout`).
fn wait_frame(
    ctl: &IoxController,
    timeout: Duration,
    mut pred: impl FnMut(&FeedbackFrame) -> bool,
) -> Option<FeedbackFrame> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(Some(f)) = ctl.wait_feedback(Duration::from_millis(100)) {
            if pred(&f) {
                return Some(f);
            }
        }
    }
    None
}

#[test]
fn three_actuators_over_iceoryx2_one_sample_each_way() {
    let rig = TestRig::new("plant3-ipc");
    let mut plant = rig.spawn_plant("plant", &[], &["-c", RIG, "--duration", "8s"]);
    let cfg = rig_cfg(&rig);
    let ctl = connect(&cfg, "plant3-client");

    // the description: names, indices, kinds, the tick
    let d = ctl.description().expect("description");
    assert_eq!(d.version, wire::ABI_VERSION);
    assert_eq!(d.count, 3);
    assert_eq!(d.tick_ns, 1_000_000);
    let (fmv, vsv, rudder) = (
        ctl.index_of("fmv").expect("d").expect("fmv"),
        ctl.index_of("vsv").expect("d").expect("vsv"),
        ctl.index_of("rudder").expect("d").expect("rudder"),
    );
    assert_eq!((fmv, vsv, rudder), (0, 1, 2));
    assert_eq!(ctl.index_of("ghost").expect("d"), None);
    assert!(d.actuators[..3]
        .iter()
        .all(|a| a.valve_kind == wire::VALVE_PROPORTIONAL && a.mode == wire::MODE_SIMPLIFIED));

    // one sample: fmv extends, vsv's entry is NaN (rejected alone), rudder retracts
    let mut c = ctl.command_frame().expect("frame");
    assert_eq!(c.header.count, 3);
    c.header.sequence = 1;
    c.header.send_time_ns = monotonic_ns();
    c.entries[fmv].current_ma = 2.0;
    c.entries[vsv].current_ma = f64::NAN;
    c.entries[rudder].current_ma = -1.0;
    ctl.send(&c).expect("send");
    let fb = wait_frame(&ctl, T, |f| f.header.command_sequence == 1).expect("echoed");
    assert_eq!(fb.header.count, 3);
    assert_eq!(fb.entries[fmv].current_applied_ma, 2.0);
    assert_eq!(fb.entries[rudder].current_applied_ma, -1.0);
    assert_eq!(fb.entries[vsv].current_applied_ma, 0.0, "never commanded");
    assert!(fb.entries[vsv].commands_rejected >= 1);
    assert_eq!(fb.entries[fmv].commands_rejected, 0);
    assert_eq!(fb.entries[rudder].commands_rejected, 0);
    assert_ne!(
        fb.entries[vsv].status & wire::FB_NO_COMMAND_YET,
        0,
        "vsv still has no valid command"
    );
    assert_eq!(fb.entries[fmv].status & wire::FB_NO_COMMAND_YET, 0);

    // keep commanding (the watchdog is 50 ms): each actuator moves its own way
    let x0 = [0.025, 0.04, 0.0178];
    // command every feedback for 300 ticks of the plant
    let mut seq = 1;
    let mut last_tick = 0;
    let first = fb.header.tick;
    let start = Instant::now();
    while last_tick < first + 300 && start.elapsed() < T {
        if let Ok(Some(f)) = ctl.wait_feedback(Duration::from_millis(100)) {
            last_tick = f.header.tick;
        }
        seq += 1;
        let mut c = ctl.command_frame().expect("frame");
        c.header.sequence = seq;
        c.header.send_time_ns = monotonic_ns();
        c.entries[fmv].current_ma = 2.0;
        c.entries[vsv].current_ma = 1.0;
        c.entries[rudder].current_ma = -1.0;
        ctl.send(&c).expect("send");
    }
    let fb = wait_frame(&ctl, T, |f| f.header.command_sequence > 1).expect("feedback");
    assert!(
        fb.entries[fmv].position_m > x0[0] + 1e-3,
        "{:?}",
        fb.entries[fmv]
    );
    assert!(
        fb.entries[vsv].position_m > x0[1] + 1e-3,
        "{:?}",
        fb.entries[vsv]
    );
    assert!(
        fb.entries[rudder].position_m < x0[2] - 1e-3,
        "{:?}",
        fb.entries[rudder]
    );

    // a client that connects now still gets the description (history 1)
    let late = connect(&cfg, "plant3-late");
    assert_eq!(late.description().expect("late description"), d);

    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary.json"),
    )
    .expect("json");
    let acts = summary["actuators"].as_array().expect("actuators");
    let names: Vec<&str> = acts.iter().filter_map(|a| a["name"].as_str()).collect();
    assert_eq!(names, ["fmv", "vsv", "rudder"]);
    assert!(
        acts[1]["commands_rejected"].as_u64() >= Some(1),
        "{summary}"
    );
    assert_eq!(acts[0]["commands_rejected"], 0, "{summary}");
    let total: u64 = acts
        .iter()
        .filter_map(|a| a["commands_applied"].as_u64())
        .sum();
    assert_eq!(summary["commands_applied"].as_u64(), Some(total));
}

#[test]
fn the_example_controller_drives_every_actuator_of_the_rig() {
    let rig = TestRig::new("plant3-ctl");
    let mut plant = rig.spawn_plant("plant", &[], &["-c", RIG, "--duration", "6s"]);
    let mut ctl = rig.spawn_controller("ctl", &["-c", RIG, "--max-feedback", "1500"]);
    assert_eq!(
        ctl.wait(Duration::from_secs(60)),
        Some(0),
        "{}",
        ctl.stderr_text()
    );
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("ctl/controller.json")).expect("controller.json"),
    )
    .expect("json");
    let acts = report["actuators"].as_array().expect("per actuator");
    assert_eq!(acts.len(), 3, "{report}");
    for a in acts {
        // closed-step: 10 mm, then 40 mm (the rudder's stroke ends at 35.6 mm)
        let x = a["final_position_m"].as_f64().expect("position");
        assert!(x > 0.009, "{} followed its reference: {a}", a["name"]);
    }
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary.json"),
    )
    .expect("json");
    for a in summary["actuators"].as_array().expect("actuators") {
        assert!(a["commands_applied"].as_u64() > Some(500), "{a}");
        assert_eq!(a["commands_rejected"], 0, "{a}");
    }
}

#[test]
fn fault_control_targets_one_actuator_of_a_running_rig_by_name() {
    let rig = TestRig::new("plant3-faults");
    let mut plant = rig.spawn_plant("plant", &[], &["-c", RIG, "--duration", "8s"]);
    let cfg = rig_cfg(&rig);
    let ctl = connect(&cfg, "plant3-faults-watch");
    assert!(wait_frame(&ctl, T, |_| true).is_some(), "the plant runs");
    let faults = |name: &str, body: &str| {
        let p = rig.dir.join(name);
        std::fs::write(&p, body).expect("schedule");
        let mut args = vec![
            "faults".to_string(),
            "apply".into(),
            p.display().to_string(),
            "-c".into(),
            RIG.into(),
        ];
        for s in rig.sets() {
            args.push("--set".into());
            args.push(s);
        }
        let out = std::process::Command::new(common::PLANT)
            .args(&args)
            .output()
            .expect("faults");
        (
            out.status.code(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        )
    };
    // without an actuator, on a plant of three: refused before it is sent, in one line
    let (code, text) = faults(
        "anon.toml",
        "[[fault]]\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 0\nmagnitude = 0.003\n",
    );
    assert_ne!(code, Some(0), "{text}");
    assert!(text.contains("fault[0].actuator"), "{text}");
    // the rudder's LVDT reads 3 mm more from now on; the others are untouched
    let (code, text) = faults(
        "rudder.toml",
        "[[fault]]\nactuator = \"rudder\"\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 0\nmagnitude = 0.003\n",
    );
    assert_eq!(code, Some(0), "{text}");
    let fb = wait_frame(&ctl, T, |f| f.entries[2].fault_mask != 0).expect("the fault shows");
    assert_eq!(fb.entries[0].fault_mask, 0);
    assert_eq!(fb.entries[1].fault_mask, 0);
    assert_ne!(fb.entries[2].status & wire::FB_FAULT_ACTIVE, 0);
    assert_eq!(fb.entries[0].status & wire::FB_FAULT_ACTIVE, 0);
    // uncommanded, the rudder rests at its initial 17.8 mm: it now reads 20.8 mm
    assert!(
        (fb.entries[2].position_m - 0.0208).abs() < 1e-6,
        "{:?}",
        fb.entries[2]
    );
    assert!(
        (fb.entries[1].position_m - 0.04).abs() < 1e-6,
        "{:?}",
        fb.entries[1]
    );
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
}
