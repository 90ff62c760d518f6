//! A serde deserializer over a parsed TOML table whose errors are [`ConfigError`]s: the file,
//! the full dotted key, the value and the rule, exactly as [`super::Reader`] words them.
//!
//! The section structs of [`super::schema`] and [`super::server`] derive `Deserialize` with
//! `deny_unknown_fields`; this deserializer gives their errors the key paths and values serde
//! itself does not carry. Absent keys are offered to the struct as "absent" values, so an
//! `Option` field reads as `None` and any other field fails with a `missing key` error that
//! says what type was expected.

use std::collections::BTreeSet;
use std::fmt;

use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};

use super::ConfigError;

/// Where a configuration comes from: the file label and the keys set on the command line.
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    /// The file (or label) named in errors.
    pub file: &'a str,
    /// Dotted keys set with `--set`, so their errors say so.
    pub overridden: &'a BTreeSet<String>,
    /// Keys an override section of a rig file set for this actuator (the rig file and the
    /// actuator, and the dotted keys), so their errors name the rig, not the parameter file.
    pub rig_overrides: Option<(&'a str, &'a str, &'a BTreeSet<String>)>,
}

impl<'a> Ctx<'a> {
    /// The file label for a key: the file, marked when the key came from `--set`.
    pub fn origin(&self, path: &str) -> String {
        if self.overridden.contains(path) {
            format!("{} (--set {})", self.file, path)
        } else if let Some((rig, actuator, _)) = self
            .rig_overrides
            .filter(|(_, _, keys)| keys.contains(path))
        {
            format!("{rig} (actuator {actuator}'s override {path})")
        } else {
            self.file.to_string()
        }
    }

    /// An `Invalid` error: the value at `path` breaks `rule`.
    pub fn invalid(
        &self,
        path: &str,
        value: impl fmt::Display,
        rule: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            file: self.origin(path),
            key: path.to_string(),
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    /// A checker for the keys of the section `prefix` (`""` for the root).
    pub fn section(&self, prefix: &'a str) -> Check<'a> {
        Check { ctx: *self, prefix }
    }

    /// Deserializes `table` (the file's root) into `T`.
    pub fn read<T: de::DeserializeOwned>(&self, table: &toml::Table) -> Result<T, ConfigError> {
        let de = TableDe {
            ctx: *self,
            prefix: String::new(),
            table,
        };
        T::deserialize(de).map_err(|e| e.into_config(self, "", None))
    }
}

/// Rule checks on the keys of one section, with errors naming the full key.
#[derive(Clone, Copy)]
pub struct Check<'a> {
    ctx: Ctx<'a>,
    prefix: &'a str,
}

impl Check<'_> {
    /// The full dotted name of `key`.
    pub fn path(&self, key: &str) -> String {
        join(self.prefix, key)
    }

    /// An `Invalid` error for `key`.
    pub fn invalid(
        &self,
        key: &str,
        value: impl fmt::Display,
        rule: impl Into<String>,
    ) -> ConfigError {
        self.ctx.invalid(&self.path(key), value, rule)
    }

    /// `x` must be > 0.
    pub fn positive(&self, key: &str, x: f64) -> Result<f64, ConfigError> {
        if x <= 0.0 {
            return Err(self.invalid(key, x, "must be > 0"));
        }
        Ok(x)
    }

    /// `x` must be >= 0.
    pub fn non_negative(&self, key: &str, x: f64) -> Result<f64, ConfigError> {
        if x < 0.0 {
            return Err(self.invalid(key, x, "must be >= 0"));
        }
        Ok(x)
    }

    /// `x` must be a whole number in `lo..=hi`; `rule` is the message when it is not.
    pub fn whole(
        &self,
        key: &str,
        x: f64,
        lo: f64,
        hi: f64,
        rule: &str,
    ) -> Result<u64, ConfigError> {
        if !(lo..=hi).contains(&x) || x.fract() != 0.0 {
            return Err(self.invalid(key, x, rule));
        }
        Ok(x as u64)
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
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

/// An error inside deserialization: finished (with its key) or still to be placed.
#[derive(Debug)]
pub enum DeError {
    /// A finished error.
    Done(ConfigError),
    /// A key the struct does not have.
    UnknownField {
        /// The key.
        field: String,
        /// The struct's keys.
        expected: &'static [&'static str],
    },
    /// A string that is none of the allowed choices.
    UnknownVariant {
        /// The string.
        variant: String,
        /// The choices.
        expected: &'static [&'static str],
    },
    /// A required key the struct did not get.
    Missing(&'static str),
    /// Any other complaint of a `Deserialize` impl.
    Other(String),
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeError::Done(e) => write!(f, "{e}"),
            DeError::UnknownField { field, .. } => write!(f, "{field}: unknown key"),
            DeError::UnknownVariant { variant, .. } => write!(f, "{variant:?}: unknown choice"),
            DeError::Missing(k) => write!(f, "{k}: missing key"),
            DeError::Other(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError::Other(msg.to_string())
    }
    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        DeError::UnknownField {
            field: field.to_string(),
            expected,
        }
    }
    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        DeError::UnknownVariant {
            variant: variant.to_string(),
            expected,
        }
    }
    fn missing_field(field: &'static str) -> Self {
        DeError::Missing(field)
    }
}

