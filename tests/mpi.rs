//! `mpirun -n N przsweep render` end to end: the image is the single-process
//! image for 1-4 ranks and both schedules, and a corrupt leaf ends the job with one `error:` line
//! naming a rank and the checksum problem, within a bounded time and with no image left behind.
//! Through the binary's fault-injection hook (`PRZSWEEP_FAULT`) a worker stuck inside an item, a
//! frozen worker and a killed one each end the job without an image, and the first two are named.
//!
//! Skips (with a printed message) when `mpirun` is not on PATH or when the binary was built
//! without the `mpi` feature — detected by a probe run under `mpirun -n 2` whose --stats says
//! `"ranks": 1`. With `CI=true` in the environment, or when this test itself is built with
//! feature `mpi` (as `scripts/test` does), either condition is a failure instead of a skip.

mod common;

use common::{bin, run_ok};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Any single run taking longer than this counts as a hang.
const HANG: Duration = Duration::from_secs(60);

/// A transfer function that is non-zero on every value, so every leaf is read.
const TF: &str = "0:0.2,0.5,1,0.02;255:1,0.6,0.2,0.06";

/// The flags of every render here: a small oblique view, small work items.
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

/// What a finished run left: exit status, stdout, stderr.
struct Run {
    status: ExitStatus,
    stdout: String,
    stderr: String,
}

/// `mpirun -n ranks przsweep ARGS` in `dir`, killed (and failed) after [`HANG`].
fn mpirun(dir: &Path, ranks: usize, args: &[&str]) -> Run {
    mpirun_with(dir, &[], &[], ranks, args)
}

/// `mpirun LAUNCHER_FLAGS -n ranks przsweep ARGS` with `env` added, in `dir`, killed (and
/// failed) after [`HANG`].
fn mpirun_with(
    dir: &Path,
    launcher: &[&str],
    env: &[(&str, &str)],
    ranks: usize,
    args: &[&str],
) -> Run {
    let out_path = dir.join(format!(".mpirun-{ranks}.out"));
    let err_path = dir.join(format!(".mpirun-{ranks}.err"));
    let mut child = Command::new("mpirun")
        .args(launcher)
        .arg("-n")
        .arg(ranks.to_string())
        .arg(bin())
        .args(args)
        .envs(env.iter().copied())
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("start mpirun");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for mpirun") {
            break status;
        }
        if start.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            panic!("mpirun -n {ranks} przsweep {args:?} hung for {HANG:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let read = |p: &Path| {
        let text = std::fs::read_to_string(p).unwrap_or_default();
        let _ = std::fs::remove_file(p);
        text
    };
    Run {
        status,
        stdout: read(&out_path),
        stderr: read(&err_path),
    }
}

/// The RGBA f32 pixels of an EXR file.
fn read_exr(path: &Path) -> (u32, u32, Vec<f32>) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_rgba32f();
    (img.width(), img.height(), img.into_raw())
}

/// The `ranks` field of a --stats file.
fn stats_ranks(path: &Path) -> u64 {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("stats file")).unwrap();
    json["ranks"].as_u64().expect("ranks in stats")
}

/// A generated Marschner-Lobb store in `dir`.
fn make_store(dir: &Path, name: &str) {
    run_ok(
        dir,
        &[
            "generate",
            "ml",
            "--dims",
            "48,40,36",
            "--leaf-size",
            "8",
            "--output",
            name,
        ],
    );
}

