//! The stiff reference model's `ros4` tick (`simulation.integrator = "ros4"`): the linearly
//! implicit Rosenbrock method of [`crate::model::rosenbrock`] at a fixed step, with the
//! piston's events located inside the step.
//!
//! * Step: chosen per tick from the embedded error estimate (see [`ReferenceModel::ros4_tick`]
//!   and [`crate::model::Ros4Settings`]), `min_steps_per_tick` to `max_steps_per_tick` equal
//!   steps, a rejected step splitting what is left of the tick. The valve lag is still
//!   propagated exactly over each step; the flow number inside it is the quadratic through
//!   its exact values at the step's start, middle and end (its rate gives the method's time
//!   derivative `f_t`).
//! * Jacobian: analytic, of the hydraulics
//!   ([`crate::model::hydraulics::stiff::StiffStep::derivatives_with_jacobian`]) and of the
//!   piston ([`crate::model::mechanics::rigid_piston::PistonStep::jacobian_rows`]), at every
//!   step's start. The friction mode is held over
//!   a step, as with RK4.
//! * Events: after a step, a stop crossing, a velocity zero crossing (stick) or a breakaway
//!   is looked for. If one happened, its instant is located on the cubic Hermite interpolant
//!   of its event function over the step (values and slopes at both ends, bisected a fixed
//!   number of times), the step is redone to that instant, the event is applied (stop: at
//!   the stop, stuck; stick: stuck; breakaway: sliding) and the rest of the step follows in
//!   the new mode. At most [`MAX_LOCATED_EVENTS`] events are located per tick; any further
//!   ones are handled at step boundaries like RK4's. The worst-case cost per tick is thus
//!   bounded: `max_steps_per_tick + 2 * MAX_LOCATED_EVENTS` steps (rejected ones included)
//!   and `MAX_LOCATED_EVENTS` extra right-hand sides.

use super::super::mechanics::rigid_piston::Mode;
use super::super::ode::{StateVec, PH, PR, VA, XA};
use super::super::rosenbrock::{self, Mat4};
use super::{ReferenceModel, Rhs};

/// Most events located inside one tick.
pub const MAX_LOCATED_EVENTS: u32 = 4;

/// Bisections of the event interpolant (the instant to `2^-BISECTIONS` of the step).
const BISECTIONS: u32 = 20;

/// The flow number over one step: the quadratic `a + sigma (b + sigma c)` in `sigma = tau/h`
/// through the exact values at the step's start, middle and end.
#[derive(Debug, Clone, Copy)]
pub(super) struct FlowNumberQuad {
    a: f64,
    b: f64,
    c: f64,
    inv_h: f64,
}

impl FlowNumberQuad {
    fn new([f0, fh, f1]: [f64; 3], h: f64) -> Self {
        FlowNumberQuad {
            a: f0,
            b: -3.0 * f0 + 4.0 * fh - f1,
            c: 2.0 * f0 - 4.0 * fh + 2.0 * f1,
            inv_h: 1.0 / h,
        }
    }

    #[inline(always)]
    fn at(&self, tau: f64) -> f64 {
        let sg = tau * self.inv_h;
        self.a + sg * (self.b + sg * self.c)
    }

    #[inline(always)]
    fn rate(&self, tau: f64) -> f64 {
        (self.b + 2.0 * tau * self.inv_h * self.c) * self.inv_h
    }
}

/// What happened inside a step.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// Reached a stop (at `Xa = 0` or `Xa = Xmax`).
    Stop(f64),
    /// The velocity reached zero with friction that can hold.
    Stick,
    /// The net force exceeded the breakaway force, in this direction.
    BreakAway(f64),
}

/// The cubic Hermite interpolant on `[0, 1]` with values `g0`, `g1` and slopes (per unit
/// of `theta`) `m0`, `m1`.
#[inline(always)]
fn hermite(g0: f64, g1: f64, m0: f64, m1: f64, t: f64) -> f64 {
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * g0
        + (t3 - 2.0 * t2 + t) * m0
        + (-2.0 * t3 + 3.0 * t2) * g1
        + (t3 - t2) * m1
}

