//! Settings of the real-time plant server: optional sections of the parameter file, each key
//! with a documented default, validated as strictly as the physics.

use serde::{Deserialize, Serialize, Serializer};

use super::de::{Check, Ctx};
use super::ConfigError;

/// What the plant does with missed cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// Microseconds before each deadline at which the loop stops sleeping and spins on the
    /// clock until the deadline (0, the default: one sleep to the deadline). At most half the
    /// period; each microsecond is a microsecond of CPU per tick.
    pub spin_before_deadline_us: u64,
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
    /// `fail_safe_current_ma` as configured, mA (kept with any action, so that the written
    /// configuration keeps it; `action` holds the value in force).
    pub fail_safe_current_ma: Option<f64>,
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
                spin_before_deadline_us: 0,
            },
            ipc: IpcSettings {
                service_prefix: format!("ehas/{name}"),
                iceoryx2_config: "iceoryx2.toml".into(),
            },
            watchdog: WatchdogSettings {
                timeout_s: 0.05,
                action: WatchdogAction::Null,
                fail_safe_current_ma: None,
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
}

// ---------------------------------------------------------------------------------------------
// The server sections of a file, listed once. A parameter file, an on/off parameter file and a
// rig each end with them; serde's `flatten` cannot share one struct between them here, since
// it reads a flattened struct as a map of buffered values: the keys, values and known-key
// lists of the errors (`deny_unknown_fields`, `super::de`) would be lost.

