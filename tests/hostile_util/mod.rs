//! Helpers for the hostile-input tests: running the binary with a deadline (a hang is a
//! failure, never a stuck test), optionally under an address-space limit, and checking the
//! one-error-line contract and that no file was left behind.
#![allow(dead_code)]

use std::ffi::OsString;
use std::os::unix::process::CommandExt as _;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What one run gave.
pub struct Run {
    /// How it ended.
    pub status: ExitStatus,
    /// Its standard output.
    pub stdout: String,
    /// Its standard error.
    pub stderr: String,
}

/// The `przsweep` binary built beside the test (or `PRZSWEEP_TEST_BIN`, to run these
/// cases against another build).
pub fn bin() -> std::path::PathBuf {
    if let Some(p) = std::env::var_os("PRZSWEEP_TEST_BIN") {
        return p.into();
    }
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    dir.join("przsweep")
}

/// Starts the binary in `dir` with its output going to files in `logs`, under an optional
/// address-space limit in bytes.
pub fn spawn(dir: &Path, logs: &Path, args: &[&str], limit: Option<u64>) -> Child {
    let mut cmd = Command::new(bin());
    cmd.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(logs.join("stdout")).unwrap())
        .stderr(std::fs::File::create(logs.join("stderr")).unwrap());
    if let Some(bytes) = limit {
        // SAFETY: setrlimit is async-signal-safe, as pre_exec requires.
        unsafe {
            cmd.pre_exec(move || {
                let lim = libc::rlimit {
                    rlim_cur: bytes as libc::rlim_t,
                    rlim_max: bytes as libc::rlim_t,
                };
                if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    cmd.spawn().expect("start przsweep")
}

/// Waits for `child` at most `secs` seconds; past that it is killed and the test fails.
pub fn wait(mut child: Child, logs: &Path, secs: u64, what: &str) -> Run {
    let deadline = Instant::now() + Duration::from_secs(secs);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {secs} s (a hang)");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Run {
        status,
        stdout: std::fs::read_to_string(logs.join("stdout")).unwrap_or_default(),
        stderr: std::fs::read_to_string(logs.join("stderr")).unwrap_or_default(),
    }
}

/// Runs with a deadline of `secs` seconds and an optional address-space limit.
pub fn run_limited(dir: &Path, args: &[&str], secs: u64, limit: Option<u64>) -> Run {
    let logs = tempfile::tempdir().unwrap();
    let child = spawn(dir, logs.path(), args, limit);
    wait(child, logs.path(), secs, &format!("{args:?}"))
}

/// Runs with a 30-second deadline.
pub fn run(dir: &Path, args: &[&str]) -> Run {
    run_limited(dir, args, 30, None)
}

/// Runs and asserts success.
pub fn run_ok(dir: &Path, args: &[&str]) -> Run {
    let r = run(dir, args);
    assert!(r.status.success(), "{args:?} failed: {}", r.stderr);
    r
}

/// Every name in `dir`, hidden ones included, sorted.
pub fn listing(dir: &Path) -> Vec<OsString> {
    let mut names: Vec<OsString> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    names
}

/// Asserts the error contract for one run: a non-zero exit (not a signal), exactly one
/// stderr line, starting `error: `, naming `names`, containing `says`, no panic.
pub fn assert_one_error(r: &Run, what: &str, names: &str, says: &str) {
    use std::os::unix::process::ExitStatusExt as _;
    assert!(
        r.status.code().is_some_and(|c| c != 0),
        "{what}: want a failure exit, got {:?} (signal {:?}); stderr {:?}",
        r.status.code(),
        r.status.signal(),
        r.stderr
    );
    let lines: Vec<&str> = r.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: want one line, got {:?}", r.stderr);
    assert!(lines[0].starts_with("error: "), "{what}: {:?}", r.stderr);
    assert!(
        !lines[0].contains("internal error"),
        "{what}: {:?}",
        r.stderr
    );
    assert!(
        lines[0].contains(names),
        "{what}: {:?} does not name {names}",
        r.stderr
    );
    assert!(
        lines[0].contains(says),
        "{what}: {:?} does not say {says:?}",
        r.stderr
    );
}

/// Runs each case in `dir` and checks the error contract and that the directory's listing is
/// the same afterwards (no output, no temp file). A case is (arguments, the file the error
/// must name, a phrase it must contain).
pub fn check_cases(dir: &Path, cases: &[(Vec<&str>, &str, &str)], secs: u64, limit: Option<u64>) {
    for (args, names, says) in cases {
        let before = listing(dir);
        let r = run_limited(dir, args, secs, limit);
        assert_one_error(&r, &format!("{args:?}"), names, says);
        assert_eq!(listing(dir), before, "{args:?} left files behind");
    }
}

/// Makes a FIFO at `path`.
pub fn mkfifo(path: &Path) {
    use std::os::unix::ffi::OsStrExt as _;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: mkfifo reads a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
}

/// gzip of `bytes`.
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write as _;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Writes `bytes` to `dir/name`.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::write(dir.join(name), bytes).unwrap();
}

/// A NIfTI-1 file (348-byte header, 4 extension bytes) of u8 `dims`, then `data`.
pub fn nifti(dims: [i16; 3], data: &[u8]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim = [3i16, dims[0], dims[1], dims[2], 1, 1, 1, 1];
    for (n, d) in dim.iter().enumerate() {
        h[40 + 2 * n..42 + 2 * n].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&2i16.to_le_bytes());
    h[72..74].copy_from_slice(&8i16.to_le_bytes());
    for n in 0..8 {
        h[76 + 4 * n..80 + 4 * n].copy_from_slice(&1f32.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend_from_slice(data);
    h
}
