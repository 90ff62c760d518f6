//! The tick engine without IPC: validation, watchdog, overrides, faults in the feedback.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::FaultSchedule;
use ehas_hil::rt::engine::{Engine, PlantMode, Received, Rejection};
use ehas_hil::wire::v1::{Command, ABI_VERSION};
use ehas_hil::wire::{self};

#[path = "support/one_actuator.rs"]
mod one_actuator;
use one_actuator::OneActuator;

fn cfg(sets: &[&str]) -> HilConfig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &sets).expect("config")
}

fn cmd(seq: u64, i: f64) -> Command {
    Command {
        version: ABI_VERSION,
        sequence: seq,
        send_time_ns: 1000 + seq,
        current_ma: i,
        ..Command::default()
    }
}

#[test]
fn before_the_first_command_the_valve_is_null_and_the_watchdog_unarmed() {
    let mut e = Engine::new(&cfg(&[]), PlantMode::Simplified);
    for _ in 0..200 {
        let o = e.tick1(None, false);
        assert_eq!(o.inputs.current_ma, 0.0);
        assert_ne!(o.feedback.status & wire::FB_NO_COMMAND_YET, 0);
        assert_eq!(o.feedback.status & wire::FB_STALE_COMMAND, 0);
    }
    assert_eq!(e.counters().watchdog_trips, 0);
}

#[test]
fn watchdog_counts_plant_ticks_and_applies_each_action() {
    for (action, extra, expect) in [
        ("\"hold\"", None, 4.0),
        ("\"null\"", None, 0.0),
        (
            "\"fail_safe\"",
            Some("watchdog.fail_safe_current_ma=-3.5"),
            -3.5,
        ),
    ] {
        let a = format!("watchdog.action={action}");
        let mut sets = vec!["watchdog.timeout_s=0.01", a.as_str()];
        sets.extend(extra);
        let mut e = Engine::new(&cfg(&sets), PlantMode::Simplified);
        assert_eq!(e.watchdog_timeout_ticks(), 10);
        let o = e.tick1(Some(&cmd(1, 4.0)), false);
        assert_eq!(o.received, Received::Applied);
        for k in 1..10 {
            let o = e.tick1(None, false);
            assert_eq!(
                o.feedback.status & wire::FB_STALE_COMMAND,
                0,
                "tick {k} is within the timeout"
            );
            assert_eq!(o.inputs.current_ma, 4.0);
        }
        let o = e.tick1(None, false);
        assert_ne!(
            o.feedback.status & wire::FB_STALE_COMMAND,
            0,
            "{action}: trips after 10 ticks"
        );
        assert_eq!(o.inputs.current_ma, expect, "{action}");
        assert_eq!(o.feedback.current_applied_ma, expect);
        assert_eq!(e.counters().watchdog_trips, 1);
        // recovery
        let o = e.tick1(Some(&cmd(2, 1.0)), false);
        assert_eq!(o.feedback.status & wire::FB_STALE_COMMAND, 0);
        assert_eq!(o.inputs.current_ma, 1.0);
        assert_eq!(o.feedback.command_sequence, 2);
    }
}

