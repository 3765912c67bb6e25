//! The closed gait-training loop: leg + orthosis, treadmill, virtual subject, controller with
//! AAN, safety supervisor, integrator and recorder, all stepped together at the control rate
//! (design.md 2, 3.2–3.5).
//!
//! # One tick (time `t_k = k·dt`, state `q_k, q̇_k`)
//! 1. reference `q_ref, q̇_ref` from the device clock (the trainer runs a fixed cycle), and the
//!    reference ankle path `x_ref = x(q_ref)`, `ẋ_ref = J(q_ref) q̇_ref`;
//! 2. sensors (the true state, or an injected fault) → [`GaitController::step`] →
//!    [`Supervisor::filter`] → robot torque `τ_robot` (held over the tick);
//! 3. subject torque `τ_subject` ([`subject::torque`], held over the tick);
//! 4. plant: `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ_robot + τ_subject + τ_contact(q, q̇) + β G_h(q)`
//!    with the human + orthosis lump `M, C, G` ([`LegParams`] of the plant), the treadmill
//!    contact `τ_contact` ([`crate::gait::contact::treadmill_contact`]) and the body-weight support `β G_h` acting on
//!    the weight of the *human* part only (`β` = the subject's support fraction, `G_h` the
//!    gravity torque of the subject's own leg; the orthosis weight is the device's business);
//! 5. integrate with **semi-implicit (symplectic) Euler**, `q̇ ← q̇ + h q̈(q, q̇)`, `q ← q + h q̇`,
//!    `h = dt / substeps`, the contact re-evaluated every substep;
//! 6. record the tick (optional, decimated) and the swing statistics.
//!
//! At the end of each cycle (every `period_s / dt` ticks) the AAN updates run
//! ([`GaitController::end_cycle`], the event boundary), the subject starts its next step and a
//! [`CycleRecord`] goes to the cycle sink.
//!
//! # Integrator choice
//! Semi-implicit Euler costs one dynamics evaluation per substep and is symplectic: for the
//! conservative leg its energy error stays bounded (no drift; tested). Its stability limit for
//! a stiff spring-damper is `ω h < 2` and `c h / m < 2`. The stiffest elements in the loop are
//! the treadmill penalty contact (default k = 2·10⁴ N/m, b = 400 N·s/m on an effective foot mass
//! of ≳ 1 kg: ω ≲ 141 rad/s, b h / m ≲ 0.4 at h = 1 ms), the joint impedance (K ≤ 1000 N·m/rad,
//! B ≤ 30 N·m·s/rad on the knee inertia of ≈ 0.3 kg·m²: ω ≈ 58 rad/s, B h / I ≈ 0.1) and the
//! end-point stiffness (≤ 7500 N/m at the ankle). All are well inside the limit at dt = 1 ms
//! with one substep (default). Raise `substeps` for stiffer contacts. Tested: the energy of the
//! unactuated leg stays within 0.5 % of m g L over 6 s without drift, and the trajectory
//! converges at first order to an adaptive high-order solution (tests/test_session.py).
//!
//! # Cost (kept lean: ≈ 1005 instructions per tick with the hybrid AAN, ≈ 950 with the joint
//! AAN, able-bodied subject, counted with callgrind; see `benches/gait.rs`)
//! - the reference is tabulated per tick of the device cycle at construction (std builds; the
//!   clock is periodic with an integer number of ticks per cycle) — no Fourier series per tick;
//!   the table also holds the swing window and the mid-swing flag of each tick;
//! - one trigonometry evaluation per tick ([`LegTrig`]: one two-angle
//!   [`crate::math::sin_cos2`]) of the true pose serves the plant's rigid-body terms, the
//!   body-weight support, the ankle/heel/toe kinematics and the contact (a private `FusedPlant`,
//!   tested against `leg::forward_dynamics` + `contact::treadmill_contact`) *and* the
//!   controller: the loop hands it `J(q)` and τ_comp in
//!   [`GaitObservation::jacobian`] / [`GaitObservation::tau_comp_nm`] (same formulas, same bits as
//!   the controller's own evaluation; tested), unless a sensor fault is injected;
//! - the subject evaluates its per-step plan, stored as one cubic per interval
//!   ([`subject::start_cycle`], whose 65 plan nodes per cycle — ≈ 90 instructions per tick —
//!   use the table sin/cos and [`crate::elementary::atan2`]);
//! - the controller step and the supervisor are inlined into the loop; the controller evaluates
//!   the swing law only while it has weight (swing and the stance↔swing transfers);
//! - nothing is allocated in [`GaitSession::run`] (tests/session_no_alloc.rs counts).
use crate::error::{in_range, positive, ParamError};
use crate::gait::contact::{ContactOutput, TreadmillParams};
use crate::gait::hybrid_aan::{swing_window, MAX_SWING_WINDOWS};
use crate::gait::impedance::{ankle_from_jacobian, Compensation, ControlMode, GaitController, GaitControllerParams, GaitControllerSnapshot, GaitObservation};
use crate::gait::joint_aan::{joint_window, JOINT_WINDOWS};
use crate::gait::kinematics::{jacobian, shank_point, LegGeometry};
use crate::gait::leg::{bias_torque_trig, gravity_torque_trig, solve_spd2, LegParams, LegTrig, SegmentParams};
use crate::gait::reference::{ReferenceGait, MAX_HARMONICS};
use crate::gait::subject::{self, SubjectParams, SubjectState};
use crate::math::{sym_eig2, Mat2, Vec2};
use crate::safety::{FaultCode, Supervisor, SupervisorParams};

/// Which controller drives the orthosis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionController {
    /// Joint impedance over the whole cycle with the joint AAN (L-Eq 4–6).
    JointAan,
    /// Hybrid joint/end-point law in swing with the hybrid AAN (L-Eq 7–23), M_K = diag(1500, 7500).
    HybridAan,
    /// Hybrid AAN with equal initial end-point stiffness, M_K = diag(1500, 1500) (L-Fig 14, "ideal").
    HybridAanEqual,
    /// Robot off: zero torque (transparent device), for passive-leg and physics checks.
    Off,
}

impl SessionController {
    /// Name used in tables and the Python API.
    pub fn name(&self) -> &'static str {
        match self {
            SessionController::JointAan => "joint_aan",
            SessionController::HybridAan => "hybrid_aan",
            SessionController::HybridAanEqual => "hybrid_aan_equal",
            SessionController::Off => "off",
        }
    }

    /// Parse a name (see [`Self::name`]).
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "joint_aan" => Some(SessionController::JointAan),
            "hybrid_aan" => Some(SessionController::HybridAan),
            "hybrid_aan_equal" => Some(SessionController::HybridAanEqual),
            "off" => Some(SessionController::Off),
            _ => None,
        }
    }
}

/// A sensor fault injected for testing the supervisor path: from `at_s` on, the measured hip
/// angle reads NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultInjection {
    /// Time from which the sensor fails (s).
    pub at_s: f64,
}

/// Everything a session needs. Build with [`GaitSessionParams::new`], adjust fields, and let
/// [`GaitSession::new`] validate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSessionParams {
    /// Plant: human leg + orthosis lumped (inertia, gravity, geometry).
    pub plant: LegParams,
    /// The virtual subject (its `leg` is the human part of the plant).
    pub subject: SubjectParams,
    /// Treadmill contact; `None` = foot in the air.
    pub treadmill: Option<TreadmillParams>,
    /// Reference gait and device clock (period, stance fraction).
    pub reference: ReferenceGait,
    /// Which controller runs.
    pub controller: SessionController,
    /// Controller parameters (mode is set from `controller` by [`GaitSessionParams::new`]).
    pub controller_params: GaitControllerParams,
    /// Safety supervisor limits.
    pub supervisor: SupervisorParams,
    /// Control period dt (s), in [1e-4, 0.01]; `period_s / dt` must be an integer.
    pub dt_s: f64,
    /// Plant substeps per control tick, 1–100.
    pub substeps: u32,
    /// Seed of the subject's step-to-step variability.
    pub seed: u64,
    /// Initial joint angles (rad); `None` = reference at t = 0.
    pub initial_q: Option<Vec2>,
    /// Initial joint velocities (rad/s); `None` = reference at t = 0.
    pub initial_qd: Option<Vec2>,
    /// Record every n-th tick (≥ 1) to the tick sink.
    pub record_every: u32,
    /// Stop the run at the tick the supervisor latches its safe state (the device shuts down).
    pub stop_on_fault: bool,
    /// Optional injected sensor fault.
    pub fault_injection: Option<FaultInjection>,
}

/// Orthosis-only leg: plant minus human (masses, first moments and inertias about the proximal
/// joints subtract exactly). `None` when the orthosis is massless (< 1 g per segment).
pub fn orthosis_params(plant: &LegParams, human: &LegParams) -> Option<LegParams> {
    let seg = |p: &SegmentParams, h: &SegmentParams| -> Option<SegmentParams> {
        let m = p.mass_kg - h.mass_kg;
        if m < 1e-3 {
            return None;
        }
        let mc = p.mass_kg * p.com_from_proximal_m - h.mass_kg * h.com_from_proximal_m;
        let md = p.mass_kg * p.com_perpendicular_m - h.mass_kg * h.com_perpendicular_m;
        let (c, d) = (mc / m, md / m);
        let i_prox = p.inertia_about_proximal_kg_m2() - h.inertia_about_proximal_kg_m2();
        let i_com = (i_prox - m * (c * c + d * d)).max(0.0);
        SegmentParams::with_offset(m, p.length_m, c, d, i_com).ok()
    };
    let t = seg(&plant.thigh, &human.thigh)?;
    let s = seg(&plant.shank, &human.shank)?;
    LegParams::new(plant.geometry, t, s, plant.gravity_m_per_s2).ok()
}

