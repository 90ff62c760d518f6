//! Scenarios name their parameter set (`parameter_set`, relative to the scenario file):
//! `validate -s FILE` and `simulate -s FILE` alone use it, an explicit `-c` wins, and
//! `validate --all` runs every shipped scenario against its own set in one table.

use std::path::{Path, PathBuf};
use std::process::Command;

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");
const RUDDER: &str = "hil-config/scenarios/rudder-step.toml";
const LD4: &str = "hil-config/rudder-skydrol-ld4.toml";
const GT_FUEL: &str = "hil-config/gt-fuel.toml";

fn tmp(name: &str) -> PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-scenario-sets-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the plant binary: (exit code, stdout, stderr).
fn cli(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(PLANT)
        .args(args)
        .env("RUST_LOG", "off")
        .output()
        .expect("run ehas-hil");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The first figure of the "position RMS error (mm)" row of `validate`'s table (the
/// configured simplified form).
fn rms_mm(stdout: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("position RMS error (mm)"))
        .unwrap_or_else(|| panic!("no RMS row in:\n{stdout}"));
    line["position RMS error (mm)".len()..]
        .split_whitespace()
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no figure in {line:?}"))
}

fn validate_rudder(extra: &[&str]) -> (Option<i32>, String) {
    let dir = tmp("validate");
    let plot = dir.join("v.svg");
    let mut args = vec!["validate", "-s", RUDDER, "--plot", plot.to_str().unwrap()];
    args.extend(extra);
    let (code, stdout, stderr) = cli(&args);
    assert!(matches!(code, Some(0 | 1)), "{stdout}{stderr}");
    (code, stdout)
}

#[test]
fn validate_s_alone_runs_the_rudder_scenario_against_the_rudder_set_and_c_overrides() {
    let (code, alone) = validate_rudder(&[]);
    assert_eq!(
        code,
        Some(0),
        "meets its thresholds on its own set: {alone}"
    );
    let (_, explicit_ld4) = validate_rudder(&["-c", LD4]);
    let (code, explicit_gt) = validate_rudder(&["-c", GT_FUEL]);
    // the rudder thresholds are set for the rudder sets: gt-fuel's steady pressures miss them
    assert_eq!(code, Some(1), "{explicit_gt}");
    assert!(
        alone.contains(&format!("config {LD4}")),
        "the scenario's own set: {alone}"
    );
    assert!(alone.contains("the scenario's parameter_set"), "{alone}");
    assert_eq!(
        rms_mm(&alone),
        rms_mm(&explicit_ld4),
        "same set, same figure"
    );
    assert_ne!(
        rms_mm(&alone),
        rms_mm(&explicit_gt),
        "gt-fuel gives a different figure, so the set in use is visible in the result"
    );
    assert!(
        explicit_gt.contains(&format!("config {GT_FUEL}")),
        "{explicit_gt}"
    );
    assert!(
        explicit_gt.contains("overriding the scenario's parameter_set"),
        "an explicit -c says it wins: {explicit_gt}"
    );
}

#[test]
fn simulate_s_alone_uses_the_scenarios_set() {
    let dir = tmp("simulate");
    let run = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let mut args = vec!["simulate", "-s", RUDDER, "-o", out.to_str().unwrap()];
        args.extend(extra);
        let (code, stdout, stderr) = cli(&args);
        assert_eq!(code, Some(0), "{stdout}{stderr}");
        std::fs::read(&out).unwrap()
    };
    let alone = run("alone.csv", &[]);
    assert_eq!(alone, run("ld4.csv", &["-c", LD4]));
    assert_ne!(alone, run("gt.csv", &["-c", GT_FUEL]));
    let _ = std::fs::remove_dir_all(&dir);
}

fn shipped_scenarios() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("hil-config/scenarios")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.display().to_string())
        .collect();
    v.sort();
    v
}

fn all_json(extra: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let mut args = vec!["validate", "--all", "--json"];
    args.extend(extra);
    let (code, stdout, stderr) = cli(&args);
    let v: serde_json::Value =
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}{stderr}"));
    (code, v, stderr)
}

