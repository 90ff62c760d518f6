//! The ABI as data: every payload's size, alignment, iceoryx2 type name and fields (offset,
//! type, unit, meaning), and every flag and code with its value, read from the Rust
//! definitions themselves (`offset_of!`, `size_of`, the field types, the constants).
//!
//! This table is the one source of truth of what a client outside this crate sees: the C
//! header `tools/ehas_hil_abi.h` ([`c_header`]), the Python ctypes mirror
//! `tools/ehas_hil_abi.py` ([`python_mirror`]) and the payload and constant tables of
//! `docs/abi.md` ([`markdown_tables`]) are generated from it, and `tests/abi_mirrors.rs` fails
//! on any difference between a checked-in file and what these functions produce
//! (`EHAS_BLESS_ABI=1 cargo test --test abi_mirrors` rewrites them), compiles the header and
//! runs the Python module to compare the sizes, offsets and values a C compiler and ctypes
//! compute with the ones here.
//!
//! Only the units and meanings are written by hand in this file; names, offsets, sizes, types
//! (array lengths included) and values come from the compiler. A field that is added to a
//! payload but not to its table here shows up as a gap ([`PayloadLayout::check_contiguous`]:
//! every payload is padding-free, so its fields must tile it exactly).

use std::fmt::Write as _;
use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;

use super::frame::{
    ActuatorDescription, CommandEntry, CommandFrame, CommandHeader, FeedbackEntry, FeedbackFrame,
    FeedbackHeader, PlantDescription, ShadowEntry, ShadowFrame,
};
use super::{Ack, FaultAck, FaultControl, Status};

/// A fixed-width scalar of the ABI.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// `uint8_t` (only in byte arrays: names, text).
    U8,
    /// `int32_t`.
    I32,
    /// `uint32_t`.
    U32,
    /// `uint64_t`.
    U64,
    /// `double` (IEEE 754 binary64).
    F64,
}

impl Scalar {
    /// The C type (`<stdint.h>`).
    pub fn c(self) -> &'static str {
        match self {
            Scalar::U8 => "uint8_t",
            Scalar::I32 => "int32_t",
            Scalar::U32 => "uint32_t",
            Scalar::U64 => "uint64_t",
            Scalar::F64 => "double",
        }
    }

    /// The Rust type, as the documentation tables name it.
    pub fn rust(self) -> &'static str {
        match self {
            Scalar::U8 => "u8",
            Scalar::I32 => "i32",
            Scalar::U32 => "u32",
            Scalar::U64 => "u64",
            Scalar::F64 => "f64",
        }
    }

    /// The alias the Python mirror defines for its ctypes type.
    fn py(self) -> &'static str {
        self.rust()
    }

    /// Bytes.
    pub fn size(self) -> usize {
        match self {
            Scalar::U8 => 1,
            Scalar::I32 | Scalar::U32 => 4,
            Scalar::U64 | Scalar::F64 => 8,
        }
    }
}

/// What one array element or one plain field is: a scalar or another payload struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    /// A scalar.
    Scalar(Scalar),
    /// A struct of this table, by its Rust name (e.g. `CommandEntry`), with its size and
    /// alignment.
    Struct(&'static str, usize, usize),
}

impl Element {
    /// Bytes.
    pub fn size(self) -> usize {
        match self {
            Element::Scalar(s) => s.size(),
            Element::Struct(_, n, _) => n,
        }
    }

    /// Alignment, bytes.
    pub fn align(self) -> usize {
        match self {
            Element::Scalar(s) => s.size(),
            Element::Struct(_, _, a) => a,
        }
    }

    /// The name mirrors compare: the C type of a scalar, the Rust name of a struct.
    fn key(self) -> String {
        match self {
            Element::Scalar(s) => s.c().to_string(),
            Element::Struct(n, _, _) => n.to_string(),
        }
    }
}

/// A field's type: one element, or a fixed-length array of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldType {
    /// The element.
    pub element: Element,
    /// Array length (`None`: not an array).
    pub len: Option<usize>,
}

impl FieldType {
    /// Bytes.
    pub fn size(self) -> usize {
        self.element.size() * self.len.unwrap_or(1)
    }

    /// The canonical spelling the mirror checks compare: `uint32_t`, `double`,
    /// `CommandHeader`, `CommandEntry[64]`, `uint8_t[32]`.
    pub fn key(self) -> String {
        match self.len {
            None => self.element.key(),
            Some(n) => format!("{}[{n}]", self.element.key()),
        }
    }

    /// As the documentation tables write it: `u32`, `f64`, `CommandEntry[64]`, `u8[32]`.
    pub fn doc(self) -> String {
        let e = match self.element {
            Element::Scalar(s) => s.rust(),
            Element::Struct(n, _, _) => n,
        };
        match self.len {
            None => e.to_string(),
            Some(n) => format!("{e}[{n}]"),
        }
    }
}

/// Types that may appear as an ABI element (scalars and the payload structs).
trait AbiElement {
    const ELEMENT: Element;
}

/// Types that may appear as an ABI field (elements and fixed arrays of them).
trait AbiField {
    const TYPE: FieldType;
}

macro_rules! abi_scalar {
    ($($t:ty => $s:ident),*) => {$(
        impl AbiElement for $t {
            const ELEMENT: Element = Element::Scalar(Scalar::$s);
        }
        impl AbiField for $t {
            const TYPE: FieldType = FieldType { element: Self::ELEMENT, len: None };
        }
    )*};
}
abi_scalar!(u8 => U8, i32 => I32, u32 => U32, u64 => U64, f64 => F64);

macro_rules! abi_struct {
    ($($t:ident),*) => {$(
        impl AbiElement for $t {
            const ELEMENT: Element =
                Element::Struct(stringify!($t), size_of::<$t>(), align_of::<$t>());
        }
        impl AbiField for $t {
            const TYPE: FieldType = FieldType { element: Self::ELEMENT, len: None };
        }
    )*};
}
abi_struct!(
    CommandHeader,
    CommandEntry,
    FeedbackHeader,
    FeedbackEntry,
    ShadowEntry,
    ActuatorDescription
);

impl<T: AbiElement, const N: usize> AbiField for [T; N] {
    const TYPE: FieldType = FieldType {
        element: T::ELEMENT,
        len: Some(N),
    };
}

/// The type of the field a projection reaches (inferred: no type is written in the table).
fn field_type<S, F: AbiField>(_projection: fn(&S) -> &F) -> FieldType {
    F::TYPE
}

/// The iceoryx2 type name of a payload, as its `#[type_name]` attribute sets it.
fn type_name_of<T: ZeroCopySend>() -> &'static str {
    // SAFETY: the call only returns the name the derive generated. Its contract (the layouts
    // behind that name agree in every language) is what this module's table and the mirror
    // checks of tests/abi_mirrors.rs establish.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// One field of a payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name.
    pub name: &'static str,
    /// Byte offset in the payload.
    pub offset: usize,
    /// Type (scalar, struct or array).
    pub ty: FieldType,
    /// Unit (`-` for none).
    pub unit: &'static str,
    /// What it means.
    pub meaning: &'static str,
}

