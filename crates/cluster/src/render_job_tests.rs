//! Tests of the render job: one in-process rank gives the render driver's image bit for bit
//! and its counters, three ranks give it within the compositing tolerance, and a failure keeps
//! its cause.

use super::*;
use przsweep_octree::bricks::{BrickSource, FailingLeaf, InCoreVolume};
use przsweep_sweep::camera::View;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::modes::RenderMode;
use przsweep_sweep::render::{render, Engine, RenderOutput};
use przsweep_sweep::transfer::TransferFunction;
use std::sync::atomic::Ordering;
use std::sync::Mutex;

const W: u32 = 53;
const H: u32 = 41;

fn volume() -> InCoreVolume {
    crate::test_scene::ml_volume([21, 18, 16])
}

fn setup(vol: &dyn BrickSource) -> (View, TransferFunction) {
    crate::test_scene::view_and_tf(vol, W, H)
}

/// The render driver's output for `opts` (what the single-process render wrote before the
/// job existed).
fn driver(
    vol: &dyn BrickSource,
    view: &View,
    tf: &TransferFunction,
    opts: &RenderOptions,
) -> RenderOutput {
    render(vol, view, tf, opts).unwrap()
}

/// The options of a render with `schedule`, `mode`, `engine`, 2 threads and 16-pixel tiles.
fn options(schedule: Schedule, mode: RenderMode, engine: Engine) -> RenderOptions {
    RenderOptions {
        schedule,
        mode,
        engine,
        integrator: IntegratorKind::default(),
        threads: 2,
        tile_size: 16,
        ..RenderOptions::default()
    }
}

/// The job of `opts` split as `schedule` (16-pixel tiles, groups of 3 leaves) with `opts`'
/// threads.
fn job<'a>(
    vol: &'a dyn BrickSource,
    view: &'a View,
    tf: &'a TransferFunction,
    opts: &'a RenderOptions,
    assignment: Assignment,
    compositing: Compositing,
) -> RenderJob<'a> {
    let strategy = Strategy {
        schedule: opts.schedule,
        assignment,
        compositing,
        tile_size: Some(opts.tile_size),
        group_size: Some(3),
    };
    RenderJob::new(RenderContext::new(vol, view, tf, opts), strategy).with_threads(opts.threads)
}

fn max_diff(a: &Image, b: &Image) -> f32 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    a.pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
        .fold(0.0, f32::max)
}

#[test]
fn one_rank_gives_the_drivers_image_and_counters_exactly() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        for mode in [RenderMode::Composite, RenderMode::Mip, RenderMode::Mean] {
            for engine in [Engine::Traverse, Engine::Sweep] {
                let opts = options(schedule, mode, engine);
                let want = driver(&vol, &view, &tf, &opts);
                let (loaded, read) = (vol.leaves_loaded(), vol.bytes_read());
                let got = job(
                    &vol,
                    &view,
                    &tf,
                    &opts,
                    Assignment::Dynamic,
                    Compositing::Gather,
                )
                .run_in_process(1)
                .unwrap();
                let loads = (vol.leaves_loaded() - loaded, vol.bytes_read() - read);
                let case = format!("{schedule:?} {mode:?} {engine:?}");
                assert_eq!(got.image, want.image, "{case}");
                let (c, s) = (&got.report.counters, &want.stats);
                assert_eq!(
                    [
                        c.faces_projected,
                        c.crossings,
                        c.segments,
                        c.longest_list,
                        c.leaves_skipped_opaque,
                        c.leaves_skipped_mode,
                        c.gradient_evaluations,
                        got.report.leaves_skipped_empty,
                        got.report.leaves_clipped,
                    ],
                    [
                        s.faces_projected,
                        s.crossings,
                        s.segments,
                        s.longest_list,
                        s.leaves_skipped_opaque,
                        s.leaves_skipped_mode,
                        s.gradient_evaluations,
                        s.leaves_skipped_empty,
                        s.leaves_clipped,
                    ],
                    "{case}"
                );
                // What the volume counted during the job (the driver's own count).
                assert_eq!((c.leaves_loaded, c.bytes_read), loads, "{case}");
                assert!(c.leaves_loaded > 0, "{case}");
                let r = &got.report;
                assert_eq!(
                    (r.ranks(), r.work_items, r.tile_size, r.threads),
                    (1, 1, 16, 2),
                    "{case}"
                );
                assert_eq!(r.per_rank[0].items_rendered, 1, "{case}");
                assert!(r.seconds > 0.0 && r.seconds.is_finite(), "{case}");
            }
        }
    }
}

#[test]
fn three_ranks_give_the_drivers_image_within_the_compositing_tolerance() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let strategies = [
        (Assignment::Dynamic, Compositing::Gather),
        (Assignment::Static, Compositing::DirectSend),
        (Assignment::Static, Compositing::Gather),
        (Assignment::Dynamic, Compositing::DirectSend),
    ];
    let mut n = 0;
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        for mode in [RenderMode::Composite, RenderMode::Mip] {
            let opts = options(schedule, mode, Engine::Traverse);
            let want = driver(&vol, &view, &tf, &opts).image;
            let (assignment, compositing) = strategies[n % strategies.len()];
            n += 1;
            let got = job(&vol, &view, &tf, &opts, assignment, compositing)
                .run_in_process(3)
                .unwrap();
            let case = format!("{schedule:?} {mode:?} {assignment:?} {compositing:?}");
            let diff = max_diff(&got.image, &want);
            assert!(diff <= 1e-5, "{case}: {diff}");
            let r = &got.report;
            assert_eq!(r.ranks(), 3, "{case}");
            let items: u32 = r.per_rank.iter().map(|p| p.items_rendered).sum();
            assert_eq!(items as usize, r.work_items, "{case}");
            assert!(r.work_items > 1 && r.bytes_sent() > 0, "{case}");
            assert!(r.load_balance() >= 1.0, "{case}");
        }
    }
}

