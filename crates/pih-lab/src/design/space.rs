//! The operating conditions a design searches: the approach speed and two gains of one
//! accommodation controller, mapped to and from the unit cube the searches work in (log axes for
//! the speed and the gains, whose useful values span decades).

use pih_control::ControllerName;
use pih_sim::TestBedConfig;
use serde::{Deserialize, Serialize};

/// Number of parameters of every design point (speed and two controller parameters).
pub const DIM: usize = 3;

/// One axis of the search box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Axis {
    /// The parameter, as design.json names it.
    pub name: &'static str,
    /// Lowest value, in the parameter's SI unit.
    pub low: f64,
    /// Highest value.
    pub high: f64,
    /// Whether the axis is searched on a log scale.
    pub log: bool,
}

impl Axis {
    /// The value at `u` ∈ [0, 1] along the axis.
    pub fn at(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            (self.low.ln() + u * (self.high / self.low).ln()).exp()
        } else {
            self.low + u * (self.high - self.low)
        }
    }

    /// Where `value` lies along the axis, in [0, 1] (clamped).
    pub fn unit(&self, value: f64) -> f64 {
        let u = if self.log {
            (value / self.low).ln() / (self.high / self.low).ln()
        } else {
            (value - self.low) / (self.high - self.low)
        };
        if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The search box of a controller: the approach speed (m/s) first, then for the linear
/// controller γ (dimensionless) and K_a on z (m/N per control cycle), for the nonlinear ones K_a
/// (1/N) and f_sat (N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchSpace {
    /// The controller designed.
    pub controller: ControllerName,
    /// The axes, speed first.
    pub axes: [Axis; DIM],
}

/// Approach speeds searched, m/s (1 to 20 mm/s: the paper's 2 mm/s and ten times faster).
pub const SPEED: [f64; 2] = [1e-3, 2e-2];

impl SearchSpace {
    /// The box of `controller` with approach speeds in `speed` (m/s, low < high, both > 0).
    pub fn new(controller: ControllerName, speed: [f64; 2]) -> Self {
        let speed = Axis {
            name: "speed_m_s",
            low: speed[0],
            high: speed[1],
            log: true,
        };
        let axes = match controller {
            ControllerName::Linear | ControllerName::Stock => [
                speed,
                Axis {
                    name: "gamma",
                    low: 0.05,
                    high: 0.9,
                    log: false,
                },
                Axis {
                    name: "gain_m_per_n_cycle",
                    low: 1e-7,
                    high: 2e-5,
                    log: true,
                },
            ],
            ControllerName::Nonlinear | ControllerName::BoundedNonlinear => [
                speed,
                Axis {
                    name: "gain_per_n",
                    low: 0.3,
                    high: 30.0,
                    log: true,
                },
                Axis {
                    name: "f_sat_n",
                    low: 0.5,
                    high: 12.0,
                    log: false,
                },
            ],
        };
        Self { controller, axes }
    }

    /// The design point at `u` in the unit cube.
    pub fn point(&self, u: [f64; DIM]) -> DesignPoint {
        let v: [f64; DIM] = std::array::from_fn(|i| self.axes[i].at(u[i]));
        DesignPoint::new(self.controller, v)
    }

    /// Where `point` lies in the unit cube (clamped to the box).
    pub fn unit(&self, point: &DesignPoint) -> [f64; DIM] {
        let v = point.values();
        std::array::from_fn(|i| self.axes[i].unit(v[i]))
    }
}

/// One design: a controller, its approach speed and its two searched parameters. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DesignPoint {
    /// The accommodation controller.
    pub controller: ControllerName,
    /// Approach speed of the reference along −z of W, m/s.
    pub speed_m_s: f64,
    /// Linear controller: γ ∈ (0, 1), dimensionless.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// K_a on z: m/N per control cycle for the linear controller, 1/N (the sigmoid's slope) for
    /// the nonlinear ones.
    pub gain: f64,
    /// Nonlinear controllers: f_sat, N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_sat_n: Option<f64>,
    /// Bounded nonlinear controller: f_stop, N, set to f_sat + 2.5/K_a so that the schedule's
    /// floor ε = σ(−K_a (f_stop − f_sat)) stays at the default's σ(−2.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_stop_n: Option<f64>,
}

/// K_a (f_stop − f_sat) of the bounded controller's defaults (10 /N × 0.25 N).
pub const STOP_MARGIN: f64 = 2.5;

