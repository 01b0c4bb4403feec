//! The one error type of the store: a path and what is wrong with it.

use std::fmt;
use std::path::{Path, PathBuf};

/// An error that names the file it concerns and the problem, printed as `FILE: PROBLEM`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    /// The file the problem is in (or the output that could not be written).
    pub path: PathBuf,
    /// What is wrong, in one line.
    pub message: String,
}

impl Error {
    /// Makes an error about `path`.
    pub fn new(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// Makes an error about `path` from an I/O error, with a short context such as "reading".
    pub fn io(path: impl AsRef<Path>, context: &str, err: std::io::Error) -> Self {
        let what = match err.kind() {
            std::io::ErrorKind::NotFound => "no such file".to_string(),
            std::io::ErrorKind::UnexpectedEof => {
                "file is truncated (unexpected end of file)".to_string()
            }
            _ => err.to_string(),
        };
        Error::new(path, format!("{context}: {what}"))
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // One line, always: newlines in a message would break the `error:` contract.
        let msg = self.message.replace('\n', " ");
        write!(f, "{}: {}", self.path.display(), msg)
    }
}

impl std::error::Error for Error {}

/// The result type of this crate.
pub type Result<T> = std::result::Result<T, Error>;
