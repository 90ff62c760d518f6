//! `[rudder]`: the hydro-mechanical rudder servo of seed 001 (spec
//! `001-rudder-servo.md` section 5; docs/seed-rudder.md). Its presence makes the actuator that
//! servo; the shared sections keep their meaning (pressures, `cylinder.area_head_m2` = `Ap`,
//! `cylinder.pipe_volume_m3` = the dead volume per chamber, the fluid's density and bulk
//! modulus, `leak.internal_m3_s_pa` = `Cli`, the steps and the integrator,
//! `simulation.friction_compensation` = the simplified form's load feed-through).
//!
//! Two presets fill `linkage.feedback_from` and `valve.area_gradient_m` when the file leaves
//! them out: `default` (rod_relative, 2.8e-4 m) and `paper` (surface as Eq. 14 prints it,
//! 5e-5 m). After resolution the load-time stability check runs (spec 5): a linkage whose
//! linearisation has a growing mode is refused, naming the frequency it would ring at, unless
//! `linkage.allow_unstable = true`; a reference step at which the integrator would amplify a
//! decaying mode is refused.

use serde::{Deserialize, Serialize};

use super::de::{Check, Ctx};
use super::ConfigError;
use crate::model::mechanics::linkage::{
    FeedbackFrom, InputReference, Linkage, LinkageCommand, ThreeMass,
};
use crate::model::rudder::{stability, LeakForm, RudderParams};
use crate::model::{Integrator, Params};

/// The model presets of spec 2.5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RudderPreset {
    /// rod_relative feedback, w = 2.8e-4 m (stable, 0.1 m/s).
    #[default]
    Default,
    /// surface feedback (Eq. 14), w = 5e-5 m: reproduces the paper's qualitative claims.
    Paper,
}

impl RudderPreset {
    /// `(feedback_from, area_gradient_m)` of the preset.
    pub fn values(self) -> (FeedbackFrom, f64) {
        match self {
            RudderPreset::Default => (FeedbackFrom::RodRelative, 2.8e-4),
            RudderPreset::Paper => (FeedbackFrom::Surface, 5e-5),
        }
    }
}

/// `[rudder]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RudderSection {
    /// Preset for the keys left out (`default` when absent).
    pub preset: Option<RudderPreset>,
    /// The simplified form adds the quasi-static deflections of body and connection.
    pub simplified_compliance: bool,
    /// `[rudder.linkage]`.
    pub linkage: LinkageSection,
    /// `[rudder.valve]`.
    pub valve: RudderValveSection,
    /// `[rudder.fluid]`.
    pub fluid: RudderFluidSection,
    /// `[rudder.piston]`.
    pub piston: MassSection,
    /// `[rudder.friction]`.
    pub friction: TanhFrictionSection,
    /// `[rudder.stop]`.
    pub stop: StopSection,
    /// `[rudder.body]`.
    pub body: BodySection,
    /// `[rudder.surface]`.
    pub surface: SurfaceSection,
}

/// `[rudder.linkage]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkageSection {
    /// ki.
    pub ki: f64,
    /// kf.
    pub kf: f64,
    /// The feedback point (the preset's when absent).
    pub feedback_from: Option<FeedbackFrom>,
    /// The input lever's reference.
    pub input_reference: InputReference,
    /// `lever` or the `spool` test mode.
    pub command: LinkageCommand,
    /// Load a linkage the stability check finds unstable.
    pub allow_unstable: bool,
}

/// `[rudder.valve]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RudderValveSection {
    /// xmax, m.
    pub xv_max_m: f64,
    /// w, m (the preset's when absent).
    pub area_gradient_m: Option<f64>,
    /// cturb.
    pub cturb: f64,
    /// Rt.
    pub transition_reynolds: f64,
    /// Gleak.
    pub leak_coefficient: f64,
    /// How Gleak is read.
    pub leak_form: LeakForm,
}

