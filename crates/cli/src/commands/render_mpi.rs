//! `przsweep render` under an MPI launcher (`mpirun -n N`): every rank opens the volume and
//! renders work items of the cluster job (crates/cluster over MPI); rank 0 composites, writes
//! the image and --stats, and is the only rank that prints an `error:` line.

use super::render::{
    background, commit_outputs, common_stats, insert_peak_rss, peak_rss_bytes, prepare,
    rayon_threads, Prepared, Strategy,
};
use crate::args::RenderArgs;
use przsweep_cluster::{
    load_balance, plan_job, run_job, JobOutput, Message, MpiTransport, RankStats,
    Schedule as JobSchedule, SweepRenderer, Transport,
};
use przsweep_octree::{Error, Result};
use przsweep_sweep::image_out::Image;
use przsweep_sweep::render::{plan_leaves_in, LeafPlanning, RenderContext, Schedule};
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
    let clip = p.clip_region();
    let cx = RenderContext {
        source: p.source.as_ref(),
        view: &p.view,
        tf: &p.tf,
        integrator: p.scene.integrator,
        engine: p.scene.engine,
        shading: p.scene.shading.as_ref(),
        mode: p.scene.mode,
        clip: clip.as_ref(),
    };
    let LeafPlanning {
        plans,
        skipped_empty,
        clipped,
    } = plan_leaves_in(&cx);
    let mut job = job_plan(&p, &p.strategy, &plans);
    job.mode = p.scene.mode;
    let renderer = match SweepRenderer::new(
        p.source.as_ref(),
        &p.view,
        &p.tf,
        p.scene.integrator,
        plans,
        threads,
    ) {
        Ok(r) => r
            .with_shading(p.scene.shading)
            .with_engine(p.scene.engine)
            .with_mode(p.scene.mode)
            .with_clip(clip.clone()),
        Err(e) => fail_setup(&transport, &e),
    };
    let mut out = match run_job(&transport, &renderer, &job) {
        Ok(Some(out)) => out,
        // A worker: rank 0 has the image (or the error) now.
        Ok(None) => return Ok(()),
        Err(cause) => {
            // Rank 0 names the failing rank; a worker fails here only when rank 0 is gone.
            if rank == 0 {
                eprintln!("error: {cause}");
            }
            abort_job(&transport);
        }
    };
    renderer.finish(&mut out.rgba);
    let seconds = p.opened.elapsed().as_secs_f64();
    let written = write_outputs(
        a,
        &p,
        &out,
        seconds,
        threads,
        (skipped_empty, clipped),
        job.items.len(),
    );
    if let Err(e) = written {
        eprintln!("error: rank 0: {e}");
        // Every worker has finished the job: end MPI normally, then fail.
        drop(renderer);
        drop(p);
        drop(transport);
        std::process::exit(1);
    }
    Ok(())
}

/// The job's work items for the resolved flags.
fn job_plan(
    p: &Prepared,
    s: &Strategy,
    plans: &[przsweep_sweep::render::LeafPlan],
) -> przsweep_cluster::JobPlan {
    let schedule = match s.schedule {
        Schedule::Tiles => JobSchedule::Tiles,
        Schedule::Leaves => JobSchedule::Leaves,
    };
    plan_job(
        p.view.width,
        p.view.height,
        plans,
        schedule,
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
    let report = Message::Error(e.to_string());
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
    let image = Image {
        width: out.width,
        height: out.height,
        pixels: out
            .rgba
            .iter()
            .map(|c| c.map(|v| v.clamp(0.0, 1.0)))
            .collect(),
    };
    if a.stats.is_none() {
        let (image, png) = super::render_look::finish_image(a, p, image);
        return commit_outputs(a, &image, background(&p.scene), png, None);
    }
    let s = &p.strategy;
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
            "assignment": format!("{:?}", s.assignment).to_lowercase(),
            "compositing": match s.compositing {
                przsweep_cluster::Compositing::Gather => "gather",
                przsweep_cluster::Compositing::DirectSend => "direct-send",
            },
            "tile_size": s.tile_size.unwrap_or(MPI_TILE_SIZE),
            "group_size": s.group_size,
            "work_items": work_items,
        })
        .as_object()
        .cloned()
        .unwrap_or_default(),
    );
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
