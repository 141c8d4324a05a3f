//! Setting a run up: the agglomerate in its principal axes, the initial
//! contact state, the copies placed and turned, the default X0 and the
//! ballistic first pass, and the [`Simulation`] built from a [`RunConfig`].
use crate::flow::FlowSolver;
use crate::operators::ShearGrid;
use data_schema::{AgglomerateFile, RunConfigRecord, RunFile, RunInfo};
use dem::agglomerate::radius_of_gyration;
use dem::coupling::Exchange;
use dem::history::PairState;
use dem::fluid_force::FluidForceModel;
use dem::{ContactModel, DemSystem, Domain, Particles, Vec3};
use std::path::Path;

use super::config::check_blob_radius;
use super::{Callbacks, Kind, RunConfig, RunError, Simulation};

/// The void fraction `ε = 1 − c` at the particles of the agglomerate in
/// `path`, centred at the origin of the stage-2 grid of `grid`³ nodes, for
/// each blob radius in `radii` (units of Δx): what `--blob-radius` gives
/// (the default keeps ε > 0.9 at the particles, docs/methods.md §3).
pub fn void_fraction_of(path: &Path, grid: usize, radii: &[f64]) -> Result<Vec<(f64, dem::coupling::VoidFraction)>, RunError> {
    let g = ShearGrid::cube(grid).map_err(RunError::Input)?;
    let file = AgglomerateFile::read(path).map_err(|e| RunError::Input(e.to_string()))?;
    let (one, _) = dem::io::particles_from_file(&file);
    let (pos, _) = centred_on_principal_axes(&one.pos);
    radii
        .iter()
        .map(|&r| {
            check_blob_radius(&g, r)?;
            let mut ex = Exchange::new(g.uniform_grid(), r * g.hx, pos.len(), 1.0);
            Ok((r, ex.void_fraction_at(&pos, &one.radius)))
        })
        .collect()
}

/// An agglomerate's positions about its centroid in its principal-axes
/// frame (longest along x; [`dem::agglomerate::principal_axes`]), and the
/// rotation that took them there.
pub(super) fn centred_on_principal_axes(pos: &[Vec3]) -> (Vec<Vec3>, nalgebra::Matrix3<f64>) {
    let c0 = dem::agglomerate::centroid(pos);
    let axes = dem::agglomerate::principal_axes(pos);
    (pos.iter().map(|x| axes * (x - c0)).collect(), axes)
}

/// How an agglomerate's contacts were prepared before t = 0 (the run
/// file's `/run@initial_state`, JSON).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InitialStateReport {
    pub state: data_schema::InitialState,
    /// The surface energy it was relaxed at (None: not relaxed).
    pub relax_gamma: Option<f64>,
    /// The case's surface energy, acting from t = 0.
    pub case_gamma: f64,
    /// What the relaxation did (None: not relaxed).
    pub relaxation: Option<dem::relax::RelaxReport>,
    /// The contacts as the file holds them, judged at the case's material.
    pub as_read: dem::relax::ContactState,
    /// The contacts at t = 0, judged at the case's material.
    pub at_start: dem::relax::ContactState,
}

impl InitialStateReport {
    /// One line for the log (lengths in units of the particle diameter `d`).
    pub fn describe(&self, d: f64) -> String {
        let prep = match (&self.relaxation, self.relax_gamma) {
            (Some(r), Some(g)) => format!(
                "relaxed at γ = {g:.4}{} in {} DEM steps (Rg/d {:.4} → {:.4}, coordination {:.3} → {:.3}, largest displacement {:.2e} d)",
                if r.converged { "" } else { ", NOT converged: step limit reached" },
                r.steps,
                r.rg_before / d,
                r.rg_after / d,
                r.coordination_before,
                r.coordination_after,
                r.max_displacement / d
            ),
            _ => "contacts as grown (not relaxed)".into(),
        };
        let s = &self.at_start;
        format!(
            "initial state {}: {prep}; at t = 0 under the case's γ = {:.5}: {} contacts, {:.1} % at their rolling and {:.1} % at their sliding yield, |δ − δ0|/δ_c up to {:.3} (median {:.3})",
            self.state.label(),
            self.case_gamma,
            s.contacts,
            100.0 * s.at_rolling_yield,
            100.0 * s.at_sliding_yield,
            s.max_overlap_offset,
            s.median_overlap_offset
        )
    }
}

