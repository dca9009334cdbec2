//! The sine of the table's grain, without libm: two sines a table pixel were the frame's largest
//! single cost (7 % of `vision generate`'s instructions under callgrind, 94 instructions a call).
//!
//! Cody-Waite reduction by π/2 in three parts, then the Taylor series of sine or cosine on
//! |r| ≤ π/4, carried far enough (to r¹⁷ and r¹⁸) that the truncation (below 1e-19) is far under
//! the rounding. The result is within 2.5e-16 of libm's (an ulp or two): scaled by the grain's
//! contrast (at most 0.3), the grain it sets differs from libm's by an ulp at most, which the
//! renderer's f32 radiance and 8-bit encoding absorb.

use std::f64::consts::FRAC_2_PI;

use crate::camera::gamma::ROUNDING;
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::F4;

/// π/2 in three parts: the first two with 32 significant bits, so that k times them is exact for
/// |k| < 2^21, the third the rest rounded.
const HALF_PI: [f64; 3] = [
    1.570_796_326_734_125_6,
    6.077_100_506_303_966e-11,
    2.022_266_248_795_950_6e-21,
];

/// Largest |a| that [`sine`] reduces itself (k = a·2/π stays below 2^21); beyond, libm's.
const REDUCED: f64 = 1e6;

/// Taylor coefficients of sin r = r + r³ (S[0] + r² (S[1] + ...)): −1/3!, 1/5!, ..., 1/17!.
const S: [f64; 8] = [
    -1.666_666_666_666_666_6e-1,
    8.333_333_333_333_333e-3,
    -1.984_126_984_126_984e-4,
    2.755_731_922_398_589_3e-6,
    -2.505_210_838_544_172e-8,
    1.605_904_383_682_161_3e-10,
    -7.647_163_731_819_816e-13,
    2.811_457_254_345_520_6e-15,
];

/// Taylor coefficients of cos r = 1 − r²/2 + r⁴ (C[0] + r² (C[1] + ...)): 1/4!, −1/6!, ..., −1/18!.
const C: [f64; 8] = [
    4.166_666_666_666_666_4e-2,
    -1.388_888_888_888_889e-3,
    2.480_158_730_158_73e-5,
    -2.755_731_922_398_589e-7,
    2.087_675_698_786_81e-9,
    -1.147_074_559_772_972_5e-11,
    4.779_477_332_387_385e-14,
    -1.561_920_696_858_622_5e-16,
];

/// sin a, within 2.5e-16 of libm's `sin` for |a| < 1e6 (libm's own beyond, and for NaN or ±∞).
#[inline(always)]
pub(super) fn sine(a: f64) -> f64 {
    // Beyond the reduced range, and for NaN (which fails every comparison), libm's.
    if a.abs() >= REDUCED || a.is_nan() {
        return a.sin();
    }
    // The nearest quadrant, up to the rounding of the product: off by one at most, where |r| just
    // passes π/4 and the series is still far more accurate than needed. Its number, below 2^21,
    // sits in the low bits of the shifted sum.
    let shifted = a * FRAC_2_PI + ROUNDING;
    let k = shifted - ROUNDING;
    // k·HALF_PI[0] and k·HALF_PI[1] are exact, and a − k·HALF_PI[0] is (the two are within a
    // factor of two of each other): r carries the roundings of the last two steps only.
    let r = ((a - k * HALF_PI[0]) - k * HALF_PI[1]) - k * HALF_PI[2];
    let r2 = r * r;
    let horner = |c: &[f64; 8]| c[..7].iter().rev().fold(c[7], |acc, &ci| acc * r2 + ci);
    match shifted.to_bits() & 3 {
        0 => r + r * r2 * horner(&S),
        1 => 1.0 - 0.5 * r2 + r2 * r2 * horner(&C),
        2 => -(r + r * r2 * horner(&S)),
        _ => -(1.0 - 0.5 * r2 + r2 * r2 * horner(&C)),
    }
}

