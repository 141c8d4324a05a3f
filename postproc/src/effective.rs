//! The effective-sphere comparison (docs/methods.md §5.5): what a model that
//! treats each agglomerate as one adhesive elastic sphere would predict for
//! a pair case, beside the CFD-DEM outcome. Each agglomerate becomes a
//! sphere of radius `R_e = √(5/3) Rg0` (the solid sphere of the same Rg)
//! and of the agglomerate's mass; the two meet head-on at the normal
//! component of their ballistic relative velocity and stick or bounce by
//! the JKR law of the particles' own material (E, σ, γ of the case): the
//! one loss is JKR's adhesion hysteresis, so they stick below the sticking
//! velocity `v_s = √(2 W / m*)`, `W = I F_c δ_c`, and otherwise part with
//! the coefficient of restitution `e = √(1 − (v_s/v_n)²)`. `I` is the area
//! of JKR's universal curve between the break (`δ = −δ_c`) and the first
//! touch (`δ = 0`), computed from the curve itself.
use std::f64::consts::PI;

/// `∫ |F/F_c| d(δ/δ_c)` over the JKR curve from `δ = −δ_c` to `δ = 0`:
/// with `x = a/a0`, `F/F_c = 4x³ − 4x^{3/2}` and `δ/δ_c = 6^{1/3}(2x² −
/// (4/3) x^{1/2})`, from the break `x_c = 6^{−2/3}` (where dδ/dx = 0) to
/// the first touch `x_0 = (2/3)^{2/3}` (δ = 0), by Simpson's rule in x.
pub fn jkr_hysteresis() -> f64 {
    let (x_c, x_0) = (6f64.powf(-2.0 / 3.0), (2.0f64 / 3.0).powf(2.0 / 3.0));
    let f = |x: f64| (4.0 * x * x * x - 4.0 * x * x.sqrt()).abs();
    let ddelta = |x: f64| 6f64.cbrt() * (4.0 * x - (2.0 / 3.0) / x.sqrt());
    let n = 20_000;
    let h = (x_0 - x_c) / n as f64;
    let g = |k: usize| {
        let x = x_c + k as f64 * h;
        f(x) * ddelta(x)
    };
    let mut s = g(0) + g(n);
    for k in 1..n {
        s += if k % 2 == 1 { 4.0 } else { 2.0 } * g(k);
    }
    s * h / 3.0
}

/// The JKR constants of two equal spheres of radius `r` (reduced radius
/// r/2) of modulus `e` and Poisson ratio `sigma`, surface energy `gamma`:
/// `(F_c, δ_c)` as `dem::contact::jkr::Jkr` defines them.
pub fn jkr_constants(r: f64, e: f64, sigma: f64, gamma: f64) -> (f64, f64) {
    let jkr = dem::contact::jkr::Jkr::new(0.5 * r, e / (2.0 * (1.0 - sigma * sigma)), gamma);
    (jkr.f_c, jkr.delta_c)
}

/// The sticking velocity of a head-on JKR collision without other losses.
pub fn sticking_velocity(f_c: f64, delta_c: f64, m_star: f64) -> f64 {
    (2.0 * jkr_hysteresis() * f_c * delta_c / m_star).sqrt()
}

/// What the effective spheres do.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum EffectiveOutcome {
    /// They pass without touching (D_a ≥ R_e).
    Miss,
    Stick,
    /// They part with this coefficient of restitution.
    Bounce(f64),
}

impl EffectiveOutcome {
    /// Stick below the sticking velocity, else bounce with
    /// `e = √(1 − (v_s/v_n)²)` (docs/methods.md §5.5).
    pub fn at_speed(v_n: f64, v_s: f64) -> Self {
        if v_n <= v_s {
            EffectiveOutcome::Stick
        } else {
            EffectiveOutcome::Bounce((1.0 - (v_s / v_n).powi(2)).sqrt())
        }
    }

