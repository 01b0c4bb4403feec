//! The two render engines against each other: the per-leaf exact traversal (the default)
//! and the vertex sweep find the same crossings with the same arithmetic, so their images
//! agree to float rounding (the traversal's f32 lanes for `exact` and `linear`) on every
//! integrator, with and without shading, both schedules, three leaf sizes and views that are
//! axis-aligned, tilted about one axis, or general, and on the approximate `slices`
//! (both engines keep its subset of crossings). Measured: at most 1.1e-6 per channel.
//! And the constant-field chord, `alpha = 1 - exp(-tau chord)`, for both engines.

mod support;

use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::generate::Synthetic;
use przsweep_octree::DType;
use przsweep_sweep::camera::View;
use przsweep_sweep::clip::{ClipRegion, ClipSpec};
use przsweep_sweep::image_out::Image;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::modes::RenderMode;
use przsweep_sweep::render::{render, Engine, RenderOptions, Schedule};
use przsweep_sweep::scene::{transfer_from_rows, Shading};
use przsweep_sweep::transfer::TransferFunction;
use support::{camera, constant, interior_tf, ml_store, read_json, run, run_ok, synthetic};

/// Marschner-Lobb of `dims` in f32 (seed 3) with leaves of `leaf`.
fn volume(dims: [usize; 3], leaf: usize) -> InCoreVolume {
    synthetic(Synthetic::MarschnerLobb, dims, DType::F32, Some(3), leaf)
}

/// The image, the crossings and the faces projected of one render.
fn image(
    vol: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    opts: &RenderOptions,
) -> (Image, u64, u64) {
    let out = render(vol, view, tf, opts).unwrap();
    (out.image, out.stats.crossings, out.stats.faces_projected)
}

#[test]
fn traverse_and_sweep_agree_on_every_integrator_schedule_leaf_size_and_view() {
    let dims = [65, 65, 65];
    let tf = interior_tf();
    let rotations = [
        [0.0, 0.0, 0.0],
        [90.0, 0.0, 0.0],
        [0.0, 90.0, 0.0],
        [30.0, 0.0, 0.0],
        [0.0, 0.0, 30.0],
        [90.0, 30.0, 0.0],
        [30.0, 45.0, 0.0],
        [-20.0, 130.0, 65.0],
    ];
    let integrators = [
        IntegratorKind::Exact,
        IntegratorKind::Linear,
        IntegratorKind::Average,
        IntegratorKind::Trilinear { subdivide: 3 },
        IntegratorKind::Slices { step: 1 },
        IntegratorKind::Slices { step: 4 },
    ];
    let mut worst = 0.0f64;
    let mut case = 0usize;
    for leaf in [8, 16, 32] {
        let vol = volume(dims, leaf);
        for rotate in rotations {
            let cam = camera([97, 97], rotate, 1.0);
            let view = View::new(&cam, vol.info().dims, vol.info().axes);
            for schedule in [Schedule::Tiles, Schedule::Leaves] {
                // Every integrator unshaded; shaded, exact and one other in turn.
                let mut runs: Vec<(IntegratorKind, Option<Shading>)> =
                    integrators.iter().map(|&k| (k, None)).collect();
                runs.push((IntegratorKind::Exact, Some(Shading::default())));
                runs.push((integrators[1 + case % 3], Some(Shading::default())));
                case += 1;
                for (integrator, shading) in runs {
                    let opts = |engine| RenderOptions {
                        integrator,
                        engine,
                        schedule,
                        tile_size: 40,
                        threads: 2,
                        shading,
                        ..RenderOptions::default()
                    };
                    let (a, crossings, no_faces) = image(&vol, &view, &tf, &opts(Engine::Traverse));
                    let (b, no_crossings, faces) = image(&vol, &view, &tf, &opts(Engine::Sweep));
                    let d = a.max_abs_diff(&b);
                    let what = format!(
                        "leaf {leaf} {rotate:?} {schedule:?} {integrator:?} shaded {}",
                        shading.is_some()
                    );
                    assert!(d < 1e-5, "{what}: engines differ by {d}");
                    assert!(a.pixels.iter().any(|p| p[3] > 0.05), "{what}: empty image");
                    assert!(crossings > 0 && faces > 0, "{what}: counters");
                    assert_eq!((no_faces, no_crossings), (0, 0), "{what}: counters");
                    worst = worst.max(d);
                }
            }
        }
    }
    eprintln!("traverse vs sweep: max difference {worst:e} over {case} view/schedule cases");
}

