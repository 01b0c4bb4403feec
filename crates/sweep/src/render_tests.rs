//! Tests of the whole sweep renderer: watertightness against the analytic chord, invariance
//! under leaf size and schedule, agreement with the reference ray marcher, and hard cases.

use super::*;
use crate::reference::render_reference;
use crate::test_fields::{ramp_tf, smooth_field, tf, vertex_volume as volume, zoomed_view};
use glam::DVec3;
use przsweep_octree::bricks::InCoreVolume;

/// Colour `c` and extinction `tau` around the constant value 5.
fn constant_tf(c: [f64; 3], tau: f64) -> TransferFunction {
    tf(&[(4.0, c, tau), (6.0, c, tau)])
}

fn opts(integrator: IntegratorKind, schedule: Schedule, tile_size: u32) -> RenderOptions {
    RenderOptions {
        integrator,
        tile_size,
        threads: 2,
        schedule,
        ..RenderOptions::default()
    }
}

/// The analytic chord (world units) of pixel (px, py)'s ray through the grid box [0, n-1]
/// (slab method in grid coordinates, half-open where the ray runs inside a boundary plane),
/// with the ray moved by (dx, dy) pixels.
fn chord(view: &View, dims: [usize; 3], px: u32, py: u32, dx: f64, dy: f64) -> f64 {
    let (origin, dir) = view.grid_ray(px, py);
    let rt = view.rotation.transpose();
    let origin =
        origin + view.world_to_grid * (rt * DVec3::new(dx / view.scale, -dy / view.scale, 0.0));
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let e = (dims[a] - 1) as f64;
        if dir[a] == 0.0 {
            if !(0.0..e).contains(&origin[a]) {
                return 0.0;
            }
            continue;
        }
        let (u, v) = ((0.0 - origin[a]) / dir[a], (e - origin[a]) / dir[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    (t1 - t0).max(0.0)
}

/// Renders a constant field and checks alpha = 1 - exp(-tau chord) and L = c alpha at every
/// pixel. Pixels whose centre lies on the silhouette of a face seen exactly edge-on (where
/// the chord jumps: it changes by more than 1e-3 within 1e-6 pixels) are a measure-zero
/// ambiguity and are excluded; everywhere else the chord is continuous and must match.
fn check_watertight(
    dims: [usize; 3],
    spacing: [f64; 3],
    leaf: usize,
    size: u32,
    zoom: f64,
    rotate: [f64; 3],
    schedule: Schedule,
) {
    let vol = volume(dims, spacing, leaf, |_, _, _| 5.0);
    let (c, tau) = ([0.8, 0.5, 0.2], 0.3);
    let v = zoomed_view([size, size], rotate, zoom, &vol);
    let out = render(
        &vol,
        &v,
        &constant_tf(c, tau),
        &opts(IntegratorKind::Exact, schedule, 16),
    )
    .unwrap();
    let (mut worst, mut checked) = (0.0f64, 0);
    for py in 0..size {
        for px in 0..size {
            let l = chord(&v, dims, px, py, 0.0, 0.0);
            let near: Vec<f64> = [(1e-6, 0.0), (-1e-6, 0.0), (0.0, 1e-6), (0.0, -1e-6)]
                .iter()
                .map(|&(dx, dy)| chord(&v, dims, px, py, dx, dy))
                .collect();
            if near.iter().any(|&n| (n - l).abs() > 1e-3) {
                continue;
            }
            checked += 1;
            let alpha = 1.0 - (-tau * l).exp();
            let got = out.image.get(px, py);
            let want = [c[0] * alpha, c[1] * alpha, c[2] * alpha, alpha];
            for ch in 0..4 {
                let e = (got[ch] as f64 - want[ch]).abs();
                assert!(
                    e <= 1e-5,
                    "dims {dims:?} leaf {leaf} rot {rotate:?} pixel ({px},{py}) ch {ch}: got {} want {} (chord {l})",
                    got[ch],
                    want[ch]
                );
                worst = worst.max(e);
            }
        }
    }
    assert!(
        checked > (size * size / 4) as usize,
        "only {checked} pixels checked"
    );
}

#[test]
fn watertight_constant_field_at_many_rotations() {
    for rotate in [
        [0.0, 0.0, 0.0],
        [90.0, 0.0, 0.0],
        [0.0, 0.0, 45.0],
        [45.0, 45.0, 0.0],
        [30.0, 60.0, 10.0],
    ] {
        for leaf in [3, 16] {
            check_watertight(
                [9, 7, 8],
                [1.0, 1.0, 1.0],
                leaf,
                40,
                1.0,
                rotate,
                Schedule::Tiles,
            );
        }
        check_watertight(
            [6, 9, 5],
            [1.0, 0.7, 1.6],
            4,
            37,
            1.2,
            rotate,
            Schedule::Leaves,
        );
    }
}

#[test]
fn watertight_with_pixel_centres_on_grid_lines() {
    // 9^3 vertices, D = 8 sqrt 3, 33 pixels: zoom 2 D / 33 makes a cell exactly 2 pixels and
    // puts vertices at x.5, exactly on pixel centres, in the axis-aligned views.
    let zoom = 2.0 * 8.0 * 3f64.sqrt() / 33.0;
    for rotate in [
        [0.0, 0.0, 0.0],
        [90.0, 0.0, 0.0],
        [0.0, 90.0, 0.0],
        [0.0, 0.0, 90.0],
        [180.0, 0.0, 0.0],
    ] {
        for leaf in [2, 4, 8] {
            check_watertight([9, 9, 9], [1.0; 3], leaf, 33, zoom, rotate, Schedule::Tiles);
        }
    }
    check_watertight(
        [9, 9, 9],
        [1.0; 3],
        3,
        33,
        zoom,
        [0.0, 0.0, 0.0],
        Schedule::Leaves,
    );
}

#[test]
fn watertight_near_axis_aligned() {
    for rotate in [
        [1e-3, 0.0, 0.0],
        [0.0, -1e-3, 1e-3],
        [90.0 + 1e-3, 0.0, 0.0],
        [1e-4, 1e-4, 1e-4],
    ] {
        check_watertight([7, 6, 9], [1.0; 3], 4, 30, 1.0, rotate, Schedule::Tiles);
    }
}

/// The whole image rendered as one tile with the given sweep order.
fn render_with_order(
    vol: &InCoreVolume,
    v: &View,
    t: &TransferFunction,
    order: crate::sweep::SweepOrder,
) -> Vec<Rgba> {
    let (plans, _) = plan_leaves(vol, v, t);
    let mut scratch = RenderScratch::new();
    scratch.sweep.order = order;
    let tile = Rect {
        x0: 0,
        y0: 0,
        x1: v.width,
        y1: v.height,
    };
    let mut stats = RenderStats::default();
    let cx = RenderContext::plain(vol, v, t, IntegratorKind::Exact);
    render_tile(&cx, &plans, tile, &mut scratch, &mut stats).unwrap()
}

#[test]
fn sorted_and_heap_sweeps_give_the_same_image() {
    // Oblique views (no depth ties: bit-identical) and axis-aligned ones (ties: the order
    // among equal depths may differ, which only moves zero-length segments).
    use crate::sweep::SweepOrder;
    let vol = smooth_field([13, 11, 9], 5);
    let t = ramp_tf();
    for (rotate, tol) in [
        ([30.0, 45.0, 0.0], 0.0),
        ([-20.0, 135.0, 70.0], 0.0),
        ([0.0, 0.0, 0.0], 1e-12),
        ([90.0, 0.0, 0.0], 1e-12),
    ] {
        let v = zoomed_view([40, 36], rotate, 1.1, &vol);
        let sorted = render_with_order(&vol, &v, &t, SweepOrder::Sorted);
        let heap = render_with_order(&vol, &v, &t, SweepOrder::Heap);
        assert!(sorted.iter().any(|p| p[3] > 0.1), "image is empty");
        let d = sorted
            .iter()
            .zip(&heap)
            .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
            .fold(0.0f64, f64::max);
        assert!(d <= tol, "rot {rotate:?}: orders differ by {d}");
    }
}

#[test]
fn leaf_size_and_schedule_do_not_change_the_image() {
    let dims = [13, 11, 9];
    let t = ramp_tf();
    for rotate in [[30.0, 60.0, 10.0], [0.0, 0.0, 0.0], [-20.0, 135.0, 70.0]] {
        let one = smooth_field(dims, 32);
        let v = zoomed_view([48, 40], rotate, 1.1, &one);
        for kind in [
            IntegratorKind::Exact,
            IntegratorKind::Trilinear { subdivide: 3 },
        ] {
            let base = render(&one, &v, &t, &opts(kind, Schedule::Tiles, 64))
                .unwrap()
                .image;
            assert!(base.pixels.iter().any(|p| p[3] > 0.1), "image is empty");
            for leaf in [4, 7, 16] {
                let vol = smooth_field(dims, leaf);
                let tiles = render(&vol, &v, &t, &opts(kind, Schedule::Tiles, 13))
                    .unwrap()
                    .image;
                let d = base.max_abs_diff(&tiles);
                assert!(
                    d <= 1e-6,
                    "leaf {leaf} rot {rotate:?} {kind}: tiles differ by {d}"
                );
                let leaves = render(&vol, &v, &t, &opts(kind, Schedule::Leaves, 13))
                    .unwrap()
                    .image;
                let d = tiles.max_abs_diff(&leaves);
                assert!(
                    d <= 1e-5,
                    "leaf {leaf} rot {rotate:?} {kind}: schedules differ by {d}"
                );
            }
        }
    }
}

#[test]
fn close_to_the_reference_ray_marcher() {
    // Measured (max abs over channels, 40x40): `exact` (scalar linear along each segment)
    // differs from the trilinear reference by 1.3e-2 and 1.2e-2, a modelling error of the
    // linear-along-segment field; `trilinear` with 16 pieces by 4.7e-5 and 4.5e-5 (the
    // reference's own step error included).
    let vol = smooth_field([9, 8, 7], 4);
    let t = ramp_tf();
    for rotate in [[30.0, 60.0, 10.0], [10.0, -35.0, 80.0]] {
        let v = zoomed_view([40, 40], rotate, 1.0, &vol);
        let reference = Image {
            width: 40,
            height: 40,
            pixels: render_reference(&vol, &v, &t, 0.005),
        };
        let exact = render(
            &vol,
            &v,
            &t,
            &opts(IntegratorKind::Exact, Schedule::Tiles, 16),
        )
        .unwrap()
        .image;
        let tri = render(
            &vol,
            &v,
            &t,
            &opts(
                IntegratorKind::Trilinear { subdivide: 16 },
                Schedule::Tiles,
                16,
            ),
        )
        .unwrap()
        .image;
        let (e_exact, e_tri) = (exact.max_abs_diff(&reference), tri.max_abs_diff(&reference));
        eprintln!("rot {rotate:?}: exact vs reference {e_exact:.2e}, trilinear/16 vs reference {e_tri:.2e}");
        assert!(e_exact < 2e-2, "exact {e_exact}");
        assert!(e_tri < 2e-4, "trilinear {e_tri}");
        assert!(
            e_tri < 0.5 * e_exact,
            "trilinear/16 ({e_tri}) is not closer than exact ({e_exact})"
        );
    }
}

fn assert_finite_unit(img: &Image) {
    for p in &img.pixels {
        assert!(
            p.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)),
            "pixel {p:?}"
        );
    }
}

