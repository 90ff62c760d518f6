//! Physical validity of a plant state: catches a model that went non-finite or left the range
//! a healthy actuator can reach (a diverging integrator, typically forward Euler at too large a
//! step, gives finite but absurd pressures long before it gives NaN).
//!
//! Every tick the caller checks the plant's position, velocity and both chamber pressures
//! against bounds derived from the parameters and from the envelope of the inputs seen so far
//! (the highest supply pressure, the largest |load|, the worst fault factors). With
//! `A_min = min(AH, AR)`, `A_max = max(AH, AR)`:
//!
//! ```text
//! p_ref    = highest supply (or return, or given initial chamber) pressure seen, Pa
//! Fn_max   = fn_per_ma * (i_max_ma - deadband_ma) * valve gain       (full opening)
//! v_valve  = Fn_max * sqrt(p_ref) / A_min                            (valve-limited speed)
//! F_env    = |load|_max + friction factor * (max(static_n, coulomb_n) + B * v_valve)
//! p_static = (p_ref * A_max + F_env) / A_min                         (area intensification)
//! q(p)     = (Fn_max * sqrt(p) + (c_il + c_el) * p) / A_min           (speed through a fully
//!                                                                     open valve and the leaks)
//! k_ls     = sqrt(Kb * M / Vpw)       (pressure peak per m/s of the liquid spring stopping M)
//! v_bound  = q(p_static + k_ls * q(p_static))
//! p_dyn    = k_ls * v_bound
//! pressure: floor - p_max <= p <= p_max,  p_max = BOUND_FACTOR * (p_static + p_dyn)
//! velocity: |v| <= BOUND_FACTOR * v_bound
//! position: 0 <= x <= stroke_m   (both models clamp at the stops)
//! ```
//!
//! `p_static` is the highest pressure a chamber reaches in a force balance (the head at the
//! highest supply, the load and friction pressing on the smaller area); `v_bound` is the
//! fastest the piston can push fluid through a fully open valve and the leaks when the outflow
//! chamber is at that pressure plus the liquid-spring peak of the moving mass; `p_dyn` is the
//! pressure peak of the liquid spring stopping the mass at that speed in the smallest chamber
//! volume. Each term is already an upper bound; [`BOUND_FACTOR`] = 3 on top makes "outside the
//! bounds" mean "far beyond anything a healthy actuator can do". For `gt-fuel` at rated supply
//! and no load: `p_max` = 761 bar (supply 70 bar) and `|v|` <= 2.5 m/s (no-load speed
//! 0.27 m/s extending, 0.44 m/s retracting). Every shipped scenario on every shipped parameter
//! set stays below 25 % of its bounds with both models (the worst: the 48.5 kg rudder's
//! liquid-spring overshoot, `tests/model_validity.rs`); a forward-Euler reference model at
//! 100 us exceeds them within a few ticks of starting to diverge.
//!
//! Pressures just below the floor (the simplified model under a large aiding load) are not a
//! validity matter: the lower bound is as far below the floor as the upper one is above zero.
//! The check is pure, allocation-free and costs a few comparisons per tick (the bounds are
//! recomputed only when the input envelope widens).

use serde::{Deserialize, Deserializer, Serialize};

use super::{InitialState, ModelKind, Params, PlantFaults, PlantInputs, PlantOutputs};

/// Safety factor on the derived bounds: a value beyond `BOUND_FACTOR` times what the parameters
/// allow is invalid.
pub const BOUND_FACTOR: f64 = 3.0;

/// A checked state variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateVar {
    /// Piston position, m.
    PositionM,
    /// Piston velocity, m/s.
    VelocityMS,
    /// Head-end pressure, Pa.
    PHeadPa,
    /// Rod-end pressure, Pa.
    PRodPa,
}