/// `[rudder.fluid]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RudderFluidSection {
    /// nu, m^2/s.
    pub kinematic_viscosity_m2_s: f64,
}

/// `[rudder.piston]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassSection {
    /// Mp, kg.
    pub mass_kg: f64,
}

/// `[rudder.friction]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TanhFrictionSection {
    /// Fc, N.
    pub coulomb_n: f64,
    /// slope, s/m.
    pub tanh_slope_s_per_m: f64,
    /// dv, N s/m.
    pub viscous_n_s_per_m: f64,
}

/// `[rudder.stop]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSection {
    /// Kc, N/m.
    pub stiffness_n_per_m: f64,
    /// dc, N s/m.
    pub damping_n_s_per_m: f64,
    /// Lower stop from neutral, m (`-stroke/2` when absent).
    pub lower_m: Option<f64>,
    /// Upper stop from neutral, m (`+stroke/2` when absent).
    pub upper_m: Option<f64>,
}

/// `[rudder.body]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySection {
    /// Mb, kg.
    pub mass_kg: f64,
    /// Kb, N/m.
    pub mount_stiffness_n_per_m: f64,
    /// db, N s/m.
    pub mount_damping_n_s_per_m: f64,
}

/// `[rudder.surface]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSection {
    /// M, kg.
    pub mass_kg: f64,
    /// Km, N/m.
    pub link_stiffness_n_per_m: f64,
    /// dm, N s/m.
    pub link_damping_n_s_per_m: f64,
    /// d0, N s/m.
    pub ground_damping_n_s_per_m: f64,
}

impl RudderSection {
    /// Checks every rule against the shared parameters `p` and builds the rudder's.
    pub fn resolve(&self, ctx: &Ctx<'_>, p: &Params) -> Result<RudderParams, ConfigError> {
        if p.area_rod_m2 != p.area_head_m2 {
            return Err(ctx.section("cylinder").invalid(
                "area_rod_m2",
                p.area_rod_m2,
                format!(
                    "the rudder servo's cylinder is symmetric: must equal cylinder.area_head_m2 ({})",
                    p.area_head_m2
                ),
            ));
        }
        let (fb_preset, w_preset) = self.preset.unwrap_or_default().values();
        let l = &self.linkage;
        let c = ctx.section("rudder.linkage");
        let linkage = Linkage {
            ki: finite_positive(&c, "ki", l.ki)?,
            kf: finite_positive(&c, "kf", l.kf)?,
            feedback_from: l.feedback_from.unwrap_or(fb_preset),
            input_reference: l.input_reference,
            command: l.command,
            xv_max_m: finite_positive(
                &ctx.section("rudder.valve"),
                "xv_max_m",
                self.valve.xv_max_m,
            )?,
        };
        let v = &self.valve;
        let c = ctx.section("rudder.valve");
        let area_gradient_m =
            finite_positive(&c, "area_gradient_m", v.area_gradient_m.unwrap_or(w_preset))?;
        let cturb = finite_positive(&c, "cturb", v.cturb)?;
        if cturb > 1.0 {
            return Err(c.invalid("cturb", cturb, "must be in (0, 1]"));
        }
        let transition_reynolds =
            finite_positive(&c, "transition_reynolds", v.transition_reynolds)?;
        let leak_coefficient = c.non_negative("leak_coefficient", v.leak_coefficient)?;
        let nu = finite_positive(
            &ctx.section("rudder.fluid"),
            "kinematic_viscosity_m2_s",
            self.fluid.kinematic_viscosity_m2_s,
        )?;
        let mechanics = self.mechanics(ctx, p)?;
        let r = RudderParams {
            linkage,
            mechanics,
            area_gradient_m,
            cturb,
            transition_reynolds,
            leak_coefficient,
            leak_form: v.leak_form,
            kinematic_viscosity_m2_s: nu,
            simplified_compliance: self.simplified_compliance,
        };
        check_stability(ctx, p, &r, l.allow_unstable)?;
        Ok(r)
    }

