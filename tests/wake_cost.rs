//! `tools/wake_cost.c`, built with the C compiler (`cc` or `$CC`) and run for a few ticks: it
//! prints one row for each mechanism and place of the waiter, every waiting child is woken (a
//! mechanism that woke nobody would show 0 wakes; a datagram child answers every tick), and it
//! refuses bad arguments by name. Its figures are timings and are not checked here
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

/// The table rows: (mechanism, waiter, wakes seen, ticks).
fn rows(stdout: &str) -> Vec<(String, String, u32, u32)> {
    stdout
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| mechanism"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 5, "{l}");
            let (seen, ticks) = cells[4].split_once(" of ").expect("N of M");
            (
                cells[0].to_string(),
                cells[1].to_string(),
                seen.parse().expect("a count"),
                ticks.parse().expect("a count"),
            )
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
    let got: Vec<(&str, &str)> = rows.iter().map(|r| (r.0.as_str(), r.1.as_str())).collect();
    assert_eq!(got, expected, "{stdout}");
    for (m, place, seen, of) in &rows {
        assert_eq!(*of, ticks, "{stdout}");
        if place == "none" {
            assert_eq!(*seen, 0, "{m}: no waiter, no wakes: {stdout}");
        } else if m.starts_with("dgram") {
            // one datagram a tick, each read once: every tick answered
            assert_eq!(*seen, ticks, "{m} ({place}): {stdout}");
        } else {
            // a futex or eventfd wait (or a spin) that returns after two ticks answers both
            // at once, so it may return fewer times than there were ticks, never more
            assert!(
                *seen > 0 && *seen <= ticks,
                "{m} ({place}) returned {seen} times: {stdout}"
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
