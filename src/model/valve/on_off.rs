//! The on/off valve pair of seed 003 (spec `003-onoff-pwm.md` sections 2.1 and 2.5): two
//! normally closed poppet valves (valve 1 supply to the piston side, valve 2 piston side to
//! the reservoir), each a pure delay plus a linear ramp of its opening coefficient `Kvout`,
//! and the in-plant PWM driver that places their command edges inside the tick.
//!
//! * [`Poppet`]: `Kvout(t)` is continuous and piecewise linear, so it is evaluated exactly at
//!   any time from the edge schedule. A command edge at `t_e` schedules a ramp start at
//!   `t_e + T_od` (on) or `t_e + T_cd` (off); from a ramp start `Kvout` moves toward 1 at
//!   `1/To` or toward 0 at `1/Tc` from wherever it is. A new edge cancels every pending ramp
//!   start at or after its own ramp start (so a pulse of `T_od - T_cd` or less never opens).
//!   Times are integer nanoseconds of plant time.
//! * [`PwmDriver`]: the descriptor semantics of spec 2.5: `t_0` is where PWM mode is entered
//!   (plus the descriptor's phase); boundaries `t_k = t_0 + round(k 1e9 / hz)` ns computed from
//!   `k`, never accumulated; in period `k` the selected valve is on over
//!   `[t_k, t_k + round(duty (t_{k+1} - t_k)))`; a different descriptor takes effect at the
//!   next boundary (the last one received before it wins; a new `hz` or phase re-anchors the
//!   grid there); raw bits leave PWM mode at the tick they arrive.
//!
//! Nothing here allocates: the pending ramp starts live in a fixed array of
//! [`MAX_PENDING`] entries (the command validation keeps the PWM period above
//! `valve.min_period_s`, and the configuration keeps that period and the tick long enough for
//! the array never to fill; if it ever did, the oldest start is applied early).

use serde::{Deserialize, Serialize};

use crate::model::PwmCommand;
use crate::wire::PWM_FLOAT;

/// Pending ramp starts a poppet holds at most.
pub const MAX_PENDING: usize = 32;

/// Most command edges the PWM driver places in one tick (a bound on its cost; the validated
/// minimum period keeps a tick far below it).
pub const MAX_EDGES_PER_TICK: usize = 64;

/// The timing of one poppet (spec 2.1, section 4 `valve.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoppetTiming {
    /// Opening delay `T_od`, ns.
    pub open_delay_ns: i64,
    /// Opening ramp `To` (Kvout 0 to 1), s.
    pub open_ramp_s: f64,
    /// Closing delay `T_cd`, ns.
    pub close_delay_ns: i64,
    /// Closing ramp `Tc` (Kvout 1 to 0), s.
    pub close_ramp_s: f64,
}

/// A linear segment of `Kvout`: from `k` at `t_ns`, moving toward `target` (clamped there).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    t_ns: i64,
    k: f64,
    target_open: bool,
}

/// One poppet valve: its command, its current segment and its pending ramp starts.
#[derive(Debug, Clone)]
pub struct Poppet {
    timing: PoppetTiming,
    open_rate_per_ns: f64,
    close_rate_per_ns: f64,
    command_on: bool,
    seg: Segment,
    pending: [(i64, bool); MAX_PENDING],
    head: usize,
    len: usize,
}

impl Poppet {
    /// A closed poppet at rest, commanded off.
    pub fn new(timing: PoppetTiming) -> Self {
        Poppet {
            timing,
            open_rate_per_ns: 1e-9 / timing.open_ramp_s,
            close_rate_per_ns: 1e-9 / timing.close_ramp_s,
            command_on: false,
            seg: Segment {
                t_ns: 0,
                k: 0.0,
                target_open: false,
            },
            pending: [(0, false); MAX_PENDING],
            head: 0,
            len: 0,
        }
    }

    /// Back to rest at time `t_ns`: closed, commanded off, nothing pending.
    pub fn reset(&mut self, t_ns: i64) {
        *self = Poppet::new(self.timing);
        self.seg.t_ns = t_ns;
    }

    /// Whether the poppet is commanded on.
    pub fn commanded_on(&self) -> bool {
        self.command_on
    }

