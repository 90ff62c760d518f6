//! `[lines]`: lines that carry pressure waves (the `moc_lines` hydraulics, seed 000), resolved
//! into [`LinesParams`] and checked: the Courant-1 grid of every line at
//! `simulation.reference_dt_s` (at least one reach, the wave-speed adjustment within
//! `lines.max_wave_speed_adjust`) and the tick budget of all lines together.

use serde::{Deserialize, Serialize};

use super::de::{Check, Ctx};
use super::ConfigError;
use crate::model::lines::{
    plan, LineFriction, LineGeometry, LinesParams, MAX_NODE_UPDATES_PER_TICK,
};
use crate::model::Params;

/// One line: `[lines.supply]`, `[lines.head]`, `[lines.rod]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineSection {
    /// Length, m.
    pub length_m: f64,
    /// Inner diameter, m.
    pub diameter_m: f64,
    /// Wave speed of this line, m/s (optional: `lines.wave_speed_m_s` or the wall's).
    pub wave_speed_m_s: Option<f64>,
}

/// `[lines]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinesSection {
    /// Lines on (optional, default true; false: the actuator has no lines).
    pub enabled: Option<bool>,
    /// Wave speed, m/s (or give the wall: `wall_modulus_pa` and `wall_thickness_m`).
    pub wave_speed_m_s: Option<f64>,
    /// Wall Young's modulus, Pa (Korteweg wave speed with `fluid.bulk_modulus_pa`).
    pub wall_modulus_pa: Option<f64>,
    /// Wall thickness, m.
    pub wall_thickness_m: Option<f64>,
    /// Largest relative wave-speed adjustment of the Courant-1 grid, in (0, 0.2].
    pub max_wave_speed_adjust: f64,
    /// `"none"`, `"laminar"` or `"turbulent"`.
    pub friction: String,
    /// Kinematic viscosity, m^2/s (laminar friction).
    pub kinematic_viscosity_m2_s: Option<f64>,
    /// Darcy friction factor (turbulent friction).
    pub darcy_friction_factor: Option<f64>,
    /// Vapour pressure, Pa absolute (optional: `pressure.pressure_floor_pa`).
    pub vapour_pressure_pa: Option<f64>,
    /// Dead volume per side of the lumped reference, m^3 (optional: port plus head line).
    pub lumped_volume_m3: Option<f64>,
    /// Inlet loss coefficient `xi_sa` at both chamber ends, `p_N - p_chamber = xi rho u |u| / 2`
    /// (optional: 0, none; spec 000 2.4).
    pub inlet_loss: Option<f64>,
    /// The supply line (optional: the supply pressure at the valve).
    pub supply: Option<LineSection>,
    /// The head line.
    pub head: LineSection,
    /// The rod line.
    pub rod: LineSection,
}

impl LinesSection {
    fn wave_speed(&self, c: &Check<'_>, p: &Params, diameter_m: f64) -> Result<f64, ConfigError> {
        match (
            self.wave_speed_m_s,
            self.wall_modulus_pa,
            self.wall_thickness_m,
        ) {
            (Some(a), None, None) => c.positive("wave_speed_m_s", a),
            (None, Some(e), Some(t)) => {
                let e = c.positive("wall_modulus_pa", e)?;
                let t = c.positive("wall_thickness_m", t)?;
                let k = p.bulk_modulus_pa;
                Ok(((k / p.density_kg_m3) / (1.0 + k * diameter_m / (e * t))).sqrt())
            }
            _ => Err(c.invalid(
                "wave_speed_m_s",
                self.wave_speed_m_s
                    .map_or("absent".into(), |a| a.to_string()),
                "give either wave_speed_m_s or both wall_modulus_pa and wall_thickness_m",
            )),
        }
    }

    fn line(
        &self,
        ctx: &Ctx<'_>,
        name: &'static str,
        s: &LineSection,
        p: &Params,
    ) -> Result<LineGeometry, ConfigError> {
        let c = ctx.section(name);
        let length_m = c.positive("length_m", s.length_m)?;
        let diameter_m = c.positive("diameter_m", s.diameter_m)?;
        let wave_speed_m_s = match s.wave_speed_m_s {
            Some(a) => c.positive("wave_speed_m_s", a)?,
            None => self.wave_speed(&ctx.section("lines"), p, diameter_m)?,
        };
        let g = LineGeometry {
            length_m,
            diameter_m,
            wave_speed_m_s,
        };
        let h = p.reference_dt_s;
        let gp = plan(&g, h);
        if gp.reaches == 0 {
            return Err(c.invalid(
                "length_m",
                length_m,
                format!(
                    "shorter than half a reach (a*dt/2 = {:.4e} m at simulation.reference_dt_s = {h:e}): lengthen it or lower the step",
                    0.5 * wave_speed_m_s * h
                ),
            ));
        }
        if gp.adjust.abs() > self.max_wave_speed_adjust {
            return Err(c.invalid(
                "length_m",
                length_m,
                format!(
                    "Courant condition: {} reaches of a*dt need the wave speed adjusted by {:+.2} %, beyond lines.max_wave_speed_adjust ({} %) at simulation.reference_dt_s = {h:e}",
                    gp.reaches,
                    100.0 * gp.adjust,
                    100.0 * self.max_wave_speed_adjust
                ),
            ));
        }
        Ok(g)
    }

