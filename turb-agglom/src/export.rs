//! Writing generated or grown agglomerates as agglomerate files.
use data_schema::{AgglomerateFile, ContactRecord, Material, Provenance, SchemaError};
use dem::Vec3;
use std::path::Path;

/// Write particles at rest (positions recentred on their centroid), with
/// the given contacts alive and unloaded springs.
pub fn write_at_rest(path: &Path, pos: &[Vec3], contacts: &[[u32; 2]], material: &Material, provenance: Provenance) -> Result<(), SchemaError> {
    let c = dem::agglomerate::centroid(pos);
    let n = pos.len();
    let file = AgglomerateFile {
        position: pos.iter().map(|x| (x - c).into()).collect(),
        velocity: vec![[0.0; 3]; n],
        angular_velocity: vec![[0.0; 3]; n],
        radius: vec![material.radius(); n],
        origin: vec![0; n],
        contacts: contacts.iter().map(|&[i, j]| ContactRecord { i, j, tangential: [0.0; 3], rolling: [0.0; 3], alive: true }).collect(),
        material: *material,
        provenance,
    };
    file.write(path)
}
