//! Checkpoint files: a flat, named set of arrays and scalars that a stage
//! fills with its complete state, written atomically so the previous
//! checkpoint survives a crash mid-write.
//!
//! # Layout (schema `agglo-checkpoint`, version 1)
//! ```text
//! /            @schema, @schema_version, @tool (string)
//! /f64/<name>  1-D f64 arrays     /u32/<name>  1-D u32 arrays
//! /scalars     @<name> f64 attributes
//! ```
//! Values round-trip bit-exactly, which is what a bitwise resume needs.
use crate::atomic::atomic_path;
use crate::error::SchemaError;
use crate::h5util::*;
use std::collections::BTreeMap;
use std::path::Path;

pub const CHECKPOINT_SCHEMA: &str = "agglo-checkpoint";
pub const CHECKPOINT_SCHEMA_VERSION: u32 = 1;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Checkpoint {
    /// Which tool wrote it (checked on resume).
    pub tool: String,
    pub f64s: BTreeMap<String, Vec<f64>>,
    pub u32s: BTreeMap<String, Vec<u32>>,
    pub scalars: BTreeMap<String, f64>,
}

impl Checkpoint {
    pub fn new(tool: &str) -> Self {
        Self { tool: tool.into(), ..Default::default() }
    }

    /// A named f64 array, or an error naming the checkpoint and the array.
    pub fn f64s(&self, path: &Path, name: &str, len: Option<usize>) -> Result<&[f64], SchemaError> {
        let v = self.f64s.get(name).ok_or_else(|| SchemaError::new(path, format!("/f64/{name}"), "missing dataset"))?;
        if let Some(n) = len.filter(|n| *n != v.len()) {
            return Err(SchemaError::new(path, format!("/f64/{name}"), format!("wrong length: expected {n}, found {}", v.len())));
        }
        Ok(v)
    }

    pub fn u32s(&self, path: &Path, name: &str, len: Option<usize>) -> Result<&[u32], SchemaError> {
        let v = self.u32s.get(name).ok_or_else(|| SchemaError::new(path, format!("/u32/{name}"), "missing dataset"))?;
        if let Some(n) = len.filter(|n| *n != v.len()) {
            return Err(SchemaError::new(path, format!("/u32/{name}"), format!("wrong length: expected {n}, found {}", v.len())));
        }
        Ok(v)
    }

    pub fn scalar(&self, path: &Path, name: &str) -> Result<f64, SchemaError> {
        self.scalars.get(name).copied().ok_or_else(|| SchemaError::new(path, format!("/scalars@{name}"), "missing attribute"))
    }

    pub fn write(&self, path: &Path) -> Result<(), SchemaError> {
        let tmp = atomic_path(path);
        let err = |at: &str| {
            let at = at.to_string();
            move |e: hdf5::Error| SchemaError::new(path, at.clone(), format!("cannot write ({e})"))
        };
        {
            let f = create_file(&tmp).map_err(err("/"))?;
            write_schema(&f, path, CHECKPOINT_SCHEMA, CHECKPOINT_SCHEMA_VERSION)?;
            write_attr_str(&f, "tool", &self.tool).map_err(err("/@tool"))?;
            let g = create_group(&f, "f64").map_err(err("/f64"))?;
            for (k, v) in &self.f64s {
                write_vec(&g, k, v).map_err(err(&format!("/f64/{k}")))?;
            }
            let g = create_group(&f, "u32").map_err(err("/u32"))?;
            for (k, v) in &self.u32s {
                write_vec(&g, k, v).map_err(err(&format!("/u32/{k}")))?;
            }
            let g = create_group(&f, "scalars").map_err(err("/scalars"))?;
            for (k, v) in &self.scalars {
                write_attr_f64(&g, k, *v).map_err(err(&format!("/scalars@{k}")))?;
            }
            f.close().map_err(err("/"))?;
        }
        crate::h5util::commit_sealed(&tmp, path)
    }

    /// Read and validate a checkpoint (no damage to it can crash the
    /// process: [`crate::h5util::read_guarded`]).
    pub fn read(path: &Path) -> Result<Self, SchemaError> {
        crate::h5util::read_guarded(path, Self::read_unguarded)
    }

    fn read_unguarded(path: &Path) -> Result<Self, SchemaError> {
        let f = open(path)?;
        check_schema(&f, path, CHECKPOINT_SCHEMA, CHECKPOINT_SCHEMA_VERSION)?;
        let mut out = Checkpoint::new(&read_attr_str(&f, path, "/", "tool")?);
        let list = |g: &str| -> Result<Vec<String>, SchemaError> {
            f.group(g).and_then(|g| g.member_names()).map_err(|_| SchemaError::new(path, format!("/{g}"), "missing group"))
        };
        for k in list("f64")? {
            out.f64s.insert(k.clone(), read_vec(&f, path, &format!("/f64/{k}"), None)?);
        }
        for k in list("u32")? {
            out.u32s.insert(k.clone(), read_vec(&f, path, &format!("/u32/{k}"), None)?);
        }
        let sg = f.group("scalars").map_err(|_| SchemaError::new(path, "/scalars", "missing group"))?;
        for k in sg.attr_names().unwrap_or_default() {
            out.scalars.insert(k.clone(), read_attr_f64(&sg, path, "/scalars", &k)?);
        }
        Ok(out)
    }
}