#[test]
fn one_rank_counts_progress_up_to_its_work_units() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        let opts = options(schedule, RenderMode::Composite, Engine::Traverse);
        let counter = Arc::new(AtomicU64::new(0));
        let job = job(
            &vol,
            &view,
            &tf,
            &opts,
            Assignment::Dynamic,
            Compositing::Gather,
        )
        .with_progress(Some(counter.clone()));
        let total = job.work_units();
        assert!(total > 1, "{schedule:?}");
        job.run_in_process(1).unwrap();
        assert_eq!(counter.load(Ordering::Relaxed), total, "{schedule:?}");
    }
}

#[test]
fn seconds_count_from_the_instant_given() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let opts = options(Schedule::Tiles, RenderMode::Composite, Engine::Traverse);
    let start = Instant::now() - Duration::from_secs(5);
    let out = job(
        &vol,
        &view,
        &tf,
        &opts,
        Assignment::Dynamic,
        Compositing::Gather,
    )
    .timed_from(start)
    .run_in_process(1)
    .unwrap();
    assert!(out.report.seconds >= 5.0, "{}", out.report.seconds);
}

#[test]
fn a_failed_read_is_the_drivers_own_error_on_one_rank_and_names_a_rank_on_three() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let opts = options(Schedule::Tiles, RenderMode::Composite, Engine::Traverse);
    let plans =
        przsweep_sweep::render::plan_leaves_in(&RenderContext::new(&vol, &view, &tf, &opts)).plans;
    let bad_leaf = plans[plans.len() / 2].id;
    let source = FailingLeaf {
        inner: volume(),
        bad_leaf,
        path: "store.przs".into(),
    };
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        let opts = options(schedule, RenderMode::Composite, Engine::Traverse);
        let want = render(&source, &view, &tf, &opts).unwrap_err();
        let job = job(
            &source,
            &view,
            &tf,
            &opts,
            Assignment::Dynamic,
            Compositing::Gather,
        );
        assert_eq!(
            job.run_in_process(1).unwrap_err(),
            RenderJobError::Render(want),
            "{schedule:?}"
        );
        let err = job.run_in_process(3).unwrap_err();
        let RenderJobError::Job(e) = &err else {
            panic!("{schedule:?}: {err:?}");
        };
        assert!(e.rank() < 3, "{e}");
        let cause = format!("store.przs: leaf {bad_leaf}: checksum mismatch");
        assert!(e.to_string().ends_with(&cause), "{e}");
    }
}

#[test]
fn a_job_needs_a_rank() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    let opts = options(Schedule::Tiles, RenderMode::Composite, Engine::Traverse);
    let err = job(
        &vol,
        &view,
        &tf,
        &opts,
        Assignment::Dynamic,
        Compositing::Gather,
    )
    .run_in_process(0)
    .unwrap_err();
    assert!(err.to_string().contains("at least one rank"), "{err}");
}

#[test]
fn the_tile_edge_defaults_by_rank_count() {
    let s = Strategy::default();
    assert_eq!(s.tile_edge(1), DEFAULT_TILE_SIZE);
    assert_eq!(s.tile_edge(4), CLUSTER_TILE_SIZE);
    let given = Strategy {
        tile_size: Some(24),
        ..s
    };
    assert_eq!((given.tile_edge(1), given.tile_edge(4)), (24, 24));
}

/// Hooks that write down what they see, in order.
#[derive(Default)]
struct Recorder {
    seen: Mutex<Vec<String>>,
}

impl JobHooks for Recorder {
    fn event(&self, name: &str) {
        self.seen.lock().unwrap().push(name.to_string());
    }
    fn item_start(&self, item: &WorkItem) {
        self.seen
            .lock()
            .unwrap()
            .push(format!("start {}", item.id()));
    }
    fn item_end(&self, item: &WorkItem) {
        self.seen.lock().unwrap().push(format!("end {}", item.id()));
    }
}

#[test]
fn hooks_see_the_phases_and_every_item_of_their_rank() {
    let vol = volume();
    let (view, tf) = setup(&vol);
    for ranks in [1, 3] {
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let opts = options(schedule, RenderMode::Composite, Engine::Traverse);
            let job = job(
                &vol,
                &view,
                &tf,
                &opts,
                Assignment::Dynamic,
                Compositing::Gather,
            );
            let results = crate::run_in_process(ranks, |t| {
                let hooks = Recorder::default();
                let out = job.run_on(t, &hooks, &|_| {}).unwrap();
                (out.map(|r| r.report), hooks.seen.into_inner().unwrap())
            });
            let case = format!("{ranks} ranks, {schedule:?}");
            let mut started = 0;
            let mut report = None;
            for result in results {
                let (out, seen) = result.unwrap();
                report = report.or(out);
                let phases: Vec<&str> = seen
                    .iter()
                    .map(String::as_str)
                    .filter(|s| !s.starts_with("start ") && !s.starts_with("end "))
                    .collect();
                assert_eq!(
                    phases,
                    ["frame_start", "planned", "renderer_ready", "job_end"],
                    "{case}"
                );
                // Items one after another, each between its start and its end, all between
                // the renderer ready and the job's end.
                let items = &seen[3..seen.len() - 1];
                for pair in items.chunks(2) {
                    let id = pair[0].strip_prefix("start ").expect(&case);
                    assert_eq!(pair.get(1), Some(&format!("end {id}")), "{case}");
                    started += 1;
                }
            }
            let report = report.expect("rank 0 has the report");
            assert_eq!(started, report.work_items, "{case}");
        }
    }
}
