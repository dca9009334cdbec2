//! Helpers for primitives that live in a frame of their own, turned about W's z: the rotation,
//! its cosine and sine computed once, the slab test of an axis-aligned box in that frame, and a
//! cheap reject before a distance from an axis.

use nalgebra::Vector3;

use super::EPS;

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
