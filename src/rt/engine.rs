//! The tick engine: everything one tick of the plant does except waiting and IPC. Pure given
//! its inputs (the wake-up time and the command sample received), so the real-time loop, the
//! tests and replay drive the very same code and get the same bits.
//!
//! A plant is a list of actuators ([`super::actuator`]) stepped in one tick in the plant's
//! order. Per tick: check the command sample as a whole (version, entry count: a bad sample is
//! refused for every actuator), hand each actuator its entry (each validates its own: NaN,
//! infinity, out-of-range values, unknown flags or commands its valve kind does not take are
//! rejected for that actuator only and flagged in its feedback entry), run every actuator's
//! watchdog, model (and shadow reference), validity check and fault injector, and assemble
//! one feedback sample for the plant.
//!
//! Model validity: after each step the state of every model is checked against
//! [`crate::model::validity`]. The first invalid value of the plant is latched
//! ([`Engine::model_invalid`]), counted, and from then on that model is no longer stepped: its
//! last valid state is what the tick reports, and that actuator's feedback entry carries
//! [`wire::FB_MODEL_INVALID`]. With `rt.on_model_invalid = "halt"` (the default)
//! [`Engine::halt_requested`] tells the loop to stop after publishing that tick; with `"hold"`
//! the plant keeps serving the held state.
//!
//! Banked actuators: when at least [`BANK_MIN_ACTUATORS`] actuators run the simplified model
//! of a proportional valve, cylinder and piston ([`bank::eligible`]) in simplified mode, their
//! models are stepped together by one [`SimplifiedBank`] (structure of arrays, vectorised
//! across actuators, the same bits as their scalar models). Everything else stays per
//! actuator: each one's command, watchdog, faults (plant faults become its lane's), validity
//! check, sensors and feedback entry; the tick runs those before and after the bank's step.
//! Other actuators (reference, shadow, other kinds) step alone as before.

use super::actuator::{Actuator, ActuatorCounters, EntryInput};
use crate::config::{HilConfig, ModelInvalidAction};
use crate::faults::{FaultInjector, FaultInjectors, FaultSchedule};
use crate::model::bank::{self, SimplifiedBank};
use crate::model::{InitialState, ModelInvalid, ModelKind, Params, PlantInputs, PlantOutputs};
use crate::telemetry::tick::RxKind;
use crate::wire::{self, CommandEntry, CommandFrame, FeedbackFrame, PlantDescription, ShadowFrame};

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
    /// Every mode, in the order messages list them.
    pub const ALL: [PlantMode; 3] = [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ];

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
        PlantMode::ALL.into_iter().find(|m| m.as_str() == name)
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

/// Why a command (a whole sample, or one actuator's entry) was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// The sample's `version` is not [`wire::ABI_VERSION`] (the whole sample).
    Version,
    /// The sample's `count` is above the plant's actuator count (the whole sample).
    Count,
    /// Flags outside [`wire::CMD_KNOWN_FLAGS`].
    Flags,
    /// A command the actuator's valve kind does not take ([`wire::CMD_VALVE_BITS`] or
    /// [`wire::CMD_PWM`] to a proportional valve).
    ValveKind,
    /// A NaN or infinite field.
    NotFinite,
    /// |current| above the limit.
    Current,
    /// |load| above the limit.
    Load,
    /// A pressure override out of range, or return >= supply.
    Pressure,
    /// An on/off valve command the actuator does not take: raw bits beyond the two valves,
    /// both bits and PWM, a PWM duty outside 0..=1, a period below `valve.min_period_s`, an
    /// unknown direction, or both valves on where the configuration forbids float.
    ValveCommand,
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

/// One actuator's part of a tick's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorOutcome {
    /// What happened to its command entry this tick.
    pub received: Received,
    /// The inputs its model was stepped with.
    pub inputs: PlantInputs,
    /// Its model's true outputs (before sensor faults).
    pub truth: PlantOutputs,
}

