//! `przsweep render` under an MPI launcher (`mpirun -n N`): every rank opens the volume and
//! renders work items of the cluster job (crates/cluster over MPI); rank 0 composites, writes
//! the image and --stats, and is the only rank that prints an `error:` line. With --orbit,
//! every rank loops over the frames (one job per frame) and rank 0 writes each frame.

#[path = "render_mpi_faults.rs"]
mod faults;

use super::render_orbit::{orbit_stats, FrameFiles};
use super::render_prepare::{
    background, frame_tables, prepare, render_options, Prepared, Strategy,
};
use super::render_report::{
    commit_outputs, common_stats, insert_peak_rss, peak_rss_bytes, rayon_threads,
};
use crate::args::RenderArgs;
use przsweep_cluster::{
    load_balance, plan_job, run_job_with, JobOutput, Message, MpiTransport, RankStats,
    SweepRenderer, Transport, DEFAULT_STALL_LIMIT,
};
use przsweep_octree::{Error, Result};
use przsweep_sweep::camera::View;
use przsweep_sweep::image_out::Image;
use przsweep_sweep::render::{plan_leaves_with, LeafPlanning, LeafTable, TfTables};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Tile edge of a work item under MPI when --tile-size is not given.
const MPI_TILE_SIZE: u32 = 128;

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
    if let Some(frames) = p.orbit {
        return render_orbit(a, &transport, &p, threads, frames, &faults);
    }
    faults::trace(rank, "prepared");
    let prepared = frame_tables(&p, &render_options(a, &p));
    faults::trace(rank, "tables_made");
    let frame = match run_frame(
        &transport,
        &p,
        &p.view,
        (&prepared.0, &prepared.1),
        threads,
        &faults,
    ) {
        Ok(Some(frame)) => frame,
        // A worker: rank 0 has the image (or the error) now.
        Ok(None) => return Ok(()),
        Err(line) => {
            eprintln!("error: {line}");
            abort_job(&transport);
        }
    };
    let seconds = p.opened.elapsed().as_secs_f64();
    let written = write_outputs(
        a,
        &p,
        &frame.out,
        seconds,
        threads,
        (frame.skipped_empty, frame.clipped),
        frame.work_items,
    );
    faults::trace(rank, "written");
    if let Err(e) = written {
        eprintln!("error: rank 0: {e}");
        // Every worker has finished the job: end MPI normally, then fail.
        drop(p);
        drop(transport);
        std::process::exit(1);
    }
    Ok(())
}

