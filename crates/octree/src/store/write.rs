//! Preprocessing: streams a volume slice by slice into a store file of leaf bricks.
//!
//! Only a rolling ring of `min(2 L + 3, nz)` z-slices is held, plus one padded leaf buffer per
//! worker thread, so peak memory is about `(2 L + 3) * nx * ny * bytes + threads * (L + 3)^3 *
//! bytes` whatever the volume size. A leaf layer needs `L + 3` planes (its `L + 1` vertex
//! planes plus a ghost plane each side); when the last of them is read, the layer goes to a
//! packer thread, which cuts its leaves out of the ring with row copies, checksums them and
//! writes each with one `pwrite` at its precomputed offset, the leaves in parallel (rayon),
//! while the reader goes on with the next layer's `L + 1` planes. Those overwrite only planes
//! below the packed layer (slice `z` goes to slot `z mod (2 L + 3)`), and the reader waits for
//! the packed layer before it hands over the next, so at most one layer is in flight.

use super::atomic::AtomicOutput;
use super::format::{self, Header, LeafEntry, NodeEntry, FLAG_CONSTANT};
use super::StoreSummary;
use crate::bricks::node_ranges_from_leaves;
use crate::input::SliceSource;
use crate::layout::{Layout, Leaf};
use crate::{DType, Error, Result};
use rayon::prelude::*;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::RwLock;

/// The leaf size used when none is given.
pub const DEFAULT_LEAF_SIZE: usize = 32;

/// How to preprocess.
#[derive(Debug, Clone)]
pub struct WriteOptions {
    /// Cells per leaf per axis (>= 1).
    pub leaf_size: usize,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            leaf_size: DEFAULT_LEAF_SIZE,
            progress: false,
        }
    }
}