impl FieldLayout {
    /// Unit and meaning as one plain-text note (`mA; servovalve current`), for code comments.
    fn note(&self) -> String {
        let meaning = self.meaning.replace('`', "");
        match (self.unit, meaning.is_empty()) {
            ("-", _) => meaning,
            (u, true) => u.to_string(),
            (u, false) => format!("{u}; {meaning}"),
        }
    }
}

/// One `#[repr(C)]` struct of the ABI.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PayloadLayout {
    /// Rust name (`CommandFrame`); the C mirror calls it `ehas_command_frame`, the Python
    /// mirror `CommandFrame`.
    pub name: &'static str,
    /// iceoryx2 type name (`ehas_hil::CommandFrame_v3`).
    pub type_name: &'static str,
    /// The service it is the payload of, under the prefix (`command`); `None` for a part of
    /// another payload (a header, an entry).
    pub service: Option<&'static str>,
    /// Bytes.
    pub size: usize,
    /// Alignment, bytes.
    pub align: usize,
    /// What it is, one paragraph.
    pub doc: &'static str,
    /// Fields in declaration (= offset) order.
    pub fields: Vec<FieldLayout>,
}

impl PayloadLayout {
    /// The C struct name: `ehas_` and the Rust name in snake case.
    pub fn c_name(&self) -> String {
        c_struct_name(self.name)
    }

    /// Checks the ABI rules on this payload: fields tile it with no gap and no trailing
    /// padding (so the table lists every field), each naturally aligned, the size a multiple
    /// of 8. Returns what is wrong.
    pub fn check_contiguous(&self) -> Result<(), String> {
        let mut end = 0;
        for f in &self.fields {
            if f.offset != end {
                return Err(format!(
                    "{}.{} at {} but the previous field ends at {end} (padding, or a field missing from src/wire/layout.rs)",
                    self.name, f.name, f.offset
                ));
            }
            let align = f.ty.element.align();
            if !f.offset.is_multiple_of(align) {
                return Err(format!("{}.{} is misaligned", self.name, f.name));
            }
            end += f.ty.size();
        }
        if end != self.size {
            return Err(format!(
                "{}: fields end at {end}, size is {} (trailing padding, or a field missing from src/wire/layout.rs)",
                self.name, self.size
            ));
        }
        let widest = self
            .fields
            .iter()
            .map(|f| f.ty.element.align())
            .max()
            .unwrap_or(1);
        if self.align != widest || !self.size.is_multiple_of(self.align) {
            return Err(format!(
                "{}: size {}, alignment {} (must be its widest field's, {widest}, and divide the size)",
                self.name, self.size, self.align
            ));
        }
        Ok(())
    }
}

/// The C mirror's name of the struct a Rust payload name stands for: `CommandFrame` ->
/// `ehas_command_frame`.
pub fn c_struct_name(rust_name: &str) -> String {
    format!("ehas_{}", snake(rust_name))
}

/// `text` in lines of at most `width` characters (words kept whole), each after `prefix`.
fn wrap(text: &str, prefix: &str, width: usize) -> String {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::from(prefix);
    for word in text.split_whitespace() {
        if line.len() > prefix.len() && line.len() + 1 + word.len() > width {
            lines.push(std::mem::replace(&mut line, String::from(prefix)));
        }
        if line.len() > prefix.len() {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    lines.join("\n")
}

/// `CommandFrame` -> `command_frame`.
fn snake(name: &str) -> String {
    let mut s = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                s.push('_');
            }
            s.push(c.to_ascii_lowercase());
        } else {
            s.push(c);
        }
    }
    s
}

macro_rules! payload {
    ($t:ident, $doc:literal, { $($f:ident : $unit:literal, $meaning:literal;)* }) => {
        PayloadLayout {
            name: stringify!($t),
            type_name: type_name_of::<$t>(),
            service: None,
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            doc: $doc,
            fields: vec![$(FieldLayout {
                name: stringify!($f),
                offset: offset_of!($t, $f),
                ty: field_type(|s: &$t| &s.$f),
                unit: $unit,
                meaning: $meaning,
            }),*],
        }
    };
}

/// Every payload of the ABI, parts before the payloads that contain them (the order the C
/// header and the Python mirror declare them in).
pub fn layouts() -> Vec<PayloadLayout> {
    let mut all = payloads();
    for p in &mut all {
        p.service = services()
            .into_iter()
            .find(|s| s.payload == Some(p.name))
            .map(|s| s.name);
    }
    all
}

