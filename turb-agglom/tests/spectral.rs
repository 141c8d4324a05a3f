//! Closed-form checks of the pseudo-spectral solver (docs/methods.md §6).
use turb_agglom::spectral::{stats, Dealias, NsParams, SpectralNs, Viscous, BOX};

fn params(n: usize, nu: f64, dealias: Dealias, viscous: Viscous, dt: f64) -> NsParams {
    NsParams { n, nu, dealias, viscous, power: 0.0, k_force: 2.5, cfl: 0.5, dt_max: dt, dt_fixed: Some(dt), seed: 7 }
}

fn set(ns: &mut SpectralNs, f: impl Fn(f64, f64, f64) -> [f64; 3]) {
    let n = ns.p.n;
    let h = BOX / n as f64;
    let mut u = [vec![0.0; n * n * n], vec![0.0; n * n * n], vec![0.0; n * n * n]];
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                let v = f(ix as f64 * h, iy as f64 * h, iz as f64 * h);
                for c in 0..3 {
                    u[c][(ix * n + iy) * n + iz] = v[c];
                }
            }
        }
    }
    ns.set_velocity([&u[0], &u[1], &u[2]]);
}

#[test]
fn a_single_fourier_mode_decays_at_the_exact_viscous_rate() {
    // u = (−2 sin(x + 2y), sin(x + 2y), 0)·A: divergence-free, k² = 5; its
    // nonlinear term is a gradient, so it decays as e^{−ν k² t} exactly.
    for dealias in [Dealias::TwoThirds, Dealias::PhaseShift] {
        let mut ns = SpectralNs::new(params(16, 0.05, dealias, Viscous::IntegratingFactor, 0.02));
        set(&mut ns, |x, y, _| {
            let s = (x + 2.0 * y).sin();
            [-2.0 * s, s, 0.0]
        });
        let e0 = ns.energy_and_enstrophy().0;
        for _ in 0..50 {
            ns.advance(None).unwrap();
        }
        let e = ns.energy_and_enstrophy().0;
        let exact = e0 * (-2.0 * 0.05 * 5.0 * ns.time).exp();
        assert!(((e - exact) / exact).abs() < 1e-12, "{dealias:?}: E = {e}, exact {exact}");
    }
}

#[test]
fn two_dimensional_taylor_green_decays_at_the_exact_rate() {
    // u = (sin x cos y, −cos x sin y, 0) solves Navier–Stokes with E ∝ e^{−4νt}.
    for viscous in [Viscous::IntegratingFactor, Viscous::Explicit] {
        let mut ns = SpectralNs::new(params(16, 0.1, Dealias::PhaseShift, viscous, 0.01));
        set(&mut ns, |x, y, _| [x.sin() * y.cos(), -x.cos() * y.sin(), 0.0]);
        for _ in 0..100 {
            ns.advance(None).unwrap();
        }
        let e = ns.energy_and_enstrophy().0;
        let exact = 0.25 * (-4.0 * 0.1 * ns.time).exp();
        // Explicit RK4 has a truncation error (4νΔt)^5/120 per step.
        let tol = if viscous == Viscous::Explicit { 1e-9 } else { 1e-13 };
        assert!(((e - exact) / exact).abs() < tol, "{viscous:?}: E = {e}, exact {exact}");
    }
}

#[test]
fn taylor_green_regression_of_spectral_dns() {
    // spectralDNS's TG test: N = 64, ν = 0.000625, Δt = 0.01, RK4, 2/3 rule,
    // explicit viscosity, 10 steps to T = 0.1.
    let mut ns = SpectralNs::new(params(64, 0.000625, Dealias::TwoThirds, Viscous::Explicit, 0.01));
    set(&mut ns, |x, y, z| [x.sin() * y.cos() * z.cos(), -x.cos() * y.sin() * z.cos(), 0.0]);
    for _ in 0..10 {
        ns.advance(None).unwrap();
    }
    assert!((ns.time - 0.1).abs() < 1e-14);
    let (e, z) = ns.energy_and_enstrophy();
    let (e_ref, z_ref) = (0.124953117517, 0.375249930801);
    println!("TG: E = {e:.12} (ref {e_ref}), enstrophy = {z:.12} (ref {z_ref})");
    assert!(((e - e_ref) / e_ref).abs() < 1e-9, "E = {e:.12}");
    assert!(((z - z_ref) / z_ref).abs() < 1e-9, "enstrophy = {z:.12}");
}

