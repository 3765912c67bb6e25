//! Forearm + hand as one rigid segment rotating about the elbow (E-Eq 2.2, E-Eq 2.9).
//!
//! Angle convention: θ is the elbow flexion angle measured from full extension (rad), θ = 0 with the
//! forearm hanging straight down along the vertical upper arm, θ > 0 flexion. Positive torque flexes.
//! Gravity pulls the forearm back to θ = 0, so its torque about the elbow is `-m g lc sin θ`.
//!
//! Dynamics (E-Eq 2.9 of the thesis, extended with the passive joint):
//! ```text
//! I θ̈ = τ_vol + τ_exo + τ_fes + τ_ext + τ_passive(θ, θ̇) − m g lc sin θ          (E-Eq 2.9)
//! τ_passive = −b θ̇ + c (e^{x_lo} − e^{x_hi}),  x_lo = −(θ − θ_min)/w,  x_hi = −(θ_max − θ)/w
//! ```
//! E-Eq 2.9 is the thesis' torque balance `I θ̈_act = τ_vol + τ_m^exo + τ_m^FES − m g lc sin θ_act`;
//! E-Eq 2.2 is its inverse-dynamics form `τ_ref^tot(θ) = I θ̈ + m g lc sin θ` ([`ArmParams::inverse_dynamics`]).
//! The exponential end-stop torque is a common passive-joint model (e.g. Riener & Edrich 1999,
//! J Biomech 32:539, double-exponential passive moments); its exponent is continued linearly
//! beyond `END_STOP_MAX_EXPONENT` so the end-stop stiffness stays bounded (≤ c e⁴ / w) and the
//! 1 kHz step stays stable.
//!
//! The end stops are damped in the Hunt & Crossley 1975 form (J Appl Mech 42:440, "Coefficient of
//! restitution interpreted as damping in vibroimpact"): each stop's elastic torque is multiplied by
//! `max(0, 1 + β·δ̇)`, δ̇ the rate of penetration into that stop (−θ̇ at the extension stop, +θ̇ at
//! the flexion stop), so the damping vanishes with the penetration (no force jump, no sticking)
//! and an impact dissipates energy instead of rebounding. Hunt–Crossley write the damping as
//! λ = (3/2)·α·k with the coefficient of restitution e ≈ 1 − α·v_in, i.e. β = λ/k = (3/2)(1 − e)/v_in;
//! β = 1.1 s/rad (*chosen*) gives e ≈ 0.63 for a 0.5-rad/s and e ≈ 0.27 for a 1-rad/s impact (a soft,
//! tissue-cushioned stop; faster impacts are almost plastic). The undamped stops returned the
//! falling arm with e ≈ 1, and the rebound could trip the supervisor's velocity check.
//!
//! Anthropometry (Winter 2009, *Biomechanics and Motor Control of Human Movement*, 4th ed., Table 4.1,
//! row "forearm and hand", segment "elbow axis / ulnar styloid"):
//! mass 0.022 M (design.md: 2.2 % of body mass), segment length = forearm length 0.146 H,
//! CoM at 0.682 of that length from the elbow, radius of gyration about the elbow 0.827 of it
//! (about the CoM 0.468; 0.682² + 0.468² = 0.827², parallel axes). The same table gives the
//! separate segments (forearm 0.016 M, CoM 0.430; hand 0.006 M, length 0.108 H, CoM 0.506 from
//! the wrist) — the Python tests check that combining them reproduces the combined row.
//!
//! Defaults that are *chosen*:
//! - passive viscous damping b = 0.2 N·m·s/rad: the order of the viscosity of the relaxed elbow
//!   reported by MacKay et al. 1986 (J Biomech 19:231, values not re-checked here) — *chosen*;
//! - range of motion θ ∈ [0°, 145°] (normal active elbow flexion range ≈ 0–145°, e.g. Soucie et
//!   al. 2011, Haemophilia 17:500); end-stop scale c = 0.5 N·m, width w = 0.05 rad — *chosen*, so
//!   that gravity alone lets the relaxed arm hang about 2.5° past the stop point.
use crate::error::{in_range, non_negative, positive, ParamError};

