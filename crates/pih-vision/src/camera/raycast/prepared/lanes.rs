//! Four camera rays at once, where the processor has AVX2, for pixels that see a flat face that
//! looks up: the table, the fixture's top away from its cuts and marks, or a cylinder's top. Each answer is lane
//! by lane the bits of [`PreparedScene::cast_pixel`] and of the shadow tests; any four rays that
//! might be answered otherwise are declined, and the caller casts them one at a time.
//!
//! A primitive in a ray's fan list is skipped by the scalar cast where the ray misses its
//! bounding box. The lanes run that same box test, so that rays passing beside an object (or a
//! shadow segment passing beside one) still go four at a time.

use super::{Part, PreparedScene};
use crate::camera::raycast::EPS;
use crate::camera::raycast::bounds::inverse_lanes;
use crate::camera::raycast::fan::Fan;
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
    /// The face's surface id: 0 the table, 1 the fixture's top, 1001 + 2k cylinder k's top.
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
}

impl<'a> PreparedScene<'a> {
    /// Four camera rays through image points (u[l], v) (pixels) that meet the table, or all four
    /// the fixture's top, or all four one cylinder's top, and nothing nearer: the points hit and
    /// their colours, lane by lane the bits of [`Self::cast_pixel`] and `Table::hit_at`. `None`
    /// where any ray may meet anything else, a cut or a mark, or its colour needs the scalar
    /// path.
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
        // The fixture (number 0) is tried first, with the table's distance as the limit; the
        // others are tried at that limit, so also at the fixture's nearer hit. They must be
        // missed, but for one cylinder whose top all four meet: the only hit before the table,
        // which the cast then takes.
        let (mut on_top, mut top) = (0, t);
        let mut raised = None;
        if listed.union() != 0 {
            let eye = V4 {
                x: avx2.splat(o.x),
                y: avx2.splat(o.y),
                z: avx2.splat(o.z),
            };
            let inv = inverse_lanes(&d);
            let mut rest = listed.union();
            while rest != 0 {
                let i = rest.trailing_zeros();
                rest &= rest - 1;
                let met = self.bounds[i as usize].meets_lanes(&eye, &inv, t).bits();
                let tried = listed.lanes_of(i) & met;
                if tried == 0 {
                    continue;
                }
                if i == 0 {
                    let f = &self.scene.fixture;
                    (on_top, top) = f.top_lanes(&eye, &d, t, self.fixture_yaw, tried)?;
                    continue;
                }
                match (self.stops_lanes(i, &eye, &d, t, tried)?, self.part(i)) {
                    (0, _) => {}
                    (0b1111, Part::Cylinder(k)) if raised.is_none() => {
                        let c = &self.scene.cylinders[k];
                        let (at_top, albedo) = c.top_lanes(&eye, &d, t)?;
                        raised = Some((k, at_top, albedo));
                    }
                    _ => return None,
                }
            }
        }
        if let Some((k, at_top, albedo)) = raised {
            return (on_top == 0).then(|| FlatLanes {
                p: at(at_top),
                albedo,
                material: &self.scene.cylinders[k].material,
                id: 1001 + 2 * k as u32,
            });
        }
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

    /// Which of four rays from `o` along unit directions `d` (W) primitive `i` stops within
    /// `t_max` (m), for the lanes of `tried`: bit l set where it stops lane l's, as its scalar
    /// cast finds (the fixture's as its shadow test does). `None` where a lane needs the scalar
    /// test.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn stops_lanes(&self, i: u32, o: &V4, d: &V4, t_max: F4, tried: u32) -> Option<u32> {
        let s = self.scene;
        let (hit, unknown) = match self.part(i) {
            Part::Fixture => return s.fixture.blocks_lanes(o, d, t_max, self.fixture_yaw, tried),
            Part::Cylinder(k) => s.cylinders[k].hits_lanes(o, d, t_max),
            Part::Box(k) => s.boxes[k].hits_lanes(o, d, t_max, self.box_yaws[k]),
        };
        (unknown & tried == 0).then_some(hit & tried)
    }

    /// The shadow test toward the light of four points `p` of a flat face (W, m; normal +z),
    /// lane by lane the scalar answers: bit l set where lane l's segment is occluded. The
    /// segments must rise; each primitive whose bounding box one meets is then tested exactly.
    /// `None` where a lane needs the scalar test.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn occluded_to_light_lanes(&self, p: &V4) -> Option<u32> {
        self.occluded_lanes(p, &self.light)
    }

    /// [`Self::occluded_to_light_lanes`] toward the stereo partner.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn occluded_to_partner_lanes(&self, p: &V4) -> Option<u32> {
        self.occluded_lanes(p, &self.partner)
    }

    /// The shadow test of four points `p` of a flat face toward the centre of `fan`.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn occluded_lanes(&self, p: &V4, fan: &Fan) -> Option<u32> {
        let avx2 = p.x.avx2();
        // o = p + n 2e-6 with n = (0, 0, 1), component by component as the scalar sum does.
        let lift = avx2.splat(2e-6);
        let o = V4 {
            x: p.x + avx2.splat(0.0) * lift,
            y: p.y + avx2.splat(0.0) * lift,
            z: p.z + avx2.splat(1.0) * lift,
        };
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
        // `Scene::occluded`'s ray: the segment's unit direction, its length the reach.
        let len = (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
        if len.lt(avx2.splat(1e-12)).any() {
            return None;
        }
        let d = V4 {
            x: v.x / len,
            y: v.y / len,
            z: v.z / len,
        };
        let (inv, whole) = (inverse_lanes(&v), avx2.splat(1.0));
        let (mut rest, mut occluded) = (listed.union(), 0);
        while rest != 0 {
            let i = rest.trailing_zeros();
            rest &= rest - 1;
            let met = self.bounds[i as usize].meets_lanes(&o, &inv, whole).bits();
            let tried = listed.lanes_of(i) & met;
            if tried != 0 {
                occluded |= self.stops_lanes(i, &o, &d, len, tried)?;
            }
        }
        Some(occluded)
    }
}
