//! Rasterization of one projected grid face (a parallelogram under the orthographic view) with
//! a fill rule under which every pixel centre is covered by exactly one face of any tiling.
//!
//! Fill rule. Each face edge joins two grid vertices that differ along one axis; its edge
//! function `E(P) = (B.x - A.x)(P.y - A.y) - (B.y - A.y)(P.x - A.x)` is always evaluated with
//! `A` the endpoint of lower grid coordinate (canonical order), from vertex positions computed
//! by [`crate::sweep::vertex_screen`], so the two faces sharing an edge get bit-identical
//! values. A face owns the points with `w E > 0` strictly on its side `w = ±1` of the edge,
//! and the points with `E == 0` exactly when `w = +1` (its interior lies on the edge's positive
//! side). Two faces on opposite sides of a shared edge therefore split it without overlap or
//! gap; at a shared vertex every incident edge function is exactly 0, and exactly one face of
//! a tiling lies on the positive side of both lines through it. The side `w` of each edge is
//! fixed per face family by the sign of the family's screen determinant, so it is the same for
//! every face of a family.
//!
//! Inside the face the map from screen to face coordinates (u, v) is affine; u and v are read
//! off the edge functions as `u = E_u0 / (E_u0 - E_u1)` (the two parallel edges), which stays
//! in [0, 1] for every covered pixel. Depth is affine and the face value bilinear in (u, v)
//! (ALGORITHM.md: exact for orthographic projection).

use crate::sweep::face_axes;
use glam::{DMat3, DVec3};

/// A half-open rectangle of pixels: columns `x0..x1`, rows `y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl Rect {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// True if the rectangle holds no pixel.
    pub fn is_empty(&self) -> bool {
        self.width() == 0 || self.height() == 0
    }

    /// The overlap of two rectangles (possibly empty).
    pub fn intersect(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        }
    }

    /// The pixels whose centres `(px + 0.5, py + 0.5)` may lie in the screen box
    /// `[xmin, xmax] x [ymin, ymax]`, clipped to `clip`.
    #[inline]
    pub fn covering(xmin: f64, xmax: f64, ymin: f64, ymax: f64, clip: &Rect) -> Rect {
        // ceil(v - 0.5) clamped to [c, u32::MAX] and floor(v - 0.5) + 1 clamped to [0, c].
        // Clamping the argument first into [-1, 2^32] changes neither result and lets the
        // rounding run on integers (`as i64` truncates toward zero) instead of a libm call.
        const TOP: f64 = 4_294_967_296.0;
        let lo = |v: f64, c: u32| -> u32 {
            let x = (v - 0.5).clamp(-1.0, TOP);
            let t = x as i64;
            let ceil = t + i64::from((t as f64) < x);
            ceil.clamp(c as i64, u32::MAX as i64) as u32
        };
        let hi = |v: f64, c: u32| -> u32 {
            let x = (v - 0.5).clamp(-1.0, TOP);
            let t = x as i64;
            let floor = t - i64::from((t as f64) > x);
            (floor + 1).clamp(0, c as i64) as u32
        };
        if !(xmin <= xmax && ymin <= ymax) {
            return Rect::default();
        }
        Rect {
            x0: lo(xmin, clip.x0),
            y0: lo(ymin, clip.y0),
            x1: hi(xmax, clip.x1),
            y1: hi(ymax, clip.y1),
        }
    }
}

/// The screen determinant of face family `normal` (faces spanned by axes `a < b`):
/// `det = M_a.x M_b.y - M_a.y M_b.x` from the columns of the grid-to-screen map.
pub fn family_det(m: &DMat3, normal: usize) -> f64 {
    let (a, b) = face_axes(normal);
    let (ca, cb) = (m.col(a), m.col(b));
    ca.x * cb.y - ca.y * cb.x
}

/// Faces of a family whose normal makes an angle with the image plane's normal whose cosine is
/// below this are edge-on and cover nothing (rays run inside their planes).
pub const EDGE_ON: f64 = 1e-12;

/// Whether face family `normal` is seen edge-on under the map `m` with `scale` pixels per
/// world unit. With `M_a = (s Rx, -s Ry, Rz) h_a` (camera.rs, spacing `h_a`),
/// `det = ±s^2 h_a h_b (R e_normal)_z`, so `|det| / (s^2 h_a h_b)` is the cosine between the
/// face normal and the view direction; `h_a = |(M_a.x / s, M_a.y / s, M_a.z)|`.
pub fn family_edge_on(m: &DMat3, scale: f64, normal: usize) -> bool {
    let (a, b) = face_axes(normal);
    let world_len = |c: DVec3| ((c.x / scale).powi(2) + (c.y / scale).powi(2) + c.z * c.z).sqrt();
    let (ha, hb) = (world_len(m.col(a)), world_len(m.col(b)));
    let cos = family_det(m, normal).abs() / (scale * scale * ha * hb);
    cos.is_nan() || cos <= EDGE_ON
}

