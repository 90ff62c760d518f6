//! Settings of the real-time plant server: optional sections of the parameter file, each key
//! with a documented default, validated as strictly as the physics.

use serde::Serialize;

use super::{ConfigError, Reader};

/// What the plant does with missed cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunPolicy {
    /// Skip to the next deadline still in the future, keeping the phase; one model step per
    /// executed cycle (simulated time falls behind wall time by the missed cycles).
    Skip,
    /// Run extra model steps (up to `max_catch_up_ticks` per wake-up) so simulated time keeps
    /// pace with wall time.
    CatchUp,
}

/// What the stale-command watchdog applies once it trips.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WatchdogAction {
    /// Keep applying the last valid command.
    Hold,
    /// Null current (valve centred), load and pressures as last commanded.
    Null,
    /// A configured fail-safe current, mA.
    FailSafe(f64),
}

/// What the plant does when its model goes non-finite or leaves its physical bounds
/// (see [`crate::model::validity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelInvalidAction {
    /// Keep running: publish the last valid state, flagged `FB_MODEL_INVALID`, from then on.
    Hold,
    /// Publish the last valid state flagged once, then stop the plant (exit non-zero).
    Halt,
}

impl ModelInvalidAction {
    /// The name used in configuration files.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelInvalidAction::Hold => "hold",
            ModelInvalidAction::Halt => "halt",
        }
    }
}

/// Real-time thread settings (`[rt]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RtSettings {
    /// SCHED_FIFO priority, 1..=99 (default 80).
    pub priority: u8,
    /// CPUs the RT thread is pinned to (empty: no pinning).
    pub cpu_affinity: Vec<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) (default true).
    pub lock_memory: bool,
    /// Bytes of stack touched at start so the loop never faults a stack page (default 256 KiB).
    pub prefault_stack_bytes: usize,
    /// Hold /dev/cpu_dma_latency open at 0 while running (default true).
    pub cpu_dma_latency: bool,
    /// Fail instead of warning when SCHED_FIFO, mlockall or affinity is not permitted.
    pub strict: bool,
    /// Overrun policy (default skip).
    pub overrun: OverrunPolicy,
    /// Extra steps per wake-up allowed by `catch_up` (default 10).
    pub max_catch_up_ticks: u32,
    /// Stop after this many missed cycles (0: never; default 0).
    pub halt_after_misses: u64,
    /// What to do when the model goes invalid (default halt).
    pub on_model_invalid: ModelInvalidAction,
}

/// IPC settings (`[ipc]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IpcSettings {
    /// Service name prefix: services are `<prefix>/command`, `/feedback`, `/feedback-ready`,
    /// `/status`, `/shadow` (default `ehas/<name>`).
    pub service_prefix: String,
    /// iceoryx2 configuration file, relative to the parameter file (default `iceoryx2.toml`
    /// beside it; empty string: iceoryx2's built-in defaults).
    pub iceoryx2_config: String,
}

/// Stale-command watchdog (`[watchdog]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WatchdogSettings {
    /// A command older than this trips the watchdog, s (default 0.05).
    pub timeout_s: f64,
    /// What to apply when tripped (default null).
    pub action: WatchdogAction,
}

/// Command validation limits (`[limits]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LimitSettings {
    /// Largest |current| accepted, mA (default 100).
    pub max_current_ma: f64,
    /// Largest |load| accepted, N (default 1e6).
    pub max_load_n: f64,
    /// Largest supply or return pressure accepted, Pa (default 1e8).
    pub max_pressure_pa: f64,
}

/// Telemetry (`[telemetry]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TelemetrySettings {
    /// Seconds between periodic report lines (default 5).
    pub report_interval_s: f64,
    /// Capacity of the RT -> non-RT record ring, ticks (default 16384).
    pub ring_capacity: usize,
    /// Highest value the histograms hold, ns; larger values saturate (default 10 s).
    pub histogram_max_ns: u64,
}

/// Soak pass/fail thresholds (`[soak]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakSettings {
    /// Most missed cycles from compute overruns (ours) allowed (default 0).
    pub max_compute_overruns: u64,
    /// Most missed cycles from late wake-ups (the OS), % of ticks (default 2).
    pub max_late_wakeup_pct: f64,
    /// Largest wake-up lateness p99 allowed, us (default 500).
    pub max_wakeup_p99_us: f64,
    /// Largest controller round trip p99 allowed, us (default 3000).
    pub max_round_trip_p99_us: f64,
    /// Largest tracking RMS error allowed, mm (default 5).
    pub max_tracking_rms_mm: f64,
}

