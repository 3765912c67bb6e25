//! The closed gait-training loop: the simulated gait trainer ([`SimulatedGaitTrainer`]: leg +
//! orthosis, treadmill, body-weight support, virtual subject) driven through the device seam
//! ([`crate::device`]) by the controller with AAN and the safety supervisor, with the recorder,
//! all stepped together at the control rate (design.md 2, 3.2–3.5).
//!
//! # One tick (time `t_k = k·dt`): named stages
//! 1. **sense**: [`Device::read`] → the sensors' time, joint angles and velocities
//!    ([`GaitSensors`]; the true state, or an injected fault);
//! 2. **reference**: `q_ref, q̇_ref` from the device clock (the trainer runs a fixed cycle), and
//!    the reference ankle path `x_ref = x(q_ref)`, `ẋ_ref = J(q_ref) q̇_ref`;
//! 3. **control**: sensors + reference → [`GaitObservation`] → [`GaitController::step`] →
//!    [`Supervisor::filter`] → robot torque `τ_robot`. The controller sees only the observation;
//! 4. **actuate**: [`Device::write`] (`τ_robot` held over the tick);
//! 5. **advance**: [`SimulatedDevice::advance`]: the subject's torque and the plant's
//!    semi-implicit Euler step with substeps (equation of motion: [`crate::gait::device`]);
//! 6. **record**: the swing statistics and (decimated) the [`TickRecord`], from the reference,
//!    the control output and what the device held over the step
//!    ([`SimulatedGaitTrainer::last_step`]: subject torque, contact forces, clearance — signals a
//!    real device would not report, so they never reach the controller).
//!
//! At the end of each cycle (every `period_s / dt` ticks), the event boundary: the AAN updates
//! ([`GaitController::cycle_boundary`]), the cycle record ([`CycleRecord`] to the cycle sink) and
//! the subject's next step.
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
//! # Cost
//! The reference of every tick of the (periodic) device cycle is tabulated at construction by
//! its one evaluator ([`ReferenceGait::sample`]); the subject tabulates its intended path once
//! per step ([`subject::start_cycle`]). Nothing is allocated in [`GaitSession::run`]
//! (tests/session_no_alloc.rs counts).
use crate::device::{Device, SimulatedDevice};
use crate::error::{in_range, positive, ParamError};
use crate::gait::contact::{ContactOutput, TreadmillParams};
use crate::gait::device::{GaitSensors, GaitTorqueCommand, PlantStep, SimulatedGaitTrainer};
use crate::gait::hybrid_aan::{swing_window, MAX_SWING_WINDOWS};
use crate::gait::impedance::{Compensation, ControlMode, GaitController, GaitControllerParams, GaitControllerSnapshot, GaitObservation};
use crate::gait::joint_aan::{joint_window, JOINT_WINDOWS};
use crate::gait::kinematics::{ankle_position, jacobian, shank_point, LegGeometry, LegPose};
use crate::gait::leg::{LegParams, SegmentParams};
use crate::gait::reference::ReferenceGait;
use crate::gait::subject::{self, SubjectParams};
use crate::math::{all_finite2, sym_eig2, Mat2, Vec2};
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
        let pose = LegPose::new(&reference.sample_phase(p).q);
        let h = shank_point(g, &pose, &g.heel_m).y.min(shank_point(g, &pose, &g.toe_m).y);
        lowest = lowest.min(h);
    }
    lowest
}

/// Belt speed (m/s) that matches the reference: mean backward ankle speed over stance.
pub fn reference_belt_speed(g: &LegGeometry, reference: &ReferenceGait) -> f64 {
    let sf = reference.stance_fraction();
    let x0 = ankle_position(g, &reference.sample_phase(0.0).q).x;
    let x1 = ankle_position(g, &reference.sample_phase(sf).q).x;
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

/// The reference at one tick of the device cycle: the reference stage's output.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RefTick {
    phase: f64,
    in_swing: bool,
    q: Vec2,
    qd: Vec2,
    /// Reference ankle path `x(q_ref)`, `J(q_ref) q̇_ref`.
    x: Vec2,
    xd: Vec2,
    /// Swing progress `(φ − sf)/(1 − sf)` in [0.25, 0.75] (mid-swing, for the statistics).
    mid_swing: bool,
    /// Swing window of the controller at this phase (`GaitController::swing_window_of`,
    /// clamped to the window count).
    swing_window: u8,
}

