//! Variable-impedance stability guard after Kronander & Billard (2016), "Stability
//! considerations for variable impedance control", IEEE T-RO 32:1298–1305 (cited by the
//! paper as the basis of its L-Appendix 2 conditions).
//!
//! # The condition
//! For the error dynamics `M ë + D(t) ė + K(t) e = 0` with constant symmetric `M ≻ 0` and
//! symmetric, continuously differentiable `K(t) ≻ 0`, `D(t) ≻ 0`, the state-independent
//! sufficient condition is: there is a constant `α > 0` with, for all t,
//!
//! ```text
//! (C1)  D(t) − α M ≻ 0
//! (C2)  K̇(t) + α Ḋ(t) − 2 α K(t) ≺ 0
//! ```
//!
//! **What was verified, and how.** The T-RO paper itself was not reachable from this
//! project's search corpus (searched pages/docs/code for its title and the condition), so
//! the statement above is the one given in design.md 3.5 and the task brief, and we
//! re-derived it ourselves: with the Lyapunov candidate
//! `V = ½ (ė + αe)ᵀ M (ė + αe) + ½ eᵀ (K + αD − α²M) e`, which is positive definite when
//! (C1) holds and K ≻ 0 (because αD − α²M = α(D − αM) ≻ 0), substituting `Më = −Dė − Ke`
//! gives exactly
//!
//! ```text
//! V̇ = −ėᵀ (D − αM) ė + ½ eᵀ (K̇ + αḊ − 2αK) e ,
//! ```
//!
//! so (C1) and (C2) make V̇ negative definite (uniform asymptotic stability when, in
//! addition, K, D are bounded). The unit test `lyapunov_identity_holds` checks this identity
//! numerically for random matrices.
//!
//! # The discrete guard
//! An update from `(K₀, D₀)` to `(K₁, D₁)` is rendered as a linear ramp over `dt`. Then
//! K̇, Ḋ are constant and the matrices in (C1) and (C2) are affine in t, so (by convexity of
//! the definite cones) checking both end points is exact for the whole ramp. The set of
//! admissible fractions `s ∈ [0, 1]` of the step `(K₀ + sΔK, D₀ + sΔD)` is an interval that
//! contains 0 whenever (C1) holds at the start, and [`guard_update`] returns its largest
//! member by bisection (fixed 48 iterations, no allocation). Decreases of K with D staying
//! ≻ αM always pass: for ΔK ⪯ 0, ΔD ⪯ 0 the left side of (C2) is ≺ 0 automatically.
//!
//! # What M and D are here
//! `M` is the end-point apparent mass of leg + orthosis (a parameter, chosen default
//! 3 kg isotropic), `D` the end-point damping `Bx` of the hybrid controller. α is a fixed
//! constant for the whole run (the theorem needs one α for all t).
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use crate::error::{positive, ParamError};
use crate::math::{sym_eig2, sym_eig2_values, Mat2};

/// Parameters of the guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilityGuardParams {
    /// The constant α of (C1), (C2) (1/s). Chosen default 1.0 s⁻¹: with M = 3 kg it asks for
    /// at least 3 N·s/m of end-point damping and lets stiffness grow by at most a factor
    /// ≈ (1 + 2α·dt) per update.
    pub alpha_per_s: f64,
    /// End-point apparent mass M (kg), symmetric positive definite.
    pub apparent_mass_kg: Mat2,
    /// Margin (in the units of the tested matrix) for the strict inequalities, ≥ 0.
    pub margin: f64,
}

impl StabilityGuardParams {
    /// Validated parameters.
    pub fn new(alpha_per_s: f64, apparent_mass_kg: Mat2, margin: f64) -> Result<Self, ParamError> {
        positive("stability.alpha_per_s", alpha_per_s, "> 0 1/s")?;
        crate::error::non_negative("stability.margin", margin, ">= 0")?;
        let (_, lmin, _) = sym_eig2(&apparent_mass_kg);
        if !(lmin > 0.0) || !apparent_mass_kg.iter().all(|v| v.is_finite()) {
            return Err(ParamError { field: "stability.apparent_mass_kg", value: lmin, allowed: "symmetric positive definite (min eigenvalue > 0 kg)" });
        }
        Ok(Self { alpha_per_s, apparent_mass_kg: sym(&apparent_mass_kg), margin })
    }
}

