//! The convergence claims of section IV-C, checked in closed loop.
//!
//! The environment is the paper's Assumption 1 on the z axis of W: the peg is blocked by
//! a wall at z = 0 and the robot's stiffness controller presses it there with
//! f = K_s · max(0, 0 - x_c,z). The reference descends at a constant rate (Assumption 2),
//! starting 1 mm above the wall. The wrench given to step k is the one produced by the
//! command of step k-1, as a real sensor would measure it.

use pih_control::bounds::{bounded_nonlinear_bound, nonlinear_creep};
use pih_control::{
    BoundedNonlinearAccommodation, BoundedNonlinearParams, ControlInput, Controller,
    LinearAccommodation, LinearAccommodationParams, NonlinearAccommodation,
    NonlinearAccommodationParams, StockCompliance, Vector6,
};
use pih_core::Validate;

/// Reference descent, m per control cycle (1 cm/s at 1 kHz).
const DESCENT: f64 = 1e-5;

/// Where the command starts, m above the wall.
const START_HEIGHT: f64 = 1e-3;

fn increment() -> Vector6 {
    Vector6::new(0.0, 0.0, -DESCENT, 0.0, 0.0, 0.0)
}

/// Runs `steps` cycles against the spring wall; returns the normal force (N) seen at each.
fn run(controller: &mut dyn Controller, stiffness: f64, steps: usize) -> Vec<f64> {
    controller.reset(Vector6::new(0.0, 0.0, START_HEIGHT, 0.0, 0.0, 0.0));
    let mut forces = Vec::with_capacity(steps);
    for _ in 0..steps {
        let fz = stiffness * (-controller.command()[2]).max(0.0);
        let wrench = Vector6::new(0.0, 0.0, fz, 0.0, 0.0, 0.0);
        controller.step(&ControlInput::new(increment(), wrench));
        forces.push(fz);
    }
    forces
}

/// Like [`run`], with the reading of step k made by the command of step k − 1 − `delay` plus
/// `noise(k)` (N), and the reference advancing `descent` (m) per cycle; returns the true force
/// (N) of each step, without the noise.
fn run_delayed(
    controller: &mut dyn Controller,
    stiffness: f64,
    descent: f64,
    steps: usize,
    delay: usize,
    mut noise: impl FnMut(usize) -> f64,
) -> Vec<f64> {
    controller.reset(Vector6::new(0.0, 0.0, START_HEIGHT, 0.0, 0.0, 0.0));
    let increment = Vector6::new(0.0, 0.0, -descent, 0.0, 0.0, 0.0);
    // The heights of the last delay + 1 commands; the oldest makes this step's force.
    let mut ring = vec![START_HEIGHT; delay + 1];
    let mut forces = Vec::with_capacity(steps);
    for k in 0..steps {
        let fz = stiffness * (-ring[k % ring.len()]).max(0.0);
        let wrench = Vector6::new(0.0, 0.0, fz + noise(k), 0.0, 0.0, 0.0);
        let out = controller.step(&ControlInput::new(increment, wrench));
        let slot = k % ring.len();
        ring[slot] = out.command[2];
        forces.push(fz);
    }
    forces
}

/// Uniform noise in [−amplitude, amplitude] (N) from a fixed xorshift stream.
fn uniform_noise(amplitude: f64) -> impl FnMut(usize) -> f64 {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    move |_| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        amplitude * (2.0 * (state >> 11) as f64 / (1u64 << 53) as f64 - 1.0)
    }
}

/// Index of the last step whose force differs from the one before by at least `eps`
/// (N); 0 if none.
fn last_change_above(forces: &[f64], eps: f64) -> usize {
    forces
        .windows(2)
        .rposition(|w| (w[1] - w[0]).abs() >= eps)
        .map_or(0, |i| i + 1)
}

const STIFFNESSES: [f64; 3] = [2e4, 2e5, 2e6];

#[test]
fn linear_force_settles_at_the_fixed_point() {
    let steps = 60_000;
    let mut cases = 0;
    for stiffness in STIFFNESSES {
        for gain in [1e-7, 5e-7, 2e-6] {
            for gamma in [0.3, 0.35, 0.45, 0.6] {
                let params = LinearAccommodationParams {
                    gamma,
                    gain: [0.0, 0.0, gain, 0.0, 0.0, 0.0],
                };
                // Outside the stable range there is no settling to check; see below.
                if gain * stiffness >= 0.9 * params.max_stable_loop_gain() {
                    continue;
                }
                cases += 1;
                let mut c = LinearAccommodation::new(params.check().unwrap());
                let f_star = c.fixed_point_force(&increment())[2];
                let forces = run(&mut c, stiffness, steps);
                let case = format!("K_s={stiffness} K_a={gain} gamma={gamma}");

                let settled_at = last_change_above(&forces, 1e-6);
                assert!(
                    settled_at < steps / 2,
                    "{case}: still moving at {settled_at}"
                );
                let f_end = forces[steps - 1];
                assert!(
                    (f_end - f_star).abs() <= 1e-6 * f_star,
                    "{case}: {f_end} N vs f* = {f_star} N"
                );
            }
        }
    }
    assert!(cases >= 25, "only {cases} stable cases in the grid");
}

