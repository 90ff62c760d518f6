//! A bank of simplified actuators stepped together (issue 13, point 4): the simplified model
//! ([`super::simplified`]) of N actuators of the same structure (proportional valve stage,
//! algebraic hydraulics, rigid piston) in a structure-of-arrays layout, each quantity one
//! array over the actuators, so that one tick is a few loops the compiler vectorises across
//! actuators (f64 lanes).
//!
//! **Same bits as N scalar models.** Every lane computes exactly the operations of
//! [`super::SimplifiedModel::step`] on its own parameters, inputs and faults, in the same
//! order: plain IEEE 754 arithmetic and square roots, correctly rounded in a vector lane as in
//! a scalar register (Rust never contracts `a * b + c` into a fused multiply-add). What the
//! scalar model decides by a branch (the valve branch, the dead band and the saturation, the
//! pressure floor, the stops) a lane decides by a select of the values both sides computed,
//! which picks the very value the branch would have computed. The one iterative path, the
//! leakage-corrected pressure solve (a fixed number of Newton steps with an early exit), runs
//! per lane with the scalar code, only for the lanes whose leakage is configured and present.
//! `tests/simplified_bank.rs` checks the bits against scalar models lane by lane.
//!
//! A tick, for lanes `0..N`:
//! 1. valve lag, flow number, effective load, valve branch and leak-free pressures
//!    (vectorised);
//! 2. leakage-corrected pressures of the leaking lanes (scalar);
//! 3. pressure floor, valve and leakage flows, velocity, stops, ports (vectorised).
//!
//! Everything is sized at construction: [`SimplifiedBank::step`] allocates nothing.

use super::hydraulics::algebraic::{AlgebraicHydraulics, Branch, PressureSolver};
use super::mechanics::rigid_piston::ambient_force_n;
use super::orifice::flow_sqrt;
use super::valve::proportional::{LagDiscretisation, ValveParams};
use super::{
    sign0, FrictionCompensation, InitialState, Params, Plant, PlantFaults, PlantInputs,
    PlantOutputs, SimplifiedModel, ValveKind,
};

/// The constants of one lane that do not change per tick.
#[derive(Debug, Clone, Default)]
struct LaneConstants {
    // valve lag, row major, and its input vector (at the bank's step)
    phi00: Vec<f64>,
    phi01: Vec<f64>,
    phi10: Vec<f64>,
    phi11: Vec<f64>,
    gamma0: Vec<f64>,
    gamma1: Vec<f64>,
    null_bias_ma: Vec<f64>,
    deadband_ma: Vec<f64>,
    i_max_ma: Vec<f64>,
    fn_per_ma: Vec<f64>,
    // piston
    ambient_force_n: Vec<f64>,
    viscous_n_s_per_m: Vec<f64>,
    coulomb_n: Vec<f64>,
    /// 1 for [`FrictionCompensation::PreviousVelocity`], 0 for the paper's form.
    previous_velocity: Vec<bool>,
    stroke_m: Vec<f64>,
    // hydraulics
    r2: Vec<f64>,
    inv00: Vec<f64>,
    inv01: Vec<f64>,
    inv10: Vec<f64>,
    inv11: Vec<f64>,
    area_head_m2: Vec<f64>,
    area_rod_m2: Vec<f64>,
    p_tr_pa: Vec<f64>,
    ambient_pa: Vec<f64>,
    floor_pa: Vec<f64>,
    leak_internal_m3_s_pa: Vec<f64>,
    leak_external_m3_s_pa: Vec<f64>,
    leakage: Vec<bool>,
}

/// The faults of one lane, as the tick uses them.
#[derive(Debug, Clone, Default)]
struct LaneFaults {
    supply_drop_pa: Vec<f64>,
    extra_null_bias_ma: Vec<f64>,
    valve_gain_factor: Vec<f64>,
    friction_factor: Vec<f64>,
    /// `c_il`: configured plus faulted internal leakage.
    c_il: Vec<f64>,
    /// `c_el`: configured plus faulted external leakage.
    c_el: Vec<f64>,
    /// Leakage configured and present (`c_il` or `c_el` not zero).
    leaky: Vec<bool>,
}