/// Every server section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServerSettings {
    /// `[rt]`.
    pub rt: RtSettings,
    /// `[ipc]`.
    pub ipc: IpcSettings,
    /// `[watchdog]`.
    pub watchdog: WatchdogSettings,
    /// `[limits]`.
    pub limits: LimitSettings,
    /// `[telemetry]`.
    pub telemetry: TelemetrySettings,
    /// `[soak]`.
    pub soak: SoakSettings,
}

impl ServerSettings {
    /// The defaults for a parameter set called `name`.
    pub fn defaults(name: &str) -> Self {
        ServerSettings {
            rt: RtSettings {
                priority: 80,
                cpu_affinity: Vec::new(),
                lock_memory: true,
                prefault_stack_bytes: 256 * 1024,
                cpu_dma_latency: true,
                strict: false,
                overrun: OverrunPolicy::Skip,
                max_catch_up_ticks: 10,
                halt_after_misses: 0,
                on_model_invalid: ModelInvalidAction::Halt,
            },
            ipc: IpcSettings {
                service_prefix: format!("ehas/{name}"),
                iceoryx2_config: "iceoryx2.toml".into(),
            },
            watchdog: WatchdogSettings {
                timeout_s: 0.05,
                action: WatchdogAction::Null,
            },
            limits: LimitSettings {
                max_current_ma: 100.0,
                max_load_n: 1e6,
                max_pressure_pa: 1e8,
            },
            telemetry: TelemetrySettings {
                report_interval_s: 5.0,
                ring_capacity: 16384,
                histogram_max_ns: 10_000_000_000,
            },
            soak: SoakSettings {
                max_compute_overruns: 0,
                max_late_wakeup_pct: 2.0,
                max_wakeup_p99_us: 500.0,
                max_round_trip_p99_us: 3000.0,
                max_tracking_rms_mm: 5.0,
            },
        }
    }

