//! Tests of the real renderer on the job: every rank count, schedule, assignment and
//! compositing gives the single-process image, and a failing leaf read names its rank.

use super::*;
use crate::{run_in_process, run_job, JobOutput};
use przsweep_octree::bricks::{FailingLeaf, InCoreVolume};
use przsweep_sweep::render::{plan_leaves, render, RenderOptions};

const W: u32 = 44;
const H: u32 = 36;

fn volume() -> InCoreVolume {
    crate::test_scene::ml_volume([20, 17, 15])
}

fn setup(vol: &InCoreVolume) -> (View, TransferFunction) {
    crate::test_scene::view_and_tf(vol, W, H)
}

/// The single-process image (`render::render`), as the CLI writes it.
fn reference(vol: &InCoreVolume, view: &View, tf: &TransferFunction) -> Vec<[f32; 4]> {
    let opts = RenderOptions {
        threads: 2,
        tile_size: 16,
        ..RenderOptions::default()
    };
    render(vol, view, tf, &opts).unwrap().image.pixels
}

fn max_diff(out: &JobOutput, want: &[[f32; 4]]) -> f32 {
    assert_eq!(out.rgba.len(), want.len());
    out.rgba
        .iter()
        .zip(want)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c].clamp(0.0, 1.0) - q[c]).abs()))
        .fold(0.0, f32::max)
}

/// Runs `plan` on `ranks` threads, each with its own copy of the volume and `threads` threads.
fn run(plan: &JobPlan, ranks: usize, threads: usize) -> Result<JobOutput, String> {
    run_with(plan, ranks, threads, SUB_TILE)
}

/// [`run`] with sub-tiles of edge `sub_tile`.
fn run_with(
    plan: &JobPlan,
    ranks: usize,
    threads: usize,
    sub_tile: u32,
) -> Result<JobOutput, String> {
    run_engine(plan, ranks, threads, sub_tile, Engine::default())
}

/// [`run_with`] drawing leaves with `engine`.
fn run_engine(
    plan: &JobPlan,
    ranks: usize,
    threads: usize,
    sub_tile: u32,
    engine: Engine,
) -> Result<JobOutput, String> {
    let results = run_in_process(ranks, |t| {
        let vol = volume();
        let (view, tf) = setup(&vol);
        let (plans, _) = plan_leaves(&vol, &view, &tf);
        let r = SweepRenderer::new(&vol, &view, &tf, IntegratorKind::default(), plans, threads)
            .unwrap()
            .with_sub_tile(sub_tile)
            .with_engine(engine);
        run_job(t, &r, plan).map_err(|e| e.to_string())
    });
    let mut results = results.into_iter();
    let first = results.next().unwrap()?;
    for (rank, r) in results.enumerate() {
        assert_eq!(r, Ok(Ok(None)), "rank {}", rank + 1);
    }
    first.map(|o| o.expect("rank 0 returns the image"))
}

#[test]
fn every_rank_count_and_strategy_gives_the_single_process_image() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let want = reference(&vol, &view, &tf);
    let visible = want.iter().filter(|p| p[3] > 0.05).count();
    assert!(visible > want.len() / 10, "the test image is nearly empty");
    let (plans, _) = plan_leaves(&vol, &view, &tf);
    assert!(plans.len() > 20, "only {} leaves", plans.len());
    for ranks in 1..=4 {
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            for assignment in [Assignment::Static, Assignment::Dynamic] {
                for compositing in [Compositing::Gather, Compositing::DirectSend] {
                    // Fixed groups of 3 leaves, or guided groups (the default) for the ranks.
                    let grouping = if assignment == Assignment::Static {
                        Grouping::Fixed(3)
                    } else {
                        Grouping::Guided { ranks }
                    };
                    let plan = plan_job(
                        W,
                        H,
                        &plans,
                        schedule,
                        16,
                        grouping,
                        assignment,
                        compositing,
                    );
                    let what = format!(
                        "{ranks} ranks {schedule:?} {grouping:?} {assignment:?} {compositing:?}"
                    );
                    let out = run(&plan, ranks, 1).unwrap_or_else(|e| panic!("{what}: {e}"));
                    let diff = max_diff(&out, &want);
                    assert!(diff <= 1e-5, "{what}: max diff {diff}");
                    assert_eq!(out.ranks.len(), ranks, "{what}");
                    if schedule == Schedule::Leaves {
                        // Object space: every non-empty leaf is loaded exactly once in all.
                        assert_eq!(out.counters.leaves_loaded, plans.len() as u64, "{what}");
                    }
                    // The default engine, the traversal, counts crossings.
                    assert!(out.counters.crossings > 0, "{what}");
                    assert_eq!(out.counters.faces_projected, 0, "{what}");
                }
            }
        }
    }
}

