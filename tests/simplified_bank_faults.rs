//! How a [`SimplifiedBank`] takes its lanes' faults, and its leaky lanes (issue 13, point
//! 4): the one pass leaves every leaky lane, with the valve open or closed, to the fix-up,
//! whose Newton solves run vectorised across the leaking lanes. Both must keep the bits of
//! scalar [`SimplifiedModel`]s, also for faults a change detection in `set_faults` could
//! get wrong (one was tried; it gained nothing measurable and was not kept):
//!
//! - faults that compare equal as numbers but differ in bits (an extra null bias of -0.0
//!   against 0.0) must still be taken: with a command of -0.0 mA and a configured bias of
//!   -0.0 mA, the command the model reports is -0.0 or 0.0 by the sign of that zero;
//! - faults set again unchanged every tick, switched and switched back;
//! - leaky lanes whose valve is closed (in the dead band) and open.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::bank::SimplifiedBank;
use ehas_hil::model::{Params, Plant, PlantFaults, PlantInputs, SimplifiedModel};

const LANES: usize = 7;
const TICKS: u64 = 1200;

fn lane_params(i: usize) -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    let mut p = HilConfig::load(&path, &[])
        .unwrap_or_else(|e| panic!("{e}"))
        .first()
        .params
        .clone();
    p.valve_null_bias_ma = -0.0;
    p.valve_deadband_ma = 0.5;
    p.simplified_leakage = true;
    if i.is_multiple_of(2) {
        p.leak_internal_m3_s_pa = 2e-12;
    }
    p
}

/// -0.0 mA for a while (the command's sign of zero then comes from the faults' bias), then
/// a current in and out of the dead band.
fn lane_inputs(p: &Params, i: usize, k: u64) -> PlantInputs {
    let current_ma = if (k / 100 + i as u64).is_multiple_of(3) {
        -0.0
    } else {
        0.4 * p.valve_i_max_ma * ((k as f64 * 0.01) + i as f64).sin()
    };
    PlantInputs {
        current_ma,
        supply_pa: p.supply_pa,
        return_pa: p.return_pa,
        ..PlantInputs::default()
    }
}

/// The null bias switches between 0.0 and -0.0 (equal as numbers) every 7 ticks, the supply
/// drop between 0.0 and -0.0 every 11; a leak and a clogged valve come and go.
fn lane_faults(i: usize, k: u64) -> PlantFaults {
    let sign = |period: u64| {
        if (k / period).is_multiple_of(2) {
            0.0
        } else {
            -0.0
        }
    };
    let mut f = PlantFaults {
        extra_null_bias_ma: sign(7),
        supply_drop_pa: sign(11),
        ..PlantFaults::default()
    };
    if (k / 150 + i as u64).is_multiple_of(2) {
        f.extra_leak_internal_m3_s_pa = 1e-12;
    }
    if (k / 170 + i as u64).is_multiple_of(3) {
        f.valve_gain_factor = 0.7;
    }
    f
}

#[test]
fn faults_are_taken_by_their_bits_and_leaky_lanes_keep_the_scalar_bits() {
    let params: Vec<Params> = (0..LANES).map(lane_params).collect();
    let mut bank = SimplifiedBank::new(&params).unwrap_or_else(|(i, e)| panic!("lane {i}: {e}"));
    let mut scalar: Vec<SimplifiedModel> = params.iter().map(SimplifiedModel::new).collect();
    let (mut neg_zero, mut pos_zero, mut closed_leaky, mut open_leaky) = (0u32, 0u32, 0u32, 0u32);
    for k in 0..TICKS {
        for (i, (m, p)) in scalar.iter_mut().zip(&params).enumerate() {
            let (inp, f) = (lane_inputs(p, i, k), lane_faults(i, k));
            m.set_faults(&f);
            m.step(&inp, p.tick_s);
            bank.set_faults(i, &f);
            bank.set_inputs(i, &inp);
        }
        bank.step(params[0].tick_s);
        for (i, m) in scalar.iter().enumerate() {
            let want = m.outputs();
            assert_eq!(
                bank.outputs(i).field_bits(),
                want.field_bits(),
                "tick {k} lane {i}"
            );
            let c = want.current_cmd_ma;
            neg_zero += u32::from(c == 0.0 && c.is_sign_negative());
            pos_zero += u32::from(c == 0.0 && c.is_sign_positive());
            let leaking = want.q_leak_internal_m3_s != 0.0;
            closed_leaky += u32::from(leaking && want.flow_number == 0.0);
            open_leaky += u32::from(leaking && want.flow_number != 0.0);
        }
    }
    // the run went through both signs of a zero command and both kinds of leaky lane
    assert!(neg_zero > 100, "-0.0 commands {neg_zero}");
    assert!(pos_zero > 100, "0.0 commands {pos_zero}");
    assert!(closed_leaky > 100, "closed and leaky {closed_leaky}");
    assert!(open_leaky > 100, "open and leaky {open_leaky}");
}