impl Default for ActuatorOutcome {
    fn default() -> Self {
        ActuatorOutcome {
            received: Received::Nothing,
            inputs: PlantInputs::default(),
            truth: PlantOutputs::default(),
        }
    }
}

/// The result of one tick (lives in the engine, overwritten by the next tick).
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutcome {
    /// What happened to the command sample of this tick: `Applied` when a sample arrived and
    /// every entry in it was applied, `Rejected` (the first reason) when the sample or any
    /// entry was rejected.
    pub received: Received,
    /// The feedback (publish time still 0: the loop stamps it).
    pub feedback: FeedbackFrame,
    /// The shadow comparison (when any actuator runs in shadow mode).
    pub shadow: Option<ShadowFrame>,
    /// Each actuator's part, in the plant's order.
    pub actuators: Vec<ActuatorOutcome>,
}

/// Counters kept by the engine, summed over the actuators.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EngineCounters {
    /// Command entries applied.
    pub commands_applied: u64,
    /// Command entries rejected (a refused sample counts once per actuator).
    pub commands_rejected: u64,
    /// Transitions into the stale state.
    pub watchdog_trips: u64,
    /// Models that went invalid (non-finite or out of bounds).
    pub models_invalid: u64,
}

/// Fewest eligible actuators for which the engine steps them in a [`SimplifiedBank`].
pub const BANK_MIN_ACTUATORS: usize = 2;

/// The engine's bank: the lanes and, for each, its actuator's index.
#[derive(Debug, Clone)]
struct EngineBank {
    bank: SimplifiedBank,
    actuators: Vec<usize>,
    tick_s: f64,
    /// Each lane's actuator's [`Actuator::faults_version`] when the lane last took its plant
    /// faults (`u64::MAX`: never): the faults are set only when it changes, since the
    /// bank's step costs less than setting every lane's faults every tick.
    faults_taken: Vec<u64>,
}

/// The tick engine.
#[derive(Debug, Clone)]
pub struct Engine {
    actuators: Vec<Actuator>,
    /// The bank of the simplified actuators, if there are enough of them.
    bank: Option<EngineBank>,
    /// Each actuator's lane in the bank (`None`: stepped alone).
    lanes: Vec<Option<usize>>,
    names: Vec<String>,
    mode: PlantMode,
    tick_ns: u64,
    tick: u64,
    /// Missed cycles so far (set by the loop; echoed in the feedback).
    pub deadline_misses: u64,
    on_model_invalid: ModelInvalidAction,
    /// The first invalid value of the plant (latched), and its actuator.
    invalid: Option<(usize, ModelInvalid)>,
    /// `sequence` and `send_time_ns` of the newest sample with an entry applied.
    last_sequence: (u64, u64),
    outcome: TickOutcome,
    description: PlantDescription,
}

impl Engine {
    /// Builds the engine for a configuration and mode (the mode of every actuator that has
    /// none of its own), with the plant at its initial state and no faults.
    pub fn new(cfg: &HilConfig, mode: PlantMode) -> Self {
        Self::with_faults(cfg, mode, &FaultSchedule::empty())
    }

