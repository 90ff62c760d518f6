//! The scenarios of spec 000 section 5 as plain functions returning their figures: the
//! analytic checks of the grid (M1, M2), the effects on the actuator (M3-M7) and the
//! convergence of the lines to the lumped reference as they get shorter. The validation
//! suite `moc` ([`crate::suite`]) judges and plots them; `tests/moc_lines.rs` runs them too.
//!
//! Offline code: it allocates freely (traces), unlike the models it drives.

use super::super::{
    InitialState, Params, Plant, PlantInputs, PlantOutputs, ReferenceModel, SimplifiedModel,
};
use super::grid::{plan_grid, EndState, Line, LineSpec, ReachFriction};
use super::{boundary, lumped_reference_params, LineGeometry, LineId, LinesModel, LinesParams};

/// The valve lag bypassed (critically damped at 1e8 rad/s: the lagged current equals the
/// command after one substep), the dead band kept (spec M6).
pub fn lag_bypassed(p: &Params) -> Params {
    let mut q = p.clone();
    q.valve_wn_rad_s = 1e8;
    q.valve_zeta = 1.0;
    q
}

/// [`lag_bypassed`] and no dead band: `Fn = fn_per_ma * I`, stepped (spec M2).
pub fn lag_and_dead_band_bypassed(p: &Params) -> Params {
    let mut q = lag_bypassed(p);
    q.valve_deadband_ma = 0.0;
    q
}

/// The lines of `p` (panics never: `None` for a set without lines).
fn lines_of(p: &Params) -> Option<&LinesParams> {
    p.lines.as_ref()
}

/// M1 figures: instantaneous closure of a 1.0 m, 8 mm line fed by a reservoir.
#[derive(Debug, Clone, PartialEq)]
pub struct Joukowsky {
    /// Steady velocity before the closure, m/s.
    pub u0_m_s: f64,
    /// Surge above the reservoir pressure at the valve, Pa.
    pub surge_pa: f64,
    /// Depression below it, Pa (positive).
    pub depression_pa: f64,
    /// `rho a' u0` on the grid's wave speed, Pa.
    pub joukowsky_pa: f64,
    /// Period of the square wave at the valve, s.
    pub period_s: f64,
    /// Largest deviation from the ideal square wave, Pa.
    pub max_error_pa: f64,
    /// Steps from the closure's first step at the valve until the wave reaches the
    /// reservoir (the first change of the flow at node 0).
    pub arrival_steps: usize,
    /// Reaches of the grid.
    pub reaches: usize,
}

/// M1: reservoir at `p0_pa` - 1.0 m, 8 mm line - valve closing at t = 0 from `u0_m_s`
/// (rho 800 kg/m^3, K 1 GPa, 10 us, friction off).
pub fn m1_joukowsky(u0_m_s: f64, p0_pa: f64) -> Joukowsky {
    let h = 1e-5;
    let rho = 800.0;
    let a = (1e9_f64 / rho).sqrt();
    let (n, a2) = plan_grid(1.0, a, h);
    let spec = LineSpec {
        reaches: n,
        length_m: 1.0,
        diameter_m: 8e-3,
        density_kg_m3: rho,
        friction: ReachFriction::NONE,
        p_vap_pa: 0.0,
    };
    let mut l = Line::new(&spec, h, p0_pa);
    let q0 = u0_m_s * l.area_m2();
    l.fill(p0_pa, q0);
    let jk = rho * a2 * u0_m_s;
    let steps = 8 * n;
    let (mut surge, mut dep, mut err) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut rises = Vec::new();
    let mut prev = p0_pa;
    let mut arrival = 0;
    for k in 1..=steps {
        l.step_interior(h);
        let cm = l.c_minus_at_start();
        l.set_start(EndState::flowing(p0_pa, (p0_pa - cm.c_pa) / cm.b_pa_s_m3));
        let cp = l.c_plus_at_end();
        let end = boundary::end_with_outflow(cp, 0.0, l.cavity_at_end_m3(), 0.0, h);
        l.set_end(end);
        l.commit();
        let pv = l.pressures_pa()[n];
        surge = surge.max(pv - p0_pa);
        dep = dep.max(p0_pa - pv);
        if pv > p0_pa + 0.5 * jk && prev <= p0_pa + 0.5 * jk {
            rises.push(k);
        }
        if arrival == 0 && (l.flows_m3_s()[0] - q0).abs() > 1e-3 * q0.abs() {
            arrival = k - 1;
        }
        let phase = ((k - 1) / (2 * n)) % 2;
        let ideal = if phase == 0 { p0_pa + jk } else { p0_pa - jk };
        err = err.max((pv - ideal).abs());
        prev = pv;
    }
    let period_s = match rises.as_slice() {
        [a, b, ..] => (b - a) as f64 * h,
        _ => f64::NAN,
    };
    Joukowsky {
        u0_m_s,
        surge_pa: surge,
        depression_pa: dep,
        joukowsky_pa: jk,
        period_s,
        max_error_pa: err,
        arrival_steps: arrival,
        reaches: n,
    }
}

