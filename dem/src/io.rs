//! Conversions between the agglomerate file (`data-schema`) and the DEM
//! state, so every stage reads and writes agglomerates the same way.
use crate::history::PairState;
use crate::integrate::DemSystem;
use crate::particles::Particles;
use crate::Vec3;
use data_schema::{AgglomerateFile, ContactRecord, Provenance};

/// Particles (masses from the file's material) and the stored contacts.
pub fn particles_from_file(f: &AgglomerateFile) -> (Particles, Vec<([u32; 2], PairState)>) {
    let mut p = Particles::default();
    for k in 0..f.len() {
        p.push(Vec3::from(f.position[k]), f.radius[k], &f.material, f.origin[k]);
        p.vel[k] = Vec3::from(f.velocity[k]);
        p.omega[k] = Vec3::from(f.angular_velocity[k]);
    }
    let contacts = f
        .contacts
        .iter()
        .map(|c| ([c.i, c.j], PairState { xi_s: Vec3::from(c.tangential), xi_r: Vec3::from(c.rolling), alive: c.alive, jkr_cache: 0.0 }))
        .collect();
    (p, contacts)
}

/// The system's particles and live contacts as an agglomerate file.
pub fn system_to_file(sys: &DemSystem, provenance: Provenance) -> AgglomerateFile {
    let p = &sys.particles;
    let v3 = |v: &[Vec3]| -> Vec<[f64; 3]> { v.iter().map(|x| [x.x, x.y, x.z]).collect() };
    AgglomerateFile {
        position: v3(&p.pos),
        velocity: v3(&p.vel),
        angular_velocity: v3(&p.omega),
        radius: p.radius.clone(),
        origin: p.origin.clone(),
        contacts: sys
            .live_contacts()
            .into_iter()
            .map(|([i, j], s)| ContactRecord { i, j, tangential: s.xi_s.into(), rolling: s.xi_r.into(), alive: s.alive })
            .collect(),
        material: sys.model.material,
        provenance,
    }
}
