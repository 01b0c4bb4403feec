//! The master rank (rank 0): deals out work under dynamic assignment, renders items itself
//! while its inbox is empty (`JobPlan::master_renders`), composites results (all of them, or its
//! own region under direct send), assembles the image and stops the job on failure.

use crate::composite::{place, RegionCompositor};
use crate::deal::{opening, Deal, Dealer};
use crate::protocol::{Counters, Message, PixelRect};
use crate::result_wire::read_result;
use crate::run::{FromThread, RenderThread, RunState};
use crate::schedule::JobPlan;
use crate::schedule::{clip_rows, static_share, Assignment, Compositing};
use crate::transport::{Received, Transport};
use crate::watchdog::{stalled, stuck, InHand};
use crate::worker::{record, render_item, CALM_POLL, ITEM_POLL, ON_THREAD, REQUESTS_AHEAD};
use crate::{JobError, JobOutput, RankContext, WorkRenderer, POLL};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Runs rank 0 to the end: the image on success, the failure of the rank at fault otherwise.
/// `abandon` is called (after the workers were told to stop) when the job fails while rank 0's
/// own render thread is still inside an item, which cannot be joined (see [`crate::run_job_with`]).
pub(crate) fn run_master(
    cx: &mut RankContext,
    renderer: &dyn WorkRenderer,
    abandon: &dyn Fn(&JobError),
) -> Result<JobOutput, JobError> {
    if cx.transport.size() == 1 {
        return run_alone(cx, renderer);
    }
    serve(cx, renderer, abandon)
}

/// Tells every worker to stop after a failure.
fn stop_workers(cx: &RankContext) {
    for rank in 1..cx.transport.size() {
        // A rank that already exited cannot be stopped and needs no stopping.
        let _ = cx.send(rank, &Message::Stop);
    }
}

/// With one rank the master renders and composites every item itself, in plan order.
fn run_alone(cx: &mut RankContext, renderer: &dyn WorkRenderer) -> Result<JobOutput, JobError> {
    let whole = (0, 0, cx.plan.width, cx.plan.height);
    let mut compositor =
        RegionCompositor::new(whole, cx.plan.schedule, &cx.layout.slot_of).with_mode(cx.plan.mode);
    for item in &cx.plan.items {
        let pixels = render_item(cx, renderer, item)
            .map_err(|e| JobError::reported(0, Some(item.id()), e))?;
        let start = Instant::now();
        compositor
            .accept(item.id(), pixels)
            .map_err(|e| JobError::reported(0, Some(item.id()), e))?;
        cx.stats.composite_seconds += start.elapsed().as_secs_f64();
    }
    let stats = cx.final_stats();
    Ok(output(cx, compositor.into_pixels().rgba, vec![stats]))
}

fn output(
    cx: &RankContext,
    rgba: Vec<[f32; 4]>,
    ranks: Vec<crate::protocol::RankStats>,
) -> JobOutput {
    let mut counters = Counters::default();
    for r in &ranks {
        counters.add(&r.counters);
    }
    JobOutput {
        width: cx.plan.width,
        height: cx.plan.height,
        rgba,
        counters,
        ranks,
    }
}

/// The master's receive loop when there are workers. With `plan.master_renders` it also
/// renders items of its own, on a second thread, so that this thread keeps receiving (under
/// MPI a worker's large send completes only when rank 0 receives it) and watches the item's
/// time as a worker does (an item past the stall limit ends the job, naming rank 0).
fn serve(
    cx: &mut RankContext,
    renderer: &dyn WorkRenderer,
    abandon: &dyn Fn(&JobError),
) -> Result<JobOutput, JobError> {
    if !cx.plan.master_renders {
        let outcome = serve_with(cx, None);
        if outcome.is_err() {
            stop_workers(cx);
        }
        return outcome;
    }
    let plan: &JobPlan = cx.plan;
    std::thread::scope(|scope| {
        let mut local = LocalRenderer {
            thread: RenderThread::spawn(scope, renderer, plan, false),
            on_thread: VecDeque::new(),
            longest: Duration::ZERO,
            run: RunState::default(),
        };
        let outcome = serve_with(cx, Some(&mut local));
        if let Err(error) = &outcome {
            stop_workers(cx);
            if !local.on_thread.is_empty() {
                // The scope would join a thread that may never return: the caller reports the
                // error and ends the process (or makes the item return) first.
                abandon(error);
            }
        }
        // `local` (and with it the thread's item channel) is dropped when this returns, so
        // the thread ends before the scope joins it.
        drop(local);
        outcome
    })
}

