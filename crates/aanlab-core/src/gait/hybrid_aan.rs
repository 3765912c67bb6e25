//! Hybrid end-point assist-as-needed law: the stiffness-ellipse adaptation of L-Eq 13–23.
//!
//! Swing is split into `n_windows` equal windows (default 12). During a cycle the ankle
//! error `e = x_ref − x_act` (L-Eq 14) is accumulated per window; at the cycle end, with the
//! window mean `e_{s,w}`:
//!
//! ```text
//! α_{s,w}    = atan2(e_y, e_x)                                   (L-Eq 15)
//! K̄_{s+1,w} = γ K̄_{s,w} + f(e_{s,w}) R(α) G_K R(α)ᵀ              (L-Eq 13, 16)
//! ```
//!
//! with γ = 0.9, G_K = diag(0.1, 0.01), K̄₀ = I and `f` the per-window AGGF deadband
//! ([`crate::gait::aggf::Aggf2`]). K̄ is symmetric PSD and, because f ≤ 1 and
//! G_K ⪯ (1 − γ) I, its eigenvalues stay ≤ 1. A constant unit-weighted error along α drives
//! K̄ to R(α) diag(1, 0.1) R(α)ᵀ (design.md 3.5).
//!
//! **Device path** (what the robot renders, L-Eq 17–23), recomputed per window at the update
//! so that the 1 kHz step only looks it up:
//! 1. `Kx = M_K K̄` (L-Eq 17–18, M_K = diag(1500, 7500) N/m), symmetrised (L-Eq 19);
//! 2. off-diagonal bound |K12| ≤ √(K11K22) − ρ, ρ = 0.1 √(K11K22) (L-Eq 22–23), which keeps
//!    det Kx ≥ 0.19 K11 K22 > 0 (positive definite);
//! 3. damping tied to stiffness: `B̄ = √K̄` (matrix square root: same principal axes,
//!    eigenvalues √λ) and `Bx = M_B B̄` (L-Eq 20–21, M_B = diag(40, 40) N·s/m). Critical
//!    damping of a mass m on a spring K is 2√(mK), so a damping that follows √K keeps the
//!    damping ratio of every principal direction constant while K̄ adapts (exactly so for an
//!    isotropic M_K, and never lower than at full stiffness because √λ ≥ λ for λ ≤ 1): if the
//!    device is (over-)damped at full stiffness it stays so at every level and orientation.
//!    B̄ ≤ 1 whenever K̄ ≤ 1. (chosen; the paper only says "the damping was tied to the
//!    stiffness to guarantee a critically damped (or overdamped) system").
//! 4. rate limit: the change of Kx (Bx) per update, measured by the largest |eigenvalue| of
//!    the difference, is at most `max_delta_k_fraction · λ_max(M_K)` (`… M_B`);
//! 5. the Kronander–Billard guard ([`crate::gait::stability`]) over `update_interval_s`.
//!
//! Steps 2–5 act on the applied `Kx, Bx` only; K̄ itself is the pure L-Eq 13 state the paper
//! reports (L-Fig 9, 11). The bound in step 2 is preserved by steps 4–5 because both return
//! a convex combination of two matrices that satisfy it, and the set
//! {K : |K12| ≤ c√(K11K22)} is a convex cone.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use crate::error::{in_range, positive, ParamError};
use crate::gait::aggf::Aggf2;
use crate::gait::stability::{guard_update, StabilityGuardParams};
use crate::math::{rotation, sym_eig2, sym_eig2_values, Mat2, Vec2};

/// Largest supported number of swing windows.
pub const MAX_SWING_WINDOWS: usize = 32;
/// Default number of swing windows.
pub const DEFAULT_SWING_WINDOWS: usize = 12;

/// Window index of a swing progress in [0, 1) for `n` windows (clamped).
#[inline]
pub fn swing_window(progress: f64, n: usize) -> usize {
    // trunc(n σ) clamped to 0..=n−1 (NaN → 0)
    let n = n.min(u32::MAX as usize) as u32;
    crate::gait::window_index(progress * n as f64, n.saturating_sub(1))
}

