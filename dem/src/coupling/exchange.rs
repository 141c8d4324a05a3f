//! The particle–fluid exchange of one fluid step (docs/methods.md §3), the same
//! for both stages.
//!
//! Per fluid step Δt, on the grid the stage supplies (periodic or walled,
//! nodes shifted by `s` or not):
//! 1. blob stencils at the particle positions `x − s` ([`BlobSpreader::prepare`]);
//! 2. the particle concentration `c` spread from the particle volumes;
//! 3. `u`, `ω`, `c` and, when the stage gives it (the pressure-gradient and
//!    added-mass forces need it), the fluid acceleration `Du/Dt`
//!    interpolated at each particle in one pass, and the void fraction
//!    `ε = max(1 − c, MIN_VOID_FRACTION)`; with [`FluidSampling::Centroid`]
//!    `u`, `ω` and `Du/Dt` are instead interpolated trilinearly at the
//!    particle centres ([`super::trilinear`]) and only `c` with the blob;
//! 4. the DEM advanced over Δt in `⌈Δt/Δt_c⌉` collision sub-steps with the
//!    fluid forces held ([`DemSystem::advance`]), which returns the impulse
//!    `J` the fluid gave each particle;
//! 5. the reaction `−J/(Δt ρf)` per unit mass spread back onto the grid
//!    ([`Exchange::spread_reaction`]; conservative: the grid sum of the
//!    force density times the cell volume is `−ΣJ/(Δt ρf)` to round-off).
//!
//! Steps 1–4 are [`Exchange::advance_particles`]; the stage calls step 5
//! where its solver wants the body force (stage 1 inside its first RK
//! stage, stage 2 before its fluid step). The stage keeps the blob radius,
//! the collision sub-step and its grid; every other number of the exchange
//! is a constant of this module.
use super::blob::{BlobSpreader, PlaneRows};
use super::trilinear::TrilinearSampler;
use data_schema::FluidSampling;
use crate::contact::ContactModel;
use crate::fluid_force::{FluidForceModel, FluidSample};
use crate::grid::UniformGrid;
use crate::integrate::DemSystem;
use crate::Vec3;
use rayon::prelude::*;

/// A fluid or particle speed above this stops a run as a blow-up (100× the
/// velocity scale of both stages: the wall speed of stage 2, u' ≈ 1 of
/// stage 1). The one blow-up threshold of agglo.
pub const BLOW_UP_SPEED: f64 = 100.0;

/// Floor of the void fraction handed to the drag law (the Di Felice factor
/// `ε^(1−ζ)` diverges as ε → 0; docs/methods.md §3 expects ε > 0.9, so the floor
/// only guards against a degenerate grid).
pub const MIN_VOID_FRACTION: f64 = 0.05;

/// Collision sub-steps per contact duration: the collision sub-step is
/// `t_contact / SUBSTEPS_PER_CONTACT` at the stage's impact speed
/// ([`ContactModel::collision_time_step`]).
pub const SUBSTEPS_PER_CONTACT: f64 = 30.0;

/// Blob support half-width in units of the blob radius (the truncated tail
/// is below e⁻⁹ ≈ 1.2e-4 of the peak).
pub const BLOB_CUTOFF: f64 = 3.0;

/// Why the exchange stopped a step.
#[derive(Clone, Debug, PartialEq)]
pub enum ExchangeError {
    /// Particles whose blob support lies entirely outside a bounded axis.
    LeftGrid { count: usize },
    /// A particle faster than [`BLOW_UP_SPEED`] (or NaN) after the DEM step.
    BlowUp { particle: usize, velocity: Vec3, position: Vec3 },
}

impl std::fmt::Display for ExchangeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExchangeError::LeftGrid { count } => write!(f, "{count} particle(s) left the domain"),
            ExchangeError::BlowUp { particle, velocity, position: x } => {
                write!(f, "particle {particle} velocity {velocity:?} at ({:.4}, {:.4}, {:.4})", x.x, x.y, x.z)
            }
        }
    }
}