#[test]
fn tiny_two_by_two_by_two_volume() {
    check_watertight(
        [2, 2, 2],
        [1.0; 3],
        1,
        20,
        1.0,
        [30.0, 60.0, 10.0],
        Schedule::Tiles,
    );
    check_watertight(
        [2, 2, 2],
        [1.0; 3],
        8,
        21,
        1.0,
        [0.0, 0.0, 0.0],
        Schedule::Leaves,
    );
}

#[test]
fn slab_two_samples_thick() {
    for rotate in [[0.0, 0.0, 0.0], [60.0, 20.0, 0.0], [90.0, 0.0, 0.0]] {
        check_watertight([12, 10, 2], [1.0; 3], 4, 32, 1.0, rotate, Schedule::Tiles);
    }
}

#[test]
fn huge_extinction_is_opaque_without_nan() {
    let vol = volume([6, 6, 6], [1.0; 3], 2, |_, _, _| 5.0);
    let v = zoomed_view([24, 24], [30.0, 60.0, 10.0], 1.0, &vol);
    let out = render(
        &vol,
        &v,
        &constant_tf([0.2, 0.4, 0.6], 1e6),
        &opts(IntegratorKind::Exact, Schedule::Tiles, 8),
    )
    .unwrap();
    assert_finite_unit(&out.image);
    // The centre pixel's ray crosses the whole box: alpha exactly 1.
    let c = out.image.get(12, 12);
    assert_eq!(c[3], 1.0);
    assert!((c[1] - 0.4).abs() < 1e-6);
    // Everything behind the first leaf along the centre ray was skipped as opaque in its tile.
    assert!(out.stats.leaves_skipped_opaque > 0);
}

