"""ehas-hil IPC ABI, version 3: the Python ctypes mirror of src/wire/.

GENERATED from src/wire/layout.rs: do not edit; `EHAS_BLESS_ABI=1 cargo test --test abi_mirrors` rewrites it.

Use with the PyPI package ``iceoryx2==0.10.0`` (the version of the plant's Rust crate):
``node.service_builder(...).publish_subscribe(FeedbackFrame)``. Each class's ``type_name()`` is
the Rust ``#[type_name]``, which iceoryx2 compares (with the size and alignment) when a
service is opened. Run as a script, it prints every size, offset and value for
tests/abi_mirrors.rs to compare with the Rust definitions.
"""
import ctypes

# version and array lengths
ABI_VERSION = 3  # layout version: the version field of every payload; a type name's _v<N> is the version its layout last changed in (3 for the entries and frames, 2 for the rest)
MAX_ACTUATORS = 64  # most actuators one plant can have: the length of every entry array
ACTUATOR_NAME_BYTES = 32  # bytes of ActuatorDescription.name
FAULT_CONTROL_TEXT_BYTES = 8192  # bytes of FaultControl.text

# CommandEntry.flags bits
CMD_SUPPLY_OVERRIDE = 0x1  # supply_pa overrides the configured supply pressure
CMD_RETURN_OVERRIDE = 0x2  # return_pa overrides the configured return pressure
CMD_VALVE_BITS = 0x4  # drive an on/off valve pair by the raw bits of valve_bits
CMD_PWM = 0x8  # drive an on/off valve pair by the PWM descriptor (pwm_*)
CMD_KNOWN_FLAGS = 0xf  # every flag of this version (others are rejected)

# CommandEntry.pwm_direction codes
PWM_FLOAT = 2  # both valves on for the whole period (pwm_duty ignored)

# FeedbackEntry.status and FeedbackHeader.status bits
FB_STALE_COMMAND = 0x1  # the last valid command is watchdog.timeout_s or more old: the watchdog action applies (before the first command: FB_NO_COMMAND_YET)
FB_AT_RETRACT_STOP = 0x2  # the piston is at the retracted stop
FB_AT_EXTEND_STOP = 0x4  # the piston is at the extended stop
FB_FAULT_ACTIVE = 0x8  # at least one injected fault is active (see fault_mask)
FB_OVERRUN = 0x10  # this tick follows one or more missed deadlines (header)
FB_COMMAND_REJECTED = 0x20  # this actuator's command entry received this tick was rejected (not applied), or the whole sample was
FB_NO_COMMAND_YET = 0x40  # this actuator has had no valid command since the plant started (it gets 0 mA)
FB_PLAYBACK = 0x80  # played back from a recording, not live (header; replay --playback --mark)
FB_MODEL_INVALID = 0x100  # latched: the model went non-finite or left its physical bounds; the state published is the last valid one (rt.on_model_invalid)
FB_CAVITATION = 0x200  # a chamber pressure is held at the pressure floor (an aiding load beyond what the fluid can hold)

# ActuatorDescription kind and mode codes
VALVE_PROPORTIONAL = 1  # valve_kind: proportional current-lag servovalve
HYDRAULICS_ALGEBRAIC = 1  # hydraulics_kind: algebraic chamber pressures at the tick (simplified model)
HYDRAULICS_STIFF = 2  # hydraulics_kind: chamber pressure ODEs at substeps (stiff reference)
MECHANICS_RIGID_PISTON = 1  # mechanics_kind: rigid piston, hybrid stick-slip friction, inelastic stops
MODE_SIMPLIFIED = 1  # mode: the simplified model is the plant
MODE_REFERENCE = 2  # mode: the stiff reference model is the plant
MODE_SHADOW = 3  # mode: simplified is the plant, the reference runs beside it (shadow service)

# FaultControl.op codes
FAULT_OP_REPLACE = 1  # replace the schedule with text
FAULT_OP_CLEAR = 2  # clear every fault

# FaultAck.result codes
FAULT_ACK_APPLIED = 1  # the schedule is in force from tick on
FAULT_ACK_REJECTED = 2  # the request was invalid (the plant logs why); nothing changed
FAULT_ACK_BUSY = 3  # earlier changes are still waiting for a tick boundary; nothing changed, try again

u8, i32, u32, u64, f64 = ctypes.c_uint8, ctypes.c_int32, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


