//! Configuration evidence: every file shipped under `hil-config/` loads, and every bad
//! configuration gives its one-line error (naming the file, the key, the value and the rule)
//! and a non-zero exit of the `ehas-hil` binary, never a panic.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

use ehas_hil::config::{ConfigError, HilConfig};
use ehas_hil::scenario::profile::read_csv_column;
use ehas_hil::scenario::Scenario;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn gt_fuel_path() -> PathBuf {
    root().join("hil-config/gt-fuel.toml")
}

fn gt_fuel_text() -> String {
    std::fs::read_to_string(gt_fuel_path()).unwrap()
}

/// A fresh directory under the system temp dir, unique per process and call.
fn temp_dir() -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "ehas-hil-config-test-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `text` to a fresh temp file named `name` and returns its path.
fn write_temp(name: &str, text: &str) -> PathBuf {
    let path = temp_dir().join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// gt-fuel.toml with the first line starting with `key =` (inside `[section]`) replaced by
/// `replacement` (or removed when it is empty).
fn edit(section: &str, key: &str, replacement: &str) -> String {
    let text = gt_fuel_text();
    let mut out = Vec::new();
    let mut current = String::new();
    let mut done = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').to_string();
        }
        let is_key = t
            .split_once('=')
            .map(|(k, _)| k.trim() == key)
            .unwrap_or(false);
        if !done && current == section && is_key {
            done = true;
            if !replacement.is_empty() {
                out.push(replacement.to_string());
            }
        } else {
            out.push(line.to_string());
        }
    }
    assert!(done, "[{section}] {key} not found in gt-fuel.toml");
    out.join("\n") + "\n"
}

/// Runs `ehas-hil config -c <path> [args]`; returns (exit code, stderr).
fn run_config(path: &Path, args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ehas-hil"))
        .arg("config")
        .arg("-c")
        .arg(path)
        .args(args)
        .env("RUST_LOG", "off")
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The binary rejects the configuration with exactly one non-empty stderr line containing
/// every needle, exits non-zero and does not panic. Returns that line.
fn rejects(path: &Path, args: &[&str], needles: &[&str]) -> String {
    let (code, stderr) = run_config(path, args);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    assert_ne!(code, 0, "must exit non-zero: {stderr}");
    assert_ne!(code, 101, "exit code 101 is a panic: {stderr}");
    assert_eq!(lines.len(), 1, "one line expected, got: {stderr:?}");
    let line = lines[0];
    for n in needles {
        assert!(line.contains(n), "{line:?} should contain {n:?}");
    }
    line.to_string()
}

/// The library rejects it too, with a one-line message (same text the binary prints).
fn lib_rejects(path: &Path, sets: &[&str]) -> ConfigError {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let e = HilConfig::load(path, &sets).unwrap_err();
    assert!(!e.to_string().contains('\n'), "one line: {e}");
    e
}

// ---------------------------------------------------------------------------------------------
// Every shipped file loads

/// Parameter sets shipped under hil-config/ (top-level `*.toml` except non-plant configs).
fn parameter_sets() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("hil-config"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml") && !is_non_plant_toml(p))
        .collect();
    v.sort();
    v
}

/// Top-level TOML files that are not plant parameter sets (checked only to parse).
fn is_non_plant_toml(p: &Path) -> bool {
    p.file_name().is_some_and(|n| n == "iceoryx2.toml")
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, out);
        } else {
            out.push(p);
        }
    }
}

