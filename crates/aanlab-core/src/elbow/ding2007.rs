//! FES-driven muscle force: the Ding et al. 2007 pulse-width/frequency model with the
//! Ding et al. 2003 fatigue states.
//!
//! Sources
//! - **D03**: Ding J, Wexler AS, Binder-Macleod SA (2003) "Mathematical models for fatigue
//!   minimization during functional electrical stimulation", J Electromyogr Kinesiol 13:575-588.
//!   Force model (D03 Eq. 1-2) and fatigue model (D03 Eq. 5, 9, 11).
//! - **D07**: Ding J, Chou L-W, Kesar TM, Lee SCK, Johnston TE, Wexler AS, Binder-Macleod SA (2007)
//!   "Mathematical model that predicts the force-intensity and force-frequency relationships after
//!   spinal cord injuries", Muscle Nerve 36:214-222. Pulse-duration scaling of A and the
//!   quadriceps parameter set used here as the default.
//! - **H18**: Hmed AB, Bakir T, Garnier YM, Sakly A, Lepers R, Binczak S (2018) "An approach to a
//!   muscle force model with force-pulse amplitude relationship of human quadriceps muscles",
//!   Comput Biol Med 101:218-228. Sigmoidal (tanh) force-amplitude relationship.
//! - **RV98**: Riener R, Veltink PH (1998) "A model of muscle fatigue during electrical
//!   stimulation", IEEE Trans Biomed Eng 45:105-113. Optional fitness state μ (off by default).
//!
//! Equations (SI: s, N; PW in s inside the core)
//! ```text
//! S(t)     = Σ_i R_i exp(-(t - t_i)/τc)                      (running sum, no pulse history)
//! R_i      = 1 + (R0 - 1) exp(-(t_i - t_{i-1})/τc),  R0 = Km + 1.04,  R_1 = 1      (D03 Eq. 1)
//! dCN/dt   = S(t)/τc - CN/τc                                                      (D03 Eq. 1)
//! dF/dt    = A_eff CN/(Km + CN) - F/(τ1 + τ2 CN/(Km + CN))                        (D03 Eq. 2)
//! A_eff    = max(A, 0) · g(PW) · λ(I) · μ          (μ ≡ 1 unless `fitness_enabled`)
//! g(PW)    = 1 - exp(-(PW - pd0)/pdt) for PW > pd0, else 0                        (D07)
//! λ(I)     = max(0, tanh(bs (I - Is)) + cr) / (tanh(bs (I_ref - Is)) + cr)        (H18 shape)
//! dA/dt    = -(A - A_rest)/τfat + αA F                                            (D03 Eq. 5)
//! dτ1/dt   = -(τ1 - τ1_rest)/τfat + ατ1 F                                         (D03 Eq. 9)
//! dKm/dt   = -(Km - Km_rest)/τfat + αKm F                                         (D03 Eq. 11)
//! dμ/dt    = (μmin - μ) a/Tfat + (1 - μ)(1 - a)/Trec,  a = min(g λ, 1) CN/(Km + CN)   (RV98)
//! ```
//! `g` and `λ` use the width and amplitude of the most recent pulse (as D07 does for PW).
//!
//! Integration: between two events `S` decays exactly (`S(t0+τ) = S0 e^{-τ/τc}`) and the linear
//! CN equation has the exact solution `CN(t0+τ) = (CN0 + S0 τ/τc) e^{-τ/τc}`; the four nonlinear
//! states (F, A, τ1, Km) use classical RK4 with CN evaluated exactly at every stage. Pulses are
//! applied at step boundaries, so no derivative discontinuity falls inside a step.
//!
//! Unit conversions from D03 (which states its parameters in ms): A 3.009 N/ms → N/s ×1000;
//! τ1 50.957 ms; αA = -4.0e-7 ms⁻² → -0.4 s⁻² (×10⁶); ατ1 = 2.1e-5 N⁻¹ (a time per time per
//! newton: the same in ms and s); τfat = 127 s. αKm = 1.9e-5 s⁻¹N⁻¹ (= 1.9e-8 ms⁻¹N⁻¹) is the SI
//! value used by cocofest and the issue; a 2023 re-tabulation of D03 (Bioelectron Med 9:3, Table 2)
//! prints "1.9e-5" next to the unit ms⁻¹N⁻¹, which would be 1000× faster (Km would grow by ~0.4
//! per second at 20 N) and is taken as a unit slip there. The D03 values in ms were checked
//! against that table, not against the 2003 paper itself. The D07 defaults (A = 4920 N/s, τ1 = 0.060601 s, τ2 = 0.001 s,
//! Km = 0.137, τc = 0.011 s, pd0 = 131.405 µs, pdt = 194.138 µs) are already SI here. The
//! combination "D07 force parameters + D03 fatigue rates" is the one used by cocofest's
//! `DingModelPulseWidthFrequencyWithFatigue`; D07 itself did not refit the fatigue rates.
//!
//! Choices that are ours (documented, not in the papers)
//! - `R0` uses the current (fatigued) `Km` state at each pulse by default, since D03 writes
//!   `R0 = Km + 1.04` and makes `Km` a fatigue state; `r0_uses_km_state = false` uses `Km_rest`.
//! - `A` is clamped at 0 inside `A_eff` (the published fatigue law can drive `A` below 0 under
//!   very long stimulation; a negative recruitment scale has no meaning and would give F < 0).
//! - The amplitude law of H18 is applied as a recruitment scale of `A` (like D07 does for PW),
//!   normalised to 1 at `current_ref_amp`, so that at the reference amplitude the published D07
//!   model is unchanged. (H18 puts λ on each pulse's `R_i`; we do not.)
//! - `fatigue_rate_scale` multiplies αA, ατ1, αKm (1 = published). See [`Ding2007Spec::biceps`].
//! - Optional RV98 fitness μ (a second, faster fatigue/recovery process, multiplies A_eff), because
//!   over the thesis' FES-only protocol (≈ 6 s of stimulation every 13.14 s, force up to 80 N;
//!   `aanlab.fes.fes_only_protocol`) the D03 states alone give *more* force at 500 µs afterwards
//!   (biceps preset: fatigue index -28.6 %; τ1 grows 0.061 → 0.156 s, relatively faster than A
//!   falls, and the fused-tetanus force ∝ A·τ1), not the 22.37 ± 4.17 % loss the thesis measured
//!   (E-Sec 4.2). With RV98 on top of D03: -20 %; RV98 alone (`fatigue_rate_scale = 0`): +15 %. Its activation `a` is our mapping of the D07 states onto
//!   RV98's normalised activation: recruitment `g λ` (capped at 1) times `CN/(Km + CN)`.
//!   Defaults μmin = 0.2, Tfat = 30 s, Trec = 50 s are RV98's, as used by cocofest's
//!   `VeltinkRienerModelPulseIntensityWithFatigue`.
//! - Optional recruitment layers of μ (`fitness_layers` = K, default 1): surface FES recruits a
//!   spatially fixed set of motor units, more of them as the charge grows, so only the recruited
//!   units fatigue. The pool r ∈ [0, 1] is cut into K layers with their own μ_k; at r = min(gλ, 1)
//!   layer k is recruited to φ_k = clamp(rK − k, 0, 1) and obeys the μ equation above with the
//!   fatigue term φ_k r^(n−1) xⁿ and recovery factor 1 − φ_k x (x = CN/(Km + CN)), and A_eff uses
//!   Σφ_k μ_k / Σφ_k. K = 1 is the equation above.
use crate::error::{in_range, non_negative, positive, ParamError};

