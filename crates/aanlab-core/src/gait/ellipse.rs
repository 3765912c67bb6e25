//! Stiffness-ellipse metrics, force fields and equivalent end-point stiffness
//! (L-Appendix 1, Mussa-Ivaldi et al. 1985; design.md 3.6).
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use crate::gait::kinematics::{jacobian, LegGeometry};
use crate::math::{sym_eig2, Mat2, Vec2};
use core::f64::consts::{FRAC_PI_2, PI};

/// Size, shape and orientation of a stiffness ellipse (symmetric part of `K`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipseMetrics {
    /// Largest eigenvalue λ_max (N/m, or normalised for K̄).
    pub size: f64,
    /// Ratio λ_max / λ_min (∞ when λ_min ≤ 0).
    pub shape: f64,
    /// Angle of the major axis to the x axis (rad), in (−π/2, π/2].
    pub orientation_rad: f64,
    /// Smallest eigenvalue λ_min.
    pub minor: f64,
}

/// Ellipse metrics of the symmetric part of `k`.
pub fn ellipse_metrics(k: &Mat2) -> EllipseMetrics {
    let (l1, l2, ang) = sym_eig2(k);
    let shape = if l2 > 0.0 { l1 / l2 } else { f64::INFINITY };
    EllipseMetrics { size: l1, shape, orientation_rad: ang, minor: l2 }
}

/// Restoring force `F = K (x_ref − x)` (N) at the point `x`.
#[inline]
pub fn restoring_force(k: &Mat2, x_ref: &Vec2, x: &Vec2) -> Vec2 {
    k * (x_ref - x)
}

/// Force field over caller-provided points, written into `out` (allocation free).
/// Only `min(points.len(), out.len())` entries are written.
pub fn force_field_into(k: &Mat2, x_ref: &Vec2, points: &[Vec2], out: &mut [Vec2]) {
    for (p, o) in points.iter().zip(out.iter_mut()) {
        *o = restoring_force(k, x_ref, p);
    }
}

/// Default tolerance on |det J| (m²/rad²) below which a pose counts as singular.
pub const DEFAULT_DET_TOL: f64 = 1e-6;

/// Equivalent end-point stiffness of a joint controller, `Kx = J⁻ᵀ Kq J⁻¹`
/// (L-Eq A.10): a small ankle displacement δx = J δq meets the joint torque −Kq δq,
/// which the ankle feels as the force `J⁻ᵀ(−Kq δq) = −J⁻ᵀ Kq J⁻¹ δx`.
/// Returns `None` when |det J| < `det_tol` (knee near full extension) instead of a
/// meaningless huge matrix.
pub fn equivalent_endpoint_stiffness(g: &LegGeometry, k_q: &Mat2, q: &Vec2, det_tol: f64) -> Option<Mat2> {
    let j = jacobian(g, q);
    let det = j.determinant();
    if !det.is_finite() || crate::math::fabs(det) < det_tol {
        return None;
    }
    let ji = j.try_inverse()?;
    let kx = ji.transpose() * k_q * ji;
    if kx.iter().all(|v| v.is_finite()) { Some(kx) } else { None }
}

/// Angle between an ellipse major axis (given as an angle, rad) and an error vector, folded to
/// [0, π/2] because an axis has no sign. NaN for a zero or non-finite error.
pub fn alignment_angle(axis_angle_rad: f64, e: &Vec2) -> f64 {
    let n = crate::math::hypot(e.x, e.y);
    if !(n > 0.0) || !n.is_finite() || !axis_angle_rad.is_finite() {
        return f64::NAN;
    }
    let raw = crate::math::atan2(e.y, e.x) - axis_angle_rad;
    let d = raw - PI * crate::math::floor(raw / PI);
    if d > FRAC_PI_2 { PI - d } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::kinematics::ankle_position;
    use crate::math::rotation;

    fn geom() -> LegGeometry {
        LegGeometry::new(0.43, 0.45, Vec2::new(-0.05, -0.07), Vec2::new(0.15, -0.07)).unwrap()
    }

    #[test]
    fn metrics_of_rotated_diagonal() {
        let k = rotation(0.4) * Mat2::new(5.0, 0.0, 0.0, 1.0) * rotation(0.4).transpose();
        let m = ellipse_metrics(&k);
        assert!((m.size - 5.0).abs() < 1e-12 && (m.shape - 5.0).abs() < 1e-12);
        assert!((m.orientation_rad - 0.4).abs() < 1e-12);
    }

    #[test]
    fn equivalent_stiffness_matches_force_displacement() {
        // Independent truth: displace the ankle by δx, solve IK-free for δq = J⁻¹δx via
        // Newton on the forward kinematics, apply τ = −Kq δq, map to the ankle force.
        let g = geom();
        let kq = Mat2::new(800.0, 0.0, 0.0, 500.0);
        let q = Vec2::new(0.3, 0.9);
        let kx = equivalent_endpoint_stiffness(&g, &kq, &q, DEFAULT_DET_TOL).unwrap();
        let x0 = ankle_position(&g, &q);
        for &(dx, dy) in &[(1e-5, 0.0), (0.0, 1e-5), (7e-6, -7e-6)] {
            let target = x0 + Vec2::new(dx, dy);
            let mut qq = q;
            for _ in 0..20 {
                let r = target - ankle_position(&g, &qq);
                qq += jacobian(&g, &qq).try_inverse().unwrap() * r;
            }
            let tau = -kq * (qq - q);
            // force F with Jᵀ F = τ
            let f = jacobian(&g, &q).transpose().try_inverse().unwrap() * tau;
            let pred = -kx * Vec2::new(dx, dy);
            assert!((f - pred).norm() < 1e-4 * pred.norm(), "{f} vs {pred}");
        }
        assert!(equivalent_endpoint_stiffness(&g, &kq, &Vec2::new(0.2, 0.0), DEFAULT_DET_TOL).is_none());
    }

    #[test]
    fn alignment_folds() {
        assert!((alignment_angle(0.0, &Vec2::new(-1.0, 0.0))).abs() < 1e-12);
        assert!((alignment_angle(0.0, &Vec2::new(0.0, -2.0)) - FRAC_PI_2).abs() < 1e-12);
        assert!((alignment_angle(0.1, &Vec2::new(1.0, 1.0)) - (core::f64::consts::FRAC_PI_4 - 0.1)).abs() < 1e-12);
        assert!((alignment_angle(1.4, &Vec2::new(1.0, -0.2)) - (PI - 1.4 - crate::math::atan(0.2))).abs() < 1e-12);
        assert!(alignment_angle(0.0, &Vec2::zeros()).is_nan());
        let pts = [Vec2::new(0.1, 0.0), Vec2::new(0.0, 0.1)];
        let mut out = [Vec2::zeros(); 2];
        force_field_into(&Mat2::identity(), &Vec2::zeros(), &pts, &mut out);
        assert_eq!(out[0], Vec2::new(-0.1, 0.0));
    }
}
