//! Validation scenarios (spec section 7): duration, initial state and the inputs at the 1 ms
//! command rate, either open loop (a current profile) or closed loop (a position reference
//! closed by a built-in P/PI controller standing in for the engine controller).
//!
//! Both models see the same inputs at the same instants; in closed loop each model closes its
//! own loop.

pub mod profile;

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

pub use profile::Profile;

use crate::config::{read_toml, ConfigError, HilConfig, Reader};
use crate::model::{
    InitialState, ModelInvalid, ModelKind, Plant, PlantFaults, PlantInputs, PlantOutputs,
    ValidityCheck,
};

/// How the valve current is produced.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    /// The current follows a profile.
    OpenLoop {
        /// Commanded current, mA.
        current_ma: Profile,
    },
    /// A P or PI controller closes the loop on the position, sampled every tick, its output
    /// held over the tick and saturated at the valve's `i_max_ma`.
    ClosedLoop {
        /// Position reference, m.
        reference_m: Profile,
        /// Proportional gain, mA/m.
        kp_ma_per_m: f64,
        /// Integral gain, mA/(m s) (0 for a P controller).
        ki_ma_per_m_s: f64,
    },
}

/// Where the supply and return pressures come from.
#[derive(Debug, Clone, PartialEq)]
pub enum PressureSource {
    /// Profiles (or the configuration's constants).
    Direct {
        /// Supply pressure, Pa.
        supply_pa: Profile,
        /// Return pressure, Pa.
        return_pa: Profile,
    },
    /// Pump speed through the configuration's pump curve.
    PumpSpeed(Profile),
}

/// Thresholds a validation run must meet (any may be absent).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Thresholds {
    /// Position RMS error, % of the step.
    pub position_rms_pct: Option<f64>,
    /// Position max error, % of the step.
    pub position_max_pct: Option<f64>,
    /// Peak-velocity error, % of the reference model's peak.
    pub peak_velocity_pct: Option<f64>,
    /// Steady-state pressure error, % of the supply pressure.
    pub steady_pressure_pct: Option<f64>,
    /// Settling-time difference, s.
    pub settling_time_s: Option<f64>,
}

impl Thresholds {
    /// The names accepted by `--threshold NAME=VALUE`.
    pub const NAMES: [&'static str; 5] = [
        "position_rms_pct",
        "position_max_pct",
        "peak_velocity_pct",
        "steady_pressure_pct",
        "settling_time_s",
    ];

    /// Sets one threshold by name; `Err` names the accepted ones.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), String> {
        let slot = match name {
            "position_rms_pct" => &mut self.position_rms_pct,
            "position_max_pct" => &mut self.position_max_pct,
            "peak_velocity_pct" => &mut self.peak_velocity_pct,
            "steady_pressure_pct" => &mut self.steady_pressure_pct,
            "settling_time_s" => &mut self.settling_time_s,
            _ => {
                return Err(format!(
                    "unknown threshold {name:?} (known: {})",
                    Self::NAMES.join(", ")
                ))
            }
        };
        *slot = Some(value);
        Ok(())
    }

    /// Parses `--threshold NAME=VALUE` arguments (VALUE a finite number >= 0, NAME one of
    /// [`Thresholds::NAMES`]); `Err` is a one-line message naming the argument.
    pub fn parse_overrides(args: &[String]) -> Result<Vec<(String, f64)>, String> {
        let mut out = Vec::with_capacity(args.len());
        for t in args {
            let Some((name, value)) = t.split_once('=') else {
                return Err(format!("--threshold {t}: expected NAME=VALUE"));
            };
            let v = value
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("--threshold {t}: {value:?} is not a number >= 0"))?;
            let name = name.trim();
            if !Self::NAMES.contains(&name) {
                return Err(format!(
                    "--threshold {t}: unknown threshold {name:?} (known: {})",
                    Self::NAMES.join(", ")
                ));
            }
            out.push((name.to_string(), v));
        }
        Ok(out)
    }

    /// These thresholds with `overrides` (from [`Thresholds::parse_overrides`]) applied.
    pub fn with_overrides(&self, overrides: &[(String, f64)]) -> Thresholds {
        let mut t = self.clone();
        for (name, v) in overrides {
            // names were checked by parse_overrides; an unknown one is ignored here
            let _ = t.set(name, *v);
        }
        t
    }
}

