//! Virtual subjects of the elbow study: the six participants of E-Table 3.1, their relaxed
//! behaviour during assisted movement, their imprecise isometric contraction attempts for the
//! EMG intention interface (E-Eq 2.1), and per-subject variability of the muscle.
//!
//! E-Table 3.1 (thesis, Sec. 3.1; frequency 40 Hz for everyone, current tuned per subject):
//! ```text
//!            Sex     Age  Body mass (kg)  Height (m)  Current (mA)
//! Subject 1  Male    24   110             1.91        24
//! Subject 2  Male    27    92             1.93        27
//! Subject 3  Female  28    53             1.63        18
//! Subject 4  Female  29    62             1.70        18
//! Subject 5  Male    30    95             1.85        18
//! Subject 6  Male    24    85             1.83        14
//! ```
//! Behaviour (E-Sec 3.1): at each repetition the supervisor asks for the 60° or the 90° threshold;
//! the subject performs an isometric biceps contraction with visual feedback of the EMG and the
//! two thresholds (Thr60 = 1.2 EMG_mean, Thr90 = 1.7 EMG_mean, E-Eq 2.1), then stays relaxed
//! during the movement. The thesis reports an intention accuracy of 69.5 % (64.4 % for 60°,
//! 72.2 % for 90°, E-Sec 4.4).
//!
//! Our model (*chosen*, calibrated to those accuracies):
//! - an attempt aims at an EMG ratio r* (plateau EMG / resting EMG): 1.70 for 60° and 2.40 for
//!   90°; the achieved ratio is r = r* exp(σ z), z ~ N(0, 1), σ = 0.24 (human imprecision); the
//!   activation follows a trapezoid (rise 0.6 s, hold 1 s, fall 0.4 s) whose plateau gives EMG
//!   r · EMG_rest. These three numbers were calibrated (our script, 6 subjects × 120 attempts, two
//!   seeds) so that an E-Eq 2.1 detector — EMG_mean over the 2 s before the attempt, trigger at the
//!   first processed value (10 per second, `emg`) lower than the previous one once the running
//!   peak exceeds 1.2 EMG_mean, angle 90° if that peak exceeds 1.7 EMG_mean — reaches about the
//!   thesis' accuracy: 60° 62–66 % (thesis 64.4 %), 90° 70–74 % (thesis 72.2 %). r* for 60° lies
//!   above the middle of [1.2, 1.7] because the trigger fires on the rise, before the plateau.
//!   Re-checked on the whole closed loop (the default study, seeds 0–3, 180 flexions each) after
//!   the Break-phase fix: r* for 90° raised from 2.20 (which gave 63 %) to 2.40: 60° 66.9 %,
//!   90° 68.5 %, overall 67.7 % (thesis 69.5 %).
//!   An attempt that stays below 1.2 triggers nothing: the session asks again.
//! - relaxed: EMG-producing tone activation `tone_activation` (≈ 1 % MVC) and a net voluntary
//!   torque that is an Ornstein–Uhlenbeck process of zero mean (sd `tone_torque_sd_nm`, 0.5 s),
//!   advanced exactly every [`TONE_UPDATE_S`] and held in between.
//! - the contraction is isometric: by default it produces no net elbow torque (co-contraction,
//!   `attempt_torque_fraction` = 0).
//! - inter-subject variability: median-1 log-normal scale factors of muscle strength (σ 0.25),
//!   fatigue rate (σ 0.30), EMG amplitude (σ 0.30) and EMG baseline (σ 0.30), clipped to [0.5, 2];
//!   the FES session applies the muscle factors to the Ding 2007 model (A_rest, fatigue rates).
use crate::elbow::arm::ArmParams;
use crate::elbow::emg::{EmgParams, EmgSpec};
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::elbow::noise::Gauss;
use crate::rng::Rng;

/// Sex as reported in E-Table 3.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sex {
    /// Male.
    Male,
    /// Female.
    Female,
}

/// One row of E-Table 3.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectInfo {
    /// Subject number (1–6).
    pub id: u8,
    /// Sex.
    pub sex: Sex,
    /// Age, years.
    pub age_years: u32,
    /// Body mass, kg.
    pub body_mass_kg: f64,
    /// Height, m.
    pub height_m: f64,
    /// Stimulation current amplitude, mA (at the user-facing edge; A = mA / 1000 inside).
    pub current_ma: f64,
}

