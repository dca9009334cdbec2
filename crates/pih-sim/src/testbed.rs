//! The plant: body, stiffness controller, fixture, contact, sensor and the link's delays, stepped
//! one control period at a time, with a real cell's errors ([`crate::realism`]) where drawn.

use nalgebra::{Matrix3, Matrix6, Matrix6x3, UnitQuaternion, Vector2, Vector3, Vector6};
use pih_core::Valid;

use crate::body::{BodyState, RigidBody};
use crate::config::TestBedConfig;
use crate::contact::{ContactLoad, ContactModel};
use crate::delay::DelayLine;
use crate::fixture::Fixture;
use crate::peg::{PegShape, PegSurface};
use crate::realism::{CellErrors, ContactFrame, FrictionField, LinkTiming};
use crate::sensor::ForceTorqueSensor;
use crate::stiffness::CartesianStiffness;

/// Spacing of the fixture's edge samples relative to the peg's surface samples: the fillets' line
/// load varies slowly along their arcs, so they need fewer samples.
pub const EDGE_SPACING: f64 = 2.0;

/// The simulated test bed. Everything is allocated in [`TestBed::new`]; [`TestBed::step`] is O(1)
/// in the history and allocation-free.
#[derive(Debug, Clone)]
pub struct TestBed<F: Fixture> {
    fixture: F,
    body: RigidBody,
    state: BodyState,
    stiffness: CartesianStiffness,
    contact: ContactModel,
    sensor: ForceTorqueSensor,
    command_link: DelayLine,
    sensor_link: DelayLine,
    /// Command in force at the stiffness controller, and the one before it.
    applied: Vector6<f64>,
    previous_applied: Vector6<f64>,
    dt: f64,
    substeps: usize,
    /// Contact wrench about O (W) at the start of the current control period.
    contact_wrench: Vector6<f64>,
    /// Acceleration [a_O; α] (W) over the last physics step.
    accel: Vector6<f64>,
    active_samples: usize,
    time: f64,
    /// The reading the sensor link delivered last (at rest before the first step).
    last_reading: Vector6<f64>,
    /// Where the peg sits in the gripper and the fixture in the world; absent: where the robot
    /// thinks.
    frame: Option<ContactFrame>,
    /// Friction over the fixture; absent: `contact.friction` everywhere.
    friction: Option<FrictionField>,
    /// The link's timing; absent: on time, every cycle one period.
    link: Option<LinkTiming>,
    /// The fixture's compliant mounting; absent: rigid.
    mount: Option<FixtureMount>,
}

/// A fixture on a compliant mounting: massless, so at every step it sits where its mounting
/// balances the contact's force. It is eliminated from the implicit step (the contact and the
/// mounting act in series on the body: a Schur complement), then moved by the step's result.
#[derive(Debug, Clone, Copy)]
struct FixtureMount {
    /// Stiffness per axis of W, N/m.
    stiffness: Vector3<f64>,
    /// The fixture's displacement from its rest position, W, m.
    offset: Vector3<f64>,
}

/// The contact as the body sees it through the mounting, and what moves the fixture afterwards.
struct InSeries {
    load: ContactLoad,
    /// (K_m + K_tt)⁻¹, with K_tt the contact's translational stiffness.
    inverse: Matrix3<f64>,
    /// The contact stiffness' columns of the fixture's translation, K E.
    coupling: Matrix6x3<f64>,
    /// −f₀ − K_m u: the mounting's imbalance at the start of the step.
    imbalance: Vector3<f64>,
}

