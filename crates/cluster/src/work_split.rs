//! How an image's work is cut into items so that the ranks finish together: tiles dealt the
//! most expensive first, and leaf groups in one lane per rank that shrink towards each lane's
//! end.
//!
//! Under dynamic assignment a rank asks for the next item when it is done with one, so the
//! ranks end at most one item apart; what is left is the last items' size. Both rules below
//! are the classic answers to that: longest-processing-time-first (Graham, "Bounds on
//! multiprocessing timing anomalies", SIAM J. Appl. Math. 17, 1969: dealing the largest jobs
//! first bounds the finish time by 4/3 of the optimum) for tiles, whose order does not matter
//! to compositing; guided self-scheduling (Polychronopoulos and Kuck, IEEE Trans. Computers
//! 36(12), 1987: each chunk is the remaining work over the number of processors, so chunks
//! shrink geometrically) for leaf groups, which must stay consecutive in visibility order.
//! The leaves are first cut into one lane per rank (consecutive, of equal size): each rank
//! renders its lane front to back into one run (run.rs), and one that finishes its lane takes
//! the back half of what another has left (deal.rs), which the small groups at the lanes'
//! ends make fine-grained.

use przsweep_sweep::render::LeafPlan;
use przsweep_sweep::Rect;

/// How many leaves a leaf-schedule work item holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grouping {
    /// The same number of leaves in every item (the last may hold fewer).
    Fixed(usize),
    /// Guided self-scheduling over `ranks` ranks: the leaves cut into `ranks` lanes
    /// ([`lane_starts`]), and in each lane each item holds the lane's leaves not yet grouped
    /// divided by [`GUIDED_SHARES`], at least [`GUIDED_MIN`] and at most [`GUIDED_MAX`] and the
    /// leaves over [`LANE_ITEMS`] times the ranks.
    Guided {
        /// The ranks the items are for.
        ranks: usize,
    },
}

/// Items that the leaves of a lane not yet grouped are cut into by [`Grouping::Guided`]:
/// with 2 each item holds half of what is left of its lane (up to the cap that
/// [`LANE_ITEMS`] sets), so a lane ends in items of 8, 4, 4 leaves.
pub const GUIDED_SHARES: usize = 2;

/// About how many items a lane is cut into at least: a guided item holds at most the leaves
/// over this many times the ranks. A rank that runs out of work takes the back of another's
/// lane, and the other then still renders what it holds (its item and the next), so items
/// must be small against a lane; but an item also has to last longer than the round trip
/// that brings the next one (a worker holds two). With 4-leaf items of 32^3 a worker's next
/// item came too late (2-rank job on ML 256^3 at 512x512: 23-45 ms of gaps between its
/// items). With 32 instead of 16 here that job was 1-3% faster in three alternating runs, but
/// ML 128^3 in leaves of 16^3 got items of 6 small leaves, about 2 ms, shorter than that round
/// trip can be (1-6 ms); its 2-rank times were within the noise of 16's (0.070-0.078 s against
/// 0.065-0.070 s), so 16 stays until items are sized by their expected time, not their leaves.
pub const LANE_ITEMS: usize = 16;

/// The fewest leaves in a guided item (the last items), so that no item is too small to be
/// worth a message and a partial image.
pub const GUIDED_MIN: usize = 4;

/// The most leaves in a guided item, so that the items of a large volume stay small enough to
/// share out at the end.
pub const GUIDED_MAX: usize = 256;

/// `work` (by position) cut into `lanes` consecutive lanes `[start, end)` of about equal
/// work: lane `k` starts at the first position whose work in front of it is at least
/// `k / lanes` of the whole. The dealer (deal.rs) finds its lanes of items so, and plan_job's
/// lanes of leaves ([`lane_starts`]) are the same rule with one unit of work per leaf, so that
/// they start exactly where the dealer's do.
pub fn lanes_by_work(work: &[u64], lanes: usize) -> Vec<(usize, usize)> {
    let lanes = lanes.max(1) as u64;
    let total: u64 = work.iter().sum();
    let mut starts = Vec::new();
    let mut before = 0u64;
    for (position, w) in work.iter().enumerate() {
        while (starts.len() as u64) < lanes && before * lanes >= starts.len() as u64 * total {
            starts.push(position);
        }
        before += w;
    }
    while (starts.len() as u64) < lanes {
        starts.push(work.len());
    }
    starts
        .iter()
        .enumerate()
        .map(|(k, &a)| (a, starts.get(k + 1).copied().unwrap_or(work.len())))
        .collect()
}

/// The first position of each of `lanes` lanes of `n` consecutive leaves ([`lanes_by_work`]
/// with one unit per leaf): lane `k` starts at `ceil(k n / lanes)`.
pub fn lane_starts(n: usize, lanes: usize) -> Vec<usize> {
    lanes_by_work(&vec![1; n], lanes)
        .into_iter()
        .map(|(start, _)| start)
        .collect()
}