#[test]
fn divergence_stays_at_round_off_in_forced_turbulence() {
    let mut p = params(32, 0.02, Dealias::PhaseShift, Viscous::IntegratingFactor, 0.01);
    p.power = 1.0;
    p.dt_fixed = None;
    p.dt_max = 0.05;
    let mut ns = SpectralNs::new(p);
    turb_agglom::turbulence::random_field(&mut ns, 1.0, 3.0, 11);
    for _ in 0..40 {
        ns.advance(None).unwrap();
    }
    let d = ns.max_divergence();
    assert!(d < 1e-13, "max |k·û| / u_rms = {d:e}");
}

#[test]
fn energy_budget_closes() {
    // dE/dt = P − ε: the nonlinear term conserves energy on the grid (the
    // rotational form (u × ω)·u = 0 pointwise), so what is left is the
    // time discretisation: O(Δt⁴) with the 2/3 rule (measured: the residual
    // falls 18× when Δt halves). With phase shifts, stages 1, 3 and 2, 4 see
    // two different discrete operators (they differ by the alias error), so
    // the budget closes to first order in Δt (measured: 9.5e-8 at Δt = 0.002,
    // 4.8e-8 at 0.001, of ∫ε = 0.1375).
    for dealias in [Dealias::TwoThirds, Dealias::PhaseShift] {
        let mut p = params(32, 0.02, dealias, Viscous::IntegratingFactor, 0.002);
        p.power = 1.0;
        let mut ns = SpectralNs::new(p);
        turb_agglom::turbulence::random_field(&mut ns, 1.0, 3.0, 5);
        let eps = |ns: &SpectralNs| 2.0 * ns.p.nu * ns.energy_and_enstrophy().1;
        let e0 = ns.energy_and_enstrophy().0;
        let mut prev = eps(&ns);
        let mut integral = 0.0;
        // Simpson over pairs of steps.
        let steps = 100;
        let mut mid = 0.0;
        for k in 0..steps {
            ns.advance(None).unwrap();
            let now = eps(&ns);
            if k % 2 == 0 {
                mid = now;
            } else {
                integral += ns.dt * 2.0 / 6.0 * (prev + 4.0 * mid + now);
                prev = now;
            }
        }
        let e1 = ns.energy_and_enstrophy().0;
        let t = ns.time;
        let budget = t * 1.0 - integral;
        let residual = (e1 - e0) - budget;
        println!("{dealias:?}: ΔE = {:.6e}, ∫(P − ε) = {budget:.6e}, residual {residual:.3e} (∫ε = {integral:.4e})", e1 - e0);
        let tol = if dealias == Dealias::TwoThirds { 2e-9 } else { 1e-5 };
        assert!(residual.abs() < tol * integral, "{dealias:?}: residual {residual:e}");
    }
}

#[test]
fn statistics_follow_their_definitions() {
    // A spectrum E(k) = k⁴ e^{−k²/2} band-limited: check the formulas against direct sums.
    let spec: Vec<f64> = (0..20).map(|k| (k as f64).powi(4) * (-(k * k) as f64 / 2.0).exp()).collect();
    let nu = 0.01;
    let s = stats::from_spectrum(&spec, nu, 10.0);
    let e: f64 = spec.iter().sum();
    let eps: f64 = 2.0 * nu * spec.iter().enumerate().map(|(k, v)| (k * k) as f64 * v).sum::<f64>();
    let up = (2.0 * e / 3.0).sqrt();
    assert!((s.u_rms - up).abs() < 1e-15);
    assert!((s.re_lambda - up * (15.0 * nu * up * up / eps).sqrt() / nu).abs() < 1e-12);
    assert!((s.kmax_eta - 10.0 * (nu.powi(3) / eps).powf(0.25)).abs() < 1e-15);
    // Isotropy: ε = 15 ν ⟨(∂u/∂x)²⟩ ⇔ λ² = 15 ν u'²/ε.
    assert!((s.taylor_microscale.powi(2) * eps - 15.0 * nu * up * up).abs() < 1e-14);
}

#[test]
fn a_field_with_a_nan_stops_the_step_with_an_error() {
    // One NaN on the grid spreads over every node in the transforms; the
    // CFL maximum must not drop it (f64::max would) and let the step pass.
    let mut p = params(16, 0.01, Dealias::PhaseShift, Viscous::IntegratingFactor, 0.01);
    p.dt_fixed = None;
    let mut ns = SpectralNs::new(p);
    set(&mut ns, |x, y, z| {
        let v = if x == 0.0 && y == 0.0 && z == 0.0 { f64::NAN } else { (x + 2.0 * y).sin() };
        [-2.0 * v, v, 0.0]
    });
    let err = ns.advance(None).expect_err("a NaN field must not advance");
    assert!(err.contains("not finite"), "{err}");
}
