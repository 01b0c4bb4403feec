//! Which planes of one leaf a pixel's ray crosses inside the leaf, decided exactly in f64
//! with the boundary rule of [`crate::lattice`] (the same arithmetic as the sweep's
//! rasterizer, so that both engines keep the same crossings).
//!
//! For a family `f` (planes `g_f = c`, `c` in the leaf's vertex range `[lo_f, hi_f]`) the
//! crossing with plane `c` is kept when its in-plane coordinates
//! `g_a(c) = o_a + ((c - o_f) / d_f) d_a` ([`crate::lattice::plane_crossing`]) fall in the
//! leaf's cell range `[lo_a, hi_a]`, closed because the ray moves along `a` (an axis it runs
//! inside, `d_a = 0`, is decided once by the half-open [`crate::lattice::in_slab`]), and
//! likewise for `b`. Every floating-point
//! operation in that formula is correctly rounded and so monotone in its argument, hence the
//! computed `g_a(c)` is monotone in `c` and the planes kept are one run of consecutive `c`:
//! an estimate from the real-valued solution, corrected by evaluating the exact formula at
//! the run's ends, finds it in O(1) evaluations.

use super::lanes::WIDTH;
use super::Crossings;
use crate::camera::View;
use crate::sweep::face_axes;
use glam::DVec3;
use przsweep_octree::layout::Leaf;

/// One plane family of a leaf under a view.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Family {
    /// The normal axis.
    pub f: usize,
    /// The spanning axes `(a, b)`, `a < b`.
    pub a: usize,
    /// Second spanning axis.
    pub b: usize,
    /// `1 / d_f`.
    pub inv: f64,
    /// `1 / (inv d_a)` and `1 / (inv d_b)` (0 when the component is zero): turn an in-plane
    /// coordinate into an estimate of the plane index.
    est: [f64; 2],
    /// How far (in planes) an estimate must be from a whole number for its rounding to be
    /// the exact answer without evaluating `g` ([`Axis::estimate`]).
    sure: [f64; 2],
    /// The step between the planes kept ([`super::Crossings::stride`]): 1, or the leaf's
    /// width along `f` when only its boundary planes are kept.
    pub stride: i64,
}

/// A leaf's planes and cell ranges under a view.
#[derive(Debug, Clone)]
pub(crate) struct LeafPlanes {
    /// `cell_lo` as f64.
    pub lo: [f64; 3],
    /// `cell_hi` as f64.
    pub hi: [f64; 3],
    /// The non-edge-on families (at most 3).
    pub families: Vec<Family>,
    /// The edge-on axes (direction component exactly zero).
    pub edge_on: Vec<usize>,
}

/// The run of planes `c` in `first..end` of one family whose crossings the leaf keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Run {
    /// First plane index kept (volume coordinates).
    pub first: i64,
    /// One past the last.
    pub end: i64,
}

impl Run {
    /// Number of crossings.
    #[cfg(test)]
    pub fn len(&self) -> i64 {
        (self.end - self.first).max(0)
    }
}

/// The planes of the run `first..end` of a family whose planes are kept every `stride`
/// counting from the leaf's lower plane `lo`: the first one in depth order (the lowest when
/// `increasing`, else the highest) and how many there are. With `stride == 1`, the run itself.
#[inline(always)]
pub(crate) fn thin_run(first: f64, end: f64, lo: f64, stride: f64, increasing: bool) -> (f64, f64) {
    if stride == 1.0 {
        let len = (end - first).max(0.0);
        return (if increasing { first } else { end - 1.0 }, len);
    }
    // The kept planes lo + m stride inside [first, end): m from ceil((first - lo) / stride)
    // to floor((end - 1 - lo) / stride) (whole numbers, exact in f64).
    let m0 = ((first - lo) / stride).ceil();
    let m1 = ((end - 1.0 - lo) / stride).floor();
    let len = (m1 - m0 + 1.0).max(0.0);
    let m = if increasing { m0 } else { m1 };
    (lo + m * stride, len)
}

