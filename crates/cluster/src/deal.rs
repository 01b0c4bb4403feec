//! Dynamic assignment's bookkeeping on rank 0: the items not yet dealt, what each rank holds,
//! and whether a rank's request is answered now or once it has returned what it holds.
//!
//! A rank keeps requests outstanding so that its next item is in hand when it finishes one
//! (worker.rs `REQUESTS_AHEAD`). Near the end of a job that look-ahead hoards: a rank can be
//! handed the next item while it still renders a large one, and the other ranks then run out
//! of work while that item waits. So a rank that holds work gets more only while the work not
//! yet dealt is at least what it holds for each other rank (they would otherwise finish the
//! rest before it finishes its own); its request is answered when its results come back.
//! Work is measured in leaves for a leaf group and as 1 for a tile (tiles are dealt the most
//! expensive first, so the last ones are the cheapest). The job's first deals ([`opening`])
//! need no message: every rank makes them alike from the plan before the start handshake.

use crate::protocol::WorkItem;
use crate::work_split::lanes_by_work;
use std::collections::HashMap;

/// The answer to a request: the plan position of the item to send, or that there is no more.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Deal {
    /// Send the item at this plan position.
    Item(usize),
    /// Every item has been dealt.
    NoMore,
}

/// The dealer of one job's items to `ranks` ranks.
pub(crate) struct Dealer {
    /// Each item's work, by plan position.
    work: Vec<u64>,
    /// Plan position of each item id.
    position_of: HashMap<u32, usize>,
    /// Which rank holds each dealt item not yet returned, by plan position.
    holder: Vec<Option<usize>>,
    /// The plan positions not yet dealt, as lanes `[next, end)`.
    lanes: Vec<(usize, usize)>,
    /// The lane each rank is dealt from (`None`: none yet, or the rank does not render).
    lane_of: Vec<Option<usize>>,
    /// Whether the items are leaf groups (dealt in lanes, one per rendering rank) or tiles
    /// (one lane, shared).
    leaf_groups: bool,
    /// Items not yet dealt.
    left: usize,
    /// Work of all the items.
    total: u64,
    /// Work of the items not yet dealt.
    undealt: u64,
    /// Work each rank holds (dealt, not yet returned).
    held: Vec<u64>,
    /// Requests of each rank waiting for its results.
    waiting: Vec<usize>,
    /// How many other ranks render beside any one rendering rank (at least 1).
    others: u64,
}

/// The work of `item`: its leaves for a leaf group, 1 for a tile.
fn work_of(item: &WorkItem) -> u64 {
    match item {
        WorkItem::Tile { .. } => 1,
        WorkItem::Leaves { leaves, .. } => leaves.len().max(1) as u64,
    }
}

impl Dealer {
    /// A dealer of `items` (in plan order) to `ranks` ranks, all of them rendering.
    pub fn new(items: &[WorkItem], ranks: usize) -> Self {
        let work: Vec<u64> = items.iter().map(work_of).collect();
        let total = work.iter().sum();
        let ranks = ranks.max(1);
        let dealer = Dealer {
            total,
            undealt: total,
            position_of: items.iter().enumerate().map(|(i, w)| (w.id(), i)).collect(),
            holder: vec![None; items.len()],
            left: items.len(),
            leaf_groups: items.iter().all(|i| matches!(i, WorkItem::Leaves { .. })),
            lanes: Vec::new(),
            lane_of: vec![None; ranks],
            work,
            held: vec![0; ranks],
            waiting: vec![0; ranks],
            others: 1,
        };
        dealer.with_rendering_ranks(ranks)
    }

    /// The same dealer when only the last `rendering` of the ranks render (rank 0 may only
    /// serve). Leaf groups are laid out in one lane per rendering rank, in rank order: each
    /// rank is dealt its lane front to back, so that its groups follow one another and go
    /// into one run (run.rs); a rank whose lane is dealt out takes the back half of the lane
    /// with the most work left ([`Dealer::deal`]). Tiles are dealt in plan order.
    pub fn with_rendering_ranks(mut self, rendering: usize) -> Self {
        let ranks = self.held.len();
        let rendering = rendering.clamp(1, ranks);
        self.others = (rendering - 1).max(1) as u64;
        let first = ranks - rendering;
        if self.leaf_groups {
            self.lanes = lanes_by_work(&self.work, rendering);
            self.lane_of = (0..ranks).map(|r| r.checked_sub(first)).collect();
        } else {
            self.lanes = vec![(0, self.work.len())];
            self.lane_of = vec![Some(0); ranks];
        }
        self
    }

    /// Whether items are left to deal.
    pub fn has_more(&self) -> bool {
        self.left > 0
    }

