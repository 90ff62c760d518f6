//! One line on a Courant-1 characteristic grid (spec 000 sections 2.3 and 4).
//!
//! `N` reaches of `dx = a' h` between nodes `0..=N`; each node holds its pressure, the flow
//! arriving from the upstream reach (`q_up`), the flow leaving into the downstream reach
//! (`q_dn`) and a vapour cavity volume. The two flows differ only at a node holding a cavity
//! (the discrete vapour cavity model); elsewhere they are equal. Flow is positive from node 0
//! towards node `N`.
//!
//! Interior node `i` at `t + h`, from the old values of `i - 1` and `i + 1` (implicit friction
//! `R = r Q_new |Q_old|`, which keeps the update linear):
//!
//! ```text
//! C+ : p_i + B_up Q_i = C_P = p_(i-1) + B q_dn(i-1),   B_up = B + r_lam + r |q_dn(i-1)|
//! C- : p_i - B_dn Q_i = C_M = p_(i+1) - B q_up(i+1),   B_dn = B + r_lam + r |q_up(i+1)|
//! Q_i = (C_P - C_M) / (B_up + B_dn),   p_i = C_P - B_up Q_i
//! ```
//!
//! Where that `p_i` falls below the vapour pressure (or a cavity is open) the node is held at
//! `p_vap`, the two flows follow from their own characteristic, and the cavity volume
//! integrates their difference; it collapses when the volume returns to zero.
//!
//! Buffers are sized at construction and swapped after each step: stepping never allocates.

/// Friction of a line, per reach (spec 000 section 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachFriction {
    /// Laminar resistance per reach, `32 mu dx / (D^2 A)`, Pa s/m^3 (0: none).
    pub laminar_pa_s_m3: f64,
    /// Turbulent coefficient per reach, `f rho dx / (2 D A^2)`, Pa s^2/m^6 (0: none).
    pub turbulent_pa_s2_m6: f64,
}

impl ReachFriction {
    /// No friction.
    pub const NONE: ReachFriction = ReachFriction {
        laminar_pa_s_m3: 0.0,
        turbulent_pa_s2_m6: 0.0,
    };

    /// The impedance of a characteristic whose old flow is `q_m3_s`: `B + r_lam + r |Q|`.
    #[inline(always)]
    pub fn impedance(&self, b: f64, q_m3_s: f64) -> f64 {
        b + self.laminar_pa_s_m3 + self.turbulent_pa_s2_m6 * q_m3_s.abs()
    }
}

/// The characteristic arriving at an end node: `p + b Q = c` (C+, at node `N`) or
/// `p - b Q = c` (C-, at node 0), with `b` the impedance including friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Characteristic {
    /// The characteristic constant, Pa.
    pub c_pa: f64,
    /// Its impedance, Pa s/m^3.
    pub b_pa_s_m3: f64,
}

/// An end node's new state, as its boundary condition solved it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndState {
    /// Pressure, Pa.
    pub p_pa: f64,
    /// Flow arriving from upstream (the boundary's side at node 0), m^3/s.
    pub q_up_m3_s: f64,
    /// Flow leaving downstream (the boundary's side at node `N`), m^3/s.
    pub q_dn_m3_s: f64,
    /// Vapour cavity volume, m^3 (0: none).
    pub cavity_m3: f64,
}

impl EndState {
    /// A node without a cavity carrying `q_m3_s` at `p_pa`.
    #[inline(always)]
    pub fn flowing(p_pa: f64, q_m3_s: f64) -> Self {
        EndState {
            p_pa,
            q_up_m3_s: q_m3_s,
            q_dn_m3_s: q_m3_s,
            cavity_m3: 0.0,
        }
    }
}

/// Number of reaches and adjusted wave speed of a line: `N = round(L / (a h))`,
/// `a' = L / (N h)` (N may be 0: the caller rejects it).
pub fn plan_grid(length_m: f64, wave_speed_m_s: f64, h_s: f64) -> (usize, f64) {
    let n = (length_m / (wave_speed_m_s * h_s)).round();
    let n = if n.is_finite() && n > 0.0 {
        n as usize
    } else {
        0
    };
    let a = if n > 0 {
        length_m / (n as f64 * h_s)
    } else {
        wave_speed_m_s
    };
    (n, a)
}

/// One line's grid and state.
#[derive(Debug, Clone)]
pub struct Line {
    n: usize,
    length_m: f64,
    area_m2: f64,
    density_kg_m3: f64,
    b: f64,
    friction: ReachFriction,
    p_vap_pa: f64,
    p: Vec<f64>,
    q_up: Vec<f64>,
    q_dn: Vec<f64>,
    cavity: Vec<f64>,
    p_new: Vec<f64>,
    q_up_new: Vec<f64>,
    q_dn_new: Vec<f64>,
    cavity_new: Vec<f64>,
}

