//! Rays against the table: the plane z = table height seen from above, wood-like grain, marks.

use nalgebra::Vector3;

use super::local::Turn;
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::Table;

impl Table {
    /// [`RayCast::cast_ray`] with the grain's direction already turned into `grain` (its cosine
    /// and sine).
    pub(super) fn cast_ray_turned(&self, ray: &Ray, t_max: f64, grain: Turn) -> Option<Hit> {
        if ray.d.z >= -1e-15 || ray.o.z <= self.z_m {
            return None;
        }
        let t = (self.z_m - ray.o.z) / ray.d.z;
        if t <= EPS || t > t_max {
            return None;
        }
        let p = ray.o + ray.d * t;
        let albedo = match self.marks.iter().rev().find(|m| m.covers(p.x, p.y)) {
            Some(m) => m.color,
            None => {
                let [f, _, k, ph] = self.grain;
                let s = p.x * grain.cos + p.y * grain.sin;
                let g = 1.0 + k * ((f * s + ph).sin() * 0.7 + (2.7 * f * s + 1.3 * ph).sin() * 0.3);
                self.material.albedo.map(|v| (v * g).clamp(0.0, 1.0))
            }
        };
        Some(Hit::new(t, Vector3::z(), &self.material, albedo, 1.0))
    }
}

impl RayCast for Table {
    /// The hit of a ray coming down onto the table: the last mark painted there, else the grain.
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        self.cast_ray_turned(ray, t_max, Turn::of(self.grain[1]))
    }
}
