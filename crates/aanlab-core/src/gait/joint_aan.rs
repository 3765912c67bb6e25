//! Joint-space assist-as-needed law (L-Eq 4–6; Maggioni et al. 2015).
//!
//! The gait cycle is split into [`JOINT_WINDOWS`] = 30 equal windows. For each window w and
//! step s the normalised hip/knee stiffness and damping follow
//!
//! ```text
//! K_{s+1,w} = γ1 K_{s,w} + g1 f1[e_s]_w        (L-Eq 5)
//! B_{s+1,w} = γ2 B_{s,w} + g2 f2[ė_s]_w        (L-Eq 6)
//! ```
//!
//! with `P ∈ [p_min, 1]`. The error weighting is a hyperbolic tangent of the error *outside*
//! the per-window joint deadband (the paper: "a hyperbolic tangent function of the kinematic
//! error … which allowed physiological deviations"): during the cycle we accumulate, per
//! window and joint, the mean excess `ē = mean_t max(|e(t)| − d_w, 0)` and at the cycle end
//! `f = tanh(ē / e_scale)`. The paper gives no numbers for γ1, g1, γ2, g2, e_scale; see
//! [`JointAanParams::default`] for ours (all "chosen").
use crate::error::{in_range, positive, ParamError};
use crate::math::Vec2;

/// Number of windows per gait cycle (L-Eq 5–6: "The gait cycle was divided in 30 windows").
pub const JOINT_WINDOWS: usize = 30;

/// Window index of a gait phase in [0, 1) (phase ≥ 1 maps to the last window).
#[inline]
pub fn joint_window(phase: f64) -> usize {
    // trunc(30 φ) clamped to 0..=29, NaN → 0
    crate::gait::window_index(phase * JOINT_WINDOWS as f64, JOINT_WINDOWS as u32 - 1)
}

/// Parameters of the joint AAN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAanParams {
    /// Forgetting factor γ1 of the stiffness (L-Eq 5), 0 < γ < 1.
    pub gamma_k: f64,
    /// Gain g1 of the stiffness (L-Eq 5), > 0.
    pub g_k: f64,
    /// Forgetting factor γ2 of the damping (L-Eq 6).
    pub gamma_b: f64,
    /// Gain g2 of the damping (L-Eq 6).
    pub g_b: f64,
    /// Lower bound of the normalised parameters (0 ≤ p_min < 1).
    pub p_min: f64,
    /// Initial normalised K and B (the paper starts adaptive runs at full impedance: 1).
    pub p_init: f64,
    /// Angle excess (rad) at which f1 = tanh(1) ≈ 0.76, per joint [hip, knee].
    pub error_scale_rad: Vec2,
    /// Velocity excess (rad/s) at which f2 = tanh(1), per joint.
    pub velocity_error_scale_rad_s: Vec2,
    /// Per-window half-width of the angle deadband (rad), [hip, knee] (e.g. a multiple of the SD of the normative data).
    pub deadband_rad: [Vec2; JOINT_WINDOWS],
    /// Per-window half-width of the angular-velocity deadband (rad/s).
    pub deadband_rad_s: [Vec2; JOINT_WINDOWS],
    /// Maximum joint stiffness [hip, knee] (N·m/rad) that P = 1 maps to.
    pub k_max_nm_per_rad: Vec2,
    /// Maximum joint damping [hip, knee] (N·m·s/rad) that P = 1 maps to.
    pub b_max_nms_per_rad: Vec2,
}

