//! The fixture: the part with the hole, behind a small interface so that other shapes can follow.
//!
//! A fixture answers two questions about a point of the peg's surface, both in the world frame W:
//! how far the point is from the fixture (a signed distance used to skip parts of the peg that
//! cannot touch), and, if it penetrates, how deep, along which normal and over what share of the
//! sample's footprint (see [`Fixture::contact`]).

#[cfg(target_arch = "x86_64")]
use std::ops::Not;

use nalgebra::{Point3, Vector2, Vector3};

use crate::config::HoleConfig;
#[cfg(target_arch = "x86_64")]
use crate::lanes::{B4, F4, LANES, V4};

/// Where one peg-surface sample penetrates the fixture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penetration {
    /// Penetration depth along `normal`, m; negative for a gap within the query's reach.
    pub depth: f64,
    /// Outward unit normal of the fixture's surface at the contact, W.
    pub normal: Vector3<f64>,
    /// Share of the sample's footprint that the fixture's surface supports, in (0, 1].
    pub coverage: f64,
}

/// [`Penetration`]s of four samples at once ([`Fixture::contact_lanes`]): where `hit`, a lane
/// holds what [`Fixture::contact`] returns for its sample, bit for bit; elsewhere it means nothing.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub struct Penetrations {
    /// Whether the lane's sample has a penetration (the scalar query's `Some`).
    pub hit: B4,
    /// Penetration depths along `normal`, m.
    pub depth: F4,
    /// Outward unit normals of the fixture's surface at the contacts, W.
    pub normal: V4,
    /// Shares of the samples' footprints that the fixture supports.
    pub coverage: F4,
}

/// A point on the spine of one of the fixture's rounded convex edges (the centre line of the
/// fillet's circular cross-section), W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeSample {
    /// Point on the spine, W, m.
    pub position: Point3<f64>,
    /// Length of edge it stands for, m.
    pub length: f64,
    /// Radius of the fillet, m.
    pub radius: f64,
    /// Outward unit normals of the two faces the fillet joins, W: a contact belongs to the
    /// fillet when its normal lies between them.
    pub normals: [Vector3<f64>; 2],
}

/// A rigid fixture whose whole volume lies below the plane z = `top()` of W.
///
/// Contact is found from both sides: samples of the peg's surface against the fixture's faces
/// ([`Fixture::contact`]), and samples of the fixture's rounded edges against the peg
/// ([`Fixture::edges`]), since a convex edge can poke between surface samples however dense.
pub trait Fixture: Send + Sync {
    /// Height of the fixture's highest point in W, m.
    fn top(&self) -> f64;
    /// Signed distance from `p` (W) to the fixture's surface, m, negative inside. It must never
    /// exceed the true distance, so that a sphere of radius r around `p` cannot touch the fixture
    /// when it returns more than r + [`Fixture::margin`].
    fn signed_distance(&self, p: &Point3<f64>) -> f64;
    /// A cheaper lower bound of [`Fixture::signed_distance`] for culling, m.
    fn distance_bound(&self, p: &Point3<f64>) -> f64 {
        self.signed_distance(p)
    }
    /// How much farther than its signed distance a sample of footprint radius `footprint` may be
    /// and still report contact, m.
    fn margin(&self, footprint: f64) -> f64;
    /// Contact of a peg-surface sample at `p` whose own outward surface normal is `sample_normal`
    /// (W) and which stands for a patch of radius `footprint` (m), reported for penetrations
    /// down to `-reach` (a gap of up to `reach` m that the coming step may close).
    /// Contacts whose closest fixture point lies on a rounded edge are left to [`Fixture::edges`].
    fn contact(
        &self,
        p: &Point3<f64>,
        sample_normal: &Vector3<f64>,
        footprint: f64,
        reach: f64,
    ) -> Option<Penetration>;
    /// [`Fixture::contact`] of four samples at once (lane l: the sample at `p`'s lane l, with
    /// its normal and footprint), each lane the scalar query's answer bit for bit. The contact
    /// integral's AVX2 build asks this one; a fixture that overrides it answers all four with
    /// one chain of instructions. The default asks [`Fixture::contact`] lane by lane.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn contact_lanes(&self, p: &V4, sample_normal: &V4, footprint: F4, reach: f64) -> Penetrations {
        let avx2 = footprint.avx2();
        let (points, normals) = (p.to_lanes(), sample_normal.to_lanes());
        let footprint = footprint.to_array();
        let (mut hit, mut depth, mut coverage) = (0, [0.0; LANES], [0.0; LANES]);
        let mut normal = [Vector3::zeros(); LANES];
        for l in 0..LANES {
            let at = Point3::from(points[l]);
            if let Some(pen) = self.contact(&at, &normals[l], footprint[l], reach) {
                hit |= 1 << l;
                (depth[l], normal[l], coverage[l]) = (pen.depth, pen.normal, pen.coverage);
            }
        }
        Penetrations {
            hit: avx2.mask(hit),
            depth: avx2.lanes(depth),
            normal: V4::from_lanes(avx2, &normal),
            coverage: avx2.lanes(coverage),
        }
    }
    /// Samples along the fixture's rounded convex edges, about `spacing` apart (m).
    fn edges(&self, spacing: f64) -> Vec<EdgeSample>;
}

