//! The one boundary rule: which cell, face and leaf owns a point of space, decided from the
//! grid's global lattice coordinates.
//!
//! Every point `g` of grid space (vertex `(i, j, k)` at `g = (i, j, k)`) belongs to the cell
//! whose half-open box `[i, i + 1) x [j, j + 1) x [k, k + 1)` contains it, `i = floor(g.x)`
//! and so on, and to nothing when that cell is outside the grid (`0 <= i < nx - 1`). So the
//! grid's lower outer faces (`g.x = 0`, ...) are inside and its upper ones (`g.x = nx - 1`)
//! outside, a leaf owns the points of its cells' half-open union, and a ray lying in a plane
//! shared by two cells (or two leaves, or two ranks' leaves) belongs to the upper one only.
//!
//! A pixel's ray is computed once, in grid coordinates, by [`crate::camera::View::grid_ray`]
//! (`g(t) = o + t d`, `t` the depth). Its crossing with the grid plane `g_f = c` is at
//! `t = (c - o_f) / d_f` ([`plane_crossing`]), with in-plane coordinates `(g_a, g_b)`, `a, b`
//! the other two axes; planes with `d_f = 0` are edge-on and have no crossings. The ray's
//! segments are the pieces between consecutive crossings, and a segment belongs to the cell
//! (and leaf) that owns its interior points under the half-open rule above. So a leaf must see
//! every crossing that bounds one of its segments, and only those:
//!
//! - along an axis `a` the ray runs inside (`d_a = 0`) its coordinate `o_a` is the same at
//!   every crossing, and the half-open rule decides: the ray is in the slab
//!   `[lo, hi)` ([`in_slab`]) or not, for all its crossings at once;
//! - along an axis the ray moves along (`d_a != 0`) a crossing on a face's edge bounds segments
//!   on both sides of that edge, so it is given to the faces on both sides: the face square is
//!   closed there, `[o_a, o_a + 1]` ([`face_owns`]).
//!
//! A crossing given to two faces of one plane in one leaf is two crossings at one depth: a
//! segment of zero length between them, which adds nothing. The same arithmetic for the same
//! pixel and plane gives the same numbers in every face, leaf, schedule, rank and engine, so
//! the decisions agree everywhere; where a view makes rays run exactly inside grid planes (a
//! direction component exactly 0, see [`crate::camera::SNAP`]) nothing depends on rounding.
//!
//! Consequence: a constant field with extinction `tau` gives `1 - exp(-tau chord)` at every
//! pixel whose ray meets the grid's half-open box, and nothing elsewhere; a pixel centre on
//! the silhouette is either wholly in (its ray runs inside a lower outer face) or wholly out.

use crate::sweep::face_axes;
use glam::DVec3;

/// The crossing of the ray `origin + t dir` (grid coordinates) with the grid plane
/// `g[normal] = c`: `(t, g_a, g_b)` with `(a, b) = face_axes(normal)`. `inv` is
/// `1 / dir[normal]` (non-zero direction component).
///
/// `t = (c - o_f) inv`, `g_a = o_a + t d_a`: the only formula any engine uses for a crossing.
#[inline(always)]
pub fn plane_crossing(
    origin: DVec3,
    dir: DVec3,
    inv: f64,
    normal: usize,
    c: f64,
) -> (f64, f64, f64) {
    let (a, b) = face_axes(normal);
    let t = (c - origin[normal]) * inv;
    (t, origin[a] + t * dir[a], origin[b] + t * dir[b])
}

/// Whether the face with lowest corner `(oa, ob)` in its plane owns the crossing at in-plane
/// coordinates `(ga, gb)`: `oa <= ga <= oa + 1` where `closed[0]` (the ray moves along `a`),
/// `oa <= ga < oa + 1` where not (it runs inside the planes of `a`), and the same along `b`.
#[inline(always)]
pub fn face_owns(oa: f64, ob: f64, ga: f64, gb: f64, closed: [bool; 2]) -> bool {
    covers(oa, ga, closed[0]) && covers(ob, gb, closed[1])
}

/// `o <= g <= o + 1` if `closed`, else `o <= g < o + 1`.
#[inline(always)]
pub fn covers(o: f64, g: f64, closed: bool) -> bool {
    o <= g && (g < o + 1.0 || (closed && g == o + 1.0))
}

/// Per axis, whether face squares are closed along it: the ray moves along it (`d != 0`).
#[inline]
pub fn closed_axes(dir: DVec3) -> [bool; 3] {
    [dir.x != 0.0, dir.y != 0.0, dir.z != 0.0]
}

/// Whether a ray that runs inside the planes `g_a = const` at coordinate `o` (its direction
/// component along `a` is exactly zero) is inside the half-open slab `[lo, hi)`.
#[inline(always)]
pub fn in_slab(lo: f64, hi: f64, o: f64) -> bool {
    lo <= o && o < hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_open_along_still_axes_closed_along_moving_ones() {
        // Crossings on the shared edges and corners of a 3x3 block of faces of one plane.
        let owners = |ga: f64, gb: f64, closed: [bool; 2]| -> Vec<(u32, u32)> {
            (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .filter(|&(i, j)| face_owns(i as f64, j as f64, ga, gb, closed))
                .collect()
        };
        // A ray inside the planes of both axes: exactly one owner, the upper cell.
        let still = [
            (1.0, 1.0),
            (1.0, 1.5),
            (1.5, 2.0),
            (2.0, 2.0),
            (0.0, 0.0),
            (3.0, 1.0),
        ];
        for (ga, gb) in still {
            let o = owners(ga, gb, [false, false]);
            let inside = (0.0..3.0).contains(&ga) && (0.0..3.0).contains(&gb);
            assert_eq!(o.len(), usize::from(inside), "({ga}, {gb}): {o:?}");
            if inside {
                assert_eq!(o[0], (ga.floor() as u32, gb.floor() as u32));
            }
        }
        // Moving along a: both faces beside an edge of a, one beside an edge of b.
        assert_eq!(owners(1.0, 1.5, [true, false]), vec![(0, 1), (1, 1)]);
        assert_eq!(owners(1.5, 1.0, [true, false]), vec![(1, 1)]);
        assert_eq!(owners(3.0, 0.5, [true, false]), vec![(2, 0)]);
        // Moving along both: the four faces at a corner.
        assert_eq!(owners(1.0, 2.0, [true, true]).len(), 4);
        assert!(owners(3.5, 1.0, [true, true]).is_empty());
    }

    #[test]
    fn crossing_is_on_its_plane() {
        let o = DVec3::new(0.3, 4.0, -2.0);
        let d = DVec3::new(0.5, 0.0, 0.8);
        let (t, ga, gb) = plane_crossing(o, d, 1.0 / d.z, 2, 3.0);
        assert!((o.z + t * d.z - 3.0).abs() < 1e-12);
        assert_eq!((ga, gb), (o.x + t * d.x, o.y));
        // A ray inside a plane keeps that coordinate exactly at every crossing.
        for c in 0..5 {
            let (_, ga, _) = plane_crossing(o, d, 1.0 / d.x, 0, c as f64);
            assert_eq!(ga, 4.0);
        }
        assert!(in_slab(4.0, 8.0, o.y) && !in_slab(0.0, 4.0, o.y));
    }
}