impl Default for JointAanParams {
    /// Chosen defaults (the paper gives no numbers; L-Sec "Joint AAN": the gains were "defined in
    /// order to have the impedance decrease slowly in the presence of physiological deviations and
    /// to react fast enough in case of large errors", Maggioni et al. 2015):
    /// - γ1 = γ2 = 0.9: without error P decays 10 % per step — the same rate as the hybrid law's
    ///   γ = 0.9 (L-Eq 13), so the two are comparable;
    /// - g1 = g2 = 0.3 with P clamped to [p_min, 1] (L-Eq 4: P ∈ [0, 1]): a large error raises P
    ///   by up to 0.3 in one step and any sustained weighted error f ≥ (1 − γ)/g = 1/3 holds P at
    ///   full impedance (fixed point min(1, g f/(1 − γ))). With g = 1 − γ = 0.1 a passive SCI leg
    ///   loses a quarter of its guidance before its errors grow large enough to act, and its
    ///   terminal-swing overshoot trips the supervisor's 0.15 m ankle limit within 7 steps;
    /// - e_scale = 1° for angles (f = tanh(1) ≈ 0.76 one degree beyond the deadband, ≈ 0.96 at two)
    ///   and 30°/s for velocities beyond the deadband;
    /// - deadbands 5° / 30°/s in every window until the caller supplies per-window values
    ///   (the gait session: a multiple of the reference SD, see
    ///   [`crate::gait::session::DEFAULT_JOINT_DEADBAND_SD`]);
    /// - k_max = 1000 N·m/rad and b_max = 30 N·m·s/rad for hip and knee: Lokomat-class
    ///   orders of magnitude (chosen, not taken from a datasheet).
    fn default() -> Self {
        let d = 5f64.to_radians();
        let dv = 30f64.to_radians();
        let es = 1f64.to_radians();
        Self {
            gamma_k: 0.9,
            g_k: 0.3,
            gamma_b: 0.9,
            g_b: 0.3,
            p_min: 0.0,
            p_init: 1.0,
            error_scale_rad: Vec2::new(es, es),
            velocity_error_scale_rad_s: Vec2::new(dv, dv),
            deadband_rad: [Vec2::new(d, d); JOINT_WINDOWS],
            deadband_rad_s: [Vec2::new(dv, dv); JOINT_WINDOWS],
            k_max_nm_per_rad: Vec2::new(1000.0, 1000.0),
            b_max_nms_per_rad: Vec2::new(30.0, 30.0),
        }
    }
}

impl JointAanParams {
    /// Check every field; returns the validated copy.
    pub fn validated(self) -> Result<Self, ParamError> {
        let open01 = "0 < γ < 1";
        for (f, v) in [("joint_aan.gamma_k", self.gamma_k), ("joint_aan.gamma_b", self.gamma_b)] {
            if !(v > 0.0 && v < 1.0) {
                return Err(ParamError { field: f, value: v, allowed: open01 });
            }
        }
        positive("joint_aan.g_k", self.g_k, "> 0")?;
        positive("joint_aan.g_b", self.g_b, "> 0")?;
        in_range("joint_aan.p_min", self.p_min, 0.0, 0.999, "0 ≤ p_min < 1")?;
        in_range("joint_aan.p_init", self.p_init, self.p_min, 1.0, "p_min ≤ p_init ≤ 1")?;
        for k in 0..2 {
            positive("joint_aan.error_scale_rad", self.error_scale_rad[k], "> 0 rad")?;
            positive("joint_aan.velocity_error_scale_rad_s", self.velocity_error_scale_rad_s[k], "> 0 rad/s")?;
            crate::error::non_negative("joint_aan.k_max_nm_per_rad", self.k_max_nm_per_rad[k], ">= 0 N·m/rad")?;
            crate::error::non_negative("joint_aan.b_max_nms_per_rad", self.b_max_nms_per_rad[k], ">= 0 N·m·s/rad")?;
            for w in 0..JOINT_WINDOWS {
                crate::error::non_negative("joint_aan.deadband_rad", self.deadband_rad[w][k], ">= 0 rad")?;
                crate::error::non_negative("joint_aan.deadband_rad_s", self.deadband_rad_s[w][k], ">= 0 rad/s")?;
            }
        }
        Ok(self)
    }
}

/// Adaptation state: normalised gains per window plus the running accumulators of the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAanState {
    /// Normalised stiffness [hip, knee] per window, in [p_min, 1].
    pub k: [Vec2; JOINT_WINDOWS],
    /// Normalised damping [hip, knee] per window.
    pub b: [Vec2; JOINT_WINDOWS],
    /// f1 of the last update per window (for records/plots).
    pub last_f_k: [Vec2; JOINT_WINDOWS],
    /// f2 of the last update per window.
    pub last_f_b: [Vec2; JOINT_WINDOWS],
    /// Number of updates done (gait steps adapted).
    pub step: u32,
    acc_e: [Vec2; JOINT_WINDOWS],
    acc_ed: [Vec2; JOINT_WINDOWS],
    n: [u32; JOINT_WINDOWS],
}

/// The joint AAN: params + state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAan {
    /// Validated parameters.
    pub params: JointAanParams,
    /// Adaptation state.
    pub state: JointAanState,
}

