//! The leaves schedule of one process where the lanes apply (the traversal, unshaded,
//! unclipped, compositing, an end-value integrator): every leaf is read once, front to back,
//! and its pixels are split among the threads in bands of image rows, each band composited
//! straight into the image behind what the leaves in front left there. The next leaf is read
//! while the threads traverse this one. So nothing is read twice (as tiles read a leaf once
//! per tile it meets) and no leaf needs an image of its own (as partial images do).
//!
//! The work is a list of items in leaf-major order: reading a leaf (one leaf ahead of its
//! bands), then each of the leaf's bands. Plain threads take the items in that order; a band
//! of leaf `k` waits only for the same band of the leaves in front of it (which were taken
//! earlier, so nothing waits in a cycle) and for leaf `k` to be read. So no thread waits for
//! a whole leaf to finish: a leaf takes about a millisecond, and a barrier after each (or
//! waking pool threads for each, as a join does) cost a quarter of a render's time on a
//! 2-core virtual machine.
//!
//! Every pixel still meets its leaves in the plan's front-to-back order with the same lane
//! arithmetic as a tile walk, so the image is the tiles schedule's up to the lanes' grouping
//! (a block's truncation degree is chosen for its sixteen lanes together: within 5e-9).

use crate::integrate::{IntegratorKind, Rgba};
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
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, RwLock};

/// The end-value integrator whose lanes render `cx` in place, or `None` when `cx` needs
/// something the lanes do not do (the vertex sweep, shading, a clip region, another mode,
/// `trilinear`): then the leaves schedule takes partial images.
pub(crate) fn lanes_kind(cx: &RenderContext) -> Option<EndValueKind> {
    let in_place = renders_in_place(
        cx.engine,
        cx.integrator,
        cx.shading.is_some(),
        cx.clip.is_some(),
        cx.mode,
    );
    match (in_place, PlainIntegrand::of(cx.integrator)) {
        (true, PlainIntegrand::EndValues(kind)) => Some(kind),
        _ => None,
    }
}

/// Whether a render with these settings takes the in-place leaves under `--schedule leaves`
/// (the traversal, unshaded, unclipped, compositing, an integrator of the lanes), on the
/// settings alone, before a render context exists; [`lanes_kind`] asks it too.
pub fn renders_in_place(
    engine: Engine,
    integrator: IntegratorKind,
    shaded: bool,
    clipped: bool,
    mode: RenderMode,
) -> bool {
    engine == Engine::Traverse
        && !shaded
        && !clipped
        && mode == RenderMode::Composite
        && matches!(PlainIntegrand::of(integrator), PlainIntegrand::EndValues(_))
}

/// Reads leaf `id` into `buf` and checks its size ([`crate::render::load_leaf`]); the store's
/// pages are released once copied, also when the read failed.
fn read_leaf(source: &dyn BrickSource, id: usize, buf: &mut Vec<f32>) -> Result<(), Error> {
    let loaded = crate::render::load_leaf(source, id, buf).map(drop);
    source.release(id);
    loaded
}

/// The rows of `target` cut into bands of `height` rows, each its own slice of pixels.
struct Bands<'a> {
    target: Rect,
    height: u32,
    /// One lock per band, never contended: a leaf's band belongs to one thread, and the
    /// leaves follow one another through the barrier.
    pixels: Vec<Mutex<&'a mut [Rgba]>>,
}

