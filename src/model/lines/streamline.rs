//! M8 of spec 000 section 5: the paper's nondimensional streamline (its "Active control"
//! section) realised on a line actuator, the unit-step throttle and the Eq. 26 throttle
//! controller. Report only: the paper leaves the inputs open (spec 000 section 6).
//!
//! How the relative streamline becomes this actuator (docs/seed-moc.md lists the choices):
//!
//! * the streamline length `L_s` follows from the configured head line, which is the
//!   paper's valve-to-cylinder-inlet section `(f_ip - f1) L_s`; the supply line (rail to
//!   valve) is `f1 L_s`; the chamber, the remaining `(1 - f_ip) L_s` at area ratio 50, stays
//!   the lumped chamber of the actuator (spec 000 2.4);
//! * one pipe area `A1 = AH / 50` for the supply and the head line (the paper's single
//!   `A2/A1 = 50`), so the supply-line velocity at the valve is the head line's;
//! * `xi_pk = 0.3` is the initial chamber pressure `p_c = PL + 0.3 (Ps - PL)` in both chambers
//!   and their lines (spec 000 3), the supply line at `Ps` (Eq. 19);
//! * `xi_sa = 0.05` is the inlet loss at the chamber ends (`lines.inlet_loss`, spec 000 2.4);
//!   `xi_sv = 0.05` has no place of its own: the valve's loss is its orifice law (the reading
//!   of Eq. 20's loss factor, spec 000 6), and a Bernoulli loss of 0.05 on the line velocity
//!   head would be as small as the inlet loss (`xi rho u^2 / 2`, reported);
//! * the throttle is the valve's relative opening `xi_r = I / i_max` with the lag and the dead
//!   band bypassed (the unit step is `xi_r = 1`);
//! * Eq. 26, `xi_r' = -k sgn(u - u_lim)` in relative time, with `u` the supply line's velocity
//!   at its valve end and `u_lim = (Ps - PL) / (rho a)`, where M6's relative velocity is 1.
//!   The paper's relative time is the full-stroke time `T_s` (spec 000 5 M8); the wave time
//!   `L_s / a` is run beside it as the other reading.
//!
//! Offline code: it allocates freely (traces).

use super::super::{InitialState, Params, Plant, PlantInputs};
use super::scenarios::lag_and_dead_band_bypassed;
use super::{LineGeometry, LineId, LinesModel, LinesParams};

/// The valve's relative position along the streamline, `f1`.
pub const F1: f64 = 0.5;
/// The cylinder inlet's relative position, `f_ip`.
pub const F_IP: f64 = 0.7;
/// Piston over pipe area, `A2 / A1`.
pub const AREA_RATIO: f64 = 50.0;
/// Initial relative chamber pressure, `xi_pk` read as `p_c / p_s` (spec 000 3).
pub const XI_PK: f64 = 0.3;
/// The throttle rate of Eq. 26, per unit of relative time.
pub const K_THROTTLE: f64 = 0.14;
/// Inlet loss coefficient `xi_sa` at the chamber ends.
pub const XI_SA: f64 = 0.05;
/// Initial piston position as a fraction of the stroke (clear of the retract stop).
pub const X0_FRACTION: f64 = 0.01;

/// The actuator the streamline becomes.
#[derive(Debug, Clone)]
pub struct Streamline {
    /// The actuator's parameters (lag and dead band bypassed, the streamline's lines).
    pub params: Params,
    /// Its lines.
    pub lines: LinesParams,
    /// Streamline length `L_s`, m.
    pub length_m: f64,
    /// Initial chamber and service-line pressure `p_c`, Pa.
    pub p_c_pa: f64,
    /// Whether the chambers start at `p_c` (the spec's reading of `xi_pk`); otherwise at
    /// their rest pressures under `load_n`.
    pub chambers_at_p_c: bool,
    /// External load, N (positive opposes extension; 0 in the spec's reading).
    pub load_n: f64,
    /// `u_lim` of Eq. 26, m/s.
    pub u_lim_m_s: f64,
    /// Initial piston position, m.
    pub x0_m: f64,
    /// Pipe area `A1`, m^2.
    pub pipe_area_m2: f64,
}