/// Wall time spent in the parts of the exchange, accumulated (for `make bench`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExchangeTiming {
    /// Blob stencils at the particles (step 1).
    pub stencils: f64,
    /// Spreading the particle volumes into the concentration (step 2).
    pub concentration: f64,
    /// Interpolating u, ω, c to the particles (step 3).
    pub interpolation: f64,
    /// The DEM sub-steps (step 4).
    pub dem: f64,
    /// Spreading the reaction (step 5).
    pub spread: f64,
}

impl ExchangeTiming {
    /// Steps 1–3: everything that samples the fluid at the particles.
    pub fn sample(&self) -> f64 {
        self.stencils + self.concentration + self.interpolation
    }
}

/// The exchange's stencils and scratch, reused every step (no allocation in
/// a time step once the particle count is fixed).
pub struct Exchange {
    spreader: BlobSpreader,
    dt_c: f64,
    samples: Vec<FluidSample>,
    /// Impulse the fluid gave each particle over the last step.
    pub impulse: Vec<Vec3>,
    /// Collision sub-steps of the last step.
    pub n_sub: usize,
    /// Mean |v − u| over the particles at the start of the last step.
    pub mean_slip: f64,
    pub timing: ExchangeTiming,
    dt: f64,
    shifted: Vec<Vec3>,
    volume: Vec<f64>,
    /// u, ω, c and Du/Dt at the particles; the reaction components (scratch).
    at: [Vec<f64>; 10],
    conc: Vec<f64>,
    /// The concentration of [`Exchange::void_fraction_at`] (allocated on first use).
    conc_at: Vec<f64>,
    /// Its particle volumes and concentrations at the particles.
    at_scratch: [Vec<f64>; 2],
    sampling: FluidSampling,
    trilinear: TrilinearSampler,
}

impl Exchange {
    /// An exchange on `grid` with blob radius `blob_radius` (support
    /// [`BLOB_CUTOFF`] radii), for `n` particles, collision sub-step `dt_c`.
    pub fn new(grid: UniformGrid, blob_radius: f64, n: usize, dt_c: f64) -> Self {
        assert!(dt_c > 0.0, "collision sub-step must be positive");
        Self {
            spreader: BlobSpreader::new(grid, blob_radius, BLOB_CUTOFF),
            dt_c,
            samples: vec![FluidSample::default(); n],
            impulse: vec![Vec3::zeros(); n],
            n_sub: 0,
            mean_slip: 0.0,
            timing: ExchangeTiming::default(),
            dt: 0.0,
            shifted: vec![Vec3::zeros(); n],
            volume: vec![0.0; n],
            at: std::array::from_fn(|_| vec![0.0; n]),
            conc: crate::mem::field_vec(grid.len(), 0.0),
            conc_at: Vec::new(),
            at_scratch: [Vec::new(), Vec::new()],
            sampling: FluidSampling::Blob,
            trilinear: TrilinearSampler::default(),
        }
    }

    /// The same exchange sampling `u`, `ω` and `Du/Dt` at the particles by
    /// `sampling` (default: the blob weights).
    pub fn with_sampling(mut self, sampling: FluidSampling) -> Self {
        self.sampling = sampling;
        self
    }

    /// How the fluid is sampled at the particles.
    pub fn sampling(&self) -> FluidSampling {
        self.sampling
    }

    /// The collision sub-step of `model` for its particles at the stage's
    /// largest expected impact speed: [`SUBSTEPS_PER_CONTACT`] per contact.
    pub fn collision_dt(model: &ContactModel, impact_speed: f64) -> f64 {
        let m = model.material;
        model.collision_time_step(m.radius(), m.particle_mass(), impact_speed, SUBSTEPS_PER_CONTACT)
    }

    /// The collision sub-step.
    pub fn collision_step(&self) -> f64 {
        self.dt_c
    }

    /// Collision sub-steps for a fluid step `dt`: `⌈dt/Δt_c⌉`, at least 1.
    pub fn substeps(&self, dt: f64) -> usize {
        (dt / self.dt_c).ceil().max(1.0) as usize
    }

    /// The particle concentration `c` on the grid from the last step.
    pub fn concentration(&self) -> &[f64] {
        &self.conc
    }

    /// The fluid samples of the last step (u, ω, ε at the particles).
    pub fn samples(&self) -> &[FluidSample] {
        &self.samples
    }

