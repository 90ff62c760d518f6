//! The per-tick fault injector: allocation-free, lock-free, clock-free.

use super::rng::{gaussian, splitmix64};
use super::schedule::{FaultEvent, FaultSchedule};
use super::{FaultKind, PlantFault, SensorFault};
pub use crate::model::sensors::SensorReadings;
use crate::model::sensors::{analog_reading, drift_offset, Backlash, CHANNELS};
use crate::model::{PlantFaults, PlantOutputs};

/// One event and its run-time state.
#[derive(Debug, Clone, Copy)]
struct Slot {
    ev: FaultEvent,
    /// Noise key: a function of the seed and the event's index only.
    noise_key: u64,
    /// Stuck-at hold: the value latched at onset, if latched.
    latched: Option<f64>,
}

/// Slot indices of each role, in schedule order.
#[derive(Debug, Clone, Default)]
struct Groups {
    /// Plant faults applied in the physics (all but backlash).
    plant: Vec<u16>,
    /// Backlash (a plant fault applied to the position reading).
    backlash: Vec<u16>,
    /// Sensor bias, gain error, drift and noise.
    analog: Vec<u16>,
    /// Stuck-at (of two overlapping on one sensor, the later in the schedule wins).
    stuck: Vec<u16>,
    /// Drop-out.
    drop: Vec<u16>,
}

/// The last [`FaultInjector::plant_faults`] result and the ticks `[from, until)` over which
/// it is the same (no plant event starts, ends or ramps in between).
#[derive(Debug, Clone, Copy)]
struct PlantCache {
    from: u64,
    until: u64,
    faults: PlantFaults,
    bits: u64,
}

/// The first tick after `tick` at which `ev`'s contribution to the plant faults may change:
/// its start, every tick of its ramp, its end (`u64::MAX`: never again).
#[inline]
fn next_change(ev: &FaultEvent, tick: u64) -> u64 {
    if tick < ev.start_tick {
        return ev.start_tick;
    }
    if tick < ev.start_tick.saturating_add(ev.ramp_ticks) {
        return tick + 1;
    }
    match ev.end_tick {
        Some(e) if tick < e => e,
        _ => u64::MAX,
    }
}

/// The sort key of a stuck-at hold (see [`hold_key`]).
type HoldKey = (u32, u64, u64, u64);

/// Total order of stuck-at holds: equal keys exactly when the events are identical (a hold's
/// ramp is always 0 and its magnitude unused but compared, -0.0 as 0.0).
fn hold_key(ev: &FaultEvent) -> HoldKey {
    let m = if ev.magnitude == 0.0 {
        0
    } else {
        ev.magnitude.to_bits()
    };
    (
        ev.kind.bit_index(),
        ev.start_tick,
        ev.end_tick.unwrap_or(u64::MAX),
        m,
    )
}

