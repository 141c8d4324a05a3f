//! Two loose adhesive clusters collide in vacuum (no fluid): the DEM core on
//! its own, and the embedded default of `make demo` until the stage tools
//! land. Writes the final state as an agglomerate file (origin labels kept)
//! and as a ParaView point set (`particles.xmf`) with origin, agglomerate
//! label, compressive force and speed per particle.
//!
//! cargo run --release -p dem --example collide -- --out demo-out
use clap::Parser;
use data_schema::xdmf::{write_points, Attribute, Values};
use data_schema::{AgglomerateFile, Material, Provenance};
use dem::agglomerate::agglomerates;
use dem::cluster::random_attachment;
use dem::{ContactModel, DemSystem, Domain, Particles, Vec3};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, serde::Serialize)]
#[command(about = "Collide two loose adhesive clusters in vacuum and write the result (agglomerate file + ParaView point set)")]
struct Args {
    /// Agglomerate file to collide two copies of (e.g. from `turb-agglom synth`);
    /// without it, a loose random-attachment cluster of --n particles.
    #[arg(long)]
    agglomerate: Option<PathBuf>,
    /// Particles per cluster (without --agglomerate).
    #[arg(long, default_value_t = 150)]
    n: usize,
    /// Relative approach speed.
    #[arg(long, default_value_t = 0.5)]
    speed: f64,
    /// Impact parameter as a fraction of the clusters' Rg.
    #[arg(long, default_value_t = 0.5)]
    offset: f64,
    /// Surface energy γ (default: the agglomerate file's, or 0.0192).
    #[arg(long)]
    gamma: Option<f64>,
    /// Simulated time after first contact.
    #[arg(long, default_value_t = 0.4)]
    time: f64,
    /// Seed of the cluster generator.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Output folder.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
}

