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

/// Store the DEM state needed for a bitwise resume in a checkpoint:
/// positions, velocities, angular velocities, the current contact forces
/// and torques, the live contacts with their springs and JKR warm starts,
/// the DEM clock.
pub fn save_state(sys: &DemSystem, c: &mut data_schema::Checkpoint) {
    let flat = |v: &[Vec3]| -> Vec<f64> { v.iter().flat_map(|x| [x.x, x.y, x.z]).collect() };
    c.f64s.insert("pos".into(), flat(&sys.particles.pos));
    c.f64s.insert("vel".into(), flat(&sys.particles.vel));
    c.f64s.insert("omega".into(), flat(&sys.particles.omega));
    c.f64s.insert("contact_force".into(), flat(&sys.contact_force));
    c.f64s.insert("contact_torque".into(), flat(&sys.contact_torque));
    let live = sys.live_contacts();
    c.u32s.insert("pairs".into(), live.iter().flat_map(|(p, _)| *p).collect());
    c.f64s.insert("xi_s".into(), live.iter().flat_map(|(_, s)| [s.xi_s.x, s.xi_s.y, s.xi_s.z]).collect());
    c.f64s.insert("xi_r".into(), live.iter().flat_map(|(_, s)| [s.xi_r.x, s.xi_r.y, s.xi_r.z]).collect());
    c.f64s.insert("jkr_cache".into(), live.iter().map(|(_, s)| s.jkr_cache).collect());
    c.scalars.insert("dem_time".into(), sys.time);
    c.scalars.insert("forces_current".into(), sys.forces_current as u8 as f64);
    if sys.pairs.built_for(sys.len()) {
        // Where the neighbour list was built: the resumed run rebuilds the
        // same list and so rebuilds it at the same sub-steps (the free
        // path's stretches, and with them its round-off, follow them).
        let r: Vec<Vec3> = (0..sys.len()).map(|i| sys.pairs.reference_position(i)).collect();
        c.f64s.insert("pair_list_reference".into(), flat(&r));
    }
}

/// Unflatten xyz triples.
pub fn unflat(v: &[f64]) -> Vec<Vec3> {
    v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
}

/// Restore what [`save_state`] stored into a system with the same
/// particles (count, radii, masses); the neighbour list is rebuilt with
/// only the stored contacts alive. Errors name the checkpoint and array.
pub fn restore_state(sys: &mut DemSystem, c: &data_schema::Checkpoint, path: &std::path::Path) -> Result<(), String> {
    let bad = |e: data_schema::SchemaError| e.to_string();
    let n = sys.len();
    sys.particles.pos = unflat(c.f64s(path, "pos", Some(3 * n)).map_err(bad)?);
    sys.particles.vel = unflat(c.f64s(path, "vel", Some(3 * n)).map_err(bad)?);
    sys.particles.omega = unflat(c.f64s(path, "omega", Some(3 * n)).map_err(bad)?);
    sys.contact_force = unflat(c.f64s(path, "contact_force", Some(3 * n)).map_err(bad)?);
    sys.contact_torque = unflat(c.f64s(path, "contact_torque", Some(3 * n)).map_err(bad)?);
    let pairs = c.u32s(path, "pairs", None).map_err(bad)?;
    let m = pairs.len() / 2;
    let xs = unflat(c.f64s(path, "xi_s", Some(3 * m)).map_err(bad)?);
    let xr = unflat(c.f64s(path, "xi_r", Some(3 * m)).map_err(bad)?);
    let jc = c.f64s(path, "jkr_cache", Some(m)).map_err(bad)?;
    let hist: Vec<([u32; 2], PairState)> = (0..m).map(|k| ([pairs[2 * k], pairs[2 * k + 1]], PairState { xi_s: xs[k], xi_r: xr[k], alive: true, jkr_cache: jc[k] })).collect();
    // Only the stored pairs become alive (the list's live contacts belong
    // to the positions before the restore). The list is built where the
    // saved run built it, when the checkpoint says (older ones do not:
    // then at the current positions, and the resumed run equals the
    // uninterrupted one to round-off only).
    let built_at = if c.f64s.contains_key("pair_list_reference") {
        let mut at = sys.particles.clone();
        at.pos = unflat(c.f64s(path, "pair_list_reference", Some(3 * n)).map_err(bad)?);
        Some(at)
    } else {
        None
    };
    sys.pairs
        .rebuild_with_history(built_at.as_ref().unwrap_or(&sys.particles), &sys.domain, &sys.model, &hist)
        .map_err(|pr| format!("{}: stored contact {pr:?} is not a neighbour pair", path.display()))?;
    sys.time = c.scalar(path, "dem_time").map_err(bad)?;
    sys.forces_current = c.scalar(path, "forces_current").map_err(bad)? != 0.0;
    Ok(())
}
