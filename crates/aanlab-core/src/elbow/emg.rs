//! Stochastic surface EMG of the biceps and the stimulator's EMG channel.
//!
//! The thesis (E-Sec 2.1.2) uses the KT Motion stimulator's own EMG channel: the same electrodes
//! record the biceps EMG when stimulation is off, the signal "already processed by the stimulator"
//! is sent in µV, and recording starts "around three seconds after the stimulation is turned off".
//! The stimulator's processing chain is not described; ours is a standard sEMG amplitude estimator.
//!
//! Model (per control sample of length `dt`):
//! ```text
//! raw_k = (A u_k + e_0) n_k,   n_k ~ N(0, 1) i.i.d.          (amplitude-modulated Gaussian noise)
//! every window of N = round(T_w / dt) samples:  emg = sqrt(Σ raw² / N)   (block RMS, µV)
//! the value is held until the next window completes (`new_sample` marks the update tick);
//! available when the stimulation has been off for ≥ t_blank (3 s); the estimator restarts then.
//! ```
//! For a constant activation u, E[emg²] = (A u + e_0)² exactly (the RMS of a Gaussian is its
//! standard deviation); the relative spread of one value is ≈ 1/sqrt(2N) (7 % for 100 samples).
//! The stimulator streams its processed EMG over Bluetooth (E-Sec 2.1.2), i.e. as a slow sequence of
//! values, which is what the block RMS with sample-and-hold mimics; the window T_w = 0.1 s
//! (10 values per second) is *chosen*. The downward-trend rule of E-Eq 2.1 is meant to compare
//! consecutive *values* (ticks with `new_sample`), not consecutive control ticks.
//! The amplitude–activation relation is taken as linear (a common sEMG–force simplification for
//! isometric contractions of the biceps, e.g. Lawrence & De Luca 1983, J Appl Physiol 54:1653);
//! amplitude A (µV at u = 1) and baseline e_0 (µV, electrode + amplifier noise) are *chosen*:
//! A = 400 µV RMS at maximal voluntary contraction, e_0 = 5 µV RMS (typical surface-EMG orders of
//! magnitude; per-subject values come from `subject`).
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::elbow::noise::Gauss;
use crate::rng::Rng;

/// EMG model and processing parameters (SI except µV for the signal). Validate with [`EmgParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgSpec {
    /// A: RMS amplitude at full voluntary activation u = 1, µV (*chosen* 400).
    pub amplitude_uv: f64,
    /// e_0: baseline noise RMS with the muscle silent, µV (*chosen* 5).
    pub baseline_uv: f64,
    /// T_w: RMS window = interval between processed values, s (*chosen* 0.1).
    pub rms_window_s: f64,
    /// t_blank: time after the stimulation stops before EMG is readable, s (E-Sec 2.1.2: ≈ 3 s).
    pub blank_after_stim_s: f64,
}

impl Default for EmgSpec {
    fn default() -> Self {
        Self { amplitude_uv: 400.0, baseline_uv: 5.0, rms_window_s: 0.1, blank_after_stim_s: 3.0 }
    }
}

/// Validated, immutable EMG parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgParams {
    spec: EmgSpec,
}

impl Default for EmgParams {
    fn default() -> Self {
        Self::new(EmgSpec::default()).expect("defaults are valid")
    }
}

impl EmgParams {
    /// Validate `spec`; the error names the first offending field, its value and the allowed range.
    pub fn new(spec: EmgSpec) -> Result<Self, ParamError> {
        positive("emg.amplitude_uv", spec.amplitude_uv, "> 0 uV")?;
        non_negative("emg.baseline_uv", spec.baseline_uv, ">= 0 uV")?;
        in_range("emg.rms_window_s", spec.rms_window_s, 1e-3, 10.0, "in [0.001, 10] s")?;
        in_range("emg.blank_after_stim_s", spec.blank_after_stim_s, 0.0, 60.0, "in [0, 60] s")?;
        Ok(Self { spec })
    }

    /// The validated values.
    pub fn spec(&self) -> &EmgSpec {
        &self.spec
    }

    /// Expected envelope (µV) at constant activation `u`: `A u + e_0`.
    pub fn expected_rms_uv(&self, activation: f64) -> f64 {
        self.spec.amplitude_uv * activation.clamp(0.0, 1.0) + self.spec.baseline_uv
    }

    /// Activation that gives envelope `emg_uv` on average (inverse of [`Self::expected_rms_uv`], ≥ 0).
    pub fn activation_for_rms(&self, emg_uv: f64) -> f64 {
        ((emg_uv - self.spec.baseline_uv) / self.spec.amplitude_uv).clamp(0.0, 1.0)
    }
}

