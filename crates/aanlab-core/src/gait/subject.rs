//! Virtual subjects: the human inside the leg orthosis (design.md 3.3).
//!
//! The subject tries to follow its *own intended* foot path, which is the displayed reference
//! ankle path (forward kinematics of the reference joint angles, L-Sec "Methods": the subjects
//! followed a foot trajectory shown on a screen) plus subject-specific deviations:
//!
//! ```text
//! t_s      = t − lag                                   phase lag (s)
//! x_r(t_s) = ankle(q_ref(t_s))                          displayed ankle path
//! θ_int    = θ_c + s · (θ_r − θ_c),  r_int = r_r          shorter step: the angle θ of the hip→ankle
//!                                                       line (≈ the horizontal excursion) scaled
//!                                                       about its cycle mean θ_c, the hip–ankle
//!                                                       distance r (the knee angle) kept, so the
//!                                                       path stays reachable near knee extension
//! y_int    = y_r + h · β(σ)                              lower clearance: vertical offset in swing,
//!                                                       σ = swing progress, β a smooth bump over
//!                                                       σ ∈ [0, 0.8] with its peak 1 at σ = 0.4
//!                                                       ([`swing_bump`])
//! ```
//!
//! with per-step variability drawn at [`start_cycle`] from the subject's seeded [`Rng`]
//! (normal, clipped to ±3 SD): `h = h0 + δh`, `s = s0 + δs`, `lag = lag0 + δlag`. The clearance
//! draw acts only in swing (the bump is zero at toe-off and heel strike, so the path stays
//! continuous); the step-scale and lag draws ramp linearly from the previous step's value to the
//! new one during stance (a smootherstep) and are constant in swing, so the intended path and its
//! first two derivatives stay continuous (the ramp's derivatives are included in `q̇_int`, `q̈_int`).
//!
//! The intended joint path follows from the intended ankle path by
//! [`inverse_kinematics`] (knee-flexed branch), `q̇_int = J⁻¹ ẋ_int`,
//! `q̈_int = J⁻¹ (ẍ_int − J̇ q̇_int)`. The neuromuscular command is a PD around it plus the
//! feed-forward inverse dynamics of the subject's *own* leg (gravity reduced by the body-weight
//! support the subject feels; plus the inertia of an adapted load such as the orthosis, see
//! [`SubjectParams::adapted_load`]), scaled by motor ability `a ∈ [0, 1]` and saturated by
//! the (weakness-scaled) maximum voluntary torque:
//!
//! ```text
//! τ_vol = a · sat(K_p (q_int − q) + K_d (q̇_int − q̇) + ID_own(q_int, q̇_int, q̈_int), strength · τ_max)
//! τ_sp  = −k_sp · (|q̇2| − ω_th) · sign(q̇2)   if |q̇2| > ω_th, else 0      (knee, spasticity)
//! τ_pas = −b_pas ∘ q̇                                                      (passive tissue damping)
//! τ_subject = τ_vol + τ_sp + τ_pas
//! ```
//!
//! Spasticity is the velocity-dependent knee torque of the document's test bench ("applied when
//! the knee angular velocity exceeded a certain threshold", L-Sec "Simulation Results";
//! Maggioni et al. 2016). We make it grow from zero at the threshold (continuous, chosen so the
//! integrator does not see a torque step) and oppose the knee motion in both directions.
//!
//! ## Cost
//! Evaluating the intended path needs the reference, kinematics, inverse kinematics and inverse
//! dynamics (≈ 8 transcendental evaluations). [`start_cycle`] therefore tabulates the step's intended
//! `q`, `q̇` and feed-forward torque on [`PLAN_NODES`] + 1 nodes over the device cycle, and
//! [`torque`] interpolates them (cubic Hermite for `q`/`q̇`, Catmull-Rom for the feed-forward; the
//! difference to the direct evaluation is tested below). Outside the tabulated cycle it falls back
//! to the direct evaluation [`intended`].
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::gait::kinematics::{ankle_position, inverse_kinematics, jacobian, jacobian_dot_qd, LegGeometry, LegPose};
use crate::gait::leg::{inverse_dynamics, mass_matrix, LegParams};
use crate::gait::reference::ReferenceGait;
use crate::math::{Mat2, Vec2};
use crate::rng::Rng;
use core::f64::consts::PI;

/// Nodes per cycle of the tabulated intended path (chosen: 64, ≈ 19 ms at 1.2 s per cycle; the
/// interpolation error is < 3e-5 rad in q, < 0.01 rad/s in q̇ and < 4 % of the peak feed-forward
/// torque, see the tests; 100 nodes halve the q error but barely change the others and cost 50 %
/// more per cycle).
pub const PLAN_NODES: usize = 64;

/// Smallest knee angle the intended path may ask for (rad): the inverse kinematics clamps the
/// reach there (chosen, 2°), so `J` stays invertible.
pub const MIN_INTENDED_KNEE_RAD: f64 = 2.0 * PI / 180.0;