    #[inline(always)]
    fn seg_value(&self, seg: &Segment, t_ns: i64) -> f64 {
        let dt = (t_ns - seg.t_ns) as f64;
        if seg.target_open {
            (seg.k + dt * self.open_rate_per_ns).min(1.0)
        } else {
            (seg.k - dt * self.close_rate_per_ns).max(0.0)
        }
    }

    #[inline(always)]
    fn pending_at(&self, i: usize) -> (i64, bool) {
        self.pending[(self.head + i) % MAX_PENDING]
    }

    /// A command edge at `t_ns` (ignored if the command does not change), with
    /// `extra_open_delay_ns` added to the opening delay (a slow-poppet fault).
    pub fn edge(&mut self, t_ns: i64, on: bool, extra_open_delay_ns: i64) {
        if on == self.command_on {
            return;
        }
        self.command_on = on;
        let delay = if on {
            self.timing.open_delay_ns + extra_open_delay_ns.max(0)
        } else {
            self.timing.close_delay_ns
        };
        let t_r = t_ns + delay;
        // cancel every pending start at or after this one's (the list is sorted)
        while self.len > 0 && self.pending_at(self.len - 1).0 >= t_r {
            self.len -= 1;
        }
        if self.len == MAX_PENDING {
            // cannot happen with a validated configuration: apply the oldest start early
            let (t0, _) = self.pending_at(0);
            self.advance(t0);
        }
        self.pending[(self.head + self.len) % MAX_PENDING] = (t_r, on);
        self.len += 1;
    }

    /// Applies every pending ramp start at or before `t_ns` (call with non-decreasing times).
    #[inline]
    pub fn advance(&mut self, t_ns: i64) {
        while self.len > 0 {
            let (t_r, on) = self.pending_at(0);
            if t_r > t_ns {
                break;
            }
            let k = self.seg_value(&self.seg, t_r);
            self.seg = Segment {
                t_ns: t_r,
                k,
                target_open: on,
            };
            self.head = (self.head + 1) % MAX_PENDING;
            self.len -= 1;
        }
    }

    /// `Kvout` at `t_ns` (at or after the last [`Poppet::advance`]), exactly, from the
    /// schedule: 0 closed, 1 fully open.
    #[inline]
    pub fn opening_at(&self, t_ns: i64) -> f64 {
        let mut seg = self.seg;
        for i in 0..self.len {
            let (t_r, on) = self.pending_at(i);
            if t_r > t_ns {
                break;
            }
            seg = Segment {
                t_ns: t_r,
                k: self.seg_value(&seg, t_r),
                target_open: on,
            };
        }
        self.seg_value(&seg, t_ns)
    }
}

/// The descriptor's direction codes: +1 valve 1 (extend), -1 valve 2 (retract), 0 neither,
/// [`PWM_FLOAT`] both on for the whole period.
pub fn direction_valid(direction: i32) -> bool {
    matches!(direction, -1..=1) || direction == PWM_FLOAT
}

/// The PWM grid in force.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Grid {
    desc: PwmCommand,
    t0_ns: i64,
    /// The period whose start has been applied (`None`: `t0` not reached yet).
    k: Option<u64>,
    /// The off edge still to come in period `k`.
    off_at_ns: Option<i64>,
}

impl Grid {
    fn boundary_ns(&self, k: u64) -> i64 {
        self.t0_ns + (k as f64 * 1e9 / self.desc.hz).round() as i64
    }

    fn next_event_ns(&self) -> i64 {
        match (self.k, self.off_at_ns) {
            (None, _) => self.t0_ns,
            (Some(_), Some(t)) => t,
            (Some(k), None) => self.boundary_ns(k + 1),
        }
    }
}

fn phase_ns(d: &PwmCommand) -> i64 {
    (d.phase * 1e9 / d.hz).round() as i64
}

/// The in-plant PWM driver (spec 2.5): turns the tick's raw bits or PWM descriptor into
/// command edges of the two poppets, at their exact times.
#[derive(Debug, Clone, Default)]
pub struct PwmDriver {
    grid: Option<Grid>,
    pending: Option<PwmCommand>,
}

impl PwmDriver {
    /// Raw-bit mode, no grid.
    pub fn reset(&mut self) {
        *self = PwmDriver::default();
    }

