//! The agglomerate file: one or more agglomerates' particles, their live
//! contacts with history, the material, and provenance.
//!
//! # Layout (schema `agglo-agglomerate`, version 1)
//! ```text
//! /                      @schema = "agglo-agglomerate", @schema_version = 1 (u32)
//! /particles/position          (N, 3) f64
//! /particles/velocity          (N, 3) f64
//! /particles/angular_velocity  (N, 3) f64
//! /particles/radius            (N,)   f64   > 0
//! /particles/origin            (N,)   u32   agglomerate of origin (0 for a single one)
//! /contacts/pairs              (M, 2) u32   i < j < N
//! /contacts/tangential         (M, 3) f64   sliding spring ξ_s (docs/methods.md §1.2)
//! /contacts/rolling            (M, 3) f64   rolling spring ξ_R
//! /contacts/alive              (M,)   u8    1 while the contact persists (necking, §1.1)
//! /material              @diameter @density_particle @density_fluid @young @poisson
//!                        @surface_energy @friction @theta_crit @damping   (f64)
//!                        @units = "dimensionless (reference study units)"
//! /provenance            @tool @version @config (JSON text) (strings), @sim_time (f64)
//! ```
//! Readers reject: a missing dataset or attribute, a wrong shape, NaN/inf,
//! a non-positive radius, a contact index out of range, two particles
//! overlapping by more than [`MAX_OVERLAP_FRACTION`] of their summed radii,
//! an invalid material, and an unknown schema name or version.
use crate::atomic::atomic_path;
use crate::error::SchemaError;
use crate::h5util::*;
use crate::material::Material;
use std::path::Path;

/// Value of the root `@schema` attribute.
pub const AGGLOMERATE_SCHEMA: &str = "agglo-agglomerate";
/// Value of the root `@schema_version` attribute this build reads and writes.
pub const AGGLOMERATE_SCHEMA_VERSION: u32 = 1;
/// Deepest overlap a file may hold, as a fraction of `r_i + r_j`.
///
/// 0.05 is an overlap of a tenth of a diameter for equal spheres, where the
/// Hertz contact radius reaches a/R ≈ 0.45: far outside the small-strain
/// regime in which the JKR law of docs/methods.md §1.1 holds. Equilibrium JKR
/// contacts of the study's materials overlap by less than 0.5 % of `r_i + r_j`.
pub const MAX_OVERLAP_FRACTION: f64 = 0.05;

/// One contact with its history (docs/methods.md §1.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactRecord {
    pub i: u32,
    pub j: u32,
    pub tangential: [f64; 3],
    pub rolling: [f64; 3],
    pub alive: bool,
}

/// Who produced a file, from what, at which simulated time.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Provenance {
    pub tool: String,
    pub version: String,
    /// The producing configuration as JSON text.
    pub config: String,
    pub sim_time: f64,
}

/// The content of an agglomerate file, in memory.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct AgglomerateFile {
    pub position: Vec<[f64; 3]>,
    pub velocity: Vec<[f64; 3]>,
    pub angular_velocity: Vec<[f64; 3]>,
    pub radius: Vec<f64>,
    pub origin: Vec<u32>,
    pub contacts: Vec<ContactRecord>,
    pub material: Material,
    pub provenance: Provenance,
}

fn h5err<'a>(path: &'a Path, at: &str) -> impl Fn(hdf5::Error) -> SchemaError + 'a {
    let at = at.to_string();
    move |e| SchemaError::new(path, at.clone(), format!("cannot write ({e})"))
}

