//! Two-link leg + orthosis: anthropometry (Winter) and rigid-body dynamics (design.md 3.2).
//!
//! The hip is fixed at the origin (pelvis held by the device); `q = [q1, q2]` = [hip flexion,
//! knee flexion] as in [`crate::gait::kinematics`]: thigh angle `q1` from the downward vertical,
//! absolute shank angle `φ = q1 − q2`. The shank body is the rigid lump shank + foot (+ shank
//! orthosis), the foot held at neutral ankle.
//!
//! # Equations of motion
//!
//! ```text
//! M(q) q̈ + C(q, q̇) q̇ + G(q) = τ
//! ```
//!
//! `τ` is the generalised joint torque (hip flexion, knee flexion positive); `G(q) = ∂V/∂q`
//! is the torque the joints must supply to *hold* the leg against gravity (so `G1 > 0` when the
//! thigh is flexed forward), and `C(q, q̇) q̇` the Coriolis/centrifugal torque. Only rigid-body
//! terms appear here: friction, passive joint torques, contact and body-weight support are added
//! by the caller on the right-hand side (see [`crate::gait::contact`]).
//!
//! With the segment CoM of body `i` at `c_i` along its axis (from the proximal joint) and
//! `d_i` perpendicular to it (forward at neutral, see [`SegmentParams`]), and
//!
//! ```text
//! A  = I1 + m1 (c1² + d1²) + m2 L1²          B = I2 + m2 (c2² + d2²)
//! Hc = m2 L1 (c2 cos q2 + d2 sin q2)         Hs = m2 L1 (c2 sin q2 − d2 cos q2)
//! ```
//!
//! the terms are (derived with Lagrange in absolute angles `(q1, φ)`, then mapped by
//! `(q1, φ) = T q`, `T = [[1, 0], [1, −1]]`, `M = Tᵀ M_abs T`):
//!
//! ```text
//! M   = [[A + B + 2 Hc, −(B + Hc)], [−(B + Hc), B]]
//! C q̇ = [Hs (φ̇² − q̇1²), Hs q̇1²]
//! G   = [g m1 (c1 sin q1 + d1 cos q1) + g m2 L1 sin q1 + g m2 (c2 sin φ + d2 cos φ),
//!        −g m2 (c2 sin φ + d2 cos φ)]
//! ```
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::gait::kinematics::{LegGeometry, Pose};
use crate::math::{Mat2, Vec2};

/// Winter 2009 Table 4.1: thigh (greater trochanter–knee) mass / body mass.
pub const WINTER_THIGH_MASS_FRACTION: f64 = 0.100;
/// Winter 2009 Table 4.1: leg (knee–medial malleolus) mass / body mass.
pub const WINTER_LEG_MASS_FRACTION: f64 = 0.0465;
/// Winter 2009 Table 4.1: foot (lateral malleolus–2nd metatarsal head) mass / body mass.
pub const WINTER_FOOT_MASS_FRACTION: f64 = 0.0145;
/// Winter 2009 Table 4.1: thigh CoM from proximal end / segment length.
pub const WINTER_THIGH_COM_FRACTION: f64 = 0.433;
/// Winter 2009 Table 4.1: leg CoM from proximal end / segment length.
pub const WINTER_LEG_COM_FRACTION: f64 = 0.433;
/// Winter 2009 Table 4.1: foot CoM from proximal end / segment length.
pub const WINTER_FOOT_COM_FRACTION: f64 = 0.5;
/// Winter 2009 Table 4.1: thigh radius of gyration about the CoM / segment length.
pub const WINTER_THIGH_GYRATION_FRACTION: f64 = 0.323;
/// Winter 2009 Table 4.1: leg radius of gyration about the CoM / segment length.
pub const WINTER_LEG_GYRATION_FRACTION: f64 = 0.302;
/// Winter 2009 Table 4.1: foot radius of gyration about the CoM / segment length.
pub const WINTER_FOOT_GYRATION_FRACTION: f64 = 0.475;
/// Winter 2009 Fig. 4.1: thigh length = (0.530 − 0.285) × height (hip to knee).
pub const WINTER_THIGH_LENGTH_FRACTION: f64 = 0.530 - 0.285;
/// Winter 2009 Fig. 4.1: leg length = (0.285 − 0.039) × height (knee to ankle).
pub const WINTER_LEG_LENGTH_FRACTION: f64 = 0.285 - 0.039;
/// Winter 2009 Fig. 4.1: foot length / height.
pub const WINTER_FOOT_LENGTH_FRACTION: f64 = 0.152;
/// Winter 2009 Fig. 4.1: ankle height above the sole / height.
pub const WINTER_FOOT_HEIGHT_FRACTION: f64 = 0.039;
/// Position of the 2nd metatarsal head (the distal end of Winter's foot segment) from the heel,
/// as a fraction of foot length. Chosen (typical adult foot; Winter gives no value).
pub const MT2_FROM_HEEL_FRACTION: f64 = 0.75;
/// Standard gravity (m/s²).
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;