/// Parameters of a virtual subject. Construct with [`SubjectParams::new`] (validates) or a preset
/// ([`SubjectParams::able_bodied`], [`weak`](SubjectParams::weak), [`spastic`](SubjectParams::spastic),
/// [`sci_motor_complete`](SubjectParams::sci_motor_complete),
/// [`testbench_spastic_leg`](SubjectParams::testbench_spastic_leg)) and adjust fields, then
/// [`SubjectParams::validated`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectParams {
    /// The subject's own leg (human segments only, no orthosis): the internal model of the
    /// feed-forward, and the part of the plant whose weight the body-weight support carries.
    pub leg: LegParams,
    /// Motor ability a ∈ [0, 1]: scale of the voluntary torque (≈ 0 for motor-complete SCI).
    pub motor_ability: f64,
    /// Weakness: scale of the maximum voluntary torque, ∈ [0, 1] (1 = full strength).
    pub strength_scale: f64,
    /// Maximum voluntary torque at full strength [hip, knee] (N·m), > 0.
    pub max_torque_nm: Vec2,
    /// Neuromuscular stiffness K_p [hip, knee] (N·m/rad), ≥ 0.
    pub stiffness_nm_per_rad: Vec2,
    /// Neuromuscular damping K_d [hip, knee] (N·m·s/rad), ≥ 0.
    pub damping_nm_s_per_rad: Vec2,
    /// Passive tissue damping [hip, knee] (N·m·s/rad), ≥ 0, always present (also with a = 0).
    pub passive_damping_nm_s_per_rad: Vec2,
    /// Vertical ankle offset h0 at mid-swing of the intended path (m), ∈ [−0.2, 0.2];
    /// negative = lower foot clearance.
    pub clearance_offset_m: f64,
    /// Horizontal excursion scale s0 of the intended ankle path, ∈ [0.3, 1.5]; < 1 = shorter step.
    pub step_scale: f64,
    /// Time lag of the intended path behind the displayed one (s), ∈ [−0.3, 0.3].
    pub phase_lag_s: f64,
    /// Step-to-step SD of the clearance offset (m), ∈ [0, 0.05].
    pub clearance_sd_m: f64,
    /// Step-to-step SD of the step scale, ∈ [0, 0.2].
    pub step_scale_sd: f64,
    /// Step-to-step SD of the lag (s), ∈ [0, 0.1].
    pub phase_lag_sd_s: f64,
    /// Spasticity gain k_sp (N·m·s/rad), ≥ 0 (0 = none).
    pub spasticity_gain_nm_s_per_rad: f64,
    /// Knee angular-speed threshold ω_th above which spasticity acts (rad/s), ≥ 0.
    pub spasticity_threshold_rad_per_s: f64,
    /// Body-weight support: fraction of the subject's leg weight carried by the harness, ∈ [0, 1].
    pub body_weight_support: f64,
    /// Extra bodies moving with the leg whose *inertia* the subject's internal model has learned
    /// (the orthosis, after the familiarisation walk of L-Sec "Methods"; internal-model adaptation
    /// to added loads, Shadmehr & Mussa-Ivaldi 1994): `M_load(q_int) q̈_int` is added to the
    /// feed-forward. Their gravity and Coriolis torques are left to the device's compensation.
    /// `None` = the subject drives only its own leg.
    pub adapted_load: Option<LegParams>,
}

/// Default maximum voluntary torque per kg body mass [hip, knee] (N·m/kg). Chosen: isometric
/// hip-flexor and knee-flexor strength of adults is of the order of 1.5 and 1.2 N·m/kg; during
/// walking the swing-phase hip and knee torques stay below ≈ 0.5 N·m/kg (Winter 2009), so this
/// limit only binds for weak subjects.
pub const MAX_TORQUE_PER_KG: [f64; 2] = [1.5, 1.2];

impl SubjectParams {
    /// Validated subject with no deviations, full ability and strength and no impairment.
    /// `body_mass_kg` scales the maximum voluntary torque ([`MAX_TORQUE_PER_KG`]).
    pub fn new(leg: LegParams, body_mass_kg: f64) -> Result<Self, ParamError> {
        positive("subject.body_mass_kg", body_mass_kg, "> 0 kg")?;
        Self {
            leg,
            motor_ability: 1.0,
            strength_scale: 1.0,
            max_torque_nm: Vec2::new(MAX_TORQUE_PER_KG[0] * body_mass_kg, MAX_TORQUE_PER_KG[1] * body_mass_kg),
            // Chosen: with the leg's inertia about the hip (≈ 1–1.5 kg·m²) and knee (≈ 0.2–0.3 kg·m²)
            // these give closed-loop bandwidths of ≈ 1.5–2.5 Hz with damping ratios 0.3–0.5: a
            // tracking loop that follows a 1 Hz gait pattern with visible but small errors.
            stiffness_nm_per_rad: Vec2::new(120.0, 80.0),
            damping_nm_s_per_rad: Vec2::new(8.0, 5.0),
            // Chosen: passive joint damping of the order of 0.1–1 N·m·s/rad is reported for hip and
            // knee of relaxed subjects.
            passive_damping_nm_s_per_rad: Vec2::new(0.5, 0.5),
            clearance_offset_m: 0.0,
            step_scale: 1.0,
            phase_lag_s: 0.0,
            clearance_sd_m: 0.0,
            step_scale_sd: 0.0,
            phase_lag_sd_s: 0.0,
            spasticity_gain_nm_s_per_rad: 0.0,
            spasticity_threshold_rad_per_s: 0.0,
            body_weight_support: 0.0,
            adapted_load: None,
        }
        .validated()
    }

    /// Able-bodied preset: a = 0.95, full strength, deviations within normal variability.
    /// Chosen values: clearance −4 mm (SD 2 mm; minimum toe clearance of healthy walkers is
    /// ≈ 1.3–1.6 cm with a step-to-step SD of a few mm, Begg et al. 2007), step scale 0.98
    /// (SD 0.01), no mean lag (SD 4 ms: at swing ankle speeds of 3–4 m/s relative to the hip a
    /// 10 ms lag alone is a 3–4 cm error), no spasticity, no BWS.
    pub fn able_bodied(leg: LegParams, body_mass_kg: f64) -> Result<Self, ParamError> {
        let mut p = Self::new(leg, body_mass_kg)?;
        p.motor_ability = 0.95;
        p.clearance_offset_m = -0.004;
        p.step_scale = 0.98;
        p.phase_lag_s = 0.0;
        p.clearance_sd_m = 0.002;
        p.step_scale_sd = 0.01;
        p.phase_lag_sd_s = 0.004;
        p.validated()
    }

    /// Weak preset (e.g. incomplete SCI or stroke with paresis): a = 0.6, strength 0.35,
    /// clearance −2 cm (SD 5 mm), step scale 0.85 (SD 0.03), lag 40 ms (SD 15 ms). Chosen.
    pub fn weak(leg: LegParams, body_mass_kg: f64) -> Result<Self, ParamError> {
        let mut p = Self::new(leg, body_mass_kg)?;
        p.motor_ability = 0.6;
        p.strength_scale = 0.35;
        p.clearance_offset_m = -0.02;
        p.step_scale = 0.85;
        p.phase_lag_s = 0.04;
        p.clearance_sd_m = 0.005;
        p.step_scale_sd = 0.03;
        p.phase_lag_sd_s = 0.015;
        p.validated()
    }

