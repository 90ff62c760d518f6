//! The actuator on two high-speed on/off solenoid valves with in-plant PWM (seed 003, spec
//! `003-onoff-pwm.md`): the on/off valve pair ([`super::valve::on_off`]), one chamber with the
//! rod side at supply ([`super::hydraulics::one_chamber`]) and a rigid piston with stick/slip
//! friction ([`super::mechanics::karnopp`]), stepped as one ODE (`P1`, `va`, `Xa`).
//!
//! * One form only: the plant is not stiff (spec section 3), so its real-time model is the full
//!   dynamic model, RK4 at `simulation.substep_s` (100 us by default, 10 substeps per 1 ms
//!   tick); forward Euler is selectable. [`super::AnyPlant::new`] builds this model for either
//!   [`super::ModelKind`]; the engine runs it as the plant whatever the plant's mode (an
//!   actuator's own `mode = "simplified"` or `"shadow"` is refused at load).
//! * Time: the model keeps plant time in integer nanoseconds (ticks of `round(dt 1e9)` ns),
//!   every PWM edge and ramp start is an integer nanosecond, and `Kvout` is evaluated exactly
//!   at each RK stage time from the switching schedule.
//! * Positions: `Xa` from full retraction (0..stroke, the framework's LVDT convention); the
//!   spec's `xa` from the centre is `Xa - stroke/2`.
//! * Outputs: `p_head_pa` = `P1`, `p_rod_pa` = the rod side (the supply), `q_head_m3_s` the
//!   net valve flow into the piston side `Q_v1 - Q_R`, `q_rod_m3_s` the rod side's flow back
//!   into the supply `A2 va`, `valve_opening_1`/`_2` each poppet's `Kvout` (0 closed,
//!   1 fully open: the poppet lift over full travel past `x_pflow`, spec Eq. 6).

use serde::{Deserialize, Serialize};

use super::hydraulics::one_chamber::{FlowFit, OneChamber, Supply};
use super::mechanics::karnopp::{KarnoppPiston, Motion};
use super::valve::on_off::{Poppet, PoppetTiming, PwmDriver};
use super::{InitialState, Integrator, Params, Plant, PlantFaults, PlantInputs, PlantOutputs};

/// The on/off actuator's own parameters (the common ones are in [`Params`]: pressures, areas,
/// stroke, mass, bulk modulus, friction, leakage, tick, substep in `reference_dt_s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnOffParams {
    /// Piston-side volume at mid-stroke V0, m^3.
    pub volume_mid_m3: f64,
    /// Stick velocity threshold, m/s.
    pub v_eps_m_s: f64,
    /// Orifice turns N1 (valve 1's path).
    pub turns_1: f64,
    /// Orifice turns N2 (valve 2's path).
    pub turns_2: f64,
    /// Extension fit `[a, b, c, d]`: `K1 = a N1 + b`, `n1 = c + d N2` (bar, L/min; Eq. 1).
    pub fit_ext: [f64; 4],
    /// Retraction fit `[a, b, c, d]`: `K2 = a N2 + b`, `n2 = c + d N1` (Eq. 2).
    pub fit_ret: [f64; 4],
    /// Regularisation pressure of the power law, Pa.
    pub p_lin_pa: f64,
    /// Opening delay T_od, s.
    pub open_delay_s: f64,
    /// Opening ramp To, s.
    pub open_ramp_s: f64,
    /// Closing delay T_cd, s.
    pub close_delay_s: f64,
    /// Closing ramp Tc, s.
    pub close_ramp_s: f64,
    /// Poppet lift where flow starts, m (informative).
    pub x_pflow_m: f64,
    /// Full poppet lift, m (informative).
    pub x_pmax_m: f64,
    /// Shortest PWM period a command may ask for, s.
    pub min_period_s: f64,
    /// Whether both valves on (float, Table 1) may be commanded.
    pub allow_float: bool,
    /// Initial `P1`, Pa (`None`: the hold equilibrium for the load).
    pub initial_p1_pa: Option<f64>,
}

impl OnOffParams {
    /// `(K1, n1)` of the extension path.
    pub fn ext_fit(&self) -> (f64, f64) {
        let f = self.fit_ext;
        (f[0] * self.turns_1 + f[1], f[2] + f[3] * self.turns_2)
    }

    /// `(K2, n2)` of the retraction path.
    pub fn ret_fit(&self) -> (f64, f64) {
        let f = self.fit_ret;
        (f[0] * self.turns_2 + f[1], f[2] + f[3] * self.turns_1)
    }