impl DeError {
    /// Places the error at `path` (the value there, if any, for the message).
    fn into_config(self, ctx: &Ctx<'_>, path: &str, value: Option<&toml::Value>) -> ConfigError {
        let shown = || value.map(|v| v.to_string()).unwrap_or_default();
        match self {
            DeError::Done(e) => e,
            DeError::UnknownField { field, expected } => {
                let key = join(path, &field);
                let mut known: Vec<&str> = expected.to_vec();
                known.sort_unstable();
                ConfigError::UnknownKey {
                    file: ctx.origin(&key),
                    key,
                    known: known.join(", "),
                }
            }
            DeError::UnknownVariant { variant, expected } => ctx.invalid(
                path,
                format!("{variant:?}"),
                format!("must be one of {}", expected.join(", ")),
            ),
            DeError::Missing(field) => ConfigError::MissingKey {
                file: ctx.file.to_string(),
                key: join(path, field),
                expected: "a value",
            },
            DeError::Other(m) => ctx.invalid(path, shown(), m),
        }
    }
}

/// A table (the root, or a section) deserialized as a struct or a map.
struct TableDe<'a> {
    ctx: Ctx<'a>,
    prefix: String,
    table: &'a toml::Table,
}

impl<'de, 'a> de::Deserializer<'de> for TableDe<'a> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_struct("", &[], visitor)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let mut entries: Vec<(&'a str, Option<&'a toml::Value>)> = self
            .table
            .iter()
            .map(|(k, v)| (k.as_str(), Some(v)))
            .collect();
        for f in fields {
            if !self.table.contains_key(*f) {
                entries.push((f, None));
            }
        }
        let ctx = self.ctx;
        let prefix = self.prefix.clone();
        visitor
            .visit_map(Entries {
                ctx,
                prefix: self.prefix,
                entries: entries.into_iter(),
                value: None,
            })
            .map_err(|e| DeError::Done(e.into_config(&ctx, &prefix, None)))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

/// The keys of a table (present, then the struct's absent ones) offered to a visitor.
struct Entries<'a> {
    ctx: Ctx<'a>,
    prefix: String,
    entries: std::vec::IntoIter<(&'a str, Option<&'a toml::Value>)>,
    value: Option<(&'a str, Option<&'a toml::Value>)>,
}

impl<'de, 'a> MapAccess<'de> for Entries<'a> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let Some((key, value)) = self.entries.next() else {
            return Ok(None);
        };
        self.value = Some((key, value));
        let k: de::value::StrDeserializer<'_, DeError> = key.into_deserializer();
        seed.deserialize(k)
            .map(Some)
            .map_err(|e| DeError::Done(e.into_config(&self.ctx, &self.prefix, None)))
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let (key, value) = self
            .value
            .take()
            .ok_or_else(|| DeError::Other("a value without its key".into()))?;
        seed.deserialize(ValueDe {
            ctx: self.ctx,
            path: join(&self.prefix, key),
            value,
        })
    }
}

/// The elements of an array, keyed `key[i]`.
struct Elements<'a> {
    ctx: Ctx<'a>,
    path: String,
    items: std::iter::Enumerate<std::slice::Iter<'a, toml::Value>>,
}

impl<'de, 'a> SeqAccess<'de> for Elements<'a> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        match self.items.next() {
            None => Ok(None),
            Some((i, v)) => seed
                .deserialize(ValueDe {
                    ctx: self.ctx,
                    path: format!("{}[{i}]", self.path),
                    value: Some(v),
                })
                .map(Some),
        }
    }
}

/// One value (or the absence of one) at a key path.
struct ValueDe<'a> {
    ctx: Ctx<'a>,
    path: String,
    value: Option<&'a toml::Value>,
}