/// The inputs of one lane for the next tick.
#[derive(Debug, Clone, Default)]
struct LaneInputs {
    current_ma: Vec<f64>,
    load_n: Vec<f64>,
    supply_pa: Vec<f64>,
    return_pa: Vec<f64>,
}

/// The state of one lane.
#[derive(Debug, Clone, Default)]
struct LaneState {
    /// Lagged current `Il`, mA.
    il_ma: Vec<f64>,
    /// `dIl/dt`, mA/s.
    dil_ma_s: Vec<f64>,
    position_m: Vec<f64>,
    velocity_m_s: Vec<f64>,
    /// The valve branch solved on: true extending.
    extend: Vec<bool>,
}

/// What stage 1 hands to stages 2 and 3, and the outputs of the tick.
#[derive(Debug, Clone, Default)]
struct LaneTick {
    supply_pa: Vec<f64>,
    return_pa: Vec<f64>,
    load_n: Vec<f64>,
    current_cmd_ma: Vec<f64>,
    flow_number: Vec<f64>,
    load_eff_n: Vec<f64>,
    p_head_pa: Vec<f64>,
    p_rod_pa: Vec<f64>,
    q_head_m3_s: Vec<f64>,
    q_rod_m3_s: Vec<f64>,
    q_leak_internal_m3_s: Vec<f64>,
    opening: Vec<f64>,
    at_retract_stop: Vec<bool>,
    at_extend_stop: Vec<bool>,
    at_pressure_floor: Vec<bool>,
}

/// Why a parameter set cannot be a lane of a [`SimplifiedBank`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BankIneligible {
    /// The plant is not the simplified model of a valve, cylinder and piston (lines, the
    /// rudder servo, the flapper-nozzle thesis model, the on/off pair).
    #[error("the plant is not the simplified valve-cylinder-piston model")]
    NotSimplified,
    /// The valve stage is not proportional (`[valve] kind`).
    #[error("the valve stage is not proportional")]
    ValveKind,
}

/// N simplified actuators stepped together, each with its own parameters, inputs, faults and
/// state. Built for a fixed number of lanes; nothing grows after construction.
#[derive(Debug, Clone)]
pub struct SimplifiedBank {
    n: usize,
    step_s: f64,
    valves: Vec<ValveParams>,
    /// Each lane's hydraulics, for the scalar leakage-corrected solve.
    hydraulics: Vec<AlgebraicHydraulics>,
    /// Each lane's parameters (for resets).
    params: Vec<Params>,
    k: LaneConstants,
    f: LaneFaults,
    u: LaneInputs,
    s: LaneState,
    t: LaneTick,
    /// Lanes that may need the leakage-corrected solve (`leaky`), in order.
    leaky_lanes: Vec<usize>,
}

/// Whether a parameter set can be a lane of a [`SimplifiedBank`].
pub fn eligible(p: &Params) -> Result<(), BankIneligible> {
    if p.lines.is_some()
        || p.ehsv.is_some_and(|s| s.thesis.is_some())
        || p.rudder.is_some()
        || p.onoff.is_some()
    {
        return Err(BankIneligible::NotSimplified);
    }
    if p.valve_kind != ValveKind::Proportional {
        return Err(BankIneligible::ValveKind);
    }
    Ok(())
}

