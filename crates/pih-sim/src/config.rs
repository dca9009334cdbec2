//! The test bed's configuration: one documented type, TOML through serde, `Default` from the paper
//! where it gives a value and from a typical stiffness-controlled industrial arm with a 200 N class
//! wrist sensor elsewhere. Every field is SI (m, s, N, N·m, rad, kg).

use pih_control::{
    ControllerKind, LinearAccommodationParams, NonlinearAccommodationParams, ToolLoad,
};
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// The peg: a cylinder with an optional 45° chamfer on its tip. Frame P (CONVENTIONS.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PegConfig {
    /// Radius R of the cylinder, m. Paper: diameter about 20 mm.
    pub radius: f64,
    /// Length of the peg below the gripper, m: how much of its side can touch the hole.
    pub length: f64,
    /// Width (= height) of the 45° chamfer on the tip's edge, m; 0 for a sharp edge.
    pub chamfer: f64,
}

impl Default for PegConfig {
    fn default() -> Self {
        Self {
            radius: 0.010,
            length: 0.040,
            chamfer: 0.0005,
        }
    }
}

/// The fixture: a plate whose top is the plane z = 0 of W, with a blind circular hole.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoleConfig {
    /// Radius R_h of the hole's wall, m. Paper: about 1.0 mm diametral clearance (hole 21 mm).
    pub radius: f64,
    /// Depth of the hole below the top surface, m.
    pub depth: f64,
    /// Width (= height) of the 45° chamfer on the hole's edge, m; 0 for none.
    pub chamfer: f64,
    /// Radius of the rounding of the fixture's convex edges, m (a machined, deburred edge).
    pub edge_radius: f64,
}

impl Default for HoleConfig {
    fn default() -> Self {
        Self {
            radius: 0.0105,
            depth: 0.025,
            chamfer: 0.0,
            edge_radius: 0.0001,
        }
    }
}

/// The moving body: what the robot's stiffness controller holds (arm's apparent mass at the tool
/// centre point, gripper and peg), lumped as one rigid body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// Apparent mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about the centre of mass, axes of P, kg·m².
    pub inertia: [f64; 3],
    /// Height of the centre of mass above the tip along the peg axis (P's z), m.
    pub com_height: f64,
}

impl Default for BodyConfig {
    fn default() -> Self {
        Self {
            mass: 2.0,
            inertia: [0.01, 0.01, 0.004],
            com_height: 0.08,
        }
    }
}

/// The robot's low-level Cartesian stiffness controller: a 6-DoF spring-damper about the tool centre
/// point (the centre of the peg's tip) pulling the body toward the commanded pose, with the payload's
/// weight fed forward as real arms do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StiffnessConfig {
    /// Translational stiffness K_s along W's x, y, z, N/m.
    pub translational: [f64; 3],
    /// Rotational stiffness about W's x, y, z, N·m/rad.
    pub rotational: [f64; 3],
    /// Translational damping, N·s/m.
    pub translational_damping: [f64; 3],
    /// Rotational damping, N·m·s/rad.
    pub rotational_damping: [f64; 3],
}

impl Default for StiffnessConfig {
    fn default() -> Self {
        // Near-critical damping for the default body: 2 sqrt(K m) and 2 sqrt(K_r I_tip).
        Self {
            translational: [2000.0, 2000.0, 2000.0],
            rotational: [40.0, 40.0, 40.0],
            translational_damping: [130.0, 130.0, 130.0],
            rotational_damping: [2.0, 2.0, 1.0],
        }
    }
}

/// The contact model: an elastic foundation (Winkler layer) sampled on the peg's surface, with
/// Hunt-Crossley damping and Coulomb friction with a stick-slip state per sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Foundation modulus: normal pressure per unit penetration, Pa/m. The default gives about
    /// 2e7 N/m for the whole tip face, the order of a clamped aluminium fixture.
    pub foundation_modulus: f64,
    /// Tangential stiffness of the layer as a fraction of the normal one (Mindlin: about 0.8 for
    /// metals; lower values soften the stick phase).
    pub tangential_ratio: f64,
    /// Hunt-Crossley damping: pressure grows by this factor times the penetration rate, s/m.
    pub damping: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Spacing of the surface samples on the peg, m: the model's resolution.
    pub resolution: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            foundation_modulus: 7.0e10,
            tangential_ratio: 0.5,
            damping: 5.0,
            friction: 0.2,
            resolution: 0.00125,
        }
    }
}

