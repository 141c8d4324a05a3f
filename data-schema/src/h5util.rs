//! Thin, validating wrappers over `hdf5` (the `hdf5-metno` crate).
//!
//! Every read names the file and dataset in its error and checks shape and
//! finiteness, so higher layers never see a half-valid array.
use crate::error::SchemaError;
use hdf5::types::VarLenUnicode;
use hdf5::{Dataset, File, Group, H5Type, Location};
use std::path::Path;

/// Bytes of the user block every file written here starts with (the HDF5
/// superblock follows it; HDF5 readers such as h5py and ParaView skip it):
/// it holds the seal [`open`] checks before the HDF5 library reads a byte.
pub const USERBLOCK: u64 = 512;

/// The seal's mark at the start of the user block, followed by the length
/// (u64, little-endian) and the CRC-32 (u32, little-endian) of everything
/// after the user block.
const SEAL_MAGIC: &[u8; 8] = b"AGGLOCRC";

/// Create (truncate) an HDF5 file whose bytes depend only on its content:
/// no object modification times are recorded, so the same content always
/// gives the same file (reproducible outputs, comparable by checksum). It
/// has a [`USERBLOCK`] for the seal that [`seal`] writes once it is closed.
pub fn create_file(path: &Path) -> hdf5::Result<File> {
    File::with_options().with_fcpl(|p| p.obj_track_times(false).userblock(USERBLOCK)).create(path)
}

/// Length and CRC-32 of a file's bytes after the user block.
fn content_crc(file: &mut std::fs::File) -> std::io::Result<(u64, u32)> {
    use std::io::{Read, Seek, SeekFrom};
    file.seek(SeekFrom::Start(USERBLOCK))?;
    let mut h = crc32fast::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut len = 0u64;
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        len += n as u64;
    }
    Ok((len, h.finalize()))
}

/// Seal a closed file made by [`create_file`]: write the length and CRC-32
/// of its content into its user block, so that [`open`] refuses a damaged
/// copy (a flipped byte, a truncation) with an error naming the file
/// instead of handing it to the HDF5 library, which can crash on damaged
/// metadata (seen: a segmentation fault in `H5HG_read` on a flipped byte
/// of a variable-length string's heap address).
pub fn seal(path: &Path) -> std::io::Result<()> {
    use std::io::{Seek, SeekFrom, Write};
    let mut f = std::fs::OpenOptions::new().read(true).write(true).open(path)?;
    let (len, crc) = content_crc(&mut f)?;
    let mut head = Vec::with_capacity(20);
    head.extend_from_slice(SEAL_MAGIC);
    head.extend_from_slice(&len.to_le_bytes());
    head.extend_from_slice(&crc.to_le_bytes());
    f.seek(SeekFrom::Start(0))?;
    f.write_all(&head)
}

/// Seal the closed temporary `tmp` ([`seal`]) and rename it to `target`
/// ([`crate::atomic::commit_atomic`]): how every HDF5 file is finished here.
pub fn commit_sealed(tmp: &Path, target: &Path) -> Result<(), SchemaError> {
    seal(tmp).map_err(|e| SchemaError::new(target, "/", format!("cannot seal {} ({e})", tmp.display())))?;
    crate::atomic::commit_atomic(tmp, target).map_err(|e| SchemaError::new(target, "/", format!("cannot rename from {} ({e})", tmp.display())))
}

