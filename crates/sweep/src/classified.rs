//! Crossings classified once: the transfer function evaluated when a crossing enters a list,
//! not twice per segment (every crossing is the back of one segment and the front of the
//! next), and the `average`, `linear` and `exact` integrands over such entries.
//!
//! The integrals are those of [`crate::integrate`] (docs/model.md, "Integrators"): [`Average`] is
//! Shirley–Tuchman, [`Linear`] the Williams–Max closed form of
//! [`crate::integrate::linear`], [`Exact`] the same after splitting at the control points
//! crossed. Only the bookkeeping differs: the located interval and the colour and extinction
//! of each end travel with the entry, and a piece that ends on a control point takes that
//! point's own values. `tests` checks all three against the value-based integrators.

use crate::integrate::{positive, EndValueIntegrator, Rgba};
use crate::lists::{ListEntry, MakeEntry, SegmentFn};
use crate::segments::Support;
use crate::transfer::TransferFunction;

/// One crossing with the transfer function evaluated at its value.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TfEntry {
    /// View-space depth in world units.
    pub depth: f64,
    /// Scalar value of the face at the crossing.
    pub value: f64,
    /// Colour at `value` (zero outside the transfer function's range).
    pub rgb: [f64; 3],
    /// Extinction at `value`.
    pub tau: f64,
    /// `TransferFunction::upper_index(value)`: the number of control points `<= value`.
    pub hi: u32,
}

impl ListEntry for TfEntry {
    #[inline]
    fn depth(&self) -> f64 {
        self.depth
    }

    #[inline]
    fn with_depth(self, depth: f64) -> Self {
        TfEntry { depth, ..self }
    }
}

/// One interval between consecutive control points, for evaluation by multiply-add.
#[derive(Debug, Clone, Copy, Default)]
struct Interval {
    v0: f64,
    inv_width: f64,
    rgb0: [f64; 3],
    d_rgb: [f64; 3],
    tau0: f64,
    d_tau: f64,
}

/// A transfer function prepared for per-crossing evaluation: each interval's start, inverse
/// width and differences, so that evaluating is one located lookup and four multiply-adds,
/// and equal bins over `[first.v, last.v]` that locate a value without a search.
#[derive(Debug, Clone)]
pub struct TfTable {
    tf: TransferFunction,
    intervals: Vec<Interval>,
    /// Per bin, `(lo, n)`: every value that falls in the bin has `upper_index` in
    /// `lo..=lo + n`, decided by the `n` control points from `lo` on.
    bins: Vec<(u32, u32)>,
    first: f64,
    bin_scale: f64,
}

/// Bins per control point (at most [`MAX_BINS`]): enough that a bin rarely holds a point.
const BINS_PER_POINT: usize = 64;
/// The largest bin table.
const MAX_BINS: usize = 4096;

impl TfTable {
    /// Prepares `tf`.
    pub fn new(tf: &TransferFunction) -> TfTable {
        let pts = tf.points();
        let intervals = pts
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                Interval {
                    v0: a.v,
                    inv_width: 1.0 / (b.v - a.v),
                    rgb0: a.rgb,
                    d_rgb: std::array::from_fn(|i| b.rgb[i] - a.rgb[i]),
                    tau0: a.tau,
                    d_tau: b.tau - a.tau,
                }
            })
            .collect();
        let (first, last) = (pts[0].v, pts[pts.len() - 1].v);
        let nbins = (BINS_PER_POINT * pts.len()).min(MAX_BINS);
        let width = last - first;
        let bin_scale = if width > 0.0 && (nbins as f64 / width).is_finite() {
            nbins as f64 / width
        } else {
            0.0
        };
        // A value v in the range lands in bin floor((v - first) * bin_scale): rounding puts it
        // at most a few ulps of the range outside the bin's exact bounds, and the bounds below
        // are computed to a few ulps of the values' magnitude; the margin covers both, so the
        // points below the widened bin are all <= v and those above it > v.
        let bins = if bin_scale > 0.0 {
            let margin =
                1e-9 * width / nbins as f64 + 8.0 * f64::EPSILON * first.abs().max(last.abs());
            (0..nbins)
                .map(|b| {
                    let lo_v = first + b as f64 / bin_scale - margin;
                    let hi_v = first + (b + 1) as f64 / bin_scale + margin;
                    let lo = tf.upper_index(lo_v);
                    let hi = tf.upper_index(hi_v);
                    (lo as u32, (hi - lo) as u32)
                })
                .collect()
        } else {
            Vec::new()
        };
        TfTable {
            tf: tf.clone(),
            intervals,
            bins,
            first,
            bin_scale,
        }
    }

    /// [`TransferFunction::upper_index`] of `v` in `[first.v, last.v]` (the bins, then a
    /// comparison with the few control points of its bin).
    #[inline(always)]
    fn locate_inside(&self, v: f64) -> usize {
        if self.bins.is_empty() {
            return self.tf.upper_index(v);
        }
        let b = (((v - self.first) * self.bin_scale) as usize).min(self.bins.len() - 1);
        let (lo, n) = self.bins[b];
        let pts = self.tf.points();
        let mut hi = lo as usize;
        for p in &pts[lo as usize..(lo + n) as usize] {
            hi += usize::from(p.v <= v);
        }
        hi
    }

    /// The transfer function.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }

    /// The entry at `depth` with value `v`: colour and extinction as
    /// [`TransferFunction::eval`] gives them (linear between points, zero outside), up to
    /// rounding (a multiply by the inverse width instead of a divide).
    #[inline(always)]
    pub fn entry(&self, depth: f64, v: f64) -> TfEntry {
        let pts = self.tf.points();
        let (first, last) = (pts[0], pts[pts.len() - 1]);
        if !(v >= first.v && v <= last.v) {
            // Outside (or NaN): nothing, and upper_index is 0 below (and for NaN), n above.
            return TfEntry {
                depth,
                value: v,
                rgb: [0.0; 3],
                tau: 0.0,
                hi: if v > last.v { pts.len() as u32 } else { 0 },
            };
        }
        let hi = self.locate_inside(v);
        let (rgb, tau) = if hi >= pts.len() {
            (last.rgb, last.tau)
        } else {
            // hi >= 1 since v >= first.v: v lies in interval hi - 1.
            let k = &self.intervals[hi - 1];
            let w = (v - k.v0) * k.inv_width;
            (
                std::array::from_fn(|i| k.rgb0[i] + k.d_rgb[i] * w),
                k.tau0 + k.d_tau * w,
            )
        };
        TfEntry {
            depth,
            value: v,
            rgb,
            tau,
            hi: hi as u32,
        }
    }
}

