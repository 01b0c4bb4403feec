//! The one `error:` line of a failed command, written to stderr in one piece.

use std::io::Write as _;

/// Writes `error: {message}` and a newline to stderr with a single write, so that the line
/// stays whole when other processes write to the same stream (an MPI launcher reporting a
/// killed rank, the other ranks): `eprintln!` writes its pieces separately, and a launcher's
/// message could land between `error: ` and the rest. A line up to 4096 bytes (PIPE_BUF) is
/// written atomically to a pipe.
pub fn print_error(message: impl std::fmt::Display) {
    let line = format!("error: {message}\n");
    // Nothing better can be done when stderr itself is gone.
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}