/// Default joint-AAN angle deadband half-width in units of the reference SD: 0.25 (chosen).
///
/// The paper's joint deadbands are the SD of 10 able-bodied subjects walking *in the Lokomat*
/// at 5 % impedance (L-Fig 6): a within-device spread, where the orthosis and the treadmill
/// constrain the step. The shipped reference SD (Schwartz et al. 2008) is the *inter-subject*
/// SD of free overground walking (≈ 5–7° at hip and knee), several times wider; the within-subject
/// step-to-step variability of sagittal hip and knee angles is of the order of 1–2° (our estimate,
/// not a number from the paper). A quarter of
/// the inter-subject SD (≈ 1.4–2.2°) stands for that narrower, within-device spread. With 1 SD
/// (the former default) every able-bodied subject stays inside the bands in every window, so
/// the joint AAN decays as exactly 0.9^s for all of them (f = 0 everywhere) and the passive SCI
/// leg's errors stay inside them too until its guidance is mostly gone.
pub const DEFAULT_JOINT_DEADBAND_SD: f64 = 0.25;

/// Per-window joint-AAN angle deadbands `k × SD(φ_w)` [hip, knee] (rad), with `SD(φ_w)` the
/// reference's standard deviation at the centre of each of the 30 windows (L-Fig 6: the
/// deadbands are "calculated from the standard deviation" of able-bodied walking).
pub fn joint_deadbands_from_sd(reference: &ReferenceGait, k: f64) -> [Vec2; JOINT_WINDOWS] {
    let mut d = [Vec2::zeros(); JOINT_WINDOWS];
    for (w, dw) in d.iter_mut().enumerate() {
        *dw = reference.sample_phase((w as f64 + 0.5) / JOINT_WINDOWS as f64).sd * k;
    }
    d
}

/// Belt height (m, relative to the hip) at which the lowest foot point of the reference gait
/// in stance just touches the belt (zero penetration at the reference).
pub fn reference_belt_height(g: &LegGeometry, reference: &ReferenceGait) -> f64 {
    let n = 400;
    let sf = reference.stance_fraction();
    let mut lowest = f64::INFINITY;
    for i in 0..n {
        let p = sf * i as f64 / n as f64;
        let q = reference.sample_phase(p).q;
        let h = shank_point(g, &q, &g.heel_m).y.min(shank_point(g, &q, &g.toe_m).y);
        lowest = lowest.min(h);
    }
    lowest
}

/// Belt speed (m/s) that matches the reference: mean backward ankle speed over stance.
pub fn reference_belt_speed(g: &LegGeometry, reference: &ReferenceGait) -> f64 {
    let sf = reference.stance_fraction();
    let x0 = crate::gait::kinematics::ankle_position(g, &reference.sample_phase(0.0).q).x;
    let x1 = crate::gait::kinematics::ankle_position(g, &reference.sample_phase(sf).q).x;
    ((x0 - x1) / (sf * reference.period_s())).max(0.0)
}

impl GaitSessionParams {
    /// Consistent defaults for a subject in a plant (human + orthosis) walking to `reference`:
    /// - controller: the given law; geometry of the plant; τ_comp = gravity + Coriolis of the
    ///   orthosis alone (Riener et al. 2005; none if the orthosis is massless); stance fraction
    ///   and hybrid-AAN update interval from the reference; joint-AAN angle deadbands =
    ///   [`DEFAULT_JOINT_DEADBAND_SD`] × the SD of the reference at each window centre (L-Fig 6:
    ///   "deadbands … calculated from the standard deviation"; [`joint_deadbands_from_sd`]);
    ///   `HybridAanEqual`: M_K = diag(M_K11, M_K11);
    /// - subject: `adapted_load` = the orthosis (the subjects familiarised themselves with the
    ///   device before the adaptive runs, L-Sec "Methods");
    /// - treadmill at [`reference_belt_height`], belt speed [`reference_belt_speed`], contact
    ///   defaults of [`TreadmillParams::with_belt_height`];
    /// - dt = 1 ms, 1 substep, record every tick, stop on fault.
    pub fn new(
        plant: LegParams,
        subject: SubjectParams,
        reference: ReferenceGait,
        controller: SessionController,
        seed: u64,
    ) -> Result<Self, ParamError> {
        let g = plant.geometry;
        let mode = match controller {
            SessionController::JointAan | SessionController::Off => ControlMode::JointOnly,
            _ => ControlMode::Hybrid,
        };
        let mut cp = GaitControllerParams::new(mode, g);
        cp.robot = orthosis_params(&plant, &subject.leg);
        cp.compensation = if cp.robot.is_some() { Compensation::GravityCoriolis } else { Compensation::None };
        cp.stance_fraction = reference.stance_fraction();
        cp.hybrid_aan.update_interval_s = reference.period_s();
        cp.joint_aan.deadband_rad = joint_deadbands_from_sd(&reference, DEFAULT_JOINT_DEADBAND_SD);
        // the subject has walked in the device before (familiarisation): its internal model
        // includes the orthosis inertia
        let mut subject = subject;
        subject.adapted_load = cp.robot;
        if controller == SessionController::HybridAanEqual {
            let k = cp.hybrid_aan.m_k[(0, 0)];
            cp.hybrid_aan.m_k = Mat2::new(k, 0.0, 0.0, k);
        }
        let mut t = TreadmillParams::with_belt_height(reference_belt_height(&g, &reference))?;
        t.belt_speed_m_per_s = reference_belt_speed(&g, &reference).min(10.0);
        let t = TreadmillParams::new(
            t.belt_height_m,
            t.stiffness_n_per_m,
            t.damping_n_s_per_m,
            t.friction_coefficient,
            t.belt_speed_m_per_s,
            t.slip_velocity_m_per_s,
        )?;
        Ok(Self {
            plant,
            subject,
            treadmill: Some(t),
            reference,
            controller,
            controller_params: cp,
            supervisor: SupervisorParams::default(),
            dt_s: 1e-3,
            substeps: 1,
            seed,
            initial_q: None,
            initial_qd: None,
            record_every: 1,
            stop_on_fault: true,
            fault_injection: None,
        })
    }

    /// Set the hybrid AAN's stiffness scaling M_K (L-Eq 18). For [`SessionController::HybridAanEqual`]
    /// the vertical entry is set equal to the horizontal one (the paper's "ideal" case, L-Fig 14).
    pub fn set_hybrid_m_k(&mut self, m_k: Mat2) {
        let mut m = m_k;
        if self.controller == SessionController::HybridAanEqual {
            m[(1, 1)] = m[(0, 0)];
            m[(0, 1)] = 0.0;
            m[(1, 0)] = 0.0;
        }
        self.controller_params.hybrid_aan.m_k = m;
    }

    /// Check every field and cross-field consistency; returns the ticks per cycle.
    pub fn validate(&self) -> Result<u64, ParamError> {
        let l = &self.plant;
        LegParams::new(l.geometry, l.thigh, l.shank, l.gravity_m_per_s2)?;
        self.subject.validated()?;
        in_range("session.dt_s", self.dt_s, 1e-4, 0.01, "between 1e-4 and 0.01 s")?;
        if self.substeps == 0 || self.substeps > 100 {
            return Err(ParamError { field: "session.substeps", value: self.substeps as f64, allowed: "an integer 1..=100" });
        }
        if self.record_every == 0 {
            return Err(ParamError { field: "session.record_every", value: 0.0, allowed: "an integer >= 1" });
        }
        let period = self.reference.period_s();
        let n = period / self.dt_s;
        let nr = crate::math::round(n);
        if (n - nr).abs() > 1e-6 * n || nr < 10.0 {
            return Err(ParamError { field: "session.dt_s", value: self.dt_s, allowed: "a divisor of the gait period (period_s / dt_s an integer >= 10)" });
        }
        let gp = &l.geometry;
        let gs = &self.subject.leg.geometry;
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs());
        if !same(gp.thigh_length_m, gs.thigh_length_m) || !same(gp.shank_length_m, gs.shank_length_m) {
            return Err(ParamError { field: "subject.leg.thigh_length_m", value: gs.thigh_length_m, allowed: "the plant's segment lengths (the orthosis is aligned with the leg)" });
        }
        if self.subject.leg.thigh.mass_kg > l.thigh.mass_kg + 1e-9 || self.subject.leg.shank.mass_kg > l.shank.mass_kg + 1e-9 {
            return Err(ParamError { field: "subject.leg.thigh.mass_kg", value: self.subject.leg.thigh.mass_kg, allowed: "<= the plant's segment mass (plant = human + orthosis)" });
        }
        if self.controller != SessionController::Off {
            let sf = self.controller_params.stance_fraction;
            if (sf - self.reference.stance_fraction()).abs() > 1e-12 {
                return Err(ParamError { field: "controller.stance_fraction", value: sf, allowed: "equal to reference.stance_fraction" });
            }
            GaitController::new(self.controller_params)?;
        }
        self.supervisor.validated()?;
        if let Some(f) = &self.fault_injection {
            if !f.at_s.is_finite() {
                return Err(ParamError { field: "session.fault_injection.at_s", value: f.at_s, allowed: "a finite time in s" });
            }
        }
        for (f, v) in [("session.initial_q", self.initial_q), ("session.initial_qd", self.initial_qd)] {
            if let Some(v) = v {
                if !(v.x.is_finite() && v.y.is_finite()) {
                    return Err(ParamError { field: f, value: if v.x.is_finite() { v.y } else { v.x }, allowed: "finite values" });
                }
            }
        }
        positive("session.period_s", period, "> 0 s")?;
        Ok(nr as u64)
    }
}