    /// Builds the engine with a fault schedule (ticks counted from this engine's tick 0; each
    /// actuator gets the events that target it, [`FaultSchedule::for_actuator`]). A plant has
    /// at most [`wire::MAX_ACTUATORS`] actuators (loading refuses more); of a configuration
    /// built in code with more, the first [`wire::MAX_ACTUATORS`] are the plant.
    pub fn with_faults(cfg: &HilConfig, mode: PlantMode, schedule: &FaultSchedule) -> Self {
        let n = cfg.actuators.len().min(wire::MAX_ACTUATORS);
        let actuators: Vec<Actuator> = cfg
            .actuators
            .iter()
            .take(n)
            .enumerate()
            .map(|(i, a)| {
                Actuator::new(
                    a,
                    &cfg.server,
                    a.mode_or(mode),
                    &schedule.for_actuator(&a.name, i, n),
                )
            })
            .collect();
        let tick_s = cfg.tick_s();
        let tick_ns = (tick_s * 1e9).round() as u64;
        let any_shadow = actuators.iter().any(|a| a.mode() == PlantMode::Shadow);
        let mut description = PlantDescription {
            count: n as u32,
            tick_ns,
            ..PlantDescription::default()
        };
        for (d, a) in description.actuators.iter_mut().zip(&actuators) {
            // names are checked at load (at most ACTUATOR_NAME_BYTES): this always fits
            let _ = d.set_name(a.name());
            d.valve_kind = a.valve_kind();
            (d.hydraulics_kind, d.mechanics_kind) = a.kind_codes();
            d.mode = match a.mode() {
                PlantMode::Simplified => wire::MODE_SIMPLIFIED,
                PlantMode::Reference => wire::MODE_REFERENCE,
                PlantMode::Shadow => wire::MODE_SHADOW,
            };
        }
        let mut feedback = FeedbackFrame::default();
        feedback.header.count = n as u32;
        let shadow = any_shadow.then(|| ShadowFrame {
            count: n as u32,
            shadow_mask: actuators
                .iter()
                .enumerate()
                .filter(|(_, a)| a.mode() == PlantMode::Shadow)
                .fold(0u64, |m, (i, _)| m | (1 << i)),
            ..ShadowFrame::default()
        });
        let (bank, lanes) = plan_bank(cfg, &actuators);
        Engine {
            names: actuators.iter().map(|a| a.name().to_string()).collect(),
            actuators,
            bank,
            lanes,
            mode,
            tick_ns,
            tick: 0,
            deadline_misses: 0,
            on_model_invalid: cfg.server.rt.on_model_invalid,
            invalid: None,
            last_sequence: (0, 0),
            outcome: TickOutcome {
                received: Received::Nothing,
                feedback,
                shadow,
                actuators: vec![ActuatorOutcome::default(); n],
            },
            description,
        }
    }

    /// The same engine with every actuator stepped alone (no bank): the reference the bank is
    /// tested against, and the scalar side of the benchmarks.
    pub fn unbanked(mut self) -> Self {
        self.bank = None;
        self.lanes.fill(None);
        self
    }

    /// Actuators whose models a bank steps together (0: every actuator steps alone).
    pub fn banked_actuators(&self) -> usize {
        self.bank.as_ref().map_or(0, |b| b.actuators.len())
    }

    /// Whether the bank's pass reads its constants once per run of lanes that share them
    /// (`SimplifiedBank::uses_shared_constants`; `false` without a bank).
    pub fn bank_shares_constants(&self) -> bool {
        self.bank
            .as_ref()
            .is_some_and(|b| b.bank.uses_shared_constants())
    }

    /// The first invalid model state of the run (latched), if any.
    pub fn model_invalid(&self) -> Option<ModelInvalid> {
        self.invalid.map(|(_, e)| e)
    }

    /// The actuator whose model went invalid first, if any (its index).
    pub fn model_invalid_actuator(&self) -> Option<usize> {
        self.invalid.map(|(i, _)| i)
    }

    /// Whether the loop must stop: a model went invalid and `rt.on_model_invalid` is `halt`.
    pub fn halt_requested(&self) -> bool {
        self.invalid.is_some() && self.on_model_invalid == ModelInvalidAction::Halt
    }

    /// Swaps in new fault injectors (one per actuator, built off the real-time thread) at this
    /// tick boundary; afterwards `next` holds the old ones, to be dropped off the real-time
    /// thread too. Injectors for more actuators than the plant has are left in `next`.
    pub fn swap_faults(&mut self, next: &mut FaultInjectors) {
        for (a, n) in self.actuators.iter_mut().zip(next.per_actuator.iter_mut()) {
            a.swap_faults(n);
        }
    }

