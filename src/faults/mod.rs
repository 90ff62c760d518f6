//! Fault injection: a schedule of plant and sensor faults, and the injector the real-time tick
//! calls to apply it.
//!
//! * [`FaultSchedule`]: what happens when, in ticks. Loaded strictly from TOML
//!   (`hil-config/faults/*.toml`), written back by [`FaultSchedule::to_toml`] for recordings.
//! * [`FaultInjector`]: built from a schedule on the non-real-time side (it allocates once,
//!   there); per tick, [`FaultInjector::plant_faults`] gives the [`PlantFaults`] to set on the
//!   plant before its step and [`FaultInjector::sensors`] turns the plant's true outputs into
//!   the readings the controller sees. Neither allocates, locks, reads a clock or does I/O.
//! * [`FaultInjectors`]: one injector per actuator of the plant (a schedule's events target
//!   an actuator by name, [`FaultSchedule::for_actuator`]), built and swapped as one.
//! * One bit per fault kind and sensor in [`crate::wire::FeedbackEntry::fault_mask`]
//!   (`FAULT_*` constants, [`fault_kind_name`]).
//!
//! Everything is deterministic: the same schedule (seed included) and the same true outputs
//! give the same bits. Noise is a counter-based generator keyed by (seed, event, tick) and uses
//! only IEEE-exact arithmetic (no libm), so it is the same on every conforming machine and
//! does not depend on which earlier ticks were evaluated.
//!
//! Semantics, units and the TOML format are in docs/recording.md "Fault injection".
//!
//! [`PlantFaults`]: crate::model::PlantFaults

mod injector;
mod rng;
mod schedule;

pub use injector::{FaultInjector, SensorReadings};
pub use rng::{gaussian, ln_positive, splitmix64};
pub use schedule::{FaultEvent, FaultSchedule, MAX_EVENTS, MAX_TICK};

/// One fault injector per actuator of a plant, in the plant's order: what the non-real-time
/// side builds from a schedule (allocating there) and hands to the real-time thread, which
/// swaps it in at a tick boundary ([`crate::rt::engine::Engine::swap_faults`]).
#[derive(Debug, Clone)]
pub struct FaultInjectors {
    /// The injectors, one per actuator.
    pub per_actuator: Vec<FaultInjector>,
}

impl FaultInjectors {
    /// The injectors of `schedule` for the actuators `names` (each gets the events that
    /// target it, [`FaultSchedule::for_actuator`]).
    pub fn new(schedule: &FaultSchedule, names: &[String], tick_s: f64) -> Self {
        FaultInjectors {
            per_actuator: names
                .iter()
                .enumerate()
                .map(|(i, n)| FaultInjector::new(&schedule.for_actuator(n, i, names.len()), tick_s))
                .collect(),
        }
    }

    /// For injectors handed back by a swap: the first tick the new schedule applied from
    /// (the first actuator's, [`FaultInjector::replaced_at_tick`]; all are swapped at the
    /// same boundary).
    pub fn replaced_at_tick(&self) -> Option<u64> {
        self.per_actuator
            .first()
            .and_then(FaultInjector::replaced_at_tick)
    }
}

/// A plant fault (applied inside the physics, or in the position feedback linkage).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlantFault {
    /// Extra cross-piston leakage, magnitude in m^3/(s Pa).
    InternalLeakage,
    /// Extra external leakage per chamber, magnitude in m^3/(s Pa).
    ExternalLeakage,
    /// Valve gain loss by contamination (clogging): magnitude `k_clog` in [0, 1),
    /// valve gain = `1 - k_clog`.
    ValveGainLoss,
    /// Null-bias drift: extra null bias, magnitude in mA (a slow drift is a long ramp).
    NullBiasDrift,
    /// Friction growth: friction factor `1 + magnitude` on viscous, Coulomb and breakaway
    /// friction.
    FrictionGrowth,
    /// Backlash in the position feedback linkage: total play, magnitude in m.
    Backlash,
    /// Supply-pressure drop, magnitude in Pa.
    SupplyDrop,
    /// On/off valve 1 stuck open (`Kvout` 1; magnitude unused, 1 by convention; seed 003).
    Valve1StuckOpen = 32,
    /// On/off valve 2 stuck open.
    Valve2StuckOpen = 33,
    /// On/off valve 1 stuck closed (`Kvout` 0; magnitude unused).
    Valve1StuckClosed = 34,
    /// On/off valve 2 stuck closed.
    Valve2StuckClosed = 35,
    /// On/off valve 1 slow poppet: extra opening delay, magnitude in s.
    Valve1SlowPoppet = 36,
    /// On/off valve 2 slow poppet.
    Valve2SlowPoppet = 37,
    /// On/off valve 1 weak coil: partial opening, magnitude the fraction lost in [0, 1].
    Valve1WeakCoil = 38,
    /// On/off valve 2 weak coil.
    Valve2WeakCoil = 39,
    /// Supply sag of an on/off valve actuator: the supply falls by magnitude (Pa) times valve
    /// 1's opening (the supply the paper saw drop when the valve opened).
    SupplySag = 40,
    /// Flapper-nozzle pilot contamination `K_intas` (magnitude in [0, 1], added to
    /// `ehsv.k_intas`): lowers the nozzle pressure gain, raising the spool's friction
    /// threshold; not a gain loss (seed 004 spec 8.2). Other valve kinds ignore it.
    PilotContamination = 41,
    /// Torque-motor hysteresis growth: extra play half-width, magnitude in mA (flapper-nozzle
    /// valve).
    HysteresisGrowth = 42,
    /// Torque-motor noise (electromagnetic interference): extra rms, magnitude in mA
    /// (flapper-nozzle valve; the offset is `null_bias_drift`).
    TorqueMotorNoise = 43,
}