/// Prepare the contacts of agglomerate `p` for a run at `case` (the
/// stage-2 material with the case's γ) as `state` says (docs/methods.md,
/// "Initial contact state"): relax it at rest, without fluid, at `case`'s
/// material with the surface energy of the variant (the growth's
/// `growth_gamma`, the case's, or a given one), or leave it as grown.
/// `wall_speed` sets the collision step of the relaxation.
pub fn prepare_contacts(p: &mut Particles, contacts: &mut Vec<([u32; 2], PairState)>, case: &ContactModel, growth_gamma: f64, state: data_schema::InitialState, wall_speed: f64) -> Result<InitialStateReport, String> {
    state.check()?;
    let as_read = dem::relax::contact_state(p, contacts, case);
    let relax_gamma = state.relax_gamma(growth_gamma, case.material.surface_energy);
    let relaxation = match relax_gamma {
        Some(g) => {
            let model = ContactModel::new(data_schema::Material { surface_energy: g, ..case.material });
            let dt = Exchange::collision_dt(&model, 2.0 * wall_speed);
            let mut opts = dem::relax::RelaxOptions::default();
            if let Some(n) = state.max_steps() {
                opts.max_steps = n;
            }
            Some(dem::relax::relax(p, contacts, &model, dt, &opts)?)
        }
        None => None,
    };
    Ok(InitialStateReport { state, relax_gamma, case_gamma: case.material.surface_energy, relaxation, as_read, at_start: dem::relax::contact_state(p, contacts, case) })
}