/// E-Table 3.1 of the thesis, copied exactly.
pub const E_TABLE_3_1: [SubjectInfo; 6] = [
    SubjectInfo { id: 1, sex: Sex::Male, age_years: 24, body_mass_kg: 110.0, height_m: 1.91, current_ma: 24.0 },
    SubjectInfo { id: 2, sex: Sex::Male, age_years: 27, body_mass_kg: 92.0, height_m: 1.93, current_ma: 27.0 },
    SubjectInfo { id: 3, sex: Sex::Female, age_years: 28, body_mass_kg: 53.0, height_m: 1.63, current_ma: 18.0 },
    SubjectInfo { id: 4, sex: Sex::Female, age_years: 29, body_mass_kg: 62.0, height_m: 1.70, current_ma: 18.0 },
    SubjectInfo { id: 5, sex: Sex::Male, age_years: 30, body_mass_kg: 95.0, height_m: 1.85, current_ma: 18.0 },
    SubjectInfo { id: 6, sex: Sex::Male, age_years: 24, body_mass_kg: 85.0, height_m: 1.83, current_ma: 14.0 },
];

/// Requested intention level (the two thresholds of E-Eq 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntentLevel {
    /// Mild contraction, threshold Thr60 = 1.2 EMG_mean → θ_ref = 60°.
    Deg60,
    /// Stronger contraction, threshold Thr90 = 1.7 EMG_mean → θ_ref = 90°.
    Deg90,
}

/// Spread of the per-subject scale factors (log-normal σ, median 1). All *chosen*.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VariabilitySpec {
    /// σ of the muscle strength factor (applied to A_rest of the FES model).
    pub strength_log_sd: f64,
    /// σ of the fatigue-rate factor (applied to the FES fatigue rates).
    pub fatigue_rate_log_sd: f64,
    /// σ of the EMG amplitude factor.
    pub emg_amplitude_log_sd: f64,
    /// σ of the EMG baseline factor.
    pub emg_baseline_log_sd: f64,
}

impl Default for VariabilitySpec {
    fn default() -> Self {
        Self { strength_log_sd: 0.25, fatigue_rate_log_sd: 0.30, emg_amplitude_log_sd: 0.30, emg_baseline_log_sd: 0.30 }
    }
}

/// Everything that defines one virtual subject (SI; plain data). Validate with [`SubjectParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectSpec {
    /// The E-Table 3.1 row (anthropometry, current).
    pub info: SubjectInfo,
    /// Muscle strength factor for the FES model (1 = preset).
    pub muscle_strength_scale: f64,
    /// Fatigue-rate factor for the FES model (1 = preset).
    pub fatigue_rate_scale: f64,
    /// This subject's biceps EMG.
    pub emg: EmgSpec,
    /// EMG-producing tone while relaxed, activation (*chosen* 0.01).
    pub tone_activation: f64,
    /// sd of the net voluntary torque while relaxed, N·m (*chosen* 0.1).
    pub tone_torque_sd_nm: f64,
    /// Correlation time of the relaxed torque (OU process), s (*chosen* 0.5).
    pub tone_time_constant_s: f64,
    /// Maximal voluntary elbow-flexion torque, N·m (*chosen*: 70 male, 40 female).
    pub max_voluntary_torque_nm: f64,
    /// Net torque during an attempt as a fraction of activation × max torque (*chosen* 0: isometric).
    pub attempt_torque_fraction: f64,
    /// Aimed EMG ratio for the 60° threshold (*chosen*, calibrated: 1.70).
    pub target_ratio_60: f64,
    /// Aimed EMG ratio for the 90° threshold (*chosen*, calibrated: 2.40).
    pub target_ratio_90: f64,
    /// σ of log(achieved / aimed ratio) (*chosen*, calibrated: 0.24).
    pub ratio_log_sd: f64,
    /// Rise time of an attempt, s (*chosen* 0.6).
    pub attempt_rise_s: f64,
    /// Plateau duration of an attempt, s (*chosen* 1.0).
    pub attempt_hold_s: f64,
    /// Relaxation time at the end of an attempt, s (*chosen* 0.4).
    pub attempt_fall_s: f64,
}

fn lognormal(rng: &mut Rng, sd: f64) -> f64 {
    crate::math::exp(sd * rng.normal()).clamp(0.5, 2.0)
}

