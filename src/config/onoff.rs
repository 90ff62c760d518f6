//! The parameter file of an on/off valve actuator (`[valve] kind = "on_off_pair"`, seed 003):
//! its own schema, since its valve, chamber and piston have keys of their own. The sections
//! that mean the same as in a proportional set keep their names and keys (`[pressure]`,
//! `[fluid]`, `[leak]`, the server sections); the rest are this kind's (spec section 4,
//! `hil-config/onoff-pwm.toml` documents every key).

use serde::{Deserialize, Serialize};

use super::de::{Check, Ctx};
use super::schema::{FluidSection, LeakSection, PressureSection, Resolved, ValveKind};
use super::server::{server_sections, ServerFile};
use super::{ConfigError, ServerSettings};
use crate::model::onoff::OnOffParams;
use crate::model::{FrictionCompensation, Integrator, Params};

/// Whether a parsed parameter file is an on/off valve actuator's (`valve.kind`).
pub fn is_on_off(table: &toml::Table) -> bool {
    table
        .get("valve")
        .and_then(|v| v.get("kind"))
        .and_then(|k| k.as_str())
        == Some(ValveKind::OnOffPair.as_str())
}

server_sections! { part:
    /// A whole on/off actuator parameter file (the server sections last).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct OnOffFile {
        /// Name of the parameter set.
        pub name: String,
        /// `[pressure]` (`return_pa` is the reservoir `P_t`).
        pub pressure: PressureSection,
        /// `[cylinder]`.
        pub cylinder: CylinderSection,
        /// `[fluid]`.
        pub fluid: FluidSection,
        /// `[friction]`.
        pub friction: FrictionSection,
        /// `[valve]`.
        pub valve: ValveSection,
        /// `[orifice]`.
        pub orifice: OrificeSection,
        /// `[leak]`.
        pub leak: LeakSection,
        /// `[simulation]`.
        pub simulation: SimulationSection,
        /// `[initial]`.
        pub initial: InitialSection,
    }
}

/// `[cylinder]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSection {
    /// Piston-side area A1, m^2.
    pub area_head_m2: f64,
    /// Rod-side (annulus) area A2, m^2 (< A1).
    pub area_rod_m2: f64,
    /// Full stroke, m.
    pub stroke_m: f64,
    /// Piston-side volume at mid-stroke V0, m^3.
    pub volume_mid_m3: f64,
    /// Moving mass, kg.
    pub mass_kg: f64,
}

/// `[friction]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSection {
    /// Viscous damping Ca, N s/m.
    pub viscous_n_s_per_m: f64,
    /// Kinetic friction, N.
    pub coulomb_n: f64,
    /// Breakaway friction, N (>= coulomb_n).
    pub static_n: f64,
    /// Stick velocity threshold, m/s.
    pub v_eps_m_s: f64,
}

/// `[valve]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveSection {
    /// `"on_off_pair"`.
    pub kind: ValveKind,
    /// Opening delay T_od, s.
    pub open_delay_s: f64,
    /// Opening ramp To, s.
    pub open_ramp_s: f64,
    /// Closing delay T_cd, s.
    pub close_delay_s: f64,
    /// Closing ramp Tc, s.
    pub close_ramp_s: f64,
    /// Poppet lift where flow starts, m (informative).
    pub x_pflow_m: f64,
    /// Full poppet lift, m (informative).
    pub x_pmax_m: f64,
    /// Shortest PWM period a command may ask for, s.
    pub min_period_s: f64,
    /// Whether both valves on (float) may be commanded.
    pub allow_float: bool,
}

/// `[orifice]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrificeSection {
    /// Turns N1.
    pub turns_1: f64,
    /// Turns N2.
    pub turns_2: f64,
    /// Extension fit `[a, b, c, d]`.
    pub fit_ext: [f64; 4],
    /// Retraction fit `[a, b, c, d]`.
    pub fit_ret: [f64; 4],
    /// Regularisation pressure, Pa.
    pub p_lin_pa: f64,
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Real-time period, s.
    pub tick_s: f64,
    /// Integration substep, s (divides tick_s).
    pub substep_s: f64,
    /// `"rk4"` or `"euler"`.
    pub integrator: Integrator,
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Initial position from full retraction, m.
    pub position_m: f64,
    /// Initial piston-side pressure, Pa (optional: the hold equilibrium).
    pub p1_pa: Option<f64>,
}

