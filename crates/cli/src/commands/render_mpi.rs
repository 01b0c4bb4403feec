//! `przsweep render` under an MPI launcher (`mpirun -n N`): every rank opens the volume and
//! runs its part of the render job (`przsweep_cluster::RenderJob` over MPI, with this file's
//! fault hooks); rank 0 writes the image and the job's report as --stats, and is the only rank
//! that prints an `error:` line. With --orbit,
//! every rank loops over the frames (one job per frame) and rank 0 writes each frame.

#[path = "render_mpi_faults.rs"]
mod faults;

use super::render_orbit::{orbit_stats, FrameFiles};
use super::render_prepare::{
    background, frame_tables, prepare, render_job, render_options, Prepared,
};
use super::render_report::{
    commit_outputs, common_stats, counter_stats, insert_peak_rss, rayon_threads,
};
use crate::args::RenderArgs;
use crate::error_line::print_error;
use przsweep_cluster::{
    peak_rss_bytes, JobError, JobReport, Message, MpiTransport, RankStats, RenderJob,
    RenderJobError, RenderResult, Strategy, Transport, DEFAULT_STALL_LIMIT,
};
use przsweep_octree::{Error, Result};
use przsweep_sweep::render::RenderOptions;
use serde_json::{Map, Value};
use std::time::{Duration, Instant};

/// How long a rank whose setup failed waits for rank 0 to end the job before it exits.
const FAILED_RANK_WAIT: Duration = Duration::from_secs(30);

/// The environment variables an MPI launcher sets (MPICH's hydra: `PMI_RANK`, `PMI_SIZE`,
/// `MPI_LOCALNRANKS`; Open MPI: `OMPI_COMM_WORLD_SIZE`).
const LAUNCHER_VARS: [&str; 4] = [
    "PMI_RANK",
    "PMI_SIZE",
    "OMPI_COMM_WORLD_SIZE",
    "MPI_LOCALNRANKS",
];

/// True when this process was started by an MPI launcher.
pub fn under_mpi_launcher() -> bool {
    LAUNCHER_VARS.iter().any(|v| std::env::var_os(v).is_some())
}