impl SubjectSpec {
    /// Nominal subject `index` (0–5) of E-Table 3.1 with all scale factors 1.
    pub fn nominal(index: usize) -> Self {
        let info = E_TABLE_3_1[index.min(5)];
        Self {
            info,
            muscle_strength_scale: 1.0,
            fatigue_rate_scale: 1.0,
            emg: EmgSpec::default(),
            tone_activation: 0.01,
            tone_torque_sd_nm: 0.1,
            tone_time_constant_s: 0.5,
            max_voluntary_torque_nm: if info.sex == Sex::Male { 70.0 } else { 40.0 },
            attempt_torque_fraction: 0.0,
            target_ratio_60: 1.70,
            target_ratio_90: 2.40,
            ratio_log_sd: 0.24,
            attempt_rise_s: 0.6,
            attempt_hold_s: 1.0,
            attempt_fall_s: 0.4,
        }
    }

    /// Subject `index` (0–5) with scale factors drawn from `rng` (four normal draws, in the
    /// order strength, fatigue rate, EMG amplitude, EMG baseline).
    pub fn draw(index: usize, variability: &VariabilitySpec, rng: &mut Rng) -> Self {
        let mut s = Self::nominal(index);
        s.muscle_strength_scale = lognormal(rng, variability.strength_log_sd);
        s.fatigue_rate_scale = lognormal(rng, variability.fatigue_rate_log_sd);
        s.emg.amplitude_uv *= lognormal(rng, variability.emg_amplitude_log_sd);
        s.emg.baseline_uv *= lognormal(rng, variability.emg_baseline_log_sd);
        s
    }
}

/// Validated, immutable subject parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectParams {
    spec: SubjectSpec,
    arm: ArmParams,
    emg: EmgParams,
    /// OU discretisation over [`TONE_UPDATE_S`]: (e^{-Δ/τ}, σ √(1 − e^{-2Δ/τ})), precomputed.
    ou_cached: (f64, f64),
}

/// Update interval of the relaxed tone torque, s (*chosen*). The OU process (τ = 0.5 s) is advanced
/// by its exact discretisation once per 10 ms and held in between (zero-order hold): the held
/// value is a sample of the same process, the arm (small-angle period ≈ 1 s) cannot tell the
/// 10-ms steps apart, and the loop draws one normal per 10 ticks instead of one per tick.
pub const TONE_UPDATE_S: f64 = 0.010;

/// Voluntary activation at `extra` activation above the tone, clamped to [0, 1].
#[inline]
fn activation_of(s: &SubjectSpec, extra: f64) -> f64 {
    (s.tone_activation + extra).clamp(0.0, 1.0)
}

/// Attempt torque (N·m) added to the tone torque at `extra` activation.
#[inline]
fn extra_torque_of(s: &SubjectSpec, extra: f64) -> f64 {
    s.attempt_torque_fraction * extra * s.max_voluntary_torque_nm
}

#[inline]
fn ou_constants(spec: &SubjectSpec, dt_s: f64) -> (f64, f64) {
    let a = crate::math::exp(-dt_s / spec.tone_time_constant_s);
    (a, spec.tone_torque_sd_nm * crate::math::sqrt(1.0 - a * a))
}

impl SubjectParams {
    /// Validate `spec`; the error names the first offending field, its value and the allowed range.
    pub fn new(spec: SubjectSpec) -> Result<Self, ParamError> {
        in_range("subject.current_ma", spec.info.current_ma, 0.0, 200.0, "in [0, 200] mA")?;
        let arm = ArmParams::from_anthropometry(spec.info.body_mass_kg, spec.info.height_m)?;
        let emg = EmgParams::new(spec.emg)?;
        positive("subject.muscle_strength_scale", spec.muscle_strength_scale, "> 0")?;
        non_negative("subject.fatigue_rate_scale", spec.fatigue_rate_scale, ">= 0")?;
        in_range("subject.tone_activation", spec.tone_activation, 0.0, 0.5, "in [0, 0.5]")?;
        non_negative("subject.tone_torque_sd_nm", spec.tone_torque_sd_nm, ">= 0 N m")?;
        positive("subject.tone_time_constant_s", spec.tone_time_constant_s, "> 0 s")?;
        positive("subject.max_voluntary_torque_nm", spec.max_voluntary_torque_nm, "> 0 N m")?;
        in_range("subject.attempt_torque_fraction", spec.attempt_torque_fraction, 0.0, 1.0, "in [0, 1]")?;
        in_range("subject.target_ratio_60", spec.target_ratio_60, 1.0, 10.0, "in [1, 10]")?;
        in_range("subject.target_ratio_90", spec.target_ratio_90, spec.target_ratio_60, 10.0, "in [target_ratio_60, 10]")?;
        in_range("subject.ratio_log_sd", spec.ratio_log_sd, 0.0, 2.0, "in [0, 2]")?;
        positive("subject.attempt_rise_s", spec.attempt_rise_s, "> 0 s")?;
        non_negative("subject.attempt_hold_s", spec.attempt_hold_s, ">= 0 s")?;
        positive("subject.attempt_fall_s", spec.attempt_fall_s, "> 0 s")?;
        Ok(Self { spec, arm, emg, ou_cached: ou_constants(&spec, TONE_UPDATE_S) })
    }

