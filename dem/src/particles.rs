//! Particles as a structure of arrays (docs/methods.md §1).
use crate::Vec3;
use data_schema::Material;

/// Particle state: one array per quantity, indexed by particle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    /// Angular velocity Ω.
    pub omega: Vec<Vec3>,
    pub radius: Vec<f64>,
    /// m = ρp (4/3)π r³.
    pub mass: Vec<f64>,
    /// I = (2/5) m r² (= m d²/10).
    pub inertia: Vec<f64>,
    /// Agglomerate of origin (0 for a single agglomerate or free particles).
    pub origin: Vec<u32>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Append a particle at rest with the material's density.
    pub fn push(&mut self, pos: Vec3, radius: f64, material: &Material, origin: u32) {
        let mass = material.density_particle * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        self.pos.push(pos);
        self.vel.push(Vec3::zeros());
        self.omega.push(Vec3::zeros());
        self.radius.push(radius);
        self.mass.push(mass);
        self.inertia.push(0.4 * mass * radius * radius);
        self.origin.push(origin);
    }

    /// Total linear momentum Σ m v.
    pub fn momentum(&self) -> Vec3 {
        self.vel.iter().zip(&self.mass).fold(Vec3::zeros(), |acc, (v, m)| acc + v * *m)
    }

    /// Total kinetic energy (translation + rotation).
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| 0.5 * self.mass[i] * self.vel[i].norm_squared() + 0.5 * self.inertia[i] * self.omega[i].norm_squared())
            .sum()
    }

    /// Largest radius (0 when empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }
}
