//! The rudder servo of seed 001 in the real-time server, over iceoryx2 (ABI 3): alone,
//! commanded by the lever input from this test, recorded and re-simulated bit for bit; and
//! next to the gt-fuel actuator in the fuel-and-rudder rig, under a soak with the example
//! controller (which sends the rudder its lever input), recorded and re-simulated bit for
//! bit.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{loosen_soak, soak_passes, TestRig, PLANT};
use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::IoxController;
use ehas_hil::record::Recording;
use ehas_hil::wire;

const SERVO: &str = "hil-config/rudder-servo-skydrol-ld4.toml";
const RIG: &str = "hil-config/rigs/fuel-and-rudder.toml";
const STEP: &str = "hil-config/scenarios/rudder-step.toml";
const T: Duration = Duration::from_secs(30);

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(PLANT).args(args).output().expect("runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

/// `replay --resimulate` of `rec` says IDENTICAL.
fn replays_identically(rec: &Path) {
    let (code, text) = run(&["replay", &rec.display().to_string(), "--resimulate"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("IDENTICAL"), "{text}");
}

#[test]
fn the_rudder_alone_follows_its_lever_over_iceoryx2_and_replays_bit_for_bit() {
    let rig = TestRig::new("rudder-alone");
    let rec = rig.dir.join("rudder.ehr");
    let rec_s = rec.display().to_string();
    let mut plant = rig.spawn_plant("plant", &[], &["-c", SERVO, "--record", &rec_s]);
    let cfg = HilConfig::load(Path::new(SERVO), &rig.sets()).expect("config");
    let p = &cfg.first().params;
    let ru = p.rudder.expect("[rudder]");
    let target = 0.5 * p.stroke_m + 0.010;
    let xi = ru.lever_for_position_m(p, target).expect("lever mode");
    let ctl = IoxController::connect(&cfg, "rudder-alone-client", Duration::from_secs(20))
        .expect("connect");
    let d = ctl.description().expect("description");
    assert_eq!((d.version, d.count), (wire::ABI_VERSION, 1));
    let a = d.actuators[0];
    assert_eq!(
        (a.hydraulics_kind, a.mechanics_kind),
        (wire::HYDRAULICS_LT_ALGEBRAIC, wire::MECHANICS_LINKAGE)
    );

    // the lever on every feedback, until 600 ticks after the first one that applied it
    let mut cmd = ctl.command_frame().expect("frame");
    cmd.entries[0].lever_input_m = xi;
    let (mut seq, mut first_applied, mut saturated) = (0u64, None, false);
    let mut last = None;
    let start = Instant::now();
    while start.elapsed() < T {
        let Ok(Some(f)) = ctl.wait_feedback(Duration::from_millis(100)) else {
            continue;
        };
        if f.header.command_sequence > 0 && first_applied.is_none() {
            first_applied = Some(f.header.tick);
        }
        let e = f.entries[0];
        saturated |= e.valve_opening_1 == 1.0;
        last = Some(e);
        if first_applied.is_some_and(|t0| f.header.tick > t0 + 600) {
            break;
        }
        seq += 1;
        cmd.header.sequence = seq;
        cmd.header.send_time_ns = ehas_hil::rt::clock::monotonic_ns();
        ctl.send(&cmd).expect("send");
    }
    let e = last.expect("feedback");
    assert!(first_applied.is_some(), "no command was applied");
    assert!(saturated, "the spool opened fully on the 10 mm step");
    assert!(
        (e.position_m - target).abs() < 5e-5 && (e.rod_position_m - target).abs() < 5e-5,
        "surface {} rod {} against {target}",
        e.position_m,
        e.rod_position_m
    );
    assert!(e.valve_opening_1.abs() < 0.01, "{e:?}");
    assert!(e.p_head_pa > 0.0 && e.p_rod_pa > 0.0, "{e:?}");
    plant.signal(libc::SIGTERM);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());

    // the recording holds the lever input the plant applied, and re-simulates bit for bit
    let frames = Recording::open(&rec)
        .expect("open")
        .read_all()
        .expect("frames");
    assert!(
        frames
            .iter()
            .any(|f| f.actuators[0].command.lever_input_m == xi),
        "the lever input is recorded"
    );
    replays_identically(&rec);
}

#[test]
fn the_rudder_beside_the_fuel_actuator_soaks_and_replays_bit_for_bit() {
    let rig = TestRig::new("rudder-soak");
    let out = rig.dir.join("soak");
    let rec = rig.dir.join("soak.ehr");
    // generous limits: this checks the plumbing and the physics, not this machine's timing
    let mut cmd = Command::new(PLANT);
    cmd.args(["soak", "-c", RIG, "-s", STEP, "--duration", "4s", "--out"])
        .arg(&out)
        .arg("--record")
        .arg(&rec);
    for s in rig.sets() {
        cmd.args(["--set", &s]);
    }
    let (_, r) = soak_passes("rudder", loosen_soak(&mut cmd), &out);
    assert_eq!(r["pass"], true, "{r}");

    // both actuators ran and both followed the step to 32 mm (the rudder from its neutral
    // 17.8 mm; the fmv from wherever the controller found it)
    let frames = Recording::open(&rec)
        .expect("open")
        .read_all()
        .expect("frames");
    assert!(frames.len() > 2000, "{} frames", frames.len());
    assert!(frames.iter().all(|f| f.actuators.len() == 2));
    let span = |i: usize| {
        frames
            .iter()
            .map(|f| f.actuators[i].feedback.position_m)
            .fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(x), h.max(x)))
    };
    let (lo, hi) = span(1);
    assert!(lo < 0.019 && hi > 0.031, "rudder: {lo}..{hi}");
    let (lo, hi) = span(0);
    assert!(hi - lo > 0.005 && hi > 0.031, "fmv: {lo}..{hi}");
    // the rudder was driven by its lever (the example controller's mapping), never a current
    assert!(frames
        .iter()
        .all(|f| f.actuators[1].command.current_ma == 0.0));
    assert!(frames
        .iter()
        .any(|f| f.actuators[1].command.lever_input_m > 0.1));
    assert!(frames
        .iter()
        .any(|f| f.actuators[1].feedback.valve_opening_1 == 1.0));
    // the controller's tracking of the rudder: the lever loop's lag on a repeated 14.2 mm step
    let ctl = &r["controller"]["actuators"];
    let rudder = ctl
        .as_array()
        .and_then(|a| a.iter().find(|x| x["name"] == "rudder"))
        .unwrap_or_else(|| panic!("no rudder in {ctl}"));
    let rms = rudder["tracking_rms_m"].as_f64().expect("rms");
    assert!(rms > 0.0 && rms < 0.005, "{rudder}");
    replays_identically(&rec);
}
