//! A strict reader over a parsed TOML table: every key is accounted for, and every error
//! names the file, the full key, the value and the rule.

use std::collections::BTreeSet;

use super::ConfigError;

/// Reads one TOML table (a file's root or a section), remembering which keys it took so that
/// [`Reader::finish`] can reject the rest as unknown.
pub struct Reader<'a> {
    file: &'a str,
    prefix: String,
    table: &'a toml::Table,
    used: Vec<String>,
    overridden: &'a BTreeSet<String>,
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date-time",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

impl<'a> Reader<'a> {
    /// A reader over the root table of `file`. `overridden` lists the dotted keys set on the
    /// command line, so their errors say so.
    pub fn root(file: &'a str, table: &'a toml::Table, overridden: &'a BTreeSet<String>) -> Self {
        Reader {
            file,
            prefix: String::new(),
            table,
            used: Vec::new(),
            overridden,
        }
    }

    /// The file this reads (for error messages built outside).
    pub fn file(&self) -> &'a str {
        self.file
    }

    /// The full dotted name of `key` in this table.
    pub fn path(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_string()
        } else {
            format!("{}.{}", self.prefix, key)
        }
    }

    /// The file label for a key: the file, marked when the key came from `--set`.
    fn origin(&self, path: &str) -> String {
        if self.overridden.contains(path) {
            format!("{} (--set {})", self.file, path)
        } else {
            self.file.to_string()
        }
    }

    /// An `Invalid` error for `key` with `value` breaking `rule`.
    pub fn invalid(
        &self,
        key: &str,
        value: impl std::fmt::Display,
        rule: impl Into<String>,
    ) -> ConfigError {
        let path = self.path(key);
        ConfigError::Invalid {
            file: self.origin(&path),
            key: path,
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    fn missing(&self, key: &str, expected: &'static str) -> ConfigError {
        ConfigError::MissingKey {
            file: self.file.to_string(),
            key: self.path(key),
            expected,
        }
    }

    fn wrong_type(&self, key: &str, v: &toml::Value, expected: &'static str) -> ConfigError {
        let path = self.path(key);
        ConfigError::WrongType {
            file: self.origin(&path),
            key: path,
            value: v.to_string(),
            expected,
            found: type_name(v),
        }
    }

    fn take(&mut self, key: &str) -> Option<&'a toml::Value> {
        let v = self.table.get(key);
        if v.is_some() {
            self.used.push(key.to_string());
        }
        v
    }

    /// Whether the table has `key` (without taking it).
    pub fn has(&self, key: &str) -> bool {
        self.table.contains_key(key)
    }

    fn number(&self, key: &str, v: &toml::Value) -> Result<f64, ConfigError> {
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(self.wrong_type(key, other, "a number")),
        };
        if !x.is_finite() {
            return Err(self.invalid(key, x, "must be a finite number (no nan or inf)"));
        }
        Ok(x)
    }

    /// A required finite number (integers are accepted).
    pub fn f64(&mut self, key: &str) -> Result<f64, ConfigError> {
        match self.take(key) {
            Some(v) => self.number(key, v),
            None => Err(self.missing(key, "a number")),
        }
    }

    /// An optional finite number.
    pub fn opt_f64(&mut self, key: &str) -> Result<Option<f64>, ConfigError> {
        match self.take(key) {
            Some(v) => self.number(key, v).map(Some),
            None => Ok(None),
        }
    }

    /// A required number that must be strictly positive.
    pub fn positive(&mut self, key: &str) -> Result<f64, ConfigError> {
        let x = self.f64(key)?;
        if x <= 0.0 {
            return Err(self.invalid(key, x, "must be > 0"));
        }
        Ok(x)
    }

    /// A required number that must be zero or positive.
    pub fn non_negative(&mut self, key: &str) -> Result<f64, ConfigError> {
        let x = self.f64(key)?;
        if x < 0.0 {
            return Err(self.invalid(key, x, "must be >= 0"));
        }
        Ok(x)
    }

    /// A required boolean.
    pub fn bool(&mut self, key: &str) -> Result<bool, ConfigError> {
        match self.take(key) {
            Some(toml::Value::Boolean(b)) => Ok(*b),
            Some(v) => Err(self.wrong_type(key, v, "true or false")),
            None => Err(self.missing(key, "true or false")),
        }
    }

    /// An optional boolean.
    pub fn opt_bool(&mut self, key: &str) -> Result<Option<bool>, ConfigError> {
        if self.has(key) {
            self.bool(key).map(Some)
        } else {
            Ok(None)
        }
    }

    /// A required string.
    pub fn str(&mut self, key: &str) -> Result<&'a str, ConfigError> {
        match self.take(key) {
            Some(toml::Value::String(s)) => Ok(s.as_str()),
            Some(v) => Err(self.wrong_type(key, v, "a string")),
            None => Err(self.missing(key, "a string")),
        }
    }

    /// An optional string.
    pub fn opt_str(&mut self, key: &str) -> Result<Option<&'a str>, ConfigError> {
        if self.has(key) {
            self.str(key).map(Some)
        } else {
            Ok(None)
        }
    }

    /// A required string that must be one of `choices`.
    pub fn choice(
        &mut self,
        key: &str,
        choices: &[&'static str],
    ) -> Result<&'static str, ConfigError> {
        let s = self.str(key)?;
        match choices.iter().find(|c| **c == s) {
            Some(c) => Ok(c),
            None => Err(self.invalid(
                key,
                format!("{s:?}"),
                format!("must be one of {}", choices.join(", ")),
            )),
        }
    }

    /// A required array of finite numbers.
    pub fn f64_array(&mut self, key: &str) -> Result<Vec<f64>, ConfigError> {
        match self.take(key) {
            Some(toml::Value::Array(items)) => {
                let mut out = Vec::with_capacity(items.len());
                for (i, v) in items.iter().enumerate() {
                    let k = format!("{key}[{i}]");
                    out.push(self.number(&k, v)?);
                }
                Ok(out)
            }
            Some(v) => Err(self.wrong_type(key, v, "an array of numbers")),
            None => Err(self.missing(key, "an array of numbers")),
        }
    }

    /// A required sub-table.
    pub fn section(&mut self, key: &str) -> Result<Reader<'a>, ConfigError> {
        match self.opt_section(key)? {
            Some(r) => Ok(r),
            None => Err(self.missing(key, "a table")),
        }
    }

    /// An optional sub-table.
    pub fn opt_section(&mut self, key: &str) -> Result<Option<Reader<'a>>, ConfigError> {
        match self.take(key) {
            Some(toml::Value::Table(t)) => Ok(Some(Reader {
                file: self.file,
                prefix: self.path(key),
                table: t,
                used: Vec::new(),
                overridden: self.overridden,
            })),
            Some(v) => Err(self.wrong_type(key, v, "a table")),
            None => Ok(None),
        }
    }

    /// The raw value of `key`, taken (for callers that parse variants themselves).
    pub fn raw(&mut self, key: &str) -> Option<&'a toml::Value> {
        self.take(key)
    }

    /// A reader over an inline table value found under `key` (for tagged values).
    pub fn sub_reader(&self, key: &str, table: &'a toml::Table) -> Reader<'a> {
        Reader {
            file: self.file,
            prefix: self.path(key),
            table,
            used: Vec::new(),
            overridden: self.overridden,
        }
    }

    /// Rejects every key of this table that was not taken.
    pub fn finish(self) -> Result<(), ConfigError> {
        for key in self.table.keys() {
            if !self.used.iter().any(|u| u == key) {
                let mut known: Vec<&str> = self.used.iter().map(|s| s.as_str()).collect();
                known.sort_unstable();
                let path = self.path(key);
                return Err(ConfigError::UnknownKey {
                    file: self.origin(&path),
                    key: path,
                    known: known.join(", "),
                });
            }
        }
        Ok(())
    }
}

