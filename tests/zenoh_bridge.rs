//! Issue 15 part 2: a controller on another host over Zenoh. Two bridges over loopback (tcp on
//! 127.0.0.1, a free port): `bridge --zenoh --listen` beside the plant, `bridge --zenoh
//! --remote --connect` recreating the plant's services under another prefix (the
//! "controller's host"), and the test as the controller there. Checked: the open-loop step
//! response recorded by the plant equals, tick for tick from the tick the step was applied,
//! the one of a local controller; the round trip grows (the added delay); commands are never
//! applied out of order; a killed plant-side bridge is restarted without restarting the plant
//! and the loop resumes; payloads of the wrong size from the network are rejected and counted
//! by the bridge, a sample of the wrong ABI version is rejected and counted by the plant like a
//! local one.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{Proc, TestRig, PLANT};
use ehas_hil::config::HilConfig;
use ehas_hil::ipc::client::IoxController;
use ehas_hil::record::Recording;
use ehas_hil::rt::clock::monotonic_ns;
use ehas_hil::telemetry::tick::RxKind;
use zenoh::Wait;

/// The step: this current from `STEP_AFTER` feedbacks on.
const STEP_MA: f64 = 4.0;
const STEP_AFTER: u64 = 300;
/// Ticks of the step response compared.
const WINDOW: usize = 250;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn spawn_bridge(rig: &TestRig, tag: &str, args: &[&str]) -> Proc {
    let mut cmd = Command::new(PLANT);
    cmd.arg("bridge").arg("--zenoh").args(args);
    let stdout = rig.dir.join(format!("{tag}.stdout"));
    let stderr = rig.dir.join(format!("{tag}.stderr"));
    cmd.stdin(std::process::Stdio::null())
        .stdout(std::fs::File::create(&stdout).expect("stdout"))
        .stderr(std::fs::File::create(&stderr).expect("stderr"));
    Proc {
        child: Some(cmd.spawn().expect("spawn bridge")),
        stdout,
        stderr,
    }
}

/// What the controller saw: the plant ticks at which each command sequence was sent and
/// first echoed back (applied).
#[derive(Default)]
struct Loop {
    sent_at: std::collections::BTreeMap<u64, u64>,
    delays: Vec<u64>,
    last_echo: u64,
    seq: u64,
    first_tick: Option<u64>,
    last_tick: u64,
}

impl Loop {
    /// Sends the step command for the feedback `f` (0 mA, then `STEP_MA`).
    fn step(&mut self, ctl: &IoxController, f: &ehas_hil::wire::FeedbackFrame) {
        let t0 = *self.first_tick.get_or_insert(f.header.tick);
        self.last_tick = f.header.tick;
        let echo = f.header.command_sequence;
        if echo > self.last_echo {
            if let Some(k) = self.sent_at.get(&echo) {
                self.delays.push(f.header.tick - k);
            }
            self.last_echo = echo;
        }
        let mut c = ctl.command_frame().expect("frame");
        self.seq += 1;
        c.header.sequence = self.seq;
        c.header.send_time_ns = monotonic_ns();
        c.entries[0].current_ma = if f.header.tick - t0 >= STEP_AFTER {
            STEP_MA
        } else {
            0.0
        };
        ctl.send(&c).expect("send");
        self.sent_at.insert(self.seq, f.header.tick);
    }

    fn median_delay(&self) -> u64 {
        let mut d = self.delays.clone();
        d.sort_unstable();
        d.get(d.len() / 2).copied().unwrap_or(0)
    }
}