    /// The fault injector in force for actuator `i`.
    pub fn faults(&self, i: usize) -> &FaultInjector {
        self.actuators[i].faults()
    }

    /// The mode the plant was started in (the mode of every actuator without its own).
    pub fn mode(&self) -> PlantMode {
        self.mode
    }

    /// Whether any actuator runs in shadow mode (the shadow service is published).
    pub fn has_shadow(&self) -> bool {
        self.outcome.shadow.is_some()
    }

    /// The tick period, ns.
    pub fn tick_ns(&self) -> u64 {
        self.tick_ns
    }

    /// Ticks executed so far (the index of the next tick).
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Actuators in the plant.
    pub fn actuator_count(&self) -> usize {
        self.actuators.len()
    }

    /// The actuators' names, in the plant's order.
    pub fn actuator_names(&self) -> &[String] {
        &self.names
    }

    /// The plant's description (names, kinds, modes), as published on `<prefix>/description`.
    pub fn description(&self) -> PlantDescription {
        self.description
    }

    /// The counters, summed over the actuators.
    pub fn counters(&self) -> EngineCounters {
        let mut c = EngineCounters::default();
        for a in &self.actuators {
            let k = a.counters();
            c.commands_applied += k.commands_applied;
            c.commands_rejected += k.commands_rejected;
            c.watchdog_trips += k.watchdog_trips;
            c.models_invalid += k.models_invalid;
        }
        c
    }

    /// The counters of actuator `i`.
    pub fn actuator_counters(&self, i: usize) -> ActuatorCounters {
        self.actuators[i].counters()
    }

    /// Whether any actuator's watchdog is tripped.
    pub fn stale(&self) -> bool {
        self.actuators.iter().any(Actuator::stale)
    }

    /// Whether actuator `i`'s watchdog is tripped.
    pub fn actuator_stale(&self, i: usize) -> bool {
        self.actuators[i].stale()
    }

    /// Checks a sample as a whole: its version and its entry count (`Ok(count)`).
    pub fn validate_sample(&self, c: &CommandFrame) -> Result<usize, Rejection> {
        if c.header.version != wire::ABI_VERSION {
            return Err(Rejection::Version);
        }
        let n = c.header.count as usize;
        if n > self.actuators.len() {
            return Err(Rejection::Count);
        }
        Ok(n)
    }

    /// Checks one entry against actuator `i`'s valve kind and the limits.
    pub fn validate_entry(&self, i: usize, e: &CommandEntry) -> Result<(), Rejection> {
        self.actuators[i].validate(e)
    }

    /// Checks a sample and every entry in it: the first rejection found, if any.
    pub fn validate(&self, c: &CommandFrame) -> Result<(), Rejection> {
        let n = self.validate_sample(c)?;
        for (i, e) in c.entries[..n].iter().enumerate() {
            self.validate_entry(i, e)?;
        }
        Ok(())
    }

    /// The watchdog timeout in plant ticks.
    pub fn watchdog_timeout_ticks(&self) -> u64 {
        self.actuators[0].watchdog_timeout_ticks()
    }

