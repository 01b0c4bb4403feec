//! Whole-job tests over the thread transport with fake renderers whose correct images are
//! computed here independently of the job code.

use crate::*;
use std::sync::mpsc;
use std::time::Duration;

const W: u32 = 23;
const H: u32 = 17;

/// A deterministic premultiplied colour for pixel (x, y) of a tile.
fn tile_colour(x: u32, y: u32) -> [f32; 4] {
    let a = 0.25 + 0.5 * ((x + 2 * y) % 5) as f32 / 4.0;
    let r = ((x * 7 + y * 13) % 17) as f32 / 16.0;
    let g = ((x * 3 + y * 5) % 11) as f32 / 10.0;
    let b = ((x ^ y) % 7) as f32 / 6.0;
    [a * r, a * g, a * b, a]
}

/// Leaf `leaf` is a translucent rectangle `(x0, y0, x1, y1)` of one premultiplied colour.
fn leaf_shape(leaf: u32) -> ((u32, u32, u32, u32), [f32; 4]) {
    let x0 = (leaf * 5) % (W - 9);
    let y0 = (leaf * 3) % (H - 7);
    let rect = (x0, y0, x0 + 4 + leaf % 6, y0 + 3 + leaf % 5);
    let a = 0.2 + 0.07 * (leaf % 9) as f32;
    let colour = [
        a * ((leaf % 3) as f32 / 2.0),
        a * ((leaf % 4) as f32 / 3.0),
        a * 0.5,
        a,
    ];
    (rect, colour)
}

/// The fake renderer: tiles from `tile_colour`, leaf groups as their rectangles composited in
/// list order over the group's bounding box. It can fail or panic on one item id, and can make
/// items nearer the viewer slower so that results arrive out of order.
#[derive(Default)]
struct FakeRenderer {
    fail_on: Option<u32>,
    /// An item that takes this long (a rank stuck inside it).
    stall_on: Option<(u32, Duration)>,
    panic_on: Option<u32>,
    slow_front: bool,
}

fn over_by_hand(acc: &mut [f32; 4], src: [f32; 4]) {
    let t = 1.0 - acc[3];
    for c in 0..4 {
        acc[c] += t * src[c];
    }
}

impl WorkRenderer for FakeRenderer {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        if self.fail_on == Some(item.id()) {
            return Err(format!("brick of item {} is truncated", item.id()));
        }
        if self.panic_on == Some(item.id()) {
            panic!("index out of range in item {}", item.id());
        }
        if let Some((id, pause)) = self.stall_on.filter(|s| s.0 == item.id()) {
            let _ = id;
            std::thread::sleep(pause);
        }
        let counters = |leaves: usize| Counters {
            leaves_loaded: leaves as u64,
            segments: 1,
            ..Counters::default()
        };
        match item {
            WorkItem::Tile { x0, y0, x1, y1, .. } => {
                let rgba = (*y0..*y1)
                    .flat_map(|y| (*x0..*x1).map(move |x| tile_colour(x, y)))
                    .collect();
                Ok(ItemResult {
                    x0: *x0,
                    y0: *y0,
                    width: x1 - x0,
                    height: y1 - y0,
                    rgba,
                    counters: counters(0),
                })
            }
            WorkItem::Leaves { order, leaves, .. } => {
                if self.slow_front {
                    std::thread::sleep(Duration::from_millis(
                        u64::from(8u32.saturating_sub(*order)) * 4,
                    ));
                }
                if leaves.is_empty() {
                    return Ok(ItemResult {
                        x0: 0,
                        y0: 0,
                        width: 0,
                        height: 0,
                        rgba: vec![],
                        counters: counters(0),
                    });
                }
                let shapes: Vec<_> = leaves.iter().map(|&l| leaf_shape(l)).collect();
                let bx0 = shapes.iter().map(|s| s.0 .0).min().unwrap_or(0);
                let by0 = shapes.iter().map(|s| s.0 .1).min().unwrap_or(0);
                let bx1 = shapes.iter().map(|s| s.0 .2).max().unwrap_or(0);
                let by1 = shapes.iter().map(|s| s.0 .3).max().unwrap_or(0);
                let mut rgba = Vec::new();
                for y in by0..by1 {
                    for x in bx0..bx1 {
                        let mut acc = [0.0; 4];
                        for ((x0, y0, x1, y1), c) in &shapes {
                            if (*x0..*x1).contains(&x) && (*y0..*y1).contains(&y) {
                                over_by_hand(&mut acc, *c);
                            }
                        }
                        rgba.push(acc);
                    }
                }
                Ok(ItemResult {
                    x0: bx0,
                    y0: by0,
                    width: bx1 - bx0,
                    height: by1 - by0,
                    rgba,
                    counters: counters(leaves.len()),
                })
            }
        }
    }
}