fn main() {
    let a = Args::parse();
    if a.n < 2 || !(a.speed > 0.0) || !(a.time > 0.0) || !(a.gamma.unwrap_or(0.0) >= 0.0) {
        eprintln!("collide: need --n >= 2, --speed > 0, --time > 0, --gamma >= 0");
        std::process::exit(2);
    }
    if let Err(e) = std::fs::create_dir_all(&a.out) {
        eprintln!("collide: cannot create {}: {e}", a.out.display());
        std::process::exit(1);
    }
    let (material, one) = match &a.agglomerate {
        Some(path) => {
            let f = AgglomerateFile::read(path).unwrap_or_else(|e| {
                eprintln!("collide: {e}");
                std::process::exit(2)
            });
            let material = Material { surface_energy: a.gamma.unwrap_or(f.material.surface_energy), ..f.material };
            let (mut one, _) = dem::io::particles_from_file(&f);
            let c = dem::agglomerate::centroid(&one.pos);
            one.pos.iter_mut().for_each(|x| *x -= c);
            (material, one)
        }
        None => {
            let material = Material { surface_energy: a.gamma.unwrap_or(0.0192), ..Material::default() };
            (material, random_attachment(a.n, &material, a.seed))
        }
    };
    let rg = dem::agglomerate::radius_of_gyration(&one.pos);
    let extent = one.pos.iter().map(|x| x.norm()).fold(0.0, f64::max) + material.radius();
    let mut p = Particles::default();
    for (origin, sign) in [(0u32, -1.0), (1, 1.0)] {
        for x in &one.pos {
            // Second copy: mirrored, so the two are not identical in contact geometry.
            let y = if origin == 0 { *x } else { Vec3::new(-x.x, x.y, -x.z) };
            let c = Vec3::new(sign * (extent + 0.01), -sign * 0.5 * a.offset * rg, 0.0);
            p.push(y + c, material.radius(), &material, origin);
            *p.vel.last_mut().unwrap() = Vec3::new(-sign * 0.5 * a.speed, 0.0, 0.0);
        }
    }
    let model = ContactModel::new(material);
    let h = model.collision_time_step(material.radius(), material.particle_mass(), a.speed, 40.0);
    // Free flight until first contact between the copies, then `time` more.
    let t_flight = 2.0 * (extent + 0.01) / a.speed;
    let max_steps = ((t_flight + a.time) / h).ceil() as usize;
    let mut sys = DemSystem::new(p, model, Domain::open(), 0.1 * material.radius());
    println!("collide: 2 × {} particles (Rg/d = {:.2}), γ = {}, v_rel = {}, collision step {:.2e}", one.len(), rg / material.diameter, material.surface_energy, a.speed, h);
    let start = Instant::now();
    let cross_contacts = |sys: &DemSystem| sys.contact_edges().iter().filter(|[i, j]| sys.particles.origin[*i as usize] != sys.particles.origin[*j as usize]).count();
    let mut t_contact = None;
    let mut next_report = 0.0;
    for _ in 0..max_steps {
        sys.advance(h, 1, None, None);
        if t_contact.is_none() && cross_contacts(&sys) > 0 {
            t_contact = Some(sys.time);
            next_report = sys.time;
            println!("  first contact at t = {:.4}", sys.time);
        }
        if let Some(t0) = t_contact {
            if sys.time >= next_report {
                println!("  t = {:.4}  contacts = {:5}  cross-origin contacts = {:4}  KE = {:.3e}", sys.time, sys.pairs.alive_count(), cross_contacts(&sys), sys.particles.kinetic_energy());
                next_report += a.time / 8.0;
            }
            if sys.time >= t0 + a.time {
                break;
            }
        }
    }
    if t_contact.is_none() {
        println!("  the clusters missed each other (offset too large?)");
    }
    let wall = start.elapsed().as_secs_f64();

    let edges = sys.contact_edges();
    let (labels, stats) = agglomerates(&sys.particles.pos, &edges, &sys.domain);
    let mut sizes: Vec<usize> = stats.iter().map(|s| s.n).collect();
    sizes.sort_unstable_by(|x, y| y.cmp(x));
    let lone = labels.iter().filter(|&&l| l < 0).count();
    let outcome = match stats.len() {
        1 => "merger",
        2 => "bounce",
        _ => "fragmentation",
    };
    println!("result: {} agglomerate(s) of sizes {sizes:?}, {lone} lone particle(s): {outcome}; wall time {wall:.2} s", stats.len());
    for s in &stats {
        let from1 = s.members.iter().filter(|&&i| sys.particles.origin[i] == 1).count();
        println!("  agglomerate {}: N = {}, Rg/d = {:.2}, coordination = {:.2}, from origin 0: {}, from origin 1: {from1}", s.label, s.n, s.rg / material.diameter, s.coordination, s.n - from1);
    }

    // Agglomerate file of the final state.
    let prov = Provenance { tool: "dem/examples/collide".into(), version: env!("CARGO_PKG_VERSION").into(), config: serde_json::to_string(&a).unwrap_or_default(), sim_time: sys.time };
    let file = dem::io::system_to_file(&sys, prov);
    let p = &sys.particles;
    let agg_path = a.out.join("collision.h5");
    if let Err(e) = file.write(&agg_path) {
        eprintln!("collide: {e}");
        std::process::exit(1);
    }
    let origin: Vec<i64> = p.origin.iter().map(|&o| o as i64).collect();
    let compressive = sys.compressive_force();
    let speed: Vec<f64> = p.vel.iter().map(|v| v.norm()).collect();
    let (h5, xmf) = (a.out.join("particles.h5"), a.out.join("particles.xmf"));
    let attrs = [
        Attribute { name: "origin", values: Values::Int(&origin) },
        Attribute { name: "agglomerate", values: Values::Int(&labels) },
        Attribute { name: "compressive_force", values: Values::Scalar(&compressive) },
        Attribute { name: "speed", values: Values::Scalar(&speed) },
    ];
    if let Err(e) = write_points(&h5, &xmf, &file.position, &attrs, Some(sys.time)) {
        eprintln!("collide: {e}");
        std::process::exit(1);
    }
    println!("wrote {} (agglomerate file) and {} (open in ParaView)", agg_path.display(), xmf.display());
}