impl AgglomerateFile {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// A fingerprint of what a run starts from: the particles (positions,
    /// velocities, radii, origins), the contacts with their springs and
    /// the material, as 16 hex digits (FNV-1a over the values' bits), not
    /// the provenance nor the file's bytes (HDF5 may store times). Runs
    /// record it, so a finished run can be told from one the changed
    /// agglomerate file would give.
    pub fn digest(&self) -> String {
        let mut h = crate::digest::Fnv64::new();
        let mut eat = |bits: u64| h.write(&bits.to_le_bytes());
        eat(self.len() as u64);
        for (((x, v), w), (r, o)) in self.position.iter().zip(&self.velocity).zip(&self.angular_velocity).zip(self.radius.iter().zip(&self.origin)) {
            x.iter().chain(v).chain(w).chain([r]).for_each(|c| eat(c.to_bits()));
            eat(*o as u64);
        }
        eat(self.contacts.len() as u64);
        for c in &self.contacts {
            eat(((c.i as u64) << 32) | c.j as u64);
            c.tangential.iter().chain(&c.rolling).for_each(|c| eat(c.to_bits()));
            eat(c.alive as u64);
        }
        serde_json::to_string(&self.material).expect("plain data serialises").bytes().for_each(|b| eat(b as u64));
        h.hex()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Validate the content as a reader would; `path` is only used in messages.
    pub fn validate(&self, path: &Path) -> Result<(), SchemaError> {
        let n = self.len();
        let per_particle = [
            ("/particles/velocity", self.velocity.len()),
            ("/particles/angular_velocity", self.angular_velocity.len()),
            ("/particles/radius", self.radius.len()),
            ("/particles/origin", self.origin.len()),
        ];
        for (name, len) in per_particle {
            if len != n {
                return Err(SchemaError::new(path, name, format!("wrong length: expected {n} (one per particle), found {len}")));
            }
        }
        check_finite(path, "/particles/position", &self.position)?;
        check_finite(path, "/particles/velocity", &self.velocity)?;
        check_finite(path, "/particles/angular_velocity", &self.angular_velocity)?;
        if let Some((i, r)) = self.radius.iter().enumerate().find(|(_, r)| !(r.is_finite() && **r > 0.0)) {
            return Err(SchemaError::new(path, "/particles/radius", format!("particle {i} has non-positive or non-finite radius {r}")));
        }
        let tang: Vec<[f64; 3]> = self.contacts.iter().map(|c| c.tangential).collect();
        let roll: Vec<[f64; 3]> = self.contacts.iter().map(|c| c.rolling).collect();
        check_finite(path, "/contacts/tangential", &tang)?;
        check_finite(path, "/contacts/rolling", &roll)?;
        for (k, c) in self.contacts.iter().enumerate() {
            if !(c.i < c.j && (c.j as usize) < n) {
                return Err(SchemaError::new(
                    path,
                    "/contacts/pairs",
                    format!("contact {k} = ({}, {}) is not a pair i < j < {n}", c.i, c.j),
                ));
            }
        }
        if let Err((field, problem)) = self.material.validate() {
            return Err(SchemaError::new(path, format!("/material@{field}"), problem));
        }
        if let Some((i, j, frac)) = deepest_overlap(&self.position, &self.radius) {
            if frac > MAX_OVERLAP_FRACTION {
                return Err(SchemaError::new(
                    path,
                    "/particles/position",
                    format!(
                        "particles {i} and {j} overlap by {:.4} of r_i + r_j, deeper than the contact law allows (max {MAX_OVERLAP_FRACTION})",
                        frac
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Write atomically (temporary name, then rename). Validates first, so a
    /// bad state never reaches disk.
    pub fn write(&self, path: &Path) -> Result<(), SchemaError> {
        self.validate(path)?;
        let tmp = atomic_path(path);
        {
            let f = create_file(&tmp).map_err(|e| SchemaError::new(path, "/", format!("cannot create ({e})")))?;
            write_schema(&f, path, AGGLOMERATE_SCHEMA, AGGLOMERATE_SCHEMA_VERSION)?;
            let p = create_group(&f, "particles").map_err(h5err(path, "/particles"))?;
            write_rows(&p, "position", &self.position).map_err(h5err(path, "/particles/position"))?;
            write_rows(&p, "velocity", &self.velocity).map_err(h5err(path, "/particles/velocity"))?;
            write_rows(&p, "angular_velocity", &self.angular_velocity).map_err(h5err(path, "/particles/angular_velocity"))?;
            write_vec(&p, "radius", &self.radius).map_err(h5err(path, "/particles/radius"))?;
            write_vec(&p, "origin", &self.origin).map_err(h5err(path, "/particles/origin"))?;
            let c = create_group(&f, "contacts").map_err(h5err(path, "/contacts"))?;
            let pairs: Vec<[u32; 2]> = self.contacts.iter().map(|c| [c.i, c.j]).collect();
            let tang: Vec<[f64; 3]> = self.contacts.iter().map(|c| c.tangential).collect();
            let roll: Vec<[f64; 3]> = self.contacts.iter().map(|c| c.rolling).collect();
            let alive: Vec<u8> = self.contacts.iter().map(|c| c.alive as u8).collect();
            write_rows(&c, "pairs", &pairs).map_err(h5err(path, "/contacts/pairs"))?;
            write_rows(&c, "tangential", &tang).map_err(h5err(path, "/contacts/tangential"))?;
            write_rows(&c, "rolling", &roll).map_err(h5err(path, "/contacts/rolling"))?;
            write_vec(&c, "alive", &alive).map_err(h5err(path, "/contacts/alive"))?;
            let m = create_group(&f, "material").map_err(h5err(path, "/material"))?;
            for (name, v) in self.material.fields() {
                write_attr_f64(&m, name, v).map_err(h5err(path, "/material"))?;
            }
            write_attr_str(&m, "units", "dimensionless (reference study units)").map_err(h5err(path, "/material@units"))?;
            let pr = create_group(&f, "provenance").map_err(h5err(path, "/provenance"))?;
            write_attr_str(&pr, "tool", &self.provenance.tool).map_err(h5err(path, "/provenance@tool"))?;
            write_attr_str(&pr, "version", &self.provenance.version).map_err(h5err(path, "/provenance@version"))?;
            write_attr_str(&pr, "config", &self.provenance.config).map_err(h5err(path, "/provenance@config"))?;
            write_attr_f64(&pr, "sim_time", self.provenance.sim_time).map_err(h5err(path, "/provenance@sim_time"))?;
            f.close().map_err(h5err(path, "/"))?;
        }
        crate::h5util::commit_sealed(&tmp, path)
    }

    /// Read and validate an agglomerate file (no damage to it can crash the
    /// process: [`crate::h5util::read_guarded`]).
    pub fn read(path: &Path) -> Result<Self, SchemaError> {
        crate::h5util::read_guarded(path, Self::read_unguarded)
    }

    fn read_unguarded(path: &Path) -> Result<Self, SchemaError> {
        let f = open(path)?;
        check_schema(&f, path, AGGLOMERATE_SCHEMA, AGGLOMERATE_SCHEMA_VERSION)?;
        let position: Vec<[f64; 3]> = read_rows(&f, path, "/particles/position", None)?;
        let n = Some(position.len());
        let velocity = read_rows(&f, path, "/particles/velocity", n)?;
        let angular_velocity = read_rows(&f, path, "/particles/angular_velocity", n)?;
        let radius = read_vec(&f, path, "/particles/radius", n)?;
        let origin = read_vec(&f, path, "/particles/origin", n)?;
        let pairs: Vec<[u32; 2]> = read_rows(&f, path, "/contacts/pairs", None)?;
        let m = Some(pairs.len());
        let tang: Vec<[f64; 3]> = read_rows(&f, path, "/contacts/tangential", m)?;
        let roll: Vec<[f64; 3]> = read_rows(&f, path, "/contacts/rolling", m)?;
        let alive: Vec<u8> = read_vec(&f, path, "/contacts/alive", m)?;
        let contacts = (0..pairs.len())
            .map(|k| ContactRecord { i: pairs[k][0], j: pairs[k][1], tangential: tang[k], rolling: roll[k], alive: alive[k] != 0 })
            .collect();
        let mg = f.group("material").map_err(|_| SchemaError::new(path, "/material", "missing group"))?;
        let material = Material::from_fields(|name| read_attr_f64(&mg, path, "/material", name).map_err(|e| e.to_string()))
            .map_err(|msg| SchemaError { file: path.to_path_buf(), location: "/material".into(), problem: msg })?;
        let pg = f.group("provenance").map_err(|_| SchemaError::new(path, "/provenance", "missing group"))?;
        let provenance = Provenance {
            tool: read_attr_str(&pg, path, "/provenance", "tool")?,
            version: read_attr_str(&pg, path, "/provenance", "version")?,
            config: read_attr_str(&pg, path, "/provenance", "config")?,
            sim_time: read_attr_f64(&pg, path, "/provenance", "sim_time")?,
        };
        let out = Self { position, velocity, angular_velocity, radius, origin, contacts, material, provenance };
        out.validate(path)?;
        Ok(out)
    }
}

/// The most overlapping pair `(i, j, δ/(r_i + r_j))`, by a sweep along x
/// (O(N log N) for the loose structures agglomerate files hold).
fn deepest_overlap(pos: &[[f64; 3]], rad: &[f64]) -> Option<(usize, usize, f64)> {
    let rmax = rad.iter().cloned().fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.sort_by(|&a, &b| pos[a][0].total_cmp(&pos[b][0]));
    let mut best: Option<(usize, usize, f64)> = None;
    for (k, &a) in order.iter().enumerate() {
        for &b in &order[k + 1..] {
            if pos[b][0] - pos[a][0] > 2.0 * rmax {
                break;
            }
            let d2: f64 = (0..3).map(|c| (pos[b][c] - pos[a][c]).powi(2)).sum();
            let sum_r = rad[a] + rad[b];
            if d2 < sum_r * sum_r {
                let frac = (sum_r - d2.sqrt()) / sum_r;
                if best.map_or(true, |(_, _, f)| frac > f) {
                    best = Some((a.min(b), a.max(b), frac));
                }
            }
        }
    }
    best
}
