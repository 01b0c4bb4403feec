//! `mpirun -n N przsweep render` end to end (SPEC.md section 7): the image is the single-process
//! image for 1-4 ranks and both schedules, and a corrupt leaf ends the job with one `error:` line
//! naming a rank and the checksum problem, within a bounded time and with no image left behind.
//! Through the binary's fault-injection hook (`PRZSWEEP_FAULT`) a worker stuck inside an item, a
//! frozen worker and a killed one each end the job without an image, and the first two are named.
//!
//! Every test is a table of [`Case`]s (ranks, launcher flags, environment, render flags and the
//! [`Expect`]ed outcome) run by one harness, [`check_all`]: each case runs under `mpirun` with a
//! deadline and is compared with a single-process render, or checked to fail as it must.
//!
//! Skips (with a printed message) when `mpirun` is not on PATH or when the binary was built
//! without the `mpi` feature — detected by a probe run under `mpirun -n 2` whose --stats says
//! `"ranks": 1`. With `CI=true` in the environment, or when this test itself is built with
//! feature `mpi` (as `scripts/test` does), either condition is a failure instead of a skip.

mod support;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::{bin, max_abs_diff, ml_store, read_image, read_json, run_command, run_ok, Run};

/// Any single run taking longer than this, in seconds, counts as a hang.
const HANG_SECS: u64 = 60;

/// The bound on a job that a fault must end (stall, freeze, kill).
const FAULT_BOUND: Duration = Duration::from_secs(30);

/// The largest difference allowed between an MPI image and the single-process one.
const SAME: f32 = 1e-5;

/// A transfer function that is non-zero on every value, so every leaf is read.
const TF: &str = "0:0.2,0.5,1,0.02;255:1,0.6,0.2,0.06";

/// The flags of most renders here: a small oblique view, small work items.
const VIEW: [&str; 10] = [
    "--size",
    "120x100",
    "--rotate",
    "20,35,10",
    "--tf",
    TF,
    "--tile-size",
    "32",
    "--group-size",
    "3",
];

/// The (assignment, compositing) pairs the image cases cycle through, case by case.
const STRATEGIES: [(&str, &str); 4] = [
    ("dynamic", "direct-send"),
    ("static", "gather"),
    ("dynamic", "gather"),
    ("static", "direct-send"),
];

/// What a case must give.
enum Expect {
    /// Success, and the output equal (within [`SAME`], same size) to the single-process
    /// render `reference` written in the same directory.
    Matches {
        /// The single-process image (for an orbit: its unnumbered name).
        reference: String,
        /// For an orbit, its frame count: frame `f` of the output (`stem_FFFF.ext`) is compared
        /// with frame `f` of the reference, and the unnumbered output must not exist.
        frames: Option<usize>,
        /// Nothing may be printed on stdout or stderr.
        quiet: bool,
        /// A --stats file the run wrote: its `ranks` must be the case's rank count (and, for
        /// an orbit, `orbit` and the length of `frames` its frame count).
        stats: Option<String>,
    },
    /// Failure, as the [`Failure`] says.
    Fails(Failure),
}

/// How a failing case must fail: a non-zero exit, the `error:` lines as given, no output
/// image.
struct Failure {
    /// Exactly one `error:` line (true) or at most one (false: the launcher may end the
    /// job before any rank speaks).
    one_error: bool,
    /// How each `error:` line must start.
    starts: String,
    /// Phrases each `error:` line must contain.
    contains: Vec<&'static str>,
    /// Phrases each `error:` line must contain, in any case.
    contains_any_case: Vec<&'static str>,
    /// The job must end within this (else only the hang deadline bounds it).
    within: Option<Duration>,
    /// When set, exactly these names are left in the case's directory afterwards.
    leaves_only: Option<Vec<&'static str>>,
}

