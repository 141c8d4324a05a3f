//! End to end through `dem` and `data-schema`: two adhesive clusters collide
//! in vacuum, the result is written as an agglomerate file and read back.
use data_schema::{AgglomerateFile, Material, Provenance};
use dem::agglomerate::{agglomerates, label};
use dem::cluster::random_attachment;
use dem::{ContactModel, DemSystem, Domain, Particles, Vec3};

#[test]
fn two_clusters_collide_stick_and_round_trip_through_the_file() {
    let m = Material { surface_energy: 0.0192, ..Material::default() };
    let one = random_attachment(60, &m, 11);
    let extent = one.pos.iter().map(|x| x.norm()).fold(0.0, f64::max) + m.radius();
    let mut p = Particles::default();
    for (origin, sign) in [(0u32, -1.0), (1, 1.0)] {
        for x in &one.pos {
            p.push(x + Vec3::new(sign * (extent + 0.002), 0.0, 0.0), m.radius(), &m, origin);
            *p.vel.last_mut().unwrap() = Vec3::new(-sign * 0.1, 0.0, 0.0);
        }
    }
    let model = ContactModel::new(m);
    let h = model.collision_time_step(m.radius(), m.particle_mass(), 0.2, 40.0);
    let mut sys = DemSystem::new(p, model, Domain::open(), 0.1 * m.radius());
    let p0 = sys.particles.momentum();
    let t_end = 2.0 * (extent + 0.002) / 0.2 + 0.3;
    while sys.time < t_end {
        sys.advance(h, 4, None, None);
    }
    // Internal forces only: momentum is conserved to round-off.
    let dp = (sys.particles.momentum() - p0).norm();
    assert!(dp < 1e-15, "momentum drift {dp}");
    let edges = sys.contact_edges();
    let cross = edges.iter().filter(|[i, j]| sys.particles.origin[*i as usize] != sys.particles.origin[*j as usize]).count();
    assert!(cross > 0, "the clusters touched and stuck");

    let file = dem::io::system_to_file(&sys, Provenance { tool: "test".into(), version: "0".into(), config: "{}".into(), sim_time: sys.time });
    let dir = std::env::temp_dir().join(format!("agglo-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("collision.h5");
    file.write(&path).unwrap();
    let back = AgglomerateFile::read(&path).unwrap();
    assert_eq!(back, file);
    // The graph in the file labels the same agglomerates as the live system.
    let file_edges: Vec<[u32; 2]> = back.contacts.iter().filter(|c| c.alive).map(|c| [c.i, c.j]).collect();
    assert_eq!(label(back.len(), &file_edges), label(sys.len(), &edges));
    let (_, stats) = agglomerates(&sys.particles.pos, &edges, &sys.domain);
    assert!(stats.iter().any(|s| s.n >= 100), "a merged agglomerate holds most particles: {:?}", stats.iter().map(|s| s.n).collect::<Vec<_>>());
}