impl JointAan {
    /// New law with all windows at `p_init`.
    pub fn new(params: JointAanParams) -> Result<Self, ParamError> {
        let params = params.validated()?;
        let p = Vec2::new(params.p_init, params.p_init);
        Ok(Self {
            params,
            state: JointAanState {
                k: [p; JOINT_WINDOWS],
                b: [p; JOINT_WINDOWS],
                last_f_k: [Vec2::zeros(); JOINT_WINDOWS],
                last_f_b: [Vec2::zeros(); JOINT_WINDOWS],
                step: 0,
                acc_e: [Vec2::zeros(); JOINT_WINDOWS],
                acc_ed: [Vec2::zeros(); JOINT_WINDOWS],
                n: [0; JOINT_WINDOWS],
            },
        })
    }

    /// Add one sample of the angle error `e = q_ref − q` and velocity error in window `w`.
    /// Non-finite samples are skipped.
    #[inline]
    pub fn accumulate(&mut self, w: usize, e: &Vec2, ed: &Vec2) {
        // one finiteness test for the four values: 0·v is 0 for finite v, NaN for ±∞ or NaN
        if w >= JOINT_WINDOWS || (e * 0.0 + ed * 0.0).sum() != 0.0 {
            return;
        }
        let db = &self.params.deadband_rad[w];
        let dbv = &self.params.deadband_rad_s[w];
        let s = &mut self.state;
        s.acc_e[w] += Vec2::new((e.x.abs() - db.x).max(0.0), (e.y.abs() - db.y).max(0.0));
        s.acc_ed[w] += Vec2::new((ed.x.abs() - dbv.x).max(0.0), (ed.y.abs() - dbv.y).max(0.0));
        s.n[w] += 1;
    }

    /// Weighting f = tanh(excess / scale), per joint.
    #[inline]
    pub fn weight(excess: &Vec2, scale: &Vec2) -> Vec2 {
        Vec2::new(crate::math::tanh(excess.x.max(0.0) / scale.x), crate::math::tanh(excess.y.max(0.0) / scale.y))
    }

    /// Apply L-Eq 5–6 to one window given the weighted errors f1, f2 ∈ [0, 1].
    pub fn update_window(&mut self, w: usize, f_k: &Vec2, f_b: &Vec2) {
        let p = &self.params;
        let s = &mut self.state;
        for j in 0..2 {
            s.k[w][j] = (p.gamma_k * s.k[w][j] + p.g_k * f_k[j].clamp(0.0, 1.0)).clamp(p.p_min, 1.0);
            s.b[w][j] = (p.gamma_b * s.b[w][j] + p.g_b * f_b[j].clamp(0.0, 1.0)).clamp(p.p_min, 1.0);
        }
        s.last_f_k[w] = *f_k;
        s.last_f_b[w] = *f_b;
    }

    /// Cycle-end update of every window from the accumulated errors; windows without samples
    /// keep their gains. Clears the accumulators.
    pub fn end_cycle(&mut self) {
        for w in 0..JOINT_WINDOWS {
            let n = self.state.n[w];
            if n > 0 {
                let fk = Self::weight(&(self.state.acc_e[w] / n as f64), &self.params.error_scale_rad);
                let fb = Self::weight(&(self.state.acc_ed[w] / n as f64), &self.params.velocity_error_scale_rad_s);
                self.update_window(w, &fk, &fb);
            }
            self.state.acc_e[w] = Vec2::zeros();
            self.state.acc_ed[w] = Vec2::zeros();
            self.state.n[w] = 0;
        }
        self.state.step += 1;
    }

    /// Physical stiffness [hip, knee] (N·m/rad) of window `w`.
    #[inline]
    pub fn k_q(&self, w: usize) -> Vec2 {
        self.state.k[w].component_mul(&self.params.k_max_nm_per_rad)
    }

    /// Physical damping [hip, knee] (N·m·s/rad) of window `w`.
    #[inline]
    pub fn b_q(&self, w: usize) -> Vec2 {
        self.state.b[w].component_mul(&self.params.b_max_nms_per_rad)
    }

    /// Plain-data snapshot of the adaptation (to save and resume a patient's sessions).
    pub fn snapshot(&self) -> JointAanSnapshot {
        JointAanSnapshot { step: self.state.step, k: self.state.k, b: self.state.b }
    }