/// One control tick, SI units (all angles rad, torques N·m, forces N, lengths m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// Session time (s).
    pub t_s: f64,
    /// Cycle index within the session (0-based).
    pub cycle: u32,
    /// Gait phase of the device clock, [0, 1).
    pub phase: f64,
    /// Swing phase of the device clock.
    pub in_swing: bool,
    /// Swing window of the hybrid AAN (−1 in stance).
    pub swing_window: i8,
    /// Joint-AAN window (0..30).
    pub joint_window: u8,
    /// Joint angles [hip, knee] (true plant state).
    pub q: Vec2,
    /// Joint velocities (rad/s).
    pub qd: Vec2,
    /// Reference joint angles.
    pub q_ref: Vec2,
    /// Reference joint velocities (rad/s).
    pub qd_ref: Vec2,
    /// Intended joint angles of the subject.
    pub q_int: Vec2,
    /// Ankle position (actual).
    pub ankle: Vec2,
    /// Ankle position of the reference.
    pub ankle_ref: Vec2,
    /// Robot torque after the supervisor.
    pub tau_robot: Vec2,
    /// Subject torque (voluntary + spastic + passive).
    pub tau_subject: Vec2,
    /// Spastic part of the subject torque.
    pub tau_spastic: Vec2,
    /// Contact joint torque.
    pub tau_contact: Vec2,
    /// Belt force on the heel (tangential, normal).
    pub heel_force: Vec2,
    /// Belt force on the toe.
    pub toe_force: Vec2,
    /// Toe height above the belt (foot clearance in swing); NaN without treadmill.
    pub toe_clearance_m: f64,
    /// Heel height above the belt; NaN without treadmill.
    pub heel_clearance_m: f64,
    /// Heel or toe in contact with the belt.
    pub foot_contact: bool,
    /// Active end-point stiffness Kx entries (xx, xy, yy) in N/m (zero in stance / joint mode).
    pub k_x: [f64; 3],
    /// Active joint stiffness [hip, knee] (N·m/rad): the joint-AAN gain of the window; in the
    /// hybrid modes weighted by (1 − swing weight), i.e. zero in swing.
    pub k_q: Vec2,
    /// Weight of the swing law in the command (bumpless transfer), 0..1.
    pub swing_weight: f64,
    /// Supervisor in its safe state (motors off).
    pub safe_state: bool,
    /// Fault detected this tick (code of [`FaultCode`], 0 = none).
    pub fault_code: u8,
    /// Torque clipped by the supervisor this tick.
    pub saturated: bool,
}

/// Per-window summary of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleWindow {
    /// K̄ after this cycle's update (xx, xy, yy) (hybrid modes; identity otherwise).
    pub k_bar: [f64; 3],
    /// Applied Kx after the update (xx, xy, yy) (N/m).
    pub k_x: [f64; 3],
    /// Weighted error f of this cycle's update (hybrid modes; 0 otherwise).
    pub f: f64,
    /// Mean ankle error e = x_ref − x over the window (m), measured by the session in every mode.
    pub e_mean: Vec2,
    /// Mean joint angles over the window (rad).
    pub q_mean: Vec2,
    /// Mean active joint stiffness over the window (N·m/rad) (what the joint law rendered; ≈ 0 in
    /// the hybrid modes, whose swing law has no joint stiffness).
    pub k_q_mean: Vec2,
    /// Ticks in the window.
    pub samples: u32,
}

/// Per-joint-window summary of one cycle (joint AAN, 30 windows over the cycle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleJointWindow {
    /// Normalised stiffness [hip, knee] after the update.
    pub k: Vec2,
    /// Normalised damping [hip, knee] after the update.
    pub b: Vec2,
    /// Weighted angle error f1 of the update.
    pub f_k: Vec2,
}

/// Summary of one gait cycle, emitted after the cycle-end AAN update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleRecord {
    /// Cycle index within this session (0-based).
    pub cycle: u32,
    /// AAN updates done by the controller after this cycle (carries over resumed sessions).
    pub aan_step: u32,
    /// Start time of the cycle (s).
    pub t_start_s: f64,
    /// Whether the cycle ran to its end (false: stopped by a fault).
    pub complete: bool,
    /// Mean normalised stiffness (L-Fig 11): hybrid = mean over swing windows of λ_max(K̄);
    /// joint = mean over the joint windows in swing of (k̄_hip + k̄_knee)/2. NaN when off.
    pub stiffness: f64,
    /// Number of swing windows used.
    pub n_windows: u8,
    /// Swing windows (first `n_windows` valid).
    pub windows: [CycleWindow; MAX_SWING_WINDOWS],
    /// Joint-AAN windows.
    pub joint_windows: [CycleJointWindow; JOINT_WINDOWS],
    /// Minimum toe height above the belt over the whole swing (m); NaN without treadmill. With
    /// the foot at neutral ankle this is usually right after toe-off.
    pub min_toe_clearance_m: f64,
    /// Minimum toe clearance in mid-swing (swing progress 0.25–0.75, where the minimum toe
    /// clearance of gait is defined, Begg et al. 2007) (m); NaN without treadmill.
    pub mid_swing_clearance_m: f64,
    /// Foot–belt contacts starting during swing (rising edges).
    pub swing_contact_events: u32,
    /// Ticks with foot–belt contact during swing.
    pub swing_contact_ticks: u32,
    /// Mean |x_ref − x| over swing (m).
    pub mean_ankle_error_m: f64,
    /// Max |x_ref − x| over swing (m).
    pub max_ankle_error_m: f64,
    /// RMS joint error over the cycle [hip, knee] (rad).
    pub rms_joint_error_rad: Vec2,
    /// Ticks of this cycle with a supervisor fault condition.
    pub faults: u32,
    /// Ticks with a saturated torque.
    pub saturations: u32,
    /// Supervisor latched at the end of the cycle.
    pub safe_state: bool,
    /// Guard clips of the hybrid AAN (total so far).
    pub guard_clips: u32,
    /// Subject step draw: clearance offset (m).
    pub subject_clearance_offset_m: f64,
    /// Subject step draw: step scale.
    pub subject_step_scale: f64,
    /// Subject step draw: lag (s).
    pub subject_phase_lag_s: f64,
}

/// Receives tick records.
pub trait TickSink {
    /// Called for every recorded tick.
    fn record(&mut self, tick: &TickRecord);
    /// `false` → the session does not even build tick records (speed runs).
    fn enabled(&self) -> bool {
        true
    }
}

/// Receives cycle records.
pub trait CycleSink {
    /// Called after each cycle's AAN update.
    fn record_cycle(&mut self, cycle: &CycleRecord);
}

/// A sink that discards everything (speed runs).
#[derive(Debug, Clone, Copy, Default)]
pub struct NullSink;

impl TickSink for NullSink {
    fn record(&mut self, _tick: &TickRecord) {}
    fn enabled(&self) -> bool {
        false
    }
}

impl CycleSink for NullSink {
    fn record_cycle(&mut self, _cycle: &CycleRecord) {}
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// All requested cycles ran.
    Completed,
    /// The supervisor latched and `stop_on_fault` is set.
    SafeState,
    /// The plant state became non-finite (should not happen; reported, not panicked).
    Diverged,
}

/// Result of [`GaitSession::run`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// How it ended.
    pub end: RunEnd,
    /// Complete cycles run in this call.
    pub cycles: u32,
    /// Ticks run in this call.
    pub ticks: u64,
    /// First supervisor fault (None if none).
    pub fault: FaultCode,
}

/// Fused evaluation of hip and knee reference curves (one sin/cos for both).
#[derive(Debug, Clone, Copy, PartialEq)]
struct RefCoeffs {
    a0: Vec2,
    a: [Vec2; MAX_HARMONICS],
    b: [Vec2; MAX_HARMONICS],
    n: usize,
}

impl RefCoeffs {
    fn new(r: &ReferenceGait) -> Self {
        let mut c = RefCoeffs { a0: Vec2::new(r.hip().a0(), r.knee().a0()), a: [Vec2::zeros(); MAX_HARMONICS], b: [Vec2::zeros(); MAX_HARMONICS], n: 0 };
        for (k, (a, b)) in r.hip().cos_coefficients().iter().zip(r.hip().sin_coefficients()).enumerate() {
            c.a[k].x = *a;
            c.b[k].x = *b;
        }
        for (k, (a, b)) in r.knee().cos_coefficients().iter().zip(r.knee().sin_coefficients()).enumerate() {
            c.a[k].y = *a;
            c.b[k].y = *b;
        }
        c.n = r.hip().n_harmonics().max(r.knee().n_harmonics());
        c
    }

    /// `(q_ref, q̇_ref)` at data phase `u` with `du/dt = rate`.
    #[inline]
    fn eval(&self, u: f64, rate: f64) -> (Vec2, Vec2) {
        const TAU: f64 = 2.0 * core::f64::consts::PI;
        let (s1, c1) = crate::math::sincos(TAU * u);
        let (mut s, mut c) = (s1, c1);
        let mut f = self.a0;
        let mut d = Vec2::zeros();
        for k in 0..self.n {
            let w = TAU * (k + 1) as f64;
            let (a, b) = (self.a[k], self.b[k]);
            f += a * c + b * s;
            d += (b * c - a * s) * w;
            let c_next = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = c_next;
        }
        (f, d * rate)
    }
}

