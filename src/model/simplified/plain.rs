//! The simplified tick's common case: a proportional valve at the tick it was discretised
//! for, no leakage in effect, neither chamber below the pressure floor. It computes what the
//! general tick ([`SimplifiedModel::step_general`]) computes in that case, in the same order
//! and with the same bits, from the parts' read-only steps, and writes the model's state
//! only once the case is known. Any other tick runs the general one from the untouched state.
//!
//! Why a path of its own: the general tick, inlined whole, carries the flapper-nozzle stage,
//! the lag's re-discretisation, the leakage's Newton steps and the floor. With all of them
//! in one function the compiler spills and shuffles registers around branches that the
//! common case never takes (docs/performance.md, "Session 11").

use super::{LastTick, SimplifiedModel};
use crate::model::valve::ValveStage;
use crate::model::{PlantInputs, PlantOutputs};

impl SimplifiedModel {
    /// The tick of `dt_s` with `inputs` in its common case, or `None` (nothing written) when
    /// it is not: leakage in effect, another valve kind, another step than the lag's, a
    /// chamber below the floor.
    #[inline(always)]
    pub(super) fn step_plain(&mut self, inputs: &PlantInputs, dt_s: f64) -> Option<PlantOutputs> {
        if self.hydraulics.leaky() {
            return None;
        }
        let ValveStage::Proportional(valve) = &mut self.valve else {
            return None;
        };
        if valve.step_s().to_bits() != dt_s.to_bits() {
            return None;
        }
        let f = &self.faults;
        let pl = inputs.return_pa;
        let ps = (inputs.supply_pa - f.supply_drop_pa).max(pl);
        let ic = valve.command_ma(inputs.current_ma, f);
        let lag = valve.state_after(ic);
        let (fnum, opening) = valve.flow_number_and_opening(lag[0], f.valve_gain_factor);
        let load = self.piston.load_terms(inputs.load_n, self.velocity_m_s, f);
        let sol = self.hydraulics.solve_plain(fnum, ps, pl, &load)?;
        let (x, stopped, at_retract, at_extend) =
            self.piston.advance(self.position_m, sol.velocity_m_s, dt_s);
        // driven into a stop: no motion, dead-headed pressures of the valve branch
        let va = if stopped { 0.0 } else { sol.velocity_m_s };
        valve.keep_state(lag);
        let ports = self.hydraulics.ports_plain(&sol, va, stopped, ps, pl);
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
            q_leak_internal_m3_s: 0.0,
            current_cmd_ma: ic,
            lagged_current_ma: lag[0],
            flow_number: fnum,
            at_retract_stop: at_retract,
            at_extend_stop: at_extend,
            at_pressure_floor: false,
            valve_opening_1: opening,
            valve_opening_2: 0.0,
            rod_position_m: x,
        };
        self.last = LastTick::of(&out);
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::HilConfig;
    use crate::model::{InitialState, Plant, PlantFaults};

    fn gt_fuel() -> crate::model::Params {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
        match HilConfig::load(&path, &[]) {
            Ok(c) => c.first().params.clone(),
            Err(e) => panic!("{e}"),
        }
    }

    /// The common case takes the short path, and each way out of it returns `None` with the
    /// model untouched (`tests/simplified_plain.rs` checks the bits against the general tick).
    #[test]
    fn the_common_case_takes_the_short_path_and_the_others_leave_the_model_untouched() {
        let p = gt_fuel();
        let mut m = SimplifiedModel::new(&p);
        let rest = PlantInputs::at_rest(&p);
        m.reset(&InitialState::at(0.5 * p.stroke_m), &rest);
        let moving = PlantInputs {
            current_ma: 5.0,
            ..rest
        };
        assert!(
            m.step_plain(&moving, p.tick_s).is_some(),
            "a tick in motion"
        );
        let before = m.outputs().field_bits();
        let floored = PlantInputs {
            load_n: -4.0e5,
            ..moving
        };
        assert!(
            m.step_plain(&floored, p.tick_s).is_none(),
            "a chamber at the floor"
        );
        assert!(
            m.step_plain(&moving, 0.5 * p.tick_s).is_none(),
            "another step"
        );
        assert_eq!(m.outputs().field_bits(), before, "nothing written");
        m.set_faults(&PlantFaults {
            extra_leak_internal_m3_s_pa: 1e-12,
            ..PlantFaults::default()
        });
        assert!(
            m.step_plain(&moving, p.tick_s).is_none(),
            "leakage in effect: the general tick"
        );
        assert_eq!(m.outputs().field_bits(), before, "nothing written");
        m.set_faults(&PlantFaults::default());
        assert!(
            m.step_plain(&moving, p.tick_s).is_some(),
            "no leakage again"
        );
    }

    /// The paper's load and leakage configured but not solved take the short path too
    /// (`tests/simplified_plain.rs` checks their bits against the general tick).
    #[test]
    fn paper_friction_and_unsolved_leakage_take_the_short_path() {
        let mut paper = gt_fuel();
        paper.friction_compensation = crate::model::params::FrictionCompensation::Paper;
        let mut unsolved = gt_fuel();
        unsolved.leak_internal_m3_s_pa = 2e-12;
        unsolved.simplified_leakage = false;
        // with leakage unsolved, a leak fault leaves the tick the common case too
        let leak = PlantFaults {
            extra_leak_internal_m3_s_pa: 1e-12,
            ..PlantFaults::default()
        };
        let cases = [
            (paper, PlantFaults::default(), "paper"),
            (unsolved, leak, "unsolved leakage"),
        ];
        for (p, faults, what) in cases {
            let mut m = SimplifiedModel::new(&p);
            let rest = PlantInputs::at_rest(&p);
            m.reset(&InitialState::at(0.5 * p.stroke_m), &rest);
            m.set_faults(&faults);
            let moving = PlantInputs {
                current_ma: 5.0,
                ..rest
            };
            assert!(m.step_plain(&moving, p.tick_s).is_some(), "{what}");
        }
    }
}
