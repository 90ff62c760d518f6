//! A bank of simplified actuators stepped together (issue 13, point 4): the simplified model
//! ([`super::simplified`]) of N actuators of the same structure (proportional valve stage,
//! algebraic hydraulics, rigid piston) in a structure-of-arrays layout, each quantity one
//! array over the actuators, so that one tick is one loop the compiler vectorises across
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
//! only for the lanes whose leakage is present and whose valve is open, vectorised across
//! them, its early exit a per-lane done mask (`newton_body`).
//! `tests/simplified_bank.rs` checks the bits against scalar models lane by lane,
//! `tests/simplified_bank_avx.rs` both builds of the kernels, and
//! `tests/simplified_bank_faults.rs` the leaky lanes and faults differing only in bits.
//!
//! A tick is one pass over the lanes, then a fix-up of the few it left:
//! 1. every lane (vectorised, AVX where the CPU has it, else SSE2): valve lag, flow number,
//!    effective load, valve branch and leak-free pressures; then, for a lane with both
//!    chambers above the floor and no leakage (the common case), its flows, velocity, stops
//!    and ports, without the rod land's flow and the floor's division that only a floored
//!    chamber uses (two square roots and two divisions of the four and four);
//! 2. the lanes left (a floored chamber, or leakage present): the leakage-corrected
//!    pressures of the open ones, together; then one lane at a time the floor, flows,
//!    velocity, stops, ports.
//!
//! Lanes with the same parameters share their constants: where the runs of consecutive
//! lanes whose constants are the same bits are long enough
//! ([`SHARED_CONSTANTS_MIN_MEAN_RUN`]), the pass runs once per run and reads each constant
//! once instead of a column of it.
//!
//! A lane's faults ([`SimplifiedBank::set_faults`]) go into one record per lane (one index
//! checked, 48 bytes written together); the step folds the lanes set since the last step into
//! the columns the pass reads, in one loop over them (AVX or baseline, as the pass).
//!
//! Everything is sized at construction: [`SimplifiedBank::step`] allocates nothing.

use std::ops::Range;

use super::hydraulics::algebraic::{
    coulomb_terms, pressures_with_friction, velocity_without_leakage, LeakSolve, LoadTerms,
    PressureSolver, LEAK_NEWTON_ITERATIONS,
};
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

impl LaneConstants {
    /// Whether lanes `i` and `j` have the same bits in every constant (the destructuring
    /// names every field, so a new column cannot be left out of the comparison).
    fn same_lanes(&self, i: usize, j: usize) -> bool {
        let LaneConstants {
            phi00,
            phi01,
            phi10,
            phi11,
            gamma0,
            gamma1,
            null_bias_ma,
            deadband_ma,
            i_max_ma,
            fn_per_ma,
            ambient_force_n,
            viscous_n_s_per_m,
            coulomb_n,
            previous_velocity,
            stroke_m,
            r2,
            inv00,
            inv01,
            inv10,
            inv11,
            area_head_m2,
            area_rod_m2,
            p_tr_pa,
            ambient_pa,
            floor_pa,
            leak_internal_m3_s_pa,
            leak_external_m3_s_pa,
            leakage,
        } = self;
        let numbers = [
            phi00,
            phi01,
            phi10,
            phi11,
            gamma0,
            gamma1,
            null_bias_ma,
            deadband_ma,
            i_max_ma,
            fn_per_ma,
            ambient_force_n,
            viscous_n_s_per_m,
            coulomb_n,
            stroke_m,
            r2,
            inv00,
            inv01,
            inv10,
            inv11,
            area_head_m2,
            area_rod_m2,
            p_tr_pa,
            ambient_pa,
            floor_pa,
            leak_internal_m3_s_pa,
            leak_external_m3_s_pa,
        ];
        numbers.iter().all(|c| c[i].to_bits() == c[j].to_bits())
            && [previous_velocity, leakage].iter().all(|c| c[i] == c[j])
    }

    /// The maximal runs of consecutive lanes whose constants are the same bits.
    fn runs(&self, n: usize) -> Vec<Range<usize>> {
        let mut runs: Vec<Range<usize>> = Vec::new();
        for i in 0..n {
            match runs.last_mut() {
                Some(r) if self.same_lanes(r.start, i) => r.end = i + 1,
                _ => runs.push(i..i + 1),
            }
        }
        runs
    }
}

/// The shortest mean run of lanes with the same constants for which a new bank's pass reads
/// each run's constants once (`Splat`) rather than every lane's from its column. A choice,
/// not a measured break-even: a run pays one call of the pass and its scalar tail, which
/// short runs do not earn back.
pub const SHARED_CONSTANTS_MIN_MEAN_RUN: usize = 8;

/// One lane's faults as [`SimplifiedBank::set_faults`] took them: the six the bank reads,
/// in one record, so that setting a lane's faults checks one index and writes 48 bytes together
/// (seven columns and four constants cost eleven bounds checks and the reload of every
/// column's pointer after each store). The step folds them into [`LaneFaults`].
#[derive(Debug, Clone, Copy, Default)]
struct SetFaults {
    supply_drop_pa: f64,
    extra_null_bias_ma: f64,
    valve_gain_factor: f64,
    friction_factor: f64,
    extra_leak_internal_m3_s_pa: f64,
    extra_leak_external_m3_s_pa: f64,
}

