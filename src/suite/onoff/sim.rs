//! The scenario runs of suite `onoff`: the actuator stepped one substep at a time (so every
//! substep is a sample, as the spec's peaks are taken), driven by a command function of time.

use std::path::Path;

use crate::config::HilConfig;
use crate::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs, PwmCommand};

use super::super::SuiteError;

/// The parameter set of the suite.
pub const SET: &str = "hil-config/onoff-pwm.toml";
/// Ambient (gauge zero), Pa.
pub const P_AMB: f64 = 101_325.0;

/// One sample of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time at the end of the substep, ns.
    pub t_ns: i64,
    /// Position from the middle of the stroke (the spec's `xa`), m.
    pub x_m: f64,
    /// Velocity, m/s.
    pub v_m_s: f64,
    /// Piston-side pressure, bar gauge.
    pub p1_bar: f64,
    /// Valve openings (Kvout).
    pub kv: [f64; 2],
}

impl Sample {
    /// Time, s.
    pub fn t_s(&self) -> f64 {
        self.t_ns as f64 * 1e-9
    }
}

/// The suite's parameter set with `--set` style overrides.
pub fn params(sets: &[String]) -> Result<Params, SuiteError> {
    let cfg = HilConfig::load(Path::new(SET), sets)?;
    Ok(cfg.first().params.clone())
}

/// `params` with the substep set to `h_s` (and other overrides).
pub fn params_at(h_s: f64, more: &[&str]) -> Result<Params, SuiteError> {
    let mut sets = vec![format!("simulation.substep_s={h_s:e}")];
    sets.extend(more.iter().map(|s| s.to_string()));
    params(&sets)
}

/// Runs `p` from rest at mid-stroke until `t_end_s`, one substep per step; `cmd(t_ns, last)`
/// gives the inputs of the substep starting at `t_ns` from the last sample.
pub fn run(
    p: &Params,
    t_end_s: f64,
    mut cmd: impl FnMut(i64, &Sample) -> PlantInputs,
) -> Vec<Sample> {
    let mut m = AnyPlant::new(ModelKind::Reference, p);
    let mid = 0.5 * p.stroke_m;
    let rest = PlantInputs::at_rest(p);
    m.reset(&InitialState::at(mid), &rest);
    let h_ns = (p.reference_dt_s * 1e9).round() as i64;
    let steps = (t_end_s * 1e9 / h_ns as f64).round() as i64;
    let o = m.outputs();
    let mut last = Sample {
        t_ns: 0,
        x_m: o.position_m - mid,
        v_m_s: 0.0,
        p1_bar: (o.p_head_pa - P_AMB) * 1e-5,
        kv: [0.0; 2],
    };
    let mut out = Vec::with_capacity(steps as usize + 1);
    out.push(last);
    for i in 0..steps {
        let inputs = cmd(i * h_ns, &last);
        let o = m.step(&inputs, h_ns as f64 * 1e-9);
        last = Sample {
            t_ns: (i + 1) * h_ns,
            x_m: o.position_m - mid,
            v_m_s: o.velocity_m_s,
            p1_bar: (o.p_head_pa - P_AMB) * 1e-5,
            kv: [o.valve_opening_1, o.valve_opening_2],
        };
        out.push(last);
    }
    out
}

/// Raw bits `b` over `[t_on_ns, t_off_ns)`, 0 elsewhere.
pub fn pulse(
    p: &Params,
    b: u32,
    t_on_ns: i64,
    t_off_ns: i64,
) -> impl Fn(i64, &Sample) -> PlantInputs {
    let rest = PlantInputs::at_rest(p);
    move |t, _| PlantInputs {
        valve_bits: if (t_on_ns..t_off_ns).contains(&t) {
            b
        } else {
            0
        },
        ..rest
    }
}