class CommandHeader(ctypes.Structure):
    """The header of a command sample. 32 bytes."""

    _fields_ = [
        ("version", u32),  # must be ABI_VERSION, or the whole sample is rejected
        ("count", u32),  # entries in use, 0 to the plant's actuator count (more: the whole sample is rejected); entries past it are not commanded by this sample
        ("sequence", u64),  # chosen by the controller, increasing; echoed in the feedback header
        ("send_time_ns", u64),  # ns; CLOCK_MONOTONIC at send; echoed in the feedback header
        ("reserved", u64),  # 0
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::CommandHeader_v2"


class CommandEntry(ctypes.Structure):
    """One actuator's command, at the actuator's index (its place in the plant description). An
    entry within count is a command, also when it is all zeros (0 mA, no load); a bad entry (a
    non-finite number, an unknown flag, a flag the actuator's valve kind does not take) is
    rejected and flagged FB_COMMAND_REJECTED in that actuator's feedback entry only. 80 bytes."""

    _fields_ = [
        ("flags", u32),  # CMD_* bits
        ("valve_bits", u32),  # with CMD_VALVE_BITS: bit 0 on/off valve 1 (extend), bit 1 valve 2 (retract)
        ("current_ma", f64),  # mA; servovalve (torque-motor) current, positive extends
        ("load_n", f64),  # N; external load, positive opposes extension
        ("supply_pa", f64),  # Pa; supply pressure (absolute), with CMD_SUPPLY_OVERRIDE
        ("return_pa", f64),  # Pa; return pressure (absolute), with CMD_RETURN_OVERRIDE
        ("pwm_duty", f64),  # with CMD_PWM: duty, 0 to 1
        ("pwm_hz", f64),  # Hz; with CMD_PWM: PWM frequency (> 0)
        ("pwm_direction", i32),  # with CMD_PWM: +1 pulses valve 1, -1 valve 2, 0 neither, PWM_FLOAT both on
        ("reserved", u32),  # 0
        ("lever_input_m", f64),  # m; input-lever displacement, read by the actuators whose loop is closed by a lever linkage and ignored by the others (no flag: 0 is the lever at neutral); must be finite (ABI 3)
        ("pwm_phase", f64),  # with CMD_PWM: phase, a fraction of a period in [0, 1): the PWM grid's first boundary is delayed by pwm_phase / pwm_hz from the tick the descriptor takes effect; 0 starts it at once, as ABI 2 did (ABI 3)
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::CommandEntry_v3"


class CommandFrame(ctypes.Structure):
    """Service <prefix>/command. The controller's command for the whole plant, one sample per tick
    at most (the newest by send_time_ns, then sequence, wins). 5152 bytes."""

    _fields_ = [
        ("header", CommandHeader),  # version, count, sequence, send time
        ("entries", CommandEntry * MAX_ACTUATORS),  # one entry per actuator, in the plant's order
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::CommandFrame_v3"


class FeedbackHeader(ctypes.Structure):
    """The header of a feedback sample. 64 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("status", u32),  # plant-wide FB_* bits: the OR of every entry's status, plus FB_OVERRUN and FB_PLAYBACK
        ("tick", u64),  # plant tick this feedback belongs to (0-based)
        ("sim_time_ns", u64),  # ns; simulated time at the end of this tick, (tick + 1) x tick_ns
        ("publish_time_ns", u64),  # ns; CLOCK_MONOTONIC just before publishing
        ("command_sequence", u64),  # sequence of the newest command sample applied (0: none yet)
        ("command_send_time_ns", u64),  # ns; send_time_ns of that sample (0: none yet)
        ("deadline_misses", u64),  # missed cycles since start
        ("count", u32),  # entries in use: the plant's actuator count
        ("reserved", u32),  # 0
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::FeedbackHeader_v2"


class FeedbackEntry(ctypes.Structure):
    """One actuator's feedback, at the actuator's index. 128 bytes."""

    _fields_ = [
        ("status", u32),  # FB_* bits of this actuator
        ("reserved", u32),  # 0
        ("position_m", f64),  # m; LVDT position, 0 = fully retracted (after sensor faults)
        ("velocity_m_s", f64),  # m/s; piston velocity
        ("p_head_pa", f64),  # Pa; head-chamber pressure transducer, absolute (after sensor faults)
        ("p_rod_pa", f64),  # Pa; rod-chamber pressure transducer, absolute (after sensor faults)
        ("supply_pa", f64),  # Pa; supply pressure in effect
        ("return_pa", f64),  # Pa; return pressure in effect
        ("lagged_current_ma", f64),  # mA; valve stage state as an equivalent current (the proportional valve's lagged current)
        ("current_applied_ma", f64),  # mA; current applied this tick (after validation and watchdog action)
        ("load_n", f64),  # N; external load applied this tick
        ("fault_mask", u64),  # active fault bits of this actuator (bit per fault kind, see docs/recording.md)
        ("commands_rejected", u64),  # command entries of this actuator rejected since start
        ("valve_opening_1", f64),  # the valve stage's first opening, a signed fraction of full opening, -1 to 1; meaning per valve kind (see the valve openings section of docs/abi.md) (ABI 3)
        ("valve_opening_2", f64),  # the valve stage's second opening, as valve_opening_1 (0 for kinds with one opening) (ABI 3)
        ("rod_position_m", f64),  # m; rod position relative to the cylinder body, the model's value (no sensor fault applies): the true position unless the output is not the rod (a surface on a linkage) (ABI 3)
        ("reserved2", u64),  # 0 (ABI 3)
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::FeedbackEntry_v3"


class FeedbackFrame(ctypes.Structure):
    """Service <prefix>/feedback. The plant's feedback for one tick, published every tick; then the
    event <prefix>/feedback-ready is notified. 8256 bytes."""

    _fields_ = [
        ("header", FeedbackHeader),  # tick, times, echoed sequence, plant-wide status
        ("entries", FeedbackEntry * MAX_ACTUATORS),  # one entry per actuator, in the plant's order
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::FeedbackFrame_v3"


class ShadowEntry(ctypes.Structure):
    """One actuator's shadow comparison: the simplified model (the plant) beside the stiff
    reference, on the same inputs. 72 bytes."""

    _fields_ = [
        ("simplified_position_m", f64),  # m; simplified model (the plant)
        ("simplified_velocity_m_s", f64),  # m/s
        ("simplified_p_head_pa", f64),  # Pa
        ("simplified_p_rod_pa", f64),  # Pa
        ("reference_position_m", f64),  # m; stiff reference model
        ("reference_velocity_m_s", f64),  # m/s
        ("reference_p_head_pa", f64),  # Pa
        ("reference_p_rod_pa", f64),  # Pa
        ("position_diff_m", f64),  # m; simplified - reference
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::ShadowEntry_v2"


class ShadowFrame(ctypes.Structure):
    """Service <prefix>/shadow. The shadow comparison of every actuator in shadow mode, every tick
    (the service exists only when at least one actuator runs in shadow mode). 4640 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("count", u32),  # entries in use: the plant's actuator count
        ("tick", u64),  # plant tick (as the feedback's)
        ("shadow_mask", u64),  # bit i set: actuator i runs in shadow mode and entries[i] is valid
        ("reserved", u64),  # 0
        ("entries", ShadowEntry * MAX_ACTUATORS),  # one entry per actuator (zero where its bit in shadow_mask is clear)
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::ShadowFrame_v2"


class ActuatorDescription(ctypes.Structure):
    """One actuator as the plant describes it. 48 bytes."""

    _fields_ = [
        ("name", u8 * ACTUATOR_NAME_BYTES),  # the actuator's name, UTF-8, zero-padded (no terminator when all 32 bytes are used)
        ("valve_kind", u32),  # VALVE_* code
        ("hydraulics_kind", u32),  # HYDRAULICS_* code of the model that is the plant
        ("mechanics_kind", u32),  # MECHANICS_* code
        ("mode", u32),  # MODE_* code
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::ActuatorDescription_v2"

    def name_str(self) -> str:
        """The name as text (up to the first zero byte)."""
        return bytes(self.name).split(b"\0", 1)[0].decode("utf-8")


class PlantDescription(ctypes.Structure):
    """Service <prefix>/description. The plant's actuators, published once at start-up with history
    1, so a client that starts later still gets it: resolve a name to its index here once, then
    read and write entries[index]. 3088 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("count", u32),  # actuators in the plant
        ("tick_ns", u64),  # ns; plant tick period
        ("actuators", ActuatorDescription * MAX_ACTUATORS),  # one per actuator, in the plant's order (index = entry index in every frame)
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::PlantDescription_v2"

    def names(self) -> list:
        """The actuators' names, in the plant's order (index = entry index)."""
        return [self.actuators[i].name_str() for i in range(min(self.count, MAX_ACTUATORS))]

    def index_of(self, name: str):
        """The index of the actuator called `name` (None: the plant has none of that name)."""
        names = self.names()
        return names.index(name) if name in names else None


class Status(ctypes.Structure):
    """Service <prefix>/status. Plant status, published about once a second by the non-real-time
    side, history 1. 136 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("state", u32),  # 1 running, 2 stopping
        ("ticks", u64),  # ticks executed
        ("misses_late_wakeup", u64),  # missed cycles caused by late wake-ups (the OS)
        ("misses_compute_overrun", u64),  # missed cycles caused by compute overruns (ours)
        ("commands_received", u64),  # valid commands applied
        ("commands_rejected", u64),  # commands rejected
        ("watchdog_trips", u64),  # transitions into the stale state
        ("wakeup_p99_ns", u64),  # ns; wake-up lateness p99 since start
        ("wakeup_max_ns", u64),  # ns; wake-up lateness max since start
        ("compute_p99_ns", u64),  # ns; compute time p99 since start
        ("compute_max_ns", u64),  # ns; compute time max since start
        ("records_dropped", u64),  # telemetry records dropped (ring full)
        ("fault_changes_applied", u64),  # fault schedule changes applied while running
        ("fault_changes_rejected", u64),  # fault schedule changes rejected (invalid)
        ("misses_late_response", u64),  # of the missed cycles, feedback published after the next deadline
        ("response_p99_ns", u64),  # ns; response time (feedback out - tick deadline) p99 since start
        ("response_max_ns", u64),  # ns; response time max since start
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Status_v2"


class Ack(ctypes.Structure):
    """Service <prefix>/ack. A client's acknowledgement of a feedback sample, used by replay
    --playback --lockstep: the player publishes the next recorded sample only after the client
    under test acknowledged the previous one (then notifies <prefix>/ack-ready). A live plant
    ignores it. 16 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("reserved", u32),  # 0
        ("tick", u64),  # the feedback header's tick processed
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Ack_v2"


class FaultControl(ctypes.Structure):
    """Service <prefix>/fault-control. A request to change the fault schedule of a running plant
    (non-real-time side). The text is a fault schedule TOML (the format of hil-config/faults/),
    UTF-8, text_len bytes; its times count from the plant's start, and events already due start
    at the next tick boundary. 8208 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("op", u32),  # FAULT_OP_*
        ("text_len", u32),  # bytes; length of the schedule text
        ("request_id", u32),  # echoed in the FaultAck (0: no answer wanted)
        ("text", u8 * FAULT_CONTROL_TEXT_BYTES),  # fault schedule TOML, UTF-8
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::FaultControl_v2"

    @staticmethod
    def with_text(op: int, text: str, request_id: int = 0) -> "FaultControl":
        """A request with `op` and a schedule text (ValueError if it does not fit)."""
        b = text.encode("utf-8")
        if len(b) > FAULT_CONTROL_TEXT_BYTES:
            raise ValueError(f"fault schedule text of {len(b)} bytes > {FAULT_CONTROL_TEXT_BYTES}")
        c = FaultControl(version=ABI_VERSION, op=op, text_len=len(b), request_id=request_id)
        ctypes.memmove(c.text, b, len(b))
        return c


class FaultAck(ctypes.Structure):
    """Service <prefix>/fault-ack. The plant's answer to a FaultControl request, from its
    non-real-time side, then the event <prefix>/fault-ack-ready is notified: a few milliseconds
    after the tick boundary the change applied at. 24 bytes."""

    _fields_ = [
        ("version", u32),  # ABI_VERSION
        ("result", u32),  # FAULT_ACK_*
        ("request_id", u32),  # the request's request_id
        ("reserved", u32),  # 0
        ("tick", u64),  # applied: the first tick run with the new schedule (the feedback header's tick of the first feedback showing it); otherwise the ticks run so far
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::FaultAck_v2"


PAYLOADS = [
    CommandHeader,
    CommandEntry,
    CommandFrame,
    FeedbackHeader,
    FeedbackEntry,
    FeedbackFrame,
    ShadowEntry,
    ShadowFrame,
    ActuatorDescription,
    PlantDescription,
    Status,
    Ack,
    FaultControl,
    FaultAck,
]
CONSTANTS = [
    "ABI_VERSION",
    "MAX_ACTUATORS",
    "ACTUATOR_NAME_BYTES",
    "FAULT_CONTROL_TEXT_BYTES",
    "CMD_SUPPLY_OVERRIDE",
    "CMD_RETURN_OVERRIDE",
    "CMD_VALVE_BITS",
    "CMD_PWM",
    "CMD_KNOWN_FLAGS",
    "PWM_FLOAT",
    "FB_STALE_COMMAND",
    "FB_AT_RETRACT_STOP",
    "FB_AT_EXTEND_STOP",
    "FB_FAULT_ACTIVE",
    "FB_OVERRUN",
    "FB_COMMAND_REJECTED",
    "FB_NO_COMMAND_YET",
    "FB_PLAYBACK",
    "FB_MODEL_INVALID",
    "FB_CAVITATION",
    "VALVE_PROPORTIONAL",
    "HYDRAULICS_ALGEBRAIC",
    "HYDRAULICS_STIFF",
    "MECHANICS_RIGID_PISTON",
    "MODE_SIMPLIFIED",
    "MODE_REFERENCE",
    "MODE_SHADOW",
    "FAULT_OP_REPLACE",
    "FAULT_OP_CLEAR",
    "FAULT_ACK_APPLIED",
    "FAULT_ACK_REJECTED",
    "FAULT_ACK_BUSY",
]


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