/// Every payload, parts before the payloads that contain them: the groups below, in the order
/// the C header and the Python mirror declare them.
fn payloads() -> Vec<PayloadLayout> {
    [
        command_payloads(),
        feedback_payloads(),
        shadow_payloads(),
        description_payloads(),
        status_payloads(),
        request_payloads(),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The command the controller sends: its header, its per-actuator entry, the frame of both.
fn command_payloads() -> Vec<PayloadLayout> {
    vec![
        payload!(CommandHeader, "The header of a command sample.", {
            version: "-", "must be `ABI_VERSION`, or the whole sample is rejected";
            count: "-", "entries in use, 0 to the plant's actuator count (more: the whole sample is rejected); entries past it are not commanded by this sample";
            sequence: "-", "chosen by the controller, increasing; echoed in the feedback header";
            send_time_ns: "ns", "CLOCK_MONOTONIC at send; echoed in the feedback header";
            reserved: "-", "0";
        }),
        payload!(CommandEntry, "One actuator's command, at the actuator's index (its place in the plant description). An entry within `count` is a command, also when it is all zeros (0 mA, no load); a bad entry (a non-finite number, an unknown flag, a flag the actuator's valve kind does not take) is rejected and flagged `FB_COMMAND_REJECTED` in that actuator's feedback entry only.", {
            flags: "-", "`CMD_*` bits";
            valve_bits: "-", "with `CMD_VALVE_BITS`: bit 0 on/off valve 1 (extend), bit 1 valve 2 (retract)";
            current_ma: "mA", "servovalve (torque-motor) current, positive extends";
            load_n: "N", "external load, positive opposes extension";
            supply_pa: "Pa", "supply pressure (absolute), with `CMD_SUPPLY_OVERRIDE`";
            return_pa: "Pa", "return pressure (absolute), with `CMD_RETURN_OVERRIDE`";
            pwm_duty: "-", "with `CMD_PWM`: duty, 0 to 1";
            pwm_hz: "Hz", "with `CMD_PWM`: PWM frequency (> 0)";
            pwm_direction: "-", "with `CMD_PWM`: +1 pulses valve 1, -1 valve 2, 0 neither, `PWM_FLOAT` both on";
            reserved: "-", "0";
            lever_input_m: "m", "input-lever displacement, read by the actuators whose loop is closed by a lever linkage and ignored by the others (no flag: 0 is the lever at neutral); must be finite (ABI 3)";
            pwm_phase: "-", "with `CMD_PWM`: phase, a fraction of a period in [0, 1): the PWM grid's first boundary is delayed by pwm_phase / pwm_hz from the tick the descriptor takes effect; 0 starts it at once, as ABI 2 did (ABI 3)";
        }),
        payload!(CommandFrame, "The controller's command for the whole plant, one sample per tick at most (the newest by `send_time_ns`, then `sequence`, wins).", {
            header: "-", "version, count, sequence, send time";
            entries: "-", "one entry per actuator, in the plant's order";
        }),
    ]
}

/// The feedback the plant publishes every tick: its header, its per-actuator entry, the frame of both.
fn feedback_payloads() -> Vec<PayloadLayout> {
    vec![
        payload!(FeedbackHeader, "The header of a feedback sample.", {
            version: "-", "`ABI_VERSION`";
            status: "-", "plant-wide `FB_*` bits: the OR of every entry's status, plus `FB_OVERRUN` and `FB_PLAYBACK`";
            tick: "-", "plant tick this feedback belongs to (0-based)";
            sim_time_ns: "ns", "simulated time at the end of this tick, (tick + 1) x tick_ns";
            publish_time_ns: "ns", "CLOCK_MONOTONIC just before publishing";
            command_sequence: "-", "`sequence` of the newest command sample applied (0: none yet)";
            command_send_time_ns: "ns", "`send_time_ns` of that sample (0: none yet)";
            deadline_misses: "-", "missed cycles since start";
            count: "-", "entries in use: the plant's actuator count";
            reserved: "-", "0";
        }),
        payload!(FeedbackEntry, "One actuator's feedback, at the actuator's index.", {
            status: "-", "`FB_*` bits of this actuator";
            reserved: "-", "0";
            position_m: "m", "LVDT position, 0 = fully retracted (after sensor faults)";
            velocity_m_s: "m/s", "piston velocity";
            p_head_pa: "Pa", "head-chamber pressure transducer, absolute (after sensor faults)";
            p_rod_pa: "Pa", "rod-chamber pressure transducer, absolute (after sensor faults)";
            supply_pa: "Pa", "supply pressure in effect";
            return_pa: "Pa", "return pressure in effect";
            lagged_current_ma: "mA", "valve stage state as an equivalent current (the proportional valve's lagged current)";
            current_applied_ma: "mA", "current applied this tick (after validation and watchdog action)";
            load_n: "N", "external load applied this tick";
            fault_mask: "-", "active fault bits of this actuator (bit per fault kind, see docs/recording.md)";
            commands_rejected: "-", "command entries of this actuator rejected since start";
            valve_opening_1: "-", "the valve stage's first opening, a signed fraction of full opening, -1 to 1; meaning per valve kind (see the valve openings section of docs/abi.md) (ABI 3)";
            valve_opening_2: "-", "the valve stage's second opening, as `valve_opening_1` (0 for kinds with one opening) (ABI 3)";
            rod_position_m: "m", "rod position relative to the cylinder body, the model's value (no sensor fault applies): the true position unless the output is not the rod (a surface on a linkage) (ABI 3)";
            reserved2: "-", "0 (ABI 3)";
        }),
        payload!(FeedbackFrame, "The plant's feedback for one tick, published every tick; then the event `<prefix>/feedback-ready` is notified.", {
            header: "-", "tick, times, echoed sequence, plant-wide status";
            entries: "-", "one entry per actuator, in the plant's order";
        }),
    ]
}

/// The shadow comparison (simplified model beside the stiff reference): its per-actuator entry and its frame.
fn shadow_payloads() -> Vec<PayloadLayout> {
    vec![
        payload!(ShadowEntry, "One actuator's shadow comparison: the simplified model (the plant) beside the stiff reference, on the same inputs.", {
            simplified_position_m: "m", "simplified model (the plant)";
            simplified_velocity_m_s: "m/s", "";
            simplified_p_head_pa: "Pa", "";
            simplified_p_rod_pa: "Pa", "";
            reference_position_m: "m", "stiff reference model";
            reference_velocity_m_s: "m/s", "";
            reference_p_head_pa: "Pa", "";
            reference_p_rod_pa: "Pa", "";
            position_diff_m: "m", "simplified - reference";
        }),
        payload!(ShadowFrame, "The shadow comparison of every actuator in shadow mode, every tick (the service exists only when at least one actuator runs in shadow mode).", {
            version: "-", "`ABI_VERSION`";
            count: "-", "entries in use: the plant's actuator count";
            tick: "-", "plant tick (as the feedback's)";
            shadow_mask: "-", "bit i set: actuator i runs in shadow mode and `entries[i]` is valid";
            reserved: "-", "0";
            entries: "-", "one entry per actuator (zero where its bit in `shadow_mask` is clear)";
        }),
    ]
}

/// The plant description published once at start-up: one actuator, and the plant of them.
fn description_payloads() -> Vec<PayloadLayout> {
    vec![
        payload!(ActuatorDescription, "One actuator as the plant describes it.", {
            name: "-", "the actuator's name, UTF-8, zero-padded (no terminator when all 32 bytes are used)";
            valve_kind: "-", "`VALVE_*` code";
            hydraulics_kind: "-", "`HYDRAULICS_*` code of the model that is the plant";
            mechanics_kind: "-", "`MECHANICS_*` code";
            mode: "-", "`MODE_*` code";
        }),
        payload!(PlantDescription, "The plant's actuators, published once at start-up with history 1, so a client that starts later still gets it: resolve a name to its index here once, then read and write `entries[index]`.", {
            version: "-", "`ABI_VERSION`";
            count: "-", "actuators in the plant";
            tick_ns: "ns", "plant tick period";
            actuators: "-", "one per actuator, in the plant's order (index = entry index in every frame)";
        }),
    ]
}

/// The plant status the non-real-time side publishes about once a second.
fn status_payloads() -> Vec<PayloadLayout> {
    vec![
        payload!(Status, "Plant status, published about once a second by the non-real-time side, history 1.", {
            version: "-", "`ABI_VERSION`";
            state: "-", "1 running, 2 stopping";
            ticks: "-", "ticks executed";
            misses_late_wakeup: "-", "missed cycles caused by late wake-ups (the OS)";
            misses_compute_overrun: "-", "missed cycles caused by compute overruns (ours)";
            commands_received: "-", "valid commands applied";
            commands_rejected: "-", "commands rejected";
            watchdog_trips: "-", "transitions into the stale state";
            wakeup_p99_ns: "ns", "wake-up lateness p99 since start";
            wakeup_max_ns: "ns", "wake-up lateness max since start";
            compute_p99_ns: "ns", "compute time p99 since start";
            compute_max_ns: "ns", "compute time max since start";
            records_dropped: "-", "telemetry records dropped (ring full)";
            fault_changes_applied: "-", "fault schedule changes applied while running";
            fault_changes_rejected: "-", "fault schedule changes rejected (invalid)";
            misses_late_response: "-", "of the missed cycles, feedback published after the next deadline";
            response_p99_ns: "ns", "response time (feedback out - tick deadline) p99 since start";
            response_max_ns: "ns", "response time max since start";
        }),
    ]
}

/// What a client asks of the plant besides commands (the lockstep acknowledgement, a fault schedule change) and the answer to a fault schedule change.
fn request_payloads() -> Vec<PayloadLayout> {
    vec![
        payload!(Ack, "A client's acknowledgement of a feedback sample, used by `replay --playback --lockstep`: the player publishes the next recorded sample only after the client under test acknowledged the previous one (then notifies `<prefix>/ack-ready`). A live plant ignores it.", {
            version: "-", "`ABI_VERSION`";
            reserved: "-", "0";
            tick: "-", "the feedback header's `tick` processed";
        }),
        payload!(FaultControl, "A request to change the fault schedule of a running plant (non-real-time side). The text is a fault schedule TOML (the format of `hil-config/faults/`), UTF-8, `text_len` bytes; its times count from the plant's start, and events already due start at the next tick boundary.", {
            version: "-", "`ABI_VERSION`";
            op: "-", "`FAULT_OP_*`";
            text_len: "bytes", "length of the schedule text";
            request_id: "-", "echoed in the `FaultAck` (0: no answer wanted)";
            text: "-", "fault schedule TOML, UTF-8";
        }),
        payload!(FaultAck, "The plant's answer to a `FaultControl` request, from its non-real-time side, then the event `<prefix>/fault-ack-ready` is notified: a few milliseconds after the tick boundary the change applied at.", {
            version: "-", "`ABI_VERSION`";
            result: "-", "`FAULT_ACK_*`";
            request_id: "-", "the request's `request_id`";
            reserved: "-", "0";
            tick: "-", "applied: the first tick run with the new schedule (the feedback header's `tick` of the first feedback showing it); otherwise the ticks run so far";
        }),
    ]
}

/// One iceoryx2 service of the plant, under its prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceLayout {
    /// Name under the prefix (`command` for `<prefix>/command`).
    pub name: &'static str,
    /// The payload's Rust name, `None` for an event service.
    pub payload: Option<&'static str>,
    /// Who publishes, who subscribes.
    pub direction: &'static str,
    /// When samples (or notifications) come.
    pub when: &'static str,
}

/// Every service of the plant, in the order the docs list them.
pub fn services() -> Vec<ServiceLayout> {
    [
        loop_services(),
        information_services(),
        fault_services(),
        lockstep_services(),
    ]
    .concat()
}

/// One row of `services`.
fn service(
    name: &'static str,
    payload: Option<&'static str>,
    direction: &'static str,
    when: &'static str,
) -> ServiceLayout {
    ServiceLayout {
        name,
        payload,
        direction,
        when,
    }
}

/// The services of the control loop: commands in, feedback out each tick.
fn loop_services() -> Vec<ServiceLayout> {
    vec![
        service(
            "command",
            Some("CommandFrame"),
            "controller -> plant",
            "each tick the plant applies the newest sample (by `send_time_ns`, then `sequence`)",
        ),
        service(
            "feedback",
            Some("FeedbackFrame"),
            "plant -> controllers",
            "every tick",
        ),
        service(
            "feedback-ready",
            None,
            "plant -> controllers",
            "notified after each feedback: block on it, then take the newest feedback",
        ),
    ]
}

/// What the plant publishes about itself: its description, the shadow model, its status.
fn information_services() -> Vec<ServiceLayout> {
    vec![
        service(
            "description",
            Some("PlantDescription"),
            "plant -> anyone",
            "once at start-up, history 1 (a late subscriber still gets it)",
        ),
        service(
            "shadow",
            Some("ShadowFrame"),
            "plant -> anyone",
            "every tick, only when at least one actuator runs in shadow mode",
        ),
        service(
            "status",
            Some("Status"),
            "plant -> anyone",
            "about once a second, history 1",
        ),
    ]
}

/// Changing the fault schedule of a running plant, and its answer.
fn fault_services() -> Vec<ServiceLayout> {
    vec![
        service(
            "fault-control",
            Some("FaultControl"),
            "operator -> plant (non-real-time side)",
            "on request (`ehas-hil faults`)",
        ),
        service(
            "fault-ack",
            Some("FaultAck"),
            "plant -> operator",
            "the answer to each request with a `request_id`",
        ),
        service(
            "fault-ack-ready",
            None,
            "plant -> operator",
            "notified after each FaultAck",
        ),
    ]
}

/// The acknowledgements a client sends to a lockstep playback.
fn lockstep_services() -> Vec<ServiceLayout> {
    vec![
        service(
            "ack",
            Some("Ack"),
            "client -> `replay --playback --lockstep`",
            "after each feedback handled (a live plant ignores it)",
        ),
        service(
            "ack-ready",
            None,
            "client -> `replay --playback --lockstep`",
            "notified after each Ack",
        ),
    ]
}

/// What a constant is for, which decides its table in the docs and its spelling (flags in
/// hexadecimal).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstantGroup {
    /// Version and array lengths.
    Abi,
    /// `CommandEntry.flags` bits.
    CommandFlag,
    /// `CommandEntry.pwm_direction` codes.
    PwmDirection,
    /// `FeedbackEntry.status` / `FeedbackHeader.status` bits.
    FeedbackStatus,
    /// `ActuatorDescription` kind and mode codes.
    Description,
    /// `FaultControl.op` codes.
    FaultOp,
    /// `FaultAck.result` codes.
    FaultAck,
}

