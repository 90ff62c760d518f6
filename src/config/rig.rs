//! Rig files: a plant of several named actuators, each with its own parameter set.
//!
//! ```toml
//! name = "three-actuators"          # the plant (default service prefix ehas/<name>)
//!
//! [[actuator]]
//! name = "fmv"                      # [A-Za-z0-9_-], 1 to 32 bytes, unique
//! parameters = "../gt-fuel.toml"    # relative to this file, or an inline table
//! mode = "shadow"                   # optional: simplified, reference or shadow
//! [actuator.valve]                  # optional overrides, shaped like the parameter file
//! zeta = 0.8
//!
//! [rt]                              # the plant's server sections: [rt], [ipc], [watchdog],
//! priority = 80                     # [limits], [telemetry], [soak]
//! ```
//!
//! A parameter file included by a rig contributes its plant sections only: its own server
//! sections, if it has any, are ignored (one plant, one set of server settings, the rig's).
//! Every actuator's `simulation.tick_s` must be equal (one plant, one clock). `--set
//! actuator.<name>.<section>.<key>=<value>` reaches one actuator; a plant-section key without
//! the prefix reaches the only actuator of a one-actuator rig; server keys (`rt.priority`)
//! reach the rig.
//!
//! [`HilConfig::to_toml`] writes a rig with every parameter set inlined (`parameters` as a
//! table), so the text alone (a recording's header) loads again without the files.

use std::collections::BTreeSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::de::Ctx;
use super::schema::{ConfigFile, PLANT_SECTIONS, SERVER_SECTIONS};
use super::server::{server_sections, ServerFile};
use super::{apply_overrides, read_toml, ActuatorConfig, ConfigError, HilConfig};
use crate::model::Params;
use crate::rt::engine::PlantMode;
use crate::wire::{ACTUATOR_NAME_BYTES, MAX_ACTUATORS};

server_sections! { part:
    /// The root of a rig file without its `[[actuator]]` tables (the server sections last).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct RigFile {
        /// The plant's name.
        pub name: String,
        /// Free text (informative).
        pub description: Option<String>,
    }
}

/// Whether a parsed file is a rig (it has `[[actuator]]` tables).
pub fn is_rig(table: &toml::Table) -> bool {
    table.contains_key("actuator")
}

