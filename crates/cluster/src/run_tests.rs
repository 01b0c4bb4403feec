//! Tests of run.rs: runs' images, their pieces and frames, and the render thread.
use super::*;
use crate::schedule::{Assignment, Compositing};

/// Paints each leaf group as one pixel at (its id, 0), alpha 0.5.
struct Dot;

impl WorkRenderer for Dot {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        Ok(piece(item.id(), 0, 1, 1, [0.25, 0.0, 0.0, 0.5]))
    }
}

/// The reports of a render thread given `jobs`, with `closing` set before the job at
/// index `close_at`.
fn reports(jobs: Vec<ToThread>, close_at: usize) -> Vec<(Option<u32>, Vec<u32>)> {
    let plan = JobPlan {
        width: 8,
        height: 2,
        items: Vec::new(),
        schedule: Schedule::Leaves,
        assignment: Assignment::Dynamic,
        compositing: Compositing::Gather,
        master_renders: true,
        stall_limit: None,
        mode: RenderMode::Composite,
    };
    let closing = AtomicBool::new(false);
    let (to, from_main) = mpsc::channel();
    let (to_main, from_thread) = mpsc::channel();
    std::thread::scope(|s| {
        s.spawn(|| render_thread(&Dot, &plan, false, from_main, to_main, &closing));
        let mut out = Vec::new();
        for (k, job) in jobs.into_iter().enumerate() {
            if k == close_at {
                closing.store(true, Ordering::Relaxed);
            }
            let is_end = matches!(job, ToThread::EndRun);
            to.send(job).unwrap();
            // One job at a time (its own report ends it), so that `closing` is set
            // between two of them.
            loop {
                match from_thread.recv().unwrap() {
                    FromThread::Item { id, outcome, .. } => {
                        assert!(matches!(outcome, Ok((None, _))), "item {id} joins a run");
                        out.push((Some(id), Vec::new()));
                        if !is_end {
                            break;
                        }
                    }
                    FromThread::Run { ids, requested, .. } => {
                        out.push((None, ids));
                        if requested {
                            break;
                        }
                    }
                }
            }
        }
        drop(to);
        out
    })
}

fn group(id: u32) -> ToThread {
    ToThread::Render(WorkItem::Leaves {
        id,
        order: id,
        leaves: vec![id],
    })
}

#[test]
fn the_render_thread_ends_a_run_at_a_gap_on_request_and_once_closing() {
    // 0, 1 follow each other; 3 does not follow 1; the end is asked for.
    let got = reports(
        vec![group(0), group(1), group(3), ToThread::EndRun],
        usize::MAX,
    );
    let want = vec![
        (Some(0), vec![]),
        (Some(1), vec![]),
        (None, vec![0, 1]),
        (Some(3), vec![]),
        (None, vec![3]),
    ];
    assert_eq!(got, want);
    // Closing before group 2: the run of 0 and 1 ends before it, although 2 follows 1.
    let got = reports(vec![group(0), group(1), group(2), ToThread::EndRun], 2);
    let want = vec![
        (Some(0), vec![]),
        (Some(1), vec![]),
        (None, vec![0, 1]),
        (Some(2), vec![]),
        (None, vec![2]),
    ];
    assert_eq!(got, want);
    // Nothing open: the end is an empty run.
    assert_eq!(reports(vec![ToThread::EndRun], 0), vec![(None, vec![])]);
}

fn piece(x0: u32, y0: u32, w: u32, h: u32, c: [f32; 4]) -> ItemResult {
    ItemResult {
        x0,
        y0,
        width: w,
        height: h,
        rgba: vec![c; (w * h) as usize],
        counters: Counters::default(),
    }
}

