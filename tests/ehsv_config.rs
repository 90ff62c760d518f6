//! The flapper-nozzle sets' `[ehsv]` and `[thesis]` sections are validated like every other
//! section: a bad value gives one line naming the key, the value and the rule, including the
//! step-size rules (the substep divides the tick and resolves the 901 Hz flapper mode).

use std::path::Path;

use ehas_hil::config::HilConfig;

fn rejects(file: &str, set: &str, needles: &[&str]) {
    let e = match HilConfig::load(Path::new(file), &[set.to_string()]) {
        Ok(_) => panic!("{file} --set {set} must be rejected"),
        Err(e) => e.to_string(),
    };
    assert!(!e.contains('\n'), "one line: {e}");
    for n in needles {
        assert!(e.contains(n), "{set}: {e:?} should contain {n:?}");
    }
}

const USE_A: &str = "hil-config/gt-fuel-ehsv.toml";
const THESIS: &str = "hil-config/ehsv-thesis.toml";

#[test]
fn both_sets_load_with_their_valve_kind() {
    for f in [USE_A, THESIS] {
        let c = HilConfig::load(Path::new(f), &[]).expect("loads");
        assert!(c.first().params.ehsv.is_some(), "{f}");
    }
}

#[test]
fn the_substep_must_divide_the_tick_and_resolve_the_flapper() {
    rejects(
        USE_A,
        "ehsv.substep_s=3e-5",
        &["substep_s", "0.00003", "divide"],
    );
    rejects(USE_A, "ehsv.substep_s=2e-3", &["substep_s", "divide"]);
    // 1e-4 divides 1 ms but omega*h = 0.57 on the 5661 rad/s flapper mode
    rejects(
        USE_A,
        "ehsv.substep_s=1e-4",
        &["substep_s", "flapper mode", "omega*h"],
    );
    rejects(THESIS, "ehsv.substep_s=0", &["substep_s", "0"]);
}

#[test]
fn bad_valve_and_thesis_values_name_the_key_and_the_rule() {
    for (set, needles) in [
        ("ehsv.msv_kg=0.005", &["msv_kg", "0.005"][..]),
        ("ehsv.spool_fd_n=0.3", &["spool_fd_n", "0.3", "spool_fs_n"]),
        ("ehsv.k_intas=1.5", &["k_intas", "1.5"]),
        ("ehsv.hysteresis_ma=-0.1", &["hysteresis_ma", "-0.1"]),
        ("ehsv.xf_max_m=0", &["xf_max_m", "0"]),
        ("ehsv.lap_m=4e-4", &["lap_m", "xs_max_m"]),
        ("ehsv.tick_form=\"fast\"", &["tick_form", "fast"]),
    ] {
        rejects(USE_A, set, needles);
    }
    for (set, needles) in [
        ("thesis.xss_m=0", &["xss_m", "0"][..]),
        ("thesis.fdj_n=500", &["fdj_n", "500"]),
        ("thesis.psr_pa=-1", &["psr_pa", "-1"]),
    ] {
        rejects(THESIS, set, needles);
    }
}
