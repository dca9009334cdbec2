//! The insertion policy of the paper (section VI-B) as a state that steps on the control cycle's
//! samples and answers with the next cycle's action, so that it runs on any cell.
//!
//! The reference starts above the estimated hole and descends under the accommodation
//! controller. A [`SignatureWindow`] (criterion (3), the collection's [`SignatureParams`]) watches
//! f_z; when it holds, the signature is the mean compensated wrench over the window in which it
//! held, summed by the same type a collection uses, so the first signature of an attempt is the
//! one a collection would record for the same misalignment and sensor seed. The predictor's answer
//! becomes a step ([`PolicyParams::step`]); the reference moves by it laterally at
//! `lateral_speed` (lifted first with [`MoveMode::Lift`]), waits `dwell`, restarts the window and
//! repeats, until the peg inserts, a correction would take the reference more than
//! `max_divergence` from where it started, `max_corrections` have been made and the force settles
//! again, the time limit passes, or the force limit trips.
//!
//! The policy knows only what the robot knows: the pose it started from, the samples of the
//! cycle, and its own corrections. Every position it holds is in the cell's frame W and measured
//! from the robot's own start, never from the true hole. Insertion is decided from the measured
//! tip depth and lateral position, as in the collection. Every reading has been judged by the
//! control cycle's safety monitor before the policy sees it: a retract (the force limit, a
//! saturated sensor) stops the policy, freezes the accommodation controller and lifts the peg
//! straight up ([`Retreat`]), the retreat's readings still counted in the peak force; a stop (a
//! bias jump, a stream held too long) ends the attempt at once.

use nalgebra::{Vector2, Vector3, Vector6};
use pih_control::{
    Cell, ControlCycle, Fault, MAX_RAISE, Reaction, Retreat, SafetyEvent, Sample, SignatureParams,
    SignatureWindow, TrajectoryParams,
};
use pih_core::{Valid, Validate};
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
    /// A correction would have taken the reference beyond `max_divergence` of its start.
    Diverged,
    /// The force settled again after the last allowed correction.
    MaxCorrections,
    /// The time limit passed.
    Timeout,
    /// The sensed force magnitude exceeded the force limit (the peg was retracted).
    ForceLimit,
    /// The safety monitor ended the attempt for a fault of the sensor (see the run's `safety`).
    SensorFault,
    /// The hole estimator detected nothing.
    NoDetection,
}

impl TrialOutcome {
    /// All outcomes, in report order.
    pub const ALL: [Self; 7] = [
        Self::Inserted,
        Self::Diverged,
        Self::MaxCorrections,
        Self::Timeout,
        Self::ForceLimit,
        Self::SensorFault,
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
            Self::SensorFault => "sensor_fault",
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
    /// The reference's x-y position in the cell's frame W, m: the start, then the target of each
    /// correction.
    pub path_m: Vec<[f64; 2]>,
    /// Time from the start of the approach to insertion, s.
    pub time_to_insertion_s: Option<f64>,
    /// Length of the attempt from the start of the approach, s (the retreat included).
    pub duration_s: f64,
    /// Largest sensed force magnitude of the attempt (retreat included), N.
    pub peak_force_n: f64,
    /// The magnitude of the reading that tripped the force limit, N.
    pub trip_force_n: Option<f64>,
    /// The safety event that ended the attempt (a retract or a stop), if one did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<SafetyEvent>,
    /// Largest increase of the sensed force magnitude from one control cycle to the next, N.
    pub max_force_rise_n: f64,
    /// The measured tip position at the end, W, m.
    pub final_tip_m: [f64; 3],
    /// The last command sent (W; m, rotation vector in rad): where a real cell's next move
    /// starts from.
    pub final_command: Vector6<f64>,
}

/// What the policy asks of the next control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Step the accommodation controller; move the lateral (and vertical) offset by this, W, m.
    Accommodate(Vector3<f64>),
    /// Hold the accommodation controller's command (a retreat in position control) and move the
    /// offset by this, W, m.
    Hold(Vector3<f64>),
    /// The attempt is over: [`PolicyState::finish`] tells how.
    Done,
}

