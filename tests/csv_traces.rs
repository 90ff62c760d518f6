//! CSV traces print their times without binary noise, and `demo`'s response plot spans the
//! whole run (the controller's trace keeps the plant time, even when the reference repeats).

use std::path::Path;
use std::process::Command;

use ehas_hil::config::HilConfig;
use ehas_hil::model::simplified::SimplifiedModel;
use ehas_hil::model::ModelKind;
use ehas_hil::scenario::{self, Scenario};

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

/// The `t_s` fields of a CSV text (first column, header skipped).
fn times(csv: &str) -> Vec<String> {
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap_or("").to_string())
        .collect()
}

#[test]
fn a_simulated_trace_prints_each_tick_time_as_written() {
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).unwrap();
    let sc = Scenario::load(Path::new("hil-config/scenarios/open-step.toml"), &cfg).unwrap();
    let mut plant = SimplifiedModel::new(&cfg.actuators[0].params);
    let trace = scenario::run(
        &mut plant,
        ModelKind::Simplified,
        "simplified",
        &cfg,
        &sc,
        &mut |_, _| {},
    )
    .expect("open-step stays valid");
    let mut csv = Vec::new();
    trace.write_csv(&mut csv).unwrap();
    let t = times(&String::from_utf8(csv).unwrap());
    assert_eq!(t.len(), trace.rows.len());
    assert!(t.len() > 100);
    for (k, field) in t.iter().enumerate() {
        // tick k of 1 ms is k/1000 s, printed as such: 0.009, not 0.009000000000000001
        assert_eq!(field, &(k as f64 / 1000.0).to_string(), "row {k}");
    }
    // the rounding is to the nanosecond and changes nothing else
    assert_eq!(scenario::csv_time_s(0.009000000000000001), 0.009);
    assert_eq!(scenario::csv_time_s(1.5e-6), 1.5e-6);
    assert_eq!(scenario::csv_time_s(-0.25), -0.25);
    assert!(scenario::csv_time_s(f64::NAN).is_nan());
}

#[test]
fn the_response_plot_spans_the_latest_time_not_the_last_row() {
    // a trace whose last row went back to t = 0 (what a repeating reference used to write)
    let mut rows: Vec<[f64; 5]> = (0..=5000)
        .map(|k| [k as f64 / 1000.0, 0.02, 0.02, 0.0, 0.0])
        .collect();
    rows.push([0.0, 0.02, 0.02, 0.0, 0.0]);
    assert_eq!(ehas_hil::soak::response_span_s(&rows), 5.0);
    assert_eq!(ehas_hil::soak::response_span_s(&[]), 1e-3);
}

#[test]
fn demo_traces_the_whole_run_when_the_reference_repeats() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-csv-demo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // a 1 s step sequence, repeated over a 3 s demo
    let scenario = dir.join("short-steps.toml");
    std::fs::write(
        &scenario,
        "name = \"short-steps\"\nduration_s = 1.0\n[initial]\nposition_m = 0.025\n\
         [drive]\nmode = \"closed_loop\"\n\
         reference_m = { kind = \"steps\", initial = 0.025, at_s = [0.5], values = [0.040] }\n\
         kp_ma_per_m = 2000.0\n",
    )
    .unwrap();
    let out = dir.join("out");
    let run = Command::new(PLANT)
        .args(["demo", "--duration", "3s", "-s"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .args([
            "--set",
            &format!("ipc.service_prefix=\"test/csvdemo-{}\"", std::process::id()),
        ])
        .output()
        .expect("demo runs");
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    let csv = std::fs::read_to_string(out.join("controller/trace.csv")).expect("trace");
    let fields = times(&csv);
    let t: Vec<f64> = fields.iter().map(|f| f.parse().unwrap()).collect();
    assert!(t.len() > 100, "{} rows", t.len());
    // plant time since the first feedback: increasing, past the scenario's end
    for w in t.windows(2) {
        assert!(w[1] > w[0], "time goes back: {} then {}", w[0], w[1]);
    }
    let last = *t.last().unwrap();
    assert!(
        last > 1.0,
        "the trace ends at {last} s, inside the first repetition"
    );
    assert_eq!(ehas_hil::soak::response_span_s(&rows_of(&csv)), last);
    // whole milliseconds, printed without noise
    for (f, x) in fields.iter().zip(&t) {
        assert_eq!(f, &((x * 1000.0).round() / 1000.0).to_string());
    }
    // the reference still repeats on that time: 40 mm late in each second, 25 mm early
    for r in rows_of(&csv) {
        let phase = r[0] % 1.0;
        if (0.6..0.9).contains(&phase) {
            assert_eq!(r[1], 0.040, "at {} s", r[0]);
        } else if (0.1..0.4).contains(&phase) {
            assert_eq!(r[1], 0.025, "at {} s", r[0]);
        }
    }
    let svg = std::fs::read_to_string(out.join("response.svg")).expect("svg");
    assert!(svg.contains("LVDT position"));
    let _ = std::fs::remove_dir_all(&dir);
}

fn rows_of(csv: &str) -> Vec<[f64; 5]> {
    csv.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}
