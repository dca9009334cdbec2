//! The robot's low-level Cartesian stiffness controller: it makes the arm behave as a 6-DoF
//! spring-damper about the tool centre point O, pulling the body toward the commanded pose. The
//! payload's weight is fed forward (as real arms do from their configured tool load), so it cancels
//! gravity on the body; the wrist sensor still feels the tool's weight.

use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

use crate::body::BodyState;
use crate::config::StiffnessConfig;

/// Gains of the stiffness controller, axes of W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianStiffness {
    /// [K_x, K_y, K_z, K_rx, K_ry, K_rz], N/m and N·m/rad.
    pub stiffness: Vector6<f64>,
    /// Damping, N·s/m and N·m·s/rad.
    pub damping: Vector6<f64>,
}

impl CartesianStiffness {
    /// Gains of a configuration.
    pub fn new(cfg: &StiffnessConfig) -> Self {
        let join = |a: [f64; 3], b: [f64; 3]| Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2]);
        Self {
            stiffness: join(cfg.translational, cfg.rotational),
            damping: join(cfg.translational_damping, cfg.rotational_damping),
        }
    }

    /// Pose error [p_c - p; θ] with θ the rotation vector taking the body's orientation to the
    /// commanded one, W.
    pub fn error(command: &Vector6<f64>, s: &BodyState) -> Vector6<f64> {
        let qc = UnitQuaternion::from_scaled_axis(command.fixed_rows::<3>(3).into_owned());
        let th = (qc * s.orientation.inverse()).scaled_axis();
        let dp: Vector3<f64> = command.fixed_rows::<3>(0) - s.position;
        Vector6::new(dp.x, dp.y, dp.z, th.x, th.y, th.z)
    }

    /// Wrench the controller applies to the body about O, W, for the commanded pose and twist.
    pub fn wrench(
        &self,
        command: &Vector6<f64>,
        command_twist: &Vector6<f64>,
        s: &BodyState,
    ) -> Vector6<f64> {
        self.stiffness.component_mul(&Self::error(command, s))
            + self.damping.component_mul(&(command_twist - s.twist()))
    }

    /// h·D + h²·K for an implicit step of length h (the small-angle Jacobian of the rotational spring).
    pub fn step_matrix(&self, h: f64) -> Matrix6<f64> {
        Matrix6::from_diagonal(&(self.damping * h + self.stiffness * (h * h)))
    }

    /// K·[v; ω].
    pub fn stiffness_velocity(&self, s: &BodyState) -> Vector6<f64> {
        self.stiffness.component_mul(&s.twist())
    }

    /// Elastic energy stored in the controller's virtual springs, J.
    pub fn elastic_energy(&self, command: &Vector6<f64>, s: &BodyState) -> f64 {
        let e = Self::error(command, s);
        0.5 * e.dot(&self.stiffness.component_mul(&e))
    }
}
