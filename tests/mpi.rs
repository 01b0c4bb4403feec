//! `mpirun -n N przsweep render` end to end: the image is the single-process
//! image for 1-4 ranks and both schedules (one rank: bit for bit, with the same counters), and a corrupt leaf ends the job with one `error:` line
//! naming a rank and the checksum problem, within a bounded time and with no image left behind.
//! Through the binary's fault-injection hook (`PRZSWEEP_FAULT`) a worker stuck inside an item, a
//! frozen worker and a killed one each end the job without an image, and the first two are named;
//! so does rank 0 stuck inside one of its own items.
//!
//! Every test is a table of [`Case`]s (ranks, launcher flags, environment, render flags and the
//! [`Expect`]ed outcome) run by one harness, [`check_all`] (tests/mpi_harness): each case runs
//! under `mpirun` with a deadline and is compared with a single-process render, or checked to
//! fail as it must.
//!
//! Skips (with a printed message) when `mpirun` is not on PATH or when the binary was built
//! without the `mpi` feature — detected by a probe run under `mpirun -n 2` whose --stats says
//! `"ranks": 1`. With `CI=true` in the environment, or when this test itself is built with
//! feature `mpi` (as `scripts/test` does), either condition is a failure instead of a skip.

mod mpi_harness;
mod support;

use mpi_harness::*;
use support::{ml_store, read_image, read_json, run_ok};

/// The (assignment, compositing) pairs the image cases cycle through, case by case.
const STRATEGIES: [(&str, &str); 4] = [
    ("dynamic", "direct-send"),
    ("static", "gather"),
    ("dynamic", "gather"),
    ("static", "direct-send"),
];

/// The flags of the `n`-th case's entry of [`STRATEGIES`] (cycling).
fn assignment_and_compositing(n: usize) -> Vec<&'static str> {
    let (assignment, compositing) = STRATEGIES[n % STRATEGIES.len()];
    vec!["--assignment", assignment, "--compositing", compositing]
}

/// Adds to `cases` one image case per rank count in `ranks` and schedule (tiles, then
/// leaves): ml.przs rendered with `flags`, `--schedule`, the strategy flags `strategy(n)` (`n`
/// counts the table's cases so far) and the [`VIEW`] to `PREFIX-RANKS-SCHEDULE.exr`, which must
/// match the single-process image `single`. With `stats_and_quiet` each case also writes
/// `PREFIX-RANKS-SCHEDULE.json` (its `ranks` checked) and must print nothing.
fn image_cases(
    cases: &mut Vec<Case>,
    ranks: &[usize],
    prefix: &str,
    flags: &[&str],
    strategy: impl Fn(usize) -> Vec<&'static str>,
    single: &str,
    stats_and_quiet: bool,
) {
    for &ranks in ranks {
        for schedule in ["tiles", "leaves"] {
            let name = format!("{prefix}-{ranks}-{schedule}");
            let (image, stats) = (format!("{name}.exr"), format!("{name}.json"));
            let mut all = flags.to_vec();
            all.extend(["--schedule", schedule]);
            all.extend(strategy(cases.len()));
            if stats_and_quiet {
                all.extend(["--stats", &stats]);
            }
            let expect = Expect::Matches {
                reference: single.to_string(),
                frames: None,
                quiet: stats_and_quiet,
                stats: stats_and_quiet.then_some(stats.clone()),
            };
            cases.push(Case::render(
                ranks,
                "ml.przs",
                &image,
                &with_view(&all),
                expect,
            ));
        }
    }
}

#[test]
fn every_rank_count_and_schedule_gives_the_single_process_image() {
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    run_ok(dir, &with_view(&["render", "ml.przs", "-o", "single.exr"]));
    let want = read_image(&dir.join("single.exr"));
    let visible = want.count_alpha(|a| a > 0.05);
    assert!(
        visible > want.rgba.len() / 40,
        "the reference image is nearly empty"
    );
    let mut cases = Vec::new();
    let strategy = assignment_and_compositing;
    image_cases(
        &mut cases,
        &[1, 2, 3, 4],
        "out",
        &[],
        strategy,
        "single.exr",
        true,
    );
    check_all(dir, &cases);
}

