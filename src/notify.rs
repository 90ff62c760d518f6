//! systemd's notification protocol (`sd_notify`), without libsystemd: `READY=1` once the loop
//! runs, `WATCHDOG=1` while the real-time loop makes progress, `STOPPING=1` on shutdown.
//!
//! Active only when systemd set `NOTIFY_SOCKET` (a unit with `Type=notify`); `WATCHDOG_USEC`
//! (from `WatchdogSec=`) sets the keep-alive interval. The keep-alive is sent by the
//! non-real-time side only while the loop's tick count advances, so a stuck loop stops it and
//! systemd restarts the plant.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// A connection to systemd's notification socket.
#[derive(Debug)]
pub struct Notifier {
    socket: UnixDatagram,
    path: std::path::PathBuf,
    watchdog: Option<Duration>,
}

impl Notifier {
    /// Connects to `$NOTIFY_SOCKET`, if set (abstract sockets, `@name`, are supported).
    /// Returns `None` when not started by systemd with `Type=notify`.
    pub fn from_env() -> Option<Notifier> {
        let path = std::env::var_os("NOTIFY_SOCKET")?;
        let socket = UnixDatagram::unbound().ok()?;
        let path = std::path::PathBuf::from(path);
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|us| *us > 0)
            .map(Duration::from_micros);
        Some(Notifier {
            socket,
            path,
            watchdog,
        })
    }

    /// The watchdog period systemd asked for (`WatchdogSec=`), if any.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Sends one notification (`READY=1`, `WATCHDOG=1`, `STATUS=...`). Errors are returned
    /// for the caller to log; they never stop the plant.
    pub fn send(&self, state: &str) -> std::io::Result<()> {
        let p = self.path.as_os_str().as_encoded_bytes();
        if let Some(name) = p.strip_prefix(b"@") {
            use std::os::linux::net::SocketAddrExt;
            let addr = std::os::unix::net::SocketAddr::from_abstract_name(name)?;
            self.socket.send_to_addr(state.as_bytes(), &addr)?;
        } else {
            self.socket.send_to(state.as_bytes(), &self.path)?;
        }
        Ok(())
    }
}
