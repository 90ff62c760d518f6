//! The mechanics: what the hydraulic force moves.
//!
//! * [`rigid_piston`]: piston, rod and linkage as one rigid mass with viscous and hybrid
//!   stick-slip Coulomb friction, inelastic end stops and an external load.
//!
//! Interface: from the hydraulics the hydraulic force (stiff) or the velocity the flows allow
//! (algebraic); to the hydraulics the piston's position and velocity, or the effective load
//! the algebraic pressures are solved for.

pub mod karnopp;
pub mod linkage;
pub mod rigid_piston;
