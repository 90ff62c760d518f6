//! Algebraic chamber pressures at the tick (`algebraic`): Bimal et al.'s simplified form.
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
//! `flow_sqrt(dP)/AH` recomputed from the solved pressures (Eq. 24, 25): with no fluid
//! compliance the hydraulics set the piston's velocity, and the mechanics
//! ([`crate::model::mechanics`]) only supply the load and stop the piston at the ends.
//!
//! `L` is the effective load the mechanics hand over: the external load, the ambient
//! pressure's force on the rod's cross-section `p_amb (AH - AR)` (pressures are absolute) and,
//! by default, the previous tick's friction. A load that would pull a chamber below
//! `pressure_floor_pa` leaves that chamber at the floor (cavitation,
//! [`PressureSolver::apply_floor`]); the other carries the load and its valve land meters the
//! speed.

use super::super::orifice::{flow_sqrt, flow_sqrt_slope};
use super::super::{sign0, Params, PlantFaults};

/// The valve branch the pressures are solved on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// `Fn > 0`: supply to head, rod to return.
    Extend,
    /// `Fn < 0`: supply to rod, head to return.
    Retract,
}

impl Branch {
    /// The branch of the flow number's sign; a closed valve (`fnum` zero or NaN) keeps
    /// `last`.
    #[inline(always)]
    fn of_flow_number(fnum: f64, last: Branch) -> Branch {
        if fnum > 0.0 {
            Branch::Extend
        } else if fnum < 0.0 {
            Branch::Retract
        } else {
            last
        }
    }

    /// The pressure drop across the head land, Pa: supply to head extending, head to
    /// return retracting.
    #[inline(always)]
    fn head_land_drop_pa(self, ps: f64, pl: f64, ph: f64) -> f64 {
        match self {
            Branch::Extend => ps - ph,
            Branch::Retract => ph - pl,
        }
    }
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

    /// Head and rod pressures `(PH, PR)` from the branch, the pressures and the load terms of
    /// a tick ([`pressures_with_friction`]).
    #[inline(always)]
    pub fn solve_with_friction(
        &self,
        branch: Branch,
        supply_pa: f64,
        return_pa: f64,
        load: &LoadTerms,
    ) -> (f64, f64) {
        let k = self.k(branch, supply_pa, return_pa);
        let coulomb = coulomb_terms_branched(&self.inverse, load);
        pressures_with_friction(&self.inverse, k, load, coulomb)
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
pub(crate) const LEAK_NEWTON_ITERATIONS: usize = 8;

/// The algebraic hydraulics of one actuator: the precomputed pressure relation, the leakage
/// and orifice constants, and the valve branch last solved on (its only state).
#[derive(Debug, Clone)]
pub struct AlgebraicHydraulics {
    solver: PressureSolver,
    area_head_m2: f64,
    area_rod_m2: f64,
    p_tr_pa: f64,
    ambient_pa: f64,
    floor_pa: f64,
    leak_internal_m3_s_pa: f64,
    leak_external_m3_s_pa: f64,
    leakage: bool,
    /// `c_il`: the configured plus the faulted internal leakage ([`Self::set_faults`]).
    c_il: f64,
    /// `c_el`: the configured plus the faulted external leakage.
    c_el: f64,
    /// Leakage configured and present: the leakage-corrected solve and flows run.
    leaky: bool,
    branch: Branch,
}

/// What the algebraic solve of one tick gives, before the mechanics move the piston.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlgebraicSolution {
    /// Head pressure, Pa.
    pub p_head_pa: f64,
    /// Rod pressure, Pa.
    pub p_rod_pa: f64,
    /// The chamber held at the pressure floor, if any.
    pub floored: Option<Chamber>,
    /// Valve flow into the head end, m^3/s.
    pub q_valve_head_m3_s: f64,
    /// Valve flow out of the rod end, m^3/s, with a chamber at the floor (`floored`: the
    /// only case that uses it, and the only one it is computed for); 0 otherwise.
    pub q_valve_rod_m3_s: f64,
    /// Cross-piston leakage, m^3/s.
    pub q_leak_internal_m3_s: f64,
    /// External leakage of the head end, m^3/s.
    pub q_leak_head_m3_s: f64,
    /// External leakage of the rod end, m^3/s.
    pub q_leak_rod_m3_s: f64,
    /// Piston velocity the flows allow, m/s.
    pub velocity_m_s: f64,
}

/// The chamber side of a tick after the mechanics: pressures, port flows and the floor flag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlgebraicPorts {
    /// Head pressure, Pa.
    pub p_head_pa: f64,
    /// Rod pressure, Pa.
    pub p_rod_pa: f64,
    /// Flow into the head end, m^3/s.
    pub q_head_m3_s: f64,
    /// Flow out of the rod end, m^3/s.
    pub q_rod_m3_s: f64,
    /// A chamber is at the pressure floor.
    pub at_floor: bool,
}

