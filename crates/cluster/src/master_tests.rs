//! Tests of the master rank: its own share, failures on its own items (a failing and a
//! stuck one) and on workers', dynamic jobs.

use crate::*;

/// Tiles of one colour per tile id; fails on `fail_on`.
struct Flat {
    fail_on: Option<u32>,
}

impl WorkRenderer for Flat {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        let WorkItem::Tile { id, x0, y0, x1, y1 } = *item else {
            return Err("not a tile".into());
        };
        if self.fail_on == Some(id) {
            return Err(format!("tile {id} failed"));
        }
        let n = ((x1 - x0) * (y1 - y0)) as usize;
        Ok(ItemResult {
            x0,
            y0,
            width: x1 - x0,
            height: y1 - y0,
            rgba: vec![[id as f32 / 100.0, 0.0, 0.0, 1.0]; n],
            counters: Counters::default(),
        })
    }
}

/// Ten 4x3 tiles side by side in a 40x3 image, tile `i` with id `i`.
fn plan(assignment: Assignment, compositing: Compositing, master_renders: bool) -> JobPlan {
    let items = (0..10)
        .map(|i| WorkItem::Tile {
            id: i,
            x0: 4 * i,
            y0: 0,
            x1: 4 * i + 4,
            y1: 3,
        })
        .collect();
    JobPlan {
        width: 40,
        height: 3,
        items,
        schedule: Schedule::Tiles,
        assignment,
        compositing,
        master_renders,
        stall_limit: None,
        mode: przsweep_sweep::modes::RenderMode::Composite,
    }
}

#[test]
fn the_master_renders_its_static_share_only_when_asked_to() {
    for compositing in [Compositing::Gather, Compositing::DirectSend] {
        for master_renders in [false, true] {
            let plan = plan(Assignment::Static, compositing, master_renders);
            let results = run_in_process(3, |t| run_job(t, &Flat { fail_on: None }, &plan));
            let out = results[0].clone().unwrap().unwrap().unwrap();
            // Pixel (x, y) lies in tile x / 4, whose colour is id / 100.
            for (i, px) in out.rgba.iter().enumerate() {
                let tile = (i % 40) / 4;
                assert_eq!(*px, [tile as f32 / 100.0, 0.0, 0.0, 1.0], "pixel {i}");
            }
            // 10 items on 3 ranks: the master takes 10 / 3 = 3 when it renders.
            let want = if master_renders { 3 } else { 0 };
            assert_eq!(out.ranks[0].items_rendered, want, "{compositing:?}");
            let all: u32 = out.ranks.iter().map(|r| r.items_rendered).sum();
            assert_eq!(all, 10);
        }
    }
}

#[test]
fn a_failure_on_the_masters_own_item_names_rank_0() {
    for compositing in [Compositing::Gather, Compositing::DirectSend] {
        // Static on 2 ranks: the master renders the last 5 tiles, 5..10.
        let plan = plan(Assignment::Static, compositing, true);
        let results = run_in_process(2, |t| run_job(t, &Flat { fail_on: Some(9) }, &plan));
        let err = results[0].clone().unwrap().unwrap_err();
        assert_eq!(err.to_string(), "rank 0: tile 9 failed");
        assert_eq!((err.rank(), err.item()), (0, Some(9)));
        assert_eq!(results[1], Ok(Ok(None)));
    }
}

/// Flat tiles, except that `stick_on` blocks until `release` is set.
struct Sticky {
    stick_on: u32,
    release: std::sync::atomic::AtomicBool,
}

impl WorkRenderer for Sticky {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        use std::sync::atomic::Ordering;
        while item.id() == self.stick_on && !self.release.load(Ordering::SeqCst) {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        Flat { fail_on: None }.render(item)
    }
}

#[test]
fn rank_0_stuck_in_its_own_item_ends_the_job_naming_rank_0_and_the_item() {
    use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
    for (assignment, compositing) in [
        (Assignment::Static, Compositing::Gather),
        (Assignment::Static, Compositing::DirectSend),
    ] {
        // Static on 2 ranks: the master renders tiles 5..10 and sticks in tile 5.
        let mut plan = plan(assignment, compositing, true);
        plan.stall_limit = Some(std::time::Duration::from_millis(300));
        let sticky = Sticky {
            stick_on: 5,
            release: AtomicBool::new(false),
        };
        let abandoned = AtomicU32::new(0);
        let abandon = |e: &JobError| {
            assert_eq!((e.rank(), e.item()), (0, Some(5)), "{e}");
            abandoned.fetch_add(1, Ordering::SeqCst);
            // The caller would end the process here; in a test, the item returns.
            sticky.release.store(true, Ordering::SeqCst);
        };
        let start = std::time::Instant::now();
        let results = run_in_process(2, |t| run_job_with(t, &sticky, &plan, &abandon));
        let err = results[0].clone().unwrap().unwrap_err();
        assert!(
            err.to_string()
                .starts_with("rank 0: stuck inside work item 5 for "),
            "{err}"
        );
        assert_eq!(abandoned.load(Ordering::SeqCst), 1, "{compositing:?}");
        assert!(start.elapsed() < std::time::Duration::from_secs(10));
        // The worker was stopped and returns without an error of its own.
        assert_eq!(results[1], Ok(Ok(None)), "{compositing:?}");
    }
}

#[test]
fn a_workers_failure_carries_its_rank_and_item() {
    for compositing in [Compositing::Gather, Compositing::DirectSend] {
        // Static on 3 ranks: the master takes tiles 7..10, the workers deal 0..7 in turn,
        // so tile 1 is rank 2's.
        let plan = plan(Assignment::Static, compositing, true);
        let results = run_in_process(3, |t| run_job(t, &Flat { fail_on: Some(1) }, &plan));
        let err = results[0].clone().unwrap().unwrap_err();
        assert_eq!(
            err,
            JobError::Item {
                rank: 2,
                item: 1,
                message: "tile 1 failed".into()
            },
            "{compositing:?}"
        );
    }
}

#[test]
fn dynamic_jobs_finish_with_every_item_once_either_way() {
    for master_renders in [false, true] {
        let plan = plan(Assignment::Dynamic, Compositing::DirectSend, master_renders);
        let results = run_in_process(2, |t| run_job(t, &Flat { fail_on: None }, &plan));
        let out = results[0].clone().unwrap().unwrap().unwrap();
        let all: u32 = out.ranks.iter().map(|r| r.items_rendered).sum();
        assert_eq!(all, 10);
        if !master_renders {
            assert_eq!(out.ranks[0].items_rendered, 0);
        }
    }
}
