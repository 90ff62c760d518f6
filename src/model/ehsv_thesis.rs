//! Thesis mode of the flapper-nozzle servovalve (seed 004, spec 2.3 (B)): the EHSV
//! ([`super::valve::flapper_nozzle`]) driving the reference model's own fluid dynamics and
//! an incompressible jack, as the thesis's Simulink reference model has them.
//!
//! ```text
//! XSS = PSR/GP,  GPQ = GP/GQ,  D = max(|XS|, XSS) + GPQ XSS CL_k
//! P12 = (PSR XS - GPQ XSS QJ) / D,   QJ = AJ XJ'
//! MJ XJ'' + CJ XJ' = AJ P12 - FR - FF_J           (Borello jack friction FS_J, FD_J)
//! ```
//!
//! `P12` is linear in `XJ'`: the jack sees a drive `AJ PSR XS / D` and a hydraulic damping
//! `c_h = AJ^2 GPQ XSS / D`. Two forms, the two [`super::ModelKind`]s of this plant:
//!
//! * **reference** (`ModelKind::Reference`): the full EHSV at `ehsv.substep_s` and the jack
//!   with its mass, velocity implicit in the damping (`c_h/MJ` is 1.8e5 1/s at null, spec 5)
//!   and position semi-implicit, Borello's four conditions at every substep;
//! * **real time** (`ModelKind::Simplified`): the reduced EHSV at the tick and the jack
//!   velocity algebraic (`MJ` neglected), from the spool's tick-mean position (spec 3).
//!
//! Outputs: `position_m` and `rod_position_m` the jack position on the `[cylinder]` stroke
//! (the thesis's `XJ` plus the initial position; the jack stops inelastically at 0 and
//! `stroke_m`, which the thesis does not model), `velocity_m_s` `XJ'`, `load_n` `FR`,
//! `p_head_pa`/`p_rod_pa` = `PL + (PSR +- P12)/2` (the thesis has only the difference; the
//! symmetric split of a matched critically lapped valve). Backlash in the feedback is the
//! existing `backlash` fault on the LVDT reading. The supply and return pressures of the
//! inputs are reported but not used: the pressure law runs at `thesis.psr_pa`.

use serde::{Deserialize, Serialize};

use super::valve::flapper_nozzle::{EhsvParams, FlapperNozzleValve};
use super::{
    sign0, InitialState, ModelKind, Params, Plant, PlantFaults, PlantInputs, PlantOutputs,
};

/// The seed-004 system's parameters: the valve and, for thesis mode, its jack.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EhsvSystem {
    /// The valve (`[ehsv]`).
    pub valve: EhsvParams,
    /// Thesis mode's fluid dynamics and jack (`[thesis]`; `None`: use (A), the EHSV in the
    /// EHAS hydraulics).
    pub thesis: Option<ThesisParams>,
}

/// Thesis mode's pressure law and jack (`[thesis]`, spec section 4, second table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThesisParams {
    /// Differential supply PSR, Pa.
    pub psr_pa: f64,
    /// Jack area AJ, m^2.
    pub aj_m2: f64,
    /// Null flow gain GQ, (m^3/s)/m.
    pub gq_m3_s_per_m: f64,
    /// Pressure saturation opening XSS, m.
    pub xss_m: f64,
    /// Leakage conductance CL_k, m^3/(s Pa).
    pub clk_m3_s_pa: f64,
    /// Jack mass MJ, kg (reference form only).
    pub mj_kg: f64,
    /// Jack viscous damping CJ, N s/m.
    pub cj_n_s_per_m: f64,
    /// Jack static friction FS_J, N.
    pub fsj_n: f64,
    /// Jack dynamic friction FD_J, N.
    pub fdj_n: f64,
}

impl ThesisParams {
    /// The spec's defaults.
    pub fn defaults() -> Self {
        ThesisParams {
            psr_pa: 20.7e6,
            aj_m2: 5.0e-4,
            gq_m3_s_per_m: 1.168,
            xss_m: 5.0e-6,
            clk_m3_s_pa: 0.0,
            mj_kg: 5.0,
            cj_n_s_per_m: 500.0,
            fsj_n: 400.0,
            fdj_n: 200.0,
        }
    }

