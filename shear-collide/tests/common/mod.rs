//! Helpers of the tests that run the `shear-collide` binary.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary, without HDF5's file locking: the test process writes the
/// inputs through the same library, and another test's writes may still
/// hold a lock when a child opens a file (as in the pipeline's tests).
pub fn shear_collide() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_shear-collide"));
    c.env("HDF5_USE_FILE_LOCKING", "FALSE");
    c
}

/// A fresh scratch folder for this test process.
pub fn tmp(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small agglomerate file `g.h5` (a random-attachment tree of 30 particles).
pub fn agglomerate(dir: &Path) -> PathBuf {
    let m = data_schema::Material::default();
    let c = dem::cluster::random_attachment(30, &m, 5);
    let mut sys = dem::DemSystem::new(c, dem::ContactModel::new(m), dem::Domain::open(), 0.004);
    sys.pairs.rebuild(&sys.particles, &sys.domain, &sys.model);
    sys.compute_contact_forces(0.0);
    let prov = data_schema::Provenance { tool: "test".into(), version: "0".into(), config: "{}".into(), sim_time: 0.0 };
    let path = dir.join("g.h5");
    dem::io::system_to_file(&sys, prov).write(&path).unwrap();
    path
}
