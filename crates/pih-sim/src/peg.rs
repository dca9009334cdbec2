//! The peg's surface as a set of area-weighted samples, in the peg frame P (origin at the centre of
//! the tip face, z along the axis away from the tip).
//!
//! Samples sit on nodes of a grid laid on each surface (tip face, tip chamfer, side), boundary
//! nodes included with half weight (trapezoidal rule), so that the peg's edges are sampled where
//! they are. Each sample knows the area it stands for and its outward normal. Samples are grouped
//! in rings (one height, one radius) and each ring in short arcs with a bounding sphere, so that the
//! contact model can skip what cannot touch.

use nalgebra::{Point3, Vector3};

use crate::config::PegConfig;
#[cfg(target_arch = "x86_64")]
use crate::lanes::{F4, V4};

/// One area-weighted point of the peg's surface, frame P.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// Position, P, m.
    pub position: Point3<f64>,
    /// Outward unit normal of the peg's surface, P.
    pub normal: Vector3<f64>,
    /// Area the sample stands for, m².
    pub area: f64,
    /// Radius of the patch it stands for (half the square root of `area`), m.
    pub footprint: f64,
}

/// A run of consecutive samples of one ring with a sphere (P) that contains them.
#[derive(Debug, Clone, PartialEq)]
pub struct Arc {
    /// Centre of the bounding sphere, P, m.
    pub centre: Point3<f64>,
    /// Radius of the bounding sphere, m.
    pub radius: f64,
    /// Largest footprint of its samples, m.
    pub footprint: f64,
    /// Index range of its samples.
    pub samples: std::ops::Range<usize>,
}

/// A horizontal ring of samples (a circle around the peg's axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Ring {
    /// Height above the tip along the axis, m.
    pub height: f64,
    /// Distance of its samples from the axis, m.
    pub radius: f64,
    /// Index range of its arcs.
    pub arcs: std::ops::Range<usize>,
}

/// The peg's solid as a signed distance field, frame P: a cylinder of radius R from the tip (z = 0)
/// to its length, with a 45° chamfer of width c on the tip's edge. Its profile in the (ρ, z)
/// plane is convex, so the distance to its boundary is exact inside and out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PegShape {
    /// Profile polyline (ρ, z), from the tip's centre around to the top's centre.
    profile: [(f64, f64); 5],
    radius: f64,
    face_radius: f64,
    length: f64,
}

impl PegShape {
    /// The shape of a configured peg.
    pub fn new(peg: &PegConfig) -> Self {
        let (r, c, l) = (peg.radius, peg.chamfer, peg.length);
        Self {
            profile: [(0.0, 0.0), (r - c, 0.0), (r, c), (r, l), (0.0, l)],
            radius: r,
            face_radius: r - c,
            length: l,
        }
    }

    /// A lower bound of the signed distance from `p` (P), m: the largest signed distance to the
    /// half-spaces whose intersection is the peg (exact inside, never more than the truth outside).
    pub fn distance_bound(&self, p: &Point3<f64>) -> f64 {
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let chamfer = (rho - p.z - self.face_radius) * std::f64::consts::FRAC_1_SQRT_2;
        (-p.z)
            .max(p.z - self.length)
            .max(rho - self.radius)
            .max(chamfer)
    }

    /// Signed distance from `p` (P) to the peg's surface, m (negative inside), and its outward
    /// unit gradient (P).
    pub fn signed_distance(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let rho = p.coords.xy().norm();
        let u = if rho > 1e-12 {
            Vector3::new(p.x / rho, p.y / rho, 0.0)
        } else {
            Vector3::x()
        };
        let (mut best, mut grad) = (f64::INFINITY, (0.0, -1.0));
        for w in self.profile.windows(2) {
            let ((ax, az), (bx, bz)) = (w[0], w[1]);
            let (abx, abz) = (bx - ax, bz - az);
            let t =
                (((rho - ax) * abx + (p.z - az) * abz) / (abx * abx + abz * abz)).clamp(0.0, 1.0);
            let (dx, dz) = (rho - ax - t * abx, p.z - az - t * abz);
            let d2 = dx * dx + dz * dz;
            if d2 < best {
                best = d2;
                // Walking the profile, the solid is on the left: outward is the right normal.
                grad = if d2 > 1e-30 { (dx, dz) } else { (abz, -abx) };
            }
        }
        let len = (grad.0 * grad.0 + grad.1 * grad.1).sqrt();
        grad = (grad.0 / len, grad.1 / len);
        let mut best = best.sqrt();
        let inside =
            p.z > 0.0 && p.z < self.length && rho < self.radius && rho - p.z < self.face_radius;
        if inside {
            best = -best;
            grad = (-grad.0, -grad.1);
        }
        (best, u * grad.0 + Vector3::z() * grad.1)
    }

