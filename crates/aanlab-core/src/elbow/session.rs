//! The closed elbow loop at 1 kHz: one subject, one condition, the thesis protocol (E-Sec 3.1).
//!
//! A session runs the device controller against the simulated elbow
//! ([`SimulatedElbow`], behind [`crate::device::Device`]) in named stages per tick:
//! ```text
//! protocol   injected faults; the subject's contraction attempts when the thresholds are armed
//! sense      obs = device.read()                     (ElbowObs: what the sensors give)
//! control    cmd = controller.step_into(&obs)        (supervisor, estimation, state machine, E-Eq 2.1–2.14)
//! actuate    device.write(&cmd)                      (motor + stimulator)
//! advance    device.advance(dt)                      (stimulator, muscle, subject, EMG, exosuit, arm)
//! record     repetition bookkeeping, ticks, events   (true plant signals from the device's accessors)
//! ```
//! Segments of a session: **calibration** (E-Sec 2.2.5: PW sweep 20…500 µs, exosuit not worn,
//! fit of a, b, c of E-Eq 2.6), the **trial** (`n_reps` flexions, 60°/90° in a seeded random
//! order, θ_ref set to the requested angle whatever the subject triggered, E-Sec 3.1), and the
//! **post-trial test** (one 500-µs train from rest, measured like the calibration, for the
//! fatigue index of E-Eq 3.2). Every session starts from a rested muscle: "full recovery between
//! conditions" is a new session.
//!
//! Fault injection ([`FaultSpec`]) exercises the supervisor: a NaN IMU angle, a stuck load cell, a
//! lost stimulator link, a detached (always slack) cable, a spasm during flexion. After a latched
//! fault the session runs `post_fault_s` more (to record the release) and stops (or resumes).
//!
//! Choices that are ours (the thesis is silent; all *chosen*):
//! - biceps moment arm `r(θ) = r_ext + (r_peak − r_ext) sin θ` (θ ≤ 90°), `r_peak` beyond. The
//!   study default is constant, 4.0 cm (`r_ext = r_peak`), the moment arm the biceps muscle preset
//!   was scaled with ([`crate::elbow::ding2007::BICEPS_CALIBRATION_FORCE_N`]). Murray et al. 1995
//!   (J Biomech 28:513) show ≈ 2 cm at full extension; with that shape the calibration, whose
//!   trains start from the extended arm, underestimates the mid-range FES torque and every FES
//!   flexion overshoots — kept as an option, not the default;
//! - the subject starts an attempt 0.5 s after the thresholds are armed and retries 1.0 s after an
//!   attempt that triggered nothing; they relax as soon as the flexion starts;
//! - the stimulator keeps the last PW it received and stops on its own after 0.2 s without a
//!   command (a link watchdog);
//! - the exosuit cable starts with 2 N pretension in Exo/Hybrid; in FES it is left slack
//!   (modelled as detached: it transmits no force) with the motor off;
//! - study defaults: [`crate::elbow::study`].
//!
//! Allocation-free: the loop allocates nothing; records go to an [`ElbowSink`] (the test
//! `tests/elbow_session_no_alloc.rs` counts allocations).
use crate::device::{Device, SimulatedDevice};
use crate::elbow::controller::{Condition, ElbowCommand, ElbowController, ElbowControllerParams, ElbowControllerState, ElbowEvent, EventBuf, EventKind, FaultCode, Phase};
use crate::elbow::ding2007::{AdvanceConsts, Ding2007Params, Ding2007Spec, Ding2007State};
use crate::elbow::exosuit::{ExosuitParams, ExosuitSpec};
use crate::elbow::fes_charge::{fit_fes_curve, CalLevel, CalibrationParams, CalibrationSweep, FesCurve, MAX_CAL_LEVELS, PW_LIMIT_US};
use crate::elbow::plant::{ElbowPlantParams, Injection, SimulatedElbow};
use crate::elbow::subject::{IntentLevel, SubjectParams, SubjectSpec};
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::rng::Rng;

pub use crate::elbow::sinks::{ElbowEventCode, ElbowEventRecord, ElbowRep, ElbowSink, ElbowTick, NullElbowSink, Segment};
#[cfg(feature = "std")]
pub use crate::elbow::sinks::{SummarySink, VecElbowSink};
pub use crate::elbow::study::{angle_order, study_calibration_params, study_controller_params, study_muscle_spec};

/// Most repetitions a session can hold (the thesis: 30).
pub const MAX_REPS: usize = 256;

/// Faults to inject. Times are seconds from the start of the trial segment; `f64::INFINITY` = off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// From this time on the IMU angle reads NaN.
    pub nan_angle_at_s: f64,
    /// From this time on the load cell repeats its last reading.
    pub stuck_load_cell_at_s: f64,
    /// From this time on the stimulator neither receives commands nor acknowledges them.
    pub lost_stim_at_s: f64,
    /// From this time on the cable is detached (slack whatever the motor does).
    pub slack_cable_at_s: f64,
    /// Repetition (1-based) whose flexion gets a spasm; 0 = none.
    pub spasm_rep: u32,
    /// Spasm onset after the start of that flexion, s.
    pub spasm_delay_s: f64,
    /// Involuntary torque of the spasm, N·m (> 0 biceps/flexion, < 0 triceps/extension).
    pub spasm_torque_nm: f64,
    /// Spasm duration, s.
    pub spasm_duration_s: f64,
}

impl Default for FaultSpec {
    fn default() -> Self {
        Self {
            nan_angle_at_s: f64::INFINITY,
            stuck_load_cell_at_s: f64::INFINITY,
            lost_stim_at_s: f64::INFINITY,
            slack_cable_at_s: f64::INFINITY,
            spasm_rep: 0,
            spasm_delay_s: 1.0,
            spasm_torque_nm: 0.0,
            spasm_duration_s: 0.5,
        }
    }
}