impl FixtureMount {
    /// With the contact's wrench W₀ and stiffness K (from `load`, a step of length h) and the
    /// fixture's equilibrium K_m (u + Δu) = −(f₀ − Eᵀ K (Δq − E Δu)), the body meets the wrench
    /// W₀ + K E A⁻¹ (−f₀ − K_m u) and the stiffness K − K E A⁻¹ Eᵀ K, A = K_m + Eᵀ K E.
    fn in_series(&self, load: &ContactLoad, h: f64, twist: &Vector6<f64>) -> InSeries {
        let k = load.step_matrix / (h * h);
        let coupling: Matrix6x3<f64> = k.fixed_columns::<3>(0).into_owned();
        let a = Matrix3::from_diagonal(&self.stiffness) + k.fixed_view::<3, 3>(0, 0);
        // A is the mounting's diagonal plus a positive semi-definite block: invertible.
        let inverse = a.try_inverse().unwrap_or_else(Matrix3::zeros);
        let f0 = load.solver_wrench.fixed_rows::<3>(0).into_owned();
        let imbalance = -f0 - self.stiffness.component_mul(&self.offset);
        let effective = k - coupling * inverse * coupling.transpose();
        InSeries {
            load: ContactLoad {
                solver_wrench: load.solver_wrench + coupling * (inverse * imbalance),
                step_matrix: effective * (h * h),
                stiffness_velocity: effective * twist,
                ..*load
            },
            inverse,
            coupling,
            imbalance,
        }
    }

    /// Moves the fixture after the body moved by `dq` ([δp; δθ], W) in the step `series` was for.
    fn advance(&mut self, series: &InSeries, dq: &Vector6<f64>) {
        self.offset += series.inverse * (series.imbalance + series.coupling.transpose() * dq);
    }
}

impl<F: Fixture> TestBed<F> {
    /// A test bed with the body at rest at `pose` ([x, y, z, rx, ry, rz] of O in W), the sensor's
    /// noise drawn from `seed`.
    pub fn new(cfg: &Valid<TestBedConfig>, fixture: F, pose: &Vector6<f64>, seed: u64) -> Self {
        Self::with_errors(cfg, fixture, pose, seed, None)
    }

    /// The test bed of [`TestBed::new`] meeting the errors `errors` of a real cell (none: the
    /// ideal one).
    pub fn with_errors(
        cfg: &Valid<TestBedConfig>,
        fixture: F,
        pose: &Vector6<f64>,
        seed: u64,
        errors: Option<CellErrors>,
    ) -> Self {
        let mut stiffness = CartesianStiffness::new(&cfg.stiffness);
        let mut sensor = ForceTorqueSensor::new(&cfg.sensor, cfg.timing.dt, seed);
        let (mut frame, mut friction, mut link, mut mount) = (None, None, None, None);
        if let Some(e) = errors {
            if let Some(k) = e.stiffness {
                stiffness = stiffness.with_coupled(k);
            }
            sensor = sensor.with_errors(e.sensor);
            (frame, friction, link) = (e.contact_frame, e.friction, e.link);
            mount = e.mount.map(|stiffness| FixtureMount {
                stiffness,
                offset: Vector3::zeros(),
            });
        }
        let surface = PegSurface::new(&cfg.peg, cfg.contact.resolution);
        let state = BodyState::at_rest(pose);
        let edges = fixture.edges(EDGE_SPACING * cfg.contact.resolution);
        let mut bed = Self {
            fixture,
            body: RigidBody::new(&cfg.body),
            state,
            stiffness,
            contact: ContactModel::new(surface, PegShape::new(&cfg.peg), edges, cfg.contact),
            sensor,
            command_link: DelayLine::new(cfg.timing.command_delay, *pose),
            sensor_link: DelayLine::new(cfg.timing.sensor_delay, Vector6::zeros()),
            applied: *pose,
            previous_applied: *pose,
            dt: cfg.timing.dt,
            substeps: cfg.timing.substeps,
            contact_wrench: Vector6::zeros(),
            accel: Vector6::zeros(),
            active_samples: 0,
            time: 0.0,
            last_reading: Vector6::zeros(),
            frame,
            friction,
            link,
            mount,
        };
        // Fill the sensor link with what the sensor reads at rest, before anything has moved.
        let mut probe = bed.contact.clone();
        let rest = BodyState {
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            ..bed.state
        };
        let (frame, friction) = (bed.frame.as_ref(), bed.friction.as_ref());
        let (load, _) =
            contact_load::<false, _>(&mut probe, &bed.fixture, &rest, frame, friction, bed.dt);
        let first = bed
            .sensor
            .read(&load.wrench, &bed.state, &Vector6::zeros(), 0.0);
        bed.sensor_link.fill(first);
        bed.last_reading = first;
        bed
    }