fn finite(c: &Check<'_>, key: &str, x: f64) -> Result<f64, ConfigError> {
    if !x.is_finite() {
        return Err(c.invalid(key, x, "must be a finite number"));
    }
    Ok(x)
}

fn positive(c: &Check<'_>, key: &str, x: f64) -> Result<f64, ConfigError> {
    c.positive(key, finite(c, key, x)?)
}

fn non_negative(c: &Check<'_>, key: &str, x: f64) -> Result<f64, ConfigError> {
    c.non_negative(key, finite(c, key, x)?)
}

/// Validates a parsed on/off parameter file (named by `ctx`) into the typed configuration.
pub fn resolve(ctx: &Ctx<'_>, table: &toml::Table) -> Result<Resolved, ConfigError> {
    let f: OnOffFile = ctx.read(table)?;
    let (params, initial_position_m) = f.plant(ctx)?;
    let server = f.server().resolve(ctx, &f.name, params.tick_s)?;
    Ok(Resolved {
        params,
        initial_position_m,
        server,
    })
}

impl OnOffFile {
    fn pressures(&self, ctx: &Ctx<'_>) -> Result<[f64; 4], ConfigError> {
        let (pr, c) = (&self.pressure, ctx.section("pressure"));
        let supply = positive(&c, "supply_pa", pr.supply_pa)?;
        let ret = non_negative(&c, "return_pa", pr.return_pa)?;
        if ret >= supply {
            return Err(c.invalid(
                "return_pa",
                ret,
                format!("must be < pressure.supply_pa ({supply})"),
            ));
        }
        let ambient = non_negative(&c, "ambient_pa", pr.ambient_pa)?;
        let floor = non_negative(&c, "pressure_floor_pa", pr.pressure_floor_pa)?;
        if floor > ret {
            return Err(c.invalid(
                "pressure_floor_pa",
                floor,
                format!("must be <= pressure.return_pa ({ret})"),
            ));
        }
        Ok([supply, ret, ambient, floor])
    }

    fn orifice(&self, ctx: &Ctx<'_>) -> Result<(), ConfigError> {
        let (o, c) = (&self.orifice, ctx.section("orifice"));
        positive(&c, "turns_1", o.turns_1)?;
        positive(&c, "turns_2", o.turns_2)?;
        for (key, fit) in [("fit_ext", o.fit_ext), ("fit_ret", o.fit_ret)] {
            for x in fit {
                finite(&c, key, x)?;
            }
        }
        let p_lin = positive(&c, "p_lin_pa", o.p_lin_pa)?;
        if p_lin >= 1e5 {
            return Err(c.invalid(
                "p_lin_pa",
                p_lin,
                "must be < 1e5 (1 bar): a numerical regularisation",
            ));
        }
        // the fitted coefficient and exponent of each path must be > 0 (spec section 4)
        let [a, b, cc, d] = o.fit_ext;
        if a * o.turns_1 + b <= 0.0 {
            return Err(c.invalid(
                "turns_1",
                o.turns_1,
                format!(
                    "gives the extension coefficient fit_ext[0]*turns_1 + fit_ext[1] = {} <= 0",
                    a * o.turns_1 + b
                ),
            ));
        }
        if cc + d * o.turns_2 <= 0.0 {
            return Err(c.invalid(
                "turns_2",
                o.turns_2,
                format!(
                    "gives the extension exponent fit_ext[2] + fit_ext[3]*turns_2 = {} <= 0",
                    cc + d * o.turns_2
                ),
            ));
        }
        let [a, b, cc, d] = o.fit_ret;
        if a * o.turns_2 + b <= 0.0 {
            return Err(c.invalid(
                "turns_2",
                o.turns_2,
                format!(
                    "gives the retraction coefficient fit_ret[0]*turns_2 + fit_ret[1] = {} <= 0",
                    a * o.turns_2 + b
                ),
            ));
        }
        if cc + d * o.turns_1 <= 0.0 {
            return Err(c.invalid(
                "turns_1",
                o.turns_1,
                format!(
                    "gives the retraction exponent fit_ret[2] + fit_ret[3]*turns_1 = {} <= 0",
                    cc + d * o.turns_1
                ),
            ));
        }
        Ok(())
    }

