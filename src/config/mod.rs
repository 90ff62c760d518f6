//! Configuration: `hil-config/*.toml` parsed strictly and validated into typed parameters.
//!
//! Every error is one line naming the file, the key, the value and the rule. Nothing here
//! panics on user input. Any key can be overridden from the command line
//! (`--set valve.zeta=0.5`) and goes through the same checks.

pub mod de;
pub mod reader;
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
    /// The iceoryx2 configuration file to use, if any. `ipc.iceoryx2_config` is kept as
    /// written (relative to the parameter file), so the resolved configuration, its hash and
    /// a recording's copy do not depend on where the checkout lies; it resolves here, against
    /// the parameter file's directory. A configuration without a file of its own (a
    /// recording's) resolves a relative name against the current directory, then against
    /// `hil-config/` (the directory of the default parameter set).
    pub fn iceoryx2_config_path(&self) -> Option<std::path::PathBuf> {
        let p = Path::new(&self.server.ipc.iceoryx2_config);
        if p.as_os_str().is_empty() {
            return None;
        }
        let here = self.base_dir.join(p);
        let has_file = Path::new(&self.source).is_file();
        if !has_file && self.base_dir.as_os_str().is_empty() && !here.exists() && p.is_relative() {
            let shipped = Path::new("hil-config").join(p);
            if shipped.exists() {
                return Some(shipped);
            }
        }
        Some(here)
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
        let ctx = de::Ctx { file, overridden };
        let parsed: ConfigFile = ctx.read(table)?;
        let resolved = parsed.resolve(&ctx)?;
        Ok(HilConfig {
            source: file.to_string(),
            params: resolved.params,
            initial_position_m: resolved.initial_position_m,
            server: resolved.server,
            base_dir: Path::new(file)
                .parent()
                .map(|p| p.to_path_buf())
                .unwrap_or_default(),
        })
    }

    /// The resolved configuration as a [`ConfigFile`]: every section and key.
    pub fn to_file(&self) -> ConfigFile {
        ConfigFile::of(&self.params, self.initial_position_m, &self.server)
    }

    /// The resolved configuration as TOML, loadable again by [`HilConfig::load`] (used to
    /// snapshot the exact configuration of a run).
    pub fn to_toml(&self) -> String {
        // every value is a finite number, a string, a boolean or a table of them: this
        // serializes; an empty string would fail to load and be noticed there
        toml::to_string(&self.to_file()).unwrap_or_default()
    }
}