impl AlgebraicPorts {
    /// The ports of a piston driven into a stop on `branch`: supply on the side the valve
    /// opens to it, return on the other, no flow, no chamber at the floor.
    #[inline(always)]
    fn dead_headed(branch: Branch, ps: f64, pl: f64) -> Self {
        let (ph, pr) = match branch {
            Branch::Extend => (ps, pl),
            Branch::Retract => (pl, ps),
        };
        AlgebraicPorts {
            p_head_pa: ph,
            p_rod_pa: pr,
            q_head_m3_s: 0.0,
            q_rod_m3_s: 0.0,
            at_floor: false,
        }
    }
}

/// The common case of a tick's solve ([`AlgebraicHydraulics::solve_plain`]): no leakage in
/// effect and no chamber at the floor. Nothing is written until the tick commits it
/// ([`AlgebraicHydraulics::ports_plain`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlainSolution {
    /// The valve branch the pressures were solved on.
    pub branch: Branch,
    /// Head pressure, Pa.
    pub p_head_pa: f64,
    /// Rod pressure, Pa.
    pub p_rod_pa: f64,
    /// Valve flow into the head end, m^3/s.
    pub q_valve_head_m3_s: f64,
    /// Piston velocity the flows allow, m/s.
    pub velocity_m_s: f64,
}

/// The load the pressures of a tick are solved for, as the mechanics hand it over
/// ([`crate::model::mechanics::rigid_piston::RigidPiston::load_terms`]): its static part and
/// its friction at the previous tick's velocity, kept apart so that the solve can fold them
/// ([`pressures_with_friction`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadTerms {
    /// The external load plus the ambient force on the rod, N.
    pub static_n: f64,
    /// The viscous friction coefficient in the load (fault factor applied; 0 without the
    /// previous tick's friction), N s/m.
    pub viscous_n_s_per_m: f64,
    /// The Coulomb friction in the load (fault factor applied; 0 without it), N.
    pub coulomb_n: f64,
    /// The previous tick's velocity, m/s.
    pub velocity_m_s: f64,
    /// The whole effective load `static + friction`, N, for the pressure floor and the
    /// leakage solve.
    pub effective_n: f64,
}

/// Head and rod pressures `(PH, PR)` for the branch constant `k` and the load of `t`, with
/// `inv` the inverse of Eq. 22's matrix: `inv [k, L_static]` plus `inv[.][1]` times the
/// friction, which is `B v + Fc sign(v)` at the previous tick's velocity (model version 5).
/// `coulomb` is the Coulomb part, `inv[.][1] Fc sign(v)` for both chambers: from
/// [`coulomb_terms`] (a select, for the bank's vectorised lanes) or [`coulomb_terms_branched`]
/// (the scalar tick), which give the same bits for a coefficient that is a number.
///
/// The velocity is the one input the previous tick leaves, so everything else is added first:
/// from the velocity to a pressure are a product and two additions, against two products and
/// three additions when the friction is summed into the load before the solve (the same sum,
/// differing in the last bits). The one definition for the scalar model and the bank's lanes.
#[inline(always)]
pub fn pressures_with_friction(
    inv: &[[f64; 2]; 2],
    k: f64,
    t: &LoadTerms,
    coulomb: (f64, f64),
) -> (f64, f64) {
    let v = t.velocity_m_s;
    let b = t.viscous_n_s_per_m;
    let head = inv[0][0] * k + inv[0][1] * t.static_n;
    let rod = inv[1][0] * k + inv[1][1] * t.static_n;
    (
        (head + (inv[0][1] * b) * v) + coulomb.0,
        (rod + (inv[1][1] * b) * v) + coulomb.1,
    )
}

/// The Coulomb terms `inv[.][1] Fc sign(v)` of [`pressures_with_friction`] (head, rod) at the
/// previous velocity of `t`, as a product with the sign: both sides computed, then selected,
/// which a vectorised loop of lanes needs.
#[inline(always)]
pub fn coulomb_terms(inv: &[[f64; 2]; 2], t: &LoadTerms) -> (f64, f64) {
    let s = sign0(t.velocity_m_s);
    let fc = t.coulomb_n;
    ((inv[0][1] * fc) * s, (inv[1][1] * fc) * s)
}

