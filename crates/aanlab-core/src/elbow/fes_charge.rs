//! FES charge module (E-Sec 2.2.3): the calibrated pulse-width → torque curve, its inverse with
//! the fatigue offset, and the automatic calibration sweep (E-Sec 2.2.5).
//!
//! ```text
//! τ^FES(PW)      = a / (c + exp(−b·PW))                                   (E-Eq 2.6)
//! PW(τ)          = −ln(a/τ − c) / b                                       (E-Eq 2.7)
//! PW(τ)          = −ln(a/τ − c) / b + PW_offset · τ / τ_max^FES           (E-Eq 2.8)
//! PW_offset     += DeltaPW · τ_max^FES / τ_ref^FES                        (E-Eq 2.14)
//! ```
//!
//! Pulse widths are in µs (the thesis' unit; names end in `_us`), torques in N·m, `b` in 1/µs,
//! `a` in N·m, `c` dimensionless. τ_max^FES is the torque of E-Eq 2.6 at the maximum pulse width
//! (500 µs, the stimulator limit of the thesis). Every commanded PW is clamped to [0, 500] µs.
//!
//! The calibration sweep ([`CalibrationSweep`]) is the device side of E-Sec 2.2.5: with the
//! exosuit off it outputs the PW schedule 20, 40, …, 500 µs (one stimulation train per level,
//! each started from rest) and collects, per level, the elbow torque estimated by the Dynamic Arm
//! Module (E-Eq 2.2) from the arm kinematics; [`fit_fes_curve`] fits a, b, c of E-Eq 2.6 to them
//! (the reference fit is SciPy `curve_fit` in `aanlab.elbow.calibration`).
// `!(x > 0.0)` is deliberately true for NaN: non-finite inputs take the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use crate::elbow::arm::{ArmSegment, ElbowAngle};
use crate::error::{in_range, positive, ParamError};

/// Hard upper bound of every pulse width this crate commands (µs): the thesis' maximum PW
/// ("the FES-induced torque at the maximum PW (500 µs)", E-Sec 2.2.3).
pub const PW_LIMIT_US: f64 = 500.0;

/// Clamp a pulse width to [0, [`PW_LIMIT_US`]] µs; non-finite → 0 (stimulation off).
#[inline]
pub fn clamp_pw_us(pw_us: f64) -> f64 {
    if pw_us.is_finite() { pw_us.clamp(0.0, PW_LIMIT_US) } else { 0.0 }
}

/// The subject-specific PW–torque curve of E-Eq 2.6 with its inverse (E-Eq 2.7/2.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FesCurve {
    a_nm: f64,
    b_per_us: f64,
    c: f64,
    pw_max_us: f64,
    tau_max_nm: f64,
}

impl Default for FesCurve {
    /// Chosen placeholder until a calibration has been run: a = 0.03 N·m, b = 0.023 /µs,
    /// c = 0.01, i.e. a saturation torque a/c = 3 N·m, half of it at PW = ln(1/c)/b ≈ 200 µs
    /// and τ(0) = a/(c+1) ≈ 1 % of saturation — the shape of E-Fig 2.5a.
    fn default() -> Self {
        Self::new(0.03, 0.023, 0.01, PW_LIMIT_US).expect("valid defaults")
    }
}

impl FesCurve {
    /// Build from the fitted coefficients (E-Eq 2.6) and the maximum PW (µs, in (0, 500]).
    ///
    /// `a > 0` N·m, `b > 0` 1/µs, `c > 0` (c = 0 has no saturation).
    pub fn new(a_nm: f64, b_per_us: f64, c: f64, pw_max_us: f64) -> Result<Self, ParamError> {
        positive("fes_curve.a_nm", a_nm, "> 0 N·m")?;
        positive("fes_curve.b_per_us", b_per_us, "> 0 1/µs")?;
        positive("fes_curve.c", c, "> 0")?;
        in_range("fes_curve.pw_max_us", pw_max_us, 1e-9, PW_LIMIT_US, "0 < pw_max ≤ 500 µs")?;
        let tau_max_nm = a_nm / (c + crate::math::exp(-b_per_us * pw_max_us));
        Ok(Self { a_nm, b_per_us, c, pw_max_us, tau_max_nm })
    }

