//! The watchdogs of a job: a rank inside one item for too long (stuck) and a worker that
//! rank 0 has not heard from for too long (lost or frozen), both against the plan's stall
//! limit.

use crate::schedule::{JobPlan, STALL_FACTOR};
use crate::JobError;
use std::time::{Duration, Instant};

/// The item on a render thread: its id and when it went there.
pub(crate) struct InHand {
    /// The item's id.
    pub id: u32,
    /// When the item went to the thread.
    pub since: Instant,
}

/// The cause that ends the job when the item in hand has run past the plan's stall limit
/// (and past [`STALL_FACTOR`] times the longest item of this rank so far); the same watchdog
/// on every rank, rank 0's own render thread included.
pub(crate) fn stuck(plan: &JobPlan, item: &InHand, longest: Duration) -> Option<String> {
    let limit = plan.stall_limit?.max(longest * STALL_FACTOR);
    let inside = item.since.elapsed();
    (inside > limit).then(|| {
        format!(
            "stuck inside work item {} for {:.1} s (the stall limit is {:.1} s); ending the job",
            item.id,
            inside.as_secs_f64(),
            limit.as_secs_f64()
        )
    })
}

/// The worker silent the longest, if its silence exceeds the plan's stall limit (and
/// [`STALL_FACTOR`] times the longest wait seen so far): the cause that ends the job.
pub(crate) fn stalled(
    plan: &JobPlan,
    heard: &[Instant],
    longest_gap: Duration,
    done: &[Option<crate::protocol::RankStats>],
) -> Option<JobError> {
    // Workers with work send rank 0 at least a heartbeat now and then (worker.rs), so silence
    // means a stuck or lost rank under every assignment and compositing.
    let floor = plan.stall_limit?;
    let limit = floor.max(longest_gap * STALL_FACTOR);
    let (rank, silent) = (1..heard.len())
        .filter(|&r| done.get(r).is_some_and(|d| d.is_none()))
        .map(|r| (r, heard[r].elapsed()))
        .max_by_key(|&(_, silent)| silent)?;
    (silent > limit)
        .then(|| {
            format!(
                "sent nothing for {:.1} s while it still had work, not even a heartbeat (the \
                 longest wait between two messages of a worker so far was {:.1} s): the rank \
                 is lost or frozen; ending the job",
                silent.as_secs_f64(),
                longest_gap.as_secs_f64()
            )
        })
        .map(|cause| JobError::lost(rank, cause))
}
