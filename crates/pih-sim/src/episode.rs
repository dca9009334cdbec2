//! One insertion attempt: the robot-side application around the plant. It tares the sensor at
//! rest, then advances a reference along -z at constant velocity through the chosen controller,
//! compensating each reading for bias and tool weight as a real cell does, until the attempt's
//! duration runs out, the peg is inserted, or an observer asks it to stop.

use nalgebra::{Vector2, Vector6};
use pih_control::{
    AnyController, ControlInput, Controller, ControllerKind, StepStatus, Tare, WindowAccumulator,
    WrenchCompensation,
};

use crate::config::TestBedConfig;
use crate::error::SimError;
use crate::fixture::HolePlate;
use crate::testbed::TestBed;

/// Where the hole is and how far the attempt starts from it, W's x-y plane, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// True position of the hole's axis (unknown to the controller).
    pub hole: Vector2<f64>,
    /// Misalignment e: the peg axis' position minus the hole axis' position at the start.
    pub misalignment: Vector2<f64>,
}

impl Scenario {
    /// A hole at the origin and the given misalignment (m).
    pub fn misaligned(ex: f64, ey: f64) -> Self {
        Self {
            hole: Vector2::zeros(),
            misalignment: Vector2::new(ex, ey),
        }
    }
}

/// What the application knows and sends in one control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Control index k since the start of the attempt (tare included).
    pub k: u64,
    /// Time since the start of the attempt, s.
    pub t: f64,
    /// Reference pose x_r[k] (W; m, rad).
    pub reference: Vector6<f64>,
    /// Commanded pose x_c[k] (W; m, rad).
    pub command: Vector6<f64>,
    /// Measured pose of the tip's centre (W; m, rad).
    pub pose: Vector6<f64>,
    /// Compensated sensor wrench (bias and tool weight removed), S, N and N·m about S's origin.
    pub wrench: Vector6<f64>,
    /// Whether the controller held its command on a non-finite reading.
    pub status: StepStatus,
}

/// Whether an observer wants the attempt to go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// End the attempt after this sample.
    Stop,
}

/// How an attempt ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Control cycles run, tare included.
    pub steps: u64,
    /// Length of the attempt, s.
    pub duration: f64,
    /// Whether the tip went deeper than the insertion depth (as the robot measures it).
    pub inserted: bool,
    /// When it did, s.
    pub insertion_time: Option<f64>,
    /// Largest magnitude of the compensated sensed force, N.
    pub peak_force: f64,
    /// Mean compensated wrench over the last second of the attempt (or all of it if shorter), S.
    pub steady_wrench: Vector6<f64>,
    /// Cycles in which the controller held its command on a non-finite reading.
    pub held_steps: u64,
}

/// Length of the window that `Outcome::steady_wrench` averages over, s.
pub const STEADY_WINDOW: f64 = 1.0;

/// A running attempt.
#[derive(Debug, Clone)]
pub struct Episode {
    bed: TestBed<HolePlate>,
    controller: AnyController,
    compensation: WrenchCompensation,
    reference: Vector6<f64>,
    increment: Vector6<f64>,
    reading: Vector6<f64>,
    k: u64,
    steps: u64,
    dt: f64,
    insertion_depth: f64,
    window: Vec<Vector6<f64>>,
    window_len: usize,
    window_head: usize,
    peak_force: f64,
    held: u64,
    inserted_at: Option<f64>,
    done: bool,
    tare_noise: Vector6<f64>,
    motion_start: f64,
}

impl Episode {
    /// Sets up the test bed for `scenario`, runs the tare, and readies `kind` at the start pose.
    pub fn new(
        cfg: &TestBedConfig,
        kind: &ControllerKind,
        scenario: &Scenario,
        seed: u64,
    ) -> Result<Self, SimError> {
        let Prepared {
            bed,
            controller,
            compensation,
            start,
            reading,
            tare_steps,
            tare_noise,
        } = prepare(cfg, kind, scenario, seed)?;
        let dt = cfg.timing.dt;
        let window_len = ((STEADY_WINDOW / dt).round() as usize).max(1);
        Ok(Self {
            bed,
            controller,
            compensation,
            reference: start,
            increment: Vector6::new(0.0, 0.0, -cfg.trajectory.speed * dt, 0.0, 0.0, 0.0),
            reading,
            k: tare_steps + 1,
            steps: cfg.control_steps() as u64,
            dt,
            insertion_depth: cfg.trajectory.insertion_depth,
            window: vec![Vector6::zeros(); window_len],
            window_len: 0,
            window_head: 0,
            peak_force: 0.0,
            held: 0,
            inserted_at: None,
            done: false,
            tare_noise,
            motion_start: (tare_steps + 1) as f64 * dt,
        })
    }

