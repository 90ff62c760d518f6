//! A rigid piston with viscous damping and Karnopp-style stick/slip Coulomb friction resolved
//! per integration substep, and inelastic end stops (seed 003, spec section 2.4, Eq. 3-5, 12):
//!
//! ```text
//! M va' = fa - Ca va - f,   fa = the hydraulic force - FL
//! ```
//!
//! Per substep `[t, t + h]`, exactly as the spec's rule:
//! 1. At the start a stuck piston with `|fa| > F_s` breaks away (slipping, `s = sign(fa)`);
//!    a slipping piston with `va != 0` takes `s = sign(va)`.
//! 2. The substep is integrated with that state held: slipping, `f = F_c s` at every stage;
//!    stuck, `xa` and `va` frozen (and `va = 0` in the chamber equation).
//! 3. At the end a slipping piston whose velocity reversed (`va s <= 0`) or fell below
//!    `v_eps` sticks (`va = 0`) if `|fa| <= F_s` with the new pressure; else it slips on.
//! 4. Then the stops: past a limit, `xa` is clamped to it and a velocity into it set to 0.
//!
//! The paper has one friction force `fd` (static = kinetic); `F_s` is `friction.static_n`,
//! `F_c` is `friction.coulomb_n`.

/// The piston's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KarnoppPiston {
    /// Moving mass, kg.
    pub mass_kg: f64,
    /// Viscous damping Ca, N s/m.
    pub damping_n_s_per_m: f64,
    /// Kinetic friction F_c, N.
    pub coulomb_n: f64,
    /// Breakaway (and sticking) friction F_s, N.
    pub static_n: f64,
    /// Velocity below which a slipping piston may stick, m/s.
    pub v_eps_m_s: f64,
    /// Full stroke, m (stops at 0 and here).
    pub stroke_m: f64,
}

/// Stuck, or slipping with a sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Held by friction: `xa`, `va` frozen.
    Stuck,
    /// Slipping; friction `F_c * sign` opposes.
    Slipping(i8),
}

impl KarnoppPiston {
    /// Step 1: the motion for the coming substep from the present one, the velocity and the
    /// force `fa` at the substep start (`friction` scales both friction forces).
    #[inline(always)]
    pub fn start(&self, m: Motion, va: f64, fa: f64, friction: f64) -> Motion {
        match m {
            Motion::Stuck if fa.abs() > self.static_n * friction => {
                Motion::Slipping(if fa > 0.0 { 1 } else { -1 })
            }
            Motion::Slipping(_) if va > 0.0 => Motion::Slipping(1),
            Motion::Slipping(_) if va < 0.0 => Motion::Slipping(-1),
            m => m,
        }
    }

    /// `va'` while slipping with `sign`, m/s^2.
    #[inline(always)]
    pub fn accel(&self, va: f64, fa: f64, sign: i8, friction: f64) -> f64 {
        (fa - friction * (self.damping_n_s_per_m * va + self.coulomb_n * sign as f64))
            / self.mass_kg
    }

    /// Steps 3 and 4 at the substep end: sticking, then the stops. `fa` is the force with the
    /// new pressure. Returns the motion for the next substep and writes `va`, `xa`.
    #[inline(always)]
    pub fn end(&self, m: Motion, va: &mut f64, xa: &mut f64, fa: f64, friction: f64) -> Motion {
        let mut next = m;
        if let Motion::Slipping(s) = m {
            if (*va * s as f64 <= 0.0 || va.abs() < self.v_eps_m_s)
                && fa.abs() <= self.static_n * friction
            {
                next = Motion::Stuck;
                *va = 0.0;
            }
        }
        if *xa < 0.0 {
            *xa = 0.0;
            *va = va.max(0.0);
        } else if *xa > self.stroke_m {
            *xa = self.stroke_m;
            *va = va.min(0.0);
        }
        next
    }
}
