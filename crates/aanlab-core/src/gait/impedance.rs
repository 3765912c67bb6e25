//! Joint (L-Eq 1), end-point (L-Eq 2–3) and hybrid (L-Eq 7–12) impedance laws, and the
//! [`GaitController`] that runs them over the gait cycle with the joint and hybrid AAN.
//!
//! Sign conventions: errors are `reference − actual` (L-Eq 1, 2, 14); torques are the robot's
//! commanded joint torques [hip, knee] (N·m), flexion positive (design.md 3.1).
//!
//! # The controller over the cycle
//! - Gait phase `φ ∈ [0, 1)` from the device clock, heel strike at 0; `in_swing` from the
//!   observation (the session/device decides), swing windows from
//!   `(φ − stance_fraction)/(1 − stance_fraction)`.
//! - Stance: joint impedance (L-Eq 1) with the joint-AAN gains of the current of 30 windows.
//! - Swing: [`ControlMode::Hybrid`]: `τ = Jᵀ(Kx Δx + Bx Δẋ) + Bq Δq̇ + τ_comp` (L-Eq 7–9), with
//!   Kx, Bx of the current swing window (hybrid AAN) and Bq from the joint AAN damping of the
//!   current joint window ("B̄q can be adapted according to Equation 6");
//!   [`ControlMode::EndpointOnly`]: `Jᵀ(Kx Δx + Bx Δẋ) + τ_comp`;
//!   [`ControlMode::JointOnly`]: joint impedance in swing too.
//! - **Bumpless transfer** at each stance↔swing switch: for `transfer_time_s` after the
//!   switch both laws are evaluated and blended, `τ = (1 − w) τ_old + w τ_new`, with the
//!   smoothstep `w = 3u² − 2u³`, `u = (t − t_switch)/T`. The command is continuous at the
//!   switch (w = 0 there), and its derivative too (dw/du = 0 at both ends). A switch back
//!   during a transfer blends on from the current weight (no jump when the phase flag
//!   chatters). Chosen
//!   T = 30 ms: under one swing window (≈ 40 ms at 1.2 s/cycle, 12 windows).
//! - The AAN updates run when the phase wraps (φ drops by more than 0.5: a new cycle),
//!   once per cycle, so the per-tick step only looks gains up.
//! - τ_comp: robot-dynamics compensation from a [`LegParams`] of the *robot* (orthosis)
//!   alone: gravity `G(q)` or `C(q, q̇)q̇ + G(q)` (design.md 3.4; Riener et al. 2005).
//!
//! The controller does no safety checks: pass its command through
//! [`crate::safety::Supervisor::filter`].
use crate::error::{non_negative, ParamError};
use crate::gait::hybrid_aan::{swing_window, HybridAan, HybridAanParams, HybridAanSnapshot};
use crate::gait::joint_aan::{joint_window, JointAan, JointAanParams, JointAanSnapshot};
use crate::gait::kinematics::{ankle_position, jacobian, LegGeometry, LegPose, Pose};
use crate::gait::leg::{bias_torque, gravity_torque, LegParams};
use crate::math::{Mat2, Vec2};

/// Joint impedance torque (L-Eq 1): `τ_q = Kq (q_ref − q) + Bq (q̇_ref − q̇)` with diagonal
/// `Kq = diag(k_q)` (N·m/rad) and `Bq = diag(b_q)` (N·m·s/rad).
#[inline]
pub fn joint_impedance_torque(k_q: &Vec2, b_q: &Vec2, q_ref: &Vec2, qd_ref: &Vec2, q: &Vec2, qd: &Vec2) -> Vec2 {
    k_q.component_mul(&(q_ref - q)) + b_q.component_mul(&(qd_ref - qd))
}

/// End-point force (L-Eq 2): `F = Kx (x_ref − x) + Bx (ẋ_ref − ẋ)` (N).
#[inline]
pub fn endpoint_force(k_x: &Mat2, b_x: &Mat2, x_ref: &Vec2, xd_ref: &Vec2, x: &Vec2, xd: &Vec2) -> Vec2 {
    k_x * (x_ref - x) + b_x * (xd_ref - xd)
}

