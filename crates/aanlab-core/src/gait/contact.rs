//! Treadmill contact and body-weight support (design.md 3.2).
//!
//! The belt is the horizontal line `y = belt_height_m` (below the hip, so negative); its
//! surface moves backward (−x) at `belt_speed_m_per_s`. Heel and toe (the foot points of
//! [`LegGeometry`], rigid to the shank) touch it through penalty contacts:
//!
//! ```text
//! δ  = belt_height − y_p                (penetration, > 0 below the belt surface)
//! N  = max(0, k δ − b ẏ_p)  if δ > 0,   else 0          (never pulls)
//! v_s = ẋ_p + belt_speed                (slip of the point relative to the belt surface)
//! F_t = −μ N · sat(v_s / v_slip)        sat(z) = clamp(z, −1, 1)   (regularised Coulomb)
//! ```
//!
//! `F = (F_t, N)` acts on the point; the joint torque is `J_pᵀ F` summed over heel and toe
//! (`J_p` = [`shank_point_jacobian`]). The linear regularisation below `v_slip` replaces the
//! discontinuous Coulomb law (sticking becomes a stiff viscous friction `μN / v_slip`), chosen
//! because it is cheap and keeps `|F_t| ≤ μ N` exactly.
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::gait::kinematics::{shank_point, shank_point_jacobian, LegGeometry, LegPose, Pose};
use crate::gait::leg::{gravity_torque, LegParams};
use crate::math::Vec2;

/// Treadmill belt and contact model parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreadmillParams {
    /// Height of the belt surface relative to the hip (m), < 0.
    pub belt_height_m: f64,
    /// Normal penalty stiffness k (N/m), > 0.
    pub stiffness_n_per_m: f64,
    /// Normal penalty damping b (N·s/m), ≥ 0.
    pub damping_n_s_per_m: f64,
    /// Coulomb friction coefficient μ between foot (sole/shoe) and belt, ≥ 0.
    pub friction_coefficient: f64,
    /// Belt surface speed (m/s), ≥ 0; the surface moves towards −x.
    pub belt_speed_m_per_s: f64,
    /// Slip speed below which friction is linear in slip (regularisation) (m/s), > 0.
    pub slip_velocity_m_per_s: f64,
}

/// Default normal contact stiffness (N/m), chosen (see [`TreadmillParams::with_belt_height`]).
pub const DEFAULT_STIFFNESS_N_PER_M: f64 = 2.0e4;
/// Default normal contact damping (N·s/m), chosen.
pub const DEFAULT_DAMPING_N_S_PER_M: f64 = 400.0;
/// Default Coulomb friction coefficient of the belt, chosen.
pub const DEFAULT_FRICTION_COEFFICIENT: f64 = 0.8;
/// Default belt speed (m/s), chosen.
pub const DEFAULT_BELT_SPEED_M_PER_S: f64 = 0.5;
/// Default friction regularisation speed (m/s), chosen.
pub const DEFAULT_SLIP_VELOCITY_M_PER_S: f64 = 0.01;

impl TreadmillParams {
    /// Validated parameters.
    pub fn new(
        belt_height_m: f64,
        stiffness_n_per_m: f64,
        damping_n_s_per_m: f64,
        friction_coefficient: f64,
        belt_speed_m_per_s: f64,
        slip_velocity_m_per_s: f64,
    ) -> Result<Self, ParamError> {
        in_range("belt_height_m", belt_height_m, -10.0, -1e-6, "< 0 m (below the hip) and >= -10 m")?;
        positive("stiffness_n_per_m", stiffness_n_per_m, "> 0 N/m")?;
        non_negative("damping_n_s_per_m", damping_n_s_per_m, ">= 0 N*s/m")?;
        in_range("friction_coefficient", friction_coefficient, 0.0, 5.0, "between 0 and 5")?;
        in_range("belt_speed_m_per_s", belt_speed_m_per_s, 0.0, 10.0, "between 0 and 10 m/s")?;
        positive("slip_velocity_m_per_s", slip_velocity_m_per_s, "> 0 m/s")?;
        Ok(Self {
            belt_height_m,
            stiffness_n_per_m,
            damping_n_s_per_m,
            friction_coefficient,
            belt_speed_m_per_s,
            slip_velocity_m_per_s,
        })
    }