/// Whether rank 0 may take an item of its own now: under dynamic assignment one the dealer
/// would deal it ([`Dealer::may_deal`]), under static one of its share.
fn may_take(plan: &JobPlan, dealer: &Dealer, own_items: &VecDeque<usize>) -> bool {
    if plan.assignment == Assignment::Dynamic {
        dealer.may_deal(0)
    } else {
        !own_items.is_empty()
    }
}

/// The plan position of rank 0's next own item (after [`may_take`] said yes).
fn take_own(dynamic: bool, dealer: &mut Dealer, own_items: &mut VecDeque<usize>) -> usize {
    if dynamic {
        dealer.deal(0)
    } else {
        own_items.pop_front().unwrap_or_default()
    }
}

/// Sends `from` the answers the dealer gave to its requests.
fn answer(cx: &RankContext, from: usize, deals: Vec<Deal>) -> Result<(), JobError> {
    for deal in deals {
        let reply = match deal {
            Deal::Item(position) => Message::Assign(cx.plan.items[position].clone()),
            Deal::NoMore => Message::NoMoreWork,
        };
        send_or_cause(cx, from, &reply)?;
    }
    Ok(())
}

/// Rank 0's render thread and what rank 0 keeps of it.
struct LocalRenderer {
    /// The thread ([`RenderThread`]): items go in, outcomes come back in order.
    thread: RenderThread,
    /// The items on the thread, in order; the first is the one it renders now.
    on_thread: VecDeque<InHand>,
    /// The longest item rank 0 has rendered so far.
    longest: Duration,
    /// The thread's open run.
    run: RunState,
}

impl LocalRenderer {
    /// Hands the item at plan position `position` to the thread.
    fn start(&mut self, plan: &JobPlan, position: usize) -> Result<(), JobError> {
        let in_hand = self
            .thread
            .start(plan.items[position].clone())
            .map_err(|e| JobError::failed(0, e))?;
        self.on_thread.push_back(in_hand);
        Ok(())
    }

    /// Hands the thread rank 0's next item when it has room for one and rank 0 may take one
    /// ([`may_take`], [`take_own`]).
    fn top_up(
        &mut self,
        plan: &JobPlan,
        dealer: &mut Dealer,
        own_items: &mut VecDeque<usize>,
    ) -> Result<(), JobError> {
        if self.on_thread.len() < ON_THREAD && may_take(plan, dealer, own_items) {
            let dynamic = plan.assignment == Assignment::Dynamic;
            let position = take_own(dynamic, dealer, own_items);
            self.start(plan, position)?;
        }
        Ok(())
    }
}

