//! The rudder servo's reference form: the eight ODEs of spec 2.3-2.4 stepped whole by RK4 (or
//! forward Euler) at `simulation.reference_dt_s`, the inputs held over the tick.
//!
//! State `[x0, v0, xb, vb, xm, vm, P1, P2]` (positions from neutral). Pressure floor: a
//! chamber below `pressure_floor_pa` acts with the floor and does not fall further, inside the
//! right-hand side and by a clamp after every substep. Deterministic and allocation-free: a
//! fixed number of substeps per tick, the same operations in the same order.

use super::super::hydraulics::laminar_turbulent::{chamber_flows, BorutzkyOrifice};
use super::super::mechanics::linkage::{Linkage, MassState, ThreeMass};
use super::super::{Integrator, Params, PlantFaults, PlantInputs, PlantOutputs};
use super::{step_pressures, RudderParams};
use crate::model::{InitialState, Plant};

/// Length of the state vector.
pub const N: usize = 8;
/// The state vector.
pub type State = [f64; N];
/// Piston position x0.
pub const X0: usize = 0;
/// Piston velocity v0.
pub const V0: usize = 1;
/// Body position xb.
pub const XB: usize = 2;
/// Body velocity vb.
pub const VB: usize = 3;
/// Surface position xm.
pub const XM: usize = 4;
/// Surface velocity vm.
pub const VM: usize = 5;
/// Chamber 1 pressure P1 (extends).
pub const P1: usize = 6;
/// Chamber 2 pressure P2.
pub const P2: usize = 7;

/// The right-hand side's constants (parameters with a step's inputs and faults folded in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rhs {
    /// The linkage.
    pub linkage: Linkage,
    /// The masses.
    pub mech: ThreeMass,
    /// The orifice law.
    pub orifice: BorutzkyOrifice,
    /// Land leakage, m^3/(s Pa).
    pub g_leak: f64,
    /// Cross-piston leakage, m^3/(s Pa).
    pub c_il: f64,
    /// External leakage per chamber, m^3/(s Pa).
    pub c_el: f64,
    /// Dead volume per chamber, m^3.
    pub v_dead_m3: f64,
    /// Half stroke, m (the chamber volumes' zero).
    pub half_stroke_m: f64,
    /// Bulk modulus, Pa.
    pub beta_pa: f64,
    /// Ambient, Pa.
    pub p_amb: f64,
    /// Pressure floor, Pa.
    pub floor: f64,
    /// Supply of the step, Pa.
    pub ps: f64,
    /// Return of the step, Pa.
    pub pr: f64,
    /// Command (lever xi or spool), m.
    pub u_m: f64,
    /// External surface load, N.
    pub f_ext_n: f64,
    /// Valve gain factor.
    pub gain: f64,
    /// Friction factor.
    pub ff: f64,
}

/// What the outputs need beyond the state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Aux {
    /// Spool, m.
    pub xv_m: f64,
    /// Valve flow into chamber 1, m^3/s.
    pub q1: f64,
    /// Valve flow into chamber 2, m^3/s.
    pub q2: f64,
    /// Cross-piston leakage 1 to 2, m^3/s.
    pub q_il: f64,
}

impl Rhs {
    /// The constants of `p` / `r` at rest (no command, the configured pressures).
    pub fn new(p: &Params, r: &RudderParams) -> Rhs {
        Rhs {
            linkage: r.linkage,
            mech: r.mechanics,
            orifice: r.orifice(p),
            g_leak: r.land_leak_m3_s_pa(),
            c_il: p.leak_internal_m3_s_pa,
            c_el: p.leak_external_m3_s_pa,
            v_dead_m3: p.pipe_volume_m3,
            half_stroke_m: 0.5 * p.stroke_m,
            beta_pa: p.bulk_modulus_pa,
            p_amb: p.ambient_pa,
            floor: p.pressure_floor_pa,
            ps: p.supply_pa,
            pr: p.return_pa,
            u_m: 0.0,
            f_ext_n: 0.0,
            gain: 1.0,
            ff: 1.0,
        }
    }

    /// The derivative of `s`, and the flows behind it.
    #[inline(always)]
    pub fn eval(&self, s: &State) -> (State, Aux) {
        let m = MassState {
            x0: s[X0],
            v0: s[V0],
            xb: s[XB],
            vb: s[VB],
            xm: s[XM],
            vm: s[VM],
        };
        let (xr, vr) = (m.x0 - m.xb, m.v0 - m.vb);
        let p1 = s[P1].max(self.floor);
        let p2 = s[P2].max(self.floor);
        let xv = self.linkage.spool_m(self.u_m, m.xb, xr, m.xm);
        let (q1, q2) = chamber_flows(
            &self.orifice,
            xv,
            self.gain,
            self.g_leak,
            self.ps,
            self.pr,
            p1,
            p2,
        );
        let q_il = self.c_il * (p1 - p2);
        let ap = self.mech.area_m2;
        let v1 = self.v_dead_m3 + ap * (self.half_stroke_m + xr);
        let v2 = self.v_dead_m3 + ap * (self.half_stroke_m - xr);
        let mut dp1 = self.beta_pa / v1 * (q1 - ap * vr - q_il - self.c_el * (p1 - self.p_amb));
        let mut dp2 = self.beta_pa / v2 * (q2 + ap * vr + q_il - self.c_el * (p2 - self.p_amb));
        if s[P1] <= self.floor && dp1 < 0.0 {
            dp1 = 0.0;
        }
        if s[P2] <= self.floor && dp2 < 0.0 {
            dp2 = 0.0;
        }
        let [a0, ab, am] = self.mech.accelerations(&m, p1 - p2, self.f_ext_n, self.ff);
        let d = [m.v0, a0, m.vb, ab, m.vm, am, dp1, dp2];
        (
            d,
            Aux {
                xv_m: xv,
                q1,
                q2,
                q_il,
            },
        )
    }
}