/// A loaded scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// What it exercises.
    pub description: String,
    /// Duration, s.
    pub duration_s: f64,
    /// Initial state (position at rest; optional reference-model chamber pressures).
    pub initial: InitialState,
    /// Current source.
    pub drive: Drive,
    /// External load, N.
    pub load_n: Profile,
    /// Supply and return pressures.
    pub pressures: PressureSource,
    /// The step size the errors are expressed against, m (`None`: derived from the run).
    pub step_m: Option<f64>,
    /// When the steady-state pressures are compared, s (`None`: the end of the run).
    pub steady_at_s: Option<f64>,
    /// Settling band, % of the step.
    pub settle_band_pct: f64,
    /// Pass/fail thresholds for `validate`.
    pub thresholds: Thresholds,
    /// The parameter set the scenario names (`parameter_set`, resolved against the scenario
    /// file's folder), if it names one.
    pub parameter_set: Option<PathBuf>,
}

impl Scenario {
    /// Loads and validates a scenario file against a configuration (for the stroke, the pump
    /// curve and the default pressures).
    pub fn load(path: &Path, cfg: &HilConfig) -> Result<Scenario, ConfigError> {
        let table = read_toml(path)?;
        let file = path.display().to_string();
        let base = path.parent().unwrap_or(Path::new("."));
        let none = BTreeSet::new();
        let mut r = Reader::root(&file, &table, &none);
        let name = r.str("name")?.to_string();
        let parameter_set = r
            .opt_str(PARAMETER_SET_KEY)?
            .map(|v| normalize(&base.join(v)));
        let description = r.opt_str("description")?.unwrap_or("").to_string();
        let duration_s = r.positive("duration_s")?;
        if duration_s > 86_400.0 {
            return Err(r.invalid(
                "duration_s",
                duration_s,
                "must be at most one day (86400 s)",
            ));
        }

        let initial = read_initial(&mut r, cfg)?;
        let drive = read_drive(&mut r, base)?;
        let (load_n, pressures) = read_inputs(&mut r, cfg, base)?;
        let (step_m, steady_at_s, settle_band_pct) = read_metrics(&mut r, duration_s)?;
        let thresholds = read_thresholds(&mut r)?;
        r.finish()?;

        Ok(Scenario {
            name,
            description,
            duration_s,
            initial,
            drive,
            load_n,
            pressures,
            step_m,
            steady_at_s,
            settle_band_pct,
            thresholds,
            parameter_set,
        })
    }

    /// Number of ticks the scenario runs for at `tick_s`.
    pub fn ticks(&self, tick_s: f64) -> u64 {
        (self.duration_s / tick_s).round() as u64
    }

    /// The inputs other than the current at time `t_s`.
    pub fn environment_at(&self, cfg: &HilConfig, t_s: f64) -> PlantInputs {
        let (supply_pa, return_pa) = match &self.pressures {
            PressureSource::Direct {
                supply_pa,
                return_pa,
            } => (supply_pa.value_at(t_s), return_pa.value_at(t_s)),
            PressureSource::PumpSpeed(speed) => match &cfg.first().params.pump {
                Some(curve) => curve.pressures_at(speed.value_at(t_s)),
                None => (cfg.first().params.supply_pa, cfg.first().params.return_pa),
            },
        };
        PlantInputs {
            current_ma: 0.0,
            load_n: self.load_n.value_at(t_s),
            supply_pa,
            return_pa,
            ..PlantInputs::default()
        }
    }

    /// The position reference at `t_s` (closed loop only).
    pub fn reference_at(&self, t_s: f64) -> Option<f64> {
        match &self.drive {
            Drive::ClosedLoop { reference_m, .. } => Some(reference_m.value_at(t_s)),
            Drive::OpenLoop { .. } => None,
        }
    }
}

