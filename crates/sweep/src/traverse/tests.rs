//! Tests of the traversal: its lanes (AVX2 against plain arrays, f32 against the f64
//! traversal), its f32 weights against the f64 closed form, and the constant-field chord.

use super::lanes::{Lanes, Portable};
use super::scalar::traverse_leaf;
use super::simd::{traverse_leaf_lanes, LaneIntegrator, LaneIsa, LaneLeaf, LaneTf};
use super::Crossings;
use crate::camera::{Camera, View};
use crate::classified::{ClassifiedSegments, TfTable};
use crate::integrate::linear::linear_weights;
use crate::integrate::{Average, Exact, Linear, Rgba};
use crate::raster::Rect;
use crate::render::leaf_screen_rect;
use crate::segments::{LeafSamples, Support};
use crate::test_fields::{ramp_tf, smooth_field, tf};
use crate::transfer::TransferFunction;
use przsweep_octree::bricks::{BrickSource, InCoreVolume};

/// Which per-leaf path renders an image in [`image_by`].
#[derive(Clone, Copy, PartialEq)]
enum Path {
    /// The f64 traversal of scalar.rs.
    Scalar,
    /// The f32 lanes on one instruction set.
    Lanes(LaneIsa),
}

/// The image of `vol` by `path`, leaves front to back over the whole image.
fn image_by(
    vol: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    kind: LaneIntegrator,
    path: Path,
) -> Vec<Rgba> {
    image_with(vol, view, tf, kind, Crossings::All, path)
}

/// [`image_by`] keeping the crossings `crossings` keeps.
fn image_with(
    vol: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    kind: LaneIntegrator,
    crossings: Crossings,
    path: Path,
) -> Vec<Rgba> {
    let rect = Rect {
        x0: 0,
        y0: 0,
        x1: view.width,
        y1: view.height,
    };
    let mut accum = vec![[0.0; 4]; (view.width * view.height) as usize];
    let table = TfTable::new(tf);
    let lane_tf = LaneTf::new(tf);
    let mut buf = Vec::new();
    let layout = vol.layout();
    for id in layout.leaves_front_to_back(view.ray_dir_grid.to_array()) {
        vol.read_leaf(id, &mut buf).unwrap();
        let samples = LeafSamples::new(&buf, layout.leaf(id)).unwrap();
        let clip = leaf_screen_rect(view, layout.leaf(id));
        if clip.is_empty() {
            continue;
        }
        match path {
            Path::Scalar => {
                let support = Support::of(tf);
                let mut make = &table;
                match kind {
                    LaneIntegrator::Exact => {
                        let mut seg = ClassifiedSegments {
                            tf,
                            integrator: Exact,
                            support,
                        };
                        traverse_leaf(
                            view, crossings, &samples, clip, rect, &mut accum, &mut seg, &mut make,
                        );
                    }
                    LaneIntegrator::Linear => {
                        let mut seg = ClassifiedSegments {
                            tf,
                            integrator: Linear,
                            support,
                        };
                        traverse_leaf(
                            view, crossings, &samples, clip, rect, &mut accum, &mut seg, &mut make,
                        );
                    }
                    LaneIntegrator::Average => {
                        let mut seg = ClassifiedSegments {
                            tf,
                            integrator: Average,
                            support,
                        };
                        traverse_leaf(
                            view, crossings, &samples, clip, rect, &mut accum, &mut seg, &mut make,
                        );
                    }
                }
            }
            Path::Lanes(isa) => {
                let leaf = LaneLeaf {
                    view,
                    samples: &samples,
                    tf: &lane_tf,
                    kind,
                    crossings,
                    clip,
                    rect,
                };
                traverse_leaf_lanes(&leaf, &mut accum, isa);
            }
        }
    }
    accum
}

fn max_diff(a: &[Rgba], b: &[Rgba]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..4).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0, f64::max)
}

fn view_of(vol: &InCoreVolume, size: u32, rotate: [f64; 3]) -> View {
    let cam = Camera {
        size: [size, size],
        rotate,
        zoom: 1.0,
    };
    View::new(&cam, vol.info().dims, vol.info().axes)
}