impl<'a> Bands<'a> {
    /// `accum`, the pixels of `target`, in bands of `height` rows.
    fn new(target: Rect, height: u32, accum: &'a mut [Rgba]) -> Bands<'a> {
        let w = target.width() as usize;
        let pixels = accum
            .chunks_mut((height as usize * w).max(1))
            .map(Mutex::new)
            .collect();
        Bands {
            target,
            height,
            pixels,
        }
    }

    /// The bands that rows `rect.y0..rect.y1` fall in.
    fn of(&self, rect: Rect) -> std::ops::Range<usize> {
        let b = |y: u32| ((y - self.target.y0) / self.height) as usize;
        b(rect.y0)..b(rect.y1 - 1) + 1
    }

    /// Band `b`'s rectangle (the whole width of the target).
    fn rect(&self, b: usize) -> Rect {
        let y0 = self.target.y0 + b as u32 * self.height;
        Rect {
            y0,
            y1: (y0 + self.height).min(self.target.y1),
            ..self.target
        }
    }

    /// Whether every pixel of `rect` is opaque. Scans row by row and stops at the first
    /// pixel that is not, which in a render that is not yet opaque comes early.
    fn all_opaque(&self, rect: Rect) -> bool {
        let w = self.target.width() as usize;
        let (a, z) = (
            (rect.x0 - self.target.x0) as usize,
            (rect.x1 - self.target.x0) as usize,
        );
        self.of(rect).all(|b| {
            let band = self.rect(b).intersect(&rect);
            let px = lock(&self.pixels[b]);
            (band.y0..band.y1).all(|y| {
                let row = (y - self.target.y0 - b as u32 * self.height) as usize * w;
                px[row + a..row + z].iter().all(|p| p[3] >= OPAQUE_ALPHA)
            })
        })
    }
}

/// The lock's value, also after another thread panicked holding it (the render then ends
/// with that panic anyway).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Waits, spinning and then yielding, until `ready()` or `failed` (a thread failed or
/// panicked and what is waited for may never come).
fn wait_until(failed: &AtomicBool, ready: impl Fn() -> bool) {
    let mut spins = 0u32;
    while !ready() && !failed.load(Ordering::Relaxed) {
        if spins < 256 {
            std::hint::spin_loop();
            spins += 1;
        } else {
            std::thread::yield_now();
        }
    }
}

/// Sets `failed` if the thread that holds it unwinds, so that the others stop waiting.
struct FailOnPanic<'a>(&'a AtomicBool);

impl Drop for FailOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

/// Image rows per band for leaves about `rows` high on `threads` threads: about eight bands
/// per thread and leaf, an even number (two rows of lane blocks), at least 2 and at most 16.
fn band_rows(rows: u32, threads: usize) -> u32 {
    let per = rows.div_ceil(8 * threads.max(1) as u32);
    (per.div_ceil(2) * 2).clamp(2, 16)
}

/// Leaves read ahead and being traversed at most: leaf `k` lives in slot `k % SLOTS`.
const SLOTS: usize = 3;

/// The leaf copies an in-place render reads into (one per slot), kept by a caller that renders
/// many items so that each item does not fault in fresh buffers: a leaf of 32^3 cells is
/// 157 KB, and a 2-rank job on ML 256^3 at 512x512 faulted about 80 times per item more
/// with fresh ones (of some 6,000-9,000 faults per rank).
#[derive(Debug, Default)]
pub struct LeafSlots([Vec<f32>; SLOTS]);

/// One unit of work.
#[derive(Debug, Clone, Copy)]
enum Item {
    /// Read leaf `k` (of the visible leaves).
    Read(usize),
    /// Traverse band `band` of leaf `k`; it is number `turn` among the leaves on that band.
    Band { k: usize, band: usize, turn: usize },
}

/// The items of `visible` in `bands`: leaf 0 is read first; then, for each leaf `k`, the
/// reading of leaf `k + 1` and the bands of leaf `k`.
fn items(visible: &[(LeafPlan, Rect)], bands: &Bands) -> Vec<Item> {
    let mut turns = vec![0usize; bands.pixels.len()];
    let mut out = vec![Item::Read(0)];
    for (k, (_, clip)) in visible.iter().enumerate() {
        if k + 1 < visible.len() {
            out.push(Item::Read(k + 1));
        }
        for band in bands.of(*clip) {
            out.push(Item::Band {
                k,
                band,
                turn: turns[band],
            });
            turns[band] += 1;
        }
    }
    out
}

