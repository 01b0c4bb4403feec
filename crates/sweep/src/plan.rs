//! Which leaves a render reads and over which pixels: the leaves in front-to-back visibility
//! order with their screen rectangles, less those that cannot contribute (the transfer
//! function's extinction is zero on their value range, or, in a `mip` / `minip` render, no
//! pixel under them can change, or they lie outside the clip region).

use crate::camera::View;
use crate::integrate::IntegratorKind;
use crate::lists::{ListEntry, PixelLists};
use crate::modes::RenderMode;
use crate::raster::{Rect, BOX_MARGIN};
use crate::render::RenderContext;
use crate::sweep::vertex_screen;
use crate::transfer::TransferFunction;
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::layout::Leaf;

/// A non-empty leaf to render and the pixels its projection may cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LeafPlan {
    /// Leaf id in the layout.
    pub id: usize,
    /// Pixels whose centres may lie in the leaf's projection (clipped to the image).
    pub rect: Rect,
}

/// The screen positions (pixels, depth) of `leaf`'s eight corners: corner `c` has the upper
/// coordinate along axis `a` where bit `a` of `c` is set.
pub(crate) fn leaf_corners_on_screen(view: &View, leaf: &Leaf) -> [glam::DVec3; 8] {
    std::array::from_fn(|c| {
        let g: [u32; 3] = std::array::from_fn(|a| {
            if (c >> a) & 1 == 1 {
                leaf.cell_hi[a]
            } else {
                leaf.cell_lo[a]
            }
        });
        vertex_screen(&view.grid_to_screen, view.screen_offset, g)
    })
}

/// The pixels whose centres may lie in the projection of `leaf` (the 8 corners' bounding box,
/// widened by [`BOX_MARGIN`]).
pub fn leaf_screen_rect(view: &View, leaf: &Leaf) -> Rect {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in leaf_corners_on_screen(view, leaf) {
        (xmin, xmax, ymin, ymax) = (xmin.min(s.x), xmax.max(s.x), ymin.min(s.y), ymax.max(s.y));
    }
    let image = Rect {
        x0: 0,
        y0: 0,
        x1: view.width,
        y1: view.height,
    };
    // Widened like a face's box (raster.rs): a pixel centre on the leaf's outline may belong
    // to it by the boundary rule even where rounding puts the corner a hair beyond it.
    let m = BOX_MARGIN;
    Rect::covering(xmin - m, xmax + m, ymin - m, ymax + m, &image)
}

/// The non-empty leaves in front-to-back order with their screen rectangles, and the number
/// of leaves skipped because the transfer function is zero on their value range (a
/// composite render; see [`plan_leaves_in`]).
pub fn plan_leaves(
    source: &dyn BrickSource,
    view: &View,
    tf: &TransferFunction,
) -> (Vec<LeafPlan>, u64) {
    let p = plan_leaves_in(&RenderContext::plain(
        source,
        view,
        tf,
        IntegratorKind::Exact,
    ));
    (p.plans, p.skipped_empty)
}

/// The leaves a render of `cx` visits, and those it leaves out before reading them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LeafPlanning {
    /// The leaves to render, front to back, with their screen rectangles.
    pub plans: Vec<LeafPlan>,
    /// Leaves left out because the transfer function's extinction is zero on their value
    /// range (compositing only: a `mip` pixel shows the colour of the largest value even
    /// where that colour is zero).
    pub skipped_empty: u64,
    /// Leaves left out because they lie entirely outside the clip region.
    pub clipped: u64,
}

/// The leaves of a render of `cx` in front-to-back order (see [`LeafPlanning`]).
pub fn plan_leaves_in(cx: &RenderContext) -> LeafPlanning {
    plan_leaves_with(cx.source, cx.view, &LeafTable::new(cx))
}