/// Applies a [`FaultSchedule`] tick by tick.
///
/// Built on the non-real-time side ([`FaultInjector::new`] allocates and sorts, once); every
/// per-tick method ([`plant_faults`], [`sensors`], [`active_mask`], [`swap_in`]) allocates
/// nothing, takes no lock and reads no clock. A tick visits each event once (backlash twice)
/// and a swap is one merge of the two injectors' sorted stuck-at holds, so both are linear in
/// the number of events, at most [`MAX_EVENTS`](super::MAX_EVENTS) (`benches/faults.rs`
/// measures both at that size).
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
    /// Slot indices by role, each in schedule order, fixed at construction so that each
    /// per-tick pass visits only the events it applies (every event is visited once a tick,
    /// backlash twice).
    groups: Groups,
    /// The stuck-at holds (`hold_at_onset`), sorted by [`hold_key`]: `swap_in` carries their
    /// held values over by one merge of two sorted lists, linear in the events.
    holds_sorted: Vec<(HoldKey, u16)>,
    /// Bits of the plant faults active at `plant_mask.0` (from `plant_faults`).
    plant_mask: (Option<u64>, u64),
    /// `plant_faults`'s last evaluation, reused while no plant event changes.
    plant_cache: Option<PlantCache>,
    /// Bits of the sensor faults active at `sensor_mask.0` (from `sensors`).
    sensor_mask: (Option<u64>, u64),
    tick_s: f64,
    seed: u64,
    /// Backlash: the linkage of the LVDT (its output is the position the LVDT sees).
    backlash: Backlash,
    /// The old injector's mask, reported by a freshly swapped-in injector until it evaluates
    /// its first tick.
    carried_mask: Option<u64>,
    /// Hold entries examined by the last `swap_in` that installed this injector.
    swap_work: u32,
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
        let slots: Vec<Slot> = schedule
            .events()
            .iter()
            .enumerate()
            .map(|(i, ev)| Slot {
                ev: *ev,
                noise_key: splitmix64(seed ^ splitmix64(0x6E6F_6973_6500_0000 ^ i as u64)),
                latched: None,
            })
            .collect();
        // MAX_EVENTS (1024) fits in u16 with room to spare
        let mut groups = Groups::default();
        let mut holds_sorted = Vec::new();
        for (i, s) in slots.iter().enumerate() {
            let i = i as u16;
            match s.ev.kind {
                FaultKind::Plant(PlantFault::Backlash) => groups.backlash.push(i),
                FaultKind::Plant(_) => groups.plant.push(i),
                FaultKind::Sensor(_, SensorFault::StuckAt) => {
                    groups.stuck.push(i);
                    if s.ev.hold_at_onset {
                        holds_sorted.push((hold_key(&s.ev), i));
                    }
                }
                FaultKind::Sensor(_, SensorFault::DropOut) => groups.drop.push(i),
                FaultKind::Sensor(..) => groups.analog.push(i),
            }
        }
        holds_sorted.sort_unstable();
        FaultInjector {
            slots,
            groups,
            holds_sorted,
            plant_mask: (None, 0),
            plant_cache: None,
            sensor_mask: (None, 0),
            tick_s,
            seed,
            backlash: Backlash::default(),
            carried_mask: None,
            swap_work: 0,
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

    /// Bits of the plant faults active at `tick`: cached by `plant_faults` for its tick.
    fn plant_mask_at(&self, tick: u64) -> u64 {
        if self.plant_mask.0 == Some(tick) {
            return self.plant_mask.1;
        }
        self.group_mask(&self.groups.plant, tick) | self.group_mask(&self.groups.backlash, tick)
    }

    /// Bits of the sensor faults active at `tick`: cached by `sensors` for its tick.
    fn sensor_mask_at(&self, tick: u64) -> u64 {
        if self.sensor_mask.0 == Some(tick) {
            return self.sensor_mask.1;
        }
        self.group_mask(&self.groups.analog, tick)
            | self.group_mask(&self.groups.stuck, tick)
            | self.group_mask(&self.groups.drop, tick)
    }

    fn group_mask(&self, group: &[u16], tick: u64) -> u64 {
        let mut m = 0;
        for &i in group {
            let ev = &self.slots[i as usize].ev;
            if ev.is_active(tick) {
                m |= ev.kind.bit();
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
    ///
    /// The result is a function of the tick only, and it changes only at an event's start,
    /// during its ramp and at its end: it is computed at such ticks and reused (the same
    /// value, bit for bit) until the next one.
    #[inline]
    pub fn plant_faults(&mut self, tick: u64) -> PlantFaults {
        self.plant_faults_fresh(tick).0
    }

    /// [`FaultInjector::plant_faults`], and whether they were evaluated anew for `tick`:
    /// `false` means the same value, bit for bit, as the previous call returned (the
    /// evaluation it made is reused), so a consumer that keeps the last value (the
    /// simplified bank's fault columns) need not take it again. The first call, the first
    /// after [`FaultInjector::swap_in`], and every tick of an event's start, ramp or end
    /// return `true`.
    #[inline]
    pub fn plant_faults_fresh(&mut self, tick: u64) -> (PlantFaults, bool) {
        let (c, fresh) = match self.plant_cache {
            Some(c) if c.from <= tick && tick < c.until => (c, false),
            _ => {
                let c = self.eval_plant_faults(tick);
                self.plant_cache = Some(c);
                (c, true)
            }
        };
        self.plant_mask = (Some(tick), c.bits);
        self.carried_mask = None;
        self.last_tick = Some(tick);
        (c.faults, fresh)
    }

    /// [`FaultInjector::plant_faults`] evaluated at `tick`, and until when it holds.
    fn eval_plant_faults(&self, tick: u64) -> PlantCache {
        let mut until = u64::MAX;
        let mut f = PlantFaults::default();
        let (mut clog, mut friction, mut noise2) = (0.0, 0.0, 0.0);
        let mut bits = 0u64;
        for &i in &self.groups.plant {
            let s = &self.slots[i as usize];
            until = until.min(next_change(&s.ev, tick));
            let FaultKind::Plant(k) = s.ev.kind else {
                continue;
            };
            let Some(m) = s.ev.magnitude_at(tick) else {
                continue;
            };
            bits |= s.ev.kind.bit();
            match k {
                PlantFault::InternalLeakage => f.extra_leak_internal_m3_s_pa += m,
                PlantFault::ExternalLeakage => f.extra_leak_external_m3_s_pa += m,
                PlantFault::ValveGainLoss => clog += m,
                PlantFault::NullBiasDrift => f.extra_null_bias_ma += m,
                PlantFault::FrictionGrowth => friction += m,
                PlantFault::SupplyDrop => f.supply_drop_pa += m,
                PlantFault::PilotContamination => f.pilot_contamination += m,
                PlantFault::HysteresisGrowth => f.extra_hysteresis_ma += m,
                PlantFault::TorqueMotorNoise => noise2 += m * m,
                PlantFault::Backlash => {} // in the position feedback: see `sensors`
                PlantFault::Valve1StuckOpen => f.on_off.stuck_open[0] = true,
                PlantFault::Valve2StuckOpen => f.on_off.stuck_open[1] = true,
                PlantFault::Valve1StuckClosed => f.on_off.stuck_closed[0] = true,
                PlantFault::Valve2StuckClosed => f.on_off.stuck_closed[1] = true,
                PlantFault::Valve1SlowPoppet => f.on_off.extra_delay_s[0] += m,
                PlantFault::Valve2SlowPoppet => f.on_off.extra_delay_s[1] += m,
                PlantFault::Valve1WeakCoil => f.on_off.weakness[0] += m,
                PlantFault::Valve2WeakCoil => f.on_off.weakness[1] += m,
                PlantFault::SupplySag => f.on_off.supply_sag_pa += m,
            }
        }
        for &i in &self.groups.backlash {
            let ev = &self.slots[i as usize].ev;
            until = until.min(next_change(ev, tick));
            if ev.is_active(tick) {
                bits |= ev.kind.bit();
            }
        }
        f.valve_gain_factor = (1.0 - clog).max(0.0);
        f.friction_factor = 1.0 + friction;
        f.tm_noise_ma_rms = noise2.sqrt();
        PlantCache {
            from: tick,
            until,
            faults: f,
            bits,
        }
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
        let mut gain = [0.0f64; CHANNELS];
        let mut offset = [0.0f64; CHANNELS];
        let mut bits = 0u64;
        for &i in &self.groups.analog {
            let s = &self.slots[i as usize];
            let FaultKind::Sensor(target, k) = s.ev.kind else {
                continue;
            };
            let Some(r) = s.ev.ramp_factor(tick) else {
                continue;
            };
            bits |= s.ev.kind.bit();
            let c = target.index();
            let m = r * s.ev.magnitude;
            match k {
                SensorFault::Bias => offset[c] += m,
                SensorFault::GainError => gain[c] += m,
                SensorFault::Drift => {
                    offset[c] += drift_offset(
                        s.ev.magnitude,
                        tick - s.ev.start_tick,
                        s.ev.ramp_ticks,
                        self.tick_s,
                    )
                }
                SensorFault::Noise => offset[c] += m * gaussian(s.noise_key, tick),
                SensorFault::StuckAt | SensorFault::DropOut => {}
            }
        }
        let mut out: [f64; CHANNELS] =
            std::array::from_fn(|c| analog_reading(base[c], gain[c], offset[c]));
        let analog = out;
        for &i in &self.groups.stuck {
            let s = &mut self.slots[i as usize];
            let FaultKind::Sensor(target, _) = s.ev.kind else {
                continue;
            };
            if !s.ev.is_active(tick) {
                s.latched = None;
                continue;
            }
            bits |= s.ev.kind.bit();
            let c = target.index();
            out[c] = if s.ev.hold_at_onset {
                *s.latched.get_or_insert(analog[c])
            } else {
                s.ev.magnitude
            };
        }
        for &i in &self.groups.drop {
            let s = &self.slots[i as usize];
            if let FaultKind::Sensor(target, _) = s.ev.kind {
                if s.ev.is_active(tick) {
                    bits |= s.ev.kind.bit();
                    out[target.index()] = s.ev.magnitude;
                }
            }
        }
        self.sensor_mask = (Some(tick), bits);
        self.carried_mask = None;
        self.last_tick = Some(tick);
        SensorReadings::from_channels(out)
    }

    /// The LVDT linkage's output for the true position `x`: the play of every active backlash
    /// event, summed, through [`Backlash`] (released when none is active).
    fn backlash(&mut self, tick: u64, x: f64) -> f64 {
        let mut width = None;
        for &i in &self.groups.backlash {
            if let Some(m) = self.slots[i as usize].ev.magnitude_at(tick) {
                width = Some(width.unwrap_or(0.0) + m);
            }
        }
        self.backlash.apply(width, x)
    }

    /// The bit mask of the faults active at the tick last evaluated by
    /// [`plant_faults`](FaultInjector::plant_faults) or [`sensors`](FaultInjector::sensors)
    /// (0 before the first call). Goes into `Feedback::fault_mask`.
    #[inline]
    pub fn active_mask(&self) -> u64 {
        if let Some(m) = self.carried_mask {
            return m;
        }
        match self.last_tick {
            // cached by plant_faults and sensors for their tick; computed for a part not
            // evaluated at the last tick
            Some(t) => self.plant_mask_at(t) | self.sensor_mask_at(t),
            None => 0,
        }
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
        if next.backlash.is_released() {
            next.backlash = self.backlash;
        }
        self.carry_holds_into(next);
        next.carried_mask = Some(self.active_mask());
        next.plant_mask = (None, 0);
        // the successor's first plant faults are fresh (`plant_faults_fresh`), even if it
        // was evaluated before the swap
        next.plant_cache = None;
        next.sensor_mask = (None, 0);
        next.last_tick = self.last_tick;
        next.replaced_at_tick = None;
        self.replaced_at_tick = Some(self.last_tick.map_or(0, |t| t + 1));
        std::mem::swap(self, next);
    }

    /// Gives every stuck-at hold of `next` that is not latched the held value of an identical,
    /// latched hold of `self`: one merge of the two key-sorted hold lists, linear in the
    /// events (runs of identical holds are looked up once per run).
    fn carry_holds_into(&self, next: &mut FaultInjector) {
        let old = &self.holds_sorted;
        let new = &next.holds_sorted;
        let (mut j, mut k, mut work) = (0usize, 0usize, 0u32);
        while k < new.len() {
            let key = new[k].0;
            while j < old.len() && old[j].0 < key {
                j += 1;
                work += 1;
            }
            // the run of identical holds in the old injector, and its first latched value
            let mut value = None;
            while j < old.len() && old[j].0 == key {
                if value.is_none() {
                    value = self.slots[old[j].1 as usize].latched;
                }
                j += 1;
                work += 1;
            }
            // every hold of `next` with this key
            while k < new.len() && new[k].0 == key {
                let n = &mut next.slots[new[k].1 as usize];
                if n.latched.is_none() {
                    n.latched = value;
                }
                k += 1;
                work += 1;
            }
        }
        next.swap_work = work;
    }

    /// How many stuck-at hold entries (of both injectors) the [`swap_in`] that installed this
    /// injector examined: at most the two injectors' holds together plus one per distinct
    /// hold, never their product. 0 for an injector not installed by a swap.
    ///
    /// [`swap_in`]: FaultInjector::swap_in
    pub fn swap_work(&self) -> u32 {
        self.swap_work
    }

    /// For an injector handed back by [`swap_in`](FaultInjector::swap_in): the first tick its
    /// successor evaluated, i.e. the tick the new schedule applied from (the tick after the
    /// last one this injector evaluated; 0 if it evaluated none). `None` for an injector that
    /// was never replaced.
    pub fn replaced_at_tick(&self) -> Option<u64> {
        self.replaced_at_tick
    }
}
