//! Four samples at a time: the lane types of the contact integral's wide build (x86-64 with AVX2).
//!
//! A sample's query and normal law are a chain of square roots, divisions and the branches they
//! gate, and one sample's chain is longer than the processor can look ahead: four samples'
//! chains side by side, one AVX instruction for all four, run in little more than the time of
//! one. Each operation is the scalar one lane by lane (no fused multiply-add, no reordering), so
//! a lane holds the bits the scalar code would. Only the integral's sums differ from the scalar
//! build's: each lane keeps its own, and they are added up at the end ([`F4::sum`]).
//!
//! Lanes can only be made from an [`Avx2`], which exists only where the processor has AVX2; so
//! every value here is proof that its instructions can run.

use std::arch::x86_64::{
    __m256d, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _mm256_add_pd,
    _mm256_and_pd, _mm256_and_si256, _mm256_blendv_pd, _mm256_castsi256_pd, _mm256_cmp_pd,
    _mm256_cmpeq_epi64, _mm256_div_pd, _mm256_loadu_pd, _mm256_loadu_si256, _mm256_movemask_pd,
    _mm256_mul_pd, _mm256_or_pd, _mm256_set_epi64x, _mm256_set1_epi64x, _mm256_set1_pd,
    _mm256_sqrt_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd,
};
use std::ops::{Add, Div, Mul, Neg, Not, Sub};

use nalgebra::{Matrix3, Vector3};

/// Number of lanes.
pub const LANES: usize = 4;

/// The processor's AVX2, found at run time: the only way to make lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx2(());

impl Avx2 {
    /// AVX2, if the processor has it.
    pub fn detect() -> Option<Self> {
        std::is_x86_feature_detected!("avx2").then_some(Avx2(()))
    }

    /// `x` in every lane.
    #[inline(always)]
    pub fn splat(self, x: f64) -> F4 {
        // SAFETY (every intrinsic of this module): an `Avx2` or a lane exists only where the
        // processor has AVX2.
        F4(unsafe { _mm256_set1_pd(x) })
    }

    /// Lane l is `a[l]`.
    #[inline(always)]
    pub fn lanes(self, a: [f64; LANES]) -> F4 {
        F4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
    }

    /// `b` in every lane.
    #[inline(always)]
    pub fn truth(self, b: bool) -> B4 {
        B4(unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(if b { -1 } else { 0 })) })
    }

    /// Lane l is true where bit l of `bits` is set.
    #[inline(always)]
    pub fn mask(self, bits: u32) -> B4 {
        // Each lane keeps its own bit of `bits` and compares it with that bit.
        unsafe {
            let bit = _mm256_set_epi64x(8, 4, 2, 1);
            let kept = _mm256_and_si256(_mm256_set1_epi64x(i64::from(bits)), bit);
            B4(_mm256_castsi256_pd(_mm256_cmpeq_epi64(kept, bit)))
        }
    }

    /// Lane l is true where `a[l] == b`.
    #[inline(always)]
    pub fn equal_u64(self, a: [u64; LANES], b: u64) -> B4 {
        let lanes = a.map(|x| x as i64);
        unsafe {
            let a = _mm256_loadu_si256(lanes.as_ptr().cast());
            B4(_mm256_castsi256_pd(_mm256_cmpeq_epi64(
                a,
                _mm256_set1_epi64x(b as i64),
            )))
        }
    }
}

/// Four f64 values, one a lane.
#[derive(Debug, Clone, Copy)]
pub struct F4(__m256d);

/// Four truth values, one a lane (all bits set or none, as a comparison leaves them).
#[derive(Debug, Clone, Copy)]
pub struct B4(__m256d);

/// Four 3-vectors, one a lane, stored by component (units and frame those of the values).
#[derive(Debug, Clone, Copy)]
pub struct V4 {
    /// x components.
    pub x: F4,
    /// y components.
    pub y: F4,
    /// z components.
    pub z: F4,
}

impl F4 {
    /// The processor's AVX2 (which this value proves).
    #[inline(always)]
    pub fn avx2(self) -> Avx2 {
        Avx2(())
    }

    /// `x` in every lane.
    #[inline(always)]
    pub fn splat(self, x: f64) -> F4 {
        self.avx2().splat(x)
    }