/// A sensor fault (applied to one sensor's reading; the plant is untouched).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorFault {
    /// Constant offset, magnitude in the sensor's unit (m or Pa).
    Bias,
    /// Offset growing linearly in time, magnitude in the sensor's unit per second.
    Drift,
    /// Gain error: reading = truth * (1 + magnitude), magnitude a fraction (> -1).
    GainError,
    /// Additive Gaussian noise, magnitude the standard deviation in the sensor's unit.
    Noise,
    /// The reading freezes: at the reading of the onset tick, or at a given value.
    StuckAt,
    /// The reading drops out to a fixed value (0.0 unless given): a dead channel.
    DropOut,
}

/// The sensor a sensor fault acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorTarget {
    /// The LVDT (piston position, m).
    Lvdt,
    /// The head-end pressure transducer (Pa).
    PressureHead,
    /// The rod-end pressure transducer (Pa).
    PressureRod,
}

/// A fault kind: a plant fault, or a sensor fault on one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// A plant fault.
    Plant(PlantFault),
    /// A sensor fault on a sensor.
    Sensor(SensorTarget, SensorFault),
}

impl PlantFault {
    /// Every plant fault, in bit order.
    pub const ALL: [PlantFault; 19] = [
        PlantFault::InternalLeakage,
        PlantFault::ExternalLeakage,
        PlantFault::ValveGainLoss,
        PlantFault::NullBiasDrift,
        PlantFault::FrictionGrowth,
        PlantFault::Backlash,
        PlantFault::SupplyDrop,
        PlantFault::Valve1StuckOpen,
        PlantFault::Valve2StuckOpen,
        PlantFault::Valve1StuckClosed,
        PlantFault::Valve2StuckClosed,
        PlantFault::Valve1SlowPoppet,
        PlantFault::Valve2SlowPoppet,
        PlantFault::Valve1WeakCoil,
        PlantFault::Valve2WeakCoil,
        PlantFault::SupplySag,
        PlantFault::PilotContamination,
        PlantFault::HysteresisGrowth,
        PlantFault::TorqueMotorNoise,
    ];

    /// The name used in TOML (`kind = "..."`) and in messages.
    pub fn as_str(self) -> &'static str {
        match self {
            PlantFault::InternalLeakage => "internal_leakage",
            PlantFault::ExternalLeakage => "external_leakage",
            PlantFault::ValveGainLoss => "valve_gain_loss",
            PlantFault::NullBiasDrift => "null_bias_drift",
            PlantFault::FrictionGrowth => "friction_growth",
            PlantFault::Backlash => "backlash",
            PlantFault::SupplyDrop => "supply_drop",
            PlantFault::Valve1StuckOpen => "valve_1_stuck_open",
            PlantFault::Valve2StuckOpen => "valve_2_stuck_open",
            PlantFault::Valve1StuckClosed => "valve_1_stuck_closed",
            PlantFault::Valve2StuckClosed => "valve_2_stuck_closed",
            PlantFault::Valve1SlowPoppet => "valve_1_slow_poppet",
            PlantFault::Valve2SlowPoppet => "valve_2_slow_poppet",
            PlantFault::Valve1WeakCoil => "valve_1_weak_coil",
            PlantFault::Valve2WeakCoil => "valve_2_weak_coil",
            PlantFault::SupplySag => "supply_sag",
            PlantFault::PilotContamination => "pilot_contamination",
            PlantFault::HysteresisGrowth => "hysteresis_growth",
            PlantFault::TorqueMotorNoise => "torque_motor_noise",
        }
    }

    /// The bit of this fault in `fault_mask` (its discriminant): 0 to 6, then (the sensors
    /// holding 8 to 29) the on/off valves' 32 to 40 and the flapper-nozzle valve's 41 to 43.
    fn index(self) -> u32 {
        self as u32
    }
}

