//! Rays against the table: the plane z = table height seen from above, wood-like grain, marks.

use nalgebra::Vector3;

use super::local::Turn;
use super::wave::sine;
#[cfg(target_arch = "x86_64")]
use super::wave::sine_lanes;
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::Table;
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{F4, V4};

impl Table {
    /// The distance along `ray` at which it comes down onto the table, if it does within
    /// `t_max` (m): the test of [`RayCast::cast_ray`] without the colour, for shadow rays and for
    /// rays that something nearer may still stop.
    pub(super) fn distance(&self, ray: &Ray, t_max: f64) -> Option<f64> {
        if ray.d.z >= -1e-15 || ray.o.z <= self.z_m {
            return None;
        }
        let t = (self.z_m - ray.o.z) / ray.d.z;
        // Written as the cast always was, so that even a NaN distance is answered the same.
        if t <= EPS || t > t_max { None } else { Some(t) }
    }

    /// The hit of `ray` on the table at distance `t` (from [`Self::distance`]), with the grain's
    /// direction already turned into `grain` (its cosine and sine).
    pub(super) fn hit_at(&self, ray: &Ray, t: f64, grain: Turn) -> Hit {
        let p = ray.o + ray.d * t;
        let albedo = match self.marks.iter().rev().find(|m| m.covers(p.x, p.y)) {
            Some(m) => m.color,
            None => {
                let [f, _, k, ph] = self.grain;
                let s = p.x * grain.cos + p.y * grain.sin;
                let g = 1.0 + k * (sine(f * s + ph) * 0.7 + sine(2.7 * f * s + 1.3 * ph) * 0.3);
                self.material.albedo.map(|v| (v * g).clamp(0.0, 1.0))
            }
        };
        Hit::new(t, Vector3::z(), &self.material, albedo, 1.0)
    }

    /// [`Self::hit_at`]'s albedo at four points p (W, on the table) at once, lane by lane the
    /// same bits; `None` where a point lies on a mark or a grain's sine needs libm (the caller
    /// then takes the scalar path).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn albedo_lanes(&self, p: &V4, grain: Turn) -> Option<[F4; 3]> {
        let (x, y) = (p.x.to_array(), p.y.to_array());
        if (0..4).any(|l| self.marks.iter().any(|m| m.covers(x[l], y[l]))) {
            return None;
        }
        let [f, _, k, ph] = self.grain;
        let s = p.x * grain.cos + p.y * grain.sin;
        let first = sine_lanes(s * f + ph)?;
        let second = sine_lanes(s * (2.7 * f) + 1.3 * ph)?;
        let g = (first * 0.7 + second * 0.3) * k + 1.0;
        Some(self.material.albedo.map(|v| (g * v).clamp(0.0, 1.0)))
    }
}

impl RayCast for Table {
    /// The hit of a ray coming down onto the table: the last mark painted there, else the grain.
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let t = self.distance(ray, t_max)?;
        Some(self.hit_at(ray, t, Turn::of(self.grain[1])))
    }
}