/// The `[initial]` section of a scenario: the position at rest (by default the configuration's
/// initial position), optionally the reference model's chamber pressures.
fn read_initial(r: &mut Reader<'_>, cfg: &HilConfig) -> Result<InitialState, ConfigError> {
    let p = &cfg.first().params;
    let Some(mut ini) = r.opt_section("initial")? else {
        return Ok(InitialState {
            position_m: cfg.first().initial_position_m,
            p_head_pa: None,
            p_rod_pa: None,
        });
    };
    let position_m = ini
        .opt_f64("position_m")?
        .unwrap_or(cfg.first().initial_position_m);
    if !(0.0..=p.stroke_m).contains(&position_m) {
        return Err(ini.invalid(
            "position_m",
            position_m,
            format!("must be within the stroke [0, {}]", p.stroke_m),
        ));
    }
    let p_head_pa = ini.opt_f64("p_head_pa")?;
    let p_rod_pa = ini.opt_f64("p_rod_pa")?;
    for (k, v) in [("p_head_pa", p_head_pa), ("p_rod_pa", p_rod_pa)] {
        if let Some(v) = v {
            if v < p.pressure_floor_pa {
                return Err(ini.invalid(
                    k,
                    v,
                    format!("must be >= pressure_floor_pa ({})", p.pressure_floor_pa),
                ));
            }
        }
    }
    ini.finish()?;
    Ok(InitialState {
        position_m,
        p_head_pa,
        p_rod_pa,
    })
}

/// The `[drive]` section of a scenario: an open-loop current profile or a closed-loop
/// position reference with its P/PI gains.
fn read_drive(r: &mut Reader<'_>, base: &Path) -> Result<Drive, ConfigError> {
    let mut d = r.section("drive")?;
    let drive = match d.choice("mode", &["open_loop", "closed_loop"])? {
        "open_loop" => {
            let current_ma = Profile::read(&mut d, "current_ma", base)?.ok_or_else(|| {
                d.invalid(
                    "current_ma",
                    "(absent)",
                    "open_loop needs a current_ma profile",
                )
            })?;
            Drive::OpenLoop { current_ma }
        }
        _ => {
            let reference_m = Profile::read(&mut d, "reference_m", base)?.ok_or_else(|| {
                d.invalid(
                    "reference_m",
                    "(absent)",
                    "closed_loop needs a reference_m profile",
                )
            })?;
            let kp_ma_per_m = d.positive("kp_ma_per_m")?;
            let ki_ma_per_m_s = d.opt_f64("ki_ma_per_m_s")?.unwrap_or(0.0);
            if ki_ma_per_m_s < 0.0 {
                return Err(d.invalid("ki_ma_per_m_s", ki_ma_per_m_s, "must be >= 0"));
            }
            Drive::ClosedLoop {
                reference_m,
                kp_ma_per_m,
                ki_ma_per_m_s,
            }
        }
    };
    d.finish()?;
    Ok(drive)
}

/// The `[inputs]` section of a scenario: the load profile (none by default) and where the
/// supply and return pressures come from (the configuration's constants by default).
fn read_inputs(
    r: &mut Reader<'_>,
    cfg: &HilConfig,
    base: &Path,
) -> Result<(Profile, PressureSource), ConfigError> {
    let p = &cfg.first().params;
    let Some(mut i) = r.opt_section("inputs")? else {
        let pressures = PressureSource::Direct {
            supply_pa: Profile::Constant(p.supply_pa),
            return_pa: Profile::Constant(p.return_pa),
        };
        return Ok((Profile::Constant(0.0), pressures));
    };
    let load = Profile::read(&mut i, "load_n", base)?.unwrap_or(Profile::Constant(0.0));
    let pump = Profile::read(&mut i, "pump_speed_pct", base)?;
    let sup = Profile::read(&mut i, "supply_pa", base)?;
    let ret = Profile::read(&mut i, "return_pa", base)?;
    let pressures = match pump {
        Some(pump) => {
            if sup.is_some() || ret.is_some() {
                return Err(i.invalid(
                    "pump_speed_pct",
                    "(set)",
                    "give either pump_speed_pct or supply_pa/return_pa, not both",
                ));
            }
            if p.pump.is_none() {
                return Err(i.invalid(
                    "pump_speed_pct",
                    "(set)",
                    format!("the configuration {} has no [pump] curve", cfg.source),
                ));
            }
            PressureSource::PumpSpeed(pump)
        }
        None => PressureSource::Direct {
            supply_pa: sup.unwrap_or(Profile::Constant(p.supply_pa)),
            return_pa: ret.unwrap_or(Profile::Constant(p.return_pa)),
        },
    };
    i.finish()?;
    Ok((load, pressures))
}

