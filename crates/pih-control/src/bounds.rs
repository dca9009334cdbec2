//! The force bounds that the theory of section IV predicts for an attempt, from the controller's
//! law and a model of the loop it closes: the robot's stiffness K_s (N/m) pressing the peg on a
//! rigid obstacle, the reference advancing by `step` (m) per cycle, and the cycles of delay
//! between a command and the reading that shows it.
//!
//! - Stability of the linear controller (eq. 1): with `delay` extra cycles the loop's
//!   characteristic polynomial is z^d (z − 1)(z − γ) + γ K_a K_s; the loop settles exactly when
//!   all its roots lie inside the unit circle ([`linear_loop_is_stable`]). Without delay this is
//!   K_a K_s < (1 − γ)/γ.
//! - Peaks: the model is iterated over the attempt's cycles ([`LoopModel::linear_peak`]: the
//!   fixed point f* = step (1 − γ)/(γ K_a) and the overshoot on the way to it;
//!   [`LoopModel::nonlinear_peak`]: f_sat and the slow creep beyond it, since 1 − α never reaches
//!   0; [`LoopModel::bounded_nonlinear_peak`]: f_stop, where the bounded variant's schedule
//!   does reach 0).
//! - [`bounded_nonlinear_bound`]: the bounded variant's force bound for attempts of any length,
//!   f_stop + δ̄ + (d + 1) K_s s (derived in [`crate::BoundedNonlinearAccommodation`]'s module).
//! - [`nonlinear_creep`]: eq. (2)'s logarithmic creep, f_sat + ln(K_a K_s v t)/K_a.
//! - [`impact_force`]: what the model leaves out, the body's momentum when the peg meets the
//!   obstacle, stopped by the contact's stiffness.
//!
//! All of it is offline analysis (validation, the force-bound sweep), not control-cycle code.

use nalgebra::DMatrix;

use crate::bounded::BoundedNonlinearParams;
use crate::linear::LinearAccommodationParams;
use crate::nonlinear::NonlinearAccommodationParams;

/// Whether the linear controller's loop settles: all roots of
/// z^d (z − 1)(z − γ) + γ L inside the unit circle, L = K_a·K_s the loop gain (dimensionless)
/// and d = `delay` cycles beyond the one of eq. (1).
///
/// The roots are the eigenvalues of the polynomial's companion matrix; a delay of hundreds of
/// cycles costs a dense eigenvalue problem of that size.
pub fn linear_loop_is_stable(gamma: f64, loop_gain: f64, delay: usize) -> bool {
    if !(gamma.is_finite() && loop_gain.is_finite()) || loop_gain < 0.0 {
        return false;
    }
    if loop_gain == 0.0 {
        // Roots 0 (d times), γ and 1: the command integrates the reference, nothing feeds back.
        return true;
    }
    // Monic polynomial z^(d+2) − (1+γ) z^(d+1) + γ z^d + γ L, coefficients c[i] of z^i.
    let n = delay + 2;
    let mut c = vec![0.0; n];
    c[0] = gamma * loop_gain;
    c[delay] += gamma;
    c[delay + 1] -= 1.0 + gamma;
    let companion = DMatrix::from_fn(n, n, |i, j| {
        if i + 1 == j {
            1.0
        } else if i == n - 1 {
            -c[j]
        } else {
            0.0
        }
    });
    companion
        .complex_eigenvalues()
        .iter()
        .all(|z| z.norm() < 1.0 - 1e-12)
}

/// The bounded nonlinear controller's force bound along the approach (N), for an attempt of any
/// length: f_stop + `noise` + (`delay` + 1) K_s `step`, with K_s = `stiffness` (N/m) the spring
/// pressing the peg on the obstacle, `step` the reference's advance per cycle (m), `delay` the
/// cycles between a command and the reading that first shows it beyond the one eq. (2) assumes,
/// and `noise` (N) a bound on the sensor noise's magnitude. The proof is in the module docs of
/// [`crate::BoundedNonlinearAccommodation`]: the command advances only on a reading below
/// f_stop, and at most (`delay` + 1) advances of at most `step` each follow the last reading it
/// acted on.
pub fn bounded_nonlinear_bound(
    params: &BoundedNonlinearParams,
    stiffness: f64,
    step: f64,
    delay: usize,
    noise: f64,
) -> f64 {
    params.f_stop + noise + (delay as f64 + 1.0) * stiffness * step
}

