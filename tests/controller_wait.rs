//! The example controller's wait modes (`--wait event|poll`, `soak --controller-wait`).
//!
//! Polling exists so that the plant's notify of `<prefix>/feedback-ready` finds no listener:
//! iceoryx2 then makes no `sendto` on the plant's real-time thread. What is checked is what
//! the plant's notify sees, the number of listeners on that event service (iceoryx2's dynamic
//! config, read from this test's own node): none while a polling controller commands the
//! plant, one while an event-waiting one does; and that the polling loop closes as well
//! (feedback answered, round trips measured, the step followed) and still notices silence.

use std::process::Command;
use std::time::Duration;

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::{create_node, ServiceNames, StatusWatcher};
use iceoryx2::prelude::*;

mod common;
use common::{loosen_soak, status_until, TestRig, PLANT};

const T: Duration = Duration::from_secs(30);

/// A soak of `secs` with `--controller-wait wait` on its own prefix, and what the test saw of
/// the `feedback-ready` event's listeners while the controller commanded the plant (one
/// reading every 20 ms for 1 s, from the first command on): (readings, soak.json).
fn soak_watching_listeners(wait: &str, secs: u32) -> (Vec<usize>, serde_json::Value) {
    let tag = format!("ctlwait-{wait}");
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let prefix = format!("test/{tag}-{}", std::process::id());
    let pfx = format!("ipc.service_prefix=\"{prefix}\"");
    let mut cmd = Command::new(PLANT);
    cmd.args(["soak", "--duration", &format!("{secs}s"), "--out"])
        .arg(&dir)
        .args(["--controller-wait", wait, "--set", &pfx]);
    let soak = loosen_soak(&mut cmd)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("soak starts");
    let cfg = HilConfig::load(
        std::path::Path::new("hil-config/gt-fuel.toml"),
        std::slice::from_ref(&pfx),
    )
    .expect("config");
    let w = StatusWatcher::connect(&cfg, &format!("{tag}-watch"), T).expect("plant status");
    status_until(&w, T, |s| s.commands_received > 0)
        .unwrap_or_else(|| panic!("{wait}: the controller never commanded"));
    let node = create_node(&cfg, &format!("{tag}-count")).expect("node");
    let name = ServiceNames::new(&prefix).feedback_ready;
    let ev = node
        .service_builder(&ServiceName::new(&name).expect("service name"))
        .event()
        .open()
        .expect("the plant's feedback-ready event");
    let readings = (0..50)
        .map(|_| {
            std::thread::sleep(Duration::from_millis(20));
            ev.dynamic_config().number_of_listeners()
        })
        .collect();
    let out = soak.wait_with_output().expect("soak ends");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{wait}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let json = std::fs::read_to_string(dir.join("soak.json")).expect("soak.json");
    let _ = std::fs::remove_dir_all(&dir);
    (
        readings,
        serde_json::from_str(&json).expect("soak.json is JSON"),
    )
}

/// The controller's loop closed: it answered the plant's feedback, measured round trips, and
/// followed the repeating 10 -> 40 mm step (RMS 4-5 mm here, mostly the step itself; a
/// controller that never moved the plant off 10 mm would be near 30 mm).
fn assert_tracks(wait: &str, r: &serde_json::Value) {
    let c = &r["controller"];
    let n = |k: &str| c[k].as_u64().unwrap_or(0);
    assert!(n("feedback_received") > 1000, "{wait}: {c}");
    assert!(
        c["round_trip"]["count"].as_u64().unwrap_or(0) > 1000,
        "{wait}: {c}"
    );
    let rms = c["tracking_rms_m"].as_f64().unwrap_or(f64::NAN);
    assert!(rms < 0.008, "{wait}: tracking RMS {rms} m: {c}");
    assert_eq!(c["wait"], wait, "{c}");
}

#[test]
fn a_polling_controller_leaves_the_plants_notify_without_a_listener() {
    // one after the other: two soaks at once on a two-CPU machine would mostly measure each
    // other
    let (poll, r) = soak_watching_listeners("poll", 3);
    assert!(poll.iter().all(|&n| n == 0), "poll: listeners {poll:?}");
    assert_tracks("poll", &r);
    assert!(
        r["controller"]["empty_polls"].as_u64().unwrap_or(0) > 0,
        "{}",
        r["controller"]
    );

    // the same soak waiting on the event: its controller's listener is seen
    let (event, r) = soak_watching_listeners("event", 3);
    assert!(event.iter().all(|&n| n == 1), "event: listeners {event:?}");
    assert_tracks("event", &r);
    assert_eq!(r["controller"]["empty_polls"], 0, "{}", r["controller"]);
}

#[test]
fn a_polling_controller_gives_up_on_a_silent_plant() {
    let rig = TestRig::new("ctlwait-idle");
    let cfg = rig.config(&[]);
    let mut plant = rig.spawn_plant("plant", &[], &[]);
    let mut ctl = rig.spawn_controller(
        "ctl",
        &[
            "--wait",
            "poll",
            "--poll-interval-us",
            "200",
            "--idle-exit-s",
            "1",
        ],
    );
    let w = StatusWatcher::connect(&cfg, "ctlwait-idle-watch", T).expect("plant status");
    status_until(&w, T, |s| s.commands_received > 100).expect("the polling controller commands");
    plant.signal(libc::SIGKILL);
    assert_eq!(plant.wait(T), None);
    // the silence is noticed while polling: the controller ends with its error
    assert_eq!(ctl.wait(T), Some(1), "{}", ctl.stderr_text());
    let err = ctl.stderr_text();
    assert!(
        err.contains("no feedback from the plant") && err.contains("polling every 200 us"),
        "{err}"
    );
}
