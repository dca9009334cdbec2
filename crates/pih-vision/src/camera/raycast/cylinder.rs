//! Rays against an upright cylinder (screw head, coin, can): its flat top, where a screw's socket
//! is dark, and its side; the base is never seen (it stands on something).

use nalgebra::Vector3;

use super::local::clearly_beyond;
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::Cylinder;
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{B4, F4, V4};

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

#[cfg(target_arch = "x86_64")]
impl Cylinder {
    /// Four rays from `o` along unit directions `d` (W) against the top's plane, from above, as
    /// the cast tests them: whether each comes down on it within `t_max` (m), the distance, and
    /// the squared distance of the point from the axis (m²).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn top_plane_lanes(&self, o: &V4, d: &V4, t_max: F4) -> (B4, F4, F4) {
        let avx2 = t_max.avx2();
        let top = self.base_z_m + self.height_m;
        let steep = d.z.gt(avx2.splat(1e-15)).or(d.z.lt(avx2.splat(-1e-15)));
        let t = (top - o.z) / d.z;
        let down = steep
            .and(t.gt(avx2.splat(EPS)))
            .and(t.le(t_max))
            .and(o.z.gt(avx2.splat(top)));
        let (px, py) = (
            d.x * t + o.x - self.centre_m[0],
            d.y * t + o.y - self.centre_m[1],
        );
        (down, t, px * px + py * py)
    }

    /// Four rays against the side, from outside, as the cast tests them: whether each meets it
    /// within `t_max` (m) between the base and the top, and the distance.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn side_lanes(&self, o: &V4, d: &V4, t_max: F4) -> (B4, F4) {
        let avx2 = t_max.avx2();
        let r = self.radius_m;
        let (ox, oy) = (o.x - self.centre_m[0], o.y - self.centre_m[1]);
        let a = d.x * d.x + d.y * d.y;
        let b = 2.0 * (ox * d.x + oy * d.y);
        let c = ox * ox + oy * oy - r * r;
        let disc = b * b - 4.0 * a * c;
        let s = (-b - disc.sqrt()) / (2.0 * a);
        let z = d.z * s + o.z;
        let side = a
            .gt(avx2.splat(1e-18))
            .and(disc.ge(avx2.splat(0.0)))
            .and(c.gt(avx2.splat(0.0)))
            .and(s.gt(avx2.splat(EPS)))
            .and(s.le(t_max))
            .and(z.ge(avx2.splat(self.base_z_m)))
            .and(z.le(avx2.splat(self.base_z_m + self.height_m)));
        (side, s)
    }

    /// Which of four rays from `o` along unit directions `d` (W) meet the cylinder within `t_max`
    /// (m), as its cast finds: (bit l set where lane l's does, bit l set where lane l's needs
    /// the scalar test: it comes down on the top's plane within a relative 1e-9 of the rim).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn hits_lanes(&self, o: &V4, d: &V4, t_max: F4) -> (u32, u32) {
        let avx2 = t_max.avx2();
        let r2 = self.radius_m * self.radius_m;
        let (down, _, rr) = self.top_plane_lanes(o, d, t_max);
        let beyond = rr.gt(avx2.splat(r2 * (1.0 + 1e-9)));
        // Where `hypot` is surely within the radius too.
        let within = rr.lt(avx2.splat(r2 * (1.0 - 1e-9)));
        let (side, _) = self.side_lanes(o, d, t_max);
        let hit = side.or(down.and(within));
        let unknown = down.and(!beyond).and(!within).and(!side);
        (hit.bits(), unknown.bits())
    }

    /// Where four rays from `o` along unit directions `d` (W) all come down on the top within
    /// `t_max` (m), as the cast finds (not on its rim, and not meeting the side first): their
    /// distances and the top's colours there, lane by lane the cast's bits (the socket dark).
    /// `None` where any lane does otherwise or lies within a relative 1e-9 of the rim or of the
    /// socket's edge.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn top_lanes(&self, o: &V4, d: &V4, t_max: F4) -> Option<(F4, [F4; 3])> {
        let avx2 = t_max.avx2();
        let r2 = self.radius_m * self.radius_m;
        let (down, t, rr) = self.top_plane_lanes(o, d, t_max);
        if down.and(rr.lt(avx2.splat(r2 * (1.0 - 1e-9)))).bits() != 0b1111 {
            return None;
        }
        // The side replaces the top only where it is nearer.
        let (side, s) = self.side_lanes(o, d, t_max);
        if side.and(s.lt(t)).any() {
            return None;
        }
        let socket = self.socket_radius_m * self.socket_radius_m;
        let dark = rr.lt(avx2.splat(socket * (1.0 - 1e-9)));
        let light = rr.gt(avx2.splat(socket * (1.0 + 1e-9)));
        if dark.or(light).bits() != 0b1111 {
            return None;
        }
        let albedo = self
            .material
            .albedo
            .map(|c| F4::select(dark, avx2.splat(0.03), avx2.splat(c)));
        Some((t, albedo))
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::camera::scene::Material;
    use pih_sim::lanes::Avx2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Four rays at once: where the lanes decide, they say what the scalar cast says; they
    /// leave only grazes of the top's rim undecided; and both answers come often.
    #[test]
    fn hits_lanes_is_the_cast() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (mut hits, mut undecided, mut total) = (0, 0, 0);
        for _ in 0..20_000 {
            let c = Cylinder {
                centre_m: [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)],
                radius_m: rng.random_range(0.002..0.02),
                base_z_m: rng.random_range(-0.05..0.0),
                height_m: rng.random_range(0.001..0.03),
                material: Material {
                    albedo: [0.5; 3],
                    specular: 0.3,
                    shininess: 40.0,
                },
                socket_radius_m: 0.0,
            };
            let rays: [Ray; 4] = std::array::from_fn(|_| {
                let o = Vector3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.1..0.5),
                );
                let r = 1.5 * c.radius_m;
                let near = Vector3::new(
                    c.centre_m[0] + rng.random_range(-r..r),
                    c.centre_m[1] + rng.random_range(-r..r),
                    c.base_z_m + rng.random_range(-0.2..1.2) * c.height_m,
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
            let (hit, unknown) = unsafe { c.hits_lanes(&o, &d, avx2.lanes(t_max)) };
            for l in 0..4 {
                let cast = c.cast_ray(&rays[l], t_max[l]).is_some();
                total += 1;
                hits += usize::from(cast);
                if unknown & (1 << l) != 0 {
                    undecided += 1;
                } else {
                    assert_eq!(hit & (1 << l) != 0, cast, "{:?} {}", rays[l], t_max[l]);
                }
            }
        }
        assert!(hits * 5 > total && hits * 2 < total, "{hits} of {total}");
        assert!(undecided * 1000 < total, "{undecided} of {total} undecided");
    }

    /// Four rays from above at once: where the lanes answer, every ray's cast is the top's hit
    /// at the same distance, with the same colour (the socket's too), bit for bit; and they
    /// answer for most groups that all come down well inside the top.
    #[test]
    fn top_lanes_is_the_cast() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (mut answered, mut sockets, mut inside) = (0, 0, 0);
        for _ in 0..5_000 {
            let radius_m = rng.random_range(0.004..0.02);
            let c = Cylinder {
                centre_m: [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)],
                radius_m,
                base_z_m: rng.random_range(-0.05..0.0),
                height_m: rng.random_range(0.001..0.03),
                material: Material {
                    albedo: [0.6, 0.5, 0.4],
                    specular: 0.3,
                    shininess: 40.0,
                },
                socket_radius_m: if rng.random_bool(0.5) {
                    0.4 * radius_m
                } else {
                    0.0
                },
            };
            let top = c.base_z_m + c.height_m;
            let o = Vector3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.2..0.6),
            );
            // Four neighbouring points of the top's plane, a group's rays.
            let spread = rng.random_range(0.1..1.2) * radius_m;
            let (ax, ay) = (
                rng.random_range(-spread..spread),
                rng.random_range(-spread..spread),
            );
            let rays: [Ray; 4] = std::array::from_fn(|l| {
                let at = Vector3::new(
                    c.centre_m[0] + ax + l as f64 * 2e-4,
                    c.centre_m[1] + ay,
                    top,
                );
                Ray {
                    o,
                    d: (at - o).normalize(),
                }
            });
            let t_max: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.1..1.0));
            let lanes = |f: fn(&Vector3<f64>) -> f64| avx2.lanes(rays.map(|r| f(&r.d)));
            let d = V4 {
                x: lanes(|d| d.x),
                y: lanes(|d| d.y),
                z: lanes(|d| d.z),
            };
            let o4 = V4::from_lanes(avx2, &[o; 4]);
            let casts = std::array::from_fn::<_, 4, _>(|l| c.cast_ray(&rays[l], t_max[l]));
            let well_inside = casts.iter().all(|h| h.is_some_and(|h| h.n.z > 0.5))
                && (ax.hypot(ay) + 1e-3) < radius_m;
            inside += usize::from(well_inside);
            // SAFETY: `Avx2::detect` found AVX2.
            let Some((t, albedo)) = (unsafe { c.top_lanes(&o4, &d, avx2.lanes(t_max)) }) else {
                continue;
            };
            answered += 1;
            let (t, albedo) = (t.to_array(), albedo.map(|a| a.to_array()));
            for (l, cast) in casts.iter().enumerate() {
                let hit = cast.expect("the lanes answered: the cast hits");
                assert_eq!(hit.n, Vector3::z(), "the top, lane {l}");
                assert_eq!(hit.t.to_bits(), t[l].to_bits(), "lane {l}");
                assert_eq!(
                    hit.albedo.map(f64::to_bits),
                    [0, 1, 2].map(|k| albedo[k][l].to_bits())
                );
                sockets += usize::from(hit.albedo[0] == 0.03);
            }
        }
        assert!(
            answered * 10 > inside * 9,
            "{answered} answered, {inside} well inside"
        );
        assert!(
            inside > 500 && sockets > 200,
            "{inside} inside, {sockets} in sockets"
        );
    }
}
