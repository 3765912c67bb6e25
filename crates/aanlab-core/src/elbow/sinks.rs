//! What a session records: one row per tick ([`ElbowTick`]), one per repetition ([`ElbowRep`]),
//! timestamped events ([`ElbowEventRecord`]), and the [`ElbowSink`]s that receive them.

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

/// One control tick (SI; PW in µs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ElbowTick {
    /// Session time, s.
    pub t_s: f64,
    /// [`Segment::code`].
    pub segment: u8,
    /// Repetition (1-based; 0 before the first flexion and outside the trial).
    pub rep: u32,
    /// [`crate::elbow::controller::Phase::code`] of the controller after this tick's step (calibration / post-test: 0).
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
    /// State-machine transition: a = from, b = to ([`crate::elbow::controller::Phase::code`]).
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
    /// Injected fault begins: a = which ([`crate::elbow::plant::Injection::code`]: 1 NaN angle, 2 stuck load cell,
    /// 3 lost stimulator, 4 slack cable, 5 spasm).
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

