//! Agglomerate diagnostics (docs/methods.md §5): concentration, second-moment
//! measures, rigid-body rotation rate, and power-law fits.
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

/// `R_eff = sqrt(5/3) Rg`: the radius of the solid sphere with the same
/// radius of gyration (`Rg² = 3R²/5`). docs/methods.md §5 notes that the reference
/// text prints sqrt(5/2), which does not follow from that relation.
pub const R_EFF_OVER_RG: f64 = 1.290_994_448_735_805_6; // sqrt(5/3)

/// Side of the shear-flow box (−2, 2)³ (docs/methods.md §4); x and z are periodic.
pub const SHEAR_BOX: f64 = 4.0;

/// Agglomerate concentration `c_agg = V_p / V_eff`, `V_p = (π/6) N d³`,
/// `V_eff = (4π/3) R_eff³`.
pub fn c_agg(n: f64, d: f64, rg: f64) -> f64 {
    let r_eff = R_EFF_OVER_RG * rg;
    (n * d.powi(3) / 6.0) / (4.0 / 3.0 * r_eff.powi(3))
}

/// `x` folded to the nearest image of `about` along a period of [`SHEAR_BOX`].
pub fn nearest_image(x: f64, about: f64) -> f64 {
    x - SHEAR_BOX * ((x - about) / SHEAR_BOX).round()
}

/// Positions of a group unwrapped across the periodic x and z sides of the
/// shear box: minimum image about the first member, then about the
/// centroid. Valid for groups spanning less than half the box (2 units).
pub fn unwrap(pos: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let reimage = |out: &mut [[f64; 3]], about: [f64; 3]| {
        for p in out.iter_mut() {
            for k in [0, 2] {
                p[k] = nearest_image(p[k], about[k]);
            }
        }
    };
    let mut out = pos.to_vec();
    let Some(&first) = pos.first() else { return out };
    reimage(&mut out, first);
    let c = centroid(&out);
    reimage(&mut out, c);
    out
}

/// Arithmetic mean position.
pub fn centroid(pos: &[[f64; 3]]) -> [f64; 3] {
    let n = pos.len().max(1) as f64;
    let mut c = [0.0; 3];
    for p in pos {
        for k in 0..3 {
            c[k] += p[k] / n;
        }
    }
    c
}

/// Radius of gyration about the centroid.
pub fn radius_of_gyration(pos: &[[f64; 3]]) -> f64 {
    let c = centroid(pos);
    (pos.iter().map(|p| dist2(p, &c)).sum::<f64>() / pos.len().max(1) as f64).sqrt()
}

/// Euclidean length of a 3-vector.
pub fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// Second-moment measure of a per-particle field F (docs/methods.md §5):
/// `μ(F) = N Σ |x_j − x̄|² F_j / ( Σ |x_j − x̄|² · Σ F_j )`, as
/// [`dem::agglomerate::second_moment`] (which stage 1's export also uses).
/// Equals 1 for a uniform F; above 1 when F is concentrated at the
/// periphery. NaN when ΣF = 0 or all particles sit at the centroid.
pub fn second_moment(pos: &[[f64; 3]], f: &[f64]) -> f64 {
    let pos: Vec<dem::Vec3> = pos.iter().map(|&p| dem::Vec3::from(p)).collect();
    dem::agglomerate::second_moment(&pos, f)
}

/// Relative rotation rate of each particle, `|(x − x̄) × w| / |x − x̄|²`
/// (docs/methods.md §5), with `w` the particle's velocity relative to the fluid.
pub fn relative_rotation_rate(pos: &[[f64; 3]], slip: &[[f64; 3]]) -> Vec<f64> {
    let c = centroid(pos);
    pos.iter()
        .zip(slip)
        .map(|(p, w)| {
            let r = Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
            let r2 = r.norm_squared();
            if r2 == 0.0 {
                0.0
            } else {
                r.cross(&Vector3::new(w[0], w[1], w[2])).norm() / r2
            }
        })
        .collect()
}

/// Rigid-body fit of a group's motion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rotation {
    /// Angular velocity Ω solving `I Ω = L` (equal masses): the least-squares
    /// fit of `v − v̄ = Ω × (x − x̄)`.
    pub omega: [f64; 3],
    /// One standard error of each component from the fit residual.
    pub omega_err: [f64; 3],
    /// RMS of the part of the motion that is not rigid.
    pub rms_residual: f64,
}