/// The HDF5 format signature, at the start of the superblock.
const HDF5_SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// Check a file's seal ([`seal`]): Ok(true) for a sealed file whose content
/// matches its seal, Ok(false) for a file without a seal (written by
/// another tool, or by agglo before seals: its HDF5 superblock is at byte
/// 0). A file laid out as agglo writes them (the superblock after a
/// [`USERBLOCK`]) but without a valid seal mark is refused: its seal is
/// damaged, and its content cannot be trusted.
fn check_seal(path: &Path) -> Result<bool, SchemaError> {
    use std::io::{Read, Seek, SeekFrom};
    let io = |e: std::io::Error| SchemaError::new(path, "/", format!("cannot read ({e})"));
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut head = [0u8; 20];
    if f.read_exact(&mut head).is_err() {
        return Err(SchemaError::new(path, "/", format!("not a readable HDF5 file ({} bytes)", f.metadata().map(|m| m.len()).unwrap_or(0))));
    }
    if &head[..8] != SEAL_MAGIC {
        let mut sig = [0u8; 8];
        let agglo_layout = &head[..8] != HDF5_SIGNATURE && f.seek(SeekFrom::Start(USERBLOCK)).is_ok() && f.read_exact(&mut sig).is_ok() && &sig == HDF5_SIGNATURE;
        if agglo_layout {
            return Err(SchemaError::new(path, "/", format!("damaged file: its HDF5 content starts after a {USERBLOCK}-byte user block, as agglo writes it, but the seal at its start is damaged")));
        }
        return Ok(false);
    }
    let want_len = u64::from_le_bytes(head[8..16].try_into().expect("8 bytes"));
    let want_crc = u32::from_le_bytes(head[16..20].try_into().expect("4 bytes"));
    let (len, crc) = content_crc(&mut f).map_err(io)?;
    if len != want_len {
        return Err(SchemaError::new(path, "/", format!("damaged file: {} bytes after the user block, written with {want_len} (truncated or extended)", len)));
    }
    if crc != want_crc {
        return Err(SchemaError::new(path, "/", format!("damaged file: the CRC-32 of its content is {crc:08x}, written with {want_crc:08x}")));
    }
    Ok(true)
}

/// Read `path` with `read` so that no damage to it can crash the process.
///
/// A sealed file ([`seal`]) whose content matches its seal is read at once:
/// its bytes are the ones agglo wrote. A file without a seal (another
/// tool's, or an earlier build's) may carry damage the HDF5 library does not
/// survive (segmentation faults on damaged metadata are known), so `read`
/// first runs in a forked child process; if the child is killed by a
/// signal, the file is refused with that reason and the library is never
/// trusted with it here. Otherwise `read` runs again in this process on the
/// same bytes, which gives the child's result (the library is
/// deterministic), now with its data or its error message.
pub fn read_guarded<T>(path: &Path, read: impl Fn(&Path) -> Result<T, SchemaError>) -> Result<T, SchemaError> {
    if !path.exists() {
        return Err(SchemaError::new(path, "/", "file does not exist"));
    }
    if !check_seal(path)? {
        probe_in_child(path, || read(path).is_ok())?;
    }
    read(path)
}

/// How long a child reading a file of `bytes` may take before it is
/// stopped (damaged metadata can send the library into an endless loop):
/// 10 s plus 1 s per 10 MB, far beyond what reading takes on a local disk.
fn probe_timeout(bytes: u64) -> std::time::Duration {
    std::time::Duration::from_secs(10 + bytes / 10_000_000)
}

