//! One actuator of the plant, as the tick engine ([`super::engine`]) steps it: its command
//! entry's validation, its stale-command watchdog, its model (and the shadow reference), the
//! validity check of every model's state, its fault injector and its feedback entry.
//!
//! Every actuator is independent of the others (no shared supply yet): stepped alone with the
//! same inputs it gives the same bits, which is what makes a one-actuator plant exactly the
//! product of before ABI 2.

use crate::config::{ActuatorConfig, LimitSettings, ServerSettings, WatchdogAction};
use crate::faults::{FaultInjector, FaultSchedule};
use crate::model::{
    AnyPlant, ModelInvalid, ModelKind, Plant, PlantFaults, PlantInputs, PlantOutputs, ValidityCheck,
};
use crate::wire::{self, CommandEntry, FeedbackEntry, ShadowEntry};

use super::engine::{PlantMode, Received, Rejection};

/// Counters of one actuator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ActuatorCounters {
    /// Command entries applied.
    pub commands_applied: u64,
    /// Command entries rejected (an entry of its own, or a whole sample refused).
    pub commands_rejected: u64,
    /// Transitions into the stale state.
    pub watchdog_trips: u64,
    /// Models of this actuator that went invalid: 0, 1, or 2 in shadow mode.
    pub models_invalid: u64,
}

/// What reached one actuator in a tick.
#[derive(Debug, Clone, Copy)]
pub enum EntryInput<'a> {
    /// No entry for it (no sample, or a sample whose `count` does not cover it).
    Nothing,
    /// Its entry of an accepted sample.
    Entry(&'a CommandEntry),
    /// The whole sample was refused (wrong version, too many entries).
    SampleRejected(Rejection),
}

/// What one actuator's tick produced.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorStep {
    /// What happened to its command entry.
    pub received: Option<Received>,
    /// The inputs its model was stepped with.
    pub inputs: PlantInputs,
    /// Its model's true outputs (before sensor faults).
    pub truth: PlantOutputs,
}

/// What [`Actuator::begin_tick`] hands to the later stages of the tick.
#[derive(Debug, Clone, Copy, Default)]
struct Pending {
    received: Option<Received>,
    inputs: PlantInputs,
    faults: PlantFaults,
}

/// One actuator of the plant.
#[derive(Debug, Clone)]
pub struct Actuator {
    name: String,
    mode: PlantMode,
    valve_kind: crate::model::ValveKind,
    /// The on/off valve rules (`Some` for an on/off pair): shortest PWM period, float allowed.
    on_off: Option<(f64, bool)>,
    plant: AnyPlant,
    /// The shadow: the reference form of the same parameter set (`AnyPlant::new(Reference)`).
    shadow: Option<Box<AnyPlant>>,
    tick_s: f64,
    supply_pa: f64,
    return_pa: f64,
    limits: LimitSettings,
    watchdog_timeout_ticks: u64,
    watchdog_action: WatchdogAction,
    last_valid: Option<CommandEntry>,
    last_valid_tick: u64,
    stale: bool,
    counters: ActuatorCounters,
    faults: FaultInjector,
    validity: ValidityCheck,
    /// The first invalid value of this actuator (latched).
    invalid: Option<ModelInvalid>,
    plant_good: PlantOutputs,
    plant_held: bool,
    shadow_good: PlantOutputs,
    shadow_held: bool,
    pending: Pending,
    /// Counts the ticks whose plant faults were evaluated anew
    /// ([`FaultInjector::plant_faults_fresh`]): unchanged, the pending faults are the same
    /// bits as at the previous tick.
    faults_version: u64,
}

