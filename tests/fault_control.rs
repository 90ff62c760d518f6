//! `faults apply` / `faults clear` return on the plant's answer, which names the tick the
//! change applied from (issue 7, item 18). Before, the client waited for the plant's
//! once-a-second status sample to show the change counted: 1-2 s per change.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{wait_for, TestRig, PLANT};
use ehas_hil::ipc::iox::{send_fault_control, IoxFaultControl};
use ehas_hil::record::Recording;
use ehas_hil::wire::{
    FaultControl, FAULT_ACK_APPLIED, FAULT_ACK_REJECTED, FAULT_OP_CLEAR, FAULT_OP_REPLACE,
};

const T: Duration = Duration::from_secs(30);

/// The client returns on the answer to its own request, and on nothing else: here the test
/// plays the plant's fault-control side, and there is no status service at all (the old
/// client waited for a status sample and never returned).
#[test]
fn the_client_returns_on_the_answer_to_its_own_request() {
    let rig = TestRig::new("fault-ack-fake");
    let cfg = rig.config(&[]);
    let plant_side = IoxFaultControl::create(&cfg).expect("fault-control ports");
    let client_cfg = cfg.clone();
    let client = std::thread::spawn(move || {
        let req = FaultControl::new(FAULT_OP_CLEAR, "").expect("request");
        send_fault_control(&client_cfg, &req, T)
    });
    let start = Instant::now();
    let (id, req) = loop {
        if let Some(r) = plant_side.take() {
            break r;
        }
        assert!(start.elapsed() < T, "no request arrived");
        std::thread::sleep(Duration::from_millis(2));
    };
    assert!(req.expect("a valid clear").is_empty());
    assert_ne!(id, 0, "the client names its request");
    // an answer to some other client's request is not the one it waits for
    plant_side
        .ack(FAULT_ACK_REJECTED, id.wrapping_add(1), 7)
        .expect("ack");
    plant_side.ack(FAULT_ACK_APPLIED, id, 4242).expect("ack");
    let ack = client.join().expect("client thread").expect("answer");
    assert_eq!(ack.result, FAULT_ACK_APPLIED);
    assert_eq!(ack.request_id, id);
    assert_eq!(ack.tick, 4242);
}

fn faults_cmd(rig: &TestRig, args: &[&str]) -> (i32, String) {
    let mut cmd = Command::new(PLANT);
    cmd.arg("faults");
    for s in rig.sets() {
        cmd.args(["--set", &s]);
    }
    let out = cmd.args(args).output().expect("faults runs");
    (
        out.status.code().unwrap_or(-1),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

/// "... from tick N" in the command's output.
fn tick_of(text: &str) -> u64 {
    text.split("from tick ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no tick in {text:?}"))
}

/// Against a real plant: the tick in the answer is the first tick whose feedback shows the
/// change (read back from the plant's recording), for apply and for clear; an invalid
/// schedule is answered as rejected.
#[test]
fn apply_and_clear_report_the_tick_the_change_applied_from() {
    let rig = TestRig::new("fault-ack");
    let rec = rig.dir.join("run.ehr");
    let rec_s = rec.display().to_string();
    let mut plant = rig.spawn_plant("plant", &[], &["--record", &rec_s]);
    let watch = rig.connect("fault-ack-watch");
    wait_for(&watch, T, |f| f.tick > 100).expect("plant running");

    let schedule = rig.dir.join("bias.toml");
    std::fs::write(
        &schedule,
        "seed = 1\n[[fault]]\nkind = \"bias\"\ntarget = \"lvdt\"\nat_s = 0.0\nmagnitude = 1.0e-3\n",
    )
    .expect("schedule file");
    let t0 = Instant::now();
    let (code, text) = faults_cmd(&rig, &["apply", &schedule.display().to_string()]);
    let apply_wall = t0.elapsed();
    assert_eq!(code, 0, "{text}");
    let applied = tick_of(&text);
    wait_for(&watch, T, |f| f.tick > applied + 50).expect("plant still running");
    let t0 = Instant::now();
    let (code, text) = faults_cmd(&rig, &["clear"]);
    let clear_wall = t0.elapsed();
    assert_eq!(code, 0, "{text}");
    let cleared = tick_of(&text);
    assert!(cleared > applied, "{applied} then {cleared}");
    // informational: the whole command (process start, iceoryx2 set-up, answer)
    eprintln!(
        "faults apply took {:.1} ms, faults clear {:.1} ms (whole command)",
        apply_wall.as_secs_f64() * 1e3,
        clear_wall.as_secs_f64() * 1e3
    );

    // an invalid schedule (sent past the command line's own check): answered as rejected
    let bad = FaultControl::new(FAULT_OP_REPLACE, "seed = 1\n[[fault]]\nkind = \"bias\"\n")
        .expect("request");
    let t0 = Instant::now();
    let ack = send_fault_control(&rig.config(&[]), &bad, T).expect("answer");
    eprintln!(
        "send_fault_control (node set-up, send, answer) took {:.1} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(ack.result, FAULT_ACK_REJECTED);

    plant.signal(libc::SIGTERM);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());

    let mut r = Recording::open(&rec).expect("recording");
    let frames = r.read_all().expect("frames");
    let mask_at = |tick: u64| {
        frames
            .iter()
            .find(|f| f.plant.feedback.tick == tick)
            .map(|f| f.actuators[0].feedback.fault_mask)
            .unwrap_or_else(|| panic!("no frame of tick {tick}"))
    };
    assert_eq!(mask_at(applied - 1), 0, "no fault before tick {applied}");
    assert_ne!(mask_at(applied), 0, "the bias from tick {applied}");
    assert_ne!(mask_at(cleared - 1), 0, "the bias until tick {cleared}");
    assert_eq!(mask_at(cleared), 0, "cleared from tick {cleared}");
    let changes: Vec<u64> = r.take_fault_changes().iter().map(|c| c.0).collect();
    assert_eq!(changes, vec![applied, cleared], "the recorded changes");
}