/// Run `read` in a forked child process and report whether the child was
/// killed by a signal (or hung); its own result does not matter here.
///
/// The fork happens while holding the HDF5 library's lock, so no other
/// thread is inside the library at that moment and the child, which has
/// only the forking thread, can take the (re-entrant) lock again. The child
/// only reads and leaves with `_exit`.
fn probe_in_child(path: &Path, read: impl FnOnce() -> bool) -> Result<(), SchemaError> {
    let timeout = probe_timeout(std::fs::metadata(path).map(|m| m.len()).unwrap_or(0));
    hdf5::sync::sync(|| {
        // SAFETY: fork(2); the child runs `read` (HDF5 reads under the lock
        // this thread holds, and allocation, which glibc keeps fork-safe)
        // and leaves by _exit without unwinding into the parent's state.
        let pid = unsafe { libc::fork() };
        if pid < 0 {
            return Err(SchemaError::new(path, "/", format!("cannot check the file in a child process (fork: {})", std::io::Error::last_os_error())));
        }
        if pid == 0 {
            let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(read)).unwrap_or(false);
            // SAFETY: ends the child at once.
            unsafe { libc::_exit(if ok { 0 } else { 1 }) }
        }
        let start = std::time::Instant::now();
        let mut status = 0;
        loop {
            // SAFETY: waits for the child forked above.
            let r = unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
            if r == pid {
                break;
            }
            if r < 0 {
                return Err(SchemaError::new(path, "/", format!("cannot check the file in a child process (waitpid: {})", std::io::Error::last_os_error())));
            }
            if start.elapsed() > timeout {
                // SAFETY: stops and reaps the child forked above.
                unsafe {
                    libc::kill(pid, libc::SIGKILL);
                    libc::waitpid(pid, &mut status, 0);
                }
                return Err(SchemaError::new(path, "/", format!("damaged file: reading it did not finish within {} s (in a child process that checks files without an agglo seal)", timeout.as_secs())));
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        if libc::WIFSIGNALED(status) {
            return Err(SchemaError::new(path, "/", format!("damaged file: the HDF5 library crashed reading it (signal {}, in a child process that checks files without an agglo seal)", libc::WTERMSIG(status))));
        }
        Ok(())
    })
}

/// Create a group without time tracking (see [`create_file`]).
pub fn create_group(parent: &Group, name: &str) -> hdf5::Result<Group> {
    parent.create_group_builder().obj_track_times(false).create(name)
}

/// Open an HDF5 file for reading, after checking its seal ([`seal`]).
/// Readers run inside [`read_guarded`], which protects them from files
/// without a seal.
pub fn open(path: &Path) -> Result<File, SchemaError> {
    if !path.exists() {
        return Err(SchemaError::new(path, "/", "file does not exist"));
    }
    check_seal(path)?;
    File::open(path).map_err(|e| SchemaError::new(path, "/", format!("not a readable HDF5 file ({e})")))
}

fn dataset(file: &File, path: &Path, name: &str) -> Result<Dataset, SchemaError> {
    if !link_exists(file, name) {
        return Err(SchemaError::new(path, name, "missing dataset"));
    }
    file.dataset(name).map_err(|e| SchemaError::new(path, name, format!("cannot open dataset ({e})")))
}

/// Whether `name` (an absolute path such as `/particles/radius`) exists,
/// checking each parent group first (HDF5 errors on missing parents).
pub fn link_exists(file: &File, name: &str) -> bool {
    let mut prefix = String::new();
    for part in name.trim_start_matches('/').split('/') {
        let parent = if prefix.is_empty() { "/".to_string() } else { prefix.clone() };
        let Ok(g) = file.group(&parent) else { return false };
        if !g.link_exists(part) {
            return false;
        }
        prefix = format!("{prefix}/{part}");
    }
    true
}

/// Read an `n × C` dataset into rows, checking the shape (`n = None` accepts
/// any row count).
pub fn read_rows<T: H5Type + Copy + Default, const C: usize>(
    file: &File,
    path: &Path,
    name: &str,
    n: Option<usize>,
) -> Result<Vec<[T; C]>, SchemaError> {
    let ds = dataset(file, path, name)?;
    let shape = ds.shape();
    let rows_ok = shape.len() == 2 && shape[1] == C && n.map_or(true, |n| shape[0] == n);
    // An empty contact list may be stored as shape (0, C).
    if !rows_ok {
        let want = match n {
            Some(n) => format!("({n}, {C})"),
            None => format!("(n, {C})"),
        };
        return Err(SchemaError::new(path, name, format!("wrong shape: expected {want}, found {shape:?}")));
    }
    check_storage::<T>(&ds, path, name)?;
    let raw: Vec<T> = ds.read_raw().map_err(|e| SchemaError::new(path, name, format!("cannot read ({e})")))?;
    Ok(raw
        .chunks_exact(C)
        .map(|c| {
            let mut row = [T::default(); C];
            row.copy_from_slice(c);
            row
        })
        .collect())
}

/// Read a 1-D dataset of length `n` (`None`: any length).
pub fn read_vec<T: H5Type + Copy>(file: &File, path: &Path, name: &str, n: Option<usize>) -> Result<Vec<T>, SchemaError> {
    let ds = dataset(file, path, name)?;
    let shape = ds.shape();
    if shape.len() != 1 || n.map_or(false, |n| shape[0] != n) {
        let want = n.map_or("(n,)".to_string(), |n| format!("({n},)"));
        return Err(SchemaError::new(path, name, format!("wrong shape: expected {want}, found {shape:?}")));
    }
    check_storage::<T>(&ds, path, name)?;
    ds.read_raw().map_err(|e| SchemaError::new(path, name, format!("cannot read ({e})")))
}

/// A dataset's shape must fit the bytes stored for it (agglo writes
/// uncompressed datasets): a damaged dimension would otherwise make the
/// read allocate whatever it claims (issue #20).
pub(crate) fn check_storage<T>(ds: &Dataset, path: &Path, name: &str) -> Result<(), SchemaError> {
    let shape = ds.shape();
    let need = shape.iter().try_fold(std::mem::size_of::<T>() as u64, |acc, &d| acc.checked_mul(d as u64));
    let stored = ds.storage_size();
    match need {
        Some(need) if need <= stored => Ok(()),
        _ => Err(SchemaError::new(path, name, format!("damaged: shape {shape:?} needs more than the {stored} bytes stored for it"))),
    }
}

/// Reject NaN or infinite entries, naming the first bad row.
pub fn check_finite<const C: usize>(path: &Path, name: &str, rows: &[[f64; C]]) -> Result<(), SchemaError> {
    if let Some((i, row)) = rows.iter().enumerate().find(|(_, r)| r.iter().any(|v| !v.is_finite())) {
        return Err(SchemaError::new(path, name, format!("row {i} is not finite: {row:?} (NaN/inf)")));
    }
    Ok(())
}

/// Largest chunk of a checksummed dataset, in bytes.
const CHUNK_BYTES: usize = 8 << 20;

/// Write a dataset with HDF5's Fletcher-32 checksum filter, so that the
/// library itself detects a damaged chunk when any tool reads it (h5py,
/// ParaView). Chunks are whole slices along the first axis, at most
/// [`CHUNK_BYTES`]; an empty dataset (nothing to protect, and chunks must
/// not be empty) is written contiguous.
pub fn write_checked<T: H5Type, D: ndarray::Dimension>(g: &Group, name: &str, arr: ndarray::ArrayView<T, D>) -> hdf5::Result<Dataset> {
    let shape = arr.shape().to_vec();
    if shape.iter().any(|&n| n == 0) {
        return g.new_dataset_builder().with_data(arr).create(name);
    }
    let slice: usize = shape[1..].iter().product::<usize>() * std::mem::size_of::<T>();
    let mut chunk = shape.clone();
    chunk[0] = shape[0].min((CHUNK_BYTES / slice.max(1)).max(1));
    g.new_dataset_builder().with_data(arr).chunk(chunk).fletcher32().create(name)
}

/// Write an `n × C` dataset (checksummed, [`write_checked`]).
pub fn write_rows<T: H5Type + Copy, const C: usize>(g: &Group, name: &str, rows: &[[T; C]]) -> hdf5::Result<Dataset> {
    let flat: Vec<T> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    let arr = ndarray::Array2::from_shape_vec((rows.len(), C), flat).expect("shape matches by construction");
    write_checked(g, name, arr.view())
}

/// Write a 1-D dataset (checksummed, [`write_checked`]).
pub fn write_vec<T: H5Type + Copy>(g: &Group, name: &str, v: &[T]) -> hdf5::Result<Dataset> {
    write_checked(g, name, ndarray::ArrayView1::from(v))
}

/// Write a scalar f64 attribute.
pub fn write_attr_f64(loc: &Location, name: &str, v: f64) -> hdf5::Result<()> {
    loc.new_attr::<f64>().create(name)?.write_scalar(&v)
}

/// Write a scalar u32 attribute.
pub fn write_attr_u32(loc: &Location, name: &str, v: u32) -> hdf5::Result<()> {
    loc.new_attr::<u32>().create(name)?.write_scalar(&v)
}

/// Write a UTF-8 string attribute.
pub fn write_attr_str(loc: &Location, name: &str, v: &str) -> hdf5::Result<()> {
    let s: VarLenUnicode = v.parse().map_err(|e| hdf5::Error::from(format!("{e:?}").as_str()))?;
    loc.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&s)
}