    /// Spastic preset: a = 0.7, strength 0.7, knee spasticity 2 N·m·s/rad above 1.5 rad/s,
    /// clearance −1 cm (SD 4 mm), step scale 0.92 (SD 0.02), lag 20 ms (SD 10 ms). Chosen: the
    /// swing-phase knee speed of the reference peaks at ≈ 5–6 rad/s, so the threshold lets the
    /// slow stance phase through and resists the fast swing (the test-bench behaviour).
    pub fn spastic(leg: LegParams, body_mass_kg: f64) -> Result<Self, ParamError> {
        let mut p = Self::new(leg, body_mass_kg)?;
        p.motor_ability = 0.7;
        p.strength_scale = 0.7;
        p.spasticity_gain_nm_s_per_rad = 2.0;
        p.spasticity_threshold_rad_per_s = 1.5;
        p.clearance_offset_m = -0.01;
        p.step_scale = 0.92;
        p.phase_lag_s = 0.02;
        p.clearance_sd_m = 0.004;
        p.step_scale_sd = 0.02;
        p.phase_lag_sd_s = 0.01;
        p.validated()
    }

    /// Motor-complete SCI preset (the document's patient: ASIA B, T4, WISCI II = 0): a = 0.02,
    /// strength 0.1, 70 % body-weight support (L-Sec "Results": "the subject with SCI required a
    /// fixed body weight support equal to 70% of his body weight"), mild knee spasticity
    /// (1 N·m·s/rad above 2 rad/s; chosen, spasticity is common after SCI), passive damping
    /// 1 N·m·s/rad (chosen, higher tone). The intended-path deviations are those of a weak subject
    /// but hardly matter with a ≈ 0.
    pub fn sci_motor_complete(leg: LegParams, body_mass_kg: f64) -> Result<Self, ParamError> {
        let mut p = Self::weak(leg, body_mass_kg)?;
        p.motor_ability = 0.02;
        p.strength_scale = 0.1;
        p.body_weight_support = 0.7;
        p.spasticity_gain_nm_s_per_rad = 1.0;
        p.spasticity_threshold_rad_per_s = 2.0;
        p.passive_damping_nm_s_per_rad = Vec2::new(1.0, 1.0);
        p.validated()
    }

    /// The simulated human leg of the document's test bench (L-Fig 10; Maggioni et al. 2016): a
    /// bio-inspired leg model that walks the displayed pattern by itself (a = 1, no path
    /// deviations, no variability) and whose only impairment is a velocity-dependent knee torque
    /// above a threshold ("a spastic-like behavior … applied when the knee angular velocity
    /// exceeded a certain threshold"). Chosen: k_sp = 4 N·m·s/rad above 1.0 rad/s (the reference
    /// knee speed reaches ≈ 4–5 rad/s in early and late swing), no BWS. With `motor_ability` set
    /// to 0 the same preset is a passive spastic limb; its passive-dynamics errors then dominate
    /// every swing window.
    pub fn testbench_spastic_leg(leg: LegParams, body_mass_kg: f64) -> Result<Self, ParamError> {
        let mut p = Self::new(leg, body_mass_kg)?;
        p.motor_ability = 1.0;
        p.spasticity_gain_nm_s_per_rad = 4.0;
        p.spasticity_threshold_rad_per_s = 1.0;
        p.validated()
    }

    /// Check every field; returns the validated copy. Errors name the field (`subject.…`).
    pub fn validated(self) -> Result<Self, ParamError> {
        // the leg is validated by its own constructor; re-check it to be safe
        let l = &self.leg;
        LegParams::new(l.geometry, l.thigh, l.shank, l.gravity_m_per_s2)?;
        in_range("subject.motor_ability", self.motor_ability, 0.0, 1.0, "between 0 and 1")?;
        in_range("subject.strength_scale", self.strength_scale, 0.0, 1.0, "between 0 and 1")?;
        for k in 0..2 {
            positive("subject.max_torque_nm", self.max_torque_nm[k], "> 0 N*m")?;
            non_negative("subject.stiffness_nm_per_rad", self.stiffness_nm_per_rad[k], ">= 0 N*m/rad")?;
            non_negative("subject.damping_nm_s_per_rad", self.damping_nm_s_per_rad[k], ">= 0 N*m*s/rad")?;
            non_negative(
                "subject.passive_damping_nm_s_per_rad",
                self.passive_damping_nm_s_per_rad[k],
                ">= 0 N*m*s/rad",
            )?;
        }
        in_range("subject.clearance_offset_m", self.clearance_offset_m, -0.2, 0.2, "between -0.2 and 0.2 m")?;
        in_range("subject.step_scale", self.step_scale, 0.3, 1.5, "between 0.3 and 1.5")?;
        in_range("subject.phase_lag_s", self.phase_lag_s, -0.3, 0.3, "between -0.3 and 0.3 s")?;
        in_range("subject.clearance_sd_m", self.clearance_sd_m, 0.0, 0.05, "between 0 and 0.05 m")?;
        in_range("subject.step_scale_sd", self.step_scale_sd, 0.0, 0.2, "between 0 and 0.2")?;
        in_range("subject.phase_lag_sd_s", self.phase_lag_sd_s, 0.0, 0.1, "between 0 and 0.1 s")?;
        non_negative("subject.spasticity_gain_nm_s_per_rad", self.spasticity_gain_nm_s_per_rad, ">= 0 N*m*s/rad")?;
        non_negative(
            "subject.spasticity_threshold_rad_per_s",
            self.spasticity_threshold_rad_per_s,
            ">= 0 rad/s",
        )?;
        in_range("subject.body_weight_support", self.body_weight_support, 0.0, 1.0, "between 0 and 1")?;
        if let Some(l) = &self.adapted_load {
            LegParams::new(l.geometry, l.thigh, l.shank, l.gravity_m_per_s2)?;
        }
        Ok(self)
    }

