//! The job plan (schedule, assignment, compositing) and what every rank derives from it:
//! validation, each item's compositing slot, the static round-robin deal and direct-send regions.

use crate::protocol::{PixelRect, WorkItem};
use przsweep_sweep::modes::RenderMode;
use std::collections::HashMap;
use std::time::Duration;

/// What a work item is: a tile (image space; results are placed into the image) or a group of
/// leaves (object space; partial images are composited front to back): the render driver's
/// schedule, one type for one process and for the cluster.
pub use przsweep_sweep::render::Schedule;

/// How items reach the workers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Assignment {
    /// Round-robin over the workers in plan order, fixed in advance.
    Static,
    /// A worker asks the master for its next item when it is done with the last one.
    Dynamic,
}

impl Assignment {
    /// The command-line name: `static` or `dynamic`.
    pub fn name(&self) -> &'static str {
        match self {
            Assignment::Static => "static",
            Assignment::Dynamic => "dynamic",
        }
    }
}

/// How results reach the final image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compositing {
    /// Every result goes to the master, which composites it.
    Gather,
    /// Direct send (IceT style): rank r owns a band of rows, receives the parts of all results
    /// that fall in it, composites them, and sends the finished band to the master.
    DirectSend,
}

impl Compositing {
    /// The command-line name: `gather` or `direct-send`.
    pub fn name(&self) -> &'static str {
        match self {
            Compositing::Gather => "gather",
            Compositing::DirectSend => "direct-send",
        }
    }
}

/// Everything a job needs; every rank must be given the same plan.
#[derive(Clone, Debug, PartialEq)]
pub struct JobPlan {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The work items (for `Leaves`, in any order: `order` decides compositing).
    pub items: Vec<WorkItem>,
    /// What an item is.
    pub schedule: Schedule,
    /// How items are dealt out.
    pub assignment: Assignment,
    /// How results are combined.
    pub compositing: Compositing,
    /// Whether rank 0 also renders items when there are workers (between serving messages);
    /// `plan_job` turns it on. With one rank, rank 0 always renders everything.
    pub master_renders: bool,
    /// The deadline that ends a job whose worker is stuck or lost, naming that rank. A worker
    /// inside one item for longer than this (and than [`STALL_FACTOR`] times its longest item
    /// so far) reports itself stuck; a worker that still has work and has sent rank 0 nothing
    /// for longer than this (and than [`STALL_FACTOR`] times the longest wait between two
    /// messages of one worker so far) is called lost by rank 0. Workers send rank 0 a
    /// heartbeat ([`heartbeat_interval`]) when they have sent it nothing else for a while, so
    /// both checks hold under every assignment and compositing. Rank 0 also waits at most this
    /// long for every worker to join the job. `None`: never.
    pub stall_limit: Option<Duration>,
    /// The render mode, which decides how pieces combine: composited front to back, or (a
    /// per-ray statistic) in any order, the colour applied once on the finished image.
    pub mode: RenderMode,
}

/// How many times the longest wait seen between two messages of a worker a silence must last
/// before rank 0 calls that worker stuck.
pub const STALL_FACTOR: u32 = 20;

/// The longest wait between two heartbeats of a worker.
pub const HEARTBEAT_MAX: Duration = Duration::from_secs(10);

/// How long a worker that has sent rank 0 nothing waits before it sends a heartbeat: the
/// stall limit over `2 * STALL_FACTOR` (so that heartbeat gaps alone never stretch rank 0's
/// silence limit past the stall limit), at most [`HEARTBEAT_MAX`]; `None` without a stall limit.
pub fn heartbeat_interval(plan: &JobPlan) -> Option<Duration> {
    plan.stall_limit
        .map(|limit| (limit / (2 * STALL_FACTOR)).min(HEARTBEAT_MAX))
}

/// The `stall_limit` of [`crate::plan_job`]: 30 minutes (an item is a tile or a few leaves,
/// seconds of work even on large volumes).
pub const DEFAULT_STALL_LIMIT: Duration = Duration::from_secs(30 * 60);

/// What every rank derives from a validated plan for a given number of ranks.
pub(crate) struct Layout {
    /// Item id to compositing slot (position in front-to-back order; plan position for tiles).
    pub slot_of: HashMap<u32, usize>,
    /// The band of rows owned by each rank under direct send, `(y0, y1)`.
    pub regions: Vec<(u32, u32)>,
}