/// Standard gravity, m/s².
pub const G_M_PER_S2: f64 = 9.80665;

/// Winter 2009 Table 4.1, forearm + hand mass fraction of body mass.
pub const WINTER_FOREARM_HAND_MASS_FRACTION: f64 = 0.022;
/// Winter 2009 Table 4.1 (Fig. 4.1), forearm length (elbow–ulnar styloid) as a fraction of height.
pub const WINTER_FOREARM_LENGTH_FRACTION: f64 = 0.146;
/// Winter 2009 Table 4.1, forearm + hand CoM from the elbow, fraction of forearm length.
pub const WINTER_FOREARM_HAND_COM_FRACTION: f64 = 0.682;
/// Winter 2009 Table 4.1, forearm + hand radius of gyration about the elbow (proximal), fraction of forearm length.
pub const WINTER_FOREARM_HAND_RG_PROXIMAL_FRACTION: f64 = 0.827;

/// Exponent above which the end-stop exponential is continued linearly (bounded stiffness).
pub const END_STOP_MAX_EXPONENT: f64 = 4.0;

/// Default Hunt–Crossley damping β of the end stops, s/rad (*chosen*, see the module docs).
pub const END_STOP_DAMPING_S_PER_RAD: f64 = 1.1;

/// An elbow angle with its sine and cosine, evaluated once: the kinematics of one tick, which
/// every model of the same joint reads (the arm's gravity torque, the cable path of the exosuit,
/// the biceps moment arm, the Dynamic Arm Module of the records).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowAngle {
    /// θ, rad.
    pub theta_rad: f64,
    /// sin θ.
    pub sin: f64,
    /// cos θ.
    pub cos: f64,
}

impl ElbowAngle {
    /// θ with its sine and cosine (`crate::math::sincos`; NaN for a non-finite θ).
    #[inline]
    pub fn new(theta_rad: f64) -> Self {
        let (sin, cos) = crate::math::sincos(theta_rad);
        Self { theta_rad, sin, cos }
    }
}

/// The rigid forearm + hand segment as the Dynamic Arm Module sees it (E-Eq 2.2): mass, centre of
/// mass, inertia about the elbow and gravity. One definition shared by the plant ([`ArmSpec`]),
/// the controller and the calibration sweep, which take it from the subject's arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSegment {
    /// m: combined forearm + hand mass, kg.
    pub mass_kg: f64,
    /// lc: distance of the forearm + hand CoM from the elbow axis, m.
    pub lc_m: f64,
    /// I: moment of inertia of forearm + hand about the elbow axis, kg·m².
    pub inertia_kg_m2: f64,
    /// g: gravitational acceleration, m/s².
    pub gravity_m_per_s2: f64,
}

impl Default for ArmSegment {
    /// Subject 6 of E-Table 3.1 (85 kg, 1.83 m) by Winter 2009 Table 4.1 (see
    /// [`ArmSpec::from_anthropometry`]): m = 1.87 kg, l_c = 0.182 m, I = 0.0913 kg·m², standard g.
    fn default() -> Self {
        ArmSpec::from_anthropometry(85.0, 1.83).segment
    }
}

impl ArmSegment {
    /// Winter 2009 Table 4.1 "forearm and hand" from body mass (kg) and height (m).
    pub fn from_anthropometry(body_mass_kg: f64, height_m: f64) -> Self {
        let m = WINTER_FOREARM_HAND_MASS_FRACTION * body_mass_kg;
        let l = WINTER_FOREARM_LENGTH_FRACTION * height_m;
        let rg = WINTER_FOREARM_HAND_RG_PROXIMAL_FRACTION * l;
        Self { mass_kg: m, lc_m: WINTER_FOREARM_HAND_COM_FRACTION * l, inertia_kg_m2: m * rg * rg, gravity_m_per_s2: G_M_PER_S2 }
    }