    /// The share of the job's work not yet dealt, in [0, 1].
    pub fn undealt_fraction(&self) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        self.undealt as f64 / self.total as f64
    }

    /// Whether `rank` may be dealt another item now: it holds nothing, or the work not yet
    /// dealt is at least what it holds for each other rank.
    pub fn may_deal(&self, rank: usize) -> bool {
        self.has_more() && (self.held[rank] == 0 || self.undealt >= self.held[rank] * self.others)
    }

    /// Deals `rank` its next item (call after [`Dealer::may_deal`] said yes): its position,
    /// the front of the rank's lane. A rank whose lane is dealt out (or that has none) is
    /// given the back half, by work, of the lane with the most work left (all of it when it
    /// is one item), and goes on from there: the half it leaves is the one its owner reaches
    /// first, and each lane stays consecutive in visibility order.
    pub fn deal(&mut self, rank: usize) -> usize {
        let lane = match self.lane_of[rank] {
            Some(l) if self.lanes[l].0 < self.lanes[l].1 => l,
            _ => self.steal_for(rank),
        };
        let position = self.lanes[lane].0;
        self.lanes[lane].0 += 1;
        self.left -= 1;
        self.undealt -= self.work[position];
        self.held[rank] += self.work[position];
        self.holder[position] = Some(rank);
        position
    }

    /// A new lane for `rank`: the back half of the lane with the most work left.
    fn steal_for(&mut self, rank: usize) -> usize {
        let work_in = |&(a, b): &(usize, usize)| self.work[a..b].iter().sum::<u64>();
        let victim = self
            .lanes
            .iter()
            .enumerate()
            .filter(|(_, &(a, b))| a < b)
            .max_by_key(|&(l, lane)| (work_in(lane), std::cmp::Reverse(l)))
            .map_or(0, |(l, _)| l);
        let (a, b) = self.lanes[victim];
        // The first position after which at least half the lane's work lies in front (the
        // owner keeps at least its next item); a lane of one item is taken whole.
        let split = if b - a <= 1 {
            a
        } else {
            let half = work_in(&(a, b)).div_ceil(2);
            let (mut split, mut before) = (a + 1, self.work[a]);
            while split < b - 1 && before < half {
                before += self.work[split];
                split += 1;
            }
            split
        };
        self.lanes[victim].1 = split;
        self.lanes.push((split, b));
        let lane = self.lanes.len() - 1;
        self.lane_of[rank] = Some(lane);
        lane
    }

    /// A request of `rank`: answered now, or `None` when it waits for the rank's results.
    pub fn request(&mut self, rank: usize) -> Option<Deal> {
        if !self.has_more() {
            Some(Deal::NoMore)
        } else if self.waiting[rank] == 0 && self.may_deal(rank) {
            Some(Deal::Item(self.deal(rank)))
        } else {
            self.waiting[rank] += 1;
            None
        }
    }

    /// Once every item is dealt, the ranks whose requests still wait and how many: each is
    /// answered [`Deal::NoMore`] now (their results need not come back first), so that a
    /// rank ends the job as soon as it finishes what it holds.
    pub fn dealt_out_waiting(&mut self) -> Vec<(usize, usize)> {
        if self.has_more() {
            return Vec::new();
        }
        self.waiting
            .iter_mut()
            .enumerate()
            .filter(|(_, w)| **w > 0)
            .map(|(rank, w)| (rank, std::mem::take(w)))
            .collect()
    }

    /// `rank` returned item `item_id` (unknown or foreign ids change nothing): the answers to
    /// its waiting requests that are due now, in order.
    pub fn returned(&mut self, rank: usize, item_id: u32) -> Vec<Deal> {
        if let Some(&position) = self.position_of.get(&item_id) {
            if self.holder[position] == Some(rank) {
                self.holder[position] = None;
                self.held[rank] -= self.work[position];
            }
        }
        let mut answers = Vec::new();
        while self.waiting[rank] > 0 && (!self.has_more() || self.may_deal(rank)) {
            self.waiting[rank] -= 1;
            answers.push(match self.has_more() {
                true => Deal::Item(self.deal(rank)),
                false => Deal::NoMore,
            });
        }
        answers
    }
}

