//! The soak's unit tests: its stop order, its checks, its reports read back.

use std::process::{Child, Command, Stdio};

use super::children::{stop_both, Guard};
use super::report::{checks, recording_trouble};
use super::*;
use crate::model::{ModelInvalid, ModelKind, StateVar};
use crate::record::RecordingOutcome;

fn summary_us(p99_us: f64) -> Summary {
    Summary {
        count: 1000,
        p50_us: 1.0,
        p99_us,
        p999_us: p99_us,
        max_us: p99_us,
        mean_us: 1.0,
    }
}

fn plant(response_p99_us: f64) -> RunReport {
    RunReport {
        config: "x.toml".into(),
        mode: PlantMode::Simplified,
        period_ns: 1_000_000,
        overrun: crate::config::OverrunPolicy::Skip,
        wall_s: 1.0,
        exit: "Stopped".into(),
        ticks: 1000,
        wakeups: 1000,
        misses_late_wakeup: 0,
        misses_compute_overrun: 0,
        misses_late_response: 0,
        commands_applied: 990,
        commands_rejected: 0,
        watchdog_trips: 0,
        records_dropped: 0,
        ipc_errors: 0,
        models_invalid: 0,
        model_invalid: None,
        on_model_invalid: crate::config::ModelInvalidAction::Halt,
        dead_nodes_cleaned: 0,
        sched_fifo: false,
        memory_locked: false,
        cpu_dma_latency: false,
        warnings: vec![],
        histograms: vec![
            ("wakeup_latency".into(), summary_us(50.0)),
            ("response".into(), summary_us(response_p99_us)),
        ],
        recording: None,
        actuators: vec![],
        model_invalid_actuator: None,
    }
}

fn controller() -> ControllerReport {
    ControllerReport {
        feedback_received: 1000,
        commands_sent: 1000,
        feedback_ticks_skipped: 0,
        stale_feedback: 0,
        round_trip: summary_us(10.0),
        tracking_rms_m: 0.0,
        tracking_max_m: 0.0,
        final_reference_m: 0.01,
        final_position_m: 0.01,
        wall_s: 1.0,
        actuators: Vec::new(),
        wait: "poll".into(),
        empty_polls: 7,
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ehas-soak-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A shell that appends `who` to `order` on SIGTERM and exits; returned once its trap is
/// set (it says so on stdout, which this reads).
fn term_recorder(who: &str, order: &Path) -> Child {
    use std::io::BufRead as _;
    let script = format!(
        "trap 'echo {who} >> \"{}\"; exit 0' TERM; echo ready; while :; do sleep 0.01; done",
        order.display()
    );
    let mut c = Command::new("sh")
        .args(["-c", &script])
        .stdout(Stdio::piped())
        .spawn()
        .expect("sh starts");
    let mut line = String::new();
    let out = c.stdout.take().expect("stdout");
    std::io::BufReader::new(out)
        .read_line(&mut line)
        .expect("ready line");
    assert_eq!(line, "ready\n");
    c
}

#[test]
fn the_soak_stops_the_plant_before_the_controller() {
    // the other order leaves the plant a silence at the end of the run, which its
    // watchdog takes for a stalled controller: tests/soak.rs's trip count relies on this
    let dir = scratch("stop-order");
    let order = dir.join("order");
    let mut plant = Guard(Some(term_recorder("plant", &order)));
    let mut ctl = Guard(Some(term_recorder("controller", &order)));
    stop_both(&dir, &mut plant, &mut ctl, None).expect("both stop");
    assert!(plant.0.is_none() && ctl.0.is_none());
    let text = std::fs::read_to_string(&order).expect("order file");
    assert_eq!(text, "plant\ncontroller\n");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_response_beyond_the_period_fails_the_soak() {
    let t = crate::config::ServerSettings::defaults("x").soak;
    let ctl = controller();
    let find = |cs: &[Check]| {
        cs.iter()
            .find(|c| c.name == "response time p99 (us)")
            .cloned()
            .expect("a response check")
    };
    let ok = find(&checks(&t, &plant(300.0), &ctl));
    assert!(ok.pass && ok.limit == 1000.0, "{ok:?}");
    let late = find(&checks(&t, &plant(1200.0), &ctl));
    assert!(!late.pass, "{late:?}");
}

/// The plant's `summary.json`, as `write_report` writes it, reads back into the same
/// `RunReport`, recording and invalid-model report included (a non-finite value, written
/// as `null`, comes back as NaN).
#[test]
fn the_plant_summary_reads_back_into_its_report_type() {
    let dir = scratch("summary");
    let mut r = plant(300.0);
    r.model_invalid = Some(ModelInvalid {
        tick: 7,
        model: ModelKind::Reference,
        variable: StateVar::PHeadPa,
        value: f64::NAN,
        low: -1.0e5,
        high: 4.0e7,
    });
    r.recording = Some(RecordingOutcome {
        path: "run.hrec".into(),
        ok: false,
        error: Some("disk full".into()),
        frames_written: 12,
        dropped_write: 3,
        dropped_queue: 0,
        dropped_ring: 1,
        bytes: 4096,
        trailer_written: false,
    });
    let hist = crate::telemetry::HistSet::new(1_000_000);
    crate::server::write_report(&dir, &r, &hist).expect("write");
    let back: RunReport = read_report(&dir.join("summary.json")).expect("typed read");
    let invalid = back.model_invalid.expect("model_invalid read back");
    assert!(invalid.value.is_nan(), "{invalid:?}");
    assert_eq!(
        (invalid.tick, invalid.low, invalid.high),
        (7, -1.0e5, 4.0e7)
    );
    let (mut a, mut b) = (back.clone(), r.clone());
    a.model_invalid = None;
    b.model_invalid = None;
    assert_eq!(a, b);
    assert!(recording_trouble(back.recording.as_ref()));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A report that is not the plant's (a field missing) is an error naming the file, not
/// a soak whose checks quietly read NaN.
#[test]
fn a_plant_summary_without_a_field_is_an_error_naming_the_file() {
    let dir = scratch("partial");
    let p = dir.join("summary.json");
    let mut v = serde_json::to_value(plant(300.0)).expect("json");
    v.as_object_mut().expect("object").remove("ticks");
    std::fs::write(&p, v.to_string()).expect("write");
    let err = read_report::<RunReport>(&p).expect_err("a missing field");
    let msg = err.to_string();
    assert!(
        msg.contains("summary.json") && msg.contains("ticks"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A controller report written before the wait mode existed (no `wait`, no
/// `empty_polls`) reads as an event-waiting controller's.
#[test]
fn a_controller_report_without_its_wait_reads_as_event() {
    let dir = scratch("controller-old");
    let p = dir.join("controller.json");
    let mut v = serde_json::to_value(controller()).expect("json");
    let o = v.as_object_mut().expect("object");
    o.remove("wait");
    o.remove("empty_polls");
    std::fs::write(&p, v.to_string()).expect("write");
    let r = read_report::<ControllerReport>(&p).expect("typed read");
    assert_eq!((r.wait.as_str(), r.empty_polls), ("event", 0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The controller's report round-trips through its type.
#[test]
fn the_controller_report_reads_back_into_its_type() {
    let dir = scratch("controller");
    let p = dir.join("controller.json");
    let c = controller();
    std::fs::write(&p, serde_json::to_string_pretty(&c).expect("json")).expect("write");
    assert_eq!(read_report::<ControllerReport>(&p).expect("typed read"), c);
    let _ = std::fs::remove_dir_all(&dir);
}
