//! Helpers for primitives that live in a frame of their own, turned about W's z: the rotation,
//! its cosine and sine computed once, the slab test of an axis-aligned box in that frame, and a
//! cheap reject before a distance from an axis.

use nalgebra::Vector3;

use super::EPS;
#[cfg(target_arch = "x86_64")]
use pih_sim::lanes::{B4, F4, V4};

/// Cosine and sine of a turn about z: a scene computes them once per primitive instead of once
/// per ray (the same calls on the same angle, so the same values).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Turn {
    /// cos of the angle.
    pub cos: f64,
    /// sin of the angle.
    pub sin: f64,
}

impl Turn {
    /// The turn by `angle_rad` (rad).
    pub(crate) fn of(angle_rad: f64) -> Self {
        Self {
            cos: angle_rad.cos(),
            sin: angle_rad.sin(),
        }
    }
}

/// Slab test of a ray (in the box's frame) against [lo, hi]: entry distance and the entry face's
/// outward normal, and exit distance.
pub(super) fn slab(
    o: &Vector3<f64>,
    d: &Vector3<f64>,
    lo: [f64; 3],
    hi: [f64; 3],
) -> Option<(f64, Vector3<f64>, f64)> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    let mut n = Vector3::zeros();
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let (mut a, mut b) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
        let mut sign = -1.0;
        if a > b {
            std::mem::swap(&mut a, &mut b);
            sign = 1.0;
        }
        if a > t0 {
            t0 = a;
            n = Vector3::zeros();
            n[k] = sign;
        }
        t1 = t1.min(b);
        if t0 > t1 {
            return None;
        }
    }
    (t1 > EPS).then_some((t0, n, t1))
}

/// `v` turned about z by the angle whose cosine and sine are `cos` and `sin`.
pub(super) fn rot_z(v: &Vector3<f64>, cos: f64, sin: f64) -> Vector3<f64> {
    Vector3::new(cos * v.x - sin * v.y, sin * v.x + cos * v.y, v.z)
}

/// Four rays against a box turned about z, from [`slab_lanes`].
#[cfg(target_arch = "x86_64")]
pub(super) struct SlabLanes {
    /// Lanes whose ray runs along a face's plane (where [`slab`] takes its own branch).
    pub flat: B4,
    /// Lanes whose ray misses the box, or meets it out of the cast's reach.
    pub missed: B4,
    /// Lanes whose ray enters the box through its top face; the others not missed enter
    /// through a side or the bottom.
    pub through_top: B4,
    /// Distance to the top face's plane along each ray, m.
    pub top: F4,
    /// The rays' origins in the box's frame, m.
    pub o: V4,
    /// The rays' directions in the box's frame.
    pub d: V4,
}

/// Four rays from `o` along unit directions `d` (W) against the box from `lo` to `hi` (m) of the
/// frame at `centre` (W, m) turned by `turn` about z, lane by lane the arithmetic of the turned
/// primitives' casts: `rot_z` into the frame, [`slab`], then the cast's reach, `t_max` (m).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) fn slab_lanes(
    o: &V4,
    d: &V4,
    t_max: F4,
    centre: [f64; 3],
    turn: Turn,
    lo: [f64; 3],
    hi: [f64; 3],
) -> SlabLanes {
    let avx2 = t_max.avx2();
    let (cos, sin) = (turn.cos, -turn.sin);
    let turned = |x: F4, y: F4, z: F4| V4 {
        x: cos * x - sin * y,
        y: sin * x + cos * y,
        z,
    };
    let o = turned(o.x - centre[0], o.y - centre[1], o.z - centre[2]);
    let d = turned(d.x, d.y, d.z);
    let flat = |x: F4| x.lt(avx2.splat(1e-15)).and(x.gt(avx2.splat(-1e-15)));
    let axis = |k: usize, o: F4, d: F4| {
        let inv = 1.0 / d;
        let (a, b) = ((lo[k] - o) * inv, (hi[k] - o) * inv);
        let swap = a.gt(b);
        (F4::select(swap, b, a), F4::select(swap, a, b), swap)
    };
    let min = |a: F4, b: F4| F4::select(b.lt(a), b, a);
    let max = |a: F4, b: F4| F4::select(a.lt(b), b, a);
    let (near_x, far_x, _) = axis(0, o.x, d.x);
    let (near_y, far_y, _) = axis(1, o.y, d.y);
    let (top, far_z, downward) = axis(2, o.z, d.z);
    let (t0, t1) = (max(near_x, near_y), min(far_x, far_y));
    let (entry, exit) = (max(t0, top), min(t1, far_z));
    // The slab's early returns, then the cast's reach.
    let missed = t0
        .gt(t1)
        .or(entry.gt(exit))
        .or(!exit.gt(avx2.splat(EPS)))
        .or(entry.lt(avx2.splat(EPS)))
        .or(entry.gt(t_max));
    SlabLanes {
        flat: flat(d.x).or(flat(d.y)).or(flat(d.z)),
        // The top is the last axis: entered last, and strictly, it is the face entered.
        through_top: (!missed).and(downward).and(top.gt(t0)),
        missed,
        top,
        o,
        d,
    }
}

/// Whether `dx.hypot(dy)` is certainly greater than `r` (≥ 0), without the `hypot`: the squared
/// sum exceeds r² by a relative 1e-9, far beyond the few ulps both roundings can differ by. A
/// `false` decides nothing; the caller then compares the `hypot` as before.
#[inline]
pub(crate) fn clearly_beyond(dx: f64, dy: f64, r: f64) -> bool {
    dx * dx + dy * dy > r * r * (1.0 + 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn clearly_beyond_only_where_hypot_is_beyond() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200_000 {
            let r: f64 = rng.random_range(0.0..0.05);
            let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            // Mostly within a few ulps of the circle, where a sloppy test would fail.
            let s = 1.0 + rng.random_range(-1e-14..1e-14) * f64::from(rng.random_range(0..3u8));
            let (dx, dy) = (r * s * a.cos(), r * s * a.sin());
            if clearly_beyond(dx, dy, r) {
                assert!(dx.hypot(dy) > r, "{dx} {dy} {r}");
            }
        }
        assert!(clearly_beyond(0.02, 0.0, 0.01));
        assert!(!clearly_beyond(0.0, 0.0, 0.0));
    }
}
