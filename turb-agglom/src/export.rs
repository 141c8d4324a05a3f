//! Writing generated or grown agglomerates as agglomerate files.
use data_schema::{AgglomerateFile, ContactRecord, Material, Provenance, SchemaError};
use dem::Vec3;
use std::path::Path;

/// Write particles at rest (positions recentred on their centroid), with
/// the given contacts alive and unloaded springs.
pub fn write_at_rest(path: &Path, pos: &[Vec3], contacts: &[[u32; 2]], material: &Material, provenance: Provenance) -> Result<(), SchemaError> {
    let c = dem::agglomerate::centroid(pos);
    let n = pos.len();
    let file = AgglomerateFile {
        position: pos.iter().map(|x| (x - c).into()).collect(),
        velocity: vec![[0.0; 3]; n],
        angular_velocity: vec![[0.0; 3]; n],
        radius: vec![material.radius(); n],
        origin: vec![0; n],
        contacts: contacts.iter().map(|&[i, j]| ContactRecord { i, j, tangential: [0.0; 3], rolling: [0.0; 3], alive: true }).collect(),
        material: *material,
        provenance,
    };
    file.write(path)
}

/// One agglomerate of a grown population.
#[derive(Clone, Debug)]
pub struct Grown {
    pub n: usize,
    /// Radius of gyration (after periodic unwrapping).
    pub rg: f64,
    pub members: Vec<usize>,
    /// Unwrapped positions of the members.
    pub positions: Vec<Vec3>,
    /// Mean coordination number, 2 × contacts / N.
    pub coordination: f64,
    /// Second moment of the coordination (docs/methods.md §5; below 1
    /// when the rim is less coordinated than the core).
    pub coordination_moment: f64,
}

/// The agglomerates (≥ 2 touching particles, docs/methods.md §1.6) of a DEM
/// state, largest first.
pub fn grown(sys: &dem::DemSystem) -> Vec<Grown> {
    let (_, stats) = dem::agglomerate::agglomerates(&sys.particles.pos, &sys.contact_edges(), &sys.domain);
    let mut out: Vec<Grown> = stats.into_iter().map(|s| Grown { n: s.n, rg: s.rg, members: s.members, positions: s.unwrapped, coordination: s.coordination, coordination_moment: s.coordination_moment }).collect();
    out.sort_by(|a, b| b.n.cmp(&a.n).then(a.members[0].cmp(&b.members[0])));
    out
}

/// The fractal fit `N = k_f (Rg/r)^d_f` (docs/methods.md §2) over the
/// agglomerates with at least `min_size` particles: (d_f, k_f, count), or
/// None with fewer than two distinct sizes.
pub fn fractal_fit(aggs: &[Grown], r: f64, min_size: usize) -> Option<(f64, f64, usize)> {
    let (x, y): (Vec<f64>, Vec<f64>) = aggs.iter().filter(|a| a.n >= min_size).map(|a| (a.rg / r, a.n as f64)).unzip();
    // One size only (e.g. all pairs): no dimension to fit, whatever the Rg scatter.
    if y.iter().all(|&n| n == y[0]) {
        return None;
    }
    dem::agglomerate::power_law_fit(&x, &y)
}

/// What the calibration of stage 1 compares with the study's population
/// (docs/methods.md §2): the fractal fit over N ≥ `min_size` and over N ≥ 20, and
/// the mean coordination over N ≥ 20 and N ≥ 100 (count, mean; NaN for
/// none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Population {
    pub fit: Option<(f64, f64, usize)>,
    pub fit_20: Option<(f64, f64, usize)>,
    pub coordination_20: (usize, f64),
    pub coordination_100: (usize, f64),
}

impl Population {
    /// Of the agglomerates `aggs` (in [`grown`]'s order), particle radius `r`.
    pub fn of(aggs: &[Grown], r: f64, min_size: usize) -> Self {
        let mean = |min: usize| {
            let c: Vec<f64> = aggs.iter().filter(|a| a.n >= min).map(|a| a.coordination).collect();
            (c.len(), if c.is_empty() { f64::NAN } else { c.iter().sum::<f64>() / c.len() as f64 })
        };
        Self {
            fit: fractal_fit(aggs, r, min_size),
            fit_20: fractal_fit(aggs, r, 20),
            coordination_20: mean(20),
            coordination_100: mean(100),
        }
    }
}