    /// [`Self::distance_bound`] of four points (P) at once, lane by lane the same bits (for
    /// points that are not NaN).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub fn distance_bound_lanes(&self, p: &V4) -> F4 {
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let chamfer = (rho - p.z - self.face_radius) * std::f64::consts::FRAC_1_SQRT_2;
        (-p.z)
            .max(p.z - self.length)
            .max(rho - self.radius)
            .max(chamfer)
    }

    /// [`Self::signed_distance`] of four points (P) at once, lane by lane the same bits: every
    /// lane walks every segment of the profile, as the scalar loop does.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub fn signed_distance_lanes(&self, p: &V4) -> (F4, V4) {
        let avx2 = p.x.avx2();
        let (zero, one) = (avx2.splat(0.0), avx2.splat(1.0));
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let off_axis = rho.gt(avx2.splat(1e-12));
        let (ux, uy) = (
            F4::select(off_axis, p.x / rho, one),
            F4::select(off_axis, p.y / rho, zero),
        );
        let mut best = avx2.splat(f64::INFINITY);
        let (mut gx, mut gz) = (zero, -one);
        for w in self.profile.windows(2) {
            let ((ax, az), (bx, bz)) = (w[0], w[1]);
            let (abx, abz) = (bx - ax, bz - az);
            let t =
                (((rho - ax) * abx + (p.z - az) * abz) / (abx * abx + abz * abz)).clamp(0.0, 1.0);
            let (dx, dz) = (rho - ax - t * abx, p.z - az - t * abz);
            let d2 = dx * dx + dz * dz;
            let nearer = d2.lt(best);
            best = F4::select(nearer, d2, best);
            let apart = d2.gt(avx2.splat(1e-30));
            gx = F4::select(nearer, F4::select(apart, dx, avx2.splat(abz)), gx);
            gz = F4::select(nearer, F4::select(apart, dz, avx2.splat(-abx)), gz);
        }
        let len = (gx * gx + gz * gz).sqrt();
        let (gx, gz) = (gx / len, gz / len);
        let best = best.sqrt();
        let inside =
            p.z.gt(zero)
                .and(p.z.lt(avx2.splat(self.length)))
                .and(rho.lt(avx2.splat(self.radius)))
                .and((rho - p.z).lt(avx2.splat(self.face_radius)));
        let (best, gx, gz) = (
            F4::select(inside, -best, best),
            F4::select(inside, -gx, gx),
            F4::select(inside, -gz, gz),
        );
        // u g_ρ + z g_z with u = (ux, uy, 0), component by component as nalgebra sums it.
        let gradient = V4 {
            x: ux * gx + zero * gz,
            y: uy * gx + zero * gz,
            z: zero * gx + one * gz,
        };
        (best, gradient)
    }
}

/// The sampled surface of a cylindrical peg with a 45° chamfer on its tip.
#[derive(Debug, Clone, PartialEq)]
pub struct PegSurface {
    /// All samples, ring after ring.
    pub samples: Vec<SurfaceSample>,
    /// Arcs of consecutive samples.
    pub arcs: Vec<Arc>,
    /// Rings, from the tip upward.
    pub rings: Vec<Ring>,
}

/// Most samples in one arc: small enough for the bounding sphere to cull, large enough to keep
/// the number of culling tests low.
const ARC_SAMPLES: usize = 3;