impl StateVar {
    /// The variable's name, as in [`PlantOutputs`] and the CSV traces.
    pub fn name(self) -> &'static str {
        match self {
            StateVar::PositionM => "position_m",
            StateVar::VelocityMS => "velocity_m_s",
            StateVar::PHeadPa => "p_head_pa",
            StateVar::PRodPa => "p_rod_pa",
        }
    }

    /// Its unit.
    pub fn unit(self) -> &'static str {
        match self {
            StateVar::PositionM => "m",
            StateVar::VelocityMS => "m/s",
            StateVar::PHeadPa | StateVar::PRodPa => "Pa",
        }
    }

    fn code(self) -> u64 {
        match self {
            StateVar::PositionM => 0,
            StateVar::VelocityMS => 1,
            StateVar::PHeadPa => 2,
            StateVar::PRodPa => 3,
        }
    }

    fn from_code(c: u64) -> StateVar {
        match c {
            0 => StateVar::PositionM,
            1 => StateVar::VelocityMS,
            2 => StateVar::PHeadPa,
            _ => StateVar::PRodPa,
        }
    }
}

/// The first invalid value of a run: which tick, which model, which variable.
///
/// JSON has no NaN or infinity: `serde_json` writes a non-finite `value`, `low` or `high` as
/// `null`, and reading it back gives NaN.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelInvalid {
    /// The tick whose step produced it (0-based; the state at the end of that tick).
    pub tick: u64,
    /// The model that produced it.
    pub model: ModelKind,
    /// The variable.
    pub variable: StateVar,
    /// Its value (NaN or infinite when not finite).
    #[serde(deserialize_with = "f64_or_nan")]
    pub value: f64,
    /// The lower bound in force.
    #[serde(deserialize_with = "f64_or_nan")]
    pub low: f64,
    /// The upper bound in force.
    #[serde(deserialize_with = "f64_or_nan")]
    pub high: f64,
}

/// An `f64` that may have been written as `null` (a non-finite value in JSON): NaN then.
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl ModelInvalid {
    /// Packs it into five words, for lock-free hand-over from the real-time thread.
    pub fn to_words(&self) -> [u64; 5] {
        let model = match self.model {
            ModelKind::Simplified => 0,
            ModelKind::Reference => 1,
        };
        [
            self.tick,
            model << 8 | self.variable.code(),
            self.value.to_bits(),
            self.low.to_bits(),
            self.high.to_bits(),
        ]
    }

    /// The inverse of [`ModelInvalid::to_words`].
    pub fn from_words(w: [u64; 5]) -> ModelInvalid {
        ModelInvalid {
            tick: w[0],
            model: if w[1] >> 8 == 0 {
                ModelKind::Simplified
            } else {
                ModelKind::Reference
            },
            variable: StateVar::from_code(w[1] & 0xff),
            value: f64::from_bits(w[2]),
            low: f64::from_bits(w[3]),
            high: f64::from_bits(w[4]),
        }
    }
}

/// A value for a message: plain with four decimals from 1e-3 to 1e6, else scientific.
fn num(x: f64) -> String {
    if x == 0.0 || (x.abs() >= 1e-3 && x.abs() < 1e6) {
        format!("{x:.4}")
    } else {
        format!("{x:.4e}")
    }
}

impl std::fmt::Display for ModelInvalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = self.variable.unit();
        write!(
            f,
            "{} model invalid at tick {}: {} = {} {unit}",
            self.model.as_str(),
            self.tick,
            self.variable.name(),
            num(self.value),
        )?;
        if self.value.is_finite() {
            write!(
                f,
                " is outside [{}, {}] {unit}, the range a healthy actuator can reach with these parameters",
                num(self.low),
                num(self.high),
            )
        } else {
            write!(f, " is not finite")
        }
    }
}

impl std::error::Error for ModelInvalid {}

