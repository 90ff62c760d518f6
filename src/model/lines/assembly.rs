//! [`LinesModel`]: the actuator of the `moc_lines` hydraulics kind. The proportional valve
//! stage, the supply, head and rod lines on their MOC grids, the two chambers lumped at the
//! line ends (port volume only: the line volume is in the grid) and the rigid piston, stepped
//! at substeps of `reference_dt_s` (the grid's `h`).
//!
//! One substep, from the state at `t` to `t + h`:
//! 1. the valve lag advances exactly over the substep; its flow number at `t + h` sets the
//!    lands;
//! 2. every line computes its interior nodes at `t + h` from its nodes at `t`;
//! 3. the valve end: each service line's node 0 and the supply line's node `N` from the lands
//!    ([`super::boundary::service_port`], one monotone root per open land); the supply line's
//!    node 0 at the supply pressure (a strong pump);
//! 4. the chambers and the piston: one RK4 step of `PH, PR, Va, Xa` with the chamber inflows
//!    `(C_P - p)/B` of the service lines' C+ characteristics frozen over the substep (through
//!    the inlet loss `xi_sa` when there is one: `B Q + k Q |Q| = C_P - p`), then the
//!    pressure floor, the stops and stick-slip ([`RigidPiston::events`]); the service lines'
//!    node `N` takes the chamber pressure;
//! 5. the lines make the new nodes their state.
//!
//! The chamber-coupling eigenvalue is `-a A_line / V` (spec 000 section 4): `lambda h` stays
//! under 0.25 at 10 us with the port volume alone, inside RK4's stability region.
//!
//! Nothing allocates after [`LinesModel::new`]: the grids are sized there.

use super::super::hydraulics::algebraic::AlgebraicHydraulics;
use super::super::mechanics::rigid_piston::{Mode, PistonStep, RigidPiston};
use super::super::ode::{axpy, rk4_combine, StateVec, PH, PR, STATE_LEN, VA, XA};
use super::super::valve::ValveStage;
use super::super::{InitialState, Params, Plant, PlantFaults, PlantInputs, PlantOutputs};
use super::boundary::{end_with_outflow, service_port, Source};
use super::grid::{Characteristic, EndState, Line, LineSpec, ReachFriction};
use super::{plan, LineFriction, LineGeometry, LinesParams};

/// Which line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineId {
    /// Rail to valve.
    Supply,
    /// Valve to head chamber.
    Head,
    /// Valve to rod chamber.
    Rod,
}

/// The lumped chambers' constants.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Chambers {
    ah: f64,
    ar: f64,
    xmax: f64,
    vpw: f64,
    kb: f64,
    pamb: f64,
    floor: f64,
    c_il: f64,
    c_el: f64,
    /// Inlet loss `xi rho / (2 A^2)` of the head and the rod line's chamber end, Pa s^2/m^6.
    k_inlet_h: f64,
    k_inlet_r: f64,
}

/// The flow into a chamber at `p_ch_pa` from the C+ characteristic `cp` through an inlet
/// loss `k` (`b Q + k Q |Q| = C_P - p`, the closed form without cancellation; `k = 0`:
/// `(C_P - p) / b`), m^3/s.
#[inline(always)]
fn chamber_inflow(cp: Characteristic, p_ch_pa: f64, k: f64) -> f64 {
    let d = cp.c_pa - p_ch_pa;
    if k <= 0.0 {
        return d / cp.b_pa_s_m3;
    }
    let b = cp.b_pa_s_m3;
    2.0 * d / (b + (b * b + 4.0 * k * d.abs()).sqrt())
}

/// The chamber-end node of a service line: the chamber pressure without an inlet loss, else
/// `C_P - b Q` (the loss between the node and the chamber).
#[inline(always)]
fn chamber_end(cp: Characteristic, p_ch_pa: f64, k: f64) -> EndState {
    let q = chamber_inflow(cp, p_ch_pa, k);
    if k <= 0.0 {
        return EndState::flowing(p_ch_pa, q);
    }
    EndState::flowing(cp.c_pa - cp.b_pa_s_m3 * q, q)
}

fn inlet_k(p: &Params, l: &LinesParams, g: &LineGeometry) -> f64 {
    let a = g.area_m2();
    l.inlet_loss * p.density_kg_m3 / (2.0 * a * a)
}

/// A step's constants: the supply and return, the leakage and the piston with faults.
#[derive(Debug, Clone, Copy)]
struct StepConst {
    ps: f64,
    pl: f64,
    c_il: f64,
    c_el: f64,
    piston: PistonStep,
}