/// The wrist force/torque sensor (a 200 N class six-axis sensor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Distance of the sensor frame S above the peg's tip along the peg axis, m.
    pub offset: f64,
    /// Standard deviation of the white noise per axis [fx, fy, fz, mx, my, mz], N and N·m.
    pub noise_std: [f64; 6],
    /// Constant bias per axis, N and N·m (removed by the tare on the control side).
    pub bias: [f64; 6],
    /// Cut-off of a first-order low-pass filter on the reading, Hz; absent for none.
    pub lowpass_hz: Option<f64>,
    /// What hangs below the sensor: its weight is part of every reading.
    pub tool: ToolLoad,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            offset: 0.10,
            noise_std: [0.05, 0.05, 0.08, 0.002, 0.002, 0.001],
            bias: [0.8, -0.5, 1.2, 0.02, -0.015, 0.005],
            lowpass_hz: None,
            tool: ToolLoad {
                mass: 0.6,
                cog: [0.0, 0.0, -0.05],
            },
        }
    }
}

/// Timing of the control loop and the physics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// Control period, s (the MELFA external-control link runs at 3.5 ms).
    pub dt: f64,
    /// Physics sub-steps per control period.
    pub substeps: usize,
    /// Delay of the sensor reading reaching the controller, control cycles.
    pub sensor_delay: usize,
    /// Delay of a command reaching the stiffness controller, control cycles.
    pub command_delay: usize,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            dt: 0.0035,
            substeps: 1,
            sensor_delay: 1,
            command_delay: 1,
        }
    }
}

/// The reference trajectory of an insertion attempt: start above the estimated hole, advance along
/// -z at constant velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    /// Height of the peg's tip above the fixture's top at the start, m.
    pub start_height: f64,
    /// Speed of the reference along -z, m/s.
    pub speed: f64,
    /// Length of an attempt, s.
    pub duration: f64,
    /// Time at rest in free space before the reference moves, used to tare the sensor, s.
    pub tare_time: f64,
    /// Depth of the tip below the fixture's top at which the peg counts as inserted, m.
    pub insertion_depth: f64,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            start_height: 0.003,
            speed: 0.002,
            duration: 30.0,
            tare_time: 0.5,
            insertion_depth: 0.005,
        }
    }
}

/// The accommodation controllers' parameters, one set per controller, so that a configuration file
/// describes every controller an experiment may pick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllersConfig {
    /// Linear accommodation, eq. (1).
    pub linear: LinearAccommodationParams,
    /// Nonlinear accommodation, eq. (2).
    pub nonlinear: NonlinearAccommodationParams,
}

impl Default for ControllersConfig {
    fn default() -> Self {
        Self {
            linear: LinearAccommodationParams {
                gamma: 0.35,
                gain: [0.0, 0.0, 1.1e-6, 0.0, 0.0, 0.0],
            },
            nonlinear: NonlinearAccommodationParams {
                gain: 10.0,
                f_sat: 5.0,
            },
        }
    }
}

impl ControllersConfig {
    /// The controller selection for a name (`stock`, `linear`, `nonlinear`), with this config's
    /// parameters.
    pub fn kind(&self, name: &str) -> Result<ControllerKind, SimError> {
        match name {
            "stock" => Ok(ControllerKind::Stock),
            "linear" => Ok(ControllerKind::Linear(self.linear)),
            "nonlinear" => Ok(ControllerKind::Nonlinear(self.nonlinear)),
            other => Err(SimError::invalid(
                "controller",
                other,
                "one of stock, linear, nonlinear",
            )),
        }
    }
}

/// Everything that defines the simulated test bed and an insertion attempt on it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TestBedConfig {
    /// The peg.
    pub peg: PegConfig,
    /// The fixture and its hole.
    pub hole: HoleConfig,
    /// The moving body.
    pub body: BodyConfig,
    /// The robot's stiffness controller.
    pub stiffness: StiffnessConfig,
    /// The contact model.
    pub contact: ContactConfig,
    /// The wrist sensor.
    pub sensor: SensorConfig,
    /// Control and physics timing.
    pub timing: TimingConfig,
    /// The reference trajectory.
    pub trajectory: TrajectoryConfig,
    /// Accommodation controller parameters.
    pub controllers: ControllersConfig,
}

fn positive(field: &'static str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, v, "a finite number > 0"))
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, v, "a finite number >= 0"))
    }
}

