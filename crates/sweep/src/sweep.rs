//! The RZSweep vertex sweep over one box of grid vertices (ALGORITHM.md, RZSweep steps 2-5).
//!
//! A min-heap keyed by depth (ties by vertex index) pops the box's vertices nearest first;
//! each popped vertex is marked *swept*, its never-*sent* 6-neighbours are pushed and marked
//! sent, and its *new* faces (incident faces whose other three vertices are not yet swept)
//! are reported, so every face of the box is reported exactly once, when its nearest vertex
//! is reached. The per-vertex state is two bits in a packed `Vec<u64>` sized per box and
//! reused across boxes.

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

/// A face of the grid: the quad at `origin` spanned by the two axes other than `normal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Face {
    /// The corner with the smallest coordinates (volume vertex coordinates).
    pub origin: [u32; 3],
    /// The axis the face is perpendicular to (0 = x-face spanned by y and z, ...).
    pub normal: usize,
}

impl Face {
    /// The two spanning axes `(a, b)`, `a < b`.
    #[inline]
    pub fn axes(&self) -> (usize, usize) {
        match self.normal {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        }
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

/// Reusable sweep state: the packed sent/swept bits and the heap.
#[derive(Debug, Default)]
pub struct SweepScratch {
    flags: Vec<u64>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

const SENT: u64 = 1;
const SWEPT: u64 = 2;

impl SweepScratch {
    /// Empty scratch; buffers grow to the largest box swept.
    pub fn new() -> SweepScratch {
        SweepScratch::default()
    }

    #[inline]
    fn get(&self, v: usize) -> u64 {
        (self.flags[v >> 5] >> ((v & 31) * 2)) & 3
    }

    #[inline]
    fn set(&mut self, v: usize, bit: u64) {
        self.flags[v >> 5] |= bit << ((v & 31) * 2);
    }

    /// Sweeps the vertices `lo..=hi` (per axis, volume coordinates, `lo < hi`) in increasing
    /// depth under the map `screen = m g + offset`. For each popped vertex, calls
    /// `on_vertex(g, depth)` and then `on_face(face, depth)` for each of its new faces.
    pub fn sweep(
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
                let (a, b) = match normal {
                    0 => (1, 2),
                    1 => (0, 2),
                    _ => (0, 1),
                };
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
mod tests {
    use super::*;
    use crate::camera::{Camera, View};
    use std::collections::HashSet;

    fn view(rotate: [f64; 3], dims: [usize; 3]) -> View {
        let cam = Camera {
            size: [64, 64],
            rotate,
            zoom: 1.0,
        };
        View::new(&cam, dims, [1.0, 1.3, 0.8])
    }

    #[test]
    fn every_face_exactly_once_and_depth_never_decreases() {
        let boxes = [
            ([0u32, 0, 0], [4u32, 4, 4]),
            ([3, 1, 2], [8, 3, 9]),
            ([0, 0, 0], [1, 1, 1]),
            ([2, 5, 0], [9, 6, 3]),
        ];
        for rotate in [
            [0.0, 0.0, 0.0],
            [90.0, 0.0, 0.0],
            [45.0, 45.0, 0.0],
            [30.0, 60.0, 10.0],
            [-170.0, 20.0, 95.0],
        ] {
            let v = view(rotate, [12, 12, 12]);
            let mut scratch = SweepScratch::new();
            for (lo, hi) in boxes {
                let mut seen = HashSet::new();
                let mut faces = 0usize;
                let mut last = f64::NEG_INFINITY;
                let mut vertices = 0usize;
                let mut monotone = true;
                let mut face_depth_ok = true;
                scratch.sweep(
                    &v.grid_to_screen,
                    v.screen_offset,
                    lo,
                    hi,
                    |_, d| {
                        monotone &= d >= last;
                        last = d;
                        vertices += 1;
                    },
                    |f, d| {
                        faces += 1;
                        assert!(seen.insert(f), "face {f:?} twice");
                        // The face's corners are all at least as deep as the vertex that projects it.
                        for c in f.corners() {
                            face_depth_ok &=
                                vertex_screen(&v.grid_to_screen, v.screen_offset, c).z >= d;
                            assert!((0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a]));
                        }
                    },
                );
                let cells: [usize; 3] = std::array::from_fn(|a| (hi[a] - lo[a]) as usize);
                let verts: usize = cells.iter().map(|c| c + 1).product();
                assert!(monotone, "pop depth decreased at {rotate:?}");
                assert!(
                    face_depth_ok,
                    "a face was projected before its nearest vertex"
                );
                assert_eq!(vertices, verts);
                assert_eq!(faces, face_count(cells), "box {lo:?}..{hi:?} at {rotate:?}");
            }
        }
    }

    #[test]
    fn cube_face_count_closed_form() {
        for l in 1..6 {
            assert_eq!(face_count([l, l, l]), 3 * l * l * (l + 1));
        }
    }

    #[test]
    fn depth_key_orders_like_depth() {
        let ds = [-1e300, -3.5, -1e-300, -0.0, 0.0, 1e-300, 2.0, 7.5e10];
        for w in ds.windows(2) {
            assert!(depth_key(w[0]) <= depth_key(w[1]), "{} {}", w[0], w[1]);
        }
        assert!(depth_key(-3.5) < depth_key(2.0));
    }

    #[test]
    fn clip_box_keeps_every_vertex_projecting_into_the_rectangle() {
        for rotate in [
            [0.0, 0.0, 0.0],
            [30.0, 60.0, 10.0],
            [90.0, 0.0, 0.0],
            [45.0, 45.0, 0.0],
        ] {
            let v = view(rotate, [20, 20, 20]);
            let (lo, hi) = ([2u32, 3, 1], [15u32, 12, 18]);
            for (xr, yr) in [
                ([10.0, 20.0], [30.0, 34.0]),
                ([0.0, 64.0], [0.0, 64.0]),
                ([31.0, 31.5], [5.0, 60.0]),
            ] {
                let clipped = clip_box(&v.grid_to_screen, v.screen_offset, lo, hi, xr, yr);
                let mut any = false;
                for k in lo[2]..=hi[2] {
                    for j in lo[1]..=hi[1] {
                        for i in lo[0]..=hi[0] {
                            let s = vertex_screen(&v.grid_to_screen, v.screen_offset, [i, j, k]);
                            if s.x >= xr[0] && s.x <= xr[1] && s.y >= yr[0] && s.y <= yr[1] {
                                any = true;
                                let (clo, chi) = clipped
                                    .expect("a vertex projects inside but the clip is empty");
                                for (a, c) in [i, j, k].into_iter().enumerate() {
                                    assert!(
                                        c >= clo[a] && c <= chi[a],
                                        "vertex {:?} outside clip at {rotate:?}",
                                        [i, j, k]
                                    );
                                }
                            }
                        }
                    }
                }
                if let (true, Some((clo, chi))) = (any, clipped) {
                    // A small rectangle clips the box to a small part of it.
                    let vol = |l: [u32; 3], h: [u32; 3]| {
                        (0..3).map(|a| (h[a] - l[a] + 1) as f64).product::<f64>()
                    };
                    if xr[1] - xr[0] <= 10.0 && yr[1] - yr[0] <= 10.0 {
                        assert!(
                            vol(clo, chi) < 0.5 * vol(lo, hi),
                            "loose clip at {rotate:?}"
                        );
                    }
                }
            }
        }
        let v = view([0.0; 3], [20, 20, 20]);
        assert!(clip_box(
            &v.grid_to_screen,
            v.screen_offset,
            [0; 3],
            [4; 3],
            [-50.0, -40.0],
            [0.0, 64.0]
        )
        .is_none());
    }
}
