//! `ehas-hil bridge --zenoh`: the plant's services over Zenoh (src/bridge/, docs/bridge.md).
//! Beside the plant by default; `--remote` on the controller's host. Runs until SIGINT/SIGTERM
//! or `--duration`, then prints its counters as JSON.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{bail, Result};
use clap::Args;

use ehas_hil::bridge::{self, BridgeOptions};

use super::common::{load, parse_duration, ConfigArgs, EXIT_OK};

#[derive(Args, Debug)]
pub struct BridgeArgs {
    #[command(flatten)]
    cfg: ConfigArgs,
    /// Bridge over Zenoh (the one transport there is; required, so the command says it).
    #[arg(long)]
    zenoh: bool,
    /// The controller's side: recreate the plant's services here (under this configuration's
    /// `ipc.service_prefix`) from the Zenoh keys.
    #[arg(long)]
    remote: bool,
    /// Zenoh endpoint to connect to, e.g. `tcp/192.168.1.10:7447` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Zenoh endpoint to listen on, e.g. `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Prefix of the Zenoh keys (`<prefix>/command`, `/feedback`, `/status`,
    /// `/description`). Default: this side's `ipc.service_prefix`.
    #[arg(long, value_name = "PREFIX")]
    key_prefix: Option<String>,
    /// Stop after this long (default: until SIGINT/SIGTERM).
    #[arg(long, value_parser = parse_duration)]
    duration: Option<Duration>,
    /// Measure instead of bridging: the round trip of a controller on the local iceoryx2
    /// services, through two bridges over Zenoh (tcp on 127.0.0.1) and over UDP loopback, to
    /// an echo plant in this process; prints JSON (p50, p99, max in µs).
    #[arg(long, conflicts_with_all = ["remote", "connect", "listen"])]
    measure: bool,
    /// `--measure`: round trips per path (after 100 of warm-up).
    #[arg(long, default_value_t = 5000, requires = "measure")]
    rounds: usize,
    /// Remote side: how long to wait for the plant's description, s.
    #[arg(long, default_value_t = 30.0)]
    description_wait_s: f64,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Runs `bridge`.
pub fn run(a: BridgeArgs) -> Result<i32> {
    if !a.zenoh {
        bail!("say --zenoh (the bridge's transport)");
    }
    if a.measure {
        let cfg = load(&a.cfg)?;
        let prefix = format!(
            "{}/measure-{}",
            cfg.server.ipc.service_prefix,
            std::process::id()
        );
        let port = std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port();
        let r = bridge::measure::measure(&cfg, &prefix, port, a.rounds.max(1))?;
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(EXIT_OK);
    }
    if a.connect.is_empty() && a.listen.is_empty() {
        bail!("give --connect ENDPOINT or --listen ENDPOINT (e.g. tcp/127.0.0.1:7447)");
    }
    if !a.description_wait_s.is_finite() || a.description_wait_s <= 0.0 {
        bail!("--description-wait-s {}: must be > 0", a.description_wait_s);
    }
    let cfg = load(&a.cfg)?;
    let o = BridgeOptions {
        connect: a.connect.clone(),
        listen: a.listen.clone(),
        key_prefix: a
            .key_prefix
            .clone()
            .unwrap_or_else(|| cfg.server.ipc.service_prefix.clone()),
        poll: Duration::from_micros(50),
        duration: a.duration,
        description_wait: Duration::from_secs_f64(a.description_wait_s),
    };
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    eprintln!(
        "bridge: {} side, keys {}/*, {} services",
        if a.remote { "remote" } else { "plant" },
        o.key_prefix,
        cfg.server.ipc.service_prefix
    );
    let n = if a.remote {
        bridge::run_remote_side(&cfg, &o, &STOP)?
    } else {
        bridge::run_plant_side(&cfg, &o, &STOP)?
    };
    println!("{}", serde_json::to_string(&n)?);
    Ok(EXIT_OK)
}
