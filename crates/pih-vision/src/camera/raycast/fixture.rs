//! Rays against the fixture block: a box in F whose top face has the cuts (the hole first) and
//! the painted marks, and the shadow test of points on it or inside its cuts.
//!
//! Surface ids: 1 the top face, 2 to 8 the sides (and the bottom), 100 + 4 i + part for cut i
//! (part 0 the chamfer, 1 the wall, 2 the bottom).

use nalgebra::Vector3;

#[cfg(target_arch = "x86_64")]
use super::local::{SlabLanes, slab_lanes};
use super::local::{Turn, clearly_beyond, rot_z, slab};
use super::{EPS, Hit, Ray, RayCast};
use crate::camera::scene::{Cut, FixtureBlock};
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{F4, V4};

impl FixtureBlock {
    /// The ray in F, and the cosine and sine of the fixture's yaw `yaw` (to turn normals back to
    /// W).
    fn to_local(&self, ray: &Ray, yaw: Turn) -> (Vector3<f64>, Vector3<f64>, f64, f64) {
        let (cos, sin) = (yaw.cos, yaw.sin);
        let c = Vector3::new(self.hole_centre_m[0], self.hole_centre_m[1], 0.0);
        (
            rot_z(&(ray.o - c), cos, -sin),
            rot_z(&ray.d, cos, -sin),
            cos,
            sin,
        )
    }

    /// The top face's colour at (x, y) of F: the last mark painted there, else the material.
    fn top_albedo(&self, x: f64, y: f64) -> [f64; 3] {
        self.marks
            .iter()
            .rev()
            .find(|m| m.covers(x, y))
            .map_or(self.material.albedo, |m| m.color)
    }

    /// Whether a ray leaving a point on the block's surface (or inside one of its cuts) toward
    /// +z-ish directions is stopped by the block. The point is given slightly off the surface;
    /// `yaw` is the fixture's yaw turned into its cosine and sine.
    pub(super) fn blocks(&self, ray: &Ray, t_max: f64, yaw: Turn) -> bool {
        let (o, d, _, _) = self.to_local(ray, yaw);
        let (hx, hy) = (self.half_size_m[0], self.half_size_m[1]);
        let inside_box = o.z < 0.0 && o.x.abs() < hx && o.y.abs() < hy && o.z > -self.height_m;
        if inside_box {
            // Inside a cut's cavity (the cavity is convex): the ray leaves through the opening
            // or meets the cavity's wall or bottom.
            if d.z <= 0.0 {
                return true;
            }
            let s = -o.z / d.z;
            let top = o + d * s;
            return !self.cuts.iter().any(|c| {
                let inside_here = (o.x - c.centre_m[0]).hypot(o.y - c.centre_m[1])
                    <= c.radius_m + (c.chamfer_m + o.z).max(0.0) + 1e-6
                    && o.z >= -c.depth_m - 1e-6;
                inside_here && (top.x - c.centre_m[0]).hypot(top.y - c.centre_m[1]) < c.top_radius()
            });
        }
        self.cast_ray_turned(ray, t_max, yaw).is_some()
    }

    /// [`RayCast::cast_ray`] with the fixture's yaw already turned into `yaw`.
    pub(super) fn cast_ray_turned(&self, ray: &Ray, t_max: f64, yaw: Turn) -> Option<Hit> {
        let (o, d, cos, sin) = self.to_local(ray, yaw);
        let (hx, hy) = (self.half_size_m[0], self.half_size_m[1]);
        let (t0, n, _) = slab(&o, &d, [-hx, -hy, -self.height_m], [hx, hy, 0.0])?;
        if t0 < EPS || t0 > t_max {
            return None;
        }
        let m = &self.material;
        if n.z > 0.5 {
            let q = o + d * t0;
            for (ci, cut) in self.cuts.iter().enumerate() {
                let (x, y) = (q.x - cut.centre_m[0], q.y - cut.centre_m[1]);
                if !clearly_beyond(x, y, cut.top_radius()) && x.hypot(y) < cut.top_radius() {
                    let (s, nl, sky, part) = cut_interior(Vector3::new(x, y, q.z), &d, cut);
                    let t = t0 + s;
                    let id = 100 + 4 * ci as u32 + part;
                    return (t <= t_max)
                        .then(|| Hit::new(t, rot_z(&nl, cos, sin), m, m.albedo, sky).with_id(id));
                }
            }
            return Some(Hit::new(t0, Vector3::z(), m, self.top_albedo(q.x, q.y), 1.0).with_id(1));
        }
        let side =
            2 + u32::from(n.x > 0.5) + 2 * u32::from(n.y.abs() > 0.5) + 4 * u32::from(n.y > 0.5);
        Some(Hit::new(t0, rot_z(&n, cos, sin), m, m.albedo, 0.8).with_id(side))
    }
}

