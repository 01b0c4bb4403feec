//! Fuzzing every parser of untrusted bytes with proptest: the NRRD header (and whole NRRD
//! files through the reader), the NIfTI-1 header, the store header and tables (opened and
//! every leaf read), the scene file and the cluster protocol's frames. Inputs are random
//! bytes and random edits of valid inputs; the property is that nothing panics, and that
//! every error is one line.
//!
//! In the normal test run each target tries `PRZSWEEP_FUZZ_CASES` inputs (default 200).
//! `scripts/fuzz SECONDS` runs each target for that long instead (`PRZSWEEP_FUZZ_SECONDS`).
//! A failure prints the shrunk input; it then goes into the regression list of its target.

mod support;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::path::Path;
use std::time::{Duration, Instant};
use support::Nifti1;

/// Runs `check` on inputs from `strategy`: for `PRZSWEEP_FUZZ_SECONDS` seconds if set, else
/// `PRZSWEEP_FUZZ_CASES` (default 200) inputs.
fn fuzz<S: Strategy>(name: &str, strategy: S, check: impl Fn(S::Value) -> Result<(), TestCaseError>)
where
    S::Value: std::fmt::Debug,
{
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let seconds = env("PRZSWEEP_FUZZ_SECONDS");
    let cases = env("PRZSWEEP_FUZZ_CASES").unwrap_or(200) as u32;
    let deadline = Instant::now() + Duration::from_secs(seconds.unwrap_or(0));
    let mut total = 0u64;
    loop {
        let batch = if seconds.is_some() { 500 } else { cases };
        let mut runner = TestRunner::new(Config {
            cases: batch,
            failure_persistence: None,
            ..Config::default()
        });
        if let Err(e) = runner.run(&strategy, &check) {
            panic!("fuzz target {name}: {e}");
        }
        total += batch as u64;
        if seconds.is_none() || Instant::now() >= deadline {
            break;
        }
    }
    if seconds.is_some() {
        eprintln!("fuzz target {name}: {total} inputs, no failure");
    }
}

/// Random bytes, or `seed` with a few bytes overwritten, cut or repeated.
fn bytes_near(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let len = seed.len();
    let edited = (
        proptest::collection::vec((0..len.max(1), any::<u8>()), 0..8),
        0..=len,
        any::<bool>(),
    )
        .prop_map(move |(edits, cut, dup)| {
            let mut b = seed.clone();
            for (at, v) in edits {
                if at < b.len() {
                    b[at] = v;
                }
            }
            if dup {
                let tail = b[cut.min(b.len())..].to_vec();
                b.extend(tail);
            } else {
                b.truncate(cut.max(1));
            }
            b
        });
    prop_oneof![proptest::collection::vec(any::<u8>(), 0..600), edited]
}

/// An error must be one line.
fn one_line(text: String) -> Result<(), TestCaseError> {
    prop_assert!(!text.contains('\n'), "{text:?}");
    Ok(())
}

const NRRD: &str = "NRRD0005\n# c\ntype: short\ndimension: 3\nsizes: 3 4 2\nendian: big\n\
encoding: raw\nspace: right-anterior-superior\nspace directions: (1,0,0) (0,2,0) (0,0,3)\n\
space origin: (1,2,3)\nline skip: 0\nbyte skip: 0\nkey:=value\n";

#[test]
fn fuzz_nrrd_header() {
    fuzz("nrrd_header", bytes_near(NRRD.as_bytes().to_vec()), |b| {
        if let Err(e) = przsweep_octree::input::parse_nrrd_header(&b, Path::new("f.nhdr")) {
            one_line(e.to_string())?;
        }
        Ok(())
    });
}

#[test]
fn fuzz_nrrd_files_through_the_reader() {
    let dir = tempfile::tempdir().unwrap();
    let mut file = format!("{NRRD}\n").into_bytes();
    file.extend((0..48u8).collect::<Vec<_>>());
    let path = dir.path().join("f.nrrd");
    fuzz("nrrd_file", bytes_near(file), |b| {
        std::fs::write(&path, &b).unwrap();
        match przsweep_octree::input::open(&path, &Default::default()) {
            Err(e) => one_line(e.to_string()),
            Ok(mut src) => {
                // A header that opens is bounded by the file it came from.
                let slice = src.info().slice_bytes();
                prop_assert!(slice * src.info().dims[2] <= 1032 * b.len());
                let mut buf = vec![0u8; slice];
                for _ in 0..src.info().dims[2] {
                    if let Err(e) = src.read_slice(&mut buf) {
                        return one_line(e.to_string());
                    }
                }
                Ok(())
            }
        }
    });
}

