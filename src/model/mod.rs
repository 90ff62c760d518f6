//! The plant models. PURE: no clock, files, threads, locks, IPC or allocation in `step()`.
//!
//! Both models implement [`Plant`] and return the same [`PlantOutputs`], so every caller (the
//! offline tools, the real-time loop, replay) drives them the same way.
//!
//! An actuator is composed of parts, one folder each, with small interfaces:
//!
//! ```text
//! command -> valve stage -> flow number -> hydraulics -> force -> mechanics -> x, v -> sensors
//!                                            <-- x, v (volumes, piston flow) --
//! ```
//!
//! * [`valve`]: the valve stage, command to metering-land openings (a flow number); kinds
//!   selected by `[valve] kind` ([`ValveKind`]): `proportional`.
//! * [`hydraulics`]: the chambers; `algebraic` (pressures solved at the tick) or `stiff`
//!   (chamber pressure ODEs at substeps).
//! * [`lines`]: the `moc_lines` hydraulics (seed 000): supply, head and rod lines on
//!   method-of-characteristics grids between the valve stage and lumped chambers, stepped with
//!   the piston at substeps ([`lines::LinesModel`], chosen by [`AnyPlant::new`] whenever the
//!   parameters have `[lines]`).
//! * [`mechanics`]: the rigid piston (mass, hybrid stick-slip friction, inelastic end stops,
//!   external load).
//! * [`sensors`]: the LVDT and the pressure transducers, and the sensor faults they suffer
//!   (applied by [`crate::faults::FaultInjector`]).
//!
//! [`SimplifiedModel`] is the proportional valve, the algebraic hydraulics and the massless
//! piston composed at the tick; [`ReferenceModel`] is the proportional valve, the stiff
//! hydraulics and the rigid piston stepped as one ODE.
//!
//! How the parts couple: ONE ODE PER ACTUATOR, assembled from the parts. Each part with
//! continuous state owns a fixed slice of one fixed-size state vector ([`ode::StateVec`]) and
//! gives the derivatives of that slice; one integrator (RK4, forward Euler, or the linearly
//! implicit [`rosenbrock`] method for the stiff model) steps the whole actuator. Hydraulics
//! and mechanics are coupled both ways (pressure makes force; velocity and position make
//! piston flow and chamber volume) on the time scale of the liquid spring,
//! so splitting them across separately stepped components would lose accuracy or need an
//! iteration; one vector keeps today's stiff model exactly (the same operations in the same
//! order: `tests/model_parts_golden.rs` checks the bits) with no cost per substep. The valve
//! lag is linear with a held command, so it is propagated exactly and reports its flow
//! number at the integrator's stage times. Lines long enough to carry pressure waves (the
//! method-of-characteristics lines of seed 000) are to join as transmission-line (TLM)
//! components at the hydraulic ports: their physical delay decouples the two sides, so a line
//! exchanges pressure and flow with this ODE once per substep without a global iteration.
//!
//! The remaining files: [`params`] (the typed parameters), [`orifice`] (the shared orifice
//! law), [`ode`] (the state vector and integrator steps), [`rosenbrock`] (the `ros4`
//! method), [`validity`] (bounds checks), [`simplified`] and [`reference`](mod@reference) (the two
//! assemblies), [`bank`] (many simplified actuators stepped together in a structure-of-arrays
//! layout, with the scalar model's bits).
//!
//! No printing here (the models are pure), on top of the library's lints (`src/lib.rs`).
#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod bank;
pub mod ehsv_thesis;
pub mod hydraulics;
pub mod lines;
pub mod mechanics;
pub mod ode;
pub mod onoff;
pub mod orifice;
pub mod params;
pub mod reference;
pub mod rosenbrock;
pub mod rudder;
pub mod sensors;
pub mod simplified;
pub mod validity;
pub mod valve;
pub mod version;

