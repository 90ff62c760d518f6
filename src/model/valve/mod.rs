//! The valve stage: turns the actuator's command into metering-land openings.
//!
//! Interface (what the hydraulics sees): a signed flow number `Fn`, m^3/s/sqrt(Pa), of the two
//! metering lands, `Q = Fn * flow_sqrt(dp)` across each ([`super::orifice`]). `Fn > 0` opens
//! supply to head and rod to return (extend), `Fn < 0` the reverse, `0` closes both. The
//! stage owns its own state (for [`proportional`], the current lag) and advances it over one
//! step of the caller's integrator with the command held; it reports `Fn` at the times the
//! integrator evaluates the hydraulics (the step's start for forward Euler, start, middle and
//! end for RK4, the end for the simplified model's tick).
//!
//! Kinds: [`ValveKind`] names them in the configuration (`[valve] kind = "..."`, default
//! `"proportional"`), [`ValveStage`] holds one. Adding a kind touches only this folder (a
//! file for the kind, a variant in [`ValveKind`] and in [`ValveStage`] with its match arms)
//! and the docs (docs/configuration.md "Actuator parts"): the models, the engine, IPC, the
//! recorder and replay hold a [`ValveStage`] and never match on the kind.

pub mod flapper_nozzle;
pub mod on_off;
pub mod proportional;

use serde::{Deserialize, Serialize};

use self::flapper_nozzle::FlapperNozzleValve;
use self::proportional::ProportionalValve;
use super::{Params, PlantFaults};

/// A kind of valve stage, as named by `[valve] kind` in a parameter file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValveKind {
    /// Proportional servovalve: second-order current lag, dead band, saturation, null bias,
    /// flow number ([`proportional`]).
    #[default]
    Proportional,
    /// Two-stage flapper-nozzle servovalve (seed 004): torque motor with hysteresis, flapper,
    /// spool with mechanical feedback and Borello friction ([`flapper_nozzle`]).
    FlapperNozzle,
    /// Two on/off poppet valves (delay and ramp), raw bits or an in-plant PWM driver
    /// ([`on_off`], seed 003).
    OnOffPair,
}

impl ValveKind {
    /// Every kind, in the order of their configuration names.
    pub const ALL: [ValveKind; 3] = [
        ValveKind::Proportional,
        ValveKind::FlapperNozzle,
        ValveKind::OnOffPair,
    ];

    /// The name used in configuration files.
    pub fn as_str(self) -> &'static str {
        match self {
            ValveKind::Proportional => "proportional",
            ValveKind::FlapperNozzle => "flapper_nozzle",
            ValveKind::OnOffPair => "on_off_pair",
        }
    }

    /// The code of this kind in the ABI (`ActuatorDescription.valve_kind`, recording headers):
    /// the one place a kind maps to its wire code, so the engine, IPC, recorder and replay
    /// never match on the kind.
    pub const fn code(self) -> u32 {
        match self {
            ValveKind::Proportional => crate::wire::VALVE_PROPORTIONAL,
            ValveKind::FlapperNozzle => crate::wire::VALVE_FLAPPER_NOZZLE,
            ValveKind::OnOffPair => crate::wire::VALVE_ON_OFF_PAIR,
        }
    }

    /// The command entry flags beyond the pressure overrides that this kind takes
    /// (`CMD_VALVE_BITS`, `CMD_PWM`); an entry with any other such flag is rejected for it.
    pub const fn command_flags(self) -> u32 {
        match self {
            ValveKind::Proportional => 0,
            ValveKind::FlapperNozzle => 0,
            ValveKind::OnOffPair => crate::wire::CMD_VALVE_BITS | crate::wire::CMD_PWM,
        }
    }

    /// The kind whose [`ValveKind::code`] is `code` (`None`: a code this build does not know).
    pub fn from_code(code: u32) -> Option<ValveKind> {
        ValveKind::ALL.into_iter().find(|k| k.code() == code)
    }
}

/// One valve stage of any kind, stepped in place by the models.
#[derive(Debug, Clone)]
pub enum ValveStage {
    /// A proportional servovalve.
    Proportional(ProportionalValve),
    /// A flapper-nozzle servovalve.
    FlapperNozzle(FlapperNozzleValve),
}

impl ValveStage {
    /// The stage of `p.valve_kind` at rest, discretised for steps of `h_s`.
    pub fn new(p: &Params, h_s: f64) -> Self {
        match p.valve_kind {
            ValveKind::FlapperNozzle => ValveStage::FlapperNozzle(FlapperNozzleValve::new(p, h_s)),
            // an on/off pair does not fit this interface (no flow number): its actuator is its
            // own assembly (`AnyPlant::OnOff`) and never builds a `ValveStage`
            ValveKind::Proportional | ValveKind::OnOffPair => {
                ValveStage::Proportional(ProportionalValve::new(p, h_s))
            }
        }
    }

