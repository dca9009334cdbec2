//! One insertion attempt under the policy (paper VI-B), in the hole's frame H (origin on the
//! hole's axis at the fixture's top, axes parallel to W's; the hole plate is axisymmetric, so the
//! fixture's yaw does not change the contact).
//!
//! The reference starts above the estimated hole, `misalignment` = estimate − truth away from
//! the hole's axis, and descends under the accommodation controller. The convergence detector
//! (criterion (3), the collection's [`pih_sim::SignatureParams`]) watches f_z; when it holds, the
//! signature is the mean compensated wrench over the window in which it held, summed exactly as
//! [`pih_sim::record_signature`] sums it, so the first signature of an attempt is the one a
//! collection would record for the same misalignment and sensor seed. The predictor's answer
//! becomes a step ([`PolicyParams::step`]); the reference moves by it laterally at
//! `lateral_speed` (raised by `lift` meanwhile, 0 by default: the peg keeps pressing), waits
//! `dwell`, restarts the detector and repeats, until the peg inserts, a correction would take
//! the reference more than `max_divergence` from the first estimate, `max_corrections` have been
//! made and the force settles again, the time limit passes, or the force limit trips.
//!
//! Insertion is decided from the robot's measured tip depth, as in the collection. Every sensed
//! wrench goes through the [`ForceLimit`] monitor first; a violation stops the policy, freezes
//! the accommodation controller and lifts the peg straight up at `retract_speed` until the
//! contact lets go and then by `retract_height`, the retreat's readings still counted in the
//! peak force.

use nalgebra::{Vector2, Vector3, Vector6};
use pih_control::{
    ControllerKind, ConvergenceDetector, ConvergenceParams, ForceLimit, eta_from_noise,
};
use pih_sim::{Attempt, Sample, Scenario, TestBedConfig};
use serde::{Deserialize, Serialize};

use crate::error::InsertError;
use crate::params::{MoveMode, PolicyParams};
use crate::predictor::{MisalignmentPrediction, MisalignmentPredictor};

/// How an attempt ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialOutcome {
    /// The measured tip went deeper than the insertion depth.
    Inserted,
    /// A correction would have taken the reference beyond `max_divergence` of the first estimate.
    Diverged,
    /// The force settled again after the last allowed correction.
    MaxCorrections,
    /// The time limit passed.
    Timeout,
    /// The sensed force magnitude exceeded the force limit (the peg was retracted).
    ForceLimit,
    /// The hole estimator detected nothing.
    NoDetection,
}

impl TrialOutcome {
    /// All outcomes, in report order.
    pub const ALL: [Self; 6] = [
        Self::Inserted,
        Self::Diverged,
        Self::MaxCorrections,
        Self::Timeout,
        Self::ForceLimit,
        Self::NoDetection,
    ];

    /// The name written in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Inserted => "inserted",
            Self::Diverged => "diverged",
            Self::MaxCorrections => "max_corrections",
            Self::Timeout => "timeout",
            Self::ForceLimit => "force_limit",
            Self::NoDetection => "no_detection",
        }
    }
}

/// One correction: what the policy saw and did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Correction {
    /// When the force settled, s from the start of the approach (the end of the tare).
    pub t_s: f64,
    /// The settled signature [fx, fy, fz, mx, my, mz], sensor frame, N and N·m.
    pub signature: [f64; 6],
    /// The predictor's answer.
    pub prediction: MisalignmentPrediction,
    /// The step of the reference, W's x-y, m.
    pub step_m: [f64; 2],
}

/// The result of one attempt under the policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyRun {
    /// How it ended.
    pub outcome: TrialOutcome,
    /// The corrections made, in order.
    pub corrections: Vec<Correction>,
    /// The reference's x-y position in the hole frame H, m: the initial misalignment, then the
    /// target of each correction.
    pub path_m: Vec<[f64; 2]>,
    /// Time from the start of the approach to insertion, s.
    pub time_to_insertion_s: Option<f64>,
    /// Length of the attempt from the start of the approach, s (the retreat included).
    pub duration_s: f64,
    /// Largest sensed force magnitude of the attempt (retreat included), N.
    pub peak_force_n: f64,
    /// The magnitude of the reading that tripped the force limit, N.
    pub trip_force_n: Option<f64>,
    /// Largest increase of the sensed force magnitude from one control cycle to the next, N.
    pub max_force_rise_n: f64,
    /// The measured tip position at the end, H, m.
    pub final_tip_m: [f64; 3],
}

