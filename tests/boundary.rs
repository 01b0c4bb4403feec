//! The boundary rule end to end: rays that lie exactly in grid planes, in leaf-boundary planes
//! and in the grid's outer faces are counted once (crates/sweep/src/lattice.rs).
//!
//! On views where pixel centres fall on grid lines (an odd image width centres a column on
//! the middle plane, which is a leaf boundary; a zoom of one cell per pixel puts every pixel
//! centre on a grid line and on the outer faces), a constant field with extinction `tau`
//! must give `1 - exp(-tau chord)` at every pixel strictly inside the silhouette (a crack or
//! a double hit costs at least one cell's absorption, ~0.01 here), and a pixel on the
//! silhouette must be wholly in (the chord of the closed grid) or wholly out. The image must
//! not change with the leaf size, the schedule or the thread count.

mod support;

use glam::DVec3;
use przsweep_octree::bricks::InCoreVolume;
use przsweep_sweep::camera::View;
use przsweep_sweep::image_out::Image;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{render, RenderOptions, Schedule};
use przsweep_sweep::transfer::{ControlPoint, TransferFunction};
use przsweep_sweep::traverse::Engine;

/// The views of the rule: rotations about one axis and a quarter turn, and each of them a
/// billionth of a degree off (rays then cross the planes they lay in).
fn rotations() -> Vec<[f64; 3]> {
    let base = [
        [30.0, 0.0, 0.0],
        [0.0, 0.0, 30.0],
        [90.0, 30.0, 0.0],
        [0.0, 90.0, 0.0],
    ];
    base.iter()
        .flat_map(|&r| [r, r.map(|a| a + 1e-9)])
        .collect()
}

const COLOUR: [f64; 3] = [0.8, 0.5, 0.2];
const TAU: f64 = 0.01;

fn constant_tf() -> TransferFunction {
    let p = |v| ControlPoint {
        v,
        rgb: COLOUR,
        tau: TAU,
    };
    TransferFunction::new(vec![p(0.0), p(10.0)]).unwrap()
}

/// The view of a `size` x `size` image.
fn square_view(dims: [usize; 3], size: u32, zoom: f64, rotate: [f64; 3]) -> View {
    support::view([size, size], rotate, zoom, dims)
}

/// The zoom that makes one grid step one pixel (`s = 1`): every vertex of an axis-aligned
/// view then projects to a pixel centre or a pixel corner.
fn one_cell_per_pixel(dims: [usize; 3], size: u32) -> f64 {
    let d = DVec3::from_array(dims.map(|n| n as f64 - 1.0)).length();
    d / size as f64
}

fn opts(schedule: Schedule, threads: usize) -> RenderOptions {
    opts_with(Engine::default(), schedule, threads)
}

fn opts_with(engine: Engine, schedule: Schedule, threads: usize) -> RenderOptions {
    RenderOptions {
        integrator: IntegratorKind::Exact,
        engine,
        schedule,
        threads,
        tile_size: 40,
        ..RenderOptions::default()
    }
}

/// The chord (world units) of pixel (px, py)'s ray moved by (dx, dy) pixels, through the grid
/// box `[0, n-1]`; a ray parallel to a slab is inside it when `0 <= o <= n - 1` (`closed`)
/// or `0 <= o < n - 1` (the half-open rule).
fn chord(v: &View, dims: [usize; 3], px: u32, py: u32, (dx, dy): (f64, f64), closed: bool) -> f64 {
    let (o, d) = v.grid_ray(px, py);
    let rt = v.rotation.transpose();
    let o = o + v.world_to_grid * (rt * DVec3::new(dx / v.scale, -dy / v.scale, 0.0));
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let e = (dims[a] - 1) as f64;
        if d[a] == 0.0 {
            let inside = if closed {
                (0.0..=e).contains(&o[a])
            } else {
                (0.0..e).contains(&o[a])
            };
            if !inside {
                return 0.0;
            }
            continue;
        }
        let (u, w) = ((0.0 - o[a]) / d[a], (e - o[a]) / d[a]);
        t0 = t0.max(u.min(w));
        t1 = t1.min(u.max(w));
    }
    (t1 - t0).max(0.0)
}

/// Checks `img` of a constant field under `v`; returns (pixels strictly inside, silhouette
/// pixels) checked.
fn check_constant(img: &Image, v: &View, dims: [usize; 3], what: &str) -> (usize, usize) {
    let want = |l: f64| {
        let a = 1.0 - (-TAU * l).exp();
        [COLOUR[0] * a, COLOUR[1] * a, COLOUR[2] * a, a]
    };
    let close = |got: [f32; 4], w: [f64; 4]| (0..4).all(|c| (got[c] as f64 - w[c]).abs() <= 1e-5);
    let (mut inside, mut edge) = (0, 0);
    for py in 0..v.height {
        for px in 0..v.width {
            let got = img.get(px, py);
            let l = chord(v, dims, px, py, (0.0, 0.0), false);
            let near = [(1e-6, 0.0), (-1e-6, 0.0), (0.0, 1e-6), (0.0, -1e-6)]
                .map(|off| chord(v, dims, px, py, off, true));
            let strictly_inside = l > 0.0 && near.iter().all(|&n| (n - l).abs() <= 1e-7);
            if strictly_inside {
                inside += 1;
                assert!(
                    close(got, want(l)),
                    "{what}: pixel ({px},{py}) strictly inside: got {got:?}, want {:?} (chord {l})",
                    want(l)
                );
            } else {
                edge += 1;
                let lc = chord(v, dims, px, py, (0.0, 0.0), true);
                assert!(
                    close(got, [0.0; 4]) || close(got, want(lc)),
                    "{what}: silhouette pixel ({px},{py}) is part in: got {got:?}, \
                     whole chord {lc} gives {:?}",
                    want(lc)
                );
            }
        }
    }
    (inside, edge)
}

