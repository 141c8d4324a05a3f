//! Simple test and benchmark clusters built from touching spheres.
//!
//! These are not the study's fractal agglomerates (those come from stage 1
//! or from the tunable generator); they are quick, reproducible structures
//! for tests, benchmarks and the demo:
//! - [`fcc_ball`]: a dense FCC ball (12 contacts per interior particle);
//! - [`random_attachment`]: a loose cluster grown by attaching each new
//!   particle to a uniformly chosen existing one in a random direction,
//!   rejecting overlaps (a random tree, coordination ≈ 2).
//!
//! Neighbours sit at the JKR equilibrium distance `2r − δ0` of the material.
use crate::contact::ContactModel;
use crate::particles::Particles;
use crate::rng::Rng;
use crate::Vec3;
use data_schema::Material;
use std::collections::HashMap;

/// Centre distance of two touching particles at zero force (`2r − δ0`).
pub fn contact_distance(m: &Material) -> f64 {
    let r = m.radius();
    let pc = ContactModel::new(*m).pair_constants(r, r, 1.0, 1.0);
    2.0 * r - pc.jkr.equilibrium_overlap()
}

/// A dense FCC ball of about `target` particles centred at the origin.
pub fn fcc_ball(target: usize, m: &Material) -> Particles {
    let a = contact_distance(m) * 2f64.sqrt();
    let radius = (3.0 * target as f64 * a.powi(3) / (16.0 * std::f64::consts::PI)).cbrt();
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let k = (radius / a).ceil() as i64 + 1;
    let mut p = Particles::default();
    for i in -k..=k {
        for j in -k..=k {
            for l in -k..=k {
                for b in basis {
                    let x = Vec3::new((i as f64 + b[0]) * a, (j as f64 + b[1]) * a, (l as f64 + b[2]) * a);
                    if x.norm() <= radius {
                        p.push(x, m.radius(), m, 0);
                    }
                }
            }
        }
    }
    p
}

/// A loose random-attachment cluster of exactly `n` particles, recentred on
/// its centroid. Deterministic for a given seed.
pub fn random_attachment(n: usize, m: &Material, seed: u64) -> Particles {
    let nn = contact_distance(m);
    let r = m.radius();
    let mut rng = Rng::new(seed);
    let mut p = Particles::default();
    if n == 0 {
        return p;
    }
    p.push(Vec3::zeros(), r, m, 0);
    let cell = 2.0 * r;
    let key = |x: &Vec3| ((x.x / cell).floor() as i64, (x.y / cell).floor() as i64, (x.z / cell).floor() as i64);
    let mut hash: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    hash.entry(key(&p.pos[0])).or_default().push(0);
    while p.len() < n {
        let parent = rng.below(p.len());
        let x = p.pos[parent] + rng.unit_vector() * nn;
        let (cx, cy, cz) = key(&x);
        let free = (-1..=1).all(|dx| {
            (-1..=1).all(|dy| {
                (-1..=1).all(|dz| hash.get(&(cx + dx, cy + dy, cz + dz)).map_or(true, |v| v.iter().all(|&q| q == parent || (p.pos[q] - x).norm() >= 2.0 * r)))
            })
        });
        if free {
            hash.entry(key(&x)).or_default().push(p.len());
            p.push(x, r, m, 0);
        }
    }
    let c = crate::agglomerate::centroid(&p.pos);
    for x in p.pos.iter_mut() {
        *x -= c;
    }
    p
}