/// The plant's rigid-body terms and treadmill contact evaluated from one trigonometry
/// ([`LegTrig`]: one two-angle `sin_cos2`) per state. Same formulas as [`crate::gait::leg`]
/// (module docs) and [`crate::gait::contact`]; the constants are precomputed and the body-weight support is folded
/// into the gravity coefficients (`G_eff = G_plant − β G_human` is linear in the mass
/// distribution). Checked against `leg::forward_dynamics` + `treadmill_contact` in the tests.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FusedPlant {
    l1: f64,
    l2: f64,
    heel: Vec2,
    toe: Vec2,
    /// A + B of M11 (constant part), B (= M22), k = m2 L1, c2, d2 of the shank.
    a_plus_b: f64,
    b: f64,
    k: f64,
    c2: f64,
    d2: f64,
    /// gravity coefficients: G1 = g_s1 s1 + g_c1 c1 + g_sp sp + g_cp cp, G2 = −(g_sp sp + g_cp cp)
    g_s1: f64,
    g_c1: f64,
    g_sp: f64,
    g_cp: f64,
    treadmill: Option<TreadmillParams>,
}

/// Result of one plant evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PlantOut {
    qdd: Vec2,
    contact: ContactOutput,
}

impl FusedPlant {
    fn new(plant: &LegParams, human: &LegParams, bws: f64, treadmill: Option<TreadmillParams>) -> Self {
        let gc = |p: &LegParams| {
            let g = p.gravity_m_per_s2;
            let (t, s) = (&p.thigh, &p.shank);
            [
                g * (t.mass_kg * t.com_from_proximal_m + s.mass_kg * p.geometry.thigh_length_m),
                g * t.mass_kg * t.com_perpendicular_m,
                g * s.mass_kg * s.com_from_proximal_m,
                g * s.mass_kg * s.com_perpendicular_m,
            ]
        };
        let (gp, gh) = (gc(plant), gc(human));
        let l1 = plant.geometry.thigh_length_m;
        let a = plant.thigh.inertia_about_proximal_kg_m2() + plant.shank.mass_kg * l1 * l1;
        let b = plant.shank.inertia_about_proximal_kg_m2();
        Self {
            l1,
            l2: plant.geometry.shank_length_m,
            heel: plant.geometry.heel_m,
            toe: plant.geometry.toe_m,
            a_plus_b: a + b,
            b,
            k: plant.shank.mass_kg * l1,
            c2: plant.shank.com_from_proximal_m,
            d2: plant.shank.com_perpendicular_m,
            g_s1: gp[0] - bws * gh[0],
            g_c1: gp[1] - bws * gh[1],
            g_sp: gp[2] - bws * gh[2],
            g_cp: gp[3] - bws * gh[3],
            treadmill,
        }
    }

    /// Contact of one shank-fixed point (local offset `loc`) given the ankle, Jacobian and trig.
    #[inline(always)]
    fn point(t: &TreadmillParams, ankle: &Vec2, j: &Mat2, sp: f64, cp: f64, loc: &Vec2, qd: &Vec2) -> (Vec2, bool, f64, Vec2) {
        let px = cp * loc.x - sp * loc.y;
        let py = sp * loc.x + cp * loc.y;
        let height = ankle.y + py - t.belt_height_m;
        if height >= 0.0 {
            return (Vec2::zeros(), false, height, Vec2::zeros());
        }
        // shank_point_jacobian: J + [[−p_y, p_y], [p_x, −p_x]]
        let jp = Mat2::new(j[(0, 0)] - py, j[(0, 1)] + py, j[(1, 0)] + px, j[(1, 1)] - px);
        let (f, c) = crate::gait::contact::point_contact_force(t, height, &(jp * qd));
        (f, c, height, jp.transpose() * f)
    }

    /// Acceleration and contact at `(q, q̇)` under the held joint torque `tau`.
    #[inline]
    fn eval(&self, q: &Vec2, qd: &Vec2, tau: &Vec2) -> PlantOut {
        self.eval_trig(&LegTrig::new(q), qd, tau)
    }

    /// The Jacobian of the ankle from the pose's trigonometry (same formula as
    /// [`crate::gait::kinematics::jacobian`], bit-identical: the same [`crate::elementary`] values).
    #[inline]
    fn jacobian_trig(&self, tr: &LegTrig) -> Mat2 {
        Mat2::new(self.l1 * tr.c1 + self.l2 * tr.cp, -self.l2 * tr.cp, self.l1 * tr.s1 + self.l2 * tr.sp, -self.l2 * tr.sp)
    }

    /// [`Self::eval`] with the pose's trigonometry already evaluated.
    #[inline]
    fn eval_trig(&self, tr: &LegTrig, qd: &Vec2, tau: &Vec2) -> PlantOut {
        self.eval_trig_j(tr, &self.jacobian_trig(tr), qd, tau)
    }

    /// [`Self::eval_trig`] with the Jacobian `j` = [`Self::jacobian_trig`]`(tr)` given too.
    /// Always inlined: once per tick in the loop (the compiler's own choice varies with the
    /// crate's code-unit partitioning, ≈ 20–60 instructions per tick apart).
    #[inline(always)]
    fn eval_trig_j(&self, tr: &LegTrig, j: &Mat2, qd: &Vec2, tau: &Vec2) -> PlantOut {
        let tr = *tr;
        let contact = match &self.treadmill {
            Some(t) => {
                let j = *j;
                let ankle = ankle_from_jacobian(&j);
                let (hf, hc, hh, ht) = Self::point(t, &ankle, &j, tr.sp, tr.cp, &self.heel, qd);
                let (tf, tc, th, tt) = Self::point(t, &ankle, &j, tr.sp, tr.cp, &self.toe, qd);
                ContactOutput {
                    joint_torque_nm: ht + tt,
                    heel_force_n: hf,
                    toe_force_n: tf,
                    heel_in_contact: hc,
                    toe_in_contact: tc,
                    heel_height_m: hh,
                    toe_height_m: th,
                }
            }
            None => NO_CONTACT,
        };
        let hc = self.k * (self.c2 * tr.c2 + self.d2 * tr.s2);
        let hs = self.k * (self.c2 * tr.s2 - self.d2 * tr.c2);
        let m12 = -(self.b + hc);
        let m = Mat2::new(self.a_plus_b + 2.0 * hc, m12, m12, self.b);
        let w1 = qd.x;
        let wphi = qd.x - qd.y;
        let cor = Vec2::new(hs * (wphi * wphi - w1 * w1), hs * w1 * w1);
        let gsh = self.g_sp * tr.sp + self.g_cp * tr.cp;
        let grav = Vec2::new(self.g_s1 * tr.s1 + self.g_c1 * tr.c1 + gsh, -gsh);
        let r = tau + contact.joint_torque_nm - cor - grav;
        PlantOut { qdd: solve_spd2(&m, &r), contact }
    }
}

const NO_CONTACT: ContactOutput = ContactOutput {
    joint_torque_nm: Vec2::new(0.0, 0.0),
    heel_force_n: Vec2::new(0.0, 0.0),
    toe_force_n: Vec2::new(0.0, 0.0),
    heel_in_contact: false,
    toe_in_contact: false,
    heel_height_m: f64::NAN,
    toe_height_m: f64::NAN,
};

/// The reference at one tick of the device cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RefTick {
    phase: f64,
    in_swing: bool,
    q: Vec2,
    qd: Vec2,
    x: Vec2,
    xd: Vec2,
    /// Swing progress `(φ − sf)/(1 − sf)` in [0.25, 0.75] (mid-swing, for the statistics).
    mid_swing: bool,
    /// Swing window of the controller at this phase (`GaitController::swing_window_of`,
    /// clamped to the window count).
    swing_window: u8,
}

/// Small copy of what the loop needs from the controller's command (avoids moving the whole
/// [`crate::gait::impedance::GaitCommand`] around).
#[derive(Debug, Clone, Copy, PartialEq)]
struct CmdInfo {
    x: Vec2,
    joint_window: u8,
    k_x: [f64; 3],
    k_q: Vec2,
    swing_weight: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct CycleAcc {
    e: [Vec2; MAX_SWING_WINDOWS],
    q: [Vec2; MAX_SWING_WINDOWS],
    kq: [Vec2; MAX_SWING_WINDOWS],
    n: [u32; MAX_SWING_WINDOWS],
    min_toe: f64,
    mid_toe: f64,
    contact_events: u32,
    contact_ticks: u32,
    err_sum: f64,
    err_max: f64,
    swing_ticks: u32,
    joint_sq: Vec2,
    ticks: u32,
    faults_start: u32,
    sat_start: u32,
    was_contact: bool,
}

impl CycleAcc {
    fn new(faults_start: u32, sat_start: u32) -> Self {
        Self {
            e: [Vec2::zeros(); MAX_SWING_WINDOWS],
            q: [Vec2::zeros(); MAX_SWING_WINDOWS],
            kq: [Vec2::zeros(); MAX_SWING_WINDOWS],
            n: [0; MAX_SWING_WINDOWS],
            min_toe: f64::INFINITY,
            mid_toe: f64::INFINITY,
            contact_events: 0,
            contact_ticks: 0,
            err_sum: 0.0,
            err_max: 0.0,
            swing_ticks: 0,
            joint_sq: Vec2::zeros(),
            ticks: 0,
            faults_start,
            sat_start,
            was_contact: false,
        }
    }
}

/// The closed loop. Construct with [`GaitSession::new`], then [`GaitSession::run`] (repeatable:
/// the state, including the AAN adaptation, carries over between runs).
#[derive(Debug, Clone)]
pub struct GaitSession {
    params: GaitSessionParams,
    ticks_per_cycle: u64,
    controller: GaitController,
    supervisor: Supervisor,
    subject: SubjectState,
    #[cfg_attr(feature = "std", allow(dead_code))]
    ref_coeffs: RefCoeffs,
    plant: FusedPlant,
    /// The reference at every tick of one device cycle (std builds; the clock is periodic with an
    /// integer number of ticks per cycle, so the table is exact). no_std builds evaluate the
    /// Fourier series every tick instead.
    #[cfg(feature = "std")]
    ref_table: std::vec::Vec<RefTick>,
    q: Vec2,
    qd: Vec2,
    tick: u64,
    /// `tick % ticks_per_cycle`, kept incrementally.
    tick_in_cycle: u64,
    cycle: u32,
}

impl GaitSession {
    /// Validate the parameters and set up the loop at t = 0 (subject's first step drawn).
    pub fn new(params: GaitSessionParams) -> Result<Self, ParamError> {
        let ticks_per_cycle = params.validate()?;
        let controller = GaitController::new(params.controller_params)?;
        let supervisor = Supervisor::new(params.supervisor)?;
        let r = &params.reference;
        let mut subject = SubjectState::new(&params.subject, r, params.seed);
        subject::start_cycle(&params.subject, &mut subject, r, 0.0);
        let s0 = r.sample(0.0);
        let q = params.initial_q.unwrap_or(s0.q);
        let qd = params.initial_qd.unwrap_or(s0.qd);
        let plant = FusedPlant::new(&params.plant, &params.subject.leg, params.subject.body_weight_support, params.treadmill);
        let ref_coeffs = RefCoeffs::new(r);
        #[cfg(feature = "std")]
        let ref_table = (0..ticks_per_cycle)
            .map(|k| Self::reference_tick(&params, &ref_coeffs, k as f64 * params.dt_s))
            .collect();
        Ok(Self {
            ref_coeffs,
            #[cfg(feature = "std")]
            ref_table,
            plant,
            params,
            ticks_per_cycle, controller, supervisor, subject, q, qd, tick: 0, tick_in_cycle: 0, cycle: 0 })
    }