impl RefTick {
    /// The reference and its ankle path at device time `t`: [`ReferenceGait::sample`] (the one
    /// evaluator of the Fourier reference) and the kinematics of the reference pose.
    fn at(params: &GaitSessionParams, t: f64) -> Self {
        let r = params.reference.sample(t);
        let g = &params.plant.geometry;
        let pose = LegPose::new(&r.q);
        let j = jacobian(g, &pose);
        // the same expressions as the controller's `swing_window_of` and the loop's statistics
        let csf = params.controller_params.stance_fraction;
        let n_win = params.controller_params.hybrid_aan.n_windows;
        let p = r.phase;
        let sw = swing_window((p - csf) / (1.0 - csf), n_win).min(n_win - 1) as u8;
        let sf = params.reference.stance_fraction();
        RefTick {
            phase: p,
            in_swing: r.in_swing,
            q: r.q,
            qd: r.qd,
            x: ankle_position(g, &pose),
            xd: j * r.qd,
            mid_swing: (0.25..=0.75).contains(&((p - sf) / (1.0 - sf))),
            swing_window: sw,
        }
    }
}

/// What the control stage produced this tick: the torque sent to the device and what the
/// recording needs of the controller's command and the supervisor's decision.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ControlOutput {
    /// Joint torque after the supervisor (N·m).
    tau_nm: Vec2,
    /// `None` when the robot is off.
    cmd: Option<CmdInfo>,
    safe_state: bool,
    fault: FaultCode,
    saturated: bool,
}

/// Small copy of what the loop records of the controller's command.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CmdInfo {
    /// Ankle position from the measured joints.
    x: Vec2,
    joint_window: u8,
    k_x: [f64; 3],
    k_q: Vec2,
    swing_weight: f64,
}

