//! A worker rank: renders its items, sends results (to the master, or piecewise to the region
//! owners), composites its own region under direct send, and reports failures to the master.

use crate::composite::RegionCompositor;
use crate::protocol::{Counters, Message, PixelRect, WorkItem};
use crate::schedule::{clip_rows, static_share, Assignment, Compositing};
use crate::threads::panic_text;
use crate::transport::{Received, Transport};
use crate::{RankContext, WorkRenderer, POLL};
use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

/// Requests a worker keeps outstanding under dynamic assignment (one item in hand, one queued).
pub(crate) const REQUESTS_AHEAD: usize = 2;

/// Renders one item, catching panics, timing it and checking the result's shape, and adds
/// it to this rank's statistics.
pub(crate) fn render_item(
    cx: &mut RankContext,
    renderer: &dyn WorkRenderer,
    item: &WorkItem,
) -> Result<PixelRect, String> {
    let (outcome, seconds) = render_checked(renderer, item, cx.plan.width, cx.plan.height);
    record(cx, outcome, seconds)
}

/// Adds one rendered item (its outcome and seconds) to this rank's statistics.
pub(crate) fn record(
    cx: &mut RankContext,
    outcome: Result<(PixelRect, Counters), String>,
    seconds: f64,
) -> Result<PixelRect, String> {
    cx.stats.render_seconds += seconds;
    let (pixels, counters) = outcome?;
    cx.stats.counters.add(&counters);
    cx.stats.items_rendered += 1;
    Ok(pixels)
}

/// Renders one item of a `width x height` image, catching panics and checking the result's
/// shape; its pixels and counters, and the seconds it took. Touches no transport, so it may
/// run on another thread.
pub(crate) fn render_checked(
    renderer: &dyn WorkRenderer,
    item: &WorkItem,
    width: u32,
    height: u32,
) -> (Result<(PixelRect, Counters), String>, f64) {
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| renderer.render(item)));
    let seconds = start.elapsed().as_secs_f64();
    let result = match outcome {
        Ok(Ok(result)) => result,
        Ok(Err(cause)) => return (Err(cause), seconds),
        Err(panic) => {
            let cause = format!(
                "renderer panicked on work item {}: {}",
                item.id(),
                panic_text(&*panic)
            );
            return (Err(cause), seconds);
        }
    };
    let (w, h) = (u64::from(width), u64::from(height));
    let fits = u64::from(result.x0) + u64::from(result.width) <= w
        && u64::from(result.y0) + u64::from(result.height) <= h;
    if result.rgba.len() as u64 != u64::from(result.width) * u64::from(result.height) || !fits {
        let cause = format!(
            "renderer returned {} pixels for a {}x{} rectangle at ({}, {}) of the {w}x{h} image (work item {})",
            result.rgba.len(),
            result.width,
            result.height,
            result.x0,
            result.y0,
            item.id()
        );
        return (Err(cause), seconds);
    }
    let pixels = PixelRect {
        x0: result.x0,
        y0: result.y0,
        width: result.width,
        height: result.height,
        rgba: result.rgba,
    };
    (Ok((pixels, result.counters)), seconds)
}

/// Runs a worker rank to the end; a failure is reported to the master and is `Ok` here unless
/// even the report cannot be sent.
pub(crate) fn run_worker(cx: &mut RankContext, renderer: &dyn WorkRenderer) -> Result<(), String> {
    let rank = cx.transport.rank();
    let region = cx.layout.region_rect(rank, cx.plan.width);
    let compositor = match cx.plan.compositing {
        Compositing::Gather => None,
        Compositing::DirectSend => Some(
            RegionCompositor::new(region, cx.plan.schedule, &cx.layout.slot_of)
                .with_mode(cx.plan.mode),
        ),
    };
    let dynamic = cx.plan.assignment == Assignment::Dynamic;
    let queue = if dynamic {
        VecDeque::new()
    } else {
        static_share(
            cx.plan.items.len(),
            rank,
            cx.transport.size(),
            cx.plan.master_renders,
        )
        .into_iter()
        .map(|i| cx.plan.items[i].clone())
        .collect()
    };
    let mut state = WorkerState {
        queue,
        no_more_work: !dynamic,
        compositor,
        started: false,
        stopped: false,
    };
    match state.work(cx, renderer) {
        Ok(()) => Ok(()),
        Err(cause) => match cx.send(0, &Message::Error(cause.clone())) {
            Ok(()) => Ok(()),
            // The master already ended the job (and told us so): nothing is wrong here.
            Err(_) if stop_was_sent(cx) => Ok(()),
            Err(_) => Err(format!("rank {rank}: {cause}")),
        },
    }
}

/// Whether a `Stop` from the master is among the messages already received.
fn stop_was_sent(cx: &RankContext) -> bool {
    while let Ok(Some(event)) = cx.transport.recv_timeout(Duration::ZERO) {
        if let Received::Message(envelope) = event {
            if envelope.from == 0
                && Message::decode(envelope.tag, &envelope.bytes) == Ok(Message::Stop)
            {
                return true;
            }
        }
    }
    false
}

