//! `ehas-hil soak`: the plant and the example controller as two processes over real shared
//! memory, closed loop on a repeating profile; the report, exit 1 past the `[soak]` thresholds.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Args;

use ehas_hil::faults::FaultSchedule;
use ehas_hil::ipc::client::WaitMode;
use ehas_hil::rt::engine::PlantMode;
use ehas_hil::soak;

use super::common::{load, parse_duration, ConfigArgs, EXIT_FAILED, EXIT_OK};

#[derive(Args, Debug)]
pub struct SoakArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
    /// How long (e.g. 60s, 10m, 1h30m, or plain seconds).
    #[arg(long, value_parser = parse_duration, default_value = "60s")]
    duration: Duration,
    /// Closed-loop scenario the controller follows, repeated.
    #[arg(
        long,
        short = 's',
        default_value = "hil-config/scenarios/closed-step.toml"
    )]
    scenario: PathBuf,
    /// Which model is the plant.
    #[arg(long, short = 'm', default_value = "simplified")]
    model: PlantMode,
    /// Output directory.
    #[arg(long, default_value = "out/soak")]
    out: PathBuf,
    /// Also record every tick of the plant to this file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// With --record: record the feedback of these actuators only (comma-separated names;
    /// default all; every actuator's commands are recorded either way).
    #[arg(long, value_name = "NAMES", requires = "record")]
    record_actuators: Option<String>,
    /// Fault schedule for the plant (TOML).
    #[arg(long)]
    faults: Option<PathBuf>,
    /// Soak a plant of this many copies of the parameter set's actuator (1 to 64), written
    /// as a rig to `<out>/rig.toml`; every copy follows the scenario.
    #[arg(long, value_name = "N")]
    actuators: Option<usize>,
    /// A scenario for one actuator of a rig instead of `--scenario` (repeatable):
    /// `NAME=FILE` (passed to the controller).
    #[arg(long = "actuator-scenario", value_name = "NAME=FILE")]
    actuator_scenarios: Vec<String>,
    /// How the controller waits for each feedback (passed as its `--wait`): `event` blocks
    /// on `<prefix>/feedback-ready`, `poll` polls the feedback subscriber with no listener.
    #[arg(
        long,
        value_enum,
        value_name = "MODE",
        default_value = "event",
        hide_possible_values = true
    )]
    controller_wait: WaitMode,
    /// With `--controller-wait poll`: the controller's sleep between polls, us (its
    /// `--poll-interval-us`; 0 spins on a whole CPU).
    #[arg(long, value_name = "US", default_value_t = 200)]
    controller_poll_interval_us: u64,
}

/// Runs `soak`.
pub fn run(a: SoakArgs) -> Result<i32> {
    let SoakArgs {
        cfg: cargs,
        duration,
        scenario,
        model,
        out,
        record,
        record_actuators,
        faults,
        actuators,
        actuator_scenarios,
        controller_wait,
        controller_poll_interval_us,
    } = a;
    let mut cfg = load(&cargs)?;
    let mut config = cargs.config.clone();
    let mut sets = cargs.sets.clone();
    if let Some(n) = actuators {
        if cfg.actuators.len() > 1 {
            anyhow::bail!(
                "--actuators {n}: {} is a rig of {} actuators already (give a parameter set, or the rig alone)",
                cfg.source,
                cfg.actuators.len()
            );
        }
        // the --set overrides are in the copy already; the rig is self-contained
        let rig = cfg.replicated(n)?;
        std::fs::create_dir_all(&out)?;
        let path = out.join("rig.toml");
        std::fs::write(&path, rig.to_toml())?;
        println!(
            "soak: {n} actuators ({}), rig -> {}",
            rig.actuator_names().join(", "),
            path.display()
        );
        cfg = ehas_hil::config::HilConfig::load(&path, &[])?;
        config = path;
        sets = Vec::new();
    }
    let mut plant_args = Vec::new();
    if let Some(r) = &record {
        plant_args.extend(["--record".to_string(), r.display().to_string()]);
    }
    if let Some(names) = &record_actuators {
        plant_args.extend(["--record-actuators".to_string(), names.clone()]);
    }
    if let Some(f) = &faults {
        // report a bad file here, not in the plant's log
        FaultSchedule::load(f, cfg.tick_s())?
            .check_targets(&f.display().to_string(), &cfg.actuator_names())?;
        plant_args.extend(["--faults".to_string(), f.display().to_string()]);
    }
    let opts = soak::SoakOptions {
        config,
        sets,
        scenario,
        duration,
        mode: model,
        out: out.clone(),
        plant_args,
        trace: false,
        actuator_scenarios,
        controller_wait: controller_wait
            .with_interval(Duration::from_micros(controller_poll_interval_us)),
    };
    let report = soak::run(&cfg, &opts)?;
    print!("{}", soak::report_text(&report));
    println!(
        "report -> {}/soak.json, latency plot -> {}/latency.svg",
        out.display(),
        out.display()
    );
    Ok(if report.pass { EXIT_OK } else { EXIT_FAILED })
}