#[test]
fn linear_beyond_the_stability_bound_does_not_settle() {
    let params = LinearAccommodationParams {
        gamma: 0.35,
        gain: [0.0, 0.0, 1e-6, 0.0, 0.0, 0.0],
    };
    let stiffness = 1.2 * params.max_stable_loop_gain() / 1e-6;
    let mut c = LinearAccommodation::new(params.check().unwrap());
    let steps = 20_000;
    let forces = run(&mut c, stiffness, steps);
    assert!(last_change_above(&forces, 1e-3) > steps - 10);
}

#[test]
fn stock_force_keeps_rising_linearly() {
    for stiffness in STIFFNESSES {
        let steps = 5_000;
        let forces = run(&mut StockCompliance::new(), stiffness, steps);
        // The wall is reached after START_HEIGHT / DESCENT cycles; from then on each cycle
        // adds K_s · descent.
        let contact = (START_HEIGHT / DESCENT) as usize + 2;
        let rise = stiffness * DESCENT;
        for (k, w) in forces.windows(2).enumerate().skip(contact) {
            assert!(
                ((w[1] - w[0]) - rise).abs() <= 1e-6 * rise,
                "K_s={stiffness} step {k}: rose {} N",
                w[1] - w[0]
            );
        }
        let expected = rise * (steps - 1 - contact) as f64;
        assert!(forces[steps - 1] >= expected);
    }
}

#[test]
fn nonlinear_force_levels_off_near_f_sat() {
    let steps = 20_000;
    let eps = 1e-3;
    for stiffness in STIFFNESSES {
        for gain in [0.25, 1.0, 4.0] {
            for f_sat in [2.0, 5.0, 20.0] {
                let params = NonlinearAccommodationParams { gain, f_sat };
                let mut c = NonlinearAccommodation::new(params.check().unwrap());
                let forces = run(&mut c, stiffness, steps);
                let case = format!("K_s={stiffness} K_a={gain} f_sat={f_sat}");

                // 1 - α > 0, so the command only ever advances and the force never drops.
                assert!(
                    forces.windows(2).all(|w| w[1] >= w[0]),
                    "{case}: force fell"
                );
                let settled_at = last_change_above(&forces, eps);
                assert!(
                    settled_at < steps / 2,
                    "{case}: still moving at {settled_at}"
                );

                // The remaining advance per cycle is ≈ descent · exp(-K_a (f - f_sat)), so
                // the force creeps up only logarithmically: after n cycles in contact it
                // exceeds f_sat by about ln(K_a K_s descent n) / K_a, plus one cycle's rise.
                let f_end = forces[steps - 1];
                let step_rise = stiffness * DESCENT;
                let creep = (1.0 + gain * step_rise * steps as f64).ln() / gain;
                assert!(
                    f_end >= f_sat && f_end <= f_sat + creep + step_rise,
                    "{case}: settled at {f_end} N, f_sat + {creep} allowed"
                );
            }
        }
    }
}

#[test]
fn nonlinear_settles_lower_than_linear() {
    // The force-convergence figure of section IV: same reference, lower settled force with the sigmoid law.
    let stiffness = 2e5;
    let linear = run(&mut LinearAccommodation::default(), stiffness, 20_000);
    let nonlinear = run(&mut NonlinearAccommodation::default(), stiffness, 20_000);
    assert!(nonlinear.last().unwrap() < linear.last().unwrap());
}