/// End-point impedance torque (L-Eq 2–3): `τ_x = J(q)ᵀ F` with F from L-Eq 2 and the ankle
/// position and velocity from the measured joints.
#[inline]
pub fn endpoint_impedance_torque(g: &LegGeometry, k_x: &Mat2, b_x: &Mat2, x_ref: &Vec2, xd_ref: &Vec2, q: &Vec2, qd: &Vec2) -> Vec2 {
    let pose = LegPose::new(q);
    let (j, x) = (jacobian(g, &pose), ankle_position(g, &pose));
    j.transpose() * endpoint_force(k_x, b_x, x_ref, xd_ref, &x, &(j * qd))
}

/// Hybrid swing torque (L-Eq 7–9): `τ_swing = Jᵀ(Kx Δx + Bx Δẋ) + Bq Δq̇ + τ_comp`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn hybrid_swing_torque(
    g: &LegGeometry,
    k_x: &Mat2,
    b_x: &Mat2,
    b_q: &Vec2,
    x_ref: &Vec2,
    xd_ref: &Vec2,
    qd_ref: &Vec2,
    q: &Vec2,
    qd: &Vec2,
    tau_comp: &Vec2,
) -> Vec2 {
    let pose = LegPose::new(q);
    let (j, x) = (jacobian(g, &pose), ankle_position(g, &pose));
    hybrid_with_jacobian(&j, &x, k_x, b_x, b_q, x_ref, xd_ref, qd_ref, qd, true) + tau_comp
}

#[allow(clippy::too_many_arguments)]
#[inline]
/// `Jᵀ(Kx Δx + Bx Δẋ)` (+ `Bq Δq̇` if `joint_d`) at the pose with ankle `x` and Jacobian `j`.
fn hybrid_with_jacobian(j: &Mat2, x: &Vec2, k_x: &Mat2, b_x: &Mat2, b_q: &Vec2, x_ref: &Vec2, xd_ref: &Vec2, qd_ref: &Vec2, qd: &Vec2, joint_d: bool) -> Vec2 {
    let xd = j * qd;
    let t = j.transpose() * endpoint_force(k_x, b_x, x_ref, xd_ref, x, &xd);
    if joint_d { t + b_q.component_mul(&(qd_ref - qd)) } else { t }
}

/// Equivalent joint stiffness of the hybrid law (L-Eq 11): `K_tot = Jᵀ Kx J`.
#[inline]
pub fn equivalent_joint_stiffness(g: &LegGeometry, k_x: &Mat2, q: &Vec2) -> Mat2 {
    let j = jacobian(g, q);
    j.transpose() * k_x * j
}

/// Equivalent joint damping of the hybrid law (L-Eq 12): `B_tot = Jᵀ Bx J + Bq`.
#[inline]
pub fn equivalent_joint_damping(g: &LegGeometry, b_x: &Mat2, b_q: &Vec2, q: &Vec2) -> Mat2 {
    let j = jacobian(g, q);
    j.transpose() * b_x * j + Mat2::from_diagonal(b_q)
}

/// Which law runs in swing (stance is always joint impedance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlMode {
    /// Joint impedance over the whole cycle, gains from the joint AAN per window.
    JointOnly,
    /// End-point impedance in swing (no joint damping term).
    EndpointOnly,
    /// Hybrid joint/end-point law in swing (L-Eq 7–9).
    Hybrid,
}

/// Robot-dynamics compensation τ_comp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compensation {
    /// τ_comp = 0.
    None,
    /// τ_comp = G(q) of the robot.
    Gravity,
    /// τ_comp = C(q, q̇) q̇ + G(q) of the robot.
    GravityCoriolis,
}

/// Parameters of the gait controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitControllerParams {
    /// Swing law.
    pub mode: ControlMode,
    /// Leg geometry used for the end-point (the user's segment lengths, L-Appendix 1.1).
    pub geometry: LegGeometry,
    /// Robot (orthosis) dynamics for τ_comp; required unless `compensation` is `None`.
    pub robot: Option<LegParams>,
    /// Which compensation to apply.
    pub compensation: Compensation,
    /// Stance share of the cycle (swing windows span `[stance_fraction, 1)`), 0.3–0.8.
    /// Default 0.6 (design.md 3.4).
    pub stance_fraction: f64,
    /// Bumpless-transfer time (s), ≥ 0 (0 = hard switch). Default 0.03 s (chosen).
    pub transfer_time_s: f64,
    /// Run the AAN updates at cycle ends (false = frozen gains).
    pub adapt: bool,
    /// Joint AAN parameters (30 windows, whole cycle).
    pub joint_aan: JointAanParams,
    /// Hybrid AAN parameters (swing windows).
    pub hybrid_aan: HybridAanParams,
}