    /// Steps 1–4: sample the fluid (`u`, `ω` and, if given, `Du/Dt` on the
    /// grid whose node `j` sits at `j Δx + shift`; without it `Du/Dt = 0`)
    /// at the particles and advance the DEM over `dt` with the fluid
    /// forces held. Stops (leaving the state advanced) when a particle is
    /// faster than [`BLOW_UP_SPEED`].
    pub fn advance_particles(&mut self, dem: &mut DemSystem, fluid: &FluidForceModel, shift: Vec3, u: [&[f64]; 3], w: [&[f64]; 3], accel: Option<[&[f64]; 3]>, dt: f64) -> Result<(), ExchangeError> {
        let n = dem.len();
        let t0 = std::time::Instant::now();
        let empty = if shift == Vec3::zeros() {
            self.spreader.prepare(&dem.particles.pos)
        } else {
            self.shifted.par_iter_mut().zip(dem.particles.pos.par_iter()).with_min_len(4096).for_each(|(y, x)| *y = x - shift);
            self.spreader.prepare(&self.shifted)
        };
        if empty > 0 {
            return Err(ExchangeError::LeftGrid { count: empty });
        }
        let t_st = std::time::Instant::now();
        particle_volumes(&dem.particles.radius, &mut self.volume);
        self.spreader.spread(&self.volume, &mut self.conc);
        let t_c = std::time::Instant::now();
        {
            let [a, b, c, d, e, f, g, h0, h1, h2] = &mut self.at;
            match (self.sampling, accel) {
                (FluidSampling::Blob, Some([a0, a1, a2])) => self.spreader.interpolate_many([u[0], u[1], u[2], w[0], w[1], w[2], &self.conc, a0, a1, a2], [a, b, c, d, e, f, g, h0, h1, h2]),
                (FluidSampling::Blob, None) => self.spreader.interpolate_many([u[0], u[1], u[2], w[0], w[1], w[2], &self.conc], [a, b, c, d, e, f, g]),
                (FluidSampling::Centroid, accel) => {
                    self.spreader.interpolate_many([&self.conc], [g]);
                    let pos = if shift == Vec3::zeros() { &dem.particles.pos } else { &self.shifted };
                    self.trilinear.prepare(&self.spreader.grid, pos);
                    self.trilinear.interpolate_many([u[0], u[1], u[2], w[0], w[1], w[2]], [a, b, c, d, e, f]);
                    if let Some([a0, a1, a2]) = accel {
                        self.trilinear.interpolate_many([a0, a1, a2], [h0, h1, h2]);
                    }
                }
            }
        }
        let at = &self.at;
        self.samples.par_iter_mut().enumerate().with_min_len(4096).for_each(|(i, smp)| {
            smp.u = Vec3::new(at[0][i], at[1][i], at[2][i]);
            smp.vorticity = Vec3::new(at[3][i], at[4][i], at[5][i]);
            smp.void_fraction = (1.0 - at[6][i]).max(MIN_VOID_FRACTION);
            smp.accel = if accel.is_some() { Vec3::new(at[7][i], at[8][i], at[9][i]) } else { Vec3::zeros() };
        });
        let t1 = std::time::Instant::now();
        self.timing.stencils += (t_st - t0).as_secs_f64();
        self.timing.concentration += (t_c - t_st).as_secs_f64();
        self.timing.interpolation += (t1 - t_c).as_secs_f64();
        self.mean_slip = dem.particles.vel.iter().zip(&self.samples).map(|(v, s)| (v - s.u).norm()).sum::<f64>() / n.max(1) as f64;
        self.n_sub = self.substeps(dt);
        self.dt = dt;
        dem.advance(dt, self.n_sub, Some((fluid, &self.samples)), Some(&mut self.impulse));
        self.timing.dem += t1.elapsed().as_secs_f64();
        check_particles(dem)
    }

    /// Step 5: the reaction of the last step, `−J/(Δt ρf)` per unit mass,
    /// spread onto the grid (`out` is overwritten).
    pub fn spread_reaction(&mut self, density: f64, out: [&mut [f64]; 3]) {
        let t0 = std::time::Instant::now();
        self.scale_reaction(density);
        let [a, b, c, ..] = &self.at;
        self.spreader.spread_many([a, b, c], out);
        self.timing.spread += t0.elapsed().as_secs_f64();
    }