impl Actuator {
    /// Builds the actuator at its initial state, in `mode`, with the events of `schedule`
    /// (already the ones that target it).
    pub fn new(
        a: &ActuatorConfig,
        server: &ServerSettings,
        mode: PlantMode,
        schedule: &FaultSchedule,
    ) -> Actuator {
        let p = &a.params;
        // an actuator with one form (the on/off pair) runs it whatever the plant's mode
        let mode = if p.onoff.is_some() {
            PlantMode::Reference
        } else {
            mode
        };
        let mut plant = AnyPlant::new(mode.plant_kind(), p);
        let init = crate::model::InitialState::at(a.initial_position_m);
        let inputs0 = PlantInputs::at_rest(p);
        plant.reset(&init, &inputs0);
        let shadow = if mode == PlantMode::Shadow {
            // the reference form of the same set (with lines: their volume lumped)
            let lumped = crate::model::lines::lumped_reference_params(p);
            let mut r = Box::new(AnyPlant::new(ModelKind::Reference, &lumped));
            r.reset(&init, &inputs0);
            Some(r)
        } else {
            None
        };
        let mut validity = ValidityCheck::new(p);
        validity.reset(&init, &inputs0);
        let plant_good = plant.outputs();
        let shadow_good = shadow.as_ref().map(|r| r.outputs()).unwrap_or_default();
        Actuator {
            name: a.name.clone(),
            mode,
            valve_kind: p.valve_kind,
            on_off: p.onoff.as_ref().map(|o| (o.min_period_s, o.allow_float)),
            plant,
            shadow,
            tick_s: p.tick_s,
            supply_pa: p.supply_pa,
            return_pa: p.return_pa,
            limits: server.limits.clone(),
            watchdog_timeout_ticks: (server.watchdog.timeout_s / p.tick_s).ceil().max(1.0) as u64,
            watchdog_action: server.watchdog.action,
            last_valid: None,
            last_valid_tick: 0,
            stale: false,
            counters: ActuatorCounters::default(),
            faults: FaultInjector::new(schedule, p.tick_s),
            validity,
            invalid: None,
            plant_good,
            plant_held: false,
            shadow_good,
            shadow_held: false,
            pending: Pending::default(),
            faults_version: 0,
        }
    }

    /// The name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The mode.
    pub fn mode(&self) -> PlantMode {
        self.mode
    }

    /// The valve stage kind's ABI code ([`crate::model::ValveKind::code`]).
    pub fn valve_kind(&self) -> u32 {
        self.valve_kind.code()
    }

    /// The ABI codes of its plant's hydraulics and mechanics kinds.
    pub fn kind_codes(&self) -> (u32, u32) {
        self.plant.kind_codes()
    }

    /// The counters.
    pub fn counters(&self) -> ActuatorCounters {
        self.counters
    }

    /// Whether the watchdog is tripped.
    pub fn stale(&self) -> bool {
        self.stale
    }

    /// The first invalid value of this actuator, if any.
    pub fn model_invalid(&self) -> Option<ModelInvalid> {
        self.invalid
    }

    /// The fault injector in force.
    pub fn faults(&self) -> &FaultInjector {
        &self.faults
    }

    /// Swaps in a new injector (see [`FaultInjector::swap_in`]).
    pub fn swap_faults(&mut self, next: &mut FaultInjector) {
        self.faults.swap_in(next);
    }

    /// The watchdog timeout in plant ticks.
    pub fn watchdog_timeout_ticks(&self) -> u64 {
        self.watchdog_timeout_ticks
    }

    /// Checks one command entry against this actuator's valve kind and the limits.
    #[inline]
    pub fn validate(&self, c: &CommandEntry) -> Result<(), Rejection> {
        if c.flags & !wire::CMD_KNOWN_FLAGS != 0 {
            return Err(Rejection::Flags);
        }
        // valve commands beyond a current are for the kinds that take them (a proportional
        // valve takes none)
        let valve_flags = wire::CMD_VALVE_BITS | wire::CMD_PWM;
        if c.flags & valve_flags & !self.valve_kind.command_flags() != 0 {
            return Err(Rejection::ValveKind);
        }
        if let Some((min_period_s, allow_float)) = self.on_off {
            on_off_command(c, min_period_s, allow_float)?;
        }
        let sup = c.flags & wire::CMD_SUPPLY_OVERRIDE != 0;
        let ret = c.flags & wire::CMD_RETURN_OVERRIDE != 0;
        if !c.current_ma.is_finite()
            || !c.load_n.is_finite()
            || !c.lever_input_m.is_finite()
            || (sup && !c.supply_pa.is_finite())
            || (ret && !c.return_pa.is_finite())
        {
            return Err(Rejection::NotFinite);
        }
        if c.current_ma.abs() > self.limits.max_current_ma {
            return Err(Rejection::Current);
        }
        if c.load_n.abs() > self.limits.max_load_n {
            return Err(Rejection::Load);
        }
        // An override is an absolute pressure: 0 Pa (or -0.0, which compares equal) is no
        // pressure a rig can supply, so it is rejected like any other value <= 0. The
        // configured return pressure may be 0 (config validation allows it) and is not
        // re-checked here.
        if ret && c.return_pa <= 0.0 {
            return Err(Rejection::Pressure);
        }
        let ps = if sup { c.supply_pa } else { self.supply_pa };
        let pl = if ret { c.return_pa } else { self.return_pa };
        if ps <= 0.0
            || ps > self.limits.max_pressure_pa
            || pl < 0.0
            || pl > self.limits.max_pressure_pa
            || pl >= ps
        {
            return Err(Rejection::Pressure);
        }
        Ok(())
    }