impl GaitControllerParams {
    /// Defaults for a mode and geometry: no compensation, stance 60 %, 30 ms transfer,
    /// adaptation on, default AAN parameters.
    pub fn new(mode: ControlMode, geometry: LegGeometry) -> Self {
        Self {
            mode,
            geometry,
            robot: None,
            compensation: Compensation::None,
            stance_fraction: 0.6,
            transfer_time_s: 0.03,
            adapt: true,
            joint_aan: JointAanParams::default(),
            hybrid_aan: HybridAanParams::default(),
        }
    }
}

/// One sensor/reference sample. Works the same from a simulator or a device driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitObservation {
    /// Sample time (s), must increase (checked by the supervisor).
    pub t_s: f64,
    /// Gait phase in [0, 1), 0 = heel strike.
    pub phase: f64,
    /// True in swing.
    pub in_swing: bool,
    /// Measured joint angles [hip, knee] (rad).
    pub q: Vec2,
    /// Measured joint velocities (rad/s).
    pub qd: Vec2,
    /// Reference joint angles (rad).
    pub q_ref: Vec2,
    /// Reference joint velocities (rad/s).
    pub qd_ref: Vec2,
    /// Reference ankle position (m); `None` → computed from `q_ref` (costs a Jacobian).
    pub x_ref: Option<Vec2>,
    /// Reference ankle velocity (m/s); `None` → `J(q_ref) q̇_ref`.
    pub xd_ref: Option<Vec2>,
    /// Measured human–robot interaction torque (N·m), if the device has torque sensors.
    pub tau_interaction_nm: Option<Vec2>,
    /// Measured interaction force at the ankle cuff (N), if available.
    pub f_interaction_n: Option<Vec2>,
}

impl GaitObservation {
    /// Observation without end-point reference or interaction measurements.
    pub fn new(t_s: f64, phase: f64, in_swing: bool, q: Vec2, qd: Vec2, q_ref: Vec2, qd_ref: Vec2) -> Self {
        Self { t_s, phase, in_swing, q, qd, q_ref, qd_ref, x_ref: None, xd_ref: None, tau_interaction_nm: None, f_interaction_n: None }
    }
}

/// What the controller commands, plus what it used (for recording).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitCommand {
    /// Total joint torque command (N·m) = impedance + compensation.
    pub tau_nm: Vec2,
    /// Impedance part (N·m).
    pub tau_impedance_nm: Vec2,
    /// Compensation τ_comp (N·m).
    pub tau_comp_nm: Vec2,
    /// Weight of the swing law in the output (0 = joint/stance law, 1 = swing law).
    pub swing_weight: f64,
    /// Joint-AAN window (0..30).
    pub joint_window: u8,
    /// Swing window, or −1 outside swing.
    pub swing_window: i8,
    /// Joint stiffness used (N·m/rad).
    pub k_q: Vec2,
    /// Joint damping used (N·m·s/rad).
    pub b_q: Vec2,
    /// End-point stiffness of the current swing window (N/m; zero outside swing).
    pub k_x: Mat2,
    /// End-point damping of the current swing window (N·s/m).
    pub b_x: Mat2,
    /// Ankle position from the measured joints (m).
    pub x: Vec2,
    /// Reference ankle position (m).
    pub x_ref: Vec2,
    /// True on the tick at which a cycle ended (and the AAN updated if `adapt`).
    pub cycle_ended: bool,
}

/// Switching state of the controller (small, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitControllerState {
    /// Phase of the previous tick (NaN before the first tick).
    pub last_phase: f64,
    /// Swing flag of the previous tick.
    pub last_in_swing: bool,
    /// Time of the last stance↔swing switch (s).
    pub switch_t_s: f64,
    /// Swing-law weight at the last switch (a switch during a transfer starts from there).
    pub weight_at_switch: f64,
    /// Swing-law weight of the previous tick.
    pub last_weight: f64,
    /// Completed cycles seen.
    pub cycles: u32,
}

/// Saved adaptation of a controller (joint + hybrid).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitControllerSnapshot {
    /// Joint AAN.
    pub joint: JointAanSnapshot,
    /// Hybrid AAN.
    pub hybrid: HybridAanSnapshot,
}