enum Phase {
    /// Waiting for the force to settle; the window runs.
    Settling,
    /// Moving the reference towards `target` (W's x-y, m), after lifting it as `lift` says.
    Moving { target: Vector2<f64>, lift: Lift },
    /// Waiting until the sample `until` after a move.
    Dwelling { until: u64 },
    /// Retreating after the safety monitor asked for it.
    Retreating(Retreat),
    /// Over.
    Done,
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

/// The policy during one attempt: its phase, its window on the force and what it did so far.
pub struct PolicyState {
    params: PolicyParams,
    window: SignatureWindow,
    /// The retreat after a retract, as the cycle's safety monitor configures it.
    retreat: Retreat,
    /// The reference's x-y where the attempt started (W, m).
    start: Vector2<f64>,
    /// The target of the last correction (W's x-y, m).
    target: Vector2<f64>,
    phase: Phase,
    /// Samples seen; the index of the next one.
    seen: u64,
    max_steps: u64,
    dt: f64,
    /// Time of the end of the tare, s.
    t0: f64,
    insertion_depth: f64,
    insertion_radius: f64,
    approach: f64,
    raised: f64,
    corrections: Vec<Correction>,
    path: Vec<[f64; 2]>,
    outcome: Option<TrialOutcome>,
    time_to_insertion: Option<f64>,
    last_force: f64,
    max_rise: f64,
    peak: f64,
    safety: Option<SafetyEvent>,
    last: Option<Sample>,
}

impl PolicyState {
    /// The policy for an attempt whose control cycle `cycle` has just finished its tare (its
    /// start pose, measured noise, period and motion start), under the reference `trajectory`.
    pub fn new<C: Cell>(
        params: &Valid<PolicyParams>,
        trajectory: &TrajectoryParams,
        cycle: &ControlCycle<C>,
    ) -> Result<Self, InsertError> {
        let dt = cycle.dt();
        let signature: &SignatureParams = &params.signature;
        signature.check_period(dt)?;
        let criterion = signature.convergence(dt, cycle.tare_noise()[2]).check()?;
        let start_pose = cycle.start_pose();
        let start = Vector2::new(start_pose.x, start_pose.y);
        Ok(Self {
            params: **params,
            window: SignatureWindow::new(criterion),
            retreat: Retreat::new(cycle.monitor().params(), dt),
            start,
            target: start,
            phase: Phase::Settling,
            seen: 0,
            max_steps: (params.time_limit / dt).ceil() as u64,
            dt,
            t0: cycle.motion_start(),
            insertion_depth: trajectory.insertion_depth,
            insertion_radius: trajectory.insertion_radius,
            approach: trajectory.speed * dt,
            raised: 0.0,
            corrections: Vec::new(),
            path: vec![[start.x, start.y]],
            outcome: None,
            time_to_insertion: None,
            last_force: 0.0,
            max_rise: 0.0,
            peak: 0.0,
            safety: None,
            last: None,
        })
    }

    /// Takes the sample of the cycle just run and returns what the next cycle should do; the
    /// predictor is asked when the force has settled.
    pub fn on_sample(
        &mut self,
        s: &Sample,
        predictor: &dyn MisalignmentPredictor,
    ) -> Result<Action, InsertError> {
        self.last = Some(*s);
        let force = s.wrench.fixed_rows::<3>(0).norm();
        if force.is_finite() && !s.held() {
            self.peak = self.peak.max(force);
        }
        if let Phase::Retreating(mut retreat) = self.phase {
            return Ok(match retreat.after(s.wrench[2]) {
                Some(next) => {
                    self.phase = Phase::Retreating(retreat);
                    Action::Hold(next)
                }
                None => self.end_now(),
            });
        }
        if matches!(self.phase, Phase::Done) {
            return Ok(Action::Done);
        }
        let step = self.seen;
        self.seen += 1;
        if force.is_finite() && !s.held() {
            self.max_rise = self.max_rise.max(force - self.last_force);
            self.last_force = force;
        }
        if let Some(e) = s.safety {
            match e.reaction {
                Reaction::Retract | Reaction::Stop => {
                    self.safety = Some(e);
                    self.outcome = Some(match e.fault {
                        Fault::ForceLimit => TrialOutcome::ForceLimit,
                        _ => TrialOutcome::SensorFault,
                    });
                    if e.reaction == Reaction::Stop {
                        return Ok(self.end_now());
                    }
                    self.phase = Phase::Retreating(self.retreat);
                    return Ok(Action::Hold(self.retreat.first()));
                }
                // A held reading is nothing to act on; the attempt's clock still runs.
                Reaction::Hold => return Ok(self.timeout_or(Action::Accommodate(Vector3::zeros()))),
                Reaction::Clamp => {}
            }
        }
        if self.is_inserted(s) {
            self.time_to_insertion = Some(s.t - self.t0);
            return Ok(self.end(TrialOutcome::Inserted));
        }
        let action = self.act(s, step, predictor)?;
        Ok(self.timeout_or(action))
    }

    /// `action`, unless the time limit has passed.
    fn timeout_or(&mut self, action: Action) -> Action {
        if self.outcome.is_none() && self.seen >= self.max_steps {
            return self.end(TrialOutcome::Timeout);
        }
        action
    }

    /// Whether the measured tip is deeper than the insertion depth and within the insertion
    /// radius of where the attempt started.
    fn is_inserted(&self, s: &Sample) -> bool {
        let lateral = (Vector2::new(s.pose.x, s.pose.y) - self.start).norm();
        s.pose.z < -self.insertion_depth && lateral <= self.insertion_radius
    }

