//! `przsweep preprocess`, `generate` and `info` through the binary: `info --json` has every key
//! with values worked out by hand from the input, the text output names dims and leaves, and
//! preprocessing leaves nothing but its output behind.

mod support;

use serde_json::Value;
use std::path::Path;
use support::{ml_store, names, run_ok, write, Nifti1};

/// Input dims of the preprocessed raw file.
const DIMS: [usize; 3] = [21, 13, 9];

/// The u16 sample at (i, j, k): varying, except that the owned vertices of the leaf at grid
/// position (2, 1, 0) for leaf size 8 (x 16..=20, y 8..=12) all hold 1234, so that exactly
/// one leaf is constant.
fn sample(i: usize, j: usize, k: usize) -> u16 {
    if i >= 16 && j >= 8 {
        1234
    } else {
        (support::field(i, j, k) * 60000.0).round() as u16 + 7
    }
}

/// The raw input, big-endian u16, x fastest.
fn raw_input() -> (Vec<u8>, u16, u16) {
    let mut bytes = Vec::new();
    let (mut lo, mut hi) = (u16::MAX, 0);
    for k in 0..DIMS[2] {
        for j in 0..DIMS[1] {
            for i in 0..DIMS[0] {
                let v = sample(i, j, k);
                (lo, hi) = (lo.min(v), hi.max(v));
                bytes.extend(v.to_be_bytes());
            }
        }
    }
    (bytes, lo, hi)
}

/// The whole numbers in `line`, in order.
fn numbers(line: &str) -> Vec<u64> {
    line.split(|c: char| !c.is_ascii_digit())
        .filter(|w| !w.is_empty())
        .map(|w| w.parse().unwrap())
        .collect()
}

/// The line of `text` that starts with `key`.
fn line_of<'a>(text: &'a str, key: &str) -> &'a str {
    text.lines()
        .find(|l| l.trim_start().to_ascii_lowercase().starts_with(key))
        .unwrap_or_else(|| panic!("no line starting with {key:?} in:\n{text}"))
}

#[test]
fn preprocess_then_info_reports_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, lo, hi) = raw_input();
    write(dir.path(), "in.raw", &bytes);
    run_ok(
        dir.path(),
        &[
            "preprocess",
            "in.raw",
            "--output",
            "s.przs",
            "--dims",
            "21,13,9",
            "--dtype",
            "u16",
            "--endian",
            "big",
            "--spacing",
            "0.5,1.25,2",
            "--leaf-size",
            "8",
        ],
    );
    assert_eq!(
        names(dir.path()),
        ["in.raw", "s.przs"],
        "preprocess left something else behind"
    );

    let json: Value =
        serde_json::from_str(&run_ok(dir.path(), &["info", "s.przs", "--json"]).stdout)
            .expect("info --json prints JSON");
    for key in [
        "path",
        "dims",
        "dtype",
        "spacing",
        "value_range",
        "leaf_size",
        "depth",
        "leaves",
        "constant_leaves",
        "nodes",
        "file_bytes",
    ] {
        assert!(json.get(key).is_some(), "info --json lacks {key:?}: {json}");
    }
    assert!(json["path"].as_str().unwrap().ends_with("s.przs"));
    assert_eq!(json["dims"], serde_json::json!(DIMS));
    assert_eq!(json["dtype"], "u16");
    assert_eq!(json["spacing"], serde_json::json!([0.5, 1.25, 2.0]));
    assert_eq!(
        json["value_range"],
        serde_json::json!([lo as f64, hi as f64])
    );
    assert_eq!(json["leaf_size"], 8);
    // Leaves per axis ceil((n - 1) / 8) = 3, 2, 1; the octree cube is 4 leaves wide: depth 2.
    assert_eq!(json["leaves"], 6);
    assert_eq!(json["depth"], 2);
    assert_eq!(json["constant_leaves"], 1);
    // Root, its children with origins (0,0,0) and (2,0,0), and the 6 leaves under them.
    assert_eq!(json["nodes"], 9);
    let file_bytes = std::fs::metadata(dir.path().join("s.przs")).unwrap().len();
    assert_eq!(json["file_bytes"], file_bytes);

    let text = run_ok(dir.path(), &["info", "s.przs"]).stdout;
    assert_eq!(numbers(line_of(&text, "dims")), [21, 13, 9], "{text}");
    assert_eq!(numbers(line_of(&text, "leaves"))[0], 6, "{text}");
    assert_eq!(names(dir.path()), ["in.raw", "s.przs"], "info wrote a file");
}