/// Reads every slice of `source` and writes the store to `output` (atomically: on any error
/// no output and no temp file remain). Returns what `przsweep info` would print.
pub fn write(
    source: &mut dyn SliceSource,
    output: &Path,
    opts: &WriteOptions,
) -> Result<StoreSummary> {
    let info = source.info().clone();
    info.check_dims()?;
    if opts.leaf_size == 0 {
        return Err(Error::new(&info.path, "leaf size must be at least 1"));
    }
    if info.dims.iter().any(|&d| d > u32::MAX as usize) {
        return Err(Error::new(
            &info.path,
            "every axis must have fewer than 2^32 samples",
        ));
    }
    let dims = info.dims;
    let dtype = info.dtype;
    let layout = Layout::new(dims, opts.leaf_size);
    let format::Plan {
        data_start,
        leaves: places,
        file_len,
    } = format::plan(&layout, dtype)
        .ok_or_else(|| Error::new(&info.path, "store size overflows"))?;

    // The buffers come first: a volume too large for memory fails before any file exists.
    // The ring holds two leaf layers' planes (module doc): the reader fills one layer while
    // the packer cuts the previous one.
    let slice_bytes = info.slice_bytes();
    let ring = opts
        .leaf_size
        .saturating_mul(2)
        .saturating_add(3)
        .min(dims[2]);
    if ring.checked_mul(slice_bytes).is_none() {
        return Err(Error::new(&info.path, "slab size overflows"));
    }
    crate::memory::check_fits(
        &info.path,
        &format!("preprocessing (a slab of {ring} z-slices)"),
        (ring * slice_bytes) as u64,
    )?;
    let slots: Vec<RwLock<Vec<u8>>> = (0..ring)
        .map(|_| {
            crate::memory::zeroed(&info.path, "preprocessing (one z-slice)", slice_bytes)
                .map(RwLock::new)
        })
        .collect::<Result<_>>()?;
    let max_leaf = places.iter().map(|p| p.1).max().unwrap_or(0) as usize;
    // One padded leaf per worker thread (allocated by each task below); checked here once.
    drop(crate::memory::zeroed(
        &info.path,
        "one padded leaf per thread",
        max_leaf.saturating_mul(rayon::current_num_threads()),
    )?);

    super::atomic::remove_stale_temps(output);
    let out = AtomicOutput::create(output)?;
    let file = out.file();
    let werr = |e| Error::io(output, "writing store", e);
    file.set_len(file_len).map_err(werr)?;
    let mut entries = vec![
        LeafEntry {
            offset: 0,
            length: 0,
            checksum: 0,
            min_bits: 0,
            max_bits: 0,
            flags: 0,
        };
        layout.leaves().len()
    ];
    let grid = layout.grid();
    let bar = crate::progress::bar(dims[2] as u64, "preprocess", opts.progress);
    let packer = LayerPacker {
        layout: &layout,
        places: &places,
        slots: &slots,
        dims,
        dtype,
        max_leaf,
        file,
        output,
    };
    let packed = std::thread::scope(|scope| -> Result<Vec<(usize, LeafEntry)>> {
        // Layers go to the packer thread one at a time; each result comes back before the
        // next layer is sent, so at most one layer is in flight.
        let (to_pack, layers) = std::sync::mpsc::sync_channel::<usize>(1);
        let (done, results) = std::sync::mpsc::channel::<Result<Vec<(usize, LeafEntry)>>>();
        let packer = &packer;
        let worker = scope.spawn(move || {
            for layer in layers {
                let result = packer.pack(layer);
                let failed = result.is_err();
                if done.send(result).is_err() || failed {
                    break;
                }
            }
        });
        let mut all = Vec::with_capacity(entries.len());
        let mut in_flight = false;
        let wait = |all: &mut Vec<(usize, LeafEntry)>| -> Result<()> {
            // The worker only hangs up after sending an error, or by panicking (re-raised
            // by the scope).
            match results.recv() {
                Ok(r) => r.map(|v| all.extend(v)),
                Err(_) => Err(Error::new(output, "the packing thread stopped")),
            }
        };
        let mut layer = 0usize;
        let mut read = || -> Result<()> {
            for z in 0..dims[2] {
                {
                    let mut slot = slots[z % ring].write().expect("slot lock");
                    source.read_slice(&mut slot)?;
                }
                bar.inc(1);
                // Every layer whose last needed plane (its upper ghost, clamped) is z is
                // complete.
                while layer < grid[2] && packer.last_plane(layer) == z {
                    if in_flight {
                        wait(&mut all)?;
                    }
                    to_pack
                        .send(layer)
                        .map_err(|_| Error::new(output, "the packing thread stopped"))?;
                    in_flight = true;
                    layer += 1;
                }
            }
            if in_flight {
                wait(&mut all)?;
            }
            Ok(())
        };
        let result = read();
        drop(to_pack);
        if let Err(panic) = worker.join() {
            std::panic::resume_unwind(panic);
        }
        result.map(|_| all)
    })?;
    for (id, entry) in packed {
        entries[id] = entry;
    }
    bar.finish_and_clear();

    let leaf_ranges: Vec<(f32, f32)> = entries.iter().map(|e| (e.min(), e.max())).collect();
    let node_ranges = node_ranges_from_leaves(&layout, &leaf_ranges);
    let nodes: Vec<NodeEntry> = layout
        .nodes()
        .iter()
        .zip(&node_ranges)
        .map(|(n, r)| NodeEntry {
            node: *n,
            min: r.0,
            max: r.1,
        })
        .collect();
    let header = Header {
        dims: dims.map(|d| d as u64),
        dtype_code: dtype.code(),
        axes: info.axes.cols,
        origin: info.axes.origin,
        leaf_size: opts.leaf_size as u64,
        depth: layout.depth(),
        leaf_count: entries.len() as u64,
        node_count: nodes.len() as u64,
        min: node_ranges[0].0,
        max: node_ranges[0].1,
        data_start,
    };
    // The header goes last, and its magic after the rest of it: a temp file cut short
    // before this point is never a valid store.
    let encoded = format::encode(&header, &nodes, &entries);
    let magic = format::MAGIC.len();
    file.write_all_at(&encoded[magic..], magic as u64)
        .map_err(werr)?;
    file.write_all_at(&encoded[..magic], 0).map_err(werr)?;
    out.commit()?;
    Ok(StoreSummary {
        path: output.display().to_string(),
        dims,
        dtype: dtype.name().to_string(),
        spacing: info.axes.spacing(),
        axes: info.axes.rows(),
        orientation: info.axes.orientation_code(),
        origin: info.axes.origin,
        value_range: [header.min, header.max],
        leaf_size: opts.leaf_size,
        depth: layout.depth(),
        leaves: entries.len(),
        constant_leaves: entries
            .iter()
            .filter(|e| e.flags & FLAG_CONSTANT != 0)
            .count(),
        nodes: nodes.len(),
        file_bytes: file_len,
    })
}

/// An estimate (from above for the samples) of the size of the store of a `dims` volume of `dtype` cut into leaves of
/// `leaf_size` cells (each leaf's padded samples rounded up to a page, plus the tables),
/// computed without building the layout; `None` when it overflows.
pub fn estimated_store_bytes(dims: [usize; 3], leaf_size: usize, dtype: DType) -> Option<u64> {
    let l = leaf_size.max(1) as u64;
    let leaves = dims.iter().try_fold(1u64, |acc, &d| {
        acc.checked_mul((d as u64).saturating_sub(1).div_ceil(l).max(1))
    })?;
    // A leaf has at most `leaf_size` cells per axis, and no more than the axis has, plus its
    // closing vertex and a ghost vertex on each side.
    let padded = dims.iter().try_fold(1u64, |acc, &d| {
        acc.checked_mul(l.min((d as u64).saturating_sub(1)).checked_add(3)?)
    })?;
    let leaf_bytes = format::align_up(padded.checked_mul(dtype.size() as u64)?)?;
    // Every leaf has a table entry, and at most two nodes per leaf exist.
    let tables =
        leaves.checked_mul((format::LEAF_ENTRY_LEN + 2 * format::NODE_ENTRY_LEN) as u64)?;
    leaves
        .checked_mul(leaf_bytes)?
        .checked_add(format::align_up(
            tables.checked_add(format::FIXED_LEN as u64 + 8)?,
        )?)
}