    fn mechanics(&self, ctx: &Ctx<'_>, p: &Params) -> Result<ThreeMass, ConfigError> {
        let (fr, c) = (&self.friction, ctx.section("rudder.friction"));
        let coulomb_n = c.non_negative("coulomb_n", fr.coulomb_n)?;
        let tanh_slope_s_per_m = finite_positive(&c, "tanh_slope_s_per_m", fr.tanh_slope_s_per_m)?;
        let viscous_n_s_per_m = c.non_negative("viscous_n_s_per_m", fr.viscous_n_s_per_m)?;
        let (st, c) = (&self.stop, ctx.section("rudder.stop"));
        let half = 0.5 * p.stroke_m;
        let stop_lower_m = st.lower_m.unwrap_or(-half);
        let stop_upper_m = st.upper_m.unwrap_or(half);
        if !(stop_lower_m < 0.0 && stop_lower_m >= -half) {
            return Err(c.invalid(
                "lower_m",
                stop_lower_m,
                format!("must be in [-stroke/2, 0) = [{}, 0)", -half),
            ));
        }
        if !(stop_upper_m > 0.0 && stop_upper_m <= half) {
            return Err(c.invalid(
                "upper_m",
                stop_upper_m,
                format!("must be in (0, stroke/2] = (0, {half}]"),
            ));
        }
        let (b, cb) = (&self.body, ctx.section("rudder.body"));
        let (s, cs) = (&self.surface, ctx.section("rudder.surface"));
        Ok(ThreeMass {
            area_m2: p.area_head_m2,
            piston_mass_kg: finite_positive(
                &ctx.section("rudder.piston"),
                "mass_kg",
                self.piston.mass_kg,
            )?,
            body_mass_kg: finite_positive(&cb, "mass_kg", b.mass_kg)?,
            surface_mass_kg: finite_positive(&cs, "mass_kg", s.mass_kg)?,
            mount_stiffness_n_per_m: finite_positive(
                &cb,
                "mount_stiffness_n_per_m",
                b.mount_stiffness_n_per_m,
            )?,
            mount_damping_n_s_per_m: cb
                .non_negative("mount_damping_n_s_per_m", b.mount_damping_n_s_per_m)?,
            link_stiffness_n_per_m: finite_positive(
                &cs,
                "link_stiffness_n_per_m",
                s.link_stiffness_n_per_m,
            )?,
            link_damping_n_s_per_m: cs
                .non_negative("link_damping_n_s_per_m", s.link_damping_n_s_per_m)?,
            ground_damping_n_s_per_m: cs
                .non_negative("ground_damping_n_s_per_m", s.ground_damping_n_s_per_m)?,
            coulomb_n,
            tanh_slope_s_per_m,
            viscous_n_s_per_m,
            stop_stiffness_n_per_m: finite_positive(&c, "stiffness_n_per_m", st.stiffness_n_per_m)?,
            stop_damping_n_s_per_m: c.non_negative("damping_n_s_per_m", st.damping_n_s_per_m)?,
            stop_lower_m,
            stop_upper_m,
        })
    }