/// The faults of one lane, as the tick uses them (formed from [`SetFaults`] at the step).
#[derive(Debug, Clone, Default)]
struct LaneFaults {
    supply_drop_pa: Vec<f64>,
    extra_null_bias_ma: Vec<f64>,
    /// `fn_per_ma * valve_gain_factor`: the scalar model's first product of the flow number,
    /// formed when the step takes the faults (the same bits: `a * b * c` is `(a * b) * c`).
    flow_gain: Vec<f64>,
    friction_factor: Vec<f64>,
    /// Leakage configured and present (`c_il` or `c_el` not zero: the configured plus the
    /// faulted leakage, which the fix-up forms again for the leaky lanes alone).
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
    p_head_pa: Vec<f64>,
    p_rod_pa: Vec<f64>,
    q_head_m3_s: Vec<f64>,
    q_rod_m3_s: Vec<f64>,
    q_leak_internal_m3_s: Vec<f64>,
    opening: Vec<f64>,
    at_retract_stop: Vec<bool>,
    at_extend_stop: Vec<bool>,
    at_pressure_floor: Vec<bool>,
    /// The lane left to the scalar fix-up this tick (a floored chamber or the leakage solve).
    fix_up: Vec<bool>,
}

/// The leakage-corrected pressure solves of one tick's fix-up: the first `len` entries of
/// each column are the lanes that need one (leakage present, valve open), packed so that the
/// Newton steps run vectorised across them ([`newton_body`]). Sized for every lane.
#[derive(Debug, Clone, Default)]
struct LeakSolves {
    len: usize,
    lane: Vec<usize>,
    /// The stage 1b values of each lane (its [`LanePressures`] but the pressures).
    extend: Vec<bool>,
    ps: Vec<f64>,
    pl: Vec<f64>,
    le: Vec<f64>,
    fnum: Vec<f64>,
    c_il: Vec<f64>,
    c_el: Vec<f64>,
    ah: Vec<f64>,
    ar: Vec<f64>,
    /// `ah / ar`.
    a: Vec<f64>,
    ptr: Vec<f64>,
    amb: Vec<f64>,
    /// In: the leak-free head pressure; out: the solved one.
    ph: Vec<f64>,
    /// Out: the rod pressure of the solved head pressure.
    pr: Vec<f64>,
    /// Lanes whose Newton steps stopped (a zero or non-finite slope).
    done: Vec<bool>,
}

impl LeakSolves {
    fn with_lanes(n: usize) -> Self {
        let z = vec![0.0; n];
        LeakSolves {
            len: 0,
            lane: vec![0; n],
            extend: vec![false; n],
            ps: z.clone(),
            pl: z.clone(),
            le: z.clone(),
            fnum: z.clone(),
            c_il: z.clone(),
            c_el: z.clone(),
            ah: z.clone(),
            ar: z.clone(),
            a: z.clone(),
            ptr: z.clone(),
            amb: z.clone(),
            ph: z.clone(),
            pr: z.clone(),
            done: vec![false; n],
        }
    }

    /// Appends lane `i`'s solve (allocates nothing: there is room for every lane).
    fn push(&mut self, i: usize, p: &LanePressures, m: &MotionInputs, fnum: f64) {
        let j = self.len;
        self.lane[j] = i;
        (self.extend[j], self.ps[j], self.pl[j], self.le[j]) = (p.extend, p.ps, p.pl, p.le);
        (self.fnum[j], self.c_il[j], self.c_el[j]) = (fnum, m.c_il, m.c_el);
        (self.ah[j], self.ar[j], self.a[j]) = (m.ah, m.ar, m.ah / m.ar);
        (self.ptr[j], self.amb[j], self.ph[j]) = (m.ptr, m.amb, p.ph);
        self.len += 1;
    }

