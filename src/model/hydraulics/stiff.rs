//! Chamber pressure ODEs at substeps (`stiff`): the reference model's hydraulics (Eq. 7, 8,
//! 11, 12 of ehas-model.md section 3).
//!
//! ```text
//! VH = AH Xa + Vpw,  VR = AR (Xmax - Xa) + Vpw          (Xa clamped to the stroke)
//! dPH/dt = Kb/VH (Qh - AH Va - Qil - c_el (PH - p_amb))
//! dPR/dt = Kb/VR (AR Va - Qr + Qil - c_el (PR - p_amb))
//! ```
//!
//! The part owns the [`PH`] and [`PR`] slice of the actuator's [`StateVec`], reads `Va` and
//! `Xa` from the mechanics' slice, and hands the mechanics the hydraulic force
//! `PH AH - PR AR` of the pressures acting.
//!
//! Pressure floor: a chamber at (or, in an RK stage, below) `pressure_floor_pa` acts with the
//! floor pressure and its pressure does not fall further (the fluid cavitates), inside the
//! right-hand side (so every RK stage sees it) and by a clamp after every step
//! ([`StiffStep::clamp_to_floor`]). Away from the floor (the normal case) this costs one
//! predictable branch: the floor handling is out of line.

use super::super::ode::{StateVec, PH, PR, VA, XA};
use super::super::orifice::{flow_sqrt, flow_sqrt_and_slope};
use super::super::{Params, PlantFaults};

/// The stiff hydraulics' parameters (geometry, fluid, orifice, leakage, floor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffHydraulics {
    area_head_m2: f64,
    area_rod_m2: f64,
    stroke_m: f64,
    pipe_volume_m3: f64,
    bulk_modulus_pa: f64,
    p_tr_pa: f64,
    ambient_pa: f64,
    floor_pa: f64,
    leak_internal_m3_s_pa: f64,
    leak_external_m3_s_pa: f64,
}

/// The stiff hydraulics over one step: the parameters with the step's supply, return and
/// faults folded in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffStep {
    ah: f64,
    ar: f64,
    xmax: f64,
    vpw: f64,
    kb: f64,
    ptr: f64,
    /// Supply pressure of the step (supply fault applied, never below return), Pa.
    pub ps: f64,
    /// Return pressure of the step, Pa.
    pub pl: f64,
    pamb: f64,
    /// Cross-piston leakage coefficient of the step (faults added), m^3/(s Pa).
    pub c_il: f64,
    c_el: f64,
    /// Pressure floor, Pa.
    pub floor: f64,
}

/// The linearisation of the stiff hydraulics at a state
/// ([`StiffStep::derivatives_with_jacobian`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffJacobian {
    /// `d(dPH/dt)/ds` and `d(dPR/dt)/ds` over the state vector, 1/s (or per its unit).
    pub rows: [StateVec; 2],
    /// `d(dPH/dt)/dFn` and `d(dPR/dt)/dFn`.
    pub d_fnum: [f64; 2],
    /// The gradient of the hydraulic force over the state vector, N per unit.
    pub d_force: StateVec,
}

impl StiffJacobian {
    /// A chamber held at the floor (the flows would pull it lower, so its derivative is held
    /// at zero) acts with the floor pressure, a constant: its entries are zero, so the linearised step keeps it at the floor and the other
    /// states see the same constant pressure the right-hand side gives them.
    #[cold]
    fn hold_floored(&mut self, s: &StateVec, floor: f64, (dph, dpr): (f64, f64)) {
        for (k, (i, d)) in [(PH, dph), (PR, dpr)].into_iter().enumerate() {
            // a chamber leaving the floor (d > 0) is above it inside the step: linearised so
            if s[i] <= floor && d == 0.0 {
                self.d_force[i] = 0.0;
                for row in &mut self.rows {
                    row[i] = 0.0;
                }
                self.rows[k] = [0.0; 4];
                self.d_fnum[k] = 0.0;
            }
        }
    }
}

