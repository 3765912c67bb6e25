//! The hybrid exosuit + FES elbow controller of the thesis (E-Sec 2.2): the code a device runs.
//!
//! Inputs are sensor readings ([`ElbowObs`]: IMU elbow angle and rate, load-cell tension, motor
//! feedback, the stimulator's processed EMG and its command acknowledgement); outputs are
//! commands ([`ElbowCommand`]: stimulation pulse width, motor velocity reference for the motor
//! driver's inner velocity loop, motor torque limit, motor enable). One call of
//! [`ElbowController::step`] per control tick (default 1 kHz); it allocates nothing and is
//! `no_std` (libm).
//!
//! Stages of a step (named as in E-Fig 2.3):
//! 1. **Supervisor inputs check** — non-finite or out-of-range readings, stuck load cell, lost
//!    stimulator acknowledgement, persistent cable slack → latched [`FaultCode`] (faults are
//!    data: PW 0, cable released, event recorded).
//! 2. **Estimation** — filtered θ̇ and θ̈, interaction torque
//!    τ_m^exo = P(θ)·f (E-Eq 2.4), FES torque τ_m^FES = m·g·l_c·sin θ − τ_m^exo (E-Eq 2.10).
//! 3. **State machine** Break / Flexion / Compensation / Extension (E-Sec 2.2.4, E-Fig 2.9)
//!    with Intention Detection (E-Eq 2.1, [`crate::elbow::intention`]), minimum-jerk reference
//!    (E-Eq 2.13), fatigue k (E-Eq 2.11), gain update (E-Eq 2.12), PW offset (E-Eq 2.14).
//! 4. **Hybrid controller** — Dynamic Arm Module τ_ref^tot = I·θ̈ + m·g·l_c·sin θ (E-Eq 2.2),
//!    Assistance computation τ_ref^FES = GainFES·τ_ref^tot, τ_ref^exo = GainEXO·τ_ref^tot with
//!    GainEXO = 1 − GainFES (E-Eq 2.3).
//! 5. **FES charge module** — PW from E-Eq 2.8 ([`crate::elbow::fes_charge::FesCurve`]),
//!    clamped to [0, 500] µs.
//! 6. **Exosuit controller** — PID admittance Y(s) = w_r/e_r = (K_p + K_i/s)/(1 + K_d·s)
//!    (E-Eq 2.5) from e_r = τ_ref^exo − τ_m^exo to the motor velocity reference w_r, plus a
//!    cable take-up feedforward (chosen, see the defaults) and two cable guards: a slack cable is
//!    never paid out, a cable above the tension limit is never reeled in further.
//! 7. **Output clamp** — PW ∈ [0, 500] µs, |w_r| ≤ w_max, torque limit ≤ its bound, all finite.
//!
//! ## State machine (E-Sec 2.2.4, E-Fig 2.9)
//! - **Break**: PW 0, τ_ref^exo = m·g·l_c·sin θ_act (gravity compensation at the actual angle),
//!   EMG baseline over the first 2 s of valid EMG, then the downward-trend trigger (E-Eq 2.1) →
//!   Flexion with θ_ref = the detected angle (or the operator's override).
//! - **Flexion**: minimum-jerk θ_d(t) from the angle at the trigger to θ_ref in 3 s (E-Eq 2.13),
//!   τ_ref^tot from E-Eq 2.2 on θ_d, split by GainFES (E-Eq 2.3), PW by E-Eq 2.8. Extension as
//!   soon as θ_act ≥ θ_ref ("whenever θ_act overcomes θ_ref"), or at the end of the trajectory
//!   if θ_act ≥ θ_ref − tol; Compensation if θ_ref − tol is not reached 1 s after the trajectory.
//! - **Compensation**: (1) wait for a quasi-static window (from the end of the trajectory on) and
//!   average τ_m^FES (E-Eq 2.10)
//!   and τ_ref^FES → k (E-Eq 2.11) → GainFES of the next repetition (E-Eq 2.12, Hybrid only);
//!   (2) ramp PW up from its value at entry; at 500 µs the exosuit's reference is raised instead;
//!   (3) on reaching θ_ref − tol: DeltaPW = PW_final − PW_initial → PW_offset += E-Eq 2.14.
//!   A timeout ends it (event `TargetNotReached`).
//! - **Extension**: PW ramps linearly to 0 and the total torque reference falls monotonically
//!   (minimum-jerk shape) from the gravity torque at min(θ_ref, θ_act) to that at θ_rest, the
//!   exosuit taking over FES's share ("the stimulation is gradually reduced ramping down the PW
//!   and the Bowden cable tension is progressively released"); → Break at θ_rest (or timeout).
//! - **Fault** (latched): PW 0, cable paid out for `release_duration_s`, then motor disabled.
//!
//! ## Motor interface
//! `motor_velocity_rad_s` is the reference of the driver's inner velocity loop, at the pulley
//! (gearbox output) shaft; positive reels the cable in (flexion assistance), negative pays it
//! out. `motor_torque_limit_nm` is the current-limit the driver must enforce (gearbox output
//! N·m); `motor_enabled = false` means zero torque (free-wheeling / cable slack). The inner
//! velocity loop itself is part of the motor driver (plant side, `elbow::exosuit`).
//!
//! ## Conditions (E-Sec 3.1)
//! - [`Condition::Exo`]: GainFES = 0, no stimulation.
//! - [`Condition::Fes`]: GainFES = 1 fixed (k and PW_offset are still computed), motor off.
//! - [`Condition::Hybrid`]: GainFES starts at 0.8 and follows E-Eq 2.12.
//!
//! ## Where the thesis is silent (all "chosen", see [`ElbowControllerParams::default`])
//! Extension duration and shape, the rest angle, the reach tolerance, PW / exosuit ramp rates of
//! the Compensation phase, the quasi-static thresholds, admittance gains (the thesis tuned them
//! by Ziegler–Nichols without reporting values), the anchor geometry of P(θ), safety limits.
// `!(x > 0.0)` is deliberately true for NaN: non-finite inputs take the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use crate::elbow::arm::{ArmSegment, ElbowAngle};
use crate::elbow::exosuit::{CableGeometry, CablePath};
use crate::elbow::fes_charge::{clamp_pw_us, FesCurve, PW_LIMIT_US};
use crate::elbow::intention::{IntentionDetector, IntentionParams};
use crate::error::{in_range, non_negative, positive, ParamError};

#[path = "supervisor.rs"]
mod supervisor;
pub use supervisor::FaultCode;

/// Experimental condition (E-Sec 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Condition {
    /// Exosuit only (GainFES = 0).
    Exo,
    /// FES only (GainFES = 1, motor off, cable slack).
    Fes,
    /// Hybrid (GainFES(0) = 0.8, updated by E-Eq 2.12).
    Hybrid,
}

/// State of the state machine (E-Fig 2.9) plus the latched safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Gravity compensation by the exosuit, no stimulation, intention detection.
    Break,
    /// Minimum-jerk flexion to θ_ref (3 s) + up to 1 s wait.
    Flexion,
    /// FES could not reach θ_ref: fatigue estimate, gain update, PW ramp, exosuit takeover.
    Compensation,
    /// Stimulation ramped down, cable released, elbow back to θ_rest.
    Extension,
    /// Latched fault: PW 0, cable released. Left only by [`ElbowController::reset_fault`].
    Fault,
}

impl Phase {
    /// Stable integer code (Break 0, Flexion 1, Compensation 2, Extension 3, Fault 4).
    pub fn code(self) -> u8 {
        match self {
            Phase::Break => 0,
            Phase::Flexion => 1,
            Phase::Compensation => 2,
            Phase::Extension => 3,
            Phase::Fault => 4,
        }
    }
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Break => "break",
            Phase::Flexion => "flexion",
            Phase::Compensation => "compensation",
            Phase::Extension => "extension",
            Phase::Fault => "fault",
        }
    }
}

/// Sensor readings of one control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowObs {
    /// Elbow angle θ_act from the IMUs (rad, 0 = full extension, flexion positive).
    pub theta_rad: f64,
    /// Elbow angular velocity (rad/s), IMU gyroscopes.
    pub theta_dot_rad_s: f64,
    /// Cable tension f from the series load cell (N).
    pub load_cell_n: f64,
    /// Motor (pulley) velocity feedback over CAN (rad/s, + reels in).
    pub motor_velocity_rad_s: f64,
    /// Motor (pulley) torque feedback over CAN (N·m).
    pub motor_torque_nm: f64,
    /// Processed biceps EMG from the stimulator (µV, any consistent unit).
    pub emg: f64,
    /// True when the stimulator delivers EMG (stimulation off for ≈ 3 s, E-Sec 2.1.2).
    pub emg_valid: bool,
    /// True when the stimulator acknowledged the last stimulation command.
    pub stim_ack: bool,
}

impl Default for ElbowObs {
    fn default() -> Self {
        Self {
            theta_rad: 0.0,
            theta_dot_rad_s: 0.0,
            load_cell_n: 0.0,
            motor_velocity_rad_s: 0.0,
            motor_torque_nm: 0.0,
            emg: 0.0,
            emg_valid: false,
            stim_ack: true,
        }
    }
}

/// Commands of one control tick (always finite and within limits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowCommand {
    /// Stimulation pulse width (µs), in [0, 500]; 0 = no stimulation.
    pub pw_us: f64,
    /// Stimulation frequency (Hz), constant (40 Hz, E-Sec 2.1.2).
    pub stim_frequency_hz: f64,
    /// Reference of the motor driver's velocity loop w_r at the pulley (rad/s, + reels in).
    pub motor_velocity_rad_s: f64,
    /// Torque limit the driver must enforce (N·m at the pulley), ≥ 0.
    pub motor_torque_limit_nm: f64,
    /// Motor enabled; false = zero torque.
    pub motor_enabled: bool,
}

impl ElbowCommand {
    /// All-off command (PW 0, motor disabled).
    pub const OFF: ElbowCommand = ElbowCommand {
        pw_us: 0.0,
        stim_frequency_hz: 40.0,
        motor_velocity_rad_s: 0.0,
        motor_torque_limit_nm: 0.0,
        motor_enabled: false,
    };
}

