//! Seeded mutations of every HDF5 reader's input: the shipped G1 file, a run
//! file and a checkpoint (both sealed, as agglo writes them), and an
//! agglomerate file as earlier builds wrote it (no seal, no checksums: read
//! through the child-process guard of `h5util::read_guarded`). The bar: no
//! signal (a crash fails this test's process), no panic, every refusal names
//! the file; for sealed files no damaged copy whose content differs is
//! accepted.
//!
//! `AGGLO_FUZZ_MUTATIONS` sets the mutations per file (default 200, what CI
//! runs; `make fuzz` runs 5,000).
use data_schema::{AgglomerateFile, Checkpoint, RunFile, SchemaError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn mutations() -> usize {
    std::env::var("AGGLO_FUZZ_MUTATIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(200)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-fuzz-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The kinds of damage.
const KINDS: [&str; 6] = ["flip", "overwrite", "truncate", "zero block", "swap blocks", "header"];

/// Mutation `k` of `bytes` (seeded by `k`): its kind and the damaged bytes.
/// - flip: 1–16 bytes XORed with a random non-zero value;
/// - overwrite: 1–16 bytes set to random values;
/// - truncate: cut at a random length;
/// - zero block: 1–4096 bytes from a random offset set to 0;
/// - swap blocks: two random blocks of 16–1024 bytes exchanged;
/// - header: 1–4 bytes overwritten within the first 1024 (the seal, the
///   user block, the superblock).
fn mutate(bytes: &[u8], k: u64) -> (&'static str, Vec<u8>) {
    let mut rng = dem::rng::Rng::new(0x5eed_0000 + k);
    let n = bytes.len();
    let kind = KINDS[(k % KINDS.len() as u64) as usize];
    let mut b = bytes.to_vec();
    match kind {
        "flip" => {
            for _ in 0..1 + rng.below(16) {
                let at = rng.below(n);
                b[at] ^= 1 + rng.below(255) as u8;
            }
        }
        "overwrite" => {
            for _ in 0..1 + rng.below(16) {
                let at = rng.below(n);
                b[at] = rng.below(256) as u8;
            }
        }
        "truncate" => b.truncate(rng.below(n)),
        "zero block" => {
            let at = rng.below(n);
            let len = (1 + rng.below(4096)).min(n - at);
            b[at..at + len].fill(0);
        }
        "swap blocks" => {
            let len = (16 + rng.below(1009)).min(n / 2);
            let (x, y) = (rng.below(n - len), rng.below(n - len));
            let (x, y) = (x.min(y), x.max(y));
            if y >= x + len {
                let (head, tail) = b.split_at_mut(y);
                head[x..x + len].swap_with_slice(&mut tail[..len]);
            }
        }
        _ => {
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(n.min(1024));
                b[at] = rng.below(256) as u8;
            }
        }
    }
    (kind, b)
}

/// What the mutations of one file gave.
#[derive(Default)]
struct Tally {
    /// Per kind: (tried, refused, accepted with the original content, accepted with other content).
    kinds: BTreeMap<&'static str, [usize; 4]>,
    /// Why copies with the original content were accepted.
    harmless: BTreeMap<&'static str, usize>,
    /// Refusals because the HDF5 library crashed on the copy in the child
    /// process of `h5util::read_guarded` (files without a seal).
    child_crashes: usize,
    /// Refusals because reading the copy did not end in that child's time.
    child_hangs: usize,
}

impl Tally {
    fn print(&self, what: &str, size: usize) {
        let total = self.kinds.values().fold([0; 4], |a, r| [a[0] + r[0], a[1] + r[1], a[2] + r[2], a[3] + r[3]]);
        println!("{what} ({size} bytes): {} mutations, {} refused naming the file, {} accepted with the original content, {} accepted with other content; 0 panics, 0 signals", total[0], total[1], total[2], total[3]);
        for (k, r) in &self.kinds {
            println!("  {k:12} tried {:5}  refused {:5}  accepted, same content {:5}  accepted, other content {:5}", r[0], r[1], r[2], r[3]);
        }
        for (why, n) in &self.harmless {
            println!("  accepted with the original content, {why}: {n}");
        }
        if self.child_crashes > 0 {
            println!("  refused because the HDF5 library crashed on them in the guarding child process: {}", self.child_crashes);
        }
        if self.child_hangs > 0 {
            println!("  refused because reading them did not end in the guarding child's time: {}", self.child_hangs);
        }
    }

    fn changed(&self) -> usize {
        self.kinds.values().map(|r| r[3]).sum()
    }
}

/// Why an accepted copy with the original content is harmless: which bytes
/// differ from the original.
fn why_harmless(original: &[u8], damaged: &[u8]) -> &'static str {
    if original == damaged {
        return "no byte changed";
    }
    let differ: Vec<usize> = (0..original.len().min(damaged.len())).filter(|&i| original[i] != damaged[i]).collect();
    let sealed = original.starts_with(b"AGGLOCRC");
    if sealed && damaged.len() == original.len() && differ.iter().all(|&i| (20..512).contains(&i)) {
        "only the unused bytes of the user block changed (after the seal, before the HDF5 content)"
    } else {
        "bytes the reader does not use changed (free space, or metadata it does not read)"
    }
}

/// Mutate `original` `n` times, reading each copy with `read`.
fn fuzz<T: PartialEq>(what: &str, original: &Path, n: usize, read: impl Fn(&Path) -> Result<T, SchemaError>) -> Tally {
    let good = read(original).unwrap_or_else(|e| panic!("{what}: the undamaged file must read: {e}"));
    let bytes = std::fs::read(original).unwrap();
    let dir = tmp(&what.replace(' ', "-"));
    let bad = dir.join("damaged.h5");
    let mut t = Tally::default();
    for k in 0..n as u64 {
        let (kind, damaged) = mutate(&bytes, k);
        std::fs::write(&bad, &damaged).unwrap();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&bad)));
        let row = t.kinds.entry(kind).or_default();
        row[0] += 1;
        match r {
            Err(_) => panic!("{what}, mutation {k} ({kind}): the reader panicked"),
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(msg.contains(bad.to_str().unwrap()), "{what}, mutation {k} ({kind}): the refusal does not name the file: {msg}");
                row[1] += 1;
                t.child_crashes += msg.contains("the HDF5 library crashed") as usize;
                t.child_hangs += msg.contains("did not finish within") as usize;
            }
            Ok(Ok(v)) if v == good => {
                row[2] += 1;
                *t.harmless.entry(why_harmless(&bytes, &damaged)).or_default() += 1;
            }
            Ok(Ok(_)) => row[3] += 1,
        }
    }
    t.print(what, bytes.len());
    t
}