/// Samples whose normal is within this angle of the plate's downward normal meet the plate's top
/// face to face (cos 10°).
const FACE_TO_FACE_COS: f64 = 0.984_807_753_012_208;

/// A plate whose top is the plane z = 0 of W with a blind circular hole, an optional 45° chamfer
/// on the hole's edge and rounded convex edges.
///
/// Geometry is computed in the hole's axisymmetric profile plane (ρ, z): ρ the distance from the
/// hole's axis, z the height. The solid is the region below the profile polyline top → chamfer →
/// wall → bottom. Rounded edges come from an exact morphological opening: the profile is offset
/// inward by the edge radius, its signed distance computed exactly, and the radius subtracted.
#[derive(Debug, Clone, PartialEq)]
pub struct HolePlate {
    /// Position of the hole's axis in W's x-y plane, m.
    pub axis: Vector2<f64>,
    /// Radius of the hole's wall, m.
    pub radius: f64,
    /// Radius of the hole's opening at the top face (wall radius plus chamfer), m.
    pub top_radius: f64,
    /// Height of the hole's bottom, m.
    pub bottom: f64,
    edge_radius: f64,
    /// Eroded profile polyline (ρ, z), from far out on the top face to the axis at the bottom.
    eroded: [Vector2<f64>; 5],
    /// Whether each eroded vertex is a convex corner of the solid (the centre of a fillet).
    convex: [bool; 5],
    /// The eroded profile's segments, precomputed for the distance queries.
    segments: [Segment; 4],
    eroded_len: usize,
}

/// One segment of a profile polyline, with the solid on its left.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Segment {
    start: Vector2<f64>,
    /// Unit direction.
    dir: Vector2<f64>,
    len: f64,
    /// Outward unit normal (the right normal of `dir`).
    normal: Vector2<f64>,
}

