//! The render driver: leaves in visibility order, swept one at a time (RZSweep per leaf),
//! over image tiles in parallel ([`Schedule::Tiles`]) or as per-leaf partial
//! images composited front to back ([`Schedule::Leaves`], what the cluster distributes).

use crate::camera::View;
use crate::classified::{TfEntry, TfTable};
use crate::clip::ClipRegion;
use crate::image_out::Image;
use crate::integrate::{IntegratorKind, Rgba};
pub use crate::leaf_major::{renders_in_place, LeafSlots};
use crate::leaf_sweep::{
    sweep_leaf_classified, sweep_leaf_mode, sweep_leaf_shaded, sweep_leaf_trilinear, LeafJob,
    LeafWork, PlainIntegrand, ShadedScratch,
};
use crate::lists::{ListEntry, PixelLists};
use crate::modes::RenderMode;
use crate::raster::Rect;
pub use crate::render_loops::{
    combine_partial_in, image_tiles, place_tile, render_leaf_group, render_leaf_partials,
    render_leaves_behind, render_rect, render_tiles, split_rect, ItemScratch, TileResult,
};
use crate::scene::Shading;
use crate::segments::LeafSamples;
use crate::shading::{LeafGradients, Shade, ShadedEntry, ShadingModel};
use crate::stats::RenderStats;
use crate::sweep::SweepScratch;
use crate::transfer::TransferFunction;
pub use crate::traverse::Engine;
use crate::traverse::{LaneTf, LeafPass};
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::Error;
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A tile stops walking leaves once every pixel's alpha reaches this: what is behind can add
/// at most `1 - OPAQUE_ALPHA` per channel, below the 1e-5 agreement between schedules.
pub const OPAQUE_ALPHA: f64 = 1.0 - 1e-6;

/// The default tile edge for [`Schedule::Tiles`]. Every leaf under a tile is swept again for
/// that tile, so small tiles multiply the faces projected (256^3 Marschner–Lobb at 800x800,
/// rotation (30, 45, 0): 128 M faces with 64-pixel tiles, 81 M with 160, 51 M for the leaves
/// schedule); 160 keeps 25 tiles at 800x800 for load balance across threads.
pub const DEFAULT_TILE_SIZE: u32 = 160;

/// How the work is split (`--schedule`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Schedule {
    /// Image tiles rendered in parallel; each tile walks the leaves front to back.
    #[default]
    Tiles,
    /// Every leaf swept once into a partial image; partials composited front to back.
    Leaves,
}

impl Schedule {
    /// The command-line name: `tiles` or `leaves`.
    pub fn name(&self) -> &'static str {
        match self {
            Schedule::Tiles => "tiles",
            Schedule::Leaves => "leaves",
        }
    }
}

impl FromStr for Schedule {
    type Err = String;

    /// Parses `tiles` or `leaves`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tiles" => Ok(Schedule::Tiles),
            "leaves" => Ok(Schedule::Leaves),
            _ => Err(format!("unknown schedule {s:?} (expected tiles or leaves)")),
        }
    }
}

/// How to render.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// The segment integrator.
    pub integrator: IntegratorKind,
    /// The per-leaf engine: the exact traversal (default) or the vertex sweep.
    pub engine: Engine,
    /// Tile edge in pixels for [`Schedule::Tiles`].
    pub tile_size: u32,
    /// Worker threads (0: rayon's default).
    pub threads: usize,
    /// Tiles or leaves.
    pub schedule: Schedule,
    /// Gradient shading (the scene's `[shading]` table); `None` costs nothing.
    pub shading: Option<Shading>,
    /// Compositing, or a statistic of the field per ray ([`crate::modes`]).
    pub mode: RenderMode,
    /// The clip region in grid coordinates (`[clip]`); `None` keeps everything.
    pub clip: Option<ClipRegion>,
    /// Incremented by one per finished tile ([`Schedule::Tiles`]) or leaf
    /// ([`Schedule::Leaves`]); the total is [`work_units`].
    pub progress: Option<Arc<AtomicU64>>,
    /// The leaves these settings leave out, made once by [`LeafTable::new`] for several
    /// renders of the same settings (an orbit's frames); `None`: made by each render.
    pub leaf_table: Option<Arc<LeafTable>>,
    /// The transfer function's tables, made once by [`TfTables::new`] for several renders
    /// (an orbit's frames); `None`: made by each render.
    pub tf_tables: Option<Arc<TfTables>>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            integrator: IntegratorKind::default(),
            engine: Engine::default(),
            tile_size: DEFAULT_TILE_SIZE,
            threads: 0,
            schedule: Schedule::Tiles,
            shading: None,
            mode: RenderMode::Composite,
            clip: None,
            progress: None,
            leaf_table: None,
            tf_tables: None,
        }
    }
}