    /// The leg model of the feed-forward: own segments, gravity reduced by the body-weight support.
    #[inline]
    pub fn feedforward_leg(&self) -> LegParams {
        let mut l = self.leg;
        l.gravity_m_per_s2 *= 1.0 - self.body_weight_support;
        l
    }
}

/// One step's draw of the variable deviations (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepDraw {
    /// Clearance offset h of this step (m).
    pub clearance_offset_m: f64,
    /// Step scale s of this step.
    pub step_scale: f64,
    /// Lag of this step (s).
    pub phase_lag_s: f64,
}

/// Torque components of the last [`torque`] call (N·m), for records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectTorques {
    /// Voluntary (neuromuscular PD + feed-forward, scaled and saturated).
    pub voluntary_nm: Vec2,
    /// Spastic knee torque (hip entry 0).
    pub spastic_nm: Vec2,
    /// Passive damping.
    pub passive_nm: Vec2,
    /// Intended joint angles at this instant (rad).
    pub q_int: Vec2,
}

/// The intended motion at one instant (direct evaluation, [`intended`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntendedSample {
    /// Intended ankle position (m).
    pub ankle_m: Vec2,
    /// Intended ankle velocity (m/s).
    pub ankle_vel_m_s: Vec2,
    /// Intended joint angles (rad).
    pub q: Vec2,
    /// Intended joint velocities (rad/s).
    pub qd: Vec2,
    /// Intended joint accelerations (rad/s²).
    pub qdd: Vec2,
    /// Feed-forward torque of the subject's own leg along the intended path (N·m).
    pub tau_ff_nm: Vec2,
}

/// Mutable state of a subject: random generator, the current and previous step's draws and the
/// tabulated intended path of the current cycle. `Copy` (fixed-size, ≈ 8 kB).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectState {
    rng: Rng,
    /// Steps started so far.
    pub step: u32,
    /// Draw of the current step.
    pub draw: StepDraw,
    /// Draw of the previous step (the stance ramp starts from it).
    pub prev_draw: StepDraw,
    /// Mean angle θ_c of the hip→ankle line (from the downward vertical) of the displayed path
    /// over the cycle (rad): the centre of the step scaling.
    pub theta_center_rad: f64,
    /// Start time of the tabulated cycle (s); the plan covers [t0, t0 + T].
    pub plan_t0_s: f64,
    plan_valid: bool,
    /// Nodes per second of the plan (`PLAN_NODES / T`).
    plan_rate: f64,
    /// Per interval k, the cubic `q(f) = c0 + c1 f + c2 f² + c3 f³` in the local coordinate
    /// `f ∈ [0, 1]` (cubic Hermite from the node values and velocities), precomputed at
    /// [`start_cycle`] so the per-tick evaluation is two Horner schemes.
    plan_q: [[Vec2; 4]; PLAN_NODES],
    /// Per interval, the Catmull-Rom cubic of the feed-forward torque (node tangents from
    /// central differences, one-sided at the ends).
    plan_tau: [[Vec2; 4]; PLAN_NODES],
    /// Components of the last torque.
    pub last: SubjectTorques,
}

impl SubjectState {
    /// Initial state for a subject walking to `reference`, random stream from `seed`.
    /// The first [`start_cycle`] draws the first step; until then the nominal deviations apply.
    pub fn new(p: &SubjectParams, reference: &ReferenceGait, seed: u64) -> Self {
        let nominal = StepDraw {
            clearance_offset_m: p.clearance_offset_m,
            step_scale: p.step_scale,
            phase_lag_s: p.phase_lag_s,
        };
        Self {
            rng: Rng::new(seed),
            step: 0,
            draw: nominal,
            prev_draw: nominal,
            theta_center_rad: ankle_angle_center(&p.leg.geometry, reference),
            plan_t0_s: 0.0,
            plan_valid: false,
            plan_rate: PLAN_NODES as f64 / reference.period_s(),
            plan_q: [[Vec2::zeros(); 4]; PLAN_NODES],
            plan_tau: [[Vec2::zeros(); 4]; PLAN_NODES],
            last: SubjectTorques {
                voluntary_nm: Vec2::zeros(),
                spastic_nm: Vec2::zeros(),
                passive_nm: Vec2::zeros(),
                q_int: Vec2::zeros(),
            },
        }
    }
}

/// Mean angle of the hip→ankle line from the downward vertical over one reference cycle (rad),
/// 200 samples.
pub fn ankle_angle_center(g: &LegGeometry, reference: &ReferenceGait) -> f64 {
    let n = 200;
    let mut s = 0.0;
    for i in 0..n {
        let smp = reference.sample_phase(i as f64 / n as f64);
        let x = ankle_position(g, &smp.q);
        s += crate::math::atan2(x.x, -x.y);
    }
    s / n as f64
}

/// Step scaling in polar coordinates about the hip: the angle θ of the hip→ankle line is scaled
/// about `theta_c` by `s(t)` (with `ṡ`, `s̈`), the distance r (the knee angle) is kept. Takes and
/// returns the ankle position, velocity and acceleration.
fn scale_step_polar(x: &Vec2, v: &Vec2, a: &Vec2, theta_c: f64, s: [f64; 3]) -> (Vec2, Vec2, Vec2) {
    // p = (x, u) with u = −y (down positive): θ = atan2(x, u), r = |p|
    let p = Vec2::new(x.x, -x.y);
    let pv = Vec2::new(v.x, -v.y);
    let pa = Vec2::new(a.x, -a.y);
    let r2 = p.norm_squared();
    let r = crate::math::sqrt(r2);
    let theta = crate::math::atan2(p.x, p.y);
    let dot_v = p.dot(&pv);
    let cross_v = p.y * pv.x - p.x * pv.y; // u x' − x u'
    let cross_a = p.y * pa.x - p.x * pa.y;
    let rd = dot_v / r;
    let rdd = (pv.norm_squared() + p.dot(&pa)) / r - dot_v * dot_v / (r2 * r);
    let td = cross_v / r2;
    let tdd = cross_a / r2 - 2.0 * cross_v * dot_v / (r2 * r2);
    let (sc, sd, sdd) = (s[0], s[1], s[2]);
    let dt = theta - theta_c;
    let th = theta_c + sc * dt;
    let thd = sc * td + sd * dt;
    let thdd = sc * tdd + 2.0 * sd * td + sdd * dt;
    let (sn, cs) = crate::math::sincos(th);
    let xs = r * sn;
    let us = r * cs;
    let xd = rd * sn + r * cs * thd;
    let ud = rd * cs - r * sn * thd;
    let xdd = rdd * sn + 2.0 * rd * cs * thd - r * sn * thd * thd + r * cs * thdd;
    let udd = rdd * cs - 2.0 * rd * sn * thd - r * cs * thd * thd - r * sn * thdd;
    (Vec2::new(xs, -us), Vec2::new(xd, -ud), Vec2::new(xdd, -udd))
}