    /// Runs tick `tick` of this actuator with what reached it; writes its feedback entry (and
    /// its shadow entry in shadow mode). `None` in `received` when nothing reached it.
    ///
    /// The watchdog counts plant ticks, not wall time: it trips when no valid entry arrived
    /// for `ceil(timeout_s / tick_s)` ticks.
    ///
    /// In three stages, which the engine also calls apart when a bank steps the models of
    /// several actuators together ([`super::engine`]): [`Actuator::begin_tick`] (command,
    /// watchdog, the model's inputs and faults), the model step ([`Actuator::step_models`], or
    /// a bank's lane handed to [`Actuator::accept_plant_outputs`]), [`Actuator::finish_tick`]
    /// (sensors and feedback).
    #[inline]
    pub fn tick(
        &mut self,
        tick: u64,
        input: EntryInput<'_>,
        feedback: &mut FeedbackEntry,
        shadow: Option<&mut ShadowEntry>,
    ) -> ActuatorStep {
        self.begin_tick(tick, input);
        self.step_models(tick);
        self.finish_tick(tick, feedback, shadow)
    }

    /// Stage 1 of [`Actuator::tick`]: validates what reached it, runs the watchdog, and sets
    /// the inputs and plant faults of this tick's model step ([`Actuator::pending`]).
    #[inline]
    pub fn begin_tick(&mut self, tick: u64, input: EntryInput<'_>) {
        let mut received = None;
        match input {
            EntryInput::Nothing => {}
            EntryInput::Entry(c) => match self.validate(c) {
                Ok(()) => {
                    self.last_valid = Some(*c);
                    self.last_valid_tick = tick;
                    self.counters.commands_applied += 1;
                    received = Some(Received::Applied);
                }
                Err(r) => {
                    self.counters.commands_rejected += 1;
                    received = Some(Received::Rejected(r));
                }
            },
            EntryInput::SampleRejected(r) => {
                self.counters.commands_rejected += 1;
                received = Some(Received::Rejected(r));
            }
        }
        // watchdog: armed by the first valid entry
        if self.last_valid.is_some() {
            let age = tick - self.last_valid_tick;
            let stale = age >= self.watchdog_timeout_ticks;
            if stale && !self.stale {
                self.counters.watchdog_trips += 1;
            }
            self.stale = stale;
        }

        let mut inputs = PlantInputs {
            current_ma: 0.0,
            load_n: 0.0,
            supply_pa: self.supply_pa,
            return_pa: self.return_pa,
            ..PlantInputs::default()
        };
        if let Some(c) = &self.last_valid {
            inputs.current_ma = c.current_ma;
            inputs.load_n = c.load_n;
            if c.flags & wire::CMD_SUPPLY_OVERRIDE != 0 {
                inputs.supply_pa = c.supply_pa;
            }
            if c.flags & wire::CMD_RETURN_OVERRIDE != 0 {
                inputs.return_pa = c.return_pa;
            }
            // ABI 3: the lever input is read by the lever-closed kinds, ignored by the others
            inputs.lever_input_m = c.lever_input_m;
            if c.flags & wire::CMD_PWM != 0 {
                inputs.pwm = Some(crate::model::PwmCommand {
                    duty: c.pwm_duty,
                    hz: c.pwm_hz,
                    direction: c.pwm_direction,
                    // ABI 3: the grid's first boundary delayed by phase / hz (validated [0, 1))
                    phase: c.pwm_phase,
                });
            } else if c.flags & wire::CMD_VALVE_BITS != 0 {
                inputs.valve_bits = c.valve_bits;
            }
            if self.stale {
                inputs.current_ma = match self.watchdog_action {
                    WatchdogAction::Hold => c.current_ma,
                    WatchdogAction::Null => 0.0,
                    WatchdogAction::FailSafe(i) => i,
                };
                // anything but hold: on/off valves close both (raw bits 0) and a lever-commanded
                // kind (the rudder servo) gets its input lever at neutral, so the surface
                // centres: the null of a lever, and its safe position
                if self.watchdog_action != WatchdogAction::Hold {
                    inputs.pwm = None;
                    inputs.valve_bits = 0;
                    inputs.lever_input_m = 0.0;
                }
            }
        }

        let (plant_faults, fresh) = self.faults.plant_faults_fresh(tick);
        self.faults_version = self.faults_version.wrapping_add(u64::from(fresh));
        self.validity.observe(&inputs, &plant_faults);
        self.pending = Pending {
            received,
            inputs,
            faults: plant_faults,
        };
    }