    /// Coefficient a (N·m).
    pub fn a_nm(&self) -> f64 { self.a_nm }
    /// Coefficient b (1/µs).
    pub fn b_per_us(&self) -> f64 { self.b_per_us }
    /// Coefficient c (dimensionless).
    pub fn c(&self) -> f64 { self.c }
    /// Maximum pulse width (µs) of the curve (500 in the thesis).
    pub fn pw_max_us(&self) -> f64 { self.pw_max_us }
    /// τ_max^FES (N·m): E-Eq 2.6 at `pw_max_us`.
    pub fn tau_max_nm(&self) -> f64 { self.tau_max_nm }

    /// E-Eq 2.6: FES torque (N·m) elicited by a pulse width (µs).
    #[inline]
    pub fn torque_nm(&self, pw_us: f64) -> f64 {
        self.a_nm / (self.c + crate::math::exp(-self.b_per_us * pw_us))
    }

    /// E-Eq 2.7, unclamped: the PW (µs) of a torque (N·m). Defined for
    /// a/(c+1) < τ < a/c; outside it returns −∞ (τ ≤ a/(c+1) side, incl. τ ≤ 0) or +∞ (τ ≥ a/c).
    #[inline]
    pub fn inverse_pw_us(&self, tau_nm: f64) -> f64 {
        if !(tau_nm > 0.0) {
            return f64::NEG_INFINITY;
        }
        let arg = self.a_nm / tau_nm - self.c;
        if arg <= 0.0 {
            return f64::INFINITY;
        }
        -crate::math::log(arg) / self.b_per_us
    }

    /// E-Eq 2.8 with the clamp: the PW (µs, in [0, pw_max]) commanded for a reference FES torque
    /// τ_ref^FES (N·m) given the fatigue offset PW_offset (µs). τ ≤ 0 or non-finite → 0 µs.
    #[inline]
    pub fn pw_for_torque_us(&self, tau_ref_fes_nm: f64, pw_offset_us: f64) -> f64 {
        if !(tau_ref_fes_nm > 0.0) {
            return 0.0; // τ ≤ 0 or NaN
        }
        // E-Eq 2.7 as in `inverse_pw_us` (τ > 0 known). τ = +∞ gives a/τ = 0, arg = −c < 0: the
        // rare saturated branch is the one place that has to tell it apart (→ 0 µs)
        let arg = self.a_nm / tau_ref_fes_nm - self.c;
        let base = if arg <= 0.0 {
            if tau_ref_fes_nm == f64::INFINITY {
                return 0.0;
            }
            f64::INFINITY
        } else {
            -crate::math::log(arg) / self.b_per_us
        };
        let off = if pw_offset_us.is_finite() { pw_offset_us } else { 0.0 };
        let pw = base + off * tau_ref_fes_nm / self.tau_max_nm;
        // `pw.clamp(0.0, pw_max)` without its assert (0 < pw_max is validated)
        if !(pw >= 0.0) {
            0.0 // negative or NaN
        } else if pw > self.pw_max_us {
            self.pw_max_us
        } else {
            pw
        }
    }

    /// E-Eq 2.14: the PW offset at τ_max^FES (µs) that a PW increase `delta_pw_us` observed at
    /// τ_ref^FES maps to. Returns 0 when τ_ref^FES ≤ 0.
    #[inline]
    pub fn pw_offset_from_delta_us(&self, delta_pw_us: f64, tau_ref_fes_nm: f64) -> f64 {
        if !(tau_ref_fes_nm > 0.0) || !delta_pw_us.is_finite() {
            return 0.0;
        }
        delta_pw_us * self.tau_max_nm / tau_ref_fes_nm
    }
}

/// Maximum number of PW levels a sweep can hold (20…500 µs in 20 µs steps needs 25).
pub const MAX_CAL_LEVELS: usize = 64;

