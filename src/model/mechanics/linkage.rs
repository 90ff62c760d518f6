//! The lever linkage of the hydro-mechanical rudder servo and the three masses it closes the
//! loop around (seed 001, spec `001-rudder-servo.md` sections 2.1 and 2.4; the paper's Eq. 1,
//! 6-10, 12-17).
//!
//! ```text
//! xv    = clamp( ki*xin - kf*y , -xmax, +xmax )      y   = xm (surface) | x0 - xb (rod_relative)
//!                                                    xin = xi (structure) | xi - xb (body)
//! F_fr  = Fc tanh(slope (v0 - vb)) + dv (v0 - vb)
//! F_col = -Kc (xr - lo) - dc min(vr, 0)  (xr < lo),  -Kc (xr - hi) - dc max(vr, 0)  (xr > hi)
//! Mp v0' = Ap PL - Km (x0 - xm) - dm (v0 - vm) - F_fr + F_col
//! Mb vb' = -Ap PL - Kb xb - db vb + F_fr - F_col
//! M  vm' = Km (x0 - xm) + dm (v0 - vm) - d0 vm - F_ext
//! ```
//!
//! Coordinates from the neutral (centred) rest position, positive extending; `xr = x0 - xb`
//! is the rod stroke relative to the body, the stops at `lo`, `hi` (default `-stroke/2`,
//! `+stroke/2`). The spool is massless and follows the levers at once.

use serde::{Deserialize, Serialize};

/// Where the feedback levers take the output from (spec 8.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackFrom {
    /// The rod relative to the cylinder body, `y = x0 - xb` (the stable default).
    #[default]
    RodRelative,
    /// The surface, `y = xm`, as Eq. 14 prints it (unstable with fast valves on the printed
    /// structure).
    Surface,
}

impl FeedbackFrom {
    /// The configuration name.
    pub fn as_str(self) -> &'static str {
        match self {
            FeedbackFrom::RodRelative => "rod_relative",
            FeedbackFrom::Surface => "surface",
        }
    }
}

/// What the input lever is referenced to (spec 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputReference {
    /// The aircraft structure: `xin = xi` (the default).
    #[default]
    Structure,
    /// The cylinder body: `xin = xi - xb`.
    Body,
}

impl InputReference {
    /// The configuration name.
    pub fn as_str(self) -> &'static str {
        match self {
            InputReference::Structure => "structure",
            InputReference::Body => "body",
        }
    }
}

/// How the actuator is commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkageCommand {
    /// `PlantInputs::lever_input_m` is the input-lever displacement `xi` (the loop closed by
    /// the levers).
    #[default]
    Lever,
    /// Test mode (spec R1): `PlantInputs::lever_input_m` is the spool displacement `xv`
    /// itself, clamped to `±xmax`; no feedback.
    Spool,
}

impl LinkageCommand {
    /// The configuration name.
    pub fn as_str(self) -> &'static str {
        match self {
            LinkageCommand::Lever => "lever",
            LinkageCommand::Spool => "spool",
        }
    }
}

/// The lever linkage: input and feedback ratios, saturation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Linkage {
    /// Input lever ratio ki (Eq. 16).
    pub ki: f64,
    /// Feedback lever ratio kf (Eq. 17).
    pub kf: f64,
    /// The feedback point.
    pub feedback_from: FeedbackFrom,
    /// The input lever's reference.
    pub input_reference: InputReference,
    /// The command mode.
    pub command: LinkageCommand,
    /// Spool saturation xmax, m.
    pub xv_max_m: f64,
}

impl Linkage {
    /// The spool displacement for command `u_m` (lever `xi`, or the spool in test mode) with
    /// the body at `xb`, the rod stroke `xr` and the surface at `xm` (all from neutral), m.
    #[inline(always)]
    pub fn spool_m(&self, u_m: f64, xb: f64, xr: f64, xm: f64) -> f64 {
        let raw = match self.command {
            LinkageCommand::Spool => u_m,
            LinkageCommand::Lever => {
                let xin = match self.input_reference {
                    InputReference::Structure => u_m,
                    InputReference::Body => u_m - xb,
                };
                let y = match self.feedback_from {
                    FeedbackFrom::RodRelative => xr,
                    FeedbackFrom::Surface => xm,
                };
                self.ki * xin - self.kf * y
            }
        };
        raw.clamp(-self.xv_max_m, self.xv_max_m)
    }

    /// The static lever gain `xm / xi = ki / kf` (the surface's steady position per metre of
    /// input), -.
    pub fn static_gain(&self) -> f64 {
        self.ki / self.kf
    }
}