/// The line model of one actuator.
#[derive(Debug, Clone)]
pub struct LinesModel {
    reference_dt_s: f64,
    h_s: f64,
    substeps_per_dt: usize,
    dt_key: u64,
    valve: ValveStage,
    supply: Option<Line>,
    head: Line,
    rod: Line,
    chambers: Chambers,
    rest: AlgebraicHydraulics,
    piston: RigidPiston,
    p_vap_pa: f64,
    p_tr_pa: f64,
    faults: PlantFaults,
    s: StateVec,
    q_valve_head_m3_s: f64,
    q_valve_rod_m3_s: f64,
    last: PlantOutputs,
}

fn reach_friction(p: &Params, f: LineFriction, g: &LineGeometry, dx_m: f64) -> ReachFriction {
    let a = g.area_m2();
    match f {
        LineFriction::None => ReachFriction::NONE,
        LineFriction::Laminar {
            kinematic_viscosity_m2_s,
        } => ReachFriction {
            laminar_pa_s_m3: 32.0 * kinematic_viscosity_m2_s * p.density_kg_m3 * dx_m
                / (g.diameter_m * g.diameter_m * a),
            turbulent_pa_s2_m6: 0.0,
        },
        LineFriction::Turbulent { darcy_factor } => ReachFriction {
            laminar_pa_s_m3: 0.0,
            turbulent_pa_s2_m6: darcy_factor * p.density_kg_m3 * dx_m
                / (2.0 * g.diameter_m * a * a),
        },
    }
}

fn make_line(p: &Params, l: &LinesParams, g: &LineGeometry, p0: f64) -> Line {
    let h = p.reference_dt_s;
    let gp = plan(g, h);
    let n = gp.reaches.max(1);
    let dx = g.length_m / n as f64;
    let spec = LineSpec {
        reaches: n,
        length_m: g.length_m,
        diameter_m: g.diameter_m,
        density_kg_m3: p.density_kg_m3,
        friction: reach_friction(p, l.friction, g, dx),
        p_vap_pa: l.vapour_pressure_pa,
    };
    Line::new(&spec, h, p0)
}

impl LinesModel {
    /// Builds the model of `params` with its lines `lines` (sized here, once), at rest at
    /// mid-stroke.
    pub fn new(params: &Params, lines: &LinesParams) -> Self {
        let h = params.reference_dt_s;
        let mut m = LinesModel {
            reference_dt_s: h,
            h_s: h,
            substeps_per_dt: 1,
            dt_key: 0,
            valve: ValveStage::new(params, h),
            supply: lines
                .supply
                .as_ref()
                .map(|g| make_line(params, lines, g, params.supply_pa)),
            head: make_line(params, lines, &lines.head, params.supply_pa),
            rod: make_line(params, lines, &lines.rod, params.return_pa),
            chambers: Chambers {
                ah: params.area_head_m2,
                ar: params.area_rod_m2,
                xmax: params.stroke_m,
                vpw: params.pipe_volume_m3,
                kb: params.bulk_modulus_pa,
                pamb: params.ambient_pa,
                floor: params.pressure_floor_pa,
                c_il: params.leak_internal_m3_s_pa,
                c_el: params.leak_external_m3_s_pa,
                k_inlet_h: inlet_k(params, lines, &lines.head),
                k_inlet_r: inlet_k(params, lines, &lines.rod),
            },
            rest: AlgebraicHydraulics::new(params),
            piston: RigidPiston::new(params),
            p_vap_pa: lines.vapour_pressure_pa,
            p_tr_pa: params.valve_p_tr_pa,
            faults: PlantFaults::default(),
            s: [params.supply_pa, params.return_pa, 0.0, 0.0],
            q_valve_head_m3_s: 0.0,
            q_valve_rod_m3_s: 0.0,
            last: PlantOutputs::default(),
        };
        m.reset(
            &InitialState::at(0.5 * params.stroke_m),
            &PlantInputs::at_rest(params),
        );
        m
    }

    /// A line (`None`: the supply line when there is none).
    pub fn line(&self, id: LineId) -> Option<&Line> {
        match id {
            LineId::Supply => self.supply.as_ref(),
            LineId::Head => Some(&self.head),
            LineId::Rod => Some(&self.rod),
        }
    }

    /// The substep actually used for the last `dt`, s.
    pub fn substep_s(&self) -> f64 {
        self.h_s
    }

    /// Total reaches of all lines.
    pub fn reaches(&self) -> usize {
        self.supply.as_ref().map_or(0, Line::reaches) + self.head.reaches() + self.rod.reaches()
    }

    fn prepare_dt(&mut self, dt_s: f64) {
        if dt_s.to_bits() == self.dt_key {
            return;
        }
        let n = (dt_s / self.reference_dt_s).round().max(1.0) as usize;
        let h = dt_s / n as f64;
        self.substeps_per_dt = n;
        self.h_s = h;
        self.valve.set_step_full(h);
        for l in [&mut self.head, &mut self.rod] {
            l.set_step(h);
        }
        if let Some(l) = self.supply.as_mut() {
            l.set_step(h);
        }
        self.dt_key = dt_s.to_bits();
    }