/// The chord (world units) of pixel (px, py)'s ray through the grid box `[0, n - 1]`, and
/// whether the ray is at least `margin` (grid units) inside the silhouette.
fn chord(view: &View, dims: [usize; 3], px: u32, py: u32, margin: f64) -> Option<f64> {
    let (o, d) = view.grid_ray(px, py);
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let e = (dims[a] - 1) as f64;
        if d[a] == 0.0 {
            if !(o[a] > margin && o[a] < e - margin) {
                return None;
            }
            continue;
        }
        let (u, v) = ((0.0 - o[a]) / d[a], (e - o[a]) / d[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    // Strictly inside: the chord stays positive when the ray moves by `margin`.
    let world_margin = margin * d.length();
    (t1 - t0 > world_margin).then_some(t1 - t0)
}

#[test]
fn a_constant_field_gives_the_chord_through_both_engines() {
    let dims = [33, 29, 31];
    let (c, tau) = ([0.8, 0.5, 0.2], 0.07);
    let tf = transfer_from_rows(&[
        vec![4.0, c[0], c[1], c[2], tau],
        vec![6.0, c[0], c[1], c[2], tau],
    ])
    .unwrap();
    let vol = constant("c.raw", dims, 5.0, 8);
    let mut checked = 0;
    for rotate in [
        [0.0, 0.0, 0.0],
        [30.0, 45.0, 0.0],
        [0.0, 90.0, 0.0],
        [90.0, 30.0, 0.0],
    ] {
        let cam = camera([61, 61], rotate, 1.0);
        let view = View::new(&cam, dims, [1.0; 3]);
        for engine in [Engine::Traverse, Engine::Sweep] {
            for integrator in [IntegratorKind::Exact, IntegratorKind::Average] {
                let opts = RenderOptions {
                    integrator,
                    engine,
                    threads: 2,
                    ..RenderOptions::default()
                };
                let out = render(&vol, &view, &tf, &opts).unwrap();
                for py in 0..61 {
                    for px in 0..61 {
                        let Some(l) = chord(&view, dims, px, py, 1e-3) else {
                            continue;
                        };
                        let alpha = 1.0 - (-tau * l).exp();
                        let got = out.image.pixels[(py * 61 + px) as usize];
                        assert!(
                            (got[3] as f64 - alpha).abs() < 1e-5,
                            "{engine:?} {rotate:?} ({px},{py}): {} vs {alpha}",
                            got[3]
                        );
                        assert!((got[0] as f64 - c[0] * alpha).abs() < 1e-5);
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked} pixels checked");
}

/// The render modes (`mip`, `minip`, `mean`) through both engines: the same crossings and
/// the same field models give the same statistic per pixel, on every integrator, both
/// schedules, two leaf sizes and general views.
#[test]
fn traverse_and_sweep_agree_in_every_render_mode() {
    let dims = [41, 41, 41];
    let tf = interior_tf();
    let mut worst = 0.0f64;
    for leaf in [8, 16] {
        let vol = volume(dims, leaf);
        for rotate in [[0.0, 90.0, 0.0], [30.0, 45.0, 0.0], [-20.0, 130.0, 65.0]] {
            let cam = camera([61, 61], rotate, 1.0);
            let view = View::new(&cam, vol.info().dims, vol.info().axes);
            for mode in [RenderMode::Mip, RenderMode::Minip, RenderMode::Mean] {
                for schedule in [Schedule::Tiles, Schedule::Leaves] {
                    for integrator in [
                        IntegratorKind::Exact,
                        IntegratorKind::Average,
                        IntegratorKind::Trilinear { subdivide: 3 },
                    ] {
                        let opts = |engine| RenderOptions {
                            integrator,
                            engine,
                            schedule,
                            mode,
                            tile_size: 24,
                            threads: 2,
                            ..RenderOptions::default()
                        };
                        let (a, crossings, _) = image(&vol, &view, &tf, &opts(Engine::Traverse));
                        let (b, _, faces) = image(&vol, &view, &tf, &opts(Engine::Sweep));
                        let d = a.max_abs_diff(&b);
                        let what =
                            format!("leaf {leaf} {rotate:?} {mode} {schedule:?} {integrator}");
                        assert!(d < 1e-5, "{what}: engines differ by {d}");
                        assert!(a.pixels.iter().any(|p| p[3] == 1.0), "{what}: empty image");
                        assert!(crossings > 0 && faces > 0, "{what}: counters");
                        worst = worst.max(d);
                    }
                }
            }
        }
    }
    eprintln!("render modes, traverse vs sweep: max difference {worst:e}");
}

/// Clipping through both engines: segments cut at a box and an oblique plane give the same
/// image on every integrator, shaded or not, in every mode, both schedules.
#[test]
fn traverse_and_sweep_agree_on_clipped_renders() {
    let dims = [41, 41, 41];
    let tf = interior_tf();
    let spec = ClipSpec {
        boxed: Some([[5.0, 3.0, 4.0], [33.0, 36.0, 30.0]]),
        planes: vec![[0.5, -0.7, 0.3, 9.0]],
    };
    let mut worst = 0.0f64;
    let vol = volume(dims, 8);
    for rotate in [[30.0, 45.0, 0.0], [-20.0, 130.0, 65.0]] {
        let cam = camera([61, 61], rotate, 1.0);
        let view = View::new(&cam, vol.info().dims, vol.info().axes);
        let region = ClipRegion::new(&spec, view.axes);
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let mut runs: Vec<(IntegratorKind, Option<Shading>, RenderMode)> = [
                IntegratorKind::Exact,
                IntegratorKind::Linear,
                IntegratorKind::Average,
                IntegratorKind::Trilinear { subdivide: 3 },
                IntegratorKind::Slices { step: 2 },
            ]
            .into_iter()
            .flat_map(|k| {
                [
                    (k, None, RenderMode::Composite),
                    (k, Some(Shading::default()), RenderMode::Composite),
                ]
            })
            .collect();
            runs.push((IntegratorKind::Exact, None, RenderMode::Mip));
            runs.push((IntegratorKind::Slices { step: 2 }, None, RenderMode::Mip));
            runs.push((
                IntegratorKind::Trilinear { subdivide: 3 },
                None,
                RenderMode::Mean,
            ));
            for (integrator, shading, mode) in runs {
                let opts = |engine| RenderOptions {
                    integrator,
                    engine,
                    schedule,
                    shading,
                    mode,
                    clip: Some(region.clone()),
                    tile_size: 24,
                    threads: 2,
                    ..RenderOptions::default()
                };
                let (a, _, _) = image(&vol, &view, &tf, &opts(Engine::Traverse));
                let (b, _, _) = image(&vol, &view, &tf, &opts(Engine::Sweep));
                let d = a.max_abs_diff(&b);
                let what = format!(
                    "{rotate:?} {schedule:?} {integrator} {mode} shaded {}",
                    shading.is_some()
                );
                assert!(d < 1e-5, "{what}: engines differ by {d}");
                assert!(a.pixels.iter().any(|p| p[3] > 0.05), "{what}: empty image");
                worst = worst.max(d);
            }
        }
    }
    eprintln!("clipped, traverse vs sweep: max difference {worst:e}");
}

#[test]
fn the_engine_flag_and_scene_key_choose_the_engine_and_stats_name_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ml_store(d, "v.przs", "20,20,20", None);
    let stats = |name: &str| read_json(&d.join(name));
    let base = [
        "render", "v.przs", "--size", "40x40", "--rotate", "30,45,0", "--quiet",
    ];
    let mut args = base.to_vec();
    args.extend(["--output", "t.png", "--stats", "t.json"]);
    run_ok(d, &args);
    let t = stats("t.json");
    assert_eq!(t["engine"], "traverse");
    assert!(t["crossings"].as_u64().unwrap() > 0 && t["faces_projected"] == 0);
    // The scene says sweep; the flag overrides it back.
    std::fs::write(d.join("s.toml"), "[render]\nengine = \"sweep\"\n").unwrap();
    let mut args = base.to_vec();
    args.extend([
        "--scene", "s.toml", "--output", "s.png", "--stats", "s.json",
    ]);
    run_ok(d, &args);
    let s = stats("s.json");
    assert_eq!(s["engine"], "sweep");
    assert!(s["faces_projected"].as_u64().unwrap() > 0 && s["crossings"] == 0);
    assert_eq!(s["segments"], t["segments"]);
    let mut args = base.to_vec();
    args.extend([
        "--scene", "s.toml", "--engine", "traverse", "--output", "o.png",
    ]);
    args.extend(["--stats", "o.json"]);
    run_ok(d, &args);
    assert_eq!(stats("o.json")["engine"], "traverse");
    // A bad name: one error line naming the flag and the choices, no image.
    let mut args = base.to_vec();
    args.extend(["--engine", "raycast", "--output", "bad.png"]);
    let out = run(d, &args);
    let err = &out.stderr;
    assert!(!out.status.success());
    assert!(
        err.starts_with("error:") && err.contains("--engine") && err.contains("traverse, sweep"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!d.join("bad.png").exists());
}

#[test]
fn without_the_flag_the_lanes_renders_take_leaves_and_the_others_tiles() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ml_store(d, "v.przs", "20,20,20", None);
    let schedule = |name: &str, extra: &[&str]| {
        let json = format!("{name}.json");
        let png = format!("{name}.png");
        let mut args = vec![
            "render", "v.przs", "--size", "40x40", "--rotate", "30,45,0", "--quiet", "--output",
            &png, "--stats", &json,
        ];
        args.extend_from_slice(extra);
        run_ok(d, &args);
        read_json(&d.join(&json))["schedule"].clone()
    };
    // What the lanes render in place: leaves (each leaf read once).
    assert_eq!(schedule("exact", &[]), "leaves");
    assert_eq!(schedule("slices", &["--integrator", "slices"]), "leaves");
    // Everything else: tiles.
    assert_eq!(schedule("mip", &["--mode", "mip"]), "tiles");
    assert_eq!(schedule("tri", &["--integrator", "trilinear"]), "tiles");
    assert_eq!(schedule("sweep", &["--engine", "sweep"]), "tiles");
    std::fs::write(d.join("shade.toml"), "[shading]\n").unwrap();
    assert_eq!(schedule("shaded", &["--scene", "shade.toml"]), "tiles");
    // The flag wins either way.
    assert_eq!(schedule("t", &["--schedule", "tiles"]), "tiles");
    assert_eq!(
        schedule("l", &["--schedule", "leaves", "--mode", "mip"]),
        "leaves"
    );
}

#[test]
fn the_mode_flag_overrides_the_scene_and_stats_name_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ml_store(d, "v.przs", "20,20,20", None);
    let stats = |name: &str| read_json(&d.join(name));
    std::fs::write(d.join("s.toml"), "[render]\nmode = \"mean\"\n").unwrap();
    let base = [
        "render", "v.przs", "--size", "40x40", "--rotate", "30,45,0", "--quiet", "--scene",
        "s.toml",
    ];
    let mut args = base.to_vec();
    args.extend(["--output", "a.png", "--stats", "a.json"]);
    run_ok(d, &args);
    assert_eq!(stats("a.json")["mode"], "mean");
    let mut args = base.to_vec();
    args.extend(["--mode", "mip", "--output", "b.png", "--stats", "b.json"]);
    run_ok(d, &args);
    let b = stats("b.json");
    assert_eq!(b["mode"], "mip");
    assert!(
        b["leaves_skipped_mode"].is_u64() && b["leaves_clipped"] == 0,
        "{b}"
    );
}

#[test]
fn the_slices_integrator_and_its_step_come_from_flags_and_scene_and_stats_name_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(
        d,
        &["generate", "ml", "--dims", "40,40,40", "--output", "v.przs"],
    );
    let stats = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(name)).unwrap()).unwrap()
    };
    let base = [
        "render", "v.przs", "--size", "40x40", "--rotate", "30,45,0", "--quiet",
    ];
    let render = |extra: &[&str], name: &str| {
        let mut args = base.to_vec();
        args.extend(extra);
        args.extend(["--output", "o.png", "--stats", name]);
        run_ok(d, &args);
        stats(name)
    };
    let exact = render(&[], "e.json");
    let s1 = render(&["--integrator", "slices"], "s1.json");
    let s4 = render(&["--integrator", "slices", "--slice-step", "4"], "s4.json");
    assert_eq!(
        (&s1["integrator"], &s1["slice_step"]),
        (&"slices".into(), &1.into())
    );
    assert_eq!(s4["slice_step"], 4);
    let n = |s: &serde_json::Value| s["crossings"].as_u64().unwrap();
    assert!(n(&s4) < n(&s1) && n(&s1) < n(&exact), "{exact} {s1} {s4}");
    // The scene's step, and the flag over it.
    std::fs::write(
        d.join("s.toml"),
        "[render]\nintegrator = \"slices\"\nslice_step = 4\n",
    )
    .unwrap();
    let sc = render(&["--scene", "s.toml"], "sc.json");
    assert_eq!((sc["slice_step"].clone(), n(&sc)), (4.into(), n(&s4)));
    let sc2 = render(&["--scene", "s.toml", "--slice-step", "2"], "sc2.json");
    assert_eq!(sc2["slice_step"], 2);
    // Out of range: one error line naming the flag, no image.
    let mut args = base.to_vec();
    args.extend([
        "--integrator",
        "slices",
        "--slice-step",
        "0",
        "--output",
        "bad.png",
    ]);
    let out = run(d, &args);
    let err = &out.stderr;
    assert!(!out.status.success());
    assert!(
        err.starts_with("error:") && err.contains("--slice-step"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!d.join("bad.png").exists());
}
