//! A leaf's samples as the sweep sees them, and the per-segment integrands of the four
//! integrators (docs/model.md, "Integrators") behind [`SegmentFn`].

use crate::camera::View;
use crate::integrate::{integrate_pieces, EndValueIntegrator, Rgba};
use crate::lists::{Entry, SegmentFn};
use crate::transfer::TransferFunction;
use glam::DVec3;
use przsweep_octree::layout::{Leaf, GHOST};

/// One leaf's padded samples (owned vertices plus the ghost layer, x fastest).
#[derive(Debug, Clone, Copy)]
pub struct LeafSamples<'a> {
    data: &'a [f32],
    leaf: Leaf,
    pdims: [usize; 3],
}

impl<'a> LeafSamples<'a> {
    /// Wraps `data` as read by `BrickSource::read_leaf` for `leaf`; None if its length is wrong.
    pub fn new(data: &'a [f32], leaf: &Leaf) -> Option<LeafSamples<'a>> {
        (data.len() == leaf.padded_len()).then_some(LeafSamples {
            data,
            leaf: *leaf,
            pdims: leaf.padded_dims(),
        })
    }

    /// The leaf.
    pub fn leaf(&self) -> &Leaf {
        &self.leaf
    }

    /// The padded samples, x fastest.
    pub fn data(&self) -> &'a [f32] {
        self.data
    }

    /// The padded block's dimensions (owned vertices plus the ghost layer on each side).
    pub fn padded_dims(&self) -> [usize; 3] {
        self.pdims
    }

    /// The sample at owned vertex `g` (volume coordinates, `cell_lo <= g <= cell_hi`):
    /// padded index `g - cell_lo + GHOST` per axis.
    #[inline]
    pub fn at(&self, g: [u32; 3]) -> f64 {
        let p: [usize; 3] = std::array::from_fn(|a| (g[a] - self.leaf.cell_lo[a]) as usize + GHOST);
        self.data[p[0] + self.pdims[0] * (p[1] + self.pdims[1] * p[2])] as f64
    }

    /// The samples at the four corners of the face at owned vertex `origin` spanned by axes
    /// `a < b`, in the order (00, 10, 01, 11) of [`crate::sweep::Face::corners`]: one index
    /// computation and strides instead of four [`LeafSamples::at`] lookups.
    #[inline]
    pub fn face(&self, origin: [u32; 3], a: usize, b: usize) -> [f64; 4] {
        let p: [usize; 3] =
            std::array::from_fn(|k| (origin[k] - self.leaf.cell_lo[k]) as usize + GHOST);
        let stride = [1, self.pdims[0], self.pdims[0] * self.pdims[1]];
        let i = p[0] + stride[1] * p[1] + stride[2] * p[2];
        let (sa, sb) = (stride[a], stride[b]);
        let d = &self.data[i..=i + sa + sb];
        [d[0], d[sa], d[sb], d[sa + sb]].map(f64::from)
    }

    /// The sample at owned vertex `g` moved by `delta` (-1, 0 or 1) along `axis`: one step
    /// past the owned vertices reads the ghost layer (a replicated copy at the volume border).
    #[inline]
    pub fn padded_at(&self, g: [u32; 3], axis: usize, delta: i32) -> f64 {
        let mut p: [usize; 3] =
            std::array::from_fn(|a| (g[a] - self.leaf.cell_lo[a]) as usize + GHOST);
        p[axis] = (p[axis] as i64 + i64::from(delta)) as usize;
        self.data[p[0] + self.pdims[0] * (p[1] + self.pdims[1] * p[2])] as f64
    }

    /// The trilinear field (docs/model.md, "The volume") at grid position `g`, interpolated in the cell
    /// whose lowest corner is `cell` (local coordinates clamped into [0, 1]).
    pub fn trilinear(&self, g: DVec3, cell: [u32; 3]) -> f64 {
        let (mut v, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
        for (corner, w) in trilinear_weights(g, cell) {
            let s = self.at(corner);
            (lo, hi) = (lo.min(s), hi.max(s));
            v += w * s;
        }
        // A convex combination of the corners: keep rounding from leaving their range (a
        // value a few ulps past the transfer function's last point would count as zero).
        v.clamp(lo, hi)
    }

    /// The leaf cell containing grid position `g` (clamped into the leaf).
    pub fn cell_of(&self, g: DVec3) -> [u32; 3] {
        std::array::from_fn(|a| {
            let lo = self.leaf.cell_lo[a] as f64;
            let hi = self.leaf.cell_hi[a] as f64 - 1.0;
            g[a].floor().clamp(lo, hi.max(lo)) as u32
        })
    }
}

/// The scalar range outside of which the extinction is zero, so that segments whose values
/// stay outside it contribute nothing and can be skipped before integrating.
#[derive(Debug, Clone, Copy)]
pub struct Support {
    lo: f64,
    lo_zero_at: bool,
    hi: f64,
    hi_zero_at: bool,
}

impl Support {
    /// From the control points: below the first point with tau > 0 (and at the point before
    /// it, if any) tau is zero; likewise above the last.
    pub fn of(tf: &TransferFunction) -> Support {
        let pts = tf.points();
        let first = pts.iter().position(|p| p.tau > 0.0);
        let last = pts.iter().rposition(|p| p.tau > 0.0);
        match (first, last) {
            (Some(f), Some(l)) => Support {
                lo: if f > 0 { pts[f - 1].v } else { pts[0].v },
                lo_zero_at: f > 0,
                hi: if l + 1 < pts.len() {
                    pts[l + 1].v
                } else {
                    pts[l].v
                },
                hi_zero_at: l + 1 < pts.len(),
            },
            _ => Support {
                lo: f64::INFINITY,
                lo_zero_at: true,
                hi: f64::INFINITY,
                hi_zero_at: true,
            },
        }
    }