    fn constants(&self, inputs: &PlantInputs) -> StepConst {
        let f = &self.faults;
        let pl = inputs.return_pa;
        StepConst {
            ps: (inputs.supply_pa - f.supply_drop_pa).max(pl),
            pl,
            c_il: self.chambers.c_il + f.extra_leak_internal_m3_s_pa,
            c_el: self.chambers.c_el + f.extra_leak_external_m3_s_pa,
            piston: self.piston.step(inputs.load_n, f),
        }
    }

    /// The chambers' and the piston's derivatives with the service lines' C+ characteristics
    /// `cph`, `cpr` frozen.
    #[inline(always)]
    fn deriv(
        &self,
        s: &StateVec,
        k: &StepConst,
        cph: Characteristic,
        cpr: Characteristic,
        mode: Mode,
    ) -> StateVec {
        let c = &self.chambers;
        let (ph, pr) = (s[PH].max(c.floor), s[PR].max(c.floor));
        let qh = chamber_inflow(cph, ph, c.k_inlet_h);
        let qr = chamber_inflow(cpr, pr, c.k_inlet_r);
        let x = s[XA].clamp(0.0, c.xmax);
        let (vh, vr) = (c.ah * x + c.vpw, c.ar * (c.xmax - x) + c.vpw);
        let qil = k.c_il * (ph - pr);
        let mut dph = c.kb / vh * (qh - c.ah * s[VA] - qil - k.c_el * (ph - c.pamb));
        let mut dpr = c.kb / vr * (qr + c.ar * s[VA] + qil - k.c_el * (pr - c.pamb));
        if s[PH] <= c.floor && dph < 0.0 {
            dph = 0.0;
        }
        if s[PR] <= c.floor && dpr < 0.0 {
            dpr = 0.0;
        }
        let (dva, dxa) = k.piston.derivatives(s, ph * c.ah - pr * c.ar, mode);
        let mut d = [0.0; STATE_LEN];
        (d[PH], d[PR], d[VA], d[XA]) = (dph, dpr, dva, dxa);
        d
    }

    /// The valve end at `t + h` for the flow number `fnum`: the service lines' node 0 and the
    /// supply line's node `N`. Returns whether a node there holds a cavity.
    #[inline(always)]
    fn valve_end(&mut self, k: &StepConst, fnum: f64) -> bool {
        let h = self.h_s;
        let (pv, ptr) = (self.p_vap_pa, self.p_tr_pa);
        let supply = Source {
            side: match &self.supply {
                Some(l) => l.c_plus_at_end(),
                None => Characteristic {
                    c_pa: k.ps,
                    b_pa_s_m3: 0.0,
                },
            },
        };
        let ret = Source {
            side: Characteristic {
                c_pa: k.pl,
                b_pa_s_m3: 0.0,
            },
        };
        let (src_h, src_r) = if fnum >= 0.0 {
            (supply, ret)
        } else {
            (ret, supply)
        };
        let f = fnum.abs();
        let (hs, qh) = service_port(
            f,
            src_h,
            self.head.c_minus_at_start(),
            self.head.cavity_at_start_m3(),
            pv,
            ptr,
            h,
        );
        let (rs, qr) = service_port(
            f,
            src_r,
            self.rod.c_minus_at_start(),
            self.rod.cavity_at_start_m3(),
            pv,
            ptr,
            h,
        );
        self.head.set_start(hs);
        self.rod.set_start(rs);
        self.q_valve_head_m3_s = qh;
        self.q_valve_rod_m3_s = -qr;
        let mut cav = hs.cavity_m3 > 0.0 || rs.cavity_m3 > 0.0;
        if let Some(l) = self.supply.as_mut() {
            let q_out = if fnum > 0.0 {
                qh
            } else if fnum < 0.0 {
                qr
            } else {
                0.0
            };
            let end = end_with_outflow(l.c_plus_at_end(), q_out, l.cavity_at_end_m3(), pv, h);
            cav |= end.cavity_m3 > 0.0;
            l.set_end(end);
            let cm = l.c_minus_at_start();
            l.set_start(EndState::flowing(k.ps, (k.ps - cm.c_pa) / cm.b_pa_s_m3));
        }
        cav
    }