    /// Every packed lane's Newton steps, in the AVX build where `avx`.
    fn solve(&mut self, avx: bool) {
        let n = self.len;
        macro_rules! run {
            ($kernel:expr) => {
                $kernel(
                    &self.extend[..n],
                    &self.ps[..n],
                    &self.pl[..n],
                    &self.le[..n],
                    &self.fnum[..n],
                    &self.c_il[..n],
                    &self.c_el[..n],
                    &self.ah[..n],
                    &self.ar[..n],
                    &self.a[..n],
                    &self.ptr[..n],
                    &self.amb[..n],
                    &mut self.ph[..n],
                    &mut self.pr[..n],
                    &mut self.done[..n],
                )
            };
        }
        #[cfg(target_arch = "x86_64")]
        if avx {
            // SAFETY: the bank's `avx` is set only where `is_x86_feature_detected!("avx")`
            // said this CPU has AVX (`avx_detected`), the one requirement of `newton_avx`.
            unsafe { run!(newton_avx) };
            return;
        }
        let _ = avx; // read above only on x86-64
        run!(newton_baseline);
    }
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
    /// Each lane's parameters (for resets).
    params: Vec<Params>,
    k: LaneConstants,
    f: LaneFaults,
    /// Each lane's faults as last set.
    set: Vec<SetFaults>,
    /// The lanes whose faults were set since the last step took them (`start >= end`: none).
    faults_set: Range<usize>,
    u: LaneInputs,
    s: LaneState,
    t: LaneTick,
    /// The fix-up's leakage-corrected solves, lanes packed.
    leak: LeakSolves,
    /// Whether the kernel runs in its AVX build (256-bit lanes, no FMA).
    avx: bool,
    /// The maximal runs of consecutive lanes with the same constants (at the bank's step).
    runs: Vec<Range<usize>>,
    /// Whether the pass reads each run's constants once, not each lane's column.
    shared: bool,
    /// The choice of [`SimplifiedBank::set_shared_constants`], kept through a change of step
    /// (`None`: the bank's own, from the runs).
    shared_chosen: Option<bool>,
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
            params: params.to_vec(),
            k: LaneConstants::default(),
            f: LaneFaults::default(),
            set: vec![SetFaults::default(); n],
            faults_set: n..0,
            u: LaneInputs::default(),
            s: LaneState::default(),
            t: LaneTick::default(),
            leak: LeakSolves::with_lanes(n),
            avx: avx_detected(),
            runs: Vec::new(),
            shared: false,
            shared_chosen: None,
        };
        b.fill_constants();
        b.discretise(step_s);
        b.f = LaneFaults {
            supply_drop_pa: vec![0.0; n],
            extra_null_bias_ma: vec![0.0; n],
            flow_gain: vec![0.0; n],
            friction_factor: vec![0.0; n],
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
            p_head_pa: zeros.clone(),
            p_rod_pa: zeros.clone(),
            q_head_m3_s: zeros.clone(),
            q_rod_m3_s: zeros.clone(),
            q_leak_internal_m3_s: zeros.clone(),
            opening: zeros,
            at_retract_stop: vec![false; n],
            at_extend_stop: vec![false; n],
            at_pressure_floor: vec![false; n],
            fix_up: vec![false; n],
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
        self.runs = self.k.runs(self.n);
        let long_runs = self.runs.len() * SHARED_CONSTANTS_MIN_MEAN_RUN <= self.n;
        self.shared = self.shared_chosen.unwrap_or(long_runs);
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

    /// Sets lane `i`'s plant faults from the next step on, kept until the next call
    /// (allocates nothing).
    #[inline]
    pub fn set_faults(&mut self, i: usize, faults: &PlantFaults) {
        self.set[i] = SetFaults {
            supply_drop_pa: faults.supply_drop_pa,
            extra_null_bias_ma: faults.extra_null_bias_ma,
            valve_gain_factor: faults.valve_gain_factor,
            friction_factor: faults.friction_factor,
            extra_leak_internal_m3_s_pa: faults.extra_leak_internal_m3_s_pa,
            extra_leak_external_m3_s_pa: faults.extra_leak_external_m3_s_pa,
        };
        let r = &mut self.faults_set;
        (r.start, r.end) = (r.start.min(i), r.end.max(i + 1));
    }

    /// Folds the faults set since the last step into the columns the tick reads, for the
    /// lanes from the first to the last set (allocates nothing).
    fn take_faults(&mut self) {
        let r = std::mem::replace(&mut self.faults_set, self.n..0);
        if r.start >= r.end {
            return;
        }
        let (k, f) = (&self.k, &mut self.f);
        macro_rules! run {
            ($kernel:expr) => {
                $kernel(
                    &self.set[r.clone()],
                    &k.fn_per_ma[r.clone()],
                    &k.leak_internal_m3_s_pa[r.clone()],
                    &k.leak_external_m3_s_pa[r.clone()],
                    &k.leakage[r.clone()],
                    &mut f.supply_drop_pa[r.clone()],
                    &mut f.extra_null_bias_ma[r.clone()],
                    &mut f.flow_gain[r.clone()],
                    &mut f.friction_factor[r.clone()],
                    &mut f.leaky[r.clone()],
                )
            };
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is set only where `is_x86_feature_detected!("avx")` said this CPU
            // has AVX (`avx_detected`), the one requirement of `fold_faults_avx`.
            unsafe { run!(fold_faults_avx) };
            return;
        }
        run!(fold_faults_baseline);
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
        self.take_faults();
        if self.lanes_kernel(dt_s) {
            self.fix_up(dt_s);
        }
    }

    /// How many runs of consecutive lanes with the same constants the bank holds (1 for a
    /// bank of one parameter set, the number of lanes when every lane differs).
    pub fn constant_runs(&self) -> usize {
        self.runs.len()
    }

    /// Whether the pass reads each run's constants once rather than each lane's from its
    /// column: a new bank does where the mean run is at least
    /// [`SHARED_CONSTANTS_MIN_MEAN_RUN`] lanes (unless [`SimplifiedBank::set_shared_constants`]
    /// chose).
    pub fn uses_shared_constants(&self) -> bool {
        self.shared
    }

    /// Chooses how the pass reads the constants, from now on and through any change of step:
    /// once per run of lanes that share them (`true`) or per lane from its column. Both give
    /// the same bits; this is for the tests and benchmarks that compare them.
    pub fn set_shared_constants(&mut self, on: bool) {
        self.shared_chosen = Some(on);
        self.shared = on;
    }

    /// Whether the tick runs the kernel's AVX build.
    pub fn uses_avx(&self) -> bool {
        self.avx
    }

    /// Chooses the kernel's AVX build (`true`, taken only where the CPU has AVX) or its
    /// baseline build (SSE2 on x86-64); returns whether AVX is now used. Both give the same
    /// bits; this is for tests and benchmarks that compare them. A new bank uses AVX where
    /// the CPU has it.
    pub fn set_avx(&mut self, on: bool) -> bool {
        self.avx = on && avx_detected();
        self.avx
    }
}

/// Whether this CPU runs the AVX build of the kernel.
fn avx_detected() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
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

/// The pressure side of one lane's stage 1: the supply and return, the effective load (with
/// the previous tick's friction), the valve branch and the leak-free pressures.
#[derive(Debug, Clone, Copy)]
struct LanePressures {
    extend: bool,
    ps: f64,
    pl: f64,
    le: f64,
    ph: f64,
    pr: f64,
}

/// The constants and faults [`lane_pressures`] reads, one lane's values.
#[derive(Debug, Clone, Copy)]
struct PressureInputs {
    sup: f64,
    drop: f64,
    ret: f64,
    load: f64,
    ambf: f64,
    ff: f64,
    visc: f64,
    coul: f64,
    prev: bool,
    r2: f64,
    inv: [f64; 4],
}