/// The bounds in force, from the parameters and the input envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Largest |velocity|, m/s.
    pub velocity_max_m_s: f64,
    /// Lowest chamber pressure, Pa.
    pub pressure_min_pa: f64,
    /// Highest chamber pressure, Pa.
    pub pressure_max_pa: f64,
}

/// The per-tick validity check (see the module docs for the bounds).
#[derive(Debug, Clone)]
pub struct ValidityCheck {
    stroke_m: f64,
    position_margin_m: f64,
    a_min_m2: f64,
    a_max_m2: f64,
    fn_full: f64,
    friction_hold_n: f64,
    viscous_n_s_per_m: f64,
    leak_m3_s_pa: f64,
    spring: f64,
    floor_pa: f64,
    // envelope of what was seen
    p_ref_pa: f64,
    load_n: f64,
    friction_factor: f64,
    gain_factor: f64,
    extra_leak_m3_s_pa: f64,
    bounds: Bounds,
}

impl ValidityCheck {
    /// The check for a parameter set, with the envelope at the configured pressures.
    pub fn new(p: &Params) -> Self {
        let mut c = ValidityCheck {
            stroke_m: p.stroke_m,
            // spring-damper stops and compliant structure (the rudder servo) let the output
            // pass the stroke's ends by the penetration and the deflections: half a stroke
            // beyond either end is far outside anything healthy
            position_margin_m: if p.rudder.is_some() {
                0.5 * p.stroke_m
            } else {
                0.0
            },
            a_min_m2: p.area_head_m2.min(p.area_rod_m2),
            a_max_m2: p.area_head_m2.max(p.area_rod_m2),
            fn_full: match &p.onoff {
                Some(o) => o.equivalent_flow_number(p.supply_pa),
                None => p.valve_fn_per_ma * (p.valve_i_max_ma - p.valve_deadband_ma).max(0.0),
            },
            friction_hold_n: p.static_n.max(p.coulomb_n),
            viscous_n_s_per_m: p.viscous_n_s_per_m,
            leak_m3_s_pa: p.leak_internal_m3_s_pa + p.leak_external_m3_s_pa,
            spring: (p.bulk_modulus_pa * p.mass_kg / p.pipe_volume_m3).sqrt(),
            floor_pa: p.pressure_floor_pa,
            p_ref_pa: p.supply_pa.max(p.return_pa),
            load_n: 0.0,
            friction_factor: 1.0,
            gain_factor: 1.0,
            extra_leak_m3_s_pa: 0.0,
            bounds: Bounds {
                velocity_max_m_s: 0.0,
                pressure_min_pa: 0.0,
                pressure_max_pa: 0.0,
            },
        };
        if let Some(pump) = &p.pump {
            for s in pump.supply_pa.iter().chain(&pump.return_pa) {
                c.p_ref_pa = c.p_ref_pa.max(*s);
            }
        }
        c.recompute();
        c
    }