struct WorkerState<'a> {
    queue: VecDeque<WorkItem>,
    no_more_work: bool,
    compositor: Option<RegionCompositor<'a>>,
    started: bool,
    stopped: bool,
}

impl<'a> WorkerState<'a> {
    fn work(
        &mut self,
        cx: &mut RankContext<'a>,
        renderer: &dyn WorkRenderer,
    ) -> Result<(), String> {
        let dynamic = cx.plan.assignment == Assignment::Dynamic;
        // Start handshake: no rank sends job messages to a worker before it is in the job.
        cx.send(0, &Message::Ready)?;
        while !self.started && !self.stopped {
            if let Some(event) = cx.transport.recv_timeout(POLL)? {
                self.handle(cx, event)?;
            }
        }
        if dynamic && !self.stopped {
            // Keep REQUESTS_AHEAD requests outstanding, so that the next item is already here
            // while the master is busy rendering one of its own.
            for _ in 0..REQUESTS_AHEAD {
                cx.send(0, &Message::Request)?;
            }
        }
        loop {
            while !self.stopped {
                let Some(event) = cx.transport.recv_timeout(Duration::ZERO)? else {
                    break;
                };
                self.handle(cx, event)?;
            }
            if self.stopped {
                return Ok(());
            }
            if let Some(item) = self.queue.pop_front() {
                let pixels = render_item(cx, renderer, &item)?;
                self.deliver(cx, item.id(), pixels)?;
                if dynamic && !self.no_more_work {
                    cx.send(0, &Message::Request)?;
                }
                continue;
            }
            let region_pending = self.compositor.as_ref().is_some_and(|c| !c.is_complete());
            if !self.no_more_work || region_pending {
                if let Some(event) = cx.transport.recv_timeout(POLL)? {
                    self.handle(cx, event)?;
                }
                continue;
            }
            if let Some(compositor) = self.compositor.take() {
                cx.send(0, &Message::Region(compositor.into_pixels()))?;
            }
            let stats = cx.final_stats();
            cx.send(0, &Message::Done(stats))?;
            break;
        }
        // End handshake: wait for the master to end the job, so that a next job on the same
        // transport cannot receive this job's messages.
        while !self.stopped {
            if let Some(event) = cx.transport.recv_timeout(POLL)? {
                self.handle(cx, event)?;
            }
        }
        Ok(())
    }

    /// Sends a rendered result on: whole to the master, or clipped to every region owner.
    fn deliver(
        &mut self,
        cx: &mut RankContext<'a>,
        item_id: u32,
        pixels: PixelRect,
    ) -> Result<(), String> {
        let Some(compositor) = self.compositor.as_mut() else {
            let result = crate::protocol::ItemResult {
                x0: pixels.x0,
                y0: pixels.y0,
                width: pixels.width,
                height: pixels.height,
                rgba: pixels.rgba,
                counters: Default::default(),
            };
            return cx.send(0, &Message::Result { item_id, result });
        };
        let me = cx.transport.rank();
        for (owner, &(y0, y1)) in cx.layout.regions.iter().enumerate() {
            let piece = clip_rows(&pixels, y0, y1);
            if owner == me {
                let start = Instant::now();
                compositor.accept(item_id, piece)?;
                cx.stats.composite_seconds += start.elapsed().as_secs_f64();
            } else {
                cx.send(
                    owner,
                    &Message::Piece {
                        item_id,
                        pixels: piece,
                    },
                )?;
            }
        }
        Ok(())
    }

    fn handle(&mut self, cx: &mut RankContext<'a>, event: Received) -> Result<(), String> {
        let envelope = match event {
            Received::Gone(0) if !self.stopped => return Err("the master (rank 0) exited".into()),
            Received::Gone(_) => return Ok(()),
            Received::Message(envelope) => envelope,
        };
        let from = envelope.from;
        let message = Message::decode(envelope.tag, &envelope.bytes)
            .map_err(|e| format!("from rank {from}: {e}"))?;
        match message {
            Message::Stop => self.stopped = true,
            Message::Go if from == 0 => self.started = true,
            Message::Assign(item) if from == 0 => self.queue.push_back(item),
            Message::NoMoreWork if from == 0 => self.no_more_work = true,
            Message::Piece { item_id, pixels } => {
                let Some(compositor) = self.compositor.as_mut() else {
                    return Err(format!(
                        "unexpected piece of work item {item_id} from rank {from}"
                    ));
                };
                let start = Instant::now();
                compositor
                    .accept(item_id, pixels)
                    .map_err(|e| format!("from rank {from}: {e}"))?;
                cx.stats.composite_seconds += start.elapsed().as_secs_f64();
            }
            other => {
                return Err(format!(
                    "unexpected message of kind {} from rank {from}",
                    other.tag()
                ))
            }
        }
        Ok(())
    }
}