/// The part of planning that does not depend on the view: which leaves a render with these
/// settings (transfer function, mode, clip region) can leave out before reading them. Made
/// once for a sequence of views of the same settings (an orbit's frames) and used by
/// [`plan_leaves_with`] for each view.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LeafTable {
    /// Per leaf id: rendered (not empty, not clipped).
    keep: Vec<bool>,
    /// Leaves left out because the transfer function's extinction is zero on their range.
    skipped_empty: u64,
    /// Leaves left out because they lie entirely outside the clip region.
    clipped: u64,
}

impl LeafTable {
    /// The table of the settings of `cx` (its view is not used).
    pub fn new(cx: &RenderContext) -> LeafTable {
        let layout = cx.source.layout();
        let n = layout.leaves().len();
        let mut table = LeafTable {
            keep: vec![true; n],
            skipped_empty: 0,
            clipped: 0,
        };
        for (id, keep) in table.keep.iter_mut().enumerate() {
            let leaf = layout.leaf(id);
            if let Some(region) = cx.clip {
                if region.box_outside(leaf.cell_lo.map(f64::from), leaf.cell_hi.map(f64::from)) {
                    table.clipped += 1;
                    *keep = false;
                    continue;
                }
            }
            let (lo, hi) = cx.source.leaf_range(id);
            if cx.mode.is_composite() && cx.tf.is_zero_on(lo as f64, hi as f64) {
                table.skipped_empty += 1;
                *keep = false;
            }
        }
        table
    }
}

/// The leaves of `table` that `view` sees, front to back, with their screen rectangles.
pub fn plan_leaves_with(source: &dyn BrickSource, view: &View, table: &LeafTable) -> LeafPlanning {
    let layout = source.layout();
    let mut out = LeafPlanning {
        plans: Vec::new(),
        skipped_empty: table.skipped_empty,
        clipped: table.clipped,
    };
    for id in layout.leaves_front_to_back(view.ray_dir_grid.to_array()) {
        if !table.keep.get(id).copied().unwrap_or(false) {
            continue;
        }
        let rect = leaf_screen_rect(view, layout.leaf(id));
        if !rect.is_empty() {
            out.plans.push(LeafPlan { id, rect });
        }
    }
    out
}

/// Whether no pixel of `clip` can change under leaf `id` in a `mip` / `minip` render: at
/// every pixel the state is [`RenderMode::settled`] for the leaf's value range, or the ray
/// passes clear of the leaf's box (never for the other modes).
pub(crate) fn mode_settled<E: ListEntry>(
    mode: RenderMode,
    source: &dyn BrickSource,
    view: &View,
    id: usize,
    clip: Rect,
    lists: &PixelLists<E>,
) -> bool {
    if !matches!(mode, RenderMode::Mip | RenderMode::Minip) {
        return false;
    }
    let (lo, hi) = source.leaf_range(id);
    let (lo, hi) = (f64::from(lo), f64::from(hi));
    let leaf = source.layout().leaf(id);
    let r = lists.rect();
    let colors = lists.colors();
    (clip.y0..clip.y1).all(|y| {
        let row = (y - r.y0) as usize * r.width() as usize;
        (clip.x0..clip.x1).all(|x| {
            mode.settled(&colors[row + (x - r.x0) as usize], lo, hi) || {
                let (o, d) = view.grid_ray(x, y);
                ray_clear_of_leaf(o, d, leaf)
            }
        })
    })
}

/// Whether the ray `o + t d` (grid coordinates) passes at least `1e-6` grid units clear of
/// the leaf's box `[cell_lo, cell_hi]` (slab method on the widened box; a ray that grazes
/// the box counts as meeting it).
fn ray_clear_of_leaf(o: glam::DVec3, d: glam::DVec3, leaf: &Leaf) -> bool {
    const MARGIN: f64 = 1e-6;
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let (lo, hi) = (
            f64::from(leaf.cell_lo[a]) - MARGIN,
            f64::from(leaf.cell_hi[a]) + MARGIN,
        );
        if d[a] == 0.0 {
            if o[a] < lo || o[a] > hi {
                return true;
            }
        } else {
            let (u, v) = ((lo - o[a]) / d[a], (hi - o[a]) / d[a]);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
        }
    }
    t1 < t0
}