/// [`thin_run`] for [`WIDTH`] rays: per lane the first kept plane and the count. The branch
/// on the stride is taken once, outside the loop, so that the loop of the usual stride 1
/// (every plane kept) has no branch and runs in vector registers.
#[inline(always)]
pub(crate) fn thin_runs_lanes(
    first: &[f64; WIDTH],
    end: &[f64; WIDTH],
    lo: f64,
    stride: f64,
    increasing: bool,
) -> ([f64; WIDTH], [f64; WIDTH]) {
    let (mut c, mut len) = ([0.0; WIDTH], [0.0; WIDTH]);
    if stride == 1.0 {
        for j in 0..WIDTH {
            (c[j], len[j]) = thin_run(first[j], end[j], lo, 1.0, increasing);
        }
    } else {
        for j in 0..WIDTH {
            (c[j], len[j]) = thin_run(first[j], end[j], lo, stride, increasing);
        }
    }
    (c, len)
}

impl LeafPlanes {
    /// The planes of `leaf` under `view` whose crossings `crossings` keeps.
    pub fn new(view: &View, leaf: &Leaf, crossings: Crossings) -> LeafPlanes {
        let d = view.ray_dir_grid;
        // A bound on the magnitudes in g(c): the leaf's coordinates and the rays' origins
        // (affine in the pixel, so largest at an image corner).
        let mut scale = leaf
            .cell_hi
            .iter()
            .fold(0.0f64, |m, &c| m.max(f64::from(c)));
        for (px, py) in [
            (0, 0),
            (view.width, 0),
            (0, view.height),
            (view.width, view.height),
        ] {
            scale = scale.max(view.grid_ray(px, py).0.abs().max_element());
        }
        let scale = 4.0 * (2.0 + scale);
        let strides = crossings.strides(leaf);
        let mut families = Vec::new();
        let mut edge_on = Vec::new();
        for f in 0..3 {
            if view.edge_on(f) {
                edge_on.push(f);
                continue;
            }
            let (a, b) = face_axes(f);
            let inv = 1.0 / d[f];
            let e = |x: usize| if d[x] == 0.0 { 0.0 } else { 1.0 / (inv * d[x]) };
            let (ea, eb) = (e(a), e(b));
            families.push(Family {
                f,
                a,
                b,
                inv,
                est: [ea, eb],
                sure: [ea, eb].map(|e| SURE_REL * scale * (1.0 + e.abs())),
                stride: strides[f],
            });
        }
        LeafPlanes {
            lo: leaf.cell_lo.map(f64::from),
            hi: leaf.cell_hi.map(f64::from),
            families,
            edge_on,
        }
    }

    /// Whether the ray with origin `o` lies inside the leaf's half-open slabs along every
    /// edge-on axis ([`crate::lattice::in_slab`]).
    #[inline]
    pub fn in_edge_on_slabs(&self, o: DVec3) -> bool {
        self.edge_on
            .iter()
            .all(|&a| crate::lattice::in_slab(self.lo[a], self.hi[a], o[a]))
    }

    /// Whether the ray from `o` certainly misses the leaf's box widened by 1e-6 grid units
    /// (slab test): then no crossing can be kept, whatever the rounding (far below 1e-6).
    #[inline]
    pub fn misses(&self, o: DVec3) -> bool {
        const MARGIN: f64 = 1e-6;
        let o = o.to_array();
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for fam in &self.families {
            let a = fam.f;
            let u = (self.lo[a] - MARGIN - o[a]) * fam.inv;
            let v = (self.hi[a] + MARGIN - o[a]) * fam.inv;
            let (near, far) = if u < v { (u, v) } else { (v, u) };
            t0 = t0.max(near);
            t1 = t1.min(far);
        }
        t1 < t0
    }