/// A valid NIfTI-1 header (348 bytes, no extension) of 3 x 4 x 2 int16 samples.
fn nifti_header() -> Vec<u8> {
    let mut h = Nifti1 {
        datatype: 4, // DT_SIGNED_SHORT
        bitpix: 16,
        ..Nifti1::u8([3, 4, 2])
    }
    .header();
    h.truncate(348);
    h
}

#[test]
fn fuzz_nifti_header() {
    fuzz("nifti_header", bytes_near(nifti_header()), |b| {
        match przsweep_octree::input::parse_nifti_header(&b, Path::new("f.nii")) {
            Err(e) => one_line(e.to_string()),
            Ok(h) => {
                prop_assert!(h.dims.iter().all(|&d| d > 0));
                Ok(())
            }
        }
    });
}

#[test]
fn fuzz_store_header_and_tables() {
    use przsweep_octree::bricks::BrickSource;
    use przsweep_octree::generate::Synthetic;
    use przsweep_octree::store::{OpenOptions, Store};
    use przsweep_octree::DType;
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.przs");
    support::synthetic_store(&good, Synthetic::Noise, [9, 7, 6], DType::F32, 4);
    let bytes = std::fs::read(&good).unwrap();
    // Edits land in the header and tables (the first 4096 bytes) or anywhere.
    let header = bytes[..4096.min(bytes.len())].to_vec();
    let tail = bytes[4096.min(bytes.len())..].to_vec();
    let path = dir.path().join("f.przs");
    let strategy = prop_oneof![
        bytes_near(header).prop_map(move |mut h| {
            h.extend_from_slice(&tail);
            h
        }),
        bytes_near(bytes),
    ];
    fuzz("store", strategy, |b| {
        std::fs::write(&path, &b).unwrap();
        for verify in [true, false] {
            match Store::open(
                &path,
                &OpenOptions {
                    verify_checksums: verify,
                },
            ) {
                Err(e) => one_line(e.to_string())?,
                Ok(s) => {
                    let mut out = Vec::new();
                    for id in 0..s.leaf_count() {
                        if let Err(e) = s.read_leaf(id, &mut out) {
                            one_line(e.to_string())?;
                        }
                    }
                }
            }
        }
        Ok(())
    });
}

const SCENE: &str = "[camera]\nsize = [64, 48]\nrotate = [10, 20, 30]\nzoom = 1.5\n\
[transfer]\npoints = [[0, 0, 0, 0, 0], [0.5, 1, 0.5, 0.2, 2], [1, 1, 1, 1, 8]]\n\
[render]\nintegrator = \"trilinear\"\nsubdivide = 4\nbackground = [0.1, 0.2, 0.3]\n\
[shading]\nambient = 0.3\ndiffuse = 0.6\nspecular = 0.2\nshininess = 10\nlight = [0, 0, -1]\n";

#[test]
fn fuzz_scene_file() {
    fuzz("scene", bytes_near(SCENE.as_bytes().to_vec()), |b| {
        let text = String::from_utf8_lossy(&b);
        match przsweep_sweep::scene::Scene::from_toml_str(&text, Path::new("s.toml")) {
            Err(e) => one_line(e.to_string()),
            Ok(s) => {
                let [w, h] = s.camera.size;
                prop_assert!(przsweep_sweep::scene::check_image_size([w, h]).is_ok());
                Ok(())
            }
        }
    });
}

#[test]
fn fuzz_protocol_frames() {
    use przsweep_cluster::{Counters, ItemResult, Message, PixelRect};
    let seeds: Vec<(u32, Vec<u8>)> = [
        Message::Request {
            finished: vec![2, 3],
        },
        Message::Error {
            item: Some(1),
            message: "rank 1: bad".into(),
        },
        Message::Region(PixelRect {
            x0: 1,
            y0: 2,
            width: 2,
            height: 1,
            rgba: vec![[0.5; 4]; 2],
        }),
        Message::Result {
            item_ids: vec![3],
            result: ItemResult {
                x0: 0,
                y0: 0,
                width: 1,
                height: 1,
                rgba: vec![[1.0; 4]],
                counters: Counters::default(),
            },
        },
    ]
    .iter()
    .map(|m| (m.tag(), m.encode()))
    .collect();
    let strategy = (0..seeds.len(), 0u32..14).prop_flat_map(move |(n, tag)| {
        let (own, frame) = seeds[n].clone();
        (Just(if tag < 12 { own } else { tag }), bytes_near(frame))
    });
    fuzz("protocol", strategy, |(tag, frame)| {
        if let Err(e) = Message::decode(tag, &frame) {
            one_line(e.to_string())?;
        }
        Ok(())
    });
}
