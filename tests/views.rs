//! Named views (`--view`, `[camera] view`) and `--fit` through the binary: a marker blob to the
//! subject's left, front and top lands on the side of the image anatomy says in each of the six
//! views, for an RAS and an LPS NRRD of the same world volume (which render alike); `--rotate`
//! turns a named view about the image's axes; `--fit` makes a small off-centre visible region
//! fill the image.

mod support;

use std::path::Path;
use support::{max_abs_diff, read_image, run, run_ok};

/// Writes an attached NRRD of f32 samples `f(i, j, k)` in `space` with identity directions.
fn write_nrrd(path: &Path, dims: [usize; 3], space: &str, f: impl Fn(usize, usize, usize) -> f32) {
    let mut bytes = format!(
        "NRRD0004\ntype: float\ndimension: 3\nspace: {space}\nsizes: {} {} {}\n\
         space directions: (1,0,0) (0,1,0) (0,0,1)\nendian: little\nencoding: raw\n\
         space origin: (0,0,0)\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                bytes.extend(f(i, j, k).to_le_bytes());
            }
        }
    }
    std::fs::write(path, bytes).unwrap();
}

/// The alpha-weighted centre of an image, relative to the image centre, in pixels (x right,
/// y up).
fn centroid(pixels: &[f32], width: usize) -> (f64, f64) {
    let height = pixels.len() / 4 / width;
    let (mut sx, mut sy, mut sa) = (0.0, 0.0, 0.0);
    for (n, px) in pixels.chunks(4).enumerate() {
        let a = px[3] as f64;
        sx += a * ((n % width) as f64 + 0.5 - width as f64 / 2.0);
        sy += a * (height as f64 / 2.0 - (n / width) as f64 - 0.5);
        sa += a;
    }
    assert!(sa > 1.0, "the marker is visible");
    (sx / sa, sy / sa)
}

const DIMS: [usize; 3] = [21, 17, 13];

/// The marker in RAS grid coordinates: left (small i), anterior (large j), superior (large k)
/// of the centre (10, 8, 6).
fn marker_ras(i: usize, j: usize, k: usize) -> f32 {
    let d2 = (i as f64 - 4.0).powi(2) + (j as f64 - 12.0).powi(2) + (k as f64 - 9.0).powi(2);
    (-d2 / 4.0).exp() as f32
}

#[test]
fn a_left_anterior_superior_marker_lands_where_anatomy_says() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let [nx, ny, _] = DIMS;
    write_nrrd(
        &dir.join("ras.nrrd"),
        DIMS,
        "right-anterior-superior",
        marker_ras,
    );
    // The same world volume stored LPS: index i runs to the left, j to the back.
    write_nrrd(
        &dir.join("lps.nrrd"),
        DIMS,
        "left-posterior-superior",
        |i, j, k| marker_ras(nx - 1 - i, ny - 1 - j, k),
    );
    // Facing the subject their left is on the viewer's right; from behind, on the left; from
    // their left side their front points left, from their right side right; from above
    // (posterior up, as 3D Slicer) their left is right and their front down; from below
    // (anterior up) their left is right and their front up. (right half?, top half?)
    let expected = [
        ("anterior", (true, true)),
        ("posterior", (false, true)),
        ("left", (false, true)),
        ("right", (true, true)),
        ("superior", (true, false)),
        ("inferior", (true, true)),
    ];
    let tf = "0.05:1,1,1,0;1:1,1,1,3";
    for (view, (right, top)) in expected {
        let mut images = Vec::new();
        for file in ["ras.nrrd", "lps.nrrd"] {
            let out = format!("{view}-{file}.exr");
            run_ok(
                dir,
                &[
                    "render", file, "-o", &out, "--view", view, "--size", "64x64", "--tf", tf,
                ],
            );
            let pic = read_image(&dir.join(&out));
            let (pixels, w) = (pic.rgba, pic.width);
            let (cx, cy) = centroid(&pixels, w);
            assert_eq!(
                (cx > 2.0, cy > 2.0),
                (right, top),
                "{view} {file}: centroid {cx:.1}, {cy:.1}"
            );
            assert!(
                cx.abs() > 2.0 && cy.abs() > 2.0,
                "{view} {file}: {cx}, {cy}"
            );
            images.push(pixels);
        }
        let diff = max_abs_diff(&images[0], &images[1]);
        assert!(diff < 1e-4, "{view}: RAS and LPS files differ by {diff}");
    }
}