/// All parameters of the muscle model, SI units, plain data. Validate with [`Ding2007Params::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ding2007Spec {
    /// τc: time constant of the Ca²⁺-troponin complex CN, s (D07: 0.011 s).
    pub tau_c_s: f64,
    /// A_rest: rested force scaling factor, N/s (D07: 4920 N/s).
    pub a_rest_n_per_s: f64,
    /// τ1_rest: rested force-decline time constant without cross-bridges, s (D07: 0.060601 s).
    pub tau1_rest_s: f64,
    /// τ2: force-decline time constant due to cross-bridge friction, s (D07: 0.001 s).
    pub tau2_s: f64,
    /// Km_rest: rested sensitivity of strongly bound cross-bridges to CN, unitless (D07: 0.137).
    pub km_rest: f64,
    /// Offset in `R0 = Km + r0_km_offset`, unitless (D03: 1.04).
    pub r0_km_offset: f64,
    /// Use the current (fatigued) Km in R0 (`true`, default) or Km_rest (`false`).
    pub r0_uses_km_state: bool,
    /// pd0: pulse-width threshold below which no force is produced, s (D07: 131.405e-6 s).
    pub pd0_s: f64,
    /// pdt: pulse-width scale of the recruitment curve, s (D07: 194.138e-6 s).
    pub pdt_s: f64,
    /// αA: fatigue rate of A, s⁻² (D03: -4.0e-7 ms⁻² = -0.4 s⁻²). Must be ≤ 0.
    pub alpha_a_per_s2: f64,
    /// ατ1: fatigue rate of τ1, N⁻¹ (D03: 2.1e-5 N⁻¹). Must be ≥ 0.
    pub alpha_tau1_per_n: f64,
    /// αKm: fatigue rate of Km, s⁻¹N⁻¹ (D03, SI: 1.9e-5 s⁻¹N⁻¹; see the module notes). Must be ≥ 0.
    pub alpha_km_per_s_n: f64,
    /// τfat: recovery time constant of A, τ1, Km, s (D03: 127 s).
    pub tau_fat_s: f64,
    /// Multiplier of αA, ατ1, αKm (1 = published rates).
    pub fatigue_rate_scale: f64,
    /// Amplitude at which λ(I) = 1, i.e. at which the force parameters apply, A.
    pub current_ref_amp: f64,
    /// Is: centre of the tanh force-amplitude curve, A (H18 quadriceps: 63.1 mA).
    pub current_sat_amp: f64,
    /// bs: slope of the tanh force-amplitude curve, A⁻¹ (H18 quadriceps: 0.026 mA⁻¹ = 26 A⁻¹).
    pub recruit_slope_per_amp: f64,
    /// cr: offset of the tanh force-amplitude curve, unitless, in (-1, 1] (H18: 0.833).
    pub recruit_offset: f64,
    /// Enable the RV98 fitness state μ (default `false`: the published D07/D03 model).
    pub fitness_enabled: bool,
    /// μmin: lowest fitness, unitless in [0, 1) (RV98: 0.2).
    pub fitness_min: f64,
    /// Tfat: fitness fatigue time constant at full activation, s (RV98: 30 s).
    pub fitness_t_fat_s: f64,
    /// Trec: fitness recovery time constant, s (RV98: 50 s).
    pub fitness_t_rec_s: f64,
    /// n: exponent of the activation in the fitness fatigue term, (μmin − μ) aⁿ/Tfat, unitless in
    /// [1, 4] (RV98: 1). n > 1 makes fatigue grow more than linearly with the stimulation
    /// intensity, as the intensity–endurance-time relation of muscle does (Rohmert's curve: a
    /// power law in the relative intensity with an exponent well above 1 in magnitude; Frey-Law &
    /// Avin 2010, Ergonomics 53:109). Recovery keeps RV98's (1 − a) factor.
    pub fitness_activation_exponent: f64,
    /// K: recruitment layers of the fitness state, 1 to [`MAX_FITNESS_LAYERS`] (1: one μ for the
    /// whole muscle, the RV98 model). Surface stimulation recruits its motor units in a spatially
    /// fixed order — the same units on every pulse, more (deeper) ones as the charge grows
    /// (Maffiuletti 2010, Eur J Appl Physiol 110:223; Bickel, Gregory & Dean 2011, Eur J Appl
    /// Physiol 111:2399) — so only the recruited units fatigue, and a higher PW reaches fresh
    /// ones (which is what the thesis' PW offset, E-Eq 2.8, exploits). With K > 1 the recruitable
    /// pool r ∈ [0, 1] is cut into K equal layers, each with its own μ_k; at recruitment
    /// r = min(gλ, 1) layer k is recruited to the fraction φ_k = clamp(rK − k, 0, 1) and
    /// dμ_k/dt = (μmin − μ_k) φ_k r^(n−1) xⁿ/Tfat + (1 − μ_k)(1 − φ_k x)/Trec (x = CN/(Km + CN)):
    /// a recruited unit fatigues with its own activation x times the whole muscle's relative
    /// intensity (r x)^(n−1) (the intensity–endurance relation of `fitness_activation_exponent`),
    /// so the pool's mean fatigue rate is RV98's (r x)ⁿ and K = 1 is the single-pool equation.
    /// A_eff uses the recruited units' mean fitness Σφ_k μ_k / Σφ_k. Requires the Ding 2003 rates
    /// off (`fatigue_rate_scale = 0`).
    pub fitness_layers: u32,
}

/// Most recruitment layers of the fitness state ([`Ding2007Spec::fitness_layers`]).
pub const MAX_FITNESS_LAYERS: usize = 8;

impl Default for Ding2007Spec {
    /// The published quadriceps parameters: D07 force model, D03 fatigue rates, H18 amplitude curve.
    fn default() -> Self {
        Self::quadriceps()
    }
}

/// Physiological cross-sectional-area ratio biceps brachii / quadriceps used by
/// [`Ding2007Spec::biceps`]: 12.7 cm² (biceps, Klein et al. 2002, J Gerontol A 57:M455) over
/// 80.8 cm² (quadriceps CSA of young men, Wu et al. 2021, J Peking Univ Health Sci 53:843).
pub const BICEPS_QUADRICEPS_CSA_RATIO: f64 = 12.7 / 80.8;

/// Recruitment factor of the biceps preset (*chosen*, from the thesis' calibration rule, E-Sec
/// 2.2.5: the current is set so that 250 µs flexes the elbow to 90°). With it the rested biceps
/// preset gives [`BICEPS_CALIBRATION_FORCE_N`] at 250 µs, 40 Hz (fatigue off, end of a 2-s train),
/// i.e. 4.83 × the CSA-scaled force of 16.57 N. It says that the thesis' surface stimulation
/// recruits a larger fraction of the small biceps than D07's protocol did of the quadriceps.
pub const BICEPS_RECRUITMENT_FACTOR: f64 = 4.827;

/// Force the rested biceps preset produces at 250 µs, 40 Hz: the gravity torque of the mean
/// E-Table 3.1 subject's forearm + hand at 90° (82.8 kg × 2.2 % × 9.81 m/s² × 0.180 m = 3.22 N·m,
/// Winter 2009 segment data) over a 0.040 m biceps moment arm (*chosen*, the order of the peak
/// moment arm in Murray et al. 1995, J Biomech 28:513), rounded: 80 N.
pub const BICEPS_CALIBRATION_FORCE_N: f64 = 80.0;

/// Fibre-type factor of the biceps preset: type II fraction of biceps brachii 0.607 (Dahmane et
/// al. 2005, J Biomech 38:2451) over 0.50 for the quadriceps (vastus lateralis; a commonly
/// reported value, *chosen*, not taken from one measured table).
pub const BICEPS_FIBRE_TYPE_FACTOR: f64 = 0.607 / 0.50;

impl Ding2007Spec {
    /// Published quadriceps set (D07 force model + D03 fatigue, SI). Amplitude curve from H18
    /// with I_ref = 63.1 mA (*chosen*: at the reference amplitude λ = 1, model unchanged).
    pub const fn quadriceps() -> Self {
        Self {
            tau_c_s: 0.011,
            a_rest_n_per_s: 4920.0,
            tau1_rest_s: 0.060601,
            tau2_s: 0.001,
            km_rest: 0.137,
            r0_km_offset: 1.04,
            r0_uses_km_state: true,
            pd0_s: 131.405e-6,
            pdt_s: 194.138e-6,
            alpha_a_per_s2: -0.4,
            alpha_tau1_per_n: 2.1e-5,
            alpha_km_per_s_n: 1.9e-5,
            tau_fat_s: 127.0,
            fatigue_rate_scale: 1.0,
            current_ref_amp: 0.0631,
            current_sat_amp: 0.0631,
            recruit_slope_per_amp: 26.0,
            recruit_offset: 0.833,
            fitness_enabled: false,
            fitness_min: 0.2,
            fitness_t_fat_s: 30.0,
            fitness_t_rec_s: 50.0,
            fitness_activation_exponent: 1.0,
            fitness_layers: 1,
        }
    }

    /// Biceps brachii set derived from the quadriceps one (every scaling below is *chosen*):
    /// - Force scale `s = BICEPS_QUADRICEPS_CSA_RATIO × BICEPS_RECRUITMENT_FACTOR`
    ///   (0.157 × 4.827 ≈ 0.759): A_rest × s ≈ 3734 N/s. The CSA ratio alone (A_rest ≈ 773 N/s)
    ///   gives 16.6 N at 250 µs and 35 N at 500 µs, too little to hold any thesis subject's
    ///   forearm at 90°.
    /// - Fatigue rates scaled so that the *relative* fatigue per *relative* force is the same as in
    ///   the quadriceps (the D03 laws are per newton): αA unchanged (dA/A ∝ αA F/A is invariant when
    ///   A and F both scale by s), ατ1 / s and αKm / s; all three then × `BICEPS_FIBRE_TYPE_FACTOR`
    ///   (≈ 1.21, more type II fibres fatigue faster; the same kind of scaling of αA by type II
    ///   fraction is used in cocofest's elbow examples).
    /// - Time constants τc, τ1, τ2, Km and the PW curve pd0, pdt are kept (no biceps fit of D07
    ///   was found).
    /// - Optional RV98 fitness (off, as in every preset): Tfat / `BICEPS_FIBRE_TYPE_FACTOR`
    ///   (≈ 24.7 s), μmin and Trec unchanged.
    /// - Amplitude curve: the H18 quadriceps curve with its current axis scaled by 20/63.1 so that
    ///   the reference amplitude is 20 mA (the mean current of E-Table 3.1 is 19.8 mA): Is = 20 mA,
    ///   bs = 0.026 mA⁻¹ × 63.1/20, I_ref = 20 mA. Force is then zero below ≈ 5.4 mA.
    pub fn biceps() -> Self {
        let q = Self::quadriceps();
        let s = BICEPS_QUADRICEPS_CSA_RATIO * BICEPS_RECRUITMENT_FACTOR;
        let k = BICEPS_FIBRE_TYPE_FACTOR;
        let axis = 0.020 / q.current_sat_amp;
        Self {
            a_rest_n_per_s: q.a_rest_n_per_s * s,
            alpha_a_per_s2: q.alpha_a_per_s2 * k,
            alpha_tau1_per_n: q.alpha_tau1_per_n / s * k,
            alpha_km_per_s_n: q.alpha_km_per_s_n / s * k,
            fitness_t_fat_s: q.fitness_t_fat_s / k,
            current_ref_amp: 0.020,
            current_sat_amp: q.current_sat_amp * axis,
            recruit_slope_per_amp: q.recruit_slope_per_amp / axis,
            ..q
        }
    }
}

/// Validated, immutable muscle parameters. Build with [`Ding2007Params::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ding2007Params {
    spec: Ding2007Spec,
    /// 1 / (tanh(bs (I_ref - Is)) + cr), cached.
    lambda_norm: f64,
}

impl Default for Ding2007Params {
    fn default() -> Self {
        Self::new(Ding2007Spec::quadriceps()).expect("published parameters are valid")
    }
}

