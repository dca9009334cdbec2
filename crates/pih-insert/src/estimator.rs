//! Where the hole is: the fixture's true placement in the work cell, and the estimators that
//! guess it (paper VI-A: a camera and a segmenter; here also a noise model that isolates the
//! force policy from vision).
//!
//! An estimator is handed the trial's [`Placement`] so that it can *observe* the world the trial
//! sets up: a camera-based estimator renders what its camera sees of the fixture at that pose and
//! detects the hole in the image; it must not read the pose any other way. [`NoisyEstimator`]
//! stands for a detector with a known error model.

use nalgebra::Vector2;
use pih_core::{InvalidParameter, Validate};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::InsertError;

/// The fixture's true pose in the world frame W: the hole's centre on the fixture's top face
/// (x, y, m; the top face is z = 0) and the fixture's rotation about z (yaw, rad). The hole plate
/// is axisymmetric, so the yaw matters only to what a camera sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// x of the hole's axis in W, m.
    pub x_m: f64,
    /// y of the hole's axis in W, m.
    pub y_m: f64,
    /// Rotation of the fixture about W's z, rad.
    pub yaw_rad: f64,
}

impl Placement {
    /// The hole's centre in W's x-y plane, m.
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x_m, self.y_m)
    }
}

/// The region of the work cell in which trials place the fixture, uniformly: hole centre x in
/// `x_m`, y in `y_m` (W, m), yaw in `yaw_rad` (rad); each a closed interval [lo, hi].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorkArea {
    /// Range of the hole centre's x in W, m.
    pub x_m: [f64; 2],
    /// Range of the hole centre's y in W, m.
    pub y_m: [f64; 2],
    /// Range of the fixture's yaw, rad.
    pub yaw_rad: [f64; 2],
}

impl Default for WorkArea {
    /// A 30 cm × 30 cm area in front of the robot (x 0.35 to 0.65 m, y −0.15 to 0.15 m), any yaw.
    fn default() -> Self {
        Self {
            x_m: [0.35, 0.65],
            y_m: [-0.15, 0.15],
            yaw_rad: [-std::f64::consts::PI, std::f64::consts::PI],
        }
    }
}

impl Validate for WorkArea {
    /// Checks each range finite with lo ≤ hi, at most 10 m wide (yaw at most 2π wide).
    fn validate(&self) -> Result<(), InvalidParameter> {
        for (field, r, widest) in [
            ("area.x_m", self.x_m, 10.0),
            ("area.y_m", self.y_m, 10.0),
            ("area.yaw_rad", self.yaw_rad, std::f64::consts::TAU + 1e-9),
        ] {
            pih_core::params::ensure(
                r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[1] - r[0] <= widest,
                field,
                format!("[{}, {}]", r[0], r[1]),
                "a finite range [lo, hi] with lo <= hi (at most 10 m, or 2 pi rad, wide)",
            )?;
        }
        Ok(())
    }
}

impl WorkArea {
    /// A placement drawn uniformly from the area (three draws from `rng`).
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> Placement {
        let mut pick = |r: [f64; 2]| r[0] + (r[1] - r[0]) * rng.random::<f64>();
        let x_m = pick(self.x_m);
        let y_m = pick(self.y_m);
        let yaw_rad = pick(self.yaw_rad);
        Placement { x_m, y_m, yaw_rad }
    }
}

/// What an estimator reports: the hole's centre in W and how sure it is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoleEstimate {
    /// Estimated x, y of the hole's axis in W, m.
    pub position_w_m: [f64; 2],
    /// The estimator's own standard deviation of that position per axis, m, if it has one.
    pub sigma_m: Option<f64>,
}

impl HoleEstimate {
    /// The estimated position as a vector, W, m.
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.position_w_m[0], self.position_w_m[1])
    }
}

/// A hole detector.
pub trait HoleEstimator: Send + Sync {
    /// Short name written into reports, e.g. `noisy(sigma=1mm)`.
    fn name(&self) -> &str;

