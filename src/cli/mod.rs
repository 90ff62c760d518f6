//! The subcommands of the `ehas-hil` binary, one file each. `main.rs` parses the command line
//! (clap) and dispatches here; every `run` returns the process exit code (0: success, 1: a
//! check failed or the run ended badly) or an error, which `main` prints and exits 2 on.
//!
//! - [`simulate`]: offline run of one model or both on a scenario, CSV trace.
//! - [`validate`]: both models on a scenario, metrics table against thresholds, SVG plot.
//! - [`run`]: the real-time plant server (optionally recording).
//! - [`inspect`]: summary and CSV export of a recording.
//! - [`export`]: a recording as MCAP (Foxglove, PlotJuggler).
//! - [`bridge`]: the plant's services over Zenoh (a controller on another host).
//! - [`faults`]: change the fault schedule of a running plant.
//! - [`replay`]: re-simulation or playback of a recording.
//! - [`scope`]: the live view of a running plant in a browser, and `/metrics`.
//! - [`soak`]: plant and example controller as two processes, closed loop, report.
//! - [`demo`]: a short soak on a step sequence with the response shown.
//! - [`controller`]: the example controller of `tools/`.
//! - [`config`]: print the resolved configuration.
//! - [`latency`]: latency against time from a run's interval log (`latency plot`).
//! - [`common`]: what several of them share (configuration loading, output-file checks,
//!   durations).

pub mod bridge;
pub mod common;
pub mod config;
pub mod controller;
pub mod demo;
pub mod export;
pub mod faults;
pub mod inspect;
pub mod latency;
pub mod replay;
pub mod run;
pub mod scope;
pub mod simulate;
pub mod soak;
pub mod suite;
pub mod validate;