/// A PWM descriptor from `t0_ns` on (raw bits 0 before).
pub fn pwm_from(p: &Params, t0_ns: i64, d: PwmCommand) -> impl Fn(i64, &Sample) -> PlantInputs {
    let rest = PlantInputs::at_rest(p);
    move |t, _| PlantInputs {
        pwm: (t >= t0_ns).then_some(d),
        ..rest
    }
}

/// A 1 kHz raw-bit PWM from `t0_ns`: a period of `period_ticks` ticks of 1 ms, valve 1 on for
/// `round(duty period_ticks)` of them (what a controller without the descriptor can do).
pub fn raw_pwm_from(
    p: &Params,
    t0_ns: i64,
    duty: f64,
    period_ticks: i64,
) -> impl Fn(i64, &Sample) -> PlantInputs {
    let rest = PlantInputs::at_rest(p);
    let on = (duty * period_ticks as f64).round() as i64;
    move |t, _| {
        let tick = (t - t0_ns).div_euclid(1_000_000);
        PlantInputs {
            valve_bits: u32::from(t >= t0_ns && tick.rem_euclid(period_ticks) < on),
            ..rest
        }
    }
}

/// Least-squares slope (m/s) and peak-to-peak residual (m) of `x` over `[t_a, t_b]` ns,
/// from the samples on whole 0.1 ms.
pub fn slope_and_fluctuation(s: &[Sample], t_a: i64, t_b: i64) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = s
        .iter()
        .filter(|q| q.t_ns >= t_a && q.t_ns <= t_b && q.t_ns % 100_000 == 0)
        .map(|q| (q.t_s(), q.x_m))
        .collect();
    let n = pts.len() as f64;
    let (mt, mx) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, x)| (a + t / n, b + x / n));
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, x) in &pts {
        sxy += (t - mt) * (x - mx);
        sxx += (t - mt) * (t - mt);
    }
    let slope = sxy / sxx;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (t, x) in &pts {
        let r = x - (mx + slope * (t - mt));
        lo = lo.min(r);
        hi = hi.max(r);
    }
    (slope, hi - lo)
}

/// The steady velocity (m/s) and P1 (bar g) with bits `b` held from t = 0 (at 0.3 s).
pub fn steady(p: &Params, b: u32) -> (f64, f64) {
    let s = run(p, 0.3, pulse(p, b, 0, i64::MAX));
    let last = s[s.len() - 1];
    (last.v_m_s, last.p1_bar)
}

/// The S7 closed loop: reference 0 stepping to `r_m` at 10 ms, a controller at the 33 Hz
/// boundaries `t_k = round(k 1e9 / 33)` ns (grid from t = 0) setting period `k` from `xa` at
/// the last substep boundary at or before `t_k`: within `dead_band_m`, direction 0; else
/// direction `sign(e)`, duty `min(1, offset + 100/m |e|)`.
pub fn closed_loop(
    p: &Params,
    t_end_s: f64,
    r_m: f64,
    dead_band_m: f64,
    offset: f64,
) -> Vec<Sample> {
    let rest = PlantInputs::at_rest(p);
    let h_ns = (p.reference_dt_s * 1e9).round() as i64;
    let mut k: u64 = 0;
    let mut d = PwmCommand {
        duty: 0.0,
        hz: 33.0,
        direction: 0,
        phase: 0.0,
    };
    run(p, t_end_s, move |t, last| {
        let t_k = (k as f64 * 1e9 / 33.0).round() as i64;
        if t_k < t + h_ns {
            // boundary k falls in this substep: the state at its start is the last sample
            let r = if t_k >= 10_000_000 { r_m } else { 0.0 };
            let e = r - last.x_m;
            d.direction = if e.abs() <= dead_band_m {
                0
            } else if e > 0.0 {
                1
            } else {
                -1
            };
            d.duty = if d.direction == 0 {
                0.0
            } else {
                (offset + 100.0 * e.abs()).min(1.0)
            };
            k += 1;
        }
        PlantInputs {
            pwm: Some(d),
            ..rest
        }
    })
}