/// Parameters of the automatic calibration sweep (E-Sec 2.2.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationParams {
    /// Control period (s). Default 0.001 (1 kHz, chosen: the loop rate of the whole core).
    pub dt_s: f64,
    /// First PW level (µs). Thesis: 20.
    pub pw_start_us: f64,
    /// PW increment (µs). Thesis: 20.
    pub pw_step_us: f64,
    /// Last PW level (µs), ≤ 500. Thesis: 500.
    pub pw_end_us: f64,
    /// Stimulation train duration per level (s). Chosen 2 s: 25 levels × (2 + 3) s ≈ 2 min,
    /// the thesis' "around two minutes".
    pub stim_s: f64,
    /// Rest before each train (s), stimulation off, arm back to rest. Chosen 3 s.
    pub rest_s: f64,
    /// Window at the end of each train over which the steady-state torque is averaged (s).
    /// Chosen 0.5 s.
    pub settle_window_s: f64,
    /// The arm of the Dynamic Arm Module (E-Eq 2.2) that turns the kinematics into torque (the
    /// session takes the subject's).
    pub arm: ArmSegment,
}

impl Default for CalibrationParams {
    /// Thesis schedule (20…500 µs, 20 µs steps) at the 1-kHz control rate; the default arm.
    fn default() -> Self {
        Self {
            dt_s: 0.001,
            pw_start_us: 20.0,
            pw_step_us: 20.0,
            pw_end_us: 500.0,
            stim_s: 2.0,
            rest_s: 3.0,
            settle_window_s: 0.5,
            arm: ArmSegment::default(),
        }
    }
}

impl CalibrationParams {
    /// Check every field; returns the validated copy.
    pub fn validated(self) -> Result<Self, ParamError> {
        in_range("calibration.dt_s", self.dt_s, 1e-6, 0.1, "1e-6 … 0.1 s")?;
        in_range("calibration.pw_start_us", self.pw_start_us, 0.0, PW_LIMIT_US, "0 … 500 µs")?;
        positive("calibration.pw_step_us", self.pw_step_us, "> 0 µs")?;
        in_range("calibration.pw_end_us", self.pw_end_us, self.pw_start_us, PW_LIMIT_US, "pw_start … 500 µs")?;
        let n = self.n_levels_f();
        if n > MAX_CAL_LEVELS as f64 {
            return Err(ParamError { field: "calibration.pw_step_us", value: self.pw_step_us, allowed: "a step giving ≤ 64 levels" });
        }
        positive("calibration.stim_s", self.stim_s, "> 0 s")?;
        crate::error::non_negative("calibration.rest_s", self.rest_s, ">= 0 s")?;
        in_range("calibration.settle_window_s", self.settle_window_s, self.dt_s, self.stim_s, "dt … stim_s")?;
        self.arm.validate(["calibration.arm_mass_kg", "calibration.arm_lc_m", "calibration.arm_inertia_kgm2", "calibration.g_m_s2"])?;
        Ok(self)
    }

    fn n_levels_f(&self) -> f64 {
        crate::math::floor((self.pw_end_us - self.pw_start_us) / self.pw_step_us + 1e-9) + 1.0
    }

    /// Number of PW levels of the schedule (25 for the thesis).
    pub fn n_levels(&self) -> usize {
        self.n_levels_f() as usize
    }

    /// PW (µs) of level `i`.
    pub fn level_pw_us(&self, i: usize) -> f64 {
        self.pw_start_us + self.pw_step_us * i as f64
    }
}

/// One calibration level's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CalLevel {
    /// Pulse width of the train (µs).
    pub pw_us: f64,
    /// Steady-state torque (N·m): mean of the Dynamic Arm Module torque m·g·l_c·sin θ (E-Eq 2.2,
    /// θ̈ ≈ 0) over the last `settle_window_s` of the train.
    pub torque_steady_nm: f64,
    /// Maximum of the Dynamic Arm Module torque I·θ̈ + m·g·l_c·sin θ (E-Eq 2.2) over the train —
    /// the thesis' "maximum torques elicited by train of stimulations" (E-Fig 2.5a caption).
    pub torque_max_nm: f64,
    /// Mean elbow angle over the settle window (rad).
    pub theta_steady_rad: f64,
    /// Number of samples that went into the steady-state mean (0 → level invalid: a non-finite input).
    pub n_samples: u32,
}

/// Phase of the calibration sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalPhase {
    /// Stimulation off, arm returns to rest.
    Rest,
    /// Stimulation train at the current level's PW.
    Stim,
    /// All levels done.
    Done,
}

