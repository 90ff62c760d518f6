//! The rudder servo's simplified 1 ms form (spec section 4): compressibility neglected, the
//! masses rigid, the pressures algebraic.
//!
//! Both open lands have the same opening and the same law and the cylinder is symmetric, so
//! `Ps - P1 = P2 - Pr` in either branch and, for any odd `Q_B`, exactly:
//!
//! ```text
//! PL = F_load / Ap,  P1 = (Ps + Pr + PL)/2,  P2 = (Ps + Pr - PL)/2
//! v  = sign(xv) Q_B( (Ps - Pr - sign(xv) PL)/2 , |xv| ) / Ap
//! F_load = F_ext + (dv + d0) v_prev + Fc tanh(slope v_prev)   (previous_velocity, default)
//!        = F_ext                                              (paper)
//! ```
//!
//! The linkage reads the previous tick's output (`xr`, or `xm`); `xr += v dt`, clamped to the
//! stops, where the pressures are dead-headed. With `rudder.simplified_compliance` the body and
//! the connection deflect quasi-statically, `xb = -(F_ext + d0 v)/Kb`,
//! `xm = x0 - (F_ext + d0 v)/Km`. It cannot show the structural modes, the velocity
//! overshoot, the collision penetration or the instability of spec 8.1.

use super::super::hydraulics::laminar_turbulent::BorutzkyOrifice;
use super::super::mechanics::linkage::{Linkage, ThreeMass};
use super::super::{FrictionCompensation, Params, PlantFaults, PlantInputs, PlantOutputs};
use super::{step_pressures, RudderParams};
use crate::model::{InitialState, Plant};

/// The simplified form of the rudder servo.
#[derive(Debug, Clone)]
pub struct RudderSimplified {
    linkage: Linkage,
    mech: ThreeMass,
    orifice: BorutzkyOrifice,
    compensation: FrictionCompensation,
    compliance: bool,
    half_stroke_m: f64,
    faults: PlantFaults,
    // state (from neutral)
    xr: f64,
    xb: f64,
    xm: f64,
    v: f64,
    last: PlantOutputs,
}

impl RudderSimplified {
    /// Builds the form at rest at mid-stroke.
    pub fn new(p: &Params, r: &RudderParams) -> Self {
        let mut m = RudderSimplified {
            linkage: r.linkage,
            mech: r.mechanics,
            orifice: r.orifice(p),
            compensation: p.friction_compensation,
            compliance: r.simplified_compliance,
            half_stroke_m: 0.5 * p.stroke_m,
            faults: PlantFaults::default(),
            xr: 0.0,
            xb: 0.0,
            xm: 0.0,
            v: 0.0,
            last: PlantOutputs::default(),
        };
        m.reset(
            &InitialState::at(0.5 * p.stroke_m),
            &PlantInputs::at_rest(p),
        );
        m
    }

    /// The load the pressures are solved for, N (positive opposes extension).
    #[inline(always)]
    fn load_n(&self, f_ext: f64) -> f64 {
        match self.compensation {
            FrictionCompensation::Paper => f_ext,
            FrictionCompensation::PreviousVelocity => {
                let m = &self.mech;
                f_ext
                    + m.ground_damping_n_s_per_m * self.v
                    + m.friction_n(self.v, self.faults.friction_factor)
            }
        }
    }

    /// Positions of body and surface for rod stroke `xr` at speed `v`.
    #[inline(always)]
    fn place(&mut self, xr: f64, v: f64, f_ext: f64) {
        let (xb, dx) = if self.compliance {
            self.mech.quasi_static_m(v, f_ext)
        } else {
            (0.0, 0.0)
        };
        self.xr = xr;
        self.xb = xb;
        self.xm = xr + xb - dx;
        self.v = v;
    }

    #[allow(clippy::too_many_arguments)]
    fn outputs_of(
        &self,
        inputs: &PlantInputs,
        ps: f64,
        pr: f64,
        p1: f64,
        p2: f64,
        xv: f64,
        q: f64,
    ) -> PlantOutputs {
        let h = self.half_stroke_m;
        PlantOutputs {
            position_m: self.xm + h,
            velocity_m_s: self.v,
            p_head_pa: p1,
            p_rod_pa: p2,
            supply_pa: ps,
            return_pa: pr,
            load_n: inputs.load_n,
            q_head_m3_s: q,
            q_rod_m3_s: q,
            at_retract_stop: self.xr <= self.mech.stop_lower_m,
            at_extend_stop: self.xr >= self.mech.stop_upper_m,
            valve_opening_1: xv / self.linkage.xv_max_m,
            rod_position_m: self.xr + h,
            ..PlantOutputs::default()
        }
    }
}

impl Plant for RudderSimplified {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        let lo = self.mech.stop_lower_m;
        let hi = self.mech.stop_upper_m;
        let xr = (init.position_m - self.half_stroke_m).clamp(lo, hi);
        self.place(xr, 0.0, 0.0);
        let (ps, pr) = (inputs.supply_pa, inputs.return_pa);
        let mid = 0.5 * (ps + pr);
        self.last = self.outputs_of(inputs, ps, pr, mid, mid, 0.0, 0.0);
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        let (ps, pr) = step_pressures(inputs, &self.faults);
        let xv = self
            .linkage
            .spool_m(inputs.lever_input_m, self.xb, self.xr, self.xm);
        let ap = self.mech.area_m2;
        let pl = self.load_n(inputs.load_n) / ap;
        let a = xv.abs() * self.faults.valve_gain_factor;
        let sg = super::super::sign0(xv);
        let q = sg * self.orifice.flow(0.5 * (ps - pr - sg * pl), a);
        let v = q / ap;
        let (lo, hi) = (self.mech.stop_lower_m, self.mech.stop_upper_m);
        let x = self.xr + v * dt_s;
        let (mut p1, mut p2) = (0.5 * (ps + pr + pl), 0.5 * (ps + pr - pl));
        let (x, v, q) = if x >= hi && v > 0.0 {
            (p1, p2) = (ps, pr);
            (hi, 0.0, 0.0)
        } else if x <= lo && v < 0.0 {
            (p1, p2) = (pr, ps);
            (lo, 0.0, 0.0)
        } else {
            (x, v, q)
        };
        self.place(x, v, inputs.load_n);
        self.last = self.outputs_of(inputs, ps, pr, p1, p2, xv, q);
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}