    /// The validated parameters.
    pub fn params(&self) -> &GaitSessionParams {
        &self.params
    }

    /// Ticks per gait cycle.
    pub fn ticks_per_cycle(&self) -> u64 {
        self.ticks_per_cycle
    }

    /// Current plant state `(q, q̇)`.
    pub fn state(&self) -> (Vec2, Vec2) {
        (self.q, self.qd)
    }

    /// Session time (s).
    pub fn time_s(&self) -> f64 {
        // ticks < 2⁶³: through i64 the conversion is one instruction (five for u64), same value
        self.tick as i64 as f64 * self.params.dt_s
    }

    /// The controller (read access: AAN states, parameters).
    pub fn controller(&self) -> &GaitController {
        &self.controller
    }

    /// The supervisor (read access).
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// Save the adaptation (joint + hybrid AAN) to resume a patient's next session.
    pub fn aan_snapshot(&self) -> GaitControllerSnapshot {
        self.controller.snapshot()
    }

    /// Resume the adaptation from a snapshot (before [`Self::run`]).
    pub fn restore_aan(&mut self, s: &GaitControllerSnapshot) -> Result<(), ParamError> {
        self.controller.restore(s)
    }

    /// The plant's acceleration and treadmill contact at `(q, q̇)` under an external joint torque
    /// `tau` (robot + subject), exactly as the loop integrates it (body-weight support included).
    pub fn plant_acceleration(&self, q: &Vec2, qd: &Vec2, tau: &Vec2) -> (Vec2, ContactOutput) {
        let o = self.plant.eval(q, qd, tau);
        (o.qdd, o.contact)
    }

    /// The subject's torque at `(t, q, q̇)` from its current state (does not advance the
    /// session; the subject's record of the last torque is updated on a copy).
    pub fn subject_torque(&self, t: f64, q: &Vec2, qd: &Vec2) -> (Vec2, subject::SubjectTorques) {
        let mut st = self.subject;
        let tau = subject::torque(&self.params.subject, &mut st, t, q, qd, &self.params.reference);
        (tau, st.last)
    }

    /// Reference `(phase, in_swing, q_ref, q̇_ref)` at time `t` (direct evaluation; tests).
    #[cfg(test)]
    fn reference_at(&self, t: f64) -> (f64, bool, Vec2, Vec2) {
        let r = Self::reference_tick(&self.params, &self.ref_coeffs, t);
        (r.phase, r.in_swing, r.q, r.qd)
    }

    /// The reference and its ankle path at time `t` (direct evaluation).
    #[inline]
    fn reference_tick(params: &GaitSessionParams, coeffs: &RefCoeffs, t: f64) -> RefTick {
        let r = &params.reference;
        let p = r.phase(t);
        let (u, du) = r.data_phase(p);
        let (q, qd) = coeffs.eval(u, du / r.period_s());
        let j = jacobian(&params.plant.geometry, &q);
        // the same expressions as the controller's `swing_window_of` and the loop's statistics
        let csf = params.controller_params.stance_fraction;
        let n_win = params.controller_params.hybrid_aan.n_windows;
        let sw = swing_window((p - csf) / (1.0 - csf), n_win).min(n_win - 1) as u8;
        let sf = r.stance_fraction();
        RefTick { phase: p, in_swing: p >= sf, q, qd, x: ankle_from_jacobian(&j), xd: j * qd, mid_swing: (0.25..=0.75).contains(&((p - sf) / (1.0 - sf))), swing_window: sw }
    }

    /// The reference at the current tick: from the per-tick table (std) or evaluated (no_std).
    #[inline]
    fn reference_now(&self, t: f64) -> RefTick {
        #[cfg(feature = "std")]
        {
            let _ = t;
            self.ref_table[self.tick_in_cycle as usize]
        }
        #[cfg(not(feature = "std"))]
        {
            Self::reference_tick(&self.params, &self.ref_coeffs, t)
        }
    }

    /// Run `n_cycles` gait cycles. Ticks go to `ticks` (every `record_every`-th), cycle
    /// summaries to `cycles`. Allocation-free per tick.
    pub fn run(&mut self, n_cycles: u32, ticks: &mut dyn TickSink, cycles: &mut dyn CycleSink) -> RunSummary {
        let record = ticks.enabled();
        let dt = self.params.dt_s;
        let nsub = self.params.substeps;
        let h = dt / nsub as f64;
        let every = self.params.record_every as u64;
        let mode = self.params.controller;
        let hybrid = matches!(mode, SessionController::HybridAan | SessionController::HybridAanEqual);
        let n_win = self.controller.hybrid.n_windows();
        let sf = self.params.reference.stance_fraction();
        let fault_at = self.params.fault_injection.map(|f| f.at_s);
        // The tick's trigonometry of the true pose is evaluated once (for the plant) and handed
        // to the controller as J(q) and τ_comp, when the controller uses the plant's segment
        // lengths (the default) — the same formulas, so the same bits as its own evaluation.
        let cp = &self.params.controller_params;
        let share_j = cp.geometry.thigh_length_m == self.plant.l1 && cp.geometry.shank_length_m == self.plant.l2;
        let comp = cp.compensation;
        let robot = cp.robot;
        let mut summary = RunSummary { end: RunEnd::Completed, cycles: 0, ticks: 0, fault: FaultCode::None };

        for _ in 0..n_cycles {
            let t_start = self.time_s();
            let mut acc = CycleAcc::new(self.supervisor.state.fault_count, self.supervisor.state.saturation_count);
            let mut stopped = false;
            for _ in 0..self.ticks_per_cycle {
                let t = self.time_s();
                let rt = self.reference_now(t);
                let (phase, in_swing, q_ref, qd_ref, x_ref, xd_ref) = (rt.phase, rt.in_swing, rt.q, rt.qd, rt.x, rt.xd);
                let swing_w = rt.swing_window as usize;
                let (q, qd) = (self.q, self.qd);
                let trig = LegTrig::new(&q);
                let j_true = self.plant.jacobian_trig(&trig);

                // sensors → controller → supervisor
                let mut q_meas = q;
                if let Some(ta) = fault_at {
                    if t >= ta {
                        q_meas.x = f64::NAN;
                    }
                }
                let (tau_robot, cmd, safe_state, fault, saturated) = if mode == SessionController::Off {
                    (Vec2::zeros(), None, false, FaultCode::None, false)
                } else {
                    let mut obs = GaitObservation::new(t, phase, in_swing, q_meas, qd, q_ref, qd_ref);
                    obs.x_ref = Some(x_ref);
                    obs.xd_ref = Some(xd_ref);
                    if share_j && q_meas == q {
                        obs.jacobian = Some(j_true);
                        obs.tau_comp_nm = Some(match (comp, &robot) {
                            (Compensation::Gravity, Some(r)) => gravity_torque_trig(r, &trig),
                            (Compensation::GravityCoriolis, Some(r)) => bias_torque_trig(r, &trig, &qd),
                            _ => Vec2::zeros(),
                        });
                    }
                    let c = self.controller.step(&obs);
                    let safe = self.supervisor.filter(t, &obs, &c);
                    let info = CmdInfo {
                        x: c.x,
                        joint_window: c.joint_window,
                        k_x: [c.k_x[(0, 0)], c.k_x[(0, 1)], c.k_x[(1, 1)]],
                        k_q: c.k_q,
                        swing_weight: c.swing_weight,
                    };
                    (safe.tau_nm, Some(info), safe.safe_state, safe.fault, safe.saturated)
                };

                // subject (true state)
                let tau_subject = subject::torque(&self.params.subject, &mut self.subject, t, &q, &qd, &self.params.reference);

                // plant: semi-implicit Euler with substeps, contact re-evaluated each substep
                let tau_held = tau_robot + tau_subject;
                let out0 = self.plant.eval_trig_j(&trig, &j_true, &qd, &tau_held);
                let contact0 = out0.contact;
                let (mut qs, mut qds) = (q, qd);
                for s in 0..nsub {
                    let qdd = if s == 0 { out0.qdd } else { self.plant.eval(&qs, &qds, &tau_held).qdd };
                    qds += qdd * h;
                    qs += qds * h;
                }

                // statistics (state at t)
                // the true ankle (the controller's is from the measurement, which may be faulty)
                let ankle = match &cmd {
                    Some(c) if q_meas == q => c.x,
                    _ => ankle_from_jacobian(&j_true),
                };
                let e = x_ref - ankle;
                let eq = q_ref - q;
                acc.joint_sq += eq.component_mul(&eq);
                acc.ticks += 1;
                let any_contact = contact0.any_contact();
                // active gains: in the hybrid modes the joint stiffness acts only in stance (and
                // during the bumpless transfer, weighted by 1 − swing weight)
                let (k_x, k_q, swing_weight, jw) = match &cmd {
                    Some(c) => (c.k_x, if hybrid { c.k_q * (1.0 - c.swing_weight) } else { c.k_q }, c.swing_weight, c.joint_window),
                    None => ([0.0; 3], Vec2::zeros(), 0.0, joint_window(phase) as u8),
                };
                if in_swing {
                    let w = swing_w;
                    acc.e[w] += e;
                    acc.q[w] += q;
                    acc.kq[w] += k_q;
                    acc.n[w] += 1;
                    let en = crate::math::sqrt(e.x * e.x + e.y * e.y);
                    acc.err_sum += en;
                    acc.err_max = acc.err_max.max(en);
                    acc.swing_ticks += 1;
                    acc.min_toe = acc.min_toe.min(contact0.toe_height_m);
                    if rt.mid_swing {
                        acc.mid_toe = acc.mid_toe.min(contact0.toe_height_m);
                    }
                    if any_contact {
                        acc.contact_ticks += 1;
                        if !acc.was_contact {
                            acc.contact_events += 1;
                        }
                    }
                }
                acc.was_contact = any_contact;

                if record && self.tick % every == 0 {
                    let rec = TickRecord {
                        t_s: t,
                        cycle: self.cycle,
                        phase,
                        in_swing,
                        swing_window: if in_swing { swing_w as i8 } else { -1 },
                        joint_window: jw,
                        q,
                        qd,
                        q_ref,
                        qd_ref,
                        q_int: self.subject.last.q_int,
                        ankle,
                        ankle_ref: x_ref,
                        tau_robot,
                        tau_subject,
                        tau_spastic: self.subject.last.spastic_nm,
                        tau_contact: contact0.joint_torque_nm,
                        heel_force: contact0.heel_force_n,
                        toe_force: contact0.toe_force_n,
                        toe_clearance_m: contact0.toe_height_m,
                        heel_clearance_m: contact0.heel_height_m,
                        foot_contact: any_contact,
                        k_x,
                        k_q,
                        swing_weight,
                        safe_state,
                        fault_code: fault as u8,
                        saturated,
                    };
                    ticks.record(&rec);
                }

                self.q = qs;
                self.qd = qds;
                self.tick += 1;
                self.tick_in_cycle += 1;
                if self.tick_in_cycle == self.ticks_per_cycle {
                    self.tick_in_cycle = 0;
                }
                summary.ticks += 1;
                // one test for all four: 0·v is 0 for finite v and NaN for ±∞ or NaN
                if (qs * 0.0 + qds * 0.0).sum() != 0.0 {
                    summary.end = RunEnd::Diverged;
                    stopped = true;
                    break;
                }
                if safe_state && self.params.stop_on_fault {
                    summary.end = RunEnd::SafeState;
                    summary.fault = self.supervisor.state.fault;
                    stopped = true;
                    break;
                }
            }

            // event boundary: AAN update, subject's next step, cycle record
            if !stopped && mode != SessionController::Off {
                self.controller.end_cycle();
                // the session owns the cycle boundary: make the controller's own phase-wrap
                // detection skip the next tick, so the update runs exactly once per cycle
                self.controller.state.last_phase = f64::NAN;
            }
            let rec = self.cycle_record(t_start, !stopped, hybrid, n_win, sf, &acc);
            cycles.record_cycle(&rec);
            if stopped {
                break;
            }
            summary.cycles += 1;
            self.cycle += 1;
            let t0 = self.time_s();
            subject::start_cycle(&self.params.subject, &mut self.subject, &self.params.reference, t0);
        }
        if summary.fault == FaultCode::None {
            summary.fault = self.supervisor.state.fault;
        }
        summary
    }