    /// One control cycle; `None` once the attempt is over.
    pub fn step(&mut self) -> Option<Sample> {
        if self.done || self.k >= self.steps {
            self.done = true;
            return None;
        }
        let rot = self.bed.state().orientation.to_rotation_matrix();
        let wrench_s = self.compensation.compensate(&self.reading, &rot);
        let wrench_w = self.compensation.to_base(&wrench_s, &rot);
        self.reference += self.increment;
        let out = self.controller.step(&ControlInput {
            reference_increment: self.increment,
            wrench: wrench_w,
        });
        if out.status == StepStatus::HeldNonFiniteInput {
            self.held += 1;
        }
        self.reading = self.bed.step(&out.command);
        let t = self.k as f64 * self.dt;
        let pose = self.bed.pose();
        let force = wrench_s.fixed_rows::<3>(0).norm();
        if force.is_finite() {
            self.peak_force = self.peak_force.max(force);
        }
        self.window[self.window_head] = wrench_s;
        self.window_head = (self.window_head + 1) % self.window.len();
        self.window_len = (self.window_len + 1).min(self.window.len());
        if pose.z < -self.insertion_depth && self.inserted_at.is_none() {
            self.inserted_at = Some(t);
            self.done = true;
        }
        let sample = Sample {
            k: self.k,
            t,
            reference: self.reference,
            command: out.command,
            pose,
            wrench: wrench_s,
            status: out.status,
        };
        self.k += 1;
        Some(sample)
    }

    /// Ends the attempt early (an observer's stop condition).
    pub fn stop(&mut self) {
        self.done = true;
    }

    /// Runs to the end, handing each sample to `observe`.
    pub fn run(mut self, mut observe: impl FnMut(&Sample) -> Flow) -> Outcome {
        while let Some(s) = self.step() {
            if observe(&s) == Flow::Stop {
                self.stop();
            }
        }
        self.outcome()
    }

    /// How the attempt stands now.
    pub fn outcome(&self) -> Outcome {
        let n = self.window_len.max(1) as f64;
        let steady = self
            .window
            .iter()
            .take(self.window_len)
            .sum::<Vector6<f64>>()
            / n;
        Outcome {
            steps: self.k,
            duration: self.k as f64 * self.dt,
            inserted: self.inserted_at.is_some(),
            insertion_time: self.inserted_at,
            peak_force: self.peak_force,
            steady_wrench: steady,
            held_steps: self.held,
        }
    }

    /// Standard deviation of each raw sensor axis during the tare (the robot's estimate of the
    /// sensor's noise), N and N·m.
    pub fn tare_noise(&self) -> &Vector6<f64> {
        &self.tare_noise
    }

    /// Time at which the reference starts to move (the end of the tare), s.
    pub fn motion_start(&self) -> f64 {
        self.motion_start
    }

    /// The plant (ground truth, for tests and analysis).
    pub fn test_bed(&self) -> &TestBed<HolePlate> {
        &self.bed
    }

    /// The controller.
    pub fn controller(&self) -> &AnyController {
        &self.controller
    }
}

/// Runs one attempt to its end.
pub fn run_episode(
    cfg: &TestBedConfig,
    kind: &ControllerKind,
    scenario: &Scenario,
    seed: u64,
    observe: impl FnMut(&Sample) -> Flow,
) -> Result<Outcome, SimError> {
    Ok(Episode::new(cfg, kind, scenario, seed)?.run(observe))
}

/// The test bed and controller of an attempt after the tare: what [`Episode`] and
/// [`crate::attempt::Attempt`] both start from, so that the two give the same samples.
pub(crate) struct Prepared {
    pub(crate) bed: TestBed<HolePlate>,
    pub(crate) controller: AnyController,
    pub(crate) compensation: WrenchCompensation,
    /// The start pose (W; m, rad): above the hole by the misalignment, at the start height.
    pub(crate) start: Vector6<f64>,
    /// The last reading of the tare, the first the controller sees.
    pub(crate) reading: Vector6<f64>,
    pub(crate) tare_steps: u64,
    /// Standard deviation of each wrench component at rest, in the sensor's units.
    pub(crate) tare_noise: Vector6<f64>,
}

/// Sets up the test bed for `scenario`, holds the peg still at the start pose while the sensor
/// is tared (its bias, the tool's weight and its noise estimated, as a real cell does), and
/// readies `kind` there.
pub(crate) fn prepare(
    cfg: &TestBedConfig,
    kind: &ControllerKind,
    scenario: &Scenario,
    seed: u64,
) -> Result<Prepared, SimError> {
    cfg.validate()?;
    let start_xy = scenario.hole + scenario.misalignment;
    let start = Vector6::new(
        start_xy.x,
        start_xy.y,
        cfg.trajectory.start_height,
        0.0,
        0.0,
        0.0,
    );
    let mut bed = TestBed::new(cfg, HolePlate::new(&cfg.hole, scenario.hole), &start, seed)?;
    let dt = cfg.timing.dt;
    let mut tare = Tare::with_tool(cfg.sensor.tool)?;
    let tare_steps = (cfg.trajectory.tare_time / dt).round() as u64;
    let mut reading = bed.step(&start);
    let mut noise = [WindowAccumulator::default(); 6];
    for _ in 0..tare_steps {
        tare.add(&reading, &bed.state().orientation.to_rotation_matrix());
        for (acc, x) in noise.iter_mut().zip(reading.iter()) {
            acc.push(*x);
        }
        reading = bed.step(&start);
    }
    let tare_noise = Vector6::from_fn(|i, _| 0.5 * noise[i].stats(0).two_sigma);
    let compensation = WrenchCompensation::from_tare(&tare).unwrap_or(WrenchCompensation {
        tool: cfg.sensor.tool,
        bias: Vector6::zeros(),
    });
    let mut controller = kind.build()?;
    controller.reset(start);
    Ok(Prepared {
        bed,
        controller,
        compensation,
        start,
        reading,
        tare_steps,
        tare_noise,
    })
}
