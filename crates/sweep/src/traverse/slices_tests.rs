//! Tests of the approximate `slices` crossings ([`super::Crossings::Slices`]): which planes a
//! leaf keeps, that the subset is exact where the field is linear along every ray, that it
//! keeps fewer crossings on oblique views and all of them on axis-aligned ones, and that its
//! error against the fine-step reference marcher grows with the step and stays small.

use super::{keeps_plane, Crossings};
use crate::camera::{Camera, View};
use crate::integrate::IntegratorKind;
use crate::reference::render_reference;
use crate::render::{render, Engine, RenderOptions};
use crate::test_fields::{ramp_tf, smooth_field, tf, vertex_volume};
use crate::transfer::TransferFunction;
use przsweep_octree::bricks::{BrickSource, InCoreVolume};

fn view_of(vol: &InCoreVolume, size: u32, rotate: [f64; 3]) -> View {
    let cam = Camera {
        size: [size, size],
        rotate,
        zoom: 1.0,
    };
    View::new(&cam, vol.info().dims, vol.info().axes)
}

/// The image by `engine` and the crossings kept (the traversal counts them).
fn image(
    vol: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    integrator: IntegratorKind,
    engine: Engine,
) -> (Vec<[f32; 4]>, u64) {
    let opts = RenderOptions {
        integrator,
        threads: 2,
        engine,
        ..RenderOptions::default()
    };
    let out = render(vol, view, tf, &opts).unwrap();
    (out.image.pixels, out.stats.crossings)
}

fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] as f64 - q[c] as f64).abs()))
        .fold(0.0, f64::max)
}

fn rmse(a: &[[f32; 4]], b: &[[f32; 4]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] as f64 - q[c] as f64).powi(2)))
        .sum();
    (s / (4 * a.len()) as f64).sqrt()
}

#[test]
fn the_stride_keeps_the_leaf_faces_and_divides_the_leaf() {
    let s = Crossings::Slices {
        dominant: 1,
        step: 4,
    };
    // Non-dominant axes: the two boundary planes only.
    assert_eq!(s.stride(0, 32, 64), 32);
    let x = s.stride(0, 32, 64);
    assert!(keeps_plane(32, 32, x) && keeps_plane(64, 32, x) && !keeps_plane(48, 32, x));
    // Dominant: the step where it divides the width, else its largest divisor below it.
    assert_eq!(s.stride(1, 32, 64), 4);
    assert_eq!(s.stride(1, 0, 30), 3);
    assert_eq!(s.stride(1, 224, 255), 1);
    let y = s.stride(1, 32, 64);
    assert!(keeps_plane(36, 32, y) && !keeps_plane(34, 32, y) && keeps_plane(64, 32, y));
    // Every plane otherwise.
    assert_eq!(Crossings::All.stride(0, 0, 32), 1);
    let one = Crossings::Slices {
        dominant: 2,
        step: 1,
    };
    assert_eq!(one.stride(2, 0, 32), 1);
}

#[test]
fn slices_are_exact_on_a_field_linear_along_every_ray() {
    // f = 10 + 2x + 3y - z: trilinear interpolation reproduces it, so the scalar is linear
    // along a ray between any two crossings and skipping planes loses nothing: in f64 (the
    // vertex sweep) `slices` gives `exact`'s image; in the f32 lanes both are within their
    // rounding of it (measured: at most 1.6e-5 at (-20, 135, 70), the same for `exact` in
    // lanes; below 3e-7 at the two other views).
    let vol = vertex_volume([25, 22, 19], [1.0, 0.9, 1.1], 8, |x, y, z| {
        10.0 + 2.0 * x as f32 + 3.0 * y as f32 - z as f32
    });
    let t = tf(&[
        (8.0, [0.1, 0.6, 0.3], 0.02),
        (30.0, [0.5, 0.2, 0.6], 0.1),
        (60.0, [0.3, 0.3, 0.0], 0.05),
    ]);
    for rotate in [[30.0, 45.0, 0.0], [-20.0, 135.0, 70.0], [80.0, 10.0, 0.0]] {
        let view = view_of(&vol, 48, rotate);
        let (exact64, _) = image(&vol, &view, &t, IntegratorKind::Exact, Engine::Sweep);
        let (_, n_exact) = image(&vol, &view, &t, IntegratorKind::Exact, Engine::Traverse);
        assert!(exact64.iter().any(|p| p[3] > 0.05), "{rotate:?}: empty");
        for step in [1, 2, 4] {
            let kind = IntegratorKind::Slices { step };
            let (slices64, _) = image(&vol, &view, &t, kind, Engine::Sweep);
            let d = max_diff(&exact64, &slices64);
            assert!(d < 1e-7, "{rotate:?} step {step}: f64 {d}");
            let (slices32, n) = image(&vol, &view, &t, kind, Engine::Traverse);
            let d = max_diff(&exact64, &slices32);
            assert!(d < 2e-5, "{rotate:?} step {step}: f32 {d}");
            assert!(
                n < n_exact,
                "{rotate:?} step {step}: {n} of {n_exact} crossings"
            );
        }
    }
}

