"""ehas-hil IPC ABI, version 1: Python ctypes mirror of src/wire/mod.rs.

Use with the PyPI package ``iceoryx2==0.10.0`` (the same version as the plant's Rust crate):
``node.service_builder(...).publish_subscribe(Command)``. Each class's ``type_name()`` must match
the Rust ``#[type_name]`` exactly, or opening the service fails. tests/abi_mirrors.rs checks
every size and offset here against the Rust definitions.
"""
import ctypes

ABI_VERSION = 1

CMD_SUPPLY_OVERRIDE = 1 << 0
CMD_RETURN_OVERRIDE = 1 << 1

FB_STALE_COMMAND = 1 << 0
FB_AT_RETRACT_STOP = 1 << 1
FB_AT_EXTEND_STOP = 1 << 2
FB_FAULT_ACTIVE = 1 << 3
FB_OVERRUN = 1 << 4
FB_COMMAND_REJECTED = 1 << 5
FB_NO_COMMAND_YET = 1 << 6
FB_PLAYBACK = 1 << 7
FB_MODEL_INVALID = 1 << 8  # latched: the model went invalid; last valid state held
FB_CAVITATION = 1 << 9

u32, u64, f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


class Command(ctypes.Structure):
    """<prefix>/command: controller -> plant, latest value wins (56 bytes)."""

    _fields_ = [
        ("version", u32),
        ("flags", u32),
        ("sequence", u64),
        ("send_time_ns", u64),
        ("current_ma", f64),
        ("load_n", f64),
        ("supply_pa", f64),
        ("return_pa", f64),
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Command_v1"


class Feedback(ctypes.Structure):
    """<prefix>/feedback: plant -> controllers every tick (144 bytes)."""

    _fields_ = [
        ("version", u32),
        ("status", u32),
        ("tick", u64),
        ("sim_time_ns", u64),
        ("publish_time_ns", u64),
        ("command_sequence", u64),
        ("command_send_time_ns", u64),
        ("position_m", f64),
        ("velocity_m_s", f64),
        ("p_head_pa", f64),
        ("p_rod_pa", f64),
        ("supply_pa", f64),
        ("return_pa", f64),
        ("lagged_current_ma", f64),
        ("current_applied_ma", f64),
        ("load_n", f64),
        ("fault_mask", u64),
        ("commands_rejected", u64),
        ("deadline_misses", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Feedback_v1"


class Shadow(ctypes.Structure):
    """<prefix>/shadow: simplified vs reference, shadow mode only (88 bytes)."""

    _fields_ = [
        ("version", u32),
        ("reserved", u32),
        ("tick", u64),
        ("simplified_position_m", f64),
        ("simplified_velocity_m_s", f64),
        ("simplified_p_head_pa", f64),
        ("simplified_p_rod_pa", f64),
        ("reference_position_m", f64),
        ("reference_velocity_m_s", f64),
        ("reference_p_head_pa", f64),
        ("reference_p_rod_pa", f64),
        ("position_diff_m", f64),
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Shadow_v1"


class Status(ctypes.Structure):
    """<prefix>/status: about once a second (136 bytes)."""

    _fields_ = [
        ("version", u32),
        ("state", u32),
        ("ticks", u64),
        ("misses_late_wakeup", u64),
        ("misses_compute_overrun", u64),
        ("commands_received", u64),
        ("commands_rejected", u64),
        ("watchdog_trips", u64),
        ("wakeup_p99_ns", u64),
        ("wakeup_max_ns", u64),
        ("compute_p99_ns", u64),
        ("compute_max_ns", u64),
        ("records_dropped", u64),
        ("fault_changes_applied", u64),
        ("fault_changes_rejected", u64),
        ("misses_late_response", u64),
        ("response_p99_ns", u64),
        ("response_max_ns", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Status_v1"


class Ack(ctypes.Structure):
    """<prefix>/ack: client -> `replay --playback --lockstep` (16 bytes)."""

    _fields_ = [("version", u32), ("reserved", u32), ("tick", u64)]

    @staticmethod
    def type_name() -> str:
        return "ehas_hil::Ack_v1"


PAYLOADS = [Command, Feedback, Shadow, Status, Ack]


def layout_lines():
    """One line per field: 'Struct.type_name size field offset ctype' (for the mirror test)."""
    names = {ctypes.c_uint32: "uint32_t", ctypes.c_uint64: "uint64_t", ctypes.c_double: "double"}
    out = []
    for cls in PAYLOADS:
        for name, ty in cls._fields_:
            out.append(f"{cls.__name__} {cls.type_name()} {ctypes.sizeof(cls)} {name} {getattr(cls, name).offset} {names[ty]}")
    return out


if __name__ == "__main__":
    print("\n".join(layout_lines()))