/// Stage 1b of one lane (the scalar model's order): every value read first, both sides of
/// each choice computed, then selected, so the loop around it vectorises.
#[inline(always)]
fn lane_pressures(q: &PressureInputs, v: f64, fnum: f64, was_extending: bool) -> LanePressures {
    let pl = q.ret;
    let ps = (q.sup - q.drop).max(pl);
    let friction = q.ff * (q.visc * v + q.coul * sign0(v));
    let fric = if q.prev { friction } else { 0.0 };
    let le = q.load + q.ambf + fric;
    let terms = LoadTerms {
        static_n: q.load + q.ambf,
        viscous_n_s_per_m: if q.prev { q.ff * q.visc } else { 0.0 },
        coulomb_n: if q.prev { q.ff * q.coul } else { 0.0 },
        velocity_m_s: if q.prev { v } else { 0.0 },
        effective_n: le,
    };
    // the branch of the flow number's sign; a closed valve keeps the last one
    let e = if fnum > 0.0 {
        true
    } else if fnum < 0.0 {
        false
    } else {
        was_extending
    };
    let (k_extend, k_retract) = (ps + q.r2 * pl, q.r2 * ps + pl);
    let kk = if e { k_extend } else { k_retract };
    let inv = [[q.inv[0], q.inv[1]], [q.inv[2], q.inv[3]]];
    let (ph, pr) = pressures_with_friction(&inv, kk, &terms, coulomb_terms(&inv, &terms));
    LanePressures {
        extend: e,
        ps,
        pl,
        le,
        ph,
        pr,
    }
}

/// The constants and faults the motion stage of one lane reads.
#[derive(Debug, Clone, Copy)]
struct MotionInputs {
    ah: f64,
    ar: f64,
    ptr: f64,
    amb: f64,
    floor: f64,
    stroke: f64,
    c_il: f64,
    c_el: f64,
    leaky: bool,
}

/// What the motion stage gives for one lane.
#[derive(Debug, Clone, Copy)]
struct LaneMotion {
    x: f64,
    v: f64,
    ph: f64,
    pr: f64,
    qh: f64,
    qr: f64,
    qil: f64,
    at_ret: bool,
    at_ext: bool,
    floored: bool,
}

/// Stage 3 of one lane, every case: the pressure floor, the valve and leakage flows, the
/// velocity they allow, the piston's motion and stops, and the ports.
#[inline(always)]
fn lane_motion(m: &MotionInputs, p: &LanePressures, fnum: f64, x0: f64, dt_s: f64) -> LaneMotion {
    let (a_h, a_r, fl, le) = (m.ah, m.ar, m.floor, p.le);
    // the pressure floor (PressureSolver::apply_floor)
    let head_floor = p.ph < fl;
    let rod_floor = !head_floor & (p.pr < fl);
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
        p.ph
    };
    let pr = if head_floor {
        carried
    } else if rod_floor {
        fl
    } else {
        p.pr
    };
    // valve and leakage flows, the velocity they allow
    let closed = fnum == 0.0;
    let (q_vh, q_vr, fs_head) = valve_flows(p.extend, p.ps, p.pl, ph, pr, fnum, m.ptr);
    let (q_il, q_elh, q_elr) = leak_flows(m, ph, pr);
    // rod continuity with the head at the floor, else head continuity: one division, or
    // without leakage AlgebraicHydraulics::solve's product
    let (num, den) = if head_floor {
        (q_vr - q_il + q_elr, a_r)
    } else {
        (q_vh - q_il - q_elh, a_h)
    };
    let va = if head_floor || m.leaky {
        num / den
    } else {
        velocity_without_leakage(fs_head, fnum, a_h)
    };
    let va = if closed { 0.0 } else { va };
    let q_rod_flow = a_r * va + q_il - q_elr;
    let q_rod = if rod_floor { q_vr } else { q_rod_flow };
    let (mut out, stopped) = piston(m.stroke, p, x0, va, dt_s, ph, pr, q_vh, q_rod);
    out.qil = q_il;
    out.floored = !stopped & (head_floor | rod_floor);
    out
}

/// The valve flows of both lands (zero with the valve closed), and the head land's
/// `flow_sqrt` (for the velocity without leakage).
#[inline(always)]
fn valve_flows(
    e: bool,
    ps: f64,
    pl: f64,
    ph: f64,
    pr: f64,
    fnum: f64,
    p_tr: f64,
) -> (f64, f64, f64) {
    let closed = fnum == 0.0;
    let dp_head = if e { ps - ph } else { ph - pl };
    let dp_rod = if e { pr - pl } else { ps - pr };
    let fs_head = flow_sqrt(dp_head, p_tr);
    let q_vh = fnum * fs_head;
    let q_vr = fnum * flow_sqrt(dp_rod, p_tr);
    let q_vh = if closed { 0.0 } else { q_vh };
    let q_vr = if closed { 0.0 } else { q_vr };
    (q_vh, q_vr, fs_head)
}

/// The internal and the two external leakage flows (zero without leakage).
#[inline(always)]
fn leak_flows(m: &MotionInputs, ph: f64, pr: f64) -> (f64, f64, f64) {
    let lk = m.leaky;
    let (il, elh, elr) = (
        m.c_il * (ph - pr),
        m.c_el * (ph - m.amb),
        m.c_el * (pr - m.amb),
    );
    let q_il = if lk { il } else { 0.0 };
    let q_elh = if lk { elh } else { 0.0 };
    let q_elr = if lk { elr } else { 0.0 };
    (q_il, q_elh, q_elr)
}

