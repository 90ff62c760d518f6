//! The `moc` validation suite (seed 000, lines carrying pressure waves) passes every judged
//! check of spec 000 section 5, reports M5 and the convergence table, and draws its plots.

use ehas_hil::suite::{self, Judge, SuiteOptions};

#[test]
fn moc_suite_passes_every_check() {
    let out = std::env::temp_dir().join(format!("ehas-suite-moc-{}", std::process::id()));
    let entry = suite::find("moc").expect("registered");
    let r = (entry.run)(&SuiteOptions {
        out_dir: out.clone(),
        quick: true,
    })
    .expect("runs");
    assert!(r.passed(), "{}", suite::table(&r));
    for m in ["M1", "M2", "M3", "M4", "M5", "M6", "M7", "L -> 0"] {
        assert!(
            r.checks.iter().any(|c| c.scenario.starts_with(m)),
            "no {m} in {}",
            suite::table(&r)
        );
    }
    // M5 is reported beside the spec, not judged
    assert!(r
        .checks
        .iter()
        .filter(|c| c.quantity == "head surge above steady")
        .all(|c| matches!(c.judge, Judge::Report { .. })));
    assert_eq!(r.plots.len(), 2);
    assert!(r.plots.iter().all(|p| p.exists()), "{:?}", r.plots);
    let _ = std::fs::remove_dir_all(out);
}
