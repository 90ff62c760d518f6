//! The fault schedule: events in ticks, loaded strictly from TOML and written back.

use std::collections::BTreeSet;
use std::path::Path;

use super::{FaultKind, PlantFault, SensorFault, SensorTarget};
use crate::config::{parse_toml, ConfigError, Reader};

/// Most events a schedule may hold (bounds the per-tick scan of the injector).
pub const MAX_EVENTS: usize = 1024;

/// Latest tick a schedule may name (2^53: every tick is exact as an `f64` and in TOML).
pub const MAX_TICK: u64 = 1 << 53;

/// Largest leakage coefficient accepted, m^3/(s Pa): 1e-9 leaks 6 L/s at 6 MPa, far beyond
/// the valve's rated flow, so anything larger is a typo.
const MAX_LEAK: f64 = 1e-9;

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEvent {
    /// First tick the fault is active.
    pub start_tick: u64,
    /// First tick it is no longer active (`None`: until the end of the run).
    pub end_tick: Option<u64>,
    /// What fails.
    pub kind: FaultKind,
    /// Size of the fault, in the unit of its kind (see docs/recording.md "Fault injection"). For
    /// [`SensorFault::StuckAt`] the held value (unless `hold_at_onset`), for
    /// [`SensorFault::DropOut`] the reading while dropped out (0.0 by default).
    pub magnitude: f64,
    /// Ticks over which the magnitude rises linearly from 0 (0: a step).
    pub ramp_ticks: u64,
    /// [`SensorFault::StuckAt`] only: hold the reading of the onset tick instead of
    /// `magnitude`. Always false for other kinds.
    pub hold_at_onset: bool,
}

impl FaultEvent {
    /// A step fault from `start_tick` on, with no end and no ramp.
    pub fn new(kind: FaultKind, start_tick: u64, magnitude: f64) -> Self {
        FaultEvent {
            start_tick,
            end_tick: None,
            kind,
            magnitude,
            ramp_ticks: 0,
            hold_at_onset: false,
        }
    }

    /// Whether the event is active at `tick`.
    #[inline]
    pub fn is_active(&self, tick: u64) -> bool {
        tick >= self.start_tick && self.end_tick.is_none_or(|e| tick < e)
    }

    /// The ramp factor at `tick` (0 to 1), `None` when inactive: `min(1, n / ramp_ticks)` with
    /// `n = tick - start_tick`, so full magnitude is reached `ramp_ticks` after the start.
    #[inline]
    pub fn ramp_factor(&self, tick: u64) -> Option<f64> {
        if !self.is_active(tick) {
            return None;
        }
        let n = tick - self.start_tick;
        if n >= self.ramp_ticks {
            Some(1.0)
        } else {
            Some(n as f64 / self.ramp_ticks as f64)
        }
    }

    /// The magnitude in force at `tick` (ramped), `None` when inactive.
    #[inline]
    pub fn magnitude_at(&self, tick: u64) -> Option<f64> {
        self.ramp_factor(tick).map(|r| r * self.magnitude)
    }

    /// Checks the event on its own; `Err((key, value, rule))` names the offending field.
    fn check(&self) -> Result<(), (&'static str, String, String)> {
        let m = self.magnitude;
        if !m.is_finite() {
            return Err(("magnitude", m.to_string(), "must be a finite number".into()));
        }
        if let Err(rule) = check_magnitude(self.kind, m) {
            return Err(("magnitude", m.to_string(), rule));
        }
        if self.start_tick > MAX_TICK {
            return Err((
                "at_tick",
                self.start_tick.to_string(),
                format!("must be <= {MAX_TICK}"),
            ));
        }
        if let Some(e) = self.end_tick {
            if e <= self.start_tick {
                return Err((
                    "until_tick",
                    e.to_string(),
                    format!("must be after the start (tick {})", self.start_tick),
                ));
            }
            if e > MAX_TICK {
                return Err((
                    "until_tick",
                    e.to_string(),
                    format!("must be <= {MAX_TICK}"),
                ));
            }
        }
        if self.ramp_ticks > MAX_TICK {
            return Err((
                "ramp_ticks",
                self.ramp_ticks.to_string(),
                format!("must be <= {MAX_TICK}"),
            ));
        }
        let latching = matches!(
            self.kind,
            FaultKind::Sensor(_, SensorFault::StuckAt | SensorFault::DropOut)
        );
        if latching && self.ramp_ticks != 0 {
            return Err((
                "ramp_ticks",
                self.ramp_ticks.to_string(),
                "a ramp does not apply to stuck_at or drop_out".into(),
            ));
        }
        if self.hold_at_onset && !matches!(self.kind, FaultKind::Sensor(_, SensorFault::StuckAt)) {
            return Err((
                "hold_at_onset",
                "true".into(),
                "only stuck_at can hold its onset value".into(),
            ));
        }
        Ok(())
    }
}