/// Inertial parameters of one rigid segment, planar.
///
/// Plain data; validated when put into [`LegParams::new`] (or by [`SegmentParams::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    /// Segment mass (kg), > 0.
    pub mass_kg: f64,
    /// Joint-to-joint length (m), > 0 (thigh: hip→knee, shank: knee→ankle).
    pub length_m: f64,
    /// CoM distance from the proximal joint along the segment axis (m), towards the distal
    /// joint positive.
    pub com_from_proximal_m: f64,
    /// CoM offset perpendicular to the segment axis (m), positive towards the foot's forward
    /// direction (anterior when the segment hangs vertically). Zero for a symmetric segment;
    /// the shank+foot lump has its CoM a little forward because of the foot.
    pub com_perpendicular_m: f64,
    /// Moment of inertia about the CoM, sagittal axis (kg·m²), ≥ 0.
    pub inertia_about_com_kg_m2: f64,
}

impl SegmentParams {
    /// Validated segment with the CoM on the segment axis.
    pub fn new(
        mass_kg: f64,
        length_m: f64,
        com_from_proximal_m: f64,
        inertia_about_com_kg_m2: f64,
    ) -> Result<Self, ParamError> {
        let s = Self { mass_kg, length_m, com_from_proximal_m, com_perpendicular_m: 0.0, inertia_about_com_kg_m2 };
        s.validate(Which::Segment)?;
        Ok(s)
    }

    /// Validated segment with a perpendicular CoM offset (see [`Self::com_perpendicular_m`]).
    pub fn with_offset(
        mass_kg: f64,
        length_m: f64,
        com_from_proximal_m: f64,
        com_perpendicular_m: f64,
        inertia_about_com_kg_m2: f64,
    ) -> Result<Self, ParamError> {
        let s = Self { mass_kg, length_m, com_from_proximal_m, com_perpendicular_m, inertia_about_com_kg_m2 };
        s.validate(Which::Segment)?;
        Ok(s)
    }

    /// Moment of inertia about the proximal joint (kg·m²), parallel-axis theorem.
    pub fn inertia_about_proximal_kg_m2(&self) -> f64 {
        self.inertia_about_com_kg_m2
            + self.mass_kg
                * (self.com_from_proximal_m * self.com_from_proximal_m
                    + self.com_perpendicular_m * self.com_perpendicular_m)
    }