#[test]
fn long_axis_with_large_screen_positions() {
    // 4096 x 2 x 2 seen side on at high zoom: projected positions reach ~1e5 pixels.
    check_watertight(
        [4096, 2, 2],
        [1.0; 3],
        64,
        24,
        300.0,
        [0.0, 90.0, 0.0],
        Schedule::Tiles,
    );
    check_watertight(
        [4096, 2, 2],
        [1.0; 3],
        512,
        24,
        1.0,
        [10.0, 30.0, 45.0],
        Schedule::Tiles,
    );
}

#[test]
fn every_output_is_finite_and_in_range() {
    let vol = smooth_field([10, 9, 8], 4);
    let t = tf(&[(40.0, [1.0, 1.0, 1.0], 50.0), (60.0, [0.5, 0.0, 1.0], 3.0)]);
    for kind in [
        IntegratorKind::Average,
        IntegratorKind::Linear,
        IntegratorKind::Exact,
        IntegratorKind::Trilinear { subdivide: 4 },
    ] {
        let v = zoomed_view([30, 30], [15.0, 25.0, 35.0], 1.0, &vol);
        for engine in [Engine::Traverse, Engine::Sweep] {
            let o = RenderOptions {
                engine,
                ..opts(kind, Schedule::Leaves, 16)
            };
            let out = render(&vol, &v, &t, &o).unwrap();
            assert_finite_unit(&out.image);
            let work = match engine {
                Engine::Traverse => out.stats.crossings,
                Engine::Sweep => out.stats.faces_projected,
            };
            assert!(out.stats.segments > 0 && work > 0, "{engine:?}");
        }
    }
}

