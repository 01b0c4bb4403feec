//! `mpirun -n N przsweep render` end to end (SPEC.md section 7): the image is the single-process
//! image for 1-4 ranks and both schedules, and a corrupt leaf ends the job with one `error:` line
//! naming a rank and the checksum problem, within a bounded time and with no image left behind.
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
    let out_path = dir.join(format!(".mpirun-{ranks}.out"));
    let err_path = dir.join(format!(".mpirun-{ranks}.err"));
    let mut child = Command::new("mpirun")
        .arg("-n")
        .arg(ranks.to_string())
        .arg(bin())
        .args(args)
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
