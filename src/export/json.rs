//! The JSON side of the MCAP export: JSON schemas and messages generated from the ABI's one
//! table of payload fields ([`crate::wire::layout`]) and from the recorder's own tables of its
//! non-ABI parts (the timing of a [`PlantTick`], the [`AppliedInputs`]).
//!
//! A payload's message is read field by field at the offsets the layout table takes from the
//! compiler (`offset_of!`), so a field added to a payload (and to its table) reaches the
//! export, its schema and the tests by recompiling: no field list is written here.

use serde_json::{json, Map, Value};

use crate::telemetry::tick::{AppliedInputs, MissCause, PlantTick, RxKind};
use crate::wire::layout::{Element, FieldLayout, PayloadLayout, Scalar};

/// The JSON-schema dialect of every schema of the export.
pub const JSON_SCHEMA_DIALECT: &str = "http://json-schema.org/draft-07/schema#";

/// Why a payload cannot be exported as JSON.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum JsonLayoutError {
    /// The payload is not in the layout table.
    #[error("payload {0} is not in src/wire/layout.rs")]
    Unknown(&'static str),
    /// The table disagrees with the Rust type (size), or breaks the ABI rules.
    #[error("payload {name}: {reason}")]
    Layout {
        /// The payload.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// A field of a kind the flat JSON messages do not carry (arrays, nested structs).
    #[error("{payload}.{field}: type {ty} is not a scalar (only flat payloads are exported)")]
    NotFlat {
        /// The payload.
        payload: &'static str,
        /// The field.
        field: &'static str,
        /// Its type.
        ty: String,
    },
}

/// A flat payload of the ABI (a header or an entry: scalar fields only) with its checked
/// layout: turns values of `T` into JSON objects and describes them as a JSON schema.
#[derive(Debug, Clone)]
pub struct FlatPayload<T> {
    layout: PayloadLayout,
    _t: std::marker::PhantomData<fn(&T)>,
}

impl<T: Copy + 'static> FlatPayload<T> {
    /// The layout of the payload called `name` (its Rust name, e.g. `FeedbackEntry`), checked:
    /// the table's size is `T`'s, its fields tile it with no padding, and every field is a
    /// scalar.
    pub fn new(name: &'static str) -> Result<Self, JsonLayoutError> {
        let layout = crate::wire::layout::layouts()
            .into_iter()
            .find(|p| p.name == name)
            .ok_or(JsonLayoutError::Unknown(name))?;
        if layout.size != std::mem::size_of::<T>() {
            return Err(JsonLayoutError::Layout {
                name,
                reason: format!(
                    "the table says {} bytes, the type is {}",
                    layout.size,
                    std::mem::size_of::<T>()
                ),
            });
        }
        layout
            .check_contiguous()
            .map_err(|reason| JsonLayoutError::Layout { name, reason })?;
        if let Some(f) = layout.fields.iter().find(|f| f.ty.len.is_some()) {
            return Err(JsonLayoutError::NotFlat {
                payload: name,
                field: f.name,
                ty: f.ty.doc(),
            });
        }
        if let Some(f) = layout
            .fields
            .iter()
            .find(|f| matches!(f.ty.element, Element::Struct(..)))
        {
            return Err(JsonLayoutError::NotFlat {
                payload: name,
                field: f.name,
                ty: f.ty.doc(),
            });
        }
        Ok(FlatPayload {
            layout,
            _t: std::marker::PhantomData,
        })
    }

    /// The table behind it.
    pub fn layout(&self) -> &PayloadLayout {
        &self.layout
    }

    /// The bytes of `v`.
    fn bytes<'a>(&self, v: &'a T) -> &'a [u8] {
        // SAFETY: `new` checked that `T` is exactly as large as the table's payload and that
        // the payload's fields tile it with no gap and no trailing padding (offsets and sizes
        // from the compiler), so every byte of `v` belongs to an initialized scalar field;
        // u8 has alignment 1 and the slice borrows `v`.
        unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), self.layout.size) }
    }

    /// Adds every field of `v` to `out`, by its ABI name, `prefix` before it.
    pub fn add_fields(&self, v: &T, prefix: &str, out: &mut Map<String, Value>) {
        let b = self.bytes(v);
        for f in &self.layout.fields {
            out.insert(format!("{prefix}{}", f.name), field_value(b, f));
        }
    }

    /// The JSON-schema properties of the fields, `prefix` before each name.
    pub fn add_properties(&self, prefix: &str, props: &mut Map<String, Value>) {
        for f in &self.layout.fields {
            if let Element::Scalar(s) = f.ty.element {
                props.insert(
                    format!("{prefix}{}", f.name),
                    property(s, f.unit, &describe(f)),
                );
            }
        }
    }
}

/// A field's meaning and unit, for a schema's `description`.
fn describe(f: &FieldLayout) -> String {
    let meaning = f.meaning.replace('`', "");
    match f.unit {
        "-" => meaning,
        u if meaning.is_empty() => u.to_string(),
        u => format!("{meaning} ({u})"),
    }
}