/// Eq. (2)'s force (N) a time `t` (s) after it reached f_sat, against a spring of stiffness
/// `stiffness` (N/m) with the reference at `speed` (m/s): f_sat + ln(1 + K_a K_s v t)/K_a, the
/// solution of df/dt = K_s v e^{−K_a (f − f_sat)} from f = f_sat at t = 0 (after a fraction of a
/// second, f_sat + ln(K_a K_s v t)/K_a). It grows without bound, ln(10)/K_a per decade.
pub fn nonlinear_creep(
    params: &NonlinearAccommodationParams,
    stiffness: f64,
    speed: f64,
    t: f64,
) -> f64 {
    params.f_sat + (params.gain * stiffness * speed * t.max(0.0)).ln_1p() / params.gain
}

/// Largest speed of the body (m/s) at which meeting an obstacle of contact stiffness
/// `contact_stiffness` (N/m) stays under `force` (N), for a body of mass `mass` (kg): the
/// inverse of [`impact_force`].
pub fn max_impact_speed(force: f64, mass: f64, contact_stiffness: f64) -> f64 {
    force / (mass * contact_stiffness).sqrt()
}

/// The peak force (N) of a body of mass `mass` (kg) moving at `speed` (m/s) stopped by a linear
/// contact of stiffness `contact_stiffness` (N/m), all its kinetic energy stored in the contact:
/// v √(m k). Damping and a softer, stiffening contact only lower it.
pub fn impact_force(speed: f64, mass: f64, contact_stiffness: f64) -> f64 {
    speed * (mass * contact_stiffness).sqrt()
}

/// Largest jump of the linear controller's command in one cycle (m) that sensor noise bounded
/// by `noise` (N) can cause: the command moves each cycle by K_a times the discounted force sum,
/// whose noise part is at most `noise`·Σγ^i = `noise`/(1−γ).
pub fn linear_noise_step(gain: f64, gamma: f64, noise: f64) -> f64 {
    gain * noise / (1.0 - gamma)
}

/// Peak extra force (N) that a command step `step` (m) of one cycle `dt` (s) puts on a body held
/// by its contact: the robot's spring and damper forces of the step, k·Δ + c·Δ/dt (the damper
/// sees the step as a commanded velocity Δ/dt), doubled, as a load applied suddenly to a mass
/// on a spring peaks at twice its static value.
pub fn command_step_force(step: f64, stiffness: f64, damping: f64, dt: f64) -> f64 {
    2.0 * (stiffness + damping / dt) * step
}

/// The loop the theory models, along the approach axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopModel {
    /// The robot's stiffness along the approach, K_s, N/m.
    pub stiffness: f64,
    /// The reference's advance per cycle, m (> 0).
    pub step: f64,
    /// Cycles between a command and the reading that first shows it, beyond the one eq. (1)
    /// assumes (the link's delays and the robot's own lag).
    pub delay: usize,
    /// Cycles of the attempt after the contact begins.
    pub cycles: usize,
}

/// Most cycles of delay a [`LoopModel`] keeps.
pub const MAX_MODEL_DELAY: usize = 4096;

impl LoopModel {
    /// Iterates the model with `law` turning (the force given to step k, the command's depth so
    /// far) into the next depth; returns the largest force. The obstacle is at depth 0 and the
    /// command starts there.
    fn peak(&self, mut law: impl FnMut(f64, f64) -> f64) -> f64 {
        let d = self.delay.min(MAX_MODEL_DELAY);
        // The depths of the last d + 1 commands, a ring: the force of step k comes from the
        // command of step k − 1 − d.
        let mut ring = vec![0.0f64; d + 1];
        let mut head = 0;
        let mut depth = 0.0;
        let mut peak = 0.0f64;
        for _ in 0..self.cycles {
            let seen = ring[head];
            let force = self.stiffness * seen.max(0.0);
            peak = peak.max(force);
            depth = law(force, depth);
            ring[head] = depth;
            head = (head + 1) % ring.len();
        }
        peak
    }