/// One edge in canonical order: start point and direction, `E(P) = d.x (P.y - a.y) - d.y (P.x - a.x)`.
#[derive(Clone, Copy)]
struct Edge {
    ax: f64,
    ay: f64,
    dx: f64,
    dy: f64,
}

impl Edge {
    #[inline]
    fn new(a: DVec3, b: DVec3) -> Edge {
        Edge {
            ax: a.x,
            ay: a.y,
            dx: b.x - a.x,
            dy: b.y - a.y,
        }
    }

    #[inline]
    fn eval(&self, x: f64, y: f64) -> f64 {
        self.dx * (y - self.ay) - self.dy * (x - self.ax)
    }
}

/// Calls `emit(px, py, depth, value)` for every pixel of `clip` whose centre the face covers.
///
/// `p` are the corners' screen positions in the order (00, 10, 01, 11) of
/// [`crate::sweep::Face::corners`] (computed with [`crate::sweep::vertex_screen`]), `s` their
/// samples, `positive` whether the family determinant ([`family_det`]) is positive. The caller
/// skips edge-on families ([`family_edge_on`]).
#[inline]
pub fn raster_face(
    p: &[DVec3; 4],
    s: &[f64; 4],
    positive: bool,
    clip: &Rect,
    mut emit: impl FnMut(u32, u32, f64, f64),
) {
    raster_face_uv(p, s, positive, clip, |px, py, depth, value, _, _| {
        emit(px, py, depth, value)
    })
}