    /// Check the fields (`prefix` names the owner in the error, e.g. `"arm."`).
    pub fn validate(&self, names: [&'static str; 4]) -> Result<(), ParamError> {
        positive(names[0], self.mass_kg, "> 0 kg")?;
        positive(names[1], self.lc_m, "> 0 m")?;
        positive(names[2], self.inertia_kg_m2, "> 0 kg m^2")?;
        non_negative(names[3], self.gravity_m_per_s2, ">= 0 m/s^2")
    }

    /// Gravity torque term of E-Eq 2.2: `m g lc sin θ`, N·m (the torque that holds the arm at θ).
    #[inline]
    pub fn gravity_torque_nm(&self, angle: &ElbowAngle) -> f64 {
        self.mass_kg * self.gravity_m_per_s2 * self.lc_m * angle.sin
    }

    /// Dynamic Arm Module, E-Eq 2.2: `τ_ref^tot = I θ̈ + m g lc sin θ`, N·m (passive joint ignored,
    /// as in the thesis).
    #[inline]
    pub fn inverse_dynamics_nm(&self, angle: &ElbowAngle, theta_ddot_rad_per_s2: f64) -> f64 {
        self.inertia_kg_m2 * theta_ddot_rad_per_s2 + self.gravity_torque_nm(angle)
    }
}

/// Integration scheme of [`step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit (symplectic) Euler: ω += h α(θ, ω); θ += h ω. One force evaluation per substep,
    /// bounded energy error without drift. Default.
    SemiImplicitEuler,
    /// Classical 4th-order Runge–Kutta (4 evaluations per substep), for accuracy studies.
    Rk4,
}

/// Arm parameters in SI, plain data. Validate with [`ArmParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSpec {
    /// Mass, centre of mass, inertia and gravity of the segment (E-Eq 2.2).
    pub segment: ArmSegment,
    /// Forearm length (elbow to ulnar styloid), m (used for the distal cable anchor default and plots).
    pub forearm_length_m: f64,
    /// b: passive viscous damping of the elbow, N·m·s/rad (*chosen* 0.2).
    pub damping_nm_s_per_rad: f64,
    /// θ_min: lower end of the range of motion (full extension), rad (0).
    pub theta_min_rad: f64,
    /// θ_max: upper end of the range of motion (full flexion), rad (145° = 2.531 rad).
    pub theta_max_rad: f64,
    /// c: end-stop torque scale, N·m (*chosen* 0.5; 0 disables the end-stops).
    pub end_stop_torque_nm: f64,
    /// w: end-stop angular width, rad (*chosen* 0.05).
    pub end_stop_width_rad: f64,
    /// β: Hunt–Crossley damping of the end stops, s/rad (0 = purely elastic stops; *chosen* 1.1,
    /// see the module docs).
    pub end_stop_damping_s_per_rad: f64,
    /// Integration scheme.
    pub integrator: Integrator,
    /// Substeps per call of [`step`] (≥ 1; 1 is enough at 1 kHz with the bounded end-stops).
    pub substeps: u32,
}

impl ArmSpec {
    /// Segment from body mass (kg) and height (m), Winter 2009 Table 4.1 "forearm and hand".
    pub fn from_anthropometry(body_mass_kg: f64, height_m: f64) -> Self {
        Self {
            segment: ArmSegment::from_anthropometry(body_mass_kg, height_m),
            forearm_length_m: WINTER_FOREARM_LENGTH_FRACTION * height_m,
            damping_nm_s_per_rad: 0.2,
            theta_min_rad: 0.0,
            theta_max_rad: 145.0_f64.to_radians(),
            end_stop_torque_nm: 0.5,
            end_stop_width_rad: 0.05,
            end_stop_damping_s_per_rad: END_STOP_DAMPING_S_PER_RAD,
            integrator: Integrator::SemiImplicitEuler,
            substeps: 1,
        }
    }
}

