//! Four camera rays at once, where the processor has AVX2, for pixels that see a flat face lit
//! from above: the table, or the fixture's top away from its cuts and marks. Each answer is lane
//! by lane the bits of [`PreparedScene::cast_pixel`] and of the shadow tests; any four rays that
//! might be answered otherwise are declined, and the caller casts them one at a time.
//!
//! A primitive in a ray's fan list is skipped by the scalar cast where the ray misses its
//! bounding box. The lanes run that same box test, so that rays passing beside an object (or a
//! shadow segment passing beside one) still go four at a time.

use super::PreparedScene;
use crate::camera::raycast::EPS;
use crate::camera::raycast::bounds::inverse_lanes;
use crate::camera::raycast::fan::Fan;
use crate::camera::scene::Material;
use pih_sim::lanes::{Avx2, B4, F4, V4};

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

/// Four rays against the fixture's box in F, from [`PreparedScene::fixture_slab`].
struct FixtureSlab {
    /// Lanes whose ray runs along a face's plane (where the slab test takes its own branch).
    flat: B4,
    /// Lanes whose ray misses the block, or meets it out of the cast's reach.
    missed: B4,
    /// Lanes whose ray enters the block through its top face; the others not missed enter
    /// through a side or the bottom.
    through_top: B4,
    /// Distance to the top face's plane along each ray, m.
    top: F4,
    /// The rays' origins in F, m.
    o: V4,
    /// The rays' directions in F.
    d: V4,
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
        // The lanes whose ray the cast offers the fixture (number 0), which it tries first with
        // the table's distance as the limit. The others must be missed at that limit, so also at
        // the fixture's nearer hit.
        let tried = if listed.union() == 0 {
            0
        } else {
            let eye = V4 {
                x: avx2.splat(o.x),
                y: avx2.splat(o.y),
                z: avx2.splat(o.z),
            };
            let inv = inverse_lanes(&d);
            if !self.all_missed(&listed.without(0), &eye, &inv, t) {
                return None;
            }
            listed.lanes_of(0) & self.bounds[0].meets_lanes(&eye, &inv, t).bits()
        };
        let (on_top, top) = match tried {
            0 => (0, t),
            _ => self.fixture_top_lanes(&d, t, tried)?,
        };
        match on_top {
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

    /// Four rays from `o` along unit directions `d` (W) against the fixture's box, lane by lane
    /// the arithmetic of `FixtureBlock::cast_ray_turned` up to its choice of face, with `t_max`
    /// (m) the cast's reach.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn fixture_slab(&self, o: &V4, d: &V4, t_max: F4) -> FixtureSlab {
        let avx2 = t_max.avx2();
        let f = &self.scene.fixture;
        let (cos, sin) = (self.fixture_yaw.cos, self.fixture_yaw.sin);
        // `to_local`: relative to the hole's axis, then turned by minus the yaw.
        let (cx, cy) = (f.hole_centre_m[0], f.hole_centre_m[1]);
        let turn = |x: F4, y: F4, z: F4| V4 {
            x: cos * x - (-sin) * y,
            y: (-sin) * x + cos * y,
            z,
        };
        let o = turn(o.x - cx, o.y - cy, o.z - 0.0);
        let d = turn(d.x, d.y, d.z);
        let flat = |x: F4| x.lt(avx2.splat(1e-15)).and(x.gt(avx2.splat(-1e-15)));
        let slab = |o: F4, d: F4, lo: f64, hi: f64| {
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
        let (entry, exit) = (max(t0, top), min(t1, far_z));
        // The slab's early returns, then the cast's reach.
        let missed = t0
            .gt(t1)
            .or(entry.gt(exit))
            .or(!exit.gt(avx2.splat(EPS)))
            .or(entry.lt(avx2.splat(EPS)))
            .or(entry.gt(t_max));
        FixtureSlab {
            flat: flat(d.x).or(flat(d.y)).or(flat(d.z)),
            // The top is the last axis: entered last, and strictly, it is the face entered.
            through_top: (!missed).and(downward).and(top.gt(t0)),
            missed,
            top,
            o,
            d,
        }
    }

    /// What four camera rays along `d` (W) meet of the fixture within `t_max` (m, lane by lane),
    /// as `FixtureBlock::cast_ray_turned` finds, for the lanes of `tried`: bit l of the answer's
    /// set where lane l enters the fixture's box through its top face away from its cuts and
    /// marks (at the distance in lane l, m), clear where the ray misses the block. `None` where
    /// one of them may meet a side, a cut or a mark.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn fixture_top_lanes(&self, d: &V4, t_max: F4, tried: u32) -> Option<(u32, F4)> {
        let avx2 = t_max.avx2();
        let f = &self.scene.fixture;
        let e = self.eye.centre;
        let eye = V4 {
            x: avx2.splat(e.x),
            y: avx2.splat(e.y),
            z: avx2.splat(e.z),
        };
        let slab = self.fixture_slab(&eye, d, t_max);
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
        // `clearly_beyond` every cut's opening, as the cast asks first.
        for cut in &f.cuts {
            let r = cut.top_radius();
            let (x, y) = (q.x - cut.centre_m[0], q.y - cut.centre_m[1]);
            let beyond = (x * x + y * y).gt(avx2.splat(r * r * (1.0 + 1e-9))).bits();
            if on_top & !beyond != 0 {
                return None;
            }
        }
        let (x, y) = (q.x.to_array(), q.y.to_array());
        let marked = |l: usize| f.marks.iter().any(|m| m.covers(x[l], y[l]));
        if (0..4).any(|l| on_top & (1 << l) != 0 && marked(l)) {
            return None;
        }
        Some((on_top, top))
    }