    /// The linear controller's largest force along the approach (N) with gain `gain` (K_a on
    /// that axis, m/N per cycle): the fixed point and its overshoot, or the growing force of an
    /// unstable loop.
    pub fn linear_peak(&self, params: &LinearAccommodationParams, gain: f64) -> f64 {
        let gamma = params.gamma;
        let (mut sum, mut previous) = (0.0, 0.0);
        self.peak(|force, depth| {
            sum = gamma * (sum + previous);
            previous = force;
            depth + self.step - gain * sum
        })
    }

    /// The linear controller's fixed point along the approach, N: step (1 − γ)/(γ K_a).
    pub fn linear_fixed_point(&self, params: &LinearAccommodationParams, gain: f64) -> f64 {
        self.step * (1.0 - params.gamma) / (params.gamma * gain)
    }

    /// The nonlinear controller's largest force along the approach (N): f_sat, approached at the
    /// speed the delay allows, and the creep beyond it.
    pub fn nonlinear_peak(&self, params: &NonlinearAccommodationParams) -> f64 {
        self.peak(|force, depth| {
            let z = params.gain * (force - params.f_sat);
            // 1 − α = σ(−z), written so that it never rounds to 0 or overflows.
            let advance = if z <= 0.0 {
                1.0 / (1.0 + z.exp())
            } else {
                let e = (-z).exp();
                e / (1.0 + e)
            };
            depth + self.step * advance
        })
    }

    /// The bounded nonlinear controller's largest force along the approach (N): f_stop, reached
    /// at the speed the delay allows, and never more than [`bounded_nonlinear_bound`] without
    /// noise.
    pub fn bounded_nonlinear_peak(&self, params: &BoundedNonlinearParams) -> f64 {
        self.peak(|force, depth| depth + self.step * params.advance(force))
    }