/// The render modes under MPI: partial states (largest, smallest value, or value and length
/// sums) combine across ranks in any order, and the colour is applied once on rank 0, so
/// every rank count, schedule and compositing gives the single-process image.
#[test]
fn render_modes_give_the_single_process_image_on_every_rank_count() {
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    let mut cases = Vec::new();
    for mode in ["mip", "minip", "mean"] {
        let single = format!("single-{mode}.exr");
        run_ok(
            dir,
            &with_view(&["render", "ml.przs", "-o", &single, "--mode", mode]),
        );
        let want = read_image(&dir.join(&single));
        let opaque = want.count_alpha(|a| a == 1.0);
        assert!(
            opaque > want.rgba.len() / 40,
            "{mode}: the reference image is nearly empty"
        );
        let prefix = format!("out-{mode}");
        let flags = ["--mode", mode];
        let strategy = assignment_and_compositing;
        image_cases(
            &mut cases,
            &[2, 3],
            &prefix,
            &flags,
            strategy,
            &single,
            false,
        );
    }
    check_all(dir, &cases);
}

/// A scene with `[clip]` under MPI: every rank plans the same clipped leaves and cuts the
/// same segments, so the image (composite and mip) is the single-process one, and --stats
/// counts the leaves never read.
#[test]
fn a_clipped_scene_gives_the_single_process_image_on_every_rank_count() {
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    std::fs::write(
        dir.join("clip.toml"),
        "[clip]\nbox = [[4, 2, 3], [40, 30, 33]]\nplanes = [[0.6, -0.5, 0.3, 14]]\n",
    )
    .unwrap();
    let mut cases = Vec::new();
    for mode in ["composite", "mip"] {
        let single = format!("single-{mode}.exr");
        let scene = ["--scene", "clip.toml", "--mode", mode];
        let mut args = vec!["render", "ml.przs", "-o", &single, "--stats", "single.json"];
        args.extend(scene);
        run_ok(dir, &with_view(&args));
        let stats = read_json(&dir.join("single.json"));
        assert!(stats["leaves_clipped"].as_u64().unwrap() > 0, "{stats}");
        let prefix = format!("out-{mode}");
        let strategy = |n: usize| vec!["--compositing", ["gather", "direct-send"][n % 2]];
        image_cases(
            &mut cases,
            &[2, 3],
            &prefix,
            &scene,
            strategy,
            &single,
            false,
        );
    }
    check_all(dir, &cases);
}

#[test]
fn a_corrupt_leaf_ends_the_job_with_one_error_naming_a_rank() {
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    // The last byte of the file is the last leaf's last sample.
    let mut bytes = std::fs::read(dir.join("ml.przs")).unwrap();
    *bytes.last_mut().unwrap() ^= 0xff;
    std::fs::write(dir.join("bad.przs"), &bytes).unwrap();
    let cases: Vec<Case> = ["tiles", "leaves"]
        .into_iter()
        .map(|schedule| {
            let expect = Expect::Fails(Failure {
                contains_any_case: vec!["checksum"],
                ..fails("error: rank ", vec!["bad.przs"])
            });
            let flags = with_view(&["--schedule", schedule]);
            Case::render(3, "bad.przs", "bad.exr", &flags, expect)
        })
        .collect();
    check_all(dir, &cases);
}

#[test]
fn rays_in_a_leaf_boundary_plane_count_once_on_every_rank_count() {
    // A constant 65^3 volume with leaves of 16, at an odd width: the centre column's rays lie
    // in the plane i = 32, a leaf boundary (crates/sweep/src/lattice.rs). Seen about x, every
    // column inside the grid has the same chord, so column 48 must equal its neighbours.
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    std::fs::write(dir.join("c.raw"), vec![5u8; 65 * 65 * 65]).unwrap();
    run_ok(
        dir,
        &[
            "preprocess",
            "c.raw",
            "--dims",
            "65,65,65",
            "--dtype",
            "u8",
            "--leaf-size",
            "16",
            "--output",
            "c.przs",
        ],
    );
    let view = [
        "--size",
        "97x97",
        "--rotate",
        "30,0,0",
        "--tf",
        "0:0.8,0.5,0.2,0.01;10:0.8,0.5,0.2,0.01",
        "--tile-size",
        "24",
    ];
    let mut args = vec!["render", "c.przs", "-o", "single.exr"];
    args.extend(view);
    run_ok(dir, &args);
    let want = read_image(&dir.join("single.exr"));
    for y in 30..67 {
        let (l, c, r) = (want.alpha(47, y), want.alpha(48, y), want.alpha(49, y));
        assert!(c > 0.3, "row {y}: centre alpha {c}");
        assert!(
            (c - l).abs() <= 1e-5 && (c - r).abs() <= 1e-5,
            "row {y}: {l} {c} {r}"
        );
    }
    let cases: Vec<Case> = ["tiles", "leaves"]
        .into_iter()
        .map(|schedule| {
            let mut flags = vec!["--schedule", schedule];
            flags.extend(view);
            let image = format!("c3-{schedule}.exr");
            Case::render(3, "c.przs", &image, &flags, matches("single.exr"))
        })
        .collect();
    check_all(dir, &cases);
}