/// The gait controller: params + joint AAN + hybrid AAN + switching state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitController {
    /// Validated parameters.
    pub params: GaitControllerParams,
    /// Joint AAN (stance gains, joint-only mode, and Bq in hybrid swing).
    pub joint: JointAan,
    /// Hybrid AAN (swing Kx, Bx).
    pub hybrid: HybridAan,
    /// Switching state.
    pub state: GaitControllerState,
}

#[inline]
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

impl GaitController {
    /// Validate and build.
    pub fn new(params: GaitControllerParams) -> Result<Self, ParamError> {
        crate::error::in_range("controller.stance_fraction", params.stance_fraction, 0.3, 0.8, "0.3 ≤ stance fraction ≤ 0.8")?;
        non_negative("controller.transfer_time_s", params.transfer_time_s, ">= 0 s")?;
        if params.compensation != Compensation::None && params.robot.is_none() {
            return Err(ParamError { field: "controller.robot", value: f64::NAN, allowed: "robot LegParams when compensation is not None" });
        }
        let joint = JointAan::new(params.joint_aan)?;
        let hybrid = HybridAan::new(params.hybrid_aan)?;
        Ok(Self {
            params: GaitControllerParams { joint_aan: joint.params, hybrid_aan: hybrid.params, ..params },
            joint,
            hybrid,
            state: GaitControllerState { last_phase: f64::NAN, last_in_swing: false, switch_t_s: f64::NEG_INFINITY, weight_at_switch: 0.0, last_weight: 0.0, cycles: 0 },
        })
    }

    /// Run the cycle-end AAN updates now (the step does it automatically on phase wrap).
    pub fn end_cycle(&mut self) {
        if self.params.adapt {
            self.joint.end_cycle();
            if self.params.mode != ControlMode::JointOnly {
                self.hybrid.end_cycle();
            }
        }
        self.state.cycles += 1;
    }

    /// The cycle boundary, told by a caller that owns the device clock (the session): run the
    /// cycle-end AAN updates now ([`Self::end_cycle`]) and forget the last phase, so the step's
    /// own phase-wrap detection does not fire on the next tick (one update per cycle).
    pub fn cycle_boundary(&mut self) {
        self.end_cycle();
        self.state.last_phase = f64::NAN;
    }

    /// Swing window of a phase.
    #[inline]
    pub fn swing_window_of(&self, phase: f64) -> usize {
        let sf = self.params.stance_fraction;
        swing_window((phase - sf) / (1.0 - sf), self.hybrid.n_windows())
    }

    /// τ_comp of the robot at (q, q̇).
    #[inline]
    pub fn compensation_torque(&self, q: &impl Pose, qd: &Vec2) -> Vec2 {
        match (self.params.compensation, &self.params.robot) {
            (Compensation::Gravity, Some(r)) => gravity_torque(r, q),
            (Compensation::GravityCoriolis, Some(r)) => bias_torque(r, q, qd),
            _ => Vec2::zeros(),
        }
    }

