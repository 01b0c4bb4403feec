//! `przsweep preprocess`: stream an input volume into an octree store.

use crate::args::PreprocessArgs;
use crate::outputs::check_outputs;
use crate::volume::{check_leaf_size, open_input};
use przsweep_octree::store::{self, WriteOptions, DEFAULT_LEAF_SIZE};
use przsweep_octree::Result;

/// Reads `a.input` slice by slice and writes the store `a.output`.
pub fn preprocess(a: &PreprocessArgs) -> Result<()> {
    let mut source = open_input(&a.input, &a.input_args)?;
    // Before any work: the store may not replace the input (or one of its data files).
    check_outputs(&[("--output", &a.output)], &source.files())?;
    let leaf_size = a.leaf_size.unwrap_or(DEFAULT_LEAF_SIZE);
    check_leaf_size(source.info(), leaf_size)?;
    let opts = WriteOptions {
        leaf_size,
        progress: !a.quiet,
    };
    store::write(source.as_mut(), &a.output, &opts)?;
    Ok(())
}