    /// The contact at the current pose for a step of length h, about O in W's axes.
    fn evaluate(&mut self, h: f64) -> ContactLoad {
        let moved = self.contact_frame();
        let friction = self.friction.as_ref();
        contact_load::<false, _>(
            &mut self.contact,
            &self.fixture,
            &self.state,
            moved.as_ref(),
            friction,
            h,
        )
        .0
    }

    /// One control period: the command `command` ([x, y, z, rx, ry, rz], W) enters the link, the
    /// sensor is sampled at the start of the period (as a cyclic controller reads its inputs
    /// before it sends), the physics advances, and the raw reading (S) that reaches the controller
    /// through the link's delay is returned.
    pub fn step(&mut self, command: &Vector6<f64>) -> Vector6<f64> {
        let cycle = self.link.as_mut().map(|l| l.next(self.dt));
        self.previous_applied = self.applied;
        let arrived = self.command_link.push(*command);
        // A late command is dropped: the robot holds the one before it.
        if !cycle.is_some_and(|c| c.command_late) {
            self.applied = arrived;
        }
        let command_twist = (self.applied - self.previous_applied) / self.dt;
        let period = cycle.map_or(self.dt, |c| c.period);
        let h = period / self.substeps as f64;
        let mut reading = Vector6::zeros();
        for sub in 0..self.substeps {
            let load = self.evaluate(h);
            if sub == 0 {
                self.contact_wrench = load.wrench;
                reading =
                    self.sensor
                        .read(&self.contact_wrench, &self.state, &self.accel, self.time);
            }
            self.accel = self.substep(&load, &command_twist, h);
        }
        self.time += period;
        let delivered = self.sensor_link.push(reading);
        // A late reading is lost: the controller gets the one before it again.
        if !cycle.is_some_and(|c| c.reading_late) {
            self.last_reading = delivered;
        }
        self.last_reading
    }

    /// One linearly implicit Euler step of length h: solves
    /// (M + h D_s + h² (K_s + K_c)) Δν = h (W_s + W_c + W_v) - h² (K_s + K_c) ν for the change Δν
    /// of the twist ν = [v; ω]. W_s, K_s, D_s: wrench, stiffness and damping of the robot's
    /// controller; W_c, K_c: the contact's linear model and its stiffness; W_v: velocity-product
    /// terms. Returns the acceleration Δν / h.
    fn substep(
        &mut self,
        load: &ContactLoad,
        command_twist: &Vector6<f64>,
        h: f64,
    ) -> Vector6<f64> {
        let series = self
            .mount
            .map(|m| m.in_series(load, h, &self.state.twist()));
        let load = series.as_ref().map_or(load, |s| &s.load);
        let s = &self.state;
        let (inertia, velocity_wrench) = self.body.dynamics(s);
        let wrench = self.stiffness.wrench(&self.applied, command_twist, s)
            + load.solver_wrench
            + velocity_wrench;
        let matrix: Matrix6<f64> = inertia + self.stiffness.step_matrix(h) + load.step_matrix;
        let rhs =
            wrench * h - (self.stiffness.stiffness_velocity(s) + load.stiffness_velocity) * (h * h);
        let dv = match matrix.cholesky() {
            Some(c) => c.solve(&rhs),
            None => matrix.lu().solve(&rhs).unwrap_or_else(Vector6::zeros),
        };
        let st = &mut self.state;
        st.velocity += dv.fixed_rows::<3>(0);
        st.angular_velocity += dv.fixed_rows::<3>(3);
        st.position += st.velocity * h;
        st.orientation = UnitQuaternion::from_scaled_axis(st.angular_velocity * h) * st.orientation;
        st.orientation.renormalize_fast();
        if let (Some(m), Some(series)) = (&mut self.mount, &series) {
            m.advance(series, &(st.twist() * h));
        }
        self.active_samples = load.active;
        dv / h
    }

    /// The body's state (ground truth).
    pub fn state(&self) -> &BodyState {
        &self.state
    }

    /// Puts the body in `state`: for the tests of what the cell does with a state no step of
    /// a valid configuration reaches.
    #[cfg(test)]
    pub(crate) fn set_state(&mut self, state: BodyState) {
        self.state = state;
    }

    /// The pose the robot measures: [x, y, z, rx, ry, rz] of O in W (m, rad).
    pub fn pose(&self) -> Vector6<f64> {
        self.state.pose()
    }

