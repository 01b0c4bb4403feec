//! Eight f32 lanes behind one trait, [`Lanes`]: the AVX2+FMA registers of `std::arch`
//! ([`Avx`], x86_64 only, used after run-time detection) and plain arrays ([`Portable`], any
//! machine). Every operation is the IEEE one in both (fused multiply-add is `mul_add`, min
//! and max return the second operand on ties and NaN like `vminps` / `vmaxps`), so the same
//! kernel gives the same bits on both.

/// Eight f32 lanes and their masks (a mask lane is all ones or all zeros, stored as f32).
pub(crate) trait Lanes: Copy {
    /// Every lane `x`.
    fn splat(x: f32) -> Self;
    /// From an array.
    fn from_array(a: [f32; 8]) -> Self;
    /// To an array.
    fn to_array(self) -> [f32; 8];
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
    /// `table[idx]` per lane, `idx` whole numbers in `0..8`.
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
pub(crate) struct Portable([f32; 8]);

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
        Portable([x; 8])
    }
    #[inline(always)]
    fn from_array(a: [f32; 8]) -> Self {
        Portable(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 8] {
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
        (0..8).fold(0, |m, i| m | ((self.0[i].to_bits() >> 31) << i))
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
pub(crate) use avx::Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::Lanes;
    use std::arch::x86_64::*;

    /// AVX2+FMA registers. Only used inside functions compiled with
    /// `#[target_feature(enable = "avx2,fma")]`, entered after `is_x86_feature_detected!`.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx(__m256);

    // SAFETY (every method): the methods are only reached from code compiled for and run on
    // a CPU with AVX2 and FMA (see simd.rs), where the intrinsics are defined; they inline
    // into that code.
    #[allow(unused_unsafe)]
    impl Lanes for Avx {
        #[inline(always)]
        fn splat(x: f32) -> Self {
            Avx(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        fn from_array(a: [f32; 8]) -> Self {
            Avx(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f32; 8] {
            let mut a = [0.0; 8];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            Avx(unsafe { _mm256_add_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            Avx(unsafe { _mm256_sub_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            Avx(unsafe { _mm256_mul_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            Avx(unsafe { _mm256_div_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn fma(self, b: Self, c: Self) -> Self {
            Avx(unsafe { _mm256_fmadd_ps(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            Avx(unsafe { _mm256_min_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            Avx(unsafe { _mm256_max_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn floor(self) -> Self {
            Avx(unsafe { _mm256_floor_ps(self.0) })
        }
        #[inline(always)]
        fn ceil(self) -> Self {
            Avx(unsafe { _mm256_ceil_ps(self.0) })
        }
        #[inline(always)]
        fn lt(self, b: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn le(self, b: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn eq(self, b: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn ne(self, b: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_NEQ_UQ>(self.0, b.0) })
        }
        #[inline(always)]
        fn and(self, b: Self) -> Self {
            Avx(unsafe { _mm256_and_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn or(self, b: Self) -> Self {
            Avx(unsafe { _mm256_or_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn andnot(self, b: Self) -> Self {
            Avx(unsafe { _mm256_andnot_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn select(self, a: Self, b: Self) -> Self {
            Avx(unsafe { _mm256_blendv_ps(b.0, a.0, self.0) })
        }
        #[inline(always)]
        fn bits(self) -> u32 {
            unsafe { _mm256_movemask_ps(self.0) as u32 }
        }
        #[inline(always)]
        fn permute8(table: Self, idx: Self) -> Self {
            Avx(unsafe { _mm256_permutevar8x32_ps(table.0, _mm256_cvttps_epi32(idx.0)) })
        }
        #[inline(always)]
        unsafe fn gather(data: &[f32], idx: Self) -> Self {
            // SAFETY: the caller keeps every index inside `data`.
            Avx(unsafe { _mm256_i32gather_ps::<4>(data.as_ptr(), _mm256_cvttps_epi32(idx.0)) })
        }
    }
}
