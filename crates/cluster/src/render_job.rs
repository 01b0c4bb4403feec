//! One render as one job: [`RenderJob`] takes the render's settings (a [`RenderContext`]), the
//! work split ([`Strategy`]) and the ranks (in-process threads, or a [`Transport`] such as MPI),
//! and gives rank 0 the finished image and what the job did ([`JobReport`]), for a caller to
//! write and print.
//!
//! On one rank (the single-process render is one rank over the in-process transport; so is
//! `mpirun -n 1`) the job is one work item, the whole image, which the render driver
//! ([`przsweep_sweep::render::render`]) renders on all of the rank's threads with the
//! strategy's schedule: tiles in parallel, or the leaves pipeline. So one rank is as fast as
//! the driver and gives its image bit for bit. On several ranks the items are tiles or leaf
//! groups ([`plan_job`]), rendered by a [`SweepRenderer`] on every rank and composited on rank 0.

use crate::peak_rss::peak_rss_bytes;
use crate::protocol::{load_balance, Counters, ItemResult, RankStats, WorkItem};
use crate::schedule::{Assignment, Compositing, JobPlan, Schedule, DEFAULT_STALL_LIMIT};
use crate::sweep_job::{plan_job, SweepRenderer};
use crate::threads::{run_in_process, ThreadTransport};
use crate::transport::Transport;
use crate::whole_image::WholeImage;
use crate::work_split::Grouping;
use crate::{run_job_with, JobError, JobOutput, RunImage, WorkRenderer};
use przsweep_octree::Error;
use przsweep_sweep::image_out::Image;
use przsweep_sweep::render::{
    plan_leaves_with, work_units, LeafPlanning, LeafTable, RenderContext, RenderOptions, TfTables,
    DEFAULT_TILE_SIZE,
};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Tile edge of a work item on several ranks when the strategy gives none.
pub const CLUSTER_TILE_SIZE: u32 = 128;

/// How a render's work is split: `--schedule`, `--assignment`, `--compositing`,
/// `--tile-size` and `--group-size`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Strategy {
    /// Tiles or leaves.
    pub schedule: Schedule,
    /// How items reach the workers (several ranks only).
    pub assignment: Assignment,
    /// How results reach the image (several ranks only).
    pub compositing: Compositing,
    /// The tile edge, if one is given (else [`Strategy::tile_edge`]'s default).
    pub tile_size: Option<u32>,
    /// Leaves per work item of the leaves schedule (several ranks only); `None`: guided, the
    /// items shrinking towards the end ([`Grouping::Guided`]).
    pub group_size: Option<usize>,
}

impl Default for Strategy {
    fn default() -> Self {
        Strategy {
            schedule: Schedule::Tiles,
            assignment: Assignment::Dynamic,
            compositing: Compositing::Gather,
            tile_size: None,
            group_size: None,
        }
    }
}

impl Strategy {
    /// The tile edge on `ranks` ranks: the one given, else the render driver's
    /// [`DEFAULT_TILE_SIZE`] on one rank and [`CLUSTER_TILE_SIZE`] on several.
    pub fn tile_edge(&self, ranks: usize) -> u32 {
        self.tile_size.unwrap_or(if ranks <= 1 {
            DEFAULT_TILE_SIZE
        } else {
            CLUSTER_TILE_SIZE
        })
    }

    /// How leaf groups are sized on `ranks` ranks: the size given, else guided.
    pub fn grouping(&self, ranks: usize) -> Grouping {
        match self.group_size {
            Some(size) => Grouping::Fixed(size),
            None => Grouping::Guided { ranks },
        }
    }
}

/// What a caller adds to one rank's part of a job: a look at each item the rank renders (on
/// its render thread) and at the job's phases. Every method does nothing by default.
pub trait JobHooks: Sync {
    /// A phase of the job on this rank: `frame_start`, `planned`, `renderer_ready`, `job_end`.
    fn event(&self, name: &str) {
        let _ = name;
    }
    /// Called on the render thread before this rank renders `item`.
    fn item_start(&self, item: &WorkItem) {
        let _ = item;
    }
    /// Called on the render thread after this rank rendered `item` (successfully or not).
    fn item_end(&self, item: &WorkItem) {
        let _ = item;
    }
}

/// The hooks that do nothing.
pub struct NoHooks;

impl JobHooks for NoHooks {}

/// Why a render job failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RenderJobError {
    /// This rank could not set up its renderer (its threads did not start).
    #[error("{0}")]
    Setup(Error),
    /// The render driver's own error (a leaf that cannot be read, say), as it gave it: only
    /// from a one-rank job in this process ([`RenderJob::run_in_process`]).
    #[error("{0}")]
    Render(Error),
    /// The job failed; the error names the rank at fault.
    #[error("{0}")]
    Job(JobError),
}