/// M2 figures: the first engage wave.
#[derive(Debug, Clone, PartialEq)]
pub struct EngageWave {
    /// Initial chamber and line pressure, Pa.
    pub p_c_pa: f64,
    /// Valve-end pressure after the jump, Pa.
    pub jump_pa: f64,
    /// Valve flow into the head line, m^3/s.
    pub q_m3_s: f64,
    /// Valve-end pressure just before the reflection returns (`2N - 1` substeps), Pa.
    pub held_pa: f64,
    /// Substeps from the valve-end jump until the chamber-end node moves.
    pub arrival_steps: usize,
    /// Reaches of the head line.
    pub reaches: usize,
    /// Substep, s.
    pub h_s: f64,
}

/// M2: `p` with its supply line off, the lag bypassed, the head chamber and line at rest at
/// `p_c_pa` (`None`: the default initial pressure), current stepped to `current_ma`; the head
/// line's diameter `diameter_m` (`None`: as configured).
pub fn m2_engage(
    p: &Params,
    current_ma: f64,
    p_c_pa: Option<f64>,
    diameter_m: Option<f64>,
) -> Option<EngageWave> {
    let mut q = lag_and_dead_band_bypassed(p);
    let lines = q.lines.as_mut()?;
    lines.supply = None;
    if let Some(d) = diameter_m {
        lines.head.diameter_m = d;
    }
    let l = lines.clone();
    let mut m = LinesModel::new(&q, &l);
    let h = q.reference_dt_s;
    let inputs = PlantInputs {
        current_ma,
        ..PlantInputs::at_rest(&q)
    };
    let init = InitialState {
        position_m: 0.5 * q.stroke_m,
        p_head_pa: p_c_pa,
        p_rod_pa: None,
    };
    m.reset(&init, &PlantInputs::at_rest(&q));
    let p_c = m.outputs().p_head_pa;
    let n = m.line(LineId::Head)?.reaches();
    let o = m.step(&inputs, h);
    let head = m.line(LineId::Head)?;
    let (jump_pa, q_m3_s) = (head.pressures_pa()[0], o.q_head_m3_s);
    let mut arrival = 0;
    let mut held = jump_pa;
    for k in 2..2 * n {
        m.step(&inputs, h);
        let head = m.line(LineId::Head)?;
        if arrival == 0 && (head.pressures_pa()[n] - p_c).abs() > 1e-3 * (jump_pa - p_c).abs() {
            arrival = k - 1;
        }
        held = head.pressures_pa()[0];
    }
    Some(EngageWave {
        p_c_pa: p_c,
        jump_pa,
        q_m3_s,
        held_pa: held,
        arrival_steps: arrival,
        reaches: n,
        h_s: h,
    })
}

/// A time series of one run: the outputs at every tick.
pub type Trace = Vec<PlantOutputs>;

/// Runs `m` from `init` for `ticks` of `dt_s` with the current of `current(t)` at each tick's
/// start.
pub fn run(
    m: &mut dyn Plant,
    p: &Params,
    init: &InitialState,
    dt_s: f64,
    ticks: usize,
    current: &dyn Fn(f64) -> f64,
) -> Trace {
    let rest = PlantInputs::at_rest(p);
    m.reset(init, &rest);
    (0..ticks)
        .map(|k| {
            let inputs = PlantInputs {
                current_ma: current(k as f64 * dt_s),
                ..rest
            };
            m.step(&inputs, dt_s)
        })
        .collect()
}

/// The open-step current: 0 then +5 mA from 10 ms (hil-config/scenarios/open-step.toml).
pub fn open_step(t_s: f64) -> f64 {
    if t_s >= 0.01 - 1e-12 {
        5.0
    } else {
        0.0
    }
}