/// The recorded positions of actuator 0 from the first tick its applied current was the
/// step, and every applied command's sequence in tick order.
fn step_response(rec: &Path) -> (Vec<f64>, Vec<u64>, u64) {
    let mut r = Recording::open(rec).expect("open");
    let mut pos = Vec::new();
    let mut seqs = Vec::new();
    let mut rejected = 0;
    let mut stepped = false;
    while let Some(f) = r.next_tick() {
        let f = f.expect("frame");
        let a = &f.actuators[0];
        stepped |= a.applied.current_ma == STEP_MA;
        if stepped && pos.len() < WINDOW {
            pos.push(a.feedback.position_m);
        }
        match f.plant.rx {
            RxKind::Applied => seqs.push(f.plant.command.sequence),
            RxKind::Rejected => rejected += 1,
            RxKind::None => {}
        }
    }
    (pos, seqs, rejected)
}

fn config(prefix: &str) -> HilConfig {
    HilConfig::load(
        Path::new("hil-config/gt-fuel.toml"),
        &[format!("ipc.service_prefix=\"{prefix}\"")],
    )
    .expect("config")
}

/// A local controller: the reference step response and round trip.
fn local_run(rig: &TestRig) -> (Vec<f64>, u64) {
    let rec = rig.dir.join("local.ehr");
    let mut plant = rig.spawn_plant(
        "plant-local",
        &[],
        &["--duration", "20s", "--record", &rec.display().to_string()],
    );
    let ctl = rig.connect("ctl-local");
    let mut l = Loop::default();
    while l
        .first_tick
        .is_none_or(|t| l.last_tick < t + STEP_AFTER + 400)
    {
        if let Some(f) = ctl.wait_feedback(Duration::from_millis(100)).expect("fb") {
            l.step(&ctl, &f);
        }
    }
    plant.signal(libc::SIGINT);
    assert_eq!(plant.wait(Duration::from_secs(20)), Some(0));
    let (pos, seqs, _) = step_response(&rec);
    assert_eq!(pos.len(), WINDOW);
    assert!(
        (pos[WINDOW - 1] - pos[0]).abs() > 1e-4,
        "the step moves the piston: {} -> {} m",
        pos[0],
        pos[WINDOW - 1]
    );
    assert!(seqs.windows(2).all(|w| w[0] < w[1]));
    (pos, l.median_delay())
}

/// From a third Zenoh session on the plant-side bridge's endpoint: three payloads of the wrong
/// size, then a command frame of a wrong ABI version, on the command key. Returns once the
/// bridge's subscriber matches, the four sent (reliable, in order, on one publisher).
fn bad_payloads(endpoint: &str, key: &str) -> zenoh::Session {
    let o = ehas_hil::bridge::BridgeOptions {
        connect: vec![endpoint.to_string()],
        ..Default::default()
    };
    let s = zenoh::open(ehas_hil::bridge::zenoh_config(&o).expect("config"))
        .wait()
        .expect("session");
    let p = s
        .declare_publisher(key.to_string())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .expect("pub");
    // the bridge's subscriber must be known here, or the puts go nowhere
    let listener = p.matching_listener().wait().expect("matching listener");
    if !p.matching_status().wait().expect("matching").matching() {
        while let Ok(m) = listener.recv() {
            if m.matching() {
                break;
            }
        }
    }
    for b in [vec![1u8; 10], Vec::new(), vec![0u8; 5000]] {
        p.put(b).wait().expect("put");
    }
    let mut c = ehas_hil::wire::CommandFrame::default();
    c.header.version = 99;
    c.header.count = 1;
    c.header.sequence = 1 << 40;
    c.header.send_time_ns = monotonic_ns();
    p.put(ehas_hil::bridge::frame_bytes(&c).to_vec())
        .wait()
        .expect("put");
    s
}

/// The plant (recording to `remote.ehr`, 60 s at most), its bridge listening on a free
/// loopback port and the remote bridge recreating its services under `<prefix>-remote`.
struct Remote {
    plant: Proc,
    /// The plant's recording.
    rec: PathBuf,
    /// The plant-side bridge (replaced once, killed, during the run).
    pb: Proc,
    /// The remote bridge.
    rb: Proc,
    /// The plant-side bridge's endpoint.
    ep: String,
    /// The plant's service prefix setting, for the plant-side bridge's restart.
    plant_set: String,
    prefix: String,
}

