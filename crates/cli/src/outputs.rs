//! Checks on a command's outputs before any work: each goes into an existing directory, is
//! not a device or FIFO, and is neither one of the command's inputs nor another output.

use przsweep_octree::store::check_target;
use przsweep_octree::{Error, Result};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The absolute, symlink-resolved form of `path` as far as it exists: the parent directory
/// canonicalized, the file name kept (the file itself may not exist yet).
fn normalized(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let name = path.file_name()?;
    let parent = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(parent.canonicalize().ok()?.join(name))
}

/// True when `a` and `b` are the same file: the same device and inode when both exist (hard
/// links and symlinks included), else the same normalized path.
pub fn same_file(a: &Path, b: &Path) -> bool {
    if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
        return ma.dev() == mb.dev() && ma.ino() == mb.ino();
    }
    match (normalized(a), normalized(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// Refuses, before anything is read or written: an output whose directory does not exist, an
/// output that exists and is not a regular file, an output that is one of `inputs`, and two
/// outputs that are the same file. Outputs are `(flag, path)`, the flag naming it in messages.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[PathBuf]) -> Result<()> {
    for (n, &(flag, out)) in outputs.iter().enumerate() {
        check_target(out)?;
        let dir = match out.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        match std::fs::metadata(dir) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => {
                return Err(Error::new(
                    out,
                    format!("{flag}: {} is not a directory", dir.display()),
                ))
            }
            Err(_) => {
                return Err(Error::new(
                    out,
                    format!("{flag}: directory {} does not exist", dir.display()),
                ))
            }
        }
        if let Some(input) = inputs.iter().find(|i| same_file(out, i)) {
            return Err(Error::new(
                out,
                format!(
                    "{flag} is the same file as the input {}: refusing to overwrite it",
                    input.display()
                ),
            ));
        }
        if let Some(&(other, _)) = outputs[..n].iter().find(|(_, o)| same_file(out, o)) {
            return Err(Error::new(
                out,
                format!("{flag} and {other} are the same file"),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_file_sees_links_and_spellings() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.raw");
        std::fs::write(&a, b"x").unwrap();
        let link = dir.path().join("l.raw");
        std::os::unix::fs::symlink(&a, &link).unwrap();
        let hard = dir.path().join("h.raw");
        std::fs::hard_link(&a, &hard).unwrap();
        let dotted = dir.path().join(".").join("a.raw");
        for p in [&link, &hard, &dotted] {
            assert!(same_file(&a, p), "{}", p.display());
        }
        let new1 = dir.path().join("new.json");
        let new2 = dir.path().join(".").join("new.json");
        assert!(same_file(&new1, &new2));
        assert!(!same_file(&a, &new1));
    }

    #[test]
    fn outputs_over_inputs_or_each_other_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("v.raw");
        std::fs::write(&input, b"x").unwrap();
        let img = dir.path().join("i.png");
        let err = check_outputs(&[("--output", &input)], std::slice::from_ref(&input)).unwrap_err();
        assert!(err.message().contains("same file as the input"), "{err}");
        let err = check_outputs(&[("--output", &img), ("--stats", &img)], &[]).unwrap_err();
        assert!(err.message().contains("--stats and --output"), "{err}");
        let missing = dir.path().join("nowhere").join("s.json");
        let err = check_outputs(&[("--stats", &missing)], &[]).unwrap_err();
        assert!(err.message().contains("does not exist"), "{err}");
        assert!(check_outputs(&[("--output", &img)], &[input]).is_ok());
    }
}
