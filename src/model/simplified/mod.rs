//! The simplified model of Bimal et al. (IFAC 2018), the real-time default: the proportional
//! valve stage ([`super::valve`]), the algebraic hydraulics ([`super::hydraulics::algebraic`],
//! Eq. 22-25: the pressure relation and why it holds) and the rigid piston in its massless
//! form ([`super::mechanics::rigid_piston`]), composed at the tick.
//!
//! Per tick, in order: the valve stage advances its lag over the tick and gives the flow
//! number; the piston gives the effective load (external, ambient on the rod, by default the
//! previous tick's friction); the hydraulics solve the pressures for it and the velocity the
//! valve flows allow; the piston moves at that velocity and stops at the ends; the hydraulics
//! finish the port flows (or dead-head the valve branch against a stop). The parts couple
//! once a tick and in this fixed order: with no fluid compliance there is nothing to iterate.
//!
//! What this model cannot show, by construction: pressure transients and oscillation (the
//! liquid spring), engage shocks from arbitrary initial pressures, and stiction at low speed.
//! The reference model exists for those.

mod plain;

use crate::model::hydraulics::algebraic::AlgebraicHydraulics;
pub use crate::model::hydraulics::algebraic::{Branch, Chamber, PressureSolver};
use crate::model::mechanics::rigid_piston::RigidPiston;
use crate::model::valve::ValveStage;
use crate::model::{InitialState, Params, Plant, PlantFaults, PlantInputs, PlantOutputs};

/// The simplified model: its parts and its state.
#[derive(Debug, Clone)]
pub struct SimplifiedModel {
    valve: ValveStage,
    hydraulics: AlgebraicHydraulics,
    piston: RigidPiston,
    faults: PlantFaults,
    // state
    position_m: f64,
    velocity_m_s: f64,
    last: LastTick,
}

/// What [`Plant::outputs`] needs of the last tick beyond the model's state (its position,
/// velocity and valve stage give the other six outputs). Storing the whole 136-byte
/// `PlantOutputs` as well as returning it copied it through a call to `memcpy` (too large
/// for the compiler's inline copy): 21 of the tick's 280 instructions net
/// (docs/performance.md, session 10).
#[derive(Debug, Clone, Copy, Default)]
struct LastTick {
    p_head_pa: f64,
    p_rod_pa: f64,
    supply_pa: f64,
    return_pa: f64,
    load_n: f64,
    q_head_m3_s: f64,
    q_rod_m3_s: f64,
    q_leak_internal_m3_s: f64,
    current_cmd_ma: f64,
    flow_number: f64,
    at_retract_stop: bool,
    at_extend_stop: bool,
    at_pressure_floor: bool,
}

impl LastTick {
    /// The record of outputs `o`.
    #[inline(always)]
    fn of(o: &PlantOutputs) -> Self {
        LastTick {
            p_head_pa: o.p_head_pa,
            p_rod_pa: o.p_rod_pa,
            supply_pa: o.supply_pa,
            return_pa: o.return_pa,
            load_n: o.load_n,
            q_head_m3_s: o.q_head_m3_s,
            q_rod_m3_s: o.q_rod_m3_s,
            q_leak_internal_m3_s: o.q_leak_internal_m3_s,
            current_cmd_ma: o.current_cmd_ma,
            flow_number: o.flow_number,
            at_retract_stop: o.at_retract_stop,
            at_extend_stop: o.at_extend_stop,
            at_pressure_floor: o.at_pressure_floor,
        }
    }
}

impl SimplifiedModel {
    /// Builds the model and precomputes the matrix inverse and the lag at `params.tick_s`.
    pub fn new(params: &Params) -> Self {
        let mut m = SimplifiedModel {
            valve: ValveStage::new(params, params.tick_s),
            hydraulics: AlgebraicHydraulics::new(params),
            piston: RigidPiston::new(params),
            faults: PlantFaults::default(),
            position_m: 0.0,
            velocity_m_s: 0.0,
            last: LastTick::default(),
        };
        m.set_faults(&PlantFaults::default());
        m.reset(
            &InitialState::at(0.5 * params.stroke_m),
            &PlantInputs::at_rest(params),
        );
        m
    }

    /// The precomputed pressure relation.
    pub fn solver(&self) -> &PressureSolver {
        self.hydraulics.solver()
    }

    /// The branch currently solved on.
    pub fn branch(&self) -> Branch {
        self.hydraulics.branch()
    }