    /// One substep with the flow number `fnum` at its end. Returns whether a chamber is at
    /// the floor or a node holds a cavity.
    #[inline(always)]
    fn substep(&mut self, k: &StepConst, fnum: f64) -> bool {
        let h = self.h_s;
        let mut cav = self.head.step_interior(h);
        cav |= self.rod.step_interior(h);
        if let Some(l) = self.supply.as_mut() {
            cav |= l.step_interior(h);
        }
        cav |= self.valve_end(k, fnum);
        let (cph, cpr) = (self.head.c_plus_at_end(), self.rod.c_plus_at_end());
        let s0 = self.s;
        let mode = self.piston.mode();
        let k1 = self.deriv(&s0, k, cph, cpr, mode);
        let k2 = self.deriv(&axpy(&s0, 0.5 * h, &k1), k, cph, cpr, mode);
        let k3 = self.deriv(&axpy(&s0, 0.5 * h, &k2), k, cph, cpr, mode);
        let k4 = self.deriv(&axpy(&s0, h, &k3), k, cph, cpr, mode);
        self.s = rk4_combine(&s0, h, &k1, &k2, &k3, &k4);
        let at_floor = self.events(k);
        let (ph, pr) = (self.s[PH], self.s[PR]);
        let c = &self.chambers;
        let (kh, kr) = (c.k_inlet_h, c.k_inlet_r);
        self.head.set_end(chamber_end(cph, ph, kh));
        self.rod.set_end(chamber_end(cpr, pr, kr));
        self.head.commit();
        self.rod.commit();
        if let Some(l) = self.supply.as_mut() {
            l.commit();
        }
        at_floor || cav
    }

    /// The pressure floor, then the stops, stick and breakaway. Returns whether a chamber is
    /// at the floor.
    #[inline(always)]
    fn events(&mut self, k: &StepConst) -> bool {
        let c = self.chambers;
        let s = &mut self.s;
        s[PH] = s[PH].max(c.floor);
        s[PR] = s[PR].max(c.floor);
        let at_floor = s[PH] <= c.floor || s[PR] <= c.floor;
        self.piston
            .events(&k.piston, s, |s| s[PH] * c.ah - s[PR] * c.ar);
        at_floor
    }

    fn outputs_now(&self, inputs: &PlantInputs, k: &StepConst, at_floor: bool) -> PlantOutputs {
        let fnum = self.valve.flow_number(&self.faults);
        let openings = self.valve.openings();
        let s = &self.s;
        PlantOutputs {
            position_m: s[XA],
            velocity_m_s: s[VA],
            p_head_pa: s[PH],
            p_rod_pa: s[PR],
            supply_pa: k.ps,
            return_pa: k.pl,
            load_n: inputs.load_n,
            q_head_m3_s: self.q_valve_head_m3_s,
            q_rod_m3_s: self.q_valve_rod_m3_s,
            q_leak_internal_m3_s: k.c_il * (s[PH] - s[PR]),
            current_cmd_ma: self.valve.command_ma(inputs.current_ma, &self.faults),
            lagged_current_ma: self.valve.lagged_current_ma(),
            flow_number: fnum,
            at_retract_stop: s[XA] <= 0.0,
            at_extend_stop: s[XA] >= self.piston.stroke_m(),
            at_pressure_floor: at_floor,
            valve_opening_1: openings[0],
            valve_opening_2: openings[1],
            rod_position_m: s[XA],
        }
    }
}

impl Plant for LinesModel {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        let k = self.constants(inputs);
        let (ph0, pr0, _) = self.rest.rest_pressures(k.ps, k.pl, k.piston.load);
        self.valve.reset();
        self.piston.reset();
        self.s = [
            init.p_head_pa.unwrap_or(ph0),
            init.p_rod_pa.unwrap_or(pr0),
            0.0,
            self.piston.clamp_position(init.position_m),
        ];
        let at_floor = self.events(&k);
        // fluid at rest: the service lines at their chamber's pressure, the supply line at Ps
        self.head.fill(self.s[PH], 0.0);
        self.rod.fill(self.s[PR], 0.0);
        if let Some(l) = self.supply.as_mut() {
            l.fill(k.ps, 0.0);
        }
        self.q_valve_head_m3_s = 0.0;
        self.q_valve_rod_m3_s = 0.0;
        self.last = PlantOutputs {
            velocity_m_s: 0.0,
            current_cmd_ma: 0.0,
            ..self.outputs_now(inputs, &k, at_floor)
        };
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        self.prepare_dt(dt_s);
        let k = self.constants(inputs);
        let faults = self.faults;
        let ic = self.valve.command_ma(inputs.current_ma, &faults);
        let mut flag = false;
        for _ in 0..self.substeps_per_dt {
            let fnum = self.valve.advance(ic, &faults);
            flag |= self.substep(&k, fnum);
        }
        self.last = self.outputs_now(inputs, &k, flag);
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.last
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.faults = *faults;
    }
}
