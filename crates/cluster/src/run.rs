//! Runs: consecutive leaf groups (in visibility order) that one rank renders into one image
//! and sends as one piece, and the render thread that makes them.
//!
//! A leaf group behind the groups a rank has just rendered is rendered straight into their
//! image, behind what it holds: the rays go on where they stopped, as in a one-rank render of
//! all those leaves. So a run costs one image and one piece, however many groups it holds,
//! where a piece per group costs its own image (zeroed, converted to f32, sent, decoded and
//! composited), and the groups' pieces overlap on screen: on ML 256^3 at 512x512 the 16
//! guided groups of a 2-rank job covered 650,000 pixels for a 262,144-pixel image. The dealer
//! (deal.rs) keeps each rank's groups consecutive where it can.

use crate::pixel_bytes::PIXEL_BYTES;
use crate::protocol::{Counters, ItemResult, PixelRect, WorkItem};
use crate::schedule::{JobPlan, Schedule};
use crate::watchdog::InHand;
use crate::worker::{misfit, render_checked, timed_catching_panics, Outcomes};
use crate::WorkRenderer;
use przsweep_sweep::integrate::Rgba;
use przsweep_sweep::modes::RenderMode;
use przsweep_sweep::Rect;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Instant;

/// The image of one run: f64 pixels of a rectangle of the image, the groups rendered into
/// it and the part they drew.
pub struct RunImage {
    mode: RenderMode,
    /// The whole image's rectangle: every group's pixels lie in it.
    image: Rect,
    /// The rectangle `pixels` holds (empty before the first use).
    area: Rect,
    /// The pixels of `area`, rows top to bottom; zero outside `drawn`.
    pixels: Vec<Rgba>,
    /// The union of the rectangles drawn in this run (`None`: nothing yet).
    drawn: Option<Rect>,
    /// The run's item ids, front to back.
    ids: Vec<u32>,
    /// The visibility order of the group after the run's last one.
    next_order: u32,
}

impl RunImage {
    /// An empty run of a `width x height` image combining under `mode`.
    pub fn new(width: u32, height: u32, mode: RenderMode) -> RunImage {
        RunImage {
            mode,
            image: Rect {
                x0: 0,
                y0: 0,
                x1: width,
                y1: height,
            },
            area: Rect::default(),
            pixels: Vec::new(),
            drawn: None,
            ids: Vec::new(),
            next_order: 0,
        }
    }

    /// Whether the run holds no group yet.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Whether the group of visibility order `order` goes on this run: the run is empty or
    /// ends just in front of it.
    pub fn continues(&self, order: u32) -> bool {
        self.is_empty() || self.next_order == order
    }

    /// The run's pixels for rendering into, as the f64 pixels of a rectangle that holds
    /// `area` (clipped to the image), and that rectangle. Keep `area` the same for every group
    /// of a run (a renderer's whole footprint, say): a larger one moves what is drawn into a
    /// new buffer.
    pub fn pixels_for(&mut self, area: Rect) -> (Rect, &mut [Rgba]) {
        let area = area.intersect(&self.image);
        let fits = area.x0 >= self.area.x0
            && area.y0 >= self.area.y0
            && area.x1 <= self.area.x1
            && area.y1 <= self.area.y1;
        if !fits {
            let grown = match self.drawn {
                Some(_) => area.union(&self.area),
                None => area,
            };
            let len = grown.width() as usize * grown.height() as usize;
            let mut pixels = przsweep_sweep::prefault::written_vec([0.0; 4], len);
            if let Some(drawn) = self.drawn {
                copy_rows(&self.pixels, self.area, &mut pixels, grown, drawn);
            }
            self.area = grown;
            self.pixels = pixels;
        }
        (self.area, &mut self.pixels)
    }

    /// Records that `rect` (inside the rectangle of [`RunImage::pixels_for`]) was drawn.
    pub fn mark_drawn(&mut self, rect: Rect) {
        if rect.is_empty() {
            return;
        }
        self.drawn = Some(match self.drawn {
            Some(d) => d.union(&rect),
            None => rect,
        });
    }