/// Ranks on this node, from the launcher's environment (`MPI_LOCALNRANKS` for MPICH,
/// `OMPI_COMM_WORLD_LOCAL_SIZE` for Open MPI); 1 if neither says.
fn local_ranks() -> usize {
    ["MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or(1)
}

/// Renders as one rank of an MPI job; returns only on success or a failure to write outputs.
pub fn render(a: &RenderArgs) -> Result<()> {
    let transport = MpiTransport::initialize()
        .map_err(|e| Error::new(&a.volume, format!("cannot start MPI: {e}")))?;
    // MPI's transports may install their own SIGBUS and SIGTERM handlers: ours go back on top.
    przsweep_octree::cleanup::install_signal_handlers();
    let rank = transport.rank();
    faults::trace(rank, "mpi_ready");
    let p = match prepare(a) {
        Ok(p) => p,
        Err(e) => fail_setup(&transport, &e),
    };
    if rank == 0 {
        super::render_look::warn_if_empty(a, &p);
    }
    let threads = a
        .threads
        .unwrap_or_else(|| (rayon_threads() / local_ranks()).max(1));
    let faults = match Faults::from_env(rank) {
        Ok(faults) => faults,
        Err(e) => fail_setup(&transport, &Error::new("environment", e)),
    };
    // A send that a live rank has not received within the stall limit is to a lost rank.
    transport.set_send_limit(Some(faults.stall_limit));
    faults::trace(rank, "prepared");
    let opts = frame_options(a, &p, threads, rank);
    if let Some(frames) = p.orbit {
        return render_orbit(a, &transport, &p, &opts, frames, &faults);
    }
    let job = render_job(&p, &p.view, &opts)
        .with_stall_limit(Some(faults.stall_limit))
        .timed_from(p.opened);
    let out = match run_frame(&transport, &job, &faults) {
        Ok(Some(out)) => out,
        // A worker: rank 0 has the image (or the error) now.
        Ok(None) => return Ok(()),
        Err(line) => {
            print_error(&line);
            abort_job(&transport);
        }
    };
    let written = write_outputs(a, &p, out);
    faults::trace(rank, "written");
    if let Err(e) = written {
        print_error(format_args!("rank 0: {e}"));
        // Every worker has finished the job: end MPI normally, then fail.
        drop(p);
        drop(transport);
        std::process::exit(1);
    }
    Ok(())
}

/// The render options of every frame under MPI: `threads` per rank, no progress counter, and
/// the tables that every frame shares made once (the leaves the settings leave out, the
/// transfer function's tables); `rank` is for the `trace:` line.
fn frame_options(a: &RenderArgs, p: &Prepared, threads: usize, rank: usize) -> RenderOptions {
    let opts = render_options(a, p);
    let (leaf_table, tf_tables) = frame_tables(p, &opts);
    faults::trace(rank, "tables_made");
    RenderOptions {
        threads,
        progress: None,
        leaf_table: Some(leaf_table),
        tf_tables: Some(tf_tables),
        ..opts
    }
}

/// What the environment says about failures: the stall limit and the fault to inject.
struct Faults {
    /// The jobs' stall limit (`PRZSWEEP_STALL_SECONDS`, else the default).
    stall_limit: Duration,
    /// The fault this rank injects (`PRZSWEEP_FAULT`), if any.
    fault: Option<faults::Fault>,
}

impl Faults {
    /// Reads both variables for rank `rank`; `Err` names the bad one.
    fn from_env(rank: usize) -> std::result::Result<Faults, String> {
        Ok(Faults {
            stall_limit: faults::stall_limit_from_env()?.unwrap_or(DEFAULT_STALL_LIMIT),
            fault: faults::fault_from_env(rank)?,
        })
    }
}

/// Runs `job` on every rank: rank 0 gets the image (`Some`), the workers `None`. On a
/// failure rank 0 gets the error line to print before it ends the job (`Err`); a worker that
/// fails reports to rank 0 and never returns.
fn run_frame(
    transport: &MpiTransport,
    job: &RenderJob,
    faults: &Faults,
) -> std::result::Result<Option<RenderResult>, String> {
    let rank = transport.rank();
    let hooks = faults::FaultHooks::new(faults.fault, rank);
    // Rank 0's own render thread stuck past the stall limit cannot be joined: print the
    // error and end the job from inside.
    let abandon = |cause: &JobError| {
        print_error(cause);
        abort_job(transport);
    };
    match job.run_on(transport, &hooks, &abandon) {
        Ok(out) => Ok(out),
        Err(RenderJobError::Setup(e)) if rank == 0 => Err(format!("rank 0: {e}")),
        Err(RenderJobError::Setup(e)) => fail_setup(transport, &e),
        // Rank 0 names the failing rank.
        Err(cause) if rank == 0 => Err(cause.to_string()),
        // A worker fails here only when rank 0 is gone.
        Err(_) => abort_job(transport),
    }
}

/// `--orbit` under MPI: every rank renders every frame as one job; rank 0 writes each frame
/// to its temp file and commits them all (with --stats) after the last. A failure to write a
/// frame removes the frames written so far and ends the job.
fn render_orbit(
    a: &RenderArgs,
    transport: &MpiTransport,
    p: &Prepared,
    opts: &RenderOptions,
    frames: u32,
    faults: &Faults,
) -> Result<()> {
    let rank = transport.rank();
    let mut files = FrameFiles::new(a, frames);
    let mut records = Vec::new();
    let mut write_seconds = 0.0;
    let bar = przsweep_octree::progress::bar(u64::from(frames), "orbit", rank == 0 && !a.quiet);
    for f in 0..frames {
        let view = p.frame_view(f);
        let job = render_job(p, &view, opts).with_stall_limit(Some(faults.stall_limit));
        let out = match run_frame(transport, &job, faults) {
            Ok(Some(out)) => out,
            Ok(None) => continue,
            Err(line) => {
                print_error(&line);
                // No frame stays behind.
                drop(files);
                abort_job(transport);
            }
        };
        let report = &out.report;
        let mut record = serde_json::Map::new();
        record.insert("frame".into(), f.into());
        record.insert("seconds".into(), report.seconds.into());
        record.extend(counter_stats(report));
        record.extend(cluster_stats(report, false));
        records.push(record);
        let writing = Instant::now();
        let (image, png) = super::render_look::finish_image(a, p, out.image);
        if let Err(e) = files.write(f, &image, background(&p.scene), png) {
            print_error(format_args!("rank 0: {e}"));
            // The workers wait for the next frame: end them; no frame stays behind.
            drop(files);
            abort_job(transport);
        }
        write_seconds += writing.elapsed().as_secs_f64();
        bar.inc(1);
    }
    bar.finish_and_clear();
    if rank != 0 {
        return Ok(());
    }
    let seconds = p.opened.elapsed().as_secs_f64() - write_seconds;
    let peak_rss = peak_rss_bytes();
    let stats = a.stats.as_ref().map(|_| {
        let mut json = common_stats(a, p, transport.size(), opts.threads);
        json.extend(orbit_stats(records, seconds, write_seconds));
        let tile_size = p.strategy.tile_edge(transport.size());
        json.extend(strategy_stats(&p.strategy, tile_size));
        insert_peak_rss(&mut json, peak_rss);
        json
    });
    if let Err(e) = files.commit(a, stats) {
        print_error(format_args!("rank 0: {e}"));
        // Every worker has finished its last job: fail without aborting MPI.
        std::process::exit(1);
    }
    Ok(())
}

/// How long rank 0 waits after printing its error line before MPI_Abort: the launcher
/// forwards a rank's stderr through a pipe, and an abort that tears the job down at once
/// could lose the line (seen: an empty stderr from a failed `mpirun -n 3`).
const REPORT_GRACE: Duration = Duration::from_millis(500);

/// Ends the whole job with exit status 1 after this rank's error line has had time to reach
/// the launcher. This process's temp outputs (an orbit's frames written so far) are removed
/// first: the abort skips their `Drop`, and it can come from a path that still holds them
/// (rank 0's render thread inside an item when the job fails).
fn abort_job(transport: &MpiTransport) -> ! {
    use std::io::Write as _;
    przsweep_octree::cleanup::remove_registered_temps();
    let _ = std::io::stderr().flush();
    std::thread::sleep(REPORT_GRACE);
    transport.abort(1);
    std::process::exit(1);
}

/// Reports a failure before the job started and never returns: rank 0 prints it and aborts
/// the job; another rank tells rank 0 (which prints it and aborts) and waits to be ended.
fn fail_setup(transport: &MpiTransport, e: &Error) -> ! {
    let rank = transport.rank();
    if rank == 0 {
        print_error(format_args!("rank 0: {e}"));
        abort_job(transport);
    }
    let report = Message::Error {
        item: None,
        message: e.to_string(),
    };
    if transport.send(0, report.tag(), report.encode()).is_ok() {
        let deadline = Instant::now() + FAILED_RANK_WAIT;
        while Instant::now() < deadline {
            // Rank 0 answers the report with MPI_Abort, which ends this process.
            let _ = transport.recv_timeout(Duration::from_millis(100));
        }
    }
    std::process::exit(1);
}

/// Rank 0: writes the image and, if asked, the --stats JSON.
fn write_outputs(a: &RenderArgs, p: &Prepared, out: RenderResult) -> Result<()> {
    let report = &out.report;
    let stats = a.stats.as_ref().map(|_| {
        let mut json = common_stats(a, p, report.ranks(), report.threads);
        json.insert("seconds".into(), report.seconds.into());
        json.extend(counter_stats(report));
        json.extend(cluster_stats(report, true));
        json.extend(strategy_stats(&p.strategy, report.tile_size));
        // Rank 0's own peak (the ranks' stats do not carry theirs).
        insert_peak_rss(&mut json, report.peak_rss_bytes);
        json
    });
    let (image, png) = super::render_look::finish_image(a, p, out.image);
    commit_outputs(a, &image, background(&p.scene), png, stats)
}

/// The --stats keys of a job on several ranks beyond [`counter_stats`] (`per_rank` with
/// `with_ranks`; an orbit's frames leave it out).
pub(super) fn cluster_stats(r: &JobReport, with_ranks: bool) -> Map<String, Value> {
    let mut json = serde_json::json!({
        "bytes_sent": r.bytes_sent(),
        "load_balance": r.load_balance(),
        "work_items": r.work_items,
    })
    .as_object()
    .cloned()
    .unwrap_or_default();
    if with_ranks {
        let per_rank = r.per_rank.iter().map(rank_json).collect();
        json.insert("per_rank".into(), Value::Array(per_rank));
    }
    json
}

/// The --stats keys of the work split of a job on several ranks.
pub(super) fn strategy_stats(s: &Strategy, tile_size: u32) -> Map<String, Value> {
    let json = serde_json::json!({
        "assignment": s.assignment.name(),
        "compositing": s.compositing.name(),
        "tile_size": tile_size,
        "group_size": s.group_size.map_or(serde_json::json!("guided"), |n| serde_json::json!(n)),
    });
    json.as_object().cloned().unwrap_or_default()
}

/// One rank's line of the --stats `per_rank` list.
fn rank_json(r: &RankStats) -> Value {
    serde_json::json!({
        "rank": r.rank,
        "items_rendered": r.items_rendered,
        "busy_seconds": r.render_seconds,
        "composite_seconds": r.composite_seconds,
        "bytes_sent": r.bytes_sent,
        "messages_sent": r.messages_sent,
        "leaves_loaded": r.counters.leaves_loaded,
    })
}
