//! The simplified model's `outputs()` against what its `step` returned (issue 13, point 2).
//!
//! The model keeps only the part of the last tick's outputs that its state cannot give (the
//! pressures, flows, supply after the drop, the command and flow number, the flags) and
//! rebuilds the rest from its position, velocity and valve stage. These tests pin that the
//! rebuilt outputs are the step's, bit for bit, on both valve kinds the model holds, with the
//! faults changed between the step and the read (so a field derived from the faults now
//! instead of the tick's would differ), through the stops, reversals and saturation.
//!
//! The tick takes the flow number and the openings from one call,
//! [`ValveStage::advance_with_openings`] (the proportional stage applies its dead band and
//! saturation once for both): checked here against `advance` then `openings`.

use std::path::PathBuf;

use ehas_hil::config::HilConfig;
use ehas_hil::model::{
    InitialState, Params, Plant, PlantFaults, PlantInputs, PlantOutputs, SimplifiedModel,
    ValveStage,
};

fn params(file: &str) -> Params {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config")
        .join(file);
    match HilConfig::load(&path, &[]) {
        Ok(c) => c.first().params.clone(),
        Err(e) => panic!("{file}: {e}"),
    }
}

/// Faults that differ tick by tick in every field the tick reads.
fn faults_at(k: u32) -> PlantFaults {
    let s = f64::from(k % 7);
    PlantFaults {
        valve_gain_factor: 1.0 - 0.05 * s,
        extra_null_bias_ma: 0.1 * s - 0.3,
        friction_factor: 1.0 + 0.1 * s,
        supply_drop_pa: 2.0e5 * s,
        extra_leak_internal_m3_s_pa: if k.is_multiple_of(3) { 1e-12 } else { 0.0 },
        ..PlantFaults::default()
    }
}

/// A command that saturates both ways, reverses and drives into both stops.
fn current_at(k: u32) -> f64 {
    match (k / 150) % 4 {
        0 => 30.0,
        1 => -4.0 + 0.01 * f64::from(k % 150),
        2 => -30.0,
        _ => 0.0,
    }
}

/// Steps `params`' simplified model for 1200 ticks, changing the faults after each step, and
/// checks `outputs()` against the step's outputs every tick; returns how many ticks were at a
/// stop and how many moving, so the caller can check the run covered both.
fn check_outputs(file: &str) -> (u32, u32) {
    let p = params(file);
    let mut m = SimplifiedModel::new(&p);
    let rest = PlantInputs::at_rest(&p);
    m.reset(&InitialState::at(0.5 * p.stroke_m), &rest);
    let o = m.outputs();
    assert_eq!((o.position_m, o.velocity_m_s), (0.5 * p.stroke_m, 0.0));
    assert_eq!(
        o.lagged_current_ma.to_bits(),
        0,
        "{file}: reset lagged current"
    );
    assert_eq!(o.valve_opening_1.to_bits(), 0, "{file}: reset opening 1");
    assert_eq!(o.valve_opening_2.to_bits(), 0, "{file}: reset opening 2");
    let (mut at_stop, mut moving) = (0, 0);
    for k in 0..1200 {
        m.set_faults(&faults_at(k));
        let inputs = PlantInputs {
            current_ma: current_at(k),
            load_n: 500.0 * f64::from(k % 5),
            ..rest
        };
        let stepped: PlantOutputs = m.step(&inputs, p.tick_s);
        m.set_faults(&faults_at(k + 1));
        assert_eq!(
            stepped.field_bits(),
            m.outputs().field_bits(),
            "{file}: tick {k}"
        );
        if stepped.at_retract_stop || stepped.at_extend_stop {
            at_stop += 1;
        } else if stepped.velocity_m_s != 0.0 {
            moving += 1;
        }
    }
    (at_stop, moving)
}

#[test]
fn proportional_outputs_are_the_steps_bit_for_bit() {
    let (at_stop, moving) = check_outputs("gt-fuel.toml");
    assert!(
        at_stop > 0 && moving > 0,
        "{at_stop} at a stop, {moving} moving"
    );
}

#[test]
fn flapper_nozzle_outputs_are_the_steps_bit_for_bit() {
    let (at_stop, moving) = check_outputs("gt-fuel-ehsv.toml");
    assert!(
        at_stop > 0 && moving > 0,
        "{at_stop} at a stop, {moving} moving"
    );
}

/// `advance_with_openings` against `advance` then `openings` on a clone of the same stage,
/// through the dead band, both saturations and a gain fault; returns how many steps were
/// saturated and in the dead band.
fn check_advance_with_openings(file: &str) -> (u32, u32) {
    let p = params(file);
    let mut a = ValveStage::new(&p, p.tick_s);
    let mut b = a.clone();
    let (mut saturated, mut closed) = (0, 0);
    for k in 0..1200 {
        let f = faults_at(k);
        let cmd = a.command_ma(current_at(k), &f);
        let (fnum, openings) = a.advance_with_openings(cmd, &f);
        let fnum_b = b.advance(cmd, &f);
        let openings_b = b.openings();
        assert_eq!(fnum.to_bits(), fnum_b.to_bits(), "{file}: step {k}");
        assert_eq!(
            openings.map(f64::to_bits),
            openings_b.map(f64::to_bits),
            "{file}: step {k}"
        );
        if openings[0].abs() == 1.0 {
            saturated += 1;
        } else if fnum == 0.0 {
            closed += 1;
        }
    }
    (saturated, closed)
}

#[test]
fn proportional_flow_number_and_opening_from_one_call_are_the_two_calls() {
    let (saturated, closed) = check_advance_with_openings("gt-fuel.toml");
    assert!(
        saturated > 0 && closed > 0,
        "{saturated} saturated, {closed} closed"
    );
}

#[test]
fn flapper_nozzle_flow_number_and_openings_from_one_call_are_the_two_calls() {
    check_advance_with_openings("gt-fuel-ehsv.toml");
}
