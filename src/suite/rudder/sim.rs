//! Running the rudder servo's scenarios and measuring their figures (spec section 7).
//!
//! Records are in the spec's coordinates: positions from neutral (the plant reports them from
//! the retracted end, `stroke/2` further).

use std::path::Path;

use crate::config::HilConfig;
use crate::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs};
use crate::suite::SuiteError;

/// One record, spec coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rec {
    /// Time, s.
    pub t_s: f64,
    /// Surface xm, m.
    pub xm: f64,
    /// Rod stroke xr, m.
    pub xr: f64,
    /// Surface speed vm, m/s.
    pub vm: f64,
    /// Load pressure P1 - P2, Pa.
    pub pl: f64,
    /// Chamber 1, Pa.
    pub p1: f64,
    /// Chamber 2, Pa.
    pub p2: f64,
    /// Spool xv / xmax.
    pub xv: f64,
}

/// A scenario run: the set, its overrides, the command step.
#[derive(Debug, Clone)]
pub struct Run {
    /// Parameter file.
    pub file: String,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// Command (lever xi, or spool in test mode) after the step, m.
    pub u_m: f64,
    /// Step time, s (a tick boundary).
    pub step_s: f64,
    /// Run length, s.
    pub t_end_s: f64,
}

/// The shipped servo sets: (fluid label, file).
pub const FLUIDS: [(&str, &str); 3] = [
    ("500B-4", "hil-config/rudder-servo-skydrol-500b4.toml"),
    ("LD-4", "hil-config/rudder-servo-skydrol-ld4.toml"),
    ("Skydrol 5", "hil-config/rudder-servo-skydrol-5.toml"),
];

/// Loads `file` with `sets`.
pub fn params(file: &str, sets: &[String]) -> Result<Params, SuiteError> {
    Ok(HilConfig::load(Path::new(file), sets)?
        .first()
        .params
        .clone())
}

impl Run {
    /// A run of `file` with `sets`.
    pub fn new(file: &str, sets: &[&str], u_m: f64, t_end_s: f64) -> Self {
        Run {
            file: file.to_string(),
            sets: sets.iter().map(|s| s.to_string()).collect(),
            u_m,
            step_s: 0.010,
            t_end_s,
        }
    }

    /// Runs `kind` from rest at neutral; records every `record_s` (the reference form at
    /// 0.1 ms records, its substeps unchanged; the simplified form at its tick).
    pub fn go(&self, kind: ModelKind) -> Result<Vec<Rec>, SuiteError> {
        let p = params(&self.file, &self.sets)?;
        let h = 0.5 * p.stroke_m;
        let record_s = match kind {
            ModelKind::Reference => 1e-4,
            ModelKind::Simplified => p.tick_s,
        };
        let mut plant = AnyPlant::new(kind, &p);
        let mut inputs = PlantInputs::at_rest(&p);
        plant.reset(&InitialState::at(h), &inputs);
        let n = (self.t_end_s / record_s).round() as usize;
        let k_step = (self.step_s / record_s).round() as usize;
        let mut out = Vec::with_capacity(n + 1);
        let rec = |t_s: f64, o: &crate::model::PlantOutputs| Rec {
            t_s,
            xm: o.position_m - h,
            xr: o.rod_position_m - h,
            vm: o.velocity_m_s,
            pl: o.p_head_pa - o.p_rod_pa,
            p1: o.p_head_pa,
            p2: o.p_rod_pa,
            xv: o.valve_opening_1,
        };
        out.push(rec(0.0, &plant.outputs()));
        for k in 0..n {
            inputs.lever_input_m = if k >= k_step { self.u_m } else { 0.0 };
            let o = plant.step(&inputs, record_s);
            if !(o.position_m.is_finite() && o.p_head_pa.is_finite()) {
                return Err(SuiteError::Model(format!(
                    "{} went non-finite at t = {:.4} s",
                    self.file,
                    (k + 1) as f64 * record_s
                )));
            }
            out.push(rec((k + 1) as f64 * record_s, &o));
        }
        Ok(out)
    }
}

/// The first upward crossing of `level` by `f` after `from_s`, interpolated, s (NaN: none).
pub fn crossing(r: &[Rec], from_s: f64, level: f64, f: fn(&Rec) -> f64) -> f64 {
    for w in r.windows(2) {
        let (a, b) = (f(&w[0]), f(&w[1]));
        if w[1].t_s > from_s && a < level && b >= level {
            return w[0].t_s + (level - a) / (b - a) * (w[1].t_s - w[0].t_s);
        }
    }
    f64::NAN
}

/// The largest `f` over `[t0, t1]`.
pub fn max_over(r: &[Rec], t0: f64, t1: f64, f: fn(&Rec) -> f64) -> f64 {
    r.iter()
        .filter(|x| x.t_s >= t0 && x.t_s <= t1)
        .map(f)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The smallest `f` over `[t0, t1]`.
pub fn min_over(r: &[Rec], t0: f64, t1: f64, f: fn(&Rec) -> f64) -> f64 {
    r.iter()
        .filter(|x| x.t_s >= t0 && x.t_s <= t1)
        .map(f)
        .fold(f64::INFINITY, f64::min)
}

/// Peak to peak of `f` over `[t0, t1]`.
pub fn p2p(r: &[Rec], t0: f64, t1: f64, f: fn(&Rec) -> f64) -> f64 {
    max_over(r, t0, t1, f) - min_over(r, t0, t1, f)
}

/// The value of `f` nearest `t_s`.
pub fn at(r: &[Rec], t_s: f64, f: fn(&Rec) -> f64) -> f64 {
    r.iter()
        .min_by(|a, b| (a.t_s - t_s).abs().total_cmp(&(b.t_s - t_s).abs()))
        .map(f)
        .unwrap_or(f64::NAN)
}

/// The first time after `from_s` where `pred` holds (NaN: never).
pub fn first(r: &[Rec], from_s: f64, pred: impl Fn(&Rec) -> bool) -> f64 {
    r.iter()
        .find(|x| x.t_s > from_s && pred(x))
        .map(|x| x.t_s)
        .unwrap_or(f64::NAN)
}

/// The time of the largest `f` (first if tied).
pub fn argmax(r: &[Rec], f: fn(&Rec) -> f64) -> f64 {
    let mut best = (f64::NEG_INFINITY, f64::NAN);
    for x in r {
        if f(x) > best.0 {
            best = (f(x), x.t_s);
        }
    }
    best.1
}