    /// Which of the shadow segments from `o` (W, m, just off a surface outside the block) along
    /// `v`, in the lanes of `tried`, the fixture stops, as `FixtureBlock::blocks` finds: bit l
    /// set where it stops lane l's. `None` where the answer needs the scalar test.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn fixture_blocks_lanes(&self, o: &V4, v: &V4, tried: u32) -> Option<u32> {
        let avx2 = o.x.avx2();
        let f = &self.scene.fixture;
        // `Scene::occluded`'s ray: the segment's unit direction, and its length as the reach.
        let len = (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
        let d = V4 {
            x: v.x / len,
            y: v.y / len,
            z: v.z / len,
        };
        let slab = self.fixture_slab(o, &d, len);
        // A point inside a cut has a test of its own; a segment entering through the top may
        // reach into a cut and out of it.
        let [hx, hy] = f.half_size_m;
        let abs_lt = |x: F4, h: f64| x.lt(avx2.splat(h)).and(x.gt(avx2.splat(-h)));
        let inside = slab
            .o
            .z
            .lt(avx2.splat(0.0))
            .and(abs_lt(slab.o.x, hx))
            .and(abs_lt(slab.o.y, hy))
            .and(slab.o.z.gt(avx2.splat(-f.height_m)));
        let short = len.lt(avx2.splat(1e-12));
        let unknown = slab.flat.or(inside).or(short).or(slab.through_top);
        if unknown.bits() & tried != 0 {
            return None;
        }
        Some(!slab.missed.bits() & tried)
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

    /// The shadow tests of the segments from four points `p` of a flat face (W, m; normal +z)
    /// to the light and to the stereo partner, lane by lane the scalar answers: bit l set where
    /// lane l's segment is occluded. The segments must rise, and miss every bounding box their
    /// fans list but the fixture's, which is then tested exactly; `None` otherwise.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn flat_shadows(&self, p: &V4) -> Option<[u32; 2]> {
        let avx2 = p.x.avx2();
        // o = p + n 2e-6 with n = (0, 0, 1), component by component as the scalar sum does.
        let lift = avx2.splat(2e-6);
        let o = V4 {
            x: p.x + avx2.splat(0.0) * lift,
            y: p.y + avx2.splat(0.0) * lift,
            z: p.z + avx2.splat(1.0) * lift,
        };
        let occluded = |fan: &Fan| {
            let v = V4 {
                x: avx2.splat(fan.centre.x) - o.x,
                y: avx2.splat(fan.centre.y) - o.y,
                z: avx2.splat(fan.centre.z) - o.z,
            };
            // A segment that does not go down never meets the table.
            if v.z.ge(avx2.splat(0.0)).bits() != 0b1111 {
                return None;
            }
            let back = V4 {
                x: -v.x,
                y: -v.y,
                z: -v.z,
            };
            let listed = Listed(fan.sets_along_lanes(&back)?);
            if listed.union() == 0 {
                return Some(0);
            }
            let (inv, whole) = (inverse_lanes(&v), avx2.splat(1.0));
            if !self.all_missed(&listed.without(0), &o, &inv, whole) {
                return None;
            }
            let tried = listed.lanes_of(0) & self.bounds[0].meets_lanes(&o, &inv, whole).bits();
            match tried {
                0 => Some(0),
                _ => self.fixture_blocks_lanes(&o, &v, tried),
            }
        };
        Some([occluded(&self.light)?, occluded(&self.partner)?])
    }
}