    /// Whether the driver is in PWM mode.
    pub fn in_pwm_mode(&self) -> bool {
        self.grid.is_some()
    }

    /// Places the edges of the tick `[t_ns, t_end_ns)` on `valves` (each edge through
    /// `edge(valve index, time, on)`). A descriptor that is not usable (non-finite or
    /// non-positive `hz`, a duty outside 0..=1, an unknown direction; the actuator's command
    /// validation refuses these before) closes both valves.
    pub fn tick(
        &mut self,
        t_ns: i64,
        t_end_ns: i64,
        bits: u32,
        pwm: Option<&PwmCommand>,
        mut edge: impl FnMut(usize, i64, bool),
    ) {
        let Some(d) = pwm.filter(|d| usable(d)) else {
            self.grid = None;
            self.pending = None;
            let bits = if pwm.is_some() { 0 } else { bits };
            edge(0, t_ns, bits & 1 != 0);
            edge(1, t_ns, bits & 2 != 0);
            return;
        };
        match &self.grid {
            None => {
                self.grid = Some(Grid {
                    desc: *d,
                    t0_ns: t_ns + phase_ns(d),
                    k: None,
                    off_at_ns: None,
                });
                self.pending = None;
                edge(0, t_ns, false);
                edge(1, t_ns, false);
            }
            Some(g) => self.pending = (g.desc != *d).then_some(*d),
        }
        for _ in 0..MAX_EDGES_PER_TICK {
            let Some(g) = self.grid.as_mut() else { return };
            let t = g.next_event_ns();
            if t >= t_end_ns {
                return;
            }
            if let (Some(_), Some(off)) = (g.k, g.off_at_ns) {
                g.off_at_ns = None;
                edge(0, off, false);
                edge(1, off, false);
                continue;
            }
            self.boundary(t, &mut edge);
        }
    }

    /// A period boundary at `t`: latch a pending descriptor, start the period.
    fn boundary(&mut self, t: i64, edge: &mut impl FnMut(usize, i64, bool)) {
        let Some(g) = self.grid.as_mut() else { return };
        if let Some(p) = self.pending.take() {
            if g.k.is_some() && (p.hz != g.desc.hz || p.phase != g.desc.phase) {
                // a new grid from this boundary (plus its phase); valves off until it starts
                *g = Grid {
                    desc: p,
                    t0_ns: t + phase_ns(&p),
                    k: None,
                    off_at_ns: None,
                };
                if g.t0_ns > t {
                    edge(0, t, false);
                    edge(1, t, false);
                    return;
                }
            } else {
                g.desc = p;
            }
        }
        let k = g.k.map_or(0, |k| k + 1);
        g.k = Some(k);
        let (t_k, t_next) = (g.boundary_ns(k), g.boundary_ns(k + 1));
        let len = t_next - t_k;
        let on_ns = (g.desc.duty * len as f64).round() as i64;
        let (v1, v2) = match g.desc.direction {
            1 => (on_ns > 0, false),
            -1 => (false, on_ns > 0),
            PWM_FLOAT => (true, true),
            _ => (false, false),
        };
        edge(0, t_k, v1);
        edge(1, t_k, v2);
        g.off_at_ns =
            (matches!(g.desc.direction, 1 | -1) && on_ns > 0 && on_ns < len).then_some(t_k + on_ns);
    }
}