impl DesignPoint {
    /// The point of `controller` with the values of its axes (speed first).
    pub fn new(controller: ControllerName, v: [f64; DIM]) -> Self {
        let (gamma, gain, f_sat) = match controller {
            ControllerName::Linear | ControllerName::Stock => (Some(v[1]), v[2], None),
            ControllerName::Nonlinear | ControllerName::BoundedNonlinear => {
                (None, v[1], Some(v[2]))
            }
        };
        let f_stop = match (controller, f_sat) {
            (ControllerName::BoundedNonlinear, Some(f)) => Some(f + STOP_MARGIN / gain),
            _ => None,
        };
        Self {
            controller,
            speed_m_s: v[0],
            gamma,
            gain,
            f_sat_n: f_sat,
            f_stop_n: f_stop,
        }
    }

    /// The values along the axes of [`SearchSpace`] (speed first).
    pub fn values(&self) -> [f64; DIM] {
        match self.controller {
            ControllerName::Linear | ControllerName::Stock => {
                [self.speed_m_s, self.gamma.unwrap_or(0.0), self.gain]
            }
            ControllerName::Nonlinear | ControllerName::BoundedNonlinear => {
                [self.speed_m_s, self.gain, self.f_sat_n.unwrap_or(0.0)]
            }
        }
    }

    /// The configuration's own point for `controller` (its speed and gains).
    pub fn of_config(cfg: &TestBedConfig, controller: ControllerName) -> Self {
        let c = &cfg.controllers;
        let mut p = match controller {
            ControllerName::Linear | ControllerName::Stock => Self::new(
                controller,
                [cfg.trajectory.speed, c.linear.gamma, c.linear.gain[2]],
            ),
            ControllerName::Nonlinear => Self::new(
                controller,
                [cfg.trajectory.speed, c.nonlinear.gain, c.nonlinear.f_sat],
            ),
            ControllerName::BoundedNonlinear => {
                let b = &c.bounded_nonlinear;
                Self::new(controller, [cfg.trajectory.speed, b.gain, b.f_sat])
            }
        };
        if controller == ControllerName::BoundedNonlinear {
            p.f_stop_n = Some(c.bounded_nonlinear.f_stop);
        }
        p
    }

    /// Writes the point into `cfg`: the trajectory's speed and the controller's parameters.
    pub fn apply(&self, cfg: &mut TestBedConfig) {
        cfg.trajectory.speed = self.speed_m_s;
        let c = &mut cfg.controllers;
        match self.controller {
            ControllerName::Linear | ControllerName::Stock => {
                c.linear.gamma = self.gamma.unwrap_or(c.linear.gamma);
                c.linear.gain[2] = self.gain;
            }
            ControllerName::Nonlinear => {
                c.nonlinear.gain = self.gain;
                c.nonlinear.f_sat = self.f_sat_n.unwrap_or(c.nonlinear.f_sat);
            }
            ControllerName::BoundedNonlinear => {
                let b = &mut c.bounded_nonlinear;
                b.gain = self.gain;
                b.f_sat = self.f_sat_n.unwrap_or(b.f_sat);
                b.f_stop = self.f_stop_n.unwrap_or(b.f_sat + STOP_MARGIN / self.gain);
            }
        }
    }

    /// A one-line description in the command line's units (mm/s, N).
    pub fn describe(&self) -> String {
        let v = self.speed_m_s * 1e3;
        match self.controller {
            ControllerName::Linear | ControllerName::Stock => format!(
                "{} at {v:.2} mm/s, gamma {:.3}, K_a {:.3e} m/N per cycle",
                self.controller.as_str(),
                self.gamma.unwrap_or(f64::NAN),
                self.gain
            ),
            _ => {
                let stop = self
                    .f_stop_n
                    .map(|f| format!(", f_stop {f:.2} N"))
                    .unwrap_or_default();
                format!(
                    "{} at {v:.2} mm/s, K_a {:.3} /N, f_sat {:.2} N{stop}",
                    self.controller.as_str(),
                    self.gain,
                    self.f_sat_n.unwrap_or(f64::NAN)
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_map_to_the_cube_and_back_and_into_the_config() {
        for name in [
            ControllerName::Linear,
            ControllerName::Nonlinear,
            ControllerName::BoundedNonlinear,
        ] {
            let s = SearchSpace::new(name, SPEED);
            let u = [0.25, 0.5, 0.75];
            let p = s.point(u);
            let back = s.unit(&p);
            for i in 0..DIM {
                assert!((back[i] - u[i]).abs() < 1e-12, "{name:?} {back:?}");
            }
            let mut cfg = TestBedConfig::default();
            p.apply(&mut cfg);
            assert_eq!(DesignPoint::of_config(&cfg, name), p);
        }
        let s = SearchSpace::new(ControllerName::Linear, SPEED);
        assert!((s.point([0.0; 3]).speed_m_s - 1e-3).abs() < 1e-15);
        assert!((s.point([1.0; 3]).speed_m_s - 2e-2).abs() < 1e-15);
    }
}