/// Rotation rate of a group from the particles' angular momentum about the
/// centroid (equal masses). None for fewer than 3 particles or a collinear
/// group (singular inertia tensor).
pub fn rigid_rotation(pos: &[[f64; 3]], vel: &[[f64; 3]]) -> Option<Rotation> {
    let n = pos.len();
    if n < 3 {
        return None;
    }
    let c = centroid(pos);
    let vc = centroid(vel);
    let mut inertia = Matrix3::zeros();
    let mut l = Vector3::zeros();
    let rel: Vec<(Vector3<f64>, Vector3<f64>)> = pos
        .iter()
        .zip(vel)
        .map(|(p, v)| (Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]), Vector3::new(v[0] - vc[0], v[1] - vc[1], v[2] - vc[2])))
        .collect();
    for (r, v) in &rel {
        inertia += Matrix3::identity() * r.norm_squared() - r * r.transpose();
        l += r.cross(v);
    }
    let inv = inertia.try_inverse()?;
    if !inv.iter().all(|x| x.is_finite()) {
        return None;
    }
    let omega = inv * l;
    let res: f64 = rel.iter().map(|(r, v)| (v - omega.cross(r)).norm_squared()).sum();
    let dof = (3 * n).saturating_sub(6).max(1) as f64;
    let s2 = res / dof;
    Some(Rotation {
        omega: [omega.x, omega.y, omega.z],
        omega_err: [(s2 * inv[(0, 0)]).sqrt(), (s2 * inv[(1, 1)]).sqrt(), (s2 * inv[(2, 2)]).sqrt()],
        rms_residual: (res / n as f64).sqrt(),
    })
}

/// The least-squares power law (shared with stage 1's fractal fit).
pub use dem::agglomerate::power_law_fit;

/// Mean and standard error of the mean.
/// The rotation of labelled particles about their centroid as the study
/// measured it (docs/methods.md §5): the angle of each particle in the x-y plane
/// about the group's centroid, unwrapped over the frames, gives its
/// rotation frequency `f_i = −Θ_i / (2π T)` (Θ_i the total angle over the
/// time T from the first frame to the last; positive for the clockwise
/// sense of the shear, Ω = −S/2 e_z, whose fluid elements have
/// `f = (S/2)/2π`). Returns the mean frequency over the particles, its
/// standard error, and the number of particles used. Particles closer to
/// the centroid than a tenth of the group's x-y radius of gyration in some
/// frame are left out (their angle is ill-defined). The frames must be
/// close enough in time that no particle turns by π between two of them.
pub fn rotation_frequency(times: &[f64], frames: &[Vec<[f64; 3]>]) -> Option<(f64, f64, usize)> {
    if frames.len() < 2 || times.len() != frames.len() {
        return None;
    }
    let n = frames[0].len();
    if n < 2 || frames.iter().any(|f| f.len() != n) {
        return None;
    }
    let mut total = vec![0.0; n];
    let mut usable = vec![true; n];
    let mut last: Vec<f64> = Vec::new();
    for f in frames {
        let pos = unwrap(f);
        let c = centroid(&pos);
        let r2: Vec<f64> = pos.iter().map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).collect();
        let rg_xy2 = r2.iter().sum::<f64>() / n as f64;
        let angle: Vec<f64> = pos.iter().map(|p| (p[1] - c[1]).atan2(p[0] - c[0])).collect();
        for i in 0..n {
            if r2[i] < 0.01 * rg_xy2 {
                usable[i] = false;
            }
            if let Some(prev) = last.get(i) {
                let mut d = angle[i] - prev;
                d -= 2.0 * std::f64::consts::PI * (d / (2.0 * std::f64::consts::PI)).round();
                total[i] += d;
            }
        }
        last = angle;
    }
    let span = times[times.len() - 1] - times[0];
    if !(span > 0.0) {
        return None;
    }
    let f: Vec<f64> = (0..n).filter(|&i| usable[i]).map(|i| -total[i] / (2.0 * std::f64::consts::PI * span)).collect();
    if f.len() < 2 {
        return None;
    }
    let (m, e) = mean_and_error(&f);
    Some((m, e, f.len()))
}

