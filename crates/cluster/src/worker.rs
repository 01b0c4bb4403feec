//! A worker rank: renders its items, sends results (to the master, or piecewise to the region
//! owners), composites its own region under direct send, and reports failures to the master.

use crate::composite::RegionCompositor;
use crate::deal::{opening, Deal};
use crate::protocol::{Counters, ItemResult, Message, PixelRect, WorkItem};
use crate::run::{FromThread, RenderThread, RunState};
use crate::schedule::{clip_rows, heartbeat_interval, static_share, Assignment, Compositing};
use crate::threads::panic_text;
use crate::transport::{Received, Transport};
use crate::watchdog::{stuck, InHand};
use crate::{JobError, RankContext, TransportError, WorkRenderer, POLL};
use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Requests a worker keeps outstanding under dynamic assignment (one item in hand, one queued);
/// the first ones are answered with the start handshake's Go, without being sent.
pub(crate) const REQUESTS_AHEAD: usize = 2;

/// Items a rank keeps on its render thread's channel (the one rendering and the next), so that
/// the thread goes on to the next item without waiting for this thread to wake up.
pub(crate) const ON_THREAD: usize = 2;

/// The longest a rank whose render thread has an item sleeps between two looks at its
/// transport when a message may be urgent: a peer's large send to it completes only when it
/// looks, and a reply it waits for feeds its render thread.
pub(crate) const ITEM_POLL: Duration = Duration::from_millis(1);

/// The longest such sleep when nothing the rank receives is urgent: a worker whose render
/// thread holds [`ON_THREAD`] items and that receives no pieces, or rank 0 while a quarter or
/// more of the work is still to be dealt (items are then long, and a worker's result waits in
/// its transport, holding up no thread: sends do not block). Each wake-up of a rank's main
/// thread takes a core from a render thread: with 1 ms sleeps a 2-rank job on 2 cores (ML
/// 256^3 at 512x512) switched context about 530 times per rank, with these about 425.
pub(crate) const CALM_POLL: Duration = Duration::from_millis(3);

/// The outcomes of a rank's render thread, waited for together with the transport: the rank
/// probes its transport, then sleeps on the thread's channel, so that a finished item is seen
/// at once (and the next one handed over) while an idle transport costs one wake-up per poll
/// interval. Each look takes every message that has arrived (a worker's request and the
/// result behind it come together), so no quicker look follows a message: sleeps that
/// started at 0.2 ms after each one and doubled cost rank 0's main thread 13 ms of CPU per
/// 2-rank job on ML 256^3 at 512x512, whole-interval sleeps 11.5 ms.
pub(crate) struct Outcomes<O> {
    from_thread: mpsc::Receiver<O>,
    /// An outcome that arrived during [`Outcomes::wait`], not yet taken.
    ready: Option<O>,
}

impl<O> Outcomes<O> {
    /// The outcomes arriving on `from_thread`.
    pub(crate) fn new(from_thread: mpsc::Receiver<O>) -> Self {
        Outcomes {
            from_thread,
            ready: None,
        }
    }

    /// The thread's next outcome if it is in (`Ok(None)` while the item runs); `Err` when the
    /// thread has exited.
    pub(crate) fn take(&mut self) -> Result<Option<O>, String> {
        if let Some(outcome) = self.ready.take() {
            return Ok(Some(outcome));
        }
        match self.from_thread.try_recv() {
            Ok(outcome) => Ok(Some(outcome)),
            Err(mpsc::TryRecvError::Empty) => Ok(None),
            Err(mpsc::TryRecvError::Disconnected) => Err("its render thread has exited".into()),
        }
    }

