//! The `exact` integrator: the linear closed form on each piece between control points.

use super::linear::linear_segment;
use super::{over, Rgba, SegmentIntegrator};
use crate::transfer::TransferFunction;

/// Splits the segment at every control point strictly between `s_f` and `s_b` and integrates
/// each piece with the linear closed form: exact for a scalar linear along the segment.
#[derive(Debug, Clone, Copy, Default)]
pub struct Exact;

impl SegmentIntegrator for Exact {
    fn segment(&self, tf: &TransferFunction, length: f64, s_front: f64, s_back: f64) -> Rgba {
        if !super::positive(length) {
            return [0.0; 4];
        }
        let mut acc = [0.0; 4];
        let ds = s_back - s_front;
        let (mut t0, mut v0) = (0.0, s_front);
        for v in tf.points_between(s_front, s_back) {
            // The scalar is linear in t: the crossing of value v is at t = l (v - s_f) / (s_b - s_f).
            let t = (length * ((v - s_front) / ds)).clamp(t0, length);
            over(&mut acc, piece(tf, t - t0, v0, v));
            (t0, v0) = (t, v);
        }
        over(&mut acc, piece(tf, length - t0, v0, s_back));
        acc
    }
}

/// One piece with no control point strictly inside: the transfer function is linear on it,
/// or zero if the piece lies outside `[first.v, last.v]` (there the end value on the range
/// boundary is not the limit from inside the piece, so the midpoint decides).
fn piece(tf: &TransferFunction, length: f64, s0: f64, s1: f64) -> Rgba {
    let pts = tf.points();
    let mid = 0.5 * (s0 + s1);
    let outside = mid < pts[0].v || mid > pts[pts.len() - 1].v;
    if !super::positive(length) || (outside && s0 != s1) {
        return [0.0; 4];
    }
    let (c0, tau0) = tf.eval(s0);
    let (c1, tau1) = tf.eval(s1);
    linear_segment(length, c0, tau0, c1, tau1)
}