    /// Widens the envelope to a run's initial state (given chamber pressures count as seen).
    pub fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        for p in [init.p_head_pa, init.p_rod_pa].into_iter().flatten() {
            if p.is_finite() {
                self.p_ref_pa = self.p_ref_pa.max(p);
            }
        }
        self.observe(inputs, &PlantFaults::default());
        self.recompute();
    }

    /// Widens the envelope to this tick's inputs and plant faults (before checking its state).
    #[inline]
    pub fn observe(&mut self, inputs: &PlantInputs, faults: &PlantFaults) {
        let p = inputs.supply_pa.max(inputs.return_pa);
        let load = inputs.load_n.abs();
        if p > self.p_ref_pa
            || load > self.load_n
            || faults.friction_factor > self.friction_factor
            || faults.valve_gain_factor > self.gain_factor
            || faults.extra_leak_internal_m3_s_pa + faults.extra_leak_external_m3_s_pa
                > self.extra_leak_m3_s_pa
        {
            // `max` ignores a NaN input, so the envelope stays finite
            self.p_ref_pa = self.p_ref_pa.max(p);
            self.load_n = self.load_n.max(load);
            self.friction_factor = self.friction_factor.max(faults.friction_factor);
            self.gain_factor = self.gain_factor.max(faults.valve_gain_factor);
            self.extra_leak_m3_s_pa = self
                .extra_leak_m3_s_pa
                .max(faults.extra_leak_internal_m3_s_pa + faults.extra_leak_external_m3_s_pa);
            self.recompute();
        }
    }

    fn recompute(&mut self) {
        let fn_max = self.fn_full * self.gain_factor;
        let v_valve = fn_max * self.p_ref_pa.max(0.0).sqrt() / self.a_min_m2;
        let f_env = self.load_n
            + self.friction_factor * (self.friction_hold_n + self.viscous_n_s_per_m * v_valve);
        let p_static = (self.p_ref_pa.max(0.0) * self.a_max_m2 + f_env) / self.a_min_m2;
        let leak = self.leak_m3_s_pa + self.extra_leak_m3_s_pa;
        let flow_speed = |p: f64| (fn_max * p.sqrt() + leak * p) / self.a_min_m2;
        // the moving mass compresses the outflow chamber by up to the liquid-spring peak of the
        // valve-limited speed, which drives the outflow harder
        let p_drive = p_static + flow_speed(p_static) * self.spring;
        let v_bound = flow_speed(p_drive);
        let p_max = BOUND_FACTOR * (p_static + v_bound * self.spring);
        self.bounds = Bounds {
            velocity_max_m_s: BOUND_FACTOR * v_bound,
            pressure_min_pa: self.floor_pa - p_max,
            pressure_max_pa: p_max,
        };
    }

    /// The bounds in force.
    pub fn bounds(&self) -> Bounds {
        self.bounds
    }

    /// Checks a state: `Err((variable, value, low, high))` for the first variable that is not
    /// finite or outside its bounds (position, velocity, head pressure, rod pressure).
    #[inline]
    pub fn check(&self, o: &PlantOutputs) -> Result<(), (StateVar, f64, f64, f64)> {
        let b = &self.bounds;
        let v_max = b.velocity_max_m_s;
        let checks = [
            (
                StateVar::PositionM,
                o.position_m,
                -self.position_margin_m,
                self.stroke_m + self.position_margin_m,
            ),
            (StateVar::VelocityMS, o.velocity_m_s, -v_max, v_max),
            (
                StateVar::PHeadPa,
                o.p_head_pa,
                b.pressure_min_pa,
                b.pressure_max_pa,
            ),
            (
                StateVar::PRodPa,
                o.p_rod_pa,
                b.pressure_min_pa,
                b.pressure_max_pa,
            ),
        ];
        for (var, x, lo, hi) in checks {
            // written so that NaN fails too
            if !(x >= lo && x <= hi) {
                return Err((var, x, lo, hi));
            }
        }
        Ok(())
    }

    /// [`ValidityCheck::check`] as a [`ModelInvalid`] for `tick` and `model`.
    #[inline]
    pub fn check_tick(
        &self,
        tick: u64,
        model: ModelKind,
        o: &PlantOutputs,
    ) -> Result<(), ModelInvalid> {
        self.check(o)
            .map_err(|(variable, value, low, high)| ModelInvalid {
                tick,
                model,
                variable,
                value,
                low,
                high,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::HilConfig;

    fn cfg() -> HilConfig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
        HilConfig::load(&path, &[]).expect("gt-fuel loads")
    }

    #[test]
    fn gt_fuel_bounds_are_the_documented_ones() {
        let c = cfg();
        let b = ValidityCheck::new(&c.actuators[0].params).bounds();
        // the module docs quote these
        assert!((b.pressure_max_pa / 1e5 - 761.0).abs() < 1.0, "{b:?}");
        assert!((b.velocity_max_m_s - 2.52).abs() < 0.01, "{b:?}");
        assert_eq!(
            b.pressure_min_pa,
            c.actuators[0].params.pressure_floor_pa - b.pressure_max_pa
        );
    }

    #[test]
    fn each_variable_is_caught_and_named() {
        let c = cfg();
        let v = ValidityCheck::new(&c.actuators[0].params);
        let b = v.bounds();
        let mut ok = PlantOutputs {
            position_m: 0.02,
            velocity_m_s: 0.1,
            p_head_pa: 5e6,
            p_rod_pa: 2e6,
            ..PlantOutputs::default()
        };
        assert!(v.check(&ok).is_ok());
        ok.position_m = c.actuators[0].params.stroke_m;
        assert!(v.check(&ok).is_ok(), "at the stop is valid");
        type Set = fn(&mut PlantOutputs, f64);
        let cases: [(Set, f64, StateVar); 8] = [
            (|o, x| o.position_m = x, f64::NAN, StateVar::PositionM),
            (|o, x| o.position_m = x, -1e-6, StateVar::PositionM),
            (
                |o, x| o.velocity_m_s = x,
                f64::INFINITY,
                StateVar::VelocityMS,
            ),
            (|o, x| o.velocity_m_s = x, -3.0, StateVar::VelocityMS),
            (|o, x| o.p_head_pa = x, 1.7e9, StateVar::PHeadPa),
            (|o, x| o.p_head_pa = x, f64::NAN, StateVar::PHeadPa),
            (|o, x| o.p_rod_pa = x, -1e9, StateVar::PRodPa),
            (
                |o, x| o.p_rod_pa = x,
                b.pressure_max_pa * 1.01,
                StateVar::PRodPa,
            ),
        ];
        for (set, x, var) in cases {
            let mut o = ok;
            set(&mut o, x);
            let e = v.check_tick(7, ModelKind::Reference, &o).unwrap_err();
            assert_eq!(e.variable, var, "{x}");
            assert_eq!(e.tick, 7);
            let text = e.to_string();
            assert!(
                text.contains("tick 7") && text.contains(var.name()),
                "{text}"
            );
            assert_eq!(ModelInvalid::from_words(e.to_words()).to_string(), text);
        }
    }

    #[test]
    fn serialised_names_are_the_variable_names() {
        for v in [
            StateVar::PositionM,
            StateVar::VelocityMS,
            StateVar::PHeadPa,
            StateVar::PRodPa,
        ] {
            let json = serde_json::to_string(&v).expect("serialises");
            assert_eq!(json, format!("\"{}\"", v.name()));
            assert_eq!(StateVar::from_code(v.code()), v);
        }
    }

    #[test]
    fn the_envelope_widens_with_supply_load_and_faults_only() {
        let c = cfg();
        let mut v = ValidityCheck::new(&c.actuators[0].params);
        let b0 = v.bounds();
        let mut inputs = PlantInputs::at_rest(&c.actuators[0].params);
        inputs.supply_pa = 0.5 * c.actuators[0].params.supply_pa;
        v.observe(&inputs, &PlantFaults::default());
        assert_eq!(v.bounds(), b0, "a lower supply never narrows the bounds");
        inputs.load_n = -20_000.0;
        v.observe(&inputs, &PlantFaults::default());
        let b1 = v.bounds();
        assert!(
            b1.pressure_max_pa > b0.pressure_max_pa + 20_000.0 / c.actuators[0].params.area_rod_m2
        );
        let faults = PlantFaults {
            extra_leak_internal_m3_s_pa: 1e-11,
            ..PlantFaults::default()
        };
        v.observe(&inputs, &faults);
        assert!(v.bounds().velocity_max_m_s > b1.velocity_max_m_s);
        inputs.supply_pa = f64::NAN;
        v.observe(&inputs, &faults);
        assert!(
            v.bounds().pressure_max_pa.is_finite(),
            "NaN inputs never widen"
        );
    }
}