    /// Step 5 as a source of grid rows: the reaction that
    /// [`Exchange::spread_reaction`] would write, handed out row by row
    /// for a pass over the grid's x planes ([`BlobSpreader::plane_rows`]:
    /// each thread spreads a plane once, the field is never stored). The
    /// spreading then runs inside that pass; `timing.spread` has only the
    /// scaling of the impulses.
    pub fn reaction_rows(&mut self, density: f64) -> PlaneRows<'_, 3> {
        let t0 = std::time::Instant::now();
        self.scale_reaction(density);
        self.timing.spread += t0.elapsed().as_secs_f64();
        let [a, b, c, ..] = &self.at;
        self.spreader.plane_rows([a, b, c])
    }

    /// The reaction per unit mass `−J/(Δt ρf)` of the last step into `at[0..3]`.
    fn scale_reaction(&mut self, density: f64) {
        let scale = -1.0 / (self.dt * density);
        for (i, j) in self.impulse.iter().enumerate() {
            for c in 0..3 {
                self.at[c][i] = j[c] * scale;
            }
        }
    }

    /// The void fraction at the particles of the last step (min, mean);
    /// NaN before the first step.
    pub fn void_fraction(&self) -> VoidFraction {
        if self.n_sub == 0 {
            return VoidFraction { min: f64::NAN, mean: f64::NAN };
        }
        VoidFraction::of(&self.samples)
    }

    /// The void fraction `1 − c` (unfloored) at particles at `pos` of radii
    /// `radius`, from their own concentration on the unshifted grid (for
    /// diagnostics and for choosing the blob radius; replaces the stencils
    /// of the last step, so call it after [`Exchange::spread_reaction`]).
    pub fn void_fraction_at(&mut self, pos: &[Vec3], radius: &[f64]) -> VoidFraction {
        self.spreader.prepare(pos);
        // Its own scratch (allocated on first use, grown for a larger set):
        // the step's concentration stays for the field output.
        let n = pos.len();
        let [volume, c] = &mut self.at_scratch;
        particle_volumes(radius, volume);
        if c.len() < n {
            c.resize(n, 0.0);
        }
        if self.conc_at.len() != self.conc.len() {
            self.conc_at = crate::mem::field_vec(self.conc.len(), 0.0);
        }
        self.spreader.spread(&volume[..n], &mut self.conc_at);
        self.spreader.interpolate(&self.conc_at, &mut c[..n]);
        VoidFraction::of_values(c[..n].iter().map(|c| 1.0 - c))
    }

    /// A velocity field on the unshifted grid interpolated at `pos` (for
    /// diagnostics and initial conditions; replaces the stencils of the
    /// last step, so call it after [`Exchange::spread_reaction`]).
    pub fn velocity_at(&mut self, pos: &[Vec3], u: [&[f64]; 3]) -> Vec<Vec3> {
        self.spreader.prepare(pos);
        let [a, b, c, ..] = &mut self.at;
        self.spreader.interpolate_many(u, [a, b, c]);
        (0..pos.len()).map(|i| Vec3::new(self.at[0][i], self.at[1][i], self.at[2][i])).collect()
    }
}

/// Particle volumes `4/3 π r³` into `out` (grown to `radius.len()` when shorter).
fn particle_volumes(radius: &[f64], out: &mut Vec<f64>) {
    if out.len() < radius.len() {
        out.resize(radius.len(), 0.0);
    }
    for (v, r) in out.iter_mut().zip(radius) {
        *v = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    }
}

/// The void fraction `ε = 1 − c` at the particles (docs/methods.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VoidFraction {
    pub min: f64,
    pub mean: f64,
}

impl VoidFraction {
    /// Minimum and mean over the samples' `void_fraction` (1 for none).
    pub fn of(samples: &[FluidSample]) -> Self {
        Self::of_values(samples.iter().map(|s| s.void_fraction))
    }