    /// True if tau is zero for every scalar between `a` and `b`.
    #[inline]
    pub fn is_zero(&self, a: f64, b: f64) -> bool {
        let (mn, mx) = if a <= b { (a, b) } else { (b, a) };
        mx < self.lo
            || (self.lo_zero_at && mx <= self.lo)
            || mn > self.hi
            || (self.hi_zero_at && mn >= self.hi)
    }
}

/// The segment from its two end values alone (`average`, `linear`, `exact`), with the
/// integrator known at compile time (static dispatch, so the integrator inlines into the
/// list compositing loop): what the renderer uses, shaded or not (shading.rs).
pub struct EndValuesOf<'a, I> {
    /// The transfer function.
    pub tf: &'a TransferFunction,
    /// The integrator.
    pub integrator: I,
    /// Where the extinction is non-zero.
    pub support: Support,
}

impl<I> EndValuesOf<'_, I> {
    /// `integrate(tf, integrator, length)` for the segment from `front` to `back`, or
    /// nothing if it is empty (or NaN) or its values stay where the extinction is zero.
    #[inline(always)]
    pub fn guarded(
        &self,
        front: Entry,
        back: Entry,
        integrate: impl FnOnce(&TransferFunction, &I, f64) -> Rgba,
    ) -> Rgba {
        let length = back.depth - front.depth;
        if length.is_nan() || length <= 0.0 || self.support.is_zero(front.value, back.value) {
            return [0.0; 4];
        }
        integrate(self.tf, &self.integrator, length)
    }
}

impl<I: EndValueIntegrator> SegmentFn for EndValuesOf<'_, I> {
    #[inline]
    fn segment(&mut self, _px: u32, _py: u32, front: Entry, back: Entry) -> Rgba {
        self.guarded(front, back, |tf, integrator, length| {
            integrator.segment(tf, length, front.value, back.value)
        })
    }
}

/// The eight corners of the cell whose lowest corner is `cell`, each with its trilinear
/// weight at grid position `g` (local coordinates clamped into [0, 1]): corner `c` has
/// offset bit `a` of `c` along axis `a` and weight `prod_a (t_a or 1 - t_a)`.
#[inline]
pub fn trilinear_weights(g: DVec3, cell: [u32; 3]) -> impl Iterator<Item = ([u32; 3], f64)> {
    let t: [f64; 3] = std::array::from_fn(|a| (g[a] - cell[a] as f64).clamp(0.0, 1.0));
    (0..8u32).map(move |c| {
        let corner: [u32; 3] = std::array::from_fn(|a| cell[a] + ((c >> a) & 1));
        let w: f64 = (0..3)
            .map(|a| if (c >> a) & 1 == 1 { t[a] } else { 1.0 - t[a] })
            .product();
        (corner, w)
    })
}

/// The segment cut into `pieces` equal pieces with the true trilinear field of the leaf
/// evaluated at the cuts (in the cell containing the segment's midpoint): what `trilinear`
/// integrates ([`TrilinearCuts`]) and the render modes take ([`crate::modes::ModeTrilinear`]).
pub struct FieldCuts<'a> {
    /// The view, for the pixel rays.
    pub view: &'a View,
    /// The leaf's samples.
    pub samples: LeafSamples<'a>,
    /// Number of pieces per segment.
    pub pieces: u32,
    /// The field at the last segment's cuts, front to back (scratch reused per segment).
    pub values: Vec<f64>,
}

impl FieldCuts<'_> {
    /// Fills [`FieldCuts::values`] for the segment `front`..`back` of pixel `(px, py)`
    /// ([`fill_cuts`]) and returns its length, or None if it is empty or NaN.
    #[inline]
    pub fn fill(&mut self, px: u32, py: u32, front: Entry, back: Entry) -> Option<f64> {
        let samples = &self.samples;
        let ends = [(front.depth, front.value), (back.depth, back.value)];
        let cut = |g, cell| samples.trilinear(g, cell);
        fill_cuts(
            self.view,
            samples,
            self.pieces,
            (px, py),
            ends,
            cut,
            &mut self.values,
        )
    }
}