pub(super) fn rotate_z(v: Vec3, angle: f64) -> Vec3 {
    let (s, c) = angle.sin_cos();
    Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

/// The matrix of [`rotate_z`].
pub(super) fn rotation_z(angle: f64) -> nalgebra::Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    nalgebra::Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// A pair's second agglomerate file, if `cfg` names one: read, and
/// checked to be made of the same particles as the first (the contact and
/// coupling set-up takes one particle size and material).
fn second_agglomerate(cfg: &RunConfig, first: &AgglomerateFile) -> Result<Option<AgglomerateFile>, RunError> {
    let Some(path) = &cfg.agglomerate_b else { return Ok(None) };
    if cfg.kind != Kind::Pair {
        return Err(RunError::Input(format!("agglomerate_b ({}) is for pair runs only", path.display())));
    }
    let b = AgglomerateFile::read(path).map_err(|e| RunError::Input(e.to_string()))?;
    let (ma, mb) = (&first.material, &b.material);
    if ma.diameter != mb.diameter || ma.density_particle != mb.density_particle {
        return Err(RunError::Input(format!(
            "{}: particles of diameter {} and density {} differ from {}'s ({} and {}); a pair's two agglomerates must be made of the same particles",
            path.display(),
            mb.diameter,
            mb.density_particle,
            cfg.agglomerate.display(),
            ma.diameter,
            ma.density_particle
        )));
    }
    Ok(Some(b))
}

/// One agglomerate (of file `path`) centred on its principal axes
/// (docs/methods.md §4: the set-up does not depend on the file's frame;
/// the springs turn with the positions), then its contacts prepared as
/// `cfg.initial_state` says ([`prepare_contacts`]; `growth_gamma`: the
/// file's own γ).
fn prepare_shape(one: &mut Particles, contacts: &mut Vec<([u32; 2], PairState)>, model: &ContactModel, growth_gamma: f64, cfg: &RunConfig, path: &Path) -> Result<InitialStateReport, RunError> {
    let (rel, axes) = centred_on_principal_axes(&one.pos);
    one.pos = rel;
    turn_springs(contacts, &axes);
    prepare_contacts(one, contacts, model, growth_gamma, cfg.initial_state, cfg.flow.wall_speed).map_err(|e| RunError::Input(format!("{}: {e}", path.display())))
}

/// The rotations of a pair's first and second agglomerate for an
/// orientation (identities without one): the first and second draws of
/// [`dem::rng::Rng::rotation`] from the seed.
pub fn orientation_rotations(o: Option<data_schema::Orientation>) -> (nalgebra::Matrix3<f64>, nalgebra::Matrix3<f64>) {
    match o {
        None => (nalgebra::Matrix3::identity(), nalgebra::Matrix3::identity()),
        Some(o) => {
            let mut rng = dem::rng::Rng::new(o.seed);
            let a = rng.rotation();
            (a, rng.rotation())
        }
    }
}

/// Turn an agglomerate about the origin (its centroid): positions and the
/// contacts' springs.
fn turn_shape(pos: &mut [Vec3], contacts: &mut [([u32; 2], PairState)], turn: &nalgebra::Matrix3<f64>) {
    for x in pos.iter_mut() {
        *x = turn * *x;
    }
    turn_springs(contacts, turn);
}

/// Turn the contacts' sliding and rolling springs by `turn`.
fn turn_springs(contacts: &mut [([u32; 2], PairState)], turn: &nalgebra::Matrix3<f64>) {
    for (_, st) in contacts.iter_mut() {
        (st.xi_s, st.xi_r) = (turn * st.xi_s, turn * st.xi_r);
    }
}

impl Simulation {
    pub fn new(cfg: RunConfig) -> Result<Self, RunError> {
        let g = ShearGrid::cube(cfg.grid).map_err(RunError::Input)?;
        let file = AgglomerateFile::read(&cfg.agglomerate).map_err(|e| RunError::Input(e.to_string()))?;
        let file_b = second_agglomerate(&cfg, &file)?;
        let s_rate = cfg.flow.shear_rate();
        let (mut one, mut contacts) = dem::io::particles_from_file(&file);
        let mut two = file_b.as_ref().map(dem::io::particles_from_file);
        // The agglomerate's own Rg0 (D_a/Rg0 and X0 scale with it; two
        // agglomerates: their mean, the study's Rg,ave); γ from Ad = γ/(μ S
        // Rg0) with the study's Rg0 when given.
        let rg0 = match &two {
            None => radius_of_gyration(&one.pos),
            Some((b, _)) => 0.5 * (radius_of_gyration(&one.pos) + radius_of_gyration(&b.pos)),
        };
        let mu = cfg.flow.nu * file.material.density_fluid;
        if !(cfg.ad > 0.0 && cfg.ad.is_finite()) {
            return Err(RunError::Input(format!("Ad must be a positive number, found {}", cfg.ad)));
        }
        if let Some(r) = cfg.rg0_over_d.filter(|r| !(*r > 0.0 && r.is_finite())) {
            return Err(RunError::Input(format!("rg0_over_d must be a positive number, found {r}")));
        }
        let gamma = cfg.ad * mu * s_rate * cfg.rg0_over_d.map_or(rg0, |r| r * file.material.diameter);
        if let Some(t) = cfg.theta_crit.filter(|t| !data_schema::Material::theta_crit_override_ok(*t)) {
            return Err(RunError::Input(format!("θ_crit must be in (0, π/2) rad, found {t}")));
        }
        if let Some(mu) = cfg.friction.filter(|mu| !data_schema::Material::friction_override_ok(*mu)) {
            return Err(RunError::Input(format!("μ_f must be a number ≥ 0, found {mu}")));
        }
        let material = data_schema::Material {
            surface_energy: gamma,
            young: cfg.young.unwrap_or(file.material.young),
            theta_crit: cfg.theta_crit.unwrap_or(file.material.theta_crit),
            friction: cfg.friction.unwrap_or(file.material.friction),
            ..file.material
        };
        let model = ContactModel { sliding_stiffness: cfg.sliding_stiffness, ..ContactModel::new(material) };
        let collision_dt = Exchange::collision_dt(&model, 2.0 * cfg.flow.wall_speed);
        // Each agglomerate in its principal axes with its initial contact
        // state (the second one, if any, prepared at its own growth's γ).
        let prepared = prepare_shape(&mut one, &mut contacts, &model, file.material.surface_energy, &cfg, &cfg.agglomerate)?;
        if let (Some((b, cb)), Some(fb), Some(path)) = (two.as_mut(), &file_b, &cfg.agglomerate_b) {
            let rep = prepare_shape(b, cb, &model, fb.material.surface_energy, &cfg, path)?;
            eprintln!("second agglomerate {}: {}", path.display(), rep.describe(material.diameter));
        }
        // A seeded orientation turns the prepared agglomerate(s) (the
        // springs with them); the copies of one file share it unless
        // `independent`.
        let (turn_a, turn_b) = orientation_rotations(cfg.orientation);
        if let Some(o) = cfg.orientation {
            if o.independent && two.is_none() {
                two = Some((one.clone(), contacts.clone()));
            }
            turn_shape(&mut one.pos, &mut contacts, &turn_a);
            if let Some((b, cb)) = two.as_mut() {
                turn_shape(&mut b.pos, cb, if o.independent { &turn_b } else { &turn_a });
            }
        }
        let (rel, rel_b) = (one.pos.clone(), two.as_ref().map_or_else(|| one.pos.clone(), |(b, _)| b.pos.clone()));
        let da = cfg.da_over_rg0 * rg0;
        let x0 = match cfg.x0 {
            Some(x0) => x0,
            None => pair_x0(&rel, &rel_b, one.radius[0], da, cfg.x0_offset.unwrap_or(cfg.da_over_rg0) * rg0, s_rate),
        };
        let placements: Vec<(Vec3, f64, u32)> = match cfg.kind {
            Kind::Single => vec![(Vec3::zeros(), 0.0, 0)],
            Kind::Pair => vec![(Vec3::new(-x0, da, 0.0), std::f64::consts::FRAC_PI_4, 0), (Vec3::new(x0, -da, 0.0), -std::f64::consts::FRAC_PI_4, 1)],
        };
        let omega = Vec3::new(0.0, 0.0, -0.5 * s_rate);
        let mut p = Particles::default();
        let mut history = Vec::new();
        for (k, (centre, angle, origin)) in placements.iter().enumerate() {
            let off = p.len() as u32;
            let (shape, springs) = match (k, &two) {
                (1, Some((b, cb))) => (b, cb),
                _ => (&one, &contacts),
            };
            for (x, r) in shape.pos.iter().zip(&shape.radius) {
                let d = rotate_z(*x, *angle);
                p.push(centre + d, *r, &material, *origin);
                *p.vel.last_mut().unwrap() = Vec3::new(s_rate * centre.y, 0.0, 0.0) + omega.cross(&d);
                *p.omega.last_mut().unwrap() = omega;
            }
            // The springs turn with the agglomerate.
            let turn = rotation_z(*angle);
            history.extend(springs.iter().map(|([i, j], st)| ([i + off, j + off], PairState { xi_s: turn * st.xi_s, xi_r: turn * st.xi_r, ..*st })));
        }
        let wall_gap = ShearGrid::HALF - p.pos.iter().zip(&p.radius).map(|(x, r)| x.y.abs() + r).fold(0.0, f64::max);
        if wall_gap <= 0.0 {
            return Err(RunError::Input(format!("the agglomerate(s) reach a wall (gap {wall_gap:.3}); reduce D_a/Rg0 or the agglomerate size")));
        }
        if p.pos.iter().any(|x| x.x.abs() >= ShearGrid::HALF || x.z.abs() >= ShearGrid::HALF) {
            return Err(RunError::Input(format!("X0 = {x0:.3} places particles outside the periodic box (−2, 2); choose a smaller --x0")));
        }
        let domain = Domain { lo: [-ShearGrid::HALF; 3], hi: [ShearGrid::HALF; 3], periodic: [true, false, true] };
        let mut dem = DemSystem::new(p, model, domain, 0.1 * material.radius());
        dem.walls = dem::contact::Wall::channel(1, ShearGrid::HALF, &material).to_vec();
        dem.pairs.rebuild(&dem.particles, &dem.domain, &dem.model);
        dem.pairs.import_history(&history).map_err(|pr| RunError::Input(format!("{}: stored contact {pr:?} is not a neighbour pair", cfg.agglomerate.display())))?;
        if cfg.kind == Kind::Pair {
            dem.compute_contact_forces(0.0);
            let cross = cross_pairs(&dem).0;
            if cross > 0 {
                return Err(RunError::Input(format!("the two copies touch at t = 0 ({cross} contacts): choose a larger --x0")));
            }
        }
        let blob_radius = cfg.blob_radius_dx();
        check_blob_radius(&g, blob_radius)?;
        let exchange = Exchange::new(g.uniform_grid(), blob_radius * g.hx, dem.len(), collision_dt).with_sampling(cfg.sampling);
        let mut flow = FlowSolver::new(g, cfg.flow);
        flow.set_couette();
        let info = RunInfo {
            case: cfg.case.clone(),
            kind: cfg.kind,
            config: RunConfigRecord {
                agglomerate: cfg.agglomerate.display().to_string(),
                ad: cfg.ad,
                da_over_rg0: cfg.da_over_rg0,
                x0,
                grid: cfg.grid as u32,
                t_end: cfg.t_end,
                young: material.young,
                theta_crit: Some(material.theta_crit),
                friction: Some(material.friction),
                sliding_stiffness: cfg.sliding_stiffness,
                sampling: cfg.sampling,
                blob_radius,
                secondary_forces: cfg.forces,
                relaxed: cfg.initial_state == data_schema::InitialState::RelaxedAtCase,
                initial_state_recorded: Some(cfg.initial_state),
                rg0_over_d: cfg.rg0_over_d,
                agglomerate_digest: Some(file.digest()),
                agglomerate_b: cfg.agglomerate_b.as_ref().map(|p| p.display().to_string()),
                agglomerate_b_digest: file_b.as_ref().map(|f| f.digest()),
                orientation: cfg.orientation,
            }
            .to_json(),
            tool: "shear-collide".into(),
            version: crate::VERSION.into(),
            ad: cfg.ad,
            gamma,
            da_over_rg0: cfg.da_over_rg0,
            x0,
            nu: cfg.flow.nu,
            dt: cfg.flow.dt,
            t_end: cfg.t_end,
            shear_rate: s_rate,
            grid: cfg.grid as u32,
            particle_radius: Some(material.radius()),
            relaxation: prepared.relaxation.map(|r| serde_json::to_string(&r).expect("a report serialises")),
            initial_state: Some(serde_json::to_string(&prepared).expect("a report serialises")),
        };
        let len = g.len();
        let ballistic = (cfg.kind == Kind::Pair).then(|| ballistic_pass(&rel, &rel_b, one.radius[0], da, x0, s_rate));
        Ok(Self {
            fluid_model: FluidForceModel::with(mu, material.density_fluid, cfg.forces),
            rg0,
            x0,
            ballistic,
            gamma,
            exchange,
            vort: std::array::from_fn(|_| dem::mem::field_vec(len, 0.0)),
            // The initial Couette flow is steady: ∂u/∂t = 0 at the first step.
            u_prev: if cfg.forces.need_acceleration() { flow.u.clone() } else { Default::default() },
            accel: std::array::from_fn(|_| if cfg.forces.need_acceleration() { dem::mem::field_vec(len, 0.0) } else { Vec::new() }),
            accel_slabs: Vec::new(),
            record: RunFile { info, ..RunFile::default() },
            callbacks: Callbacks::new(&cfg),
            contacts_at_last_row: None,
            fluid_seconds: 0.0,
            end_step: 0,
            cfg,
            flow,
            dem,
        })
    }
}

/// Time of first contact the default X0 aims at (docs/methods.md §4).
pub const DEFAULT_CONTACT_TIME: f64 = 5.0;

/// The default X0: in ballistic motion — the copies carried by the ambient
/// shear (±S D_a along x) and turning rigidly at −S/2 — they first touch
/// at t = [`DEFAULT_CONTACT_TIME`]. At time t the orientations are
/// ±45° − S t/2, and two so-oriented copies offset by 2D_a in y touch once
/// their half-separation along x falls to ξ(t), the largest over particle
/// pairs (i of the first, j of the second) closer than 2r across the x axis
/// of `(√(4r² − ρ²) − (d_j − d_i)·e_x)/2`. The copies are ξ(t) apart at t
/// when `X0 = ξ(t) + S D_a t`; the maximum of that over t ∈ [0, 5] (50
/// samples) keeps them apart before t = 5. Hydrodynamic interaction slows
/// the approach, so the coupled run touches somewhat later.
pub fn default_x0(rel: &[Vec3], rel_b: &[Vec3], r: f64, da: f64, s_rate: f64) -> f64 {
    let samples = 50;
    (0..=samples)
        .map(|k| {
            let t = DEFAULT_CONTACT_TIME * k as f64 / samples as f64;
            contact_half_separation(rel, rel_b, r, da, -0.5 * s_rate * t) + s_rate * da * t
        })
        .fold(0.0, f64::max)
}

/// The pair's agglomerates `rel` (the first) and `rel_b` (the second; the
/// same for two copies) as docs/methods.md §4 places them, turned by a
/// further `turn`: the first at (−h, +D_a) turned by +45°, the second at
/// (+h, −D_a) turned by −45°.
fn placed_copies(rel: &[Vec3], rel_b: &[Vec3], da: f64, h: f64, turn: f64) -> (Vec<Vec3>, Vec<Vec3>) {
    let place = |shape: &[Vec3], angle: f64, centre: Vec3| shape.iter().map(|d| rotate_z(*d, angle + turn) + centre).collect();
    (place(rel, std::f64::consts::FRAC_PI_4, Vec3::new(-h, da, 0.0)), place(rel_b, -std::f64::consts::FRAC_PI_4, Vec3::new(h, -da, 0.0)))
}

/// The half-separation along x at which the two agglomerates (at ±D_a in
/// y, turned by ±45° + `turn`; [`placed_copies`]) first touch when brought together along x:
/// the largest over particle pairs (i of the first, j of the second)
/// closer than 2r across the x axis of `(√(4r² − ρ²) − (d_j − d_i)·e_x)/2`.
pub fn contact_half_separation(rel: &[Vec3], rel_b: &[Vec3], r: f64, da: f64, turn: f64) -> f64 {
    let (a, b) = placed_copies(rel, rel_b, da, 0.0, turn);
    let mut xi: f64 = 0.0;
    for pa in &a {
        for pb in &b {
            let rho2 = (pa.y - pb.y).powi(2) + (pa.z - pb.z).powi(2);
            if rho2 < 4.0 * r * r {
                xi = xi.max(0.5 * ((4.0 * r * r - rho2).sqrt() - (pb.x - pa.x)));
            }
        }
    }
    xi
}

/// The pair set-up's X0 when none is given (docs/methods.md §4): one value per
/// agglomerate, [`default_x0`] at the offset `da_ref` (the middle offset of
/// the agglomerate's cases), so the middle case first touches at t ≈ 5 in
/// ballistic motion, the lower offsets later and the higher ones earlier;
/// but never closer than one particle diameter of contact at t = 0 at this
/// run's own offset `da` (a higher offset than the middle one could
/// otherwise start in contact).
pub fn pair_x0(rel: &[Vec3], rel_b: &[Vec3], r: f64, da: f64, da_ref: f64, s_rate: f64) -> f64 {
    default_x0(rel, rel_b, r, da_ref, s_rate).max(contact_half_separation(rel, rel_b, r, da, 0.0) + 2.0 * r)
}

/// The copies' first pass in the ballistic motion of [`default_x0`]
/// (carried by the ambient shear at ±S D_a along x, turning rigidly at
/// −S/2): when they would first touch, or, if they pass without touching,
/// how close they come. At `D_a/Rg0` above the middle offset a loose
/// agglomerate's copies can pass each other without a contact
/// (docs/validation.md: the G2 cases at 1.14); their only contact is then
/// with a periodic image, late in the run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BallisticPass {
    /// Time of the first contact (None: they pass without touching).
    pub contact_time: Option<f64>,
    /// The smallest surface gap between particles of the two copies over
    /// the samples up to the first contact or the end of the pass (≤ 0 once
    /// they touch), and its time.
    pub min_gap: f64,
    pub min_gap_time: f64,
}

