//! Record a live run, then replay it: bit-identical re-simulation, identical recordings of
//! the same inputs, fault changes while running, and damaged files at the command line.

mod common;

use std::process::Command;
use std::time::Duration;

use common::{wait_for, TestRig, PLANT};
use ehas_hil::record::Recording;
use ehas_hil::telemetry::tick::TickRecord;

const T: Duration = Duration::from_secs(30);

/// The frames of a one-actuator recording, as format-1 records (one status word).
fn frames(path: &std::path::Path) -> Vec<TickRecord> {
    v1_records(
        Recording::open(path)
            .expect("open")
            .read_all()
            .expect("frames"),
    )
}

fn v1_records(frames: Vec<ehas_hil::record::TickFrame>) -> Vec<TickRecord> {
    frames
        .iter()
        .map(|f| ehas_hil::record::v1::to_v1(f).expect("one actuator"))
        .collect()
}

/// Everything of a frame except its timings (wall-clock and CPU times, publish time).
fn untimed(r: &TickRecord) -> TickRecord {
    let mut r = *r;
    (r.deadline_ns, r.wake_ns, r.end_ns) = (0, 0, 0);
    (r.receive_ns, r.step_ns, r.publish_ns, r.cpu_ns) = (0, 0, 0, 0);
    r.feedback.publish_time_ns = 0;
    r
}

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(PLANT).args(args).output().expect("runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

/// A live recording with a controller, a fault schedule from the start and one change of it
/// while running.
fn record_live(rig: &TestRig) -> std::path::PathBuf {
    let rec = rig.dir.join("live.ehr");
    let rec_s = rec.display().to_string();
    let mut plant = rig.spawn_plant(
        "plant",
        &[],
        &[
            "--record",
            &rec_s,
            "--faults",
            "hil-config/faults/sensor-faults.toml",
        ],
    );
    let watch = rig.connect("rec-watch");
    let mut ctl = rig.spawn_controller("ctl", &["--repeat", "--max-feedback", "2500"]);
    wait_for(&watch, T, |f| f.tick > 500 && f.command_sequence > 0).expect("running");
    // change the faults while running: an internal leak replaces the sensor faults
    let mut sets = Vec::new();
    for s in rig.sets() {
        sets.push("--set".to_string());
        sets.push(s);
    }
    let mut args = vec!["faults".to_string()];
    args.extend(sets);
    args.extend([
        "apply".to_string(),
        "hil-config/faults/internal-leak.toml".to_string(),
    ]);
    let args_ref: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, text) = run(&args_ref);
    assert_eq!(code, 0, "{text}");
    let leak = wait_for(&watch, T, |f| {
        f.fault_mask & ehas_hil::faults::FAULT_INTERNAL_LEAKAGE != 0
    })
    .expect("the new schedule took effect");
    assert_eq!(
        leak.fault_mask & ehas_hil::faults::FAULT_SENSOR_MASK,
        0,
        "the old schedule is gone"
    );
    assert_eq!(
        ctl.wait(Duration::from_secs(60)),
        Some(0),
        "{}",
        ctl.stderr_text()
    );
    plant.signal(libc::SIGTERM);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    assert!(
        plant.stdout_text().contains("recording: "),
        "{}",
        plant.stdout_text()
    );
    rec
}

