//! The one way przsweep writes a file (a store, a raw volume, an image, `--stats`): an output
//! that appears complete or not at all, written to a temp file beside the target, fsynced,
//! renamed into place with the directory fsynced after, and removed if anything fails before
//! that (or on SIGINT/SIGTERM, see [`crate::cleanup`]).
//!
//! Temp names are `.PREFIX.przsweep-tmp-PID-RANDOM[.EXT]`: `PREFIX` is the target's name cut
//! to [`NAME_PREFIX_MAX`] bytes, so any legal target name (up to 255 bytes) gives a legal temp
//! name; `EXT` keeps the target's extension for writers that choose a format by it. A temp
//! name starts with a dot and carries the mark, so it is never the name a command was given
//! until it is renamed. A target that exists and is not a regular file (a device, FIFO or socket) is never replaced.

use crate::cleanup;
use crate::{Error, Result};
use std::ffi::OsStr;
use std::fs::{self, File, OpenOptions};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

/// The mark every temp name carries after the target's name prefix.
pub const TEMP_MARK: &str = ".przsweep-tmp-";
/// Longest part of the target's name copied into its temp name, in bytes.
pub const NAME_PREFIX_MAX: usize = 120;
/// Longest extension kept on a temp name, in bytes.
const EXT_MAX: usize = 16;

/// A temp file in the target's directory that becomes the target on [`commit`].
/// Dropped without a commit, it deletes the temp file.
///
/// [`commit`]: AtomicOutput::commit
pub struct AtomicOutput {
    path: PathBuf,
    tmp: PathBuf,
    dir: PathBuf,
    file: Option<File>,
    slots: Vec<usize>,
}

/// The directory an output goes into (`.` for a bare name).
fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The `.PREFIX.przsweep-tmp-` start of every temp name of `path`'s target.
fn temp_stem(name: &OsStr) -> Vec<u8> {
    let bytes = name.as_bytes();
    let prefix = &bytes[..bytes.len().min(NAME_PREFIX_MAX)];
    let mut stem = Vec::with_capacity(prefix.len() + TEMP_MARK.len() + 1);
    stem.push(b'.');
    stem.extend_from_slice(prefix);
    stem.extend_from_slice(TEMP_MARK.as_bytes());
    stem
}

/// A random 32-bit value (from the standard library's per-process random hash keys).
fn random_u32() -> u32 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    h.finish() as u32
}

/// Refuses a target that exists and is not a regular file (following a symlink), or that
/// is a directory; errors name `path`.
pub fn check_target(path: &Path) -> Result<()> {
    if path.file_name().is_none() {
        return Err(Error::new(path, "output path has no file name"));
    }
    match fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(Error::new(path, "output is a directory")),
        Ok(m) if !m.is_file() => Err(Error::new(
            path,
            "output exists and is not a regular file (a device, FIFO or socket): \
             refusing to replace it",
        )),
        _ => Ok(()),
    }
}

/// A fresh temp path for `path` (bounded length, recognisable, keeping the extension).
pub fn temp_path(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::new(path, "output path has no file name"))?;
    let mut tmp = temp_stem(name);
    tmp.extend_from_slice(format!("{}-{:08x}", std::process::id(), random_u32()).as_bytes());
    if let Some(ext) = path.extension().filter(|e| e.len() <= EXT_MAX) {
        tmp.push(b'.');
        tmp.extend_from_slice(ext.as_bytes());
    }
    Ok(dir_of(path).join(OsStr::from_bytes(&tmp)))
}

impl AtomicOutput {
    /// Creates the temp file for `path` (registered for removal on a fatal signal); errors
    /// name `path`.
    pub fn create(path: &Path) -> Result<AtomicOutput> {
        check_target(path)?;
        let tmp = temp_path(path)?;
        let slots = cleanup::register_temp(&tmp).into_iter().collect();
        let mut out = AtomicOutput {
            path: path.to_path_buf(),
            tmp,
            dir: dir_of(path),
            file: None,
            slots,
        };
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&out.tmp)
            .map_err(|e| Error::io(path, "creating output", e))?;
        out.file = Some(file);
        Ok(out)
    }

    /// The temp file's path.
    pub fn temp(&self) -> &Path {
        &self.tmp
    }

    /// The target's path.
    pub fn target(&self) -> &Path {
        &self.path
    }

    /// The open temp file; panics after [`finish`](Self::finish).
    pub fn file(&self) -> &File {
        self.file
            .as_ref()
            .expect("file is open until finish or commit")
    }

    /// Flushes the temp file to disk and closes it, for an output written long before it is
    /// committed (an orbit's frames need not keep a file open each); a no-op the second time.
    pub fn finish(&mut self) -> Result<()> {
        if let Some(file) = self.file.take() {
            file.sync_all()
                .map_err(|e| Error::io(&self.path, "syncing output", e))?;
        }
        Ok(())
    }

    /// Renames the (synced) temp file onto the target; from then on nothing is removed.
    fn rename(&mut self) -> Result<()> {
        // The target may have become a device or FIFO since the output was created.
        check_target(&self.path)?;
        fs::rename(&self.tmp, &self.path)
            .map_err(|e| Error::io(&self.path, "renaming output into place", e))?;
        self.tmp = PathBuf::new();
        for slot in self.slots.drain(..) {
            cleanup::unregister_temp(slot);
        }
        Ok(())
    }

    /// Flushes the temp file to disk, renames it to the final path and syncs the directory.
    pub fn commit(self) -> Result<()> {
        commit_all(vec![self])
    }
}

