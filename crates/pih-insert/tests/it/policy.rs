//! The insertion policy end to end on the simulated test bed, with misalignment models trained
//! here on a small simulated collection (the same signature recording as `pih collect`), and
//! with deliberately wrong predictors for the failure paths.

use std::sync::OnceLock;

use nalgebra::Vector2;
use pih_control::{
    ControllerKind, ControllerName, Fault, Reaction, SignatureParams, record_signature,
};
use pih_core::Validate;
use pih_insert::{
    HoleEstimate, HoleEstimator, InsertError, InsertParams, MisalignmentPrediction,
    MisalignmentPredictor, NoisyEstimator, Placement, PolicyKind, PolicyParams, PolicyRun,
    TrialOutcome, WorkArea, Z_95, run_in_simulation, run_trials, wilson_interval,
};
use pih_learn::search::SearchParams;
use pih_learn::{Matrix, MisalignmentModel, MisalignmentParams};
use pih_sim::{Scenario, TestBedConfig, controller, plan_episode, start_episode};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

fn cfg() -> TestBedConfig {
    TestBedConfig::default()
}

fn linear() -> ControllerKind {
    cfg().controllers.kind(ControllerName::Linear)
}

fn nonlinear() -> ControllerKind {
    cfg().controllers.kind(ControllerName::Nonlinear)
}

/// One attempt of the policy `policy` with `kind` on the default test bed, the reference starting
/// `e` (m) from the hole's axis, sensor noise from `seed`.
fn attempt(
    kind: &ControllerKind,
    policy: &PolicyParams,
    predictor: &dyn MisalignmentPredictor,
    e: Vector2<f64>,
    seed: u64,
) -> PolicyRun {
    attempt_on(cfg(), kind, policy, predictor, e, seed)
}

/// [`attempt`] on the test bed `config`.
fn attempt_on(
    config: TestBedConfig,
    kind: &ControllerKind,
    policy: &PolicyParams,
    predictor: &dyn MisalignmentPredictor,
    e: Vector2<f64>,
    seed: u64,
) -> PolicyRun {
    let params = InsertParams {
        config,
        controller: *kind,
        policy: *policy,
        area: WorkArea::default(),
    };
    run_in_simulation(&params.check().unwrap(), predictor, e, seed).unwrap()
}

/// The signature a collection records for the misalignment `e` (m), sensor noise from `seed`.
fn collected(name: ControllerName, e: Vector2<f64>, seed: u64) -> pih_control::Signature {
    let cfg = cfg().check().unwrap();
    let sc = Scenario::misaligned(e.x, e.y);
    let ep = start_episode(&cfg, controller(&cfg, name), &sc, seed).unwrap();
    let params = SignatureParams::default().check().unwrap();
    record_signature(ep, &params, |_| {}).unwrap()
}

/// Misalignment models fitted on 160 simulated linear-controller signatures (±3 mm), one fit
/// per test binary.
fn model() -> &'static MisalignmentModel {
    static MODEL: OnceLock<MisalignmentModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        let rows: Vec<([f64; 6], f64, f64)> = (0..160u64)
            .into_par_iter()
            .filter_map(|i| {
                let plan = plan_episode(11, i, Vector2::new(0.003, 0.003));
                let e = plan.scenario.misalignment;
                let sig = collected(ControllerName::Linear, e, plan.sensor_seed);
                (sig.converged_at.is_some() && !sig.outcome.inserted).then(|| {
                    let e = plan.scenario.misalignment;
                    (std::array::from_fn(|c| sig.wrench[c]), e.x, e.y)
                })
            })
            .collect();
        let x = Matrix::from_rows(&rows.iter().map(|r| r.0).collect::<Vec<_>>()).unwrap();
        let ex: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let ey: Vec<f64> = rows.iter().map(|r| r.2).collect();
        let mut p = MisalignmentParams::default();
        p.classifier.search = SearchParams {
            n_restarts: 0,
            ..SearchParams::default()
        };
        p.regressor.search = p.classifier.search.clone();
        p.check().unwrap().fit(&x, &ex, &ey).unwrap()
    })
}

/// Always the same answer, whatever the signature.
struct Fixed(MisalignmentPrediction);

impl MisalignmentPredictor for Fixed {
    fn predict(&self, _: &[f64; 6]) -> Result<MisalignmentPrediction, InsertError> {
        Ok(self.0)
    }
}

fn says(p_positive: [f64; 2]) -> Fixed {
    Fixed(MisalignmentPrediction {
        p_positive,
        mean_m: [0.0; 2],
        std_m: [1.0; 2],
    })
}

#[test]
fn a_perfect_estimate_inserts_without_corrections() {
    let run = attempt(
        &linear(),
        &PolicyParams::default(),
        model(),
        Vector2::zeros(),
        3,
    );
    assert_eq!(run.outcome, TrialOutcome::Inserted);
    assert!(run.corrections.is_empty());
    assert_eq!(run.path_m, vec![[0.0, 0.0]]);
    let t = run.time_to_insertion_s.unwrap();
    // 3 mm of approach and 5 mm of insertion at 2 mm/s, and no settling.
    assert!(t > 3.0 && t < 6.0, "{t}");
    assert!(run.final_tip_m[2] < -cfg().trajectory.insertion_depth);
}

