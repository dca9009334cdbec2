//! Four camera rays at once, where the processor has AVX2, for pixels that see a flat face lit
//! from above: the table, or the fixture's top away from its cuts and marks. Each answer is lane
//! by lane the bits of [`PreparedScene::cast_pixel`] and of the shadow tests; any four rays that
//! might be answered otherwise are declined, and the caller casts them one at a time.
//!
//! A primitive in a ray's fan list is skipped by the scalar cast where the ray misses its
//! bounding box. The lanes run that same box test, so that rays passing beside an object (or a
//! shadow segment passing beside one) still go four at a time.

use nalgebra::Vector3;

use super::PreparedScene;
use crate::camera::raycast::EPS;
use crate::camera::raycast::bounds::inverse_lanes;
use crate::camera::raycast::local::rot_z;
use crate::camera::scene::Material;
use pih_sim::lanes::{Avx2, F4, V4};

/// Four camera rays that meet one flat face, from [`PreparedScene::flat_lanes`] (W). The face's
/// normal is +z and it sees the whole sky.
pub(crate) struct FlatLanes<'a> {
    /// The points hit, m.
    pub p: V4,
    /// Diffuse colours after texture, R, G, B.
    pub albedo: [F4; 3],
    /// The face's material (its highlight).
    pub material: &'a Material,
    /// The face's surface id: 0 the table, 1 the fixture's top.
    pub id: u32,
}

