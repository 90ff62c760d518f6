//! The per-tick fault injector: allocation-free, lock-free, clock-free.

use super::rng::{gaussian, splitmix64};
use super::schedule::{FaultEvent, FaultSchedule};
use super::{FaultKind, PlantFault, SensorFault, SensorTarget};
use crate::model::{PlantFaults, PlantOutputs};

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
    pub fn truth(truth: &PlantOutputs) -> Self {
        SensorReadings {
            position_m: truth.position_m,
            p_head_pa: truth.p_head_pa,
            p_rod_pa: truth.p_rod_pa,
        }
    }
}

/// One event and its run-time state.
#[derive(Debug, Clone, Copy)]
struct Slot {
    ev: FaultEvent,
    /// Noise key: a function of the seed and the event's index only.
    noise_key: u64,
    /// Stuck-at hold: the value latched at onset, if latched.
    latched: Option<f64>,
}

/// Applies a [`FaultSchedule`] tick by tick.
///
/// Built on the non-real-time side ([`FaultInjector::new`] allocates once); every per-tick
/// method ([`plant_faults`], [`sensors`], [`active_mask`], [`swap_in`]) allocates nothing,
/// takes no lock and reads no clock. Its cost is linear in the number of events (at most
/// [`MAX_EVENTS`](super::MAX_EVENTS)).
///
/// Call [`plant_faults`] then [`sensors`] once per tick, with non-decreasing ticks. Everything
/// but backlash and stuck-at holds is a pure function of the tick (ramps, drift and noise are
/// computed in closed form, not accumulated), so skipping ticks changes nothing for them;
/// backlash and stuck-at holds depend on the readings of the ticks evaluated.
///
/// [`plant_faults`]: FaultInjector::plant_faults
/// [`sensors`]: FaultInjector::sensors
/// [`active_mask`]: FaultInjector::active_mask
/// [`swap_in`]: FaultInjector::swap_in
#[derive(Debug, Clone)]
pub struct FaultInjector {
    slots: Vec<Slot>,
    tick_s: f64,
    seed: u64,
    /// Backlash: the linkage output (the position the LVDT sees), when backlash is active.
    backlash_out: Option<f64>,
    mask: u64,
    /// The last tick evaluated (by `plant_faults` or `sensors`).
    last_tick: Option<u64>,
    /// Set when [`FaultInjector::swap_in`] replaced this injector: the first tick of its
    /// successor.
    replaced_at_tick: Option<u64>,
}

impl FaultInjector {
    /// An injector for `schedule` with ticks of `tick_s` seconds (the drift rate's time base).
    pub fn new(schedule: &FaultSchedule, tick_s: f64) -> Self {
        let seed = schedule.seed();
        let slots = schedule
            .events()
            .iter()
            .enumerate()
            .map(|(i, ev)| Slot {
                ev: *ev,
                noise_key: splitmix64(seed ^ splitmix64(0x6E6F_6973_6500_0000 ^ i as u64)),
                latched: None,
            })
            .collect();
        FaultInjector {
            slots,
            tick_s,
            seed,
            backlash_out: None,
            mask: 0,
            last_tick: None,
            replaced_at_tick: None,
        }
    }

    /// An injector with no faults.
    pub fn healthy(tick_s: f64) -> Self {
        Self::new(&FaultSchedule::empty(), tick_s)
    }

    /// The tick length this injector was built for, s.
    pub fn tick_s(&self) -> f64 {
        self.tick_s
    }

    /// The noise seed of the schedule it was built from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The events it applies, in schedule order.
    pub fn events(&self) -> impl Iterator<Item = &FaultEvent> {
        self.slots.iter().map(|s| &s.ev)
    }

    /// The schedule it applies (allocates: not for the real-time thread).
    pub fn schedule(&self) -> FaultSchedule {
        FaultSchedule::new(self.seed, self.slots.iter().map(|s| s.ev).collect()).unwrap_or_default()
    }