/// Renders the leaves of `plans` (front to back) of `cx` that meet `target` with the lanes of
/// [`lanes_kind`], compositing into `accum`, the pixels of `target` (rows top to bottom, behind
/// what they hold), and returns their counters; `None`, with nothing drawn, when the lanes do
/// not render `cx` in place (the caller's other path then renders): the one test of every
/// schedule that can take the in-place path. With `parallel`, on as many threads as the
/// current rayon pool has; else everything on the calling thread. `tick` is called once per
/// leaf that meets `target`. The leaves are read into `slots`' buffers, which keep their
/// memory for the caller's next render.
#[allow(clippy::too_many_arguments)]
pub(crate) fn render_in_place_if_lanes(
    cx: &RenderContext,
    plans: &[LeafPlan],
    tables: &TfTables,
    target: Rect,
    accum: &mut [Rgba],
    parallel: bool,
    tick: &(dyn Fn() + Sync),
    slots: &mut LeafSlots,
) -> Result<Option<RenderStats>, Error> {
    let Some(kind) = lanes_kind(cx) else {
        return Ok(None);
    };
    let visible: Vec<(LeafPlan, Rect)> = plans
        .iter()
        .map(|p| (*p, p.rect.intersect(&target)))
        .filter(|(_, clip)| !clip.is_empty())
        .collect();
    let threads = if parallel {
        rayon::current_num_threads().max(1)
    } else {
        1
    };
    if visible.is_empty() {
        return Ok(Some(RenderStats::default()));
    }
    let mean_rows = visible.iter().map(|(_, c)| c.height()).sum::<u32>() / visible.len() as u32;
    let bands = Bands::new(target, band_rows(mean_rows, threads), accum);
    let items = items(&visible, &bands);
    let mut job = Job {
        cx,
        lanes: kind.lanes(),
        pass: LeafPass::new(Engine::Traverse, cx.integrator, cx.view),
        isa: LaneIsa::best(),
        tables,
        visible: &visible,
        bands_left: visible
            .iter()
            .map(|(_, c)| AtomicUsize::new(bands.of(*c).len()))
            .collect(),
        bands_drawn: visible.iter().map(|_| AtomicUsize::new(0)).collect(),
        turns_done: (0..bands.pixels.len())
            .map(|_| AtomicUsize::new(0))
            .collect(),
        bands,
        items,
        next: AtomicUsize::new(0),
        slots: std::array::from_fn(|i| RwLock::new(std::mem::take(&mut slots.0[i]))),
        in_slot: std::array::from_fn(|_| AtomicUsize::new(usize::MAX)),
        failed: AtomicBool::new(false),
        error: Mutex::new(None),
        stats: Mutex::new(RenderStats::default()),
        tick,
    };
    if threads == 1 {
        job.run();
    } else {
        std::thread::scope(|s| {
            for _ in 1..threads {
                s.spawn(|| job.run());
            }
            job.run();
        });
    }
    for (keep, slot) in slots.0.iter_mut().zip(job.slots.iter_mut()) {
        *keep = std::mem::take(slot.get_mut().unwrap_or_else(|e| e.into_inner()));
    }
    if let Some(e) = lock(&job.error).take() {
        return Err(e);
    }
    let stats = lock(&job.stats).clone();
    Ok(Some(stats))
}

/// What the threads of one in-place render share.
struct Job<'a> {
    cx: &'a RenderContext<'a>,
    lanes: crate::traverse::simd::LaneIntegrator,
    pass: LeafPass,
    isa: LaneIsa,
    tables: &'a TfTables,
    /// The leaves meeting the target, front to back, with their part of it.
    visible: &'a [(LeafPlan, Rect)],
    bands: Bands<'a>,
    items: Vec<Item>,
    /// The next item to take.
    next: AtomicUsize,
    /// Per leaf: its bands not yet finished (its slot is free again at 0).
    bands_left: Vec<AtomicUsize>,
    /// Per leaf: its bands that were not all opaque before it.
    bands_drawn: Vec<AtomicUsize>,
    /// Per band: how many leaves have finished on it.
    turns_done: Vec<AtomicUsize>,
    /// The samples of leaf `k` are in slot `k % SLOTS` once `in_slot[k % SLOTS] == k`.
    slots: [RwLock<Vec<f32>>; SLOTS],
    in_slot: [AtomicUsize; SLOTS],
    failed: AtomicBool,
    /// The first error.
    error: Mutex<Option<Error>>,
    stats: Mutex<RenderStats>,
    tick: &'a (dyn Fn() + Sync),
}