/// M3 figures: the steady state of the open step with lossless lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    /// Velocity, m/s.
    pub velocity_m_s: f64,
    /// Head pressure, Pa.
    pub p_head_pa: f64,
    /// Rod pressure, Pa.
    pub p_rod_pa: f64,
}

impl SteadyState {
    fn of(o: &PlantOutputs) -> Self {
        SteadyState {
            velocity_m_s: o.velocity_m_s,
            p_head_pa: o.p_head_pa,
            p_rod_pa: o.p_rod_pa,
        }
    }
}

/// M3: the open step on `p` (with lines), 0.2 s; the state at 0.2 s.
pub fn m3_steady(p: &Params) -> Option<SteadyState> {
    let l = lines_of(p)?;
    let mut m = LinesModel::new(p, l);
    let tr = run(
        &mut m,
        p,
        &InitialState::at(0.025),
        p.tick_s,
        200,
        &open_step,
    );
    tr.last().map(SteadyState::of)
}

/// M4/M5 figures: an engage from chamber pressures other than the equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct EngageOffset {
    /// Initial chamber pressure (both), Pa.
    pub p_init_pa: f64,
    /// Motion before the current step, m.
    pub pre_step_motion_m: f64,
    /// Head and rod pressure at the current step, Pa.
    pub pressures_at_step_pa: (f64, f64),
    /// Position offset from the default-initial run at 0.2 s, m.
    pub offset_m: f64,
    /// Largest head-chamber pressure after the step above its steady value, Pa.
    pub head_surge_pa: f64,
    /// Lowest valve-inlet pressure (the supply line's valve end; the supply without one), Pa.
    pub inlet_min_pa: f64,
    /// Steady velocity at 0.2 s, m/s.
    pub velocity_m_s: f64,
}

fn engage_run(m: &mut dyn Plant, p: &Params, p_init: Option<f64>) -> Trace {
    let init = InitialState {
        position_m: 0.025,
        p_head_pa: p_init,
        p_rod_pa: p_init,
    };
    run(m, p, &init, p.tick_s, 200, &open_step)
}

fn offset_figures(p_init: f64, tr: &Trace, base: &Trace, inlet_min_pa: f64) -> EngageOffset {
    let at_step = &tr[9];
    let steady = tr[199].p_head_pa;
    let surge = tr[10..]
        .iter()
        .map(|o| o.p_head_pa)
        .fold(f64::MIN, f64::max)
        - steady;
    EngageOffset {
        p_init_pa: p_init,
        pre_step_motion_m: at_step.position_m - 0.025,
        pressures_at_step_pa: (at_step.p_head_pa, at_step.p_rod_pa),
        offset_m: tr[199].position_m - base[199].position_m,
        head_surge_pa: surge,
        inlet_min_pa,
        velocity_m_s: tr[199].velocity_m_s,
    }
}

/// M4: the reference model on `p` (gt-fuel, no lines), the open step from both chambers at
/// `p_init_pa`, against the default initial pressures.
pub fn m4_reference_offset(p: &Params, p_init_pa: f64) -> EngageOffset {
    let mut m = ReferenceModel::new(p);
    let base = engage_run(&mut m, p, None);
    let tr = engage_run(&mut m, p, Some(p_init_pa));
    offset_figures(p_init_pa, &tr, &base, p.supply_pa)
}

/// M5: M4 with the lines of `p` (gt-fuel-lines, lag on); the valve inlet's lowest pressure
/// over the run, sampled every substep.
pub fn m5_lines_offset(p: &Params, p_init_pa: f64) -> Option<EngageOffset> {
    let l = lines_of(p)?;
    let mut m = LinesModel::new(p, l);
    let base = engage_run(&mut m, p, None);
    let init = InitialState {
        position_m: 0.025,
        p_head_pa: Some(p_init_pa),
        p_rod_pa: Some(p_init_pa),
    };
    let rest = PlantInputs::at_rest(p);
    m.reset(&init, &rest);
    let h = p.reference_dt_s;
    let per_tick = (p.tick_s / h).round() as usize;
    let mut tr = Vec::with_capacity(200);
    let mut inlet_min = f64::MAX;
    for k in 0..200 {
        let inputs = PlantInputs {
            current_ma: open_step(k as f64 * p.tick_s),
            ..rest
        };
        let mut o = m.outputs();
        for _ in 0..per_tick {
            o = m.step(&inputs, h);
            let inlet = m
                .line(LineId::Supply)
                .map_or(p.supply_pa, |s| s.pressures_pa()[s.reaches()]);
            inlet_min = inlet_min.min(inlet);
        }
        tr.push(o);
    }
    Some(offset_figures(p_init_pa, &tr, &base, inlet_min))
}