impl ConstantGroup {
    /// Every group, in the order the mirrors list them.
    pub const ALL: [ConstantGroup; 7] = [
        ConstantGroup::Abi,
        ConstantGroup::CommandFlag,
        ConstantGroup::PwmDirection,
        ConstantGroup::FeedbackStatus,
        ConstantGroup::Description,
        ConstantGroup::FaultOp,
        ConstantGroup::FaultAck,
    ];

    /// Heading of its table.
    pub fn title(self) -> &'static str {
        match self {
            ConstantGroup::Abi => "version and array lengths",
            ConstantGroup::CommandFlag => "`CommandEntry.flags` bits",
            ConstantGroup::PwmDirection => "`CommandEntry.pwm_direction` codes",
            ConstantGroup::FeedbackStatus => {
                "`FeedbackEntry.status` and `FeedbackHeader.status` bits"
            }
            ConstantGroup::Description => "`ActuatorDescription` kind and mode codes",
            ConstantGroup::FaultOp => "`FaultControl.op` codes",
            ConstantGroup::FaultAck => "`FaultAck.result` codes",
        }
    }

    /// Bit flags (written in hexadecimal).
    pub fn is_flags(self) -> bool {
        matches!(
            self,
            ConstantGroup::CommandFlag | ConstantGroup::FeedbackStatus
        )
    }
}