    /// Reads the optional server sections from `root` (defaults where absent).
    pub fn read(
        root: &mut Reader<'_>,
        name: &str,
        tick_s: f64,
    ) -> Result<ServerSettings, ConfigError> {
        let mut s = ServerSettings::defaults(name);
        if let Some(mut r) = root.opt_section("rt")? {
            if let Some(p) = r.opt_f64("priority")? {
                if !(1.0..=99.0).contains(&p) || p.fract() != 0.0 {
                    return Err(r.invalid("priority", p, "must be a whole number in 1..=99"));
                }
                s.rt.priority = p as u8;
            }
            if r.has("cpu_affinity") {
                let cpus = r.f64_array("cpu_affinity")?;
                let mut out = Vec::new();
                for (i, c) in cpus.iter().enumerate() {
                    if *c < 0.0 || c.fract() != 0.0 || *c > 4095.0 {
                        return Err(r.invalid(
                            &format!("cpu_affinity[{i}]"),
                            c,
                            "must be a CPU number 0..=4095",
                        ));
                    }
                    out.push(*c as usize);
                }
                s.rt.cpu_affinity = out;
            }
            if let Some(b) = r.opt_bool("lock_memory")? {
                s.rt.lock_memory = b;
            }
            if let Some(n) = r.opt_f64("prefault_stack_bytes")? {
                if !(0.0..=64.0 * 1024.0 * 1024.0).contains(&n) || n.fract() != 0.0 {
                    return Err(r.invalid(
                        "prefault_stack_bytes",
                        n,
                        "must be a whole number of bytes, at most 64 MiB",
                    ));
                }
                s.rt.prefault_stack_bytes = n as usize;
            }
            if let Some(b) = r.opt_bool("cpu_dma_latency")? {
                s.rt.cpu_dma_latency = b;
            }
            if let Some(b) = r.opt_bool("strict")? {
                s.rt.strict = b;
            }
            if r.has("overrun") {
                s.rt.overrun = match r.choice("overrun", &["skip", "catch_up"])? {
                    "catch_up" => OverrunPolicy::CatchUp,
                    _ => OverrunPolicy::Skip,
                };
            }
            if let Some(n) = r.opt_f64("max_catch_up_ticks")? {
                if !(1.0..=10_000.0).contains(&n) || n.fract() != 0.0 {
                    return Err(r.invalid(
                        "max_catch_up_ticks",
                        n,
                        "must be a whole number in 1..=10000",
                    ));
                }
                s.rt.max_catch_up_ticks = n as u32;
            }
            if let Some(n) = r.opt_f64("halt_after_misses")? {
                if n < 0.0 || n.fract() != 0.0 {
                    return Err(r.invalid(
                        "halt_after_misses",
                        n,
                        "must be a whole number >= 0 (0: never)",
                    ));
                }
                s.rt.halt_after_misses = n as u64;
            }
            if r.has("on_model_invalid") {
                s.rt.on_model_invalid = match r.choice("on_model_invalid", &["hold", "halt"])? {
                    "hold" => ModelInvalidAction::Hold,
                    _ => ModelInvalidAction::Halt,
                };
            }
            r.finish()?;
        }
        if let Some(mut r) = root.opt_section("ipc")? {
            if let Some(p) = r.opt_str("service_prefix")? {
                let ok = !p.is_empty()
                    && p.len() <= 200
                    && p.chars()
                        .all(|c| c.is_ascii_alphanumeric() || "/-_.".contains(c))
                    && !p.starts_with('/')
                    && !p.ends_with('/');
                if !ok {
                    return Err(r.invalid(
                        "service_prefix",
                        format!("{p:?}"),
                        "must be 1-200 characters of [A-Za-z0-9/-_.], not starting or ending with /",
                    ));
                }
                s.ipc.service_prefix = p.to_string();
            }
            if let Some(p) = r.opt_str("iceoryx2_config")? {
                s.ipc.iceoryx2_config = p.to_string();
            }
            r.finish()?;
        }
        if let Some(mut r) = root.opt_section("watchdog")? {
            if let Some(t) = r.opt_f64("timeout_s")? {
                if t < tick_s {
                    return Err(r.invalid(
                        "timeout_s",
                        t,
                        format!("must be >= simulation.tick_s ({tick_s})"),
                    ));
                }
                s.watchdog.timeout_s = t;
            }
            let fail_safe = r.opt_f64("fail_safe_current_ma")?;
            if r.has("action") {
                s.watchdog.action = match r.choice("action", &["hold", "null", "fail_safe"])? {
                    "hold" => WatchdogAction::Hold,
                    "fail_safe" => match fail_safe {
                        Some(i) => WatchdogAction::FailSafe(i),
                        None => {
                            return Err(r.invalid(
                                "action",
                                "\"fail_safe\"",
                                "needs watchdog.fail_safe_current_ma",
                            ))
                        }
                    },
                    _ => WatchdogAction::Null,
                };
            }
            r.finish()?;
        }
        if let Some(mut r) = root.opt_section("limits")? {
            for (key, slot) in [
                ("max_current_ma", &mut s.limits.max_current_ma),
                ("max_load_n", &mut s.limits.max_load_n),
                ("max_pressure_pa", &mut s.limits.max_pressure_pa),
            ] {
                if let Some(v) = r.opt_f64(key)? {
                    if v <= 0.0 {
                        return Err(r.invalid(key, v, "must be > 0"));
                    }
                    *slot = v;
                }
            }
            r.finish()?;
        }
        if let Some(mut r) = root.opt_section("telemetry")? {
            if let Some(v) = r.opt_f64("report_interval_s")? {
                if v <= 0.0 {
                    return Err(r.invalid("report_interval_s", v, "must be > 0"));
                }
                s.telemetry.report_interval_s = v;
            }
            if let Some(v) = r.opt_f64("ring_capacity")? {
                if !(16.0..=16_777_216.0).contains(&v) || v.fract() != 0.0 {
                    return Err(r.invalid(
                        "ring_capacity",
                        v,
                        "must be a whole number in 16..=16777216",
                    ));
                }
                s.telemetry.ring_capacity = v as usize;
            }
            if let Some(v) = r.opt_f64("histogram_max_ns")? {
                if !(1e6..=1e12).contains(&v) {
                    return Err(r.invalid("histogram_max_ns", v, "must be in 1e6..=1e12 ns"));
                }
                s.telemetry.histogram_max_ns = v as u64;
            }
            r.finish()?;
        }
        if let Some(mut r) = root.opt_section("soak")? {
            if let Some(n) = r.opt_f64("max_compute_overruns")? {
                if n < 0.0 || n.fract() != 0.0 {
                    return Err(r.invalid(
                        "max_compute_overruns",
                        n,
                        "must be a whole number >= 0",
                    ));
                }
                s.soak.max_compute_overruns = n as u64;
            }
            for (key, slot) in [
                ("max_late_wakeup_pct", &mut s.soak.max_late_wakeup_pct),
                ("max_wakeup_p99_us", &mut s.soak.max_wakeup_p99_us),
                ("max_round_trip_p99_us", &mut s.soak.max_round_trip_p99_us),
                ("max_tracking_rms_mm", &mut s.soak.max_tracking_rms_mm),
            ] {
                if let Some(v) = r.opt_f64(key)? {
                    if v < 0.0 {
                        return Err(r.invalid(key, v, "must be >= 0"));
                    }
                    *slot = v;
                }
            }
            r.finish()?;
        }
        Ok(s)
    }

