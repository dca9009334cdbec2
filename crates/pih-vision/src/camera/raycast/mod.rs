//! Ray casting of a scene: the ray and hit types, the [`RayCast`] trait (the nearest hit of a
//! ray with one primitive), one private file per primitive implementing it, and the scene's
//! cast built on them (trying every primitive), with the same cast and shadow test made fast for
//! the rays of a frame in [`PreparedScene`] (bounding boxes, and fans of them by direction).
//!
//! Everything is in W, metres. A hit carries what the renderer shades with (normal, colour,
//! highlight, the share of the sky it sees) and the id of the surface it is on, so that the
//! renderer can tell edges between surfaces: 0 the table, 1 to 8 and 100 up the fixture (see
//! `fixture.rs`), 1000 + 2 i (+ 1 on its top) cylinder i, 2000 + i box i.

use nalgebra::Vector3;

use crate::camera::scene::{Material, Scene};

mod block;
mod bounds;
mod cylinder;
mod fan;
mod fixture;
mod local;
mod prepared;
mod table;
mod wave;

pub(crate) use prepared::PreparedScene;
#[cfg(target_arch = "x86_64")]
pub(crate) use prepared::unit;

/// A ray in W with a unit direction.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ray {
    /// Origin, W, m.
    pub o: Vector3<f64>,
    /// Unit direction, W.
    pub d: Vector3<f64>,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    /// Distance along the ray, m.
    pub t: f64,
    /// Unit normal of the surface, W, facing the ray's side.
    pub n: Vector3<f64>,
    /// Diffuse colour after texture.
    pub albedo: [f64; 3],
    /// Strength of the specular highlight, in [0, 1] (the material's).
    pub specular: f64,
    /// Blinn-Phong exponent (the material's).
    pub shininess: f64,
    /// Share of the sky (ambient light) the point sees, in (0, 1].
    pub sky: f64,
    /// Which surface: pixels whose neighbours hit another one are supersampled.
    pub id: u32,
}

/// Hits closer to a ray's origin than this (m) are the surface the ray starts on.
const EPS: f64 = 1e-7;

impl Hit {
    /// A hit on surface id 0 (the caller that knows better sets the id).
    fn new(t: f64, n: Vector3<f64>, m: &Material, albedo: [f64; 3], sky: f64) -> Self {
        Self {
            t,
            n,
            albedo,
            specular: m.specular,
            shininess: m.shininess,
            sky,
            id: 0,
        }
    }

    /// The same hit on surface `id`.
    fn with_id(mut self, id: u32) -> Self {
        self.id = id;
        self
    }
}

/// Something a ray can hit.
pub(crate) trait RayCast {
    /// The nearest hit of `ray` with this, at a distance of at most `t_max` (m) along it and not
    /// on the surface the ray starts from; `None` when there is none.
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit>;
}

/// The nearest hit so far of one ray, while the scene's primitives are tried in turn.
struct Nearest<'a> {
    ray: &'a Ray,
    /// The nearest hit's distance (or the ray's reach while there is none), m.
    limit: f64,
    hit: Option<Hit>,
}

impl Nearest<'_> {
    /// Casts the ray at `shape` up to the nearest hit so far; a hit there (a tie included: the
    /// later primitive wins, as the renderer always did) becomes the nearest, on surface `id(hit)`.
    fn offer(&mut self, shape: &impl RayCast, id: impl FnOnce(&Hit) -> u32) {
        self.offer_with(|ray, t_max| shape.cast_ray(ray, t_max), id);
    }

    /// [`Self::offer`] with the primitive's cast given as `cast(ray, t_max)`.
    fn offer_with(
        &mut self,
        cast: impl FnOnce(&Ray, f64) -> Option<Hit>,
        id: impl FnOnce(&Hit) -> u32,
    ) {
        if let Some(h) = cast(self.ray, self.limit) {
            self.limit = h.t;
            self.hit = Some(h.with_id(id(&h)));
        }
    }
}

impl RayCast for Scene {
    /// The nearest hit among the table, the fixture, the cylinders and the boxes (tried in this
    /// order), with its surface id.
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let mut nearest = Nearest {
            ray,
            limit: t_max,
            hit: None,
        };
        nearest.offer(&self.table, |h| h.id);
        nearest.offer(&self.fixture, |h| h.id);
        for (i, c) in self.cylinders.iter().enumerate() {
            nearest.offer(c, |h| 1000 + 2 * i as u32 + u32::from(h.n.z > 0.5));
        }
        for (i, b) in self.boxes.iter().enumerate() {
            nearest.offer(b, |_| 2000 + i as u32);
        }
        nearest.hit
    }
}

impl Scene {
    /// Whether the segment from surface point `p` (normal `n`, W) to `target` (W) is blocked,
    /// trying every primitive: the reference that [`PreparedScene`]'s shadow tests must match.
    #[cfg(test)]
    pub(crate) fn occluded(
        &self,
        p: &Vector3<f64>,
        n: &Vector3<f64>,
        target: &Vector3<f64>,
    ) -> bool {
        // Start just off the surface, so that the ray does not hit the point it leaves.
        let o = p + n * 2e-6;
        let v = target - o;
        let len = v.norm();
        if len < 1e-12 {
            return false;
        }
        let ray = Ray { o, d: v / len };
        // The fixture has its own test: a point inside a cut sees out only through the opening.
        self.fixture
            .blocks(&ray, len, local::Turn::of(self.fixture.yaw_rad))
            || self
                .cylinders
                .iter()
                .any(|c| c.cast_ray(&ray, len).is_some())
            || self.boxes.iter().any(|b| b.cast_ray(&ray, len).is_some())
            || self.table.cast_ray(&ray, len).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::scene::{DistractorParams, SceneParams};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_ray_down_the_hole_axis_hits_its_bottom_and_one_beside_it_the_top() {
        let p = SceneParams {
            distractors: DistractorParams::none(),
            ..Default::default()
        };
        let s = Scene::with_hole_at(&p, [0.01, 0.02], &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let down = Vector3::new(0.0, 0.0, -1.0);
        let h = s
            .cast_ray(
                &Ray {
                    o: Vector3::new(0.01, 0.02, 0.5),
                    d: down,
                },
                10.0,
            )
            .unwrap();
        assert!((h.t - (0.5 + s.hole.depth)).abs() < 1e-9, "{}", h.t);
        let h = s
            .cast_ray(
                &Ray {
                    o: Vector3::new(0.01 + 0.011, 0.02, 0.5),
                    d: down,
                },
                10.0,
            )
            .unwrap();
        assert!((h.t - 0.5).abs() < 1e-9);
        // A slanted ray into the hole meets its wall.
        let d = Vector3::new(0.6, 0.0, -1.0).normalize();
        let o = Vector3::new(0.01 - 0.3, 0.02, 0.5);
        let h = s.cast_ray(&Ray { o, d }, 10.0).unwrap();
        let p = o + d * h.t;
        assert!(
            ((p.x - 0.01).hypot(p.y - 0.02) - s.hole.radius).abs() < 1e-9,
            "{p}"
        );
        assert!(p.z < 0.0 && p.z > -s.hole.depth);
        // From the bottom of the hole the sky straight up is visible, sideways it is not.
        let bottom = Vector3::new(0.01, 0.02, -s.hole.depth);
        assert!(!s.occluded(&bottom, &Vector3::z(), &Vector3::new(0.01, 0.02, 1.0)));
        assert!(s.occluded(&bottom, &Vector3::z(), &Vector3::new(1.0, 0.02, 0.1)));
    }
}
