//! Conservative bounding boxes of the scene's primitives: axis-aligned boxes in W that hold a
//! primitive and a margin, so that a ray which misses one cannot hit what is inside.

use nalgebra::Vector3;

use super::local::Turn;
use crate::camera::scene::{Block, Cylinder, FixtureBlock};
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{B4, F4, V4};

/// How much a bounding box is grown on every side, m. The exact tests place their hits within
/// about 1e-15 m of the surface (and a box's slab test admits its faces exactly), so a micrometre
/// is many orders of magnitude more than any rounding, and a negligible loss of culling.
const MARGIN_M: f64 = 1e-6;

/// An axis-aligned box in W, m.
#[derive(Debug, Clone, Copy)]
pub(super) struct Aabb {
    /// Lowest corner, W, m.
    pub lo: Vector3<f64>,
    /// Highest corner, W, m.
    pub hi: Vector3<f64>,
}

impl Aabb {
    /// The box from `lo` to `hi` grown by the margin.
    fn grown(lo: Vector3<f64>, hi: Vector3<f64>) -> Self {
        let m = Vector3::repeat(MARGIN_M);
        Self {
            lo: lo - m,
            hi: hi + m,
        }
    }

    /// A box of half sizes (hx, hy) about (cx, cy), turned by `yaw` about z, from z0 to z1.
    fn turned_box(c: [f64; 2], [hx, hy]: [f64; 2], yaw: Turn, z0: f64, z1: f64) -> Self {
        let ex = yaw.cos.abs() * hx + yaw.sin.abs() * hy;
        let ey = yaw.sin.abs() * hx + yaw.cos.abs() * hy;
        Self::grown(
            Vector3::new(c[0] - ex, c[1] - ey, z0),
            Vector3::new(c[0] + ex, c[1] + ey, z1),
        )
    }

    /// Around an upright cylinder.
    pub(super) fn of_cylinder(c: &Cylinder) -> Self {
        let (r, [x, y]) = (c.radius_m, c.centre_m);
        Self::grown(
            Vector3::new(x - r, y - r, c.base_z_m),
            Vector3::new(x + r, y + r, c.base_z_m + c.height_m),
        )
    }

    /// Around a box on the table, whose yaw is `yaw`.
    pub(super) fn of_block(b: &Block, yaw: Turn) -> Self {
        let [hx, hy, h] = b.size_m;
        Self::turned_box(b.centre_m, [hx, hy], yaw, b.base_z_m, b.base_z_m + h)
    }

    /// Around the fixture block (its cuts are inside it), whose yaw is `yaw`.
    pub(super) fn of_fixture(f: &FixtureBlock, yaw: Turn) -> Self {
        Self::turned_box(f.hole_centre_m, f.half_size_m, yaw, -f.height_m, 0.0)
    }

    /// Whether the segment from `o` (W, m) along a direction for parameters 0 to `s_max` can meet
    /// the box, given `inv`, the direction's [`inverse`]. Conservative by a relative 1e-9 on the
    /// parameters, and true for a NaN origin.
    #[inline]
    pub(super) fn meets(&self, o: &Vector3<f64>, inv: &Vector3<f64>, s_max: f64) -> bool {
        let (mut s0, mut s1): (f64, f64) = (-1e-9, s_max * (1.0 + 1e-9) + 1e-9);
        for k in 0..3 {
            let a = (self.lo[k] - o[k]) * inv[k];
            let b = (self.hi[k] - o[k]) * inv[k];
            let (near, far) = if a <= b { (a, b) } else { (b, a) };
            s0 = s0.max(near);
            s1 = s1.min(far);
        }
        s0 <= s1
    }