fn clipped_normal(rng: &mut Rng, sd: f64) -> f64 {
    (sd * rng.normal()).clamp(-3.0 * sd, 3.0 * sd)
}

/// Start a step (gait cycle) at device time `t0_s`: draw this step's variability and tabulate the
/// intended path over `[t0_s, t0_s + T]`. Allocation-free; call once per cycle.
pub fn start_cycle(p: &SubjectParams, s: &mut SubjectState, reference: &ReferenceGait, t0_s: f64) {
    s.prev_draw = s.draw;
    s.draw = StepDraw {
        clearance_offset_m: (p.clearance_offset_m + clipped_normal(&mut s.rng, p.clearance_sd_m)).clamp(-0.2, 0.2),
        step_scale: (p.step_scale + clipped_normal(&mut s.rng, p.step_scale_sd)).clamp(0.3, 1.5),
        phase_lag_s: (p.phase_lag_s + clipped_normal(&mut s.rng, p.phase_lag_sd_s)).clamp(-0.3, 0.3),
    };
    s.step += 1;
    s.plan_t0_s = t0_s;
    s.plan_valid = false;
    let h = reference.period_s() / PLAN_NODES as f64;
    let ff_leg = p.feedforward_leg();
    let mut nq = [Vec2::zeros(); PLAN_NODES + 1];
    let mut nqd = [Vec2::zeros(); PLAN_NODES + 1];
    let mut ntau = [Vec2::zeros(); PLAN_NODES + 1];
    let r_max = intended_reach_max(&p.leg.geometry);
    for k in 0..=PLAN_NODES {
        let i = intended_with(p, &ff_leg, r_max, s, reference, t0_s + k as f64 * h);
        nq[k] = i.q;
        nqd[k] = i.qd;
        ntau[k] = i.tau_ff_nm;
    }
    // cubic in f of the Hermite / Catmull-Rom segment between nodes k, k + 1 with end values
    // y0, y1 and end slopes (per unit f) m0, m1
    let cubic = |y0: Vec2, y1: Vec2, m0: Vec2, m1: Vec2| [y0, m0, (y1 - y0) * 3.0 - m0 * 2.0 - m1, (y0 - y1) * 2.0 + m0 + m1];
    for k in 0..PLAN_NODES {
        s.plan_q[k] = cubic(nq[k], nq[k + 1], nqd[k] * h, nqd[k + 1] * h);
        let (t0, t1) = (ntau[k], ntau[k + 1]);
        let m0 = if k > 0 { (t1 - ntau[k - 1]) * 0.5 } else { t1 - t0 };
        let m1 = if k + 2 <= PLAN_NODES { (ntau[k + 2] - t0) * 0.5 } else { t1 - t0 };
        s.plan_tau[k] = cubic(t0, t1, m0, m1);
    }
    s.plan_rate = PLAN_NODES as f64 / reference.period_s();
    s.plan_valid = true;
}

/// Deviation parameters in effect at device time `t`, with the first and second time
/// derivatives of the ramped step scale `(ṡ, s̈)` and lag `(laġ, lag̈)`. The ramp from the previous
/// draw runs over the stance phase of the device cycle with the "smootherstep"
/// `b = 6β⁵ − 15β⁴ + 10β³`, β = phase / stance fraction, whose first and second derivatives vanish
/// at both ends (no jump in the intended acceleration).
#[inline]
fn deviations_at(s: &SubjectState, reference: &ReferenceGait, t: f64) -> (StepDraw, [f64; 2], [f64; 2]) {
    let sc = reference.stance_fraction();
    let period = reference.period_s();
    let beta = ((t - s.plan_t0_s) / (sc * period)).clamp(0.0, 1.0);
    let rate = 1.0 / (sc * period);
    let b2 = beta * beta;
    let b = b2 * beta * (10.0 + beta * (6.0 * beta - 15.0));
    let (bd, bdd) = if beta > 0.0 && beta < 1.0 {
        (30.0 * b2 * (beta - 1.0) * (beta - 1.0) * rate, 60.0 * beta * (beta - 1.0) * (2.0 * beta - 1.0) * rate * rate)
    } else {
        (0.0, 0.0)
    };
    let (a, c) = (&s.prev_draw, &s.draw);
    let ds = c.step_scale - a.step_scale;
    let dl = c.phase_lag_s - a.phase_lag_s;
    (
        StepDraw {
            clearance_offset_m: c.clearance_offset_m,
            step_scale: a.step_scale + b * ds,
            phase_lag_s: a.phase_lag_s + b * dl,
        },
        [bd * ds, bdd * ds],
        [bd * dl, bdd * dl],
    )
}

/// End of the clearance bump as a fraction of swing (chosen: 0.8; after it the knee extends for
/// heel strike and the leg is too straight for a lower foot to stay reachable).
pub const CLEARANCE_BUMP_END: f64 = 0.8;