#[test]
fn empty_leaves_are_skipped_and_counted() {
    // Non-zero only for x <= 3: with leaf size 4, most leaves are empty.
    let vol = volume(
        [13, 9, 9],
        [1.0; 3],
        4,
        |i, _, _| if i <= 3 { 5.0 } else { 0.0 },
    );
    let v = zoomed_view([32, 32], [20.0, 30.0, 0.0], 1.0, &vol);
    let out = render(
        &vol,
        &v,
        &constant_tf([1.0; 3], 0.5),
        &opts(IntegratorKind::Exact, Schedule::Leaves, 16),
    )
    .unwrap();
    assert_eq!(out.stats.leaves_total, 3 * 2 * 2);
    assert_eq!(out.stats.leaves_skipped_empty, 2 * 2 * 2);
    assert_eq!(out.stats.leaves_rendered, 4);
    assert!(out.image.pixels.iter().any(|p| p[3] > 0.0));
}

#[test]
fn face_count_matches_the_closed_form() {
    // Leaves schedule, an oblique view where no family is edge-on: every face of every leaf
    // is projected once.
    let vol = volume([10, 7, 6], [1.0; 3], 4, |_, _, _| 5.0);
    let v = zoomed_view([40, 40], [30.0, 60.0, 10.0], 1.0, &vol);
    let out = render(
        &vol,
        &v,
        &constant_tf([1.0; 3], 0.5),
        &RenderOptions {
            engine: Engine::Sweep,
            ..opts(IntegratorKind::Exact, Schedule::Leaves, 16)
        },
    )
    .unwrap();
    let want: usize = vol
        .layout()
        .leaves()
        .iter()
        .map(|l| crate::sweep::face_count(l.cells()))
        .sum();
    assert_eq!(out.stats.faces_projected as usize, want);
}

/// A timing run, not a check: `cargo test --release -p przsweep-sweep -- --ignored perf_`.
#[test]
#[ignore]
fn perf_smooth_128() {
    let n = 128;
    let vol = volume([n, n, n], [1.0; 3], 32, |i, j, k| {
        let (x, y, z) = (i as f32 * 0.1, j as f32 * 0.1, k as f32 * 0.1);
        50.0 + 20.0 * x.sin() * y.cos() + 15.0 * (z - x).sin()
    });
    let t = ramp_tf();
    let v = zoomed_view([400, 400], [30.0, 60.0, 10.0], 1.0, &vol);
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        let o = RenderOptions {
            threads: 0,
            ..opts(IntegratorKind::Exact, schedule, 64)
        };
        let out = render(&vol, &v, &t, &o).unwrap();
        eprintln!("{schedule:?}: {:?}", out.stats);
    }
}