    /// `(drive force, c_h)` of the pressure law at spool `xs_m`: `AJ P12 = drive - c_h XJ'`.
    #[inline(always)]
    pub fn drive_and_damping(&self, xs_m: f64) -> (f64, f64) {
        let gp = self.psr_pa / self.xss_m;
        let gpq = gp / self.gq_m3_s_per_m;
        let d = xs_m.abs().max(self.xss_m) + gpq * self.xss_m * self.clk_m3_s_pa;
        (
            self.aj_m2 * self.psr_pa * xs_m / d,
            self.aj_m2 * self.aj_m2 * gpq * self.xss_m / d,
        )
    }
}

/// The thesis-mode plant: EHSV, pressure law, jack.
#[derive(Debug, Clone)]
pub struct ThesisModel {
    valve: FlapperNozzleValve,
    t: ThesisParams,
    kind: ModelKind,
    stroke_m: f64,
    /// Jack substep (reference form), s.
    h_s: f64,
    substeps: u32,
    dt_key: u64,
    faults: PlantFaults,
    xj: f64,
    vj: f64,
    /// Jack friction mode: 0 stuck, +-1 sliding.
    mode: f64,
    last: PlantOutputs,
}

impl ThesisModel {
    /// The plant of `kind` for `p` (whose `ehsv.thesis` is set; the defaults otherwise).
    pub fn new(kind: ModelKind, p: &Params) -> Self {
        let sys = p.ehsv.unwrap_or(EhsvSystem {
            valve: EhsvParams::defaults(20.7e6),
            thesis: None,
        });
        let t = sys.thesis.unwrap_or_else(ThesisParams::defaults);
        let mut valve = sys.valve;
        if kind == ModelKind::Reference {
            valve.tick_form = super::valve::flapper_nozzle::EhsvTickForm::Substeps;
        }
        let h = valve.substep_s;
        let mut m = ThesisModel {
            valve: FlapperNozzleValve::with_params(valve, h),
            t,
            kind,
            stroke_m: p.stroke_m,
            h_s: h,
            substeps: 1,
            dt_key: 0,
            faults: PlantFaults::default(),
            xj: 0.5 * p.stroke_m,
            vj: 0.0,
            mode: 0.0,
            last: PlantOutputs::default(),
        };
        m.reset(
            &InitialState::at(0.5 * p.stroke_m),
            &PlantInputs::at_rest(p),
        );
        m
    }

    /// The valve stage (spool, flapper, current).
    pub fn valve(&self) -> &FlapperNozzleValve {
        &self.valve
    }

    /// The valve stage, mutable (to start it off-centre).
    pub fn valve_mut(&mut self) -> &mut FlapperNozzleValve {
        &mut self.valve
    }

    /// The thesis parameters.
    pub fn thesis(&self) -> &ThesisParams {
        &self.t
    }

    /// Load pressure `P12` at the last step, Pa.
    pub fn p12_pa(&self) -> f64 {
        self.last.p_head_pa - self.last.p_rod_pa
    }

    fn prepare_dt(&mut self, dt_s: f64) {
        if dt_s.to_bits() == self.dt_key {
            return;
        }
        self.dt_key = dt_s.to_bits();
        if self.kind == ModelKind::Reference {
            let n = (dt_s / self.valve.params().substep_s).round().max(1.0);
            self.substeps = n as u32;
            self.h_s = dt_s / n;
        } else {
            self.substeps = 1;
            self.h_s = dt_s;
        }
        self.valve.set_step(self.h_s);
    }

    /// One jack substep with its mass (reference form): Borello, velocity implicit in the
    /// damping.
    #[inline]
    fn jack_substep(&mut self, xs: f64, fr: f64, ff: f64, h: f64) {
        let t = &self.t;
        let (drive, ch) = t.drive_and_damping(xs);
        let fa = drive - fr; // the active force with the jack at rest
        let (fs, fd) = (t.fsj_n * ff, t.fdj_n * ff);
        if self.mode == 0.0 {
            if fa.abs() <= fs {
                self.vj = 0.0;
                return;
            }
            self.mode = sign0(fa);
        }
        let damp = t.cj_n_s_per_m + ch;
        let v = (t.mj_kg * self.vj + h * (drive - fr - fd * self.mode)) / (t.mj_kg + h * damp);
        if v * self.mode <= 0.0 {
            (self.vj, self.mode) = (0.0, 0.0);
        } else {
            self.vj = v;
            self.xj += h * v;
        }
    }

