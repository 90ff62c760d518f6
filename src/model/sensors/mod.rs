//! The sensors: the LVDT on the piston (through the feedback linkage) and the head and rod
//! pressure transducers, and the sensor faults they can suffer.
//!
//! Interface: the plant's true outputs in, the readings the controller sees out. The
//! operations here are pure arithmetic on one tick's values; which faults are active and with
//! what magnitude is the fault schedule's business ([`crate::faults::FaultInjector`] sums the
//! active events per channel and calls in here). Per channel, in this order:
//! 1. the linkage (LVDT only): [`Backlash`], the play of the feedback linkage;
//! 2. the analog front end: [`analog_reading`], `x (1 + gain error) + offsets` (bias, drift
//!    from [`drift_offset`], noise);
//! 3. a frozen reading (stuck-at) or a dead channel (drop-out) replaces the value.

/// Channel index of the LVDT (piston position, m).
pub const LVDT: usize = 0;
/// Channel index of the head-end pressure transducer (Pa).
pub const PRESSURE_HEAD: usize = 1;
/// Channel index of the rod-end pressure transducer (Pa).
pub const PRESSURE_ROD: usize = 2;
/// Number of sensor channels.
pub const CHANNELS: usize = 3;

/// What the sensors report at the end of a tick (the controller's view of the plant).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorReadings {
    /// LVDT position, m.
    pub position_m: f64,
    /// Head-end pressure transducer, Pa absolute.
    pub p_head_pa: f64,
    /// Rod-end pressure transducer, Pa absolute.
    pub p_rod_pa: f64,
}

impl SensorReadings {
    /// The true values of `truth`, no fault applied.
    pub fn truth(truth: &super::PlantOutputs) -> Self {
        SensorReadings {
            position_m: truth.position_m,
            p_head_pa: truth.p_head_pa,
            p_rod_pa: truth.p_rod_pa,
        }
    }

    /// The readings of the channels `[LVDT, PRESSURE_HEAD, PRESSURE_ROD]`.
    #[inline(always)]
    pub fn from_channels(c: [f64; CHANNELS]) -> Self {
        SensorReadings {
            position_m: c[LVDT],
            p_head_pa: c[PRESSURE_HEAD],
            p_rod_pa: c[PRESSURE_ROD],
        }
    }
}

/// The analog front end of one channel: `x (1 + gain_error) + offset`.
#[inline(always)]
pub fn analog_reading(x: f64, gain_error: f64, offset: f64) -> f64 {
    x * (1.0 + gain_error) + offset
}

/// Closed-form drift offset `ticks_since_start` ticks after a drift of `rate_per_s` (the
/// sensor's unit per second) began, its rate ramped up over `ramp_ticks`: the integral of the
/// ramped rate.
#[inline]
pub fn drift_offset(rate_per_s: f64, ticks_since_start: u64, ramp_ticks: u64, tick_s: f64) -> f64 {
    let n = ticks_since_start as f64;
    let ramp = ramp_ticks as f64;
    let ticks = if ramp_ticks == 0 {
        n
    } else if n <= ramp {
        n * n / (2.0 * ramp)
    } else {
        n - 0.5 * ramp
    };
    rate_per_s * tick_s * ticks
}

/// The backlash operator of the LVDT's feedback linkage (play of total width `w`): the output
/// stays put while the input moves within `w/2` of it, and is dragged along at `w/2` behind
/// it otherwise. It starts centred on the input at the first tick with play and is released
/// (output = input) at a tick without.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Backlash {
    out: Option<f64>,
}

impl Backlash {
    /// Whether the linkage has no play engaged (the output follows the input).
    pub fn is_released(&self) -> bool {
        self.out.is_none()
    }

    /// The linkage's output for the input `x_m` with play `width_m` (`None`: no play).
    #[inline]
    pub fn apply(&mut self, width_m: Option<f64>, x_m: f64) -> f64 {
        let Some(width) = width_m else {
            self.out = None;
            return x_m;
        };
        let half = 0.5 * width;
        let y = self.out.unwrap_or(x_m);
        let y = if x_m - y > half {
            x_m - half
        } else if y - x_m > half {
            x_m + half
        } else {
            y
        };
        self.out = Some(y);
        y
    }
}