impl Ding2007Params {
    /// Validate `spec`; the error names the first offending field, its value and the allowed range.
    pub fn new(spec: Ding2007Spec) -> Result<Self, ParamError> {
        positive("tau_c_s", spec.tau_c_s, "> 0 s")?;
        positive("a_rest_n_per_s", spec.a_rest_n_per_s, "> 0 N/s")?;
        positive("tau1_rest_s", spec.tau1_rest_s, "> 0 s")?;
        non_negative("tau2_s", spec.tau2_s, ">= 0 s")?;
        positive("km_rest", spec.km_rest, "> 0")?;
        in_range("r0_km_offset", spec.r0_km_offset, 0.0, 100.0, "in [0, 100]")?;
        in_range("pd0_s", spec.pd0_s, 0.0, 0.01, "in [0, 0.01] s")?;
        positive("pdt_s", spec.pdt_s, "> 0 s")?;
        in_range("alpha_a_per_s2", spec.alpha_a_per_s2, f64::NEG_INFINITY, 0.0, "<= 0 s^-2")?;
        non_negative("alpha_tau1_per_n", spec.alpha_tau1_per_n, ">= 0 N^-1")?;
        non_negative("alpha_km_per_s_n", spec.alpha_km_per_s_n, ">= 0 s^-1 N^-1")?;
        positive("tau_fat_s", spec.tau_fat_s, "> 0 s")?;
        non_negative("fatigue_rate_scale", spec.fatigue_rate_scale, ">= 0")?;
        positive("current_ref_amp", spec.current_ref_amp, "> 0 A")?;
        positive("current_sat_amp", spec.current_sat_amp, "> 0 A")?;
        positive("recruit_slope_per_amp", spec.recruit_slope_per_amp, "> 0 A^-1")?;
        in_range("recruit_offset", spec.recruit_offset, -1.0, 1.0, "in [-1, 1]")?;
        in_range("fitness_min", spec.fitness_min, 0.0, 0.999, "in [0, 0.999]")?;
        positive("fitness_t_fat_s", spec.fitness_t_fat_s, "> 0 s")?;
        positive("fitness_t_rec_s", spec.fitness_t_rec_s, "> 0 s")?;
        in_range("fitness_activation_exponent", spec.fitness_activation_exponent, 1.0, 4.0, "in [1, 4]")?;
        in_range("fitness_layers", spec.fitness_layers as f64, 1.0, MAX_FITNESS_LAYERS as f64, "an integer in [1, 8]")?;
        if spec.fitness_layers > 1 && spec.fatigue_rate_scale != 0.0 {
            return Err(ParamError {
                field: "fitness_layers",
                value: spec.fitness_layers as f64,
                allowed: "1 unless fatigue_rate_scale = 0 (layers are not implemented with the Ding 2003 rates)",
            });
        }
        let at_ref = crate::math::tanh(spec.recruit_slope_per_amp * (spec.current_ref_amp - spec.current_sat_amp))
            + spec.recruit_offset;
        if at_ref.is_nan() || at_ref <= 1e-9 {
            return Err(ParamError {
                field: "current_ref_amp",
                value: spec.current_ref_amp,
                allowed: "above the recruitment threshold Is + atanh(-cr)/bs",
            });
        }
        Ok(Self { spec, lambda_norm: 1.0 / at_ref })
    }

    /// The published quadriceps set ([`Ding2007Spec::quadriceps`]).
    pub fn quadriceps() -> Self {
        Self::default()
    }

    /// The derived biceps set ([`Ding2007Spec::biceps`]).
    pub fn biceps() -> Self {
        Self::new(Ding2007Spec::biceps()).expect("biceps preset is valid")
    }

    /// The validated values.
    pub fn spec(&self) -> &Ding2007Spec {
        &self.spec
    }

    /// D07 pulse-width recruitment factor g(PW) ∈ [0, 1): 0 at or below pd0, never negative.
    pub fn pw_factor(&self, width_s: f64) -> f64 {
        if width_s > self.spec.pd0_s {
            1.0 - crate::math::exp(-(width_s - self.spec.pd0_s) / self.spec.pdt_s)
        } else {
            0.0
        }
    }

    /// Amplitude recruitment factor λ(I) ≥ 0 (H18 tanh shape), 1 at `current_ref_amp`.
    pub fn current_factor(&self, current_amp: f64) -> f64 {
        let s = &self.spec;
        let raw = crate::math::tanh(s.recruit_slope_per_amp * (current_amp - s.current_sat_amp)) + s.recruit_offset;
        if raw > 0.0 { raw * self.lambda_norm } else { 0.0 }
    }

    /// R0 = Km + 1.04 (D03), with `km` the current state or Km_rest (see `r0_uses_km_state`).
    pub fn r0(&self, km: f64) -> f64 {
        let k = if self.spec.r0_uses_km_state { km } else { self.spec.km_rest };
        k + self.spec.r0_km_offset
    }

    /// R_i = 1 + (R0 - 1) exp(-Δt/τc) for an inter-pulse interval Δt (s); 1 for the first pulse (Δt = ∞).
    pub fn r_i(&self, km: f64, interval_s: f64) -> f64 {
        if interval_s.is_finite() {
            1.0 + (self.r0(km) - 1.0) * crate::math::exp(-interval_s / self.spec.tau_c_s)
        } else {
            1.0
        }
    }
}

/// One stimulation pulse: width and current amplitude. Validated on construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    width_s: f64,
    current_amp: f64,
}

impl Pulse {
    /// A pulse of `width_s` (s, ≥ 0, finite) at `current_amp` (A, ≥ 0, finite).
    pub fn new(width_s: f64, current_amp: f64) -> Result<Self, ParamError> {
        in_range("pulse.width_s", width_s, 0.0, 0.01, "in [0, 0.01] s")?;
        non_negative("pulse.current_amp", current_amp, ">= 0 A")?;
        Ok(Self { width_s, current_amp })
    }

    /// A pulse of `width_s` at the reference amplitude of `params` (λ = 1).
    pub fn at_reference(params: &Ding2007Params, width_s: f64) -> Result<Self, ParamError> {
        Self::new(width_s, params.spec.current_ref_amp)
    }

    /// Pulse width, s.
    pub fn width_s(&self) -> f64 {
        self.width_s
    }

    /// Current amplitude, A.
    pub fn current_amp(&self) -> f64 {
        self.current_amp
    }
}

/// Muscle state (small, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ding2007State {
    /// Time, s.
    pub t_s: f64,
    /// CN: normalised Ca²⁺-troponin complex, unitless.
    pub cn: f64,
    /// F: force, N.
    pub force_n: f64,
    /// A: force scaling factor (fatigue state, before PW/amplitude scaling), N/s.
    pub a_n_per_s: f64,
    /// τ1: force-decline time constant (fatigue state), s.
    pub tau1_s: f64,
    /// Km: cross-bridge sensitivity (fatigue state), unitless.
    pub km: f64,
    /// μ: RV98 fitness, unitless in (μmin, 1]; stays 1 unless `fitness_enabled`. With
    /// recruitment layers (`fitness_layers` = K > 1) the mean of the K layers' μ_k (the fitness of
    /// the whole recruitable pool).
    pub fitness: f64,
    /// μ_k of the recruitment layers k < K (1 beyond K, and unused with K = 1), unitless.
    pub fitness_layer: [f64; MAX_FITNESS_LAYERS],
    /// S = Σ R_i exp(-(t - t_i)/τc), the running pulse sum, unitless.
    pub pulse_sum: f64,
    /// g(PW)·λ(I) of the most recent pulse (0 before the first pulse), unitless.
    pub drive: f64,
    /// Time since the most recent pulse, s (`f64::INFINITY` before the first pulse).
    pub since_pulse_s: f64,
    /// Memo of [`occupancy_and_rate`] at the rested Km, τ1: (CN, x, 1/(τ1 + τ2 x)). CN is
    /// continuous across steps (a pulse changes S, not CN), so a step's end value is the next
    /// step's start value; keyed by CN's bits, a pure function of CN, never stale.
    rested_occupancy: (f64, f64, f64),
    /// Memo of the layers' recruitment split for r = min(gλ, 1), keyed by r's bits (r changes
    /// only with a pulse).
    layer_split: LayerSplit,
}

impl Ding2007State {
    /// Fully rested muscle at time 0: CN = F = 0, fatigue states at rest, no pulse yet.
    pub fn rest(params: &Ding2007Params) -> Self {
        let s = &params.spec;
        Self {
            t_s: 0.0,
            cn: 0.0,
            force_n: 0.0,
            a_n_per_s: s.a_rest_n_per_s,
            tau1_s: s.tau1_rest_s,
            km: s.km_rest,
            fitness: 1.0,
            fitness_layer: [1.0; MAX_FITNESS_LAYERS],
            pulse_sum: 0.0,
            drive: 0.0,
            since_pulse_s: f64::INFINITY,
            rested_occupancy: (-1.0, 0.0, 0.0), // CN ≥ 0: no match
            layer_split: LayerSplit::NONE,
        }
    }
}

/// Deliver a pulse now: `S += R_i`, the drive becomes g(PW)·λ(I) of this pulse (D03 Eq. 1, D07).
pub fn apply_pulse(params: &Ding2007Params, state: &mut Ding2007State, pulse: Pulse) {
    let r = params.r_i(state.km, state.since_pulse_s);
    state.pulse_sum += r;
    state.drive = params.pw_factor(pulse.width_s) * params.current_factor(pulse.current_amp);
    state.since_pulse_s = 0.0;
}

/// Right-hand side of (F, A, τ1, Km, μ) at a given CN.
#[inline]
fn rhs(p: &Ding2007Spec, drive: f64, cn: f64, y: [f64; 5]) -> [f64; 5] {
    let [f, a, tau1, km, mu] = y;
    let x = if cn > 0.0 { cn / (km + cn) } else { 0.0 };
    let a_eff = if a > 0.0 { a * drive * mu } else { 0.0 };
    let df = a_eff * x - f / (tau1 + p.tau2_s * x);
    let k = p.fatigue_rate_scale;
    let da = -(a - p.a_rest_n_per_s) / p.tau_fat_s + k * p.alpha_a_per_s2 * f;
    let dtau1 = -(tau1 - p.tau1_rest_s) / p.tau_fat_s + k * p.alpha_tau1_per_n * f;
    let dkm = -(km - p.km_rest) / p.tau_fat_s + k * p.alpha_km_per_s_n * f;
    let dmu = if p.fitness_enabled {
        let act = (if drive < 1.0 { drive } else { 1.0 }) * x;
        let act_n = activation_power(act, p.fitness_activation_exponent);
        (p.fitness_min - mu) * act_n / p.fitness_t_fat_s + (1.0 - mu) * (1.0 - act) / p.fitness_t_rec_s
    } else {
        0.0
    };
    [df, da, dtau1, dkm, dmu]
}

