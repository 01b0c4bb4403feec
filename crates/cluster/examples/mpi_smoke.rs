//! Smoke test of the job over MPI: `mpirun -n N mpi_smoke` renders every combination of
//! schedule, assignment and compositing with a fake renderer, checks on rank 0 that the image
//! equals the one-rank image, then checks that a failing item ends the job with its rank named.

use przsweep_cluster::{
    run_in_process, run_job, Assignment, Compositing, Counters, ItemResult, JobPlan, MpiTransport,
    Schedule, Transport, WorkItem, WorkRenderer,
};

const W: u32 = 40;
const H: u32 = 30;

/// Tiles get a colour that depends on the pixel; leaf groups are translucent squares.
struct Fake {
    fail_on: Option<u32>,
}

impl WorkRenderer for Fake {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        if self.fail_on == Some(item.id()) {
            return Err(format!("brick of item {} is truncated", item.id()));
        }
        let (x0, y0, x1, y1, a) = match item {
            WorkItem::Tile { x0, y0, x1, y1, .. } => (*x0, *y0, *x1, *y1, 1.0),
            WorkItem::Leaves { order, .. } => {
                let x0 = (order * 7) % (W - 10);
                let y0 = (order * 5) % (H - 10);
                (x0, y0, x0 + 10, y0 + 10, 0.3)
            }
        };
        let rgba = (y0..y1)
            .flat_map(|y| {
                (x0..x1).map(move |x| {
                    [
                        a * (x % 5) as f32 / 4.0,
                        a * (y % 3) as f32 / 2.0,
                        a * 0.5,
                        a,
                    ]
                })
            })
            .collect();
        let counters = Counters {
            segments: 1,
            ..Counters::default()
        };
        Ok(ItemResult {
            x0,
            y0,
            width: x1 - x0,
            height: y1 - y0,
            rgba,
            counters,
        })
    }
}

fn plan(schedule: Schedule, assignment: Assignment, compositing: Compositing) -> JobPlan {
    let items = match schedule {
        Schedule::Tiles => (0..6)
            .flat_map(|ty| (0..4).map(move |tx| (tx, ty)))
            .enumerate()
            .map(|(i, (tx, ty))| WorkItem::Tile {
                id: i as u32,
                x0: tx * 10,
                y0: ty * 5,
                x1: tx * 10 + 10,
                y1: ty * 5 + 5,
            })
            .collect(),
        Schedule::Leaves => (0..9u32)
            .map(|i| WorkItem::Leaves {
                id: i,
                order: (i * 4) % 9,
                leaves: vec![i],
            })
            .collect(),
    };
    JobPlan {
        width: W,
        height: H,
        items,
        schedule,
        assignment,
        compositing,
        master_renders: true,
        stall_limit: Some(przsweep_cluster::DEFAULT_STALL_LIMIT),
        mode: przsweep_sweep::modes::RenderMode::Composite,
    }
}

fn main() {
    let transport = match MpiTransport::initialize() {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let rank = transport.rank();
    let mut failures = 0;
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        for assignment in [Assignment::Static, Assignment::Dynamic] {
            for compositing in [Compositing::Gather, Compositing::DirectSend] {
                let plan = plan(schedule, assignment, compositing);
                let outcome = run_job(&transport, &Fake { fail_on: None }, &plan);
                if rank != 0 {
                    if !matches!(outcome, Ok(None)) {
                        eprintln!("rank {rank}: unexpected {outcome:?}");
                        failures += 1;
                    }
                    continue;
                }
                let reference = run_in_process(1, |t| run_job(t, &Fake { fail_on: None }, &plan));
                let reference = reference[0].clone().unwrap().unwrap().unwrap();
                match outcome {
                    Ok(Some(out)) => {
                        let diff = out
                            .rgba
                            .iter()
                            .zip(&reference.rgba)
                            .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
                            .fold(0.0f32, f32::max);
                        let ok = diff <= 1e-6 && out.counters.segments == plan.items.len() as u64;
                        println!(
                            "{schedule:?} {assignment:?} {compositing:?}: max diff {diff}, {} bytes sent: {}",
                            out.bytes_sent(),
                            if ok { "ok" } else { "FAILED" }
                        );
                        failures += usize::from(!ok);
                    }
                    other => {
                        println!("{schedule:?} {assignment:?} {compositing:?}: FAILED {other:?}");
                        failures += 1;
                    }
                }
            }
        }
    }
    // Last, because a failed job may leave messages in flight: item 5 fails on its rank.
    let plan = plan(
        Schedule::Leaves,
        Assignment::Static,
        Compositing::DirectSend,
    );
    let outcome = run_job(&transport, &Fake { fail_on: Some(5) }, &plan);
    if rank == 0 {
        match outcome {
            Err(e) if e.to_string().ends_with("brick of item 5 is truncated") => {
                println!("failure reported: {e}: ok")
            }
            other => {
                println!("failure case: FAILED {other:?}");
                failures += 1;
            }
        }
    }
    if failures > 0 {
        eprintln!("error: rank {rank}: {failures} smoke checks failed");
        transport.abort(1);
    }
}
