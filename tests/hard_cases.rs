//! Hard cases through the whole renderer: samples exactly on the transfer function's first or
//! last control point (zero just outside, so a rounding step past it must not blank a pixel),
//! two control points 1e-6 apart, and alpha monotone in extinction.

mod support;

use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::generate::Synthetic;
use przsweep_octree::DType;
use przsweep_sweep::image_out::Image;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::reference::render_reference;
use przsweep_sweep::render::{render, RenderOptions, Schedule};
use przsweep_sweep::scene::transfer_from_rows;
use przsweep_sweep::transfer::TransferFunction;
use support::{synthetic, view};

fn constant(dims: [usize; 3], value: f32) -> InCoreVolume {
    support::constant("constant", dims, value, 4)
}

fn draw(
    vol: &InCoreVolume,
    tf: &TransferFunction,
    rotate: [f64; 3],
    integrator: IntegratorKind,
) -> Image {
    let dims = vol.info().dims;
    let view = view([40, 40], rotate, 1.0, dims);
    let opts = RenderOptions {
        integrator,
        schedule: Schedule::Tiles,
        tile_size: 16,
        ..RenderOptions::default()
    };
    render(vol, &view, tf, &opts).unwrap().image
}

const ROTATIONS: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [20.0, 30.0, 0.0],
    [45.0, 45.0, 0.0],
    [33.0, -71.0, 12.0],
];
const INTEGRATORS: [IntegratorKind; 4] = [
    IntegratorKind::Average,
    IntegratorKind::Linear,
    IntegratorKind::Exact,
    IntegratorKind::Trilinear { subdivide: 3 },
];

#[test]
fn samples_on_the_end_control_points_are_inside_the_transfer_function() {
    let vol = constant([8, 7, 9], 255.0);
    let edge_last = transfer_from_rows(&[
        vec![200.0, 1.0, 0.5, 0.2, 0.3],
        vec![255.0, 1.0, 0.9, 0.4, 0.5],
    ])
    .unwrap();
    let interior = transfer_from_rows(&[
        vec![200.0, 1.0, 0.5, 0.2, 0.3],
        vec![255.0, 1.0, 0.9, 0.4, 0.5],
        vec![300.0, 1.0, 0.9, 0.4, 0.5],
    ])
    .unwrap();
    let vol_first = constant([8, 7, 9], 10.0);
    let edge_first = transfer_from_rows(&[
        vec![10.0, 0.2, 0.9, 0.4, 0.5],
        vec![20.0, 1.0, 1.0, 1.0, 0.1],
    ])
    .unwrap();
    let interior_first = transfer_from_rows(&[
        vec![0.0, 0.2, 0.9, 0.4, 0.5],
        vec![10.0, 0.2, 0.9, 0.4, 0.5],
        vec![20.0, 1.0, 1.0, 1.0, 0.1],
    ])
    .unwrap();
    for rotate in ROTATIONS {
        for integrator in INTEGRATORS {
            let a = draw(&vol, &edge_last, rotate, integrator);
            let b = draw(&vol, &interior, rotate, integrator);
            let d = a.max_abs_diff(&b);
            assert!(
                d <= 1e-6,
                "last point, {rotate:?} {integrator:?}: differs by {d:e}"
            );
            assert!(b.pixels.iter().any(|p| p[3] > 0.5));
            let a = draw(&vol_first, &edge_first, rotate, integrator);
            let b = draw(&vol_first, &interior_first, rotate, integrator);
            let d = a.max_abs_diff(&b);
            assert!(
                d <= 1e-6,
                "first point, {rotate:?} {integrator:?}: differs by {d:e}"
            );
        }
    }
}

#[test]
fn control_points_a_millionth_apart_stay_finite_and_accurate() {
    let dims = [13, 11, 9];
    let vol = synthetic(Synthetic::Noise, dims, DType::F32, Some(3), 4);
    // A step in extinction and colour over 1e-6 in value, in the middle of the field's range.
    let tf = transfer_from_rows(&[
        vec![0.0, 0.1, 0.2, 0.9, 0.05],
        vec![0.5, 0.1, 0.2, 0.9, 0.05],
        vec![0.500001, 1.0, 0.8, 0.1, 0.6],
        vec![1.0, 1.0, 0.8, 0.1, 0.6],
    ])
    .unwrap();
    for rotate in ROTATIONS {
        let view = view([40, 40], rotate, 1.0, dims);
        let reference = render_reference(&vol, &view, &tf, 0.002);
        let img = draw(
            &vol,
            &tf,
            rotate,
            // 32 pieces: at (45, 45, 0) some rays cross the step where 16 pieces leave 5.4e-3
            // of their own (it halves with each doubling; the reference is not the limit).
            IntegratorKind::Trilinear { subdivide: 32 },
        );
        assert!(img
            .pixels
            .iter()
            .flatten()
            .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
        let err = img
            .pixels
            .iter()
            .zip(&reference)
            .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs() as f64))
            .fold(0.0, f64::max);
        // The reference's midpoint rule smears the step over one marching step (0.002 world
        // units): its own error at the step is of order tau_jump * step.
        assert!(err <= 5e-3, "{rotate:?}: {err:e} from the reference");
    }
}

#[test]
fn alpha_grows_with_extinction_at_every_pixel() {
    let dims = [12, 12, 12];
    let vol = synthetic(Synthetic::MarschnerLobb, dims, DType::F32, None, 4);
    let tf_at = |k: f64| {
        transfer_from_rows(&[
            vec![0.1, 0.2, 0.4, 1.0, 0.0],
            vec![0.5, 1.0, 0.6, 0.2, 0.3 * k],
            vec![0.9, 1.0, 1.0, 1.0, 0.1 * k],
        ])
        .unwrap()
    };
    for rotate in ROTATIONS {
        for integrator in INTEGRATORS {
            let mut prev: Option<Image> = None;
            for k in [0.0, 0.5, 1.0, 4.0, 1e3, 1e6] {
                let img = draw(&vol, &tf_at(k), rotate, integrator);
                assert!(img
                    .pixels
                    .iter()
                    .flatten()
                    .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
                if let Some(p) = &prev {
                    for (a, b) in p.pixels.iter().zip(&img.pixels) {
                        assert!(
                            b[3] + 1e-6 >= a[3],
                            "{rotate:?} {integrator:?} k={k}: alpha fell {} -> {}",
                            a[3],
                            b[3]
                        );
                    }
                }
                prev = Some(img);
            }
        }
    }
}
