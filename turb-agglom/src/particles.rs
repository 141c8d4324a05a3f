//! Particles in the spectral box, two-way coupled (METHODS.md §2, §3).
//!
//! Per fluid step, at the first RK stage, on the grid of that stage (node
//! j at `j Δx + s`, s the phase shift): the blob stencils at the particle
//! positions; the particle concentration spread from their volumes
//! (ε = 1 − c at the particles); u, ω, ε interpolated; the DEM advanced over
//! Δt in collision sub-steps with the fluid forces held; the impulse each
//! particle received from the fluid, J, spread back as the body force
//! `−J/(Δt ρf)` per unit mass onto the same grid (conservative: the grid
//! sum of the force equals `−ΣJ/Δt`), which the solver transforms and holds
//! over the step's four stages. Blob radius R = Δx, support 3R.
use crate::spectral::{Coupling, BOX};
use dem::coupling::BlobSpreader;
use dem::fluid_force::FluidForceModel;
use dem::grid::UniformGrid;
use dem::{ContactModel, DemSystem, Domain, FluidSample, Particles, Vec3};

/// Relative speed that sets the collision sub-step (as in stage 2).
pub const IMPACT_SPEED: f64 = 2.0;

pub struct ParticleCoupling {
    pub dem: DemSystem,
    pub fluid: FluidForceModel,
    pub two_way: bool,
    spreader: BlobSpreader,
    dt_c: f64,
    /// Collision sub-steps of the last step.
    pub n_sub: usize,
    samples: Vec<FluidSample>,
    pub impulse: Vec<Vec3>,
    shifted: Vec<Vec3>,
    v_in: Vec<f64>,
    /// u, ω and c at the particles (scratch); the impulse components.
    at7: [Vec<f64>; 7],
    conc: Vec<f64>,
    dt: f64,
    /// Mean |v − u| over the particles at the start of the last step.
    pub mean_slip: f64,
    /// Accumulated wall time: blob sampling, DEM, spreading (for `make bench`).
    pub timing: [f64; 3],
}

impl ParticleCoupling {
    pub fn new(particles: Particles, material: data_schema::Material, grid: usize, nu: f64, two_way: bool) -> Self {
        let model = ContactModel::new(material);
        let dem = DemSystem::new(particles, model, Domain::periodic_cube(BOX), 0.5 * material.diameter);
        let g = UniformGrid::periodic_cube(grid, BOX);
        let spreader = BlobSpreader::new(g, g.spacing[0], 3.0);
        let dt_c = model.collision_time_step(material.radius(), material.particle_mass(), IMPACT_SPEED, 30.0);
        let n = dem.len();
        Self {
            fluid: FluidForceModel::new(nu * material.density_fluid, material.density_fluid),
            two_way,
            spreader,
            dt_c,
            n_sub: 0,
            samples: vec![FluidSample::default(); n],
            impulse: vec![Vec3::zeros(); n],
            shifted: vec![Vec3::zeros(); n],
            v_in: vec![0.0; n],
            at7: std::array::from_fn(|_| vec![0.0; n]),
            conc: dem::mem::field_vec(g.len(), 0.0),
            dt: 0.0,
            mean_slip: 0.0,
            timing: [0.0; 3],
            dem,
        }
    }

    /// Collision sub-step length.
    pub fn collision_dt(&self) -> f64 {
        self.dt_c
    }

    /// Fluid velocity at the particles from an unshifted physical field.
    pub fn velocity_at(&mut self, u: [&[f64]; 3]) -> Vec<Vec3> {
        self.spreader.prepare(&self.dem.particles.pos);
        let [a, b, c, ..] = &mut self.at7;
        self.spreader.interpolate_many(u, [a, b, c]);
        (0..self.dem.len()).map(|i| Vec3::new(self.at7[0][i], self.at7[1][i], self.at7[2][i])).collect()
    }
}

