//! `[simulation.ros4]`: the `ros4` integrator's step control (issue 13). Its own keys, so that
//! `simulation.reference_dt_s` stays the step of RK4 and Euler: a file that selects `ros4`
//! keeps RK4's 10 us there, and `--set simulation.integrator="rk4"` on it runs a stable RK4.
//!
//! ```toml
//! [simulation.ros4]
//! position_tol_m = 2e-8       # local error per step allowed in the position, m
//! pressure_tol_pa = 200.0     # ... in each chamber pressure, Pa
//! velocity_tol_m_s = 2e-5     # ... in the velocity, m/s
//! min_steps_per_tick = 2      # fewest steps per tick
//! max_steps_per_tick = 16     # most steps per tick, rejected ones included (<= 64)
//! ```

use serde::{Deserialize, Serialize, Serializer};

use super::de::Check;
use super::ConfigError;
use crate::model::Ros4Settings;

/// Most steps per tick `max_steps_per_tick` may ask for (64 steps of 15.6 us at 1 ms).
pub const MAX_ROS4_STEPS_PER_TICK: f64 = 64.0;

/// `[simulation.ros4]`; every key optional, the defaults of [`Ros4Settings::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros4Section {
    /// See [`Ros4Settings::position_tol_m`].
    pub position_tol_m: Option<f64>,
    /// See [`Ros4Settings::pressure_tol_pa`].
    pub pressure_tol_pa: Option<f64>,
    /// See [`Ros4Settings::velocity_tol_m_s`].
    pub velocity_tol_m_s: Option<f64>,
    /// See [`Ros4Settings::min_steps_per_tick`].
    #[serde(serialize_with = "whole")]
    pub min_steps_per_tick: Option<f64>,
    /// See [`Ros4Settings::max_steps_per_tick`].
    #[serde(serialize_with = "whole")]
    pub max_steps_per_tick: Option<f64>,
}

fn whole<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.serialize_i64(*x as i64),
        None => s.serialize_none(),
    }
}

impl Ros4Section {
    /// The settings, each key checked (`c` is the `simulation.ros4` section's checker).
    pub fn resolve(&self, c: Check<'_>) -> Result<Ros4Settings, ConfigError> {
        let d = Ros4Settings::default();
        let tol = |key: &str, v: Option<f64>, d: f64| match v {
            Some(x) if !x.is_finite() => Err(c.invalid(key, x, "must be finite and > 0")),
            Some(x) => c.positive(key, x),
            None => Ok(d),
        };
        let rule = format!("must be a whole number in 1..={MAX_ROS4_STEPS_PER_TICK}");
        let count = |key: &str, v: Option<f64>, d: u32| match v {
            Some(x) => c
                .whole(key, x, 1.0, MAX_ROS4_STEPS_PER_TICK, &rule)
                .map(|n| n as u32),
            None => Ok(d),
        };
        let s = Ros4Settings {
            position_tol_m: tol("position_tol_m", self.position_tol_m, d.position_tol_m)?,
            pressure_tol_pa: tol("pressure_tol_pa", self.pressure_tol_pa, d.pressure_tol_pa)?,
            velocity_tol_m_s: tol(
                "velocity_tol_m_s",
                self.velocity_tol_m_s,
                d.velocity_tol_m_s,
            )?,
            min_steps_per_tick: count(
                "min_steps_per_tick",
                self.min_steps_per_tick,
                d.min_steps_per_tick,
            )?,
            max_steps_per_tick: count(
                "max_steps_per_tick",
                self.max_steps_per_tick,
                d.max_steps_per_tick,
            )?,
        };
        if s.min_steps_per_tick > s.max_steps_per_tick {
            return Err(c.invalid(
                "min_steps_per_tick",
                s.min_steps_per_tick,
                format!(
                    "must be <= simulation.ros4.max_steps_per_tick ({})",
                    s.max_steps_per_tick
                ),
            ));
        }
        Ok(s)
    }

    /// The section that resolves to `s`; `None` for the defaults (the key is then left out
    /// of a written file).
    pub fn of(s: &Ros4Settings) -> Option<Self> {
        (*s != Ros4Settings::default()).then_some(Ros4Section {
            position_tol_m: Some(s.position_tol_m),
            pressure_tol_pa: Some(s.pressure_tol_pa),
            velocity_tol_m_s: Some(s.velocity_tol_m_s),
            min_steps_per_tick: Some(s.min_steps_per_tick as f64),
            max_steps_per_tick: Some(s.max_steps_per_tick as f64),
        })
    }
}
