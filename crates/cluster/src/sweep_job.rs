//! The real renderer on the cluster protocol: [`SweepRenderer`] renders a tile or a group of
//! leaves with the sweep crate's render API, and [`plan_job`] cuts an image into work items.

use crate::protocol::{Counters, ItemResult, WorkItem};
use crate::schedule::{Assignment, Compositing, JobPlan, Schedule};
use crate::work_split::{group_sizes, tiles_by_cost, Grouping};
use crate::{RunImage, WorkRenderer};
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::Error;
use przsweep_sweep::camera::View;
use przsweep_sweep::clip::ClipRegion;
use przsweep_sweep::integrate::{IntegratorKind, Rgba};
use przsweep_sweep::modes::RenderMode;
use przsweep_sweep::render::{
    render_leaf_group, render_leaves_behind, render_rect, split_rect, Engine, ItemScratch,
    LeafPlan, RenderContext, TfTables,
};
use przsweep_sweep::scene::Shading;
use przsweep_sweep::transfer::TransferFunction;
use przsweep_sweep::Rect;
use przsweep_sweep::RenderStats;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Edge in pixels of the sub-tiles a tile item is split into for the threads of one rank
/// (the single-process renderer's default tile size).
pub const SUB_TILE: u32 = 64;

/// Renders work items of one view of one volume on one rank, with `threads` threads.
pub struct SweepRenderer<'a> {
    source: &'a dyn BrickSource,
    view: &'a View,
    tf: &'a TransferFunction,
    integrator: IntegratorKind,
    /// The per-leaf engine.
    engine: Engine,
    /// Gradient shading (None: no gradient is computed).
    shading: Option<Shading>,
    /// Compositing or a per-ray statistic.
    mode: RenderMode,
    /// The clip region in grid coordinates.
    clip: Option<ClipRegion>,
    plans: Vec<LeafPlan>,
    /// The union of the leaves' rectangles: where a run's pixels lie.
    footprint: Rect,
    /// Leaf id to its position in `plans`.
    plan_of: HashMap<usize, usize>,
    threads: usize,
    sub_tile: u32,
    pool: Option<rayon::ThreadPool>,
    /// The transfer function's tables, made once and shared by every item and thread.
    tables: Arc<TfTables>,
    /// What the last item left for the next (its f64 pixels, the lanes' leaf copies): a
    /// rank's items come one at a time, and fresh buffers per item cost a page fault per 4 KiB.
    scratch: Mutex<ItemScratch>,
}