/// The streamline of spec 000 section 3 on the actuator `p` (which must have lines).
pub fn streamline(p: &Params) -> Option<Streamline> {
    let mut q = lag_and_dead_band_bypassed(p);
    let l = q.lines.as_mut()?;
    let length_m = l.head.length_m / (F_IP - F1);
    let pipe_area_m2 = q.area_head_m2 / AREA_RATIO;
    let d = (4.0 * pipe_area_m2 / std::f64::consts::PI).sqrt();
    l.head.diameter_m = d;
    l.supply = Some(LineGeometry {
        length_m: F1 * length_m,
        diameter_m: d,
        wave_speed_m_s: l.head.wave_speed_m_s,
    });
    l.inlet_loss = XI_SA;
    let a = l.head.wave_speed_m_s;
    let lines = l.clone();
    let (ps, pl) = (q.supply_pa, q.return_pa);
    Some(Streamline {
        length_m,
        p_c_pa: pl + XI_PK * (ps - pl),
        chambers_at_p_c: true,
        load_n: 0.0,
        u_lim_m_s: (ps - pl) / (q.density_kg_m3 * a),
        x0_m: X0_FRACTION * q.stroke_m,
        pipe_area_m2,
        lines,
        params: q,
    })
}

/// The streamline with the other reading of `xi_pk` (spec 000 3): a load pressure, the load
/// `xi_pk (Ps - PL) AH` against the extension, the chambers at their rest pressures under it.
pub fn streamline_load_reading(p: &Params) -> Option<Streamline> {
    let mut s = streamline(p)?;
    s.chambers_at_p_c = false;
    s.load_n = XI_PK * (s.params.supply_pa - s.params.return_pa) * s.params.area_head_m2;
    Some(s)
}

/// One sample of a streamline run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamlineSample {
    /// Time since the step, s.
    pub t_s: f64,
    /// Piston position, m.
    pub x_m: f64,
    /// Piston velocity, m/s.
    pub v_m_s: f64,
    /// Relative throttle `xi_r`.
    pub throttle: f64,
    /// Supply-line velocity at the valve, m/s.
    pub u_m_s: f64,
    /// Supply-line pressure at the valve (the valve inlet), Pa.
    pub p_inlet_pa: f64,
}

/// The Eq. 26 controller: throttle rate `k / T_rel` against `u_lim`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrottleControl {
    /// `k / T_rel`, 1/s.
    pub rate_per_s: f64,
    /// `u_lim`, m/s.
    pub u_lim_m_s: f64,
}

impl ThrottleControl {
    /// The throttle after one step of `h_s` at the line velocity `u_m_s` (Eq. 26, kept in
    /// `[0, 1]`).
    pub fn next(&self, throttle: f64, u_m_s: f64, h_s: f64) -> f64 {
        let e = u_m_s - self.u_lim_m_s;
        let sgn = if e > 0.0 {
            1.0
        } else if e < 0.0 {
            -1.0
        } else {
            0.0
        };
        (throttle - self.rate_per_s * h_s * sgn).clamp(0.0, 1.0)
    }
}