/// One constant of the ABI.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConstantLayout {
    /// Name (`CMD_PWM`; the C header prefixes `EHAS_`).
    pub name: &'static str,
    /// Value.
    pub value: i64,
    /// Signed in Rust (the C header writes unsigned values with a `u` suffix).
    pub signed: bool,
    /// Its group.
    pub group: ConstantGroup,
    /// What it means.
    pub meaning: &'static str,
}

/// Integer types a constant of the ABI may have.
trait AbiConstant: Copy {
    const SIGNED: bool;
    fn to_i64(self) -> i64;
}

impl AbiConstant for u32 {
    const SIGNED: bool = false;
    fn to_i64(self) -> i64 {
        i64::from(self)
    }
}

impl AbiConstant for i32 {
    const SIGNED: bool = true;
    fn to_i64(self) -> i64 {
        i64::from(self)
    }
}

impl AbiConstant for usize {
    const SIGNED: bool = false;
    fn to_i64(self) -> i64 {
        i64::try_from(self).unwrap_or(i64::MAX)
    }
}

fn constant<T: AbiConstant>(
    name: &'static str,
    value: T,
    group: ConstantGroup,
    meaning: &'static str,
) -> ConstantLayout {
    ConstantLayout {
        name,
        value: value.to_i64(),
        signed: T::SIGNED,
        group,
        meaning,
    }
}

macro_rules! constants {
    ($($group:ident { $($m:ident :: $name:ident : $meaning:literal;)* })*) => {
        vec![$($(constant(stringify!($name), $m::$name, ConstantGroup::$group, $meaning),)*)*]
    };
}

/// Every flag and code of the ABI, with its value, grouped.
pub fn constants() -> Vec<ConstantLayout> {
    [
        abi_constants(),
        command_constants(),
        feedback_status_constants(),
        description_constants(),
        fault_constants(),
    ]
    .concat()
}

/// The version and the array lengths.
fn abi_constants() -> Vec<ConstantLayout> {
    use super as w;
    use super::frame as f;
    constants! {
        Abi {
            w::ABI_VERSION: "layout version: the `version` field of every payload; a type name's `_v<N>` is the version its layout last changed in (3 for the entries and frames, 2 for the rest)";
            f::MAX_ACTUATORS: "most actuators one plant can have: the length of every entry array";
            f::ACTUATOR_NAME_BYTES: "bytes of `ActuatorDescription.name`";
            w::FAULT_CONTROL_TEXT_BYTES: "bytes of `FaultControl.text`";
        }
    }
}

/// The flags and codes of a command entry.
fn command_constants() -> Vec<ConstantLayout> {
    use super::frame as f;
    constants! {
        CommandFlag {
            f::CMD_SUPPLY_OVERRIDE: "`supply_pa` overrides the configured supply pressure";
            f::CMD_RETURN_OVERRIDE: "`return_pa` overrides the configured return pressure";
            f::CMD_VALVE_BITS: "drive an on/off valve pair by the raw bits of `valve_bits`";
            f::CMD_PWM: "drive an on/off valve pair by the PWM descriptor (`pwm_*`)";
            f::CMD_KNOWN_FLAGS: "every flag of this version (others are rejected)";
        }
        PwmDirection {
            f::PWM_FLOAT: "both valves on for the whole period (`pwm_duty` ignored)";
        }
    }
}

/// The status bits of the feedback.
fn feedback_status_constants() -> Vec<ConstantLayout> {
    use super as w;
    constants! {
        FeedbackStatus {
            w::FB_STALE_COMMAND: "the last valid command is `watchdog.timeout_s` or more old: the watchdog action applies (before the first command: `FB_NO_COMMAND_YET`)";
            w::FB_AT_RETRACT_STOP: "the piston is at the retracted stop";
            w::FB_AT_EXTEND_STOP: "the piston is at the extended stop";
            w::FB_FAULT_ACTIVE: "at least one injected fault is active (see `fault_mask`)";
            w::FB_OVERRUN: "this tick follows one or more missed deadlines (header)";
            w::FB_COMMAND_REJECTED: "this actuator's command entry received this tick was rejected (not applied), or the whole sample was";
            w::FB_NO_COMMAND_YET: "this actuator has had no valid command since the plant started (it gets 0 mA)";
            w::FB_PLAYBACK: "played back from a recording, not live (header; `replay --playback --mark`)";
            w::FB_MODEL_INVALID: "latched: the model went non-finite or left its physical bounds; the state published is the last valid one (`rt.on_model_invalid`)";
            w::FB_CAVITATION: "a chamber pressure is held at the pressure floor (an aiding load beyond what the fluid can hold)";
        }
    }
}

/// The kind and mode codes of an actuator's description.
fn description_constants() -> Vec<ConstantLayout> {
    use super::frame as f;
    constants! {
        Description {
            f::VALVE_PROPORTIONAL: "`valve_kind`: proportional current-lag servovalve";
            f::VALVE_ON_OFF_PAIR: "`valve_kind`: two on/off poppet valves, raw bits or in-plant PWM (seed 003)";
            f::VALVE_FLAPPER_NOZZLE: "`valve_kind`: two-stage flapper-nozzle servovalve (seed 004)";
            f::HYDRAULICS_ALGEBRAIC: "`hydraulics_kind`: algebraic chamber pressures at the tick (simplified model)";
            f::HYDRAULICS_STIFF: "`hydraulics_kind`: chamber pressure ODEs at substeps (stiff reference)";
            f::HYDRAULICS_ONE_CHAMBER: "`hydraulics_kind`: one chamber pressure ODE, the rod side at supply (seed 003)";
            f::HYDRAULICS_LT_ALGEBRAIC: "`hydraulics_kind`: laminar/turbulent lands, algebraic pressures (rudder servo, simplified)";
            f::HYDRAULICS_LT_STIFF: "`hydraulics_kind`: laminar/turbulent lands, chamber pressure ODEs (rudder servo, reference)";
            f::HYDRAULICS_MOC_LINES: "`hydraulics_kind`: lines on method-of-characteristics grids between the valve and the chambers, at substeps (`moc_lines`)";
            f::MECHANICS_RIGID_PISTON: "`mechanics_kind`: rigid piston, hybrid stick-slip friction, inelastic stops";
            f::MECHANICS_LINKAGE: "`mechanics_kind`: lever linkage, piston, body on its mount, surface on its connection";
            f::MECHANICS_KARNOPP_PISTON: "`mechanics_kind`: rigid piston, per-substep stick/slip friction, inelastic stops (seed 003)";
            f::MODE_SIMPLIFIED: "`mode`: the simplified model is the plant";
            f::MODE_REFERENCE: "`mode`: the stiff reference model is the plant";
            f::MODE_SHADOW: "`mode`: simplified is the plant, the reference runs beside it (shadow service)";
        }
    }
}

