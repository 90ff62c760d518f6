//! systemd's notification protocol (`sd_notify`), without libsystemd: `READY=1` once the loop
//! runs, `WATCHDOG=1` while the real-time loop makes progress, `STOPPING=1` on shutdown.
//!
//! Active only when systemd set `NOTIFY_SOCKET` (a unit with `Type=notify`); `WATCHDOG_USEC`
//! (from `WatchdogSec=`) sets the keep-alive interval, for this process only when
//! `WATCHDOG_PID` is unset or names it (a plant started by `soak` under a watchdog does not
//! feed its parent's). The keep-alive is sent by the non-real-time side only while the loop's
//! tick count advances, so a stuck loop stops it and systemd restarts the plant.
//!
//! Kept hand-written rather than the `sd-notify` crate (0.5, checked for issue 8): that crate
//! connects a new socket for every message and does not reach an abstract-namespace
//! `NOTIFY_SOCKET` (`@name`, which systemd's protocol allows and this module's test uses),
//! and the protocol needed here is one datagram of `KEY=VALUE` lines: the whole of it is
//! the fifty lines below, on std alone.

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
        Notifier::from_vars(
            std::env::var_os("NOTIFY_SOCKET"),
            std::env::var("WATCHDOG_USEC").ok().as_deref(),
            std::env::var("WATCHDOG_PID").ok().as_deref(),
            std::process::id(),
        )
    }

    /// [`Notifier::from_env`] from the variables' values: `socket` (`NOTIFY_SOCKET`; unset or
    /// empty: `None`), `watchdog_usec` (`WATCHDOG_USEC`) and `watchdog_pid` (`WATCHDOG_PID`)
    /// for the process `pid`.
    pub fn from_vars(
        socket: Option<std::ffi::OsString>,
        watchdog_usec: Option<&str>,
        watchdog_pid: Option<&str>,
        pid: u32,
    ) -> Option<Notifier> {
        let path = socket.filter(|p| !p.is_empty())?;
        let socket = UnixDatagram::unbound().ok()?;
        let path = std::path::PathBuf::from(path);
        let for_us = watchdog_pid
            .map(|p| p.trim().parse::<u32>() == Ok(pid))
            .unwrap_or(true);
        let watchdog = watchdog_usec
            .and_then(|v| v.trim().parse::<u64>().ok())
            .filter(|us| *us > 0 && for_us)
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

#[cfg(test)]
mod tests {
    use super::Notifier;
    use std::os::unix::net::UnixDatagram;
    use std::time::Duration;

    #[test]
    fn the_watchdog_is_only_ours_when_watchdog_pid_names_us_or_is_unset() {
        let n = |usec: Option<&str>, pid: Option<&str>| {
            Notifier::from_vars(Some("/run/x".into()), usec, pid, 4242).and_then(|n| n.watchdog())
        };
        assert_eq!(n(Some("200000"), None), Some(Duration::from_millis(200)));
        assert_eq!(
            n(Some("200000"), Some("4242")),
            Some(Duration::from_millis(200))
        );
        // a parent's watchdog, inherited through the environment, is not fed by us
        assert_eq!(n(Some("200000"), Some("17")), None);
        assert_eq!(n(Some("200000"), Some("junk")), None);
        assert_eq!(n(Some("0"), None), None);
        assert_eq!(n(None, None), None);
        assert!(Notifier::from_vars(None, Some("1"), None, 1).is_none());
        assert!(Notifier::from_vars(Some("".into()), Some("1"), None, 1).is_none());
    }

    #[test]
    fn an_abstract_notify_socket_is_reached() {
        use std::os::linux::net::SocketAddrExt;
        let name = format!("ehas-hil-notify-test-{}", std::process::id());
        let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())
            .expect("abstract address");
        let listener = UnixDatagram::bind_addr(&addr).expect("bind abstract");
        listener
            .set_read_timeout(Some(Duration::from_secs(10)))
            .expect("timeout");
        let n = Notifier::from_vars(Some(format!("@{name}").into()), None, None, 1)
            .expect("a notifier");
        n.send("READY=1\nSTATUS=test").expect("send");
        let mut buf = [0u8; 64];
        let got = listener.recv(&mut buf).expect("received");
        assert_eq!(&buf[..got], b"READY=1\nSTATUS=test");
    }
}
