//! `ehas-hil faults`: replace or clear the fault schedule of a running plant over the
//! fault-control service; exit 1 when the plant refuses.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args;

use ehas_hil::faults::FaultSchedule;
use ehas_hil::wire::FaultControl;

use super::common::{load, ConfigArgs, EXIT_FAILED, EXIT_OK};

#[derive(Args, Debug)]
pub struct FaultsArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
    /// `apply FILE` replaces the schedule; `clear` removes every fault.
    #[arg(value_parser = ["apply", "clear"])]
    action: String,
    /// The schedule for `apply`.
    file: Option<PathBuf>,
}

/// Runs `faults`.
pub fn run(a: FaultsArgs) -> Result<i32> {
    let FaultsArgs {
        cfg: cargs,
        action,
        file,
    } = a;
    let cfg = load(&cargs)?;
    let req = if action == "clear" {
        FaultControl::new(ehas_hil::wire::FAULT_OP_CLEAR, "")
    } else {
        let Some(path) = file else {
            bail!("faults apply needs a schedule file");
        };
        // validate here first, so a bad file is reported to the operator, not only logged
        FaultSchedule::load(&path, cfg.tick_s())?
            .check_targets(&path.display().to_string(), &cfg.actuator_names())?;
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        FaultControl::new(ehas_hil::wire::FAULT_OP_REPLACE, &text)
    };
    let Some(req) = req else {
        bail!(
            "the schedule is longer than {} bytes",
            ehas_hil::wire::FAULT_CONTROL_TEXT_BYTES
        );
    };
    let ack = ehas_hil::ipc::iox::send_fault_control(&cfg, &req, Duration::from_secs(10))?;
    match ack.result {
        ehas_hil::wire::FAULT_ACK_APPLIED => {
            let what = if action == "clear" {
                "cleared"
            } else {
                "applied"
            };
            println!(
                "{}: fault schedule {what} from tick {}",
                cfg.server.ipc.service_prefix, ack.tick
            );
            Ok(EXIT_OK)
        }
        ehas_hil::wire::FAULT_ACK_BUSY => {
            eprintln!(
                "error: the plant is still applying an earlier change; nothing changed, try again"
            );
            Ok(EXIT_FAILED)
        }
        _ => {
            eprintln!("error: the plant rejected the schedule (see its log)");
            Ok(EXIT_FAILED)
        }
    }
}
