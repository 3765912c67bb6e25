//! The study preset: the models and limits of the six-subject elbow study (`aanlab elbow study`),
//! which [`ElbowSessionSpec::for_study`] puts together. What each choice does to the study's
//! numbers (the measurements behind them) is in `docs/elbow-study-preset.md`; here are the values
//! and their sources.
use crate::elbow::controller::{Condition, ElbowControllerParams};
use crate::elbow::ding2007::Ding2007Spec;
use crate::elbow::exosuit::ExosuitSpec;
use crate::elbow::fes_charge::CalibrationParams;
use crate::elbow::session::{ElbowSessionSpec, FaultSpec, MAX_REPS};
use crate::elbow::subject::{SubjectSpec, VariabilitySpec};
use crate::rng::Rng;

/// Recruitment layers K of the study muscle's fitness ([`Ding2007Spec::fitness_layers`]): only
/// the motor units a PW recruits fatigue (*chosen*; K = 4, 6, 8 give the same study within about
/// half a point of fatigue index).
pub const STUDY_FITNESS_LAYERS: u32 = 4;
/// RV98 fitness fatigue time constant of the study muscle, s: RV98's own value for electrically
/// stimulated muscle (the subject's fatigue-rate factor divides it).
pub const STUDY_FITNESS_T_FAT_S: f64 = 30.0;
/// Exponent n of the activation in the fitness fatigue term (*chosen*; RV98: 1): fatigue grows
/// more than linearly with intensity, as the intensity–endurance curves of muscle do (Rohmert
/// 1960; Frey-Law & Avin 2010, Ergonomics 53:109).
pub const STUDY_FITNESS_ACTIVATION_EXPONENT: f64 = 2.0;
/// RV98 fitness recovery time constant of the study muscle, s (*chosen within a cited range*):
/// recovery from FES fatigue takes minutes to tens of minutes — D03's τfat = 127 s (quadriceps) to
/// 1/R = 595 s (shoulder, Frey-Law, Looft & Heitsman 2012, J Biomech 45:1803); 600 s is the slow
/// (upper-limb) end.
pub const STUDY_FITNESS_T_REC_S: f64 = 600.0;
/// Train-to-train CV of the study's FES torque ([`ElbowSessionSpec::fes_train_cv`]): 0, no scatter
/// (random per-train scatter did not reproduce the thesis' fatigue contrast and early FES onset
/// together).
pub const STUDY_FES_TRAIN_CV: f64 = 0.0;

/// Controller parameters of the study: the defaults with the motor velocity reference limited to
/// 8 rad/s (*chosen*: 30 rad/s lets the admittance integrator, wound up while the cable is slack
/// after an extension, snap the cable taut; 8 rad/s at the 17.5 mm pulley is 0.14 m/s, ≈ 3× the
/// cable speed of the fastest 3-s flexion) and the supervisor's angle range widened to 160°
/// (*chosen*: the arm's soft end stop at 145° lets an arm that FES flexes past 90° penetrate
/// ≈ 10°, which 150° turns into an angle fault).
pub fn study_controller_params() -> ElbowControllerParams {
    ElbowControllerParams { motor_velocity_max_rad_s: 8.0, theta_max_rad: 160f64.to_radians(), ..ElbowControllerParams::default() }
}

/// Biceps model of the study: the biceps preset with the Ding 2003 fatigue rates off (over this
/// protocol they alone make the stimulated biceps *stronger*: τ1 grows faster than A falls) and the
/// Riener–Veltink 1998 fitness state on, with a slow recovery, a fatigue term quadratic in the
/// muscle's relative intensity and recruitment layers (the `STUDY_FITNESS_*` constants).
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

/// Calibration sweep of the study: the default schedule (20…500 µs in 20 µs steps) with 1-s trains
/// and 4-s rests (*chosen*: 25 × 5 s ≈ 2 min as in E-Sec 2.2.5, at a 20 % duty cycle, so that the
/// calibration — whose 500-µs level is τ_pre of E-Eq 3.2 — does not itself fatigue the muscle much;
/// the arm reaches its peak torque within the first 0.5 s of a train).
pub fn study_calibration_params() -> CalibrationParams {
    CalibrationParams { stim_s: 1.0, rest_s: 4.0, ..CalibrationParams::default() }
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