#[test]
fn record_then_replay() {
    let rig = TestRig::new("replay");
    let rec = record_live(&rig);
    let mut opened = Recording::open(&rec).expect("open");
    let live = v1_records(opened.read_all().expect("frames"));
    assert!(live.len() > 2500, "{} frames", live.len());
    let trailer = opened
        .status()
        .trailer
        .expect("a complete recording has its trailer");
    assert_eq!(
        trailer.frames,
        live.len() as u64,
        "the trailer counts tick frames only"
    );
    assert_eq!(
        opened.status().fault_changes_seen,
        1,
        "one schedule change recorded"
    );
    assert!(
        live.iter().any(|r| r.fault_swap),
        "the change is marked in the recording"
    );

    // inspect: one summary, the faults named
    let (code, text) = run(&["inspect", &rec.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("internal_leakage") && text.contains("lvdt"),
        "{text}"
    );

    // re-simulation with the recorded configuration: bit for bit, and says so
    let r1 = rig.dir.join("resim1.ehr");
    let r2 = rig.dir.join("resim2.ehr");
    for out in [&r1, &r2] {
        let (code, text) = run(&[
            "replay",
            &rec.display().to_string(),
            "--resimulate",
            "--out",
            &out.display().to_string(),
        ]);
        assert_eq!(code, 0, "{text}");
        assert!(text.contains("IDENTICAL"), "{text}");
    }
    // two recordings of the same inputs are identical, timing fields aside
    let (a, b) = (frames(&r1), frames(&r2));
    assert_eq!(a.len(), live.len());
    for ((x, y), l) in a.iter().zip(&b).zip(&live) {
        assert_eq!(untimed(x), untimed(y));
        assert_eq!(untimed(x).feedback, untimed(l).feedback);
    }

    // a what-if: another valve damping answers what the plant would have done
    let (code, text) = run(&[
        "replay",
        &rec.display().to_string(),
        "--resimulate",
        "--set",
        "valve.zeta=0.3",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("what-if: first difference at tick"), "{text}");

    // a truncated copy: inspect says so, replay runs up to the last complete frame
    let bytes = std::fs::read(&rec).expect("read");
    let cut = rig.dir.join("cut.ehr");
    std::fs::write(&cut, &bytes[..bytes.len() - 1000]).expect("write");
    let (code, text) = run(&["inspect", &cut.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(text.to_lowercase().contains("truncated"), "{text}");
    let (code, text) = run(&["replay", &cut.display().to_string(), "--resimulate"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("IDENTICAL") && text.contains("cut short"),
        "{text}"
    );

    // a corrupted byte in the middle and a wrong version: clear errors, no panic
    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x40;
    let bad_p = rig.dir.join("bad.ehr");
    std::fs::write(&bad_p, &bad).expect("write");
    let (code, text) = run(&["replay", &bad_p.display().to_string(), "--resimulate"]);
    assert_ne!(code, 0);
    assert!(
        text.contains("corrupt frame") && !text.contains("panicked"),
        "{text}"
    );
    let mut v = bytes;
    v[8] = 9; // format version
    let v_p = rig.dir.join("v9.ehr");
    std::fs::write(&v_p, &v).expect("write");
    let (code, text) = run(&["inspect", &v_p.display().to_string()]);
    assert_ne!(code, 0);
    assert!(
        text.contains("version") && !text.contains("panicked"),
        "{text}"
    );
}

#[test]
fn a_writer_that_falls_behind_drops_counted_frames_and_the_loop_keeps_its_tick() {
    let rig = TestRig::new("droprec");
    // a 16-record ring drained every 20 ms cannot hold 20 ticks: records are dropped, counted
    let rec = rig.dir.join("drops.ehr");
    let mut plant = rig.spawn_plant(
        "plant",
        &["telemetry.ring_capacity=16"],
        &["--record", &rec.display().to_string(), "--duration", "1s"],
    );
    let code = plant.wait(T);
    let out = plant.stdout_text();
    assert_eq!(code, Some(1), "dropped frames make the run exit 1: {out}");
    assert!(
        out.contains("dropped") && !out.contains(" 0 dropped"),
        "{out}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary"),
    )
    .expect("json");
    let dropped = summary["records_dropped"].as_u64().unwrap_or(0);
    let ticks = summary["ticks"].as_u64().unwrap_or(0);
    assert!(
        dropped > 0 && ticks > 800,
        "the loop kept its tick: {summary}"
    );
    // the file reads to its end; the missing ticks are visible; re-simulation says why it stops
    let (code, text) = run(&["inspect", &rec.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains(&format!("{dropped} records upstream")),
        "{text}"
    );
    let (code, text) = run(&["replay", &rec.display().to_string(), "--resimulate"]);
    assert_ne!(code, 0);
    assert!(text.contains("frames dropped while recording"), "{text}");
}

/// A recording made without a plant: the engine stepped `ticks` times with no command, in the
/// format the live recorder writes (re-simulates bit for bit). `order` rewrites the ticks of
/// the frames written (e.g. to repeat one); `header` edits the header.
fn synthetic(
    path: &std::path::Path,
    ticks: u64,
    order: &dyn Fn(u64) -> Vec<u64>,
    header: &dyn Fn(&mut ehas_hil::record::RecordingHeader),
) {
    use ehas_hil::config::HilConfig;
    use ehas_hil::faults::FaultSchedule;
    use ehas_hil::record::{Recorder, RecordingHeader};
    use ehas_hil::rt::engine::{Engine, PlantMode};
    let cfg = HilConfig::load(std::path::Path::new("hil-config/gt-fuel.toml"), &[]).expect("cfg");
    let faults_toml =
        std::fs::read_to_string("hil-config/faults/internal-leak.toml").expect("faults");
    let sched = FaultSchedule::from_toml_str("f", &faults_toml, cfg.tick_s()).expect("f");
    let mut engine = Engine::with_faults(&cfg, PlantMode::Simplified, &sched);
    let mut h = RecordingHeader::new(
        "simplified",
        (cfg.tick_s() * 1e9).round() as u64,
        cfg.to_toml(),
        faults_toml,
        "synthetic".into(),
        ehas_hil::record::RecordedActuator::select(&engine.description(), None).expect("all"),
    );
    header(&mut h);
    let mut frames = Vec::new();
    for _ in 0..ticks {
        let out = engine.tick(None, false);
        let plant = ehas_hil::telemetry::tick::PlantTick {
            published: true,
            feedback: out.feedback.header,
            ..Default::default()
        };
        let actuators = out
            .actuators
            .iter()
            .zip(out.feedback.active())
            .map(|(a, e)| ehas_hil::telemetry::tick::ActuatorTick {
                applied: (&a.inputs).into(),
                feedback: *e,
                ..Default::default()
            })
            .collect();
        frames.push(ehas_hil::record::TickFrame { plant, actuators });
    }
    let mut w = Recorder::create(path, &h).expect("create");
    for k in 0..ticks {
        for t in order(k) {
            w.write_frame(&frames[t as usize]);
        }
    }
    w.finish().expect("finish");
}

fn in_order(k: u64) -> Vec<u64> {
    vec![k]
}

/// Issue 7 item 12: `inspect` of a corrupt file names the frame and exits non-zero (a cut
/// file still exits 0).
#[test]
fn inspect_exits_non_zero_on_a_corrupt_file() {
    let rig = TestRig::new("inspect-corrupt");
    let rec = rig.dir.join("r.ehr");
    synthetic(&rec, 50, &in_order, &|_| {});
    let bytes = std::fs::read(&rec).expect("read");
    // the length field of the last tick frame (before the 36-byte trailer), one bit flipped
    let frame_bytes = Recording::open(&rec)
        .expect("open")
        .header()
        .tick_frame_bytes();
    let last = bytes.len() - 36 - frame_bytes;
    let mut bad = bytes.clone();
    bad[last + 1] ^= 0x02;
    let bad_p = rig.dir.join("bad.ehr");
    std::fs::write(&bad_p, &bad).expect("write");
    let (code, text) = run(&["inspect", &bad_p.display().to_string()]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains(&format!("corrupt frame 49 at byte offset {last}")),
        "{text}"
    );
    assert!(!text.contains("TRUNCATED"), "{text}");
    let (code, text) = run(&["inspect", &rec.display().to_string(), "--json"]);
    assert_eq!(code, 0, "{text}");
    let cut = rig.dir.join("cut.ehr");
    std::fs::write(&cut, &bytes[..last + 100]).expect("write");
    let (code, text) = run(&["inspect", &cut.display().to_string()]);
    assert_eq!(code, 0, "a cut is not corruption: {text}");
    assert!(text.contains("TRUNCATED"), "{text}");
}

/// Issue 7 item 13: `inspect --csv`, `replay --csv` and `replay --fdl FILE` refuse an existing
/// file unless `--force`, and never write over the input.
#[test]
fn outputs_are_not_overwritten_without_force_and_never_the_input() {
    let rig = TestRig::new("no-overwrite");
    let rec = rig.dir.join("r.ehr");
    synthetic(&rec, 300, &in_order, &|_| {});
    let original = std::fs::read(&rec).expect("read");
    let r = rec.display().to_string();
    let keep = rig.dir.join("keep.txt");
    let k = keep.display().to_string();
    let link = rig.dir.join("link.ehr");
    std::os::unix::fs::symlink(&rec, &link).expect("symlink");
    let l = link.display().to_string();
    let cases: [&[&str]; 3] = [
        &["inspect", &r, "--csv"],
        &["replay", &r, "--resimulate", "--csv"],
        &["replay", &r, "--resimulate", "--fdl"],
    ];
    for case in cases {
        std::fs::write(&keep, "keep me").expect("write");
        let mut args = case.to_vec();
        args.push(&k);
        let (code, text) = run(&args);
        assert_ne!(code, 0, "{args:?}: {text}");
        assert!(text.contains("exists already"), "{args:?}: {text}");
        assert!(text.contains("--force"), "{args:?}: {text}");
        assert!(
            !text.contains("re-simulated"),
            "refused before any work: {text}"
        );
        assert_eq!(std::fs::read_to_string(&keep).expect("keep"), "keep me");
        args.push("--force");
        let (code, text) = run(&args);
        assert_eq!(code, 0, "{args:?}: {text}");
        assert_ne!(std::fs::read_to_string(&keep).expect("keep"), "keep me");
        // the input, by its name or through a link, even with --force
        for input in [&r, &l] {
            let mut args = case.to_vec();
            args.extend([input.as_str(), "--force"]);
            let (code, text) = run(&args);
            assert_ne!(code, 0, "{args:?}: {text}");
            assert!(text.contains("that is the input recording"), "{text}");
            assert_eq!(std::fs::read(&rec).expect("read"), original);
        }
    }
    // a new file is simply created; a character device is written as it is
    let fresh = rig.dir.join("fresh.csv");
    let (code, text) = run(&["inspect", &r, "--csv", &fresh.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(fresh.exists());
    let (code, text) = run(&["inspect", &r, "--csv", "/dev/null"]);
    assert_eq!(code, 0, "{text}");
}

/// Issue 7 item 14: a FIFO given as the recording is refused with one line, not waited on.
#[test]
fn a_fifo_input_is_refused_with_one_line() {
    let rig = TestRig::new("fifo-in");
    let fifo = rig.dir.join("in.fifo");
    let c = std::ffi::CString::new(fifo.to_str().expect("utf-8")).expect("c");
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    for cmd in [
        vec!["inspect", fifo.to_str().expect("utf-8")],
        vec!["replay", fifo.to_str().expect("utf-8"), "--resimulate"],
    ] {
        let mut child = Command::new(PLANT)
            .args(&cmd)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        // a reader that blocks on the FIFO never exits: give up (and fail) after T
        let start = std::time::Instant::now();
        while child.try_wait().expect("wait").is_none() && start.elapsed() < T {
            std::thread::sleep(Duration::from_millis(20));
        }
        if child.try_wait().expect("wait").is_none() {
            let _ = child.kill();
            panic!("{cmd:?} blocked on a FIFO");
        }
        let out = child.wait_with_output().expect("output");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{cmd:?}");
        assert!(err.contains("is a FIFO, not a regular file"), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    }
}

/// Issue 7 item 15: replay refuses a fault schedule that does not match its hash, as it does
/// a configuration; a repeated tick is reported as such.
#[test]
fn replay_refuses_a_fault_hash_mismatch_and_names_a_repeated_tick() {
    let rig = TestRig::new("faults-hash");
    let good = rig.dir.join("good.ehr");
    synthetic(&good, 300, &in_order, &|_| {});
    let (code, text) = run(&["replay", &good.display().to_string(), "--resimulate"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("IDENTICAL"), "{text}");

    let bad = rig.dir.join("bad.ehr");
    synthetic(&bad, 300, &in_order, &|h| h.faults_hash ^= 1);
    let (code, text) = run(&["replay", &bad.display().to_string(), "--resimulate"]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains("the embedded fault schedule does not match its hash"),
        "{text}"
    );
    let (code, text) = run(&["inspect", &bad.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("fault schedule hash") && text.contains("MISMATCH"),
        "{text}"
    );

    let dup = rig.dir.join("dup.ehr");
    synthetic(
        &dup,
        300,
        &|k| if k == 100 { vec![k, k] } else { vec![k] },
        &|_| {},
    );
    let (code, text) = run(&["replay", &dup.display().to_string(), "--resimulate"]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains("goes back from tick 100 to tick 100 (a duplicated frame)"),
        "{text}"
    );
    let (code, text) = run(&["inspect", &dup.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("1 duplicated, 0 backwards"), "{text}");
}

/// IPC for the loop that does nothing but, on one chosen receive, drains the record ring (the
/// non-real-time side catching up).
struct DrainOnce {
    calls: u64,
    drain_at: u64,
    ring: ehas_hil::telemetry::TickConsumer,
    parts: Vec<ehas_hil::telemetry::tick::ActuatorTick>,
    drained: Vec<TickRecord>,
}

impl DrainOnce {
    fn drain(&mut self) {
        while let Some(p) = self.ring.pop_tick(&mut self.parts) {
            self.drained
                .push(ehas_hil::record::v1_record(&p, &self.parts[0]));
        }
    }
}

impl ehas_hil::ipc::CommandSource for DrainOnce {
    fn take_newest(
        &mut self,
    ) -> Result<(Option<ehas_hil::wire::CommandFrame>, u32), ehas_hil::ipc::IpcError> {
        self.calls += 1;
        if self.calls == self.drain_at {
            self.drain();
        }
        Ok((None, 0))
    }
}

impl ehas_hil::ipc::FeedbackSink for DrainOnce {
    fn publish(
        &mut self,
        _: &ehas_hil::wire::FeedbackFrame,
    ) -> Result<(), ehas_hil::ipc::IpcError> {
        Ok(())
    }
    fn publish_shadow(
        &mut self,
        _: &ehas_hil::wire::ShadowFrame,
    ) -> Result<(), ehas_hil::ipc::IpcError> {
        Ok(())
    }
}

/// Issue 7 item 17 (real-time side): a fault schedule swap never lands on a record the ring
/// drops, so the record marking it always reaches the recorder (and the schedule text queued
/// for it is never paired with a later swap). The ring starts full; the swap waits for room.
#[test]
fn a_fault_swap_never_lands_on_a_dropped_record() {
    use ehas_hil::config::OverrunPolicy;
    use ehas_hil::faults::{FaultInjectors, FaultSchedule};
    use ehas_hil::rt::engine::{Engine, PlantMode};
    use ehas_hil::rt::looper::{LoopChannels, LoopSettings, RtLoop, SharedCounters};
    use ehas_hil::telemetry::tick::PlantTick;
    use ehas_hil::telemetry::{ring, tick_ring, HistSet};
    use std::sync::atomic::{AtomicBool, Ordering};

    let cfg =
        ehas_hil::config::HilConfig::load(std::path::Path::new("hil-config/gt-fuel.toml"), &[])
            .expect("config");
    let mut engine = Engine::new(&cfg, PlantMode::Simplified);
    let (mut rec_tx, rec_rx) = tick_ring(4, 1);
    // full: the non-real-time side is behind
    while rec_tx.push_tick(&PlantTick::default(), std::iter::empty()) {}
    let (full_tx, _full_rx) = ring::<Box<HistSet>>(4);
    let (_empty_tx, empty_rx) = ring::<Box<HistSet>>(4);
    let (mut faults_tx, faults_rx) = ring::<Box<FaultInjectors>>(4);
    let (faults_old_tx, mut faults_old_rx) = ring::<Box<FaultInjectors>>(4);
    let leak = FaultSchedule::load(
        std::path::Path::new("hil-config/faults/internal-leak.toml"),
        cfg.tick_s(),
    )
    .expect("faults");
    assert!(faults_tx.push(Box::new(FaultInjectors::new(
        &leak,
        &cfg.actuator_names(),
        cfg.tick_s()
    ))));
    let mut ch = LoopChannels {
        records: rec_tx,
        hist_full: full_tx,
        hist_empty: empty_rx,
        faults_in: Some(faults_rx),
        faults_out: Some(faults_old_tx),
    };
    let settings = LoopSettings {
        period_ns: 1_000_000,
        overrun: OverrunPolicy::Skip,
        max_catch_up_ticks: 0,
        halt_after_misses: 0,
        swap_every_wakeups: 0,
        max_ticks: Some(20),
    };
    let counters = SharedCounters::default();
    let mut io = DrainOnce {
        calls: 0,
        drain_at: 6, // the receive of tick 5 empties the ring
        ring: rec_rx,
        parts: Vec::new(),
        drained: Vec::new(),
    };
    let mut lp = RtLoop::new(settings, Box::new(HistSet::new(1_000_000_000)));
    lp.run(
        &mut engine,
        &mut io,
        &mut ch,
        &counters,
        &AtomicBool::new(false),
    );
    io.drain();
    let mut swaps = 0;
    while faults_old_rx.pop().is_some() {
        swaps += 1;
    }
    let marked: Vec<u64> = io
        .drained
        .iter()
        .filter(|r| r.fault_swap)
        .map(|r| r.feedback.tick)
        .collect();
    assert!(counters.records_dropped.load(Ordering::Relaxed) > 0);
    assert_eq!(swaps, 1, "the schedule was swapped in");
    assert_eq!(
        marked,
        [5],
        "the swap's record reached the ring: at the first tick with room"
    );
}

/// A command whose files may not grow past `bytes` (RLIMIT_FSIZE: a write past it fails with
/// EFBIG, as on a full disk; SIGXFSZ ignored so the write returns the error).
fn with_file_limit(cmd: &mut Command, bytes: u64) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: setrlimit and signal are async-signal-safe; nothing is allocated after fork.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        })
    }
}

/// A command that ignores SIGXFSZ (so a write past RLIMIT_FSIZE returns EFBIG, as on a full
/// disk, instead of killing the process); the limit itself is set later with
/// [`limit_files_of`], once the process has created its shared memory (whose segments count
/// against the limit: an ABI 2 feedback segment is several MiB).
fn ignoring_sigxfsz(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: signal is async-signal-safe; nothing is allocated after fork.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        })
    }
}

/// The process `pid`'s files may no longer grow past `bytes` (RLIMIT_FSIZE, set from outside
/// with prlimit(2)).
fn limit_files_of(pid: i32, bytes: u64) {
    let lim = libc::rlimit {
        rlim_cur: bytes,
        rlim_max: bytes,
    };
    // SAFETY: prlimit on a child of this test with a valid new limit and no old-limit output.
    let rc = unsafe { libc::prlimit(pid, libc::RLIMIT_FSIZE, &lim, std::ptr::null_mut()) };
    assert_eq!(rc, 0, "prlimit: {}", std::io::Error::last_os_error());
}

/// Waits until `path` exists (the recording's header is written once the plant serves).
fn wait_for_file(path: &std::path::Path) {
    let start = std::time::Instant::now();
    while !path.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The child of `parent` whose command line has the argument `arg`.
fn child_with_arg(parent: u32, arg: &str) -> Option<i32> {
    let start = std::time::Instant::now();
    while start.elapsed() < Duration::from_secs(30) {
        for e in std::fs::read_dir("/proc").ok()?.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
            let ppid = stat
                .rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().nth(1))
                .and_then(|p| p.parse::<u32>().ok());
            let cmdline = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            if ppid == Some(parent) && cmdline.split(|b| *b == 0).any(|a| a == arg.as_bytes()) {
                return Some(pid);
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

fn output_text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Issue 7 item 16: a recording that fails (the disk fills) is reported in `summary.json`,
/// in the final report line and by the exit code; the file reads up to its last frame.
#[test]
fn a_failed_recording_is_reported_in_the_summary_and_the_final_line() {
    let rig = TestRig::new("rec-full");
    let rec = rig.dir.join("full.ehr");
    let mut cmd = Command::new(PLANT);
    cmd.arg("run")
        .args(["--set", &rig.sets()[0], "--duration", "3s", "--out"])
        .arg(rig.dir.join("plant"))
        .arg("--record")
        .arg(&rec);
    // 3 s at 1 kHz is about 900 KB of frames: the "disk" is full at 512 KiB
    let child = ignoring_sigxfsz(&mut cmd)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run");
    wait_for_file(&rec);
    limit_files_of(child.id() as i32, 512 << 10);
    let out = child.wait_with_output().expect("run");
    let text = output_text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report_line = stdout
        .lines()
        .find(|l| l.starts_with("recording"))
        .unwrap_or_else(|| panic!("no recording line: {stdout}"));
    assert!(
        report_line.starts_with("recording FAILED: writing")
            && report_line.contains("File too large"),
        "{report_line}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary"),
    )
    .expect("json");
    let r = &summary["recording"];
    assert_eq!(r["ok"], false, "{summary}");
    assert!(
        r["error"].as_str().unwrap_or("").contains("File too large"),
        "{r}"
    );
    let written = r["frames_written"].as_u64().expect("frames_written");
    assert!(
        written > 0 && r["dropped_write"].as_u64().unwrap_or(0) > 0,
        "{r}"
    );
    assert_eq!(r["trailer_written"], false);
    assert_eq!(
        frames(&rec).len() as u64,
        written,
        "readable up to the failure"
    );
}

/// Issue 7 item 16: a recording that cannot even write its header leaves no file behind.
#[test]
fn a_recording_that_cannot_start_leaves_no_file() {
    let rig = TestRig::new("rec-nostart");
    let src = rig.dir.join("src.ehr");
    synthetic(&src, 100, &in_order, &|_| {});
    let out_p = rig.dir.join("new.ehr");
    let mut cmd = Command::new(PLANT);
    cmd.args([
        "replay",
        &src.display().to_string(),
        "--resimulate",
        "--out",
    ])
    .arg(&out_p);
    // the header holds the whole configuration: more than 1 KiB
    let out = with_file_limit(&mut cmd, 1024).output().expect("replay");
    let text = output_text(&out);
    assert!(!out.status.success(), "{text}");
    assert!(text.contains("writing the recording header"), "{text}");
    assert!(!out_p.exists(), "an unusable partial file was left behind");
}

/// Issue 7 item 16: the soak report says when its recording failed, and fails the soak.
#[test]
fn a_soak_reports_its_failed_recording() {
    let rig = TestRig::new("soak-rec");
    let rec = rig.dir.join("soak.ehr");
    let mut cmd = Command::new(PLANT);
    cmd.args(["soak", "--duration", "3s", "--out"])
        .arg(rig.dir.join("soak"))
        .args(["--set", &rig.sets()[0], "--record"])
        .arg(&rec);
    let soak = ignoring_sigxfsz(&mut cmd)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("soak");
    let plant = child_with_arg(soak.id(), "run").expect("the soak's plant");
    wait_for_file(&rec);
    limit_files_of(plant, 512 << 10);
    let out = soak.wait_with_output().expect("soak");
    let text = output_text(&out);
    assert!(!out.status.success(), "{text}");
    assert!(text.contains("recording FAILED: writing"), "{text}");
    assert!(text.contains("FAIL recording failures and drops"), "{text}");
    let soak: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("soak/soak.json")).expect("soak.json"),
    )
    .expect("json");
    assert_eq!(soak["plant"]["recording"]["ok"], false, "{soak}");
    assert_eq!(soak["pass"], false);
}

/// Issue 7 item 11: a recording disk that stalls (here a pipe nobody reads) does not stop the
/// sd_notify keep-alive: the recorder writes on its own thread. Once the pipe is drained the
/// plant stops cleanly and the recording is complete.
#[test]
fn a_stalled_recording_disk_does_not_stop_the_keepalive() {
    use std::io::Read;
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::OpenOptionsExt;
    use std::os::unix::net::UnixDatagram;
    let rig = TestRig::new("rec-stall");
    let fifo = rig.dir.join("rec.fifo");
    let c = std::ffi::CString::new(fifo.to_str().expect("utf-8")).expect("c");
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    // the read end, held open and not read: the plant's writes block once the pipe is full
    let mut reader = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(&fifo)
        .expect("open the fifo");
    let fd = reader.as_raw_fd();
    let pipe_bytes = unsafe { libc::fcntl(fd, libc::F_GETPIPE_SZ) };
    assert!(pipe_bytes > 0);
    let sock_path = rig.dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).expect("bind");
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");

    struct Kill(std::process::Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut plant = Kill(
        Command::new(PLANT)
            .arg("run")
            .args(["--set", &rig.sets()[0], "--out"])
            .arg(rig.dir.join("plant"))
            .arg("--record")
            .arg(&fifo)
            .env("NOTIFY_SOCKET", &sock_path)
            .env("WATCHDOG_USEC", "200000")
            .stdin(std::process::Stdio::null())
            .stdout(std::fs::File::create(rig.dir.join("plant.stdout")).expect("stdout"))
            .stderr(std::fs::File::create(rig.dir.join("plant.stderr")).expect("stderr"))
            .spawn()
            .expect("spawn"),
    );
    let mut buf = [0u8; 512];
    let mut recv = || -> Option<String> {
        sock.recv(&mut buf)
            .ok()
            .map(|n| String::from_utf8_lossy(&buf[..n]).to_string())
    };
    let start = std::time::Instant::now();
    let mut ready = false;
    while !ready && start.elapsed() < T {
        ready = recv().is_some_and(|m| m.starts_with("READY=1"));
    }
    assert!(ready, "no READY=1");
    // wait until the pipe is full: from here on the recorder's writes block
    let queued = || {
        let mut n: libc::c_int = 0;
        unsafe { libc::ioctl(fd, libc::FIONREAD, &mut n) };
        n
    };
    // (within a page of full: the recorder writes 64 KiB or more at a time, so a write
    // cannot complete any more and the writer is stuck)
    let full = pipe_bytes - 4096;
    while queued() < full && start.elapsed() < T {
        let _ = recv();
    }
    assert!(queued() >= full, "the pipe never filled");
    // the keep-alive goes on while the recording is stuck
    let mut keepalives = 0;
    let stuck = std::time::Instant::now();
    while keepalives < 5 && stuck.elapsed() < T {
        if recv().is_some_and(|m| m == "WATCHDOG=1") {
            keepalives += 1;
        }
    }
    assert!(queued() >= full, "the pipe stayed full meanwhile");
    assert_eq!(
        keepalives, 5,
        "keep-alive withheld while the recording disk stalls"
    );

    // stop, then let the "disk" recover: the plant finishes its recording and exits
    unsafe { libc::kill(plant.0.id() as i32, libc::SIGTERM) };
    unsafe { libc::fcntl(fd, libc::F_SETFL, 0) }; // blocking reads now
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes).expect("read the recording");
    let status = plant.0.wait().expect("wait");
    let stdout = std::fs::read_to_string(rig.dir.join("plant.stdout")).unwrap_or_default();
    assert!(
        stdout.contains("recording: ") && !stdout.contains("FAILED"),
        "{status:?}: {stdout}"
    );
    let mut rec = Recording::from_reader(Box::new(std::io::Cursor::new(bytes))).expect("header");
    let n = rec.read_all().expect("frames").len() as u64;
    let trailer = rec.status().trailer.expect("complete, trailer included");
    assert_eq!(trailer.frames, n);
}

/// Issue 7 item 17, end to end: with a record ring too small for its drain (a fifth of the
/// records are dropped), two fault changes while running are both recorded, each at its own tick with its
/// own schedule, and the recorded fault masks agree with them.
#[test]
fn fault_changes_are_recorded_right_when_records_are_dropped() {
    let rig = TestRig::new("rec-faults-drops");
    let rec = rig.dir.join("drops.ehr");
    let mut plant = rig.spawn_plant(
        "plant",
        &["telemetry.ring_capacity=16"],
        &["--record", &rec.display().to_string()],
    );
    let watch = rig.connect("drops-watch");
    wait_for(&watch, T, |f| f.tick > 300).expect("running");
    let leak_path = "hil-config/faults/internal-leak.toml";
    let prefix_set = rig.sets()[0].clone();
    let (code, text) = run(&["faults", "--set", &prefix_set, "apply", leak_path]);
    assert_eq!(code, 0, "{text}");
    wait_for(&watch, T, |f| {
        f.fault_mask & ehas_hil::faults::FAULT_INTERNAL_LEAKAGE != 0
    })
    .expect("the leak took effect");
    let (code, text) = run(&["faults", "--set", &prefix_set, "clear"]);
    assert_eq!(code, 0, "{text}");
    let cleared = wait_for(&watch, T, |f| f.fault_mask == 0).expect("cleared");
    wait_for(&watch, T, |f| f.tick > cleared.tick + 100).expect("running on");
    plant.signal(libc::SIGTERM);
    plant.wait(T);

    let mut r = Recording::open(&rec).expect("open");
    let mut changes = Vec::new();
    let mut masks = Vec::new();
    while let Some(f) = r.next_tick() {
        let f = f.expect("frame");
        changes.extend(r.take_fault_changes());
        masks.push((f.plant.feedback.tick, f.actuators[0].feedback.fault_mask));
    }
    changes.extend(r.take_fault_changes());
    let dropped = r.status().trailer.expect("trailer").dropped_upstream;
    // the ring holds 16 ticks and is drained every 20 ms, so about a fifth of the ticks
    // are lost whatever the run's length (a count alone depends on how long it ran)
    let kept = masks.len() as u64;
    assert!(
        dropped * 10 > dropped + kept,
        "more than a tenth of the records dropped: {dropped} dropped, {kept} kept"
    );
    let leak = ehas_hil::faults::FaultSchedule::load(std::path::Path::new(leak_path), 0.001)
        .expect("leak");
    assert_eq!(changes.len(), 2, "{changes:?}");
    assert_eq!(changes[0].1, leak.to_toml(), "the first change is the leak");
    assert_eq!(changes[1].1, "", "the second clears every fault");
    let (on, off) = (changes[0].0, changes[1].0);
    assert!(on < off);
    for (tick, mask) in masks {
        let leaking = mask & ehas_hil::faults::FAULT_INTERNAL_LEAKAGE != 0;
        assert_eq!(
            leaking,
            (on..off).contains(&tick),
            "tick {tick}: mask {mask:#x}, leak recorded from {on} to {off}"
        );
    }
}

/// A copy of a recording with the header edited and the frames passed through `edit` (fault
/// changes kept where they were).
fn rewrite(
    from: &std::path::Path,
    to: &std::path::Path,
    header: &dyn Fn(&mut ehas_hil::record::RecordingHeader),
    edit: &dyn Fn(&mut ehas_hil::record::TickFrame),
) {
    let mut r = Recording::open(from).expect("open");
    let mut h = r.header().clone();
    header(&mut h);
    let mut w = ehas_hil::record::Recorder::create(to, &h).expect("create");
    while let Some(f) = r.next_tick() {
        let mut f = f.expect("frame");
        for (at, toml) in r.take_fault_changes() {
            w.write_fault_change(at, &toml);
        }
        edit(&mut f);
        w.write_frame(&f);
    }
    w.finish().expect("finish");
}

/// The format-3 golden of this model version (5): `rewrite` writes format 3, so it copies a
/// format-3 file (a format-2 file rewritten as format 3 would lack the fields format 3 records
/// and compares), and the tests below need a recording that re-simulates bit for bit.
const GOLDEN_F3: &str = "tests/golden/recordings/format3-model5-noise.ehr";
/// A fault change of this model version (an internal leak on fmv from tick 7, LVDT noise on the
/// rudder): the per-actuator verdict's recording.
const GOLDEN_FAULTS: &str = "tests/golden/recordings/format3-model5-fault-change.ehr";

/// Issue 8 item 4: replay of a recording made by another model version says so and names the
/// model changes between the two as the likely explanation of a difference.
#[test]
fn replay_of_another_model_version_names_the_changes_between() {
    let rig = TestRig::new("model-version");
    let golden = std::path::Path::new(GOLDEN_F3);
    let old = rig.dir.join("v2.ehr");
    rewrite(golden, &old, &|h| h.model_version = 2, &|_| {});
    let (code, text) = run(&["replay", &old.display().to_string(), "--resimulate"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("IDENTICAL"), "{text}");
    assert!(
        text.contains("model: the recording was made by model version 2, this is model version 5; the model changes between them: v3 (2026-12-15): ambient pressure on the rod in the force balance (ehas-model.md section 3)"),
        "{text}"
    );
    assert!(text.contains("none of them shows in this run"), "{text}");
    assert!(
        !text.contains("v2 (2026-12-12)"),
        "only the changes after v2: {text}"
    );

    // a difference in one actuator's feedback: DIFFERENT, with the likely explanation
    let bump = |f: &mut ehas_hil::record::TickFrame| {
        if f.plant.feedback.tick == 100 {
            f.actuators[0].feedback.p_head_pa += 1.0;
        }
    };
    let old_diff = rig.dir.join("v2-diff.ehr");
    rewrite(golden, &old_diff, &|h| h.model_version = 2, &bump);
    let (code, text) = run(&["replay", &old_diff.display().to_string(), "--resimulate"]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("DIFFERENT (recorded by another model version, see below): first difference at tick 100 in actuator fmv p_head_pa"),
        "{text}"
    );
    assert!(text.contains("ambient pressure on the rod"), "{text}");
    assert!(
        text.contains("the likely explanation of the difference"),
        "{text}"
    );
    assert!(text.contains("actuator vsv: identical"), "{text}");
    // the same difference in a recording of this model version: only DIFFERENT
    let same = rig.dir.join("current-diff.ehr");
    let current = |h: &mut ehas_hil::record::RecordingHeader| {
        h.model_version = ehas_hil::model::version::MODEL_VERSION
    };
    rewrite(golden, &same, &current, &bump);
    let (code, text) = run(&["replay", &same.display().to_string(), "--resimulate"]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("DIFFERENT: first difference at tick 100 in actuator fmv p_head_pa"),
        "{text}"
    );
    assert!(!text.contains("model:"), "{text}");
    // a format-1 recording names no version: the changes since the day it was made
    let (code, text) = run(&[
        "replay",
        "tests/golden/recordings/format1-plain.ehr",
        "--resimulate",
    ]);
    assert_eq!(code, 1, "model version 5 changed the last bits: {text}");
    assert!(
        text.contains("model: the recording does not name its model version (format 1); it was made on 2026-12-17"),
        "{text}"
    );
}

/// Issue 8 item 4: the re-simulation's verdict is per actuator (a what-if on one actuator
/// changes only that one), `inspect` and its CSV work per actuator, and playback refuses to
/// publish feedback that was not recorded.
#[test]
fn verdict_inspect_and_playback_per_actuator() {
    let rig = TestRig::new("per-actuator");
    let (code, text) = run(&[
        "replay",
        GOLDEN_FAULTS,
        "--resimulate",
        "--set",
        "actuator.rudder.valve.zeta=0.3",
    ]);
    assert_eq!(code, 0, "a what-if is not a failure: {text}");
    assert!(
        text.contains("what-if: first difference at tick") && text.contains("in actuator rudder"),
        "{text}"
    );
    assert!(text.contains("actuator fmv: identical"), "{text}");
    assert!(text.contains("actuator vsv: identical"), "{text}");
    assert!(
        text.contains("actuator rudder: first difference at tick"),
        "{text}"
    );

    let sub = "tests/golden/recordings/format2-subset.ehr";
    let (code, text) = run(&["inspect", sub, "--actuator", "vsv"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("actuator 1 vsv:") && text.contains("feedback not recorded"),
        "{text}"
    );
    assert!(!text.contains("actuator 0 fmv:"), "{text}");
    let (code, text) = run(&["inspect", sub]);
    assert_eq!(code, 0, "{text}");
    for a in ["actuator 0 fmv:", "actuator 1 vsv:", "actuator 2 rudder:"] {
        assert!(text.contains(a), "{a}: {text}");
    }
    let (code, text) = run(&["inspect", sub, "--actuator", "elevator"]);
    assert_ne!(code, 0);
    assert!(
        text.contains("no actuator named \"elevator\"") && text.contains("fmv, vsv, rudder"),
        "{text}"
    );

    let csv = rig.dir.join("rudder.csv");
    let (code, text) = run(&[
        "inspect",
        sub,
        "--actuator",
        "rudder",
        "--csv",
        &csv.display().to_string(),
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("csv: 261 rows"), "{text}");
    let all = rig.dir.join("all.csv");
    let (code, text) = run(&["inspect", sub, "--csv", &all.display().to_string()]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("csv: 783 rows"), "{text}");
    let rows = std::fs::read_to_string(&all).expect("csv");
    let header: Vec<&str> = rows.lines().next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).expect(n);
    let vsv: Vec<Vec<&str>> = rows
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[col("actuator")] == "vsv")
        .collect();
    assert_eq!(vsv.len(), 261);
    assert!(vsv
        .iter()
        .all(|r| r[col("position_m")].is_empty() && !r[col("applied_current_ma")].is_empty()));

    let (code, text) = run(&["replay", sub, "--playback", "--speed", "0"]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains("the feedback of vsv is not in the recording") && text.contains("--actuator"),
        "{text}"
    );
}

/// Issue 8 tests: record and replay of a three-actuator soak, bit for bit (the feedback of
/// two actuators recorded, every actuator's commands): the re-simulation is identical for the
/// plant and each recorded actuator, and its own recording has the same feedback frame for
/// frame.
#[test]
fn a_three_actuator_soak_records_and_replays_bit_for_bit() {
    let rig = TestRig::new("soak3");
    let rec = rig.dir.join("soak.ehr");
    let rec_s = rec.display().to_string();
    let prefix = format!("ipc.service_prefix=\"{}\"", rig.prefix);
    let (_, text) = run(&[
        "soak",
        "-c",
        "hil-config/rigs/three-actuators.toml",
        "--set",
        &prefix,
        "--duration",
        "3s",
        "--out",
        &rig.dir.join("soak").display().to_string(),
        "--record",
        &rec_s,
        "--record-actuators",
        "fmv,vsv",
    ]);
    // (the soak's latency checks depend on the machine; its recording must be whole)
    assert!(text.contains("PASS recording failures and drops"), "{text}");
    let live = Recording::open(&rec)
        .expect("open")
        .read_all()
        .expect("frames");
    assert!(live.len() > 2000, "{} frames", live.len());
    assert!(live.iter().all(|f| f.actuators.len() == 3));
    let resim = rig.dir.join("resim.ehr");
    let (code, text) = run(&[
        "replay",
        &rec_s,
        "--resimulate",
        "--out",
        &resim.display().to_string(),
    ]);
    assert_eq!(code, 0, "{text}");
    for line in [
        "of 3 actuators",
        "IDENTICAL",
        "plant           feedback header identical",
        "actuator fmv: identical",
        "actuator vsv: identical",
        "actuator rudder: feedback not recorded",
    ] {
        assert!(text.contains(line), "{line}: {text}");
    }
    let again = Recording::open(&resim).expect("open");
    assert_eq!(
        again.header().actuators,
        Recording::open(&rec).expect("open").header().actuators
    );
    let again = Recording::open(&resim)
        .expect("open")
        .read_all()
        .expect("frames");
    assert_eq!(again.len(), live.len());
    for (a, b) in live.iter().zip(&again) {
        let mut h = b.plant.feedback;
        h.publish_time_ns = a.plant.feedback.publish_time_ns;
        assert_eq!(a.plant.feedback, h);
        for i in [0, 1] {
            assert_eq!(a.actuators[i].feedback, b.actuators[i].feedback);
            assert_eq!(a.actuators[i].applied, b.actuators[i].applied);
        }
        assert_eq!(a.actuators[2].applied, b.actuators[2].applied);
    }
}
