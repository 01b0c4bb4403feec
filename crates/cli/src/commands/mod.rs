//! One function per subcommand; each returns the one error its caller prints.

mod generate;
mod info;
mod preprocess;
mod render;
mod render_look;
#[cfg(feature = "mpi")]
mod render_mpi;
mod render_orbit;
mod render_prepare;
mod render_report;
mod verify;

use przsweep_octree::{Error, Result};
use std::io::Write;

/// `przsweep completions SHELL`: the completion script of `shell` on stdout.
pub fn completions(shell: clap_complete::Shell) -> Result<()> {
    use clap::CommandFactory;
    let mut script = Vec::new();
    clap_complete::generate(
        shell,
        &mut crate::args::Cli::command(),
        "przsweep",
        &mut script,
    );
    write_stdout(&script, "the completion script")
}

/// `przsweep man`: the manual page of the whole command line, in roff, on stdout: the
/// program's page, then a section per subcommand with its synopsis and options.
pub fn man() -> Result<()> {
    use clap::CommandFactory;
    let cli = crate::args::Cli::command();
    let mut page = Vec::new();
    let render = |page: &mut Vec<u8>| -> std::io::Result<()> {
        clap_mangen::Man::new(cli.clone()).render(page)?;
        for sub in cli.get_subcommands() {
            let name = format!("przsweep {}", sub.get_name());
            writeln!(page, ".SH \"{}\"", name.to_uppercase())?;
            if let Some(about) = sub.get_about() {
                writeln!(page, "{about}")?;
            }
            let man = clap_mangen::Man::new(sub.clone().bin_name(name));
            man.render_synopsis_section(page)?;
            man.render_options_section(page)?;
        }
        Ok(())
    };
    render(&mut page).map_err(|e| stdout_error("the manual page", &e))?;
    write_stdout(&page, "the manual page")
}

/// Writes `bytes` to stdout, a failure (a closed pipe, a full disk) as one error.
fn write_stdout(bytes: &[u8], what: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(|e| stdout_error(what, &e))
}

/// The error of a failed write of `what` to stdout.
fn stdout_error(what: &str, e: &std::io::Error) -> Error {
    Error::new("<stdout>", format!("cannot write {what}: {e}"))
}

pub use generate::generate;
pub use info::info;
pub use preprocess::preprocess;
pub use render::render;
pub use verify::verify;
