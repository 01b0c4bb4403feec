//! The emission-absorption integral of the lanes of [`super::simd`]: a segment between two
//! classified crossings in sixteen lanes at once (split at control points for `exact`, the
//! means for `average`), each linear piece by the truncated thin-segment polynomial, and the
//! front-to-back accumulation of a block's pixels.
//!
//! # The integral in f32
//!
//! Per segment, as [`crate::classified`] does in f64: split at every control point between
//! the end values (`exact`; masked, lanes with fewer pieces idle), and on each piece the
//! linear closed form. Its weights come from the thin-segment polynomial of
//! [`crate::integrate::thin`], truncated for f32: degree 5 when every lane's optical depth
//! `D <= 1/16` (relative error `3 D^5 / 6! < 5e-9`), degree 7 otherwise, where a thick
//! piece (`D > 1/4`) is first cut into `m = ceil(4 l tau_max)` equal sub-pieces, each with
//! `D <= 1/4` (error `3 D^7 / 8! < 5e-9`), composited front to back: the emission-absorption
//! integral of a piece is the composite of its sub-pieces' integrals, and `tau` and the colour
//! stay linear on each. `alpha = 1 - exp(-D)` is its Taylor polynomial of degree 8 (relative
//! error `D^8 / 9! < 5e-11`). Only these two truncations: lower degrees for thinner pieces
//! (down to `D <= 1/256`) would make the choice, taken per step for all sixteen lanes, change
//! from step to step, and the mispredicted branch costs more than the few multiply-adds it
//! saves. A lane stops once its pixel's f32 alpha is 1. Extinctions are capped at 1e30 per
//! world unit in the f32 tables (opaque within 1e-30 of a unit either way), so that no optical
//! depth overflows f32.

use super::lane_tf::{Ends, TfLanes};
#[cfg(test)]
use super::lanes::Portable;
use super::lanes::{LaneArray, Lanes};
use super::simd::LaneIntegrator;
use crate::integrate::thin::COEF;

/// `(w_f, w_b, alpha)` of the linear closed form for `a = tau_f l`, `c = tau_b l` with
/// optical depth `D = (a + c) / 2` at most 1/4 or 1/16 for `DEG` 7 or 5 (`w_f` truncated
/// after total degree `DEG`, relative error below `3 D^DEG / (DEG + 1)!`, at most 5e-9) and
/// `alpha` of degree `ADEG` 8 or 6 (error `D^ADEG / (ADEG + 1)!` relative, at most 4e-10):
/// module doc.
#[inline(always)]
fn thin_weights<V: Lanes, const DEG: usize, const ADEG: usize>(a: V, c: V) -> (V, V, V) {
    let mut w_f = V::splat(0.0);
    let mut j = DEG + 1;
    while j > 0 {
        j -= 1;
        let row = &COEF[j];
        let mut p = V::splat(0.0);
        let mut i = DEG - j + 1;
        while i > 0 {
            i -= 1;
            p = p.fma(a, V::splat(row[i] as f32));
        }
        w_f = w_f.fma(c, p);
    }
    // alpha = sum_{k>=1} (-1)^(k+1) D^k / k!, Horner, degree ADEG.
    let d = a.add(c).mul(V::splat(0.5));
    let mut alpha = V::splat(0.0);
    let mut k = ADEG;
    while k >= 1 {
        let sign = if k % 2 == 1 { 1.0 } else { -1.0 };
        alpha = alpha.fma(d, V::splat((sign * RECIP_FACT[k]) as f32));
        k -= 1;
    }
    alpha = alpha.mul(d);
    let w_f = w_f.clamp(V::splat(0.0), alpha);
    (w_f, alpha.sub(w_f), alpha)
}

/// `x0 + (x1 - x0) w`.
#[inline(always)]
fn lerp<V: Lanes>(x0: V, x1: V, w: V) -> V {
    x1.sub(x0).fma(w, x0)
}

/// The largest lane.
#[inline(always)]
fn hmax(a: LaneArray) -> f32 {
    let mut m = a[0];
    for &x in &a[1..] {
        m = if x > m { x } else { m };
    }
    m
}

/// Zero lanes.
#[inline(always)]
pub(super) fn zero_v<V: Lanes>() -> V {
    V::splat(0.0)
}

/// `1 / k!` (the Taylor coefficients of `1 - exp(-D)`).
const RECIP_FACT: [f64; 9] = {
    let mut r = [1.0; 9];
    let mut k = 1;
    while k < 9 {
        r[k] = r[k - 1] / k as f64;
        k += 1;
    }
    r
};

/// Which truncation of [`thin_weights`] serves every lane: a bound on the optical depth.
#[derive(Clone, Copy)]
enum Tier {
    /// `D <= 1/16`.
    D16,
    /// `D <= 1/4`.
    D4,
}