/// Faults that change every few ticks in every number the bank reads.
fn changing_faults(i: usize, k: u64) -> PlantFaults {
    let phase = (k / 3 + 2 * i as u64) % 5;
    PlantFaults {
        valve_gain_factor: 0.6 + 0.1 * phase as f64,
        friction_factor: 1.0 + 0.5 * (phase % 2) as f64,
        supply_drop_pa: 1e5 * (phase % 3) as f64,
        extra_null_bias_ma: 0.05 * phase as f64 - 0.1,
        extra_leak_internal_m3_s_pa: if phase == 4 { 1e-12 } else { 0.0 },
        extra_leak_external_m3_s_pa: if phase == 1 { 1e-13 } else { 0.0 },
        ..PlantFaults::default()
    }
}

/// Whether lane `i` takes new faults before tick `k`: about one tick in three, lanes apart
/// (so that the lanes set before a step are not always a run from the first lane).
fn sets_faults(i: usize, k: u64) -> bool {
    (k.wrapping_mul(2_654_435_761) ^ (i as u64).wrapping_mul(40_503)).is_multiple_of(3)
}

/// The bank takes its lanes' faults at the step, for the lanes set since the last one: on
/// each tick only some lanes are set (the others keep theirs, set ticks before), some of
/// them twice (the second call counts), and every lane keeps the bits of a scalar model
/// given the same calls; in both builds of the bank's kernels (AVX where the CPU has it).
#[test]
fn faults_set_on_some_lanes_between_steps_are_all_taken() {
    for avx in [false, true] {
        some_lanes_set_between_steps(avx);
    }
}

fn some_lanes_set_between_steps(avx: bool) {
    let params: Vec<Params> = (0..LANES).map(lane_params).collect();
    let mut bank = SimplifiedBank::new(&params).unwrap_or_else(|(i, e)| panic!("lane {i}: {e}"));
    bank.set_avx(avx);
    let mut scalar: Vec<SimplifiedModel> = params.iter().map(SimplifiedModel::new).collect();
    let (mut set, mut held, mut set_twice) = (0u32, 0u32, 0u32);
    for k in 0..600 {
        for (i, (m, p)) in scalar.iter_mut().zip(&params).enumerate() {
            let inp = lane_inputs(p, i, k);
            if sets_faults(i, k) {
                if (k + i as u64).is_multiple_of(4) {
                    bank.set_faults(i, &changing_faults(i, k + 1));
                    set_twice += 1;
                }
                let f = changing_faults(i, k);
                m.set_faults(&f);
                bank.set_faults(i, &f);
                set += 1;
            } else {
                held += 1;
            }
            m.step(&inp, p.tick_s);
            bank.set_inputs(i, &inp);
        }
        bank.step(params[0].tick_s);
        for (i, m) in scalar.iter().enumerate() {
            let want = m.outputs().field_bits();
            assert_eq!(
                bank.outputs(i).field_bits(),
                want,
                "avx {avx} tick {k} lane {i}"
            );
        }
    }
    assert!(
        set > 600 && held > 1200 && set_twice > 100,
        "{set} {held} {set_twice}"
    );
}