/// The naming rule of an actuator: 1 to [`ACTUATOR_NAME_BYTES`] bytes of `[A-Za-z0-9_-]`
/// (`Err` says which part is broken).
pub fn check_actuator_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("an actuator name must not be empty".into());
    }
    if name.len() > ACTUATOR_NAME_BYTES {
        return Err(format!(
            "an actuator name is at most {ACTUATOR_NAME_BYTES} bytes ({} here)",
            name.len()
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        return Err(format!(
            "an actuator name has only the characters A-Z a-z 0-9 _ - ({c:?} is not one)"
        ));
    }
    Ok(())
}

/// The `--set` arguments of a rig, sorted: the rig's own (server keys), and per actuator name
/// the ones with `actuator.<name>.` taken off.
struct RigSets {
    root: Vec<String>,
    per_actuator: Vec<(String, String)>,
}

fn split_sets(file: &str, sets: &[String], names: &[String]) -> Result<RigSets, ConfigError> {
    let mut out = RigSets {
        root: Vec::new(),
        per_actuator: Vec::new(),
    };
    for arg in sets {
        let key = arg.split_once('=').map(|(k, _)| k.trim()).unwrap_or("");
        if let Some(rest) = key.strip_prefix("actuator.") {
            let Some((name, _)) = rest.split_once('.') else {
                return Err(ConfigError::BadOverride {
                    arg: arg.clone(),
                    why: "expected actuator.<name>.<section>.<key>=<value>".into(),
                });
            };
            if !names.iter().any(|n| n == name) {
                return Err(ConfigError::BadOverride {
                    arg: arg.clone(),
                    why: format!(
                        "{file} has no actuator {name:?} (it has {})",
                        names.join(", ")
                    ),
                });
            }
            let stripped = arg.trim_start()[("actuator.".len() + name.len() + 1)..].to_string();
            let section = rest[name.len() + 1..].split('.').next().unwrap_or("");
            if SERVER_SECTIONS.contains(&section) {
                // an actuator has no server sections of its own: the rig's are the plant's
                return Err(ConfigError::BadOverride {
                    arg: arg.clone(),
                    why: format!(
                        "[{section}] is a section of the rig, not of an actuator: set {stripped}"
                    ),
                });
            }
            out.per_actuator.push((name.to_string(), stripped));
            continue;
        }
        let section = key.split('.').next().unwrap_or("");
        if PLANT_SECTIONS.contains(&section) {
            if names.len() == 1 {
                out.per_actuator.push((names[0].clone(), arg.clone()));
                continue;
            }
            return Err(ConfigError::BadOverride {
                arg: arg.clone(),
                why: format!(
                    "{file} has {} actuators: name one, e.g. actuator.{}.{key}",
                    names.len(),
                    names.first().map(String::as_str).unwrap_or("NAME")
                ),
            });
        }
        out.root.push(arg.clone());
    }
    Ok(out)
}

/// Loads a rig from its parsed root table (`file` names it in errors, `base_dir` is where
/// relative parameter paths resolve).
pub fn load_rig(
    file: &str,
    base_dir: &Path,
    table: &toml::Table,
    sets: &[String],
) -> Result<HilConfig, ConfigError> {
    let mut root = table.clone();
    let list = root.remove("actuator");
    let items = actuator_items(file, list.as_ref())?;
    // names first: --set needs them, and duplicates are refused before anything is read
    let (names, tables) = actuator_names(file, items)?;

    let sets = split_sets(file, sets, &names)?;
    let overridden = apply_overrides(&mut root, &sets.root)?;
    let ctx = Ctx {
        file,
        overridden: &overridden,
        rig_overrides: None,
    };
    let rig: RigFile = ctx.read(&root)?;

    let mut actuators: Vec<ActuatorConfig> = Vec::with_capacity(items.len());
    for (i, (name, t)) in names.iter().zip(&tables).enumerate() {
        // `actuator.<name>.mode=...` sets the actuator's own key; the rest reach its parameters
        let (own, mine): (Vec<String>, Vec<String>) = sets
            .per_actuator
            .iter()
            .filter(|(n, _)| n == name)
            .map(|(_, s)| s.clone())
            .partition(|s| s.split_once('=').is_some_and(|(k, _)| k.trim() == "mode"));
        let mut t = (*t).clone();
        apply_overrides(&mut t, &own)?;
        actuators.push(actuator(file, base_dir, i, name, &t, &mine)?);
    }
    let tick_s = one_clock(file, &actuators)?;
    let server = rig.server().resolve(&ctx, &rig.name, tick_s)?;
    Ok(HilConfig {
        source: file.to_string(),
        name: rig.name,
        base_dir: base_dir.to_path_buf(),
        server,
        actuators,
    })
}

/// The `[[actuator]]` array of a rig: present, not empty, at most [`MAX_ACTUATORS`].
fn actuator_items<'t>(
    file: &str,
    list: Option<&'t toml::Value>,
) -> Result<&'t [toml::Value], ConfigError> {
    let items = match list {
        Some(toml::Value::Array(a)) => a.as_slice(),
        Some(v) => {
            return Err(ConfigError::Invalid {
                file: file.into(),
                key: "actuator".into(),
                value: v.to_string(),
                rule: "expected an array of tables ([[actuator]])".into(),
            })
        }
        None => &[],
    };
    if items.is_empty() {
        return Err(ConfigError::Invalid {
            file: file.into(),
            key: "actuator".into(),
            value: "[]".into(),
            rule: "a rig needs at least one [[actuator]]".into(),
        });
    }
    if items.len() > MAX_ACTUATORS {
        return Err(ConfigError::Invalid {
            file: file.into(),
            key: "actuator".into(),
            value: format!("{} actuators", items.len()),
            rule: format!("a plant has at most {MAX_ACTUATORS} actuators (MAX_ACTUATORS)"),
        });
    }
    Ok(items)
}

