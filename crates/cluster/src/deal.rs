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
use std::collections::HashMap;

/// The answer to a request: the plan position of the item to send, or that there is no more.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Deal {
    /// Send the item at this plan position.
    Item(usize),
    /// Every item has been dealt.
    NoMore,
}

/// The dealer of one job's items, in plan order, to `ranks` ranks.
pub(crate) struct Dealer {
    /// Each item's work, by plan position.
    work: Vec<u64>,
    /// Plan position of each item id.
    position_of: HashMap<u32, usize>,
    /// Which rank holds each dealt item not yet returned, by plan position.
    holder: Vec<Option<usize>>,
    /// The next plan position to deal.
    next: usize,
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
    /// A dealer of `items` (in plan order) to `ranks` ranks.
    pub fn new(items: &[WorkItem], ranks: usize) -> Self {
        let work: Vec<u64> = items.iter().map(work_of).collect();
        let total = work.iter().sum();
        Dealer {
            total,
            undealt: total,
            position_of: items.iter().enumerate().map(|(i, w)| (w.id(), i)).collect(),
            holder: vec![None; items.len()],
            work,
            next: 0,
            held: vec![0; ranks.max(1)],
            waiting: vec![0; ranks.max(1)],
            others: ranks.saturating_sub(1).max(1) as u64,
        }
    }

    /// The same dealer when only `rendering` of the ranks render (rank 0 may only serve).
    pub fn with_rendering_ranks(mut self, rendering: usize) -> Self {
        self.others = rendering.saturating_sub(1).max(1) as u64;
        self
    }

    /// Whether items are left to deal.
    pub fn has_more(&self) -> bool {
        self.next < self.work.len()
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

    /// Deals the next item to `rank` (call after [`Dealer::may_deal`] said yes): its position.
    pub fn deal(&mut self, rank: usize) -> usize {
        let position = self.next;
        self.next += 1;
        self.undealt -= self.work[position];
        self.held[rank] += self.work[position];
        self.holder[position] = Some(rank);
        position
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
    fn a_rank_holding_more_than_is_left_waits_for_its_results() {
        // Two ranks; rank 1 is dealt the two largest groups first.
        let items = groups(&[128, 96, 72, 54, 13, 10, 8, 6]);
        let mut d = Dealer::new(&items, 2);
        assert_eq!(d.request(1), Some(Deal::Item(0)));
        // 259 undealt >= 128 held: its look-ahead is granted.
        assert_eq!(d.request(1), Some(Deal::Item(1)));
        assert_eq!(d.deal(0), 2);
        assert!(d.may_deal(0));
        assert_eq!(d.deal(0), 3);
        assert_eq!(d.returned(1, 100), vec![]);
        // Rank 1 holds 96, 37 are left: it waits, rank 0 takes the rest.
        assert_eq!(d.request(1), None);
        assert_eq!(d.returned(0, 102), vec![]);
        // Rank 0 holds item 3 (54, more than the 37 left): it finishes that first.
        assert!(d.has_more() && !d.may_deal(0));
        assert_eq!(d.returned(0, 103), vec![]);
        while d.may_deal(0) {
            let p = d.deal(0);
            assert_eq!(d.returned(0, 100 + p as u32), vec![]);
        }
        assert!(!d.has_more());
        // Rank 1's waiting request is answered when its item comes back.
        assert_eq!(d.returned(1, 101), vec![Deal::NoMore]);
        assert_eq!(d.request(1), Some(Deal::NoMore));
    }

    #[test]
    fn a_waiting_rank_is_dealt_once_it_holds_nothing() {
        let items = groups(&[50, 4, 4]);
        let mut d = Dealer::new(&items, 3);
        assert_eq!(d.request(2), Some(Deal::Item(0)));
        // 8 undealt < 50 held x 2 other ranks.
        assert_eq!(d.request(2), None);
        assert_eq!(d.request(2), None);
        // Back with nothing in hand: one item each time it may.
        assert_eq!(d.returned(2, 100), vec![Deal::Item(1)]);
        // Holding 4 with 4 left and two others: it waits again.
        assert_eq!(d.returned(2, 101), vec![Deal::Item(2)]);
        assert!(!d.has_more());
        assert_eq!(d.returned(2, 102), vec![]);
        assert_eq!(d.request(2), Some(Deal::NoMore));
    }

    #[test]
    fn waiting_requests_are_told_no_more_once_everything_is_dealt() {
        let items = groups(&[20, 4]);
        let mut d = Dealer::new(&items, 2);
        assert_eq!(d.request(1), Some(Deal::Item(0)));
        assert_eq!(d.request(1), None);
        assert!(d.dealt_out_waiting().is_empty(), "item 1 is still to deal");
        assert_eq!(d.deal(0), 1);
        assert_eq!(d.dealt_out_waiting(), vec![(1, 1)]);
        assert!(d.dealt_out_waiting().is_empty());
        // Nothing waits any more when rank 1's item comes back.
        assert_eq!(d.returned(1, 100), vec![]);
    }

    #[test]
    fn the_opening_gives_rank_0_the_first_item_then_each_worker_one() {
        let items = groups(&[128, 96, 72, 54]);
        let (mut d, first) = opening(&items, 3, true);
        assert_eq!(
            first,
            vec![
                Some(Deal::Item(0)),
                Some(Deal::Item(1)),
                Some(Deal::Item(2))
            ]
        );
        // The dealer goes on from there: rank 1 holds 96, and 54 left for two other ranks
        // is less, so its next request waits until its item is back.
        assert_eq!(d.request(1), None);
        assert_eq!(d.returned(1, 101), vec![Deal::Item(3)]);
        // Without rank 0 rendering, the workers open with the first items.
        let (_, first) = opening(&items, 3, false);
        assert_eq!(first, vec![None, Some(Deal::Item(0)), Some(Deal::Item(1))]);
        // More ranks than items: the last worker opens with nothing.
        let (_, first) = opening(&items[..2], 3, true);
        assert_eq!(first[2], Some(Deal::NoMore));
    }

    #[test]
    fn a_rank_0_that_only_serves_is_not_counted_among_the_others() {
        // Three ranks; rank 1 holds 50 with 80 left: two other rendering ranks would finish
        // those first (80 < 2 x 50), one other would not (80 >= 50).
        let items = groups(&[50, 40, 40]);
        let mut all = Dealer::new(&items, 3);
        assert_eq!(all.request(1), Some(Deal::Item(0)));
        assert_eq!(all.request(1), None);
        let mut two = Dealer::new(&items, 3).with_rendering_ranks(2);
        assert_eq!(two.request(1), Some(Deal::Item(0)));
        assert_eq!(two.request(1), Some(Deal::Item(1)));
        // The opening counts the same way: without rank 0 rendering, rank 2 (holding 40, 40
        // left, one other) gets its look-ahead.
        let (mut d, first) = opening(&items, 3, false);
        assert_eq!(first, vec![None, Some(Deal::Item(0)), Some(Deal::Item(1))]);
        assert_eq!(d.request(2), Some(Deal::Item(2)));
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
