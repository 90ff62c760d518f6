//! HdrHistogram's own serialisation of a run (issue 8, item 8): `run --out` leaves one
//! compressed V2 histogram per metric (`<name>.hdr`) and an interval log (`latency.hlog`)
//! with one histogram per metric for every report interval. Read back, the intervals add up,
//! bucket for bucket, to the whole-run histogram, whose count is the one in `summary.json`;
//! `latency plot` draws them.

use std::path::Path;
use std::process::Command;

use ehas_hil::server::RunReport;
use ehas_hil::telemetry::interval_log::{decode_v2, read_interval_log_file, tags, LoggedInterval};
use ehas_hil::telemetry::HIST_NAMES;
use hdrhistogram::Histogram;

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

#[test]
fn the_interval_log_of_a_run_adds_up_to_its_histograms_and_plots() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-latency-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run");
    let report = run_for_3_s(&out);

    let log = out.join("latency.hlog");
    let intervals = read_interval_log_file(&log).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(tags(&intervals), HIST_NAMES.map(String::from).to_vec());
    for name in HIST_NAMES {
        let mine: Vec<_> = intervals.iter().filter(|i| i.tag == name).collect();
        intervals_add_up(name, &mine, &out, &report);
    }
    let ticks = report.histogram("compute").expect("compute").count;
    assert!(ticks > 1000, "{ticks} ticks in 3 s");

    let svg = dir.join("latency-over-time.svg");
    plot_counts_the_ticks(&log, &svg, ticks);
    plot_refuses(&log, &svg, &dir.join("x.svg"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs the plant for 3 s with a report every 0.5 s and its files written to `out`; asserts
/// it exits 0 and returns its `summary.json`.
fn run_for_3_s(out: &Path) -> RunReport {
    let run = Command::new(PLANT)
        .args(["run", "--duration", "3s", "--out"])
        .arg(out)
        .args([
            "--set",
            &format!(
                "ipc.service_prefix=\"test/latency-log-{}\"",
                std::process::id()
            ),
            "--set",
            "telemetry.report_interval_s=0.5",
        ])
        .output()
        .expect("plant runs");
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary.json"))
        .expect("summary parses")
}

/// The intervals `mine` of metric `name` follow each other and add up, bucket for bucket, to
/// the whole-run histogram `<name>.hdr` in `out`, whose count and max are `report`'s.
fn intervals_add_up(name: &str, mine: &[&LoggedInterval], out: &Path, report: &RunReport) {
    // 3 s at one interval every 0.5 s, plus the partial one written after the stop
    assert!(mine.len() >= 5, "{name}: {} intervals", mine.len());
    for w in mine.windows(2) {
        assert!(
            (w[0].start_s + w[0].length_s - w[1].start_s).abs() < 2e-3,
            "{name}: intervals follow each other: {:?} then {:?}",
            (w[0].start_s, w[0].length_s),
            (w[1].start_s, w[1].length_s)
        );
    }
    let mut sum = Histogram::<u64>::new_from(&mine[0].hist);
    for i in mine {
        sum.add(&i.hist).expect("same bounds");
    }
    let whole = decode_v2(
        &std::fs::read(out.join(format!("{name}.hdr"))).expect("the .hdr file"),
        Path::new(name),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sum, whole, "{name}: the intervals add up to the run");
    let summary = report.histogram(name).expect("in summary.json");
    assert_eq!(
        whole.len(),
        summary.count,
        "{name}: count as in summary.json"
    );
    assert_eq!(whole.max() as f64 / 1000.0, summary.max_us, "{name}: max");
}

/// `latency plot` of `log` writes `svg` with a panel per metric, and its table counts the
/// run's `ticks` compute samples.
fn plot_counts_the_ticks(log: &Path, svg: &Path, ticks: u64) {
    let plot = Command::new(PLANT)
        .args(["latency", "plot"])
        .arg(log)
        .arg("-o")
        .arg(svg)
        .output()
        .expect("latency plot runs");
    let stdout = String::from_utf8_lossy(&plot.stdout);
    assert_eq!(
        plot.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let compute_row = stdout
        .lines()
        .find(|l| l.starts_with("compute "))
        .unwrap_or_else(|| panic!("no compute row:\n{stdout}"));
    let samples: u64 = compute_row
        .split_whitespace()
        .nth(2)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("{compute_row}"));
    assert_eq!(samples, ticks, "{compute_row}");
    let text = std::fs::read_to_string(svg).expect("svg written");
    for panel in ["wakeup_latency", "compute", "response", "period"] {
        assert!(text.contains(panel), "no {panel} panel");
    }
}

/// `latency plot` never writes over an existing file (`svg`), and names an unknown metric
/// (plotting to `other_svg`): both exit 2.
fn plot_refuses(log: &Path, svg: &Path, other_svg: &Path) {
    let again = Command::new(PLANT)
        .args(["latency", "plot"])
        .arg(log)
        .arg("-o")
        .arg(svg)
        .output()
        .expect("runs");
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists already"));
    let bad = Command::new(PLANT)
        .args(["latency", "plot"])
        .arg(log)
        .args(["--metric", "jitter", "-o"])
        .arg(other_svg)
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2));
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(
        e.contains("\"jitter\"") && e.contains("wakeup_latency"),
        "{e}"
    );
}
