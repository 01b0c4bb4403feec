//! A leaf's outline on the screen, row by row: which pixels of a band of image rows may see
//! the leaf at all, so that the lanes set up no rays for blocks that lie wholly outside it.
//!
//! The projection of a box is the convex hull of its eight projected corners, and the
//! outline of a parallelepiped is made of projected edges. So the part of the hull inside
//! a horizontal band `ya <= y <= yb` spans, in `x`, the corners inside the band and the
//! points where the twelve projected edges cross the band's two lines (an edge that is not
//! on the outline crosses them inside the hull, so it widens nothing). A pixel whose centre
//! lies farther than [`MARGIN`] outside the hull has a ray that misses the box by more than
//! rounding, hence no crossing of the leaf (the rays' own test, [`super::rays`], keeps
//! crossings on the closed box, and the plan's rectangle uses the same margin).

use crate::camera::View;
use crate::plan::leaf_corners_on_screen;
use crate::raster::{Rect, BOX_MARGIN};
use przsweep_octree::layout::Leaf;

/// How far outside the hull (pixels) a centre may lie and still be counted in: the
/// rasterizer's margin, widened by far more than the rounding of the corners and of the
/// edge crossings (relative 1e-15 of coordinates below 2^32).
const MARGIN: f64 = BOX_MARGIN + 1e-3;

/// The leaf's eight corners on the screen (`x`, `y` in pixels, centres at `p + 0.5`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outline {
    corners: [[f64; 2]; 8],
}

impl Outline {
    /// The outline of `leaf` under `view`.
    pub fn new(view: &View, leaf: &Leaf) -> Outline {
        let corners = leaf_corners_on_screen(view, leaf).map(|s| [s.x, s.y]);
        Outline { corners }
    }

    /// The columns `x0..x1` of `rows` whose pixels may see the leaf (clipped to `rows`'
    /// columns; empty when none may).
    pub fn columns(&self, rows: Rect) -> (u32, u32) {
        let ya = f64::from(rows.y0) + 0.5 - MARGIN;
        let yb = f64::from(rows.y1) - 0.5 + MARGIN;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for c in &self.corners {
            if ya <= c[1] && c[1] <= yb {
                (lo, hi) = (lo.min(c[0]), hi.max(c[0]));
            }
        }
        for c in 0..8usize {
            for a in 0..3 {
                let d = c | (1 << a);
                if d == c {
                    continue;
                }
                let (p, q) = (self.corners[c], self.corners[d]);
                for y in [ya, yb] {
                    // Where the edge p-q crosses the line (its ends on both sides).
                    if (p[1] - y) * (q[1] - y) < 0.0 {
                        let x = p[0] + (y - p[1]) / (q[1] - p[1]) * (q[0] - p[0]);
                        (lo, hi) = (lo.min(x), hi.max(x));
                    }
                }
            }
        }
        let r = Rect::covering(lo - MARGIN, hi + MARGIN, ya, yb, &rows);
        if r.is_empty() {
            (rows.x0, rows.x0)
        } else {
            (r.x0, r.x1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, View};
    use crate::traverse::rays::LeafPlanes;
    use crate::traverse::Crossings;
    use przsweep_octree::layout::Layout;

    /// Every pixel whose ray keeps a crossing of a leaf lies in the outline's columns of its
    /// row, over many leaves and views (including axis-aligned ones, where rays run in the
    /// leaves' boundary planes), and the outline is not just the whole rectangle.
    #[test]
    fn every_pixel_that_sees_the_leaf_is_inside_its_columns() {
        let dims = [21, 17, 13];
        let layout = Layout::new(dims, 4);
        let mut narrower = 0;
        for rotate in [
            [30.0, 45.0, 0.0],
            [-20.0, 135.0, 70.0],
            [0.0, 0.0, 0.0],
            [0.0, 90.0, 0.0],
            [90.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
        ] {
            let cam = Camera {
                size: [53, 41],
                rotate,
                zoom: 1.3,
            };
            let view = View::new(&cam, dims, przsweep_octree::Axes::default());
            for leaf in layout.leaves() {
                let outline = Outline::new(&view, leaf);
                let planes = LeafPlanes::new(&view, leaf, Crossings::All);
                for py in 0..view.height {
                    let row = Rect {
                        x0: 0,
                        y0: py,
                        x1: view.width,
                        y1: py + 1,
                    };
                    let (x0, x1) = outline.columns(row);
                    if x1 - x0 < view.width {
                        narrower += 1;
                    }
                    for px in 0..view.width {
                        let (o, d) = view.grid_ray(px, py);
                        let sees = planes.in_edge_on_slabs(o)
                            && planes.families.iter().any(|f| {
                                let r = planes.run(f, o, d);
                                r.end > r.first
                            });
                        assert!(
                            !sees || (x0..x1).contains(&px),
                            "{rotate:?} leaf {:?} pixel ({px}, {py}) sees it, columns {x0}..{x1}",
                            leaf.cell_lo
                        );
                    }
                }
            }
        }
        assert!(
            narrower > 1000,
            "the outline never narrowed a row ({narrower})"
        );
    }
}