/// EMG generator + processing state (small, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgState {
    /// Σ raw² of the current window, µV².
    pub sum_square_uv2: f64,
    /// Time accumulated in the current window, s.
    pub window_elapsed_s: f64,
    /// Samples in the current window.
    pub window_count: u32,
    /// Last processed value, µV (0 before the first window completes).
    pub last_emg_uv: f64,
    /// Time since the stimulation was last on, s (∞ at start: never stimulated).
    pub time_since_stim_s: f64,
    /// Noise generator.
    pub rng: Rng,
    /// Normal draws from `rng` (ziggurat, see [`crate::elbow::noise`]).
    pub gauss: Gauss,
}

impl EmgState {
    /// Fresh state: no stimulation so far (EMG readable from the first sample).
    pub fn new(seed: u64) -> Self {
        Self { sum_square_uv2: 0.0, window_elapsed_s: 0.0, window_count: 0, last_emg_uv: 0.0, time_since_stim_s: f64::INFINITY, rng: Rng::new(seed), gauss: Gauss::new() }
    }
}

/// One processed EMG sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmgOutput {
    /// Raw (unprocessed) sEMG sample, µV (0 while not available: the blanked channel draws no sample).
    pub raw_uv: f64,
    /// Processed EMG value (block RMS, held between updates), µV (0 while not available or before
    /// the first window after availability has completed).
    pub emg_uv: f64,
    /// A new processed value arrived at this tick.
    pub new_sample: bool,
    /// The stimulator delivers EMG (stimulation off for ≥ t_blank).
    pub available: bool,
}

/// `u.clamp(0, 1)` if finite, else 0.
#[inline]
fn unit_activation(u: f64) -> f64 {
    if u.is_finite() { u.clamp(0.0, 1.0) } else { 0.0 }
}

/// Advance by one sample of length `dt_s` with voluntary activation `activation` ∈ [0, 1]
/// (clamped; non-finite → 0) and the stimulation flag of this tick. Allocation-free.
#[inline]
pub fn step(params: &EmgParams, state: &mut EmgState, activation: f64, stim_on: bool, dt_s: f64) -> EmgOutput {
    let s = &params.spec;
    if stim_on {
        state.time_since_stim_s = 0.0;
    } else {
        state.time_since_stim_s += dt_s;
    }
    let available = !stim_on && state.time_since_stim_s >= s.blank_after_stim_s;
    if !available {
        // the stimulator's EMG channel is blanked: no sample is generated (no noise draw)
        state.sum_square_uv2 = 0.0;
        state.window_elapsed_s = 0.0;
        state.window_count = 0;
        state.last_emg_uv = 0.0;
        return EmgOutput { raw_uv: 0.0, emg_uv: 0.0, new_sample: false, available: false };
    }
    // (only here: a blanked tick needs no activation)
    let u = unit_activation(activation);
    let raw = (s.amplitude_uv * u + s.baseline_uv) * state.gauss.next(&mut state.rng);
    state.sum_square_uv2 += raw * raw;
    state.window_count += 1;
    state.window_elapsed_s += dt_s;
    let mut new_sample = false;
    // complete the window when its duration is reached (half a sample of tolerance)
    if state.window_elapsed_s >= s.rms_window_s - 0.5 * dt_s {
        state.last_emg_uv = crate::math::sqrt(state.sum_square_uv2 / state.window_count as f64);
        state.sum_square_uv2 = 0.0;
        state.window_count = 0;
        state.window_elapsed_s = 0.0;
        new_sample = true;
    }
    EmgOutput { raw_uv: raw, emg_uv: state.last_emg_uv, new_sample, available: true }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_is_unbiased_and_grows_with_activation() {
        let p = EmgParams::default();
        let mut prev = 0.0;
        for u in [0.0, 0.05, 0.2, 0.6] {
            let mut st = EmgState::new(11);
            let (mut sum, mut n) = (0.0, 0);
            for _ in 0..40_000 {
                let o = step(&p, &mut st, u, false, 1e-3);
                if o.new_sample {
                    sum += o.emg_uv * o.emg_uv;
                    n += 1;
                }
            }
            assert_eq!(n, 400);
            let rms = crate::math::sqrt(sum / n as f64);
            let want = p.expected_rms_uv(u);
            assert!((rms - want).abs() / want < 0.02, "u {u}: {rms} vs {want}");
            assert!(rms > prev);
            prev = rms;
        }
    }

    #[test]
    fn blanked_for_three_seconds_after_stimulation() {
        let p = EmgParams::default();
        let mut st = EmgState::new(5);
        for _ in 0..500 {
            assert!(!step(&p, &mut st, 0.1, true, 1e-3).available);
        }
        let mut first = None;
        for k in 1..=4000 {
            let o = step(&p, &mut st, 0.1, false, 1e-3);
            if o.available && first.is_none() {
                first = Some(k);
            }
            if !o.available {
                assert_eq!(o.emg_uv, 0.0);
            }
        }
        let k = first.expect("becomes available");
        // 3 s at 1 kHz, within one sample of floating-point accumulation
        assert!((2999..=3001).contains(&k), "first available sample {k}");
    }
}
