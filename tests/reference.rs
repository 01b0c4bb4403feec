//! The renderer against the independent slow reference (a fine-step ray marcher over the
//! trilinear field, `przsweep_sweep::reference`), on small volumes: Marschner–Lobb and smooth
//! noise, several rotations and image sizes, both schedules, two leaf sizes.
//!
//! Tolerances. `exact` integrates the emission-absorption model exactly for a scalar that is
//! linear along each segment between face crossings; inside a cell the trilinear field is
//! cubic along the ray, so `exact` differs from the reference by a modelling error that
//! depends on the field's curvature within a cell (measured here: 3.0e-2 on Marschner-Lobb,
//! 1.3e-2 on noise). `trilinear` with N pieces samples the true field at the cuts, so its
//! error falls like 1/N^2; with N = 16 it measured 1.1e-4 and 5e-5. The reference's own step error
//! (midpoint rule, step 0.004) is below 1e-5.

mod support;

use przsweep_octree::bricks::InCoreVolume;
use przsweep_octree::generate::Synthetic;
use przsweep_octree::DType;
use przsweep_sweep::camera::View;
use przsweep_sweep::image_out::Image;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::reference::render_reference;
use przsweep_sweep::render::{render, RenderOptions, Schedule};
use support::{camera, interior_tf, synthetic};

/// `kind` of `dims` in f32 (seed 7) with leaves of `leaf`.
fn volume(kind: Synthetic, dims: [usize; 3], leaf: usize) -> InCoreVolume {
    synthetic(kind, dims, DType::F32, Some(7), leaf)
}

#[test]
fn exact_and_trilinear_match_the_reference() {
    // (field, dims, image size, rotation, tolerance of exact, tolerance of trilinear-16).
    // At axis-aligned views every ray runs along grid lines, where the trilinear field is
    // linear inside a cell, so `exact` is exact and only float rounding remains (2e-6).
    // Marschner-Lobb at 17^3 is badly undersampled (f_M = 6), hence its larger modelling error.
    let cases = [
        (
            Synthetic::MarschnerLobb,
            [17, 17, 17],
            [24, 24],
            [30.0, 45.0, 0.0],
            4e-2,
            2e-4,
        ),
        (
            Synthetic::MarschnerLobb,
            [17, 15, 13],
            [31, 17],
            [0.0, 0.0, 0.0],
            2e-6,
            2e-6,
        ),
        (
            Synthetic::Noise,
            [12, 10, 9],
            [24, 24],
            [10.0, 70.0, 20.0],
            2e-2,
            2e-4,
        ),
        (
            Synthetic::Noise,
            [12, 10, 9],
            [20, 29],
            [90.0, 0.0, 0.0],
            2e-6,
            2e-6,
        ),
    ];
    let tf = interior_tf();
    for (kind, dims, size, rotate, tol_exact, tol_tri) in cases {
        let camera = camera(size, rotate, 1.2);
        let vol = volume(kind, dims, 4);
        let view = View::new(&camera, dims, [1.0; 3]);
        let reference = Image {
            width: view.width,
            height: view.height,
            pixels: render_reference(&vol, &view, &tf, 0.004),
        };
        let mut images = Vec::new();
        for (integrator, tol) in [
            (IntegratorKind::Exact, tol_exact),
            (IntegratorKind::Trilinear { subdivide: 16 }, tol_tri),
        ] {
            for schedule in [Schedule::Tiles, Schedule::Leaves] {
                for leaf in [4, 16] {
                    let vol = volume(kind, dims, leaf);
                    let opts = RenderOptions {
                        integrator,
                        schedule,
                        tile_size: 8,
                        ..RenderOptions::default()
                    };
                    let out = render(&vol, &view, &tf, &opts).unwrap();
                    let err = out.image.max_abs_diff(&reference);
                    assert!(
                        err <= tol,
                        "{kind:?} {dims:?} {rotate:?} {integrator:?} {schedule:?} leaf {leaf}: {err:e} > {tol:e}"
                    );
                    assert!(out
                        .image
                        .pixels
                        .iter()
                        .flatten()
                        .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
                    images.push((integrator, out.image));
                }
            }
        }
        // The image does not depend on the leaf size or the schedule (beyond float rounding).
        for w in images.windows(2) {
            if w[0].0 == w[1].0 {
                let d = w[0].1.max_abs_diff(&w[1].1);
                assert!(
                    d <= 1e-5,
                    "{kind:?} {rotate:?}: schedules/leaf sizes differ by {d:e}"
                );
            }
        }
        // The ladder: trilinear-16 is no farther from the reference than exact (equal at
        // axis-aligned views, where the field is linear along every ray inside a cell).
        let e_exact = images[0].1.max_abs_diff(&reference);
        let e_tri = images[4].1.max_abs_diff(&reference);
        assert!(
            e_tri <= e_exact + 1e-6,
            "{kind:?} {rotate:?}: trilinear {e_tri:e} above exact {e_exact:e}"
        );
    }
}