impl SimplifiedBank {
    /// A bank of one lane per parameter set, each at rest at mid-stroke with no faults (as
    /// [`SimplifiedModel::new`]), discretised for steps of the first set's tick. Every set must
    /// be [`eligible`]: the first that is not is returned with its index.
    pub fn new(params: &[Params]) -> Result<Self, (usize, BankIneligible)> {
        for (i, p) in params.iter().enumerate() {
            eligible(p).map_err(|e| (i, e))?;
        }
        let n = params.len();
        let step_s = params.first().map_or(1e-3, |p| p.tick_s);
        let mut b = SimplifiedBank {
            n,
            step_s,
            valves: params.iter().map(ValveParams::of).collect(),
            hydraulics: params.iter().map(AlgebraicHydraulics::new).collect(),
            params: params.to_vec(),
            k: LaneConstants::default(),
            f: LaneFaults::default(),
            u: LaneInputs::default(),
            s: LaneState::default(),
            t: LaneTick::default(),
            leaky_lanes: Vec::with_capacity(n),
        };
        b.fill_constants();
        b.discretise(step_s);
        b.f = LaneFaults {
            supply_drop_pa: vec![0.0; n],
            extra_null_bias_ma: vec![0.0; n],
            valve_gain_factor: vec![0.0; n],
            friction_factor: vec![0.0; n],
            c_il: vec![0.0; n],
            c_el: vec![0.0; n],
            leaky: vec![false; n],
        };
        let zeros = vec![0.0; n];
        b.u = LaneInputs {
            current_ma: zeros.clone(),
            load_n: zeros.clone(),
            supply_pa: zeros.clone(),
            return_pa: zeros.clone(),
        };
        b.s = LaneState {
            il_ma: zeros.clone(),
            dil_ma_s: zeros.clone(),
            position_m: zeros.clone(),
            velocity_m_s: zeros.clone(),
            extend: vec![true; n],
        };
        b.t = LaneTick {
            supply_pa: zeros.clone(),
            return_pa: zeros.clone(),
            load_n: zeros.clone(),
            current_cmd_ma: zeros.clone(),
            flow_number: zeros.clone(),
            load_eff_n: zeros.clone(),
            p_head_pa: zeros.clone(),
            p_rod_pa: zeros.clone(),
            q_head_m3_s: zeros.clone(),
            q_rod_m3_s: zeros.clone(),
            q_leak_internal_m3_s: zeros.clone(),
            opening: zeros,
            at_retract_stop: vec![false; n],
            at_extend_stop: vec![false; n],
            at_pressure_floor: vec![false; n],
        };
        for (i, p) in params.iter().enumerate() {
            b.set_faults(i, &PlantFaults::default());
            b.reset(
                i,
                &InitialState::at(0.5 * p.stroke_m),
                &PlantInputs::at_rest(p),
            );
        }
        Ok(b)
    }

    /// The per-lane constants of the parameter sets.
    fn fill_constants(&mut self) {
        let ps = &self.params;
        let col = |f: &dyn Fn(&Params) -> f64| -> Vec<f64> { ps.iter().map(f).collect() };
        let solvers: Vec<PressureSolver> = ps
            .iter()
            .map(|p| PressureSolver::new(p.area_head_m2, p.area_rod_m2))
            .collect();
        let scol =
            |f: &dyn Fn(&PressureSolver) -> f64| -> Vec<f64> { solvers.iter().map(f).collect() };
        self.k = LaneConstants {
            null_bias_ma: col(&|p| p.valve_null_bias_ma),
            deadband_ma: col(&|p| p.valve_deadband_ma),
            i_max_ma: col(&|p| p.valve_i_max_ma),
            fn_per_ma: col(&|p| p.valve_fn_per_ma),
            ambient_force_n: col(&ambient_force_n),
            viscous_n_s_per_m: col(&|p| p.viscous_n_s_per_m),
            coulomb_n: col(&|p| p.coulomb_n),
            previous_velocity: ps
                .iter()
                .map(|p| p.friction_compensation == FrictionCompensation::PreviousVelocity)
                .collect(),
            stroke_m: col(&|p| p.stroke_m),
            r2: scol(&|s| s.r2),
            inv00: scol(&|s| s.inverse[0][0]),
            inv01: scol(&|s| s.inverse[0][1]),
            inv10: scol(&|s| s.inverse[1][0]),
            inv11: scol(&|s| s.inverse[1][1]),
            area_head_m2: col(&|p| p.area_head_m2),
            area_rod_m2: col(&|p| p.area_rod_m2),
            p_tr_pa: col(&|p| p.valve_p_tr_pa),
            ambient_pa: col(&|p| p.ambient_pa),
            floor_pa: col(&|p| p.pressure_floor_pa),
            leak_internal_m3_s_pa: col(&|p| p.leak_internal_m3_s_pa),
            leak_external_m3_s_pa: col(&|p| p.leak_external_m3_s_pa),
            leakage: ps.iter().map(|p| p.simplified_leakage).collect(),
            ..LaneConstants::default()
        };
    }

