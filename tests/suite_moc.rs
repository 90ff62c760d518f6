//! The `moc` validation suite (seed 000, lines carrying pressure waves) passes every judged
//! check of spec 000 section 5 and of the cyclic case, reports M5, M8 and the convergence
//! table, and draws its plots.

use ehas_hil::suite::{self, Judge, SuiteOptions};

#[test]
fn moc_suite_passes_every_check() {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-suite-moc-{}", std::process::id()));
    let entry = suite::find("moc").expect("registered");
    let r = (entry.run)(&SuiteOptions {
        out_dir: out.clone(),
        quick: true,
    })
    .expect("runs");
    assert!(r.passed(), "{}", suite::table(&r));
    for m in [
        "M1", "M2", "M3", "M4", "M5", "M6", "M7", "M8", "L -> 0", "cyclic",
    ] {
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
    // so is M8 (the paper leaves its inputs open), every row of it
    let m8: Vec<_> = r
        .checks
        .iter()
        .filter(|c| c.scenario.starts_with("M8"))
        .collect();
    assert!(m8.len() > 10, "{}", suite::table(&r));
    assert!(m8.iter().all(|c| matches!(c.judge, Judge::Report { .. })));
    // the cyclic case judges the Joukowsky step of every closure of its three quick cycles
    let jk = r
        .checks
        .iter()
        .filter(|c| c.scenario.starts_with("cyclic") && c.quantity.contains("-line step"))
        .count();
    assert_eq!(jk, 6, "{}", suite::table(&r));
    assert_eq!(r.plots.len(), 4);
    assert!(r.plots.iter().all(|p| p.exists()), "{:?}", r.plots);
    let _ = std::fs::remove_dir_all(out);
}
