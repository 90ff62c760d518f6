//! Boundary conditions at the line ends (spec 000 section 2.4): the valve lands, the chambers
//! and the supply.
//!
//! Every open land is one scalar equation at the line end. With the characteristic of the
//! service line `p_0 = C_M + B Q` and that of the line the land draws from (the supply line's
//! `p_v = C_P,s - B_s Q`, or the return at `PL` with `B_s = 0`), the land's orifice law
//! `Q = Fn flow_sqrt(p_v - p_0)` becomes
//!
//! ```text
//! Q = Fn flow_sqrt(D - B_t Q),   D = C_P,s - C_M,   B_t = B + B_s
//! ```
//!
//! whose right-hand side falls monotonically with `Q`: one root, between 0 and `D / B_t`.
//! [`land_flow`] starts from the closed form of the pure square root,
//! `Q = 2 Fn^2 D / (Fn^2 B_t + sqrt(Fn^4 B_t^2 + 4 Fn^2 |D|))` (either sign, no cancellation),
//! and polishes it on `flow_sqrt` (laminar region included) with a bracketed Newton of a fixed
//! iteration count: the same bits every time.

use super::super::orifice::{flow_sqrt, flow_sqrt_slope};
use super::grid::{Characteristic, EndState};

/// Newton iterations of the land root (fixed, for determinism; from the closed-form start the
/// residual is at round-off after two).
pub const LAND_NEWTON_ITERATIONS: usize = 4;

/// The flow `Q` of a land of flow number `fnum >= 0` that solves
/// `Q = fnum flow_sqrt(d_pa - bt Q)`, m^3/s (positive from the source to the line).
#[inline]
pub fn land_flow(fnum: f64, d_pa: f64, bt_pa_s_m3: f64, p_tr_pa: f64) -> f64 {
    if fnum <= 0.0 {
        return 0.0;
    }
    if bt_pa_s_m3 <= 0.0 {
        return fnum * flow_sqrt(d_pa, p_tr_pa);
    }
    let f2 = fnum * fnum;
    let f2b = f2 * bt_pa_s_m3;
    let mut q = 2.0 * f2 * d_pa / (f2b + (f2b * f2b + 4.0 * f2 * d_pa.abs()).sqrt());
    let edge = d_pa / bt_pa_s_m3;
    let (mut lo, mut hi) = if edge >= 0.0 {
        (0.0, edge)
    } else {
        (edge, 0.0)
    };
    for _ in 0..LAND_NEWTON_ITERATIONS {
        let x = d_pa - bt_pa_s_m3 * q;
        let g = q - fnum * flow_sqrt(x, p_tr_pa);
        if g > 0.0 {
            hi = q;
        } else {
            lo = q;
        }
        let dg = 1.0 + fnum * bt_pa_s_m3 * flow_sqrt_slope(x, p_tr_pa);
        let next = q - g / dg;
        q = if next >= lo && next <= hi {
            next
        } else {
            0.5 * (lo + hi)
        };
    }
    q
}

/// Node 0 of a line fed with a known inflow `q_in_m3_s` (the valve side): `p = C_M + b Q`, or
/// held at `p_vap` with a cavity while the line draws more than arrives.
#[inline(always)]
pub fn start_with_inflow(
    cm: Characteristic,
    q_in_m3_s: f64,
    cavity_m3: f64,
    p_vap_pa: f64,
    h_s: f64,
) -> EndState {
    let p = cm.c_pa + cm.b_pa_s_m3 * q_in_m3_s;
    if p < p_vap_pa || cavity_m3 > 0.0 {
        let q_line = (p_vap_pa - cm.c_pa) / cm.b_pa_s_m3;
        let v = cavity_m3 + h_s * (q_line - q_in_m3_s);
        if v > 0.0 {
            return EndState {
                p_pa: p_vap_pa,
                q_up_m3_s: q_in_m3_s,
                q_dn_m3_s: q_line,
                cavity_m3: v,
            };
        }
    }
    EndState::flowing(p, q_in_m3_s)
}