    /// The lanes, in order.
    #[inline(always)]
    pub fn to_array(self) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }

    /// `f64::sqrt` of each lane.
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        F4(unsafe { _mm256_sqrt_pd(self.0) })
    }

    /// `f64::max` of each lane with `o`'s, for lanes that are not NaN.
    #[inline(always)]
    pub fn max(self, o: F4) -> F4 {
        F4::select(self.lt(o), o, self)
    }

    /// `f64::clamp` of each lane to [lo, hi] (NaN stays NaN).
    #[inline(always)]
    pub fn clamp(self, lo: f64, hi: f64) -> F4 {
        let (lo, hi) = (self.splat(lo), self.splat(hi));
        let x = F4::select(self.lt(lo), lo, self);
        F4::select(x.gt(hi), hi, x)
    }

    /// self < o, lane by lane (false where either is NaN, as in scalar code).
    #[inline(always)]
    pub fn lt(self, o: F4) -> B4 {
        B4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) })
    }

    /// self <= o, lane by lane.
    #[inline(always)]
    pub fn le(self, o: F4) -> B4 {
        B4(unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) })
    }

    /// self > o, lane by lane.
    #[inline(always)]
    pub fn gt(self, o: F4) -> B4 {
        B4(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) })
    }

    /// self >= o, lane by lane.
    #[inline(always)]
    pub fn ge(self, o: F4) -> B4 {
        B4(unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0) })
    }

    /// self == o, lane by lane (false where either is NaN; -0 equals +0).
    #[inline(always)]
    pub fn equals(self, o: F4) -> B4 {
        B4(unsafe { _mm256_cmp_pd::<_CMP_EQ_OQ>(self.0, o.0) })
    }

    /// The sum of the lanes, taken in lane order (((a₀ + a₁) + a₂) + a₃).
    #[inline(always)]
    pub fn sum(self) -> f64 {
        let a = self.to_array();
        ((a[0] + a[1]) + a[2]) + a[3]
    }

    /// `a` where `m`, else `b`, lane by lane.
    #[inline(always)]
    pub fn select(m: B4, a: F4, b: F4) -> F4 {
        F4(unsafe { _mm256_blendv_pd(b.0, a.0, m.0) })
    }
}

macro_rules! lane_op {
    ($trait:ident, $f:ident, $intrinsic:ident) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4(unsafe { $intrinsic(self.0, o.0) })
            }
        }
        impl $trait<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                self.$f(self.splat(o))
            }
        }
        impl $trait<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                o.splat(self).$f(o)
            }
        }
    };
}

lane_op!(Add, add, _mm256_add_pd);
lane_op!(Sub, sub, _mm256_sub_pd);
lane_op!(Mul, mul, _mm256_mul_pd);
lane_op!(Div, div, _mm256_div_pd);

impl Neg for F4 {
    type Output = F4;
    /// The sign bit flipped, as scalar negation does (NaN and zeros included).
    #[inline(always)]
    fn neg(self) -> F4 {
        F4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl B4 {
    /// self and o, lane by lane.
    #[inline(always)]
    pub fn and(self, o: B4) -> B4 {
        B4(unsafe { _mm256_and_pd(self.0, o.0) })
    }

    /// self or o, lane by lane.
    #[inline(always)]
    pub fn or(self, o: B4) -> B4 {
        B4(unsafe { _mm256_or_pd(self.0, o.0) })
    }

    /// `a` where `m`, else `b`, lane by lane.
    #[inline(always)]
    pub fn select(m: B4, a: B4, b: B4) -> B4 {
        B4(unsafe { _mm256_blendv_pd(b.0, a.0, m.0) })
    }

    /// Bit l set where lane l is true.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        (unsafe { _mm256_movemask_pd(self.0) }) as u32
    }

    /// Whether any lane is true.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.bits() != 0
    }
}

impl Not for B4 {
    type Output = B4;
    /// Not self, lane by lane.
    #[inline(always)]
    fn not(self) -> B4 {
        B4(unsafe { _mm256_xor_pd(self.0, Avx2(()).truth(true).0) })
    }
}

impl V4 {
    /// The vectors whose x, y and z components are `c[0]`, `c[1]` and `c[2]`, lane by lane.
    #[inline(always)]
    pub fn load(avx2: Avx2, c: &[[f64; LANES]; 3]) -> V4 {
        V4 {
            x: avx2.lanes(c[0]),
            y: avx2.lanes(c[1]),
            z: avx2.lanes(c[2]),
        }
    }

    /// Each lane's `M v` for one 3×3 matrix `m`, in the scalar product's order
    /// ((m₁₁ x + m₁₂ y) + m₁₃ z).
    #[inline(always)]
    pub fn transformed(m: &Matrix3<f64>, v: &V4) -> V4 {
        V4 {
            x: v.x * m.m11 + v.y * m.m12 + v.z * m.m13,
            y: v.x * m.m21 + v.y * m.m22 + v.z * m.m23,
            z: v.x * m.m31 + v.y * m.m32 + v.z * m.m33,
        }
    }