/// The piston (RigidPiston::advance) and the ports (AlgebraicHydraulics::ports) for a
/// velocity `va`, and whether a stop holds the piston; `qil` and `floored` are left for the
/// caller.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn piston(
    stroke: f64,
    p: &LanePressures,
    x0: f64,
    va: f64,
    dt_s: f64,
    ph: f64,
    pr: f64,
    q_vh: f64,
    q_rod: f64,
) -> (LaneMotion, bool) {
    let x = x0 + va * dt_s;
    let at_ext = x >= stroke;
    let at_ret = !at_ext & (x <= 0.0);
    let x = if at_ext {
        stroke
    } else if at_ret {
        0.0
    } else {
        x
    };
    let stopped = (at_ext & (va > 0.0)) | (at_ret & (va < 0.0));
    let (ph_stop, pr_stop) = if p.extend { (p.ps, p.pl) } else { (p.pl, p.ps) };
    let out = LaneMotion {
        x,
        v: if stopped { 0.0 } else { va },
        ph: if stopped { ph_stop } else { ph },
        pr: if stopped { pr_stop } else { pr },
        qh: if stopped { 0.0 } else { q_vh },
        qr: if stopped { 0.0 } else { q_rod },
        qil: 0.0,
        at_ret,
        at_ext,
        floored: false,
    };
    (out, stopped)
}

/// Stage 3 of one lane whose chambers are both above the floor and which has no leakage:
/// [`lane_motion`] with its floor and leakage cases removed, which leaves out the rod land's
/// flow (used only with a floored chamber: its two square roots and division), the floor's
/// division and the leakage flows (zero without leakage: `x - 0.0` is `x` for every `x`, and
/// the rod's `+ 0.0` is kept, as it turns -0.0 into 0.0). The same bits as [`lane_motion`]
/// for such a lane.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lane_motion_unfloored(
    ah: f64,
    ar: f64,
    ptr: f64,
    stroke: f64,
    p: &LanePressures,
    fnum: f64,
    x0: f64,
    dt_s: f64,
) -> LaneMotion {
    let closed = fnum == 0.0;
    let dp_head = if p.extend { p.ps - p.ph } else { p.ph - p.pl };
    let fs_head = flow_sqrt(dp_head, ptr);
    let q_vh = fnum * fs_head;
    let q_vh = if closed { 0.0 } else { q_vh };
    let va = velocity_without_leakage(fs_head, fnum, ah);
    let va = if closed { 0.0 } else { va };
    let q_rod = ar * va + 0.0;
    let (out, _) = piston(stroke, p, x0, va, dt_s, p.ph, p.pr, q_vh, q_rod);
    out
}

impl SimplifiedBank {
    /// Every lane in one pass: stage 1 (valve lag, flow number, effective load, valve branch,
    /// leak-free pressures) and, for the lanes with both chambers above the floor and no
    /// leakage solve, stage 3. The other lanes keep their position and velocity and are
    /// flagged in `fix_up`; returns whether there is any.
    fn lanes_kernel(&mut self, dt_s: f64) -> bool {
        let (k, f, u, s, t) = (&self.k, &self.f, &self.u, &mut self.s, &mut self.t);
        // One call of `$kernel` on the lanes `$r`, the constants read by `$c!` (`column!`:
        // each lane's own, `shared!`: lane `$r.start`'s for every lane of `$r`).
        macro_rules! run {
            ($kernel:expr, $r:expr, $c:ident) => {{
                let r = $r;
                $kernel(
                    dt_s,
                    $c!(k.phi00, r),
                    $c!(k.phi01, r),
                    $c!(k.phi10, r),
                    $c!(k.phi11, r),
                    $c!(k.gamma0, r),
                    $c!(k.gamma1, r),
                    $c!(k.null_bias_ma, r),
                    $c!(k.deadband_ma, r),
                    $c!(k.i_max_ma, r),
                    &f.extra_null_bias_ma[r.clone()],
                    &f.flow_gain[r.clone()],
                    &u.current_ma[r.clone()],
                    &mut s.il_ma[r.clone()],
                    &mut s.dil_ma_s[r.clone()],
                    &mut t.current_cmd_ma[r.clone()],
                    &mut t.flow_number[r.clone()],
                    &mut t.opening[r.clone()],
                    $c!(k.ambient_force_n, r),
                    $c!(k.viscous_n_s_per_m, r),
                    $c!(k.coulomb_n, r),
                    $c!(k.previous_velocity, r),
                    $c!(k.r2, r),
                    $c!(k.inv00, r),
                    $c!(k.inv01, r),
                    $c!(k.inv10, r),
                    $c!(k.inv11, r),
                    &f.supply_drop_pa[r.clone()],
                    &f.friction_factor[r.clone()],
                    &u.load_n[r.clone()],
                    &u.supply_pa[r.clone()],
                    &u.return_pa[r.clone()],
                    &mut s.velocity_m_s[r.clone()],
                    &mut s.extend[r.clone()],
                    &mut t.supply_pa[r.clone()],
                    &mut t.return_pa[r.clone()],
                    &mut t.load_n[r.clone()],
                    &mut t.p_head_pa[r.clone()],
                    &mut t.p_rod_pa[r.clone()],
                    $c!(k.area_head_m2, r),
                    $c!(k.area_rod_m2, r),
                    $c!(k.p_tr_pa, r),
                    $c!(k.floor_pa, r),
                    $c!(k.stroke_m, r),
                    &f.leaky[r.clone()],
                    &mut s.position_m[r.clone()],
                    &mut t.q_head_m3_s[r.clone()],
                    &mut t.q_rod_m3_s[r.clone()],
                    &mut t.q_leak_internal_m3_s[r.clone()],
                    &mut t.at_retract_stop[r.clone()],
                    &mut t.at_extend_stop[r.clone()],
                    &mut t.at_pressure_floor[r.clone()],
                    &mut t.fix_up[r.clone()],
                )
            }};
        }
        macro_rules! column {
            ($col:expr, $r:expr) => {
                &$col[$r.clone()]
            };
        }
        macro_rules! shared {
            ($col:expr, $r:expr) => {
                Splat($col[$r.start])
            };
        }
        // Every lane with its own constants, or each run of lanes that share theirs.
        macro_rules! pass {
            ($kernel:expr) => {
                if self.shared {
                    let mut fixed = 0;
                    for r in &self.runs {
                        fixed += run!($kernel, r.clone(), shared);
                    }
                    fixed
                } else {
                    run!($kernel, 0..self.n, column)
                }
            };
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is set only where `is_x86_feature_detected!("avx")` said this CPU
            // has AVX (`avx_detected`), the one requirement of `lanes_avx`.
            return unsafe { pass!(lanes_avx) } != 0;
        }
        pass!(lanes_baseline) != 0
    }