/// What the remote controller's loop saw.
struct RemoteLoop {
    l: Loop,
    /// The last tick before the plant-side bridge was killed.
    killed: Option<u64>,
    /// The session that sent the bad payloads (kept open to the end of the test).
    bad: Option<zenoh::Session>,
}

/// The plant-side bridge: the plant's services (`plant_set`) listened for on `ep`.
fn spawn_plant_bridge(rig: &TestRig, tag: &str, plant_set: &str, ep: &str) -> Proc {
    spawn_bridge(rig, tag, &["--set", plant_set, "--listen", ep])
}

impl Remote {
    /// Starts the plant, then the plant-side bridge, then the remote one.
    fn start(rig: &TestRig) -> Remote {
        let rec = rig.dir.join("remote.ehr");
        let plant = rig.spawn_plant(
            "plant",
            &[],
            &["--duration", "60s", "--record", &rec.display().to_string()],
        );
        let ep = format!("tcp/127.0.0.1:{}", free_port());
        let plant_set = format!("ipc.service_prefix=\"{}\"", rig.prefix);
        let prefix = format!("{}-remote", rig.prefix);
        let remote_set = format!("ipc.service_prefix=\"{prefix}\"");
        let pb = spawn_plant_bridge(rig, "bridge-plant", &plant_set, &ep);
        let rb = spawn_bridge(
            rig,
            "bridge-remote",
            &[
                "--remote",
                "--set",
                &remote_set,
                "--key-prefix",
                &rig.prefix,
                "--connect",
                &ep,
            ],
        );
        Remote {
            plant,
            rec,
            pb,
            rb,
            ep,
            plant_set,
            prefix,
        }
    }

    /// The step loop from the remote prefix: at 1200 ticks into it the plant-side bridge is
    /// killed and a new one started; 300 commands later the bad payloads are sent, the
    /// controller pausing until the plant has rejected one; then 800 commands after the
    /// restart in all.
    fn run_loop(&mut self, rig: &TestRig, ctl: &IoxController) -> RemoteLoop {
        let mut run = RemoteLoop {
            l: Loop::default(),
            killed: None,
            bad: None,
        };
        let mut rejected_seen = false;
        let deadline = Instant::now() + Duration::from_secs(45);
        // commands sent after the restart (the loop runs this many after it before it ends)
        let mut after_restart = 0u32;
        // the longest stretch of plant ticks without feedback here (the restart's)
        let (mut gap, mut prev_tick) = (0, None);
        while !rejected_seen || after_restart < 800 {
            assert!(Instant::now() < deadline, "{}", self.rb.stderr_text());
            let Some(f) = ctl.wait_feedback(Duration::from_millis(100)).expect("fb") else {
                continue;
            };
            if run.bad.is_some() && !rejected_seen {
                // the controller pauses until the plant has seen the bad sample (a command of
                // its arriving in the same tick would supersede it, unjudged)
                rejected_seen = f.entries[0].commands_rejected > 0;
                continue;
            }
            if let Some(p) = prev_tick.replace(f.header.tick) {
                gap = gap.max(f.header.tick.saturating_sub(p));
            }
            run.l.step(ctl, &f);
            if run.killed.is_some() {
                after_restart += 1;
            }
            self.disturb(rig, &mut run, after_restart);
        }
        eprintln!("longest stretch without feedback (the bridge's restart): {gap} ticks");
        run
    }