/// `trilinear`: the transfer function integrated piece by piece over the [`FieldCuts`].
pub struct TrilinearCuts<'a> {
    /// The transfer function.
    pub tf: &'a TransferFunction,
    /// The segment's cuts.
    pub cuts: FieldCuts<'a>,
}

impl SegmentFn for TrilinearCuts<'_> {
    fn segment(&mut self, px: u32, py: u32, front: Entry, back: Entry) -> Rgba {
        match self.cuts.fill(px, py, front, back) {
            Some(length) => integrate_pieces(self.tf, length, &self.cuts.values),
            None => [0.0; 4],
        }
    }
}

/// The cuts of a `trilinear` segment of pixel `(px, py)` whose ends are `(depth, sample)`:
/// fills `cuts` with the front sample, `at_cut(grid position, cell)` at each of the
/// `pieces - 1` interior cuts (equally spaced in depth; `cell` is the leaf cell containing
/// the segment's midpoint) and the back sample, and returns the segment's length, or None
/// (and `cuts` untouched) if it is empty or NaN.
#[inline]
pub fn fill_cuts<V>(
    view: &View,
    samples: &LeafSamples,
    pieces: u32,
    (px, py): (u32, u32),
    [(front_depth, front), (back_depth, back)]: [(f64, V); 2],
    mut at_cut: impl FnMut(DVec3, [u32; 3]) -> V,
    cuts: &mut Vec<V>,
) -> Option<f64> {
    let length = back_depth - front_depth;
    if length.is_nan() || length <= 0.0 {
        return None;
    }
    let n = pieces.max(1);
    // The grid point at depth t is origin + t dir (camera.rs).
    let (origin, dir) = view.grid_ray(px, py);
    let grid_at = |t: f64| -> DVec3 { origin + dir * t };
    let cell = samples.cell_of(grid_at(0.5 * (front_depth + back_depth)));
    cuts.clear();
    cuts.push(front);
    for m in 1..n {
        let t = front_depth + length * (m as f64 / n as f64);
        cuts.push(at_cut(grid_at(t), cell));
    }
    cuts.push(back);
    Some(length)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::ControlPoint;

    fn tf(points: &[(f64, f64)]) -> TransferFunction {
        TransferFunction::new(
            points
                .iter()
                .map(|&(v, tau)| ControlPoint {
                    v,
                    rgb: [1.0; 3],
                    tau,
                })
                .collect(),
        )
        .unwrap()
    }

    #[test]
    fn support_agrees_with_is_zero_on() {
        let tfs = [
            tf(&[(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, 0.0)]),
            tf(&[(1.0, 1.0), (2.0, 1.0)]),
            tf(&[(0.0, 0.0), (1.0, 0.0)]),
            tf(&[(0.0, 0.5)]),
        ];
        let vals = [-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0];
        for t in &tfs {
            let s = Support::of(t);
            for &a in &vals {
                for &b in &vals {
                    // Support may only claim zero when the transfer function really is zero.
                    if s.is_zero(a, b) {
                        assert!(t.is_zero_on(a, b), "claimed zero on [{a}, {b}]");
                    }
                    // And it is exact outside the support's interval.
                    if (a < 0.0 && b < 0.0) || (a > 3.0 && b > 3.0) {
                        assert!(s.is_zero(a, b));
                    }
                }
            }
        }
        let s = Support::of(&tfs[0]);
        assert!(s.is_zero(2.0, 3.0) && s.is_zero(-1.0, 0.0) && !s.is_zero(0.0, 0.5));
    }

    #[test]
    fn trilinear_reproduces_a_trilinear_function() {
        let leaf = Leaf {
            grid: [0; 3],
            cell_lo: [2, 0, 1],
            cell_hi: [4, 2, 3],
        };
        let p = leaf.padded_dims();
        let f = |x: f64, y: f64, z: f64| 1.0 + x - 2.0 * y + 0.5 * z + 0.25 * x * y * z;
        let mut data = Vec::new();
        for k in 0..p[2] {
            for j in 0..p[1] {
                for i in 0..p[0] {
                    let g = [i + 2, j, k + 1].map(|c| c as f64 - 1.0);
                    data.push(f(g[0], g[1], g[2]) as f32);
                }
            }
        }
        let s = LeafSamples::new(&data, &leaf).unwrap();
        assert_eq!(s.at([3, 1, 2]), f(3.0, 1.0, 2.0));
        // Face corners by strides agree with four lookups, for every family.
        for (normal, (a, b)) in [(1, 2), (0, 2), (0, 1)].into_iter().enumerate() {
            let face = crate::sweep::Face {
                origin: [3, 1, 2],
                normal,
            };
            assert_eq!(s.face(face.origin, a, b), face.corners().map(|c| s.at(c)));
        }
        let g = DVec3::new(3.3, 0.6, 1.9);
        let cell = s.cell_of(g);
        assert_eq!(cell, [3, 0, 1]);
        assert!((s.trilinear(g, cell) - f(g.x, g.y, g.z)).abs() < 1e-5);
        assert!(LeafSamples::new(&data[1..], &leaf).is_none());
    }
}