/// Whether the MPI tests can run here (see the module doc), after a probe in `dir`.
fn mpi_usable(dir: &Path) -> bool {
    if !have_mpirun() {
        return unavailable("mpirun is not on PATH");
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
    let probe = mpirun(dir, 2, &args);
    assert!(probe.status.success(), "probe failed: {}", probe.stderr);
    match stats_ranks(&dir.join("probe.json")) {
        2 => true,
        n => unavailable(&format!(
            "przsweep was built without feature mpi (ran as {n} rank under mpirun -n 2)"
        )),
    }
}

#[test]
fn every_rank_count_and_schedule_gives_the_single_process_image() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    let mut args = vec!["render", "ml.przs", "-o", "single.exr"];
    args.extend(VIEW);
    run_ok(dir, &args);
    let (w, h, want) = read_exr(&dir.join("single.exr"));
    let visible = want.chunks(4).filter(|p| p[3] > 0.05).count();
    assert!(
        visible > want.len() / 40,
        "the reference image is nearly empty"
    );
    let strategies = [
        ("dynamic", "direct-send"),
        ("static", "gather"),
        ("dynamic", "gather"),
        ("static", "direct-send"),
    ];
    let mut case = 0;
    for ranks in 1..=4 {
        for schedule in ["tiles", "leaves"] {
            let (assignment, compositing) = strategies[case % strategies.len()];
            case += 1;
            let image = format!("out-{ranks}-{schedule}.exr");
            let stats = format!("out-{ranks}-{schedule}.json");
            let mut args = vec![
                "render",
                "ml.przs",
                "-o",
                &image,
                "--stats",
                &stats,
                "--schedule",
                schedule,
                "--assignment",
                assignment,
                "--compositing",
                compositing,
            ];
            args.extend(VIEW);
            let what =
                format!("mpirun -n {ranks} --schedule {schedule} {assignment} {compositing}");
            let run = mpirun(dir, ranks, &args);
            assert!(run.status.success(), "{what}: {}", run.stderr);
            assert!(
                run.stdout.is_empty() && run.stderr.is_empty(),
                "{what}: printed {:?} {:?}",
                run.stdout,
                run.stderr
            );
            assert_eq!(stats_ranks(&dir.join(&stats)), ranks as u64, "{what}");
            let (gw, gh, got) = read_exr(&dir.join(&image));
            assert_eq!((gw, gh), (w, h), "{what}");
            let diff = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(diff <= 1e-5, "{what}: max abs difference {diff}");
        }
    }
}

/// The render modes under MPI: partial states (largest, smallest value, or value and length
/// sums) combine across ranks in any order, and the colour is applied once on rank 0, so
/// every rank count, schedule and compositing gives the single-process image.
#[test]
fn render_modes_give_the_single_process_image_on_every_rank_count() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    let strategies = [
        ("dynamic", "direct-send"),
        ("static", "gather"),
        ("dynamic", "gather"),
        ("static", "direct-send"),
    ];
    let mut case = 0;
    for mode in ["mip", "minip", "mean"] {
        let single = format!("single-{mode}.exr");
        let mut args = vec!["render", "ml.przs", "-o", &single, "--mode", mode];
        args.extend(VIEW);
        run_ok(dir, &args);
        let (w, h, want) = read_exr(&dir.join(&single));
        let opaque = want.chunks(4).filter(|p| p[3] == 1.0).count();
        assert!(
            opaque > want.len() / 40,
            "{mode}: the reference image is nearly empty"
        );
        for ranks in [2, 3] {
            for schedule in ["tiles", "leaves"] {
                let (assignment, compositing) = strategies[case % strategies.len()];
                case += 1;
                let image = format!("out-{mode}-{ranks}-{schedule}.exr");
                let mut args = vec![
                    "render",
                    "ml.przs",
                    "-o",
                    &image,
                    "--mode",
                    mode,
                    "--schedule",
                    schedule,
                    "--assignment",
                    assignment,
                    "--compositing",
                    compositing,
                ];
                args.extend(VIEW);
                let what = format!(
                    "{mode}: mpirun -n {ranks} --schedule {schedule} {assignment} {compositing}"
                );
                let run = mpirun(dir, ranks, &args);
                assert!(run.status.success(), "{what}: {}", run.stderr);
                let (gw, gh, got) = read_exr(&dir.join(&image));
                assert_eq!((gw, gh), (w, h), "{what}");
                let diff = got
                    .iter()
                    .zip(&want)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                assert!(diff <= 1e-5, "{what}: max abs difference {diff}");
            }
        }
    }
}