pub use params::{FrictionCompensation, Integrator, Params, PumpCurve, Ros4Settings};
pub use reference::ReferenceModel;
pub use simplified::SimplifiedModel;
pub use validity::{ModelInvalid, StateVar, ValidityCheck};
pub use valve::proportional::{LagDiscretisation, ValveParams};
pub use valve::{ValveKind, ValveStage};

use serde::{Deserialize, Serialize};

/// The inputs of one step: held constant over it (zero-order hold).
///
/// Every valve kind reads the fields it is driven by and ignores the others (a proportional
/// valve the current, an on/off pair the bits or the PWM descriptor, a lever-closed servo the
/// lever input). The recorder keeps the four fields every kind has as
/// [`crate::telemetry::AppliedInputs`]; the rest is re-derived on replay from the recorded
/// command entries.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantInputs {
    /// Commanded torque-motor current Ic, mA (positive extends).
    pub current_ma: f64,
    /// External load L, N (positive opposes extension).
    pub load_n: f64,
    /// Supply (servo) pressure Ps, Pa absolute.
    pub supply_pa: f64,
    /// Return (low-pressure line) pressure PL, Pa absolute.
    pub return_pa: f64,
    /// On/off valve command bits (valve kinds with on/off valves, when `pwm` is `None`):
    /// bit 0 valve 1, bit 1 valve 2, as `CommandEntry::valve_bits`.
    pub valve_bits: u32,
    /// In-plant PWM descriptor (valve kinds with on/off valves); `None`: raw bits.
    pub pwm: Option<PwmCommand>,
    /// Input-lever displacement xi, m (actuators whose loop is closed by a lever linkage;
    /// 0 elsewhere).
    pub lever_input_m: f64,
}

/// A PWM descriptor as the plant's valve driver receives it: the plant places the edges
/// itself, at substep resolution.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PwmCommand {
    /// Duty, 0..=1.
    pub duty: f64,
    /// PWM frequency, Hz (> 0).
    pub hz: f64,
    /// +1 pulses valve 1, -1 valve 2, 0 neither; `crate::wire::PWM_FLOAT` both on.
    pub direction: i32,
    /// Phase, a fraction of a period in 0..1: the grid's first boundary is delayed by
    /// `phase / hz` from the tick the descriptor takes effect (0: at once).
    pub phase: f64,
}

impl PlantInputs {
    /// No current, no load, the configured supply and return pressures.
    pub fn at_rest(p: &Params) -> Self {
        PlantInputs {
            current_ma: 0.0,
            load_n: 0.0,
            supply_pa: p.supply_pa,
            return_pa: p.return_pa,
            ..PlantInputs::default()
        }
    }
}

/// Plant-side faults, applied inside the physics (sensor faults live outside the models).
///
/// The default is a healthy plant. Every field is an offset or factor on the configured value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantFaults {
    /// Extra cross-piston leakage, m^3/(s Pa), added to `leak_internal_m3_s_pa`.
    pub extra_leak_internal_m3_s_pa: f64,
    /// Extra external leakage per chamber, m^3/(s Pa), added to `leak_external_m3_s_pa`.
    pub extra_leak_external_m3_s_pa: f64,
    /// Valve gain factor, `1 - k_clog` (1 = healthy).
    pub valve_gain_factor: f64,
    /// Extra null bias, mA, added to the configured bias.
    pub extra_null_bias_ma: f64,
    /// Friction factor on viscous, Coulomb and breakaway friction (1 = healthy).
    pub friction_factor: f64,
    /// Supply pressure drop, Pa, subtracted from the supply input (never below return).
    pub supply_drop_pa: f64,
    /// Flapper-nozzle pilot contamination, added to `ehsv.k_intas` (0 = healthy; the sum is
    /// held within [0, 1]): lowers `GPF`, raising the spool's friction threshold.
    pub pilot_contamination: f64,
    /// Extra torque-motor hysteresis (play half-width), mA, added to `ehsv.hysteresis_ma`.
    pub extra_hysteresis_ma: f64,
    /// Extra torque-motor noise, mA rms, combined with `ehsv.noise_ma_rms` in quadrature.
    pub tm_noise_ma_rms: f64,
    /// Faults of on/off valves (seed 003).
    pub on_off: onoff::OnOffFaults,
}