/// Everything that defines one session (plain data). Validate with [`ElbowSession::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowSessionSpec {
    /// The subject (E-Table 3.1 entry with its drawn variability).
    pub subject: SubjectSpec,
    /// Condition (E-Sec 3.1).
    pub condition: Condition,
    /// Number of flexions (thesis: 30).
    pub n_reps: u32,
    /// Requested angle of each repetition in degrees (60 or 90); first `n_reps` used.
    pub angles_deg: [u8; MAX_REPS],
    /// Seed of this session's noise and behaviour streams.
    pub seed: u64,
    /// Biceps model before the subject's scale factors (default: the biceps preset).
    pub muscle: Ding2007Spec,
    /// Exosuit hardware.
    pub exosuit: ExosuitSpec,
    /// Controller parameters; its `arm` and `cable` are replaced by the subject's arm segment and
    /// the exosuit's cable (the device is set up for the wearer), its stimulation frequency by
    /// `stim_frequency_hz`, its motor torque limit bounded by the motor's peak.
    pub controller: ElbowControllerParams,
    /// Calibration sweep; its `arm` and `dt_s` are the subject's and the controller's.
    pub calibration: CalibrationParams,
    /// Run the calibration (else `fes_curve_abc` is used).
    pub run_calibration: bool,
    /// (a N·m, b 1/µs, c) used when `run_calibration` is false or the fit fails.
    pub fes_curve_abc: [f64; 3],
    /// Run the post-trial 500-µs test.
    pub post_test: bool,
    /// Stimulation frequency, Hz (thesis: 40).
    pub stim_frequency_hz: f64,
    /// Biceps moment arm at full extension, m (*chosen* 0.040 in the study, i.e. constant).
    pub biceps_moment_arm_ext_m: f64,
    /// Biceps moment arm at 90° and beyond, m (*chosen* 0.040).
    pub biceps_moment_arm_peak_m: f64,
    /// Maximum shortening velocity of the biceps for the force–velocity factor, m/s
    /// (0 = no force–velocity effect, the study default; [`crate::elbow::ding2007::BICEPS_V_MAX_M_PER_S`]
    /// turns it on; see `docs/elbow-study-preset.md` for what it does to the study).
    pub biceps_v_max_m_per_s: f64,
    /// Train-to-train scatter of the FES torque (coefficient of variation; 0 = none): every
    /// stimulation train (a run of ticks with PW > 0) scales the biceps torque by its own factor,
    /// lognormal with mean 1 and this CV, from the session's seeded stream. It stands for what
    /// makes surface FES less repeatable than a model muscle (electrodes moving as the elbow
    /// flexes, skin impedance, recruitment order), which the thesis names (E-Sec 5.1.1, E-Fig 5.1)
    /// but does not quantify; evoked-torque CVs of 5–8 % are reported for test–retest of the knee
    /// extensors. The study uses [`crate::elbow::study::STUDY_FES_TRAIN_CV`].
    pub fes_train_cv: f64,
    /// Delay of the first attempt after the thresholds are armed, s (*chosen* 0.5).
    pub attempt_delay_s: f64,
    /// Pause before retrying after an attempt that triggered nothing, s (*chosen* 1.0).
    pub retry_pause_s: f64,
    /// Stimulator link watchdog, s (*chosen* 0.2).
    pub stim_watchdog_s: f64,
    /// Cable pretension at the start in Exo/Hybrid, N (*chosen* 2).
    pub pretension_n: f64,
    /// Longest a repetition may take before the session gives up, s (*chosen* 120).
    pub max_rep_s: f64,
    /// Time recorded after a latched fault before the session stops, s (*chosen* 2).
    pub post_fault_s: f64,
    /// Faults to inject.
    pub faults: FaultSpec,
    /// After a latched fault and `post_fault_s`, the operator clears it and the trial goes on with
    /// the next repetition (at most `max_faults` times); `false`: the session stops at the first.
    pub resume_after_fault: bool,
    /// Most faults a resumed session tolerates before it stops.
    pub max_faults: u32,
    /// Select the current as the thesis did (E-Sec 2.2.5: "the amplitude of current able to flex
    /// the elbow at 90° with the PW equal to 250 µs"): the current at which the rested muscle's
    /// steady torque at 250 µs and 90° equals `current_margin` × the gravity torque m g l_c at 90°.
    /// `false`: the E-Table 3.1 current of the subject.
    pub tune_current: bool,
    /// Margin of the current selection (*chosen* 1.05: "able to flex" to 90°, a little to spare).
    pub current_margin: f64,
    /// Emit tick records of the calibration and post-test segments too (else only the trial).
    pub record_calibration_ticks: bool,
    /// Emit one tick record every `record_every` ticks (1 = every tick).
    pub record_every: u32,
}

/// How a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEnd {
    /// All repetitions (and the post-test) ran.
    Completed,
    /// The supervisor latched a fault.
    Fault,
    /// A repetition took longer than `max_rep_s`.
    Timeout,
}

/// Result of [`ElbowSession::run`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowSummary {
    /// How it ended.
    pub end: SessionEnd,
    /// Completed repetitions.
    pub reps_completed: u32,
    /// Ticks simulated (all segments).
    pub ticks: u64,
    /// Session time at the end, s.
    pub t_end_s: f64,
    /// Start of the trial segment, s.
    pub t_trial_start_s: f64,
    /// First latched fault code (0 = none).
    pub fault_code: u8,
    /// First fault time, s (NaN if none).
    pub fault_t_s: f64,
    /// Faults latched during the trial (cleared and resumed ones included).
    pub n_faults: u32,
    /// Stimulation current used, A (tuned or E-Table 3.1).
    pub current_amp: f64,
    /// Fitted (or given) E-Eq 2.6 coefficients a (N·m), b (1/µs), c.
    pub curve_abc: [f64; 3],
    /// The calibration fit converged.
    pub fit_ok: bool,
    /// RMS residual of the fit, N·m.
    pub fit_rmse_nm: f64,
    /// Calibration levels (first `n_levels`).
    pub levels: [CalLevel; MAX_CAL_LEVELS],
    /// Number of calibration levels.
    pub n_levels: usize,
    /// τ_pre^FES: calibration torque at 500 µs, N·m (NaN without calibration).
    pub tau_pre_nm: f64,
    /// τ_post^FES: post-test torque at 500 µs, N·m (NaN without post-test).
    pub tau_post_nm: f64,
    /// Isometric FES torque capacity at 500 µs and 90° of the fully rested muscle (model truth), N·m.
    pub capacity_rested_nm: f64,
    /// Isometric FES torque capacity at 500 µs and 90° from the muscle state (model truth), N·m,
    /// right after the calibration.
    pub capacity_pre_nm: f64,
    /// The same right after the trial.
    pub capacity_post_nm: f64,
    /// Largest PW the stimulator delivered, µs.
    pub max_pw_us: f64,
    /// Largest |motor torque|, N·m.
    pub max_motor_torque_nm: f64,
    /// Peak motor torque limit of the exosuit, N·m.
    pub motor_torque_limit_nm: f64,
    /// Body mass, kg.
    pub body_mass_kg: f64,
    /// Trial duration (from trial start to the end of the last repetition), s.
    pub trial_duration_s: f64,
}

/// A session: validated models, ready to [`run`](ElbowSession::run).
#[derive(Debug, Clone, Copy)]
pub struct ElbowSession {
    spec: ElbowSessionSpec,
    plant: ElbowPlantParams,
    ctrl: ElbowControllerParams,
    cal: CalibrationParams,
    /// [`Self::fes_capacity_nm`] of the rested muscle (the same for every run; set by `new`).
    capacity_rested_nm: f64,
}

/// The controller-state fields the trial's record stage reads each tick.
#[derive(Debug, Clone, Copy)]
struct ControllerView {
    phase: Phase,
    t_phase_s: f64,
    gain_fes: f64,
    gain_fes_next: f64,
    pw_offset_us: f64,
    theta_ref_rad: f64,
    theta_d_rad: f64,
    tau_ref_tot_nm: f64,
    tau_ref_fes_nm: f64,
    tau_ref_exo_nm: f64,
    tau_m_exo_nm: f64,
    tau_m_fes_nm: f64,
    fault: Option<FaultCode>,
}

impl ControllerView {
    #[inline]
    fn of(s: &ElbowControllerState) -> Self {
        Self {
            phase: s.phase,
            t_phase_s: s.t_phase_s,
            gain_fes: s.gain_fes,
            gain_fes_next: s.gain_fes_next,
            pw_offset_us: s.pw_offset_us,
            theta_ref_rad: s.theta_ref_rad,
            theta_d_rad: s.theta_d_rad,
            tau_ref_tot_nm: s.tau_ref_tot_nm,
            tau_ref_fes_nm: s.tau_ref_fes_nm,
            tau_ref_exo_nm: s.tau_ref_exo_nm,
            tau_m_exo_nm: s.tau_m_exo_nm,
            tau_m_fes_nm: s.tau_m_fes_nm,
            fault: s.fault,
        }
    }
}