/// Validated, immutable arm parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParams {
    spec: ArmSpec,
    /// e^{−(θ_max − θ_min)/w}: with it the two end-stop exponentials need one `exp` (see
    /// [`ArmParams::end_stop_torque`]).
    exp_span: f64,
}

impl ArmParams {
    /// Validate `spec`; the error names the first offending field, its value and the allowed range.
    pub fn new(spec: ArmSpec) -> Result<Self, ParamError> {
        let seg = &spec.segment;
        seg.validate(["arm.mass_kg", "arm.lc_m", "arm.inertia_kg_m2", "arm.gravity_m_per_s2"])?;
        if seg.inertia_kg_m2 < seg.mass_kg * seg.lc_m * seg.lc_m * (1.0 - 1e-12) {
            return Err(ParamError {
                field: "arm.inertia_kg_m2",
                value: seg.inertia_kg_m2,
                allowed: ">= mass_kg * lc_m^2 (parallel-axis theorem)",
            });
        }
        positive("arm.forearm_length_m", spec.forearm_length_m, "> 0 m")?;
        non_negative("arm.damping_nm_s_per_rad", spec.damping_nm_s_per_rad, ">= 0 N m s/rad")?;
        in_range("arm.theta_min_rad", spec.theta_min_rad, -0.5, 1.0, "in [-0.5, 1.0] rad")?;
        in_range("arm.theta_max_rad", spec.theta_max_rad, spec.theta_min_rad + 0.1, 3.0, "in [theta_min_rad + 0.1, 3.0] rad")?;
        non_negative("arm.end_stop_torque_nm", spec.end_stop_torque_nm, ">= 0 N m")?;
        positive("arm.end_stop_width_rad", spec.end_stop_width_rad, "> 0 rad")?;
        in_range("arm.end_stop_damping_s_per_rad", spec.end_stop_damping_s_per_rad, 0.0, 100.0, "in [0, 100] s/rad")?;
        in_range("arm.substeps", spec.substeps as f64, 1.0, 1000.0, "an integer in [1, 1000]")?;
        let exp_span = crate::math::exp(-(spec.theta_max_rad - spec.theta_min_rad) / spec.end_stop_width_rad);
        Ok(Self { spec, exp_span })
    }

    /// Validated segment from anthropometry (Winter 2009 Table 4.1), all other defaults.
    pub fn from_anthropometry(body_mass_kg: f64, height_m: f64) -> Result<Self, ParamError> {
        in_range("subject.body_mass_kg", body_mass_kg, 20.0, 250.0, "in [20, 250] kg")?;
        in_range("subject.height_m", height_m, 1.0, 2.5, "in [1.0, 2.5] m")?;
        Self::new(ArmSpec::from_anthropometry(body_mass_kg, height_m))
    }

    /// The validated values.
    pub fn spec(&self) -> &ArmSpec {
        &self.spec
    }

    /// The segment (m, l_c, I, g) of E-Eq 2.2.
    pub fn segment(&self) -> &ArmSegment {
        &self.spec.segment
    }

    /// Gravity torque term of E-Eq 2.2 at angle θ: [`ArmSegment::gravity_torque_nm`], N·m.
    pub fn gravity_torque(&self, theta_rad: f64) -> f64 {
        self.spec.segment.gravity_torque_nm(&ElbowAngle::new(theta_rad))
    }

    /// Inverse dynamics, E-Eq 2.2 at angle θ: [`ArmSegment::inverse_dynamics_nm`], N·m.
    pub fn inverse_dynamics(&self, theta_rad: f64, theta_ddot_rad_per_s2: f64) -> f64 {
        self.spec.segment.inverse_dynamics_nm(&ElbowAngle::new(theta_rad), theta_ddot_rad_per_s2)
    }