    /// One control tick (allocation free).
    #[inline]
    pub fn step(&mut self, obs: &GaitObservation) -> GaitCommand {
        // cycle boundary → AAN updates (once per cycle)
        let cycle_ended = obs.phase.is_finite() && self.state.last_phase.is_finite() && obs.phase + 0.5 < self.state.last_phase;
        if cycle_ended {
            self.end_cycle();
        }
        if obs.phase.is_finite() {
            self.state.last_phase = obs.phase;
        }
        if obs.in_swing != self.state.last_in_swing {
            self.state.switch_t_s = obs.t_s;
            self.state.weight_at_switch = self.state.last_weight;
            self.state.last_in_swing = obs.in_swing;
        }

        let g = &self.params.geometry;
        let jw = joint_window(obs.phase);
        let k_q = self.joint.k_q(jw);
        let b_q = self.joint.b_q(jw);
        // kinematics stage of the measured pose, read by the ankle, the Jacobian and the
        // compensation
        let pose = LegPose::new(&obs.q);
        let (j, x) = (jacobian(g, &pose), ankle_position(g, &pose));
        let (x_ref, xd_ref) = match (obs.x_ref, obs.xd_ref) {
            (Some(a), Some(b)) => (a, b),
            (xr, xdr) => {
                let pose_ref = LegPose::new(&obs.q_ref);
                (xr.unwrap_or_else(|| ankle_position(g, &pose_ref)), xdr.unwrap_or_else(|| jacobian(g, &pose_ref) * obs.qd_ref))
            }
        };

        // error accumulation for the cycle-end updates
        self.joint.accumulate(jw, &(obs.q_ref - obs.q), &(obs.qd_ref - obs.qd));
        let sw = self.swing_window_of(obs.phase);
        if obs.in_swing && self.params.mode != ControlMode::JointOnly {
            self.hybrid.accumulate(sw, &(x_ref - x));
        }

        let tau_joint = joint_impedance_torque(&k_q, &b_q, &obs.q_ref, &obs.qd_ref, &obs.q, &obs.qd);
        let (k_x, b_x) = self.hybrid.gains(sw);
        let tt = self.params.transfer_time_s;
        let u = if tt > 0.0 { (obs.t_s - self.state.switch_t_s) / tt } else { 1.0 };
        let w_new = if u.is_finite() { smoothstep(u) } else { 1.0 };
        let target = if obs.in_swing { 1.0 } else { 0.0 };
        let w0 = self.state.weight_at_switch;
        let swing_weight = w0 + (target - w0) * w_new;
        self.state.last_weight = swing_weight;
        let tau_imp = if swing_weight <= 0.0 {
            tau_joint
        } else {
            // the swing law only when it has weight (not in stance after the transfer: most of
            // the cycle)
            let tau_swing = match self.params.mode {
                ControlMode::JointOnly => tau_joint,
                ControlMode::Hybrid => hybrid_with_jacobian(&j, &x, k_x, b_x, &b_q, &x_ref, &xd_ref, &obs.qd_ref, &obs.qd, true),
                ControlMode::EndpointOnly => hybrid_with_jacobian(&j, &x, k_x, b_x, &b_q, &x_ref, &xd_ref, &obs.qd_ref, &obs.qd, false),
            };
            if swing_weight >= 1.0 {
                tau_swing
            } else {
                (1.0 - swing_weight) * tau_joint + swing_weight * tau_swing
            }
        };
        let tau_comp = self.compensation_torque(&pose, &obs.qd);
        let in_sw = obs.in_swing;
        GaitCommand {
            tau_nm: tau_imp + tau_comp,
            tau_impedance_nm: tau_imp,
            tau_comp_nm: tau_comp,
            swing_weight,
            joint_window: jw as u8,
            swing_window: if in_sw { sw as i8 } else { -1 },
            k_q,
            b_q,
            k_x: if in_sw { *k_x } else { Mat2::zeros() },
            b_x: if in_sw { *b_x } else { Mat2::zeros() },
            x,
            x_ref,
            cycle_ended,
        }
    }

    /// Snapshot of both adaptations.
    pub fn snapshot(&self) -> GaitControllerSnapshot {
        GaitControllerSnapshot { joint: self.joint.snapshot(), hybrid: self.hybrid.snapshot() }
    }

