//! The RZSweep vertex sweep over one box of grid vertices: vertices in depth order, each
//! cell face reported once, when the sweep reaches its nearest vertex.
//!
//! Two orders, the same events. [`SweepOrder::Heap`] is the seed's: a min-heap keyed by depth
//! (ties by vertex index) pops the box's vertices nearest first; each popped vertex is marked
//! *swept*, its never-*sent* 6-neighbours are pushed and marked sent, and its *new* faces
//! (incident faces whose other three vertices are not yet swept) are reported, so every face
//! of the box is reported exactly once, when its nearest vertex is reached. The per-vertex
//! state is two bits in a packed `Vec<u64>` sized per box and reused across boxes.
//!
//! [`SweepOrder::Sorted`] (the default, faster) uses that the grid is regular and the view
//! orthographic: depth is one linear form `c . g + o` of the vertex, so the vertices are
//! sorted once by `(depth, index)` (a counting sort on depth buckets, then the few vertices of
//! each bucket by the exact key), and the nearest corner of every face of a family is the
//! same offset (`+1` along each spanning axis `a` with `c_a < 0`), so each vertex reports at
//! most one face per family. Without depth ties the two orders report the same faces at the
//! same vertices in the same order (tested); with ties (rounding) only the order among
//! vertices of equal depth may differ.

use glam::{DMat3, DVec3};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Screen position (X, Y pixels) and depth of grid vertex `g`, always computed with the same
/// arithmetic so that every face sharing the vertex sees bit-identical coordinates
/// (the affine map `screen = M g + o` of `View::grid_to_screen`).
#[inline]
pub fn vertex_screen(m: &DMat3, offset: DVec3, g: [u32; 3]) -> DVec3 {
    let (x, y, z) = (g[0] as f64, g[1] as f64, g[2] as f64);
    DVec3::new(
        m.x_axis.x * x + m.y_axis.x * y + m.z_axis.x * z + offset.x,
        m.x_axis.y * x + m.y_axis.y * y + m.z_axis.y * z + offset.y,
        m.x_axis.z * x + m.y_axis.z * y + m.z_axis.z * z + offset.z,
    )
}

/// The depth (screen z) of grid vertex `g`: bit-identical to `vertex_screen(m, offset, g).z`
/// (the same products and sums in the same order).
#[inline]
pub fn vertex_depth(m: &DMat3, offset: DVec3, g: [u32; 3]) -> f64 {
    let (x, y, z) = (g[0] as f64, g[1] as f64, g[2] as f64);
    m.x_axis.z * x + m.y_axis.z * y + m.z_axis.z * z + offset.z
}

/// Which vertex order the sweep uses (same faces, same depths; see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SweepOrder {
    /// Sort the box's vertices by depth once (regular grid, orthographic view).
    #[default]
    Sorted,
    /// The seed's min-heap with sent/swept bit flags.
    // Only the tests choose it: the independent check of `Sorted`'s events.
    #[cfg_attr(not(test), allow(dead_code))]
    Heap,
}

/// A face of the grid: the quad at `origin` spanned by the two axes other than `normal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Face {
    /// The corner with the smallest coordinates (volume vertex coordinates).
    pub origin: [u32; 3],
    /// The axis the face is perpendicular to (0 = x-face spanned by y and z, ...).
    pub normal: usize,
}