#[test]
fn the_sweep_engine_reaches_the_ranks_and_agrees() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let want = reference(&vol, &view, &tf);
    let (plans, _) = plan_leaves(&vol, &view, &tf);
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        let plan = plan_job(
            W,
            H,
            &plans,
            schedule,
            16,
            Grouping::Fixed(3),
            Assignment::Dynamic,
            Compositing::Gather,
        );
        let out = run_engine(&plan, 2, 1, SUB_TILE, Engine::Sweep).unwrap();
        let diff = max_diff(&out, &want);
        assert!(diff <= 1e-5, "{schedule:?}: sweep vs traverse {diff}");
        assert!(out.counters.faces_projected > 0 && out.counters.crossings == 0);
    }
}

#[test]
fn threads_inside_a_rank_give_the_same_image() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let want = reference(&vol, &view, &tf);
    let (plans, _) = plan_leaves(&vol, &view, &tf);
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        // One whole-image tile cut into 8-pixel sub-tiles; groups of several leaves.
        let plan = plan_job(
            W,
            H,
            &plans,
            schedule,
            1000,
            Grouping::Fixed(7),
            Assignment::Dynamic,
            Compositing::DirectSend,
        );
        let out = run_with(&plan, 2, 3, 8).unwrap();
        assert!(max_diff(&out, &want) <= 1e-5, "{schedule:?}");
    }
}

#[test]
fn sub_tiles_cover_a_large_tile_once() {
    let r = Rect {
        x0: 3,
        y0: 5,
        x1: 3 + 2 * SUB_TILE + 7,
        y1: 5 + SUB_TILE + 1,
    };
    let subs = split_rect(r, SUB_TILE);
    assert_eq!(subs.len(), 6);
    let area: u32 = subs.iter().map(|s| s.width() * s.height()).sum();
    assert_eq!(area, r.width() * r.height());
    assert!(subs.iter().all(|s| s.intersect(&r) == *s && !s.is_empty()));
}

#[test]
fn plan_job_tiles_the_image_and_groups_leaves_in_order() {
    let plans: Vec<LeafPlan> = (0..10)
        .map(|i| LeafPlan {
            id: 100 - i,
            rect: Rect {
                x0: 0,
                y0: 0,
                x1: 1,
                y1: 1,
            },
        })
        .collect();
    let tiles = plan_job(
        10,
        7,
        &plans,
        Schedule::Tiles,
        4,
        Grouping::Fixed(3),
        Assignment::Static,
        Compositing::Gather,
    );
    let mut covered = vec![0; 70];
    for item in &tiles.items {
        let WorkItem::Tile { x0, y0, x1, y1, .. } = *item else {
            panic!("not a tile")
        };
        for y in y0..y1 {
            for x in x0..x1 {
                covered[(y * 10 + x) as usize] += 1;
            }
        }
    }
    assert_eq!(tiles.items.len(), 6);
    assert!(covered.iter().all(|&n| n == 1));
    let leaves = plan_job(
        10,
        7,
        &plans,
        Schedule::Leaves,
        4,
        Grouping::Fixed(3),
        Assignment::Static,
        Compositing::Gather,
    );
    let groups: Vec<(u32, Vec<u32>)> = leaves
        .items
        .iter()
        .map(|item| match item {
            WorkItem::Leaves { order, leaves, .. } => (*order, leaves.clone()),
            _ => panic!("not a leaf group"),
        })
        .collect();
    assert_eq!(
        groups,
        vec![
            (0, vec![100, 99, 98]),
            (1, vec![97, 96, 95]),
            (2, vec![94, 93, 92]),
            (3, vec![91])
        ]
    );
}