/// A scene with `[clip]` under MPI: every rank plans the same clipped leaves and cuts the
/// same segments, so the image (composite and mip) is the single-process one, and --stats
/// counts the leaves never read.
#[test]
fn a_clipped_scene_gives_the_single_process_image_on_every_rank_count() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    std::fs::write(
        dir.join("clip.toml"),
        "[clip]\nbox = [[4, 2, 3], [40, 30, 33]]\nplanes = [[0.6, -0.5, 0.3, 14]]\n",
    )
    .unwrap();
    let mut case = 0;
    for mode in ["composite", "mip"] {
        let single = format!("single-{mode}.exr");
        let mut args = vec![
            "render",
            "ml.przs",
            "--scene",
            "clip.toml",
            "--mode",
            mode,
            "-o",
            &single,
            "--stats",
            "single.json",
        ];
        args.extend(VIEW);
        run_ok(dir, &args);
        let (w, h, want) = read_exr(&dir.join(&single));
        let stats: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("single.json")).unwrap())
                .unwrap();
        assert!(stats["leaves_clipped"].as_u64().unwrap() > 0, "{stats}");
        for ranks in [2, 3] {
            for schedule in ["tiles", "leaves"] {
                let compositing = ["gather", "direct-send"][case % 2];
                case += 1;
                let image = format!("out-{mode}-{ranks}-{schedule}.exr");
                let mut args = vec![
                    "render",
                    "ml.przs",
                    "--scene",
                    "clip.toml",
                    "--mode",
                    mode,
                    "-o",
                    &image,
                    "--schedule",
                    schedule,
                    "--compositing",
                    compositing,
                ];
                args.extend(VIEW);
                let what = format!("{mode}: mpirun -n {ranks} --schedule {schedule} {compositing}");
                let run = mpirun(dir, ranks, &args);
                assert!(run.status.success(), "{what}: {}", run.stderr);
                let (gw, gh, got) = read_exr(&dir.join(&image));
                assert_eq!((gw, gh), (w, h), "{what}");
                let diff = got
                    .iter()
                    .zip(&want)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                assert!(diff <= 1e-5, "{what}: max abs difference {diff}");
            }
        }
    }
}

#[test]
fn a_corrupt_leaf_ends_the_job_with_one_error_naming_a_rank() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    // The last byte of the file is the last leaf's last sample.
    let store = dir.join("ml.przs");
    let mut bytes = std::fs::read(&store).unwrap();
    *bytes.last_mut().unwrap() ^= 0xff;
    std::fs::write(dir.join("bad.przs"), &bytes).unwrap();
    for schedule in ["tiles", "leaves"] {
        let mut args = vec![
            "render",
            "bad.przs",
            "-o",
            "bad.exr",
            "--schedule",
            schedule,
        ];
        args.extend(VIEW);
        let run = mpirun(dir, 3, &args);
        assert!(!run.status.success(), "{schedule}: exit status 0");
        let errors: Vec<&str> = run
            .stderr
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect();
        assert_eq!(errors.len(), 1, "{schedule}: {:?}", run.stderr);
        let line = errors[0];
        assert!(
            line.starts_with("error: rank ") && line.contains("bad.przs"),
            "{schedule}: {line}"
        );
        assert!(
            line.to_lowercase().contains("checksum"),
            "{schedule}: {line}"
        );
        assert!(
            !dir.join("bad.exr").exists(),
            "{schedule}: an image was written"
        );
    }
}

