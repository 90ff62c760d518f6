//! The simplified algebraic-pressure model of Bimal et al. (IFAC 2018): the real-time default.
//!
//! Compressibility is neglected, so the chamber pressures follow algebraically from the supply
//! and return pressures and the load. With `r = AH/AR` and the valve branch's constant `K`
//! (`K1 = Ps + r^2 PL` extending, `K2 = r^2 Ps + PL` retracting):
//!
//! ```text
//! [ 1   r^2 ] [PH]   [K]
//! [ AH  -AR ] [PR] = [L]        (Eq. 22, 23)
//! ```
//!
//! The inverse of the constant matrix is computed once in [`PressureSolver::new`]; each tick
//! does one 2x2 matrix-vector product. The piston speed comes from the adaptive velocity gain
//! `flow_sqrt(dP)/AH` recomputed from the solved pressures (Eq. 24, 25).
//!
//! What this model cannot show, by construction: pressure transients and oscillation (the
//! liquid spring), engage shocks from arbitrary initial pressures, and stiction at low speed.
//! The reference model exists for those.

use super::orifice::{flow_sqrt, flow_sqrt_slope};
use super::servovalve::{LagDiscretisation, ValveParams};
use super::{
    sign0, FrictionCompensation, InitialState, Params, Plant, PlantFaults, PlantInputs,
    PlantOutputs,
};

/// The valve branch the pressures are solved on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// `Fn > 0`: supply to head, rod to return.
    Extend,
    /// `Fn < 0`: supply to rod, head to return.
    Retract,
}

/// The precomputed algebraic pressure relation: everything that does not change per tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureSolver {
    /// Area ratio squared, `(AH/AR)^2`.
    pub r2: f64,
    /// Inverse of `[[1, r^2], [AH, -AR]]`, row major.
    pub inverse: [[f64; 2]; 2],
    area_head_m2: f64,
    area_rod_m2: f64,
}

impl PressureSolver {
    /// Inverts the constant matrix of Eq. 22 once.
    pub fn new(area_head_m2: f64, area_rod_m2: f64) -> Self {
        let r = area_head_m2 / area_rod_m2;
        let r2 = r * r;
        // det([[1, r2], [AH, -AR]]) = -AR - r2*AH
        let det = -area_rod_m2 - r2 * area_head_m2;
        let inverse = [
            [-area_rod_m2 / det, -r2 / det],
            [-area_head_m2 / det, 1.0 / det],
        ];
        PressureSolver {
            r2,
            inverse,
            area_head_m2,
            area_rod_m2,
        }
    }

    /// The branch constant K: `Ps + r^2 PL` extending, `r^2 Ps + PL` retracting.
    #[inline(always)]
    pub fn k(&self, branch: Branch, supply_pa: f64, return_pa: f64) -> f64 {
        match branch {
            Branch::Extend => supply_pa + self.r2 * return_pa,
            Branch::Retract => self.r2 * supply_pa + return_pa,
        }
    }

    /// Head and rod pressures `(PH, PR)` from the branch, the pressures and the load.
    #[inline(always)]
    pub fn solve(&self, branch: Branch, supply_pa: f64, return_pa: f64, load_n: f64) -> (f64, f64) {
        let k = self.k(branch, supply_pa, return_pa);
        (
            self.inverse[0][0] * k + self.inverse[0][1] * load_n,
            self.inverse[1][0] * k + self.inverse[1][1] * load_n,
        )
    }

    /// Residuals of the two relations for measured pressures: `PH + r^2 PR - K` (Pa) and
    /// `PH AH - PR AR - L` (N). Both are zero for a healthy plant in steady motion.
    pub fn residuals(
        &self,
        branch: Branch,
        supply_pa: f64,
        return_pa: f64,
        load_n: f64,
        p_head_pa: f64,
        p_rod_pa: f64,
    ) -> (f64, f64) {
        (
            p_head_pa + self.r2 * p_rod_pa - self.k(branch, supply_pa, return_pa),
            p_head_pa * self.area_head_m2 - p_rod_pa * self.area_rod_m2 - load_n,
        )
    }
}

/// Newton iterations of the leakage-corrected pressure solve (fixed, for determinism).
const LEAK_NEWTON_ITERATIONS: usize = 8;

