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
