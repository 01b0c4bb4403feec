//! The renderer's view of a volume: leaves on demand, whether from a store or from memory.

use crate::input::{SliceSource, VolumeInfo};
use crate::layout::Layout;
use crate::{Error, Result};

/// A volume split into leaves that a renderer can fetch one at a time.
///
/// Implementations: [`crate::store::Store`] (memory-mapped, out-of-core) and
/// [`InCoreVolume`] (the whole volume in RAM, for small inputs the user renders directly).
pub trait BrickSource: Sync {
    /// Dims, dtype and axis matrix.
    fn info(&self) -> &VolumeInfo;

    /// The split into leaves and the octree.
    fn layout(&self) -> &Layout;

    /// Min and max over the owned vertices of leaf `leaf` (not its ghost layer).
    fn leaf_range(&self, leaf: usize) -> (f32, f32);

    /// Min and max over all leaves under octree node `node`.
    fn node_range(&self, node: usize) -> (f32, f32);

    /// Copies leaf `leaf`'s padded samples (owned vertices plus ghost layer, x fastest,
    /// dims [`crate::layout::Leaf::padded_dims`]) into `out` as f32, replacing its contents.
    fn read_leaf(&self, leaf: usize, out: &mut Vec<f32>) -> Result<()>;

    /// Tells the source that `leaf` will be needed soon (a read-ahead hint; may do nothing).
    fn will_need(&self, _leaf: usize) {}

    /// Tells the source that the caller is done with `leaf` for now (may drop its pages).
    fn release(&self, _leaf: usize) {}

    /// Leaves read so far (each leaf counted once per read).
    fn leaves_loaded(&self) -> u64 {
        0
    }

    /// Sample bytes read so far.
    fn bytes_read(&self) -> u64 {
        0
    }
}

/// A whole volume held in memory as f32, split into leaves on the fly.
pub struct InCoreVolume {
    info: VolumeInfo,
    layout: Layout,
    data: Vec<f32>,
    leaf_ranges: Vec<(f32, f32)>,
    node_ranges: Vec<(f32, f32)>,
    loaded: std::sync::atomic::AtomicU64,
}

impl InCoreVolume {
    /// Reads every slice of `source` into memory and splits it into leaves of `leaf_size`.
    pub fn from_source(source: &mut dyn SliceSource, leaf_size: usize) -> Result<InCoreVolume> {
        let info = source.info().clone();
        let [nx, ny, nz] = info.dims;
        let mut data = Vec::with_capacity(nx * ny * nz);
        let mut slice = vec![0u8; nx * ny * info.dtype.size()];
        for _ in 0..nz {
            source.read_slice(&mut slice)?;
            info.dtype.decode_le_into(&slice, &mut data);
        }
        InCoreVolume::from_f32(info, data, leaf_size)
    }

    /// Samples `f(i, j, k)` at every vertex of `dims` (f32, in memory; for tests and small
    /// synthetic volumes). `path` names the volume in messages.
    pub fn from_fn(
        path: &str,
        dims: [usize; 3],
        spacing: [f64; 3],
        leaf_size: usize,
        f: impl Fn(usize, usize, usize) -> f32,
    ) -> Result<InCoreVolume> {
        let n = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        let mut data = Vec::with_capacity(n.unwrap_or(0));
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    data.push(f(i, j, k));
                }
            }
        }
        let info = VolumeInfo {
            path: path.into(),
            dims,
            dtype: crate::DType::F32,
            axes: crate::Axes::diagonal(spacing),
        };
        InCoreVolume::from_f32(info, data, leaf_size)
    }

    /// Wraps samples already in memory (x fastest), checking their count against the dims.
    pub fn from_f32(info: VolumeInfo, data: Vec<f32>, leaf_size: usize) -> Result<InCoreVolume> {
        let [nx, ny, nz] = info.dims;
        if data.len() != nx * ny * nz {
            return Err(Error::new(
                &info.path,
                format!("{} samples for dims {nx}x{ny}x{nz}", data.len()),
            ));
        }
        info.check_dims()?;
        if leaf_size == 0 {
            return Err(Error::new(&info.path, "leaf size must be at least 1"));
        }
        let layout = Layout::new(info.dims, leaf_size);
        let leaf_ranges: Vec<(f32, f32)> = layout
            .leaves()
            .iter()
            .map(|leaf| {
                let mut r = (f32::INFINITY, f32::NEG_INFINITY);
                for k in leaf.cell_lo[2]..=leaf.cell_hi[2] {
                    for j in leaf.cell_lo[1]..=leaf.cell_hi[1] {
                        let row = nx * (j as usize + ny * k as usize);
                        for &v in
                            &data[row + leaf.cell_lo[0] as usize..=row + leaf.cell_hi[0] as usize]
                        {
                            r = (r.0.min(v), r.1.max(v));
                        }
                    }
                }
                r
            })
            .collect();
        let node_ranges = node_ranges_from_leaves(&layout, &leaf_ranges);
        Ok(InCoreVolume {
            info,
            layout,
            data,
            leaf_ranges,
            node_ranges,
            loaded: Default::default(),
        })
    }

    /// The sample at vertex `(i, j, k)`.
    pub fn sample(&self, i: usize, j: usize, k: usize) -> f32 {
        let [nx, ny, _] = self.info.dims;
        self.data[i + nx * (j + ny * k)]
    }

    /// All samples, x fastest.
    pub fn samples(&self) -> &[f32] {
        &self.data
    }
}

