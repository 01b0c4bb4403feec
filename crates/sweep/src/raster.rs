//! Rasterization of one grid face: the pixels whose rays cross the face, with the depth and
//! the bilinear face value of each crossing.
//!
//! Under the orthographic view a face projects to a parallelogram; its corners' screen
//! positions ([`crate::sweep::vertex_screen`]) only bound the candidate pixels. Which pixel a
//! face owns is decided by the boundary rule of [`crate::lattice`]: the pixel's ray
//! ([`View::grid_ray`]) crosses the face's plane at in-plane grid coordinates `(g_a, g_b)`
//! ([`plane_crossing`]), and the face owns the crossing when they fall in its square, closed
//! along axes the ray moves along and half-open along axes it runs inside ([`face_owns`]).
//! Every face of a plane computes the same crossing for the same pixel, whatever the leaf or
//! tile the face is swept in, so the decisions agree everywhere.
//!
//! The face's own coordinates are `u = g_a - o_a`, `v = g_b - o_b` in `[0, 1]`; the depth is
//! the crossing's `t` and the face value bilinear in `(u, v)` (exact for an orthographic view).

use crate::camera::View;
use crate::lattice::{closed_axes, face_owns, plane_crossing};
use crate::sweep::Face;
use glam::DVec3;

/// A half-open rectangle of pixels: columns `x0..x1`, rows `y0..y1`. Serde gives it the
/// four fields in this order, so a message can carry it as it carries four `u32`s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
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

    /// The smallest rectangle holding both (both non-empty).
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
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

/// Candidate pixels are taken from the corners' screen box widened by this many pixels,
/// so that rounding of the corners never hides a pixel the boundary rule gives the face.
pub const BOX_MARGIN: f64 = 1e-6;

/// The crossings of `face` that the boundary rule gives it, among the pixels of `clip`:
/// calls `emit(px, py, depth, value, u, v)` for each, `(u, v)` in `[0, 1]` along the face's
/// first and second spanning axes.
///
/// `p` are the corners' screen positions in the order (00, 10, 01, 11) of
/// [`Face::corners`] (they bound the candidates), `s` their samples, `inv` the reciprocal of
/// the ray direction's component along the face normal (the caller skips edge-on families,
/// [`View::edge_on`]).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn raster_face_uv(
    view: &View,
    face: &Face,
    p: &[DVec3; 4],
    s: &[f64; 4],
    inv: f64,
    clip: &Rect,
    mut emit: impl FnMut(u32, u32, f64, f64, f64, f64),
) {
    // Plain comparisons, cheaper than f64::min / max with their NaN rules.
    let lo = |a: f64, b: f64| if b < a { b } else { a };
    let hi = |a: f64, b: f64| if b > a { b } else { a };
    let xmin = lo(lo(p[0].x, p[1].x), lo(p[2].x, p[3].x)) - BOX_MARGIN;
    let xmax = hi(hi(p[0].x, p[1].x), hi(p[2].x, p[3].x)) + BOX_MARGIN;
    let ymin = lo(lo(p[0].y, p[1].y), lo(p[2].y, p[3].y)) - BOX_MARGIN;
    let ymax = hi(hi(p[0].y, p[1].y), hi(p[2].y, p[3].y)) + BOX_MARGIN;
    let r = Rect::covering(xmin, xmax, ymin, ymax, clip);
    if r.is_empty() {
        return;
    }
    let normal = face.normal;
    let (a, b) = face.axes();
    let moving = closed_axes(view.ray_dir_grid);
    let closed = [moving[a], moving[b]];
    let (oa, ob) = (face.origin[a] as f64, face.origin[b] as f64);
    let c = face.origin[normal] as f64;
    let (s00, s10, s01, s11) = (s[0], s[1], s[2], s[3]);
    // A bilinear value is a convex combination of the corners; rounding can push it a few ulps
    // outside their range, which matters where a corner sits exactly on the transfer
    // function's last (or first) control point (zero just outside): clamp it back.
    let (s_lo, s_hi) = (
        s00.min(s10).min(s01.min(s11)),
        s00.max(s10).max(s01.max(s11)),
    );
    for py in r.y0..r.y1 {
        for px in r.x0..r.x1 {
            let (origin, dir) = view.grid_ray(px, py);
            let (t, ga, gb) = plane_crossing(origin, dir, inv, normal, c);
            if !face_owns(oa, ob, ga, gb, closed) {
                continue;
            }
            let (u, v) = (ga - oa, gb - ob);
            // Bilinear face value: (1-u)(1-v) s00 + u(1-v) s10 + (1-u) v s01 + u v s11.
            let value = ((1.0 - v) * (s00 + u * (s10 - s00)) + v * (s01 + u * (s11 - s01)))
                .clamp(s_lo, s_hi);
            emit(px, py, t, value, u, v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rect_serialises_as_its_four_fields() {
        let r = Rect {
            x0: 1,
            y0: 2,
            x1: 30,
            y1: 40,
        };
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(text, r#"{"x0":1,"y0":2,"x1":30,"y1":40}"#);
        assert_eq!(serde_json::from_str::<Rect>(&text).unwrap(), r);
    }
    use crate::camera::{Camera, View};
    use crate::sweep::vertex_screen;

    /// Per pixel, the depths of the hits of the faces of one grid plane that cover it, checking
    /// the depth and value at each hit against the plane's own affine map.
    fn plane_hits(view: &View, normal: usize, at: u32, n: u32) -> Vec<Vec<f64>> {
        let (w, h) = (view.width, view.height);
        let clip = Rect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let mut hits = vec![Vec::new(); (w * h) as usize];
        let inv = 1.0 / view.ray_dir_grid[normal];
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
                raster_face_uv(
                    view,
                    &face,
                    &p,
                    &s,
                    inv,
                    &clip,
                    |px, py, depth, value, _, _| {
                        hits[(py * w + px) as usize].push(depth);
                        // Recover the grid point from the screen point and check depth and value.
                        let g = view.grid_to_screen.inverse()
                            * (DVec3::new(px as f64 + 0.5, py as f64 + 0.5, depth)
                                - view.screen_offset);
                        assert!((g[normal] - at as f64).abs() < 1e-6, "depth off the plane");
                        assert!(
                            (value - (g[a] + 2.0 * g[b])).abs() < 1e-6,
                            "value {value} at {g:?}"
                        );
                    },
                );
            }
        }
        hits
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
            if view.edge_on(normal) {
                continue;
            }
            for at in [0, n / 2] {
                let hits = plane_hits(&view, normal, at, n);
                for py in 0..size {
                    for px in 0..size {
                        // Two or four faces may share a crossing on their common edge or
                        // corner (lattice.rs): always one depth, a segment of zero length.
                        let h = &hits[(py * size + px) as usize];
                        let spread = h.iter().fold(0.0f64, |m, &d| m.max((d - h[0]).abs()));
                        assert!(
                            h.len() <= 4 && spread <= 1e-9,
                            "double hit at ({px},{py}) rot {rotate:?} family {normal}: {h:?}"
                        );
                        if strictly_inside(&view, normal, at, n, px, py, 1e-9) {
                            assert!(
                                !h.is_empty(),
                                "crack at ({px},{py}) rot {rotate:?} family {normal}"
                            );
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
        assert!(view.edge_on(0));
        assert!(view.edge_on(1));
        assert!(!view.edge_on(2));
    }
}