impl<'a> SweepRenderer<'a> {
    /// A renderer over `plans` (from `render::plan_leaves`, front to back) with `threads`
    /// threads (1: no thread pool; 0: rayon's global pool).
    pub fn new(
        source: &'a dyn BrickSource,
        view: &'a View,
        tf: &'a TransferFunction,
        integrator: IntegratorKind,
        plans: Vec<LeafPlan>,
        threads: usize,
    ) -> Result<SweepRenderer<'a>, Error> {
        let pool = if threads > 1 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| {
                    Error::new(
                        &source.info().path,
                        format!("cannot start {threads} threads: {e}"),
                    )
                })?;
            Some(pool)
        } else {
            None
        };
        let plan_of = plans.iter().enumerate().map(|(i, p)| (p.id, i)).collect();
        let footprint = plans
            .iter()
            .map(|p| p.rect)
            .reduce(|a, b| a.union(&b))
            .unwrap_or_default();
        Ok(SweepRenderer {
            source,
            view,
            tf,
            integrator,
            engine: Engine::default(),
            shading: None,
            mode: RenderMode::Composite,
            clip: None,
            plans,
            footprint,
            plan_of,
            threads,
            sub_tile: SUB_TILE,
            pool,
            tables: Arc::new(TfTables::new(tf)),
            scratch: Mutex::new(ItemScratch::default()),
        })
    }

    /// The same renderer with transfer-function tables made once for several jobs (an
    /// orbit's frames); tables of another transfer function are ignored.
    pub fn with_tf_tables(mut self, tables: Arc<TfTables>) -> SweepRenderer<'a> {
        if tables.tf() == self.tf {
            self.tables = tables;
        }
        self
    }

    /// The same renderer splitting tile items into sub-tiles of edge `edge` (default
    /// [`SUB_TILE`]).
    pub fn with_sub_tile(mut self, edge: u32) -> SweepRenderer<'a> {
        self.sub_tile = edge.max(1);
        self
    }

    /// The same renderer with gradient `shading` (the scene's `[shading]` table).
    pub fn with_shading(mut self, shading: Option<Shading>) -> SweepRenderer<'a> {
        self.shading = shading;
        self
    }

    /// The same renderer in render `mode` (default compositing); the job's plan must carry
    /// the same mode ([`JobPlan::mode`]).
    pub fn with_mode(mut self, mode: RenderMode) -> SweepRenderer<'a> {
        self.mode = mode;
        self
    }

    /// The same renderer keeping only the clip region `clip` (grid coordinates; the leaves
    /// given must be planned with it, [`przsweep_sweep::render::plan_leaves_in`]).
    pub fn with_clip(mut self, clip: Option<ClipRegion>) -> SweepRenderer<'a> {
        self.clip = clip;
        self
    }

    /// Turns the job's finished pixels into colours: for a non-composite mode the state of
    /// each pixel becomes `c(m)` ([`RenderMode::finish`]); a composited image is unchanged.
    pub fn finish(&self, rgba: &mut [[f32; 4]]) {
        if !self.mode.is_composite() {
            for p in rgba.iter_mut() {
                *p = self
                    .mode
                    .finish(self.tf, p.map(f64::from))
                    .map(|v| v as f32);
            }
        }
    }

    /// The same renderer drawing leaves with `engine` (default [`Engine::Traverse`]).
    pub fn with_engine(mut self, engine: Engine) -> SweepRenderer<'a> {
        self.engine = engine;
        self
    }

    /// The render settings as one value.
    fn context(&self) -> RenderContext<'_> {
        RenderContext {
            source: self.source,
            view: self.view,
            tf: self.tf,
            integrator: self.integrator,
            engine: self.engine,
            shading: self.shading.as_ref(),
            mode: self.mode,
            clip: self.clip.as_ref(),
        }
    }

    /// The leaves this renderer draws, front to back.
    pub fn plans(&self) -> &[LeafPlan] {
        &self.plans
    }

    /// Threads this renderer uses per item (0: rayon's global pool).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// What the last item left ([`SweepRenderer::scratch`]); a fresh one if another thread
    /// panicked holding it.
    fn scratch(&self) -> std::sync::MutexGuard<'_, ItemScratch> {
        self.scratch.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `job` on this renderer's threads: its pool, the global pool, or sequentially.
    fn on_threads<T: Send>(&self, job: impl FnOnce() -> T + Send) -> T {
        match &self.pool {
            Some(pool) => pool.install(job),
            None => job(),
        }
    }

    /// The pixels of `tile` (f64, rows top to bottom): its leaves in place, or sub-tiles in
    /// parallel ([`render_rect`]).
    fn render_tile_item(&self, tile: Rect, stats: &mut RenderStats) -> Result<Vec<Rgba>, Error> {
        let parallel = self.threads != 1;
        let cx = self.context();
        let (pixels, st) = self.on_threads(|| {
            let mut scratch = self.scratch();
            let (tables, sub_tile) = (&self.tables, self.sub_tile);
            render_rect(
                &cx,
                &self.plans,
                tile,
                tables,
                parallel,
                sub_tile,
                &mut scratch,
            )
        })?;
        stats.merge(&st);
        Ok(pixels)
    }

    /// The plans of the leaves `ids` (consecutive in visibility order), front to back, and the
    /// union of their rectangles.
    fn group_of(&self, ids: &[u32]) -> Result<(Vec<LeafPlan>, Rect), String> {
        let mut group = Vec::with_capacity(ids.len());
        for &id in ids {
            let plan = self
                .plan_of
                .get(&(id as usize))
                .map(|&i| self.plans[i])
                .ok_or_else(|| format!("leaf {id} is not among the leaves to render"))?;
            group.push(plan);
        }
        // Front to back, whatever order the item lists them in.
        group.sort_by_key(|p| self.plan_of[&p.id]);
        let Some(union) = group.iter().map(|p| p.rect).reduce(|a, b| a.union(&b)) else {
            return Err("work item has no leaves".into());
        };
        Ok((group, union))
    }

    /// The leaves `ids` (consecutive in visibility order) rendered in parallel and composited
    /// front to back over the union of their rectangles: the rectangle and its f64 pixels.
    fn render_leaves_item(
        &self,
        ids: &[u32],
        stats: &mut RenderStats,
    ) -> Result<(Rect, Vec<Rgba>), String> {
        let (group, union) = self.group_of(ids)?;
        let parallel = self.threads != 1;
        let cx = self.context();
        let (pixels, st) = self
            .on_threads(|| {
                let mut scratch = self.scratch();
                render_leaf_group(&cx, &group, union, &self.tables, parallel, &mut scratch)
            })
            .map_err(|e| e.to_string())?;
        stats.merge(&st);
        Ok((union, pixels))
    }
}

