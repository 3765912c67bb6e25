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

/// The kinematics stage of one pose: the sines and cosines of the thigh angle `q1`, the
/// absolute shank angle `φ = q1 − q2` and the knee angle `q2`, evaluated once and read by every
/// quantity of that pose (ankle, Jacobian, foot points here; `M`, `C q̇`, `G` in
/// [`crate::gait::leg`]; the contact) — the per-pose *Data* of the leg, as Pinocchio's `Data`
/// after `forwardKinematics`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegPose {
    /// Joint angles [hip, knee] (rad).
    pub q: Vec2,
    /// sin q1
    pub sin_q1: f64,
    /// cos q1
    pub cos_q1: f64,
    /// sin φ, φ = q1 − q2
    pub sin_phi: f64,
    /// cos φ
    pub cos_phi: f64,
    /// sin q2 = sin q1 cos φ − cos q1 sin φ (q2 = q1 − φ)
    pub sin_q2: f64,
    /// cos q2 = cos q1 cos φ + sin q1 sin φ
    pub cos_q2: f64,
}

impl LegPose {
    /// Evaluate the pose `q`: two `sincos`, q2's by the angle-difference identities.
    #[inline]
    pub fn new(q: &Vec2) -> Self {
        let (s1, c1) = sincos(q.x);
        let (sp, cp) = sincos(q.x - q.y);
        Self { q: *q, sin_q1: s1, cos_q1: c1, sin_phi: sp, cos_phi: cp, sin_q2: s1 * cp - c1 * sp, cos_q2: c1 * cp + s1 * sp }
    }
}

/// A pose the kinematics and dynamics are evaluated at: the joint angles `q` (a `Vec2`, whose
/// sines and cosines are then evaluated by the call) or an evaluated [`LegPose`] (the kinematics
/// stage of a tick, shared by several quantities). Every quantity has one function, generic
/// over this.
pub trait Pose {
    /// The pose's kinematics stage.
    fn pose(&self) -> LegPose;
}

impl Pose for Vec2 {
    #[inline]
    fn pose(&self) -> LegPose {
        LegPose::new(self)
    }
}

impl Pose for LegPose {
    #[inline]
    fn pose(&self) -> LegPose {
        *self
    }
}

/// Knee position (m).
#[inline]
pub fn knee_position(g: &LegGeometry, q: &impl Pose) -> Vec2 {
    let p = q.pose();
    Vec2::new(g.thigh_length_m * p.sin_q1, -g.thigh_length_m * p.cos_q1)
}

/// Ankle (end-point) position `x(q)` (m), design.md 3.1.
#[inline]
pub fn ankle_position(g: &LegGeometry, q: &impl Pose) -> Vec2 {
    let p = q.pose();
    Vec2::new(
        g.thigh_length_m * p.sin_q1 + g.shank_length_m * p.sin_phi,
        -g.thigh_length_m * p.cos_q1 - g.shank_length_m * p.cos_phi,
    )
}

/// Jacobian `J = ∂x/∂q` of the ankle position (m/rad).
#[inline]
pub fn jacobian(g: &LegGeometry, q: &impl Pose) -> Mat2 {
    let p = q.pose();
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    Mat2::new(l1 * p.cos_q1 + l2 * p.cos_phi, -l2 * p.cos_phi, l1 * p.sin_q1 + l2 * p.sin_phi, -l2 * p.sin_phi)
}

/// `J̇(q, q̇)·q̇`, the velocity-product term of the ankle acceleration (m/s²):
/// `ẍ = J q̈ + J̇ q̇`.
#[inline]
pub fn jacobian_dot_qd(g: &LegGeometry, q: &impl Pose, qd: &Vec2) -> Vec2 {
    let p = q.pose();
    let w1 = qd.x;
    let w12 = qd.x - qd.y;
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    Vec2::new(
        -l1 * p.sin_q1 * w1 * w1 - l2 * p.sin_phi * w12 * w12,
        l1 * p.cos_q1 * w1 * w1 + l2 * p.cos_phi * w12 * w12,
    )
}

/// Ankle velocity `ẋ = J q̇` (m/s).
#[inline]
pub fn ankle_velocity(g: &LegGeometry, q: &impl Pose, qd: &Vec2) -> Vec2 {
    jacobian(g, q) * qd
}

/// Offset from the ankle of a point rigid to the shank, in world axes (m): `R(φ) local`, with
/// `local` in the shank frame (see [`LegGeometry::heel_m`]) and the shank frame's axes
/// `x_f = (cos φ, sin φ)`, `y_f` (up the shank) `= (−sin φ, cos φ)`, `φ = q1 − q2`. At φ = 0 the
/// shank points down and the foot's x axis points forward.
#[inline]
pub fn shank_offset(q: &impl Pose, local: &Vec2) -> Vec2 {
    let p = q.pose();
    let (s, c) = (p.sin_phi, p.cos_phi);
    Vec2::new(c * local.x - s * local.y, s * local.x + c * local.y)
}

/// A point rigid to the shank (`local` in the shank frame relative to the ankle) in world
/// coordinates (m): the ankle plus [`shank_offset`].
#[inline]
pub fn shank_point(g: &LegGeometry, q: &impl Pose, local: &Vec2) -> Vec2 {
    let p = q.pose();
    ankle_position(g, &p) + shank_offset(&p, local)
}

/// Velocity of a shank-fixed point (m/s): `ẋ + φ̇ × p`, `p` = [`shank_offset`].
#[inline]
pub fn shank_point_velocity(g: &LegGeometry, q: &impl Pose, qd: &Vec2, local: &Vec2) -> Vec2 {
    let pose = q.pose();
    let v_ankle = ankle_velocity(g, &pose, qd);
    let p = shank_offset(&pose, local);
    let w = qd.x - qd.y;
    Vec2::new(v_ankle.x - w * p.y, v_ankle.y + w * p.x)
}

/// Jacobian of a shank-fixed point w.r.t. q (m/rad); its transpose maps a force at the point
/// to joint torques.
#[inline]
pub fn shank_point_jacobian(g: &LegGeometry, q: &impl Pose, local: &Vec2) -> Mat2 {
    let pose = q.pose();
    let j = jacobian(g, &pose);
    let p = shank_offset(&pose, local);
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