/// Mean fitness of the units recruited at `drive` (g λ): Σφ_k μ_k / Σφ_k over the state's layers
/// ([`Ding2007Spec::fitness_layers`]); `state.fitness` with one layer or no recruitment.
pub fn recruited_fitness(params: &Ding2007Params, state: &Ding2007State, drive: f64) -> f64 {
    let layers = params.spec.fitness_layers as usize;
    if layers <= 1 {
        return state.fitness;
    }
    let r = if drive < 1.0 { drive } else { 1.0 };
    let LayerSplit { n_full, frac, inv_rk, .. } = LayerSplit::new(r, layers);
    if inv_rk <= 0.0 {
        return state.fitness;
    }
    let mu = &state.fitness_layer;
    let partial = if n_full < layers { frac * mu[n_full] } else { 0.0 };
    (mu[..n_full].iter().sum::<f64>() + partial) * inv_rk
}

/// aⁿ for the fitness fatigue term: exact products for n = 1, 2 (the presets), `pow` otherwise.
#[inline]
fn activation_power(a: f64, n: f64) -> f64 {
    if n == 1.0 {
        a
    } else if n == 2.0 {
        a * a
    } else {
        crate::math::pow(a, n)
    }
}

#[inline]
fn axpy(y: [f64; 5], h: f64, k: [f64; 5]) -> [f64; 5] {
    let mut r = y;
    for i in 0..5 {
        r[i] += h * k[i];
    }
    r
}

/// Precomputed decay factors of a fixed step length `h` (see [`advance_with`]): e^{-h/(2τc)} and
/// e^{-h/τc}. Saves the exponentials of every tick of a fixed-rate loop; bit-identical to
/// [`advance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdvanceConsts {
    h: f64,
    e_half: f64,
    e_full: f64,
    /// e^{-h/τ1_rest} and e^{-h/T_rec}: the exact decay of F and recovery of μ once CN ≈ 0.
    e_tau1: f64,
    e_rec: f64,
    /// h/τc; 1/T_rec and 1/T_fat of the fitness rate dμ/dt = c0 − c1 μ (divisions taken out of
    /// the step).
    h_over_tc: f64,
    inv_t_rec: f64,
    inv_t_fat: f64,
    /// h/2, h/6 of the RK4 stages and 1/τ1_rest (F's decay rate at CN = 0).
    h_half: f64,
    h_sixth: f64,
    inv_tau1_rest: f64,
}

/// Below this, S and CN count as zero for [`advance_with`]'s decay mode (and the session's idle
/// muscle): x = CN/(Km + CN) < 1e-11.
pub const CN_NEGLIGIBLE: f64 = 1e-12;

impl AdvanceConsts {
    /// The factors for step length `h_s` (> 0) and the τc of `params`.
    pub fn new(params: &Ding2007Params, h_s: f64) -> Self {
        let tc = params.spec.tau_c_s;
        let sp = &params.spec;
        Self {
            h: h_s,
            e_half: crate::math::exp(-(0.5 * h_s) / tc),
            e_full: crate::math::exp(-h_s / tc),
            e_tau1: crate::math::exp(-h_s / sp.tau1_rest_s),
            e_rec: crate::math::exp(-h_s / sp.fitness_t_rec_s),
            h_over_tc: h_s / tc,
            inv_t_rec: 1.0 / sp.fitness_t_rec_s,
            inv_t_fat: 1.0 / sp.fitness_t_fat_s,
            h_half: 0.5 * h_s,
            h_sixth: h_s / 6.0,
            inv_tau1_rest: 1.0 / sp.tau1_rest_s,
        }
    }

    /// Step length, s.
    pub fn h_s(&self) -> f64 {
        self.h
    }
}

/// Advance the state by `dt_s` (> 0) without pulses: CN and S exactly, (F, A, τ1, Km, μ) by one RK4
/// step. Keep `dt_s` ≲ 1 ms for accuracy (the tests use ≤ 0.25 ms against a 1e-3 tolerance).
/// Allocates nothing. Non-positive or non-finite `dt_s` leaves the state unchanged.
#[inline]
pub fn advance(params: &Ding2007Params, state: &mut Ding2007State, dt_s: f64) {
    if !dt_s.is_finite() || dt_s <= 0.0 {
        return;
    }
    advance_with(params, state, &AdvanceConsts::new(params, dt_s));
}

/// (x, 1/(τ1 + τ2 x)) with x = CN/(Km + CN), the two CN-dependent factors of dF/dt (D03 Eq. 2),
/// from one division: with κ = Km + CN and D = τ1 κ + τ2 CN, x = CN·D/(κD) and
/// 1/(τ1 + τ2 x) = κ/D = κ²/(κD). `inv_tau1` = 1/τ1 is the value at CN ≤ 0.
#[inline]
fn occupancy_and_rate(cn: f64, km: f64, tau1: f64, tau2: f64, inv_tau1: f64) -> (f64, f64) {
    if cn > 0.0 {
        let kappa = km + cn;
        let d = tau1 * kappa + tau2 * cn;
        let q = 1.0 / (kappa * d);
        (cn * d * q, kappa * kappa * q)
    } else {
        (0.0, inv_tau1)
    }
}

