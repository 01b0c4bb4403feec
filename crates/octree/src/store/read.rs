//! Opening a store: memory-maps the file, validates header and tables against the layout,
//! and hands out leaves (checksummed on first use) as bytes, typed views or f32.

use super::format::{self, LeafEntry, FLAG_CONSTANT, MAGIC, VERSION};
use super::StoreSummary;
use crate::bricks::{node_ranges_from_leaves, BrickSource};
use crate::input::VolumeInfo;
use crate::layout::Layout;
use crate::{DType, Error, Result};
use memmap2::{Advice, Mmap, UncheckedAdvice};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The span Linux maps around a faulting page of a file mapping (its default
/// `fault_around_bytes`, a power of two), which [`Store::release`] drops as a whole.
const FAULT_AROUND_BYTES: usize = 64 << 10;

/// How many bytes of released leaves' pages may stay mapped before all are dropped at once
/// ([`Store::release`]).
pub const RELEASE_BATCH_BYTES: usize = 8 << 20;

/// How to open a store.
#[derive(Debug, Clone)]
pub struct OpenOptions {
    /// Check each leaf's xxh3 checksum the first time it is used.
    pub verify_checksums: bool,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions {
            verify_checksums: true,
        }
    }
}

/// An open, validated, memory-mapped store.
pub struct Store {
    path: PathBuf,
    /// The open file, kept to check its length before each leaf is read.
    file: File,
    map: Mmap,
    info: VolumeInfo,
    layout: Layout,
    leaves: Vec<LeafEntry>,
    /// `(offset, length)` of each leaf as usize, validated against the mapping at open.
    spans: Vec<(usize, usize)>,
    leaf_ranges: Vec<(f32, f32)>,
    node_ranges: Vec<(f32, f32)>,
    value_range: (f32, f32),
    verify: bool,
    /// Bit `id` set once leaf `id` has been checked: its checksum when verifying, and for
    /// f32 stores that every sample is finite (NaN would poison the renderer).
    verified: Vec<AtomicU64>,
    leaves_loaded: AtomicU64,
    bytes_touched: AtomicU64,
    /// Bytes of released leaves' windows whose pages may still be mapped.
    release_pending: std::sync::atomic::AtomicUsize,
}

