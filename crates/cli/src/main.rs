//! The `przsweep` binary: a thin command line over the octree, sweep and cluster crates.
//!
//! Every failure ends as one `error:` line on stderr naming the file and the problem, and a
//! non-zero exit; outputs are written to a temporary file and renamed into place.

mod args;
mod choice;
mod commands;
mod error_line;
mod outputs;
mod volume;

use args::{Cli, Command};
use clap::Parser;
use error_line::print_error;
use std::process::ExitCode;

fn main() -> ExitCode {
    // A panic is a bug, but even then the user gets one `error:` line and no backtrace dump.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let loc = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        print_error(format_args!("internal error (please report): {msg}{loc}"));
    }));
    // Temp outputs go on SIGINT/SIGTERM; a SIGBUS on a mapped store is one error line.
    przsweep_octree::cleanup::install_signal_handlers();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e),
    };
    let result = match cli.command {
        Command::Preprocess(a) => commands::preprocess(&a),
        Command::Info(a) => commands::info(&a),
        Command::Generate(a) => commands::generate(&a),
        Command::Render(a) => commands::render(&a),
        Command::Verify(a) => commands::verify(&a),
        Command::Completions(a) => commands::completions(a.shell),
        Command::Man => commands::man(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            print_error(&e);
            ExitCode::FAILURE
        }
    }
}

/// Prints clap's help or version as it is, and a usage error as one `error:` line.
fn usage_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        _ => {
            // clap's message may span lines (a list of missing arguments): join what comes
            // before the usage section into one line.
            let text = e.render().to_string();
            let joined: Vec<&str> = text
                .lines()
                .map(str::trim)
                .take_while(|l| !l.starts_with("Usage:"))
                .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
                .collect();
            let line = joined.join(" ");
            let line = line.strip_prefix("error:").map(str::trim).unwrap_or(&line);
            print_error(format_args!("{line} (see przsweep --help)"));
            ExitCode::from(2)
        }
    }
}