/// The codes of a fault schedule change and of its answer.
fn fault_constants() -> Vec<ConstantLayout> {
    use super as w;
    constants! {
        FaultOp {
            w::FAULT_OP_REPLACE: "replace the schedule with `text`";
            w::FAULT_OP_CLEAR: "clear every fault";
        }
        FaultAck {
            w::FAULT_ACK_APPLIED: "the schedule is in force from `tick` on";
            w::FAULT_ACK_REJECTED: "the request was invalid (the plant logs why); nothing changed";
            w::FAULT_ACK_BUSY: "earlier changes are still waiting for a tick boundary; nothing changed, try again";
        }
    }
}

/// The value as the mirrors write it: flags in hexadecimal, the rest in decimal.
fn value_text(c: &ConstantLayout) -> String {
    if c.group.is_flags() {
        format!("0x{:x}", c.value)
    } else {
        c.value.to_string()
    }
}

/// The constant an array length is spelled with in the mirrors (`MAX_ACTUATORS`), if one
/// of the ABI group has that value and no other does.
fn length_name(constants: &[ConstantLayout], len: usize) -> Option<&'static str> {
    let mut found = constants
        .iter()
        .filter(|c| c.group == ConstantGroup::Abi && c.name != "ABI_VERSION")
        .filter(|c| usize::try_from(c.value).ok() == Some(len));
    match (found.next(), found.next()) {
        (Some(c), None) => Some(c.name),
        _ => None,
    }
}

/// The lines both mirror checks compare, from the Rust side: `Struct type_name size align
/// field offset type` for every field, then `const NAME value` for every constant.
pub fn mirror_lines() -> Vec<String> {
    let mut v = Vec::new();
    for p in layouts() {
        for f in &p.fields {
            v.push(format!(
                "{} {} {} {} {} {} {}",
                p.name,
                p.type_name,
                p.size,
                p.align,
                f.name,
                f.offset,
                f.ty.key()
            ));
        }
    }
    for c in constants() {
        v.push(format!("const {} {}", c.name, c.value));
    }
    v
}

const GENERATED: &str = "GENERATED from src/wire/layout.rs: do not edit; `EHAS_BLESS_ABI=1 cargo test --test abi_mirrors` rewrites it";

/// The ABI version, the value of the constant `ABI_VERSION` (0 if absent).
fn abi_version(consts: &[ConstantLayout]) -> i64 {
    consts
        .iter()
        .find(|c| c.name == "ABI_VERSION")
        .map_or(0, |c| c.value)
}

/// A payload's doc comment text: its service (if it has one), its doc and its size.
fn payload_text(p: &PayloadLayout) -> String {
    let service = p
        .service
        .map_or(String::new(), |sv| format!("Service <prefix>/{sv}. "));
    format!("{service}{} {} bytes.", p.doc.replace('`', ""), p.size)
}

/// The C header's opening comment, include guard, includes and portability macros.
fn c_preamble(s: &mut String, version: i64) {
    let _ = writeln!(
        s,
        "/*\n * ehas-hil IPC ABI, version {version}: the C11 mirror of src/wire/.\n * {GENERATED}.\n *"
    );
    s.push_str(
        " * Payloads exchanged over iceoryx2 0.10 shared memory (services under the plant's\n \
         * ipc.service_prefix; docs/abi.md says which service carries which). Every struct is\n \
         * naturally aligned with no padding; times are CLOCK_MONOTONIC nanoseconds; pressures are\n \
         * absolute pascals. A client registers a payload under its EHAS_*_TYPE_NAME with sizeof\n \
         * and _Alignof of the struct, or opening the service fails. The static assertions below\n \
         * hold on every target where uint64_t and double are 8-byte aligned (x86-64, AArch64).\n \
         */\n#ifndef EHAS_HIL_ABI_H\n#define EHAS_HIL_ABI_H\n\n#include <stddef.h>\n#include <stdint.h>\n\n\
         #ifdef __cplusplus\n#define EHAS_STATIC_ASSERT(c, m) static_assert(c, m)\n#define EHAS_ALIGNOF(t) alignof(t)\n\
         #else\n#define EHAS_STATIC_ASSERT(c, m) _Static_assert(c, m)\n#define EHAS_ALIGNOF(t) _Alignof(t)\n#endif\n",
    );
}

/// The constants as `#define EHAS_NAME value` lines, group by group.
fn c_constants(s: &mut String, consts: &[ConstantLayout]) {
    for g in ConstantGroup::ALL {
        let _ = writeln!(s, "\n/* {} */", g.title().replace('`', ""));
        for c in consts.iter().filter(|c| c.group == g) {
            let suffix = if c.signed { "" } else { "u" };
            let _ = writeln!(
                s,
                "#define EHAS_{} {}{suffix} /* {} */",
                c.name,
                value_text(c),
                c.meaning.replace('`', "")
            );
        }
    }
}

/// One field's C declaration line (an array's length by its constant's name where one matches).
fn c_field(f: &FieldLayout, consts: &[ConstantLayout]) -> String {
    let elem = match f.ty.element {
        Element::Scalar(sc) => sc.c().to_string(),
        Element::Struct(n, _, _) => c_struct_name(n),
    };
    let len = match f.ty.len {
        None => String::new(),
        Some(n) => match length_name(consts, n) {
            Some(name) => format!("[EHAS_{name}]"),
            None => format!("[{n}]"),
        },
    };
    format!("    {elem} {}{len}; /* {} */", f.name, f.note())
}

/// A payload's typedef with its doc comment.
fn c_struct(s: &mut String, p: &PayloadLayout, consts: &[ConstantLayout]) {
    let c = p.c_name();
    let _ = writeln!(s, "\n/*\n{}\n */", wrap(&payload_text(p), " * ", 96));
    let _ = writeln!(s, "typedef struct {c} {{");
    for f in &p.fields {
        let _ = writeln!(s, "{}", c_field(f, consts));
    }
    let _ = writeln!(s, "}} {c};");
}

/// A payload's type name define and the static assertions of its size, alignment and offsets.
fn c_assertions(s: &mut String, p: &PayloadLayout) {
    let c = p.c_name();
    let upper = snake(p.name).to_uppercase();
    let _ = writeln!(s, "#define EHAS_{upper}_TYPE_NAME \"{}\"", p.type_name);
    let _ = writeln!(
        s,
        "EHAS_STATIC_ASSERT(sizeof({c}) == {}, \"{} is {} bytes\");",
        p.size, p.name, p.size
    );
    let _ = writeln!(
        s,
        "EHAS_STATIC_ASSERT(EHAS_ALIGNOF({c}) == {}, \"{} is {}-byte aligned\");",
        p.align, p.name, p.align
    );
    for f in &p.fields {
        let _ = writeln!(
            s,
            "EHAS_STATIC_ASSERT(offsetof({c}, {}) == {}, \"{}.{} at {}\");",
            f.name, f.offset, p.name, f.name, f.offset
        );
    }
}

