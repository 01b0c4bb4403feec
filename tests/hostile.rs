//! Hostile input through the binary, one table-driven test per class of defect: allocation
//! failures, FIFOs, outputs that would destroy a file, partial results, NaN samples and
//! unbounded work from flags. Every case ends with one `error:` line naming the file, a
//! non-zero exit, no panic, no hang (a deadline kills it) and no file left behind.

mod support;

use std::path::Path;
use support::*;

/// A small good store and raw volume for the cases to point at.
fn base(dir: &Path) {
    ml_store(dir, "ml.przs", "20,18,16", Some("8"));
    let raw: Vec<u8> = (0..6 * 5 * 4).map(|n| (n * 7 % 256) as u8).collect();
    write(dir, "v.raw", &raw);
}

const TF: &str = "0:0,0,0,0;255:1,1,1,0.05";

#[test]
fn allocation_failures_are_one_error_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    base(dir);
    // 29 bytes of gzip claiming 60000 x 60000 x 40 samples (144 GB).
    let mut big =
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 60000 60000 40\nencoding: gzip\n\n".to_vec();
    big.extend(gzip(&[0u8; 1000]));
    write(dir, "big.nrrd", &big);
    // 32767^3 samples claimed by a small .nii.gz.
    write(
        dir,
        "big.nii.gz",
        &gzip(&Nifti1::u8([32767, 32767, 32767]).file(&[0u8; 20000])),
    );
    // A detached gzip data file of about 100 bytes claiming 2e12 samples.
    write(dir, "z.gz", &gzip(&[0u8; 100_000]));
    write(
        dir,
        "det.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1000000 1000000 2\nencoding: gzip\ndata file: z.gz\n",
    );
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec!["preprocess", "big.nrrd", "-o", "o.przs"],
            "big.nrrd",
            "144000000000",
        ),
        (
            vec!["render", "big.nrrd", "-o", "o.png"],
            "big.nrrd",
            "144000000000",
        ),
        (
            vec!["preprocess", "big.nii.gz", "-o", "o.przs"],
            "big.nii.gz",
            "at most",
        ),
        (
            vec!["render", "big.nii.gz", "-o", "o.png"],
            "big.nii.gz",
            "at most",
        ),
        (
            vec!["preprocess", "det.nhdr", "-o", "o.przs"],
            "z.gz",
            "at most",
        ),
        (
            vec!["generate", "ml", "--dims", "4294967296,2,2", "-o", "g.przs"],
            "g.przs",
            "bytes",
        ),
        (
            vec!["generate", "ml", "--dims", "4294967296,2,2", "-o", "g.raw"],
            "g.raw",
            "bytes",
        ),
    ];
    check_cases(dir, &cases, 30, None);
    // Under a 128 MiB address-space limit: a huge image, an in-core volume too large, and a
    // leaf as large as the volume (a slab and a leaf buffer of 64 MB each).
    write(dir, "large.raw", &vec![7u8; 400 * 400 * 400]);
    let limited: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec![
                "render",
                "ml.przs",
                "--size",
                "16384x16384",
                "--tf",
                TF,
                "-o",
                "o.png",
            ],
            "o.png",
            "bytes",
        ),
        (
            vec![
                "render",
                "large.raw",
                "--dims",
                "400,400,400",
                "--dtype",
                "u8",
                "--tf",
                TF,
                "-o",
                "o.png",
            ],
            "large.raw",
            "in core",
        ),
        (
            vec![
                "preprocess",
                "large.raw",
                "--dims",
                "400,400,400",
                "--dtype",
                "u8",
                "--leaf-size",
                "100000",
                "-o",
                "o.przs",
            ],
            "large.raw",
            "bytes",
        ),
    ];
    check_cases(dir, &limited, 30, Some(128 << 20));
}

#[test]
fn fifos_and_devices_are_refused_without_blocking() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    base(dir);
    for name in ["f.przs", "f.raw", "f.toml", "f.nrrd", "data.fifo"] {
        mkfifo(&dir.join(name));
    }
    std::os::unix::fs::symlink("f.przs", dir.join("link.przs")).unwrap();
    write(
        dir,
        "fifo-data.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: raw\ndata file: data.fifo\n",
    );
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (vec!["info", "f.przs"], "f.przs", "not a regular file"),
        (vec!["info", "link.przs"], "link.przs", "not a regular file"),
        (vec!["verify", "f.przs"], "f.przs", "not a regular file"),
        (
            vec!["render", "f.przs", "-o", "o.png"],
            "f.przs",
            "not a regular file",
        ),
        (
            vec![
                "preprocess",
                "f.raw",
                "--dims",
                "6,5,4",
                "--dtype",
                "u8",
                "-o",
                "o.przs",
            ],
            "f.raw",
            "not a regular file",
        ),
        (
            vec!["preprocess", "f.nrrd", "-o", "o.przs"],
            "f.nrrd",
            "not a regular file",
        ),
        (
            vec!["preprocess", "fifo-data.nhdr", "-o", "o.przs"],
            "data.fifo",
            "not a regular file",
        ),
        (
            vec!["render", "ml.przs", "--scene", "f.toml", "-o", "o.png"],
            "f.toml",
            "not a regular file",
        ),
        (
            vec!["render", "ml.przs", "--scene", "/dev/zero", "-o", "o.png"],
            "/dev/zero",
            "not a regular file",
        ),
        (vec!["info", "."], ".", "directory"),
    ];
    check_cases(dir, &cases, 10, Some(2 << 30));
}