impl Coupling for ParticleCoupling {
    fn sample_and_advance(&mut self, shift: [f64; 3], u: [&[f64]; 3], w: [&[f64]; 3], dt: f64) -> Result<(), String> {
        let n = self.dem.len();
        let t0 = std::time::Instant::now();
        let s = Vec3::from(shift);
        for (y, x) in self.shifted.iter_mut().zip(&self.dem.particles.pos) {
            *y = x - s;
        }
        self.spreader.prepare(&self.shifted);
        // Concentration from the particle volumes, then u, ω and c at the
        // particles in one pass.
        for (v, r) in self.v_in.iter_mut().zip(&self.dem.particles.radius) {
            *v = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        }
        self.spreader.spread(&self.v_in, &mut self.conc);
        {
            let [a, b, c, d, e, f, g] = &mut self.at7;
            self.spreader.interpolate_many([u[0], u[1], u[2], w[0], w[1], w[2], &self.conc], [a, b, c, d, e, f, g]);
        }
        for (i, smp) in self.samples.iter_mut().enumerate() {
            smp.u = Vec3::new(self.at7[0][i], self.at7[1][i], self.at7[2][i]);
            smp.vorticity = Vec3::new(self.at7[3][i], self.at7[4][i], self.at7[5][i]);
            smp.void_fraction = (1.0 - self.at7[6][i]).max(0.05);
        }
        let t1 = std::time::Instant::now();
        self.timing[0] += (t1 - t0).as_secs_f64();
        self.mean_slip = self.dem.particles.vel.iter().zip(&self.samples).map(|(v, s)| (v - s.u).norm()).sum::<f64>() / n.max(1) as f64;
        self.n_sub = (dt / self.dt_c).ceil().max(1.0) as usize;
        self.dt = dt;
        self.dem.advance(dt, self.n_sub, Some((&self.fluid, &self.samples)), Some(&mut self.impulse));
        self.timing[1] += t1.elapsed().as_secs_f64();
        if let Some(i) = self.dem.particles.vel.iter().position(|v| !(v.norm() <= crate::sim::BLOW_UP_SPEED)) {
            let x = self.dem.particles.pos[i];
            return Err(format!("particle {i} velocity {:?} at ({:.4}, {:.4}, {:.4})", self.dem.particles.vel[i], x.x, x.y, x.z));
        }
        Ok(())
    }

    fn spread(&mut self, out: [&mut [f64]; 3]) -> bool {
        if !self.two_way {
            return false;
        }
        let t0 = std::time::Instant::now();
        let scale = -1.0 / (self.dt * self.fluid.density);
        for (i, j) in self.impulse.iter().enumerate() {
            for c in 0..3 {
                self.at7[c][i] = j[c] * scale;
            }
        }
        let [o0, o1, o2] = out;
        let [a, b, c, ..] = &self.at7;
        self.spreader.spread_many([a, b, c], [o0, o1, o2]);
        self.timing[2] += t0.elapsed().as_secs_f64();
        true
    }
}

/// `count` particles of the material placed uniformly at random in the
/// box, no two closer than 1.05 d (no contacts at the start).
pub fn seed_particles(count: usize, material: &data_schema::Material, seed: u64) -> Result<Particles, String> {
    let d = material.diameter;
    let min = 1.05 * d;
    let cells = (BOX / min).floor().max(1.0) as usize;
    let h = BOX / cells as f64;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); cells * cells * cells];
    let cell = |x: f64| ((x / h) as usize).min(cells - 1);
    let domain = Domain::periodic_cube(BOX);
    let mut rng = dem::rng::Rng::new(seed);
    let mut p = Particles::default();
    let mut attempts = 0usize;
    while p.len() < count {
        attempts += 1;
        if attempts > 50 * count + 1000 {
            return Err(format!("could not place {count} particles of diameter {d} without overlap in the box (placed {})", p.len()));
        }
        let x = Vec3::new(rng.uniform() * BOX, rng.uniform() * BOX, rng.uniform() * BOX);
        let (cx, cy, cz) = (cell(x.x) as i64, cell(x.y) as i64, cell(x.z) as i64);
        let mut free = true;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let w = |c: i64| c.rem_euclid(cells as i64) as usize;
                    for &j in &grid[(w(cx + dx) * cells + w(cy + dy)) * cells + w(cz + dz)] {
                        if domain.minimal_image(p.pos[j as usize] - x).norm() < min {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            grid[(cx as usize * cells + cy as usize) * cells + cz as usize].push(p.len() as u32);
            p.push(x, material.radius(), material, 0);
        }
    }
    Ok(p)
}
