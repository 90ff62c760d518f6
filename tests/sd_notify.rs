//! `Type=notify`: the plant tells systemd it is ready, keeps the watchdog fed while its loop
//! runs, and says when it stops (the protocol over `$NOTIFY_SOCKET`).

mod common;

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use common::{wait_for, TestRig};

#[test]
fn ready_watchdog_and_stopping_reach_the_notify_socket() {
    let rig = TestRig::new("notify");
    let sock_path = rig.dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).expect("bind");
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");

    let mut cmd = std::process::Command::new(common::PLANT);
    cmd.arg("run")
        .args(["--set", &rig.sets()[0], "--out"])
        .arg(rig.dir.join("plant"))
        .env("NOTIFY_SOCKET", &sock_path)
        .env("WATCHDOG_USEC", "200000")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    let mut plant = cmd.spawn().expect("spawn");
    let watch = rig.connect("notify-watch");
    wait_for(&watch, Duration::from_secs(20), |_| true).expect("plant up");

    let mut got: Vec<String> = Vec::new();
    let mut buf = [0u8; 512];
    let start = Instant::now();
    // READY once, then at least three keep-alives (every 100 ms for a 200 ms watchdog)
    while start.elapsed() < Duration::from_secs(20)
        && got.iter().filter(|m| m.as_str() == "WATCHDOG=1").count() < 3
    {
        if let Ok(n) = sock.recv(&mut buf) {
            got.push(String::from_utf8_lossy(&buf[..n]).to_string());
        }
    }
    assert!(
        got[0].starts_with("READY=1\nSTATUS=serving test/notify-"),
        "{got:?}"
    );
    assert!(
        got.iter().filter(|m| m.as_str() == "WATCHDOG=1").count() >= 3,
        "{got:?}"
    );

    // SIGTERM: STOPPING=1 before the exit
    unsafe {
        libc::kill(plant.id() as i32, libc::SIGTERM);
    }
    let start = Instant::now();
    let mut stopping = false;
    while start.elapsed() < Duration::from_secs(20) && !stopping {
        if let Ok(n) = sock.recv(&mut buf) {
            stopping = &buf[..n] == b"STOPPING=1";
        }
    }
    assert!(stopping, "no STOPPING=1 after SIGTERM: {got:?}");
    assert!(plant.wait().expect("wait").success());
}