impl Tier {
    /// The tier of the largest `bound` (at least the optical depth) among the lanes of
    /// `mask` (all at most 1/4).
    #[inline(always)]
    fn of<V: Lanes>(mask: V, bound: V) -> Tier {
        // A mask test (one compare and move-mask), not a horizontal maximum.
        if mask.and(V::splat(1.0 / 16.0).lt(bound)).any() {
            Tier::D4
        } else {
            Tier::D16
        }
    }
}

/// The leaf's accumulators of the lanes (premultiplied, the leaf alone) and the alpha
/// in front of the leaf.
pub(super) struct Acc<V> {
    pub c: [V; 4],
    pub front_alpha: V,
}

/// A pixel stops once its alpha reaches this (in f32: exactly opaque, as the sweep's lists
/// stop compositing at alpha 1).
pub(super) const LANE_OPAQUE: f32 = 1.0;

impl<V: Lanes> Acc<V> {
    /// Lanes whose pixel is not yet opaque.
    #[inline(always)]
    pub fn alive(&self) -> V {
        let one = V::splat(1.0);
        let total = one.sub(self.front_alpha).fma(self.c[3], self.front_alpha);
        total.lt(V::splat(LANE_OPAQUE))
    }

    /// Composites the linear piece of length `l` from `(rgb0, tau0)` to `(rgb1, tau1)` in the
    /// lanes of `mask`, cut into sub-pieces of optical depth at most 1/4.
    #[inline(always)]
    fn piece(&mut self, mask: V, l: V, e0: ([V; 3], V), e1: ([V; 3], V)) {
        let one = V::splat(1.0);
        let zero = V::splat(0.0);
        let tau_max = e0.1.max(e1.1);
        let depth = l.mul(tau_max);
        if mask.and(V::splat(0.25).lt(depth)).bits() == 0 {
            // The common case: every lane's piece is thin enough to be one sub-piece.
            let sub = mask.and(self.alive());
            if sub.any() {
                let tier = Tier::of(mask, depth);
                self.composite(sub, tier, (e0.1.mul(l), e1.1.mul(l)), &e0.0, &e1.0);
            }
            return;
        }
        let m = mask.select(depth.mul(V::splat(4.0)).ceil().max(one), one);
        let m_max = hmax(m.to_array());
        let inv_m = one.div(m);
        // Every sub-piece has D <= l tau_max / m.
        let tier = Tier::of(mask, depth.mul(inv_m));
        let ls = l.mul(inv_m);
        let mut j = 0.0f32;
        while j < m_max {
            let jv = V::splat(j);
            let sub = mask.and(jv.lt(m)).and(self.alive());
            if !sub.any() {
                break;
            }
            let j1 = jv.add(one);
            let (w0, w1) = (jv.mul(inv_m), j1.eq(m).select(one, j1.mul(inv_m)));
            let (ta, tb) = (lerp::<V>(e0.1, e1.1, w0), lerp::<V>(e0.1, e1.1, w1));
            let mut ca = [zero; 3];
            let mut cb = [zero; 3];
            for i in 0..3 {
                ca[i] = lerp::<V>(e0.0[i], e1.0[i], w0);
                cb[i] = lerp::<V>(e0.0[i], e1.0[i], w1);
            }
            self.composite(sub, tier, (ta.mul(ls), tb.mul(ls)), &ca, &cb);
            j += 1.0;
        }
    }

    /// Composites, in the lanes of `sub`, the linear piece with optical sizes
    /// `(a, c) = (tau_f l, tau_b l)` and end colours `ca`, `cb` (`tier`: a bound on `D`).
    #[inline(always)]
    fn composite(&mut self, sub: V, tier: Tier, (a, c): (V, V), ca: &[V; 3], cb: &[V; 3]) {
        let one = V::splat(1.0);
        let zero = V::splat(0.0);
        let (w_f, w_b, alpha) = match tier {
            Tier::D16 => thin_weights::<V, 5, 6>(a, c),
            Tier::D4 => thin_weights::<V, 7, 8>(a, c),
        };
        let t = one.sub(self.c[3]);
        for i in 0..3 {
            let li = w_f.fma(ca[i], w_b.mul(cb[i])).clamp(zero, alpha);
            self.c[i] = sub.select(t.fma(li, self.c[i]), self.c[i]);
        }
        self.c[3] = sub.select(t.fma(alpha, self.c[3]), self.c[3]);
    }
}