/// [`coulomb_terms`] with the same bits (a product with 1 or -1 is exact for a coefficient that
/// is a number), by a branch on the sign of the previous velocity: the scalar tick's. A piston
/// that keeps moving one way keeps the branch predicted, so the terms are ready as soon as the
/// coefficients are, not after the previous velocity: the select's sign and blend put four
/// dependent operations between that velocity and the pressures, on the chain that runs from
/// one tick to the next (docs/performance.md, "Session 14"). At rest (and for a velocity that
/// is not a number, whose sign is 0 too) the product with the zero sign is kept, with its sign
/// of zero.
#[inline(always)]
pub fn coulomb_terms_branched(inv: &[[f64; 2]; 2], t: &LoadTerms) -> (f64, f64) {
    let v = t.velocity_m_s;
    let (ch, cr) = (inv[0][1] * t.coulomb_n, inv[1][1] * t.coulomb_n);
    if v > 0.0 {
        (ch, cr)
    } else if v < 0.0 {
        (-ch, -cr)
    } else {
        (ch * 0.0, cr * 0.0)
    }
}

/// The piston velocity without leakage, m/s: the head land's flow `fnum * fs_head` over `AH`,
/// computed as `fs_head * (fnum / AH)` (model version 5). The velocity feeds the next tick's
/// friction, so it closes the tick's dependent chain: `fnum / AH` depends on the valve alone
/// and is ready early, which takes a division off that chain (13 cycles of about 80 on this
/// machine's core, docs/performance.md "Session 11"). The result differs from the quotient
/// by a few ulps at most (two roundings each way: within `2 * f64::EPSILON` relative), and
/// is exactly zero when `fs_head` is.
#[inline(always)]
pub fn velocity_without_leakage(fs_head: f64, fnum: f64, area_head_m2: f64) -> f64 {
    fs_head * (fnum / area_head_m2)
}

/// The rod land's valve flow on `branch`, m^3/s: out of line and cold, so that the compiler
/// computes it only where it is called (a floored chamber) and never speculatively.
#[cold]
#[inline(never)]
fn rod_land_flow(branch: Branch, fnum: f64, ps: f64, pl: f64, pr: f64, ptr: f64) -> f64 {
    match branch {
        _ if fnum == 0.0 => 0.0,
        Branch::Extend => fnum * flow_sqrt(pr - pl, ptr),
        Branch::Retract => fnum * flow_sqrt(ps - pr, ptr),
    }
}

impl AlgebraicHydraulics {
    /// Precomputes the pressure relation of `p`; the branch starts at [`Branch::Extend`].
    pub fn new(p: &Params) -> Self {
        AlgebraicHydraulics {
            solver: PressureSolver::new(p.area_head_m2, p.area_rod_m2),
            area_head_m2: p.area_head_m2,
            area_rod_m2: p.area_rod_m2,
            p_tr_pa: p.valve_p_tr_pa,
            ambient_pa: p.ambient_pa,
            floor_pa: p.pressure_floor_pa,
            leak_internal_m3_s_pa: p.leak_internal_m3_s_pa,
            leak_external_m3_s_pa: p.leak_external_m3_s_pa,
            leakage: p.simplified_leakage,
            c_il: 0.0,
            c_el: 0.0,
            leaky: false,
            branch: Branch::Extend,
        }
        .with_faults(&PlantFaults::default())
    }

    fn with_faults(mut self, f: &PlantFaults) -> Self {
        self.set_faults(f);
        self
    }

    /// The leakage of the faults `f` from the next solve on (computed here once, not per
    /// tick): `c_il`, `c_el` and whether leakage is configured and present.
    pub fn set_faults(&mut self, f: &PlantFaults) {
        self.c_il = self.leak_internal_m3_s_pa + f.extra_leak_internal_m3_s_pa;
        self.c_el = self.leak_external_m3_s_pa + f.extra_leak_external_m3_s_pa;
        self.leaky = self.leakage && (self.c_il != 0.0 || self.c_el != 0.0);
    }

    /// The precomputed pressure relation.
    pub fn solver(&self) -> &PressureSolver {
        &self.solver
    }

    /// Leakage is configured and present ([`Self::set_faults`]): the solve runs its Newton
    /// steps, and [`Self::solve_plain`] does not apply.
    pub fn leaky(&self) -> bool {
        self.leaky
    }

