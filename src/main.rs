//! The `ehas-hil` command: the real-time plant server, its soak and demo, offline simulation and
//! validation, recordings (inspect, replay) and fault control. This file only parses the
//! command line and dispatches; each subcommand lives in its own file under `src/cli/`.

// What a user gets wrong is an error that names it: no unwrap or expect, and nothing left
// half-written (the same lints as the library's, src/lib.rs).
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::todo,
    clippy::unimplemented,
    clippy::dbg_macro
)]

use std::io::IsTerminal;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cli;

/// Real-time hardware-in-the-loop plant server for a fuel-actuated electro-hydraulic actuator.
#[derive(Parser, Debug)]
#[command(name = "ehas-hil", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one model, or both, on a scenario and write a CSV trace (one row per tick).
    Simulate(cli::simulate::SimulateArgs),
    /// Run both models on a scenario, print the metrics table and write the SVG plot; exits
    /// non-zero when a metric exceeds its threshold. With --all: every scenario of a folder,
    /// each against its own parameter set, in one table.
    Validate(cli::validate::ValidateArgs),
    /// Serve the plant in real time over iceoryx2 until SIGINT/SIGTERM (or --duration).
    Run(cli::run::RunArgs),
    /// Summarise a recording (duration, ticks, misses, faults, config hash); optionally export
    /// it as CSV or the summary as JSON.
    Inspect(cli::inspect::InspectArgs),
    /// Export a recording as MCAP for Foxglove and PlotJuggler (one channel per stream, JSON
    /// with JSON schemas, the configuration and fault schedule as metadata and attachments).
    Export(cli::export::ExportArgs),
    /// Bridge the plant's services over Zenoh: beside the plant (feedback and status out,
    /// commands in), or with --remote on the controller's host (the services recreated there).
    Bridge(cli::bridge::BridgeArgs),
    /// Change the fault schedule of a running plant (applied at the next tick boundary).
    Faults(cli::faults::FaultsArgs),
    /// Replay a recording: `--resimulate` feeds its commands to the model again (bit-for-bit
    /// check, or a what-if with `--set`/`--faults`); `--playback` publishes its feedback on
    /// the plant's services.
    Replay(cli::replay::ReplayArgs),
    /// Soak test: the plant and the example controller as separate processes over real shared
    /// memory, closed loop on a repeating reference profile; prints and writes the report
    /// (JSON, .hgrm, SVG latency plot) and exits non-zero past the `[soak]` thresholds.
    Soak(cli::soak::SoakArgs),
    /// Demo: start the plant and the example controller, run a step sequence for a few
    /// seconds, show the response (table and SVG) and the latency summary.
    Demo(cli::demo::DemoArgs),
    /// The example controller (the same program as the `ehas-hil-controller` binary).
    Controller(cli::controller::Args),
    /// Print the fully resolved configuration (after `--set`) as TOML.
    Config(cli::config::ConfigCmdArgs),
    /// Live view of a running plant in a browser (traces, counters, latency, faults) and
    /// `/metrics` for Prometheus, read-only, as a process of its own.
    Scope(cli::scope::ScopeArgs),
    /// Latency over time from a run's interval log (`latency.hlog`): `latency plot` draws
    /// p50/p99/max per report interval against time.
    Latency(cli::latency::LatencyArgs),
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(cli::common::EXIT_ERROR);
        }
    }
}

/// Dispatches to the subcommand; its exit code, or an error (exit 2).
fn run(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Validate(a) => cli::validate::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Inspect(a) => cli::inspect::run(a),
        Command::Export(a) => cli::export::run(a),
        Command::Bridge(a) => cli::bridge::run(a),
        Command::Faults(a) => cli::faults::run(a),
        Command::Replay(a) => cli::replay::run(a),
        Command::Soak(a) => cli::soak::run(a),
        Command::Demo(a) => cli::demo::run(a),
        Command::Controller(a) => cli::controller::run(a),
        Command::Config(a) => cli::config::run(a),
        Command::Latency(a) => cli::latency::run(a),
        Command::Scope(a) => cli::scope::run(a),
    }
}