/// One launch: `mpirun LAUNCHER -n RANKS przsweep ARGS` with `env` added, in `cwd`.
struct Case {
    /// Ranks.
    ranks: usize,
    /// mpirun's own flags, before `-n`.
    launcher: &'static [&'static str],
    /// Variables added to the environment.
    env: Vec<(&'static str, &'static str)>,
    /// The directory to run in, below the test's directory ("" for the test's own).
    cwd: &'static str,
    /// The binary's arguments.
    args: Vec<String>,
    /// The image the arguments name with `-o`.
    output: String,
    /// The outcome.
    expect: Expect,
}

impl Case {
    /// `przsweep render VOLUME -o OUTPUT FLAGS...` on `ranks` ranks, in the test's directory,
    /// with no launcher flags and no added environment.
    fn render(ranks: usize, volume: &str, output: &str, flags: &[&str], expect: Expect) -> Case {
        let mut args = vec!["render", volume, "-o", output];
        args.extend(flags);
        Case {
            ranks,
            launcher: &[],
            env: Vec::new(),
            cwd: "",
            args: args.into_iter().map(String::from).collect(),
            output: output.to_string(),
            expect,
        }
    }

    /// The case as a command line, for messages.
    fn describe(&self) -> String {
        let mut words: Vec<String> = self.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
        words.push("mpirun".into());
        words.extend(self.launcher.iter().map(|w| w.to_string()));
        words.extend(["-n".into(), self.ranks.to_string(), "przsweep".into()]);
        words.extend(self.args.iter().cloned());
        words.join(" ")
    }
}

/// [`Expect::Matches`] of the single-process image `reference`, not quiet, no stats.
fn matches(reference: &str) -> Expect {
    Expect::Matches {
        reference: reference.to_string(),
        frames: None,
        quiet: false,
        stats: None,
    }
}

/// A [`Failure`] with exactly one `error:` line starting `starts` and containing
/// `contains`, no time bound beyond the hang deadline, and only the output checked to be
/// absent.
fn fails(starts: &str, contains: Vec<&'static str>) -> Failure {
    Failure {
        one_error: true,
        starts: starts.to_string(),
        contains,
        contains_any_case: Vec::new(),
        within: None,
        leaves_only: None,
    }
}

/// Runs `case` from `dir` and checks its outcome.
fn check(dir: &Path, case: &Case) {
    let what = case.describe();
    let cwd = dir.join(case.cwd);
    let mut cmd = Command::new("mpirun");
    cmd.args(case.launcher)
        .arg("-n")
        .arg(case.ranks.to_string())
        .arg(bin())
        .args(&case.args)
        .envs(case.env.iter().copied());
    let start = Instant::now();
    let run = run_command(cmd, &cwd, HANG_SECS, &what);
    let took = start.elapsed();
    match &case.expect {
        Expect::Matches {
            reference,
            frames,
            quiet,
            stats,
        } => {
            assert!(run.status.success(), "{what}: {}", run.stderr);
            if *quiet {
                assert!(
                    run.stdout.is_empty() && run.stderr.is_empty(),
                    "{what}: printed {:?} {:?}",
                    run.stdout,
                    run.stderr
                );
            }
            let pairs: Vec<(String, String)> = match frames {
                None => vec![(case.output.clone(), reference.clone())],
                Some(n) => {
                    assert!(!cwd.join(&case.output).exists(), "{what}: unnumbered image");
                    (0..*n)
                        .map(|f| (frame_name(&case.output, f), frame_name(reference, f)))
                        .collect()
                }
            };
            for (got, want) in pairs {
                let (got, want) = (read_image(&cwd.join(&got)), read_image(&cwd.join(&want)));
                assert_eq!((got.width, got.height), (want.width, want.height), "{what}");
                let diff = max_abs_diff(&got.rgba, &want.rgba);
                assert!(diff <= SAME, "{what}: max abs difference {diff}");
            }
            if let Some(stats) = stats {
                let json = read_json(&cwd.join(stats));
                assert_eq!(json["ranks"], case.ranks, "{what}: {json}");
                if let Some(n) = frames {
                    assert_eq!(json["orbit"], *n, "{what}: {json}");
                    assert_eq!(json["frames"].as_array().map(Vec::len), Some(*n), "{what}");
                }
            }
        }
        Expect::Fails(Failure {
            one_error,
            starts,
            contains,
            contains_any_case,
            within,
            leaves_only,
        }) => {
            assert!(!run.status.success(), "{what}: exit status 0");
            let errors = run.error_lines();
            if *one_error {
                assert_eq!(errors.len(), 1, "{what}: {:?}", run.stderr);
            } else {
                assert!(errors.len() <= 1, "{what}: {:?}", run.stderr);
            }
            for line in &errors {
                assert!(line.starts_with(starts.as_str()), "{what}: {line}");
                for phrase in contains {
                    assert!(line.contains(phrase), "{what}: {line} lacks {phrase:?}");
                }
                for phrase in contains_any_case {
                    assert!(
                        line.to_lowercase().contains(&phrase.to_lowercase()),
                        "{what}: {line} lacks {phrase:?}"
                    );
                }
            }
            if let Some(bound) = within {
                assert!(took < *bound, "{what}: took {took:?}");
            }
            assert!(!cwd.join(&case.output).exists(), "{what}: image written");
            if let Some(names) = leaves_only {
                assert_eq!(&support::names(&cwd), names, "{what}: files left behind");
            }
        }
    }
}

