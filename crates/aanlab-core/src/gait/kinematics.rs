//! Sagittal-plane kinematics of the two-link leg (design.md 3.1).
//!
//! Hip centre at the origin, x forward, y up. `q = [q1, q2]` = [hip flexion, knee flexion] in
//! rad, flexion positive. The thigh makes angle `q1` with the downward vertical, the shank
//! (absolute) `q1 − q2`. Ankle (the end-point of the swing model, L-Fig 1):
//!
//! ```text
//! x =  L1 sin q1 + L2 sin(q1 − q2)
//! y = −L1 cos q1 − L2 cos(q1 − q2)
//! ```
//!
//! `det J = L1 L2 sin q2`: singular at full knee extension.
use crate::error::{positive, ParamError};
use crate::math::sincos;
use crate::math::{Mat2, Vec2};

/// Lengths and foot points of the leg: everything kinematics needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// Thigh length L1, hip to knee (m).
    pub thigh_length_m: f64,
    /// Shank length L2, knee to ankle (m).
    pub shank_length_m: f64,
    /// Heel point relative to the ankle in the shank frame (m): `x` along the foot (forward at
    /// neutral ankle), `y` along the shank axis (up positive). Rigid to the shank.
    pub heel_m: Vec2,
    /// Toe (metatarsal head / tip) point relative to the ankle in the shank frame (m).
    pub toe_m: Vec2,
}

impl LegGeometry {
    /// Validated geometry. Lengths must be positive; foot points finite.
    pub fn new(thigh_length_m: f64, shank_length_m: f64, heel_m: Vec2, toe_m: Vec2) -> Result<Self, ParamError> {
        positive("thigh_length_m", thigh_length_m, "> 0 m")?;
        positive("shank_length_m", shank_length_m, "> 0 m")?;
        for (f, v) in [("heel_m.x", heel_m.x), ("heel_m.y", heel_m.y), ("toe_m.x", toe_m.x), ("toe_m.y", toe_m.y)] {
            if !v.is_finite() {
                return Err(ParamError { field: f, value: v, allowed: "a finite offset in m" });
            }
        }
        Ok(Self { thigh_length_m, shank_length_m, heel_m, toe_m })
    }
}

/// Knee position (m).
#[inline]
pub fn knee_position(g: &LegGeometry, q: &Vec2) -> Vec2 {
    let (s1, c1) = sincos(q.x);
    Vec2::new(g.thigh_length_m * s1, -g.thigh_length_m * c1)
}

/// Ankle (end-point) position `x(q)` (m), design.md 3.1.
#[inline]
pub fn ankle_position(g: &LegGeometry, q: &Vec2) -> Vec2 {
    let (s1, c1) = sincos(q.x);
    let (s12, c12) = sincos(q.x - q.y);
    Vec2::new(
        g.thigh_length_m * s1 + g.shank_length_m * s12,
        -g.thigh_length_m * c1 - g.shank_length_m * c12,
    )
}

/// Jacobian `J = ∂x/∂q` of the ankle position (m/rad).
#[inline]
pub fn jacobian(g: &LegGeometry, q: &Vec2) -> Mat2 {
    let (s1, c1) = sincos(q.x);
    let (s12, c12) = sincos(q.x - q.y);
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    Mat2::new(l1 * c1 + l2 * c12, -l2 * c12, l1 * s1 + l2 * s12, -l2 * s12)
}

/// `J̇(q, q̇)·q̇`, the velocity-product term of the ankle acceleration (m/s²):
/// `ẍ = J q̈ + J̇ q̇`.
#[inline]
pub fn jacobian_dot_qd(g: &LegGeometry, q: &Vec2, qd: &Vec2) -> Vec2 {
    let (s1, c1) = sincos(q.x);
    let (s12, c12) = sincos(q.x - q.y);
    let w1 = qd.x;
    let w12 = qd.x - qd.y;
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    Vec2::new(-l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12, l1 * c1 * w1 * w1 + l2 * c12 * w12 * w12)
}

/// Ankle velocity `ẋ = J q̇` (m/s).
#[inline]
pub fn ankle_velocity(g: &LegGeometry, q: &Vec2, qd: &Vec2) -> Vec2 {
    jacobian(g, q) * qd
}