/// Declares a struct whose fields end with the server sections (`rt`, `ipc`, `watchdog`,
/// `limits`, `telemetry`, `soak`: each an optional `...Section` of this module), the one list
/// of them. `server_sections!(part: <struct>)` declares a file that holds them, with
/// `server()` (its server sections, a [`ServerFile`]) and `without_server()`;
/// `server_sections!(file: <struct with no fields>)` declares [`ServerFile`] itself, with
/// `SECTIONS` (their names, in file order); `server_sections!(literal: <struct literal of the
/// other fields, trailing comma>, <a ServerFile>)` is a value of such a file.
macro_rules! server_sections {
    (@expand file [$(#[$attr:meta])* pub struct $name:ident {}] $($field:ident: $section:ident,)*) => {
        $(#[$attr])*
        pub struct $name {
            $(
                #[doc = concat!("`[", stringify!($field), "]` (optional).")]
                pub $field: Option<$crate::config::server::$section>,
            )*
        }

        impl $name {
            /// The server sections' names, in file order.
            pub const SECTIONS: &'static [&'static str] = &[$(stringify!($field)),*];
        }
    };
    (@expand part [$(#[$attr:meta])* pub struct $name:ident { $($body:tt)* }] $($field:ident: $section:ident,)*) => {
        $(#[$attr])*
        pub struct $name {
            $($body)*
            $(
                #[doc = concat!("`[", stringify!($field), "]` (optional).")]
                pub $field: Option<$crate::config::server::$section>,
            )*
        }

        impl $name {
            /// The server sections as written.
            pub fn server(&self) -> $crate::config::server::ServerFile {
                $crate::config::server::ServerFile {
                    $($field: self.$field.clone(),)*
                }
            }

            /// This file without its server sections (its plant sections only).
            pub fn without_server(mut self) -> Self {
                $(self.$field = None;)*
                self
            }
        }
    };
    (@expand literal [$name:ident { $($body:tt)* }, $server:expr] $($field:ident: $section:ident,)*) => {{
        let server: $crate::config::server::ServerFile = $server;
        $name {
            $($body)*
            $($field: server.$field,)*
        }
    }};
    ($kind:ident: $($item:tt)*) => {
        $crate::config::server::server_sections! {
            @expand $kind [$($item)*]
            rt: RtSection,
            ipc: IpcSection,
            watchdog: WatchdogSection,
            limits: LimitSection,
            telemetry: TelemetrySection,
            soak: SoakSection,
        }
    };
}
pub(crate) use server_sections;

server_sections! { file:
    /// The server sections of a file (a parameter set's or a rig's), as written.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct ServerFile {}
}

impl ServerFile {
    /// The sections that resolve to `s` (every section, every key written).
    pub fn of(s: &ServerSettings) -> ServerFile {
        ServerFile {
            rt: Some(RtSection::of(&s.rt)),
            ipc: Some(IpcSection::of(&s.ipc)),
            watchdog: Some(WatchdogSection::of(&s.watchdog)),
            limits: Some(LimitSection::of(&s.limits)),
            telemetry: Some(TelemetrySection::of(&s.telemetry)),
            soak: Some(SoakSection::of(&s.soak)),
        }
    }

    /// Resolves the server sections of a plant called `name` whose tick is `tick_s` (each
    /// absent section, and each absent key, takes its default).
    pub fn resolve(
        &self,
        ctx: &Ctx<'_>,
        name: &str,
        tick_s: f64,
    ) -> Result<ServerSettings, ConfigError> {
        let d = ServerSettings::defaults(name);
        Ok(ServerSettings {
            rt: resolve_opt(ctx, "rt", &self.rt, d.rt, |s, c, d| s.resolve(c, d, tick_s))?,
            ipc: resolve_opt(ctx, "ipc", &self.ipc, d.ipc, IpcSection::resolve)?,
            watchdog: resolve_opt(ctx, "watchdog", &self.watchdog, d.watchdog, |s, c, d| {
                s.resolve(c, d, tick_s)
            })?,
            limits: resolve_opt(ctx, "limits", &self.limits, d.limits, LimitSection::resolve)?,
            telemetry: resolve_opt(
                ctx,
                "telemetry",
                &self.telemetry,
                d.telemetry,
                TelemetrySection::resolve,
            )?,
            soak: resolve_opt(ctx, "soak", &self.soak, d.soak, SoakSection::resolve)?,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// The sections as written in the file: every key optional (absent: the default). They are the
// schema of these sections, read with `deny_unknown_fields` and written back by
// `HilConfig::to_toml` from the resolved settings, so reading and writing cannot drift apart.
// To add a key: a field in the section struct, in the settings struct and its default, and one
// line in each of `resolve` and `of`.

/// Serializes a whole number held as `f64` (counts, bytes, priorities) as a TOML integer.
fn whole<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.serialize_i64(*x as i64),
        None => s.serialize_none(),
    }
}

/// Serializes a list of whole numbers held as `f64` as TOML integers.
fn whole_list<S: Serializer>(v: &Option<Vec<f64>>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(xs) => s.collect_seq(xs.iter().map(|x| *x as i64)),
        None => s.serialize_none(),
    }
}

/// `[rt]` as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtSection {
    /// See [`RtSettings::priority`].
    #[serde(serialize_with = "whole")]
    pub priority: Option<f64>,
    /// See [`RtSettings::cpu_affinity`].
    #[serde(serialize_with = "whole_list")]
    pub cpu_affinity: Option<Vec<f64>>,
    /// See [`RtSettings::lock_memory`].
    pub lock_memory: Option<bool>,
    /// See [`RtSettings::prefault_stack_bytes`].
    #[serde(serialize_with = "whole")]
    pub prefault_stack_bytes: Option<f64>,
    /// See [`RtSettings::cpu_dma_latency`].
    pub cpu_dma_latency: Option<bool>,
    /// See [`RtSettings::strict`].
    pub strict: Option<bool>,
    /// See [`RtSettings::overrun`].
    pub overrun: Option<OverrunPolicy>,
    /// See [`RtSettings::max_catch_up_ticks`].
    #[serde(serialize_with = "whole")]
    pub max_catch_up_ticks: Option<f64>,
    /// See [`RtSettings::halt_after_misses`].
    #[serde(serialize_with = "whole")]
    pub halt_after_misses: Option<f64>,
    /// See [`RtSettings::on_model_invalid`].
    pub on_model_invalid: Option<ModelInvalidAction>,
    /// See [`RtSettings::spin_before_deadline_us`].
    #[serde(serialize_with = "whole")]
    pub spin_before_deadline_us: Option<f64>,
}

impl RtSection {
    /// Validates the keys present over `d` (the defaults); `tick_s` bounds the spin.
    pub fn resolve(
        &self,
        c: Check<'_>,
        d: RtSettings,
        tick_s: f64,
    ) -> Result<RtSettings, ConfigError> {
        let mut s = d;
        if let Some(p) = self.priority {
            s.priority =
                c.whole("priority", p, 1.0, 99.0, "must be a whole number in 1..=99")? as u8;
        }
        if let Some(cpus) = &self.cpu_affinity {
            let mut out = Vec::with_capacity(cpus.len());
            for (i, cpu) in cpus.iter().enumerate() {
                let n = c.whole(
                    &format!("cpu_affinity[{i}]"),
                    *cpu,
                    0.0,
                    4095.0,
                    "must be a CPU number 0..=4095",
                )?;
                out.push(n as usize);
            }
            s.cpu_affinity = out;
        }
        if let Some(b) = self.lock_memory {
            s.lock_memory = b;
        }
        if let Some(n) = self.prefault_stack_bytes {
            s.prefault_stack_bytes = c.whole(
                "prefault_stack_bytes",
                n,
                0.0,
                64.0 * 1024.0 * 1024.0,
                "must be a whole number of bytes, at most 64 MiB",
            )? as usize;
        }
        if let Some(b) = self.cpu_dma_latency {
            s.cpu_dma_latency = b;
        }
        if let Some(b) = self.strict {
            s.strict = b;
        }
        if let Some(o) = self.overrun {
            s.overrun = o;
        }
        if let Some(n) = self.max_catch_up_ticks {
            s.max_catch_up_ticks = c.whole(
                "max_catch_up_ticks",
                n,
                1.0,
                10_000.0,
                "must be a whole number in 1..=10000",
            )? as u32;
        }
        if let Some(n) = self.halt_after_misses {
            s.halt_after_misses = c.whole(
                "halt_after_misses",
                n,
                0.0,
                f64::MAX,
                "must be a whole number >= 0 (0: never)",
            )?;
        }
        if let Some(a) = self.on_model_invalid {
            s.on_model_invalid = a;
        }
        if let Some(us) = self.spin_before_deadline_us {
            let half_us = (tick_s * 1e6 / 2.0).floor();
            s.spin_before_deadline_us = c.whole(
                "spin_before_deadline_us",
                us,
                0.0,
                half_us,
                &format!(
                    "must be a whole number of microseconds in 0..={half_us} (at most half of simulation.tick_s = {tick_s} s; 0 = no spin)"
                ),
            )?;
        }
        Ok(s)
    }

    /// The section that resolves to `s` (every key written).
    pub fn of(s: &RtSettings) -> Self {
        RtSection {
            priority: Some(s.priority as f64),
            cpu_affinity: Some(s.cpu_affinity.iter().map(|c| *c as f64).collect()),
            lock_memory: Some(s.lock_memory),
            prefault_stack_bytes: Some(s.prefault_stack_bytes as f64),
            cpu_dma_latency: Some(s.cpu_dma_latency),
            strict: Some(s.strict),
            overrun: Some(s.overrun),
            max_catch_up_ticks: Some(s.max_catch_up_ticks as f64),
            halt_after_misses: Some(s.halt_after_misses as f64),
            on_model_invalid: Some(s.on_model_invalid),
            spin_before_deadline_us: Some(s.spin_before_deadline_us as f64),
        }
    }
}

/// `[ipc]` as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IpcSection {
    /// See [`IpcSettings::service_prefix`].
    pub service_prefix: Option<String>,
    /// See [`IpcSettings::iceoryx2_config`].
    pub iceoryx2_config: Option<String>,
}

impl IpcSection {
    /// Validates the keys present over `d` (the defaults).
    pub fn resolve(&self, c: Check<'_>, d: IpcSettings) -> Result<IpcSettings, ConfigError> {
        let mut s = d;
        if let Some(p) = &self.service_prefix {
            let ok = !p.is_empty()
                && p.len() <= 200
                && p.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "/-_.".contains(c))
                && !p.starts_with('/')
                && !p.ends_with('/');
            if !ok {
                return Err(c.invalid(
                    "service_prefix",
                    format!("{p:?}"),
                    "must be 1-200 characters of [A-Za-z0-9/-_.], not starting or ending with /",
                ));
            }
            s.service_prefix = p.clone();
        }
        if let Some(p) = &self.iceoryx2_config {
            s.iceoryx2_config = p.clone();
        }
        Ok(s)
    }

    /// The section that resolves to `s` (every key written).
    pub fn of(s: &IpcSettings) -> Self {
        IpcSection {
            service_prefix: Some(s.service_prefix.clone()),
            iceoryx2_config: Some(s.iceoryx2_config.clone()),
        }
    }
}

/// The `watchdog.action` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WatchdogActionName {
    /// [`WatchdogAction::Hold`].
    Hold,
    /// [`WatchdogAction::Null`].
    Null,
    /// [`WatchdogAction::FailSafe`] with `fail_safe_current_ma`.
    FailSafe,
}

/// `[watchdog]` as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WatchdogSection {
    /// See [`WatchdogSettings::timeout_s`].
    pub timeout_s: Option<f64>,
    /// See [`WatchdogSettings::action`].
    pub action: Option<WatchdogActionName>,
    /// The current of `action = "fail_safe"`, mA.
    pub fail_safe_current_ma: Option<f64>,
}

impl WatchdogSection {
    /// Validates the keys present over `d` (the defaults); `tick_s` bounds the timeout.
    pub fn resolve(
        &self,
        c: Check<'_>,
        d: WatchdogSettings,
        tick_s: f64,
    ) -> Result<WatchdogSettings, ConfigError> {
        let mut s = d;
        if let Some(t) = self.timeout_s {
            if t < tick_s {
                return Err(c.invalid(
                    "timeout_s",
                    t,
                    format!("must be >= simulation.tick_s ({tick_s})"),
                ));
            }
            s.timeout_s = t;
        }
        if self.fail_safe_current_ma.is_some() {
            s.fail_safe_current_ma = self.fail_safe_current_ma;
        }
        if let Some(a) = self.action {
            s.action = match a {
                WatchdogActionName::Hold => WatchdogAction::Hold,
                WatchdogActionName::Null => WatchdogAction::Null,
                WatchdogActionName::FailSafe => match self.fail_safe_current_ma {
                    Some(i) => WatchdogAction::FailSafe(i),
                    None => {
                        return Err(c.invalid(
                            "action",
                            "\"fail_safe\"",
                            "needs watchdog.fail_safe_current_ma",
                        ))
                    }
                },
            };
        }
        Ok(s)
    }

    /// The section that resolves to `s` (every key written; the fail-safe current when one
    /// is configured).
    pub fn of(s: &WatchdogSettings) -> Self {
        let (action, fail_safe_current_ma) = match s.action {
            WatchdogAction::Hold => (WatchdogActionName::Hold, s.fail_safe_current_ma),
            WatchdogAction::Null => (WatchdogActionName::Null, s.fail_safe_current_ma),
            WatchdogAction::FailSafe(i) => (WatchdogActionName::FailSafe, Some(i)),
        };
        WatchdogSection {
            timeout_s: Some(s.timeout_s),
            action: Some(action),
            fail_safe_current_ma,
        }
    }
}

/// `[limits]` as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSection {
    /// See [`LimitSettings::max_current_ma`].
    pub max_current_ma: Option<f64>,
    /// See [`LimitSettings::max_load_n`].
    pub max_load_n: Option<f64>,
    /// See [`LimitSettings::max_pressure_pa`].
    pub max_pressure_pa: Option<f64>,
}