/// What happened (emitted on the tick it happened; `t_s` is the controller time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// State-machine transition.
    Phase {
        /// Previous phase.
        from: Phase,
        /// New phase.
        to: Phase,
    },
    /// Intention detected in Break (E-Eq 2.1).
    Intention {
        /// Angle the EMG thresholds mapped to (rad).
        triggered_rad: f64,
        /// Target actually used (the override if one was set, else `triggered_rad`).
        target_rad: f64,
        /// EMG peak that was mapped.
        peak: f64,
        /// EMG_mean of the baseline.
        emg_mean: f64,
    },
    /// Fatigue estimate of the repetition (E-Eq 2.10–2.11).
    Fatigue {
        /// k = 1 − τ_m^FES/τ_ref^FES (unclamped).
        k: f64,
        /// Mean τ_m^FES over the quasi-static window (N·m).
        tau_m_fes_nm: f64,
        /// Mean τ_ref^FES over the same window (N·m).
        tau_ref_fes_nm: f64,
    },
    /// The arm did not become quasi-static in time: no fatigue estimate, gains unchanged.
    FatigueNotMeasured,
    /// GainFES for the next repetition (E-Eq 2.12).
    GainUpdate {
        /// GainFES(n−1).
        gain_fes_old: f64,
        /// GainFES(n).
        gain_fes_new: f64,
    },
    /// PW offset update at the end of Compensation (E-Eq 2.14).
    PwOffset {
        /// DeltaPW = final − initial PW of the Compensation phase (µs).
        delta_pw_us: f64,
        /// New PW_offset (µs).
        pw_offset_us: f64,
    },
    /// PW reached 500 µs in Compensation: the exosuit compensates from now on.
    PwSaturated,
    /// Compensation timed out without reaching θ_ref.
    TargetNotReached,
    /// Extension timed out before θ_rest.
    ExtensionTimeout,
    /// A fault was latched.
    Fault {
        /// Which.
        code: FaultCode,
    },
}

/// A timestamped event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowEvent {
    /// Controller time (s).
    pub t_s: f64,
    /// What.
    pub kind: EventKind,
}

/// Capacity of [`EventBuf`].
pub const MAX_EVENTS_PER_STEP: usize = 8;

/// Fixed-capacity list of the events of one step (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventBuf {
    items: [ElbowEvent; MAX_EVENTS_PER_STEP],
    len: usize,
}

impl Default for EventBuf {
    fn default() -> Self {
        Self::new()
    }
}

impl EventBuf {
    const EMPTY: ElbowEvent = ElbowEvent { t_s: 0.0, kind: EventKind::FatigueNotMeasured };
    /// Empty buffer.
    pub fn new() -> Self {
        Self { items: [Self::EMPTY; MAX_EVENTS_PER_STEP], len: 0 }
    }
    /// Forget the events (keeps the storage; see [`ElbowController::step_into`]).
    pub fn clear(&mut self) {
        self.len = 0;
    }
    fn push(&mut self, t_s: f64, kind: EventKind) {
        if self.len < MAX_EVENTS_PER_STEP {
            self.items[self.len] = ElbowEvent { t_s, kind };
            self.len += 1;
        }
    }
    /// The events, in order.
    pub fn as_slice(&self) -> &[ElbowEvent] {
        &self.items[..self.len]
    }
    /// Number of events.
    pub fn len(&self) -> usize { self.len }
    /// No events.
    pub fn is_empty(&self) -> bool { self.len == 0 }
}

/// Output of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowStep {
    /// Commands to send.
    pub command: ElbowCommand,
    /// Events of this tick.
    pub events: EventBuf,
}

/// Controller parameters (flat, SI; PW in µs). Validate with [`ElbowControllerParams::validated`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowControllerParams {
    /// Control period (s).
    pub dt_s: f64,
    /// Stimulation frequency (Hz).
    pub stim_frequency_hz: f64,
    /// Dynamic Arm Module (E-Eq 2.2): the wearer's forearm + hand (m, l_c, I, g); a session takes
    /// the subject's ([`crate::elbow::arm::ArmParams::segment`]).
    pub arm: ArmSegment,
    /// Interaction torque (E-Eq 2.4): the suit's cable anchors and pulley, for P(θ), L(θ) and the
    /// reeled-in cable; a session takes the exosuit's ([`crate::elbow::exosuit::ExosuitParams::cable`]).
    pub cable: CableGeometry,
    // --- PID admittance (E-Eq 2.5) and motor limits ---
    /// K_p: (rad/s) per N·m.
    pub kp_rad_s_per_nm: f64,
    /// K_i: (rad/s²) per N·m.
    pub ki_rad_s2_per_nm: f64,
    /// K_d: time constant of the admittance denominator (1 + K_d s) (s).
    pub kd_s: f64,
    /// |w_r| bound (rad/s at the pulley).
    pub motor_velocity_max_rad_s: f64,
    /// Motor torque limit sent to the driver (N·m at the pulley).
    pub motor_torque_limit_nm: f64,
    /// Gain of the cable take-up feedforward P(θ)·θ̇/r_pulley added to w_r (0 = the pure
    /// admittance of E-Eq 2.5; 1 = full feedforward).
    pub velocity_ff_gain: f64,
    // --- gains (E-Eq 2.3, 2.12) ---
    /// Initial GainFES in the Hybrid condition (thesis 0.8).
    pub gain_fes_initial_hybrid: f64,
    /// If fatigue is detected while GainFES ≤ this, the next GainFES is 0 (thesis 0.2, E-Sec 5.1.3).
    pub gain_fes_min: f64,
    // --- intention (E-Eq 2.1) ---
    /// EMG baseline window (s), thesis 2 s.
    pub emg_window_s: f64,
    /// Thr_60 factor, thesis 1.2.
    pub thr_low_factor: f64,
    /// Thr_90 factor, thesis 1.7.
    pub thr_high_factor: f64,
    /// Angle of the low threshold (rad), thesis 60°.
    pub angle_low_rad: f64,
    /// Angle of the high threshold (rad), thesis 90°.
    pub angle_high_rad: f64,
    // --- timing (E-Sec 2.2.4) ---
    /// Minimum-jerk flexion duration d (s), thesis 3 s (E-Eq 2.13).
    pub flexion_duration_s: f64,
    /// Wait after the trajectory before Compensation (s), thesis 1 s.
    pub flexion_wait_s: f64,
    /// Hold at θ_ref before Extension once reached (s).
    pub hold_s: f64,
    /// Extension trajectory duration (s).
    pub extension_duration_s: f64,
    /// Extra time allowed after the extension trajectory to reach θ_rest (s).
    pub extension_timeout_s: f64,
    /// Rest angle θ_rest (rad).
    pub theta_rest_rad: f64,
    /// Fraction of the gravity torque the exosuit compensates in Break (*chosen* 0.8; the thesis
    /// says "compensate for the gravity", E-Sec 2.2.4). Full compensation leaves the relaxed
    /// forearm in neutral equilibrium: the subject's relaxed torque noise (sd 0.1 N·m, 0.5 s)
    /// against 0.2 N·m·s/rad of passive damping makes it diffuse by ≈ 0.5 rad/√s, and in the
    /// simulated study the arm had floated to a median 25° (up to 140°) by the time of the
    /// intention trigger, whereas the thesis' arm rests extended at θ_rest in Break (E-Sec 2.2.4:
    /// "the most comfortable angle … with the arm extended"). With 80 % the remaining 20 % of
    /// gravity (≈ 0.6 N·m/rad near extension) holds it near the extension stop.
    pub break_gravity_fraction: f64,
    /// θ counts as reached when θ_act ≥ θ_ref − tol (and θ_rest when θ_act ≤ θ_rest + tol) (rad).
    pub reach_tol_rad: f64,
    // --- Compensation phase ---
    /// PW ramp rate in Compensation (µs/s).
    pub pw_ramp_us_per_s: f64,
    /// Ramp rate of the extra exosuit reference once PW is saturated (N·m/s).
    pub exo_comp_ramp_nm_per_s: f64,
    /// Bound of the extra exosuit reference (N·m).
    pub exo_comp_max_nm: f64,
    /// Maximum Compensation duration (s).
    pub compensation_timeout_s: f64,
    // --- quasi-static detector and fatigue (E-Eq 2.10–2.11) ---
    /// Quasi-static window: |mean θ̇| = |Δθ|/W below this (rad/s).
    pub qs_velocity_max_rad_s: f64,
    /// Quasi-static window: |mean θ̈| = |Δθ̇_f|/W (filtered θ̇ at its ends) below this (rad/s²).
    pub qs_accel_max_rad_s2: f64,
    /// Time constant of the two first-order low-pass filters on θ̇ and on the derivative of the
    /// filtered θ̇ (s; rejects the 40 Hz FES twitch ripple): θ̇_f at the window's ends and the
    /// recorded θ̈ estimate.
    pub accel_filter_tau_s: f64,
    /// W: length of one fatigue window, the samples averaged for k (s; at least two ticks).
    pub fatigue_window_s: f64,
    /// Give up measuring k this long into Compensation (s).
    pub fatigue_timeout_s: f64,
    // --- safety ---
    /// Lowest plausible elbow angle (rad).
    pub theta_min_rad: f64,
    /// Highest plausible elbow angle (rad).
    pub theta_max_rad: f64,
    /// Velocity fault bound (rad/s), see [`FaultCode::ExcessiveVelocity`].
    pub velocity_fault_rad_s: f64,
    /// The velocity must exceed the bound this long (s): rejects end-stop rebounds and glitches.
    pub velocity_fault_duration_s: f64,
    /// Load-cell rated load (N).
    pub load_cell_max_n: f64,
    /// Stuck load cell: reading within this band for `stuck_duration_s` (N).
    pub stuck_tol_n: f64,
    /// Stuck load cell: duration (s).
    pub stuck_duration_s: f64,
    /// Stuck load cell: "changing conditions" = |θ̇| above this (rad/s).
    pub stuck_motion_rad_s: f64,
    /// Tension below which the cable counts as slack (N), compared with the low-passed reading.
    pub slack_force_n: f64,
    /// Tension above which the admittance stops reeling in (N).
    pub tension_limit_n: f64,
    /// Time constant of the low-pass filter on the load cell for the slack check (s).
    pub load_cell_filter_tau_s: f64,
    /// Slack fault needs the commanded reel-in to exceed the cable the arm's motion took up since
    /// the slack began by this much (m): an attached cable cannot stay slack after that.
    pub slack_excess_m: f64,
    /// Slack persisting this long while the exosuit should pull → fault (s).
    pub slack_duration_s: f64,
    /// The exosuit "should pull" when τ_ref^exo exceeds this (N·m).
    pub slack_min_ref_nm: f64,
    /// No stimulator acknowledgement for this long while stimulating → fault (s).
    pub ack_timeout_s: f64,
    /// Pay-out velocity on a fault (rad/s, magnitude).
    pub release_velocity_rad_s: f64,
    /// Pay-out duration on a fault before the motor is disabled (s).
    pub release_duration_s: f64,
}

