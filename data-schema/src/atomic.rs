//! Atomic writes: write to a temporary name beside the target, then rename.
//!
//! A crash or Ctrl-C while writing leaves the previous file (for example the
//! last good checkpoint) untouched; only a complete file ever carries the
//! final name.
use std::path::{Path, PathBuf};

/// The temporary name a file is written under before [`commit_atomic`]:
/// `<name>.tmp-<pid>` in the same directory (so the rename stays on one
/// file system).
pub fn atomic_path(target: &Path) -> PathBuf {
    let mut name = target.file_name().map(|s| s.to_os_string()).unwrap_or_default();
    name.push(format!(".tmp-{}", std::process::id()));
    target.with_file_name(name)
}

/// Remove the temporaries ([`atomic_path`] names) of other processes in
/// `dir` (not its subfolders): the remains of writes cut off by a crash or
/// an immediate stop. Only for a folder this process holds
/// (`run_control::lock::FolderLock`). Returns what was removed.
pub fn remove_stale_temporaries(dir: &Path) -> Vec<PathBuf> {
    let mine = format!(".tmp-{}", std::process::id());
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        let stale = name.rsplit_once(".tmp-").is_some_and(|(stem, pid)| !stem.is_empty() && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())) && !name.ends_with(&mine);
        if stale && p.is_file() && std::fs::remove_file(&p).is_ok() {
            removed.push(p);
        }
    }
    removed.sort();
    removed
}

/// Move the finished temporary file onto its final name.
pub fn commit_atomic(tmp: &Path, target: &Path) -> std::io::Result<()> {
    std::fs::rename(tmp, target)
}

/// Write a text file atomically.
pub fn write_text_atomic(target: &Path, text: &str) -> std::io::Result<()> {
    let tmp = atomic_path(target);
    std::fs::write(&tmp, text)?;
    commit_atomic(&tmp, target)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_temporaries_of_other_processes_are_removed_and_nothing_else() {
        let d = std::env::temp_dir().join(format!("agglo-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("sub")).unwrap();
        let mine = atomic_path(&d.join("run.h5"));
        for f in ["checkpoint.h5.tmp-4000001", "run.h5", "notes.tmp-x", "sub/checkpoint.h5.tmp-4000002", ".tmp-12"] {
            std::fs::write(d.join(f), b"x").unwrap();
        }
        std::fs::write(&mine, b"x").unwrap();
        assert_eq!(remove_stale_temporaries(&d), vec![d.join("checkpoint.h5.tmp-4000001")]);
        for f in ["run.h5", "notes.tmp-x", "sub/checkpoint.h5.tmp-4000002", ".tmp-12"] {
            assert!(d.join(f).exists(), "{f} removed");
        }
        assert!(mine.exists(), "this process's own temporary removed");
        assert!(remove_stale_temporaries(&d).is_empty());
    }
}
