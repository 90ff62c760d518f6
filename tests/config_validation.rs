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

/// A fresh, empty directory under target/tmp, unique per process and call (emptied first: a
/// later run may have the same process id).
fn temp_dir() -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "ehas-hil-config-test-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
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
                assert_eq!(
                    cfg.actuators[0].params,
                    cfg2.actuators[0].params,
                    "{}",
                    rel.display()
                );
                assert_eq!(cfg.server, cfg2.server, "{}", rel.display());
                n_params += 1;
            }
            (3, "scenarios/onoff", "toml") => {
                // the on/off valve actuator's scenarios (seed 003): against its own set only
                let own = HilConfig::load(&base.join("onoff-pwm.toml"), &[]).unwrap();
                Scenario::load(path, &own).unwrap_or_else(|e| panic!("{e}"));
                n_scenarios += 1;
            }
            (2, "scenarios", "toml") => {
                // against gt-fuel, and against every parameter set whose stroke it fits
                let name = path.file_name().unwrap().to_string_lossy();
                Scenario::load(path, &gt).unwrap_or_else(|e| panic!("{e}"));
                for cfg in &sets {
                    if name.starts_with("rudder")
                        && cfg.actuators[0].params.name.starts_with("rudder")
                    {
                        Scenario::load(path, cfg).unwrap_or_else(|e| panic!("{e}"));
                    }
                }
                n_scenarios += 1;
            }
            (2, "rigs", "toml") => {
                // rigs: every actuator's set loads, and the self-contained text round-trips
                let cfg = HilConfig::load(path, &[]).unwrap_or_else(|e| panic!("{e}"));
                assert!(cfg.actuators.len() > 1, "{}", rel.display());
                let again = HilConfig::from_text("roundtrip", &cfg.to_toml(), &[])
                    .unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(cfg.actuators, again.actuators, "{}", rel.display());
                assert_eq!(cfg.server, again.server, "{}", rel.display());
            }
            (2, "faults", "toml") => {
                // fault schedules (tests/faults.rs runs them; here: they load and round-trip)
                let s = ehas_hil::faults::FaultSchedule::load(path, gt.tick_s())
                    .unwrap_or_else(|e| panic!("{e}"));
                let again = ehas_hil::faults::FaultSchedule::from_toml_str(
                    "roundtrip.toml",
                    &s.to_toml(),
                    gt.tick_s(),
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
    // a parameter set is a plant of one actuator: `actuator.<another name>.` names the one
    // it has (as on a rig), not "actuator: unknown key"; its own name reaches it
    rejects(
        &gt,
        &["--set", "actuator.vsv.valve.zeta=0.8"],
        &[
            "--set actuator.vsv.valve.zeta=0.8",
            "gt-fuel.toml",
            "one actuator named \"gt-fuel\"",
            "not \"vsv\"",
        ],
    );
    let sets = vec!["actuator.gt-fuel.valve.zeta=0.8".to_string()];
    let cfg = HilConfig::load(&gt, &sets).unwrap();
    assert_eq!(cfg.actuators[0].params.valve_zeta, 0.8);
    // and a good --set is applied
    let sets = vec!["valve.zeta=0.5".to_string()];
    let cfg = HilConfig::load(&gt, &sets).unwrap();
    assert_eq!(cfg.actuators[0].params.valve_zeta, 0.5);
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

// ---------------------------------------------------------------------------------------------
// The resolved configuration written back (`config`, recordings)

/// The resolved parts of a configuration (not where it was loaded from).
fn resolved(
    c: &HilConfig,
) -> (
    &ehas_hil::model::Params,
    f64,
    &ehas_hil::config::ServerSettings,
) {
    (
        &c.actuators[0].params,
        c.actuators[0].initial_position_m,
        &c.server,
    )
}

/// Writes `cfg.to_toml()` to a file beside an iceoryx2.toml and loads it again.
fn round_trip(cfg: &HilConfig) -> HilConfig {
    let dir = temp_dir();
    std::fs::copy(
        root().join("hil-config/iceoryx2.toml"),
        dir.join("iceoryx2.toml"),
    )
    .unwrap();
    let path = dir.join("again.toml");
    std::fs::write(&path, cfg.to_toml()).unwrap();
    HilConfig::load(&path, &[]).unwrap_or_else(|e| panic!("{e}\n{}", cfg.to_toml()))
}

#[test]
fn to_toml_round_trips_every_shipped_parameter_set_and_every_section() {
    for path in parameter_sets() {
        let cfg = HilConfig::load(&path, &[]).unwrap();
        let again = round_trip(&cfg);
        assert_eq!(resolved(&cfg), resolved(&again), "{}", path.display());
        // and writing is stable: the second text is the first
        assert_eq!(cfg.to_toml(), again.to_toml(), "{}", path.display());
        // every section of the file is written
        let table = ehas_hil::config::parse_toml("x", &cfg.to_toml()).unwrap();
        for section in [
            "pressure",
            "cylinder",
            "fluid",
            "friction",
            "valve",
            "leak",
            "simulation",
            "initial",
            "rt",
            "ipc",
            "watchdog",
            "limits",
            "telemetry",
            "soak",
        ] {
            assert!(
                table.get(section).is_some_and(|v| v.is_table()),
                "{}: [{section}] missing from to_toml:\n{}",
                path.display(),
                cfg.to_toml()
            );
        }
    }
}

#[test]
fn to_toml_keeps_a_non_default_value_in_every_server_section() {
    // one key away from its default in each optional section; each must survive the round trip
    let sets = [
        "rt.priority=42",
        "rt.cpu_affinity=[0, 1]",
        "rt.overrun=\"catch_up\"",
        "rt.max_catch_up_ticks=7",
        "rt.halt_after_misses=3",
        "rt.strict=true",
        "rt.spin_before_deadline_us=120",
        "ipc.service_prefix=\"test/roundtrip\"",
        "watchdog.timeout_s=0.2",
        "watchdog.action=\"fail_safe\"",
        "watchdog.fail_safe_current_ma=-3.5",
        "limits.max_current_ma=40.0",
        "limits.max_load_n=2.5e5",
        "limits.max_pressure_pa=5e7",
        "telemetry.report_interval_s=0.5",
        "telemetry.ring_capacity=4096",
        "telemetry.histogram_max_ns=2e9",
        "soak.max_compute_overruns=2",
        "soak.max_late_wakeup_pct=0.5",
        "soak.max_wakeup_p99_us=250.0",
        "soak.max_round_trip_p99_us=1500.0",
        "soak.max_tracking_rms_mm=7.5",
    ];
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = HilConfig::load(&gt_fuel_path(), &sets).unwrap();
    let defaults = HilConfig::load(&gt_fuel_path(), &[]).unwrap();
    let s = &cfg.server;
    let d = &defaults.server;
    // every section really differs from the defaults
    assert!(s.rt != d.rt && s.ipc != d.ipc && s.watchdog != d.watchdog);
    assert!(s.limits != d.limits && s.telemetry != d.telemetry && s.soak != d.soak);
    let again = round_trip(&cfg);
    assert_eq!(again.server.rt, s.rt);
    assert_eq!(again.server.ipc, s.ipc);
    assert_eq!(again.server.watchdog, s.watchdog);
    assert_eq!(again.server.limits, s.limits);
    assert_eq!(again.server.telemetry, s.telemetry);
    assert_eq!(again.server.soak, s.soak, "[soak] survives to_toml");
    assert_eq!(resolved(&cfg), resolved(&again));
    // a fail-safe current configured beside another action is kept too (gt-fuel has -2.0
    // with action "null"), so a what-if switching the action still finds it
    let gt = HilConfig::load(&gt_fuel_path(), &[]).unwrap();
    let text = round_trip(&gt).to_toml();
    let what_if = HilConfig::from_text(
        "<recorded configuration>",
        &text,
        &["watchdog.action=\"fail_safe\"".to_string()],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        what_if.server.watchdog.action,
        ehas_hil::config::WatchdogAction::FailSafe(-2.0)
    );
    // the same through the binary: `config` prints what loads back to the same thing
    let out = Command::new(env!("CARGO_BIN_EXE_ehas-hil"))
        .arg("config")
        .arg("-c")
        .arg(gt_fuel_path())
        .args(sets.iter().flat_map(|s| ["--set", s.as_str()]))
        .env("RUST_LOG", "off")
        .output()
        .unwrap();
    assert!(out.status.success());
    let printed = String::from_utf8(out.stdout).unwrap();
    let dir = temp_dir();
    std::fs::copy(
        root().join("hil-config/iceoryx2.toml"),
        dir.join("iceoryx2.toml"),
    )
    .unwrap();
    std::fs::write(dir.join("printed.toml"), &printed).unwrap();
    let loaded = HilConfig::load(&dir.join("printed.toml"), &[]).unwrap();
    assert_eq!(resolved(&loaded), resolved(&cfg));
}

/// Copies every file of `from` into `to` (recursively).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_tree(&p, &dest);
        } else {
            std::fs::copy(&p, &dest).unwrap();
        }
    }
}