/// Runs the streamline from the unit step at t = 0 for `t_end_s` (or until the piston
/// reaches the extend stop), one substep per step, a sample every `every` substeps;
/// with `control` the throttle follows Eq. 26 from 1.
pub fn run_streamline(
    s: &Streamline,
    control: Option<ThrottleControl>,
    t_end_s: f64,
    every: usize,
) -> Option<Vec<StreamlineSample>> {
    let p = &s.params;
    let mut m = LinesModel::new(p, &s.lines);
    let rest = PlantInputs {
        load_n: s.load_n,
        ..PlantInputs::at_rest(p)
    };
    let p0 = s.chambers_at_p_c.then_some(s.p_c_pa);
    let init = InitialState {
        position_m: s.x0_m,
        p_head_pa: p0,
        p_rod_pa: p0,
    };
    m.reset(&init, &rest);
    let h = p.reference_dt_s;
    let steps = (t_end_s / h).round() as usize;
    let mut throttle = 1.0;
    let mut out = Vec::with_capacity(steps / every.max(1) + 1);
    for k in 1..=steps {
        let inputs = PlantInputs {
            current_ma: throttle * p.valve_i_max_ma,
            ..rest
        };
        let o = m.step(&inputs, h);
        let sup = m.line(LineId::Supply)?;
        let n = sup.reaches();
        let u = sup.flows_m3_s()[n] / sup.area_m2();
        let sample = StreamlineSample {
            t_s: k as f64 * h,
            x_m: o.position_m,
            v_m_s: o.velocity_m_s,
            throttle,
            u_m_s: u,
            p_inlet_pa: sup.pressures_pa()[n],
        };
        if let Some(c) = control {
            throttle = c.next(throttle, u, h);
        }
        if k.is_multiple_of(every.max(1)) || o.at_extend_stop {
            out.push(sample);
        }
        if o.at_extend_stop {
            break;
        }
    }
    Some(out)
}

/// M8 figures of the unit step: steady velocity, stroke time and the relative time delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitStepDelay {
    /// Steady piston velocity `v_ss` (mean over 0.4 .. 0.6 of the stroke), m/s.
    pub v_ss_m_s: f64,
    /// Largest velocity deviation from `v_ss` over that window over `v_ss`.
    pub v_spread: f64,
    /// Full-stroke time `T_s = H / v_ss`, s.
    pub stroke_time_s: f64,
    /// The piston's lag behind the ideal ramp, `t_d = t - x / v_ss`, read at 0.6 stroke, s.
    pub delay_s: f64,
    /// `t_d / T_s`.
    pub relative_delay: f64,
    /// Largest supply-line velocity over `u_lim`.
    pub peak_relative_velocity: f64,
    /// Lowest valve-inlet pressure over the run, Pa.
    pub inlet_min_pa: f64,
}

/// The delay figures of a unit-step run `tr` of `s`.
pub fn unit_step_delay(s: &Streamline, tr: &[StreamlineSample]) -> Option<UnitStepDelay> {
    let hx = s.params.stroke_m;
    let ia = tr.iter().position(|o| o.x_m >= 0.4 * hx)?;
    let ib = tr.iter().position(|o| o.x_m >= 0.6 * hx)?;
    let (a, b) = (tr[ia], tr[ib]);
    let v = (b.x_m - a.x_m) / (b.t_s - a.t_s);
    let spread = tr[ia..=ib]
        .iter()
        .map(|o| (o.v_m_s - v).abs())
        .fold(0.0, f64::max)
        / v;
    let t_s = hx / v;
    let delay = b.t_s - (b.x_m - s.x0_m) / v;
    let peak_u = tr.iter().map(|o| o.u_m_s).fold(f64::MIN, f64::max);
    let inlet_min = tr.iter().map(|o| o.p_inlet_pa).fold(f64::MAX, f64::min);
    Some(UnitStepDelay {
        v_ss_m_s: v,
        v_spread: spread,
        stroke_time_s: t_s,
        delay_s: delay,
        relative_delay: delay / t_s,
        peak_relative_velocity: peak_u / s.u_lim_m_s,
        inlet_min_pa: inlet_min,
    })
}

/// M8 figures with the Eq. 26 controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlledStroke {
    /// The relative time unit `T_rel` of `k`, s.
    pub time_unit_s: f64,
    /// Lowest and highest throttle over the run.
    pub throttle_band: (f64, f64),
    /// Lowest and highest throttle over the second half of the run.
    pub settled_band: (f64, f64),
    /// Throttle at the end.
    pub throttle_end: f64,
    /// Times the sign of `u - u_lim` changed.
    pub switches: usize,
    /// Lowest piston velocity (negative: a reversal), m/s.
    pub v_min_m_s: f64,
    /// Largest backward travel from the start (0: none), m.
    pub reversal_m: f64,
    /// Lowest supply-line velocity at the valve over the run, m/s.
    pub u_min_m_s: f64,
    /// The same over the second half of the run, m/s.
    pub u_min_settled_m_s: f64,
    /// Largest supply-line velocity over `u_lim`.
    pub peak_relative_velocity: f64,
    /// Stroke covered by the end, as a fraction of the stroke.
    pub travel: f64,
    /// Duration of the run, s.
    pub t_end_s: f64,
}

