//! The moving body: a rigid body (the arm's apparent mass, gripper and peg) described at the
//! centre of the peg's tip O, the point the robot's stiffness controller holds.

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};

use crate::config::BodyConfig;

/// Mass properties of the body, frame P.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Mass, kg.
    pub mass: f64,
    /// Inertia tensor about the centre of mass, axes of P, kg·m².
    pub inertia: Matrix3<f64>,
    /// Centre of mass relative to O, P, m.
    pub com: Vector3<f64>,
}

/// Kinematic state of the body, W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position of O (the centre of the tip face), W, m.
    pub position: Vector3<f64>,
    /// Orientation of P in W.
    pub orientation: UnitQuaternion<f64>,
    /// Velocity of O, W, m/s.
    pub velocity: Vector3<f64>,
    /// Angular velocity, W, rad/s.
    pub angular_velocity: Vector3<f64>,
}

impl BodyState {
    /// At rest at the pose [x, y, z, rx, ry, rz] (m; rotation vector in rad, W).
    pub fn at_rest(pose: &Vector6<f64>) -> Self {
        Self {
            position: pose.fixed_rows::<3>(0).into_owned(),
            orientation: UnitQuaternion::from_scaled_axis(pose.fixed_rows::<3>(3).into_owned()),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
        }
    }

    /// The pose as [x, y, z, rx, ry, rz]: position of O and rotation vector of P in W.
    pub fn pose(&self) -> Vector6<f64> {
        let r = self.orientation.scaled_axis();
        Vector6::new(
            self.position.x,
            self.position.y,
            self.position.z,
            r.x,
            r.y,
            r.z,
        )
    }

    /// [v; ω].
    pub fn twist(&self) -> Vector6<f64> {
        let (v, w) = (self.velocity, self.angular_velocity);
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }
}

impl RigidBody {
    /// The body of a configuration.
    pub fn new(cfg: &BodyConfig) -> Self {
        Self {
            mass: cfg.mass,
            inertia: Matrix3::from_diagonal(&Vector3::from(cfg.inertia)),
            com: Vector3::new(0.0, 0.0, cfg.com_height),
        }
    }

    /// Rotational inertia about O and the centre of mass' offset from O, both in W.
    fn at_origin(&self, q: &UnitQuaternion<f64>) -> (Matrix3<f64>, Vector3<f64>) {
        let r = q.to_rotation_matrix();
        let c = r * self.com;
        let i_o = r.matrix() * self.inertia * r.matrix().transpose()
            + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * self.mass;
        (i_o, c)
    }

    /// Spatial inertia about O in W's axes for generalised velocities [v_O; ω].
    pub fn spatial_inertia(&self, q: &UnitQuaternion<f64>) -> Matrix6<f64> {
        self.dynamics(&BodyState {
            orientation: *q,
            ..BodyState::at_rest(&Vector6::zeros())
        })
        .0
    }

    /// Spatial inertia about O (W) and the velocity-product wrench (centripetal and gyroscopic)
    /// that joins the applied ones in M [a_O; α] = W - b, returned as -b (N, N·m about O).
    pub fn dynamics(&self, s: &BodyState) -> (Matrix6<f64>, Vector6<f64>) {
        let (i_o, c) = self.at_origin(&s.orientation);
        let cx = c.cross_matrix() * self.mass;
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-cx));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&cx);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&i_o);
        let w = s.angular_velocity;
        let f = -w.cross(&w.cross(&c)) * self.mass;
        let t = -w.cross(&(i_o * w));
        (m, Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z))
    }

    /// Kinetic energy, J.
    pub fn kinetic_energy(&self, s: &BodyState) -> f64 {
        let t = s.twist();
        0.5 * (t.transpose() * self.spatial_inertia(&s.orientation) * t)[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spatial_inertia_matches_a_point_mass_offset() {
        let b = RigidBody {
            mass: 2.0,
            inertia: Matrix3::zeros(),
            com: Vector3::new(0.0, 0.0, 0.1),
        };
        let m = b.spatial_inertia(&UnitQuaternion::identity());
        // Rotating about x through O moves the mass at 0.1 m: I = m d².
        assert!((m[(3, 3)] - 0.02).abs() < 1e-15 && (m[(5, 5)]).abs() < 1e-15);
        // Spinning about x moves the mass above O along -y: momentum p_y = -m c ω_x.
        assert!((m[(1, 3)] + 0.2).abs() < 1e-15 && (m[(3, 1)] + 0.2).abs() < 1e-15);
    }
}