    /// Runs one tick with the newest command sample received since the last one (if any).
    /// `overrun`: this tick follows missed deadlines (flagged in the feedback header).
    /// Allocates nothing: the outcome lives in the engine and is overwritten by the next tick.
    pub fn tick(&mut self, command: Option<&CommandFrame>, overrun: bool) -> &TickOutcome {
        let sample = command.map(|c| (c, self.validate_sample(c)));
        let tick = self.tick;
        let out = &mut self.outcome;
        let mut received = match sample {
            None => Received::Nothing,
            Some((_, Err(r))) => Received::Rejected(r),
            Some((_, Ok(_))) => Received::Applied,
        };
        let mut any_applied = false;
        let mut status = 0u32;
        for (i, a) in self.actuators.iter_mut().enumerate() {
            let input = match sample {
                None => EntryInput::Nothing,
                Some((_, Err(r))) => EntryInput::SampleRejected(r),
                Some((c, Ok(n))) if i < n => EntryInput::Entry(&c.entries[i]),
                Some(_) => EntryInput::Nothing,
            };
            a.begin_tick(tick, input);
            match (self.lanes[i], self.bank.as_mut()) {
                (Some(lane), Some(b)) => {
                    let (inputs, faults) = a.pending();
                    b.bank.set_inputs(lane, inputs);
                    let version = a.faults_version();
                    if b.faults_taken[lane] != version {
                        b.bank.set_faults(lane, faults);
                        b.faults_taken[lane] = version;
                    }
                }
                _ => a.step_models(tick),
            }
        }
        if let Some(b) = self.bank.as_mut() {
            b.bank.step(b.tick_s);
            for (lane, &i) in b.actuators.iter().enumerate() {
                self.actuators[i].accept_plant_outputs(tick, b.bank.outputs(lane));
            }
        }
        for (i, a) in self.actuators.iter_mut().enumerate() {
            let shadow = out.shadow.as_mut().map(|s| &mut s.entries[i]);
            let step = a.finish_tick(tick, &mut out.feedback.entries[i], shadow);
            let r = step.received.unwrap_or(Received::Nothing);
            match r {
                Received::Applied => any_applied = true,
                Received::Rejected(_) if received == Received::Applied => received = r,
                _ => {}
            }
            // field by field: the whole outcome (144 bytes) is copied by a call to memcpy,
            // its parts inline
            let o = &mut out.actuators[i];
            o.received = r;
            o.inputs = step.inputs;
            o.truth = step.truth;
            status |= out.feedback.entries[i].status;
            if self.invalid.is_none() {
                if let Some(e) = a.model_invalid() {
                    self.invalid = Some((i, e));
                }
            }
        }
        if let (true, Some((c, _))) = (any_applied, sample) {
            self.last_sequence = (c.header.sequence, c.header.send_time_ns);
        }
        if overrun {
            status |= wire::FB_OVERRUN;
        }
        let h = &mut out.feedback.header;
        h.version = wire::ABI_VERSION;
        h.status = status;
        h.tick = tick;
        h.sim_time_ns = (tick + 1) * self.tick_ns;
        h.publish_time_ns = 0;
        h.command_sequence = self.last_sequence.0;
        h.command_send_time_ns = self.last_sequence.1;
        h.deadline_misses = self.deadline_misses;
        h.count = self.actuators.len() as u32;
        if let Some(s) = out.shadow.as_mut() {
            s.tick = tick;
        }
        out.received = received;
        self.tick += 1;
        &self.outcome
    }

    /// Stamps the last tick's feedback with its publish time (the loop does, just before
    /// publishing it from [`Engine::outcome`]).
    #[inline]
    pub fn stamp_publish_time(&mut self, t_ns: u64) {
        self.outcome.feedback.header.publish_time_ns = t_ns;
    }

    /// The outcome of the last tick (before the first: all zero, nothing received).
    pub fn outcome(&self) -> &TickOutcome {
        &self.outcome
    }
}