/// (code, a, b, c) of the record of a controller event (see [`ElbowEventCode`]).
fn event_values(kind: &EventKind) -> (ElbowEventCode, f64, f64, f64) {
    match *kind {
        EventKind::Phase { from, to } => (ElbowEventCode::Phase, from.code() as f64, to.code() as f64, 0.0),
        EventKind::Intention { triggered_rad, target_rad, peak, emg_mean } => {
            (ElbowEventCode::Intention, triggered_rad, target_rad, if emg_mean > 0.0 { peak / emg_mean } else { f64::NAN })
        }
        EventKind::Fatigue { k, tau_m_fes_nm, tau_ref_fes_nm } => (ElbowEventCode::Fatigue, k, tau_m_fes_nm, tau_ref_fes_nm),
        EventKind::FatigueNotMeasured => (ElbowEventCode::FatigueNotMeasured, 0.0, 0.0, 0.0),
        EventKind::GainUpdate { gain_fes_old, gain_fes_new } => (ElbowEventCode::GainUpdate, gain_fes_old, gain_fes_new, 0.0),
        EventKind::PwOffset { delta_pw_us, pw_offset_us } => (ElbowEventCode::PwOffset, delta_pw_us, pw_offset_us, 0.0),
        EventKind::PwSaturated => (ElbowEventCode::PwSaturated, 0.0, 0.0, 0.0),
        EventKind::TargetNotReached => (ElbowEventCode::TargetNotReached, 0.0, 0.0, 0.0),
        EventKind::ExtensionTimeout => (ElbowEventCode::ExtensionTimeout, 0.0, 0.0, 0.0),
        EventKind::Fault { code } => (ElbowEventCode::Fault, code.code() as f64, 0.0, 0.0),
    }
}

/// What the stop stage decided.
enum Next {
    Tick,
    Stop,
}

/// Bookkeeping of the trial segment: the repetition in progress, the subject's attempts, the
/// pending fault injections and the session maxima.
struct Trial {
    /// Session and controller time at the start of the trial, s.
    t0: f64,
    t0_ctl: f64,
    /// The repetition in progress (or the last one) and whether it began and is not reported yet.
    rep: ElbowRep,
    rep_open: bool,
    /// Σ angle error² (rad²), Σ torque error² (N²m²) over the trajectory window (its sample count
    /// is `rep.traj_n`).
    sq_err: (f64, f64),
    /// 1-based repetition in progress (0 before the first trigger) and the next to trigger.
    cur_rep: u32,
    next_rep: u32,
    /// Start of the current Break and of the current repetition, s.
    break_start: f64,
    rep_started: f64,
    /// Contraction attempts of the coming repetition, when the subject tries next, whether an
    /// attempt is in progress.
    attempts: u32,
    attempt_ready_at: f64,
    was_attempting: bool,
    prev_phase: Phase,
    /// Time of the latched fault (NaN: none).
    fault_at: f64,
    /// Pending injections, s after the trial start (∞ once applied), in the order they apply.
    pending: [(Injection, f64); 4],
    spasm_t0: f64,
    /// Every repetition has ended, and when.
    all_done: bool,
    trial_end_t: f64,
    max_pw_us: f64,
    max_motor_torque_nm: f64,
    /// The sink takes tick records.
    record_ticks: bool,
}

impl Trial {
    /// The subject may start an attempt: repetitions left and none in progress.
    #[inline]
    fn may_attempt(&self, n_reps: u32) -> bool {
        self.next_rep <= n_reps && !self.was_attempting
    }
}

impl ElbowSession {
    /// Validate the spec and derive every model's parameters.
    pub fn new(spec: ElbowSessionSpec) -> Result<Self, ParamError> {
        Self::validate_spec(&spec)?;
        let subject = SubjectParams::new(spec.subject)?;
        let mut m = spec.muscle;
        m.a_rest_n_per_s *= spec.subject.muscle_strength_scale;
        m.fatigue_rate_scale *= spec.subject.fatigue_rate_scale;
        if spec.subject.fatigue_rate_scale > 0.0 {
            m.fitness_t_fat_s /= spec.subject.fatigue_rate_scale;
        }
        let muscle = Ding2007Params::new(m)?;
        let exosuit = ExosuitParams::new(spec.exosuit)?;
        // the device is set up for the wearer: the subject's arm, the suit's cable
        let mut ctrl = spec.controller;
        ctrl.arm = *subject.arm().segment();
        ctrl.cable = *exosuit.cable();
        ctrl.motor_torque_limit_nm = ctrl.motor_torque_limit_nm.min(exosuit.spec().peak_torque_nm);
        ctrl.stim_frequency_hz = spec.stim_frequency_hz;
        let ctrl = ctrl.validated()?;
        let cal = CalibrationParams { dt_s: ctrl.dt_s, arm: ctrl.arm, ..spec.calibration }.validated()?;
        FesCurve::new(spec.fes_curve_abc[0], spec.fes_curve_abc[1], spec.fes_curve_abc[2], PW_LIMIT_US)?;
        let dt_s = ctrl.dt_s;
        let period = crate::math::round(1.0 / (spec.stim_frequency_hz * dt_s));
        in_range("session.current_margin", spec.current_margin, 0.1, 10.0, "in [0.1, 10]")?;
        let plant = ElbowPlantParams {
            subject,
            muscle,
            muscle_k: AdvanceConsts::new(&muscle, dt_s),
            exosuit,
            dt_s,
            pulse_period_ticks: if period < 1.0 { 1 } else { period as u64 },
            current_amp: subject.current_amp(),
            train_sigma: crate::math::sqrt(crate::math::log1p(spec.fes_train_cv * spec.fes_train_cv)),
            stim_watchdog_s: spec.stim_watchdog_s,
            biceps_moment_arm_ext_m: spec.biceps_moment_arm_ext_m,
            biceps_moment_arm_peak_m: spec.biceps_moment_arm_peak_m,
            biceps_v_max_m_per_s: spec.biceps_v_max_m_per_s,
        };
        let mut session = Self { spec, plant, ctrl, cal, capacity_rested_nm: f64::NAN };
        let mut tau_ref = f64::NAN;
        if spec.tune_current {
            let (amp, t) = session.tuning();
            session.plant.current_amp = amp;
            tau_ref = t;
        }
        // F is linear in A·g(PW)·λ(I) (dF/dt = A g λ μ x(CN) − F/(τ1 + τ2 x), x independent of F),
        // so the rested 500-µs capacity is the tuning's rested 250-µs/λ = 1 torque scaled by the
        // drive ratio (equal to a fresh simulation up to rounding; one 2-s train less per session)
        let m = &session.plant.muscle;
        let drive = |pw_us: f64, amp: f64| m.pw_factor(pw_us * 1e-6) * m.current_factor(amp);
        let d_ref = drive(250.0, m.spec().current_ref_amp);
        session.capacity_rested_nm = if tau_ref > 0.0 && tau_ref.is_finite() && d_ref > 0.0 {
            tau_ref * (drive(PW_LIMIT_US, session.plant.current_amp) / d_ref)
        } else {
            session.fes_capacity_nm(&Ding2007State::rest(&session.plant.muscle))
        };
        Ok(session)
    }