    /// The stock controller's largest force (N): the reference's advance against the stiffness,
    /// growing without bound.
    pub fn stock_peak(&self) -> f64 {
        self.peak(|_, depth| depth + self.step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_kicks_follow_the_discounted_sum_and_the_robots_spring_and_damper() {
        // 1 N of noise, K_a = 1e-6 m/N, γ = 0.5: the sum's noise part is at most 2 N, a 2 µm step.
        let step = linear_noise_step(1e-6, 0.5, 1.0);
        assert!((step - 2e-6).abs() < 1e-18);
        // k = 1000 N/m, c = 7 N·s/m over 3.5 ms: (1000 + 2000)·2 µm = 6 mN, doubled.
        let f = command_step_force(step, 1000.0, 7.0, 0.0035);
        assert!((f - 0.012).abs() < 1e-12, "{f}");
    }

    #[test]
    fn without_delay_the_linear_bound_is_the_closed_form() {
        for gamma in [0.2, 0.35, 0.6] {
            let bound = (1.0 - gamma) / gamma;
            assert!(linear_loop_is_stable(gamma, 0.99 * bound, 0), "{gamma}");
            assert!(!linear_loop_is_stable(gamma, 1.01 * bound, 0), "{gamma}");
        }
    }

    #[test]
    fn delay_shrinks_the_stable_gains() {
        let gamma = 0.35;
        let largest = |d: usize| {
            let (mut lo, mut hi) = (0.0, (1.0 - gamma) / gamma);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if linear_loop_is_stable(gamma, mid, d) {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            lo
        };
        let bounds: Vec<f64> = [0, 1, 2, 5, 20].iter().map(|&d| largest(d)).collect();
        assert!(bounds.windows(2).all(|w| w[1] < w[0]), "{bounds:?}");
        assert!(bounds[4] > 0.0);
        assert!(!linear_loop_is_stable(gamma, f64::NAN, 1));
    }

    #[test]
    fn the_linear_model_settles_at_its_fixed_point_and_overshoots_more_with_gain() {
        let params = LinearAccommodationParams::default();
        let model = LoopModel {
            stiffness: 2000.0,
            step: 7e-6,
            delay: 2,
            cycles: 100_000,
        };
        let low = 1.1e-6;
        let fixed = model.linear_fixed_point(&params, low);
        let peak = model.linear_peak(&params, low);
        assert!(
            peak >= fixed * 0.999 && peak < fixed * 1.05,
            "{peak} vs {fixed}"
        );
        // A loop gain near the bound overshoots; past it the force grows without end.
        let high = 0.5 / 2000.0;
        assert!(linear_loop_is_stable(params.gamma, high * 2000.0, 2));
        let over = model.linear_peak(&params, high);
        assert!(
            over > model.linear_fixed_point(&params, high) * 1.05,
            "{over}"
        );
        let unstable = 5.0 / 2000.0;
        assert!(!linear_loop_is_stable(params.gamma, unstable * 2000.0, 2));
        // The contact only pushes, so an unstable loop chatters on and off the obstacle, far
        // above its fixed point, instead of growing without end.
        let chatter = model.linear_peak(&params, unstable);
        let fixed = model.linear_fixed_point(&params, unstable);
        assert!(chatter > 1.5 * fixed, "{chatter} vs {fixed}");
    }

    #[test]
    fn the_nonlinear_model_creeps_past_f_sat_logarithmically() {
        let params = NonlinearAccommodationParams {
            gain: 10.0,
            f_sat: 5.0,
        };
        let at = |cycles| {
            LoopModel {
                stiffness: 2000.0,
                step: 7e-6,
                delay: 2,
                cycles,
            }
            .nonlinear_peak(&params)
        };
        let (a, b, c) = (at(10_000), at(100_000), at(1_000_000));
        assert!(a > 5.0 && a < 6.0, "{a}");
        // Ten times longer adds about ln(10)/K_a.
        let per_decade = 10f64.ln() / params.gain;
        assert!(((b - a) - per_decade).abs() < 0.3 * per_decade, "{a} {b}");
        assert!(((c - b) - per_decade).abs() < 0.3 * per_decade, "{b} {c}");
    }

    #[test]
    fn the_bounded_model_stops_at_f_stop_while_eq2_keeps_creeping() {
        let bounded = BoundedNonlinearParams::default();
        let eq2 = NonlinearAccommodationParams {
            gain: bounded.gain,
            f_sat: bounded.f_sat,
        };
        for delay in [0, 2, 22] {
            let at = |cycles| LoopModel {
                stiffness: 2000.0,
                step: 7e-6,
                delay,
                cycles,
            };
            let bound = bounded_nonlinear_bound(&bounded, 2000.0, 7e-6, delay, 0.0);
            let (short, long) = (at(10_000), at(1_000_000));
            let (b_short, b_long) = (
                short.bounded_nonlinear_peak(&bounded),
                long.bounded_nonlinear_peak(&bounded),
            );
            assert!(b_long <= bound, "delay {delay}: {b_long} > {bound}");
            assert!(
                b_long - b_short < 1e-3,
                "delay {delay}: {b_short} -> {b_long}"
            );
            assert!((b_long - bounded.f_stop).abs() < 0.01 + (delay as f64 + 1.0) * 0.014);
            // Eq. (2) passes the bounded variant's bound and keeps going.
            let n_long = long.nonlinear_peak(&eq2);
            assert!(n_long > bound + 0.3, "delay {delay}: {n_long}");
        }
    }

    #[test]
    fn the_creep_formula_follows_the_model() {
        let params = NonlinearAccommodationParams {
            gain: 10.0,
            f_sat: 5.0,
        };
        let (k_s, step, dt) = (2000.0, 7e-6, 0.0035);
        for cycles in [100_000, 1_000_000] {
            let model = LoopModel {
                stiffness: k_s,
                step,
                delay: 0,
                cycles,
            };
            let predicted = nonlinear_creep(&params, k_s, step / dt, cycles as f64 * dt);
            let got = model.nonlinear_peak(&params);
            // The approach from 0 to f_sat takes f_sat/(K_s v) of the time; within 0.02 N.
            assert!(
                (got - predicted).abs() < 0.02,
                "{cycles}: {got} vs {predicted}"
            );
        }
        assert_eq!(nonlinear_creep(&params, k_s, 0.002, 0.0), 5.0);
    }

    #[test]
    fn the_impact_bound_inverts() {
        let f = impact_force(0.002, 2.0, 5.5e6);
        assert!((f - 0.002 * (2.0f64 * 5.5e6).sqrt()).abs() < 1e-12);
        assert!((max_impact_speed(f, 2.0, 5.5e6) - 0.002).abs() < 1e-15);
    }
}