/// The `[metrics]` section of a scenario: `(step_m, steady_at_s, settle_band_pct)`, the step
/// the errors are expressed against, when the steady pressures are compared (within
/// `duration_s`) and the settling band (2 % by default).
fn read_metrics(
    r: &mut Reader<'_>,
    duration_s: f64,
) -> Result<(Option<f64>, Option<f64>, f64), ConfigError> {
    let (mut step_m, mut steady_at_s, mut settle_band_pct) = (None, None, 2.0);
    if let Some(mut m) = r.opt_section("metrics")? {
        step_m = m.opt_f64("step_m")?;
        if let Some(s) = step_m {
            if s <= 0.0 {
                return Err(m.invalid("step_m", s, "must be > 0"));
            }
        }
        steady_at_s = m.opt_f64("steady_at_s")?;
        if let Some(s) = steady_at_s {
            if !(0.0..=duration_s).contains(&s) {
                return Err(m.invalid(
                    "steady_at_s",
                    s,
                    format!("must be within [0, duration_s = {duration_s}]"),
                ));
            }
        }
        if let Some(b) = m.opt_f64("settle_band_pct")? {
            if b <= 0.0 {
                return Err(m.invalid("settle_band_pct", b, "must be > 0"));
            }
            settle_band_pct = b;
        }
        m.finish()?;
    }
    Ok((step_m, steady_at_s, settle_band_pct))
}

/// The `[thresholds]` section of a scenario (every threshold optional, each >= 0).
fn read_thresholds(r: &mut Reader<'_>) -> Result<Thresholds, ConfigError> {
    let mut thresholds = Thresholds::default();
    if let Some(mut t) = r.opt_section("thresholds")? {
        for name in Thresholds::NAMES {
            if let Some(v) = t.opt_f64(name)? {
                if v < 0.0 {
                    return Err(t.invalid(name, v, "must be >= 0"));
                }
                let _ = thresholds.set(name, v);
            }
        }
        t.finish()?;
    }
    Ok(thresholds)
}

/// The scenario key that names the parameter set a scenario was written for.
pub const PARAMETER_SET_KEY: &str = "parameter_set";

/// The parameter set used when neither `-c` nor the scenario names one.
pub const DEFAULT_PARAMETER_SET: &str = "hil-config/gt-fuel.toml";

