//! The bank of simplified actuators ([`ehas_hil::model::bank`]) gives the same bits as N
//! scalar [`SimplifiedModel`]s (issue 13, point 4).
//!
//! 13 lanes (not a multiple of any vector width), each with its own parameters (areas, stroke,
//! valve lag, dead band, null bias, saturation, friction and its compensation form, leakage,
//! pressure floor), its own inputs every tick (currents both ways and inside the dead band,
//! opposing and aiding loads, supply overrides) and its own plant faults switching on and off,
//! for 3000 ticks: every field of every lane's outputs is compared bit for bit with a scalar
//! model stepped beside it. The run is checked to go through what the bank decides by select
//! rather than branch: both valve branches, a closed valve, both stops (driven into them and
//! leaving them), both chambers at the pressure floor and the leakage-corrected solve.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::bank::{
    eligible, BankIneligible, SimplifiedBank, SHARED_CONSTANTS_MIN_MEAN_RUN,
};
use ehas_hil::model::{
    FrictionCompensation, InitialState, Params, Plant, PlantFaults, PlantInputs, PlantOutputs,
    SimplifiedModel, ValveKind,
};

#[path = "common/setup.rs"]
mod setup;
use setup::{bits, gt_fuel};

const LANES: usize = 13;
const TICKS: u64 = 3000;

/// Lane `i`'s parameters: gt-fuel with a different twist per lane.
fn lane_params(i: usize) -> Params {
    let mut p = gt_fuel();
    let x = i as f64;
    p.area_head_m2 *= 1.0 + 0.03 * x;
    p.area_rod_m2 *= 1.0 + 0.01 * x;
    p.stroke_m *= 0.6 + 0.05 * x;
    p.valve_wn_rad_s *= 0.8 + 0.04 * x;
    p.valve_zeta = [0.5, 0.7, 1.0, 1.4][i % 4];
    p.valve_deadband_ma = 0.05 * (i % 3) as f64;
    p.valve_null_bias_ma = 0.02 * x - 0.1;
    p.valve_i_max_ma *= 0.7 + 0.05 * x;
    p.valve_fn_per_ma *= 0.9 + 0.02 * x;
    p.viscous_n_s_per_m *= 0.5 + 0.1 * x;
    p.coulomb_n *= (i % 5) as f64 * 0.5;
    if i % 4 == 3 {
        p.friction_compensation = FrictionCompensation::Paper;
    }
    if i % 3 == 1 {
        p.leak_internal_m3_s_pa = 2e-12 * x;
        p.leak_external_m3_s_pa = if i.is_multiple_of(2) { 1e-12 } else { 0.0 };
    }
    if i == 7 {
        p.simplified_leakage = false;
        p.leak_internal_m3_s_pa = 3e-12;
    }
    if i.is_multiple_of(2) {
        p.pressure_floor_pa = 0.5 * p.return_pa;
    }
    p
}

/// Lane `i`'s inputs at tick `k`: a current wave of its own (both ways, through the dead
/// band, long enough one way to reach a stop), a load schedule (none, opposing, aiding beyond
/// what the fluid holds) and now and then a lower supply.
fn lane_inputs(p: &Params, i: usize, k: u64) -> PlantInputs {
    let t = k as f64 * p.tick_s;
    let x = i as f64;
    let phase = (2.0 * std::f64::consts::PI * (0.7 + 0.15 * x) * t + x).sin();
    let current_ma = if (k / 400 + i as u64).is_multiple_of(5) {
        0.02 * phase // inside the dead band
    } else {
        (0.2 + 0.06 * x) * p.valve_i_max_ma * phase
    };
    let load_n = match (k / 250 + i as u64) % 4 {
        0 => 0.0,
        1 => 0.4 * p.supply_pa * p.area_head_m2,
        2 => -1.5 * p.supply_pa * p.area_rod_m2,
        _ => 1.5 * p.supply_pa * p.area_head_m2,
    };
    let supply_pa = if (k / 300 + i as u64).is_multiple_of(6) {
        0.6 * p.supply_pa
    } else {
        p.supply_pa
    };
    PlantInputs {
        supply_pa,
        ..setup::inputs(p, current_ma, load_n)
    }
}