impl StiffHydraulics {
    /// The hydraulic parameters of `p`.
    pub fn new(p: &Params) -> Self {
        StiffHydraulics {
            area_head_m2: p.area_head_m2,
            area_rod_m2: p.area_rod_m2,
            stroke_m: p.stroke_m,
            pipe_volume_m3: p.pipe_volume_m3,
            bulk_modulus_pa: p.bulk_modulus_pa,
            p_tr_pa: p.valve_p_tr_pa,
            ambient_pa: p.ambient_pa,
            floor_pa: p.pressure_floor_pa,
            leak_internal_m3_s_pa: p.leak_internal_m3_s_pa,
            leak_external_m3_s_pa: p.leak_external_m3_s_pa,
        }
    }

    /// The constants of a step with supply `supply_pa`, return `return_pa` and `faults`.
    #[inline(always)]
    pub fn step(&self, supply_pa: f64, return_pa: f64, f: &PlantFaults) -> StiffStep {
        let pl = return_pa;
        StiffStep {
            ah: self.area_head_m2,
            ar: self.area_rod_m2,
            xmax: self.stroke_m,
            vpw: self.pipe_volume_m3,
            kb: self.bulk_modulus_pa,
            ptr: self.p_tr_pa,
            ps: (supply_pa - f.supply_drop_pa).max(pl),
            pl,
            pamb: self.ambient_pa,
            c_il: self.leak_internal_m3_s_pa + f.extra_leak_internal_m3_s_pa,
            c_el: self.leak_external_m3_s_pa + f.extra_leak_external_m3_s_pa,
            floor: self.floor_pa,
        }
    }
}