    /// self × o lane by lane, in nalgebra's order of operations.
    #[inline(always)]
    pub fn cross(&self, o: &V4) -> V4 {
        V4 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    /// self · o lane by lane, in nalgebra's order ((x x' + y y') + z z').
    #[inline(always)]
    pub fn dot(&self, o: &V4) -> F4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Each lane's vector times that lane's `s` (x s, y s, z s).
    #[inline(always)]
    pub fn scale(&self, s: F4) -> V4 {
        V4 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    /// `a`'s vector where `m`, else `b`'s, lane by lane.
    #[inline(always)]
    pub fn select(m: B4, a: &V4, b: &V4) -> V4 {
        V4 {
            x: F4::select(m, a.x, b.x),
            y: F4::select(m, a.y, b.y),
            z: F4::select(m, a.z, b.z),
        }
    }

    /// Lane l is `a[l]`.
    #[inline(always)]
    pub fn from_lanes(avx2: Avx2, a: &[Vector3<f64>; LANES]) -> V4 {
        V4 {
            x: avx2.lanes(a.map(|v| v.x)),
            y: avx2.lanes(a.map(|v| v.y)),
            z: avx2.lanes(a.map(|v| v.z)),
        }
    }

    /// The lanes as vectors, in order.
    #[inline(always)]
    pub fn to_lanes(&self) -> [Vector3<f64>; LANES] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        std::array::from_fn(|l| Vector3::new(x[l], y[l], z[l]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_the_scalar_operations() {
        let Some(avx2) = Avx2::detect() else {
            eprintln!("no AVX2 here: the wide build is not used, nothing to test");
            return;
        };
        // Opaque to the compiler, so that the scalar side is computed by the processor, NaNs
        // included, rather than folded at compile time.
        let (x, y) = std::hint::black_box(([1.5, -0.0, f64::NAN, 3.0], [0.25, 0.0, 1.0, -2.0]));
        let (a, b) = (avx2.lanes(x), avx2.lanes(y));
        let bits = |v: F4| v.to_array().map(f64::to_bits);
        let each = |f: fn(f64, f64) -> f64| std::array::from_fn(|l| f(x[l], y[l]).to_bits());
        assert_eq!(bits(a + b), each(|p, q| p + q));
        assert_eq!(bits(a - b), each(|p, q| p - q));
        assert_eq!(bits(a * b), each(|p, q| p * q));
        assert_eq!(bits(a / b), each(|p, q| p / q));
        assert_eq!(bits(-a), each(|p, _| -p));
        assert_eq!(bits(a.sqrt()), each(|p, _| p.sqrt()));
        let test = |f: fn(f64, f64) -> bool| {
            (0..LANES).fold(0, |m, l| m | (u32::from(f(x[l], y[l])) << l))
        };
        assert_eq!(a.lt(b).bits(), test(|p, q| p < q));
        assert_eq!(a.le(b).bits(), test(|p, q| p <= q));
        assert_eq!(a.gt(b).bits(), test(|p, q| p > q));
        assert_eq!(a.ge(b).bits(), test(|p, q| p >= q));
        assert_eq!(a.equals(b).bits(), test(|p, q| p == q));
        assert_eq!(b.sum(), ((0.25 + 0.0) + 1.0) - 2.0);
        assert!(a.clamp(0.0, 1.0).to_array()[2].is_nan());
        assert_eq!(a.clamp(0.0, 1.0).to_array()[3], 1.0);
        let m = avx2.mask(0b0101);
        assert_eq!(m.not().bits(), 0b1010);
        for bits in 0..16 {
            assert_eq!(avx2.mask(bits).bits(), bits);
        }
        assert_eq!(avx2.equal_u64([7, 8, 7, u64::MAX], 7).bits(), 0b0101);
        assert_eq!(avx2.equal_u64([7, 8, 7, u64::MAX], u64::MAX).bits(), 0b1000);
        let v = V4 { x: a, y: b, z: -a };
        let scaled = v.scale(b).to_lanes();
        let picked = V4::select(m, &v, &v.scale(b)).to_lanes();
        for l in 0..LANES {
            let want = Vector3::new(x[l] * y[l], y[l] * y[l], -x[l] * y[l]);
            assert_eq!(scaled[l].map(f64::to_bits), want.map(f64::to_bits));
            let pick = if l % 2 == 0 {
                Vector3::new(x[l], y[l], -x[l])
            } else {
                want
            };
            assert_eq!(picked[l].map(f64::to_bits), pick.map(f64::to_bits));
        }
        assert_eq!(bits(F4::select(m, a, b))[1], 0.0f64.to_bits());
        assert_eq!(F4::select(m, a, b).to_array()[3], -2.0);
    }
}