    /// The section that resolves to `r` (every key explicit, no preset).
    pub fn of(r: &RudderParams) -> RudderSection {
        let (l, m) = (&r.linkage, &r.mechanics);
        RudderSection {
            preset: None,
            simplified_compliance: r.simplified_compliance,
            linkage: LinkageSection {
                ki: l.ki,
                kf: l.kf,
                feedback_from: Some(l.feedback_from),
                input_reference: l.input_reference,
                command: l.command,
                allow_unstable: true,
            },
            valve: RudderValveSection {
                xv_max_m: l.xv_max_m,
                area_gradient_m: Some(r.area_gradient_m),
                cturb: r.cturb,
                transition_reynolds: r.transition_reynolds,
                leak_coefficient: r.leak_coefficient,
                leak_form: r.leak_form,
            },
            fluid: RudderFluidSection {
                kinematic_viscosity_m2_s: r.kinematic_viscosity_m2_s,
            },
            piston: MassSection {
                mass_kg: m.piston_mass_kg,
            },
            friction: TanhFrictionSection {
                coulomb_n: m.coulomb_n,
                tanh_slope_s_per_m: m.tanh_slope_s_per_m,
                viscous_n_s_per_m: m.viscous_n_s_per_m,
            },
            stop: StopSection {
                stiffness_n_per_m: m.stop_stiffness_n_per_m,
                damping_n_s_per_m: m.stop_damping_n_s_per_m,
                lower_m: Some(m.stop_lower_m),
                upper_m: Some(m.stop_upper_m),
            },
            body: BodySection {
                mass_kg: m.body_mass_kg,
                mount_stiffness_n_per_m: m.mount_stiffness_n_per_m,
                mount_damping_n_s_per_m: m.mount_damping_n_s_per_m,
            },
            surface: SurfaceSection {
                mass_kg: m.surface_mass_kg,
                link_stiffness_n_per_m: m.link_stiffness_n_per_m,
                link_damping_n_s_per_m: m.link_damping_n_s_per_m,
                ground_damping_n_s_per_m: m.ground_damping_n_s_per_m,
            },
        }
    }
}

fn finite_positive(c: &Check<'_>, key: &str, x: f64) -> Result<f64, ConfigError> {
    if !x.is_finite() {
        return Err(c.invalid(key, x, "must be finite"));
    }
    c.positive(key, x)
}

/// The load-time check of spec 5: refuses a growing mode (unless allowed) and a reference
/// step at which the integrator amplifies a decaying one.
fn check_stability(
    ctx: &Ctx<'_>,
    p: &Params,
    r: &RudderParams,
    allow_unstable: bool,
) -> Result<(), ConfigError> {
    if p.integrator == Integrator::Ros4 {
        return Err(ctx.section("simulation").invalid(
            "integrator",
            p.integrator.as_str(),
            "ros4 is the stiff gt-fuel reference model's; the rudder's reference form takes rk4 or euler",
        ));
    }
    let c = ctx.section("rudder.linkage");
    let Some(st) = stability::check(p, r) else {
        return Err(c.invalid(
            "feedback_from",
            r.linkage.feedback_from.as_str(),
            "the small-signal stability check did not converge (non-finite parameters?)",
        ));
    };
    let e = st.least_stable();
    if !st.is_stable() && !allow_unstable {
        return Err(c.invalid(
            "feedback_from",
            r.linkage.feedback_from.as_str(),
            format!(
                "the linkage is unstable about rest (eigenvalue {:.1} {:+.1}j 1/s: it would ring at {:.1} Hz, \
                 growing by e every {:.3} s) with rudder.valve.area_gradient_m = {:e}; use \
                 rod_relative, a smaller area gradient, or set rudder.linkage.allow_unstable = true",
                e.re,
                e.im.abs(),
                e.hz(),
                1.0 / e.re,
                r.area_gradient_m
            ),
        ));
    }
    let n = (p.tick_s / p.reference_dt_s).round().max(1.0);
    let h = p.tick_s / n;
    let (g, worst) = st.worst_amplification(p.integrator, h);
    if g > 1.0 {
        return Err(ctx.section("simulation").invalid(
            "reference_dt_s",
            p.reference_dt_s,
            format!(
                "{} amplifies the rudder's mode {:.4e} {:+.4e}j 1/s by {g:.6} per step: the reference \
                 form would diverge; use a smaller step (RK4 needs |R(h lambda)| <= 1)",
                p.integrator.as_str(),
                worst.re,
                worst.im.abs()
            ),
        ));
    }
    Ok(())
}
