//! The example controller cleans up after dead iceoryx2 nodes only while the plant is silent.
//!
//! The clean-up reads every node's files on the machine; in a debug build on a loaded machine
//! a call took 40-80 ms, longer than the plant's 50 ms watchdog. Called every 200 ms while
//! feedback flowed, it tripped the watchdog several times a second (the demo's and the soak's
//! tests failed under load from it). Here a dead node sits beside a running plant and its
//! controller: it must still be there after the controller has answered a thousand ticks
//! (over a second of its loop), and gone once the plant is killed and the controller hears
//! nothing. The rig has an iceoryx2 root of its own, so no other process cleans up in it.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::{iceoryx2_config, StatusWatcher};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

mod common;
use common::{status_until, TestRig, PLANT};

const T: Duration = Duration::from_secs(30);

/// The nodes of the rig's iceoryx2 root: (name, dead).
fn nodes(cfg: &HilConfig) -> Vec<(String, bool)> {
    let iox = iceoryx2_config(cfg).expect("iceoryx2 config");
    let mut v = Vec::new();
    Node::<ipc::Service>::list(&iox, |state| {
        let (view_name, dead) = match &state {
            NodeState::Alive(n) => (
                n.details().as_ref().map(|d| d.name().as_str().to_string()),
                false,
            ),
            NodeState::Dead(n) => (
                n.details().as_ref().map(|d| d.name().as_str().to_string()),
                true,
            ),
            _ => (None, false),
        };
        v.push((view_name.unwrap_or_default(), dead));
        CallbackProgression::Continue
    })
    .expect("list nodes");
    v
}

/// Polls [`nodes`] until `pred` holds; returns whether it did within [`T`].
fn nodes_until(cfg: &HilConfig, pred: impl Fn(&[(String, bool)]) -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < T {
        if pred(&nodes(cfg)) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Waits until a status sample shows at least `n` commands applied; returns its count.
fn commands_at_least(w: &StatusWatcher, n: u64) -> Option<u64> {
    status_until(w, T, |s| s.commands_received >= n).map(|s| s.commands_received)
}

#[test]
fn the_controller_cleans_up_dead_nodes_only_while_the_plant_is_silent() {
    let rig = TestRig::new("ctlcleanup");
    // an iceoryx2 root of the rig's own
    let shipped = std::fs::read_to_string("hil-config/iceoryx2.toml").expect("iceoryx2.toml");
    let root = format!("root-path = \"{}/\"", rig.dir.join("iox").display());
    let text = shipped.replace("root-path = \"/tmp/iceoryx2/\"", &root);
    assert_ne!(text, shipped, "the shipped file sets root-path");
    let iox_file = rig.dir.join("iceoryx2.toml");
    std::fs::write(&iox_file, text).expect("write iceoryx2.toml");
    let iox_set = format!("ipc.iceoryx2_config=\"{}\"", iox_file.display());
    let cfg = rig.config(&[&iox_set]);

    let mut plant = rig.spawn_plant("plant", &[&iox_set], &[]);
    let mut ctl = rig.spawn_controller("ctl", &["--set", &iox_set]);
    let w = StatusWatcher::connect(&cfg, "cleanup-watch", T).expect("plant status");
    commands_at_least(&w, 1).expect("the controller commands the plant");

    // a dead node: a client of another (absent) plant, killed while it waits for it
    let mut dead = Command::new(PLANT);
    dead.args(["controller", "--set", &iox_set])
        .args(["--set", "ipc.service_prefix=\"test/nobody\""])
        .args(["--node-name", "dead-one", "--connect-timeout-s", "120"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut dead = dead.spawn().expect("spawn");
    let named =
        |v: &[(String, bool)], dead: bool| v.iter().any(|n| n.0 == "dead-one" && n.1 == dead);
    assert!(nodes_until(&cfg, |v| named(v, false)), "{:?}", nodes(&cfg));
    dead.kill().expect("SIGKILL");
    dead.wait().expect("reaped");
    // (a controller that cleans up while feedback flows removes it before it is seen here)
    assert!(
        nodes_until(&cfg, |v| named(v, true)),
        "the killed client's node was never listed dead: {:?}",
        nodes(&cfg)
    );

    // a thousand more commands: one a plant tick, so over a second of the controller's loop
    let c0 = commands_at_least(&w, 1).expect("status");
    commands_at_least(&w, c0 + 1000).expect("the controller keeps commanding");
    assert!(
        named(&nodes(&cfg), true),
        "the controller cleaned up while feedback flowed: {:?}",
        nodes(&cfg)
    );

    // the plant killed: silence, and the controller cleans up (the plant's node and the other)
    plant.signal(libc::SIGKILL);
    assert_eq!(plant.wait(T), None);
    assert!(
        nodes_until(&cfg, |v| v.iter().all(|n| !n.1)),
        "dead nodes left after the plant went silent: {:?}",
        nodes(&cfg)
    );
    ctl.signal(libc::SIGTERM);
    assert_eq!(ctl.wait(T), Some(0), "{}", ctl.stderr_text());
}