/// Applies `--set a.b.c=value` overrides to a parsed table. The value is read as a TOML value
/// (`0.5`, `true`, `"rk4"`, `[1, 2]`); anything that does not parse is taken as a string.
/// Returns the dotted keys set.
pub fn apply_overrides(
    table: &mut toml::Table,
    sets: &[String],
) -> Result<BTreeSet<String>, ConfigError> {
    let mut keys = BTreeSet::new();
    for arg in sets {
        let Some((path, value)) = arg.split_once('=') else {
            return Err(ConfigError::BadOverride {
                arg: arg.clone(),
                why: "expected KEY=VALUE, for example valve.zeta=0.5".into(),
            });
        };
        let path = path.trim();
        let segments: Vec<&str> = path.split('.').map(str::trim).collect();
        if segments.iter().any(|s| s.is_empty()) {
            return Err(ConfigError::BadOverride {
                arg: arg.clone(),
                why: "empty key segment".into(),
            });
        }
        let value_text = value.trim();
        let parsed = format!("v = {value_text}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value_text.to_string()));
        let mut node = &mut *table;
        for seg in &segments[..segments.len() - 1] {
            let entry = node
                .entry(seg.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            node = match entry {
                toml::Value::Table(t) => t,
                _ => {
                    return Err(ConfigError::BadOverride {
                        arg: arg.clone(),
                        why: format!("{seg} is not a section"),
                    })
                }
            };
        }
        node.insert(segments[segments.len() - 1].to_string(), parsed);
        keys.insert(path.to_string());
    }
    Ok(keys)
}