    /// "stick", "bounce" or "miss" (what a case summary keeps).
    pub fn kind(&self) -> &'static str {
        match self {
            EffectiveOutcome::Miss => "miss",
            EffectiveOutcome::Stick => "stick",
            EffectiveOutcome::Bounce(_) => "bounce",
        }
    }

    pub fn label(&self) -> String {
        match self {
            EffectiveOutcome::Miss => "miss".into(),
            EffectiveOutcome::Stick => "stick".into(),
            EffectiveOutcome::Bounce(e) => format!("bounce (e = {e:.3})"),
        }
    }
}

/// The effective-sphere prediction for one pair case.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Prediction {
    /// R_e = √(5/3) Rg0.
    pub radius: f64,
    /// The agglomerate Stokes number `St_A = τ_A S`, `τ_A = M / (6π μ R_e)`
    /// (Stokes drag on the effective sphere).
    pub stokes: f64,
    /// Normal impact speed `2 S D_a √(1 − (D_a/R_e)²)` (0 for a miss).
    pub impact_speed: f64,
    /// `v_s` of the effective spheres.
    pub sticking_velocity: f64,
    pub outcome: EffectiveOutcome,
}

/// The inputs of [`predict`].
#[derive(Clone, Copy, Debug)]
pub struct PairInputs {
    /// Particles per agglomerate.
    pub n: usize,
    /// The agglomerates' Rg0 (D_a = (D_a/Rg0) Rg0).
    pub rg0: f64,
    pub da_over_rg0: f64,
    /// Particle diameter and density.
    pub diameter: f64,
    pub density: f64,
    /// Young's modulus, Poisson ratio and surface energy of the case.
    pub young: f64,
    pub poisson: f64,
    pub gamma: f64,
    /// Shear rate and dynamic viscosity of the fluid.
    pub shear_rate: f64,
    pub viscosity: f64,
}

/// docs/methods.md §5.5.
pub fn predict(p: &PairInputs) -> Prediction {
    let radius = (5.0f64 / 3.0).sqrt() * p.rg0;
    let mass = p.n as f64 * p.density * PI * p.diameter.powi(3) / 6.0;
    let stokes = mass / (6.0 * PI * p.viscosity * radius) * p.shear_rate;
    let da = p.da_over_rg0 * p.rg0;
    let (f_c, delta_c) = jkr_constants(radius, p.young, p.poisson, p.gamma);
    let v_s = sticking_velocity(f_c, delta_c, 0.5 * mass);
    if da >= radius {
        return Prediction { radius, stokes, impact_speed: 0.0, sticking_velocity: v_s, outcome: EffectiveOutcome::Miss };
    }
    let v_n = 2.0 * p.shear_rate * da * (1.0 - (da / radius).powi(2)).sqrt();
    let outcome = EffectiveOutcome::at_speed(v_n, v_s);
    Prediction { radius, stokes, impact_speed: v_n, sticking_velocity: v_s, outcome }
}

/// Whether the effective prediction agrees with a CFD-DEM outcome
/// ("merger", "bounce", "fragmentation"): stick is a merger, a bounce a
/// bounce; a fragmentation is beyond the model.
pub fn agrees(outcome: &EffectiveOutcome, cfd_dem: &str) -> bool {
    kind_agrees(outcome.kind(), cfd_dem)
}