/// Parameters of the hybrid AAN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridAanParams {
    /// Number of equal swing windows N (1 ≤ N ≤ [`MAX_SWING_WINDOWS`]). Default 12.
    pub n_windows: usize,
    /// Forgetting factor γ_x (L-Eq 13). Paper: 0.9.
    pub gamma: f64,
    /// Diagonal of the gain ellipse G_K (L-Eq 13). Paper: (0.1, 0.01).
    pub g_k: Vec2,
    /// Stiffness scaling M_K (N/m), L-Eq 18: diag(1500, 7500). Use diag(1500, 1500) for the
    /// paper's "ideal" equal case (L-Fig 14).
    pub m_k: Mat2,
    /// Damping scaling M_B (N·s/m), L-Eq 21: diag(40, 40).
    pub m_b: Mat2,
    /// ρ as a fraction of √(K11K22) (L-Eq 23): 0.1.
    pub rho_fraction: f64,
    /// Rate limit on Kx per update as a fraction of λ_max(M_K). Chosen 0.2: twice the largest
    /// change L-Eq 13 itself can make in one update (10 % decay or +0.1), so it binds only
    /// after a parameter change or a restore from an inconsistent snapshot.
    pub max_delta_k_fraction: f64,
    /// Rate limit on Bx per update as a fraction of λ_max(M_B). Chosen 0.35 (√ coupling
    /// changes B̄ faster than K̄ at low stiffness).
    pub max_delta_b_fraction: f64,
    /// Stability guard; `None` disables it.
    pub guard: Option<StabilityGuardParams>,
    /// Time over which an update takes effect (s), used by the guard. Chosen: one gait
    /// cycle, 1.2 s (the gait steps between which the paper bounds the change).
    pub update_interval_s: f64,
    /// Per-window deadband (only the first `n_windows` are used).
    pub deadbands: [Aggf2; MAX_SWING_WINDOWS],
}

impl Default for HybridAanParams {
    fn default() -> Self {
        Self {
            n_windows: DEFAULT_SWING_WINDOWS,
            gamma: 0.9,
            g_k: Vec2::new(0.1, 0.01),
            m_k: Mat2::new(1500.0, 0.0, 0.0, 7500.0),
            m_b: Mat2::new(40.0, 0.0, 0.0, 40.0),
            rho_fraction: 0.1,
            max_delta_k_fraction: 0.2,
            max_delta_b_fraction: 0.35,
            guard: Some(StabilityGuardParams::default()),
            update_interval_s: 1.2,
            deadbands: [Aggf2::default(); MAX_SWING_WINDOWS],
        }
    }
}

fn spd_check(field: &'static str, m: &Mat2) -> Result<(), ParamError> {
    let (_, lmin, _) = sym_eig2(m);
    let asym = (m[(0, 1)] - m[(1, 0)]).abs();
    if !(lmin > 0.0) || asym > 1e-12 * m.norm() || !m.iter().all(|v| v.is_finite()) {
        return Err(ParamError { field, value: lmin, allowed: "a symmetric positive definite matrix (min eigenvalue > 0)" });
    }
    Ok(())
}

impl HybridAanParams {
    /// Check every field; returns the validated copy.
    pub fn validated(self) -> Result<Self, ParamError> {
        if self.n_windows == 0 || self.n_windows > MAX_SWING_WINDOWS {
            return Err(ParamError { field: "hybrid_aan.n_windows", value: self.n_windows as f64, allowed: "an integer 1 ≤ N ≤ 32" });
        }
        if !(self.gamma > 0.0 && self.gamma < 1.0) {
            return Err(ParamError { field: "hybrid_aan.gamma", value: self.gamma, allowed: "0 < γ < 1" });
        }
        for v in [self.g_k.x, self.g_k.y] {
            crate::error::non_negative("hybrid_aan.g_k", v, ">= 0")?;
        }
        spd_check("hybrid_aan.m_k", &self.m_k)?;
        spd_check("hybrid_aan.m_b", &self.m_b)?;
        in_range("hybrid_aan.rho_fraction", self.rho_fraction, 0.0, 0.99, "0 ≤ ρ fraction < 1")?;
        positive("hybrid_aan.max_delta_k_fraction", self.max_delta_k_fraction, "> 0")?;
        positive("hybrid_aan.max_delta_b_fraction", self.max_delta_b_fraction, "> 0")?;
        positive("hybrid_aan.update_interval_s", self.update_interval_s, "> 0 s")?;
        Ok(self)
    }
}