/// The actuators' names and tables, in file order: each a table with a valid, unique name.
fn actuator_names<'t>(
    file: &str,
    items: &'t [toml::Value],
) -> Result<(Vec<String>, Vec<&'t toml::Table>), ConfigError> {
    let mut names: Vec<String> = Vec::with_capacity(items.len());
    let mut tables: Vec<&toml::Table> = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let key = format!("actuator[{i}]");
        let toml::Value::Table(t) = item else {
            return Err(ConfigError::Invalid {
                file: file.into(),
                key,
                value: item.to_string(),
                rule: "expected a table ([[actuator]])".into(),
            });
        };
        let name = match t.get("name") {
            Some(toml::Value::String(s)) => s.clone(),
            Some(v) => {
                return Err(ConfigError::WrongType {
                    file: file.into(),
                    key: format!("{key}.name"),
                    value: v.to_string(),
                    expected: "a string",
                    found: "another type",
                })
            }
            None => {
                return Err(ConfigError::MissingKey {
                    file: file.into(),
                    key: format!("{key}.name"),
                    expected: "a string (the actuator's name)",
                })
            }
        };
        if let Err(rule) = check_actuator_name(&name) {
            return Err(ConfigError::Invalid {
                file: file.into(),
                key: format!("{key}.name"),
                value: format!("{name:?}"),
                rule,
            });
        }
        if let Some(j) = names.iter().position(|n| *n == name) {
            return Err(ConfigError::Invalid {
                file: file.into(),
                key: format!("{key}.name"),
                value: format!("{name:?}"),
                rule: format!("duplicate actuator name (actuator[{j}] has it too)"),
            });
        }
        names.push(name);
        tables.push(t);
    }
    Ok((names, tables))
}

/// The plant's tick: every actuator's `simulation.tick_s`, which must be equal.
fn one_clock(file: &str, actuators: &[ActuatorConfig]) -> Result<f64, ConfigError> {
    let tick_s = actuators[0].params.tick_s;
    for a in &actuators[1..] {
        if a.params.tick_s != tick_s {
            return Err(ConfigError::Invalid {
                file: file.into(),
                key: format!("actuator.{}.simulation.tick_s", a.name),
                value: a.params.tick_s.to_string(),
                rule: format!(
                    "must equal actuator.{}.simulation.tick_s ({tick_s}): one plant runs on one clock",
                    actuators[0].name
                ),
            });
        }
    }
    Ok(tick_s)
}

/// Deep-merges `over` into `base` (tables key by key, anything else replaced).
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The keys of an `[[actuator]]` table other than its plant sections ([`PLANT_SECTIONS`]).
const ACTUATOR_KEYS: [&str; 3] = ["name", "parameters", "mode"];

/// The rule an actuator's `mode` breaks when it names no plant mode: one of
/// [`PlantMode::ALL`].
fn mode_rule() -> String {
    let names: Vec<&str> = PlantMode::ALL.iter().map(|m| m.as_str()).collect();
    format!("must be one of {}", names.join(", "))
}

/// One `[[actuator]]` table (the actuator `name`, the `here`-th of `file`): its errors name
/// the key as `<here>.<key>` in the rig file.
struct Entry<'a> {
    file: &'a str,
    here: String,
    name: &'a str,
    table: &'a toml::Table,
}

