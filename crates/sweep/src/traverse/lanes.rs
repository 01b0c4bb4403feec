//! [`WIDTH`] (sixteen) f32 lanes behind one trait, [`Lanes`]: one AVX-512 register
//! ([`Avx512`]), a pair of AVX2+FMA registers ([`Avx`]) (both x86_64 only, used after
//! run-time detection), and plain arrays ([`Portable`], any machine). Every operation is the
//! IEEE one in all three (fused multiply-add is `mul_add`, min and max return the second
//! operand on ties and NaN like `vminps` / `vmaxps`), and the kernel groups the same sixteen
//! rays whatever the instruction set, so it gives the same bits on every machine.

/// The number of lanes: rays traversed together.
pub(crate) const WIDTH: usize = 16;

/// The lanes as an array.
pub(crate) type LaneArray = [f32; WIDTH];

/// [`WIDTH`] f32 lanes and their masks (a mask lane is all ones or all zeros, stored as
/// f32).
pub(crate) trait Lanes: Copy {
    /// Every lane `x`.
    fn splat(x: f32) -> Self;
    /// From an array.
    fn from_array(a: LaneArray) -> Self;
    /// To an array.
    fn to_array(self) -> LaneArray;
    /// `a + b`.
    fn add(self, b: Self) -> Self;
    /// `a - b`.
    fn sub(self, b: Self) -> Self;
    /// `a * b`.
    fn mul(self, b: Self) -> Self;
    /// `a / b`.
    fn div(self, b: Self) -> Self;
    /// `a * b + c`, one rounding.
    fn fma(self, b: Self, c: Self) -> Self;
    /// `if a < b { a } else { b }`.
    fn min(self, b: Self) -> Self;
    /// `if a > b { a } else { b }`.
    fn max(self, b: Self) -> Self;
    /// Rounds down.
    fn floor(self) -> Self;
    /// Rounds up.
    fn ceil(self) -> Self;
    /// Mask `a < b`.
    fn lt(self, b: Self) -> Self;
    /// Mask `a <= b`.
    fn le(self, b: Self) -> Self;
    /// Mask `a == b`.
    fn eq(self, b: Self) -> Self;
    /// Mask `a != b` (true for NaN).
    fn ne(self, b: Self) -> Self;
    /// Mask and.
    fn and(self, b: Self) -> Self;
    /// Mask or.
    fn or(self, b: Self) -> Self;
    /// Mask `!self & b`.
    fn andnot(self, b: Self) -> Self;
    /// `if mask { a } else { b }` per lane (`self` is the mask).
    fn select(self, a: Self, b: Self) -> Self;
    /// Bit `i` set when lane `i` of the mask is set.
    fn bits(self) -> u32;
    /// `table[idx]` per lane, `idx` whole numbers in `0..8` (only the first eight lanes of
    /// `table` are read).
    fn permute8(table: Self, idx: Self) -> Self;
    /// `data[idx]` per lane, `idx` whole numbers.
    ///
    /// # Safety
    /// Every lane of `idx` must be a whole number in `0..data.len()`.
    unsafe fn gather(data: &[f32], idx: Self) -> Self;

