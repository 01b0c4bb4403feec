//! The errors of reading, writing and checking volume files and stores: each names the file
//! and says what is wrong in one line (`FILE: PROBLEM`), and the variants carry what a caller
//! can act on (the I/O error's kind, the bad leaf or header field, the bytes needed).

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

/// An error about one file (an input, a store, an output), printed as `FILE: PROBLEM`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// An operating-system call on the file failed (opening, reading, writing, renaming).
    #[error("{}", one_line(path, &io_message(context, *kind, detail)))]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done, such as "reading" or "creating output".
        context: String,
        /// The kind of the I/O error (`NotFound`, `PermissionDenied`, ...).
        kind: ErrorKind,
        /// The operating system's description of the error.
        detail: String,
    },
    /// A store whose bytes disagree with its header and tables (a checksum, a value range, a
    /// truncation), found on opening it or when a leaf is read.
    #[error("{}", one_line(path, message))]
    CorruptStore {
        /// The store.
        path: PathBuf,
        /// The leaf the damage is in, when it is in one.
        leaf: Option<usize>,
        /// The byte offset in the file the damage was found at, when known.
        offset: Option<u64>,
        /// What is wrong.
        message: String,
    },
    /// A header (of a store, an input file or a scene) with a missing or invalid field.
    #[error("{}", one_line(path, message))]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// The header field at fault, as the format names it (a scene's key, such as
        /// `[camera] size`).
        field: String,
        /// The line of a text header the field is on, numbered from 1, when known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// An input file whose syntax is broken (an XML tag not closed, a compressed stream that
    /// ends early), at byte `offset` when known.
    #[error("{}", one_line(path, message))]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The byte offset the problem was found at: in the file, or for data that is
        /// decoded first, in the decoded bytes (the message says which).
        offset: Option<u64>,
        /// What is wrong.
        message: String,
    },
    /// A well-formed file using something this build does not read (an encoding, a sample
    /// type, a format version).
    #[error("{}", one_line(path, message))]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is not supported, and what is.
        message: String,
    },
    /// A buffer larger than the memory that can be had for it.
    #[error("{}", one_line(path, message))]
    TooLarge {
        /// The file the buffer is for.
        path: PathBuf,
        /// The bytes the buffer needs.
        bytes: u64,
        /// What needs them, and how much is available.
        message: String,
    },
    /// Any other problem with the file.
    #[error("{}", one_line(path, message))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// `PATH: MESSAGE` on one line: newlines in a message would break the `error:` contract.
fn one_line(path: &Path, message: &str) -> String {
    format!("{}: {}", path.display(), message.replace('\n', " "))
}

/// `CONTEXT: WHAT` for an I/O error, with plain words for a missing or truncated file.
fn io_message(context: &str, kind: ErrorKind, detail: &str) -> String {
    let what = match kind {
        ErrorKind::NotFound => "no such file",
        ErrorKind::UnexpectedEof => "file is truncated (unexpected end of file)",
        _ => detail,
    };
    format!("{context}: {what}")
}

impl Error {
    /// Makes an error about `path` that is none of the other kinds ([`Error::Invalid`]).
    pub fn new(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// Makes an error about `path` from an I/O error, with a short context such as "reading".
    pub fn io(path: impl AsRef<Path>, context: &str, err: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            context: context.to_string(),
            kind: err.kind(),
            detail: err.to_string(),
        }
    }

    /// Makes an error about damage in the store `path`, in `leaf` at byte `offset` when known.
    pub fn corrupt(
        path: impl AsRef<Path>,
        leaf: Option<usize>,
        offset: Option<u64>,
        message: impl Into<String>,
    ) -> Self {
        Error::CorruptStore {
            path: path.as_ref().to_path_buf(),
            leaf,
            offset,
            message: message.into(),
        }
    }

    /// Makes an error about the header field `field` of `path`.
    pub fn header(path: impl AsRef<Path>, field: &str, message: impl Into<String>) -> Self {
        Self::header_at(path, field, None, message)
    }

