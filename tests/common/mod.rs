//! Helpers shared by the command-line tests: finding the binary, running it, small files.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `przsweep` binary built by the same cargo invocation as this test.
pub fn bin() -> PathBuf {
    // Tests run from target/<profile>/deps/; the binary sits in target/<profile>/.
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let p = dir.join(format!("przsweep{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.exists(),
        "{} not found: build it with `cargo build --workspace --bins` first (scripts/test does)",
        p.display()
    );
    p
}

/// Runs the binary with `args` in `dir`, with no terminal and no inherited stdin.
pub fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .current_dir(dir)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run przsweep")
}

/// Runs and asserts success, returning stdout.
pub fn run_ok(dir: &Path, args: &[&str]) -> String {
    let out = run(dir, args);
    assert!(
        out.status.success(),
        "przsweep {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Writes `bytes` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write test file");
    p
}

/// A smooth deterministic test field value at vertex (i, j, k), in [0, 1].
pub fn field(i: usize, j: usize, k: usize) -> f64 {
    let (x, y, z) = (i as f64, j as f64, k as f64);
    0.5 + 0.25 * (0.37 * x + 0.11 * y).sin() + 0.25 * (0.23 * z - 0.19 * y).cos()
}