    /// The lanes [`Self::lanes_kernel`] flagged, with the scalar model's cases: stage 1b
    /// again from the values it kept (the same bits: the valve branch it stored is what it
    /// chooses again); where the leakage is present and the valve open, the
    /// leakage-corrected pressures (the scalar model's Newton steps, run for those lanes
    /// together, vectorised: [`newton_body`]); then stage 3 with the pressure floor, one lane
    /// at a time.
    fn fix_up(&mut self, dt_s: f64) {
        self.leak.len = 0;
        for i in 0..self.n {
            if !self.t.fix_up[i] {
                continue;
            }
            let (p, m) = self.fix_up_inputs(i);
            let fnum = self.t.flow_number[i];
            if m.leaky && fnum != 0.0 {
                self.leak.push(i, &p, &m, fnum);
            } else {
                let o = lane_motion(&m, &p, fnum, self.s.position_m[i], dt_s);
                self.store_motion(i, &o);
            }
        }
        if self.leak.len == 0 {
            return;
        }
        self.leak.solve(self.avx);
        for j in 0..self.leak.len {
            let i = self.leak.lane[j];
            let (mut p, m) = self.fix_up_inputs(i);
            (p.ph, p.pr) = (self.leak.ph[j], self.leak.pr[j]);
            let fnum = self.t.flow_number[i];
            let o = lane_motion(&m, &p, fnum, self.s.position_m[i], dt_s);
            self.store_motion(i, &o);
        }
    }

    /// Lane `i`'s stage 1b again, from the values the pass kept, and its motion inputs.
    #[inline(always)]
    fn fix_up_inputs(&self, i: usize) -> (LanePressures, MotionInputs) {
        let (k, f, u, x) = (&self.k, &self.f, &self.u, &self.set[i]);
        let q = PressureInputs {
            sup: u.supply_pa[i],
            drop: f.supply_drop_pa[i],
            ret: u.return_pa[i],
            load: u.load_n[i],
            ambf: k.ambient_force_n[i],
            ff: f.friction_factor[i],
            visc: k.viscous_n_s_per_m[i],
            coul: k.coulomb_n[i],
            prev: k.previous_velocity[i],
            r2: k.r2[i],
            inv: [k.inv00[i], k.inv01[i], k.inv10[i], k.inv11[i]],
        };
        let m = MotionInputs {
            ah: k.area_head_m2[i],
            ar: k.area_rod_m2[i],
            ptr: k.p_tr_pa[i],
            amb: k.ambient_pa[i],
            floor: k.floor_pa[i],
            stroke: k.stroke_m[i],
            c_il: k.leak_internal_m3_s_pa[i] + x.extra_leak_internal_m3_s_pa,
            c_el: k.leak_external_m3_s_pa[i] + x.extra_leak_external_m3_s_pa,
            leaky: f.leaky[i],
        };
        let fnum = self.t.flow_number[i];
        let p = lane_pressures(&q, self.s.velocity_m_s[i], fnum, self.s.extend[i]);
        (p, m)
    }

    /// Stores one lane's stage 3.
    #[inline(always)]
    fn store_motion(&mut self, i: usize, o: &LaneMotion) {
        let (s, t) = (&mut self.s, &mut self.t);
        s.position_m[i] = o.x;
        s.velocity_m_s[i] = o.v;
        t.p_head_pa[i] = o.ph;
        t.p_rod_pa[i] = o.pr;
        t.q_head_m3_s[i] = o.qh;
        t.q_rod_m3_s[i] = o.qr;
        t.q_leak_internal_m3_s[i] = o.qil;
        t.at_retract_stop[i] = o.at_ret;
        t.at_extend_stop[i] = o.at_ext;
        t.at_pressure_floor[i] = o.floored;
    }
}

