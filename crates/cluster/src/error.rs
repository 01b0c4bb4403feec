//! Why a job failed: [`JobError`], the one error of [`crate::run_job`], naming the rank (and the
//! work item, where one is to blame); its text is the one `error:` line a caller prints. And
//! why a transport call failed: [`TransportError`].

/// A failed transport call.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TransportError {
    /// The destination is not a rank of the job.
    #[error("no rank {rank} among {size} ranks")]
    NoSuchRank {
        /// The rank asked for.
        rank: usize,
        /// How many ranks there are.
        size: usize,
    },
    /// The peer is gone: it exited, or a message to it was not received within the send limit.
    #[error("rank {rank} {message}")]
    PeerLost {
        /// The lost rank.
        rank: usize,
        /// How it was found lost ("has exited", ...).
        message: String,
    },
    /// Every other rank has exited.
    #[error("every other rank has exited")]
    Alone,
    /// The MPI library returned an error (or cannot carry the message).
    #[error("{call} failed: {message}")]
    Mpi {
        /// The call, with the peer where there is one.
        call: String,
        /// The library's text.
        message: String,
    },
}

/// A failed job. Every variant names the rank at fault; the text is `rank R: cause`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum JobError {
    /// The job plan does not hold for this number of ranks (every rank checks it).
    #[error("rank {rank}: invalid job plan: {message}")]
    Plan {
        /// The rank that found the plan invalid.
        rank: usize,
        /// What is wrong with the plan.
        message: String,
    },
    /// One work item failed on a rank: its renderer's error or panic, a result of the wrong
    /// shape, or the item ran past the stall limit.
    #[error("rank {rank}: {message}")]
    Item {
        /// The rank that rendered the item.
        rank: usize,
        /// The item's id.
        item: u32,
        /// The cause.
        message: String,
    },
    /// A rank is lost: it exited early, sent nothing past the stall limit, never joined the
    /// job, or did not receive a message sent to it.
    #[error("rank {rank}: {message}")]
    Lost {
        /// The lost rank.
        rank: usize,
        /// How it was found lost.
        message: String,
    },
    /// Any other failure of a rank: a malformed or unexpected message from it, or a failure it
    /// reported that is not about one item (a transport error, say).
    #[error("rank {rank}: {message}")]
    Failed {
        /// The rank at fault.
        rank: usize,
        /// The cause.
        message: String,
    },
}

impl JobError {
    /// The rank at fault.
    pub fn rank(&self) -> usize {
        match self {
            JobError::Plan { rank, .. }
            | JobError::Item { rank, .. }
            | JobError::Lost { rank, .. }
            | JobError::Failed { rank, .. } => *rank,
        }
    }

    /// The work item to blame, if one is.
    pub fn item(&self) -> Option<u32> {
        match self {
            JobError::Item { item, .. } => Some(*item),
            _ => None,
        }
    }

    /// A failure of `rank` reported with `item` (if any) to blame.
    pub(crate) fn reported(rank: usize, item: Option<u32>, message: String) -> JobError {
        match item {
            Some(item) => JobError::Item {
                rank,
                item,
                message,
            },
            None => JobError::Failed { rank, message },
        }
    }

    /// [`JobError::Failed`] of `rank` with the text of `cause`.
    pub(crate) fn failed(rank: usize, cause: impl std::fmt::Display) -> JobError {
        JobError::Failed {
            rank,
            message: cause.to_string(),
        }
    }

    /// The failure of `rank` whose transport call failed with `e`: the peer is named lost when
    /// `e` says it is, else `rank` failed.
    pub(crate) fn transport(rank: usize, e: TransportError) -> JobError {
        match e {
            TransportError::PeerLost { rank, message } => JobError::Lost { rank, message },
            other => JobError::failed(rank, other),
        }
    }

    /// [`JobError::Lost`] of `rank` with the text of `cause`.
    pub(crate) fn lost(rank: usize, cause: impl std::fmt::Display) -> JobError {
        JobError::Lost {
            rank,
            message: cause.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_text_names_the_rank_and_the_accessors_agree() {
        let e = JobError::reported(2, Some(7), "brick of item 7 is truncated".into());
        assert_eq!(e.to_string(), "rank 2: brick of item 7 is truncated");
        assert_eq!((e.rank(), e.item()), (2, Some(7)));
        let e = JobError::Plan {
            rank: 1,
            message: "image size 0x3 is empty".into(),
        };
        assert_eq!(
            e.to_string(),
            "rank 1: invalid job plan: image size 0x3 is empty"
        );
        assert_eq!((e.rank(), e.item()), (1, None));
        assert_eq!(JobError::lost(3, "exited").to_string(), "rank 3: exited");
        assert_eq!(
            JobError::reported(4, None, "x".into()),
            JobError::failed(4, "x")
        );
    }
}