#[test]
fn generate_then_info() {
    let dir = tempfile::tempdir().unwrap();
    ml_store(dir.path(), "ml.przs", "20,18,16", Some("8"));
    assert_eq!(names(dir.path()), ["ml.przs"]);
    let json: Value =
        serde_json::from_str(&run_ok(dir.path(), &["info", "ml.przs", "--json"]).stdout).unwrap();
    assert_eq!(json["dims"], serde_json::json!([20, 18, 16]));
    assert_eq!(json["leaf_size"], 8);
    // ceil(19/8) * ceil(17/8) * ceil(15/8) leaves, in a cube of 4 per axis.
    assert_eq!(json["leaves"], 3 * 3 * 2);
    assert_eq!(json["depth"], 2);
    assert_eq!(json["spacing"], serde_json::json!([1.0, 1.0, 1.0]));
    let range = json["value_range"].as_array().unwrap();
    let (lo, hi) = (range[0].as_f64().unwrap(), range[1].as_f64().unwrap());
    assert!(lo < hi, "Marschner-Lobb is not constant: {json}");
}

#[test]
fn info_on_an_input_streams_range_percentiles_and_histogram() {
    let dir = tempfile::tempdir().unwrap();
    // 0, 1, ..., 99 repeated over a 10x10x3 u8 volume: percentiles known by hand.
    let bytes: Vec<u8> = (0..300).map(|n| (n % 100) as u8).collect();
    write(dir.path(), "v.raw", &bytes);
    let args = [
        "info",
        "v.raw",
        "--dims",
        "10,10,3",
        "--dtype",
        "u8",
        "--spacing",
        "1,2,3",
        "--json",
    ];
    let json: Value = serde_json::from_str(&run_ok(dir.path(), &args).stdout).unwrap();
    assert_eq!(json["dims"], serde_json::json!([10, 10, 3]));
    assert_eq!(json["dtype"], "u8");
    assert_eq!(json["orientation"], "RAS");
    assert_eq!(json["value_range"], serde_json::json!([0.0, 99.0]));
    assert_eq!(json["samples"], 300);
    // The p-th percentile of 0..=99 (each 3 times) is the ceil(p * 300)-th smallest value.
    assert_eq!(json["percentiles"]["p50"], 49.0);
    assert_eq!(json["percentiles"]["p1"], 0.0);
    assert_eq!(json["percentiles"]["p99"], 98.0);
    let counts: Vec<u64> = json["histogram"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["count"].as_u64().unwrap())
        .collect();
    assert_eq!(counts.iter().sum::<u64>(), 300);
    let text = run_ok(dir.path(), &args[..args.len() - 1]).stdout;
    assert!(
        text.contains("percentiles  p1 0,") && text.contains("histogram"),
        "{text}"
    );
    // A DICOM series directory.
    let series =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/octree/testdata/dicom/headsq-series");
    let json: Value = serde_json::from_str(
        &run_ok(dir.path(), &["info", series.to_str().unwrap(), "--json"]).stdout,
    )
    .unwrap();
    assert_eq!(json["orientation"], "LPS");
    assert_eq!(json["value_range"], serde_json::json!([0.0, 3926.0]));
}

/// A little-endian NIfTI-1 file of 4 x 3 x 2 u8 samples 0..24 with `scl_slope` 2 and
/// `scl_inter` -10 (field offsets from nifti1.h).
fn scaled_nifti() -> Vec<u8> {
    let header = Nifti1 {
        scaling: Some((2.0, -10.0)),
        ..Nifti1::u8([4, 3, 2])
    };
    header.file(&(0u8..24).collect::<Vec<u8>>())
}

#[test]
fn nifti_scaling_is_applied_unless_stored_values_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let nii = write(dir.path(), "scaled.nii", &scaled_nifti());
    let nii = nii.to_str().unwrap();
    let info = |extra: &[&str]| -> Value {
        let mut args = vec!["info", nii, "--json"];
        args.extend(extra);
        serde_json::from_str(&run_ok(dir.path(), &args).stdout).unwrap()
    };
    // 2 * stored - 10 over stored 0..=23, as the smallest integer type holding 2 * u8 - 10.
    let physical = info(&[]);
    assert_eq!(physical["dtype"], "i16");
    assert_eq!(physical["value_range"], serde_json::json!([-10.0, 36.0]));
    let stored = info(&["--stored-values"]);
    assert_eq!(stored["dtype"], "u8");
    assert_eq!(stored["value_range"], serde_json::json!([0.0, 23.0]));
    // preprocess keeps what it was told, and info on the store says so.
    for (flags, dtype, range) in [
        (vec![], "i16", [-10.0, 36.0]),
        (vec!["--stored-values"], "u8", [0.0, 23.0]),
    ] {
        let store = dir.path().join(format!("s{dtype}.przs"));
        let store = store.to_str().unwrap();
        let mut args = vec!["preprocess", nii, "--output", store, "--quiet"];
        args.extend(flags);
        run_ok(dir.path(), &args);
        let json: Value =
            serde_json::from_str(&run_ok(dir.path(), &["info", store, "--json"]).stdout).unwrap();
        assert_eq!(json["dtype"], dtype);
        assert_eq!(json["value_range"], serde_json::json!(range));
    }
}
