//! Configuration: `hil-config/*.toml` parsed strictly and validated into typed parameters.
//!
//! Every error is one line naming the file, the key, the value and the rule. Nothing here
//! panics on user input. Any key can be overridden from the command line
//! (`--set valve.zeta=0.5`) and goes through the same checks.

pub mod de;
pub mod ehsv;
pub mod lines;
pub mod onoff;
pub mod reader;
pub mod rig;
pub mod ros4;
pub mod rudder;
pub mod schema;
pub mod server;

use std::collections::BTreeSet;
use std::path::Path;

pub use reader::{apply_overrides, Reader};
pub use schema::ConfigFile;
pub use server::{
    IpcSettings, LimitSettings, ModelInvalidAction, OverrunPolicy, RtSettings, ServerSettings,
    SoakSettings, TelemetrySettings, WatchdogAction, WatchdogSettings,
};

use crate::model::Params;
use crate::rt::engine::PlantMode;

/// Most reference-model substeps per tick (`simulation.reference_dt_s` >= `tick_s` / this): a
/// smaller step is far below any useful accuracy and would take seconds per simulated tick.
pub const MAX_REFERENCE_SUBSTEPS: f64 = 100_000.0;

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

/// One actuator of the plant: its name, parameter set, initial state and mode.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorConfig {
    /// Name (`[A-Za-z0-9_-]`, 1 to 32 bytes, unique in the plant).
    pub name: String,
    /// The plant parameters of this actuator.
    pub params: Params,
    /// Initial piston position, m.
    pub initial_position_m: f64,
    /// The mode of this actuator (`None`: the mode the plant is started with).
    pub mode: Option<PlantMode>,
}

impl ActuatorConfig {
    /// This actuator's mode when the plant is started in `plant_mode`.
    pub fn mode_or(&self, plant_mode: PlantMode) -> PlantMode {
        self.mode.unwrap_or(plant_mode)
    }
}

/// A fully resolved and validated configuration: a plant of one or more named actuators and
/// the server settings. A plain parameter set is a plant of one actuator named by its `name`
/// key; a rig file ([`rig`]) lists its actuators in `[[actuator]]` tables.
#[derive(Debug, Clone, PartialEq)]
pub struct HilConfig {
    /// Where it was loaded from (for messages).
    pub source: String,
    /// The plant's name (a parameter set's `name`, or a rig's).
    pub name: String,
    /// Real-time server settings (optional sections, defaults documented per key).
    pub server: ServerSettings,
    /// Directory of the file (relative paths in it resolve from here).
    pub base_dir: std::path::PathBuf,
    /// The actuators, in the plant's order (at least one, at most
    /// [`crate::wire::MAX_ACTUATORS`]).
    pub actuators: Vec<ActuatorConfig>,
}

impl HilConfig {
    /// The iceoryx2 configuration file to use, if any. `ipc.iceoryx2_config` is kept as
    /// written (relative to the parameter file), so the resolved configuration, its hash and
    /// a recording's copy do not depend on where the checkout lies; it resolves here, against
    /// the parameter file's directory. A configuration without a file of its own (a
    /// recording's) resolves a relative name against the current directory, then against
    /// `hil-config/` (the directory of the default parameter set), then `hil-config/rigs/`
    /// (the shipped rigs').
    pub fn iceoryx2_config_path(&self) -> Option<std::path::PathBuf> {
        let p = Path::new(&self.server.ipc.iceoryx2_config);
        if p.as_os_str().is_empty() {
            return None;
        }
        let here = self.base_dir.join(p);
        let has_file = Path::new(&self.source).is_file();
        if !has_file && self.base_dir.as_os_str().is_empty() && !here.exists() && p.is_relative() {
            // a parameter set's name is relative to hil-config/, a rig's to hil-config/rigs/
            for dir in ["hil-config", "hil-config/rigs"] {
                let shipped = Path::new(dir).join(p);
                if shipped.exists() {
                    return Some(shipped);
                }
            }
        }
        Some(here)
    }

    /// Loads `path` (a parameter set or a rig), applies `--set` overrides and validates
    /// everything.
    pub fn load(path: &Path, sets: &[String]) -> Result<HilConfig, ConfigError> {
        let table = read_toml(path)?;
        Self::from_parsed(&path.display().to_string(), table, sets)
    }

    /// Loads configuration TOML text (named `label` in errors, e.g. a recording's embedded
    /// configuration), applies `--set` overrides and validates everything.
    pub fn from_text(label: &str, text: &str, sets: &[String]) -> Result<HilConfig, ConfigError> {
        let table = parse_toml(label, text)?;
        Self::from_parsed(label, table, sets)
    }

    fn from_parsed(
        file: &str,
        mut table: toml::Table,
        sets: &[String],
    ) -> Result<HilConfig, ConfigError> {
        let base_dir = Path::new(file)
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_default();
        if rig::is_rig(&table) {
            return rig::load_rig(file, &base_dir, &table, sets);
        }
        // a plain parameter set: `actuator.<its name>.` reaches it too
        let name = table
            .get("name")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string();
        let prefix = format!("actuator.{name}.");
        let mut stripped = Vec::with_capacity(sets.len());
        for s in sets {
            match s.trim_start().strip_prefix(&prefix) {
                Some(rest) if !name.is_empty() => stripped.push(rest.to_string()),
                // `actuator.<another name>.`: say which actuator the plant has, as a rig does,
                // instead of "actuator: unknown key"
                _ if s.trim_start().starts_with("actuator.") => {
                    let other = s.trim_start()["actuator.".len()..]
                        .split(['.', '='])
                        .next()
                        .unwrap_or("");
                    return Err(ConfigError::BadOverride {
                        arg: s.clone(),
                        why: format!(
                            "{file} is a parameter set, a plant of one actuator named {name:?}, not {other:?}: \
                             use actuator.{name}.<section>.<key> or <section>.<key>"
                        ),
                    });
                }
                _ => stripped.push(s.clone()),
            }
        }
        let sets = stripped;
        let overridden = apply_overrides(&mut table, &sets)?;
        Self::from_table(file, &table, &overridden)
    }