/// The bank for the actuators of `cfg` (built as `actuators`) that run the simplified model in
/// simplified mode and fit a [`SimplifiedBank`], if there are at least
/// [`BANK_MIN_ACTUATORS`]; each lane starts in its actuator's initial state.
fn plan_bank(cfg: &HilConfig, actuators: &[Actuator]) -> (Option<EngineBank>, Vec<Option<usize>>) {
    let mut lanes = vec![None; actuators.len()];
    let members: Vec<usize> = actuators
        .iter()
        .enumerate()
        .filter(|(i, a)| {
            let p = &cfg.actuators[*i].params;
            // one step for the whole bank: the plant's tick
            a.mode() == PlantMode::Simplified
                && bank::eligible(p).is_ok()
                && p.tick_s.to_bits() == cfg.tick_s().to_bits()
        })
        .map(|(i, _)| i)
        .collect();
    if members.len() < BANK_MIN_ACTUATORS {
        return (None, lanes);
    }
    let params: Vec<Params> = members
        .iter()
        .map(|&i| cfg.actuators[i].params.clone())
        .collect();
    // every member is eligible: the bank builds
    let Ok(mut b) = SimplifiedBank::new(&params) else {
        return (None, lanes);
    };
    for (lane, &i) in members.iter().enumerate() {
        let a = &cfg.actuators[i];
        let init = InitialState::at(a.initial_position_m);
        b.reset(lane, &init, &PlantInputs::at_rest(&a.params));
        lanes[i] = Some(lane);
    }
    let bank = EngineBank {
        bank: b,
        tick_s: params[0].tick_s,
        faults_taken: vec![u64::MAX; members.len()],
        actuators: members,
    };
    (Some(bank), lanes)
}

/// Share of the period the model step may take ([`check_step_budget`]); the rest is for
/// receiving, publishing and wake-up jitter.
pub const STEP_BUDGET_FRACTION: f64 = 0.5;

/// A plant whose actuators cannot step one tick within the budget.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.line())]
pub struct StepBudgetError {
    /// The mode of the costliest actuator.
    pub mode: PlantMode,
    /// The costliest actuator's reference step, s.
    pub reference_dt_s: f64,
    /// The configured tick, s.
    pub tick_s: f64,
    /// The costliest actuator's reference substeps per tick.
    pub substeps: u64,
    /// Measured cost of one tick of the whole plant (the sum of each actuator's fastest), us.
    pub tick_us: f64,
    /// The budget, us.
    pub budget_us: f64,
    /// A reference step for the costliest actuator that would make the plant fit (with the
    /// same per-substep cost), s.
    pub suggest: f64,
    /// Each actuator's name and measured cost, us, in the plant's order.
    pub costs: Vec<(String, f64)>,
    /// The index of the costliest actuator in `costs`.
    pub costliest: usize,
    /// `Some(max_steps_per_tick)` when the costliest actuator's stiff model runs `ros4`,
    /// whose steps come from `[simulation.ros4]`, not from `reference_dt_s`.
    pub ros4_max_steps: Option<u32>,
}

impl StepBudgetError {
    fn line(&self) -> String {
        if let Some(n) = self.ros4_max_steps {
            return self.ros4_line(n);
        }
        let pct = STEP_BUDGET_FRACTION * 100.0;
        if self.costs.len() == 1 {
            return format!(
                "simulation.reference_dt_s = {:e}: one {} tick takes {:.0} us ({} reference substeps, measured at start-up), more than its budget of {:.0} us ({pct:.0}% of simulation.tick_s = {:e}); raise simulation.reference_dt_s to at least {:.1e}",
                self.reference_dt_s,
                self.mode.as_str(),
                self.tick_us,
                self.substeps,
                self.budget_us,
                self.tick_s,
                self.suggest
            );
        }
        format!(
            "actuator.{}.simulation.reference_dt_s = {:e}: one tick of the plant's {} actuators takes {:.0} us ({}; measured at start-up), more than its budget of {:.0} us ({pct:.0}% of simulation.tick_s = {:e}); raise actuator.{}.simulation.reference_dt_s to at least {:.1e}, or split the plant",
            self.costs[self.costliest].0,
            self.reference_dt_s,
            self.costs.len(),
            self.tick_us,
            self.each_cost(),
            self.budget_us,
            self.tick_s,
            self.costs[self.costliest].0,
            self.suggest
        )
    }