    /// Discretises every lane's valve lag for steps of `h_s` (as the scalar valve stage).
    fn discretise(&mut self, h_s: f64) {
        let d: Vec<LagDiscretisation> = self
            .valves
            .iter()
            .map(|v| LagDiscretisation::new(v.wn_rad_s, v.zeta, h_s))
            .collect();
        let k = &mut self.k;
        k.phi00 = d.iter().map(|d| d.phi[0][0]).collect();
        k.phi01 = d.iter().map(|d| d.phi[0][1]).collect();
        k.phi10 = d.iter().map(|d| d.phi[1][0]).collect();
        k.phi11 = d.iter().map(|d| d.phi[1][1]).collect();
        k.gamma0 = d.iter().map(|d| d.gamma[0]).collect();
        k.gamma1 = d.iter().map(|d| d.gamma[1]).collect();
        self.step_s = h_s;
    }

    /// The parameter set of lane `i`.
    pub fn params(&self, i: usize) -> &Params {
        &self.params[i]
    }

    /// Lanes in the bank.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the bank has no lane.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Puts lane `i` at rest in `init`, as [`SimplifiedModel`]'s reset does (its faults are
    /// kept).
    pub fn reset(&mut self, i: usize, init: &InitialState, inputs: &PlantInputs) {
        let mut m = SimplifiedModel::new(&self.params[i]);
        m.reset(init, inputs);
        let o = m.outputs();
        self.set_inputs(i, inputs);
        let (s, t) = (&mut self.s, &mut self.t);
        s.il_ma[i] = 0.0;
        s.dil_ma_s[i] = 0.0;
        s.position_m[i] = o.position_m;
        s.velocity_m_s[i] = 0.0;
        s.extend[i] = true;
        t.supply_pa[i] = o.supply_pa;
        t.return_pa[i] = o.return_pa;
        t.load_n[i] = o.load_n;
        t.current_cmd_ma[i] = o.current_cmd_ma;
        t.flow_number[i] = o.flow_number;
        t.p_head_pa[i] = o.p_head_pa;
        t.p_rod_pa[i] = o.p_rod_pa;
        t.q_head_m3_s[i] = o.q_head_m3_s;
        t.q_rod_m3_s[i] = o.q_rod_m3_s;
        t.q_leak_internal_m3_s[i] = o.q_leak_internal_m3_s;
        t.opening[i] = o.valve_opening_1;
        t.at_retract_stop[i] = o.at_retract_stop;
        t.at_extend_stop[i] = o.at_extend_stop;
        t.at_pressure_floor[i] = o.at_pressure_floor;
    }

    /// Sets lane `i`'s inputs for the next step.
    #[inline]
    pub fn set_inputs(&mut self, i: usize, inputs: &PlantInputs) {
        self.u.current_ma[i] = inputs.current_ma;
        self.u.load_n[i] = inputs.load_n;
        self.u.supply_pa[i] = inputs.supply_pa;
        self.u.return_pa[i] = inputs.return_pa;
    }

    /// Sets lane `i`'s plant faults from the next step on (allocates nothing).
    #[inline]
    pub fn set_faults(&mut self, i: usize, faults: &PlantFaults) {
        let f = &mut self.f;
        f.supply_drop_pa[i] = faults.supply_drop_pa;
        f.extra_null_bias_ma[i] = faults.extra_null_bias_ma;
        f.valve_gain_factor[i] = faults.valve_gain_factor;
        f.friction_factor[i] = faults.friction_factor;
        f.c_il[i] = self.k.leak_internal_m3_s_pa[i] + faults.extra_leak_internal_m3_s_pa;
        f.c_el[i] = self.k.leak_external_m3_s_pa[i] + faults.extra_leak_external_m3_s_pa;
        let leaky = self.k.leakage[i] && (f.c_il[i] != 0.0 || f.c_el[i] != 0.0);
        if leaky != f.leaky[i] {
            f.leaky[i] = leaky;
            // in lane order, within the capacity reserved at construction
            match self.leaky_lanes.binary_search(&i) {
                Ok(at) => {
                    self.leaky_lanes.remove(at);
                }
                Err(at) => self.leaky_lanes.insert(at, i),
            }
        }
    }

