//! `przsweep generate`: a synthetic volume, streamed to a raw file or straight into a store.

use crate::args::{GenerateArgs, SyntheticKind};
use przsweep_octree::generate::{write_raw, Generator, Synthetic};
use przsweep_octree::store::{self, WriteOptions, DEFAULT_LEAF_SIZE};
use przsweep_octree::{DType, Error, Result};

/// Generates the volume slice by slice: a `.raw` output gets the samples, anything else a store.
pub fn generate(a: &GenerateArgs) -> Result<()> {
    let dtype = DType::parse(&a.dtype).ok_or_else(|| {
        Error::new(
            &a.output,
            format!("unknown dtype {:?} ({})", a.dtype, DType::NAMES),
        )
    })?;
    let kind = match a.kind {
        SyntheticKind::Ml => Synthetic::MarschnerLobb,
        SyntheticKind::Shell => Synthetic::Shell,
        SyntheticKind::Noise => Synthetic::Noise,
    };
    let mut gen = Generator::new(kind, a.dims, dtype)?.with_seed(a.seed);
    let is_raw = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    if is_raw {
        write_raw(&mut gen, &a.output)?;
    } else {
        let opts = WriteOptions {
            leaf_size: a.leaf_size.unwrap_or(DEFAULT_LEAF_SIZE),
            progress: !a.quiet,
        };
        store::write(&mut gen, &a.output, &opts)?;
    }
    Ok(())
}
