//! The parameter file, section by section: the one schema of `hil-config/*.toml`.
//!
//! [`ConfigFile`] is what a file holds, key for key. Loading deserializes it (unknown keys
//! rejected, see [`super::de`]) and validates it into [`super::HilConfig`];
//! [`super::HilConfig::to_toml`] builds it back from the resolved configuration and
//! serializes it. The plant sections are required and every key in them; the server sections
//! (in [`super::server`]) are optional, each key with a default.

use serde::{Deserialize, Serialize};

use super::de::{Check, Ctx};
use super::server::{server_sections, ServerFile};
use super::{ConfigError, ServerSettings};
use crate::model::ehsv_thesis::EhsvSystem;
pub use crate::model::ValveKind;
use crate::model::{FrictionCompensation, Integrator, Params, PumpCurve, Ros4Settings};

/// The plant sections of a parameter file (what a rig's `[[actuator]]` may override).
pub const PLANT_SECTIONS: &[&str] = &[
    "pressure",
    "pump",
    "cylinder",
    "fluid",
    "friction",
    "valve",
    "orifice",
    "leak",
    "simulation",
    "initial",
    "lines",
    "ehsv",
    "thesis",
    "rudder",
];

/// The server sections (a plant's, once per plant): [`ServerFile::SECTIONS`].
pub const SERVER_SECTIONS: &[&str] = ServerFile::SECTIONS;

server_sections! { part:
    /// A whole parameter file (the server sections last).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct ConfigFile {
        /// Name of the parameter set.
        pub name: String,
        /// `[pressure]`.
        pub pressure: PressureSection,
        /// `[pump]` (optional).
        pub pump: Option<PumpSection>,
        /// `[cylinder]`.
        pub cylinder: CylinderSection,
        /// `[fluid]`.
        pub fluid: FluidSection,
        /// `[friction]`.
        pub friction: FrictionSection,
        /// `[valve]`.
        pub valve: ValveSection,
        /// `[leak]`.
        pub leak: LeakSection,
        /// `[simulation]`.
        pub simulation: SimulationSection,
        /// `[initial]`.
        pub initial: InitialSection,
        /// `[lines]` (optional: lines that carry pressure waves, seed 000).
        pub lines: Option<super::lines::LinesSection>,
        /// `[ehsv]` (with `valve.kind = "flapper_nozzle"`: [`super::ehsv`]).
        pub ehsv: Option<super::ehsv::EhsvSection>,
        /// `[thesis]` (thesis mode of the flapper-nozzle valve: [`super::ehsv`]).
        pub thesis: Option<super::ehsv::ThesisSection>,
        /// `[rudder]` (optional): the hydro-mechanical rudder servo of seed 001.
        pub rudder: Option<super::rudder::RudderSection>,
    }
}

/// `[pressure]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureSection {
    /// Supply pressure at rated pump speed, Pa absolute.
    pub supply_pa: f64,
    /// Return line pressure, Pa absolute.
    pub return_pa: f64,
    /// Ambient pressure, Pa absolute.
    pub ambient_pa: f64,
    /// Lowest chamber pressure, Pa absolute.
    pub pressure_floor_pa: f64,
}

/// `[pump]`: supply and return pressure against pump speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PumpSection {
    /// Pump speed breakpoints, % of rated, strictly increasing.
    pub speed_pct: Vec<f64>,
    /// Supply pressure at each breakpoint, Pa.
    pub supply_pa: Vec<f64>,
    /// Return pressure at each breakpoint, Pa.
    pub return_pa: Vec<f64>,
}

/// `[cylinder]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSection {
    /// Head-end piston area, m^2.
    pub area_head_m2: f64,
    /// Rod-end annulus area, m^2.
    pub area_rod_m2: f64,
    /// Full stroke, m.
    pub stroke_m: f64,
    /// Dead volume per side, m^3.
    pub pipe_volume_m3: f64,
    /// Moving mass, kg.
    pub mass_kg: f64,
}

