//! The convergence theorem of section IV-C on the simulated test bed: under a constant-velocity
//! reference, the accommodation controllers' contact force settles (|f[k] - f[k-1]| falls below
//! a small epsilon and stays there), the stock controller's keeps rising, and the linear
//! controller settles at the force its fixed point predicts. Beyond the paper: the bounded
//! variant of eq. (2) keeps its stated bound over the nonlinear controller's grid, where eq. (2)
//! itself creeps.

use pih_control::bounds::{bounded_nonlinear_bound, impact_force};
use pih_control::{ControllerName, Flow, LinearAccommodation};
use pih_core::Validate;
use pih_sim::{Scenario, TestBedConfig, controller, start_episode};

/// Noise-free test bed with the misalignment's peg resting across the hole's edge.
fn quiet(k_s: f64, k_f: f64) -> TestBedConfig {
    let mut cfg = TestBedConfig::default();
    cfg.sensor.noise_std = [0.0; 6];
    cfg.stiffness.translational = [k_s; 3];
    let d = 2.0 * (k_s * cfg.body.mass).sqrt();
    cfg.stiffness.translational_damping = [d; 3];
    cfg.contact.foundation_modulus = k_f;
    cfg.trajectory.duration = 40.0;
    cfg
}

/// Vertical compensated force per control cycle.
fn forces(cfg: &TestBedConfig, name: ControllerName) -> Vec<f64> {
    let cfg = cfg.check().unwrap();
    let mut f = Vec::new();
    let scenario = Scenario::misaligned(0.002, -0.001);
    start_episode(&cfg, controller(&cfg, name), &scenario, 3)
        .unwrap()
        .run(|s| {
            f.push(s.wrench[2]);
            Flow::Continue
        })
        .unwrap();
    f
}

/// First index after which every step-to-step change stays below `eps`.
fn settles(f: &[f64], eps: f64) -> Option<usize> {
    let last_big = f.windows(2).rposition(|w| (w[1] - w[0]).abs() >= eps);
    match last_big {
        Some(i) if i + 2 >= f.len() => None,
        Some(i) => Some(i + 1),
        None => Some(0),
    }
}

#[test]
fn linear_accommodation_settles_at_its_fixed_point() {
    for &(k_s, k_f, k_a, gamma) in &[
        (2000.0, 7.0e10, 1.1e-6, 0.35),
        (1000.0, 7.0e10, 2.0e-6, 0.35),
        (4000.0, 2.0e10, 0.6e-6, 0.5),
        (2000.0, 5.0e11, 1.5e-6, 0.3),
        (3000.0, 7.0e10, 0.8e-6, 0.6),
    ] {
        let mut cfg = quiet(k_s, k_f);
        cfg.controllers.linear.gamma = gamma;
        cfg.controllers.linear.gain[2] = k_a;
        let f = forces(&cfg, ControllerName::Linear);
        let k = settles(&f, 1e-4)
            .unwrap_or_else(|| panic!("K_s {k_s} K_f {k_f} K_a {k_a} γ {gamma}: no settling"));
        assert!(k < f.len() * 3 / 4, "settled late: {k} of {}", f.len());
        let ctrl = LinearAccommodation::new(cfg.controllers.linear.check().unwrap());
        let dx = pih_control::Vector6::new(
            0.0,
            0.0,
            -cfg.trajectory.speed * cfg.timing.dt,
            0.0,
            0.0,
            0.0,
        );
        let expected = ctrl.fixed_point_force(&dx)[2];
        let got = *f.last().unwrap();
        assert!(
            (got - expected).abs() / expected < 0.01,
            "K_s {k_s}: settled at {got} N, fixed point {expected} N"
        );
    }
}

#[test]
fn nonlinear_accommodation_settles() {
    for &(k_s, k_f, k_a, f_sat) in &[
        (2000.0, 7.0e10, 1.5, 5.0),
        (1000.0, 2.0e10, 3.0, 8.0),
        (4000.0, 5.0e11, 1.0, 3.0),
    ] {
        let mut cfg = quiet(k_s, k_f);
        cfg.controllers.nonlinear.gain = k_a;
        cfg.controllers.nonlinear.f_sat = f_sat;
        let f = forces(&cfg, ControllerName::Nonlinear);
        // The sigmoid never reaches 1, so the force creeps up logarithmically; its per-cycle
        // change still falls below any epsilon, which is what the theorem states.
        let k = settles(&f, 2e-3).unwrap_or_else(|| panic!("K_s {k_s}: no settling"));
        assert!(k < f.len() / 2, "settled late: {k} of {}", f.len());
        let last = *f.last().unwrap();
        assert!(
            last > f_sat && last < f_sat + 8.0 / k_a,
            "settled at {last} N for f_sat {f_sat} N"
        );
    }
}