impl Entry<'_> {
    /// The full key of `key` of this table (`actuator[i].key`).
    fn key(&self, key: &str) -> String {
        format!("{}.{key}", self.here)
    }

    /// An `Invalid` error: `value` of `key` breaks `rule`.
    fn invalid(&self, key: &str, value: String, rule: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.into(),
            key: self.key(key),
            value,
            rule: rule.into(),
        }
    }

    /// Refuses the first key that is neither one of [`ACTUATOR_KEYS`] nor a plant section.
    fn check_keys(&self) -> Result<(), ConfigError> {
        let known = |k: &str| ACTUATOR_KEYS.contains(&k) || PLANT_SECTIONS.contains(&k);
        let Some(k) = self.table.keys().find(|k| !known(k)) else {
            return Ok(());
        };
        let mut all: Vec<&str> = ACTUATOR_KEYS
            .iter()
            .chain(PLANT_SECTIONS)
            .copied()
            .collect();
        all.sort_unstable();
        Err(ConfigError::UnknownKey {
            file: self.file.into(),
            key: self.key(k),
            known: all.join(", "),
        })
    }

    /// The actuator's own `mode` (optional): a plant mode by name.
    fn mode(&self) -> Result<Option<PlantMode>, ConfigError> {
        match self.table.get("mode") {
            None => Ok(None),
            Some(toml::Value::String(s)) => PlantMode::from_name(s)
                .map(Some)
                .ok_or_else(|| self.invalid("mode", format!("{s:?}"), mode_rule())),
            Some(v) => Err(self.invalid("mode", v.to_string(), mode_rule())),
        }
    }

    /// The parameter set as written, with the label its errors name: the file `parameters`
    /// names (relative to `base_dir`, the rig's folder) or the inline table.
    fn parameter_set(&self, base_dir: &Path) -> Result<(String, toml::Table), ConfigError> {
        let (file, name) = (self.file, self.name);
        match self.table.get("parameters") {
            Some(toml::Value::String(p)) => {
                let path = base_dir.join(p);
                if !path.is_file() {
                    let rule = format!(
                        "no such parameter file ({}; paths are relative to the rig file)",
                        path.display()
                    );
                    return Err(self.invalid("parameters", format!("{p:?}"), rule));
                }
                let label = format!("{file}: actuator {name} ({})", path.display());
                Ok((label, read_toml(&path)?))
            }
            Some(toml::Value::Table(inline)) => Ok((
                format!("{file}: actuator {name} (inline parameters)"),
                inline.clone(),
            )),
            Some(v) => Err(self.invalid(
                "parameters",
                v.to_string(),
                "expected the path of a parameter file, or a table",
            )),
            None => Err(ConfigError::MissingKey {
                file: file.into(),
                key: self.key("parameters"),
                expected: "the path of a parameter file (relative to the rig file)",
            }),
        }
    }

    /// The plant sections this table overrides (each must be a table), as one table to merge
    /// into the parameter set.
    fn overrides(&self) -> Result<toml::Table, ConfigError> {
        let mut over = toml::Table::new();
        for s in PLANT_SECTIONS {
            match self.table.get(*s) {
                Some(toml::Value::Table(o)) => {
                    over.insert(s.to_string(), toml::Value::Table(o.clone()));
                }
                Some(v) => {
                    return Err(ConfigError::WrongType {
                        file: self.file.into(),
                        key: self.key(s),
                        value: v.to_string(),
                        expected: "a table",
                        found: "another type",
                    })
                }
                None => {}
            }
        }
        Ok(over)
    }

    /// Refuses a `mode` other than reference for an on/off actuator (it has one form).
    fn check_mode_fits(&self, mode: Option<PlantMode>, params: &Params) -> Result<(), ConfigError> {
        if params.onoff.is_some() && matches!(mode, Some(m) if m != PlantMode::Reference) {
            return Err(self.invalid(
                "mode",
                format!("{:?}", mode.map_or("", |m| m.as_str())),
                "an on_off_pair actuator has one form, its full dynamic model (spec 003 section 3): use \"reference\" or leave mode out",
            ));
        }
        Ok(())
    }
}