    /// Lane `i`'s outputs of the last step (or of its reset).
    #[inline]
    pub fn outputs(&self, i: usize) -> PlantOutputs {
        let (s, t) = (&self.s, &self.t);
        PlantOutputs {
            position_m: s.position_m[i],
            velocity_m_s: s.velocity_m_s[i],
            p_head_pa: t.p_head_pa[i],
            p_rod_pa: t.p_rod_pa[i],
            supply_pa: t.supply_pa[i],
            return_pa: t.return_pa[i],
            load_n: t.load_n[i],
            q_head_m3_s: t.q_head_m3_s[i],
            q_rod_m3_s: t.q_rod_m3_s[i],
            q_leak_internal_m3_s: t.q_leak_internal_m3_s[i],
            current_cmd_ma: t.current_cmd_ma[i],
            lagged_current_ma: s.il_ma[i],
            flow_number: t.flow_number[i],
            at_retract_stop: t.at_retract_stop[i],
            at_extend_stop: t.at_extend_stop[i],
            at_pressure_floor: t.at_pressure_floor[i],
            valve_opening_1: t.opening[i],
            valve_opening_2: 0.0,
            rod_position_m: s.position_m[i],
        }
    }

    /// Advances every lane by `dt_s` with its inputs held (re-discretising the valve lags
    /// first if `dt_s` is not the step they have, which allocates: keep one step).
    pub fn step(&mut self, dt_s: f64) {
        if dt_s.to_bits() != self.step_s.to_bits() {
            self.discretise(dt_s);
        }
        self.valves_and_pressures();
        self.leakage();
        self.flows_and_motion(dt_s);
    }
}

/// Dead band then saturation of a lagged current, as [`ValveParams::effective_current_ma`]
/// (whose `clamp` is the two comparisons below: the saturation is positive, validated).
#[inline(always)]
fn effective_current_ma(lagged_ma: f64, deadband_ma: f64, i_max_ma: f64) -> f64 {
    let db = if lagged_ma > deadband_ma {
        lagged_ma - deadband_ma
    } else if lagged_ma < -deadband_ma {
        lagged_ma + deadband_ma
    } else {
        0.0
    };
    let low = if db < -i_max_ma { -i_max_ma } else { db };
    if low > i_max_ma {
        i_max_ma
    } else {
        low
    }
}

impl SimplifiedBank {
    /// Stage 1, every lane: the valve lag over the step, the flow number, the effective load
    /// (with the previous tick's friction), the valve branch and the leak-free pressures.
    fn valves_and_pressures(&mut self) {
        let (k, f, u, s, t) = (&self.k, &self.f, &self.u, &mut self.s, &mut self.t);
        valve_kernel(
            &k.phi00,
            &k.phi01,
            &k.phi10,
            &k.phi11,
            &k.gamma0,
            &k.gamma1,
            &k.null_bias_ma,
            &k.deadband_ma,
            &k.i_max_ma,
            &k.fn_per_ma,
            &f.extra_null_bias_ma,
            &f.valve_gain_factor,
            &u.current_ma,
            &mut s.il_ma,
            &mut s.dil_ma_s,
            &mut t.current_cmd_ma,
            &mut t.flow_number,
            &mut t.opening,
        );
        pressure_kernel(
            &k.ambient_force_n,
            &k.viscous_n_s_per_m,
            &k.coulomb_n,
            &k.previous_velocity,
            &k.r2,
            &k.inv00,
            &k.inv01,
            &k.inv10,
            &k.inv11,
            &f.supply_drop_pa,
            &f.friction_factor,
            &u.load_n,
            &u.supply_pa,
            &u.return_pa,
            &t.flow_number,
            &s.velocity_m_s,
            &mut s.extend,
            &mut t.supply_pa,
            &mut t.return_pa,
            &mut t.load_n,
            &mut t.load_eff_n,
            &mut t.p_head_pa,
            &mut t.p_rod_pa,
        );
    }