    /// The planes of `fam` whose crossings with the ray `o + t d` the leaf keeps.
    #[inline]
    pub fn run(&self, fam: &Family, o: DVec3, d: DVec3) -> Run {
        let (o, d) = (o.to_array(), d.to_array());
        let (l, h1) = (self.lo[fam.f] as i64, self.hi[fam.f] as i64 + 1);
        let mut first = l;
        let mut end = h1;
        let of = o[fam.f];
        for (k, x) in [fam.a, fam.b].into_iter().enumerate() {
            let (lo, hi, ox, dx) = (self.lo[x], self.hi[x], o[x], d[x]);
            if dx == 0.0 {
                // g_x = o_x at every crossing: all or nothing.
                if !crate::lattice::in_slab(lo, hi, ox) {
                    return Run { first: l, end: l };
                }
                continue;
            }
            let axis = Axis {
                of,
                ox,
                dx,
                inv: fam.inv,
                est: fam.est[k],
                sure: fam.sure[k],
                l,
                h1,
            };
            // The leaf keeps lo <= g(c) <= hi: closed along an axis the ray moves along
            // (lattice.rs), so a crossing on the leaf's side face bounds its segments too.
            let (s, e) = if (dx > 0.0) == (fam.inv > 0.0) {
                // Increasing: lo <= g(c) from s on, g(c) > hi from e on.
                (axis.first_at_least(lo), axis.first_above(hi))
            } else {
                // Decreasing: g(c) <= hi from s on, g(c) < lo from e on.
                (axis.first_at_most(hi), axis.first_below(lo))
            };
            first = first.max(s);
            end = end.min(e);
        }
        Run { first, end }
    }
}

/// The origins of a lane group's rays, `o[axis][lane]`.
pub(crate) type Origins = [[f64; WIDTH]; 3];

impl LeafPlanes {
    /// [`LeafPlanes::misses`] for [`WIDTH`] rays: lane `j` is true when ray `j` certainly misses
    /// the widened box (the same slab test, written without branches so that it runs in
    /// vector registers).
    #[inline(always)]
    pub fn misses_lanes(&self, o: &Origins) -> [bool; WIDTH] {
        const MARGIN: f64 = 1e-6;
        let mut t0 = [f64::NEG_INFINITY; WIDTH];
        let mut t1 = [f64::INFINITY; WIDTH];
        for fam in &self.families {
            let a = fam.f;
            for j in 0..WIDTH {
                let u = (self.lo[a] - MARGIN - o[a][j]) * fam.inv;
                let v = (self.hi[a] + MARGIN - o[a][j]) * fam.inv;
                let (near, far) = if u < v { (u, v) } else { (v, u) };
                t0[j] = t0[j].max(near);
                t1[j] = t1[j].min(far);
            }
        }
        std::array::from_fn(|j| t1[j] < t0[j])
    }

    /// [`LeafPlanes::run`] of `fam` for [`WIDTH`] rays with origins `o` and direction `d`, as
    /// `(first, end)` whole numbers in f64 (`end <= first` when empty).
    ///
    /// Where the real-valued plane of every bound of a lane is far from a whole number (or
    /// far outside the leaf: [`Axis::sure_ceil`]) the bound is `ceil` of it, computed in all
    /// lanes at once without branches (the loops over lanes vectorise); a lane with a bound
    /// near a whole number is redone by [`LeafPlanes::run`], which evaluates the exact
    /// formula. So the runs are those of `run`, lane by lane (tested).
    #[inline(always)]
    pub fn runs_lanes(&self, fam: &Family, o: &Origins, d: DVec3) -> ([f64; WIDTH], [f64; WIDTH]) {
        let (l, h1) = (self.lo[fam.f], self.hi[fam.f] + 1.0);
        let mut first = [l; WIDTH];
        let mut end = [h1; WIDTH];
        let mut unsure = [false; WIDTH];
        let of = &o[fam.f];
        for (k, x) in [fam.a, fam.b].into_iter().enumerate() {
            let (lo, hi, dx) = (self.lo[x], self.hi[x], d[x]);
            let ox = &o[x];
            if dx == 0.0 {
                // g_x = o_x at every crossing: all or nothing (as `run`).
                for j in 0..WIDTH {
                    if !crate::lattice::in_slab(lo, hi, ox[j]) {
                        end[j] = l;
                    }
                }
                continue;
            }
            // The value whose partition point starts the run, and the one that ends it
            // (`run`: increasing g from lo to hi, decreasing from hi to lo).
            let (vs, ve) = if (dx > 0.0) == (fam.inv > 0.0) {
                (lo, hi)
            } else {
                (hi, lo)
            };
            let (est, sure) = (fam.est[k], fam.sure[k]);
            for j in 0..WIDTH {
                let (s, s_ok) = sure_ceil_or_far(of[j] + (vs - ox[j]) * est, l, h1, sure);
                let (e, e_ok) = sure_ceil_or_far(of[j] + (ve - ox[j]) * est, l, h1, sure);
                first[j] = first[j].max(s);
                end[j] = end[j].min(e);
                unsure[j] |= !(s_ok && e_ok);
            }
        }
        for j in 0..WIDTH {
            if unsure[j] {
                let r = self.run(fam, DVec3::new(o[0][j], o[1][j], o[2][j]), d);
                first[j] = r.first as f64;
                end[j] = r.end as f64;
            }
        }
        (first, end)
    }
}

