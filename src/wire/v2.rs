//! ABI 2: the command and feedback entries of before ABI 3 (`CommandEntry_v2`, 64 bytes;
//! `FeedbackEntry_v2`, 96 bytes). No service carries them any more; they are kept so that
//! recordings of format 2, whose tick frames hold them, stay readable, and they convert to and
//! from ABI 3's entries ([`CommandEntry::to_v3`], [`FeedbackEntry::to_v3`]). ABI 2's headers
//! are ABI 3's (same layout, same type names), so nothing else of ABI 2 needs keeping.
//!
//! ABI 3 only appended fields to both entries, so an ABI 2 entry is the prefix of the ABI 3
//! entry of the same values; the fields ABI 3 added convert to zero (they were not there).

use iceoryx2::prelude::*;

/// Layout version of the payloads in this module.
pub const ABI_VERSION: u32 = 2;

/// One actuator's command on ABI 2. 64 bytes.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::CommandEntry_v2")]
pub struct CommandEntry {
    /// `CMD_*` flags.
    pub flags: u32,
    /// On/off valve bits.
    pub valve_bits: u32,
    /// Servovalve current, mA.
    pub current_ma: f64,
    /// External load, N.
    pub load_n: f64,
    /// Supply pressure override, Pa.
    pub supply_pa: f64,
    /// Return pressure override, Pa.
    pub return_pa: f64,
    /// PWM duty, 0..=1.
    pub pwm_duty: f64,
    /// PWM frequency, Hz.
    pub pwm_hz: f64,
    /// PWM direction.
    pub pwm_direction: i32,
    /// Zero.
    pub reserved: u32,
}

/// One actuator's feedback on ABI 2. 96 bytes.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bincode::Encode, bincode::Decode,
)]
#[repr(C)]
#[type_name("ehas_hil::FeedbackEntry_v2")]
pub struct FeedbackEntry {
    /// `FB_*` bits of this actuator.
    pub status: u32,
    /// Zero.
    pub reserved: u32,
    /// LVDT position, m, after sensor faults.
    pub position_m: f64,
    /// Piston velocity, m/s.
    pub velocity_m_s: f64,
    /// Head-chamber pressure, Pa, after sensor faults.
    pub p_head_pa: f64,
    /// Rod-chamber pressure, Pa, after sensor faults.
    pub p_rod_pa: f64,
    /// Supply pressure in effect, Pa.
    pub supply_pa: f64,
    /// Return pressure in effect, Pa.
    pub return_pa: f64,
    /// Valve stage state as an equivalent current, mA.
    pub lagged_current_ma: f64,
    /// Current applied this tick, mA.
    pub current_applied_ma: f64,
    /// Load applied this tick, N.
    pub load_n: f64,
    /// Active fault bits.
    pub fault_mask: u64,
    /// Command entries rejected since start.
    pub commands_rejected: u64,
}

impl CommandEntry {
    /// The ABI 3 entry of the same values: `lever_input_m` and `pwm_phase` 0 (a lever at its
    /// neutral point, a PWM grid starting at once: what ABI 2 meant).
    pub fn to_v3(&self) -> super::CommandEntry {
        super::CommandEntry {
            flags: self.flags,
            valve_bits: self.valve_bits,
            current_ma: self.current_ma,
            load_n: self.load_n,
            supply_pa: self.supply_pa,
            return_pa: self.return_pa,
            pwm_duty: self.pwm_duty,
            pwm_hz: self.pwm_hz,
            pwm_direction: self.pwm_direction,
            reserved: self.reserved,
            lever_input_m: 0.0,
            pwm_phase: 0.0,
        }
    }

    /// The ABI 2 view of an ABI 3 entry (its new fields dropped).
    pub fn from_v3(e: &super::CommandEntry) -> CommandEntry {
        CommandEntry {
            flags: e.flags,
            valve_bits: e.valve_bits,
            current_ma: e.current_ma,
            load_n: e.load_n,
            supply_pa: e.supply_pa,
            return_pa: e.return_pa,
            pwm_duty: e.pwm_duty,
            pwm_hz: e.pwm_hz,
            pwm_direction: e.pwm_direction,
            reserved: e.reserved,
        }
    }
}