impl MakeEntry<TfEntry> for &TfTable {
    #[inline]
    fn face(&mut self, _corners: &[[u32; 3]; 4]) {}

    #[inline]
    fn entry(&self, depth: f64, value: f64, _u: f64, _v: f64) -> TfEntry {
        TfTable::entry(self, depth, value)
    }
}

/// The segment function of the unshaded `average`, `linear` and `exact` renders over
/// classified entries (the integrator known at compile time).
pub struct ClassifiedSegments<'a, I> {
    /// The transfer function.
    pub tf: &'a TransferFunction,
    /// The integrator.
    pub integrator: I,
    /// Where the extinction is non-zero.
    pub support: Support,
}

impl<I: EndValueIntegrator> SegmentFn<TfEntry> for ClassifiedSegments<'_, I> {
    #[inline]
    fn segment(&mut self, _px: u32, _py: u32, front: TfEntry, back: TfEntry) -> Rgba {
        let length = back.depth - front.depth;
        if !positive(length) {
            return [0.0; 4];
        }
        // Extinction at an end > 0: light is absorbed, integrate. Zero at both ends: empty if
        // no control point lies between them (tau is linear there) or the support says so.
        if front.tau == 0.0
            && back.tau == 0.0
            && (front.hi == back.hi || self.support.is_zero(front.value, back.value))
        {
            return [0.0; 4];
        }
        self.integrator.classified(self.tf, length, &front, &back)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{Average, EndValueIntegrator, Exact, Linear};
    use crate::transfer::ControlPoint;

    fn tfs() -> Vec<TransferFunction> {
        let cp = |v: f64, rgb: [f64; 3], tau: f64| ControlPoint { v, rgb, tau };
        vec![
            // The benchmark's function (zero at its first point).
            TransferFunction::new(vec![
                cp(0.0, [0.0; 3], 0.0),
                cp(60.0, [0.1, 0.3, 1.0], 0.004),
                cp(128.0, [1.0; 3], 0.01),
                cp(200.0, [1.0, 0.5, 0.1], 0.03),
                cp(255.0, [1.0, 0.1, 0.0], 0.06),
            ])
            .unwrap(),
            // Non-zero at both ends (a jump to zero outside), and steep.
            TransferFunction::new(vec![
                cp(40.0, [1.0, 0.0, 0.0], 0.5),
                cp(50.0, [0.0, 1.0, 0.0], 20.0),
                cp(50.000001, [0.0, 0.0, 1.0], 0.0),
                cp(90.0, [1.0; 3], 3.0),
            ])
            .unwrap(),
            // A single point.
            TransferFunction::new(vec![cp(7.0, [0.5; 3], 2.0)]).unwrap(),
        ]
    }

    /// Values that hit every case: outside on both sides, on control points, between.
    fn values(tf: &TransferFunction) -> Vec<f64> {
        let mut v = vec![-10.0, 300.0];
        for p in tf.points() {
            v.extend([p.v, p.v - 1e-9, p.v + 1e-9, p.v - 3.7, p.v + 2.1]);
        }
        v
    }

    fn close(a: Rgba, b: Rgba) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    }

    #[test]
    fn an_entry_is_56_bytes() {
        // docs/out-of-core.md and tests/memory.rs size the pixel lists with this.
        assert_eq!(std::mem::size_of::<TfEntry>(), 56);
    }

    #[test]
    fn entries_evaluate_the_transfer_function() {
        for tf in tfs() {
            let table = TfTable::new(&tf);
            for v in values(&tf) {
                let e = table.entry(1.5, v);
                let (rgb, tau) = tf.eval(v);
                assert_eq!(e.hi as usize, tf.upper_index(v));
                assert!((e.tau - tau).abs() <= 1e-12 * (1.0 + tau), "tau at {v}");
                for (got, want) in e.rgb.iter().zip(rgb) {
                    assert!((got - want).abs() <= 1e-12, "rgb at {v}");
                }
                assert_eq!((e.depth, e.value), (1.5, v));
            }
        }
    }

    /// Each integrator's classified form against its value-based one (integrate/), on every
    /// pair of test values and three lengths, in both directions.
    fn agrees<I: EndValueIntegrator>(integrator: I) {
        for tf in tfs() {
            let table = TfTable::new(&tf);
            let vals = values(&tf);
            for &a in &vals {
                for &b in &vals {
                    for length in [1e-7, 0.8, 40.0] {
                        let (f, k) = (table.entry(0.0, a), table.entry(length, b));
                        let got = integrator.classified(&tf, length, &f, &k);
                        let want = integrator.segment(&tf, length, a, b);
                        assert!(
                            close(got, want),
                            "{a} -> {b}, l {length}: {got:?} vs {want:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bins_locate_like_upper_index() {
        let cp = |v: f64| ControlPoint {
            v,
            rgb: [0.0; 3],
            tau: 1.0,
        };
        let mut all = tfs();
        // Points far closer than a bin, a wide range, and negative values.
        all.push(
            TransferFunction::new(vec![cp(0.0), cp(1e-7), cp(2e-7), cp(0.5), cp(1e6)]).unwrap(),
        );
        all.push(TransferFunction::new(vec![cp(-3.0), cp(-1.0)]).unwrap());
        // Longer functions: clustered points and many even ones.
        let clustered = [
            0.0,
            1e-7,
            2e-7,
            3e-7,
            0.25,
            0.5,
            0.5 + 1e-9,
            0.75,
            1.0,
            2.0,
            1e3,
        ];
        all.push(TransferFunction::new(clustered.iter().map(|&v| cp(v)).collect()).unwrap());
        all.push(
            TransferFunction::new((0..40).map(|k| cp(k as f64 * 6.5 - 20.0)).collect()).unwrap(),
        );
        // A narrow range far from zero (bin bounds rounded at the values' magnitude).
        let offset = [0.0, 1e-7, 0.25, 0.5, 0.500001, 1.0];
        all.push(TransferFunction::new(offset.iter().map(|&d| cp(1e6 + d)).collect()).unwrap());
        let mut rng = crate::test_fields::Lcg(12345);
        let mut rnd = || rng.unit();
        for tf in &all {
            let table = TfTable::new(tf);
            let (lo, hi) = (tf.points()[0].v, tf.points()[tf.points().len() - 1].v);
            let mut vals = vec![f64::NAN, lo - 1.0, hi + 1.0];
            for p in tf.points() {
                // Also a rounding step either side of each point.
                let ulp = f64::EPSILON * p.v.abs().max(1e-300);
                for d in [0.0, 1e-12, -1e-12, 1e-300, ulp, -ulp] {
                    vals.push(p.v + d);
                }
            }
            for _ in 0..20_000 {
                vals.push(lo + (hi - lo) * rnd());
            }
            for v in vals {
                assert_eq!(table.entry(0.0, v).hi as usize, tf.upper_index(v), "{v}");
            }
        }
    }

    #[test]
    fn average_agrees_with_the_value_integrator() {
        agrees(Average);
    }

    #[test]
    fn linear_agrees_with_the_value_integrator() {
        agrees(Linear);
    }

    #[test]
    fn exact_agrees_with_the_value_integrator() {
        agrees(Exact);
    }

    #[test]
    fn segments_skip_empty_and_zero_extinction() {
        let tf = &tfs()[0];
        let table = TfTable::new(tf);
        let mut seg = ClassifiedSegments {
            tf,
            integrator: Exact,
            support: Support::of(tf),
        };
        // Value 0 is the zero-extinction first point: nothing between two such crossings.
        let zero = seg.segment(0, 0, table.entry(0.0, 0.0), table.entry(5.0, 0.0));
        assert_eq!(zero, [0.0; 4]);
        // A reversed (negative length) segment contributes nothing either.
        let back = seg.segment(0, 0, table.entry(5.0, 100.0), table.entry(4.0, 100.0));
        assert_eq!(back, [0.0; 4]);
        let some = seg.segment(0, 0, table.entry(0.0, 100.0), table.entry(5.0, 150.0));
        assert!(some[3] > 0.0 && some[3] < 1.0);
    }
}