/// `ceil(c)` clamped to `[l, h1]`, and whether that is certainly the partition point: `c` is
/// more than `sure` from every whole number ([`Axis::sure_ceil`]), or at least a whole plane
/// outside `(l - 1, h1 + 1)` (where the exact search of [`Axis::first_at_least`] and its
/// siblings returns the clamped bound without moving: `g` there is a whole plane's step
/// away from the value, far beyond rounding).
#[inline(always)]
fn sure_ceil_or_far(c: f64, l: f64, h1: f64, sure: f64) -> (f64, bool) {
    let fl = c.floor();
    let r = c - fl;
    let inside = c > l - 1.0 && c < h1 + 1.0;
    let far = !inside && !c.is_nan();
    let ok = far || (inside && r > sure && r < 1.0 - sure);
    ((fl + 1.0).max(l).min(h1), ok)
}

/// [`Family::sure`] relative to the magnitudes involved: rounding in `g(c)` and in the
/// estimate is a few units of 1e-16 of them, so 1e-9 leaves a margin of a million.
const SURE_REL: f64 = 1e-9;

/// One in-plane axis `x` of a family along a ray: `g_x(c)` as a function of the plane `c`.
struct Axis {
    of: f64,
    ox: f64,
    dx: f64,
    inv: f64,
    est: f64,
    sure: f64,
    l: i64,
    h1: i64,
}

impl Axis {
    /// `g_x(c)` exactly as [`crate::lattice::plane_crossing`] computes it.
    #[inline(always)]
    fn g(&self, c: i64) -> f64 {
        self.ox + ((c as f64 - self.of) * self.inv) * self.dx
    }

    /// The real-valued plane where `g_x = v`, rounded up and clamped near `[l, h1]`.
    #[inline(always)]
    fn estimate(&self, v: f64) -> i64 {
        let c =
            (self.of + (v - self.ox) * self.est).clamp(self.l as f64 - 1.0, self.h1 as f64 + 1.0);
        // ceil without a libm call: truncate, then step up if below.
        let t = c as i64;
        t + i64::from((t as f64) < c)
    }

    /// The real-valued plane `c*` where `g_x = v`, if it is more than [`Family::sure`] from
    /// every whole number: then the computed `g(c) - v` has the sign of `c - c*` at every
    /// whole `c` (its rounding is far below `|c - c*| |d g / d c|`), so `ceil(c*)` is the
    /// partition point itself. None when it is close to a whole number or far outside.
    #[inline(always)]
    fn sure_ceil(&self, v: f64) -> Option<i64> {
        let c = self.of + (v - self.ox) * self.est;
        if !(c > self.l as f64 - 1.0 && c < self.h1 as f64 + 1.0) {
            return None;
        }
        let t = c as i64 - i64::from(c < 0.0);
        let r = c - t as f64;
        (r > self.sure && r < 1.0 - self.sure).then_some(t + 1)
    }

    /// The smallest `c` in `[l, h1]` with `g(c) >= v` (`g` increasing; `h1` if none).
    #[inline(always)]
    fn first_at_least(&self, v: f64) -> i64 {
        if let Some(c) = self.sure_ceil(v) {
            return c.clamp(self.l, self.h1);
        }
        let mut c = self.estimate(v).clamp(self.l, self.h1);
        while c > self.l && self.g(c - 1) >= v {
            c -= 1;
        }
        while c < self.h1 && self.g(c) < v {
            c += 1;
        }
        c
    }

    /// The smallest `c` in `[l, h1]` with `g(c) > v` (`g` increasing; `h1` if none).
    #[inline(always)]
    fn first_above(&self, v: f64) -> i64 {
        if let Some(c) = self.sure_ceil(v) {
            return c.clamp(self.l, self.h1);
        }
        let mut c = self.estimate(v).clamp(self.l, self.h1);
        while c > self.l && self.g(c - 1) > v {
            c -= 1;
        }
        while c < self.h1 && self.g(c) <= v {
            c += 1;
        }
        c
    }

