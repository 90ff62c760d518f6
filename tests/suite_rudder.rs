//! The `rudder` validation suite (seed 001, spec 001-rudder-servo.md section 7) passes every
//! check in its quick form (the same scenarios without the w = 6e-5 / 7e-5 R3 runs, the w =
//! 5e-5 R1 runs and the 1.6 s paper to-stop runs).

use ehas_hil::suite::{self, SuiteOptions};

#[test]
fn rudder_suite_passes_every_check() {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-suite-rudder-{}", std::process::id()));
    let entry = suite::find("rudder").expect("registered");
    let r = (entry.run)(&SuiteOptions {
        out_dir: out.clone(),
        quick: true,
    })
    .expect("runs");
    assert!(r.passed(), "{}", suite::table(&r));
    // the scenarios are all there: R0-R5 and the eigenvalue checks
    for sc in [
        "R0",
        "modes",
        "stability",
        "R1",
        "R2 default",
        "R2 paper",
        "R3",
        "R4",
        "R5",
    ] {
        assert!(
            r.checks.iter().any(|c| c.scenario.starts_with(sc)),
            "no {sc} checks"
        );
    }
    // the fluid ordering and both presets' ratios are judged, not just reported
    for q in [
        "rise time 500B-4 > LD-4 > Skydrol 5",
        "t90 ratio 500B-4/LD-4",
    ] {
        assert_eq!(
            r.checks
                .iter()
                .filter(|c| c.quantity == q && c.passed() == Some(true))
                .count(),
            2,
            "{q} in both presets"
        );
    }
    assert!(r.plots.iter().all(|p| p.exists()), "{:?}", r.plots);
    let _ = std::fs::remove_dir_all(out);
}