    /// Defaults for a belt at `belt_height_m`. All chosen: k = 2·10⁴ N/m (a few mm of
    /// penetration under leg weight, resolvable at 1 kHz), b = 400 N·s/m (about critical for
    /// the ~3 kg effective foot mass), μ = 0.8 (rubber sole on belt), belt 0.5 m/s (≈ 1.8 km/h,
    /// typical of robot-assisted treadmill training), v_slip = 0.01 m/s.
    pub fn with_belt_height(belt_height_m: f64) -> Result<Self, ParamError> {
        Self::new(
            belt_height_m,
            DEFAULT_STIFFNESS_N_PER_M,
            DEFAULT_DAMPING_N_S_PER_M,
            DEFAULT_FRICTION_COEFFICIENT,
            DEFAULT_BELT_SPEED_M_PER_S,
            DEFAULT_SLIP_VELOCITY_M_PER_S,
        )
    }
}

/// Contact forces and foot clearance at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactOutput {
    /// Joint torque of the contact forces, `Σ J_pᵀ F_p` (N·m), to be added to τ.
    pub joint_torque_nm: Vec2,
    /// Force of the belt on the heel point, (tangential x, normal y) (N).
    pub heel_force_n: Vec2,
    /// Force of the belt on the toe point (N).
    pub toe_force_n: Vec2,
    /// Heel below the belt surface (penetration > 0).
    pub heel_in_contact: bool,
    /// Toe below the belt surface.
    pub toe_in_contact: bool,
    /// Heel height above the belt (m); negative while penetrating.
    pub heel_height_m: f64,
    /// Toe height above the belt (m), the foot clearance in swing; negative while penetrating.
    pub toe_height_m: f64,
}

impl ContactOutput {
    /// Lowest foot point above the belt (m): min of heel and toe height.
    #[inline]
    pub fn clearance_m(&self) -> f64 {
        self.heel_height_m.min(self.toe_height_m)
    }

    /// Either foot point in contact.
    #[inline]
    pub fn any_contact(&self) -> bool {
        self.heel_in_contact || self.toe_in_contact
    }
}

/// Force on one point at height `height` above the belt with world velocity `v`.
/// Returns `(force, in_contact)`.
#[inline]
pub fn point_contact_force(t: &TreadmillParams, height: f64, v: &Vec2) -> (Vec2, bool) {
    if height >= 0.0 {
        return (Vec2::zeros(), false);
    }
    let pen = -height;
    let n = (t.stiffness_n_per_m * pen - t.damping_n_s_per_m * v.y).max(0.0);
    let slip = v.x + t.belt_speed_m_per_s;
    let z = (slip / t.slip_velocity_m_per_s).clamp(-1.0, 1.0);
    (Vec2::new(-t.friction_coefficient * n * z, n), true)
}

/// Height above the belt, belt force and joint torque `J_pᵀ F` of one shank-fixed point
/// (`local` in the shank frame, see [`LegGeometry::heel_m`]) at `(q, q̇)`.
#[inline]
fn point_contact(t: &TreadmillParams, g: &LegGeometry, q: &LegPose, qd: &Vec2, local: &Vec2) -> (f64, Vec2, bool, Vec2) {
    let height = shank_point(g, q, local).y - t.belt_height_m;
    if height >= 0.0 {
        return (height, Vec2::zeros(), false, Vec2::zeros());
    }
    let j = shank_point_jacobian(g, q, local);
    let (f, c) = point_contact_force(t, height, &(j * qd));
    (height, f, c, j.transpose() * f)
}

/// Penalty contact of heel and toe with the belt (see the module docs). Allocation-free.
#[inline]
pub fn treadmill_contact(t: &TreadmillParams, g: &LegGeometry, q: &impl Pose, qd: &Vec2) -> ContactOutput {
    let pose = q.pose();
    let (heel_h, heel_f, heel_c, heel_tau) = point_contact(t, g, &pose, qd, &g.heel_m);
    let (toe_h, toe_f, toe_c, toe_tau) = point_contact(t, g, &pose, qd, &g.toe_m);
    ContactOutput {
        joint_torque_nm: heel_tau + toe_tau,
        heel_force_n: heel_f,
        toe_force_n: toe_f,
        heel_in_contact: heel_c,
        toe_in_contact: toe_c,
        heel_height_m: heel_h,
        toe_height_m: toe_h,
    }
}