impl LimitSection {
    /// Validates the keys present over `d` (the defaults).
    pub fn resolve(&self, c: Check<'_>, d: LimitSettings) -> Result<LimitSettings, ConfigError> {
        let pos = |key: &str, v: Option<f64>, default: f64| match v {
            Some(x) => c.positive(key, x),
            None => Ok(default),
        };
        Ok(LimitSettings {
            max_current_ma: pos("max_current_ma", self.max_current_ma, d.max_current_ma)?,
            max_load_n: pos("max_load_n", self.max_load_n, d.max_load_n)?,
            max_pressure_pa: pos("max_pressure_pa", self.max_pressure_pa, d.max_pressure_pa)?,
        })
    }

    /// The section that resolves to `s` (every key written).
    pub fn of(s: &LimitSettings) -> Self {
        LimitSection {
            max_current_ma: Some(s.max_current_ma),
            max_load_n: Some(s.max_load_n),
            max_pressure_pa: Some(s.max_pressure_pa),
        }
    }
}

/// `[telemetry]` as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetrySection {
    /// See [`TelemetrySettings::report_interval_s`].
    pub report_interval_s: Option<f64>,
    /// See [`TelemetrySettings::ring_capacity`].
    #[serde(serialize_with = "whole")]
    pub ring_capacity: Option<f64>,
    /// See [`TelemetrySettings::histogram_max_ns`].
    #[serde(serialize_with = "whole")]
    pub histogram_max_ns: Option<f64>,
}