    fn valve(&self, ctx: &Ctx<'_>, tick_s: f64) -> Result<(), ConfigError> {
        let (v, c) = (&self.valve, ctx.section("valve"));
        let od = non_negative(&c, "open_delay_s", v.open_delay_s)?;
        positive(&c, "open_ramp_s", v.open_ramp_s)?;
        let cd = non_negative(&c, "close_delay_s", v.close_delay_s)?;
        positive(&c, "close_ramp_s", v.close_ramp_s)?;
        let xf = non_negative(&c, "x_pflow_m", v.x_pflow_m)?;
        let xm = positive(&c, "x_pmax_m", v.x_pmax_m)?;
        if xf >= xm {
            return Err(c.invalid("x_pflow_m", xf, format!("must be < valve.x_pmax_m ({xm})")));
        }
        let min_p = positive(&c, "min_period_s", v.min_period_s)?;
        // the pending ramp starts of a poppet fit its fixed array (no allocation in a step):
        // at most two edges per period within a tick plus the longest delay
        let window = tick_s + od.max(cd);
        let periods = (crate::model::valve::on_off::MAX_PENDING / 2 - 1) as f64;
        if min_p < window / periods {
            return Err(c.invalid(
                "min_period_s",
                min_p,
                format!(
                    "must be >= (simulation.tick_s + the longer delay) / {periods} = {:e} s (the valve's switching schedule has a fixed size)",
                    window / periods
                ),
            ));
        }
        if tick_s < window / periods {
            return Err(c.invalid(
                "open_delay_s",
                od,
                format!("is too long for simulation.tick_s = {tick_s}: raw bits every tick would overflow the valve's fixed switching schedule"),
            ));
        }
        Ok(())
    }

