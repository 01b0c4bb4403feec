//! The harness of tests/mpi.rs: a [`Case`] is one `mpirun` launch (ranks, launcher flags,
//! environment, the binary's arguments) and the outcome it must have ([`Expect`]: the
//! single-process image or orbit frames within [`SAME`], or a [`Failure`] with the given
//! `error:` lines, no image and a time bound); [`check_all`] runs a table of them, each with a
//! hang deadline. [`setup`] makes the test store and decides whether MPI can run here.

use crate::support::{bin, max_abs_diff, ml_store, read_image, read_json, run_command, Run};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Any single run taking longer than this, in seconds, counts as a hang.
pub const HANG_SECS: u64 = 60;

/// The bound on a job that a fault must end (stall, freeze, kill).
pub const FAULT_BOUND: Duration = Duration::from_secs(30);

/// The largest difference allowed between an MPI image and the single-process one.
pub const SAME: f32 = 1e-5;

/// A transfer function that is non-zero on every value, so every leaf is read.
pub const TF: &str = "0:0.2,0.5,1,0.02;255:1,0.6,0.2,0.06";

/// The flags of most renders here: a small oblique view, small work items.
pub const VIEW: [&str; 10] = [
    "--size",
    "120x100",
    "--rotate",
    "20,35,10",
    "--tf",
    TF,
    "--tile-size",
    "32",
    "--group-size",
    "3",
];

/// What a case must give.
pub enum Expect {
    /// Success, and the output equal (within [`SAME`], same size) to the single-process
    /// render `reference` written in the same directory.
    Matches {
        /// The single-process image (for an orbit: its unnumbered name).
        reference: String,
        /// For an orbit, its frame count: frame `f` of the output (`stem_FFFF.ext`) is compared
        /// with frame `f` of the reference, and the unnumbered output must not exist.
        frames: Option<usize>,
        /// Nothing may be printed on stdout or stderr.
        quiet: bool,
        /// A --stats file the run wrote: its `ranks` must be the case's rank count (and, for
        /// an orbit, `orbit` and the length of `frames` its frame count).
        stats: Option<String>,
    },
    /// Failure, as the [`Failure`] says.
    Fails(Failure),
}

/// How a failing case must fail: a non-zero exit, the `error:` lines as given, no output
/// image.
pub struct Failure {
    /// Exactly one `error:` line (true) or at most one (false: the launcher may end the
    /// job before any rank speaks).
    pub one_error: bool,
    /// How each `error:` line must start.
    pub starts: String,
    /// Phrases each `error:` line must contain.
    pub contains: Vec<&'static str>,
    /// Phrases each `error:` line must contain, in any case.
    pub contains_any_case: Vec<&'static str>,
    /// The job must end within this (else only the hang deadline bounds it).
    pub within: Option<Duration>,
    /// When set, exactly these names are left in the case's directory afterwards.
    pub leaves_only: Option<Vec<&'static str>>,
}

/// One launch: `mpirun LAUNCHER -n RANKS przsweep ARGS` with `env` added, in `cwd`.
pub struct Case {
    /// Ranks.
    pub ranks: usize,
    /// mpirun's own flags, before `-n`.
    pub launcher: &'static [&'static str],
    /// Variables added to the environment.
    pub env: Vec<(&'static str, &'static str)>,
    /// The directory to run in, below the test's directory ("" for the test's own).
    pub cwd: &'static str,
    /// The binary's arguments.
    pub args: Vec<String>,
    /// The image the arguments name with `-o`.
    pub output: String,
    /// The outcome.
    pub expect: Expect,
}

impl Case {
    /// `przsweep render VOLUME -o OUTPUT FLAGS...` on `ranks` ranks, in the test's directory,
    /// with no launcher flags and no added environment.
    pub fn render(
        ranks: usize,
        volume: &str,
        output: &str,
        flags: &[&str],
        expect: Expect,
    ) -> Case {
        let mut args = vec!["render", volume, "-o", output];
        args.extend(flags);
        Case {
            ranks,
            launcher: &[],
            env: Vec::new(),
            cwd: "",
            args: args.into_iter().map(String::from).collect(),
            output: output.to_string(),
            expect,
        }
    }

    /// The case as a command line, for messages.
    pub fn describe(&self) -> String {
        let mut words: Vec<String> = self.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
        words.push("mpirun".into());
        words.extend(self.launcher.iter().map(|w| w.to_string()));
        words.extend(["-n".into(), self.ranks.to_string(), "przsweep".into()]);
        words.extend(self.args.iter().cloned());
        words.join(" ")
    }
}

/// [`Expect::Matches`] of the single-process image `reference`, not quiet, no stats.
pub fn matches(reference: &str) -> Expect {
    Expect::Matches {
        reference: reference.to_string(),
        frames: None,
        quiet: false,
        stats: None,
    }
}

/// A [`Failure`] with exactly one `error:` line starting `starts` and containing
/// `contains`, no time bound beyond the hang deadline, and only the output checked to be
/// absent.
pub fn fails(starts: &str, contains: Vec<&'static str>) -> Failure {
    Failure {
        one_error: true,
        starts: starts.to_string(),
        contains,
        contains_any_case: Vec::new(),
        within: None,
        leaves_only: None,
    }
}