/// `mpirun -n 1` is the single-process render (a render job of one rank): the same image
/// bit for bit and the same counters, under both schedules and a per-ray statistic.
#[test]
fn one_rank_is_the_single_process_render_bit_for_bit() {
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    let mut cases = Vec::new();
    let mut pairs = Vec::new();
    for schedule in ["tiles", "leaves"] {
        for mode in ["composite", "mean"] {
            let name = format!("{schedule}-{mode}");
            let flags = ["--schedule", schedule, "--mode", mode];
            let (single, stats) = (format!("one-{name}.exr"), format!("one-{name}.json"));
            let mut args = vec!["render", "ml.przs", "-o", &single, "--stats", &stats];
            args.extend(flags);
            run_ok(dir, &with_view(&args));
            let (image, json) = (format!("mpi-{name}.exr"), format!("mpi-{name}.json"));
            let mut all = flags.to_vec();
            all.extend(["--stats", &json]);
            let expect = Expect::Matches {
                reference: single.clone(),
                frames: None,
                quiet: false,
                stats: Some(json.clone()),
            };
            cases.push(Case::render(1, "ml.przs", &image, &with_view(&all), expect));
            pairs.push((name, single, stats, image, json));
        }
    }
    check_all(dir, &cases);
    for (name, single, stats, image, json) in pairs {
        let (want, got) = (
            read_image(&dir.join(&single)),
            read_image(&dir.join(&image)),
        );
        let same_bits = want.rgba.len() == got.rgba.len()
            && want
                .rgba
                .iter()
                .zip(&got.rgba)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same_bits, "{name}: the images differ in their bits");
        let (want, got) = (read_json(&dir.join(&stats)), read_json(&dir.join(&json)));
        for key in [
            "leaves_loaded",
            "bytes_read",
            "crossings",
            "segments",
            "faces_projected",
            "leaves_skipped_empty",
            "leaves_skipped_opaque",
            "tile_size",
        ] {
            assert_eq!(got[key], want[key], "{name}: {key}");
        }
    }
}

#[test]
fn an_orbit_gives_the_single_process_frames() {
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    run_ok(
        dir,
        &with_view(&["render", "ml.przs", "-o", "one.exr", "--orbit", "5"]),
    );
    let cases: Vec<Case> = [(2, "tiles"), (3, "leaves")]
        .into_iter()
        .map(|(ranks, schedule)| {
            let flags = [
                "--orbit",
                "5",
                "--schedule",
                schedule,
                "--stats",
                "many.json",
            ];
            let expect = Expect::Matches {
                reference: "one.exr".into(),
                frames: Some(5),
                quiet: false,
                stats: Some("many.json".into()),
            };
            Case::render(ranks, "ml.przs", "many.exr", &with_view(&flags), expect)
        })
        .collect();
    check_all(dir, &cases);
}

#[test]
fn an_orbit_failing_part_way_leaves_no_frame() {
    // As in tests/orbit.rs: frame 0 (zoomed on the middle of a row of 8 leaves) does not
    // read the damaged last leaf, frame 1 (a quarter turn) does; frame 0's file must go too.
    let Some(tmp) = setup() else { return };
    let dir = tmp.path();
    ml_store(dir, "row.przs", "65,9,9", Some("8"));
    let mut bytes = std::fs::read(dir.join("row.przs")).unwrap();
    *bytes.last_mut().unwrap() ^= 0xff;
    std::fs::create_dir(dir.join("work")).unwrap();
    std::fs::write(dir.join("work/bad.przs"), &bytes).unwrap();
    let flags = [
        "--size", "48x48", "--zoom", "4", "--tf", TF, "--orbit", "4", "--stats", "f.json",
    ];
    let expect = Expect::Fails(Failure {
        leaves_only: Some(vec!["bad.przs"]),
        ..fails("error:", vec!["checksum"])
    });
    let case = Case {
        cwd: "work",
        ..Case::render(3, "bad.przs", "f.png", &flags, expect)
    };
    check_all(dir, &[case]);
}

