//! How an image's work is cut into items so that the ranks finish together: tiles dealt the
//! most expensive first, and leaf groups that shrink towards the end of the visibility order.
//!
//! Under dynamic assignment a rank asks for the next item when it is done with one, so the
//! ranks end at most one item apart; what is left is the last items' size. Both rules below
//! are the classic answers to that: longest-processing-time-first (Graham, "Bounds on
//! multiprocessing timing anomalies", SIAM J. Appl. Math. 17, 1969: dealing the largest jobs
//! first bounds the finish time by 4/3 of the optimum) for tiles, whose order does not matter
//! to compositing; guided self-scheduling (Polychronopoulos and Kuck, IEEE Trans. Computers
//! 36(12), 1987: each chunk is the remaining work over the number of processors, so chunks
//! shrink geometrically) for leaf groups, which must stay consecutive in visibility order.

use przsweep_sweep::render::LeafPlan;
use przsweep_sweep::Rect;

/// How many leaves a leaf-schedule work item holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grouping {
    /// The same number of leaves in every item (the last may hold fewer).
    Fixed(usize),
    /// Guided self-scheduling over `ranks` ranks: each item holds the leaves not yet grouped
    /// divided by [`GUIDED_SHARES`] times the ranks, at least [`GUIDED_MIN`] and at most
    /// [`GUIDED_MAX`].
    Guided {
        /// The ranks the items are for.
        ranks: usize,
    },
}

/// Items per rank that the leaves not yet grouped are cut into by [`Grouping::Guided`]: with
/// 2 the first item of 2 ranks holds a quarter of the leaves.
pub const GUIDED_SHARES: usize = 2;

/// The fewest leaves in a guided item (the last items), so that no item is too small to be
/// worth a message and a partial image.
pub const GUIDED_MIN: usize = 4;

/// The most leaves in a guided item, so that the first items of a large volume still arrive
/// at rank 0 while the others render (rank 0 composites them in order).
pub const GUIDED_MAX: usize = 256;

/// The sizes of consecutive groups of `n` leaves under `grouping` (they add up to `n`).
pub fn group_sizes(n: usize, grouping: Grouping) -> Vec<usize> {
    let mut sizes = Vec::new();
    let mut left = n;
    while left > 0 {
        let size = match grouping {
            Grouping::Fixed(size) => size.max(1),
            Grouping::Guided { ranks } => left
                .div_ceil(GUIDED_SHARES * ranks.max(1))
                .clamp(GUIDED_MIN, GUIDED_MAX),
        };
        let size = size.min(left);
        sizes.push(size);
        left -= size;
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
    fn guided_groups_shrink_to_the_minimum_and_add_up() {
        for (n, ranks) in [(512, 2), (512, 4), (7, 2), (100_000, 3), (1, 1)] {
            let sizes = group_sizes(n, Grouping::Guided { ranks });
            assert_eq!(sizes.iter().sum::<usize>(), n, "{n} leaves, {ranks} ranks");
            assert!(sizes.windows(2).all(|w| w[0] >= w[1]), "{sizes:?}");
            assert!(sizes.iter().all(|&s| s <= GUIDED_MAX));
            // Only the very last group may be below the minimum (what was left).
            assert!(sizes[..sizes.len() - 1].iter().all(|&s| s >= GUIDED_MIN));
        }
        // 512 leaves on 2 ranks: a quarter first, then a quarter of the rest, ...
        let sizes = group_sizes(512, Grouping::Guided { ranks: 2 });
        assert_eq!(&sizes[..4], &[128, 96, 72, 54]);
        assert_eq!(&sizes[sizes.len() - 4..], &[4, 4, 4, 3]);
        // Far fewer items than fixed groups of the minimum, with the same last item.
        assert!(sizes.len() < 512 / GUIDED_MIN / 4);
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