fn usable(d: &PwmCommand) -> bool {
    d.hz.is_finite()
        && d.hz > 0.0
        && (0.0..=1.0).contains(&d.duty)
        && d.phase.is_finite()
        && (0.0..1.0).contains(&d.phase)
        && direction_valid(d.direction)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing() -> PoppetTiming {
        PoppetTiming {
            open_delay_ns: 4_000_000,
            open_ramp_s: 2e-3,
            close_delay_ns: 2_000_000,
            close_ramp_s: 2e-3,
        }
    }

    /// The opening integral of one pulse of `t_on_ns`, by the exact trapezoids between kinks
    /// (sampled every 1 us: Kvout is piecewise linear with kinks on whole microseconds).
    fn pulse_integral_s(t_on_ns: i64) -> f64 {
        let mut p = Poppet::new(timing());
        p.edge(0, true, 0);
        p.edge(t_on_ns, false, 0);
        let mut sum = 0.0;
        let step = 1_000;
        let mut prev = p.opening_at(0);
        for i in 1..=20_000 {
            let t = i * step;
            p.advance(t);
            let k = p.opening_at(t);
            sum += 0.5 * (prev + k) * step as f64 * 1e-9;
            prev = k;
        }
        sum
    }

    #[test]
    fn the_opening_integral_is_the_spec_formula() {
        // spec 2.1: T_on >= 4 ms: T_on - 2 ms; 2 < T_on < 4 ms: (T_on - 2 ms)^2 / 2 ms; else 0
        for t_on_ms in [1.0, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 8.0] {
            let got = pulse_integral_s((t_on_ms * 1e6) as i64) * 1e3;
            let want = if t_on_ms >= 4.0 {
                t_on_ms - 2.0
            } else if t_on_ms > 2.0 {
                (t_on_ms - 2.0) * (t_on_ms - 2.0) / 2.0
            } else {
                0.0
            };
            assert!(
                (got - want).abs() < 1e-9,
                "T_on {t_on_ms} ms: {got} ms, want {want}"
            );
        }
    }

    #[test]
    fn a_pwm_period_places_its_edges_exactly() {
        let mut d = PwmDriver::default();
        let cmd = PwmCommand {
            duty: 0.4,
            hz: 33.0,
            direction: 1,
            phase: 0.0,
        };
        let mut edges = Vec::new();
        for tick in 0..70 {
            let t = tick * 1_000_000;
            d.tick(t, t + 1_000_000, 0, Some(&cmd), |v, t, on| {
                if v == 0 {
                    edges.push((t, on))
                }
            });
        }
        // period 0 starts at once, on for round(0.4 * 30303030) ns; period 1 at 30303030 ns
        assert_eq!(edges[0], (0, false));
        assert_eq!(edges[1], (0, true));
        assert_eq!(edges[2], (12_121_212, false));
        assert_eq!(edges[3], (30_303_030, true));
        assert_eq!(edges[4], (30_303_030 + 12_121_212, false));
        assert_eq!(edges[5], (60_606_061, true));
    }

    #[test]
    fn a_changed_descriptor_waits_for_the_boundary() {
        let mut d = PwmDriver::default();
        let a = PwmCommand {
            duty: 0.5,
            hz: 100.0,
            direction: 1,
            phase: 0.0,
        };
        let b = PwmCommand { duty: 0.2, ..a };
        let mut edges = Vec::new();
        for tick in 0..25 {
            let t = tick * 1_000_000;
            let c = if tick < 3 { a } else { b };
            d.tick(t, t + 1_000_000, 0, Some(&c), |v, t, on| {
                if v == 0 {
                    edges.push((t, on))
                }
            });
        }
        // period 0 (0-10 ms) keeps duty 0.5 although b arrived at 3 ms; period 1 has 0.2
        assert_eq!(
            edges,
            vec![
                (0, false),
                (0, true),
                (5_000_000, false),
                (10_000_000, true),
                (12_000_000, false),
                (20_000_000, true),
                (22_000_000, false)
            ]
        );
    }

    #[test]
    fn a_phase_delays_the_grid_and_a_new_phase_re_anchors_it() {
        let mut d = PwmDriver::default();
        let a = PwmCommand {
            duty: 0.5,
            hz: 100.0,
            direction: 1,
            phase: 0.25,
        };
        let b = PwmCommand { phase: 0.5, ..a };
        let mut edges = Vec::new();
        for tick in 0..30 {
            let t = tick * 1_000_000;
            let c = if tick < 3 { a } else { b };
            d.tick(t, t + 1_000_000, 0, Some(&c), |v, t, on| {
                if v == 0 {
                    edges.push((t, on))
                }
            });
        }
        // a: the first boundary a quarter period (2.5 ms) after the tick PWM mode is entered;
        // b (phase 0.5, received at 3 ms) waits for the boundary at 12.5 ms, where the grid
        // restarts half a period (5 ms) later with the valve off in between
        assert_eq!(
            edges,
            vec![
                (0, false),
                (2_500_000, true),
                (7_500_000, false),
                (12_500_000, false),
                (17_500_000, true),
                (22_500_000, false),
                (27_500_000, true)
            ]
        );
    }
}
