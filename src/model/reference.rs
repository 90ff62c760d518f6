//! The stiff reference model: the proportional valve stage ([`super::valve`]), the stiff
//! chamber hydraulics ([`super::hydraulics::stiff`]) and the rigid piston
//! ([`super::mechanics::rigid_piston`]), stepped as ONE ODE at a fixed substep (10 us by
//! default).
//!
//! States: the two valve lag states, `PH`, `PR`, `Va`, `Xa` (Eq. 7-14). The hydraulics and
//! the piston each own a slice of the fixed-size [`StateVec`] and give the derivatives of
//! their slice; one integrator steps the whole (see [`super::ode`] and the coupling note in
//! [`super`]).
//!
//! * Integrator: classic RK4 by default, forward Euler selectable (the paper's Simulink form),
//!   or `ros4`, a linearly implicit L-stable Rosenbrock method with the analytic Jacobian and
//!   the events located inside the step, at a step ten times RK4's (see `reference/ros4.rs` and
//!   [`super::rosenbrock`]).
//!   The current is held over a tick (zero-order hold), so the lag is propagated exactly with
//!   the closed-form matrix exponential: the RK4 stages see the exact flow number at `t`,
//!   `t + h/2` and `t + h`. Everything is plain IEEE arithmetic and `sqrt`, so the same inputs
//!   give the same bits.
//! * Friction, stops: the piston's hybrid stick-slip model and inelastic stops; the motion
//!   mode is held over a substep and events are handled at substep boundaries
//!   ([`RigidPiston::events`]), so the error is first order near stick events and fourth order
//!   between.
//! * Pressure floor: inside the right-hand side and by a clamp after every substep
//!   ([`super::hydraulics::stiff`]); `PlantOutputs::at_pressure_floor` reports it.
//! * Default initial pressures: the simplified model's at zero velocity for the load (ambient
//!   force included), with the floor applied the same way: an equilibrium.
//! * Substeps: `step(inputs, dt)` runs `n = round(dt / reference_dt_s)` substeps of `dt / n`.

mod ros4;

use super::hydraulics::algebraic::AlgebraicHydraulics;
use super::hydraulics::stiff::{StiffHydraulics, StiffStep};
use super::mechanics::rigid_piston::{Mode, PistonStep, RigidPiston};
use super::ode::{axpy, rk4_combine, StateVec, PH, PR, STATE_LEN, VA, XA};
use super::valve::ValveStage;
use super::{
    InitialState, Integrator, Params, Plant, PlantFaults, PlantInputs, PlantOutputs, Ros4Settings,
};

/// The right-hand side of one step: the parts' constants with the step's inputs and faults.
/// Each part gives the derivatives of its own slice of the state vector.
#[derive(Debug, Clone, Copy)]
struct Rhs {
    hydraulics: StiffStep,
    piston: PistonStep,
}

impl Rhs {
    /// The whole actuator's derivatives: the hydraulics give theirs and the force, the piston
    /// its own from that force.
    #[inline(always)]
    fn deriv(&self, s: &StateVec, fnum: f64, mode: Mode) -> StateVec {
        let (dph, dpr, force_n) = self.hydraulics.derivatives(s, fnum);
        let (dva, dxa) = self.piston.derivatives(s, force_n, mode);
        let mut d = [0.0; STATE_LEN];
        (d[PH], d[PR], d[VA], d[XA]) = (dph, dpr, dva, dxa);
        d
    }
}

/// The stiff reference model.
#[derive(Debug, Clone)]
pub struct ReferenceModel {
    reference_dt_s: f64,
    integrator: Integrator,
    valve: ValveStage,
    hydraulics: StiffHydraulics,
    /// The algebraic relation, for the default initial pressures.
    rest: AlgebraicHydraulics,
    piston: RigidPiston,
    /// Substep actually used.
    h_s: f64,
    substeps_per_dt: usize,
    dt_key: u64,
    faults: PlantFaults,
    s: StateVec,
    last: PlantOutputs,
    /// Events `ros4` located inside the last tick.
    located_events: u32,
    /// The tick the model was last prepared for, s.
    tick_dt_s: f64,
    /// `ros4`'s step control.
    ros4: Ros4Settings,
    /// The step count `ros4` starts the next tick with (chosen from the last tick's error).
    ros4_steps: u32,
    /// The `ros4` steps of the last tick (rejected ones and those of located events included).
    ros4_steps_taken: u32,
}

