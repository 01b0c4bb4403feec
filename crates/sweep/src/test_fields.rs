//! Test volumes and transfer functions shared by the render and shading tests.

use crate::transfer::{ControlPoint, TransferFunction};
use przsweep_octree::bricks::InCoreVolume;

/// A volume sampled from `f(i, j, k)` at the vertex indices.
pub(crate) fn vertex_volume(
    dims: [usize; 3],
    spacing: [f64; 3],
    leaf: usize,
    f: impl Fn(usize, usize, usize) -> f32,
) -> InCoreVolume {
    InCoreVolume::from_fn("test.raw", dims, spacing, leaf, f).unwrap()
}

/// A transfer function from `(v, rgb, tau)` rows.
pub(crate) fn tf(points: &[(f64, [f64; 3], f64)]) -> TransferFunction {
    TransferFunction::new(
        points
            .iter()
            .map(|&(v, rgb, tau)| ControlPoint { v, rgb, tau })
            .collect(),
    )
    .unwrap()
}

/// A smooth, non-trivial test field (anisotropic spacing).
pub(crate) fn smooth_field(dims: [usize; 3], leaf: usize) -> InCoreVolume {
    vertex_volume(dims, [1.0, 0.9, 1.1], leaf, |i, j, k| {
        let (x, y, z) = (i as f32, j as f32, k as f32);
        50.0 + 20.0 * (0.7 * x).sin() * (0.5 * y + 0.3).cos() + 15.0 * (0.4 * z - 0.2 * x).sin()
    })
}

/// A transfer function with several control points over [`smooth_field`]'s range.
pub(crate) fn ramp_tf() -> TransferFunction {
    tf(&[
        (30.0, [0.0, 0.0, 0.0], 0.0),
        (45.0, [1.0, 0.5, 0.2], 0.15),
        (60.0, [0.3, 0.9, 0.4], 0.05),
        (75.0, [1.0, 1.0, 1.0], 0.4),
        (85.0, [0.0, 0.0, 1.0], 0.0),
    ])
}
