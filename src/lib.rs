//! ehas-hil: a real-time hardware-in-the-loop plant server for the fuel-actuated
//! electro-hydraulic actuation system (EHAS) of a gas-turbine engine.
//!
//! The module list is the architecture map (one entry each; `tests/module_docs.rs` checks that
//! every module is here):
//! * [`model`]: the two plant models, composed of parts (valve stage, hydraulics, mechanics,
//!   sensors; pure, deterministic, allocation-free `step`).
//! * [`config`]: strict loading and validation of `hil-config/*.toml`: parameter sets (a
//!   plant of one actuator) and rigs (a plant of several named actuators).
//! * [`faults`]: fault schedules and the per-tick fault injector (plant and sensor faults).
//! * [`rt`]: the only code with deadlines: clock, real-time set-up, tick engine (the plant's
//!   actuators stepped in order) and loop.
//! * [`wire`]: the IPC ABI (version 2: one command and one feedback sample per tick for the
//!   whole plant), the `#[repr(C)]` payloads exchanged over shared memory; ABI 1 for old
//!   recordings.
//! * [`ipc`]: the plant's ports, the client library and fault control over iceoryx2 (and in
//!   memory for tests).
//! * [`telemetry`]: the per-tick records (plant and actuators), the rings that carry them off
//!   the real-time thread, and the timing histograms.
//! * [`server`]: `ehas-hil run`, the plant server (real-time thread and non-real-time side).
//! * [`notify`]: systemd's readiness and watchdog notifications.
//! * [`record`]: recordings (file format, writer, reader, `inspect` summary, CSV export).
//! * [`bridge`]: the plant's services over Zenoh, for a controller on another host.
//! * [`export`]: recordings as MCAP files (Foxglove, PlotJuggler): JSON messages and schemas
//!   generated from the ABI's layout table.
//! * [`replay`]: re-simulation and playback of recordings.
//! * [`scope`]: `ehas-hil scope`, the live view of a running plant in a browser and its
//!   `/metrics`, a read-only process of its own.
//! * [`soak`]: `ehas-hil soak` and `demo`, the plant and the example controller as separate
//!   processes, and their report.
//! * [`fdl`]: an example fault detector over the feedback stream (pressure relation, supply).
//! * [`fdl_ehsv`]: a second one, for the flapper-nozzle valve: contamination and hysteresis from
//!   the current at velocity reversals in closed loop.
//! * [`scenario`]: validation scenarios and the offline runner.
//! * [`validate`]: metrics and plots of simplified against reference.
//! * [`suite`]: validation suites, a system's specified figures judged against the spec.
//! * [`table`]: piecewise-linear tables.
#![deny(missing_docs)]
// Library errors are typed: no `unwrap`/`expect` outside unit tests (clippy.toml allows them
// there), and nothing left half-written (`todo!`, `unimplemented!`, `dbg!`).
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::todo,
    clippy::unimplemented,
    clippy::dbg_macro
)]

pub mod bridge;
pub mod config;
pub mod export;
pub mod faults;
pub mod fdl;
pub mod fdl_ehsv;
pub mod ipc;
pub mod model;
pub mod notify;
pub mod record;
pub mod replay;
pub mod rt;
pub mod scenario;
pub mod scope;
pub mod server;
pub mod soak;
pub mod suite;
pub mod table;
pub mod telemetry;
pub mod validate;
pub mod wire;
