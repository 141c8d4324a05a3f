//! XDMF 3 companions so ParaView (and VisIt) open agglo's HDF5 output.
//!
//! Two kinds: fields on a uniform grid (`3DCoRectMesh`), and particle point
//! sets (`Polyvertex`) with per-particle attributes. Each writer produces an
//! HDF5 file and an `.xmf` next to it that references the HDF5 file by its
//! bare name, so the pair can be moved together. Both are written atomically.
//!
//! In memory, grid fields use agglo's layout: index `(ix·ny + iy)·nz + iz`
//! (x slowest). XDMF lists dimensions slowest first and ParaView reads the
//! first as z, so the writer stores the data transposed to z-slowest and
//! writes `nz ny nx`, origin `oz oy ox`, spacing `dz dy dx`.
use crate::atomic::{atomic_path, write_text_atomic};
use crate::error::SchemaError;
use crate::h5util::{write_rows, write_vec};
use std::fmt::Write as _;
use std::path::Path;

/// Geometry of a uniform grid of nodes `origin + i·spacing`, `i < n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridGeometry {
    pub n: [usize; 3],
    pub origin: [f64; 3],
    pub spacing: [f64; 3],
}

/// Values of one attribute, one entry per grid node or per point.
pub enum Values<'a> {
    Scalar(&'a [f64]),
    Vector(&'a [[f64; 3]]),
    Int(&'a [i64]),
}

impl Values<'_> {
    fn len(&self) -> usize {
        match self {
            Values::Scalar(v) => v.len(),
            Values::Vector(v) => v.len(),
            Values::Int(v) => v.len(),
        }
    }
}

/// A named attribute.
pub struct Attribute<'a> {
    pub name: &'a str,
    pub values: Values<'a>,
}

fn check_name(path: &Path, name: &str) -> Result<(), SchemaError> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(SchemaError::new(path, name, "attribute names must be non-empty [A-Za-z0-9_]"));
    }
    Ok(())
}

