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

/// Whether every pixel of `rect` in `accum` (the pixels of `target`) is opaque. Scans row
/// by row and stops at the first pixel that is not, which in a render that is not yet opaque
/// comes early.
fn all_opaque(accum: &[Rgba], target: Rect, rect: Rect) -> bool {
    let w = target.width() as usize;
    (rect.y0..rect.y1).all(|y| {
        let row = (y - target.y0) as usize * w;
        let (a, b) = (
            (rect.x0 - target.x0) as usize,
            (rect.x1 - target.x0) as usize,
        );
        accum[row + a..row + b].iter().all(|p| p[3] >= OPAQUE_ALPHA)
    })
}

/// Image rows per band for a leaf `rows` high on `threads` threads: about eight bands per
/// thread (so that the last band of a leaf keeps a thread idle only briefly), an even number
/// (two rows of lane blocks), at least 2 and at most 16.
fn band_rows(rows: u32, threads: usize) -> u32 {
    let per = rows.div_ceil(8 * threads.max(1) as u32);
    (per.div_ceil(2) * 2).clamp(2, 16)
}

/// Renders the leaves of `plans` (front to back) of `cx` that meet `target` with the lanes of
/// `kind`, compositing into `accum`, the pixels of `target` (rows top to bottom, behind what
/// they hold). With `parallel`, the bands of each leaf run on the current rayon pool and the
/// next leaf is read meanwhile; else everything runs on the calling thread. `tick` is called
/// once per leaf that meets `target`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn render_leaves_in_place(
    cx: &RenderContext,
    kind: EndValueKind,
    plans: &[LeafPlan],
    tables: &TfTables,
    target: Rect,
    accum: &mut [Rgba],
    parallel: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<RenderStats, Error> {
    let (source, view) = (cx.source, cx.view);
    let width = target.width() as usize;
    let pass = LeafPass::new(Engine::Traverse, cx.integrator, view);
    let lane_kind = kind.lanes();
    let isa = LaneIsa::best();
    let threads = if parallel {
        rayon::current_num_threads()
    } else {
        1
    };
    let visible: Vec<(LeafPlan, Rect)> = plans
        .iter()
        .map(|p| (*p, p.rect.intersect(&target)))
        .filter(|(_, clip)| !clip.is_empty())
        .collect();
    let mut stats = RenderStats::default();
    let (mut cur, mut next) = (Vec::new(), Vec::new());
    if let Some((first, _)) = visible.first() {
        read_leaf(source, first.id, &mut cur)?;
    }
    for (k, &(plan, clip)) in visible.iter().enumerate() {
        let upcoming = visible.get(k + 1).map(|(p, _)| p.id);
        let opaque = all_opaque(accum, target, clip);
        let band_h = band_rows(clip.height(), threads);
        let traverse = |accum: &mut [Rgba]| -> TraverseCounts {
            if opaque {
                return TraverseCounts::default();
            }
            let leaf = source.layout().leaf(plan.id);
            let samples = LeafSamples::new(&cur, leaf).expect("size checked by read_leaf");
            let rows =
                (clip.y0 - target.y0) as usize * width..(clip.y1 - target.y0) as usize * width;
            let band = |(b, pixels): (usize, &mut [Rgba])| {
                let y0 = clip.y0 + b as u32 * band_h;
                let rect = Rect {
                    x0: target.x0,
                    y0,
                    x1: target.x1,
                    y1: (y0 + band_h).min(clip.y1),
                };
                let lanes = LaneLeaf {
                    view,
                    samples: &samples,
                    tf: tables.lanes(),
                    kind: lane_kind,
                    crossings: pass.crossings,
                    clip: clip.intersect(&rect),
                    rect,
                };
                traverse_leaf_lanes(&lanes, pixels, isa)
            };
            let add = |mut a: TraverseCounts, b: TraverseCounts| {
                a += b;
                a
            };
            let bands = band_h as usize * width;
            if parallel {
                accum[rows]
                    .par_chunks_mut(bands)
                    .enumerate()
                    .map(band)
                    .reduce(TraverseCounts::default, add)
            } else {
                accum[rows]
                    .chunks_mut(bands)
                    .enumerate()
                    .map(band)
                    .fold(TraverseCounts::default(), add)
            }
        };
        let read_next = |next: &mut Vec<f32>| upcoming.map(|id| read_leaf(source, id, next));
        let (read, counts) = if parallel {
            // The next leaf is read while this one is traversed.
            rayon::join(|| read_next(&mut next), || traverse(accum))
        } else {
            let counts = traverse(accum);
            (read_next(&mut next), counts)
        };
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