#[cfg(target_arch = "x86_64")]
impl FixtureBlock {
    /// Four rays from `o` along unit directions `d` (W) against the block's box, as
    /// [`Self::cast_ray_turned`] turns and tests them within `t_max` (m).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn slab_lanes(&self, o: &V4, d: &V4, t_max: F4, yaw: Turn) -> SlabLanes {
        let [hx, hy] = self.half_size_m;
        let c = [self.hole_centre_m[0], self.hole_centre_m[1], 0.0];
        slab_lanes(
            o,
            d,
            t_max,
            c,
            yaw,
            [-hx, -hy, -self.height_m],
            [hx, hy, 0.0],
        )
    }

    /// What four camera rays from `o` along unit directions `d` (W) meet of the block within
    /// `t_max` (m, lane by lane), as [`Self::cast_ray_turned`] finds, for the lanes of `tried`:
    /// bit l of the answer's set where lane l enters through the top face away from the cuts and
    /// marks (at the distance in lane l, m), clear where the ray misses the block. `None` where
    /// one of them may meet a side, a cut or a mark.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn top_lanes(
        &self,
        o: &V4,
        d: &V4,
        t_max: F4,
        yaw: Turn,
        tried: u32,
    ) -> Option<(u32, F4)> {
        let avx2 = t_max.avx2();
        let slab = self.slab_lanes(o, d, t_max, yaw);
        let known = (!slab.flat).and(slab.missed.or(slab.through_top));
        if !known.bits() & tried != 0 {
            return None;
        }
        let on_top = slab.through_top.bits() & tried;
        let (o, d, top) = (&slab.o, &slab.d, slab.top);
        let q = V4 {
            x: d.x * top + o.x,
            y: d.y * top + o.y,
            z: d.z * top + o.z,
        };
        // Clearly beyond every cut's opening, as the cast asks first.
        for cut in &self.cuts {
            let r = cut.top_radius();
            let (x, y) = (q.x - cut.centre_m[0], q.y - cut.centre_m[1]);
            let beyond = (x * x + y * y).gt(avx2.splat(r * r * (1.0 + 1e-9))).bits();
            if on_top & !beyond != 0 {
                return None;
            }
        }
        let (x, y) = (q.x.to_array(), q.y.to_array());
        let marked = |l: usize| self.marks.iter().any(|m| m.covers(x[l], y[l]));
        if (0..4).any(|l| on_top & (1 << l) != 0 && marked(l)) {
            return None;
        }
        Some((on_top, top))
    }

    /// Which of four shadow rays from `o` (W, m, just off a surface outside the block) along unit
    /// directions `d` the block stops within `t_max` (m), for the lanes of `tried`, as
    /// [`Self::blocks`] finds: bit l set where it stops lane l's. `None` where the answer needs
    /// the scalar test.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn blocks_lanes(
        &self,
        o: &V4,
        d: &V4,
        t_max: F4,
        yaw: Turn,
        tried: u32,
    ) -> Option<u32> {
        let avx2 = t_max.avx2();
        let slab = self.slab_lanes(o, d, t_max, yaw);
        // A point inside a cut has a test of its own; a ray entering through the top may go
        // into a cut and out of it.
        let [hx, hy] = self.half_size_m;
        let within = |x: F4, h: f64| x.lt(avx2.splat(h)).and(x.gt(avx2.splat(-h)));
        let inside = (slab.o.z.lt(avx2.splat(0.0)))
            .and(within(slab.o.x, hx))
            .and(within(slab.o.y, hy))
            .and(slab.o.z.gt(avx2.splat(-self.height_m)));
        let unknown = slab.flat.or(inside).or(slab.through_top);
        (unknown.bits() & tried == 0).then_some(!slab.missed.bits() & tried)
    }
}

impl RayCast for FixtureBlock {
    /// The nearest hit of a ray from outside the block: its top face (painted by its marks),
    /// the inside of a cut whose opening the ray enters, or a side.
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        self.cast_ray_turned(ray, t_max, Turn::of(self.yaw_rad))
    }
}

