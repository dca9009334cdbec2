//! Runs a few trials with a model file and prints each correction (a development aid).
//!
//! `cargo run --release -p pih-insert --example insert_probe -- MODEL_JSON CONTROLLER POLICY N SIGMA_MM [slide|lift] [LIFT_MM]`

use std::error::Error;

use pih_insert::{
    InsertParams, MoveMode, NoisyEstimator, PolicyKind, PolicyParams, WorkArea, run_trials,
};
use pih_learn::MisalignmentModel;
use pih_sim::TestBedConfig;

fn main() -> Result<(), Box<dyn Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let model: MisalignmentModel = serde_json::from_str(&std::fs::read_to_string(&a[0])?)?;
    let config = TestBedConfig::default();
    let controller = config.controllers.kind(&a[1])?;
    let kind = if a[2] == "regression" {
        PolicyKind::Regression
    } else {
        PolicyKind::Classifier
    };
    let n: u64 = a[3].parse()?;
    let sigma: f64 = a[4].parse::<f64>()? * 1e-3;
    let move_mode = if a.get(5).is_some_and(|m| m == "slide") {
        MoveMode::Slide
    } else {
        MoveMode::Lift
    };
    let lift: f64 = a.get(6).map_or(Ok(0.5), |s| s.parse::<f64>())? * 1e-3;
    let params = InsertParams {
        config,
        controller,
        policy: PolicyParams {
            kind,
            lift,
            move_mode,
            ..Default::default()
        },
        area: WorkArea::default(),
    };
    let est = NoisyEstimator::new(sigma, [0.0; 2])?;
    let t = std::time::Instant::now();
    let r = run_trials(&params, &model, &est, n, 1, &|| {})?;
    let verbose = n <= 20;
    for rec in &r.records {
        if verbose || rec.outcome != pih_insert::TrialOutcome::Inserted {
            println!(
                "trial {} e0 {:?} -> {:?} after {} corr, t {:?}, peak {:.1}",
                rec.trial,
                rec.initial_misalignment_mm,
                rec.outcome,
                rec.corrections,
                rec.time_to_insertion_s,
                rec.peak_force_n
            );
            for s in &rec.steps {
                println!(
                    "   t {:6.2} sig [{:7.3} {:7.3} {:6.2} {:7.4} {:7.4}] p [{:.2} {:.2}] m [{:5.2} {:5.2}] sd [{:.2} {:.2}] step {:?}",
                    s.t_s,
                    s.signature[0],
                    s.signature[1],
                    s.signature[2],
                    s.signature[3],
                    s.signature[4],
                    s.p_positive[0],
                    s.p_positive[1],
                    s.mean_mm[0],
                    s.mean_mm[1],
                    s.std_mm[0],
                    s.std_mm[1],
                    s.step_mm
                );
            }
            println!("   path {:?}", rec.path_mm);
        }
    }
    println!(
        "{} {} {}: success {}/{} ({:.3}, ci {:?}), mean corr {:?}, mean t {:?}, peak {:?}, outcomes {:?}, {:.1} s",
        r.controller,
        r.policy,
        r.estimator,
        r.successes,
        r.trials,
        r.success_rate,
        r.success_ci95,
        r.mean_corrections,
        r.mean_time_to_insertion_s,
        r.peak_force_n,
        r.outcomes,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