impl Layout {
    /// Validates `plan` and derives the layout for `ranks` ranks.
    pub fn new(plan: &JobPlan, ranks: usize) -> Result<Layout, String> {
        if plan.width == 0 || plan.height == 0 {
            return Err(format!(
                "image size {}x{} is empty",
                plan.width, plan.height
            ));
        }
        if ranks == 0 {
            return Err("a job needs at least one rank".into());
        }
        let mut slot_of = HashMap::with_capacity(plan.items.len());
        let mut keyed = Vec::with_capacity(plan.items.len());
        for (position, item) in plan.items.iter().enumerate() {
            if slot_of.insert(item.id(), 0).is_some() {
                return Err(format!("work item id {} appears twice", item.id()));
            }
            match (plan.schedule, item) {
                (Schedule::Tiles, WorkItem::Tile { id, x0, y0, x1, y1 }) => {
                    if x0 >= x1 || y0 >= y1 || *x1 > plan.width || *y1 > plan.height {
                        return Err(format!(
                            "tile {id} [{x0},{x1})x[{y0},{y1}) is empty or outside the {}x{} image",
                            plan.width, plan.height
                        ));
                    }
                    keyed.push((position as u64, item.id()));
                }
                (Schedule::Leaves, WorkItem::Leaves { order, .. }) => {
                    keyed.push((u64::from(*order), item.id()))
                }
                (schedule, _) => {
                    return Err(format!(
                        "work item {} does not fit the {schedule:?} schedule",
                        item.id()
                    ))
                }
            }
        }
        keyed.sort_unstable();
        if let Some(pair) = keyed.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(format!(
                "work items {} and {} have the same order {}",
                pair[0].1, pair[1].1, pair[0].0
            ));
        }
        for (slot, (_, id)) in keyed.iter().enumerate() {
            slot_of.insert(*id, slot);
        }
        if plan.schedule == Schedule::Tiles {
            check_tiles_disjoint(plan)?;
        }
        let h = u64::from(plan.height);
        let n = ranks as u64;
        let regions = (0..n)
            .map(|r| ((r * h / n) as u32, ((r + 1) * h / n) as u32))
            .collect();
        Ok(Layout { slot_of, regions })
    }

    /// The region of `rank` as an empty rectangle of the image's full width.
    pub fn region_rect(&self, rank: usize, width: u32) -> (u32, u32, u32, u32) {
        let (y0, y1) = self.regions[rank];
        (0, y0, width, y1 - y0)
    }
}