/// What [`RenderOptions::progress`] counts up to in a [`render`] with `opts`: the tiles, or
/// the non-empty leaves in view.
pub fn work_units(
    source: &dyn BrickSource,
    view: &View,
    tf: &TransferFunction,
    opts: &RenderOptions,
) -> u64 {
    match opts.schedule {
        Schedule::Tiles => image_tiles(view.width, view.height, opts.tile_size).len() as u64,
        Schedule::Leaves => planning(&RenderContext::new(source, view, tf, opts), opts)
            .plans
            .len() as u64,
    }
}

/// The image and what it took.
#[derive(Debug, Clone)]
pub struct RenderOutput {
    /// Premultiplied linear RGBA.
    pub image: Image,
    /// Counters and wall time.
    pub stats: RenderStats,
}

use crate::plan::mode_settled;
pub use crate::plan::{
    leaf_screen_rect, plan_leaves, plan_leaves_in, plan_leaves_with, LeafPlan, LeafPlanning,
    LeafTable,
};

/// The leaves a render of `cx` visits: from `opts`' prepared [`LeafTable`] if it has one.
fn planning(cx: &RenderContext, opts: &RenderOptions) -> LeafPlanning {
    match &opts.leaf_table {
        Some(table) => plan_leaves_with(cx.source, cx.view, table),
        None => plan_leaves_in(cx),
    }
}

/// A leaf's contribution alone: premultiplied RGBA over its rectangle, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct PartialImage {
    /// Leaf id.
    pub leaf: usize,
    /// The pixels covered.
    pub rect: Rect,
    /// `rect.width() * rect.height()` pixels.
    pub pixels: Vec<[f32; 4]>,
}

/// Per-thread buffers, reused across leaves and tiles (the shaded ones stay empty in an
/// unshaded render).
#[derive(Debug, Default)]
pub struct RenderScratch {
    sweep: SweepScratch,
    lists: PixelLists,
    classified_lists: PixelLists<TfEntry>,
    /// The transfer function prepared for classified crossings and for the traversal's
    /// lanes, kept while it stays the same (shared by the threads of a render).
    tf_tables: Option<Arc<TfTables>>,
    samples: Vec<f32>,
    values: Vec<f64>,
    shaded_lists: PixelLists<ShadedEntry>,
    gradients: LeafGradients,
    cuts: Vec<(f64, Shade)>,
}

impl RenderScratch {
    /// Empty buffers.
    pub fn new() -> RenderScratch {
        RenderScratch::default()
    }

    /// Empty buffers and the transfer-function tables `tables`, prepared once for every
    /// thread (and every frame of an orbit).
    pub fn with_tables(tables: Arc<TfTables>) -> RenderScratch {
        RenderScratch {
            tf_tables: Some(tables),
            ..RenderScratch::default()
        }
    }
}

/// A transfer function prepared for rendering: the table for classified crossings
/// (`TfTable`) and the f32 tables of the traversal's lanes ([`LaneTf`]).
#[derive(Debug, Clone)]
pub struct TfTables {
    /// For classified crossings.
    table: TfTable,
    /// For the lanes.
    lanes: LaneTf,
}

impl TfTables {
    /// The tables of `tf`.
    pub fn new(tf: &TransferFunction) -> TfTables {
        TfTables {
            table: TfTable::new(tf),
            lanes: LaneTf::new(tf),
        }
    }

    /// The transfer function they are of.
    pub fn tf(&self) -> &TransferFunction {
        self.table.tf()
    }

    /// The f32 tables of the lanes.
    pub(crate) fn lanes(&self) -> &LaneTf {
        &self.lanes
    }
}

