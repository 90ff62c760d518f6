//! `ehas-hil scope`: the live view of a running plant in a browser, and `/metrics`, as a
//! process of its own (see `ehas_hil::scope`).

use std::io::Write;
use std::net::SocketAddr;

use anyhow::Result;
use clap::Args;

use ehas_hil::scope::{serve, ScopeOptions};

use super::common::{load, ConfigArgs, EXIT_OK};

#[derive(Args, Debug)]
pub struct ScopeArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
    /// Address to serve the page and /metrics on (port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: SocketAddr,
    /// Accept a non-loopback --listen address: anyone who can reach it sees the plant and
    /// can apply and clear faults on it.
    #[arg(long)]
    allow_remote: bool,
    /// The plant's service prefix (default: the configuration's `ipc.service_prefix`).
    #[arg(long)]
    prefix: Option<String>,
    /// Keep every N-th tick for the page's traces (10: 100 points a second at 1 kHz).
    #[arg(long, default_value_t = 10)]
    decimate: u64,
}

/// Runs `scope`.
pub fn run(a: ScopeArgs) -> Result<i32> {
    let mut cargs = a.cfg.clone();
    if let Some(p) = &a.prefix {
        // as a --set, so the prefix is validated like any other
        cargs.sets.push(format!(
            "ipc.service_prefix={}",
            toml::Value::String(p.clone())
        ));
    }
    let cfg = load(&cargs)?;
    let opts = ScopeOptions {
        listen: a.listen,
        allow_remote: a.allow_remote,
        decimate: a.decimate,
        node_name: format!("ehas-hil-scope-{}", std::process::id()),
    };
    let prefix = cfg.server.ipc.service_prefix.clone();
    serve(cfg, &opts, |addr| {
        println!("scope: http://{addr}/ (plant {prefix}; /metrics for Prometheus)");
        let _ = std::io::stdout().flush();
    })?;
    Ok(EXIT_OK)
}