#[test]
fn a_run_is_its_groups_composited_front_to_back() {
    let mut run = RunImage::new(8, 6, RenderMode::Composite);
    assert!(run.continues(3));
    run.combine_behind(&piece(1, 1, 3, 2, [0.25, 0.0, 0.0, 0.5]))
        .unwrap();
    run.push(10, 3);
    assert!(run.continues(4) && !run.continues(5) && !run.continues(3));
    run.combine_behind(&piece(2, 2, 4, 3, [0.0, 0.5, 0.0, 0.5]))
        .unwrap();
    run.push(11, 4);
    let (ids, px) = run.take();
    assert_eq!(ids, vec![10, 11]);
    // The drawn part: the union of (1,1)-(4,3) and (2,2)-(6,5).
    assert_eq!((px.x0, px.y0, px.width, px.height), (1, 1, 5, 4));
    let at = |x: u32, y: u32| px.rgba[((y - 1) * 5 + (x - 1)) as usize];
    // Behind the first group: 0.25 + (1 - 0.5) * 0, 0 + 0.5 * 0.5, alpha 0.5 + 0.5 * 0.5.
    assert_eq!(at(2, 2), [0.25, 0.25, 0.0, 0.75]);
    assert_eq!(at(1, 1), [0.25, 0.0, 0.0, 0.5]);
    assert_eq!(at(5, 4), [0.0, 0.5, 0.0, 0.5]);
    assert_eq!(at(1, 4), [0.0; 4]);
    // The next run starts empty, in the same (cleared) buffer.
    assert!(run.is_empty() && run.continues(0));
    let (ids, px) = run.take();
    assert!(ids.is_empty() && px.rgba.is_empty());
    run.combine_behind(&piece(0, 0, 1, 1, [0.1, 0.1, 0.1, 0.1]))
        .unwrap();
    let (_, px) = run.take();
    assert_eq!((px.width, px.height, px.rgba[0]), (1, 1, [0.1f32; 4]));
}

#[test]
fn a_run_ended_as_a_frame_is_its_piece_encoded_and_leaves_the_buffer_clear() {
    let fill = |run: &mut RunImage| {
        run.combine_behind(&piece(1, 1, 3, 2, [0.25, 0.0, 0.1, 0.5]))
            .unwrap();
        run.push(10, 3);
        run.combine_behind(&piece(2, 2, 4, 3, [0.0, 0.3, 0.0, 0.7]))
            .unwrap();
        run.push(11, 4);
    };
    let (mut a, mut b) = (
        RunImage::new(8, 6, RenderMode::Composite),
        RunImage::new(8, 6, RenderMode::Composite),
    );
    fill(&mut a);
    fill(&mut b);
    let (ids, px) = a.take();
    let (frame_ids, frame) = b.take_frame();
    let message = crate::protocol::Message::Result {
        item_ids: ids.clone(),
        result: ItemResult {
            x0: px.x0,
            y0: px.y0,
            width: px.width,
            height: px.height,
            rgba: px.rgba,
            counters: Counters::default(),
        },
    };
    assert_eq!((frame_ids, frame), (ids, message.encode()));
    // The next run starts from zeros; an empty one is an empty result.
    b.combine_behind(&piece(0, 0, 1, 1, [0.1; 4])).unwrap();
    b.push(12, 5);
    let (_, frame) = b.take_frame();
    let Ok(crate::protocol::Message::Result { result, .. }) =
        crate::protocol::Message::decode(crate::protocol::Message::RESULT_TAG, &frame)
    else {
        panic!("not a result");
    };
    assert_eq!(
        (result.width, result.height, result.rgba),
        (1, 1, vec![[0.1f32; 4]])
    );
    let (ids, frame) = b.take_frame();
    let decoded = crate::protocol::Message::decode(crate::protocol::Message::RESULT_TAG, &frame);
    assert!(ids.is_empty());
    assert!(
        matches!(decoded, Ok(crate::protocol::Message::Result { result, .. }) if result.rgba.is_empty())
    );
}

#[test]
fn a_larger_area_keeps_what_was_drawn() {
    let mut run = RunImage::new(10, 10, RenderMode::Composite);
    let small = Rect {
        x0: 2,
        y0: 2,
        x1: 4,
        y1: 4,
    };
    let (area, px) = run.pixels_for(small);
    assert_eq!(area, small);
    px[0] = [0.5; 4];
    run.mark_drawn(Rect {
        x0: 2,
        y0: 2,
        x1: 3,
        y1: 3,
    });
    let big = Rect {
        x0: 0,
        y0: 1,
        x1: 6,
        y1: 20,
    };
    let (area, _) = run.pixels_for(big);
    assert_eq!(
        area,
        Rect {
            x0: 0,
            y0: 1,
            x1: 6,
            y1: 10
        }
    );
    let (_, piece) = run.take();
    assert_eq!(
        (piece.x0, piece.y0, piece.rgba.clone()),
        (2, 2, vec![[0.5f32; 4]])
    );
}

#[test]
fn a_piece_outside_the_image_is_refused() {
    let mut run = RunImage::new(4, 4, RenderMode::Composite);
    assert!(run.combine_behind(&piece(3, 0, 2, 1, [0.0; 4])).is_err());
    let mut short = piece(0, 0, 2, 2, [0.0; 4]);
    short.rgba.pop();
    assert!(run.combine_behind(&short).is_err());
}
