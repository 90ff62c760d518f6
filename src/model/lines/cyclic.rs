//! Cyclic operation of a line actuator (issue 12): the same cycle several times in a row,
//! engage and extend, close, engage and retract, close, so that the pressure recovery between
//! cycles and the decay of the waves across cycles show.
//!
//! Every phase change is a step of the current with the valve lag bypassed (a digitally
//! stepped valve, as in M6), so each closure is instantaneous and the first pressure step at
//! a line's valve end is the Joukowsky value `B |Q|` of the flow it stopped (spec 000 2.3:
//! `p_0 = C_M + B Q` before, `C_M` after). Figures are per cycle; the model is sampled at
//! every substep.
//!
//! Offline code: it allocates freely (traces).

use super::super::{InitialState, Params, Plant, PlantInputs};
use super::grid::Line;
use super::scenarios::lag_bypassed;
use super::{LineId, LinesModel};

/// The cycle: durations of its four phases and the current of the two moving ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleSpec {
    /// Current while moving, mA (+ extends, then - retracts).
    pub current_ma: f64,
    /// Extending, s.
    pub extend_s: f64,
    /// Closed after extending, s.
    pub closed_after_extend_s: f64,
    /// Retracting, s.
    pub retract_s: f64,
    /// Closed after retracting, s.
    pub closed_after_retract_s: f64,
    /// Cycles in a row.
    pub cycles: usize,
    /// Band around the supply pressure that counts as recovered, fraction of `Ps`.
    pub recovery_band: f64,
}

impl CycleSpec {
    /// The default cycle on gt-fuel-lines: +-5 mA, 100 ms extending, 137.6 ms retracting
    /// (the same travel at the steady 0.09880 and 0.07181 m/s of spec 000 M7), 40 ms closed
    /// after each; recovered within 2 % of `Ps`.
    pub fn default_for_gt_fuel(cycles: usize) -> Self {
        CycleSpec {
            current_ma: 5.0,
            extend_s: 0.1,
            closed_after_extend_s: 0.04,
            retract_s: 0.1376,
            closed_after_retract_s: 0.04,
            cycles,
            recovery_band: 0.02,
        }
    }

    /// Duration of one cycle, s.
    pub fn period_s(&self) -> f64 {
        self.extend_s + self.closed_after_extend_s + self.retract_s + self.closed_after_retract_s
    }

    fn phases(&self) -> [(f64, f64); 4] {
        [
            (self.current_ma, self.extend_s),
            (0.0, self.closed_after_extend_s),
            (-self.current_ma, self.retract_s),
            (0.0, self.closed_after_retract_s),
        ]
    }
}

/// A closure's Joukowsky figures on one line end: the first step against `B |Q|`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClosureJump {
    /// Pressure step at the line's valve end over the first substep, Pa.
    pub jump_pa: f64,
    /// `B |Q|` of the flow before the closure, Pa.
    pub joukowsky_pa: f64,
    /// Largest pressure at that end during the closed phase, Pa.
    pub peak_pa: f64,
}

/// The figures of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleFigures {
    /// Highest head-line valve-end pressure while extending (the engage surge), Pa.
    pub engage_peak_pa: f64,
    /// Lowest valve-inlet pressure while extending (the expansion into the supply line), Pa.
    pub engage_inlet_min_pa: f64,
    /// Time from the engage until the valve inlet stays within the band of `Ps`, s
    /// (`NaN`: not within the phase).
    pub engage_recovery_s: f64,
    /// Velocity at the end of the extension, m/s.
    pub extend_velocity_m_s: f64,
    /// Velocity at the end of the retraction, m/s.
    pub retract_velocity_m_s: f64,
    /// Closure after extending: the rod line (it drained to the return).
    pub closure_rod: ClosureJump,
    /// Closure after extending: the supply line's valve end (it fed the head line).
    pub closure_supply_ext: ClosureJump,
    /// Closure after retracting: the head line (it drained to the return).
    pub closure_head: ClosureJump,
    /// Closure after retracting: the supply line's valve end (it fed the rod line).
    pub closure_supply_ret: ClosureJump,
    /// Time from the engage of the retraction until the valve inlet stays within the band, s
    /// (`NaN`: not within the phase).
    pub retract_recovery_s: f64,
    /// Largest deviation of the valve inlet from `Ps` over the first period `4 N_s` substeps
    /// of the supply line after the closure that ends the extension, Pa.
    pub closed_ring_first_pa: f64,
    /// The same over the last period of that closed phase, Pa (lossless and closed at the
    /// valve, the supply line keeps its ring: equal to the first).
    pub closed_ring_last_pa: f64,
    /// Largest deviation of the valve inlet from `Ps` over the last 5 ms before the next
    /// engage (the waves left over from this cycle), Pa.
    pub residual_inlet_pa: f64,
    /// Position at the end of the cycle, m.
    pub end_position_m: f64,
}

/// One sample of a cyclic run (every `every` substeps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CyclicSample {
    /// Time, s.
    pub t_s: f64,
    /// Position, m.
    pub x_m: f64,
    /// Head and rod chamber pressure, Pa.
    pub p_chambers_pa: (f64, f64),
    /// Valve-inlet pressure (the supply line's valve end), Pa.
    pub p_inlet_pa: f64,
}

/// A cyclic run: the figures of every cycle and the samples.
#[derive(Debug, Clone)]
pub struct CyclicRun {
    /// The cycle.
    pub spec: CycleSpec,
    /// Per cycle.
    pub cycles: Vec<CycleFigures>,
    /// Samples.
    pub samples: Vec<CyclicSample>,
}

