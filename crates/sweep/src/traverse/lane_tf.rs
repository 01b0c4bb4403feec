//! A transfer function for the lanes of [`super::simd`]: f32 tables per control point and per
//! interval (`LaneTf`, made once per render), held in registers when it has at most eight
//! points and gathered otherwise (`TfLanes`), and the classification of sixteen values at
//! once as [`crate::classified::TfTable::entry`] does in f64.

use super::lanes::{Lanes, WIDTH};
use crate::transfer::TransferFunction;

/// A transfer function as f32 tables for the lanes: per control point and per interval
/// (start, inverse width, differences, as [`crate::classified::TfTable`]).
#[derive(Debug, Clone)]
pub struct LaneTf {
    tf: TransferFunction,
    pub(super) n: usize,
    pub(super) first: f32,
    pub(super) last: f32,
    /// Per point: v, r, g, b, tau (padded to at least [`WIDTH`] entries).
    pub(super) points: [Vec<f32>; 5],
    /// Per interval: v0, 1 / width, r0, dr, g0, dg, b0, db, tau0, dtau (at least
    /// [`WIDTH`]).
    intervals: [Vec<f32>; 10],
}

impl LaneTf {
    /// The tables of `tf`.
    pub fn new(tf: &TransferFunction) -> LaneTf {
        let pts = tf.points();
        let pad = |mut v: Vec<f32>| {
            let len = v.len().max(WIDTH);
            v.resize(len, 0.0);
            v
        };
        let points = [
            pad(pts.iter().map(|p| p.v as f32).collect()),
            pad(pts.iter().map(|p| p.rgb[0] as f32).collect()),
            pad(pts.iter().map(|p| p.rgb[1] as f32).collect()),
            pad(pts.iter().map(|p| p.rgb[2] as f32).collect()),
            pad(pts.iter().map(|p| p.tau.min(TAU_CAP) as f32).collect()),
        ];
        let iv = |f: &dyn Fn(usize) -> f64| -> Vec<f32> {
            pad((0..pts.len().saturating_sub(1))
                .map(|i| f(i) as f32)
                .collect())
        };
        let intervals = [
            iv(&|i| pts[i].v),
            iv(&|i| 1.0 / (pts[i + 1].v - pts[i].v)),
            iv(&|i| pts[i].rgb[0]),
            iv(&|i| pts[i + 1].rgb[0] - pts[i].rgb[0]),
            iv(&|i| pts[i].rgb[1]),
            iv(&|i| pts[i + 1].rgb[1] - pts[i].rgb[1]),
            iv(&|i| pts[i].rgb[2]),
            iv(&|i| pts[i + 1].rgb[2] - pts[i].rgb[2]),
            iv(&|i| pts[i].tau.min(TAU_CAP)),
            iv(&|i| pts[i + 1].tau.min(TAU_CAP) - pts[i].tau.min(TAU_CAP)),
        ];
        LaneTf {
            tf: tf.clone(),
            n: pts.len(),
            first: pts[0].v as f32,
            last: pts[pts.len() - 1].v as f32,
            points,
            intervals,
        }
    }

    /// The transfer function these tables are of.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }
}

/// The largest extinction the f32 tables hold (so that no optical depth overflows f32; the
/// module doc of [`super::lane_integral`]).
const TAU_CAP: f64 = 1e30;

/// One crossing in the lanes: depth, value, colour, extinction, upper index (as f32).
#[derive(Clone, Copy)]
pub(super) struct Ends<V> {
    pub t: V,
    pub s: V,
    pub rgb: [V; 3],
    pub tau: V,
    pub hi: V,
}

/// The transfer-function tables in registers (up to 8 points) or, for longer functions,
/// gathered.
pub(super) struct TfLanes<'a, V> {
    pub tf: &'a LaneTf,
    small: bool,
    point_regs: [V; 5],
    interval_regs: [V; 10],
}

impl<'a, V: Lanes> TfLanes<'a, V> {
    #[inline(always)]
    pub fn new(tf: &'a LaneTf) -> Self {
        let mut point_regs = [V::splat(0.0); 5];
        let mut interval_regs = [V::splat(0.0); 10];
        let mut first = [0.0f32; WIDTH];
        for (reg, table) in point_regs.iter_mut().zip(&tf.points) {
            first.copy_from_slice(&table[..WIDTH]);
            *reg = V::from_array(first);
        }
        for (reg, table) in interval_regs.iter_mut().zip(&tf.intervals) {
            first.copy_from_slice(&table[..WIDTH]);
            *reg = V::from_array(first);
        }
        TfLanes {
            tf,
            small: tf.n <= 8,
            point_regs,
            interval_regs,
        }
    }

    /// Table `k` of the points at `idx` (whole numbers in `0..n`).
    #[inline(always)]
    pub fn point(&self, k: usize, idx: V) -> V {
        if self.small {
            V::permute8(self.point_regs[k], idx)
        } else {
            // SAFETY: idx in 0..n and the table holds at least n entries.
            unsafe { V::gather(&self.tf.points[k], idx) }
        }
    }

    /// Table `k` of the intervals at `idx` (whole numbers in `0..max(n - 1, 1)`).
    #[inline(always)]
    pub fn interval(&self, k: usize, idx: V) -> V {
        if self.small {
            V::permute8(self.interval_regs[k], idx)
        } else {
            // SAFETY: idx in 0..max(n - 1, 1) and the table holds at least 8 >= 1 entries
            // and n - 1 entries.
            unsafe { V::gather(&self.tf.intervals[k], idx) }
        }
    }

    /// Colour, extinction and upper index at `s` as [`crate::classified::TfTable::entry`]:
    /// linear between points, the last point's values at it, zero outside.
    #[inline(always)]
    pub fn classify(&self, t: V, s: V) -> Ends<V> {
        let one = V::splat(1.0);
        let zero = V::splat(0.0);
        let mut hi = zero;
        for &v in &self.tf.points[0][..self.tf.n] {
            hi = V::splat(v).le(s).select(hi.add(one), hi);
        }
        let n = V::splat(self.tf.n as f32);
        let inside = V::splat(self.tf.first)
            .le(s)
            .and(s.le(V::splat(self.tf.last)));
        let n_int = (self.tf.n.max(2) - 1) as f32;
        let idx = hi.sub(one).clamp(zero, V::splat(n_int - 1.0));
        let w = s.sub(self.interval(0, idx)).mul(self.interval(1, idx));
        let at_end = n.le(hi);
        let last = self.tf.n - 1;
        // (No closures here: they would not inherit the caller's target features.)
        let mut out = [zero; 4];
        let mut k = 0;
        while k < 4 {
            let lin = self
                .interval(2 * k + 3, idx)
                .fma(w, self.interval(2 * k + 2, idx));
            let end_val = V::splat(self.tf.points[k + 1][last]);
            out[k] = inside.select(at_end.select(end_val, lin), zero);
            k += 1;
        }
        let rgb = [out[0], out[1], out[2]];
        let tau = out[3];
        Ends { t, s, rgb, tau, hi }
    }
}