/// Lane `i`'s plant faults at tick `k`: on and off in windows of their own.
fn lane_faults(p: &Params, i: usize, k: u64) -> PlantFaults {
    let on = |period: u64, offset: u64| setup::fault_on(i, k, period, offset);
    let mut f = PlantFaults::default();
    if on(700, 37) {
        f.extra_leak_internal_m3_s_pa = 4e-12;
    }
    if on(900, 53) {
        f.extra_leak_external_m3_s_pa = 1e-12;
    }
    if on(500, 29) {
        f.valve_gain_factor = 0.7;
    }
    if on(800, 61) {
        f.extra_null_bias_ma = 0.3;
    }
    if on(600, 17) {
        f.friction_factor = 3.0;
    }
    if on(1100, 71) {
        f.supply_drop_pa = 0.2 * p.supply_pa;
    }
    f
}

/// What the run went through, over all lanes.
#[derive(Debug, Default)]
struct Coverage {
    extend: u32,
    retract: u32,
    closed: u32,
    driven_into_extend_stop: u32,
    driven_into_retract_stop: u32,
    left_a_stop: u32,
    head_floor: u32,
    rod_floor: u32,
    leaky_open: u32,
}

#[test]
fn the_bank_gives_the_bits_of_scalar_models_lane_by_lane() {
    let params: Vec<Params> = (0..LANES).map(lane_params).collect();
    let bank = setup::bank(&params);
    // every lane differs: the pass reads each lane's constants from its column
    assert_eq!(bank.constant_runs(), LANES);
    assert!(!bank.uses_shared_constants());
    check_coverage(&run_beside_scalar_models(bank, &params, TICKS));
}

/// The 13 parameter sets again, each on a run of consecutive lanes (of 1 to 15 lanes), so
/// that the pass reads each run's constants once (`Splat`) in place of the columns; every
/// lane has inputs and faults of its own.
#[test]
fn lanes_that_share_their_constants_give_the_bits_of_scalar_models() {
    let sizes = [12, 1, 9, 7, 15, 3, 10];
    let params: Vec<Params> = (0..LANES)
        .flat_map(|g| std::iter::repeat_n(lane_params(g), sizes[g % sizes.len()]))
        .collect();
    let mut bank = setup::bank(&params);
    assert_eq!(bank.constant_runs(), LANES);
    bank.set_shared_constants(true);
    assert!(bank.uses_shared_constants());
    // both builds of the pass: the baseline one, and AVX where the CPU has it
    for avx in [false, true] {
        let mut b = bank.clone();
        if b.set_avx(avx) == avx {
            check_coverage(&run_beside_scalar_models(b, &params, TICKS));
        }
    }
}

