//! The cluster job under MPI, measured: every combination of schedule (tiles, leaves),
//! compositing (gather, direct-send), assignment (static, dynamic) and, with several ranks,
//! master rendering (off, on), on one view of one volume; rank 0 prints a markdown table.
//! With one rank it can also write the per-item render seconds and result sizes that
//! `examples/scale_model.rs` takes as input (`--items-json`).
//!
//! Run (see scripts/bench-cluster):
//! `mpirun -n 2 target/release/examples/mpi_bench [--store ml128.przs] [--size 512]
//!  [--leaf 32] [--threads 1] [--repeats 3] [--md out.md] [--items-json items.json]`
//! Without `--store` every rank generates Marschner–Lobb 128^3 (u8) in memory.

#[path = "scale_model/items_file.rs"]
mod items_file;

use items_file::{ItemSet, ItemTiming, ItemsFile};
use przsweep_cluster::{
    load_balance, plan_job, run_job, Assignment, Compositing, Grouping, ItemResult, JobPlan,
    Message, MpiTransport, Schedule, SweepRenderer, Transport, WorkRenderer,
};
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::generate::{Generator, Synthetic};
use przsweep_octree::store::{OpenOptions, Store};
use przsweep_octree::DType;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::integrate::over;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::plan_leaves;
use przsweep_sweep::scene::default_transfer_for_range;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// Tile edge of a tile item (the CLI's MPI default).
const TILE: u32 = 128;
/// Leaves per leaf item of the per-item timings for the scale model (`--items-json`; the
/// table's jobs group leaves as the CLI does by default, guided for the rank count).
const GROUP: usize = 4;

/// Command-line flags.
struct Flags {
    store: Option<PathBuf>,
    size: u32,
    leaf: usize,
    threads: usize,
    repeats: usize,
    md: Option<PathBuf>,
    items_json: Option<PathBuf>,
}

fn flags() -> Result<Flags, String> {
    let mut f = Flags {
        store: None,
        size: 512,
        leaf: 32,
        threads: 1,
        repeats: 3,
        md: None,
        items_json: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or(format!("{flag} needs a value"));
        let number = |v: String| {
            v.parse::<usize>()
                .map_err(|_| format!("{flag}: {v:?} is not a number"))
        };
        match flag.as_str() {
            "--store" => f.store = Some(value()?.into()),
            "--size" => f.size = number(value()?)? as u32,
            "--leaf" => f.leaf = number(value()?)?,
            "--threads" => f.threads = number(value()?)?,
            "--repeats" => f.repeats = number(value()?)?.max(1),
            "--md" => f.md = Some(value()?.into()),
            "--items-json" => f.items_json = Some(value()?.into()),
            other => return Err(format!("unknown flag {other}")),
        }
    }
    Ok(f)
}

fn open_source(f: &Flags) -> Result<Box<dyn BrickSource>, String> {
    match &f.store {
        Some(path) => Store::open(path, &OpenOptions::default())
            .map(|s| Box::new(s) as Box<dyn BrickSource>)
            .map_err(|e| e.to_string()),
        None => {
            let mut g = Generator::new(Synthetic::MarschnerLobb, [128; 3], DType::U8)
                .map_err(|e| e.to_string())?;
            InCoreVolume::from_source(&mut g, f.leaf)
                .map(|v| Box::new(v) as Box<dyn BrickSource>)
                .map_err(|e| e.to_string())
        }
    }
}

/// The flag spelling of a schedule, compositing or assignment (`direct-send`, not `directsend`).
fn name<T: std::fmt::Debug>(x: T) -> String {
    let debug = format!("{x:?}");
    if debug == "DirectSend" {
        return "direct-send".into();
    }
    debug.to_lowercase()
}

/// One item of a per-item timing set, as JSON.
fn item_timing(id: u32, seconds: f64, r: &ItemResult, bytes: usize) -> ItemTiming {
    ItemTiming {
        id,
        seconds,
        x0: r.x0,
        y0: r.y0,
        width: r.width,
        height: r.height,
        result_bytes: bytes as u64,
        leaves_loaded: r.counters.leaves_loaded,
    }
}

/// Renders every item of `plan` alone and times it; also times compositing every result into
/// a whole image with `over`.
fn item_set(renderer: &SweepRenderer, plan: &JobPlan, label: &str) -> Result<ItemSet, String> {
    let (w, h) = (plan.width as usize, plan.height as usize);
    let mut image = vec![[0.0f32; 4]; w * h];
    let (mut composite_seconds, mut pixels) = (0.0, 0u64);
    let mut items = Vec::new();
    for item in &plan.items {
        let start = Instant::now();
        let r = renderer.render(item)?;
        let seconds = start.elapsed().as_secs_f64();
        let bytes = Message::Result {
            item_ids: vec![item.id()],
            result: r.clone(),
        }
        .encode()
        .len();
        items.push(item_timing(item.id(), seconds, &r, bytes));
        let start = Instant::now();
        for row in 0..r.height as usize {
            let at = (r.y0 as usize + row) * w + r.x0 as usize;
            let src = &r.rgba[row * r.width as usize..(row + 1) * r.width as usize];
            for (d, s) in image[at..at + src.len()].iter_mut().zip(src) {
                over(d, *s);
            }
        }
        composite_seconds += start.elapsed().as_secs_f64();
        pixels += u64::from(r.width) * u64::from(r.height);
    }
    let empty_piece = Message::Piece {
        item_ids: vec![0],
        pixels: Default::default(),
    }
    .encode()
    .len();
    Ok(ItemSet {
        label: label.to_string(),
        schedule: name(plan.schedule),
        width: plan.width,
        height: plan.height,
        composite_seconds_per_pixel: composite_seconds / pixels.max(1) as f64,
        message_overhead_bytes: empty_piece as u64,
        items,
    })
}

