//! The colour camera's 8-bit encoding of linear intensity (gamma 2.2, noise, rounding), exact
//! and cheap: a table approximation of the power decides every byte it can decide for certain,
//! and the exact expression the rest.

#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::Avx2;

/// `x^(1/2.2)` for x in [2^-60, 1] to within 3e-9, from tables: 2^(−e/2.2) for the binary
/// exponent −e, and m^(1/2.2) for the mantissa m in [1, 2] at 4096 steps, interpolated linearly
/// (whose error is at most h²/8 · max |f''| < 2e-9 with h = 2^-12).
pub(super) struct Gamma {
    by_exponent: [f64; 61],
    /// Fixed sizes, so that the indices (an exponent checked to be at most 60, twelve bits of
    /// mantissa and one more) need no bounds checks.
    by_mantissa: Box<[f64; MANTISSA_STEPS + 1]>,
}

/// Leading mantissa bits that index [`Gamma`]'s table (the others interpolate).
const GAMMA_BITS: u32 = 12;

/// Steps of the mantissa table.
const MANTISSA_STEPS: usize = 1 << GAMMA_BITS;

impl Gamma {
    /// The tables (a few thousand powers).
    pub(super) fn new() -> Self {
        let a = 1.0 / 2.2;
        let steps = MANTISSA_STEPS as f64;
        Self {
            by_exponent: std::array::from_fn(|e| 2f64.powf(-(e as f64) * a)),
            by_mantissa: Box::new(std::array::from_fn(|i| (1.0 + i as f64 / steps).powf(a))),
        }
    }

    /// The approximation, or `None` outside [2^-60, 1] (NaN, negative, tiny or above 1).
    #[inline]
    fn approx(&self, x: f64) -> Option<f64> {
        let bits = x.to_bits();
        // The sign bit sits above the exponent, so a negative x fails the subtraction.
        let e = 1023u64.checked_sub(bits >> 52)?;
        if e > 60 || (e == 0 && x != 1.0) {
            return None;
        }
        let frac = bits & ((1u64 << 52) - 1);
        let i = (frac >> (52 - GAMMA_BITS)) as usize;
        // Below 2^40, so the signed conversion (one instruction) is exact.
        let low = (frac & ((1u64 << (52 - GAMMA_BITS)) - 1)) as i64;
        let rest = low as f64 / (1u64 << (52 - GAMMA_BITS)) as f64;
        let lo = self.by_mantissa[i];
        let hi = self.by_mantissa[i + 1];
        Some(self.by_exponent[e as usize] * (lo + (hi - lo) * rest))
    }
}

/// The 8-bit value of linear intensity `lin` (in [0, 1]) after gamma 2.2 and `noise` (in 8-bit
/// steps): exactly `(lin.powf(1.0 / 2.2) * 255.0 + noise).round().clamp(0.0, 255.0) as u8`.
fn encode(gamma: &Gamma, lin: f64, noise: f64) -> u8 {
    // The table is within 3e-9 of `powf` (itself within an ulp of the true power), 1e-6 once
    // scaled to 255. Rounding depends only on which two half-integers a value lies between, so
    // where the cheap value is more than 1e-3 from a half-integer its byte is the exact one;
    // elsewhere (about one value in 500) and outside the table the exact expression decides.
    if let Some(p) = gamma.approx(lin) {
        let cheap = p * 255.0 + noise;
        let r = near_integer(cheap);
        if (cheap - r).abs() < 0.499 {
            // The cast saturates: the clamp to [0, 255] is its own.
            return r as u8;
        }
    }
    (lin.powf(1.0 / 2.2) * 255.0 + noise)
        .round()
        .clamp(0.0, 255.0) as u8
}

/// [`encode`] of each `lin[k]` with `noise[k]` into `out[k]` (the three slices of one length):
/// four at a time where the processor has AVX2, the tables read by gathers and the exact
/// expression left to the few values the table cannot decide; the same bytes either way.
pub(super) fn encode_all(gamma: &Gamma, lin: &[f64], noise: &[f64], out: &mut [u8]) {
    let n = out.len().min(lin.len()).min(noise.len());
    let (lin, noise, out) = (&lin[..n], &noise[..n], &mut out[..n]);
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = Avx2::detect() {
        // SAFETY: `Avx2::detect` found AVX2.
        return unsafe { encode_all_avx2(avx2, gamma, lin, noise, out) };
    }
    for ((o, &x), &e) in out.iter_mut().zip(lin).zip(noise) {
        *o = encode(gamma, x, e);
    }
}

