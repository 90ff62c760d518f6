//! The laminar/turbulent orifice of Borutzky, Barnard and Thoma (2002) and the two chambers of
//! a symmetric cylinder fed by a critically lapped 4-way spool (seed 001, spec
//! `001-rudder-servo.md` sections 2.2 and 2.3; the paper's Eq. 2-5 and 11).
//!
//! ```text
//! u_t       = nu Rt / (4 cturb w)                                      [m/s]
//! Q_B(dP,a) = sign(dP) cturb w a ( sqrt(2|dP|/rho + u_t^2) - u_t )     [m^3/s]
//!           = sign(dP) cturb w a s / ( sqrt(s + u_t^2) + u_t ),  s = 2|dP|/rho
//! ```
//!
//! The second form is the one evaluated: the printed difference loses digits for
//! `|dP| << dP_tr = rho u_t^2 / 2` (spec R0). Laminar limit `4 cturb^2 w^2 a dP / (rho nu Rt)`,
//! turbulent limit `cturb w a sqrt(2|dP|/rho)`; `Q_B` is odd, smooth and monotone in `dP`.
//! Unlike [`super::super::orifice::flow_sqrt`] the transition is physical (the viscosity `nu`
//! enters only through `u_t`), so no numerical floor is added.
//!
//! Routing (two lands open, two closed, spec 2.2): `xv > 0` supply to chamber 1 and chamber 2
//! to return; `xv < 0` chamber 1 to return and supply to chamber 2. Every land leaks through
//! a laminar conductance `g_leak`, open or closed.

/// The orifice law of one metering land, per unit opening.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BorutzkyOrifice {
    /// `cturb * w`, m.
    cw_m: f64,
    /// Transition velocity `u_t`, m/s.
    u_t_m_s: f64,
    /// `u_t^2`, m^2/s^2.
    u_t2: f64,
    /// `2 / rho`, m^3/kg.
    two_over_rho: f64,
}

impl BorutzkyOrifice {
    /// The law of a land with discharge coefficient `cturb`, area gradient `w_m` (m^2 of
    /// opening per m of spool), transition Reynolds number `rt`, fluid density `rho_kg_m3` and
    /// kinematic viscosity `nu_m2_s`.
    pub fn new(cturb: f64, w_m: f64, rt: f64, rho_kg_m3: f64, nu_m2_s: f64) -> Self {
        let u_t = nu_m2_s * rt / (4.0 * cturb * w_m);
        BorutzkyOrifice {
            cw_m: cturb * w_m,
            u_t_m_s: u_t,
            u_t2: u_t * u_t,
            two_over_rho: 2.0 / rho_kg_m3,
        }
    }

    /// The transition velocity `u_t = nu Rt / (4 cturb w)`, m/s.
    pub fn transition_velocity_m_s(&self) -> f64 {
        self.u_t_m_s
    }

    /// The transition pressure drop `dP_tr = rho u_t^2 / 2`, Pa.
    pub fn transition_pa(&self) -> f64 {
        self.u_t2 / self.two_over_rho
    }

    /// Flow `Q_B(dP, a)` through a land of opening `a_m >= 0` with pressure drop `dp_pa`
    /// (positive: flow in the direction of the drop), m^3/s.
    #[inline(always)]
    pub fn flow(&self, dp_pa: f64, a_m: f64) -> f64 {
        let s = self.two_over_rho * dp_pa.abs();
        let q = self.cw_m * a_m * s / ((s + self.u_t2).sqrt() + self.u_t_m_s);
        if dp_pa < 0.0 {
            -q
        } else {
            q
        }
    }

    /// The laminar asymptote `4 cturb^2 w^2 a dP / (rho nu Rt)` = `cturb w a dP / (rho u_t)`.
    pub fn laminar_flow(&self, dp_pa: f64, a_m: f64) -> f64 {
        self.cw_m * a_m * self.two_over_rho * dp_pa / (2.0 * self.u_t_m_s)
    }

    /// The turbulent asymptote `cturb w a sqrt(2|dP|/rho) sign(dP)`.
    pub fn turbulent_flow(&self, dp_pa: f64, a_m: f64) -> f64 {
        let q = self.cw_m * a_m * (self.two_over_rho * dp_pa.abs()).sqrt();
        if dp_pa < 0.0 {
            -q
        } else {
            q
        }
    }

    /// The paper's printed form (Eq. 2-5 with the root fixed), for comparison only: it loses
    /// digits for small `|dP|`.
    pub fn flow_difference_form(&self, dp_pa: f64, a_m: f64) -> f64 {
        let q =
            self.cw_m * a_m * ((self.two_over_rho * dp_pa.abs() + self.u_t2).sqrt() - self.u_t_m_s);
        if dp_pa < 0.0 {
            -q
        } else {
            q
        }
    }
}

/// The valve flows into the two chambers for spool displacement `xv_m` (signed): `(Q1, Q2)`,
/// m^3/s, positive into the chamber; land leakage `g_leak` (m^3/(s Pa)) on all four lands.
/// `gain` scales the open lands (a clogging fault; 1 = healthy).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn chamber_flows(
    orifice: &BorutzkyOrifice,
    xv_m: f64,
    gain: f64,
    g_leak: f64,
    ps: f64,
    pr: f64,
    p1: f64,
    p2: f64,
) -> (f64, f64) {
    let a = xv_m.abs() * gain;
    let (mut q1, mut q2) = if xv_m > 0.0 {
        (orifice.flow(ps - p1, a), -orifice.flow(p2 - pr, a))
    } else if xv_m < 0.0 {
        (-orifice.flow(p1 - pr, a), orifice.flow(ps - p2, a))
    } else {
        (0.0, 0.0)
    };
    q1 += g_leak * ((ps - p1) - (p1 - pr));
    q2 += g_leak * ((ps - p2) - (p2 - pr));
    (q1, q2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ld4() -> BorutzkyOrifice {
        BorutzkyOrifice::new(0.61, 2.8e-4, 9.33, 1000.57, 1.14e-5)
    }

    #[test]
    fn transition_pressure_is_the_specs() {
        // spec 2.2: 12.13 Pa for LD-4 at w = 2.8e-4; 380 Pa at w = 5e-5
        assert!((ld4().transition_pa() - 12.13).abs() < 0.01);
        let o = BorutzkyOrifice::new(0.61, 5e-5, 9.33, 1000.57, 1.14e-5);
        assert!(
            (o.transition_pa() - 380.0).abs() < 1.0,
            "{}",
            o.transition_pa()
        );
    }

    #[test]
    fn odd_zero_at_zero_and_monotone() {
        let o = ld4();
        assert_eq!(o.flow(0.0, 2e-3), 0.0);
        let mut last = f64::NEG_INFINITY;
        for i in -200..=200 {
            let dp = (i as f64 / 20.0).powi(7);
            let q = o.flow(dp, 2e-3);
            assert_eq!(q, -o.flow(-dp, 2e-3));
            assert!(q >= last, "monotone at {dp}");
            last = q;
        }
    }
}
