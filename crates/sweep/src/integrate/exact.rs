//! The `exact` integrator: the linear closed form on each piece between control points.

use super::linear::linear_segment;
use super::{
    clamp_between, over, EndValueIntegrator, LaneIntegrator, Rgba, Shade, TfEntry, Tint, Untinted,
};
use crate::transfer::TransferFunction;

/// Splits the segment at every control point strictly between `s_f` and `s_b` and integrates
/// each piece with the linear closed form: exact for a scalar linear along the segment.
#[derive(Debug, Clone, Copy, Default)]
pub struct Exact;

impl EndValueIntegrator for Exact {
    fn segment(&self, tf: &TransferFunction, length: f64, s_front: f64, s_back: f64) -> Rgba {
        exact_tinted(tf, length, (s_front, Untinted), (s_back, Untinted))
    }

    /// The split of [`split_at_control_points`] over classified ends: a piece that ends on a
    /// control point takes that point's own values.
    #[inline]
    fn classified(&self, tf: &TransferFunction, length: f64, f: &TfEntry, b: &TfEntry) -> Rgba {
        let pts = tf.points();
        // The common case first: both ends in the same interval strictly inside the range
        // (1 <= hi < n), so no control point lies between them and the piece is inside.
        if f.hi == b.hi && f.hi >= 1 && (f.hi as usize) < pts.len() {
            return linear_segment(length, f.rgb, f.tau, b.rgb, b.tau);
        }
        let ends = |e: &TfEntry| (e.value, e.rgb, e.tau);
        split_at_control_points(
            tf,
            length,
            (f.value, f.hi as usize, ends(f)),
            (b.value, b.hi as usize, ends(b)),
            // A piece ending on a control point takes that point's own values.
            |k, _| (pts[k].v, pts[k].rgb, pts[k].tau),
            |l, e0, e1| classified_piece(tf, l, e0, e1),
        )
    }

    /// [`exact_tinted`] with the shading as the tint: the same pieces as [`Exact`], the
    /// shading interpolated to every control-point crossing and applied at every piece end
    /// (with `Shade::NONE` the same numbers as `Exact`).
    fn shaded(
        &self,
        tf: &TransferFunction,
        length: f64,
        front: (f64, Shade),
        back: (f64, Shade),
    ) -> Rgba {
        exact_tinted(tf, length, front, back)
    }

    fn lanes(&self) -> LaneIntegrator {
        LaneIntegrator::Exact
    }
}

/// [`Exact`] with a tint at each end, `(scalar, tint)`: the same pieces, the tint taken
/// linear in the ray parameter between the ends and applied to the transfer function's
/// colour at both ends of every piece. With [`Untinted`] this is [`Exact`] itself (inlined
/// into it, so the unshaded path compiles to what it always did).
#[inline(always)]
pub fn exact_tinted<T: Tint>(
    tf: &TransferFunction,
    length: f64,
    (s_front, tint_f): (f64, T),
    (s_back, tint_b): (f64, T),
) -> Rgba {
    if !super::positive(length) {
        return [0.0; 4];
    }
    let (h_f, h_b) = (tf.upper_index(s_front), tf.upper_index(s_back));
    split_at_control_points(
        tf,
        length,
        (s_front, h_f, (s_front, h_f, tint_f)),
        (s_back, h_b, (s_back, h_b, tint_b)),
        // A piece ending on point k: its value, located (k + 1 points are <= it).
        |k, w| (tf.points()[k].v, k + 1, T::lerp(tint_f, tint_b, w)),
        |l, e0, e1| piece(tf, l, e0, e1),
    )
}

/// The `exact` split, shared by [`exact_tinted`] and the classified integrator
/// (crate::classified): the segment of `length` from scalar `s_f` to `s_b` (located:
/// `h = tf.upper_index(s)`; ends `front`, `back` of any type `E`) is cut at every control
/// point strictly between `s_f` and `s_b`, in the order met; each piece is
/// `piece(length, start, end)`, composited front to back. The end at point `k` is
/// `at_point(k, w)`, `w` the fraction of the segment before it. The scalar is linear in the ray
/// parameter, so value `v` is crossed at `t = l (v - s_f) / (s_b - s_f)`.
#[inline(always)]
pub(crate) fn split_at_control_points<E: Copy>(
    tf: &TransferFunction,
    length: f64,
    (s_f, h_f, front): (f64, usize, E),
    (s_b, h_b, back): (f64, usize, E),
    at_point: impl Fn(usize, f64) -> E,
    mut piece: impl FnMut(f64, E, E) -> Rgba,
) -> Rgba {
    let pts = tf.points();
    // The control points strictly between the ends are the indices start..end (those of
    // TransferFunction::points_between): `h` counts the points <= the value, and a point
    // equal to the larger end is an end, not a split.
    let (top, start, h_top) = if s_f <= s_b {
        (s_b, h_f, h_b)
    } else {
        (s_f, h_b, h_f)
    };
    let end = h_top - usize::from(h_top > 0 && pts[h_top - 1].v == top);
    if end <= start {
        return piece(length, front, back);
    }
    let mut acc = [0.0; 4];
    let ds = s_b - s_f;
    let forward = s_f <= s_b;
    let (mut t0, mut e0) = (0.0, front);
    for i in 0..end - start {
        let k = if forward { start + i } else { end - 1 - i };
        let t = clamp_between(length * ((pts[k].v - s_f) / ds), t0, length);
        let e = at_point(k, t / length);
        over(&mut acc, piece(t - t0, e0, e));
        (t0, e0) = (t, e);
    }
    over(&mut acc, piece(length - t0, e0, back));
    acc
}

/// One piece from `s0` to `s1` (ends `(s, h, tint)`, located: `h = tf.upper_index(s)`) with
/// no control point strictly inside: the transfer function is linear on it, or zero if the
/// piece lies outside `[first.v, last.v]` (there the end value on the range boundary is not
/// the limit from inside the piece, so the midpoint decides).
#[inline]
fn piece<T: Tint>(
    tf: &TransferFunction,
    length: f64,
    (s0, h0, tint0): (f64, usize, T),
    (s1, h1, tint1): (f64, usize, T),
) -> Rgba {
    let pts = tf.points();
    let mid = 0.5 * (s0 + s1);
    let outside = mid < pts[0].v || mid > pts[pts.len() - 1].v;
    if !super::positive(length) || (outside && s0 != s1) {
        return [0.0; 4];
    }
    let (c0, tau0) = tf.eval_located(s0, h0);
    let (c1, tau1) = tf.eval_located(s1, h1);
    linear_segment(length, tint0.apply(c0), tau0, tint1.apply(c1), tau1)
}

/// One piece `(value, colour, extinction)` to `(value, colour, extinction)` with no control
/// point strictly inside: linear there, or zero if it lies outside `[first.v, last.v]` (the
/// end on the range boundary then carries the inside limit, so the midpoint decides).
#[inline]
fn classified_piece(
    tf: &TransferFunction,
    length: f64,
    (s0, c0, tau0): (f64, [f64; 3], f64),
    (s1, c1, tau1): (f64, [f64; 3], f64),
) -> Rgba {
    let pts = tf.points();
    let mid = 0.5 * (s0 + s1);
    let outside = mid < pts[0].v || mid > pts[pts.len() - 1].v;
    if !super::positive(length) || (outside && s0 != s1) {
        return [0.0; 4];
    }
    linear_segment(length, c0, tau0, c1, tau1)
}