/// How far an agglomerate lies from a size target: the relative
/// differences in N and, where the target has them, in Rg/d and in the
/// second moment of coordination μ, combined in quadrature,
/// `√(((N − N_t)/N_t)² + ((Rg/d − g_t)/g_t)² + ((μ − μ_t)/μ_t)²)`. None
/// for rank targets.
pub fn target_distance(a: &Grown, d: f64, t: &crate::config::ExportTarget) -> Option<f64> {
    let size = t.size? as f64;
    let dn = (a.n as f64 - size) / size;
    let dg = t.rg_over_d.map_or(0.0, |g| (a.rg / d - g) / g);
    // A μ that is not a number (no contacts) is as far as can be.
    let dm = t.coordination_moment.map_or(0.0, |m| {
        let x = (a.coordination_moment - m) / m;
        if x.is_nan() {
            f64::INFINITY
        } else {
            x
        }
    });
    Some(dn.hypot(dg).hypot(dm))
}

/// Pick the agglomerate of each target (`aggs` largest first, particle
/// diameter `d`): ranks first (rank k is `aggs[k − 1]`), then, for each
/// size target in order, the not yet chosen agglomerate nearest by
/// [`target_distance`] (ties: the larger). Returns indices into `aggs`.
pub fn pick(aggs: &[Grown], targets: &[crate::config::ExportTarget], d: f64) -> Vec<Option<usize>> {
    let mut used = vec![false; aggs.len()];
    let mut out: Vec<Option<usize>> = targets.iter().map(|t| t.rank.map(|r| r - 1).filter(|&k| k < aggs.len())).collect();
    for k in out.iter().flatten() {
        used[*k] = true;
    }
    for (t, o) in targets.iter().zip(out.iter_mut()) {
        if t.size.is_some() {
            let dist = |k: usize| target_distance(&aggs[k], d, t).expect("a size target");
            *o = (0..aggs.len()).filter(|&k| !used[k]).min_by(|&a, &b| dist(a).total_cmp(&dist(b)).then(aggs[b].n.cmp(&aggs[a].n)));
            if let Some(k) = *o {
                used[k] = true;
            }
        }
    }
    out
}