    /// [`Self::solve`] in its common case, with the same bits, without writing the branch:
    /// no leakage in effect (the caller checks [`Self::leaky`], as
    /// `SimplifiedModel::step_plain` does) and neither chamber below the floor. `None` when a
    /// chamber is below the floor: the tick then runs [`Self::solve`].
    #[inline(always)]
    pub fn solve_plain(
        &self,
        fnum: f64,
        ps: f64,
        pl: f64,
        load: &LoadTerms,
    ) -> Option<PlainSolution> {
        let branch = Branch::of_flow_number(fnum, self.branch);
        let (ph, pr) = self.solver.solve_with_friction(branch, ps, pl, load);
        if ph < self.floor_pa || pr < self.floor_pa {
            return None;
        }
        let ptr = self.p_tr_pa;
        let (q_valve_head, va) = if fnum == 0.0 {
            (0.0, 0.0)
        } else {
            let fs = flow_sqrt(branch.head_land_drop_pa(ps, pl, ph), ptr);
            (
                fnum * fs,
                velocity_without_leakage(fs, fnum, self.area_head_m2),
            )
        };
        Some(PlainSolution {
            branch,
            p_head_pa: ph,
            p_rod_pa: pr,
            q_valve_head_m3_s: q_valve_head,
            velocity_m_s: va,
        })
    }

    /// [`Self::ports`] for a [`PlainSolution`], and the branch it was solved on kept for the
    /// next tick: the same bits as [`Self::solve`] and [`Self::ports`] give.
    #[inline(always)]
    pub fn ports_plain(
        &mut self,
        sol: &PlainSolution,
        velocity_m_s: f64,
        stopped: bool,
        ps: f64,
        pl: f64,
    ) -> AlgebraicPorts {
        self.branch = sol.branch;
        if stopped {
            return AlgebraicPorts::dead_headed(sol.branch, ps, pl);
        }
        // `+ 0.0 - 0.0`: the leakage terms of `ports`, zero here; kept so that a velocity of
        // -0.0 gives the same +0.0 flow as the general path
        AlgebraicPorts {
            p_head_pa: sol.p_head_pa,
            p_rod_pa: sol.p_rod_pa,
            q_head_m3_s: sol.q_valve_head_m3_s,
            q_rod_m3_s: self.area_rod_m2 * velocity_m_s + 0.0 - 0.0,
            at_floor: false,
        }
    }

    /// The branch currently solved on.
    pub fn branch(&self) -> Branch {
        self.branch
    }

    /// Back to the extending branch.
    pub fn reset(&mut self) {
        self.branch = Branch::Extend;
    }

    /// The pressures at zero velocity on the extending branch for the effective load
    /// `load_eff_n`, the floor applied: the default initial pressures of both models.
    pub fn rest_pressures(
        &self,
        supply_pa: f64,
        return_pa: f64,
        load_eff_n: f64,
    ) -> (f64, f64, Option<Chamber>) {
        let (ph, pr) = self
            .solver
            .solve(Branch::Extend, supply_pa, return_pa, load_eff_n);
        self.solver.apply_floor(ph, pr, load_eff_n, self.floor_pa)
    }