/// Reads leaf `id` into `buf` and checks its size.
pub(crate) fn load_leaf<'a>(
    source: &dyn BrickSource,
    id: usize,
    buf: &'a mut Vec<f32>,
) -> Result<LeafSamples<'a>, Error> {
    source.will_need(id);
    source.read_leaf(id, buf)?;
    let leaf = source.layout().leaf(id);
    let n = buf.len();
    LeafSamples::new(buf, leaf).ok_or_else(|| {
        Error::new(
            &source.info().path,
            format!("leaf {id}: {n} samples, expected {}", leaf.padded_len()),
        )
    })
}

/// One tile's walk over `plans` (front to back), whatever its list entries: the context,
/// the engine's pass, the tile and the buffers every integrand shares.
struct TileWalk<'a, 'b> {
    cx: &'a RenderContext<'a>,
    pass: LeafPass,
    plans: &'a [LeafPlan],
    tile: Rect,
    samples: &'b mut Vec<f32>,
    stats: &'b mut RenderStats,
}

impl TileWalk<'_, '_> {
    /// Walks the plans with lists of entry type `E`, rendering every leaf whose rectangle
    /// meets the tile with `sweep_one(job, lists, stats)` (which returns the faces projected
    /// or crossings found), until the tile is opaque.
    fn run<E: ListEntry>(
        self,
        lists: &mut PixelLists<E>,
        mut sweep_one: impl FnMut(LeafJob, &mut PixelLists<E>, &mut RenderStats) -> LeafWork,
    ) -> Result<Vec<Rgba>, Error> {
        let TileWalk {
            cx,
            pass,
            plans,
            tile,
            samples,
            stats,
        } = self;
        let (source, view, mode) = (cx.source, cx.view, cx.mode);
        match cx.engine {
            Engine::Sweep => lists.reset(tile),
            // The traversal composites into the colours only.
            Engine::Traverse => lists.reset_colors(tile),
        }
        let mut opaque = false;
        let mut first_not_opaque = 0;
        for plan in plans {
            let clip = plan.rect.intersect(&tile);
            if clip.is_empty() {
                continue;
            }
            if opaque {
                stats.leaves_skipped_opaque += 1;
                continue;
            }
            if mode_settled(mode, source, view, plan.id, clip, lists) {
                stats.leaves_skipped_mode += 1;
                continue;
            }
            let leaf_samples = load_leaf(source, plan.id, samples)?;
            stats.leaves_rendered += 1;
            let job = LeafJob {
                pass,
                region: cx.clip,
                view,
                samples: &leaf_samples,
                clip,
            };
            let work = sweep_one(job, lists, stats);
            stats.faces_projected += work.faces;
            stats.crossings += work.crossings;
            source.release(plan.id);
            opaque = mode.is_composite() && lists.opaque_from(&mut first_not_opaque, OPAQUE_ALPHA);
        }
        stats.segments += std::mem::take(&mut lists.segments);
        stats.longest_list = stats.longest_list.max(lists.longest as u64);
        Ok(lists.colors().to_vec())
    }
}

/// Everything a render reads besides its buffers and the work split: the volume, the view,
/// the transfer function and how to integrate, as one value that travels through the driver,
/// the cluster's renderer and the per-leaf functions.
#[derive(Clone, Copy)]
pub struct RenderContext<'a> {
    /// The volume's leaves.
    pub source: &'a dyn BrickSource,
    /// The camera.
    pub view: &'a View,
    /// The transfer function.
    pub tf: &'a TransferFunction,
    /// The segment integrator.
    pub integrator: IntegratorKind,
    /// The per-leaf engine.
    pub engine: Engine,
    /// Gradient shading; `None` costs nothing (and a non-composite mode ignores it).
    pub shading: Option<&'a Shading>,
    /// Compositing, or a statistic of the field per ray.
    pub mode: RenderMode,
    /// The clip region; `None` keeps everything (and an unclipped render pays nothing).
    pub clip: Option<&'a ClipRegion>,
}

impl<'a> RenderContext<'a> {
    /// The context of `opts` for `source`, `view` and `tf`.
    pub fn new(
        source: &'a dyn BrickSource,
        view: &'a View,
        tf: &'a TransferFunction,
        opts: &'a RenderOptions,
    ) -> RenderContext<'a> {
        RenderContext {
            source,
            view,
            tf,
            integrator: opts.integrator,
            engine: opts.engine,
            shading: opts.shading.as_ref(),
            mode: opts.mode,
            clip: opts.clip.as_ref(),
        }
    }

    /// An unshaded context with the default engine (for tests and tools).
    pub fn plain(
        source: &'a dyn BrickSource,
        view: &'a View,
        tf: &'a TransferFunction,
        integrator: IntegratorKind,
    ) -> RenderContext<'a> {
        RenderContext {
            source,
            view,
            tf,
            integrator,
            engine: Engine::default(),
            shading: None,
            mode: RenderMode::Composite,
            clip: None,
        }
    }
}