/// The automatic calibration sweep: a small state machine that outputs the PW schedule
/// (exosuit off) and collects the torque per level. Allocation-free; `step` at the control rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationSweep {
    params: CalibrationParams,
    /// Current phase.
    pub phase: CalPhase,
    /// Index of the current level.
    pub level: usize,
    /// Time in the current phase (s).
    pub t_phase_s: f64,
    /// Total time since start (s).
    pub t_s: f64,
    levels: [CalLevel; MAX_CAL_LEVELS],
    acc_tau: f64,
    acc_theta: f64,
    acc_n: u32,
    max_tau: f64,
    prev_theta_dot: f64,
    has_prev: bool,
}

impl CalibrationSweep {
    /// New sweep (starts with a rest period before the first level).
    pub fn new(params: CalibrationParams) -> Result<Self, ParamError> {
        let params = params.validated()?;
        Ok(Self {
            params,
            phase: CalPhase::Rest,
            level: 0,
            t_phase_s: 0.0,
            t_s: 0.0,
            levels: [CalLevel::default(); MAX_CAL_LEVELS],
            acc_tau: 0.0,
            acc_theta: 0.0,
            acc_n: 0,
            max_tau: f64::NEG_INFINITY,
            prev_theta_dot: 0.0,
            has_prev: false,
        })
    }

    /// The validated parameters.
    pub fn params(&self) -> &CalibrationParams { &self.params }

    /// Total duration of the sweep (s).
    pub fn duration_s(&self) -> f64 {
        self.params.n_levels() as f64 * (self.params.rest_s + self.params.stim_s)
    }

    /// True when every level has been collected.
    pub fn done(&self) -> bool { self.phase == CalPhase::Done }

    /// Collected levels (only the first `n_levels()` entries are meaningful; valid once `done()`).
    pub fn levels(&self) -> &[CalLevel] {
        &self.levels[..self.params.n_levels()]
    }