/// The simplified model's state and precomputed constants.
#[derive(Debug, Clone)]
pub struct SimplifiedModel {
    params: Params,
    valve: ValveParams,
    solver: PressureSolver,
    lag: LagDiscretisation,
    faults: PlantFaults,
    // state
    lag_x: [f64; 2],
    position_m: f64,
    velocity_m_s: f64,
    branch: Branch,
    last: PlantOutputs,
}

impl SimplifiedModel {
    /// Builds the model and precomputes the matrix inverse and the lag at `params.tick_s`.
    pub fn new(params: &Params) -> Self {
        let valve = valve_params(params);
        let mut m = SimplifiedModel {
            params: params.clone(),
            valve,
            solver: PressureSolver::new(params.area_head_m2, params.area_rod_m2),
            lag: LagDiscretisation::new(valve.wn_rad_s, valve.zeta, params.tick_s),
            faults: PlantFaults::default(),
            lag_x: [0.0; 2],
            position_m: 0.0,
            velocity_m_s: 0.0,
            branch: Branch::Extend,
            last: PlantOutputs::default(),
        };
        m.reset(
            &InitialState::at(0.5 * params.stroke_m),
            &PlantInputs::at_rest(params),
        );
        m
    }

    /// The precomputed pressure relation.
    pub fn solver(&self) -> &PressureSolver {
        &self.solver
    }

    /// The branch currently solved on.
    pub fn branch(&self) -> Branch {
        self.branch
    }

    /// Solves the pressures with leakage: a fixed number of Newton steps on PH from the
    /// leak-free solution, with PR from the force balance. Returns `(PH, PR)`.
    #[allow(clippy::too_many_arguments)]
    fn solve_with_leakage(
        &self,
        fnum: f64,
        ps: f64,
        pl: f64,
        load: f64,
        c_il: f64,
        c_el: f64,
        ph0: f64,
    ) -> (f64, f64) {
        let p = &self.params;
        let (ah, ar, ptr, pa) = (p.area_head_m2, p.area_rod_m2, p.valve_p_tr_pa, p.ambient_pa);
        let a = ah / ar;
        let mut ph = ph0;
        for _ in 0..LEAK_NEWTON_ITERATIONS {
            let pr = (ah * ph - load) / ar;
            let (qh, dqh, qr, dqr) = match self.branch {
                Branch::Extend => (
                    fnum * flow_sqrt(ps - ph, ptr),
                    -fnum * flow_sqrt_slope(ps - ph, ptr),
                    fnum * flow_sqrt(pr - pl, ptr),
                    a * fnum * flow_sqrt_slope(pr - pl, ptr),
                ),
                Branch::Retract => (
                    fnum * flow_sqrt(ph - pl, ptr),
                    fnum * flow_sqrt_slope(ph - pl, ptr),
                    fnum * flow_sqrt(ps - pr, ptr),
                    -a * fnum * flow_sqrt_slope(ps - pr, ptr),
                ),
            };
            let qil = c_il * (ph - pr);
            let va = (qh - qil - c_el * (ph - pa)) / ah;
            // rod continuity: valve outflow = AR*Va + Qil - Qel_rod
            let g = qr - (ar * va + qil - c_el * (pr - pa));
            let dqil = c_il * (1.0 - a);
            let dva = (dqh - dqil - c_el) / ah;
            let dg = dqr - (ar * dva + dqil - c_el * a);
            if dg == 0.0 || !dg.is_finite() {
                break;
            }
            ph -= g / dg;
        }
        (ph, (ah * ph - load) / ar)
    }
}

/// The valve part of the parameters.
pub(crate) fn valve_params(p: &Params) -> ValveParams {
    ValveParams {
        wn_rad_s: p.valve_wn_rad_s,
        zeta: p.valve_zeta,
        i_max_ma: p.valve_i_max_ma,
        deadband_ma: p.valve_deadband_ma,
        fn_per_ma: p.valve_fn_per_ma,
        null_bias_ma: p.valve_null_bias_ma,
    }
}

