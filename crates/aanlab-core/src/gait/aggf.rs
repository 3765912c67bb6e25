//! Asymmetric generalised Gaussian deadbands (AGGF) for the end-point error weighting
//! `f_Kx[e]` of L-Eq 13 (L-Fig 8; Elguebaly & Bouguila 2013; design.md 3.5).
//!
//! The 1-D AGGF of Elguebaly & Bouguila, peak-normalised (its normaliser dropped), is
//!
//! ```text
//! g(e) = exp(−A(β) · (|e − μ| / σ_side)^β),   σ_side = σ_l for e < μ, σ_r for e ≥ μ,
//! A(β) = [Γ(3/β) / Γ(1/β)]^(β/2)
//! ```
//!
//! With this `A(β)` the symmetric density has standard deviation σ. For a large shape β the
//! function is a flat plateau with a steep edge at `|e − μ| → √3·σ_side` (the half-width of a
//! uniform distribution of SD σ), so [`Aggf1::from_half_width`] sets `σ = w / √3`.
//!
//! The 2-D weighting multiplies the x and y factors (design.md 3.5):
//! `f(e) = 1 − g_x(e_x) · g_y(e_y)`, which is 0 at the centre, ≈ 0 inside the deadband
//! box and → 1 outside it. Error sign convention of L-Eq 14: `e = x_ref − x_act`, so `e_y > 0`
//! means the foot is *below* the reference (lost clearance) and `e_x > 0` that it lags behind.
use crate::error::{positive, ParamError};
use crate::math::Vec2;

/// Shape factor A(β) = [Γ(3/β)/Γ(1/β)]^(β/2) of the generalised Gaussian.
pub fn shape_factor(beta: f64) -> f64 {
    let r = crate::math::tgamma(3.0 / beta) / crate::math::tgamma(1.0 / beta);
    crate::math::pow(r, 0.5 * beta)
}

/// One-dimensional peak-normalised AGGF. `A(β)` is computed once at construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggf1 {
    /// Centre μ (m).
    pub mu: f64,
    /// Width σ_l on the negative side (m).
    pub sigma_left: f64,
    /// Width σ_r on the positive side (m).
    pub sigma_right: f64,
    /// Shape β (dimensionless, 2 = Gaussian, large = flat deadband).
    pub beta: f64,
    a_beta: f64,
}

impl Aggf1 {
    /// Validated AGGF: widths > 0, `0.5 ≤ β ≤ 100` (Γ(1/β) overflows for smaller β).
    pub fn new(mu: f64, sigma_left: f64, sigma_right: f64, beta: f64) -> Result<Self, ParamError> {
        if !mu.is_finite() {
            return Err(ParamError { field: "aggf.mu", value: mu, allowed: "a finite centre in m" });
        }
        positive("aggf.sigma_left", sigma_left, "> 0 m")?;
        positive("aggf.sigma_right", sigma_right, "> 0 m")?;
        crate::error::in_range("aggf.beta", beta, 0.5, 100.0, "0.5 ≤ β ≤ 100")?;
        Ok(Self { mu, sigma_left, sigma_right, beta, a_beta: shape_factor(beta) })
    }

    /// AGGF whose plateau (for large β) spans `[μ − w_left, μ + w_right]`: σ = w/√3.
    pub fn from_half_width(mu: f64, w_left: f64, w_right: f64, beta: f64) -> Result<Self, ParamError> {
        positive("aggf.half_width_left", w_left, "> 0 m")?;
        positive("aggf.half_width_right", w_right, "> 0 m")?;
        let s3 = crate::math::sqrt(3.0);
        Self::new(mu, w_left / s3, w_right / s3, beta)
    }

    /// The precomputed A(β).
    pub fn a_beta(&self) -> f64 {
        self.a_beta
    }