/// Copies leaf `leaf`'s padded samples out of the ring of slices into `buf` and returns the
/// min and max over its owned vertices. Slice `k` of the volume is `slices[k % slices.len()]`.
fn cut_leaf(
    leaf: &Leaf,
    dims: [usize; 3],
    dtype: DType,
    slices: &[&[u8]],
    buf: &mut [u8],
) -> (f32, f32) {
    let s = dtype.size();
    let p = leaf.padded_dims();
    let row_bytes = p[0] * s;
    let (x_lo, x_hi) = (leaf.cell_lo[0] as usize, leaf.cell_hi[0] as usize);
    let ghost_lo = x_lo.saturating_sub(1) * s;
    let ghost_hi = (x_hi + 1).min(dims[0] - 1) * s;
    // Away from the volume's x faces the padded row (ghost, owned, ghost) is one contiguous
    // run of the volume row: one copy instead of three.
    let contiguous = ghost_lo + s == x_lo * s && ghost_hi == (x_hi + 1) * s;
    let mut range = MinMax::new(dtype);
    for pk in 0..p[2] {
        let k = leaf.padded_to_volume(2, pk, dims);
        let slice = slices[k % slices.len()];
        for pj in 0..p[1] {
            let j = leaf.padded_to_volume(1, pj, dims);
            let row = &slice[j * dims[0] * s..][..dims[0] * s];
            let dst = &mut buf[(pk * p[1] + pj) * row_bytes..][..row_bytes];
            let owned = &row[x_lo * s..(x_hi + 1) * s];
            if contiguous {
                dst.copy_from_slice(&row[ghost_lo..ghost_hi + s]);
            } else {
                dst[..s].copy_from_slice(&row[ghost_lo..ghost_lo + s]);
                dst[s..row_bytes - s].copy_from_slice(owned);
                dst[row_bytes - s..].copy_from_slice(&row[ghost_hi..ghost_hi + s]);
            }
            if pk != 0 && pk != p[2] - 1 && pj != 0 && pj != p[1] - 1 {
                range.add(owned);
            }
        }
    }
    range.get()
}

/// Cuts and writes the leaves of one layer, from the ring slots that hold its planes.
struct LayerPacker<'a> {
    layout: &'a Layout,
    places: &'a [(u64, u64)],
    slots: &'a [RwLock<Vec<u8>>],
    dims: [usize; 3],
    dtype: DType,
    max_leaf: usize,
    file: &'a std::fs::File,
    output: &'a Path,
}

impl LayerPacker<'_> {
    /// The planes layer `layer` needs: its cells' vertices plus a ghost plane each side,
    /// clamped to the volume.
    fn planes(&self, layer: usize) -> (usize, usize) {
        let leaf = self.layout.leaf(self.layout.leaf_at([0, 0, layer]));
        let lo = (leaf.cell_lo[2] as usize).saturating_sub(1);
        let hi = (leaf.cell_hi[2] as usize + 1).min(self.dims[2] - 1);
        (lo, hi)
    }

    /// The last plane layer `layer` needs (it is complete once that plane is read).
    fn last_plane(&self, layer: usize) -> usize {
        self.planes(layer).1
    }

    /// Cuts, checksums and writes the leaves of layer `layer` in parallel (each task its own
    /// leaf buffer; `pwrite` at disjoint offsets needs no lock); returns their table entries.
    fn pack(&self, layer: usize) -> Result<Vec<(usize, LeafEntry)>> {
        let (lo, hi) = self.planes(layer);
        let ring = self.slots.len();
        let guards: Vec<_> = (lo..=hi)
            .map(|k| (k % ring, self.slots[k % ring].read().expect("slot lock")))
            .collect();
        let mut slices: Vec<&[u8]> = vec![&[]; ring];
        for (slot, g) in &guards {
            slices[*slot] = g.as_slice();
        }
        let grid = self.layout.grid();
        let layout = self.layout;
        let ids: Vec<usize> = (0..grid[1])
            .flat_map(|ly| (0..grid[0]).map(move |lx| layout.leaf_at([lx, ly, layer])))
            .collect();
        ids.par_iter()
            .map_init(
                || vec![0u8; self.max_leaf],
                |leaf_buf, &id| -> Result<(usize, LeafEntry)> {
                    let (offset, length) = self.places[id];
                    let buf = &mut leaf_buf[..length as usize];
                    let leaf = layout.leaf(id);
                    let (min, max) = cut_leaf(leaf, self.dims, self.dtype, &slices, buf);
                    self.file
                        .write_all_at(buf, offset)
                        .map_err(|e| Error::io(self.output, "writing store", e))?;
                    let entry = LeafEntry {
                        offset,
                        length,
                        checksum: xxhash_rust::xxh3::xxh3_64(buf),
                        min_bits: min.to_bits(),
                        max_bits: max.to_bits(),
                        flags: if min == max { FLAG_CONSTANT } else { 0 },
                    };
                    Ok((id, entry))
                },
            )
            .collect()
    }
}