    /// Validates a parsed parameter set (named `file` in errors): a plant of one actuator.
    pub fn from_table(
        file: &str,
        table: &toml::Table,
        overridden: &BTreeSet<String>,
    ) -> Result<HilConfig, ConfigError> {
        let ctx = de::Ctx {
            file,
            overridden,
            rig_overrides: None,
        };
        let resolved = schema::resolve_table(&ctx, table)?;
        if let Err(rule) = rig::check_actuator_name(&resolved.params.name) {
            return Err(ctx.invalid("name", format!("{:?}", resolved.params.name), rule));
        }
        Ok(HilConfig {
            source: file.to_string(),
            name: resolved.params.name.clone(),
            server: resolved.server,
            base_dir: Path::new(file)
                .parent()
                .map(|p| p.to_path_buf())
                .unwrap_or_default(),
            actuators: vec![ActuatorConfig {
                name: resolved.params.name.clone(),
                params: resolved.params,
                initial_position_m: resolved.initial_position_m,
                mode: None,
            }],
        })
    }

    /// Whether this is a plain parameter set (one actuator named like the plant, with no mode
    /// of its own): what [`HilConfig::to_toml`] writes back as a parameter file.
    pub fn is_single_set(&self) -> bool {
        self.actuators.len() == 1
            && self.actuators[0].mode.is_none()
            && self.actuators[0].name == self.name
            && self.actuators[0].params.name == self.name
    }

    /// The plant tick, s (every actuator's `simulation.tick_s`, which are equal).
    pub fn tick_s(&self) -> f64 {
        self.actuators[0].params.tick_s
    }

    /// The first actuator (the only one of a plain parameter set).
    pub fn first(&self) -> &ActuatorConfig {
        &self.actuators[0]
    }

    /// The actuator called `name`, with its index.
    pub fn actuator(&self, name: &str) -> Option<(usize, &ActuatorConfig)> {
        self.actuators
            .iter()
            .enumerate()
            .find(|(_, a)| a.name == name)
    }

    /// The actuators' names, in the plant's order.
    pub fn actuator_names(&self) -> Vec<String> {
        self.actuators.iter().map(|a| a.name.clone()).collect()
    }

    /// A plant of `n` copies of this plant's first actuator, named `<its name>-1` to
    /// `<its name>-n` (or `a1` to `an` when those would be too long), with this plant's
    /// server settings and `iceoryx2_config` resolved to the file it names here (so the
    /// copy's [`HilConfig::to_toml`] can be written anywhere). For soaks of many actuators.
    pub fn replicated(&self, n: usize) -> Result<HilConfig, ConfigError> {
        if n == 0 || n > crate::wire::MAX_ACTUATORS {
            return Err(ConfigError::BadOverride {
                arg: format!("--actuators {n}"),
                why: format!(
                    "a plant has 1 to {} actuators (MAX_ACTUATORS)",
                    crate::wire::MAX_ACTUATORS
                ),
            });
        }
        let a = self.first();
        let long = a.name.len() + 1 + n.to_string().len() > crate::wire::ACTUATOR_NAME_BYTES;
        let mut server = self.server.clone();
        if let Some(p) = self.iceoryx2_config_path() {
            let abs = std::path::absolute(&p).unwrap_or(p);
            server.ipc.iceoryx2_config = abs.display().to_string();
        }
        Ok(HilConfig {
            source: self.source.clone(),
            name: format!("{}-x{n}", self.name),
            server,
            base_dir: self.base_dir.clone(),
            actuators: (1..=n)
                .map(|i| ActuatorConfig {
                    name: if long {
                        format!("a{i}")
                    } else {
                        format!("{}-{i}", a.name)
                    },
                    ..a.clone()
                })
                .collect(),
        })
    }

    /// The one-actuator plant of actuator `i` alone, with this plant's server settings (what
    /// `simulate` and `validate` run per actuator, and what a multi-actuator run must match
    /// actuator by actuator).
    pub fn single(&self, i: usize) -> HilConfig {
        let a = &self.actuators[i];
        HilConfig {
            source: self.source.clone(),
            name: self.name.clone(),
            server: self.server.clone(),
            base_dir: self.base_dir.clone(),
            actuators: vec![a.clone()],
        }
    }

    /// The first actuator's resolved configuration as a [`ConfigFile`]: every section and
    /// key of its parameter set, with the plant's server sections.
    pub fn to_file(&self) -> ConfigFile {
        let a = self.first();
        ConfigFile::of(&a.params, a.initial_position_m, &self.server)
    }

    /// The resolved configuration as TOML, loadable again by [`HilConfig::from_text`] without
    /// any other file (used to snapshot the exact configuration of a run): a parameter file
    /// for a plain parameter set, a rig with every parameter set inlined otherwise.
    pub fn to_toml(&self) -> String {
        // every value is a finite number, a string, a boolean or a table of them: this
        // serializes; an empty string would fail to load and be noticed there
        if let (true, Some(o)) = (self.is_single_set(), &self.first().params.onoff) {
            let a = self.first();
            toml::to_string(&onoff::OnOffFile::of(
                &a.params,
                o,
                a.initial_position_m,
                &self.server,
            ))
            .unwrap_or_default()
        } else if self.is_single_set() {
            toml::to_string(&self.to_file()).unwrap_or_default()
        } else {
            toml::to_string(&rig::rig_table(self)).unwrap_or_default()
        }
    }
}