#[test]
fn rotate_turns_a_named_view_and_the_scene_names_one() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    write_nrrd(&dir.join("v.nrrd"), DIMS, "RAS", marker_ras);
    let common = ["--size", "48x40", "--tf", "0.05:1,0.5,0.2,0;1:1,1,1,2"];
    let render = |out: &str, extra: &[&str]| {
        let mut args = vec!["render", "v.nrrd", "-o", out];
        args.extend(common);
        args.extend(extra);
        run_ok(dir, &args);
        read_image(&dir.join(out)).rgba
    };
    // A quarter turn about the image's vertical brings the subject's right side to the viewer.
    let turned = render("a.exr", &["--view", "anterior", "--rotate", "0,90,0"]);
    assert_eq!(turned, render("r.exr", &["--view", "right"]));
    assert_ne!(turned, render("a0.exr", &["--view", "anterior"]));
    // The scene key, and the flag over it.
    std::fs::write(dir.join("s.toml"), "[camera]\nview = \"left\"\n").unwrap();
    let left = render("l.exr", &["--view", "left"]);
    assert_eq!(render("s.exr", &["--scene", "s.toml"]), left);
    let over = render("o.exr", &["--scene", "s.toml", "--view", "right"]);
    assert_eq!(over, render("r2.exr", &["--view", "right"]));
    // A bad name is one error line naming the choices.
    let out = run(dir, &["render", "v.nrrd", "-o", "x.png", "--view", "top"]);
    let err = &out.stderr;
    assert!(!out.status.success() && err.lines().count() == 1, "{err}");
    assert!(err.contains("superior"), "{err}");
    assert!(!dir.join("x.png").exists());
}

/// The bounding rectangle (x0, x1, y0, y1) of the pixels with alpha above 1e-4.
fn alpha_rect(pixels: &[f32], width: usize) -> (usize, usize, usize, usize) {
    let mut r = (usize::MAX, 0, usize::MAX, 0);
    for (n, px) in pixels.chunks(4).enumerate() {
        if px[3] > 1e-4 {
            let (x, y) = (n % width, n / width);
            r = (r.0.min(x), r.1.max(x), r.2.min(y), r.3.max(y));
        }
    }
    r
}

#[test]
fn fit_fills_the_image_with_a_small_off_centre_region() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // 41^3 vertices, leaves of 8: non-zero only strictly inside the cells
    // [24, 32) x [8, 16) x [24, 32), one leaf off the centre.
    let inside = |v: usize, lo: usize| v > lo && v < lo + 8;
    write_nrrd(&dir.join("v.nrrd"), [41; 3], "RAS", |i, j, k| {
        if inside(i, 24) && inside(j, 8) && inside(k, 24) {
            1.0
        } else {
            0.0
        }
    });
    let (w, h) = (120usize, 90usize);
    // Face on, the region's silhouette edges are its faces, where the field rises within a
    // pixel; turned, its extreme points are the box's corners, where it rises slowly.
    for (rotate, min_fill) in [("0,0,0", 0.87), ("25,-40,10", 0.7)] {
        let args = |out: &'static str, fit: bool| {
            let mut v = vec![
                "render",
                "v.nrrd",
                "-o",
                out,
                "--leaf-size",
                "8",
                "--size",
                "120x90",
                "--rotate",
                rotate,
                "--tf",
                "0:1,1,1,0;1:1,1,1,20",
            ];
            if fit {
                v.push("--fit");
            }
            v
        };
        run_ok(dir, &args("plain.exr", false));
        run_ok(dir, &args("fit.exr", true));
        let plain = read_image(&dir.join("plain.exr")).rgba;
        let fit = read_image(&dir.join("fit.exr")).rgba;
        let (x0, x1, y0, y1) = alpha_rect(&plain, w);
        assert!(
            x1 - x0 < w / 3 && y1 - y0 < h / 3,
            "{rotate}: small without --fit"
        );
        let (x0, x1, y0, y1) = alpha_rect(&fit, w);
        // Centred (to a few pixels of the leaf's silhouette) ...
        let (cx, cy) = ((x0 + x1 + 1) as f64 / 2.0, (y0 + y1 + 1) as f64 / 2.0);
        assert!((cx - w as f64 / 2.0).abs() <= 3.0, "{rotate}: x {x0}..{x1}");
        assert!((cy - h as f64 / 2.0).abs() <= 3.0, "{rotate}: y {y0}..{y1}");
        // ... and filling 90% of the limiting side, inside the 5% margins.
        let fill = ((x1 - x0 + 1) as f64 / w as f64).max((y1 - y0 + 1) as f64 / h as f64);
        assert!(fill > min_fill && fill <= 0.91, "{rotate}: fills {fill}");
        assert!(
            x0 >= 4 && y0 >= 3 && x1 < w - 4 && y1 < h - 3,
            "{rotate}: {x0} {x1} {y0} {y1}"
        );
    }
}

#[test]
fn every_example_scene_parses() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            przsweep_sweep::scene::Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 10, "{n} scenes in {}", dir.display());
}