    /// Solves one tick: the branch from the sign of `fnum`, the pressures for the load terms
    /// ([`pressures_with_friction`]; with leakage if configured and present,
    /// [`Self::set_faults`]), the floor, the valve and leakage flows and the velocity they
    /// allow.
    #[inline(always)]
    pub fn solve(&mut self, fnum: f64, ps: f64, pl: f64, load: &LoadTerms) -> AlgebraicSolution {
        self.branch = Branch::of_flow_number(fnum, self.branch);
        let load_eff = load.effective_n;
        let (mut ph, mut pr) = self.solver.solve_with_friction(self.branch, ps, pl, load);

        let (c_il, c_el, leaky) = (self.c_il, self.c_el, self.leaky);
        if leaky && fnum != 0.0 {
            (ph, pr) = self.solve_with_leakage(self.branch, fnum, ps, pl, load_eff, c_il, c_el, ph);
        }
        // An aiding load beyond what the fluid can hold: the chamber it pulls on cavitates at
        // the floor, the other chamber carries the load, and the speed is set by the valve
        // land of the chamber that still holds pressure (meter-out), as in the stiff model.
        let floored;
        (ph, pr, floored) = self.solver.apply_floor(ph, pr, load_eff, self.floor_pa);

        let (ah, ar, ptr) = (self.area_head_m2, self.area_rod_m2, self.p_tr_pa);
        // the head land's flow_sqrt, kept for the velocity without leakage (below)
        let fs_head = if fnum == 0.0 {
            0.0
        } else {
            flow_sqrt(self.branch.head_land_drop_pa(ps, pl, ph), ptr)
        };
        let q_valve_head = if fnum == 0.0 { 0.0 } else { fnum * fs_head };
        let (q_il, q_el_head, q_el_rod) = if leaky {
            (
                c_il * (ph - pr),
                c_el * (ph - self.ambient_pa),
                c_el * (pr - self.ambient_pa),
            )
        } else {
            (0.0, 0.0, 0.0)
        };
        // only a floored chamber reads the rod land's flow: its two square roots and division
        // are skipped in the common case (a tick 5 % shorter: docs/performance.md, session 9)
        let q_valve_rod = match floored {
            Some(_) => rod_land_flow(self.branch, fnum, ps, pl, pr, ptr),
            None => 0.0,
        };
        let va = if fnum == 0.0 {
            0.0
        } else if floored == Some(Chamber::Head) {
            // rod continuity: valve outflow = AR*Va + Qil - Qel_rod
            (q_valve_rod - q_il + q_el_rod) / ar
        } else if leaky {
            (q_valve_head - q_il - q_el_head) / ah
        } else {
            velocity_without_leakage(fs_head, fnum, ah)
        };
        AlgebraicSolution {
            p_head_pa: ph,
            p_rod_pa: pr,
            floored,
            q_valve_head_m3_s: q_valve_head,
            q_valve_rod_m3_s: q_valve_rod,
            q_leak_internal_m3_s: q_il,
            q_leak_head_m3_s: q_el_head,
            q_leak_rod_m3_s: q_el_rod,
            velocity_m_s: va,
        }
    }

    /// The ports after the mechanics moved the piston at `velocity_m_s`: a piston driven into
    /// a stop (`stopped`) dead-heads the valve branch (supply on one side, return on the
    /// other, no flow); a cavitating rod end passes what its land gives; otherwise the rod
    /// flow follows from continuity.
    #[inline(always)]
    pub fn ports(
        &self,
        sol: &AlgebraicSolution,
        velocity_m_s: f64,
        stopped: bool,
        ps: f64,
        pl: f64,
    ) -> AlgebraicPorts {
        if stopped {
            return AlgebraicPorts::dead_headed(self.branch, ps, pl);
        }
        let q_rod = if sol.floored == Some(Chamber::Rod) {
            // the rod end cavitates: its land passes what the valve gives, not AR*Va
            sol.q_valve_rod_m3_s
        } else {
            self.area_rod_m2 * velocity_m_s + sol.q_leak_internal_m3_s - sol.q_leak_rod_m3_s
        };
        AlgebraicPorts {
            p_head_pa: sol.p_head_pa,
            p_rod_pa: sol.p_rod_pa,
            q_head_m3_s: sol.q_valve_head_m3_s,
            q_rod_m3_s: q_rod,
            at_floor: sol.floored.is_some(),
        }
    }

    /// Solves the pressures on `branch` with leakage: a fixed number of Newton steps on PH
    /// from the leak-free solution `ph0`, with PR from the force balance
    /// ([`LeakSolve::residual`], which the bank of simplified actuators steps across its
    /// leaking lanes). Returns `(PH, PR)`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn solve_with_leakage(
        &self,
        branch: Branch,
        fnum: f64,
        ps: f64,
        pl: f64,
        load: f64,
        c_il: f64,
        c_el: f64,
        ph0: f64,
    ) -> (f64, f64) {
        let (ah, ar) = (self.area_head_m2, self.area_rod_m2);
        let lane = LeakSolve {
            extend: branch == Branch::Extend,
            fnum,
            ps,
            pl,
            load,
            ah,
            ar,
            a: ah / ar,
            p_tr: self.p_tr_pa,
            ambient: self.ambient_pa,
            c_il,
            c_el,
        };
        let mut ph = ph0;
        for _ in 0..LEAK_NEWTON_ITERATIONS {
            let (g, dg) = lane.residual(ph);
            if dg == 0.0 || !dg.is_finite() {
                break;
            }
            ph -= g / dg;
        }
        (ph, lane.rod_pa(ph))
    }
}