/// 65^3 with leaves of 16, 32 and 64, widths 97 and 129, zoom 1 and one cell per pixel, both
/// schedules and both engines: right at every pixel, and the same image for every leaf size.
#[test]
fn constant_field_is_watertight_on_grid_lines_65() {
    let dims = [65; 3];
    let tf = constant_tf();
    let vols: Vec<(usize, InCoreVolume)> = [16, 32, 64]
        .iter()
        .map(|&l| (l, support::constant("c", dims, 5.0, l)))
        .collect();
    let mut checked = (0, 0);
    for size in [97, 129] {
        for zoom in [1.0, one_cell_per_pixel(dims, size)] {
            for rotate in rotations() {
                let v = square_view(dims, size, zoom, rotate);
                let mut first: Option<Image> = None;
                for (leaf, vol) in &vols {
                    for (engine, schedule) in [
                        (Engine::Traverse, Schedule::Tiles),
                        (Engine::Traverse, Schedule::Leaves),
                        (Engine::Sweep, Schedule::Tiles),
                        (Engine::Sweep, Schedule::Leaves),
                    ] {
                        let what = format!(
                            "65^3 leaf {leaf} size {size} zoom {zoom} rot {rotate:?} {} {}",
                            engine.name(),
                            schedule.name()
                        );
                        let opts = opts_with(engine, schedule, 2);
                        let img = render(vol, &v, &tf, &opts).unwrap().image;
                        let (i, e) = check_constant(&img, &v, dims, &what);
                        checked = (checked.0 + i, checked.1 + e);
                        match &first {
                            None => first = Some(img),
                            Some(f) => {
                                let d = f.max_abs_diff(&img);
                                assert!(d <= 1e-5, "{what}: {d} from the first leaf size");
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(checked.0 > 100_000, "{checked:?} pixels checked");
}

/// 129^3 at width 129 (its centre plane 64 is a boundary of leaves 16, 32 and 64), one cell
/// per pixel.
#[test]
fn constant_field_is_watertight_on_grid_lines_129() {
    let dims = [129; 3];
    let tf = constant_tf();
    for rotate in rotations() {
        let v = square_view(dims, 129, one_cell_per_pixel(dims, 129), rotate);
        let mut first: Option<Image> = None;
        for leaf in [32, 64] {
            let vol = support::constant("c", dims, 5.0, leaf);
            let what = format!("129^3 leaf {leaf} rot {rotate:?}");
            let img = render(&vol, &v, &tf, &opts(Schedule::Leaves, 2))
                .unwrap()
                .image;
            check_constant(&img, &v, dims, &what);
            if let Some(f) = &first {
                assert!(f.max_abs_diff(&img) <= 1e-5, "{what}");
            }
            first = Some(img);
        }
    }
}

/// A smooth field: the image does not depend on leaf size, schedule or threads (1, 2, 3).
#[test]
fn smooth_field_does_not_change_with_leaves_schedules_or_threads() {
    let dims = [65; 3];
    let f = |i: usize, j: usize, k: usize| {
        let (x, y, z) = (i as f64, j as f64, k as f64);
        (0.5 + 0.3 * (0.21 * x + 0.13 * y).sin() + 0.2 * (0.17 * z - 0.05 * x).cos()) as f32
    };
    let tf = TransferFunction::new(vec![
        ControlPoint {
            v: 0.0,
            rgb: [0.1, 0.2, 0.9],
            tau: 0.0,
        },
        ControlPoint {
            v: 0.6,
            rgb: [1.0, 0.6, 0.2],
            tau: 0.08,
        },
        ControlPoint {
            v: 1.0,
            rgb: [1.0, 1.0, 1.0],
            tau: 0.02,
        },
    ])
    .unwrap();
    let vols: Vec<InCoreVolume> = [16, 32, 64]
        .iter()
        .map(|&l| InCoreVolume::from_fn("s", dims, [1.0; 3], l, f).unwrap())
        .collect();
    for rotate in rotations() {
        let v = square_view(dims, 97, one_cell_per_pixel(dims, 97), rotate);
        let base = render(&vols[0], &v, &tf, &opts(Schedule::Tiles, 1))
            .unwrap()
            .image;
        assert!(base.pixels.iter().any(|p| p[3] > 0.1), "{rotate:?}: empty");
        for (n, vol) in vols.iter().enumerate() {
            for schedule in [Schedule::Tiles, Schedule::Leaves] {
                for threads in [1, 2, 3] {
                    let img = render(vol, &v, &tf, &opts(schedule, threads))
                        .unwrap()
                        .image;
                    let d = base.max_abs_diff(&img);
                    assert!(
                        d <= 1e-5,
                        "{rotate:?} leaves #{n} {} threads {threads}: {d}",
                        schedule.name()
                    );
                }
            }
        }
    }
}