/// [`agrees`] for a prediction's kind ([`EffectiveOutcome::kind`]).
pub fn kind_agrees(kind: &str, outcome: &str) -> bool {
    matches!((kind, outcome), ("stick", "merger") | ("bounce", "bounce"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem::contact::jkr::Jkr;

    /// A head-on collision of two spheres (reduced mass m, the code's JKR
    /// law of `jkr`) at approach speed v, integrated in time: the contact
    /// forms at δ = 0 and breaks at δ = −δ_c. Returns the separation speed
    /// (None: they stay in contact).
    fn collide(jkr: &Jkr, m: f64, v: f64) -> Option<f64> {
        let (mut d, mut w) = (0.0, v);
        let dt = 2e-4 * jkr.delta_c / v;
        let acc = |d: f64| -jkr.force(d).1 / m;
        let mut a = acc(d);
        let mut turned = false;
        for _ in 0..50_000_000 {
            d += w * dt + 0.5 * a * dt * dt;
            if d <= -jkr.delta_c {
                return Some(-w);
            }
            let a1 = acc(d);
            w += 0.5 * (a + a1) * dt;
            a = a1;
            // Stuck: after turning back it turns in again without having
            // reached the break.
            turned |= w < 0.0;
            if turned && w > 0.0 {
                return None;
            }
        }
        panic!("no outcome");
    }

    #[test]
    fn the_effective_spheres_stick_below_the_jkr_sticking_velocity_and_bounce_above_it() {
        // The area under the universal curve between the break (|F| = 5/9
        // F_c) and the first touch (8/9 F_c), through the pull-off (F_c),
        // over a unit interval of δ/δ_c: between 5/9 and 1.
        let i = jkr_hysteresis();
        assert!(i > 5.0 / 9.0 && i < 1.0, "I = {i}");
        let jkr = Jkr::new(0.5, 1.0, 0.01);
        let m = 1.0;
        let v_s = sticking_velocity(jkr.f_c, jkr.delta_c, m);
        let (f_c, delta_c) = jkr_constants(1.0, 2.0 * (1.0 - 0.0625), 0.25, 0.01);
        assert!((f_c - jkr.f_c).abs() < 1e-15 && (delta_c - jkr.delta_c).abs() < 1e-15 * jkr.delta_c);
        assert_eq!(collide(&jkr, m, 0.97 * v_s), None, "sticks below v_s = {v_s}");
        for ratio in [1.03, 2.0, 5.0] {
            let out = collide(&jkr, m, ratio * v_s).unwrap_or_else(|| panic!("bounces at {ratio} v_s"));
            let e = out / (ratio * v_s);
            let want = (1.0 - 1.0 / (ratio * ratio)).sqrt();
            assert!((e - want).abs() < 2e-3, "{ratio} v_s: e = {e}, closed form {want}");
        }
    }

    #[test]
    fn predictions_follow_the_geometry() {
        let p = PairInputs { n: 341, rg0: 0.19, da_over_rg0: 0.52, diameter: 0.04, density: 9.45, young: 2e5, poisson: 0.25, gamma: 0.0192, shear_rate: 0.5, viscosity: 3e-4 };
        let a = predict(&p);
        assert!((a.radius - (5.0f64 / 3.0).sqrt() * 0.19).abs() < 1e-15);
        let da = 0.52 * 0.19;
        assert!((a.impact_speed - 2.0 * 0.5 * da * (1.0 - (da / a.radius).powi(2)).sqrt()).abs() < 1e-15);
        assert!(matches!(a.outcome, EffectiveOutcome::Bounce(_)), "{a:?}");
        // Far apart they miss; with a strong adhesion they stick.
        assert_eq!(predict(&PairInputs { da_over_rg0: 1.4, ..p }).outcome, EffectiveOutcome::Miss);
        assert_eq!(predict(&PairInputs { gamma: 1e3, ..p }).outcome, EffectiveOutcome::Stick);
        assert!(agrees(&EffectiveOutcome::Stick, "merger") && !agrees(&a.outcome, "fragmentation"));
    }

    #[test]
    fn a_surface_energy_factor_rescales_the_prediction_as_the_jkr_law_does() {
        let p = PairInputs { n: 341, rg0: 0.19, da_over_rg0: 0.52, diameter: 0.04, density: 9.45, young: 2e5, poisson: 0.25, gamma: 0.0192, shear_rate: 0.5, viscosity: 3e-4 };
        let base = EffectiveSummary::of(&predict(&p), &p);
        for k in [0.5, 3.0, 16.2, 400.0] {
            let direct = EffectiveSummary::of(&predict(&PairInputs { gamma: k * p.gamma, ..p }), &p);
            let scaled = base.at(k);
            let (a, b) = (direct.impact_over_sticking.unwrap(), scaled.impact_over_sticking.unwrap());
            assert!((a - b).abs() < 1e-12 * a, "κ = {k}: {a} directly, {b} scaled");
            assert_eq!(direct.prediction, scaled.prediction, "κ = {k}");
            match (direct.restitution, scaled.restitution) {
                (Some(x), Some(y)) => assert!((x - y).abs() < 1e-12, "κ = {k}: e {x} / {y}"),
                (None, None) => {}
                other => panic!("κ = {k}: {other:?}"),
            }
        }
        assert_eq!(base.at(400.0).prediction, "stick");
    }

    fn summary(case: &str, ratio: f64) -> crate::summary::CaseSummary {
        serde_json::from_value(serde_json::json!({
            "schema": "agglo-case-summary", "schema_version": 1, "case": case, "kind": "pair", "agglomerate": "G1",
            "ad": 666.0, "da_over_rg0": 0.52, "gamma": 0.01, "grid": 64, "t_end": 30.0, "outcome": "merger",
            "sizes": [682], "lone": 0, "captured": [null, null], "first_encounter": null, "diagnostics": null,
            "revision": "test", "config": {}, "config_digest": "0", "agglomerate_digest": null, "initial_state": null,
            "effective": {"stokes": 40.7, "radius_over_rg0": 1.291, "impact_over_sticking": ratio, "prediction": "bounce", "restitution": 0.9}
        }))
        .unwrap()
    }

    #[test]
    fn the_calibration_picks_the_factor_that_matches_the_most_published_mergers_and_bounces() {
        // Mergers stick at κ^(5/6) ≥ r: M at r = 2, 3, 6; bounces at 4, 8.5, 9.
        // Thresholds x in [3, 4) match 5 of 6 (all but the merger at 6), as
        // do x in [6, 8.5) (all but the bounce at 4); the second step is the
        // wider in ratio (8.5/6 against 4/3), so x = √(6 · 8.5).
        let reference: crate::compare::Reference = serde_json::from_value(serde_json::json!({"pair_outcomes": {
            "B.1": ["M", [1]], "B.2": ["M", [1]], "B.3": ["M", [1]], "B.4": ["B", [1, 1]], "B.5": ["B", [1, 1]], "B.6": ["B", [1, 1]], "B.7": ["F", [1, 1, 1]]
        }}))
        .unwrap();
        let mut set = vec![summary("B.1", 2.0), summary("B.2", 3.0), summary("B.3", 6.0), summary("B.4", 4.0), summary("B.5", 8.5), summary("B.6", 9.0)];
        // A fragmentation, an unpublished case (as the withheld G2) and a
        // second orientation of B.4 do not count.
        set.extend([summary("B.7", 5.0), summary("B.13", 3.5), summary("B.4-o2", 4.0)]);
        let c = calibrate(&set, &reference).expect("cases to calibrate on");
        assert_eq!((c.matched, c.of), (5, 6));
        let x = c.factor.powf(STICKING_GAMMA_EXPONENT);
        assert!((x - 51f64.sqrt()).abs() < 1e-12, "threshold {x}");
        assert!((c.range.0.powf(STICKING_GAMMA_EXPONENT) - 6.0).abs() < 1e-12 && (c.range.1.powf(STICKING_GAMMA_EXPONENT) - 8.5).abs() < 1e-12, "{:?}", c.range);
        // Only bounces: below every threshold, 0.8 of the smallest.
        let only = [summary("B.5", 8.0), summary("B.6", 9.0)];
        let c = calibrate(&only, &reference).unwrap();
        assert_eq!((c.matched, c.of), (2, 2));
        assert!((c.factor.powf(STICKING_GAMMA_EXPONENT) - 6.4).abs() < 1e-12);
        assert_eq!(calibrate(&[summary("B.7", 5.0)], &reference), None);
    }
}

/// The effective-sphere inputs of a pair run: its first snapshot (particles
/// per copy, Rg0 of the first copy), its record (E, D_a/Rg0, the
/// agglomerate file for the particles' density and Poisson ratio) and its
/// γ, S and ν. None for a single run or a pair of two different
/// agglomerates (the model takes two equal spheres).
pub fn inputs_of(run: &crate::runs::Run) -> Result<Option<PairInputs>, crate::runs::PostError> {
    use crate::runs::PostError;
    let info = &run.file.info;
    if !run.is_pair() {
        return Ok(None);
    }
    let rec = data_schema::RunConfigRecord::parse(&run.path, &info.config).map_err(|e| PostError::Input(e.to_string()))?;
    if rec.agglomerate_b.is_some() {
        return Ok(None);
    }
    let snap = run.file.snapshots.first().ok_or_else(|| PostError::Input(format!("{}: no particle snapshot", run.path.display())))?;
    let first: Vec<dem::Vec3> = snap.position.iter().zip(&snap.origin).filter(|(_, &o)| o == 0).map(|(x, _)| dem::Vec3::from(*x)).collect();
    let file = data_schema::AgglomerateFile::read(std::path::Path::new(&rec.agglomerate))
        .map_err(|e| PostError::Input(format!("{}: the effective-sphere model needs the particles' material from the agglomerate file the run recorded: {e}", run.path.display())))?;
    let m = file.material;
    Ok(Some(PairInputs {
        n: first.len(),
        rg0: dem::agglomerate::radius_of_gyration(&first),
        da_over_rg0: info.da_over_rg0,
        diameter: info.particle_radius.map_or(m.diameter, |r| 2.0 * r),
        density: m.density_particle,
        young: rec.young,
        poisson: m.poisson,
        gamma: info.gamma,
        shear_rate: info.shear_rate,
        viscosity: info.nu * m.density_fluid,
    }))
}

/// The comparison table (Markdown) of pair runs: per case St_A, the
/// impact speed over v_s, the effective-sphere prediction, the CFD-DEM
/// outcome and whether they agree; then the count of agreements.
pub fn table(runs: &[crate::runs::Run]) -> Result<String, crate::runs::PostError> {
    let mut out = String::from("| case | agglomerate | Ad | D_a/Rg0 | St_A | R_e/Rg0 | v_n / v_s | effective spheres | CFD-DEM | agree |\n|---|---|---|---|---|---|---|---|---|---|\n");
    let (mut n, mut agree) = (0, 0);
    for run in runs {
        let Some(p) = inputs_of(run)? else { continue };
        let pr = predict(&p);
        let c = run.classify();
        let cfd = c.outcome.map(|o| o.as_str().to_string()).unwrap_or_else(|| "–".into());
        let ok = agrees(&pr.outcome, &cfd);
        n += 1;
        agree += ok as usize;
        out += &format!(
            "| {} | {} | {} | {:.2} | {:.1} | {:.3} | {} | {} | {} | {} |\n",
            run.name(),
            crate::compare::agglomerate_name(run),
            run.file.info.ad,
            p.da_over_rg0,
            pr.stokes,
            pr.radius / p.rg0,
            if pr.impact_speed > 0.0 { format!("{:.1}", pr.impact_speed / pr.sticking_velocity) } else { "–".into() },
            pr.outcome.label(),
            cfd,
            if ok { "✓" } else { "✗" }
        );
    }
    out += &format!("\nThe effective spheres agree with the CFD-DEM outcome in {agree} of {n} pair runs.\n");
    Ok(out)
}

/// The effective-sphere prediction of one pair case as its case summary
/// keeps it ([`crate::summary::CaseSummary::effective`]), so that the
/// comparison can be tabulated from committed summaries.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EffectiveSummary {
    /// St_A of [`Prediction::stokes`].
    pub stokes: f64,
    pub radius_over_rg0: f64,
    /// v_n / v_s (None: the spheres miss).
    pub impact_over_sticking: Option<f64>,
    /// "stick", "bounce" or "miss".
    pub prediction: String,
    /// The bounce's coefficient of restitution.
    pub restitution: Option<f64>,
}

impl EffectiveSummary {
    pub fn of(p: &Prediction, inputs: &PairInputs) -> Self {
        EffectiveSummary {
            stokes: p.stokes,
            radius_over_rg0: p.radius / inputs.rg0,
            impact_over_sticking: (p.impact_speed > 0.0).then(|| p.impact_speed / p.sticking_velocity),
            ..Self::predicting(p.outcome)
        }
    }

    /// The prediction and restitution fields of `outcome` (the others zero).
    fn predicting(outcome: EffectiveOutcome) -> Self {
        let restitution = match outcome {
            EffectiveOutcome::Bounce(e) => Some(e),
            _ => None,
        };
        EffectiveSummary { stokes: 0.0, radius_over_rg0: 0.0, impact_over_sticking: None, prediction: outcome.kind().into(), restitution }
    }

    /// Whether it agrees with a CFD-DEM outcome (as [`agrees`]).
    pub fn agrees(&self, cfd_dem: &str) -> bool {
        kind_agrees(&self.prediction, cfd_dem)
    }

    /// The prediction with the surface energy scaled by `factor` (γ_e =
    /// factor · γ): v_s scales as γ^(5/6) ([`STICKING_GAMMA_EXPONENT`]).
    pub fn at(&self, factor: f64) -> Self {
        let Some(r) = self.impact_over_sticking else { return self.clone() };
        let r = r / factor.powf(STICKING_GAMMA_EXPONENT);
        let p = Self::predicting(EffectiveOutcome::at_speed(r, 1.0));
        EffectiveSummary { impact_over_sticking: Some(r), prediction: p.prediction, restitution: p.restitution, ..self.clone() }
    }
}

/// How the sticking velocity scales with the surface energy: `v_s ∝
/// √(F_c δ_c)`, with `F_c = 3πγR*` and `δ_c ∝ a0² ∝ γ^(2/3)`
/// (`dem::contact::jkr::Jkr`), so `v_s ∝ γ^(5/6)` (and `∝ E^(−1/3)`: one
/// factor on γ is all a calibration of γ and E together can set).
pub const STICKING_GAMMA_EXPONENT: f64 = 5.0 / 6.0;

/// One surface-energy factor for every case (docs/methods.md §5.5).
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// κ of γ_e = κ γ.
    pub factor: f64,
    /// The study's mergers and bounces it predicts, of those it was chosen on.
    pub matched: usize,
    pub of: usize,
    /// The range of κ that matches as many.
    pub range: (f64, f64),
}

