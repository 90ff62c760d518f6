//! The tick engine: everything one tick does except waiting and IPC. Pure given its inputs
//! (the wake-up time and the command received), so the real-time loop, the tests and replay
//! drive the very same code and get the same bits.
//!
//! Per tick: validate the newest command (reject NaN, infinity, out-of-range values, unknown
//! flags and wrong versions, and count them), run the stale-command watchdog, step the plant
//! (and the shadow reference model), check every model's state for validity, and assemble the
//! feedback.
//!
//! Model validity: after each step the state of every model (the plant, and the shadow
//! reference in shadow mode) is checked against [`crate::model::validity`]. The first invalid
//! value is latched ([`Engine::model_invalid`]), counted, and from then on that model is no
//! longer stepped: its last valid state is what the tick reports, and every feedback carries
//! [`wire::FB_MODEL_INVALID`]. With `rt.on_model_invalid = "halt"` (the default)
//! [`Engine::halt_requested`] tells the loop to stop after publishing that tick; with `"hold"`
//! the plant keeps serving the held state.

use crate::config::{HilConfig, LimitSettings, ModelInvalidAction, WatchdogAction};
use crate::faults::{FaultInjector, FaultSchedule};
use crate::model::{
    AnyPlant, ModelInvalid, ModelKind, Plant, PlantInputs, PlantOutputs, ReferenceModel,
    ValidityCheck,
};
use crate::telemetry::tick::RxKind;
use crate::wire::{self, Command, Feedback, Shadow};

/// How the plant runs.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum PlantMode {
    /// The simplified model is the plant (real-time default).
    Simplified,
    /// The stiff reference model is the plant (substeps of `reference_dt_s` per tick).
    Reference,
    /// The simplified model is the plant; the reference runs beside it and both are published.
    Shadow,
}

impl PlantMode {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            PlantMode::Simplified => "simplified",
            PlantMode::Reference => "reference",
            PlantMode::Shadow => "shadow",
        }
    }

    /// The mode [`PlantMode::as_str`] names (as recording headers store it), `None` for any
    /// other name.
    pub fn from_name(name: &str) -> Option<PlantMode> {
        [
            PlantMode::Simplified,
            PlantMode::Reference,
            PlantMode::Shadow,
        ]
        .into_iter()
        .find(|m| m.as_str() == name)
    }

    /// The model that is the plant: the reference in reference mode, else the simplified one
    /// (in shadow mode the reference runs beside it, on the same inputs).
    pub fn plant_kind(self) -> ModelKind {
        match self {
            PlantMode::Reference => ModelKind::Reference,
            PlantMode::Simplified | PlantMode::Shadow => ModelKind::Simplified,
        }
    }
}

/// Why a command was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// `version` is not [`wire::ABI_VERSION`].
    Version,
    /// Flags outside [`wire::CMD_KNOWN_FLAGS`].
    Flags,
    /// A NaN or infinite field.
    NotFinite,
    /// |current| above the limit.
    Current,
    /// |load| above the limit.
    Load,
    /// A pressure override out of range, or return >= supply.
    Pressure,
}

/// What happened to the command of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// No new command this tick.
    Nothing,
    /// A valid command, now applied.
    Applied,
    /// A command was rejected (not applied).
    Rejected(Rejection),
}

impl Received {
    /// What a recording keeps of it ([`RxKind`], without the reason of a rejection): the one
    /// place the engine's outcome maps to the recorded form.
    #[inline]
    pub fn rx_kind(self) -> RxKind {
        match self {
            Received::Nothing => RxKind::None,
            Received::Applied => RxKind::Applied,
            Received::Rejected(_) => RxKind::Rejected,
        }
    }
}

/// The result of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutcome {
    /// The inputs the plant was stepped with.
    pub inputs: PlantInputs,
    /// The plant's true outputs (before sensor faults).
    pub truth: PlantOutputs,
    /// The feedback (publish time still 0: the loop stamps it).
    pub feedback: Feedback,
    /// The shadow comparison (shadow mode only).
    pub shadow: Option<Shadow>,
    /// What happened to the command of this tick.
    pub received: Received,
}

/// Counters kept by the engine.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EngineCounters {
    /// Valid commands applied.
    pub commands_applied: u64,
    /// Commands rejected.
    pub commands_rejected: u64,
    /// Transitions into the stale state.
    pub watchdog_trips: u64,
    /// Models that went invalid (non-finite or out of bounds): 0, 1, or 2 in shadow mode.
    pub models_invalid: u64,
}

