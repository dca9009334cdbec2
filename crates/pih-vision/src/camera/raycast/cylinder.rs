//! Rays against an upright cylinder (screw head, coin, can): its flat top, where a screw's socket
//! is dark, and its side; the base is never seen (it stands on something).

use nalgebra::Vector3;

use super::local::clearly_beyond;
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::Cylinder;

impl RayCast for Cylinder {
    /// The nearer of the hits on the top (from above) and on the side (from outside).
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let (cx, cy) = (self.centre_m[0], self.centre_m[1]);
        let top = self.base_z_m + self.height_m;
        let (o, d) = (&ray.o, &ray.d);
        let m = &self.material;
        let mut best: Option<Hit> = None;
        if d.z.abs() > 1e-15 {
            let t = (top - o.z) / d.z;
            if t > EPS && t <= t_max && o.z > top {
                let p = o + d * t;
                let (px, py) = (p.x - cx, p.y - cy);
                let rr = if clearly_beyond(px, py, self.radius_m) {
                    f64::INFINITY
                } else {
                    px.hypot(py)
                };
                if rr <= self.radius_m {
                    let albedo = if rr < self.socket_radius_m {
                        [0.03, 0.03, 0.03]
                    } else {
                        m.albedo
                    };
                    best = Some(Hit::new(t, Vector3::z(), m, albedo, 1.0));
                }
            }
        }
        let (ox, oy) = (o.x - cx, o.y - cy);
        let a = d.x * d.x + d.y * d.y;
        if a > 1e-18 {
            let b = 2.0 * (ox * d.x + oy * d.y);
            let c = ox * ox + oy * oy - self.radius_m * self.radius_m;
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 && c > 0.0 {
                let t = (-b - disc.sqrt()) / (2.0 * a);
                let p = o + d * t;
                if t > EPS
                    && t <= t_max
                    && p.z >= self.base_z_m
                    && p.z <= top
                    && best.is_none_or(|h| t < h.t)
                {
                    let n = Vector3::new(p.x - cx, p.y - cy, 0.0) / self.radius_m;
                    best = Some(Hit::new(t, n, m, m.albedo, 0.8));
                }
            }
        }
        best
    }
}
