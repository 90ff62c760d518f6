//! The stiff reference model: chamber-pressure ODEs at a fixed step (10 us by default).
//!
//! States: the two servovalve lag states, `PH`, `PR`, `Va`, `Xa` (Eq. 7-14).
//!
//! * Integrator: classic RK4 by default, forward Euler selectable (the paper's Simulink form).
//!   The current is held over a tick (zero-order hold), so the lag is propagated exactly with
//!   the closed-form matrix exponential: the RK4 stages see the exact lagged current at `t`,
//!   `t + h/2` and `t + h`. Everything is plain IEEE arithmetic and `sqrt`, so the same inputs
//!   give the same bits.
//! * Force balance: `F = PH AH - PR AR - p_amb (AH - AR) - L - B Va` (pressures are absolute:
//!   the ambient pressure on the rod's cross-section pushes the rod in).
//! * Friction: viscous plus Coulomb with breakaway, as a hybrid stick-slip model (Karnopp in
//!   spirit, with a zero-width velocity band). The motion mode (stuck, or sliding in a
//!   direction) is held over a step, so the Coulomb force is `Fc * direction` inside it; at the
//!   step boundary a velocity that reaches or crosses zero sticks, and a stuck piston breaks
//!   away when the net force exceeds `static_n`. Mode changes are thus located to within one
//!   step, which is why the error is first order near stick events and fourth order between.
//!   Sticking needs friction that can hold: with `Fc = 0` and `static_n = 0` (viscous only) a
//!   zero crossing is no event, the piston is never stuck off the stops, and the error is of
//!   the integrator's order throughout (fourth for RK4).
//! * End stops: inelastic. At `Xa = 0` or `Xa = Xmax` a velocity into the stop is set to zero;
//!   the volumes use the clamped position.
//! * Pressure floor: a chamber at `pressure_floor_pa` acts with the floor pressure and its
//!   pressure does not fall further (cavitation), inside the right-hand side (so every RK stage
//!   sees it) and by a clamp after every step; `PlantOutputs::at_pressure_floor` reports it.
//! * Default initial pressures: the simplified model's at zero velocity for the load (ambient
//!   force included), with the floor applied the same way: an equilibrium.
//! * Substeps: `step(inputs, dt)` runs `n = round(dt / reference_dt_s)` substeps of `dt / n`.

use super::orifice::flow_sqrt;
use super::valve::proportional::{LagDiscretisation, ValveParams};
use super::simplified::{ambient_force_n, valve_params, Branch, PressureSolver};
use super::{InitialState, Integrator, Params, Plant, PlantFaults, PlantInputs, PlantOutputs};

/// Motion mode of the piston's friction model.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// At rest, held by static friction (or a stop).
    Stuck,
    /// Sliding; the value is the direction (+1 or -1) the Coulomb force opposes.
    Sliding(f64),
}

/// Hydraulic state integrated by the ODE solver.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    ph: f64,
    pr: f64,
    va: f64,
    xa: f64,
}

/// Per-step constants of the right-hand side (inputs and faults folded in).
#[derive(Debug, Clone, Copy)]
struct Rhs {
    ah: f64,
    ar: f64,
    xmax: f64,
    vpw: f64,
    kb: f64,
    inv_m: f64,
    b: f64,
    fc: f64,
    ptr: f64,
    ps: f64,
    pl: f64,
    pamb: f64,
    c_il: f64,
    c_el: f64,
    /// External load plus the ambient force on the rod, `L + p_amb (AH - AR)`, N.
    load: f64,
    /// Pressure floor, Pa.
    floor: f64,
}

impl Rhs {
    /// Valve flows `(Qh, Qr)` into the head and out of the rod for a flow number.
    #[inline(always)]
    fn valve_flows(&self, fnum: f64, ph: f64, pr: f64) -> (f64, f64) {
        if fnum > 0.0 {
            (
                fnum * flow_sqrt(self.ps - ph, self.ptr),
                fnum * flow_sqrt(pr - self.pl, self.ptr),
            )
        } else if fnum < 0.0 {
            (
                fnum * flow_sqrt(ph - self.pl, self.ptr),
                fnum * flow_sqrt(self.ps - pr, self.ptr),
            )
        } else {
            (0.0, 0.0)
        }
    }