    /// [`Self::meets`] of four segments at once: from `o` along directions whose [`inverse`]s
    /// are `inv`, for parameters 0 to `s_max`, lane by lane the same answer for finite origins.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn meets_lanes(&self, o: &V4, inv: &V4, s_max: F4) -> B4 {
        // f64::min and max of lanes that are not NaN (the products of finite numbers are not).
        let min = |a: F4, b: F4| F4::select(b.lt(a), b, a);
        let max = |a: F4, b: F4| F4::select(a.lt(b), b, a);
        let (mut s0, mut s1) = (s_max.splat(-1e-9), s_max * (1.0 + 1e-9) + 1e-9);
        for (k, (o, inv)) in [(o.x, inv.x), (o.y, inv.y), (o.z, inv.z)]
            .into_iter()
            .enumerate()
        {
            let a = (self.lo[k] - o) * inv;
            let b = (self.hi[k] - o) * inv;
            let ordered = a.le(b);
            s0 = max(s0, F4::select(ordered, a, b));
            s1 = min(s1, F4::select(ordered, b, a));
        }
        s0.le(s1)
    }

    /// The eight corners.
    pub(super) fn corners(&self) -> [Vector3<f64>; 8] {
        let (l, h) = (&self.lo, &self.hi);
        std::array::from_fn(|i| {
            Vector3::new(
                if i & 1 == 0 { l.x } else { h.x },
                if i & 2 == 0 { l.y } else { h.y },
                if i & 4 == 0 { l.z } else { h.z },
            )
        })
    }
}

/// 1 / `dir` per component, for [`Aabb::meets`], with components nearer to 0 than 1e-300 taken as
/// 1e-300: the products stay finite (never 0 × ∞), and a ray parallel to a slab is still in
/// it exactly where its origin is.
pub(super) fn inverse(dir: &Vector3<f64>) -> Vector3<f64> {
    dir.map(|x| 1.0 / if x.abs() < 1e-300 { 1e-300 } else { x })
}

/// [`inverse`] of four directions, lane by lane the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) fn inverse_lanes(dir: &V4) -> V4 {
    let one = |x: F4| {
        let tiny = x.lt(x.splat(1e-300)).and(x.gt(x.splat(-1e-300)));
        1.0 / F4::select(tiny, x.splat(1e-300), x)
    };
    V4 {
        x: one(dir.x),
        y: one(dir.y),
        z: one(dir.z),
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use pih_sim::lanes::Avx2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Four segments at once get the scalar test's answers and inverses bit for bit, with
    /// directions along the axes, tiny components, both zeros, and segments that end at a face.
    #[test]
    fn meets_lanes_is_meets() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut met, mut total) = (0, 0);
        for _ in 0..20_000 {
            let lo = Vector3::from_fn(|_, _| rng.random_range(-0.2..0.1));
            let b = Aabb::grown(lo, lo + Vector3::from_fn(|_, _| rng.random_range(0.0..0.1)));
            let o: [Vector3<f64>; 4] =
                std::array::from_fn(|_| Vector3::from_fn(|_, _| rng.random_range(-0.4..0.4)));
            // Toward a point near the box, with components zeroed or made tiny at random.
            let d: [Vector3<f64>; 4] = std::array::from_fn(|l| {
                let near =
                    Vector3::from_fn(|i, _| rng.random_range(b.lo[i] - 0.02..b.hi[i] + 0.02));
                (near - o[l]).map(|x| match rng.random_range(0..16u8) {
                    0 => 0.0,
                    1 => -0.0,
                    2 => rng.random_range(-1e-299..1e-299),
                    _ => x,
                })
            });
            let s_max: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.0..2.0));
            let inv = d.map(|d| inverse(&d));
            // SAFETY (both calls): `Avx2::detect` found AVX2.
            let lanes_inv = unsafe { inverse_lanes(&V4::from_lanes(avx2, &d)) }.to_lanes();
            for l in 0..4 {
                assert_eq!(lanes_inv[l].map(f64::to_bits), inv[l].map(f64::to_bits));
            }
            let bits = unsafe {
                b.meets_lanes(
                    &V4::from_lanes(avx2, &o),
                    &V4::from_lanes(avx2, &inv),
                    avx2.lanes(s_max),
                )
            }
            .bits();
            for l in 0..4 {
                let scalar = b.meets(&o[l], &inv[l], s_max[l]);
                assert_eq!(bits & (1 << l) != 0, scalar, "lane {l}");
                met += usize::from(scalar);
                total += 1;
            }
        }
        // Both answers were given often.
        assert!(met * 8 > total && met * 2 < total, "{met} of {total}");
    }
}