impl TestBedConfig {
    /// Checks every field; the error names the first offending one, its value and what is allowed.
    pub fn validate(&self) -> Result<(), SimError> {
        let p = &self.peg;
        positive("peg.radius", p.radius)?;
        positive("peg.length", p.length)?;
        non_negative("peg.chamfer", p.chamfer)?;
        if p.chamfer >= p.radius {
            return Err(SimError::invalid(
                "peg.chamfer",
                p.chamfer,
                "smaller than peg.radius",
            ));
        }
        let h = &self.hole;
        positive("hole.radius", h.radius)?;
        positive("hole.depth", h.depth)?;
        non_negative("hole.chamfer", h.chamfer)?;
        positive("hole.edge_radius", h.edge_radius)?;
        if h.chamfer >= h.depth {
            return Err(SimError::invalid(
                "hole.chamfer",
                h.chamfer,
                "smaller than hole.depth",
            ));
        }
        if h.edge_radius > 0.25 * h.radius.min(h.depth) {
            return Err(SimError::invalid(
                "hole.edge_radius",
                h.edge_radius,
                "at most a quarter of hole.radius and hole.depth",
            ));
        }
        let b = &self.body;
        positive("body.mass", b.mass)?;
        for v in b.inertia {
            positive("body.inertia", v)?;
        }
        non_negative("body.com_height", b.com_height)?;
        let s = &self.stiffness;
        for v in s.translational {
            positive("stiffness.translational", v)?;
        }
        for v in s.rotational {
            positive("stiffness.rotational", v)?;
        }
        for v in s.translational_damping {
            non_negative("stiffness.translational_damping", v)?;
        }
        for v in s.rotational_damping {
            non_negative("stiffness.rotational_damping", v)?;
        }
        let c = &self.contact;
        positive("contact.foundation_modulus", c.foundation_modulus)?;
        non_negative("contact.tangential_ratio", c.tangential_ratio)?;
        non_negative("contact.damping", c.damping)?;
        non_negative("contact.friction", c.friction)?;
        positive("contact.resolution", c.resolution)?;
        if c.resolution > 0.5 * p.radius || c.resolution < p.radius / 400.0 {
            return Err(SimError::invalid(
                "contact.resolution",
                c.resolution,
                "between peg.radius/400 and peg.radius/2",
            ));
        }
        let se = &self.sensor;
        non_negative("sensor.offset", se.offset)?;
        for v in se.noise_std {
            non_negative("sensor.noise_std", v)?;
        }
        for v in se.bias {
            if !v.is_finite() {
                return Err(SimError::invalid("sensor.bias", v, "finite numbers"));
            }
        }
        if let Some(fc) = se.lowpass_hz {
            positive("sensor.lowpass_hz", fc)?;
        }
        se.tool.validate().map_err(SimError::from)?;
        let t = &self.timing;
        positive("timing.dt", t.dt)?;
        if t.dt > 0.1 {
            return Err(SimError::invalid("timing.dt", t.dt, "at most 0.1 s"));
        }
        if t.substeps == 0 || t.substeps > 1000 {
            return Err(SimError::invalid(
                "timing.substeps",
                t.substeps as f64,
                "an integer in 1..=1000",
            ));
        }
        if t.sensor_delay > 1000 {
            return Err(SimError::invalid(
                "timing.sensor_delay",
                t.sensor_delay as f64,
                "at most 1000 cycles",
            ));
        }
        if t.command_delay > 1000 {
            return Err(SimError::invalid(
                "timing.command_delay",
                t.command_delay as f64,
                "at most 1000 cycles",
            ));
        }
        let tr = &self.trajectory;
        non_negative("trajectory.start_height", tr.start_height)?;
        positive("trajectory.speed", tr.speed)?;
        positive("trajectory.duration", tr.duration)?;
        non_negative("trajectory.tare_time", tr.tare_time)?;
        positive("trajectory.insertion_depth", tr.insertion_depth)?;
        if tr.insertion_depth >= h.depth {
            return Err(SimError::invalid(
                "trajectory.insertion_depth",
                tr.insertion_depth,
                "smaller than hole.depth",
            ));
        }
        self.controllers.linear.validate()?;
        self.controllers.nonlinear.validate()?;
        Ok(())
    }

    /// Parses a TOML document (missing fields take their defaults) and validates it.
    pub fn from_toml(text: &str) -> Result<Self, SimError> {
        let cfg: Self = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(0, |s| {
                text[..s.start.min(text.len())].matches('\n').count() + 1
            });
            SimError::Config(format!("line {line}: {}", e.message().trim()))
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration as a TOML document.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Number of control cycles in one attempt.
    pub fn control_steps(&self) -> usize {
        ((self.trajectory.tare_time + self.trajectory.duration) / self.timing.dt).round() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_toml() {
        let cfg = TestBedConfig::default();
        cfg.validate().unwrap();
        let back = TestBedConfig::from_toml(&cfg.to_toml()).unwrap();
        assert_eq!(cfg, back);
    }

    #[test]
    fn partial_toml_takes_defaults() {
        let cfg = TestBedConfig::from_toml("[peg]\nradius = 0.008\n").unwrap();
        assert_eq!(cfg.peg.radius, 0.008);
        assert_eq!(cfg.hole, HoleConfig::default());
    }

    #[test]
    fn errors_name_the_field() {
        let err = TestBedConfig::from_toml("[timing]\ndt = -1.0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("timing.dt") && err.contains("-1"), "{err}");
        let err = TestBedConfig::from_toml("[peg]\nradus = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("radus"), "{err}");
        let err = TestBedConfig::from_toml("[controllers.linear]\ngamma = 1.5\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("gamma"), "{err}");
    }
}