    /// The jack over a tick without its mass (real-time form), from the tick-mean spool.
    #[inline]
    fn jack_algebraic(&mut self, xs_mean: f64, fr: f64, ff: f64, h: f64) {
        let t = &self.t;
        let (drive, ch) = t.drive_and_damping(xs_mean);
        let fa = drive - fr;
        let (fs, fd) = (t.fsj_n * ff, t.fdj_n * ff);
        let moving = (self.mode != 0.0 && fa * self.mode > fd) || fa.abs() > fs;
        if moving {
            self.mode = sign0(fa);
            self.vj = (fa - fd * self.mode) / (t.cj_n_s_per_m + ch);
            self.xj += h * self.vj;
        } else {
            (self.vj, self.mode) = (0.0, 0.0);
        }
    }

    /// Inelastic jack stops at 0 and the stroke.
    #[inline(always)]
    fn stops(&mut self) -> (bool, bool) {
        let (lo, hi) = (self.xj <= 0.0, self.xj >= self.stroke_m);
        if lo || hi {
            self.xj = self.xj.clamp(0.0, self.stroke_m);
            if (lo && self.vj < 0.0) || (hi && self.vj > 0.0) {
                (self.vj, self.mode) = (0.0, 0.0);
            }
        }
        (lo, hi)
    }
}

impl Plant for ThesisModel {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        self.valve.reset();
        self.xj = init.position_m.clamp(0.0, self.stroke_m);
        (self.vj, self.mode) = (0.0, 0.0);
        let pl = inputs.return_pa;
        self.last = PlantOutputs {
            position_m: self.xj,
            p_head_pa: pl + 0.5 * self.t.psr_pa,
            p_rod_pa: pl + 0.5 * self.t.psr_pa,
            supply_pa: inputs.supply_pa,
            return_pa: pl,
            load_n: inputs.load_n,
            at_retract_stop: self.xj <= 0.0,
            at_extend_stop: self.xj >= self.stroke_m,
            rod_position_m: self.xj,
            ..PlantOutputs::default()
        };
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        self.prepare_dt(dt_s);
        let f = self.faults;
        let ic = self.valve.command_ma(inputs.current_ma, &f);
        let (fr, ff) = (inputs.load_n, f.friction_factor);
        let h = self.h_s;
        let mut stops = (false, false);
        let mut xs_law = 0.0;
        if self.kind == ModelKind::Reference {
            for _ in 0..self.substeps {
                let [_, xs1, _] = self.valve.step(ic, &f);
                self.jack_substep(xs1, fr, ff, h);
                stops = self.stops();
                xs_law = xs1;
            }
        } else {
            let [_, _, mean] = self.valve.step(ic, &f);
            self.jack_algebraic(mean, fr, ff, h);
            stops = self.stops();
            xs_law = mean;
        }
        let (drive, ch) = self.t.drive_and_damping(xs_law);
        let p12 = (drive - ch * self.vj) / self.t.aj_m2;
        let pl = inputs.return_pa;
        let q = self.t.aj_m2 * self.vj;
        let openings = self.valve.openings();
        self.last = PlantOutputs {
            position_m: self.xj,
            velocity_m_s: self.vj,
            p_head_pa: pl + 0.5 * (self.t.psr_pa + p12),
            p_rod_pa: pl + 0.5 * (self.t.psr_pa - p12),
            supply_pa: inputs.supply_pa,
            return_pa: pl,
            load_n: fr,
            q_head_m3_s: q,
            q_rod_m3_s: q,
            q_leak_internal_m3_s: 0.0,
            current_cmd_ma: ic,
            lagged_current_ma: self.valve.effective_current_ma(),
            flow_number: 0.0,
            at_retract_stop: stops.0,
            at_extend_stop: stops.1,
            at_pressure_floor: false,
            valve_opening_1: openings[0],
            valve_opening_2: openings[1],
            rod_position_m: self.xj,
        };
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}