/// The magnitude rule of each kind.
fn check_magnitude(kind: FaultKind, m: f64) -> Result<(), String> {
    let bad = |rule: &str| Err(rule.to_string());
    match kind {
        FaultKind::Plant(PlantFault::InternalLeakage | PlantFault::ExternalLeakage) => {
            if !(0.0..=MAX_LEAK).contains(&m) {
                return bad("leakage must be in [0, 1e-9] m^3/(s Pa)");
            }
        }
        FaultKind::Plant(PlantFault::ValveGainLoss) => {
            if !(0.0..1.0).contains(&m) {
                return bad("k_clog must be in [0, 1) (valve gain = 1 - k_clog must stay > 0)");
            }
        }
        FaultKind::Plant(PlantFault::NullBiasDrift) => {
            if m.abs() > 100.0 {
                return bad("null bias must be within +-100 mA");
            }
        }
        FaultKind::Plant(PlantFault::FrictionGrowth) => {
            if !(0.0..=1000.0).contains(&m) {
                return bad("friction growth must be in [0, 1000] (friction factor 1 + magnitude)");
            }
        }
        FaultKind::Plant(PlantFault::Backlash) => {
            if !(0.0..=1.0).contains(&m) {
                return bad("backlash width must be in [0, 1] m");
            }
        }
        FaultKind::Plant(PlantFault::SupplyDrop) => {
            if m < 0.0 {
                return bad("supply drop must be >= 0 Pa");
            }
        }
        FaultKind::Plant(PlantFault::PilotContamination) => {
            if !(0.0..=1.0).contains(&m) {
                return bad("K_intas must be in [0, 1] (1: the pilot is fully clogged)");
            }
        }
        FaultKind::Plant(PlantFault::HysteresisGrowth) => {
            if !(0.0..=100.0).contains(&m) {
                return bad("hysteresis growth must be in [0, 100] mA");
            }
        }
        FaultKind::Plant(PlantFault::TorqueMotorNoise) => {
            if !(0.0..=100.0).contains(&m) {
                return bad("torque-motor noise must be in [0, 100] mA rms");
            }
        }
        FaultKind::Plant(
            PlantFault::Valve1StuckOpen
            | PlantFault::Valve2StuckOpen
            | PlantFault::Valve1StuckClosed
            | PlantFault::Valve2StuckClosed,
        ) => {
            if m < 0.0 {
                return bad("a stuck valve's magnitude is unused: give 1 (or any value >= 0)");
            }
        }
        FaultKind::Plant(PlantFault::Valve1SlowPoppet | PlantFault::Valve2SlowPoppet) => {
            if !(0.0..=1.0).contains(&m) {
                return bad("the extra poppet delay must be in [0, 1] s");
            }
        }
        FaultKind::Plant(PlantFault::Valve1WeakCoil | PlantFault::Valve2WeakCoil) => {
            if !(0.0..=1.0).contains(&m) {
                return bad(
                    "the opening lost to a weak coil must be in [0, 1] (a fraction of full)",
                );
            }
        }
        FaultKind::Plant(PlantFault::SupplySag) => {
            if m < 0.0 {
                return bad("supply sag must be >= 0 Pa (at valve 1 fully open)");
            }
        }
        FaultKind::Sensor(_, SensorFault::GainError) => {
            if m <= -1.0 {
                return bad("gain error must be > -1 (reading = truth * (1 + gain_error))");
            }
        }
        FaultKind::Sensor(_, SensorFault::Noise) => {
            if m < 0.0 {
                return bad("noise standard deviation must be >= 0");
            }
        }
        FaultKind::Sensor(
            _,
            SensorFault::Bias | SensorFault::Drift | SensorFault::StuckAt | SensorFault::DropOut,
        ) => {}
    }
    Ok(())
}