pub fn mean_and_error(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (m, f64::NAN);
    }
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = dem::rng::Rng::new(seed);
        (0..n).map(|_| [rng.uniform() - 0.5, 0.7 * (rng.uniform() - 0.5), 0.4 * (rng.uniform() - 0.5)]).collect()
    }

    #[test]
    fn second_moment_is_one_for_a_uniform_field() {
        let p = cloud(50, 1);
        assert!((second_moment(&p, &[3.7; 50]) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn second_moment_of_a_hand_computed_set() {
        // Centroid 0; r² = 1, 1, 4, 4 (sum 10); F = 1, 1, 0, 2 (sum 4);
        // Σ r² F = 1 + 1 + 0 + 8 = 10 → μ = 4 · 10 / (10 · 4) = 1.
        // With F = 0, 0, 1, 1: Σ r² F = 8, ΣF = 2 → μ = 4 · 8 / 20 = 1.6.
        let p = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, -2.0, 0.0]];
        assert!((second_moment(&p, &[1.0, 1.0, 0.0, 2.0]) - 1.0).abs() < 1e-15);
        assert!((second_moment(&p, &[0.0, 0.0, 1.0, 1.0]) - 1.6).abs() < 1e-15);
        assert!((second_moment(&p, &[1.0, 1.0, 0.0, 0.0]) - 0.4).abs() < 1e-15);
    }

    #[test]
    fn labelled_particles_give_the_rotation_frequency_of_a_rigid_rotation() {
        // 50 particles rotating rigidly at Ω = −0.2 e_z about a drifting centre,
        // sampled every 1.0 for 40 time units (1.3 turns): f = 0.2/2π.
        let mut rng = 7u64;
        let mut next = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let body: Vec<[f64; 3]> = (0..50).map(|_| [0.4 * next(), 0.4 * next(), 0.4 * next()]).collect();
        let omega = -0.2;
        let times: Vec<f64> = (0..=40).map(|k| k as f64).collect();
        let frames: Vec<Vec<[f64; 3]>> = times
            .iter()
            .map(|&t| {
                let (s, c) = (omega * t).sin_cos();
                body.iter().map(|p| [0.01 * t + c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]).collect()
            })
            .collect();
        let (f, err, used) = rotation_frequency(&times, &frames).unwrap();
        assert!((f - 0.2 / (2.0 * std::f64::consts::PI)).abs() < 1e-12, "f = {f}");
        assert!(err < 1e-12 && used >= 45);
        // Counter-clockwise rotation gives a negative frequency.
        let back: Vec<Vec<[f64; 3]>> = frames.iter().map(|f| f.iter().map(|p| [p[0], -p[1], p[2]]).collect()).collect();
        assert!((rotation_frequency(&times, &back).unwrap().0 + f).abs() < 1e-12);
    }

    #[test]
    fn rotation_rate_recovers_a_prescribed_rigid_rotation() {
        let p = cloud(200, 7);
        let omega = Vector3::new(0.1, -0.05, -0.25);
        let v0 = Vector3::new(0.3, 0.2, -0.1);
        let c = centroid(&p);
        let vel: Vec<[f64; 3]> = p
            .iter()
            .map(|x| {
                let v = v0 + omega.cross(&Vector3::new(x[0] - c[0], x[1] - c[1], x[2] - c[2]));
                [v.x, v.y, v.z]
            })
            .collect();
        let r = rigid_rotation(&p, &vel).unwrap();
        for k in 0..3 {
            assert!((r.omega[k] - omega[k]).abs() < 1e-13, "{:?}", r);
            assert!(r.omega_err[k] < 1e-12);
        }
        // With non-rigid noise of known size the error bar covers the truth.
        let mut rng = dem::rng::Rng::new(3);
        let noisy: Vec<[f64; 3]> = vel.iter().map(|v| [v[0] + 0.01 * (rng.uniform() - 0.5), v[1] + 0.01 * (rng.uniform() - 0.5), v[2]]).collect();
        let r = rigid_rotation(&p, &noisy).unwrap();
        assert!((r.omega[2] - omega.z).abs() < 4.0 * r.omega_err[2] && r.omega_err[2] > 0.0, "{:?}", r);
    }

    #[test]
    fn c_agg_of_a_close_packed_sphere_estimate() {
        // N particles of diameter d filling a sphere of radius R at volume
        // fraction φ have Rg ≈ sqrt(3/5) R, so c_agg → φ.
        let (d, phi, big_r) = (0.04, 0.3, 1.0);
        let n = phi * big_r * big_r * big_r / (d / 2.0f64).powi(3);
        let rg = (3.0f64 / 5.0).sqrt() * big_r;
        assert!((c_agg(n, d, rg) - phi).abs() < 1e-12);
    }

    #[test]
    fn power_law_fit_is_exact_on_a_power_law() {
        let x: Vec<f64> = (1..10).map(|i| i as f64 * 1.7).collect();
        let y: Vec<f64> = x.iter().map(|x| 1.3 * x.powf(2.27)).collect();
        let (p, k, n) = power_law_fit(&x, &y).unwrap();
        assert!((p - 2.27).abs() < 1e-12 && (k - 1.3).abs() < 1e-12 && n == 9);
    }

    #[test]
    fn unwrap_joins_a_group_split_by_the_periodic_side() {
        let p = [[1.95, 0.0, 1.99], [-1.97, 0.0, -1.98], [1.9, 0.1, -1.99], [1.9, 0.1, 1.98]];
        let u = unwrap(&p);
        let rg = radius_of_gyration(&u);
        assert!(rg < 0.1, "{u:?}");
    }
}