impl WorkRenderer for SweepRenderer<'_> {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        let start = Instant::now();
        let (loaded0, bytes0) = (self.source.leaves_loaded(), self.source.bytes_read());
        let mut stats = RenderStats::default();
        let (rect, pixels) = match item {
            WorkItem::Tile { x0, y0, x1, y1, .. } => {
                let tile = Rect {
                    x0: *x0,
                    y0: *y0,
                    x1: *x1,
                    y1: *y1,
                };
                let px = self
                    .render_tile_item(tile, &mut stats)
                    .map_err(|e| e.to_string())?;
                (tile, px)
            }
            WorkItem::Leaves { leaves, .. } => self.render_leaves_item(leaves, &mut stats)?,
        };
        // Deltas of the source's own counts: exact when this rank owns its source.
        let counters = Counters::of_render(
            &stats,
            self.source.leaves_loaded().saturating_sub(loaded0),
            self.source.bytes_read().saturating_sub(bytes0),
            start.elapsed().as_secs_f64(),
        );
        let result = ItemResult {
            x0: rect.x0,
            y0: rect.y0,
            width: rect.width(),
            height: rect.height(),
            rgba: pixels.iter().map(|c| c.map(|v| v as f32)).collect(),
            counters,
        };
        self.scratch().pixels = pixels;
        Ok(result)
    }

    /// A leaf group goes on with the rays in the run's image where the groups in front of it
    /// left them ([`render_leaves_behind`]), in one buffer over the leaves' whole footprint.
    fn render_behind(&self, item: &WorkItem, run: &mut RunImage) -> Result<Counters, String> {
        let WorkItem::Leaves { leaves, .. } = item else {
            return run.combine_behind(&self.render(item)?);
        };
        let start = Instant::now();
        let (loaded0, bytes0) = (self.source.leaves_loaded(), self.source.bytes_read());
        let (group, union) = self.group_of(leaves)?;
        let (area, pixels) = run.pixels_for(self.footprint);
        let parallel = self.threads != 1;
        let cx = self.context();
        let stats = self
            .on_threads(|| {
                let leaves = &mut self.scratch().leaves;
                render_leaves_behind(&cx, &group, area, pixels, &self.tables, parallel, leaves)
            })
            .map_err(|e| e.to_string())?;
        run.mark_drawn(union);
        Ok(Counters::of_render(
            &stats,
            self.source.leaves_loaded().saturating_sub(loaded0),
            self.source.bytes_read().saturating_sub(bytes0),
            start.elapsed().as_secs_f64(),
        ))
    }
}

/// The work items of a `width x height` render of `plans` (front to back) under
/// `schedule`: tiles of `tile_size` pixels, dealt the most expensive first
/// ([`crate::work_split::tiles_by_cost`]), or consecutive groups of leaves as `grouping` says
/// ([`crate::work_split::group_sizes`]; `order` is the group's index, front to back). Rank 0
/// renders too (`master_renders`).
#[allow(clippy::too_many_arguments)]
pub fn plan_job(
    width: u32,
    height: u32,
    plans: &[LeafPlan],
    schedule: Schedule,
    tile_size: u32,
    grouping: Grouping,
    assignment: Assignment,
    compositing: Compositing,
) -> JobPlan {
    let items = match schedule {
        Schedule::Tiles => {
            let whole = Rect {
                x0: 0,
                y0: 0,
                x1: width,
                y1: height,
            };
            tiles_by_cost(split_rect(whole, tile_size), plans)
                .into_iter()
                .enumerate()
                .map(|(i, t)| WorkItem::Tile {
                    id: i as u32,
                    x0: t.x0,
                    y0: t.y0,
                    x1: t.x1,
                    y1: t.y1,
                })
                .collect()
        }
        Schedule::Leaves => {
            let mut rest = plans;
            group_sizes(plans.len(), grouping)
                .into_iter()
                .enumerate()
                .map(|(i, size)| {
                    let (group, after) = rest.split_at(size);
                    rest = after;
                    WorkItem::Leaves {
                        id: i as u32,
                        order: i as u32,
                        leaves: group.iter().map(|p| p.id as u32).collect(),
                    }
                })
                .collect()
        }
    };
    JobPlan {
        width,
        height,
        items,
        schedule,
        assignment,
        compositing,
        master_renders: true,
        stall_limit: Some(crate::schedule::DEFAULT_STALL_LIMIT),
        mode: RenderMode::Composite,
    }
}

#[cfg(test)]
#[path = "sweep_job_tests.rs"]
mod tests;
