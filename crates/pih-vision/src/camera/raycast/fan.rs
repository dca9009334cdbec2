//! Which primitives the rays through one point can meet, by direction: a grid over the central
//! projection of the primitives' bounding boxes from that point (the camera's eye for primary
//! rays, the light or the stereo partner for shadow rays, which all end there).
//!
//! A ray from the point, or a segment ending at it, is a single point of that projection; a
//! primitive it meets has a point on it, whose projection is the same and lies in the projection
//! of the primitive's bounding box. So the primitives of the ray's grid cell are all it can
//! meet, and the scene's order (which breaks ties between primitives) is kept in every cell.

use nalgebra::{Matrix3, Vector3};

use super::bounds::Aabb;
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{F4, V4};

/// Cells along each side of the grid.
const CELLS: usize = 48;

/// A primitive whose bounding box comes nearer than this to the fan's plane through the point
/// (m, along the fan's axis) is not placed: it is tried for every ray.
const NEAREST_M: f64 = 1e-3;

/// Growth of a projected rectangle on each side (in the projection's units, tangents of the
/// angle off the axis): far more than the rounding of a projection.
const SLACK: f64 = 1e-9;

/// Rays and segments through one point of W, sorted by direction into lists of primitives.
#[derive(Debug, Clone)]
pub(super) struct Fan {
    /// The point, W, m.
    pub centre: Vector3<f64>,
    /// W → the fan's frame, whose z is the axis the directions are projected along.
    to_fan: Matrix3<f64>,
    /// The grid's lowest corner, and cells per unit of the projection, along x and y.
    lo: [f64; 2],
    per_unit: [f64; 2],
    /// Where each cell's list starts in `items` (one more entry than cells).
    start: Vec<u32>,
    items: Vec<u32>,
    /// The primitives that may be met outside the grid (the ones not placed).
    outside: Vec<u32>,
    /// Every primitive: for a direction the grid cannot place.
    all: Vec<u32>,
    /// Each cell's list as a set (bit i: primitive i), then the set of `outside` and of `all`;
    /// empty where a primitive is numbered past 63. Only the lanes use them.
    #[cfg(target_arch = "x86_64")]
    sets: Vec<u64>,
}

impl Fan {
    /// The fan through `centre` (W, m) with the frame `to_fan` (W → fan; its z should point at
    /// the primitives) of the primitives bounded by `bounds` (numbered by their index).
    pub(super) fn new(centre: Vector3<f64>, to_fan: Matrix3<f64>, bounds: &[Aabb]) -> Self {
        let rects: Vec<Option<[f64; 4]>> = bounds
            .iter()
            .map(|b| project(&centre, &to_fan, b))
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for r in rects.iter().flatten() {
            lo = [lo[0].min(r[0]), lo[1].min(r[1])];
            hi = [hi[0].max(r[2]), hi[1].max(r[3])];
        }
        // With nothing placed, every direction falls in the first cell, which holds everything.
        let (lo, per_unit) = if lo[0] <= hi[0] {
            (
                lo,
                [0, 1].map(|k| CELLS as f64 / (hi[k] - lo[k]).max(1e-12)),
            )
        } else {
            ([0.0; 2], [0.0; 2])
        };
        let cell = |q: f64, k: usize| {
            (((q - lo[k]) * per_unit[k]).floor().max(0.0) as usize).min(CELLS - 1)
        };
        let mut lists = vec![Vec::new(); CELLS * CELLS];
        let mut outside = Vec::new();
        for (i, r) in rects.iter().enumerate() {
            let i = i as u32;
            match r {
                Some(r) => {
                    for y in cell(r[1], 1)..=cell(r[3], 1) {
                        for x in cell(r[0], 0)..=cell(r[2], 0) {
                            lists[y * CELLS + x].push(i);
                        }
                    }
                }
                None => {
                    outside.push(i);
                    lists.iter_mut().for_each(|l| l.push(i));
                }
            }
        }
        let mut start = Vec::with_capacity(lists.len() + 1);
        let mut items = Vec::new();
        start.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            start.push(items.len() as u32);
        }
        let all: Vec<u32> = (0..bounds.len() as u32).collect();
        #[cfg(target_arch = "x86_64")]
        let set = |list: &[u32]| list.iter().fold(0u64, |s, &i| s | 1 << i);
        #[cfg(target_arch = "x86_64")]
        let sets = if bounds.len() <= 64 {
            let cells = start
                .windows(2)
                .map(|w| &items[w[0] as usize..w[1] as usize]);
            cells.chain([&outside[..], &all[..]]).map(set).collect()
        } else {
            Vec::new()
        };
        Self {
            centre,
            to_fan,
            lo,
            per_unit,
            start,
            items,
            outside,
            all,
            #[cfg(target_arch = "x86_64")]
            sets,
        }
    }

    /// The primitives (in the scene's order) that a ray from the centre along `w`, or a segment
    /// from the centre + `w` to the centre, can meet (W; any length).
    #[inline]
    pub(super) fn along(&self, w: &Vector3<f64>) -> &[u32] {
        let c = self.to_fan * w;
        if c.z > 0.0 {
            // A reciprocal instead of two divisions: its rounding is far inside the slack.
            let inv = 1.0 / c.z;
            self.at(c.x * inv, c.y * inv)
        } else {
            &self.all
        }
    }

    /// The primitives that a ray from the centre along (qx, qy, 1) of the fan's frame can meet
    /// (to within a relative 1e-12 of that direction).
    #[inline]
    pub(super) fn at(&self, qx: f64, qy: f64) -> &[u32] {
        let fx = (qx - self.lo[0]) * self.per_unit[0];
        let fy = (qy - self.lo[1]) * self.per_unit[1];
        self.cell(fx, fy)
    }

    /// The list of the grid's point (fx, fy) (in cells from its lowest corner).
    #[inline(always)]
    fn cell(&self, fx: f64, fy: f64) -> &[u32] {
        let n = CELLS as f64;
        if fx >= 0.0 && fx < n && fy >= 0.0 && fy < n {
            let i = fy as u32 as usize * CELLS + fx as u32 as usize;
            &self.items[self.start[i] as usize..self.start[i + 1] as usize]
        } else if fx.is_nan() || fy.is_nan() {
            &self.all
        } else {
            &self.outside
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl Fan {
    /// The lists of [`Self::at`] for four directions (qx[l], qy[l], 1), as sets (bit i:
    /// primitive i): the same cells, from the same arithmetic lane by lane. `None` where a
    /// primitive is numbered past 63.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn sets_at_lanes(&self, qx: F4, qy: F4) -> Option<[u64; 4]> {
        if self.sets.is_empty() {
            return None;
        }
        let fx = ((qx - self.lo[0]) * self.per_unit[0]).to_array();
        let fy = ((qy - self.lo[1]) * self.per_unit[1]).to_array();
        let mut out = [0; 4];
        for l in 0..4 {
            out[l] = self.sets[self.cell_index(fx[l], fy[l])];
        }
        Some(out)
    }

    /// The lists of [`Self::along`] for four directions `w` (W), as sets, lane by lane the same.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn sets_along_lanes(&self, w: &V4) -> Option<[u64; 4]> {
        let c = V4::transformed(&self.to_fan, w);
        let ahead = c.z.gt(c.z.splat(0.0)).bits();
        // A lane behind the fan's plane takes every primitive; its quotient is not used.
        let inv = 1.0 / c.z;
        let mut out = self.sets_at_lanes(c.x * inv, c.y * inv)?;
        let all = self.sets[self.sets.len() - 1];
        for (l, set) in out.iter_mut().enumerate() {
            if ahead & (1 << l) == 0 {
                *set = all;
            }
        }
        Some(out)
    }

    /// Where [`Self::cell`]'s list of the grid's point (fx, fy) is in `sets`.
    #[inline(always)]
    fn cell_index(&self, fx: f64, fy: f64) -> usize {
        let n = CELLS as f64;
        if fx >= 0.0 && fx < n && fy >= 0.0 && fy < n {
            fy as u32 as usize * CELLS + fx as u32 as usize
        } else if fx.is_nan() || fy.is_nan() {
            CELLS * CELLS + 1
        } else {
            CELLS * CELLS
        }
    }
}

