//! Field and particle output for ParaView (docs/methods.md §5, "Fields on request"):
//! u, u_rel, ω, ω_rel, |ω_rel| and c on the grid (HDF5 + XDMF), and the
//! particles as a point set with per-particle attributes, at a chosen time.
use crate::runs::{PostError, Run};
use data_schema::xdmf::{read_grid_field, write_grid_fields, write_points, Attribute, GridData, GridGeometry, Values};
use std::path::{Path, PathBuf};

/// A field snapshot of a run.
pub struct FieldSnapshot {
    pub h5: PathBuf,
    pub time: f64,
}

/// The run's field snapshots with their times (from the files).
pub fn field_snapshots(run: &Run) -> Result<Vec<FieldSnapshot>, PostError> {
    let dir = run.path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for name in &run.file.field_files {
        let h5 = dir.join(Path::new(name).with_extension("h5"));
        let f = data_schema::h5util::open(&h5).map_err(|e| PostError::Input(format!("{} lists field file {name}: {e}", run.path.display())))?;
        let time = f
            .attr("time")
            .and_then(|a| a.read_scalar::<f64>())
            .map_err(|_| PostError::Input(format!("{}: /@time: missing attribute (field file written by an older build)", h5.display())))?;
        out.push(FieldSnapshot { h5, time });
    }
    Ok(out)
}

/// The field snapshot nearest to `t`; an error listing the times there are
/// when the run has none.
pub fn field_near(run: &Run, t: f64) -> Result<FieldSnapshot, PostError> {
    let all = field_snapshots(run)?;
    if all.is_empty() {
        return Err(PostError::Input(format!(
            "{}: the run wrote no field snapshots (run shear-collide with --field-times)",
            run.path.display()
        )));
    }
    Ok(all.into_iter().min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs())).unwrap())
}

/// Read a vector or scalar field, checking its kind.
pub fn read_vector(h5: &Path, name: &str) -> Result<(GridGeometry, Vec<[f64; 3]>), PostError> {
    match read_grid_field(h5, name).map_err(|e| PostError::Input(e.to_string()))? {
        (g, _, GridData::Vector(v)) => Ok((g, v)),
        _ => Err(PostError::Input(format!("{}: /{name}: expected a vector field, found a scalar", h5.display()))),
    }
}

pub fn read_scalar(h5: &Path, name: &str) -> Result<(GridGeometry, Vec<f64>), PostError> {
    match read_grid_field(h5, name).map_err(|e| PostError::Input(e.to_string()))? {
        (g, _, GridData::Scalar(v)) => Ok((g, v)),
        _ => Err(PostError::Input(format!("{}: /{name}: expected a scalar field, found a vector", h5.display()))),
    }
}

/// What [`export`] wrote.
pub struct Exported {
    pub field_time: f64,
    pub particle_time: f64,
    pub files: Vec<PathBuf>,
}

/// Write the fields nearest to `t` and the particle snapshot nearest to `t`
/// into `out` as HDF5 + XDMF pairs.
pub fn export(run: &Run, t: f64, out: &Path) -> Result<Exported, PostError> {
    let fs = field_near(run, t)?;
    let (geom, u) = read_vector(&fs.h5, "u")?;
    let (_, u_rel) = read_vector(&fs.h5, "u_rel")?;
    let (_, w_rel) = read_vector(&fs.h5, "omega_rel")?;
    let (_, w_mag) = read_scalar(&fs.h5, "omega_rel_mag")?;
    let (_, c) = read_scalar(&fs.h5, "c")?;
    // The ambient vorticity of u = S y e_x is −S e_z, so ω = ω_rel − S e_z.
    let s = run.file.info.shear_rate;
    let w: Vec<[f64; 3]> = w_rel.iter().map(|v| [v[0], v[1], v[2] - s]).collect();
    std::fs::create_dir_all(out).map_err(|e| PostError::Output(format!("{}: cannot create ({e})", out.display())))?;
    let stem = format!("t{:08.3}", fs.time);
    let (fh5, fxmf) = (out.join(format!("fields_{stem}.h5")), out.join(format!("fields_{stem}.xmf")));
    let attrs = [
        Attribute { name: "u", values: Values::Vector(&u) },
        Attribute { name: "u_rel", values: Values::Vector(&u_rel) },
        Attribute { name: "omega", values: Values::Vector(&w) },
        Attribute { name: "omega_rel", values: Values::Vector(&w_rel) },
        Attribute { name: "omega_rel_mag", values: Values::Scalar(&w_mag) },
        Attribute { name: "c", values: Values::Scalar(&c) },
    ];
    write_grid_fields(&fh5, &fxmf, &geom, &attrs, Some(fs.time)).map_err(|e| PostError::Output(e.to_string()))?;

    let snap = run.snapshot_near(t);
    let origin: Vec<i64> = snap.origin.iter().map(|&o| o as i64).collect();
    let speed: Vec<f64> = snap.velocity.iter().map(crate::diag::norm3).collect();
    let pstem = format!("t{:08.3}", snap.time);
    let (ph5, pxmf) = (out.join(format!("particles_{pstem}.h5")), out.join(format!("particles_{pstem}.xmf")));
    let mut pattrs = vec![
        Attribute { name: "origin", values: Values::Int(&origin) },
        Attribute { name: "agglomerate", values: Values::Int(&snap.agglomerate) },
        Attribute { name: "compressive_force", values: Values::Scalar(&snap.compressive_force) },
        Attribute { name: "velocity", values: Values::Vector(&snap.velocity) },
        Attribute { name: "speed", values: Values::Scalar(&speed) },
    ];
    let slip_mag: Vec<f64> = snap.slip.iter().map(crate::diag::norm3).collect();
    let coord: Vec<i64> = snap.coordination.iter().map(|&c| c as i64).collect();
    if !snap.slip.is_empty() {
        pattrs.push(Attribute { name: "slip", values: Values::Vector(&snap.slip) });
        pattrs.push(Attribute { name: "slip_mag", values: Values::Scalar(&slip_mag) });
        pattrs.push(Attribute { name: "coordination", values: Values::Int(&coord) });
        pattrs.push(Attribute { name: "radius", values: Values::Scalar(&snap.radius) });
    }
    write_points(&ph5, &pxmf, &snap.position, &pattrs, Some(snap.time)).map_err(|e| PostError::Output(e.to_string()))?;
    Ok(Exported { field_time: fs.time, particle_time: snap.time, files: vec![fxmf, fh5, pxmf, ph5] })
}