    fn validate(&self, w: Which) -> Result<(), ParamError> {
        let n = w.names();
        positive(n[0], self.mass_kg, "> 0 kg")?;
        positive(n[1], self.length_m, "> 0 m")?;
        in_range(n[2], self.com_from_proximal_m, -10.0, 10.0, "a finite distance in m (|c| <= 10)")?;
        in_range(n[3], self.com_perpendicular_m, -10.0, 10.0, "a finite distance in m (|d| <= 10)")?;
        non_negative(n[4], self.inertia_about_com_kg_m2, ">= 0 kg*m^2")?;
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Which {
    Segment,
    Thigh,
    Shank,
}

impl Which {
    fn names(self) -> [&'static str; 5] {
        match self {
            Which::Segment => [
                "mass_kg",
                "length_m",
                "com_from_proximal_m",
                "com_perpendicular_m",
                "inertia_about_com_kg_m2",
            ],
            Which::Thigh => [
                "thigh.mass_kg",
                "thigh.length_m",
                "thigh.com_from_proximal_m",
                "thigh.com_perpendicular_m",
                "thigh.inertia_about_com_kg_m2",
            ],
            Which::Shank => [
                "shank.mass_kg",
                "shank.length_m",
                "shank.com_from_proximal_m",
                "shank.com_perpendicular_m",
                "shank.inertia_about_com_kg_m2",
            ],
        }
    }
}

/// Everything the leg dynamics needs: geometry (lengths, heel/toe), the two bodies, gravity.
///
/// Construct through [`LegParams::new`] or [`LegParams::from_anthropometry`]; the fields are
/// public for reading (the struct is `Copy`, nothing is cached, so it cannot go stale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegParams {
    /// Lengths and heel/toe points (shared with the kinematics).
    pub geometry: LegGeometry,
    /// Thigh (+ thigh orthosis) rigid body.
    pub thigh: SegmentParams,
    /// Shank + foot (+ shank orthosis) lumped rigid body, foot at neutral ankle.
    pub shank: SegmentParams,
    /// Gravitational acceleration (m/s²), ≥ 0, acting along −y.
    pub gravity_m_per_s2: f64,
}

/// Subject (and orthosis) description for [`LegParams::from_anthropometry`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnthropometryInput {
    /// Body mass (kg), in (0, 500].
    pub body_mass_kg: f64,
    /// Body height (m), in [0.5, 2.5].
    pub height_m: f64,
    /// Orthosis mass moving with the thigh (kg), ≥ 0. Modelled as a uniform thin rod from hip
    /// to knee (CoM at mid-thigh, inertia m L1²/12 about it). Chosen: the orthosis links and
    /// cuffs span the segment.
    pub orthosis_thigh_mass_kg: f64,
    /// Orthosis mass moving with the shank (kg), ≥ 0. Uniform thin rod from knee to ankle.
    pub orthosis_shank_mass_kg: f64,
    /// Ankle position along the foot, from the heel, as a fraction of foot length, in [0, 1].
    /// Default 0.2 (chosen: the malleoli sit roughly a fifth of the foot length in front of the
    /// back of the heel).
    pub ankle_from_heel_fraction: f64,
    /// Gravity (m/s²), ≥ 0. Default [`STANDARD_GRAVITY_M_PER_S2`].
    pub gravity_m_per_s2: f64,
}

impl AnthropometryInput {
    /// Subject without orthosis, default foot and gravity.
    pub fn new(body_mass_kg: f64, height_m: f64) -> Self {
        Self {
            body_mass_kg,
            height_m,
            orthosis_thigh_mass_kg: 0.0,
            orthosis_shank_mass_kg: 0.0,
            ankle_from_heel_fraction: 0.2,
            gravity_m_per_s2: STANDARD_GRAVITY_M_PER_S2,
        }
    }
}

/// Mass-weighted lump of planar bodies given as (mass, CoM u, CoM w, inertia about CoM).
fn lump(parts: &[(f64, f64, f64, f64)]) -> (f64, f64, f64, f64) {
    let mut m = 0.0;
    let mut mu = 0.0;
    let mut mw = 0.0;
    for &(mi, ui, wi, _) in parts {
        m += mi;
        mu += mi * ui;
        mw += mi * wi;
    }
    let (u, w) = (mu / m, mw / m);
    let mut i = 0.0;
    for &(mi, ui, wi, ii) in parts {
        // parallel-axis theorem
        i += ii + mi * ((ui - u) * (ui - u) + (wi - w) * (wi - w));
    }
    (m, u, w, i)
}

impl LegParams {
    /// Validated leg. Segment lengths must equal the geometry's lengths (relative 1e-9).
    /// Errors name the field, e.g. `shank.mass_kg: expected > 0 kg, got -1`.
    pub fn new(
        geometry: LegGeometry,
        thigh: SegmentParams,
        shank: SegmentParams,
        gravity_m_per_s2: f64,
    ) -> Result<Self, ParamError> {
        thigh.validate(Which::Thigh)?;
        shank.validate(Which::Shank)?;
        let g = LegGeometry::new(geometry.thigh_length_m, geometry.shank_length_m, geometry.heel_m, geometry.toe_m)?;
        if crate::math::fabs(thigh.length_m - g.thigh_length_m) > 1e-9 * g.thigh_length_m {
            return Err(ParamError { field: "thigh.length_m", value: thigh.length_m, allowed: "equal to geometry.thigh_length_m" });
        }
        if crate::math::fabs(shank.length_m - g.shank_length_m) > 1e-9 * g.shank_length_m {
            return Err(ParamError { field: "shank.length_m", value: shank.length_m, allowed: "equal to geometry.shank_length_m" });
        }
        non_negative("gravity_m_per_s2", gravity_m_per_s2, ">= 0 m/s^2")?;
        Ok(Self { geometry: g, thigh, shank, gravity_m_per_s2 })
    }

