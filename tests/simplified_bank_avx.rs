//! Both builds of the bank's kernel ([`ehas_hil::model::bank`]): the AVX one (four f64 lanes
//! per register, chosen at run time where the CPU has AVX) and the baseline one (SSE2 on
//! x86-64) give the bits of scalar [`SimplifiedModel`]s, lane by lane, tick by tick (issue
//! 13, point 4). 19 lanes (a multiple of neither 2 nor 4, so both builds run their tails),
//! each with its own parameters, inputs and faults, through the cases the bank's one pass
//! hands to its scalar fix-up (a floored chamber, the leakage solve) and those it finishes
//! itself (both chambers above the floor, a closed valve, the stops).

use ehas_hil::model::bank::SimplifiedBank;
use ehas_hil::model::{Params, Plant, PlantFaults, PlantInputs, SimplifiedModel};

#[path = "common/setup.rs"]
mod setup;
use setup::{bits, gt_fuel};

const LANES: usize = 19;
const TICKS: u64 = 2500;

fn lane_params(i: usize) -> Params {
    let mut p = gt_fuel();
    let x = i as f64;
    p.area_head_m2 *= 1.0 + 0.02 * x;
    p.stroke_m *= 0.5 + 0.04 * x;
    p.valve_deadband_ma = 0.04 * (i % 3) as f64;
    p.coulomb_n *= (i % 4) as f64;
    if i.is_multiple_of(3) {
        p.leak_internal_m3_s_pa = 1e-12 * (x + 1.0);
        p.leak_external_m3_s_pa = 5e-13;
    }
    if i % 2 == 1 {
        p.pressure_floor_pa = 0.5 * p.return_pa;
    }
    p
}

/// A current both ways (and zero now and then: a closed valve), loads from none to aiding
/// beyond what the fluid holds (a floored chamber).
fn lane_inputs(p: &Params, i: usize, k: u64) -> PlantInputs {
    let t = k as f64 * p.tick_s;
    let wave = (2.0 * std::f64::consts::PI * (0.9 + 0.1 * i as f64) * t + i as f64).sin();
    let current_ma = if (k / 300 + i as u64).is_multiple_of(7) {
        0.0
    } else {
        0.6 * p.valve_i_max_ma * wave
    };
    let load_n = match (k / 200 + i as u64) % 3 {
        0 => 0.0,
        1 => 0.3 * p.supply_pa * p.area_head_m2,
        _ => 1.6 * p.supply_pa * p.area_head_m2,
    };
    setup::inputs(p, current_ma, load_n)
}

fn lane_faults(i: usize, k: u64) -> PlantFaults {
    let on = |period: u64, offset: u64| setup::fault_on(i, k, period, offset);
    let mut f = PlantFaults::default();
    if on(600, 31) {
        f.extra_leak_internal_m3_s_pa = 3e-12;
    }
    if on(700, 43) {
        f.valve_gain_factor = 0.6;
    }
    if on(500, 19) {
        f.friction_factor = 2.0;
    }
    f
}

fn bank(params: &[Params], avx: bool) -> SimplifiedBank {
    let mut b = setup::bank(params);
    assert_eq!(b.set_avx(avx), avx && avx_available());
    b
}

fn avx_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[test]
fn both_kernel_builds_give_the_bits_of_scalar_models() {
    let params: Vec<Params> = (0..LANES).map(lane_params).collect();
    let mut banks = [bank(&params, true), bank(&params, false)];
    assert!(!banks[1].uses_avx());
    let mut scalar: Vec<SimplifiedModel> = params.iter().map(SimplifiedModel::new).collect();
    let (mut floored, mut leaky_open, mut unfloored_open) = (0u32, 0u32, 0u32);
    for k in 0..TICKS {
        for (i, (m, p)) in scalar.iter_mut().zip(&params).enumerate() {
            let (inp, f) = (lane_inputs(p, i, k), lane_faults(i, k));
            m.set_faults(&f);
            m.step(&inp, p.tick_s);
            for b in &mut banks {
                b.set_faults(i, &f);
                b.set_inputs(i, &inp);
            }
        }
        for b in &mut banks {
            b.step(params[0].tick_s);
        }
        for (i, m) in scalar.iter().enumerate() {
            let want = m.outputs();
            for b in &banks {
                let avx = b.uses_avx();
                assert_eq!(
                    bits(&b.outputs(i)),
                    bits(&want),
                    "tick {k} lane {i} avx {avx}"
                );
            }
            let open = want.flow_number != 0.0;
            floored += u32::from(want.at_pressure_floor);
            let leak = params[i].leak_internal_m3_s_pa != 0.0
                || lane_faults(i, k) != PlantFaults::default();
            leaky_open += u32::from(open && want.q_leak_internal_m3_s != 0.0);
            unfloored_open += u32::from(open && !want.at_pressure_floor && !leak);
        }
    }
    // the run went through the fix-up's cases and the one pass's own
    assert!(floored > 100, "floored {floored}");
    assert!(leaky_open > 100, "leaky and open {leaky_open}");
    assert!(
        unfloored_open > 1000,
        "open, above the floor, no leak {unfloored_open}"
    );
}

#[test]
fn a_bank_uses_avx_where_the_cpu_has_it() {
    let params: Vec<Params> = (0..3).map(lane_params).collect();
    let b = setup::bank(&params);
    assert_eq!(b.uses_avx(), avx_available());
}