/// [`sine`] of four arguments at once, lane by lane the same bits; `None` where a lane is beyond
/// the reduced range or NaN (the caller then takes the scalar path).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) fn sine_lanes(a: F4) -> Option<F4> {
    let avx2 = a.avx2();
    let within = a.lt(avx2.splat(REDUCED)).and((-a).lt(avx2.splat(REDUCED)));
    if within.bits() != 0b1111 {
        return None;
    }
    let shifted = a * FRAC_2_PI + ROUNDING;
    let k = shifted - ROUNDING;
    let r = ((a - k * HALF_PI[0]) - k * HALF_PI[1]) - k * HALF_PI[2];
    let r2 = r * r;
    let horner = |c: &[f64; 8]| {
        c[..7]
            .iter()
            .rev()
            .fold(avx2.splat(c[7]), |acc, &ci| acc * r2 + ci)
    };
    let sin = r + r * r2 * horner(&S);
    let cos = 1.0 - r2 * 0.5 + r2 * r2 * horner(&C);
    let quadrant = shifted.to_array().map(|x| x.to_bits() & 3);
    let bit = |b: u64| avx2.mask((0..4).fold(0, |m, l| m | (u32::from(quadrant[l] & b != 0) << l)));
    let value = F4::select(bit(1), cos, sin);
    Some(F4::select(bit(2), -value, value))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Within 2.5e-16 of libm over the grain's arguments (f s + φ up to a few thousand radians)
    /// and far beyond, at quadrant boundaries, and exactly libm's outside the reduced range.
    #[test]
    fn sine_agrees_with_libm() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst: f64 = 0.0;
        let check = |a: f64, worst: &mut f64| {
            let err = (sine(a) - a.sin()).abs();
            *worst = worst.max(err);
            assert!(err <= 2.5e-16, "sin {a}: {} against {}", sine(a), a.sin());
        };
        for i in 0..2_000_000u32 {
            let a = match i % 4 {
                0 => rng.random_range(-1.0..1.0),
                1 => rng.random_range(-3000.0..3000.0),
                2 => rng.random_range(-REDUCED..REDUCED),
                // Near a multiple of π/4, where the quadrant is decided.
                _ => {
                    let k = f64::from(rng.random_range(-4000..4000i32));
                    k * std::f64::consts::FRAC_PI_4 + rng.random_range(-1e-9..1e-9)
                }
            };
            check(a, &mut worst);
        }
        for a in [0.0, -0.0, 1e-300, -1e-300, 0.5, 1e5, -999_999.9] {
            check(a, &mut worst);
        }
        // Where the result is small the error stays absolute: near kπ the sine is ~1e-16 times k.
        assert!(worst > 0.0 && worst <= 2.5e-16, "{worst}");
        for a in [REDUCED, -REDUCED, 1e300, f64::INFINITY] {
            assert_eq!(sine(a).to_bits(), a.sin().to_bits(), "{a}");
        }
        assert!(sine(f64::NAN).is_nan());
    }

    /// Four at a time, the same bits, in every quadrant and at its boundaries; beyond the reduced
    /// range or for NaN the lanes decline.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sine_lanes_are_sine() {
        let Some(avx2) = pih_sim::lanes::Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for i in 0..500_000u32 {
            let a: [f64; 4] = std::array::from_fn(|_| match i % 3 {
                0 => rng.random_range(-3000.0..3000.0),
                1 => f64::from(rng.random_range(-40..40i32)) * std::f64::consts::FRAC_PI_4,
                _ => rng.random_range(-REDUCED..REDUCED) * 0.999_999,
            });
            // SAFETY (both calls): `Avx2::detect` found AVX2.
            let lanes = unsafe { sine_lanes(avx2.lanes(a)) }.expect("within the reduced range");
            let scalar = a.map(|x| sine(x).to_bits());
            assert_eq!(lanes.to_array().map(f64::to_bits), scalar, "{a:?}");
        }
        for bad in [REDUCED, -REDUCED, f64::NAN, f64::INFINITY] {
            assert!(unsafe { sine_lanes(avx2.lanes([0.5, bad, 1.0, 2.0])) }.is_none());
        }
    }

    /// The truncation of the series is far below the rounding: at r = π/4 the next terms are
    /// under 1e-19.
    #[test]
    fn the_series_is_carried_far_enough() {
        let r = std::f64::consts::FRAC_PI_4;
        let next_sin = r.powi(19) / (1..=19).map(f64::from).product::<f64>();
        let next_cos = r.powi(20) / (1..=20).map(f64::from).product::<f64>();
        assert!(
            next_sin < 1e-19 && next_cos < 1e-20,
            "{next_sin} {next_cos}"
        );
        // The coefficients are the reciprocal factorials.
        for (j, (&s, &c)) in S.iter().zip(&C).enumerate() {
            let n = 2 * j as u32 + 3;
            let fact = |m: u32| (1..=m).map(f64::from).product::<f64>();
            let sign = if j % 2 == 0 { -1.0 } else { 1.0 };
            assert!((s - sign / fact(n)).abs() <= 1e-16 * s.abs(), "S[{j}]");
            assert!((c + sign / fact(n + 1)).abs() <= 1e-16 * c.abs(), "C[{j}]");
        }
    }
}
