//! `przsweep completions` and `przsweep man` through the binary: each shell's script names
//! the subcommands and the render flags, the manual page is roff with a section per
//! subcommand, and an unknown shell is one `error:` line with exit status 2.

mod support;

use support::{run, run_ok};

#[test]
fn completion_scripts_know_the_subcommands_and_flags() {
    let dir = tempfile::tempdir().unwrap();
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let script = run_ok(dir.path(), &["completions", shell]).stdout;
        for word in [
            "przsweep",
            "preprocess",
            "render",
            "verify",
            "integrator",
            "orbit",
        ] {
            assert!(script.contains(word), "{shell}: no {word:?} in the script");
        }
    }
}

#[test]
fn the_manual_page_has_every_subcommand_and_its_options() {
    let dir = tempfile::tempdir().unwrap();
    let page = run_ok(dir.path(), &["man"]).stdout;
    assert!(page.contains(".TH przsweep 1"), "not a roff man page");
    for section in [
        "PRZSWEEP PREPROCESS",
        "PRZSWEEP INFO",
        "PRZSWEEP RENDER",
        "PRZSWEEP VERIFY",
    ] {
        assert!(page.contains(section), "no section {section}");
    }
    // Options of a subcommand, with their help text.
    assert!(page.contains("integrator"), "render's options are missing");
    assert!(page.contains("leaf\\-size") || page.contains("leaf-size"));
}

#[test]
fn an_unknown_shell_is_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(dir.path(), &["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    let err = &out.stderr;
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error:") && err.contains("tcsh"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn the_help_states_the_tile_size_the_code_uses() {
    let dir = tempfile::tempdir().unwrap();
    let help = run_ok(dir.path(), &["render", "--help"]).stdout;
    let want = format!(
        "default {} in one process",
        przsweep_sweep::render::DEFAULT_TILE_SIZE
    );
    assert!(help.contains(&want), "render --help does not say {want:?}");
}
