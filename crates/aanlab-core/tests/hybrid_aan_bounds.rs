//! The off-diagonal bound of the hybrid AAN's device stiffness (L-Eq 22–23) is tested by
//! breaking it (issue 11, item 6): removing the bound left every test green before.
//!
//! Lokomat paper (L-Eq 22–23): after the symmetrisation of L-Eq 19,
//! `−√(K11 K22) + ρ < K_ij < √(K11 K22) − ρ` with `ρ = 0.1 √(K11 K22)`, i.e.
//! `|K12| ≤ (1 − 0.1) √(K11 K22)` (the code clamps onto the bound), which keeps
//! `det Kx ≥ (1 − 0.9²) K11 K22 > 0`. With M_K = diag(1500, 7500) N/m the symmetrised
//! `K12 = 4500 K̄12` exceeds `0.9 √(K11 K22) = 0.9 · 3354 √(K̄11 K̄22)` as soon as the
//! correlation `K̄12 / √(K̄11 K̄22)` of the normalised stiffness passes 0.67: a constant error
//! along 45° drives K̄ to R(45°) diag(1, 0.1) R(45°)ᵀ, correlation 0.82, so the bound binds
//! (and without it Kx would not even be positive definite: 4500 · 0.45 > 3354 · 0.55).
use aanlab_core::gait::hybrid_aan::{HybridAan, HybridAanParams};
use aanlab_core::math::{Mat2, Vec2};

/// The law with the default parameters but the given M_K and ρ fraction.
fn aan(m_k: Mat2, rho_fraction: f64) -> HybridAan {
    HybridAan::new(HybridAanParams { m_k, rho_fraction, ..HybridAanParams::default() }).unwrap()
}

fn default_m_k() -> Mat2 {
    HybridAanParams::default().m_k
}

/// Drive window 0 with a constant unit error along `alpha` until K̄ has converged.
fn adapt(a: &mut HybridAan, alpha: f64) {
    for _ in 0..400 {
        a.update_window(0, &Vec2::new(alpha.cos(), alpha.sin()), 1.0);
    }
}

/// √(K11 K22) of a stiffness.
fn geo(k: &Mat2) -> f64 {
    (k[(0, 0)] * k[(1, 1)]).sqrt()
}

/// The symmetrised M_K K̄ of L-Eq 17–19, before the bound.
fn unbounded(m_k: &Mat2, k_bar: &Mat2) -> Mat2 {
    let k = m_k * k_bar;
    0.5 * (k + k.transpose())
}

#[test]
fn defaults_are_the_papers() {
    let p = HybridAanParams::default();
    assert_eq!(p.rho_fraction, 0.1); // L-Eq 23
    assert_eq!(p.m_k, Mat2::new(1500.0, 0.0, 0.0, 7500.0)); // L-Eq 18
}

#[test]
fn off_diagonal_stiffness_is_clamped_onto_the_rho_bound() {
    for (alpha, sign) in [(core::f64::consts::FRAC_PI_4, 1.0), (-core::f64::consts::FRAC_PI_4, -1.0), (2.0, -1.0)] {
        let mut a = aan(default_m_k(), 0.1);
        adapt(&mut a, alpha);
        let k_bar = a.state.k_bar[0];
        let raw = unbounded(&default_m_k(), &k_bar);
        let bound = 0.9 * geo(&raw); // √(K11K22) − ρ, ρ = 0.1 √(K11K22)
        assert!(raw[(0, 1)].abs() > 1.05 * bound, "precondition: the bound binds ({} vs {bound})", raw[(0, 1)]);
        // the device path of L-Eq 17–23 for this K̄ …
        let (k, _) = a.device_gains(&k_bar);
        assert_eq!((k[(0, 0)], k[(1, 1)]), (raw[(0, 0)], raw[(1, 1)]), "the diagonal is not touched");
        assert_eq!(k[(0, 1)], k[(1, 0)]);
        assert!((k[(0, 1)] - sign * bound).abs() <= 1e-12 * bound, "K12 {} not on ±{bound}", k[(0, 1)]);
        assert!(k.determinant() >= (1.0 - 0.81) * raw[(0, 0)] * raw[(1, 1)] * (1.0 - 1e-12));
        // … and what the device renders after the updates (rate limit and guard keep it)
        let (kx, _) = a.gains(0);
        assert!(kx[(0, 1)].abs() <= 0.9 * geo(kx) * (1.0 + 1e-12), "{kx:?}");
        assert!((kx - k).norm() <= 1e-6 * k.norm(), "converged to the bounded gains: {kx:?} vs {k:?}");
        assert!(kx.determinant() > 0.0);
    }
}