impl TelemetrySection {
    /// Validates the keys present over `d` (the defaults).
    pub fn resolve(
        &self,
        c: Check<'_>,
        d: TelemetrySettings,
    ) -> Result<TelemetrySettings, ConfigError> {
        let mut s = d;
        if let Some(v) = self.report_interval_s {
            s.report_interval_s = c.positive("report_interval_s", v)?;
        }
        if let Some(v) = self.ring_capacity {
            s.ring_capacity = c.whole(
                "ring_capacity",
                v,
                16.0,
                16_777_216.0,
                "must be a whole number in 16..=16777216",
            )? as usize;
        }
        if let Some(v) = self.histogram_max_ns {
            if !(1e6..=1e12).contains(&v) {
                return Err(c.invalid("histogram_max_ns", v, "must be in 1e6..=1e12 ns"));
            }
            s.histogram_max_ns = v as u64;
        }
        Ok(s)
    }

    /// The section that resolves to `s` (every key written).
    pub fn of(s: &TelemetrySettings) -> Self {
        TelemetrySection {
            report_interval_s: Some(s.report_interval_s),
            ring_capacity: Some(s.ring_capacity as f64),
            histogram_max_ns: Some(s.histogram_max_ns as f64),
        }
    }
}

/// `[soak]` as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoakSection {
    /// See [`SoakSettings::max_compute_overruns`].
    #[serde(serialize_with = "whole")]
    pub max_compute_overruns: Option<f64>,
    /// See [`SoakSettings::max_late_wakeup_pct`].
    pub max_late_wakeup_pct: Option<f64>,
    /// See [`SoakSettings::max_wakeup_p99_us`].
    pub max_wakeup_p99_us: Option<f64>,
    /// See [`SoakSettings::max_round_trip_p99_us`].
    pub max_round_trip_p99_us: Option<f64>,
    /// See [`SoakSettings::max_tracking_rms_mm`].
    pub max_tracking_rms_mm: Option<f64>,
}

