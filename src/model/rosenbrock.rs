//! The linearly implicit Rosenbrock method `ros4` (Hairer and Wanner's L-stable ROS4
//! coefficient set: four stages, three right-hand sides, order 4) and the 4x4 linear algebra
//! it needs, for the stiff reference model ([`super::reference`]).
//!
//! Why this method: the stiff model's fast modes are the pressure relaxation through the
//! valve orifice when a chamber is dead-headed (an eigenvalue near `-Kb/V * Fn/sqrt(p_tr)`,
//! about `-2e5 1/s` at a stop on gt-fuel: RK4's stability limit is about 32 us there) and the
//! liquid spring against the piston mass (an oscillation of 7-15 krad/s, which any accurate
//! solution has to resolve anyway). A linearly implicit method with the exact (analytic)
//! Jacobian is stable for the first at any step (L-stable: `R(inf) = 0`, so a dead-headed
//! chamber relaxes instead of ringing) and fourth order for the second, with no Newton
//! iteration: every step costs exactly one Jacobian, one factorisation of the 4x4 matrix
//! (its structure reduces it to a 2x2, [`Lu4`]), three right-hand sides and four solves, whatever the state. That
//! fixed cost per step is what makes the worst case per tick bounded (an exponential
//! integrator would need a 4x4 matrix exponential per step, several times dearer).
//!
//! The transformed form (Hairer and Wanner, Solving ODEs II, section IV.7), for
//! `y' = f(t, y)` with Jacobian `J` and time derivative `f_t` at the step's start:
//!
//! ```text
//! (1/(gamma h) I - J) u_i = f(t + alpha_i h, y + sum_j a_ij u_j) + sum_j (c_ij / h) u_j
//!                           + d_i h f_t
//! y(t + h) = y + sum_i b_i u_i
//! ```
//!
//! The fourth stage reuses the third's right-hand side (`a_4j = a_3j`, `alpha_4 = alpha_3`).
//! Everything is plain IEEE arithmetic in a fixed order: the same inputs give the same bits.

use super::ode::{StateVec, STATE_LEN};

/// One dense 4x4 matrix, row major.
pub type Mat4 = [[f64; STATE_LEN]; STATE_LEN];

/// The diagonal coefficient `gamma` (the root of the L-stability condition).
pub const GAMMA: f64 = 0.572_816_062_482_134_9;
/// Stage times `alpha_i` over the step.
pub const ALPHA: [f64; 4] = [
    0.0,
    1.145_632_124_964_269_8,
    0.655_214_977_162_467,
    0.655_214_977_162_467,
];
/// `a_21`.
pub const A21: f64 = 2.0;
/// `a_31` (and `a_41`).
pub const A31: f64 = 1.867_948_146_655_978_6;
/// `a_32` (and `a_42`).
pub const A32: f64 = 0.234_445_568_140_91;
/// `c_21`.
pub const C21: f64 = -7.137_649_921_358_899;
/// `c_31`.
pub const C31: f64 = 2.580_923_530_693_599_6;
/// `c_32`.
pub const C32: f64 = 0.651_629_865_327_705_4;
/// `c_41`.
pub const C41: f64 = -2.137_115_287_755_276;
/// `c_42`.
pub const C42: f64 = -0.321_469_529_725_735_8;
/// `c_43`.
pub const C43: f64 = -0.694_966_054_449_038_4;
/// Weights `b_i` of the solution.
pub const B: [f64; 4] = [
    2.255_566_231_026_840_7,
    0.287_055_059_579_841_4,
    0.435_311_967_147_278_2,
    1.093_507_652_998_849_2,
];
/// Weights of the embedded third-order solution `y + sum_i bhat_i u_i` minus those of the
/// solution: `e_i = b_i - bhat_i`, so the error estimate of a step is `sum_i e_i u_i`.
///
/// The four third-order conditions on the weights are dependent here (stages 3 and 4 share
/// their time and their right-hand side), so the third-order weights form a line through
/// `b`; the point with `bhat_4 = 0` (the estimate does without the last solve) is Hairer
/// and Wanner's choice, derived again from the order conditions of the coefficients above:
/// `bhat = [1.974022, 0.214289, 0.327099, 0]`. Its stability function at infinity is
/// -0.55 (the solution's 0), so a fast mode the step does not follow shows in the estimate.
pub const E: [f64; 4] = [
    0.281_544_085_250_908_35,
    0.072_765_641_871_368_58,
    0.108_212_910_655_720_08,
    1.093_507_652_998_849_2,
];
/// Time-derivative coefficients `d_i`.
pub const D: [f64; 4] = [
    0.572_816_062_482_134_9,
    -1.769_177_077_710_921_7,
    0.759_293_945_002_12,
    -0.104_894_626_207_866_7,
];