/// [`serve`] with or without a render thread.
fn serve_with(
    cx: &mut RankContext,
    mut local: Option<&mut LocalRenderer>,
) -> Result<JobOutput, JobError> {
    let size = cx.transport.size();
    let (width, height) = (cx.plan.width, cx.plan.height);
    let direct = cx.plan.compositing == Compositing::DirectSend;
    let dynamic = cx.plan.assignment == Assignment::Dynamic;
    let target = if direct {
        cx.layout.region_rect(0, width)
    } else {
        (0, 0, width, height)
    };
    let mut compositor =
        RegionCompositor::new(target, cx.plan.schedule, &cx.layout.slot_of).with_mode(cx.plan.mode);
    let mut image = if direct {
        przsweep_sweep::prefault::written_vec([0.0f32; 4], width as usize * height as usize)
    } else {
        Vec::new()
    };
    let mut region_in = vec![!direct; size];
    let mut done = vec![None; size];
    let (mut dealer, opened) = if dynamic {
        opening(&cx.plan.items, size, local.is_some())
    } else {
        (Dealer::new(&cx.plan.items, size), vec![None; size])
    };
    // The master's own items under static assignment (dynamic: it takes the next unassigned one).
    let mut own_items: VecDeque<usize> = if dynamic {
        VecDeque::new()
    } else {
        static_share(cx.plan.items.len(), 0, size, cx.plan.master_renders).into()
    };
    // Rank 0's first item starts before the workers have joined, as each worker's does
    // (deal.rs `opening`; under static assignment the first of its share).
    if let Some(l) = local.as_mut() {
        let first = match opened[0] {
            Some(Deal::Item(position)) => Some(position),
            _ if !dynamic => own_items.pop_front(),
            _ => None,
        };
        if let Some(position) = first {
            l.start(cx.plan, position)?;
        }
    }
    start_handshake(cx)?;
    if dynamic {
        // A worker's other first requests are answered with the Go (worker.rs), before rank 0
        // takes a second item; one that opened with nothing is told so.
        for (rank, opened) in opened.iter().enumerate().skip(1) {
            if *opened == Some(Deal::NoMore) {
                answer(cx, rank, vec![Deal::NoMore])?;
            }
            for _ in 1..REQUESTS_AHEAD {
                answer(cx, rank, dealer.request(rank).into_iter().collect())?;
            }
        }
    }
    // The image's memory is written now, while the ranks render, not when the last pieces
    // come (rank 0's own run among them), when the other ranks would wait for it; after the
    // workers' first deals, which they need first.
    compositor.prepare();
    // When each worker was last heard from, and the longest wait between two of its messages.
    let mut heard = vec![Instant::now(); size];
    let mut longest_gap = Duration::ZERO;
    // Whether every worker was told that everything is dealt.
    let mut all_told = !dynamic;
    loop {
        // Once everything is dealt each worker hears so at once, not in answer to its next
        // request, so that it ends its run as soon as its last item is done. That one
        // NoMoreWork also answers the requests waiting for its results (a worker only notes
        // that there is no more work), and no request waits after it.
        if !all_told && !dealer.has_more() {
            dealer.dealt_out_waiting();
            for rank in 1..size {
                answer(cx, rank, vec![Deal::NoMore])?;
            }
            all_told = true;
        }
        if let Some(cause) = stalled(cx.plan, &heard, longest_gap, &done) {
            return Err(cause);
        }
        let finished =
            compositor.is_complete() && (1..size).all(|r| done[r].is_some() && region_in[r]);
        if finished {
            break;
        }
        if let Some(l) = local.as_mut() {
            if !l.on_thread.is_empty() || l.run.ending {
                match l
                    .thread
                    .outcomes
                    .take()
                    .map_err(|e| JobError::failed(0, e))?
                {
                    Some(FromThread::Item {
                        id,
                        outcome,
                        seconds,
                    }) => {
                        if let Some(item) = l.on_thread.pop_front() {
                            l.longest = l.longest.max(item.since.elapsed());
                        }
                        // The next item on the thread starts now.
                        if let Some(next) = l.on_thread.front_mut() {
                            next.since = Instant::now();
                        }
                        // Rank 0 never waits for a deal (it takes items when it may), and
                        // takes its next one before compositing this one (a millisecond or
                        // two), so that its render thread does not wait for that.
                        dealer.returned(0, id);
                        l.top_up(cx.plan, &mut dealer, &mut own_items)?;
                        let pixels = record(cx, outcome, seconds)
                            .map_err(|e| JobError::reported(0, Some(id), e))?;
                        l.run.item_done(pixels.is_none());
                        if let Some(pixels) = pixels {
                            deliver_own(cx, &mut compositor, vec![id], pixels)?;
                        }
                        continue;
                    }
                    Some(FromThread::Run {
                        ids,
                        pixels,
                        requested,
                        ..
                    }) => {
                        l.run.ended(requested);
                        if !ids.is_empty() {
                            deliver_own(cx, &mut compositor, ids, pixels)?;
                        }
                        continue;
                    }
                    None => {
                        if let Some(item) = l.on_thread.front() {
                            if let Some(cause) = stuck(cx.plan, item, l.longest) {
                                return Err(JobError::reported(0, Some(item.id), cause));
                            }
                        }
                    }
                }
            }
            // Nothing more will join rank 0's open run: it goes to the compositor as soon as
            // the thread's last item is done (the request to end it queues behind that item).
            let last = if dynamic {
                !dealer.has_more()
            } else {
                own_items.is_empty()
            };
            if l.run.end_now(cx.plan, last, !l.on_thread.is_empty()) {
                l.thread.end_run().map_err(|e| JobError::failed(0, e))?;
                continue;
            }
        }
        let busy = local
            .as_ref()
            .is_some_and(|l| !l.on_thread.is_empty() || l.run.ending);
        let may_render = local
            .as_ref()
            .is_some_and(|l| l.on_thread.len() < ON_THREAD)
            && may_take(cx.plan, &dealer, &own_items);
        let received = match local.as_mut() {
            _ if may_render => cx.transport.recv_timeout(Duration::ZERO),
            Some(l) if busy => {
                // While long items are being dealt a result can wait (its sender waits in its
                // main thread); near the end every look counts.
                let calm = dynamic && dealer.undealt_fraction() >= 0.25;
                l.thread
                    .outcomes
                    .wait(&cx.transport, if calm { CALM_POLL } else { ITEM_POLL })
            }
            _ => cx.transport.recv_timeout(POLL),
        }
        // A send found undelivered here (sends complete in the background) names its peer.
        .map_err(|e| JobError::transport(0, e))?;
        let envelope = match received {
            None if may_render => {
                if let Some(l) = local.as_mut() {
                    l.top_up(cx.plan, &mut dealer, &mut own_items)?;
                }
                continue;
            }
            None => continue,
            Some(Received::Gone(rank)) if done[rank].is_none() => {
                return Err(JobError::lost(rank, "exited before finishing its work"));
            }
            Some(Received::Gone(_)) => continue,
            Some(Received::Message(envelope)) => envelope,
        };
        let from = envelope.from;
        if let Some(at) = heard.get_mut(from) {
            longest_gap = longest_gap.max(at.elapsed());
            *at = Instant::now();
        }
        if envelope.tag == Message::RESULT_TAG && !direct {
            // A result is composited from the bytes it came in (result_wire.rs).
            let (item_ids, pixels) =
                read_result(envelope.bytes).map_err(|e| JobError::failed(from, e))?;
            take_piece(cx, &mut dealer, from, &item_ids, || {
                compositor.accept_wire(&item_ids, pixels)
            })?;
            continue;
        }
        let message = Message::decode(envelope.tag, &envelope.bytes)
            .map_err(|e| JobError::failed(from, e))?;
        match message {
            Message::Request { finished } if dynamic => {
                for id in finished {
                    answer(cx, from, dealer.returned(from, id))?;
                }
                answer(cx, from, dealer.request(from).into_iter().collect())?;
            }
            Message::Piece { item_ids, pixels } if direct => {
                take_piece(cx, &mut dealer, from, &item_ids, || {
                    compositor.accept_run(&item_ids, pixels)
                })?;
            }
            Message::Region(pixels) if direct && !region_in[from] => {
                let (x0, y0, w, h) = cx.layout.region_rect(from, width);
                if (pixels.x0, pixels.y0, pixels.width, pixels.height) != (x0, y0, w, h) {
                    return Err(JobError::failed(
                        from,
                        "sent a region that is not the one it owns",
                    ));
                }
                place(&mut image, width, &pixels);
                region_in[from] = true;
            }
            Message::Done(stats) if done[from].is_none() => done[from] = Some(stats),
            Message::Alive => {}
            Message::Error { item, message } => {
                return Err(JobError::reported(from, item, message))
            }
            Message::Lost { rank, message } => return Err(JobError::lost(rank as usize, message)),
            other => {
                return Err(JobError::failed(
                    from,
                    format!("sent an unexpected message of kind {}", other.tag()),
                ))
            }
        }
    }
    let own = compositor.into_pixels();
    let rgba = if direct {
        place(&mut image, width, &own);
        image
    } else {
        own.rgba
    };
    let mut ranks = vec![cx.final_stats()];
    // End handshake: the workers wait for this before they return.
    for rank in 1..size {
        cx.send(rank, &Message::Stop)
            .map_err(|e| JobError::transport(rank, e))?;
    }
    ranks.extend(done.into_iter().skip(1).flatten());
    Ok(output(cx, rgba, ranks))
}

