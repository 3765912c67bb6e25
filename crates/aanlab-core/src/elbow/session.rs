//! The closed elbow loop at 1 kHz: one subject, one condition, the thesis protocol (E-Sec 3.1).
//!
//! A session couples every elbow model with the device controller, the way the hardware did:
//! ```text
//! sensors (IMU θ, θ̇; load cell; motor CAN feedback; stimulator EMG + ack)      ← plant state
//!   → ElbowController::step (supervisor checks, estimation, state machine, E-Eq 2.1–2.14)
//!   → stimulator (40 Hz pulses, PW of the last received command, current per subject)
//!   → Ding 2007 biceps (force) × biceps moment arm r(θ) = FES torque
//!   → subject (relaxed tone torque, isometric intention attempts → EMG activation)
//!   → EMG channel (blanked while stimulating and ≈ 3 s after)
//!   → exosuit (velocity loop, Bowden cable that only pulls, load cell)
//!   → arm (E-Eq 2.9) → record
//! ```
//! Segments of a session: **calibration** (E-Sec 2.2.5: PW sweep 20…500 µs, exosuit not worn,
//! fit of a, b, c of E-Eq 2.6), the **trial** (`n_reps` flexions, 60°/90° in a seeded random
//! order, θ_ref set to the requested angle whatever the subject triggered, E-Sec 3.1), and the
//! **post-trial test** (one 500-µs train from rest, measured like the calibration, for the
//! fatigue index of E-Eq 3.2). Every session starts from a rested muscle: "full recovery between
//! conditions" is a new session.
//!
//! Fault injection ([`FaultSpec`](crate::elbow::session::FaultSpec)) exercises the supervisor: a NaN IMU angle, a stuck load cell, a
//! lost stimulator link, a detached (always slack) cable, a spasm during flexion. After a latched
//! fault the session runs `post_fault_s` more (to record the release) and stops.
//!
//! Choices that are ours (the thesis is silent; all *chosen*):
//! - biceps moment arm `r(θ) = r_ext + (r_peak − r_ext) sin θ` (θ ≤ 90°), `r_peak` beyond. The
//!   study default is constant, 4.0 cm (`r_ext = r_peak`), the moment arm the biceps muscle preset
//!   was scaled with ([`crate::elbow::ding2007::BICEPS_CALIBRATION_FORCE_N`]). Murray et al. 1995
//!   (J Biomech 28:513) show ≈ 2 cm at full extension; with that shape (`r_ext` = 0.022) the
//!   calibration, whose trains start from the extended arm, underestimates the mid-range FES torque
//!   by up to 45 % and every FES flexion overshoots — kept as an option, not the default;
//! - the subject starts an attempt 0.5 s after the thresholds are armed and retries 1.0 s after an
//!   attempt that triggered nothing; they relax as soon as the flexion starts;
//! - the stimulator keeps the last PW it received and stops on its own after 0.2 s without a
//!   command (a link watchdog);
//! - the exosuit cable starts with 2 N pretension in Exo/Hybrid; in FES it is left slack
//!   (modelled as detached: it transmits no force) with the motor off.
//!
//! - study defaults ([`ElbowSessionSpec::for_study`](crate::elbow::session::ElbowSessionSpec::for_study)): the muscle of [`study_muscle_spec`](crate::elbow::session::study_muscle_spec), the
//!   calibration timing of [`study_calibration_params`](crate::elbow::session::study_calibration_params), the controller limits of
//!   [`study_controller_params`](crate::elbow::session::study_controller_params), the current selected by the thesis' rule (`tune_current`);
//! - an idle muscle (no stimulation, force ≈ 0) is integrated in 50-ms steps (its fatigue states
//!   relax with time constants of tens of seconds), and the EMG channel is not simulated while the
//!   exosuit is off (calibration, post-test), where nobody reads it — only speed, no behaviour.
//!
//! Allocation-free: the loop allocates nothing; records go to an [`ElbowSink`](crate::elbow::session::ElbowSink) (the test
//! `tests/elbow_session_no_alloc.rs` counts allocations).
use crate::math::cold_path;
use crate::elbow::arm::{self, ArmInput, ArmParams, ArmState};
use crate::elbow::controller::{AngleHint, Condition, ElbowController, ElbowControllerParams, ElbowObs, EventKind, Phase};
use crate::elbow::ding2007::{self, AdvanceConsts, Ding2007Params, Ding2007Spec, Ding2007State, Pulse};
use crate::elbow::emg::{self, EmgState};
use crate::elbow::exosuit::{self, ExosuitOutput, ExosuitParams, ExosuitSpec, ExosuitState};
use crate::elbow::noise::Gauss;
use crate::elbow::fes_charge::{CalLevel, CalibrationParams, CalibrationSweep, FesCurve, MAX_CAL_LEVELS, PW_LIMIT_US};
use crate::elbow::subject::{self, IntentLevel, SubjectParams, SubjectSpec, SubjectState, VariabilitySpec};
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::rng::Rng;

/// Most repetitions a session can hold (the thesis: 30).
pub const MAX_REPS: usize = 256;

/// Segment of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Segment {
    /// Calibration sweep (exosuit not worn).
    Calibration,
    /// The repetitions.
    Trial,
    /// The post-trial 500-µs test (exosuit not involved).
    PostTest,
}

impl Segment {
    /// Stable code (0, 1, 2).
    pub fn code(self) -> u8 {
        match self {
            Segment::Calibration => 0,
            Segment::Trial => 1,
            Segment::PostTest => 2,
        }
    }
}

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
    /// Controller parameters; the arm (m, l_c, I) and the anchor geometry are overwritten with the
    /// subject's and the exosuit's (the device is set up for the wearer).
    pub controller: ElbowControllerParams,
    /// Calibration sweep; its arm is overwritten like the controller's.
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
    /// (0 = no force–velocity effect, the study default). [`BICEPS_V_MAX_M_PER_S`] = 10 optimal
    /// fibre lengths per second (Zajac 1989, Crit Rev Biomed Eng 17:359) × 0.116 m (biceps long
    /// head, Holzbaur, Murray & Delp 2005, Ann Biomed Eng 33:829) = 1.16 m/s turns it on. See
    /// [`force_velocity_factor`]. Off by default: with it the FES flexions fall short of the
    /// calibrated open-loop PW–torque curve (which comes from trains that end in the end stop),
    /// Compensation starts at repetition 1–2 on average in both FES conditions and the fatigue
    /// index (E-Eq 3.2) no longer separates them (default study: FES 1.5 %, Hybrid −0.5 %); the
    /// calibration and current selection would need revisiting together with it (not done).
    pub biceps_v_max_m_per_s: f64,
    /// Train-to-train scatter of the FES torque (coefficient of variation; 0 = none): every
    /// stimulation train (a run of ticks with PW > 0: a repetition, a calibration level, a
    /// 500-µs test) scales the biceps torque by its own factor, lognormal with mean 1 and this
    /// CV, from the session's seeded stream. It stands for what makes surface FES less
    /// repeatable than a model muscle — the muscle moving under the electrodes as the elbow
    /// flexes, skin impedance, recruitment order — which the thesis names (E-Sec 5.1.1, E-Fig 5.1:
    /// FES "sometimes overshooting and sometimes being incapable") but does not quantify. Its
    /// order: trial-to-trial CVs of electrically evoked torque of 5–8 % for isometric test–retest
    /// of the knee extensors (evoked twitch peak torque, 20–115° of knee angle; interday). The
    /// study uses [`STUDY_FES_TRAIN_CV`] (0, and why).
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

/// Requested-angle order of a subject: `n_reps` entries, half 60° and half 90° (the extra one 60°
/// when odd), shuffled by Fisher–Yates with `rng`.
pub fn angle_order(n_reps: u32, rng: &mut Rng) -> [u8; MAX_REPS] {
    let n = (n_reps as usize).min(MAX_REPS);
    let mut a = [60u8; MAX_REPS];
    for (i, x) in a.iter_mut().enumerate().take(n) {
        *x = if i < n / 2 { 90 } else { 60 };
    }
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        a.swap(i, j);
    }
    a
}

/// Maximum shortening velocity of the biceps, m/s: 10 l0/s (Zajac 1989) × l0 = 0.116 m
/// (Holzbaur et al. 2005, biceps long head).
pub const BICEPS_V_MAX_M_PER_S: f64 = 1.16;

/// Hill-type force–velocity factor f_v(v) of the stimulated biceps, applied where the Ding force
/// becomes elbow torque (the Ding model is isometric). `v` is the shortening speed (m/s, > 0
/// shortening, i.e. flexing), `v_max` the maximum shortening speed.
/// - shortening: Hill 1938 (Proc R Soc B 126:136) hyperbola f_v = (1 − v/v_max)/(1 + v/(k v_max))
///   with k = a/F0 = 0.25 (the curvature Hill reported and e.g. Zajac 1989 uses), 0 at v ≥ v_max;
/// - lengthening (v < 0): f_v = 1 + 0.8 x/(x + 0.16), x = −v/v_max (*chosen* form): it rises to the
///   ≈ 1.8 F0 plateau of eccentric force (Katz 1939, J Physiol 96:45) and has the same slope at
///   v = 0 as the shortening branch (0.8/0.16 = (1 + 1/k) = 5), so f_v is C¹.
/// The factor makes a fast FES flexion weaker and a falling arm meet more muscle resistance, i.e.
/// it damps the arm (the undamped Ding torque let it ring after an FES flexion).
#[inline]
pub fn force_velocity_factor(v_m_per_s: f64, v_max_m_per_s: f64) -> f64 {
    const K: f64 = 0.25;
    let x = v_m_per_s / v_max_m_per_s;
    if !x.is_finite() {
        return 1.0;
    }
    if x >= 0.0 {
        if x >= 1.0 { 0.0 } else { (1.0 - x) / (1.0 + x / K) }
    } else {
        let xl = -x;
        1.0 + 0.8 * xl / (xl + 0.16)
    }
}

/// Controller parameters of the study: the controller defaults with the motor velocity reference
/// limited to 8 rad/s (*chosen*; the default 30 rad/s lets the admittance integrator, wound up
/// while the cable is slack after an extension, reel in at up to 0.5 m/s and snap the cable taut
/// — a load-cell overload or velocity fault in the integrated loop; 8 rad/s at the 17.5 mm pulley
/// is 0.14 m/s, ≈ 3× the cable speed of the fastest 3-s minimum-jerk flexion).
///
/// The supervisor's angle range is widened to 160° (*chosen*): the arm model's soft end-stop at
/// 145° lets an arm that FES flexes past 90° (where gravity stops opposing it) penetrate ≈ 10°,
/// which the default 150° turns into an angle fault in most FES repetitions.
pub fn study_controller_params() -> ElbowControllerParams {
    ElbowControllerParams { motor_velocity_max_rad_s: 8.0, theta_max_rad: 160f64.to_radians(), ..ElbowControllerParams::default() }
}

