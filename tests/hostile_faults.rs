//! Faults and lax reads through the binary, one test per class: signals during a write,
//! stale temp files, NRRD data longer than its header says, unbounded reads, long output
//! names, a store truncated while it is rendered, misleading messages, and `verify`.

mod support;

use std::os::unix::process::ExitStatusExt as _;
use std::path::Path;
use std::time::{Duration, Instant};
use support::*;

const TF: &str = "0:0,0,0,0;255:1,1,1,0.05";

/// Names in `dir` that look like temp files (hidden, with a temp mark).
fn temps(dir: &Path) -> Vec<String> {
    listing(dir)
        .into_iter()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n.contains("tmp"))
        .collect()
}

#[test]
fn a_signal_during_a_write_leaves_no_temp_file() {
    for sig in [libc::SIGTERM, libc::SIGINT] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let logs = tempfile::tempdir().unwrap();
        // Marschner-Lobb at 500^3 takes about 2 s to generate: long enough to catch mid-write.
        let child = spawn(
            dir,
            logs.path(),
            &["generate", "ml", "--dims", "500,500,500", "-o", "big.przs"],
            None,
        );
        let pid = child.id() as i32;
        let deadline = Instant::now() + Duration::from_secs(20);
        while temps(dir).is_empty() {
            assert!(Instant::now() < deadline, "no temp file appeared");
            std::thread::sleep(Duration::from_millis(2));
        }
        std::thread::sleep(Duration::from_millis(50));
        // SAFETY: signals our own child.
        unsafe { libc::kill(pid, sig) };
        let r = wait(child, logs.path(), 20, "generate");
        assert_eq!(r.status.signal(), Some(sig), "{:?} {}", r.status, r.stderr);
        assert!(
            listing(dir).is_empty(),
            "signal {sig} left {:?}",
            listing(dir)
        );
    }
}

#[test]
fn stale_temps_of_the_target_are_removed_and_magic_comes_last() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // Left by a killed process (a pid above the kernel's limit of 2^22 never runs), and one of
    // another target, which stays.
    let stale = ".v.przs.przsweep-tmp-99999999-0000abcd";
    let other = ".w.przs.przsweep-tmp-99999999-0000abcd";
    write(dir, stale, b"PRZSWEEP partial");
    write(dir, other, b"x");
    run_ok(dir, &["generate", "ml", "--dims", "9,9,9", "-o", "v.przs"]);
    let names: Vec<String> = listing(dir)
        .iter()
        .map(|n| n.to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec![other.to_string(), "v.przs".to_string()]);
}

#[test]
fn nrrd_data_longer_than_the_header_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let data: Vec<u8> = (0..6 * 5 * 4).map(|n| n as u8).collect();
    let head = |enc: &str, file: &str| {
        format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: {enc}\n{file}")
    };
    let mut long = data.clone();
    long.extend_from_slice(&[1, 2, 3]);
    write(dir, "long.raw", &long);
    write(
        dir,
        "long.nhdr",
        head("raw", "data file: long.raw\n").as_bytes(),
    );
    let mut att = format!("{}\n", head("raw", "")).into_bytes();
    att.extend_from_slice(&long);
    write(dir, "long-attached.nrrd", &att);
    let mut two = gzip(&data);
    two.extend(gzip(&[9u8; 10]));
    write(dir, "two.gz", &two);
    write(
        dir,
        "member.nhdr",
        head("gzip", "data file: two.gz\n").as_bytes(),
    );
    let mut zeros = gzip(&data);
    zeros.extend(vec![0u8; 4096]);
    write(dir, "zeros.gz", &zeros);
    write(
        dir,
        "zeros.nhdr",
        head("gzip", "data file: zeros.gz\n").as_bytes(),
    );
    let mut skip = b"a line\n".to_vec();
    skip.extend_from_slice(&long);
    write(dir, "skip.raw", &skip);
    write(
        dir,
        "skip.nhdr",
        head("raw", "line skip: 1\ndata file: skip.raw\n").as_bytes(),
    );
    // The same data with the right length reads.
    write(dir, "ok.gz", &gzip(&data));
    write(
        dir,
        "ok.nhdr",
        head("gzip", "data file: ok.gz\n").as_bytes(),
    );
    run_ok(dir, &["preprocess", "ok.nhdr", "-o", "ok.przs"]);
    std::fs::remove_file(dir.join("ok.przs")).unwrap();
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec!["preprocess", "long.nhdr", "-o", "o.przs"],
            "long.raw",
            "3 bytes too many",
        ),
        (
            vec!["preprocess", "long-attached.nrrd", "-o", "o.przs"],
            "long-attached.nrrd",
            "3 bytes too many",
        ),
        (
            vec!["preprocess", "member.nhdr", "-o", "o.przs"],
            "two.gz",
            "longer than the header's 120",
        ),
        (
            vec!["preprocess", "zeros.nhdr", "-o", "o.przs"],
            "zeros.gz",
            "longer than the header's 120",
        ),
        (
            vec!["preprocess", "skip.nhdr", "-o", "o.przs"],
            "skip.raw",
            "longer than the header's 120",
        ),
        (
            vec!["render", "member.nhdr", "--tf", TF, "-o", "o.png"],
            "two.gz",
            "longer than",
        ),
    ];
    check_cases(dir, &cases, 30, None);
}