impl Default for PlantFaults {
    fn default() -> Self {
        PlantFaults {
            extra_leak_internal_m3_s_pa: 0.0,
            extra_leak_external_m3_s_pa: 0.0,
            valve_gain_factor: 1.0,
            extra_null_bias_ma: 0.0,
            friction_factor: 1.0,
            supply_drop_pa: 0.0,
            pilot_contamination: 0.0,
            extra_hysteresis_ma: 0.0,
            tm_noise_ma_rms: 0.0,
            on_off: onoff::OnOffFaults::default(),
        }
    }
}

/// Everything a step produces. The same type for both models.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantOutputs {
    /// Piston position Xa, m (0 = fully retracted).
    pub position_m: f64,
    /// Piston velocity Va, m/s (positive extends).
    pub velocity_m_s: f64,
    /// Head-end pressure PH, Pa absolute.
    pub p_head_pa: f64,
    /// Rod-end pressure PR, Pa absolute.
    pub p_rod_pa: f64,
    /// Supply pressure Ps used in the step (after any supply fault), Pa absolute.
    pub supply_pa: f64,
    /// Return pressure PL used in the step, Pa absolute.
    pub return_pa: f64,
    /// External load applied, N.
    pub load_n: f64,
    /// Valve flow into the head end, m^3/s.
    pub q_head_m3_s: f64,
    /// Valve flow out of the rod end, m^3/s.
    pub q_rod_m3_s: f64,
    /// Cross-piston leakage from head to rod, m^3/s.
    pub q_leak_internal_m3_s: f64,
    /// Commanded current (plus null bias) fed to the lag, mA.
    pub current_cmd_ma: f64,
    /// Lagged current Il (before dead band and saturation), mA.
    pub lagged_current_ma: f64,
    /// Flow number Fn, m^3/s/sqrt(Pa).
    pub flow_number: f64,
    /// At the retracted stop (Xa = 0).
    pub at_retract_stop: bool,
    /// At the extended stop (Xa = Xmax).
    pub at_extend_stop: bool,
    /// A chamber pressure was held at `pressure_floor_pa` in this step (cavitation: the load
    /// pulls harder than the fluid can hold; feedback flag `FB_CAVITATION`).
    pub at_pressure_floor: bool,
    /// The valve stage's first opening, a signed fraction of full (-1..=1): the proportional
    /// valve's effective current over its saturation current; each kind documents its own
    /// ([`ValveStage::openings`]).
    pub valve_opening_1: f64,
    /// The valve stage's second opening (0 for kinds with one): e.g. the second poppet of an
    /// on/off pair.
    pub valve_opening_2: f64,
    /// Rod position relative to the cylinder body, m: equal to `position_m` unless the
    /// actuator's output is not the rod (a surface on a linkage).
    pub rod_position_m: f64,
}

impl PlantOutputs {
    /// Number of fields in [`PlantOutputs::field_bits`].
    pub const FIELDS: usize = 19;

    /// Every field as its bits: the floats in declaration order, then the three flags (as the
    /// bits of 0.0 or 1.0). The one field list for tests and tools that compare or hash
    /// outputs bit for bit.
    pub fn field_bits(&self) -> [u64; Self::FIELDS] {
        let flag = |b: bool| (b as u8 as f64).to_bits();
        [
            self.position_m.to_bits(),
            self.velocity_m_s.to_bits(),
            self.p_head_pa.to_bits(),
            self.p_rod_pa.to_bits(),
            self.supply_pa.to_bits(),
            self.return_pa.to_bits(),
            self.load_n.to_bits(),
            self.q_head_m3_s.to_bits(),
            self.q_rod_m3_s.to_bits(),
            self.q_leak_internal_m3_s.to_bits(),
            self.current_cmd_ma.to_bits(),
            self.lagged_current_ma.to_bits(),
            self.flow_number.to_bits(),
            self.valve_opening_1.to_bits(),
            self.valve_opening_2.to_bits(),
            self.rod_position_m.to_bits(),
            flag(self.at_retract_stop),
            flag(self.at_extend_stop),
            flag(self.at_pressure_floor),
        ]
    }
}