/// The two axes `(a, b)`, `a < b`, spanning the faces perpendicular to axis `normal`.
#[inline]
pub fn face_axes(normal: usize) -> (usize, usize) {
    match normal {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

impl Face {
    /// The two spanning axes `(a, b)`, `a < b`.
    #[inline]
    pub fn axes(&self) -> (usize, usize) {
        face_axes(self.normal)
    }

    /// The corners in the order (00, 10, 01, 11): origin, +a, +b, +a+b.
    #[inline]
    pub fn corners(&self) -> [[u32; 3]; 4] {
        let (a, b) = self.axes();
        let c00 = self.origin;
        let mut c10 = c00;
        c10[a] += 1;
        let mut c01 = c00;
        c01[b] += 1;
        let mut c11 = c10;
        c11[b] += 1;
        [c00, c10, c01, c11]
    }
}

#[cfg(test)]
/// The number of faces of a box of `cells` cells per axis: `(c0+1) c1 c2 + c0 (c1+1) c2 + c0 c1 (c2+1)`.
pub fn face_count(cells: [usize; 3]) -> usize {
    let [a, b, c] = cells;
    (a + 1) * b * c + a * (b + 1) * c + a * b * (c + 1)
}

/// A total order on depths as integers: the f64 bits flipped so that unsigned order is numeric order.
#[inline]
fn depth_key(d: f64) -> u64 {
    let bits = d.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

/// The depth whose [`depth_key`] is `k` (its inverse).
#[inline]
fn key_depth(k: u64) -> f64 {
    if k >> 63 == 1 {
        f64::from_bits(k & !(1 << 63))
    } else {
        f64::from_bits(!k)
    }
}

/// Reusable sweep state: the packed sent/swept bits and the heap ([`SweepOrder::Heap`]), the
/// bucket counts and sorted vertices ([`SweepOrder::Sorted`]).
#[derive(Debug, Default)]
pub struct SweepScratch {
    /// The vertex order used by [`SweepScratch::sweep`].
    pub order: SweepOrder,
    flags: Vec<u64>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
    keys: Vec<u64>,
    counts: Vec<u32>,
    sorted: Vec<(u64, u32)>,
}

const SENT: u64 = 1;
const SWEPT: u64 = 2;

impl SweepScratch {
    #[inline]
    fn get(&self, v: usize) -> u64 {
        (self.flags[v >> 5] >> ((v & 31) * 2)) & 3
    }

    #[inline]
    fn set(&mut self, v: usize, bit: u64) {
        self.flags[v >> 5] |= bit << ((v & 31) * 2);
    }

    /// Sweeps the vertices `lo..=hi` (per axis, volume coordinates, `lo < hi`) in increasing
    /// depth under the map `screen = m g + offset`. For each vertex, calls
    /// `on_vertex(g, depth)` and then `on_face(face, depth)` for each of its new faces
    /// (in the order chosen by [`SweepScratch::order`]).
    pub fn sweep(
        &mut self,
        m: &DMat3,
        offset: DVec3,
        lo: [u32; 3],
        hi: [u32; 3],
        on_vertex: impl FnMut([u32; 3], f64),
        on_face: impl FnMut(Face, f64),
    ) {
        match self.order {
            SweepOrder::Sorted => self.sweep_sorted(m, offset, lo, hi, on_vertex, on_face),
            SweepOrder::Heap => self.sweep_heap(m, offset, lo, hi, on_vertex, on_face),
        }
    }

    /// [`SweepOrder::Sorted`]: the vertices sorted by `(depth key, index)`, each reporting
    /// the faces it is the nearest corner of.
    pub fn sweep_sorted(
        &mut self,
        m: &DMat3,
        offset: DVec3,
        lo: [u32; 3],
        hi: [u32; 3],
        mut on_vertex: impl FnMut([u32; 3], f64),
        mut on_face: impl FnMut(Face, f64),
    ) {
        let n: [usize; 3] = std::array::from_fn(|a| (hi[a] - lo[a]) as usize + 1);
        let total = n[0] * n[1] * n[2];
        // Depth keys in index order (x fastest).
        self.keys.clear();
        self.keys.reserve(total);
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    self.keys
                        .push(depth_key(vertex_depth(m, offset, [i, j, k])));
                }
            }
        }
        // Counting sort on buckets of depth: the bucket is a monotone function of the depth
        // (rounding is monotone), so concatenating the buckets, each sorted by the exact
        // key, sorts all vertices by (key, index).
        let (dmin, dmax) =
            self.keys
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &k| {
                    let d = key_depth(k);
                    (a.min(d), b.max(d))
                });
        let buckets = total.max(1);
        let scale = if dmax > dmin {
            (buckets as f64 - 0.5) / (dmax - dmin)
        } else {
            0.0
        };
        let bucket = |k: u64| -> usize {
            let b = (key_depth(k) - dmin) * scale;
            // NaN depths (never for finite views) go to the last bucket.
            if b >= 0.0 {
                (b as usize).min(buckets - 1)
            } else {
                buckets - 1
            }
        };
        self.counts.clear();
        self.counts.resize(buckets + 1, 0);
        for &k in &self.keys {
            self.counts[bucket(k) + 1] += 1;
        }
        for b in 0..buckets {
            self.counts[b + 1] += self.counts[b];
        }
        self.sorted.clear();
        self.sorted.resize(total, (0, 0));
        for (vi, &k) in self.keys.iter().enumerate() {
            let b = bucket(k);
            self.sorted[self.counts[b] as usize] = (k, vi as u32);
            self.counts[b] += 1;
        }
        // After the scatter counts[b] is the end of bucket b (and the start of b + 1).
        let mut start = 0usize;
        for b in 0..buckets {
            let end = self.counts[b] as usize;
            if end - start > 1 {
                self.sorted[start..end].sort_unstable();
            }
            start = end;
        }
        // The nearest corner of a face spanned by a and b: +1 along every axis whose depth
        // step is negative (depth is monotone in each coordinate, also after rounding).
        let c = m.row(2);
        let step: [u32; 3] = std::array::from_fn(|a| u32::from(c[a] < 0.0));
        for &(key, vi) in &self.sorted {
            let vi = vi as usize;
            let g = [
                lo[0] + (vi % n[0]) as u32,
                lo[1] + ((vi / n[0]) % n[1]) as u32,
                lo[2] + (vi / (n[0] * n[1])) as u32,
            ];
            let depth = key_depth(key);
            on_vertex(g, depth);
            for normal in 0..3 {
                let (a, b) = face_axes(normal);
                let (da, db) = (step[a], step[b]);
                if g[a] < lo[a] + da
                    || g[b] < lo[b] + db
                    || g[a] - da >= hi[a]
                    || g[b] - db >= hi[b]
                {
                    continue;
                }
                let mut origin = g;
                origin[a] -= da;
                origin[b] -= db;
                on_face(Face { origin, normal }, depth);
            }
        }
    }

    /// [`SweepOrder::Heap`]: the seed's heap sweep with sent/swept flags.
    pub fn sweep_heap(
        &mut self,
        m: &DMat3,
        offset: DVec3,
        lo: [u32; 3],
        hi: [u32; 3],
        mut on_vertex: impl FnMut([u32; 3], f64),
        mut on_face: impl FnMut(Face, f64),
    ) {
        let n: [usize; 3] = std::array::from_fn(|a| (hi[a] - lo[a]) as usize + 1);
        let total = n[0] * n[1] * n[2];
        self.flags.clear();
        self.flags.resize(total.div_ceil(32), 0);
        self.heap.clear();
        let index = |g: [u32; 3]| -> usize {
            (g[0] - lo[0]) as usize
                + n[0] * ((g[1] - lo[1]) as usize + n[1] * (g[2] - lo[2]) as usize)
        };
        let key = |g: [u32; 3]| depth_key(vertex_screen(m, offset, g).z);
        // Step 2: the corner nearest to the viewer, ties broken by vertex index.
        let start = (0..8u32)
            .map(|c| {
                std::array::from_fn::<u32, 3, _>(|a| if (c >> a) & 1 == 1 { hi[a] } else { lo[a] })
            })
            .min_by_key(|&g| (key(g), index(g)))
            .unwrap_or(lo);
        self.set(index(start), SENT);
        self.heap.push(Reverse((key(start), index(start) as u32)));
        // Step 3: pop the nearest, mark it swept, send its neighbours, project its new faces.
        while let Some(Reverse((_, vi))) = self.heap.pop() {
            let vi = vi as usize;
            let g = [
                lo[0] + (vi % n[0]) as u32,
                lo[1] + ((vi / n[0]) % n[1]) as u32,
                lo[2] + (vi / (n[0] * n[1])) as u32,
            ];
            let depth = vertex_screen(m, offset, g).z;
            self.set(vi, SWEPT);
            on_vertex(g, depth);
            for a in 0..3 {
                for step in [-1i64, 1] {
                    let c = g[a] as i64 + step;
                    if c < lo[a] as i64 || c > hi[a] as i64 {
                        continue;
                    }
                    let mut nb = g;
                    nb[a] = c as u32;
                    let ni = index(nb);
                    if self.get(ni) & SENT == 0 {
                        self.set(ni, SENT);
                        self.heap.push(Reverse((key(nb), ni as u32)));
                    }
                }
            }
            for normal in 0..3 {
                let (a, b) = face_axes(normal);
                for (da, db) in [(0u32, 0u32), (1, 0), (0, 1), (1, 1)] {
                    // The face whose origin is g - da e_a - db e_b, if it lies in the box.
                    if g[a] < lo[a] + da
                        || g[b] < lo[b] + db
                        || g[a] - da >= hi[a]
                        || g[b] - db >= hi[b]
                    {
                        continue;
                    }
                    let mut origin = g;
                    origin[a] -= da;
                    origin[b] -= db;
                    let face = Face { origin, normal };
                    let is_new = face
                        .corners()
                        .iter()
                        .all(|&c| c == g || self.get(index(c)) & SWEPT == 0);
                    if is_new {
                        on_face(face, depth);
                    }
                }
            }
        }
    }
}