#[test]
fn every_invalid_command_is_rejected_with_its_reason() {
    let mut e = Engine::new(
        &cfg(&[
            "limits.max_current_ma=20",
            "limits.max_load_n=5000",
            "limits.max_pressure_pa=3e7",
        ]),
        PlantMode::Simplified,
    );
    e.tick1(Some(&cmd(1, 2.0)), false);
    let mut v = cmd(2, 1.0);
    v.version = 2;
    let mut f = cmd(3, 1.0);
    f.flags = 1 << 5;
    let mut load = cmd(4, 1.0);
    load.load_n = 6000.0;
    let mut nan_load = cmd(5, 1.0);
    nan_load.load_n = f64::NAN;
    let mut sup = cmd(6, 1.0);
    sup.flags = wire::CMD_SUPPLY_OVERRIDE;
    sup.supply_pa = 4e7;
    let mut sup_nan = cmd(7, 1.0);
    sup_nan.flags = wire::CMD_SUPPLY_OVERRIDE;
    sup_nan.supply_pa = f64::NAN;
    let mut ret = cmd(8, 1.0);
    ret.flags = wire::CMD_RETURN_OVERRIDE;
    ret.return_pa = 7.5e6; // >= configured supply
    let cases = [
        (v, Rejection::Version),
        (f, Rejection::Flags),
        (cmd(9, 25.0), Rejection::Current),
        (cmd(10, f64::INFINITY), Rejection::NotFinite),
        (load, Rejection::Load),
        (nan_load, Rejection::NotFinite),
        (sup, Rejection::Pressure),
        (sup_nan, Rejection::NotFinite),
        (ret, Rejection::Pressure),
    ];
    for (i, (c, why)) in cases.iter().enumerate() {
        let o = e.tick1(Some(c), false);
        assert_eq!(o.received, Received::Rejected(*why), "case {i}");
        assert_ne!(o.feedback.status & wire::FB_COMMAND_REJECTED, 0);
        assert_eq!(o.feedback.command_sequence, 1, "never applied");
        assert_eq!(o.inputs.current_ma, 2.0);
        assert_eq!(o.feedback.commands_rejected, i as u64 + 1);
    }
    // a rejected command does not feed the watchdog
    assert_eq!(e.counters().commands_applied, 1);
}

#[test]
fn pressure_overrides_reach_the_plant() {
    let mut e = Engine::new(&cfg(&[]), PlantMode::Simplified);
    let mut c = cmd(1, 5.0);
    c.flags = wire::CMD_SUPPLY_OVERRIDE | wire::CMD_RETURN_OVERRIDE;
    c.supply_pa = 5.0e6;
    c.return_pa = 0.5e6;
    let o = e.tick1(Some(&c), false);
    assert_eq!((o.inputs.supply_pa, o.inputs.return_pa), (5.0e6, 0.5e6));
    assert_eq!((o.feedback.supply_pa, o.feedback.return_pa), (5.0e6, 0.5e6));
}

#[test]
fn sensor_faults_change_the_feedback_not_the_truth_and_set_the_mask() {
    let c = cfg(&[]);
    let text = "[[fault]]\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 5\nmagnitude = 0.001\n";
    let sched = FaultSchedule::from_toml_str("inline", text, c.tick_s()).expect("schedule");
    let mut healthy = Engine::new(&c, PlantMode::Simplified);
    let mut faulty = Engine::with_faults(&c, PlantMode::Simplified, &sched);
    for k in 0..20u64 {
        let cm = (k == 0).then(|| cmd(1, 2.0));
        let a = healthy.tick1(cm.as_ref(), false);
        let b = faulty.tick1(cm.as_ref(), false);
        assert_eq!(a.truth, b.truth, "the plant itself is unchanged");
        if k < 5 {
            assert_eq!(b.feedback.fault_mask, 0);
            assert_eq!(a.feedback.position_m, b.feedback.position_m);
        } else {
            assert_eq!(b.feedback.fault_mask, ehas_hil::faults::FAULT_LVDT_BIAS);
            assert_ne!(b.feedback.status & wire::FB_FAULT_ACTIVE, 0);
            assert!((b.feedback.position_m - a.feedback.position_m - 0.001).abs() < 1e-12);
        }
    }
}

#[test]
fn shadow_mode_steps_both_models_on_the_same_inputs() {
    let mut e = Engine::new(&cfg(&[]), PlantMode::Shadow);
    let mut last = None;
    for k in 0..100 {
        let c = (k == 0).then(|| cmd(1, 5.0));
        let o = e.tick1(c.as_ref(), false);
        last = o.shadow;
        assert_eq!(o.shadow.map(|s| s.tick), Some(k));
    }
    let s = last.expect("shadow");
    assert!(s.reference_position_m > 0.025 && s.simplified_position_m > 0.025);
    assert!(s.position_diff_m.abs() < 2e-4, "{s:?}");
    assert!(Engine::new(&cfg(&[]), PlantMode::Simplified)
        .tick1(None, false)
        .shadow
        .is_none());
}

