//! The state vector of one actuator's ODE, assembled from its parts, and the fixed-step
//! integrators that step it whole.
//!
//! Each part owns a fixed slice of [`StateVec`] and gives the derivatives of that slice: the
//! stiff hydraulics the chamber pressures ([`PH`], [`PR`]), the mechanics the piston velocity
//! and position ([`VA`], [`XA`]). A part reads the other parts' slices where they couple (the
//! hydraulics read `Va` and `Xa` for the piston flow and the chamber volumes; the mechanics
//! take the hydraulic force the hydraulics compute from the pressures). The valve stage's
//! current lag is linear with a held input, so it is propagated exactly in closed form
//! instead (its outputs at the RK stage times are exact) and stays outside the vector.

/// Length of the state vector.
pub const STATE_LEN: usize = 4;

/// The state of one actuator's ODE.
pub type StateVec = [f64; STATE_LEN];

/// Head-end pressure PH, Pa (hydraulics).
pub const PH: usize = 0;
/// Rod-end pressure PR, Pa (hydraulics).
pub const PR: usize = 1;
/// Piston velocity Va, m/s (mechanics).
pub const VA: usize = 2;
/// Piston position Xa, m (mechanics).
pub const XA: usize = 3;

/// `s + h d`, element-wise.
#[inline(always)]
pub fn axpy(s: &StateVec, h: f64, d: &StateVec) -> StateVec {
    std::array::from_fn(|i| s[i] + h * d[i])
}

/// The classic RK4 combination `s + h/6 (k1 + 2 k2 + 2 k3 + k4)`, element-wise.
#[inline(always)]
pub fn rk4_combine(
    s: &StateVec,
    h: f64,
    k1: &StateVec,
    k2: &StateVec,
    k3: &StateVec,
    k4: &StateVec,
) -> StateVec {
    let h6 = h / 6.0;
    std::array::from_fn(|i| s[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}
