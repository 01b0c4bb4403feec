//! The scene the cluster crate's tests render: a small Marschner-Lobb volume in memory, seen
//! at an oblique view with the default transfer function of its value range.

use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::generate::{Generator, Synthetic};
use przsweep_octree::DType;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::scene::default_transfer_for_range;
use przsweep_sweep::transfer::TransferFunction;

/// Marschner-Lobb of `dims` samples (f32) in memory, in leaves of 4 cells.
pub(crate) fn ml_volume(dims: [usize; 3]) -> InCoreVolume {
    let mut g = Generator::new(Synthetic::MarschnerLobb, dims, DType::F32).unwrap();
    InCoreVolume::from_source(&mut g, 4).unwrap()
}

/// A `width x height` view of `vol` at rotation (25, 40, 10), zoom 1.1, and the default
/// transfer function of its value range.
pub(crate) fn view_and_tf(
    vol: &dyn BrickSource,
    width: u32,
    height: u32,
) -> (View, TransferFunction) {
    let camera = Camera {
        size: [width, height],
        rotate: [25.0, 40.0, 10.0],
        zoom: 1.1,
    };
    let view = View::new(&camera, vol.info().dims, vol.info().axes);
    let (lo, hi) = vol.node_range(0);
    (view, default_transfer_for_range(lo as f64, hi as f64))
}