impl PegSurface {
    /// Samples the peg's tip face, chamfer and side at the given spacing (m).
    pub fn new(peg: &PegConfig, spacing: f64) -> Self {
        let mut s = Self {
            samples: Vec::new(),
            arcs: Vec::new(),
            rings: Vec::new(),
        };
        let r = peg.radius;
        let c = peg.chamfer;
        let rf = r - c;
        let down = Vector3::new(0.0, 0.0, -1.0);
        // Tip face: cells of a polar grid, each sample at its cell's centre so that its footprint
        // lies on the face; the face's edge itself is sampled by the chamfer's or the side's first ring.
        let nr = (rf / spacing).ceil().max(1.0) as usize;
        let dr = rf / nr as f64;
        for j in 0..nr {
            let rho = (j as f64 + 0.5) * dr;
            s.push_ring(
                0.0,
                rho,
                2.0 * std::f64::consts::PI * rho * dr,
                spacing,
                |_| down,
            );
        }
        // Chamfer: a cone from (rf, 0) to (r, c); nodes at both ends with half width.
        if c > 0.0 {
            let slant = c * std::f64::consts::SQRT_2;
            let nc = (slant / spacing).ceil().max(1.0) as usize;
            let ds = slant / nc as f64;
            let k = std::f64::consts::FRAC_1_SQRT_2;
            for i in 0..=nc {
                let t = i as f64 / nc as f64;
                let width = if i == 0 || i == nc { 0.5 * ds } else { ds };
                let rho = rf + t * c;
                s.push_ring(
                    t * c,
                    rho,
                    2.0 * std::f64::consts::PI * rho * width,
                    spacing,
                    |u| Vector3::new(k * u.x, k * u.y, -k),
                );
            }
        }
        // Side: from the chamfer's top edge to the peg's length.
        let side = peg.length - c;
        let ns = (side / spacing).ceil().max(1.0) as usize;
        let dz = side / ns as f64;
        for i in 0..=ns {
            let width = if i == 0 || i == ns { 0.5 * dz } else { dz };
            s.push_ring(
                c + i as f64 * dz,
                r,
                2.0 * std::f64::consts::PI * r * width,
                spacing,
                |u| u,
            );
        }
        s
    }

    /// Appends a ring of nodes at `height` and `radius` sharing `ring_area`, with normals from the
    /// horizontal unit direction of each node.
    fn push_ring(
        &mut self,
        height: f64,
        radius: f64,
        ring_area: f64,
        spacing: f64,
        normal: impl Fn(Vector3<f64>) -> Vector3<f64>,
    ) {
        let n = ((2.0 * std::f64::consts::PI * radius / spacing).ceil() as usize).max(4);
        let area = ring_area / n as f64;
        let first_arc = self.arcs.len();
        let mut start = self.samples.len();
        for i in 0..n {
            let a = 2.0 * std::f64::consts::PI * (i as f64 + 0.5) / n as f64;
            let u = Vector3::new(a.cos(), a.sin(), 0.0);
            self.samples.push(SurfaceSample {
                position: Point3::new(radius * u.x, radius * u.y, height),
                normal: normal(u),
                area,
                footprint: 0.5 * area.sqrt(),
            });
            if self.samples.len() - start == ARC_SAMPLES || i + 1 == n {
                self.push_arc(start..self.samples.len());
                start = self.samples.len();
            }
        }
        self.rings.push(Ring {
            height,
            radius,
            arcs: first_arc..self.arcs.len(),
        });
    }

    fn push_arc(&mut self, range: std::ops::Range<usize>) {
        let pts = &self.samples[range.clone()];
        let centre = Point3::from(
            pts.iter().map(|s| s.position.coords).sum::<Vector3<f64>>() / pts.len() as f64,
        );
        let radius = pts
            .iter()
            .map(|s| (s.position - centre).norm())
            .fold(0.0, f64::max);
        let footprint = pts.iter().map(|s| s.footprint).fold(0.0, f64::max);
        self.arcs.push(Arc {
            centre,
            radius,
            footprint,
            samples: range,
        });
    }