/// A running min and max over little-endian samples of one dtype, kept in the native type.
enum MinMax {
    U8(u8, u8),
    U16(u16, u16),
    I16(i16, i16),
    F32(f32, f32),
    I8(i8, i8),
    U32(u32, u32),
    I32(i32, i32),
    F64(f64, f64),
}

/// Folds little-endian samples of `N` bytes, decoded by `from`, into `lo` and `hi`.
#[inline]
fn fold<T: PartialOrd + Copy, const N: usize>(
    bytes: &[u8],
    lo: &mut T,
    hi: &mut T,
    from: fn([u8; N]) -> T,
) {
    for c in bytes.chunks_exact(N) {
        let v = from(c.try_into().expect("N bytes"));
        if v < *lo {
            *lo = v;
        }
        if v > *hi {
            *hi = v;
        }
    }
}

impl MinMax {
    fn new(dtype: DType) -> Self {
        match dtype {
            DType::U8 => MinMax::U8(u8::MAX, u8::MIN),
            DType::U16 => MinMax::U16(u16::MAX, u16::MIN),
            DType::I16 => MinMax::I16(i16::MAX, i16::MIN),
            DType::F32 => MinMax::F32(f32::INFINITY, f32::NEG_INFINITY),
            DType::I8 => MinMax::I8(i8::MAX, i8::MIN),
            DType::U32 => MinMax::U32(u32::MAX, u32::MIN),
            DType::I32 => MinMax::I32(i32::MAX, i32::MIN),
            DType::F64 => MinMax::F64(f64::INFINITY, f64::NEG_INFINITY),
        }
    }

    /// Folds a run of samples in (one tight loop per dtype).
    fn add(&mut self, bytes: &[u8]) {
        match self {
            MinMax::U8(lo, hi) => {
                for &v in bytes {
                    *lo = (*lo).min(v);
                    *hi = (*hi).max(v);
                }
            }
            MinMax::U16(lo, hi) => {
                for c in bytes.chunks_exact(2) {
                    let v = u16::from_le_bytes([c[0], c[1]]);
                    *lo = (*lo).min(v);
                    *hi = (*hi).max(v);
                }
            }
            MinMax::I16(lo, hi) => {
                for c in bytes.chunks_exact(2) {
                    let v = i16::from_le_bytes([c[0], c[1]]);
                    *lo = (*lo).min(v);
                    *hi = (*hi).max(v);
                }
            }
            MinMax::F32(lo, hi) => {
                for c in bytes.chunks_exact(4) {
                    let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                    *lo = lo.min(v);
                    *hi = hi.max(v);
                }
            }
            MinMax::I8(lo, hi) => fold(bytes, lo, hi, i8::from_le_bytes),
            MinMax::U32(lo, hi) => fold(bytes, lo, hi, u32::from_le_bytes),
            MinMax::I32(lo, hi) => fold(bytes, lo, hi, i32::from_le_bytes),
            MinMax::F64(lo, hi) => fold(bytes, lo, hi, f64::from_le_bytes),
        }
    }

    fn get(&self) -> (f32, f32) {
        match *self {
            MinMax::U8(lo, hi) => (lo as f32, hi as f32),
            MinMax::U16(lo, hi) => (lo as f32, hi as f32),
            MinMax::I16(lo, hi) => (lo as f32, hi as f32),
            MinMax::F32(lo, hi) => (lo, hi),
            // As the renderer sees the samples (rounded to f32).
            MinMax::I8(lo, hi) => (lo as f32, hi as f32),
            MinMax::U32(lo, hi) => (lo as f32, hi as f32),
            MinMax::I32(lo, hi) => (lo as f32, hi as f32),
            MinMax::F64(lo, hi) => (lo as f32, hi as f32),
        }
    }
}