/// `[fluid]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// Fluid name (informative).
    pub name: String,
    /// Density, kg/m^3 (informative).
    pub density_kg_m3: f64,
    /// Bulk modulus of fluid and pipework, Pa.
    pub bulk_modulus_pa: f64,
}

/// `[friction]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSection {
    /// Viscous friction, N s/m.
    pub viscous_n_s_per_m: f64,
    /// Kinetic Coulomb friction, N.
    pub coulomb_n: f64,
    /// Breakaway friction, N.
    pub static_n: f64,
}

/// `[valve]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveSection {
    /// The valve stage's kind ([`ValveKind`]; `"proportional"` when absent).
    pub kind: Option<ValveKind>,
    /// Natural frequency, rad/s.
    pub wn_rad_s: f64,
    /// Damping ratio.
    pub zeta: f64,
    /// Current at full opening, mA.
    pub i_max_ma: f64,
    /// Dead band half-width, mA.
    pub deadband_ma: f64,
    /// Flow number gain, m^3/s/sqrt(Pa) per mA.
    pub fn_per_ma: f64,
    /// Laminar transition pressure, Pa.
    pub p_tr_pa: f64,
    /// Null bias, mA.
    pub null_bias_ma: f64,
}

/// `[leak]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeakSection {
    /// Cross-piston leakage, m^3/(s Pa).
    pub internal_m3_s_pa: f64,
    /// External leakage per chamber, m^3/(s Pa).
    pub external_m3_s_pa: f64,
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Real-time period, s.
    pub tick_s: f64,
    /// Reference model step, s.
    pub reference_dt_s: f64,
    /// Reference model integrator.
    pub integrator: Integrator,
    /// `[simulation.ros4]`: the `ros4` integrator's step control (optional).
    pub ros4: Option<super::ros4::Ros4Section>,
    /// Friction handling of the simplified model.
    pub friction_compensation: FrictionCompensation,
    /// Whether the simplified model solves pressures with leakage.
    pub simplified_leakage: bool,
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Initial piston position, m.
    pub position_m: f64,
}

/// What a parameter file resolves to (before paths are placed).
pub struct Resolved {
    /// The plant parameters.
    pub params: Params,
    /// Initial piston position, m.
    pub initial_position_m: f64,
    /// The server settings.
    pub server: ServerSettings,
}

impl PumpSection {
    fn resolve(&self, c: Check<'_>) -> Result<PumpCurve, ConfigError> {
        let (speed_pct, supply, ret) = (&self.speed_pct, &self.supply_pa, &self.return_pa);
        if speed_pct.is_empty() {
            return Err(c.invalid("speed_pct", "[]", "needs at least one point"));
        }
        if supply.len() != speed_pct.len() || ret.len() != speed_pct.len() {
            return Err(c.invalid(
                "supply_pa",
                format!("{} / {} points", supply.len(), ret.len()),
                format!(
                    "supply_pa and return_pa need {} points, like speed_pct",
                    speed_pct.len()
                ),
            ));
        }
        for w in speed_pct.windows(2) {
            if w[1] <= w[0] {
                return Err(c.invalid(
                    "speed_pct",
                    format!("{:?}", speed_pct),
                    "must be strictly increasing",
                ));
            }
        }
        for (i, (s, r)) in supply.iter().zip(ret).enumerate() {
            if *r < 0.0 || *r >= *s {
                return Err(c.invalid(
                    &format!("return_pa[{i}]"),
                    r,
                    format!("must be >= 0 and < supply_pa[{i}] ({s})"),
                ));
            }
        }
        Ok(PumpCurve {
            speed_pct: speed_pct.clone(),
            supply_pa: supply.clone(),
            return_pa: ret.clone(),
        })
    }
}

/// Validates a parsed parameter file of any valve kind (the file's `valve.kind` chooses its
/// schema: [`ConfigFile`], or [`super::onoff::OnOffFile`] for `on_off_pair`).
pub fn resolve_table(ctx: &Ctx<'_>, table: &toml::Table) -> Result<Resolved, ConfigError> {
    if super::onoff::is_on_off(table) {
        return super::onoff::resolve(ctx, table);
    }
    let parsed: ConfigFile = ctx.read(table)?;
    parsed.resolve(ctx)
}

