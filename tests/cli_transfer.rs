//! `przsweep render` with presets, colour maps, opacities, transfer-function files, the
//! default transfer function, the empty-image warning and the PNG output flags.

mod support;

use std::path::Path;
use support::{ml_store, read_json, run, write};

/// A Marschner-Lobb store `ml.przs` (u8, values 0..=255) in `dir`.
fn make_store(dir: &Path) {
    ml_store(dir, "ml.przs", "20,18,16", Some("8"));
}

/// Renders `ml.przs` at 48x40 with `extra` flags and --stats, returning (stderr, stats).
fn render(dir: &Path, out: &str, extra: &[&str]) -> (String, serde_json::Value) {
    let mut args = vec![
        "render", "ml.przs", "--size", "48x40", "--quiet", "--output", out, "--stats", "s.json",
    ];
    args.extend_from_slice(extra);
    let o = run(dir, &args);
    assert!(o.status.success(), "{args:?}: {}", o.stderr);
    (o.stderr, read_json(&dir.join("s.json")))
}

/// The bad case's single `error:` line, checked to name `name`, with no output written.
fn fails(dir: &Path, extra: &[&str], name: &str) {
    let mut args = vec![
        "render", "ml.przs", "--size", "16x16", "--output", "bad.png",
    ];
    args.extend_from_slice(extra);
    let o = run(dir, &args);
    let stderr = &o.stderr;
    assert!(!o.status.success(), "{args:?} succeeded");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: {stderr}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(name),
        "{args:?}: {stderr}"
    );
    assert!(!dir.join("bad.png").exists());
}

#[test]
fn a_transfer_function_missing_the_data_warns_once_and_still_renders() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    let (stderr, stats) = render(dir, "empty.png", &["--tf", "300:1,1,1,1;400:1,1,1,1"]);
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].starts_with("warning: ") && lines[0].contains("ml.przs"),
        "{stderr}"
    );
    assert!(
        lines[0].contains("[0, 255]") || lines[0].contains("value range ["),
        "{stderr}"
    );
    assert!(dir.join("empty.png").exists());
    assert_eq!(stats["transfer_function"]["source"], "command line");
    // A function that reaches the data gives no warning.
    let (stderr, stats) = render(dir, "ramp.png", &["--tf-preset", "ramp"]);
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(stats["transfer_function"]["source"], "preset");
}

#[test]
fn a_mip_warns_on_a_black_colour_not_on_zero_extinction() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    // Zero extinction everywhere: empty as a composite, but a mip shows the colour.
    let grey = ["--mode", "mip", "--tf", "0:0,0,0,0;255:1,1,1,0"];
    let (stderr, _) = render(dir, "mip.png", &grey);
    assert!(stderr.is_empty(), "{stderr}");
    let (stderr, _) = render(dir, "composite.png", &grey[2..]);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    // Black over the data range (white only above it): the mip is black.
    let black = ["--mode", "mip", "--tf", "0:0,0,0,1;255:0,0,0,1;300:1,1,1,1"];
    let (stderr, _) = render(dir, "black.png", &black);
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].starts_with("warning: ") && lines[0].contains("mip") && lines[0].contains("black"),
        "{stderr}"
    );
}

#[test]
fn the_default_is_written_to_stats_and_shows_something() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    let (stderr, stats) = render(dir, "default.png", &[]);
    assert!(stderr.is_empty(), "{stderr}");
    let tf = &stats["transfer_function"];
    assert_eq!(tf["source"], "default");
    let points = tf["points"].as_array().unwrap();
    assert!(points.len() >= 2);
    assert!(points[0][0].as_f64().unwrap() > 0.0);
    assert!(points.last().unwrap()[4].as_f64().unwrap() > 0.0);
    let img = image::open(dir.join("default.png")).unwrap().into_rgb8();
    assert!(img.pixels().any(|p| p.0 != [0, 0, 0]));
}

#[test]
fn opacity_on_the_command_line_is_converted() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    let tf = "0:0,0,0,0;255:1,1,1,0.5";
    let (_, stats) = render(
        dir,
        "o.png",
        &["--tf", tf, "--tf-alpha", "opacity", "--unit-distance", "2"],
    );
    let tau = stats["transfer_function"]["points"][1][4].as_f64().unwrap();
    assert!((tau - std::f64::consts::LN_2 / 2.0).abs() < 1e-12, "{tau}");
    fails(
        dir,
        &["--tf", tf, "--tf-alpha", "alpha"],
        "opacity, extinction",
    );
    fails(dir, &["--tf-alpha", "opacity"], "ml.przs");
    fails(
        dir,
        &["--tf", "0:0,0,0,0;255:1,1,1,1.5", "--tf-alpha", "opacity"],
        "ml.przs",
    );
}