    /// The tick of every case, as [`Plant::step`] runs it when its common case (a
    /// proportional valve at its tick, no leakage, no chamber at the floor) does not apply:
    /// the same bits as [`Plant::step`] in every case. Out of line, so that the common case's
    /// path (`plain.rs`) stays short; public so that tests and benchmarks can set the two side
    /// by side.
    #[inline(never)]
    pub fn step_general(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        self.valve.set_step(dt_s);
        let f = &self.faults;
        let pl = inputs.return_pa;
        let ps = (inputs.supply_pa - f.supply_drop_pa).max(pl);
        let ic = self.valve.command_ma(inputs.current_ma, f);
        let (fnum, openings) = self.valve.advance_with_openings(ic, f);
        let il = self.valve.lagged_current_ma();

        let load = self.piston.load_terms(inputs.load_n, self.velocity_m_s, f);
        let sol = self.hydraulics.solve(fnum, ps, pl, &load);
        let (x, stopped, at_retract, at_extend) =
            self.piston.advance(self.position_m, sol.velocity_m_s, dt_s);
        // driven into a stop: no motion, dead-headed pressures of the valve branch
        let va = if stopped { 0.0 } else { sol.velocity_m_s };
        let ports = self.hydraulics.ports(&sol, va, stopped, ps, pl);
        self.position_m = x;
        self.velocity_m_s = va;
        let out = PlantOutputs {
            position_m: x,
            velocity_m_s: va,
            p_head_pa: ports.p_head_pa,
            p_rod_pa: ports.p_rod_pa,
            supply_pa: ps,
            return_pa: pl,
            load_n: inputs.load_n,
            q_head_m3_s: ports.q_head_m3_s,
            q_rod_m3_s: ports.q_rod_m3_s,
            q_leak_internal_m3_s: sol.q_leak_internal_m3_s,
            current_cmd_ma: ic,
            lagged_current_ma: il,
            flow_number: fnum,
            at_retract_stop: at_retract,
            at_extend_stop: at_extend,
            at_pressure_floor: ports.at_floor,
            valve_opening_1: openings[0],
            valve_opening_2: openings[1],
            rod_position_m: x,
        };
        self.last = LastTick::of(&out);
        out
    }
}

impl Plant for SimplifiedModel {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        self.valve.reset();
        self.hydraulics.reset();
        self.piston.reset();
        self.position_m = self.piston.clamp_position(init.position_m);
        self.velocity_m_s = 0.0;
        let load_eff = self.piston.external_load_n(inputs.load_n);
        let (ph, pr, floored) =
            self.hydraulics
                .rest_pressures(inputs.supply_pa, inputs.return_pa, load_eff);
        self.last = LastTick {
            p_head_pa: ph,
            p_rod_pa: pr,
            supply_pa: inputs.supply_pa,
            return_pa: inputs.return_pa,
            load_n: inputs.load_n,
            at_retract_stop: self.position_m <= 0.0,
            at_extend_stop: self.position_m >= self.piston.stroke_m(),
            at_pressure_floor: floored.is_some(),
            ..LastTick::default()
        };
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        if let Some(out) = self.step_plain(inputs, dt_s) {
            return out;
        }
        self.step_general(inputs, dt_s)
    }

    fn outputs(&self) -> PlantOutputs {
        // the valve's outputs are functions of its state alone, as the tick computed them
        let l = &self.last;
        let openings = self.valve.openings();
        PlantOutputs {
            position_m: self.position_m,
            velocity_m_s: self.velocity_m_s,
            p_head_pa: l.p_head_pa,
            p_rod_pa: l.p_rod_pa,
            supply_pa: l.supply_pa,
            return_pa: l.return_pa,
            load_n: l.load_n,
            q_head_m3_s: l.q_head_m3_s,
            q_rod_m3_s: l.q_rod_m3_s,
            q_leak_internal_m3_s: l.q_leak_internal_m3_s,
            current_cmd_ma: l.current_cmd_ma,
            lagged_current_ma: self.valve.lagged_current_ma(),
            flow_number: l.flow_number,
            at_retract_stop: l.at_retract_stop,
            at_extend_stop: l.at_extend_stop,
            at_pressure_floor: l.at_pressure_floor,
            valve_opening_1: openings[0],
            valve_opening_2: openings[1],
            rod_position_m: self.position_m,
        }
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
        self.hydraulics.set_faults(faults);
    }
}