/// Every parameter that enters a constant of the pass, changed alone, splits a run of equal
/// lanes in two, and the two runs give the bits of scalar models: a constant left out of the
/// bank's comparison of lanes would make one run, and its lanes would step with the other
/// run's value.
#[test]
fn each_constant_alone_splits_a_run() {
    type Change = fn(&mut Params);
    let changes: [(&str, Change); 18] = [
        ("valve_wn_rad_s", |p| p.valve_wn_rad_s *= 1.1),
        ("valve_zeta", |p| p.valve_zeta *= 1.1),
        ("valve_deadband_ma", |p| p.valve_deadband_ma += 0.05),
        ("valve_i_max_ma", |p| p.valve_i_max_ma *= 1.1),
        ("valve_fn_per_ma", |p| p.valve_fn_per_ma *= 1.1),
        ("valve_null_bias_ma", |p| p.valve_null_bias_ma += 0.1),
        ("valve_p_tr_pa", |p| p.valve_p_tr_pa *= 1.1),
        ("viscous_n_s_per_m", |p| p.viscous_n_s_per_m *= 1.1),
        ("coulomb_n", |p| p.coulomb_n += 10.0),
        ("friction_compensation", |p| {
            p.friction_compensation = FrictionCompensation::Paper
        }),
        ("stroke_m", |p| p.stroke_m *= 1.1),
        ("area_head_m2", |p| p.area_head_m2 *= 1.1),
        ("area_rod_m2", |p| p.area_rod_m2 *= 1.1),
        ("ambient_pa", |p| p.ambient_pa *= 1.1),
        ("pressure_floor_pa", |p| {
            p.pressure_floor_pa += 0.1 * p.return_pa
        }),
        ("leak_internal_m3_s_pa", |p| {
            p.leak_internal_m3_s_pa += 1e-12
        }),
        ("leak_external_m3_s_pa", |p| {
            p.leak_external_m3_s_pa += 1e-12
        }),
        ("simplified_leakage", |p| {
            p.simplified_leakage = !p.simplified_leakage
        }),
    ];
    let base = lane_params(1);
    for (what, change) in changes {
        let mut other = base.clone();
        change(&mut other);
        let mut params = vec![base.clone(); 8];
        params.extend(std::iter::repeat_n(other, 8));
        let mut bank = setup::bank(&params);
        assert_eq!(bank.constant_runs(), 2, "{what} alone must split the run");
        bank.set_shared_constants(true);
        for avx in [false, true] {
            let mut b = bank.clone();
            if b.set_avx(avx) == avx {
                run_beside_scalar_models(b, &params, 300);
            }
        }
    }
}

/// A new bank reads shared constants where its runs of equal lanes are long enough
/// (`SHARED_CONSTANTS_MIN_MEAN_RUN`), and lanes equal in every value but one bit are two runs.
#[test]
fn a_bank_shares_constants_where_its_runs_are_long() {
    let n = 2 * SHARED_CONSTANTS_MIN_MEAN_RUN;
    let one = setup::bank(&vec![lane_params(0); n]);
    assert_eq!(one.constant_runs(), 1);
    assert!(one.uses_shared_constants());
    let distinct: Vec<Params> = (0..n).map(lane_params).collect();
    assert!(!setup::bank(&distinct).uses_shared_constants());
    let mut two = vec![lane_params(0); n];
    for p in &mut two[n / 2..] {
        p.valve_null_bias_ma = f64::from_bits(p.valve_null_bias_ma.to_bits() + 1);
    }
    let mut zero = vec![lane_params(0); 2];
    (zero[0].valve_null_bias_ma, zero[1].valve_null_bias_ma) = (0.0, -0.0);
    assert_eq!(setup::bank(&zero).constant_runs(), 2, "0.0 and -0.0 differ");
    assert_eq!(setup::bank(&two).constant_runs(), 2);
}

/// Steps `bank` (its lanes `params`, each from a start of its own) beside one scalar model
/// per lane for `ticks` ticks, each lane with its own inputs and faults, and compares every
/// output field bit for bit; returns what the run went through.
fn run_beside_scalar_models(mut bank: SimplifiedBank, params: &[Params], ticks: u64) -> Coverage {
    let mut scalar: Vec<SimplifiedModel> = params.iter().map(SimplifiedModel::new).collect();
    for (i, (m, p)) in scalar.iter_mut().zip(params).enumerate() {
        let init = InitialState::at((0.2 + 0.05 * (i % LANES) as f64) * p.stroke_m);
        let inp = lane_inputs(p, i, 0);
        m.reset(&init, &inp);
        bank.reset(i, &init, &inp);
        assert_eq!(bits(&bank.outputs(i)), bits(&m.outputs()), "lane {i} reset");
    }
    let mut cov = Coverage::default();
    let mut was_stopped = vec![false; params.len()];
    for k in 0..ticks {
        for (i, p) in params.iter().enumerate() {
            let f = lane_faults(p, i, k);
            scalar[i].set_faults(&f);
            bank.set_faults(i, &f);
            bank.set_inputs(i, &lane_inputs(p, i, k));
        }
        bank.step(params[0].tick_s);
        for (i, p) in params.iter().enumerate() {
            let want = scalar[i].step(&lane_inputs(p, i, k), p.tick_s);
            let got = bank.outputs(i);
            assert_eq!(
                bits(&got),
                bits(&want),
                "tick {k} lane {i}:\n bank   {got:?}\n scalar {want:?}"
            );
            cov.count(&want, p, &mut was_stopped[i]);
        }
    }
    cov
}