#[test]
fn presets_colour_maps_files_and_scenes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    let (_, stats) = render(dir, "c.png", &["--colormap", "viridis"]);
    let first = &stats["transfer_function"]["points"][0];
    assert!((first[1].as_f64().unwrap() - 0.267004).abs() < 1e-9);
    write(
        dir,
        "bone.vp",
        b"1\n1\n0.1\n0.9\n0.2\n10\n4 0 0 255 0.5\n4 0 1 255 1\n8 0 0 0 0 255 1 1 1\n",
    );
    let (_, stats) = render(dir, "f.png", &["--tf-file", "bone.vp"]);
    assert_eq!(stats["transfer_function"]["source"], "file");
    std::fs::create_dir(dir.join("scenes")).unwrap();
    std::fs::copy(dir.join("bone.vp"), dir.join("scenes/bone.vp")).unwrap();
    write(dir, "scenes/file.toml", b"[transfer]\nfile = \"bone.vp\"\n");
    let (_, stats) = render(dir, "g.png", &["--scene", "scenes/file.toml"]);
    assert_eq!(stats["transfer_function"]["source"], "file");
    write(
        dir,
        "scenes/cmap.toml",
        b"[transfer]\ncolormap = \"magma\"\nopacity = [[100, 0], [255, 0.4]]\n",
    );
    let (_, stats) = render(dir, "h.png", &["--scene", "scenes/cmap.toml"]);
    assert_eq!(stats["transfer_function"]["source"], "scene");
    // Bad files and names: one error line naming the culprit.
    write(dir, "bad.vp", b"1\n2\n");
    fails(dir, &["--tf-file", "bad.vp"], "bad.vp");
    write(dir, "bad.json", b"{\"RGBPoints\": [1, 2]}");
    fails(dir, &["--tf-file", "bad.json"], "bad.json");
    fails(dir, &["--tf-preset", "CT-Nope"], "CT-Bone");
    fails(dir, &["--colormap", "jet"], "viridis");
    fails(
        dir,
        &["--colormap", "viridis", "--tf-preset", "ramp"],
        "exclude",
    );
    write(
        dir,
        "scenes/badfile.toml",
        b"[transfer]\nfile = \"none.json\"\n",
    );
    fails(dir, &["--scene", "scenes/badfile.toml"], "none.json");
}

#[test]
fn transparent_16_bit_and_legend_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    render(dir, "t.png", &["--tf-preset", "ramp", "--transparent"]);
    let t = image::open(dir.join("t.png")).unwrap();
    assert_eq!(t.color(), image::ColorType::Rgba8);
    let t = t.into_rgba8();
    // Corners are empty space: alpha 0; the middle sees the volume.
    assert_eq!(t.get_pixel(0, 0).0[3], 0);
    assert!(t.get_pixel(24, 20).0[3] > 0);
    render(dir, "d.png", &["--tf-preset", "ramp", "--png16"]);
    assert_eq!(
        image::open(dir.join("d.png")).unwrap().color(),
        image::ColorType::Rgb16
    );
    render(dir, "plain.png", &["--colormap", "magma"]);
    render(dir, "legend.png", &["--colormap", "magma", "--legend"]);
    let plain = image::open(dir.join("plain.png")).unwrap().into_rgb8();
    let legend = image::open(dir.join("legend.png")).unwrap().into_rgb8();
    // The legend bar's top is magma's last colour, at the right edge.
    let top = legend.get_pixel(48 - 4 - 2 - 3, 4).0;
    assert_eq!(top, [252, 253, 191], "{top:?}");
    assert_ne!(plain.get_pixel(48 - 4 - 2 - 3, 4).0, top);
    assert!(legend.pixels().any(|p| p.0 == [255, 255, 255]));
}

#[test]
fn a_shifted_preset_moves_along_the_values() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_store(dir);
    // MR-Default over 0..1024; shifted by -300 its control points move down by 300, in the
    // --stats points as in a scene's `shift`.
    let (_, plain) = render(dir, "p.png", &["--tf-preset", "MR-Default"]);
    let (_, moved) = render(
        dir,
        "m.png",
        &["--tf-preset", "MR-Default", "--tf-shift", "-300"],
    );
    let values = |s: &serde_json::Value| -> Vec<f64> {
        s["transfer_function"]["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p[0].as_f64().unwrap())
            .collect()
    };
    let (a, b) = (values(&plain), values(&moved));
    assert_eq!(a.len(), b.len());
    assert!(
        a.iter().zip(&b).all(|(x, y)| (x - 300.0 - y).abs() < 1e-9),
        "{a:?} {b:?}"
    );
    assert_ne!(
        std::fs::read(dir.join("p.png")).unwrap(),
        std::fs::read(dir.join("m.png")).unwrap()
    );
    write(
        dir,
        "s.toml",
        b"[transfer]\npreset = \"MR-Default\"\nshift = -300\n",
    );
    let (_, scene) = render(dir, "s.png", &["--scene", "s.toml"]);
    assert_eq!(values(&scene), b);
    fails(
        dir,
        &["--tf-shift", "5"],
        "--tf-shift goes with --tf-preset",
    );
    fails(
        dir,
        &["--tf-preset", "CT-Bone", "--tf-shift", "inf"],
        "--tf-shift",
    );
}