    /// The plant parameters and the initial position.
    pub fn plant(&self, ctx: &Ctx<'_>) -> Result<(Params, f64), ConfigError> {
        let [supply_pa, return_pa, ambient_pa, pressure_floor_pa] = self.pressures(ctx)?;
        let (cy, c) = (&self.cylinder, ctx.section("cylinder"));
        let a1 = positive(&c, "area_head_m2", cy.area_head_m2)?;
        let a2 = positive(&c, "area_rod_m2", cy.area_rod_m2)?;
        if a2 >= a1 {
            return Err(c.invalid("area_rod_m2", a2, format!("must be < cylinder.area_head_m2 ({a1}): with the rod side at supply the piston cannot extend otherwise")));
        }
        let stroke_m = positive(&c, "stroke_m", cy.stroke_m)?;
        let v0 = positive(&c, "volume_mid_m3", cy.volume_mid_m3)?;
        if v0 <= a1 * stroke_m / 2.0 {
            return Err(c.invalid("volume_mid_m3", v0, format!("must be > area_head_m2 * stroke_m / 2 ({:e}): the chamber volume must stay > 0 over the stroke", a1 * stroke_m / 2.0)));
        }
        let mass_kg = positive(&c, "mass_kg", cy.mass_kg)?;
        let (fl, c) = (&self.fluid, ctx.section("fluid"));
        let density_kg_m3 = positive(&c, "density_kg_m3", fl.density_kg_m3)?;
        let bulk_modulus_pa = positive(&c, "bulk_modulus_pa", fl.bulk_modulus_pa)?;
        let (fr, c) = (&self.friction, ctx.section("friction"));
        let viscous = non_negative(&c, "viscous_n_s_per_m", fr.viscous_n_s_per_m)?;
        let coulomb_n = non_negative(&c, "coulomb_n", fr.coulomb_n)?;
        let static_n = non_negative(&c, "static_n", fr.static_n)?;
        if static_n < coulomb_n {
            return Err(c.invalid(
                "static_n",
                static_n,
                format!("breakaway friction must be >= friction.coulomb_n ({coulomb_n})"),
            ));
        }
        let v_eps = positive(&c, "v_eps_m_s", fr.v_eps_m_s)?;
        let (lk, c) = (&self.leak, ctx.section("leak"));
        let leak_i = non_negative(&c, "internal_m3_s_pa", lk.internal_m3_s_pa)?;
        let leak_e = non_negative(&c, "external_m3_s_pa", lk.external_m3_s_pa)?;
        let (tick_s, h) = self.steps(ctx)?;
        self.orifice(ctx)?;
        self.valve(ctx, tick_s)?;
        let x0 = self.initial_position_m(ctx, stroke_m, pressure_floor_pa)?;
        let onoff = self.onoff_params(v0, v_eps);
        let params = Params {
            name: self.name.clone(),
            supply_pa,
            return_pa,
            ambient_pa,
            pressure_floor_pa,
            pump: None,
            area_head_m2: a1,
            area_rod_m2: a2,
            stroke_m,
            // the dead volume at full retraction, V0 - A1 stroke/2 (the validity bounds' and
            // the liquid spring's smallest volume)
            pipe_volume_m3: v0 - a1 * stroke_m / 2.0,
            mass_kg,
            bulk_modulus_pa,
            fluid: self.fluid.name.clone(),
            density_kg_m3,
            viscous_n_s_per_m: viscous,
            coulomb_n,
            static_n,
            valve_kind: ValveKind::OnOffPair,
            // the proportional valve's keys do not apply to this kind: inert values
            valve_wn_rad_s: 1.0,
            valve_zeta: 1.0,
            valve_i_max_ma: 1.0,
            valve_deadband_ma: 0.0,
            valve_fn_per_ma: 0.0,
            valve_p_tr_pa: 1.0,
            valve_null_bias_ma: 0.0,
            leak_internal_m3_s_pa: leak_i,
            leak_external_m3_s_pa: leak_e,
            reference_dt_s: h,
            tick_s,
            integrator: self.simulation.integrator,
            ros4: crate::model::Ros4Settings::default(),
            friction_compensation: FrictionCompensation::PreviousVelocity,
            simplified_leakage: false,
            onoff: Some(onoff),
            ehsv: None,
            lines: None,
            rudder: None,
        };
        Ok((params, x0))
    }

    /// `[simulation]`: the tick and the reference substep (a whole number of substeps a
    /// tick, each a whole number of nanoseconds), for an integrator an on/off pair takes.
    fn steps(&self, ctx: &Ctx<'_>) -> Result<(f64, f64), ConfigError> {
        let (si, c) = (&self.simulation, ctx.section("simulation"));
        if si.integrator == Integrator::Ros4 {
            return Err(c.invalid(
                "integrator",
                si.integrator.as_str(),
                "ros4 is the stiff reference model's (proportional or flapper-nozzle valve); an on/off pair's reference model takes rk4 or euler",
            ));
        }
        let tick_s = positive(&c, "tick_s", si.tick_s)?;
        let h = positive(&c, "substep_s", si.substep_s)?;
        let n = (tick_s / h).round();
        if h > tick_s || (n * h - tick_s).abs() > 1e-9 * tick_s || n > super::MAX_REFERENCE_SUBSTEPS
        {
            return Err(c.invalid(
                "substep_s",
                h,
                format!(
                    "must divide simulation.tick_s ({tick_s}) into 1 to {} whole substeps",
                    super::MAX_REFERENCE_SUBSTEPS
                ),
            ));
        }
        if ((tick_s * 1e9).round() as i64) % (n as i64) != 0 {
            return Err(c.invalid(
                "substep_s",
                h,
                "must be a whole number of nanoseconds (plant time is counted in ns)",
            ));
        }
        Ok((tick_s, h))
    }