/// Initial state of a plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    /// Initial position, m.
    pub position_m: f64,
    /// Initial head pressure, Pa (reference model only; `None`: the simplified model's
    /// pressure at zero velocity, ambient force on the rod in the load, pressure floor applied).
    pub p_head_pa: Option<f64>,
    /// Initial rod pressure, Pa (as `p_head_pa`).
    pub p_rod_pa: Option<f64>,
}

impl InitialState {
    /// At rest at `position_m`, with the default (zero-velocity) chamber pressures.
    pub fn at(position_m: f64) -> Self {
        InitialState {
            position_m,
            p_head_pa: None,
            p_rod_pa: None,
        }
    }
}

/// One plant model: `step(inputs, dt) -> outputs`.
///
/// Implementations allocate nothing, read no clock and do no I/O in `step`; the same
/// parameters, initial state and inputs give the same bits.
pub trait Plant {
    /// Puts the plant at rest in `init`, with the valve lag at zero current. `inputs` are the
    /// first step's inputs (they set the default initial pressures).
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs);
    /// Advances the plant by `dt_s` seconds with `inputs` held constant.
    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs;
    /// The outputs of the last step (or of the reset state).
    fn outputs(&self) -> PlantOutputs;
    /// Sets the active plant faults from the next step on.
    fn set_faults(&mut self, faults: &PlantFaults);
}

/// Which model a caller wants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The simplified algebraic-pressure model (real-time default).
    Simplified,
    /// The stiff reference model (chamber pressure ODEs).
    Reference,
}

impl ModelKind {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Simplified => "simplified",
            ModelKind::Reference => "reference",
        }
    }
}

/// Either model behind one static type, for callers that choose at run time.
// Built once per run and stepped in place, never moved in a loop, so the size difference
// between the variants (the simplified model holds its `Params` inline) costs nothing; boxing
// it would add a pointer chase to every real-time tick.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyPlant {
    /// The simplified model.
    Simplified(SimplifiedModel),
    /// The reference model.
    Reference(Box<ReferenceModel>),
    /// The line model (`[lines]`: the `moc_lines` hydraulics, whatever the mode).
    Lines(Box<lines::LinesModel>),
    /// Thesis mode of the flapper-nozzle servovalve (seed 004), either form.
    EhsvThesis(Box<ehsv_thesis::ThesisModel>),
    /// The hydro-mechanical rudder servo of seed 001 (either form; `Params::rudder`).
    Rudder(Box<rudder::RudderPlant>),
    /// The on/off valve actuator (seed 003): one form, whatever the kind asked for.
    OnOff(Box<onoff::OnOffModel>),
}

impl AnyPlant {
    /// Builds the chosen model from validated parameters.
    pub fn new(kind: ModelKind, params: &Params) -> Self {
        if let Some(l) = &params.lines {
            return AnyPlant::Lines(Box::new(lines::LinesModel::new(params, l)));
        }
        if params.ehsv.is_some_and(|s| s.thesis.is_some()) {
            return AnyPlant::EhsvThesis(Box::new(ehsv_thesis::ThesisModel::new(kind, params)));
        }
        if let Some(r) = &params.rudder {
            return AnyPlant::Rudder(Box::new(rudder::RudderPlant::new(kind, params, r)));
        }
        if params.onoff.is_some() {
            return AnyPlant::OnOff(Box::new(onoff::OnOffModel::new(params)));
        }
        match kind {
            ModelKind::Simplified => AnyPlant::Simplified(SimplifiedModel::new(params)),
            ModelKind::Reference => AnyPlant::Reference(Box::new(ReferenceModel::new(params))),
        }
    }

