//! Rays against a box on the table, turned about W's z.

use nalgebra::Vector3;

use super::local::{Turn, rot_z, slab};
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::Block;

impl Block {
    /// [`RayCast::cast_ray`] with the box's yaw already turned into `yaw` (its cosine and sine).
    pub(super) fn cast_ray_turned(&self, ray: &Ray, t_max: f64, yaw: Turn) -> Option<Hit> {
        let (cos, sin) = (yaw.cos, yaw.sin);
        let c = Vector3::new(self.centre_m[0], self.centre_m[1], self.base_z_m);
        let o = rot_z(&(ray.o - c), cos, -sin);
        let d = rot_z(&ray.d, cos, -sin);
        let [hx, hy, h] = self.size_m;
        let (t0, n, _) = slab(&o, &d, [-hx, -hy, 0.0], [hx, hy, h])?;
        if t0 < EPS || t0 > t_max {
            return None;
        }
        let sky = if n.z > 0.5 { 1.0 } else { 0.8 };
        let m = &self.material;
        Some(Hit::new(t0, rot_z(&n, cos, sin), m, m.albedo, sky))
    }
}

impl RayCast for Block {
    /// The entry face of a ray from outside (the top sees all the sky, the sides most of it).
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        self.cast_ray_turned(ray, t_max, Turn::of(self.yaw_rad))
    }
}