/// What one window saw at the last update (for L-Fig 11 and 14 metrics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowRecord {
    /// Weighted error f(e) ∈ [0, 1].
    pub f: f64,
    /// Mean ankle error e = x_ref − x (m).
    pub e: Vec2,
    /// α = atan2(e_y, e_x) (rad).
    pub alpha_rad: f64,
    /// K̄ after the update.
    pub k_bar: Mat2,
    /// Number of samples averaged into e.
    pub samples: u32,
    /// Fraction of the proposed device-gain change admitted by the rate limit × guard.
    pub admitted: f64,
    /// True when the stability guard clipped this window.
    pub guard_clipped: bool,
}

impl Default for WindowRecord {
    fn default() -> Self {
        Self { f: 0.0, e: Vec2::zeros(), alpha_rad: 0.0, k_bar: Mat2::identity(), samples: 0, admitted: 1.0, guard_clipped: false }
    }
}

/// Adaptation state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridAanState {
    /// Normalised stiffness K̄ per window (pure L-Eq 13).
    pub k_bar: [Mat2; MAX_SWING_WINDOWS],
    /// Applied end-point stiffness Kx per window (N/m), after L-Eq 17–23, rate limit, guard.
    pub k_x: [Mat2; MAX_SWING_WINDOWS],
    /// Applied end-point damping Bx per window (N·s/m).
    pub b_x: [Mat2; MAX_SWING_WINDOWS],
    /// Last update per window.
    pub last: [WindowRecord; MAX_SWING_WINDOWS],
    /// Updates done.
    pub step: u32,
    /// Total number of window updates clipped by the guard.
    pub guard_clips: u32,
    acc_e: [Vec2; MAX_SWING_WINDOWS],
    n: [u32; MAX_SWING_WINDOWS],
}

/// Saved adaptation of the hybrid AAN (plain data).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridAanSnapshot {
    /// Number of windows the snapshot was made with.
    pub n_windows: usize,
    /// Updates done.
    pub step: u32,
    /// K̄ per window.
    pub k_bar: [Mat2; MAX_SWING_WINDOWS],
    /// Applied Kx per window (N/m).
    pub k_x: [Mat2; MAX_SWING_WINDOWS],
    /// Applied Bx per window (N·s/m).
    pub b_x: [Mat2; MAX_SWING_WINDOWS],
}

/// Matrix square root of a symmetric PSD 2×2 matrix, closed form
/// √A = (A + √det·I) / √(tr + 2√det).
#[inline]
pub fn sqrtm_spd(a: &Mat2) -> Mat2 {
    let a = 0.5 * (a + a.transpose());
    let s = crate::math::sqrt(a.determinant().max(0.0));
    let t = crate::math::sqrt((a.trace() + 2.0 * s).max(0.0));
    if t > 0.0 { (a + s * Mat2::identity()) / t } else { Mat2::zeros() }
}

/// The hybrid AAN: params + state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridAan {
    /// Validated parameters.
    pub params: HybridAanParams,
    /// Adaptation state.
    pub state: HybridAanState,
}

impl HybridAan {
    /// New law: K̄ = I in every window, device gains from it.
    pub fn new(params: HybridAanParams) -> Result<Self, ParamError> {
        let params = params.validated()?;
        let mut s = Self {
            params,
            state: HybridAanState {
                k_bar: [Mat2::identity(); MAX_SWING_WINDOWS],
                k_x: [Mat2::zeros(); MAX_SWING_WINDOWS],
                b_x: [Mat2::zeros(); MAX_SWING_WINDOWS],
                last: [WindowRecord::default(); MAX_SWING_WINDOWS],
                step: 0,
                guard_clips: 0,
                acc_e: [Vec2::zeros(); MAX_SWING_WINDOWS],
                n: [0; MAX_SWING_WINDOWS],
            },
        };
        let (k, b) = s.device_gains(&Mat2::identity());
        s.state.k_x = [k; MAX_SWING_WINDOWS];
        s.state.b_x = [b; MAX_SWING_WINDOWS];
        Ok(s)
    }