/// The value of a scalar field at its offset in `b` (native byte order: `b` is a value in
/// memory). A non-finite f64 is `null` (JSON has no NaN or infinity).
fn field_value(b: &[u8], f: &FieldLayout) -> Value {
    let at = |n: usize| &b[f.offset..f.offset + n];
    match f.ty.element {
        Element::Scalar(Scalar::U8) => json!(b[f.offset]),
        Element::Scalar(Scalar::I32) => {
            json!(i32::from_ne_bytes(at(4).try_into().unwrap_or([0; 4])))
        }
        Element::Scalar(Scalar::U32) => {
            json!(u32::from_ne_bytes(at(4).try_into().unwrap_or([0; 4])))
        }
        Element::Scalar(Scalar::U64) => {
            json!(u64::from_ne_bytes(at(8).try_into().unwrap_or([0; 8])))
        }
        Element::Scalar(Scalar::F64) => {
            number(f64::from_ne_bytes(at(8).try_into().unwrap_or([0; 8])))
        }
        Element::Struct(..) => Value::Null,
    }
}

/// A JSON number, or `null` for NaN and the infinities.
pub fn number(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// The schema of one scalar property: integers as `integer` with their range, f64 as
/// `number` or `null` (a non-finite value).
fn property(s: Scalar, unit: &str, description: &str) -> Value {
    let mut p = match s {
        Scalar::F64 => json!({"type": ["number", "null"]}),
        Scalar::U8 => json!({"type": "integer", "minimum": 0, "maximum": u8::MAX}),
        Scalar::I32 => json!({"type": "integer", "minimum": i32::MIN, "maximum": i32::MAX}),
        Scalar::U32 => json!({"type": "integer", "minimum": 0, "maximum": u32::MAX}),
        Scalar::U64 => json!({"type": "integer", "minimum": 0, "maximum": u64::MAX}),
    };
    if let Value::Object(m) = &mut p {
        m.insert("description".into(), json!(description));
        if unit != "-" {
            m.insert("unit".into(), json!(unit));
        }
    }
    p
}

/// A JSON schema of an object with exactly these properties, every one required.
pub fn object_schema(title: &str, description: &str, props: Map<String, Value>) -> Value {
    let required: Vec<Value> = props.keys().map(|k| json!(k)).collect();
    json!({
        "$schema": JSON_SCHEMA_DIALECT,
        "title": title,
        "description": description,
        "type": "object",
        "properties": Value::Object(props),
        "required": required,
        "additionalProperties": false,
    })
}

/// The `tick` property every message has: the plant tick it belongs to.
pub fn tick_property(props: &mut Map<String, Value>) {
    props.insert(
        "tick".into(),
        property(
            Scalar::U64,
            "-",
            "plant tick (the feedback header's tick; 0-based)",
        ),
    );
}

/// The `rx` property: what arrived on the command service (0 none, 1 applied, 2 rejected).
pub fn rx_property(props: &mut Map<String, Value>, of: &str) {
    props.insert(
        "rx".into(),
        json!({"type": "integer", "enum": [0, 1, 2],
               "description": format!("{of}: 0 nothing new, 1 applied, 2 rejected")}),
    );
}

/// The code of an `rx` value.
pub fn rx_code(rx: RxKind) -> u32 {
    match rx {
        RxKind::None => 0,
        RxKind::Applied => 1,
        RxKind::Rejected => 2,
    }
}

/// One field of a recorder-side (non-ABI) part: name (unit in the name), JSON type, meaning
/// and its value.
pub struct PartField<T> {
    /// Property name.
    pub name: &'static str,
    /// Scalar type in the schema.
    pub scalar: Scalar,
    /// Unit (`-` for none).
    pub unit: &'static str,
    /// What it means.
    pub meaning: &'static str,
    /// Its value in a message.
    pub value: fn(&T) -> Value,
}

impl<T> PartField<T> {
    /// The schema property.
    pub fn property(&self) -> Value {
        let mut p = property(self.scalar, self.unit, self.meaning);
        if let (Some(m), true) = (p.as_object_mut(), self.name == "response_us") {
            // not published: no response time
            m.insert("type".into(), json!(["number", "null"]));
        }
        p
    }
}

fn ns_us(ns: i128) -> Value {
    number(ns as f64 / 1e3)
}

/// The timing channel's fields, from a tick's [`PlantTick`] (names and units as the CSV
/// export's timing columns, docs/recording.md "CSV").
pub const TIMING_FIELDS: &[PartField<PlantTick>] = &[
    PartField {
        name: "t_s",
        scalar: Scalar::F64,
        unit: "s",
        meaning: "simulated time at the end of the tick, (tick + 1) x tick period",
        value: |p| number(p.feedback.sim_time_ns as f64 / 1e9),
    },
    PartField {
        name: "deadline_ns",
        scalar: Scalar::U64,
        unit: "ns",
        meaning: "deadline the tick was scheduled for (CLOCK_MONOTONIC)",
        value: |p| json!(p.deadline_ns),
    },
    PartField {
        name: "wake_late_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "wake-up lateness: wake-up time - deadline",
        value: |p| ns_us(p.wake_ns as i128 - p.deadline_ns as i128),
    },
    PartField {
        name: "compute_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "compute time: end of the tick's work (after publishing) - wake-up",
        value: |p| ns_us(p.end_ns.saturating_sub(p.wake_ns) as i128),
    },
    PartField {
        name: "response_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "response: the feedback's publish time - deadline (null when not published)",
        value: |p| match p.published {
            true => ns_us(p.feedback.publish_time_ns as i128 - p.deadline_ns as i128),
            false => Value::Null,
        },
    },
    PartField {
        name: "receive_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "receive phase",
        value: |p| ns_us(p.receive_ns as i128),
    },
    PartField {
        name: "step_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "step phase",
        value: |p| ns_us(p.step_ns as i128),
    },
    PartField {
        name: "publish_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "publish phase",
        value: |p| ns_us(p.publish_ns as i128),
    },
    PartField {
        name: "cpu_us",
        scalar: Scalar::F64,
        unit: "us",
        meaning: "thread CPU time of the tick's work",
        value: |p| ns_us(p.cpu_ns as i128),
    },
    PartField {
        name: "missed_before",
        scalar: Scalar::U32,
        unit: "-",
        meaning: "cycles missed just before this tick",
        value: |p| json!(p.missed_before),
    },
    PartField {
        name: "miss_cause",
        scalar: Scalar::U32,
        unit: "-",
        meaning: "0 none, 1 late wake-up (the OS), 2 compute overrun (ours)",
        value: |p| {
            json!(match p.miss_cause {
                MissCause::None => 0,
                MissCause::LateWakeup => 1,
                MissCause::ComputeOverrun => 2,
            })
        },
    },
    PartField {
        name: "published",
        scalar: Scalar::U32,
        unit: "-",
        meaning: "1 when the feedback was published (catch-up steps are not)",
        value: |p| json!(p.published as u32),
    },
    PartField {
        name: "fault_swap",
        scalar: Scalar::U32,
        unit: "-",
        meaning: "1 when a new fault schedule took effect at this tick",
        value: |p| json!(p.fault_swap as u32),
    },
];

/// The applied inputs of an actuator's command message (the recorded [`AppliedInputs`]),
/// each under `applied_`.
pub const APPLIED_FIELDS: &[PartField<AppliedInputs>] = &[
    PartField {
        name: "applied_current_ma",
        scalar: Scalar::F64,
        unit: "mA",
        meaning: "current the actuator was stepped with (after validation and the watchdog)",
        value: |a| number(a.current_ma),
    },
    PartField {
        name: "applied_load_n",
        scalar: Scalar::F64,
        unit: "N",
        meaning: "load applied",
        value: |a| number(a.load_n),
    },
    PartField {
        name: "applied_supply_pa",
        scalar: Scalar::F64,
        unit: "Pa",
        meaning: "supply pressure applied (absolute)",
        value: |a| number(a.supply_pa),
    },
    PartField {
        name: "applied_return_pa",
        scalar: Scalar::F64,
        unit: "Pa",
        meaning: "return pressure applied (absolute)",
        value: |a| number(a.return_pa),
    },
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::frame::{CommandEntry, FeedbackEntry, FeedbackFrame};

    #[test]
    fn a_message_has_every_field_of_the_table_with_its_value() {
        let p = FlatPayload::<FeedbackEntry>::new("FeedbackEntry").expect("flat");
        let e = FeedbackEntry {
            position_m: 0.0125,
            fault_mask: u64::MAX,
            status: 7,
            p_rod_pa: f64::NAN,
            ..FeedbackEntry::default()
        };
        let mut m = Map::new();
        p.add_fields(&e, "", &mut m);
        assert_eq!(m.len(), p.layout().fields.len());
        assert_eq!(m["position_m"], json!(0.0125));
        assert_eq!(m["fault_mask"], json!(u64::MAX));
        assert_eq!(m["status"], json!(7));
        assert_eq!(m["p_rod_pa"], Value::Null);
        let mut props = Map::new();
        p.add_properties("", &mut props);
        assert_eq!(
            props.keys().collect::<Vec<_>>(),
            m.keys().collect::<Vec<_>>()
        );
        assert_eq!(props["position_m"]["unit"], json!("m"));
    }

    #[test]
    fn signed_fields_keep_their_sign() {
        let p = FlatPayload::<CommandEntry>::new("CommandEntry").expect("flat");
        let e = CommandEntry {
            pwm_direction: -1,
            ..CommandEntry::default()
        };
        let mut m = Map::new();
        p.add_fields(&e, "cmd_", &mut m);
        assert_eq!(m["cmd_pwm_direction"], json!(-1));
    }

    #[test]
    fn a_wrong_type_or_a_frame_is_refused() {
        let e = FlatPayload::<u64>::new("FeedbackEntry").expect_err("size");
        assert!(e.to_string().contains("the type is 8"), "{e}");
        let e = FlatPayload::<FeedbackFrame>::new("FeedbackFrame").expect_err("not flat");
        assert!(matches!(e, JsonLayoutError::NotFlat { .. }), "{e}");
        assert!(FlatPayload::<u64>::new("Nothing").is_err());
    }
}