/// The tick engine.
#[derive(Debug, Clone)]
pub struct Engine {
    plant: AnyPlant,
    shadow: Option<Box<ReferenceModel>>,
    mode: PlantMode,
    tick_s: f64,
    tick_ns: u64,
    supply_pa: f64,
    return_pa: f64,
    limits: LimitSettings,
    watchdog_timeout_ticks: u64,
    watchdog_action: WatchdogAction,
    last_valid: Option<Command>,
    last_valid_tick: u64,
    stale: bool,
    tick: u64,
    /// Missed cycles so far (set by the loop; echoed in the feedback).
    pub deadline_misses: u64,
    counters: EngineCounters,
    faults: FaultInjector,
    validity: ValidityCheck,
    on_model_invalid: ModelInvalidAction,
    /// The first invalid value (latched).
    invalid: Option<ModelInvalid>,
    /// The plant's last valid state, and whether it is held (the plant went invalid).
    plant_good: PlantOutputs,
    plant_held: bool,
    /// The same for the shadow reference model.
    shadow_good: PlantOutputs,
    shadow_held: bool,
}

impl Engine {
    /// Builds the engine for a configuration and mode, with the plant at its initial state and
    /// no faults.
    pub fn new(cfg: &HilConfig, mode: PlantMode) -> Self {
        Self::with_faults(cfg, mode, &FaultSchedule::empty())
    }

    /// Builds the engine with a fault schedule (ticks counted from this engine's tick 0).
    pub fn with_faults(cfg: &HilConfig, mode: PlantMode, schedule: &FaultSchedule) -> Self {
        let p = &cfg.params;
        let mut plant = AnyPlant::new(mode.plant_kind(), p);
        let init = crate::model::InitialState::at(cfg.initial_position_m);
        let inputs0 = PlantInputs::at_rest(p);
        plant.reset(&init, &inputs0);
        let shadow = if mode == PlantMode::Shadow {
            let mut r = Box::new(ReferenceModel::new(p));
            r.reset(&init, &inputs0);
            Some(r)
        } else {
            None
        };
        let tick_ns = (p.tick_s * 1e9).round() as u64;
        let mut validity = ValidityCheck::new(p);
        validity.reset(&init, &inputs0);
        let plant_good = plant.outputs();
        let shadow_good = shadow.as_ref().map(|r| r.outputs()).unwrap_or_default();
        Engine {
            plant,
            shadow,
            mode,
            tick_s: p.tick_s,
            tick_ns,
            supply_pa: p.supply_pa,
            return_pa: p.return_pa,
            limits: cfg.server.limits.clone(),
            watchdog_timeout_ticks: (cfg.server.watchdog.timeout_s / p.tick_s).ceil().max(1.0)
                as u64,
            watchdog_action: cfg.server.watchdog.action,
            last_valid: None,
            last_valid_tick: 0,
            stale: false,
            tick: 0,
            deadline_misses: 0,
            counters: EngineCounters::default(),
            faults: FaultInjector::new(schedule, p.tick_s),
            validity,
            on_model_invalid: cfg.server.rt.on_model_invalid,
            invalid: None,
            plant_good,
            plant_held: false,
            shadow_good,
            shadow_held: false,
        }
    }

    /// The first invalid model state of the run (latched), if any.
    pub fn model_invalid(&self) -> Option<ModelInvalid> {
        self.invalid
    }

    /// Whether the loop must stop: a model went invalid and `rt.on_model_invalid` is `halt`.
    pub fn halt_requested(&self) -> bool {
        self.invalid.is_some() && self.on_model_invalid == ModelInvalidAction::Halt
    }

    /// The model kind of the plant (not the shadow).
    fn plant_kind(&self) -> ModelKind {
        self.mode.plant_kind()
    }

    /// Notes an invalid state of one model: latched (first one kept) and counted.
    fn note_invalid(&mut self, e: ModelInvalid) {
        self.counters.models_invalid += 1;
        if self.invalid.is_none() {
            self.invalid = Some(e);
        }
    }

    /// Swaps in a new fault injector at this tick boundary (built off the real-time thread);
    /// afterwards `next` holds the old one, to be dropped off the real-time thread too.
    pub fn swap_faults(&mut self, next: &mut FaultInjector) {
        self.faults.swap_in(next);
    }

    /// The fault injector in force.
    pub fn faults(&self) -> &FaultInjector {
        &self.faults
    }

    /// The mode.
    pub fn mode(&self) -> PlantMode {
        self.mode
    }

    /// The tick period, ns.
    pub fn tick_ns(&self) -> u64 {
        self.tick_ns
    }

    /// Ticks executed so far (the index of the next tick).
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// The counters.
    pub fn counters(&self) -> EngineCounters {
        self.counters
    }