    /// Range-of-motion end-stop torque, N·m (positive below θ_min, negative above θ_max).
    pub fn end_stop_torque(&self, theta_rad: f64) -> f64 {
        let s = &self.spec;
        if s.end_stop_torque_nm == 0.0 {
            return 0.0;
        }
        // where both exponentials matter, lo + hi = −(θ_max − θ_min)/w is constant, so
        // e^{lo} = e^{−(θ_max − θ_min)/w} / e^{hi} (one `exp`; equal up to rounding)
        let (e_lo, e_hi) = self.end_stop_exponentials(theta_rad);
        s.end_stop_torque_nm * (e_lo - e_hi)
    }

    /// Passive joint torque (damping + end-stops), N·m.
    #[inline]
    pub fn passive_torque(&self, theta_rad: f64, theta_dot_rad_per_s: f64) -> f64 {
        -self.spec.damping_nm_s_per_rad * theta_dot_rad_per_s + self.end_stop_torque_damped(theta_rad, theta_dot_rad_per_s)
    }

    /// End-stop torque with Hunt–Crossley damping (see the module docs): each stop's elastic term
    /// times max(0, 1 + β·(rate of penetration)), N·m. Equals [`Self::end_stop_torque`] at θ̇ = 0
    /// or β = 0 (the factors are then exactly 1).
    #[inline]
    pub fn end_stop_torque_damped(&self, theta_rad: f64, theta_dot_rad_per_s: f64) -> f64 {
        let s = &self.spec;
        // penetration rates: −θ̇ into the lower stop, +θ̇ into the upper one
        let bv = s.end_stop_damping_s_per_rad * theta_dot_rad_per_s;
        let (e_lo, e_hi) = self.end_stop_exponentials(theta_rad);
        let f_lo = (1.0 - bv).max(0.0);
        let f_hi = (1.0 + bv).max(0.0);
        s.end_stop_torque_nm * (e_lo * f_lo - e_hi * f_hi)
    }

    /// (e^{x_lo}, e^{x_hi}) of the end stops (bounded continuation beyond the cap, 0 far away).
    /// One exponential per call: x_lo + x_hi = −(θ_max − θ_min)/w is constant, so where both
    /// matter the farther one is e^{−span/w} divided by the nearer one (equal up to rounding).
    #[inline]
    fn end_stop_exponentials(&self, theta_rad: f64) -> (f64, f64) {
        let s = &self.spec;
        let lo = (s.theta_min_rad - theta_rad) / s.end_stop_width_rad;
        let hi = (theta_rad - s.theta_max_rad) / s.end_stop_width_rad;
        let (near, far) = if lo >= hi { (lo, hi) } else { (hi, lo) };
        let e_near = bounded_exp(near);
        let e_far = if far < -40.0 {
            0.0 // e^-40 ≈ 4e-18: no contribution (and no division)
        } else if near <= END_STOP_MAX_EXPONENT {
            self.exp_span / e_near
        } else {
            bounded_exp(far)
        };
        if lo >= hi { (e_near, e_far) } else { (e_far, e_near) }
    }

    /// Angular acceleration θ̈ (rad/s²) of E-Eq 2.9 under a total applied torque (N·m) at `angle`.
    #[inline]
    pub fn acceleration(&self, angle: &ElbowAngle, theta_dot_rad_per_s: f64, applied_torque_nm: f64) -> f64 {
        let gravity = self.spec.segment.gravity_torque_nm(angle);
        (applied_torque_nm + self.passive_torque(angle.theta_rad, theta_dot_rad_per_s) - gravity) / self.spec.segment.inertia_kg_m2
    }