/// Transfer functions that exercise every lane branch: the ramp, one that is thick
/// (optical depths up to ~30 per segment: sub-pieces), a long one (more than 8 points:
/// gathered tables, many splits) and a single point.
fn lane_tfs() -> Vec<TransferFunction> {
    let long: Vec<(f64, [f64; 3], f64)> = (0..14)
        .map(|k| {
            let v = 28.0 + 4.0 * k as f64;
            (
                v,
                [(k % 3) as f64 / 2.0, 0.5, 1.0 - k as f64 / 13.0],
                (k % 4) as f64 * 0.05,
            )
        })
        .collect();
    vec![
        ramp_tf(),
        tf(&[
            (30.0, [1.0, 0.2, 0.0], 0.0),
            (50.0, [0.2, 1.0, 0.3], 25.0),
            (50.5, [0.0, 0.0, 1.0], 0.5),
            (70.0, [1.0, 1.0, 1.0], 8.0),
        ]),
        tf(&long),
        tf(&[(50.0, [1.0, 1.0, 1.0], 1.0)]),
    ]
}

#[test]
fn lanes_agree_with_the_f64_traversal_and_portable_with_simd() {
    let vol = smooth_field([21, 19, 23], 8);
    let mut worst = (0.0f64, 0.0f64);
    for rotate in [
        [30.0, 45.0, 0.0],
        [0.0, 0.0, 0.0],
        [90.0, 30.0, 0.0],
        [10.0, -70.0, 20.0],
    ] {
        let view = view_of(&vol, 41, rotate);
        for tf in lane_tfs() {
            for kind in [
                LaneIntegrator::Exact,
                LaneIntegrator::Linear,
                LaneIntegrator::Average,
            ] {
                let scalar = image_by(&vol, &view, &tf, kind, Path::Scalar);
                let portable = image_by(&vol, &view, &tf, kind, Path::Lanes(LaneIsa::Portable));
                let d64 = max_diff(&scalar, &portable);
                // Every instruction set gives the portable path's bits.
                let mut dsimd = 0.0f64;
                for isa in LaneIsa::available() {
                    let simd = image_by(&vol, &view, &tf, kind, Path::Lanes(isa));
                    dsimd = dsimd.max(max_diff(&portable, &simd));
                }
                // The stress function (extinction 25 per world unit next to a jump) magnifies
                // f32 rounding of depths and values by its steepness: measured 1.8e-5 there,
                // 4e-7 for the others.
                let bound = if tf.max_tau() > 10.0 { 2e-5 } else { 1e-6 };
                assert!(d64 < bound, "{rotate:?} {kind:?}: f32 lanes off by {d64}");
                assert!(dsimd == 0.0, "{rotate:?} {kind:?}: simd off by {dsimd}");
                // (A single point has measure zero: nothing to draw.)
                if tf.points().len() > 1 {
                    assert!(scalar.iter().any(|c| c[3] > 0.01), "nothing drawn");
                }
                worst = (worst.0.max(d64), worst.1.max(dsimd));
            }
        }
    }
    eprintln!(
        "lanes vs f64: {:e}, portable vs simd: {:e}",
        worst.0, worst.1
    );
}