    fn cycle_record(&self, t_start: f64, complete: bool, hybrid: bool, n_win: usize, sf: f64, acc: &CycleAcc) -> CycleRecord {
        let c = &self.controller;
        let empty = CycleWindow { k_bar: [1.0, 0.0, 1.0], k_x: [0.0; 3], f: 0.0, e_mean: Vec2::zeros(), q_mean: Vec2::zeros(), k_q_mean: Vec2::zeros(), samples: 0 };
        let mut windows = [empty; MAX_SWING_WINDOWS];
        let mut lam = 0.0;
        for (w, win) in windows.iter_mut().enumerate().take(n_win) {
            let kb = c.hybrid.state.k_bar[w];
            let kx = c.hybrid.state.k_x[w];
            let n = acc.n[w].max(1) as f64;
            *win = CycleWindow {
                k_bar: [kb[(0, 0)], 0.5 * (kb[(0, 1)] + kb[(1, 0)]), kb[(1, 1)]],
                k_x: [kx[(0, 0)], 0.5 * (kx[(0, 1)] + kx[(1, 0)]), kx[(1, 1)]],
                f: if hybrid { c.hybrid.state.last[w].f } else { 0.0 },
                e_mean: acc.e[w] / n,
                q_mean: acc.q[w] / n,
                k_q_mean: acc.kq[w] / n,
                samples: acc.n[w],
            };
            lam += sym_eig2(&kb).0;
        }
        let mut joint_windows = [CycleJointWindow { k: Vec2::zeros(), b: Vec2::zeros(), f_k: Vec2::zeros() }; JOINT_WINDOWS];
        let (mut jsum, mut jn) = (0.0, 0);
        for (w, jw) in joint_windows.iter_mut().enumerate() {
            let s = &c.joint.state;
            *jw = CycleJointWindow { k: s.k[w], b: s.b[w], f_k: s.last_f_k[w] };
            if (w as f64 + 0.5) / JOINT_WINDOWS as f64 >= sf {
                jsum += 0.5 * (s.k[w].x + s.k[w].y);
                jn += 1;
            }
        }
        let stiffness = match self.params.controller {
            SessionController::Off => f64::NAN,
            SessionController::JointAan => jsum / jn.max(1) as f64,
            _ => lam / n_win as f64,
        };
        let nt = acc.ticks.max(1) as f64;
        let d = &self.subject.draw;
        CycleRecord {
            cycle: self.cycle,
            aan_step: if hybrid { c.hybrid.state.step } else { c.joint.state.step },
            t_start_s: t_start,
            complete,
            stiffness,
            n_windows: n_win as u8,
            windows,
            joint_windows,
            min_toe_clearance_m: if self.params.treadmill.is_some() && acc.swing_ticks > 0 { acc.min_toe } else { f64::NAN },
            mid_swing_clearance_m: if self.params.treadmill.is_some() && acc.mid_toe.is_finite() { acc.mid_toe } else { f64::NAN },
            swing_contact_events: acc.contact_events,
            swing_contact_ticks: acc.contact_ticks,
            mean_ankle_error_m: acc.err_sum / acc.swing_ticks.max(1) as f64,
            max_ankle_error_m: acc.err_max,
            rms_joint_error_rad: Vec2::new(crate::math::sqrt(acc.joint_sq.x / nt), crate::math::sqrt(acc.joint_sq.y / nt)),
            faults: self.supervisor.state.fault_count - acc.faults_start,
            saturations: self.supervisor.state.saturation_count - acc.sat_start,
            safe_state: self.supervisor.state.latched,
            guard_clips: c.hybrid.state.guard_clips,
            subject_clearance_offset_m: d.clearance_offset_m,
            subject_step_scale: d.step_scale,
            subject_phase_lag_s: d.phase_lag_s,
        }
    }
}

#[cfg(feature = "std")]
pub use columns::*;

#[cfg(feature = "std")]
mod columns {
    //! Columnar recorders (std only): one `Vec<f64>` per column, for bindings and analysis.
    use super::*;
    use std::vec::Vec;

    /// Names of the tick columns, in the order of [`TickColumns::columns`].
    pub const TICK_COLUMNS: [&str; 49] = [
        "t_s", "cycle", "phase", "in_swing", "swing_window", "joint_window",
        "hip_rad", "knee_rad", "hip_vel_rad_s", "knee_vel_rad_s",
        "hip_ref_rad", "knee_ref_rad", "hip_ref_vel_rad_s", "knee_ref_vel_rad_s",
        "hip_int_rad", "knee_int_rad",
        "ankle_x_m", "ankle_y_m", "ankle_ref_x_m", "ankle_ref_y_m",
        "tau_robot_hip_nm", "tau_robot_knee_nm", "tau_subject_hip_nm", "tau_subject_knee_nm",
        "tau_spastic_knee_nm", "tau_contact_hip_nm", "tau_contact_knee_nm",
        "heel_fx_n", "heel_fy_n", "toe_fx_n", "toe_fy_n",
        "toe_clearance_m", "heel_clearance_m", "foot_contact",
        "kx_xx_n_per_m", "kx_xy_n_per_m", "kx_yy_n_per_m",
        "kq_hip_nm_per_rad", "kq_knee_nm_per_rad", "swing_weight",
        "safe_state", "fault_code", "saturated",
        "ankle_err_x_m", "ankle_err_y_m", "hip_err_rad", "knee_err_rad",
        "tau_total_hip_nm", "tau_total_knee_nm",
    ];

    /// Tick sink that stores every column as `f64` (booleans as 0/1).
    #[derive(Debug, Clone, Default)]
    pub struct TickColumns {
        /// Column data, same order as [`TICK_COLUMNS`].
        pub columns: Vec<Vec<f64>>,
    }

