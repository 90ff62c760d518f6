//! `tools/wake_cost.c`, built with the C compiler (`cc` or `$CC`) and run for a few ticks: it
//! prints one row for each mechanism and place of the waiter, every waiting child answers
//! every tick (a mechanism that woke nobody would leave them unanswered) and blocks between
//! them (its CPU share is small), and it refuses bad arguments by name. Its figures are timings and are not checked here
//! (docs/performance.md has them).

use std::path::PathBuf;
use std::process::Command;

mod common;

/// The tool built into this test's temporary directory as `name` (one per test: they run at
/// once), or None without a C compiler.
fn build(name: &str) -> Option<PathBuf> {
    let Some(cc) = common::c_compiler() else {
        eprintln!("no C compiler (cc or $CC): the wake_cost check is skipped");
        return None;
    };
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tools/wake_cost.c");
    let exe = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    common::compile_c(&cc, &["-O2", "-Wall", "-Wextra", "-Werror"], &src, &exe);
    Some(exe)
}

/// One row of the table.
struct Row {
    mechanism: String,
    waiter: String,
    answered: u32,
    ticks: u32,
    /// The child's CPU time as a share of the row's time (None without a child).
    child_cpu_pct: Option<f64>,
}

/// The table rows.
fn rows(stdout: &str) -> Vec<Row> {
    stdout
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| mechanism"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 6, "{l}");
            let (answered, rest) = cells[4].split_once(" of ").expect("N of M");
            let ticks = rest.split(' ').next().expect("M");
            Row {
                mechanism: cells[0].to_string(),
                waiter: cells[1].to_string(),
                answered: answered.parse().expect("a count"),
                ticks: ticks.parse().expect("a count"),
                child_cpu_pct: cells[5].parse().ok(),
            }
        })
        .collect()
}

/// The number of CPUs the tool says it may use ("waker on CPU 1, 2 CPUs allowed, ...").
fn allowed_cpus(stdout: &str) -> usize {
    let header = stdout.lines().next().unwrap_or_default();
    let (_, rest) = header.split_once(", ").expect("the header line");
    let (n, _) = rest.split_once(" CPUs allowed").expect("N CPUs allowed");
    n.parse().expect("a count of CPUs")
}

#[test]
fn every_mechanism_wakes_its_child_in_every_place() {
    let Some(exe) = build("wake_cost_rows") else {
        return;
    };
    let ticks = 30;
    let out = Command::new(&exe)
        .args(["--ticks", &ticks.to_string()])
        .output()
        .expect("run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = rows(&stdout);
    let mut expected = vec![("getrusage", "none"), ("futex-idle", "none")];
    let places: &[&str] = if allowed_cpus(&stdout) > 1 {
        expected.push(("spin", "other CPU"));
        &["other CPU", "same CPU", "unpinned"]
    } else {
        &["same CPU", "unpinned"]
    };
    for m in ["futex", "eventfd", "dgram", "dgram-poll"] {
        expected.extend(places.iter().map(|p| (m, *p)));
    }
    let got: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| (r.mechanism.as_str(), r.waiter.as_str()))
        .collect();
    assert_eq!(got, expected, "{stdout}");
    for r in &rows {
        let what = format!("{} ({})", r.mechanism, r.waiter);
        assert_eq!(r.ticks, ticks, "{what}: {stdout}");
        if r.waiter == "none" {
            assert_eq!(r.answered, 0, "{what}: no waiter, no wakes: {stdout}");
            continue;
        }
        // the tool waits for the child to answer every tick (a wait that returns once for
        // two ticks answers both); a mechanism that fails to wake leaves ticks unanswered
        assert_eq!(r.answered, ticks, "{what}: {stdout}");
        let cpu = r.child_cpu_pct.expect("a child's CPU share");
        if r.mechanism != "spin" {
            // a child that blocks uses little CPU; one whose wait never blocks spins
            assert!(
                cpu < 50.0,
                "{what}: the child used {cpu} % of a CPU: {stdout}"
            );
        }
    }
}

#[test]
fn bad_arguments_are_named() {
    let Some(exe) = build("wake_cost_args") else {
        return;
    };
    for (args, says) in [
        (&["--ticks", "0"][..], "--ticks must be 1 to"),
        (&["--fast"][..], "unknown argument: --fast"),
    ] {
        let out = Command::new(&exe).args(args).output().expect("run");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}
