//! The rigid piston: one moving mass `M` (piston, rod and linkage) between two inelastic end
//! stops, with viscous friction `B`, Coulomb friction `Fc` with breakaway `F_static`, and an
//! external load `L` (positive opposes extension).
//!
//! * Force balance: `F = PH AH - PR AR - p_amb (AH - AR) - L - B Va`. Pressures are absolute:
//!   the ambient pressure on the rod's cross-section pushes the rod in, so it joins the load
//!   ([`ambient_force_n`]).
//! * Friction: a hybrid stick-slip model (Karnopp in spirit, with a zero-width velocity band).
//!   The motion mode (stuck, or sliding in a direction) is held over a step, so the Coulomb
//!   force is `Fc * direction` inside it; at the step boundary ([`RigidPiston::events`]) a
//!   velocity that reaches or crosses zero sticks, and a stuck piston breaks away when the net
//!   force exceeds `static_n`. Mode changes are thus located to within one step, which is why
//!   the error is first order near stick events and of the integrator's order between.
//!   Sticking needs friction that can hold: with `Fc = 0` and `static_n = 0` (viscous only) a
//!   zero crossing is no event and the piston is never stuck off the stops.
//! * End stops: inelastic. At `Xa = 0` or `Xa = Xmax` a velocity into the stop is set to zero.
//!
//! In the stiff model the piston owns the [`VA`] and [`XA`] slice of the actuator's
//! [`StateVec`] and adds `dVa/dt = (F - Fc dir)/M`, `dXa/dt = Va` for the hydraulic force it is
//! handed. In the simplified model the piston is massless (the algebraic hydraulics set its
//! velocity): it supplies the effective load, with the previous tick's friction by default
//! ([`RigidPiston::effective_load_n`]), and stops at the ends ([`RigidPiston::advance`]).

use super::super::hydraulics::algebraic::LoadTerms;
use super::super::ode::{StateVec, VA, XA};
use super::super::{sign0, FrictionCompensation, Params, PlantFaults};

/// The ambient pressure's force on the rod's cross-section, `p_amb (AH - AR)`, N (spec
/// section 3): with absolute chamber pressures, the outside of the rod end sees ambient over
/// the rod's cross-section `AH - AR`, which pushes the rod in. It joins the external load.
pub fn ambient_force_n(p: &Params) -> f64 {
    p.ambient_pa * (p.area_head_m2 - p.area_rod_m2)
}

/// Motion mode of the piston's friction model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// At rest, held by static friction (or a stop).
    Stuck,
    /// Sliding; the value is the direction (+1 or -1) the Coulomb force opposes.
    Sliding(f64),
}

/// The rigid piston's parameters and its friction mode (its only state outside the ODE
/// vector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidPiston {
    stroke_m: f64,
    mass_kg: f64,
    viscous_n_s_per_m: f64,
    coulomb_n: f64,
    static_n: f64,
    ambient_force_n: f64,
    friction_compensation: FrictionCompensation,
    mode: Mode,
}

/// The piston over one step: its constants with the step's load and friction fault folded in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PistonStep {
    xmax: f64,
    inv_m: f64,
    b: f64,
    fc: f64,
    /// External load plus the ambient force on the rod, `L + p_amb (AH - AR)`, N.
    pub load: f64,
    /// Breakaway friction of the step (friction fault applied), N.
    pub static_n: f64,
    /// Friction that can hold the piston at rest: with viscous friction only, a velocity zero
    /// crossing is an ordinary point of a smooth trajectory, not a stick event.
    can_stick: bool,
}

impl RigidPiston {
    /// The piston of `p`, stuck.
    pub fn new(p: &Params) -> Self {
        RigidPiston {
            stroke_m: p.stroke_m,
            mass_kg: p.mass_kg,
            viscous_n_s_per_m: p.viscous_n_s_per_m,
            coulomb_n: p.coulomb_n,
            static_n: p.static_n,
            ambient_force_n: ambient_force_n(p),
            friction_compensation: p.friction_compensation,
            mode: Mode::Stuck,
        }
    }

    /// The stroke Xmax, m.
    pub fn stroke_m(&self) -> f64 {
        self.stroke_m
    }

