//! The master rank (rank 0): deals out work under dynamic assignment, composites results (all of
//! them, or its own region under direct send), assembles the image and stops the job on failure.

use crate::composite::{place, RegionCompositor};
use crate::protocol::{Counters, Message};
use crate::schedule::{Assignment, Compositing};
use crate::transport::{Received, Transport};
use crate::worker::render_item;
use crate::{JobOutput, RankContext, WorkRenderer, POLL};
use std::time::Instant;

/// Runs rank 0 to the end: the image on success, `Err("rank R: cause")` on any rank's failure.
pub(crate) fn run_master(
    cx: &mut RankContext,
    renderer: &dyn WorkRenderer,
) -> Result<JobOutput, String> {
    if cx.transport.size() == 1 {
        return run_alone(cx, renderer).map_err(|cause| format!("rank 0: {cause}"));
    }
    let outcome = serve(cx);
    if outcome.is_err() {
        for rank in 1..cx.transport.size() {
            // A rank that already exited cannot be stopped and needs no stopping.
            let _ = cx.send(rank, &Message::Stop);
        }
    }
    outcome
}

/// With one rank the master renders and composites every item itself, in plan order.
fn run_alone(cx: &mut RankContext, renderer: &dyn WorkRenderer) -> Result<JobOutput, String> {
    let whole = (0, 0, cx.plan.width, cx.plan.height);
    let mut compositor = RegionCompositor::new(whole, cx.plan.schedule, &cx.layout.slot_of);
    for item in &cx.plan.items {
        let pixels = render_item(cx, renderer, item)?;
        let start = Instant::now();
        compositor.accept(item.id(), pixels)?;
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

/// The master's receive loop when there are workers.
fn serve(cx: &mut RankContext) -> Result<JobOutput, String> {
    let size = cx.transport.size();
    let (width, height) = (cx.plan.width, cx.plan.height);
    let direct = cx.plan.compositing == Compositing::DirectSend;
    let dynamic = cx.plan.assignment == Assignment::Dynamic;
    let target = if direct {
        cx.layout.region_rect(0, width)
    } else {
        (0, 0, width, height)
    };
    let mut compositor = RegionCompositor::new(target, cx.plan.schedule, &cx.layout.slot_of);
    let mut image = if direct {
        vec![[0.0f32; 4]; width as usize * height as usize]
    } else {
        Vec::new()
    };
    let mut region_in = vec![!direct; size];
    let mut done = vec![None; size];
    let mut next_item = 0;
    // Start handshake: every worker is in this job before anyone sends it job messages.
    let mut ready = vec![false; size];
    while (1..size).any(|r| !ready[r]) {
        match cx.transport.recv_timeout(POLL)? {
            None => {}
            Some(Received::Gone(rank)) => {
                return Err(format!("rank {rank}: exited before the job started"))
            }
            Some(Received::Message(envelope)) => {
                let from = envelope.from;
                match Message::decode(envelope.tag, &envelope.bytes)
                    .map_err(|e| format!("rank {from}: {e}"))?
                {
                    Message::Ready if !ready[from] => ready[from] = true,
                    Message::Error(cause) => return Err(format!("rank {from}: {cause}")),
                    other => {
                        return Err(format!(
                            "rank {from}: sent a message of kind {} before the job started",
                            other.tag()
                        ))
                    }
                }
            }
        }
    }
    for rank in 1..size {
        cx.send(rank, &Message::Go)
            .map_err(|e| format!("rank {rank}: {e}"))?;
    }
    loop {
        let finished =
            compositor.is_complete() && (1..size).all(|r| done[r].is_some() && region_in[r]);
        if finished {
            break;
        }
        let envelope = match cx.transport.recv_timeout(POLL)? {
            None => continue,
            Some(Received::Gone(rank)) if done[rank].is_none() => {
                return Err(format!("rank {rank}: exited before finishing its work"));
            }
            Some(Received::Gone(_)) => continue,
            Some(Received::Message(envelope)) => envelope,
        };
        let from = envelope.from;
        let message = Message::decode(envelope.tag, &envelope.bytes)
            .map_err(|e| format!("rank {from}: {e}"))?;
        match message {
            Message::Request if dynamic => {
                let reply = match cx.plan.items.get(next_item) {
                    Some(item) => Message::Assign(item.clone()),
                    None => Message::NoMoreWork,
                };
                next_item += 1;
                cx.send(from, &reply)
                    .map_err(|e| format!("rank {from}: {e}"))?;
            }
            Message::Result { item_id, result } if !direct => {
                let start = Instant::now();
                let pixels = crate::protocol::PixelRect {
                    x0: result.x0,
                    y0: result.y0,
                    width: result.width,
                    height: result.height,
                    rgba: result.rgba,
                };
                compositor
                    .accept(item_id, pixels)
                    .map_err(|e| format!("rank {from}: {e}"))?;
                cx.stats.composite_seconds += start.elapsed().as_secs_f64();
            }
            Message::Piece { item_id, pixels } if direct => {
                let start = Instant::now();
                compositor
                    .accept(item_id, pixels)
                    .map_err(|e| format!("rank {from}: {e}"))?;
                cx.stats.composite_seconds += start.elapsed().as_secs_f64();
            }
            Message::Region(pixels) if direct && !region_in[from] => {
                let (x0, y0, w, h) = cx.layout.region_rect(from, width);
                if (pixels.x0, pixels.y0, pixels.width, pixels.height) != (x0, y0, w, h) {
                    return Err(format!(
                        "rank {from}: sent a region that is not the one it owns"
                    ));
                }
                place(&mut image, width, &pixels);
                region_in[from] = true;
            }
            Message::Done(stats) if done[from].is_none() => done[from] = Some(stats),
            Message::Error(cause) => return Err(format!("rank {from}: {cause}")),
            other => {
                return Err(format!(
                    "rank {from}: sent an unexpected message of kind {}",
                    other.tag()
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
            .map_err(|e| format!("rank {rank}: {e}"))?;
    }
    ranks.extend(done.into_iter().skip(1).flatten());
    Ok(output(cx, rgba, ranks))
}