/// Per-cycle sums of the statistics stage.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CycleAcc {
    t_start_s: f64,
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
    fn new(t_start_s: f64, faults_start: u32, sat_start: u32) -> Self {
        Self {
            t_start_s,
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

/// The active gains of a tick for the records: `(k_x, k_q, swing_weight, joint_window)`. In the
/// hybrid modes the joint stiffness acts only in stance (and during the bumpless transfer,
/// weighted by 1 − swing weight).
fn active_gains(cmd: &Option<CmdInfo>, hybrid: bool, phase: f64) -> ([f64; 3], Vec2, f64, u8) {
    match cmd {
        Some(c) => (c.k_x, if hybrid { c.k_q * (1.0 - c.swing_weight) } else { c.k_q }, c.swing_weight, c.joint_window),
        None => ([0.0; 3], Vec2::zeros(), 0.0, joint_window(phase) as u8),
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
    device: SimulatedGaitTrainer,
    /// The reference at every tick of one device cycle (std builds), built at construction by
    /// [`RefTick::at`], i.e. by the reference's one evaluator: the clock is periodic with an
    /// integer number of ticks per cycle, so the table is exact. no_std builds evaluate
    /// [`RefTick::at`] every tick instead.
    #[cfg(feature = "std")]
    ref_table: std::vec::Vec<RefTick>,
    /// Ticks run (for the recording's decimation).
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
        let device = SimulatedGaitTrainer::new(&params);
        Ok(Self {
            #[cfg(feature = "std")]
            ref_table: (0..ticks_per_cycle).map(|k| RefTick::at(&params, k as f64 * params.dt_s)).collect(),
            params,
            ticks_per_cycle,
            controller,
            supervisor,
            device,
            tick: 0,
            tick_in_cycle: 0,
            cycle: 0,
        })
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
        self.device.state()
    }

    /// Session time (s): the device clock.
    pub fn time_s(&self) -> f64 {
        self.device.time_s()
    }

    /// The controller (read access: AAN states, parameters).
    pub fn controller(&self) -> &GaitController {
        &self.controller
    }

    /// The supervisor (read access).
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The simulated device (read access: true state, last step, subject).
    pub fn device(&self) -> &SimulatedGaitTrainer {
        &self.device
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
    /// `tau` (robot + subject), exactly as the device integrates it (body-weight support included).
    pub fn plant_acceleration(&self, q: &Vec2, qd: &Vec2, tau: &Vec2) -> (Vec2, ContactOutput) {
        self.device.acceleration(q, qd, tau)
    }

    /// The subject's torque at `(t, q, q̇)` from its current state (does not advance the
    /// session; the subject's record of the last torque is updated on a copy).
    pub fn subject_torque(&self, t: f64, q: &Vec2, qd: &Vec2) -> (Vec2, subject::SubjectTorques) {
        self.device.subject_torque(t, q, qd)
    }

    /// Run `n_cycles` gait cycles. Ticks go to `ticks` (every `record_every`-th), cycle
    /// summaries to `cycles`. Allocation-free per tick.
    pub fn run(&mut self, n_cycles: u32, ticks: &mut dyn TickSink, cycles: &mut dyn CycleSink) -> RunSummary {
        let mut summary = RunSummary { end: RunEnd::Completed, cycles: 0, ticks: 0, fault: FaultCode::None };
        for _ in 0..n_cycles {
            let st = &self.supervisor.state;
            let mut acc = CycleAcc::new(self.time_s(), st.fault_count, st.saturation_count);
            let mut stopped = None;
            for _ in 0..self.ticks_per_cycle {
                summary.ticks += 1;
                stopped = self.tick(&mut acc, ticks);
                if stopped.is_some() {
                    break;
                }
            }
            self.cycle_boundary(stopped.is_none(), &acc, cycles);
            if let Some(end) = stopped {
                summary.end = end;
                if end == RunEnd::SafeState {
                    summary.fault = self.supervisor.state.fault;
                }
                break;
            }
            summary.cycles += 1;
        }
        if summary.fault == FaultCode::None {
            summary.fault = self.supervisor.state.fault;
        }
        summary
    }

    /// One control tick as named stages: sense → reference → control → actuate → advance →
    /// record. Returns how the run ends if it must stop after this tick.
    fn tick(&mut self, acc: &mut CycleAcc, sink: &mut dyn TickSink) -> Option<RunEnd> {
        let sensors = self.device.read();
        let rt = self.reference_stage(sensors.t_s);
        let out = self.control_stage(&sensors, &rt);
        self.device.write(&GaitTorqueCommand { tau_nm: out.tau_nm });
        self.device.advance(self.params.dt_s);
        self.record_stage(&rt, &out, acc, sink);
        self.tick += 1;
        self.tick_in_cycle += 1;
        if self.tick_in_cycle == self.ticks_per_cycle {
            self.tick_in_cycle = 0;
        }
        let (q, qd) = self.device.state();
        if !(all_finite2(&q) && all_finite2(&qd)) {
            return Some(RunEnd::Diverged);
        }
        if out.safe_state && self.params.stop_on_fault {
            return Some(RunEnd::SafeState);
        }
        None
    }

    /// Reference stage: the reference at device time `t` (the trainer runs a fixed cycle), from
    /// the per-tick table (std) or evaluated (no_std).
    fn reference_stage(&self, t: f64) -> RefTick {
        #[cfg(feature = "std")]
        {
            let _ = t;
            self.ref_table[self.tick_in_cycle as usize]
        }
        #[cfg(not(feature = "std"))]
        {
            RefTick::at(&self.params, t)
        }
    }

    /// Control stage: observation (sensors + reference) → [`GaitController::step`] →
    /// [`Supervisor::filter`]. Robot off: zero torque.
    fn control_stage(&mut self, sensors: &GaitSensors, rt: &RefTick) -> ControlOutput {
        if self.params.controller == SessionController::Off {
            return ControlOutput { tau_nm: Vec2::zeros(), cmd: None, safe_state: false, fault: FaultCode::None, saturated: false };
        }
        let mut obs = GaitObservation::new(sensors.t_s, rt.phase, rt.in_swing, sensors.q, sensors.qd, rt.q, rt.qd);
        obs.x_ref = Some(rt.x);
        obs.xd_ref = Some(rt.xd);
        let c = self.controller.step(&obs);
        let safe = self.supervisor.filter(sensors.t_s, &obs, &c);
        let cmd = CmdInfo { x: c.x, joint_window: c.joint_window, k_x: [c.k_x[(0, 0)], c.k_x[(0, 1)], c.k_x[(1, 1)]], k_q: c.k_q, swing_weight: c.swing_weight };
        ControlOutput { tau_nm: safe.tau_nm, cmd: Some(cmd), safe_state: safe.safe_state, fault: safe.fault, saturated: safe.saturated }
    }

    /// Record stage: the swing statistics of the tick and (every `record_every`-th tick) its
    /// [`TickRecord`], from the reference, the control output and the simulated device's
    /// [`SimulatedGaitTrainer::last_step`] (the true state at the start of the tick).
    fn record_stage(&self, rt: &RefTick, out: &ControlOutput, acc: &mut CycleAcc, sink: &mut dyn TickSink) {
        let step = self.device.last_step();
        let hybrid = matches!(self.params.controller, SessionController::HybridAan | SessionController::HybridAanEqual);
        let gains = active_gains(&out.cmd, hybrid, rt.phase);
        // the true ankle (the controller's is from the measurement, which may be faulty)
        let ankle = ankle_position(&self.params.plant.geometry, &step.pose);
        accumulate(acc, rt, step, &ankle, &gains.1);
        if sink.enabled() && self.tick % self.params.record_every as u64 == 0 {
            sink.record(&self.tick_record(rt, out, step, ankle, gains));
        }
    }

    fn tick_record(&self, rt: &RefTick, out: &ControlOutput, step: &PlantStep, ankle: Vec2, gains: ([f64; 3], Vec2, f64, u8)) -> TickRecord {
        let (k_x, k_q, swing_weight, jw) = gains;
        let c = &step.contact;
        TickRecord {
            t_s: step.t_s,
            cycle: self.cycle,
            phase: rt.phase,
            in_swing: rt.in_swing,
            swing_window: if rt.in_swing { rt.swing_window as i8 } else { -1 },
            joint_window: jw,
            q: step.pose.q,
            qd: step.qd,
            q_ref: rt.q,
            qd_ref: rt.qd,
            q_int: step.subject.q_int,
            ankle,
            ankle_ref: rt.x,
            tau_robot: step.tau_robot,
            tau_subject: step.tau_subject,
            tau_spastic: step.subject.spastic_nm,
            tau_contact: c.joint_torque_nm,
            heel_force: c.heel_force_n,
            toe_force: c.toe_force_n,
            toe_clearance_m: c.toe_height_m,
            heel_clearance_m: c.heel_height_m,
            foot_contact: c.any_contact(),
            k_x,
            k_q,
            swing_weight,
            safe_state: out.safe_state,
            fault_code: out.fault as u8,
            saturated: out.saturated,
        }
    }

    /// The end-of-cycle event boundary: the AAN updates (the session owns the cycle boundary and
    /// tells the controller, [`GaitController::cycle_boundary`]), the cycle record, and for a
    /// complete cycle the subject's next step.
    fn cycle_boundary(&mut self, complete: bool, acc: &CycleAcc, cycles: &mut dyn CycleSink) {
        if complete && self.params.controller != SessionController::Off {
            self.controller.cycle_boundary();
        }
        cycles.record_cycle(&self.cycle_record(complete, acc));
        if complete {
            self.cycle += 1;
            self.device.start_subject_step();
        }
    }

    fn cycle_record(&self, complete: bool, acc: &CycleAcc) -> CycleRecord {
        let c = &self.controller;
        let hybrid = matches!(self.params.controller, SessionController::HybridAan | SessionController::HybridAanEqual);
        let n_win = c.hybrid.n_windows();
        let (windows, lam_mean) = swing_windows(c, hybrid, acc);
        let (joint_windows, joint_mean) = joint_windows(c, self.params.reference.stance_fraction());
        let stiffness = match self.params.controller {
            SessionController::Off => f64::NAN,
            SessionController::JointAan => joint_mean,
            _ => lam_mean,
        };
        let nt = acc.ticks.max(1) as f64;
        let d = &self.device.subject().draw;
        let treadmill = self.params.treadmill.is_some();
        CycleRecord {
            cycle: self.cycle,
            aan_step: if hybrid { c.hybrid.state.step } else { c.joint.state.step },
            t_start_s: acc.t_start_s,
            complete,
            stiffness,
            n_windows: n_win as u8,
            windows,
            joint_windows,
            min_toe_clearance_m: if treadmill && acc.swing_ticks > 0 { acc.min_toe } else { f64::NAN },
            mid_swing_clearance_m: if treadmill && acc.mid_toe.is_finite() { acc.mid_toe } else { f64::NAN },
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

/// Statistics stage of one tick (state at the start of the tick): joint errors over the cycle;
/// in swing the per-window ankle errors, joint angles and active joint stiffness, the toe
/// clearance and the foot–belt contacts.
fn accumulate(acc: &mut CycleAcc, rt: &RefTick, step: &PlantStep, ankle: &Vec2, k_q: &Vec2) {
    let e = rt.x - ankle;
    let eq = rt.q - step.pose.q;
    acc.joint_sq += eq.component_mul(&eq);
    acc.ticks += 1;
    let contact = &step.contact;
    let any_contact = contact.any_contact();
    if rt.in_swing {
        let w = rt.swing_window as usize;
        acc.e[w] += e;
        acc.q[w] += step.pose.q;
        acc.kq[w] += k_q;
        acc.n[w] += 1;
        let en = crate::math::sqrt(e.x * e.x + e.y * e.y);
        acc.err_sum += en;
        acc.err_max = acc.err_max.max(en);
        acc.swing_ticks += 1;
        acc.min_toe = acc.min_toe.min(contact.toe_height_m);
        if rt.mid_swing {
            acc.mid_toe = acc.mid_toe.min(contact.toe_height_m);
        }
        if any_contact {
            acc.contact_ticks += 1;
            if !acc.was_contact {
                acc.contact_events += 1;
            }
        }
    }
    acc.was_contact = any_contact;
}

/// Per-swing-window summary of a cycle and the mean over the windows of λ_max(K̄).
fn swing_windows(c: &GaitController, hybrid: bool, acc: &CycleAcc) -> ([CycleWindow; MAX_SWING_WINDOWS], f64) {
    let n_win = c.hybrid.n_windows();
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
    (windows, lam / n_win as f64)
}

/// Per-joint-window summary of a cycle and the mean over the windows in swing of
/// (k̄_hip + k̄_knee)/2.
fn joint_windows(c: &GaitController, stance_fraction: f64) -> ([CycleJointWindow; JOINT_WINDOWS], f64) {
    let mut joint_windows = [CycleJointWindow { k: Vec2::zeros(), b: Vec2::zeros(), f_k: Vec2::zeros() }; JOINT_WINDOWS];
    let (mut jsum, mut jn) = (0.0, 0);
    let s = &c.joint.state;
    for (w, jw) in joint_windows.iter_mut().enumerate() {
        *jw = CycleJointWindow { k: s.k[w], b: s.b[w], f_k: s.last_f_k[w] };
        if (w as f64 + 0.5) / JOINT_WINDOWS as f64 >= stance_fraction {
            jsum += 0.5 * (s.k[w].x + s.k[w].y);
            jn += 1;
        }
    }
    (joint_windows, jsum / jn.max(1) as f64)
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
    use crate::gait::leg::{mechanical_energy, AnthropometryInput};

    fn legs() -> (LegParams, LegParams) {
        let human = LegParams::from_anthropometry(&AnthropometryInput::new(75.0, 1.78)).unwrap();
        let mut a = AnthropometryInput::new(75.0, 1.78);
        a.orthosis_thigh_mass_kg = 3.0;
        a.orthosis_shank_mass_kg = 2.0;
        (LegParams::from_anthropometry(&a).unwrap(), human)
    }

    fn params(subject: SubjectParams, ctrl: SessionController, seed: u64) -> GaitSessionParams {
        let (plant, _) = legs();
        let r = ReferenceGait::schwartz2008_free(1.1, 0.6).unwrap();
        GaitSessionParams::new(plant, subject, r, ctrl, seed).unwrap()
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
            let (q0, qd0) = s.state();
            let e0 = mechanical_energy(&p.plant, &q0, &qd0);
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

