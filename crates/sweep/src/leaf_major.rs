//! The leaves schedule of one process where the lanes apply (the traversal, unshaded,
//! unclipped, compositing, an end-value integrator): every leaf is read once, front to back,
//! and its pixels are split among the threads in bands of image rows, each band composited
//! straight into the image behind what the leaves in front left there. The next leaf is read
//! while the threads traverse this one. So nothing is read twice (as tiles read a leaf once
//! per tile it meets) and no leaf needs an image of its own (as partial images do).
//!
//! Every pixel still meets its leaves in the plan's front-to-back order with the same lane
//! arithmetic as a tile walk, so the image is the tiles schedule's up to the lanes' grouping
//! (a block's truncation degree is chosen for its sixteen lanes together: within 5e-9).

use crate::integrate::Rgba;
use crate::leaf_sweep::{EndValueKind, PlainIntegrand};
use crate::modes::RenderMode;
use crate::plan::LeafPlan;
use crate::raster::Rect;
use crate::render::{RenderContext, TfTables, OPAQUE_ALPHA};
use crate::segments::LeafSamples;
use crate::stats::RenderStats;
use crate::traverse::simd::{traverse_leaf_lanes, LaneIsa, LaneLeaf};
use crate::traverse::{Engine, LeafPass, TraverseCounts};
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::Error;
use rayon::prelude::*;

/// Image rows per band: a task of one thread within one leaf.
const BAND_ROWS: u32 = 8;

/// The end-value integrator whose lanes render `cx` in place, or `None` when `cx` needs
/// something the lanes do not do (the vertex sweep, shading, a clip region, another mode,
/// `trilinear`): then the leaves schedule takes partial images.
pub(crate) fn lanes_kind(cx: &RenderContext) -> Option<EndValueKind> {
    let plain = cx.engine == Engine::Traverse
        && cx.shading.is_none()
        && cx.clip.is_none()
        && cx.mode == RenderMode::Composite;
    match (plain, PlainIntegrand::of(cx.integrator)) {
        (true, PlainIntegrand::EndValues(kind)) => Some(kind),
        _ => None,
    }
}

/// Reads leaf `id` into `buf` (the store's pages released once copied) and checks its size.
fn read_leaf(source: &dyn BrickSource, id: usize, buf: &mut Vec<f32>) -> Result<(), Error> {
    source.will_need(id);
    let read = source.read_leaf(id, buf);
    source.release(id);
    read?;
    let leaf = source.layout().leaf(id);
    if buf.len() != leaf.padded_len() {
        return Err(Error::new(
            &source.info().path,
            format!(
                "leaf {id}: {} samples, expected {}",
                buf.len(),
                leaf.padded_len()
            ),
        ));
    }
    Ok(())
}

/// Whether every pixel of `rect` in `accum` (an image `width` pixels wide) is opaque. Scans
/// row by row and stops at the first pixel that is not, which in a render that is not yet
/// opaque comes early.
fn all_opaque(accum: &[Rgba], width: usize, rect: Rect) -> bool {
    (rect.y0..rect.y1).all(|y| {
        let row = y as usize * width;
        accum[row + rect.x0 as usize..row + rect.x1 as usize]
            .iter()
            .all(|p| p[3] >= OPAQUE_ALPHA)
    })
}

/// Renders `plans` (front to back) of `cx` with the lanes of `kind` into `accum`, the
/// whole image, on the current rayon pool; `tick` is called once per leaf.
pub(crate) fn render_leaves_in_place(
    cx: &RenderContext,
    kind: EndValueKind,
    plans: &[LeafPlan],
    tables: &TfTables,
    accum: &mut [Rgba],
    tick: &(dyn Fn() + Sync),
) -> Result<RenderStats, Error> {
    let (source, view) = (cx.source, cx.view);
    let width = view.width as usize;
    let pass = LeafPass::new(Engine::Traverse, cx.integrator, view);
    let lane_kind = kind.lanes();
    let isa = LaneIsa::best();
    let mut stats = RenderStats::default();
    let (mut cur, mut next) = (Vec::new(), Vec::new());
    if let Some(first) = plans.first() {
        read_leaf(source, first.id, &mut cur)?;
    }
    for (k, plan) in plans.iter().enumerate() {
        let upcoming = plans.get(k + 1);
        let opaque = all_opaque(accum, width, plan.rect);
        let traverse = |accum: &mut [Rgba]| -> TraverseCounts {
            if opaque {
                return TraverseCounts::default();
            }
            let leaf = source.layout().leaf(plan.id);
            let samples = LeafSamples::new(&cur, leaf).expect("size checked by read_leaf");
            let r = plan.rect;
            let rows = &mut accum[r.y0 as usize * width..r.y1 as usize * width];
            rows.par_chunks_mut(BAND_ROWS as usize * width)
                .enumerate()
                .map(|(b, band)| {
                    let y0 = r.y0 + b as u32 * BAND_ROWS;
                    let rect = Rect {
                        x0: 0,
                        y0,
                        x1: view.width,
                        y1: (y0 + BAND_ROWS).min(r.y1),
                    };
                    let lanes = LaneLeaf {
                        view,
                        samples: &samples,
                        tf: tables.lanes(),
                        kind: lane_kind,
                        crossings: pass.crossings,
                        clip: r.intersect(&rect),
                        rect,
                    };
                    traverse_leaf_lanes(&lanes, band, isa)
                })
                .reduce(TraverseCounts::default, |mut a, b| {
                    a += b;
                    a
                })
        };
        // The next leaf is read while this one is traversed.
        let (read, counts) = rayon::join(
            || upcoming.map(|p| read_leaf(source, p.id, &mut next)),
            || traverse(accum),
        );
        if let Some(read) = read {
            read?;
        }
        if opaque {
            stats.leaves_skipped_opaque += 1;
        } else {
            stats.leaves_rendered += 1;
            stats.crossings += counts.crossings;
            stats.segments += counts.segments;
        }
        std::mem::swap(&mut cur, &mut next);
        tick();
    }
    Ok(stats)
}

#[cfg(test)]
#[path = "leaf_major_tests.rs"]
mod tests;