enum Phase {
    /// Waiting for the force to settle; the detector runs.
    Settling,
    /// Moving the reference towards `target` (H's x-y, m), after lifting it as `lift` says.
    Moving { target: Vector2<f64>, lift: Lift },
    /// Waiting until the cycle `until` after a move.
    Dwelling { until: u64 },
}

/// The lift before a lateral move.
#[derive(Clone, Copy)]
enum Lift {
    /// Rising until the sensed f_z falls below the contact force.
    Clearing,
    /// Rising by this much more, m.
    Extra(f64),
    /// Lifted (or sliding): move laterally.
    Done,
}

/// Most the reference is raised to clear the contact over one attempt, m.
const MAX_RAISE: f64 = 0.05;

struct Window {
    detector: ConvergenceDetector,
    sum: Vector6<f64>,
    n: usize,
}

impl Window {
    fn restart(&mut self) {
        self.detector.reset();
        self.sum = Vector6::zeros();
        self.n = 0;
    }

    /// Adds a sample; the signature when the criterion holds with this sample's window.
    fn push(&mut self, s: &Sample) -> Option<Vector6<f64>> {
        self.sum += s.wrench;
        self.n += 1;
        let w = self.detector.push(s.wrench[2])?;
        let mean = self.sum / self.n as f64;
        (self.sum, self.n) = (Vector6::zeros(), 0);
        self.detector
            .converged()
            .is_some_and(|c| c.index == w.index)
            .then_some(mean)
    }
}