/// The rectangle [x0, y0, x1, y1] (grown by the slack) that holds the central projection of box
/// `b` from `centre` along the fan's z, or `None` where the box is not wholly in front.
fn project(centre: &Vector3<f64>, to_fan: &Matrix3<f64>, b: &Aabb) -> Option<[f64; 4]> {
    let mut r = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in b.corners() {
        let c = to_fan * (p - centre);
        if c.z <= NEAREST_M || c.z.is_nan() {
            return None;
        }
        let (x, y) = (c.x / c.z, c.y / c.z);
        r = [r[0].min(x), r[1].min(y), r[2].max(x), r[3].max(y)];
    }
    // The projection of a box wholly in front is the convex hull of its corners' projections.
    let s = |v: f64| SLACK * (1.0 + v.abs());
    r.iter().all(|v| v.is_finite()).then(|| {
        [
            r[0] - s(r[0]),
            r[1] - s(r[1]),
            r[2] + s(r[2]),
            r[3] + s(r[3]),
        ]
    })
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use pih_sim::lanes::Avx2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The lanes' sets are the scalar lists, for directions all around (behind the fan's plane
    /// and outside the grid included).
    #[test]
    fn sets_along_lanes_are_the_lists_along() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let bounds: Vec<Aabb> = (0..9)
            .map(|_| {
                let lo = Vector3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.1..0.0),
                );
                Aabb {
                    lo,
                    hi: lo + Vector3::from_fn(|_, _| rng.random_range(0.05..0.2)),
                }
            })
            .collect();
        let down = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        let fan = Fan::new(Vector3::new(0.1, 0.0, 0.6), down, &bounds);
        let (mut listed, mut empty) = (0, 0);
        for _ in 0..50_000 {
            let w: [Vector3<f64>; 4] = std::array::from_fn(|_| {
                Vector3::new(
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.8..0.1),
                )
            });
            // SAFETY: `Avx2::detect` found AVX2.
            let sets = unsafe { fan.sets_along_lanes(&V4::from_lanes(avx2, &w)) }.unwrap();
            for l in 0..4 {
                let list = fan.along(&w[l]);
                let set = list.iter().fold(0u64, |s, &i| s | 1 << i);
                assert_eq!(sets[l], set, "{}", w[l]);
                listed += usize::from(!list.is_empty() && list.len() < bounds.len());
                empty += usize::from(list.is_empty());
            }
        }
        assert!(listed > 10_000 && empty > 10_000, "{listed} {empty}");
    }
}
