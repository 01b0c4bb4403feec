//! The in-process side of the renderer tests: synthetic and constant volumes in memory and
//! as stores,
//! cameras, the transfer function of the accuracy tests, a smooth test field and a small
//! deterministic random number generator.

use przsweep_octree::bricks::InCoreVolume;
use przsweep_octree::generate::{Generator, Synthetic};
use przsweep_octree::input::SliceSource;
use przsweep_octree::store::{self, OpenOptions, Store, StoreSummary, WriteOptions};
use przsweep_octree::DType;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::scene::transfer_from_rows;
use przsweep_sweep::transfer::TransferFunction;

/// A generated volume `kind` of `dims` in memory with leaves of `leaf`, with the generator's
/// `seed` when given.
pub fn synthetic(
    kind: Synthetic,
    dims: [usize; 3],
    dtype: DType,
    seed: Option<u64>,
    leaf: usize,
) -> InCoreVolume {
    let mut g = Generator::new(kind, dims, dtype).unwrap();
    if let Some(seed) = seed {
        g = g.with_seed(seed);
    }
    InCoreVolume::from_source(&mut g, leaf).unwrap()
}

/// The generated volume `kind` of `dims` written as a store at `path` with leaves of `leaf`
/// (the generator's default seed), opened.
pub fn synthetic_store(
    path: &std::path::Path,
    kind: Synthetic,
    dims: [usize; 3],
    dtype: DType,
    leaf: usize,
) -> Store {
    let mut gen = Generator::new(kind, dims, dtype).unwrap();
    write_store(&mut gen, path, leaf).unwrap();
    open_store(path)
}

/// `source` preprocessed into a store at `output` with leaves of `leaf` (no progress bar):
/// what `store::write` returns.
pub fn write_store(
    source: &mut dyn SliceSource,
    output: &std::path::Path,
    leaf: usize,
) -> przsweep_octree::Result<StoreSummary> {
    let opts = WriteOptions {
        leaf_size: leaf,
        progress: false,
    };
    store::write(source, output, &opts)
}

/// The store at `path`, opened with the default options (checksums verified).
pub fn open_store(path: &std::path::Path) -> Store {
    Store::open(path, &OpenOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A volume of `dims` holding `value` everywhere, unit spacing, leaves of `leaf`; `name`
/// names it in messages.
pub fn constant(name: &str, dims: [usize; 3], value: f32, leaf: usize) -> InCoreVolume {
    InCoreVolume::from_fn(name, dims, [1.0; 3], leaf, |_, _, _| value).unwrap()
}

/// A camera of `size` pixels at `rotate` (degrees) and `zoom`.
pub fn camera(size: [u32; 2], rotate: [f64; 3], zoom: f64) -> Camera {
    Camera { size, rotate, zoom }
}

/// The view of [`camera`] on a grid of `dims` with unit spacing.
pub fn view(size: [u32; 2], rotate: [f64; 3], zoom: f64, dims: [usize; 3]) -> View {
    View::new(&camera(size, rotate, zoom), dims, [1.0; 3])
}

/// A transfer function over [0, 1] with interior control points (so `exact` splits
/// segments) and optical depths of order 1 over the small test volumes.
pub fn interior_tf() -> TransferFunction {
    transfer_from_rows(&[
        vec![0.05, 0.1, 0.2, 0.9, 0.0],
        vec![0.3, 0.2, 0.8, 0.4, 0.15],
        vec![0.55, 1.0, 0.9, 0.2, 0.05],
        vec![0.8, 1.0, 0.3, 0.1, 0.3],
        vec![1.0, 1.0, 1.0, 1.0, 0.1],
    ])
    .unwrap()
}

/// A smooth deterministic test field value at vertex (i, j, k), in [0, 1].
pub fn field(i: usize, j: usize, k: usize) -> f64 {
    let (x, y, z) = (i as f64, j as f64, k as f64);
    0.5 + 0.25 * (0.37 * x + 0.11 * y).sin() + 0.25 * (0.23 * z - 0.19 * y).cos()
}

/// A small deterministic random number generator: Knuth's MMIX linear congruential step
/// (`x <- 6364136223846793005 x + 1442695040888963407` mod 2^64), read from its high bits,
/// the well-mixed ones.
pub struct Lcg(pub u64);

impl Lcg {
    /// The next state.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// A whole number below `n` (from the top 31 bits).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 33) % n as u64) as usize
    }

    /// A number in [0, 1) (from the top 53 bits).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