impl HolePlate {
    /// A plate with the hole of `hole` whose axis passes through `axis` (W, m).
    pub fn new(hole: &HoleConfig, axis: Vector2<f64>) -> Self {
        let (rh, ch, d, re) = (hole.radius, hole.chamfer, hole.depth, hole.edge_radius);
        let rt = rh + ch;
        let far = rt + 1.0;
        let mut eroded = [Vector2::zeros(); 5];
        let mut n = 0;
        let mut push = |v: Vector2<f64>| {
            eroded[n] = v;
            n += 1;
        };
        push(Vector2::new(far, -re));
        if ch > 0.0 {
            // Offset of the chamfer line ρ - z = rt by re along its inward normal (1, -1)/√2.
            let c = rt + re * std::f64::consts::SQRT_2;
            push(Vector2::new(c - re, -re));
            push(Vector2::new(rh + re, rh + re - c));
        } else {
            push(Vector2::new(rh + re, -re));
        }
        push(Vector2::new(rh + re, -d - re));
        push(Vector2::new(-(rh + re), -d - re));
        // Walking with the solid on the left, a left turn is a convex corner.
        let mut convex = [false; 5];
        for i in 1..n - 1 {
            let (a, b) = (eroded[i] - eroded[i - 1], eroded[i + 1] - eroded[i]);
            convex[i] = a.x * b.y - a.y * b.x > 0.0;
        }
        let mut segments = [Segment::default(); 4];
        for i in 0..n - 1 {
            let ab = eroded[i + 1] - eroded[i];
            let len = ab.norm();
            let dir = ab / len;
            segments[i] = Segment {
                start: eroded[i],
                dir,
                len,
                normal: Vector2::new(dir.y, -dir.x),
            };
        }
        Self {
            axis,
            radius: rh,
            top_radius: rt,
            bottom: -d,
            edge_radius: re,
            eroded,
            convex,
            segments,
            eroded_len: n,
        }
    }

    /// Signed distance to the eroded profile, the outward unit gradient, in the profile plane, and
    /// whether the closest point is one of the profile's convex corners (a fillet of the plate).
    ///
    /// The sign comes from the closest feature: a segment's outward normal, or for a corner its
    /// convexity (points nearest a convex corner lie outside, nearest a concave one inside).
    fn eroded_distance(&self, q: &Vector2<f64>) -> (f64, Vector2<f64>, bool) {
        let mut best = f64::INFINITY;
        let mut closest = Vector2::zeros();
        let mut normal = Vector2::new(0.0, 1.0);
        let mut corner = None;
        for (i, seg) in self.segments[..self.eroded_len - 1].iter().enumerate() {
            let t = (q - seg.start).dot(&seg.dir);
            let (c, at) = if t <= 0.0 {
                (seg.start, Some(i))
            } else if t >= seg.len {
                (seg.start + seg.dir * seg.len, Some(i + 1))
            } else {
                (seg.start + seg.dir * t, None)
            };
            let d2 = (q - c).norm_squared();
            if d2 < best {
                best = d2;
                closest = c;
                normal = seg.normal;
                corner = at;
            }
        }
        let dist = best.sqrt();
        let (inside, fillet) = match corner {
            Some(v) => (!self.convex[v], self.convex[v]),
            None => ((q - closest).dot(&normal) < 0.0, false),
        };
        let grad = if dist > 1e-15 {
            let g = (q - closest) / dist;
            if inside { -g } else { g }
        } else {
            normal
        };
        (if inside { -dist } else { dist }, grad, fillet)
    }

    fn profile_distance(&self, q: &Vector2<f64>) -> (f64, Vector2<f64>, bool) {
        let (d, g, corner) = self.eroded_distance(q);
        (d - self.edge_radius, g, corner)
    }

