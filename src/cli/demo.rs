//! `ehas-hil demo`: plant and example controller for a few seconds on a step sequence; the
//! response as a table and SVG, and the latency summary.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Args;

use ehas_hil::rt::engine::PlantMode;
use ehas_hil::scenario::Scenario;
use ehas_hil::soak;

use super::common::{load, parse_duration, ConfigArgs, EXIT_OK};

#[derive(Args, Debug)]
pub struct DemoArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
    /// How long (e.g. 5s, 250ms, 1m, or plain seconds).
    #[arg(long, value_parser = parse_duration, default_value = "5s")]
    duration: Duration,
    /// Closed-loop scenario (a step sequence).
    #[arg(
        long,
        short = 's',
        default_value = "hil-config/scenarios/demo-steps.toml"
    )]
    scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
}

/// Runs `demo`.
pub fn run(a: DemoArgs) -> Result<i32> {
    let DemoArgs {
        cfg: cargs,
        duration,
        scenario,
        out,
    } = a;
    let cfg = load(&cargs)?;
    let sc = Scenario::load(&scenario, &cfg)?;
    println!(
            "demo: plant (simplified model, 1 kHz) and example controller as two processes over iceoryx2, {} for {:.0} s",
            sc.description,
            duration.as_secs_f64()
        );
    let opts = soak::SoakOptions {
        config: cargs.config.clone(),
        sets: cargs.sets.clone(),
        scenario: scenario.clone(),
        duration,
        mode: PlantMode::Simplified,
        out: out.clone(),
        plant_args: Vec::new(),
        trace: true,
        actuator_scenarios: Vec::new(),
        controller_wait: Default::default(),
    };
    let report = soak::run(&cfg, &opts)?;
    let rows = soak::plot_response(
        &out.join("controller/trace.csv"),
        &out.join("response.svg"),
        &format!("ehas-hil demo: {}", sc.description),
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    if cfg.actuators.len() > 1 {
        println!(
            "{} actuators ({}), each following the scenario; the table and the plot are {}'s (every actuator's trace: {}/controller/trace.NAME.csv)",
            cfg.actuators.len(),
            cfg.actuator_names().join(", "),
            cfg.first().name,
            out.display()
        );
    }
    println!(
        "{:>8} {:>14} {:>14} {:>12}",
        "t (s)", "reference (mm)", "position (mm)", "current (mA)"
    );
    let mut next = 0.0;
    for r in &rows {
        if r[0] + 1e-9 >= next {
            println!(
                "{:>8.2} {:>14.2} {:>14.2} {:>12.2}",
                r[0],
                r[1] * 1e3,
                r[2] * 1e3,
                r[4]
            );
            next += 0.25;
        }
    }
    print!("{}", soak::report_text(&report));
    println!(
        "response plot -> {}/response.svg, latency plot -> {}/latency.svg",
        out.display(),
        out.display()
    );
    Ok(EXIT_OK)
}