    /// Number of windows.
    #[inline]
    pub fn n_windows(&self) -> usize {
        self.params.n_windows
    }

    /// L-Eq 17–23 and the damping coupling for a given K̄ (no rate limit, no guard).
    pub fn device_gains(&self, k_bar: &Mat2) -> (Mat2, Mat2) {
        let p = &self.params;
        let kx = p.m_k * k_bar;
        let mut kx = 0.5 * (kx + kx.transpose()); // L-Eq 19
        let g = crate::math::sqrt((kx[(0, 0)] * kx[(1, 1)]).max(0.0));
        let bound = g - p.rho_fraction * g; // L-Eq 22–23
        let off = kx[(0, 1)].clamp(-bound, bound);
        kx[(0, 1)] = off;
        kx[(1, 0)] = off;
        let bx = p.m_b * sqrtm_spd(k_bar);
        (kx, 0.5 * (bx + bx.transpose()))
    }

    /// Add one sample of the ankle error `e = x_ref − x` (m) to window `w`.
    #[inline]
    pub fn accumulate(&mut self, w: usize, e: &Vec2) {
        // 0·e is 0 for finite e and NaN for ±∞ or NaN: one test for both components
        if w < self.params.n_windows && (e * 0.0).sum() == 0.0 {
            self.state.acc_e[w] += e;
            self.state.n[w] += 1;
        }
    }

    /// One L-Eq 13 update of window `w` with mean error `e` and weight `f` (clamped to
    /// [0, 1]), followed by the device path. Exposed for point simulations (L-Fig 9).
    pub fn update_window(&mut self, w: usize, e: &Vec2, f: f64) {
        let lims = self.rate_limits();
        self.update_window_lim(w, e, f, lims);
    }

    /// Rate limits `(|ΔKx|max, |ΔBx|max)` of the device path: the configured fractions of
    /// λ_max(M_k), λ_max(M_b) (constant for the parameters).
    #[inline]
    fn rate_limits(&self) -> (f64, f64) {
        let p = &self.params;
        (p.max_delta_k_fraction * sym_eig2(&p.m_k).0, p.max_delta_b_fraction * sym_eig2(&p.m_b).0)
    }

    /// [`Self::update_window`] with the rate limits ([`Self::rate_limits`]) given.
    fn update_window_lim(&mut self, w: usize, e: &Vec2, f: f64, lims: (f64, f64)) {
        if w >= self.params.n_windows {
            return;
        }
        let f = if f.is_finite() { f.clamp(0.0, 1.0) } else { 1.0 };
        let alpha = if e.x.is_finite() && e.y.is_finite() { crate::math::atan2(e.y, e.x) } else { 0.0 };
        let r = rotation(alpha);
        let gk = Mat2::new(self.params.g_k.x, 0.0, 0.0, self.params.g_k.y);
        let kb = self.params.gamma * self.state.k_bar[w] + f * (r * gk * r.transpose());
        let kb = 0.5 * (kb + kb.transpose());
        self.state.k_bar[w] = kb;
        let (admitted, clipped) = self.apply_device_path(w, lims);
        self.state.last[w] = WindowRecord { f, e: *e, alpha_rad: alpha, k_bar: kb, samples: self.state.n[w], admitted, guard_clipped: clipped };
    }

    fn apply_device_path(&mut self, w: usize, (lim_k, lim_b): (f64, f64)) -> (f64, bool) {
        let p = &self.params;
        let (k1, b1) = self.device_gains(&self.state.k_bar[w]);
        let (k0, b0) = (self.state.k_x[w], self.state.b_x[w]);
        // rate limit (largest |eigenvalue| of the symmetric change)
        let norm = |m: &Mat2| {
            let (a, b) = sym_eig2_values(m);
            a.abs().max(b.abs())
        };
        let (nk, nb) = (norm(&(k1 - k0)), norm(&(b1 - b0)));
        let mut s = 1.0f64;
        if nk > lim_k {
            s = s.min(lim_k / nk);
        }
        if nb > lim_b {
            s = s.min(lim_b / nb);
        }
        let (k1, b1) = (k0 + s * (k1 - k0), b0 + s * (b1 - b0));
        let (k, b, gs, clipped) = match &p.guard {
            Some(g) => {
                let r = guard_update(g, &k0, &b0, &k1, &b1, p.update_interval_s);
                (r.k, r.d, r.scale, r.clipped)
            }
            None => (k1, b1, 1.0, false),
        };
        if clipped {
            self.state.guard_clips += 1;
        }
        self.state.k_x[w] = k;
        self.state.b_x[w] = b;
        (s * gs, clipped)
    }