    /// The phase's work for sample `s`, the `step`-th of the attempt.
    fn act(
        &mut self,
        s: &Sample,
        step: u64,
        predictor: &dyn MisalignmentPredictor,
    ) -> Result<Action, InsertError> {
        let none = Action::Accommodate(Vector3::zeros());
        let p = &self.params;
        match self.phase {
            Phase::Settling => {
                let Some(settled) = self.window.push(&s.wrench).filter(|w| w.converged) else {
                    return Ok(none);
                };
                if self.corrections.len() >= p.max_corrections {
                    return Ok(self.end(TrialOutcome::MaxCorrections));
                }
                let signature = settled.mean_wrench;
                let sig6: [f64; 6] = std::array::from_fn(|i| signature[i]);
                let prediction = predictor.predict(&sig6)?;
                let step_m = p.step(&prediction);
                let next = self.target + Vector2::new(step_m[0], step_m[1]);
                self.corrections.push(Correction {
                    t_s: s.t + self.dt - self.t0,
                    signature: sig6,
                    prediction,
                    step_m,
                });
                if (next - self.start).norm() > p.max_divergence {
                    return Ok(self.end(TrialOutcome::Diverged));
                }
                self.target = next;
                self.path.push([next.x, next.y]);
                let lift = match p.move_mode {
                    MoveMode::Slide => Lift::Done,
                    MoveMode::Lift => Lift::Clearing,
                };
                self.phase = Phase::Moving { target: next, lift };
                Ok(none)
            }
            Phase::Moving { target, lift } => {
                let rise = p.lift_speed * self.dt;
                match lift {
                    // Rise until the contact lets go (at most MAX_RAISE over the attempt).
                    Lift::Clearing => {
                        if s.wrench[2] >= p.signature.contact_force && self.raised < MAX_RAISE {
                            self.raised += rise;
                            return Ok(Action::Accommodate(Vector3::new(0.0, 0.0, rise)));
                        }
                        let lift = Lift::Extra(p.lift);
                        self.phase = Phase::Moving { target, lift };
                        return Ok(none);
                    }
                    Lift::Extra(left) if left > 0.0 => {
                        let dz = rise.min(left);
                        let lift = Lift::Extra(left - dz);
                        self.phase = Phase::Moving { target, lift };
                        return Ok(Action::Accommodate(Vector3::new(0.0, 0.0, dz)));
                    }
                    _ => {}
                }
                // Where the reference is now: its start plus the offsets sent so far.
                let here = Vector2::new(s.reference.x, s.reference.y);
                let to_go = target - here;
                let dist = to_go.norm();
                if dist <= 1e-12 {
                    let until = step + (p.dwell / self.dt).round() as u64;
                    self.phase = Phase::Dwelling { until };
                    return Ok(none);
                }
                let d = to_go * ((p.lateral_speed * self.dt).min(dist) / dist);
                // Lifted: hold the height against the controller's approach meanwhile.
                let hold = if matches!(lift, Lift::Done) {
                    0.0
                } else {
                    self.approach
                };
                Ok(Action::Accommodate(Vector3::new(d.x, d.y, hold)))
            }
            Phase::Dwelling { until } => {
                if step >= until {
                    self.window.restart();
                    self.phase = Phase::Settling;
                }
                Ok(none)
            }
            Phase::Retreating(_) | Phase::Done => Ok(Action::Done),
        }
    }

    fn end(&mut self, outcome: TrialOutcome) -> Action {
        self.outcome = Some(outcome);
        self.end_now()
    }

    fn end_now(&mut self) -> Action {
        self.phase = Phase::Done;
        Action::Done
    }

    /// How the attempt went (the outcome is a timeout if it had not ended).
    pub fn finish(self) -> PolicyRun {
        let last = self.last;
        let end = last.map_or(self.t0, |s| s.t + self.dt);
        let tip = last.map_or(Vector6::zeros(), |s| s.pose);
        let command = last.map_or(Vector6::zeros(), |s| s.command);
        PolicyRun {
            outcome: self.outcome.unwrap_or(TrialOutcome::Timeout),
            corrections: self.corrections,
            path_m: self.path,
            time_to_insertion_s: self.time_to_insertion,
            duration_s: end - self.t0,
            peak_force_n: self.peak,
            trip_force_n: self
                .safety
                .filter(|e| e.fault == Fault::ForceLimit)
                .map(|e| e.value),
            safety: self.safety,
            max_force_rise_n: self.max_rise,
            final_tip_m: [tip.x, tip.y, tip.z],
            final_command: command,
        }
    }
}

/// Runs one attempt of the policy on the control cycle `cycle` (tare done), under `trajectory`,
/// asking `predictor` at each settled signature.
pub fn run_policy<C: Cell>(
    mut cycle: ControlCycle<C>,
    params: &Valid<PolicyParams>,
    trajectory: &TrajectoryParams,
    predictor: &dyn MisalignmentPredictor,
) -> Result<PolicyRun, InsertError> {
    let mut policy = PolicyState::new(params, trajectory, &cycle)?;
    if policy.max_steps == 0 {
        return Ok(policy.finish());
    }
    let mut action = Action::Accommodate(Vector3::zeros());
    loop {
        let sample = match action {
            Action::Accommodate(d) => cycle.step(&d)?,
            Action::Hold(d) => cycle.step_frozen(&d)?,
            Action::Done => break,
        };
        action = policy.on_sample(&sample, predictor)?;
    }
    Ok(policy.finish())
}
