//! The hydro-mechanical rudder servo of seed 001 (spec
//! `/work/shared/design/seed-systems/001-rudder-servo.md`, docs/seed-rudder.md): a lever
//! linkage closes the loop inside the plant, a laminar/turbulent 4-way spool feeds a symmetric
//! cylinder whose body hangs on the structure and whose rod drives the surface.
//!
//! Parts: [`super::mechanics::linkage`] (the linkage and the three masses),
//! [`super::hydraulics::laminar_turbulent`] (the orifice and the chambers). Two forms:
//! * [`reference`](mod@reference): the eight ODEs of spec 2-3 (piston, body, surface, two pressures) with
//!   RK4 (or forward Euler) at `simulation.reference_dt_s` substeps;
//! * [`simplified`]: the algebraic 1 ms form of spec 4 (symmetric lands, `PL = F_load/Ap`).
//!
//! [`stability`] is the load-time small-signal check of spec 5.
//!
//! Outputs ([`PlantOutputs`]): `position_m` is the surface `xm` and `rod_position_m` the rod
//! stroke `xr`, both shifted by `stroke/2` to the actuator's usual frame (0 = rod fully
//! retracted, `stroke` = fully extended; the spec's neutral is `stroke/2`); `velocity_m_s`
//! the surface velocity; `p_head_pa` / `p_rod_pa` chambers 1 (extends) and 2;
//! `valve_opening_1` the spool `xv / xmax` (signed), `valve_opening_2` 0. The command is
//! `PlantInputs::lever_input_m` (`xi`, or the spool in test mode) and `load_n` the surface
//! load `F_ext`; `current_ma` is ignored.

pub mod reference;
pub mod simplified;
pub mod stability;

use serde::{Deserialize, Serialize};

use super::hydraulics::laminar_turbulent::BorutzkyOrifice;
use super::mechanics::linkage::{Linkage, ThreeMass};
use super::{InitialState, Params, Plant, PlantFaults, PlantInputs, PlantOutputs};

pub use reference::RudderReference;
pub use simplified::RudderSimplified;

/// How the valve land leakage is read from Table A.1 (spec 2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeakForm {
    /// `g_leak` in m^3/(s Pa) as the table's unit says (the default).
    #[default]
    Conductance,
    /// The text's `Gleak / nu` (implausibly large; selectable).
    OverNu,
}

impl LeakForm {
    /// The configuration name.
    pub fn as_str(self) -> &'static str {
        match self {
            LeakForm::Conductance => "conductance",
            LeakForm::OverNu => "over_nu",
        }
    }
}

/// The rudder servo's own parameters (`[rudder]`); the shared ones (pressures, `Ap` =
/// `cylinder.area_head_m2`, stroke, dead volume `cylinder.pipe_volume_m3`, fluid density and
/// bulk modulus, `Cli` = `leak.internal_m3_s_pa`, steps, integrator) come from [`Params`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RudderParams {
    /// The lever linkage.
    pub linkage: Linkage,
    /// The masses, friction and stops.
    pub mechanics: ThreeMass,
    /// Valve area gradient w, m (m^2 of opening per m of spool).
    pub area_gradient_m: f64,
    /// Discharge coefficient cturb, -.
    pub cturb: f64,
    /// Transition Reynolds number Rt, -.
    pub transition_reynolds: f64,
    /// Valve land leakage Gleak as configured (see `leak_form`).
    pub leak_coefficient: f64,
    /// How `leak_coefficient` is read.
    pub leak_form: LeakForm,
    /// Kinematic viscosity nu, m^2/s.
    pub kinematic_viscosity_m2_s: f64,
    /// The simplified model adds the quasi-static body and connection deflections (spec 4).
    pub simplified_compliance: bool,
}

impl RudderParams {
    /// The orifice law with the fluid density of `p`.
    pub fn orifice(&self, p: &Params) -> BorutzkyOrifice {
        BorutzkyOrifice::new(
            self.cturb,
            self.area_gradient_m,
            self.transition_reynolds,
            p.density_kg_m3,
            self.kinematic_viscosity_m2_s,
        )
    }

    /// The input-lever displacement `xi` that settles the surface at `position_m` in the
    /// actuator's frame (0 = rod retracted, `stroke/2` = neutral): `(kf/ki) (position_m -
    /// stroke/2)`, the inverse of the static lever gain. `None` in the spool test mode, whose
    /// command is the spool itself. An external controller of this kind sends it as the
    /// command entry's `lever_input_m`: the levers close the loop, not the controller.
    pub fn lever_for_position_m(&self, p: &Params, position_m: f64) -> Option<f64> {
        match self.linkage.command {
            super::mechanics::linkage::LinkageCommand::Lever => {
                Some((position_m - 0.5 * p.stroke_m) / self.linkage.static_gain())
            }
            super::mechanics::linkage::LinkageCommand::Spool => None,
        }
    }

    /// The land leakage conductance, m^3/(s Pa).
    pub fn land_leak_m3_s_pa(&self) -> f64 {
        match self.leak_form {
            LeakForm::Conductance => self.leak_coefficient,
            LeakForm::OverNu => self.leak_coefficient / self.kinematic_viscosity_m2_s,
        }
    }
}

/// The rudder servo in either form, as [`super::AnyPlant::Rudder`] holds it.
#[derive(Debug, Clone)]
pub enum RudderPlant {
    /// The reference form (eight ODEs at substeps).
    Reference(RudderReference),
    /// The simplified 1 ms form.
    Simplified(RudderSimplified),
}

impl RudderPlant {
    /// The form for `kind` of the rudder parameters `r` within `p`.
    pub fn new(kind: super::ModelKind, p: &Params, r: &RudderParams) -> Self {
        match kind {
            super::ModelKind::Reference => RudderPlant::Reference(RudderReference::new(p, r)),
            super::ModelKind::Simplified => RudderPlant::Simplified(RudderSimplified::new(p, r)),
        }
    }
}

impl Plant for RudderPlant {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        match self {
            RudderPlant::Reference(m) => m.reset(init, inputs),
            RudderPlant::Simplified(m) => m.reset(init, inputs),
        }
    }
    #[inline]
    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        match self {
            RudderPlant::Reference(m) => m.step(inputs, dt_s),
            RudderPlant::Simplified(m) => m.step(inputs, dt_s),
        }
    }
    fn outputs(&self) -> PlantOutputs {
        match self {
            RudderPlant::Reference(m) => m.outputs(),
            RudderPlant::Simplified(m) => m.outputs(),
        }
    }
    fn set_faults(&mut self, faults: &PlantFaults) {
        match self {
            RudderPlant::Reference(m) => m.set_faults(faults),
            RudderPlant::Simplified(m) => m.set_faults(faults),
        }
    }
}

/// Supply and return of a step: the supply fault applied, never below return.
#[inline(always)]
pub(crate) fn step_pressures(inputs: &PlantInputs, f: &PlantFaults) -> (f64, f64) {
    let pr = inputs.return_pa;
    ((inputs.supply_pa - f.supply_drop_pa).max(pr), pr)
}