    /// Combines an item's f32 pixels behind what the run holds (the default
    /// [`WorkRenderer::render_behind`]) and returns its counters; the item must lie inside the
    /// image ([`misfit`]).
    pub fn combine_behind(&mut self, piece: &ItemResult) -> Result<Counters, String> {
        if let Some(why) = misfit(piece, self.image.x1, self.image.y1) {
            return Err(why);
        }
        let rect = Rect {
            x0: piece.x0,
            y0: piece.y0,
            x1: piece.x0 + piece.width,
            y1: piece.y0 + piece.height,
        };
        let mode = self.mode;
        let image = self.image;
        let (area, pixels) = self.pixels_for(image);
        let w = area.width() as usize;
        let pw = piece.width as usize;
        for row in 0..piece.height as usize {
            let at =
                (piece.y0 as usize + row - area.y0 as usize) * w + (piece.x0 - area.x0) as usize;
            let src = &piece.rgba[row * pw..(row + 1) * pw];
            for (acc, p) in pixels[at..at + pw].iter_mut().zip(src) {
                mode.combine(acc, p.map(f64::from));
            }
        }
        self.mark_drawn(rect);
        Ok(piece.counters)
    }

    /// Adds the item `id` of visibility order `order`, just rendered into the run.
    pub(crate) fn push(&mut self, id: u32, order: u32) {
        self.ids.push(id);
        self.next_order = order.wrapping_add(1);
    }

    /// Ends the run: its item ids (front to back) and the drawn part of its image as f32
    /// pixels (empty when nothing was drawn). The buffer is cleared and kept for the next run.
    pub(crate) fn take(&mut self) -> (Vec<u32>, PixelRect) {
        let ids = std::mem::take(&mut self.ids);
        let Some(d) = self.drawn.take() else {
            return (ids, PixelRect::default());
        };
        let (w, dw) = (self.area.width() as usize, d.width() as usize);
        let mut rgba = Vec::with_capacity(dw * d.height() as usize);
        for y in d.y0..d.y1 {
            let at = (y - self.area.y0) as usize * w + (d.x0 - self.area.x0) as usize;
            let row = &mut self.pixels[at..at + dw];
            rgba.extend(row.iter().map(|p| p.map(|v| v as f32)));
            row.fill([0.0; 4]);
        }
        let piece = PixelRect {
            x0: d.x0,
            y0: d.y0,
            width: d.width(),
            height: d.height(),
            rgba,
        };
        (ids, piece)
    }
}

impl RunImage {
    /// Ends the run as the frame of its [`crate::protocol::Message::Result`] (gather
    /// compositing: the piece goes to rank 0 whole), the f64 pixels converted straight into
    /// it ([`crate::protocol::Message::result_frame`]); the buffer is cleared as by
    /// [`RunImage::take`].
    pub(crate) fn take_frame(&mut self) -> (Vec<u32>, Vec<u8>) {
        let ids = std::mem::take(&mut self.ids);
        let Some(d) = self.drawn.take() else {
            let frame = crate::result_wire::result_frame(ids.clone(), (0, 0, 0, 0), |_| {});
            return (ids, frame);
        };
        let (w, dw) = (self.area.width() as usize, d.width() as usize);
        let (area, pixels) = (self.area, &mut self.pixels);
        let rect = (d.x0, d.y0, d.width(), d.height());
        let frame = crate::result_wire::result_frame(ids.clone(), rect, |bytes| {
            for (y, out) in (d.y0..d.y1).zip(bytes.chunks_exact_mut(dw * PIXEL_BYTES)) {
                let at = (y - area.y0) as usize * w + (d.x0 - area.x0) as usize;
                let row = &mut pixels[at..at + dw];
                for (o, p) in out.chunks_exact_mut(PIXEL_BYTES).zip(row.iter()) {
                    for (c, v) in o.chunks_exact_mut(4).zip(p) {
                        c.copy_from_slice(&(*v as f32).to_le_bytes());
                    }
                }
                row.fill([0.0; 4]);
            }
        });
        (ids, frame)
    }
}

