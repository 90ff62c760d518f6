//! Orifice flow: the regularised signed square root shared by both models.

/// Regularised signed square root of a pressure drop, in sqrt(Pa).
///
/// `flow_sqrt(dp) = dp / (dp^2 + p_tr^2)^(1/4)`: equal to `sign(dp) * sqrt(|dp|)` for
/// `|dp| >> p_tr`, linear through zero (the laminar region, slope `1/sqrt(p_tr)`), so the
/// derivative stays finite at `dp = 0` and a reversed pressure drop gives a reversed flow.
///
/// Computed as `dp * sqrt(q) / q` with `q = sqrt(dp^2 + p_tr^2)`: two square roots and a
/// division, all correctly rounded in IEEE 754 (never `powf`), so the result is the same bits
/// on every conforming machine. This order lets the second root and the division run in
/// parallel, which shortens the reference model's critical path by about a sixth.
#[inline(always)]
pub fn flow_sqrt(dp_pa: f64, p_tr_pa: f64) -> f64 {
    let q = (dp_pa * dp_pa + p_tr_pa * p_tr_pa).sqrt();
    (dp_pa / q) * q.sqrt()
}

/// Derivative of [`flow_sqrt`] with respect to the pressure drop, in 1/sqrt(Pa).
///
/// `d/dx [x (x^2+p^2)^(-1/4)] = (x^2/2 + p^2) / (x^2 + p^2)^(5/4)`.
#[inline(always)]
pub fn flow_sqrt_slope(dp_pa: f64, p_tr_pa: f64) -> f64 {
    let s = dp_pa * dp_pa + p_tr_pa * p_tr_pa;
    let q = s.sqrt().sqrt(); // s^(1/4)
    (0.5 * dp_pa * dp_pa + p_tr_pa * p_tr_pa) / (s * q)
}

/// [`flow_sqrt`] and [`flow_sqrt_slope`] together, sharing the two square roots: the value
/// has the same bits as [`flow_sqrt`].
#[inline(always)]
pub fn flow_sqrt_and_slope(dp_pa: f64, p_tr_pa: f64) -> (f64, f64) {
    let s = dp_pa * dp_pa + p_tr_pa * p_tr_pa;
    let q = s.sqrt();
    let r = q.sqrt();
    (
        (dp_pa / q) * r,
        (0.5 * dp_pa * dp_pa + p_tr_pa * p_tr_pa) / (s * r),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_signed_root_far_from_zero() {
        for dp in [1e6_f64, 3.5e6, 7e6] {
            let exact = dp.sqrt();
            assert!((flow_sqrt(dp, 1e4) - exact).abs() / exact < 1e-4);
            assert!((flow_sqrt(-dp, 1e4) + exact).abs() / exact < 1e-4);
        }
    }

    #[test]
    fn linear_and_odd_through_zero() {
        assert_eq!(flow_sqrt(0.0, 1e4), 0.0);
        let slope0 = flow_sqrt(1e-3, 1e4) / 1e-3;
        assert!(
            (slope0 - 1e-2).abs() < 1e-8,
            "slope at zero is 1/sqrt(p_tr)"
        );
        assert_eq!(flow_sqrt(-1234.5, 1e4), -flow_sqrt(1234.5, 1e4));
    }

    #[test]
    fn value_and_slope_together_match_the_separate_functions() {
        for dp in [-5e6, -1e4, -10.0, 0.0, 50.0, 2e4, 6e6] {
            let (v, s) = flow_sqrt_and_slope(dp, 1e4);
            assert_eq!(v.to_bits(), flow_sqrt(dp, 1e4).to_bits());
            let sl = flow_sqrt_slope(dp, 1e4);
            assert!((s - sl).abs() <= 1e-15 * sl, "dp={dp}: {s} vs {sl}");
        }
    }

    #[test]
    fn slope_matches_finite_difference() {
        for dp in [-5e6, -1e4, -10.0, 0.0, 50.0, 2e4, 6e6] {
            let h = 1e-3 * (1.0 + f64::abs(dp));
            let fd = (flow_sqrt(dp + h, 1e4) - flow_sqrt(dp - h, 1e4)) / (2.0 * h);
            let an = flow_sqrt_slope(dp, 1e4);
            assert!(
                (fd - an).abs() <= 1e-6 * an.abs() + 1e-12,
                "dp={dp}: {fd} vs {an}"
            );
        }
    }
}