/// `(1/(gamma h)) I - J` for the actuator's Jacobian, factorised: the velocity row has no
/// position term (`J[2][3] = 0`) and the position row only a velocity term
/// (`J[3] = [0, 0, J[3][2], 0]`), so the velocity and the position are eliminated in closed
/// form and the pressures solved as a 2x2 Schur complement. Three divisions (independent of
/// each other) per factorisation, thirteen multiply-adds per solve. The pivots `g - J[2][2]`
/// and `g` are positive (`g = 1/(gamma h) > 0`, `J[2][2] = -B/M <= 0`) and the Schur complement
/// is `g I` minus the linearised chamber and piston coupling, whose eigenvalues lie in the
/// closed left half-plane (plus the small volume terms), so it is far from singular.
#[derive(Debug, Clone, Copy)]
pub struct Lu4 {
    /// `1 / (g - J[2][2])`, `1 / g`.
    a: f64,
    b: f64,
    /// `b J[3][2]`.
    bj32: f64,
    /// `a J[2][0]`, `a J[2][1]`.
    aj20: f64,
    aj21: f64,
    /// Right-hand side weights of the reduced rows: `r_i + p_i r3 + q_i r2`.
    p: [f64; 2],
    q: [f64; 2],
    /// Inverse of the 2x2 Schur complement, row major.
    s_inv: [[f64; 2]; 2],
}

impl Lu4 {
    /// Factorises `g I - j` (`j[2][3]`, `j[3][0]`, `j[3][1]`, `j[3][3]` must be zero).
    #[inline(always)]
    pub fn new(g: f64, j: &Mat4) -> Self {
        debug_assert!(j[2][3] == 0.0 && j[3][0] == 0.0 && j[3][1] == 0.0 && j[3][3] == 0.0);
        let a = 1.0 / (g - j[2][2]);
        let b = 1.0 / g;
        let bj32 = b * j[3][2];
        let (aj20, aj21) = (a * j[2][0], a * j[2][1]);
        // u3 = b r3 + bj32 u2, u2 = a r2 + aj20 u0 + aj21 u1: into the pressure rows
        let c = [j[0][2] + j[0][3] * bj32, j[1][2] + j[1][3] * bj32];
        let s00 = g - j[0][0] - c[0] * aj20;
        let s01 = -j[0][1] - c[0] * aj21;
        let s10 = -j[1][0] - c[1] * aj20;
        let s11 = g - j[1][1] - c[1] * aj21;
        let inv_det = 1.0 / (s00 * s11 - s01 * s10);
        Lu4 {
            a,
            b,
            bj32,
            aj20,
            aj21,
            p: [j[0][3] * b, j[1][3] * b],
            q: [c[0] * a, c[1] * a],
            s_inv: [
                [s11 * inv_det, -s01 * inv_det],
                [-s10 * inv_det, s00 * inv_det],
            ],
        }
    }

    /// Solves `(g I - J) u = r`.
    #[inline(always)]
    pub fn solve(&self, r: &StateVec) -> StateVec {
        let r0 = r[0] + self.p[0] * r[3] + self.q[0] * r[2];
        let r1 = r[1] + self.p[1] * r[3] + self.q[1] * r[2];
        let u0 = self.s_inv[0][0] * r0 + self.s_inv[0][1] * r1;
        let u1 = self.s_inv[1][0] * r0 + self.s_inv[1][1] * r1;
        let u2 = self.a * r[2] + self.aj20 * u0 + self.aj21 * u1;
        let u3 = self.b * r[3] + self.bj32 * u2;
        [u0, u1, u2, u3]
    }
}

/// `a + sum_i w_i v_i`, element-wise, for the stage combinations.
#[inline(always)]
pub fn comb<const N: usize>(a: &StateVec, w: [f64; N], v: [&StateVec; N]) -> StateVec {
    std::array::from_fn(|i| {
        let mut x = a[i];
        for k in 0..N {
            x += w[k] * v[k][i];
        }
        x
    })
}