#[test]
fn bounded_nonlinear_force_never_exceeds_its_bound() {
    // The nonlinear test's grid of stiffnesses, gains and f_sat, with stop margins, link delays
    // and bounded sensor noise: f ≤ f_stop + δ̄ + (d + 1) K_s s at every step.
    let steps = 40_000;
    let (mut cases, mut settled) = (0, 0);
    for stiffness in STIFFNESSES {
        for gain in [0.25, 1.0, 4.0] {
            for f_sat in [2.0, 5.0, 20.0] {
                for margin in [0.1, 0.5, 2.0] {
                    for delay in [0, 3] {
                        for noise in [0.0, 0.3] {
                            let params = BoundedNonlinearParams {
                                gain,
                                f_sat,
                                f_stop: f_sat + margin,
                            };
                            let mut c = BoundedNonlinearAccommodation::new(params.check().unwrap());
                            let forces = run_delayed(
                                &mut c,
                                stiffness,
                                DESCENT,
                                steps,
                                delay,
                                uniform_noise(noise),
                            );
                            let case = format!(
                                "K_s={stiffness} K_a={gain} f_sat={f_sat} f_stop={} d={delay} \
                                 noise={noise}",
                                params.f_stop
                            );
                            cases += 1;
                            let bound =
                                bounded_nonlinear_bound(&params, stiffness, DESCENT, delay, noise);
                            let peak = forces.iter().copied().fold(0.0, f64::max);
                            assert!(peak <= bound * (1.0 + 1e-12), "{case}: {peak} > {bound}");
                            // The loop gain about f_stop, K_a ε K_s s per cycle: small enough
                            // for the delay, and without noise, the force settles at f_stop.
                            let g = gain * params.floor() * stiffness * DESCENT;
                            if noise == 0.0 && g * (2 * delay + 1) as f64 <= 1.0 {
                                settled += 1;
                                let end = forces[steps - 1];
                                assert!(
                                    (end - params.f_stop).abs() <= 1e-3 * params.f_stop,
                                    "{case}: ended at {end} N"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
    assert_eq!(cases, 324);
    assert!(settled >= 60, "only {settled} settling cases");
}

#[test]
fn over_300_s_eq2_creeps_as_predicted_and_the_bounded_variant_holds() {
    // The test bed's loop: K_s = 2000 N/m, 2 mm/s at 3.5 ms, 2 cycles of delay, K_a = 10 /N,
    // f_sat = 5 N, f_stop = 5.25 N; 300 s of contact.
    let (k_s, dt, speed, delay) = (2000.0, 0.0035, 0.002, 2);
    let descent = speed * dt;
    let steps = (300.0 / dt) as usize + (START_HEIGHT / descent) as usize + 10;
    let bounded = BoundedNonlinearParams::default();
    let eq2 = NonlinearAccommodationParams {
        gain: bounded.gain,
        f_sat: bounded.f_sat,
    };
    let contact = (START_HEIGHT / descent) as usize;
    let at = |forces: &[f64], t: f64| forces[contact + (t / dt) as usize];

    let mut c = NonlinearAccommodation::new(eq2.check().unwrap());
    let creep = run_delayed(&mut c, k_s, descent, steps, delay, |_| 0.0);
    // The prediction runs from where the force reached f_sat.
    let start = creep.iter().position(|&f| f >= eq2.f_sat).unwrap();
    for t in [10.0, 30.0, 250.0] {
        let predicted = nonlinear_creep(&eq2, k_s, speed, t);
        let got = creep[start + (t / dt) as usize];
        assert!(
            (got - predicted).abs() < 0.02,
            "eq. (2) at {t} s: {got} vs {predicted} N"
        );
    }
    // Each decade of time adds ln(10)/K_a.
    let decade = at(&creep, 300.0) - at(&creep, 30.0);
    assert!((decade - 10f64.ln() / eq2.gain).abs() < 0.01, "{decade}");

    for noise in [0.0, 0.2] {
        let bound = bounded_nonlinear_bound(&bounded, k_s, descent, delay, noise);
        let mut c = BoundedNonlinearAccommodation::new(bounded.check().unwrap());
        let held = run_delayed(&mut c, k_s, descent, steps, delay, uniform_noise(noise));
        let peak = held.iter().copied().fold(0.0, f64::max);
        assert!(peak <= bound, "noise {noise}: peak {peak} N > {bound} N");
        for t in [10.0, 30.0, 300.0] {
            let f = at(&held, t);
            assert!(
                (f - bounded.f_stop).abs() < 0.02 + noise / 2.0,
                "{t} s: {f} N"
            );
        }
        // Eq. (2) is past the bound within the attempt and still rising.
        assert!(at(&creep, 300.0) > bound + 0.4, "{bound}");
    }
    // The approach is eq. (2)'s: the same force, to the newton, until f_sat.
    let mut c = BoundedNonlinearAccommodation::new(bounded.check().unwrap());
    let held = run_delayed(&mut c, k_s, descent, steps, delay, |_| 0.0);
    let reach = |f: &[f64], level: f64| f.iter().position(|&x| x >= level).unwrap();
    assert!(reach(&held, 4.0).abs_diff(reach(&creep, 4.0)) <= 1);
    // And it settles sooner: within 0.01 N of its final force after a few seconds.
    let last = held[steps - 1];
    let settled_at = held.iter().rposition(|&x| (x - last).abs() > 0.01).unwrap();
    assert!(((settled_at - contact) as f64) * dt < 3.0, "{settled_at}");
}