/// [`encode_all`] compiled for AVX2: [`Gamma::approx`] and [`encode`]'s rounding test, lane by
/// lane their operations in their order, so each decided byte is the scalar one.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn encode_all_avx2(_: Avx2, gamma: &Gamma, lin: &[f64], noise: &[f64], out: &mut [u8]) {
    use std::arch::x86_64::{
        _CMP_GE_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _mm_cvtsi128_si32, _mm_packs_epi32, _mm_packus_epi16,
        _mm256_add_pd, _mm256_and_pd, _mm256_and_si256, _mm256_andnot_pd, _mm256_castpd_si256,
        _mm256_castsi256_pd, _mm256_cmp_pd, _mm256_cvtpd_epi32, _mm256_div_pd, _mm256_i64gather_pd,
        _mm256_loadu_pd, _mm256_max_pd, _mm256_min_pd, _mm256_movemask_pd, _mm256_mul_pd,
        _mm256_or_si256, _mm256_set1_epi64x, _mm256_set1_pd, _mm256_setzero_pd, _mm256_srli_epi64,
        _mm256_sub_epi64, _mm256_sub_pd,
    };
    const INTERPOLATED: u32 = 52 - GAMMA_BITS;
    // 2^52 as bits: or-ed into an integer below 2^52 it makes 2^52 plus that integer, exactly.
    const TWO_52: i64 = 0x4330_0000_0000_0000;
    let by_exponent = gamma.by_exponent.as_ptr();
    let by_mantissa = gamma.by_mantissa.as_ptr();
    let fours = out
        .chunks_exact_mut(4)
        .zip(lin.chunks_exact(4).zip(noise.chunks_exact(4)));
    for (out, (lin, noise)) in fours {
        // SAFETY (the block): `lin` and `noise` hold four values each; every gathered index is an
        // exponent in [0, 60] or a mantissa step in [0, 4095] (plus one), or zero in a lane that
        // the range test refused: all within the tables.
        let (bytes, decided) = unsafe {
            let x = _mm256_loadu_pd(lin.as_ptr());
            let shake = _mm256_loadu_pd(noise.as_ptr());
            // `approx`'s domain, [2^-60, 1]; NaN fails both comparisons.
            let inside = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(x, _mm256_set1_pd(2f64.powi(-60))),
                _mm256_cmp_pd::<_CMP_LE_OQ>(x, _mm256_set1_pd(1.0)),
            );
            let keep = _mm256_castpd_si256(inside);
            let bits = _mm256_castpd_si256(x);
            let exponent = _mm256_and_si256(
                _mm256_sub_epi64(_mm256_set1_epi64x(1023), _mm256_srli_epi64::<52>(bits)),
                keep,
            );
            let frac = _mm256_and_si256(bits, _mm256_set1_epi64x((1 << 52) - 1));
            let step = _mm256_and_si256(_mm256_srli_epi64::<{ INTERPOLATED as i32 }>(frac), keep);
            let low = _mm256_and_si256(frac, _mm256_set1_epi64x((1 << INTERPOLATED) - 1));
            let two_52 = _mm256_set1_pd(f64::from_bits(TWO_52 as u64));
            let low = _mm256_sub_pd(
                _mm256_castsi256_pd(_mm256_or_si256(low, _mm256_set1_epi64x(TWO_52))),
                two_52,
            );
            let rest = _mm256_div_pd(low, _mm256_set1_pd((1u64 << INTERPOLATED) as f64));
            let lo = _mm256_i64gather_pd::<8>(by_mantissa, step);
            let hi = _mm256_i64gather_pd::<8>(by_mantissa.add(1), step);
            let scale = _mm256_i64gather_pd::<8>(by_exponent, exponent);
            let p = _mm256_mul_pd(
                scale,
                _mm256_add_pd(lo, _mm256_mul_pd(_mm256_sub_pd(hi, lo), rest)),
            );
            let cheap = _mm256_add_pd(_mm256_mul_pd(p, _mm256_set1_pd(255.0)), shake);
            let rounding = _mm256_set1_pd(ROUNDING);
            let r = _mm256_sub_pd(_mm256_add_pd(cheap, rounding), rounding);
            let off = _mm256_andnot_pd(_mm256_set1_pd(-0.0), _mm256_sub_pd(cheap, r));
            let decided = _mm256_and_pd(
                inside,
                _mm256_cmp_pd::<_CMP_LT_OQ>(off, _mm256_set1_pd(0.499)),
            );
            // A decided r is a whole number: clamped, its conversion is exact and `as u8`'s.
            let clamped =
                _mm256_min_pd(_mm256_max_pd(r, _mm256_setzero_pd()), _mm256_set1_pd(255.0));
            // Four whole numbers in [0, 255]: the two packs keep them as they are.
            let words = _mm256_cvtpd_epi32(clamped);
            let bytes = _mm_packus_epi16(_mm_packs_epi32(words, words), words);
            (
                (_mm_cvtsi128_si32(bytes) as u32).to_le_bytes(),
                _mm256_movemask_pd(decided),
            )
        };
        if decided == 0b1111 {
            out.copy_from_slice(&bytes);
        } else {
            for l in 0..4 {
                out[l] = if decided & (1 << l) != 0 {
                    bytes[l]
                } else {
                    encode(gamma, lin[l], noise[l])
                };
            }
        }
    }
    let full = out.len() / 4 * 4;
    for k in full..out.len() {
        out[k] = encode(gamma, lin[k], noise[k]);
    }
}

