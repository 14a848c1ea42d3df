//! Powers for the step-size controllers, exp(a·ln x) from short series.
//! libm's `pow` is correctly rounded and cost about 50 ns a call, a sixth of
//! an explicit step; a step-size factor needs nine digits, not the last
//! bit. Plain arithmetic, so every platform gets the same steps.

use std::f64::consts::{LN_2, SQRT_2};

/// x^a for x ≥ 0 (0 for x = 0 or below the normal range when a > 0).
pub fn power(x: f64, a: f64) -> f64 {
    exp(a * ln(x))
}

/// x^a · z^b, as the PI controllers need it, with one exponential.
pub fn power2(x: f64, a: f64, z: f64, b: f64) -> f64 {
    exp(a * ln(x) + b * ln(z))
}

/// Natural logarithm, to a few rounding errors for normal positive x;
/// −∞ for 0 and subnormals, NaN for NaN and negative x.
fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x < f64::MIN_POSITIVE {
        return f64::NEG_INFINITY;
    }
    if x == f64::INFINITY {
        return x;
    }
    let bits = x.to_bits();
    let mut exponent = ((bits >> 52) & 0x7ff) as i64 - 1023;
    // Mantissa in [1, 2), then moved to [√½, √2) so the series converges fast.
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT_2 {
        m *= 0.5;
        exponent += 1;
    }
    // ln m = 2·atanh(s) with s = (m − 1)/(m + 1), |s| ≤ 0.172; the series
    // to s¹³ in pairs (Estrin), so the terms do not wait on each other.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let s4 = s2 * s2;
    let low = (2.0 + s2 * (2.0 / 3.0)) + s4 * (2.0 / 5.0 + s2 * (2.0 / 7.0));
    let high = (2.0 / 9.0 + s2 * (2.0 / 11.0)) + s4 * (2.0 / 13.0);
    exponent as f64 * LN_2 + s * (low + s4 * s4 * high)
}

/// 1/n! for n = 0..=11.
const INVERSE_FACTORIAL: [f64; 12] = {
    let mut c = [1.0; 12];
    let mut n = 1;
    while n < 12 {
        c[n] = c[n - 1] / n as f64;
        n += 1;
    }
    c
};

/// Exponential, to a few rounding errors; 0 below −708, ∞ above 709.
fn exp(y: f64) -> f64 {
    if y.is_nan() {
        return y;
    }
    if y < -708.0 {
        return 0.0;
    }
    if y > 709.0 {
        return f64::INFINITY;
    }
    // k = round(y/ln 2) by the 1.5·2^52 trick (round half to even).
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let k = (y * std::f64::consts::LOG2_E + SHIFTER) - SHIFTER;
    let r = y - k * LN_2;
    // Taylor series of e^r for |r| ≤ ln2/2 to degree 11 (remainder below
    // 3e-16), in pairs (Estrin).
    const C: [f64; 12] = INVERSE_FACTORIAL;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let low = (1.0 + r) + r2 * (C[2] + r * C[3]) + r4 * ((C[4] + r * C[5]) + r2 * (C[6] + r * C[7]));
    let high = (C[8] + r * C[9]) + r2 * (C[10] + r * C[11]);
    (low + r8 * high) * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm_pow_over_the_range_the_controllers_use() {
        let mut worst: f64 = 0.0;
        for i in 0..=4000 {
            // x from 1e-20 to 1e20, irregularly spaced.
            let x = libm::pow(10.0, -20.0 + 40.0 * f64::from(i) / 4000.0) * (1.0 + 0.37 * f64::from(i % 7) / 7.0);
            for a in [0.2, 0.17, 0.04, 0.25, -0.04, 1.0 / 3.0] {
                let expected = libm::pow(x, a);
                worst = worst.max(((power(x, a) - expected) / expected).abs());
            }
        }
        assert!(worst < 1e-12, "largest relative deviation {worst:e}");
        assert!((power2(3e-3, 0.17, 2e-2, -0.04) - libm::pow(3e-3, 0.17) / libm::pow(2e-2, 0.04)).abs() < 1e-13);
    }

    #[test]
    fn edge_values() {
        assert_eq!(power(0.0, 0.2), 0.0);
        assert_eq!(power(1e-310, 0.2), 0.0);
        assert_eq!(power(1.0, 0.2), 1.0);
        assert!(power(f64::NAN, 0.2).is_nan());
        assert_eq!(power(f64::INFINITY, 0.2), f64::INFINITY);
        assert_eq!(exp(-800.0), 0.0);
    }
}