/// `v` normalised, lane by lane as nalgebra's `normalize` (each component divided by the norm).
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn unit(v: &V4) -> V4 {
    let norm = (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
    V4 {
        x: v.x / norm,
        y: v.y / norm,
        z: v.z / norm,
    }
}

/// The fan lists of four rays as sets, one per lane (bit i: primitive i).
#[derive(Debug, Clone, Copy)]
struct Listed([u64; 4]);

impl Listed {
    /// Every primitive some lane lists.
    fn union(&self) -> u64 {
        self.0.iter().fold(0, |u, s| u | s)
    }

    /// Bit l set where lane l lists primitive `i`.
    fn lanes_of(&self, i: u32) -> u32 {
        (0..4).fold(0, |m, l| m | (((self.0[l] >> i) & 1) as u32) << l)
    }

    /// The same sets without primitive `i`.
    fn without(self, i: u32) -> Self {
        Self(self.0.map(|s| s & !(1 << i)))
    }
}

impl<'a> PreparedScene<'a> {
    /// Four camera rays through image points (u[l], v) (pixels) that meet the table, or all four
    /// the fixture's top, and nothing nearer: the points hit and their colours, lane by lane the
    /// bits of [`Self::cast_pixel`] and `Table::hit_at`. `None` where any ray may meet anything
    /// else, a cut or a mark, or its colour needs the scalar path.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn flat_lanes(
        &self,
        avx2: Avx2,
        u: [f64; 4],
        v: f64,
        t_max: f64,
    ) -> Option<FlatLanes<'a>> {
        let k = self.camera.intrinsics();
        let qy = (v - k.cy) / k.fy;
        let qx = (avx2.lanes(u) - k.cx) / k.fx;
        let listed = Listed(self.eye.sets_at_lanes(qx, avx2.splat(qy))?);
        let table = &self.scene.table;
        let o = self.eye.centre;
        if o.z <= table.z_m {
            return None;
        }
        // rot · (qx, qy, 1) in nalgebra's order, then normalised: `Camera::ray_w`.
        let q = V4 {
            x: qx,
            y: avx2.splat(qy),
            z: avx2.splat(1.0),
        };
        let d = unit(&V4::transformed(self.camera.rotation(), &q));
        // `Table::distance`, which the cast takes first.
        let t = (table.z_m - o.z) / d.z;
        let missed =
            d.z.ge(avx2.splat(-1e-15))
                .or(t.le(avx2.splat(EPS)))
                .or(t.gt(avx2.splat(t_max)));
        if missed.any() {
            return None;
        }
        let at = |t: F4| V4 {
            x: d.x * t + o.x,
            y: d.y * t + o.y,
            z: d.z * t + o.z,
        };
        let fixture = if listed.union() == 0 {
            0
        } else {
            let eye = V4 {
                x: avx2.splat(o.x),
                y: avx2.splat(o.y),
                z: avx2.splat(o.z),
            };
            let inv = inverse_lanes(&d);
            // The fixture, number 0, is tried first with the table's distance as the limit. The
            // others must be missed at that limit, so also at the fixture's nearer hit.
            if !self.all_missed(&listed.without(0), &eye, &inv, t) {
                return None;
            }
            listed.lanes_of(0) & self.bounds[0].meets_lanes(&eye, &inv, t).bits()
        };
        match fixture {
            0 => {
                let p = at(t);
                let albedo = table.albedo_lanes(&p, self.grain)?;
                Some(FlatLanes {
                    p,
                    albedo,
                    material: &table.material,
                    id: 0,
                })
            }
            0b1111 => {
                let top = self.fixture_top_lanes(&d, t)?;
                let m = &self.scene.fixture.material;
                Some(FlatLanes {
                    p: at(top),
                    albedo: m.albedo.map(|c| avx2.splat(c)),
                    material: m,
                    id: 1,
                })
            }
            _ => None,
        }
    }

    /// The distances (m) at which four camera rays along `d` (W) enter the fixture's box
    /// through its top face within `t_max` (lane by lane), away from its cuts and marks: lane
    /// by lane those of `FixtureBlock::cast_ray_turned`. `None` where any ray may do otherwise.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn fixture_top_lanes(&self, d: &V4, t_max: F4) -> Option<F4> {
        let avx2 = t_max.avx2();
        let f = &self.scene.fixture;
        let (cos, sin) = (self.fixture_yaw.cos, self.fixture_yaw.sin);
        // The eye and the directions in F, as `to_local` turns them.
        let c = Vector3::new(f.hole_centre_m[0], f.hole_centre_m[1], 0.0);
        let o = rot_z(&(self.eye.centre - c), cos, -sin);
        let d = V4 {
            x: cos * d.x - (-sin) * d.y,
            y: (-sin) * d.x + cos * d.y,
            z: d.z,
        };
        // `local::slab` axis by axis; a direction along a face's plane goes its own way there.
        let flat = |x: F4| x.lt(avx2.splat(1e-15)).and(x.gt(avx2.splat(-1e-15)));
        if flat(d.x).or(flat(d.y)).or(flat(d.z)).any() {
            return None;
        }
        let slab = |o: f64, d: F4, lo: f64, hi: f64| {
            let inv = 1.0 / d;
            let (a, b) = ((lo - o) * inv, (hi - o) * inv);
            let swap = a.gt(b);
            (F4::select(swap, b, a), F4::select(swap, a, b), swap)
        };
        let min = |a: F4, b: F4| F4::select(b.lt(a), b, a);
        let max = |a: F4, b: F4| F4::select(a.lt(b), b, a);
        let [hx, hy] = f.half_size_m;
        let (near_x, far_x, _) = slab(o.x, d.x, -hx, hx);
        let (near_y, far_y, _) = slab(o.y, d.y, -hy, hy);
        let (top, far_z, downward) = slab(o.z, d.z, -f.height_m, 0.0);
        let (t0, t1) = (max(near_x, near_y), min(far_x, far_y));
        let exit = min(t1, far_z);
        // Entered through the top (the last axis, entered last and strictly), and within reach.
        let through_top = downward
            .and(t0.le(t1))
            .and(top.gt(t0))
            .and(top.le(exit))
            .and(exit.gt(avx2.splat(EPS)))
            .and(top.ge(avx2.splat(EPS)))
            .and(top.le(t_max));
        if through_top.bits() != 0b1111 {
            return None;
        }
        let q = V4 {
            x: d.x * top + o.x,
            y: d.y * top + o.y,
            z: d.z * top + o.z,
        };
        // `clearly_beyond` every cut's opening, as the cast asks first.
        for cut in &f.cuts {
            let r = cut.top_radius();
            let (x, y) = (q.x - cut.centre_m[0], q.y - cut.centre_m[1]);
            if (x * x + y * y).gt(avx2.splat(r * r * (1.0 + 1e-9))).bits() != 0b1111 {
                return None;
            }
        }
        let (x, y) = (q.x.to_array(), q.y.to_array());
        if (0..4).any(|l| f.marks.iter().any(|m| m.covers(x[l], y[l]))) {
            return None;
        }
        Some(top)
    }

    /// Whether every lane's segment from `o` (directions with [`inverse`]s `inv`, parameters 0
    /// to `s_max`) misses the bounding box of each primitive that lane lists: then the scalar
    /// cast and shadow test skip them all.
    ///
    /// [`inverse`]: crate::camera::raycast::bounds::inverse
    #[target_feature(enable = "avx2")]
    #[inline]
    fn all_missed(&self, listed: &Listed, o: &V4, inv: &V4, s_max: F4) -> bool {
        let mut rest = listed.union();
        while rest != 0 {
            let i = rest.trailing_zeros();
            rest &= rest - 1;
            let met = self.bounds[i as usize].meets_lanes(o, inv, s_max).bits();
            if met & listed.lanes_of(i) != 0 {
                return false;
            }
        }
        true
    }

    /// Whether the shadow segments from four points `p` of a flat face (W, m; normal +z) to the
    /// light and to the stereo partner all end unblocked, as the scalar test finds when they do
    /// not go down and miss every bounding box their fans list: `true` means none is occluded.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn flat_segments_clear(&self, p: &V4) -> bool {
        let avx2 = p.x.avx2();
        // o = p + n 2e-6 with n = (0, 0, 1), component by component as the scalar sum does.
        let lift = avx2.splat(2e-6);
        let o = V4 {
            x: p.x + avx2.splat(0.0) * lift,
            y: p.y + avx2.splat(0.0) * lift,
            z: p.z + avx2.splat(1.0) * lift,
        };
        [&self.light, &self.partner].into_iter().all(|fan| {
            let v = V4 {
                x: avx2.splat(fan.centre.x) - o.x,
                y: avx2.splat(fan.centre.y) - o.y,
                z: avx2.splat(fan.centre.z) - o.z,
            };
            // A segment that does not go down never meets the table.
            if v.z.ge(avx2.splat(0.0)).bits() != 0b1111 {
                return false;
            }
            let back = V4 {
                x: -v.x,
                y: -v.y,
                z: -v.z,
            };
            let Some(sets) = fan.sets_along_lanes(&back) else {
                return false;
            };
            let listed = Listed(sets);
            listed.union() == 0 || self.all_missed(&listed, &o, &inverse_lanes(&v), avx2.splat(1.0))
        })
    }
}
