//! Particles in the spectral box, two-way coupled (docs/methods.md §2, §3).
//!
//! Per fluid step, at the first RK stage, on the grid of that stage (node
//! j at `j Δx + s`, s the phase shift), the shared exchange
//! [`dem::coupling::Exchange`]: blob stencils, concentration, u, ω, ε at
//! the particles, the DEM over Δt with the fluid forces held, and the
//! reaction spread back as a body force per unit mass onto the same grid,
//! which the solver transforms and holds over the step's four stages.
//! Blob radius `R = blob_radius · Δx` (config `blob_radius`, default 1).
use crate::spectral::{Coupling, BOX};
use dem::coupling::Exchange;
use dem::fluid_force::FluidForceModel;
use dem::grid::UniformGrid;
use dem::{ContactModel, DemSystem, Domain, Particles, Vec3};

/// Relative speed that sets the collision sub-step (as in stage 2).
pub const IMPACT_SPEED: f64 = 2.0;

/// Fluid steps between renumberings of the particles in space order
/// ([`DemSystem::reorder`]): grown agglomerates join particles seeded far
/// apart, and numbered as seeded their contacts read particle data from
/// all over memory (the DEM bench's shuffled clusters: 1.4× the time per
/// contact). A particle moves about u′Δt ≈ 0.23 d per fluid step at 64³
/// (u′ = 1.32, Δt = 7.0e-3), but its neighbours move with it, so the order
/// stays local for many steps. A renumbering of 48,000 particles takes
/// about 45 ms (the DEM bench), some 3 % of one late-growth 64³ fluid step
/// (1.6 s on one thread), once every 25 steps.
pub const REORDER_EVERY: u64 = 25;

pub struct ParticleCoupling {
    pub dem: DemSystem,
    pub fluid: FluidForceModel,
    pub two_way: bool,
    pub exchange: Exchange,
    /// Fluid steps taken with particles (part of the state: checkpointed,
    /// so a resumed run renumbers at the same steps).
    pub steps: u64,
}

impl ParticleCoupling {
    pub fn new(particles: Particles, material: data_schema::Material, grid: usize, nu: f64, two_way: bool, blob_radius: f64, forces: data_schema::SecondaryForces) -> Self {
        let model = ContactModel::new(material);
        let dem = DemSystem::new(particles, model, Domain::periodic_cube(BOX), 0.5 * material.diameter);
        let g = UniformGrid::periodic_cube(grid, BOX);
        let exchange = Exchange::new(g, blob_radius * g.spacing[0], dem.len(), Exchange::collision_dt(&model, IMPACT_SPEED));
        Self { fluid: FluidForceModel::with(nu * material.density_fluid, material.density_fluid, forces), two_way, exchange, dem, steps: 0 }
    }

    /// Collision sub-step length.
    pub fn collision_dt(&self) -> f64 {
        self.exchange.collision_step()
    }

    /// Fluid velocity at the particles from an unshifted physical field.
    pub fn velocity_at(&mut self, u: [&[f64]; 3]) -> Vec<Vec3> {
        self.exchange.velocity_at(&self.dem.particles.pos, u)
    }
}

impl Coupling for ParticleCoupling {
    fn sample_and_advance(&mut self, shift: [f64; 3], u: [&[f64]; 3], w: [&[f64]; 3], accel: Option<[&[f64]; 3]>, dt: f64) -> Result<(), String> {
        // Between particle steps: the exchange's per-particle arrays of
        // the last step are spent, this step's are formed below.
        if self.steps.is_multiple_of(REORDER_EVERY) {
            let order = self.dem.space_order(2.0 * self.dem.model.material.diameter);
            self.dem.reorder(&order);
        }
        self.steps += 1;
        self.exchange.advance_particles(&mut self.dem, &self.fluid, Vec3::from(shift), u, w, accel, dt).map_err(|e| e.to_string())
    }

    fn needs_acceleration(&self) -> bool {
        self.fluid.forces.need_acceleration()
    }

    fn spread(&mut self, out: [&mut [f64]; 3]) -> bool {
        if !self.two_way {
            return false;
        }
        self.exchange.spread_reaction(self.fluid.density, out);
        true
    }

    fn force_rows(&mut self) -> Option<dem::coupling::PlaneRows<'_, 3>> {
        self.two_way.then(|| self.exchange.reaction_rows(self.fluid.density))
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
