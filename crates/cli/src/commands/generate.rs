//! `przsweep generate`: a synthetic volume, streamed to a raw file or straight into a store.

use crate::args::{GenerateArgs, SyntheticKind};
use crate::outputs::check_outputs;
use crate::volume::check_leaf_size;
use przsweep_octree::generate::{write_raw, Generator, Synthetic};
use przsweep_octree::input::SliceSource;
use przsweep_octree::store::{self, WriteOptions, DEFAULT_LEAF_SIZE};
use przsweep_octree::Result;

/// Generates the volume slice by slice: a `.raw` output gets the samples, anything else a store.
pub fn generate(a: &GenerateArgs) -> Result<()> {
    let dtype = a.dtype;
    let kind = match a.kind {
        SyntheticKind::Ml => Synthetic::MarschnerLobb,
        SyntheticKind::Shell => Synthetic::Shell,
        SyntheticKind::Noise => Synthetic::Noise,
    };
    check_outputs(&[("--output", &a.output)], &[])?;
    // The generator has no file of its own: its errors name the output.
    let mut gen = Generator::new(kind, a.dims, dtype)
        .map_err(|e| e.with_path(&a.output))?
        .with_seed(a.seed);
    let is_raw = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    if is_raw {
        write_raw(&mut gen, &a.output)?;
    } else {
        let leaf_size = a.leaf_size.unwrap_or(DEFAULT_LEAF_SIZE);
        check_leaf_size(gen.info(), leaf_size).map_err(|e| e.with_path(&a.output))?;
        let opts = WriteOptions {
            leaf_size,
            progress: !a.quiet,
        };
        store::write(&mut gen, &a.output, &opts)?;
    }
    Ok(())
}
