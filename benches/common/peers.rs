//! The headline scene (the one scripts/bench-vs-vtk renders with VTK too), shared by the benches
//! that render it: Marschner-Lobb `n^3` u8 in memory, a square image, rotation (30, 45, 0) and its
//! transfer function. The transfer function lives in `peers-tf.txt` beside this file, in the `--tf`
//! syntax, which the scripts (`scripts/bench-*`, `compare-builds`, ...) pass to the binary as it
//! is.

use przsweep_octree::bricks::InCoreVolume;
use przsweep_octree::generate::{Generator, Synthetic};
use przsweep_octree::store::DEFAULT_LEAF_SIZE;
use przsweep_octree::DType;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::scene::transfer_from_rows;
use przsweep_sweep::transfer::TransferFunction;

/// The headline scene's transfer function in the `--tf` syntax (`V:R,G,B,TAU;...`).
pub const PEERS_TF: &str = include_str!("peers-tf.txt");

/// The headline scene's rotation, degrees about x, y, z.
pub const PEERS_ROTATE: [f64; 3] = [30.0, 45.0, 0.0];

/// [`PEERS_TF`] as a transfer function: each `;`-separated point is `V:R,G,B,TAU`.
pub fn peers_tf() -> TransferFunction {
    let rows: Vec<Vec<f64>> = PEERS_TF
        .trim()
        .split(';')
        .map(|point| {
            point
                .split([':', ','])
                .map(|x| x.trim().parse().expect("a number in peers-tf.txt"))
                .collect()
        })
        .collect();
    transfer_from_rows(&rows).expect("the headline transfer function is valid")
}

/// The headline scene at volume edge `n` and image edge `side`: the volume in memory (default
/// leaf size), the view and the transfer function.
pub fn peers_scene(n: usize, side: u32) -> (InCoreVolume, View, TransferFunction) {
    let dims = [n; 3];
    let mut gen = Generator::new(Synthetic::MarschnerLobb, dims, DType::U8)
        .expect("Marschner-Lobb generator");
    let vol = InCoreVolume::from_source(&mut gen, DEFAULT_LEAF_SIZE).expect("in-core volume");
    let cam = Camera {
        size: [side, side],
        rotate: PEERS_ROTATE,
        zoom: 1.0,
    };
    let view = View::new(&cam, dims, [1.0; 3]);
    (vol, view, peers_tf())
}