/// A piece of `item_ids` from worker `from`: the requests waiting for those items are
/// answered before the compositing, then `accept` gives it to the compositor (timed).
fn take_piece(
    cx: &mut RankContext,
    dealer: &mut Dealer,
    from: usize,
    item_ids: &[u32],
    accept: impl FnOnce() -> Result<(), String>,
) -> Result<(), JobError> {
    for &id in item_ids {
        answer(cx, from, dealer.returned(from, id))?;
    }
    let start = Instant::now();
    accept().map_err(|e| JobError::failed(from, e))?;
    cx.stats.composite_seconds += start.elapsed().as_secs_f64();
    Ok(())
}

/// Start handshake: every worker is in this job before anyone sends it job messages.
fn start_handshake(cx: &mut RankContext) -> Result<(), JobError> {
    let size = cx.transport.size();
    let mut ready = vec![false; size];
    let start = Instant::now();
    while (1..size).any(|r| !ready[r]) {
        let received = cx
            .transport
            .recv_timeout(POLL)
            .map_err(|e| JobError::transport(0, e))?;
        match received {
            None => {
                let limit = cx.plan.stall_limit.filter(|&l| start.elapsed() > l);
                if let (Some(limit), Some(rank)) = (limit, (1..size).find(|&r| !ready[r])) {
                    return Err(JobError::lost(
                        rank,
                        format!(
                            "has not joined the job after {:.1} s (the stall limit): lost, or \
                             its setup is stuck; ending the job",
                            limit.as_secs_f64()
                        ),
                    ));
                }
            }
            Some(Received::Gone(rank)) => {
                return Err(JobError::lost(rank, "exited before the job started"))
            }
            Some(Received::Message(envelope)) => {
                let from = envelope.from;
                match Message::decode(envelope.tag, &envelope.bytes)
                    .map_err(|e| JobError::failed(from, e))?
                {
                    Message::Ready if !ready[from] => ready[from] = true,
                    Message::Error { item, message } => {
                        return Err(JobError::reported(from, item, message))
                    }
                    Message::Lost { rank, message } => {
                        return Err(JobError::lost(rank as usize, message))
                    }
                    other => {
                        return Err(JobError::failed(
                            from,
                            format!(
                                "sent a message of kind {} before the job started",
                                other.tag()
                            ),
                        ))
                    }
                }
            }
        }
    }
    for rank in 1..size {
        send_or_cause(cx, rank, &Message::Go)?;
    }
    Ok(())
}