    /// Its kind.
    pub fn kind(&self) -> ValveKind {
        match self {
            ValveStage::Proportional(_) => ValveKind::Proportional,
            ValveStage::FlapperNozzle(_) => ValveKind::FlapperNozzle,
        }
    }

    /// Prepares the stage for steps of `h_s` (does nothing if it has that step).
    #[inline(always)]
    pub fn set_step(&mut self, h_s: f64) {
        match self {
            ValveStage::Proportional(v) => v.set_step(h_s),
            ValveStage::FlapperNozzle(v) => v.set_step(h_s),
        }
    }

    /// Prepares the stage for the reference model's steps of `h_s`: as
    /// [`ValveStage::set_step`], but a flapper-nozzle stage runs its full form at substeps
    /// whatever its `tick_form` (the simplified model's choice at the tick).
    #[inline(always)]
    pub fn set_step_full(&mut self, h_s: f64) {
        match self {
            ValveStage::Proportional(v) => v.set_step(h_s),
            ValveStage::FlapperNozzle(v) => v.set_step_full(h_s),
        }
    }

    /// Back to rest (closed, no lagged current).
    pub fn reset(&mut self) {
        match self {
            ValveStage::Proportional(v) => v.reset(),
            ValveStage::FlapperNozzle(v) => v.reset(),
        }
    }

    /// The command as the stage sees it for a step (faults applied), mA: reported as
    /// `PlantOutputs::current_cmd_ma`.
    #[inline(always)]
    pub fn command_ma(&self, current_ma: f64, faults: &PlantFaults) -> f64 {
        match self {
            ValveStage::Proportional(v) => v.command_ma(current_ma, faults),
            ValveStage::FlapperNozzle(v) => v.command_ma(current_ma, faults),
        }
    }

    /// The stage's internal current (the lagged current), mA: reported as
    /// `PlantOutputs::lagged_current_ma`.
    #[inline(always)]
    pub fn lagged_current_ma(&self) -> f64 {
        match self {
            ValveStage::Proportional(v) => v.lagged_current_ma(),
            ValveStage::FlapperNozzle(v) => v.effective_current_ma(),
        }
    }

    /// The flow number now, m^3/s/sqrt(Pa).
    #[inline(always)]
    pub fn flow_number(&self, faults: &PlantFaults) -> f64 {
        match self {
            ValveStage::Proportional(v) => v.flow_number(faults.valve_gain_factor),
            ValveStage::FlapperNozzle(v) => v.flow_number(faults),
        }
    }

    /// The stage's openings now, signed fractions of full (`PlantOutputs::valve_opening_1`
    /// and `_2`): the proportional valve's effective current over its saturation current,
    /// and 0; the flapper-nozzle valve's spool over its travel and flapper over its travel.
    #[inline(always)]
    pub fn openings(&self) -> [f64; 2] {
        match self {
            ValveStage::Proportional(v) => [v.opening(), 0.0],
            ValveStage::FlapperNozzle(v) => v.openings(),
        }
    }

    /// One step with the command `cmd` (from [`ValveStage::command_ma`]) held; the flow number
    /// at its end.
    #[inline(always)]
    pub fn advance(&mut self, cmd: f64, faults: &PlantFaults) -> f64 {
        match self {
            ValveStage::Proportional(v) => v.advance(cmd, faults.valve_gain_factor),
            ValveStage::FlapperNozzle(v) => v.advance(cmd, faults),
        }
    }

    /// As [`ValveStage::advance`], and the openings after the step ([`ValveStage::openings`]):
    /// the simplified model's tick, which the proportional stage runs with its dead band and
    /// saturation applied once for both.
    #[inline(always)]
    pub fn advance_with_openings(&mut self, cmd: f64, faults: &PlantFaults) -> (f64, [f64; 2]) {
        match self {
            ValveStage::Proportional(v) => {
                let (fnum, opening) = v.advance_with_opening(cmd, faults.valve_gain_factor);
                (fnum, [opening, 0.0])
            }
            ValveStage::FlapperNozzle(v) => (v.advance(cmd, faults), v.openings()),
        }
    }

    /// One step with `cmd` held; the flow numbers at its start, middle and end.
    #[inline(always)]
    pub fn advance_with_midpoint(&mut self, cmd: f64, faults: &PlantFaults) -> [f64; 3] {
        match self {
            ValveStage::Proportional(v) => v.advance_with_midpoint(cmd, faults.valve_gain_factor),
            ValveStage::FlapperNozzle(v) => v.advance_with_midpoint(cmd, faults),
        }
    }

    /// One step with `cmd` held; the flow number at its start.
    #[inline(always)]
    pub fn advance_from_start(&mut self, cmd: f64, faults: &PlantFaults) -> f64 {
        match self {
            ValveStage::Proportional(v) => v.advance_from_start(cmd, faults.valve_gain_factor),
            ValveStage::FlapperNozzle(v) => v.advance_from_start(cmd, faults),
        }
    }
}