    /// The sections as TOML tables, for [`super::HilConfig::to_toml`].
    pub fn to_tables(&self) -> Vec<(&'static str, toml::Table)> {
        use toml::Value as V;
        let t = |items: Vec<(&str, V)>| -> toml::Table {
            items.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
        };
        let rt = &self.rt;
        let (action, fail_safe) = match self.watchdog.action {
            WatchdogAction::Hold => ("hold", None),
            WatchdogAction::Null => ("null", None),
            WatchdogAction::FailSafe(i) => ("fail_safe", Some(i)),
        };
        let mut wd = t(vec![
            ("timeout_s", V::Float(self.watchdog.timeout_s)),
            ("action", V::String(action.into())),
        ]);
        if let Some(i) = fail_safe {
            wd.insert("fail_safe_current_ma".into(), V::Float(i));
        }
        vec![
            (
                "rt",
                t(vec![
                    ("priority", V::Integer(rt.priority as i64)),
                    (
                        "cpu_affinity",
                        V::Array(
                            rt.cpu_affinity
                                .iter()
                                .map(|c| V::Integer(*c as i64))
                                .collect(),
                        ),
                    ),
                    ("lock_memory", V::Boolean(rt.lock_memory)),
                    (
                        "prefault_stack_bytes",
                        V::Integer(rt.prefault_stack_bytes as i64),
                    ),
                    ("cpu_dma_latency", V::Boolean(rt.cpu_dma_latency)),
                    ("strict", V::Boolean(rt.strict)),
                    (
                        "overrun",
                        V::String(match rt.overrun {
                            OverrunPolicy::Skip => "skip".into(),
                            OverrunPolicy::CatchUp => "catch_up".into(),
                        }),
                    ),
                    (
                        "max_catch_up_ticks",
                        V::Integer(rt.max_catch_up_ticks as i64),
                    ),
                    ("halt_after_misses", V::Integer(rt.halt_after_misses as i64)),
                    (
                        "on_model_invalid",
                        V::String(rt.on_model_invalid.as_str().into()),
                    ),
                ]),
            ),
            (
                "ipc",
                t(vec![
                    ("service_prefix", V::String(self.ipc.service_prefix.clone())),
                    (
                        "iceoryx2_config",
                        V::String(self.ipc.iceoryx2_config.clone()),
                    ),
                ]),
            ),
            ("watchdog", wd),
            (
                "limits",
                t(vec![
                    ("max_current_ma", V::Float(self.limits.max_current_ma)),
                    ("max_load_n", V::Float(self.limits.max_load_n)),
                    ("max_pressure_pa", V::Float(self.limits.max_pressure_pa)),
                ]),
            ),
            (
                "telemetry",
                t(vec![
                    (
                        "report_interval_s",
                        V::Float(self.telemetry.report_interval_s),
                    ),
                    (
                        "ring_capacity",
                        V::Integer(self.telemetry.ring_capacity as i64),
                    ),
                    (
                        "histogram_max_ns",
                        V::Integer(self.telemetry.histogram_max_ns as i64),
                    ),
                ]),
            ),
        ]
    }
}