    /// The right-hand side. The pressure floor is a constraint of the ODE itself, not only a
    /// clamp between steps: a chamber at (or, in an RK stage, below) the floor acts with the
    /// floor pressure and its pressure does not fall further (the fluid cavitates), so the
    /// stages of a step see the same force as the step boundaries. Away from the floor (the
    /// normal case) this costs one predictable branch: the floor handling is out of line.
    #[inline(always)]
    fn deriv(&self, s: &State, fnum: f64, mode: Mode) -> State {
        if s.ph > self.floor && s.pr > self.floor {
            self.deriv_at(s, s.ph, s.pr, fnum, mode)
        } else {
            self.deriv_floored(s, fnum, mode)
        }
    }

    /// [`Rhs::deriv`] with a chamber at or below the floor.
    #[cold]
    #[inline(never)]
    fn deriv_floored(&self, s: &State, fnum: f64, mode: Mode) -> State {
        let mut d = self.deriv_at(s, s.ph.max(self.floor), s.pr.max(self.floor), fnum, mode);
        if s.ph <= self.floor && d.ph < 0.0 {
            d.ph = 0.0;
        }
        if s.pr <= self.floor && d.pr < 0.0 {
            d.pr = 0.0;
        }
        d
    }

    /// The right-hand side with the chamber pressures `ph`, `pr` acting (the state's, or the
    /// floor), Pa.
    #[inline(always)]
    fn deriv_at(&self, s: &State, ph: f64, pr: f64, fnum: f64, mode: Mode) -> State {
        let x = s.xa.clamp(0.0, self.xmax);
        let vh = self.ah * x + self.vpw;
        let vr = self.ar * (self.xmax - x) + self.vpw;
        let (qh, qr) = self.valve_flows(fnum, ph, pr);
        let qil = self.c_il * (ph - pr);
        let dph = self.kb / vh * (qh - self.ah * s.va - qil - self.c_el * (ph - self.pamb));
        let dpr = self.kb / vr * (self.ar * s.va - qr + qil - self.c_el * (pr - self.pamb));
        let (dva, dxa) = match mode {
            Mode::Stuck => (0.0, 0.0),
            Mode::Sliding(dir) => {
                let f = ph * self.ah - pr * self.ar - self.load - self.b * s.va;
                ((f - self.fc * dir) * self.inv_m, s.va)
            }
        };
        State {
            ph: dph,
            pr: dpr,
            va: dva,
            xa: dxa,
        }
    }
}

#[inline(always)]
fn axpy(s: &State, h: f64, d: &State) -> State {
    State {
        ph: s.ph + h * d.ph,
        pr: s.pr + h * d.pr,
        va: s.va + h * d.va,
        xa: s.xa + h * d.xa,
    }
}

/// The stiff reference model.
#[derive(Debug, Clone)]
pub struct ReferenceModel {
    params: Params,
    valve: ValveParams,
    solver: PressureSolver,
    /// Substep and its exact lag discretisations at `h` and `h/2`.
    h_s: f64,
    substeps_per_dt: usize,
    dt_key: u64,
    lag_full: LagDiscretisation,
    lag_half: LagDiscretisation,
    faults: PlantFaults,
    lag_x: [f64; 2],
    s: State,
    mode: Mode,
    last: PlantOutputs,
}