impl Default for ElbowControllerParams {
    /// Defaults. From the thesis: 40 Hz, GainFES(0) = 0.8, 0.2 floor, 2 s window, 1.2/1.7,
    /// 60°/90°, 3 s flexion, 1 s wait. Arm: [`ArmSegment::default`] (Winter 2009 for subject 6
    /// of E-Table 3.1). Cable: [`CableGeometry::default`], the suit's. Motor: AK60-6 class peak
    /// torque 9 N·m (datasheet class value).
    /// Chosen (the thesis gives no value):
    /// - admittance K_p = 2 (rad/s)/N·m, K_i = 10 (rad/s²)/N·m, K_d = 0.01 s: with the plant's
    ///   1e4 N/m cable, P ≈ 5 cm and the 35 mm pulley, dτ/dφ ≈ 8.8 N·m/rad, so the torque loop
    ///   crosses over at ≈ 18 rad/s, below the 60 rad/s velocity loop and the 100 rad/s K_d pole
    ///   (≈ 60° phase margin); |w_r| ≤ 30 rad/s (below the AK60-6 no-load 33.5 rad/s);
    /// - cable take-up feedforward P(θ)·θ̇/r_pulley with gain 0.5 (not in the thesis, which uses
    ///   the admittance alone): while the elbow moves the cable path shortens at P(θ)·θ̇, a ramp
    ///   disturbance the admittance's integrator would otherwise have to learn and then unlearn
    ///   (integral wind-up: tension overshoot when the arm stops, then pay-out). In closed loop
    ///   with the aanlab plant (six subjects × exo/hybrid) gain 0.5 gave the lowest angle RMSE
    ///   (exo 5.1° vs 6.5° at 0, hybrid 7.2° vs 7.7°); gain 1 makes the suit fully transparent
    ///   and leaves the arm's lightly damped pendulum mode ringing after each flexion (fewer
    ///   quasi-static windows for E-Eq 2.10). Set 0 for the pure E-Eq 2.5 controller;
    /// - extension 3 s (mirrors flexion) + 2 s timeout, θ_rest = 10°, reach tolerance 5°,
    ///   hold 0 s (the thesis switches to Extension as soon as θ_ref is reached; with
    ///   `hold_s` > 0 an on-time arrival is held that long, an overshoot still extends at once);
    /// - Compensation PW ramp 50 µs/s (≈ 5–8 s from a mid-range PW to 500 µs), exosuit ramp
    ///   0.5 N·m/s up to 3 N·m, timeout 10 s;
    /// - quasi-static fatigue window (E-Eq 2.10 holds only with θ̇ = θ̈ = 0): consecutive windows
    ///   of W = 0.5 s (20 pulse periods at 40 Hz) from the end of the trajectory on; one is
    ///   accepted when over it |mean θ̇| < 0.05 rad/s (≈ 3°/s, Δθ < 1.4°) and |mean θ̈| < 0.5 rad/s²;
    ///   give up 2 s into Compensation. Why window means and not instantaneous bounds: the mean of
    ///   I·θ̈ + b·θ̇ over a window is I·Δθ̇/W + b·Δθ/W, so the bounds cap the bias of the averaged
    ///   τ_m^FES at I·0.5 + b·0.05 ≈ 0.04 N·m (I ≈ 0.06 kg·m², b ≈ 0.2 N·m·s/rad) however the arm
    ///   wobbles inside the window. A stalled relaxed arm wobbles on its tone at |θ̇| ≈ 0.05 rad/s:
    ///   the earlier instantaneous test (filtered |θ̇|, |θ̈| below the same bounds for 0.2 s) missed
    ///   most stalls (in the study of seed 0–3, 108 of 154 FES Compensations measured no k).
    ///   Filters: two first-order stages of 50 ms (the 40 Hz twitch ripple of the FES torque is
    ///   attenuated ≈ 160×);
    /// - safety: θ ∈ [−15°, 160°] (plausibility of the IMU angle; the anatomical range ends near
    ///   145°), |θ̇| ≤ 6 rad/s for 30 ms while driving the flexion, θ̇ ≤ 6 rad/s otherwise (spasm; a min-jerk flexion peaks at 1.875·Δθ/3 s ≈ 1 rad/s), load cell ≤ 196 N (ZNLBM-1, 20 kg), stuck = raw reading
    ///   within 1e-6 N for 0.5 s while |θ̇| > 0.1 rad/s and tensioned (a live cell has noise),
    ///   slack = 50 ms-filtered reading < 0.5 N for 2 s while τ_ref^exo > 0.2 N·m *and* the
    ///   commanded reel-in exceeds the cable the arm motion took up by 2 cm (35 mm pulley: 0.0175 m
    ///   radius, E-Sec 2.1.1) — an attached cable is taut again long before, so slack during a
    ///   fast FES flexion (E-Sec 2.2.2) is not a fault; stimulator ack timeout 0.1 s (4 pulses
    ///   at 40 Hz), release (pay-out) at 5 rad/s for 1 s; the admittance stops reeling in above
    ///   120 N (60 % of the load cell's 196 N; the Kevlar tendon holds 2.2 kN).
    fn default() -> Self {
        let deg = |d: f64| d.to_radians();
        Self {
            dt_s: 0.001,
            stim_frequency_hz: 40.0,
            arm: ArmSegment::default(),
            cable: CableGeometry::default(),
            kp_rad_s_per_nm: 2.0,
            ki_rad_s2_per_nm: 10.0,
            kd_s: 0.01,
            motor_velocity_max_rad_s: 30.0,
            motor_torque_limit_nm: 9.0,
            velocity_ff_gain: 0.5,
            gain_fes_initial_hybrid: 0.8,
            gain_fes_min: 0.2,
            emg_window_s: 2.0,
            thr_low_factor: 1.2,
            thr_high_factor: 1.7,
            angle_low_rad: deg(60.0),
            angle_high_rad: deg(90.0),
            flexion_duration_s: 3.0,
            flexion_wait_s: 1.0,
            hold_s: 0.0,
            extension_duration_s: 3.0,
            extension_timeout_s: 2.0,
            theta_rest_rad: deg(10.0),
            break_gravity_fraction: 0.8,
            reach_tol_rad: deg(5.0),
            pw_ramp_us_per_s: 50.0,
            exo_comp_ramp_nm_per_s: 0.5,
            exo_comp_max_nm: 3.0,
            compensation_timeout_s: 10.0,
            qs_velocity_max_rad_s: 0.05,
            qs_accel_max_rad_s2: 0.5,
            accel_filter_tau_s: 0.05,
            fatigue_window_s: 0.5,
            fatigue_timeout_s: 2.0,
            theta_min_rad: deg(-15.0),
            theta_max_rad: deg(160.0),
            velocity_fault_rad_s: 6.0,
            velocity_fault_duration_s: 0.03,
            load_cell_max_n: 196.0,
            stuck_tol_n: 1e-6,
            stuck_duration_s: 0.5,
            stuck_motion_rad_s: 0.1,
            slack_force_n: 0.5,
            load_cell_filter_tau_s: 0.05,
            tension_limit_n: 120.0,
            slack_excess_m: 0.02,
            slack_duration_s: 2.0,
            slack_min_ref_nm: 0.2,
            ack_timeout_s: 0.1,
            release_velocity_rad_s: 5.0,
            release_duration_s: 1.0,
        }
    }
}

impl ElbowControllerParams {
    /// Check every field; returns the validated copy.
    pub fn validated(self) -> Result<Self, ParamError> {
        let p = &self;
        in_range("elbow_controller.dt_s", p.dt_s, 1e-6, 0.1, "1e-6 … 0.1 s")?;
        positive("elbow_controller.stim_frequency_hz", p.stim_frequency_hz, "> 0 Hz")?;
        p.arm.validate(["elbow_controller.arm_mass_kg", "elbow_controller.arm_lc_m", "elbow_controller.arm_inertia_kgm2",
                        "elbow_controller.g_m_s2"])?;
        p.cable.validate(["elbow_controller.anchor_prox_along_m", "elbow_controller.anchor_prox_offset_m",
                          "elbow_controller.anchor_dist_along_m", "elbow_controller.anchor_dist_offset_m",
                          "elbow_controller.pulley_radius_m"])?;
        non_negative("elbow_controller.kp_rad_s_per_nm", p.kp_rad_s_per_nm, ">= 0 (rad/s)/N·m")?;
        non_negative("elbow_controller.ki_rad_s2_per_nm", p.ki_rad_s2_per_nm, ">= 0 (rad/s²)/N·m")?;
        non_negative("elbow_controller.kd_s", p.kd_s, ">= 0 s")?;
        positive("elbow_controller.motor_velocity_max_rad_s", p.motor_velocity_max_rad_s, "> 0 rad/s")?;
        positive("elbow_controller.motor_torque_limit_nm", p.motor_torque_limit_nm, "> 0 N·m")?;
        in_range("elbow_controller.velocity_ff_gain", p.velocity_ff_gain, 0.0, 2.0, "0 … 2")?;
        in_range("elbow_controller.gain_fes_initial_hybrid", p.gain_fes_initial_hybrid, 0.0, 1.0, "0 … 1")?;
        in_range("elbow_controller.gain_fes_min", p.gain_fes_min, 0.0, 1.0, "0 … 1")?;
        self.intention_params().validated()?;
        positive("elbow_controller.flexion_duration_s", p.flexion_duration_s, "> 0 s")?;
        non_negative("elbow_controller.flexion_wait_s", p.flexion_wait_s, ">= 0 s")?;
        non_negative("elbow_controller.hold_s", p.hold_s, ">= 0 s")?;
        positive("elbow_controller.extension_duration_s", p.extension_duration_s, "> 0 s")?;
        non_negative("elbow_controller.extension_timeout_s", p.extension_timeout_s, ">= 0 s")?;
        in_range("elbow_controller.break_gravity_fraction", p.break_gravity_fraction, 0.0, 1.0, "in [0, 1]")?;
        in_range("elbow_controller.theta_rest_rad", p.theta_rest_rad, p.theta_min_rad, p.angle_low_rad.min(p.angle_high_rad), "theta_min … angle_low")?;
        in_range("elbow_controller.reach_tol_rad", p.reach_tol_rad, 0.0, 0.5, "0 … 0.5 rad")?;
        positive("elbow_controller.pw_ramp_us_per_s", p.pw_ramp_us_per_s, "> 0 µs/s")?;
        non_negative("elbow_controller.exo_comp_ramp_nm_per_s", p.exo_comp_ramp_nm_per_s, ">= 0 N·m/s")?;
        non_negative("elbow_controller.exo_comp_max_nm", p.exo_comp_max_nm, ">= 0 N·m")?;
        positive("elbow_controller.compensation_timeout_s", p.compensation_timeout_s, "> 0 s")?;
        positive("elbow_controller.qs_velocity_max_rad_s", p.qs_velocity_max_rad_s, "> 0 rad/s")?;
        positive("elbow_controller.qs_accel_max_rad_s2", p.qs_accel_max_rad_s2, "> 0 rad/s²")?;
        non_negative("elbow_controller.accel_filter_tau_s", p.accel_filter_tau_s, ">= 0 s")?;
        in_range("elbow_controller.fatigue_window_s", p.fatigue_window_s, 2.0 * p.dt_s, 10.0, ">= 2 ticks (2 dt) … 10 s")?;
        positive("elbow_controller.fatigue_timeout_s", p.fatigue_timeout_s, "> 0 s")?;
        in_range("elbow_controller.theta_min_rad", p.theta_min_rad, -1.0, 0.0, "-1 … 0 rad")?;
        in_range("elbow_controller.theta_max_rad", p.theta_max_rad, p.angle_high_rad.max(p.angle_low_rad), 3.2, "angle_high … 3.2 rad")?;
        positive("elbow_controller.velocity_fault_rad_s", p.velocity_fault_rad_s, "> 0 rad/s")?;
        non_negative("elbow_controller.velocity_fault_duration_s", p.velocity_fault_duration_s, ">= 0 s")?;
        positive("elbow_controller.load_cell_max_n", p.load_cell_max_n, "> 0 N")?;
        non_negative("elbow_controller.stuck_tol_n", p.stuck_tol_n, ">= 0 N")?;
        positive("elbow_controller.stuck_duration_s", p.stuck_duration_s, "> 0 s")?;
        non_negative("elbow_controller.stuck_motion_rad_s", p.stuck_motion_rad_s, ">= 0 rad/s")?;
        non_negative("elbow_controller.slack_force_n", p.slack_force_n, ">= 0 N")?;
        non_negative("elbow_controller.load_cell_filter_tau_s", p.load_cell_filter_tau_s, ">= 0 s")?;
        in_range("elbow_controller.tension_limit_n", p.tension_limit_n, p.slack_force_n, p.load_cell_max_n, "slack_force_n … load_cell_max_n")?;
        non_negative("elbow_controller.slack_excess_m", p.slack_excess_m, ">= 0 m")?;
        positive("elbow_controller.slack_duration_s", p.slack_duration_s, "> 0 s")?;
        non_negative("elbow_controller.slack_min_ref_nm", p.slack_min_ref_nm, ">= 0 N·m")?;
        positive("elbow_controller.ack_timeout_s", p.ack_timeout_s, "> 0 s")?;
        in_range("elbow_controller.release_velocity_rad_s", p.release_velocity_rad_s, 0.0, p.motor_velocity_max_rad_s, "0 … motor_velocity_max")?;
        non_negative("elbow_controller.release_duration_s", p.release_duration_s, ">= 0 s")?;
        Ok(self)
    }