    /// [`Self::profile_distance`] of four profile points (ρ, z) at once: every lane walks every
    /// segment and keeps what the scalar search keeps, in the same operations. Returns the
    /// distances, the gradients' (ρ, z) components and whether the closest point is a fillet.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn profile_distance_lanes(&self, qx: F4, qy: F4) -> (F4, F4, F4, B4) {
        let avx2 = qx.avx2();
        let (zero, never) = (avx2.splat(0.0), avx2.truth(false));
        let mut best = avx2.splat(f64::INFINITY);
        let (mut cx, mut cy) = (zero, zero);
        let (mut nx, mut ny) = (zero, avx2.splat(1.0));
        let (mut corner, mut convex) = (never, never);
        for (i, seg) in self.segments[..self.eroded_len - 1].iter().enumerate() {
            let t = (qx - seg.start.x) * seg.dir.x + (qy - seg.start.y) * seg.dir.y;
            let at_start = t.le(zero);
            let at_end = at_start.not().and(t.ge(avx2.splat(seg.len)));
            let end = seg.start + seg.dir * seg.len;
            let px = F4::select(
                at_start,
                avx2.splat(seg.start.x),
                F4::select(at_end, avx2.splat(end.x), seg.start.x + seg.dir.x * t),
            );
            let py = F4::select(
                at_start,
                avx2.splat(seg.start.y),
                F4::select(at_end, avx2.splat(end.y), seg.start.y + seg.dir.y * t),
            );
            let (ex, ey) = (qx - px, qy - py);
            let d2 = ex * ex + ey * ey;
            let nearer = d2.lt(best);
            best = F4::select(nearer, d2, best);
            cx = F4::select(nearer, px, cx);
            cy = F4::select(nearer, py, cy);
            nx = F4::select(nearer, avx2.splat(seg.normal.x), nx);
            ny = F4::select(nearer, avx2.splat(seg.normal.y), ny);
            let flag = |v: usize| avx2.truth(self.convex[v]);
            let here = B4::select(at_start, flag(i), flag(i + 1));
            corner = B4::select(nearer, at_start.or(at_end), corner);
            convex = B4::select(nearer, here, convex);
        }
        let dist = best.sqrt();
        let (ex, ey) = (qx - cx, qy - cy);
        let inside = B4::select(corner, convex.not(), (ex * nx + ey * ny).lt(zero));
        let fillet = corner.and(convex);
        let away = dist.gt(avx2.splat(1e-15));
        let (gx, gy) = (ex / dist, ey / dist);
        let gx = F4::select(away, F4::select(inside, -gx, gx), nx);
        let gy = F4::select(away, F4::select(inside, -gy, gy), ny);
        let d = F4::select(inside, -dist, dist);
        (d - self.edge_radius, gx, gy, fillet)
    }
}

impl Fixture for HolePlate {
    fn top(&self) -> f64 {
        0.0
    }

    fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        let (dx, dy) = (p.x - self.axis.x, p.y - self.axis.y);
        self.profile_distance(&Vector2::new((dx * dx + dy * dy).sqrt(), p.z))
            .0
    }

    fn distance_bound(&self, p: &Point3<f64>) -> f64 {
        // The solid lies below z = 0, and above the hole's bottom only at ρ ≥ R_h: the distance
        // to either superset of it is a lower bound of the distance to it.
        let (dx, dy) = (p.x - self.axis.x, p.y - self.axis.y);
        let rho = (dx * dx + dy * dy).sqrt();
        let hole = if p.z > self.bottom {
            (self.radius - rho).min(p.z - self.bottom)
        } else {
            f64::NEG_INFINITY
        };
        p.z.max(hole)
    }

    fn margin(&self, footprint: f64) -> f64 {
        footprint + self.edge_radius
    }

    // Called for every candidate sample of every step; inlined into the contact integral's loop
    // it costs 2.3 % fewer instructions a control cycle (`pih bench` under callgrind).
    #[inline(always)]
    fn contact(
        &self,
        p: &Point3<f64>,
        sample_normal: &Vector3<f64>,
        footprint: f64,
        reach: f64,
    ) -> Option<Penetration> {
        if p.z >= reach {
            return None;
        }
        let (dx, dy) = (p.x - self.axis.x, p.y - self.axis.y);
        let rho2 = dx * dx + dy * dy;
        // Most samples that reach this far lie over the hole's opening. They are told apart on ρ²
        // with a relative margin (1e-9) far above rounding, so that the square root and the
        // division below run only where they can change the answer: the answer is the same.
        let clearly_within = |r: f64| r > 0.0 && rho2 < r * r * (1.0 - 1e-9);
        // A flat patch of the peg facing down onto the top face: the top carries it along its own
        // normal, over the part of the footprint that lies beyond the hole's opening. The edge then
        // indents the patch instead of pushing it sideways, and the force varies continuously as the
        // patch crosses the edge, whatever the sample spacing.
        if -sample_normal.z > FACE_TO_FACE_COS
            && p.z < reach
            && p.z > -self.edge_radius.max(footprint)
            && !clearly_within(self.top_radius + self.edge_radius - footprint)
        {
            let rho = rho2.sqrt();
            let coverage = (0.5 + (rho - self.top_radius - self.edge_radius) / (2.0 * footprint))
                .clamp(0.0, 1.0);
            if coverage > 0.0 {
                return Some(Penetration {
                    depth: -p.z,
                    normal: Vector3::z(),
                    coverage,
                });
            }
        }
        // Over the hole's opening and above its bottom there is nothing to touch.
        if p.z > self.bottom && clearly_within(self.radius) {
            return None;
        }
        let q = Vector2::new(rho2.sqrt(), p.z);
        if q.x < self.radius && q.y > self.bottom {
            return None;
        }
        let (d, g, corner) = self.profile_distance(&q);
        if d >= reach || corner {
            return None;
        }
        let u = if q.x > 1e-12 {
            Vector2::new(dx / q.x, dy / q.x)
        } else {
            Vector2::new(1.0, 0.0)
        };
        Some(Penetration {
            depth: -d,
            normal: Vector3::new(g.x * u.x, g.x * u.y, g.y),
            coverage: 1.0,
        })
    }

    // The scalar query's paths, every lane taking all of them and keeping the one the scalar
    // query would return: the same operations on the same values, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn contact_lanes(&self, p: &V4, sample_normal: &V4, footprint: F4, reach: f64) -> Penetrations {
        let avx2 = footprint.avx2();
        let (zero, reach4) = (avx2.splat(0.0), avx2.splat(reach));
        let live = p.z.ge(reach4).not();
        let (dx, dy) = (p.x - self.axis.x, p.y - self.axis.y);
        let rho2 = dx * dx + dy * dy;
        let within = |r: F4| r.gt(zero).and(rho2.lt(r * r * (1.0 - 1e-9)));
        let rho = rho2.sqrt();

        let facing = (-sample_normal.z)
            .gt(avx2.splat(FACE_TO_FACE_COS))
            .and(p.z.lt(reach4))
            .and(p.z.gt(-avx2.splat(self.edge_radius).max(footprint)))
            .and(within(self.top_radius + self.edge_radius - footprint).not());
        let coverage =
            (0.5 + (rho - self.top_radius - self.edge_radius) / (2.0 * footprint)).clamp(0.0, 1.0);
        let face = facing.and(coverage.gt(zero));

        let bottom = avx2.splat(self.bottom);
        let opening = p.z.gt(bottom).and(if self.radius > 0.0 {
            rho2.lt(avx2.splat(self.radius * self.radius * (1.0 - 1e-9)))
        } else {
            avx2.truth(false)
        });
        let bore = rho.lt(avx2.splat(self.radius)).and(p.z.gt(bottom));
        // The profile's search is most of the query's work; a group whose lanes all rest on the
        // top face, lie over the opening or are out of reach returns without it.
        let profiled = live.and(face.not()).and(opening.not()).and(bore.not());
        let (d, gx, gy, fillet, ux, uy) = if profiled.any() {
            let (d, gx, gy, fillet) = self.profile_distance_lanes(rho, p.z);
            let off_axis = rho.gt(avx2.splat(1e-12));
            let ux = F4::select(off_axis, dx / rho, avx2.splat(1.0));
            let uy = F4::select(off_axis, dy / rho, zero);
            (d, gx, gy, fillet, ux, uy)
        } else {
            let one = avx2.splat(1.0);
            (reach4, zero, one, avx2.truth(false), one, zero)
        };
        let profile = profiled.and(d.ge(reach4).or(fillet).not());
        Penetrations {
            hit: live.and(face.or(profile)),
            depth: F4::select(face, -p.z, -d),
            normal: V4 {
                x: F4::select(face, zero, gx * ux),
                y: F4::select(face, zero, gx * uy),
                z: F4::select(face, avx2.splat(1.0), gy),
            },
            coverage: F4::select(face, coverage, avx2.splat(1.0)),
        }
    }

    fn edges(&self, spacing: f64) -> Vec<EdgeSample> {
        let pts = &self.eroded[..self.eroded_len];
        let mut out = Vec::new();
        for i in 1..self.eroded_len - 1 {
            if !self.convex[i] || pts[i].x <= 0.0 {
                continue;
            }
            let normal = |a: Vector2<f64>, b: Vector2<f64>| {
                let ab = b - a;
                Vector2::new(ab.y, -ab.x).normalize()
            };
            let (na, nb) = (normal(pts[i - 1], pts[i]), normal(pts[i], pts[i + 1]));
            let rho = pts[i].x;
            let n = ((2.0 * std::f64::consts::PI * rho / spacing).ceil() as usize).max(8);
            for k in 0..n {
                let a = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / n as f64;
                let (c, s) = (a.cos(), a.sin());
                let lift = |v: Vector2<f64>| Vector3::new(v.x * c, v.x * s, v.y);
                out.push(EdgeSample {
                    position: Point3::new(self.axis.x + rho * c, self.axis.y + rho * s, pts[i].y),
                    length: 2.0 * std::f64::consts::PI * rho / n as f64,
                    radius: self.edge_radius,
                    normals: [lift(na), lift(nb)],
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate(chamfer: f64, edge: f64) -> HolePlate {
        HolePlate::new(
            &HoleConfig {
                radius: 0.0105,
                depth: 0.02,
                chamfer,
                edge_radius: edge,
            },
            Vector2::new(0.001, -0.002),
        )
    }

    fn at(p: &HolePlate, rho: f64, z: f64) -> Point3<f64> {
        Point3::new(p.axis.x + rho, p.axis.y, z)
    }

    /// A fixture that answers only the scalar query: the trait's default answers for four.
    #[cfg(target_arch = "x86_64")]
    struct OneByOne<'a>(&'a HolePlate);

    #[cfg(target_arch = "x86_64")]
    impl Fixture for OneByOne<'_> {
        fn top(&self) -> f64 {
            self.0.top()
        }
        fn signed_distance(&self, p: &Point3<f64>) -> f64 {
            self.0.signed_distance(p)
        }
        fn margin(&self, footprint: f64) -> f64 {
            self.0.margin(footprint)
        }
        fn contact(
            &self,
            p: &Point3<f64>,
            sample_normal: &Vector3<f64>,
            footprint: f64,
            reach: f64,
        ) -> Option<Penetration> {
            self.0.contact(p, sample_normal, footprint, reach)
        }
        fn edges(&self, spacing: f64) -> Vec<EdgeSample> {
            self.0.edges(spacing)
        }
    }

    /// The lanes' query is the scalar one bit for bit, for points over the top face, the
    /// opening, the fillets, the chamfer, the wall and the bottom, with sample normals facing
    /// down, sideways and tilted, and every mix of paths within one set of lanes.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_lanes_query_is_the_scalar_query_bit_for_bit() {
        use rand::{RngExt, SeedableRng};
        let Some(avx2) = crate::lanes::Avx2::detect() else {
            eprintln!("no AVX2 here: the wide build is not used, nothing to test");
            return;
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut hits, mut partly) = (0, 0);
        for (chamfer, edge) in [(0.0, 0.0001), (0.0004, 0.0001), (0.0005, 0.0), (0.0, 0.0)] {
            let plate = plate(chamfer, edge);
            for _ in 0..20_000 {
                let mut points = [Vector3::zeros(); LANES];
                let mut normals = [Vector3::zeros(); LANES];
                let mut footprint = [0.0; LANES];
                for l in 0..LANES {
                    let rho = plate.radius + rng.random_range(-0.002..0.003);
                    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                    let z = match rng.random_range(0..3) {
                        0 => rng.random_range(-0.0006..0.0003),
                        1 => rng.random_range(-0.021..0.0003),
                        _ => plate.bottom + rng.random_range(-0.0003..0.0003),
                    };
                    points[l] = Vector3::new(
                        plate.axis.x + rho * phi.cos(),
                        plate.axis.y + rho * phi.sin(),
                        z,
                    );
                    normals[l] = match rng.random_range(0..3) {
                        0 => Vector3::new(0.0, 0.0, -1.0),
                        1 => Vector3::new(phi.cos(), phi.sin(), 0.0),
                        _ => Vector3::new(
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.3..0.3),
                            -1.0,
                        )
                        .normalize(),
                    };
                    footprint[l] = rng.random_range(0.0002..0.0008);
                }
                let reach = rng.random_range(0.0..0.0002);
                let (p4, n4) = (
                    V4::from_lanes(avx2, &points),
                    V4::from_lanes(avx2, &normals),
                );
                let lanes = plate.contact_lanes(&p4, &n4, avx2.lanes(footprint), reach);
                // The trait's default, which asks the scalar query lane by lane, answers alike.
                let default =
                    OneByOne(&plate).contact_lanes(&p4, &n4, avx2.lanes(footprint), reach);
                assert_eq!(default.hit.bits(), lanes.hit.bits());
                let (depth, coverage) = (lanes.depth.to_array(), lanes.coverage.to_array());
                let normal = lanes.normal.to_lanes();
                let by_default = (default.depth.to_array(), default.normal.to_lanes());
                for l in 0..LANES {
                    let at = Point3::from(points[l]);
                    let scalar = plate.contact(&at, &normals[l], footprint[l], reach);
                    let hit = lanes.hit.bits() & (1 << l) != 0;
                    assert_eq!(hit, scalar.is_some(), "lane {l} at {at:?}");
                    let Some(pen) = scalar else { continue };
                    hits += 1;
                    partly += usize::from(pen.coverage < 1.0);
                    let bits = |x: f64| x.to_bits();
                    assert_eq!(bits(depth[l]), bits(pen.depth), "{at:?}");
                    assert_eq!(bits(coverage[l]), bits(pen.coverage), "{at:?}");
                    assert_eq!(normal[l].map(bits), pen.normal.map(bits), "{at:?}");
                    assert_eq!(bits(by_default.0[l]), bits(pen.depth), "{at:?}");
                    assert_eq!(by_default.1[l].map(bits), pen.normal.map(bits), "{at:?}");
                }
            }
        }
        // Both kinds of contact came up, many times.
        assert!(
            hits > 20_000 && partly > 1_000,
            "{hits} hits, {partly} partly covered"
        );
    }

    #[test]
    fn distances_on_the_faces() {
        let p = plate(0.0, 0.0001);
        // Above the top face, far from the hole.
        assert!((p.signed_distance(&at(&p, 0.05, 0.003)) - 0.003).abs() < 1e-12);
        // Inside the solid under the top face.
        assert!((p.signed_distance(&at(&p, 0.05, -0.001)) + 0.001).abs() < 1e-12);
        // In the hole, 1 mm from the wall, halfway down.
        assert!((p.signed_distance(&at(&p, 0.0095, -0.01)) - 0.001).abs() < 1e-12);
        // Above the bottom on the axis.
        assert!((p.signed_distance(&at(&p, 0.0, -0.019)) - 0.001).abs() < 1e-12);
    }

    #[test]
    fn rounded_edge_is_a_quarter_circle() {
        let re = 0.0002;
        let p = plate(0.0, re);
        let centre = (0.0105 + re, -re);
        for k in 0..=8 {
            let a = std::f64::consts::FRAC_PI_2 * (1.0 + k as f64 / 8.0);
            // Points 50 µm outside the rounded edge, around its arc.
            let r = re + 5e-5;
            let q = at(&p, centre.0 + r * a.cos(), centre.1 + r * a.sin());
            assert!((p.signed_distance(&q) - 5e-5).abs() < 1e-12, "angle {a}");
        }
    }

    #[test]
    fn chamfer_normal_is_at_45_degrees() {
        let p = plate(0.001, 0.0001);
        // Midpoint of the chamfer, pressed 10 µm in.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let mid = (0.0105 + 0.0005, -0.0005);
        let q = at(&p, mid.0 + 1e-5 * s, mid.1 - 1e-5 * s);
        let c = p.contact(&q, &Vector3::new(s, 0.0, -s), 1e-4, 0.0).unwrap();
        assert!((c.depth - 1e-5).abs() < 1e-12);
        assert!((c.normal - Vector3::new(-s, 0.0, s)).norm() < 1e-9);
        assert_eq!(c.coverage, 1.0);
    }

    #[test]
    fn face_on_top_coverage_ramps_across_the_edge() {
        let p = plate(0.0, 0.0001);
        let down = -Vector3::z();
        let f = 0.0005;
        let edge = 0.0105 + 0.0001;
        let cov = |rho: f64| {
            p.contact(&at(&p, rho, -2e-6), &down, f, 0.0)
                .map_or(0.0, |c| c.coverage)
        };
        assert_eq!(cov(edge - f - 1e-6), 0.0);
        assert!((cov(edge) - 0.5).abs() < 1e-12);
        assert!((cov(edge + 0.5 * f) - 0.75).abs() < 1e-9);
        assert_eq!(cov(edge + f + 1e-6), 1.0);
        let c = p.contact(&at(&p, 0.02, -2e-6), &down, f, 0.0).unwrap();
        assert!((c.depth - 2e-6).abs() < 1e-15);
        assert_eq!(c.normal, Vector3::z());
    }

    #[test]
    fn gaps_within_reach_are_reported_with_negative_depth() {
        let p = plate(0.0, 0.0001);
        let above = at(&p, 0.02, 3e-6);
        assert!(p.contact(&above, &-Vector3::z(), 1e-4, 0.0).is_none());
        let c = p.contact(&above, &-Vector3::z(), 1e-4, 5e-6).unwrap();
        assert!((c.depth + 3e-6).abs() < 1e-15);
        assert!(p.contact(&above, &-Vector3::z(), 1e-4, 2e-6).is_none());
    }

    #[test]
    fn free_space_in_the_hole_has_no_contact() {
        let p = plate(0.0005, 0.0001);
        let side = Vector3::x();
        assert!(
            p.contact(&at(&p, 0.010, -0.005), &side, 1e-4, 0.0)
                .is_none()
        );
        assert!(
            p.contact(&at(&p, 0.0, 0.001), &-Vector3::z(), 1e-4, 0.0)
                .is_none()
        );
        // Pressing 20 µm into the wall.
        let c = p
            .contact(&at(&p, 0.01052, -0.005), &side, 1e-4, 0.0)
            .unwrap();
        assert!((c.depth - 2e-5).abs() < 1e-12);
        assert!((c.normal + Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn the_culling_bound_never_exceeds_the_distance() {
        let p = plate(0.0008, 0.0002);
        for i in 0..200 {
            for j in 0..200 {
                let q = at(&p, i as f64 * 1e-4, 0.003 - j as f64 * 2e-4);
                assert!(p.distance_bound(&q) <= p.signed_distance(&q) + 1e-15, "{q}");
            }
        }
    }

    #[test]
    fn signed_distance_is_a_lower_bound_on_a_grid() {
        // A 1-Lipschitz function: neighbouring grid values differ by at most their spacing.
        let p = plate(0.0008, 0.0002);
        let h = 1e-4;
        for i in 0..150 {
            for j in 0..150 {
                let (rho, z) = (i as f64 * h, 0.002 - j as f64 * h);
                let a = p.signed_distance(&at(&p, rho, z));
                let b = p.signed_distance(&at(&p, rho + h, z));
                let c = p.signed_distance(&at(&p, rho, z - h));
                assert!((a - b).abs() <= h * (1.0 + 1e-9) && (a - c).abs() <= h * (1.0 + 1e-9));
            }
        }
    }
}