impl ReferenceModel {
    /// Builds the model; the lag is discretised for the substep on the first `step`.
    pub fn new(params: &Params) -> Self {
        let h = params.reference_dt_s;
        let mut m = ReferenceModel {
            reference_dt_s: h,
            integrator: params.integrator,
            valve: ValveStage::new(params, h),
            hydraulics: StiffHydraulics::new(params),
            rest: AlgebraicHydraulics::new(params),
            piston: RigidPiston::new(params),
            h_s: h,
            substeps_per_dt: 1,
            dt_key: 0,
            faults: PlantFaults::default(),
            s: [params.supply_pa, params.return_pa, 0.0, 0.0],
            last: PlantOutputs::default(),
            located_events: 0,
            tick_dt_s: params.tick_s,
            ros4: params.ros4,
            ros4_steps: params.ros4.max_steps_per_tick,
            ros4_steps_taken: 0,
        };
        m.reset(
            &InitialState::at(0.5 * params.stroke_m),
            &PlantInputs::at_rest(params),
        );
        m
    }

    /// The substep actually used for the last `dt` (s): `dt / round(dt / reference_dt_s)`.
    pub fn substep_s(&self) -> f64 {
        self.h_s
    }

    /// The events (stop impacts, sticks, breakaways) the `ros4` integrator located inside the
    /// last tick (always 0 with RK4 and Euler, which handle them at substep boundaries).
    pub fn located_events(&self) -> u32 {
        self.located_events
    }

    /// The `ros4` steps of the last tick: plain steps (rejected ones included) and the two
    /// per located event (always 0 with RK4 and Euler).
    pub fn ros4_steps_taken(&self) -> u32 {
        self.ros4_steps_taken
    }

    fn prepare_dt(&mut self, dt_s: f64) {
        if dt_s.to_bits() == self.dt_key {
            return;
        }
        self.tick_dt_s = dt_s;
        let n = (dt_s / self.reference_dt_s).round().max(1.0) as usize;
        let h = dt_s / n as f64;
        self.substeps_per_dt = n;
        self.h_s = h;
        self.valve.set_step_full(h);
        self.dt_key = dt_s.to_bits();
    }

    fn rhs(&self, inputs: &PlantInputs) -> Rhs {
        Rhs {
            hydraulics: self
                .hydraulics
                .step(inputs.supply_pa, inputs.return_pa, &self.faults),
            piston: self.piston.step(inputs.load_n, &self.faults),
        }
    }

    /// Stops, zero crossings and breakaway, at a step boundary, after the pressure floor's
    /// clamp. Returns whether a chamber pressure is at the floor.
    #[inline(always)]
    fn events(&mut self, rhs: &Rhs) -> bool {
        let at_floor = rhs.hydraulics.clamp_to_floor(&mut self.s);
        let h = &rhs.hydraulics;
        self.piston
            .events(&rhs.piston, &mut self.s, |s| h.force_n(s));
        at_floor
    }
}

