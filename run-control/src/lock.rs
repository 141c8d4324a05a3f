//! One process per output folder: a lock file `FOLDER/.agglo-lock` naming
//! its holder (pid, host, start time, what it runs), created exclusively.
//! A second process on the same folder is refused with the holder named; a
//! lock whose process is gone (same host, no such pid) is taken over with a
//! message. The lock goes when its holder drops it or exits normally; a
//! killed holder leaves a stale lock, which the next process takes over.
use std::io::Write;
use std::path::{Path, PathBuf};

/// Name of the lock file inside a locked folder.
pub const LOCK_FILE: &str = ".agglo-lock";

/// Who holds a lock.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Holder {
    pub pid: u32,
    pub host: String,
    /// Start time, `YYYY-MM-DD HH:MM UTC`.
    pub started: String,
    /// The command that holds it.
    pub what: String,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (pid {} on {}, started {})", self.what, self.pid, self.host, self.started)
    }
}

/// A held folder lock; released (the file removed) on drop.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    /// What happened on the way in (a stale lock taken over), for the log.
    pub note: Option<String>,
}

/// This machine's host name.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map(|s| s.trim().to_string()).ok().filter(|s| !s.is_empty()).or_else(|| std::env::var("HOSTNAME").ok()).unwrap_or_else(|| "unknown-host".into())
}

/// Whether a process of this host with `pid` exists.
fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// The process holding `dir` now, if any: a live holder on this host, or
/// any holder on another (which cannot be checked from here). A stale or
/// unreadable lock holds nothing.
pub fn holder(dir: &Path) -> Option<Holder> {
    let h: Holder = serde_json::from_str(&std::fs::read_to_string(dir.join(LOCK_FILE)).ok()?).ok()?;
    (h.host != host_name() || alive(h.pid)).then_some(h)
}

impl FolderLock {
    /// Lock `dir` (which must exist) for `what` (e.g. "shear-collide case B.7").
    /// Refused, naming the holder, while a live process holds it.
    pub fn acquire(dir: &Path, what: &str) -> Result<FolderLock, String> {
        let path = dir.join(LOCK_FILE);
        let me = Holder { pid: std::process::id(), host: host_name(), started: utc_now(), what: what.into() };
        let mut note = None;
        for _ in 0..3 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    let text = serde_json::to_string(&me).expect("a holder serialises") + "\n";
                    f.write_all(text.as_bytes()).and_then(|_| f.sync_all()).map_err(|e| format!("{}: cannot write the lock ({e})", path.display()))?;
                    // Holding the folder, any temporary of another process
                    // is the remains of a write that was cut off.
                    let stale = data_schema::atomic::remove_stale_temporaries(dir);
                    if !stale.is_empty() {
                        let names: Vec<String> = stale.iter().filter_map(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
                        let msg = format!("{}: removed {} unfinished temporary file(s) of an interrupted write: {}", dir.display(), names.len(), names.join(", "));
                        note = Some(match note {
                            Some(n) => format!("{n}; {msg}"),
                            None => msg,
                        });
                    }
                    return Ok(FolderLock { path, note });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    match serde_json::from_str::<Holder>(&text) {
                        Ok(h) if h.host != me.host => {
                            return Err(format!(
                                "{} is in use by {h}; on another host, so it cannot be checked from here: if that process is gone, delete {}",
                                dir.display(),
                                path.display()
                            ))
                        }
                        Ok(h) if h.pid != me.pid && alive(h.pid) => {
                            return Err(format!("{} is in use by {h}; wait for it, or stop it (its checkpoint lets the case resume)", dir.display()));
                        }
                        Ok(h) => note = Some(format!("{}: took over the lock of {h}, which is no longer running", dir.display())),
                        Err(_) => note = Some(format!("{}: took over an unreadable lock file (a holder killed while writing it)", dir.display())),
                    }
                    match std::fs::remove_file(&path) {
                        Ok(()) => {}
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                        Err(e) => return Err(format!("{}: cannot remove the stale lock ({e})", path.display())),
                    }
                }
                Err(e) => return Err(format!("{}: cannot create the lock ({e})", path.display())),
            }
        }
        Err(format!("{}: another process keeps taking the lock; try again", path.display()))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Only our own lock (a folder cleared and re-locked by someone else is theirs).
        if let Ok(h) = std::fs::read_to_string(&self.path).map_err(|_| ()).and_then(|t| serde_json::from_str::<Holder>(&t).map_err(|_| ())) {
            if h.pid == std::process::id() && h.host == host_name() {
                let _ = std::fs::remove_file(&self.path);
            }
        }
    }
}

/// The current UTC date and time as `YYYY-MM-DD HH:MM UTC` (civil date
/// from days since 1970-01-01, Hinnant's algorithm).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs() as i64).unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02} UTC", rem / 3600, (rem % 3600) / 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("agglo-lock-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_second_holder_is_refused_with_the_holder_named_and_the_lock_goes_on_drop() {
        let d = dir("held");
        // A live process of this host (a child that sleeps) holds it.
        let mut child = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        let h = Holder { pid: child.id(), host: host_name(), started: "2026-12-18 10:00 UTC".into(), what: "shear-collide case B.7".into() };
        std::fs::write(d.join(LOCK_FILE), serde_json::to_string(&h).unwrap()).unwrap();
        assert_eq!(holder(&d), Some(h.clone()));
        let e = FolderLock::acquire(&d, "test").unwrap_err();
        assert!(e.contains(&format!("pid {}", child.id())) && e.contains(&host_name()) && e.contains("2026-12-18 10:00 UTC") && e.contains("shear-collide case B.7"), "{e}");
        // Its process ends: the lock is stale and is taken over, with a message.
        child.kill().unwrap();
        child.wait().unwrap();
        assert_eq!(holder(&d), None, "a dead holder holds nothing");
        let l = FolderLock::acquire(&d, "test").unwrap();
        assert!(l.note.as_deref().unwrap().contains("no longer running"), "{:?}", l.note);
        assert_eq!(holder(&d).map(|h| h.pid), Some(std::process::id()));
        let now: Holder = serde_json::from_str(&std::fs::read_to_string(l.path()).unwrap()).unwrap();
        assert_eq!(now.pid, std::process::id());
        drop(l);
        assert!(!d.join(LOCK_FILE).exists(), "released on drop");
        // Free: no note. Another host: refused, with what to do.
        assert!(FolderLock::acquire(&d, "test").unwrap().note.is_none());
        let other = Holder { host: "some-other-node".into(), ..h };
        std::fs::write(d.join(LOCK_FILE), serde_json::to_string(&other).unwrap()).unwrap();
        let e = FolderLock::acquire(&d, "test").unwrap_err();
        assert!(e.contains("some-other-node") && e.contains("delete"), "{e}");
        // Garbage (a holder killed mid-write) is taken over.
        std::fs::write(d.join(LOCK_FILE), "{\"pid\": 1").unwrap();
        let l = FolderLock::acquire(&d, "test").unwrap();
        assert!(l.note.as_deref().unwrap().contains("unreadable"), "{:?}", l.note);
        drop(l);
        // A write of a process that was stopped at once left a temporary: removed on the way in.
        std::fs::write(d.join("checkpoint.h5.tmp-4000001"), b"half").unwrap();
        let l = FolderLock::acquire(&d, "test").unwrap();
        assert!(l.note.as_deref().unwrap().contains("removed 1 unfinished temporary file(s) of an interrupted write: checkpoint.h5.tmp-4000001"), "{:?}", l.note);
        assert!(!d.join("checkpoint.h5.tmp-4000001").exists());
    }
}