fn attr_xml(xml: &mut String, h5name: &str, a: &Attribute, dims: &str, center: &str) {
    let (kind, extra, number, prec) = match a.values {
        Values::Scalar(_) => ("Scalar", String::new(), "Float", 8),
        Values::Vector(_) => ("Vector", " 3".to_string(), "Float", 8),
        Values::Int(_) => ("Scalar", String::new(), "Int", 8),
    };
    let _ = writeln!(xml, r#"      <Attribute Name="{0}" AttributeType="{kind}" Center="{center}">"#, a.name);
    let _ = writeln!(
        xml,
        r#"        <DataItem Dimensions="{dims}{extra}" NumberType="{number}" Precision="{prec}" Format="HDF">{h5name}:/{0}</DataItem>"#,
        a.name
    );
    let _ = writeln!(xml, "      </Attribute>");
}

fn h5_err(path: &Path, at: &str, e: hdf5::Error) -> SchemaError {
    SchemaError::new(path, at, format!("cannot write ({e})"))
}

fn bare_name(path: &Path) -> String {
    path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

fn time_xml(time: Option<f64>) -> String {
    time.map(|t| format!("      <Time Value=\"{t:e}\"/>\n")).unwrap_or_default()
}

/// Write grid fields to `h5` and an XDMF description to `xmf`.
pub fn write_grid_fields(h5: &Path, xmf: &Path, grid: &GridGeometry, fields: &[Attribute], time: Option<f64>) -> Result<(), SchemaError> {
    let [nx, ny, nz] = grid.n;
    let total = nx * ny * nz;
    for a in fields {
        check_name(h5, a.name)?;
        if a.values.len() != total {
            return Err(SchemaError::new(h5, a.name, format!("expected {total} values ({nx}×{ny}×{nz}), found {}", a.values.len())));
        }
    }
    let src = |ix: usize, iy: usize, iz: usize| (ix * ny + iy) * nz + iz;
    let tmp = atomic_path(h5);
    {
        let f = crate::h5util::create_file(&tmp).map_err(|e| h5_err(h5, "/", e))?;
        // Geometry (x, y, z order) and time, so the HDF5 file reads back without its XDMF.
        for (name, v) in [("origin", grid.origin), ("spacing", grid.spacing)] {
            f.new_attr::<f64>().shape(3).create(name).and_then(|a| a.write(&v)).map_err(|e| h5_err(h5, name, e))?;
        }
        if let Some(t) = time {
            f.new_attr::<f64>().create("time").and_then(|a| a.write_scalar(&t)).map_err(|e| h5_err(h5, "time", e))?;
        }
        for a in fields {
            let shape3 = (nz, ny, nx);
            let r = match &a.values {
                Values::Scalar(v) => {
                    let arr = ndarray::Array3::from_shape_fn(shape3, |(iz, iy, ix)| v[src(ix, iy, iz)]);
                    crate::h5util::write_checked(&f, a.name, arr.view()).map(|_| ())
                }
                Values::Int(v) => {
                    let arr = ndarray::Array3::from_shape_fn(shape3, |(iz, iy, ix)| v[src(ix, iy, iz)]);
                    crate::h5util::write_checked(&f, a.name, arr.view()).map(|_| ())
                }
                Values::Vector(v) => {
                    let arr = ndarray::Array4::from_shape_fn((nz, ny, nx, 3), |(iz, iy, ix, c)| v[src(ix, iy, iz)][c]);
                    crate::h5util::write_checked(&f, a.name, arr.view()).map(|_| ())
                }
            };
            r.map_err(|e| h5_err(h5, a.name, e))?;
        }
        f.close().map_err(|e| h5_err(h5, "/", e))?;
    }
    crate::h5util::commit_sealed(&tmp, h5)?;

    let dims = format!("{nz} {ny} {nx}");
    let mut xml = String::new();
    xml.push_str("<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n    <Grid Name=\"fields\" GridType=\"Uniform\">\n");
    xml.push_str(&time_xml(time));
    let _ = writeln!(xml, r#"      <Topology TopologyType="3DCoRectMesh" Dimensions="{dims}"/>"#);
    let _ = writeln!(xml, r#"      <Geometry GeometryType="ORIGIN_DXDYDZ">"#);
    let [ox, oy, oz] = grid.origin;
    let [dx, dy, dz] = grid.spacing;
    let _ = writeln!(xml, r#"        <DataItem Dimensions="3" NumberType="Float" Precision="8" Format="XML">{oz:e} {oy:e} {ox:e}</DataItem>"#);
    let _ = writeln!(xml, r#"        <DataItem Dimensions="3" NumberType="Float" Precision="8" Format="XML">{dz:e} {dy:e} {dx:e}</DataItem>"#);
    let _ = writeln!(xml, "      </Geometry>");
    let h5name = bare_name(h5);
    for a in fields {
        attr_xml(&mut xml, &h5name, a, &dims, "Node");
    }
    xml.push_str("    </Grid>\n  </Domain>\n</Xdmf>\n");
    write_text_atomic(xmf, &xml).map_err(|e| SchemaError::new(xmf, "/", format!("cannot write ({e})")))
}

/// One field read back from a grid-field file, in agglo's layout (x slowest).
#[derive(Clone, Debug, PartialEq)]
pub enum GridData {
    Scalar(Vec<f64>),
    Vector(Vec<[f64; 3]>),
}

/// Read field `name` of a file written by [`write_grid_fields`], with the
/// grid geometry and the time (if one was written).
pub fn read_grid_field(h5: &Path, name: &str) -> Result<(GridGeometry, Option<f64>, GridData), SchemaError> {
    crate::h5util::read_guarded(h5, |p| read_grid_field_unguarded(p, name))
}

fn read_grid_field_unguarded(h5: &Path, name: &str) -> Result<(GridGeometry, Option<f64>, GridData), SchemaError> {
    let f = crate::h5util::open(h5)?;
    let rd = |k: &str| -> Result<[f64; 3], SchemaError> {
        let v: Vec<f64> = f
            .attr(k)
            .and_then(|a| a.read_raw())
            .map_err(|_| SchemaError::new(h5, format!("/@{k}"), "missing attribute (not a grid-field file of this version)"))?;
        v.try_into().map_err(|v: Vec<f64>| SchemaError::new(h5, format!("/@{k}"), format!("expected 3 values, found {}", v.len())))
    };
    let (origin, spacing) = (rd("origin")?, rd("spacing")?);
    let time = f.attr("time").and_then(|a| a.read_scalar::<f64>()).ok();
    if !crate::h5util::link_exists(&f, &format!("/{name}")) {
        let have = f.member_names().unwrap_or_default().join(", ");
        return Err(SchemaError::new(h5, format!("/{name}"), format!("missing dataset (the file has: {have})")));
    }
    let ds = f.dataset(name).map_err(|e| SchemaError::new(h5, format!("/{name}"), format!("cannot open ({e})")))?;
    let shape = ds.shape();
    if shape.len() != 3 && !(shape.len() == 4 && shape[3] == 3) {
        return Err(SchemaError::new(h5, format!("/{name}"), format!("expected shape (nz, ny, nx) or (nz, ny, nx, 3), found {shape:?}")));
    }
    let (nz, ny, nx) = (shape[0], shape[1], shape[2]);
    crate::h5util::check_storage::<f64>(&ds, h5, name)?;
    let raw: Vec<f64> = ds.read_raw().map_err(|e| SchemaError::new(h5, format!("/{name}"), format!("cannot read ({e})")))?;
    if let Some(k) = raw.iter().position(|v| !v.is_finite()) {
        return Err(SchemaError::new(h5, format!("/{name}"), format!("non-finite value at flat index {k}")));
    }
    let geom = GridGeometry { n: [nx, ny, nz], origin, spacing };
    // Back from z-slowest to agglo's x-slowest layout, `comps` values a node.
    let comps = if shape.len() == 3 { 1 } else { 3 };
    let mut flat = vec![0.0; raw.len()];
    for ix in 0..nx {
        for iy in 0..ny {
            for iz in 0..nz {
                let (dst, src) = ((ix * ny + iy) * nz + iz, (iz * ny + iy) * nx + ix);
                flat[comps * dst..comps * (dst + 1)].copy_from_slice(&raw[comps * src..comps * (src + 1)]);
            }
        }
    }
    let data = if comps == 1 { GridData::Scalar(flat) } else { GridData::Vector(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()) };
    Ok((geom, time, data))
}

/// Write a particle point set (positions plus per-point attributes).
pub fn write_points(h5: &Path, xmf: &Path, positions: &[[f64; 3]], attributes: &[Attribute], time: Option<f64>) -> Result<(), SchemaError> {
    let n = positions.len();
    for a in attributes {
        check_name(h5, a.name)?;
        if a.name == "position" || a.name == "connectivity" {
            return Err(SchemaError::new(h5, a.name, "\"position\" and \"connectivity\" are reserved for the geometry"));
        }
        if a.values.len() != n {
            return Err(SchemaError::new(h5, a.name, format!("expected {n} values (one per point), found {}", a.values.len())));
        }
    }
    let tmp = atomic_path(h5);
    {
        let f = crate::h5util::create_file(&tmp).map_err(|e| h5_err(h5, "/", e))?;
        let root = f.group("/").map_err(|e| h5_err(h5, "/", e))?;
        write_rows(&root, "position", positions).map_err(|e| h5_err(h5, "position", e))?;
        // Explicit vertex connectivity: without it ParaView's XDMF 3 reader
        // makes the points but no cells, and most representations show nothing.
        let conn: Vec<i64> = (0..n as i64).collect();
        write_vec(&root, "connectivity", &conn).map_err(|e| h5_err(h5, "connectivity", e))?;
        for a in attributes {
            let r = match &a.values {
                Values::Scalar(v) => write_vec(&root, a.name, v).map(|_| ()),
                Values::Int(v) => write_vec(&root, a.name, v).map(|_| ()),
                Values::Vector(v) => write_rows(&root, a.name, v).map(|_| ()),
            };
            r.map_err(|e| h5_err(h5, a.name, e))?;
        }
        f.close().map_err(|e| h5_err(h5, "/", e))?;
    }
    crate::h5util::commit_sealed(&tmp, h5)?;

    let h5name = bare_name(h5);
    let mut xml = String::new();
    xml.push_str("<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n    <Grid Name=\"particles\" GridType=\"Uniform\">\n");
    xml.push_str(&time_xml(time));
    let _ = writeln!(xml, r#"      <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1">"#);
    let _ = writeln!(xml, r#"        <DataItem Dimensions="{n}" NumberType="Int" Precision="8" Format="HDF">{h5name}:/connectivity</DataItem>"#);
    let _ = writeln!(xml, "      </Topology>");
    let _ = writeln!(xml, r#"      <Geometry GeometryType="XYZ">"#);
    let _ = writeln!(xml, r#"        <DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">{h5name}:/position</DataItem>"#);
    let _ = writeln!(xml, "      </Geometry>");
    for a in attributes {
        attr_xml(&mut xml, &h5name, a, &n.to_string(), "Node");
    }
    xml.push_str("    </Grid>\n  </Domain>\n</Xdmf>\n");
    write_text_atomic(xmf, &xml).map_err(|e| SchemaError::new(xmf, "/", format!("cannot write ({e})")))
}
