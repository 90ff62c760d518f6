//! `systemd/ehas-hil.service` passes `systemd-analyze verify` with no complaint.
//!
//! `systemd-analyze verify` works without a running systemd and prints one line per directive
//! it cannot parse (unknown key, bad value) while still exiting 0, so the tests require its
//! output (stdout and stderr) to be empty. The unit's ExecStart points at the installed path
//! /usr/local/bin/ehas-hil, which `verify` checks for; the tests verify a copy whose ExecStart
//! names the binary cargo just built, and the shipped file as it is with only the
//! "not executable" line about /usr/local/bin/ehas-hil tolerated (when that file is absent).

use std::path::{Path, PathBuf};
use std::process::Command;

const UNIT: &str = include_str!("../systemd/ehas-hil.service");
const INSTALLED_BIN: &str = "/usr/local/bin/ehas-hil";

/// Runs `systemd-analyze verify` on `text` saved as `<dir>/ehas-hil.service` and returns its
/// combined output, one entry per non-empty line.
fn verify(tag: &str, text: &str) -> Vec<String> {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("systemd-unit-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unit = dir.join("ehas-hil.service");
    std::fs::write(&unit, text).unwrap();
    let out = match Command::new("systemd-analyze")
        .arg("verify")
        .arg(&unit)
        // no pager, no colour, and no attempt to talk to a (possibly absent) systemd manager
        .env("SYSTEMD_PAGER", "")
        .env("SYSTEMD_COLORS", "0")
        .output()
    {
        Ok(o) => o,
        Err(e) => panic!(
            "cannot run `systemd-analyze` ({e}): install the Debian package `systemd` \
             (`apt-get install systemd`); this test does not pass without it"
        ),
    };
    let _ = std::fs::remove_dir_all(&dir);
    let mut lines: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .chain(String::from_utf8_lossy(&out.stderr).lines())
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect();
    if !out.status.success() && lines.is_empty() {
        lines.push(format!("systemd-analyze verify exited with {}", out.status));
    }
    lines
}

/// The shipped unit with ExecStart pointing at `bin`, and the site-specific directives that
/// ship commented out (`#CPUAffinity=`) switched on so that their spelling is checked too.
fn testable(unit: &str, bin: &Path) -> String {
    unit.lines()
        .map(|l| {
            if let Some(rest) = l.strip_prefix("ExecStart=") {
                format!(
                    "ExecStart={}",
                    rest.replacen(INSTALLED_BIN, &bin.display().to_string(), 1)
                )
            } else if let Some(rest) = l.strip_prefix("#CPUAffinity=") {
                format!("CPUAffinity={rest}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn built_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_ehas-hil"))
}

#[test]
fn unit_verifies_without_a_single_complaint() {
    let text = testable(UNIT, &built_bin());
    assert!(text.contains(&format!("ExecStart={} run ", built_bin().display())));
    assert!(text.contains("\nCPUAffinity="));
    let lines = verify("clean", &text);
    assert!(
        lines.is_empty(),
        "systemd-analyze verify complained about systemd/ehas-hil.service:\n{}",
        lines.join("\n")
    );
}

#[test]
fn shipped_unit_only_lacks_the_installed_binary() {
    let lines = verify("shipped", UNIT);
    let installed = Path::new(INSTALLED_BIN).exists();
    let other: Vec<&String> = lines
        .iter()
        .filter(|l| {
            // known and harmless on a build machine: the binary is not installed yet
            installed || !(l.contains(INSTALLED_BIN) && l.contains("is not executable"))
        })
        .collect();
    assert!(
        other.is_empty(),
        "systemd-analyze verify complained about the shipped unit:\n{}",
        lines.join("\n")
    );
}

#[test]
fn verify_catches_a_misspelled_directive_or_bad_value() {
    // the check above is only worth something if these are caught
    for (good, bad) in [
        ("LimitRTPRIO=95", "LimitRTPRO=95"),
        ("ProtectSystem=strict", "ProtectSystem=stricter"),
        ("CPUSchedulingPolicy=fifo", "CPUSchedulingPolicy=fifa"),
    ] {
        // replace the directive line itself, not a mention in a comment
        let (good, bad) = (format!("\n{good}\n"), format!("\n{bad}\n"));
        assert!(
            UNIT.contains(&good),
            "the unit no longer has {}",
            good.trim()
        );
        let text = testable(&UNIT.replacen(&good, &bad, 1), &built_bin());
        let lines = verify("broken", &text);
        assert!(
            !lines.is_empty(),
            "systemd-analyze verify said nothing about `{}`",
            bad.trim()
        );
    }
}

#[test]
fn unit_keeps_the_settings_shared_memory_and_real_time_depend_on() {
    let directives: Vec<&str> = UNIT
        .lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && l.contains('='))
        .collect();
    for want in [
        "ExecStart=/usr/local/bin/ehas-hil run --config /etc/ehas-hil/gt-fuel.toml --out /var/lib/ehas-hil/run",
        "User=ehas-hil",
        "Group=ehas-hil",
        "RemoveIPC=no",
        "PrivateTmp=no",
        "PrivateIPC=no",
        "RestrictRealtime=no",
        "CPUSchedulingPolicy=fifo",
        "CPUSchedulingPriority=80",
        "LimitRTPRIO=95",
        "LimitMEMLOCK=infinity",
        "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK",
        "ReadWritePaths=/var/lib/ehas-hil /tmp/iceoryx2 /dev/shm",
        "UMask=0007",
        "KillSignal=SIGTERM",
    ] {
        assert!(directives.contains(&want), "the unit lost `{want}`");
    }
    for forbidden in [
        "DynamicUser=yes",
        "PrivateTmp=yes",
        "RemoveIPC=yes",
        "RestrictRealtime=yes",
    ] {
        assert!(
            !directives.contains(&forbidden),
            "`{forbidden}` breaks shared memory or real time"
        );
    }
}