fn band(tr: &[StreamlineSample]) -> (f64, f64) {
    tr.iter().fold((f64::MAX, f64::MIN), |(lo, hi), o| {
        (lo.min(o.throttle), hi.max(o.throttle))
    })
}

/// The figures of a controlled run `tr` of `s` with the time unit `time_unit_s`.
pub fn controlled_figures(
    s: &Streamline,
    tr: &[StreamlineSample],
    time_unit_s: f64,
) -> Option<ControlledStroke> {
    let last = tr.last()?;
    let half = &tr[tr.len() / 2..];
    let fmin = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::MAX, f64::min);
    let sign = |o: &StreamlineSample| o.u_m_s > s.u_lim_m_s;
    let switches = tr.windows(2).filter(|w| sign(&w[0]) != sign(&w[1])).count();
    let x_min = fmin(&mut tr.iter().map(|o| o.x_m));
    Some(ControlledStroke {
        time_unit_s,
        throttle_band: band(tr),
        settled_band: band(half),
        throttle_end: last.throttle,
        switches,
        v_min_m_s: fmin(&mut tr.iter().map(|o| o.v_m_s)),
        reversal_m: (s.x0_m - x_min).max(0.0),
        u_min_m_s: fmin(&mut tr.iter().map(|o| o.u_m_s)),
        u_min_settled_m_s: fmin(&mut half.iter().map(|o| o.u_m_s)),
        peak_relative_velocity: tr.iter().map(|o| o.u_m_s).fold(f64::MIN, f64::max) / s.u_lim_m_s,
        travel: (last.x_m - s.x0_m) / s.params.stroke_m,
        t_end_s: last.t_s,
    })
}

/// All of M8: the unit step's delay and the controlled stroke for both readings of the
/// relative time (`T_s` first, then the wave time `L_s / a`), each run for one `T_s`.
#[derive(Debug, Clone)]
pub struct M8 {
    /// The streamline.
    pub streamline: Streamline,
    /// The unit step.
    pub unit_step: UnitStepDelay,
    /// Controlled, `k` per `T_s`.
    pub per_stroke_time: ControlledStroke,
    /// Controlled, `k` per `L_s / a`.
    pub per_wave_time: ControlledStroke,
    /// The traces (every `every` substeps): unit step, per `T_s`, per wave time.
    pub traces: [Vec<StreamlineSample>; 3],
}

/// Runs M8 on `p` (with lines), a sample every `every` substeps.
pub fn m8(p: &Params, every: usize) -> Option<M8> {
    m8_on(streamline(p)?, every)
}

/// Runs M8 on the streamline `s`, a sample every `every` substeps.
pub fn m8_on(s: Streamline, every: usize) -> Option<M8> {
    let step = run_streamline(&s, None, 2.0, every)?;
    let d = unit_step_delay(&s, &step)?;
    let t_s = d.stroke_time_s;
    let wave = s.length_m / s.lines.head.wave_speed_m_s;
    let ctl = |unit: f64| ThrottleControl {
        rate_per_s: K_THROTTLE / unit,
        u_lim_m_s: s.u_lim_m_s,
    };
    let a = run_streamline(&s, Some(ctl(t_s)), t_s, every)?;
    let b = run_streamline(&s, Some(ctl(wave)), t_s, every)?;
    Some(M8 {
        unit_step: d,
        per_stroke_time: controlled_figures(&s, &a, t_s)?,
        per_wave_time: controlled_figures(&s, &b, wave)?,
        streamline: s,
        traces: [step, a, b],
    })
}