/// The deals of a job's opening, made alike by every rank before the start handshake (each
/// holds the same plan): rank 0's first item when it renders (`master_renders`), then one
/// request of each worker in rank order. Each rank starts its opening item at once, without a
/// message (the handshake and the first messages take a few round trips, 1-2 ms); rank 0
/// goes on with the dealer returned, which has them dealt. A worker's opening is
/// [`Deal::NoMore`] when there are fewer items than ranks.
pub(crate) fn opening(
    items: &[WorkItem],
    ranks: usize,
    master_renders: bool,
) -> (Dealer, Vec<Option<Deal>>) {
    let rendering = if master_renders {
        ranks
    } else {
        ranks.saturating_sub(1)
    };
    let mut dealer = Dealer::new(items, ranks).with_rendering_ranks(rendering);
    let mut first = vec![None; ranks.max(1)];
    if master_renders && dealer.may_deal(0) {
        first[0] = Some(Deal::Item(dealer.deal(0)));
    }
    for (rank, deal) in first.iter_mut().enumerate().skip(1) {
        *deal = dealer.request(rank);
    }
    (dealer, first)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn groups(sizes: &[usize]) -> Vec<WorkItem> {
        let mut next_leaf = 0;
        sizes
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                let leaves = (next_leaf..next_leaf + n as u32).collect();
                next_leaf += n as u32;
                WorkItem::Leaves {
                    id: 100 + i as u32,
                    order: i as u32,
                    leaves,
                }
            })
            .collect()
    }

    #[test]
    fn leaf_groups_go_one_lane_per_rank_and_a_rank_done_takes_the_back_half_of_the_most_left() {
        // Two lanes of 20 leaves each: positions 0..4 and 4..8.
        let items = groups(&[8, 4, 4, 4, 8, 4, 4, 4]);
        let mut d = Dealer::new(&items, 2);
        assert_eq!(d.deal(0), 0);
        assert_eq!(d.request(1), Some(Deal::Item(4)));
        assert_eq!(d.returned(1, 104), vec![]);
        // Each rank goes on with its own lane, front to back.
        assert_eq!(d.deal(0), 1);
        assert_eq!(d.request(1), Some(Deal::Item(5)));
        assert_eq!(d.deal(0), 2);
        assert_eq!(d.deal(0), 3);
        // Rank 0's lane is dealt out; 6 and 7 (8 leaves) are left in rank 1's: rank 0 takes
        // the back half, item 7, and rank 1 keeps item 6, next to what it has.
        assert_eq!(d.deal(0), 7);
        assert_eq!(d.deal(1), 6);
        assert!(!d.has_more());
        assert_eq!(d.request(0), Some(Deal::NoMore));
    }

    #[test]
    fn a_long_lane_is_split_by_work_and_its_owner_keeps_its_next_item() {
        let items = groups(&[4, 30, 1, 1, 1, 1, 1, 1]);
        // One rank renders: one lane; a second rank (rank 0 serving only) steals.
        let mut d = Dealer::new(&items, 3).with_rendering_ranks(2);
        assert_eq!(d.deal(1), 0);
        // Rank 2's lane starts where half the work lies in front: item 2.
        assert_eq!(d.deal(2), 2);
        for p in 3..8 {
            assert_eq!(d.deal(2), p);
        }
        // Rank 2 is out; rank 1's lane has items 1 (30 leaves) left: one item, taken whole.
        assert_eq!(d.deal(2), 1);
        assert!(!d.has_more());
        // Four items of 1 and one of 30: half the work is never in front before the last
        // item, so the second lane is empty and its rank steals: the 30 first, then the back
        // half of 0..4 by work.
        let items = groups(&[1, 1, 1, 1, 30]);
        let mut d = Dealer::new(&items, 2);
        assert_eq!(d.deal(1), 4);
        assert_eq!(d.deal(1), 2);
        assert_eq!(d.deal(0), 0);
        assert_eq!(d.deal(0), 1);
        assert_eq!(d.deal(1), 3);
        assert!(!d.has_more());
    }

    #[test]
    fn a_rank_holding_more_than_is_left_waits_for_its_results() {
        // Lanes 0..2 (rank 0) and 2..4 (rank 1) of 54 leaves each.
        let items = groups(&[50, 4, 4, 50]);
        let mut d = Dealer::new(&items, 2);
        assert_eq!(d.request(1), Some(Deal::Item(2)));
        // 104 undealt >= 4 held: its look-ahead is granted.
        assert_eq!(d.request(1), Some(Deal::Item(3)));
        assert_eq!(d.deal(0), 0);
        // 4 left: rank 0 (holding 50) may not take it, and rank 1's request waits.
        assert!(d.has_more() && !d.may_deal(0));
        assert_eq!(d.request(1), None);
        assert_eq!(d.returned(1, 102), vec![], "still holds 50");
        assert!(d.dealt_out_waiting().is_empty(), "item 1 is still to deal");
        assert_eq!(d.returned(0, 100), vec![]);
        assert!(d.may_deal(0));
        assert_eq!(d.deal(0), 1);
        // Everything is dealt: rank 1's waiting request is told so at once.
        assert_eq!(d.dealt_out_waiting(), vec![(1, 1)]);
        assert!(d.dealt_out_waiting().is_empty());
        assert_eq!(d.returned(1, 103), vec![]);
        assert_eq!(d.request(1), Some(Deal::NoMore));
    }

    #[test]
    fn a_waiting_rank_is_dealt_once_it_holds_nothing() {
        // Tiles: one lane for all, work 1 each; three ranks.
        let items: Vec<WorkItem> = (0..4)
            .map(|i| WorkItem::Tile {
                id: 100 + i,
                x0: 0,
                y0: 0,
                x1: 1,
                y1: 1,
            })
            .collect();
        let mut d = Dealer::new(&items, 3);
        assert_eq!(d.request(2), Some(Deal::Item(0)));
        assert_eq!(d.request(2), Some(Deal::Item(1)), "3 left >= 1 x 2");
        // Holding 2 with 2 left and two other ranks: it waits.
        assert_eq!(d.request(2), None);
        assert_eq!(d.returned(2, 100), vec![Deal::Item(2)]);
        assert_eq!(d.deal(1), 3);
        assert!(!d.has_more());
        assert_eq!(d.returned(2, 101), vec![]);
        assert_eq!(d.request(2), Some(Deal::NoMore));
    }

    #[test]
    fn the_opening_gives_each_rendering_rank_the_front_of_its_lane() {
        let items = groups(&[40, 40, 40, 40, 40, 40]);
        let (mut d, first) = opening(&items, 3, true);
        assert_eq!(
            first,
            vec![
                Some(Deal::Item(0)),
                Some(Deal::Item(2)),
                Some(Deal::Item(4))
            ]
        );
        // The dealer goes on from there: each rank's next is the rest of its lane.
        assert_eq!(d.request(1), Some(Deal::Item(3)));
        // Without rank 0 rendering, the workers open with the fronts of two lanes.
        let (_, first) = opening(&items, 3, false);
        assert_eq!(first, vec![None, Some(Deal::Item(0)), Some(Deal::Item(3))]);
        // More ranks than items: the last worker's lane is empty and it takes the back of
        // the other's (one item: all of it), so nothing is left for a third.
        let (_, first) = opening(&items[..2], 4, false);
        assert_eq!(
            first,
            vec![
                None,
                Some(Deal::Item(0)),
                Some(Deal::Item(1)),
                Some(Deal::NoMore)
            ]
        );
    }

    #[test]
    fn a_rank_0_that_only_serves_is_not_counted_among_the_others() {
        // Rank 1 holds 40 with 60 left: two other rendering ranks would finish those first
        // (60 < 2 x 40), one other would not (60 >= 40).
        let items = groups(&[20, 20, 20, 20, 20, 20]);
        let mut all = Dealer::new(&items, 3);
        all.deal(1);
        all.deal(1);
        all.deal(0);
        assert!(!all.may_deal(1));
        let mut two = Dealer::new(&items, 3).with_rendering_ranks(2);
        two.deal(1);
        two.deal(1);
        two.deal(2);
        assert!(two.may_deal(1));
    }

    #[test]
    fn every_item_is_dealt_once_whatever_the_order_of_requests() {
        let items = groups(&[40, 30, 20, 10, 5, 5, 5, 4, 4, 3]);
        for ranks in 1..=4 {
            let mut d = Dealer::new(&items, ranks);
            let mut dealt = Vec::new();
            let mut held: Vec<Vec<usize>> = vec![Vec::new(); ranks];
            let mut done = vec![false; ranks];
            let mut step = 0usize;
            // Each rank keeps two requests out; ranks return their oldest item in turn.
            let mut answers: Vec<Vec<Deal>> = vec![Vec::new(); ranks];
            for r in 0..ranks {
                for _ in 0..2 {
                    answers[r].extend(d.request(r));
                }
            }
            while done.iter().any(|d| !d) {
                step += 1;
                assert!(step < 1000, "no progress");
                let r = step % ranks;
                for a in answers[r].drain(..) {
                    match a {
                        Deal::Item(p) => {
                            dealt.push(p);
                            held[r].push(p);
                        }
                        Deal::NoMore => done[r] = true,
                    }
                }
                if !held[r].is_empty() {
                    let p = held[r].remove(0);
                    let mut due = d.returned(r, 100 + p as u32);
                    due.extend(d.request(r));
                    answers[r].extend(due);
                }
            }
            dealt.sort();
            assert_eq!(dealt, (0..items.len()).collect::<Vec<_>>(), "{ranks} ranks");
        }
    }
}