    /// The session-level fields of the spec (the models check their own).
    fn validate_spec(spec: &ElbowSessionSpec) -> Result<(), ParamError> {
        in_range("session.n_reps", spec.n_reps as f64, 0.0, MAX_REPS as f64, "an integer in [0, 256]")?;
        for i in 0..spec.n_reps as usize {
            let a = spec.angles_deg[i];
            if a != 60 && a != 90 {
                return Err(ParamError { field: "session.angles_deg", value: a as f64, allowed: "60 or 90" });
            }
        }
        in_range("session.stim_frequency_hz", spec.stim_frequency_hz, 1.0, 100.0, "in [1, 100] Hz")?;
        in_range("session.biceps_moment_arm_ext_m", spec.biceps_moment_arm_ext_m, 0.0, 0.1, "in [0, 0.1] m")?;
        in_range("session.biceps_moment_arm_peak_m", spec.biceps_moment_arm_peak_m, 0.001, 0.1, "in [0.001, 0.1] m")?;
        in_range("session.biceps_v_max_m_per_s", spec.biceps_v_max_m_per_s, 0.0, 100.0, "in [0, 100] m/s (0 = off)")?;
        in_range("session.fes_train_cv", spec.fes_train_cv, 0.0, 0.5, "in [0, 0.5] (0 = none)")?;
        non_negative("session.attempt_delay_s", spec.attempt_delay_s, ">= 0 s")?;
        non_negative("session.retry_pause_s", spec.retry_pause_s, ">= 0 s")?;
        positive("session.stim_watchdog_s", spec.stim_watchdog_s, "> 0 s")?;
        non_negative("session.pretension_n", spec.pretension_n, ">= 0 N")?;
        positive("session.max_rep_s", spec.max_rep_s, "> 0 s")?;
        non_negative("session.post_fault_s", spec.post_fault_s, ">= 0 s")?;
        in_range("session.record_every", spec.record_every as f64, 1.0, 1e9, "an integer >= 1")?;
        for (i, f) in ["session.fes_curve_abc[0]", "session.fes_curve_abc[1]", "session.fes_curve_abc[2]"].into_iter().enumerate() {
            positive(f, spec.fes_curve_abc[i], "> 0")?;
        }
        Ok(())
    }

    /// The spec.
    pub fn spec(&self) -> &ElbowSessionSpec {
        &self.spec
    }

    /// The subject's parameters.
    pub fn subject(&self) -> &SubjectParams {
        &self.plant.subject
    }

    /// The simulated device's parameters.
    pub fn plant(&self) -> &ElbowPlantParams {
        &self.plant
    }

    /// Biceps moment arm r(θ), m (see the module docs).
    #[inline]
    pub fn biceps_moment_arm_m(&self, theta_rad: f64) -> f64 {
        self.plant.biceps_moment_arm_m(&crate::elbow::arm::ElbowAngle::new(theta_rad))
    }

    /// Stimulation current used (A): tuned (see `tune_current`) or the E-Table 3.1 value.
    pub fn current_amp(&self) -> f64 {
        self.plant.current_amp
    }

    /// Steady isometric FES torque (N·m) at θ = 90° (see [`ElbowPlantParams::steady_fes_torque_nm`]).
    pub fn steady_fes_torque_nm(&self, state: &Ding2007State, pw_us: f64, current_amp: f64) -> f64 {
        self.plant.steady_fes_torque_nm(state, pw_us, current_amp)
    }

    /// Isometric FES torque capacity at 500 µs and 90° of the muscle in `state` (model truth for
    /// the fatigue index, next to the thesis' kinematic estimate), N·m.
    pub fn fes_capacity_nm(&self, state: &Ding2007State) -> f64 {
        self.steady_fes_torque_nm(state, PW_LIMIT_US, self.plant.current_amp)
    }

    /// The current (A) of the thesis' selection rule (see `tune_current`). The force of the Ding
    /// model is proportional to its recruitment factor λ(I), so λ* = margin · m g l_c / τ(λ = 1)
    /// and I = Is + atanh(λ*/norm − cr)/bs, clamped to the curve's range [0, 0.2] A.
    pub fn tuned_current_amp(&self) -> f64 {
        self.tuning().0
    }

    /// ([`Self::tuned_current_amp`], the rested torque τ(λ = 1) at 250 µs it is derived from).
    fn tuning(&self) -> (f64, f64) {
        let m = self.plant.muscle.spec();
        let rest = Ding2007State::rest(&self.plant.muscle);
        let tau_ref = self.steady_fes_torque_nm(&rest, 250.0, m.current_ref_amp);
        let need = self.spec.current_margin * self.plant.subject.arm().gravity_torque(core::f64::consts::FRAC_PI_2).abs();
        if !(tau_ref > 0.0) || !(need > 0.0) {
            return (self.plant.subject.current_amp(), tau_ref);
        }
        let lambda = need / tau_ref;
        let norm = crate::math::tanh(m.recruit_slope_per_amp * (m.current_ref_amp - m.current_sat_amp)) + m.recruit_offset;
        let x = lambda * norm - m.recruit_offset;
        let x = x.clamp(-0.999_999, 0.999_999);
        let i = m.current_sat_amp + crate::math::atanh(x) / m.recruit_slope_per_amp;
        (i.clamp(0.0, 0.2), tau_ref)
    }

    /// Requested angle of repetition `rep` (1-based), deg (NaN outside the trial's repetitions).
    fn requested_deg(&self, rep: u32) -> f64 {
        if rep >= 1 && rep <= self.spec.n_reps { self.spec.angles_deg[(rep - 1) as usize] as f64 } else { f64::NAN }
    }

    /// Run the whole session into `sink`. Allocates nothing itself.
    pub fn run<S: ElbowSink>(&self, sink: &mut S) -> ElbowSummary {
        self.run_into(sink)
    }

    /// [`Self::run`]: calibration, trial, post-trial test.
    fn run_into(&self, sink: &mut dyn ElbowSink) -> ElbowSummary {
        let spec = &self.spec;
        let mut root = Rng::new(spec.seed);
        let seeds = [root.next_u64(), root.next_u64(), root.next_u64(), root.next_u64()];
        let mut device = SimulatedElbow::new(&self.plant, seeds, spec.condition != Condition::Fes);
        let mut summary = self.empty_summary();
        if spec.run_calibration {
            self.calibrate(&mut device, &mut summary, sink);
        }
        device.sync_muscle();
        // without calibration the muscle is still the rested one (bit for bit): no second test
        let rest = Ding2007State::rest(&self.plant.muscle);
        let fatigue_states = |s: &Ding2007State| [s.a_n_per_s, s.tau1_s, s.km, s.fitness].map(f64::to_bits);
        summary.capacity_pre_nm = if fatigue_states(device.muscle()) == fatigue_states(&rest) {
            self.capacity_rested_nm
        } else {
            self.fes_capacity_nm(device.muscle())
        };
        let [a, b, c] = summary.curve_abc;
        let curve = FesCurve::new(a, b, c, PW_LIMIT_US).unwrap_or_default();
        let Ok(mut ctl) = ElbowController::new(self.ctrl, spec.condition, curve) else {
            summary.end = SessionEnd::Fault;
            return summary;
        };
        self.run_trial(&mut device, &mut ctl, &mut summary, sink);
        device.sync_muscle();
        summary.capacity_post_nm = self.fes_capacity_nm(device.muscle());
        if summary.end == SessionEnd::Completed && spec.post_test {
            // "immediately after the trial" (E-Sec 3.2.2): exosuit off, one 500-µs train from rest
            let p = CalibrationParams { pw_start_us: PW_LIMIT_US, pw_end_us: PW_LIMIT_US, ..self.cal };
            let levels = self.run_sweep(&mut device, p, Segment::PostTest, sink);
            summary.tau_post_nm = levels[0].torque_max_nm;
            sink.event(&ElbowEventRecord { t_s: device.time_s(), segment: Segment::PostTest.code(), rep: 0, code: ElbowEventCode::PostTest,
                                           a: summary.tau_pre_nm, b: summary.tau_post_nm, c: 0.0 });
        }
        summary.ticks = device.ticks();
        summary.t_end_s = device.time_s();
        summary
    }