/// A render of ml.przs to `image` on 3 ranks with `fault` injected (`PRZSWEEP_FAULT`, a test
/// hook of the binary), a 2-second stall limit and the (assignment, compositing) `strategy`,
/// expected to fail as `expect` says.
fn faulty_render(
    launcher: &'static [&'static str],
    fault: &'static str,
    image: &str,
    strategy: [&str; 2],
    expect: Expect,
) -> Case {
    let flags = ["--assignment", strategy[0], "--compositing", strategy[1]];
    Case {
        launcher,
        env: vec![("PRZSWEEP_FAULT", fault), ("PRZSWEEP_STALL_SECONDS", "2")],
        ..Case::render(3, "ml.przs", image, &with_view(&flags), expect)
    }
}

#[test]
fn a_worker_stuck_inside_an_item_is_named_within_the_stall_limit() {
    let Some(tmp) = setup() else { return };
    // Static assignment with direct-send: rank 2 owes rank 0 only its region at the end, so
    // only its own watchdog (or its missing heartbeats) can tell that it is stuck.
    let cases: Vec<Case> = [["static", "direct-send"], ["dynamic", "gather"]]
        .into_iter()
        .map(|strategy| {
            let expect = Expect::Fails(Failure {
                within: Some(FAULT_BOUND),
                ..fails("error: rank 2: stuck inside work item ", vec![])
            });
            faulty_render(&[], "stall:2", "stuck.exr", strategy, expect)
        })
        .collect();
    check_all(tmp.path(), &cases);
}

#[test]
fn a_frozen_worker_is_named_by_rank_0() {
    let Some(tmp) = setup() else { return };
    // SIGSTOP inside its first item: rank 1 sends nothing more, not even heartbeats, and the
    // launcher sees no exit. Under gather rank 0's silence check names it; under direct-send
    // rank 2's piece for rank 1's region may go unreceived first, and rank 2 names rank 1.
    let cases: Vec<Case> = [["dynamic", "gather"], ["static", "direct-send"]]
        .into_iter()
        .map(|strategy| {
            let starts = if strategy[1] == "gather" {
                "error: rank 1: sent nothing for "
            } else {
                "error: rank 1: "
            };
            let expect = Expect::Fails(Failure {
                within: Some(FAULT_BOUND),
                ..fails(starts, vec!["lost"])
            });
            faulty_render(&[], "freeze:1", "frozen.exr", strategy, expect)
        })
        .collect();
    check_all(tmp.path(), &cases);
}

#[test]
fn a_killed_worker_ends_the_job_without_an_image_and_any_error_names_it() {
    let Some(tmp) = setup() else { return };
    // SIGKILL inside rank 1's first item. MPICH's launcher then ends the other ranks itself,
    // with or without -disable-auto-cleanup (README, "Lost ranks"), so rank 0 may have no
    // chance to speak; whatever it says must name rank 1, and the job must end, in bounded
    // time, with no image.
    let launchers: [&'static [&'static str]; 2] = [&[], &["-disable-auto-cleanup"]];
    let cases: Vec<Case> = launchers
        .into_iter()
        .map(|launcher| {
            let expect = Expect::Fails(Failure {
                one_error: false,
                within: Some(FAULT_BOUND),
                ..fails("error: rank 1: ", vec![])
            });
            faulty_render(
                launcher,
                "kill:1",
                "killed.exr",
                ["dynamic", "gather"],
                expect,
            )
        })
        .collect();
    check_all(tmp.path(), &cases);
}

#[test]
fn rank_0_stuck_inside_its_own_item_is_named_within_the_stall_limit() {
    let Some(tmp) = setup() else { return };
    // Rank 0 renders items of its own on a second thread (static: its share; dynamic: items
    // between messages); `stall:0` makes the first of them never return. Its watchdog must
    // end the job naming rank 0 and the item, and every rank must exit (mpirun returns).
    let cases: Vec<Case> = [["static", "gather"], ["dynamic", "direct-send"]]
        .into_iter()
        .map(|strategy| {
            let expect = Expect::Fails(Failure {
                within: Some(FAULT_BOUND),
                ..fails("error: rank 0: stuck inside work item ", vec![])
            });
            faulty_render(&[], "stall:0", "stuck0.exr", strategy, expect)
        })
        .collect();
    check_all(tmp.path(), &cases);
}