    /// Whether the watchdog is tripped.
    pub fn stale(&self) -> bool {
        self.stale
    }

    /// Checks a command against the ABI and the limits.
    pub fn validate(&self, c: &Command) -> Result<(), Rejection> {
        if c.version != wire::ABI_VERSION {
            return Err(Rejection::Version);
        }
        if c.flags & !wire::CMD_KNOWN_FLAGS != 0 {
            return Err(Rejection::Flags);
        }
        let sup = c.flags & wire::CMD_SUPPLY_OVERRIDE != 0;
        let ret = c.flags & wire::CMD_RETURN_OVERRIDE != 0;
        if !c.current_ma.is_finite()
            || !c.load_n.is_finite()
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

    /// The watchdog timeout in plant ticks.
    pub fn watchdog_timeout_ticks(&self) -> u64 {
        self.watchdog_timeout_ticks
    }

    /// Runs one tick with the newest command received since the last one (if any).
    /// `overrun`: this tick follows missed deadlines (flagged in the feedback).
    ///
    /// The watchdog counts plant ticks, not wall time: it trips when no valid command arrived
    /// for `ceil(timeout_s / tick_s)` ticks, so a stall of the plant itself (the OS not
    /// waking it) never blames the controller, and replay reproduces it without clocks.
    pub fn tick(&mut self, command: Option<&Command>, overrun: bool) -> TickOutcome {
        let mut received = Received::Nothing;
        if let Some(c) = command {
            match self.validate(c) {
                Ok(()) => {
                    self.last_valid = Some(*c);
                    self.last_valid_tick = self.tick;
                    self.counters.commands_applied += 1;
                    received = Received::Applied;
                }
                Err(r) => {
                    self.counters.commands_rejected += 1;
                    received = Received::Rejected(r);
                }
            }
        }
        // watchdog: armed by the first valid command
        if self.last_valid.is_some() {
            let age = self.tick - self.last_valid_tick;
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
        };
        let (mut seq, mut sent) = (0, 0);
        if let Some(c) = &self.last_valid {
            inputs.current_ma = c.current_ma;
            inputs.load_n = c.load_n;
            if c.flags & wire::CMD_SUPPLY_OVERRIDE != 0 {
                inputs.supply_pa = c.supply_pa;
            }
            if c.flags & wire::CMD_RETURN_OVERRIDE != 0 {
                inputs.return_pa = c.return_pa;
            }
            seq = c.sequence;
            sent = c.send_time_ns;
            if self.stale {
                inputs.current_ma = match self.watchdog_action {
                    WatchdogAction::Hold => c.current_ma,
                    WatchdogAction::Null => 0.0,
                    WatchdogAction::FailSafe(i) => i,
                };
            }
        }

        let plant_faults = self.faults.plant_faults(self.tick);
        self.validity.observe(&inputs, &plant_faults);
        // a model that went invalid is no longer stepped: its last valid state is held
        if !self.plant_held {
            self.plant.set_faults(&plant_faults);
            let o = self.plant.step(&inputs, self.tick_s);
            match self.validity.check_tick(self.tick, self.plant_kind(), &o) {
                Ok(()) => self.plant_good = o,
                Err(e) => {
                    self.plant_held = true;
                    self.note_invalid(e);
                }
            }
        }
        let truth = self.plant_good;
        if let Some(r) = self.shadow.as_mut().filter(|_| !self.shadow_held) {
            r.set_faults(&plant_faults);
            let o = r.step(&inputs, self.tick_s);
            match self
                .validity
                .check_tick(self.tick, ModelKind::Reference, &o)
            {
                Ok(()) => self.shadow_good = o,
                Err(e) => {
                    self.shadow_held = true;
                    self.note_invalid(e);
                }
            }
        }
        let readings = self.faults.sensors(self.tick, &truth);
        let fault_mask = self.faults.active_mask();
        let shadow_good = self.shadow_good;
        let shadow = self.shadow.as_ref().map(|_| {
            let o = shadow_good;
            Shadow {
                version: wire::ABI_VERSION,
                reserved: 0,
                tick: self.tick,
                simplified_position_m: truth.position_m,
                simplified_velocity_m_s: truth.velocity_m_s,
                simplified_p_head_pa: truth.p_head_pa,
                simplified_p_rod_pa: truth.p_rod_pa,
                reference_position_m: o.position_m,
                reference_velocity_m_s: o.velocity_m_s,
                reference_p_head_pa: o.p_head_pa,
                reference_p_rod_pa: o.p_rod_pa,
                position_diff_m: truth.position_m - o.position_m,
            }
        });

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
        if overrun {
            status |= wire::FB_OVERRUN;
        }
        if fault_mask != 0 {
            status |= wire::FB_FAULT_ACTIVE;
        }
        if matches!(received, Received::Rejected(_)) {
            status |= wire::FB_COMMAND_REJECTED;
        }
        if self.invalid.is_some() {
            status |= wire::FB_MODEL_INVALID;
        }
        if truth.at_pressure_floor {
            status |= wire::FB_CAVITATION;
        }
        let feedback = Feedback {
            version: wire::ABI_VERSION,
            status,
            tick: self.tick,
            sim_time_ns: (self.tick + 1) * self.tick_ns,
            publish_time_ns: 0,
            command_sequence: seq,
            command_send_time_ns: sent,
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
            deadline_misses: self.deadline_misses,
        };
        self.tick += 1;
        TickOutcome {
            inputs,
            truth,
            feedback,
            shadow,
            received,
        }
    }
}

/// Share of the period the model step may take ([`check_step_budget`]); the rest is for
/// receiving, publishing and wake-up jitter.
pub const STEP_BUDGET_FRACTION: f64 = 0.5;

/// A configuration whose models cannot step one tick within their budget.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "simulation.reference_dt_s = {reference_dt_s:e}: one {mode} tick takes {tick_us:.0} us ({substeps} reference substeps, measured at start-up), more than its budget of {budget_us:.0} us ({pct:.0}% of simulation.tick_s = {tick_s:e}); raise simulation.reference_dt_s to at least {suggest:.1e}",
    mode = mode.as_str(),
    pct = STEP_BUDGET_FRACTION * 100.0
)]
pub struct StepBudgetError {
    /// The plant mode.
    pub mode: PlantMode,
    /// The configured reference step, s.
    pub reference_dt_s: f64,
    /// The configured tick, s.
    pub tick_s: f64,
    /// Reference substeps per tick.
    pub substeps: u64,
    /// Measured cost of one tick (the fastest of the ticks measured), us.
    pub tick_us: f64,
    /// The budget, us.
    pub budget_us: f64,
    /// A reference step that would fit (with the same per-substep cost), s.
    pub suggest: f64,
}