impl BallisticPass {
    /// In words (`d`: the particle diameter, the unit of the gap).
    pub fn describe(&self, d: f64) -> String {
        match self.contact_time {
            Some(t) => format!("in ballistic motion the copies first touch at t = {t:.2}"),
            None => format!(
                "in ballistic motion the copies pass each other without touching (closest surface gap {:.2} d at t = {:.2}): a contact, if any, comes from the flow's disturbance or from a periodic image late in the run",
                self.min_gap / d,
                self.min_gap_time
            ),
        }
    }
}

/// [`BallisticPass`] of the agglomerates `rel` and `rel_b` ([`placed_copies`];
/// particle radius `r`) at ±`da` in y and ∓`x0` in x, sampled every `0.1 r / (S D_a)` (the copies close in
/// by 0.2 r per sample) from t = 0 until they touch or are past each other
/// (half-separation below −(max |rel| + r), over both).
pub fn ballistic_pass(rel: &[Vec3], rel_b: &[Vec3], r: f64, da: f64, x0: f64, s_rate: f64) -> BallisticPass {
    let reach = rel.iter().chain(rel_b).map(|d| d.norm()).fold(0.0, f64::max) + r;
    let speed = s_rate * da;
    let (dt, samples) = if speed > 0.0 {
        let dt = 0.1 * r / speed;
        (dt, ((x0 + reach) / speed / dt).ceil() as usize)
    } else {
        (0.0, 0)
    };
    let mut out = BallisticPass { contact_time: None, min_gap: f64::INFINITY, min_gap_time: 0.0 };
    for k in 0..=samples {
        let t = k as f64 * dt;
        let (h, turn) = (x0 - speed * t, -0.5 * s_rate * t);
        let (a, b) = placed_copies(rel, rel_b, da, h, turn);
        let closest = a.iter().flat_map(|pa| b.iter().map(move |pb| (pb - pa).norm_squared())).fold(f64::INFINITY, f64::min);
        let gap = closest.sqrt() - 2.0 * r;
        if gap < out.min_gap {
            (out.min_gap, out.min_gap_time) = (gap, t);
        }
        if gap <= 0.0 {
            out.contact_time = Some(t);
            break;
        }
    }
    out
}

/// Live contacts between particles of different origin, and the total
/// compressive normal force between the two origins.
pub fn cross_pairs(dem: &DemSystem) -> (usize, f64) {
    let o = &dem.particles.origin;
    let pf = dem.pair_forces();
    let mut count = 0;
    let mut force = 0.0;
    for (k, &[i, j]) in dem.pairs.pairs.iter().enumerate() {
        if dem.pairs.state[k].alive && o[i as usize] != o[j as usize] {
            count += 1;
            if let Some(f) = pf.get(k) {
                force += f.f_ne.max(0.0);
            }
        }
    }
    (count, force)
}

/// The output folder exists or is created.
pub fn ensure_dir(p: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(p).map_err(|e| RunError::Io(format!("cannot create {}: {e}", p.display())))
}