fn tiles_plan(assignment: Assignment, compositing: Compositing) -> JobPlan {
    let mut items = Vec::new();
    let (tw, th) = (6, 5);
    for ty in (0..H).step_by(th as usize) {
        for tx in (0..W).step_by(tw as usize) {
            let id = 1000 - items.len() as u32;
            items.push(WorkItem::Tile {
                id,
                x0: tx,
                y0: ty,
                x1: (tx + tw).min(W),
                y1: (ty + th).min(H),
            });
        }
    }
    JobPlan {
        width: W,
        height: H,
        items,
        schedule: Schedule::Tiles,
        assignment,
        compositing,
        master_renders: true,
        stall_limit: None,
        mode: przsweep_sweep::modes::RenderMode::Composite,
    }
}

fn leaves_plan(assignment: Assignment, compositing: Compositing) -> JobPlan {
    // Six groups of leaves 0..14 (one empty), listed in an order unlike their visibility order.
    let groups: [(u32, &[u32]); 6] = [
        (3, &[9, 10]),
        (0, &[0, 1, 2]),
        (5, &[11, 12, 13]),
        (1, &[3, 4]),
        (4, &[]),
        (2, &[5, 6, 7, 8]),
    ];
    let items = groups
        .iter()
        .enumerate()
        .map(|(i, (order, leaves))| WorkItem::Leaves {
            id: 100 + i as u32,
            order: *order,
            leaves: leaves.to_vec(),
        })
        .collect();
    JobPlan {
        width: W,
        height: H,
        items,
        schedule: Schedule::Leaves,
        assignment,
        compositing,
        master_renders: true,
        stall_limit: None,
        mode: przsweep_sweep::modes::RenderMode::Composite,
    }
}

/// The image every run must produce, computed pixel by pixel without the job code.
fn expected_image(plan: &JobPlan) -> Vec<[f32; 4]> {
    let mut image = vec![[0.0f32; 4]; (W * H) as usize];
    match plan.schedule {
        Schedule::Tiles => {
            for y in 0..H {
                for x in 0..W {
                    image[(y * W + x) as usize] = tile_colour(x, y);
                }
            }
        }
        Schedule::Leaves => {
            let mut groups: Vec<_> = plan
                .items
                .iter()
                .filter_map(|i| match i {
                    WorkItem::Leaves { order, leaves, .. } => Some((*order, leaves.clone())),
                    WorkItem::Tile { .. } => None,
                })
                .collect();
            groups.sort();
            for (_, leaves) in groups {
                for leaf in leaves {
                    let ((x0, y0, x1, y1), c) = leaf_shape(leaf);
                    for y in y0..y1 {
                        for x in x0..x1 {
                            over_by_hand(&mut image[(y * W + x) as usize], c);
                        }
                    }
                }
            }
        }
    }
    image
}

fn max_abs_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
        .fold(0.0, f32::max)
}

/// What `run_job` returned on one rank.
type RankOutcome = Result<Option<JobOutput>, String>;

/// Runs the job on `ranks` threads; fails the test if it has not ended within a minute.
/// Returns rank 0's outcome and the other ranks' outcomes.
fn run_bounded(
    ranks: usize,
    plan: JobPlan,
    renderer: FakeRenderer,
) -> (Result<JobOutput, String>, Vec<RankOutcome>) {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut results = run_in_process(ranks, |t| {
            run_job(t, &renderer, &plan).map_err(|e| e.to_string())
        });
        let first = results.remove(0);
        let others: Vec<_> = results.into_iter().map(|r| r.and_then(|x| x)).collect();
        let _ = tx.send((
            first.and_then(|r| r.map(|o| o.expect("rank 0 returns the image"))),
            others,
        ));
    });
    rx.recv_timeout(Duration::from_secs(60))
        .expect("the job hung")
}

