//! The acquisition function of the constrained Bayesian optimisation: expected improvement of
//! the objective (to be minimised) times the probability that the constraint holds, both from
//! Gaussian predictions (Gardner et al., "Bayesian optimization with inequality constraints",
//! ICML 2014).

use pih_learn::normal;

/// φ(z), the standard normal density.
pub fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Expected improvement below `best` of a Gaussian objective with mean `mean` and standard
/// deviation `std` (minimisation): E[max(best − Y, 0)] = (best − μ) Φ(z) + σ φ(z), z = (best − μ)/σ;
/// max(best − μ, 0) for σ = 0. Units of the objective; 0 for non-finite input.
pub fn expected_improvement(mean: f64, std: f64, best: f64) -> f64 {
    if !(mean.is_finite() && std.is_finite() && best.is_finite()) {
        return 0.0;
    }
    let gap = best - mean;
    if std <= 0.0 {
        return gap.max(0.0);
    }
    let z = gap / std;
    (gap * normal::cdf(z) + std * normal_pdf(z)).max(0.0)
}

/// Probability that a Gaussian constraint value with mean `mean` and standard deviation `std`
/// stays below `limit`: Φ((limit − μ)/σ); 1 or 0 for σ = 0 (0 at the limit itself, the
/// constraint being strict); 0 for non-finite input.
pub fn probability_of_feasibility(mean: f64, std: f64, limit: f64) -> f64 {
    if !(mean.is_finite() && std.is_finite() && limit.is_finite()) {
        return 0.0;
    }
    if std <= 0.0 {
        return if mean < limit { 1.0 } else { 0.0 };
    }
    normal::cdf((limit - mean) / std)
}

/// The acquisition of a candidate: its expected improvement on `best` (the best feasible
/// objective seen) times its probability of feasibility; the probability alone while nothing
/// feasible has been seen (`best` None), which steers the search toward the feasible region
/// first.
pub fn constrained_ei(
    objective: (f64, f64),
    constraint: (f64, f64),
    best: Option<f64>,
    limit: f64,
) -> f64 {
    let pof = probability_of_feasibility(constraint.0, constraint.1, limit);
    match best {
        Some(best) => expected_improvement(objective.0, objective.1, best) * pof,
        None => pof,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} against {b}");
    }

    #[test]
    fn expected_improvement_matches_hand_computed_values() {
        // z = 0: (best − μ) Φ(0) + σ φ(0) = σ / √(2π).
        close(
            expected_improvement(1.0, 2.0, 1.0),
            2.0 / (2.0 * std::f64::consts::PI).sqrt(),
        );
        // μ = 0, σ = 1, best = 1: z = 1, Φ(1) = 0.841344746068543, φ(1) = 0.241970724519143.
        close(
            expected_improvement(0.0, 1.0, 1.0),
            0.841344746068543 + 0.241970724519143,
        );
        // μ = 3, σ = 2, best = 1: z = −1: −2·Φ(−1) + 2·φ(−1) = −2·0.158655253931457 +
        // 2·0.241970724519143.
        close(
            expected_improvement(3.0, 2.0, 1.0),
            -2.0 * 0.158655253931457 + 2.0 * 0.241970724519143,
        );
        // No uncertainty: the improvement itself, or none.
        close(expected_improvement(0.5, 0.0, 1.0), 0.5);
        close(expected_improvement(1.5, 0.0, 1.0), 0.0);
        close(expected_improvement(f64::NAN, 1.0, 1.0), 0.0);
    }

    #[test]
    fn probability_of_feasibility_is_phi_of_the_margin() {
        close(
            probability_of_feasibility(10.0, 5.0, 15.0),
            0.841344746068543,
        );
        close(probability_of_feasibility(15.0, 5.0, 15.0), 0.5);
        close(
            probability_of_feasibility(20.0, 2.5, 15.0),
            0.022750131948179,
        );
        close(probability_of_feasibility(14.0, 0.0, 15.0), 1.0);
        close(probability_of_feasibility(15.0, 0.0, 15.0), 0.0);
        // The product, and the probability alone before anything feasible is known.
        close(
            constrained_ei((0.0, 1.0), (10.0, 5.0), Some(1.0), 15.0),
            (0.841344746068543 + 0.241970724519143) * 0.841344746068543,
        );
        close(constrained_ei((0.0, 1.0), (15.0, 5.0), None, 15.0), 0.5);
    }
}
