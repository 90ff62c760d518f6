//! `ehas-hil inspect`: the summary of a recording (text or JSON; the plant and every actuator,
//! or one with `--actuator`), optionally every frame as CSV (one row per tick and actuator, or
//! of the one actuator); exit 1 on a damaged file.

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use ehas_hil::record::Recording;

use super::common::{check_output, create_output, EXIT_FAILED, EXIT_OK};

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The recording.
    file: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Export every frame as CSV to this file (never over an existing file unless `--force`,
    /// never over the recording).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Overwrite an existing `--csv` file.
    #[arg(long)]
    force: bool,
    /// Only this actuator (by name): its part of the summary and its CSV rows.
    #[arg(long, value_name = "NAME")]
    actuator: Option<String>,
}

/// Runs `inspect`.
pub fn run(a: InspectArgs) -> Result<i32> {
    let InspectArgs {
        file,
        json,
        csv,
        force,
        actuator,
    } = a;
    if let Some(out) = &csv {
        check_output(out, &file, force)?;
    }
    let mut rec = Recording::open(&file)?;
    let only = match &actuator {
        None => None,
        Some(name) => match rec.header().actuator_index(name) {
            Some(i) => Some(i),
            None => bail!(
                "{}: no actuator named {name:?} (the recording has {})",
                file.display(),
                rec.header()
                    .actuators
                    .iter()
                    .map(|a| ehas_hil::record::printable(&a.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        },
    };
    let mut summary = rec.summary();
    if json {
        if let Some(i) = only {
            summary.actuators.retain(|a| a.index == i);
        }
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", ehas_hil::record::summary_text_for(&summary, only));
    }
    if let Some(out) = csv {
        let mut rec = Recording::open(&file)?;
        let mut w = BufWriter::new(create_output(&out, &file, force)?);
        let n = ehas_hil::record::export_csv(&mut rec, &mut w, only)?;
        w.flush()?;
        println!("csv: {n} rows -> {}", out.display());
    }
    // a damaged file is an error for scripts too (a cut one is not: a crash cuts files)
    if let Some(c) = &summary.corrupt {
        eprintln!(
            "error: {}: corrupt frame {} at byte offset {}: {}",
            file.display(),
            c.index,
            c.offset,
            c.reason
        );
        return Ok(EXIT_FAILED);
    }
    if let Some(e) = &summary.io_error {
        eprintln!(
            "error: {}: {}",
            file.display(),
            ehas_hil::record::printable(e)
        );
        return Ok(EXIT_FAILED);
    }
    Ok(EXIT_OK)
}