    impl TickColumns {
        /// Empty recorder with room for `capacity` rows.
        pub fn with_capacity(capacity: usize) -> Self {
            Self { columns: (0..TICK_COLUMNS.len()).map(|_| Vec::with_capacity(capacity)).collect() }
        }

        /// Number of rows.
        pub fn len(&self) -> usize {
            self.columns.first().map_or(0, |c| c.len())
        }

        /// True when empty.
        pub fn is_empty(&self) -> bool {
            self.len() == 0
        }
    }

    impl TickSink for TickColumns {
        fn record(&mut self, r: &TickRecord) {
            if self.columns.is_empty() {
                self.columns = (0..TICK_COLUMNS.len()).map(|_| Vec::new()).collect();
            }
            let b = |v: bool| if v { 1.0 } else { 0.0 };
            let e = r.ankle_ref - r.ankle;
            let eq = r.q_ref - r.q;
            let vals: [f64; 49] = [
                r.t_s, r.cycle as f64, r.phase, b(r.in_swing), r.swing_window as f64, r.joint_window as f64,
                r.q.x, r.q.y, r.qd.x, r.qd.y,
                r.q_ref.x, r.q_ref.y, r.qd_ref.x, r.qd_ref.y,
                r.q_int.x, r.q_int.y,
                r.ankle.x, r.ankle.y, r.ankle_ref.x, r.ankle_ref.y,
                r.tau_robot.x, r.tau_robot.y, r.tau_subject.x, r.tau_subject.y,
                r.tau_spastic.y, r.tau_contact.x, r.tau_contact.y,
                r.heel_force.x, r.heel_force.y, r.toe_force.x, r.toe_force.y,
                r.toe_clearance_m, r.heel_clearance_m, b(r.foot_contact),
                r.k_x[0], r.k_x[1], r.k_x[2],
                r.k_q.x, r.k_q.y, r.swing_weight,
                b(r.safe_state), r.fault_code as f64, b(r.saturated),
                e.x, e.y, eq.x, eq.y,
                r.tau_robot.x + r.tau_subject.x + r.tau_contact.x, r.tau_robot.y + r.tau_subject.y + r.tau_contact.y,
            ];
            for (c, v) in self.columns.iter_mut().zip(vals) {
                c.push(v);
            }
        }
    }

    /// Cycle sink that keeps the records.
    #[derive(Debug, Clone, Default)]
    pub struct CycleList {
        /// Records in order.
        pub cycles: Vec<CycleRecord>,
    }

    impl CycleSink for CycleList {
        fn record_cycle(&mut self, c: &CycleRecord) {
            self.cycles.push(*c);
        }
    }

    /// Names of the per-cycle columns of [`cycle_table`].
    pub const CYCLE_COLUMNS: [&str; 21] = [
        "cycle", "aan_step", "t_start_s", "complete", "stiffness",
        "min_toe_clearance_m", "mid_swing_clearance_m", "swing_contact_events", "swing_contact_ticks",
        "mean_ankle_error_m", "max_ankle_error_m", "rms_hip_error_rad", "rms_knee_error_rad",
        "faults", "saturations", "safe_state", "guard_clips",
        "subject_clearance_offset_m", "subject_step_scale", "subject_phase_lag_s", "n_windows",
    ];

    /// Names of the per-swing-window columns of [`window_table`] (one row per cycle and window).
    pub const WINDOW_COLUMNS: [&str; 16] = [
        "cycle", "window", "k_bar_xx", "k_bar_xy", "k_bar_yy",
        "kx_xx_n_per_m", "kx_xy_n_per_m", "kx_yy_n_per_m", "f", "e_x_m", "e_y_m",
        "hip_mean_rad", "knee_mean_rad", "kq_hip_mean_nm_per_rad", "kq_knee_mean_nm_per_rad", "samples",
    ];

    /// Names of the per-joint-window columns of [`joint_window_table`] (30 rows per cycle).
    pub const JOINT_WINDOW_COLUMNS: [&str; 8] = ["cycle", "window", "k_hip", "k_knee", "b_hip", "b_knee", "f_hip", "f_knee"];

    fn table<const N: usize>(rows: impl Iterator<Item = [f64; N]>) -> Vec<Vec<f64>> {
        let mut cols: Vec<Vec<f64>> = (0..N).map(|_| Vec::new()).collect();
        for r in rows {
            for (c, v) in cols.iter_mut().zip(r) {
                c.push(v);
            }
        }
        cols
    }

    /// Per-cycle table, columns [`CYCLE_COLUMNS`] (booleans as 0/1).
    pub fn cycle_table(cycles: &[CycleRecord]) -> Vec<Vec<f64>> {
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        table(cycles.iter().map(|c| {
            [
                c.cycle as f64, c.aan_step as f64, c.t_start_s, b(c.complete), c.stiffness,
                c.min_toe_clearance_m, c.mid_swing_clearance_m, c.swing_contact_events as f64, c.swing_contact_ticks as f64,
                c.mean_ankle_error_m, c.max_ankle_error_m, c.rms_joint_error_rad.x, c.rms_joint_error_rad.y,
                c.faults as f64, c.saturations as f64, b(c.safe_state), c.guard_clips as f64,
                c.subject_clearance_offset_m, c.subject_step_scale, c.subject_phase_lag_s, c.n_windows as f64,
            ]
        }))
    }

    /// Per-window table, columns [`WINDOW_COLUMNS`].
    pub fn window_table(cycles: &[CycleRecord]) -> Vec<Vec<f64>> {
        table(cycles.iter().flat_map(|c| {
            (0..c.n_windows as usize).map(move |w| {
                let x = &c.windows[w];
                [
                    c.cycle as f64, w as f64, x.k_bar[0], x.k_bar[1], x.k_bar[2], x.k_x[0], x.k_x[1], x.k_x[2], x.f,
                    x.e_mean.x, x.e_mean.y, x.q_mean.x, x.q_mean.y, x.k_q_mean.x, x.k_q_mean.y, x.samples as f64,
                ]
            })
        }))
    }

    /// Per-joint-window table, columns [`JOINT_WINDOW_COLUMNS`].
    pub fn joint_window_table(cycles: &[CycleRecord]) -> Vec<Vec<f64>> {
        table(cycles.iter().flat_map(|c| {
            (0..JOINT_WINDOWS).map(move |w| {
                let x = &c.joint_windows[w];
                [c.cycle as f64, w as f64, x.k.x, x.k.y, x.b.x, x.b.y, x.f_k.x, x.f_k.y]
            })
        }))
    }

    /// Output of one session of a cohort run.
    #[derive(Debug, Clone)]
    pub struct SessionOutput {
        /// Recorded ticks (empty when not recorded).
        pub ticks: TickColumns,
        /// Cycle records.
        pub cycles: CycleList,
        /// How the run ended.
        pub summary: RunSummary,
        /// AAN state at the start.
        pub aan_initial: GaitControllerSnapshot,
        /// AAN state at the end.
        pub aan_final: GaitControllerSnapshot,
    }

    /// One job of a cohort: params, cycles to run, optional AAN state to resume from.
    #[derive(Debug, Clone, Copy)]
    pub struct SessionJob {
        /// Session parameters.
        pub params: GaitSessionParams,
        /// Cycles to run.
        pub n_cycles: u32,
        /// Record ticks.
        pub record_ticks: bool,
        /// Resume the AAN from this snapshot.
        pub initial_aan: Option<GaitControllerSnapshot>,
    }

    /// Run one job to completion.
    pub fn run_job(job: &SessionJob) -> Result<SessionOutput, ParamError> {
        let mut s = GaitSession::new(job.params)?;
        if let Some(a) = &job.initial_aan {
            s.restore_aan(a)?;
        }
        let aan_initial = s.aan_snapshot();
        let rows = if job.record_ticks {
            (job.n_cycles as u64 * s.ticks_per_cycle() / job.params.record_every as u64 + 1) as usize
        } else {
            0
        };
        let mut ticks = TickColumns::with_capacity(rows);
        let mut cycles = CycleList::default();
        let summary = if job.record_ticks {
            s.run(job.n_cycles, &mut ticks, &mut cycles)
        } else {
            s.run(job.n_cycles, &mut NullSink, &mut cycles)
        };
        Ok(SessionOutput { ticks, cycles, summary, aan_initial, aan_final: s.aan_snapshot() })
    }