/// Body-weight support: a fraction of gravity on the leg carried by the harness
/// (design.md 3.2: "body-weight support as a fraction of gravity on the leg"; L-Sec 3 reports
/// 70 % for the SCI subject).
///
/// Modelled as an external torque `fraction · G(q)` on the leg, so the leg dynamics become
/// `M q̈ + C q̇ + (1 − fraction) G = τ`. It scales the gravity of the whole leg lump
/// (subject + orthosis), as an unweighting harness on the pelvis plus a device that carries
/// its own weight both do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyWeightSupport {
    /// Supported fraction of the leg's weight, in [0, 1].
    pub fraction: f64,
}

impl BodyWeightSupport {
    /// Validated support fraction.
    pub fn new(fraction: f64) -> Result<Self, ParamError> {
        in_range("fraction", fraction, 0.0, 1.0, "between 0 and 1")?;
        Ok(Self { fraction })
    }

    /// No support.
    pub const NONE: Self = Self { fraction: 0.0 };

    /// Factor on the gravity torque that remains, `1 − fraction`.
    #[inline]
    pub fn gravity_scale(&self) -> f64 {
        1.0 - self.fraction
    }

    /// Joint torque provided by the support (N·m), `fraction · G(q)`; add it to τ.
    #[inline]
    pub fn support_torque(&self, p: &LegParams, q: &impl Pose) -> Vec2 {
        self.fraction * gravity_torque(p, q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::kinematics::{shank_point, shank_point_velocity};
    use crate::gait::leg::{forward_dynamics, AnthropometryInput};
    use crate::rng::Rng;

    fn leg() -> LegParams {
        LegParams::from_anthropometry(&AnthropometryInput::new(75.0, 1.78)).unwrap()
    }

    fn belt_for(p: &LegParams) -> TreadmillParams {
        let g = &p.geometry;
        // belt at the sole of the straight leg, raised by 3 cm
        TreadmillParams::with_belt_height(-(g.thigh_length_m + g.shank_length_m - g.heel_m.y) + 0.03).unwrap()
    }

    #[test]
    fn no_force_above_ground_and_never_pulling() {
        let p = leg();
        let t = belt_for(&p);
        let mut rng = Rng::new(3);
        let mut n_contact = 0;
        let mut n_free = 0;
        for _ in 0..2000 {
            let q = Vec2::new(rng.uniform_in(-0.6, 0.6), rng.uniform_in(0.0, 1.2));
            let qd = Vec2::new(rng.uniform_in(-5.0, 5.0), rng.uniform_in(-5.0, 5.0));
            let c = treadmill_contact(&t, &p.geometry, &q, &qd);
            let heel = shank_point(&p.geometry, &q, &p.geometry.heel_m);
            assert!((c.heel_height_m - (heel.y - t.belt_height_m)).abs() < 1e-15);
            for (f, h, inc) in [(c.heel_force_n, c.heel_height_m, c.heel_in_contact), (c.toe_force_n, c.toe_height_m, c.toe_in_contact)] {
                assert!(f.y >= 0.0);
                assert_eq!(inc, h < 0.0);
                if h >= 0.0 {
                    assert_eq!(f, Vec2::zeros());
                    n_free += 1;
                } else {
                    n_contact += 1;
                }
                assert!(f.x.abs() <= t.friction_coefficient * f.y * (1.0 + 1e-12));
            }
        }
        assert!(n_contact > 50 && n_free > 50, "both cases sampled: {n_contact} {n_free}");
    }

    #[test]
    fn friction_opposes_slip_and_saturates() {
        let t = TreadmillParams::new(-0.9, 1e4, 100.0, 0.7, 1.0, 0.01).unwrap();
        // point moving with the belt: no friction
        let (f, _) = point_contact_force(&t, -0.01, &Vec2::new(-1.0, 0.0));
        assert!(f.x.abs() < 1e-9 && (f.y - 100.0).abs() < 1e-9);
        // point at rest: belt slides backward under it, friction drags it backward (−x), at μN
        let (f, _) = point_contact_force(&t, -0.01, &Vec2::new(0.0, 0.0));
        assert!((f.x + 0.7 * f.y).abs() < 1e-12);
        // point moving backward faster than the belt: friction pushes forward
        let (f, _) = point_contact_force(&t, -0.01, &Vec2::new(-1.5, 0.0));
        assert!((f.x - 0.7 * f.y).abs() < 1e-12);
        // below the slip speed: linear, opposing
        let (f, _) = point_contact_force(&t, -0.01, &Vec2::new(-1.0 + 0.005, 0.0));
        assert!((f.x + 0.7 * f.y * 0.5).abs() < 1e-9);
        // separating fast: damping would pull, clamp to zero
        let (f, c) = point_contact_force(&t, -0.001, &Vec2::new(0.0, 1.0));
        assert!(c && f == Vec2::zeros());
    }

    /// Σ J_pᵀ F_p checked against the virtual work of the point forces under a finite
    /// displacement of q: δW = Σ F_p · (p(q + h e_k) − p(q − h e_k)) / 2h.
    #[test]
    fn joint_torque_is_virtual_work_of_point_forces() {
        let p = leg();
        let t = belt_for(&p);
        let g = &p.geometry;
        let mut rng = Rng::new(4);
        let mut checked = 0;
        for _ in 0..500 {
            let q = Vec2::new(rng.uniform_in(-0.5, 0.5), rng.uniform_in(0.0, 0.6));
            let qd = Vec2::new(rng.uniform_in(-2.0, 2.0), rng.uniform_in(-2.0, 2.0));
            let c = treadmill_contact(&t, g, &q, &qd);
            if !c.any_contact() {
                continue;
            }
            checked += 1;
            // the velocities used are those of the kinematics module
            let vh = shank_point_velocity(g, &q, &qd, &g.heel_m);
            if c.heel_in_contact {
                assert!((point_contact_force(&t, c.heel_height_m, &vh).0 - c.heel_force_n).norm() < 1e-9);
            }
            let h = 1e-6;
            for k in 0..2 {
                let mut dq = Vec2::zeros();
                dq[k] = h;
                let dw = |pt: &Vec2, f: &Vec2| {
                    f.dot(&(shank_point(g, &(q + dq), pt) - shank_point(g, &(q - dq), pt))) / (2.0 * h)
                };
                let w = dw(&g.heel_m, &c.heel_force_n) + dw(&g.toe_m, &c.toe_force_n);
                assert!((w - c.joint_torque_nm[k]).abs() < 1e-6 * (1.0 + w.abs()), "{w} vs {}", c.joint_torque_nm[k]);
            }
        }
        assert!(checked > 20);
    }

    #[test]
    fn body_weight_support_scales_gravity() {
        let p = leg();
        let bws = BodyWeightSupport::new(0.7).unwrap();
        let q = Vec2::new(0.4, 0.3);
        // M q̈ + C q̇ + G = support  ⇔  same as a leg with gravity scaled by 0.3
        let mut p_scaled = p;
        p_scaled.gravity_m_per_s2 *= bws.gravity_scale();
        let a = forward_dynamics(&p, &q, &Vec2::zeros(), &bws.support_torque(&p, &q));
        let b = forward_dynamics(&p_scaled, &q, &Vec2::zeros(), &Vec2::zeros());
        assert!((a - b).norm() < 1e-12);
        assert_eq!(BodyWeightSupport::new(1.2).unwrap_err().field, "fraction");
    }

    #[test]
    fn bad_treadmill_parameters_name_the_field() {
        assert_eq!(TreadmillParams::new(0.5, 1e4, 1.0, 0.5, 0.5, 0.01).unwrap_err().field, "belt_height_m");
        assert_eq!(TreadmillParams::new(-0.9, -1.0, 1.0, 0.5, 0.5, 0.01).unwrap_err().field, "stiffness_n_per_m");
        assert_eq!(TreadmillParams::new(-0.9, 1e4, 1.0, -0.5, 0.5, 0.01).unwrap_err().field, "friction_coefficient");
        assert_eq!(TreadmillParams::new(-0.9, 1e4, 1.0, 0.5, 0.5, 0.0).unwrap_err().field, "slip_velocity_m_per_s");
    }
}
