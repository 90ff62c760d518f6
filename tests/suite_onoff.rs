//! Suite `onoff` (seed 003, spec section 6): every check passes (quick: the step-size check
//! against 10 us instead of 1 us; the other checks are the same).

use ehas_hil::suite::{self, SuiteOptions};

#[test]
fn every_onoff_check_passes() {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-suite-onoff-{}", std::process::id()));
    let entry = suite::find("onoff").expect("suite onoff is registered");
    let report = (entry.run)(&SuiteOptions {
        out_dir: out.clone(),
        quick: true,
    })
    .expect("suite runs");
    let failures: Vec<String> = report
        .failures()
        .iter()
        .map(|c| format!("{} {}: {}", c.scenario, c.quantity, c.ours))
        .collect();
    assert!(
        failures.is_empty(),
        "failed: {failures:?}\n{}",
        suite::table(&report)
    );
    assert!(report.passed());
    assert!(report.checks.len() >= 80, "{} checks", report.checks.len());
    for p in &report.plots {
        assert!(p.is_file(), "plot {} written", p.display());
    }
    let _ = std::fs::remove_dir_all(out);
}
