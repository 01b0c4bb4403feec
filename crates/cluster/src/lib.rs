//! The master/worker job of przsweep: work items (tiles or leaf groups) are dealt to ranks,
//! rendered by a [`WorkRenderer`], and composited into one image on rank 0, over in-process
//! threads ([`run_in_process`]) or MPI (feature `mpi`, [`MpiTransport`]).
//!
//! [`RenderJob`] is one render as such a job: the render's settings, the work split and the
//! ranks in, the finished image and its statistics out (one rank is the single-process
//! render).
//!
//! Rank 0 is the master: it deals out work (dynamic assignment), composites, and returns the
//! image; it also renders items between messages unless `JobPlan::master_renders` is off.
//! Ranks 1.. are workers.

#![warn(missing_docs)]

mod composite;
mod deal;
mod error;
mod framing;
mod master;
#[cfg(feature = "mpi")]
mod mpi;
mod peak_rss;
mod pixel_bytes;
mod protocol;
mod render_job;
mod result_wire;
mod run;
mod schedule;
mod sweep_job;
mod threads;
mod transport;
mod watchdog;
mod whole_image;
mod work_split;
mod worker;

#[cfg(test)]
mod job_tests;
#[cfg(test)]
mod test_scene;

pub use error::{JobError, TransportError};
pub use framing::{HEADER_BYTES, PROTOCOL_VERSION};
#[cfg(feature = "mpi")]
pub use mpi::MpiTransport;
pub use peak_rss::peak_rss_bytes;
pub use protocol::{
    load_balance, Counters, DecodeError, ItemResult, Message, PixelRect, RankStats, WorkItem,
};
pub use render_job::{
    JobHooks, JobReport, NoHooks, RenderJob, RenderJobError, RenderResult, Strategy,
    CLUSTER_TILE_SIZE,
};
pub use run::RunImage;
pub use schedule::{
    heartbeat_interval, Assignment, Compositing, JobPlan, Schedule, DEFAULT_STALL_LIMIT,
    HEARTBEAT_MAX, STALL_FACTOR,
};
pub use sweep_job::{plan_job, SweepRenderer, SUB_TILE};
pub use threads::{run_in_process, ThreadTransport};
pub use transport::{Envelope, Received, Transport};
pub use work_split::{
    group_sizes, lane_starts, lanes_by_work, tile_cost, tiles_by_cost, Grouping, GUIDED_MAX,
    GUIDED_MIN, GUIDED_SHARES, LANE_ITEMS,
};

use schedule::Layout;
use std::time::Duration;
use transport::CountingTransport;

/// How long a waiting rank sleeps in one receive before looking at its state again.
pub(crate) const POLL: Duration = Duration::from_millis(100);

/// What a rank does with a work item; implemented by the renderer.
pub trait WorkRenderer: Sync {
    /// Renders one work item (a tile or a group of leaves) into a result payload.
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String>;

    /// Renders the leaf group `item` into `run` behind what it holds (the groups just in front
    /// of it, rendered by this rank), and returns its counters. By default the group is
    /// rendered alone ([`WorkRenderer::render`]) and its pixels combined in; a renderer that
    /// can go on with the rays where they stopped does so instead.
    fn render_behind(&self, item: &WorkItem, run: &mut RunImage) -> Result<Counters, String> {
        run.combine_behind(&self.render(item)?)
    }
}

/// The finished job, on rank 0.
#[derive(Clone, Debug, PartialEq)]
pub struct JobOutput {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Row-major premultiplied RGBA of the whole image, `width * height` entries.
    pub rgba: Vec<[f32; 4]>,
    /// The renderer's counters summed over all ranks.
    pub counters: Counters,
    /// What each rank did, indexed by rank.
    pub ranks: Vec<RankStats>,
}

impl JobOutput {
    /// Bytes sent by all ranks together.
    pub fn bytes_sent(&self) -> u64 {
        self.ranks.iter().map(|r| r.bytes_sent).sum()
    }
}

/// Runs this rank's part of the job described by `plan` (the same plan on every rank).
///
/// Returns `Ok(Some(output))` on rank 0 and `Ok(None)` on the other ranks. When any rank fails
/// (its renderer returns `Err` or panics, it is stuck, lost or exits early, or it sends
/// garbage), rank 0 stops the other ranks and returns the [`JobError`] naming that rank (its
/// text is `rank R: cause`); a failed worker reports to rank 0 and returns `Ok(None)`, so only
/// rank 0 needs to print the error. A worker returns `Err` only when it cannot reach rank 0. Under MPI, a caller whose rank 0 got `Err` may end the job with
/// [`Transport::abort`] after printing it.
///
/// Each job starts and ends with a handshake through rank 0, so consecutive jobs on one
/// transport never see each other's messages; after a failed job, do not reuse the transport.
pub fn run_job(
    transport: &dyn Transport,
    renderer: &dyn WorkRenderer,
    plan: &JobPlan,
) -> Result<Option<JobOutput>, JobError> {
    run_job_with(transport, renderer, plan, &|_| {})
}

/// [`run_job`], with `abandon` called on rank 0 when the job fails while rank 0's own render
/// thread is still inside an item: its own item ran past the stall limit (the error is then
/// [`JobError::Item`] naming rank 0 and the item), or another rank failed meanwhile.
///
/// That thread cannot be joined, so `abandon` gets the error after the workers were told to
/// stop, and should print it and end the process (under MPI: [`Transport::abort`]), or make the
/// item return. If it returns, `run_job_with` waits for the item and then returns the error.
pub fn run_job_with(
    transport: &dyn Transport,
    renderer: &dyn WorkRenderer,
    plan: &JobPlan,
    abandon: &dyn Fn(&JobError),
) -> Result<Option<JobOutput>, JobError> {
    let rank = transport.rank();
    let layout =
        Layout::new(plan, transport.size()).map_err(|message| JobError::Plan { rank, message })?;
    let mut cx = RankContext {
        transport: CountingTransport::new(transport),
        plan,
        layout: &layout,
        stats: RankStats {
            rank: rank as u32,
            ..RankStats::default()
        },
    };
    let outcome = if rank == 0 {
        master::run_master(&mut cx, renderer, abandon).map(Some)
    } else {
        worker::run_worker(&mut cx, renderer).map(|()| None)
    };
    // Nothing this rank sent may still be in flight when its job returns (the next job, or
    // the process's end, would find it; a worker's report of its failure is among them). A
    // failed job returns at once: its error is what counts, and a send to a lost peer would
    // only complete at the send limit.
    match outcome {
        Ok(output) => transport
            .flush()
            .map(|()| output)
            .map_err(|e| JobError::transport(rank, e)),
        Err(e) => Err(e),
    }
}

/// What one rank knows and accumulates during a job.
pub(crate) struct RankContext<'a> {
    /// The transport, counting what this rank sends.
    pub transport: CountingTransport<'a>,
    /// The job.
    pub plan: &'a JobPlan,
    /// What the plan implies for this number of ranks.
    pub layout: &'a Layout,
    /// This rank's statistics so far.
    pub stats: RankStats,
}

impl RankContext<'_> {
    /// Encodes and sends `message` to rank `to`.
    pub fn send(&self, to: usize, message: &Message) -> Result<(), TransportError> {
        self.transport.send(to, message.tag(), message.encode())
    }

    /// This rank's statistics including everything sent so far.
    pub fn final_stats(&self) -> RankStats {
        RankStats {
            bytes_sent: self.transport.bytes_sent(),
            messages_sent: self.transport.messages_sent(),
            ..self.stats
        }
    }
}