#[test]
fn a_return_pressure_override_of_zero_or_negative_zero_is_rejected() {
    let mut e = Engine::new(&cfg(&[]), PlantMode::Simplified);
    e.tick1(Some(&cmd(1, 2.0)), false);
    for (i, pa) in [0.0, -0.0, -1.0].into_iter().enumerate() {
        let mut c = cmd(2 + i as u64, 1.0);
        c.flags = wire::CMD_RETURN_OVERRIDE;
        c.return_pa = pa;
        let o = e.tick1(Some(&c), false);
        assert_eq!(
            o.received,
            Received::Rejected(Rejection::Pressure),
            "return override {pa:?} Pa"
        );
        assert_eq!(o.feedback.command_sequence, 1, "never applied");
        assert_ne!(o.inputs.return_pa, pa);
    }
    // the smallest positive override is a pressure and is applied
    let mut c = cmd(9, 1.0);
    c.flags = wire::CMD_RETURN_OVERRIDE;
    c.return_pa = 1.0;
    let o = e.tick1(Some(&c), false);
    assert_eq!(o.received, Received::Applied);
    assert_eq!(o.inputs.return_pa, 1.0);
}

#[test]
fn an_aiding_load_beyond_the_floor_sets_the_cavitation_flag_in_either_model() {
    // -3000 N pulls the extending piston harder than the head chamber can hold on gt-fuel:
    // the head chamber sits at the pressure floor (issue 7, item 24). With no load, never.
    for mode in [PlantMode::Simplified, PlantMode::Reference] {
        for (load, expect) in [(-3000.0, true), (0.0, false)] {
            let mut e = Engine::new(&cfg(&[]), mode);
            let mut flagged = 0;
            for k in 0..100u64 {
                // a command every tick, so the watchdog never nulls the valve
                let mut c = cmd(k + 1, 5.0);
                c.load_n = load;
                let o = e.tick1(Some(&c), false);
                let cav = o.feedback.status & wire::FB_CAVITATION != 0;
                assert_eq!(cav, o.truth.at_pressure_floor);
                flagged += cav as u32;
            }
            if expect {
                assert!(flagged >= 90, "{mode:?}, {load} N: {flagged} ticks of 100");
            } else {
                assert_eq!(flagged, 0, "{mode:?}, {load} N");
            }
        }
    }
}

/// A recording header's plant mode is read back (replay) through the same table that wrote
/// it, and the mode names the model that is the plant (in shadow mode the simplified one).
#[test]
fn plant_mode_names_round_trip_and_name_the_plant_model() {
    use ehas_hil::model::ModelKind;
    for m in [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ] {
        assert_eq!(PlantMode::from_name(m.as_str()), Some(m));
    }
    for other in ["", "both", "Simplified", "shadow "] {
        assert_eq!(PlantMode::from_name(other), None, "{other:?}");
    }
    assert_eq!(PlantMode::Simplified.plant_kind(), ModelKind::Simplified);
    assert_eq!(PlantMode::Reference.plant_kind(), ModelKind::Reference);
    assert_eq!(PlantMode::Shadow.plant_kind(), ModelKind::Simplified);
}

/// The engine's outcome maps to the recorded form in one place, onto the recorded byte values.
#[test]
fn received_maps_onto_the_recorded_rx_kind() {
    use ehas_hil::telemetry::tick::RxKind;
    assert_eq!(Received::Nothing.rx_kind(), RxKind::None);
    assert_eq!(Received::Applied.rx_kind(), RxKind::Applied);
    for r in [
        Rejection::Version,
        Rejection::Flags,
        Rejection::NotFinite,
        Rejection::Current,
        Rejection::Load,
        Rejection::Pressure,
    ] {
        assert_eq!(Received::Rejected(r).rx_kind(), RxKind::Rejected);
    }
    assert_eq!(
        [
            RxKind::None as u8,
            RxKind::Applied as u8,
            RxKind::Rejected as u8
        ],
        [0, 1, 2]
    );
}