#[test]
fn a_failing_leaf_read_ends_the_job_with_its_rank_and_cause() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let (plans, _) = plan_leaves(&vol, &view, &tf);
    let bad_leaf = plans[plans.len() / 2].id;
    for ranks in [1, 3] {
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let plan = plan_job(
                W,
                H,
                &plans,
                schedule,
                16,
                Grouping::Fixed(3),
                Assignment::Dynamic,
                Compositing::DirectSend,
            );
            let results = run_in_process(ranks, |t| {
                let source = FailingLeaf {
                    inner: volume(),
                    bad_leaf,
                    path: "store.przs".into(),
                };
                let r = SweepRenderer::new(
                    &source,
                    &view,
                    &tf,
                    IntegratorKind::default(),
                    plans.clone(),
                    1,
                )
                .unwrap();
                run_job(t, &r, &plan)
            });
            let err = results[0].clone().unwrap().unwrap_err().to_string();
            let cause = format!("store.przs: leaf {bad_leaf}: checksum mismatch");
            assert!(err.ends_with(&cause), "{err}");
            let rank: usize = err
                .strip_prefix("rank ")
                .and_then(|s| s.split(':').next())
                .and_then(|s| s.parse().ok())
                .unwrap_or_else(|| panic!("no rank in {err:?}"));
            // Rank 0 renders too (plan_job sets master_renders), so any rank may be the one.
            assert!(rank < ranks, "{err}");
            for r in &results[1..] {
                assert_eq!(r, &Ok(Ok(None)));
            }
        }
    }
}

#[test]
fn a_leaf_group_naming_an_unknown_leaf_is_an_error() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let (plans, _) = plan_leaves(&vol, &view, &tf);
    let r = SweepRenderer::new(&vol, &view, &tf, IntegratorKind::default(), plans, 1).unwrap();
    let item = WorkItem::Leaves {
        id: 0,
        order: 0,
        leaves: vec![u32::MAX],
    };
    assert!(r.render(&item).unwrap_err().contains("not among"));
}

#[test]
fn consecutive_groups_rendered_into_one_run_are_the_render_of_all_their_leaves() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let (plans, _) = plan_leaves(&vol, &view, &tf);
    assert!(plans.len() >= 3, "the scene needs several leaves");
    let ids: Vec<u32> = plans.iter().map(|p| p.id as u32).collect();
    let r = SweepRenderer::new(&vol, &view, &tf, IntegratorKind::default(), plans, 1).unwrap();
    let item = |id: u32, leaves: &[u32]| WorkItem::Leaves {
        id,
        order: id,
        leaves: leaves.to_vec(),
    };
    let cut = ids.len() / 3;
    let front = item(0, &ids[..cut]);
    let back = item(1, &ids[cut..]);
    let whole = r.render(&item(0, &ids)).unwrap();
    for default_path in [false, true] {
        let mut run = RunImage::new(W, H, RenderMode::Composite);
        for it in [&front, &back] {
            if default_path {
                // The trait's own way: the group alone, combined in.
                let alone = r.render(it).unwrap();
                run.combine_behind(&alone).unwrap();
            } else {
                r.render_behind(it, &mut run).unwrap();
            }
            run.push(it.id(), it.id());
        }
        let (run_ids, piece) = run.take();
        assert_eq!(run_ids, vec![0, 1]);
        assert_eq!(
            (piece.x0, piece.y0, piece.width, piece.height),
            (whole.x0, whole.y0, whole.width, whole.height)
        );
        let diff = piece
            .rgba
            .iter()
            .zip(&whole.rgba)
            .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
            .fold(0.0f32, f32::max);
        // Going on with the rays is the one render up to f32 rounding; combining two f32
        // pieces adds their rounding.
        let tolerance = if default_path { 1e-6 } else { 1e-7 };
        assert!(diff <= tolerance, "default path {default_path}: {diff}");
        assert!(piece.rgba.iter().any(|p| p[3] > 0.1), "something is drawn");
    }
}