    /// The intention-detector part.
    pub fn intention_params(&self) -> IntentionParams {
        IntentionParams {
            window_s: self.emg_window_s,
            thr_low_factor: self.thr_low_factor,
            thr_high_factor: self.thr_high_factor,
            angle_low_rad: self.angle_low_rad,
            angle_high_rad: self.angle_high_rad,
        }
    }
}

/// Minimum-jerk trajectory of E-Eq 2.13 (Shadmehr & Wise): θ(t) = θ_i + (θ_f − θ_i)·(10τ³ − 15τ⁴ + 6τ⁵),
/// τ = t/d clamped to [0, 1]. Returns (θ, θ̇, θ̈) in rad, rad/s, rad/s².
#[inline]
pub fn min_jerk(theta_i: f64, theta_f: f64, duration_s: f64, t_s: f64) -> (f64, f64, f64) {
    let d = theta_f - theta_i;
    if !(t_s > 0.0) {
        return (theta_i, 0.0, 0.0);
    }
    if t_s >= duration_s {
        return (theta_f, 0.0, 0.0);
    }
    let x = t_s / duration_s;
    let x2 = x * x;
    let x3 = x2 * x;
    let s = x3 * (10.0 - 15.0 * x + 6.0 * x2);
    let sd = 30.0 * x2 * (1.0 - 2.0 * x + x2) / duration_s;
    let sdd = 60.0 * x * (1.0 - 3.0 * x + 2.0 * x2) / (duration_s * duration_s);
    (theta_i + d * s, d * sd, d * sdd)
}

/// Minimum-jerk shape s(t) ∈ [0, 1] (the normalised E-Eq 2.13), used to ramp out FES in Extension.
#[inline]
pub fn min_jerk_shape(duration_s: f64, t_s: f64) -> f64 {
    min_jerk(0.0, 1.0, duration_s, t_s).0
}

/// E-Eq 2.11: fatigue index k = 1 − τ_m^FES / τ_ref^FES (unclamped; NaN if τ_ref^FES ≤ 0).
#[inline]
pub fn fatigue_index(tau_m_fes_nm: f64, tau_ref_fes_nm: f64) -> f64 {
    if !(tau_ref_fes_nm > 0.0) {
        return f64::NAN;
    }
    1.0 - tau_m_fes_nm / tau_ref_fes_nm
}

/// E-Eq 2.12 with the floor of E-Sec 5.1.3: GainFES(n) = (1 − k)·GainFES(n−1), k clamped to
/// [0, 1]; "when FES is not even able to provide 20 % of the total torque, i.e. muscle fatigue is
/// detected with GainFES equal to 0.2, the hybrid controller sets GainFES = 0 for the following
/// flexion": if fatigue is detected (k > 0) while GainFES(n−1) ≤ `gain_min`, GainFES(n) = 0.
/// No fatigue (k ≤ 0 or NaN) leaves the gain unchanged. GainEXO(n) = 1 − GainFES(n).
#[inline]
pub fn gain_update(gain_prev: f64, k: f64, gain_min: f64) -> f64 {
    if !(k > 0.0) {
        return gain_prev;
    }
    if gain_prev <= gain_min + 1e-12 {
        return 0.0;
    }
    ((1.0 - k.min(1.0)) * gain_prev).clamp(0.0, 1.0)
}

/// Full controller state (Copy). Public fields are read-only diagnostics for recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowControllerState {
    /// Controller time (s).
    pub t_s: f64,
    /// Current phase.
    pub phase: Phase,
    /// Time in the current phase (s).
    pub t_phase_s: f64,
    /// Repetitions started (flexions triggered).
    pub rep: u32,
    /// GainFES of the current repetition (0 in Break).
    pub gain_fes: f64,
    /// GainFES used by the next repetition (E-Eq 2.12).
    pub gain_fes_next: f64,
    /// PW_offset of E-Eq 2.8 (µs).
    pub pw_offset_us: f64,
    /// Target angle θ_ref of the repetition (rad).
    pub theta_ref_rad: f64,
    /// Angle that the intention detector mapped (rad; NaN before the first).
    pub theta_triggered_rad: f64,
    /// Reference-trajectory angle (rad) fed to the Dynamic Arm Module.
    pub theta_d_rad: f64,
    /// Reference-trajectory velocity (rad/s).
    pub theta_d_dot_rad_s: f64,
    /// Reference-trajectory acceleration (rad/s²).
    pub theta_d_ddot_rad_s2: f64,
    /// τ_ref^tot (N·m), E-Eq 2.2.
    pub tau_ref_tot_nm: f64,
    /// τ_ref^FES (N·m), E-Eq 2.3.
    pub tau_ref_fes_nm: f64,
    /// τ_ref^exo (N·m), E-Eq 2.3 (+ Compensation extra).
    pub tau_ref_exo_nm: f64,
    /// τ_m^exo = P(θ)·f (N·m), E-Eq 2.4.
    pub tau_m_exo_nm: f64,
    /// τ_m^FES = m·g·l_c·sin θ − τ_m^exo (N·m), E-Eq 2.10 (valid only when quasi-static).
    pub tau_m_fes_nm: f64,
    /// Last fatigue index k (E-Eq 2.11; NaN before the first estimate).
    pub k_fatigue: f64,
    /// Filtered elbow acceleration estimate (rad/s², recorded; the quasi-static test uses the
    /// window means, see [`ElbowControllerParams::default`]).
    pub theta_ddot_est_rad_s2: f64,
    /// The current fatigue window was accepted as quasi-static (its samples give k).
    pub quasi_static: bool,
    /// Latched fault (None = healthy).
    pub fault: Option<FaultCode>,
    /// Time the fault was latched (s; NaN if none).
    pub fault_t_s: f64,
    /// Last command sent.
    pub command: ElbowCommand,
    /// Compensation: PW at entry (µs).
    pub comp_pw_initial_us: f64,
    /// Compensation: ramped PW (µs).
    pub comp_pw_us: f64,
    /// Compensation: extra exosuit reference (N·m).
    pub comp_exo_extra_nm: f64,
    /// Number of Compensation phases entered (fatigue onset = first).
    pub n_compensations: u32,
    // private-ish working state
    theta_start_rad: f64,
    /// θ_ref of the repetition with its sine (the Compensation reference holds θ_ref).
    angle_ref: ElbowAngle,
    target_override_rad: Option<f64>,
    reached_t_s: f64,
    comp_measuring: bool,
    comp_saturated: bool,
    fat_acc_m: f64,
    fat_acc_ref: f64,
    fat_n: u32,
    /// θ_act and filtered θ̇ at the first sample of the current fatigue window.
    fat_theta0_rad: f64,
    fat_v0_rad_s: f64,
    ext_theta_entry_rad: f64,
    ext_gain_entry: f64,
    ext_pw_entry_us: f64,
    ext_tau_entry_nm: f64,
    ext_exo_extra_nm: f64,
    adm_integral: f64,
    adm_w: f64,
    fast_t_s: f64,
    lc_raw: f64,
    cable_ff_rad_s: f64,
    v_filt: f64,
    lc_filt: f64,
    slack_reel_m: f64,
    slack_len0_m: f64,
    prev_theta_dot: f64,
    has_prev: bool,
    stuck_ref_n: f64,
    stuck_t_s: f64,
    slack_t_s: f64,
    noack_t_s: f64,
    release_t_s: f64,
    release_motor: bool,
    intention: IntentionDetector,
}

/// The controller: validated params + condition + FES curve + state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowController {
    params: ElbowControllerParams,
    condition: Condition,
    curve: FesCurve,
    state: ElbowControllerState,
    /// Gravity torque at θ_rest (E-Eq 2.2 at rest), N·m: where the Extension ramp ends.
    rest_torque_nm: f64,
}

/// Samples of one fatigue window: `fatigue_window_s` in ticks, at least 2 (the window's mean
/// velocity and acceleration need a time span).
fn fat_window_n(p: &ElbowControllerParams) -> u32 {
    (crate::math::ceil(p.fatigue_window_s / p.dt_s - 1e-9) as u32).max(2)
}