#[test]
fn the_recorded_configuration_and_its_hash_do_not_depend_on_the_checkout_path() {
    // two checkouts at different absolute paths (one nested deeper)
    let a = temp_dir().join("checkout-a");
    let b = temp_dir().join("elsewhere/deeper/checkout-b");
    copy_tree(&root().join("hil-config"), &a.join("hil-config"));
    copy_tree(&root().join("hil-config"), &b.join("hil-config"));
    for name in ["gt-fuel.toml", "rudder-skydrol-ld4.toml"] {
        let pa = a.join("hil-config").join(name);
        let pb = b.join("hil-config").join(name);
        let ca = HilConfig::load(&pa, &[]).unwrap();
        let cb = HilConfig::load(&pb, &[]).unwrap();
        // the same recorded text, and so the same hash in a recording's header
        assert_eq!(ca.to_toml(), cb.to_toml(), "{name}");
        let ha = ehas_hil::record::RecordingHeader::new(
            "simplified",
            1_000_000,
            ca.to_toml(),
            String::new(),
            String::new(),
            Vec::new(),
        );
        let hb = ehas_hil::record::RecordingHeader::new(
            "simplified",
            1_000_000,
            cb.to_toml(),
            String::new(),
            String::new(),
            Vec::new(),
        );
        assert_eq!(ha.config_hash, hb.config_hash, "{name}");
        for dir in [&a, &b] {
            assert!(
                !ca.to_toml().contains(&*dir.to_string_lossy()),
                "{name}: the recorded configuration names the checkout {}",
                dir.display()
            );
        }
        // while each still finds its own iceoryx2 settings
        assert_eq!(
            ca.iceoryx2_config_path().unwrap(),
            a.join("hil-config/iceoryx2.toml")
        );
        assert_eq!(
            cb.iceoryx2_config_path().unwrap(),
            b.join("hil-config/iceoryx2.toml")
        );
        ehas_hil::ipc::iox::iceoryx2_config(&ca).unwrap();
        ehas_hil::ipc::iox::iceoryx2_config(&cb).unwrap();
        // `config` through the binary, run from inside each checkout with a relative path
        // and from outside with the absolute one: one text
        let printed = |cwd: &Path, cfg: &Path| {
            let out = Command::new(env!("CARGO_BIN_EXE_ehas-hil"))
                .current_dir(cwd)
                .arg("config")
                .arg("-c")
                .arg(cfg)
                .env("RUST_LOG", "off")
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            String::from_utf8(out.stdout).unwrap()
        };
        let rel = Path::new("hil-config").join(name);
        let texts = [
            printed(&a, &rel),
            printed(&b, &rel),
            printed(&std::env::temp_dir(), &pa),
            printed(&b.join("hil-config"), Path::new(name)),
        ];
        for t in &texts {
            assert_eq!(t, &ca.to_toml(), "{name}");
        }
    }
}