/// What a line is made of: its grid and its fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSpec {
    /// Number of reaches `N` (at least 1).
    pub reaches: usize,
    /// Length, m.
    pub length_m: f64,
    /// Inner diameter, m.
    pub diameter_m: f64,
    /// Fluid density, kg/m^3.
    pub density_kg_m3: f64,
    /// Wall friction per reach.
    pub friction: ReachFriction,
    /// Vapour pressure, Pa: no node falls below it (a cavity opens there).
    pub p_vap_pa: f64,
}

impl Line {
    /// The line of `spec` stepped at `h_s` (the impedance uses the adjusted wave speed
    /// `L / (N h)`), at rest at `p0_pa`.
    pub fn new(spec: &LineSpec, h_s: f64, p0_pa: f64) -> Self {
        let n = spec.reaches.max(1);
        let area_m2 = std::f64::consts::PI * 0.25 * spec.diameter_m * spec.diameter_m;
        let v = |x: f64| vec![x; n + 1];
        let mut l = Line {
            n,
            length_m: spec.length_m,
            area_m2,
            density_kg_m3: spec.density_kg_m3,
            b: 0.0,
            friction: spec.friction,
            p_vap_pa: spec.p_vap_pa,
            p: v(p0_pa),
            q_up: v(0.0),
            q_dn: v(0.0),
            cavity: v(0.0),
            p_new: v(p0_pa),
            q_up_new: v(0.0),
            q_dn_new: v(0.0),
            cavity_new: v(0.0),
        };
        l.set_step(h_s);
        l
    }

    /// Sets the step the grid runs at (the impedance follows the wave speed `L / (N h)`).
    pub fn set_step(&mut self, h_s: f64) {
        self.b = self.density_kg_m3 * self.wave_speed_m_s(h_s) / self.area_m2;
    }

    /// The wave speed the grid runs at a step `h_s`, `L / (N h)`, m/s.
    pub fn wave_speed_m_s(&self, h_s: f64) -> f64 {
        self.length_m / (self.n as f64 * h_s)
    }

    /// Number of reaches `N`.
    pub fn reaches(&self) -> usize {
        self.n
    }

    /// Cross-section, m^2.
    pub fn area_m2(&self) -> f64 {
        self.area_m2
    }

    /// Characteristic impedance `B = rho a' / A`, Pa s/m^3.
    pub fn impedance_pa_s_m3(&self) -> f64 {
        self.b
    }

    /// Node pressures, Pa (node 0 first).
    pub fn pressures_pa(&self) -> &[f64] {
        &self.p
    }

    /// Node flows towards node `N` (the downstream side of each node), m^3/s.
    pub fn flows_m3_s(&self) -> &[f64] {
        &self.q_dn
    }

    /// Whether any node holds a vapour cavity.
    pub fn has_cavity(&self) -> bool {
        self.cavity.iter().any(|&v| v > 0.0)
    }

    /// Uniform state: every node at `p_pa` carrying `q_m3_s`, no cavity.
    pub fn fill(&mut self, p_pa: f64, q_m3_s: f64) {
        for b in [&mut self.p, &mut self.p_new] {
            b.fill(p_pa);
        }
        for b in [
            &mut self.q_up,
            &mut self.q_dn,
            &mut self.q_up_new,
            &mut self.q_dn_new,
        ] {
            b.fill(q_m3_s);
        }
        self.cavity.fill(0.0);
        self.cavity_new.fill(0.0);
    }

    /// The C- characteristic reaching node 0 at `t + h` (from node 1 now).
    #[inline(always)]
    pub fn c_minus_at_start(&self) -> Characteristic {
        let q = self.q_up[1];
        Characteristic {
            c_pa: self.p[1] - self.b * q,
            b_pa_s_m3: self.friction.impedance(self.b, q),
        }
    }

    /// The C+ characteristic reaching node `N` at `t + h` (from node `N - 1` now).
    #[inline(always)]
    pub fn c_plus_at_end(&self) -> Characteristic {
        let q = self.q_dn[self.n - 1];
        Characteristic {
            c_pa: self.p[self.n - 1] + self.b * q,
            b_pa_s_m3: self.friction.impedance(self.b, q),
        }
    }

    /// The cavity volume at node 0 now, m^3.
    #[inline(always)]
    pub fn cavity_at_start_m3(&self) -> f64 {
        self.cavity[0]
    }

    /// The cavity volume at node `N` now, m^3.
    #[inline(always)]
    pub fn cavity_at_end_m3(&self) -> f64 {
        self.cavity[self.n]
    }

    /// The vapour pressure, Pa.
    pub fn vapour_pressure_pa(&self) -> f64 {
        self.p_vap_pa
    }