    /// A number that changes whenever [`Actuator::pending`]'s plant faults may differ from
    /// the previous tick's (the injector evaluated them anew): while it holds, they are the
    /// same bits, and a lane that took them need not take them again. Starts at 0, before
    /// the first tick (whose faults are always fresh).
    #[inline]
    pub fn faults_version(&self) -> u64 {
        self.faults_version
    }

    /// The inputs and plant faults [`Actuator::begin_tick`] set for this tick's model step.
    #[inline]
    pub fn pending(&self) -> (&PlantInputs, &PlantFaults) {
        (&self.pending.inputs, &self.pending.faults)
    }

    /// Whether its plant is held (it went invalid and is no longer stepped).
    #[inline]
    pub fn plant_held(&self) -> bool {
        self.plant_held
    }

    /// Stage 2 of [`Actuator::tick`]: steps its own model (unless held) and its shadow, and
    /// checks their states.
    #[inline]
    pub fn step_models(&mut self, tick: u64) {
        let (inputs, plant_faults) = (self.pending.inputs, self.pending.faults);
        // a model that went invalid is no longer stepped: its last valid state is held
        if !self.plant_held {
            self.plant.set_faults(&plant_faults);
            let o = self.plant.step(&inputs, self.tick_s);
            self.accept_plant_outputs(tick, o);
        }
        if let Some(r) = self.shadow.as_mut().filter(|_| !self.shadow_held) {
            r.set_faults(&plant_faults);
            let o = r.step(&inputs, self.tick_s);
            match self.validity.check_tick(tick, ModelKind::Reference, &o) {
                Ok(()) => self.shadow_good = o,
                Err(e) => {
                    self.shadow_held = true;
                    self.note_invalid(e);
                }
            }
        }
    }

    /// Stage 2 of [`Actuator::tick`] for a model stepped elsewhere (a bank's lane, with the
    /// inputs and faults of [`Actuator::pending`]): checks its outputs `o` as
    /// [`Actuator::step_models`] checks its own (nothing happens while the plant is held).
    #[inline]
    pub fn accept_plant_outputs(&mut self, tick: u64, o: PlantOutputs) {
        if self.plant_held {
            return;
        }
        match self.validity.check_tick(tick, self.mode.plant_kind(), &o) {
            Ok(()) => self.plant_good = o,
            Err(e) => {
                self.plant_held = true;
                self.note_invalid(e);
            }
        }
    }

