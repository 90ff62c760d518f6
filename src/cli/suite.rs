//! `ehas-hil validate --suite NAME`: runs a validation suite ([`ehas_hil::suite`]), prints its
//! table (or JSON) and exits 1 if a check failed.

use std::path::Path;

use anyhow::{bail, Result};

use ehas_hil::suite::{self, SuiteOptions, SuiteReport};

use super::common::{EXIT_FAILED, EXIT_OK};

/// Runs suite `name` (`all`: every suite; `list`: prints the names).
pub fn run(name: &str, out: &Path, quick: bool, json: bool) -> Result<i32> {
    if name == "list" {
        for s in suite::SUITES {
            println!("{:<10} {}", s.name, s.title);
        }
        return Ok(EXIT_OK);
    }
    let entries: Vec<_> = if name == "all" {
        suite::SUITES.iter().collect()
    } else {
        match suite::find(name) {
            Some(s) => vec![s],
            None => bail!(
                "--suite {name}: no such suite; the suites are: {}, or all",
                suite::names()
            ),
        }
    };
    let opts = SuiteOptions {
        out_dir: out.to_path_buf(),
        quick,
    };
    let mut reports: Vec<SuiteReport> = Vec::new();
    for (i, s) in entries.iter().enumerate() {
        eprintln!(
            "[{}/{}] suite {}: {}",
            i + 1,
            entries.len(),
            s.name,
            s.title
        );
        let r = (s.run)(&opts).map_err(|e| anyhow::anyhow!("suite {}: {e}", s.name))?;
        if !json {
            print!("{}", suite::table(&r));
        }
        reports.push(r);
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    }
    Ok(if reports.iter().all(SuiteReport::passed) {
        EXIT_OK
    } else {
        EXIT_FAILED
    })
}