/// The segment from `f` to `b` in the lanes of `mask` (classified ends), as
/// [`crate::classified::ClassifiedSegments`] with [`crate::integrate::Exact`] or
/// [`crate::integrate::Linear`].
#[inline(always)]
pub(super) fn segment<V: Lanes>(
    tfl: &TfLanes<V>,
    kind: LaneIntegrator,
    mask: V,
    f: &Ends<V>,
    b: &Ends<V>,
    acc: &mut Acc<V>,
) {
    let zero = V::splat(0.0);
    let one = V::splat(1.0);
    let length = b.t.sub(f.t);
    let empty = f.tau.eq(zero).and(b.tau.eq(zero)).and(f.hi.eq(b.hi));
    let need = mask.and(zero.lt(length)).and(empty.andnot(V::all_set()));
    if !need.any() {
        return;
    }
    if kind == LaneIntegrator::Linear {
        acc.piece(need, length, (f.rgb, f.tau), (b.rgb, b.tau));
        return;
    }
    if kind == LaneIntegrator::Average {
        let half = V::splat(0.5);
        let rgb = [0, 1, 2].map(|i| f.rgb[i].add(b.rgb[i]).mul(half));
        let tau = f.tau.add(b.tau).mul(half);
        acc.piece(need, length, (rgb, tau), (rgb, tau));
        return;
    }
    // The control points strictly between the ends: start..end (integrate/exact.rs).
    let n = tfl.tf.n;
    let forward = f.s.le(b.s);
    let top = forward.select(b.s, f.s);
    let start = forward.select(f.hi, b.hi);
    let h_top = forward.select(b.hi, f.hi);
    let top_idx = h_top.sub(one).max(zero);
    let on_top = zero.lt(h_top).and(tfl.point(0, top_idx).eq(top));
    let end = h_top.sub(on_top.select(one, zero));
    let splits = need.select(end.sub(start).max(zero), zero);
    let (first, last) = (V::splat(tfl.tf.first), V::splat(tfl.tf.last));
    if zero.lt(splits).bits() == 0 {
        // No control point between the ends in any lane: one piece (empty if it lies
        // outside the function's range).
        let mid = f.s.add(b.s).mul(V::splat(0.5));
        let outside = mid.lt(first).or(last.lt(mid)).and(f.s.ne(b.s));
        let live = need.and(outside.andnot(V::all_set()));
        if live.any() {
            acc.piece(live, length, (f.rgb, f.tau), (b.rgb, b.tau));
        }
        return;
    }
    let max_splits = hmax(splits.to_array());
    // Depth per unit of scalar along the segment (one division per segment, not per piece):
    // the control point `p` lies at depth `(p - s_f) length / (s_b - s_f)`.
    let rate = length.div(b.s.sub(f.s));
    let mut t0 = zero;
    let mut e0 = (f.s, f.rgb, f.tau);
    let mut i = 0.0f32;
    while i <= max_splits {
        let iv = V::splat(i);
        let active = need.and(iv.le(splits));
        let is_last = iv.eq(splits);
        let k = forward
            .select(start.add(iv), end.sub(one).sub(iv))
            .clamp(zero, V::splat((n - 1) as f32));
        let pv = tfl.point(0, k);
        let tk = pv.sub(f.s).mul(rate).clamp(t0, length);
        let t1 = is_last.select(length, tk);
        let s1 = is_last.select(b.s, pv);
        let rgb1 = [
            is_last.select(b.rgb[0], tfl.point(1, k)),
            is_last.select(b.rgb[1], tfl.point(2, k)),
            is_last.select(b.rgb[2], tfl.point(3, k)),
        ];
        let tau1 = is_last.select(b.tau, tfl.point(4, k));
        let l = t1.sub(t0);
        // A piece outside [first, last] (its end on the boundary carries the inside limit)
        // is empty: the midpoint decides (classified.rs, piece).
        let mid = e0.0.add(s1).mul(V::splat(0.5));
        let outside = mid.lt(first).or(last.lt(mid)).and(e0.0.ne(s1));
        let live = active.and(zero.lt(l)).and(outside.andnot(V::all_set()));
        if live.any() {
            acc.piece(live, l, (e0.1, e0.2), (rgb1, tau1));
        }
        t0 = active.select(t1, t0);
        e0 = (
            active.select(s1, e0.0),
            [
                active.select(rgb1[0], e0.1[0]),
                active.select(rgb1[1], e0.1[1]),
                active.select(rgb1[2], e0.1[2]),
            ],
            active.select(tau1, e0.2),
        );
        i += 1.0;
    }
}

/// One linear piece per lane through [`Acc::piece`] (front alpha 0): its RGBA per lane.
#[cfg(test)]
pub(crate) fn piece_for_tests(
    l: Portable,
    tau0: Portable,
    tau1: Portable,
    c0: [f32; 3],
    c1: [f32; 3],
) -> [LaneArray; 4] {
    let mut acc = Acc {
        c: [Portable::splat(0.0); 4],
        front_alpha: Portable::splat(0.0),
    };
    let rgb = |c: [f32; 3]| c.map(Portable::splat);
    acc.piece(Portable::all_set(), l, (rgb(c0), tau0), (rgb(c1), tau1));
    acc.c.map(Portable::to_array)
}