/// Runs one attempt of the policy: the plant's hole at the origin of H, the reference starting
/// above `misalignment` (estimate − truth, m), the sensor's noise from `sensor_seed`.
pub fn run_policy(
    cfg: &TestBedConfig,
    kind: &ControllerKind,
    params: &PolicyParams,
    predictor: &dyn MisalignmentPredictor,
    misalignment: Vector2<f64>,
    sensor_seed: u64,
) -> Result<PolicyRun, InsertError> {
    let dt = cfg.timing.dt;
    params.validate(dt)?;
    if !(misalignment.x.is_finite() && misalignment.y.is_finite()) {
        return Err(InsertError::invalid(
            "misalignment",
            format!("[{}, {}]", misalignment.x, misalignment.y),
            "finite numbers (m)",
        ));
    }
    let scenario = Scenario {
        hole: Vector2::zeros(),
        misalignment,
    };
    let mut attempt = Attempt::new(cfg, kind, &scenario, sensor_seed)?;
    let sig = &params.signature;
    let window_steps = sig.window_steps(dt);
    let eta = sig
        .eta
        .unwrap_or_else(|| eta_from_noise(attempt.tare_noise()[2], window_steps))
        .max(f64::MIN_POSITIVE);
    let mut window = Window {
        detector: ConvergenceDetector::new(ConvergenceParams {
            window: window_steps,
            eta,
            consecutive: sig.consecutive,
            min_mean: sig.contact_force,
        })?,
        sum: Vector6::zeros(),
        n: 0,
    };
    let mut monitor = ForceLimit::new(params.force_limit)?;
    let t0 = attempt.motion_start();
    let max_steps = (params.time_limit / dt).ceil() as u64;
    let lateral_step = params.lateral_speed * dt;
    let dwell_steps = (params.dwell / dt).round() as u64;
    let rise = params.retract_speed * dt;
    let approach = cfg.trajectory.speed * dt;
    let mut raised = 0.0;

    let mut phase = Phase::Settling;
    let mut corrections = Vec::new();
    let mut path_m = vec![[misalignment.x, misalignment.y]];
    let mut target = misalignment;
    let mut outcome = None;
    let mut time_to_insertion_s = None;
    let mut last_force = 0.0f64;
    let mut max_rise = 0.0f64;
    let mut last = None;
    let mut increment = Vector3::zeros();

    for step in 0..max_steps {
        let s = attempt.step(&increment);
        increment = Vector3::zeros();
        let force = s.wrench.fixed_rows::<3>(0).norm();
        if force.is_finite() {
            max_rise = max_rise.max(force - last_force);
            last_force = force;
        }
        last = Some(s);
        if monitor.check(&s.wrench).is_violation() {
            outcome = Some(TrialOutcome::ForceLimit);
            break;
        }
        if attempt.is_inserted(&s) {
            outcome = Some(TrialOutcome::Inserted);
            time_to_insertion_s = Some(s.t - t0);
            break;
        }
        match phase {
            Phase::Settling => {
                let Some(signature) = window.push(&s) else {
                    continue;
                };
                if corrections.len() >= params.max_corrections {
                    outcome = Some(TrialOutcome::MaxCorrections);
                    break;
                }
                let sig6: [f64; 6] = std::array::from_fn(|i| signature[i]);
                let prediction = predictor.predict(&sig6)?;
                let step_m = params.step(&prediction);
                let next = target + Vector2::new(step_m[0], step_m[1]);
                corrections.push(Correction {
                    t_s: s.t + dt - t0,
                    signature: sig6,
                    prediction,
                    step_m,
                });
                if (next - misalignment).norm() > params.max_divergence {
                    outcome = Some(TrialOutcome::Diverged);
                    break;
                }
                target = next;
                path_m.push([target.x, target.y]);
                phase = Phase::Moving {
                    target,
                    lift: match params.move_mode {
                        MoveMode::Slide => Lift::Done,
                        MoveMode::Lift => Lift::Clearing,
                    },
                };
            }
            Phase::Moving { target: goal, lift } => {
                match lift {
                    // Rise until the contact lets go (at most MAX_RAISE over the attempt).
                    Lift::Clearing => {
                        if s.wrench[2] >= params.signature.contact_force && raised < MAX_RAISE {
                            increment = Vector3::new(0.0, 0.0, rise);
                            raised += rise;
                        } else {
                            phase = Phase::Moving {
                                target: goal,
                                lift: Lift::Extra(params.lift),
                            };
                        }
                        continue;
                    }
                    Lift::Extra(left) if left > 0.0 => {
                        let dz = rise.min(left);
                        increment = Vector3::new(0.0, 0.0, dz);
                        phase = Phase::Moving {
                            target: goal,
                            lift: Lift::Extra(left - dz),
                        };
                        continue;
                    }
                    _ => {}
                }
                let offset = attempt.offset();
                let here = misalignment + Vector2::new(offset.x, offset.y);
                let to_go = goal - here;
                let dist = to_go.norm();
                if dist <= 1e-12 {
                    phase = Phase::Dwelling {
                        until: step + dwell_steps,
                    };
                } else {
                    let d = to_go * (lateral_step.min(dist) / dist);
                    // Lifted: hold the height against the controller's approach meanwhile.
                    let hold = if matches!(lift, Lift::Done) {
                        0.0
                    } else {
                        approach
                    };
                    increment = Vector3::new(d.x, d.y, hold);
                }
            }
            Phase::Dwelling { until } => {
                if step >= until {
                    window.restart();
                    phase = Phase::Settling;
                }
            }
        }
    }
    let outcome = outcome.unwrap_or(TrialOutcome::Timeout);
    if outcome == TrialOutcome::ForceLimit {
        // The retreat, in position control: up until the contact lets go (the sensed f_z below
        // the contact force, at most MAX_RAISE), then by retract_height.
        let dz = params.retract_speed * dt;
        let mut up = 0.0;
        let mut extra = 0.0;
        while extra < params.retract_height && up < MAX_RAISE + params.retract_height {
            let s = attempt.step_frozen(&Vector3::new(0.0, 0.0, dz));
            up += dz;
            if s.wrench[2] < params.signature.contact_force || up >= MAX_RAISE {
                extra += dz;
            }
            monitor.check(&s.wrench);
            last = Some(s);
        }
    }
    let end = last.map_or(t0, |s| s.t + dt);
    let tip = last.map_or(Vector6::zeros(), |s| s.pose);
    Ok(PolicyRun {
        outcome,
        corrections,
        path_m,
        time_to_insertion_s,
        duration_s: end - t0,
        peak_force_n: monitor.peak(),
        trip_force_n: monitor.first_violation(),
        max_force_rise_n: max_rise,
        final_tip_m: [tip.x, tip.y, tip.z],
    })
}