/// A set of scheduled faults and the seed of their noise.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSchedule {
    events: Vec<FaultEvent>,
    seed: u64,
    /// The actuator each event targets, by name (`None`: the only actuator of a one-actuator
    /// plant), one per event.
    targets: Vec<Option<String>>,
}

/// Largest seed accepted (TOML integers are signed 64-bit).
const MAX_SEED: u64 = i64::MAX as u64;

fn plant_kind(name: &str) -> Option<PlantFault> {
    PlantFault::ALL.into_iter().find(|k| k.as_str() == name)
}

fn sensor_kind(name: &str) -> Option<SensorFault> {
    SensorFault::ALL.into_iter().find(|k| k.as_str() == name)
}

/// An optional non-negative integer key.
fn opt_u64(r: &mut Reader<'_>, key: &str) -> Result<Option<u64>, ConfigError> {
    match r.raw(key) {
        None => Ok(None),
        Some(toml::Value::Integer(i)) if *i >= 0 => Ok(Some(*i as u64)),
        Some(toml::Value::Integer(i)) => Err(r.invalid(key, i, "must be >= 0")),
        Some(v) => Err(r.invalid(key, v, "expected an integer >= 0")),
    }
}

/// An optional time in seconds converted to ticks (rounded to the nearest tick).
fn opt_seconds(r: &mut Reader<'_>, key: &str, tick_s: f64) -> Result<Option<u64>, ConfigError> {
    Ok(opt_seconds_given(r, key, tick_s)?.map(|(t, _)| t))
}

/// As [`opt_seconds`], also returning the seconds as written.
fn opt_seconds_given(
    r: &mut Reader<'_>,
    key: &str,
    tick_s: f64,
) -> Result<Option<(u64, f64)>, ConfigError> {
    let Some(s) = r.opt_f64(key)? else {
        return Ok(None);
    };
    if s < 0.0 {
        return Err(r.invalid(key, s, "must be >= 0"));
    }
    let ticks = (s / tick_s).round();
    if ticks > MAX_TICK as f64 {
        return Err(r.invalid(key, s, format!("must be <= {MAX_TICK} ticks")));
    }
    Ok(Some((ticks as u64, s)))
}