    /// `[initial]`: the position within the stroke, and the head pressure (if given) at or
    /// above the floor.
    fn initial_position_m(
        &self,
        ctx: &Ctx<'_>,
        stroke_m: f64,
        pressure_floor_pa: f64,
    ) -> Result<f64, ConfigError> {
        let c = ctx.section("initial");
        let x0 = non_negative(&c, "position_m", self.initial.position_m)?;
        if x0 > stroke_m {
            return Err(c.invalid(
                "position_m",
                x0,
                format!("must be within the stroke [0, {stroke_m}] (from full retraction)"),
            ));
        }
        if let Some(p1) = self.initial.p1_pa {
            if !(p1.is_finite() && p1 >= pressure_floor_pa) {
                return Err(c.invalid(
                    "p1_pa",
                    p1,
                    format!("must be >= pressure.pressure_floor_pa ({pressure_floor_pa})"),
                ));
            }
        }
        Ok(x0)
    }

    /// The on/off pair's own parameters: the mid-stroke volume `v0`, the friction's
    /// regularisation `v_eps`, and the valve and orifice sections as read.
    fn onoff_params(&self, v0: f64, v_eps: f64) -> OnOffParams {
        let (v, o) = (&self.valve, &self.orifice);
        OnOffParams {
            volume_mid_m3: v0,
            v_eps_m_s: v_eps,
            turns_1: o.turns_1,
            turns_2: o.turns_2,
            fit_ext: o.fit_ext,
            fit_ret: o.fit_ret,
            p_lin_pa: o.p_lin_pa,
            open_delay_s: v.open_delay_s,
            open_ramp_s: v.open_ramp_s,
            close_delay_s: v.close_delay_s,
            close_ramp_s: v.close_ramp_s,
            x_pflow_m: v.x_pflow_m,
            x_pmax_m: v.x_pmax_m,
            min_period_s: v.min_period_s,
            allow_float: v.allow_float,
            initial_p1_pa: self.initial.p1_pa,
        }
    }

    /// The file that resolves to these values (`p.onoff` set): every section and key.
    pub fn of(
        p: &Params,
        o: &OnOffParams,
        initial_position_m: f64,
        server: &ServerSettings,
    ) -> OnOffFile {
        server_sections!(literal: OnOffFile {
            name: p.name.clone(),
            pressure: PressureSection {
                supply_pa: p.supply_pa,
                return_pa: p.return_pa,
                ambient_pa: p.ambient_pa,
                pressure_floor_pa: p.pressure_floor_pa,
            },
            cylinder: CylinderSection {
                area_head_m2: p.area_head_m2,
                area_rod_m2: p.area_rod_m2,
                stroke_m: p.stroke_m,
                volume_mid_m3: o.volume_mid_m3,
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
                v_eps_m_s: o.v_eps_m_s,
            },
            valve: ValveSection {
                kind: ValveKind::OnOffPair,
                open_delay_s: o.open_delay_s,
                open_ramp_s: o.open_ramp_s,
                close_delay_s: o.close_delay_s,
                close_ramp_s: o.close_ramp_s,
                x_pflow_m: o.x_pflow_m,
                x_pmax_m: o.x_pmax_m,
                min_period_s: o.min_period_s,
                allow_float: o.allow_float,
            },
            orifice: OrificeSection {
                turns_1: o.turns_1,
                turns_2: o.turns_2,
                fit_ext: o.fit_ext,
                fit_ret: o.fit_ret,
                p_lin_pa: o.p_lin_pa,
            },
            leak: LeakSection {
                internal_m3_s_pa: p.leak_internal_m3_s_pa,
                external_m3_s_pa: p.leak_external_m3_s_pa,
            },
            simulation: SimulationSection {
                tick_s: p.tick_s,
                substep_s: p.reference_dt_s,
                integrator: p.integrator,
            },
            initial: InitialSection {
                position_m: initial_position_m,
                p1_pa: o.initial_p1_pa,
            },
        }, ServerFile::of(server))
    }
}