/// [`raster_face`] that also hands `emit` the face parameters `(u, v)` in `[0, 1]` of the
/// covered point (along the face's first and second spanning axes), for attributes
/// interpolated bilinearly over the face like its value: `emit(px, py, depth, value, u, v)`.
#[inline]
pub fn raster_face_uv(
    p: &[DVec3; 4],
    s: &[f64; 4],
    positive: bool,
    clip: &Rect,
    mut emit: impl FnMut(u32, u32, f64, f64, f64, f64),
) {
    // Plain comparisons, cheaper than f64::min / max with their NaN rules (a NaN corner,
    // impossible for a finite view, fails every edge test below and emits nothing).
    let lo = |a: f64, b: f64| if b < a { b } else { a };
    let hi = |a: f64, b: f64| if b > a { b } else { a };
    let xmin = lo(lo(p[0].x, p[1].x), lo(p[2].x, p[3].x));
    let xmax = hi(hi(p[0].x, p[1].x), hi(p[2].x, p[3].x));
    let ymin = lo(lo(p[0].y, p[1].y), lo(p[2].y, p[3].y));
    let ymax = hi(hi(p[0].y, p[1].y), hi(p[2].y, p[3].y));
    let r = Rect::covering(xmin, xmax, ymin, ymax, clip);
    if r.is_empty() {
        return;
    }
    // Edges in canonical order (lower grid corner first): v = 0 and v = 1 run along a,
    // u = 0 and u = 1 run along b.
    let ev0 = Edge::new(p[0], p[1]);
    let ev1 = Edge::new(p[2], p[3]);
    let eu0 = Edge::new(p[0], p[2]);
    let eu1 = Edge::new(p[1], p[3]);
    // Sides: the interior is where E_v0 has the family sign (sigma), E_v1 the opposite;
    // E_u0 has -sigma (det(b, a) = -det(a, b)), E_u1 sigma. Owned: w E > 0, or E == 0 and w = +1,
    // i.e. `E >= 0` for w = +1 and `E < 0` for w = -1.
    let on = |e: f64, w_pos: bool| if w_pos { e >= 0.0 } else { e < 0.0 };
    let (s00, s10, s01, s11) = (s[0], s[1], s[2], s[3]);
    // A bilinear value is a convex combination of the corners; rounding can push it a few ulps
    // outside their range, which matters where a corner sits exactly on the transfer
    // function's last (or first) control point (zero just outside): clamp it back.
    let (s_lo, s_hi) = (
        s00.min(s10).min(s01.min(s11)),
        s00.max(s10).max(s01.max(s11)),
    );
    let (d00, dd_u, dd_v) = (p[0].z, p[1].z - p[0].z, p[2].z - p[0].z);
    for py in r.y0..r.y1 {
        let y = py as f64 + 0.5;
        for px in r.x0..r.x1 {
            let x = px as f64 + 0.5;
            let v0 = ev0.eval(x, y);
            let v1 = ev1.eval(x, y);
            if !(on(v0, positive) && on(v1, !positive)) {
                continue;
            }
            let u0 = eu0.eval(x, y);
            let u1 = eu1.eval(x, y);
            if !(on(u0, !positive) && on(u1, positive)) {
                continue;
            }
            let du = u0 - u1;
            let dv = v0 - v1;
            let u = if du != 0.0 {
                (u0 / du).clamp(0.0, 1.0)
            } else {
                0.5
            };
            let v = if dv != 0.0 {
                (v0 / dv).clamp(0.0, 1.0)
            } else {
                0.5
            };
            let depth = d00 + u * dd_u + v * dd_v;
            // Bilinear face value: (1-u)(1-v) s00 + u(1-v) s10 + (1-u) v s01 + u v s11.
            let value = ((1.0 - v) * (s00 + u * (s10 - s00)) + v * (s01 + u * (s11 - s01)))
                .clamp(s_lo, s_hi);
            emit(px, py, depth, value, u, v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, View};
    use crate::sweep::{vertex_screen, Face};

    /// Counts, per pixel, the faces of one grid plane that cover it, and checks the depth and
    /// value at each hit against the plane's own affine map.
    fn plane_counts(view: &View, normal: usize, at: u32, n: u32) -> Vec<u32> {
        let (w, h) = (view.width, view.height);
        let clip = Rect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let mut count = vec![0u32; (w * h) as usize];
        let positive = family_det(&view.grid_to_screen, normal) > 0.0;
        let (a, b) = Face {
            origin: [0; 3],
            normal,
        }
        .axes();
        for i in 0..n {
            for j in 0..n {
                let mut origin = [0u32; 3];
                origin[normal] = at;
                origin[a] = i;
                origin[b] = j;
                let face = Face { origin, normal };
                let cs = face.corners();
                let p = cs.map(|c| vertex_screen(&view.grid_to_screen, view.screen_offset, c));
                // A linear test field g_a + 2 g_b: the bilinear value must reproduce it.
                let s = cs.map(|c| c[a] as f64 + 2.0 * c[b] as f64);
                raster_face(&p, &s, positive, &clip, |px, py, depth, value| {
                    count[(py * w + px) as usize] += 1;
                    // Recover the grid point from the screen point and check depth and value.
                    let g = view.grid_to_screen.inverse()
                        * (DVec3::new(px as f64 + 0.5, py as f64 + 0.5, depth)
                            - view.screen_offset);
                    assert!((g[normal] - at as f64).abs() < 1e-6, "depth off the plane");
                    assert!(
                        (value - (g[a] + 2.0 * g[b])).abs() < 1e-6,
                        "value {value} at {g:?}"
                    );
                });
            }
        }
        count
    }

    /// Whether pixel centre (px, py) lies strictly inside the projection of the plane's
    /// [0, n]^2 square, by more than `margin` grid units.
    fn strictly_inside(
        view: &View,
        normal: usize,
        at: u32,
        n: u32,
        px: u32,
        py: u32,
        margin: f64,
    ) -> bool {
        let (a, b) = Face {
            origin: [0; 3],
            normal,
        }
        .axes();
        let m = view.grid_to_screen;
        let (ca, cb) = (m.col(a), m.col(b));
        let mut o = [0.0; 3];
        o[normal] = at as f64;
        let o = view.to_screen(DVec3::from_array(o));
        let (x, y) = (px as f64 + 0.5 - o.x, py as f64 + 0.5 - o.y);
        let det = ca.x * cb.y - ca.y * cb.x;
        let u = (x * cb.y - y * cb.x) / det;
        let v = (ca.x * y - ca.y * x) / det;
        u > margin && u < n as f64 - margin && v > margin && v < n as f64 - margin
    }

    fn check_plane(rotate: [f64; 3], size: u32, zoom: f64, n: u32) {
        let cam = Camera {
            size: [size, size],
            rotate,
            zoom,
        };
        let dims = [n as usize + 1; 3];
        let view = View::new(&cam, dims, [1.0; 3]);
        for normal in 0..3 {
            if family_edge_on(&view.grid_to_screen, view.scale, normal) {
                continue;
            }
            for at in [0, n / 2] {
                let count = plane_counts(&view, normal, at, n);
                for py in 0..size {
                    for px in 0..size {
                        let c = count[(py * size + px) as usize];
                        assert!(
                            c <= 1,
                            "double hit at ({px},{py}) rot {rotate:?} family {normal}"
                        );
                        if strictly_inside(&view, normal, at, n, px, py, 1e-9) {
                            assert_eq!(c, 1, "crack at ({px},{py}) rot {rotate:?} family {normal}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn planes_tile_exactly_once_at_many_rotations() {
        for rotate in [
            [0.0, 0.0, 0.0],
            [90.0, 0.0, 0.0],
            [45.0, 45.0, 0.0],
            [0.0, 0.0, 45.0],
            [30.0, 60.0, 10.0],
            [1e-4, 0.0, 0.0],
            [1e-4, 1e-4, 1e-4],
            [0.0, 90.0, 90.0],
        ] {
            check_plane(rotate, 61, 1.0, 8);
        }
    }

    #[test]
    fn centres_on_grid_lines_covered_once() {
        // 9 vertices (8 cells) per axis, D = 8 sqrt(3); zoom so that one cell is exactly 2
        // pixels: s = zoom * 32 / D = 2 puts every vertex at an integer + 0.5 or integer.
        let d = 8.0 * 3f64.sqrt();
        for size in [32u32, 33] {
            let zoom = 2.0 * d / size as f64;
            for rotate in [
                [0.0, 0.0, 0.0],
                [90.0, 0.0, 0.0],
                [0.0, 90.0, 0.0],
                [180.0, 0.0, 90.0],
            ] {
                check_plane(rotate, size, zoom, 8);
            }
        }
    }

    #[test]
    fn random_parallelograms_split_by_a_shared_edge() {
        // Two parallelograms sharing an edge (as two faces of one plane do) never both cover
        // a pixel, and cover every pixel strictly inside their union.
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64)
        };
        for _ in 0..300 {
            let a = DVec3::new(rnd() * 12.0 - 6.0, rnd() * 12.0 - 6.0, 0.0);
            let b = DVec3::new(rnd() * 12.0 - 6.0, rnd() * 12.0 - 6.0, 0.0);
            let o = DVec3::new(16.0 + rnd() * 4.0, 16.0 + rnd() * 4.0, 0.0);
            let det = a.x * b.y - a.y * b.x;
            if det.abs() < 1e-3 {
                continue;
            }
            let clip = Rect {
                x0: 0,
                y0: 0,
                x1: 40,
                y1: 40,
            };
            let mut count = vec![0u32; 1600];
            // The 2 x 3 shared vertices, each computed once, so the shared edge is bit-identical.
            let vert = |i: usize, j: usize| o + a * i as f64 + b * j as f64;
            for k in 0..2 {
                let p = [vert(0, k), vert(1, k), vert(0, k + 1), vert(1, k + 1)];
                raster_face(&p, &[0.0; 4], det > 0.0, &clip, |x, y, _, _| {
                    count[(y * 40 + x) as usize] += 1
                });
            }
            for py in 0..40u32 {
                for px in 0..40u32 {
                    let (x, y) = (px as f64 + 0.5 - o.x, py as f64 + 0.5 - o.y);
                    let u = (x * b.y - y * b.x) / det;
                    let v = (a.x * y - a.y * x) / det;
                    let c = count[(py * 40 + px) as usize];
                    assert!(c <= 1);
                    let m = 1e-9;
                    if u > m && u < 1.0 - m && v > m && v < 2.0 - m {
                        assert_eq!(c, 1, "crack at {px},{py} u {u} v {v}");
                    }
                }
            }
        }
    }

    #[test]
    fn covering_rounds_like_ceil_and_floor() {
        // The integer rounding in `covering` against f64::ceil / floor, at and around
        // half-integers, far outside the clip, and for huge or infinite bounds.
        let clip = Rect {
            x0: 3,
            y0: 0,
            x1: 50,
            y1: 40,
        };
        let want_lo = |v: f64, c: u32| (v - 0.5).ceil().clamp(c as f64, u32::MAX as f64) as u32;
        let want_hi = |v: f64, c: u32| ((v - 0.5).floor() + 1.0).clamp(0.0, c as f64) as u32;
        let mut vals = vec![
            -1e300,
            -7.3,
            -0.5,
            0.0,
            1e20,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for i in -40..240 {
            let v = i as f64 * 0.25;
            vals.extend([v, v + 1e-12, v - 1e-12]);
        }
        for &a in &vals {
            for &b in &[a, a + 0.3, a + 2.0, 1e300] {
                let r = Rect::covering(a, b, a, b, &clip);
                if a <= b {
                    let want = Rect {
                        x0: want_lo(a, clip.x0),
                        y0: want_lo(a, clip.y0),
                        x1: want_hi(b, clip.x1),
                        y1: want_hi(b, clip.y1),
                    };
                    assert_eq!(r, want, "box [{a}, {b}]");
                }
            }
        }
    }

    #[test]
    fn edge_on_families_are_detected() {
        let cam = Camera {
            size: [32, 32],
            rotate: [0.0, 0.0, 0.0],
            zoom: 1.0,
        };
        let view = View::new(&cam, [5, 5, 5], [1.0; 3]);
        assert!(family_edge_on(&view.grid_to_screen, view.scale, 0));
        assert!(family_edge_on(&view.grid_to_screen, view.scale, 1));
        assert!(!family_edge_on(&view.grid_to_screen, view.scale, 2));
    }
}
