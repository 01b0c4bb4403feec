//! The `exact` integrator: the linear closed form on each piece between control points.

use super::linear::linear_segment;
use super::{clamp_between, over, Rgba, SegmentIntegrator, Tint, Untinted};
use crate::transfer::TransferFunction;

/// Splits the segment at every control point strictly between `s_f` and `s_b` and integrates
/// each piece with the linear closed form: exact for a scalar linear along the segment.
#[derive(Debug, Clone, Copy, Default)]
pub struct Exact;

impl SegmentIntegrator for Exact {
    fn segment(&self, tf: &TransferFunction, length: f64, s_front: f64, s_back: f64) -> Rgba {
        exact_tinted(tf, length, (s_front, Untinted), (s_back, Untinted))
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
    let pts = tf.points();
    // Each end located once; the control points strictly between the ends are the
    // indices start..end (those of TransferFunction::points_between).
    let (h_f, h_b) = (tf.upper_index(s_front), tf.upper_index(s_back));
    let (hi, h_lo, h_hi) = if s_front <= s_back {
        (s_back, h_f, h_b)
    } else {
        (s_front, h_b, h_f)
    };
    let start = h_lo;
    let end = h_hi - usize::from(h_hi > 0 && pts[h_hi - 1].v == hi);
    if end <= start {
        return piece(tf, length, (s_front, h_f, tint_f), (s_back, h_b, tint_b));
    }
    let mut acc = [0.0; 4];
    let ds = s_back - s_front;
    let (mut t0, mut v0, mut h0, mut tint0) = (0.0, s_front, h_f, tint_f);
    let forward = s_front <= s_back;
    for i in 0..end - start {
        let k = if forward { start + i } else { end - 1 - i };
        let v = pts[k].v;
        // The scalar is linear in t: the crossing of value v is at t = l (v - s_f) / (s_b - s_f).
        let t = clamp_between(length * ((v - s_front) / ds), t0, length);
        let tint = T::lerp(tint_f, tint_b, t / length);
        over(
            &mut acc,
            piece(tf, t - t0, (v0, h0, tint0), (v, k + 1, tint)),
        );
        (t0, v0, h0, tint0) = (t, v, k + 1, tint);
    }
    over(
        &mut acc,
        piece(tf, length - t0, (v0, h0, tint0), (s_back, h_b, tint_b)),
    );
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