/// [`advance`] by the step length of `k` (its decay factors precomputed).
///
/// While the Ding 2003 fatigue rates are off (`fatigue_rate_scale = 0`) and A, τ1, Km sit at their
/// rested values their derivatives are exactly zero, so only F and μ are integrated: μ, which is
/// linear and slow (time constants ≥ tens of seconds), by one second-order step with the step
/// mean of its coefficients, then F by RK4 with μ linear over the step (as accurate as the 5-state
/// RK4 at the same step against an h/100 reference: `fast_paths_agree_with_the_general_rk4`).
/// If moreover S and CN are negligible
/// (< [`CN_NEGLIGIBLE`], i.e. ≳ 0.3 s after the last pulse) the equations reduce to
/// dF/dt = −F/τ1 and dμ/dt = (1 − μ)/T_rec, advanced by their exact solutions
/// (F ← F e^{-h/τ1}, 1 − μ ← (1 − μ) e^{-h/T_rec}) instead of RK4 (which agrees with them to
/// ~1e-9 relative per 1-ms step).
#[inline]
pub fn advance_with(params: &Ding2007Params, state: &mut Ding2007State, k: &AdvanceConsts) {
    let p = &params.spec;
    let h = k.h;
    let (cn0, s0) = (state.cn, state.pulse_sum);
    let cn_mid = (cn0 + s0 * (0.5 * k.h_over_tc)) * k.e_half;
    let cn_end = (cn0 + s0 * k.h_over_tc) * k.e_full;
    let rested = p.fatigue_rate_scale == 0.0
        && state.a_n_per_s == p.a_rest_n_per_s
        && state.tau1_s == p.tau1_rest_s
        && state.km == p.km_rest;
    if rested && s0 < CN_NEGLIGIBLE && cn0 < CN_NEGLIGIBLE {
        state.force_n *= k.e_tau1;
        if p.fitness_enabled && p.fitness_layers > 1 {
            let layers = p.fitness_layers as usize;
            for mu in &mut state.fitness_layer[..layers] {
                *mu = 1.0 - (1.0 - *mu) * k.e_rec;
            }
            state.fitness = state.fitness_layer[..layers].iter().sum::<f64>() / layers as f64;
        } else if p.fitness_enabled {
            state.fitness = 1.0 - (1.0 - state.fitness) * k.e_rec;
        }
    } else if rested {
        let (a, tau1, km, drive) = (state.a_n_per_s, state.tau1_s, state.km, state.drive);
        let a_d = if a > 0.0 { a * drive } else { 0.0 };
        // x = CN/(Km + CN) and 1/(τ1 + τ2 x) depend on CN only: once per distinct CN (the two
        // midpoint stages share theirs, and the start is the previous step's end)
        let inv_tau1 = k.inv_tau1_rest; // τ1 is at rest in this branch
        let xd = |cn: f64| occupancy_and_rate(cn, km, tau1, p.tau2_s, inv_tau1);
        let memo = state.rested_occupancy;
        let x0 = if memo.0.to_bits() == cn0.to_bits() { (memo.1, memo.2) } else { xd(cn0) };
        let (x_mid, x_end) = (xd(cn_mid), xd(cn_end));
        state.rested_occupancy = (cn_end, x_end.0, x_end.1);
        let (f0, mu0) = (state.force_n, state.fitness);
        // μ first. dμ/dt = c0(a) − c1(a) μ is linear in μ (a = min(gλ, 1) x the activation), with
        // 1/c1 ≥ min(T_fat, T_rec) ≥ tens of s against h = 1 ms: with the step means of c0, c1
        // (Simpson's rule on a and aⁿ over the CN transient) the step is
        // μ1 = μ0 + h (c̄0 − c̄1 μ0)(1 − h c̄1/2), second order in h c̄1 ≈ 1e-5 (error ~1e-16),
        // instead of four RK4 stages of the coupled pair.
        // μ of the recruited units at the step's start and end (A_eff's factor), with layers
        let mut recruited: Option<(f64, f64)> = None;
        let mu1 = if p.fitness_enabled && p.fitness_layers > 1 {
            let r = if drive < 1.0 { drive } else { 1.0 };
            if state.layer_split.r_bits != r.to_bits() {
                state.layer_split = LayerSplit::new(r, p.fitness_layers as usize);
            }
            let (mu_pool, rec0, rec1) =
                step_fitness_layers(p, k, &mut state.fitness_layer, state.layer_split, r, x0.0, x_mid.0, x_end.0);
            recruited = Some((rec0, rec1));
            mu_pool
        } else if p.fitness_enabled {
            let act_scale = if drive < 1.0 { drive } else { 1.0 };
            let n = p.fitness_activation_exponent;
            let act = act_scale * ((x0.0 + 4.0 * x_mid.0 + x_end.0) * (1.0 / 6.0));
            // fatigue rate ∝ aⁿ, recovery ∝ (1 − a): c1 = (1 − a)/Trec + aⁿ/Tfat,
            // c0 = (1 − a)/Trec + μmin aⁿ/Tfat, each with its Simpson step mean
            let act_n = if n == 1.0 {
                act
            } else {
                let pw = |x: f64| activation_power(act_scale * x, n);
                (pw(x0.0) + 4.0 * pw(x_mid.0) + pw(x_end.0)) * (1.0 / 6.0)
            };
            let rec = (1.0 - act) * k.inv_t_rec;
            let (c1, c0) = (rec + act_n * k.inv_t_fat, rec + act_n * (p.fitness_min * k.inv_t_fat));
            mu0 + h * (c0 - c1 * mu0) * (1.0 - k.h_half * c1)
        } else {
            mu0
        };
        let (mf0, mf1) = match recruited {
            Some(pair) => pair,
            None => (mu0, mu1),
        };
        // F by RK4 with μ linear over the step (its change per step is ≲ 1e-5 relative)
        let (a0, a_mid, a1) = (a_d * mf0, a_d * (0.5 * (mf0 + mf1)), a_d * mf1);
        let df = |(x, inv_d): (f64, f64), a_eff: f64, f: f64| a_eff * x - f * inv_d;
        let h2 = k.h_half;
        let k1f = df(x0, a0, f0);
        let k2f = df(x_mid, a_mid, f0 + h2 * k1f);
        let k3f = df(x_mid, a_mid, f0 + h2 * k2f);
        let k4f = df(x_end, a1, f0 + h * k3f);
        let fnew = f0 + k.h_sixth * (k1f + 2.0 * k2f + 2.0 * k3f + k4f);
        state.force_n = if fnew > 0.0 { fnew } else { 0.0 };
        state.fitness = mu1;
    } else {
        let y = [state.force_n, state.a_n_per_s, state.tau1_s, state.km, state.fitness];
        let k1 = rhs(p, state.drive, cn0, y);
        let k2 = rhs(p, state.drive, cn_mid, axpy(y, 0.5 * h, k1));
        let k3 = rhs(p, state.drive, cn_mid, axpy(y, 0.5 * h, k2));
        let k4 = rhs(p, state.drive, cn_end, axpy(y, h, k3));
        let mut yn = [0.0; 5];
        for i in 0..5 {
            yn[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        state.force_n = if yn[0] > 0.0 { yn[0] } else { 0.0 };
        state.a_n_per_s = yn[1];
        state.tau1_s = yn[2];
        state.km = yn[3];
        state.fitness = yn[4];
    }
    state.cn = cn_end;
    state.pulse_sum = s0 * k.e_full;
    state.since_pulse_s += h;
    state.t_s += h;
}

/// The layers' step of [`advance_with`]'s rested path: each μ_k by the same second-order step as
/// the single μ, with fatigue term φ_k r^(n−1) xⁿ and recovery factor 1 − φ_k x (Simpson means of
/// x and xⁿ over the step). Returns (pool mean of the new μ_k, recruited mean at the start,
/// recruited mean at the end).
#[allow(clippy::too_many_arguments)]
#[inline]
fn step_fitness_layers(p: &Ding2007Spec, k: &AdvanceConsts, mu: &mut [f64; MAX_FITNESS_LAYERS],
                       split: LayerSplit, r: f64, x0: f64, x_mid: f64, x_end: f64) -> (f64, f64, f64) {
    let layers = p.fitness_layers as usize;
    let n = p.fitness_activation_exponent;
    let x_mean = (x0 + 4.0 * x_mid + x_end) * (1.0 / 6.0);
    let xn_mean = if n == 1.0 {
        x_mean
    } else {
        (activation_power(x0, n) + 4.0 * activation_power(x_mid, n) + activation_power(x_end, n)) * (1.0 / 6.0)
    };
    // the whole muscle's intensity factor (r x)^(n−1): r^(n−1) here, x^(n−1) inside xn_mean
    let r_pow = activation_power(r, n - 1.0);
    // μ1 = μ0 + h (c0 − c1 μ0)(1 − h c1/2) = α + β μ0 for a layer recruited to φ: the layers
    // recruited fully share (α, β), so do the unrecruited ones; at most one is recruited in part
    let coef = |phi: f64| {
        let act = phi * x_mean;
        let act_n = phi * r_pow * xn_mean;
        let rec = (1.0 - act) * k.inv_t_rec;
        let (c1, c0) = (rec + act_n * k.inv_t_fat, rec + act_n * (p.fitness_min * k.inv_t_fat));
        let g = k.h * (1.0 - k.h_half * c1);
        (c0 * g, 1.0 - c1 * g)
    };
    let LayerSplit { n_full, frac, inv_rk, inv_layers, .. } = split;
    let (full_a, full_b) = coef(1.0);
    let (mut sum0, mut sum1, mut pool) = (0.0, 0.0, 0.0);
    for m in &mut mu[..n_full] {
        let m0 = *m;
        let m1 = full_a + full_b * m0;
        *m = m1;
        sum0 += m0;
        sum1 += m1;
    }
    pool += sum1;
    if n_full < layers {
        let (part_a, part_b) = coef(frac);
        let m0 = mu[n_full];
        let m1 = part_a + part_b * m0;
        mu[n_full] = m1;
        sum0 += frac * m0;
        sum1 += frac * m1;
        pool += m1;
        // unrecruited: c0 = c1 = 1/T_rec, so α + β = 1 and μ1 = 1 − β (1 − μ0)
        let (_, none_b) = coef(0.0);
        for m in &mut mu[n_full + 1..layers] {
            let m1 = 1.0 - none_b * (1.0 - *m);
            *m = m1;
            pool += m1;
        }
    }
    let pool = pool * inv_layers;
    if inv_rk > 0.0 { (pool, sum0 * inv_rk, sum1 * inv_rk) } else { (pool, pool, pool) }
}

/// The recruitment split of K layers at r ∈ [0, 1]: layers below ⌊rK⌋ are recruited fully, layer
/// ⌊rK⌋ to rK − ⌊rK⌋, those above not at all; Σφ_k = rK.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LayerSplit {
    /// r's bits (the memo key).
    r_bits: u64,
    /// ⌊rK⌋, at most K.
    n_full: usize,
    /// rK − ⌊rK⌋ (0 when all K are recruited).
    frac: f64,
    /// 1/(rK), or 0 for r = 0.
    inv_rk: f64,
    /// 1/K.
    inv_layers: f64,
}

impl LayerSplit {
    /// Matches no r (a NaN's bits).
    const NONE: Self = Self { r_bits: u64::MAX, n_full: 0, frac: 0.0, inv_rk: 0.0, inv_layers: 1.0 };

    fn new(r: f64, layers: usize) -> Self {
        let rk = r * layers as f64;
        let n_full = (rk as usize).min(layers); // r ≥ 0 (a NaN casts to 0)
        Self {
            r_bits: r.to_bits(),
            n_full,
            frac: if n_full < layers { rk - n_full as f64 } else { 0.0 },
            inv_rk: if rk > 0.0 { 1.0 / rk } else { 0.0 },
            inv_layers: 1.0 / layers as f64,
        }
    }
}

/// One control-loop step with precomputed decay factors: deliver `pulse` (if any), then
/// [`advance_with`] (the fixed-rate form of [`step`]).
#[inline]
pub fn step_with(params: &Ding2007Params, state: &mut Ding2007State, k: &AdvanceConsts, pulse: Option<Pulse>) {
    if let Some(p) = pulse {
        apply_pulse(params, state, p);
    }
    advance_with(params, state, k);
}

/// Peak force (N) over ticks `from..n` of a train of `pulse` every `period` (≥ 1) ticks from tick 0,
/// stepped by `k`, starting from `state` with CN = S = F = 0 and its fatigue states A, τ1, Km, μ
/// held fixed (a frozen muscle: the session's capacity tests). Same equations and RK4 as
/// [`advance_with`] on F alone (the frozen states' derivatives are zero), so it equals stepping a
/// copy of `state` with fatigue and fitness switched off up to rounding, at a fraction of the cost:
/// x = CN/(Km + CN) of a step's end is reused as the next step's start (CN is continuous).
/// Allocation-free.
pub fn frozen_train_peak_n(params: &Ding2007Params, state: &Ding2007State, k: &AdvanceConsts, pulse: Pulse,
                           period: u64, n: u64, from: u64) -> f64 {
    let p = &params.spec;
    let (a, tau1, km) = (state.a_n_per_s, state.tau1_s, state.km);
    let drive = params.pw_factor(pulse.width_s) * params.current_factor(pulse.current_amp);
    let mu = recruited_fitness(params, state, drive);
    let a_eff = if a > 0.0 { a * drive * mu } else { 0.0 };
    let inv_tau1 = 1.0 / tau1;
    let xd = |cn: f64| occupancy_and_rate(cn, km, tau1, p.tau2_s, inv_tau1);
    let df = |(x, inv_d): (f64, f64), f: f64| a_eff * x - f * inv_d;
    let (h, h2, h6) = (k.h, k.h_half, k.h_sixth);
    let (mut cn, mut s, mut f, mut since) = (0.0f64, 0.0f64, 0.0f64, f64::INFINITY);
    let mut x0 = xd(0.0);
    let mut peak = 0.0f64;
    let mut phase = 0u64;
    for i in 0..n {
        if phase == 0 {
            s += params.r_i(km, since);
            since = 0.0;
        }
        phase += 1;
        if phase == period {
            phase = 0;
        }
        let cn_mid = (cn + s * (0.5 * k.h_over_tc)) * k.e_half;
        let cn_end = (cn + s * k.h_over_tc) * k.e_full;
        let (x_mid, x_end) = (xd(cn_mid), xd(cn_end));
        let k1 = df(x0, f);
        let k2 = df(x_mid, f + h2 * k1);
        let k3 = df(x_mid, f + h2 * k2);
        let k4 = df(x_end, f + h * k3);
        let fnew = f + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        f = if fnew > 0.0 { fnew } else { 0.0 };
        cn = cn_end;
        s *= k.e_full;
        since += h;
        x0 = x_end;
        if i >= from && f > peak {
            peak = f;
        }
    }
    peak
}

/// Advance by `duration_s` in equal sub-steps no longer than `max_dt_s`.
pub fn advance_by(params: &Ding2007Params, state: &mut Ding2007State, duration_s: f64, max_dt_s: f64) {
    if duration_s.is_nan() || duration_s <= 0.0 || max_dt_s.is_nan() || max_dt_s <= 0.0 {
        return;
    }
    let n = crate::math::ceil(duration_s / max_dt_s - 1e-9);
    let n = if n < 1.0 { 1.0 } else { n };
    let h = duration_s / n;
    let start = state.t_s;
    let steps = n as u64;
    for i in 0..steps {
        advance(params, state, h);
        // keep the clock free of round-off drift
        state.t_s = start + (i + 1) as f64 * h;
    }
}

/// One control-loop step: deliver `pulse` (if any) at the start, then advance by `dt_s`.
#[inline]
pub fn step(params: &Ding2007Params, state: &mut Ding2007State, dt_s: f64, pulse: Option<Pulse>) {
    if let Some(p) = pulse {
        apply_pulse(params, state, p);
    }
    advance(params, state, dt_s);
}

/// Simulate from `state` through a pulse train, recording the state at each `t_eval_s`.
///
/// `pulse_times_s` strictly increasing, `pulses` of the same length, `t_eval_s` non-decreasing,
/// both at or after `state.t_s`; `out.len() == t_eval_s.len()`. A pulse at exactly an evaluation
/// time is delivered before that sample is recorded. Sub-steps are at most `max_dt_s` long and
/// end exactly on every pulse and evaluation time. Allocates nothing.
pub fn simulate(
    params: &Ding2007Params,
    state: &mut Ding2007State,
    pulse_times_s: &[f64],
    pulses: &[Pulse],
    t_eval_s: &[f64],
    max_dt_s: f64,
    out: &mut [Ding2007State],
) -> Result<(), ParamError> {
    positive("max_dt_s", max_dt_s, "> 0 s")?;
    if pulses.len() != pulse_times_s.len() {
        return Err(ParamError { field: "pulses", value: pulses.len() as f64, allowed: "same length as pulse_times_s" });
    }
    if out.len() != t_eval_s.len() {
        return Err(ParamError { field: "out", value: out.len() as f64, allowed: "same length as t_eval_s" });
    }
    let mut prev = state.t_s;
    for (i, &t) in pulse_times_s.iter().enumerate() {
        let ok = t.is_finite() && (if i == 0 { t >= prev } else { t > prev });
        if !ok {
            return Err(ParamError { field: "pulse_times_s", value: t, allowed: "finite, strictly increasing, >= start time" });
        }
        prev = t;
    }
    let mut prev = state.t_s;
    for &t in t_eval_s {
        if !(t.is_finite() && t >= prev) {
            return Err(ParamError { field: "t_eval_s", value: t, allowed: "finite, non-decreasing, >= start time" });
        }
        prev = t;
    }
    let mut k = 0usize;
    for (j, &te) in t_eval_s.iter().enumerate() {
        while k < pulse_times_s.len() && pulse_times_s[k] <= te {
            let tp = pulse_times_s[k];
            advance_by(params, state, tp - state.t_s, max_dt_s);
            state.t_s = tp;
            apply_pulse(params, state, pulses[k]);
            k += 1;
        }
        advance_by(params, state, te - state.t_s, max_dt_s);
        state.t_s = te;
        out[j] = *state;
    }
    Ok(())
}

/// Force–velocity of the stimulated muscle (the Ding model is isometric): applied where the
/// force becomes elbow torque (see `crate::elbow::plant`).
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

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    #[test]
    fn published_defaults_validate_and_biceps_is_derived() {
        let q = Ding2007Params::quadriceps();
        assert_eq!(q.spec().a_rest_n_per_s, 4920.0);
        let b = Ding2007Params::biceps();
        assert!(close(b.spec().a_rest_n_per_s, 4920.0 * 12.7 / 80.8 * 4.827, 1e-12));
        assert!(!b.spec().fitness_enabled && !q.spec().fitness_enabled);
        assert!(close(b.spec().fitness_t_fat_s, 30.0 / (0.607 / 0.5), 1e-12));
        assert!(close(b.spec().alpha_a_per_s2, -0.4 * 0.607 / 0.5, 1e-12));
        // λ = 1 at the reference amplitude for both presets
        assert!(close(q.current_factor(q.spec().current_ref_amp), 1.0, 1e-12));
        assert!(close(b.current_factor(0.020), 1.0, 1e-12));
    }

    #[test]
    fn invalid_field_is_named() {
        let e = Ding2007Params::new(Ding2007Spec { tau_c_s: -1.0, ..Ding2007Spec::quadriceps() }).unwrap_err();
        assert_eq!(e.field, "tau_c_s");
        let e = Ding2007Params::new(Ding2007Spec { alpha_a_per_s2: 0.1, ..Ding2007Spec::quadriceps() }).unwrap_err();
        assert_eq!(e.field, "alpha_a_per_s2");
        for n in [0.5, 4.5, f64::NAN] {
            let e = Ding2007Params::new(Ding2007Spec { fitness_activation_exponent: n, ..Ding2007Spec::biceps() }).unwrap_err();
            assert_eq!(e.field, "fitness_activation_exponent");
        }
        assert!(Pulse::new(-1e-6, 0.02).is_err());
        assert!(Pulse::new(f64::NAN, 0.02).is_err());
    }

    #[test]
    fn cn_and_sum_decay_exactly_without_pulses() {
        // with S0 and CN0 given, CN(t) = (CN0 + S0 t/τc) e^{-t/τc} and S(t) = S0 e^{-t/τc}
        let p = Ding2007Params::quadriceps();
        let mut s = Ding2007State::rest(&p);
        s.cn = 0.3;
        s.pulse_sum = 1.7;
        let tc = p.spec().tau_c_s;
        advance_by(&p, &mut s, 0.05, 1e-3);
        let e = (-0.05f64 / tc).exp();
        assert!(close(s.pulse_sum, 1.7 * e, 1e-12));
        assert!(close(s.cn, (0.3 + 1.7 * 0.05 / tc) * e, 1e-12));
    }

    #[test]
    fn r_i_formula() {
        let p = Ding2007Params::quadriceps();
        let km = 0.2;
        let dt = 0.025;
        let expect = 1.0 + (km + 1.04 - 1.0) * (-dt / 0.011f64).exp();
        assert!(close(p.r_i(km, dt), expect, 1e-14));
        assert_eq!(p.r_i(km, f64::INFINITY), 1.0);
        // the running sum equals the explicit sum Σ R_i exp(-(t - t_i)/τc)
        let mut s = Ding2007State::rest(&p);
        let times = [0.0, 0.025, 0.04, 0.09];
        let mut explicit_r = [0.0; 4];
        for (i, &t) in times.iter().enumerate() {
            let d = t - s.t_s;
            advance_by(&p, &mut s, d, 2.5e-4);
            let km_now = s.km;
            explicit_r[i] = if i == 0 { 1.0 } else { p.r_i(km_now, t - times[i - 1]) };
            apply_pulse(&p, &mut s, Pulse::at_reference(&p, 300e-6).unwrap());
        }
        let d = 0.11 - s.t_s;
        advance_by(&p, &mut s, d, 2.5e-4);
        let explicit: f64 = times.iter().zip(explicit_r).map(|(&ti, r)| r * (-(0.11 - ti) / 0.011f64).exp()).sum();
        assert!(close(s.pulse_sum, explicit, 1e-10));
    }

    #[test]
    fn zero_force_below_threshold_and_never_negative() {
        let p = Ding2007Params::quadriceps();
        assert_eq!(p.pw_factor(100e-6), 0.0);
        assert_eq!(p.pw_factor(131.405e-6), 0.0);
        assert!(p.pw_factor(132e-6) > 0.0);
        let mut s = Ding2007State::rest(&p);
        for i in 0..40 {
            let pulse = Pulse::at_reference(&p, 120e-6).unwrap();
            step(&p, &mut s, 0.0, Some(pulse));
            advance_by(&p, &mut s, 0.025, 2.5e-4);
            assert_eq!(s.force_n, 0.0, "pulse {i}");
        }
        // amplitude below the recruitment threshold: λ = 0
        assert_eq!(p.current_factor(0.0), 0.0);
    }

    #[test]
    fn steady_force_matches_fixed_point_of_f_equation() {
        // with fatigue off and a constant CN, F → A g CN/(Km+CN) · (τ1 + τ2 x): check the F ODE
        let spec = Ding2007Spec { fatigue_rate_scale: 0.0, ..Ding2007Spec::quadriceps() };
        let p = Ding2007Params::new(spec).unwrap();
        let mut s = Ding2007State::rest(&p);
        s.drive = 0.5;
        // hold CN constant by balancing S = CN (dCN/dt = 0) and S decaying: emulate with many advances
        // resetting CN and S each step
        for _ in 0..20000 {
            s.cn = 0.4;
            s.pulse_sum = 0.4;
            advance(&p, &mut s, 1e-4);
        }
        let x = 0.4 / (0.137 + 0.4);
        let f_inf = 4920.0 * 0.5 * x * (0.060601 + 0.001 * x);
        assert!(close(s.force_n, f_inf, 2e-3), "{} vs {}", s.force_n, f_inf);
    }

    #[test]
    fn fatigue_recovers_exponentially_without_force() {
        let p = Ding2007Params::quadriceps();
        let mut s = Ding2007State::rest(&p);
        s.a_n_per_s = 3000.0;
        s.tau1_s = 0.08;
        s.km = 0.3;
        advance_by(&p, &mut s, 127.0, 1e-2);
        let e = (-1.0f64).exp();
        assert!(close(s.a_n_per_s - 4920.0, (3000.0 - 4920.0) * e, 1e-6));
        assert!(close(s.tau1_s - 0.060601, (0.08 - 0.060601) * e, 1e-6));
        assert!(close(s.km - 0.137, (0.3 - 0.137) * e, 1e-6));
    }

    #[test]
    fn fitness_relaxes_to_closed_form() {
        // with constant activation a, μ(t) = μ∞ + (μ0 - μ∞) e^{-t k}, k = a/Tfat + (1-a)/Trec,
        // μ∞ = (μmin a/Tfat + (1-a)/Trec) / k. Hold CN and drive constant to fix a.
        let spec = Ding2007Spec { fitness_enabled: true, fatigue_rate_scale: 0.0, ..Ding2007Spec::quadriceps() };
        let p = Ding2007Params::new(spec).unwrap();
        let mut s = Ding2007State::rest(&p);
        s.drive = 0.6;
        let cn = 0.4;
        for _ in 0..100_000 {
            s.cn = cn;
            s.pulse_sum = cn; // dCN/dt = 0 at the start of each step
            advance(&p, &mut s, 1e-4);
        }
        let a = 0.6 * cn / (0.137 + cn);
        let k = a / 30.0 + (1.0 - a) / 50.0;
        let mu_inf = (0.2 * a / 30.0 + (1.0 - a) / 50.0) / k;
        let expect = mu_inf + (1.0 - mu_inf) * (-10.0 * k).exp();
        assert!(close(s.fitness, expect, 1e-4), "{} vs {}", s.fitness, expect);
        // disabled: μ stays exactly 1
        let q = Ding2007Params::quadriceps();
        let mut s = Ding2007State::rest(&q);
        apply_pulse(&q, &mut s, Pulse::at_reference(&q, 400e-6).unwrap());
        advance_by(&q, &mut s, 1.0, 2.5e-4);
        assert_eq!(s.fitness, 1.0);
    }

    /// The 5-state RK4 of `rhs` over one pulse-free interval `h` (CN exact), written out: the
    /// general path, independent of `advance_with`'s fast paths.
    fn rk4_general(p: &Ding2007Params, b: &mut Ding2007State, h: f64) {
        let (cn0, s0) = (b.cn, b.pulse_sum);
        let tc = p.spec().tau_c_s;
        let cn_mid = (cn0 + s0 * (0.5 * h) / tc) * crate::math::exp(-(0.5 * h) / tc);
        let cn_end = (cn0 + s0 * h / tc) * crate::math::exp(-h / tc);
        let y = [b.force_n, b.a_n_per_s, b.tau1_s, b.km, b.fitness];
        let k1 = rhs(p.spec(), b.drive, cn0, y);
        let k2 = rhs(p.spec(), b.drive, cn_mid, axpy(y, 0.5 * h, k1));
        let k3 = rhs(p.spec(), b.drive, cn_mid, axpy(y, 0.5 * h, k2));
        let k4 = rhs(p.spec(), b.drive, cn_end, axpy(y, h, k3));
        let f = y[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
        let mu = y[4] + h / 6.0 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]);
        b.force_n = f.max(0.0);
        b.fitness = mu;
        b.cn = cn_end;
        b.pulse_sum = s0 * crate::math::exp(-h / tc);
        b.since_pulse_s += h;
        b.t_s += h;
    }

    #[test]
    fn fast_paths_agree_with_the_general_rk4() {
        // RV98 only (D03 rates off), with its linear fatigue term and with the study's quadratic one
        for n in [1.0, 2.0, 1.5] {
            let spec = Ding2007Spec { fitness_enabled: true, fatigue_rate_scale: 0.0, fitness_activation_exponent: n,
                                      ..Ding2007Spec::biceps() };
            fast_paths_agree_with_the_general_rk4_for(Ding2007Params::new(spec).unwrap());
        }
    }

    /// Rested path (F by RK4, μ by a second-order step): against a reference of the general
    /// 5-state RK4 at h/100, it must be as accurate as the general RK4 at the same 1-ms step.
    /// Decay mode (CN ≈ 0): the exact solution F0 e^{-t/τ1}, 1 − (1 − μ0) e^{-t/Trec}.
    fn fast_paths_agree_with_the_general_rk4_for(p: Ding2007Params) {
        let k = AdvanceConsts::new(&p, 1e-3);
        let mut a = Ding2007State::rest(&p);
        let mut b = a;
        let mut r = a;
        let (mut err_fast, mut err_rk4, mut err_mu_fast, mut err_mu_rk4) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for i in 0..2000 {
            let pulse = if i % 25 == 0 && i < 300 { Some(Pulse::at_reference(&p, 300e-6).unwrap()) } else { None };
            step_with(&p, &mut a, &k, pulse);
            if let Some(pl) = pulse {
                apply_pulse(&p, &mut b, pl);
                apply_pulse(&p, &mut r, pl);
            }
            if b.pulse_sum >= CN_NEGLIGIBLE || b.cn >= CN_NEGLIGIBLE {
                rk4_general(&p, &mut b, 1e-3);
                for _ in 0..100 {
                    rk4_general(&p, &mut r, 1e-5);
                }
                let scale = r.force_n.abs().max(1.0);
                err_fast = err_fast.max((a.force_n - r.force_n).abs() / scale);
                err_rk4 = err_rk4.max((b.force_n - r.force_n).abs() / scale);
                err_mu_fast = err_mu_fast.max((a.fitness - r.fitness).abs());
                err_mu_rk4 = err_mu_rk4.max((b.fitness - r.fitness).abs());
            } else {
                // observed: F 1.11e-3 for both (the 1-ms step resolves the steep rise of
                // x = CN/(Km + CN) after a pulse only so far; hence `advance`'s advice of ≤ 1 ms),
                // μ 1.32e-8 for both
                eprintln!("max |ΔF|/F against h/100: fast path {err_fast:.2e}, 5-state RK4 {err_rk4:.2e}; \
                           max |Δμ|: {err_mu_fast:.2e}, {err_mu_rk4:.2e}");
                assert!(err_fast <= 1.5 * err_rk4 + 1e-9, "fast path {err_fast:e} vs RK4 {err_rk4:e}");
                assert!(err_mu_fast <= 1.5 * err_mu_rk4 + 1e-12, "μ: fast path {err_mu_fast:e} vs RK4 {err_mu_rk4:e}");
                // decay mode from here on: compare with the closed form
                let (f0, mu0) = (b.force_n, b.fitness);
                let mut c = b;
                for j in 1..=200 {
                    step_with(&p, &mut c, &k, None);
                    let t = j as f64 * 1e-3;
                    let f = f0 * (-t / p.spec().tau1_rest_s).exp();
                    let mu = 1.0 - (1.0 - mu0) * (-t / p.spec().fitness_t_rec_s).exp();
                    assert!((c.force_n - f).abs() <= 1e-12 * f0.max(1.0), "{} vs {f}", c.force_n);
                    assert!((c.fitness - mu).abs() <= 1e-12);
                }
                assert!(i > 300, "decay mode only after the train");
                return;
            }
        }
        panic!("the muscle never reached the decay mode");
    }

    /// Independent reference of the layered fitness model: classical RK4 on (F, μ_0 … μ_{K−1})
    /// with CN exact, the equations written out from [`Ding2007Spec::fitness_layers`]'s doc.
    fn rk4_layered_reference(p: &Ding2007Params, b: &mut Ding2007State, h: f64) {
        let sp = p.spec();
        let kl = sp.fitness_layers as usize;
        let (cn0, s0) = (b.cn, b.pulse_sum);
        let tc = sp.tau_c_s;
        let cn_at = |t: f64| (cn0 + s0 * t / tc) * crate::math::exp(-t / tc);
        let r = b.drive.min(1.0);
        let phi: Vec<f64> = (0..kl).map(|k| (r * kl as f64 - k as f64).clamp(0.0, 1.0)).collect();
        let n = sp.fitness_activation_exponent;
        let rhs = |cn: f64, y: &[f64]| -> Vec<f64> {
            let x = if cn > 0.0 { cn / (sp.km_rest + cn) } else { 0.0 };
            let sum_phi: f64 = phi.iter().sum();
            let mu_rec = if sum_phi > 0.0 { phi.iter().zip(&y[1..]).map(|(f, m)| f * m).sum::<f64>() / sum_phi } else { 1.0 };
            let mut d = vec![sp.a_rest_n_per_s * b.drive * mu_rec * x - y[0] / (sp.tau1_rest_s + sp.tau2_s * x)];
            for (f, m) in phi.iter().zip(&y[1..]) {
                let a = f * x;
                // fatigue: φ_k r^(n−1) xⁿ (the pool's (r x)ⁿ shared over the recruited units)
                let fat = f * r.powf(n - 1.0) * x.powf(n);
                d.push((sp.fitness_min - m) * fat / sp.fitness_t_fat_s + (1.0 - m) * (1.0 - a) / sp.fitness_t_rec_s);
            }
            d
        };
        let y: Vec<f64> = core::iter::once(b.force_n).chain(b.fitness_layer[..kl].iter().copied()).collect();
        let add = |y: &[f64], c: f64, k: &[f64]| -> Vec<f64> { y.iter().zip(k).map(|(a, b)| a + c * b).collect() };
        let k1 = rhs(cn_at(0.0), &y);
        let k2 = rhs(cn_at(0.5 * h), &add(&y, 0.5 * h, &k1));
        let k3 = rhs(cn_at(0.5 * h), &add(&y, 0.5 * h, &k2));
        let k4 = rhs(cn_at(h), &add(&y, h, &k3));
        for i in 0..=kl {
            let v = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            if i == 0 { b.force_n = v.max(0.0) } else { b.fitness_layer[i - 1] = v }
        }
        b.fitness = b.fitness_layer[..kl].iter().sum::<f64>() / kl as f64;
        b.cn = cn_at(h);
        b.pulse_sum = s0 * crate::math::exp(-h / tc);
        b.since_pulse_s += h;
        b.t_s += h;
    }

    #[test]
    fn fitness_layers_agree_with_an_independent_rk4() {
        // K = 4, PW 300 µs at the reference amplitude: r = g(300 µs) ≈ 0.58, so layers 0 and 1 are
        // recruited fully, layer 2 to ≈ 0.32 and layer 3 not at all
        for n in [1.0, 2.0] {
            let spec = Ding2007Spec { fitness_enabled: true, fatigue_rate_scale: 0.0, fitness_activation_exponent: n,
                                      fitness_layers: 4, ..Ding2007Spec::biceps() };
            let p = Ding2007Params::new(spec).unwrap();
            let k = AdvanceConsts::new(&p, 1e-3);
            let pulse = Pulse::at_reference(&p, 300e-6).unwrap();
            let (mut a, mut r) = (Ding2007State::rest(&p), Ding2007State::rest(&p));
            let (mut err_f, mut err_mu) = (0.0f64, 0.0f64);
            for i in 0..4000 {
                let pl = if i % 25 == 0 && i < 3000 { Some(pulse) } else { None };
                step_with(&p, &mut a, &k, pl);
                if let Some(pl) = pl {
                    apply_pulse(&p, &mut r, pl);
                }
                for _ in 0..100 {
                    rk4_layered_reference(&p, &mut r, 1e-5);
                }
                err_f = err_f.max((a.force_n - r.force_n).abs() / r.force_n.abs().max(1.0));
                for j in 0..4 {
                    err_mu = err_mu.max((a.fitness_layer[j] - r.fitness_layer[j]).abs());
                }
            }
            let m = a.fitness_layer;
            eprintln!("n = {n}: layers {m:?}, max |ΔF|/F {err_f:.2e}, max |Δμ_k| {err_mu:.2e}");
            // the single-pool fast path's own 1-ms error is 1.11e-3 in F (see above)
            assert!(err_f < 2e-3, "F: {err_f:e}");
            assert!(err_mu < 1e-7, "μ_k: {err_mu:e}");
            // fully recruited layers share their equations, the unrecruited one never fatigues
            assert_eq!(m[0].to_bits(), m[1].to_bits());
            assert!(m[0] < m[2] && m[2] < 1.0, "{m:?}");
            assert_eq!(m[3], 1.0);
            assert!(m[0] < 0.99, "3 s of stimulation must fatigue the recruited layers: {m:?}");
            assert!((a.fitness - m[..4].iter().sum::<f64>() / 4.0).abs() < 1e-15);
        }
    }

    #[test]
    fn fully_recruited_layers_are_the_single_pool() {
        // r = min(gλ, 1) = 1 recruits every layer fully: each μ_k then obeys the single-pool
        // equation (activation x), so K = 4 must reproduce K = 1
        let one = Ding2007Spec { fitness_enabled: true, fatigue_rate_scale: 0.0, ..Ding2007Spec::biceps() };
        let p1 = Ding2007Params::new(one).unwrap();
        let p4 = Ding2007Params::new(Ding2007Spec { fitness_layers: 4, ..one }).unwrap();
        let pulse = Pulse::new(500e-6, 0.5).unwrap();
        assert!(p1.pw_factor(500e-6) * p1.current_factor(0.5) >= 1.0, "the test needs r = 1");
        let k = AdvanceConsts::new(&p1, 1e-3);
        let (mut a, mut b) = (Ding2007State::rest(&p1), Ding2007State::rest(&p4));
        for i in 0..3000 {
            let pl = if i % 25 == 0 && i < 2000 { Some(pulse) } else { None };
            step_with(&p1, &mut a, &k, pl);
            step_with(&p4, &mut b, &k, pl);
            // the same equations, up to rounding (the layers' step is arranged as α + β μ)
            assert!((a.force_n - b.force_n).abs() <= 1e-10 * a.force_n.max(1.0), "{i}: {} vs {}", a.force_n, b.force_n);
            assert!((a.fitness - b.fitness).abs() <= 1e-12, "{i}: {} vs {}", a.fitness, b.fitness);
        }
        assert!(a.fitness < 0.98);
    }

    #[test]
    fn recruited_fitness_is_the_recruited_layers_mean() {
        let spec = Ding2007Spec { fitness_enabled: true, fatigue_rate_scale: 0.0, fitness_layers: 4, ..Ding2007Spec::biceps() };
        let p = Ding2007Params::new(spec).unwrap();
        let mut st = Ding2007State::rest(&p);
        st.fitness_layer[..4].copy_from_slice(&[0.5, 0.7, 0.9, 1.0]);
        // rK = 1.5: φ = (1, 0.5, 0, 0)
        assert!((recruited_fitness(&p, &st, 0.375) - (0.5 + 0.5 * 0.7) / 1.5).abs() < 1e-15);
        // r ≥ 1: all four
        assert!((recruited_fitness(&p, &st, 1.3) - 0.775).abs() < 1e-15);
        // no recruitment: the pool value
        st.fitness = 0.775;
        assert_eq!(recruited_fitness(&p, &st, 0.0), 0.775);
        // the frozen train's peak scales with it (F is linear in A_eff)
        let k = AdvanceConsts::new(&p, 1e-3);
        let pulse = Pulse::at_reference(&p, 300e-6).unwrap();
        let rested = Ding2007State::rest(&p);
        let ratio = frozen_train_peak_n(&p, &st, &k, pulse, 25, 1000, 0) / frozen_train_peak_n(&p, &rested, &k, pulse, 25, 1000, 0);
        let r = p.pw_factor(300e-6) * p.current_factor(p.spec().current_ref_amp);
        assert!((ratio - recruited_fitness(&p, &st, r)).abs() < 1e-12, "{ratio}");
    }

    #[test]
    fn fitness_layers_are_validated() {
        let base = Ding2007Spec { fitness_enabled: true, fatigue_rate_scale: 0.0, ..Ding2007Spec::biceps() };
        for bad in [0u32, 9] {
            let e = Ding2007Params::new(Ding2007Spec { fitness_layers: bad, ..base }).unwrap_err();
            assert_eq!(e.field, "fitness_layers");
        }
        let e = Ding2007Params::new(Ding2007Spec { fitness_layers: 2, fatigue_rate_scale: 1.0, ..base }).unwrap_err();
        assert_eq!(e.field, "fitness_layers");
        assert!(Ding2007Params::new(Ding2007Spec { fitness_layers: 8, ..base }).is_ok());
    }

    #[test]
    fn frozen_train_matches_stepping_a_frozen_muscle() {
        // a fatigued state (A, τ1, Km, μ away from rest): the F-only recursion against step_with
        // on a copy with the fatigue and fitness rates off (τ_fat huge: A, τ1, Km drift < 1e-12)
        let base = Ding2007Params::biceps();
        let mut st = Ding2007State::rest(&base);
        st.a_n_per_s *= 0.7;
        st.tau1_s *= 1.3;
        st.km *= 1.2;
        st.fitness = 0.9;
        let spec = Ding2007Spec { fatigue_rate_scale: 0.0, tau_fat_s: 1e12, fitness_enabled: false, ..*base.spec() };
        let frozen = Ding2007Params::new(spec).unwrap();
        let k = AdvanceConsts::new(&base, 1e-3);
        let pulse = Pulse::new(300e-6, 0.05).unwrap();
        for (period, n, from) in [(30u64, 2000u64, 1500u64), (25, 700, 0), (1, 50, 10)] {
            let mut s = Ding2007State { cn: 0.0, force_n: 0.0, pulse_sum: 0.0, since_pulse_s: f64::INFINITY, ..st };
            let mut peak = 0.0f64;
            for i in 0..n {
                step_with(&frozen, &mut s, &k, if i % period == 0 { Some(pulse) } else { None });
                if i >= from && s.force_n > peak {
                    peak = s.force_n;
                }
            }
            let fast = frozen_train_peak_n(&base, &st, &k, pulse, period, n, from);
            assert!(peak > 0.0 && (fast - peak).abs() <= 1e-11 * peak, "{period}: {fast} vs {peak}");
        }
    }

    #[test]
    fn simulate_rejects_bad_input_and_is_deterministic() {
        let p = Ding2007Params::quadriceps();
        let pulse = Pulse::at_reference(&p, 300e-6).unwrap();
        let mut s = Ding2007State::rest(&p);
        let mut out = [s; 2];
        let e = simulate(&p, &mut s, &[0.1, 0.05], &[pulse; 2], &[0.0, 0.2], 2.5e-4, &mut out).unwrap_err();
        assert_eq!(e.field, "pulse_times_s");
        let times: [f64; 40] = core::array::from_fn(|i| i as f64 * 0.025);
        let evals: [f64; 5] = [0.1, 0.3, 0.5, 0.8, 1.0];
        let mut a = [Ding2007State::rest(&p); 5];
        let mut b = a;
        simulate(&p, &mut Ding2007State::rest(&p), &times, &[pulse; 40], &evals, 2.5e-4, &mut a).unwrap();
        simulate(&p, &mut Ding2007State::rest(&p), &times, &[pulse; 40], &evals, 2.5e-4, &mut b).unwrap();
        assert_eq!(a, b);
        assert!(a[4].force_n > 50.0);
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

}