// The kernel takes every column as its own slice argument: Rust marks each `&mut` and `&`
// argument `noalias`, so the compiler knows no column overlaps another and vectorises the
// loop across lanes without runtime overlap checks (slices taken from the bank's fields
// inside one function carry no such knowledge: with this many columns the checks exceed the
// vectoriser's limit and the loop stays scalar; a struct of slices passed by value carries
// none either). The argument list and the body are written once, in the invocations below;
// the macro makes of them the body (inlined) and its two builds: for the baseline target
// (SSE2 on x86-64: two f64 per register) and with AVX enabled (four), chosen at run time. AVX
// only, never FMA: a fused multiply-add rounds once where the scalar model rounds twice. Both
// builds do the same IEEE 754 operations lane by lane, so they give the same bits
// (tests/simplified_bank_avx.rs runs both).
macro_rules! kernel_builds {
    (
        $(#[doc = $doc:literal])*
        fn $body:ident, $baseline:ident, $avx:ident $(<$($g:ident: $gb:path),*>)?
        ($($a:ident: $t:ty),* $(,)?) -> $r:ty
        $block:block
    ) => {
        $(#[doc = $doc])*
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $body $(<$($g: $gb),*>)? ($($a: $t),*) -> $r $block

        #[doc = concat!("[`", stringify!($body), "`] for the baseline target.")]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        fn $baseline $(<$($g: $gb),*>)? ($($a: $t),*) -> $r {
            $body($($a),*)
        }

        #[doc = concat!("[`", stringify!($body), "`] with AVX enabled (no FMA).")]
        ///
        /// # Safety
        /// The CPU must have AVX.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx")]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx $(<$($g: $gb),*>)? ($($a: $t),*) -> $r {
            $body($($a),*)
        }
    };
}

/// Cuts every slice named to the first `n` elements (`mut` for the written ones), so that the
/// loop that follows has no bounds check.
macro_rules! cut {
    ($n:expr; $($r:ident),*; mut $($w:ident),*) => {
        $(let $r = &$r[..$n];)*
        $(let $w = &mut $w[..$n];)*
    };
}

kernel_builds! {
    /// Lanes' faults as set, folded with their constants into the columns the tick reads, as
    /// the scalar model forms them (`fn_per_ma * valve_gain_factor`: the first product of its
    /// flow number, the same bits as `a * b * c` is `(a * b) * c`; a lane is leaky where its
    /// leakage is configured and the configured plus the faulted leakage is not zero).
    fn fold_faults_body, fold_faults_baseline, fold_faults_avx(
        set: &[SetFaults],
        fn_per_ma: &[f64],
        leak_internal: &[f64],
        leak_external: &[f64],
        leakage: &[bool],
        drop: &mut [f64],
        enb: &mut [f64],
        fgain: &mut [f64],
        ff: &mut [f64],
        leaky: &mut [bool],
    ) -> () {
        let n = set.len();
        cut!(n; fn_per_ma, leak_internal, leak_external, leakage;
            mut drop, enb, fgain, ff, leaky);
        for i in 0..n {
            let x = set[i];
            drop[i] = x.supply_drop_pa;
            enb[i] = x.extra_null_bias_ma;
            fgain[i] = fn_per_ma[i] * x.valve_gain_factor;
            ff[i] = x.friction_factor;
            let il = leak_internal[i] + x.extra_leak_internal_m3_s_pa;
            let el = leak_external[i] + x.extra_leak_external_m3_s_pa;
            leaky[i] = leakage[i] & ((il != 0.0) | (el != 0.0));
        }
    }
}

/// Cuts every [`Column`] named to its first `n` lanes.
macro_rules! first {
    ($n:expr; $($c:ident),*) => {
        $(let $c = $c.first($n);)*
    };
}

/// A per-lane constant as the pass reads it: a column of each lane's own value (`&[T]`), or
/// one value that every lane of a run of lanes shares ([`Splat`]). The pass is built for
/// both, so that a bank of lanes with the same parameters reads no constant column: each of
/// the 23 constants is read once per run (a loop invariant, in a register or reloaded from
/// the stack) in place of a column streamed through the cache.
trait Column<T: Copy>: Copy {
    /// The first `n` lanes (a slice is cut, so the loop has no bounds check).
    fn first(self, n: usize) -> Self;
    /// Lane `i`'s value.
    fn at(self, i: usize) -> T;
}

impl<T: Copy> Column<T> for &[T] {
    #[inline(always)]
    fn first(self, n: usize) -> Self {
        &self[..n]
    }
    #[inline(always)]
    fn at(self, i: usize) -> T {
        self[i]
    }
}

/// One value for every lane.
#[derive(Debug, Clone, Copy)]
struct Splat<T>(T);

impl<T: Copy> Column<T> for Splat<T> {
    #[inline(always)]
    fn first(self, _n: usize) -> Self {
        self
    }
    #[inline(always)]
    fn at(self, _i: usize) -> T {
        self.0
    }
}

/// Stage 1a of one lane: the valve lag's new state, the command, the effective current and
/// the flow number, in the scalar valve stage's order.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn valve_stage(
    phi: [f64; 4],
    gamma: [f64; 2],
    x: [f64; 2],
    cur: f64,
    nb: f64,
    enb: f64,
    db: f64,
    imax: f64,
    fgain: f64,
) -> ([f64; 2], f64, f64, f64) {
    let ic = cur + nb + enb;
    let x0n = phi[0] * x[0] + phi[1] * x[1] + gamma[0] * ic;
    let x1n = phi[2] * x[0] + phi[3] * x[1] + gamma[1] * ic;
    let eff = effective_current_ma(x0n, db, imax);
    ([x0n, x1n], ic, eff, fgain * eff)
}

