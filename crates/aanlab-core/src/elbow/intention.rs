//! Intention Detection Module (E-Sec 2.2.1, E-Eq 2.1).
//!
//! During the Break phase the processed biceps EMG (sent by the stimulator only while it is not
//! stimulating) is averaged over a 2 s window — the first 2 s of valid EMG after each Break
//! entry (the subject is relaxed then; the window restarts at every Break); the two thresholds are
//!
//! ```text
//! Thr_60 = 1.2 · EMG_mean,   Thr_90 = 1.7 · EMG_mean                       (E-Eq 2.1)
//! ```
//!
//! Trigger rule (E-Sec 2.2.1): "once the EMG overcomes one of the two thresholds and the current
//! EMG sample value is lower than the previous one, i.e. the EMG shows a downward trend, the
//! subject's intention is mapped to the desired angle θ_ref". We arm on the first sample above
//! Thr_60 and fire on the first strictly lower sample that follows; the angle is chosen from the
//! previous sample — the peak of the rising contraction: ≥ Thr_90 → 90°, else 60°. Held (repeated)
//! samples are not "lower", so a slower EMG stream sampled at the control rate works unchanged.
use crate::error::{in_range, positive, ParamError};

/// Parameters of the intention detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentionParams {
    /// Length of the baseline window (s). Thesis: 2 s.
    pub window_s: f64,
    /// Factor of Thr_60 (E-Eq 2.1): 1.2.
    pub thr_low_factor: f64,
    /// Factor of Thr_90 (E-Eq 2.1): 1.7.
    pub thr_high_factor: f64,
    /// Angle requested by the low threshold (rad). Thesis: 60°.
    pub angle_low_rad: f64,
    /// Angle requested by the high threshold (rad). Thesis: 90°.
    pub angle_high_rad: f64,
}

impl Default for IntentionParams {
    /// The thesis' values (E-Eq 2.1, E-Sec 2.2.1).
    fn default() -> Self {
        Self {
            window_s: 2.0,
            thr_low_factor: 1.2,
            thr_high_factor: 1.7,
            angle_low_rad: 60f64.to_radians(),
            angle_high_rad: 90f64.to_radians(),
        }
    }
}

impl IntentionParams {
    /// Check every field; returns the validated copy.
    pub fn validated(self) -> Result<Self, ParamError> {
        positive("intention.window_s", self.window_s, "> 0 s")?;
        in_range("intention.thr_low_factor", self.thr_low_factor, 1.0, 100.0, "1 … 100")?;
        in_range("intention.thr_high_factor", self.thr_high_factor, self.thr_low_factor, 100.0, "thr_low_factor … 100")?;
        in_range("intention.angle_low_rad", self.angle_low_rad, 0.0, 2.6, "0 … 2.6 rad")?;
        in_range("intention.angle_high_rad", self.angle_high_rad, 0.0, 2.6, "0 … 2.6 rad")?;
        Ok(self)
    }
}

/// A detected intention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intention {
    /// Requested angle θ_ref (rad): `angle_low_rad` or `angle_high_rad`.
    pub angle_rad: f64,
    /// True if the high threshold (90°) was reached.
    pub high: bool,
    /// EMG peak that was mapped (the sample before the downward turn).
    pub peak: f64,
    /// EMG_mean of the baseline window.
    pub emg_mean: f64,
}

/// Detector state (Copy, allocation-free).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentionDetector {
    params: IntentionParams,
    acc: f64,
    acc_t_s: f64,
    n: u32,
    /// EMG_mean of the last completed baseline (NaN before).
    pub emg_mean: f64,
    /// Thr_60 (NaN until the baseline is complete).
    pub thr_low: f64,
    /// Thr_90 (NaN until the baseline is complete).
    pub thr_high: f64,
    above: bool,
    prev: f64,
    has_prev: bool,
}

impl IntentionDetector {
    /// New detector (no baseline yet).
    pub fn new(params: IntentionParams) -> Result<Self, ParamError> {
        let params = params.validated()?;
        Ok(Self {
            params,
            acc: 0.0,
            acc_t_s: 0.0,
            n: 0,
            emg_mean: f64::NAN,
            thr_low: f64::NAN,
            thr_high: f64::NAN,
            above: false,
            prev: 0.0,
            has_prev: false,
        })
    }

