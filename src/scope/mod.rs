//! The live scope (`ehas-hil scope`): a process of its own that watches a running plant
//! read-only and serves one web page and `/metrics` (Prometheus text format) on one
//! listener. The plant gets no HTTP server and no new code on its real-time thread: the scope
//! is one more subscriber of the feedback, status, shadow and description services (each
//! allows 16 subscribers and 32 nodes, `docs/abi.md` "Limits"; a scope takes one subscriber on
//! each and one node), and changes the fault schedule only through the fault-control
//! service, with a short-lived publisher per change.
//!
//! * [`link`]: the thread that owns the iceoryx2 ports, follows the plant, reconnects;
//! * [`server`]: the axum routes (page, WebSocket, `/metrics`, fault changes);
//! * [`metrics`]: the text format.
//!
//! The page (`assets/scope.html`, `assets/scope.js`) and uPlot (MIT, `assets/uPlot.LICENSE`)
//! are compiled into the binary: no build step, nothing fetched at run time.

pub mod link;
pub mod metrics;
pub mod server;

use std::net::SocketAddr;
use std::sync::Arc;

use crate::config::HilConfig;

/// How the scope listens and samples.
#[derive(Debug, Clone)]
pub struct ScopeOptions {
    /// Address to listen on (port 0: any free port; the bound address is printed).
    pub listen: SocketAddr,
    /// Accept a non-loopback `listen` (anyone who reaches it can apply faults).
    pub allow_remote: bool,
    /// Keep every `decimate`-th tick for the page's traces.
    pub decimate: u64,
    /// The iceoryx2 node name of this scope.
    pub node_name: String,
}

/// Why the scope could not run.
#[derive(Debug, thiserror::Error)]
pub enum ScopeError {
    /// A non-loopback address without `--allow-remote`.
    #[error(
        "--listen {0}: not a loopback address; anyone who can reach it could watch the plant \
         and apply faults to it: give --allow-remote to mean it"
    )]
    RemoteRefused(SocketAddr),
    /// `decimate` is zero.
    #[error("--decimate 0: must be at least 1")]
    Decimate,
    /// The listener could not be bound.
    #[error("--listen {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The error.
        source: std::io::Error,
    },
    /// The runtime or the server failed.
    #[error("scope server: {0}")]
    Io(#[from] std::io::Error),
}

/// Checks the options before anything is started.
pub fn check(opts: &ScopeOptions) -> Result<(), ScopeError> {
    if !opts.listen.ip().is_loopback() && !opts.allow_remote {
        return Err(ScopeError::RemoteRefused(opts.listen));
    }
    if opts.decimate == 0 {
        return Err(ScopeError::Decimate);
    }
    Ok(())
}

/// Runs the scope until SIGINT or SIGTERM: the link thread and the server. `on_bound` is
/// called with the address actually bound (to print it).
pub fn serve(
    cfg: HilConfig,
    opts: &ScopeOptions,
    on_bound: impl FnOnce(SocketAddr),
) -> Result<(), ScopeError> {
    check(opts)?;
    let link = link::Link::new(opts.decimate);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let listener = rt
        .block_on(tokio::net::TcpListener::bind(opts.listen))
        .map_err(|source| ScopeError::Bind {
            addr: opts.listen,
            source,
        })?;
    on_bound(listener.local_addr()?);
    let thread = {
        let (link, cfg, node) = (link.clone(), cfg.clone(), opts.node_name.clone());
        std::thread::Builder::new()
            .name("scope-link".into())
            .spawn(move || link::run(&link, &cfg, &node))?
    };
    let app = server::router(Arc::new(server::AppState {
        link: link.clone(),
        cfg,
    }));
    let result = rt.block_on(async {
        axum::serve(listener, app)
            .with_graceful_shutdown(shutdown_signal())
            .await
    });
    link.stop();
    let _ = thread.join();
    // open WebSockets would keep a graceful runtime shutdown waiting: do not wait for them
    rt.shutdown_timeout(std::time::Duration::from_millis(100));
    Ok(result?)
}

async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    match signal(SignalKind::terminate()) {
        Ok(mut term) => {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        }
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