/// 1.5 · 2^52. Added to an |x| < 2^51, it leaves in the sum (whose ulp is 1) x rounded to the
/// nearest integer, ties to even, in the low bits of the mantissa; subtracted again, it leaves
/// that integer exactly.
pub(in crate::camera) const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// An integer near `x`: its nearest (ties to even) for |x| < 2^51, x itself where x is a larger
/// integer, within 2 of x otherwise; NaN for NaN. Any integer within 0.499 of x is x's nearest,
/// so [`encode`] needs no more, and is spared both the libm call that `f64::round` is on x86-64's
/// baseline (no SSE4.1) and the range checks of a saturating integer cast.
#[inline]
fn near_integer(x: f64) -> f64 {
    (x + ROUNDING) - ROUNDING
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn exact(lin: f64, noise: f64) -> u8 {
        (lin.powf(1.0 / 2.2) * 255.0 + noise)
            .round()
            .clamp(0.0, 255.0) as u8
    }

    #[test]
    fn near_integer_is_an_integer_within_half_of_its_argument() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for i in 0..1_000_000u32 {
            let x = match i % 3 {
                0 => rng.random_range(-300.0..300.0),
                1 => f64::from(rng.random_range(-300..300i32)) + 0.5 * f64::from(i % 2),
                _ => rng.random_range(-1e15..1e15),
            };
            let r = near_integer(x);
            assert_eq!(r, r.trunc(), "{x}");
            assert!((x - r).abs() <= 0.5, "{x} {r}");
            if (x - x.round()).abs() < 0.499 {
                assert_eq!(r, x.round(), "{x}");
            }
        }
        for x in [
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            2f64.powi(60) + 2048.0,
        ] {
            assert_eq!(near_integer(x), x, "{x}");
        }
        assert!(near_integer(f64::NAN).is_nan());
    }

    /// Four at a time gives [`encode`]'s bytes, inside the table's domain and outside it (zero,
    /// negative, above one, NaN), at rounding boundaries, and for lengths that leave a tail.
    #[test]
    fn encode_all_gives_encodes_bytes() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let gamma = Gamma::new();
        let odd = [
            0.0,
            -0.0,
            1.0,
            -1e-3,
            1.0 + 1e-15,
            2.0,
            f64::NAN,
            f64::INFINITY,
            2f64.powi(-60),
            2f64.powi(-61),
            1e-300,
        ];
        for round in 0..400 {
            let n = 1000 + round % 7;
            let lin: Vec<f64> = (0..n)
                .map(|i| match i % 5 {
                    0 => odd[rng.random_range(0..odd.len())],
                    1 => rng.random_range(0.0..1e-3),
                    _ => rng.random_range(0.0..=1.0),
                })
                .collect();
            let noise: Vec<f64> = lin
                .iter()
                .enumerate()
                .map(|(i, &x)| match i % 3 {
                    0 => {
                        let k = f64::from(rng.random_range(-2..258i32)) + 0.5;
                        let hair =
                            [0.0, 1e-12, -1e-12, 1e-4, -1e-4, 1.1e-3][rng.random_range(0..6)];
                        k - x.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + hair
                    }
                    1 if round % 50 == 0 => f64::NAN,
                    _ => rng.random_range(-6.0..6.0),
                })
                .collect();
            let mut all = vec![0u8; n];
            encode_all(&gamma, &lin, &noise, &mut all);
            for i in 0..n {
                assert_eq!(
                    all[i],
                    encode(&gamma, lin[i], noise[i]),
                    "{} {}",
                    lin[i],
                    noise[i]
                );
            }
        }
    }

    #[test]
    fn encode_gives_the_bytes_of_the_exact_gamma() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let gamma = Gamma::new();
        // The table itself is as close as promised.
        for _ in 0..100_000 {
            let x: f64 = rng.random_range(1e-18..=1.0);
            let p = gamma.approx(x).unwrap();
            assert!((p - x.powf(1.0 / 2.2)).abs() < 3e-9, "{x}");
        }
        let special = [
            0.0,
            1.0,
            1e-300,
            1e-40,
            1e-12,
            0.5,
            f64::from(f32::MIN_POSITIVE),
        ];
        for i in 0..2_000_000u32 {
            let lin = match i % 4 {
                0 => special[rng.random_range(0..special.len())],
                1 => rng.random_range(0.0..1e-3),
                _ => rng.random_range(0.0..=1.0),
            };
            let noise = match i % 3 {
                // Right at a rounding boundary, or a hair either side of it.
                0 => {
                    let k = f64::from(rng.random_range(-2..258i32)) + 0.5;
                    let hair = [
                        0.0, 1e-12, -1e-12, 1e-6, -1e-6, 9e-4, -9e-4, 1.1e-3, -1.1e-3,
                    ][rng.random_range(0..9)];
                    k - lin.powf(1.0 / 2.2) * 255.0 + hair
                }
                _ => rng.random_range(-6.0..6.0),
            };
            assert_eq!(
                encode(&gamma, lin, noise),
                exact(lin, noise),
                "{lin} {noise}"
            );
        }
    }
}