    /// Resume both adaptations.
    pub fn restore(&mut self, s: &GaitControllerSnapshot) -> Result<(), ParamError> {
        self.joint.restore(&s.joint)?;
        self.hybrid.restore(&s.hybrid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom() -> LegGeometry {
        LegGeometry::new(0.43, 0.45, Vec2::new(-0.05, -0.07), Vec2::new(0.15, -0.07)).unwrap()
    }

    #[test]
    fn hybrid_equals_k_tot_b_tot_to_first_order() {
        // L-Eq 10–12 with finite differences: x_ref from q_ref = q + δq, static reference.
        let g = geom();
        let kx = Mat2::new(1500.0, 200.0, 200.0, 7500.0);
        let bx = Mat2::new(40.0, 5.0, 5.0, 30.0);
        let bq = Vec2::new(8.0, 5.0);
        let q = Vec2::new(0.25, 0.7);
        let ktot = equivalent_joint_stiffness(&g, &kx, &q);
        let btot = equivalent_joint_damping(&g, &bx, &bq, &q);
        for &(d1, d2) in &[(1e-5, 0.0), (0.0, 1e-5), (-7e-6, 4e-6)] {
            let dq = Vec2::new(d1, d2);
            let q_ref = q + dq;
            let x_ref = ankle_position(&g, &q_ref);
            let tau = hybrid_swing_torque(&g, &kx, &bx, &bq, &x_ref, &Vec2::zeros(), &Vec2::zeros(), &q, &Vec2::zeros(), &Vec2::zeros());
            let pred = ktot * dq;
            assert!((tau - pred).norm() < 1e-4 * pred.norm(), "{tau} vs {pred}");
            // velocity part at x = x_ref: Δq̇ with q̇_ref = 0, q̇ = −Δq̇
            let dqd = dq * 1e4;
            let xr = ankle_position(&g, &q);
            let tau = hybrid_swing_torque(&g, &kx, &bx, &bq, &xr, &Vec2::zeros(), &Vec2::zeros(), &q, &(-dqd), &Vec2::zeros());
            assert!((tau - btot * dqd).norm() < 1e-9 * (btot * dqd).norm());
        }
    }

    fn obs(t: f64, phase: f64, swing: bool) -> GaitObservation {
        GaitObservation::new(t, phase, swing, Vec2::new(0.2, 0.5), Vec2::new(0.5, -1.0), Vec2::new(0.25, 0.6), Vec2::new(0.4, -0.5))
    }

    #[test]
    fn bumpless_transfer_is_continuous() {
        let mut c = GaitController::new(GaitControllerParams::new(ControlMode::Hybrid, geom())).unwrap();
        let dt = 1e-3;
        let mut last = c.step(&obs(0.0, 0.59, false)).tau_nm;
        let mut max_jump: f64 = 0.0;
        for i in 1..60 {
            let t = i as f64 * dt;
            let cmd = c.step(&obs(t, 0.59 + t / 1.2, t >= 0.005));
            max_jump = max_jump.max((cmd.tau_nm - last).norm());
            last = cmd.tau_nm;
        }
        // hard switch for comparison
        let mut p = GaitControllerParams::new(ControlMode::Hybrid, geom());
        p.transfer_time_s = 0.0;
        let mut h = GaitController::new(p).unwrap();
        let a = h.step(&obs(0.004, 0.5933, false)).tau_nm;
        let b = h.step(&obs(0.005, 0.5942, true)).tau_nm;
        let hard = (b - a).norm();
        assert!(hard > 1.0, "hard jump {hard}");
        assert!(max_jump < 0.2 * hard, "{max_jump} vs {hard}");
    }

    #[test]
    fn chattering_switch_has_no_weight_jump() {
        let mut c = GaitController::new(GaitControllerParams::new(ControlMode::Hybrid, geom())).unwrap();
        let mut last = c.step(&obs(0.0, 0.59, false)).swing_weight;
        for i in 1..100 {
            let t = i as f64 * 1e-3;
            // flag toggles every 10 ms, shorter than the 30 ms transfer
            let w = c.step(&obs(t, 0.59 + t / 1.2, (i / 10) % 2 == 1)).swing_weight;
            assert!((w - last).abs() < 0.1, "tick {i}: {last} -> {w}");
            assert!((0.0..=1.0).contains(&w));
            last = w;
        }
    }

    #[test]
    fn cycle_wrap_updates_aan_once() {
        let mut c = GaitController::new(GaitControllerParams::new(ControlMode::Hybrid, geom())).unwrap();
        let mut ended = 0;
        for i in 0..2400 {
            let t = i as f64 * 1e-3;
            let ph = (t / 1.2).fract();
            if c.step(&obs(t, ph, ph >= 0.6)).cycle_ended {
                ended += 1;
            }
        }
        assert_eq!(ended, 1);
        assert_eq!(c.joint.state.step, 1);
        assert_eq!(c.hybrid.state.step, 1);
        // the error was outside the deadbands in every window → f > 0 recorded
        assert!(c.hybrid.state.last[5].f > 0.0 && c.hybrid.state.last[5].samples > 0);
    }

    #[test]
    fn cycle_boundary_told_by_the_session_updates_once() {
        // the caller runs the update at its cycle boundary; the wrapped phase of the next tick
        // must not trigger a second one
        let mut c = GaitController::new(GaitControllerParams::new(ControlMode::Hybrid, geom())).unwrap();
        for i in 0..1200 {
            let t = i as f64 * 1e-3;
            let ph = t / 1.2;
            assert!(!c.step(&obs(t, ph, ph >= 0.6)).cycle_ended);
        }
        c.cycle_boundary();
        assert_eq!(c.hybrid.state.step, 1);
        for i in 1200..1300 {
            let t = i as f64 * 1e-3;
            assert!(!c.step(&obs(t, t / 1.2 - 1.0, false)).cycle_ended, "tick {i}");
        }
        assert_eq!((c.joint.state.step, c.hybrid.state.step, c.state.cycles), (1, 1, 1));
    }
}