/// Copies the rows of `rect` from `src` (the pixels of `from`) into `dst` (those of `to`).
fn copy_rows(src: &[Rgba], from: Rect, dst: &mut [Rgba], to: Rect, rect: Rect) {
    let (fw, tw, rw) = (
        from.width() as usize,
        to.width() as usize,
        rect.width() as usize,
    );
    for y in rect.y0..rect.y1 {
        let s = (y - from.y0) as usize * fw + (rect.x0 - from.x0) as usize;
        let d = (y - to.y0) as usize * tw + (rect.x0 - to.x0) as usize;
        dst[d..d + rw].copy_from_slice(&src[s..s + rw]);
    }
}

/// The render thread's open run as the main thread sees it: whether items went into one,
/// and whether the thread was asked to end it (the answer is still to come).
#[derive(Default)]
pub(crate) struct RunState {
    /// Items went into the run and it has not ended.
    pub open: bool,
    /// [`ToThread::EndRun`] was sent, its answer not yet taken.
    pub ending: bool,
}

impl RunState {
    /// An item's outcome came back: `in_run` when its pixels went into the run.
    pub(crate) fn item_done(&mut self, in_run: bool) {
        self.open |= in_run;
    }

    /// A [`FromThread::Run`] came back (`requested`: the answer to [`ToThread::EndRun`]).
    pub(crate) fn ended(&mut self, requested: bool) {
        self.open = false;
        self.ending &= !requested;
    }

    /// Whether to ask the thread to end its run now: nothing more will be dealt to this rank
    /// (`last`), and the run is open or items on the thread will go into it. The answer
    /// queues behind those items. Marks the request as sent.
    pub(crate) fn end_now(&mut self, plan: &JobPlan, last: bool, items_on_thread: bool) -> bool {
        let end = uses_runs(plan) && last && !self.ending && (self.open || items_on_thread);
        self.ending |= end;
        end
    }
}

/// What a rank's main thread asks of its render thread.
pub(crate) enum ToThread {
    /// Render this item.
    Render(WorkItem),
    /// End the open run (answered with one [`FromThread::Run`], empty when none is open).
    EndRun,
}

/// What a render thread reports, in the order it happens.
pub(crate) enum FromThread {
    /// An item is finished: its id; its pixels when they go out alone (`None`: it joined the
    /// open run), or why it failed; its counters and seconds.
    Item {
        /// The item's id.
        id: u32,
        /// Its pixels (alone) or `None` (in the run), and counters; or the failure.
        outcome: Result<(Option<PixelRect>, Counters), String>,
        /// Seconds it took.
        seconds: f64,
    },
    /// A run ended: its item ids, front to back (empty: there was none), and its pixels.
    Run {
        /// The items the run holds.
        ids: Vec<u32>,
        /// The drawn part of its image (empty when `frame` holds it).
        pixels: PixelRect,
        /// Its [`crate::protocol::Message::Result`] to rank 0, when the thread writes frames
        /// ([`RenderThread::spawn`]).
        frame: Option<Vec<u8>>,
        /// Whether it answers [`ToThread::EndRun`] (else an item that does not continue the
        /// run ended it).
        requested: bool,
    },
}

/// A rank's render thread seen from its main thread: items go in, outcomes
/// ([`FromThread`]) come back in the same order, with the runs' pieces among them. The same
/// for rank 0 and the workers.
pub(crate) struct RenderThread {
    to_thread: mpsc::Sender<ToThread>,
    /// The thread's outcomes, waited for together with the transport.
    pub(crate) outcomes: Outcomes<FromThread>,
    /// Set once this rank will be dealt nothing more ([`render_thread`]).
    closing: Arc<AtomicBool>,
}

impl RenderThread {
    /// Starts [`render_thread`] for `renderer` and `plan` in `scope`; with `frames` it ends
    /// each run as the frame of its result to rank 0 (a worker under gather compositing).
    pub(crate) fn spawn<'scope, 'env>(
        scope: &'scope std::thread::Scope<'scope, 'env>,
        renderer: &'env dyn WorkRenderer,
        plan: &'env JobPlan,
        frames: bool,
    ) -> RenderThread {
        let (to_thread, jobs) = mpsc::channel();
        let (results, from_thread) = mpsc::channel();
        let closing = Arc::new(AtomicBool::new(false));
        let thread_closing = closing.clone();
        scope.spawn(move || render_thread(renderer, plan, frames, jobs, results, &thread_closing));
        RenderThread {
            to_thread,
            outcomes: Outcomes::new(from_thread),
            closing,
        }
    }