    /// The bits of every event active at `tick` (pure; does not update [`active_mask`]).
    ///
    /// [`active_mask`]: FaultInjector::active_mask
    pub fn mask_at(&self, tick: u64) -> u64 {
        let mut m = 0;
        for s in &self.slots {
            if s.ev.is_active(tick) {
                m |= s.ev.kind.bit();
            }
        }
        m
    }

    /// The plant faults in force during tick `tick`: call once per tick, before stepping the
    /// plant, and pass the result to `Plant::set_faults`.
    ///
    /// Overlapping events of one kind add up: leakages, null biases, supply drops and
    /// friction growths sum; the clogging coefficients sum and the gain factor
    /// `1 - sum k_clog` is held at 0 or above.
    pub fn plant_faults(&mut self, tick: u64) -> PlantFaults {
        let mut f = PlantFaults::default();
        let (mut clog, mut friction) = (0.0, 0.0);
        for s in &self.slots {
            let FaultKind::Plant(k) = s.ev.kind else {
                continue;
            };
            let Some(m) = s.ev.magnitude_at(tick) else {
                continue;
            };
            match k {
                PlantFault::InternalLeakage => f.extra_leak_internal_m3_s_pa += m,
                PlantFault::ExternalLeakage => f.extra_leak_external_m3_s_pa += m,
                PlantFault::ValveGainLoss => clog += m,
                PlantFault::NullBiasDrift => f.extra_null_bias_ma += m,
                PlantFault::FrictionGrowth => friction += m,
                PlantFault::SupplyDrop => f.supply_drop_pa += m,
                PlantFault::Backlash => {} // in the position feedback: see `sensors`
            }
        }
        f.valve_gain_factor = (1.0 - clog).max(0.0);
        f.friction_factor = 1.0 + friction;
        self.mask = self.mask_at(tick);
        self.last_tick = Some(tick);
        f
    }

    /// The sensor readings for the plant's true outputs `truth` at the end of tick `tick`.
    ///
    /// Per sensor, in this order: backlash (LVDT only: the linkage's play), then
    /// `reading = x * (1 + sum gain_error) + sum bias + sum drift + sum noise`, then stuck-at
    /// (the reading is replaced by the held value; of two overlapping, the later event in the
    /// schedule wins), then drop-out (replaces everything). `truth` is never changed.
    pub fn sensors(&mut self, tick: u64, truth: &PlantOutputs) -> SensorReadings {
        let x = self.backlash(tick, truth.position_m);
        let base = [x, truth.p_head_pa, truth.p_rod_pa];
        let mut gain = [0.0f64; 3];
        let mut offset = [0.0f64; 3];
        for s in &self.slots {
            let FaultKind::Sensor(target, k) = s.ev.kind else {
                continue;
            };
            let Some(r) = s.ev.ramp_factor(tick) else {
                continue;
            };
            let c = target.index();
            let m = r * s.ev.magnitude;
            match k {
                SensorFault::Bias => offset[c] += m,
                SensorFault::GainError => gain[c] += m,
                SensorFault::Drift => offset[c] += drift_offset(&s.ev, tick, self.tick_s),
                SensorFault::Noise => offset[c] += m * gaussian(s.noise_key, tick),
                SensorFault::StuckAt | SensorFault::DropOut => {}
            }
        }
        let mut out = [0.0f64; 3];
        for c in 0..3 {
            out[c] = base[c] * (1.0 + gain[c]) + offset[c];
        }
        let analog = out;
        for s in &mut self.slots {
            let FaultKind::Sensor(target, k) = s.ev.kind else {
                continue;
            };
            if k != SensorFault::StuckAt {
                continue;
            }
            if !s.ev.is_active(tick) {
                s.latched = None;
                continue;
            }
            let c = target.index();
            out[c] = if s.ev.hold_at_onset {
                *s.latched.get_or_insert(analog[c])
            } else {
                s.ev.magnitude
            };
        }
        for s in &self.slots {
            if let FaultKind::Sensor(target, SensorFault::DropOut) = s.ev.kind {
                if s.ev.is_active(tick) {
                    out[target.index()] = s.ev.magnitude;
                }
            }
        }
        self.mask = self.mask_at(tick);
        self.last_tick = Some(tick);
        SensorReadings {
            position_m: out[SensorTarget::Lvdt.index()],
            p_head_pa: out[SensorTarget::PressureHead.index()],
            p_rod_pa: out[SensorTarget::PressureRod.index()],
        }
    }