impl ElbowController {
    /// New controller in Break at t = 0 with the calibrated FES curve (E-Eq 2.6 coefficients).
    pub fn new(params: ElbowControllerParams, condition: Condition, curve: FesCurve) -> Result<Self, ParamError> {
        let params = params.validated()?;
        let intention = IntentionDetector::new(params.intention_params())?;
        let g0 = Self::initial_gain(&params, condition);
        let state = ElbowControllerState {
            t_s: 0.0,
            phase: Phase::Break,
            t_phase_s: 0.0,
            rep: 0,
            gain_fes: 0.0,
            gain_fes_next: g0,
            pw_offset_us: 0.0,
            theta_ref_rad: f64::NAN,
            theta_triggered_rad: f64::NAN,
            theta_d_rad: 0.0,
            theta_d_dot_rad_s: 0.0,
            theta_d_ddot_rad_s2: 0.0,
            tau_ref_tot_nm: 0.0,
            tau_ref_fes_nm: 0.0,
            tau_ref_exo_nm: 0.0,
            tau_m_exo_nm: 0.0,
            tau_m_fes_nm: 0.0,
            k_fatigue: f64::NAN,
            theta_ddot_est_rad_s2: 0.0,
            quasi_static: false,
            fault: None,
            fault_t_s: f64::NAN,
            command: ElbowCommand { stim_frequency_hz: params.stim_frequency_hz, ..ElbowCommand::OFF },
            comp_pw_initial_us: 0.0,
            comp_pw_us: 0.0,
            comp_exo_extra_nm: 0.0,
            n_compensations: 0,
            theta_start_rad: 0.0,
            angle_ref: ElbowAngle::new(f64::NAN),
            target_override_rad: None,
            reached_t_s: f64::NAN,
            comp_measuring: false,
            comp_saturated: false,
            fat_acc_m: 0.0,
            fat_acc_ref: 0.0,
            fat_n: 0,
            fat_theta0_rad: 0.0,
            fat_v0_rad_s: 0.0,
            ext_theta_entry_rad: 0.0,
            ext_gain_entry: 0.0,
            ext_pw_entry_us: 0.0,
            ext_tau_entry_nm: 0.0,
            ext_exo_extra_nm: 0.0,
            adm_integral: 0.0,
            adm_w: 0.0,
            fast_t_s: 0.0,
            lc_raw: 0.0,
            cable_ff_rad_s: 0.0,
            v_filt: 0.0,
            lc_filt: 0.0,
            slack_reel_m: 0.0,
            slack_len0_m: 0.0,
            prev_theta_dot: 0.0,
            has_prev: false,
            stuck_ref_n: f64::NAN,
            stuck_t_s: 0.0,
            slack_t_s: 0.0,
            noack_t_s: 0.0,
            release_t_s: 0.0,
            release_motor: false,
            intention,
        };
        let rest_torque_nm = params.arm.inverse_dynamics_nm(&ElbowAngle::new(params.theta_rest_rad), 0.0);
        Ok(Self { params, condition, curve, state, rest_torque_nm })
    }

    fn initial_gain(p: &ElbowControllerParams, c: Condition) -> f64 {
        match c {
            Condition::Exo => 0.0,
            Condition::Fes => 1.0,
            Condition::Hybrid => p.gain_fes_initial_hybrid,
        }
    }

    /// Parameters.
    pub fn params(&self) -> &ElbowControllerParams { &self.params }
    /// Condition.
    pub fn condition(&self) -> Condition { self.condition }
    /// FES curve in use.
    pub fn curve(&self) -> &FesCurve { &self.curve }
    /// State (diagnostics).
    pub fn state(&self) -> &ElbowControllerState { &self.state }
    /// Thresholds (Thr_60, Thr_90) of the current Break (NaN until the baseline is complete).
    pub fn thresholds(&self) -> (f64, f64) { (self.state.intention.thr_low, self.state.intention.thr_high) }

    /// Replace the FES curve (after a new calibration). Resets PW_offset to 0 (the new curve
    /// describes the current muscle).
    pub fn set_fes_curve(&mut self, curve: FesCurve) {
        self.curve = curve;
        self.state.pw_offset_us = 0.0;
    }

    /// Use `theta_rad` as θ_ref of the next triggered repetitions instead of the detected angle
    /// (the thesis' protocol: "θ_ref was set equal to the predefined angle", E-Sec 3.1); `None`
    /// uses the detected angle. The detected one is still reported in the Intention event.
    pub fn set_target_override(&mut self, theta_rad: Option<f64>) {
        self.state.target_override_rad = theta_rad.filter(|x| x.is_finite());
    }

    /// Clear a latched fault and return to Break (a deliberate operator action).
    pub fn reset_fault(&mut self) -> EventBuf {
        let mut ev = EventBuf::new();
        if self.state.fault.is_some() {
            self.state.fault = None;
            self.state.fault_t_s = f64::NAN;
            self.enter(Phase::Break, &mut ev);
        }
        ev
    }

    fn enter(&mut self, to: Phase, ev: &mut EventBuf) {
        let s = &mut self.state;
        let from = s.phase;
        s.phase = to;
        s.t_phase_s = 0.0;
        ev.push(s.t_s, EventKind::Phase { from, to });
        match to {
            Phase::Break => {
                s.intention.reset();
                s.gain_fes = 0.0;
                s.comp_exo_extra_nm = 0.0;
            }
            Phase::Flexion => {
                s.rep += 1;
                s.gain_fes = s.gain_fes_next;
                s.reached_t_s = f64::NAN;
                s.fat_acc_m = 0.0;
                s.fat_acc_ref = 0.0;
                s.fat_n = 0;
                s.quasi_static = false;
                s.comp_exo_extra_nm = 0.0;
            }
            Phase::Compensation => {
                s.n_compensations += 1;
                s.comp_pw_initial_us = s.command.pw_us;
                s.comp_pw_us = s.command.pw_us;
                s.comp_exo_extra_nm = 0.0;
                s.comp_saturated = false;
                s.comp_measuring = self.condition != Condition::Exo && s.gain_fes > 0.0;
            }
            Phase::Extension => {}
            Phase::Fault => {
                s.release_t_s = 0.0;
                s.release_motor = s.command.motor_enabled;
            }
        }
    }

    fn motor_available(&self) -> bool {
        self.condition != Condition::Fes
    }

    /// Stage 2: estimates (θ̇ and θ̈ filters, E-Eq 2.4, E-Eq 2.10) at this step's angle and
    /// cable path.
    #[inline]
    fn estimate(&mut self, o: &ElbowObs, angle: &ElbowAngle, path: &CablePath) {
        let p = &self.params;
        let dt = p.dt_s;
        let s = &mut self.state;
        let alpha = dt / (p.accel_filter_tau_s + dt);
        if !s.has_prev {
            s.v_filt = o.theta_dot_rad_s;
        }
        let v_prev = s.v_filt;
        s.v_filt += alpha * (o.theta_dot_rad_s - s.v_filt);
        // on the first tick v_filt = v_prev = θ̇ (finite here), so this is the +0 of a start at rest
        let a_raw = (s.v_filt - v_prev) / dt;
        s.prev_theta_dot = o.theta_dot_rad_s;
        s.has_prev = true;
        s.theta_ddot_est_rad_s2 += alpha * (a_raw - s.theta_ddot_est_rad_s2);
        s.lc_raw = o.load_cell_n;
        s.tau_m_exo_nm = path.moment_arm_m * o.load_cell_n; // E-Eq 2.4
        s.cable_ff_rad_s = path.moment_arm_m * o.theta_dot_rad_s / p.cable.pulley_radius_m;
        s.tau_m_fes_nm = p.arm.inverse_dynamics_nm(angle, 0.0) - s.tau_m_exo_nm; // E-Eq 2.10 (θ̈ = 0)
    }

    /// One sample of the fatigue window (E-Eq 2.10–2.11): consecutive windows of
    /// `fatigue_window_s`, each accepted as quasi-static when its mean velocity Δθ/W and mean
    /// acceleration Δθ̇_f/W are within the bounds (see [`ElbowControllerParams::default`] for why
    /// means); a rejected window starts over. An accepted window is kept until the repetition's
    /// fatigue is computed. Samples need τ_ref^FES > 0 (E-Eq 2.11 divides by it).
    #[inline]
    fn accumulate_fatigue(&mut self, theta: f64) {
        let p = &self.params;
        let s = &mut self.state;
        if s.quasi_static {
            return;
        }
        if !(s.tau_ref_fes_nm > 0.0) {
            s.fat_n = 0;
            return;
        }
        if s.fat_n == 0 {
            s.fat_acc_m = 0.0;
            s.fat_acc_ref = 0.0;
            s.fat_theta0_rad = theta;
            s.fat_v0_rad_s = s.v_filt;
        }
        s.fat_acc_m += s.tau_m_fes_nm;
        s.fat_acc_ref += s.tau_ref_fes_nm;
        s.fat_n += 1;
        let n = fat_window_n(p);
        if s.fat_n >= n {
            let span_s = (n - 1) as f64 * p.dt_s; // the window spans n − 1 ticks
            let mean_v = (theta - s.fat_theta0_rad) / span_s;
            let mean_a = (s.v_filt - s.fat_v0_rad_s) / span_s;
            if mean_v.abs() < p.qs_velocity_max_rad_s && mean_a.abs() < p.qs_accel_max_rad_s2 {
                s.quasi_static = true;
            } else {
                s.fat_n = 0;
            }
        }
    }

    /// Compute k and the next gain from the accumulated quasi-static samples (E-Eq 2.11–2.12).
    fn finish_fatigue(&mut self, ev: &mut EventBuf) {
        let p = &self.params;
        let s = &mut self.state;
        s.comp_measuring = false;
        if !s.quasi_static {
            // no accepted window (a partial or rejected one is not quasi-static)
            ev.push(s.t_s, EventKind::FatigueNotMeasured);
            return;
        }
        let n = s.fat_n as f64;
        let (m, r) = (s.fat_acc_m / n, s.fat_acc_ref / n);
        let k = fatigue_index(m, r);
        s.k_fatigue = k;
        ev.push(s.t_s, EventKind::Fatigue { k, tau_m_fes_nm: m, tau_ref_fes_nm: r });
        if self.condition == Condition::Hybrid {
            let old = s.gain_fes;
            let new = gain_update(old, k, p.gain_fes_min);
            s.gain_fes_next = new;
            ev.push(s.t_s, EventKind::GainUpdate { gain_fes_old: old, gain_fes_new: new });
        }
    }

    fn finish_compensation(&mut self, ev: &mut EventBuf) {
        if self.state.comp_measuring {
            self.finish_fatigue(ev);
        }
        let s = &mut self.state;
        let delta = s.comp_pw_us - s.comp_pw_initial_us;
        if self.condition != Condition::Exo && s.tau_ref_fes_nm > 0.0 && delta > 0.0 {
            let inc = self.curve.pw_offset_from_delta_us(delta, s.tau_ref_fes_nm); // E-Eq 2.14
            s.pw_offset_us = (s.pw_offset_us + inc).clamp(0.0, PW_LIMIT_US);
            ev.push(s.t_s, EventKind::PwOffset { delta_pw_us: delta, pw_offset_us: s.pw_offset_us });
        }
    }

    /// References of the target `angle` moving at θ̇_d, θ̈_d: τ_ref^tot of E-Eq 2.2 split by
    /// GainFES (E-Eq 2.3).
    #[inline]
    fn set_refs(&mut self, angle: &ElbowAngle, theta_dot: f64, theta_ddot: f64, gain_fes: f64) {
        let tau = self.params.arm.inverse_dynamics_nm(angle, theta_ddot); // E-Eq 2.2
        let s = &mut self.state;
        s.theta_d_rad = angle.theta_rad;
        s.theta_d_dot_rad_s = theta_dot;
        s.theta_d_ddot_rad_s2 = theta_ddot;
        s.tau_ref_tot_nm = tau;
        s.tau_ref_fes_nm = gain_fes * tau; // E-Eq 2.3
        s.tau_ref_exo_nm = (1.0 - gain_fes) * tau;
    }

