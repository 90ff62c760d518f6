//! The `ehsv` validation suite (seed 004, spec section 6, E1-E9) passes every check in its
//! quick form (the slowest cases shortened), and writes its spool/flapper/jack plot.

use ehas_hil::suite::{self, SuiteOptions};

#[test]
fn ehsv_suite_passes_every_check() {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-suite-ehsv-{}", std::process::id()));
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
    // the spec's cases added after the first version: judged (E5 loads during the step, E9's
    // friction variants) or reported as the spec asks (E6 (ii))
    for (prefix, judged) in [
        ("E5 load opposing during", true),
        ("E5 load favouring during", true),
        ("E9 PI, backlash 0, FS_sv = FD_sv", true),
        ("E9 PI, backlash 0, FS_J = FD_J", true),
        ("E6(ii)", false),
    ] {
        assert!(
            r.checks
                .iter()
                .any(|c| c.scenario.starts_with(prefix) && c.passed().is_some() == judged),
            "no {} check of {prefix}",
            if judged { "judged" } else { "reported" }
        );
    }
    assert!(r.passed(), "{}", suite::table(&r));
    assert!(r.plots.iter().all(|p| p.exists()), "{:?}", r.plots);
    let _ = std::fs::remove_dir_all(out);
}