    /// The ABI codes of the plant's hydraulics and mechanics kinds
    /// (`ActuatorDescription::hydraulics_kind`, `mechanics_kind`).
    pub fn kind_codes(&self) -> (u32, u32) {
        use crate::wire as w;
        match self {
            AnyPlant::Simplified(_) => (w::HYDRAULICS_ALGEBRAIC, w::MECHANICS_RIGID_PISTON),
            AnyPlant::Reference(_) => (w::HYDRAULICS_STIFF, w::MECHANICS_RIGID_PISTON),
            AnyPlant::Rudder(m) => match **m {
                rudder::RudderPlant::Simplified(_) => {
                    (w::HYDRAULICS_LT_ALGEBRAIC, w::MECHANICS_LINKAGE)
                }
                rudder::RudderPlant::Reference(_) => (w::HYDRAULICS_LT_STIFF, w::MECHANICS_LINKAGE),
            },
            AnyPlant::Lines(_) => (w::HYDRAULICS_MOC_LINES, w::MECHANICS_RIGID_PISTON),
            // the thesis's pressure law with an incompressible jack: algebraic in both forms
            AnyPlant::EhsvThesis(_) => (w::HYDRAULICS_ALGEBRAIC, w::MECHANICS_RIGID_PISTON),
            AnyPlant::OnOff(_) => (w::HYDRAULICS_ONE_CHAMBER, w::MECHANICS_KARNOPP_PISTON),
        }
    }
}

impl Plant for AnyPlant {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        match self {
            AnyPlant::Simplified(m) => m.reset(init, inputs),
            AnyPlant::Reference(m) => m.reset(init, inputs),
            AnyPlant::Lines(m) => m.reset(init, inputs),
            AnyPlant::EhsvThesis(m) => m.reset(init, inputs),
            AnyPlant::Rudder(m) => m.reset(init, inputs),
            AnyPlant::OnOff(m) => m.reset(init, inputs),
        }
    }
    #[inline]
    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        match self {
            AnyPlant::Simplified(m) => m.step(inputs, dt_s),
            AnyPlant::Reference(m) => m.step(inputs, dt_s),
            AnyPlant::Lines(m) => m.step(inputs, dt_s),
            AnyPlant::EhsvThesis(m) => m.step(inputs, dt_s),
            AnyPlant::Rudder(m) => m.step(inputs, dt_s),
            AnyPlant::OnOff(m) => m.step(inputs, dt_s),
        }
    }
    fn outputs(&self) -> PlantOutputs {
        match self {
            AnyPlant::Simplified(m) => m.outputs(),
            AnyPlant::Reference(m) => m.outputs(),
            AnyPlant::Lines(m) => m.outputs(),
            AnyPlant::EhsvThesis(m) => m.outputs(),
            AnyPlant::Rudder(m) => m.outputs(),
            AnyPlant::OnOff(m) => m.outputs(),
        }
    }
    fn set_faults(&mut self, faults: &PlantFaults) {
        match self {
            AnyPlant::Simplified(m) => m.set_faults(faults),
            AnyPlant::Reference(m) => m.set_faults(faults),
            AnyPlant::Lines(m) => m.set_faults(faults),
            AnyPlant::EhsvThesis(m) => m.set_faults(faults),
            AnyPlant::Rudder(m) => m.set_faults(faults),
            AnyPlant::OnOff(m) => m.set_faults(faults),
        }
    }
}

/// Sign with zero at zero (unlike `f64::signum`, which gives 1 for +0).
#[inline(always)]
pub(crate) fn sign0(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
