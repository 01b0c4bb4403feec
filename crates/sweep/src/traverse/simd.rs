//! The traversal of [`super::scalar`] for the unshaded `exact`, `linear` and `average` integrators,
//! sixteen pixels at a time (a block of 8 x 2) in f32 lanes ([`Lanes`]: AVX-512 or
//! AVX2+FMA when the CPU has them, plain arrays otherwise, the same bits on every one).
//!
//! # What is f64 and why
//!
//! Decided per ray in f64, exactly as the sweep's rasterizer decides them
//! ([`super::rays`]): which planes of each family the ray crosses inside the leaf (the
//! half-open boundary rule, whose outcome must not depend on the engine, or a crossing could
//! be counted in two leaves or none), the first crossing's depth per family, and the ray's
//! position at a reference depth. An f32 grid coordinate of a 1024^3 volume carries only
//! 2^-14 of a cell, so none of this can be f32.
//!
//! In f32, relative to the leaf (coordinates minus `cell_lo`, depths minus the depth
//! `t_ref` of the leaf's centre, so every magnitude is at most a leaf's diagonal): the
//! stepping `t_k = t_0 + k / |d_f|`, the crossing's position, its face and bilinear value,
//! the transfer function and the integral. An error of `e` in a depth changes a segment's
//! optical depth by `tau e`; with leaf-relative depths `e` is about 1e-6 of a cell, and the
//! image agrees with the f64 sweep to about 1e-6 (measured in the tests: 4e-7 on smooth
//! fields, 1.1e-6 across integrators and views, 3e-6 on a linear field, 1.8e-5 with an
//! extinction of 25 per world unit next to a jump in the transfer function).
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
//! error `D^8 / 9! < 5e-11`); thinner lanes use lower degrees with the same bounds
//! ([`thin_weights`]). A lane stops once its pixel's f32 alpha is 1. Extinctions are capped
//! at 1e30 per world unit in the f32 tables (opaque within 1e-30 of a unit either way), so
//! that no optical depth overflows f32.

use super::lanes::{LaneArray, Lanes, Portable, WIDTH};
use super::outline::Outline;
use super::rays::{thin_run, LeafPlanes, Origins};
use super::scalar::TraverseCounts;
use super::Crossings;
use crate::camera::View;
use crate::integrate::thin::COEF;
use crate::integrate::Rgba;
use crate::raster::Rect;
use crate::segments::LeafSamples;
use crate::transfer::TransferFunction;
use glam::DVec3;
use przsweep_octree::layout::GHOST;

/// The end-value integrators the lanes run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneIntegrator {
    /// `linear`: the closed form between the end values.
    Linear,
    /// `exact`: split at the control points crossed.
    Exact,
    /// `average` (Shirley–Tuchman): the mean colour and mean extinction over the segment,
    /// which is the linear closed form with both ends at the means (constant colour and
    /// extinction: `alpha = 1 - exp(-l tau)`, colour `c alpha`).
    Average,
}

/// A transfer function as f32 tables for the lanes: per control point and per interval
/// (start, inverse width, differences, as [`crate::classified::TfTable`]).
#[derive(Debug, Clone)]
pub struct LaneTf {
    tf: TransferFunction,
    n: usize,
    first: f32,
    last: f32,
    /// Per point: v, r, g, b, tau (padded to at least [`WIDTH`] entries).
    points: [Vec<f32>; 5],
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

/// The largest extinction the f32 tables hold (module doc).
const TAU_CAP: f64 = 1e30;

/// One crossing in the lanes: depth, value, colour, extinction, upper index (as f32).
#[derive(Clone, Copy)]
struct Ends<V> {
    t: V,
    s: V,
    rgb: [V; 3],
    tau: V,
    hi: V,
}

/// The transfer-function tables in registers (up to 8 points) or, for longer functions,
/// gathered.
struct TfLanes<'a, V> {
    tf: &'a LaneTf,
    small: bool,
    point_regs: [V; 5],
    interval_regs: [V; 10],
}

