//! Rays against a box on the table, turned about W's z.

use nalgebra::Vector3;

#[cfg(target_arch = "x86_64")]
use super::local::slab_lanes;
use super::local::{Turn, rot_z, slab};
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::Block;
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{F4, V4};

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

#[cfg(target_arch = "x86_64")]
impl Block {
    /// Which of four rays from `o` along unit directions `d` (W) meet the box within `t_max`
    /// (m), as [`Self::cast_ray_turned`] finds: (bit l set where lane l's does, bit l set where
    /// lane l's needs the scalar test).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn hits_lanes(&self, o: &V4, d: &V4, t_max: F4, yaw: Turn) -> (u32, u32) {
        let [hx, hy, h] = self.size_m;
        let c = [self.centre_m[0], self.centre_m[1], self.base_z_m];
        let slab = slab_lanes(o, d, t_max, c, yaw, [-hx, -hy, 0.0], [hx, hy, h]);
        (!slab.missed.bits() & 0b1111, slab.flat.bits())
    }
}

impl RayCast for Block {
    /// The entry face of a ray from outside (the top sees all the sky, the sides most of it).
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        self.cast_ray_turned(ray, t_max, Turn::of(self.yaw_rad))
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::camera::scene::Material;
    use pih_sim::lanes::Avx2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Four rays at once say what the scalar cast says, except along a face's plane, where
    /// they leave the answer to it; both answers come often.
    #[test]
    fn hits_lanes_is_the_cast() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (mut hits, mut total) = (0, 0);
        for _ in 0..20_000 {
            let b = Block {
                centre_m: [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)],
                yaw_rad: rng.random_range(-3.2..3.2),
                size_m: [
                    rng.random_range(0.005..0.03),
                    rng.random_range(0.005..0.03),
                    rng.random_range(0.002..0.03),
                ],
                base_z_m: rng.random_range(-0.05..0.0),
                material: Material {
                    albedo: [0.5; 3],
                    specular: 0.1,
                    shininess: 10.0,
                },
            };
            let yaw = Turn::of(b.yaw_rad);
            let rays: [Ray; 4] = std::array::from_fn(|_| {
                let o = Vector3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.1..0.5),
                );
                let near = Vector3::new(
                    b.centre_m[0] + rng.random_range(-0.04..0.04),
                    b.centre_m[1] + rng.random_range(-0.04..0.04),
                    b.base_z_m + rng.random_range(-0.2..1.2) * b.size_m[2],
                );
                Ray {
                    o,
                    d: (near - o).normalize(),
                }
            });
            let t_max: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..0.8));
            let o = V4::from_lanes(avx2, &rays.map(|r| r.o));
            let d = V4::from_lanes(avx2, &rays.map(|r| r.d));
            // SAFETY: `Avx2::detect` found AVX2.
            let (hit, unknown) = unsafe { b.hits_lanes(&o, &d, avx2.lanes(t_max), yaw) };
            for l in 0..4 {
                let cast = b.cast_ray_turned(&rays[l], t_max[l], yaw).is_some();
                total += 1;
                hits += usize::from(cast);
                if unknown & (1 << l) == 0 {
                    assert_eq!(hit & (1 << l) != 0, cast, "{:?} {}", rays[l], t_max[l]);
                }
            }
        }
        assert!(hits * 8 > total && hits * 2 < total, "{hits} of {total}");
    }
}
