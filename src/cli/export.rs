//! `ehas-hil export RECORDING --mcap OUT.mcap`: a recording as an MCAP file for Foxglove and
//! PlotJuggler (src/export/; docs/recording.md "MCAP export"). Never over an existing file;
//! a cut input exports up to its last complete frame and says so on stderr; a damaged one
//! also, and exits 1.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use ehas_hil::export::ExportReport;
use ehas_hil::record::Recording;

use super::common::{check_output, create_output, same_file, EXIT_FAILED, EXIT_OK};

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The recording.
    file: PathBuf,
    /// Write it as MCAP to this file (never over an existing file).
    #[arg(long, value_name = "OUT.mcap")]
    mcap: PathBuf,
}

/// Runs `export`.
pub fn run(a: ExportArgs) -> Result<i32> {
    let mut rec = Recording::open(&a.file)?;
    let out = create_mcap(&a.mcap, &a.file)?;
    let report = match ehas_hil::export::export_recording(&mut rec, out) {
        Ok(r) => r,
        Err(e) => {
            // a half-written MCAP file has no summary: do not leave it behind
            let _ = std::fs::remove_file(&a.mcap);
            return Err(e).with_context(|| format!("{}", a.mcap.display()));
        }
    };
    Ok(print_report(&report, &a.file, &a.mcap))
}

/// Refuses an MCAP output that is the input or exists already (there is no `--force`).
pub fn check_mcap(out: &Path, input: &Path) -> Result<()> {
    if !same_file(out, input) && std::fs::symlink_metadata(out).is_ok() {
        bail!(
            "{}: exists already (not overwritten; remove it or choose another name)",
            out.display()
        );
    }
    check_output(out, input, false)
}

/// Creates the MCAP output: never over an existing file or the input.
pub fn create_mcap(out: &Path, input: &Path) -> Result<BufWriter<std::fs::File>> {
    check_mcap(out, input)?;
    Ok(BufWriter::new(create_output(out, input, false)?))
}

/// Prints what was written (stdout) and how the input ended (stderr); the exit code: 1 when
/// the input was damaged (exported up to the frame before the damage), else 0.
pub fn print_report(r: &ExportReport, input: &Path, out: &Path) -> i32 {
    println!(
        "mcap: {} frames, {} messages on {} channels -> {}",
        r.frames,
        r.messages.values().sum::<u64>(),
        r.messages.len(),
        out.display()
    );
    if let Some(why) = &r.stopped {
        eprintln!(
            "error: {}: {why}; exported the {} frames before it",
            input.display(),
            r.frames
        );
        return EXIT_FAILED;
    }
    if r.truncated {
        eprintln!(
            "warning: {}: cut short inside a frame ({} bytes ignored); exported up to its last complete frame ({} frames)",
            input.display(),
            r.bytes_ignored,
            r.frames
        );
    }
    EXIT_OK
}