impl<'a, V: Lanes> TfLanes<'a, V> {
    #[inline(always)]
    fn new(tf: &'a LaneTf) -> Self {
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
    fn point(&self, k: usize, idx: V) -> V {
        if self.small {
            V::permute8(self.point_regs[k], idx)
        } else {
            // SAFETY: idx in 0..n and the table holds at least n entries.
            unsafe { V::gather(&self.tf.points[k], idx) }
        }
    }

    /// Table `k` of the intervals at `idx` (whole numbers in `0..max(n - 1, 1)`).
    #[inline(always)]
    fn interval(&self, k: usize, idx: V) -> V {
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
    fn classify(&self, t: V, s: V) -> Ends<V> {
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

/// `(w_f, w_b, alpha)` of the linear closed form for `a = tau_f l`, `c = tau_b l` with
/// optical depth `D = (a + c) / 2` at most 1/4, 1/16, 1/64 or 1/256 for `DEG` 7, 5, 4, 3
/// (`w_f` truncated after total degree `DEG`, relative error below `3 D^DEG / (DEG + 1)!`,
/// at most 8e-9) and `alpha` of degree `ADEG` 8, 6, 4, 3 (error `D^ADEG / (ADEG + 1)!`
/// relative, at most 4e-10): module doc.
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
fn zero_v<V: Lanes>() -> V {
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
    /// `D <= 1/256`.
    D256,
    /// `D <= 1/64`.
    D64,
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
        // Mask tests (one compare and move-mask each), not a horizontal maximum.
        let m = mask.select(bound, V::splat(0.0));
        if V::splat(1.0 / 16.0).lt(m).any() {
            Tier::D4
        } else if V::splat(1.0 / 64.0).lt(m).any() {
            Tier::D16
        } else if V::splat(1.0 / 256.0).lt(m).any() {
            Tier::D64
        } else {
            Tier::D256
        }
    }
}

/// The leaf's accumulators of the lanes (premultiplied, the leaf alone) and the alpha
/// in front of the leaf.
struct Acc<V> {
    c: [V; 4],
    front_alpha: V,
}

/// A pixel stops once its alpha reaches this (in f32: exactly opaque, as the sweep's lists
/// stop compositing at alpha 1).
const LANE_OPAQUE: f32 = 1.0;

impl<V: Lanes> Acc<V> {
    /// Lanes whose pixel is not yet opaque.
    #[inline(always)]
    fn alive(&self) -> V {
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
            Tier::D256 => thin_weights::<V, 3, 3>(a, c),
            Tier::D64 => thin_weights::<V, 4, 4>(a, c),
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
fn segment<V: Lanes>(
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
    let ds = b.s.sub(f.s);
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
        let tk = length.mul(pv.sub(f.s).div(ds)).clamp(t0, length);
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

/// Everything a leaf's lanes need.
pub(crate) struct LaneLeaf<'a> {
    /// The view.
    pub view: &'a View,
    /// The leaf's samples.
    pub samples: &'a LeafSamples<'a>,
    /// The transfer function's tables.
    pub tf: &'a LaneTf,
    /// The integrator.
    pub kind: LaneIntegrator,
    /// The crossings kept.
    pub crossings: Crossings,
    /// The pixels to traverse (inside `rect`).
    pub clip: Rect,
    /// The rectangle of `accum`.
    pub rect: Rect,
}

/// Which instruction set runs the lanes. Every one gives the same bits (module doc of
/// [`super::lanes`]): they differ only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LaneIsa {
    /// Plain arrays, any machine.
    Portable,
    /// AVX2 + FMA: the sixteen lanes in two registers.
    Avx2,
    /// AVX-512 F and DQ: the sixteen lanes in one register.
    Avx512,
}

impl LaneIsa {
    /// Every instruction set this CPU runs, slowest first.
    pub(crate) fn available() -> Vec<LaneIsa> {
        let mut v = vec![LaneIsa::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                v.push(LaneIsa::Avx2);
                if std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512dq")
                    && std::is_x86_feature_detected!("avx512bw")
                {
                    v.push(LaneIsa::Avx512);
                }
            }
        }
        v
    }

    /// The fastest available one, unless `PRZSWEEP_LANES` (`portable`, `avx2`, `avx512`)
    /// asks for a slower one (a diagnostic switch for measurements; an unavailable or unknown
    /// name is ignored).
    pub(crate) fn best() -> LaneIsa {
        static BEST: std::sync::OnceLock<LaneIsa> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| {
            let avail = LaneIsa::available();
            let wanted = std::env::var("PRZSWEEP_LANES").ok().and_then(|n| {
                let isa = match n.as_str() {
                    "portable" => LaneIsa::Portable,
                    "avx2" => LaneIsa::Avx2,
                    "avx512" => LaneIsa::Avx512,
                    _ => return None,
                };
                avail.contains(&isa).then_some(isa)
            });
            wanted.unwrap_or(avail[avail.len() - 1])
        })
    }
}

/// The traversal of one leaf in lanes, compositing behind `accum`, on `isa` (which must be
/// one of [`LaneIsa::available`]).
pub(crate) fn traverse_leaf_lanes(
    leaf: &LaneLeaf,
    accum: &mut [Rgba],
    isa: LaneIsa,
) -> TraverseCounts {
    match isa {
        // SAFETY: `isa` is available, so the CPU has the features each function enables.
        #[cfg(target_arch = "x86_64")]
        LaneIsa::Avx2 => unsafe { leaf_avx(leaf, accum) },
        #[cfg(target_arch = "x86_64")]
        LaneIsa::Avx512 => unsafe { leaf_avx512(leaf, accum) },
        _ => leaf_kernel::<Portable>(leaf, accum),
    }
}

/// [`leaf_kernel`] compiled for AVX2+FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn leaf_avx(leaf: &LaneLeaf, accum: &mut [Rgba]) -> TraverseCounts {
    leaf_kernel::<super::lanes::Avx>(leaf, accum)
}

/// [`leaf_kernel`] compiled for AVX-512 ([`LaneIsa::Avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512dq,avx512bw")]
unsafe fn leaf_avx512(leaf: &LaneLeaf, accum: &mut [Rgba]) -> TraverseCounts {
    leaf_kernel::<super::lanes::Avx512>(leaf, accum)
}

/// Per-lane f64 set-up of a block's rays (module doc: what must be exact).
struct RaySetup {
    /// Ray position at `t_ref` minus `cell_lo`, per axis.
    q: [LaneArray; 3],
    /// Per axis family: depth of the first crossing minus `t_ref`.
    t0: [LaneArray; 3],
    /// Per axis family: the first crossing's plane minus `cell_lo`.
    c0: [LaneArray; 3],
    /// Per axis family: number of crossings.
    n: [LaneArray; 3],
    /// Alpha already in front (from `accum`).
    front_alpha: LaneArray,
}

#[inline(always)]
fn leaf_kernel<V: Lanes>(leaf: &LaneLeaf, accum: &mut [Rgba]) -> TraverseCounts {
    let LaneLeaf {
        view,
        samples,
        tf,
        kind,
        crossings,
        clip,
        rect,
    } = *leaf;
    let l = samples.leaf();
    let planes = LeafPlanes::new(view, l, crossings);
    let lo = DVec3::from_array(planes.lo);
    let centre = (lo + DVec3::from_array(planes.hi)) * 0.5;
    let t_ref = view.to_screen(centre).z;
    let d = view.ray_dir_grid;
    let pd = samples.padded_dims();
    let data = samples.data();
    let mut ncell = [0.0f32; 3];
    let mut dv = [zero_v::<V>(); 3];
    let mut hi_cell = [zero_v::<V>(); 3];
    for a in 0..3 {
        ncell[a] = (l.cell_hi[a] - l.cell_lo[a]) as f32;
        dv[a] = V::splat(d[a] as f32);
        hi_cell[a] = V::splat((ncell[a] - 1.0).max(0.0));
    }
    let tfl = TfLanes::<V>::new(tf);
    let zero = V::splat(0.0);
    let inf = V::splat(f32::INFINITY);
    let g = V::splat(GHOST as f32);
    let (sx, sy) = (V::splat(pd[0] as f32), V::splat((pd[0] * pd[1]) as f32));
    let py_dim = V::splat(pd[1] as f32);
    // Per axis family: depth step and plane step between kept planes (0 for edge-on axes).
    let mut step = [zero; 3];
    let mut sgn = [zero; 3];
    for fam in &planes.families {
        let stride = fam.stride as f64;
        step[fam.f] = V::splat((fam.inv.abs() * stride) as f32);
        sgn[fam.f] = V::splat(if fam.inv > 0.0 { stride } else { -stride } as f32);
    }
    let mut counts = TraverseCounts::default();
    let w = rect.width() as usize;
    let outline = Outline::new(view, l);
    for y0 in (clip.y0..clip.y1).step_by(BLOCK_H) {
        // Blocks wholly outside the leaf's outline on these rows set up no rays.
        let rows = Rect {
            y0,
            y1: (y0 + BLOCK_H as u32).min(clip.y1),
            ..clip
        };
        let (xa, xb) = outline.columns(rows);
        for x0 in (clip.x0..clip.x1).step_by(BLOCK_W) {
            if x0 + BLOCK_W as u32 <= xa || xb <= x0 {
                continue;
            }
            let block = Block::new(clip, rect, w, x0, y0);
            let front_alpha =
                std::array::from_fn(|j| block.index[j].map_or(1.0, |i| accum[i][3] as f32));
            // Opaque lanes take nothing more (Acc::alive): a block of them needs no rays.
            if front_alpha.iter().all(|&a| a >= LANE_OPAQUE) {
                continue;
            }
            let (setup, any) = set_up_rays(&planes, view, lo, t_ref, &block, front_alpha);
            if any {
                counts += chunk::<V>(
                    &setup,
                    &tfl,
                    kind,
                    data,
                    ChunkConsts {
                        step,
                        sgn,
                        dv,
                        hi_cell,
                        g,
                        sx,
                        sy,
                        py_dim,
                        inf,
                    },
                    &block,
                    accum,
                );
            }
        }
    }
    counts
}

/// Columns of a block of pixels traversed together: lane `j` is pixel
/// `(x0 + j % BLOCK_W, y0 + j / BLOCK_W)`. Two rows of eight rather than one of sixteen,
/// so that the lanes' rays stay close and need similar numbers of steps.
const BLOCK_W: usize = 8;

/// Rows of a block.
const BLOCK_H: usize = WIDTH / BLOCK_W;

/// The pixels of one block's lanes.
struct Block {
    /// Per lane: the pixel (a lane past the clip rectangle repeats its nearest pixel).
    pixel: [(u32, u32); WIDTH],
    /// Per lane: the pixel's index in `accum`, None past the clip rectangle.
    index: [Option<usize>; WIDTH],
}

impl Block {
    /// The block at `(x0, y0)` inside `clip`, indexed in `rect` (width `w`).
    #[inline(always)]
    fn new(clip: Rect, rect: Rect, w: usize, x0: u32, y0: u32) -> Block {
        let mut pixel = [(0, 0); WIDTH];
        let mut index = [None; WIDTH];
        for j in 0..WIDTH {
            let (x, y) = (x0 + (j % BLOCK_W) as u32, y0 + (j / BLOCK_W) as u32);
            pixel[j] = (x.min(clip.x1 - 1), y.min(clip.y1 - 1));
            if x < clip.x1 && y < clip.y1 {
                index[j] = Some((y - rect.y0) as usize * w + (x - rect.x0) as usize);
            }
        }
        Block { pixel, index }
    }
}

/// The f64 set-up of the rays of a block's lanes (module doc: what must be exact), and
/// whether any of them crosses a plane of the leaf. Lanes past the clip rectangle and rays
/// that miss the leaf get no crossings. All lanes at once in f64 lanes
/// ([`LeafPlanes::runs_lanes`]); the numbers are those of the scalar formulas, ray by ray.
#[inline(always)]
fn set_up_rays(
    planes: &LeafPlanes,
    view: &View,
    lo: DVec3,
    t_ref: f64,
    block: &Block,
    front_alpha: LaneArray,
) -> (RaySetup, bool) {
    let mut setup = RaySetup {
        q: [[0.0; WIDTH]; 3],
        t0: [[0.0; WIDTH]; 3],
        c0: [[0.0; WIDTH]; 3],
        n: [[0.0; WIDTH]; 3],
        front_alpha,
    };
    let dir = view.ray_dir_grid;
    let mut o: Origins = [[0.0; WIDTH]; 3];
    let mut hit = [false; WIDTH];
    for j in 0..WIDTH {
        let (oj, _) = view.grid_ray(block.pixel[j].0, block.pixel[j].1);
        for a in 0..3 {
            o[a][j] = oj[a];
        }
        hit[j] = block.index[j].is_some() && planes.in_edge_on_slabs(oj);
    }
    let miss = planes.misses_lanes(&o);
    for j in 0..WIDTH {
        hit[j] &= !miss[j];
    }
    if !hit.contains(&true) {
        return (setup, false);
    }
    for a in 0..3 {
        for j in 0..WIDTH {
            // (o - lo) + dir t_ref, as the scalar DVec3 expression.
            setup.q[a][j] = if hit[j] {
                ((o[a][j] - lo[a]) + dir[a] * t_ref) as f32
            } else {
                0.0
            };
        }
    }
    let mut any = false;
    for fam in &planes.families {
        let (first, end) = planes.runs_lanes(fam, &o, dir);
        let cell_lo = planes.lo[fam.f];
        let stride = fam.stride as f64;
        for j in 0..WIDTH {
            // The first kept crossing in depth order (the lowest plane when d_f > 0).
            let (c, len) = thin_run(first[j], end[j], cell_lo, stride, fam.inv > 0.0);
            let len = if hit[j] { len } else { 0.0 };
            // plane_crossing's t = (c - o_f) / d_f.
            let t = (c - o[fam.f][j]) * fam.inv;
            let keep = len > 0.0;
            setup.t0[fam.f][j] = if keep { (t - t_ref) as f32 } else { 0.0 };
            setup.c0[fam.f][j] = if keep { (c - cell_lo) as f32 } else { 0.0 };
            setup.n[fam.f][j] = len as f32;
            any |= keep;
        }
    }
    (setup, any)
}

/// Per-leaf constants of [`chunk`].
#[derive(Clone, Copy)]
struct ChunkConsts<V> {
    step: [V; 3],
    sgn: [V; 3],
    dv: [V; 3],
    hi_cell: [V; 3],
    g: V,
    sx: V,
    sy: V,
    py_dim: V,
    inf: V,
}

/// A block's rays through the leaf: the merged crossings (DDA over the three families), each
/// face value, and the segments between consecutive crossings.
#[inline(always)]
fn chunk<V: Lanes>(
    setup: &RaySetup,
    tfl: &TfLanes<V>,
    kind: LaneIntegrator,
    data: &[f32],
    k: ChunkConsts<V>,
    block: &Block,
    accum: &mut [Rgba],
) -> TraverseCounts {
    let zero = V::splat(0.0);
    let one = V::splat(1.0);
    let (mut q, mut t0, mut c0, mut n) = ([zero; 3], [zero; 3], [zero; 3], [zero; 3]);
    for a in 0..3 {
        q[a] = V::from_array(setup.q[a]);
        t0[a] = V::from_array(setup.t0[a]);
        c0[a] = V::from_array(setup.c0[a]);
        n[a] = V::from_array(setup.n[a]);
    }
    let mut kk = [zero; 3];
    let mut acc = Acc {
        c: [zero; 4],
        front_alpha: V::from_array(setup.front_alpha),
    };
    let mut prev = Ends {
        t: zero,
        s: zero,
        rgb: [zero; 3],
        tau: zero,
        hi: zero,
    };
    // A lane that is not live at a step (done or opaque) never is again, so every live lane
    // after the first step has a previous crossing.
    let mut first_step = true;
    let mut counts = TraverseCounts::default();
    loop {
        let mut tn = [zero; 3];
        for f in 0..3 {
            tn[f] = kk[f].lt(n[f]).select(kk[f].fma(k.step[f], t0[f]), k.inf);
        }
        let t = tn[0].min(tn[1].min(tn[2]));
        let live = t.lt(k.inf).and(acc.alive());
        let bits = live.bits();
        if bits == 0 {
            break;
        }
        let m0 = live.and(tn[0].eq(t));
        let m1 = live.and(tn[1].eq(t)).and(m0.andnot(V::all_set()));
        let m2 = live.and(m0.or(m1).andnot(V::all_set()));
        let m = [m0, m1, m2];
        // The crossing's plane (leaf-relative, exact) and position.
        // The face's corner: the plane along the normal, the cell (clamped into the leaf)
        // along the spanning axes; the crossing's offsets in that cell.
        let (mut cell, mut frac) = ([zero; 3], [zero; 3]);
        for a in 0..3 {
            let c_rel = kk[a].fma(k.sgn[a], c0[a]);
            kk[a] = m[a].select(kk[a].add(one), kk[a]);
            let pos = t.fma(k.dv[a], q[a]);
            cell[a] = m[a].select(c_rel, pos.floor().clamp(zero, k.hi_cell[a]));
            frac[a] = pos.sub(cell[a]);
        }
        let u = m0.select(frac[1], frac[0]);
        let v = m2.select(frac[1], frac[2]);
        let base = cell[2]
            .add(k.g)
            .fma(k.py_dim, cell[1].add(k.g))
            .fma(k.sx, cell[0].add(k.g));
        let base = live.select(base, zero);
        let sa = m0.select(k.sx, one);
        let sb = m2.select(k.sx, k.sy);
        // SAFETY: live lanes address owned vertices of the leaf (the corner in 0..=n - 1 along
        // the spanning axes, the plane in 0..=n along the normal, plus the ghost layer), the
        // others the first samples; all inside the padded block.
        let (s00, s10, s01, s11) = unsafe {
            (
                V::gather(data, base),
                V::gather(data, base.add(sa)),
                V::gather(data, base.add(sb)),
                V::gather(data, base.add(sa).add(sb)),
            )
        };
        let lo_s = s00.min(s10).min(s01.min(s11));
        let hi_s = s00.max(s10).max(s01.max(s11));
        let a_edge = s10.sub(s00).fma(u, s00);
        let b_edge = s11.sub(s01).fma(u, s01);
        let value = b_edge.sub(a_edge).fma(v, a_edge).clamp(lo_s, hi_s);
        let cur = tfl.classify(t, value);
        counts.crossings += u64::from(bits.count_ones());
        if !first_step {
            counts.segments += u64::from(bits.count_ones());
            segment(tfl, kind, live, &prev, &cur, &mut acc);
        }
        prev = cur;
        first_step = false;
    }
    let mut c = [[0.0f32; WIDTH]; 4];
    for (dst, lanes) in c.iter_mut().zip(&acc.c) {
        *dst = lanes.to_array();
    }
    for (j, index) in block.index.iter().enumerate() {
        let Some(i) = *index else { continue };
        let px = &mut accum[i];
        let t = 1.0 - px[3];
        for ch in 0..4 {
            px[ch] += t * f64::from(c[ch][j]);
        }
    }
    counts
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