impl ReferenceModel {
    /// Builds the model; the lag is discretised for the substep on the first `step`.
    pub fn new(params: &Params) -> Self {
        let valve = valve_params(params);
        let h = params.reference_dt_s;
        let mut m = ReferenceModel {
            params: params.clone(),
            valve,
            solver: PressureSolver::new(params.area_head_m2, params.area_rod_m2),
            h_s: h,
            substeps_per_dt: 1,
            dt_key: 0,
            lag_full: LagDiscretisation::new(valve.wn_rad_s, valve.zeta, h),
            lag_half: LagDiscretisation::new(valve.wn_rad_s, valve.zeta, 0.5 * h),
            faults: PlantFaults::default(),
            lag_x: [0.0; 2],
            s: State {
                ph: params.supply_pa,
                pr: params.return_pa,
                va: 0.0,
                xa: 0.0,
            },
            mode: Mode::Stuck,
            last: PlantOutputs::default(),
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

    fn prepare_dt(&mut self, dt_s: f64) {
        if dt_s.to_bits() == self.dt_key {
            return;
        }
        let n = (dt_s / self.params.reference_dt_s).round().max(1.0) as usize;
        let h = dt_s / n as f64;
        self.substeps_per_dt = n;
        self.h_s = h;
        self.lag_full = LagDiscretisation::new(self.valve.wn_rad_s, self.valve.zeta, h);
        self.lag_half = LagDiscretisation::new(self.valve.wn_rad_s, self.valve.zeta, 0.5 * h);
        self.dt_key = dt_s.to_bits();
    }

    fn rhs(&self, inputs: &PlantInputs) -> Rhs {
        let p = &self.params;
        let f = &self.faults;
        let pl = inputs.return_pa;
        Rhs {
            ah: p.area_head_m2,
            ar: p.area_rod_m2,
            xmax: p.stroke_m,
            vpw: p.pipe_volume_m3,
            kb: p.bulk_modulus_pa,
            inv_m: 1.0 / p.mass_kg,
            b: p.viscous_n_s_per_m * f.friction_factor,
            fc: p.coulomb_n * f.friction_factor,
            ptr: p.valve_p_tr_pa,
            ps: (inputs.supply_pa - f.supply_drop_pa).max(pl),
            pl,
            pamb: p.ambient_pa,
            c_il: p.leak_internal_m3_s_pa + f.extra_leak_internal_m3_s_pa,
            c_el: p.leak_external_m3_s_pa + f.extra_leak_external_m3_s_pa,
            load: inputs.load_n + ambient_force_n(p),
            floor: p.pressure_floor_pa,
        }
    }

    /// Stops, zero crossings and breakaway, at a step boundary. Returns whether a chamber
    /// pressure is at the floor.
    #[inline(always)]
    fn events(&mut self, static_n: f64, rhs: &Rhs) -> bool {
        let p = &self.params;
        let floor = p.pressure_floor_pa;
        // Friction that can hold the piston at rest: with viscous friction only, a velocity
        // zero crossing is an ordinary point of a smooth trajectory, not a stick event.
        let can_stick = rhs.fc > 0.0 || static_n > 0.0;
        let s = &mut self.s;
        if s.ph < floor {
            s.ph = floor;
        }
        if s.pr < floor {
            s.pr = floor;
        }
        let at_floor = s.ph <= floor || s.pr <= floor;
        if s.xa >= p.stroke_m {
            s.xa = p.stroke_m;
            if s.va > 0.0 {
                s.va = 0.0;
                self.mode = Mode::Stuck;
            }
        } else if s.xa <= 0.0 {
            s.xa = 0.0;
            if s.va < 0.0 {
                s.va = 0.0;
                self.mode = Mode::Stuck;
            }
        }
        if let Mode::Sliding(dir) = self.mode {
            if s.va * dir <= 0.0 {
                if can_stick {
                    s.va = 0.0;
                    self.mode = Mode::Stuck;
                } else if s.va != 0.0 {
                    // the direction only scales the (zero) Coulomb force: keep it current
                    self.mode = Mode::Sliding(-dir);
                }
            }
        }
        if self.mode == Mode::Stuck {
            let f = s.ph * rhs.ah - s.pr * rhs.ar - rhs.load;
            if f > static_n && s.xa < p.stroke_m {
                self.mode = Mode::Sliding(1.0);
            } else if f < -static_n && s.xa > 0.0 {
                self.mode = Mode::Sliding(-1.0);
            } else if !can_stick && s.xa > 0.0 && s.xa < p.stroke_m {
                // nothing holds a piston off the stops: it moves with whatever force builds
                // up inside the next step (Coulomb force zero, so the direction is moot)
                self.mode = Mode::Sliding(1.0);
            }
        }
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
        let (ph0, pr0) =
            self.solver
                .solve(Branch::Extend, inputs.supply_pa, inputs.return_pa, rhs.load);
        let (ph0, pr0, _) =
            self.solver
                .apply_floor(ph0, pr0, rhs.load, self.params.pressure_floor_pa);
        self.lag_x = [0.0; 2];
        self.s = State {
            ph: init.p_head_pa.unwrap_or(ph0),
            pr: init.p_rod_pa.unwrap_or(pr0),
            va: 0.0,
            xa: init.position_m.clamp(0.0, self.params.stroke_m),
        };
        self.mode = Mode::Stuck;
        let at_floor = self.events(self.params.static_n * self.faults.friction_factor, &rhs);
        self.last = PlantOutputs {
            position_m: self.s.xa,
            p_head_pa: self.s.ph,
            p_rod_pa: self.s.pr,
            supply_pa: rhs.ps,
            return_pa: rhs.pl,
            load_n: inputs.load_n,
            at_retract_stop: self.s.xa <= 0.0,
            at_extend_stop: self.s.xa >= self.params.stroke_m,
            at_pressure_floor: at_floor,
            ..PlantOutputs::default()
        };
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        self.prepare_dt(dt_s);
        let rhs = self.rhs(inputs);
        let static_n = self.params.static_n * self.faults.friction_factor;
        let gain = self.faults.valve_gain_factor;
        let ic = inputs.current_ma + self.valve.null_bias_ma + self.faults.extra_null_bias_ma;
        let h = self.h_s;
        let integrator = self.params.integrator;
        let mut at_floor = false;
        for _ in 0..self.substeps_per_dt {
            let x_full = self.lag_full.advance(self.lag_x, ic);
            let fn0 = self.valve.flow_number(self.lag_x[0], gain);
            let s0 = self.s;
            let mode = self.mode;
            self.s = match integrator {
                Integrator::Euler => axpy(&s0, h, &rhs.deriv(&s0, fn0, mode)),
                Integrator::Rk4 => {
                    let x_half = self.lag_half.advance(self.lag_x, ic);
                    let fn_half = self.valve.flow_number(x_half[0], gain);
                    let fn1 = self.valve.flow_number(x_full[0], gain);
                    let k1 = rhs.deriv(&s0, fn0, mode);
                    let k2 = rhs.deriv(&axpy(&s0, 0.5 * h, &k1), fn_half, mode);
                    let k3 = rhs.deriv(&axpy(&s0, 0.5 * h, &k2), fn_half, mode);
                    let k4 = rhs.deriv(&axpy(&s0, h, &k3), fn1, mode);
                    let h6 = h / 6.0;
                    State {
                        ph: s0.ph + h6 * (k1.ph + 2.0 * k2.ph + 2.0 * k3.ph + k4.ph),
                        pr: s0.pr + h6 * (k1.pr + 2.0 * k2.pr + 2.0 * k3.pr + k4.pr),
                        va: s0.va + h6 * (k1.va + 2.0 * k2.va + 2.0 * k3.va + k4.va),
                        xa: s0.xa + h6 * (k1.xa + 2.0 * k2.xa + 2.0 * k3.xa + k4.xa),
                    }
                }
            };
            self.lag_x = x_full;
            at_floor |= self.events(static_n, &rhs);
        }
        let fnum = self.valve.flow_number(self.lag_x[0], gain);
        let (qh, qr) = rhs.valve_flows(fnum, self.s.ph, self.s.pr);
        let p = &self.params;
        self.last = PlantOutputs {
            position_m: self.s.xa,
            velocity_m_s: self.s.va,
            p_head_pa: self.s.ph,
            p_rod_pa: self.s.pr,
            supply_pa: rhs.ps,
            return_pa: rhs.pl,
            load_n: inputs.load_n,
            q_head_m3_s: qh,
            q_rod_m3_s: qr,
            q_leak_internal_m3_s: rhs.c_il * (self.s.ph - self.s.pr),
            current_cmd_ma: ic,
            lagged_current_ma: self.lag_x[0],
            flow_number: fnum,
            at_retract_stop: self.s.xa <= 0.0,
            at_extend_stop: self.s.xa >= p.stroke_m,
            at_pressure_floor: at_floor,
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
