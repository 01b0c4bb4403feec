//! Damaged and hostile store files: every one must give a one-line error naming the store,
//! never a panic.

use super::format::{self, FIXED_LEN};
use super::tests::{mem_source, write_store};
use super::*;
use crate::bricks::BrickSource;
use crate::DType;
use proptest::prelude::*;
use std::path::Path;

/// A valid store's bytes (u16, 37x50x23, leaf 8) and the path it was written to.
fn valid_store(dir: &Path) -> (std::path::PathBuf, Vec<u8>) {
    let mut src = mem_source([37, 50, 23], DType::U16);
    let path = write_store(dir, &mut src, 8);
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

/// Recomputes the header checksum after a patch, so that a later check is the one that fires.
fn fix_header_checksum(b: &mut [u8]) {
    let h = format::decode_header(b).unwrap();
    let end = format::header_len(h.node_count, h.leaf_count).unwrap() as usize;
    let sum = xxhash_rust::xxh3::xxh3_64(&b[..end - 8]);
    b[end - 8..end].copy_from_slice(&sum.to_le_bytes());
}

/// Opens `bytes` as a store file and, if that works, reads every leaf; returns the first error.
fn open_and_read(path: &Path, bytes: &[u8], verify: bool) -> crate::Result<()> {
    std::fs::write(path, bytes).unwrap();
    let store = Store::open(
        path,
        &OpenOptions {
            verify_checksums: verify,
        },
    )?;
    let mut buf = Vec::new();
    for id in 0..store.leaf_count() {
        store.read_leaf(id, &mut buf)?;
    }
    Ok(())
}

#[test]
fn damaged_stores_give_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (_, good) = valid_store(dir.path());
    let first_leaf = format::decode_header(&good).unwrap().data_start as usize;
    let rng_bytes: Vec<u8> = (0..5000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    type Patch = Box<dyn Fn(&mut Vec<u8>)>;
    let cases: Vec<(&str, Patch, bool, &str)> = vec![
        (
            "flipped leaf byte",
            Box::new(move |b| b[first_leaf + 100] ^= 0x40),
            true,
            "leaf 0 is corrupted (checksum mismatch)",
        ),
        (
            "truncated mid-leaf",
            Box::new(|b| b.truncate(b.len() - 300)),
            true,
            "truncated:",
        ),
        (
            "truncated in header",
            Box::new(|b| b.truncate(60)),
            true,
            "truncated: 60 bytes",
        ),
        (
            "truncated in tables",
            Box::new(|b| b.truncate(FIXED_LEN + 30)),
            true,
            "truncated:",
        ),
        (
            "unknown version",
            Box::new(|b| {
                b[8..12].copy_from_slice(&3u32.to_le_bytes());
                fix_header_checksum(b);
            }),
            true,
            "unsupported store version 3 (this build reads 2)",
        ),
        (
            "version 1 (before the axis matrix)",
            Box::new(|b| {
                b[8..12].copy_from_slice(&1u32.to_le_bytes());
                fix_header_checksum(b);
            }),
            true,
            "store version 1 has no axis matrix (this build reads version 2): preprocess the volume again",
        ),
        (
            "wrong magic",
            Box::new(|b| b[0] = b'X'),
            true,
            "not a przsweep store",
        ),
        (
            "flipped node-table byte",
            Box::new(|b| b[FIXED_LEN + 5] ^= 1),
            true,
            "header is corrupted",
        ),
        (
            "node table patched, checksum fixed",
            Box::new(|b| {
                b[FIXED_LEN + 52 + 20] ^= 1;
                fix_header_checksum(b);
            }),
            true,
            "does not match the layout",
        ),
        (
            "leaf offset patched, checksum fixed",
            Box::new(|b| {
                let h = format::decode_header(b).unwrap();
                let at = FIXED_LEN + 52 * h.node_count as usize;
                b[at + 1] ^= 0x10;
                fix_header_checksum(b);
            }),
            true,
            "leaf 0 is at",
        ),
        (
            "trailing bytes",
            Box::new(|b| b.extend_from_slice(&[0; 10])),
            true,
            "trailing data",
        ),
        (
            "empty file",
            Box::new(|b| b.clear()),
            true,
            "not a przsweep store (0 bytes)",
        ),
        (
            "random bytes",
            Box::new(move |b| *b = rng_bytes.clone()),
            true,
            "not a przsweep store",
        ),
    ];
    let path = dir.path().join("bad.store");
    for (name, patch, verify, want) in cases {
        let mut b = good.clone();
        patch(&mut b);
        let err = open_and_read(&path, &b, verify).expect_err(name);
        let line = err.to_string();
        assert!(
            line.starts_with(&format!("{}: ", path.display())),
            "{name}: {line}"
        );
        assert!(line.contains(want), "{name}: {line}");
        assert!(!line.contains('\n'));
    }
}

#[test]
fn flipped_leaf_byte_passes_without_verification_and_only_that_leaf_fails() {
    let dir = tempfile::tempdir().unwrap();
    let (_, mut b) = valid_store(dir.path());
    let path = dir.path().join("flip.store");
    let h = format::decode_header(&b).unwrap();
    let leaves = format::decode_leaves(&b, h.node_count as usize, h.leaf_count as usize).unwrap();
    let victim = 5;
    b[leaves[victim].offset as usize + 3] ^= 0x01;
    assert!(open_and_read(&path, &b, false).is_ok());
    let store = Store::open(&path, &OpenOptions::default()).unwrap();
    for id in 0..store.leaf_count() {
        assert_eq!(store.leaf_bytes(id).is_err(), id == victim, "leaf {id}");
    }
    // A failed check is not cached as verified: the leaf keeps failing.
    assert!(store.leaf_bytes(victim).is_err());
    // The error says which leaf, and where it starts in the file.
    let err = store.leaf_bytes(victim).unwrap_err();
    let at = leaves[victim].offset;
    assert!(
        matches!(err, crate::Error::CorruptStore { leaf: Some(5), offset: Some(o), .. } if o == at),
        "{err:?}"
    );
    // Cut short after opening: the truncation names the leaf and the file's length.
    let short = b.len() as u64 - 1;
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(short)
        .unwrap();
    let last = store.leaf_count() - 1;
    let err = store.leaf_bytes(last).unwrap_err();
    assert!(
        matches!(err, crate::Error::CorruptStore { leaf: Some(l), offset: Some(o), .. } if l == last && o == short),
        "{err:?}"
    );
}

#[test]
fn missing_file_names_it() {
    let err = Store::open(
        Path::new("/nonexistent/przsweep.store"),
        &OpenOptions::default(),
    )
    .err()
    .unwrap();
    assert_eq!(
        err.to_string(),
        "/nonexistent/przsweep.store: opening store: no such file"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn arbitrary_bytes_never_panic(tail in proptest::collection::vec(any::<u8>(), 0..600), prefix in 0usize..3) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.store");
        // Some inputs pass the magic and version checks, to reach the deeper ones.
        let mut b: Vec<u8> = match prefix {
            0 => Vec::new(),
            1 => b"PRZSWEEP".to_vec(),
            _ => [b"PRZSWEEP".as_slice(), &1u32.to_le_bytes()].concat(),
        };
        b.extend_from_slice(&tail);
        let _ = open_and_read(&path, &b, true);
    }

    #[test]
    fn patched_headers_with_fixed_checksums_never_panic(at in 12usize..FIXED_LEN + 300, byte in any::<u8>(), verify in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let mut src = mem_source([12, 9, 7], DType::F32);
        let good = std::fs::read(write_store(dir.path(), &mut src, 4)).unwrap();
        let mut b = good.clone();
        let h = format::decode_header(&b).unwrap();
        let end = format::header_len(h.node_count, h.leaf_count).unwrap() as usize - 8;
        let at = 12 + at % (end - 12);
        b[at] = byte;
        if format::decode_header(&b).and_then(|h| format::header_len(h.node_count, h.leaf_count))
            .is_some_and(|l| l as usize <= b.len())
        {
            fix_header_checksum(&mut b);
        }
        let result = open_and_read(&dir.path().join("q.store"), &b, verify);
        if b == good {
            prop_assert!(result.is_ok());
        }
    }
}
