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
//! `L` is the effective load: the external load, the ambient pressure's force on the rod's
//! cross-section `p_amb (AH - AR)` (pressures are absolute) and, by default, the previous
//! tick's friction. A load that would pull a chamber below `pressure_floor_pa` leaves that
//! chamber at the floor (cavitation, [`PressureSolver::apply_floor`]); the other carries the
//! load and its valve land meters the speed.
//!
//! What this model cannot show, by construction: pressure transients and oscillation (the
//! liquid spring), engage shocks from arbitrary initial pressures, and stiction at low speed.
//! The reference model exists for those.

use super::orifice::{flow_sqrt, flow_sqrt_slope};
use super::valve::proportional::{LagDiscretisation, ValveParams};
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

/// A cylinder chamber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chamber {
    /// The head end (area `AH`).
    Head,
    /// The rod end (annulus area `AR`).
    Rod,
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

    /// Applies the pressure floor to a solved pair `(PH, PR)` for the load `load_n` (the load
    /// the pair was solved for, ambient force on the rod included), keeping the force balance
    /// `PH AH - PR AR = L`: a chamber solved below `floor_pa` is held at the floor (it
    /// cavitates) and the other chamber carries the load alone. Returns the pressures and the
    /// chamber at the floor, if any.
    ///
    /// With `p_floor <= PL < Ps` at most one chamber can be below the floor while the other
    /// carries a finite load; if the load asks for both (a floor above the solved pressures on
    /// both sides), both are held at the floor.
    #[inline(always)]
    pub fn apply_floor(
        &self,
        p_head_pa: f64,
        p_rod_pa: f64,
        load_n: f64,
        floor_pa: f64,
    ) -> (f64, f64, Option<Chamber>) {
        let (ah, ar) = (self.area_head_m2, self.area_rod_m2);
        if p_head_pa < floor_pa {
            let pr = ((ah * floor_pa - load_n) / ar).max(floor_pa);
            (floor_pa, pr, Some(Chamber::Head))
        } else if p_rod_pa < floor_pa {
            let ph = ((ar * floor_pa + load_n) / ah).max(floor_pa);
            (ph, floor_pa, Some(Chamber::Rod))
        } else {
            (p_head_pa, p_rod_pa, None)
        }
    }

    /// Residuals of the two relations for measured pressures: `PH + r^2 PR - K` (Pa) and
    /// `PH AH - PR AR - L` (N). The first is zero for a healthy plant in steady motion; the
    /// second is then the friction plus the ambient force on the rod, `p_amb (AH - AR)`.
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
    /// The ambient pressure's force on the rod's cross-section, `p_amb (AH - AR)`, N: part of
    /// the load in every force balance (pressures are absolute).
    ambient_force_n: f64,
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
            ambient_force_n: ambient_force_n(params),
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

/// The ambient pressure's force on the rod's cross-section, `p_amb (AH - AR)`, N (spec
/// section 3): with absolute chamber pressures, the outside of the rod end sees ambient over
/// the rod's cross-section `AH - AR`, which pushes the rod in. It joins the external load.
pub(crate) fn ambient_force_n(p: &Params) -> f64 {
    p.ambient_pa * (p.area_head_m2 - p.area_rod_m2)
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
        let load_eff = inputs.load_n + self.ambient_force_n;
        let (ph, pr) =
            self.solver
                .solve(Branch::Extend, inputs.supply_pa, inputs.return_pa, load_eff);
        let (ph, pr, floored) =
            self.solver
                .apply_floor(ph, pr, load_eff, self.params.pressure_floor_pa);
        self.last = PlantOutputs {
            position_m: self.position_m,
            p_head_pa: ph,
            p_rod_pa: pr,
            supply_pa: inputs.supply_pa,
            return_pa: inputs.return_pa,
            load_n: inputs.load_n,
            at_retract_stop: self.position_m <= 0.0,
            at_extend_stop: self.position_m >= self.params.stroke_m,
            at_pressure_floor: floored.is_some(),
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

        let load_eff = inputs.load_n
            + self.ambient_force_n
            + match p.friction_compensation {
                FrictionCompensation::PreviousVelocity => {
                    let v = self.velocity_m_s;
                    f.friction_factor * (p.viscous_n_s_per_m * v + p.coulomb_n * sign0(v))
                }
                FrictionCompensation::Paper => 0.0,
            };
        let (mut ph, mut pr) = self.solver.solve(self.branch, ps, pl, load_eff);

        let c_il = p.leak_internal_m3_s_pa + f.extra_leak_internal_m3_s_pa;
        let c_el = p.leak_external_m3_s_pa + f.extra_leak_external_m3_s_pa;
        let leaky = p.simplified_leakage && (c_il != 0.0 || c_el != 0.0);
        if leaky && fnum != 0.0 {
            (ph, pr) = self.solve_with_leakage(fnum, ps, pl, load_eff, c_il, c_el, ph);
        }
        // An aiding load beyond what the fluid can hold: the chamber it pulls on cavitates at
        // the floor, the other chamber carries the load, and the speed is set by the valve
        // land of the chamber that still holds pressure (meter-out), as in the stiff model.
        let floored;
        (ph, pr, floored) = self
            .solver
            .apply_floor(ph, pr, load_eff, p.pressure_floor_pa);

        let (ah, ar, ptr) = (p.area_head_m2, p.area_rod_m2, p.valve_p_tr_pa);
        let q_valve_head = match self.branch {
            _ if fnum == 0.0 => 0.0,
            Branch::Extend => fnum * flow_sqrt(ps - ph, ptr),
            Branch::Retract => fnum * flow_sqrt(ph - pl, ptr),
        };
        let (q_il, q_el_head, q_el_rod) = if leaky {
            (
                c_il * (ph - pr),
                c_el * (ph - p.ambient_pa),
                c_el * (pr - p.ambient_pa),
            )
        } else {
            (0.0, 0.0, 0.0)
        };
        let q_valve_rod = match self.branch {
            _ if fnum == 0.0 => 0.0,
            Branch::Extend => fnum * flow_sqrt(pr - pl, ptr),
            Branch::Retract => fnum * flow_sqrt(ps - pr, ptr),
        };
        let mut va = if fnum == 0.0 {
            0.0
        } else if floored == Some(Chamber::Head) {
            // rod continuity: valve outflow = AR*Va + Qil - Qel_rod
            (q_valve_rod - q_il + q_el_rod) / ar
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
        let mut at_floor = floored.is_some();
        if (at_extend && va > 0.0) || (at_retract && va < 0.0) {
            // Driven into a stop: no motion, dead-headed pressures of the valve branch.
            va = 0.0;
            (ph, pr) = match self.branch {
                Branch::Extend => (ps, pl),
                Branch::Retract => (pl, ps),
            };
            q_head = 0.0;
            at_floor = false;
        } else if floored == Some(Chamber::Rod) {
            // the rod end cavitates: its land passes what the valve gives, not AR*Va
            q_rod = q_valve_rod;
        } else {
            q_rod = ar * va + q_il - q_el_rod;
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
            at_pressure_floor: at_floor,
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