/// Clearance bump over swing progress σ: `β = 64 z³ (1 − z)³`, `z = σ / 0.8` for σ < 0.8, else 0
/// ([`CLEARANCE_BUMP_END`]); 1 at σ = 0.4 (mid-swing, where the minimum toe clearance of gait
/// occurs), value, slope and curvature 0 at both ends. Returns `(β, dβ/dσ, d²β/dσ²)`.
#[inline]
pub fn swing_bump(sigma: f64) -> (f64, f64, f64) {
    if !(0.0..CLEARANCE_BUMP_END).contains(&sigma) {
        return (0.0, 0.0, 0.0);
    }
    let k = 1.0 / CLEARANCE_BUMP_END;
    let z = sigma * k;
    let u = z * (1.0 - z);
    let du = 1.0 - 2.0 * z;
    (64.0 * u * u * u, 192.0 * u * u * du * k, 384.0 * u * (du * du - u) * k * k)
}

/// Direct evaluation of the intended motion at device time `t` (see the module docs).
pub fn intended(p: &SubjectParams, s: &SubjectState, reference: &ReferenceGait, t: f64) -> IntendedSample {
    intended_with(p, &p.feedforward_leg(), intended_reach_max(&p.leg.geometry), s, reference, t)
}

/// Largest hip–ankle distance the intended path may reach: the knee flexed by
/// [`MIN_INTENDED_KNEE_RAD`] (m).
#[inline]
fn intended_reach_max(g: &LegGeometry) -> f64 {
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    crate::math::sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * crate::math::cos(MIN_INTENDED_KNEE_RAD))
}

/// [`intended`] with the feed-forward leg and the reach limit given (computed once per
/// [`start_cycle`]).
fn intended_with(
    p: &SubjectParams,
    ff_leg: &LegParams,
    r_max: f64,
    s: &SubjectState,
    reference: &ReferenceGait,
    t: f64,
) -> IntendedSample {
    let g = &p.leg.geometry;
    let (d, sv, lv) = deviations_at(s, reference, t);
    let ts = t - d.phase_lag_s;
    let r = reference.sample_mean(ts);
    // displayed ankle path at the lagged time; derivatives w.r.t. device time:
    // ṫ_s = 1 − laġ, ẗ_s = −lag̈
    let w = 1.0 - lv[0];
    let qd_r = r.qd * w;
    let qdd_r = r.qdd * (w * w) - r.qd * lv[1];
    let pose_r = LegPose::new(&r.q);
    let (xa, j_r) = (ankle_position(g, &pose_r), jacobian(g, &pose_r));
    let xd = j_r * qd_r;
    let xdd = j_r * qdd_r + jacobian_dot_qd(g, &pose_r, &qd_r);
    // shorter step: angular excursion of the hip→ankle line scaled about θ_c, leg length kept
    // (s ramps in stance); skipped when s ≡ 1
    let (mut x, mut v, mut a) = if d.step_scale != 1.0 || sv[0] != 0.0 || sv[1] != 0.0 {
        scale_step_polar(&xa, &xd, &xdd, s.theta_center_rad, [d.step_scale, sv[0], sv[1]])
    } else {
        (xa, xd, xdd)
    };
    // lower clearance: h β(σ) over the swing of the (lagged) phase
    let sc = reference.stance_fraction();
    if r.phase >= sc {
        let k = 1.0 / ((1.0 - sc) * reference.period_s());
        let sigma = (r.phase - sc) / (1.0 - sc);
        let (sig_d, sig_dd) = (w * k, -lv[1] * k);
        let (bb, bd, bdd) = swing_bump(sigma);
        let h = d.clearance_offset_m;
        x.y += h * bb;
        v.y += h * bd * sig_d;
        a.y += h * (bdd * sig_d * sig_d + bd * sig_dd);
    }
    // inverse kinematics with the reach clamped at the minimum knee angle
    let (l1, l2) = (g.thigh_length_m, g.shank_length_m);
    let r_min = crate::math::fabs(l1 - l2) + 1e-6;
    // |x| by a plain square root (|x| ≈ 0.5–0.9 m: no overflow or underflow for hypot to avoid)
    let rn = crate::math::sqrt(x.x * x.x + x.y * x.y);
    if rn > r_max || rn < r_min {
        let scale = rn.clamp(r_min, r_max) / rn.max(1e-12);
        x *= scale;
    }
    let q = inverse_kinematics(g, &x).unwrap_or(r.q);
    // one kinematics stage of the intended pose for the kinematics and both dynamics terms
    let pose = LegPose::new(&q);
    let j = jacobian(g, &pose);
    let qd = solve2(&j, &v);
    let qdd = solve2(&j, &(a - jacobian_dot_qd(g, &pose, &qd)));
    let mut tau = inverse_dynamics(ff_leg, &pose, &qd, &qdd);
    if let Some(load) = &p.adapted_load {
        tau += mass_matrix(load, &pose) * qdd;
    }
    IntendedSample { ankle_m: x, ankle_vel_m_s: v, q, qd, qdd, tau_ff_nm: tau }
}

/// Solve `J y = b` with a floor on |det J| (bounded result near the singular pose).
#[inline]
fn solve2(j: &Mat2, b: &Vec2) -> Vec2 {
    let (a11, a12, a21, a22) = (j[(0, 0)], j[(0, 1)], j[(1, 0)], j[(1, 1)]);
    let mut det = a11 * a22 - a12 * a21;
    let floor = 1e-4;
    if crate::math::fabs(det) < floor {
        det = if det < 0.0 { -floor } else { floor };
    }
    Vec2::new((a22 * b.x - a12 * b.y) / det, (a11 * b.y - a21 * b.x) / det)
}