    /// Hands `item` to the thread; what is now in hand.
    pub(crate) fn start(&self, item: WorkItem) -> Result<InHand, String> {
        let in_hand = InHand {
            id: item.id(),
            since: Instant::now(),
        };
        self.send(ToThread::Render(item))?;
        Ok(in_hand)
    }

    /// Asks the thread to end its open run before its next item and behind its last.
    pub(crate) fn end_run(&self) -> Result<(), String> {
        self.closing.store(true, Ordering::Relaxed);
        self.send(ToThread::EndRun)
    }

    fn send(&self, job: ToThread) -> Result<(), String> {
        self.to_thread
            .send(job)
            .map_err(|_| "its render thread has exited".to_string())
    }
}

/// Ends `run`: the report of it, with its pixels as the frame of its result to rank 0 when
/// the thread writes `frames` (`requested`: it answers [`ToThread::EndRun`]).
fn end_run(run: &mut RunImage, frames: bool, requested: bool) -> FromThread {
    let (ids, pixels, frame) = if frames {
        let (ids, frame) = run.take_frame();
        (ids, PixelRect::default(), Some(frame))
    } else {
        let (ids, pixels) = run.take();
        (ids, pixels, None)
    };
    FromThread::Run {
        ids,
        pixels,
        frame,
        requested,
    }
}

/// Whether the items of `plan` on several ranks go into runs: leaf groups do.
pub(crate) fn uses_runs(plan: &JobPlan) -> bool {
    plan.schedule == Schedule::Leaves
}

/// A rank's render thread: renders the items it is given in order and reports each. Under
/// [`uses_runs`] a leaf group that follows the open run in visibility order joins it; any
/// other ends the run first (reported before the item). Once `closing` is set (the rank will
/// be dealt nothing more) the next item ends the open run first too: the run's large piece
/// then travels while the rank's last items render, and only their small pieces are left for
/// the job's end (with the run ended behind the last item, a 2-rank job on ML 256^3 at
/// 512x512 ended 4-12 ms after its last item, converting, encoding, sending and compositing
/// a 2 MB piece). Returns when `jobs` closes or the main thread stops listening.
pub(crate) fn render_thread(
    renderer: &dyn WorkRenderer,
    plan: &JobPlan,
    frames: bool,
    jobs: mpsc::Receiver<ToThread>,
    out: mpsc::Sender<FromThread>,
    closing: &AtomicBool,
) {
    let runs = uses_runs(plan);
    let mut run = RunImage::new(plan.width, plan.height, plan.mode);
    for job in jobs {
        let report = match job {
            ToThread::EndRun => end_run(&mut run, frames, true),
            ToThread::Render(item) => match (&item, runs) {
                (WorkItem::Leaves { id, order, .. }, true) => {
                    let last_items = closing.load(Ordering::Relaxed);
                    let ends = !run.continues(*order) || (last_items && !run.is_empty());
                    if ends && out.send(end_run(&mut run, frames, false)).is_err() {
                        return;
                    }
                    let (outcome, seconds) =
                        timed_catching_panics(&item, || renderer.render_behind(&item, &mut run));
                    if outcome.is_ok() {
                        run.push(*id, *order);
                    }
                    FromThread::Item {
                        id: *id,
                        outcome: outcome.map(|counters| (None, counters)),
                        seconds,
                    }
                }
                _ => {
                    let (outcome, seconds) =
                        render_checked(renderer, &item, plan.width, plan.height);
                    FromThread::Item {
                        id: item.id(),
                        outcome: outcome.map(|(pixels, counters)| (Some(pixels), counters)),
                        seconds,
                    }
                }
            },
        };
        if out.send(report).is_err() {
            return;
        }
    }
}

#[cfg(test)]
#[path = "run_tests.rs"]
mod tests;