/// Commits outputs together: every one is synced before the first is renamed, so a failure
/// to write any of them leaves none in place (a rename failing after an earlier one succeeded,
/// rare in one directory, is the one case that can leave some committed).
pub fn commit_all(mut outputs: Vec<AtomicOutput>) -> Result<()> {
    for out in &mut outputs {
        out.finish()?;
    }
    for out in &mut outputs {
        out.rename()?;
    }
    for out in &outputs {
        File::open(&out.dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| Error::io(&out.path, "syncing output directory", e))?;
    }
    Ok(())
}

impl Drop for AtomicOutput {
    fn drop(&mut self) {
        if !self.tmp.as_os_str().is_empty() {
            self.file = None;
            let _ = fs::remove_file(&self.tmp);
        }
        for slot in self.slots.drain(..) {
            cleanup::unregister_temp(slot);
        }
    }
}

/// Removes temp files of `path`'s target left by processes that no longer run (killed with
/// SIGKILL, or by a crash); returns how many were removed. Temp files of live processes,
/// and every other file, are left alone.
pub fn remove_stale_temps(path: &Path) -> usize {
    let Some(name) = path.file_name() else {
        return 0;
    };
    let stem = temp_stem(name);
    let Ok(entries) = fs::read_dir(dir_of(path)) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(rest) = file_name.as_bytes().strip_prefix(stem.as_slice()) else {
            continue;
        };
        let digits: Vec<u8> = rest
            .iter()
            .copied()
            .take_while(u8::is_ascii_digit)
            .collect();
        let Some(pid) = std::str::from_utf8(&digits)
            .ok()
            .and_then(|d| d.parse::<i32>().ok())
            .filter(|&p| p > 0)
        else {
            continue;
        };
        if rest.get(digits.len()) != Some(&b'-') || process_is_alive(pid) {
            continue;
        }
        if entry.file_type().is_ok_and(|t| t.is_file()) && fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// True unless `kill(pid, 0)` says no such process.
fn process_is_alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks whether the process exists; nothing is sent.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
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
    fn a_finished_output_is_renamed_only_on_commit() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("frame.png");
        let mut out = AtomicOutput::create(&target).unwrap();
        out.file().write_all(b"frame").unwrap();
        out.finish().unwrap();
        out.finish().unwrap();
        assert!(!target.exists());
        commit_all(vec![out]).unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"frame");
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

    #[test]
    fn temp_names_are_bounded_recognisable_and_keep_the_extension() {
        let long = format!("{}.png", "n".repeat(251));
        let tmp = temp_path(Path::new(&long)).unwrap();
        let name = tmp.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.len() <= 255, "{}", name.len());
        assert!(name.starts_with(&format!(".{}", "n".repeat(NAME_PREFIX_MAX))));
        assert!(name.contains(TEMP_MARK) && name.ends_with(".png"), "{name}");
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join(&long);
        let out = AtomicOutput::create(&target).unwrap();
        out.file().write_all(b"x").unwrap();
        out.commit().unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"x");
    }

    #[test]
    fn stale_temps_of_dead_processes_go_and_others_stay() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("v.przs");
        // A pid above the kernel's maximum (2^22) never runs.
        let dead = dir
            .path()
            .join(format!(".v.przs{TEMP_MARK}99999999-0000abcd"));
        let live = dir
            .path()
            .join(format!(".v.przs{TEMP_MARK}{}-0000abcd", std::process::id()));
        let other = dir
            .path()
            .join(format!(".w.przs{TEMP_MARK}99999999-0000abcd"));
        for p in [&dead, &live, &other] {
            fs::write(p, b"t").unwrap();
        }
        assert_eq!(remove_stale_temps(&target), 1);
        assert!(!dead.exists() && live.exists() && other.exists());
    }

    #[test]
    fn a_fifo_target_is_never_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("f.przs");
        let c = std::ffi::CString::new(fifo.as_os_str().as_bytes()).unwrap();
        // SAFETY: mkfifo reads a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let err = AtomicOutput::create(&fifo).err().unwrap();
        assert!(err.message().contains("not a regular file"), "{err}");
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    use std::os::unix::fs::FileTypeExt;
}