kernel_builds! {
    /// The one pass over every lane (see [`SimplifiedBank::lanes_kernel`]); returns how many
    /// lanes it left to the fix-up.
    fn lanes_body, lanes_baseline, lanes_avx<K: Column<f64>, B: Column<bool>>(
        dt_s: f64,
        phi00: K,
        phi01: K,
        phi10: K,
        phi11: K,
        g0: K,
        g1: K,
        nb: K,
        db: K,
        imax: K,
        enb: &[f64],
        fgain: &[f64],
        cur: &[f64],
        il: &mut [f64],
        dil: &mut [f64],
        t_ic: &mut [f64],
        t_fn: &mut [f64],
        t_open: &mut [f64],
        ambf: K,
        visc: K,
        coul: K,
        prev: B,
        r2: K,
        i00: K,
        i01: K,
        i10: K,
        i11: K,
        drop: &[f64],
        ff: &[f64],
        load: &[f64],
        sup: &[f64],
        ret: &[f64],
        vel: &mut [f64],
        ext: &mut [bool],
        t_ps: &mut [f64],
        t_pl: &mut [f64],
        t_load: &mut [f64],
        t_ph: &mut [f64],
        t_pr: &mut [f64],
        ah: K,
        ar: K,
        ptr: K,
        floor: K,
        stroke: K,
        leaky: &[bool],
        pos: &mut [f64],
        t_qh: &mut [f64],
        t_qr: &mut [f64],
        t_qil: &mut [f64],
        t_ret: &mut [bool],
        t_ext: &mut [bool],
        t_floor: &mut [bool],
        fix: &mut [bool],
    ) -> usize {
        let n = pos.len();
        first!(n; phi00, phi01, phi10, phi11, g0, g1, nb, db, imax, ambf, visc, coul, prev, r2,
            i00, i01, i10, i11, ah, ar, ptr, floor, stroke);
        cut!(n; enb, fgain, cur, drop, ff, load, sup, ret, leaky;
            mut il, dil, t_ic, t_fn, t_open, vel, ext, t_ps, t_pl, t_load, t_ph, t_pr, t_qh,
            t_qr, t_qil, t_ret, t_ext, t_floor);
        let mut fixed = 0;
        for i in 0..n {
            let phi = [phi00.at(i), phi01.at(i), phi10.at(i), phi11.at(i)];
            let (x, ic, eff, fnum) = valve_stage(
                phi, [g0.at(i), g1.at(i)], [il[i], dil[i]], cur[i], nb.at(i), enb[i], db.at(i), imax.at(i),
                fgain[i],
            );
            let q = PressureInputs {
                sup: sup[i],
                drop: drop[i],
                ret: ret[i],
                load: load[i],
                ambf: ambf.at(i),
                ff: ff[i],
                visc: visc.at(i),
                coul: coul.at(i),
                prev: prev.at(i),
                r2: r2.at(i),
                inv: [i00.at(i), i01.at(i), i10.at(i), i11.at(i)],
            };
            let (pos0, vel0) = (pos[i], vel[i]);
            let p = lane_pressures(&q, vel0, fnum, ext[i]);
            // stage 3 for a lane above the floor without leakage, else the fix-up's
            let later = leaky[i] | (p.ph < floor.at(i)) | (p.pr < floor.at(i));
            let o = lane_motion_unfloored(ah.at(i), ar.at(i), ptr.at(i), stroke.at(i), &p, fnum, pos0, dt_s);
            (il[i], dil[i]) = (x[0], x[1]);
            (t_ic[i], t_fn[i], t_open[i]) = (ic, fnum, eff / imax.at(i));
            (ext[i], t_ps[i], t_pl[i], t_load[i]) = (p.extend, p.ps, p.pl, q.load);
            pos[i] = if later { pos0 } else { o.x };
            vel[i] = if later { vel0 } else { o.v };
            (t_ph[i], t_pr[i], t_qh[i], t_qr[i], t_qil[i]) = (o.ph, o.pr, o.qh, o.qr, o.qil);
            (t_ret[i], t_ext[i], t_floor[i], fix[i]) = (o.at_ret, o.at_ext, false, later);
            fixed += usize::from(later);
        }
        fixed
    }
}

kernel_builds! {
    /// The leakage-corrected pressure solves of the packed lanes ([`LeakSolves`]): per lane
    /// the Newton steps of the scalar `AlgebraicHydraulics::solve_with_leakage` on the one
    /// residual both use (`LeakSolve::residual`, whose valve branch is chosen by selects),
    /// with its early exit (a zero or non-finite slope) kept as a per-lane done mask: a lane
    /// that stopped keeps its head pressure through the remaining steps. Each step is one loop
    /// over the lanes, so the steps vectorise across lanes; a lane's value is the scalar
    /// solve's, bit for bit.
    fn newton_body, newton_baseline, newton_avx(
        extend: &[bool],
        ps: &[f64],
        pl: &[f64],
        le: &[f64],
        fnum: &[f64],
        c_il: &[f64],
        c_el: &[f64],
        ah: &[f64],
        ar: &[f64],
        a: &[f64],
        ptr: &[f64],
        amb: &[f64],
        ph: &mut [f64],
        pr: &mut [f64],
        done: &mut [bool],
    ) -> () {
        let n = ph.len();
        cut!(n; extend, ps, pl, le, fnum, c_il, c_el, ah, ar, a, ptr, amb; mut pr, done);
        done.fill(false);
        for _ in 0..LEAK_NEWTON_ITERATIONS {
            for i in 0..n {
                let lane = LeakSolve {
                    extend: extend[i],
                    fnum: fnum[i],
                    ps: ps[i],
                    pl: pl[i],
                    load: le[i],
                    ah: ah[i],
                    ar: ar[i],
                    a: a[i],
                    p_tr: ptr[i],
                    ambient: amb[i],
                    c_il: c_il[i],
                    c_el: c_el[i],
                };
                let x = ph[i];
                let (g, dg) = lane.residual(x);
                let stop = done[i] | (dg == 0.0) | !dg.is_finite();
                let next = x - g / dg;
                ph[i] = if stop { x } else { next };
                done[i] = stop;
            }
        }
        for i in 0..n {
            pr[i] = (ah[i] * ph[i] - le[i]) / ar[i];
        }
    }
}
