//! The one maths facade of the core: elementary functions and small fixed-size linear algebra
//! (stack only, no allocation).
//!
//! **Elementary functions.** Every `exp`, `log`, `sin`, `atan2`, … in the crate is called as
//! `crate::math::name`, and each name here is the pure-Rust [`libm`] routine of the same name (the
//! fdlibm/musl algorithms, < 1 ulp for every double). libm is plain IEEE arithmetic, so std and
//! no_std builds and every IEEE-754 platform give the same bits, which the recordings'
//! bit-identical re-runs rely on. The names are the C library's (`log` is the natural
//! logarithm, `sincos` returns `(sin x, cos x)`), so a contributor never has to choose between
//! two implementations of one function.
use nalgebra::{Matrix2, Vector2};

pub use libm::{
    acos, asin, atan, atan2, atanh, ceil, cos, erf, exp, exp2, fabs, floor, hypot, log, log1p, pow, round, sin, sincos, sqrt,
    tanh, tgamma,
};

/// 2-vector of f64 (a sagittal-plane point, joint angles, forces...).
pub type Vec2 = Vector2<f64>;
/// 2×2 matrix of f64 (stiffness, damping, Jacobian, mass matrix...).
pub type Mat2 = Matrix2<f64>;

/// Counter-clockwise rotation matrix R(α) (L-Eq 15).
#[inline]
pub fn rotation(alpha_rad: f64) -> Mat2 {
    let (s, c) = sincos(alpha_rad);
    Mat2::new(c, -s, s, c)
}

/// True when every element of the vector is finite.
#[inline]
pub fn all_finite2(v: &Vec2) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

/// True when every element of the matrix is finite.
#[inline]
pub fn all_finite22(m: &Mat2) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// Eigen-decomposition of a symmetric 2×2 matrix, closed form.
///
/// Returns `(lambda_max, lambda_min, angle_rad)` where `angle_rad` ∈ (−π/2, π/2] is the angle
/// of the eigenvector of `lambda_max` to the x axis. Only the symmetric part of `m` is used.
pub fn sym_eig2(m: &Mat2) -> (f64, f64, f64) {
    let (hi, lo) = sym_eig2_values(m);
    let b = 0.5 * (m[(0, 1)] + m[(1, 0)]);
    (hi, lo, 0.5 * atan2(2.0 * b, m[(0, 0)] - m[(1, 1)]))
}

/// Eigenvalues `(λ_max, λ_min)` of the symmetric part of `m`: [`sym_eig2`] without the axis
/// angle (the same operations, so the same bits; saves its `atan2` where only the eigenvalues
/// matter, e.g. the stability guard's conditions and the hybrid AAN's rate limit).
#[inline]
pub fn sym_eig2_values(m: &Mat2) -> (f64, f64) {
    let a = m[(0, 0)];
    let d = m[(1, 1)];
    let b = 0.5 * (m[(0, 1)] + m[(1, 0)]);
    let mean = 0.5 * (a + d);
    let half_diff = 0.5 * (a - d);
    let r = hypot(half_diff, b);
    (mean + r, mean - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sym_eig2_matches_rotated_diagonal() {
        // R diag(3, 1) Rᵀ has eigenvalues 3, 1 and major axis at the rotation angle.
        for &alpha in &[0.0, 0.3, 1.0, -0.7, 1.5] {
            let r = rotation(alpha);
            let m = r * Mat2::new(3.0, 0.0, 0.0, 1.0) * r.transpose();
            let (l1, l2, ang) = sym_eig2(&m);
            assert!((l1 - 3.0).abs() < 1e-12 && (l2 - 1.0).abs() < 1e-12);
            // axis angles are equal modulo π
            let d = (ang - alpha).rem_euclid(core::f64::consts::PI);
            assert!(d < 1e-9 || (core::f64::consts::PI - d) < 1e-9, "alpha {alpha} got {ang}");
        }
    }
}