    /// Stage 3–5: state machine, references and PW at the measured `angle` (θ = 0 if it is not
    /// finite, then the phase is Fault). Returns the PW (µs, unclamped).
    #[inline]
    fn state_machine(&mut self, angle: &ElbowAngle, o: &ElbowObs, ev: &mut EventBuf) -> f64 {
        let theta = angle.theta_rad;
        match self.state.phase {
            Phase::Fault => {
                self.set_refs(angle, 0.0, 0.0, 0.0);
                self.state.tau_ref_exo_nm = 0.0;
                0.0
            }
            Phase::Break => {
                // exosuit compensates gravity at the actual angle (E-Sec 2.2.4; θ̈ term omitted:
                // measured acceleration would feed back into the reference), the fraction
                // `break_gravity_fraction` of it (see there)
                self.set_refs(angle, 0.0, 0.0, 0.0);
                self.state.tau_ref_exo_nm *= self.params.break_gravity_fraction;
                if let Some(it) = self.state.intention.step(o.emg, o.emg_valid, self.params.dt_s) {
                    let target = self.state.target_override_rad.unwrap_or(it.angle_rad);
                    let target = target.clamp(self.params.theta_rest_rad, self.params.theta_max_rad);
                    let s = &mut self.state;
                    s.theta_triggered_rad = it.angle_rad;
                    s.theta_ref_rad = target;
                    s.angle_ref = ElbowAngle::new(target);
                    s.theta_start_rad = theta;
                    ev.push(s.t_s, EventKind::Intention { triggered_rad: it.angle_rad, target_rad: target, peak: it.peak, emg_mean: it.emg_mean });
                    self.enter(Phase::Flexion, ev);
                }
                0.0
            }
            Phase::Flexion => self.flexion_tick(theta, ev),
            Phase::Compensation => self.compensation_tick(theta, ev),
            Phase::Extension => self.extension_tick(theta, ev),
        }
    }

    /// Flexion: minimum-jerk reference (E-Eq 2.13), PW by E-Eq 2.8, the exits to Extension and
    /// Compensation (see the module docs).
    #[inline]
    fn flexion_tick(&mut self, theta: f64, ev: &mut EventBuf) -> f64 {
        let p = &self.params;
        let (duration, wait, hold, tol, half) = (p.flexion_duration_s, p.flexion_wait_s, p.hold_s, p.reach_tol_rad, 0.5 * p.dt_s);
        let t = self.state.t_phase_s;
        let theta_ref = self.state.theta_ref_rad;
        let (th, thd, thdd) = min_jerk(self.state.theta_start_rad, theta_ref, duration, t); // E-Eq 2.13
        self.set_refs(&ElbowAngle::new(th), thd, thdd, self.state.gain_fes);
        let pw = self.fes_pw();
        if theta >= theta_ref {
            // "Whenever the actual angle θ_act overcomes θ_ref, the state machine enters
            // into the Extension phase" (E-Fig 2.9): also during the trajectory.
            self.begin_extension(theta, pw, ev);
        } else if t >= duration - half {
            self.accumulate_fatigue(theta);
            let reached = theta >= theta_ref - tol;
            if reached && self.state.reached_t_s.is_nan() {
                self.state.reached_t_s = t;
            }
            if !self.state.reached_t_s.is_nan() && t - self.state.reached_t_s >= hold - half {
                self.begin_extension(theta, pw, ev);
            } else if self.state.reached_t_s.is_nan() && t >= duration + wait - half {
                self.state.command.pw_us = clamp_pw_us(pw);
                self.enter(Phase::Compensation, ev);
            }
        }
        pw
    }

    /// Compensation: fatigue estimate (E-Eq 2.10–2.12), PW ramp or exosuit takeover, PW offset
    /// (E-Eq 2.14) on reaching θ_ref − tol or at the timeout.
    #[inline]
    fn compensation_tick(&mut self, theta: f64, ev: &mut EventBuf) -> f64 {
        let half = 0.5 * self.params.dt_s;
        let g = self.state.gain_fes;
        let angle_ref = self.state.angle_ref;
        self.set_refs(&angle_ref, 0.0, 0.0, g);
        let t = self.state.t_phase_s;
        if self.state.comp_measuring {
            self.accumulate_fatigue(theta);
            if self.state.quasi_static || t >= self.params.fatigue_timeout_s - half {
                self.finish_fatigue(ev);
            }
        } else {
            let fes_used = self.condition != Condition::Exo && g > 0.0;
            let p = &self.params;
            let s = &mut self.state;
            if fes_used && !s.comp_saturated {
                s.comp_pw_us += p.pw_ramp_us_per_s * p.dt_s;
                if s.comp_pw_us >= self.curve.pw_max_us() {
                    s.comp_pw_us = self.curve.pw_max_us();
                    s.comp_saturated = true;
                    ev.push(s.t_s, EventKind::PwSaturated);
                }
            } else if self.condition != Condition::Fes {
                s.comp_exo_extra_nm = (s.comp_exo_extra_nm + p.exo_comp_ramp_nm_per_s * p.dt_s).min(p.exo_comp_max_nm);
            }
        }
        self.state.tau_ref_exo_nm += self.state.comp_exo_extra_nm;
        let pw = if self.condition == Condition::Exo || g <= 0.0 { 0.0 } else { self.state.comp_pw_us };
        if theta >= self.state.theta_ref_rad - self.params.reach_tol_rad {
            self.finish_compensation(ev);
            self.begin_extension(theta, pw, ev);
        } else if t >= self.params.compensation_timeout_s - half {
            ev.push(self.state.t_s, EventKind::TargetNotReached);
            self.finish_compensation(ev);
            self.begin_extension(theta, pw, ev);
        }
        pw
    }

    /// Extension: "the stimulation is gradually reduced ramping down the PW and the Bowden cable
    /// tension is progressively released" (E-Sec 2.2.4): the total torque reference falls
    /// monotonically (minimum-jerk shape) from its value at entry to the gravity torque at θ_rest;
    /// PW ramps linearly to 0 and the exosuit takes over FES's share.
    #[inline]
    fn extension_tick(&mut self, theta: f64, ev: &mut EventBuf) -> f64 {
        let p = &self.params;
        let half = 0.5 * p.dt_s;
        let d = p.extension_duration_s;
        let tau_rest = self.rest_torque_nm;
        let mgl = p.arm.mass_kg * p.arm.gravity_m_per_s2 * p.arm.lc_m;
        let st = &mut self.state;
        let t = st.t_phase_s;
        let sh = min_jerk_shape(d, t);
        let tau_d = st.ext_tau_entry_nm * (1.0 - sh) + tau_rest * sh;
        st.theta_d_rad = crate::math::asin((tau_d / mgl).clamp(-1.0, 1.0)); // static equilibrium of τ_d
        let lin = (1.0 - t / d).clamp(0.0, 1.0);
        let g = st.ext_gain_entry * lin;
        st.theta_d_dot_rad_s = 0.0;
        st.theta_d_ddot_rad_s2 = 0.0;
        st.tau_ref_tot_nm = tau_d;
        st.tau_ref_fes_nm = g * tau_d;
        st.tau_ref_exo_nm = (1.0 - g) * tau_d + st.ext_exo_extra_nm * (1.0 - sh);
        let pw = st.ext_pw_entry_us * lin;
        let (rest_reached, timeout) = (p.theta_rest_rad + p.reach_tol_rad, d + p.extension_timeout_s - half);
        if t >= d - half && theta <= rest_reached {
            self.enter(Phase::Break, ev);
            return 0.0;
        } else if t >= timeout {
            ev.push(self.state.t_s, EventKind::ExtensionTimeout);
            self.enter(Phase::Break, ev);
            return 0.0;
        }
        pw
    }

    /// FES charge module: E-Eq 2.8 for the current τ_ref^FES (0 in the Exo condition).
    #[inline]
    fn fes_pw(&self) -> f64 {
        if self.condition == Condition::Exo {
            return 0.0;
        }
        self.curve.pw_for_torque_us(self.state.tau_ref_fes_nm, self.state.pw_offset_us)
    }

    fn begin_extension(&mut self, theta: f64, pw_now: f64, ev: &mut EventBuf) {
        let arm = self.params.arm;
        let tau_ref_exo_now = self.state.tau_ref_exo_nm;
        let g = self.state.gain_fes;
        // start of the torque ramp: the gravity torque at the target or, if the arm overshot
        // beyond it, at the actual angle (whichever is smaller), so the release never asks for
        // more torque than holding the arm where it is; PW and τ_ref^exo stay continuous
        let hold = |th: f64| arm.inverse_dynamics_nm(&ElbowAngle::new(th), 0.0);
        let tau0 = hold(self.state.theta_ref_rad).min(hold(theta)).max(0.0);
        self.enter(Phase::Extension, ev);
        let s = &mut self.state;
        s.ext_tau_entry_nm = tau0;
        s.ext_theta_entry_rad = theta;
        s.ext_gain_entry = if self.condition == Condition::Exo { 0.0 } else { g };
        s.ext_pw_entry_us = if self.condition == Condition::Exo { 0.0 } else { clamp_pw_us(pw_now) };
        s.ext_exo_extra_nm = tau_ref_exo_now - (1.0 - s.ext_gain_entry) * tau0;
    }

    /// Stage 6: PID admittance (E-Eq 2.5), backward-Euler discretisation of
    /// K_d·ẇ + w = K_p·e + K_i·∫e, integral clamped so that |K_i·∫e| ≤ w_max (anti-windup),
    /// plus the cable take-up feedforward `velocity_ff_gain`·P(θ)·θ̇/r_pulley.
    /// Cable guards (chosen): with the filtered tension below `slack_force_n` the command and the
    /// integral are kept ≥ 0 (a slack cable is never paid out further); above `tension_limit_n`
    /// they are kept ≤ 0 (no further reeling in, e.g. near the flexion end stop where P(θ) is small).
    ///
    /// Returns a value in [−w_max, w_max] or NaN (a non-finite reference that no guard caught).
    #[inline]
    fn admittance(&mut self) -> f64 {
        let p = &self.params;
        let s = &mut self.state;
        let w_max = p.motor_velocity_max_rad_s;
        s.adm_w = s.adm_w.clamp(-w_max, w_max);
        let e = s.tau_ref_exo_nm - s.tau_m_exo_nm;
        s.adm_integral = if p.ki_rad_s2_per_nm > 0.0 {
            let limit = w_max / p.ki_rad_s2_per_nm;
            (s.adm_integral + e * p.dt_s).clamp(-limit, limit)
        } else {
            0.0
        };
        // cable guards: never pay out a slack cable (the integrator would otherwise keep
        // unwinding it after a fast arm drop), never reel in above the tension limit
        // (raw or filtered reading: whichever is the more cautious; `a < x || b < x` is
        // `min(a, b) < x` including NaN readings, which `f64::min` skips)
        let slack = s.lc_raw < p.slack_force_n || s.lc_filt < p.slack_force_n;
        let over = s.lc_raw > p.tension_limit_n || s.lc_filt > p.tension_limit_n;
        if slack {
            s.adm_integral = s.adm_integral.max(0.0);
        }
        if over {
            s.adm_integral = s.adm_integral.min(0.0);
        }
        let u = p.kp_rad_s_per_nm * e + p.ki_rad_s2_per_nm * s.adm_integral;
        s.adm_w += p.dt_s / (p.kd_s + p.dt_s) * (u - s.adm_w);
        let mut w = (s.adm_w + p.velocity_ff_gain * s.cable_ff_rad_s).clamp(-w_max, w_max);
        if slack {
            w = w.max(0.0);
        }
        if over {
            w = w.min(0.0);
        }
        w
    }