/// The three masses, friction and stops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThreeMass {
    /// Piston area Ap, m^2.
    pub area_m2: f64,
    /// Piston mass Mp, kg.
    pub piston_mass_kg: f64,
    /// Body mass Mb, kg.
    pub body_mass_kg: f64,
    /// Surface mass M, kg.
    pub surface_mass_kg: f64,
    /// Mount stiffness Kb, N/m.
    pub mount_stiffness_n_per_m: f64,
    /// Mount damping db, N s/m.
    pub mount_damping_n_s_per_m: f64,
    /// Connection stiffness Km, N/m.
    pub link_stiffness_n_per_m: f64,
    /// Connection damping dm, N s/m.
    pub link_damping_n_s_per_m: f64,
    /// Surface ground damping d0, N s/m.
    pub ground_damping_n_s_per_m: f64,
    /// Coulomb level of the tanh friction Fc, N.
    pub coulomb_n: f64,
    /// Slope of the tanh argument, s/m.
    pub tanh_slope_s_per_m: f64,
    /// Viscous friction dv, N s/m.
    pub viscous_n_s_per_m: f64,
    /// Stop stiffness Kc, N/m.
    pub stop_stiffness_n_per_m: f64,
    /// Stop damping dc, N s/m (only moving into the stop).
    pub stop_damping_n_s_per_m: f64,
    /// Lower stop (rod stroke from neutral), m.
    pub stop_lower_m: f64,
    /// Upper stop, m.
    pub stop_upper_m: f64,
}

/// The positions and velocities of the three masses, from neutral.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MassState {
    /// Piston x0, m.
    pub x0: f64,
    /// Piston v0, m/s.
    pub v0: f64,
    /// Body xb, m.
    pub xb: f64,
    /// Body vb, m/s.
    pub vb: f64,
    /// Surface xm, m.
    pub xm: f64,
    /// Surface vm, m/s.
    pub vm: f64,
}

impl ThreeMass {
    /// Friction between piston and body at relative velocity `vr` with friction factor
    /// `ff` (1 = healthy), N.
    #[inline(always)]
    pub fn friction_n(&self, vr: f64, ff: f64) -> f64 {
        ff * (self.coulomb_n * (self.tanh_slope_s_per_m * vr).tanh() + self.viscous_n_s_per_m * vr)
    }

    /// The stop force on the piston (positive extends) at rod stroke `xr`, speed `vr`, N.
    #[inline(always)]
    pub fn stop_force_n(&self, xr: f64, vr: f64) -> f64 {
        if xr < self.stop_lower_m {
            -self.stop_stiffness_n_per_m * (xr - self.stop_lower_m)
                - self.stop_damping_n_s_per_m * vr.min(0.0)
        } else if xr > self.stop_upper_m {
            -self.stop_stiffness_n_per_m * (xr - self.stop_upper_m)
                - self.stop_damping_n_s_per_m * vr.max(0.0)
        } else {
            0.0
        }
    }

    /// Accelerations `(v0', vb', vm')` with load pressure `pl_pa`, external surface load
    /// `f_ext_n` (positive opposes extension) and friction factor `ff`, m/s^2.
    #[inline(always)]
    pub fn accelerations(&self, s: &MassState, pl_pa: f64, f_ext_n: f64, ff: f64) -> [f64; 3] {
        let (xr, vr) = (s.x0 - s.xb, s.v0 - s.vb);
        let f_fr = self.friction_n(vr, ff);
        let f_col = self.stop_force_n(xr, vr);
        let f_hyd = self.area_m2 * pl_pa;
        let f_link = self.link_stiffness_n_per_m * (s.x0 - s.xm)
            + self.link_damping_n_s_per_m * (s.v0 - s.vm);
        let a0 = (f_hyd - f_link - f_fr + f_col) / self.piston_mass_kg;
        let ab =
            (-f_hyd - self.mount_stiffness_n_per_m * s.xb - self.mount_damping_n_s_per_m * s.vb
                + f_fr
                - f_col)
                / self.body_mass_kg;
        let am = (f_link - self.ground_damping_n_s_per_m * s.vm - f_ext_n) / self.surface_mass_kg;
        [a0, ab, am]
    }

    /// The quasi-static deflections of the simplified model (spec 4) at surface speed `v`
    /// with external load `f_ext_n`: `(xb, x0 - xm)`, m.
    pub fn quasi_static_m(&self, v: f64, f_ext_n: f64) -> (f64, f64) {
        let f = f_ext_n + self.ground_damping_n_s_per_m * v;
        (
            -f / self.mount_stiffness_n_per_m,
            f / self.link_stiffness_n_per_m,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linkage(fb: FeedbackFrom) -> Linkage {
        Linkage {
            ki: 0.2591,
            kf: 2.496,
            feedback_from: fb,
            input_reference: InputReference::Structure,
            command: LinkageCommand::Lever,
            xv_max_m: 2e-3,
        }
    }

    #[test]
    fn spool_follows_input_minus_feedback_and_saturates() {
        let l = linkage(FeedbackFrom::RodRelative);
        assert!((l.spool_m(0.001, 0.0, 0.0, 0.0) - 0.2591e-3).abs() < 1e-15);
        assert_eq!(l.spool_m(1.0, 0.0, 0.0, 0.0), 2e-3);
        assert_eq!(l.spool_m(-1.0, 0.0, 0.0, 0.0), -2e-3);
        // rod_relative reads xr, not the surface
        assert_eq!(l.spool_m(0.0, 0.0, 1e-4, 5.0), -2.496e-4);
        let s = linkage(FeedbackFrom::Surface);
        assert_eq!(s.spool_m(0.0, 0.0, 5.0, 1e-4), -2.496e-4);
        // the null: xi = (kf/ki) y closes the spool
        let y = 0.01;
        assert!(l.spool_m(l.kf / l.ki * y, 0.0, y, y).abs() < 1e-15);
    }
}