    /// Cycle-end update: per-window mean error, f from the window's AGGF, L-Eq 13 and the
    /// device path. Windows without samples are left unchanged. Clears the accumulators.
    pub fn end_cycle(&mut self) {
        let lims = self.rate_limits();
        for w in 0..self.params.n_windows {
            let n = self.state.n[w];
            if n > 0 {
                let e = self.state.acc_e[w] / n as f64;
                let f = self.params.deadbands[w].weight(&e);
                self.update_window_lim(w, &e, f, lims);
            }
            self.state.acc_e[w] = Vec2::zeros();
            self.state.n[w] = 0;
        }
        self.state.step += 1;
    }

    /// Applied gains (Kx, Bx) of window `w` (clamped to the last window).
    #[inline]
    pub fn gains(&self, w: usize) -> (&Mat2, &Mat2) {
        let w = w.min(self.params.n_windows - 1);
        (&self.state.k_x[w], &self.state.b_x[w])
    }

    /// L-Fig 11 metric: mean over windows of λ_max(K̄).
    pub fn mean_normalised_stiffness(&self) -> f64 {
        let n = self.params.n_windows;
        (0..n).map(|w| sym_eig2(&self.state.k_bar[w]).0).sum::<f64>() / n as f64
    }

    /// Plain-data snapshot.
    pub fn snapshot(&self) -> HybridAanSnapshot {
        HybridAanSnapshot { n_windows: self.params.n_windows, step: self.state.step, k_bar: self.state.k_bar, k_x: self.state.k_x, b_x: self.state.b_x }
    }