    /// The admittance with the motor off: integrator and filter reset.
    #[inline]
    fn admittance_off(&mut self) {
        self.state.adm_integral = 0.0;
        self.state.adm_w = 0.0;
    }

    /// One control tick: sensor readings in, commands (and this tick's events) out.
    #[inline]
    pub fn step(&mut self, obs: &ElbowObs) -> ElbowStep {
        let mut events = EventBuf::new();
        let command = self.step_into(obs, &mut events);
        ElbowStep { command, events }
    }

    /// [`Self::step`] writing this tick's events into a caller-owned buffer (cleared first), so a
    /// fixed-rate loop neither rebuilds nor copies the buffer every tick. Returns the commands.
    #[inline]
    pub fn step_into(&mut self, obs: &ElbowObs, events: &mut EventBuf) -> ElbowCommand {
        events.clear();
        let ev = events;
        // kinematics of the measured angle, once per step (NaN for a non-finite angle)
        let angle = ElbowAngle::new(obs.theta_rad);
        let path = self.params.cable.path(&angle);
        let dt = self.params.dt_s;
        self.state.t_s += dt;
        self.state.t_phase_s += dt;
        // 1. supervisor input checks
        if self.state.fault.is_none() {
            self.check_inputs(obs, path.length_m, ev);
        }
        // 2. estimation (only with finite inputs)
        if self.state.fault != Some(FaultCode::NonFiniteInput) {
            self.estimate(obs, &angle, &path);
        }
        // 3–5. state machine, Dynamic Arm Module, assistance split, FES charge module
        // (a non-finite angle has latched the fault: the Fault references use θ = 0)
        let pw = if obs.theta_rad.is_finite() {
            self.state_machine(&angle, obs, ev)
        } else if self.state.phase == Phase::Fault {
            self.state_machine(&ElbowAngle::new(0.0), obs, ev)
        } else {
            0.0
        };
        let cmd = self.command(pw);
        self.state.command = cmd;
        cmd
    }

