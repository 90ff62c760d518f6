//! Configuration: `hil-config/*.toml` parsed strictly and validated into typed parameters.
//!
//! Every error is one line naming the file, the key, the value and the rule. Nothing here
//! panics on user input. Any key can be overridden from the command line
//! (`--set valve.zeta=0.5`) and goes through the same checks.

pub mod reader;
pub mod server;

use std::collections::BTreeSet;
use std::path::Path;

pub use reader::{apply_overrides, Reader};
pub use server::{
    IpcSettings, LimitSettings, ModelInvalidAction, OverrunPolicy, RtSettings, ServerSettings,
    SoakSettings, TelemetrySettings, WatchdogAction, WatchdogSettings,
};

use crate::model::{FrictionCompensation, Integrator, Params, PumpCurve};

/// A configuration or scenario error: one line, naming the file, the key, the value and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is not valid TOML.
    #[error("{file}:{line}: TOML syntax error: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// 1-based line of the error.
        line: usize,
        /// The parser's message.
        message: String,
    },
    /// A key the schema does not know.
    #[error("{file}: {key}: unknown key (known here: {known})")]
    UnknownKey {
        /// The file.
        file: String,
        /// The dotted key.
        key: String,
        /// The keys accepted in that table.
        known: String,
    },
    /// A required key is absent.
    #[error("{file}: {key}: missing key (expected {expected})")]
    MissingKey {
        /// The file.
        file: String,
        /// The dotted key.
        key: String,
        /// What was expected.
        expected: &'static str,
    },
    /// A value of the wrong TOML type.
    #[error("{file}: {key} = {value}: expected {expected}, found {found}")]
    WrongType {
        /// The file.
        file: String,
        /// The dotted key.
        key: String,
        /// The value found.
        value: String,
        /// What was expected.
        expected: &'static str,
        /// What was found.
        found: &'static str,
    },
    /// A value that breaks a rule.
    #[error("{file}: {key} = {value}: {rule}")]
    Invalid {
        /// The file.
        file: String,
        /// The dotted key.
        key: String,
        /// The value found.
        value: String,
        /// The rule broken.
        rule: String,
    },
    /// A malformed `--set` argument.
    #[error("--set {arg}: {why}")]
    BadOverride {
        /// The argument as given.
        arg: String,
        /// What is wrong with it.
        why: String,
    },
}

/// Most reference-model substeps per tick (`simulation.reference_dt_s` >= `tick_s` / this): a
/// smaller step is far below any useful accuracy and would take seconds per simulated tick.
pub const MAX_REFERENCE_SUBSTEPS: f64 = 100_000.0;

/// Reads and parses a TOML file into a table.
pub fn read_toml(path: &Path) -> Result<toml::Table, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
        file: file.clone(),
        reason: e.to_string(),
    })?;
    parse_toml(&file, &text)
}

/// Parses TOML text (named `file` in errors) into a table.
pub fn parse_toml(file: &str, text: &str) -> Result<toml::Table, ConfigError> {
    text.parse::<toml::Table>().map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
            .unwrap_or(0);
        ConfigError::Syntax {
            file: file.to_string(),
            line,
            message: e.message().replace('\n', " ").trim().to_string(),
        }
    })
}

/// A fully resolved and validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct HilConfig {
    /// Where it was loaded from (for messages).
    pub source: String,
    /// The plant parameters.
    pub params: Params,
    /// Initial piston position, m.
    pub initial_position_m: f64,
    /// Real-time server settings (optional sections, defaults documented per key).
    pub server: ServerSettings,
    /// Directory of the parameter file (relative paths in it resolve from here).
    pub base_dir: std::path::PathBuf,
}

impl HilConfig {
    /// The iceoryx2 configuration file to use, if any (absolute: resolved against the
    /// parameter file's directory when loaded).
    pub fn iceoryx2_config_path(&self) -> Option<std::path::PathBuf> {
        let p = &self.server.ipc.iceoryx2_config;
        if p.is_empty() {
            None
        } else {
            Some(std::path::PathBuf::from(p))
        }
    }