impl<'a> ValueDe<'a> {
    fn missing(&self, expected: &'static str) -> DeError {
        DeError::Done(ConfigError::MissingKey {
            file: self.ctx.file.to_string(),
            key: self.path.clone(),
            expected,
        })
    }

    fn wrong_type(&self, v: &toml::Value, expected: &'static str) -> DeError {
        DeError::Done(ConfigError::WrongType {
            file: self.ctx.origin(&self.path),
            key: self.path.clone(),
            value: v.to_string(),
            expected,
            found: type_name(v),
        })
    }

    /// The value, or a `missing key` error expecting `expected`.
    fn present(&self, expected: &'static str) -> Result<&'a toml::Value, DeError> {
        self.value.ok_or_else(|| self.missing(expected))
    }

    /// A finite number (integers accepted), as the Reader reads one.
    fn number(&self) -> Result<f64, DeError> {
        let v = self.present("a number")?;
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(self.wrong_type(other, "a number")),
        };
        if !x.is_finite() {
            return Err(DeError::Done(self.ctx.invalid(
                &self.path,
                x,
                "must be a finite number (no nan or inf)",
            )));
        }
        Ok(x)
    }

    /// A whole number (an integer, or a float without a fraction).
    fn integer(&self) -> Result<i64, DeError> {
        let x = self.number()?;
        if x.fract() != 0.0 || x.abs() > 9.0e15 {
            return Err(DeError::Done(self.ctx.invalid(
                &self.path,
                x,
                "must be a whole number",
            )));
        }
        Ok(x as i64)
    }

    /// Places an error of a visitor at this key.
    fn place(&self, e: DeError) -> DeError {
        DeError::Done(e.into_config(&self.ctx, &self.path, self.value))
    }
}

macro_rules! integers {
    ($($method:ident)*) => {$(
        fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
            let i = self.integer()?;
            visitor.visit_i64(i).map_err(|e| self.place(e))
        }
    )*};
}

impl<'de, 'a> de::Deserializer<'de> for ValueDe<'a> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let v = self.present("a value")?;
        match v {
            toml::Value::String(s) => visitor.visit_str(s),
            toml::Value::Integer(i) => visitor.visit_i64(*i),
            toml::Value::Float(_) => visitor.visit_f64(self.number()?),
            toml::Value::Boolean(b) => visitor.visit_bool(*b),
            toml::Value::Datetime(d) => visitor.visit_string(d.to_string()),
            toml::Value::Array(_) => return self.deserialize_seq(visitor),
            toml::Value::Table(_) => return self.deserialize_map(visitor),
        }
        .map_err(|e| self.place(e))
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let x = self.number()?;
        visitor.visit_f64(x).map_err(|e| self.place(e))
    }

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_f64(visitor)
    }

    integers! {
        deserialize_i8 deserialize_i16 deserialize_i32 deserialize_i64
        deserialize_u8 deserialize_u16 deserialize_u32 deserialize_u64
    }

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.present("true or false")? {
            toml::Value::Boolean(b) => visitor.visit_bool(*b).map_err(|e| self.place(e)),
            other => Err(self.wrong_type(other, "true or false")),
        }
    }

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.present("a string")? {
            toml::Value::String(s) => visitor.visit_str(s).map_err(|e| self.place(e)),
            other => Err(self.wrong_type(other, "a string")),
        }
    }

    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value {
            None => visitor.visit_none().map_err(|e| self.place(e)),
            Some(_) => visitor.visit_some(self),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.present("an array")? {
            toml::Value::Array(items) => visitor
                .visit_seq(Elements {
                    ctx: self.ctx,
                    path: self.path.clone(),
                    items: items.iter().enumerate(),
                })
                .map_err(|e| self.place(e)),
            other => Err(self.wrong_type(other, "an array")),
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        _len: usize,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_seq(visitor)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _len: usize,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_seq(visitor)
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_struct("", &[], visitor)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        match self.present("a table")? {
            toml::Value::Table(t) => TableDe {
                ctx: self.ctx,
                prefix: self.path.clone(),
                table: t,
            }
            .deserialize_struct(name, fields, visitor),
            other => Err(self.wrong_type(other, "a table")),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        match self.present("a string")? {
            toml::Value::String(s) => {
                let d: de::value::StrDeserializer<'_, DeError> = s.as_str().into_deserializer();
                visitor.visit_enum(d).map_err(|e| self.place(e))
            }
            other => Err(self.wrong_type(other, "a string")),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_unit()
    }

    serde::forward_to_deserialize_any! {
        i128 u128 bytes byte_buf unit unit_struct
    }
}
