//! Agglomerate file: bit-exact round trip, and each kind of bad file is
//! rejected with a message naming the file, the dataset and the problem.
use data_schema::{AgglomerateFile, ContactRecord, Material, Provenance};
use std::path::{Path, PathBuf};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-schema-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small chain of touching particles with awkward floating-point values.
fn sample() -> AgglomerateFile {
    let n = 7;
    let d = 0.04;
    let overlap = 1e-4;
    let position: Vec<[f64; 3]> = (0..n).map(|k| [k as f64 * (d - overlap) + 1.0 / 3.0, (k as f64).sin() * 1e-3, -0.1 * std::f64::consts::E]).collect();
    let velocity = (0..n).map(|k| [0.1 * k as f64, -1e-17, f64::MIN_POSITIVE]).collect();
    let angular_velocity = (0..n).map(|k| [0.0, 0.0, -0.25 + k as f64 * 1e-9]).collect();
    let contacts = (0..n as u32 - 1)
        .map(|k| ContactRecord { i: k, j: k + 1, tangential: [1e-7 * k as f64, 0.0, -3e-9], rolling: [0.0, 2e-8, 1.0 / 7.0 * 1e-6], alive: k % 3 != 2 })
        .collect();
    AgglomerateFile {
        position,
        velocity,
        angular_velocity,
        radius: vec![0.5 * d; n],
        origin: (0..n as u32).map(|k| k % 2).collect(),
        contacts,
        material: Material { surface_energy: 0.0577, ..Material::default() },
        provenance: Provenance { tool: "test".into(), version: "0.1.0".into(), config: r#"{"seed": 7}"#.into(), sim_time: 12.5 },
    }
}

#[test]
fn round_trip_is_bit_exact() {
    let dir = tmpdir("rt");
    let path = dir.join("a.h5");
    let a = sample();
    a.write(&path).unwrap();
    let b = AgglomerateFile::read(&path).unwrap();
    // PartialEq on f64 is value equality; compare bit patterns too.
    assert_eq!(a, b);
    let bits = |f: &AgglomerateFile| -> Vec<u64> {
        f.position.iter().chain(&f.velocity).chain(&f.angular_velocity).flatten().chain(&f.radius).map(|v| v.to_bits()).collect()
    };
    assert_eq!(bits(&a), bits(&b));
    // No temporary file is left behind.
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 1, "{left:?}");
}

#[test]
fn the_digest_follows_the_content_and_not_the_provenance() {
    let a = sample();
    let path = tmpdir("digest").join("a.h5");
    a.write(&path).unwrap();
    let b = AgglomerateFile::read(&path).unwrap();
    assert_eq!(a.digest(), b.digest(), "written and read back");
    assert_eq!(a.digest().len(), 16);
    let mut p = a.clone();
    p.provenance.version = "another build".into();
    assert_eq!(p.digest(), a.digest(), "provenance is not content");
    // Any one value of the particles, contacts or material changes it.
    let edits: Vec<Box<dyn Fn(&mut AgglomerateFile)>> = vec![
        Box::new(|f| f.position[3][1] = f64::from_bits(f.position[3][1].to_bits() ^ 1)),
        Box::new(|f| f.velocity[0][2] += 1e-9),
        Box::new(|f| f.radius[6] *= 1.0 + 1e-15),
        Box::new(|f| f.origin[2] += 1),
        Box::new(|f| f.contacts[0].rolling[0] += 1e-12),
        Box::new(|f| f.contacts[1].alive = !f.contacts[1].alive),
        Box::new(|f| f.material.surface_energy *= 2.0),
        Box::new(|f| {
            f.contacts.pop();
        }),
    ];
    for (k, e) in edits.iter().enumerate() {
        let mut c = a.clone();
        e(&mut c);
        assert_ne!(c.digest(), a.digest(), "edit {k}");
    }
}