    /// Leg of a subject from Winter's tables (Winter, *Biomechanics and Motor Control of Human
    /// Movement*, 4th ed. 2009, Table 4.1 and Fig. 4.1), plus orthosis masses.
    ///
    /// - Thigh: mass 0.100 M, length 0.245 H, CoM 0.433 L from the hip, radius of gyration
    ///   0.323 L; plus the thigh orthosis as a uniform rod hip→knee.
    /// - Shank + foot: leg mass 0.0465 M, length 0.246 H, CoM 0.433 L from the knee, radius of
    ///   gyration 0.302 L; foot mass 0.0145 M as a body rigid to the shank at neutral ankle:
    ///   Winter's foot segment runs from the ankle to the 2nd metatarsal head (placed on the sole
    ///   at [`MT2_FROM_HEEL_FRACTION`] of foot length from the heel), CoM at its midpoint,
    ///   radius of gyration 0.475 of its length; plus the shank orthosis as a uniform rod
    ///   knee→ankle. Combined with the parallel-axis theorem.
    /// - Foot points (shank frame, relative to the ankle): sole 0.039 H below the ankle; foot
    ///   length 0.152 H; heel at `−ankle_from_heel_fraction · Lf`, toe tip at
    ///   `(1 − ankle_from_heel_fraction) · Lf` forward.
    pub fn from_anthropometry(a: &AnthropometryInput) -> Result<Self, ParamError> {
        in_range("body_mass_kg", a.body_mass_kg, 1e-9, 500.0, "> 0 and <= 500 kg")?;
        in_range("height_m", a.height_m, 0.5, 2.5, "between 0.5 and 2.5 m")?;
        non_negative("orthosis_thigh_mass_kg", a.orthosis_thigh_mass_kg, ">= 0 kg")?;
        non_negative("orthosis_shank_mass_kg", a.orthosis_shank_mass_kg, ">= 0 kg")?;
        in_range("ankle_from_heel_fraction", a.ankle_from_heel_fraction, 0.0, 1.0, "between 0 and 1")?;
        non_negative("gravity_m_per_s2", a.gravity_m_per_s2, ">= 0 m/s^2")?;
        let (bm, h) = (a.body_mass_kg, a.height_m);
        let l1 = WINTER_THIGH_LENGTH_FRACTION * h;
        let l2 = WINTER_LEG_LENGTH_FRACTION * h;
        let lf = WINTER_FOOT_LENGTH_FRACTION * h;
        let hf = WINTER_FOOT_HEIGHT_FRACTION * h;

        // Thigh frame: u along the axis from the hip, w perpendicular (forward).
        let mt = WINTER_THIGH_MASS_FRACTION * bm;
        let rt = WINTER_THIGH_GYRATION_FRACTION * l1;
        let mo1 = a.orthosis_thigh_mass_kg;
        let thigh_parts = [
            (mt, WINTER_THIGH_COM_FRACTION * l1, 0.0, mt * rt * rt),
            (mo1, 0.5 * l1, 0.0, mo1 * l1 * l1 / 12.0),
        ];
        let (m1, c1, d1, i1) = lump(&thigh_parts);

        // Shank frame: u along the shank from the knee (ankle at u = L2), w forward.
        let ms = WINTER_LEG_MASS_FRACTION * bm;
        let rs = WINTER_LEG_GYRATION_FRACTION * l2;
        let mf = WINTER_FOOT_MASS_FRACTION * bm;
        let x_mt2 = (MT2_FROM_HEEL_FRACTION - a.ankle_from_heel_fraction) * lf;
        let foot_len = crate::math::hypot(x_mt2, hf);
        let rf = WINTER_FOOT_GYRATION_FRACTION * foot_len;
        let mo2 = a.orthosis_shank_mass_kg;
        let shank_parts = [
            (ms, WINTER_LEG_COM_FRACTION * l2, 0.0, ms * rs * rs),
            (mf, l2 + WINTER_FOOT_COM_FRACTION * hf, WINTER_FOOT_COM_FRACTION * x_mt2, mf * rf * rf),
            (mo2, 0.5 * l2, 0.0, mo2 * l2 * l2 / 12.0),
        ];
        let (m2, c2, d2, i2) = lump(&shank_parts);

        let heel = Vec2::new(-a.ankle_from_heel_fraction * lf, -hf);
        let toe = Vec2::new((1.0 - a.ankle_from_heel_fraction) * lf, -hf);
        let geometry = LegGeometry::new(l1, l2, heel, toe)?;
        Self::new(
            geometry,
            SegmentParams::with_offset(m1, l1, c1, d1, i1)?,
            SegmentParams::with_offset(m2, l2, c2, d2, i2)?,
            a.gravity_m_per_s2,
        )
    }