#[test]
fn rays_in_a_leaf_boundary_plane_count_once_on_every_rank_count() {
    // A constant 65^3 volume with leaves of 16, at an odd width: the centre column's rays lie
    // in the plane i = 32, a leaf boundary (crates/sweep/src/lattice.rs). Seen about x, every
    // column inside the grid has the same chord, so column 48 must equal its neighbours.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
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
    let (w, _, want) = read_exr(&dir.join("single.exr"));
    let at = |img: &[f32], x: usize, y: usize| img[(y * w as usize + x) * 4 + 3];
    for y in 30..67 {
        let (l, c, r) = (at(&want, 47, y), at(&want, 48, y), at(&want, 49, y));
        assert!(c > 0.3, "row {y}: centre alpha {c}");
        assert!(
            (c - l).abs() <= 1e-5 && (c - r).abs() <= 1e-5,
            "row {y}: {l} {c} {r}"
        );
    }
    for schedule in ["tiles", "leaves"] {
        let image = format!("c3-{schedule}.exr");
        let mut args = vec!["render", "c.przs", "-o", &image, "--schedule", schedule];
        args.extend(view);
        let run = mpirun(dir, 3, &args);
        assert!(run.status.success(), "{schedule}: {}", run.stderr);
        let (_, _, got) = read_exr(&dir.join(&image));
        let diff = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(diff <= 1e-5, "mpirun -n 3 {schedule}: {diff}");
    }
}

#[test]
fn an_orbit_gives_the_single_process_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    let mut single = vec!["render", "ml.przs", "-o", "one.exr", "--orbit", "5"];
    single.extend(VIEW);
    run_ok(dir, &single);
    for (ranks, schedule) in [(2, "tiles"), (3, "leaves")] {
        let mut args = vec![
            "render",
            "ml.przs",
            "-o",
            "many.exr",
            "--orbit",
            "5",
            "--schedule",
            schedule,
            "--stats",
            "many.json",
        ];
        args.extend(VIEW);
        let run = mpirun(dir, ranks, &args);
        assert!(run.status.success(), "{ranks} ranks: {}", run.stderr);
        for f in 0..5 {
            let (w, h, a) = read_exr(&dir.join(format!("one_{f:04}.exr")));
            let (w2, h2, b) = read_exr(&dir.join(format!("many_{f:04}.exr")));
            assert_eq!((w, h), (w2, h2));
            let diff = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(
                diff <= 1e-5,
                "{ranks} ranks {schedule}, frame {f}: differs by {diff}"
            );
        }
        assert!(!dir.join("many.exr").exists(), "no unnumbered image");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("many.json")).unwrap()).unwrap();
        assert_eq!(json["ranks"], ranks);
        assert_eq!(json["orbit"], 5);
        assert_eq!(json["frames"].as_array().map(Vec::len), Some(5));
    }
}

#[test]
fn an_orbit_failing_part_way_leaves_no_frame() {
    // As in tests/orbit.rs: frame 0 (zoomed on the middle of a row of 8 leaves) does not
    // read the damaged last leaf, frame 1 (a quarter turn) does; frame 0's file must go too.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    run_ok(
        dir,
        &[
            "generate",
            "ml",
            "--dims",
            "65,9,9",
            "--leaf-size",
            "8",
            "--output",
            "row.przs",
        ],
    );
    let mut bytes = std::fs::read(dir.join("row.przs")).unwrap();
    *bytes.last_mut().unwrap() ^= 0xff;
    let work = dir.join("work");
    std::fs::create_dir(&work).unwrap();
    std::fs::write(work.join("bad.przs"), &bytes).unwrap();
    let args = [
        "render", "bad.przs", "-o", "f.png", "--size", "48x48", "--zoom", "4", "--tf", TF,
        "--orbit", "4", "--stats", "f.json",
    ];
    let run = mpirun(&work, 3, &args);
    assert!(!run.status.success());
    let errors: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("error:"))
        .collect();
    assert_eq!(errors.len(), 1, "{}", run.stderr);
    assert!(errors[0].contains("checksum"), "{}", errors[0]);
    let left: Vec<String> = std::fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with(".mpirun-"))
        .collect();
    assert_eq!(left, ["bad.przs"], "no frame, no stats, no temp file");
}

/// The `error:` lines of a run's stderr.
fn error_lines(run: &Run) -> Vec<&str> {
    run.stderr
        .lines()
        .filter(|l| l.starts_with("error:"))
        .collect()
}