/// Write one grown agglomerate: members recentred on their centroid
/// (unwrapped), at rest, with their live contacts and spring histories
/// (indices renumbered). Returns the number of contacts written.
pub fn write_grown(path: &Path, sys: &dem::DemSystem, a: &Grown, provenance: Provenance) -> Result<usize, SchemaError> {
    let c = dem::agglomerate::centroid(&a.positions);
    let index: std::collections::HashMap<usize, u32> = a.members.iter().enumerate().map(|(k, &i)| (i, k as u32)).collect();
    let contacts: Vec<ContactRecord> = sys
        .live_contacts()
        .into_iter()
        .filter_map(|([i, j], s)| {
            let (a, b) = (index.get(&(i as usize))?, index.get(&(j as usize))?);
            let (a, b, sign) = if a < b { (*a, *b, 1.0) } else { (*b, *a, -1.0) };
            Some(ContactRecord { i: a, j: b, tangential: (s.xi_s * sign).into(), rolling: (s.xi_r * sign).into(), alive: true })
        })
        .collect();
    let n = a.n;
    let count = contacts.len();
    let file = AgglomerateFile {
        position: a.positions.iter().map(|x| (x - c).into()).collect(),
        velocity: vec![[0.0; 3]; n],
        angular_velocity: vec![[0.0; 3]; n],
        radius: a.members.iter().map(|&i| sys.particles.radius[i]).collect(),
        origin: vec![0; n],
        contacts,
        material: sys.model.material,
        provenance,
    };
    file.write(path)?;
    Ok(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ExportTarget;

    #[test]
    fn one_size_has_no_fractal_fit() {
        let pairs = [agg(2, 0.021), agg(2, 0.0205), agg(2, 0.0208)];
        assert_eq!(fractal_fit(&pairs, 0.02, 2), None);
        assert_eq!(fractal_fit(&[], 0.02, 2), None);
        // Two sizes on N = 2 (Rg/r)^2 give d_f = 2, k_f = 2.
        let (df, kf, n) = fractal_fit(&[agg(2, 0.02), agg(8, 0.04)], 0.02, 2).unwrap();
        assert!((df - 2.0).abs() < 1e-12 && (kf - 2.0).abs() < 1e-12 && n == 2, "{df} {kf} {n}");
        // The population summary: fits and mean coordinations by size.
        let with = |n: usize, rg: f64, coordination: f64| Grown { coordination, ..agg(n, rg) };
        let p = Population::of(&[with(2, 0.02, 1.0), with(8, 0.04, 1.75), with(30, 0.08, 3.0), with(120, 0.16, 3.5)], 0.02, 2);
        assert_eq!(p.fit_20.map(|f| f.2), Some(2));
        assert_eq!((p.coordination_20, p.coordination_100), ((2, 3.25), (1, 3.5)));
        assert!(Population::of(&[with(2, 0.02, 1.0)], 0.02, 2).coordination_20.1.is_nan());
    }

    fn agg(n: usize, rg: f64) -> Grown {
        Grown { n, rg, members: vec![0], positions: Vec::new(), coordination: 2.0 * (n - 1) as f64 / n as f64, coordination_moment: 1.0 }
    }

    #[test]
    fn export_by_joint_closeness_in_n_and_rg() {
        // Largest first; d = 1 so rg is Rg/d.
        let aggs = [agg(330, 6.0), agg(300, 4.9), agg(270, 4.4), agg(200, 4.0)];
        // N alone picks 330 for 328; jointly with Rg/d 4.81 the compact 300.
        assert_eq!(pick(&aggs, &[ExportTarget::by_size("G1", 328)], 1.0), vec![Some(0)]);
        assert_eq!(pick(&aggs, &[ExportTarget::by_size_and_rg("G1", 328, 4.81)], 1.0), vec![Some(1)]);
        let t = ExportTarget::by_size_and_rg("G1", 328, 4.81);
        let d = target_distance(&agg(300, 4.9), 1.0, &t).unwrap();
        assert!((d - ((28.0f64 / 328.0).powi(2) + (0.09f64 / 4.81).powi(2)).sqrt()).abs() < 1e-15);
        // Targets in order, each agglomerate once; ranks first.
        let ts = [ExportTarget::by_size_and_rg("G1", 328, 4.81), ExportTarget::by_size_and_rg("G2", 269, 4.40), ExportTarget::by_rank("big", 1)];
        assert_eq!(pick(&aggs, &ts, 1.0), vec![Some(1), Some(2), Some(0)]);
        // Ties go to the larger.
        assert_eq!(pick(&[agg(12, 2.0), agg(8, 2.0)], &[ExportTarget::by_size("x", 10)], 1.0), vec![Some(0)]);
        assert_eq!(target_distance(&agg(10, 1.0), 1.0, &ExportTarget::by_rank("r", 1)), None);
    }

    #[test]
    fn export_by_the_second_moment_of_coordination_as_well() {
        let with = |n: usize, rg: f64, mu: f64| Grown { coordination_moment: mu, ..agg(n, rg) };
        // Nearest in (N, Rg/d) is the first; with μ = 0.9 the second,
        // whose rim is less coordinated than its core.
        let aggs = [with(330, 4.8, 0.99), with(310, 4.7, 0.91), with(200, 4.0, 0.9)];
        let t = ExportTarget::by_size_and_rg("G1", 328, 4.81);
        assert_eq!(pick(&aggs, std::slice::from_ref(&t), 1.0), vec![Some(0)]);
        let tm = t.clone().with_coordination_moment(0.9);
        assert_eq!(pick(&aggs, std::slice::from_ref(&tm), 1.0), vec![Some(1)]);
        let d = target_distance(&aggs[1], 1.0, &tm).unwrap();
        let expect = ((18.0f64 / 328.0).powi(2) + (0.11f64 / 4.81).powi(2) + (0.01f64 / 0.9).powi(2)).sqrt();
        assert!((d - expect).abs() < 1e-15, "{d} vs {expect}");
        // Without contacts μ is NaN: never nearer than a number.
        assert_eq!(target_distance(&with(328, 4.81, f64::NAN), 1.0, &tm), Some(f64::INFINITY));
    }
}