    /// The summary before anything ran.
    fn empty_summary(&self) -> ElbowSummary {
        ElbowSummary {
            end: SessionEnd::Completed,
            reps_completed: 0,
            ticks: 0,
            t_end_s: 0.0,
            t_trial_start_s: 0.0,
            fault_code: 0,
            fault_t_s: f64::NAN,
            n_faults: 0,
            current_amp: self.plant.current_amp,
            curve_abc: self.spec.fes_curve_abc,
            fit_ok: false,
            fit_rmse_nm: f64::NAN,
            levels: [CalLevel::default(); MAX_CAL_LEVELS],
            n_levels: 0,
            tau_pre_nm: f64::NAN,
            tau_post_nm: f64::NAN,
            capacity_rested_nm: self.capacity_rested_nm,
            capacity_pre_nm: f64::NAN,
            capacity_post_nm: f64::NAN,
            max_pw_us: 0.0,
            max_motor_torque_nm: 0.0,
            motor_torque_limit_nm: self.plant.exosuit.spec().peak_torque_nm,
            body_mass_kg: self.spec.subject.info.body_mass_kg,
            trial_duration_s: 0.0,
        }
    }

    /// Calibration (E-Sec 2.2.5): the sweep, the fit of E-Eq 2.6, then the rest while the exosuit
    /// is put on (the muscle recovers, the EMG becomes readable again).
    fn calibrate(&self, device: &mut SimulatedElbow<'_>, summary: &mut ElbowSummary, sink: &mut dyn ElbowSink) {
        let levels = self.run_sweep(device, self.cal, Segment::Calibration, sink);
        let n = self.cal.n_levels();
        summary.levels = levels;
        summary.n_levels = n;
        let mut pw = [0.0f64; MAX_CAL_LEVELS];
        let mut tau = [0.0f64; MAX_CAL_LEVELS];
        for i in 0..n {
            pw[i] = levels[i].pw_us;
            tau[i] = levels[i].torque_max_nm;
            if (levels[i].pw_us - PW_LIMIT_US).abs() < 1e-9 {
                summary.tau_pre_nm = levels[i].torque_max_nm;
            }
        }
        if let Some((a, b, c, rmse)) = fit_fes_curve(&pw[..n], &tau[..n]) {
            if FesCurve::new(a, b, c, PW_LIMIT_US).is_ok() {
                summary.curve_abc = [a, b, c];
                summary.fit_ok = true;
                summary.fit_rmse_nm = rmse;
            }
        }
        let [a, b, c] = summary.curve_abc;
        sink.event(&ElbowEventRecord { t_s: device.time_s(), segment: Segment::Calibration.code(), rep: 0,
                                       code: ElbowEventCode::CalibrationDone, a, b, c });
        let rest_ticks = crate::math::ceil(self.cal.rest_s / self.plant.dt_s) as u64;
        device.doff_exosuit();
        for _ in 0..rest_ticks {
            device.write(&ElbowCommand::OFF);
            device.advance(self.plant.dt_s);
        }
    }