/// Renders the pixels of `tile`: walks `plans` (front to back) and sweeps every leaf whose
/// rectangle meets the tile, until the tile is opaque. Returns the tile's premultiplied RGBA
/// (f64, rows top to bottom). The integrand and list type are chosen here, once for the tile.
pub fn render_tile(
    cx: &RenderContext,
    plans: &[LeafPlan],
    tile: Rect,
    scratch: &mut RenderScratch,
    stats: &mut RenderStats,
) -> Result<Vec<Rgba>, Error> {
    let RenderContext {
        source,
        view,
        tf,
        integrator,
        engine,
        shading,
        mode,
        ..
    } = *cx;
    let RenderScratch {
        sweep,
        lists,
        classified_lists,
        tf_tables,
        samples,
        values,
        shaded_lists,
        gradients,
        cuts,
    } = scratch;
    let walk = TileWalk {
        cx,
        pass: LeafPass::new(engine, integrator, view),
        plans,
        tile,
        samples,
        stats,
    };
    if !mode.is_composite() {
        return walk.run(lists, |job, l, _| {
            sweep_leaf_mode(job, mode, integrator, sweep, l, values)
        });
    }
    match shading {
        None => match PlainIntegrand::of(integrator) {
            PlainIntegrand::EndValues(kind) => {
                // Prepared once per render (or orbit) and transfer function, not per leaf or
                // tile: given by the render, else made here once per thread.
                let tables: &TfTables = match tf_tables.take() {
                    Some(t) if t.tf() == tf => tf_tables.insert(t),
                    _ => tf_tables.insert(Arc::new(TfTables::new(tf))),
                };
                let (table, lanes) = (&tables.table, &tables.lanes);
                walk.run(classified_lists, |job, l, _| {
                    sweep_leaf_classified(job, table, lanes, kind, sweep, l)
                })
            }
            PlainIntegrand::Trilinear(pieces) => walk.run(lists, |job, l, _| {
                sweep_leaf_trilinear(job, tf, pieces, sweep, l, values)
            }),
        },
        Some(shading) => {
            let model = ShadingModel::new(shading, view);
            let dims = source.info().dims;
            walk.run(shaded_lists, |job, l, st| {
                let scratch = ShadedScratch {
                    sweep,
                    lists: l,
                    gradients,
                    cuts,
                };
                sweep_leaf_shaded(job, tf, integrator, &model, dims, scratch, st)
            })
        }
    }
}

/// Sweeps leaf `plan.id` alone over its own rectangle into a partial image.
pub fn render_leaf_partial(
    cx: &RenderContext,
    plan: &LeafPlan,
    scratch: &mut RenderScratch,
    stats: &mut RenderStats,
) -> Result<PartialImage, Error> {
    // A leaf partial is a one-leaf walk over the leaf's own rectangle (never opaque before).
    let pixels = render_tile(cx, std::slice::from_ref(plan), plan.rect, scratch, stats)?;
    Ok(PartialImage {
        leaf: plan.id,
        rect: plan.rect,
        pixels: pixels.iter().map(|c| c.map(|v| v as f32)).collect(),
    })
}

/// Composites `partial` behind what `accum` (an image `width` pixels wide) already holds.
pub fn composite_partial(accum: &mut [Rgba], width: u32, partial: &PartialImage) {
    combine_partial(RenderMode::Composite, accum, width, partial);
}

/// Combines `partial` into `accum` (an image `width` pixels wide) under `mode`
/// ([`RenderMode::combine`]: behind it when compositing, in any order otherwise).
pub fn combine_partial(mode: RenderMode, accum: &mut [Rgba], width: u32, partial: &PartialImage) {
    let whole = Rect {
        x0: 0,
        y0: 0,
        x1: width,
        y1: u32::MAX,
    };
    combine_partial_in(mode, accum, whole, partial);
}

/// Turns the accumulated states of a non-composite render into colours
/// ([`RenderMode::finish`]); a composite image is left as it is.
pub fn finish_pixels(mode: RenderMode, tf: &TransferFunction, accum: &mut [Rgba]) {
    if !mode.is_composite() {
        accum.iter_mut().for_each(|p| *p = mode.finish(tf, *p));
    }
}