/// The dotted keys (`section.key`) an override table of sections sets.
fn dotted_keys(over: &toml::Table) -> BTreeSet<String> {
    over.iter()
        .filter_map(|(s, v)| v.as_table().map(|t| (s, t)))
        .flat_map(|(s, t)| t.keys().map(move |k| format!("{s}.{k}")))
        .collect()
}

/// One `[[actuator]]` table resolved: its parameter set without server sections (one plant,
/// the rig's), the table's section overrides merged in, then `sets`, checked as a parameter
/// file whose errors name the rig for the keys the rig set.
fn actuator(
    file: &str,
    base_dir: &Path,
    i: usize,
    name: &str,
    t: &toml::Table,
    sets: &[String],
) -> Result<ActuatorConfig, ConfigError> {
    let entry = Entry {
        file,
        here: format!("actuator[{i}]"),
        name,
        table: t,
    };
    entry.check_keys()?;
    let mode = entry.mode()?;
    let (label, mut params) = entry.parameter_set(base_dir)?;
    for s in SERVER_SECTIONS {
        params.remove(*s);
    }
    let over = entry.overrides()?;
    let override_keys = dotted_keys(&over);
    merge(&mut params, &over);
    let overridden = apply_overrides(&mut params, sets)?;
    let ctx = Ctx {
        file: &label,
        overridden: &overridden,
        rig_overrides: Some((file, name, &override_keys)),
    };
    let resolved = super::schema::resolve_table(&ctx, &params)?;
    entry.check_mode_fits(mode, &resolved.params)?;
    Ok(ActuatorConfig {
        name: name.to_string(),
        params: resolved.params,
        initial_position_m: resolved.initial_position_m,
        mode,
    })
}

/// The rig as a self-contained TOML table: every parameter set inline, the server sections.
pub fn rig_table(cfg: &HilConfig) -> toml::Table {
    let mut root = toml::Table::new();
    root.insert("name".into(), toml::Value::String(cfg.name.clone()));
    let list: Vec<toml::Value> = cfg
        .actuators
        .iter()
        .map(|a| {
            let mut t = toml::Table::new();
            t.insert("name".into(), toml::Value::String(a.name.clone()));
            if let Some(m) = a.mode {
                t.insert("mode".into(), toml::Value::String(m.as_str().into()));
            }
            let (x0, server) = (a.initial_position_m, &cfg.server);
            let inline = match &a.params.onoff {
                Some(o) => toml::Value::try_from(
                    super::onoff::OnOffFile::of(&a.params, o, x0, server).without_server(),
                ),
                None => {
                    toml::Value::try_from(ConfigFile::of(&a.params, x0, server).without_server())
                }
            }
            .unwrap_or_else(|_| toml::Value::Table(toml::Table::new()));
            t.insert("parameters".into(), inline);
            toml::Value::Table(t)
        })
        .collect();
    root.insert("actuator".into(), toml::Value::Array(list));
    // the server sections: each one a table of the root
    if let Ok(toml::Value::Table(server)) = toml::Value::try_from(ServerFile::of(&cfg.server)) {
        root.extend(server);
    }
    root
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mode_rule_names_every_plant_mode_and_each_name_loads() {
        // `PlantMode::ALL` is the list the rule and `from_name` take; clap's variants come
        // from the enum itself, so a mode added to the enum and not to ALL fails here
        let every = <PlantMode as clap::ValueEnum>::value_variants();
        assert_eq!(PlantMode::ALL.as_slice(), every);
        let rule = mode_rule();
        let listed = rule.strip_prefix("must be one of ").unwrap_or_default();
        let names: Vec<&str> = every.iter().map(|m| m.as_str()).collect();
        assert_eq!(listed.split(", ").collect::<Vec<_>>(), names);
        for m in every {
            assert_eq!(PlantMode::from_name(m.as_str()), Some(*m));
        }
    }
}