impl SensorFault {
    /// Every sensor fault, in bit order.
    pub const ALL: [SensorFault; 6] = [
        SensorFault::Bias,
        SensorFault::Drift,
        SensorFault::GainError,
        SensorFault::Noise,
        SensorFault::StuckAt,
        SensorFault::DropOut,
    ];

    /// The name used in TOML (`kind = "..."`) and in messages.
    pub fn as_str(self) -> &'static str {
        match self {
            SensorFault::Bias => "bias",
            SensorFault::Drift => "drift",
            SensorFault::GainError => "gain_error",
            SensorFault::Noise => "noise",
            SensorFault::StuckAt => "stuck_at",
            SensorFault::DropOut => "drop_out",
        }
    }

    fn index(self) -> u32 {
        self as u32
    }
}

impl SensorTarget {
    /// Every sensor, in bit order.
    pub const ALL: [SensorTarget; 3] = [
        SensorTarget::Lvdt,
        SensorTarget::PressureHead,
        SensorTarget::PressureRod,
    ];

    /// The name used in TOML (`target = "..."`) and in messages.
    pub fn as_str(self) -> &'static str {
        match self {
            SensorTarget::Lvdt => "lvdt",
            SensorTarget::PressureHead => "pressure_head",
            SensorTarget::PressureRod => "pressure_rod",
        }
    }

    /// Index of the sensor: 0 LVDT, 1 head, 2 rod (the order of [`SensorReadings`]).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// First bit of the LVDT's sensor faults; the head transducer's start 8 bits higher, the rod
/// transducer's 16 bits higher. Plant faults take bits 0 to 6, the on/off valve faults 32 to
/// 40, the flapper-nozzle valve's 41 to 43.
pub const SENSOR_BIT_BASE: u32 = 8;
/// Bits between the first fault bits of two consecutive sensors.
pub const SENSOR_BIT_STRIDE: u32 = 8;

impl FaultKind {
    /// The bit index of this kind in `fault_mask` (0 to 29).
    pub fn bit_index(self) -> u32 {
        match self {
            FaultKind::Plant(p) => p.index(),
            FaultKind::Sensor(t, s) => {
                SENSOR_BIT_BASE + SENSOR_BIT_STRIDE * t.index() as u32 + s.index()
            }
        }
    }

    /// The single-bit mask of this kind in `fault_mask`.
    pub fn bit(self) -> u64 {
        1u64 << self.bit_index()
    }

    /// The kind of bit `bit` (`None` for a bit no kind uses).
    pub fn from_bit_index(bit: u32) -> Option<FaultKind> {
        if let Some(p) = PlantFault::ALL.into_iter().find(|p| p.index() == bit) {
            return Some(FaultKind::Plant(p));
        }
        let rel = bit.checked_sub(SENSOR_BIT_BASE)?;
        let (t, s) = (
            (rel / SENSOR_BIT_STRIDE) as usize,
            (rel % SENSOR_BIT_STRIDE) as usize,
        );
        if t < SensorTarget::ALL.len() && s < SensorFault::ALL.len() {
            Some(FaultKind::Sensor(SensorTarget::ALL[t], SensorFault::ALL[s]))
        } else {
            None
        }
    }

    /// Every kind, in bit order (7 plant faults, 6 per sensor, then the 9 on/off valve faults
    /// and the flapper-nozzle valve's 3).
    pub fn all() -> impl Iterator<Item = FaultKind> {
        (0..64).filter_map(FaultKind::from_bit_index)
    }

    /// The display name: `internal_leakage`, or `lvdt.bias`, `pressure_rod.noise`, ...
    pub fn name(self) -> &'static str {
        fault_kind_name(self.bit_index())
    }
}