/// Biceps model of the study: the biceps preset with the Ding 2003 fatigue rates off and the
/// Riener–Veltink 1998 fitness state on, with a slow recovery, a fatigue term quadratic in the
/// muscle's relative intensity, and recruitment layers (only the motor units a PW recruits fatigue).
///
/// - Why RV98 and not D03: over this protocol the D03 states alone make the stimulated biceps
///   *stronger* (τ1 grows faster than A falls; see [`crate::elbow::ding2007`]).
/// - `T_rec = 600 s` (*chosen within a cited range*): recovery from FES-induced fatigue takes
///   minutes to tens of minutes, not the 50 s of the generic RV98 default (which let the muscle
///   recover most of each flexion's fatigue during the next Break, so nothing accumulated over the
///   5-min trial). Bounds: D03's recovery time constant of the FES fatigue states, τfat = 127 s
///   (quadriceps), and the recovery rates fitted by Frey-Law, Looft & Heitsman 2012 (J Biomech
///   45:1803, three-compartment model) of R = 0.0182 s⁻¹ (ankle, 1/R = 55 s) to R = 0.00168 s⁻¹
///   (shoulder, 1/R = 595 s); the thesis itself let the subjects rest ≥ 2 h between conditions
///   "to avoid fatigue" (E-Sec 3.1). 600 s is the slow (upper-limb) end of that range.
/// - `T_fat = 30 s`: RV98's own value for electrically stimulated muscle (as used by cocofest). The
///   subject's fatigue-rate factor divides it. Not fitted: with the layers below, RV98's value
///   gives the thesis' FES-only fatigue.
/// - Recruitment layers, `fitness_layers = 4` ([`Ding2007Spec::fitness_layers`]): surface FES
///   recruits a spatially fixed set of motor units, more as the PW grows, and only those fatigue;
///   the 500-µs test of E-Eq 3.2 also reaches deeper, fresher units. K = 4, 6 and 8 give the same
///   study within about 0.5 points (seeds 0–7; K = 8: 25.0 / 6.8 %, onsets 5.2 / 10.6), so the
///   cheapest stands for the continuum (the layers cost ≈ 5 % of the hybrid tick, K = 8 ≈ 8 %).
/// - Fatigue term `(μmin − μ_k) φ_k r^(n−1) xⁿ/T_fat` with `fitness_activation_exponent` n = 2
///   (*chosen*; RV98: 1), i.e. φ_k r x²: a recruited unit fatigues with its own activation x
///   times the muscle's relative intensity r x — fatigue grows more than linearly with
///   intensity, as the intensity–endurance
///   curves of muscle do (Rohmert 1960; Frey-Law & Avin 2010, Ergonomics 53:109: endurance time
///   falls as a power of the relative intensity). The FES-only PW is only a little above the
///   Hybrid's (seed 0, subject 6, 90° flexions: mean 192 against 168 µs), so the units alone do not
///   separate the two conditions; the intensity term does.
/// - Measured, means over seeds 0–7 (`aanlab elbow cohorts --seeds 0-7`; thesis in brackets):
///   fatigue FES-only 24.9 % (22.37), Hybrid 7.3 % (6.89), reduction of the means 69 % (69);
///   onset FES-only rep 5.6 (5.5), Hybrid 10.9 (14.5); lowest GainFES 0.64 (0.61). Per seed
///   FES-only 14.4–36.1 %, Hybrid 5.2–10.5 %. Variants (same seeds): one pool (K = 1, the study
///   muscle before the layers): 21.1 / 6.2 %, onsets 14.0 / 18.3 — the contrast but not the early
///   FES-only onset, because the calibrated curve leaves the first flexions a 2–9 % torque margin
///   that a whole-muscle fatigue of the order of the 500-µs index uses up only after a dozen
///   flexions, while the recruited units fatigue faster than the index shows. Layers with RV98's
///   linear term (n = 1, T_fat = 80 s, K = 8): 21.2 / 11.2 %, onsets 7.0 / 11.4 — the onset but
///   half the contrast. Only layers and the intensity exponent together give both.
pub fn study_muscle_spec() -> Ding2007Spec {
    Ding2007Spec {
        fitness_enabled: true,
        fatigue_rate_scale: 0.0,
        fitness_t_fat_s: STUDY_FITNESS_T_FAT_S,
        fitness_t_rec_s: STUDY_FITNESS_T_REC_S,
        fitness_activation_exponent: STUDY_FITNESS_ACTIVATION_EXPONENT,
        fitness_layers: STUDY_FITNESS_LAYERS,
        ..Ding2007Spec::biceps()
    }
}

/// Recruitment layers K of the study muscle's fitness (see [`study_muscle_spec`]).
pub const STUDY_FITNESS_LAYERS: u32 = 4;
/// RV98 fitness fatigue time constant of the study muscle, s (see [`study_muscle_spec`]).
pub const STUDY_FITNESS_T_FAT_S: f64 = 30.0;
/// Exponent n of the activation in the study muscle's fitness fatigue term (see [`study_muscle_spec`]).
pub const STUDY_FITNESS_ACTIVATION_EXPONENT: f64 = 2.0;
/// Train-to-train CV of the study's FES torque (see [`ElbowSessionSpec::fes_train_cv`]): 0, no
/// scatter. Measured over the studies of seeds 0–7 (`aanlab elbow cohorts`, the study config key
/// `fes_train_cv`) with the one-pool muscle of before the recruitment layers: with CV 0.08 the
/// fatigue onsets came close to the thesis' (FES rep 6.0 against 5.5, Hybrid 10.2 against 14.5;
/// without scatter 14.0 and 18.3), but every 500-µs test train of
/// E-Eq 3.2 gets its own factor, so the per-subject fatigue index carries ≈ 11 points of noise:
/// FES 18.5 %, Hybrid 9.7 % (thesis 22.37 / 6.89 %), reduction of the means 34 % (thesis 69 %).
/// CV 0.04: onsets 11.9 / 15.8, fatigue 19.8 / 7.7 %. The thesis' clear fatigue contrast *and*
/// early FES onset are not both reproduced by random per-train scatter, so the study leaves it off.
pub const STUDY_FES_TRAIN_CV: f64 = 0.0;
/// RV98 fitness recovery time constant of the study muscle, s (see [`study_muscle_spec`]).
pub const STUDY_FITNESS_T_REC_S: f64 = 600.0;

/// Calibration sweep of the study: the default schedule (20…500 µs in 20 µs steps) with 1-s trains
/// and 4-s rests (*chosen*: 25 × 5 s ≈ 2 min as in E-Sec 2.2.5, at a 20 % duty cycle, so that the
/// calibration — whose 500-µs level is τ_pre of E-Eq 3.2 — does not itself fatigue the muscle much;
/// the arm reaches its peak torque within the first 0.5 s of a train).
pub fn study_calibration_params() -> CalibrationParams {
    CalibrationParams { stim_s: 1.0, rest_s: 4.0, ..CalibrationParams::default() }
}

impl ElbowSessionSpec {
    /// Study defaults for subject `index` (0–5) of E-Table 3.1 under `condition`: the subject's
    /// variability drawn from `study_seed` split by subject (the same person in every condition),
    /// the angle order drawn per subject, noise streams split per subject and condition.
    pub fn for_study(study_seed: u64, index: usize, condition: Condition, n_reps: u32) -> Self {
        let root = Rng::new(study_seed);
        let mut subj_rng = root.split(index as u64);
        let subject = SubjectSpec::draw(index, &VariabilitySpec::default(), &mut subj_rng);
        let mut order_rng = root.split(1000 + index as u64);
        let cond_code = match condition {
            Condition::Exo => 0u64,
            Condition::Fes => 1,
            Condition::Hybrid => 2,
        };
        let seed = root.split(2000 + 10 * index as u64 + cond_code).next_u64();
        Self {
            subject,
            condition,
            n_reps,
            angles_deg: angle_order(n_reps, &mut order_rng),
            seed,
            muscle: study_muscle_spec(),
            exosuit: ExosuitSpec::default(),
            controller: study_controller_params(),
            calibration: study_calibration_params(),
            run_calibration: true,
            fes_curve_abc: [0.03, 0.023, 0.01],
            post_test: true,
            stim_frequency_hz: 40.0,
            biceps_moment_arm_ext_m: 0.040,
            biceps_moment_arm_peak_m: 0.040,
            biceps_v_max_m_per_s: 0.0,
            fes_train_cv: STUDY_FES_TRAIN_CV,
            attempt_delay_s: 0.5,
            retry_pause_s: 1.0,
            stim_watchdog_s: 0.2,
            pretension_n: 2.0,
            max_rep_s: 120.0,
            post_fault_s: 2.0,
            faults: FaultSpec::default(),
            resume_after_fault: false,
            max_faults: 30,
            tune_current: true,
            current_margin: 1.05,
            record_calibration_ticks: false,
            record_every: 1,
        }
    }
}