/// The valve end of a line: (pressure, flow towards the chamber, impedance) at node 0
/// (service lines) or at node `N` (the supply line).
fn valve_end(l: &Line, at_end: bool) -> (f64, f64, f64) {
    let i = if at_end { l.reaches() } else { 0 };
    (
        l.pressures_pa()[i],
        l.flows_m3_s()[i],
        l.impedance_pa_s_m3(),
    )
}

fn ends(m: &LinesModel) -> Option<[(f64, f64, f64); 3]> {
    Some([
        valve_end(m.line(LineId::Supply)?, true),
        valve_end(m.line(LineId::Head)?, false),
        valve_end(m.line(LineId::Rod)?, false),
    ])
}

/// Time after a phase start until `dev` (per substep) stays within `band`; `NaN` if the last
/// sample is outside.
fn recovery(dev: &[f64], band: f64, h_s: f64) -> f64 {
    match dev.iter().rposition(|&d| d > band) {
        None => 0.0,
        Some(i) if i + 1 == dev.len() => f64::NAN,
        Some(i) => (i + 1) as f64 * h_s,
    }
}

/// The largest deviation in `dev`, Pa.
fn ring(dev: &[f64]) -> f64 {
    dev.iter().fold(0.0, |a: f64, &b| a.max(b))
}

/// What one phase of one cycle recorded, per substep.
struct PhaseRecord {
    before: [(f64, f64, f64); 3],
    first: [(f64, f64, f64); 3],
    peak: [f64; 3],
    inlet_dev: Vec<f64>,
    head_valve_max: f64,
    inlet_min: f64,
    velocity_end: f64,
}

/// Runs one phase of `steps` substeps at `current_ma`.
fn run_phase(
    m: &mut LinesModel,
    inputs: &PlantInputs,
    steps: usize,
    h: f64,
    samples: &mut Vec<CyclicSample>,
    clock: &mut (usize, usize),
) -> Option<PhaseRecord> {
    let before = ends(m)?;
    let mut r = PhaseRecord {
        before,
        first: before,
        peak: [f64::MIN; 3],
        inlet_dev: Vec::with_capacity(steps),
        head_valve_max: f64::MIN,
        inlet_min: f64::MAX,
        velocity_end: 0.0,
    };
    for k in 0..steps {
        let o = m.step(inputs, h);
        let e = ends(m)?;
        if k == 0 {
            r.first = e;
        }
        for (pk, x) in r.peak.iter_mut().zip(&e) {
            *pk = pk.max(x.0);
        }
        r.inlet_dev.push((e[0].0 - inputs.supply_pa).abs());
        r.head_valve_max = r.head_valve_max.max(e[1].0);
        r.inlet_min = r.inlet_min.min(e[0].0);
        r.velocity_end = o.velocity_m_s;
        clock.0 += 1;
        if clock.0.is_multiple_of(clock.1) {
            samples.push(CyclicSample {
                t_s: clock.0 as f64 * h,
                x_m: o.position_m,
                p_chambers_pa: (o.p_head_pa, o.p_rod_pa),
                p_inlet_pa: e[0].0,
            });
        }
    }
    Some(r)
}

fn jump(r: &PhaseRecord, i: usize) -> ClosureJump {
    let (p0, q0, b) = r.before[i];
    ClosureJump {
        jump_pa: r.first[i].0 - p0,
        joukowsky_pa: b * q0.abs(),
        peak_pa: r.peak[i],
    }
}

/// Runs `spec` on `p` (with lines and a supply line) from rest at mid-stroke, a sample every
/// `every` substeps.
pub fn cyclic(p: &Params, spec: &CycleSpec, every: usize) -> Option<CyclicRun> {
    let q = lag_bypassed(p);
    let mut m = LinesModel::new(&q, q.lines.as_ref()?);
    let period = 4 * m.line(LineId::Supply)?.reaches();
    let rest = PlantInputs::at_rest(&q);
    m.reset(&InitialState::at(0.5 * q.stroke_m), &rest);
    let h = q.reference_dt_s;
    let band = spec.recovery_band * q.supply_pa;
    let mut samples = Vec::new();
    let mut clock = (0, every.max(1));
    let mut cycles = Vec::with_capacity(spec.cycles);
    for _ in 0..spec.cycles {
        let mut rec = Vec::with_capacity(4);
        for (i_ma, dur) in spec.phases() {
            let inputs = PlantInputs {
                current_ma: i_ma,
                ..rest
            };
            let steps = (dur / h).round() as usize;
            rec.push(run_phase(
                &mut m,
                &inputs,
                steps,
                h,
                &mut samples,
                &mut clock,
            )?);
        }
        let tail = (0.005 / h).round() as usize;
        let last = &rec[3].inlet_dev;
        cycles.push(CycleFigures {
            engage_peak_pa: rec[0].head_valve_max,
            engage_inlet_min_pa: rec[0].inlet_min,
            engage_recovery_s: recovery(&rec[0].inlet_dev, band, h),
            extend_velocity_m_s: rec[0].velocity_end,
            retract_velocity_m_s: rec[2].velocity_end,
            closure_rod: jump(&rec[1], 2),
            closure_supply_ext: jump(&rec[1], 0),
            closure_head: jump(&rec[3], 1),
            closure_supply_ret: jump(&rec[3], 0),
            retract_recovery_s: recovery(&rec[2].inlet_dev, band, h),
            closed_ring_first_pa: ring(&rec[1].inlet_dev[..period.min(rec[1].inlet_dev.len())]),
            closed_ring_last_pa: ring(
                &rec[1].inlet_dev[rec[1].inlet_dev.len().saturating_sub(period)..],
            ),
            residual_inlet_pa: ring(&last[last.len().saturating_sub(tail)..]),
            end_position_m: m.outputs().position_m,
        });
    }
    Some(CyclicRun {
        spec: *spec,
        cycles,
        samples,
    })
}
