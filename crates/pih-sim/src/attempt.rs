//! An insertion attempt that an insertion policy steers: the same set-up, tare and accommodation
//! control as [`crate::episode::Episode`], plus a translational offset of the reference that the
//! policy moves while the peg is in contact (lateral corrections, a retreat).
//!
//! The accommodation controller keeps running on the attempt's own vertical reference (−z at the
//! configured speed), exactly as in a collection, so it keeps pressing the peg onto the fixture;
//! the policy's offset o is added to its command: x_c = x_c,accommodation + [o; 0]. The offset is
//! kept out of the controller because the nonlinear controller scales its whole reference
//! increment by (1 − α), which would stall a lateral move as soon as the peg presses; the
//! linear controller, with zero gain on x and y, gives the same command either way.
//!
//! With a zero offset every sample equals the one [`crate::episode::Episode`] produces for the
//! same configuration, scenario and seed, bit for bit; so a policy sees the same signatures the
//! models were trained on until it moves. The attempt has no end of its own: the policy decides
//! when to stop. [`Attempt::step`] is allocation-free.

use nalgebra::{Vector2, Vector3, Vector6};
use pih_control::{AnyController, ControlInput, Controller, ControllerKind, WrenchCompensation};

use crate::config::TestBedConfig;
use crate::episode::{Prepared, Sample, Scenario, prepare};
use crate::error::SimError;
use crate::fixture::HolePlate;
use crate::testbed::TestBed;

/// A running, steerable attempt.
#[derive(Debug, Clone)]
pub struct Attempt {
    bed: TestBed<HolePlate>,
    controller: AnyController,
    compensation: WrenchCompensation,
    /// The vertical reference the accommodation controller follows (W; m, rad).
    reference: Vector6<f64>,
    increment: Vector6<f64>,
    /// The policy's offset of reference and command (W; m).
    offset: Vector3<f64>,
    reading: Vector6<f64>,
    k: u64,
    dt: f64,
    insertion_depth: f64,
    tare_noise: Vector6<f64>,
    motion_start: f64,
    start_xy: Vector2<f64>,
}

impl Attempt {
    /// Sets up the test bed for `scenario` (the plant's hole at `scenario.hole`, the peg above
    /// `scenario.hole + scenario.misalignment`), runs the tare and readies `kind`, exactly as
    /// [`crate::episode::Episode::new`] does.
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
        let start_xy = scenario.hole + scenario.misalignment;
        Ok(Self {
            bed,
            controller,
            compensation,
            reference: start,
            increment: Vector6::new(0.0, 0.0, -cfg.trajectory.speed * dt, 0.0, 0.0, 0.0),
            offset: Vector3::zeros(),
            reading,
            k: tare_steps + 1,
            dt,
            insertion_depth: cfg.trajectory.insertion_depth,
            tare_noise,
            motion_start: (tare_steps + 1) as f64 * dt,
            start_xy,
        })
    }

    /// One control cycle, after moving the policy's offset by `offset_increment` (W; m): the
    /// reading of the last cycle is compensated, the accommodation controller steps on its
    /// vertical reference, and its command plus the offset goes to the robot.
    pub fn step(&mut self, offset_increment: &Vector3<f64>) -> Sample {
        self.offset += offset_increment;
        let rot = self.bed.state().orientation.to_rotation_matrix();
        let wrench_s = self.compensation.compensate(&self.reading, &rot);
        let wrench_w = self.compensation.to_base(&wrench_s, &rot);
        self.reference += self.increment;
        let out = self.controller.step(&ControlInput {
            reference_increment: self.increment,
            wrench: wrench_w,
        });
        self.send(out.command, wrench_s, out.status)
    }

    /// One control cycle with the accommodation controller frozen (a retreat after an abort, in
    /// position control): the command is the controller's last command plus the offset, moved
    /// by `offset_increment` (W; m). The reading is still compensated and reported.
    pub fn step_frozen(&mut self, offset_increment: &Vector3<f64>) -> Sample {
        self.offset += offset_increment;
        let rot = self.bed.state().orientation.to_rotation_matrix();
        let wrench_s = self.compensation.compensate(&self.reading, &rot);
        let command = self.controller.command();
        self.send(command, wrench_s, pih_control::StepStatus::Nominal)
    }

    /// Adds the offset to `command` (and to the reference reported), sends it to the robot, and
    /// reports the cycle whose compensated reading was `wrench_s`.
    fn send(
        &mut self,
        mut command: Vector6<f64>,
        wrench_s: Vector6<f64>,
        status: pih_control::StepStatus,
    ) -> Sample {
        let mut reference = self.reference;
        for i in 0..3 {
            command[i] += self.offset[i];
            reference[i] += self.offset[i];
        }
        self.reading = self.bed.step(&command);
        let sample = Sample {
            k: self.k,
            t: self.k as f64 * self.dt,
            reference,
            command,
            pose: self.bed.pose(),
            wrench: wrench_s,
            status,
        };
        self.k += 1;
        sample
    }

    /// Whether `sample`'s measured tip is deeper than the configured insertion depth (the
    /// robot's own measurement, as [`crate::episode::Episode`] decides insertion).
    pub fn is_inserted(&self, sample: &Sample) -> bool {
        sample.pose.z < -self.insertion_depth
    }

    /// The policy's offset so far (W; m).
    pub fn offset(&self) -> &Vector3<f64> {
        &self.offset
    }

    /// The x-y position of the reference at the start, W, m (above the estimated hole).
    pub fn start_xy(&self) -> Vector2<f64> {
        self.start_xy
    }

    /// Standard deviation of each raw sensor axis during the tare, N and N·m.
    pub fn tare_noise(&self) -> &Vector6<f64> {
        &self.tare_noise
    }

    /// Time at which the reference starts to move (the end of the tare), s.
    pub fn motion_start(&self) -> f64 {
        self.motion_start
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The plant (ground truth, for tests and analysis).
    pub fn test_bed(&self) -> &TestBed<HolePlate> {
        &self.bed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::Episode;

    #[test]
    fn without_an_offset_it_is_the_episode_bit_for_bit() {
        let cfg = TestBedConfig::default();
        for name in ["linear", "nonlinear"] {
            let kind = cfg.controllers.kind(name).unwrap();
            let sc = Scenario::misaligned(0.0015, -0.002);
            let mut ep = Episode::new(&cfg, &kind, &sc, 9).unwrap();
            let mut at = Attempt::new(&cfg, &kind, &sc, 9).unwrap();
            assert_eq!(ep.tare_noise(), at.tare_noise());
            for _ in 0..2000 {
                let a = ep.step().unwrap();
                let b = at.step(&Vector3::zeros());
                assert_eq!(a, b, "{name}");
            }
        }
    }

    #[test]
    fn the_offset_moves_command_and_reference() {
        let cfg = TestBedConfig::default();
        let kind = cfg.controllers.kind("nonlinear").unwrap();
        let mut at = Attempt::new(&cfg, &kind, &Scenario::misaligned(0.002, 0.0), 1).unwrap();
        let mut last = at.step(&Vector3::zeros());
        for _ in 0..100 {
            last = at.step(&Vector3::new(-1e-5, 0.0, 0.0));
        }
        assert!((at.offset().x + 1e-3).abs() < 1e-12);
        assert!((last.command.x - 0.001).abs() < 1e-9, "{}", last.command.x);
        assert!((last.reference.x - 0.001).abs() < 1e-9);
    }
}