    /// Command in force at the stiffness controller (after the link's delay).
    pub fn applied_command(&self) -> &Vector6<f64> {
        &self.applied
    }

    /// Ground-truth contact wrench of the fixture on the peg about the centre of the tip, W, at
    /// the start of the last control period. Not visible to the controllers; for tests and analysis.
    pub fn contact_wrench(&self) -> &Vector6<f64> {
        &self.contact_wrench
    }

    /// Samples in contact at the last evaluation.
    pub fn active_samples(&self) -> usize {
        self.active_samples
    }

    /// Number of peg-surface samples in the contact model.
    pub fn sample_count(&self) -> usize {
        self.contact.surface().samples.len()
    }

    /// Kinetic energy plus the energy stored in the controller's springs, in the contact at the
    /// current pose and in the fixture's mounting, J. A diagnostic: it evaluates a copy of the
    /// contact model (allocating).
    pub fn energy(&self) -> f64 {
        let s = &self.state;
        let mut contact = self.contact.clone();
        let frame = self.contact_frame();
        let friction = self.friction.as_ref();
        let (_, contact_energy) = contact_load::<true, _>(
            &mut contact,
            &self.fixture,
            s,
            frame.as_ref(),
            friction,
            0.0,
        );
        let mount = self.mount.map_or(0.0, |m| {
            0.5 * m.offset.dot(&m.stiffness.component_mul(&m.offset))
        });
        self.body.kinetic_energy(s)
            + self.stiffness.elastic_energy(&self.applied, s)
            + contact_energy
            + mount
    }

    /// Where the contact happens now: the drawn frames, with the fixture where its mounting has
    /// moved it.
    fn contact_frame(&self) -> Option<ContactFrame> {
        match (&self.frame, &self.mount) {
            (Some(f), Some(m)) => Some(ContactFrame {
                fixture_shift: f.fixture_shift + m.offset,
                ..*f
            }),
            (f, _) => *f,
        }
    }

    /// Seconds since the start.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The raw reading (S; N, N·m) the sensor link delivered last: at rest before the first
    /// step, then what [`TestBed::step`] returned.
    pub fn last_reading(&self) -> Vector6<f64> {
        self.last_reading
    }
}

/// The contact of the body in state `s` with `fixture` for a step of length h, about O in W's
/// axes: with the peg and the fixture where `frame` puts them (none: where the robot thinks) and
/// friction from `friction` at the tip's position on the fixture (none: the configured one); and
/// the contact's elastic energy where `ENERGY` (else 0), J.
fn contact_load<const ENERGY: bool, F: Fixture>(
    contact: &mut ContactModel,
    fixture: &F,
    s: &BodyState,
    frame: Option<&ContactFrame>,
    friction: Option<&FrictionField>,
    h: f64,
) -> (ContactLoad, f64) {
    let rot = s.orientation.to_rotation_matrix();
    let Some(frame) = frame else {
        if let Some(f) = friction {
            contact.set_friction(f.at(&Vector2::new(s.position.x, s.position.y)));
        }
        return contact.integrate::<ENERGY, F>(
            fixture,
            &s.position,
            &rot,
            &s.velocity,
            &s.angular_velocity,
            h,
        );
    };
    // The contact model works with the peg in the fixture's frame; its load comes back as Tᵀ w
    // and Tᵀ K T (realism::ContactFrame).
    let at = frame.to_fixture(&s.position, &rot, &s.velocity, &s.angular_velocity);
    if let Some(f) = friction {
        contact.set_friction(f.at(&Vector2::new(at.position.x, at.position.y)));
    }
    let (load, energy) = contact.integrate::<ENERGY, F>(
        fixture,
        &at.position,
        &at.rotation,
        &at.velocity,
        &at.angular_velocity,
        h,
    );
    let load = ContactLoad {
        wrench: frame.wrench_to_world(&at, &load.wrench),
        solver_wrench: frame.wrench_to_world(&at, &load.solver_wrench),
        step_matrix: frame.matrix_to_world(&at, &load.step_matrix),
        stiffness_velocity: frame.wrench_to_world(&at, &load.stiffness_velocity),
        ..load
    };
    (load, energy)
}
