//! The `gt-fuel` validation suite passes (ehas-model.md section 7 figures, both models), and
//! `validate --suite` reports it and refuses an unknown suite by name.

use std::process::Command;

use ehas_hil::suite::{self, SuiteOptions};

#[test]
fn gt_fuel_suite_passes_every_check() {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-suite-gt-{}", std::process::id()));
    let entry = suite::find("gt-fuel").expect("registered");
    let r = (entry.run)(&SuiteOptions {
        out_dir: out.clone(),
        quick: true,
    })
    .expect("runs");
    assert_eq!(r.checks.len(), 12, "six figures per model");
    assert!(r.passed(), "{}", suite::table(&r));
    assert!(r.plots.iter().all(|p| p.exists()), "{:?}", r.plots);
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn cli_runs_a_suite_and_names_the_known_ones_on_a_typo() {
    let bin = env!("CARGO_BIN_EXE_ehas-hil");
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-suite-cli-{}", std::process::id()));
    let ok = Command::new(bin)
        .args(["validate", "--suite", "gt-fuel", "--json", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).expect("json");
    assert_eq!(v[0]["suite"], "gt-fuel");
    let bad = Command::new(bin)
        .args(["validate", "--suite", "gt-feul"])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_ne!(bad.status.code(), Some(0));
    assert!(err.contains("gt-feul") && err.contains("gt-fuel"), "{err}");
    let _ = std::fs::remove_dir_all(out);
}
