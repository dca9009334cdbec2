//! A scene made ready for the many rays of one frame: the cosines and sines of the yaws and of
//! the table's grain computed once, and for the camera's eye, the light and the stereo partner a
//! [`Fan`] of the primitives each direction can meet, so that a ray runs the exact tests of a few
//! primitives instead of all of them, each first against its grown bounding box. The answers are
//! exactly those of the scene's own [`RayCast`](super::RayCast) cast and its shadow test: what is
//! skipped cannot be hit, the rest is tried in the same order with the same arithmetic, and the
//! table's colour is worked out only where the table stays the nearest hit.

use nalgebra::{Matrix3, Vector3};

use super::bounds::{Aabb, inverse};
use super::fan::Fan;
use super::local::Turn;
use super::{Hit, Nearest, Ray};
use crate::camera::Camera;
use crate::camera::scene::Scene;

#[cfg(target_arch = "x86_64")]
mod lanes;
#[cfg(target_arch = "x86_64")]
pub(crate) use lanes::unit;

/// A scene with its per-frame constants, for rays from one eye and shadow rays to two points.
///
/// Primitives are numbered 0 (the fixture), 1 to n (the cylinders), then the boxes: the order of
/// the scene's cast.
#[derive(Debug, Clone)]
pub(crate) struct PreparedScene<'a> {
    scene: &'a Scene,
    camera: &'a Camera,
    fixture_yaw: Turn,
    box_yaws: Vec<Turn>,
    grain: Turn,
    bounds: Vec<Aabb>,
    eye: Fan,
    light: Fan,
    partner: Fan,
}

/// One primitive of the numbering.
enum Part {
    Fixture,
    Cylinder(usize),
    Box(usize),
}

impl<'a> PreparedScene<'a> {
    /// `scene` prepared for the primary rays of `camera`, and for shadow rays toward the scene's
    /// light and toward `partner` (W, m), the stereo partner's centre.
    pub(crate) fn new(scene: &'a Scene, camera: &'a Camera, partner: Vector3<f64>) -> Self {
        let eye = camera.position().coords;
        let fixture_yaw = Turn::of(scene.fixture.yaw_rad);
        let box_yaws: Vec<Turn> = scene.boxes.iter().map(|b| Turn::of(b.yaw_rad)).collect();
        let bounds: Vec<Aabb> = std::iter::once(Aabb::of_fixture(&scene.fixture, fixture_yaw))
            .chain(scene.cylinders.iter().map(Aabb::of_cylinder))
            .chain(
                scene
                    .boxes
                    .iter()
                    .zip(&box_yaws)
                    .map(|(b, &y)| Aabb::of_block(b, y)),
            )
            .collect();
        let w_to_cam = camera.rotation().transpose();
        // Looking down from the light: what its shadow rays can meet lies below it.
        let down = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        Self {
            scene,
            camera,
            fixture_yaw,
            box_yaws,
            grain: Turn::of(scene.table.grain[1]),
            eye: Fan::new(eye, w_to_cam, &bounds),
            light: Fan::new(Vector3::from(scene.light.position_m), down, &bounds),
            partner: Fan::new(partner, w_to_cam, &bounds),
            bounds,
        }
    }