/// The C11 header `tools/ehas_hil_abi.h`.
pub fn c_header() -> String {
    let consts = constants();
    let mut s = String::new();
    c_preamble(&mut s, abi_version(&consts));
    c_constants(&mut s, &consts);
    for p in layouts() {
        c_struct(&mut s, &p, &consts);
        c_assertions(&mut s, &p);
    }
    s.push_str("\n#endif /* EHAS_HIL_ABI_H */\n");
    s
}

/// Methods the Python mirror adds to some classes (written here, emitted with the class).
fn python_methods(name: &str) -> &'static str {
    match name {
        "ActuatorDescription" => {
            r#"
    def name_str(self) -> str:
        """The name as text (up to the first zero byte)."""
        return bytes(self.name).split(b"\0", 1)[0].decode("utf-8")
"#
        }
        "PlantDescription" => {
            r#"
    def names(self) -> list:
        """The actuators' names, in the plant's order (index = entry index)."""
        return [self.actuators[i].name_str() for i in range(min(self.count, MAX_ACTUATORS))]

    def index_of(self, name: str):
        """The index of the actuator called `name` (None: the plant has none of that name)."""
        names = self.names()
        return names.index(name) if name in names else None
"#
        }
        "FaultControl" => {
            r#"
    @staticmethod
    def with_text(op: int, text: str, request_id: int = 0) -> "FaultControl":
        """A request with `op` and a schedule text (ValueError if it does not fit)."""
        b = text.encode("utf-8")
        if len(b) > FAULT_CONTROL_TEXT_BYTES:
            raise ValueError(f"fault schedule text of {len(b)} bytes > {FAULT_CONTROL_TEXT_BYTES}")
        c = FaultControl(version=ABI_VERSION, op=op, text_len=len(b), request_id=request_id)
        ctypes.memmove(c.text, b, len(b))
        return c
"#
        }
        _ => "",
    }
}

/// The Python module's docstring and import.
fn py_preamble(s: &mut String, version: i64) {
    let _ = writeln!(
        s,
        "\"\"\"ehas-hil IPC ABI, version {version}: the Python ctypes mirror of src/wire/.\n\n{GENERATED}.\n"
    );
    s.push_str(
        "Use with the PyPI package ``iceoryx2==0.10.0`` (the version of the plant's Rust crate):\n\
         ``node.service_builder(...).publish_subscribe(FeedbackFrame)``. Each class's ``type_name()`` is\n\
         the Rust ``#[type_name]``, which iceoryx2 compares (with the size and alignment) when a\n\
         service is opened. Run as a script, it prints every size, offset and value for\n\
         tests/abi_mirrors.rs to compare with the Rust definitions.\n\"\"\"\nimport ctypes\n",
    );
}

/// The constants as `NAME = value  # meaning` lines, group by group, then the scalar aliases.
fn py_constants(s: &mut String, consts: &[ConstantLayout]) {
    for g in ConstantGroup::ALL {
        let _ = writeln!(s, "\n# {}", g.title().replace('`', ""));
        for c in consts.iter().filter(|c| c.group == g) {
            let _ = writeln!(
                s,
                "{} = {}  # {}",
                c.name,
                value_text(c),
                c.meaning.replace('`', "")
            );
        }
    }
    s.push_str(
        "\nu8, i32, u32, u64, f64 = ctypes.c_uint8, ctypes.c_int32, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double\n",
    );
}

/// One field's `_fields_` entry (an array's length by its constant's name where one matches).
fn py_field(f: &FieldLayout, consts: &[ConstantLayout]) -> String {
    let elem = match f.ty.element {
        Element::Scalar(sc) => sc.py().to_string(),
        Element::Struct(n, _, _) => n.to_string(),
    };
    let ty = match f.ty.len {
        None => elem,
        Some(n) => match length_name(consts, n) {
            Some(name) => format!("{elem} * {name}"),
            None => format!("{elem} * {n}"),
        },
    };
    format!("        (\"{}\", {ty}),  # {}", f.name, f.note())
}

/// A payload's ctypes class: docstring, fields, `type_name()` and any extra methods.
fn py_class(s: &mut String, p: &PayloadLayout, consts: &[ConstantLayout]) {
    let _ = writeln!(s, "\n\nclass {}(ctypes.Structure):", p.name);
    let _ = writeln!(
        s,
        "    \"\"\"{}\"\"\"\n",
        wrap(&payload_text(p), "    ", 96).trim_start()
    );
    s.push_str("    _fields_ = [\n");
    for f in &p.fields {
        let _ = writeln!(s, "{}", py_field(f, consts));
    }
    s.push_str("    ]\n\n    @staticmethod\n    def type_name() -> str:\n");
    let _ = writeln!(s, "        return \"{}\"", p.type_name);
    s.push_str(python_methods(p.name));
}

/// The lists of every payload class and every constant name.
fn py_lists(s: &mut String, layouts: &[PayloadLayout], consts: &[ConstantLayout]) {
    let names: Vec<&str> = layouts.iter().map(|p| p.name).collect();
    let _ = writeln!(s, "\n\nPAYLOADS = [\n    {},\n]", names.join(",\n    "));
    let cnames: Vec<String> = consts.iter().map(|c| format!("\"{}\"", c.name)).collect();
    let _ = writeln!(s, "CONSTANTS = [\n    {},\n]", cnames.join(",\n    "));
}

/// The end of the Python mirror: `layout_lines()`, which tests/abi_mirrors.rs compares with
/// the Rust layouts, and the script entry point that prints them.
const PY_LAYOUT_LINES: &str = r#"

def _type_key(ty) -> str:
    scalars = {u8: "uint8_t", i32: "int32_t", u32: "uint32_t", u64: "uint64_t", f64: "double"}
    if ty in scalars:
        return scalars[ty]
    if issubclass(ty, ctypes.Array):
        return f"{_type_key(ty._type_)}[{ty._length_}]"
    return ty.__name__


def layout_lines() -> list:
    """'Struct type_name size align field offset type' per field, then 'const NAME value'."""
    out = []
    for cls in PAYLOADS:
        for name, ty in cls._fields_:
            out.append(
                f"{cls.__name__} {cls.type_name()} {ctypes.sizeof(cls)} {ctypes.alignment(cls)} "
                f"{name} {getattr(cls, name).offset} {_type_key(ty)}"
            )
    out.extend(f"const {name} {globals()[name]}" for name in CONSTANTS)
    return out


if __name__ == "__main__":
    print("\n".join(layout_lines()))
"#;

/// The Python ctypes module `tools/ehas_hil_abi.py`.
pub fn python_mirror() -> String {
    let consts = constants();
    let layouts = layouts();
    let mut s = String::new();
    py_preamble(&mut s, abi_version(&consts));
    py_constants(&mut s, &consts);
    for p in &layouts {
        py_class(&mut s, p, &consts);
    }
    py_lists(&mut s, &layouts, &consts);
    s.push_str(PY_LAYOUT_LINES);
    s
}