/// Aggregates per-leaf (min, max) into per-node (min, max) using each node's leaf range.
pub fn node_ranges_from_leaves(layout: &Layout, leaf_ranges: &[(f32, f32)]) -> Vec<(f32, f32)> {
    layout
        .nodes()
        .iter()
        .map(|n| {
            leaf_ranges[n.leaf_start as usize..n.leaf_end as usize]
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |a, r| {
                    (a.0.min(r.0), a.1.max(r.1))
                })
        })
        .collect()
}

impl BrickSource for InCoreVolume {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn layout(&self) -> &Layout {
        &self.layout
    }

    fn leaf_range(&self, leaf: usize) -> (f32, f32) {
        self.leaf_ranges[leaf]
    }

    fn node_range(&self, node: usize) -> (f32, f32) {
        self.node_ranges[node]
    }

    fn read_leaf(&self, leaf: usize, out: &mut Vec<f32>) -> Result<()> {
        let dims = self.info.dims;
        let l = self.layout.leaf(leaf);
        let p = l.padded_dims();
        out.clear();
        out.reserve(l.padded_len());
        for pk in 0..p[2] {
            let k = l.padded_to_volume(2, pk, dims);
            for pj in 0..p[1] {
                let j = l.padded_to_volume(1, pj, dims);
                let row = dims[0] * (j + dims[1] * k);
                for pi in 0..p[0] {
                    out.push(self.data[row + l.padded_to_volume(0, pi, dims)]);
                }
            }
        }
        self.loaded
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn leaves_loaded(&self) -> u64 {
        self.loaded.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// A [`BrickSource`] whose read of one leaf fails as a corrupt leaf would (`STORE: leaf N:
/// checksum mismatch`, with `path` as the store's name), everything else being `inner`'s: for
/// testing how code built on brick sources handles a failed read.
pub struct FailingLeaf<S> {
    /// The source that serves every other read.
    pub inner: S,
    /// The leaf whose read fails.
    pub bad_leaf: usize,
    /// The file name the error gives.
    pub path: std::path::PathBuf,
}

impl<S: BrickSource> BrickSource for FailingLeaf<S> {
    fn info(&self) -> &VolumeInfo {
        self.inner.info()
    }

    fn layout(&self) -> &Layout {
        self.inner.layout()
    }

    fn leaf_range(&self, leaf: usize) -> (f32, f32) {
        self.inner.leaf_range(leaf)
    }

    fn node_range(&self, node: usize) -> (f32, f32) {
        self.inner.node_range(node)
    }

    fn read_leaf(&self, leaf: usize, out: &mut Vec<f32>) -> Result<()> {
        if leaf == self.bad_leaf {
            return Err(Error::new(
                &self.path,
                format!("leaf {leaf}: checksum mismatch"),
            ));
        }
        self.inner.read_leaf(leaf, out)
    }
}
