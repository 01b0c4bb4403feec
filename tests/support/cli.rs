//! Running the `przsweep` binary: always with a deadline (a hang is a failure, never a stuck
//! test), optionally under an address-space limit or another launcher (`mpirun`), and the
//! checks of the one-error-line contract and of files left behind.

use std::ffi::OsString;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The deadline of [`run`] and [`run_ok`], in seconds: far above any run of the tests, so only
/// a hang reaches it.
pub const DEADLINE_SECS: u64 = 120;

/// What one finished run gave.
pub struct Run {
    /// How it ended.
    pub status: ExitStatus,
    /// Its standard output.
    pub stdout: String,
    /// Its standard error.
    pub stderr: String,
}

impl Run {
    /// The `error:` lines of its stderr.
    pub fn error_lines(&self) -> Vec<&str> {
        self.stderr
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect()
    }
}

/// The `przsweep` binary built beside the test (or `PRZSWEEP_TEST_BIN`, to run the cases
/// against another build).
pub fn bin() -> PathBuf {
    if let Some(p) = std::env::var_os("PRZSWEEP_TEST_BIN") {
        return p.into();
    }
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

/// Starts `cmd` in `dir` with no stdin and its output going to files in `logs`, under an
/// optional address-space limit in bytes.
pub fn start(mut cmd: Command, dir: &Path, logs: &Path, limit: Option<u64>) -> Child {
    cmd.current_dir(dir)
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
    cmd.spawn().expect("start the command")
}

/// Starts the binary with `args` in `dir` (see [`start`]).
pub fn spawn(dir: &Path, logs: &Path, args: &[&str], limit: Option<u64>) -> Child {
    let mut cmd = Command::new(bin());
    cmd.args(args);
    start(cmd, dir, logs, limit)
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

/// Runs `cmd` in `dir` to its end, failing the test after `secs` seconds; its logs go to a
/// temporary directory of their own, so `dir` holds only what the command wrote.
pub fn run_command(cmd: Command, dir: &Path, secs: u64, what: &str) -> Run {
    let logs = tempfile::tempdir().unwrap();
    let child = start(cmd, dir, logs.path(), None);
    wait(child, logs.path(), secs, what)
}

/// Runs the binary with a deadline of `secs` seconds and an optional address-space limit.
pub fn run_limited(dir: &Path, args: &[&str], secs: u64, limit: Option<u64>) -> Run {
    let logs = tempfile::tempdir().unwrap();
    let child = spawn(dir, logs.path(), args, limit);
    wait(child, logs.path(), secs, &format!("{args:?}"))
}

/// Runs the binary in `dir` with the [`DEADLINE_SECS`] deadline.
pub fn run(dir: &Path, args: &[&str]) -> Run {
    run_limited(dir, args, DEADLINE_SECS, None)
}

/// Runs as [`run`] and asserts success.
pub fn run_ok(dir: &Path, args: &[&str]) -> Run {
    let r = run(dir, args);
    assert!(r.status.success(), "przsweep {args:?} failed: {}", r.stderr);
    r
}

/// `przsweep generate ml --dims DIMS [--leaf-size LEAF] --output NAME` in `dir`: a
/// Marschner-Lobb u8 store.
pub fn ml_store(dir: &Path, name: &str, dims: &str, leaf: Option<&str>) {
    let mut args = vec!["generate", "ml", "--dims", dims, "--output", name];
    if let Some(leaf) = leaf {
        args.extend(["--leaf-size", leaf]);
    }
    run_ok(dir, &args);
}

/// The JSON in the file at `path` (a `--stats` or `info --json` output).
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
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

/// Every name in `dir` as text, sorted.
pub fn names(dir: &Path) -> Vec<String> {
    listing(dir)
        .into_iter()
        .map(|n| n.to_string_lossy().into_owned())
        .collect()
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