/// The table of services of `docs/abi.md` (generated section `services`).
pub fn markdown_services() -> String {
    let layouts = layouts();
    let mut s =
        String::from("| service | payload | bytes | direction | when |\n|---|---|---|---|---|\n");
    for sv in services() {
        let (payload, size) = match sv.payload {
            Some(n) => (
                format!("[{n}](#{})", n.to_lowercase()),
                layouts
                    .iter()
                    .find(|p| p.name == n)
                    .map_or(String::from("?"), |p| p.size.to_string()),
            ),
            None => (String::from("event"), String::from("-")),
        };
        let _ = writeln!(
            s,
            "| `<prefix>/{}` | {payload} | {size} | {} | {} |",
            sv.name, sv.direction, sv.when
        );
    }
    s
}

/// The generated sections of `docs/abi.md`: (name, text between its markers).
pub fn doc_sections() -> Vec<(&'static str, String)> {
    vec![
        ("services", markdown_services()),
        ("tables", markdown_tables()),
    ]
}

/// The marker lines that open and close the generated section `name` of `docs/abi.md`.
pub fn doc_markers(name: &str) -> (String, String) {
    (
        format!("<!-- BEGIN GENERATED {name}: from src/wire/layout.rs; EHAS_BLESS_ABI=1 cargo test --test abi_mirrors rewrites it -->"),
        format!("<!-- END GENERATED {name} -->"),
    )
}

/// The constant and payload tables of `docs/abi.md` (generated section `tables`).
pub fn markdown_tables() -> String {
    let consts = constants();
    let layouts = layouts();
    let mut s = String::new();
    s.push_str("### Constants\n");
    for g in ConstantGroup::ALL {
        let _ = writeln!(
            s,
            "\n{}:\n\n| name | value | meaning |\n|---|---|---|",
            upper_first(g.title())
        );
        for c in consts.iter().filter(|c| c.group == g) {
            let _ = writeln!(s, "| `{}` | {} | {} |", c.name, value_text(c), c.meaning);
        }
    }
    s.push_str("\n### Payloads\n");
    for p in &layouts {
        let _ = writeln!(s, "\n#### {}\n", p.name);
        let service = p
            .service
            .map_or(String::from("Part of another payload"), |sv| {
                format!("Service `<prefix>/{sv}`")
            });
        let _ = writeln!(
            s,
            "{}. {service}; iceoryx2 type name `{}`; {} bytes, {}-byte aligned.\n",
            p.doc.trim_end_matches('.'),
            p.type_name,
            p.size,
            p.align
        );
        s.push_str("| offset | type | field | unit | meaning |\n|---|---|---|---|---|\n");
        for f in &p.fields {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                f.offset,
                f.ty.doc(),
                f.name,
                f.unit,
                f.meaning
            );
        }
    }
    s
}

fn upper_first(t: &str) -> String {
    let mut c = t.chars();
    match c.next() {
        Some('`') => t.to_string(),
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// `text` with every generated section ([`doc_sections`]) replaced by what the table
/// generates now; an error names a section whose markers are missing or out of order.
pub fn with_doc_sections(text: &str) -> Result<String, String> {
    let mut out = text.to_string();
    for (name, body) in doc_sections() {
        let (begin, end) = doc_markers(name);
        let b = out.find(&begin).ok_or_else(|| format!("no line {begin}"))? + begin.len();
        let e = b + out[b..]
            .find(&end)
            .ok_or_else(|| format!("no line {end} after {begin}"))?;
        out = format!("{}\n\n{body}\n{}", &out[..b], &out[e..]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_payload_is_tiled_by_its_fields() {
        let all = layouts();
        assert_eq!(all.len(), 14);
        for p in &all {
            p.check_contiguous().unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn a_missing_field_is_caught() {
        let mut p = layouts().remove(1); // CommandEntry
        let f = p.fields.remove(3);
        assert_eq!(f.name, "load_n");
        let e = p.check_contiguous().expect_err("a gap");
        assert!(e.contains("CommandEntry.supply_pa"), "{e}");
    }

    #[test]
    fn types_and_lengths_come_from_the_definitions() {
        let all = layouts();
        let field = |p: &str, f: &str| {
            all.iter()
                .find(|l| l.name == p)
                .and_then(|l| l.fields.iter().find(|x| x.name == f))
                .map(|x| x.ty.key())
        };
        assert_eq!(
            field("CommandFrame", "entries").as_deref(),
            Some("CommandEntry[64]")
        );
        assert_eq!(
            field("CommandFrame", "header").as_deref(),
            Some("CommandHeader")
        );
        assert_eq!(
            field("ActuatorDescription", "name").as_deref(),
            Some("uint8_t[32]")
        );
        assert_eq!(
            field("CommandEntry", "pwm_direction").as_deref(),
            Some("int32_t")
        );
        assert_eq!(
            field("FaultControl", "text").as_deref(),
            Some("uint8_t[8192]")
        );
    }

    #[test]
    fn constants_have_their_values() {
        let c = constants();
        let v = |n: &str| c.iter().find(|x| x.name == n).map(|x| x.value);
        assert_eq!(v("CMD_PWM"), Some(8));
        assert_eq!(v("PWM_FLOAT"), Some(2));
        assert_eq!(v("MAX_ACTUATORS"), Some(64));
        assert_eq!(v("FB_CAVITATION"), Some(512));
        let mut names: Vec<&str> = c.iter().map(|x| x.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), c.len(), "a constant listed twice");
    }

    #[test]
    fn markers_frame_the_generated_sections() {
        let (b1, e1) = doc_markers("services");
        let (b2, e2) = doc_markers("tables");
        let doc = format!("intro\n{b1}\nOUTDATED-1\n{e1}\nmiddle\n{b2}\nOUTDATED-2\n{e2}\nafter\n");
        let new = with_doc_sections(&doc).expect("markers");
        assert!(new.starts_with(&format!("intro\n{b1}\n\n| service |")));
        assert!(new.contains(&format!("\n{e1}\nmiddle\n{b2}\n\n### Constants")));
        assert!(new.ends_with(&format!("\n{e2}\nafter\n")));
        assert!(!new.contains("OUTDATED"));
        assert_eq!(with_doc_sections(&new).as_deref(), Ok(new.as_str()));
        let e = with_doc_sections(&format!("{b1}\n{e1}\n")).expect_err("no tables markers");
        assert!(e.contains("BEGIN GENERATED tables"), "{e}");
    }

    #[test]
    fn every_service_payload_is_a_payload() {
        let all = layouts();
        for sv in services() {
            if let Some(n) = sv.payload {
                let p = all
                    .iter()
                    .find(|p| p.name == n)
                    .expect("a payload of the table");
                assert_eq!(p.service, Some(sv.name));
            }
        }
        let with_service = all.iter().filter(|p| p.service.is_some()).count();
        assert_eq!(
            with_service, 8,
            "the frames, description, status, ack, fault control and ack"
        );
    }
}
