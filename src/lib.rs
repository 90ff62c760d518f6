//! ehas-hil: a real-time hardware-in-the-loop plant server for the fuel-actuated
//! electro-hydraulic actuation system (EHAS) of a gas-turbine engine.
//!
//! The module list is the architecture map:
//! * [`model`]: the two plant models (pure, deterministic, allocation-free `step`).
//! * [`config`]: strict loading and validation of `hil-config/*.toml`.
//! * [`faults`]: fault schedules and the per-tick fault injector (plant and sensor faults).
//! * [`fdl`]: an example fault detector over the feedback stream (pressure relation, supply).
//! * [`scenario`]: validation scenarios and the offline runner.
//! * [`validate`]: metrics and plots of simplified against reference.
//! * [`table`]: piecewise-linear tables.
//! * [`record`]: recordings (file format, writer, reader, `inspect` summary, CSV export).
#![deny(missing_docs)]

pub mod config;
pub mod faults;
pub mod fdl;
pub mod ipc;
pub mod model;
pub mod notify;
pub mod record;
pub mod replay;
pub mod rt;
pub mod scenario;
pub mod server;
pub mod soak;
pub mod table;
pub mod telemetry;
pub mod validate;
pub mod wire;