    /// Run many sessions in parallel over `threads` worker threads (0 = all cores), results in
    /// job order. Each job is independent and deterministic, so the result does not depend on
    /// the thread count.
    pub fn run_cohort(jobs: &[SessionJob], threads: usize) -> Vec<Result<SessionOutput, ParamError>> {
        let n = if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
        let n = n.clamp(1, jobs.len().max(1));
        if n == 1 {
            // one worker: the calling thread (no thread start-up, ≈ 0.1 ms per call)
            return jobs.iter().map(run_job).collect();
        }
        let next = std::sync::atomic::AtomicUsize::new(0);
        let mut slots: Vec<Option<Result<SessionOutput, ParamError>>> = (0..jobs.len()).map(|_| None).collect();
        let results = std::sync::Mutex::new(&mut slots);
        std::thread::scope(|sc| {
            for _ in 0..n {
                sc.spawn(|| loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= jobs.len() {
                        break;
                    }
                    let out = run_job(&jobs[i]);
                    results.lock().expect("no panics while holding the lock")[i] = Some(out);
                });
            }
        });
        slots.into_iter().map(|o| o.expect("every job ran")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::contact::treadmill_contact;
    use crate::gait::leg::{mechanical_energy, AnthropometryInput};

    fn legs() -> (LegParams, LegParams) {
        let human = LegParams::from_anthropometry(&AnthropometryInput::new(75.0, 1.78)).unwrap();
        let mut a = AnthropometryInput::new(75.0, 1.78);
        a.orthosis_thigh_mass_kg = 3.0;
        a.orthosis_shank_mass_kg = 2.0;
        (LegParams::from_anthropometry(&a).unwrap(), human)
    }

    #[test]
    fn shared_trigonometry_gives_the_controllers_own_bits() {
        // The loop hands the controller J(q) and τ_comp from the tick's one trigonometry; the
        // controller's own evaluation (kinematics::jacobian, leg::bias_torque) is the second
        // method: the commands must agree bit for bit.
        let (_, human) = legs();
        let p = params(SubjectParams::able_bodied(human, 75.0).unwrap(), SessionController::HybridAan, 3);
        let s = GaitSession::new(p).unwrap();
        let cp = p.controller_params;
        let robot = cp.robot.unwrap();
        assert_eq!(cp.compensation, Compensation::GravityCoriolis);
        let mut rng = crate::rng::Rng::new(11);
        let (mut a, mut b) = (GaitController::new(cp).unwrap(), GaitController::new(cp).unwrap());
        for i in 0..2000 {
            let q = Vec2::new(rng.uniform_in(-0.6, 0.8), rng.uniform_in(-0.05, 1.3));
            let qd = Vec2::new(rng.uniform_in(-4.0, 4.0), rng.uniform_in(-8.0, 8.0));
            let tr = LegTrig::new(&q);
            let j = s.plant.jacobian_trig(&tr);
            assert_eq!(j, jacobian(&cp.geometry, &q));
            let t = i as f64 * 1e-3;
            let ph = (t / 1.1).fract();
            let mut o = GaitObservation::new(t, ph, ph >= 0.6, q, qd, q + Vec2::new(0.02, -0.03), qd * 0.9);
            let plain = a.step(&o);
            o.jacobian = Some(j);
            o.tau_comp_nm = Some(bias_torque_trig(&robot, &tr, &qd));
            let shared = b.step(&o);
            assert_eq!(plain, shared, "tick {i}");
        }
    }

    fn params(subject: SubjectParams, ctrl: SessionController, seed: u64) -> GaitSessionParams {
        let (plant, _) = legs();
        let r = ReferenceGait::schwartz2008_free(1.1, 0.6).unwrap();
        GaitSessionParams::new(plant, subject, r, ctrl, seed).unwrap()
    }

    #[test]
    fn fused_reference_matches_reference_module() {
        let p = params(SubjectParams::able_bodied(legs().1, 75.0).unwrap(), SessionController::HybridAan, 1);
        let s = GaitSession::new(p).unwrap();
        for i in 0..300 {
            let t = i as f64 * 0.0137;
            let (ph, sw, q, qd) = s.reference_at(t);
            let r = p.reference.sample(t);
            assert!((q - r.q).norm() < 1e-12 && (qd - r.qd).norm() < 1e-10);
            assert_eq!(ph, r.phase);
            assert_eq!(sw, r.in_swing);
        }
    }

    #[test]
    fn fused_plant_matches_leg_and_contact_modules() {
        use crate::gait::contact::BodyWeightSupport;
        use crate::gait::leg::{forward_dynamics, gravity_torque};
        use crate::rng::Rng;
        let (plant, human) = legs();
        let r = ReferenceGait::schwartz2008_free(1.1, 0.6).unwrap();
        // belt 8 cm above the reference's lowest point so that random poses often touch it
        let t = TreadmillParams::with_belt_height(reference_belt_height(&plant.geometry, &r) + 0.08).unwrap();
        let bws = BodyWeightSupport::new(0.7).unwrap();
        let f = FusedPlant::new(&plant, &human, bws.fraction, Some(t));
        let mut rng = Rng::new(11);
        let mut n_contact = 0;
        for _ in 0..2000 {
            let q = Vec2::new(rng.uniform_in(-0.5, 0.8), rng.uniform_in(0.0, 1.2));
            let qd = Vec2::new(rng.uniform_in(-4.0, 4.0), rng.uniform_in(-6.0, 6.0));
            let tau = Vec2::new(rng.uniform_in(-50.0, 50.0), rng.uniform_in(-50.0, 50.0));
            let c = treadmill_contact(&t, &plant.geometry, &q, &qd);
            let want = forward_dynamics(&plant, &q, &qd, &(tau + c.joint_torque_nm + bws.support_torque(&human, &q)));
            let got = f.eval(&q, &qd, &tau);
            assert!((got.qdd - want).norm() < 1e-9 * (1.0 + want.norm()), "{} vs {}", got.qdd, want);
            assert!((got.contact.joint_torque_nm - c.joint_torque_nm).norm() < 1e-9 * (1.0 + c.joint_torque_nm.norm()));
            assert!((got.contact.toe_height_m - c.toe_height_m).abs() < 1e-12 && (got.contact.heel_height_m - c.heel_height_m).abs() < 1e-12);
            assert_eq!(got.contact.any_contact(), c.any_contact());
            n_contact += c.any_contact() as u32;
            // BWS scales only the human part of gravity
            let g_eff = gravity_torque(&plant, &q) - gravity_torque(&human, &q) * 0.7;
            let f0 = FusedPlant::new(&plant, &human, 0.7, None).eval(&q, &Vec2::zeros(), &Vec2::zeros()).qdd;
            assert!((f0 - forward_dynamics(&plant, &q, &Vec2::zeros(), &(gravity_torque(&plant, &q) - g_eff))).norm() < 1e-9 * (1.0 + f0.norm()));
        }
        assert!(n_contact > 100, "contact sampled {n_contact}");
    }

    #[test]
    fn orthosis_params_add_back_to_the_plant() {
        let (plant, human) = legs();
        let o = orthosis_params(&plant, &human).unwrap();
        assert!((o.thigh.mass_kg - 3.0).abs() < 1e-9 && (o.shank.mass_kg - 2.0).abs() < 1e-9);
        // uniform rods: CoM at mid-segment, inertia m L²/12
        assert!((o.shank.com_from_proximal_m - 0.5 * plant.geometry.shank_length_m).abs() < 1e-9);
        let l = plant.geometry.thigh_length_m;
        assert!((o.thigh.inertia_about_com_kg_m2 - 3.0 * l * l / 12.0).abs() < 1e-9);
        // gravity is linear in the mass distribution: G_plant = G_human + G_orthosis
        let q = Vec2::new(0.4, 0.7);
        use crate::gait::leg::gravity_torque;
        let d = gravity_torque(&plant, &q) - gravity_torque(&human, &q) - gravity_torque(&o, &q);
        assert!(d.norm() < 1e-9);
        assert!(orthosis_params(&human, &human).is_none());
    }

    #[test]
    fn integrator_keeps_energy_bounded_without_drift() {
        // Robot off, passive zero-damping subject, no contact, no BWS: the plant is a conservative
        // double pendulum; symplectic Euler keeps the energy error bounded and O(h).
        let (_, human) = legs();
        let mut subj = SubjectParams::new(human, 75.0).unwrap();
        subj.motor_ability = 0.0;
        subj.passive_damping_nm_s_per_rad = Vec2::zeros();
        let run = |substeps: u32| {
            let mut p = params(subj, SessionController::Off, 1);
            p.treadmill = None;
            p.substeps = substeps;
            p.initial_q = Some(Vec2::new(0.8, 0.4));
            p.initial_qd = Some(Vec2::new(0.0, 0.0));
            let mut s = GaitSession::new(p).unwrap();
            let e0 = mechanical_energy(&p.plant, &s.q, &s.qd);
            let mut max_err: f64 = 0.0;
            let mut first_half: f64 = 0.0;
            for c in 0..4 {
                s.run(1, &mut NullSink, &mut NullSink);
                let (q, qd) = s.state();
                let e = (mechanical_energy(&p.plant, &q, &qd) - e0).abs();
                max_err = max_err.max(e);
                if c < 2 {
                    first_half = first_half.max(e);
                }
            }
            let scale = p.plant.total_mass_kg() * p.plant.gravity_m_per_s2 * 0.9;
            (max_err / scale, first_half / scale)
        };
        let (e1, _) = run(1);
        let (e4, _) = run(4);
        assert!(e1 < 1e-2, "relative energy error {e1}");
        assert!(e4 < e1 / 2.0, "error shrinks with h: {e1} → {e4}");
    }

    #[test]
    fn session_is_deterministic_and_seed_dependent() {
        let subj = SubjectParams::able_bodied(legs().1, 75.0).unwrap();
        let run = |seed: u64| {
            let mut s = GaitSession::new(params(subj, SessionController::HybridAan, seed)).unwrap();
            let mut cl = CycleList::default();
            let mut tc = TickColumns::default();
            s.run(3, &mut tc, &mut cl);
            (tc.columns, cl.cycles)
        };
        let a = run(3);
        let b = run(3);
        let c = run(4);
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn hybrid_aan_lowers_stiffness_for_able_and_stays_higher_for_sci() {
        let (_, human) = legs();
        let mut last = [0.0; 2];
        for (i, subj) in [SubjectParams::able_bodied(human, 75.0).unwrap(), SubjectParams::sci_motor_complete(human, 75.0).unwrap()].iter().enumerate() {
            let mut s = GaitSession::new(params(*subj, SessionController::HybridAan, 7)).unwrap();
            let mut cl = CycleList::default();
            let r = s.run(20, &mut NullSink, &mut cl);
            assert_eq!(r.end, RunEnd::Completed, "subject {i}: {r:?}");
            last[i] = cl.cycles.last().unwrap().stiffness;
        }
        assert!(last[0] < 0.5, "able-bodied stiffness {}", last[0]);
        assert!(last[1] > last[0] + 0.1, "SCI {} vs able {}", last[1], last[0]);
    }
}

