//! The loops of the render driver, written once for one process ([`crate::render::render`])
//! and for a cluster rank's work items: tiles of the image, each walking the leaves front to
//! back, or leaves each swept alone into a partial image, on the current rayon pool or one
//! after another; and where their pixels go (placed, or combined front to back).

use crate::integrate::Rgba;
use crate::leaf_major::{render_in_place_if_lanes, LeafSlots};
use crate::modes::RenderMode;
use crate::prefault::reuse_or_written_vec;
use crate::raster::Rect;
use crate::render::{
    render_leaf_partial, render_tile, LeafPlan, PartialImage, RenderContext, RenderScratch,
    TfTables,
};
use crate::stats::RenderStats;
use przsweep_octree::Error;
use rayon::prelude::*;
use std::sync::Arc;

/// The image tiles of edge `tile_size` (at least 1) of a `width x height` image, row by row.
pub fn image_tiles(width: u32, height: u32, tile_size: u32) -> Vec<Rect> {
    let whole = Rect {
        x0: 0,
        y0: 0,
        x1: width,
        y1: height,
    };
    split_rect(whole, tile_size)
}

/// `r` cut into a row-major grid of rectangles of edge `edge` (at least 1; the last row and
/// column narrower).
pub fn split_rect(r: Rect, edge: u32) -> Vec<Rect> {
    let edge = edge.max(1);
    let mut out = Vec::new();
    let mut y = r.y0;
    while y < r.y1 {
        let mut x = r.x0;
        let y1 = y.saturating_add(edge).min(r.y1);
        while x < r.x1 {
            let x1 = x.saturating_add(edge).min(r.x1);
            out.push(Rect {
                x0: x,
                y0: y,
                x1,
                y1,
            });
            x = x1;
        }
        y = y1;
    }
    out
}

/// What a cluster rank keeps from one work item to the next, so that the next does not fault
/// in fresh memory: the last item's f64 pixels (the next renders into their memory when it
/// has room) and the leaf copies of the in-place lanes.
#[derive(Debug, Default)]
pub struct ItemScratch {
    /// The last item's pixels, or empty.
    pub pixels: Vec<Rgba>,
    /// The in-place lanes' leaf copies.
    pub leaves: LeafSlots,
}

/// A rendered tile: its rectangle, its f64 pixels (rows top to bottom) and its counters.
pub type TileResult = (Rect, Vec<Rgba>, RenderStats);