    /// The validated values.
    pub fn spec(&self) -> &SubjectSpec {
        &self.spec
    }

    /// Forearm + hand of this subject (Winter 2009 Table 4.1 from body mass and height).
    pub fn arm(&self) -> &ArmParams {
        &self.arm
    }

    /// This subject's EMG parameters.
    pub fn emg(&self) -> &EmgParams {
        &self.emg
    }

    /// Stimulation current, A.
    pub fn current_amp(&self) -> f64 {
        self.spec.info.current_ma * 1e-3
    }

    /// Expected resting EMG envelope (tone only), µV: the EMG_mean the controller should see.
    pub fn resting_emg_uv(&self) -> f64 {
        self.emg.expected_rms_uv(self.spec.tone_activation)
    }
}

/// What the subject is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SubjectMode {
    /// Relaxed (tone only).
    Relaxed,
    /// Isometric contraction attempt in progress.
    Attempt {
        /// Requested level.
        level: IntentLevel,
        /// Time since the attempt began, s.
        elapsed_s: f64,
        /// Plateau activation above tone.
        extra_activation: f64,
    },
}

/// Subject state (small, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectState {
    /// Current mode.
    pub mode: SubjectMode,
    /// Relaxed net torque (OU process), N·m.
    pub tone_torque_nm: f64,
    /// EMG ratio actually aimed at in the last attempt (r = r* e^{σz}); NaN before any attempt.
    pub last_ratio: f64,
    /// Random generator of the behaviour (attempts and tone).
    pub rng: Rng,
    /// Normal draws of the tone from `rng` (ziggurat, see [`crate::elbow::noise`]).
    pub gauss: Gauss,
    /// Time since the last tone update, s (see [`TONE_UPDATE_S`]).
    pub tone_elapsed_s: f64,
}

impl SubjectState {
    /// Relaxed subject with its own random stream.
    pub fn new(seed: u64) -> Self {
        Self { mode: SubjectMode::Relaxed, tone_torque_nm: 0.0, last_ratio: f64::NAN, rng: Rng::new(seed), gauss: Gauss::new(), tone_elapsed_s: 0.0 }
    }
}

/// Subject outputs of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SubjectOutput {
    /// Voluntary biceps activation that drives the EMG, in [0, 1].
    pub activation: f64,
    /// Net voluntary elbow torque, N·m (positive = flexion).
    pub voluntary_torque_nm: f64,
    /// An attempt is in progress.
    pub attempting: bool,
}

/// Start an isometric contraction attempt at `level` (draws the achieved EMG ratio).
/// Returns the ratio r the subject will reach (plateau envelope / resting envelope, on average).
pub fn begin_attempt(params: &SubjectParams, state: &mut SubjectState, level: IntentLevel) -> f64 {
    let s = &params.spec;
    let aim = match level {
        IntentLevel::Deg60 => s.target_ratio_60,
        IntentLevel::Deg90 => s.target_ratio_90,
    };
    let r = aim * crate::math::exp(s.ratio_log_sd * state.rng.normal());
    let rest = params.resting_emg_uv();
    let u_plateau = params.emg.activation_for_rms(r * rest);
    let extra = (u_plateau - s.tone_activation).max(0.0);
    state.mode = SubjectMode::Attempt { level, elapsed_s: 0.0, extra_activation: extra };
    state.last_ratio = r;
    r
}

/// Stop any attempt now (relax).
pub fn relax(state: &mut SubjectState) {
    state.mode = SubjectMode::Relaxed;
}