    /// Makes an error about the header field `field` on line `line` (from 1) of the text
    /// header of `path`; the message says the line itself, as `line N: ...`.
    pub fn header_line(
        path: impl AsRef<Path>,
        field: &str,
        line: usize,
        message: impl Into<String>,
    ) -> Self {
        Self::header_at(path, field, Some(line), message)
    }

    /// [`Error::BadHeader`] with every field given.
    fn header_at(
        path: impl AsRef<Path>,
        field: &str,
        line: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        Error::BadHeader {
            path: path.as_ref().to_path_buf(),
            field: field.to_string(),
            line,
            message: message.into(),
        }
    }

    /// Makes an error about broken syntax in `path`, at byte `offset` when known.
    pub fn malformed(
        path: impl AsRef<Path>,
        offset: Option<u64>,
        message: impl Into<String>,
    ) -> Self {
        Error::Malformed {
            path: path.as_ref().to_path_buf(),
            offset,
            message: message.into(),
        }
    }

    /// Makes an error about something in `path` that this build does not read.
    pub fn unsupported(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Unsupported {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// Makes an error about a buffer of `bytes` for `path` that cannot be had.
    pub fn too_large(path: impl AsRef<Path>, bytes: u64, message: impl Into<String>) -> Self {
        Error::TooLarge {
            path: path.as_ref().to_path_buf(),
            bytes,
            message: message.into(),
        }
    }

    /// The file the problem is in (or the output that could not be written).
    pub fn path(&self) -> &Path {
        match self {
            Error::Io { path, .. }
            | Error::CorruptStore { path, .. }
            | Error::BadHeader { path, .. }
            | Error::Malformed { path, .. }
            | Error::Unsupported { path, .. }
            | Error::TooLarge { path, .. }
            | Error::Invalid { path, .. } => path,
        }
    }

    /// What is wrong, in one line, without the file's name.
    pub fn message(&self) -> String {
        match self {
            Error::Io {
                context,
                kind,
                detail,
                ..
            } => io_message(context, *kind, detail),
            Error::CorruptStore { message, .. }
            | Error::BadHeader { message, .. }
            | Error::Malformed { message, .. }
            | Error::Unsupported { message, .. }
            | Error::TooLarge { message, .. }
            | Error::Invalid { message, .. } => message.clone(),
        }
    }

    /// The same problem told about `path` instead (an input's error blamed on the output a
    /// generator writes, say), keeping its kind.
    pub fn with_path(mut self, new: impl AsRef<Path>) -> Self {
        match &mut self {
            Error::Io { path, .. }
            | Error::CorruptStore { path, .. }
            | Error::BadHeader { path, .. }
            | Error::Malformed { path, .. }
            | Error::Unsupported { path, .. }
            | Error::TooLarge { path, .. }
            | Error::Invalid { path, .. } => *path = new.as_ref().to_path_buf(),
        }
        self
    }
}

/// The result type of this crate.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_prints_file_then_problem_on_one_line() {
        let io = Error::io(
            "a.nrrd",
            "reading",
            std::io::Error::from(ErrorKind::NotFound),
        );
        assert_eq!(io.to_string(), "a.nrrd: reading: no such file");
        assert_eq!(io.message(), "reading: no such file");
        let eof = Error::io("a.raw", "reading", ErrorKind::UnexpectedEof.into());
        assert!(eof
            .to_string()
            .ends_with("file is truncated (unexpected end of file)"));
        let leaf = Error::corrupt("s.przs", Some(3), None, "leaf 3 is\ncorrupted");
        assert_eq!(leaf.to_string(), "s.przs: leaf 3 is corrupted");
        assert!(matches!(leaf, Error::CorruptStore { leaf: Some(3), .. }));
        let big = Error::too_large("v.nii", 1 << 40, "a slab needs 1 TiB");
        assert!(matches!(big, Error::TooLarge { bytes, .. } if bytes == 1 << 40));
        let moved = Error::header("s.przs", "version", "bad").with_path("out.przs");
        assert_eq!(moved.path(), Path::new("out.przs"));
        assert!(matches!(moved, Error::BadHeader { ref field, .. } if field == "version"));
    }
}