/// `path` with `.` and `name/..` removed lexically (no file-system access), so that a set
/// named `../gt-fuel.toml` from `hil-config/scenarios/x.toml` reads `hil-config/gt-fuel.toml`.
fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                let last_is_name =
                    matches!(out.components().next_back(), Some(Component::Normal(_)));
                if last_is_name {
                    out.pop();
                } else {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

/// Where the parameter set of a scenario run came from.
#[derive(Debug, Clone, PartialEq)]
pub enum SetOrigin {
    /// Given with `-c` (it wins over the scenario's `parameter_set`).
    Explicit,
    /// The scenario's `parameter_set` key.
    Scenario,
    /// Neither: the default set.
    Default,
}

/// A parameter set chosen for a scenario, with where the choice came from.
#[derive(Debug, Clone, PartialEq)]
pub struct ChosenSet {
    /// The parameter set file.
    pub path: PathBuf,
    /// Why this one.
    pub origin: SetOrigin,
    /// The set the scenario names, when `-c` overrode it.
    pub overridden: Option<PathBuf>,
}

impl ChosenSet {
    /// One line saying which set is used and why (for the start of a run's output).
    pub fn describe(&self) -> String {
        match (&self.origin, &self.overridden) {
            (SetOrigin::Explicit, Some(named)) => format!(
                "parameter set {} (-c, overriding the scenario's {PARAMETER_SET_KEY} {})",
                self.path.display(),
                named.display()
            ),
            (SetOrigin::Explicit, None) => format!("parameter set {} (-c)", self.path.display()),
            (SetOrigin::Scenario, _) => format!(
                "parameter set {} (the scenario's {PARAMETER_SET_KEY})",
                self.path.display()
            ),
            (SetOrigin::Default, _) => format!(
                "parameter set {} (default: the scenario names none)",
                self.path.display()
            ),
        }
    }
}

/// Errors choosing or loading a scenario's parameter set.
#[derive(Debug, thiserror::Error)]
pub enum ParameterSetError {
    /// The scenario file itself could not be read or its `parameter_set` key is not a string.
    #[error(transparent)]
    Scenario(ConfigError),
    /// The set the scenario names cannot be read.
    #[error("{scenario}: {key} = {value:?}: cannot read {resolved}: {reason}")]
    Unreadable {
        /// The scenario file.
        scenario: String,
        /// The key (`parameter_set`).
        key: &'static str,
        /// The value as written.
        value: String,
        /// The path it resolves to (relative to the scenario file's folder).
        resolved: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The set the scenario names was read but is not a valid parameter set.
    #[error("{scenario}: {key} = {value:?} ({resolved}): {error}")]
    Invalid {
        /// The scenario file.
        scenario: String,
        /// The key (`parameter_set`).
        key: &'static str,
        /// The value as written.
        value: String,
        /// The resolved path.
        resolved: String,
        /// What is wrong with it.
        error: Box<ConfigError>,
    },
    /// The set given with `-c` (or the default) failed to load.
    #[error(transparent)]
    Config(ConfigError),
}

/// The parameter set a scenario file names (`parameter_set`, resolved against the file's
/// folder), with the value as written; `None` if it names none.
pub fn named_parameter_set(scenario: &Path) -> Result<Option<(String, PathBuf)>, ConfigError> {
    let table = read_toml(scenario)?;
    let file = scenario.display().to_string();
    let none = BTreeSet::new();
    let mut r = Reader::root(&file, &table, &none);
    let base = scenario.parent().unwrap_or(Path::new("."));
    Ok(r.opt_str(PARAMETER_SET_KEY)?
        .map(|v| (v.to_string(), normalize(&base.join(v)))))
}

/// Chooses and loads the parameter set for `scenario`: `explicit` (`-c`) if given, else the
/// set the scenario names, else [`DEFAULT_PARAMETER_SET`]; `sets` (`--set KEY=VALUE`) apply
/// to whichever is chosen. A set the scenario names that cannot be read or is invalid is an
/// error naming the scenario file, the key and the resolved path.
pub fn load_parameter_set(
    scenario: &Path,
    explicit: Option<&Path>,
    sets: &[String],
) -> Result<(HilConfig, ChosenSet), ParameterSetError> {
    let named = named_parameter_set(scenario).map_err(ParameterSetError::Scenario)?;
    if let Some(path) = explicit {
        let cfg = HilConfig::load(path, sets).map_err(ParameterSetError::Config)?;
        let chosen = ChosenSet {
            path: path.to_path_buf(),
            origin: SetOrigin::Explicit,
            overridden: named.map(|(_, p)| p),
        };
        return Ok((cfg, chosen));
    }
    let Some((value, resolved)) = named else {
        let path = PathBuf::from(DEFAULT_PARAMETER_SET);
        let cfg = HilConfig::load(&path, sets).map_err(ParameterSetError::Config)?;
        let chosen = ChosenSet {
            path,
            origin: SetOrigin::Default,
            overridden: None,
        };
        return Ok((cfg, chosen));
    };
    let scenario_name = scenario.display().to_string();
    let shown = resolved.display().to_string();
    if let Err(e) = std::fs::read(&resolved) {
        return Err(ParameterSetError::Unreadable {
            scenario: scenario_name,
            key: PARAMETER_SET_KEY,
            value,
            resolved: shown,
            reason: e.to_string(),
        });
    }
    let cfg = HilConfig::load(&resolved, sets).map_err(|error| ParameterSetError::Invalid {
        scenario: scenario_name,
        key: PARAMETER_SET_KEY,
        value,
        resolved: shown,
        error: Box::new(error),
    })?;
    let chosen = ChosenSet {
        path: resolved,
        origin: SetOrigin::Scenario,
        overridden: None,
    };
    Ok((cfg, chosen))
}

/// The shipped scenarios of a folder: its `*.toml` files (not subfolders), sorted by name.
pub fn scenario_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    Ok(files)
}

/// One row of a trace: the state at `t_s` and the inputs applied from `t_s` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Time, s.
    pub t_s: f64,
    /// Commanded current applied from this instant, mA.
    pub current_ma: f64,
    /// Position reference, m (NaN in open loop).
    pub reference_m: f64,
    /// The plant state at this instant.
    pub out: PlantOutputs,
}

/// A simulated run: one row per tick, plus the initial row.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Which model produced it.
    pub model: &'static str,
    /// The rows, at `t = k * tick_s`.
    pub rows: Vec<TraceRow>,
}

