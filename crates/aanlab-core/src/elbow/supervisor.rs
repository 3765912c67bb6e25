//! The controller-level supervisor of the elbow (stage 1 of [`ElbowController::step`]): the input
//! checks and the latch that switches to the safe state. Faults are data: a latched
//! [`FaultCode`] makes the controller command PW 0, pay the cable out for `release_duration_s`,
//! then disable the motor, and records an event. Left only by [`ElbowController::reset_fault`].
// `!(x > 0.0)` is deliberately true for NaN: non-finite inputs take the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use super::{Condition, ElbowController, ElbowObs, EventBuf, EventKind, Phase};

/// Latched fault codes of the controller-level supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultCode {
    /// A non-finite angle, angular velocity, load-cell or motor reading.
    NonFiniteInput,
    /// Elbow angle outside [theta_min_rad, theta_max_rad].
    AngleOutOfRange,
    /// |θ̇| above `velocity_fault_rad_s` for `velocity_fault_duration_s` during Flexion or
    /// Compensation, or a flexion that fast in Break/Extension (e.g. a spasm). A fast extension in
    /// Break/Extension is the arm falling under gravity, not a fault.
    ExcessiveVelocity,
    /// Load-cell tension above its rated load.
    LoadCellOverload,
    /// Load-cell reading constant while the elbow moves with the cable tensioned.
    LoadCellStuck,
    /// No stimulator acknowledgement for `ack_timeout_s` while stimulating.
    StimulatorAckLost,
    /// Cable slack for `slack_duration_s` while the exosuit should pull.
    CableSlack,
}

impl FaultCode {
    /// Stable integer code (1…7; 0 means "no fault" in recordings).
    pub fn code(self) -> u8 {
        match self {
            FaultCode::NonFiniteInput => 1,
            FaultCode::AngleOutOfRange => 2,
            FaultCode::ExcessiveVelocity => 3,
            FaultCode::LoadCellOverload => 4,
            FaultCode::LoadCellStuck => 5,
            FaultCode::StimulatorAckLost => 6,
            FaultCode::CableSlack => 7,
        }
    }
    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            FaultCode::NonFiniteInput => "non_finite_input",
            FaultCode::AngleOutOfRange => "angle_out_of_range",
            FaultCode::ExcessiveVelocity => "excessive_velocity",
            FaultCode::LoadCellOverload => "load_cell_overload",
            FaultCode::LoadCellStuck => "load_cell_stuck",
            FaultCode::StimulatorAckLost => "stimulator_ack_lost",
            FaultCode::CableSlack => "cable_slack",
        }
    }
}

impl ElbowController {
    /// Latch `code` (first fault wins) and switch to the safe state.
    pub(super) fn latch(&mut self, code: FaultCode, ev: &mut EventBuf) {
        if self.state.fault.is_some() {
            return;
        }
        self.state.fault = Some(code);
        self.state.fault_t_s = self.state.t_s;
        ev.push(self.state.t_s, EventKind::Fault { code });
        self.enter(Phase::Fault, ev);
    }

    /// Stage 1: the supervisor's input checks. `len` is L(θ_act) of this step. A duration check
    /// compares a timer that adds dt per tick with `duration − dt/2` (robust to its rounding).
    #[inline]
    pub(super) fn check_inputs(&mut self, o: &ElbowObs, len: f64, ev: &mut EventBuf) {
        let p = &self.params;
        let dt = p.dt_s;
        let half = 0.5 * dt;
        let readings = [o.theta_rad, o.theta_dot_rad_s, o.load_cell_n, o.motor_velocity_rad_s, o.motor_torque_nm];
        if !readings.iter().all(|x| x.is_finite()) {
            return self.latch(FaultCode::NonFiniteInput, ev);
        }
        if o.theta_rad < p.theta_min_rad || o.theta_rad > p.theta_max_rad {
            return self.latch(FaultCode::AngleOutOfRange, ev);
        }
        // spasm: while the device drives the flexion any fast motion is abnormal; in Break and
        // Extension a fast *extension* is the arm falling (not a fault), a fast flexion is
        // (|θ̇| > v ⇔ θ̇ > v or θ̇ < −v: the extension side is tested only while driving)
        let driving = matches!(self.state.phase, Phase::Flexion | Phase::Compensation);
        let fast = o.theta_dot_rad_s > p.velocity_fault_rad_s || (driving && o.theta_dot_rad_s < -p.velocity_fault_rad_s);
        let s = &mut self.state;
        s.fast_t_s = if fast { s.fast_t_s + dt } else { 0.0 };
        if s.fast_t_s >= p.velocity_fault_duration_s - half {
            return self.latch(FaultCode::ExcessiveVelocity, ev);
        }
        if o.load_cell_n > p.load_cell_max_n {
            return self.latch(FaultCode::LoadCellOverload, ev);
        }
        let last = s.command;
        // lost stimulator acknowledgement while stimulating
        s.noack_t_s = if last.pw_us > 0.0 && !o.stim_ack { s.noack_t_s + dt } else { 0.0 };
        if s.noack_t_s >= p.ack_timeout_s - half {
            return self.latch(FaultCode::StimulatorAckLost, ev);
        }
        if self.condition == Condition::Fes || !last.motor_enabled {
            s.stuck_t_s = 0.0;
            s.stuck_ref_n = o.load_cell_n;
            s.slack_t_s = 0.0;
            s.lc_filt = o.load_cell_n;
            return;
        }
        // stuck load cell: constant (tensioned) reading while the elbow moves
        let moving = o.theta_dot_rad_s.abs() > p.stuck_motion_rad_s;
        let same = (o.load_cell_n - s.stuck_ref_n).abs() <= p.stuck_tol_n;
        if same && moving && o.load_cell_n > p.slack_force_n {
            s.stuck_t_s += dt;
        } else {
            s.stuck_t_s = 0.0;
            s.stuck_ref_n = o.load_cell_n;
        }
        if s.stuck_t_s >= p.stuck_duration_s - half {
            return self.latch(FaultCode::LoadCellStuck, ev);
        }
        // persistent slack while the exosuit should pull: filtered tension low for
        // `slack_duration_s` and the motor reeled in `slack_excess_m` more than the arm took up
        s.lc_filt += dt / (p.load_cell_filter_tau_s + dt) * (o.load_cell_n - s.lc_filt);
        if s.tau_ref_exo_nm > p.slack_min_ref_nm && s.lc_filt < p.slack_force_n {
            if s.slack_t_s == 0.0 {
                s.slack_reel_m = 0.0;
                s.slack_len0_m = len;
            }
            s.slack_t_s += dt;
            // the commanded take-up (our own output, available even without motor feedback)
            s.slack_reel_m += last.motor_velocity_rad_s * p.cable.pulley_radius_m * dt;
        } else {
            s.slack_t_s = 0.0;
        }
        if s.slack_t_s >= p.slack_duration_s - half && s.slack_reel_m - (s.slack_len0_m - len) >= p.slack_excess_m {
            self.latch(FaultCode::CableSlack, ev);
        }
    }
}