impl Default for StabilityGuardParams {
    fn default() -> Self {
        Self { alpha_per_s: 1.0, apparent_mass_kg: Mat2::new(3.0, 0.0, 0.0, 3.0), margin: 1e-9 }
    }
}

#[inline]
fn sym(m: &Mat2) -> Mat2 {
    0.5 * (m + m.transpose())
}

/// Result of checking (C1) and (C2) over one ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KbCheck {
    /// (C1) at both ends: min eigenvalue of `D − αM` (must be > margin).
    pub c1_min_eig: f64,
    /// (C2) at both ends: max eigenvalue of `K̇ + αḊ − 2αK` (must be < −margin).
    pub c2_max_eig: f64,
}

impl KbCheck {
    /// Both conditions hold with the given margin.
    pub fn ok(&self, margin: f64) -> bool {
        self.c1_min_eig > margin && self.c2_max_eig < -margin
    }
}

/// Evaluate (C1), (C2) for the linear ramp `(k0, d0) → (k1, d1)` over `dt_s`.
pub fn check_ramp(p: &StabilityGuardParams, k0: &Mat2, d0: &Mat2, k1: &Mat2, d1: &Mat2, dt_s: f64) -> KbCheck {
    let a = p.alpha_per_s;
    let am = a * p.apparent_mass_kg;
    let (_, c1a) = sym_eig2_values(&(sym(d0) - am));
    let (_, c1b) = sym_eig2_values(&(sym(d1) - am));
    let rate = (sym(k1) - sym(k0) + a * (sym(d1) - sym(d0))) / dt_s;
    let (c2a, _) = sym_eig2_values(&(rate - 2.0 * a * sym(k0)));
    let (c2b, _) = sym_eig2_values(&(rate - 2.0 * a * sym(k1)));
    let c1 = c1a.min(c1b);
    let c2 = c2a.max(c2b);
    KbCheck { c1_min_eig: if c1.is_finite() { c1 } else { f64::NEG_INFINITY }, c2_max_eig: if c2.is_finite() { c2 } else { f64::INFINITY } }
}

/// Output of [`guard_update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardResult {
    /// Admitted stiffness K₀ + s ΔK.
    pub k: Mat2,
    /// Admitted damping D₀ + s ΔD.
    pub d: Mat2,
    /// Admitted fraction s ∈ [0, 1] of the proposed step (1 = unchanged).
    pub scale: f64,
    /// True when the proposal was scaled back (s < 1).
    pub clipped: bool,
}