    /// One control tick. Inputs: measured elbow angle θ (rad) and angular velocity θ̇ (rad/s).
    /// Output: the PW (µs) to stimulate with during the next tick (0 at rest and when done).
    /// The exosuit must be off (motor disabled) for the whole sweep (E-Sec 2.2.5).
    #[inline]
    pub fn step(&mut self, theta_rad: f64, theta_dot_rad_s: f64) -> f64 {
        let p = &self.params;
        let dt = p.dt_s;
        let theta_ddot = if self.has_prev && theta_dot_rad_s.is_finite() {
            (theta_dot_rad_s - self.prev_theta_dot) / dt
        } else {
            0.0
        };
        if theta_dot_rad_s.is_finite() {
            self.prev_theta_dot = theta_dot_rad_s;
            self.has_prev = true;
        }
        self.t_s += dt;
        self.t_phase_s += dt;
        match self.phase {
            CalPhase::Done => return 0.0,
            CalPhase::Rest => {
                if self.t_phase_s >= p.rest_s - 0.5 * dt {
                    self.phase = CalPhase::Stim;
                    self.t_phase_s = 0.0;
                    self.acc_tau = 0.0;
                    self.acc_theta = 0.0;
                    self.acc_n = 0;
                    self.max_tau = f64::NEG_INFINITY;
                } else {
                    return 0.0;
                }
            }
            CalPhase::Stim => {
                if theta_rad.is_finite() {
                    // Dynamic Arm Module (E-Eq 2.2): its gravity term and the full torque
                    let angle = ElbowAngle::new(theta_rad);
                    let grav = p.arm.gravity_torque_nm(&angle);
                    let dyn_tau = p.arm.inverse_dynamics_nm(&angle, theta_ddot);
                    if dyn_tau > self.max_tau {
                        self.max_tau = dyn_tau;
                    }
                    if self.t_phase_s > p.stim_s - p.settle_window_s {
                        self.acc_tau += grav;
                        self.acc_theta += theta_rad;
                        self.acc_n += 1;
                    }
                }
                if self.t_phase_s >= p.stim_s - 0.5 * dt {
                    let n = self.acc_n;
                    let nf = if n > 0 { n as f64 } else { 1.0 };
                    self.levels[self.level] = CalLevel {
                        pw_us: p.level_pw_us(self.level),
                        torque_steady_nm: if n > 0 { self.acc_tau / nf } else { f64::NAN },
                        torque_max_nm: if self.max_tau.is_finite() { self.max_tau } else { f64::NAN },
                        theta_steady_rad: if n > 0 { self.acc_theta / nf } else { f64::NAN },
                        n_samples: n,
                    };
                    self.level += 1;
                    self.t_phase_s = 0.0;
                    if self.level >= p.n_levels() {
                        self.phase = CalPhase::Done;
                    } else {
                        self.phase = CalPhase::Rest;
                    }
                    return 0.0;
                }
            }
        }
        clamp_pw_us(p.level_pw_us(self.level))
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_forward_is_identity() {
        let c = FesCurve::new(0.05, 0.02, 0.015, 500.0).unwrap();
        for i in 1..50 {
            let pw = 10.0 * i as f64;
            let tau = c.torque_nm(pw);
            assert!((c.inverse_pw_us(tau) - pw).abs() < 1e-8, "pw {pw}");
            assert!((c.pw_for_torque_us(tau, 0.0) - pw).abs() < 1e-8);
        }
    }

    #[test]
    fn pw_is_clamped() {
        let c = FesCurve::default();
        assert_eq!(c.pw_for_torque_us(-1.0, 0.0), 0.0);
        assert_eq!(c.pw_for_torque_us(f64::NAN, 0.0), 0.0);
        assert_eq!(c.pw_for_torque_us(100.0, 0.0), 500.0); // beyond a/c
        assert_eq!(c.pw_for_torque_us(c.tau_max_nm() * 0.999, 400.0), 500.0);
        // below the curve at PW = 0: E-Eq 2.7 negative → 0
        assert_eq!(c.pw_for_torque_us(0.5 * c.torque_nm(0.0), 0.0), 0.0);
    }

    #[test]
    fn offset_is_linear_in_torque() {
        // E-Eq 2.8: the added PW is PW_offset·τ/τ_max; E-Eq 2.14 inverts it.
        let c = FesCurve::new(0.05, 0.02, 0.015, 500.0).unwrap();
        let tau = c.torque_nm(200.0);
        let off = 60.0;
        let pw = c.pw_for_torque_us(tau, off);
        let delta = pw - 200.0;
        assert!((delta - off * tau / c.tau_max_nm()).abs() < 1e-9);
        assert!((c.pw_offset_from_delta_us(delta, tau) - off).abs() < 1e-9);
    }

    #[test]
    fn rejects_bad_coefficients() {
        assert_eq!(FesCurve::new(-1.0, 0.02, 0.01, 500.0).unwrap_err().field, "fes_curve.a_nm");
        assert_eq!(FesCurve::new(1.0, 0.02, 0.01, 600.0).unwrap_err().field, "fes_curve.pw_max_us");
    }

    #[test]
    fn sweep_schedule_and_collection() {
        let p = CalibrationParams { rest_s: 0.1, stim_s: 0.2, settle_window_s: 0.1, ..Default::default() };
        let mut s = CalibrationSweep::new(p).unwrap();
        assert_eq!(p.n_levels(), 25);
        let truth = FesCurve::default();
        let mgl = p.arm.mass_kg * p.arm.gravity_m_per_s2 * p.arm.lc_m;
        let mut seen = [false; 25];
        let mut pw_prev = 0.0;
        let mut n = 0usize;
        while !s.done() {
            // quasi-static "plant": the arm sits where gravity balances the curve's torque
            let tau = truth.torque_nm(pw_prev).min(0.99 * mgl);
            let theta = if pw_prev > 0.0 { crate::math::asin(tau / mgl) } else { 0.0 };
            let pw = s.step(theta, 0.0);
            assert!((0.0..=500.0).contains(&pw));
            if pw > 0.0 {
                let lvl = ((pw - 20.0) / 20.0).round() as usize;
                assert!((pw - (20.0 + 20.0 * lvl as f64)).abs() < 1e-9);
                seen[lvl] = true;
            }
            pw_prev = pw;
            n += 1;
            assert!(n < 100_000);
        }
        assert!(seen.iter().all(|&x| x));
        assert!((s.t_s - s.duration_s()).abs() < 0.01);
        for l in s.levels() {
            let expect = truth.torque_nm(l.pw_us).min(0.99 * mgl);
            assert!((l.torque_steady_nm - expect).abs() < 1e-9, "{l:?}");
            assert!(l.n_samples > 0);
        }
    }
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

}