/// Intended `(q, q̇, τ_ff)` at device time `t`: from the tabulated plan when `t` lies in it,
/// otherwise by direct evaluation.
#[inline]
pub fn intended_q_qd_ff(p: &SubjectParams, s: &SubjectState, reference: &ReferenceGait, t: f64) -> (Vec2, Vec2, Vec2) {
    let u = (t - s.plan_t0_s) * s.plan_rate;
    if s.plan_valid && u >= 0.0 && u <= PLAN_NODES as f64 {
        let k = (u as usize).min(PLAN_NODES - 1);
        let f = u - k as f64;
        let [c0, c1, c2, c3] = s.plan_q[k];
        let q = c0 + (c1 + (c2 + c3 * f) * f) * f;
        // dq/dt = (dq/df) · df/dt, df/dt = plan_rate
        let qd = (c1 + (c2 * 2.0 + c3 * (3.0 * f)) * f) * s.plan_rate;
        let [d0, d1, d2, d3] = s.plan_tau[k];
        let tau = d0 + (d1 + (d2 + d3 * f) * f) * f;
        (q, qd, tau)
    } else {
        let i = intended(p, s, reference, t);
        (i.q, i.qd, i.tau_ff_nm)
    }
}

/// Spastic knee torque (N·m, hip entry 0): `−k_sp (|q̇2| − ω_th) sign(q̇2)` above the threshold.
#[inline]
pub fn spastic_torque(p: &SubjectParams, qd: &Vec2) -> Vec2 {
    let w = qd.y;
    let excess = crate::math::fabs(w) - p.spasticity_threshold_rad_per_s;
    if excess > 0.0 && p.spasticity_gain_nm_s_per_rad > 0.0 {
        Vec2::new(0.0, -p.spasticity_gain_nm_s_per_rad * excess * if w > 0.0 { 1.0 } else { -1.0 })
    } else {
        Vec2::zeros()
    }
}

