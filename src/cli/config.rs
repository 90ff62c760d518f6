//! `ehas-hil config`: the fully resolved configuration (after `--set`) as TOML.

use anyhow::Result;
use clap::Args;

use super::common::{load, ConfigArgs, EXIT_OK};

#[derive(Args, Debug)]
pub struct ConfigCmdArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
}

/// Runs `config`.
pub fn run(a: ConfigCmdArgs) -> Result<i32> {
    let cfg = load(&a.cfg)?;
    print!("{}", cfg.to_toml());
    Ok(EXIT_OK)
}