    /// Observes the fixture placed at `placement` and estimates where its hole is; `Ok(None)`
    /// when it detects nothing (the trial then fails as `no_detection`). Any randomness (camera
    /// noise, the error model) must come from `rng`, the trial's own stream, so that trials are
    /// reproducible and independent of threads.
    fn estimate(
        &self,
        placement: &Placement,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<HoleEstimate>, InsertError>;
}

impl<E: HoleEstimator + ?Sized> HoleEstimator for Box<E> {
    fn name(&self) -> &str {
        (**self).name()
    }

    fn estimate(
        &self,
        placement: &Placement,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<HoleEstimate>, InsertError> {
        (**self).estimate(placement, rng)
    }
}

/// The true position plus an error: `estimate = truth + bias + σ·(z_x, z_y)` with z_x, z_y
/// independent standard normal draws (an isotropic Gaussian of standard deviation `sigma_m` per
/// axis about the bias). With σ = 0 and no bias it is a perfect detector.
#[derive(Debug, Clone, PartialEq)]
pub struct NoisyEstimator {
    sigma_m: f64,
    bias_m: [f64; 2],
    name: String,
}

impl NoisyEstimator {
    /// An estimator with standard deviation `sigma_m` per axis (m, ≥ 0) and a constant bias
    /// `bias_m` (W, m).
    pub fn new(sigma_m: f64, bias_m: [f64; 2]) -> Result<Self, InsertError> {
        if !(sigma_m.is_finite() && (0.0..=0.1).contains(&sigma_m)) {
            return Err(InsertError::invalid(
                "estimator.sigma_m",
                sigma_m,
                "a finite number in [0, 0.1] m",
            ));
        }
        if !bias_m.iter().all(|b| b.is_finite() && b.abs() <= 0.1) {
            return Err(InsertError::invalid(
                "estimator.bias_m",
                format!("[{}, {}]", bias_m[0], bias_m[1]),
                "two finite numbers within ±0.1 m",
            ));
        }
        let mut name = format!("noisy(sigma={}mm", sigma_m * 1e3);
        if bias_m != [0.0, 0.0] {
            name.push_str(&format!(",bias={},{}mm", bias_m[0] * 1e3, bias_m[1] * 1e3));
        }
        name.push(')');
        Ok(Self {
            sigma_m,
            bias_m,
            name,
        })
    }

    /// A perfect detector (σ = 0, no bias).
    pub fn perfect() -> Self {
        Self {
            sigma_m: 0.0,
            bias_m: [0.0, 0.0],
            name: "perfect".into(),
        }
    }

    /// Standard deviation per axis, m.
    pub fn sigma_m(&self) -> f64 {
        self.sigma_m
    }

    /// Bias, W, m.
    pub fn bias_m(&self) -> [f64; 2] {
        self.bias_m
    }
}

impl HoleEstimator for NoisyEstimator {
    fn name(&self) -> &str {
        &self.name
    }