#[test]
fn scene_reads_are_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_ok(dir, &["generate", "ml", "--dims", "9,9,9", "-o", "v.przs"]);
    let mut huge = b"[camera]\nsize = [16, 16]\n".to_vec();
    huge.extend(std::iter::repeat_n(b'#', 2 << 20));
    write(dir, "huge.toml", &huge);
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec!["render", "v.przs", "--scene", "huge.toml", "-o", "o.png"],
            "huge.toml",
            "larger than",
        ),
        (
            vec!["render", "v.przs", "--scene", "/dev/zero", "-o", "o.png"],
            "/dev/zero",
            "not a regular file",
        ),
    ];
    // 512 MiB of address space is far more than a render of 9^3 needs, far less than the
    // gigabytes an unbounded read of /dev/zero grows to.
    check_cases(dir, &cases, 10, Some(512 << 20));
}

#[test]
fn legal_long_output_names_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for len in [241usize, 250, 255] {
        let store = format!("{}.przs", "s".repeat(len - 5));
        let image = format!("{}.png", "i".repeat(len - 4));
        let stats = format!("{}.json", "j".repeat(len - 5));
        let raw = format!("{}.raw", "r".repeat(len - 4));
        run_ok(dir, &["generate", "ml", "--dims", "9,9,9", "-o", &raw]);
        run_ok(
            dir,
            &[
                "preprocess",
                &raw,
                "--dims",
                "9,9,9",
                "--dtype",
                "u8",
                "-o",
                &store,
            ],
        );
        run_ok(
            dir,
            &[
                "render", &store, "--tf", TF, "--size", "8x8", "-o", &image, "--stats", &stats,
            ],
        );
        for name in [&store, &image, &stats, &raw] {
            assert!(dir.join(name).is_file(), "{len}: {name} missing");
        }
        assert!(temps(dir).is_empty(), "{:?}", temps(dir));
    }
}

#[test]
fn a_store_truncated_during_a_render_is_an_error_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_ok(
        dir,
        &[
            "generate",
            "ml",
            "--dims",
            "160,160,160",
            "--leaf-size",
            "8",
            "-o",
            "v.przs",
        ],
    );
    let len = std::fs::metadata(dir.join("v.przs")).unwrap().len();
    let logs = tempfile::tempdir().unwrap();
    let child = spawn(
        dir,
        logs.path(),
        &[
            "render",
            "v.przs",
            "--tf",
            TF,
            "--size",
            "800x800",
            "--threads",
            "1",
            "--integrator",
            "trilinear",
            "--subdivide",
            "4",
            "-o",
            "o.png",
        ],
        None,
    );
    std::thread::sleep(Duration::from_millis(400));
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join("v.przs"))
        .unwrap();
    f.set_len(len / 3).unwrap();
    let r = wait(child, logs.path(), 60, "render");
    assert_one_error(&r, "truncated render", "v.przs", "truncated");
    assert!(!dir.join("o.png").exists());
    assert!(temps(dir).is_empty(), "{:?}", temps(dir));
}

#[test]
fn messages_say_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut nii = Nifti1::u8([6, 5, 4]).file(&[0u8; 120]);
    nii[40..42].copy_from_slice(&9i16.to_le_bytes());
    write(dir, "dim0.nii", &nii);
    run_ok(dir, &["generate", "ml", "--dims", "9,9,9", "-o", "v.przs"]);
    let mut store = std::fs::read(dir.join("v.przs")).unwrap();
    store[0] ^= 0xff;
    write(dir, "damaged.przs", &store);
    write(dir, "tiny.przs", b"PRZ");
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec!["preprocess", "dim0.nii", "-o", "o.przs"],
            "dim0.nii",
            "dim[0] is 9",
        ),
        (
            vec!["render", "damaged.przs", "-o", "o.png"],
            "damaged.przs",
            "not a przsweep store",
        ),
        (
            vec!["render", "tiny.przs", "-o", "o.png"],
            "tiny.przs",
            "not a przsweep store",
        ),
    ];
    check_cases(dir, &cases, 30, None);
}

#[test]
fn verify_checks_every_leaf() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "v.przs", "20,18,16", Some("8"));
    let r = run_limited(dir, &["verify", "v.przs"], 30, None);
    assert!(r.status.success(), "verify failed: {}", r.stderr);
    assert!(r.stdout.contains("ok (18 leaves"), "{}", r.stdout);
    let mut bytes = std::fs::read(dir.join("v.przs")).unwrap();
    let n = bytes.len();
    // The last sample of the last leaf, and one early in the data of the first leaf.
    bytes[n - 1] ^= 0x01;
    let data_start = u64::from_le_bytes(bytes[176..184].try_into().unwrap()) as usize;
    bytes[data_start + 700] ^= 0x01;
    write(dir, "bad.przs", &bytes);
    let mut table = std::fs::read(dir.join("v.przs")).unwrap();
    table[200] ^= 0x01;
    write(dir, "table.przs", &table);
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (
            vec!["verify", "bad.przs"],
            "bad.przs",
            "2 of 18 leaves are bad (the first is leaf 0)",
        ),
        (vec!["verify", "table.przs"], "table.przs", "header"),
    ];
    check_cases(dir, &cases, 30, None);
}
