//! The geometry of the construction: the hash that finds overlaps and
//! neighbours, directions on cones, rotations, trilateration, shuffling.
use dem::rng::Rng;
use dem::Vec3;
use nalgebra::{Rotation3, Unit, UnitQuaternion};
use std::collections::HashMap;

/// A spatial hash of one cluster for overlap checks.
pub(super) struct Hash {
    cell: f64,
    pub(super) map: HashMap<(i64, i64, i64), Vec<usize>>,
}

impl Hash {
    pub(super) fn new(p: &[Vec3], cell: f64) -> Self {
        let mut map: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
        for (i, x) in p.iter().enumerate() {
            map.entry(Self::key(x, cell)).or_default().push(i);
        }
        Self { cell, map }
    }
    pub(super) fn key(x: &Vec3, cell: f64) -> (i64, i64, i64) {
        ((x.x / cell).floor() as i64, (x.y / cell).floor() as i64, (x.z / cell).floor() as i64)
    }
    /// Whether `x` is closer than `min_dist` (≤ cell) to any member not in `skip`.
    pub(super) fn overlaps(&self, p: &[Vec3], x: &Vec3, min_dist: f64, skip: &[usize]) -> bool {
        let (cx, cy, cz) = Self::key(x, self.cell);
        let d2 = min_dist * min_dist;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = self.map.get(&(cx + dx, cy + dy, cz + dz)) {
                        if v.iter().any(|&q| !skip.contains(&q) && (p[q] - x).norm_squared() < d2) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// Members closer than `dist` to `x`, with their distances, in index order.
    pub(super) fn within(&self, p: &[Vec3], x: &Vec3, dist: f64) -> Vec<(usize, f64)> {
        let (cx, cy, cz) = Self::key(x, self.cell);
        let r = (dist / self.cell).ceil() as i64;
        let mut out = Vec::new();
        for dx in -r..=r {
            for dy in -r..=r {
                for dz in -r..=r {
                    if let Some(v) = self.map.get(&(cx + dx, cy + dy, cz + dz)) {
                        out.extend(v.iter().map(|&q| (q, (p[q] - x).norm())).filter(|&(_, d)| d < dist));
                    }
                }
            }
        }
        out.sort_unstable_by_key(|&(q, _)| q);
        out
    }
}

/// A unit vector perpendicular to `e`.
pub(super) fn perpendicular(e: &Vec3) -> Vec3 {
    let t = if e.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    e.cross(&t).normalize()
}

/// A point at angle `cos_t` from the unit axis `e` (random azimuth), unit length.
pub(super) fn on_cone(e: &Vec3, cos_t: f64, rng: &mut Rng) -> Vec3 {
    let c = cos_t.clamp(-1.0, 1.0);
    let s = (1.0 - c * c).max(0.0).sqrt();
    let u1 = perpendicular(e);
    let u2 = e.cross(&u1);
    let phi = 2.0 * std::f64::consts::PI * rng.uniform();
    e * c + (u1 * phi.cos() + u2 * phi.sin()) * s
}

/// The rotation taking unit `from` to unit `to`, followed by a random spin about `to`.
pub(super) fn align(from: &Vec3, to: &Vec3, rng: &mut Rng) -> Rotation3<f64> {
    let base = Rotation3::rotation_between(from, to).unwrap_or_else(|| {
        // Antiparallel: half a turn about any perpendicular axis.
        Rotation3::from_axis_angle(&Unit::new_normalize(perpendicular(from)), std::f64::consts::PI)
    });
    let spin = Rotation3::from_axis_angle(&Unit::new_normalize(*to), 2.0 * std::f64::consts::PI * rng.uniform());
    spin * base
}

pub(super) fn random_rotation(rng: &mut Rng) -> Rotation3<f64> {
    // Shoemake's uniform random quaternion.
    let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
    let tau = 2.0 * std::f64::consts::PI;
    let q = nalgebra::Quaternion::new((u1).sqrt() * (tau * u3).cos(), (1.0 - u1).sqrt() * (tau * u2).sin(), (1.0 - u1).sqrt() * (tau * u2).cos(), (u1).sqrt() * (tau * u3).sin());
    UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

/// The two points at distance δ from each of three centres (None where they do not exist).
pub(super) fn trilaterate(p1: &Vec3, p2: &Vec3, p3: &Vec3, delta: f64) -> [Option<Vec3>; 2] {
    let d = (p2 - p1).norm();
    let ex = (p2 - p1) / d;
    let w = p3 - p1;
    let i = ex.dot(&w);
    let ey = w - ex * i;
    let j = ey.norm();
    if j < 1e-9 * d {
        return [None, None];
    }
    let ey = ey / j;
    let ez = ex.cross(&ey);
    let x = 0.5 * d;
    let y = (i * i + j * j) / (2.0 * j) - i * x / j;
    let z2 = delta * delta - x * x - y * y;
    if z2 < 0.0 {
        return [None, None];
    }
    let base = p1 + ex * x + ey * y;
    let z = z2.sqrt();
    [Some(base + ez * z), Some(base - ez * z)]
}

pub(super) fn shuffle<T>(v: &mut [T], rng: &mut Rng) {
    for k in (1..v.len()).rev() {
        v.swap(k, rng.below(k + 1));
    }
}