    /// Total mass of the two bodies (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.thigh.mass_kg + self.shank.mass_kg
    }
}

/// Configuration-dependent inertial coupling `(Hc, Hs)` (module docs):
/// `Hc = m2 L1 (c2 cos q2 + d2 sin q2)`, `Hs = m2 L1 (c2 sin q2 − d2 cos q2)`.
#[inline]
fn coupling(p: &LegParams, q: &impl Pose) -> (f64, f64) {
    let pose = q.pose();
    let (s2, c2) = (pose.sin_q2, pose.cos_q2);
    let k = p.shank.mass_kg * p.geometry.thigh_length_m;
    let (c, d) = (p.shank.com_from_proximal_m, p.shank.com_perpendicular_m);
    (k * (c * c2 + d * s2), k * (c * s2 - d * c2))
}

/// Joint-space mass matrix `M(q) = [[A + B + 2 Hc, −(B + Hc)], [−(B + Hc), B]]` (kg·m²),
/// symmetric positive definite (module docs).
#[inline]
pub fn mass_matrix(p: &LegParams, q: &impl Pose) -> Mat2 {
    let a = p.thigh.inertia_about_proximal_kg_m2()
        + p.shank.mass_kg * p.geometry.thigh_length_m * p.geometry.thigh_length_m;
    let b = p.shank.inertia_about_proximal_kg_m2();
    let (hc, _) = coupling(p, q);
    let m12 = -(b + hc);
    Mat2::new(a + b + 2.0 * hc, m12, m12, b)
}

/// Coriolis/centrifugal torque `C(q, q̇) q̇ = [Hs (φ̇² − q̇1²), Hs q̇1²]` (N·m), `φ̇ = q̇1 − q̇2`.
#[inline]
pub fn coriolis_torque(p: &LegParams, q: &impl Pose, qd: &Vec2) -> Vec2 {
    let (_, hs) = coupling(p, q);
    let w1 = qd.x;
    let wphi = qd.x - qd.y;
    Vec2::new(hs * (wphi * wphi - w1 * w1), hs * w1 * w1)
}

/// Gravity torque `G(q) = ∂V/∂q` (N·m): the joint torque that holds the leg still against
/// gravity (`M q̈ + C q̇ + G = τ`; module docs).
#[inline]
pub fn gravity_torque(p: &LegParams, q: &impl Pose) -> Vec2 {
    let pose = q.pose();
    let (s1, c1, sp, cp) = (pose.sin_q1, pose.cos_q1, pose.sin_phi, pose.cos_phi);
    let g = p.gravity_m_per_s2;
    let t = &p.thigh;
    let s = &p.shank;
    let shank_term = g * s.mass_kg * (s.com_from_proximal_m * sp + s.com_perpendicular_m * cp);
    Vec2::new(
        g * t.mass_kg * (t.com_from_proximal_m * s1 + t.com_perpendicular_m * c1)
            + g * s.mass_kg * p.geometry.thigh_length_m * s1
            + shank_term,
        -shank_term,
    )
}

/// `C(q, q̇) q̇ + G(q)` (N·m), the bias torque.
#[inline]
pub fn bias_torque(p: &LegParams, q: &impl Pose, qd: &Vec2) -> Vec2 {
    let pose = q.pose();
    coriolis_torque(p, &pose, qd) + gravity_torque(p, &pose)
}

/// Rigid-body inverse dynamics `τ = M(q) q̈ + C(q, q̇) q̇ + G(q)` (N·m).
#[inline]
pub fn inverse_dynamics(p: &LegParams, q: &impl Pose, qd: &Vec2, qdd: &Vec2) -> Vec2 {
    let pose = q.pose();
    mass_matrix(p, &pose) * qdd + bias_torque(p, &pose, qd)
}

/// Rigid-body forward dynamics `q̈ = M⁻¹ (τ − C q̇ − G)` (rad/s²), closed-form 2×2 solve.
#[inline]
pub fn forward_dynamics(p: &LegParams, q: &impl Pose, qd: &Vec2, tau: &Vec2) -> Vec2 {
    let pose = q.pose();
    solve_spd2(&mass_matrix(p, &pose), &(tau - bias_torque(p, &pose, qd)))
}