impl Plant for SimplifiedModel {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        self.lag_x = [0.0; 2];
        self.position_m = init.position_m.clamp(0.0, self.params.stroke_m);
        self.velocity_m_s = 0.0;
        self.branch = Branch::Extend;
        let (ph, pr) = self.solver.solve(
            Branch::Extend,
            inputs.supply_pa,
            inputs.return_pa,
            inputs.load_n,
        );
        self.last = PlantOutputs {
            position_m: self.position_m,
            p_head_pa: ph,
            p_rod_pa: pr,
            supply_pa: inputs.supply_pa,
            return_pa: inputs.return_pa,
            load_n: inputs.load_n,
            at_retract_stop: self.position_m <= 0.0,
            at_extend_stop: self.position_m >= self.params.stroke_m,
            ..PlantOutputs::default()
        };
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        let p = &self.params;
        if dt_s.to_bits() != self.lag.h_s.to_bits() {
            self.lag = LagDiscretisation::new(self.valve.wn_rad_s, self.valve.zeta, dt_s);
        }
        let f = &self.faults;
        let pl = inputs.return_pa;
        let ps = (inputs.supply_pa - f.supply_drop_pa).max(pl);
        let ic = inputs.current_ma + self.valve.null_bias_ma + f.extra_null_bias_ma;
        self.lag_x = self.lag.advance(self.lag_x, ic);
        let il = self.lag_x[0];
        let fnum = self.valve.flow_number(il, f.valve_gain_factor);
        if fnum > 0.0 {
            self.branch = Branch::Extend;
        } else if fnum < 0.0 {
            self.branch = Branch::Retract;
        }

        let load_eff = match p.friction_compensation {
            FrictionCompensation::PreviousVelocity => {
                let v = self.velocity_m_s;
                inputs.load_n
                    + f.friction_factor * (p.viscous_n_s_per_m * v + p.coulomb_n * sign0(v))
            }
            FrictionCompensation::Paper => inputs.load_n,
        };
        let (mut ph, mut pr) = self.solver.solve(self.branch, ps, pl, load_eff);

        let c_il = p.leak_internal_m3_s_pa + f.extra_leak_internal_m3_s_pa;
        let c_el = p.leak_external_m3_s_pa + f.extra_leak_external_m3_s_pa;
        let leaky = p.simplified_leakage && (c_il != 0.0 || c_el != 0.0);
        if leaky && fnum != 0.0 {
            (ph, pr) = self.solve_with_leakage(fnum, ps, pl, load_eff, c_il, c_el, ph);
        }

        let (ah, ptr) = (p.area_head_m2, p.valve_p_tr_pa);
        let q_valve_head = match self.branch {
            _ if fnum == 0.0 => 0.0,
            Branch::Extend => fnum * flow_sqrt(ps - ph, ptr),
            Branch::Retract => fnum * flow_sqrt(ph - pl, ptr),
        };
        let (q_il, q_el_head) = if leaky {
            (c_il * (ph - pr), c_el * (ph - p.ambient_pa))
        } else {
            (0.0, 0.0)
        };
        let mut va = if fnum == 0.0 {
            0.0
        } else {
            (q_valve_head - q_il - q_el_head) / ah
        };

        let mut x = self.position_m + va * dt_s;
        let mut at_extend = false;
        let mut at_retract = false;
        if x >= p.stroke_m {
            x = p.stroke_m;
            at_extend = true;
        } else if x <= 0.0 {
            x = 0.0;
            at_retract = true;
        }
        let (mut q_head, mut q_rod) = (q_valve_head, 0.0);
        if (at_extend && va > 0.0) || (at_retract && va < 0.0) {
            // Driven into a stop: no motion, dead-headed pressures of the valve branch.
            va = 0.0;
            (ph, pr) = match self.branch {
                Branch::Extend => (ps, pl),
                Branch::Retract => (pl, ps),
            };
            q_head = 0.0;
        } else {
            q_rod = p.area_rod_m2 * va + q_il
                - if leaky {
                    c_el * (pr - p.ambient_pa)
                } else {
                    0.0
                };
        }
        self.position_m = x;
        self.velocity_m_s = va;
        self.last = PlantOutputs {
            position_m: x,
            velocity_m_s: va,
            p_head_pa: ph,
            p_rod_pa: pr,
            supply_pa: ps,
            return_pa: pl,
            load_n: inputs.load_n,
            q_head_m3_s: q_head,
            q_rod_m3_s: q_rod,
            q_leak_internal_m3_s: q_il,
            current_cmd_ma: ic,
            lagged_current_ma: il,
            flow_number: fnum,
            at_retract_stop: at_retract,
            at_extend_stop: at_extend,
        };
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}