fn shipped_g1() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/agglomerates/G1.h5"))
}

#[test]
fn mutated_shipped_agglomerate_files_never_crash_and_none_with_other_content_is_accepted() {
    let t = fuzz("shipped G1.h5", &shipped_g1(), mutations(), AgglomerateFile::read);
    assert_eq!(t.changed(), 0, "a sealed file's damage is always detected");
}

#[test]
fn mutated_unsealed_agglomerate_files_from_earlier_builds_never_crash() {
    // No seal and no checksums: damage to values passes unnoticed (that is
    // what the seal is for); the bar here is no crash and named refusals.
    let old = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../data-schema/tests/data/G1-unsealed.h5"));
    fuzz("unsealed G1 of an earlier build", &old, mutations(), AgglomerateFile::read);
}

/// A 12³ single run of the shipped G1, two steps, checkpoint every step:
/// its run file and checkpoint, as agglo writes them.
fn run_outputs() -> (PathBuf, PathBuf) {
    let dir = tmp("run");
    let cfg = shear_collide::run::RunConfig {
        case: "fuzz".into(),
        kind: data_schema::RunKind::Single,
        agglomerate: shipped_g1(),
        agglomerate_b: None,
        orientation: None,
        ad: 999.0,
        da_over_rg0: 0.0,
        x0: None,
        x0_offset: None,
        grid: 12,
        flow: shear_collide::flow::FlowParams::study(),
        t_end: 0.01,
        diag_every: 0.005,
        snapshot_every: 0.005,
        field_times: vec![],
        out: dir.clone(),
        young: None,
        theta_crit: None,
        friction: None,
        sliding_stiffness: Default::default(),
        sampling: Default::default(),
        blob_radius: Some(1.0),
        forces: Default::default(),
        initial_state: data_schema::InitialState::AsGrown,
        rg0_over_d: None,
    };
    let mut sim = shear_collide::run::Simulation::new(cfg).unwrap();
    sim.run(1, |_| {}).unwrap();
    let run = sim.write_run_file().unwrap();
    (run, sim.checkpoint_path())
}

#[test]
fn mutated_run_files_and_checkpoints_never_crash_and_none_with_other_content_is_accepted() {
    let (run, ckpt) = run_outputs();
    let n = mutations();
    let t = fuzz("run file", &run, n, RunFile::read);
    assert_eq!(t.changed(), 0, "a sealed run file's damage is always detected");
    let t = fuzz("checkpoint", &ckpt, n, Checkpoint::read);
    assert_eq!(t.changed(), 0, "a sealed checkpoint's damage is always detected");
}