/// Advance the subject by `dt_s`. Allocation-free.
#[inline]
pub fn step(params: &SubjectParams, state: &mut SubjectState, dt_s: f64) -> SubjectOutput {
    let s = &params.spec;
    // OU relaxed torque: exact discretisation over the elapsed time, updated every TONE_UPDATE_S
    // (or every step when steps are longer) and held in between
    state.tone_elapsed_s += dt_s;
    if state.tone_elapsed_s >= TONE_UPDATE_S - 1e-9 {
        let h = state.tone_elapsed_s;
        let (a, b) = if (h - TONE_UPDATE_S).abs() < 1e-9 { params.ou_cached } else { ou_constants(s, h) };
        state.tone_torque_nm = a * state.tone_torque_nm + b * state.gauss.next(&mut state.rng);
        state.tone_elapsed_s = 0.0;
    }
    // activation above the tone: the attempt's profile (rise, hold, fall), 0 when relaxed
    let mut extra = 0.0;
    if let SubjectMode::Attempt { level, elapsed_s, extra_activation } = state.mode {
        let t = elapsed_s + dt_s;
        let (r, h, f) = (s.attempt_rise_s, s.attempt_hold_s, s.attempt_fall_s);
        let shape = if t < r {
            t / r
        } else if t < r + h {
            1.0
        } else if t < r + h + f {
            1.0 - (t - r - h) / f
        } else {
            -1.0
        };
        if shape < 0.0 {
            state.mode = SubjectMode::Relaxed;
        } else {
            extra = extra_activation * shape;
            state.mode = SubjectMode::Attempt { level, elapsed_s: t, extra_activation };
        }
    }
    SubjectOutput {
        activation: activation_of(s, extra),
        voluntary_torque_nm: state.tone_torque_nm + extra_torque_of(s, extra),
        attempting: matches!(state.mode, SubjectMode::Attempt { .. }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_summary_matches_thesis_text() {
        // E-Sec 3.1: age 27 ± 2.53, mass 83 ± 21.16 kg, height 180.83 ± 11.90 cm (mean ± SD)
        // (from the table: mass SD is 21.44 kg; the text's 21.16 does not follow from E-Table 3.1)
        let n = 6.0;
        let mean = |f: &dyn Fn(&SubjectInfo) -> f64| E_TABLE_3_1.iter().map(f).sum::<f64>() / n;
        let sd = |f: &dyn Fn(&SubjectInfo) -> f64| {
            let m = mean(f);
            crate::math::sqrt(E_TABLE_3_1.iter().map(|s| (f(s) - m) * (f(s) - m)).sum::<f64>() / (n - 1.0))
        };
        assert!((mean(&|s| s.age_years as f64) - 27.0).abs() < 1e-9);
        assert!((sd(&|s| s.age_years as f64) - 2.53).abs() < 0.005);
        assert!((mean(&|s| s.body_mass_kg) - 82.83).abs() < 0.01);
        // the thesis states 21.16 kg; the table's sample SD is 21.44 kg (population SD 19.57 kg)
        assert!((sd(&|s| s.body_mass_kg) - 21.44).abs() < 0.01);
        assert!((mean(&|s| s.height_m * 100.0) - 180.83).abs() < 0.01);
        assert!((sd(&|s| s.height_m * 100.0) - 11.90).abs() < 0.01);
        assert_eq!(E_TABLE_3_1.iter().filter(|s| s.sex == Sex::Male).count(), 4);
    }

    #[test]
    fn attempt_profile_and_determinism() {
        let p = SubjectParams::new(SubjectSpec::draw(2, &VariabilitySpec::default(), &mut Rng::new(9))).unwrap();
        let mut a = SubjectState::new(4);
        let mut b = SubjectState::new(4);
        let ra = begin_attempt(&p, &mut a, IntentLevel::Deg90);
        let rb = begin_attempt(&p, &mut b, IntentLevel::Deg90);
        assert_eq!(ra, rb);
        let mut peak: f64 = 0.0;
        let mut n_att = 0;
        for _ in 0..3000 {
            let oa = step(&p, &mut a, 1e-3);
            let ob = step(&p, &mut b, 1e-3);
            assert_eq!(oa, ob);
            assert_eq!(oa.voluntary_torque_nm, a.tone_torque_nm); // isometric by default
            peak = peak.max(oa.activation);
            n_att += oa.attempting as usize;
        }
        assert_eq!(a.mode, SubjectMode::Relaxed);
        assert!((n_att as f64 - 2000.0).abs() <= 2.0, "{n_att}");
        let want = p.emg().activation_for_rms(ra * p.resting_emg_uv());
        assert!((peak - want).abs() < 1e-9, "{peak} vs {want}");
    }
}