    /// The backlash operator (play of total width `w`): the output stays put while the input
    /// moves within `w/2` of it, and is dragged along at `w/2` behind it otherwise. It starts
    /// centred on the true position at the first active tick and is released (output = truth)
    /// when no backlash is active.
    fn backlash(&mut self, tick: u64, x: f64) -> f64 {
        let mut width = 0.0;
        let mut any = false;
        for s in &self.slots {
            if s.ev.kind == FaultKind::Plant(PlantFault::Backlash) {
                if let Some(m) = s.ev.magnitude_at(tick) {
                    width += m;
                    any = true;
                }
            }
        }
        if !any {
            self.backlash_out = None;
            return x;
        }
        let half = 0.5 * width;
        let y = self.backlash_out.unwrap_or(x);
        let y = if x - y > half {
            x - half
        } else if y - x > half {
            x + half
        } else {
            y
        };
        self.backlash_out = Some(y);
        y
    }

    /// The bit mask of the faults active at the tick last evaluated by
    /// [`plant_faults`](FaultInjector::plant_faults) or [`sensors`](FaultInjector::sensors)
    /// (0 before the first call). Goes into `Feedback::fault_mask`.
    pub fn active_mask(&self) -> u64 {
        self.mask
    }

    /// Hands over to `next` at a tick boundary, on the real-time thread, without allocating
    /// or freeing: afterwards `self` is the new injector and `next` holds the old one, to be
    /// sent back and dropped on the non-real-time side.
    ///
    /// Events of `next` whose start lies before the current tick are simply active at once
    /// (their ramps, drifts and noise continue as if they had always been scheduled, since
    /// those are functions of the tick). State carried over from the old injector: the
    /// backlash linkage position (if backlash is active in both, the reading does not jump),
    /// and the held value of every stuck-at event of `next` identical to a latched event of
    /// the old one. Anything else starts fresh at the next evaluated tick. The returned
    /// injector knows the tick it was replaced at ([`replaced_at_tick`]).
    ///
    /// [`replaced_at_tick`]: FaultInjector::replaced_at_tick
    pub fn swap_in(&mut self, next: &mut FaultInjector) {
        if next.backlash_out.is_none() {
            next.backlash_out = self.backlash_out;
        }
        for n in next.slots.iter_mut() {
            if n.latched.is_some() || !n.ev.hold_at_onset {
                continue;
            }
            if let Some(old) = self
                .slots
                .iter()
                .find(|o| o.ev == n.ev && o.latched.is_some())
            {
                n.latched = old.latched;
            }
        }
        next.mask = self.mask;
        next.last_tick = self.last_tick;
        next.replaced_at_tick = None;
        self.replaced_at_tick = Some(self.last_tick.map_or(0, |t| t + 1));
        std::mem::swap(self, next);
    }

    /// For an injector handed back by [`swap_in`](FaultInjector::swap_in): the first tick its
    /// successor evaluated, i.e. the tick the new schedule applied from (the tick after the
    /// last one this injector evaluated; 0 if it evaluated none). `None` for an injector that
    /// was never replaced.
    pub fn replaced_at_tick(&self) -> Option<u64> {
        self.replaced_at_tick
    }
}

/// Closed-form drift offset at `tick`: the integral of the (ramped) rate since the start.
#[inline]
fn drift_offset(ev: &FaultEvent, tick: u64, tick_s: f64) -> f64 {
    let n = (tick - ev.start_tick) as f64;
    let ramp = ev.ramp_ticks as f64;
    let ticks = if ev.ramp_ticks == 0 {
        n
    } else if n <= ramp {
        n * n / (2.0 * ramp)
    } else {
        n - 0.5 * ramp
    };
    ev.magnitude * tick_s * ticks
}