/// A time for a CSV column, s: rounded to the nanosecond, so that `k * tick_s` prints as
/// `0.009`, not `0.009000000000000001` (every time a trace holds is a whole number of
/// nanoseconds; the rounding only removes the binary noise of the product).
pub fn csv_time_s(t_s: f64) -> f64 {
    if t_s.is_finite() && t_s.abs() < 9.0e6 {
        (t_s * 1e9).round() / 1e9
    } else {
        t_s
    }
}

/// The CSV header of [`Trace::write_csv`]: units in every name.
pub const CSV_HEADER: &str = "t_s,current_ma,reference_m,position_m,velocity_m_s,p_head_pa,p_rod_pa,supply_pa,return_pa,load_n,q_head_m3_s,q_rod_m3_s,q_leak_internal_m3_s,lagged_current_ma,flow_number_m3_s_sqrt_pa,at_retract_stop,at_extend_stop";

impl Trace {
    /// Writes the trace as CSV (header [`CSV_HEADER`]) with the `csv` crate; floats in
    /// shortest round-trip form (Rust's `Display`, so `NaN` for an open-loop reference), the
    /// two end-stop flags as 0/1. Every field is a number: nothing needs quoting, and the bytes
    /// are those the hand-written writer produced before.
    pub fn write_csv(&self, w: &mut dyn Write) -> std::io::Result<()> {
        use std::fmt::Write as _;
        let mut out = csv::Writer::from_writer(w);
        out.write_record(CSV_HEADER.split(','))?;
        let mut cell = String::new();
        for r in &self.rows {
            let o = &r.out;
            let numbers = [
                csv_time_s(r.t_s),
                r.current_ma,
                r.reference_m,
                o.position_m,
                o.velocity_m_s,
                o.p_head_pa,
                o.p_rod_pa,
                o.supply_pa,
                o.return_pa,
                o.load_n,
                o.q_head_m3_s,
                o.q_rod_m3_s,
                o.q_leak_internal_m3_s,
                o.lagged_current_ma,
                o.flow_number,
            ];
            for v in numbers {
                cell.clear();
                let _ = write!(cell, "{v}");
                out.write_field(&cell)?;
            }
            out.write_field(if o.at_retract_stop { "1" } else { "0" })?;
            out.write_field(if o.at_extend_stop { "1" } else { "0" })?;
            out.write_record(None::<&[u8]>)?;
        }
        out.flush()
    }
}

/// A P/PI position controller sampled every tick (the scenario's stand-in for the engine
/// controller), with its output saturated at `i_max_ma` and integral anti-windup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiController {
    /// Proportional gain, mA/m.
    pub kp_ma_per_m: f64,
    /// Integral gain, mA/(m s).
    pub ki_ma_per_m_s: f64,
    /// Output saturation, mA.
    pub i_max_ma: f64,
    /// Integral state, mA.
    pub integral_ma: f64,
}

impl PiController {
    /// The controller a scenario's drive asks for (`None` in open loop), saturated at
    /// `i_max_ma`, with its integral at zero.
    pub fn for_drive(drive: &Drive, i_max_ma: f64) -> Option<PiController> {
        match drive {
            Drive::ClosedLoop {
                kp_ma_per_m,
                ki_ma_per_m_s,
                ..
            } => Some(PiController {
                kp_ma_per_m: *kp_ma_per_m,
                ki_ma_per_m_s: *ki_ma_per_m_s,
                i_max_ma,
                integral_ma: 0.0,
            }),
            Drive::OpenLoop { .. } => None,
        }
    }

    /// The current for a reference and a measured position; `dt_s` advances the integral.
    pub fn update(&mut self, reference_m: f64, position_m: f64, dt_s: f64) -> f64 {
        let e = reference_m - position_m;
        let unsat = self.kp_ma_per_m * e + self.integral_ma;
        let out = unsat.clamp(-self.i_max_ma, self.i_max_ma);
        // conditional integration: do not wind up while saturated in the same direction
        if self.ki_ma_per_m_s != 0.0 && (out == unsat || e.signum() != unsat.signum()) {
            self.integral_ma += self.ki_ma_per_m_s * e * dt_s;
        }
        out
    }
}

