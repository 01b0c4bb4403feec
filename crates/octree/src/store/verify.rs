//! `przsweep verify`: reads every leaf of a store once and checks it against the tables
//! (a render reads only the leaves its image needs, so it cannot find damage elsewhere).
//!
//! Opening the store checks the header, its checksum and both tables against the layout
//! recomputed from (dims, leaf size). Then each leaf's xxh3 checksum is recomputed, f32
//! samples must be finite, and the min and max over the leaf's owned vertices (the padded
//! brick without its ghost layer) must be the ones its table entry records.

use super::read::{OpenOptions, Store};
use crate::bricks::BrickSource;
use crate::{Error, Result};
use std::path::Path;

/// What [`verify`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyReport {
    /// Leaves checked (all of them).
    pub leaves: usize,
    /// How many failed a check.
    pub bad: usize,
    /// The first bad leaf's id and what is wrong with it.
    pub first_bad: Option<(usize, String)>,
}

/// Opens the store at `path` (header and tables checked) and checks every leaf; a store that
/// cannot be opened is an error, damaged leaves are counted in the report.
pub fn verify(path: &Path, progress: bool) -> Result<VerifyReport> {
    let store = Store::open(
        path,
        &OpenOptions {
            verify_checksums: true,
        },
    )?;
    let count = store.leaf_count();
    let bar = crate::progress::bar(count as u64, "verify", progress);
    let mut report = VerifyReport {
        leaves: count,
        bad: 0,
        first_bad: None,
    };
    let mut samples = Vec::new();
    for id in 0..count {
        if let Err(e) = check_leaf(&store, id, &mut samples) {
            report.bad += 1;
            report.first_bad.get_or_insert((id, e.message()));
        }
        store.release(id);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(report)
}

/// Checks one leaf: checksum and finiteness (through the store's first-use check), then its
/// owned min and max against the leaf table.
fn check_leaf(store: &Store, id: usize, samples: &mut Vec<f32>) -> Result<()> {
    store.read_leaf(id, samples)?;
    let p = store.layout().leaf(id).padded_dims();
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for k in 1..p[2] - 1 {
        for j in 1..p[1] - 1 {
            let row = &samples[(k * p[1] + j) * p[0]..][..p[0]];
            for &v in &row[1..p[0] - 1] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    let (want_lo, want_hi) = store.leaf_range(id);
    if lo.to_bits() != want_lo.to_bits() || hi.to_bits() != want_hi.to_bits() {
        return Err(Error::corrupt(
            store.path(),
            Some(id),
            None,
            format!(
                "leaf {id} is corrupted: its samples range over {lo} .. {hi}, the leaf table \
                 says {want_lo} .. {want_hi}"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{Generator, Synthetic};
    use crate::store::{write, WriteOptions};
    use crate::DType;

    fn store(dir: &Path, dtype: DType) -> std::path::PathBuf {
        let path = dir.join(format!("v_{dtype}.przs"));
        let mut gen = Generator::new(Synthetic::MarschnerLobb, [20, 18, 16], dtype).unwrap();
        let opts = WriteOptions {
            leaf_size: 8,
            progress: false,
        };
        write(&mut gen, &path, &opts).unwrap();
        path
    }

    #[test]
    fn a_good_store_passes_and_flipped_leaves_are_counted() {
        let dir = tempfile::tempdir().unwrap();
        for dtype in [DType::U8, DType::F32] {
            let path = store(dir.path(), dtype);
            let good = verify(&path, false).unwrap();
            assert_eq!(good.bad, 0, "{good:?}");
            assert_eq!(good.leaves, 3 * 3 * 2);
            let s = Store::open(&path, &OpenOptions::default()).unwrap();
            let spans: Vec<(u64, u64)> = (0..s.leaf_count())
                .map(|id| {
                    let b = s.leaf_bytes(id).unwrap();
                    let at = b.as_ptr() as usize - s.leaf_bytes(0).unwrap().as_ptr() as usize;
                    (at as u64, b.len() as u64)
                })
                .collect();
            drop(s);
            let data_start = std::fs::metadata(&path).unwrap().len()
                - spans.last().map(|&(o, l)| o + l).unwrap();
            let mut bytes = std::fs::read(&path).unwrap();
            // Damage leaves 5 and 11 in the middle of their samples.
            for id in [11usize, 5] {
                let (o, l) = spans[id];
                bytes[(data_start + o + l / 2) as usize] ^= 0x40;
            }
            std::fs::write(&path, &bytes).unwrap();
            let bad = verify(&path, false).unwrap();
            assert_eq!(bad.bad, 2, "{bad:?}");
            let (id, msg) = bad.first_bad.unwrap();
            assert_eq!(id, 5);
            assert!(msg.contains("leaf 5"), "{msg}");
        }
    }
}
