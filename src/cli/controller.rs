//! `ehas-hil controller`: the example controller of `tools/` (the same program as the
//! `ehas-hil-controller` binary), so that soak and demo always find it next to the plant.

use anyhow::Result;

use super::common::EXIT_OK;

#[path = "../../tools/controller.rs"]
mod example;

pub use example::Args;

/// Runs the example controller.
pub fn run(args: Args) -> Result<i32> {
    example::run(args)?;
    Ok(EXIT_OK)
}