    /// Mechanical energy `½ I θ̇² + m g lc (1 − cos θ)`, J (zero hanging at rest; end-stops excluded).
    pub fn energy(&self, state: &ArmState) -> f64 {
        let s = &self.spec;
        let g = &s.segment;
        0.5 * g.inertia_kg_m2 * state.theta_dot_rad_per_s * state.theta_dot_rad_per_s
            + g.mass_kg * g.gravity_m_per_s2 * g.lc_m * (1.0 - crate::math::cos(state.theta_rad))
    }

    /// Small-angle pendulum period `2π sqrt(I / (m g lc))`, s (undamped, no end-stops).
    pub fn small_angle_period_s(&self) -> f64 {
        let s = &self.spec;
        let g = &s.segment;
        core::f64::consts::TAU * crate::math::sqrt(g.inertia_kg_m2 / (g.mass_kg * g.gravity_m_per_s2 * g.lc_m))
    }
}

#[inline]
fn bounded_exp(x: f64) -> f64 {
    if x < -40.0 {
        // e^-40 ≈ 4e-18: far from the stop, skip the exponential (speed), error below 1e-17 c
        0.0
    } else if x <= END_STOP_MAX_EXPONENT {
        crate::math::exp(x)
    } else {
        // C¹ linear continuation: bounded stiffness, still strongly restoring.
        crate::math::exp(END_STOP_MAX_EXPONENT) * (1.0 + (x - END_STOP_MAX_EXPONENT))
    }
}

/// Elbow state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmState {
    /// θ: elbow flexion from full extension, rad.
    pub theta_rad: f64,
    /// θ̇: elbow angular velocity, rad/s.
    pub theta_dot_rad_per_s: f64,
    /// θ̈ of the last step (at its start), rad/s².
    pub theta_ddot_rad_per_s2: f64,
}

impl ArmState {
    /// At rest at angle `theta_rad`.
    pub fn at_rest(theta_rad: f64) -> Self {
        Self { theta_rad, theta_dot_rad_per_s: 0.0, theta_ddot_rad_per_s2: 0.0 }
    }
}

/// Torques applied to the elbow during one step (held constant over it), N·m, positive = flexion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmInput {
    /// τ^FES: biceps torque from stimulation.
    pub fes_torque_nm: f64,
    /// τ^exo: exosuit cable torque (tension × P(θ), E-Eq 2.4).
    pub exo_torque_nm: f64,
    /// τ^voluntary: the subject's own net torque.
    pub voluntary_torque_nm: f64,
    /// Any other external torque (tests, disturbances such as a spasm).
    pub external_torque_nm: f64,
}

impl ArmInput {
    /// Sum of all applied torques, N·m.
    #[inline]
    pub fn total(&self) -> f64 {
        self.fes_torque_nm + self.exo_torque_nm + self.voluntary_torque_nm + self.external_torque_nm
    }
}