impl SoakSection {
    /// Validates the keys present over `d` (the defaults).
    pub fn resolve(&self, c: Check<'_>, d: SoakSettings) -> Result<SoakSettings, ConfigError> {
        let nn = |key: &str, v: Option<f64>, default: f64| match v {
            Some(x) => c.non_negative(key, x),
            None => Ok(default),
        };
        Ok(SoakSettings {
            max_compute_overruns: match self.max_compute_overruns {
                Some(n) => c.whole(
                    "max_compute_overruns",
                    n,
                    0.0,
                    f64::MAX,
                    "must be a whole number >= 0",
                )?,
                None => d.max_compute_overruns,
            },
            max_late_wakeup_pct: nn(
                "max_late_wakeup_pct",
                self.max_late_wakeup_pct,
                d.max_late_wakeup_pct,
            )?,
            max_wakeup_p99_us: nn(
                "max_wakeup_p99_us",
                self.max_wakeup_p99_us,
                d.max_wakeup_p99_us,
            )?,
            max_round_trip_p99_us: nn(
                "max_round_trip_p99_us",
                self.max_round_trip_p99_us,
                d.max_round_trip_p99_us,
            )?,
            max_tracking_rms_mm: nn(
                "max_tracking_rms_mm",
                self.max_tracking_rms_mm,
                d.max_tracking_rms_mm,
            )?,
        })
    }

    /// The section that resolves to `s` (every key written).
    pub fn of(s: &SoakSettings) -> Self {
        SoakSection {
            max_compute_overruns: Some(s.max_compute_overruns as f64),
            max_late_wakeup_pct: Some(s.max_late_wakeup_pct),
            max_wakeup_p99_us: Some(s.max_wakeup_p99_us),
            max_round_trip_p99_us: Some(s.max_round_trip_p99_us),
            max_tracking_rms_mm: Some(s.max_tracking_rms_mm),
        }
    }
}