    /// The friction mode at the last step boundary.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// At rest and stuck.
    pub fn reset(&mut self) {
        self.mode = Mode::Stuck;
    }

    /// `position_m` within the stroke.
    #[inline(always)]
    pub fn clamp_position(&self, position_m: f64) -> f64 {
        position_m.clamp(0.0, self.stroke_m)
    }

    /// The external load plus the ambient force on the rod, N.
    #[inline(always)]
    pub fn external_load_n(&self, load_n: f64) -> f64 {
        load_n + self.ambient_force_n
    }

    /// Massless form: the effective load the algebraic pressures are solved for, N: the
    /// external load, the ambient force on the rod and, with
    /// [`FrictionCompensation::PreviousVelocity`], the friction at the previous tick's
    /// velocity `v_prev_m_s`.
    #[inline(always)]
    pub fn effective_load_n(&self, load_n: f64, v_prev_m_s: f64, f: &PlantFaults) -> f64 {
        load_n
            + self.ambient_force_n
            + match self.friction_compensation {
                FrictionCompensation::PreviousVelocity => {
                    let v = v_prev_m_s;
                    let friction = self.viscous_n_s_per_m * v + self.coulomb_n * sign0(v);
                    // a healthy factor of 1 changes no bit: one multiplication fewer on the
                    // tick's critical path (the previous velocity feeds the next pressures)
                    if f.friction_factor == 1.0 {
                        friction
                    } else {
                        f.friction_factor * friction
                    }
                }
                FrictionCompensation::Paper => 0.0,
            }
    }

    /// Massless form: the load the algebraic pressures are solved for, in terms
    /// ([`LoadTerms`]): the external load and the ambient force on the rod, and with
    /// [`FrictionCompensation::PreviousVelocity`] the friction coefficients (fault factor
    /// applied) at the previous tick's velocity `v_prev_m_s`; the whole of it is
    /// [`RigidPiston::effective_load_n`].
    #[inline(always)]
    pub fn load_terms(&self, load_n: f64, v_prev_m_s: f64, f: &PlantFaults) -> LoadTerms {
        // without the friction term the velocity is not read (0: a non-finite one cannot
        // reach the pressures through the zero coefficients, as it could not before)
        let (viscous, coulomb, velocity) = match self.friction_compensation {
            FrictionCompensation::PreviousVelocity => (
                f.friction_factor * self.viscous_n_s_per_m,
                f.friction_factor * self.coulomb_n,
                v_prev_m_s,
            ),
            FrictionCompensation::Paper => (0.0, 0.0, 0.0),
        };
        LoadTerms {
            static_n: load_n + self.ambient_force_n,
            viscous_n_s_per_m: viscous,
            coulomb_n: coulomb,
            velocity_m_s: velocity,
            effective_n: self.effective_load_n(load_n, v_prev_m_s, f),
        }
    }

    /// Massless form: moves from `position_m` at `velocity_m_s` for `dt_s`, stopping at the
    /// ends. Returns the position, whether the piston was driven into a stop (its velocity is
    /// then zero: an inelastic stop), and the stop flags `(at_retract, at_extend)`.
    #[inline(always)]
    pub fn advance(
        &self,
        position_m: f64,
        velocity_m_s: f64,
        dt_s: f64,
    ) -> (f64, bool, bool, bool) {
        let va = velocity_m_s;
        let mut x = position_m + va * dt_s;
        let mut at_extend = false;
        let mut at_retract = false;
        if x >= self.stroke_m {
            x = self.stroke_m;
            at_extend = true;
        } else if x <= 0.0 {
            x = 0.0;
            at_retract = true;
        }
        let stopped = (at_extend && va > 0.0) || (at_retract && va < 0.0);
        (x, stopped, at_retract, at_extend)
    }

    /// Stiff form: the constants of a step with external load `load_n` and `faults`.
    #[inline(always)]
    pub fn step(&self, load_n: f64, f: &PlantFaults) -> PistonStep {
        let fc = self.coulomb_n * f.friction_factor;
        let static_n = self.static_n * f.friction_factor;
        PistonStep {
            xmax: self.stroke_m,
            inv_m: 1.0 / self.mass_kg,
            b: self.viscous_n_s_per_m * f.friction_factor,
            fc,
            load: self.external_load_n(load_n),
            static_n,
            can_stick: fc > 0.0 || static_n > 0.0,
        }
    }