#[test]
fn a_recorded_configuration_finds_the_shipped_iceoryx2_settings() {
    // a recording carries no parameter file: its relative iceoryx2 name resolves against the
    // current directory, then hil-config/ (tests run from the package root)
    let cfg = HilConfig::load(&gt_fuel_path(), &[]).unwrap();
    let rec = HilConfig::from_text("<recorded configuration>", &cfg.to_toml(), &[]).unwrap();
    assert_eq!(
        rec.iceoryx2_config_path().unwrap(),
        Path::new("hil-config/iceoryx2.toml")
    );
    ehas_hil::ipc::iox::iceoryx2_config(&rec).unwrap();
    // an explicit --set of a recorded configuration wins
    let dir = temp_dir();
    std::fs::copy(root().join("hil-config/iceoryx2.toml"), dir.join("x.toml")).unwrap();
    let set = format!("ipc.iceoryx2_config=\"{}\"", dir.join("x.toml").display());
    let rec = HilConfig::from_text("<recorded configuration>", &cfg.to_toml(), &[set]).unwrap();
    assert_eq!(rec.iceoryx2_config_path().unwrap(), dir.join("x.toml"));
    // and "" means iceoryx2's own defaults
    let rec = HilConfig::from_text(
        "<recorded configuration>",
        &cfg.to_toml(),
        &["ipc.iceoryx2_config=\"\"".to_string()],
    )
    .unwrap();
    assert!(rec.iceoryx2_config_path().is_none());
}