    /// Peak-normalised value `g(e) = exp(−A(β) |(e − μ)/σ|^β) ∈ (0, 1]`, 1 at `e = μ`
    /// (σ = σ_l left of μ, σ_r right of it).
    #[inline]
    pub fn value(&self, e: f64) -> f64 {
        let d = e - self.mu;
        let s = if d < 0.0 { self.sigma_left } else { self.sigma_right };
        let z = crate::math::fabs(d) / s;
        crate::math::exp(-self.a_beta * crate::math::pow(z, self.beta))
    }
}

/// Two-dimensional deadband: product of an x and a y AGGF (design.md 3.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggf2 {
    /// Factor along x (horizontal, forward positive).
    pub x: Aggf1,
    /// Factor along y (vertical, up positive).
    pub y: Aggf1,
}

impl Aggf2 {
    /// Deadband box with half-widths `(−x, +x, −y, +y)` in m and common shape β.
    pub fn from_half_widths(w_neg_x: f64, w_pos_x: f64, w_neg_y: f64, w_pos_y: f64, beta: f64) -> Result<Self, ParamError> {
        Ok(Self {
            x: Aggf1::from_half_width(0.0, w_neg_x, w_pos_x, beta)?,
            y: Aggf1::from_half_width(0.0, w_neg_y, w_pos_y, beta)?,
        })
    }

    /// Weighted error `f(e) = 1 − g_x(e_x) g_y(e_y) ∈ [0, 1)`: ≈ 0 inside, → 1 outside.
    /// A non-finite error gives 1 (treated as far outside the deadband).
    #[inline]
    pub fn weight(&self, e: &Vec2) -> f64 {
        let f = 1.0 - self.x.value(e.x) * self.y.value(e.y);
        if f.is_finite() { f.clamp(0.0, 1.0) } else { 1.0 }
    }
}

impl Default for Aggf2 {
    /// Chosen default deadband: ±2 cm horizontally, ±1 cm vertically, β = 8.
    fn default() -> Self {
        Self::from_half_widths(0.02, 0.02, 0.01, 0.01, 8.0).expect("valid default")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_factor_gaussian_is_one_half() {
        // β = 2: Γ(3/2)/Γ(1/2) = 1/2 → A = 1/2: exp(−x²/(2σ²)), the Gaussian.
        assert!((shape_factor(2.0) - 0.5).abs() < 1e-12);
        // β = 1: Γ(3)/Γ(1) = 2 → A = √2 (Laplace with SD σ).
        assert!((shape_factor(1.0) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn weight_properties() {
        let f = Aggf2::from_half_widths(0.02, 0.04, 0.01, 0.03, 10.0).unwrap();
        assert!(f.weight(&Vec2::zeros()).abs() < 1e-15, "f(0) = 0");
        assert!(f.weight(&Vec2::new(0.005, 0.002)) < 1e-3, "inside the deadband");
        assert!(f.weight(&Vec2::new(0.2, 0.0)) > 1.0 - 1e-12, "far away");
        assert!(f.weight(&Vec2::new(0.0, -0.3)) > 1.0 - 1e-12);
        // asymmetry: −x side (2 cm) is tighter than +x (4 cm)
        assert!(f.weight(&Vec2::new(-0.025, 0.0)) > 0.5 && f.weight(&Vec2::new(0.025, 0.0)) < 0.01);
        // monotone in |e| along rays
        for &(dx, dy) in &[(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.6, -0.8)] {
            let mut last = -1.0;
            for i in 0..400 {
                let r = i as f64 * 2.5e-4;
                let w = f.weight(&Vec2::new(r * dx, r * dy));
                assert!(w >= last - 1e-15);
                last = w;
            }
        }
        assert_eq!(f.weight(&Vec2::new(f64::NAN, 0.0)), 1.0);
    }

    #[test]
    fn edge_at_sqrt3_sigma_for_large_beta() {
        let a = Aggf1::from_half_width(0.0, 0.01, 0.01, 60.0).unwrap();
        assert!(a.value(0.0095) > 0.9 && a.value(0.0105) < 0.1);
        assert!(Aggf1::new(0.0, -1.0, 1.0, 2.0).is_err());
    }
}
