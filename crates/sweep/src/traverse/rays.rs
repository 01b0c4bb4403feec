//! Which planes of one leaf a pixel's ray crosses inside the leaf, decided exactly in f64
//! with the boundary rule of [`crate::lattice`] (the same arithmetic as the sweep's
//! rasterizer, so that both engines keep the same crossings).
//!
//! For a family `f` (planes `g_f = c`, `c` in the leaf's vertex range `[lo_f, hi_f]`) the
//! crossing with plane `c` is kept when its in-plane coordinates
//! `g_a(c) = o_a + ((c - o_f) / d_f) d_a` ([`crate::lattice::plane_crossing`]) fall in the
//! leaf's half-open cell range `[lo_a, hi_a)`, and likewise for `b`. Every floating-point
//! operation in that formula is correctly rounded and so monotone in its argument, hence the
//! computed `g_a(c)` is monotone in `c` and the planes kept are one run of consecutive `c`:
//! an estimate from the real-valued solution, corrected by evaluating the exact formula at
//! the run's ends, finds it in O(1) evaluations.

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
    #[inline]
    pub fn len(&self) -> i64 {
        (self.end - self.first).max(0)
    }
}

impl LeafPlanes {
    /// The planes of `leaf` under `view`.
    pub fn new(view: &View, leaf: &Leaf) -> LeafPlanes {
        let d = view.ray_dir_grid;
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
            families.push(Family {
                f,
                a,
                b,
                inv,
                est: [e(a), e(b)],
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

    /// The planes of `fam` whose crossings with the ray `o + t d` the leaf keeps.
    #[inline]
    pub fn run(&self, fam: &Family, o: DVec3, d: DVec3) -> Run {
        let (l, h1) = (self.lo[fam.f] as i64, self.hi[fam.f] as i64 + 1);
        let mut first = l;
        let mut end = h1;
        for (k, &x) in [fam.a, fam.b].iter().enumerate() {
            if d[x] == 0.0 {
                // g_x = o_x at every crossing: all or nothing.
                if !crate::lattice::in_slab(self.lo[x], self.hi[x], o[x]) {
                    return Run { first: l, end: l };
                }
                continue;
            }
            // g_x(c) exactly as plane_crossing computes it.
            let g = |c: i64| o[x] + ((c as f64 - o[fam.f]) * fam.inv) * d[x];
            let est = |v: f64| -> i64 {
                let c = o[fam.f] + (v - o[x]) * fam.est[k];
                c.clamp(l as f64 - 1.0, h1 as f64 + 1.0).ceil() as i64
            };
            let (lo, hi) = (self.lo[x], self.hi[x]);
            let (s, e) = if (d[x] > 0.0) == (fam.inv > 0.0) {
                // Increasing: lo <= g(c) from s on, g(c) >= hi from e on.
                (
                    first_true(l, h1, est(lo), |c| g(c) >= lo),
                    first_true(l, h1, est(hi), |c| g(c) >= hi),
                )
            } else {
                // Decreasing: g(c) < hi from s on, g(c) < lo from e on.
                (
                    first_true(l, h1, est(hi), |c| g(c) < hi),
                    first_true(l, h1, est(lo), |c| g(c) < lo),
                )
            };
            first = first.max(s);
            end = end.min(e);
        }
        Run { first, end }
    }
}

/// The smallest `c` in `[l, h1]` with `pred(c)`, for `pred` false then true on `[l, h1)`
/// (`h1` when none), starting the search at the estimate `est`.
#[inline]
fn first_true(l: i64, h1: i64, est: i64, pred: impl Fn(i64) -> bool) -> i64 {
    let mut c = est.clamp(l, h1);
    while c > l && pred(c - 1) {
        c -= 1;
    }
    while c < h1 && !pred(c) {
        c += 1;
    }
    c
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
            let planes = LeafPlanes::new(&view, &leaf);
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
                                let (oa, ob) = (ga.floor(), gb.floor());
                                face_owns(oa, ob, ga, gb)
                                    && (lo[fam.a]..hi[fam.a]).contains(&oa)
                                    && (lo[fam.b]..hi[fam.b]).contains(&ob)
                            })
                            .collect();
                        let run = planes.run(fam, o, d);
                        let got: Vec<i64> = (run.first..run.end).collect();
                        assert_eq!(got, want, "{rotate:?} ({px},{py}) family {}", fam.f);
                    }
                }
            }
        }
    }
}