    /// Stage 2, the leaking lanes with the valve open: the leakage-corrected pressures (the
    /// scalar model's Newton steps).
    fn leakage(&mut self) {
        let (f, s, t) = (&self.f, &self.s, &mut self.t);
        for &i in &self.leaky_lanes {
            let fnum = t.flow_number[i];
            if fnum == 0.0 {
                continue;
            }
            let branch = if s.extend[i] {
                Branch::Extend
            } else {
                Branch::Retract
            };
            (t.p_head_pa[i], t.p_rod_pa[i]) = self.hydraulics[i].solve_with_leakage(
                branch,
                fnum,
                t.supply_pa[i],
                t.return_pa[i],
                t.load_eff_n[i],
                f.c_il[i],
                f.c_el[i],
                t.p_head_pa[i],
            );
        }
    }

    /// Stage 3, every lane: the pressure floor, the valve and leakage flows, the velocity they
    /// allow, the piston's motion and stops, and the ports.
    fn flows_and_motion(&mut self, dt_s: f64) {
        let (k, f, s, t) = (&self.k, &self.f, &mut self.s, &mut self.t);
        motion_kernel(
            dt_s,
            &k.area_head_m2,
            &k.area_rod_m2,
            &k.p_tr_pa,
            &k.ambient_pa,
            &k.floor_pa,
            &k.stroke_m,
            &f.c_il,
            &f.c_el,
            &f.leaky,
            &s.extend,
            &t.supply_pa,
            &t.return_pa,
            &t.flow_number,
            &t.load_eff_n,
            &mut s.position_m,
            &mut s.velocity_m_s,
            &mut t.p_head_pa,
            &mut t.p_rod_pa,
            &mut t.q_head_m3_s,
            &mut t.q_rod_m3_s,
            &mut t.q_leak_internal_m3_s,
            &mut t.at_retract_stop,
            &mut t.at_extend_stop,
            &mut t.at_pressure_floor,
        );
    }
}

// The kernels take every column as its own slice argument: Rust marks each `&mut` and `&`
// argument `noalias`, so the compiler knows no column overlaps another and vectorises the
// loop across lanes without runtime overlap checks (slices taken from the bank's fields
// inside one function carry no such knowledge: with this many columns the checks exceed the
// vectoriser's limit and the loop stays scalar). `inline(never)` keeps the arguments real.

/// Stage 1a: the valve lag, the command, the flow number and the opening of every lane.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn valve_kernel(
    phi00: &[f64],
    phi01: &[f64],
    phi10: &[f64],
    phi11: &[f64],
    g0: &[f64],
    g1: &[f64],
    nb: &[f64],
    db: &[f64],
    imax: &[f64],
    fpm: &[f64],
    enb: &[f64],
    gain: &[f64],
    cur: &[f64],
    il: &mut [f64],
    dil: &mut [f64],
    t_ic: &mut [f64],
    t_fn: &mut [f64],
    t_open: &mut [f64],
) {
    let n = il.len();
    let (phi00, phi01, phi10, phi11) = (&phi00[..n], &phi01[..n], &phi10[..n], &phi11[..n]);
    let (g0, g1, nb, db, imax, fpm) = (
        &g0[..n],
        &g1[..n],
        &nb[..n],
        &db[..n],
        &imax[..n],
        &fpm[..n],
    );
    let (enb, gain, cur) = (&enb[..n], &gain[..n], &cur[..n]);
    let (dil, t_ic, t_fn, t_open) = (
        &mut dil[..n],
        &mut t_ic[..n],
        &mut t_fn[..n],
        &mut t_open[..n],
    );
    for i in 0..n {
        let ic = cur[i] + nb[i] + enb[i];
        let (x0, x1) = (il[i], dil[i]);
        let x0n = phi00[i] * x0 + phi01[i] * x1 + g0[i] * ic;
        let x1n = phi10[i] * x0 + phi11[i] * x1 + g1[i] * ic;
        let eff = effective_current_ma(x0n, db[i], imax[i]);
        il[i] = x0n;
        dil[i] = x1n;
        t_ic[i] = ic;
        t_fn[i] = fpm[i] * gain[i] * eff;
        t_open[i] = eff / imax[i];
    }
}

