//! The `ehsv` validation suite (seed 004, spec section 6, E1-E9) passes every check in its
//! quick form (the slowest cases shortened), and writes its spool/flapper/jack plot.

use ehas_hil::suite::{self, SuiteOptions};

#[test]
fn ehsv_suite_passes_every_check() {
    let out = std::env::temp_dir().join(format!("ehas-suite-ehsv-{}", std::process::id()));
    let entry = suite::find("ehsv").expect("registered");
    let r = (entry.run)(&SuiteOptions {
        out_dir: out.clone(),
        quick: true,
    })
    .expect("runs");
    assert!(r.checks.len() > 100, "{} checks", r.checks.len());
    for e in ["E1", "E2", "E3", "E4", "E5", "E6", "E7", "E8", "E9"] {
        assert!(
            r.checks
                .iter()
                .any(|c| c.scenario.starts_with(e) && c.passed().is_some()),
            "no judged check of {e}"
        );
    }
    assert!(r.passed(), "{}", suite::table(&r));
    assert!(r.plots.iter().all(|p| p.exists()), "{:?}", r.plots);
    let _ = std::fs::remove_dir_all(out);
}