    /// Any lane of the mask set.
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
    /// Mask of all ones.
    #[inline(always)]
    fn all_set() -> Self {
        Self::splat(0.0).eq(Self::splat(0.0))
    }
    /// `clamp` as `min(max(x, lo), hi)`.
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

/// Plain arrays: the scalar path, for machines without AVX2.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Portable(LaneArray);

/// A set mask lane (all bits one: a NaN).
const SET: f32 = f32::from_bits(u32::MAX);

impl Portable {
    #[inline(always)]
    fn map2(self, b: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Portable(std::array::from_fn(|i| f(self.0[i], b.0[i])))
    }
    #[inline(always)]
    fn mask(self, b: Self, f: impl Fn(f32, f32) -> bool) -> Self {
        Portable(std::array::from_fn(|i| {
            if f(self.0[i], b.0[i]) {
                SET
            } else {
                0.0
            }
        }))
    }
    #[inline(always)]
    fn bitwise(self, b: Self, f: impl Fn(u32, u32) -> u32) -> Self {
        Portable(std::array::from_fn(|i| {
            f32::from_bits(f(self.0[i].to_bits(), b.0[i].to_bits()))
        }))
    }
}

impl Lanes for Portable {
    #[inline(always)]
    fn splat(x: f32) -> Self {
        Portable([x; WIDTH])
    }
    #[inline(always)]
    fn from_array(a: LaneArray) -> Self {
        Portable(a)
    }
    #[inline(always)]
    fn to_array(self) -> LaneArray {
        self.0
    }
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        self.map2(b, |x, y| x + y)
    }
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        self.map2(b, |x, y| x - y)
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        self.map2(b, |x, y| x * y)
    }
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        self.map2(b, |x, y| x / y)
    }
    #[inline(always)]
    fn fma(self, b: Self, c: Self) -> Self {
        Portable(std::array::from_fn(|i| self.0[i].mul_add(b.0[i], c.0[i])))
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        self.map2(b, |x, y| if x < y { x } else { y })
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        self.map2(b, |x, y| if x > y { x } else { y })
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Portable(self.0.map(f32::floor))
    }
    #[inline(always)]
    fn ceil(self) -> Self {
        Portable(self.0.map(f32::ceil))
    }
    #[inline(always)]
    fn lt(self, b: Self) -> Self {
        self.mask(b, |x, y| x < y)
    }
    #[inline(always)]
    fn le(self, b: Self) -> Self {
        self.mask(b, |x, y| x <= y)
    }
    #[inline(always)]
    fn eq(self, b: Self) -> Self {
        self.mask(b, |x, y| x == y)
    }
    #[inline(always)]
    fn ne(self, b: Self) -> Self {
        self.mask(b, |x, y| x != y)
    }
    #[inline(always)]
    fn and(self, b: Self) -> Self {
        self.bitwise(b, |x, y| x & y)
    }
    #[inline(always)]
    fn or(self, b: Self) -> Self {
        self.bitwise(b, |x, y| x | y)
    }
    #[inline(always)]
    fn andnot(self, b: Self) -> Self {
        self.bitwise(b, |x, y| !x & y)
    }
    #[inline(always)]
    fn select(self, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|i| {
            if self.0[i].to_bits() >> 31 != 0 {
                a.0[i]
            } else {
                b.0[i]
            }
        }))
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        (0..WIDTH).fold(0, |m, i| m | ((self.0[i].to_bits() >> 31) << i))
    }
    #[inline(always)]
    fn permute8(table: Self, idx: Self) -> Self {
        Portable(idx.0.map(|i| table.0[(i as usize) & 7]))
    }
    #[inline(always)]
    unsafe fn gather(data: &[f32], idx: Self) -> Self {
        Portable(idx.0.map(|i| data[i as usize]))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{Avx, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{LaneArray, Lanes};
    use std::arch::x86_64::*;

    /// Two AVX2+FMA registers (lanes 0..8 and 8..16). Only used inside functions compiled
    /// with `#[target_feature(enable = "avx2,fma")]`, entered after `is_x86_feature_detected!`.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx(__m256, __m256);

    /// Both halves through one AVX2 intrinsic.
    macro_rules! halves {
        ($f:path, $a:expr) => {
            Avx(unsafe { $f($a.0) }, unsafe { $f($a.1) })
        };
        ($f:path, $a:expr, $b:expr) => {
            Avx(unsafe { $f($a.0, $b.0) }, unsafe { $f($a.1, $b.1) })
        };
        ($f:path, $a:expr, $b:expr, $c:expr) => {
            Avx(unsafe { $f($a.0, $b.0, $c.0) }, unsafe {
                $f($a.1, $b.1, $c.1)
            })
        };
    }

    // SAFETY (every method): the methods are only reached from code compiled for and run on
    // a CPU with AVX2 and FMA (see simd.rs), where the intrinsics are defined; they inline
    // into that code.
    #[allow(unused_unsafe)]
    impl Lanes for Avx {
        #[inline(always)]
        fn splat(x: f32) -> Self {
            let v = unsafe { _mm256_set1_ps(x) };
            Avx(v, v)
        }
        #[inline(always)]
        fn from_array(a: LaneArray) -> Self {
            unsafe {
                Avx(
                    _mm256_loadu_ps(a.as_ptr()),
                    _mm256_loadu_ps(a[8..].as_ptr()),
                )
            }
        }
        #[inline(always)]
        fn to_array(self) -> LaneArray {
            let mut a = [0.0; 16];
            unsafe {
                _mm256_storeu_ps(a.as_mut_ptr(), self.0);
                _mm256_storeu_ps(a[8..].as_mut_ptr(), self.1);
            }
            a
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            halves!(_mm256_add_ps, self, b)
        }
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            halves!(_mm256_sub_ps, self, b)
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            halves!(_mm256_mul_ps, self, b)
        }
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            halves!(_mm256_div_ps, self, b)
        }
        #[inline(always)]
        fn fma(self, b: Self, c: Self) -> Self {
            halves!(_mm256_fmadd_ps, self, b, c)
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            halves!(_mm256_min_ps, self, b)
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            halves!(_mm256_max_ps, self, b)
        }
        #[inline(always)]
        fn floor(self) -> Self {
            halves!(_mm256_floor_ps, self)
        }
        #[inline(always)]
        fn ceil(self) -> Self {
            halves!(_mm256_ceil_ps, self)
        }
        #[inline(always)]
        fn lt(self, b: Self) -> Self {
            halves!(_mm256_cmp_ps::<_CMP_LT_OQ>, self, b)
        }
        #[inline(always)]
        fn le(self, b: Self) -> Self {
            halves!(_mm256_cmp_ps::<_CMP_LE_OQ>, self, b)
        }
        #[inline(always)]
        fn eq(self, b: Self) -> Self {
            halves!(_mm256_cmp_ps::<_CMP_EQ_OQ>, self, b)
        }
        #[inline(always)]
        fn ne(self, b: Self) -> Self {
            halves!(_mm256_cmp_ps::<_CMP_NEQ_UQ>, self, b)
        }
        #[inline(always)]
        fn and(self, b: Self) -> Self {
            halves!(_mm256_and_ps, self, b)
        }
        #[inline(always)]
        fn or(self, b: Self) -> Self {
            halves!(_mm256_or_ps, self, b)
        }
        #[inline(always)]
        fn andnot(self, b: Self) -> Self {
            halves!(_mm256_andnot_ps, self, b)
        }
        #[inline(always)]
        fn select(self, a: Self, b: Self) -> Self {
            halves!(_mm256_blendv_ps, b, a, self)
        }
        #[inline(always)]
        fn bits(self) -> u32 {
            unsafe {
                (_mm256_movemask_ps(self.0) as u32) | ((_mm256_movemask_ps(self.1) as u32) << 8)
            }
        }
        #[inline(always)]
        fn permute8(table: Self, idx: Self) -> Self {
            unsafe {
                Avx(
                    _mm256_permutevar8x32_ps(table.0, _mm256_cvttps_epi32(idx.0)),
                    _mm256_permutevar8x32_ps(table.0, _mm256_cvttps_epi32(idx.1)),
                )
            }
        }
        #[inline(always)]
        unsafe fn gather(data: &[f32], idx: Self) -> Self {
            // SAFETY: the caller keeps every index inside `data`.
            unsafe {
                Avx(
                    _mm256_i32gather_ps::<4>(data.as_ptr(), _mm256_cvttps_epi32(idx.0)),
                    _mm256_i32gather_ps::<4>(data.as_ptr(), _mm256_cvttps_epi32(idx.1)),
                )
            }
        }
    }

    /// One AVX-512 register. Masks stay vectors (all-ones lanes), as in the other
    /// implementations; comparisons and selects move them through mask registers. Only used
    /// inside functions compiled with AVX-512 F, DQ (and AVX2, FMA) enabled, entered after
    /// `is_x86_feature_detected!`.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx512(__m512);

    impl Avx512 {
        /// The mask register of a vector mask.
        #[inline(always)]
        fn k(self) -> __mmask16 {
            unsafe { _mm512_movepi32_mask(_mm512_castps_si512(self.0)) }
        }
        /// The vector mask of a mask register.
        #[inline(always)]
        fn from_k(k: __mmask16) -> Self {
            Avx512(unsafe { _mm512_castsi512_ps(_mm512_movm_epi32(k)) })
        }
    }

    // SAFETY (every method): as for Avx, on a CPU with AVX-512 F and DQ (see simd.rs).
    #[allow(unused_unsafe)]
    impl Lanes for Avx512 {
        #[inline(always)]
        fn splat(x: f32) -> Self {
            Avx512(unsafe { _mm512_set1_ps(x) })
        }
        #[inline(always)]
        fn from_array(a: LaneArray) -> Self {
            Avx512(unsafe { _mm512_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> LaneArray {
            let mut a = [0.0; 16];
            unsafe { _mm512_storeu_ps(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_add_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_sub_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_mul_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_div_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn fma(self, b: Self, c: Self) -> Self {
            Avx512(unsafe { _mm512_fmadd_ps(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_min_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_max_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn floor(self) -> Self {
            // Round toward -inf (1), exceptions suppressed (8).
            Avx512(unsafe { _mm512_roundscale_ps::<0x09>(self.0) })
        }
        #[inline(always)]
        fn ceil(self) -> Self {
            // Round toward +inf (2), exceptions suppressed (8).
            Avx512(unsafe { _mm512_roundscale_ps::<0x0A>(self.0) })
        }
        #[inline(always)]
        fn lt(self, b: Self) -> Self {
            Avx512::from_k(unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn le(self, b: Self) -> Self {
            Avx512::from_k(unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn eq(self, b: Self) -> Self {
            Avx512::from_k(unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn ne(self, b: Self) -> Self {
            Avx512::from_k(unsafe { _mm512_cmp_ps_mask::<_CMP_NEQ_UQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn and(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_and_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn or(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_or_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn andnot(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_andnot_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn select(self, a: Self, b: Self) -> Self {
            Avx512(unsafe { _mm512_mask_blend_ps(self.k(), b.0, a.0) })
        }
        #[inline(always)]
        fn bits(self) -> u32 {
            u32::from(self.k())
        }
        #[inline(always)]
        fn permute8(table: Self, idx: Self) -> Self {
            Avx512(unsafe { _mm512_permutexvar_ps(_mm512_cvttps_epi32(idx.0), table.0) })
        }
        #[inline(always)]
        unsafe fn gather(data: &[f32], idx: Self) -> Self {
            // SAFETY: the caller keeps every index inside `data`.
            Avx512(unsafe {
                _mm512_i32gather_ps::<4>(_mm512_cvttps_epi32(idx.0), data.as_ptr().cast())
            })
        }
    }
}