/// Node `N` of a line drained by a known outflow `q_out_m3_s`: `p = C_P - b Q`, or held at
/// `p_vap` with a cavity while more leaves than arrives.
#[inline(always)]
pub fn end_with_outflow(
    cp: Characteristic,
    q_out_m3_s: f64,
    cavity_m3: f64,
    p_vap_pa: f64,
    h_s: f64,
) -> EndState {
    let p = cp.c_pa - cp.b_pa_s_m3 * q_out_m3_s;
    if p < p_vap_pa || cavity_m3 > 0.0 {
        let q_line = (cp.c_pa - p_vap_pa) / cp.b_pa_s_m3;
        let v = cavity_m3 + h_s * (q_out_m3_s - q_line);
        if v > 0.0 {
            return EndState {
                p_pa: p_vap_pa,
                q_up_m3_s: q_line,
                q_dn_m3_s: q_out_m3_s,
                cavity_m3: v,
            };
        }
    }
    EndState::flowing(p, q_out_m3_s)
}

/// What a service port's land draws from: the supply line's valve end (its C+
/// characteristic), or the return at a fixed pressure (`b = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Source {
    /// The source's characteristic: `p_v = c - b Q` for a flow `Q` it delivers.
    pub side: Characteristic,
}

/// Node 0 of a service line behind a land of flow number `fnum >= 0` (0: closed) to `src`.
/// Returns the node's state and the flow the land takes from the source, m^3/s.
#[inline]
pub fn service_port(
    fnum: f64,
    src: Source,
    cm: Characteristic,
    cavity_m3: f64,
    p_vap_pa: f64,
    p_tr_pa: f64,
    h_s: f64,
) -> (EndState, f64) {
    let (c_s, b_s) = (src.side.c_pa, src.side.b_pa_s_m3);
    let q = land_flow(fnum, c_s - cm.c_pa, b_s + cm.b_pa_s_m3, p_tr_pa);
    let p = cm.c_pa + cm.b_pa_s_m3 * q;
    if p < p_vap_pa || cavity_m3 > 0.0 {
        // the node is held at p_vap: the land sees p_vap, the line its own characteristic
        let qv = land_flow(fnum, c_s - p_vap_pa, b_s, p_tr_pa);
        let q_line = (p_vap_pa - cm.c_pa) / cm.b_pa_s_m3;
        let v = cavity_m3 + h_s * (q_line - qv);
        if v > 0.0 {
            let s = EndState {
                p_pa: p_vap_pa,
                q_up_m3_s: qv,
                q_dn_m3_s: q_line,
                cavity_m3: v,
            };
            return (s, qv);
        }
    }
    (EndState::flowing(p, q), q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn land_root_solves_its_equation_for_both_signs() {
        for (f, d, bt) in [
            (4.45e-8, 5.4e6, 4.578e10),
            (8.9e-8, 5.4e6, 6.366e10),
            (4.45e-8, -3.0e6, 4.578e10),
            (4.45e-8, 2.0e3, 4.578e10),
            (1e-9, 1.0e6, 1e12),
        ] {
            let q = land_flow(f, d, bt, 1e4);
            let r = q - f * flow_sqrt(d - bt * q, 1e4);
            assert!(
                r.abs() <= 1e-12 * q.abs().max(1e-12),
                "{f} {d} {bt}: {q} r {r}"
            );
            assert!(q * d >= 0.0);
        }
        assert_eq!(land_flow(0.0, 1e6, 1e10, 1e4), 0.0);
    }

    #[test]
    fn cavity_opens_and_collapses_at_a_closed_start() {
        let cm = Characteristic {
            c_pa: -1e6,
            b_pa_s_m3: 1e10,
        };
        let s = start_with_inflow(cm, 0.0, 0.0, 0.0, 1e-5);
        assert_eq!(s.p_pa, 0.0);
        assert!(s.cavity_m3 > 0.0);
        // the line pushes back: the cavity shrinks and closes
        let back = Characteristic {
            c_pa: 2e6,
            b_pa_s_m3: 1e10,
        };
        let s2 = start_with_inflow(back, 0.0, s.cavity_m3, 0.0, 1e-5);
        assert_eq!(s2.cavity_m3, 0.0);
        assert_eq!(s2.p_pa, 2e6);
    }
}