/// The effective spheres calibrated once: the surface-energy factor κ
/// (γ_e = κ γ of each case, the same κ for all) with which their stick or
/// bounce matches the most of the study's published mergers and bounces
/// among the pair cases of `summaries` (each study case once, whatever its
/// ensemble members; fragmentations are beyond the model, and cases the
/// study does not publish, such as the withheld G2, never enter). Case i
/// sticks when κ^(5/6) ≥ r_i = v_n/v_s, so the count is a step function of
/// κ; κ is the geometric middle of the widest best step (the lowest or
/// highest step, unbounded: 0.8 r_min or 1.25 r_max). None without such cases.
pub fn calibrate(summaries: &[crate::summary::CaseSummary], reference: &crate::compare::Reference) -> Option<Calibration> {
    let mut seen = std::collections::BTreeSet::new();
    let mut cases: Vec<(f64, bool)> = Vec::new();
    for s in summaries {
        let base = crate::ensemble::base_case(&s.case);
        let Some(r) = s.effective.as_ref().and_then(|e| e.impact_over_sticking) else { continue };
        let merger = match reference.pair_outcomes.get(base).map(|(l, _)| l.as_str()) {
            Some("M") => true,
            Some("B") => false,
            _ => continue,
        };
        if seen.insert(base.to_string()) {
            cases.push((r, merger));
        }
    }
    if cases.is_empty() {
        return None;
    }
    let mut cuts: Vec<f64> = cases.iter().map(|c| c.0).collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    // Step k: thresholds x in [cuts[k−1], cuts[k]) (k = 0: below all; k = n: above all).
    let score = |x: f64| cases.iter().filter(|&&(r, m)| (r <= x) == m).count();
    let n = cuts.len();
    let step = |k: usize| -> (f64, f64) { (if k == 0 { 0.0 } else { cuts[k - 1] }, if k == n { f64::INFINITY } else { cuts[k] }) };
    let pick = |k: usize| -> f64 {
        match step(k) {
            (lo, _) if k == n => 1.25 * lo,
            (_, hi) if k == 0 => 0.8 * hi,
            (lo, hi) => (lo * hi).sqrt(),
        }
    };
    let width = |k: usize| -> f64 {
        let (lo, hi) = step(k);
        if k == 0 || k == n { f64::INFINITY } else { hi / lo }
    };
    let best = (0..=n).max_by(|&a, &b| score(pick(a)).cmp(&score(pick(b))).then(width(a).total_cmp(&width(b))).then(b.cmp(&a)))?;
    let x = pick(best);
    let (lo, hi) = step(best);
    let to_factor = |x: f64| x.powf(1.0 / STICKING_GAMMA_EXPONENT);
    Some(Calibration { factor: to_factor(x), matched: score(x), of: cases.len(), range: (to_factor(lo), to_factor(hi)) })
}