/// Stage 1b: the pressures, the effective load and the valve branch of every lane.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn pressure_kernel(
    ambf: &[f64],
    visc: &[f64],
    coul: &[f64],
    prev: &[bool],
    r2: &[f64],
    i00: &[f64],
    i01: &[f64],
    i10: &[f64],
    i11: &[f64],
    drop: &[f64],
    ff: &[f64],
    load: &[f64],
    sup: &[f64],
    ret: &[f64],
    fnum: &[f64],
    vel: &[f64],
    ext: &mut [bool],
    t_ps: &mut [f64],
    t_pl: &mut [f64],
    t_load: &mut [f64],
    t_le: &mut [f64],
    t_ph: &mut [f64],
    t_pr: &mut [f64],
) {
    let n = ext.len();
    let (ambf, visc, coul, prev) = (&ambf[..n], &visc[..n], &coul[..n], &prev[..n]);
    let (r2, i00, i01, i10, i11) = (&r2[..n], &i00[..n], &i01[..n], &i10[..n], &i11[..n]);
    let (drop, ff, load, sup, ret) = (&drop[..n], &ff[..n], &load[..n], &sup[..n], &ret[..n]);
    let (fnum, vel) = (&fnum[..n], &vel[..n]);
    let (t_ps, t_pl, t_load) = (&mut t_ps[..n], &mut t_pl[..n], &mut t_load[..n]);
    let (t_le, t_ph, t_pr) = (&mut t_le[..n], &mut t_ph[..n], &mut t_pr[..n]);
    for i in 0..n {
        // every column read first, both sides of each choice computed, then selected: no
        // load or branch inside a condition, so the loop vectorises
        let (pl, v, fnum, was_extending, r2) = (ret[i], vel[i], fnum[i], ext[i], r2[i]);
        let ps = (sup[i] - drop[i]).max(pl);
        let friction = ff[i] * (visc[i] * v + coul[i] * sign0(v));
        let fric = if prev[i] { friction } else { 0.0 };
        let le = load[i] + ambf[i] + fric;
        // the branch of the flow number's sign; a closed valve keeps the last one
        let e = if fnum > 0.0 {
            true
        } else if fnum < 0.0 {
            false
        } else {
            was_extending
        };
        let (k_extend, k_retract) = (ps + r2 * pl, r2 * ps + pl);
        let kk = if e { k_extend } else { k_retract };
        ext[i] = e;
        t_ps[i] = ps;
        t_pl[i] = pl;
        t_load[i] = load[i];
        t_le[i] = le;
        t_ph[i] = i00[i] * kk + i01[i] * le;
        t_pr[i] = i10[i] * kk + i11[i] * le;
    }
}