    fn estimate(
        &self,
        placement: &Placement,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<HoleEstimate>, InsertError> {
        // Always two draws, so the stream's use does not depend on σ.
        let zx: f64 = StandardNormal.sample(rng);
        let zy: f64 = StandardNormal.sample(rng);
        Ok(Some(HoleEstimate {
            position_w_m: [
                placement.x_m + self.bias_m[0] + self.sigma_m * zx,
                placement.y_m + self.bias_m[1] + self.sigma_m * zy,
            ],
            sigma_m: Some(self.sigma_m),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_noisy_estimator_has_its_documented_error() {
        let est = NoisyEstimator::new(0.001, [0.0005, 0.0]).unwrap();
        let p = Placement {
            x_m: 0.5,
            y_m: -0.1,
            yaw_rad: 0.3,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 4000;
        let (mut sx, mut sy, mut sxx) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let e = est.estimate(&p, &mut rng).unwrap().unwrap();
            let d = e.position() - p.position();
            sx += d.x;
            sy += d.y;
            sxx += (d.x - 0.0005).powi(2);
        }
        let (mx, my, sd) = (sx / n as f64, sy / n as f64, (sxx / n as f64).sqrt());
        assert!((mx - 0.0005).abs() < 5e-5 && my.abs() < 5e-5, "{mx} {my}");
        assert!((sd - 0.001).abs() < 5e-5, "{sd}");
        assert_eq!(est.name(), "noisy(sigma=1mm,bias=0.5,0mm)");
        let perfect = NoisyEstimator::perfect()
            .estimate(&p, &mut rng)
            .unwrap()
            .unwrap();
        assert_eq!(perfect.position(), p.position());
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(NoisyEstimator::new(-1e-3, [0.0; 2]).is_err());
        assert!(NoisyEstimator::new(f64::NAN, [0.0; 2]).is_err());
        assert!(NoisyEstimator::new(1e-3, [f64::INFINITY, 0.0]).is_err());
        let bad = WorkArea {
            x_m: [1.0, 0.0],
            ..WorkArea::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("area.x_m"));
    }

    #[test]
    fn placements_stay_in_the_area() {
        let area = WorkArea::default();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            let p = area.sample(&mut rng);
            assert!((0.35..=0.65).contains(&p.x_m) && (-0.15..=0.15).contains(&p.y_m));
            assert!(p.yaw_rad.abs() <= std::f64::consts::PI);
        }
    }
}

/// The true position plus an error drawn uniformly in the square [−R, R]² (two draws): the
/// start errors a collection draws (the paper probed ±3 mm), so that correction counts compare
/// with the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct UniformEstimator {
    range_m: f64,
    name: String,
}

impl UniformEstimator {
    /// An estimator whose error is uniform in ±`range_m` on each axis (m, in (0, 0.1]).
    pub fn new(range_m: f64) -> Result<Self, InsertError> {
        if !(range_m.is_finite() && range_m > 0.0 && range_m <= 0.1) {
            return Err(InsertError::invalid(
                "estimator.range_m",
                range_m,
                "a finite number in (0, 0.1] m",
            ));
        }
        Ok(Self {
            range_m,
            name: format!("uniform(range={}mm)", range_m * 1e3),
        })
    }

    /// Half-width of the error's square, m.
    pub fn range_m(&self) -> f64 {
        self.range_m
    }
}

impl HoleEstimator for UniformEstimator {
    fn name(&self) -> &str {
        &self.name
    }

    fn estimate(
        &self,
        placement: &Placement,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<HoleEstimate>, InsertError> {
        let r = self.range_m;
        let ex = rng.random_range(-r..=r);
        let ey = rng.random_range(-r..=r);
        Ok(Some(HoleEstimate {
            position_w_m: [placement.x_m + ex, placement.y_m + ey],
            sigma_m: Some(r / 3f64.sqrt()),
        }))
    }
}

#[cfg(test)]
mod uniform_tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_uniform_error_fills_its_square() {
        let est = UniformEstimator::new(0.003).unwrap();
        let p = Placement {
            x_m: 0.5,
            y_m: -0.1,
            yaw_rad: 0.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 20_000;
        let e: Vec<Vector2<f64>> = (0..n)
            .map(|_| est.estimate(&p, &mut rng).unwrap().unwrap().position() - p.position())
            .collect();
        assert!(e.iter().all(|v| v.x.abs() <= 0.003 && v.y.abs() <= 0.003));
        // Uniform on [−R, R]: variance R²/3, and a quarter of the draws beyond R/2 on either side.
        let var = e.iter().map(|v| v.x * v.x).sum::<f64>() / n as f64;
        assert!((var / (0.003f64.powi(2) / 3.0) - 1.0).abs() < 0.03, "{var}");
        let outer = e.iter().filter(|v| v.y.abs() > 0.0015).count() as f64 / n as f64;
        assert!((outer - 0.5).abs() < 0.02, "{outer}");
        assert!(UniformEstimator::new(0.0).is_err() && UniformEstimator::new(f64::NAN).is_err());
    }
}