/// One control tick (SI; PW in µs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ElbowTick {
    /// Session time, s.
    pub t_s: f64,
    /// [`Segment::code`].
    pub segment: u8,
    /// Repetition (1-based; 0 before the first flexion and outside the trial).
    pub rep: u32,
    /// [`Phase::code`] of the controller after this tick's step (calibration / post-test: 0).
    pub phase: u8,
    /// Inside the 3-s minimum-jerk window of a flexion (E-Sec 3.2.1).
    pub in_trajectory: bool,
    /// True elbow angle, rad.
    pub theta_rad: f64,
    /// True elbow velocity, rad/s.
    pub theta_dot_rad_s: f64,
    /// Angle the controller read (NaN under the NaN-angle fault), rad.
    pub theta_meas_rad: f64,
    /// Reference angle θ_d (minimum-jerk, E-Eq 2.13), rad.
    pub theta_ref_rad: f64,
    /// Target of the repetition θ_ref, rad (NaN in Break before the first).
    pub theta_target_rad: f64,
    /// τ_ref^tot (E-Eq 2.2), N·m.
    pub tau_ref_tot_n_m: f64,
    /// τ_ref^FES, N·m.
    pub tau_ref_fes_n_m: f64,
    /// τ_ref^exo, N·m.
    pub tau_ref_exo_n_m: f64,
    /// Dynamic Arm Module on the true kinematics, I θ̈ + m g l_c sin θ, N·m.
    pub tau_act_n_m: f64,
    /// True FES torque (force × biceps moment arm), N·m.
    pub tau_fes_n_m: f64,
    /// True exosuit torque on the elbow, N·m.
    pub tau_exo_n_m: f64,
    /// Voluntary (tone) torque of the subject, N·m.
    pub tau_vol_n_m: f64,
    /// Involuntary (spasm) torque, N·m.
    pub tau_spasm_n_m: f64,
    /// τ_m^exo estimated by the controller (E-Eq 2.4), N·m.
    pub tau_m_exo_n_m: f64,
    /// τ_m^FES estimated by the controller (E-Eq 2.10), N·m.
    pub tau_m_fes_n_m: f64,
    /// PW commanded by the controller, µs.
    pub pw_cmd_us: f64,
    /// PW the stimulator is delivering, µs.
    pub pw_stim_us: f64,
    /// A pulse was delivered this tick.
    pub pulse: bool,
    /// Biceps force, N.
    pub force_n: f64,
    /// Ding fatigue state A, N/s.
    pub a_n_per_s: f64,
    /// Ding fatigue state τ1, s.
    pub tau1_s: f64,
    /// Ding fatigue state Km.
    pub km: f64,
    /// RV98 fitness μ (1 when off).
    pub fitness: f64,
    /// GainFES in use.
    pub gain_fes: f64,
    /// PW_offset, µs.
    pub pw_offset_us: f64,
    /// Cable tension, N.
    pub tension_n: f64,
    /// Load-cell reading, N.
    pub load_cell_n: f64,
    /// Cable slack.
    pub slack: bool,
    /// Motor velocity reference, rad/s.
    pub motor_cmd_rad_s: f64,
    /// Motor enabled.
    pub motor_enabled: bool,
    /// Motor output torque, N·m.
    pub motor_torque_n_m: f64,
    /// Motor output speed, rad/s.
    pub motor_speed_rad_s: f64,
    /// Motor mechanical power τ_m ω_m, W.
    pub motor_power_w: f64,
    /// Processed EMG, µV (0 when unavailable).
    pub emg_uv: f64,
    /// EMG available.
    pub emg_available: bool,
    /// Voluntary activation of the subject.
    pub activation: f64,
    /// Latched fault code (0 = none).
    pub fault_code: u8,
}

/// Per-repetition summary.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ElbowRep {
    /// Repetition, 1-based.
    pub rep: u32,
    /// Requested (pre-set) angle, deg.
    pub requested_deg: f64,
    /// Angle the EMG thresholds mapped to, deg (NaN if never triggered).
    pub triggered_deg: f64,
    /// Contraction attempts this repetition needed.
    pub attempts: u32,
    /// Start of the Break that led to this repetition, s.
    pub t_start_s: f64,
    /// Trigger time, s.
    pub t_trigger_s: f64,
    /// End (back in Break or stopped), s.
    pub t_end_s: f64,
    /// GainFES used in this flexion.
    pub gain_fes: f64,
    /// GainFES for the next flexion (E-Eq 2.12).
    pub gain_fes_next: f64,
    /// PW_offset after this repetition, µs.
    pub pw_offset_us: f64,
    /// DeltaPW of the Compensation phase, µs (0 if none).
    pub delta_pw_us: f64,
    /// Fatigue estimate k (E-Eq 2.11), NaN if not measured.
    pub fatigue_k: f64,
    /// The state machine entered Compensation.
    pub compensation: bool,
    /// PW reached 500 µs in Compensation.
    pub pw_saturated: bool,
    /// θ_ref reached (within the controller's tolerance).
    pub target_reached: bool,
    /// RMSE of the angle over the trajectory window, deg.
    pub rmse_angle_deg: f64,
    /// RMSE of the torque (τ_act vs τ_ref^tot) over the trajectory window, N·m.
    pub rmse_torque_nm: f64,
    /// Largest commanded PW, µs.
    pub max_pw_us: f64,
    /// ∫|τ_m ω_m| dt over the trajectory window, J (E-Eq 3.3 before /mass).
    pub motor_work_j: f64,
    /// ∫|τ_m ω_m| dt over the whole repetition, J.
    pub motor_work_total_j: f64,
    /// The repetition ended normally (back to Break).
    pub complete: bool,
    /// Samples in the trajectory window.
    pub traj_n: u64,
    /// Angle sums over the trajectory window (x = θ_d reference, y = θ actual, rad): Σx, Σy, Σx², Σy², Σxy —
    /// RMSE and R² over several repetitions follow exactly from them (E-Sec 3.2.1).
    pub angle_sums: [f64; 5],
    /// Torque sums (x = τ_ref^tot, y = τ_act, N·m), as `angle_sums`.
    pub torque_sums: [f64; 5],
}

/// Kinds of [`ElbowEventRecord`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElbowEventCode {
    /// State-machine transition: a = from, b = to ([`Phase::code`]).
    Phase = 1,
    /// Intention: a = triggered angle (rad), b = target (rad), c = EMG peak / EMG_mean.
    Intention = 2,
    /// Fatigue estimate: a = k, b = τ_m^FES, c = τ_ref^FES.
    Fatigue = 3,
    /// No fatigue estimate (not quasi-static).
    FatigueNotMeasured = 4,
    /// Gain update: a = old, b = new.
    GainUpdate = 5,
    /// PW offset: a = DeltaPW, b = new PW_offset.
    PwOffset = 6,
    /// PW saturated at 500 µs.
    PwSaturated = 7,
    /// Compensation timed out.
    TargetNotReached = 8,
    /// Extension timed out.
    ExtensionTimeout = 9,
    /// Fault latched: a = fault code.
    Fault = 10,
    /// Calibration done: a, b, c of E-Eq 2.6.
    CalibrationDone = 11,
    /// Post-test done: a = τ_pre, b = τ_post (N·m).
    PostTest = 12,
    /// Subject attempt: a = requested deg, b = aimed EMG ratio.
    Attempt = 13,
    /// Injected fault begins: a = which (1 NaN angle, 2 stuck load cell, 3 lost stimulator,
    /// 4 slack cable, 5 spasm).
    Injected = 14,
}

/// A timestamped event (state-machine transitions, estimates, faults, session milestones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowEventRecord {
    /// Session time, s.
    pub t_s: f64,
    /// [`Segment::code`].
    pub segment: u8,
    /// Repetition (1-based, 0 outside).
    pub rep: u32,
    /// Kind.
    pub code: ElbowEventCode,
    /// Value a (see [`ElbowEventCode`]).
    pub a: f64,
    /// Value b.
    pub b: f64,
    /// Value c.
    pub c: f64,
}

/// Receives the records of a session.
pub trait ElbowSink {
    /// Every `record_every`-th tick (if [`ElbowSink::ticks_enabled`]).
    fn tick(&mut self, tick: &ElbowTick);
    /// After each repetition.
    fn rep(&mut self, rep: &ElbowRep);
    /// Every event.
    fn event(&mut self, event: &ElbowEventRecord);
    /// `false`: tick records are not even built (speed runs).
    fn ticks_enabled(&self) -> bool {
        true
    }
}

/// A sink that keeps nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NullElbowSink;

impl ElbowSink for NullElbowSink {
    fn tick(&mut self, _tick: &ElbowTick) {}
    fn rep(&mut self, _rep: &ElbowRep) {}
    fn event(&mut self, _event: &ElbowEventRecord) {}
    fn ticks_enabled(&self) -> bool {
        false
    }
}

/// A sink that keeps repetitions and events only (no ticks).
#[cfg(feature = "std")]
#[derive(Debug, Clone, Default)]
pub struct SummarySink {
    /// Repetitions.
    pub reps: std::vec::Vec<ElbowRep>,
    /// Events.
    pub events: std::vec::Vec<ElbowEventRecord>,
}

#[cfg(feature = "std")]
impl ElbowSink for SummarySink {
    fn tick(&mut self, _tick: &ElbowTick) {}
    fn rep(&mut self, rep: &ElbowRep) {
        self.reps.push(*rep);
    }
    fn event(&mut self, event: &ElbowEventRecord) {
        self.events.push(*event);
    }
    fn ticks_enabled(&self) -> bool {
        false
    }
}

/// A sink that keeps everything in vectors.
#[cfg(feature = "std")]
#[derive(Debug, Clone, Default)]
pub struct VecElbowSink {
    /// Ticks.
    pub ticks: std::vec::Vec<ElbowTick>,
    /// Repetitions.
    pub reps: std::vec::Vec<ElbowRep>,
    /// Events.
    pub events: std::vec::Vec<ElbowEventRecord>,
}

#[cfg(feature = "std")]
impl ElbowSink for VecElbowSink {
    fn tick(&mut self, tick: &ElbowTick) {
        self.ticks.push(*tick);
    }
    fn rep(&mut self, rep: &ElbowRep) {
        self.reps.push(*rep);
    }
    fn event(&mut self, event: &ElbowEventRecord) {
        self.events.push(*event);
    }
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
    subject: SubjectParams,
    arm: ArmParams,
    muscle: Ding2007Params,
    exo: ExosuitParams,
    ctrl: ElbowControllerParams,
    cal: CalibrationParams,
    dt_s: f64,
    pulse_period_ticks: u64,
    /// σ = sqrt(ln(1 + CV²)) of the lognormal train factor (0: no scatter).
    train_sigma: f64,
    current_amp: f64,
    /// Decay factors of the muscle's 1-tick step (precomputed once).
    muscle_k: AdvanceConsts,
    /// [`Self::fes_capacity_nm`] of the rested muscle (the same for every run; set by `new`).
    capacity_rested_nm: f64,
}

/// The few controller-state fields the session reads each tick (copying the whole state would cost).
#[derive(Debug, Clone, Copy)]
struct CtlView {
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
    fault: Option<crate::elbow::controller::FaultCode>,
}