/// What rank 0 has at the end of a render job.
#[derive(Clone, Debug)]
pub struct RenderResult {
    /// The finished image: premultiplied linear RGBA in [0, 1], a statistic's colour applied.
    pub image: Image,
    /// What the job did.
    pub report: JobReport,
}

/// What a render job did, for `--stats`.
#[derive(Clone, Debug, PartialEq)]
pub struct JobReport {
    /// The renderers' counters summed over every rank.
    pub counters: Counters,
    /// What each rank did, indexed by rank.
    pub per_rank: Vec<RankStats>,
    /// Leaves skipped because the transfer function is zero on them.
    pub leaves_skipped_empty: u64,
    /// Leaves skipped because they lie outside the clip region.
    pub leaves_clipped: u64,
    /// The job's work items.
    pub work_items: usize,
    /// The tile edge used (of the render driver's tiles on one rank, of the work items on
    /// several).
    pub tile_size: u32,
    /// Threads per rank.
    pub threads: usize,
    /// Wall seconds from the job's start (or [`RenderJob::timed_from`]'s instant) to the
    /// image ready.
    pub seconds: f64,
    /// The process's peak resident set when the image was ready ([`peak_rss_bytes`]).
    pub peak_rss_bytes: Option<u64>,
}

impl JobReport {
    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.per_rank.len()
    }

    /// Bytes sent by all ranks together.
    pub fn bytes_sent(&self) -> u64 {
        self.per_rank.iter().map(|r| r.bytes_sent).sum()
    }

    /// The largest render time over the mean ([`load_balance`]).
    pub fn load_balance(&self) -> f64 {
        load_balance(&self.per_rank)
    }
}

/// One render of one view as a job of one or more ranks.
pub struct RenderJob<'a> {
    cx: RenderContext<'a>,
    strategy: Strategy,
    /// Threads per rank (0: rayon's global pool).
    threads: usize,
    progress: Option<Arc<AtomicU64>>,
    leaf_table: Option<Arc<LeafTable>>,
    tf_tables: Option<Arc<TfTables>>,
    stall_limit: Option<Duration>,
    started: Option<Instant>,
}

impl<'a> RenderJob<'a> {
    /// The job rendering `cx` split as `strategy`: on rayon's global pool, without a progress
    /// counter, its tables made by the job, the default stall limit, timed from its start.
    pub fn new(cx: RenderContext<'a>, strategy: Strategy) -> RenderJob<'a> {
        RenderJob {
            cx,
            strategy,
            threads: 0,
            progress: None,
            leaf_table: None,
            tf_tables: None,
            stall_limit: Some(DEFAULT_STALL_LIMIT),
            started: None,
        }
    }

    /// The same job with `threads` threads per rank (0: rayon's global pool).
    pub fn with_threads(mut self, threads: usize) -> RenderJob<'a> {
        self.threads = threads;
        self
    }