impl PressureSection {
    /// Checks `[pressure]`: supply above return, return above the floor.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        let supply_pa = c.positive("supply_pa", self.supply_pa)?;
        let return_pa = c.non_negative("return_pa", self.return_pa)?;
        if return_pa >= supply_pa {
            return Err(c.invalid(
                "return_pa",
                return_pa,
                format!("must be < pressure.supply_pa ({supply_pa})"),
            ));
        }
        c.non_negative("ambient_pa", self.ambient_pa)?;
        let pressure_floor_pa = c.non_negative("pressure_floor_pa", self.pressure_floor_pa)?;
        if pressure_floor_pa > return_pa {
            return Err(c.invalid(
                "pressure_floor_pa",
                pressure_floor_pa,
                format!("must be <= pressure.return_pa ({return_pa})"),
            ));
        }
        Ok(())
    }
}

impl CylinderSection {
    /// Checks `[cylinder]`: every dimension and the mass > 0.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        c.positive("area_head_m2", self.area_head_m2)?;
        c.positive("area_rod_m2", self.area_rod_m2)?;
        c.positive("stroke_m", self.stroke_m)?;
        c.positive("pipe_volume_m3", self.pipe_volume_m3)?;
        c.positive("mass_kg", self.mass_kg)?;
        Ok(())
    }
}

impl FluidSection {
    /// Checks `[fluid]`: density and bulk modulus > 0.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        c.positive("density_kg_m3", self.density_kg_m3)?;
        c.positive("bulk_modulus_pa", self.bulk_modulus_pa)?;
        Ok(())
    }
}

impl FrictionSection {
    /// Checks `[friction]`: each force >= 0, breakaway at least the kinetic friction.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        c.non_negative("viscous_n_s_per_m", self.viscous_n_s_per_m)?;
        let coulomb_n = c.non_negative("coulomb_n", self.coulomb_n)?;
        let static_n = c.non_negative("static_n", self.static_n)?;
        if static_n < coulomb_n {
            return Err(c.invalid(
                "static_n",
                static_n,
                format!("breakaway friction must be >= friction.coulomb_n ({coulomb_n})"),
            ));
        }
        Ok(())
    }
}

impl ValveSection {
    /// Checks `[valve]`: the dynamics and gains > 0, the dead band inside the current range.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        c.positive("wn_rad_s", self.wn_rad_s)?;
        c.positive("zeta", self.zeta)?;
        let i_max_ma = c.positive("i_max_ma", self.i_max_ma)?;
        let deadband_ma = c.non_negative("deadband_ma", self.deadband_ma)?;
        if deadband_ma >= i_max_ma {
            return Err(c.invalid(
                "deadband_ma",
                deadband_ma,
                format!("must be < valve.i_max_ma ({i_max_ma})"),
            ));
        }
        c.positive("fn_per_ma", self.fn_per_ma)?;
        c.positive("p_tr_pa", self.p_tr_pa)?;
        Ok(())
    }
}

impl LeakSection {
    /// Checks `[leak]`: both coefficients >= 0.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        c.non_negative("internal_m3_s_pa", self.internal_m3_s_pa)?;
        c.non_negative("external_m3_s_pa", self.external_m3_s_pa)?;
        Ok(())
    }
}

impl SimulationSection {
    /// Checks `[simulation]`: the reference step no longer than the tick, and at most
    /// [`super::MAX_REFERENCE_SUBSTEPS`] of them per tick.
    fn check(&self, c: Check<'_>) -> Result<(), ConfigError> {
        let tick_s = c.positive("tick_s", self.tick_s)?;
        let reference_dt_s = c.positive("reference_dt_s", self.reference_dt_s)?;
        if reference_dt_s > tick_s {
            return Err(c.invalid(
                "reference_dt_s",
                reference_dt_s,
                format!("must be <= simulation.tick_s ({tick_s})"),
            ));
        }
        if (tick_s / reference_dt_s).round() > super::MAX_REFERENCE_SUBSTEPS {
            return Err(c.invalid(
                "reference_dt_s",
                reference_dt_s,
                format!(
                    "must be >= simulation.tick_s / {} ({:e}): at most {} reference substeps per tick",
                    super::MAX_REFERENCE_SUBSTEPS,
                    tick_s / super::MAX_REFERENCE_SUBSTEPS,
                    super::MAX_REFERENCE_SUBSTEPS
                ),
            ));
        }
        Ok(())
    }