impl Coverage {
    /// Counts what one lane's outputs of one tick went through.
    fn count(&mut self, want: &PlantOutputs, p: &Params, was_stopped: &mut bool) {
        let fnum = want.flow_number;
        self.extend += (fnum > 0.0) as u32;
        self.retract += (fnum < 0.0) as u32;
        self.closed += (fnum == 0.0) as u32;
        let stopped = (want.at_extend_stop || want.at_retract_stop) && want.velocity_m_s == 0.0;
        self.driven_into_extend_stop += (want.at_extend_stop && fnum > 0.0) as u32;
        self.driven_into_retract_stop += (want.at_retract_stop && fnum < 0.0) as u32;
        self.left_a_stop += (*was_stopped && !stopped) as u32;
        *was_stopped = stopped;
        if want.at_pressure_floor {
            if want.p_head_pa == p.pressure_floor_pa {
                self.head_floor += 1;
            } else {
                self.rod_floor += 1;
            }
        }
        self.leaky_open += (want.q_leak_internal_m3_s != 0.0 && fnum != 0.0) as u32;
    }
}

/// Every case the bank decides by select must have occurred at least ten times.
fn check_coverage(cov: &Coverage) {
    for (what, n) in [
        ("extend", cov.extend),
        ("retract", cov.retract),
        ("closed", cov.closed),
        ("driven into the extend stop", cov.driven_into_extend_stop),
        ("driven into the retract stop", cov.driven_into_retract_stop),
        ("left a stop", cov.left_a_stop),
        ("head at the floor", cov.head_floor),
        ("rod at the floor", cov.rod_floor),
        ("leakage-corrected solve", cov.leaky_open),
    ] {
        assert!(n >= 10, "the run must go through '{what}': {cov:?}");
    }
}

/// A changed step re-discretises every lane's lag as the scalar model does, whichever way
/// the pass reads the constants: the bank's own choice, or either one chosen, which holds
/// through the change (that re-discretises the lags and finds the runs again).
#[test]
fn a_changed_step_re_discretises_every_lane_as_the_scalar_model() {
    let params: Vec<Params> = (0..3).map(lane_params).collect();
    for chosen in [None, Some(true), Some(false)] {
        let mut bank = setup::bank(&params);
        if let Some(on) = chosen {
            bank.set_shared_constants(on);
        }
        let reading = bank.uses_shared_constants();
        let mut scalar: Vec<SimplifiedModel> = params.iter().map(SimplifiedModel::new).collect();
        for k in 0..200 {
            let dt = if k < 100 { 1e-3 } else { 5e-4 };
            for (i, p) in params.iter().enumerate() {
                bank.set_inputs(i, &lane_inputs(p, i, k));
            }
            bank.step(dt);
            assert_eq!(
                bank.uses_shared_constants(),
                reading,
                "{chosen:?}, tick {k}"
            );
            for (i, p) in params.iter().enumerate() {
                let want = scalar[i].step(&lane_inputs(p, i, k), dt);
                assert_eq!(
                    bits(&bank.outputs(i)),
                    bits(&want),
                    "{chosen:?}, tick {k} lane {i}"
                );
            }
        }
    }
}

#[test]
fn only_the_proportional_valve_cylinder_piston_model_is_eligible() {
    let p = gt_fuel();
    assert_eq!(eligible(&p), Ok(()));
    let mut f = p.clone();
    f.valve_kind = ValveKind::FlapperNozzle;
    assert_eq!(eligible(&f), Err(BankIneligible::ValveKind));
    let rudder =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/rudder-servo-skydrol-ld4.toml");
    let r = HilConfig::load(&rudder, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        eligible(&r.first().params),
        Err(BankIneligible::NotSimplified)
    );
    let mixed = [p, r.first().params.clone()];
    assert_eq!(
        SimplifiedBank::new(&mixed).err(),
        Some((1, BankIneligible::NotSimplified))
    );
}