    /// A flow number (m^3/s/sqrt(Pa)) whose `Fn sqrt(dP)` bounds both fully open paths for
    /// every `dP` up to ten times `supply_pa` (the validity bounds' valve term: the fit's
    /// exponents are above 1/2, so `Q/sqrt(dP)` grows with `dP` and its value there bounds it).
    pub fn equivalent_flow_number(&self, supply_pa: f64) -> f64 {
        let dp = 10.0 * supply_pa.max(1e5);
        let fn_of =
            |(k, n): (f64, f64)| FlowFit::new(k, n, self.p_lin_pa).flow_m3_s(dp).abs() / dp.sqrt();
        fn_of(self.ext_fit()).max(fn_of(self.ret_fit()))
    }

    /// The poppet timing in integer nanoseconds.
    pub fn timing(&self) -> PoppetTiming {
        PoppetTiming {
            open_delay_ns: (self.open_delay_s * 1e9).round() as i64,
            open_ramp_s: self.open_ramp_s,
            close_delay_ns: (self.close_delay_s * 1e9).round() as i64,
            close_ramp_s: self.close_ramp_s,
        }
    }
}

/// Plant faults of the on/off valves, per valve (index 0 valve 1, 1 valve 2).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OnOffFaults {
    /// Stuck open: `Kvout` held at 1.
    pub stuck_open: [bool; 2],
    /// Stuck closed: `Kvout` held at 0.
    pub stuck_closed: [bool; 2],
    /// Slow poppet: extra opening delay of new on edges, s (every pulse then opens later and
    /// for `extra` less: the opening integral of a long pulse is `T_on - 2 ms - extra`).
    pub extra_delay_s: [f64; 2],
    /// Weak coil: the fraction of full opening lost (`Kvout` scaled by `1 - weakness`).
    pub weakness: [f64; 2],
    /// Supply sag: the supply falls by this much times valve 1's opening, Pa.
    pub supply_sag_pa: f64,
}

/// The state vector: `P1` (Pa), `va` (m/s), `Xa` (m).
type State = [f64; 3];
const P1: usize = 0;
const VA: usize = 1;
const XA: usize = 2;

/// The on/off valve actuator.
#[derive(Debug, Clone)]
pub struct OnOffModel {
    chamber: OneChamber,
    piston: KarnoppPiston,
    integrator: Integrator,
    substep_s: f64,
    initial_p1_pa: Option<f64>,
    poppets: [Poppet; 2],
    driver: PwmDriver,
    faults: PlantFaults,
    t_ns: i64,
    s: State,
    motion: Motion,
    last: PlantOutputs,
}

/// What the right-hand side of a step holds constant.
#[derive(Debug, Clone, Copy)]
struct StepConsts {
    supply: Supply,
    sag_pa: f64,
    load_n: f64,
    friction: f64,
}

impl OnOffModel {
    /// Builds the model from validated parameters (`p.onoff` must be set; without it, the
    /// paper's defaults are used for the on/off part).
    pub fn new(p: &Params) -> Self {
        let o = p.onoff.clone().unwrap_or_else(default_onoff);
        let (k1, n1) = o.ext_fit();
        let (k2, n2) = o.ret_fit();
        let mut m = OnOffModel {
            chamber: OneChamber {
                ext: FlowFit::new(k1, n1, o.p_lin_pa),
                ret: FlowFit::new(k2, n2, o.p_lin_pa),
                a1_m2: p.area_head_m2,
                a2_m2: p.area_rod_m2,
                v0_m3: o.volume_mid_m3,
                half_stroke_m: 0.5 * p.stroke_m,
                beta_pa: p.bulk_modulus_pa,
                c_il: p.leak_internal_m3_s_pa,
                c_el: p.leak_external_m3_s_pa,
                ambient_pa: p.ambient_pa,
                floor_pa: p.pressure_floor_pa,
            },
            piston: KarnoppPiston {
                mass_kg: p.mass_kg,
                damping_n_s_per_m: p.viscous_n_s_per_m,
                coulomb_n: p.coulomb_n,
                static_n: p.static_n,
                v_eps_m_s: o.v_eps_m_s,
                stroke_m: p.stroke_m,
            },
            integrator: p.integrator,
            substep_s: p.reference_dt_s,
            initial_p1_pa: o.initial_p1_pa,
            poppets: [Poppet::new(o.timing()), Poppet::new(o.timing())],
            driver: PwmDriver::default(),
            faults: PlantFaults::default(),
            t_ns: 0,
            s: [p.supply_pa, 0.0, 0.5 * p.stroke_m],
            motion: Motion::Stuck,
            last: PlantOutputs::default(),
        };
        m.reset(
            &InitialState::at(0.5 * p.stroke_m),
            &PlantInputs::at_rest(p),
        );
        m
    }