impl Plant for ReferenceModel {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        let rhs = self.rhs(inputs);
        // Default initial pressures: the simplified model's at zero velocity, for the load with
        // the ambient force on the rod, with the pressure floor applied the same way (a
        // chamber the load would pull below the floor is at the floor, the other carries the
        // load): an equilibrium, so a closed valve leaves the piston where it is.
        let (ph0, pr0, _) =
            self.rest
                .rest_pressures(inputs.supply_pa, inputs.return_pa, rhs.piston.load);
        self.valve.reset();
        self.ros4_steps = self.ros4.max_steps_per_tick;
        self.s = [
            init.p_head_pa.unwrap_or(ph0),
            init.p_rod_pa.unwrap_or(pr0),
            0.0,
            self.piston.clamp_position(init.position_m),
        ];
        self.piston.reset();
        let at_floor = self.events(&rhs);
        self.last = PlantOutputs {
            position_m: self.s[XA],
            p_head_pa: self.s[PH],
            p_rod_pa: self.s[PR],
            supply_pa: rhs.hydraulics.ps,
            return_pa: rhs.hydraulics.pl,
            load_n: inputs.load_n,
            at_retract_stop: self.s[XA] <= 0.0,
            at_extend_stop: self.s[XA] >= self.piston.stroke_m(),
            at_pressure_floor: at_floor,
            rod_position_m: self.s[XA],
            ..PlantOutputs::default()
        };
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        self.prepare_dt(dt_s);
        let rhs = self.rhs(inputs);
        let faults = self.faults;
        let ic = self.valve.command_ma(inputs.current_ma, &faults);
        let at_floor = match self.integrator {
            Integrator::Ros4 => self.ros4_tick(&rhs, ic),
            Integrator::Euler | Integrator::Rk4 => self.explicit_tick(&rhs, ic),
        };
        self.publish(inputs, &rhs, ic, at_floor)
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}

impl ReferenceModel {
    /// One tick of the explicit integrators (RK4, Euler) at the fixed substep; returns whether
    /// a chamber was at the pressure floor.
    fn explicit_tick(&mut self, rhs: &Rhs, ic: f64) -> bool {
        let faults = self.faults;
        let h = self.h_s;
        let mut at_floor = false;
        for _ in 0..self.substeps_per_dt {
            let s0 = self.s;
            let mode = self.piston.mode();
            self.s = match self.integrator {
                Integrator::Euler => {
                    let fn0 = self.valve.advance_from_start(ic, &faults);
                    axpy(&s0, h, &rhs.deriv(&s0, fn0, mode))
                }
                Integrator::Rk4 | Integrator::Ros4 => {
                    let [fn0, fn_half, fn1] = self.valve.advance_with_midpoint(ic, &faults);
                    let k1 = rhs.deriv(&s0, fn0, mode);
                    let k2 = rhs.deriv(&axpy(&s0, 0.5 * h, &k1), fn_half, mode);
                    let k3 = rhs.deriv(&axpy(&s0, 0.5 * h, &k2), fn_half, mode);
                    let k4 = rhs.deriv(&axpy(&s0, h, &k3), fn1, mode);
                    rk4_combine(&s0, h, &k1, &k2, &k3, &k4)
                }
            };
            at_floor |= self.events(rhs);
        }
        at_floor
    }

    /// The outputs after a tick.
    fn publish(
        &mut self,
        inputs: &PlantInputs,
        rhs: &Rhs,
        ic: f64,
        at_floor: bool,
    ) -> PlantOutputs {
        let faults = self.faults;
        let fnum = self.valve.flow_number(&faults);
        let (qh, qr) = rhs.hydraulics.valve_flows(fnum, self.s[PH], self.s[PR]);
        let openings = self.valve.openings();
        self.last = PlantOutputs {
            position_m: self.s[XA],
            velocity_m_s: self.s[VA],
            p_head_pa: self.s[PH],
            p_rod_pa: self.s[PR],
            supply_pa: rhs.hydraulics.ps,
            return_pa: rhs.hydraulics.pl,
            load_n: inputs.load_n,
            q_head_m3_s: qh,
            q_rod_m3_s: qr,
            q_leak_internal_m3_s: rhs.hydraulics.c_il * (self.s[PH] - self.s[PR]),
            current_cmd_ma: ic,
            lagged_current_ma: self.valve.lagged_current_ma(),
            flow_number: fnum,
            at_retract_stop: self.s[XA] <= 0.0,
            at_extend_stop: self.s[XA] >= self.piston.stroke_m(),
            at_pressure_floor: at_floor,
            valve_opening_1: openings[0],
            valve_opening_2: openings[1],
            rod_position_m: self.s[XA],
        };
        self.last
    }
}