    /// Looks at `transport` once and returns what arrived; if nothing did, sleeps until the
    /// thread's outcome arrives (kept for [`Outcomes::take`]) or `interval` is over.
    pub(crate) fn wait(
        &mut self,
        transport: &dyn Transport,
        interval: Duration,
    ) -> Result<Option<Received>, TransportError> {
        if let Some(event) = transport.recv_timeout(Duration::ZERO)? {
            return Ok(Some(event));
        }
        if self.ready.is_none() {
            match self.from_thread.recv_timeout(interval) {
                Ok(outcome) => self.ready = Some(outcome),
                // Nothing yet, or (`take` reports it) the thread has exited.
                Err(mpsc::RecvTimeoutError::Timeout | mpsc::RecvTimeoutError::Disconnected) => {}
            }
        }
        Ok(None)
    }
}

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
pub(crate) fn record<P>(
    cx: &mut RankContext,
    outcome: Result<(P, Counters), String>,
    seconds: f64,
) -> Result<P, String> {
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
    let (outcome, seconds) = timed_catching_panics(item, || renderer.render(item));
    let result = match outcome {
        Ok(result) => result,
        Err(cause) => return (Err(cause), seconds),
    };
    if let Some(why) = misfit(&result, width, height) {
        return (Err(format!("{why} (work item {})", item.id())), seconds);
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

/// Runs `render` (the renderer's work on `item`), timing it and turning a panic into the
/// error that names the item; its outcome and seconds.
pub(crate) fn timed_catching_panics<T>(
    item: &WorkItem,
    render: impl FnOnce() -> Result<T, String>,
) -> (Result<T, String>, f64) {
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(render));
    let seconds = start.elapsed().as_secs_f64();
    let outcome = outcome.unwrap_or_else(|panic| {
        Err(format!(
            "renderer panicked on work item {}: {}",
            item.id(),
            panic_text(&*panic)
        ))
    });
    (outcome, seconds)
}

/// Why `result` is not a rectangle of pixels inside a `width x height` image, if it is not:
/// its pixel count is not its width times its height, or it reaches past the image.
pub(crate) fn misfit(result: &ItemResult, width: u32, height: u32) -> Option<String> {
    let fits = u64::from(result.x0) + u64::from(result.width) <= u64::from(width)
        && u64::from(result.y0) + u64::from(result.height) <= u64::from(height);
    let count = result.rgba.len() as u64 == u64::from(result.width) * u64::from(result.height);
    (!fits || !count).then(|| {
        format!(
            "renderer returned {} pixels for a {}x{} rectangle at ({}, {}) of the {width}x{height} image",
            result.rgba.len(),
            result.width,
            result.height,
            result.x0,
            result.y0,
        )
    })
}

/// Runs a worker rank to the end; a failure is reported to the master and is `Ok` here unless
/// even the report cannot be sent.
pub(crate) fn run_worker(
    cx: &mut RankContext,
    renderer: &dyn WorkRenderer,
) -> Result<(), JobError> {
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
    let plan = cx.plan;
    // Items render on a second thread, so that this one keeps receiving (a peer's large send
    // completes only when this rank receives it), sends heartbeats and watches the item's time.
    std::thread::scope(|scope| {
        // Under gather a run's piece goes to rank 0 whole: the render thread writes its frame.
        let frames = state.compositor.is_none();
        let mut thread = RenderThread::spawn(scope, renderer, plan, frames);
        let outcome = state.work(cx, &mut thread);
        // The report goes out before the scope joins the render thread, which may be stuck
        // inside an item (rank 0 then ends the job, and under MPI this process with it).
        drop(thread);
        let Err(Cause {
            item,
            lost,
            message,
        }) = outcome
        else {
            return Ok(());
        };
        let (report, error) = match lost {
            Some(peer) => {
                let message = format!("{message} (found by rank {rank})");
                let report = Message::Lost {
                    rank: peer as u32,
                    message: message.clone(),
                };
                (report, JobError::lost(peer, message))
            }
            None => {
                let report = Message::Error {
                    item,
                    message: message.clone(),
                };
                (report, JobError::reported(rank, item, message))
            }
        };
        match cx.send(0, &report) {
            Ok(()) => Ok(()),
            // The master already ended the job (and told us so): nothing is wrong here.
            Err(_) if stop_was_sent(cx) => Ok(()),
            Err(_) => Err(error),
        }
    })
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

/// Why a worker stopped: the cause, the work item to blame if one is, and the peer found
/// lost if that is the cause.
struct Cause {
    item: Option<u32>,
    lost: Option<usize>,
    message: String,
}

impl Cause {
    /// A cause that blames work item `item` (unless a lost peer is the cause).
    fn item(item: u32, cause: Cause) -> Cause {
        Cause {
            item: cause.lost.is_none().then_some(item).or(cause.item),
            ..cause
        }
    }
}

impl From<String> for Cause {
    fn from(message: String) -> Cause {
        Cause {
            item: None,
            lost: None,
            message,
        }
    }
}

impl From<TransportError> for Cause {
    fn from(e: TransportError) -> Cause {
        match e {
            TransportError::PeerLost { rank, message } => Cause {
                item: None,
                lost: Some(rank),
                message,
            },
            other => other.to_string().into(),
        }
    }
}

struct WorkerState<'a> {
    queue: VecDeque<WorkItem>,
    no_more_work: bool,
    compositor: Option<RegionCompositor<'a>>,
    started: bool,
    stopped: bool,
}

impl<'a> WorkerState<'a> {
    fn work(&mut self, cx: &mut RankContext<'a>, thread: &mut RenderThread) -> Result<(), Cause> {
        let dynamic = cx.plan.assignment == Assignment::Dynamic;
        let heartbeat = heartbeat_interval(cx.plan);
        // Start handshake: no rank sends job messages to a worker before it is in the job.
        // Ready goes first, so that rank 0 knows this rank joined even if the opening item
        // below never returns (a frozen or stuck rank is then named as such, not as one that
        // never joined).
        cx.send(0, &Message::Ready)?;
        // The items on the render thread, in order; the first is the one it renders now.
        let mut on_thread: VecDeque<InHand> = VecDeque::new();
        // This rank's opening item starts before the handshake ends, without a message
        // (deal.rs `opening`; under static assignment the first of its share).
        let first = if dynamic {
            let rank = cx.transport.rank();
            let size = cx.transport.size();
            match opening(&cx.plan.items, size, cx.plan.master_renders).1[rank] {
                Some(Deal::Item(position)) => Some(cx.plan.items[position].clone()),
                _ => None,
            }
        } else {
            self.queue.pop_front()
        };
        if let Some(item) = first {
            on_thread.push_back(thread.start(item)?);
        }
        while !self.started && !self.stopped {
            if let Some(event) = cx.transport.recv_timeout(POLL)? {
                self.handle(cx, event)?;
            }
        }
        // Under dynamic assignment the opening item and the master's answers to the other
        // REQUESTS_AHEAD - 1 requests (sent with the Go) stand for this rank's first requests;
        // after each result it asks for one more, so that the next item is already here when
        // it finishes one.
        let mut longest_item = Duration::ZERO;
        let mut run = RunState::default();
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
            if on_thread.len() < ON_THREAD {
                if let Some(item) = self.queue.pop_front() {
                    on_thread.push_back(thread.start(item)?);
                    continue;
                }
            }
            if !on_thread.is_empty() || run.ending {
                match thread.outcomes.take()? {
                    Some(FromThread::Item {
                        id,
                        outcome,
                        seconds,
                    }) => {
                        if let Some(item) = on_thread.pop_front() {
                            longest_item = longest_item.max(item.since.elapsed());
                        }
                        // The next item on the thread starts now.
                        if let Some(next) = on_thread.front_mut() {
                            next.since = Instant::now();
                        }
                        let pixels =
                            record(cx, outcome, seconds).map_err(|e| Cause::item(id, e.into()))?;
                        run.item_done(pixels.is_none());
                        // The request goes first: rank 0 takes messages in the order they were
                        // sent, a large result only when it next looks, and the answer should
                        // be here before the item now rendering ends.
                        if dynamic && !self.no_more_work {
                            let finished = if pixels.is_none() {
                                vec![id]
                            } else {
                                Vec::new()
                            };
                            cx.send(0, &Message::Request { finished })?;
                        }
                        if let Some(pixels) = pixels {
                            self.deliver(cx, vec![id], pixels)
                                .map_err(|e| Cause::item(id, e))?;
                        }
                        continue;
                    }
                    Some(FromThread::Run {
                        ids,
                        pixels,
                        frame,
                        requested,
                    }) => {
                        run.ended(requested);
                        match (ids.first(), frame) {
                            (None, _) => {}
                            (Some(_), Some(frame)) => {
                                cx.transport.send(0, Message::RESULT_TAG, frame)?
                            }
                            (Some(&id), None) => self
                                .deliver(cx, ids, pixels)
                                .map_err(|e| Cause::item(id, e))?,
                        }
                        continue;
                    }
                    None => {
                        if let Some(item) = on_thread.front() {
                            if let Some(cause) = stuck(cx.plan, item, longest_item) {
                                return Err(Cause::item(item.id, cause.into()));
                            }
                        }
                    }
                }
            }
            // Nothing more will join the open run: it goes out as soon as the thread's last
            // item is done (the request to end it queues behind that item).
            let last = self.queue.is_empty() && self.no_more_work;
            if run.end_now(cx.plan, last, !on_thread.is_empty()) {
                thread.end_run()?;
                continue;
            }
            if heartbeat.is_some_and(|every| cx.transport.since_sent_to_master() >= every) {
                cx.send(0, &Message::Alive)?;
            }
            let region_pending = self.compositor.as_ref().is_some_and(|c| !c.is_complete());
            if !on_thread.is_empty() || run.ending || !self.no_more_work || region_pending {
                let event = if !on_thread.is_empty() || run.ending {
                    // A full render thread needs no reply soon; pieces from peers do.
                    let calm = on_thread.len() >= ON_THREAD && self.compositor.is_none();
                    let cap = if calm { CALM_POLL } else { ITEM_POLL };
                    thread.outcomes.wait(&cx.transport, cap)?
                } else {
                    cx.transport.recv_timeout(POLL)?
                };
                if let Some(event) = event {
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
        item_ids: Vec<u32>,
        pixels: PixelRect,
    ) -> Result<(), Cause> {
        let Some(compositor) = self.compositor.as_mut() else {
            let result = crate::protocol::ItemResult {
                x0: pixels.x0,
                y0: pixels.y0,
                width: pixels.width,
                height: pixels.height,
                rgba: pixels.rgba,
                counters: Default::default(),
            };
            return Ok(cx.send(0, &Message::Result { item_ids, result })?);
        };
        let me = cx.transport.rank();
        for (owner, &(y0, y1)) in cx.layout.regions.iter().enumerate() {
            let piece = clip_rows(&pixels, y0, y1);
            if owner == me {
                let start = Instant::now();
                compositor.accept_run(&item_ids, piece)?;
                cx.stats.composite_seconds += start.elapsed().as_secs_f64();
            } else {
                cx.send(
                    owner,
                    &Message::Piece {
                        item_ids: item_ids.clone(),
                        pixels: piece,
                    },
                )?;
            }
        }
        Ok(())
    }

    fn handle(&mut self, cx: &mut RankContext<'a>, event: Received) -> Result<(), Cause> {
        let envelope = match event {
            Received::Gone(0) if !self.stopped => {
                return Err(String::from("the master (rank 0) exited").into())
            }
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
            Message::Piece { item_ids, pixels } => {
                let Some(compositor) = self.compositor.as_mut() else {
                    return Err(format!(
                        "unexpected piece of work items {item_ids:?} from rank {from}"
                    )
                    .into());
                };
                let start = Instant::now();
                compositor
                    .accept_run(&item_ids, pixels)
                    .map_err(|e| format!("from rank {from}: {e}"))?;
                cx.stats.composite_seconds += start.elapsed().as_secs_f64();
            }
            other => {
                return Err(format!(
                    "unexpected message of kind {} from rank {from}",
                    other.tag()
                )
                .into())
            }
        }
        Ok(())
    }
}