/// Tiles may not overlap, so that placing them in any arrival order gives the same image.
fn check_tiles_disjoint(plan: &JobPlan) -> Result<(), String> {
    // One tile overlaps nothing (a one-rank job's whole image): no pixel map needed.
    if plan.items.len() <= 1 {
        return Ok(());
    }
    let mut owner: Vec<Option<u32>> = vec![None; plan.width as usize * plan.height as usize];
    for item in &plan.items {
        if let WorkItem::Tile { id, x0, y0, x1, y1 } = *item {
            for y in y0..y1 {
                for x in x0..x1 {
                    let cell = &mut owner[y as usize * plan.width as usize + x as usize];
                    if let Some(other) = cell.replace(id) {
                        return Err(format!(
                            "tiles {other} and {id} overlap at pixel ({x}, {y})"
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// The plan positions of the items that `rank` renders under static assignment.
///
/// With one rank, rank 0 renders everything. With workers, the master (if `master_renders`)
/// takes the last `n_items / ranks` items (at most an equal share, since it also serves and
/// composites) and the rest are dealt round-robin over the workers (ranks 1 and up).
pub(crate) fn static_share(
    n_items: usize,
    rank: usize,
    ranks: usize,
    master_renders: bool,
) -> Vec<usize> {
    if ranks == 1 {
        return (0..n_items).collect();
    }
    let master_count = if master_renders { n_items / ranks } else { 0 };
    let dealt = n_items - master_count;
    if rank == 0 {
        return (dealt..n_items).collect();
    }
    (0..dealt).filter(|i| i % (ranks - 1) == rank - 1).collect()
}

/// The part of `src` inside the rows `[y0, y1)` (may be empty).
pub(crate) fn clip_rows(src: &PixelRect, y0: u32, y1: u32) -> PixelRect {
    let top = src.y0.max(y0);
    let bottom = (src.y0 + src.height).min(y1);
    if top >= bottom || src.width == 0 {
        return PixelRect {
            x0: src.x0,
            y0: top.min(y1),
            width: 0,
            height: 0,
            rgba: Vec::new(),
        };
    }
    let w = src.width as usize;
    let start = (top - src.y0) as usize * w;
    let end = (bottom - src.y0) as usize * w;
    PixelRect {
        x0: src.x0,
        y0: top,
        width: src.width,
        height: bottom - top,
        rgba: src.rgba[start..end].to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(schedule: Schedule, items: Vec<WorkItem>) -> JobPlan {
        JobPlan {
            width: 8,
            height: 5,
            items,
            schedule,
            assignment: Assignment::Static,
            compositing: Compositing::Gather,
            master_renders: true,
            stall_limit: None,
            mode: RenderMode::Composite,
        }
    }

    #[test]
    fn leaves_slots_follow_order_not_plan_position() {
        let items = vec![
            WorkItem::Leaves {
                id: 10,
                order: 7,
                leaves: vec![],
            },
            WorkItem::Leaves {
                id: 11,
                order: 2,
                leaves: vec![],
            },
            WorkItem::Leaves {
                id: 12,
                order: 5,
                leaves: vec![],
            },
        ];
        let layout = Layout::new(&plan(Schedule::Leaves, items), 2).unwrap();
        assert_eq!(
            (
                layout.slot_of[&11],
                layout.slot_of[&12],
                layout.slot_of[&10]
            ),
            (0, 1, 2)
        );
    }

    #[test]
    fn bad_plans_are_rejected() {
        let tile = |id, x0, y0, x1, y1| WorkItem::Tile { id, x0, y0, x1, y1 };
        assert!(Layout::new(&plan(Schedule::Tiles, vec![tile(1, 0, 0, 9, 1)]), 1).is_err());
        assert!(Layout::new(&plan(Schedule::Tiles, vec![tile(1, 2, 0, 2, 1)]), 1).is_err());
        assert!(Layout::new(
            &plan(
                Schedule::Tiles,
                vec![tile(1, 0, 0, 4, 4), tile(2, 3, 3, 5, 5)]
            ),
            1
        )
        .is_err());
        assert!(Layout::new(
            &plan(
                Schedule::Tiles,
                vec![tile(1, 0, 0, 4, 4), tile(1, 4, 0, 8, 4)]
            ),
            1
        )
        .is_err());
        assert!(Layout::new(&plan(Schedule::Leaves, vec![tile(1, 0, 0, 4, 4)]), 1).is_err());
        let same_order = vec![
            WorkItem::Leaves {
                id: 1,
                order: 3,
                leaves: vec![],
            },
            WorkItem::Leaves {
                id: 2,
                order: 3,
                leaves: vec![],
            },
        ];
        assert!(Layout::new(&plan(Schedule::Leaves, same_order), 1).is_err());
        assert!(Layout::new(
            &plan(
                Schedule::Tiles,
                vec![tile(1, 0, 0, 4, 4), tile(2, 4, 0, 8, 5)]
            ),
            1
        )
        .is_ok());
    }

    #[test]
    fn regions_cover_every_row_once() {
        for ranks in 1..=7 {
            let layout = Layout::new(&plan(Schedule::Tiles, vec![]), ranks).unwrap();
            let mut next = 0;
            for &(y0, y1) in &layout.regions {
                assert_eq!(y0, next);
                assert!(y1 >= y0);
                next = y1;
            }
            assert_eq!(next, 5);
        }
    }

    #[test]
    fn static_share_deals_every_item_to_exactly_one_rank() {
        for master_renders in [false, true] {
            for ranks in 1..=5 {
                let mut seen = vec![0; 11];
                let mut per_rank = Vec::new();
                for rank in 0..ranks {
                    let share = static_share(11, rank, ranks, master_renders);
                    per_rank.push(share.len());
                    for i in share {
                        seen[i] += 1;
                    }
                }
                assert!(seen.iter().all(|&n| n == 1), "{ranks} ranks: {seen:?}");
                // The master's share: nothing when it only serves, else at most an equal share.
                let want_master = match (ranks, master_renders) {
                    (1, _) => 11,
                    (_, false) => 0,
                    (r, true) => 11 / r,
                };
                assert_eq!(per_rank[0], want_master, "{ranks} ranks {master_renders}");
                if ranks > 1 && master_renders {
                    assert!(per_rank[0] >= 1 && per_rank.iter().all(|&n| n <= 11 / ranks + 1));
                }
            }
        }
    }

    #[test]
    fn clipping_keeps_the_right_rows() {
        let src = PixelRect {
            x0: 1,
            y0: 2,
            width: 2,
            height: 3,
            rgba: (0..6).map(|i| [i as f32; 4]).collect(),
        };
        let mid = clip_rows(&src, 3, 4);
        assert_eq!((mid.x0, mid.y0, mid.width, mid.height), (1, 3, 2, 1));
        assert_eq!(mid.rgba, vec![[2.0; 4], [3.0; 4]]);
        assert_eq!(clip_rows(&src, 0, 2).rgba.len(), 0);
        assert_eq!(clip_rows(&src, 5, 9).height, 0);
        assert_eq!(clip_rows(&src, 0, 9), src);
    }
}
