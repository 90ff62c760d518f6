//! One compressible chamber with the rod side at supply (seed 003, spec sections 2.2-2.3): the
//! piston side `P1` is the only pressure state; the rod (annulus) side is held at the supply
//! pressure (`P2 = Ps`, a regenerative circuit). Valve 1 feeds the piston side from supply,
//! valve 2 drains it to the reservoir, each through the paper's empirical flow fit (Eq. 1, 2,
//! 9, 10) scaled by its poppet opening `Kvout`:
//!
//! ```text
//! Q_v1 = Kvout1 * (a1 N1 + b1) * pw(Ps - P1, c1 + d1 N2)      (bar, L/min; Eq. 9)
//! Q_R  = Kvout2 * (a2 N2 + b2) * pw(P1 - Pt, c2 + d2 N1)      (Eq. 10)
//! dP1/dt = beta_e / V1 * (Q_v1 - Q_R - A1 va - Q_il - Q_el)     (Eq. 7, 8)
//! V1 = V0 + A1 (Xa - stroke/2)
//! ```
//!
//! `pw(dP, n) = sign(dP) |dP|^n`, regularised below `p_lin` by the straight line through 0
//! and `pw(p_lin)` (its slope at 0 is infinite otherwise). Leakage (zero in the paper):
//! `Q_il = c_il (P1 - Ps)` to the rod side, `Q_el = c_el (P1 - p_amb)` out.

/// Pa per bar.
pub const PA_PER_BAR: f64 = 1e5;
/// m^3/s per L/min.
pub const M3_S_PER_L_MIN: f64 = 1.0 / 60_000.0;

/// One fitted flow path (fully open), `Q = k * pw(dP, n)` in bar and L/min.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowFit {
    /// Coefficient, (L/min)/bar^n.
    pub k: f64,
    /// Exponent.
    pub n: f64,
    /// Regularisation pressure, bar.
    pub p_lin_bar: f64,
    /// Slope of the straight line below `p_lin`, (L/min)/bar.
    slope: f64,
}

impl FlowFit {
    /// The fit `k pw(dP, n)` regularised below `p_lin_pa`.
    pub fn new(k: f64, n: f64, p_lin_pa: f64) -> Self {
        let p_lin_bar = p_lin_pa / PA_PER_BAR;
        FlowFit {
            k,
            n,
            p_lin_bar,
            slope: k * p_lin_bar.powf(n) / p_lin_bar,
        }
    }

    /// The flow through the fully open path at a pressure drop `dp_pa` (signed), m^3/s.
    #[inline(always)]
    pub fn flow_m3_s(&self, dp_pa: f64) -> f64 {
        let dp = dp_pa / PA_PER_BAR;
        let q = if dp.abs() < self.p_lin_bar {
            self.slope * dp
        } else {
            let m = self.k * dp.abs().powf(self.n);
            if dp < 0.0 {
                -m
            } else {
                m
            }
        };
        q * M3_S_PER_L_MIN
    }
}

/// The chamber's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneChamber {
    /// Extension path (valve 1, supply to piston side).
    pub ext: FlowFit,
    /// Retraction path (valve 2, piston side to reservoir).
    pub ret: FlowFit,
    /// Piston area A1, m^2.
    pub a1_m2: f64,
    /// Rod-side area A2, m^2.
    pub a2_m2: f64,
    /// Volume at mid-stroke V0, m^3.
    pub v0_m3: f64,
    /// Half the stroke, m.
    pub half_stroke_m: f64,
    /// Effective bulk modulus, Pa.
    pub beta_pa: f64,
    /// Cross-piston leakage to the rod side, m^3/(s Pa).
    pub c_il: f64,
    /// External leakage, m^3/(s Pa).
    pub c_el: f64,
    /// Ambient pressure (external leakage, the rod's cross-section), Pa.
    pub ambient_pa: f64,
    /// Lowest `P1`, Pa.
    pub floor_pa: f64,
}

/// The pressures a step sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supply {
    /// Supply pressure (the rod side), Pa.
    pub ps_pa: f64,
    /// Reservoir pressure, Pa.
    pub pt_pa: f64,
}

impl OneChamber {
    /// The two valve flows `(Q_v1, Q_R)` at openings `kv1`, `kv2`, m^3/s.
    #[inline(always)]
    pub fn valve_flows(&self, p1: f64, kv1: f64, kv2: f64, s: &Supply) -> (f64, f64) {
        (
            kv1 * self.ext.flow_m3_s(s.ps_pa - p1),
            kv2 * self.ret.flow_m3_s(p1 - s.pt_pa),
        )
    }

    /// `dP1/dt` at position `xa_m` (from full retraction), piston velocity `va` (0 when stuck).
    #[inline(always)]
    pub fn dp1_dt(&self, p1: f64, xa_m: f64, va: f64, kv1: f64, kv2: f64, s: &Supply) -> f64 {
        let (q1, qr) = self.valve_flows(p1, kv1, kv2, s);
        let v1 = self.v0_m3 + self.a1_m2 * (xa_m - self.half_stroke_m);
        let leak = self.c_il * (p1 - s.ps_pa) + self.c_el * (p1 - self.ambient_pa);
        self.beta_pa / v1 * (q1 - qr - self.a1_m2 * va - leak)
    }

    /// The hydraulic force on the piston, `P1 A1 - Ps A2 - p_amb (A1 - A2)`, N (the absolute
    /// form of the paper's gauge Eq. 5).
    #[inline(always)]
    pub fn force_n(&self, p1: f64, s: &Supply) -> f64 {
        p1 * self.a1_m2 - s.ps_pa * self.a2_m2 - self.ambient_pa * (self.a1_m2 - self.a2_m2)
    }

    /// The `P1` at which the hydraulic force balances `f_n`, Pa.
    pub fn p1_for_force(&self, f_n: f64, s: &Supply) -> f64 {
        (f_n + s.ps_pa * self.a2_m2 + self.ambient_pa * (self.a1_m2 - self.a2_m2)) / self.a1_m2
    }
}
