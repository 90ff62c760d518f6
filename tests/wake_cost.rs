//! `tools/wake_cost.c`, built with the C compiler (`cc` or `$CC`) and run for a few ticks.
//! With `--json` it gives one row for each mechanism and place of the waiter; every waiting
//! child answers every tick (a mechanism that woke nobody would leave them unanswered) and
//! blocks between them (its CPU share is small). The markdown table has the same rows, and bad
//! arguments are refused by name. The figures are timings and are not checked here
//! (docs/performance.md has them).

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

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

/// The tool's run with `args`, which must succeed; its standard output.
fn run(exe: &PathBuf, args: &[&str]) -> String {
    let out: Output = Command::new(exe).args(args).output().expect("run");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{args:?}: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The (mechanism, waiter) pairs the tool must print, for `cpus` allowed CPUs.
fn expected_rows(cpus: u64) -> Vec<(String, String)> {
    let mut rows = vec![("getrusage", "none"), ("futex-idle", "none")];
    let places: &[&str] = if cpus > 1 {
        rows.push(("spin", "other CPU"));
        &["other CPU", "same CPU", "unpinned"]
    } else {
        &["same CPU", "unpinned"]
    };
    for m in ["futex", "eventfd", "dgram", "dgram-poll"] {
        rows.extend(places.iter().map(|p| (m, *p)));
    }
    rows.into_iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect()
}

#[test]
fn every_mechanism_wakes_its_child_in_every_place() {
    let Some(exe) = build("wake_cost_json") else {
        return;
    };
    let ticks = 30;
    let stdout = run(&exe, &["--ticks", &ticks.to_string(), "--json"]);
    let v: Value = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert_eq!(v["ticks"], ticks, "{stdout}");
    let cpus = v["cpus_allowed"].as_u64().expect("cpus_allowed");
    let rows = v["rows"].as_array().expect("rows");
    let got: Vec<(String, String)> = rows
        .iter()
        .map(|r| {
            let text = |k: &str| r[k].as_str().unwrap_or_default().to_string();
            (text("mechanism"), text("waiter"))
        })
        .collect();
    assert_eq!(got, expected_rows(cpus), "{stdout}");
    for r in rows {
        let what = format!("{} ({})", r["mechanism"], r["waiter"]);
        let cost = &r["waker_cost_us"];
        assert!(
            cost["p50"].as_f64().is_some_and(|x| x >= 0.0),
            "{what}: {r}"
        );
        if r["waiter"] == "none" {
            assert!(
                r["ticks_answered"].is_null() && r["wake_latency_us"].is_null(),
                "{r}"
            );
            continue;
        }
        // the tool waits for the child to answer every tick (a wait that returns once for
        // two ticks answers both); a mechanism that fails to wake leaves ticks unanswered
        assert_eq!(r["ticks_answered"], ticks, "{what}: {r}");
        let returns = r["returns"].as_u64().expect("returns");
        assert!(returns >= 1 && returns <= ticks, "{what}: {r}");
        assert!(r["wake_latency_us"]["p50"].is_f64(), "{what}: {r}");
        let cpu = r["child_cpu_pct"].as_f64().expect("child_cpu_pct");
        if r["mechanism"] != "spin" {
            // a child that blocks uses little CPU; one whose wait never blocks spins
            assert!(cpu < 50.0, "{what}: the child used {cpu} % of a CPU: {r}");
        }
    }
}

#[test]
fn the_table_has_the_same_rows() {
    let Some(exe) = build("wake_cost_table") else {
        return;
    };
    let stdout = run(&exe, &["--ticks", "5"]);
    let header = stdout.lines().next().unwrap_or_default();
    let cpus = header
        .split_once(", ")
        .and_then(|(_, rest)| rest.split_once(" CPUs allowed"))
        .and_then(|(n, _)| n.parse().ok())
        .unwrap_or_else(|| panic!("no CPU count in {header:?}"));
    let got: Vec<(String, String)> = stdout
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| mechanism"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 6, "{l}");
            (cells[0].to_string(), cells[1].to_string())
        })
        .collect();
    assert_eq!(got, expected_rows(cpus), "{stdout}");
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