#[test]
fn two_mm_off_along_x_the_classifier_policy_steps_towards_minus_x() {
    let run = attempt(
        &linear(),
        &PolicyParams::default(),
        model(),
        Vector2::new(0.002, 0.0),
        5,
    );
    let first = run.corrections.first().expect("a correction");
    assert!(first.prediction.p_positive[0] > 0.5, "{first:?}");
    assert_eq!(first.step_m[0], -0.0005);
    assert!(
        (run.path_m[1][0] - 0.0015).abs() < 1e-12,
        "{:?}",
        run.path_m
    );
    // The model trained on this test bed finishes the job.
    assert_eq!(run.outcome, TrialOutcome::Inserted, "{run:?}");
    assert!(run.corrections.len() <= 6, "{}", run.corrections.len());
}

#[test]
fn the_first_signature_is_the_one_a_collection_records() {
    let kind = nonlinear();
    let e = Vector2::new(0.0018, -0.0022);
    let sig = collected(ControllerName::Nonlinear, e, 21);
    let params = PolicyParams {
        max_corrections: 0,
        ..Default::default()
    };
    let run = attempt(&kind, &params, &says([0.5; 2]), e, 21);
    // No correction allowed: the attempt ends at its first settled signature.
    assert_eq!(run.outcome, TrialOutcome::MaxCorrections);
    assert!((run.duration_s - (sig.converged_at.unwrap() - 0.5035)).abs() < 0.01);
    let params = PolicyParams {
        max_corrections: 1,
        ..Default::default()
    };
    let run = attempt(&kind, &params, &says([0.5; 2]), e, 21);
    let seen = run.corrections[0].signature;
    for (c, v) in seen.iter().enumerate() {
        assert_eq!(*v, sig.wrench[c], "component {c}");
    }
}

#[test]
fn a_wrong_predictor_diverges_beyond_the_bound() {
    // It always says the peg is on the -x side: the policy walks away from the hole, 1 mm a
    // step, and stops when the next step would take it beyond 5 mm of the first estimate.
    let params = PolicyParams {
        unit_step: 0.001,
        ..Default::default()
    };
    let run = attempt(
        &nonlinear(),
        &params,
        &says([0.0, 0.5]),
        Vector2::new(0.002, 0.0),
        7,
    );
    assert_eq!(run.outcome, TrialOutcome::Diverged, "{run:?}");
    // Five moves made (to 7 mm), the sixth refused.
    assert_eq!(run.path_m.len(), 6, "{:?}", run.path_m);
    assert_eq!(run.corrections.len(), 6);
    let last = run.path_m.last().unwrap();
    assert!((last[0] - 0.007).abs() < 1e-9 && last[1] == 0.0, "{last:?}");
    assert!(
        run.path_m
            .iter()
            .all(|p| (p[0] - 0.002).abs() <= 0.005 + 1e-12)
    );
}

#[test]
fn the_correction_limit_ends_an_attempt() {
    // Undecided (P = 0.5 on both axes): no step, the force settles again and again.
    let run = attempt(
        &nonlinear(),
        &PolicyParams::default(),
        &says([0.5, 0.5]),
        Vector2::new(0.002, 0.001),
        8,
    );
    assert_eq!(run.outcome, TrialOutcome::MaxCorrections, "{run:?}");
    assert_eq!(run.corrections.len(), 10);
    assert_eq!(run.path_m.len(), 11);
    // A time limit shorter than that ends it as a timeout.
    let params = PolicyParams {
        time_limit: 30.0,
        ..Default::default()
    };
    let run = attempt(
        &nonlinear(),
        &params,
        &says([0.5, 0.5]),
        Vector2::new(0.002, 0.001),
        8,
    );
    assert_eq!(run.outcome, TrialOutcome::Timeout);
    let dt = cfg().timing.dt;
    assert!(
        run.duration_s <= 30.0 + dt + 1e-9 && run.duration_s > 29.9,
        "{}",
        run.duration_s
    );
}