impl Job<'_> {
    /// One thread's part: items in order until none are left or the render failed.
    fn run(&self) {
        let _guard = FailOnPanic(&self.failed);
        let mut counts = TraverseCounts::default();
        while !self.failed.load(Ordering::Relaxed) {
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            match self.items.get(i) {
                None => break,
                Some(&Item::Read(k)) => self.read(k),
                Some(&Item::Band { k, band, turn }) => counts += self.band(k, band, turn),
            }
        }
        let mut st = lock(&self.stats);
        st.crossings += counts.crossings;
        st.segments += counts.segments;
    }

    /// Reads leaf `k` into its slot once the leaf that held the slot is finished.
    fn read(&self, k: usize) {
        let s = k % SLOTS;
        if k >= SLOTS {
            let old = &self.bands_left[k - SLOTS];
            wait_until(&self.failed, || old.load(Ordering::Acquire) == 0);
        }
        let mut slot = self.slots[s].write().unwrap_or_else(|e| e.into_inner());
        match read_leaf(self.cx.source, self.visible[k].0.id, &mut slot) {
            Ok(()) => self.in_slot[s].store(k, Ordering::Release),
            Err(e) => {
                lock(&self.error).get_or_insert(e);
                self.failed.store(true, Ordering::Relaxed);
            }
        }
    }

    /// Band `band` of leaf `k`, once the leaves in front of it on that band are done and
    /// leaf `k` is read (it is turn `turn` on the band).
    fn band(&self, k: usize, band: usize, turn: usize) -> TraverseCounts {
        let done = &self.turns_done[band];
        wait_until(&self.failed, || done.load(Ordering::Acquire) == turn);
        let s = k % SLOTS;
        wait_until(&self.failed, || {
            self.in_slot[s].load(Ordering::Acquire) == k
        });
        if self.failed.load(Ordering::Relaxed) {
            return TraverseCounts::default();
        }
        let (plan, clip) = self.visible[k];
        let rect = self.bands.rect(band);
        let part = clip.intersect(&rect);
        let mut counts = TraverseCounts::default();
        if !self.bands.all_opaque(part) {
            self.bands_drawn[k].fetch_add(1, Ordering::Relaxed);
            let samples = self.slots[s].read().unwrap_or_else(|e| e.into_inner());
            let leaf = self.cx.source.layout().leaf(plan.id);
            // read_leaf checked the size, so the samples always fit the leaf.
            if let Some(samples) = LeafSamples::new(&samples, leaf) {
                let lanes = LaneLeaf {
                    view: self.cx.view,
                    samples: &samples,
                    tf: self.tables.lanes(),
                    kind: self.lanes,
                    crossings: self.pass.crossings,
                    clip: part,
                    rect,
                };
                let mut pixels = lock(&self.bands.pixels[band]);
                counts = traverse_leaf_lanes(&lanes, &mut pixels, self.isa);
            }
        }
        done.fetch_add(1, Ordering::Release);
        if self.bands_left[k].fetch_sub(1, Ordering::AcqRel) == 1 {
            self.leaf_done(k);
        }
        counts
    }

    /// Counts leaf `k`, all of whose bands are done, and ticks the progress.
    fn leaf_done(&self, k: usize) {
        {
            let mut st = lock(&self.stats);
            if self.bands_drawn[k].load(Ordering::Relaxed) == 0 {
                st.leaves_skipped_opaque += 1;
            } else {
                st.leaves_rendered += 1;
            }
        }
        (self.tick)();
    }
}

#[cfg(test)]
#[path = "leaf_major_tests.rs"]
mod tests;
