//! The load-time small-signal check of spec section 5: the reference model linearised about
//! rest at mid-stroke (null spool, `P1 = P2 = (Ps + Pr)/2`, the tanh friction by its slope at
//! zero relative velocity `Fc*slope + dv`, the linkage loop closed), and the eigenvalues of its
//! 8x8 Jacobian.
//!
//! The Jacobian is taken by central differences of [`super::reference::Rhs::eval`] (the same
//! code the model steps, so the check cannot drift from the model); the eigenvalues by
//! balancing, reduction to Hessenberg form and the shifted (Francis double-shift) QR
//! iteration, written here for the fixed size 8. Run once per load, never in a tick.
//!
//! Two uses: an eigenvalue with a positive real part means the linkage would oscillate (the
//! report names the frequency it would ring at); and the reference step is validated against
//! the stiffest eigenvalues (the integrator's amplification factor `|R(h lambda)| <= 1` for
//! every decaying mode).

use super::reference::{Rhs, State, N, P1, P2};
use super::RudderParams;
use crate::model::{Integrator, Params};

/// Growth rates below this count as zero, 1/s (e-folding in more than 11 days).
pub const GROWTH_FLOOR_PER_S: f64 = 1e-6;

/// One eigenvalue, 1/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Eigen {
    /// Real part, 1/s.
    pub re: f64,
    /// Imaginary part, rad/s.
    pub im: f64,
}

impl Eigen {
    /// The frequency `|im| / 2 pi`, Hz.
    pub fn hz(&self) -> f64 {
        self.im.abs() / std::f64::consts::TAU
    }
}

/// The result of the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stability {
    /// The eigenvalues, sorted by decreasing real part.
    pub eigenvalues: [Eigen; N],
}

impl Stability {
    /// The eigenvalue with the largest real part.
    pub fn least_stable(&self) -> Eigen {
        self.eigenvalues[0]
    }

    /// Whether no eigenvalue has a positive real part. A real part below
    /// [`GROWTH_FLOOR_PER_S`] counts as zero (the free integrator of the spool test mode,
    /// whose difference quotient is a rounding residue of about 1e-13 1/s).
    pub fn is_stable(&self) -> bool {
        self.least_stable().re <= GROWTH_FLOOR_PER_S
    }

    /// The largest `|R(h lambda)|` of the integrator over the decaying modes at step `h_s`
    /// (above 1: that mode grows numerically).
    pub fn worst_amplification(&self, integrator: Integrator, h_s: f64) -> (f64, Eigen) {
        let mut worst = (0.0, Eigen::default());
        for e in self.eigenvalues.iter().filter(|e| e.re < 0.0) {
            let g = amplification(integrator, h_s * e.re, h_s * e.im);
            if g > worst.0 {
                worst = (g, *e);
            }
        }
        worst
    }
}

/// `|R(z)|` for `z = x + jy`: `1 + z` (Euler) or `1 + z + z^2/2 + z^3/6 + z^4/24` (RK4).
fn amplification(integrator: Integrator, x: f64, y: f64) -> f64 {
    let mul = |(a, b): (f64, f64), (c, d): (f64, f64)| (a * c - b * d, a * d + b * c);
    match integrator {
        Integrator::Euler => ((1.0 + x).powi(2) + y * y).sqrt(),
        // ros4 is refused at load for the rudder (config): RK4's bound if asked by hand
        Integrator::Rk4 | Integrator::Ros4 => {
            let z = (x, y);
            let z2 = mul(z, z);
            let z3 = mul(z2, z);
            let z4 = mul(z3, z);
            let re = 1.0 + x + z2.0 / 2.0 + z3.0 / 6.0 + z4.0 / 24.0;
            let im = y + z2.1 / 2.0 + z3.1 / 6.0 + z4.1 / 24.0;
            (re * re + im * im).sqrt()
        }
    }
}