    /// Computes the interior nodes at `t + h` into the new buffers. Returns whether a node
    /// holds a cavity.
    #[inline]
    pub fn step_interior(&mut self, h_s: f64) -> bool {
        let (b, fr, pv) = (self.b, self.friction, self.p_vap_pa);
        let mut any = false;
        for i in 1..self.n {
            let (qa, qb) = (self.q_dn[i - 1], self.q_up[i + 1]);
            let (bup, bdn) = (fr.impedance(b, qa), fr.impedance(b, qb));
            let cp = self.p[i - 1] + b * qa;
            let cm = self.p[i + 1] - b * qb;
            let q = (cp - cm) / (bup + bdn);
            let p = cp - bup * q;
            let (mut qu, mut qd, mut vc, mut pn) = (q, q, 0.0, p);
            if p < pv || self.cavity[i] > 0.0 {
                let qu_c = (cp - pv) / bup;
                let qd_c = (pv - cm) / bdn;
                let v = self.cavity[i] + h_s * (qd_c - qu_c);
                if v > 0.0 {
                    (qu, qd, vc, pn) = (qu_c, qd_c, v, pv);
                    any = true;
                }
            }
            self.p_new[i] = pn;
            self.q_up_new[i] = qu;
            self.q_dn_new[i] = qd;
            self.cavity_new[i] = vc;
        }
        any
    }

    /// Sets node 0 at `t + h`.
    #[inline(always)]
    pub fn set_start(&mut self, s: EndState) {
        self.p_new[0] = s.p_pa;
        self.q_up_new[0] = s.q_up_m3_s;
        self.q_dn_new[0] = s.q_dn_m3_s;
        self.cavity_new[0] = s.cavity_m3;
    }

    /// Sets node `N` at `t + h`.
    #[inline(always)]
    pub fn set_end(&mut self, s: EndState) {
        let n = self.n;
        self.p_new[n] = s.p_pa;
        self.q_up_new[n] = s.q_up_m3_s;
        self.q_dn_new[n] = s.q_dn_m3_s;
        self.cavity_new[n] = s.cavity_m3;
    }

    /// Makes the new buffers the state (after the interior and both ends are set).
    #[inline(always)]
    pub fn commit(&mut self) {
        std::mem::swap(&mut self.p, &mut self.p_new);
        std::mem::swap(&mut self.q_up, &mut self.q_up_new);
        std::mem::swap(&mut self.q_dn, &mut self.q_dn_new);
        std::mem::swap(&mut self.cavity, &mut self.cavity_new);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reservoir at node 0, valve at node N closed at t = 0 from a steady flow (spec M1).
    fn joukowsky(u0: f64, steps: usize) -> (Line, Vec<f64>) {
        let h = 1e-5;
        let a = (1e9_f64 / 800.0).sqrt();
        let (n, _) = plan_grid(1.0, a, h);
        let spec = LineSpec {
            reaches: n,
            length_m: 1.0,
            diameter_m: 8e-3,
            density_kg_m3: 800.0,
            friction: ReachFriction::NONE,
            p_vap_pa: 0.0,
        };
        let mut l = Line::new(&spec, h, 5e6);
        let q0 = u0 * l.area_m2();
        l.fill(5e6, q0);
        let mut p_valve = Vec::new();
        for _ in 0..steps {
            l.step_interior(h);
            let cm = l.c_minus_at_start();
            l.set_start(EndState::flowing(5e6, (5e6 - cm.c_pa) / cm.b_pa_s_m3));
            let cp = l.c_plus_at_end();
            let end =
                super::super::boundary::end_with_outflow(cp, 0.0, l.cavity_at_end_m3(), 0.0, h);
            l.set_end(end);
            l.commit();
            p_valve.push(l.pressures_pa()[n]);
        }
        (l, p_valve)
    }

    #[test]
    fn grid_plan_matches_the_spec_table() {
        let a = (1e9_f64 / 800.0).sqrt();
        for (len, n_spec, adj_pct) in [
            (0.1, 9, -0.62),
            (0.5, 45, -0.62),
            (1.0, 89, 0.50),
            (2.0, 179, -0.06),
        ] {
            let (n, a2) = plan_grid(len, a, 1e-5);
            assert_eq!(n, n_spec, "L = {len}");
            assert!(((a2 / a - 1.0) * 100.0 - adj_pct).abs() < 0.01, "L = {len}");
        }
    }

    #[test]
    fn instantaneous_closure_gives_the_joukowsky_square_wave() {
        let (l, p) = joukowsky(2.0, 800);
        let a2 = l.wave_speed_m_s(1e-5);
        let dp = 800.0 * a2 * 2.0;
        assert!((dp - 1.7978e6).abs() / 1.7978e6 < 1e-4, "{dp}");
        let n = l.reaches();
        // surge for 2N steps, then the expansion for 2N steps
        for (k, &pk) in p.iter().enumerate() {
            let phase = (k / (2 * n)) % 2;
            let want = if phase == 0 { 5e6 + dp } else { 5e6 - dp };
            assert!((pk - want).abs() <= 1e-9 * 5e6, "step {k}: {pk} vs {want}");
        }
    }

    #[test]
    fn expansion_below_vapour_pressure_opens_a_cavity() {
        // 5 MPa reservoir, 5.9 m/s: the expansion phase would reach -0.3 MPa
        let (l, p) = joukowsky(5.9, 2 * 89 + 5);
        assert!(p.iter().all(|&x| x >= 0.0));
        assert!(l.has_cavity());
    }
}