#[test]
fn outputs_never_replace_devices_fifos_or_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    base(dir);
    mkfifo(&dir.join("out.fifo"));
    std::os::unix::fs::symlink("out.fifo", dir.join("fifo-link.png")).unwrap();
    write(dir, "s.toml", b"[camera]\nsize = [16, 16]\n");
    write(
        dir,
        "v.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: raw\ndata file: v.raw\n",
    );
    let store = std::fs::read(dir.join("ml.przs")).unwrap();
    let raw = std::fs::read(dir.join("v.raw")).unwrap();
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec!["generate", "ml", "-o", "out.fifo"],
            "out.fifo",
            "not a regular file",
        ),
        (
            vec!["render", "ml.przs", "--tf", TF, "-o", "fifo-link.png"],
            "fifo-link.png",
            "not a regular file",
        ),
        (
            vec![
                "preprocess",
                "v.raw",
                "--dims",
                "6,5,4",
                "--dtype",
                "u8",
                "-o",
                "out.fifo",
            ],
            "out.fifo",
            "not a regular file",
        ),
        (
            vec![
                "preprocess",
                "v.raw",
                "--dims",
                "6,5,4",
                "--dtype",
                "u8",
                "-o",
                "v.raw",
            ],
            "v.raw",
            "same file as the input",
        ),
        (
            vec![
                "preprocess",
                "v.raw",
                "--dims",
                "6,5,4",
                "--dtype",
                "u8",
                "-o",
                "./v.raw",
            ],
            "v.raw",
            "same file as the input",
        ),
        (
            vec!["preprocess", "v.nhdr", "-o", "v.raw"],
            "v.raw",
            "same file as the input",
        ),
        (
            vec!["render", "ml.przs", "-o", "o.png", "--stats", "ml.przs"],
            "ml.przs",
            "same file",
        ),
        (
            vec!["render", "ml.przs", "-o", "o.png", "--stats", "o.png"],
            "o.png",
            "same file",
        ),
        (
            vec![
                "render", "ml.przs", "--scene", "s.toml", "-o", "o.png", "--stats", "s.toml",
            ],
            "s.toml",
            "same file",
        ),
        (
            vec!["render", "v.nhdr", "-o", "o.png", "--stats", "v.raw"],
            "v.raw",
            "same file",
        ),
    ];
    check_cases(dir, &cases, 30, None);
    // A character device like /dev/null (made only where mknod is allowed, as root).
    let dev = dir.join("null-device");
    let c = std::ffi::CString::new(dev.to_str().unwrap()).unwrap();
    // SAFETY: mknod reads a valid NUL-terminated path; device 1:3 is /dev/null's.
    if unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o600, libc::makedev(1, 3)) } == 0 {
        let cases: Vec<(Vec<&str>, &str, &str)> = vec![
            (
                vec!["generate", "ml", "-o", "null-device"],
                "null-device",
                "not a regular file",
            ),
            (
                vec![
                    "preprocess",
                    "v.raw",
                    "--dims",
                    "6,5,4",
                    "--dtype",
                    "u8",
                    "-o",
                    "null-device",
                ],
                "null-device",
                "not a regular file",
            ),
        ];
        check_cases(dir, &cases, 30, None);
        use std::os::unix::fs::FileTypeExt as _;
        assert!(std::fs::symlink_metadata(&dev)
            .unwrap()
            .file_type()
            .is_char_device());
    }
    assert_eq!(std::fs::read(dir.join("ml.przs")).unwrap(), store);
    assert_eq!(std::fs::read(dir.join("v.raw")).unwrap(), raw);
    use std::os::unix::fs::FileTypeExt as _;
    assert!(std::fs::symlink_metadata(dir.join("out.fifo"))
        .unwrap()
        .file_type()
        .is_fifo());
}

