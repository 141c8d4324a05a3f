//! Two-way drag relaxation of a particle cloud in a closed periodic box
//! (docs/methods.md §3, §6): the exchange through the conservative blob method
//! conserves total momentum to round-off, and the slip decays at the rate
//! (1 + M_p/M_f)/τ_p.
//!
//! The fluid here is the minimal closed system that only exchanges momentum
//! with the particles (`ρf ∂u/∂t = F_p`, no advection or viscosity), so the
//! test isolates the coupling: interpolation, the integrator's fluid
//! impulse, and spreading. One particle sits on every grid node, so by
//! symmetry the fluid stays uniform and the two-body rate is exact.
use data_schema::Material;
use dem::coupling::BlobSpreader;
use dem::fluid_force::FluidForceModel;
use dem::grid::UniformGrid;
use dem::{ContactModel, DemSystem, Domain, FluidSample, Particles, Vec3};

#[test]
fn cloud_relaxation_conserves_momentum_and_decays_at_the_two_way_rate() {
    let n = 8;
    let l = 1.0;
    let grid = UniformGrid::periodic_cube(n, l);
    let m = Material::default();
    let mu = 0.0003;
    let rho_f = m.density_fluid;
    let mut p = Particles::default();
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                p.push(Vec3::new(ix as f64, iy as f64, iz as f64) * grid.spacing[0], m.radius(), &m, 0);
            }
        }
    }
    // Re_p = 3e-4, so the Schiller–Naumann factor f − 1 = 6e-4 (at Re_p = 0.03 it
    // would already be 1.4 %, which the rate below would show).
    let v0 = Vec3::new(1e-6, -2e-6, 0.5e-6);
    for v in p.vel.iter_mut() {
        *v = v0;
    }
    let np = p.len();
    let m_p: f64 = p.mass.iter().sum();
    let m_f = rho_f * l * l * l;
    let fm = FluidForceModel { crowding: false, ..FluidForceModel::drag_only(mu, rho_f) };
    let mut sys = DemSystem::new(p, ContactModel::new(m), Domain::periodic_cube(l), 0.001);
    let mut sp = BlobSpreader::new(grid, grid.spacing[0], 3.0);
    let mut u: Vec<Vec3> = vec![Vec3::zeros(); grid.len()];
    let mut samples = vec![FluidSample::default(); np];
    let mut impulse = vec![Vec3::zeros(); np];
    let mut interp = vec![Vec3::zeros(); np];
    let mut force = vec![Vec3::zeros(); np];
    let mut field = vec![Vec3::zeros(); grid.len()];
    let tau_p = m.particle_mass() / (3.0 * std::f64::consts::PI * mu * m.diameter);
    let dt = tau_p / 200.0;
    let momentum = |sys: &DemSystem, u: &[Vec3]| sys.particles.momentum() + u.iter().fold(Vec3::zeros(), |a, b| a + b) * (rho_f * grid.cell_volume());
    let p0 = momentum(&sys, &u);
    let slip0 = v0.norm();
    let steps = 400; // two τ_p
    for _ in 0..steps {
        sp.prepare(&sys.particles.pos);
        sp.interpolate(&u, &mut interp);
        for (s, ui) in samples.iter_mut().zip(&interp) {
            s.u = *ui;
        }
        sys.advance(dt, 1, Some((&fm, &samples)), Some(&mut impulse));
        for (f, j) in force.iter_mut().zip(&impulse) {
            *f = -j / dt;
        }
        sp.spread(&force, &mut field);
        for (ui, fi) in u.iter_mut().zip(&field) {
            *ui += fi * (dt / rho_f);
        }
    }
    let dp = (momentum(&sys, &u) - p0).norm();
    assert!(dp <= 1e-10 * p0.norm(), "momentum change {dp:e} of {:e}", p0.norm());
    // Slip after 2 τ_p against exp(−(1 + M_p/M_f) t/τ_p); the fluid is uniform.
    let uf = u[0];
    assert!(u.iter().all(|x| (x - uf).norm() < 1e-12 * v0.norm()), "uniform fluid");
    let slip = (sys.particles.vel[0] - uf).norm();
    let t = steps as f64 * dt;
    let rate_measured = -(slip / slip0).ln() / t;
    let rate_expected = (1.0 + m_p / m_f) / tau_p;
    println!("M_p/M_f = {:.4}; decay rate {rate_measured:.6} vs (1 + M_p/M_f)/τ_p = {rate_expected:.6}", m_p / m_f);
    // Deviations: the splitting (drag exact over a step with u held, fluid
    // explicit) changes the rate by (M_p/M_f) Δt/(2τ_p) = 4e-4; f − 1 ≤ 6e-4.
    assert!(((rate_measured - rate_expected) / rate_expected).abs() < 5e-3, "{rate_measured} vs {rate_expected}");
    assert!(m_p / m_f > 0.1, "the two-way correction is significant");
}