/// The effective-sphere comparison of a campaign's summaries per
/// collision class ([`crate::ensemble::cells`]): per class, how often the
/// effective spheres agree with the CFD-DEM runs.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassComparison {
    pub cell: crate::ensemble::Cell,
    /// Runs with an effective prediction, and of them those it agrees with.
    pub runs: usize,
    pub agree: usize,
    /// Mean St_A and v_n / v_s over those runs (None: none, or a miss).
    pub stokes: Option<f64>,
    pub impact_over_sticking: Option<f64>,
    /// The predictions' kinds with their counts, e.g. "bounce (e = 0.993–0.995) × 8".
    pub predictions: String,
    /// Each run's case and prediction ("stick", "bounce", "miss").
    pub per_run: Vec<(String, String)>,
}

/// [`ClassComparison`] of every collision class among `summaries`, with
/// the surface energy scaled by `factor` (1: the particles' own;
/// [`calibrate`]'s κ).
pub fn by_class(summaries: &[crate::summary::CaseSummary], factor: f64) -> Vec<ClassComparison> {
    crate::ensemble::cells(summaries)
        .into_iter()
        .map(|cell| {
            let scaled: Vec<(EffectiveSummary, &str, &str)> = cell
                .cases
                .iter()
                .filter_map(|c| summaries.iter().find(|s| &s.case == c))
                .filter_map(|s| Some((s.effective.as_ref()?.at(factor), s.outcome.as_deref()?, s.case.as_str())))
                .collect();
            let runs: Vec<(&EffectiveSummary, &str)> = scaled.iter().map(|(e, o, _)| (e, *o)).collect();
            let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
            let mut kinds: Vec<String> = Vec::new();
            for kind in ["stick", "bounce", "miss"] {
                let of: Vec<&EffectiveSummary> = runs.iter().map(|r| r.0).filter(|e| e.prediction == kind).collect();
                if of.is_empty() {
                    continue;
                }
                let e: Vec<f64> = of.iter().filter_map(|e| e.restitution).collect();
                let (lo, hi) = (e.iter().cloned().fold(f64::INFINITY, f64::min), e.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
                let range = match e.len() {
                    0 => String::new(),
                    _ if (hi - lo) < 5e-4 => format!(" (e = {lo:.3})"),
                    _ => format!(" (e = {lo:.3}–{hi:.3})"),
                };
                kinds.push(format!("{kind}{range} × {}", of.len()));
            }
            ClassComparison {
                runs: runs.len(),
                agree: runs.iter().filter(|(e, o)| e.agrees(o)).count(),
                stokes: mean(runs.iter().map(|r| r.0.stokes).collect()),
                impact_over_sticking: mean(runs.iter().filter_map(|r| r.0.impact_over_sticking).collect()),
                predictions: kinds.join(", "),
                per_run: scaled.iter().map(|(e, _, c)| (c.to_string(), e.prediction.clone())).collect(),
                cell,
            }
        })
        .filter(|c| c.runs > 0)
        .collect()
}

/// The effective-sphere comparison of `summaries` as Markdown: per class
/// at the particles' own surface energy, then (when `calibration_set`, or
/// else `summaries`, holds published mergers or bounces) calibrated once
/// by [`calibrate`] on them, with the factor, its range and what it
/// matched.
pub fn comparison(summaries: &[crate::summary::CaseSummary], reference: &crate::compare::Reference, calibration_set: Option<(&str, &[crate::summary::CaseSummary])>) -> String {
    let mut md = String::from("At the particles' own surface energy:\n\n");
    md += &class_table(&by_class(summaries, 1.0), Some(reference));
    let (name, set) = calibration_set.unwrap_or(("these summaries", summaries));
    if let Some(c) = calibrate(set, reference) {
        md += &format!(
            "\nCalibrated once on the study's published mergers and bounces of {name}: γ_e = κ γ with κ = {:.1} ({} matches as many), which predicts {} of those {}:\n\n",
            c.factor,
            match (c.range.0 > 0.0, c.range.1.is_finite()) {
                (true, true) => format!("any κ from {:.1} to {:.1}", c.range.0, c.range.1),
                (false, _) => format!("any κ below {:.1}", c.range.1),
                (true, false) => format!("any κ above {:.1}", c.range.0),
            },
            c.matched,
            c.of
        );
        md += &class_table(&by_class(summaries, c.factor), Some(reference));
    }
    md
}

/// The Markdown table of [`by_class`], with the study's outcome of each
/// class's case, and the totals.
pub fn class_table(classes: &[ClassComparison], reference: Option<&crate::compare::Reference>) -> String {
    let mut md = String::from("| agglomerate | Ad | D_a/Rg0 | runs | St_A | v_n / v_s | effective spheres | CFD-DEM M / B / F | agree | the study |\n|---|---|---|---|---|---|---|---|---|---|\n");
    let (mut runs, mut agree) = (0, 0);
    for c in classes {
        let num = |v: Option<f64>, p: usize| v.map_or("–".to_string(), |x| format!("{x:.p$}"));
        let [m, b, f] = c.cell.counts;
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {m} / {b} / {f} | {} of {} | {} |\n",
            c.cell.agglomerate,
            c.cell.ad,
            c.cell.da_over_rg0,
            c.cell.runs(),
            num(c.stokes, 1),
            num(c.impact_over_sticking, 1),
            c.predictions,
            c.agree,
            c.runs,
            reference.map_or("–".to_string(), |r| crate::ensemble::published(&c.cell, r))
        );
        runs += c.runs;
        agree += c.agree;
    }
    md += &format!("\nThe effective spheres agree with the CFD-DEM outcome in {agree} of {runs} pair runs");
    if let Some(r) = reference {
        // With the study's outcome of each run's case, where it publishes one.
        let letters: Vec<(&str, &str)> = classes.iter().flat_map(|c| c.per_run.iter()).filter_map(|(case, p)| Some((r.pair_outcomes.get(crate::ensemble::base_case(case))?.0.as_str(), p.as_str()))).collect();
        let right = letters.iter().filter(|(l, p)| crate::compare::outcome_of_letter(l).is_some_and(|o| kind_agrees(p, o.as_str()))).count();
        md += &format!(", and with the study's published outcome of the case in {right} of {}", letters.len());
    }
    md += ".\n";
    md
}
