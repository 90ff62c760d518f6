//! `ehas-hil inspect`: the summary of a recording (text or JSON), optionally every frame as
//! CSV; exit 1 on a damaged file.

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::Result;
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
}

/// Runs `inspect`.
pub fn run(a: InspectArgs) -> Result<i32> {
    let InspectArgs {
        file,
        json,
        csv,
        force,
    } = a;
    if let Some(out) = &csv {
        check_output(out, &file, force)?;
    }
    let mut rec = Recording::open(&file)?;
    let summary = rec.summary();
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", ehas_hil::record::summary_text(&summary));
    }
    if let Some(out) = csv {
        let mut rec = Recording::open(&file)?;
        let mut w = BufWriter::new(create_output(&out, &file, force)?);
        let n = ehas_hil::record::export_csv(&mut rec, &mut w)?;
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