    /// Resume from a snapshot; values are clamped into [p_min, 1]; non-finite → error.
    pub fn restore(&mut self, s: &JointAanSnapshot) -> Result<(), ParamError> {
        for w in 0..JOINT_WINDOWS {
            for j in 0..2 {
                for (f, v) in [("joint_aan.snapshot.k", s.k[w][j]), ("joint_aan.snapshot.b", s.b[w][j])] {
                    if !v.is_finite() {
                        return Err(ParamError { field: f, value: v, allowed: "finite values in [0, 1]" });
                    }
                }
            }
        }
        let lo = self.params.p_min;
        for w in 0..JOINT_WINDOWS {
            self.state.k[w] = s.k[w].map(|v| v.clamp(lo, 1.0));
            self.state.b[w] = s.b[w].map(|v| v.clamp(lo, 1.0));
            self.state.acc_e[w] = Vec2::zeros();
            self.state.acc_ed[w] = Vec2::zeros();
            self.state.n[w] = 0;
        }
        self.state.step = s.step;
        Ok(())
    }
}

/// Saved adaptation of the joint AAN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAanSnapshot {
    /// Updates done so far.
    pub step: u32,
    /// Normalised stiffness per window [hip, knee].
    pub k: [Vec2; JOINT_WINDOWS],
    /// Normalised damping per window [hip, knee].
    pub b: [Vec2; JOINT_WINDOWS],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_decay_and_fixed_point() {
        let mut a = JointAan::new(JointAanParams::default()).unwrap();
        // no error: P_s = γ^s
        for _ in 0..10 {
            for w in 0..JOINT_WINDOWS {
                a.accumulate(w, &Vec2::new(0.01, -0.02), &Vec2::zeros());
            }
            a.end_cycle();
        }
        assert!((a.state.k[3].x - 0.9f64.powi(10)).abs() < 1e-12);
        // saturated error with g = 1 − γ: fixed point g/(1−γ) = 1, P_s = 1 − (1−P0)γ^s
        let mut p = JointAanParams::default();
        p.g_k = 0.1;
        p.g_b = 0.1;
        let mut b = JointAan::new(p).unwrap();
        b.state = a.state;
        let p0 = b.state.k[3].x;
        for _ in 0..5 {
            b.update_window(3, &Vec2::new(1.0, 1.0), &Vec2::new(1.0, 1.0));
        }
        assert!((b.state.k[3].x - (1.0 - (1.0 - p0) * 0.9f64.powi(5))).abs() < 1e-12);
        assert!(b.state.k[3].x <= 1.0);
        // default g = 0.3 > 1 − γ: P_{s+1} = min(1, γ P_s + g f) (L-Eq 4: P ∈ [0, 1]); f = 1/3 is
        // the smallest sustained error that holds full impedance
        let p0 = a.state.k[3].x;
        a.update_window(3, &Vec2::new(1.0, 0.5), &Vec2::new(0.0, 0.0));
        assert!((a.state.k[3].x - (0.9 * p0 + 0.3)).abs() < 1e-15);
        assert!((a.state.k[3].y - (0.9 * p0 + 0.15)).abs() < 1e-15);
        for _ in 0..400 {
            a.update_window(3, &Vec2::new(1.0, 1.0 / 3.0), &Vec2::new(1.0, 1.0));
        }
        assert_eq!(a.state.k[3].x, 1.0);
        assert!((a.state.k[3].y - 1.0).abs() < 1e-12 && a.state.k[3].y <= 1.0);
        a.update_window(3, &Vec2::new(0.0, 0.0), &Vec2::new(0.0, 0.0));
        assert!((a.state.k[3].x - 0.9).abs() < 1e-15);
    }

    #[test]
    fn weighting_respects_deadband() {
        let mut a = JointAan::new(JointAanParams::default()).unwrap();
        let d = 5f64.to_radians();
        // knee: one error scale (1°) beyond the 5° deadband
        a.accumulate(0, &Vec2::new(0.9 * d, d + 1f64.to_radians()), &Vec2::zeros());
        a.end_cycle();
        assert_eq!(a.state.last_f_k[0].x, 0.0);
        assert!((a.state.last_f_k[0].y - crate::math::tanh(1.0)).abs() < 1e-12);
        assert_eq!(joint_window(0.999), 29);
        assert_eq!(joint_window(0.0), 0);
        assert_eq!(joint_window(f64::NAN), 0);
        let snap = a.snapshot();
        let mut b = JointAan::new(JointAanParams::default()).unwrap();
        b.restore(&snap).unwrap();
        assert_eq!(b.state.k, a.state.k);
    }
}