/// The smallest sub-box of the vertices `lo..=hi` that contains every grid point whose screen
/// position lies in `[xmin, xmax] x [ymin, ymax]`, or None if none does.
///
/// The set is the convex polytope `box ∩ {xmin <= X(g) <= xmax} ∩ {ymin <= Y(g) <= ymax}`;
/// its bounding box is taken over its vertices, found by intersecting every triple of the 10
/// bounding planes (3x3 solves) and keeping the feasible points. Callers widen the rectangle
/// by a face's screen extent so that every face meeting it lies in the sub-box.
pub fn clip_box(
    m: &DMat3,
    offset: DVec3,
    lo: [u32; 3],
    hi: [u32; 3],
    xr: [f64; 2],
    yr: [f64; 2],
) -> Option<([u32; 3], [u32; 3])> {
    // Five linear forms n . g with bounds [lower, upper].
    let forms: [(DVec3, f64, f64); 5] = [
        (DVec3::X, lo[0] as f64, hi[0] as f64),
        (DVec3::Y, lo[1] as f64, hi[1] as f64),
        (DVec3::Z, lo[2] as f64, hi[2] as f64),
        (m.row(0), xr[0] - offset.x, xr[1] - offset.x),
        (m.row(1), yr[0] - offset.y, yr[1] - offset.y),
    ];
    let mut gmin = DVec3::splat(f64::INFINITY);
    let mut gmax = DVec3::splat(f64::NEG_INFINITY);
    for a in 0..5 {
        for b in a + 1..5 {
            for c in b + 1..5 {
                let rows = DMat3::from_cols(forms[a].0, forms[b].0, forms[c].0).transpose();
                let det = rows.determinant();
                let norms = forms[a].0.length() * forms[b].0.length() * forms[c].0.length();
                if det.is_nan() || det.abs() <= 1e-12 * norms {
                    continue;
                }
                let inv = rows.inverse();
                for choice in 0..8 {
                    let pick = |f: usize, bit: usize| {
                        if (choice >> bit) & 1 == 0 {
                            forms[f].1
                        } else {
                            forms[f].2
                        }
                    };
                    let g = inv * DVec3::new(pick(a, 0), pick(b, 1), pick(c, 2));
                    let feasible = forms.iter().all(|&(n, l, u)| {
                        let v = n.dot(g);
                        let tol = 1e-7 * (1.0 + l.abs().max(u.abs()));
                        v >= l - tol && v <= u + tol
                    });
                    if feasible {
                        gmin = gmin.min(g);
                        gmax = gmax.max(g);
                    }
                }
            }
        }
    }
    if gmin.x.is_nan() || gmin.x > gmax.x {
        return None;
    }
    let mut out_lo = lo;
    let mut out_hi = hi;
    for a in 0..3 {
        out_lo[a] = (gmin[a] - 1e-6).floor().clamp(lo[a] as f64, hi[a] as f64) as u32;
        out_hi[a] = (gmax[a] + 1e-6).ceil().clamp(lo[a] as f64, hi[a] as f64) as u32;
    }
    Some((out_lo, out_hi))
}

#[cfg(test)]
#[path = "sweep_tests.rs"]
mod tests;