/// Runs `plant` (a model of kind `kind`, named `model` in the trace) through `scenario` at the
/// configuration's tick. `progress(done, total)` is called every 1000 ticks.
///
/// Every step's state is checked like the real-time loop checks it
/// ([`crate::model::validity`]): the run stops at the first non-finite or out-of-bounds value
/// with an error naming the tick, the model and the variable.
pub fn run(
    plant: &mut dyn Plant,
    kind: ModelKind,
    model: &'static str,
    cfg: &HilConfig,
    scenario: &Scenario,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Trace, ModelInvalid> {
    let dt = cfg.first().params.tick_s;
    let n = scenario.ticks(dt);
    let env0 = scenario.environment_at(cfg, 0.0);
    plant.reset(&scenario.initial, &env0);
    let mut validity = ValidityCheck::new(&cfg.first().params);
    validity.reset(&scenario.initial, &env0);
    let no_faults = PlantFaults::default();
    let mut ctl = PiController::for_drive(&scenario.drive, cfg.first().params.valve_i_max_ma);
    let mut rows = Vec::with_capacity(n as usize + 1);
    let mut out = plant.outputs();
    for k in 0..=n {
        let t = k as f64 * dt;
        let mut inputs = scenario.environment_at(cfg, t);
        let reference_m = scenario.reference_at(t).unwrap_or(f64::NAN);
        inputs.current_ma = match (&scenario.drive, ctl.as_mut()) {
            (Drive::OpenLoop { current_ma }, _) => current_ma.value_at(t),
            (Drive::ClosedLoop { .. }, Some(c)) => c.update(reference_m, out.position_m, dt),
            (Drive::ClosedLoop { .. }, None) => 0.0,
        };
        rows.push(TraceRow {
            t_s: t,
            current_ma: inputs.current_ma,
            reference_m,
            out,
        });
        if k == n {
            break;
        }
        out = plant.step(&inputs, dt);
        validity.observe(&inputs, &no_faults);
        validity.check_tick(k, kind, &out)?;
        if (k + 1) % 1000 == 0 {
            progress(k + 1, n);
        }
    }
    progress(n, n);
    Ok(Trace { model, rows })
}

#[cfg(test)]
mod tests {
    use super::{normalize, Trace, TraceRow, CSV_HEADER};
    use crate::model::PlantOutputs;
    use std::path::Path;

    #[test]
    fn the_csv_trace_keeps_the_bytes_of_the_hand_written_writer() {
        let out = |x: f64, stop: bool| PlantOutputs {
            position_m: x,
            velocity_m_s: -1.5e-7,
            p_head_pa: 2.0e6,
            flow_number: 1e-300,
            at_retract_stop: stop,
            ..PlantOutputs::default()
        };
        let trace = Trace {
            model: "simplified",
            rows: vec![
                TraceRow {
                    t_s: 0.0,
                    current_ma: 0.0,
                    reference_m: f64::NAN,
                    out: out(0.025, true),
                },
                TraceRow {
                    t_s: 9.0 * 0.001,
                    current_ma: -12.5,
                    reference_m: 0.04,
                    out: out(f64::INFINITY, false),
                },
            ],
        };
        let mut bytes = Vec::new();
        trace.write_csv(&mut bytes).expect("write to memory");
        // what `writeln!` with `{}` per field wrote before the csv crate
        let want = format!(
            "{CSV_HEADER}\n\
             0,0,NaN,0.025,-0.00000015,2000000,0,0,0,0,0,0,0,0,{},1,0\n\
             0.009,-12.5,0.04,inf,-0.00000015,2000000,0,0,0,0,0,0,0,0,{},0,0\n",
            1e-300, 1e-300
        );
        assert_eq!(String::from_utf8(bytes).expect("utf-8"), want);
    }

    #[test]
    fn a_set_named_relative_to_the_scenario_reads_without_dot_dot() {
        let n = |p: &str| normalize(Path::new(p)).display().to_string();
        assert_eq!(
            n("hil-config/scenarios/../gt-fuel.toml"),
            "hil-config/gt-fuel.toml"
        );
        assert_eq!(n("./a/./b.toml"), "a/b.toml");
        assert_eq!(n("../x.toml"), "../x.toml");
        assert_eq!(n("a/../../x.toml"), "../x.toml");
        assert_eq!(n("/a/../b.toml"), "/b.toml");
    }
}