/// Runs every case of a table (at least one).
fn check_all(dir: &Path, cases: &[Case]) {
    assert!(!cases.is_empty(), "an empty table checks nothing");
    for case in cases {
        check(dir, case);
    }
}

/// Frame `f` of an orbit written to `name`: the frame number before the extension.
fn frame_name(name: &str, f: usize) -> String {
    let (stem, ext) = name.rsplit_once('.').expect("an extension");
    format!("{stem}_{f:04}.{ext}")
}

/// Whether missing MPI must fail the test rather than skip it.
fn mpi_required() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true") || cfg!(feature = "mpi")
}

/// Skips (returns false) or fails, as [`mpi_required`] says.
fn unavailable(why: &str) -> bool {
    assert!(!mpi_required(), "{why} (required: CI=true or feature mpi)");
    println!("skipping the MPI tests: {why}");
    false
}

/// Whether `mpirun` is on PATH.
fn have_mpirun() -> bool {
    Command::new("mpirun")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A temporary directory with the generated Marschner-Lobb store `ml.przs` (48x40x36,
/// leaves of 8), or None (after [`unavailable`]) when the MPI tests cannot run here: the
/// probe renders it under `mpirun -n 2` and reads the rank count from --stats.
fn setup() -> Option<tempfile::TempDir> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "ml.przs", "48,40,36", Some("8"));
    if !have_mpirun() {
        unavailable("mpirun is not on PATH");
        return None;
    }
    let mut args = vec![
        "render",
        "ml.przs",
        "-o",
        "probe.exr",
        "--stats",
        "probe.json",
    ];
    args.extend(VIEW);
    let mut cmd = Command::new("mpirun");
    cmd.args(["-n", "2"]).arg(bin()).args(&args);
    let probe: Run = run_command(cmd, dir, HANG_SECS, "the probe");
    assert!(probe.status.success(), "probe failed: {}", probe.stderr);
    let ranks = read_json(&dir.join("probe.json"))["ranks"].as_u64();
    match ranks.expect("ranks in stats") {
        2 => Some(tmp),
        n => {
            unavailable(&format!(
                "przsweep was built without feature mpi (ran as {n} rank under mpirun -n 2)"
            ));
            None
        }
    }
}

/// `flags` followed by the standard [`VIEW`].
fn with_view<'a>(flags: &[&'a str]) -> Vec<&'a str> {
    let mut v = flags.to_vec();
    v.extend(VIEW);
    v
}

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