#[test]
fn slices_keep_every_crossing_of_an_axis_aligned_view_and_fewer_of_an_oblique_one() {
    let vol = smooth_field([33, 29, 31], 8);
    let t = ramp_tf();
    let view = view_of(&vol, 40, [0.0, 0.0, 0.0]);
    let (exact, n_exact) = image(&vol, &view, &t, IntegratorKind::Exact, Engine::Traverse);
    let (slices, n) = image(
        &vol,
        &view,
        &t,
        IntegratorKind::Slices { step: 1 },
        Engine::Traverse,
    );
    assert_eq!(n, n_exact);
    assert!(max_diff(&exact, &slices) == 0.0);
    // Oblique: about |d|_1 / |d|_inf times fewer (here 1.9 for the dominant planes alone),
    // somewhat less with the leaves' faces.
    let view = view_of(&vol, 40, [30.0, 45.0, 0.0]);
    let (_, n_exact) = image(&vol, &view, &t, IntegratorKind::Exact, Engine::Traverse);
    let mut last = n_exact;
    for step in [1, 2, 4] {
        let (_, n) = image(
            &vol,
            &view,
            &t,
            IntegratorKind::Slices { step },
            Engine::Traverse,
        );
        assert!(
            n < last,
            "step {step}: {n} crossings, not fewer than {last}"
        );
        last = n;
    }
    let (_, n1) = image(
        &vol,
        &view,
        &t,
        IntegratorKind::Slices { step: 1 },
        Engine::Traverse,
    );
    assert!(
        (n1 as f64) < 0.7 * n_exact as f64,
        "{n1} of {n_exact} crossings"
    );
}

#[test]
fn the_slices_error_against_the_reference_grows_with_the_step_and_stays_small() {
    // The fine-step marcher over the trilinear field is the model; `exact` approximates it
    // only by taking the field linear between all face crossings, `slices` between fewer.
    let vol = smooth_field([33, 29, 31], 8);
    let t = ramp_tf();
    let view = view_of(&vol, 40, [30.0, 45.0, 0.0]);
    let reference = render_reference(&vol, &view, &t, 0.01);
    let (exact, _) = image(&vol, &view, &t, IntegratorKind::Exact, Engine::Traverse);
    let e_exact = rmse(&exact, &reference);
    let mut errors = Vec::new();
    for step in [1, 2, 4] {
        let (img, _) = image(
            &vol,
            &view,
            &t,
            IntegratorKind::Slices { step },
            Engine::Traverse,
        );
        errors.push(rmse(&img, &reference));
    }
    eprintln!("rmse against the reference: exact {e_exact:e}, slices 1/2/4 {errors:?}");
    assert!(e_exact < errors[0], "{e_exact} {errors:?}");
    assert!(errors[0] < errors[1] && errors[1] < errors[2], "{errors:?}");
    // This field turns by 0.7 radians per cell: a hard case for skipping planes.
    assert!(errors[0] < 2e-2, "{errors:?}");
}