    /// Run a calibration-like sweep (exosuit not worn); returns the levels.
    fn run_sweep(&self, device: &mut SimulatedElbow<'_>, params: CalibrationParams, segment: Segment, sink: &mut dyn ElbowSink)
                 -> [CalLevel; MAX_CAL_LEVELS] {
        let mut out = [CalLevel::default(); MAX_CAL_LEVELS];
        let Ok(mut sweep) = CalibrationSweep::new(params) else { return out };
        let record = sink.ticks_enabled() && self.spec.record_calibration_ticks;
        let every = self.spec.record_every as u64;
        device.doff_exosuit();
        while !sweep.done() {
            let obs = device.read();
            let pw = sweep.step(obs.theta_rad, obs.theta_dot_rad_s);
            device.write(&ElbowCommand { pw_us: pw, ..ElbowCommand::OFF });
            device.advance(self.plant.dt_s);
            if record && device.ticks() % every == 0 {
                sink.tick(&Self::sweep_tick(device, segment, pw));
            }
        }
        out[..sweep.levels().len()].copy_from_slice(sweep.levels());
        out
    }

    /// Tick record of a sweep (no controller, no exosuit).
    fn sweep_tick(device: &SimulatedElbow<'_>, segment: Segment, pw_cmd_us: f64) -> ElbowTick {
        Self::plant_tick(device, segment, pw_cmd_us, device.dynamic_arm_torque_nm())
    }

    /// The columns every segment records from the plant's truth: time, true and measured angle
    /// (the same outside the trial), the torques acting on the arm (`tau_act_nm` = the dynamic
    /// arm torque), the stimulator and the muscle states. The rest stays at its default.
    fn plant_tick(device: &SimulatedElbow<'_>, segment: Segment, pw_cmd_us: f64, tau_act_nm: f64) -> ElbowTick {
        let (arm, m) = (device.arm(), device.muscle());
        ElbowTick {
            t_s: device.time_s(),
            segment: segment.code(),
            theta_rad: arm.theta_rad,
            theta_dot_rad_s: arm.theta_dot_rad_per_s,
            theta_meas_rad: arm.theta_rad,
            theta_ref_rad: f64::NAN,
            theta_target_rad: f64::NAN,
            tau_act_n_m: tau_act_nm,
            tau_fes_n_m: device.fes_torque_nm(),
            tau_vol_n_m: device.subject().voluntary_torque_nm,
            pw_cmd_us,
            pw_stim_us: device.stim_pw_us(),
            pulse: device.pulse_delivered(),
            force_n: m.force_n,
            a_n_per_s: m.a_n_per_s,
            tau1_s: m.tau1_s,
            km: m.km,
            fitness: m.fitness,
            activation: device.subject().activation,
            ..Default::default()
        }
    }

    /// The trial: the repetitions, tick by tick in the stages of the module docs.
    fn run_trial(&self, device: &mut SimulatedElbow<'_>, ctl: &mut ElbowController, summary: &mut ElbowSummary,
                 sink: &mut dyn ElbowSink) {
        let spec = &self.spec;
        let dt = self.plant.dt_s;
        device.don_exosuit(spec.pretension_n);
        let t0 = device.time_s();
        let f = spec.faults;
        let mut tr = Trial {
            t0,
            t0_ctl: ctl.state().t_s,
            rep: ElbowRep::default(),
            rep_open: false,
            sq_err: (0.0, 0.0),
            cur_rep: 0,
            next_rep: 1,
            break_start: t0,
            rep_started: t0,
            attempts: 0,
            attempt_ready_at: f64::INFINITY,
            was_attempting: false,
            prev_phase: ctl.state().phase,
            fault_at: f64::NAN,
            pending: [(Injection::StuckLoadCell, f.stuck_load_cell_at_s), (Injection::SlackCable, f.slack_cable_at_s),
                      (Injection::NanAngle, f.nan_angle_at_s), (Injection::LostStimulator, f.lost_stim_at_s)],
            spasm_t0: f64::NAN,
            all_done: spec.n_reps == 0,
            trial_end_t: f64::NAN,
            max_pw_us: 0.0,
            max_motor_torque_nm: 0.0,
            record_ticks: sink.ticks_enabled(),
        };
        summary.t_trial_start_s = t0;
        if spec.n_reps >= 1 {
            ctl.set_target_override(Some(self.requested_deg(1).to_radians()));
        }
        let mut events = EventBuf::new();
        loop {
            // protocol: injected faults, the subject's attempts in Break
            self.inject_faults(&mut tr, device, sink);
            let obs = device.read(); // sense
            self.subject_attempts(&mut tr, device, ctl, sink);
            let cmd = ctl.step_into(&obs, &mut events); // control
            let cs = ControllerView::of(ctl.state());
            self.controller_events(&mut tr, device, &events, sink);
            self.phase_change(&mut tr, ctl, &cs, device.time_s(), summary, sink);
            if tr.was_attempting && !device.attempting() {
                // failed attempt: the subject is relaxed again → retry after a pause
                tr.was_attempting = false;
                tr.attempt_ready_at = device.time_s() + spec.retry_pause_s;
            }
            let spasm = self.spasm(&mut tr, &cs, device.time_s(), sink);
            device.set_involuntary_torque(spasm);
            device.write(&cmd); // actuate
            device.advance(dt); // advance
            self.record(&mut tr, device, obs.theta_rad, &cs, &cmd, sink); // record
            if let Next::Stop = self.stop_check(&mut tr, ctl, &cs, device, summary, sink) {
                break;
            }
        }
        summary.max_pw_us = tr.max_pw_us;
        summary.max_motor_torque_nm = tr.max_motor_torque_nm;
        let t = device.time_s();
        // an interrupted repetition is still reported (complete = false)
        if summary.end != SessionEnd::Completed && tr.rep_open {
            Self::report_rep(&mut tr, t, ctl.state().gain_fes_next, ctl.state().pw_offset_us, false, sink);
        }
        summary.trial_duration_s = if tr.trial_end_t.is_finite() { tr.trial_end_t - t0 } else { t - t0 };
        device.clear_injections();
    }

    /// Protocol: apply the injections that are due (in the order of `Trial::pending`).
    #[inline]
    fn inject_faults(&self, tr: &mut Trial, device: &mut SimulatedElbow<'_>, sink: &mut dyn ElbowSink) {
        let t = device.time_s();
        for (kind, at) in tr.pending.iter_mut() {
            if t - tr.t0 >= *at {
                let b = if *kind == Injection::StuckLoadCell { device.exosuit().load_cell_n } else { 0.0 };
                device.inject(*kind);
                *at = f64::INFINITY;
                sink.event(&ElbowEventRecord { t_s: t, segment: Segment::Trial.code(), rep: tr.cur_rep, code: ElbowEventCode::Injected,
                                               a: kind.code() as f64, b, c: 0.0 });
            }
        }
    }

    /// Protocol: in Break, once the thresholds are armed, the subject attempts a contraction at the
    /// level of the requested angle (`attempt_delay_s` after arming).
    #[inline]
    fn subject_attempts(&self, tr: &mut Trial, device: &mut SimulatedElbow<'_>, ctl: &ElbowController, sink: &mut dyn ElbowSink) {
        if !(tr.may_attempt(self.spec.n_reps) && ctl.state().phase == Phase::Break) {
            return;
        }
        let t = device.time_s();
        if !ctl.thresholds().0.is_finite() {
            tr.attempt_ready_at = f64::INFINITY;
            return;
        }
        if !tr.attempt_ready_at.is_finite() {
            tr.attempt_ready_at = t + self.spec.attempt_delay_s;
        }
        if t >= tr.attempt_ready_at {
            let requested = self.requested_deg(tr.next_rep);
            let level = if requested >= 89.0 { IntentLevel::Deg90 } else { IntentLevel::Deg60 };
            let ratio = device.begin_attempt(level);
            tr.attempts += 1;
            tr.was_attempting = true;
            sink.event(&ElbowEventRecord { t_s: t, segment: Segment::Trial.code(), rep: tr.next_rep, code: ElbowEventCode::Attempt,
                                           a: requested, b: ratio, c: 0.0 });
        }
    }

    /// Record: the controller's events of this tick, and the repetition bookkeeping they drive.
    #[inline]
    fn controller_events(&self, tr: &mut Trial, device: &mut SimulatedElbow<'_>, events: &EventBuf, sink: &mut dyn ElbowSink) {
        for e in events.as_slice() {
            let te = Self::session_time(tr, e);
            match e.kind {
                EventKind::Intention { triggered_rad, .. } => {
                    tr.cur_rep = tr.next_rep;
                    tr.rep = ElbowRep {
                        rep: tr.cur_rep,
                        requested_deg: self.requested_deg(tr.cur_rep),
                        triggered_deg: crate::math::round(triggered_rad.to_degrees()),
                        attempts: tr.attempts,
                        t_start_s: tr.break_start,
                        t_trigger_s: te,
                        fatigue_k: f64::NAN,
                        ..Default::default()
                    };
                    tr.rep_open = true;
                    tr.sq_err = (0.0, 0.0);
                    tr.rep_started = te;
                    device.relax();
                    tr.was_attempting = false;
                }
                EventKind::Phase { to: Phase::Compensation, .. } => tr.rep.compensation = true,
                EventKind::Fatigue { k, .. } => tr.rep.fatigue_k = k,
                EventKind::PwOffset { delta_pw_us, .. } => tr.rep.delta_pw_us = delta_pw_us,
                EventKind::PwSaturated => tr.rep.pw_saturated = true,
                EventKind::Fault { .. } => tr.fault_at = te,
                _ => {}
            }
            Self::record_controller_event(tr, e, sink);
        }
    }

    /// Session time (s) of a controller event (the controller's clock starts at the trial).
    fn session_time(tr: &Trial, e: &ElbowEvent) -> f64 {
        tr.t0 + (e.t_s - tr.t0_ctl)
    }

    /// One controller event to the sink, in session time, for the current repetition.
    fn record_controller_event(tr: &Trial, e: &ElbowEvent, sink: &mut dyn ElbowSink) {
        let (code, a, b, c) = event_values(&e.kind);
        sink.event(&ElbowEventRecord { t_s: Self::session_time(tr, e), segment: Segment::Trial.code(), rep: tr.cur_rep, code, a, b, c });
    }

    /// Record: phase transitions — the end of a repetition (Extension → Break), a flexion's gain.
    #[inline]
    fn phase_change(&self, tr: &mut Trial, ctl: &mut ElbowController, cs: &ControllerView, t: f64, summary: &mut ElbowSummary,
                    sink: &mut dyn ElbowSink) {
        if cs.phase == tr.prev_phase {
            return;
        }
        if tr.prev_phase == Phase::Extension && cs.phase == Phase::Break && tr.cur_rep >= 1 {
            Self::report_rep(tr, t, cs.gain_fes_next, cs.pw_offset_us, true, sink);
            summary.reps_completed += 1;
            tr.next_rep = tr.cur_rep + 1;
            self.start_break(tr, ctl, t);
        }
        if cs.phase == Phase::Flexion {
            tr.rep.gain_fes = cs.gain_fes;
        }
        tr.prev_phase = cs.phase;
    }

    /// Report the repetition in progress, ended at `t` (`complete`: back in Break; else
    /// interrupted), with the controller's gain and PW offset for the next one.
    fn report_rep(tr: &mut Trial, t: f64, gain_fes_next: f64, pw_offset_us: f64, complete: bool, sink: &mut dyn ElbowSink) {
        let r = &mut tr.rep;
        r.t_end_s = t;
        r.gain_fes_next = gain_fes_next;
        r.pw_offset_us = pw_offset_us;
        r.complete = complete;
        let n = r.traj_n.max(1) as f64;
        r.rmse_angle_deg = crate::math::sqrt(tr.sq_err.0 / n).to_degrees();
        r.rmse_torque_nm = crate::math::sqrt(tr.sq_err.1 / n);
        sink.rep(r);
        tr.rep_open = false;
    }

    /// A new Break from `t`: the attempts start over and the controller gets the next target.
    fn start_break(&self, tr: &mut Trial, ctl: &mut ElbowController, t: f64) {
        tr.break_start = t;
        tr.attempts = 0;
        tr.attempt_ready_at = f64::INFINITY;
        if tr.next_rep <= self.spec.n_reps {
            ctl.set_target_override(Some(self.requested_deg(tr.next_rep).to_radians()));
        } else {
            tr.all_done = true;
        }
    }

    /// Protocol: the spasm during the flexion of repetition `spasm_rep` (N·m; 0 without one).
    #[inline]
    fn spasm(&self, tr: &mut Trial, cs: &ControllerView, t: f64, sink: &mut dyn ElbowSink) -> f64 {
        let f = &self.spec.faults;
        if f.spasm_rep == 0 {
            return 0.0;
        }
        if tr.cur_rep == f.spasm_rep && cs.phase == Phase::Flexion && tr.spasm_t0.is_nan() && cs.t_phase_s >= f.spasm_delay_s {
            tr.spasm_t0 = t;
            sink.event(&ElbowEventRecord { t_s: t, segment: Segment::Trial.code(), rep: tr.cur_rep, code: ElbowEventCode::Injected,
                                           a: Injection::Spasm.code() as f64, b: f.spasm_torque_nm, c: 0.0 });
        }
        if tr.spasm_t0.is_finite() && t < tr.spasm_t0 + f.spasm_duration_s { f.spasm_torque_nm } else { 0.0 }
    }

    /// Record: session maxima, the repetition's accumulators (by phase; nothing in Break) and the
    /// tick record.
    #[inline]
    fn record(&self, tr: &mut Trial, device: &SimulatedElbow<'_>, theta_meas: f64, cs: &ControllerView, cmd: &ElbowCommand,
              sink: &mut dyn ElbowSink) {
        if device.stim_pw_us() > tr.max_pw_us {
            tr.max_pw_us = device.stim_pw_us();
        }
        let motor_torque = crate::math::fabs(device.exosuit().motor_torque_nm);
        if motor_torque > tr.max_motor_torque_nm {
            tr.max_motor_torque_nm = motor_torque;
        }
        let record = tr.record_ticks && device.ticks() % self.spec.record_every as u64 == 0;
        let phase = cs.phase;
        // inside the 3-s minimum-jerk window of a flexion (half a tick of tolerance)
        let in_traj = phase == Phase::Flexion && cs.t_phase_s <= self.ctrl.flexion_duration_s + 0.5 * self.plant.dt_s;
        let tau_act = if in_traj || tr.record_ticks { device.dynamic_arm_torque_nm() } else { 0.0 };
        let theta = device.arm().theta_rad;
        if phase != Phase::Break {
            let work = crate::math::fabs(device.exosuit().motor_power_w) * self.plant.dt_s;
            let r = &mut tr.rep;
            if tr.cur_rep >= 1 && phase != Phase::Fault {
                r.motor_work_total_j += work;
                if cmd.pw_us > r.max_pw_us {
                    r.max_pw_us = cmd.pw_us;
                }
                if phase != Phase::Flexion && !r.target_reached {
                    r.target_reached = theta >= cs.theta_ref_rad - self.ctrl.reach_tol_rad;
                }
            }
            if in_traj {
                r.motor_work_j += work;
                r.traj_n += 1;
                for (sums, x, y) in [(&mut r.angle_sums, cs.theta_d_rad, theta), (&mut r.torque_sums, cs.tau_ref_tot_nm, tau_act)] {
                    sums[0] += x;
                    sums[1] += y;
                    sums[2] += x * x;
                    sums[3] += y * y;
                    sums[4] += x * y;
                }
                let (ea, et) = (cs.theta_d_rad - theta, cs.tau_ref_tot_nm - tau_act);
                tr.sq_err.0 += ea * ea;
                tr.sq_err.1 += et * et;
            }
        }
        if record {
            sink.tick(&Self::trial_tick(tr, device, theta_meas, cs, cmd, in_traj, tau_act));
        }
    }

    /// Tick record of the trial: the controller's view and the plant's truth.
    #[inline]
    fn trial_tick(tr: &Trial, device: &SimulatedElbow<'_>, theta_meas: f64, cs: &ControllerView, cmd: &ElbowCommand, in_traj: bool,
                  tau_act: f64) -> ElbowTick {
        let (x, emg) = (device.exosuit(), device.emg());
        ElbowTick {
            rep: tr.cur_rep,
            phase: cs.phase.code(),
            in_trajectory: in_traj,
            theta_meas_rad: theta_meas,
            theta_ref_rad: cs.theta_d_rad,
            theta_target_rad: cs.theta_ref_rad,
            tau_ref_tot_n_m: cs.tau_ref_tot_nm,
            tau_ref_fes_n_m: cs.tau_ref_fes_nm,
            tau_ref_exo_n_m: cs.tau_ref_exo_nm,
            tau_exo_n_m: x.elbow_torque_nm,
            tau_spasm_n_m: device.involuntary_torque_nm(),
            tau_m_exo_n_m: cs.tau_m_exo_nm,
            tau_m_fes_n_m: cs.tau_m_fes_nm,
            gain_fes: cs.gain_fes,
            pw_offset_us: cs.pw_offset_us,
            tension_n: x.tension_n,
            load_cell_n: x.load_cell_n,
            slack: x.slack,
            motor_cmd_rad_s: cmd.motor_velocity_rad_s,
            motor_enabled: device.motor_enabled(),
            motor_torque_n_m: x.motor_torque_nm,
            motor_speed_rad_s: x.motor_speed_rad_per_s,
            motor_power_w: x.motor_power_w,
            emg_uv: emg.emg_uv,
            emg_available: emg.available,
            fault_code: cs.fault.map_or(0, |c| c.code()),
            ..Self::plant_tick(device, Segment::Trial, cmd.pw_us, tau_act)
        }
    }

    /// Stop conditions: `post_fault_s` after a latched fault (stop, or the operator clears it and
    /// the trial resumes with the next repetition), all repetitions done, or a repetition that
    /// took longer than `max_rep_s`.
    #[inline]
    fn stop_check(&self, tr: &mut Trial, ctl: &mut ElbowController, cs: &ControllerView, device: &mut SimulatedElbow<'_>,
                  summary: &mut ElbowSummary, sink: &mut dyn ElbowSink) -> Next {
        let spec = &self.spec;
        let t = device.time_s();
        if tr.fault_at.is_finite() {
            if t - tr.fault_at < spec.post_fault_s - 0.5 * self.plant.dt_s {
                return Next::Tick;
            }
            summary.n_faults += 1;
            if summary.fault_code == 0 {
                summary.fault_code = cs.fault.map_or(0, |c| c.code());
                summary.fault_t_s = tr.fault_at;
            }
            if !(spec.resume_after_fault && summary.n_faults < spec.max_faults) {
                summary.end = SessionEnd::Fault;
                return Next::Stop;
            }
            // the operator clears the fault; the interrupted repetition is reported
            if tr.rep_open {
                Self::report_rep(tr, t, cs.gain_fes_next, cs.pw_offset_us, false, sink);
                tr.next_rep = tr.cur_rep + 1;
            }
            for e in ctl.reset_fault().as_slice() {
                Self::record_controller_event(tr, e, sink);
            }
            device.relax();
            tr.was_attempting = false;
            tr.fault_at = f64::NAN;
            tr.prev_phase = Phase::Break;
            tr.rep_started = t;
            self.start_break(tr, ctl, t);
            Next::Tick
        } else if tr.all_done {
            tr.trial_end_t = t;
            Next::Stop
        } else if t - tr.rep_started > spec.max_rep_s && t - tr.break_start > spec.max_rep_s {
            summary.end = SessionEnd::Timeout;
            Next::Stop
        } else {
            Next::Tick
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_order_is_balanced_and_seeded() {
        let a = angle_order(30, &mut Rng::new(3));
        let b = angle_order(30, &mut Rng::new(3));
        let c = angle_order(30, &mut Rng::new(4));
        assert_eq!(a[..30], b[..30]);
        assert_ne!(a[..30], c[..30]);
        assert_eq!(a[..30].iter().filter(|&&x| x == 90).count(), 15);
        assert_eq!(a[..30].iter().filter(|&&x| x == 60).count(), 15);
    }

    #[test]
    fn biceps_moment_arm_shape() {
        let mut spec = ElbowSessionSpec::for_study(0, 5, Condition::Hybrid, 2);
        spec.biceps_moment_arm_ext_m = 0.022;
        let s = ElbowSession::new(spec).unwrap();
        assert!((s.biceps_moment_arm_m(0.0) - 0.022).abs() < 1e-12);
        assert!((s.biceps_moment_arm_m(0.5) - (0.022 + 0.018 * crate::math::sin(0.5))).abs() < 1e-12);
        assert!((s.biceps_moment_arm_m(core::f64::consts::FRAC_PI_2) - 0.040).abs() < 1e-12);
        assert!((s.biceps_moment_arm_m(2.0) - 0.040).abs() < 1e-12);
    }

    fn short(cond: Condition) -> ElbowSessionSpec {
        ElbowSessionSpec::for_study(1, 5, cond, 2)
    }

    #[test]
    fn session_is_deterministic_and_within_hardware_limits() {
        let s = ElbowSession::new(short(Condition::Hybrid)).unwrap();
        let mut a = VecElbowSink::default();
        let mut b = VecElbowSink::default();
        let sa = s.run(&mut a);
        let sb = s.run(&mut b);
        // bit-identical (NaN fields make `==` false, so compare the exact printed values)
        assert_eq!(std::format!("{sa:?}"), std::format!("{sb:?}"));
        assert_eq!(std::format!("{:?}", a.ticks), std::format!("{:?}", b.ticks));
        assert_eq!(sa.end, SessionEnd::Completed);
        assert_eq!(a.reps.len(), 2);
        for t in &a.ticks {
            assert!(t.pw_cmd_us >= 0.0 && t.pw_cmd_us <= PW_LIMIT_US && t.pw_stim_us <= PW_LIMIT_US);
            assert!(t.motor_torque_n_m.abs() <= 9.0 + 1e-9);
        }
        // the summary-only sink sees the same repetitions
        let mut c = SummarySink::default();
        assert_eq!(std::format!("{:?}", s.run(&mut c)), std::format!("{sa:?}"));
        assert_eq!(std::format!("{:?}", c.reps), std::format!("{:?}", a.reps));
    }

    /// The train factor of `fes_train_cv`: the calibration's PW schedule is open loop, so the
    /// muscle force of a session with scatter equals that without bit for bit, and the torque
    /// ratio of the two is the factor itself — constant within each train, lognormal across the
    /// 19 trains that make force with mean 1 and the given CV (σ = sqrt(ln(1 + CV²)); bounds at
    /// ≈ 3 standard errors of 19 draws).
    #[test]
    fn fes_train_scatter_is_one_lognormal_factor_per_train() {
        let run = |cv: f64| {
            let mut spec = ElbowSessionSpec::for_study(0, 2, Condition::Fes, 0);
            spec.post_test = false;
            spec.record_calibration_ticks = true;
            spec.fes_train_cv = cv;
            let mut sink = VecElbowSink::default();
            ElbowSession::new(spec).unwrap().run(&mut sink);
            sink.ticks
        };
        let (plain, scattered) = (run(0.0), run(0.2));
        assert_eq!(plain.len(), scattered.len());
        let mut factors = std::vec::Vec::new();
        let mut current: std::vec::Vec<f64> = std::vec::Vec::new();
        for (a, b) in plain.iter().zip(&scattered) {
            assert_eq!(a.force_n.to_bits(), b.force_n.to_bits(), "the muscle must not see the scatter");
            if a.pw_stim_us > 0.0 && a.force_n > 1.0 {
                current.push(b.tau_fes_n_m / a.tau_fes_n_m);
            } else if a.pw_stim_us == 0.0 && !current.is_empty() {
                let (lo, hi) = current.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
                assert!(hi - lo < 1e-12 * hi, "factor changed within a train: {lo} … {hi}");
                factors.push(current[0]);
                current.clear();
            }
        }
        // one per level that makes force: 140 … 500 µs (below pd0 = 131.4 µs there is none)
        assert_eq!(factors.len(), 19, "one factor per calibration level with force");
        let sigma = crate::math::sqrt(crate::math::log1p(0.04));
        let logs: std::vec::Vec<f64> = factors.iter().map(|f| crate::math::log(*f)).collect();
        let n = logs.len() as f64;
        let mean = logs.iter().sum::<f64>() / n;
        let sd = crate::math::sqrt(logs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0));
        assert!((mean + 0.5 * sigma * sigma).abs() < 3.0 * sigma / crate::math::sqrt(n), "mean log {mean}");
        assert!(sd > 0.6 * sigma && sd < 1.4 * sigma, "sd of log {sd} vs sigma {sigma}");
    }

    #[test]
    fn nan_angle_latches_the_safe_state() {
        let mut spec = short(Condition::Hybrid);
        spec.faults.nan_angle_at_s = 4.0;
        let s = ElbowSession::new(spec).unwrap();
        let mut sink = VecElbowSink::default();
        let sum = s.run(&mut sink);
        assert_eq!(sum.end, SessionEnd::Fault);
        assert_eq!(sum.fault_code, 1);
        let tf = sum.fault_t_s;
        assert!((tf - sum.t_trial_start_s - 4.0).abs() < 2.5e-3, "fault at {tf}");
        for t in sink.ticks.iter().filter(|t| t.t_s > tf + 1e-9) {
            assert_eq!(t.pw_cmd_us, 0.0);
            assert_eq!(t.fault_code, 1);
        }
        assert!(sink.events.iter().any(|e| e.code == ElbowEventCode::Fault));
    }

    #[test]
    fn tuned_current_meets_the_thesis_rule() {
        // E-Sec 2.2.5: at the selected current, 250 µs holds the forearm at 90° (with the margin)
        let s = ElbowSession::new(short(Condition::Fes)).unwrap();
        let rest = Ding2007State::rest(&s.plant().muscle);
        let tau = s.steady_fes_torque_nm(&rest, 250.0, s.current_amp());
        let need = s.spec().current_margin * s.subject().arm().gravity_torque(core::f64::consts::FRAC_PI_2);
        assert!((tau / need - 1.0).abs() < 1e-6, "{tau} vs {need}");
    }
}