/// A configuration whose `ipc.iceoryx2_config` names no file (a rig written outside
/// hil-config/ that keeps the default `iceoryx2.toml`) is refused in one line naming the
/// configuration file, the key, its value and where it was looked for, not with iceoryx2's
/// bare `ConfigFileDoesNotExist`.
#[test]
fn a_missing_iceoryx2_config_names_the_key_and_the_path() {
    let gt = gt_fuel_path();
    let rig = write_temp(
        "rig.toml",
        &format!(
            "name = \"elsewhere\"\n[[actuator]]\nname = \"a\"\nparameters = {:?}\n",
            gt.display().to_string()
        ),
    );
    let cfg = HilConfig::load(&rig, &[]).unwrap();
    let e = ehas_hil::ipc::services::iceoryx2_config(&cfg)
        .unwrap_err()
        .to_string();
    assert!(!e.contains('\n'), "one line: {e}");
    let looked = rig.parent().unwrap().join("iceoryx2.toml");
    for needle in [
        rig.display().to_string(),
        "ipc.iceoryx2_config = \"iceoryx2.toml\"".to_string(),
        format!("no such file {}", looked.display()),
    ] {
        assert!(e.contains(&needle), "{e:?} should contain {needle:?}");
    }
}

#[test]
fn a_typo_in_a_rig_override_names_the_rig_and_the_actuator() {
    // before: the error named the parameter file (gt-fuel.toml), where the key is not
    let gt = gt_fuel_path();
    let rig = format!(
        "name = \"typo-rig\"\n\n[[actuator]]\nname = \"fmv\"\nparameters = {gt:?}\n\n\
         [[actuator]]\nname = \"vsv\"\nparameters = {gt:?}\n[actuator.valve]\nzetta = 0.8\n"
    );
    let path = write_temp("typo-rig.toml", &rig);
    let shown = path.display().to_string();
    let line = rejects(
        &path,
        &[],
        &[&shown, "actuator vsv", "valve.zetta", "unknown key"],
    );
    assert!(!line.starts_with(&gt.display().to_string()), "{line}");
    // a bad value set by the override is placed the same way
    let rig = rig.replace("zetta = 0.8", "zeta = -1.0");
    let path = write_temp("bad-override-rig.toml", &rig);
    let e = lib_rejects(&path, &[]).to_string();
    assert!(e.contains("actuator vsv's override valve.zeta"), "{e}");
}

#[test]
fn the_spin_before_the_deadline_is_bounded_by_half_the_period() {
    let gt = gt_fuel_path();
    // default: no spin; the bounds 0 and half the 1 ms tick load
    let cfg = HilConfig::load(&gt, &[]).unwrap();
    assert_eq!(cfg.server.rt.spin_before_deadline_us, 0);
    for us in [0, 1, 200, 500] {
        let sets = vec![format!("rt.spin_before_deadline_us={us}")];
        let cfg = HilConfig::load(&gt, &sets).unwrap();
        assert_eq!(cfg.server.rt.spin_before_deadline_us, us);
    }
    // past half the period, negative, fractional: one line naming the key, the value and the rule
    for bad in ["501", "1000", "-1", "2.5"] {
        let set = format!("rt.spin_before_deadline_us={bad}");
        let e = lib_rejects(&gt, &[&set]).to_string();
        assert!(e.contains("rt.spin_before_deadline_us"), "{e}");
        assert!(e.contains(bad), "{e}");
        assert!(e.contains("0..=500"), "{e}");
    }
    // the bound follows the tick: 2 ms allows 1000 us
    let sets = vec![
        "simulation.tick_s=0.002".to_string(),
        "rt.spin_before_deadline_us=1000".to_string(),
    ];
    let cfg = HilConfig::load(&gt, &sets).unwrap();
    assert_eq!(cfg.server.rt.spin_before_deadline_us, 1000);
    rejects(
        &gt,
        &["--set", "rt.spin_before_deadline_us=501"],
        &[
            "rt.spin_before_deadline_us",
            "501",
            "at most half of simulation.tick_s",
        ],
    );
}