    fn friction(&self, c: &Check<'_>) -> Result<LineFriction, ConfigError> {
        match self.friction.as_str() {
            "none" => Ok(LineFriction::None),
            "laminar" => {
                let v = self.kinematic_viscosity_m2_s.ok_or_else(|| {
                    c.invalid(
                        "kinematic_viscosity_m2_s",
                        "absent",
                        "needed by friction = \"laminar\"",
                    )
                })?;
                Ok(LineFriction::Laminar {
                    kinematic_viscosity_m2_s: c.positive("kinematic_viscosity_m2_s", v)?,
                })
            }
            "turbulent" => {
                let f = self.darcy_friction_factor.ok_or_else(|| {
                    c.invalid(
                        "darcy_friction_factor",
                        "absent",
                        "needed by friction = \"turbulent\"",
                    )
                })?;
                Ok(LineFriction::Turbulent {
                    darcy_factor: c.positive("darcy_friction_factor", f)?,
                })
            }
            other => Err(c.invalid(
                "friction",
                format!("{other:?}"),
                "must be \"none\", \"laminar\" or \"turbulent\"",
            )),
        }
    }

    /// Checks every rule and builds the lines of the actuator `p` (`None`: disabled).
    pub fn resolve(&self, ctx: &Ctx<'_>, p: &Params) -> Result<Option<LinesParams>, ConfigError> {
        if self.enabled == Some(false) {
            return Ok(None);
        }
        if p.integrator != crate::model::Integrator::Rk4 {
            // the assembly steps its chambers and piston by RK4 at the grid's step, and the
            // lumped shadow beside it is compared at the same method
            return Err(ctx.section("simulation").invalid(
                "integrator",
                p.integrator.as_str(),
                "an actuator with [lines] steps its chambers by rk4 at the grid's step (simulation.reference_dt_s): must be rk4 (or set lines.enabled = false)",
            ));
        }
        let c = ctx.section("lines");
        let adj = self.max_wave_speed_adjust;
        if !(adj > 0.0 && adj <= 0.2) {
            return Err(c.invalid("max_wave_speed_adjust", adj, "must be in (0, 0.2]"));
        }
        let friction = self.friction(&c)?;
        let supply = match &self.supply {
            Some(s) => Some(self.line(ctx, "lines.supply", s, p)?),
            None => None,
        };
        let head = self.line(ctx, "lines.head", &self.head, p)?;
        let rod = self.line(ctx, "lines.rod", &self.rod, p)?;
        let vapour_pressure_pa = self.vapour_pressure_pa.unwrap_or(p.pressure_floor_pa);
        c.non_negative("vapour_pressure_pa", vapour_pressure_pa)?;
        if vapour_pressure_pa > p.return_pa {
            return Err(c.invalid(
                "vapour_pressure_pa",
                vapour_pressure_pa,
                format!("must be <= pressure.return_pa ({})", p.return_pa),
            ));
        }
        let lumped = self
            .lumped_volume_m3
            .unwrap_or(p.pipe_volume_m3 + head.area_m2() * head.length_m);
        let lumped_volume_m3 = c.positive("lumped_volume_m3", lumped)?;
        let inlet_loss = c.non_negative("inlet_loss", self.inlet_loss.unwrap_or(0.0))?;
        if !inlet_loss.is_finite() {
            return Err(c.invalid("inlet_loss", inlet_loss, "must be finite"));
        }
        let lines = LinesParams {
            supply,
            head,
            rod,
            max_wave_speed_adjust: adj,
            friction,
            vapour_pressure_pa,
            lumped_volume_m3,
            inlet_loss,
        };
        let updates = lines.node_updates_per_tick(p.reference_dt_s, p.tick_s);
        if updates > MAX_NODE_UPDATES_PER_TICK {
            return Err(ctx.invalid(
                "lines.*.length_m / simulation.reference_dt_s",
                format!("{updates:.3e} node updates per tick"),
                format!(
                    "the line grids do not fit the tick budget ({MAX_NODE_UPDATES_PER_TICK:.3e} node updates per simulation.tick_s): shorten lines.supply/head/rod.length_m or raise simulation.reference_dt_s"
                ),
            ));
        }
        Ok(Some(lines))
    }

    /// The section that resolves to `l` (every line with its own wave speed).
    pub fn of(l: &LinesParams) -> LinesSection {
        let line = |g: &LineGeometry| LineSection {
            length_m: g.length_m,
            diameter_m: g.diameter_m,
            wave_speed_m_s: Some(g.wave_speed_m_s),
        };
        let (friction, nu, f) = match l.friction {
            LineFriction::None => ("none", None, None),
            LineFriction::Laminar {
                kinematic_viscosity_m2_s,
            } => ("laminar", Some(kinematic_viscosity_m2_s), None),
            LineFriction::Turbulent { darcy_factor } => ("turbulent", None, Some(darcy_factor)),
        };
        LinesSection {
            enabled: Some(true),
            wave_speed_m_s: None,
            wall_modulus_pa: None,
            wall_thickness_m: None,
            max_wave_speed_adjust: l.max_wave_speed_adjust,
            friction: friction.into(),
            kinematic_viscosity_m2_s: nu,
            darcy_friction_factor: f,
            vapour_pressure_pa: Some(l.vapour_pressure_pa),
            lumped_volume_m3: Some(l.lumped_volume_m3),
            inlet_loss: Some(l.inlet_loss),
            supply: l.supply.as_ref().map(line),
            head: line(&l.head),
            rod: line(&l.rod),
        }
    }
}