/// Advance the arm by `dt_s` under `input` (zero-order hold). Allocation-free. Non-finite input
/// torques are treated as 0 so the plant state stays finite (the supervisor deals with the fault).
/// `angle` is the kinematics of the state's angle, `ElbowAngle::new(state.theta_rad)` (a loop
/// computes it once per tick for every model of the joint; see [`ElbowAngle`]).
#[inline]
pub fn step(params: &ArmParams, state: &mut ArmState, angle: &ElbowAngle, input: &ArmInput, dt_s: f64) {
    debug_assert!(angle.theta_rad.to_bits() == state.theta_rad.to_bits() || angle.theta_rad.is_nan());
    let total = input.total();
    let tau = if total.is_finite() { total } else { 0.0 };
    let n = params.spec.substeps.max(1);
    let h = dt_s / n as f64;
    let a0 = params.acceleration(angle, state.theta_dot_rad_per_s, tau);
    state.theta_ddot_rad_per_s2 = a0;
    let f = |q: f64, w: f64| params.acceleration(&ElbowAngle::new(q), w, tau);
    for i in 0..n {
        match params.spec.integrator {
            Integrator::SemiImplicitEuler => {
                let a = if i == 0 { a0 } else { f(state.theta_rad, state.theta_dot_rad_per_s) };
                state.theta_dot_rad_per_s += h * a;
                state.theta_rad += h * state.theta_dot_rad_per_s;
            }
            Integrator::Rk4 => {
                let (q, w) = (state.theta_rad, state.theta_dot_rad_per_s);
                let (k1q, k1w) = (w, if i == 0 { a0 } else { f(q, w) });
                let (k2q, k2w) = (w + 0.5 * h * k1w, f(q + 0.5 * h * k1q, w + 0.5 * h * k1w));
                let (k3q, k3w) = (w + 0.5 * h * k2w, f(q + 0.5 * h * k2q, w + 0.5 * h * k2w));
                let (k4q, k4w) = (w + h * k3w, f(q + h * k3q, w + h * k3w));
                state.theta_rad = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
                state.theta_dot_rad_per_s = w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One step from the state's own angle.
    fn step_here(p: &ArmParams, st: &mut ArmState, input: &ArmInput, dt_s: f64) {
        let angle = ElbowAngle::new(st.theta_rad);
        step(p, st, &angle, input, dt_s);
    }

    fn no_loss(integrator: Integrator) -> ArmParams {
        let mut s = ArmSpec::from_anthropometry(85.0, 1.83);
        s.damping_nm_s_per_rad = 0.0;
        s.end_stop_torque_nm = 0.0;
        s.integrator = integrator;
        ArmParams::new(s).unwrap()
    }

    #[test]
    fn winter_values_and_validation() {
        let p = ArmParams::from_anthropometry(85.0, 1.83).unwrap();
        let s = p.spec();
        let g = p.segment();
        assert!((g.mass_kg - 1.87).abs() < 1e-12);
        assert!((g.lc_m - 0.682 * 0.146 * 1.83).abs() < 1e-12);
        // gravity torque equals m g lc sin θ at a few angles
        for th in [0.0, 0.3, 1.0, core::f64::consts::FRAC_PI_2, 2.4] {
            let want = 1.87 * G_M_PER_S2 * g.lc_m * crate::math::sin(th);
            assert!((p.gravity_torque(th) - want).abs() < 1e-12);
        }
        let e = ArmParams::from_anthropometry(-70.0, 1.8).unwrap_err();
        assert_eq!(e.field, "subject.body_mass_kg");
        let mut bad = *s;
        bad.segment.inertia_kg_m2 = 0.5 * g.mass_kg * g.lc_m * g.lc_m;
        assert_eq!(ArmParams::new(bad).unwrap_err().field, "arm.inertia_kg_m2");
    }

    #[test]
    fn energy_conserved_without_damping() {
        for integ in [Integrator::SemiImplicitEuler, Integrator::Rk4] {
            let p = no_loss(integ);
            let mut st = ArmState::at_rest(1.0);
            let e0 = p.energy(&st);
            let mut worst: f64 = 0.0;
            for _ in 0..20_000 {
                step_here(&p, &mut st, &ArmInput::default(), 1e-3);
                worst = worst.max((p.energy(&st) - e0).abs() / e0);
            }
            // symplectic Euler: bounded O(h) oscillation, no drift; RK4: tiny drift
            assert!(worst < 5e-3, "{integ:?}: relative energy error {worst}");
        }
    }

    #[test]
    fn small_angle_period_matches_analytic() {
        let p = no_loss(Integrator::Rk4);
        let mut st = ArmState::at_rest(0.01);
        let dt = 1e-4;
        let (mut t, mut prev, mut crossings) = (0.0, st.theta_dot_rad_per_s, [0.0f64; 3]);
        let mut k = 0;
        while k < 3 {
            step_here(&p, &mut st, &ArmInput::default(), dt);
            t += dt;
            // upward zero crossings of the velocity (at the turning point θ = min)
            if prev < 0.0 && st.theta_dot_rad_per_s >= 0.0 {
                let frac = prev / (prev - st.theta_dot_rad_per_s);
                crossings[k] = t - dt + frac * dt;
                k += 1;
            }
            prev = st.theta_dot_rad_per_s;
        }
        let period = crossings[2] - crossings[1];
        let want = p.small_angle_period_s();
        assert!((period - want).abs() / want < 1e-4, "period {period} vs {want}");
    }

    #[test]
    fn hunt_crossley_stops_dissipate_the_impact() {
        // no gravity, no joint damping: the arm hits the extension stop at 1 rad/s. Elastic stops
        // return it at ≈ the same speed (energy conserved); damped ones at a fraction, never
        // pulling (the factor is clamped at 0), and both equal the elastic torque at rest.
        let run = |beta: f64| {
            let mut sp = ArmSpec::from_anthropometry(85.0, 1.83);
            sp.segment.gravity_m_per_s2 = 0.0;
            sp.damping_nm_s_per_rad = 0.0;
            sp.end_stop_damping_s_per_rad = beta;
            sp.integrator = Integrator::Rk4;
            let p = ArmParams::new(sp).unwrap();
            let mut st = ArmState { theta_rad: 0.3, theta_dot_rad_per_s: -1.0, theta_ddot_rad_per_s2: 0.0 };
            for _ in 0..20000 {
                step_here(&p, &mut st, &ArmInput::default(), 1e-4);
            }
            assert_eq!(p.end_stop_torque_damped(-0.05, 0.0), p.end_stop_torque(-0.05));
            assert!(p.end_stop_torque_damped(-0.05, 5.0) >= 0.0);
            st.theta_dot_rad_per_s
        };
        let elastic = run(0.0);
        let damped = run(1.1);
        assert!((elastic - 1.0).abs() < 0.01, "elastic rebound {elastic}");
        assert!(damped > 0.0 && damped < 0.6, "damped rebound {damped}");
    }

    #[test]
    fn one_exp_end_stop_equals_the_two_exponentials() {
        let p = ArmParams::from_anthropometry(85.0, 1.83).unwrap();
        let s = *p.spec();
        for i in 0..=3000 {
            let th = -0.4 + i as f64 * 3.4 / 3000.0;
            let lo = -(th - s.theta_min_rad) / s.end_stop_width_rad;
            let hi = -(s.theta_max_rad - th) / s.end_stop_width_rad;
            let two = s.end_stop_torque_nm * (bounded_exp(lo) - bounded_exp(hi));
            let one = p.end_stop_torque(th);
            assert!((one - two).abs() <= 1e-12 * two.abs() + 1e-18, "θ {th}: {one} vs {two}");
        }
    }

    #[test]
    fn end_stops_hold_the_arm_in_range() {
        let p = ArmParams::from_anthropometry(53.0, 1.63).unwrap();
        let mut st = ArmState::at_rest(1.0);
        // strong extension torque: the arm must stop near 0 and stay finite
        let inp = ArmInput { external_torque_nm: -5.0, ..Default::default() };
        for _ in 0..5000 {
            step_here(&p, &mut st, &inp, 1e-3);
        }
        assert!(st.theta_rad > -0.3 && st.theta_rad < 0.0, "theta {}", st.theta_rad);
        let inp = ArmInput { external_torque_nm: 8.0, ..Default::default() };
        for _ in 0..5000 {
            step_here(&p, &mut st, &inp, 1e-3);
        }
        let hi = p.spec().theta_max_rad;
        assert!(st.theta_rad > hi && st.theta_rad < hi + 0.3, "theta {}", st.theta_rad);
        // NaN torque is ignored, not propagated
        step_here(&p, &mut st, &ArmInput { fes_torque_nm: f64::NAN, ..Default::default() }, 1e-3);
        assert!(st.theta_rad.is_finite());
    }
}