    /// Stages 6–7: exosuit controller and the output limits. The outputs are within their limits
    /// by construction: PW clamped here, |w_r| ≤ w_max by the admittance (or the pay-out velocity,
    /// validated ≤ w_max), the torque limit is the parameter or 0; only a NaN velocity is left to
    /// catch.
    #[inline]
    fn command(&mut self, pw: f64) -> ElbowCommand {
        let p = &self.params;
        let motor = self.motor_available();
        let mut cmd = ElbowCommand {
            pw_us: if self.condition == Condition::Exo { 0.0 } else { clamp_pw_us(pw) },
            stim_frequency_hz: p.stim_frequency_hz,
            motor_velocity_rad_s: 0.0,
            motor_torque_limit_nm: p.motor_torque_limit_nm,
            motor_enabled: motor,
        };
        if self.state.phase == Phase::Fault {
            // safe state: no stimulation, release the cable, then zero torque
            cmd.pw_us = 0.0;
            let s = &mut self.state;
            if s.release_motor && s.release_t_s < p.release_duration_s - 0.5 * p.dt_s {
                s.release_t_s += p.dt_s;
                cmd.motor_velocity_rad_s = -p.release_velocity_rad_s;
                cmd.motor_enabled = true;
            } else {
                cmd.motor_enabled = false;
                cmd.motor_torque_limit_nm = 0.0;
            }
            self.admittance_off();
        } else if motor {
            let w = self.admittance();
            cmd.motor_velocity_rad_s = if w.is_nan() { 0.0 } else { w };
        } else {
            self.admittance_off();
            cmd.motor_torque_limit_nm = 0.0;
        }
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctl(cond: Condition) -> ElbowController {
        ElbowController::new(ElbowControllerParams::default(), cond, FesCurve::default()).unwrap()
    }

    #[test]
    fn min_jerk_endpoints_and_peak_velocity() {
        let (a, b, d) = (0.2, 1.6, 3.0);
        let (th0, v0, a0) = min_jerk(a, b, d, 0.0);
        let (th1, v1, a1) = min_jerk(a, b, d, d);
        assert_eq!((th0, v0, a0), (a, 0.0, 0.0));
        assert_eq!((th1, v1, a1), (b, 0.0, 0.0));
        let (thm, vm, am) = min_jerk(a, b, d, d / 2.0);
        assert!((thm - 0.5 * (a + b)).abs() < 1e-12);
        assert!((vm - 1.875 * (b - a) / d).abs() < 1e-12);
        assert!(am.abs() < 1e-12);
        // derivatives against finite differences
        let h = 1e-6;
        for i in 1..30 {
            let t = d * i as f64 / 30.0;
            let (_, v, acc) = min_jerk(a, b, d, t);
            let fd = (min_jerk(a, b, d, t + h).0 - min_jerk(a, b, d, t - h).0) / (2.0 * h);
            let fdd = (min_jerk(a, b, d, t + h).1 - min_jerk(a, b, d, t - h).1) / (2.0 * h);
            assert!((v - fd).abs() < 1e-6 && (acc - fdd).abs() < 1e-6);
        }
    }

    #[test]
    fn moment_arm_is_minus_dl_dtheta() {
        let p = ElbowControllerParams::default();
        let h = 1e-6;
        for i in 0..30 {
            let th = 0.1 * i as f64;
            let fd = -(p.cable.length_m(th + h) - p.cable.length_m(th - h)) / (2.0 * h);
            assert!((p.cable.moment_arm_m(th) - fd).abs() < 1e-7, "θ {th}");
        }
        assert!(p.cable.moment_arm_m(0.0) > 0.0);
    }

    #[test]
    fn gain_update_by_hand() {
        // E-Eq 2.12: (1 − k)·G
        assert!((gain_update(0.8, 0.25, 0.2) - 0.6).abs() < 1e-12);
        assert!((gain_update(0.6, 0.1, 0.2) - 0.54).abs() < 1e-12);
        assert_eq!(gain_update(0.8, 0.0, 0.2), 0.8);
        assert_eq!(gain_update(0.8, -0.3, 0.2), 0.8);
        assert_eq!(gain_update(0.2, 0.05, 0.2), 0.0); // fatigue at GainFES = 0.2 → 0
        assert_eq!(gain_update(0.15, 0.5, 0.2), 0.0);
        assert_eq!(gain_update(0.5, 1.5, 0.2), 0.0);
        assert!((fatigue_index(1.5, 2.0) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn commands_bounded_on_garbage() {
        let mut c = ctl(Condition::Hybrid);
        let vals = [f64::NAN, f64::INFINITY, -1e9, 1e9, 0.5, -0.5];
        for (i, &v) in vals.iter().enumerate() {
            let o = ElbowObs { theta_rad: v, theta_dot_rad_s: vals[(i + 1) % 6], load_cell_n: vals[(i + 2) % 6], ..Default::default() };
            let cmd = c.step(&o).command;
            assert!(cmd.pw_us.is_finite() && (0.0..=500.0).contains(&cmd.pw_us));
            assert!(cmd.motor_velocity_rad_s.abs() <= c.params().motor_velocity_max_rad_s);
            assert!(cmd.motor_torque_limit_nm <= c.params().motor_torque_limit_nm);
        }
        assert_eq!(c.state().fault, Some(FaultCode::NonFiniteInput));
        assert_eq!(c.state().command.pw_us, 0.0);
    }

    /// Drive the controller with an idealised plant: the arm follows whatever fraction of the
    /// reference the FES "can" deliver (`fes_eff`), the exosuit part is tracked exactly.
    fn drive(c: &mut ElbowController, fes_eff: f64, t_end: f64, contraction_at: f64, peak: f64) -> (Vec<ElbowEvent>, Vec<(f64, Phase)>) {
        let p = *c.params();
        let mgl = p.arm.mass_kg * p.arm.gravity_m_per_s2 * p.arm.lc_m;
        let mut theta = p.theta_rest_rad;
        let mut evs = Vec::new();
        let mut phases = Vec::new();
        let n = (t_end / p.dt_s) as usize;
        let mut last_phase = Phase::Break;
        for i in 0..n {
            let t = i as f64 * p.dt_s;
            let s = *c.state();
            // plant: first-order approach to the angle whose gravity torque equals the delivered torque
            let delivered_fes = fes_eff * if s.command.pw_us > 0.0 { c.curve().torque_nm(s.command.pw_us) } else { 0.0 };
            let exo = if s.command.motor_enabled { s.tau_ref_exo_nm.max(0.0) } else { 0.0 };
            let tau = (delivered_fes + exo).min(0.999 * mgl);
            let eq = crate::math::asin((tau / mgl).max(0.0));
            let theta_new = theta + (eq - theta) * (p.dt_s / 0.3);
            let theta_dot = (theta_new - theta) / p.dt_s;
            theta = theta_new;
            let tension = exo / p.cable.moment_arm_m(theta).max(1e-3) + 5.0 * crate::math::sin(50.0 * t);
            let tc = t - contraction_at;
            let emg = 10.0 + if (0.0..1.0).contains(&tc) { peak * crate::math::sin(core::f64::consts::PI * tc) } else { 0.0 };
            let valid = s.command.pw_us == 0.0 && s.phase == Phase::Break;
            let o = ElbowObs { theta_rad: theta, theta_dot_rad_s: theta_dot, load_cell_n: tension.max(0.0), emg, emg_valid: valid, stim_ack: true, ..Default::default() };
            let out = c.step(&o);
            evs.extend_from_slice(out.events.as_slice());
            if c.state().phase != last_phase {
                last_phase = c.state().phase;
                phases.push((c.state().t_s, last_phase));
            }
        }
        (evs, phases)
    }

    #[test]
    fn state_machine_cycle_without_compensation() {
        let mut c = ctl(Condition::Exo);
        let (_evs, phases) = drive(&mut c, 1.0, 16.0, 3.0, 9.0);
        let seq: Vec<Phase> = phases.iter().map(|x| x.1).collect();
        assert_eq!(&seq[..3], &[Phase::Flexion, Phase::Extension, Phase::Break], "{phases:?}");
        assert!(c.state().theta_triggered_rad > 1.5); // 10 + 9 > 1.7·10 → 90°
        let flex = phases[1].0 - phases[0].0;
        assert!(flex >= 3.0 - 1e-9 && flex <= 4.0 + 1e-9, "flexion lasted {flex}");
        let ext = phases[2].0 - phases[1].0;
        assert!(ext >= 3.0 - 1e-9 && ext <= 5.0 + 1e-9, "extension lasted {ext}");
    }

    #[test]
    fn compensation_when_fes_is_weak() {
        let mut c = ctl(Condition::Hybrid);
        c.set_target_override(Some(60f64.to_radians()));
        let (evs, phases) = drive(&mut c, 0.5, 30.0, 3.0, 4.0);
        let seq: Vec<Phase> = phases.iter().map(|x| x.1).collect();
        assert_eq!(&seq[..4], &[Phase::Flexion, Phase::Compensation, Phase::Extension, Phase::Break], "{phases:?}");
        let wait = phases[1].0 - phases[0].0;
        assert!((wait - 4.0).abs() < 2e-3, "entered Compensation after {wait}");
        let k = evs.iter().find_map(|e| if let EventKind::Fatigue { k, .. } = e.kind { Some(k) } else { None }).unwrap();
        assert!(k > 0.0 && k < 1.0, "k {k}");
        let g = evs.iter().find_map(|e| if let EventKind::GainUpdate { gain_fes_new, .. } = e.kind { Some(gain_fes_new) } else { None }).unwrap();
        assert!((g - (1.0 - k) * 0.8).abs() < 1e-12);
        assert!(c.state().pw_offset_us > 0.0);
    }

    /// FES condition with a scripted arm: at rest until the intention trigger (EMG contraction at
    /// 3 s), then `arm(t since trigger)` → (θ, θ̇). No cable tension, so τ_m^FES = m·g·l_c·sin θ.
    /// Returns the events.
    fn drive_scripted(c: &mut ElbowController, t_end: f64, arm: impl Fn(f64) -> (f64, f64)) -> Vec<ElbowEvent> {
        let p = *c.params();
        let mut evs = Vec::new();
        let mut t_trigger = f64::NAN;
        for i in 0..(t_end / p.dt_s) as usize {
            let t = i as f64 * p.dt_s;
            let (theta, theta_dot) = if t_trigger.is_nan() { (p.theta_rest_rad, 0.0) } else { arm(t - t_trigger) };
            let tc = t - 3.0;
            let emg = 10.0 + if (0.0..1.0).contains(&tc) { 4.0 * crate::math::sin(core::f64::consts::PI * tc) } else { 0.0 };
            let s = *c.state();
            let valid = s.command.pw_us == 0.0 && s.phase == Phase::Break;
            let o = ElbowObs { theta_rad: theta, theta_dot_rad_s: theta_dot, emg, emg_valid: valid, stim_ack: true, ..Default::default() };
            let out = c.step(&o);
            evs.extend_from_slice(out.events.as_slice());
            if t_trigger.is_nan() && c.state().phase == Phase::Flexion {
                t_trigger = t + p.dt_s;
            }
        }
        evs
    }

    /// Scripted arm of the fatigue-window tests: a 2-s rise from θ_rest to 40° (short of the 60°
    /// target), then `hold(t − 2 s)`.
    fn stall_at_40(hold: impl Fn(f64) -> (f64, f64)) -> impl Fn(f64) -> (f64, f64) {
        move |t: f64| {
            let (th0, th1) = (10f64.to_radians(), 40f64.to_radians());
            if t < 2.0 {
                let (th, thd, _) = min_jerk(th0, th1, 2.0, t);
                (th, thd)
            } else {
                let (d, dd) = hold(t - 2.0);
                (th1 + d, dd)
            }
        }
    }

    /// A stalled arm that wobbles (2 Hz, ±0.01 rad: peak |θ̇| 0.126 rad/s, above the 0.05 rad/s
    /// bound at every instant but in ≈ 40 % of the cycle) is quasi-static *on average*: k must be
    /// that of the mean of sin θ over whole cycles, sin θ_s·J0(A) (Bessel; J0(0.01) = 1 − 2.5e-5),
    /// against sin θ_ref. A drifting arm (0.1 rad/s) never is: no k.
    #[test]
    fn fatigue_window_accepts_a_wobbling_stall_and_rejects_a_drift() {
        let (amp, w) = (0.01, 2.0 * core::f64::consts::PI * 2.0);
        let mut c = ctl(Condition::Fes);
        c.set_target_override(Some(60f64.to_radians()));
        let evs = drive_scripted(&mut c, 20.0, stall_at_40(move |t| (amp * crate::math::sin(w * t), amp * w * crate::math::cos(w * t))));
        let k = evs.iter().find_map(|e| if let EventKind::Fatigue { k, .. } = e.kind { Some(k) } else { None });
        let j0 = 1.0 - amp * amp / 4.0 + amp.powi(4) / 64.0;
        let expected = 1.0 - 40f64.to_radians().sin() * j0 / 60f64.to_radians().sin();
        let k = k.expect("a wobbling stall gives a fatigue estimate");
        // the window is a whole number of wobble cycles (0.5 s = 1 cycle; ±1 tick of span) and
        // starts at any phase: the mean of sin over it differs from the cycle mean by O(A·dt/W)
        assert!((k - expected).abs() < 2e-4, "k {k} expected {expected}");
        assert!(!evs.iter().any(|e| matches!(e.kind, EventKind::FatigueNotMeasured)));

        let mut c = ctl(Condition::Fes);
        c.set_target_override(Some(60f64.to_radians()));
        let evs = drive_scripted(&mut c, 20.0, stall_at_40(|t| (0.1 * t, 0.1)));
        assert!(evs.iter().any(|e| matches!(e.kind, EventKind::FatigueNotMeasured)), "drift measured: {evs:?}");
        assert!(!evs.iter().any(|e| matches!(e.kind, EventKind::Fatigue { .. })));
    }

    /// Exo condition closed with the plant models (arm + exosuit): the admittance tracks
    /// τ_ref^exo and a full cycle completes without faults.
    #[test]
    fn closed_loop_exo_with_plant_models() {
        use crate::elbow::{arm, exosuit};
        let ap = arm::ArmParams::from_anthropometry(85.0, 1.83).unwrap();
        let xp = exosuit::ExosuitParams::default();
        let mut cp = ElbowControllerParams::default();
        cp.arm = *ap.segment();
        let mut c = ElbowController::new(cp, Condition::Exo, FesCurve::default()).unwrap();
        c.set_target_override(Some(60f64.to_radians()));
        let mut a = arm::ArmState::at_rest(cp.theta_rest_rad);
        let mut x = exosuit::ExosuitState::new(&xp, a.theta_rad, 0.0, 7);
        let dt = cp.dt_s;
        let mut cmd = ElbowCommand::OFF;
        let mut phases = std::vec::Vec::new();
        let mut max_err_flex: f64 = 0.0;
        let mut sq = 0.0;
        let mut n = 0.0;
        let mut last = Phase::Break;
        for i in 0..20_000 {
            let t = i as f64 * dt;
            let out = exosuit::step(&xp, &mut x, &exosuit::ExosuitInput { speed_ref_rad_per_s: cmd.motor_velocity_rad_s, enabled: cmd.motor_enabled, angle: arm::ElbowAngle::new(a.theta_rad), theta_dot_rad_per_s: a.theta_dot_rad_per_s }, dt);
            let angle = arm::ElbowAngle::new(a.theta_rad);
            arm::step(&ap, &mut a, &angle, &arm::ArmInput { exo_torque_nm: out.elbow_torque_nm, ..Default::default() }, dt);
            let tc = t - 3.0;
            let emg = 10.0 + if (0.0..1.0).contains(&tc) { 12.0 * crate::math::sin(core::f64::consts::PI * tc) } else { 0.0 };
            let o = ElbowObs { theta_rad: a.theta_rad, theta_dot_rad_s: a.theta_dot_rad_per_s, load_cell_n: out.load_cell_n, motor_velocity_rad_s: out.motor_speed_rad_per_s, motor_torque_nm: out.motor_torque_nm, emg, emg_valid: true, stim_ack: true };
            let st = c.step(&o);
            cmd = st.command;
            let s = c.state();
            if s.phase != last { last = s.phase; phases.push((s.t_s, s.phase)); }
            if s.phase == Phase::Flexion {
                let e = s.theta_d_rad - a.theta_rad;
                max_err_flex = max_err_flex.max(e.abs());
                sq += e * e; n += 1.0;
            }
        }
        let rmse = crate::math::sqrt(sq / n).to_degrees();
        std::println!("phases {phases:?} rmse {rmse:.2} deg max {:.2} deg fault {:?}", max_err_flex.to_degrees(), c.state().fault);
        assert_eq!(c.state().fault, None);
        let seq: std::vec::Vec<Phase> = phases.iter().map(|p| p.1).collect();
        assert_eq!(&seq[..3], &[Phase::Flexion, Phase::Extension, Phase::Break]);
        assert!(rmse < 10.0, "angle RMSE {rmse}°");
    }

    #[test]
    fn cable_guards_bound_the_velocity_command() {
        // above the tension limit the motor never reels in, with a slack cable it never pays out
        let mut c = ctl(Condition::Exo);
        let lim = c.params().tension_limit_n;
        for i in 0..2000 {
            let f = if i < 1000 { lim + 30.0 + crate::math::sin(i as f64) } else { 0.0 };
            // τ_ref^exo at 80° is ≈ 3.3 N·m, τ_m^exo with 150 N ≈ 7 N·m → pay out; but give the
            // admittance a reason to reel in (a tiny τ_m) while over the limit in the first half
            let o = ElbowObs { theta_rad: 80f64.to_radians(), load_cell_n: f, ..Default::default() };
            let w = c.step(&o).command.motor_velocity_rad_s;
            if i > 60 && i < 1000 {
                assert!(w <= 0.0, "tick {i}: reeling in at {w} above the tension limit");
            }
            if i > 1100 {
                assert!(w >= 0.0, "tick {i}: paying out a slack cable at {w}");
            }
        }
        // feedforward: a flexing arm with the cable at its reference → reel-in ≈ 0.5·P·θ̇/r
        let p = ElbowControllerParams::default();
        let mut c = ctl(Condition::Exo);
        let th = 0.5;
        // e_r = 0: the tension of the Break reference (the compensated fraction of gravity)
        let f = p.break_gravity_fraction * p.arm.gravity_torque_nm(&ElbowAngle::new(th)) / p.cable.moment_arm_m(th);
        let mut w = 0.0;
        for _ in 0..200 {
            w = c.step(&ElbowObs { theta_rad: th, theta_dot_rad_s: 0.4, load_cell_n: f, ..Default::default() }).command.motor_velocity_rad_s;
        }
        let ff = p.velocity_ff_gain * p.cable.moment_arm_m(th) * 0.4 / p.cable.pulley_radius_m;
        assert!((w - ff).abs() < 1e-6, "w {w} vs feedforward {ff}");
    }
}