/// A render of ml.przs to `image` with `fault` injected (`PRZSWEEP_FAULT`, a test hook of the
/// binary) and a 2-second stall limit, on 3 ranks; the run and how long it took.
fn faulty_render(
    dir: &Path,
    launcher: &[&str],
    fault: &str,
    image: &str,
    strategy: [&str; 2],
) -> (Run, Duration) {
    let mut args = vec![
        "render",
        "ml.przs",
        "-o",
        image,
        "--assignment",
        strategy[0],
        "--compositing",
        strategy[1],
    ];
    args.extend(VIEW);
    let env = [("PRZSWEEP_FAULT", fault), ("PRZSWEEP_STALL_SECONDS", "2")];
    let start = Instant::now();
    let run = mpirun_with(dir, launcher, &env, 3, &args);
    (run, start.elapsed())
}

#[test]
fn a_worker_stuck_inside_an_item_is_named_within_the_stall_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    // Static assignment with direct-send: rank 2 owes rank 0 only its region at the end, so
    // only its own watchdog (or its missing heartbeats) can tell that it is stuck.
    for strategy in [["static", "direct-send"], ["dynamic", "gather"]] {
        let (run, took) = faulty_render(dir, &[], "stall:2", "stuck.exr", strategy);
        assert!(!run.status.success(), "{strategy:?}: exit status 0");
        let errors = error_lines(&run);
        assert_eq!(errors.len(), 1, "{strategy:?}: {:?}", run.stderr);
        assert!(
            errors[0].starts_with("error: rank 2: stuck inside work item "),
            "{strategy:?}: {}",
            errors[0]
        );
        assert!(
            took < Duration::from_secs(30),
            "{strategy:?}: took {took:?}"
        );
        assert!(
            !dir.join("stuck.exr").exists(),
            "{strategy:?}: image written"
        );
    }
}

#[test]
fn a_frozen_worker_is_named_by_rank_0() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    // SIGSTOP inside its first item: rank 1 sends nothing more, not even heartbeats, and the
    // launcher sees no exit. Under gather rank 0's silence check names it; under direct-send
    // rank 2's piece for rank 1's region may go unreceived first, and rank 2 names rank 1.
    for strategy in [["dynamic", "gather"], ["static", "direct-send"]] {
        let (run, took) = faulty_render(dir, &[], "freeze:1", "frozen.exr", strategy);
        assert!(!run.status.success(), "{strategy:?}: exit status 0");
        let errors = error_lines(&run);
        assert_eq!(errors.len(), 1, "{strategy:?}: {:?}", run.stderr);
        let line = errors[0];
        assert!(
            line.starts_with("error: rank 1: ") && line.contains("lost"),
            "{strategy:?}: {line}"
        );
        if strategy[1] == "gather" {
            assert!(
                line.starts_with("error: rank 1: sent nothing for "),
                "{line}"
            );
        }
        assert!(
            took < Duration::from_secs(30),
            "{strategy:?}: took {took:?}"
        );
        assert!(
            !dir.join("frozen.exr").exists(),
            "{strategy:?}: image written"
        );
    }
}

#[test]
fn a_killed_worker_ends_the_job_without_an_image_and_any_error_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir, "ml.przs");
    if !mpi_usable(dir) {
        return;
    }
    // SIGKILL inside rank 1's first item. MPICH's launcher then ends the other ranks itself,
    // with or without -disable-auto-cleanup (README, "Lost ranks"), so rank 0 may have no
    // chance to speak; whatever it says must name rank 1, and the job must end, in bounded
    // time, with no image.
    for launcher in [&[][..], &["-disable-auto-cleanup"][..]] {
        let (run, took) =
            faulty_render(dir, launcher, "kill:1", "killed.exr", ["dynamic", "gather"]);
        assert!(!run.status.success(), "{launcher:?}: exit status 0");
        let errors = error_lines(&run);
        assert!(errors.len() <= 1, "{launcher:?}: {:?}", run.stderr);
        if let Some(line) = errors.first() {
            assert!(line.starts_with("error: rank 1: "), "{launcher:?}: {line}");
        }
        assert!(
            took < Duration::from_secs(30),
            "{launcher:?}: took {took:?}"
        );
        assert!(
            !dir.join("killed.exr").exists(),
            "{launcher:?}: image written"
        );
    }
}