    /// `[simulation.ros4]` resolved (the defaults when absent).
    fn ros4(&self, ctx: &Ctx<'_>) -> Result<Ros4Settings, ConfigError> {
        match &self.ros4 {
            Some(r) => r.resolve(ctx.section("simulation.ros4")),
            None => Ok(Ros4Settings::default()),
        }
    }
}

impl InitialSection {
    /// Checks `[initial]`: the position within the stroke `[0, stroke_m]`.
    fn check(&self, c: Check<'_>, stroke_m: f64) -> Result<(), ConfigError> {
        let position_m = c.non_negative("position_m", self.position_m)?;
        if position_m > stroke_m {
            return Err(c.invalid(
                "position_m",
                position_m,
                format!("must be within the stroke [0, {stroke_m}]"),
            ));
        }
        Ok(())
    }
}

impl ConfigFile {
    /// Checks every rule and builds the typed configuration.
    ///
    /// The first broken rule is the one reported, in this order: `[pressure]` to
    /// `[simulation]` as a file lists them, `[ehsv]`/`[thesis]`, `[initial]`, the server
    /// sections, and `[lines]` and `[rudder]` last (they check themselves against the plant).
    pub fn resolve(&self, ctx: &Ctx<'_>) -> Result<Resolved, ConfigError> {
        self.pressure.check(ctx.section("pressure"))?;
        let pump = match &self.pump {
            None => None,
            Some(p) => Some(p.resolve(ctx.section("pump"))?),
        };
        self.cylinder.check(ctx.section("cylinder"))?;
        self.fluid.check(ctx.section("fluid"))?;
        self.friction.check(ctx.section("friction"))?;
        self.valve.check(ctx.section("valve"))?;
        self.leak.check(ctx.section("leak"))?;
        self.simulation.check(ctx.section("simulation"))?;
        let ros4 = self.simulation.ros4(ctx)?;
        let ehsv = super::ehsv::resolve(
            ctx,
            self.valve.kind.unwrap_or_default(),
            &self.ehsv,
            &self.thesis,
            self.simulation.tick_s,
        )?;
        self.initial
            .check(ctx.section("initial"), self.cylinder.stroke_m)?;
        let server = self
            .server()
            .resolve(ctx, &self.name, self.simulation.tick_s)?;
        let mut params = self.params(pump, ros4, ehsv);
        if let Some(l) = &self.lines {
            params.lines = l.resolve(ctx, &params)?;
        }
        if let Some(r) = &self.rudder {
            params.rudder = Some(r.resolve(ctx, &params)?);
        }
        Ok(Resolved {
            params,
            initial_position_m: self.initial.position_m,
            server,
        })
    }