impl CtlView {
    #[inline]
    fn of(s: &crate::elbow::controller::ElbowControllerState) -> Self {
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

/// Mutable plant state of a running session (Copy, on the stack).
#[derive(Debug, Clone, Copy)]
struct Plant {
    arm: ArmState,
    muscle: Ding2007State,
    exo: ExosuitState,
    exo_out: ExosuitOutput,
    emg: EmgState,
    emg_out: emg::EmgOutput,
    subj: SubjectState,
    /// (sin θ, cos θ) of `arm.theta_rad`, updated after every arm step (shared by the exosuit
    /// geometry, the arm's gravity torque and the Dynamic-Arm-Module torque of the records).
    sc: (f64, f64),
    stim_pw_us: f64,
    stim_since_cmd_s: f64,
    /// The current train's torque factor (see `ElbowSessionSpec::fes_train_cv`; 1 without scatter)
    /// and whether the stimulator delivered on the previous tick (a train starts on 0 → > 0).
    train_gain: f64,
    stim_was_on: bool,
    train_rng: Rng,
    train_gauss: Gauss,
    idle_s: f64,
    tick: u64,
    /// `tick mod pulse_period_ticks`, kept as a wrapping counter (no 64-bit division per tick).
    pulse_phase: u64,
    /// `tick` as f64 (exact below 2^53), so that `t_s = tick·dt` needs no integer conversion.
    tick_f: f64,
    t_s: f64,
}

/// PW (µs) the stimulator takes from a received command: `pw.clamp(0, PW_LIMIT_US)` if finite,
/// else 0 — written as comparisons (two on the usual in-range path instead of a finiteness test
/// and a clamp; the same value for every input, −0 and NaN included).
#[inline(always)]
fn stimulator_pw(pw: f64) -> f64 {
    if pw >= 0.0 {
        if pw <= PW_LIMIT_US {
            pw
        } else if pw < f64::INFINITY {
            PW_LIMIT_US
        } else {
            0.0
        }
    } else {
        0.0 // negative (clamped to 0), −∞ or NaN
    }
}


/// Integration step of an idle muscle, s (see `plant_step`).
const IDLE_STEP_S: f64 = 0.05;

/// Session time (s) from which the trial loop must evaluate its stop conditions: −∞ (every tick)
/// while a fault is latched or all repetitions are done, else a lower bound of the first time `t`
/// at which the timeout `t − rep_started > max_rep_s && t − break_start > max_rep_s` can hold
/// (1 µs-scale margin ≫ the rounding of those differences), so that the tick path has one
/// comparison instead of three. Recomputed whenever one of its inputs changes.
#[inline]
fn stop_check_from(fault_at: f64, rep_complete_all: bool, rep_started: f64, break_start: f64, max_rep_s: f64) -> f64 {
    if fault_at.is_finite() || rep_complete_all {
        return f64::NEG_INFINITY;
    }
    let latest = rep_started.max(break_start);
    latest + max_rep_s - 1e-6 * (1.0 + crate::math::fabs(latest) + max_rep_s)
}

/// Fit E-Eq 2.6 `τ = a / (c + exp(−b PW))` to calibration points by Levenberg–Marquardt on
/// (ln a, ln b, ln c) (so that a, b, c stay positive). Points with non-finite values are skipped.
/// Returns `(a, b, c, rms residual)` or `None` when fewer than 4 points or no convergence.
/// (The reference fit is SciPy `curve_fit` in `aanlab.elbow.calibration`; the tests compare.)
pub fn fit_fes_curve(pw_us: &[f64], tau_nm: &[f64]) -> Option<(f64, f64, f64, f64)> {
    let n = pw_us.len().min(tau_nm.len());
    let ok = |i: usize| pw_us[i].is_finite() && tau_nm[i].is_finite();
    let count = (0..n).filter(|&i| ok(i)).count();
    if count < 4 {
        return None;
    }
    // initial guess: saturation from the largest torque, half point where τ crosses half of it
    let mut tmax = 0.0f64;
    for i in 0..n {
        if ok(i) && tau_nm[i] > tmax {
            tmax = tau_nm[i];
        }
    }
    if !(tmax > 1e-6) {
        return None;
    }
    let mut pw_half = f64::NAN;
    for i in 0..n {
        if ok(i) && tau_nm[i] >= 0.5 * tmax {
            pw_half = pw_us[i];
            break;
        }
    }
    if !(pw_half > 0.0) {
        pw_half = 250.0;
    }
    let c0 = 0.01f64;
    let b0 = crate::math::log(1.0 / c0) / pw_half;
    let a0 = 1.02 * tmax * c0;
    let mut x = [crate::math::log(a0), crate::math::log(b0), crate::math::log(c0)];
    let cost = |x: &[f64; 3]| -> f64 {
        let (a, b, c) = (crate::math::exp(x[0]), crate::math::exp(x[1]), crate::math::exp(x[2]));
        let mut s = 0.0;
        for i in 0..n {
            if ok(i) {
                let r = a / (c + crate::math::exp(-b * pw_us[i])) - tau_nm[i];
                s += r * r;
            }
        }
        s
    };
    let mut f = cost(&x);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let (a, b, c) = (crate::math::exp(x[0]), crate::math::exp(x[1]), crate::math::exp(x[2]));
        let mut jtj = [[0.0f64; 3]; 3];
        let mut jtr = [0.0f64; 3];
        for i in 0..n {
            if !ok(i) {
                continue;
            }
            let e = crate::math::exp(-b * pw_us[i]);
            let d = c + e;
            let model = a / d;
            let r = model - tau_nm[i];
            // derivatives w.r.t. ln a, ln b, ln c
            let j = [model, a * e * pw_us[i] * b / (d * d), -a * c / (d * d)];
            for p in 0..3 {
                jtr[p] += j[p] * r;
                for q in 0..3 {
                    jtj[p][q] += j[p] * j[q];
                }
            }
        }
        let mut improved = false;
        for _ in 0..20 {
            let mut m = jtj;
            for p in 0..3 {
                m[p][p] += lambda * (jtj[p][p] + 1e-12);
            }
            let Some(dx) = solve3(m, [-jtr[0], -jtr[1], -jtr[2]]) else {
                lambda *= 10.0;
                continue;
            };
            let xn = [x[0] + dx[0], x[1] + dx[1], x[2] + dx[2]];
            let fn_ = cost(&xn);
            if fn_.is_finite() && fn_ < f {
                let rel = (f - fn_) / f.max(1e-300);
                x = xn;
                f = fn_;
                lambda = (lambda * 0.3).max(1e-12);
                improved = true;
                if rel < 1e-12 {
                    return finish(x, f, count);
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    finish(x, f, count)
}

fn finish(x: [f64; 3], f: f64, count: usize) -> Option<(f64, f64, f64, f64)> {
    let (a, b, c) = (crate::math::exp(x[0]), crate::math::exp(x[1]), crate::math::exp(x[2]));
    if a.is_finite() && b.is_finite() && c.is_finite() && f.is_finite() {
        Some((a, b, c, crate::math::sqrt(f / count as f64)))
    } else {
        None
    }
}

fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if !(d.abs() > 1e-300) || !d.is_finite() {
        return None;
    }
    let mut out = [0.0; 3];
    for k in 0..3 {
        let mut mk = m;
        for i in 0..3 {
            mk[i][k] = r[i];
        }
        out[k] = det(&mk) / d;
    }
    Some(out)
}

impl ElbowSession {
    /// Validate the spec and derive every model's parameters.
    pub fn new(spec: ElbowSessionSpec) -> Result<Self, ParamError> {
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
        for (f, v) in [("session.fes_curve_abc[0]", spec.fes_curve_abc[0]), ("session.fes_curve_abc[1]", spec.fes_curve_abc[1]),
                       ("session.fes_curve_abc[2]", spec.fes_curve_abc[2])] {
            positive(f, v, "> 0")?;
        }
        let subject = SubjectParams::new(spec.subject)?;
        let arm = *subject.arm();
        let mut m = spec.muscle;
        m.a_rest_n_per_s *= spec.subject.muscle_strength_scale;
        m.fatigue_rate_scale *= spec.subject.fatigue_rate_scale;
        if spec.subject.fatigue_rate_scale > 0.0 {
            m.fitness_t_fat_s /= spec.subject.fatigue_rate_scale;
        }
        let muscle = Ding2007Params::new(m)?;
        let exo = ExosuitParams::new(spec.exosuit)?;
        let a = arm.spec();
        let e = exo.spec();
        let mut ctrl = spec.controller;
        ctrl.arm_mass_kg = a.mass_kg;
        ctrl.arm_lc_m = a.lc_m;
        ctrl.arm_inertia_kgm2 = a.inertia_kg_m2;
        ctrl.g_m_s2 = a.gravity_m_per_s2;
        ctrl.anchor_prox_along_m = e.anchor_proximal_m;
        ctrl.anchor_prox_offset_m = e.anchor_proximal_offset_m;
        ctrl.anchor_dist_along_m = e.anchor_distal_m;
        ctrl.anchor_dist_offset_m = e.anchor_distal_offset_m;
        ctrl.motor_torque_limit_nm = ctrl.motor_torque_limit_nm.min(e.peak_torque_nm);
        ctrl.stim_frequency_hz = spec.stim_frequency_hz;
        let ctrl = ctrl.validated()?;
        let mut cal = spec.calibration;
        cal.dt_s = ctrl.dt_s;
        cal.arm_mass_kg = a.mass_kg;
        cal.arm_lc_m = a.lc_m;
        cal.arm_inertia_kgm2 = a.inertia_kg_m2;
        cal.g_m_s2 = a.gravity_m_per_s2;
        let cal = cal.validated()?;
        FesCurve::new(spec.fes_curve_abc[0], spec.fes_curve_abc[1], spec.fes_curve_abc[2], PW_LIMIT_US)?;
        let dt_s = ctrl.dt_s;
        let period = crate::math::round(1.0 / (spec.stim_frequency_hz * dt_s));
        let pulse_period_ticks = if period < 1.0 { 1 } else { period as u64 };
        in_range("session.current_margin", spec.current_margin, 0.1, 10.0, "in [0.1, 10]")?;
        let muscle_k = AdvanceConsts::new(&muscle, dt_s);
        let train_sigma = crate::math::sqrt(crate::math::log1p(spec.fes_train_cv * spec.fes_train_cv));
        let mut session = Self { spec, subject, arm, muscle, exo, ctrl, cal, dt_s, pulse_period_ticks, train_sigma,
                                 current_amp: subject.current_amp(), muscle_k, capacity_rested_nm: f64::NAN };
        let rest = Ding2007State::rest(&session.muscle);
        let mut tau_ref = f64::NAN;
        if spec.tune_current {
            let (amp, t) = session.tuning();
            session.current_amp = amp;
            tau_ref = t;
        }
        // F is linear in A·g(PW)·λ(I) (dF/dt = A g λ μ x(CN) − F/(τ1 + τ2 x), x independent of F),
        // so the rested 500-µs capacity is the tuning's rested 250-µs/λ = 1 torque scaled by the
        // drive ratio (equal to a fresh simulation up to rounding; one 2-s train less per session)
        let m = &session.muscle;
        let drive = |pw_us: f64, amp: f64| m.pw_factor(pw_us * 1e-6) * m.current_factor(amp);
        let d_ref = drive(250.0, m.spec().current_ref_amp);
        session.capacity_rested_nm = if tau_ref > 0.0 && tau_ref.is_finite() && d_ref > 0.0 {
            tau_ref * (drive(PW_LIMIT_US, session.current_amp) / d_ref)
        } else {
            session.fes_capacity_nm(&rest)
        };
        Ok(session)
    }

    /// The spec.
    pub fn spec(&self) -> &ElbowSessionSpec {
        &self.spec
    }

    /// The subject's parameters.
    pub fn subject(&self) -> &SubjectParams {
        &self.subject
    }

    /// Biceps moment arm r(θ), m (see the module docs).
    #[inline]
    pub fn biceps_moment_arm_m(&self, theta_rad: f64) -> f64 {
        let (r0, r1) = (self.spec.biceps_moment_arm_ext_m, self.spec.biceps_moment_arm_peak_m);
        if r0 == r1 || theta_rad <= 0.0 {
            r0
        } else if theta_rad >= core::f64::consts::FRAC_PI_2 {
            r1
        } else {
            r0 + (r1 - r0) * crate::math::sin(theta_rad)
        }
    }

    /// [`Self::biceps_moment_arm_m`] with `sin_theta = crate::math::sin(theta_rad)` given (the
    /// plant's cached sin θ; bit-identical result, one sine less per tick).
    #[inline]
    fn biceps_moment_arm_sin(&self, theta_rad: f64, sin_theta: f64) -> f64 {
        let (r0, r1) = (self.spec.biceps_moment_arm_ext_m, self.spec.biceps_moment_arm_peak_m);
        if r0 == r1 || theta_rad <= 0.0 {
            r0
        } else if theta_rad >= core::f64::consts::FRAC_PI_2 {
            r1
        } else {
            r0 + (r1 - r0) * sin_theta
        }
    }

    /// Stimulation current used (A): tuned (see `tune_current`) or the E-Table 3.1 value.
    pub fn current_amp(&self) -> f64 {
        self.current_amp
    }

    /// Steady isometric FES torque (N·m) at θ = 90° for a 2-s train of `pw_us` pulses at
    /// `current_amp` and the stimulation frequency, with the fatigue states of `state` frozen (A,
    /// τ1, Km, μ — μ enters through A_eff): the peak of the force over the last 0.5 s (fused
    /// tetanus) × r(90°). Integrated by [`ding2007::frozen_train_peak_n`] (F alone: the current
    /// tuning and the capacity tests of every session run it).
    pub fn steady_fes_torque_nm(&self, state: &Ding2007State, pw_us: f64, current_amp: f64) -> f64 {
        let Ok(pulse) = Pulse::new(pw_us.clamp(0.0, PW_LIMIT_US) * 1e-6, current_amp) else { return f64::NAN };
        let n = crate::math::ceil(2.0 / self.dt_s) as u64;
        let peak = ding2007::frozen_train_peak_n(&self.muscle, state, &self.muscle_k, pulse, self.pulse_period_ticks, n, n * 3 / 4);
        peak * self.biceps_moment_arm_m(core::f64::consts::FRAC_PI_2)
    }

    /// Isometric FES torque capacity at 500 µs and 90° of the muscle in `state` (model truth for
    /// the fatigue index, next to the thesis' kinematic estimate), N·m.
    pub fn fes_capacity_nm(&self, state: &Ding2007State) -> f64 {
        self.steady_fes_torque_nm(state, PW_LIMIT_US, self.current_amp)
    }

    /// The current (A) of the thesis' selection rule (see `tune_current`). The force of the Ding
    /// model is proportional to its recruitment factor λ(I), so λ* = margin · m g l_c / τ(λ = 1)
    /// and I = Is + atanh(λ*/norm − cr)/bs, clamped to the curve's range [0, 0.2] A.
    pub fn tuned_current_amp(&self) -> f64 {
        self.tuning().0
    }

    /// ([`Self::tuned_current_amp`], the rested torque τ(λ = 1) at 250 µs it is derived from).
    fn tuning(&self) -> (f64, f64) {
        let m = self.muscle.spec();
        let rest = Ding2007State::rest(&self.muscle);
        let tau_ref = self.steady_fes_torque_nm(&rest, 250.0, m.current_ref_amp);
        let need = self.spec.current_margin * self.arm.gravity_torque(core::f64::consts::FRAC_PI_2).abs();
        if !(tau_ref > 0.0) || !(need > 0.0) {
            return (self.subject.current_amp(), tau_ref);
        }
        let lambda = need / tau_ref;
        let norm = crate::math::tanh(m.recruit_slope_per_amp * (m.current_ref_amp - m.current_sat_amp)) + m.recruit_offset;
        let x = lambda * norm - m.recruit_offset;
        let x = x.clamp(-0.999_999, 0.999_999);
        let i = m.current_sat_amp + crate::math::atanh(x) / m.recruit_slope_per_amp;
        (i.clamp(0.0, 0.2), tau_ref)
    }

    /// One plant tick: stimulator, muscle, subject, EMG, exosuit (if `motor` is given; with the cable
    /// `geometry` (L, P) of the current angle if the caller has it), arm.
    /// Returns (τ_FES, pulse delivered, subject output). Always inlined: its three call sites
    /// (trial, sweeps, rest) pass constant `motor`/`spasm_nm`/`lost_stim` the compiler folds.
    #[inline(always)]
    fn plant_step(&self, pl: &mut Plant, pw_cmd: Option<f64>, motor: Option<(f64, bool)>,
                  geometry: Option<(f64, f64)>, spasm_nm: f64, lost_stim: bool) -> (f64, bool, subject::SubjectOutput) {
        let dt = self.dt_s;
        // stimulator: last received PW, watchdog when the link is lost
        if let Some(pw) = pw_cmd {
            if !lost_stim {
                pl.stim_pw_us = stimulator_pw(pw);
                pl.stim_since_cmd_s = 0.0;
            } else {
                cold_path();
                pl.stim_since_cmd_s += dt;
                if pl.stim_since_cmd_s >= self.spec.stim_watchdog_s {
                    pl.stim_pw_us = 0.0;
                }
            }
        }
        let stim_on = pl.stim_pw_us > 0.0;
        if stim_on && !pl.stim_was_on && self.train_sigma > 0.0 {
            // a new train: its torque factor, lognormal with mean 1 (E[e^{σz − σ²/2}] = 1)
            cold_path();
            let z = pl.train_gauss.next(&mut pl.train_rng);
            pl.train_gain = crate::math::exp(self.train_sigma * z - 0.5 * self.train_sigma * self.train_sigma);
        }
        pl.stim_was_on = stim_on;
        let pulse = if stim_on && pl.pulse_phase == 0 {
            Pulse::new(pl.stim_pw_us * 1e-6, self.current_amp).ok()
        } else {
            None
        };
        let force_before = pl.muscle.force_n;
        // An idle muscle (no pulse, CN, S and F negligible) only relaxes its fatigue states, whose
        // time constants are tens of seconds: integrate it in one step per IDLE_STEP_S instead of
        // every tick (an exact CN decay and one RK4 step, as `ding2007::advance`).
        let m = &pl.muscle;
        let idle = pulse.is_none() && m.pulse_sum < 1e-12 && m.cn < 1e-12 && m.force_n < 1e-9;
        if idle {
            pl.idle_s += dt;
            if pl.idle_s >= IDLE_STEP_S - 0.5 * dt {
                ding2007::advance(&self.muscle, &mut pl.muscle, pl.idle_s);
                pl.idle_s = 0.0;
            }
        } else {
            if pl.idle_s > 0.0 {
                cold_path();
                ding2007::advance(&self.muscle, &mut pl.muscle, pl.idle_s);
                pl.idle_s = 0.0;
            }
            ding2007::step_with(&self.muscle, &mut pl.muscle, &self.muscle_k, pulse);
        }
        // force → elbow torque: F · f_v(shortening speed r θ̇) · r(θ)
        let r = self.biceps_moment_arm_sin(pl.arm.theta_rad, pl.sc.0);
        let fv = if self.spec.biceps_v_max_m_per_s > 0.0 && force_before > 0.0 {
            force_velocity_factor(r * pl.arm.theta_dot_rad_per_s, self.spec.biceps_v_max_m_per_s)
        } else {
            1.0
        };
        let tau_fes = force_before * fv * r * pl.train_gain;
        let so = subject::step(&self.subject, &mut pl.subj, dt);
        if motor.is_some() {
            pl.emg_out = emg::step(self.subject.emg(), &mut pl.emg, so.activation, stim_on, dt);
        } else {
            // calibration / post-test: nobody reads the EMG; keep only the stimulation clock
            // that decides when the stimulator delivers EMG again (≈ 3 s after stimulation).
            // `pl.emg_out` stays at its default (see `clear_outputs`)
            pl.emg.time_since_stim_s = if stim_on { 0.0 } else { pl.emg.time_since_stim_s + dt };
        }
        let tau_exo = match motor {
            Some((w, en)) => {
                let input = exosuit::ExosuitInput {
                    speed_ref_rad_per_s: w,
                    enabled: en,
                    theta_rad: pl.arm.theta_rad,
                    theta_dot_rad_per_s: pl.arm.theta_dot_rad_per_s,
                };
                // `pl.sc` is `crate::math::sincos(θ)` here (NaN for a non-finite θ, which
                // `step_sc` takes as θ = 0)
                let geometry = match geometry {
                    Some(g) => g,
                    None => self.exo.geometry_or_rest_sc(pl.sc.0, pl.sc.1),
                };
                pl.exo_out = exosuit::step_geometry(&self.exo, &mut pl.exo, &input, dt, geometry);
                pl.exo_out.elbow_torque_nm
            }
            None => 0.0, // exosuit not worn: `pl.exo_out` stays at its default (see `clear_outputs`)
        };
        let input = ArmInput {
            fes_torque_nm: tau_fes,
            exo_torque_nm: tau_exo,
            voluntary_torque_nm: so.voluntary_torque_nm,
            external_torque_nm: spasm_nm,
        };
        arm::step_sin(&self.arm, &mut pl.arm, &input, dt, pl.sc.0);
        // without the exosuit (calibration, rest, post-test) only sin θ is read: `elementary::sin`
        // is bit-identical to `crate::math::sincos(θ).0` (same kernels) and skips the cosine; cos θ is
        // refreshed when the exosuit is donned (see `run`)
        pl.sc = if motor.is_some() { crate::math::sincos(pl.arm.theta_rad) } else { (crate::math::sin(pl.arm.theta_rad), f64::NAN) };
        pl.tick += 1;
        pl.pulse_phase += 1;
        if pl.pulse_phase == self.pulse_period_ticks {
            pl.pulse_phase = 0;
        }
        pl.tick_f += 1.0;
        pl.t_s = pl.tick_f * dt;
        (tau_fes, pulse.is_some(), so)
    }

    /// Reset the exosuit and EMG outputs before a segment without exosuit (calibration, rest,
    /// post-test): `plant_step` without a motor command leaves them untouched.
    fn clear_outputs(pl: &mut Plant) {
        pl.exo_out = ExosuitOutput::default();
        pl.emg_out = emg::EmgOutput::default();
    }

    /// Dynamic Arm Module on the true kinematics (uses the plant's cached sin θ).
    fn arm_torque(&self, pl: &Plant) -> f64 {
        self.arm.inverse_dynamics_sin(pl.sc.0, pl.arm.theta_ddot_rad_per_s2)
    }

    /// Run a calibration-like sweep (exosuit not worn); returns the levels.
    fn run_sweep<S: ElbowSink>(&self, pl: &mut Plant, params: CalibrationParams, segment: Segment, sink: &mut S)
                               -> [CalLevel; MAX_CAL_LEVELS] {
        let mut out = [CalLevel::default(); MAX_CAL_LEVELS];
        let Ok(mut sweep) = CalibrationSweep::new(params) else { return out };
        let record = sink.ticks_enabled() && self.spec.record_calibration_ticks;
        let every = self.spec.record_every as u64;
        Self::clear_outputs(pl);
        while !sweep.done() {
            let pw = sweep.step_sin(pl.arm.theta_rad, pl.arm.theta_dot_rad_per_s, pl.sc.0);
            let (tau_fes, pulse, so) = self.plant_step(pl, Some(pw), None, None, 0.0, false);
            if record && pl.tick % every == 0 {
                let tick = ElbowTick {
                    t_s: pl.t_s,
                    segment: segment.code(),
                    theta_rad: pl.arm.theta_rad,
                    theta_dot_rad_s: pl.arm.theta_dot_rad_per_s,
                    theta_meas_rad: pl.arm.theta_rad,
                    theta_ref_rad: f64::NAN,
                    theta_target_rad: f64::NAN,
                    tau_act_n_m: self.arm_torque(pl),
                    tau_fes_n_m: tau_fes,
                    tau_vol_n_m: so.voluntary_torque_nm,
                    pw_cmd_us: pw,
                    pw_stim_us: pl.stim_pw_us,
                    pulse,
                    force_n: pl.muscle.force_n,
                    a_n_per_s: pl.muscle.a_n_per_s,
                    tau1_s: pl.muscle.tau1_s,
                    km: pl.muscle.km,
                    fitness: pl.muscle.fitness,
                    activation: so.activation,
                    ..Default::default()
                };
                sink.tick(&tick);
            }
        }
        out[..sweep.levels().len()].copy_from_slice(sweep.levels());
        out
    }

    /// Run the whole session into `sink`. Allocates nothing itself.
    pub fn run<S: ElbowSink>(&self, sink: &mut S) -> ElbowSummary {
        let spec = &self.spec;
        let dt = self.dt_s;
        let mut root = Rng::new(spec.seed);
        let subj_seed = root.next_u64();
        let emg_seed = root.next_u64();
        let exo_seed = root.next_u64();
        let train_seed = root.next_u64();
        let theta0 = 0.0;
        let motor_on = spec.condition != Condition::Fes;
        let pre = if motor_on { spec.pretension_n } else { 0.0 };
        let mut pl = Plant {
            arm: ArmState::at_rest(theta0),
            muscle: Ding2007State::rest(&self.muscle),
            exo: ExosuitState::new(&self.exo, theta0, pre, exo_seed),
            exo_out: ExosuitOutput::default(),
            emg: EmgState::new(emg_seed),
            emg_out: emg::EmgOutput::default(),
            subj: SubjectState::new(subj_seed),
            sc: crate::math::sincos(theta0),
            stim_pw_us: 0.0,
            stim_since_cmd_s: 0.0,
            train_gain: 1.0,
            stim_was_on: false,
            train_rng: Rng::new(train_seed),
            train_gauss: Gauss::new(),
            idle_s: 0.0,
            tick: 0,
            pulse_phase: 0,
            tick_f: 0.0,
            t_s: 0.0,
        };
        let mut summary = ElbowSummary {
            end: SessionEnd::Completed,
            reps_completed: 0,
            ticks: 0,
            t_end_s: 0.0,
            t_trial_start_s: 0.0,
            fault_code: 0,
            fault_t_s: f64::NAN,
            n_faults: 0,
            current_amp: self.current_amp,
            curve_abc: spec.fes_curve_abc,
            fit_ok: false,
            fit_rmse_nm: f64::NAN,
            levels: [CalLevel::default(); MAX_CAL_LEVELS],
            n_levels: 0,
            tau_pre_nm: f64::NAN,
            tau_post_nm: f64::NAN,
            capacity_rested_nm: f64::NAN,
            capacity_pre_nm: f64::NAN,
            capacity_post_nm: f64::NAN,
            max_pw_us: 0.0,
            max_motor_torque_nm: 0.0,
            motor_torque_limit_nm: self.exo.spec().peak_torque_nm,
            body_mass_kg: spec.subject.info.body_mass_kg,
            trial_duration_s: 0.0,
        };

        summary.capacity_rested_nm = self.capacity_rested_nm;
        // ---------------------------------------------------------------- calibration
        if spec.run_calibration {
            let levels = self.run_sweep(&mut pl, self.cal, Segment::Calibration, sink);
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
            sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 0, rep: 0, code: ElbowEventCode::CalibrationDone, a, b, c });
            // the subject rests (muscle recovers) while the exosuit is put on: EMG readable again
            let rest_ticks = crate::math::ceil(self.cal.rest_s / dt) as u64;
            Self::clear_outputs(&mut pl);
            for _ in 0..rest_ticks {
                self.plant_step(&mut pl, Some(0.0), None, None, 0.0, false);
            }
        }
        if pl.idle_s > 0.0 {
            ding2007::advance(&self.muscle, &mut pl.muscle, pl.idle_s);
            pl.idle_s = 0.0;
        }
        // without calibration the muscle is still the rested one (bit for bit): no second test
        let rest = Ding2007State::rest(&self.muscle);
        let fatigue_states = |s: &Ding2007State| [s.a_n_per_s, s.tau1_s, s.km, s.fitness].map(f64::to_bits);
        summary.capacity_pre_nm = if fatigue_states(&pl.muscle) == fatigue_states(&rest) {
            self.capacity_rested_nm
        } else {
            self.fes_capacity_nm(&pl.muscle)
        };
        let [a, b, c] = summary.curve_abc;
        let curve = FesCurve::new(a, b, c, PW_LIMIT_US).unwrap_or_default();

        // ---------------------------------------------------------------- trial
        let Ok(mut ctl) = ElbowController::new(self.ctrl, spec.condition, curve) else {
            summary.end = SessionEnd::Fault;
            return summary;
        };
        // the exosuit is donned at the current angle
        pl.exo = ExosuitState::new(&self.exo, pl.arm.theta_rad, pre, exo_seed);
        // FES condition: "the exosuit cable was slack and the motor turned off" (E-Sec 3.1)
        pl.exo.cable_detached = !motor_on;
        pl.exo_out = ExosuitOutput::default();
        pl.sc = crate::math::sincos(pl.arm.theta_rad);
        let t0 = pl.t_s;
        summary.t_trial_start_s = t0;
        let t0_ctl = ctl.state().t_s;
        let f = spec.faults;
        let record = sink.ticks_enabled();
        let every = spec.record_every as u64;
        let n_reps = spec.n_reps;
        let mut rep_rec = ElbowRep::default();
        let mut cur_rep: u32 = 0; // 1-based rep in progress (0 before the first trigger)
        let mut next_rep: u32 = 1;
        // Σ angle error², Σ torque error² over the trajectory window (its sample count is `rep_rec.traj_n`)
        let mut rep_sums = (0.0f64, 0.0f64);
        let mut break_start = t0;
        let mut attempts: u32 = 0;
        let mut attempt_ready_at = f64::INFINITY;
        let mut was_attempting = false;
        // the subject may start an attempt (repetitions left, none in progress): kept up to date
        // where either input changes (rare branches), one test per tick
        let mut may_attempt = next_rep <= n_reps && !was_attempting;
        let mut prev_phase = ctl.state().phase;
        let mut fault_at = f64::NAN;
        // pending injection times relative to the trial start (stuck load cell, slack cable, NaN
        // angle, lost stimulator; ∞ once applied or off, NaN never fires) and the earliest of them.
        // `t - t0` only grows, so an injected NaN angle or lost link stays on.
        let mut inject_at = [f.stuck_load_cell_at_s, f.slack_cable_at_s, f.nan_angle_at_s, f.lost_stim_at_s];
        let earliest = |t: &[f64; 4]| t[0].min(t[1]).min(t[2]).min(t[3]);
        let mut next_inject_t = earliest(&inject_at);
        let mut nan_angle = false;
        let mut lost = false;
        let mut spasm_t0 = f64::NAN;
        let spasm_on = f.spasm_rep >= 1;
        // end of the minimum-jerk window of a flexion (half a tick of tolerance), s of the phase
        let traj_end_s = self.ctrl.flexion_duration_s + 0.5 * dt;
        let mut trial_end_t = f64::NAN;
        let requested = |rep: u32| -> f64 {
            if rep >= 1 && rep <= n_reps { spec.angles_deg[(rep - 1) as usize] as f64 } else { f64::NAN }
        };
        if n_reps >= 1 {
            ctl.set_target_override(Some(requested(1).to_radians()));
        }
        let mut rep_started = t0;
        let mut rep_complete_all = n_reps == 0;
        let mut stop_t = stop_check_from(fault_at, rep_complete_all, rep_started, break_start, spec.max_rep_s);
        let mut events = crate::elbow::controller::EventBuf::new();
        // the session maxima, kept in locals during the loop (the summary is written through the
        // return pointer: a memory round trip per tick otherwise)
        let (mut max_pw_us, mut max_motor_torque_nm) = (summary.max_pw_us, summary.max_motor_torque_nm);
        loop {
            // ---- fault injections (plant / sensor side): one comparison per tick against the
            // earliest pending injection time; the (at most four) injections are handled in the
            // order stuck load cell, slack cable, NaN angle, lost stimulator
            if pl.t_s - t0 >= next_inject_t {
                cold_path();
                let t_rel = pl.t_s - t0;
                if t_rel >= inject_at[0] {
                    pl.exo.load_cell_stuck_n = Some(pl.exo_out.load_cell_n);
                    inject_at[0] = f64::INFINITY;
                    sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 1, rep: cur_rep, code: ElbowEventCode::Injected, a: 2.0, b: pl.exo_out.load_cell_n, c: 0.0 });
                }
                if t_rel >= inject_at[1] {
                    pl.exo.cable_detached = true;
                    inject_at[1] = f64::INFINITY;
                    sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 1, rep: cur_rep, code: ElbowEventCode::Injected, a: 4.0, b: 0.0, c: 0.0 });
                }
                if t_rel >= inject_at[2] {
                    nan_angle = true;
                    inject_at[2] = f64::INFINITY;
                    sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 1, rep: cur_rep, code: ElbowEventCode::Injected, a: 1.0, b: 0.0, c: 0.0 });
                }
                if t_rel >= inject_at[3] {
                    lost = true;
                    inject_at[3] = f64::INFINITY;
                    sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 1, rep: cur_rep, code: ElbowEventCode::Injected, a: 3.0, b: 0.0, c: 0.0 });
                }
                next_inject_t = earliest(&inject_at);
            }
            let theta_meas = if nan_angle { f64::NAN } else { pl.arm.theta_rad };
            let obs = ElbowObs {
                theta_rad: theta_meas,
                theta_dot_rad_s: pl.arm.theta_dot_rad_per_s,
                load_cell_n: if motor_on { pl.exo_out.load_cell_n } else { 0.0 },
                motor_velocity_rad_s: pl.exo_out.motor_speed_rad_per_s,
                motor_torque_nm: pl.exo_out.motor_torque_nm,
                emg: pl.emg_out.emg_uv,
                emg_valid: pl.emg_out.available,
                stim_ack: !lost,
            };
            // ---- subject behaviour in Break: contraction attempts at the requested level
            let phase_now = ctl.state().phase;
            if may_attempt && phase_now == Phase::Break {
                let (thr, _) = ctl.thresholds();
                if thr.is_finite() {
                    if !attempt_ready_at.is_finite() {
                        attempt_ready_at = pl.t_s + spec.attempt_delay_s;
                    }
                    if pl.t_s >= attempt_ready_at {
                        cold_path();
                        let level = if requested(next_rep) >= 89.0 { IntentLevel::Deg90 } else { IntentLevel::Deg60 };
                        let r = subject::begin_attempt(&self.subject, &mut pl.subj, level);
                        attempts += 1;
                        was_attempting = true;
                        may_attempt = next_rep <= n_reps && !was_attempting;
                        sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 1, rep: next_rep, code: ElbowEventCode::Attempt, a: requested(next_rep), b: r, c: 0.0 });
                    }
                } else {
                    attempt_ready_at = f64::INFINITY;
                }
            }
            // ---- controller
            // the cable geometry of the plant's angle, shared by the controller (whose anchors are
            // the exosuit's, set in `new`, and whose formula gives the same bits: see the test
            // `controller_and_exosuit_share_the_cable_geometry`) and the exosuit step below
            let geometry = self.exo.geometry_or_rest_sc(pl.sc.0, pl.sc.1);
            let hint = AngleHint {
                theta_rad: pl.arm.theta_rad,
                sin_theta: pl.sc.0,
                cos_theta: pl.sc.1,
                // the controller takes P = 0 at L ≤ 1e-9, the exosuit only below: never shared there
                cable_len_arm_m: if geometry.0 > 1e-9 { Some(geometry) } else { None },
            };
            let cmd = ctl.step_into_hinted(&obs, &mut events, Some(hint));
            let cs = CtlView::of(ctl.state());
            // ---- events
            for e in events.as_slice() {
                cold_path();
                let te = t0 + (e.t_s - t0_ctl);
                let (code, a, b, c) = match e.kind {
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
                };
                // bookkeeping of the repetition
                match e.kind {
                    EventKind::Intention { triggered_rad, .. } => {
                        cur_rep = next_rep;
                        rep_rec = ElbowRep {
                            rep: cur_rep,
                            requested_deg: requested(cur_rep),
                            triggered_deg: crate::math::round(triggered_rad.to_degrees()),
                            attempts,
                            t_start_s: break_start,
                            t_trigger_s: te,
                            fatigue_k: f64::NAN,
                            ..Default::default()
                        };
                        rep_sums = (0.0, 0.0);
                        rep_started = te;
                        subject::relax(&mut pl.subj);
                        was_attempting = false;
                        may_attempt = next_rep <= n_reps && !was_attempting;
                    }
                    EventKind::Phase { to: Phase::Compensation, .. } => rep_rec.compensation = true,
                    EventKind::Fatigue { k, .. } => rep_rec.fatigue_k = k,
                    EventKind::PwOffset { delta_pw_us, .. } => rep_rec.delta_pw_us = delta_pw_us,
                    EventKind::PwSaturated => rep_rec.pw_saturated = true,
                    EventKind::Fault { .. } => fault_at = te,
                    _ => {}
                }
                sink.event(&ElbowEventRecord { t_s: te, segment: 1, rep: cur_rep, code, a, b, c });
            }
            if !events.as_slice().is_empty() {
                cold_path();
                stop_t = stop_check_from(fault_at, rep_complete_all, rep_started, break_start, spec.max_rep_s);
            }
            let phase = cs.phase;
            // ---- phase transitions (rare): end of a repetition (Extension -> Break), start of a flexion
            if phase != prev_phase {
                cold_path();
                if prev_phase == Phase::Extension && phase == Phase::Break && cur_rep >= 1 {
                    rep_rec.gain_fes_next = cs.gain_fes_next;
                    rep_rec.pw_offset_us = cs.pw_offset_us;
                    rep_rec.t_end_s = pl.t_s;
                    rep_rec.complete = true;
                    let n = rep_rec.traj_n.max(1) as f64;
                    rep_rec.rmse_angle_deg = crate::math::sqrt(rep_sums.0 / n).to_degrees();
                    rep_rec.rmse_torque_nm = crate::math::sqrt(rep_sums.1 / n);
                    sink.rep(&rep_rec);
                    summary.reps_completed += 1;
                    next_rep = cur_rep + 1;
                    may_attempt = next_rep <= n_reps && !was_attempting;
                    break_start = pl.t_s;
                    attempts = 0;
                    attempt_ready_at = f64::INFINITY;
                    if next_rep <= n_reps {
                        ctl.set_target_override(Some(requested(next_rep).to_radians()));
                    } else {
                        rep_complete_all = true;
                    }
                    stop_t = stop_check_from(fault_at, rep_complete_all, rep_started, break_start, spec.max_rep_s);
                }
                if phase == Phase::Flexion {
                    rep_rec.gain_fes = cs.gain_fes;
                }
                prev_phase = phase;
            }
            // failed attempt: the subject is relaxed again → retry after a pause
            if was_attempting && !matches!(pl.subj.mode, subject::SubjectMode::Attempt { .. }) {
                cold_path();
                was_attempting = false;
                may_attempt = next_rep <= n_reps && !was_attempting;
                attempt_ready_at = pl.t_s + spec.retry_pause_s;
            }
            // ---- spasm during the flexion of rep `spasm_rep` (skipped entirely without one)
            let mut spasm = 0.0;
            if spasm_on {
                cold_path();
                if cur_rep == f.spasm_rep && phase == Phase::Flexion {
                    if spasm_t0.is_nan() && cs.t_phase_s >= f.spasm_delay_s {
                        spasm_t0 = pl.t_s;
                        sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 1, rep: cur_rep, code: ElbowEventCode::Injected, a: 5.0, b: f.spasm_torque_nm, c: 0.0 });
                    }
                }
                if spasm_t0.is_finite() && pl.t_s < spasm_t0 + f.spasm_duration_s {
                    spasm = f.spasm_torque_nm;
                }
            }
            // ---- plant
            let (tau_fes, pulse, so) = self.plant_step(&mut pl, Some(cmd.pw_us), Some((cmd.motor_velocity_rad_s, cmd.motor_enabled && motor_on)), Some(geometry), spasm, lost);
            if pl.stim_pw_us > max_pw_us {
                max_pw_us = pl.stim_pw_us;
            }
            let mt = crate::math::fabs(pl.exo_out.motor_torque_nm);
            if mt > max_motor_torque_nm {
                max_motor_torque_nm = mt;
            }
            // ---- per-repetition accumulators, by phase (nothing to accumulate in Break)
            let in_traj = phase == Phase::Flexion && cs.t_phase_s <= traj_end_s;
            let tau_act = if in_traj || record { self.arm_torque(&pl) } else { 0.0 };
            if phase != Phase::Break {
                let p_abs = crate::math::fabs(pl.exo_out.motor_power_w) * dt;
                if cur_rep >= 1 && (phase == Phase::Flexion || phase == Phase::Compensation || phase == Phase::Extension) {
                    rep_rec.motor_work_total_j += p_abs;
                    if cmd.pw_us > rep_rec.max_pw_us {
                        rep_rec.max_pw_us = cmd.pw_us;
                    }
                    if phase != Phase::Flexion && !rep_rec.target_reached {
                        rep_rec.target_reached = pl.arm.theta_rad >= cs.theta_ref_rad - self.ctrl.reach_tol_rad;
                    }
                }
                if in_traj {
                    rep_rec.motor_work_j += p_abs;
                    let ea = cs.theta_d_rad - pl.arm.theta_rad;
                    let et = cs.tau_ref_tot_nm - tau_act;
                    rep_rec.traj_n += 1;
                    for (sums, x, y) in [(&mut rep_rec.angle_sums, cs.theta_d_rad, pl.arm.theta_rad), (&mut rep_rec.torque_sums, cs.tau_ref_tot_nm, tau_act)] {
                        sums[0] += x;
                        sums[1] += y;
                        sums[2] += x * x;
                        sums[3] += y * y;
                        sums[4] += x * y;
                    }
                    rep_sums.0 += ea * ea;
                    rep_sums.1 += et * et;
                }
            }
            if record && pl.tick % every == 0 {
                let tick = ElbowTick {
                    t_s: pl.t_s,
                    segment: 1,
                    rep: cur_rep,
                    phase: phase.code(),
                    in_trajectory: in_traj,
                    theta_rad: pl.arm.theta_rad,
                    theta_dot_rad_s: pl.arm.theta_dot_rad_per_s,
                    theta_meas_rad: theta_meas,
                    theta_ref_rad: cs.theta_d_rad,
                    theta_target_rad: cs.theta_ref_rad,
                    tau_ref_tot_n_m: cs.tau_ref_tot_nm,
                    tau_ref_fes_n_m: cs.tau_ref_fes_nm,
                    tau_ref_exo_n_m: cs.tau_ref_exo_nm,
                    tau_act_n_m: tau_act,
                    tau_fes_n_m: tau_fes,
                    tau_exo_n_m: pl.exo_out.elbow_torque_nm,
                    tau_vol_n_m: so.voluntary_torque_nm,
                    tau_spasm_n_m: spasm,
                    tau_m_exo_n_m: cs.tau_m_exo_nm,
                    tau_m_fes_n_m: cs.tau_m_fes_nm,
                    pw_cmd_us: cmd.pw_us,
                    pw_stim_us: pl.stim_pw_us,
                    pulse,
                    force_n: pl.muscle.force_n,
                    a_n_per_s: pl.muscle.a_n_per_s,
                    tau1_s: pl.muscle.tau1_s,
                    km: pl.muscle.km,
                    fitness: pl.muscle.fitness,
                    gain_fes: cs.gain_fes,
                    pw_offset_us: cs.pw_offset_us,
                    tension_n: pl.exo_out.tension_n,
                    load_cell_n: pl.exo_out.load_cell_n,
                    slack: pl.exo_out.slack,
                    motor_cmd_rad_s: cmd.motor_velocity_rad_s,
                    motor_enabled: cmd.motor_enabled && motor_on,
                    motor_torque_n_m: pl.exo_out.motor_torque_nm,
                    motor_speed_rad_s: pl.exo_out.motor_speed_rad_per_s,
                    motor_power_w: pl.exo_out.motor_power_w,
                    emg_uv: pl.emg_out.emg_uv,
                    emg_available: pl.emg_out.available,
                    activation: so.activation,
                    fault_code: cs.fault.map_or(0, |c| c.code()),
                };
                sink.tick(&tick);
            }
            // ---- stop conditions (checked only from `stop_t` on; see `stop_check_from`)
            if !(pl.t_s > stop_t) {
                continue;
            }
            cold_path();
            if fault_at.is_finite() {
                if pl.t_s - fault_at >= spec.post_fault_s - 0.5 * dt {
                    summary.n_faults += 1;
                    if summary.fault_code == 0 {
                        summary.fault_code = cs.fault.map_or(0, |c| c.code());
                        summary.fault_t_s = fault_at;
                    }
                    if !(spec.resume_after_fault && summary.n_faults < spec.max_faults) {
                        summary.end = SessionEnd::Fault;
                        break;
                    }
                    // the operator clears the fault; the interrupted repetition is reported
                    let in_progress = cur_rep >= 1 && rep_rec.rep == cur_rep && !rep_rec.complete;
                    if in_progress {
                        rep_rec.t_end_s = pl.t_s;
                        let n = rep_rec.traj_n.max(1) as f64;
                        rep_rec.rmse_angle_deg = crate::math::sqrt(rep_sums.0 / n).to_degrees();
                        rep_rec.rmse_torque_nm = crate::math::sqrt(rep_sums.1 / n);
                        rep_rec.gain_fes_next = cs.gain_fes_next;
                        rep_rec.pw_offset_us = cs.pw_offset_us;
                        sink.rep(&rep_rec);
                        rep_rec.complete = true; // reported
                        next_rep = cur_rep + 1;
                    }
                    let evs = ctl.reset_fault();
                    for e in evs.as_slice() {
                        if let EventKind::Phase { from, to } = e.kind {
                            sink.event(&ElbowEventRecord { t_s: t0 + (e.t_s - t0_ctl), segment: 1, rep: cur_rep, code: ElbowEventCode::Phase,
                                                           a: from.code() as f64, b: to.code() as f64, c: 0.0 });
                        }
                    }
                    subject::relax(&mut pl.subj);
                    was_attempting = false;
                    may_attempt = next_rep <= n_reps && !was_attempting;
                    fault_at = f64::NAN;
                    prev_phase = Phase::Break;
                    break_start = pl.t_s;
                    rep_started = pl.t_s;
                    attempts = 0;
                    attempt_ready_at = f64::INFINITY;
                    if next_rep <= n_reps {
                        ctl.set_target_override(Some(requested(next_rep).to_radians()));
                    } else {
                        rep_complete_all = true;
                    }
                    stop_t = stop_check_from(fault_at, rep_complete_all, rep_started, break_start, spec.max_rep_s);
                }
            } else if rep_complete_all {
                trial_end_t = pl.t_s;
                break;
            } else if pl.t_s - rep_started > spec.max_rep_s && pl.t_s - break_start > spec.max_rep_s {
                summary.end = SessionEnd::Timeout;
                break;
            }
        }
        summary.max_pw_us = max_pw_us;
        summary.max_motor_torque_nm = max_motor_torque_nm;
        // an interrupted repetition is still reported (complete = false)
        if summary.end != SessionEnd::Completed && cur_rep >= 1 && rep_rec.rep == cur_rep && !rep_rec.complete {
            rep_rec.t_end_s = pl.t_s;
            let n = rep_rec.traj_n.max(1) as f64;
            rep_rec.rmse_angle_deg = crate::math::sqrt(rep_sums.0 / n).to_degrees();
            rep_rec.rmse_torque_nm = crate::math::sqrt(rep_sums.1 / n);
            rep_rec.gain_fes_next = ctl.state().gain_fes_next;
            rep_rec.pw_offset_us = ctl.state().pw_offset_us;
            sink.rep(&rep_rec);
        }
        summary.trial_duration_s = if trial_end_t.is_finite() { trial_end_t - t0 } else { pl.t_s - t0 };
        if pl.idle_s > 0.0 {
            ding2007::advance(&self.muscle, &mut pl.muscle, pl.idle_s);
            pl.idle_s = 0.0;
        }
        summary.capacity_post_nm = self.fes_capacity_nm(&pl.muscle);

        // ---------------------------------------------------------------- post-trial test
        if summary.end == SessionEnd::Completed && spec.post_test {
            // "immediately after the trial" (E-Sec 3.2.2): exosuit off, one 500-µs train from rest
            let mut p = self.cal;
            p.pw_start_us = PW_LIMIT_US;
            p.pw_end_us = PW_LIMIT_US;
            let levels = self.run_sweep(&mut pl, p, Segment::PostTest, sink);
            summary.tau_post_nm = levels[0].torque_max_nm;
            sink.event(&ElbowEventRecord { t_s: pl.t_s, segment: 2, rep: 0, code: ElbowEventCode::PostTest, a: summary.tau_pre_nm, b: summary.tau_post_nm, c: 0.0 });
        }
        summary.ticks = pl.tick;
        summary.t_end_s = pl.t_s;
        summary
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_known_curve() {
        let (a, b, c) = (0.04, 0.018, 0.012);
        let mut pw = [0.0; 25];
        let mut tau = [0.0; 25];
        for i in 0..25 {
            pw[i] = 20.0 * (i + 1) as f64;
            tau[i] = a / (c + crate::math::exp(-b * pw[i]));
        }
        let (fa, fb, fc, rmse) = fit_fes_curve(&pw, &tau).unwrap();
        assert!(rmse < 1e-8, "rmse {rmse}");
        assert!((fa / a - 1.0).abs() < 1e-5 && (fb / b - 1.0).abs() < 1e-5 && (fc / c - 1.0).abs() < 1e-5, "{fa} {fb} {fc}");
    }

    #[test]
    fn force_velocity_factor_shape() {
        let vm = BICEPS_V_MAX_M_PER_S;
        assert_eq!(force_velocity_factor(0.0, vm), 1.0);
        assert_eq!(force_velocity_factor(vm, vm), 0.0);
        // Hill: (1 − x)/(1 + 4x) at x = 0.25 → 0.75/2 = 0.375
        assert!((force_velocity_factor(0.25 * vm, vm) - 0.375).abs() < 1e-12);
        // eccentric plateau ≈ 1.8, C¹ at 0 (slope −5/v_max on both sides)
        assert!((force_velocity_factor(-100.0 * vm, vm) - 1.8).abs() < 0.01);
        let h = 1e-7 * vm;
        let left = (force_velocity_factor(0.0, vm) - force_velocity_factor(-h, vm)) / h;
        let right = (force_velocity_factor(h, vm) - force_velocity_factor(0.0, vm)) / h;
        assert!((left * vm + 5.0).abs() < 1e-4 && (right * vm + 5.0).abs() < 1e-4, "{left} {right}");
    }

    #[test]
    fn stimulator_pw_is_the_finite_clamp() {
        let truth = |pw: f64| if pw.is_finite() { pw.clamp(0.0, PW_LIMIT_US) } else { 0.0 };
        for pw in [0.0, -0.0, 1e-300, 20.0, 499.999, PW_LIMIT_US, 500.0001, 1e300, -1e-300, -3.0, -1e300, f64::INFINITY,
                   f64::NEG_INFINITY, f64::NAN, f64::MIN_POSITIVE, f64::MAX, f64::MIN] {
            assert_eq!(stimulator_pw(pw).to_bits(), truth(pw).to_bits(), "pw {pw}");
        }
    }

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
    fn controller_and_exosuit_share_the_cable_geometry() {
        // the session hands the exosuit's (L, P) to the controller (`AngleHint`): with the anchors
        // `new` copies, the two formulas (a dot product with dB/dθ there, a cross product here)
        // must agree bit for bit over the whole range of motion, or the hint would change results
        for subject in 0..6 {
            let session = ElbowSession::new(ElbowSessionSpec::for_study(3, subject, Condition::Hybrid, 1)).unwrap();
            for i in 0..=4000 {
                let theta = -0.3 + 3.2 * i as f64 / 4000.0;
                let (l, p) = session.exo.geometry(theta);
                assert!(l > 1e-9);
                assert_eq!(l.to_bits(), session.ctrl.cable_length_m(theta).to_bits(), "L at {theta}");
                assert_eq!(p.to_bits(), session.ctrl.moment_arm_m(theta).to_bits(), "P at {theta}");
            }
        }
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
        let rest = Ding2007State::rest(&s.muscle);
        let tau = s.steady_fes_torque_nm(&rest, 250.0, s.current_amp());
        let need = s.spec().current_margin * s.arm.gravity_torque(core::f64::consts::FRAC_PI_2);
        assert!((tau / need - 1.0).abs() < 1e-6, "{tau} vs {need}");
    }
}