    /// Plant time at the end of the last step, ns.
    pub fn time_ns(&self) -> i64 {
        self.t_ns
    }

    /// Whether the PWM driver is in PWM mode.
    pub fn in_pwm_mode(&self) -> bool {
        self.driver.in_pwm_mode()
    }

    fn consts(&self, inputs: &PlantInputs) -> StepConsts {
        let f = &self.faults;
        let pt = inputs.return_pa;
        StepConsts {
            supply: Supply {
                ps_pa: (inputs.supply_pa - f.supply_drop_pa).max(pt),
                pt_pa: pt,
            },
            sag_pa: f.on_off.supply_sag_pa.max(0.0),
            load_n: inputs.load_n,
            friction: f.friction_factor,
        }
    }

    /// The openings at `t_ns`, faults applied.
    #[inline(always)]
    fn openings_at(&self, t_ns: i64) -> [f64; 2] {
        let f = &self.faults.on_off;
        std::array::from_fn(|i| {
            if f.stuck_open[i] {
                1.0
            } else if f.stuck_closed[i] {
                0.0
            } else {
                self.poppets[i].opening_at(t_ns) * (1.0 - f.weakness[i].clamp(0.0, 1.0))
            }
        })
    }

    #[inline(always)]
    fn supply_at(c: &StepConsts, kv1: f64) -> Supply {
        Supply {
            ps_pa: (c.supply.ps_pa - c.sag_pa * kv1).max(c.supply.pt_pa),
            pt_pa: c.supply.pt_pa,
        }
    }

    /// The derivatives of the state with openings `kv` and the motion held.
    #[inline(always)]
    fn deriv(&self, s: &State, kv: [f64; 2], m: Motion, c: &StepConsts) -> State {
        let sup = Self::supply_at(c, kv[0]);
        let p1 = s[P1].max(self.chamber.floor_pa);
        match m {
            Motion::Stuck => [
                self.chamber.dp1_dt(p1, s[XA], 0.0, kv[0], kv[1], &sup),
                0.0,
                0.0,
            ],
            Motion::Slipping(sign) => {
                let fa = self.chamber.force_n(p1, &sup) - c.load_n;
                [
                    self.chamber.dp1_dt(p1, s[XA], s[VA], kv[0], kv[1], &sup),
                    self.piston.accel(s[VA], fa, sign, c.friction),
                    s[VA],
                ]
            }
        }
    }

    /// One substep from `t_ns` of `h_ns`; returns whether `P1` was clamped to the floor.
    #[inline(always)]
    fn substep(&mut self, t_ns: i64, h_ns: i64, c: &StepConsts) -> bool {
        let h = h_ns as f64 * 1e-9;
        for p in &mut self.poppets {
            p.advance(t_ns);
        }
        let kv0 = self.openings_at(t_ns);
        let fa0 = self
            .chamber
            .force_n(self.s[P1], &Self::supply_at(c, kv0[0]))
            - c.load_n;
        let m = self.piston.start(self.motion, self.s[VA], fa0, c.friction);
        let s0 = self.s;
        let ax =
            |s: &State, k: f64, d: &State| -> State { std::array::from_fn(|i| s[i] + k * d[i]) };
        let mut s1 = match self.integrator {
            Integrator::Euler => ax(&s0, h, &self.deriv(&s0, kv0, m, c)),
            // ros4 is refused at load for this model (config): RK4 if built by hand
            Integrator::Rk4 | Integrator::Ros4 => {
                let kvh = self.openings_at(t_ns + h_ns / 2);
                let kv1 = self.openings_at(t_ns + h_ns);
                let k1 = self.deriv(&s0, kv0, m, c);
                let k2 = self.deriv(&ax(&s0, 0.5 * h, &k1), kvh, m, c);
                let k3 = self.deriv(&ax(&s0, 0.5 * h, &k2), kvh, m, c);
                let k4 = self.deriv(&ax(&s0, h, &k3), kv1, m, c);
                std::array::from_fn(|i| {
                    s0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                })
            }
        };
        let at_floor = s1[P1] < self.chamber.floor_pa;
        if at_floor {
            s1[P1] = self.chamber.floor_pa;
        }
        let kv_end = self.openings_at(t_ns + h_ns);
        let fa1 = self.chamber.force_n(s1[P1], &Self::supply_at(c, kv_end[0])) - c.load_n;
        let (mut va, mut xa) = (s1[VA], s1[XA]);
        self.motion = self.piston.end(m, &mut va, &mut xa, fa1, c.friction);
        (s1[VA], s1[XA]) = (va, xa);
        self.s = s1;
        at_floor
    }