    /// Resume from a snapshot. The window count must match; K̄ must be finite, symmetric
    /// PSD with eigenvalues ≤ 1 (within 1e-9); applied gains must be finite.
    pub fn restore(&mut self, s: &HybridAanSnapshot) -> Result<(), ParamError> {
        if s.n_windows != self.params.n_windows {
            return Err(ParamError { field: "hybrid_aan.snapshot.n_windows", value: s.n_windows as f64, allowed: "the controller's n_windows" });
        }
        for w in 0..s.n_windows {
            let kb = &s.k_bar[w];
            let (l1, l2, _) = sym_eig2(kb);
            if !kb.iter().all(|v| v.is_finite()) || l2 < -1e-9 || l1 > 1.0 + 1e-9 || (kb[(0, 1)] - kb[(1, 0)]).abs() > 1e-9 {
                return Err(ParamError { field: "hybrid_aan.snapshot.k_bar", value: l1, allowed: "symmetric with eigenvalues in [0, 1]" });
            }
            if !s.k_x[w].iter().chain(s.b_x[w].iter()).all(|v| v.is_finite()) {
                return Err(ParamError { field: "hybrid_aan.snapshot.k_x", value: f64::NAN, allowed: "finite gains" });
            }
            let (_, kmin, _) = sym_eig2(&s.k_x[w]);
            if !(kmin > 0.0) {
                return Err(ParamError { field: "hybrid_aan.snapshot.k_x", value: kmin, allowed: "positive definite (min eigenvalue > 0 N/m)" });
            }
            if let Some(g) = &self.params.guard {
                // the guard can only keep (C1) if the resumed damping satisfies it
                let (_, c1, _) = sym_eig2(&(0.5 * (s.b_x[w] + s.b_x[w].transpose()) - g.alpha_per_s * g.apparent_mass_kg));
                if !(c1 > g.margin) {
                    return Err(ParamError { field: "hybrid_aan.snapshot.b_x", value: c1, allowed: "damping with B_x − αM positive definite (stability guard C1)" });
                }
            }
        }
        self.state.k_bar = s.k_bar;
        self.state.k_x = s.k_x;
        self.state.b_x = s.b_x;
        self.state.step = s.step;
        self.state.acc_e = [Vec2::zeros(); MAX_SWING_WINDOWS];
        self.state.n = [0; MAX_SWING_WINDOWS];
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_constant_error_alpha0() {
        // K̄_s = γ^s I + (1 − γ^s)/(1 − γ) G_K for f = 1, α = 0.
        let mut a = HybridAan::new(HybridAanParams::default()).unwrap();
        for s in 1..=50 {
            a.update_window(0, &Vec2::new(1.0, 0.0), 1.0);
            let gs = 0.9f64.powi(s);
            let expect = gs * Mat2::identity() + (1.0 - gs) / 0.1 * Mat2::new(0.1, 0.0, 0.0, 0.01);
            assert!((a.state.k_bar[0] - expect).norm() < 1e-12);
        }
    }

    #[test]
    fn fixed_point_rotated() {
        let mut a = HybridAan::new(HybridAanParams::default()).unwrap();
        let alpha = 0.7;
        for _ in 0..400 {
            a.update_window(2, &Vec2::new(crate::math::cos(alpha), crate::math::sin(alpha)), 1.0);
        }
        let r = rotation(alpha);
        let expect = r * Mat2::new(1.0, 0.0, 0.0, 0.1) * r.transpose();
        assert!((a.state.k_bar[2] - expect).norm() < 1e-12);
    }

    #[test]
    fn device_path_symmetric_pd_bounded() {
        let mut a = HybridAan::new(HybridAanParams::default()).unwrap();
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..200 {
            let w = (rng.uniform() * 12.0) as usize;
            let ang = rng.uniform_in(-3.0, 3.0);
            let f = rng.uniform();
            a.update_window(w, &Vec2::new(crate::math::cos(ang), crate::math::sin(ang)), f);
            let (k, b) = a.gains(w);
            assert_eq!(k[(0, 1)], k[(1, 0)]);
            let (_, kmin, _) = sym_eig2(k);
            let (_, bmin, _) = sym_eig2(b);
            assert!(kmin > 0.0 && bmin > 0.0);
            assert!(k[(0, 1)].abs() <= 0.9 * (k[(0, 0)] * k[(1, 1)]).sqrt() + 1e-9);
            let (kbmax, kbmin, _) = sym_eig2(&a.state.k_bar[w]);
            assert!(kbmax <= 1.0 + 1e-12 && kbmin >= -1e-12);
        }
    }

    #[test]
    fn guard_clips_fast_growth() {
        // Let K̄ decay for 40 steps, then a saturated error: the requested jump of the applied
        // Kx is bounded by the Kronander–Billard guard.
        let mut a = HybridAan::new(HybridAanParams::default()).unwrap();
        for _ in 0..40 {
            a.update_window(0, &Vec2::zeros(), 0.0);
        }
        let (k_before, b_before) = (a.state.k_x[0], a.state.b_x[0]);
        a.update_window(0, &Vec2::new(0.0, 1.0), 1.0);
        let (k_prop, _) = a.device_gains(&a.state.k_bar[0]);
        let rec = a.state.last[0];
        assert!(rec.guard_clipped && rec.admitted < 1.0);
        // the admitted ramp satisfies (C1) and (C2); the unguarded one would not
        let g = StabilityGuardParams::default();
        let check = crate::gait::stability::check_ramp(&g, &k_before, &b_before, &a.state.k_x[0], &a.state.b_x[0], 1.2);
        assert!(check.ok(0.0), "{check:?}");
        assert!(sym_eig2(&a.state.k_x[0]).0 < sym_eig2(&k_prop).0);
        let s = a.snapshot();
        let mut b = HybridAan::new(HybridAanParams::default()).unwrap();
        b.restore(&s).unwrap();
        assert_eq!(b.state.k_bar, a.state.k_bar);
        let mut bad = s;
        bad.k_bar[0] = 2.0 * Mat2::identity();
        assert!(b.restore(&bad).is_err());
    }

    #[test]
    fn sqrtm_squares_back() {
        let r = rotation(0.3);
        let a = r * Mat2::new(0.8, 0.0, 0.0, 0.05) * r.transpose();
        let s = sqrtm_spd(&a);
        assert!((s * s - a).norm() < 1e-14);
    }
}