/// The reference form of the rudder servo.
#[derive(Debug, Clone)]
pub struct RudderReference {
    base: Rhs,
    integrator: Integrator,
    dt_s: f64,
    tick_s: f64,
    faults: PlantFaults,
    s: State,
    last: PlantOutputs,
}

/// `s + h d`.
#[inline(always)]
fn axpy(s: &State, h: f64, d: &State) -> State {
    std::array::from_fn(|i| s[i] + h * d[i])
}

impl RudderReference {
    /// Builds the form at rest at mid-stroke.
    pub fn new(p: &Params, r: &RudderParams) -> Self {
        let mut m = RudderReference {
            base: Rhs::new(p, r),
            integrator: p.integrator,
            dt_s: p.reference_dt_s,
            tick_s: p.tick_s,
            faults: PlantFaults::default(),
            s: [0.0; N],
            last: PlantOutputs::default(),
        };
        m.reset(
            &InitialState::at(0.5 * p.stroke_m),
            &PlantInputs::at_rest(p),
        );
        m
    }

    /// The state `[x0, v0, xb, vb, xm, vm, P1, P2]`.
    pub fn state(&self) -> &State {
        &self.s
    }

    /// The constants of a step with `inputs` and the active faults.
    #[inline(always)]
    fn rhs(&self, inputs: &PlantInputs) -> Rhs {
        let f = &self.faults;
        let (ps, pr) = step_pressures(inputs, f);
        Rhs {
            ps,
            pr,
            u_m: inputs.lever_input_m,
            f_ext_n: inputs.load_n,
            gain: f.valve_gain_factor,
            ff: f.friction_factor,
            c_il: self.base.c_il + f.extra_leak_internal_m3_s_pa,
            c_el: self.base.c_el + f.extra_leak_external_m3_s_pa,
            ..self.base
        }
    }

    #[inline(always)]
    fn substep(&mut self, rhs: &Rhs, h: f64) {
        let s = &self.s;
        let next = match self.integrator {
            Integrator::Euler => axpy(s, h, &rhs.eval(s).0),
            // ros4 is refused at load for this model (config): RK4 if built by hand
            Integrator::Rk4 | Integrator::Ros4 => {
                let k1 = rhs.eval(s).0;
                let k2 = rhs.eval(&axpy(s, 0.5 * h, &k1)).0;
                let k3 = rhs.eval(&axpy(s, 0.5 * h, &k2)).0;
                let k4 = rhs.eval(&axpy(s, h, &k3)).0;
                let h6 = h / 6.0;
                std::array::from_fn(|i| s[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
            }
        };
        self.s = next;
        self.s[P1] = self.s[P1].max(rhs.floor);
        self.s[P2] = self.s[P2].max(rhs.floor);
    }

    fn outputs_of(&self, rhs: &Rhs, inputs: &PlantInputs) -> PlantOutputs {
        let s = &self.s;
        let aux = rhs.eval(s).1;
        let h = rhs.half_stroke_m;
        let xr = s[X0] - s[XB];
        let m = &rhs.mech;
        PlantOutputs {
            position_m: s[XM] + h,
            velocity_m_s: s[VM],
            p_head_pa: s[P1],
            p_rod_pa: s[P2],
            supply_pa: rhs.ps,
            return_pa: rhs.pr,
            load_n: inputs.load_n,
            q_head_m3_s: aux.q1,
            q_rod_m3_s: -aux.q2,
            q_leak_internal_m3_s: aux.q_il,
            flow_number: 0.0,
            at_retract_stop: xr <= m.stop_lower_m,
            at_extend_stop: xr >= m.stop_upper_m,
            at_pressure_floor: s[P1] <= rhs.floor || s[P2] <= rhs.floor,
            valve_opening_1: aux.xv_m / rhs.linkage.xv_max_m,
            valve_opening_2: 0.0,
            rod_position_m: xr + h,
            ..PlantOutputs::default()
        }
    }
}

impl Plant for RudderReference {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        let h = self.base.half_stroke_m;
        let xr = init.position_m - h;
        let mid = 0.5 * (inputs.supply_pa + inputs.return_pa);
        self.s = [
            xr,
            0.0,
            0.0,
            0.0,
            xr,
            0.0,
            init.p_head_pa.unwrap_or(mid),
            init.p_rod_pa.unwrap_or(mid),
        ];
        let rhs = self.rhs(inputs);
        self.last = self.outputs_of(&rhs, inputs);
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        let rhs = self.rhs(inputs);
        let n = (dt_s / self.dt_s).round().max(1.0) as u64;
        let h = dt_s / n as f64;
        for _ in 0..n {
            self.substep(&rhs, h);
        }
        self.last = self.outputs_of(&rhs, inputs);
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}

impl RudderReference {
    /// The real-time tick it was built for, s.
    pub fn tick_s(&self) -> f64 {
        self.tick_s
    }
}
