//! `przsweep render --orbit N` through the binary: the frame files and their names, frame 0
//! is the plain render, frame N/4 of an unrotated view is the render at `--rotate 0,90,0`,
//! --stats of an orbit, bad N refused with one `error:` line, and a failure part-way through
//! leaves no frame and no temp file behind. (The same frames under `mpirun`: tests/mpi.rs.)

mod support;

use support::{ml_store, names, read_image, read_json, run, run_ok};

/// A transfer function that is non-zero on every value, so every leaf is read.
const TF: &str = "0:0.2,0.5,1,0.02;255:1,0.6,0.2,0.06";

#[test]
fn frames_are_numbered_and_match_plain_renders() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "ml.przs", "30,26,22", Some("8"));
    let view = ["--size", "64x48", "--tf", TF];
    let mut args = vec!["render", "ml.przs", "-o", "turn.exr", "--orbit", "8"];
    args.extend(view);
    args.extend(["--stats", "turn.json"]);
    run_ok(dir, &args);
    let names: Vec<String> = (0..8).map(|f| format!("turn_{f:04}.exr")).collect();
    let mut want = names.clone();
    want.extend(["ml.przs".into(), "turn.json".into()]);
    want.sort();
    assert_eq!(
        support::names(dir),
        want,
        "exactly the frames and the stats"
    );
    // Frame 0 is the plain render; frame 2 of 8 (90 degrees) the render at rotate 0,90,0.
    for (frame, rotate) in [(0, "0,0,0"), (2, "0,90,0"), (4, "0,180,0")] {
        let mut args = vec!["render", "ml.przs", "-o", "plain.exr", "--rotate", rotate];
        args.extend(view);
        run_ok(dir, &args);
        let plain = read_image(&dir.join("plain.exr")).rgba;
        let turned = read_image(&dir.join(&names[frame])).rgba;
        assert_eq!(plain, turned, "frame {frame} against --rotate {rotate}");
    }
    // Frames differ from one another (the volume is not symmetric).
    assert_ne!(
        read_image(&dir.join(&names[1])).rgba,
        read_image(&dir.join(&names[0])).rgba
    );
    let json = read_json(&dir.join("turn.json"));
    assert_eq!(json["orbit"], 8);
    let frames = json["frames"].as_array().expect("frames");
    assert_eq!(frames.len(), 8);
    let mut crossings = 0;
    for (f, record) in frames.iter().enumerate() {
        assert_eq!(record["frame"], f);
        assert!(record["seconds"].as_f64().is_some_and(|s| s > 0.0));
        crossings += record["crossings"].as_u64().unwrap();
    }
    assert_eq!(json["crossings"].as_u64(), Some(crossings));
    let per_frame: f64 = frames.iter().map(|r| r["seconds"].as_f64().unwrap()).sum();
    assert!(json["seconds"].as_f64().unwrap() >= per_frame);
}

#[test]
fn a_named_view_is_the_base_of_the_turn() {
    // Frame N/4 turns the anterior view by 90 degrees about the screen's vertical: the right
    // view.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "ml.przs", "24,20,18", Some("8"));
    let view = ["--size", "40x40", "--tf", TF];
    let mut args = vec!["render", "ml.przs", "-o", "t.exr", "--orbit", "4", "--view"];
    args.extend(["anterior"]);
    args.extend(view);
    run_ok(dir, &args);
    let mut args = vec!["render", "ml.przs", "-o", "r.exr", "--view", "right"];
    args.extend(view);
    run_ok(dir, &args);
    assert_eq!(
        read_image(&dir.join("t_0001.exr")).rgba,
        read_image(&dir.join("r.exr")).rgba
    );
}

#[test]
fn bad_frame_counts_are_one_error_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "ml.przs", "16,16,16", Some("8"));
    for (n, says) in [
        ("0", "at least 1"),
        ("100001", "at most 100000"),
        ("99999999999999", "at most"),
        ("-3", "error:"),
        ("many", "error:"),
    ] {
        let out = run(dir, &["render", "ml.przs", "-o", "o.png", "--orbit", n]);
        assert!(!out.status.success(), "--orbit {n}");
        let err = &out.stderr;
        assert_eq!(err.lines().count(), 1, "--orbit {n}: {err}");
        assert!(
            err.starts_with("error:") && err.contains(says),
            "--orbit {n}: {err}"
        );
    }
    assert_eq!(names(dir), ["ml.przs"]);
}

#[test]
fn a_failure_part_way_leaves_no_frame() {
    // A row of 8 leaves along x. Zoomed in 4x, frame 0 (looking down z) sees only the middle
    // leaves; frame 1 (a quarter turn, looking along x) sees them all, the last one included,
    // whose checksum fails: frame 0 was written by then and must go too.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "row.przs", "65,9,9", Some("8"));
    let store = dir.join("row.przs");
    let mut bytes = std::fs::read(&store).unwrap();
    // The last byte of the file is the last leaf's last sample.
    *bytes.last_mut().unwrap() ^= 0xff;
    std::fs::write(dir.join("bad.przs"), &bytes).unwrap();
    std::fs::remove_file(&store).unwrap();
    let args = [
        "render", "bad.przs", "-o", "f.png", "--size", "48x48", "--zoom", "4", "--tf", TF,
        "--stats", "f.json",
    ];
    // The plain render (frame 0's view) does not touch the damaged leaf.
    run_ok(dir, &args);
    std::fs::remove_file(dir.join("f.png")).unwrap();
    std::fs::remove_file(dir.join("f.json")).unwrap();
    let mut orbit = args.to_vec();
    orbit.extend(["--orbit", "4"]);
    let out = run(dir, &orbit);
    assert!(!out.status.success());
    let err = &out.stderr;
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error:") && err.contains("bad.przs"),
        "{err}"
    );
    assert!(err.to_lowercase().contains("checksum"), "{err}");
    assert_eq!(names(dir), ["bad.przs"], "no frame, no stats, no temp file");
}

#[test]
fn a_frame_target_that_cannot_be_written_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "ml.przs", "16,16,16", Some("8"));
    std::fs::create_dir(dir.join("o_0002.png")).unwrap();
    let out = run(dir, &["render", "ml.przs", "-o", "o.png", "--orbit", "3"]);
    assert!(!out.status.success());
    let err = &out.stderr;
    assert!(
        err.starts_with("error:") && err.contains("o_0002.png"),
        "{err}"
    );
    assert_eq!(names(dir), ["ml.przs", "o_0002.png"]);
}
