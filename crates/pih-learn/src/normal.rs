//! The standard normal distribution: its CDF Φ and its quantile function Φ⁻¹.
//!
//! Φ⁻¹ is Wichura's algorithm AS 241 (PPND16, Applied Statistics 37, 1988): rational
//! approximations in three regions of p, with a relative error near 1e-16 over (0, 1). The
//! quantile scaling maps empirical probabilities through it, and the calibration report turns
//! interval levels into half-widths with it.

/// Φ(z) = P(Z ≤ z) for a standard normal Z, through the complementary error function so that the
/// lower tail keeps its relative accuracy.
pub fn cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// Φ⁻¹(p), the z with Φ(z) = p; −∞ at 0, +∞ at 1, NaN outside [0, 1] or for NaN.
pub fn quantile(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let q = p - 0.5;
    if q.abs() <= 0.425 {
        let r = 0.180625 - q * q;
        return q * ratio(r, &CENTRAL_NUM, &CENTRAL_DEN);
    }
    let tail = if q < 0.0 { p } else { 1.0 - p };
    let r = (-tail.ln()).sqrt();
    let z = if r <= 5.0 {
        ratio(r - 1.6, &NEAR_NUM, &NEAR_DEN)
    } else {
        ratio(r - 5.0, &FAR_NUM, &FAR_DEN)
    };
    if q < 0.0 { -z } else { z }
}

/// (Σ a_i rⁱ) / (1 + Σ b_i rⁱ), both by Horner's rule; `den` holds b_1 … b_7.
fn ratio(r: f64, num: &[f64; 8], den: &[f64; 7]) -> f64 {
    let n = num.iter().rev().fold(0.0, |acc, &a| acc * r + a);
    let d = den.iter().rev().fold(0.0, |acc, &b| acc * r + b) * r + 1.0;
    n / d
}

// AS 241's coefficients, lowest order first, with the digits as published so that they can be
// checked against the paper (they round to the same f64 values as shorter literals would).
#[allow(clippy::excessive_precision)]
const CENTRAL_NUM: [f64; 8] = [
    3.387_132_872_796_366_608,
    1.331_416_678_917_843_774_5e2,
    1.971_590_950_306_551_442_7e3,
    1.373_169_376_550_946_112_5e4,
    4.592_195_393_154_987_145_7e4,
    6.726_577_092_700_870_085_3e4,
    3.343_057_558_358_812_810_5e4,
    2.509_080_928_730_122_672_7e3,
];
#[allow(clippy::excessive_precision)]
const CENTRAL_DEN: [f64; 7] = [
    4.231_333_070_160_091_125_2e1,
    6.871_870_074_920_579_083e2,
    5.394_196_021_424_751_107_7e3,
    2.121_379_430_158_659_586_7e4,
    3.930_789_580_009_271_061e4,
    2.872_908_573_572_194_267_4e4,
    5.226_495_278_852_854_561e3,
];
#[allow(clippy::excessive_precision)]
const NEAR_NUM: [f64; 8] = [
    1.423_437_110_749_683_577_34,
    4.630_337_846_156_545_295_9,
    5.769_497_221_460_691_405_5,
    3.647_848_324_763_204_605_04,
    1.270_458_252_452_368_382_58,
    2.417_807_251_774_506_117_7e-1,
    2.272_384_498_926_918_458_33e-2,
    7.745_450_142_783_414_076_4e-4,
];
#[allow(clippy::excessive_precision)]
const NEAR_DEN: [f64; 7] = [
    2.053_191_626_637_758_821_87,
    1.676_384_830_183_803_849_4,
    6.897_673_349_851_000_045_5e-1,
    1.481_039_764_274_800_745_9e-1,
    1.519_866_656_361_645_719_66e-2,
    5.475_938_084_995_344_946e-4,
    1.050_750_071_644_416_843_24e-9,
];
#[allow(clippy::excessive_precision)]
const FAR_NUM: [f64; 8] = [
    6.657_904_643_501_103_777_2,
    5.463_784_911_164_114_369_9,
    1.784_826_539_917_291_335_8,
    2.965_605_718_285_048_912_3e-1,
    2.653_218_952_657_612_309_3e-2,
    1.242_660_947_388_078_438_6e-3,
    2.711_555_568_743_487_578_15e-5,
    2.010_334_399_292_288_132_65e-7,
];
#[allow(clippy::excessive_precision)]
const FAR_DEN: [f64; 7] = [
    5.998_322_065_558_879_376_9e-1,
    1.369_298_809_227_358_053_1e-1,
    1.487_536_129_085_061_485_25e-2,
    7.868_691_311_456_132_591e-4,
    1.846_318_317_510_054_681_8e-5,
    1.421_511_758_316_445_888_7e-7,
    2.044_263_103_389_939_785_64e-15,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_quantiles() {
        // Values from tables of the normal distribution (to the digits printed there).
        let known = [
            (0.5, 0.0),
            (0.75, 0.674_489_750_196_081_7),
            (0.95, 1.644_853_626_951_472_2),
            (0.975, 1.959_963_984_540_054),
            (0.995, 2.575_829_303_548_900_4),
            (1e-10, -6.361_340_902_404_056),
        ];
        for (p, z) in known {
            let got = quantile(p);
            assert!(
                (got - z).abs() <= 1e-14 * z.abs().max(1.0),
                "Φ⁻¹({p}) = {got}, not {z}"
            );
        }
    }

    #[test]
    fn quantile_inverts_the_cdf_in_every_region() {
        // Central region, the near tail (r ≤ 5) and the far tail (r > 5, p < 1.4e-11).
        for &p in &[
            1e-300, 1e-20, 1e-12, 1e-6, 0.01, 0.07, 0.2, 0.5, 0.8, 0.93, 0.999,
        ] {
            let z = quantile(p);
            let back = cdf(z);
            assert!((back - p).abs() <= 1e-13 * p, "Φ(Φ⁻¹({p})) = {back}");
            // Symmetry: Φ⁻¹(1 - p) = -Φ⁻¹(p) where 1 - p is exact.
            if p >= 0.01 {
                assert!((quantile(1.0 - p) + z).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn quantile_is_increasing_and_handles_the_ends() {
        let mut last = f64::NEG_INFINITY;
        for i in 1..10_000 {
            let z = quantile(i as f64 / 10_000.0);
            assert!(z > last);
            last = z;
        }
        assert_eq!(quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(quantile(1.0), f64::INFINITY);
        assert!(quantile(-0.1).is_nan() && quantile(1.5).is_nan() && quantile(f64::NAN).is_nan());
    }
}