fn attr(loc: &Location, path: &Path, at: &str, name: &str) -> Result<hdf5::Attribute, SchemaError> {
    // Opened by name, not found by listing the names: HDF5's attribute
    // iteration crashes on some damaged attribute tables (issue #20).
    loc.attr(name).map_err(|e| {
        let e = e.to_string();
        if e.contains("can't locate attribute") || e.contains("not found") || e.contains("doesn't exist") {
            SchemaError::new(path, format!("{at}@{name}"), "missing attribute")
        } else {
            SchemaError::new(path, format!("{at}@{name}"), format!("cannot open attribute ({e})"))
        }
    })
}

/// Check the root `@schema` and `@schema_version` attributes of a file.
pub fn check_schema(f: &File, path: &Path, schema: &str, version: u32) -> Result<(), SchemaError> {
    check_schema_versions(f, path, schema, version..=version).map(|_| ())
}

/// Check `@schema` and accept any `@schema_version` in `versions`; returns
/// the version found (for readers of several versions).
pub fn check_schema_versions(f: &File, path: &Path, schema: &str, versions: std::ops::RangeInclusive<u32>) -> Result<u32, SchemaError> {
    let found = read_attr_str(f, path, "/", "schema")?;
    if found != schema {
        return Err(SchemaError::new(path, "/@schema", format!("expected \"{schema}\", found \"{found}\"")));
    }
    let v = read_attr_u32(f, path, "/", "schema_version")?;
    if !versions.contains(&v) {
        let reads = if versions.start() == versions.end() { format!("version {}", versions.start()) } else { format!("versions {} to {}", versions.start(), versions.end()) };
        return Err(SchemaError::new(path, "/@schema_version", format!("unknown schema version {v}: this build reads {reads}")));
    }
    Ok(v)
}