#[test]
fn every_combination_gives_the_independent_image_on_1_to_4_ranks() {
    for make_plan in [
        tiles_plan as fn(Assignment, Compositing) -> JobPlan,
        leaves_plan,
    ] {
        for assignment in [Assignment::Static, Assignment::Dynamic] {
            for compositing in [Compositing::Gather, Compositing::DirectSend] {
                let plan = make_plan(assignment, compositing);
                let expected = expected_image(&plan);
                let mut first: Option<Vec<[f32; 4]>> = None;
                for ranks in 1..=4 {
                    let label = format!(
                        "{:?} {assignment:?} {compositing:?} {ranks} ranks",
                        plan.schedule
                    );
                    let (out, others) = run_bounded(ranks, plan.clone(), FakeRenderer::default());
                    let out = out.unwrap_or_else(|e| panic!("{label}: {e}"));
                    assert!(
                        others.iter().all(|r| matches!(r, Ok(None))),
                        "{label}: {others:?}"
                    );
                    assert_eq!((out.width, out.height), (W, H));
                    let diff = max_abs_diff(&out.rgba, &expected);
                    assert!(
                        diff <= 1e-6,
                        "{label}: differs from the expectation by {diff}"
                    );
                    if let Some(first) = &first {
                        assert!(
                            max_abs_diff(&out.rgba, first) <= 1e-6,
                            "{label}: differs from 1 rank"
                        );
                    }
                    first.get_or_insert(out.rgba.clone());
                    // Every item was rendered exactly once, its counters summed once.
                    assert_eq!(out.ranks.len(), ranks);
                    let rendered: u32 = out.ranks.iter().map(|r| r.items_rendered).sum();
                    assert_eq!(rendered as usize, plan.items.len(), "{label}");
                    let leaves: u64 = plan
                        .items
                        .iter()
                        .map(|i| {
                            if let WorkItem::Leaves { leaves, .. } = i {
                                leaves.len() as u64
                            } else {
                                0
                            }
                        })
                        .sum();
                    assert_eq!(out.counters.leaves_loaded, leaves, "{label}");
                    assert_eq!(out.counters.segments, plan.items.len() as u64, "{label}");
                    if ranks == 1 {
                        assert_eq!(out.bytes_sent(), 0, "{label}");
                    } else {
                        assert!(
                            out.ranks[1..].iter().all(|r| r.bytes_sent > 0),
                            "{label}: {:?}",
                            out.ranks
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn out_of_order_arrivals_are_composited_in_order() {
    // The nearest groups render slowest, so the farthest results reach the compositor first.
    for compositing in [Compositing::Gather, Compositing::DirectSend] {
        for assignment in [Assignment::Static, Assignment::Dynamic] {
            let plan = leaves_plan(assignment, compositing);
            let expected = expected_image(&plan);
            let renderer = FakeRenderer {
                slow_front: true,
                ..FakeRenderer::default()
            };
            let (out, _) = run_bounded(4, plan, renderer);
            let diff = max_abs_diff(&out.unwrap().rgba, &expected);
            assert!(diff <= 1e-6, "{assignment:?} {compositing:?}: {diff}");
        }
    }
}

#[test]
fn a_failing_renderer_ends_the_job_with_the_rank_and_cause() {
    for assignment in [Assignment::Static, Assignment::Dynamic] {
        for compositing in [Compositing::Gather, Compositing::DirectSend] {
            for ranks in 1..=4 {
                let plan = leaves_plan(assignment, compositing);
                // Item 102 is at plan position 2: under static assignment worker 1 + 2 % (R - 1).
                let renderer = FakeRenderer {
                    fail_on: Some(102),
                    ..FakeRenderer::default()
                };
                let (out, others) = run_bounded(ranks, plan, renderer);
                let err = out.unwrap_err();
                assert!(
                    err.starts_with("rank ") && err.ends_with(": brick of item 102 is truncated"),
                    "{err}"
                );
                if assignment == Assignment::Static {
                    let rank = if ranks == 1 { 0 } else { 1 + 2 % (ranks - 1) };
                    assert!(err.starts_with(&format!("rank {rank}: ")), "{err}");
                }
                assert!(others.iter().all(|r| matches!(r, Ok(None))), "{others:?}");
            }
        }
    }
}

#[test]
fn a_worker_stuck_inside_an_item_ends_the_job_naming_it() {
    for assignment in [Assignment::Static, Assignment::Dynamic] {
        for compositing in [Compositing::Gather, Compositing::DirectSend] {
            let mut plan = tiles_plan(assignment, compositing);
            // Rank 0 renders nothing, so the stuck item is a worker's; the others take
            // milliseconds, so the limit is the floor of 300 ms.
            plan.master_renders = false;
            plan.stall_limit = Some(Duration::from_millis(300));
            let stuck_id = plan.items[1].id();
            let renderer = FakeRenderer {
                stall_on: Some((stuck_id, Duration::from_secs(3))),
                ..FakeRenderer::default()
            };
            let start = std::time::Instant::now();
            let (out, _) = run_bounded(3, plan, renderer);
            let err = out.unwrap_err();
            // Under static assignment plan position 1 goes to worker 1 + 1 % 2 = 2.
            let who = if assignment == Assignment::Static {
                "rank 2: "
            } else {
                "rank "
            };
            assert!(
                err.starts_with(who)
                    && err.contains(&format!("stuck inside work item {stuck_id} for")),
                "{assignment:?} {compositing:?}: {err}"
            );
            // Ended by the limit, well before the stuck item would have finished... plus the
            // time the test harness waits for the stuck thread to return.
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "{:?}",
                start.elapsed()
            );
        }
    }
}

#[test]
fn a_silent_worker_is_called_lost_under_every_strategy() {
    // A worker whose heartbeats stop (a frozen process) is named by rank 0's silence check;
    // here rank 2 never answers: it joins the job and then sends nothing at all.
    for assignment in [Assignment::Static, Assignment::Dynamic] {
        for compositing in [Compositing::Gather, Compositing::DirectSend] {
            let mut plan = tiles_plan(assignment, compositing);
            plan.master_renders = false;
            plan.stall_limit = Some(Duration::from_millis(300));
            let start = std::time::Instant::now();
            let results = run_in_process(3, |t| {
                if t.rank() == 2 {
                    t.send(0, Message::Ready.tag(), Message::Ready.encode())
                        .unwrap();
                    // Frozen: holds its transport (so no Gone) without a word until rank 0
                    // stops the job (or 5 s pass).
                    let until = std::time::Instant::now() + Duration::from_secs(5);
                    while std::time::Instant::now() < until {
                        if let Ok(Some(Received::Message(m))) = t.recv_timeout(POLL) {
                            if m.tag == Message::Stop.tag() {
                                break;
                            }
                        }
                    }
                    return Ok(None);
                }
                run_job(t, &FakeRenderer::default(), &plan)
            });
            let err = results[0].clone().unwrap().unwrap_err();
            assert!(
                matches!(&err, JobError::Lost { rank: 2, message }
                    if message.starts_with("sent nothing for") && message.contains("lost or frozen")),
                "{assignment:?} {compositing:?}: {err}"
            );
            assert!(start.elapsed() < Duration::from_secs(10));
        }
    }
}

#[test]
fn a_panicking_renderer_ends_the_job_with_the_rank_and_cause() {
    for ranks in [1, 3] {
        let plan = tiles_plan(Assignment::Dynamic, Compositing::DirectSend);
        let renderer = FakeRenderer {
            panic_on: Some(997),
            ..FakeRenderer::default()
        };
        let (out, _) = run_bounded(ranks, plan, renderer);
        let err = out.unwrap_err();
        assert!(
            err.starts_with("rank ")
                && err.contains("panicked")
                && err.contains("index out of range in item 997"),
            "{err}"
        );
    }
}

#[test]
fn a_worker_that_dies_silently_is_an_error_not_a_hang() {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let plan = tiles_plan(Assignment::Static, Compositing::Gather);
        let results = run_in_process(3, |t| {
            if t.rank() == 2 {
                Ok(None)
            } else {
                run_job(t, &FakeRenderer::default(), &plan)
            }
        });
        let _ = tx.send(results.into_iter().next().unwrap());
    });
    let err = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the job hung")
        .unwrap()
        .unwrap_err();
    assert!(matches!(err, JobError::Lost { rank: 2, .. }), "{err:?}");
}

#[test]
fn a_worker_that_sends_garbage_is_named() {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let plan = leaves_plan(Assignment::Dynamic, Compositing::Gather);
        let results = run_in_process(3, |t| {
            if t.rank() == 1 {
                t.send(0, 4, vec![1, 2, 3]).unwrap();
                std::thread::sleep(Duration::from_millis(200));
                return Ok(None);
            }
            run_job(t, &FakeRenderer::default(), &plan)
        });
        let _ = tx.send(results.into_iter().next().unwrap());
    });
    let err = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the job hung")
        .unwrap()
        .unwrap_err();
    assert!(
        matches!(&err, JobError::Failed { rank: 1, message } if message.starts_with("malformed message")),
        "{err:?}"
    );
}

#[test]
fn a_renderer_result_outside_the_image_is_an_error() {
    struct Outside;
    impl WorkRenderer for Outside {
        fn render(&self, _: &WorkItem) -> Result<ItemResult, String> {
            Ok(ItemResult {
                x0: W - 1,
                y0: 0,
                width: 2,
                height: 1,
                rgba: vec![[0.0; 4]; 2],
                counters: Counters::default(),
            })
        }
    }
    for master_renders in [false, true] {
        let mut plan = leaves_plan(Assignment::Static, Compositing::Gather);
        plan.master_renders = master_renders;
        let results = run_in_process(2, |t| run_job(t, &Outside, &plan));
        let err = results[0].clone().unwrap().unwrap_err().to_string();
        // Only the worker renders unless the master does too; then either may fail first.
        let ranks: &[u32] = if master_renders { &[0, 1] } else { &[1] };
        assert!(
            ranks
                .iter()
                .any(|r| err.starts_with(&format!("rank {r}: renderer returned 2 pixels"))),
            "{err}"
        );
    }
}

#[test]
fn an_invalid_plan_is_an_error_on_every_rank() {
    let mut plan = tiles_plan(Assignment::Static, Compositing::Gather);
    plan.width = 0;
    let results = run_in_process(2, |t| run_job(t, &FakeRenderer::default(), &plan));
    for r in results {
        let err = r.unwrap().unwrap_err();
        assert!(matches!(err, JobError::Plan { .. }), "{err:?}");
        assert!(err.to_string().contains("invalid job plan"), "{err}");
    }
}

#[test]
fn consecutive_jobs_on_one_transport_do_not_mix_their_messages() {
    let plans: Vec<JobPlan> = [Compositing::DirectSend, Compositing::Gather]
        .into_iter()
        .flat_map(|c| {
            [
                tiles_plan(Assignment::Static, c),
                leaves_plan(Assignment::Dynamic, c),
                leaves_plan(Assignment::Static, c),
            ]
        })
        .collect();
    let (tx, rx) = mpsc::channel();
    let job_plans = plans.clone();
    std::thread::spawn(move || {
        let results = run_in_process(4, |t| {
            job_plans
                .iter()
                .map(|plan| run_job(t, &FakeRenderer::default(), plan))
                .collect::<Vec<_>>()
        });
        let _ = tx.send(results);
    });
    let results = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the jobs hung");
    let on_master = results[0].as_ref().unwrap();
    for (plan, outcome) in plans.iter().zip(on_master) {
        let out = outcome.as_ref().unwrap().as_ref().unwrap();
        assert!(
            max_abs_diff(&out.rgba, &expected_image(plan)) <= 1e-6,
            "{:?} {:?}",
            plan.schedule,
            plan.compositing
        );
    }
    for worker in &results[1..] {
        assert!(worker
            .as_ref()
            .unwrap()
            .iter()
            .all(|r| matches!(r, Ok(None))));
    }
}