#[test]
fn bounded_nonlinear_keeps_its_bound_where_eq2_creeps() {
    // The grid of `nonlinear_accommodation_settles`, each with f_stop = f_sat + 0.25 N and both
    // controllers on the same attempt.
    for &(k_s, k_f, k_a, f_sat) in &[
        (2000.0, 7.0e10, 1.5, 5.0),
        (1000.0, 2.0e10, 3.0, 8.0),
        (4000.0, 5.0e11, 1.0, 3.0),
    ] {
        let mut cfg = quiet(k_s, k_f);
        cfg.controllers.nonlinear.gain = k_a;
        cfg.controllers.nonlinear.f_sat = f_sat;
        let b = &mut cfg.controllers.bounded_nonlinear;
        (b.gain, b.f_sat, b.f_stop) = (k_a, f_sat, f_sat + 0.25);
        let bounded = forces(&cfg, ControllerName::BoundedNonlinear);
        let creeping = forces(&cfg, ControllerName::Nonlinear);
        let checked = cfg.check().unwrap();
        let step = cfg.trajectory.speed * cfg.timing.dt;
        // The spring model's bound (no noise here) and, what it leaves out, the approach's
        // impact on the plate, as the force-bound sweep adds it.
        let bound = bounded_nonlinear_bound(
            &cfg.controllers.bounded_nonlinear,
            k_s,
            step,
            checked.loop_delay(2),
            0.0,
        ) + impact_force(
            cfg.trajectory.speed,
            cfg.body.mass,
            checked.face_contact_stiffness(),
        );
        let case = format!("K_s {k_s} K_f {k_f} K_a {k_a} f_sat {f_sat}");
        let peak = bounded.iter().copied().fold(0.0, f64::max);
        assert!(peak <= bound, "{case}: peak {peak} N > bound {bound} N");
        // It settles at f_stop (within the sub-steps' ripple) and stays there ...
        let (mid, end) = (bounded[bounded.len() / 2], *bounded.last().unwrap());
        let f_stop = f_sat + 0.25;
        assert!((end - f_stop).abs() < 0.05, "{case}: ended at {end} N");
        assert!((end - mid).abs() < 0.01, "{case}: {mid} -> {end} N");
        // ... while eq. (2) is past f_stop and still rising over the second half.
        let (c_mid, c_end) = (creeping[creeping.len() / 2], *creeping.last().unwrap());
        assert!(
            c_end > f_stop && c_end > c_mid + 0.1 / k_a,
            "{case}: {c_mid} -> {c_end}"
        );
    }
}

#[test]
fn stock_controller_force_keeps_rising_until_the_monitor_retracts() {
    let cfg = quiet(2000.0, 7.0e10);
    let f = forces(&cfg, ControllerName::Stock);
    let first_over = |level: f64| f.iter().position(|&x| x > level).unwrap();
    let (a, b) = (first_over(10.0), first_over(30.0));
    // It grows as the reference advances: K_s v per second (series with the stiff contact).
    let rate = (f[b] - f[a]) / ((b - a) as f64 * cfg.timing.dt);
    let expected = 2000.0 * cfg.trajectory.speed;
    assert!(
        (rate / expected - 1.0).abs() < 0.1,
        "rate {rate} N/s vs {expected}"
    );
    // Until the safety monitor's force limit, which retracts the peg: the force falls away.
    let limit = cfg.safety.max_force;
    let peak = f.iter().copied().fold(0.0, f64::max);
    assert!(peak > limit && peak < limit + 0.5, "peak {peak} N");
    assert!(f.last().unwrap().abs() < 1.0, "{}", f.last().unwrap());
}

#[test]
fn nonlinear_settles_lower_than_linear() {
    let cfg = quiet(2000.0, 7.0e10);
    let lin = forces(&cfg, ControllerName::Linear);
    let non = forces(&cfg, ControllerName::Nonlinear);
    assert!(non.last().unwrap() < lin.last().unwrap());
}

#[test]
fn controllers_stay_stable_with_longer_link_delays() {
    let mut cfg = quiet(2000.0, 7.0e10);
    cfg.timing.sensor_delay = 4;
    cfg.timing.command_delay = 4;
    for c in [
        ControllerName::Linear,
        ControllerName::Nonlinear,
        ControllerName::BoundedNonlinear,
    ] {
        let f = forces(&cfg, c);
        assert!(
            settles(&f, 2e-3).is_some(),
            "{c} did not settle with 4+4 cycles of delay"
        );
        assert!(f.iter().all(|x| x.is_finite() && *x < 30.0), "{c}");
    }
}