/// Scale back a proposed update `(k0, d0) → (k1, d1)` over `dt_s` to the largest fraction for
/// which (C1) and (C2) hold along the whole ramp. If the start itself violates (C1) (or
/// `dt_s` is not positive/finite) the state is held (`scale = 0`), except that a proposal
/// which itself satisfies the conditions as a ramp is accepted.
pub fn guard_update(p: &StabilityGuardParams, k0: &Mat2, d0: &Mat2, k1: &Mat2, d1: &Mat2, dt_s: f64) -> GuardResult {
    let hold = GuardResult { k: *k0, d: *d0, scale: 0.0, clipped: true };
    if !(dt_s > 0.0) || !dt_s.is_finite() || !k1.iter().chain(d1.iter()).all(|v| v.is_finite()) {
        return hold;
    }
    let ok = |s: f64| {
        let k = k0 + s * (k1 - k0);
        let d = d0 + s * (d1 - d0);
        check_ramp(p, k0, d0, &k, &d, dt_s).ok(p.margin)
    };
    if ok(1.0) {
        return GuardResult { k: *k1, d: *d1, scale: 1.0, clipped: false };
    }
    if !ok(0.0) {
        return hold;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if ok(mid) { lo = mid } else { hi = mid }
    }
    GuardResult { k: k0 + lo * (k1 - k0), d: d0 + lo * (d1 - d0), scale: lo, clipped: true }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn spd(rng: &mut Rng, scale: f64) -> Mat2 {
        let a = Mat2::new(rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0));
        scale * (a * a.transpose() + 0.1 * Mat2::identity())
    }

    #[test]
    fn lyapunov_identity_holds() {
        // V̇ computed by finite differences along the exact ODE equals the closed form.
        let mut rng = Rng::new(7);
        let alpha = 0.7;
        for _ in 0..20 {
            let m = spd(&mut rng, 2.0);
            let (k0, kd) = (spd(&mut rng, 50.0), spd(&mut rng, 5.0) - spd(&mut rng, 5.0));
            let (d0, dd) = (spd(&mut rng, 5.0), spd(&mut rng, 1.0) - spd(&mut rng, 1.0));
            let e = crate::math::Vec2::new(rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0));
            let ed = crate::math::Vec2::new(rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0));
            let kt = |t: f64| k0 + t * kd;
            let dt = |t: f64| d0 + t * dd;
            let v = |t: f64, e: &crate::math::Vec2, ed: &crate::math::Vec2| {
                let z = ed + alpha * e;
                0.5 * (z.transpose() * m * z)[0] + 0.5 * (e.transpose() * (kt(t) + alpha * dt(t) - alpha * alpha * m) * e)[0]
            };
            let mi = m.try_inverse().unwrap();
            let edd = -mi * (d0 * ed + k0 * e);
            let h = 1e-6;
            let vp = v(h, &(e + h * ed), &(ed + h * edd));
            let vm = v(-h, &(e - h * ed), &(ed - h * edd));
            let fd = (vp - vm) / (2.0 * h);
            let closed = -(ed.transpose() * (d0 - alpha * m) * ed)[0] + 0.5 * (e.transpose() * (kd + alpha * dd - 2.0 * alpha * k0) * e)[0];
            assert!((fd - closed).abs() < 1e-5 * (1.0 + closed.abs()), "{fd} vs {closed}");
        }
    }

    #[test]
    fn violating_update_is_clipped_compliant_passes() {
        let p = StabilityGuardParams::default();
        let k0 = Mat2::new(150.0, 0.0, 0.0, 750.0);
        let d0 = Mat2::new(12.0, 0.0, 0.0, 12.0);
        // compliant: a 50 % increase over 1 s is below 2αK = 2K
        let k1 = 1.5 * k0;
        let r = guard_update(&p, &k0, &d0, &k1, &d0, 1.0);
        assert!(!r.clipped && r.scale == 1.0 && r.k == k1);
        // violating: ×10 in one second
        let k2 = 10.0 * k0;
        assert!(!check_ramp(&p, &k0, &d0, &k2, &d0, 1.0).ok(p.margin));
        let r = guard_update(&p, &k0, &d0, &k2, &d0, 1.0);
        assert!(r.clipped && r.scale < 1.0 && r.scale > 0.0);
        // the admitted step satisfies the conditions and sits on their boundary:
        // K̇ − 2αK₀ = 0 along the stiffer axis → s·9K₀ = 2K₀ → s = 2/9
        assert!(check_ramp(&p, &k0, &d0, &r.k, &r.d, 1.0).ok(0.0));
        assert!((r.scale - 2.0 / 9.0).abs() < 1e-6, "{}", r.scale);
        // decreases always pass while D stays ≻ αM
        let r = guard_update(&p, &k0, &d0, &(0.1 * k0), &(0.5 * d0), 1.0);
        assert!(!r.clipped);
        // damping below αM (3 N·s/m) is clipped at the boundary
        let r = guard_update(&p, &k0, &d0, &(0.5 * k0), &(0.1 * d0), 1.0);
        assert!(r.clipped && (r.d[(0, 0)] - 3.0).abs() < 1e-6, "{}", r.d);
    }
}