    /// Stage 3 of [`Actuator::tick`]: the sensors, its feedback entry and shadow entry.
    #[inline]
    pub fn finish_tick(
        &mut self,
        tick: u64,
        feedback: &mut FeedbackEntry,
        shadow: Option<&mut ShadowEntry>,
    ) -> ActuatorStep {
        let Pending {
            received, inputs, ..
        } = self.pending;
        let truth = self.plant_good;
        let readings = self.faults.sensors(tick, &truth);
        let fault_mask = self.faults.active_mask();
        if let (Some(sh), true) = (shadow, self.shadow.is_some()) {
            let o = self.shadow_good;
            *sh = ShadowEntry {
                simplified_position_m: truth.position_m,
                simplified_velocity_m_s: truth.velocity_m_s,
                simplified_p_head_pa: truth.p_head_pa,
                simplified_p_rod_pa: truth.p_rod_pa,
                reference_position_m: o.position_m,
                reference_velocity_m_s: o.velocity_m_s,
                reference_p_head_pa: o.p_head_pa,
                reference_p_rod_pa: o.p_rod_pa,
                position_diff_m: truth.position_m - o.position_m,
            };
        }

        let mut status = 0;
        if self.stale {
            status |= wire::FB_STALE_COMMAND;
        }
        if self.last_valid.is_none() {
            status |= wire::FB_NO_COMMAND_YET;
        }
        if truth.at_retract_stop {
            status |= wire::FB_AT_RETRACT_STOP;
        }
        if truth.at_extend_stop {
            status |= wire::FB_AT_EXTEND_STOP;
        }
        if fault_mask != 0 {
            status |= wire::FB_FAULT_ACTIVE;
        }
        if matches!(received, Some(Received::Rejected(_))) {
            status |= wire::FB_COMMAND_REJECTED;
        }
        if self.invalid.is_some() {
            status |= wire::FB_MODEL_INVALID;
        }
        if truth.at_pressure_floor {
            status |= wire::FB_CAVITATION;
        }
        *feedback = FeedbackEntry {
            status,
            reserved: 0,
            position_m: readings.position_m,
            velocity_m_s: truth.velocity_m_s,
            p_head_pa: readings.p_head_pa,
            p_rod_pa: readings.p_rod_pa,
            supply_pa: truth.supply_pa,
            return_pa: truth.return_pa,
            lagged_current_ma: truth.lagged_current_ma,
            current_applied_ma: inputs.current_ma,
            load_n: inputs.load_n,
            fault_mask,
            commands_rejected: self.counters.commands_rejected,
            // the model's values: the sensor faults (LVDT, pressure) apply to position_m only
            valve_opening_1: truth.valve_opening_1,
            valve_opening_2: truth.valve_opening_2,
            rod_position_m: truth.rod_position_m,
            reserved2: 0,
        };
        ActuatorStep {
            received,
            inputs,
            truth,
        }
    }

    /// Notes an invalid state of one model: latched (first one kept) and counted.
    fn note_invalid(&mut self, e: ModelInvalid) {
        self.counters.models_invalid += 1;
        if self.invalid.is_none() {
            self.invalid = Some(e);
        }
    }
}

/// The on/off pair's own command rules: raw bits 0..=3 (3, both on, only if the configuration
/// allows float), not both raw bits and PWM, a PWM duty in 0..=1, a phase in 0..1, a period of
/// at least `min_period_s`, a known direction (float only if allowed).
#[inline]
fn on_off_command(c: &CommandEntry, min_period_s: f64, allow_float: bool) -> Result<(), Rejection> {
    let bits = c.flags & wire::CMD_VALVE_BITS != 0;
    let pwm = c.flags & wire::CMD_PWM != 0;
    if bits && pwm {
        return Err(Rejection::ValveCommand);
    }
    if bits && (c.valve_bits > 3 || (c.valve_bits == 3 && !allow_float)) {
        return Err(Rejection::ValveCommand);
    }
    if pwm {
        if !c.pwm_duty.is_finite() || !c.pwm_hz.is_finite() || !c.pwm_phase.is_finite() {
            return Err(Rejection::NotFinite);
        }
        let dir_ok = matches!(c.pwm_direction, -1..=1)
            || (c.pwm_direction == wire::PWM_FLOAT && allow_float);
        let valid = (0.0..=1.0).contains(&c.pwm_duty)
            && (0.0..1.0).contains(&c.pwm_phase)
            && c.pwm_hz > 0.0
            && 1.0 / c.pwm_hz >= min_period_s
            && dir_ok;
        if !valid {
            return Err(Rejection::ValveCommand);
        }
    }
    Ok(())
}
