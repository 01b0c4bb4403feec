//! Leaf versus tile scheduling on the cluster job through the in-process transport (criterion):
//! 2 and 4 ranks (threads, one render thread each), leaf sizes 16 and 32, two volumes
//! (Marschner–Lobb 128^3 generated, the CT head `crates/octree/testdata/headsq/quarter.nhdr`),
//! 256x256, rotation (20, 35, 10), the default transfer function, dynamic assignment, gather.
//! Each rank has its own in-memory copy of the volume, so its leaf-load count is its own.
//!
//! After the criterion groups it prints a markdown table (volume, leaf size, schedule, ranks,
//! median time of 3 runs, bytes moved, leaves loaded, load balance = max over mean of the ranks'
//! render seconds; every rank renders, rank 0 included) and a master-renders off/on comparison,
//! and writes both to `target/cluster-bench.md`.
//!
//! Run: `cargo bench --bench cluster` (a few minutes on 2 cores).

use criterion::{Criterion, SamplingMode};
use przsweep_cluster::{
    load_balance, plan_job, run_in_process, run_job, Assignment, Compositing, Grouping, JobOutput,
    JobPlan, Schedule, SweepRenderer, Transport,
};
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::generate::{Generator, Synthetic};
use przsweep_octree::input::{open, InputOptions};
use przsweep_octree::DType;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{plan_leaves, LeafPlan};
use przsweep_sweep::scene::default_transfer_for_range;
use przsweep_sweep::transfer::TransferFunction;
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

/// Image edge in pixels.
const SIDE: u32 = 256;
/// Tile edge of a tile work item (the 256x256 image is 16 tiles).
const TILE: u32 = 64;
/// Leaves per leaf work item (the CLI's MPI default).
const GROUP: usize = 4;
/// Rank counts measured.
const RANKS: [usize; 2] = [2, 4];
/// Leaf edges measured.
const LEAF_SIZES: [usize; 2] = [16, 32];

/// One volume at one leaf size, with one copy per rank and the view's leaves.
struct Case {
    volume: &'static str,
    leaf: usize,
    copies: Vec<InCoreVolume>,
    view: View,
    tf: TransferFunction,
    plans: Vec<LeafPlan>,
}

impl Case {
    fn new(volume: &'static str, base: &InCoreVolume, leaf: usize) -> Case {
        let info = base.info().clone();
        let copies: Vec<InCoreVolume> = (0..*RANKS.iter().max().unwrap_or(&1))
            .map(|_| InCoreVolume::from_f32(info.clone(), base.samples().to_vec(), leaf))
            .collect::<Result<_, _>>()
            .expect("volume copies");
        let camera = Camera {
            size: [SIDE, SIDE],
            rotate: [20.0, 35.0, 10.0],
            zoom: 1.0,
        };
        let view = View::new(&camera, info.dims, info.axes);
        let (lo, hi) = copies[0].node_range(0);
        let tf = default_transfer_for_range(lo as f64, hi as f64);
        let (plans, _) = plan_leaves(&copies[0], &view, &tf);
        Case {
            volume,
            leaf,
            copies,
            view,
            tf,
            plans,
        }
    }

    fn plan(&self, schedule: Schedule, master_renders: bool) -> JobPlan {
        let mut plan = plan_job(
            SIDE,
            SIDE,
            &self.plans,
            schedule,
            TILE,
            Grouping::Fixed(GROUP),
            Assignment::Dynamic,
            Compositing::Gather,
        );
        plan.master_renders = master_renders;
        plan
    }

    /// Runs `plan` on `ranks` threads; rank 0's output.
    fn run(&self, plan: &JobPlan, ranks: usize) -> JobOutput {
        let results = run_in_process(ranks, |t| {
            let renderer = SweepRenderer::new(
                &self.copies[t.rank()],
                &self.view,
                &self.tf,
                IntegratorKind::default(),
                self.plans.clone(),
                1,
            )
            .expect("renderer");
            run_job(t, &renderer, plan)
        });
        let first = results.into_iter().next().expect("rank 0");
        first
            .expect("rank 0 ran")
            .expect("the job succeeded")
            .expect("rank 0 has the image")
    }
}