/// A point rigid to the shank, given in the shank frame relative to the ankle (see
/// [`LegGeometry::heel_m`]), in world coordinates (m). At q1 − q2 = 0 the shank points down
/// and the foot's x axis points forward.
#[inline]
pub fn shank_point(g: &LegGeometry, q: &Vec2, local: &Vec2) -> Vec2 {
    let ankle = ankle_position(g, q);
    let (s, c) = sincos(q.x - q.y);
    // Shank frame: x_f = (cos φ, sin φ), y_f (up the shank) = (−sin φ, cos φ), φ = q1 − q2.
    Vec2::new(ankle.x + c * local.x - s * local.y, ankle.y + s * local.x + c * local.y)
}

/// Velocity of a shank-fixed point (m/s).
#[inline]
pub fn shank_point_velocity(g: &LegGeometry, q: &Vec2, qd: &Vec2, local: &Vec2) -> Vec2 {
    let v_ankle = ankle_velocity(g, q, qd);
    let p = shank_point(g, q, local) - ankle_position(g, q);
    let w = qd.x - qd.y;
    Vec2::new(v_ankle.x - w * p.y, v_ankle.y + w * p.x)
}

/// Jacobian of a shank-fixed point w.r.t. q (m/rad); its transpose maps a force at the point
/// to joint torques.
#[inline]
pub fn shank_point_jacobian(g: &LegGeometry, q: &Vec2, local: &Vec2) -> Mat2 {
    let j = jacobian(g, q);
    let p = shank_point(g, q, local) - ankle_position(g, q);
    // the point rotates with φ = q1 − q2: ∂p/∂φ = (−p_y, p_x); ∂φ/∂q = [1, −1]
    Mat2::new(j[(0, 0)] - p.y, j[(0, 1)] + p.y, j[(1, 0)] + p.x, j[(1, 1)] - p.x)
}

/// Inverse kinematics of the ankle, knee-flexed branch (q2 ≥ 0). Returns `None` when the
/// point is out of reach.
pub fn inverse_kinematics(g: &LegGeometry, ankle: &Vec2) -> Option<Vec2> {
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    let r2 = ankle.x * ankle.x + ankle.y * ankle.y;
    let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !(-1.0..=1.0).contains(&c2) {
        return None;
    }
    let q2 = crate::math::acos(c2);
    // angle of the hip→ankle line from the downward vertical
    let beta = crate::math::atan2(ankle.x, -ankle.y);
    let psi = crate::math::atan2(l2 * crate::math::sin(q2), l1 + l2 * c2);
    Some(Vec2::new(beta + psi, q2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom() -> LegGeometry {
        LegGeometry::new(0.43, 0.45, Vec2::new(-0.05, -0.07), Vec2::new(0.15, -0.07)).unwrap()
    }

    #[test]
    fn jacobian_matches_finite_differences_and_det() {
        let g = geom();
        for &(a, b) in &[(0.2, 0.1), (-0.3, 1.1), (0.5, 0.6), (0.0, 0.02)] {
            let q = Vec2::new(a, b);
            let j = jacobian(&g, &q);
            let h = 1e-6;
            for k in 0..2 {
                let mut dq = Vec2::zeros();
                dq[k] = h;
                let fd = (ankle_position(&g, &(q + dq)) - ankle_position(&g, &(q - dq))) / (2.0 * h);
                assert!((fd - j.column(k)).norm() < 1e-8);
            }
            let det = g.thigh_length_m * g.shank_length_m * crate::math::sin(b);
            assert!((j.determinant() - det).abs() < 1e-12);
            let p = Vec2::new(0.1, -0.03);
            let jp = shank_point_jacobian(&g, &q, &p);
            for k in 0..2 {
                let mut dq = Vec2::zeros();
                dq[k] = h;
                let fd = (shank_point(&g, &(q + dq), &p) - shank_point(&g, &(q - dq), &p)) / (2.0 * h);
                assert!((fd - jp.column(k)).norm() < 1e-8);
            }
        }
    }

    #[test]
    fn inverse_kinematics_roundtrip() {
        let g = geom();
        let q = Vec2::new(0.35, 0.8);
        let qi = inverse_kinematics(&g, &ankle_position(&g, &q)).unwrap();
        assert!((qi - q).norm() < 1e-10);
        assert!(inverse_kinematics(&g, &Vec2::new(2.0, 0.0)).is_none());
    }
}