/// Stage 3: the floor, flows, velocity, motion, stops and ports of every lane.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn motion_kernel(
    dt_s: f64,
    ah: &[f64],
    ar: &[f64],
    ptr: &[f64],
    amb: &[f64],
    floor: &[f64],
    stroke: &[f64],
    c_il: &[f64],
    c_el: &[f64],
    leaky: &[bool],
    ext: &[bool],
    t_ps: &[f64],
    t_pl: &[f64],
    t_fn: &[f64],
    t_le: &[f64],
    pos: &mut [f64],
    vel: &mut [f64],
    t_ph: &mut [f64],
    t_pr: &mut [f64],
    t_qh: &mut [f64],
    t_qr: &mut [f64],
    t_qil: &mut [f64],
    t_ret: &mut [bool],
    t_ext: &mut [bool],
    t_floor: &mut [bool],
) {
    let n = pos.len();
    let (ah, ar, ptr, amb, floor, stroke) = (
        &ah[..n],
        &ar[..n],
        &ptr[..n],
        &amb[..n],
        &floor[..n],
        &stroke[..n],
    );
    let (c_il, c_el, leaky, ext) = (&c_il[..n], &c_el[..n], &leaky[..n], &ext[..n]);
    let (t_ps, t_pl, t_fn, t_le) = (&t_ps[..n], &t_pl[..n], &t_fn[..n], &t_le[..n]);
    let (vel, t_ph, t_pr) = (&mut vel[..n], &mut t_ph[..n], &mut t_pr[..n]);
    let (t_qh, t_qr, t_qil) = (&mut t_qh[..n], &mut t_qr[..n], &mut t_qil[..n]);
    let (t_ret, t_ext, t_floor) = (&mut t_ret[..n], &mut t_ext[..n], &mut t_floor[..n]);
    for i in 0..n {
        // every column read first, both sides of each choice computed, then selected: no
        // load or branch inside a condition, so the loop vectorises
        let (ps, pl, fnum, le) = (t_ps[i], t_pl[i], t_fn[i], t_le[i]);
        let (a_h, a_r, fl, p_tr, p_amb) = (ah[i], ar[i], floor[i], ptr[i], amb[i]);
        let (ph0, pr0, e, lk, c_i, c_e) = (t_ph[i], t_pr[i], ext[i], leaky[i], c_il[i], c_el[i]);
        let (x0, xmax) = (pos[i], stroke[i]);
        // the pressure floor (PressureSolver::apply_floor)
        let head_floor = ph0 < fl;
        let rod_floor = !head_floor & (pr0 < fl);
        // the other chamber carries the load: one division, of the side that is floored
        let (num, den) = if head_floor {
            (a_h * fl - le, a_r)
        } else {
            (a_r * fl + le, a_h)
        };
        let carried = (num / den).max(fl);
        let ph = if head_floor {
            fl
        } else if rod_floor {
            carried
        } else {
            ph0
        };
        let pr = if head_floor {
            carried
        } else if rod_floor {
            fl
        } else {
            pr0
        };
        // valve and leakage flows, the velocity they allow
        let closed = fnum == 0.0;
        let dp_head = if e { ps - ph } else { ph - pl };
        let dp_rod = if e { pr - pl } else { ps - pr };
        let q_vh = fnum * flow_sqrt(dp_head, p_tr);
        let q_vr = fnum * flow_sqrt(dp_rod, p_tr);
        let q_vh = if closed { 0.0 } else { q_vh };
        let q_vr = if closed { 0.0 } else { q_vr };
        let (il, elh, elr) = (c_i * (ph - pr), c_e * (ph - p_amb), c_e * (pr - p_amb));
        let q_il = if lk { il } else { 0.0 };
        let q_elh = if lk { elh } else { 0.0 };
        let q_elr = if lk { elr } else { 0.0 };
        // rod continuity with the head at the floor, else head continuity: one division
        let (num, den) = if head_floor {
            (q_vr - q_il + q_elr, a_r)
        } else {
            (q_vh - q_il - q_elh, a_h)
        };
        let va = num / den;
        let va = if closed { 0.0 } else { va };
        // the piston (RigidPiston::advance) and the ports (AlgebraicHydraulics::ports)
        let x = x0 + va * dt_s;
        let at_ext = x >= xmax;
        let at_ret = !at_ext & (x <= 0.0);
        let x = if at_ext {
            xmax
        } else if at_ret {
            0.0
        } else {
            x
        };
        let stopped = (at_ext & (va > 0.0)) | (at_ret & (va < 0.0));
        let q_rod_flow = a_r * va + q_il - q_elr;
        let q_rod = if rod_floor { q_vr } else { q_rod_flow };
        let (ph_stop, pr_stop) = if e { (ps, pl) } else { (pl, ps) };
        pos[i] = x;
        vel[i] = if stopped { 0.0 } else { va };
        t_ph[i] = if stopped { ph_stop } else { ph };
        t_pr[i] = if stopped { pr_stop } else { pr };
        t_qh[i] = if stopped { 0.0 } else { q_vh };
        t_qr[i] = if stopped { 0.0 } else { q_rod };
        t_qil[i] = q_il;
        t_ret[i] = at_ret;
        t_ext[i] = at_ext;
        t_floor[i] = !stopped & (head_floor | rod_floor);
    }
}