    /// After the step of a feedback: kills and restarts the plant-side bridge at 1200 ticks
    /// into the loop, sends the bad payloads 300 commands after the restart (each once).
    fn disturb(&mut self, rig: &TestRig, run: &mut RemoteLoop, after_restart: u32) {
        let rel = run.l.first_tick.map_or(0, |t| run.l.last_tick - t);
        if rel >= 1200 && run.killed.is_none() {
            // the plant-side bridge dies; a new one takes over, the plant runs on
            self.pb.signal(libc::SIGKILL);
            let _ = self.pb.wait(Duration::from_secs(10));
            run.killed = Some(run.l.last_tick);
            self.pb = spawn_plant_bridge(rig, "bridge-plant-2", &self.plant_set, &self.ep);
        }
        if after_restart >= 300 && run.bad.is_none() {
            run.bad = Some(bad_payloads(&self.ep, &format!("{}/command", rig.prefix)));
        }
    }

    /// Stops both bridges (each exits 0) and the plant (0); returns the plant-side bridge's
    /// counters (its JSON on stdout).
    fn stop(mut self) -> serde_json::Value {
        self.pb.signal(libc::SIGTERM);
        assert_eq!(
            self.pb.wait(Duration::from_secs(10)),
            Some(0),
            "{}",
            self.pb.stderr_text()
        );
        let counters: serde_json::Value =
            serde_json::from_str(self.pb.stdout_text().trim()).expect("counters JSON");
        self.rb.signal(libc::SIGTERM);
        assert_eq!(
            self.rb.wait(Duration::from_secs(10)),
            Some(0),
            "{}",
            self.rb.stderr_text()
        );
        self.plant.signal(libc::SIGINT);
        assert_eq!(self.plant.wait(Duration::from_secs(20)), Some(0));
        counters
    }
}

#[test]
fn a_remote_controller_closes_the_loop_over_two_bridges() {
    let rig = TestRig::new("zbridge");
    let (local, local_delay) = local_run(&rig);
    let mut remote = Remote::start(&rig);
    let ctl = IoxController::connect(
        &config(&remote.prefix),
        "ctl-remote",
        Duration::from_secs(30),
    )
    .unwrap_or_else(|e| panic!("{e}\n{}", remote.rb.stderr_text()));
    let run = remote.run_loop(&rig, &ctl);
    let rec = remote.rec.clone();
    let counters = remote.stop();

    let (positions, seqs, rejected) = step_response(&rec);
    assert_same_response(&positions, &local, &run.l, local_delay);
    // never reordered: every applied sample newer than the one before
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "commands applied out of order"
    );
    assert_resumed(&run, &seqs);
    // the restarted bridge counted its three bad sizes; the plant rejected the bad version
    assert_eq!(counters["rejected_bad_size"], 3, "{counters}");
    assert!(
        counters["commands"].as_u64().unwrap_or(0) >= 700,
        "{counters}"
    );
    assert!(rejected >= 1, "the plant rejected the wrong-version sample");
}

/// The step response over the bridges (`remote`) is the local one, and the round trip of the
/// remote loop `l` is at least the local one.
fn assert_same_response(remote: &[f64], local: &[f64], l: &Loop, local_delay: u64) {
    assert_eq!(remote.len(), WINDOW);
    assert_eq!(
        remote, local,
        "the step response over the bridges is the local one"
    );
    assert!(
        l.median_delay() >= local_delay,
        "round trip in ticks: remote {} < local {local_delay}",
        l.median_delay()
    );
    eprintln!(
        "round trip (feedback tick to the tick applying the reply): local {local_delay}, over the bridges {} ticks",
        l.median_delay()
    );
}

/// The loop ran on after the restart: a command sent over 200 ticks after the kill was
/// applied (or a newer one was), by the applied sequences `seqs`.
fn assert_resumed(run: &RemoteLoop, seqs: &[u64]) {
    let k = run.killed.expect("the bridge was killed");
    let after = run
        .l
        .sent_at
        .iter()
        .find(|(_, t)| **t > k + 200)
        .map(|(s, _)| *s);
    let after = after.expect("commands after the restart");
    assert!(seqs.contains(&after) || seqs.iter().any(|s| *s > after));
}