impl StiffStep {
    /// Valve flows `(Qh, Qr)` into the head and out of the rod for a flow number.
    #[inline(always)]
    pub fn valve_flows(&self, fnum: f64, ph: f64, pr: f64) -> (f64, f64) {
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

    /// The hydraulic force on the piston, `PH AH - PR AR`, N, of the state's pressures.
    #[inline(always)]
    pub fn force_n(&self, s: &StateVec) -> f64 {
        s[PH] * self.ah - s[PR] * self.ar
    }

    /// `(dPH/dt, dPR/dt, force)` for the state `s` and the valve's flow number: the
    /// derivatives of this part's slice, and the hydraulic force of the pressures acting (the
    /// floor where a chamber is at or below it), N.
    #[inline(always)]
    pub fn derivatives(&self, s: &StateVec, fnum: f64) -> (f64, f64, f64) {
        if s[PH] > self.floor && s[PR] > self.floor {
            self.derivatives_at(s, s[PH], s[PR], fnum)
        } else {
            self.derivatives_floored(s, fnum)
        }
    }

    /// [`StiffStep::derivatives`] with a chamber at or below the floor.
    #[cold]
    #[inline(never)]
    fn derivatives_floored(&self, s: &StateVec, fnum: f64) -> (f64, f64, f64) {
        let (mut dph, mut dpr, f) =
            self.derivatives_at(s, s[PH].max(self.floor), s[PR].max(self.floor), fnum);
        if s[PH] <= self.floor && dph < 0.0 {
            dph = 0.0;
        }
        if s[PR] <= self.floor && dpr < 0.0 {
            dpr = 0.0;
        }
        (dph, dpr, f)
    }

    /// The pressure derivatives with the chamber pressures `ph`, `pr` acting (the state's,
    /// or the floor), Pa, and their force on the piston.
    #[inline(always)]
    fn derivatives_at(&self, s: &StateVec, ph: f64, pr: f64, fnum: f64) -> (f64, f64, f64) {
        let x = s[XA].clamp(0.0, self.xmax);
        let va = s[VA];
        let vh = self.ah * x + self.vpw;
        let vr = self.ar * (self.xmax - x) + self.vpw;
        let (qh, qr) = self.valve_flows(fnum, ph, pr);
        let qil = self.c_il * (ph - pr);
        let dph = self.kb / vh * (qh - self.ah * va - qil - self.c_el * (ph - self.pamb));
        let dpr = self.kb / vr * (self.ar * va - qr + qil - self.c_el * (pr - self.pamb));
        (dph, dpr, ph * self.ah - pr * self.ar)
    }

    /// [`StiffStep::derivatives`] with their Jacobian, for the linearly implicit `ros4` step:
    /// the rows of `dPH/dt` and `dPR/dt` over the state, their derivatives over the flow
    /// number, and the hydraulic force's gradient. `fnum_rate` is the flow number's rate (it
    /// picks the valve side at `Fn = 0`). Away from the floor the orifice roots are shared by
    /// the derivatives and the Jacobian (the derivatives have the same bits as
    /// [`StiffStep::derivatives`]); a chamber at the floor is linearised as if above it (the
    /// clamp after the step holds it).
    #[inline(always)]
    pub fn derivatives_with_jacobian(
        &self,
        s: &StateVec,
        fnum: f64,
        fnum_rate: f64,
    ) -> ((f64, f64, f64), StiffJacobian) {
        let floored = !(s[PH] > self.floor && s[PR] > self.floor);
        let ph = s[PH].max(self.floor);
        let pr = s[PR].max(self.floor);
        let x = s[XA].clamp(0.0, self.xmax);
        let inside = s[XA] > 0.0 && s[XA] < self.xmax;
        let vh = self.ah * x + self.vpw;
        let vr = self.ar * (self.xmax - x) + self.vpw;
        // the open side's roots and slopes: (Qh/Fn, dQh/dPH / Fn), (Qr/Fn, dQr/dPR / Fn)
        let positive = fnum > 0.0 || (fnum == 0.0 && fnum_rate >= 0.0);
        let ((fh, sh), (fr, sr)) = if positive {
            (
                flow_sqrt_and_slope(self.ps - ph, self.ptr),
                flow_sqrt_and_slope(pr - self.pl, self.ptr),
            )
        } else {
            (
                flow_sqrt_and_slope(ph - self.pl, self.ptr),
                flow_sqrt_and_slope(self.ps - pr, self.ptr),
            )
        };
        let (gh, gr) = if positive {
            (-fnum * sh, fnum * sr)
        } else {
            (fnum * sh, -fnum * sr)
        };
        let d = if floored {
            self.derivatives(s, fnum)
        } else {
            let (qh, qr) = if fnum != 0.0 {
                (fnum * fh, fnum * fr)
            } else {
                (0.0, 0.0)
            };
            let va = s[VA];
            let qil = self.c_il * (ph - pr);
            let dph = self.kb / vh * (qh - self.ah * va - qil - self.c_el * (ph - self.pamb));
            let dpr = self.kb / vr * (self.ar * va - qr + qil - self.c_el * (pr - self.pamb));
            (dph, dpr, ph * self.ah - pr * self.ar)
        };
        let kh = self.kb / vh;
        let kr = self.kb / vr;
        let (jxh, jxr) = if inside {
            (-d.0 * self.ah / vh, d.1 * self.ar / vr)
        } else {
            (0.0, 0.0)
        };
        let mut jac = StiffJacobian {
            rows: [
                [
                    kh * (gh - self.c_il - self.c_el),
                    kh * self.c_il,
                    -kh * self.ah,
                    jxh,
                ],
                [
                    kr * self.c_il,
                    kr * (-gr - self.c_il - self.c_el),
                    kr * self.ar,
                    jxr,
                ],
            ],
            d_fnum: [kh * fh, -kr * fr],
            d_force: [self.ah, -self.ar, 0.0, 0.0],
        };
        if floored {
            jac.hold_floored(s, self.floor, (d.0, d.1));
        }
        (d, jac)
    }

    /// Holds a chamber below the floor at the floor (after a step); returns whether a chamber
    /// is at the floor.
    #[inline(always)]
    pub fn clamp_to_floor(&self, s: &mut StateVec) -> bool {
        let floor = self.floor;
        if s[PH] < floor {
            s[PH] = floor;
        }
        if s[PR] < floor {
            s[PR] = floor;
        }
        s[PH] <= floor || s[PR] <= floor
    }
}