    /// The smallest `c` in `[l, h1]` with `g(c) <= v` (`g` decreasing; `h1` if none).
    #[inline(always)]
    fn first_at_most(&self, v: f64) -> i64 {
        if let Some(c) = self.sure_ceil(v) {
            return c.clamp(self.l, self.h1);
        }
        let mut c = self.estimate(v).clamp(self.l, self.h1);
        while c > self.l && self.g(c - 1) <= v {
            c -= 1;
        }
        while c < self.h1 && self.g(c) > v {
            c += 1;
        }
        c
    }

    /// The smallest `c` in `[l, h1]` with `g(c) < v` (`g` decreasing; `h1` if none).
    #[inline(always)]
    fn first_below(&self, v: f64) -> i64 {
        if let Some(c) = self.sure_ceil(v) {
            return c.clamp(self.l, self.h1);
        }
        let mut c = self.estimate(v).clamp(self.l, self.h1);
        while c > self.l && self.g(c - 1) < v {
            c -= 1;
        }
        while c < self.h1 && self.g(c) >= v {
            c += 1;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::lattice::{face_owns, plane_crossing};

    /// The run against testing every plane with `face_owns`, over many pixels and views.
    #[test]
    fn runs_are_the_planes_face_owns_keeps() {
        let leaf = Leaf {
            grid: [0; 3],
            cell_lo: [8, 0, 16],
            cell_hi: [16, 8, 24],
        };
        for rotate in [
            [30.0, 45.0, 0.0],
            [0.0, 0.0, 0.0],
            [90.0, 30.0, 0.0],
            [0.0, 90.0, 0.0],
            [30.0, 0.0, 0.0],
            [0.0, 0.0, 30.0],
            [1e-7, 45.0, 0.0],
        ] {
            let cam = Camera {
                size: [67, 67],
                rotate,
                zoom: 1.0,
            };
            let view = View::new(&cam, [33, 33, 33], [1.0; 3]);
            let planes = LeafPlanes::new(&view, &leaf, Crossings::All);
            for py in 0..67 {
                for px in 0..67 {
                    let (o, d) = view.grid_ray(px, py);
                    for fam in &planes.families {
                        let lo = planes.lo;
                        let hi = planes.hi;
                        let want: Vec<i64> = (leaf.cell_lo[fam.f]..=leaf.cell_hi[fam.f])
                            .map(i64::from)
                            .filter(|&c| {
                                let (_, ga, gb) = plane_crossing(o, d, fam.inv, fam.f, c as f64);
                                // Some face of the leaf owns the crossing (lattice.rs).
                                let moving = crate::lattice::closed_axes(d);
                                let closed = [moving[fam.a], moving[fam.b]];
                                let span =
                                    |x: usize| (lo[x] as i64..hi[x] as i64).map(|v| v as f64);
                                span(fam.a).any(|oa| {
                                    span(fam.b).any(|ob| face_owns(oa, ob, ga, gb, closed))
                                })
                            })
                            .collect();
                        let run = planes.run(fam, o, d);
                        let got: Vec<i64> = (run.first..run.end).collect();
                        assert_eq!(got, want, "{rotate:?} ({px},{py}) family {}", fam.f);
                        // The lane form gives each lane's run: lanes are the pixels
                        // px, px + 1, ... of the row (wrapping).
                        let rays: Vec<DVec3> = (0..WIDTH as u32)
                            .map(|j| view.grid_ray((px + j) % 67, py).0)
                            .collect();
                        let o8: Origins =
                            std::array::from_fn(|a| std::array::from_fn(|j| rays[j][a]));
                        let (f8, e8) = planes.runs_lanes(fam, &o8, d);
                        let miss8 = planes.misses_lanes(&o8);
                        for (j, &oj) in rays.iter().enumerate() {
                            let r = planes.run(fam, oj, d);
                            let len = (e8[j] - f8[j]).max(0.0) as i64;
                            assert_eq!(len, r.len(), "{rotate:?} ({px},{py}) lane {j}");
                            if len > 0 {
                                assert_eq!(f8[j] as i64, r.first, "{rotate:?} ({px},{py})");
                            }
                            assert_eq!(miss8[j], planes.misses(oj), "{rotate:?} ({px},{py})");
                        }
                    }
                }
            }
        }
    }
}