/// Write a good file, then break it with `edit` through the raw HDF5 API,
/// and seal it again (as a tool writing the wrong content would), so that
/// the check under test is the field's, not the seal's.
fn broken(name: &str, edit: impl FnOnce(&hdf5::File)) -> PathBuf {
    let path = tmpdir("bad").join(format!("{name}.h5"));
    sample().write(&path).unwrap();
    let f = hdf5::File::open_rw(&path).unwrap();
    edit(&f);
    f.close().unwrap();
    data_schema::h5util::seal(&path).unwrap();
    path
}

/// The seal (`h5util::seal`): a file as written reads; a flipped byte
/// anywhere after the user block, or a truncation, is refused naming the
/// file before the HDF5 library sees it; a file without a seal (another
/// tool's, or one written before seals) is read unchecked.
#[test]
fn the_seal_refuses_damaged_copies_and_lets_unsealed_files_through() {
    let dir = tmpdir("seal");
    let good = dir.join("good.h5");
    sample().write(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    assert_eq!(&bytes[..8], b"AGGLOCRC");
    assert_eq!(AgglomerateFile::read(&good).unwrap(), sample());
    let bad = dir.join("bad.h5");
    for at in [512, bytes.len() / 2, bytes.len() - 1] {
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        std::fs::write(&bad, &b).unwrap();
        let e = AgglomerateFile::read(&bad).unwrap_err().to_string();
        assert!(e.contains(bad.to_str().unwrap()) && e.contains("damaged file: the CRC-32"), "byte {at}: {e}");
    }
    std::fs::write(&bad, &bytes[..bytes.len() - 100]).unwrap();
    let e = AgglomerateFile::read(&bad).unwrap_err().to_string();
    assert!(e.contains("damaged file") && e.contains("truncated"), "{e}");
    // Without the mark, a file laid out as agglo writes them (the HDF5
    // superblock after the user block) has a damaged seal: refused.
    let mut b = bytes.clone();
    b[..8].copy_from_slice(&[0; 8]);
    std::fs::write(&bad, &b).unwrap();
    let e = AgglomerateFile::read(&bad).unwrap_err().to_string();
    assert!(e.contains(bad.to_str().unwrap()) && e.contains("the seal at its start is damaged"), "{e}");
    // A file without a seal and without the user block (as earlier builds
    // and other tools write them: the superblock at byte 0) is read, its
    // damage checked in a child process first (h5util::read_guarded).
    let old = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/G1-unsealed.h5");
    let old_bytes = std::fs::read(&old).unwrap();
    assert_eq!(&old_bytes[..8], b"\x89HDF\r\n\x1a\n");
    let a = AgglomerateFile::read(&old).unwrap();
    assert_eq!((a.position.len(), a.contacts.len()), (341, 687));
}

fn replace_f64(f: &hdf5::File, group: &str, name: &str, data: ndarray::ArrayD<f64>) {
    let g = f.group(group).unwrap();
    g.unlink(name).unwrap();
    g.new_dataset_builder().with_data(&data).create(name).unwrap();
}

fn expect_error(path: &Path, location: &str, words: &str) {
    let err = AgglomerateFile::read(path).expect_err("bad file must be rejected");
    let msg = err.to_string();
    assert_eq!(err.file, path);
    assert_eq!(err.location, location, "{msg}");
    assert!(msg.contains(words), "message `{msg}` should contain `{words}`");
    assert!(msg.contains(&path.display().to_string()), "message names the file: {msg}");
}

#[test]
fn missing_dataset_is_rejected() {
    let p = broken("missing", |f| f.group("particles").unwrap().unlink("radius").unwrap());
    expect_error(&p, "/particles/radius", "missing dataset");
    let p = broken("missing-group", |f| f.unlink("contacts").unwrap());
    expect_error(&p, "/contacts/pairs", "missing dataset");
}

#[test]
fn wrong_shape_is_rejected() {
    let p = broken("shape", |f| replace_f64(f, "particles", "velocity", ndarray::ArrayD::zeros(vec![7, 2])));
    expect_error(&p, "/particles/velocity", "wrong shape: expected (7, 3), found [7, 2]");
    let p = broken("length", |f| replace_f64(f, "particles", "radius", ndarray::ArrayD::from_elem(vec![6], 0.02)));
    expect_error(&p, "/particles/radius", "wrong shape: expected (7,), found [6]");
}

#[test]
fn nan_and_inf_are_rejected() {
    let mut pos = ndarray::ArrayD::<f64>::zeros(vec![7, 3]);
    for k in 0..7 {
        pos[[k, 0]] = k as f64 * 0.05;
    }
    pos[[3, 1]] = f64::NAN;
    let p = broken("nan", |f| replace_f64(f, "particles", "position", pos));
    expect_error(&p, "/particles/position", "row 3 is not finite");
    let mut w = ndarray::ArrayD::<f64>::zeros(vec![7, 3]);
    w[[5, 2]] = f64::INFINITY;
    let p = broken("inf", |f| replace_f64(f, "particles", "angular_velocity", w));
    expect_error(&p, "/particles/angular_velocity", "row 5 is not finite");
}

#[test]
fn non_positive_radius_is_rejected() {
    let mut r = ndarray::ArrayD::from_elem(vec![7], 0.02);
    r[[4]] = 0.0;
    let p = broken("radius", |f| replace_f64(f, "particles", "radius", r));
    expect_error(&p, "/particles/radius", "particle 4 has non-positive");
}

#[test]
fn overlap_deeper_than_the_contact_law_allows_is_rejected() {
    let mut pos = ndarray::ArrayD::<f64>::zeros(vec![7, 3]);
    for k in 0..7 {
        pos[[k, 0]] = k as f64 * 0.05;
    }
    pos[[2, 0]] = pos[[1, 0]] + 0.03; // 0.01 overlap of r_i + r_j = 0.04: 25 %
    let p = broken("overlap", |f| replace_f64(f, "particles", "position", pos));
    expect_error(&p, "/particles/position", "particles 1 and 2 overlap by 0.2500 of r_i + r_j, deeper than the contact law allows");
}

#[test]
fn unknown_schema_version_is_rejected() {
    let p = broken("version", |f| {
        f.delete_attr("schema_version").unwrap();
        f.new_attr::<u32>().create("schema_version").unwrap().write_scalar(&99u32).unwrap();
    });
    expect_error(&p, "/@schema_version", "unknown schema version 99");
    let p = broken("schema", |f| {
        f.delete_attr("schema").unwrap();
        let s: hdf5::types::VarLenUnicode = "something-else".parse().unwrap();
        f.new_attr::<hdf5::types::VarLenUnicode>().create("schema").unwrap().write_scalar(&s).unwrap();
    });
    expect_error(&p, "/@schema", "expected \"agglo-agglomerate\"");
}

#[test]
fn bad_contacts_and_material_are_rejected() {
    let p = broken("pairs", |f| {
        let g = f.group("contacts").unwrap();
        g.unlink("pairs").unwrap();
        let bad = ndarray::arr2(&[[0u32, 1], [1, 2], [2, 3], [3, 9], [4, 5], [5, 6]]);
        g.new_dataset_builder().with_data(&bad).create("pairs").unwrap();
    });
    expect_error(&p, "/contacts/pairs", "contact 3 = (3, 9) is not a pair i < j < 7");
    let p = broken("material", |f| {
        let g = f.group("material").unwrap();
        g.delete_attr("young").unwrap();
        g.new_attr::<f64>().create("young").unwrap().write_scalar(&-5.0).unwrap();
    });
    expect_error(&p, "/material@young", "must be > 0, found -5");
    let p = broken("material-missing", |f| f.group("material").unwrap().delete_attr("friction").unwrap());
    expect_error(&p, "/material", "missing attribute");
}

#[test]
fn not_a_file_and_not_hdf5_are_rejected() {
    let dir = tmpdir("nf");
    let p = dir.join("nope.h5");
    expect_error(&p, "/", "file does not exist");
    let p = dir.join("text.h5");
    std::fs::write(&p, "hello").unwrap();
    expect_error(&p, "/", "not a readable HDF5 file");
}

#[test]
fn writer_refuses_invalid_state() {
    let mut a = sample();
    a.radius[0] = -1.0;
    let path = tmpdir("w").join("never.h5");
    let err = a.write(&path).unwrap_err();
    assert_eq!(err.location, "/particles/radius");
    assert!(!path.exists());
}
