//! A small deterministic, counter-based random source for sensor noise.
//!
//! `gaussian(key, tick)` is a pure function: SplitMix64 mixes the key and the tick, the
//! Marsaglia polar method turns pairs of uniforms into a standard normal deviate, and the
//! logarithm it needs is computed here with IEEE-exact operations only (`+ - * /`, `sqrt` and
//! bit manipulation), never the platform's libm. So the same key and tick give the same bits
//! on every conforming machine, whatever was evaluated before.

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
#[inline]
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform deviate in [-1, 1) from 53 random bits.
#[inline]
fn symmetric_unit(x: u64) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 52) as f64; // 2^-52: 53 bits onto [0, 2)
    (x >> 11) as f64 * SCALE - 1.0
}

/// Natural logarithm of a positive, finite, normal `x`, without libm.
///
/// `x = m 2^e` with `m` in [sqrt(2)/2, sqrt(2)); `ln m = 2 atanh(f)`, `f = (m-1)/(m+1)`,
/// `|f| <= 0.1716`, summed as a series to `f^27` (truncation below 1e-22). Relative error a few
/// ulp. Returns NaN for anything else (zero, negative, subnormal, infinite, NaN).
pub fn ln_positive(x: f64) -> f64 {
    if !(x.is_normal() && x > 0.0) {
        return f64::NAN;
    }
    // ln 2 split as in fdlibm: LN2_HI has 21 trailing zero bits, so `e * LN2_HI` is exact.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-01
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
    const SQRT2: f64 = std::f64::consts::SQRT_2;
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT2 {
        m *= 0.5;
        e += 1;
    }
    let f = (m - 1.0) / (m + 1.0);
    let f2 = f * f;
    // sum_{k=0}^{13} f2^k / (2k+1), Horner from the top.
    let mut s = 0.0;
    let mut k = 13i32;
    while k >= 0 {
        s = s * f2 + 1.0 / (2 * k + 1) as f64;
        k -= 1;
    }
    let ef = e as f64;
    (ef * LN2_HI) + (2.0 * f * s + ef * LN2_LO)
}

/// Rejection tries of the polar method before giving up (then 0): the chance of needing more
/// than 64 is `(1 - pi/4)^64`, below 1e-42.
const POLAR_TRIES: u64 = 64;

/// A standard normal deviate (mean 0, standard deviation 1), a pure function of `key` and
/// `tick`: the same arguments give the same bits on every IEEE 754 machine.
pub fn gaussian(key: u64, tick: u64) -> f64 {
    let base = splitmix64(key ^ splitmix64(tick));
    let mut i = 0;
    while i < POLAR_TRIES {
        let u = symmetric_unit(splitmix64(base.wrapping_add(2 * i)));
        let v = symmetric_unit(splitmix64(base.wrapping_add(2 * i + 1)));
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            return u * (-2.0 * ln_positive(s) / s).sqrt();
        }
        i += 1;
    }
    0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_std_within_a_few_ulp() {
        let mut x = 1e-30_f64;
        while x < 1e30 {
            let a = ln_positive(x);
            let b = x.ln();
            let tol = 4.0 * f64::EPSILON * b.abs().max(1.0);
            assert!((a - b).abs() <= tol, "ln({x}) = {a}, std {b}");
            x *= 1.37;
        }
        for x in [
            1.0,
            0.5,
            2.0,
            std::f64::consts::SQRT_2,
            0.999_999,
            1.000_001,
        ] {
            assert!((ln_positive(x) - x.ln()).abs() <= 2.0 * f64::EPSILON, "{x}");
        }
        assert_eq!(ln_positive(1.0), 0.0);
        assert!(ln_positive(0.0).is_nan());
        assert!(ln_positive(-1.0).is_nan());
        assert!(ln_positive(f64::NAN).is_nan());
    }

    #[test]
    fn gaussian_is_standard_normal_and_pure() {
        let n = 200_000u64;
        let (mut sum, mut sum2, mut beyond2) = (0.0, 0.0, 0u64);
        for t in 0..n {
            let z = gaussian(42, t);
            assert_eq!(z.to_bits(), gaussian(42, t).to_bits());
            sum += z;
            sum2 += z * z;
            if z.abs() > 2.0 {
                beyond2 += 1;
            }
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        // P(|z| > 2) = 4.55 %
        let frac = beyond2 as f64 / n as f64;
        assert!((frac - 0.0455).abs() < 0.003, "tail {frac}");
        assert_ne!(gaussian(42, 7).to_bits(), gaussian(43, 7).to_bits());
    }
}