/// One leakage-corrected pressure solve: the constants of its Newton steps on PH. The one
/// definition of the residual, for the scalar model ([`AlgebraicHydraulics::solve_with_leakage`])
/// and the bank's lanes (`newton_body` in `model::bank`), which must agree bit for bit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LeakSolve {
    /// The extending branch (else retracting).
    pub extend: bool,
    /// Flow number, m^3/s/sqrt(Pa).
    pub fnum: f64,
    /// Supply pressure, Pa.
    pub ps: f64,
    /// Return pressure, Pa.
    pub pl: f64,
    /// Effective load, N.
    pub load: f64,
    /// Head area, m^2.
    pub ah: f64,
    /// Rod annulus area, m^2.
    pub ar: f64,
    /// `AH / AR`.
    pub a: f64,
    /// The orifice law's transition pressure, Pa.
    pub p_tr: f64,
    /// Ambient pressure, Pa.
    pub ambient: f64,
    /// Internal leakage coefficient, m^3/(s Pa).
    pub c_il: f64,
    /// External leakage coefficient, m^3/(s Pa).
    pub c_el: f64,
}

impl LeakSolve {
    /// The rod pressure the force balance gives for the head pressure `ph`, Pa.
    #[inline(always)]
    pub fn rod_pa(&self, ph: f64) -> f64 {
        (self.ah * ph - self.load) / self.ar
    }

    /// The rod continuity residual `g` at the head pressure `ph` (valve outflow minus
    /// `AR Va + Qil - Qel_rod`, m^3/s) and its slope `dg/dPH`. The valve branch is chosen by
    /// selects, so the bank's lanes vectorise (a negation is exact: `(-f) x` is `-(f x)`).
    #[inline(always)]
    pub fn residual(&self, ph: f64) -> (f64, f64) {
        let (e, f, a) = (self.extend, self.fnum, self.a);
        let (ah, ar, p_tr, pa) = (self.ah, self.ar, self.p_tr, self.ambient);
        let (c_il, c_el) = (self.c_il, self.c_el);
        let pr = self.rod_pa(ph);
        let dp_head = if e { self.ps - ph } else { ph - self.pl };
        let dp_rod = if e { pr - self.pl } else { self.ps - pr };
        let qh = f * flow_sqrt(dp_head, p_tr);
        let dqh = (if e { -f } else { f }) * flow_sqrt_slope(dp_head, p_tr);
        let qr = f * flow_sqrt(dp_rod, p_tr);
        let af = a * f;
        let dqr = (if e { af } else { -af }) * flow_sqrt_slope(dp_rod, p_tr);
        let qil = c_il * (ph - pr);
        let va = (qh - qil - c_el * (ph - pa)) / ah;
        // rod continuity: valve outflow = AR*Va + Qil - Qel_rod
        let g = qr - (ar * va + qil - c_el * (pr - pa));
        let dqil = c_il * (1.0 - a);
        let dva = (dqh - dqil - c_el) / ah;
        let dg = dqr - (ar * dva + dqil - c_el * a);
        (g, dg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scalar tick's branch and the lanes' select give the Coulomb terms with the same
    /// bits at every sign of the velocity (the signed zeros, NaN and the infinities
    /// included) and for every coefficient that is a number, of either sign and infinite
    /// too: the bank's lanes and the scalar model stay bit for bit alike. (A coefficient
    /// that is not a number may keep or flip its sign bit under the two; the Coulomb force
    /// is checked to be finite and at least zero, and its fault factor is 1 + m.)
    #[test]
    fn the_branched_coulomb_terms_have_the_bits_of_the_select() {
        let inv = [[-3.1e-4, 2.7e-4], [1.9e-4, -5.3e-4]];
        let velocities = [0.12, -0.12, 0.0, -0.0, 1e-300, -1e-300, f64::NAN];
        for fc in [450.0, -450.0, 0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY] {
            for v in velocities
                .into_iter()
                .chain([f64::INFINITY, f64::NEG_INFINITY])
            {
                let t = LoadTerms {
                    static_n: 0.0,
                    viscous_n_s_per_m: 0.0,
                    coulomb_n: fc,
                    velocity_m_s: v,
                    effective_n: 0.0,
                };
                let (a, b) = (coulomb_terms(&inv, &t), coulomb_terms_branched(&inv, &t));
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits()),
                    (b.0.to_bits(), b.1.to_bits()),
                    "Fc {fc} N, v {v} m/s: select {a:?}, branch {b:?}"
                );
            }
        }
    }
}