/// What rank 0 gets from one frame's job.
struct FrameOutput {
    /// The composited image and the ranks' statistics.
    out: JobOutput,
    /// Leaves skipped because the transfer function is zero on them.
    skipped_empty: u64,
    /// Leaves skipped because they lie outside the clip region.
    clipped: u64,
    /// The job's work items.
    work_items: usize,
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

/// Renders `view` as one cluster job on every rank: rank 0 gets the image (`Some`), the
/// workers `None`. On a failure rank 0 gets the error line to print before it ends the job
/// (`Err`); a worker that fails reports to rank 0 and never returns.
fn run_frame(
    transport: &MpiTransport,
    p: &Prepared,
    view: &View,
    (table, tables): (&LeafTable, &Arc<TfTables>),
    threads: usize,
    faults: &Faults,
) -> std::result::Result<Option<FrameOutput>, String> {
    let rank = transport.rank();
    faults::trace(rank, "frame_start");
    let clip = p.clip_region();
    let LeafPlanning {
        plans,
        skipped_empty,
        clipped,
    } = plan_leaves_with(p.source.as_ref(), view, table);
    faults::trace(rank, "planned");
    let mut job = job_plan(view, &p.strategy, &plans);
    job.stall_limit = Some(faults.stall_limit);
    job.mode = p.scene.mode;
    let renderer = match SweepRenderer::new(
        p.source.as_ref(),
        view,
        &p.tf,
        p.scene.integrator,
        plans,
        threads,
    ) {
        Ok(r) => r
            .with_shading(p.scene.shading)
            .with_engine(p.scene.engine)
            .with_mode(p.scene.mode)
            .with_clip(clip.clone())
            .with_tf_tables(tables.clone()),
        Err(e) if rank == 0 => return Err(format!("rank 0: {e}")),
        Err(e) => fail_setup(transport, &e),
    };
    faults::trace(rank, "renderer_ready");
    let faulty = faults::FaultyRenderer::new(&renderer, faults.fault, rank);
    // Rank 0's own render thread stuck past the stall limit cannot be joined: print the
    // error and end the job from inside.
    let abandon = |cause: &przsweep_cluster::JobError| {
        eprintln!("error: {cause}");
        abort_job(transport);
    };
    let outcome = run_job_with(transport, &faulty, &job, &abandon);
    faults::trace(rank, "job_end");
    match outcome {
        Ok(Some(mut out)) => {
            // A per-ray statistic gets its colour once, on the finished image.
            renderer.finish(&mut out.rgba);
            Ok(Some(FrameOutput {
                out,
                skipped_empty,
                clipped,
                work_items: job.items.len(),
            }))
        }
        Ok(None) => Ok(None),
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
    threads: usize,
    frames: u32,
    faults: &Faults,
) -> Result<()> {
    let rank = transport.rank();
    let mut files = FrameFiles::new(a, frames);
    let mut records = Vec::new();
    let mut write_seconds = 0.0;
    let bar = przsweep_octree::progress::bar(u64::from(frames), "orbit", rank == 0 && !a.quiet);
    // The leaves the settings leave out and the transfer function's tables are made once
    // for all frames.
    let prepared = frame_tables(p, &render_options(a, p));
    for f in 0..frames {
        let view = p.frame_view(f);
        let start = Instant::now();
        let frame = match run_frame(
            transport,
            p,
            &view,
            (&prepared.0, &prepared.1),
            threads,
            faults,
        ) {
            Ok(Some(frame)) => frame,
            Ok(None) => continue,
            Err(line) => {
                eprintln!("error: {line}");
                // No frame stays behind.
                drop(files);
                abort_job(transport);
            }
        };
        let out = &frame.out;
        let c = &out.counters;
        let record = serde_json::json!({
            "frame": f,
            "seconds": start.elapsed().as_secs_f64(),
            "leaves_loaded": c.leaves_loaded,
            "bytes_read": c.bytes_read,
            "faces_projected": c.faces_projected,
            "crossings": c.crossings,
            "segments": c.segments,
            "gradient_evaluations": c.gradient_evaluations,
            "leaves_skipped_empty": frame.skipped_empty,
            "leaves_clipped": frame.clipped,
            "bytes_sent": out.bytes_sent(),
            "load_balance": load_balance(&out.ranks),
            "work_items": frame.work_items,
        });
        records.push(record.as_object().cloned().unwrap_or_default());
        let writing = Instant::now();
        let (image, png) = super::render_look::finish_image(a, p, job_image(out));
        if let Err(e) = files.write(f, &image, background(&p.scene), png) {
            eprintln!("error: rank 0: {e}");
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
        let mut json = common_stats(a, p, transport.size(), threads);
        json.extend(orbit_stats(records, seconds, write_seconds));
        json.extend(strategy_stats(&p.strategy));
        insert_peak_rss(&mut json, peak_rss);
        json
    });
    if let Err(e) = files.commit(a, stats) {
        eprintln!("error: rank 0: {e}");
        // Every worker has finished its last job: fail without aborting MPI.
        std::process::exit(1);
    }
    Ok(())
}

/// The composited image of a job, clamped into [0, 1].
fn job_image(out: &JobOutput) -> Image {
    Image {
        width: out.width,
        height: out.height,
        pixels: out
            .rgba
            .iter()
            .map(|c| c.map(|v| v.clamp(0.0, 1.0)))
            .collect(),
    }
}

/// The --stats keys of the work split under MPI.
fn strategy_stats(s: &Strategy) -> serde_json::Map<String, serde_json::Value> {
    let json = serde_json::json!({
        "assignment": format!("{:?}", s.assignment).to_lowercase(),
        "compositing": match s.compositing {
            przsweep_cluster::Compositing::Gather => "gather",
            przsweep_cluster::Compositing::DirectSend => "direct-send",
        },
        "tile_size": s.tile_size.unwrap_or(MPI_TILE_SIZE),
        "group_size": s.group_size,
    });
    json.as_object().cloned().unwrap_or_default()
}

/// The job's work items for the resolved flags.
fn job_plan(
    view: &View,
    s: &Strategy,
    plans: &[przsweep_sweep::render::LeafPlan],
) -> przsweep_cluster::JobPlan {
    plan_job(
        view.width,
        view.height,
        plans,
        s.schedule,
        s.tile_size.unwrap_or(MPI_TILE_SIZE),
        s.group_size,
        s.assignment,
        s.compositing,
    )
}

/// How long rank 0 waits after printing its error line before MPI_Abort: the launcher
/// forwards a rank's stderr through a pipe, and an abort that tears the job down at once
/// could lose the line (seen: an empty stderr from a failed `mpirun -n 3`).
const REPORT_GRACE: Duration = Duration::from_millis(500);

/// Ends the whole job with exit status 1 after this rank's error line has had time to reach
/// the launcher.
fn abort_job(transport: &MpiTransport) -> ! {
    use std::io::Write as _;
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
        eprintln!("error: rank 0: {e}");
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
fn write_outputs(
    a: &RenderArgs,
    p: &Prepared,
    out: &JobOutput,
    seconds: f64,
    threads: usize,
    (skipped_empty, clipped): (u64, u64),
    work_items: usize,
) -> Result<()> {
    // Rank 0's own peak (the ranks' stats do not carry theirs), before the image writer's.
    let peak_rss = peak_rss_bytes();
    let image = job_image(out);
    if a.stats.is_none() {
        let (image, png) = super::render_look::finish_image(a, p, image);
        return commit_outputs(a, &image, background(&p.scene), png, None);
    }
    let mut json = common_stats(a, p, out.ranks.len(), threads);
    let per_rank: Vec<serde_json::Value> = out.ranks.iter().map(rank_json).collect();
    json.extend(
        serde_json::json!({
            "seconds": seconds,
            "leaves_loaded": out.counters.leaves_loaded,
            "bytes_read": out.counters.bytes_read,
            "faces_projected": out.counters.faces_projected,
            "crossings": out.counters.crossings,
            "segments": out.counters.segments,
            "gradient_evaluations": out.counters.gradient_evaluations,
            "leaves_skipped_empty": skipped_empty,
            "leaves_clipped": clipped,
            "bytes_sent": out.bytes_sent(),
            "load_balance": load_balance(&out.ranks),
            "per_rank": per_rank,
            "work_items": work_items,
        })
        .as_object()
        .cloned()
        .unwrap_or_default(),
    );
    json.extend(strategy_stats(&p.strategy));
    insert_peak_rss(&mut json, peak_rss);
    let (image, png) = super::render_look::finish_image(a, p, image);
    commit_outputs(a, &image, background(&p.scene), png, Some(json))
}

/// One rank's line of the --stats `per_rank` list.
fn rank_json(r: &RankStats) -> serde_json::Value {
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