/// The two volumes at both leaf sizes.
fn cases() -> Vec<Case> {
    let mut ml = Generator::new(Synthetic::MarschnerLobb, [128; 3], DType::U8)
        .expect("Marschner-Lobb generator");
    let ml = InCoreVolume::from_source(&mut ml, 32).expect("ML volume");
    let head_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/octree/testdata/headsq/quarter.nhdr");
    let mut head = open(&head_path, &InputOptions::default()).expect("CT head");
    let head = InCoreVolume::from_source(head.as_mut(), 32).expect("CT head volume");
    let mut out = Vec::new();
    for leaf in LEAF_SIZES {
        out.push(Case::new("ML 128^3", &ml, leaf));
        out.push(Case::new("CT head 64x64x93", &head, leaf));
    }
    out
}

/// The median wall time of 3 runs and the last run's output.
fn timed(case: &Case, plan: &JobPlan, ranks: usize) -> (f64, JobOutput) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..3 {
        let start = Instant::now();
        last = Some(case.run(plan, ranks));
        times.push(start.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[1], last.expect("three runs"))
}

fn schedule_name(s: Schedule) -> &'static str {
    match s {
        Schedule::Tiles => "tiles",
        Schedule::Leaves => "leaves",
    }
}

fn bench(c: &mut Criterion, cases: &[Case]) {
    for case in cases {
        let name = format!("cluster_{}_leaf{}", case.volume, case.leaf)
            .replace([' ', '^'], "_")
            .to_lowercase();
        let mut group = c.benchmark_group(name);
        group.sample_size(10);
        group.sampling_mode(SamplingMode::Flat);
        group.warm_up_time(Duration::from_millis(500));
        group.measurement_time(Duration::from_secs(2));
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let plan = case.plan(schedule, true);
            for ranks in RANKS {
                let id = format!("{}_{ranks}ranks", schedule_name(schedule));
                group.bench_function(id, |b| b.iter(|| case.run(&plan, ranks)));
            }
        }
        group.finish();
    }
}

fn table(cases: &[Case]) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "In-process transport, {SIDE}x{SIDE}, dynamic assignment, gather, tile {TILE} px, \
         {GROUP} leaves per item, 1 thread per rank, rank 0 renders too; time = median of 3.\n"
    );
    let _ = writeln!(
        md,
        "| volume | leaf size | schedule | ranks | time (s) | bytes moved | leaves loaded | load balance |"
    );
    let _ = writeln!(md, "|---|---:|---|---:|---:|---:|---:|---:|");
    for case in cases {
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let plan = case.plan(schedule, true);
            for ranks in RANKS {
                let (t, out) = timed(case, &plan, ranks);
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {ranks} | {t:.3} | {} | {} ({} non-empty) | {:.2} |",
                    case.volume,
                    case.leaf,
                    schedule_name(schedule),
                    out.bytes_sent(),
                    out.counters.leaves_loaded,
                    case.plans.len(),
                    load_balance(&out.ranks)
                );
            }
        }
    }
    let case = &cases[0];
    let _ = writeln!(
        md,
        "\nMaster renders off/on, {} leaf {}, 2 ranks (off: rank 0 only serves and composites):\n",
        case.volume, case.leaf
    );
    let _ = writeln!(
        md,
        "| schedule | master renders | time (s) | items on rank 0 | load balance |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|");
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        for master_renders in [false, true] {
            let (t, out) = timed(case, &case.plan(schedule, master_renders), 2);
            let _ = writeln!(
                md,
                "| {} | {} | {t:.3} | {} | {:.2} |",
                schedule_name(schedule),
                if master_renders { "on" } else { "off" },
                out.ranks[0].items_rendered,
                load_balance(&out.ranks)
            );
        }
    }
    md
}

fn main() {
    let cases = cases();
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c, &cases);
    c.final_summary();
    let md = table(&cases);
    println!("\n{md}");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target");
    let path = dir.join("cluster-bench.md");
    match std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(&path, &md)) {
        Ok(()) => println!("wrote {}", path.display()),
        Err(e) => eprintln!("cannot write {}: {e}", path.display()),
    }
}