    /// Total area of the samples whose normal points down (the tip face), m².
    pub fn face_area(&self) -> f64 {
        self.samples
            .iter()
            .filter(|s| s.normal.z < -0.99)
            .map(|s| s.area)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn areas_add_up_to_the_surfaces() {
        let peg = PegConfig {
            radius: 0.01,
            length: 0.03,
            chamfer: 0.001,
        };
        let s = PegSurface::new(&peg, 0.0005);
        let pi = std::f64::consts::PI;
        let face = pi * 0.009f64.powi(2);
        let chamfer = pi * (0.009 + 0.01) * 0.001 * std::f64::consts::SQRT_2;
        let side = 2.0 * pi * 0.01 * 0.029;
        let total: f64 = s.samples.iter().map(|x| x.area).sum();
        assert!(
            (s.face_area() - face).abs() / face < 1e-9,
            "{} vs {face}",
            s.face_area()
        );
        assert!((total - face - chamfer - side).abs() / total < 1e-9);
    }

    #[test]
    fn shape_distances() {
        let shape = PegShape::new(&PegConfig {
            radius: 0.01,
            length: 0.03,
            chamfer: 0.001,
        });
        let check = |p: Point3<f64>, d: f64, g: Vector3<f64>| {
            let (gd, gg) = shape.signed_distance(&p);
            assert!(
                (gd - d).abs() < 1e-12 && (gg - g).norm() < 1e-9,
                "{p}: {gd} {gg}"
            );
        };
        check(Point3::new(0.002, 0.0, -0.001), 0.001, -Vector3::z());
        check(Point3::new(0.0, 0.012, 0.01), 0.002, Vector3::y());
        check(Point3::new(0.0, 0.0, 0.012), -0.01, Vector3::x());
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // Off the middle of the chamfer, 0.1 mm out along its normal.
        check(
            Point3::new(0.0095 + 1e-4 * s, 0.0, 0.0005 - 1e-4 * s),
            1e-4,
            Vector3::new(s, 0.0, -s),
        );
    }

    /// The four-at-a-time distances are the scalar ones bit for bit, at points all around the
    /// profile: on the axis, inside, at the chamfer, beyond the top, and on the profile's
    /// segments and corners themselves.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn lanes_distances_are_the_scalar_ones() {
        use rand::{RngExt, SeedableRng};
        let Some(avx2) = crate::lanes::Avx2::detect() else {
            return;
        };
        let shape = PegShape::new(&PegConfig {
            radius: 0.005,
            length: 0.03,
            chamfer: 0.0008,
        });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let corners = [0.0, 0.0042, 0.005, 0.0008, 0.03, -0.0, 1e-13];
        let coordinate = |rng: &mut rand_chacha::ChaCha8Rng, span: f64| match rng.random_range(0..4)
        {
            0 => corners[rng.random_range(0..corners.len())],
            1 => rng.random_range(-1e-12..1e-12),
            _ => rng.random_range(-span..span),
        };
        for _ in 0..50_000 {
            let points: [Point3<f64>; 4] = std::array::from_fn(|_| {
                let x = coordinate(&mut rng, 0.008);
                let y = coordinate(&mut rng, 0.008);
                let z = coordinate(&mut rng, 0.035);
                Point3::new(x, y, z)
            });
            let lanes = V4::from_lanes(avx2, &points.map(|p| p.coords));
            let bound = shape.distance_bound_lanes(&lanes).to_array();
            let (d, g) = shape.signed_distance_lanes(&lanes);
            let (d, g) = (d.to_array(), g.to_lanes());
            for (l, p) in points.iter().enumerate() {
                let (sd, sg) = shape.signed_distance(p);
                assert_eq!(bound[l].to_bits(), shape.distance_bound(p).to_bits(), "{p}");
                assert_eq!(d[l].to_bits(), sd.to_bits(), "{p}");
                assert_eq!(g[l].map(f64::to_bits), sg.map(f64::to_bits), "{p}");
            }
        }
    }

    #[test]
    fn face_centroid_is_on_the_axis_and_edges_are_sampled() {
        let peg = PegConfig {
            radius: 0.01,
            length: 0.02,
            chamfer: 0.0,
        };
        let s = PegSurface::new(&peg, 0.001);
        let m: Vector3<f64> = s.samples.iter().map(|x| x.position.coords * x.area).sum();
        assert!(m.x.abs() < 1e-15 && m.y.abs() < 1e-15);
        // The edge between face and side is sampled (by the side's first ring).
        let edge = s
            .samples
            .iter()
            .filter(|x| x.position.z == 0.0 && (x.position.coords.xy().norm() - 0.01).abs() < 1e-15)
            .count();
        assert!(edge >= 60, "{edge}");
        for a in &s.arcs {
            for x in &s.samples[a.samples.clone()] {
                assert!((x.position - a.centre).norm() <= a.radius + 1e-15);
            }
        }
    }
}