impl FeedbackEntry {
    /// The ABI 3 entry of the same values: the valve openings and the rod position 0 (format 2
    /// did not record them; 0 says "not recorded", not a reading).
    pub fn to_v3(&self) -> super::FeedbackEntry {
        super::FeedbackEntry {
            status: self.status,
            reserved: self.reserved,
            position_m: self.position_m,
            velocity_m_s: self.velocity_m_s,
            p_head_pa: self.p_head_pa,
            p_rod_pa: self.p_rod_pa,
            supply_pa: self.supply_pa,
            return_pa: self.return_pa,
            lagged_current_ma: self.lagged_current_ma,
            current_applied_ma: self.current_applied_ma,
            load_n: self.load_n,
            fault_mask: self.fault_mask,
            commands_rejected: self.commands_rejected,
            valve_opening_1: 0.0,
            valve_opening_2: 0.0,
            rod_position_m: 0.0,
            reserved2: 0,
        }
    }

    /// The ABI 2 view of an ABI 3 entry (its new fields dropped).
    pub fn from_v3(e: &super::FeedbackEntry) -> FeedbackEntry {
        FeedbackEntry {
            status: e.status,
            reserved: e.reserved,
            position_m: e.position_m,
            velocity_m_s: e.velocity_m_s,
            p_head_pa: e.p_head_pa,
            p_rod_pa: e.p_rod_pa,
            supply_pa: e.supply_pa,
            return_pa: e.return_pa,
            lagged_current_ma: e.lagged_current_ma,
            current_applied_ma: e.current_applied_ma,
            load_n: e.load_n,
            fault_mask: e.fault_mask,
            commands_rejected: e.commands_rejected,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_type_names_differ_from_abi_3() {
        assert_eq!(std::mem::size_of::<CommandEntry>(), 64);
        assert_eq!(std::mem::size_of::<FeedbackEntry>(), 96);
        // SAFETY of the calls: type_name is a plain accessor generated by the derive.
        unsafe {
            assert_eq!(CommandEntry::type_name(), "ehas_hil::CommandEntry_v2");
            assert_eq!(FeedbackEntry::type_name(), "ehas_hil::FeedbackEntry_v2");
            assert_eq!(
                super::super::CommandEntry::type_name(),
                "ehas_hil::CommandEntry_v3"
            );
            assert_eq!(
                super::super::CommandFrame::type_name(),
                "ehas_hil::CommandFrame_v3"
            );
            assert_eq!(
                super::super::FeedbackFrame::type_name(),
                "ehas_hil::FeedbackFrame_v3"
            );
        }
    }

    /// ABI 3 appended its fields: an ABI 2 entry's bincode encoding is the prefix of the ABI
    /// 3 entry's, and the conversions are exact on the fields both have.
    #[test]
    fn abi_2_entries_are_the_prefix_of_abi_3_ones() {
        let enc = |v: &dyn Fn(&mut Vec<u8>)| {
            let mut b = Vec::new();
            v(&mut b);
            b
        };
        let cfg = bincode::config::standard().with_fixed_int_encoding();
        let c = CommandEntry {
            flags: 8,
            valve_bits: 3,
            current_ma: f64::from_bits(0x7ff8_0000_0000_0002),
            pwm_duty: 0.25,
            pwm_hz: 20.0,
            pwm_direction: -1,
            ..CommandEntry::default()
        };
        let c3 = c.to_v3();
        assert_eq!((c3.lever_input_m, c3.pwm_phase), (0.0, 0.0));
        let a = enc(&|b| {
            bincode::encode_into_std_write(c, b, cfg).unwrap();
        });
        let b3 = enc(&|b| {
            bincode::encode_into_std_write(c3, b, cfg).unwrap();
        });
        assert_eq!((a.len(), b3.len()), (64, 80));
        assert_eq!(&b3[..64], &a[..]);
        let back = enc(&|b| {
            bincode::encode_into_std_write(CommandEntry::from_v3(&c3), b, cfg).unwrap();
        });
        assert_eq!(back, a, "bit for bit, a NaN payload included");
        let f = FeedbackEntry {
            status: 0x201,
            position_m: -0.0,
            fault_mask: 5,
            commands_rejected: 9,
            ..FeedbackEntry::default()
        };
        let f3 = f.to_v3();
        assert_eq!(
            (f3.valve_opening_1, f3.valve_opening_2, f3.rod_position_m),
            (0.0, 0.0, 0.0)
        );
        assert_eq!(FeedbackEntry::from_v3(&f3), f);
        let a = enc(&|b| {
            bincode::encode_into_std_write(f, b, cfg).unwrap();
        });
        let b3 = enc(&|b| {
            bincode::encode_into_std_write(f3, b, cfg).unwrap();
        });
        assert_eq!((a.len(), b3.len()), (96, 128));
        assert_eq!(&b3[..96], &a[..]);
    }
}
