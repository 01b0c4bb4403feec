//! `przsweep preprocess`: stream an input volume into an octree store.

use crate::args::PreprocessArgs;
use crate::volume::open_input;
use przsweep_octree::store::{self, WriteOptions, DEFAULT_LEAF_SIZE};
use przsweep_octree::Result;

/// Reads `a.input` slice by slice and writes the store `a.output`.
pub fn preprocess(a: &PreprocessArgs) -> Result<()> {
    let mut source = open_input(&a.input, &a.input_args)?;
    let opts = WriteOptions {
        leaf_size: a.leaf_size.unwrap_or(DEFAULT_LEAF_SIZE),
        progress: !a.quiet,
    };
    store::write(source.as_mut(), &a.output, &opts)?;
    Ok(())
}