#[test]
fn the_force_limit_aborts_and_bounds_the_force() {
    let cfg = cfg();
    // The bound: the reading that trips the monitor is the first above the limit, so it exceeds
    // the limit by at most one cycle's rise of the force; its cycle already holds the command,
    // and the command's and the reading's delays let the force rise for at most
    // (sensor_delay + command_delay) more cycles before the hold shows, so the peak over the
    // attempt (retreat included) is at most limit + (1 + delays) × the largest one-cycle rise.
    let delays = (cfg.timing.sensor_delay + cfg.timing.command_delay) as f64;
    let params = PolicyParams::default();
    for (kind, limit) in [(linear(), 8.0), (ControllerKind::Stock, 15.0)] {
        let mut bed = cfg;
        bed.safety.max_force = limit;
        // A softer plate, so that the approach's impact stays under so low a limit (validation
        // refuses it otherwise).
        bed.contact.foundation_modulus = 1e10;
        let run = attempt_on(bed, &kind, &params, model(), Vector2::new(0.002, 0.0), 2);
        assert_eq!(run.outcome, TrialOutcome::ForceLimit, "{}", kind.name());
        let event = run.safety.unwrap();
        assert_eq!(
            (event.fault, event.reaction),
            (Fault::ForceLimit, Reaction::Retract)
        );
        let trip = run.trip_force_n.unwrap();
        let rise = run.max_force_rise_n;
        println!(
            "{}: limit {limit} N, trip {trip:.3} N, peak {:.3} N, largest rise {rise:.3} N/cycle",
            kind.name(),
            run.peak_force_n
        );
        assert!(trip > limit && trip <= limit + rise, "{trip} {rise}");
        assert!(
            run.peak_force_n <= limit + (1.0 + delays) * rise,
            "{}: peak {} limit {limit} rise {rise}",
            kind.name(),
            run.peak_force_n
        );
        // It was retracted: the tip ends above the fixture.
        assert!(run.final_tip_m[2] > 0.0, "{:?}", run.final_tip_m);
        // Without the limit the same attempt goes beyond it.
        let mut loose = params;
        loose.time_limit = 30.0;
        let mut bed = cfg;
        // Well above both limits, and still one the plate bears (validation bounds the sink).
        bed.safety.max_force = 60.0;
        let free = attempt_on(bed, &kind, &loose, model(), Vector2::new(0.002, 0.0), 2);
        assert!(free.peak_force_n > limit + 1.0, "{}", free.peak_force_n);
    }
}

/// Detects nothing.
struct Blind;

impl HoleEstimator for Blind {
    fn name(&self) -> &str {
        "blind"
    }
    fn estimate(
        &self,
        _: &Placement,
        _: &mut ChaCha8Rng,
    ) -> Result<Option<HoleEstimate>, InsertError> {
        Ok(None)
    }
}

#[test]
fn no_detection_is_a_failed_trial_with_its_reason() {
    let params = InsertParams {
        config: cfg(),
        controller: nonlinear(),
        policy: PolicyParams::default(),
        area: WorkArea::default(),
    };
    let r = run_trials(&params.check().unwrap(), model(), &Blind, 3, 1, &|| {}).unwrap();
    assert_eq!(r.successes, 0);
    assert_eq!(r.outcomes["no_detection"], 3);
    assert_eq!(r.estimator, "blind");
    assert!(
        r.records
            .iter()
            .all(|t| t.estimate.is_none() && t.path_mm.is_empty())
    );
}

#[test]
fn wilson_interval_matches_hand_computation() {
    // 8/10: p = 0.8, z² = 3.8415; centre (0.8 + 0.19207)/1.38415 = 0.71681,
    // half 1.95996·√(0.016 + 0.0096037)/1.38415 = 0.22665.
    let [lo, hi] = wilson_interval(8, 10, Z_95);
    assert!(
        (lo - 0.49016).abs() < 1e-4 && (hi - 0.94331).abs() < 1e-4,
        "{lo} {hi}"
    );
    // 20/20: [1/(1 + z²/20), 1] = [0.83887, 1].
    let [lo, hi] = wilson_interval(20, 20, Z_95);
    assert!((lo - 0.83887).abs() < 1e-4 && hi == 1.0, "{lo} {hi}");
    // 0/10: [0, z²/10/(1 + z²/10)] = [0, 0.27753].
    let [lo, hi] = wilson_interval(0, 10, Z_95);
    assert!(lo == 0.0 && (hi - 0.27753).abs() < 1e-4, "{hi}");
    assert_eq!(wilson_interval(0, 0, Z_95), [0.0, 1.0]);
}

#[test]
fn trials_do_not_depend_on_the_thread_count() {
    let params = InsertParams {
        config: cfg(),
        controller: nonlinear(),
        policy: PolicyParams {
            kind: PolicyKind::Regression,
            ..Default::default()
        },
        area: WorkArea::default(),
    };
    let est = NoisyEstimator::new(0.0015, [0.0; 2]).unwrap();
    let params = params.check().unwrap();
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let count = std::sync::atomic::AtomicU64::new(0);
        let r = pool
            .install(|| {
                run_trials(&params, model(), &est, 6, 42, &|| {
                    count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                })
            })
            .unwrap();
        assert_eq!(count.into_inner(), 6);
        serde_json::to_string(&r).unwrap()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    let r: serde_json::Value = serde_json::from_str(&one).unwrap();
    assert_eq!(r["schema_version"], 1);
    assert_eq!(r["estimator"], "noisy(sigma=1.5mm)");
    assert_eq!(r["policy"], "regression");
    assert_eq!(r["records"].as_array().unwrap().len(), 6);
}