#[test]
fn outputs_are_committed_together_or_not_at_all() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    base(dir);
    write(dir, "plain-file", b"x");
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec![
                "render",
                "ml.przs",
                "--tf",
                TF,
                "-o",
                "o.png",
                "--stats",
                "missing/s.json",
            ],
            "s.json",
            "does not exist",
        ),
        (
            vec![
                "render",
                "ml.przs",
                "--tf",
                TF,
                "-o",
                "o.png",
                "--stats",
                "plain-file/s.json",
            ],
            "s.json",
            "not a directory",
        ),
        (
            vec![
                "render",
                "ml.przs",
                "--tf",
                TF,
                "-o",
                "missing/o.png",
                "--stats",
                "s.json",
            ],
            "o.png",
            "does not exist",
        ),
        (
            vec![
                "render", "ml.przs", "--tf", TF, "-o", "o.jpg", "--stats", "s.json",
            ],
            "o.jpg",
            "unknown image type",
        ),
    ];
    check_cases(dir, &cases, 30, None);
    // Both outputs appear on success.
    run_ok(
        dir,
        &[
            "render", "ml.przs", "--tf", TF, "--size", "8x8", "-o", "o.png", "--stats", "s.json",
        ],
    );
    assert!(dir.join("o.png").is_file() && dir.join("s.json").is_file());
}

/// Patches leaf 0 of the f32 store `bytes`: one sample becomes `value`; with `rehash` its
/// checksum and the header checksum are recomputed, so only the sample check can see it.
fn poison(bytes: &mut [u8], value: f32, rehash: bool) {
    let u64_at = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let leaves = u64_at(bytes, 152) as usize;
    let nodes = u64_at(bytes, 160) as usize;
    let entry = 184 + 52 * nodes;
    let (offset, length) = (
        u64_at(bytes, entry) as usize,
        u64_at(bytes, entry + 8) as usize,
    );
    let at = offset + (length / 2) / 4 * 4;
    bytes[at..at + 4].copy_from_slice(&value.to_le_bytes());
    if rehash {
        let sum = xxhash_rust::xxh3::xxh3_64(&bytes[offset..offset + length]);
        bytes[entry + 16..entry + 24].copy_from_slice(&sum.to_le_bytes());
        let end = 184 + 52 * nodes + 40 * leaves;
        let sum = xxhash_rust::xxh3::xxh3_64(&bytes[..end]);
        bytes[end..end + 8].copy_from_slice(&sum.to_le_bytes());
    }
}

#[test]
fn nan_samples_are_an_error_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_ok(
        dir,
        &[
            "generate",
            "ml",
            "--dims",
            "20,18,16",
            "--leaf-size",
            "8",
            "--dtype",
            "f32",
            "-o",
            "f.przs",
        ],
    );
    let good = std::fs::read(dir.join("f.przs")).unwrap();
    for (name, value, rehash) in [
        ("nan.przs", f32::NAN, true),
        ("inf.przs", f32::INFINITY, true),
        ("nan-bad-sum.przs", f32::NAN, false),
    ] {
        let mut b = good.clone();
        poison(&mut b, value, rehash);
        write(dir, name, &b);
    }
    let tf = "0:0,0,0,0;1:1,1,1,0.5";
    let mut cases: Vec<(Vec<&str>, &str, &str)> = Vec::new();
    for name in ["nan.przs", "inf.przs", "nan-bad-sum.przs"] {
        cases.push((
            vec!["render", name, "--tf", tf, "--size", "32x32", "-o", "o.png"],
            name,
            "leaf 0",
        ));
        cases.push((
            vec![
                "render",
                name,
                "--no-verify",
                "--tf",
                tf,
                "--size",
                "32x32",
                "-o",
                "o.png",
            ],
            name,
            "leaf 0",
        ));
        cases.push((vec!["verify", name], name, "leaf 0"));
    }
    check_cases(dir, &cases, 30, None);
}

#[test]
fn flags_cannot_ask_for_unbounded_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    base(dir);
    run_ok(
        dir,
        &["generate", "ml", "--dims", "64,64,64", "-o", "m64.raw"],
    );
    let pre = |leaf: &'static str| {
        vec![
            "preprocess",
            "m64.raw",
            "--dims",
            "64,64,64",
            "--dtype",
            "u8",
            "--leaf-size",
            leaf,
            "-o",
            "o.przs",
        ]
    };
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec![
                "render",
                "ml.przs",
                "--integrator",
                "trilinear",
                "--subdivide",
                "1000000",
                "-o",
                "o.png",
            ],
            "ml.przs",
            "--subdivide 1000000",
        ),
        (
            vec!["render", "ml.przs", "--threads", "10000", "-o", "o.png"],
            "ml.przs",
            "--threads 10000",
        ),
        (pre("1"), "m64.raw", "x the volume"),
        (pre("2"), "m64.raw", "x the volume"),
        (
            vec![
                "generate",
                "ml",
                "--dims",
                "64,64,64",
                "--leaf-size",
                "1",
                "-o",
                "o.przs",
            ],
            "o.przs",
            "x the volume",
        ),
    ];
    check_cases(dir, &cases, 20, None);
}