/// The Jacobian of the reference model about rest at mid-stroke, `J[i][j] = d f_i / d s_j`.
pub fn jacobian(p: &Params, r: &RudderParams) -> [[f64; N]; N] {
    let rhs = Rhs::new(p, r);
    let mid = 0.5 * (p.supply_pa + p.return_pa);
    let mut s0: State = [0.0; N];
    s0[P1] = mid;
    s0[P2] = mid;
    let mut j = [[0.0; N]; N];
    for k in 0..N {
        let h = if k == P1 || k == P2 { 1.0 } else { 1e-9 };
        let (mut sp, mut sm) = (s0, s0);
        sp[k] += h;
        sm[k] -= h;
        let (fp, fm) = (rhs.eval(&sp).0, rhs.eval(&sm).0);
        for i in 0..N {
            j[i][k] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    j
}

/// Linearises the reference model of `p` / `r` about rest and computes its eigenvalues
/// (`None`: the QR iteration did not converge, which a finite Jacobian does not cause).
pub fn check(p: &Params, r: &RudderParams) -> Option<Stability> {
    let mut ev = eigenvalues(jacobian(p, r))?;
    ev.sort_by(|a, b| b.re.total_cmp(&a.re));
    Some(Stability { eigenvalues: ev })
}

/// The eigenvalues of a real 8x8 matrix (`None` if the iteration does not converge).
pub fn eigenvalues(mut a: [[f64; N]; N]) -> Option<[Eigen; N]> {
    balance(&mut a);
    hessenberg(&mut a);
    hqr(&mut a)
}

/// Diagonal similarity scaling by powers of 2 so rows and columns have comparable norms.
// row i and column i are scaled together: one index walks both
#[allow(clippy::needless_range_loop)]
fn balance(a: &mut [[f64; N]; N]) {
    const RADIX: f64 = 2.0;
    let mut done = false;
    while !done {
        done = true;
        for i in 0..N {
            let (mut c, mut r) = (0.0, 0.0);
            for j in (0..N).filter(|&j| j != i) {
                c += a[j][i].abs();
                r += a[i][j].abs();
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            while c < r / RADIX {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            while c > r * RADIX {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                for j in 0..N {
                    a[i][j] /= f;
                    a[j][i] *= f;
                }
            }
        }
    }
}

/// Reduction to upper Hessenberg form by stabilised elimination; zeroes below the
/// subdiagonal.
// row i is updated from row m of the same matrix: indices, not two borrows
#[allow(clippy::needless_range_loop)]
fn hessenberg(a: &mut [[f64; N]; N]) {
    for m in 1..N - 1 {
        let mut x: f64 = 0.0;
        let mut piv = m;
        for (j, row) in a.iter().enumerate().skip(m) {
            if row[m - 1].abs() > x.abs() {
                x = row[m - 1];
                piv = j;
            }
        }
        if piv != m {
            a.swap(piv, m);
            for row in a.iter_mut() {
                row.swap(piv, m);
            }
        }
        if x == 0.0 {
            continue;
        }
        for i in m + 1..N {
            let y = a[i][m - 1] / x;
            if y == 0.0 {
                continue;
            }
            a[i][m - 1] = 0.0;
            for j in m..N {
                a[i][j] -= y * a[m][j];
            }
            for row in a.iter_mut() {
                row[m] += y * row[i];
            }
        }
    }
    for (i, row) in a.iter_mut().enumerate() {
        for x in row.iter_mut().take(i.saturating_sub(1)) {
            *x = 0.0;
        }
    }
}

fn sign(a: f64, b: f64) -> f64 {
    if b >= 0.0 {
        a.abs()
    } else {
        -a.abs()
    }
}

/// Eigenvalues of an upper Hessenberg matrix by the Francis double-shift QR iteration.
#[allow(clippy::needless_range_loop)]
fn hqr(a: &mut [[f64; N]; N]) -> Option<[Eigen; N]> {
    let mut out = [Eigen::default(); N];
    let mut anorm = 0.0;
    for i in 0..N {
        for j in i.saturating_sub(1)..N {
            anorm += a[i][j].abs();
        }
    }
    let mut nn = N as isize - 1;
    let mut t = 0.0;
    while nn >= 0 {
        let n = nn as usize;
        let mut its = 0;
        loop {
            let mut l = n;
            while l >= 1 {
                let mut s = a[l - 1][l - 1].abs() + a[l][l].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[l][l - 1].abs() + s == s {
                    a[l][l - 1] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = a[n][n];
            if l == n {
                out[n] = Eigen { re: x + t, im: 0.0 };
                nn -= 1;
                break;
            }
            let mut y = a[n - 1][n - 1];
            let mut w = a[n][n - 1] * a[n - 1][n];
            if l == n - 1 {
                let p = 0.5 * (y - x);
                let q = p * p + w;
                let z = q.abs().sqrt();
                x += t;
                if q >= 0.0 {
                    let z = p + sign(z, p);
                    out[n - 1] = Eigen { re: x + z, im: 0.0 };
                    out[n] = Eigen {
                        re: if z != 0.0 { x - w / z } else { x + z },
                        im: 0.0,
                    };
                } else {
                    out[n - 1] = Eigen { re: x + p, im: -z };
                    out[n] = Eigen { re: x + p, im: z };
                }
                nn -= 2;
                break;
            }
            if its == 60 {
                return None;
            }
            if its == 10 || its == 20 {
                t += x;
                for i in 0..=n {
                    a[i][i] -= x;
                }
                let s = a[n][n - 1].abs() + a[n - 1][n - 2].abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            qr_step(a, l, n, x, y, w);
        }
    }
    Some(out)
}

/// One double-shift QR sweep on the active block `l..=n` with shifts from `x`, `y`, `w`.
#[allow(clippy::needless_range_loop)]
fn qr_step(a: &mut [[f64; N]; N], l: usize, n: usize, x: f64, y: f64, w: f64) {
    let (mut p, mut q, mut r);
    let mut m = n - 2;
    loop {
        let z = a[m][m];
        let rr = x - z;
        let ss = y - z;
        p = (rr * ss - w) / a[m + 1][m] + a[m][m + 1];
        q = a[m + 1][m + 1] - z - rr - ss;
        r = a[m + 2][m + 1];
        let s = p.abs() + q.abs() + r.abs();
        p /= s;
        q /= s;
        r /= s;
        if m == l {
            break;
        }
        let u = a[m][m - 1].abs() * (q.abs() + r.abs());
        let v = p.abs() * (a[m - 1][m - 1].abs() + z.abs() + a[m + 1][m + 1].abs());
        if u + v == v {
            break;
        }
        m -= 1;
    }
    for i in m + 2..=n {
        a[i][i - 2] = 0.0;
        if i != m + 2 {
            a[i][i - 3] = 0.0;
        }
    }
    let mut xx = 0.0;
    for k in m..n {
        if k != m {
            p = a[k][k - 1];
            q = a[k + 1][k - 1];
            r = if k != n - 1 { a[k + 2][k - 1] } else { 0.0 };
            xx = p.abs() + q.abs() + r.abs();
            if xx != 0.0 {
                p /= xx;
                q /= xx;
                r /= xx;
            }
        }
        let s = sign((p * p + q * q + r * r).sqrt(), p);
        if s == 0.0 {
            continue;
        }
        if k == m {
            if l != m {
                a[k][k - 1] = -a[k][k - 1];
            }
        } else {
            a[k][k - 1] = -s * xx;
        }
        p += s;
        let (x1, y1, z1) = (p / s, q / s, r / s);
        q /= p;
        r /= p;
        for j in k..=n {
            let mut pp = a[k][j] + q * a[k + 1][j];
            if k != n - 1 {
                pp += r * a[k + 2][j];
                a[k + 2][j] -= pp * z1;
            }
            a[k + 1][j] -= pp * y1;
            a[k][j] -= pp * x1;
        }
        let mmin = if n < k + 3 { n } else { k + 3 };
        for i in l..=mmin {
            let mut pp = x1 * a[i][k] + y1 * a[i][k + 1];
            if k != n - 1 {
                pp += z1 * a[i][k + 2];
                a[i][k + 2] -= pp * r;
            }
            a[i][k + 1] -= pp * q;
            a[i][k] -= pp;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_known_matrix() {
        // block diagonal: rotations (+-j w, shifted) and reals, then mixed by a permutation
        // and a similarity with an upper triangular matrix of ones
        let mut d = [[0.0; N]; N];
        let blocks = [(-1.0, 3.0), (0.5, 40.0), (-1e5, 0.0), (-7.0, 0.0)];
        let mut i = 0;
        for (re, im) in blocks {
            if im != 0.0 {
                d[i][i] = re;
                d[i + 1][i + 1] = re;
                d[i][i + 1] = im;
                d[i + 1][i] = -im;
                i += 2;
            } else {
                d[i][i] = re;
                d[i + 1][i + 1] = re * 0.5;
                i += 2;
            }
        }
        // T = I + strictly upper ones; T^-1 is I - e_{i,i+1} pattern: compute A = T D T^-1
        let mut t = [[0.0; N]; N];
        let mut ti = [[0.0; N]; N];
        for r in 0..N {
            t[r][r] = 1.0;
            ti[r][r] = 1.0;
            if r + 1 < N {
                t[r][r + 1] = 1.0;
            }
        }
        // inverse of I + N (N nilpotent shift) is sum (-N)^k
        for (r, row) in ti.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate().skip(r + 1) {
                *x = if (c - r).is_multiple_of(2) { 1.0 } else { -1.0 };
            }
        }
        let mul = |a: &[[f64; N]; N], b: &[[f64; N]; N]| {
            let mut o = [[0.0; N]; N];
            for r in 0..N {
                for c in 0..N {
                    o[r][c] = (0..N).map(|k| a[r][k] * b[k][c]).sum();
                }
            }
            o
        };
        let a = mul(&mul(&t, &d), &ti);
        let mut ev = eigenvalues(a).expect("converges");
        ev.sort_by(|a, b| b.re.total_cmp(&a.re).then(a.im.total_cmp(&b.im)));
        let want = [
            (0.5, -40.0),
            (0.5, 40.0),
            (-1.0, -3.0),
            (-1.0, 3.0),
            (-3.5, 0.0),
            (-7.0, 0.0),
            (-5e4, 0.0),
            (-1e5, 0.0),
        ];
        for (e, (re, im)) in ev.iter().zip(want) {
            assert!(
                (e.re - re).abs() < 1e-6 * (1.0 + re.abs())
                    && (e.im - im).abs() < 1e-6 * (1.0 + im.abs()),
                "{e:?} vs {re} {im}; all {ev:?}"
            );
        }
    }

    #[test]
    fn rk4_amplification_limits() {
        // real axis: |R| = 1 at z = -2.785
        assert!(amplification(Integrator::Rk4, -2.7, 0.0) < 1.0);
        assert!(amplification(Integrator::Rk4, -2.9, 0.0) > 1.0);
        assert!(amplification(Integrator::Euler, -1.9, 0.0) < 1.0);
        assert!(amplification(Integrator::Euler, -0.01, 0.5) > 1.0);
    }
}