    /// Loads `path`, applies `--set` overrides and validates everything.
    pub fn load(path: &Path, sets: &[String]) -> Result<HilConfig, ConfigError> {
        let mut table = read_toml(path)?;
        let overridden = apply_overrides(&mut table, sets)?;
        Self::from_table(&path.display().to_string(), &table, &overridden)
    }

    /// Loads configuration TOML text (named `label` in errors, e.g. a recording's embedded
    /// configuration), applies `--set` overrides and validates everything.
    pub fn from_text(label: &str, text: &str, sets: &[String]) -> Result<HilConfig, ConfigError> {
        let mut table = parse_toml(label, text)?;
        let overridden = apply_overrides(&mut table, sets)?;
        Self::from_table(label, &table, &overridden)
    }

    /// Validates a parsed table (named `file` in errors).
    pub fn from_table(
        file: &str,
        table: &toml::Table,
        overridden: &BTreeSet<String>,
    ) -> Result<HilConfig, ConfigError> {
        let mut root = Reader::root(file, table, overridden);
        let name = root.str("name")?.to_string();

        let mut pr = root.section("pressure")?;
        let supply_pa = pr.positive("supply_pa")?;
        let return_pa = pr.non_negative("return_pa")?;
        if return_pa >= supply_pa {
            return Err(pr.invalid(
                "return_pa",
                return_pa,
                format!("must be < pressure.supply_pa ({supply_pa})"),
            ));
        }
        let ambient_pa = pr.non_negative("ambient_pa")?;
        let pressure_floor_pa = pr.non_negative("pressure_floor_pa")?;
        if pressure_floor_pa > return_pa {
            return Err(pr.invalid(
                "pressure_floor_pa",
                pressure_floor_pa,
                format!("must be <= pressure.return_pa ({return_pa})"),
            ));
        }
        pr.finish()?;

        let pump = match root.opt_section("pump")? {
            None => None,
            Some(mut pu) => {
                let speed_pct = pu.f64_array("speed_pct")?;
                let supply = pu.f64_array("supply_pa")?;
                let ret = pu.f64_array("return_pa")?;
                if speed_pct.is_empty() {
                    return Err(pu.invalid("speed_pct", "[]", "needs at least one point"));
                }
                if supply.len() != speed_pct.len() || ret.len() != speed_pct.len() {
                    return Err(pu.invalid(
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
                        return Err(pu.invalid(
                            "speed_pct",
                            format!("{:?}", speed_pct),
                            "must be strictly increasing",
                        ));
                    }
                }
                for (i, (s, r)) in supply.iter().zip(&ret).enumerate() {
                    if *r < 0.0 || *r >= *s {
                        return Err(pu.invalid(
                            &format!("return_pa[{i}]"),
                            r,
                            format!("must be >= 0 and < supply_pa[{i}] ({s})"),
                        ));
                    }
                }
                pu.finish()?;
                Some(PumpCurve {
                    speed_pct,
                    supply_pa: supply,
                    return_pa: ret,
                })
            }
        };

        let mut cy = root.section("cylinder")?;
        let area_head_m2 = cy.positive("area_head_m2")?;
        let area_rod_m2 = cy.positive("area_rod_m2")?;
        let stroke_m = cy.positive("stroke_m")?;
        let pipe_volume_m3 = cy.positive("pipe_volume_m3")?;
        let mass_kg = cy.positive("mass_kg")?;
        cy.finish()?;

        let mut fl = root.section("fluid")?;
        let fluid = fl.str("name")?.to_string();
        let density_kg_m3 = fl.positive("density_kg_m3")?;
        let bulk_modulus_pa = fl.positive("bulk_modulus_pa")?;
        fl.finish()?;

        let mut fr = root.section("friction")?;
        let viscous_n_s_per_m = fr.non_negative("viscous_n_s_per_m")?;
        let coulomb_n = fr.non_negative("coulomb_n")?;
        let static_n = fr.non_negative("static_n")?;
        if static_n < coulomb_n {
            return Err(fr.invalid(
                "static_n",
                static_n,
                format!("breakaway friction must be >= friction.coulomb_n ({coulomb_n})"),
            ));
        }
        fr.finish()?;

        let mut va = root.section("valve")?;
        let valve_wn_rad_s = va.positive("wn_rad_s")?;
        let valve_zeta = va.positive("zeta")?;
        let valve_i_max_ma = va.positive("i_max_ma")?;
        let valve_deadband_ma = va.non_negative("deadband_ma")?;
        if valve_deadband_ma >= valve_i_max_ma {
            return Err(va.invalid(
                "deadband_ma",
                valve_deadband_ma,
                format!("must be < valve.i_max_ma ({valve_i_max_ma})"),
            ));
        }
        let valve_fn_per_ma = va.positive("fn_per_ma")?;
        let valve_p_tr_pa = va.positive("p_tr_pa")?;
        let valve_null_bias_ma = va.f64("null_bias_ma")?;
        va.finish()?;

        let mut lk = root.section("leak")?;
        let leak_internal_m3_s_pa = lk.non_negative("internal_m3_s_pa")?;
        let leak_external_m3_s_pa = lk.non_negative("external_m3_s_pa")?;
        lk.finish()?;

        let mut si = root.section("simulation")?;
        let tick_s = si.positive("tick_s")?;
        let reference_dt_s = si.positive("reference_dt_s")?;
        if reference_dt_s > tick_s {
            return Err(si.invalid(
                "reference_dt_s",
                reference_dt_s,
                format!("must be <= simulation.tick_s ({tick_s})"),
            ));
        }
        if (tick_s / reference_dt_s).round() > MAX_REFERENCE_SUBSTEPS {
            return Err(si.invalid(
                "reference_dt_s",
                reference_dt_s,
                format!(
                    "must be >= simulation.tick_s / {MAX_REFERENCE_SUBSTEPS} ({:e}): at most {MAX_REFERENCE_SUBSTEPS} reference substeps per tick",
                    tick_s / MAX_REFERENCE_SUBSTEPS
                ),
            ));
        }
        let integrator = match si.choice("integrator", &["rk4", "euler"])? {
            "euler" => Integrator::Euler,
            _ => Integrator::Rk4,
        };
        let friction_compensation =
            match si.choice("friction_compensation", &["previous_velocity", "paper"])? {
                "paper" => FrictionCompensation::Paper,
                _ => FrictionCompensation::PreviousVelocity,
            };
        let simplified_leakage = si.bool("simplified_leakage")?;
        si.finish()?;

        let mut ini = root.section("initial")?;
        let initial_position_m = ini.non_negative("position_m")?;
        if initial_position_m > stroke_m {
            return Err(ini.invalid(
                "position_m",
                initial_position_m,
                format!("must be within the stroke [0, {stroke_m}]"),
            ));
        }
        ini.finish()?;
        let mut server = ServerSettings::read(&mut root, &name, tick_s)?;
        root.finish()?;
        // Resolve the iceoryx2 file against this file's directory once, as an absolute path,
        // so a configuration snapshot (recordings, `ehas-hil config`) finds it from anywhere.
        let base_dir = Path::new(file)
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_default();
        if !server.ipc.iceoryx2_config.is_empty() {
            let joined = base_dir.join(&server.ipc.iceoryx2_config);
            let abs = std::fs::canonicalize(&joined).unwrap_or_else(|_| {
                std::env::current_dir()
                    .map(|d| d.join(&joined))
                    .unwrap_or(joined.clone())
            });
            server.ipc.iceoryx2_config = abs.display().to_string();
        }

        Ok(HilConfig {
            source: file.to_string(),
            params: Params {
                name,
                supply_pa,
                return_pa,
                ambient_pa,
                pressure_floor_pa,
                pump,
                area_head_m2,
                area_rod_m2,
                stroke_m,
                pipe_volume_m3,
                mass_kg,
                bulk_modulus_pa,
                fluid,
                density_kg_m3,
                viscous_n_s_per_m,
                coulomb_n,
                static_n,
                valve_wn_rad_s,
                valve_zeta,
                valve_i_max_ma,
                valve_deadband_ma,
                valve_fn_per_ma,
                valve_p_tr_pa,
                valve_null_bias_ma,
                leak_internal_m3_s_pa,
                leak_external_m3_s_pa,
                reference_dt_s,
                tick_s,
                integrator,
                friction_compensation,
                simplified_leakage,
            },
            initial_position_m,
            server,
            base_dir: Path::new(file)
                .parent()
                .map(|p| p.to_path_buf())
                .unwrap_or_default(),
        })
    }

    /// The resolved configuration as TOML, loadable again by [`HilConfig::load`] (used to
    /// snapshot the exact configuration of a run).
    pub fn to_toml(&self) -> String {
        use toml::Value as V;
        let p = &self.params;
        let f = V::Float;
        let mut root = toml::Table::new();
        root.insert("name".into(), V::String(p.name.clone()));
        let mut sec = |name: &str, items: Vec<(&str, V)>| {
            let t: toml::Table = items.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
            root.insert(name.into(), V::Table(t));
        };
        sec(
            "pressure",
            vec![
                ("supply_pa", f(p.supply_pa)),
                ("return_pa", f(p.return_pa)),
                ("ambient_pa", f(p.ambient_pa)),
                ("pressure_floor_pa", f(p.pressure_floor_pa)),
            ],
        );
        if let Some(pump) = &p.pump {
            let arr = |xs: &[f64]| V::Array(xs.iter().map(|x| V::Float(*x)).collect());
            sec(
                "pump",
                vec![
                    ("speed_pct", arr(&pump.speed_pct)),
                    ("supply_pa", arr(&pump.supply_pa)),
                    ("return_pa", arr(&pump.return_pa)),
                ],
            );
        }
        sec(
            "cylinder",
            vec![
                ("area_head_m2", f(p.area_head_m2)),
                ("area_rod_m2", f(p.area_rod_m2)),
                ("stroke_m", f(p.stroke_m)),
                ("pipe_volume_m3", f(p.pipe_volume_m3)),
                ("mass_kg", f(p.mass_kg)),
            ],
        );
        sec(
            "fluid",
            vec![
                ("name", V::String(p.fluid.clone())),
                ("density_kg_m3", f(p.density_kg_m3)),
                ("bulk_modulus_pa", f(p.bulk_modulus_pa)),
            ],
        );
        sec(
            "friction",
            vec![
                ("viscous_n_s_per_m", f(p.viscous_n_s_per_m)),
                ("coulomb_n", f(p.coulomb_n)),
                ("static_n", f(p.static_n)),
            ],
        );
        sec(
            "valve",
            vec![
                ("wn_rad_s", f(p.valve_wn_rad_s)),
                ("zeta", f(p.valve_zeta)),
                ("i_max_ma", f(p.valve_i_max_ma)),
                ("deadband_ma", f(p.valve_deadband_ma)),
                ("fn_per_ma", f(p.valve_fn_per_ma)),
                ("p_tr_pa", f(p.valve_p_tr_pa)),
                ("null_bias_ma", f(p.valve_null_bias_ma)),
            ],
        );
        sec(
            "leak",
            vec![
                ("internal_m3_s_pa", f(p.leak_internal_m3_s_pa)),
                ("external_m3_s_pa", f(p.leak_external_m3_s_pa)),
            ],
        );
        sec(
            "simulation",
            vec![
                ("tick_s", f(p.tick_s)),
                ("reference_dt_s", f(p.reference_dt_s)),
                ("integrator", V::String(p.integrator.as_str().into())),
                (
                    "friction_compensation",
                    V::String(p.friction_compensation.as_str().into()),
                ),
                ("simplified_leakage", V::Boolean(p.simplified_leakage)),
            ],
        );
        sec("initial", vec![("position_m", f(self.initial_position_m))]);
        for (name, table) in self.server.to_tables() {
            root.insert(name.into(), V::Table(table));
        }
        toml::to_string(&root).unwrap_or_default()
    }
}
