//! `systemd/ehas-hil.service` passes `systemd-analyze verify` with no complaint.
//!
//! `systemd-analyze verify` works without a running systemd and prints one line per directive
//! it cannot parse (unknown key, bad value) while still exiting 0, so the tests require its
//! output (stdout and stderr) to be empty. The unit's ExecStart points at the installed path
//! /usr/local/bin/ehas-hil, which `verify` checks for; the tests verify a copy whose ExecStart
//! names the binary cargo just built, and the shipped file as it is with only the
//! "not executable" line about /usr/local/bin/ehas-hil tolerated (when that file is absent).
//!
//! Also: the unit runs no thread but the loop's at the loop's SCHED_FIFO priority (and the
//! plant itself keeps its other threads below the loop when started real-time), and every
//! file the unit names exists in the repository or is installed by systemd/README.md.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::IoxController;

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
        ("KillMode=mixed", "KillMode=mixd"),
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

/// The directives of `unit` (comments skipped) as (key, value).
fn directives(unit: &str) -> Vec<(String, String)> {
    unit.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with(';'))
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect()
}

fn gt_fuel() -> HilConfig {
    HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).expect("gt-fuel.toml")
}

#[test]
fn the_unit_runs_no_thread_at_the_loops_real_time_priority() {
    let loop_prio = gt_fuel().server.rt.priority as i64;
    let d = directives(UNIT);
    let get = |k: &str| d.iter().find(|(key, _)| key == k).map(|(_, v)| v.as_str());
    let policy = get("CPUSchedulingPolicy").unwrap_or("other");
    if matches!(policy, "fifo" | "rr") {
        let prio: i64 = get("CPUSchedulingPriority")
            .and_then(|p| p.parse().ok())
            .unwrap_or(1);
        assert!(
            prio < loop_prio,
            "CPUSchedulingPolicy={policy} at {prio}: the non-real-time thread would run at the loop's priority ({loop_prio}) or above"
        );
    }
    // the plant still gets to raise its loop thread
    assert!(d.contains(&("LimitRTPRIO".into(), "95".into())));
}

/// (policy, rt_priority) of a thread from its /proc stat line.
fn sched_of(stat: &str) -> Option<(u32, u32)> {
    // "tid (comm) state ppid ...": fields after the comm, field 3 at index 0
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let rt_priority = f.get(40 - 3)?.parse().ok()?;
    let policy = f.get(41 - 3)?.parse().ok()?;
    Some((policy, rt_priority))
}

#[test]
fn started_real_time_at_the_loops_priority_only_the_loop_thread_stays_real_time() {
    let prio = gt_fuel().server.rt.priority;
    let permitted = Command::new("chrt")
        .args(["-f", "1", "true"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !permitted {
        // needs chrt (util-linux) and CAP_SYS_NICE or RLIMIT_RTPRIO: say so, loudly
        eprintln!(
            "SKIPPED: `chrt -f` is not permitted here; this test needs root or RLIMIT_RTPRIO"
        );
        return;
    }
    let prefix = format!("test/sched-{}", std::process::id());
    let set = format!("ipc.service_prefix=\"{prefix}\"");
    let out_dir =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("sched-{}", std::process::id()));
    // as a unit with CPUSchedulingPolicy=fifo, CPUSchedulingPriority=<loop's> would start it
    let child = Command::new("chrt")
        .args(["-f", &prio.to_string()])
        .arg(built_bin())
        .args(["run", "--duration", "4s", "--set", &set, "--out"])
        .arg(&out_dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("chrt runs the plant");
    let pid = child.id();
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[set]).expect("config");
    let ctl =
        IoxController::connect(&cfg, "sched-watch", Duration::from_secs(20)).expect("plant up");
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(20) {
        if let Ok(Some(f)) = ctl.wait_feedback(Duration::from_millis(100)) {
            if f.header.tick > 100 {
                break;
            }
        }
    }
    let mut threads = Vec::new();
    for e in std::fs::read_dir(format!("/proc/{pid}/task"))
        .expect("task dir")
        .flatten()
    {
        let comm = std::fs::read_to_string(e.path().join("comm")).unwrap_or_default();
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        if let Some(s) = sched_of(&stat) {
            threads.push((comm.trim().to_string(), s));
        }
    }
    let out = child.wait_with_output().expect("plant ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let _ = std::fs::remove_dir_all(&out_dir);
    assert!(out.status.success(), "{stderr}");
    let (fifo, other) = (libc::SCHED_FIFO as u32, libc::SCHED_OTHER as u32);
    assert!(
        threads
            .iter()
            .any(|(c, s)| c == "ehas-rt" && *s == (fifo, prio as u32)),
        "the loop thread is not SCHED_FIFO {prio}: {threads:?}"
    );
    for (comm, (policy, p)) in &threads {
        if comm != "ehas-rt" {
            assert_eq!(
                (*policy, *p),
                (other, 0),
                "thread {comm:?} runs at policy {policy} priority {p}: {threads:?}"
            );
        }
    }
    assert!(stderr.contains("switched to SCHED_OTHER"), "{stderr}");
}

/// Every file the unit names: a repository path must exist; an installed path must be an
/// install destination in systemd/README.md.
#[test]
fn every_file_the_unit_names_exists_or_is_installed() {
    let install = include_str!("../systemd/README.md");
    // brace lists as in /etc/ehas-hil/{a,b}
    let expand = |t: &str| -> Vec<String> {
        match (t.find('{'), t.find('}')) {
            (Some(a), Some(b)) if a < b => t[a + 1..b]
                .split(',')
                .map(|x| format!("{}{}{}", &t[..a], x, &t[b + 1..]))
                .collect(),
            _ => vec![t.to_string()],
        }
    };
    let mut checked = 0;
    let mut missing = Vec::new();
    for raw in UNIT.split(|c: char| c.is_whitespace() || c == '(' || c == '"' || c == '`') {
        let raw = raw.trim_end_matches(['.', ',', ')', ':', ';', '`']);
        let raw = raw.strip_prefix("file://").unwrap_or(raw);
        let raw = raw.split_once('=').map_or(raw, |(_, v)| v);
        for t in expand(raw) {
            let repo_rel = [
                "systemd/",
                "docs/",
                "tools/",
                "tests/",
                "src/",
                "hil-config/",
            ]
            .iter()
            .any(|p| t.starts_with(p));
            let installed = [
                "/usr/local/",
                "/etc/ehas-hil/",
                "/usr/lib/",
                "/etc/udev/",
                "/etc/systemd/",
            ]
            .iter()
            .any(|p| t.starts_with(p));
            if repo_rel {
                checked += 1;
                if !Path::new(&t).exists() {
                    missing.push(format!("{t} (not in the repository)"));
                }
            } else if installed && !t.ends_with('/') {
                checked += 1;
                let (dir, base) = t.rsplit_once('/').unwrap_or(("", &t));
                let by_name = install.contains(&format!("{dir}/")) && install.contains(base);
                if !install.contains(&t) && !by_name {
                    missing.push(format!("{t} (not installed by systemd/README.md)"));
                }
            }
        }
    }
    assert!(checked >= 8, "only {checked} paths found in the unit");
    assert!(
        missing.is_empty(),
        "the unit names files that do not exist: {missing:?}"
    );
}