#[test]
fn f32_weights_match_the_f64_closed_form() {
    // Single pieces from transparent to far past opaque, extinction rising, falling, flat,
    // through the lane piece routine (one lane per case).
    let mut cases = Vec::new();
    for l in [1e-4, 0.3, 1.0, 1.7] {
        for (tf_, tb) in [
            (0.0, 0.05),
            (0.05, 0.0),
            (0.02, 0.02),
            (3.0, 0.1),
            (0.0, 40.0),
            (9.0, 9.0),
        ] {
            cases.push((l, tf_, tb));
        }
    }
    for chunk in cases.chunks(super::lanes::WIDTH) {
        let lane = |i: usize, f: &dyn Fn(&(f64, f64, f64)) -> f64| -> f32 {
            chunk.get(i).map_or(0.0, |c| f(c) as f32)
        };
        let l = Portable::from_array(std::array::from_fn(|i| lane(i, &|c| c.0)));
        let t0 = Portable::from_array(std::array::from_fn(|i| lane(i, &|c| c.1)));
        let t1 = Portable::from_array(std::array::from_fn(|i| lane(i, &|c| c.2)));
        let (c0, c1) = ([0.9f32, 0.0, 0.5], [0.1f32, 1.0, 0.5]);
        let got = super::lane_integral::piece_for_tests(l, t0, t1, c0, c1);
        for (i, &(l, a, b)) in chunk.iter().enumerate() {
            let (w_f, w_b, alpha) = linear_weights(l, a, b);
            let want = [0, 1, 2].map(|c| w_f * c0[c] as f64 + w_b * c1[c] as f64);
            assert!((got[3][i] as f64 - alpha).abs() < 2e-6, "alpha {l} {a} {b}");
            for c in 0..3 {
                assert!(
                    (got[c][i] as f64 - want[c]).abs() < 2e-6,
                    "channel {c} of {l} {a} {b}: {} vs {}",
                    got[c][i],
                    want[c]
                );
            }
        }
    }
}

#[test]
fn lanes_agree_on_a_linear_field_whose_vertices_sit_on_control_points() {
    // f = 10 + 2x + 3y - z on an anisotropic grid with leaves of 4 cells: every vertex value
    // is a whole number, so crossings land exactly on the control points 8, 20 and 40.
    let vol = crate::test_fields::vertex_volume([9, 8, 7], [1.0, 0.9, 1.1], 4, |x, y, z| {
        10.0 + 2.0 * x as f32 + 3.0 * y as f32 - z as f32
    });
    let t = tf(&[
        (8.0, [0.1, 0.6, 0.3], 0.05),
        (20.0, [0.5, 0.2, 0.6], 0.3),
        (40.0, [0.3, 0.3, 0.0], 0.1),
    ]);
    for rotate in [[30.0, 60.0, 10.0], [-20.0, 135.0, 70.0], [0.0, 0.0, 0.0]] {
        let view = view_of(&vol, 36, rotate);
        for kind in [
            LaneIntegrator::Exact,
            LaneIntegrator::Linear,
            LaneIntegrator::Average,
        ] {
            let scalar = image_by(&vol, &view, &t, kind, Path::Scalar);
            let lanes = image_by(&vol, &view, &t, kind, Path::Lanes(LaneIsa::best()));
            let d = max_diff(&scalar, &lanes);
            assert!(d < 1e-6, "{rotate:?} {kind:?}: {d}");
        }
    }
}

#[test]
fn slices_lanes_agree_with_the_f64_traversal() {
    // The `slices` subset (every plane of the dominant axis, the leaves' boundary planes of
    // the others) through both traversals, on views where each axis dominates, an
    // axis-aligned one (one family) and one edge-on to an axis (two families).
    let vol = smooth_field([21, 19, 23], 8);
    for rotate in [
        [30.0, 45.0, 0.0],
        [90.0, 30.0, 0.0],
        [10.0, -70.0, 20.0],
        [0.0, 0.0, 0.0],
        [0.0, 30.0, 0.0],
    ] {
        let view = view_of(&vol, 41, rotate);
        let slices = Crossings::of(crate::integrate::IntegratorKind::Slices { step: 1 }, &view);
        for tf in lane_tfs() {
            let scalar = image_with(
                &vol,
                &view,
                &tf,
                LaneIntegrator::Exact,
                slices,
                Path::Scalar,
            );
            let lanes = image_with(
                &vol,
                &view,
                &tf,
                LaneIntegrator::Exact,
                slices,
                Path::Lanes(LaneIsa::Portable),
            );
            let d = max_diff(&scalar, &lanes);
            let bound = if tf.max_tau() > 10.0 { 2e-5 } else { 1e-6 };
            assert!(d < bound, "{rotate:?}: slices lanes off by {d}");
            for isa in LaneIsa::available() {
                let simd = image_with(
                    &vol,
                    &view,
                    &tf,
                    LaneIntegrator::Exact,
                    slices,
                    Path::Lanes(isa),
                );
                assert!(max_diff(&lanes, &simd) == 0.0, "{rotate:?} {isa:?}");
            }
        }
    }
}