fn run() -> Result<(), String> {
    let f = flags()?;
    let transport = MpiTransport::initialize().map_err(|e| e.to_string())?;
    let (rank, size) = (transport.rank(), transport.size());
    let source = open_source(&f)?;
    let info = source.info().clone();
    let camera = Camera {
        size: [f.size, f.size],
        rotate: [20.0, 35.0, 10.0],
        zoom: 1.0,
    };
    let view = View::new(&camera, info.dims, info.axes);
    let (lo, hi) = source.node_range(0);
    let tf = default_transfer_for_range(lo as f64, hi as f64);
    let (plans, _) = plan_leaves(source.as_ref(), &view, &tf);
    let n_leaves = plans.len();
    let renderer = SweepRenderer::new(
        source.as_ref(),
        &view,
        &tf,
        IntegratorKind::default(),
        plans.clone(),
        f.threads,
    )
    .map_err(|e| e.to_string())?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "{size} MPI rank(s), {}x{} of {:?} ({n_leaves} non-empty leaves), tile {TILE} px, \
         guided leaf groups (the CLI's default), {} thread(s) per rank; time = median of {} \
         on rank 0.\n",
        f.size, f.size, info.dims, f.threads, f.repeats
    );
    let _ = writeln!(
        md,
        "| schedule | compositing | assignment | master renders | ranks | time (s) | bytes moved | leaves loaded | load balance |"
    );
    let _ = writeln!(md, "|---|---|---|---|---:|---:|---:|---:|---:|");
    let masters: &[bool] = if size > 1 { &[false, true] } else { &[true] };
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        for compositing in [Compositing::Gather, Compositing::DirectSend] {
            for assignment in [Assignment::Static, Assignment::Dynamic] {
                for &master_renders in masters {
                    let mut plan = plan_job(
                        f.size,
                        f.size,
                        &plans,
                        schedule,
                        TILE,
                        Grouping::Guided { ranks: size },
                        assignment,
                        compositing,
                    );
                    plan.master_renders = master_renders;
                    let mut times = Vec::new();
                    let mut last = None;
                    // One warm-up run (page cache, thread start-up), then the timed ones.
                    for repeat in 0..=f.repeats {
                        let start = Instant::now();
                        let out =
                            run_job(&transport, &renderer, &plan).map_err(|e| e.to_string())?;
                        if repeat > 0 {
                            times.push(start.elapsed().as_secs_f64());
                        }
                        last = out;
                    }
                    let Some(out) = last else { continue };
                    times.sort_by(f64::total_cmp);
                    let _ = writeln!(
                        md,
                        "| {} | {} | {} | {} | {size} | {:.3} | {} | {} | {:.2} |",
                        name(schedule),
                        name(compositing),
                        name(assignment),
                        if master_renders || size == 1 {
                            "on"
                        } else {
                            "off"
                        },
                        times[times.len() / 2],
                        out.bytes_sent(),
                        out.counters.leaves_loaded,
                        load_balance(&out.ranks)
                    );
                }
            }
        }
    }
    if rank != 0 {
        return Ok(());
    }
    println!("{md}");
    if let Some(path) = &f.md {
        std::fs::write(path, &md).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(path) = &f.items_json {
        if size > 1 {
            eprintln!("--items-json is written only with one rank; skipped");
            return Ok(());
        }
        let plan = |schedule, tile, group| {
            plan_job(
                f.size,
                f.size,
                &plans,
                schedule,
                tile,
                Grouping::Fixed(group),
                Assignment::Dynamic,
                Compositing::Gather,
            )
        };
        let sets = vec![
            item_set(
                &renderer,
                &plan(Schedule::Tiles, TILE, GROUP),
                "tiles 128 px",
            )?,
            item_set(&renderer, &plan(Schedule::Tiles, 32, GROUP), "tiles 32 px")?,
            item_set(&renderer, &plan(Schedule::Leaves, TILE, GROUP), "leaves x4")?,
            item_set(&renderer, &plan(Schedule::Leaves, TILE, 1), "leaves x1")?,
        ];
        let file = ItemsFile {
            volume: format!("{:?} leaf {}", info.dims, f.leaf),
            sets,
        };
        let json = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
        std::fs::write(path, json + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