    /// Minimum and mean of void fractions (1 for none).
    pub fn of_values(eps: impl Iterator<Item = f64>) -> Self {
        let (mut min, mut sum, mut n) = (f64::INFINITY, 0.0, 0usize);
        for e in eps {
            min = min.min(e);
            sum += e;
            n += 1;
        }
        if n == 0 {
            return Self { min: 1.0, mean: 1.0 };
        }
        Self { min, mean: sum / n as f64 }
    }
}

/// The blow-up check on the particles: every speed at most [`BLOW_UP_SPEED`]
/// (a NaN fails it).
pub fn check_particles(dem: &DemSystem) -> Result<(), ExchangeError> {
    match dem.particles.vel.par_iter().with_min_len(4096).position_first(|v| !(v.norm() <= BLOW_UP_SPEED)) {
        None => Ok(()),
        Some(i) => Err(ExchangeError::BlowUp { particle: i, velocity: dem.particles.vel[i], position: dem.particles.pos[i] }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Domain, Particles};
    use data_schema::Material;

    /// The exchange conserves momentum: the reaction spread onto the grid
    /// sums to minus the impulse the particles received, and in a periodic
    /// box with shifted nodes too, with every secondary force on (a
    /// vorticity and an acceleration field that are not zero).
    #[test]
    fn reaction_on_the_grid_balances_the_particle_impulse() {
        for sampling in [FluidSampling::Blob, FluidSampling::Centroid] {
            reaction_balances_impulse(sampling);
        }
    }

    fn reaction_balances_impulse(sampling: FluidSampling) {
        let l = 2.0 * std::f64::consts::PI;
        let grid = UniformGrid::periodic_cube(16, l);
        let m = Material::default();
        let mut rng = crate::rng::Rng::new(4);
        let mut p = Particles::default();
        while p.len() < 40 {
            let x = Vec3::new(rng.uniform() * l, rng.uniform() * l, rng.uniform() * l);
            if p.pos.iter().all(|y| (y - x).norm() > 3.0 * m.diameter) {
                p.push(x, m.radius(), &m, 0);
            }
        }
        let model = ContactModel::new(m);
        let mut dem = DemSystem::new(p, model, Domain::periodic_cube(l), 0.5 * m.diameter);
        let fluid = FluidForceModel::new(0.01, m.density_fluid);
        let mut ex = Exchange::new(grid, grid.spacing[0], dem.len(), Exchange::collision_dt(&model, 2.0)).with_sampling(sampling);
        let u: Vec<Vec<f64>> = (0..3).map(|c| (0..grid.len()).map(|k| ((k * (c + 3)) % 7) as f64 * 0.1 - 0.3).collect()).collect();
        let dt = 0.01;
        let shift = Vec3::new(0.5, 0.25, 0.125) * grid.spacing[0];
        ex.advance_particles(&mut dem, &fluid, shift, [&u[0], &u[1], &u[2]], [&u[2], &u[0], &u[1]], Some([&u[1], &u[2], &u[0]]), dt).unwrap();
        assert_eq!(ex.n_sub, ex.substeps(dt));
        let mut f: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
        let [a, b, c] = &mut f;
        ex.spread_reaction(m.density_fluid, [a, b, c]);
        let j: Vec3 = ex.impulse.iter().sum();
        assert!(j.norm() > 0.0, "the fluid pushed the particles");
        for k in 0..3 {
            let grid_sum: f64 = f[k].iter().sum::<f64>() * grid.cell_volume();
            let expect = -j[k] / (dt * m.density_fluid);
            assert!((grid_sum - expect).abs() <= 1e-12 * expect.abs().max(1e-300), "component {k}: {grid_sum} vs {expect}");
        }
        // A uniform concentration of particle volume: the grid integral is the total volume.
        let vol: f64 = ex.concentration().iter().sum::<f64>() * grid.cell_volume();
        let expect = dem.len() as f64 * 4.0 / 3.0 * std::f64::consts::PI * m.radius().powi(3);
        assert!((vol - expect).abs() <= 1e-12 * expect);
        for s in ex.samples() {
            assert!(s.void_fraction > 0.9 && s.void_fraction < 1.0);
            assert!(s.accel.norm() > 0.0 && s.vorticity.norm() > 0.0, "the secondary forces act");
        }
    }

    /// `centroid` sampling hands the drag law the trilinear value of the
    /// grid field at each particle's centre (of the shifted nodes), `blob`
    /// the blob-weighted mean; both keep the blob-weighted void fraction.
    #[test]
    fn centroid_sampling_is_the_trilinear_value_at_the_centre() {
        let m = Material::default();
        let grid = UniformGrid { n: [16, 15, 16], origin: [-2.0; 3], spacing: [0.25, 4.0 / 14.0, 0.25], periodic: [true, false, true] };
        let mut p = Particles::default();
        let pos = [Vec3::new(0.13, 0.41, -0.37), Vec3::new(-1.1, -0.6, 0.9), Vec3::new(1.7, 1.2, -1.9)];
        for x in pos {
            p.push(x, m.radius(), &m, 0);
        }
        let model = ContactModel::new(m);
        let domain = Domain { lo: [-2.0; 3], hi: [2.0; 3], periodic: [true, false, true] };
        let fluid = FluidForceModel::new(0.01, m.density_fluid);
        // A field curved along y (so the blob mean differs from the value at the centre).
        let node = |k: usize| {
            let (i, j) = (k / (15 * 16), (k / 16) % 15);
            (grid.coord(0, i as i64), grid.coord(1, j as i64))
        };
        let u0: Vec<f64> = (0..grid.len()).map(|k| node(k).1 * node(k).1 + 0.1 * node(k).0).collect();
        let zero = vec![0.0; grid.len()];
        let shift = Vec3::new(0.0, 0.0, 0.125);
        let mut samples = Vec::new();
        for sampling in [FluidSampling::Blob, FluidSampling::Centroid] {
            let mut dem = DemSystem::new(p.clone(), model, domain, 0.5 * m.diameter);
            let mut ex = Exchange::new(grid, 2.0 * grid.spacing[0], dem.len(), Exchange::collision_dt(&model, 2.0)).with_sampling(sampling);
            assert_eq!(ex.sampling(), sampling);
            ex.advance_particles(&mut dem, &fluid, shift, [&u0, &zero, &zero], [&zero, &zero, &zero], None, 1e-4).unwrap();
            samples.push(ex.samples().to_vec());
        }
        for (i, x) in pos.iter().enumerate() {
            let exact = super::super::trilinear::Trilinear::at(&grid, &(x - shift)).apply(&u0);
            assert_eq!(samples[1][i].u.x, exact, "particle {i}: the trilinear value");
            assert!((samples[0][i].u.x - exact).abs() > 1e-3, "particle {i}: the blob mean of a curved field is another value");
            assert_eq!(samples[0][i].void_fraction, samples[1][i].void_fraction, "particle {i}: the same void fraction");
        }
    }

    #[test]
    fn particles_outside_a_walled_grid_and_fast_particles_stop_the_step() {
        let m = Material::default();
        let grid = UniformGrid { n: [8, 8, 8], origin: [-2.0; 3], spacing: [0.5, 4.0 / 7.0, 0.5], periodic: [true, false, true] };
        let mut p = Particles::default();
        p.push(Vec3::new(0.0, 6.0, 0.0), m.radius(), &m, 0);
        let model = ContactModel::new(m);
        let domain = Domain { lo: [-2.0; 3], hi: [2.0; 3], periodic: [true, false, true] };
        let mut dem = DemSystem::new(p, model, domain, 0.004);
        let fluid = FluidForceModel::new(0.0003, 1.0);
        let mut ex = Exchange::new(grid, 0.5, 1, Exchange::collision_dt(&model, 2.0));
        let z = vec![0.0; grid.len()];
        let fields = [z.as_slice(), &z, &z];
        assert_eq!(ex.advance_particles(&mut dem, &fluid, Vec3::zeros(), fields, fields, None, 0.005), Err(ExchangeError::LeftGrid { count: 1 }));
        dem.particles.pos[0] = Vec3::zeros();
        dem.particles.vel[0] = Vec3::new(0.0, 0.0, 2.0 * BLOW_UP_SPEED);
        let e = ex.advance_particles(&mut dem, &fluid, Vec3::zeros(), fields, fields, None, 1e-6).unwrap_err();
        assert!(matches!(e, ExchangeError::BlowUp { particle: 0, .. }), "{e}");
    }
}