/// One `ros4` step of `h` from `y`, for a system given by `eval(alpha, y) -> f` (the right-
/// hand side at the step's start plus `alpha h`), with the Jacobian `j` and the time
/// derivative `ft` at the step's start and `f0 = eval(0, y)` already computed. Returns the
/// new state and the error estimate (the solution minus the embedded third-order one,
/// [`E`]).
#[inline(always)]
pub fn step(
    y: &StateVec,
    h: f64,
    f0: &StateVec,
    j: &Mat4,
    ft: &StateVec,
    mut eval: impl FnMut(f64, &StateVec) -> StateVec,
) -> (StateVec, StateVec) {
    let lu = Lu4::new(1.0 / (GAMMA * h), j);
    let inv_h = 1.0 / h;
    let u1 = lu.solve(&comb(f0, [D[0] * h], [ft]));
    let f2 = eval(ALPHA[1], &comb(y, [A21], [&u1]));
    let u2 = lu.solve(&comb(&f2, [C21 * inv_h, D[1] * h], [&u1, ft]));
    let f3 = eval(ALPHA[2], &comb(y, [A31, A32], [&u1, &u2]));
    let u3 = lu.solve(&comb(
        &f3,
        [C31 * inv_h, C32 * inv_h, D[2] * h],
        [&u1, &u2, ft],
    ));
    let u4 = lu.solve(&comb(
        &f3,
        [C41 * inv_h, C42 * inv_h, C43 * inv_h, D[3] * h],
        [&u1, &u2, &u3, ft],
    ));
    let zero = [0.0; STATE_LEN];
    (
        comb(y, B, [&u1, &u2, &u3, &u4]),
        comb(&zero, E, [&u1, &u2, &u3, &u4]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scalar problem in slot 0 (the others zero): `y' = lambda (y - cos t) - sin t`, exact
    /// `cos t` from `y(0) = 1`, stiff for large `-lambda`, non-autonomous.
    fn run(lambda: f64, h: f64, n: usize) -> f64 {
        let mut y = [1.0, 0.0, 0.0, 0.0];
        let mut j = [[0.0; 4]; 4];
        j[0][0] = lambda;
        for k in 0..n {
            let t = k as f64 * h;
            let f = |a: f64, s: &StateVec| {
                let tt = t + a * h;
                [lambda * (s[0] - tt.cos()) - tt.sin(), 0.0, 0.0, 0.0]
            };
            let f0 = f(0.0, &y);
            let ft = [lambda * t.sin() - t.cos(), 0.0, 0.0, 0.0];
            y = step(&y, h, &f0, &j, &ft, f).0;
        }
        y[0]
    }

    #[test]
    fn fourth_order_on_a_non_autonomous_problem() {
        let t_end = 1.0;
        let err = |n: usize| (run(-2.0, t_end / n as f64, n) - t_end.cos()).abs();
        let (e1, e2) = (err(20), err(40));
        let order = (e1 / e2).log2();
        assert!(order > 3.7 && order < 4.5, "order {order} ({e1:e}, {e2:e})");
    }

    /// The error estimate of one step of `h` from `cos 0` on the problem of [`run`], against
    /// the step's true error.
    fn one_step_estimate(lambda: f64, h: f64) -> (f64, f64) {
        let mut j = [[0.0; 4]; 4];
        j[0][0] = lambda;
        let f = |a: f64, s: &StateVec| {
            let tt = a * h;
            [lambda * (s[0] - tt.cos()) - tt.sin(), 0.0, 0.0, 0.0]
        };
        let y = [1.0, 0.0, 0.0, 0.0];
        let (y1, e) = step(&y, h, &f(0.0, &y), &j, &[-1.0, 0.0, 0.0, 0.0], f);
        (e[0], y1[0] - h.cos())
    }

    #[test]
    fn the_error_estimate_is_that_of_a_third_order_solution() {
        // a third-order embedded solution: its local error, the estimate, falls as h^4, and
        // it bounds the fourth-order solution's true error
        let (e1, t1) = one_step_estimate(-2.0, 0.1);
        let (e2, t2) = one_step_estimate(-2.0, 0.05);
        let order = (e1 / e2).abs().log2();
        assert!(
            order > 3.7 && order < 4.4,
            "estimate order {order} ({e1:e}, {e2:e})"
        );
        assert!(
            e1.abs() > t1.abs() && e2.abs() > t2.abs(),
            "{e1:e} {t1:e} {e2:e} {t2:e}"
        );
    }

    #[test]
    fn l_stable_a_very_stiff_mode_is_damped_in_one_step() {
        // y' = lambda y from 1: R(lambda h) -> 0 as lambda h -> -inf
        let mut j = [[0.0; 4]; 4];
        j[1][1] = -1e9;
        let y = [0.0, 1.0, 0.0, 0.0];
        let f = |_: f64, s: &StateVec| [0.0, -1e9 * s[1], 0.0, 0.0];
        let y1 = step(&y, 1e-3, &f(0.0, &y), &j, &[0.0; 4], f).0;
        assert!(y1[1].abs() < 1e-5, "R = {}", y1[1]);
    }

    #[test]
    fn lu_solves_a_coupled_system() {
        let j = [
            [-3.0, 1.0, -2.0, 0.5],
            [0.2, -4.0, 1.0, 0.1],
            [1.0, -0.5, -1.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let g = 2.5;
        let r = [1.0, -2.0, 0.5, 3.0];
        let u = Lu4::new(g, &j).solve(&r);
        for row in 0..4 {
            let mut back = g * u[row];
            for c in 0..4 {
                back -= j[row][c] * u[c];
            }
            assert!(
                (back - r[row]).abs() < 1e-12,
                "row {row}: {back} vs {}",
                r[row]
            );
        }
    }
}