/// The fraction of the step at which the event function, positive at the start (`g0`) and
/// not at the end (`g1`), reaches zero on its Hermite interpolant.
fn locate(g0: f64, g1: f64, m0: f64, m1: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if hermite(g0, g1, m0, m1, mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

impl Rhs {
    /// The derivatives, their Jacobian and their time derivative (through the flow number's
    /// rate) at `s`.
    #[inline(always)]
    fn linearise(
        &self,
        s: &StateVec,
        fnum: f64,
        rate: f64,
        mode: Mode,
    ) -> (StateVec, Mat4, StateVec) {
        let ((dph, dpr, force_n), jh) = self.hydraulics.derivatives_with_jacobian(s, fnum, rate);
        let (dva, dxa) = self.piston.derivatives(s, force_n, mode);
        let f = [dph, dpr, dva, dxa];
        let [jv, jx] = self.piston.jacobian_rows(&jh.d_force, mode);
        let j = [jh.rows[0], jh.rows[1], jv, jx];
        let ft = [jh.d_fnum[0] * rate, jh.d_fnum[1] * rate, 0.0, 0.0];
        (f, j, ft)
    }

    /// The net force on a stuck piston, hydraulic minus load, N.
    #[inline(always)]
    fn net_force_n(&self, s: &StateVec) -> f64 {
        self.hydraulics.force_n(s) - self.piston.load
    }
}

/// Safety factor of the step control: the count is chosen for an error estimate of
/// `SAFETY^4` of the tolerance (about 0.4).
const SAFETY: f64 = 0.8;

/// The step count that brings an error estimate (relative to the tolerance) of `err` at
/// `n` steps over the tick within the tolerance, with the safety factor: the estimate falls as
/// `h^4`, so `n (err)^(1/4) / SAFETY`, rounded up.
#[inline(always)]
fn steps_for(n: u32, err: f64) -> u32 {
    let want = n as f64 * err.sqrt().sqrt() / SAFETY;
    // NaN and huge estimates give the most steps
    if want < u32::MAX as f64 {
        want.ceil() as u32
    } else {
        u32::MAX
    }
}

/// A chamber that reached or left the pressure floor inside a step (from `y0` to `y1`, before
/// the clamp, with the floor `floor`): the right-hand side has a kink there that the error
/// estimate of a smooth solution does not see (and at the floor the chamber's Jacobian
/// entries are zero), so the step counts as failed (an infinite relative error) and is split
/// as finely as the step control allows.
#[inline(always)]
fn floor_contact(y0: &StateVec, y1: &StateVec, floor: f64) -> f64 {
    let crossed = |k: usize| (y0[k] > floor) != (y1[k] > floor);
    if crossed(PH) || crossed(PR) {
        f64::INFINITY
    } else {
        0.0
    }
}

/// The plain steps of a tick and where they are: the tick is split into `left` equal steps
/// of `h` from `tau_s` on; a rejected step splits what is left again.
#[derive(Debug, Clone, Copy)]
struct Plan {
    h: f64,
    left: u32,
}

impl ReferenceModel {
    /// One tick of `ros4`; returns whether a chamber was at the pressure floor.
    ///
    /// Step control: the tick starts split into the count chosen after the last tick
    /// (`ros4_steps`). After every step the error estimate, relative to the tolerances of
    /// [`crate::model::Ros4Settings`], is checked: above 1 the step is taken back and what is
    /// left of the tick is split into more steps, as many as the estimate asks and as fit into
    /// `max_steps_per_tick` with the steps already spent (if no more fit, the step is kept). The
    /// next tick's count comes from this tick's largest estimate. Everything depends on the
    /// model's state and inputs only, so the same inputs give the same bits; the plain steps
    /// of a tick, rejected ones included, never exceed `max_steps_per_tick`.
    pub(super) fn ros4_tick(&mut self, rhs: &Rhs, ic: f64) -> bool {
        let cfg = self.ros4;
        let (lo, hi) = (cfg.min_steps_per_tick, cfg.max_steps_per_tick);
        let dt = self.tick_dt_s;
        let n0 = self.ros4_steps.clamp(lo, hi);
        let mut plan = Plan {
            h: dt / n0 as f64,
            left: n0,
        };
        self.valve.set_step_full(plan.h);
        let mut budget = MAX_LOCATED_EVENTS;
        let (mut spent, mut steps) = (0_u32, 0_u32);
        let (mut at_floor, mut err_max) = (false, 0.0_f64);
        while plan.left > 0 {
            let saved = (self.s, self.valve.clone(), self.piston, budget);
            let q = FlowNumberQuad::new(self.valve.advance_with_midpoint(ic, &self.faults), plan.h);
            let (floor, err, taken) = self.ros4_step_with_events(rhs, &q, plan.h, &mut budget);
            steps += taken;
            // rejected, the step's event steps count as plain ones: as many steps as the
            // estimate asks and the cap leaves after them
            let more = steps_for(plan.left, err).min(hi.saturating_sub(spent + taken));
            if err > 1.0 && more > plan.left {
                // take the step back (its located events too: the redone steps locate them
                // again), split the rest of the tick finer
                (self.s, self.valve, self.piston, budget) = saved;
                spent += taken;
                plan.h *= plan.left as f64 / more as f64;
                plan.left = more;
                self.valve.set_step_full(plan.h);
                continue;
            }
            spent += 1;
            at_floor |= floor;
            err_max = err_max.max(err);
            plan.left -= 1;
        }
        self.located_events = MAX_LOCATED_EVENTS - budget;
        self.ros4_steps_taken = steps;
        let n_last = (dt / plan.h).round() as u32;
        self.ros4_steps = steps_for(n_last, err_max).clamp(lo, hi);
        at_floor
    }

    /// One `ros4` step of `h` from `y` at `tau` into the step (of the flow number `q`);
    /// returns the new state, the derivatives at the start and the error estimate relative
    /// to the tolerances (the largest component).
    #[inline(always)]
    fn ros4_from(
        &self,
        rhs: &Rhs,
        q: &FlowNumberQuad,
        y: &StateVec,
        tau: f64,
        h: f64,
        mode: Mode,
    ) -> (StateVec, StateVec, f64) {
        let (f0, j, ft) = rhs.linearise(y, q.at(tau), q.rate(tau), mode);
        let (y1, e) = rosenbrock::step(y, h, &f0, &j, &ft, |a, s| {
            rhs.deriv(s, q.at(tau + a * h), mode)
        });
        (y1, f0, self.relative_error(&e))
    }

    /// The largest component of the error estimate `e` over its tolerance.
    #[inline(always)]
    fn relative_error(&self, e: &StateVec) -> f64 {
        let t = &self.ros4;
        let p = e[0].abs().max(e[1].abs()) / t.pressure_tol_pa;
        let v = e[VA].abs() / t.velocity_tol_m_s;
        let x = e[XA].abs() / t.position_tol_m;
        p.max(v).max(x)
    }

    /// One step of `h`, with the events inside it located while `budget` lasts. Returns
    /// whether a chamber was at the floor, the largest relative error estimate of the pieces
    /// kept and the `ros4` steps taken (1, or 2 more per located event).
    fn ros4_step_with_events(
        &mut self,
        rhs: &Rhs,
        q: &FlowNumberQuad,
        h: f64,
        budget: &mut u32,
    ) -> (bool, f64, u32) {
        let mut tau = 0.0;
        let (mut at_floor, mut err_max, mut steps) = (false, 0.0_f64, 0_u32);
        loop {
            let rest = h - tau;
            let mode = self.piston.mode();
            let y0 = self.s;
            let (y1, f0, err) = self.ros4_from(rhs, q, &y0, tau, rest, mode);
            steps += 1;
            let found = if *budget > 0 {
                self.find_event(rhs, q, (&y0, &f0), &y1, tau + rest, rest, mode)
            } else {
                None
            };
            let Some((theta, event)) = found else {
                self.s = y1;
                let floor = self.events(rhs);
                let err = err.max(floor_contact(&y0, &y1, rhs.hydraulics.floor));
                return (at_floor | floor, err_max.max(err), steps);
            };
            *budget -= 1;
            // the event's instant comes from an interpolant over the step, whose error the
            // estimate does not see: a step with an event counts as failed, so it is redone
            // split as finely as the cap allows
            err_max = f64::INFINITY;
            let dt = theta * rest;
            if dt > 0.0 {
                self.s = self.ros4_from(rhs, q, &y0, tau, dt, mode).0;
                steps += 1;
            }
            self.apply(event);
            at_floor |= self.events(rhs);
            tau += dt;
            if dt >= rest {
                return (at_floor, err_max, steps);
            }
        }
    }

    /// Applies an event located inside a step.
    fn apply(&mut self, event: Event) {
        match event {
            Event::Stop(x) => {
                self.s[XA] = x;
                self.piston.stick(&mut self.s);
            }
            Event::Stick => self.piston.stick(&mut self.s),
            Event::BreakAway(dir) => self.piston.break_away(dir),
        }
    }

    /// The earliest event between `y0` (derivatives `f0`) and `y1` (at `tau1` into the
    /// step, `h` after `y0`) in `mode`, as a fraction of `h`.
    #[allow(clippy::too_many_arguments)]
    fn find_event(
        &self,
        rhs: &Rhs,
        q: &FlowNumberQuad,
        (y0, f0): (&StateVec, &StateVec),
        y1: &StateVec,
        tau1: f64,
        h: f64,
        mode: Mode,
    ) -> Option<(f64, Event)> {
        let p = &rhs.piston;
        match mode {
            Mode::Sliding(dir) => {
                let xmax = p.stroke_m();
                // stops: g = Xmax - Xa or Xa, slope -+Va
                let stop = if y1[XA] >= xmax && y0[XA] < xmax {
                    let t = locate(xmax - y0[XA], xmax - y1[XA], -y0[VA] * h, -y1[VA] * h);
                    Some((t, Event::Stop(xmax)))
                } else if y1[XA] <= 0.0 && y0[XA] > 0.0 {
                    Some((
                        locate(y0[XA], y1[XA], y0[VA] * h, y1[VA] * h),
                        Event::Stop(0.0),
                    ))
                } else {
                    None
                };
                // stick: g = Va dir, slope dVa/dt dir
                let stick = if p.can_stick() && y1[VA] * dir <= 0.0 && y0[VA] * dir > 0.0 {
                    let a1 = p.derivatives(y1, rhs.hydraulics.force_n(y1), mode).0;
                    let t = locate(y0[VA] * dir, y1[VA] * dir, f0[VA] * dir * h, a1 * dir * h);
                    Some((t, Event::Stick))
                } else {
                    None
                };
                match (stop, stick) {
                    (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
                    (a, b) => a.or(b),
                }
            }
            Mode::Stuck => {
                let f1 = rhs.net_force_n(y1);
                let dir = if f1 > p.static_n && y1[XA] < p.stroke_m() {
                    1.0
                } else if f1 < -p.static_n && y1[XA] > 0.0 {
                    -1.0
                } else {
                    return None;
                };
                // g = static - dir F_net, slope -dir dF/dt
                let g0 = p.static_n - dir * rhs.net_force_n(y0);
                if g0 <= 0.0 {
                    return Some((0.0, Event::BreakAway(dir)));
                }
                let d1 = rhs.deriv(y1, q.at(tau1), mode);
                let df = |d: &StateVec| rhs.hydraulics.force_n(d);
                let t = locate(
                    g0,
                    p.static_n - dir * f1,
                    -dir * df(f0) * h,
                    -dir * df(&d1) * h,
                );
                Some((t, Event::BreakAway(dir)))
            }
        }
    }
}