#[test]
fn every_file_under_hil_config_loads() {
    let base = root().join("hil-config");
    let gt = HilConfig::load(&gt_fuel_path(), &[]).unwrap();
    let sets: Vec<HilConfig> = parameter_sets()
        .iter()
        .map(|p| HilConfig::load(p, &[]).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    assert!(sets.len() >= 4, "gt-fuel and the three rudder sets");
    let mut files = Vec::new();
    walk(&base, &mut files);
    files.sort();
    let (mut n_params, mut n_scenarios, mut n_csv) = (0, 0, 0);
    for path in &files {
        let rel = path.strip_prefix(&base).unwrap();
        let depth = rel.components().count();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let parent = rel.parent().and_then(|p| p.to_str()).unwrap_or("");
        match (depth, parent, ext) {
            (1, _, "toml") if is_non_plant_toml(path) => {
                ehas_hil::config::read_toml(path).unwrap_or_else(|e| panic!("{e}"));
            }
            (1, _, "toml") => {
                // loaded above; a round trip through the resolved TOML gives the same params
                let cfg = HilConfig::load(path, &[]).unwrap();
                let again = write_temp("roundtrip.toml", &cfg.to_toml());
                let cfg2 = HilConfig::load(&again, &[]).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(cfg.params, cfg2.params, "{}", rel.display());
                n_params += 1;
            }
            (2, "scenarios", "toml") => {
                // against gt-fuel, and against every parameter set whose stroke it fits
                Scenario::load(path, &gt).unwrap_or_else(|e| panic!("{e}"));
                for cfg in &sets {
                    let name = path.file_name().unwrap().to_string_lossy();
                    if name.starts_with("rudder") && cfg.params.name.starts_with("rudder") {
                        Scenario::load(path, cfg).unwrap_or_else(|e| panic!("{e}"));
                    }
                }
                n_scenarios += 1;
            }
            (2, "faults", "toml") => {
                // fault schedules (tests/faults.rs runs them; here: they load and round-trip)
                let s = ehas_hil::faults::FaultSchedule::load(path, gt.params.tick_s)
                    .unwrap_or_else(|e| panic!("{e}"));
                let again = ehas_hil::faults::FaultSchedule::from_toml_str(
                    "roundtrip.toml",
                    &s.to_toml(),
                    gt.params.tick_s,
                )
                .unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(s, again, "{}", rel.display());
            }
            (3, "scenarios/profiles", "csv") => {
                let text = std::fs::read_to_string(path).unwrap();
                let header = text
                    .lines()
                    .find(|l| !l.trim().is_empty() && !l.starts_with('#'))
                    .unwrap();
                for col in header.split(',').map(str::trim).filter(|c| *c != "t_s") {
                    read_csv_column(path, col).unwrap_or_else(|e| panic!("{e}"));
                }
                n_csv += 1;
            }
            (_, _, "md") => {}
            _ => panic!(
                "hil-config/{}: no loader for this kind of file; teach this test to load it",
                rel.display()
            ),
        }
    }
    assert!(n_params >= 4 && n_scenarios >= 8 && n_csv >= 1);
}

// ---------------------------------------------------------------------------------------------
// Bad configurations

#[test]
fn unknown_key() {
    let p = write_temp(
        "unknown.toml",
        &edit("cylinder", "mass_kg", "mass_kg = 1.0\nmas_kg = 2.0"),
    );
    let line = rejects(&p, &[], &["unknown.toml", "cylinder.mas_kg", "unknown key"]);
    assert!(line.contains("mass_kg"), "lists the known keys: {line}");
    assert!(matches!(
        lib_rejects(&p, &[]),
        ConfigError::UnknownKey { .. }
    ));
    // an unknown section too
    let p = write_temp(
        "unknown-section.toml",
        &(gt_fuel_text() + "\n[cylindre]\nmass_kg = 1.0\n"),
    );
    rejects(&p, &[], &["cylindre", "unknown key"]);
}

#[test]
fn missing_key() {
    let p = write_temp("missing.toml", &edit("cylinder", "stroke_m", ""));
    rejects(
        &p,
        &[],
        &["missing.toml", "cylinder.stroke_m", "missing key"],
    );
    assert!(matches!(
        lib_rejects(&p, &[]),
        ConfigError::MissingKey { .. }
    ));
    let p = write_temp("missing2.toml", &edit("valve", "zeta", ""));
    rejects(&p, &[], &["valve.zeta", "missing key"]);
}

#[test]
fn non_positive_physical_quantities() {
    let cases = [
        ("cylinder", "area_head_m2", "0.0"),
        ("cylinder", "area_head_m2", "-1.0e-3"),
        ("cylinder", "area_rod_m2", "0"),
        ("cylinder", "stroke_m", "-0.05"),
        ("cylinder", "pipe_volume_m3", "0.0"),
        ("cylinder", "mass_kg", "-1.0"),
        ("fluid", "bulk_modulus_pa", "0.0"),
        ("fluid", "bulk_modulus_pa", "-1.0e9"),
        ("valve", "zeta", "0.0"),
        ("valve", "zeta", "-0.7"),
    ];
    for (section, key, value) in cases {
        let p = write_temp(
            &format!("bad-{key}.toml"),
            &edit(section, key, &format!("{key} = {value}")),
        );
        let shown = value.parse::<f64>().unwrap().to_string();
        rejects(
            &p,
            &[],
            &[
                &format!("bad-{key}.toml"),
                &format!("{section}.{key} = {shown}"),
                "must be > 0",
            ],
        );
        assert!(matches!(lib_rejects(&p, &[]), ConfigError::Invalid { .. }));
    }
}

#[test]
fn return_pressure_at_or_above_supply() {
    for value in ["7.0e6", "8.0e6"] {
        let p = write_temp(
            "return.toml",
            &edit("pressure", "return_pa", &format!("return_pa = {value}")),
        );
        let shown = value.parse::<f64>().unwrap().to_string();
        rejects(
            &p,
            &[],
            &[
                "return.toml",
                &format!("pressure.return_pa = {shown}"),
                "must be < pressure.supply_pa",
            ],
        );
    }
    // the same rule through --set, marked as coming from the command line
    rejects(
        &gt_fuel_path(),
        &["--set", "pressure.return_pa=9e6"],
        &[
            "--set pressure.return_pa",
            "pressure.return_pa = 9000000",
            "must be <",
        ],
    );
}

#[test]
fn nan_and_infinity() {
    let cases = [
        ("fluid", "bulk_modulus_pa", "nan", "NaN"),
        ("pressure", "supply_pa", "inf", "inf"),
        ("cylinder", "mass_kg", "-inf", "-inf"),
        ("valve", "null_bias_ma", "nan", "NaN"),
    ];
    for (section, key, value, shown) in cases {
        let p = write_temp(
            "nonfinite.toml",
            &edit(section, key, &format!("{key} = {value}")),
        );
        rejects(
            &p,
            &[],
            &[
                "nonfinite.toml",
                &format!("{section}.{key} = {shown}"),
                "finite",
            ],
        );
    }
    rejects(
        &gt_fuel_path(),
        &["--set", "valve.wn_rad_s=nan"],
        &["--set valve.wn_rad_s", "valve.wn_rad_s = NaN", "finite"],
    );
}

#[test]
fn bad_set_arguments() {
    let gt = gt_fuel_path();
    // unknown key through --set: named as coming from the command line
    let line = rejects(
        &gt,
        &["--set", "valve.zetta=0.5"],
        &["--set valve.zetta", "valve.zetta", "unknown key"],
    );
    assert!(line.contains("gt-fuel.toml"));
    // malformed: no '=', empty key segment, a key under a value
    rejects(
        &gt,
        &["--set", "valve.zeta"],
        &["--set valve.zeta", "KEY=VALUE"],
    );
    rejects(
        &gt,
        &["--set", "valve..zeta=0.5"],
        &["--set valve..zeta=0.5", "empty key"],
    );
    rejects(&gt, &["--set", "=0.5"], &["--set =0.5", "empty key"]);
    rejects(
        &gt,
        &["--set", "name.x=1"],
        &["--set name.x=1", "name is not a section"],
    );
    // a value of the wrong type and one breaking a rule
    rejects(
        &gt,
        &["--set", "cylinder.mass_kg=heavy"],
        &["cylinder.mass_kg", "heavy", "expected a number"],
    );
    rejects(
        &gt,
        &["--set", "valve.zeta=-0.5"],
        &["--set valve.zeta", "valve.zeta = -0.5", "must be > 0"],
    );
    rejects(
        &gt,
        &["--set", "simulation.integrator=\"midpoint\""],
        &[
            "simulation.integrator",
            "midpoint",
            "must be one of rk4, euler",
        ],
    );
    // and a good --set is applied
    let sets = vec!["valve.zeta=0.5".to_string()];
    let cfg = HilConfig::load(&gt, &sets).unwrap();
    assert_eq!(cfg.params.valve_zeta, 0.5);
}

#[test]
fn toml_syntax_error_names_the_line() {
    let text = edit("cylinder", "mass_kg", "mass_kg = = 1.0");
    let line_no = text
        .lines()
        .position(|l| l.starts_with("mass_kg = = 1.0"))
        .unwrap()
        + 1;
    let p = write_temp("syntax.toml", &text);
    rejects(
        &p,
        &[],
        &[&format!("syntax.toml:{line_no}:"), "TOML syntax error"],
    );
    match lib_rejects(&p, &[]) {
        ConfigError::Syntax { line, .. } => assert_eq!(line, line_no),
        e => panic!("expected a syntax error, got {e}"),
    }
    // an unterminated string on another line
    let text = edit("fluid", "name", "name = \"jet fuel");
    let line_no = text
        .lines()
        .position(|l| l.starts_with("name = \"jet fuel"))
        .unwrap()
        + 1;
    let p = write_temp("syntax2.toml", &text);
    rejects(&p, &[], &[&format!("syntax2.toml:{line_no}:")]);
}

#[test]
fn missing_file_is_an_error_not_a_panic() {
    let p = temp_dir().join("does-not-exist.toml");
    rejects(&p, &[], &["does-not-exist.toml", "cannot read"]);
}

#[test]
fn bad_scenario_is_rejected_by_validate() {
    let text = std::fs::read_to_string(root().join("hil-config/scenarios/open-step.toml"))
        .unwrap()
        .replace("duration_s = 0.5", "duration_s = 0.5\nduraton_s = 1.0");
    let p = write_temp("bad-scenario.toml", &text);
    let out = Command::new(env!("CARGO_BIN_EXE_ehas-hil"))
        .arg("validate")
        .arg("-c")
        .arg(gt_fuel_path())
        .arg("-s")
        .arg(&p)
        .env("RUST_LOG", "off")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && out.status.code() != Some(101));
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("bad-scenario.toml") && stderr.contains("duraton_s"));
}