    /// The plant parameters of the checked sections, with the parts resolved apart (the pump
    /// curve, the `ros4` step control, the flapper-nozzle stage); no lines, no rudder yet.
    fn params(
        &self,
        pump: Option<PumpCurve>,
        ros4: Ros4Settings,
        ehsv: Option<EhsvSystem>,
    ) -> Params {
        let (pr, cy, fl, fr) = (&self.pressure, &self.cylinder, &self.fluid, &self.friction);
        let (va, lk, si) = (&self.valve, &self.leak, &self.simulation);
        Params {
            name: self.name.clone(),
            supply_pa: pr.supply_pa,
            return_pa: pr.return_pa,
            ambient_pa: pr.ambient_pa,
            pressure_floor_pa: pr.pressure_floor_pa,
            pump,
            area_head_m2: cy.area_head_m2,
            area_rod_m2: cy.area_rod_m2,
            stroke_m: cy.stroke_m,
            pipe_volume_m3: cy.pipe_volume_m3,
            mass_kg: cy.mass_kg,
            bulk_modulus_pa: fl.bulk_modulus_pa,
            fluid: fl.name.clone(),
            density_kg_m3: fl.density_kg_m3,
            viscous_n_s_per_m: fr.viscous_n_s_per_m,
            coulomb_n: fr.coulomb_n,
            static_n: fr.static_n,
            valve_kind: va.kind.unwrap_or_default(),
            ehsv,
            valve_wn_rad_s: va.wn_rad_s,
            valve_zeta: va.zeta,
            valve_i_max_ma: va.i_max_ma,
            valve_deadband_ma: va.deadband_ma,
            valve_fn_per_ma: va.fn_per_ma,
            valve_p_tr_pa: va.p_tr_pa,
            valve_null_bias_ma: va.null_bias_ma,
            leak_internal_m3_s_pa: lk.internal_m3_s_pa,
            leak_external_m3_s_pa: lk.external_m3_s_pa,
            reference_dt_s: si.reference_dt_s,
            tick_s: si.tick_s,
            integrator: si.integrator,
            ros4,
            friction_compensation: si.friction_compensation,
            simplified_leakage: si.simplified_leakage,
            lines: None,
            rudder: None,
            onoff: None,
        }
    }

    /// The file that resolves to these values: every section, every key.
    pub fn of(p: &Params, initial_position_m: f64, server: &ServerSettings) -> ConfigFile {
        server_sections!(literal: ConfigFile {
            name: p.name.clone(),
            pressure: PressureSection {
                supply_pa: p.supply_pa,
                return_pa: p.return_pa,
                ambient_pa: p.ambient_pa,
                pressure_floor_pa: p.pressure_floor_pa,
            },
            pump: p.pump.as_ref().map(|c| PumpSection {
                speed_pct: c.speed_pct.clone(),
                supply_pa: c.supply_pa.clone(),
                return_pa: c.return_pa.clone(),
            }),
            cylinder: CylinderSection {
                area_head_m2: p.area_head_m2,
                area_rod_m2: p.area_rod_m2,
                stroke_m: p.stroke_m,
                pipe_volume_m3: p.pipe_volume_m3,
                mass_kg: p.mass_kg,
            },
            fluid: FluidSection {
                name: p.fluid.clone(),
                density_kg_m3: p.density_kg_m3,
                bulk_modulus_pa: p.bulk_modulus_pa,
            },
            friction: FrictionSection {
                viscous_n_s_per_m: p.viscous_n_s_per_m,
                coulomb_n: p.coulomb_n,
                static_n: p.static_n,
            },
            valve: ValveSection {
                kind: Some(p.valve_kind),
                wn_rad_s: p.valve_wn_rad_s,
                zeta: p.valve_zeta,
                i_max_ma: p.valve_i_max_ma,
                deadband_ma: p.valve_deadband_ma,
                fn_per_ma: p.valve_fn_per_ma,
                p_tr_pa: p.valve_p_tr_pa,
                null_bias_ma: p.valve_null_bias_ma,
            },
            leak: LeakSection {
                internal_m3_s_pa: p.leak_internal_m3_s_pa,
                external_m3_s_pa: p.leak_external_m3_s_pa,
            },
            simulation: SimulationSection {
                tick_s: p.tick_s,
                reference_dt_s: p.reference_dt_s,
                integrator: p.integrator,
                ros4: super::ros4::Ros4Section::of(&p.ros4),
                friction_compensation: p.friction_compensation,
                simplified_leakage: p.simplified_leakage,
            },
            initial: InitialSection {
                position_m: initial_position_m,
            },
            lines: p.lines.as_ref().map(super::lines::LinesSection::of),
            ehsv: p.ehsv.map(|s| super::ehsv::EhsvSection::of(&s.valve)),
            thesis: p
                .ehsv
                .and_then(|s| s.thesis)
                .map(|t| super::ehsv::ThesisSection::of(&t)),
            rudder: p.rudder.as_ref().map(super::rudder::RudderSection::of),
        }, ServerFile::of(server))
    }
}