/// Start-up check for the modes that run the reference model (`reference`, `shadow`):
/// measures a few ticks of a scratch engine (off the real-time thread, before anything is
/// opened) and refuses the configuration when even the fastest of them takes more than
/// [`STEP_BUDGET_FRACTION`] of the period. Returns the fastest tick, ns. The simplified mode
/// is not measured (a tick costs well under a microsecond).
pub fn check_step_budget(cfg: &HilConfig, mode: PlantMode) -> Result<u64, StepBudgetError> {
    if mode == PlantMode::Simplified {
        return Ok(0);
    }
    let p = &cfg.params;
    let cmd = Command {
        version: wire::ABI_VERSION,
        current_ma: 0.5 * p.valve_i_max_ma,
        ..Command::default()
    };
    let fastest = time_ticks(&Engine::new(cfg, mode), Some(&cmd), 2, 8)[0];
    let budget_ns = STEP_BUDGET_FRACTION * p.tick_s * 1e9;
    if fastest as f64 <= budget_ns {
        return Ok(fastest);
    }
    let substeps = (p.tick_s / p.reference_dt_s).round().max(1.0) as u64;
    Err(StepBudgetError {
        mode,
        reference_dt_s: p.reference_dt_s,
        tick_s: p.tick_s,
        substeps,
        tick_us: fastest as f64 / 1e3,
        budget_us: budget_ns / 1e3,
        suggest: p.reference_dt_s * fastest as f64 / budget_ns,
    })
}

/// Times `samples` ticks of a copy of `engine` (off the real-time thread; `engine` itself is
/// not advanced), each with `command`, after `warm_up` untimed ticks: the durations sorted
/// from fastest to slowest, ns (at least one sample, each at least 1 ns). The one timing of
/// a model step that start-up uses, for the budget check and for the catch-up bound.
pub fn time_ticks(
    engine: &Engine,
    command: Option<&Command>,
    warm_up: usize,
    samples: usize,
) -> Vec<u64> {
    use super::clock::monotonic_ns;
    let mut e = engine.clone();
    for _ in 0..warm_up {
        e.tick(command, false);
    }
    let mut t: Vec<u64> = (0..samples.max(1))
        .map(|_| {
            let t0 = monotonic_ns();
            std::hint::black_box(e.tick(command, false));
            monotonic_ns().saturating_sub(t0).max(1)
        })
        .collect();
    t.sort_unstable();
    t
}
