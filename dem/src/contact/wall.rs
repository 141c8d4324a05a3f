//! Particle–wall contact (docs/methods.md §4): elastic, damped, non-adhesive.
//!
//! A plane wall `x_axis = position` bounds the particles on one side. A
//! particle of radius `r` overlapping it by `δ = r − (distance of the
//! centre from the plane)` feels, along the wall normal (away from it):
//! - the Hertz force of a sphere on a half-space of the same material,
//!   `F_e = (4/3) E* √r δ^(3/2)` with `1/E* = 2 (1 − σ²)/E`;
//! - the Tsuji damping of the particle–particle law (`dem::contact::damping`),
//!   `F_d = α (m k_N)^(1/2) v_n`, `k_N = 2 E* a`, `a = √(r δ)`, with the
//!   particle's own mass (the wall does not move) and `v_n` the speed
//!   towards the wall;
//! - no adhesion and no friction, and the total is never attractive: a
//!   damped contact that would pull the particle back while it leaves the
//!   wall gives 0 instead.
//!
//! No history is kept; a particle that stops touching feels nothing.
use super::damping::{damping_coefficient, normal_stiffness};
use super::jkr::effective_modulus;
use crate::Vec3;
use data_schema::Material;

/// A plane wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    /// The axis the wall is normal to (0, 1, 2).
    pub axis: usize,
    /// Where it sits along that axis.
    pub position: f64,
    /// +1 when the particles are on the high side (`x_axis > position`),
    /// −1 when they are below it.
    pub side: f64,
    /// Effective modulus of a particle on the wall, `E/(2(1 − σ²))`.
    pub e_star: f64,
    /// Tsuji damping coefficient α.
    pub alpha: f64,
}

impl Wall {
    /// A wall of the particles' material at `position` along `axis`, the
    /// particles on the `side` (+1 above, −1 below).
    pub fn new(axis: usize, position: f64, side: f64, material: &Material) -> Self {
        assert!(axis < 3 && (side == 1.0 || side == -1.0), "wall axis 0..3 and side ±1");
        let e_star = effective_modulus(material.young, material.poisson, material.young, material.poisson);
        Self { axis, position, side, e_star, alpha: material.damping }
    }

    /// The two walls `x_axis = ±half` of a channel (particles between them).
    pub fn channel(axis: usize, half: f64, material: &Material) -> [Wall; 2] {
        [Wall::new(axis, -half, 1.0, material), Wall::new(axis, half, -1.0, material)]
    }

    /// The overlap of a particle at `x` of radius `r` (negative: a gap).
    #[inline]
    pub fn overlap(&self, x: &Vec3, r: f64) -> f64 {
        r - self.side * (x[self.axis] - self.position)
    }

