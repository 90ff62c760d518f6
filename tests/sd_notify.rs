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

/// The system call thread `pid` of process `pid` is in (first field of /proc's `syscall`).
fn current_syscall(pid: u32) -> Option<i64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/syscall")).ok()?;
    s.split_whitespace().next()?.parse().ok()
}

#[test]
fn sigterm_the_moment_ready_is_sent_still_writes_the_report() {
    let rig = TestRig::new("notify-early-stop");
    let sock_path = rig.dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).expect("bind");
    sock.set_read_timeout(Some(Duration::from_secs(20)))
        .expect("timeout");
    // Fill the socket's queue, so that the plant's READY=1 blocks in sendto: the signal is
    // then sent while READY is being sent, deterministically, however fast either side is.
    let filler = UnixDatagram::unbound().expect("filler");
    filler.set_nonblocking(true).expect("non-blocking");
    let mut queued = 0;
    loop {
        match filler.send_to(b"FILL", &sock_path) {
            Ok(_) => queued += 1,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
            Err(e) => panic!("filling the notify socket: {e}"),
        }
    }
    assert!(queued > 0);

    let out = rig.dir.join("plant");
    let mut plant = std::process::Command::new(common::PLANT)
        .arg("run")
        .args(["--set", &rig.sets()[0], "--out"])
        .arg(&out)
        .env("NOTIFY_SOCKET", &sock_path)
        .env_remove("WATCHDOG_USEC")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(rig.dir.join("plant.stderr")).expect("stderr file"))
        .spawn()
        .expect("spawn");
    let pid = plant.id();
    // the main thread is in sendto only for READY=1 (nothing else is sent before it)
    let start = Instant::now();
    while current_syscall(pid) != Some(libc::SYS_sendto) {
        assert!(
            plant.try_wait().expect("try_wait").is_none(),
            "the plant exited before sending READY: {}",
            std::fs::read_to_string(rig.dir.join("plant.stderr")).unwrap_or_default()
        );
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the plant never reached READY"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    unsafe {
        libc::kill(pid as i32, libc::SIGTERM);
    }
    // let READY through, then expect the orderly stop
    let mut got = Vec::new();
    let mut buf = [0u8; 512];
    while !got.iter().any(|m: &String| m == "STOPPING=1") {
        match sock.recv(&mut buf) {
            Ok(n) => got.push(String::from_utf8_lossy(&buf[..n]).to_string()),
            Err(e) => panic!("no STOPPING=1 ({e}): {got:?}"),
        }
    }
    let status = plant.wait().expect("wait");
    assert_eq!(
        status.code(),
        Some(0),
        "killed by the signal instead of stopping: {status:?}; {}",
        std::fs::read_to_string(rig.dir.join("plant.stderr")).unwrap_or_default()
    );
    let messages: Vec<&String> = got.iter().filter(|m| m.as_str() != "FILL").collect();
    assert!(
        messages[0].starts_with("READY=1"),
        "READY=1 still reaches systemd: {got:?}"
    );
    assert!(out.join("summary.json").is_file(), "the report is written");
}
