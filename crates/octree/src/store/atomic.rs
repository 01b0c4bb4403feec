//! An output file that appears complete or not at all: written to a temp file beside the
//! target, fsynced, renamed into place, and removed if anything fails before that.

use crate::{Error, Result};
use std::fs::{self, File, OpenOptions};
use std::path::{Path, PathBuf};

/// A temp file `.NAME.tmp-PID` in the target's directory that becomes `NAME` on [`commit`].
/// Dropped without a commit, it deletes the temp file.
///
/// [`commit`]: AtomicOutput::commit
pub struct AtomicOutput {
    path: PathBuf,
    tmp: PathBuf,
    dir: PathBuf,
    file: Option<File>,
}

impl AtomicOutput {
    /// Creates the temp file for `path`; errors name `path`.
    pub fn create(path: &Path) -> Result<AtomicOutput> {
        let name = path
            .file_name()
            .ok_or_else(|| Error::new(path, "output path has no file name"))?;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if path.is_dir() {
            return Err(Error::new(path, "output is a directory"));
        }
        let tmp = dir.join(format!(
            ".{}.tmp-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(|e| Error::io(path, "creating output", e))?;
        Ok(AtomicOutput {
            path: path.to_path_buf(),
            tmp,
            dir,
            file: Some(file),
        })
    }

    /// The open temp file.
    pub fn file(&self) -> &File {
        self.file.as_ref().expect("file is open until commit")
    }

    /// Flushes the temp file to disk, renames it to the final path and syncs the directory.
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("file is open until commit");
        file.sync_all()
            .map_err(|e| Error::io(&self.path, "syncing output", e))?;
        drop(file);
        fs::rename(&self.tmp, &self.path)
            .map_err(|e| Error::io(&self.path, "renaming output into place", e))?;
        // The rename is done: from here on the temp name no longer exists.
        self.tmp = PathBuf::new();
        File::open(&self.dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| Error::io(&self.path, "syncing output directory", e))
    }
}

impl Drop for AtomicOutput {
    fn drop(&mut self) {
        if !self.tmp.as_os_str().is_empty() {
            self.file = None;
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn dropped_output_leaves_nothing_and_commit_renames() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        {
            let out = AtomicOutput::create(&target).unwrap();
            out.file().write_all(b"partial").unwrap();
            assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        }
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
        let out = AtomicOutput::create(&target).unwrap();
        out.file().write_all(b"whole").unwrap();
        out.commit().unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn missing_directory_names_the_output() {
        let err = AtomicOutput::create(Path::new("/nonexistent-dir-przsweep/x.store"))
            .err()
            .unwrap();
        assert!(err
            .to_string()
            .starts_with("/nonexistent-dir-przsweep/x.store: creating output"));
    }
}