    /// The force on a particle at `x` with velocity `v`, radius `r`, mass
    /// `m`; zero when it does not touch the wall.
    #[inline]
    pub fn force(&self, x: &Vec3, v: &Vec3, r: f64, m: f64) -> Vec3 {
        let delta = self.overlap(x, r);
        if delta <= 0.0 {
            return Vec3::zeros();
        }
        let a = (r * delta).sqrt();
        let elastic = 4.0 / 3.0 * self.e_star * a * a * a / r;
        // Speed towards the wall: the velocity against the normal n = side e_axis.
        let v_n = -self.side * v[self.axis];
        let damped = damping_coefficient(self.alpha, m, normal_stiffness(self.e_star, a)) * v_n;
        let mut f = Vec3::zeros();
        f[self.axis] = self.side * (elastic + damped).max(0.0);
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn material() -> Material {
        Material { diameter: 0.04, density_particle: 10.0, young: 1e6, poisson: 0.25, surface_energy: 0.03, ..Material::default() }
    }

    #[test]
    fn hertz_force_of_a_sphere_on_a_half_space() {
        let m = material();
        let [low, high] = Wall::channel(1, 2.0, &m);
        let r = m.radius();
        let delta: f64 = 1e-4;
        let e_star = m.young / (2.0 * (1.0 - m.poisson * m.poisson));
        let expect = 4.0 / 3.0 * e_star * r.sqrt() * delta.powf(1.5);
        // At rest, pressed into the upper wall: pushed down; into the lower one: up.
        let f = high.force(&Vec3::new(0.3, 2.0 - r + delta, 0.0), &Vec3::zeros(), r, 1.0);
        assert!((f.y + expect).abs() <= 1e-12 * expect && f.x == 0.0 && f.z == 0.0, "{f:?} vs {expect}");
        let f = low.force(&Vec3::new(0.3, -2.0 + r - delta, 0.0), &Vec3::zeros(), r, 1.0);
        assert!((f.y - expect).abs() <= 1e-12 * expect);
        // Not touching: nothing; no adhesion at any gap.
        assert_eq!(high.force(&Vec3::new(0.0, 2.0 - r - 1e-9, 0.0), &Vec3::new(0.0, -1.0, 0.0), r, 1.0), Vec3::zeros());
        // Leaving fast: the damping would pull; the force is clipped at 0.
        assert_eq!(high.force(&Vec3::new(0.0, 2.0 - r + 1e-9, 0.0), &Vec3::new(0.0, -10.0, 0.0), r, 1.0), Vec3::zeros());
    }

    /// A particle thrown at the wall in vacuum: undamped it comes back at
    /// the speed it came in (elastic), damped it comes back slower, the
    /// more so the stronger the damping; it never sticks or crosses the wall.
    #[test]
    fn a_thrown_particle_rebounds_elastically_undamped_and_slower_damped() {
        use crate::{ContactModel, DemSystem, Domain, Particles};
        let rebound = |alpha: f64, per_contact: f64| {
            let m = Material { damping: alpha, ..material() };
            let mut p = Particles::default();
            p.push(Vec3::new(0.0, 2.0 - m.radius() - 1e-4, 0.0), m.radius(), &m, 0);
            let v_in = 0.5;
            p.vel[0] = Vec3::new(0.1, v_in, 0.0);
            let model = ContactModel::new(m);
            let mut sys = DemSystem::new(p, model, Domain::open(), 0.1 * m.radius());
            sys.walls = Wall::channel(1, 2.0, &m).to_vec();
            let h = model.collision_time_step(m.radius(), m.particle_mass(), v_in, per_contact);
            let overlap = |s: &DemSystem| s.particles.pos[0].y + m.radius() - 2.0;
            let (mut max_overlap, mut touched) = (0.0f64, false);
            for _ in 0..100_000 {
                sys.advance(h, 1, None, None);
                max_overlap = max_overlap.max(overlap(&sys));
                touched |= overlap(&sys) > 0.0;
                if touched && overlap(&sys) < 0.0 {
                    break;
                }
            }
            assert!(touched && max_overlap < 0.1 * m.radius(), "overlap {max_overlap}");
            assert_eq!(sys.particles.vel[0].x, 0.1, "no friction");
            -sys.particles.vel[0].y / v_in
        };
        // Undamped: elastic up to the integrator's error, which is second order
        // in the step (halving the step quarters it).
        let (e50, e100) = (rebound(0.0, 50.0), rebound(0.0, 100.0));
        assert!((e50 - 1.0).abs() < 1e-3, "undamped restitution {e50}");
        assert!((e100 - 1.0).abs() < (e50 - 1.0).abs() / 3.0, "restitution {e100} at 100 steps per contact, {e50} at 50");
        let e_weak = rebound(0.3, 50.0);
        let e_strong = rebound(1.5, 50.0);
        assert!(e_weak > 0.0 && e_weak < 0.95, "weakly damped restitution {e_weak}");
        assert!(e_strong >= 0.0 && e_strong < e_weak, "restitution {e_strong} at α = 1.5, {e_weak} at α = 0.3");
    }
}