    /// The scene.
    pub(crate) fn scene(&self) -> &'a Scene {
        self.scene
    }

    fn part(&self, i: u32) -> Part {
        let (i, nc) = (i as usize, self.scene.cylinders.len());
        match i {
            0 => Part::Fixture,
            _ if i <= nc => Part::Cylinder(i - 1),
            _ => Part::Box(i - 1 - nc),
        }
    }

    /// The camera's ray through image point (u, v) (pixels), and the scene's cast of it
    /// (`RayCast::cast_ray` of [`Scene`]): the same hit, distance, normal and surface id.
    pub(crate) fn cast_pixel(&self, u: f64, v: f64, t_max: f64) -> (Ray, Option<Hit>) {
        let ray = Ray {
            o: self.eye.centre,
            d: self.camera.ray_w(u, v),
        };
        // The ray's direction in the camera's frame is (qx, qy, 1) up to its length and a
        // rounding: no need to turn it back.
        let k = self.camera.intrinsics();
        let list = self.eye.at((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let hit = self.cast_listed(&ray, t_max, list);
        (ray, hit)
    }

    /// The scene's cast of `ray` (from anywhere) trying the primitives of `list` (in order) only.
    fn cast_listed(&self, ray: &Ray, t_max: f64, list: &[u32]) -> Option<Hit> {
        let s = self.scene;
        // The table comes first in the scene's order; its colour (two sines) is only worked out
        // if nothing after it is as near.
        let table = s.table.distance(ray, t_max);
        let mut nearest = Nearest {
            ray,
            limit: table.unwrap_or(t_max),
            hit: None,
        };
        // A direction that meets no bounding box (the table alone) needs no reciprocals.
        let inv = if list.is_empty() {
            Vector3::zeros()
        } else {
            inverse(&ray.d)
        };
        for &i in list {
            if !self.bounds[i as usize].meets(&ray.o, &inv, nearest.limit) {
                continue;
            }
            match self.part(i) {
                Part::Fixture => nearest.offer_with(
                    |r, t| s.fixture.cast_ray_turned(r, t, self.fixture_yaw),
                    |h| h.id,
                ),
                Part::Cylinder(k) => nearest.offer(&s.cylinders[k], |h| {
                    1000 + 2 * k as u32 + u32::from(h.n.z > 0.5)
                }),
                Part::Box(k) => nearest.offer_with(
                    |r, t| s.boxes[k].cast_ray_turned(r, t, self.box_yaws[k]),
                    |_| 2000 + k as u32,
                ),
            }
        }
        match (nearest.hit, table) {
            (None, Some(t)) => Some(s.table.hit_at(ray, t, self.grain)),
            (hit, _) => hit,
        }
    }

    /// The scene's shadow test (`Scene::occluded`) of the segment from surface point `p` (normal
    /// `n`, W) to the light.
    pub(crate) fn occluded_to_light(&self, p: &Vector3<f64>, n: &Vector3<f64>) -> bool {
        self.occluded(p, n, &self.light)
    }

    /// The scene's shadow test of the segment from surface point `p` (normal `n`, W) to the
    /// stereo partner.
    pub(crate) fn occluded_to_partner(&self, p: &Vector3<f64>, n: &Vector3<f64>) -> bool {
        self.occluded(p, n, &self.partner)
    }

    // Inlined into the renderer's pixel loops with the functions that call it there
    // (`camera/render.rs`): alone it saved 1.7 % of a frame's instructions and no time that
    // could be measured, together they save 4 % of the instructions and 3–8 % of the time.
    #[inline(always)]
    fn occluded(&self, p: &Vector3<f64>, n: &Vector3<f64>, fan: &Fan) -> bool {
        // As `Scene::occluded`: start just off the surface.
        let o = p + n * 2e-6;
        let v = fan.centre - o;
        let list = fan.along(&-v);
        if list.is_empty() && v.z >= 0.0 {
            // Only the table is left, and a segment that does not go down never meets it.
            return false;
        }
        let len = v.norm();
        if len < 1e-12 {
            return false;
        }
        let ray = Ray { o, d: v / len };
        let s = self.scene;
        let inv = inverse(&v);
        // Which primitives block a segment does not depend on the order they are tried in.
        list.iter()
            .filter(|&&i| self.bounds[i as usize].meets(&o, &inv, 1.0))
            .any(|&i| match self.part(i) {
                Part::Fixture => s.fixture.blocks(&ray, len, self.fixture_yaw),
                Part::Cylinder(k) => super::RayCast::cast_ray(&s.cylinders[k], &ray, len).is_some(),
                Part::Box(k) => s.boxes[k]
                    .cast_ray_turned(&ray, len, self.box_yaws[k])
                    .is_some(),
            })
            || s.table.distance(&ray, len).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraParams;
    use crate::camera::raycast::RayCast;
    use crate::camera::scene::SceneParams;
    use nalgebra::Point3;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Bit for bit the same answer.
    fn same(a: &Option<Hit>, b: &Option<Hit>) -> bool {
        match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => {
                let bits = |h: &Hit| {
                    let mut v = vec![h.t, h.sky, h.specular, h.shininess];
                    v.extend(h.n.iter());
                    v.extend(h.albedo);
                    v.into_iter().map(f64::to_bits).collect::<Vec<_>>()
                };
                a.id == b.id && bits(a) == bits(b)
            }
            _ => false,
        }
    }

    fn unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            if v.norm() > 0.1 && v.norm() < 1.0 {
                return v.normalize();
            }
        }
    }

    #[test]
    fn prepared_cast_and_shadow_tests_match_trying_every_primitive() {
        let camera = CameraParams::default().camera().unwrap();
        let eye = camera.position().coords;
        let partner = eye + camera.rotation() * Vector3::new(0.05, 0.0, 0.0);
        let k = *camera.intrinsics();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut hits, mut shadowed) = (0, 0);
        for params in [SceneParams::default(), SceneParams::hard()] {
            for _ in 0..12 {
                let scene = Scene::random(&params, &mut rng).unwrap();
                let light = Vector3::from(scene.light.position_m);
                let prepared = PreparedScene::new(&scene, &camera, partner);
                let bounds: Vec<Aabb> =
                    std::iter::once(Aabb::of_fixture(&scene.fixture, prepared.fixture_yaw))
                        .chain(scene.cylinders.iter().map(Aabb::of_cylinder))
                        .collect();
                for _ in 0..1500 {
                    // Through the image (a little beyond it too), or through the image of a
                    // point of the fixture's or a cylinder's bounding box (edges, rims).
                    let (u, v) = if rng.random_bool(0.5) {
                        (
                            rng.random_range(-20.0..f64::from(k.width) + 20.0),
                            rng.random_range(-20.0..f64::from(k.height) + 20.0),
                        )
                    } else {
                        let b = &bounds[rng.random_range(0..bounds.len())];
                        let p = Vector3::from_fn(|i, _| {
                            let (lo, hi) = (b.lo[i], b.hi[i]);
                            *[lo, hi, rng.random_range(lo..hi)]
                                .get(rng.random_range(0..3usize))
                                .unwrap()
                        });
                        let (u, v, _) = camera.project(&Point3::from(p)).unwrap();
                        (u, v)
                    };
                    let (ray, fast) = prepared.cast_pixel(u, v, 100.0);
                    assert_eq!(ray.d, camera.ray_w(u, v));
                    let slow = scene.cast_ray(&ray, 100.0);
                    assert!(same(&fast, &slow), "{u} {v}");
                    let mut from = vec![(
                        Vector3::new(
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.06..0.1),
                        ),
                        unit(&mut rng),
                    )];
                    if let Some(h) = slow {
                        hits += 1;
                        from.push((ray.o + ray.d * h.t, h.n));
                    }
                    for (p, n) in from {
                        let to_light = scene.occluded(&p, &n, &light);
                        shadowed += usize::from(to_light);
                        assert_eq!(prepared.occluded_to_light(&p, &n), to_light, "{p} {n}");
                        let to_partner = scene.occluded(&p, &n, &partner);
                        assert_eq!(prepared.occluded_to_partner(&p, &n), to_partner);
                    }
                }
            }
        }
        // The rays did meet the scene, and some points were in shadow.
        assert!(hits > 20_000 && shadowed > 1000, "{hits} {shadowed}");
    }
}