/// Solve `m x = r` for a 2×2 matrix by Cramer's rule (M is SPD here, det > 0).
#[inline]
pub fn solve_spd2(m: &Mat2, r: &Vec2) -> Vec2 {
    let (a, b, c, d) = (m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]);
    let inv_det = 1.0 / (a * d - b * c);
    Vec2::new((d * r.x - b * r.y) * inv_det, (a * r.y - c * r.x) * inv_det)
}

/// Kinetic energy `½ q̇ᵀ M q̇` (J).
#[inline]
pub fn kinetic_energy(p: &LegParams, q: &impl Pose, qd: &Vec2) -> f64 {
    0.5 * qd.dot(&(mass_matrix(p, q) * qd))
}

/// Gravitational potential energy with the hip at `y = 0` (J), negative below the hip.
#[inline]
pub fn potential_energy(p: &LegParams, q: &impl Pose) -> f64 {
    let g = p.gravity_m_per_s2;
    let pose = q.pose();
    let (s1, c1, sp, cp) = (pose.sin_q1, pose.cos_q1, pose.sin_phi, pose.cos_phi);
    let t = &p.thigh;
    let s = &p.shank;
    // CoM heights: y = −c cos θ + d sin θ (segment frame: axis (sin θ, −cos θ), forward (cos θ, sin θ))
    let y1 = -t.com_from_proximal_m * c1 + t.com_perpendicular_m * s1;
    let y2 = -p.geometry.thigh_length_m * c1 - s.com_from_proximal_m * cp + s.com_perpendicular_m * sp;
    g * (t.mass_kg * y1 + s.mass_kg * y2)
}

/// Mechanical energy, kinetic + gravitational potential (hip at `y = 0`) (J).
#[inline]
pub fn mechanical_energy(p: &LegParams, q: &impl Pose, qd: &Vec2) -> f64 {
    let pose = q.pose();
    kinetic_energy(p, &pose, qd) + potential_energy(p, &pose)
}