/// Write the root `@schema` and `@schema_version` attributes.
pub fn write_schema(f: &File, path: &Path, schema: &str, version: u32) -> Result<(), SchemaError> {
    write_attr_str(f, "schema", schema).map_err(|e| SchemaError::new(path, "/@schema", format!("cannot write ({e})")))?;
    write_attr_u32(f, "schema_version", version).map_err(|e| SchemaError::new(path, "/@schema_version", format!("cannot write ({e})")))
}

/// Read a scalar f64 attribute `name` of the object at `at` (for messages).
pub fn read_attr_f64(loc: &Location, path: &Path, at: &str, name: &str) -> Result<f64, SchemaError> {
    attr(loc, path, at, name)?
        .read_scalar::<f64>()
        .map_err(|e| SchemaError::new(path, format!("{at}@{name}"), format!("expected a scalar float ({e})")))
}

/// Read a scalar u32 attribute.
pub fn read_attr_u32(loc: &Location, path: &Path, at: &str, name: &str) -> Result<u32, SchemaError> {
    attr(loc, path, at, name)?
        .read_scalar::<u32>()
        .map_err(|e| SchemaError::new(path, format!("{at}@{name}"), format!("expected a scalar integer ({e})")))
}

/// Read a string attribute.
pub fn read_attr_str(loc: &Location, path: &Path, at: &str, name: &str) -> Result<String, SchemaError> {
    attr(loc, path, at, name)?
        .read_scalar::<VarLenUnicode>()
        .map_err(|e| SchemaError::new(path, format!("{at}@{name}"), format!("expected a string ({e})")))
        // The bytes as stored: a damaged file can hold invalid UTF-8, which
        // `VarLenUnicode::as_str` would pass on unchecked.
        .and_then(|s| String::from_utf8(s.as_bytes().to_vec()).map_err(|_| SchemaError::new(path, format!("{at}@{name}"), "expected a UTF-8 string, found invalid bytes")))
}