#[test]
fn validate_all_covers_every_shipped_scenario_against_its_own_set() {
    let (code, v, stderr) = all_json(&[]);
    assert_eq!(code, Some(0), "{v:#}");
    let rows = v["scenarios"].as_array().unwrap();
    let files: Vec<String> = rows
        .iter()
        .map(|r| r["file"].as_str().unwrap().to_string())
        .collect();
    let shipped = shipped_scenarios();
    assert_eq!(files, shipped, "every shipped scenario, in name order");
    for r in rows {
        let file = r["file"].as_str().unwrap();
        assert_eq!(r["parameter_set_from"], "scenario", "{file} names its set");
        let want = if file.ends_with("rudder-step.toml") {
            LD4
        } else {
            GT_FUEL
        };
        assert_eq!(r["parameter_set"], want, "{file}");
        assert_eq!(r["outcome"], "pass", "{file}: {r:#}");
        assert!(r["metrics"]["position_rms_pct"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(v["passed"].as_u64().unwrap() as usize, shipped.len());
    // a progress line per scenario on stderr
    assert_eq!(
        stderr.lines().filter(|l| l.starts_with('[')).count(),
        shipped.len(),
        "{stderr}"
    );

    // the table: one row per scenario with its set and result
    let (code, table, _) = cli(&["validate", "--all"]);
    assert_eq!(code, Some(0), "{table}");
    let header = table.lines().next().unwrap();
    assert!(header.starts_with("scenario") && header.contains("parameter set"));
    for r in rows {
        let name = r["scenario"].as_str().unwrap();
        let line = table
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no row for {name}:\n{table}"));
        assert!(line.contains(r["parameter_set"].as_str().unwrap()));
        assert!(line.trim_end().ends_with("PASS"), "{line}");
    }
}

#[test]
fn validate_all_fails_when_a_threshold_is_tightened() {
    // every scenario's position RMS error is above zero, so a zero limit fails all of them
    let (code, v, _) = all_json(&["--threshold", "position_rms_pct=0"]);
    assert_eq!(code, Some(1), "{v:#}");
    let rows = v["scenarios"].as_array().unwrap();
    assert_eq!(rows.len(), shipped_scenarios().len());
    for r in rows {
        assert_eq!(r["outcome"], "fail", "{r:#}");
        assert_eq!(r["failures"][0]["name"], "position_rms_pct");
    }
    let (code, table, _) = cli(&["validate", "--all", "--threshold", "position_rms_pct=0"]);
    assert_eq!(code, Some(1));
    assert!(
        table.contains("FAIL closed-step: position_rms_pct"),
        "{table}"
    );
}

#[test]
fn validate_all_with_c_runs_every_scenario_against_that_set() {
    let (code, v, _) = all_json(&["-c", GT_FUEL]);
    // rudder-step's thresholds are set for the rudder sets: on gt-fuel it fails
    assert_eq!(code, Some(1), "{v:#}");
    for r in v["scenarios"].as_array().unwrap() {
        assert_eq!(r["parameter_set_from"], "-c");
        assert_eq!(r["parameter_set"], GT_FUEL);
        let want = if r["scenario"] == "rudder-step" {
            "fail"
        } else {
            "pass"
        };
        assert_eq!(r["outcome"], want, "{r:#}");
    }
}

#[test]
fn validate_all_exits_2_when_a_model_goes_invalid() {
    // forward Euler at 100 us diverges in the stiff reference (tests/model_validity.rs)
    let (code, v, _) = all_json(&[
        "--set",
        "simulation.integrator=\"euler\"",
        "--set",
        "simulation.reference_dt_s=1e-4",
    ]);
    assert_eq!(code, Some(2), "{v:#}");
    assert!(v["invalid"].as_u64().unwrap() > 0);
    let invalid = v["scenarios"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["outcome"] == "invalid")
        .unwrap();
    assert!(invalid["metrics"].is_null());
    assert!(invalid["error"].as_str().unwrap().contains("reference"));
}

fn assert_one_line_naming(stderr: &str, scenario: &Path, resolved: &Path) {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {stderr}");
    let l = lines[0];
    assert!(
        l.contains(&scenario.display().to_string()),
        "scenario file: {l}"
    );
    assert!(l.contains("parameter_set"), "the key: {l}");
    assert!(
        l.contains(&resolved.display().to_string()),
        "resolved path: {l}"
    );
}

#[test]
fn a_bad_parameter_set_path_is_a_one_line_error() {
    let dir = tmp("bad");
    let text = std::fs::read_to_string("hil-config/scenarios/open-step.toml")
        .unwrap()
        .replace(
            "parameter_set = \"../gt-fuel.toml\"",
            "parameter_set = \"sets/missing.toml\"",
        );
    assert!(
        text.contains("sets/missing.toml"),
        "open-step names gt-fuel"
    );
    let sc = dir.join("bad.toml");
    std::fs::write(&sc, &text).unwrap();
    let resolved = dir.join("sets/missing.toml");
    let plot = dir.join("v.svg");
    let out = dir.join("t.csv");

    let (code, _, stderr) = cli(&[
        "validate",
        "-s",
        sc.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_one_line_naming(&stderr, &sc, &resolved);

    let (code, _, stderr) = cli(&[
        "simulate",
        "-s",
        sc.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert_one_line_naming(&stderr, &sc, &resolved);

    let (code, stdout, stderr) = cli(&["validate", "--all", "--dir", dir.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stdout}{stderr}");
    assert_one_line_naming(&stderr, &sc, &resolved);
    assert!(
        stdout.is_empty(),
        "nothing runs before every set loads: {stdout}"
    );

    // an explicit -c wins, so the scenario's (bad) set is not read
    let (code, stdout, stderr) = cli(&[
        "simulate",
        "-s",
        sc.to_str().unwrap(),
        "-c",
        GT_FUEL,
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn validate_all_refuses_a_rig_of_several_actuators_in_one_line() {
    // before: every row ran the rig's first actuator and was labelled with the rig
    let rig = "hil-config/rigs/three-actuators.toml";
    let (code, stdout, stderr) = cli(&["validate", "--all", "-c", rig]);
    assert_eq!(code, Some(2), "{stdout}{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.contains("validate --all"))
        .unwrap_or_else(|| panic!("{stderr}"));
    assert!(
        line.contains(rig) && line.contains("fmv, vsv, rudder"),
        "{line}"
    );
    assert!(stdout.is_empty(), "no table: {stdout}");
}
