//! Whether a design inserts as reliably as the configuration's own point: Fisher's exact test,
//! one-sided, on the two points' successes over the same verification attempts.
//!
//! Requiring the very same count would reject a design for one failure in a thousand where the
//! defaults had none, which is no evidence at all (p = 0.5); the test rejects only a success rate
//! that is lower beyond chance.

/// The significance below which a design's success rate counts as lower than the defaults'.
pub const ALPHA: f64 = 0.05;

/// The one-sided p-value of Fisher's exact test that the first of two points, `a` successes of
/// `n1` attempts, succeeds less often than the second, `b` of `n2`: the probability, with the
/// margins fixed, of `a` or fewer successes among the first point's attempts.
pub fn p_lower(a: u64, n1: u64, b: u64, n2: u64) -> f64 {
    let (a, b) = (a.min(n1), b.min(n2));
    let n = n1 + n2;
    let k = a + b;
    // ln C(m, r) from a table of ln i!.
    let mut ln_fact = Vec::with_capacity(n as usize + 1);
    ln_fact.push(0.0f64);
    for i in 1..=n {
        let last = ln_fact[i as usize - 1];
        ln_fact.push(last + (i as f64).ln());
    }
    let ln_choose =
        |m: u64, r: u64| ln_fact[m as usize] - ln_fact[r as usize] - ln_fact[(m - r) as usize];
    let denominator = ln_choose(n, n1);
    let low = k.saturating_sub(n2);
    let p: f64 = (low..=a)
        .map(|j| (ln_choose(k, j) + ln_choose(n - k, n1 - j) - denominator).exp())
        .sum();
    p.min(1.0)
}

/// Whether `a` successes of `n1` are not significantly fewer (at [`ALPHA`]) than `b` of `n2`.
pub fn not_worse(a: u64, n1: u64, b: u64, n2: u64) -> bool {
    n1 > 0 && p_lower(a, n1, b, n2) >= ALPHA
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_hand_computed_hypergeometric_tails() {
        // 999 of 1000 against 1000 of 1000: the one failure is equally likely on either side.
        assert!((p_lower(999, 1000, 1000, 1000) - 0.5).abs() < 1e-12);
        // 1 of 3 against 3 of 3: C(4,1)·C(2,2)/C(6,3) = 4/20.
        assert!((p_lower(1, 3, 3, 3) - 0.2).abs() < 1e-12);
        // 2 of 4 against 2 of 4: P(X ≤ 2), X ~ H(8, 4, 4) = (1 + 16 + 36)/70.
        assert!((p_lower(2, 4, 2, 4) - 53.0 / 70.0).abs() < 1e-12);
        // Equal or better never counts as worse.
        assert!((p_lower(1000, 1000, 1000, 1000) - 1.0).abs() < 1e-12);
        assert!(not_worse(1000, 1000, 990, 1000));
    }

    #[test]
    fn seven_failures_in_a_thousand_are_worse_than_none_and_one_is_not() {
        // (1000 choose 7) / (2000 choose 7) · ... : the tail of 7 failures all on one side.
        let p7 = p_lower(993, 1000, 1000, 1000);
        let hand: f64 = (0..7)
            .map(|i| (1000.0 - i as f64) / (2000.0 - i as f64))
            .product();
        assert!((p7 - hand).abs() < 1e-12, "{p7} against {hand}");
        assert!(p7 < ALPHA);
        assert!(!not_worse(993, 1000, 1000, 1000));
        assert!(not_worse(999, 1000, 1000, 1000));
        assert!(!not_worse(0, 0, 5, 5));
    }
}
