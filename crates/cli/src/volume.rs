//! Opening the volumes the command line names: inputs by format, stores by their magic.

use crate::args::InputArgs;
use przsweep_octree::input::{self, InputOptions, SliceSource};
use przsweep_octree::store::format::MAGIC;
use przsweep_octree::{DType, Endian, Error, Result};
use std::io::Read;
use std::path::Path;

/// Turns the input flags into reader options, refusing unknown names.
pub fn input_options(path: &Path, a: &InputArgs) -> Result<InputOptions> {
    let dtype = match &a.dtype {
        None => None,
        Some(s) => Some(DType::parse(s).ok_or_else(|| {
            Error::new(path, format!("unknown --dtype {s:?} ({})", DType::NAMES))
        })?),
    };
    let endian = Endian::parse(&a.endian).ok_or_else(|| {
        Error::new(
            path,
            format!("unknown --endian {:?} (little, big)", a.endian),
        )
    })?;
    Ok(InputOptions {
        dims: a.dims,
        dtype,
        endian,
        spacing: a.spacing,
        array: a.array.clone(),
        series: a.series.clone(),
    })
}

/// Opens an input volume (any format `input::open` reads) as a slice stream.
pub fn open_input(path: &Path, a: &InputArgs) -> Result<Box<dyn SliceSource>> {
    let opts = input_options(path, a)?;
    input::open(path, &opts)
}

/// True when `path` starts with the store magic (a directory, a DICOM series, is not).
pub fn is_store(path: &Path) -> Result<bool> {
    if path.is_dir() {
        return Ok(false);
    }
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
