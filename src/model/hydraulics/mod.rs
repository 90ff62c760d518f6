//! The hydraulics: the chambers between the valve's metering lands and the piston.
//!
//! Two kinds, and the fidelity of the model is theirs:
//! * [`algebraic`]: the chamber pressures solved algebraically at the tick (Bimal et al.'s
//!   simplified form, compressibility neglected): the simplified model.
//! * [`stiff`]: chamber pressure ODEs (compressibility, the liquid spring) stepped at
//!   substeps inside the actuator's one ODE: the reference model.
//!
//! Interface: from the valve stage a flow number (see [`super::valve`]); from the mechanics
//! the piston's position and velocity (chamber volumes, piston flow), or, algebraically, the
//! effective load; to the mechanics the hydraulic force `PH AH - PR AR` (or, algebraically,
//! the velocity the flows allow).

pub mod algebraic;
pub mod laminar_turbulent;
pub mod one_chamber;
pub mod stiff;