#[test]
fn rho_fraction_sets_the_bound() {
    for rho in [0.0, 0.3, 0.5] {
        let mut a = aan(default_m_k(), rho);
        adapt(&mut a, core::f64::consts::FRAC_PI_4);
        let k_bar = a.state.k_bar[0];
        let raw = unbounded(&default_m_k(), &k_bar);
        let (k, _) = a.device_gains(&k_bar);
        let bound = (1.0 - rho) * geo(&raw);
        assert!((k[(0, 1)] - bound).abs() <= 1e-12 * bound, "ρ fraction {rho}: K12 {} vs {bound}", k[(0, 1)]);
    }
}

#[test]
fn off_diagonal_inside_the_bound_is_unchanged() {
    // equal M_K (the paper's "ideal" case): K12 / √(K11K22) is K̄'s correlation 0.82 < 0.9
    let m_k = Mat2::new(1500.0, 0.0, 0.0, 1500.0);
    let mut a = aan(m_k, 0.1);
    adapt(&mut a, core::f64::consts::FRAC_PI_4);
    let k_bar = a.state.k_bar[0];
    let raw = unbounded(&m_k, &k_bar);
    assert!(raw[(0, 1)].abs() < 0.9 * geo(&raw) && raw[(0, 1)].abs() > 0.8 * geo(&raw));
    let (k, _) = a.device_gains(&k_bar);
    assert_eq!(k, raw);
    // a weaker correlation under the anisotropic default M_K is not touched either
    let mut a = aan(default_m_k(), 0.1);
    for _ in 0..5 {
        a.update_window(0, &Vec2::new(0.0, 1.0), 1.0);
    }
    a.update_window(0, &Vec2::new(1.0, 1.0), 1.0);
    let k_bar = a.state.k_bar[0];
    let raw = unbounded(&default_m_k(), &k_bar);
    assert!(raw[(0, 1)] != 0.0 && raw[(0, 1)].abs() < 0.9 * geo(&raw));
    assert_eq!(a.device_gains(&k_bar).0, raw);
}

#[test]
fn device_damping_is_m_b_times_the_square_root_of_k_bar() {
    // L-Eq 20–21 with B̄ = √K̄: (Bx / 40)² = K̄ for M_B = 40 I, whatever the bound did to Kx
    let m_b = HybridAanParams::default().m_b;
    assert_eq!(m_b, Mat2::new(40.0, 0.0, 0.0, 40.0));
    for alpha in [0.0, core::f64::consts::FRAC_PI_4, 2.0] {
        let mut a = aan(default_m_k(), 0.1);
        adapt(&mut a, alpha);
        let k_bar = a.state.k_bar[0];
        let (_, b) = a.device_gains(&k_bar);
        assert_eq!(b[(0, 1)], b[(1, 0)]);
        let b_bar = b / 40.0;
        assert!((b_bar * b_bar - k_bar).norm() <= 1e-12, "α {alpha}: B̄² {:?} vs K̄ {k_bar:?}", b_bar * b_bar);
        assert!(b[(0, 0)] > 0.0 && b.determinant() > 0.0);
    }
}