/// World position of a segment's CoM (m): index 0 thigh, 1 shank+foot.
pub fn com_position(p: &LegParams, q: &impl Pose, segment: usize) -> Vec2 {
    let pose = q.pose();
    let (s1, c1, sp, cp) = (pose.sin_q1, pose.cos_q1, pose.sin_phi, pose.cos_phi);
    let t = &p.thigh;
    let s = &p.shank;
    if segment == 0 {
        Vec2::new(t.com_from_proximal_m * s1 + t.com_perpendicular_m * c1, -t.com_from_proximal_m * c1 + t.com_perpendicular_m * s1)
    } else {
        let l1 = p.geometry.thigh_length_m;
        Vec2::new(
            l1 * s1 + s.com_from_proximal_m * sp + s.com_perpendicular_m * cp,
            -l1 * c1 - s.com_from_proximal_m * cp + s.com_perpendicular_m * sp,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::kinematics::{shank_point, shank_point_velocity};
    use crate::rng::Rng;

    fn leg() -> LegParams {
        let mut a = AnthropometryInput::new(75.0, 1.78);
        a.orthosis_thigh_mass_kg = 3.0;
        a.orthosis_shank_mass_kg = 2.0;
        LegParams::from_anthropometry(&a).unwrap()
    }

    fn random_state(rng: &mut Rng) -> (Vec2, Vec2, Vec2) {
        let mut u = || rng.uniform_in(-1.0, 1.0);
        (
            Vec2::new(1.2 * u(), 1.0 + 1.2 * u()),
            Vec2::new(4.0 * u(), 4.0 * u()),
            Vec2::new(20.0 * u(), 20.0 * u()),
        )
    }

    #[test]
    fn inverse_then_forward_is_identity() {
        let p = leg();
        let mut rng = Rng::new(7);
        for _ in 0..200 {
            let (q, qd, qdd) = random_state(&mut rng);
            let tau = inverse_dynamics(&p, &q, &qd, &qdd);
            let back = forward_dynamics(&p, &q, &qd, &tau);
            assert!((back - qdd).norm() < 1e-9 * (1.0 + qdd.norm()), "{back} vs {qdd}");
        }
    }

    #[test]
    fn mass_matrix_symmetric_positive_definite() {
        let p = leg();
        let mut rng = Rng::new(8);
        for _ in 0..200 {
            let (q, _, _) = random_state(&mut rng);
            let m = mass_matrix(&p, &q);
            assert_eq!(m[(0, 1)], m[(1, 0)]);
            assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
        }
    }

    /// Kinetic energy from first principles: CoM velocities of the two bodies by the kinematics
    /// module (shank CoM as a shank-fixed point) plus rotational energy. Independent of M.
    fn kinetic_energy_bodies(p: &LegParams, q: &Vec2, qd: &Vec2) -> f64 {
        let g = &p.geometry;
        let t = &p.thigh;
        let s = &p.shank;
        // thigh CoM velocity: ω × r about the hip
        let r1 = com_position(p, q, 0);
        let v1 = Vec2::new(-qd.x * r1.y, qd.x * r1.x);
        // shank CoM in shank frame relative to the ankle: x forward = d, y up = L2 − c
        let local = Vec2::new(s.com_perpendicular_m, g.shank_length_m - s.com_from_proximal_m);
        let r2 = shank_point(g, q, &local);
        assert!((r2 - com_position(p, q, 1)).norm() < 1e-12);
        let v2 = shank_point_velocity(g, q, qd, &local);
        let wphi = qd.x - qd.y;
        0.5 * t.mass_kg * v1.norm_squared()
            + 0.5 * t.inertia_about_com_kg_m2 * qd.x * qd.x
            + 0.5 * s.mass_kg * v2.norm_squared()
            + 0.5 * s.inertia_about_com_kg_m2 * wphi * wphi
    }

    #[test]
    fn mass_matrix_matches_hessian_of_kinetic_energy() {
        let p = leg();
        let mut rng = Rng::new(9);
        for _ in 0..50 {
            let (q, _, _) = random_state(&mut rng);
            let m = mass_matrix(&p, &q);
            // T is exactly quadratic in q̇: central second differences are exact up to rounding.
            let h = 0.5;
            for i in 0..2 {
                for j in 0..2 {
                    let mut ei = Vec2::zeros();
                    ei[i] = h;
                    let mut ej = Vec2::zeros();
                    ej[j] = h;
                    let z = Vec2::zeros();
                    let t = |v: Vec2| kinetic_energy_bodies(&p, &q, &v);
                    let mij = (t(z + ei + ej) - t(z + ei - ej) - t(z - ei + ej) + t(z - ei - ej)) / (4.0 * h * h);
                    assert!((mij - m[(i, j)]).abs() < 1e-10, "M[{i}{j}] {mij} vs {}", m[(i, j)]);
                }
            }
        }
    }

    #[test]
    fn gravity_torque_is_gradient_of_potential() {
        let p = leg();
        let mut rng = Rng::new(10);
        for _ in 0..50 {
            let (q, _, _) = random_state(&mut rng);
            let g = gravity_torque(&p, &q);
            let h = 1e-6;
            for k in 0..2 {
                let mut dq = Vec2::zeros();
                dq[k] = h;
                let fd = (potential_energy(&p, &(q + dq)) - potential_energy(&p, &(q - dq))) / (2.0 * h);
                assert!((fd - g[k]).abs() < 1e-6, "G[{k}] {fd} vs {}", g[k]);
            }
        }
    }

    fn rk4(p: &LegParams, q: &mut Vec2, qd: &mut Vec2, dt: f64) {
        let f = |q: &Vec2, qd: &Vec2| (*qd, forward_dynamics(p, q, qd, &Vec2::zeros()));
        let (k1q, k1v) = f(q, qd);
        let (k2q, k2v) = f(&(*q + 0.5 * dt * k1q), &(*qd + 0.5 * dt * k1v));
        let (k3q, k3v) = f(&(*q + 0.5 * dt * k2q), &(*qd + 0.5 * dt * k2v));
        let (k4q, k4v) = f(&(*q + dt * k3q), &(*qd + dt * k3v));
        *q += dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
        *qd += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }

    #[test]
    fn unactuated_leg_conserves_energy() {
        let p = leg();
        let mut q = Vec2::new(0.9, 0.3);
        let mut qd = Vec2::new(-1.0, 2.0);
        let e0 = mechanical_energy(&p, &q, &qd);
        // energy scale: potential swing range m g L
        let scale = p.total_mass_kg() * p.gravity_m_per_s2 * (p.geometry.thigh_length_m + p.geometry.shank_length_m);
        let dt = 1e-4;
        let mut max_drift: f64 = 0.0;
        let mut moved: f64 = 0.0;
        for _ in 0..50_000 {
            // 5 s
            rk4(&p, &mut q, &mut qd, dt);
            max_drift = max_drift.max((mechanical_energy(&p, &q, &qd) - e0).abs());
            moved = moved.max(qd.norm());
        }
        assert!(moved > 1.0, "the leg should swing");
        assert!(max_drift / scale < 1e-9, "relative drift {}", max_drift / scale);
    }

    #[test]
    fn anthropometry_follows_winter() {
        let (bm, h) = (80.0, 1.80);
        let p = LegParams::from_anthropometry(&AnthropometryInput::new(bm, h)).unwrap();
        assert!((p.thigh.mass_kg - 0.100 * bm).abs() < 1e-12);
        assert!((p.shank.mass_kg - (0.0465 + 0.0145) * bm).abs() < 1e-12);
        assert!((p.geometry.thigh_length_m - 0.245 * h).abs() < 1e-12);
        assert!((p.geometry.shank_length_m - 0.246 * h).abs() < 1e-12);
        assert!((p.thigh.com_from_proximal_m - 0.433 * 0.245 * h).abs() < 1e-12);
        let rg = crate::math::sqrt(p.thigh.inertia_about_com_kg_m2 / p.thigh.mass_kg);
        assert!((rg - 0.323 * 0.245 * h).abs() < 1e-12);
        // Winter Table 4.1 also lists the combined "foot and leg" (knee–medial malleolus):
        // mass 0.061 M, CoM 0.606 L from the knee, radius of gyration 0.416 L about the CoM.
        // Our lump (different foot placement) must agree to a few percent.
        let l2 = p.geometry.shank_length_m;
        let c = crate::math::hypot(p.shank.com_from_proximal_m, p.shank.com_perpendicular_m) / l2;
        let rg2 = crate::math::sqrt(p.shank.inertia_about_com_kg_m2 / p.shank.mass_kg) / l2;
        assert!((c - 0.606).abs() / 0.606 < 0.05, "combined CoM fraction {c}");
        assert!((rg2 - 0.416).abs() / 0.416 < 0.10, "combined gyration fraction {rg2}");
        // foot points: sole 0.039 H below the ankle, foot length 0.152 H
        assert!((p.geometry.toe_m.x - p.geometry.heel_m.x - 0.152 * h).abs() < 1e-12);
        assert!((p.geometry.heel_m.y + 0.039 * h).abs() < 1e-12);
    }

    #[test]
    fn orthosis_adds_mass_and_moves_com() {
        let mut a = AnthropometryInput::new(70.0, 1.75);
        let p0 = LegParams::from_anthropometry(&a).unwrap();
        a.orthosis_shank_mass_kg = 2.0;
        let p1 = LegParams::from_anthropometry(&a).unwrap();
        assert!((p1.shank.mass_kg - p0.shank.mass_kg - 2.0).abs() < 1e-12);
        // first moment about the knee adds m L2/2
        let fm = |p: &LegParams| p.shank.mass_kg * p.shank.com_from_proximal_m;
        assert!((fm(&p1) - fm(&p0) - 2.0 * 0.5 * p0.geometry.shank_length_m).abs() < 1e-12);
        // inertia about the knee adds m L2²/3 (uniform rod about its end)
        let l2 = p0.geometry.shank_length_m;
        let d = p1.shank.inertia_about_proximal_kg_m2() - p0.shank.inertia_about_proximal_kg_m2();
        assert!((d - 2.0 * l2 * l2 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let p = leg();
        let mut s = p.shank;
        s.mass_kg = -1.0;
        let e = LegParams::new(p.geometry, p.thigh, s, 9.81).unwrap_err();
        assert_eq!(e.field, "shank.mass_kg");
        let mut t = p.thigh;
        t.inertia_about_com_kg_m2 = f64::NAN;
        assert_eq!(LegParams::new(p.geometry, t, p.shank, 9.81).unwrap_err().field, "thigh.inertia_about_com_kg_m2");
        let mut t = p.thigh;
        t.length_m += 0.1;
        assert_eq!(LegParams::new(p.geometry, t, p.shank, 9.81).unwrap_err().field, "thigh.length_m");
        assert_eq!(LegParams::new(p.geometry, p.thigh, p.shank, -9.81).unwrap_err().field, "gravity_m_per_s2");
        let e = LegParams::from_anthropometry(&AnthropometryInput::new(-70.0, 1.7)).unwrap_err();
        assert_eq!(e.field, "body_mass_kg");
        let mut a = AnthropometryInput::new(70.0, 1.7);
        a.orthosis_thigh_mass_kg = -2.0;
        assert_eq!(LegParams::from_anthropometry(&a).unwrap_err().field, "orthosis_thigh_mass_kg");
        assert_eq!(SegmentParams::new(0.0, 1.0, 0.5, 0.1).unwrap_err().field, "mass_kg");
    }
}