    /// Parameters.
    pub fn params(&self) -> &IntentionParams { &self.params }

    /// Forget the baseline and the trigger state (called on every Break entry).
    pub fn reset(&mut self) {
        *self = Self { params: self.params, ..Self::new(self.params).expect("validated") };
    }

    /// True once the baseline window is complete (thresholds defined).
    pub fn armed(&self) -> bool { self.thr_low.is_finite() }

    /// Thresholds for a given baseline mean (E-Eq 2.1): (Thr_60, Thr_90).
    pub fn thresholds(&self, emg_mean: f64) -> (f64, f64) {
        (self.params.thr_low_factor * emg_mean, self.params.thr_high_factor * emg_mean)
    }

    /// Feed one control tick. `emg` is the processed EMG, `valid` whether the stimulator currently
    /// delivers it (false while stimulating and ~3 s after). Invalid or non-finite samples reset
    /// the trigger state (not the baseline). Returns the intention on the tick it fires.
    #[inline]
    pub fn step(&mut self, emg: f64, valid: bool, dt_s: f64) -> Option<Intention> {
        if !valid || !emg.is_finite() {
            self.above = false;
            self.has_prev = false;
            return None;
        }
        if !self.armed() {
            self.acc += emg;
            self.n += 1;
            self.acc_t_s += dt_s;
            if self.acc_t_s >= self.params.window_s - 0.5 * dt_s {
                let m = self.acc / self.n as f64;
                self.emg_mean = m;
                let (lo, hi) = self.thresholds(m);
                self.thr_low = lo;
                self.thr_high = hi;
            }
            self.prev = emg;
            self.has_prev = true;
            return None;
        }
        let mut out = None;
        if self.above && self.has_prev && emg < self.prev {
            let peak = self.prev;
            let high = peak >= self.thr_high;
            out = Some(Intention {
                angle_rad: if high { self.params.angle_high_rad } else { self.params.angle_low_rad },
                high,
                peak,
                emg_mean: self.emg_mean,
            });
            self.above = false;
        } else if emg > self.thr_low {
            self.above = true;
        }
        self.prev = emg;
        self.has_prev = true;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(det: &mut IntentionDetector, xs: &[f64]) -> Option<(usize, Intention)> {
        for (i, &x) in xs.iter().enumerate() {
            if let Some(it) = det.step(x, true, 0.01) {
                return Some((i, it));
            }
        }
        None
    }

    #[test]
    fn thresholds_and_mapping() {
        let p = IntentionParams { window_s: 0.1, ..Default::default() };
        // baseline 10 → Thr60 = 12, Thr90 = 17
        let mut d = IntentionDetector::new(p).unwrap();
        let mut xs = [10.0; 10].to_vec();
        xs.extend_from_slice(&[11.0, 13.0, 14.0, 13.5, 12.0]);
        let (i, it) = run(&mut d, &xs).unwrap();
        assert!((d.thr_low - 12.0).abs() < 1e-12 && (d.thr_high - 17.0).abs() < 1e-12);
        assert_eq!(i, 13); // the first sample lower than the previous after crossing
        assert!(!it.high && (it.angle_rad - 60f64.to_radians()).abs() < 1e-12);
        assert_eq!(it.peak, 14.0);

        let mut d = IntentionDetector::new(p).unwrap();
        let mut xs = [10.0; 10].to_vec();
        xs.extend_from_slice(&[12.5, 15.0, 18.0, 18.0, 17.9]);
        let (i, it) = run(&mut d, &xs).unwrap();
        assert_eq!(i, 14);
        assert!(it.high && (it.angle_rad - 90f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn no_trigger_below_threshold_or_while_rising() {
        let p = IntentionParams { window_s: 0.1, ..Default::default() };
        let mut d = IntentionDetector::new(p).unwrap();
        let mut xs = [10.0; 10].to_vec();
        xs.extend_from_slice(&[11.9, 11.0, 11.8, 11.2, 13.0, 15.0, 20.0]);
        assert!(run(&mut d, &xs).is_none());
    }
}