/// Hit inside a cut, for a ray entering its opening at `e` (relative to the cut's axis, F):
/// distance from `e`, normal (F) and the share of the sky seen from there.
fn cut_interior(e: Vector3<f64>, d: &Vector3<f64>, cut: &Cut) -> (f64, Vector3<f64>, f64, u32) {
    let (r, c, depth) = (cut.radius_m, cut.chamfer_m, cut.depth_m);
    let rt = r + c;
    let sky = |h: f64, wall: bool| {
        if wall {
            0.5 * (4.0 * r * r) / (4.0 * r * r + h * h) + 0.05
        } else {
            r * r / (r * r + h * h)
        }
    };
    if c > 0.0 {
        // Cone ρ = rt + z for z in [−c, 0].
        let a = d.x * d.x + d.y * d.y - d.z * d.z;
        let b = 2.0 * (e.x * d.x + e.y * d.y - (rt + e.z) * d.z);
        let cc = e.x * e.x + e.y * e.y - (rt + e.z) * (rt + e.z);
        let mut roots = [f64::INFINITY; 2];
        if a.abs() > 1e-15 {
            let disc = b * b - 4.0 * a * cc;
            if disc >= 0.0 {
                let sq = disc.sqrt();
                roots = [(-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)];
            }
        } else if b.abs() > 1e-15 {
            roots[0] = -cc / b;
        }
        roots.sort_by(f64::total_cmp);
        for s in roots {
            if s.is_finite() && s > 1e-12 {
                let p = e + d * s;
                if p.z <= 0.0 && p.z >= -c {
                    let rho = p.x.hypot(p.y).max(1e-12);
                    let n = Vector3::new(-p.x / rho, -p.y / rho, 1.0) / std::f64::consts::SQRT_2;
                    return (s, n, 0.75, 0);
                }
            }
        }
    }
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-18 {
        let b = 2.0 * (e.x * d.x + e.y * d.y);
        let cc = e.x * e.x + e.y * e.y - r * r;
        let disc = b * b - 4.0 * a * cc;
        if disc >= 0.0 {
            let s = (-b + disc.sqrt()) / (2.0 * a);
            let p = e + d * s;
            if s > 0.0 && p.z >= -depth && p.z <= 0.0 {
                let rho = p.x.hypot(p.y).max(1e-12);
                return (
                    s,
                    Vector3::new(-p.x / rho, -p.y / rho, 0.0),
                    sky(-p.z, true),
                    1,
                );
            }
        }
    }
    let s = if d.z < -1e-15 {
        (-depth - e.z) / d.z
    } else {
        0.0
    };
    (s.max(0.0), Vector3::z(), sky(depth, false), 2)
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::camera::scene::{Scene, SceneParams};
    use pih_sim::lanes::Avx2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Shadow rays from the table beside the block and from above its top, four at a time:
    /// where the lanes decide, they say what the scalar test says, and both answers come often.
    #[test]
    fn blocks_lanes_is_blocks() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (mut blocked, mut decided, mut total) = (0, 0, 0);
        for _ in 0..200 {
            let scene = Scene::random(&SceneParams::default(), &mut rng).unwrap();
            let f = &scene.fixture;
            let yaw = Turn::of(f.yaw_rad);
            for _ in 0..100 {
                let rays: [(Ray, f64); 4] = std::array::from_fn(|_| {
                    let o = Vector3::new(
                        f.hole_centre_m[0] + rng.random_range(-0.15..0.15),
                        f.hole_centre_m[1] + rng.random_range(-0.15..0.15),
                        if rng.random_bool(0.7) {
                            scene.table.z_m + 2e-6
                        } else {
                            2e-6
                        },
                    );
                    let to = Vector3::new(
                        rng.random_range(-0.4..0.4),
                        rng.random_range(-0.4..0.4),
                        rng.random_range(0.05..0.6),
                    );
                    let v = to - o;
                    (Ray { o, d: v / v.norm() }, v.norm())
                });
                let o = V4::from_lanes(avx2, &rays.map(|(r, _)| r.o));
                let d = V4::from_lanes(avx2, &rays.map(|(r, _)| r.d));
                let len = avx2.lanes(rays.map(|(_, len)| len));
                for tried in [0b1111, 0b0101] {
                    // SAFETY: `Avx2::detect` found AVX2.
                    let Some(stops) = (unsafe { f.blocks_lanes(&o, &d, len, yaw, tried) }) else {
                        continue;
                    };
                    for (l, (ray, len)) in rays.iter().enumerate() {
                        if tried & (1 << l) == 0 {
                            assert_eq!(stops & (1 << l), 0);
                            continue;
                        }
                        let scalar = f.blocks(ray, *len, yaw);
                        assert_eq!(stops & (1 << l) != 0, scalar, "{ray:?} {len}");
                        blocked += usize::from(scalar);
                        decided += 1;
                    }
                }
                total += 6;
            }
        }
        // Points under the block (which no camera sees) are left to the scalar test.
        assert!(decided * 3 > total * 2, "{decided} of {total} decided");
        assert!(
            blocked * 20 > decided && blocked * 2 < decided,
            "{blocked} of {decided}"
        );
    }
}
