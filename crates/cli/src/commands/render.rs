//! `przsweep render`: a store (out of core) or an input volume (read into memory) to an image.
//! The command parses and checks the flags, builds the render job (the cluster's
//! [`przsweep_cluster::RenderJob`]: one rank over the in-process transport here, every rank of
//! the launcher under MPI), runs it, and writes the image and the job's report.

use crate::args::RenderArgs;
use przsweep_cluster::{RenderJob, RenderJobError, RenderResult};
use przsweep_octree::{Error, Result};
use std::sync::atomic::AtomicU64;

use super::render_prepare::{background, prepare, render_job, render_options};
use super::render_report::{
    commit_outputs, common_stats, counter_stats, driver_stats, insert_peak_rss, with_bar,
};

/// Renders `a.volume` as the scene and flags say, and writes the image (and stats).
pub fn render(a: &RenderArgs) -> Result<()> {
    #[cfg(feature = "mpi")]
    if super::render_mpi::under_mpi_launcher() {
        return super::render_mpi::render(a);
    }
    let p = prepare(a)?;
    super::render_look::warn_if_empty(a, &p);
    let opts = render_options(a, &p);
    if let Some(frames) = p.orbit {
        return super::render_orbit::render_orbit(a, &p, &opts, frames);
    }
    let job = render_job(&p, &p.view, &opts).timed_from(p.opened);
    let counter = opts.progress.as_deref();
    let out = run_in_process(a, &job, counter, !a.quiet)?;
    let report = &out.report;
    let stats = a.stats.as_ref().map(|_| {
        let mut json = common_stats(a, &p, report.ranks(), report.threads);
        json.insert("seconds".into(), report.seconds.into());
        json.extend(counter_stats(report));
        json.extend(driver_stats(report));
        insert_peak_rss(&mut json, report.peak_rss_bytes);
        json
    });
    let (image, png) = super::render_look::finish_image(a, &p, out.image);
    commit_outputs(a, &image, background(&p.scene), png, stats)
}

/// Runs `job` as one rank in this process while a thread draws a bar from `counter` (tiles
/// or leaves done); no bar and no thread when `show` is false or stderr is not a terminal.
fn run_in_process(
    a: &RenderArgs,
    job: &RenderJob,
    counter: Option<&AtomicU64>,
    show: bool,
) -> Result<RenderResult> {
    let run = || job.run_in_process(1).map_err(|e| job_error(a, e));
    let Some(counter) = counter else {
        return run();
    };
    with_bar(job.work_units(), "render", counter, show, run)
}

/// The error of a failed job in this process: the render's own (which names its file), or
/// the job's naming the volume.
pub(super) fn job_error(a: &RenderArgs, e: RenderJobError) -> Error {
    match e {
        RenderJobError::Setup(e) | RenderJobError::Render(e) => e,
        RenderJobError::Job(e) => Error::new(&a.volume, e.to_string()),
    }
}