/// Composites partial images given in front-to-back order into a `width x height` image.
pub fn composite_partials(width: u32, height: u32, partials: &[PartialImage]) -> Image {
    let mut accum = vec![[0.0; 4]; width as usize * height as usize];
    for p in partials {
        composite_partial(&mut accum, width, p);
    }
    to_image(width, height, &accum)
}

/// Rounds f64 colours to an [`Image`], clamping into [0, 1].
fn to_image(width: u32, height: u32, accum: &[Rgba]) -> Image {
    Image {
        width,
        height,
        pixels: accum
            .iter()
            .map(|c| c.map(|v| v.clamp(0.0, 1.0) as f32))
            .collect(),
    }
}

/// Renders `source` under `view` and `tf` (docs/model.md: camera, transfer function, integrators).
pub fn render(
    source: &dyn BrickSource,
    view: &View,
    tf: &TransferFunction,
    opts: &RenderOptions,
) -> Result<RenderOutput, Error> {
    let start = std::time::Instant::now();
    let tick = || {
        if let Some(p) = &opts.progress {
            p.fetch_add(1, Ordering::Relaxed);
        }
    };
    let cx = RenderContext::new(source, view, tf, opts);
    // The transfer-function tables, made once for all threads (or given for an orbit).
    let tables = match &opts.tf_tables {
        Some(t) if t.tf() == tf => t.clone(),
        _ => Arc::new(TfTables::new(tf)),
    };
    let run = || -> Result<RenderOutput, Error> {
        let LeafPlanning {
            plans,
            skipped_empty,
            clipped,
        } = planning(&cx, opts);
        let (w, h) = (view.width, view.height);
        let mut accum = crate::prefault::written_vec([0.0; 4], w as usize * h as usize);
        let mut stats = RenderStats {
            leaves_total: source.layout().leaves().len() as u64,
            leaves_skipped_empty: skipped_empty,
            leaves_clipped: clipped,
            ..Default::default()
        };
        let whole = Rect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        match opts.schedule {
            Schedule::Tiles => {
                let tiles = image_tiles(w, h, opts.tile_size);
                for (tile, px, st) in render_tiles(&cx, &plans, &tiles, &tables, true, &tick)? {
                    stats.merge(&st);
                    place_tile(&mut accum, whole, tile, &px);
                }
            }
            Schedule::Leaves => match crate::leaf_major::render_in_place_if_lanes(
                &cx,
                &plans,
                &tables,
                whole,
                &mut accum,
                true,
                &tick,
                &mut LeafSlots::default(),
            )? {
                // Each leaf read once, its pixels split among the threads, in place.
                Some(st) => stats.merge(&st),
                None => {
                    // Leaves front to back on every thread, each partial composited as soon as
                    // those in front of it are (no barrier); at most 16 per thread wait for an
                    // earlier one, which bounds the memory held by finished partials.
                    let threads = rayon::current_num_threads().max(1);
                    let mode = opts.mode;
                    (accum, stats) = crate::in_order::map_in_order(
                        &plans,
                        threads,
                        16 * threads,
                        || RenderScratch::with_tables(tables.clone()),
                        |scratch, _, plan| {
                            let mut st = RenderStats::default();
                            let part = render_leaf_partial(&cx, plan, scratch, &mut st)?;
                            tick();
                            Ok((part, st))
                        },
                        (accum, stats),
                        |(accum, stats), (part, st): (PartialImage, RenderStats)| {
                            stats.merge(&st);
                            combine_partial_in(mode, accum, whole, &part);
                        },
                    )?;
                }
            },
        }
        finish_pixels(opts.mode, tf, &mut accum);
        Ok(RenderOutput {
            image: to_image(w, h, &accum),
            stats,
        })
    };
    let mut out = if opts.threads > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opts.threads)
            .build()
            .map_err(|e| {
                Error::new(
                    &source.info().path,
                    format!("cannot start {} threads: {e}", opts.threads),
                )
            })?;
        pool.install(run)?
    } else {
        run()?
    };
    out.stats.seconds = start.elapsed().as_secs_f64();
    Ok(out)
}

#[cfg(test)]
#[path = "render_tests.rs"]
mod tests;