/// Display names of every bit, indexed by bit (empty: unused).
const BIT_NAMES: [&str; 44] = [
    "internal_leakage",
    "external_leakage",
    "valve_gain_loss",
    "null_bias_drift",
    "friction_growth",
    "backlash",
    "supply_drop",
    "",
    "lvdt.bias",
    "lvdt.drift",
    "lvdt.gain_error",
    "lvdt.noise",
    "lvdt.stuck_at",
    "lvdt.drop_out",
    "",
    "",
    "pressure_head.bias",
    "pressure_head.drift",
    "pressure_head.gain_error",
    "pressure_head.noise",
    "pressure_head.stuck_at",
    "pressure_head.drop_out",
    "",
    "",
    "pressure_rod.bias",
    "pressure_rod.drift",
    "pressure_rod.gain_error",
    "pressure_rod.noise",
    "pressure_rod.stuck_at",
    "pressure_rod.drop_out",
    "",
    "",
    "valve_1_stuck_open",
    "valve_2_stuck_open",
    "valve_1_stuck_closed",
    "valve_2_stuck_closed",
    "valve_1_slow_poppet",
    "valve_2_slow_poppet",
    "valve_1_weak_coil",
    "valve_2_weak_coil",
    "supply_sag",
    "pilot_contamination",
    "hysteresis_growth",
    "torque_motor_noise",
];

/// The name of bit `bit` (0 to 63) of `fault_mask`, `"unknown"` for a bit no kind uses.
pub fn fault_kind_name(bit: u32) -> &'static str {
    match BIT_NAMES.get(bit as usize) {
        Some(n) if !n.is_empty() => n,
        _ => "unknown",
    }
}

/// The names of the bits set in `mask`, lowest bit first (for reports; not for the RT path).
pub fn fault_mask_names(mask: u64) -> impl Iterator<Item = &'static str> {
    (0..64u32)
        .filter(move |b| mask & (1u64 << b) != 0)
        .map(fault_kind_name)
}

/// Plant fault: internal (cross-piston) leakage.
pub const FAULT_INTERNAL_LEAKAGE: u64 = 1 << 0;
/// Plant fault: external leakage.
pub const FAULT_EXTERNAL_LEAKAGE: u64 = 1 << 1;
/// Plant fault: valve gain loss (clogging).
pub const FAULT_VALVE_GAIN_LOSS: u64 = 1 << 2;
/// Plant fault: null-bias drift.
pub const FAULT_NULL_BIAS_DRIFT: u64 = 1 << 3;
/// Plant fault: friction growth.
pub const FAULT_FRICTION_GROWTH: u64 = 1 << 4;
/// Plant fault: backlash in the position feedback.
pub const FAULT_BACKLASH: u64 = 1 << 5;
/// Plant fault: supply-pressure drop.
pub const FAULT_SUPPLY_DROP: u64 = 1 << 6;
/// Plant fault: on/off valve 1 stuck open (seed 003; the on/off faults take bits 32 to 40).
pub const FAULT_VALVE_1_STUCK_OPEN: u64 = 1 << 32;
/// Plant fault: on/off valve 2 stuck open.
pub const FAULT_VALVE_2_STUCK_OPEN: u64 = 1 << 33;
/// Plant fault: on/off valve 1 stuck closed.
pub const FAULT_VALVE_1_STUCK_CLOSED: u64 = 1 << 34;
/// Plant fault: on/off valve 2 stuck closed.
pub const FAULT_VALVE_2_STUCK_CLOSED: u64 = 1 << 35;
/// Plant fault: on/off valve 1 slow poppet.
pub const FAULT_VALVE_1_SLOW_POPPET: u64 = 1 << 36;
/// Plant fault: on/off valve 2 slow poppet.
pub const FAULT_VALVE_2_SLOW_POPPET: u64 = 1 << 37;
/// Plant fault: on/off valve 1 weak coil.
pub const FAULT_VALVE_1_WEAK_COIL: u64 = 1 << 38;
/// Plant fault: on/off valve 2 weak coil.
pub const FAULT_VALVE_2_WEAK_COIL: u64 = 1 << 39;
/// Plant fault: supply sag (on/off valve actuator).
pub const FAULT_SUPPLY_SAG: u64 = 1 << 40;

/// LVDT bias.
pub const FAULT_LVDT_BIAS: u64 = 1 << 8;
/// LVDT drift.
pub const FAULT_LVDT_DRIFT: u64 = 1 << 9;
/// LVDT gain error.
pub const FAULT_LVDT_GAIN_ERROR: u64 = 1 << 10;
/// LVDT noise.
pub const FAULT_LVDT_NOISE: u64 = 1 << 11;
/// LVDT stuck-at.
pub const FAULT_LVDT_STUCK_AT: u64 = 1 << 12;
/// LVDT drop-out.
pub const FAULT_LVDT_DROP_OUT: u64 = 1 << 13;