/// Composites an item the master rendered itself: whole (gather), or its own region's part,
/// sending the other regions' parts to their owners (direct send).
fn deliver_own(
    cx: &mut RankContext,
    compositor: &mut RegionCompositor,
    item_ids: Vec<u32>,
    pixels: PixelRect,
) -> Result<(), JobError> {
    let item_id = item_ids.first().copied();
    if cx.plan.compositing == Compositing::Gather {
        let start = Instant::now();
        compositor
            .accept_run(&item_ids, pixels)
            .map_err(|e| JobError::reported(0, item_id, e))?;
        cx.stats.composite_seconds += start.elapsed().as_secs_f64();
        return Ok(());
    }
    for (owner, &(y0, y1)) in cx.layout.regions.iter().enumerate() {
        let piece = clip_rows(&pixels, y0, y1);
        if owner == 0 {
            let start = Instant::now();
            compositor
                .accept_run(&item_ids, piece)
                .map_err(|e| JobError::reported(0, item_id, e))?;
            cx.stats.composite_seconds += start.elapsed().as_secs_f64();
        } else {
            let message = Message::Piece {
                item_ids: item_ids.clone(),
                pixels: piece,
            };
            send_or_cause(cx, owner, &message)?;
        }
    }
    Ok(())
}

/// Sends `message` to `to`; if that fails, the error names the cause a worker reported before
/// it exited (a failing worker sends `Error` first, so it is already in the inbox), else the
/// failed send.
fn send_or_cause(cx: &RankContext, to: usize, message: &Message) -> Result<(), JobError> {
    let Err(send_error) = cx.send(to, message) else {
        return Ok(());
    };
    let deadline = Instant::now() + POLL;
    while let Ok(Some(event)) = cx
        .transport
        .recv_timeout(deadline.saturating_duration_since(Instant::now()))
    {
        if let Received::Message(envelope) = event {
            match Message::decode(envelope.tag, &envelope.bytes) {
                Ok(Message::Error { item, message }) => {
                    return Err(JobError::reported(envelope.from, item, message))
                }
                Ok(Message::Lost { rank, message }) => {
                    return Err(JobError::lost(rank as usize, message))
                }
                _ => {}
            }
        }
    }
    Err(JobError::transport(to, send_error))
}

#[cfg(test)]
#[path = "master_tests.rs"]
mod tests;