/// Joint torque the subject produces at device time `t` with the leg at `(q, q̇)` (N·m):
/// `τ_vol + τ_sp + τ_pas` (module docs). Allocation-free; records the components in `s.last`.
#[inline]
pub fn torque(p: &SubjectParams, s: &mut SubjectState, t: f64, q: &Vec2, qd: &Vec2, reference: &ReferenceGait) -> Vec2 {
    let passive = -p.passive_damping_nm_s_per_rad.component_mul(qd);
    let spastic = spastic_torque(p, qd);
    let (voluntary, q_int) = if p.motor_ability > 0.0 {
        let (qi, qdi, ff) = intended_q_qd_ff(p, s, reference, t);
        let cmd = p.stiffness_nm_per_rad.component_mul(&(qi - q)) + p.damping_nm_s_per_rad.component_mul(&(qdi - qd)) + ff;
        let lim = p.max_torque_nm * p.strength_scale;
        let sat = Vec2::new(cmd.x.clamp(-lim.x, lim.x), cmd.y.clamp(-lim.y, lim.y));
        (sat * p.motor_ability, qi)
    } else {
        (Vec2::zeros(), *q)
    };
    s.last = SubjectTorques { voluntary_nm: voluntary, spastic_nm: spastic, passive_nm: passive, q_int };
    voluntary + spastic + passive
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::leg::{inverse_dynamics, AnthropometryInput};

    fn leg() -> LegParams {
        LegParams::from_anthropometry(&AnthropometryInput::new(75.0, 1.78)).unwrap()
    }

    fn reference() -> ReferenceGait {
        ReferenceGait::schwartz2008_free(1.1, 0.6).unwrap()
    }

    #[test]
    fn presets_validate_and_bad_fields_are_named() {
        let l = leg();
        for p in [
            SubjectParams::able_bodied(l, 75.0),
            SubjectParams::weak(l, 75.0),
            SubjectParams::spastic(l, 75.0),
            SubjectParams::sci_motor_complete(l, 75.0),
            SubjectParams::testbench_spastic_leg(l, 75.0),
        ] {
            assert!(p.is_ok());
        }
        let mut p = SubjectParams::able_bodied(l, 75.0).unwrap();
        p.motor_ability = 1.5;
        assert_eq!(p.validated().unwrap_err().field, "subject.motor_ability");
        let mut p = SubjectParams::able_bodied(l, 75.0).unwrap();
        p.body_weight_support = -0.1;
        assert_eq!(p.validated().unwrap_err().field, "subject.body_weight_support");
        let mut p = SubjectParams::able_bodied(l, 75.0).unwrap();
        p.max_torque_nm.y = f64::NAN;
        assert_eq!(p.validated().unwrap_err().field, "subject.max_torque_nm");
        assert_eq!(SubjectParams::new(l, -3.0).unwrap_err().field, "subject.body_mass_kg");
        assert!((SubjectParams::sci_motor_complete(l, 75.0).unwrap().body_weight_support - 0.7).abs() < 1e-15);
    }

    #[test]
    fn no_deviation_intended_path_is_the_reference() {
        // Independent truth: with h = 0, s = 1, lag = 0 the inverse kinematics must return the
        // reference joint angles and the velocities the reference's own derivatives.
        let l = leg();
        let p = SubjectParams::new(l, 75.0).unwrap();
        let r = reference();
        let s = SubjectState::new(&p, &r, 1);
        for i in 0..50 {
            let t = 0.013 + i as f64 * 0.0217;
            let smp = r.sample(t);
            let it = intended(&p, &s, &r, t);
            assert!((it.q - smp.q).norm() < 1e-9, "q at t={t}");
            assert!((it.qd - smp.qd).norm() < 1e-7, "qd at t={t}");
            assert!((it.qdd - smp.qdd).norm() < 1e-5 * (1.0 + smp.qdd.norm()), "qdd at t={t}");
            let ff = inverse_dynamics(&l, &smp.q, &smp.qd, &smp.qdd);
            assert!((it.tau_ff_nm - ff).norm() < 1e-6 * (1.0 + ff.norm()));
        }
    }

    #[test]
    fn deviations_shape_the_intended_ankle_path() {
        let l = leg();
        let mut p = SubjectParams::new(l, 75.0).unwrap();
        p.clearance_offset_m = -0.02;
        p.step_scale = 0.8;
        let r = reference();
        let s = SubjectState::new(&p, &r, 1);
        let g = &l.geometry;
        let sc = r.stance_fraction();
        for i in 0..40 {
            let t = i as f64 * r.period_s() / 40.0 + 1e-4;
            let it = intended(&p, &s, &r, t);
            let xr = ankle_position(g, &r.q(t));
            // forward kinematics of the intended angles reproduces the intended ankle point
            assert!((ankle_position(g, &it.q) - it.ankle_m).norm() < 1e-9);
            let ph = r.phase(t);
            let sg = (ph - sc) / (1.0 - sc);
            let z = sg / 0.8;
            let bump = if ph >= sc && z < 1.0 { 64.0 * crate::math::pow(z * (1.0 - z), 3.0) } else { 0.0 };
            // independent construction: polar scaling of the reference point, then the bump
            let th = s.theta_center_rad + 0.8 * (crate::math::atan2(xr.x, -xr.y) - s.theta_center_rad);
            let rr = xr.norm();
            let want = Vec2::new(rr * crate::math::sin(th), -rr * crate::math::cos(th) - 0.02 * bump);
            assert!((it.ankle_m - want).norm() < 1e-9, "t={t}: {} vs {}", it.ankle_m, want);
        }
        // velocities are the time derivative of the intended positions (finite differences)
        let hstep = 1e-6;
        for i in 0..30 {
            let t = 0.02 + i as f64 * 0.035;
            let a = intended(&p, &s, &r, t - hstep);
            let b = intended(&p, &s, &r, t + hstep);
            let it = intended(&p, &s, &r, t);
            let fd = (b.q - a.q) / (2.0 * hstep);
            assert!((fd - it.qd).norm() < 1e-4 * (1.0 + it.qd.norm()), "t={t}: {fd} vs {}", it.qd);
            let fdd = (b.qd - a.qd) / (2.0 * hstep);
            assert!((fdd - it.qdd).norm() < 1e-3 * (1.0 + it.qdd.norm()), "t={t}: {fdd} vs {}", it.qdd);
        }
    }

    #[test]
    fn plan_interpolation_matches_direct_evaluation() {
        let l = leg();
        let p = SubjectParams::weak(l, 75.0).unwrap();
        // no phase warp: the reference is smooth at heel strike and toe-off
        let r = ReferenceGait::schwartz2008_free(1.1, crate::gait::reference::SCHWARTZ2008_FREE_TOE_OFF).unwrap();
        let mut s = SubjectState::new(&p, &r, 5);
        let t0 = 3.0 * r.period_s();
        start_cycle(&p, &mut s, &r, t0);
        let (mut eq, mut eqd, mut etau, mut peak) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        for i in 0..1100 {
            let t = t0 + i as f64 * 0.001;
            let (q, qd, tau) = intended_q_qd_ff(&p, &s, &r, t);
            let d = intended(&p, &s, &r, t);
            eq = eq.max((q - d.q).norm());
            eqd = eqd.max((qd - d.qd).norm());
            etau = etau.max((tau - d.tau_ff_nm).norm());
            peak = peak.max(d.tau_ff_nm.norm());
        }
        // 12 reference harmonics sampled at 64 nodes: q to 3e-5 rad, q̇ to 0.01 rad/s, the
        // feed-forward (∝ q̈, the most sensitive to high harmonics) to 4 % of its peak.
        assert!(eq < 3e-5, "q err {eq}");
        assert!(eqd < 1e-2, "qd err {eqd}");
        assert!(etau < 0.04 * peak, "tau err {etau} (peak {peak})");
    }

    #[test]
    fn step_draws_are_seeded_and_bounded() {
        let l = leg();
        let p = SubjectParams::weak(l, 75.0).unwrap();
        let r = reference();
        let mut a = SubjectState::new(&p, &r, 9);
        let mut b = SubjectState::new(&p, &r, 9);
        let mut c = SubjectState::new(&p, &r, 10);
        let mut differs = false;
        for k in 0..20 {
            let t0 = k as f64 * r.period_s();
            start_cycle(&p, &mut a, &r, t0);
            start_cycle(&p, &mut b, &r, t0);
            start_cycle(&p, &mut c, &r, t0);
            assert_eq!(a.draw, b.draw);
            differs |= a.draw != c.draw;
            assert!((a.draw.clearance_offset_m - p.clearance_offset_m).abs() <= 3.0 * p.clearance_sd_m + 1e-15);
        }
        assert!(differs);
    }

    #[test]
    fn spasticity_only_above_threshold_and_opposes_motion() {
        let l = leg();
        let p = SubjectParams::testbench_spastic_leg(l, 75.0).unwrap();
        let th = p.spasticity_threshold_rad_per_s;
        for &w in &[-3.0, -1.2, -0.99, 0.0, 0.5, 0.999, 1.01, 2.5, 6.0] {
            let t = spastic_torque(&p, &Vec2::new(1.0, w));
            assert_eq!(t.x, 0.0);
            if w.abs() <= th {
                assert_eq!(t.y, 0.0);
            } else {
                assert!(t.y * w < 0.0, "opposes knee motion");
                assert!((t.y.abs() - p.spasticity_gain_nm_s_per_rad * (w.abs() - th)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn torque_saturates_and_scales_with_ability() {
        let l = leg();
        let r = reference();
        let mut p = SubjectParams::new(l, 75.0).unwrap();
        p.passive_damping_nm_s_per_rad = Vec2::zeros();
        p.strength_scale = 0.2;
        p.motor_ability = 0.5;
        let mut s = SubjectState::new(&p, &r, 1);
        // a huge angle error saturates at a · strength · τ_max
        let tau = torque(&p, &mut s, 0.3, &Vec2::new(-2.0, -2.0), &Vec2::zeros(), &r);
        let lim = p.max_torque_nm * 0.2 * 0.5;
        assert!((tau - lim).norm() < 1e-9, "{tau} vs {lim}");
        // a = 0: only passive + spastic
        p.motor_ability = 0.0;
        p.passive_damping_nm_s_per_rad = Vec2::new(1.0, 2.0);
        let tau = torque(&p, &mut s, 0.3, &Vec2::new(0.2, 0.3), &Vec2::new(0.5, -0.25), &r);
        assert!((tau - Vec2::new(-0.5, 0.5)).norm() < 1e-12);
    }
}