    fn outputs_now(&self, inputs: &PlantInputs, c: &StepConsts, at_floor: bool) -> PlantOutputs {
        let kv = self.openings_at(self.t_ns);
        let sup = Self::supply_at(c, kv[0]);
        let (q1, qr) = self.chamber.valve_flows(self.s[P1], kv[0], kv[1], &sup);
        PlantOutputs {
            position_m: self.s[XA],
            velocity_m_s: self.s[VA],
            p_head_pa: self.s[P1],
            p_rod_pa: sup.ps_pa,
            supply_pa: sup.ps_pa,
            return_pa: sup.pt_pa,
            load_n: inputs.load_n,
            q_head_m3_s: q1 - qr,
            q_rod_m3_s: self.chamber.a2_m2 * self.s[VA],
            q_leak_internal_m3_s: self.chamber.c_il * (self.s[P1] - sup.ps_pa),
            at_retract_stop: self.s[XA] <= 0.0,
            at_extend_stop: self.s[XA] >= self.piston.stroke_m,
            at_pressure_floor: at_floor,
            valve_opening_1: kv[0],
            valve_opening_2: kv[1],
            rod_position_m: self.s[XA],
            ..PlantOutputs::default()
        }
    }
}

impl Plant for OnOffModel {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        let c = self.consts(inputs);
        self.t_ns = 0;
        for p in &mut self.poppets {
            p.reset(0);
        }
        self.driver.reset();
        let p_hold = self.chamber.p1_for_force(inputs.load_n, &c.supply);
        let p1 = init
            .p_head_pa
            .or(self.initial_p1_pa)
            .unwrap_or(p_hold)
            .max(self.chamber.floor_pa);
        self.s = [p1, 0.0, init.position_m.clamp(0.0, self.piston.stroke_m)];
        self.motion = Motion::Stuck;
        self.last = self.outputs_now(inputs, &c, false);
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        let c = self.consts(inputs);
        let dt_ns = (dt_s * 1e9).round() as i64;
        let n = (dt_s / self.substep_s).round().max(1.0) as i64;
        let h_ns = dt_ns / n;
        let t0 = self.t_ns;
        let t_end = t0 + dt_ns;
        let extra: [i64; 2] = std::array::from_fn(|i| {
            (self.faults.on_off.extra_delay_s[i].max(0.0) * 1e9).round() as i64
        });
        let poppets = &mut self.poppets;
        self.driver.tick(
            t0,
            t_end,
            inputs.valve_bits,
            inputs.pwm.as_ref(),
            |v, t, on| poppets[v].edge(t, on, extra[v]),
        );
        let mut at_floor = false;
        for j in 0..n {
            let t = t0 + j * h_ns;
            let h = if j == n - 1 { t_end - t } else { h_ns };
            at_floor |= self.substep(t, h, &c);
        }
        self.t_ns = t_end;
        for p in &mut self.poppets {
            p.advance(t_end);
        }
        self.last = self.outputs_now(inputs, &c, at_floor);
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}

/// The paper's on/off parameters (spec section 4 defaults).
pub fn default_onoff() -> OnOffParams {
    OnOffParams {
        volume_mid_m3: 1.0e-4,
        v_eps_m_s: 1e-5,
        turns_1: 0.25,
        turns_2: 0.25,
        fit_ext: [0.43, -0.026, 0.77, -0.29],
        fit_ret: [0.42, -0.024, 0.76, -0.27],
        p_lin_pa: 5000.0,
        open_delay_s: 4e-3,
        open_ramp_s: 2e-3,
        close_delay_s: 2e-3,
        close_ramp_s: 2e-3,
        x_pflow_m: 0.4e-3,
        x_pmax_m: 1.15e-3,
        min_period_s: 4e-3,
        allow_float: true,
        initial_p1_pa: None,
    }
}
