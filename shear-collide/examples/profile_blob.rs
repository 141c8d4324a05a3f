//! Time the blob exchange's grid passes on stage 2's grid with the G3 pair's
//! positions at the default coupling (development aid): the ten-field
//! interpolation, the three-value reaction spread and the concentration.
//! `cargo run --release -p shear-collide --example profile_blob [N] [reps]`.
use dem::coupling::blob::BlobSpreader;
use shear_collide::flow::FlowParams;
use shear_collide::operators::ShearGrid;
use shear_collide::run::{Kind, RunConfig, Simulation};
use std::time::Instant;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(128);
    let reps: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let g3 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/agglomerates/G3.h5");
    let cfg = RunConfig {
        case: "profile".into(),
        kind: Kind::Pair,
        agglomerate: g3,
        agglomerate_b: None,
        orientation: None,
        ad: 778.0,
        da_over_rg0: 0.61,
        x0: None,
        x0_offset: None,
        grid: n,
        flow: FlowParams::study(),
        t_end: 1.0,
        diag_every: 1.0,
        snapshot_every: 1.0,
        field_times: vec![],
        out: std::env::temp_dir().join(format!("agglo-profile-blob-{}", std::process::id())),
        young: None,
        theta_crit: None,
        friction: None,
        sliding_stiffness: Default::default(),
        sampling: Default::default(),
        blob_radius: None,
        forces: data_schema::SecondaryForces::ALL,
        initial_state: data_schema::InitialState::AsGrown,
        rg0_over_d: None,
    };
    let r = cfg.blob_radius_dx();
    let sim = Simulation::new(cfg).expect("simulation");
    let grid = ShearGrid::cube(n).unwrap().uniform_grid();
    let pos = sim.dem.particles.pos.clone();
    let np = pos.len();
    let mut sp = BlobSpreader::new(grid, r * grid.spacing[0], 3.0);
    let fields: Vec<Vec<f64>> = (0..10).map(|c| (0..grid.len()).map(|q| ((q * (c + 3)) % 101) as f64 * 0.01).collect()).collect();
    let vals: Vec<Vec<f64>> = (0..3).map(|c| (0..np).map(|p| ((p * (c + 2)) % 13) as f64).collect()).collect();
    let mut out = vec![vec![0.0; np]; 10];
    let mut grids = vec![vec![0.0; grid.len()]; 3];
    let time = |name: &str, f: &mut dyn FnMut()| {
        f();
        let t0 = Instant::now();
        for _ in 0..reps {
            f();
        }
        println!("{name:<34} {:8.2} ms", t0.elapsed().as_secs_f64() * 1e3 / reps as f64);
    };
    println!("{n}³, {np} particles, blob {r:.2} Δx, {} threads", rayon::current_num_threads());
    time("prepare", &mut || {
        sp.prepare(&pos);
    });
    time("interpolate_many (10 fields)", &mut || {
        let [a, b, c, d, e, f, g, h, i, j] = &mut out[..] else { unreachable!() };
        sp.interpolate_many(std::array::from_fn(|q| fields[q].as_slice()), [a, b, c, d, e, f, g, h, i, j]);
    });
    time("spread_many (3 values)", &mut || {
        let [a, b, c] = &mut grids[..] else { unreachable!() };
        sp.spread_many([&vals[0], &vals[1], &vals[2]], [a, b, c]);
    });
    time("spread (1 value)", &mut || {
        sp.spread(&vals[0], &mut grids[0]);
    });
    let sg = ShearGrid::cube(n).unwrap();
    let u: [Vec<f64>; 3] = std::array::from_fn(|c| fields[c].clone());
    let mut w: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
    time("vorticity (whole grid)", &mut || shear_collide::operators::vorticity(&sg, &u, &mut w));
    let mut slabs = vec![false; grid.n[0]];
    let reach = (dem::coupling::BLOB_CUTOFF * r + 2.0) * grid.spacing[0];
    dem::coupling::accel::slabs_reached(&grid, pos.iter().map(|x| x.x), reach, &mut slabs);
    println!("x slabs reached: {} of {}", slabs.iter().filter(|&&b| b).count(), grid.n[0]);
    let mut prev: [Vec<f64>; 3] = std::array::from_fn(|c| fields[c + 3].clone());
    let mut acc: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
    time("Du/Dt (slabs reached)", &mut || {
        let [a0, a1, a2] = &mut acc;
        let [p0, p1, p2] = &mut prev;
        dem::coupling::accel::backward_acceleration(&grid, [&u[0], &u[1], &u[2]], [p0, p1, p2], 100.0, Some(&slabs), [a0, a1, a2]);
    });
    // A digest of the outputs, to compare builds bit for bit.
    let digest = |v: &[f64]| v.iter().fold(0u64, |h, x| h.rotate_left(5) ^ x.to_bits());
    let d_out = out.iter().fold(0u64, |h, v| h.rotate_left(7) ^ digest(v));
    let d_grid = grids.iter().fold(0u64, |h, v| h.rotate_left(7) ^ digest(v));
    println!("digest interpolation {d_out:016x} spread {d_grid:016x}");
}