/// The sizes of consecutive groups of `n` leaves under `grouping` (they add up to `n`).
pub fn group_sizes(n: usize, grouping: Grouping) -> Vec<usize> {
    let mut sizes = Vec::new();
    match grouping {
        Grouping::Fixed(size) => {
            let size = size.max(1);
            let mut left = n;
            while left > 0 {
                sizes.push(size.min(left));
                left -= size.min(left);
            }
        }
        Grouping::Guided { ranks } => {
            let starts = lane_starts(n, ranks);
            let most = (n / (ranks.max(1) * LANE_ITEMS)).clamp(GUIDED_MIN, GUIDED_MAX);
            for (k, &start) in starts.iter().enumerate() {
                let mut left = starts.get(k + 1).copied().unwrap_or(n) - start;
                while left > 0 {
                    let size = left
                        .div_ceil(GUIDED_SHARES)
                        .clamp(GUIDED_MIN, most)
                        .min(left);
                    sizes.push(size);
                    left -= size;
                }
            }
        }
    }
    sizes
}

/// The estimated cost of rendering `tile`: the pixels it shares with each leaf's screen
/// rectangle, summed over the leaves (each such pixel is a ray through that leaf; the leaves
/// of one store have about the same depth, so rays are the measure).
pub fn tile_cost(tile: Rect, plans: &[LeafPlan]) -> u64 {
    plans
        .iter()
        .map(|p| {
            // An empty overlap has width or height 0 (they saturate).
            let both = p.rect.intersect(&tile);
            u64::from(both.width()) * u64::from(both.height())
        })
        .sum()
}

/// `tiles` in the order they should be dealt: the most expensive first ([`tile_cost`]), ties
/// in their given order.
pub fn tiles_by_cost(tiles: Vec<Rect>, plans: &[LeafPlan]) -> Vec<Rect> {
    let mut costed: Vec<(u64, Rect)> = tiles
        .into_iter()
        .map(|t| (tile_cost(t, plans), t))
        .collect();
    costed.sort_by_key(|&(cost, _)| std::cmp::Reverse(cost));
    costed.into_iter().map(|(_, t)| t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: u32, y0: u32, x1: u32, y1: u32) -> Rect {
        Rect { x0, y0, x1, y1 }
    }

    #[test]
    fn fixed_groups_are_the_given_size_and_add_up() {
        assert_eq!(group_sizes(10, Grouping::Fixed(4)), vec![4, 4, 2]);
        assert_eq!(group_sizes(3, Grouping::Fixed(0)), vec![1, 1, 1]);
        assert!(group_sizes(0, Grouping::Fixed(4)).is_empty());
    }

    #[test]
    fn guided_groups_shrink_to_the_minimum_in_each_lane_and_add_up() {
        for (n, ranks) in [(512, 2), (512, 4), (7, 2), (100_000, 3), (1, 1), (3, 4)] {
            let sizes = group_sizes(n, Grouping::Guided { ranks });
            assert_eq!(sizes.iter().sum::<usize>(), n, "{n} leaves, {ranks} ranks");
            assert!(sizes.iter().all(|&s| s <= GUIDED_MAX && s > 0));
            // Each lane's groups end exactly at the next lane's start, shrinking; only a
            // lane's last group may be below the minimum (what was left).
            let starts = lane_starts(n, ranks);
            let mut at = 0;
            let mut lane_groups: Vec<Vec<usize>> = vec![Vec::new(); starts.len()];
            for &s in &sizes {
                let lane = starts.iter().rposition(|&a| a <= at).unwrap();
                lane_groups[lane].push(s);
                at += s;
                assert!(
                    lane + 1 == starts.len() || at <= starts[lane + 1],
                    "{sizes:?}"
                );
            }
            for g in lane_groups.iter().filter(|g| !g.is_empty()) {
                assert!(g.windows(2).all(|w| w[0] >= w[1]), "{g:?}");
                assert!(g[..g.len() - 1].iter().all(|&s| s >= GUIDED_MIN), "{g:?}");
            }
        }
        // 512 leaves on 2 ranks: two lanes of 256, each in items of at most 512 / 32 leaves,
        // then halves of what is left.
        let sizes = group_sizes(512, Grouping::Guided { ranks: 2 });
        let lane: Vec<usize> = [vec![16; 15], vec![8, 4, 4]].concat();
        assert_eq!(sizes, [lane.clone(), lane].concat());
        // A large volume's items stop at the most.
        let sizes = group_sizes(1 << 20, Grouping::Guided { ranks: 2 });
        assert_eq!(sizes[0], GUIDED_MAX);
        assert_eq!(lane_starts(7, 2), vec![0, 4]);
        assert_eq!(lane_starts(3, 4), vec![0, 1, 2, 3]);
    }

    #[test]
    fn tiles_are_dealt_the_most_covered_first() {
        let plans = [
            LeafPlan {
                id: 0,
                rect: rect(0, 0, 4, 4),
            },
            LeafPlan {
                id: 1,
                rect: rect(2, 2, 6, 6),
            },
        ];
        let tiles = vec![
            rect(6, 6, 8, 8), // no leaf
            rect(0, 0, 2, 2), // 4 pixels of leaf 0
            rect(2, 2, 4, 4), // 4 of each
            rect(4, 4, 6, 6), // 4 of leaf 1
        ];
        assert_eq!(tile_cost(tiles[2], &plans), 8);
        assert_eq!(tile_cost(tiles[0], &plans), 0);
        let order = tiles_by_cost(tiles.clone(), &plans);
        assert_eq!(order, vec![tiles[2], tiles[1], tiles[3], tiles[0]]);
    }
}