impl Store {
    /// Opens and validates the store at `path`; every problem is an error naming `path`.
    pub fn open(path: &Path, opts: &OpenOptions) -> Result<Store> {
        // Damage (a header or table that contradicts itself, a file of the wrong length) and
        // header fields this store cannot have are told apart for callers.
        let corrupt = |offset: Option<u64>, msg: String| Error::corrupt(path, None, offset, msg);
        let header = |field: &str, msg: String| Error::header(path, field, msg);
        // A FIFO or device would block or never end: look before opening.
        crate::input::check_regular_file(path, "store")?;
        let file = File::open(path).map_err(|e| Error::io(path, "opening store", e))?;
        let len = file
            .metadata()
            .map_err(|e| Error::io(path, "opening store", e))?
            .len();
        if len < MAGIC.len() as u64 {
            return Err(header(
                "magic",
                format!("not a przsweep store ({len} bytes)"),
            ));
        }
        // SAFETY: the file is opened read-only and stores are never modified in place: the
        // writer builds a new file and renames it over the old one, so the inode mapped here
        // keeps its contents. (Another program truncating it would be outside that contract.)
        let map = unsafe { Mmap::map(&file) }.map_err(|e| Error::io(path, "mapping store", e))?;
        let b: &[u8] = &map;
        if b[..8] != MAGIC {
            return Err(header("magic", "not a przsweep store (bad magic)".into()));
        }
        let expected_min = format::FIXED_LEN as u64 + format::CHECKSUM_LEN as u64;
        let version = b
            .get(8..12)
            .map(|v| u32::from_le_bytes([v[0], v[1], v[2], v[3]]))
            .ok_or_else(|| {
                corrupt(
                    Some(len),
                    format!("truncated: {len} bytes, expected at least {expected_min}"),
                )
            })?;
        if version == 1 {
            return Err(Error::unsupported(
                path,
                format!(
                    "store version 1 has no axis matrix (this build reads version {VERSION}): \
                 preprocess the volume again"
                ),
            ));
        }
        if version != VERSION {
            return Err(Error::unsupported(
                path,
                format!("unsupported store version {version} (this build reads {VERSION})"),
            ));
        }
        let h = format::decode_header(b).ok_or_else(|| {
            corrupt(
                Some(len),
                format!("truncated: {len} bytes, expected at least {expected_min}"),
            )
        })?;
        let hlen = format::header_len(h.node_count, h.leaf_count)
            .ok_or_else(|| corrupt(None, "header is corrupted (table sizes overflow)".into()))?;
        if len < hlen {
            return Err(corrupt(
                Some(len),
                format!("truncated: {len} bytes, expected at least {hlen}"),
            ));
        }
        let body = hlen as usize - format::CHECKSUM_LEN;
        let stored = u64::from_le_bytes(b[body..hlen as usize].try_into().expect("8 bytes"));
        if stored != xxhash_rust::xxh3::xxh3_64(&b[..body]) {
            return Err(corrupt(
                None,
                "header is corrupted (checksum mismatch)".into(),
            ));
        }
        let dtype = DType::from_code(h.dtype_code)
            .ok_or_else(|| header("dtype", format!("unknown dtype code {}", h.dtype_code)))?;
        let mut dims = [0usize; 3];
        for (d, &stored) in dims.iter_mut().zip(&h.dims) {
            *d = usize::try_from(stored)
                .ok()
                .filter(|&d| d <= u32::MAX as usize)
                .ok_or_else(|| header("dims", format!("dims {:?} are too large", h.dims)))?;
        }
        let info = VolumeInfo {
            path: path.to_path_buf(),
            dims,
            dtype,
            axes: crate::Axes::from_cols(h.axes).with_origin(h.origin),
        };
        info.check_dims()?;
        let leaf_size = usize::try_from(h.leaf_size)
            .ok()
            .filter(|&l| l >= 1)
            .ok_or_else(|| header("leaf_size", format!("invalid leaf size {}", h.leaf_size)))?;
        // The leaf count follows from dims and leaf size; checking it before building the
        // layout bounds the layout's size by the file's (each leaf has a table entry).
        let grid_count = dims.iter().try_fold(1u64, |acc, &d| {
            acc.checked_mul((d as u64 - 1).div_ceil(leaf_size as u64))
        });
        if grid_count != Some(h.leaf_count) {
            return Err(corrupt(
                None,
                "leaf table does not match the dims and leaf size".into(),
            ));
        }
        let layout = Layout::new(dims, leaf_size);
        if layout.depth() != h.depth || layout.nodes().len() as u64 != h.node_count {
            return Err(corrupt(
                None,
                "node table does not match the dims and leaf size".into(),
            ));
        }
        let nodes = format::decode_nodes(b, layout.nodes().len())
            .ok_or_else(|| corrupt(None, "header is truncated".into()))?;
        let leaves = format::decode_leaves(b, nodes.len(), layout.leaves().len())
            .ok_or_else(|| corrupt(None, "header is truncated".into()))?;
        let format::Plan {
            data_start,
            leaves: places,
            file_len,
        } = format::plan(&layout, dtype)
            .ok_or_else(|| header("dims", "store size overflows".into()))?;
        if h.data_start != data_start {
            return Err(corrupt(
                Some(h.data_start),
                format!("data starts at {}, expected {data_start}", h.data_start),
            ));
        }
        for (id, (e, &(offset, length))) in leaves.iter().zip(&places).enumerate() {
            if e.offset != offset || e.length != length {
                return Err(Error::corrupt(
                    path,
                    Some(id),
                    Some(e.offset),
                    format!(
                        "leaf {id} is at {}+{}, expected {offset}+{length}",
                        e.offset, e.length
                    ),
                ));
            }
            let (lo, hi) = (e.min(), e.max());
            if !(lo.is_finite() && hi.is_finite() && lo <= hi)
                || ((e.flags & FLAG_CONSTANT != 0) != (lo == hi))
            {
                return Err(Error::corrupt(
                    path,
                    Some(id),
                    None,
                    format!("leaf {id} has an invalid value range"),
                ));
            }
        }
        let leaf_ranges: Vec<(f32, f32)> = leaves.iter().map(|e| (e.min(), e.max())).collect();
        let node_ranges = node_ranges_from_leaves(&layout, &leaf_ranges);
        for (id, ((e, n), r)) in nodes
            .iter()
            .zip(layout.nodes())
            .zip(&node_ranges)
            .enumerate()
        {
            if e.node != *n || e.min.to_bits() != r.0.to_bits() || e.max.to_bits() != r.1.to_bits()
            {
                return Err(corrupt(
                    None,
                    format!("node {id} does not match the layout (corrupted node table)"),
                ));
            }
        }
        if h.min.to_bits() != node_ranges[0].0.to_bits()
            || h.max.to_bits() != node_ranges[0].1.to_bits()
        {
            return Err(corrupt(
                None,
                "volume value range does not match the leaves".into(),
            ));
        }
        if len < file_len {
            return Err(corrupt(
                Some(len),
                format!("truncated: {len} bytes, expected {file_len}"),
            ));
        }
        if len > file_len {
            return Err(corrupt(
                Some(file_len),
                format!("{len} bytes, expected {file_len} (trailing data)"),
            ));
        }
        let spans = places
            .iter()
            .map(|&(o, l)| (o as usize, l as usize))
            .collect();
        let value_range = node_ranges[0];
        // Everything the header holds is decoded and checked now: let the kernel drop its
        // pages (O(leaves) of them: 12 MB at 2048^3 with leaf size 32) instead of keeping
        // them resident for the whole render. The header ends before `data_start`, a page
        // boundary; a later read would fault the same bytes back in from the file.
        let header_pages = (data_start as usize).min(map.len()) / 4096 * 4096;
        if header_pages > 0 {
            // SAFETY: as in `release`: MADV_DONTNEED on a read-only, private file mapping only
            // discards the page cache view; nothing borrowed from the header is alive here.
            let _ =
                unsafe { map.unchecked_advise_range(UncheckedAdvice::DontNeed, 0, header_pages) };
        }
        let words = leaves.len().div_ceil(64);
        crate::cleanup::set_mapped_store(path);
        Ok(Store {
            path: path.to_path_buf(),
            file,
            map,
            info,
            layout,
            leaves,
            spans,
            leaf_ranges,
            node_ranges,
            value_range,
            verify: opts.verify_checksums,
            verified: (0..words).map(|_| AtomicU64::new(0)).collect(),
            leaves_loaded: AtomicU64::new(0),
            bytes_touched: AtomicU64::new(0),
            release_pending: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    /// The store's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The split into leaves and the octree (recomputed and checked against the file).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Dims, dtype and spacing; `path` is the store's.
    pub fn info(&self) -> &VolumeInfo {
        &self.info
    }

    /// Number of leaves.
    pub fn leaf_count(&self) -> usize {
        self.leaves.len()
    }

    /// Min and max over the owned vertices of leaf `id` (panics on an id out of range).
    pub fn leaf_range(&self, id: usize) -> (f32, f32) {
        self.leaf_ranges[id]
    }

    /// Min and max over the leaves under node `id` (panics on an id out of range).
    pub fn node_range(&self, id: usize) -> (f32, f32) {
        self.node_ranges[id]
    }

    /// Min and max over the whole volume.
    pub fn value_range(&self) -> (f32, f32) {
        self.value_range
    }

    /// True when every owned vertex of leaf `id` has the same value.
    pub fn is_constant(&self, id: usize) -> bool {
        self.leaves[id].flags & FLAG_CONSTANT != 0
    }

    /// Leaf `id`'s padded samples as stored (little-endian, native dtype), checksum-verified
    /// on first use when the store was opened with verification.
    pub fn leaf_bytes(&self, id: usize) -> Result<&[u8]> {
        let &(offset, length) = self.spans.get(id).ok_or_else(|| {
            Error::new(
                &self.path,
                format!("leaf {id} out of range ({} leaves)", self.spans.len()),
            )
        })?;
        self.check_still_whole(id, offset + length)?;
        let bytes = &self.map[offset..offset + length];
        let (word, bit) = (id / 64, 1u64 << (id % 64));
        let checked = || self.verified[word].load(Ordering::Acquire) & bit != 0;
        let is_f32 = self.info.dtype == DType::F32;
        if (self.verify || is_f32) && !checked() {
            if self.verify && xxhash_rust::xxh3::xxh3_64(bytes) != self.leaves[id].checksum {
                return Err(Error::corrupt(
                    &self.path,
                    Some(id),
                    Some(offset as u64),
                    format!("leaf {id} is corrupted (checksum mismatch)"),
                ));
            }
            if is_f32 {
                check_finite_leaf(&self.path, id, bytes)?;
            }
            self.verified[word].fetch_or(bit, Ordering::AcqRel);
        }
        self.leaves_loaded.fetch_add(1, Ordering::Relaxed);
        self.bytes_touched
            .fetch_add(length as u64, Ordering::Relaxed);
        Ok(bytes)
    }

    /// Refuses to touch the mapping when the file has been cut shorter than `end` since it
    /// was opened (reading a mapped page past the end of a file raises SIGBUS). The check and
    /// the read are not atomic: a truncation in between still raises SIGBUS, which
    /// [`crate::cleanup`] turns into an error line naming the store.
    fn check_still_whole(&self, id: usize, end: usize) -> Result<()> {
        let len = self
            .file
            .metadata()
            .map_err(|e| Error::io(&self.path, "checking the store's length", e))?
            .len();
        if len < end as u64 {
            return Err(Error::corrupt(
                &self.path,
                Some(id),
                Some(len),
                format!(
                    "the store was truncated to {len} bytes while in use (leaf {id} ends at \
                     byte {end})"
                ),
            ));
        }
        Ok(())
    }

    /// A zero-copy typed view of leaf `id` (the dtype must be `want`).
    fn typed<T: bytemuck::Pod>(&self, id: usize, want: DType) -> Result<&[T]> {
        if self.info.dtype != want {
            return Err(Error::new(
                &self.path,
                format!("store holds {} samples, not {want}", self.info.dtype),
            ));
        }
        if cfg!(target_endian = "big") {
            return Err(Error::unsupported(
                &self.path,
                "typed views need a little-endian machine",
            ));
        }
        let bytes = self.leaf_bytes(id)?;
        bytemuck::try_cast_slice(bytes).map_err(|e| {
            Error::new(
                &self.path,
                format!("leaf {id} cannot be viewed as {want}: {e:?}"),
            )
        })
    }

    /// Leaf `id` as u8 samples (zero-copy).
    pub fn leaf_u8(&self, id: usize) -> Result<&[u8]> {
        self.typed(id, DType::U8)
    }

    /// Leaf `id` as u16 samples (zero-copy).
    pub fn leaf_u16(&self, id: usize) -> Result<&[u16]> {
        self.typed(id, DType::U16)
    }

    /// Leaf `id` as i16 samples (zero-copy).
    pub fn leaf_i16(&self, id: usize) -> Result<&[i16]> {
        self.typed(id, DType::I16)
    }

    /// Leaf `id` as f32 samples (zero-copy).
    pub fn leaf_f32(&self, id: usize) -> Result<&[f32]> {
        self.typed(id, DType::F32)
    }

    /// Leaf `id` as i8 samples (zero-copy).
    pub fn leaf_i8(&self, id: usize) -> Result<&[i8]> {
        self.typed(id, DType::I8)
    }

    /// Leaf `id` as u32 samples (zero-copy).
    pub fn leaf_u32(&self, id: usize) -> Result<&[u32]> {
        self.typed(id, DType::U32)
    }

    /// Leaf `id` as i32 samples (zero-copy).
    pub fn leaf_i32(&self, id: usize) -> Result<&[i32]> {
        self.typed(id, DType::I32)
    }

    /// Leaf `id` as f64 samples (zero-copy).
    pub fn leaf_f64(&self, id: usize) -> Result<&[f64]> {
        self.typed(id, DType::F64)
    }

    /// Asks the kernel to read leaf `id`'s pages ahead (a hint; errors are ignored).
    pub fn will_need(&self, id: usize) {
        if let Some(&(offset, length)) = self.spans.get(id) {
            let _ = self.map.advise_range(Advice::WillNeed, offset, length);
        }
    }

    /// Lets the kernel drop leaf `id`'s pages (a hint; errors are ignored).
    ///
    /// A read fault also maps the cached pages of the whole `FAULT_AROUND_BYTES` window
    /// around it, pages of neighbouring leaves included (often leaves the renderer never
    /// reads, so never releases): dropping only the leaf's own span let those accumulate,
    /// O(volume read) resident (docs/out-of-core.md). So what a leaf's reads mapped is
    /// counted as its span widened to whole windows.
    ///
    /// The pages are not dropped leaf by leaf: every drop of a mapping's pages is a TLB
    /// shootdown that interrupts the other threads of the process (on a virtual machine a
    /// hypervisor exit per core; dropping per leaf cost 15% of a 2-thread render). Instead,
    /// once the released leaves' windows add up to [`RELEASE_BATCH_BYTES`], every page of the
    /// mapping is dropped at once. So at most that many bytes of released leaves stay mapped;
    /// a leaf another thread is reading just faults its pages back in from the cache.
    pub fn release(&self, id: usize) {
        let Some(&(offset, length)) = self.spans.get(id) else {
            return;
        };
        let base = self.map.as_ptr() as usize;
        let window = FAULT_AROUND_BYTES;
        let start = ((base + offset) & !(window - 1)).max(base) - base;
        let end = (base + offset + length)
            .div_ceil(window)
            .saturating_mul(window)
            .min(base + self.map.len())
            - base;
        let mapped = end - start;
        let pending = self.release_pending.fetch_add(mapped, Ordering::Relaxed) + mapped;
        if pending < RELEASE_BATCH_BYTES {
            return;
        }
        // (Two threads crossing the limit at once both drop: harmless, and rare.)
        self.release_pending.store(0, Ordering::Relaxed);
        // SAFETY: MADV_DONTNEED on a read-only, private file mapping only discards the
        // page cache view: later reads fault the same bytes back in from the file, so
        // slices borrowed from the mapping keep seeing the same contents.
        let _ = unsafe {
            self.map
                .unchecked_advise_range(UncheckedAdvice::DontNeed, 0, self.map.len())
        };
    }

    /// Leaf reads so far (every `leaf_bytes`, typed view or `read_leaf` counts once).
    pub fn leaves_loaded(&self) -> u64 {
        self.leaves_loaded.load(Ordering::Relaxed)
    }

    /// Sample bytes handed out so far.
    pub fn bytes_touched(&self) -> u64 {
        self.bytes_touched.load(Ordering::Relaxed)
    }

    /// What `przsweep info` prints.
    pub fn summary(&self) -> StoreSummary {
        StoreSummary {
            path: self.path.display().to_string(),
            dims: self.info.dims,
            dtype: self.info.dtype.name().to_string(),
            spacing: self.info.axes.spacing(),
            axes: self.info.axes.rows(),
            orientation: self.info.axes.orientation_code(),
            origin: self.info.axes.origin,
            value_range: [self.value_range.0, self.value_range.1],
            leaf_size: self.layout.leaf_size(),
            depth: self.layout.depth(),
            leaves: self.leaves.len(),
            constant_leaves: self
                .leaves
                .iter()
                .filter(|e| e.flags & FLAG_CONSTANT != 0)
                .count(),
            nodes: self.layout.nodes().len(),
            file_bytes: self.map.len() as u64,
        }
    }
}

/// Refuses a leaf of f32 samples holding NaN or infinity (a store written by `preprocess`
/// never does: its input was checked; this one was damaged or crafted).
fn check_finite_leaf(path: &Path, id: usize, bytes: &[u8]) -> Result<()> {
    for (n, c) in bytes.chunks_exact(4).enumerate() {
        let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if !v.is_finite() {
            return Err(Error::corrupt(
                path,
                Some(id),
                None,
                format!("leaf {id} is corrupted: its sample {n} is {v} (f32 data must be finite)"),
            ));
        }
    }
    Ok(())
}

impl BrickSource for Store {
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
        out.clear();
        match self.info.dtype {
            DType::U8 => out.extend(self.leaf_u8(leaf)?.iter().map(|&v| v as f32)),
            DType::U16 => out.extend(self.leaf_u16(leaf)?.iter().map(|&v| v as f32)),
            DType::I16 => out.extend(self.leaf_i16(leaf)?.iter().map(|&v| v as f32)),
            DType::F32 => out.extend_from_slice(self.leaf_f32(leaf)?),
            // The renderer works in f32: u32, i32 above 2^24 and f64 round to nearest.
            DType::I8 => out.extend(self.leaf_i8(leaf)?.iter().map(|&v| v as f32)),
            DType::U32 => out.extend(self.leaf_u32(leaf)?.iter().map(|&v| v as f32)),
            DType::I32 => out.extend(self.leaf_i32(leaf)?.iter().map(|&v| v as f32)),
            DType::F64 => out.extend(self.leaf_f64(leaf)?.iter().map(|&v| v as f32)),
        }
        Ok(())
    }

    fn will_need(&self, leaf: usize) {
        Store::will_need(self, leaf)
    }

    fn release(&self, leaf: usize) {
        Store::release(self, leaf)
    }

    fn leaves_loaded(&self) -> u64 {
        Store::leaves_loaded(self)
    }

    fn bytes_read(&self) -> u64 {
        self.bytes_touched()
    }
}