/// At most one of `keys` may be present; returns its name.
fn one_of<'k>(r: &mut Reader<'_>, keys: &[&'k str]) -> Result<Option<&'k str>, ConfigError> {
    let present: Vec<&'k str> = keys.iter().copied().filter(|k| r.has(k)).collect();
    if let Some(second) = present.get(1) {
        let shown = r.raw(second).map(|v| v.to_string()).unwrap_or_default();
        return Err(r.invalid(
            second,
            shown,
            format!("give only one of {}", keys.join(", ")),
        ));
    }
    Ok(present.first().copied())
}

impl FaultSchedule {
    /// No faults (seed 0).
    pub fn empty() -> Self {
        FaultSchedule::default()
    }

    /// A schedule from events built in code, checked like a file (errors name the event as
    /// `<schedule>: fault[i].key`).
    pub fn new(seed: u64, events: Vec<FaultEvent>) -> Result<Self, ConfigError> {
        let mut s = FaultSchedule {
            events: Vec::with_capacity(events.len()),
            seed: 0,
            targets: Vec::with_capacity(events.len()),
        };
        s.set_seed(seed)?;
        for ev in events {
            s.push(ev)?;
        }
        Ok(s)
    }

    /// The events, in schedule order (the order matters only for noise keys and for which of
    /// two overlapping stuck-at or drop-out faults wins: the later one).
    pub fn events(&self) -> &[FaultEvent] {
        &self.events
    }

    /// The noise seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Whether there are no events.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// Sets the noise seed (0 to `i64::MAX`, so that it round-trips through TOML).
    pub fn set_seed(&mut self, seed: u64) -> Result<(), ConfigError> {
        if seed > MAX_SEED {
            return Err(ConfigError::Invalid {
                file: "<schedule>".into(),
                key: "seed".into(),
                value: seed.to_string(),
                rule: format!("must be <= {MAX_SEED}"),
            });
        }
        self.seed = seed;
        Ok(())
    }

    /// The actuator each event targets by name (`None`: the only one), one per event.
    pub fn targets(&self) -> &[Option<String>] {
        &self.targets
    }

    /// Appends a checked event for the actuator called `actuator` (`None`: the only actuator
    /// of a one-actuator plant).
    pub fn push_for(&mut self, ev: FaultEvent, actuator: Option<&str>) -> Result<(), ConfigError> {
        self.push(ev)?;
        if let Some(t) = self.targets.last_mut() {
            *t = actuator.map(str::to_string);
        }
        Ok(())
    }

    /// The events of actuator `index`, called `name`, of a plant of `count` actuators: those
    /// that name it, and on a one-actuator plant those that name none. The noise seed is the
    /// schedule's plus the index (the first actuator's is the schedule's own), so two
    /// actuators with the same noise fault do not read the same noise.
    pub fn for_actuator(&self, name: &str, index: usize, count: usize) -> FaultSchedule {
        let mut out = FaultSchedule {
            events: Vec::new(),
            seed: self.seed.wrapping_add(index as u64) & MAX_SEED,
            targets: Vec::new(),
        };
        for (ev, t) in self.events.iter().zip(&self.targets) {
            let mine = match t {
                Some(n) => n == name,
                None => count == 1,
            };
            if mine {
                out.events.push(*ev);
                out.targets.push(t.clone());
            }
        }
        out
    }

    /// Checks that every event targets an actuator of the plant (`names`): by name, and on a
    /// plant of several actuators always by name. `file` names the schedule in errors.
    pub fn check_targets(&self, file: &str, names: &[String]) -> Result<(), ConfigError> {
        for (i, t) in self.targets.iter().enumerate() {
            match t {
                None if names.len() > 1 => {
                    return Err(ConfigError::MissingKey {
                        file: file.to_string(),
                        key: format!("fault[{i}].actuator"),
                        expected: "the actuator's name (the plant has several)",
                    })
                }
                Some(n) if !names.iter().any(|x| x == n) => {
                    return Err(ConfigError::Invalid {
                        file: file.to_string(),
                        key: format!("fault[{i}].actuator"),
                        value: format!("{n:?}"),
                        rule: format!("no such actuator (the plant has {})", names.join(", ")),
                    })
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Appends a checked event (for a fault injected while running: set its `start_tick` to the
    /// current tick, build a new injector, hand it over).
    pub fn push(&mut self, ev: FaultEvent) -> Result<(), ConfigError> {
        let i = self.events.len();
        if i >= MAX_EVENTS {
            return Err(ConfigError::Invalid {
                file: "<schedule>".into(),
                key: "fault".into(),
                value: format!("{} events", i + 1),
                rule: format!("at most {MAX_EVENTS} events"),
            });
        }
        ev.check()
            .map_err(|(key, value, rule)| ConfigError::Invalid {
                file: "<schedule>".into(),
                key: format!("fault[{i}].{key}"),
                value,
                rule,
            })?;
        self.events.push(ev);
        self.targets.push(None);
        Ok(())
    }

    /// Loads a schedule file; times in seconds are converted with `tick_s`.
    pub fn load(path: &Path, tick_s: f64) -> Result<FaultSchedule, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        Self::from_toml_str(&file, &text, tick_s)
    }

    /// Parses schedule TOML text, named `file_label` in errors.
    pub fn from_toml_str(
        file_label: &str,
        text: &str,
        tick_s: f64,
    ) -> Result<FaultSchedule, ConfigError> {
        if !(tick_s.is_finite() && tick_s > 0.0) {
            return Err(ConfigError::Invalid {
                file: file_label.to_string(),
                key: "tick_s".into(),
                value: tick_s.to_string(),
                rule: "the tick must be a finite number > 0 s".into(),
            });
        }
        let table = parse_toml(file_label, text)?;
        let none = BTreeSet::new();
        let mut root = Reader::root(file_label, &table, &none);
        let seed = opt_u64(&mut root, "seed")?.unwrap_or(0);
        if seed > MAX_SEED {
            return Err(root.invalid("seed", seed, format!("must be <= {MAX_SEED}")));
        }
        let _ = root.opt_str("description")?;
        let mut events = Vec::new();
        let mut targets = Vec::new();
        match root.raw("fault") {
            None => {}
            Some(toml::Value::Array(items)) => {
                if items.len() > MAX_EVENTS {
                    return Err(root.invalid(
                        "fault",
                        format!("{} events", items.len()),
                        format!("at most {MAX_EVENTS} events"),
                    ));
                }
                events.reserve_exact(items.len());
                for (i, item) in items.iter().enumerate() {
                    let key = format!("fault[{i}]");
                    let toml::Value::Table(t) = item else {
                        return Err(root.invalid(&key, item, "expected a table ([[fault]])"));
                    };
                    let mut r = root.sub_reader(&key, t);
                    let target = r.opt_str("actuator")?.map(str::to_string);
                    events.push(parse_event(r, tick_s)?);
                    targets.push(target);
                }
            }
            Some(v) => {
                return Err(root.invalid("fault", v, "expected an array of tables ([[fault]])"))
            }
        }
        root.finish()?;
        Ok(FaultSchedule {
            events,
            seed,
            targets,
        })
    }

    /// The schedule as TOML that [`FaultSchedule::from_toml_str`] reads back to an equal
    /// schedule, with any tick length (times are written in ticks).
    pub fn to_toml(&self) -> String {
        use toml::Value as V;
        let mut root = toml::Table::new();
        root.insert("seed".into(), V::Integer(self.seed as i64));
        let faults: Vec<V> = self
            .events
            .iter()
            .zip(&self.targets)
            .map(|(ev, target)| {
                let mut t = toml::Table::new();
                if let Some(a) = target {
                    t.insert("actuator".into(), V::String(a.clone()));
                }
                let kind = match ev.kind {
                    FaultKind::Plant(p) => p.as_str(),
                    FaultKind::Sensor(target, s) => {
                        t.insert("target".into(), V::String(target.as_str().into()));
                        s.as_str()
                    }
                };
                t.insert("kind".into(), V::String(kind.into()));
                t.insert("at_tick".into(), V::Integer(ev.start_tick as i64));
                if let Some(e) = ev.end_tick {
                    t.insert("until_tick".into(), V::Integer(e as i64));
                }
                if ev.ramp_ticks != 0 {
                    t.insert("ramp_ticks".into(), V::Integer(ev.ramp_ticks as i64));
                }
                if !ev.hold_at_onset {
                    t.insert("magnitude".into(), V::Float(ev.magnitude));
                }
                V::Table(t)
            })
            .collect();
        if !faults.is_empty() {
            root.insert("fault".into(), V::Array(faults));
        }
        let body = toml::to_string(&root).unwrap_or_default();
        format!("# ehas-hil fault schedule (resolved: times in ticks)\n{body}")
    }
}

/// Parses one `[[fault]]` table.
fn parse_event(mut r: Reader<'_>, tick_s: f64) -> Result<FaultEvent, ConfigError> {
    let kind_name = r.str("kind")?;
    let kind = parse_kind(&mut r, kind_name)?;
    let _ = r.opt_str("description")?;
    let start_tick = parse_start(&mut r, tick_s)?;
    let end_tick = parse_end(&mut r, tick_s, start_tick)?;
    let latching = matches!(
        kind,
        FaultKind::Sensor(_, SensorFault::StuckAt | SensorFault::DropOut)
    );
    let ramp_ticks = parse_ramp(&mut r, tick_s, latching, kind_name)?;

    let given = r.opt_f64("magnitude")?;
    let (magnitude, hold_at_onset) = match given {
        Some(m) => (m, false),
        None => (
            0.0,
            matches!(kind, FaultKind::Sensor(_, SensorFault::StuckAt)),
        ),
    };
    let ev = FaultEvent {
        start_tick,
        end_tick,
        kind,
        magnitude,
        ramp_ticks,
        hold_at_onset,
    };
    if given.is_some() {
        if let Err(rule) = check_magnitude(kind, magnitude) {
            return Err(r.invalid("magnitude", magnitude, rule));
        }
    }
    if let Err((key, value, rule)) = ev.check() {
        return Err(r.invalid(key, value, rule));
    }
    let (file, magnitude_key) = (r.file().to_string(), r.path("magnitude"));
    // Unknown keys first: a misspelt `magnitude` is reported as such, not as missing.
    r.finish()?;
    if given.is_none() && !latching {
        return Err(ConfigError::MissingKey {
            file,
            key: magnitude_key,
            expected: "a number (the fault's magnitude)",
        });
    }
    Ok(ev)
}

/// The event's `kind` (named `kind_name`), and its `target` where it is a sensor fault (a
/// plant fault takes none).
fn parse_kind(r: &mut Reader<'_>, kind_name: &str) -> Result<FaultKind, ConfigError> {
    if let Some(p) = plant_kind(kind_name) {
        if r.has("target") {
            let t = r.str("target")?;
            return Err(r.invalid(
                "target",
                format!("{t:?}"),
                format!("{kind_name} is a plant fault and takes no target"),
            ));
        }
        return Ok(FaultKind::Plant(p));
    }
    if let Some(s) = sensor_kind(kind_name) {
        let t = match r.choice("target", &["lvdt", "pressure_head", "pressure_rod"])? {
            "lvdt" => SensorTarget::Lvdt,
            "pressure_head" => SensorTarget::PressureHead,
            _ => SensorTarget::PressureRod,
        };
        return Ok(FaultKind::Sensor(t, s));
    }
    let all: Vec<&str> = PlantFault::ALL
        .iter()
        .map(|k| k.as_str())
        .chain(SensorFault::ALL.iter().map(|k| k.as_str()))
        .collect();
    Err(r.invalid(
        "kind",
        format!("{kind_name:?}"),
        format!("must be one of {}", all.join(", ")),
    ))
}

/// The start tick: `at_s` (seconds) or `at_tick`, one of them required.
fn parse_start(r: &mut Reader<'_>, tick_s: f64) -> Result<u64, ConfigError> {
    let start = match one_of(r, &["at_s", "at_tick"])? {
        Some("at_s") => opt_seconds(r, "at_s", tick_s)?,
        Some(_) => opt_u64(r, "at_tick")?,
        None => {
            return Err(ConfigError::MissingKey {
                file: r.file().to_string(),
                key: r.path("at_s"),
                expected: "at_s (seconds) or at_tick",
            })
        }
    };
    Ok(start.unwrap_or(0))
}

/// The end tick (`None`: the event lasts to the end of the run), from at most one of
/// `duration_s`, `until_s`, `duration_ticks` and `until_tick`: a duration of at least one
/// tick, an end after `start_tick`, and neither past [`MAX_TICK`].
fn parse_end(r: &mut Reader<'_>, tick_s: f64, start_tick: u64) -> Result<Option<u64>, ConfigError> {
    let keys = ["duration_s", "until_s", "duration_ticks", "until_tick"];
    let Some(key) = one_of(r, &keys)? else {
        return Ok(None);
    };
    let (n, relative, shown) = match key {
        "duration_s" | "until_s" => {
            let (n, given) = opt_seconds_given(r, key, tick_s)?.unwrap_or((0, 0.0));
            let shown = if key == "duration_s" {
                format!("{given} ({n} ticks)")
            } else {
                format!("{given} (tick {n})")
            };
            (n, key == "duration_s", shown)
        }
        _ => {
            let n = opt_u64(r, key)?.unwrap_or(0);
            (n, key == "duration_ticks", n.to_string())
        }
    };
    let end = if relative {
        if n == 0 {
            return Err(r.invalid(key, shown, "must last at least one tick"));
        }
        start_tick.saturating_add(n)
    } else {
        if n <= start_tick {
            return Err(r.invalid(
                key,
                shown,
                format!("must be after the start (tick {start_tick})"),
            ));
        }
        n
    };
    if end > MAX_TICK {
        return Err(r.invalid(key, end, format!("ends after tick {MAX_TICK}")));
    }
    Ok(Some(end))
}

/// The ramp in ticks (`ramp_s` or `ramp_ticks`, 0 without), refused for a latching fault
/// (`kind_name`).
fn parse_ramp(
    r: &mut Reader<'_>,
    tick_s: f64,
    latching: bool,
    kind_name: &str,
) -> Result<u64, ConfigError> {
    let ramp_key = one_of(r, &["ramp_s", "ramp_ticks"])?;
    if let (true, Some(k)) = (latching, ramp_key) {
        let shown = r.raw(k).map(|v| v.to_string()).unwrap_or_default();
        return Err(r.invalid(k, shown, format!("a ramp does not apply to {kind_name}")));
    }
    let ramp = match ramp_key {
        Some("ramp_s") => opt_seconds(r, "ramp_s", tick_s)?,
        Some(_) => opt_u64(r, "ramp_ticks")?,
        None => None,
    };
    Ok(ramp.unwrap_or(0))
}