/// Renders every tile of `tiles` ([`render_tile`] over `plans`, front to back), on the current
/// rayon pool when `parallel` (one [`RenderScratch`] per thread), else one after another;
/// `tick` is called once per finished tile. The tile loop of one process and of a cluster
/// rank's tile item.
pub fn render_tiles(
    cx: &RenderContext,
    plans: &[LeafPlan],
    tiles: &[Rect],
    tables: &Arc<TfTables>,
    parallel: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<TileResult>, Error> {
    let render_one = |scratch: &mut RenderScratch, tile: &Rect| {
        let mut st = RenderStats::default();
        let px = render_tile(cx, plans, *tile, scratch, &mut st)?;
        tick();
        Ok((*tile, px, st))
    };
    if parallel && tiles.len() > 1 {
        tiles
            .par_iter()
            .map_init(|| RenderScratch::with_tables(tables.clone()), render_one)
            .collect()
    } else {
        let mut scratch = RenderScratch::with_tables(tables.clone());
        tiles.iter().map(|t| render_one(&mut scratch, t)).collect()
    }
}

/// Renders every leaf of `group` alone into a partial image ([`render_leaf_partial`]), on the
/// current rayon pool when `parallel`, else one after another; `tick` is called once per
/// finished leaf. The leaf loop of one process and of a cluster rank's leaf-group item.
pub fn render_leaf_partials(
    cx: &RenderContext,
    group: &[LeafPlan],
    tables: &Arc<TfTables>,
    parallel: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<(PartialImage, RenderStats)>, Error> {
    let render_one = |scratch: &mut RenderScratch, plan: &LeafPlan| {
        let mut st = RenderStats::default();
        let part = render_leaf_partial(cx, plan, scratch, &mut st)?;
        tick();
        Ok((part, st))
    };
    if parallel && group.len() > 1 {
        group
            .par_iter()
            .map_init(|| RenderScratch::with_tables(tables.clone()), render_one)
            .collect()
    } else {
        let mut scratch = RenderScratch::with_tables(tables.clone());
        group.iter().map(|p| render_one(&mut scratch, p)).collect()
    }
}

/// The pixels of `target` (f64, rows top to bottom) and their counters: the leaves of
/// `plans` that meet it, front to back, each read once and traversed in place when the lanes
/// apply ([`crate::leaf_major`]), else sub-tiles of edge `sub_tile` ([`render_tiles`]); on
/// the current rayon pool when `parallel`. A cluster rank's tile item, in the memory of
/// `scratch` (its pixels when they have room, its leaf copies).
pub fn render_rect(
    cx: &RenderContext,
    plans: &[LeafPlan],
    target: Rect,
    tables: &Arc<TfTables>,
    parallel: bool,
    sub_tile: u32,
    scratch: &mut ItemScratch,
) -> Result<(Vec<Rgba>, RenderStats), Error> {
    let len = target.width() as usize * target.height() as usize;
    let mut pixels = reuse_or_written_vec(std::mem::take(&mut scratch.pixels), [0.0; 4], len);
    let leaves = &mut scratch.leaves;
    if let Some(st) = render_in_place_if_lanes(
        cx,
        plans,
        tables,
        target,
        &mut pixels,
        parallel,
        &|| {},
        leaves,
    )? {
        return Ok((pixels, st));
    }
    let subs = split_rect(target, sub_tile);
    let mut stats = RenderStats::default();
    for (sub, px, st) in render_tiles(cx, plans, &subs, tables, parallel, &|| {})? {
        stats.merge(&st);
        place_tile(&mut pixels, target, sub, &px);
    }
    Ok((pixels, stats))
}

/// The leaves `group` (front to back) composited over the union `union` of their rectangles:
/// its f64 pixels and their counters ([`render_leaves_behind`] into a transparent image).
/// A cluster rank's leaf-group item, in the memory of `scratch` (its pixels when they have
/// room, its leaf copies).
pub fn render_leaf_group(
    cx: &RenderContext,
    group: &[LeafPlan],
    union: Rect,
    tables: &Arc<TfTables>,
    parallel: bool,
    scratch: &mut ItemScratch,
) -> Result<(Vec<Rgba>, RenderStats), Error> {
    let len = union.width() as usize * union.height() as usize;
    let mut pixels = reuse_or_written_vec(std::mem::take(&mut scratch.pixels), [0.0; 4], len);
    let leaves = &mut scratch.leaves;
    let stats = render_leaves_behind(cx, group, union, &mut pixels, tables, parallel, leaves)?;
    Ok((pixels, stats))
}

/// Renders the leaves `group` (front to back) into `accum`, the f64 pixels of `target`
/// (which holds their rectangles), behind what `accum` holds: the leaves just in front of
/// them, so that a run of consecutive groups ends as the one render of all their leaves. In
/// place when the lanes apply (each leaf read once into `leaves`, its pixels split among the
/// threads), else each leaf into a partial image ([`render_leaf_partials`]) combined in order;
/// on the current rayon pool when `parallel`. Its counters.
pub fn render_leaves_behind(
    cx: &RenderContext,
    group: &[LeafPlan],
    target: Rect,
    accum: &mut [Rgba],
    tables: &Arc<TfTables>,
    parallel: bool,
    leaves: &mut LeafSlots,
) -> Result<RenderStats, Error> {
    if let Some(st) =
        render_in_place_if_lanes(cx, group, tables, target, accum, parallel, &|| {}, leaves)?
    {
        return Ok(st);
    }
    let mut stats = RenderStats::default();
    for (part, st) in render_leaf_partials(cx, group, tables, parallel, &|| {})? {
        stats.merge(&st);
        // Front to back (later leaves lie behind); a per-ray statistic in any order.
        combine_partial_in(cx.mode, accum, target, &part);
    }
    Ok(stats)
}

/// Copies the pixels `px` of `tile` into `accum`, the pixels of rectangle `target` (which
/// holds `tile`), rows top to bottom.
pub fn place_tile(accum: &mut [Rgba], target: Rect, tile: Rect, px: &[Rgba]) {
    let (w, tw) = (target.width() as usize, tile.width() as usize);
    for (row, y) in (tile.y0..tile.y1).enumerate() {
        let at = (y - target.y0) as usize * w + (tile.x0 - target.x0) as usize;
        accum[at..at + tw].copy_from_slice(&px[row * tw..(row + 1) * tw]);
    }
}

/// [`combine_partial`] into `accum`, the pixels of rectangle `target` (which holds the
/// partial's rectangle).
pub fn combine_partial_in(
    mode: RenderMode,
    accum: &mut [Rgba],
    target: Rect,
    partial: &PartialImage,
) {
    let r = partial.rect;
    let (w, pw) = (target.width() as usize, r.width() as usize);
    for (row, y) in (r.y0..r.y1).enumerate() {
        let at = (y - target.y0) as usize * w + (r.x0 - target.x0) as usize;
        let src = &partial.pixels[row * pw..(row + 1) * pw];
        for (acc, p) in accum[at..at + pw].iter_mut().zip(src) {
            mode.combine(acc, p.map(f64::from));
        }
    }
}
