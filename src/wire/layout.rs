//! Field layouts of the ABI 2 payloads, for the documentation tables and the mirror checks.
//!
//! Stub on the plant branch (helper C): the signature of before, covering the payloads whose
//! fields are flat; helper E's `layout.rs` (every payload, arrays and constants) replaces it.

use super::frame::{CommandEntry, CommandHeader, FeedbackEntry, FeedbackHeader};
use super::{Ack, Status};

/// One field of a payload layout, for the documentation tables and the mirror checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name.
    pub name: &'static str,
    /// Byte offset.
    pub offset: usize,
    /// C type (`uint32_t`, `uint64_t`, `int32_t`, `double`).
    pub c_type: &'static str,
}

macro_rules! layout {
    ($t:ty, $($f:ident : $c:literal),* $(,)?) => {
        &[$(FieldLayout { name: stringify!($f), offset: std::mem::offset_of!($t, $f), c_type: $c }),*]
    };
}

/// Name, iceoryx2 type name, size and field layout of the flat payloads (for tests and docs).
pub fn layouts() -> [(&'static str, &'static str, usize, &'static [FieldLayout]); 6] {
    [
        (
            "CommandHeader",
            "ehas_hil::CommandHeader_v2",
            std::mem::size_of::<CommandHeader>(),
            layout!(CommandHeader, version: "uint32_t", count: "uint32_t", sequence: "uint64_t",
                send_time_ns: "uint64_t", reserved: "uint64_t"),
        ),
        (
            "CommandEntry",
            "ehas_hil::CommandEntry_v2",
            std::mem::size_of::<CommandEntry>(),
            layout!(CommandEntry, flags: "uint32_t", valve_bits: "uint32_t", current_ma: "double",
                load_n: "double", supply_pa: "double", return_pa: "double", pwm_duty: "double",
                pwm_hz: "double", pwm_direction: "int32_t", reserved: "uint32_t"),
        ),
        (
            "FeedbackHeader",
            "ehas_hil::FeedbackHeader_v2",
            std::mem::size_of::<FeedbackHeader>(),
            layout!(FeedbackHeader, version: "uint32_t", status: "uint32_t", tick: "uint64_t",
                sim_time_ns: "uint64_t", publish_time_ns: "uint64_t",
                command_sequence: "uint64_t", command_send_time_ns: "uint64_t",
                deadline_misses: "uint64_t", count: "uint32_t", reserved: "uint32_t"),
        ),
        (
            "FeedbackEntry",
            "ehas_hil::FeedbackEntry_v2",
            std::mem::size_of::<FeedbackEntry>(),
            layout!(FeedbackEntry, status: "uint32_t", reserved: "uint32_t", position_m: "double",
                velocity_m_s: "double", p_head_pa: "double", p_rod_pa: "double",
                supply_pa: "double", return_pa: "double", lagged_current_ma: "double",
                current_applied_ma: "double", load_n: "double", fault_mask: "uint64_t",
                commands_rejected: "uint64_t"),
        ),
        (
            "Status",
            "ehas_hil::Status_v2",
            std::mem::size_of::<Status>(),
            layout!(Status, version: "uint32_t", state: "uint32_t", ticks: "uint64_t",
                misses_late_wakeup: "uint64_t", misses_compute_overrun: "uint64_t",
                commands_received: "uint64_t", commands_rejected: "uint64_t",
                watchdog_trips: "uint64_t", wakeup_p99_ns: "uint64_t", wakeup_max_ns: "uint64_t",
                compute_p99_ns: "uint64_t", compute_max_ns: "uint64_t", records_dropped: "uint64_t",
                fault_changes_applied: "uint64_t", fault_changes_rejected: "uint64_t",
                misses_late_response: "uint64_t", response_p99_ns: "uint64_t",
                response_max_ns: "uint64_t"),
        ),
        (
            "Ack",
            "ehas_hil::Ack_v2",
            std::mem::size_of::<Ack>(),
            layout!(Ack, version: "uint32_t", reserved: "uint32_t", tick: "uint64_t"),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use super::*;

    #[test]
    fn sizes_alignment_and_no_padding() {
        assert_eq!(std::mem::size_of::<Status>(), 136);
        assert_eq!(std::mem::size_of::<Ack>(), 16);
        assert_eq!(
            std::mem::size_of::<FaultControl>(),
            16 + FAULT_CONTROL_TEXT_BYTES
        );
        assert_eq!(std::mem::offset_of!(FaultControl, text), 16);
        let c = FaultControl::new(FAULT_OP_REPLACE, "[[fault]]").expect("fits");
        assert_eq!(c.text(), Some("[[fault]]"));
        assert!(
            FaultControl::new(FAULT_OP_REPLACE, &"x".repeat(FAULT_CONTROL_TEXT_BYTES + 1))
                .is_none()
        );
        for (name, _, size, fields) in layouts() {
            // contiguous fields: each starts where the previous ended (no hidden padding)
            let mut end = 0;
            for f in fields {
                assert_eq!(f.offset, end, "{name}.{} is not contiguous", f.name);
                end += if f.c_type.ends_with("32_t") { 4 } else { 8 };
            }
            assert_eq!(end, size, "{name} has trailing padding");
        }
    }

    #[test]
    fn type_names_carry_the_version() {
        use iceoryx2::prelude::ZeroCopySend;
        for (name, tn, _, _) in layouts() {
            assert!(tn.ends_with(&format!("_v{ABI_VERSION}")), "{name}: {tn}");
        }
        // SAFETY of the calls: type_name is a plain accessor generated by the derive.
        assert_eq!(
            unsafe { CommandFrame::type_name() },
            "ehas_hil::CommandFrame_v2"
        );
        assert_eq!(
            unsafe { FeedbackFrame::type_name() },
            "ehas_hil::FeedbackFrame_v2"
        );
        assert_eq!(unsafe { Status::type_name() }, "ehas_hil::Status_v2");
        assert_eq!(unsafe { FaultAck::type_name() }, "ehas_hil::FaultAck_v2");
    }
}