/// M6 figures: the valve closed from steady extension.
#[derive(Debug, Clone, PartialEq)]
pub struct Closure {
    /// Head-line velocity before the closure, m/s.
    pub head_line_velocity_m_s: f64,
    /// Piston velocity before it, m/s.
    pub piston_velocity_m_s: f64,
    /// Head pressure before it, Pa.
    pub p_head_pa: f64,
    /// `rho a' u` of the head line, Pa.
    pub head_expansion_pa: f64,
    /// Relative velocity `rho a u / (Ps - PL)` on the physical wave speed.
    pub relative_velocity: f64,
    /// Rod-line valve-end pressure jump at the closure, Pa.
    pub rod_surge_pa: f64,
    /// `B_rod Q_rod` before the closure, Pa.
    pub rod_surge_expected_pa: f64,
    /// Lowest head-line valve-end pressure after it, Pa.
    pub head_valve_min_pa: f64,
    /// A vapour cavity opened in the head line.
    pub cavitated: bool,
    /// Largest head-chamber pressure after the closure (collapse surges), Pa.
    pub head_peak_pa: f64,
}

/// M6: `p` with lines (lag bypassed), +5 mA from rest for 0.1 s, then 0 mA; 20 ms after.
pub fn m6_closure(p: &Params) -> Option<Closure> {
    let q = lag_bypassed(p);
    let l = lines_of(&q)?.clone();
    let mut m = LinesModel::new(&q, &l);
    let rest = PlantInputs::at_rest(&q);
    m.reset(&InitialState::at(0.025), &rest);
    let on = PlantInputs {
        current_ma: 5.0,
        ..rest
    };
    let mut o = m.outputs();
    for _ in 0..100 {
        o = m.step(&on, q.tick_s);
    }
    let head = m.line(LineId::Head)?;
    let a_line = head.area_m2();
    let q_head = head.flows_m3_s()[0];
    let u = q_head / a_line;
    let rho = q.density_kg_m3;
    let h = q.reference_dt_s;
    let rod = m.line(LineId::Rod)?;
    let (pr0, q_rod, b_rod) = (
        rod.pressures_pa()[0],
        rod.flows_m3_s()[0],
        rod.impedance_pa_s_m3(),
    );
    let b_head = head.impedance_pa_s_m3();
    let mut rod_surge = 0.0;
    let (mut pmin, mut peak, mut cav) = (f64::MAX, f64::MIN, false);
    for k in 0..2000 {
        let o2 = m.step(&rest, h);
        let head = m.line(LineId::Head)?;
        pmin = pmin.min(head.pressures_pa()[0]);
        cav |= head.has_cavity();
        peak = peak.max(o2.p_head_pa);
        if k == 0 {
            rod_surge = m.line(LineId::Rod)?.pressures_pa()[0] - pr0;
        }
    }
    let a_phys = l.head.wave_speed_m_s;
    Some(Closure {
        head_line_velocity_m_s: u,
        piston_velocity_m_s: o.velocity_m_s,
        p_head_pa: o.p_head_pa,
        head_expansion_pa: b_head * q_head,
        relative_velocity: rho * a_phys * u / (q.supply_pa - q.return_pa),
        rod_surge_pa: rod_surge,
        rod_surge_expected_pa: -b_rod * q_rod,
        head_valve_min_pa: pmin,
        cavitated: cav,
        head_peak_pa: peak,
    })
}

/// M7 figures: the steady states either side of a reversal +5 mA -> -5 mA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reversal {
    /// Extending.
    pub extend: SteadyState,
    /// Retracting.
    pub retract: SteadyState,
}

/// M7: +5 mA for 0.1 s from mid-stroke, then -5 mA for 0.1 s, on the model `m` of `p`.
pub fn m7_reversal(m: &mut dyn Plant, p: &Params) -> Reversal {
    let tr = run(m, p, &InitialState::at(0.025), p.tick_s, 200, &|t| {
        if t < 0.1 - 1e-12 {
            5.0
        } else {
            -5.0
        }
    });
    Reversal {
        extend: SteadyState::of(&tr[99]),
        retract: SteadyState::of(&tr[199]),
    }
}