/// Runs `case` from `dir` and checks its outcome.
pub fn check(dir: &Path, case: &Case) {
    let what = case.describe();
    let cwd = dir.join(case.cwd);
    let mut cmd = Command::new("mpirun");
    cmd.args(case.launcher)
        .arg("-n")
        .arg(case.ranks.to_string())
        .arg(bin())
        .args(&case.args)
        .envs(case.env.iter().copied());
    let start = Instant::now();
    let run = run_command(cmd, &cwd, HANG_SECS, &what);
    let took = start.elapsed();
    match &case.expect {
        Expect::Matches {
            reference,
            frames,
            quiet,
            stats,
        } => {
            assert!(run.status.success(), "{what}: {}", run.stderr);
            if *quiet {
                assert!(
                    run.stdout.is_empty() && run.stderr.is_empty(),
                    "{what}: printed {:?} {:?}",
                    run.stdout,
                    run.stderr
                );
            }
            let pairs: Vec<(String, String)> = match frames {
                None => vec![(case.output.clone(), reference.clone())],
                Some(n) => {
                    assert!(!cwd.join(&case.output).exists(), "{what}: unnumbered image");
                    (0..*n)
                        .map(|f| (frame_name(&case.output, f), frame_name(reference, f)))
                        .collect()
                }
            };
            for (got, want) in pairs {
                let (got, want) = (read_image(&cwd.join(&got)), read_image(&cwd.join(&want)));
                assert_eq!((got.width, got.height), (want.width, want.height), "{what}");
                let diff = max_abs_diff(&got.rgba, &want.rgba);
                assert!(diff <= SAME, "{what}: max abs difference {diff}");
            }
            if let Some(stats) = stats {
                let json = read_json(&cwd.join(stats));
                assert_eq!(json["ranks"], case.ranks, "{what}: {json}");
                if let Some(n) = frames {
                    assert_eq!(json["orbit"], *n, "{what}: {json}");
                    assert_eq!(json["frames"].as_array().map(Vec::len), Some(*n), "{what}");
                }
            }
        }
        Expect::Fails(Failure {
            one_error,
            starts,
            contains,
            contains_any_case,
            within,
            leaves_only,
        }) => {
            assert!(!run.status.success(), "{what}: exit status 0");
            let errors = run.error_lines();
            if *one_error {
                assert_eq!(errors.len(), 1, "{what}: {:?}", run.stderr);
            } else {
                assert!(errors.len() <= 1, "{what}: {:?}", run.stderr);
            }
            for line in &errors {
                assert!(line.starts_with(starts.as_str()), "{what}: {line}");
                for phrase in contains {
                    assert!(line.contains(phrase), "{what}: {line} lacks {phrase:?}");
                }
                for phrase in contains_any_case {
                    assert!(
                        line.to_lowercase().contains(&phrase.to_lowercase()),
                        "{what}: {line} lacks {phrase:?}"
                    );
                }
            }
            if let Some(bound) = within {
                assert!(took < *bound, "{what}: took {took:?}");
            }
            assert!(!cwd.join(&case.output).exists(), "{what}: image written");
            if let Some(names) = leaves_only {
                assert_eq!(
                    &crate::support::names(&cwd),
                    names,
                    "{what}: files left behind"
                );
            }
        }
    }
}

/// Runs every case of a table (at least one).
pub fn check_all(dir: &Path, cases: &[Case]) {
    assert!(!cases.is_empty(), "an empty table checks nothing");
    for case in cases {
        check(dir, case);
    }
}

/// Frame `f` of an orbit written to `name`: the frame number before the extension.
pub fn frame_name(name: &str, f: usize) -> String {
    let (stem, ext) = name.rsplit_once('.').expect("an extension");
    format!("{stem}_{f:04}.{ext}")
}

/// Whether missing MPI must fail the test rather than skip it.
pub fn mpi_required() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true") || cfg!(feature = "mpi")
}

/// Skips (returns false) or fails, as [`mpi_required`] says.
pub fn unavailable(why: &str) -> bool {
    assert!(!mpi_required(), "{why} (required: CI=true or feature mpi)");
    println!("skipping the MPI tests: {why}");
    false
}

/// Whether `mpirun` is on PATH.
pub fn have_mpirun() -> bool {
    Command::new("mpirun")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A temporary directory with the generated Marschner-Lobb store `ml.przs` (48x40x36,
/// leaves of 8), or None (after [`unavailable`]) when the MPI tests cannot run here: the
/// probe renders it under `mpirun -n 2` and reads the rank count from --stats.
pub fn setup() -> Option<tempfile::TempDir> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ml_store(dir, "ml.przs", "48,40,36", Some("8"));
    if !have_mpirun() {
        unavailable("mpirun is not on PATH");
        return None;
    }
    let mut args = vec![
        "render",
        "ml.przs",
        "-o",
        "probe.exr",
        "--stats",
        "probe.json",
    ];
    args.extend(VIEW);
    let mut cmd = Command::new("mpirun");
    cmd.args(["-n", "2"]).arg(bin()).args(&args);
    let probe: Run = run_command(cmd, dir, HANG_SECS, "the probe");
    assert!(probe.status.success(), "probe failed: {}", probe.stderr);
    let ranks = read_json(&dir.join("probe.json"))["ranks"].as_u64();
    match ranks.expect("ranks in stats") {
        2 => Some(tmp),
        n => {
            unavailable(&format!(
                "przsweep was built without feature mpi (ran as {n} rank under mpirun -n 2)"
            ));
            None
        }
    }
}

/// `flags` followed by the standard [`VIEW`].
pub fn with_view<'a>(flags: &[&'a str]) -> Vec<&'a str> {
    let mut v = flags.to_vec();
    v.extend(VIEW);
    v
}