    /// The same job advancing `progress` by one per finished tile or leaf; only a one-rank
    /// job counts, up to [`RenderJob::work_units`].
    pub fn with_progress(mut self, progress: Option<Arc<AtomicU64>>) -> RenderJob<'a> {
        self.progress = progress;
        self
    }

    /// The same job with the leaves its settings leave out and the transfer function's
    /// tables made once for several jobs (an orbit's frames); `None`s are made by the job.
    pub fn with_tables(
        mut self,
        leaf_table: Option<Arc<LeafTable>>,
        tf_tables: Option<Arc<TfTables>>,
    ) -> RenderJob<'a> {
        self.leaf_table = leaf_table;
        self.tf_tables = tf_tables;
        self
    }

    /// The same job with stall limit `limit` ([`JobPlan::stall_limit`]).
    pub fn with_stall_limit(mut self, limit: Option<Duration>) -> RenderJob<'a> {
        self.stall_limit = limit;
        self
    }

    /// The same job whose report counts seconds from `start` (when the volume was opened,
    /// say) instead of from the job's start.
    pub fn timed_from(mut self, start: Instant) -> RenderJob<'a> {
        self.started = Some(start);
        self
    }

    /// The work split.
    pub fn strategy(&self) -> &Strategy {
        &self.strategy
    }

    /// What the progress counter of a one-rank job counts up to: the tiles, or the non-empty
    /// leaves in view.
    pub fn work_units(&self) -> u64 {
        let cx = &self.cx;
        work_units(cx.source, cx.view, cx.tf, &self.driver_options())
    }

    /// The render driver's options for the one item of a one-rank job.
    fn driver_options(&self) -> RenderOptions {
        let cx = &self.cx;
        RenderOptions {
            integrator: cx.integrator,
            engine: cx.engine,
            tile_size: self.strategy.tile_edge(1),
            threads: self.threads,
            schedule: self.strategy.schedule,
            shading: cx.shading.cloned(),
            mode: cx.mode,
            clip: cx.clip.cloned(),
            progress: self.progress.clone(),
            leaf_table: self.leaf_table.clone(),
            tf_tables: self.tf_tables.clone(),
        }
    }

    /// Runs the whole job in this process on `ranks` ranks connected by the in-process
    /// transport ([`ThreadTransport`]): one rank on the calling thread, several on threads of
    /// their own (sharing the volume). The single-process render is `run_in_process(1)`.
    pub fn run_in_process(&self, ranks: usize) -> Result<RenderResult, RenderJobError> {
        if ranks <= 1 {
            let Some(transport) = ThreadTransport::network(ranks).pop() else {
                return Err(RenderJobError::Job(JobError::Plan {
                    rank: 0,
                    message: "a job needs at least one rank".into(),
                }));
            };
            return self
                .run_rank(&transport, &NoHooks, &|_| {}, true)
                .and_then(|out| out.ok_or_else(|| no_image(0)));
        }
        let results = run_in_process(ranks, |t| self.run_rank(t, &NoHooks, &|_| {}, true));
        let mut outcomes = Vec::with_capacity(ranks);
        for (rank, result) in results.into_iter().enumerate() {
            outcomes.push(result.unwrap_or_else(|panic| {
                Err(RenderJobError::Job(JobError::Failed {
                    rank,
                    message: panic,
                }))
            }));
        }
        // A worker whose setup failed only left the job; its own error says why.
        if let Some(setup) = outcomes.iter().skip(1).find_map(|o| match o {
            Err(e @ RenderJobError::Setup(_)) => Some(e.clone()),
            _ => None,
        }) {
            return Err(setup);
        }
        outcomes
            .swap_remove(0)
            .and_then(|out| out.ok_or_else(|| no_image(0)))
    }

    /// Runs this rank's part of the job over `transport` (every rank with the same job):
    /// `Some` result on rank 0, `None` on the others. `hooks` sees this rank's items and
    /// phases; `abandon` is called on rank 0 when the job fails while its own render thread is
    /// inside an item ([`run_job_with`]). A worker whose renderer cannot be set up gets
    /// [`RenderJobError::Setup`] without having joined the job; it should tell rank 0.
    pub fn run_on(
        &self,
        transport: &dyn Transport,
        hooks: &dyn JobHooks,
        abandon: &dyn Fn(&JobError),
    ) -> Result<Option<RenderResult>, RenderJobError> {
        self.run_rank(transport, hooks, abandon, false)
    }

    /// [`RenderJob::run_on`]; with `own_errors`, a one-rank job returns the render driver's
    /// own error ([`RenderJobError::Render`]) in place of the job's.
    fn run_rank(
        &self,
        transport: &dyn Transport,
        hooks: &dyn JobHooks,
        abandon: &dyn Fn(&JobError),
        own_errors: bool,
    ) -> Result<Option<RenderResult>, RenderJobError> {
        let started = self.started.unwrap_or_else(Instant::now);
        hooks.event("frame_start");
        if transport.size() <= 1 {
            return self.run_alone(transport, hooks, started, own_errors);
        }
        let cx = &self.cx;
        let table = match &self.leaf_table {
            Some(table) => table.clone(),
            None => Arc::new(LeafTable::new(cx)),
        };
        let LeafPlanning {
            plans,
            skipped_empty,
            clipped,
        } = plan_leaves_with(cx.source, cx.view, &table);
        hooks.event("planned");
        let s = &self.strategy;
        let tile_size = s.tile_edge(transport.size());
        let mut plan = plan_job(
            cx.view.width,
            cx.view.height,
            &plans,
            s.schedule,
            tile_size,
            s.grouping(transport.size()),
            s.assignment,
            s.compositing,
        );
        plan.stall_limit = self.stall_limit;
        plan.mode = cx.mode;
        let renderer = SweepRenderer::new(
            cx.source,
            cx.view,
            cx.tf,
            cx.integrator,
            plans,
            self.threads,
        )
        .map_err(RenderJobError::Setup)?
        .with_shading(cx.shading.cloned())
        .with_engine(cx.engine)
        .with_mode(cx.mode)
        .with_clip(cx.clip.cloned());
        let renderer = match &self.tf_tables {
            Some(tables) => renderer.with_tf_tables(tables.clone()),
            None => renderer,
        };
        hooks.event("renderer_ready");
        let hooked = Hooked {
            inner: &renderer,
            hooks,
        };
        let outcome = run_job_with(transport, &hooked, &plan, abandon);
        hooks.event("job_end");
        let Some(mut out) = outcome.map_err(RenderJobError::Job)? else {
            return Ok(None);
        };
        // A per-ray statistic gets its colour once, on the finished image.
        renderer.finish(&mut out.rgba);
        let planned = Planned {
            clamped: false,
            skipped_empty,
            clipped,
            work_items: plan.items.len(),
            tile_size,
        };
        Ok(Some(self.result(out, planned, started)))
    }

    /// A job of one rank: one item, the whole image, rendered by the render driver.
    fn run_alone(
        &self,
        transport: &dyn Transport,
        hooks: &dyn JobHooks,
        started: Instant,
        own_errors: bool,
    ) -> Result<Option<RenderResult>, RenderJobError> {
        let cx = &self.cx;
        let (width, height) = (cx.view.width, cx.view.height);
        let plan = JobPlan {
            width,
            height,
            items: vec![WorkItem::Tile {
                id: 0,
                x0: 0,
                y0: 0,
                x1: width,
                y1: height,
            }],
            schedule: Schedule::Tiles,
            assignment: self.strategy.assignment,
            compositing: Compositing::Gather,
            master_renders: true,
            stall_limit: self.stall_limit,
            mode: cx.mode,
        };
        hooks.event("planned");
        let renderer = WholeImage::new(cx.source, cx.view, cx.tf, self.driver_options());
        hooks.event("renderer_ready");
        let hooked = Hooked {
            inner: &renderer,
            hooks,
        };
        let outcome = run_job_with(transport, &hooked, &plan, &|_| {});
        hooks.event("job_end");
        let out = match outcome {
            Ok(out) => out,
            Err(e) => {
                return Err(match renderer.into_error() {
                    Some(own) if own_errors => RenderJobError::Render(own),
                    _ => RenderJobError::Job(e),
                });
            }
        };
        let Some(out) = out else {
            return Ok(None);
        };
        let (skipped_empty, clipped) = renderer.planning();
        let planned = Planned {
            clamped: true,
            skipped_empty,
            clipped,
            work_items: plan.items.len(),
            tile_size: self.strategy.tile_edge(1),
        };
        Ok(Some(self.result(out, planned, started)))
    }

    /// Rank 0's result from the job's output (its pixels finished; clamped into [0, 1] here
    /// unless `planned.clamped` says the renderer did) and the planning.
    fn result(&self, out: JobOutput, planned: Planned, started: Instant) -> RenderResult {
        let pixels = if planned.clamped {
            out.rgba
        } else {
            out.rgba
                .into_iter()
                .map(|c| c.map(|v| v.clamp(0.0, 1.0)))
                .collect()
        };
        let image = Image {
            width: out.width,
            height: out.height,
            pixels,
        };
        let seconds = started.elapsed().as_secs_f64();
        let threads = match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        };
        let report = JobReport {
            counters: out.counters,
            per_rank: out.ranks,
            leaves_skipped_empty: planned.skipped_empty,
            leaves_clipped: planned.clipped,
            work_items: planned.work_items,
            tile_size: planned.tile_size,
            threads,
            seconds,
            // Read at the image ready, before any writer's buffers (docs/out-of-core.md).
            peak_rss_bytes: peak_rss_bytes(),
        };
        RenderResult { image, report }
    }
}

/// What the job's planning decided, for its report.
struct Planned {
    /// The pixels are clamped already (the render driver's image).
    clamped: bool,
    skipped_empty: u64,
    clipped: u64,
    work_items: usize,
    tile_size: u32,
}

/// The error of a rank 0 that returned no image (cannot happen: rank 0 always has one).
fn no_image(rank: usize) -> RenderJobError {
    RenderJobError::Job(JobError::Failed {
        rank,
        message: "rank 0 returned no image".into(),
    })
}

/// A renderer with the job's hooks around every item.
struct Hooked<'r> {
    inner: &'r dyn WorkRenderer,
    hooks: &'r dyn JobHooks,
}

impl WorkRenderer for Hooked<'_> {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        self.hooks.item_start(item);
        let out = self.inner.render(item);
        self.hooks.item_end(item);
        out
    }

    fn render_behind(&self, item: &WorkItem, run: &mut RunImage) -> Result<Counters, String> {
        self.hooks.item_start(item);
        let out = self.inner.render_behind(item, run);
        self.hooks.item_end(item);
        out
    }
}

#[cfg(test)]
#[path = "render_job_tests.rs"]
mod tests;