/// M7 on the simplified model of `p`.
pub fn m7_simplified(p: &Params) -> Reversal {
    m7_reversal(&mut SimplifiedModel::new(p), p)
}

/// `p` without friction (viscous, Coulomb, breakaway).
pub fn frictionless(p: &Params) -> Params {
    let mut q = p.clone();
    q.viscous_n_s_per_m = 0.0;
    q.coulomb_n = 0.0;
    q.static_n = 0.0;
    q
}

/// `p` with the rod annulus as large as the head (`AR = AH`).
pub fn symmetric(p: &Params) -> Params {
    let mut q = p.clone();
    q.area_rod_m2 = q.area_head_m2;
    q
}

/// One row of the convergence table: lines of `length_m` against the lumped reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceRow {
    /// Service-line length, m (the supply line twice that).
    pub length_m: f64,
    /// Reaches of the service line.
    pub reaches: usize,
    /// Substep, s.
    pub h_s: f64,
    /// Largest position difference over the run, m.
    pub max_position_diff_m: f64,
    /// Largest head-pressure difference after the step, Pa.
    pub max_p_head_diff_pa: f64,
}

/// The open step (0.1 s) with every line scaled to `length_m` (the supply line twice that)
/// and gridded with `reaches` reaches on the head line, against the lumped reference of the
/// same actuator (dead volume port plus head line).
pub fn convergence_row(p: &Params, length_m: f64, reaches: usize) -> Option<ConvergenceRow> {
    let mut q = p.clone();
    let l = q.lines.as_mut()?;
    let a = l.head.wave_speed_m_s;
    let h = length_m / (a * reaches as f64);
    let set = |g: &mut LineGeometry, len: f64| g.length_m = len;
    set(&mut l.head, length_m);
    set(&mut l.rod, length_m);
    if let Some(s) = l.supply.as_mut() {
        set(s, 2.0 * length_m);
    }
    l.lumped_volume_m3 = q.pipe_volume_m3 + l.head.area_m2() * length_m;
    // the substep must divide the tick
    let n = (q.tick_s / h).ceil();
    q.reference_dt_s = q.tick_s / n;
    let lines = q.lines.clone()?;
    let mut moc = LinesModel::new(&q, &lines);
    let lumped = lumped_reference_params(&q);
    let mut reference = ReferenceModel::new(&lumped);
    let init = InitialState::at(0.025);
    let a_tr = run(&mut moc, &q, &init, q.tick_s, 100, &open_step);
    let b_tr = run(&mut reference, &lumped, &init, q.tick_s, 100, &open_step);
    let mut dx = 0.0_f64;
    let mut dp = 0.0_f64;
    for (k, (x, y)) in a_tr.iter().zip(&b_tr).enumerate() {
        dx = dx.max((x.position_m - y.position_m).abs());
        if k >= 10 {
            dp = dp.max((x.p_head_pa - y.p_head_pa).abs());
        }
    }
    Some(ConvergenceRow {
        length_m,
        reaches: moc.line(LineId::Head)?.reaches(),
        h_s: q.reference_dt_s,
        max_position_diff_m: dx,
        max_p_head_diff_pa: dp,
    })
}

/// The head line's pressure along the line over time: `frames` samples every `every` substeps
/// of the engage of M5 from both chambers at `p_init_pa`, current stepped at t = 0.
pub fn head_line_waterfall(
    p: &Params,
    p_init_pa: f64,
    frames: usize,
    every: usize,
) -> Option<Vec<Vec<f64>>> {
    let l = lines_of(p)?;
    let mut m = LinesModel::new(p, l);
    let init = InitialState {
        position_m: 0.025,
        p_head_pa: Some(p_init_pa),
        p_rod_pa: Some(p_init_pa),
    };
    let rest = PlantInputs::at_rest(p);
    m.reset(&init, &rest);
    let on = PlantInputs {
        current_ma: 5.0,
        ..rest
    };
    let h = p.reference_dt_s;
    let mut out = Vec::with_capacity(frames);
    for _ in 0..frames {
        out.push(m.line(LineId::Head)?.pressures_pa().to_vec());
        for _ in 0..every {
            m.step(&on, h);
        }
    }
    Some(out)
}
