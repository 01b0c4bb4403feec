//! Opening the volumes the command line names: inputs by format, stores by their magic.

use crate::args::InputArgs;
use przsweep_octree::input::{self, check_regular_file, InputOptions, SliceSource, VolumeInfo};
use przsweep_octree::memory::describe_bytes;
use przsweep_octree::store::format::MAGIC;
use przsweep_octree::store::{estimated_store_bytes, DEFAULT_LEAF_SIZE};
use przsweep_octree::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Turns the input flags into reader options.
pub fn input_options(a: &InputArgs) -> InputOptions {
    InputOptions {
        dims: a.dims,
        dtype: a.dtype,
        endian: a.endian,
        spacing: a.spacing,
        array: a.array.clone(),
        series: a.series.clone(),
        stored_values: a.stored_values,
    }
}

/// Opens an input volume (any format `input::open` reads) as a slice stream.
pub fn open_input(path: &Path, a: &InputArgs) -> Result<Box<dyn SliceSource>> {
    let opts = input_options(a);
    input::open(path, &opts)
}

/// Largest ratio of store size to volume size `--leaf-size` may cause (beyond a fixed
/// [`BLOWUP_SLACK_BYTES`] for small volumes, whose one or few leaves are mostly padding).
const MAX_STORE_BLOWUP: u64 = 16;
/// Store bytes always allowed whatever the ratio.
const BLOWUP_SLACK_BYTES: u64 = 64 << 20;

/// Refuses a `--leaf-size` whose store would dwarf the volume: each leaf carries a ghost
/// layer and starts on a 4096-byte page, so a leaf of 1 or 2 cells stores 4096 bytes for a
/// handful of samples.
pub fn check_leaf_size(info: &VolumeInfo, leaf_size: usize) -> Result<()> {
    if leaf_size == 0 {
        return Err(Error::new(&info.path, "--leaf-size must be at least 1"));
    }
    let volume = (info.slice_bytes() as u64).saturating_mul(info.dims[2] as u64);
    let store = estimated_store_bytes(info.dims, leaf_size, info.dtype).unwrap_or(u64::MAX);
    if store
        > volume
            .saturating_mul(MAX_STORE_BLOWUP)
            .saturating_add(BLOWUP_SLACK_BYTES)
    {
        return Err(Error::new(
            &info.path,
            format!(
                "--leaf-size {leaf_size} would make a store of about {}, {}x the volume's {} \
                 (every leaf has a ghost layer and starts on a 4096-byte page): use \
                 --leaf-size 8 or more (default {DEFAULT_LEAF_SIZE})",
                describe_bytes(store),
                store / volume.max(1),
                describe_bytes(volume)
            ),
        ));
    }
    Ok(())
}

/// True when `path` should be opened as a store: it starts with the store magic, or its name
/// ends in `.przs` (so that a damaged store is reported as one, not read as a raw volume); a
/// directory (a DICOM series) is not.
pub fn is_store(path: &Path) -> Result<bool> {
    if path.is_dir() {
        return Ok(false);
    }
    let named = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("przs"));
    Ok(named || has_store_magic(path)?)
}

/// True when `path` starts with the store magic (a FIFO or device is refused unopened).
fn has_store_magic(path: &Path) -> Result<bool> {
    check_regular_file(path, "volume")?;
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, "cannot open", e))?;
    let mut head = [0u8; 8];
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) => return Err(Error::io(path, "cannot read", e)),
        }
    }
    Ok(n == head.len() && head == MAGIC)
}