    /// The line when the costliest actuator runs `ros4`: its key is the step cap.
    fn ros4_line(&self, n: u32) -> String {
        let pct = STEP_BUDGET_FRACTION * 100.0;
        let key = if self.costs.len() == 1 {
            "simulation.ros4.max_steps_per_tick".to_string()
        } else {
            format!(
                "actuator.{}.simulation.ros4.max_steps_per_tick",
                self.costs[self.costliest].0
            )
        };
        format!(
            "{key} = {n}: one {} tick of the plant's {} actuator(s) takes {:.0} us ({}; measured at start-up), more than its budget of {:.0} us ({pct:.0}% of simulation.tick_s = {:e}); lower {key} or loosen simulation.ros4's tolerances, or split the plant",
            self.mode.as_str(),
            self.costs.len(),
            self.tick_us,
            self.each_cost(),
            self.budget_us,
            self.tick_s,
        )
    }

    /// Every actuator's measured cost, `name 12.3 us, ...`.
    fn each_cost(&self) -> String {
        let each: Vec<String> = self
            .costs
            .iter()
            .map(|(n, us)| format!("{n} {us:.1} us"))
            .collect();
        each.join(", ")
    }
}

/// Start-up check of the plant's step cost: measures a few ticks of each actuator alone
/// (a scratch one-actuator engine, off the real-time thread, before anything is opened) and
/// refuses the plant when the sum of their fastest ticks takes more than
/// [`STEP_BUDGET_FRACTION`] of the period. Returns that sum, ns. Every actuator is measured,
/// whatever its mode (a simplified one costs well under a microsecond: 64 of them are measured
/// in about a millisecond).
pub fn check_step_budget(cfg: &HilConfig, mode: PlantMode) -> Result<u64, StepBudgetError> {
    let mut costs = Vec::with_capacity(cfg.actuators.len());
    let mut total = 0u64;
    for (i, a) in cfg.actuators.iter().enumerate() {
        let one = cfg.single(i);
        let mut cmd = CommandFrame::default();
        cmd.header.count = 1;
        cmd.entries[0].current_ma = 0.5 * a.params.valve_i_max_ma;
        let fastest = time_ticks(&Engine::new(&one, a.mode_or(mode)), Some(&cmd), 2, 8)[0];
        total += fastest;
        costs.push(fastest);
    }
    let tick_s = cfg.tick_s();
    let budget_ns = STEP_BUDGET_FRACTION * tick_s * 1e9;
    if total as f64 <= budget_ns {
        return Ok(total);
    }
    let (costliest, &worst) = costs
        .iter()
        .enumerate()
        .max_by_key(|(_, c)| **c)
        .unwrap_or((0, &total));
    let p = &cfg.actuators[costliest].params;
    let substeps = (p.tick_s / p.reference_dt_s).round().max(1.0) as u64;
    let stiff = cfg.actuators[costliest].mode_or(mode) != PlantMode::Simplified;
    let ros4_max_steps = (stiff && p.integrator == crate::model::Integrator::Ros4)
        .then_some(p.ros4.max_steps_per_tick);
    // the costliest actuator must shrink by what the plant is over the budget
    let others = (total - worst) as f64;
    let room = (budget_ns - others).max(1.0);
    Err(StepBudgetError {
        mode: cfg.actuators[costliest].mode_or(mode),
        reference_dt_s: p.reference_dt_s,
        tick_s,
        substeps,
        tick_us: total as f64 / 1e3,
        budget_us: budget_ns / 1e3,
        suggest: p.reference_dt_s * worst as f64 / room,
        costs: cfg
            .actuators
            .iter()
            .zip(&costs)
            .map(|(a, c)| (a.name.clone(), *c as f64 / 1e3))
            .collect(),
        costliest,
        ros4_max_steps,
    })
}

/// Times `samples` ticks of a copy of `engine` (off the real-time thread; `engine` itself is
/// not advanced), each with `command`, after `warm_up` untimed ticks: the durations sorted
/// from fastest to slowest, ns (at least one sample, each at least 1 ns). The one timing of
/// a model step that start-up uses, for the budget check and for the catch-up bound.
pub fn time_ticks(
    engine: &Engine,
    command: Option<&CommandFrame>,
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
