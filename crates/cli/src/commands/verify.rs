//! `przsweep verify`: check every leaf of a store and report the first bad one.

use crate::args::VerifyArgs;
use przsweep_octree::store::verify as verify_store;
use przsweep_octree::{Error, Result};

/// Checks the store; prints a summary and succeeds only when every leaf and table holds.
pub fn verify(a: &VerifyArgs) -> Result<()> {
    let report = verify_store(&a.store, !a.quiet)?;
    match report.first_bad {
        None => {
            println!(
                "{}: ok ({} leaves, checksums and tables hold)",
                a.store.display(),
                report.leaves
            );
            Ok(())
        }
        Some((id, message)) => Err(Error::new(
            &a.store,
            format!(
                "{} of {} leaves are bad (the first is leaf {id}): {message}",
                report.bad, report.leaves
            ),
        )),
    }
}