/// Head pressure transducer bias.
pub const FAULT_PRESSURE_HEAD_BIAS: u64 = 1 << 16;
/// Head pressure transducer drift.
pub const FAULT_PRESSURE_HEAD_DRIFT: u64 = 1 << 17;
/// Head pressure transducer gain error.
pub const FAULT_PRESSURE_HEAD_GAIN_ERROR: u64 = 1 << 18;
/// Head pressure transducer noise.
pub const FAULT_PRESSURE_HEAD_NOISE: u64 = 1 << 19;
/// Head pressure transducer stuck-at.
pub const FAULT_PRESSURE_HEAD_STUCK_AT: u64 = 1 << 20;
/// Head pressure transducer drop-out.
pub const FAULT_PRESSURE_HEAD_DROP_OUT: u64 = 1 << 21;

/// Rod pressure transducer bias.
pub const FAULT_PRESSURE_ROD_BIAS: u64 = 1 << 24;
/// Rod pressure transducer drift.
pub const FAULT_PRESSURE_ROD_DRIFT: u64 = 1 << 25;
/// Rod pressure transducer gain error.
pub const FAULT_PRESSURE_ROD_GAIN_ERROR: u64 = 1 << 26;
/// Rod pressure transducer noise.
pub const FAULT_PRESSURE_ROD_NOISE: u64 = 1 << 27;
/// Rod pressure transducer stuck-at.
pub const FAULT_PRESSURE_ROD_STUCK_AT: u64 = 1 << 28;
/// Rod pressure transducer drop-out.
pub const FAULT_PRESSURE_ROD_DROP_OUT: u64 = 1 << 29;

/// Plant fault: flapper-nozzle pilot contamination (`K_intas`).
pub const FAULT_PILOT_CONTAMINATION: u64 = 1 << 41;
/// Plant fault: torque-motor hysteresis growth.
pub const FAULT_HYSTERESIS_GROWTH: u64 = 1 << 42;
/// Plant fault: torque-motor noise.
pub const FAULT_TORQUE_MOTOR_NOISE: u64 = 1 << 43;

/// Every plant-fault bit.
pub const FAULT_PLANT_MASK: u64 = 0x7f | 0x1ff << 32 | 0x7 << 41;
/// Every sensor-fault bit.
pub const FAULT_SENSOR_MASK: u64 = 0x3f << 8 | 0x3f << 16 | 0x3f << 24;
/// Every bit this version defines (others are never set).
pub const FAULT_KNOWN_MASK: u64 = FAULT_PLANT_MASK | FAULT_SENSOR_MASK;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_names_and_kinds_agree() {
        let kinds: Vec<FaultKind> = FaultKind::all().collect();
        assert_eq!(kinds.len(), 7 + 3 * 6 + 9 + 3);
        let mut mask = 0u64;
        for k in &kinds {
            assert_eq!(mask & k.bit(), 0, "{k:?} shares a bit");
            mask |= k.bit();
            assert_eq!(FaultKind::from_bit_index(k.bit_index()), Some(*k));
            let expected = match k {
                FaultKind::Plant(p) => p.as_str().to_string(),
                FaultKind::Sensor(t, s) => format!("{}.{}", t.as_str(), s.as_str()),
            };
            assert_eq!(k.name(), expected);
        }
        assert_eq!(mask, FAULT_KNOWN_MASK);
        for b in 0..64 {
            if FAULT_KNOWN_MASK & (1 << b) == 0 {
                assert_eq!(fault_kind_name(b), "unknown");
                assert_eq!(FaultKind::from_bit_index(b), None);
            }
        }
        assert_eq!(fault_kind_name(64), "unknown");
        let consts = [
            (FAULT_INTERNAL_LEAKAGE, "internal_leakage"),
            (FAULT_SUPPLY_DROP, "supply_drop"),
            (FAULT_BACKLASH, "backlash"),
            (FAULT_LVDT_BIAS, "lvdt.bias"),
            (FAULT_LVDT_DROP_OUT, "lvdt.drop_out"),
            (FAULT_PRESSURE_HEAD_NOISE, "pressure_head.noise"),
            (FAULT_PRESSURE_ROD_STUCK_AT, "pressure_rod.stuck_at"),
            (FAULT_PRESSURE_ROD_DROP_OUT, "pressure_rod.drop_out"),
            (FAULT_VALVE_1_STUCK_OPEN, "valve_1_stuck_open"),
            (FAULT_SUPPLY_SAG, "supply_sag"),
        ];
        for (c, n) in consts {
            assert_eq!(fault_kind_name(c.trailing_zeros()), n);
        }
        let names: Vec<_> = fault_mask_names(FAULT_LVDT_BIAS | FAULT_SUPPLY_DROP).collect();
        assert_eq!(names, ["supply_drop", "lvdt.bias"]);
    }
}