/// Resolves an optional section: absent, the defaults; present, its keys over them.
fn resolve_opt<S, T>(
    ctx: &Ctx<'_>,
    name: &'static str,
    section: &Option<S>,
    default: T,
    resolve: impl FnOnce(&S, Check<'_>, T) -> Result<T, ConfigError>,
) -> Result<T, ConfigError> {
    match section {
        None => Ok(default),
        Some(s) => resolve(s, ctx.section(name), default),
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;
    use std::path::Path;

    use serde::de::{self, DeserializeOwned, Visitor};

    use super::*;
    use crate::config::onoff::OnOffFile;
    use crate::config::rig::{rig_table, RigFile};
    use crate::config::schema::{ConfigFile, PLANT_SECTIONS, SERVER_SECTIONS};
    use crate::config::HilConfig;

    /// A deserializer that only notes the field names a struct asks for.
    struct FieldNames<'a>(&'a mut &'static [&'static str]);

    impl<'de> de::Deserializer<'de> for FieldNames<'_> {
        type Error = de::value::Error;

        fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(de::Error::custom("not a struct"))
        }

        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(de::Error::custom("fields noted"))
        }

        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
            option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
            ignored_any
        }
    }

    /// The keys `T` reads, in declaration order.
    fn fields<T: DeserializeOwned>() -> &'static [&'static str] {
        let mut f: &'static [&'static str] = &[];
        assert!(T::deserialize(FieldNames(&mut f)).is_err());
        f
    }

    fn set<'a>(keys: impl IntoIterator<Item = &'a str>) -> BTreeSet<&'a str> {
        keys.into_iter().collect()
    }

    fn table_keys<T: Serialize>(v: &T) -> BTreeSet<String> {
        match toml::Value::try_from(v) {
            Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
            other => panic!("not a table: {other:?}"),
        }
    }

    #[test]
    fn every_list_of_the_server_sections_has_the_same_sections() {
        assert_eq!(fields::<ServerFile>(), SERVER_SECTIONS);
        // the resolved settings are a list of their own: a section added there and not to
        // the files (or the other way round) fails here
        let resolved = table_keys(&ServerSettings::defaults("p"));
        let listed: BTreeSet<String> = SERVER_SECTIONS.iter().map(|s| s.to_string()).collect();
        assert_eq!(resolved, listed);
        assert_eq!(
            table_keys(&ServerFile::of(&ServerSettings::defaults("p"))),
            listed
        );
        // each file ends with every server section, in the same order
        for (file, f) in [
            ("ConfigFile", fields::<ConfigFile>()),
            ("OnOffFile", fields::<OnOffFile>()),
            ("RigFile", fields::<RigFile>()),
        ] {
            assert!(f.ends_with(SERVER_SECTIONS), "{file}: {f:?}");
            let rest = &f[..f.len() - SERVER_SECTIONS.len()];
            assert!(rest.iter().all(|k| !SERVER_SECTIONS.contains(k)), "{file}");
        }
    }

    #[test]
    fn the_plant_sections_are_the_parameter_files_other_sections() {
        let mut files = set(fields::<ConfigFile>().iter().copied());
        files.extend(fields::<OnOffFile>().iter().copied());
        files.remove("name");
        for s in SERVER_SECTIONS {
            files.remove(s);
        }
        assert_eq!(files, set(PLANT_SECTIONS.iter().copied()));
    }

    #[test]
    fn a_written_rig_has_the_server_sections_at_its_root_only() {
        let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/rigs/fuel-and-onoff.toml");
        let sets = ["rt.priority=12".to_string()];
        let cfg = HilConfig::load(&rig, &sets).unwrap_or_else(|e| panic!("{e}"));
        let t = rig_table(&cfg);
        let mut root: BTreeSet<&str> = t.keys().map(String::as_str).collect();
        assert!(root.remove("name") && root.remove("actuator"));
        assert_eq!(root, set(SERVER_SECTIONS.iter().copied()));
        assert_eq!(t["rt"]["priority"].as_integer(), Some(12));
        let actuators = t["actuator"]
            .as_array()
            .map(Vec::as_slice)
            .unwrap_or_default();
        assert_eq!(actuators.len(), 2);
        for a in actuators {
            let params = a["parameters"].as_table().map(|p| p.keys().count());
            assert!(params.is_some_and(|n| n > 5), "{a}");
            for s in SERVER_SECTIONS {
                assert!(a["parameters"].get(s).is_none(), "{s} in {a}");
            }
        }
        let again = HilConfig::from_text("written rig", &toml::to_string(&t).unwrap(), &[]);
        assert_eq!(again.map(|c| c.server), Ok(cfg.server));
    }
}