    /// Stiff form: sticks at an event located inside a step (a stop impact or a velocity zero
    /// crossing): the velocity is zero and the piston stuck.
    #[inline(always)]
    pub fn stick(&mut self, s: &mut StateVec) {
        s[VA] = 0.0;
        self.mode = Mode::Stuck;
    }

    /// Stiff form: breaks away in `dir` (+1 or -1) at a breakaway located inside a step.
    #[inline(always)]
    pub fn break_away(&mut self, dir: f64) {
        self.mode = Mode::Sliding(dir);
    }

    /// Stiff form, at a step boundary: the stops, velocity zero crossings (stick) and
    /// breakaway. `force_n` gives the hydraulic force of a state (after any pressure clamp).
    #[inline(always)]
    pub fn events(&mut self, k: &PistonStep, s: &mut StateVec, force_n: impl Fn(&StateVec) -> f64) {
        if s[XA] >= k.xmax {
            s[XA] = k.xmax;
            if s[VA] > 0.0 {
                s[VA] = 0.0;
                self.mode = Mode::Stuck;
            }
        } else if s[XA] <= 0.0 {
            s[XA] = 0.0;
            if s[VA] < 0.0 {
                s[VA] = 0.0;
                self.mode = Mode::Stuck;
            }
        }
        if let Mode::Sliding(dir) = self.mode {
            if s[VA] * dir <= 0.0 {
                if k.can_stick {
                    s[VA] = 0.0;
                    self.mode = Mode::Stuck;
                } else if s[VA] != 0.0 {
                    // the direction only scales the (zero) Coulomb force: keep it current
                    self.mode = Mode::Sliding(-dir);
                }
            }
        }
        if self.mode == Mode::Stuck {
            let f = force_n(s) - k.load;
            if f > k.static_n && s[XA] < k.xmax {
                self.mode = Mode::Sliding(1.0);
            } else if f < -k.static_n && s[XA] > 0.0 {
                self.mode = Mode::Sliding(-1.0);
            } else if !k.can_stick && s[XA] > 0.0 && s[XA] < k.xmax {
                // nothing holds a piston off the stops: it moves with whatever force builds
                // up inside the next step (Coulomb force zero, so the direction is moot)
                self.mode = Mode::Sliding(1.0);
            }
        }
    }
}

impl PistonStep {
    /// Whether friction can hold the piston at rest (a velocity zero crossing is an event).
    #[inline(always)]
    pub fn can_stick(&self) -> bool {
        self.can_stick
    }

    /// The stroke Xmax, m.
    #[inline(always)]
    pub fn stroke_m(&self) -> f64 {
        self.xmax
    }

    /// The rows of `dVa/dt` and `dXa/dt` over the state vector for the linearly implicit
    /// step, given the hydraulic force's gradient `d_force` (zero when stuck: the mode is
    /// held over a step).
    #[inline(always)]
    pub fn jacobian_rows(&self, d_force: &StateVec, mode: Mode) -> [StateVec; 2] {
        match mode {
            Mode::Stuck => [[0.0; 4]; 2],
            Mode::Sliding(_) => [
                [
                    d_force[0] * self.inv_m,
                    d_force[1] * self.inv_m,
                    (d_force[2] - self.b) * self.inv_m,
                    d_force[3] * self.inv_m,
                ],
                [0.0, 0.0, 1.0, 0.0],
            ],
        }
    }

    /// `(dVa/dt, dXa/dt)`, the derivatives of this part's slice, for the state `s`, the
    /// hydraulic force `force_n` and the friction mode held over the step.
    #[inline(always)]
    pub fn derivatives(&self, s: &StateVec, force_n: f64, mode: Mode) -> (f64, f64) {
        match mode {
            Mode::Stuck => (0.0, 0.0),
            Mode::Sliding(dir) => {
                let f = force_n - self.load - self.b * s[VA];
                ((f - self.fc * dir) * self.inv_m, s[VA])
            }
        }
    }
}
