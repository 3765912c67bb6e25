//! Safety supervisor: the last stage before the motors (design.md 5; L-Sec "AAN Algorithm":
//! the Lokomat's safety layer "shut down the motors whenever an excessive force or an
//! excessive deviation from the reference trajectory was detected").
//!
//! Every tick [`Supervisor::filter`] takes the observation and the controller's command and
//! returns a [`SafeCommand`] whose torque is always finite and within `±tau_max_nm`:
//! - non-finite inputs or command, stale or backwards timestamps, joint or ankle deviation
//!   beyond its limit, interaction torque/force beyond its limit → **latched safe state**:
//!   zero torque (motors off, as on the paper's device) until [`Supervisor::reset`];
//! - otherwise the torque is saturated per joint to `±tau_max_nm` (saturation is counted,
//!   not a fault).
//!
//! Faults are data: the first fault's code, the time it latched and a counter of faulty ticks
//! live in [`SupervisorState`]; nothing panics or prints.
use crate::error::{positive, ParamError};
use crate::gait::impedance::{GaitCommand, GaitObservation};
use crate::math::{all_finite2, Vec2};

/// Why the supervisor went to the safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FaultCode {
    /// No fault.
    None = 0,
    /// A non-finite value in the observation.
    NonFiniteInput = 1,
    /// The sample is older than `stale_timeout_s`, or its timestamp went backwards.
    StaleInput = 2,
    /// |q_ref − q| beyond `max_joint_deviation_rad` on some joint.
    JointDeviation = 3,
    /// |x_ref − x| beyond `max_ankle_deviation_m`.
    AnkleDeviation = 4,
    /// Measured interaction torque or force beyond its limit.
    InteractionForce = 5,
    /// The controller's command was not finite.
    NonFiniteCommand = 6,
}

/// Limits of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorParams {
    /// Torque limit per joint [hip, knee] (N·m). Chosen default 100 N·m (Lokomat-class drives).
    pub tau_max_nm: Vec2,
    /// Joint deviation limit (rad). Chosen default 20° per joint.
    pub max_joint_deviation_rad: Vec2,
    /// Ankle deviation limit (m). Chosen default 0.15 m.
    pub max_ankle_deviation_m: f64,
    /// Interaction torque limit per joint (N·m). Chosen default 60 N·m.
    pub max_interaction_torque_nm: Vec2,
    /// Interaction force limit at the ankle (N). Chosen default 300 N.
    pub max_interaction_force_n: f64,
    /// Maximum age of a sample (s): `t_s − obs.t_s`. Chosen default 0.01 s (10 ticks at 1 kHz).
    pub stale_timeout_s: f64,
}

impl Default for SupervisorParams {
    fn default() -> Self {
        let d = 20f64.to_radians();
        Self {
            tau_max_nm: Vec2::new(100.0, 100.0),
            max_joint_deviation_rad: Vec2::new(d, d),
            max_ankle_deviation_m: 0.15,
            max_interaction_torque_nm: Vec2::new(60.0, 60.0),
            max_interaction_force_n: 300.0,
            stale_timeout_s: 0.01,
        }
    }
}

impl SupervisorParams {
    /// Validate every limit (> 0).
    pub fn validated(self) -> Result<Self, ParamError> {
        for k in 0..2 {
            positive("supervisor.tau_max_nm", self.tau_max_nm[k], "> 0 N·m")?;
            positive("supervisor.max_joint_deviation_rad", self.max_joint_deviation_rad[k], "> 0 rad")?;
            positive("supervisor.max_interaction_torque_nm", self.max_interaction_torque_nm[k], "> 0 N·m")?;
        }
        positive("supervisor.max_ankle_deviation_m", self.max_ankle_deviation_m, "> 0 m")?;
        positive("supervisor.max_interaction_force_n", self.max_interaction_force_n, "> 0 N")?;
        positive("supervisor.stale_timeout_s", self.stale_timeout_s, "> 0 s")?;
        Ok(self)
    }
}

/// Supervisor state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorState {
    /// True once a fault latched the safe state.
    pub latched: bool,
    /// First fault since the last reset.
    pub fault: FaultCode,
    /// Supervisor time at which it latched (s), NaN if not latched.
    pub latched_at_s: f64,
    /// Ticks with a detected fault condition (counts also while latched).
    pub fault_count: u32,
    /// Ticks on which the torque was saturated.
    pub saturation_count: u32,
    /// Timestamp of the last accepted observation (s).
    pub last_obs_t_s: f64,
}

/// Output of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeCommand {
    /// Torque to send (N·m): finite, |τ_i| ≤ tau_max_i; zero in the safe state.
    pub tau_nm: Vec2,
    /// True when the safe state is active.
    pub safe_state: bool,
    /// True when a joint torque was clipped this tick.
    pub saturated: bool,
    /// Fault detected this tick (None if none).
    pub fault: FaultCode,
}

/// The supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervisor {
    /// Validated limits.
    pub params: SupervisorParams,
    /// State.
    pub state: SupervisorState,
}

/// `x.clamp(-l, l)` without `f64::clamp`'s `min <= max` assertion (the limits are validated
/// > 0); the same comparisons, so the same result (NaN stays NaN).
#[inline]
fn clamp_sym(x: f64, l: f64) -> f64 {
    if x < -l {
        -l
    } else if x > l {
        l
    } else {
        x
    }
}

impl Supervisor {
    /// New, un-latched supervisor.
    pub fn new(params: SupervisorParams) -> Result<Self, ParamError> {
        Ok(Self {
            params: params.validated()?,
            state: SupervisorState { latched: false, fault: FaultCode::None, latched_at_s: f64::NAN, fault_count: 0, saturation_count: 0, last_obs_t_s: f64::NEG_INFINITY },
        })
    }

    /// Clear the latch (an operator action). Counters are kept.
    pub fn reset(&mut self) {
        self.state.latched = false;
        self.state.fault = FaultCode::None;
        self.state.latched_at_s = f64::NAN;
        self.state.last_obs_t_s = f64::NEG_INFINITY;
    }

    #[inline]
    fn detect(&self, t_s: f64, obs: &GaitObservation, cmd: &GaitCommand) -> FaultCode {
        let p = &self.params;
        // every input finite (the optional measurements where present)
        let optional_finite = |v: &Option<Vec2>| v.as_ref().is_none_or(all_finite2);
        let inputs_finite = t_s.is_finite()
            && obs.t_s.is_finite()
            && obs.phase.is_finite()
            && [obs.q, obs.qd, obs.q_ref, obs.qd_ref].iter().all(all_finite2)
            && [obs.x_ref, obs.xd_ref, obs.tau_interaction_nm, obs.f_interaction_n].iter().all(optional_finite);
        if !inputs_finite {
            return FaultCode::NonFiniteInput;
        }
        if t_s - obs.t_s > p.stale_timeout_s || obs.t_s < self.state.last_obs_t_s {
            return FaultCode::StaleInput;
        }
        let dq = obs.q_ref - obs.q;
        if dq.x.abs() > p.max_joint_deviation_rad.x || dq.y.abs() > p.max_joint_deviation_rad.y {
            return FaultCode::JointDeviation;
        }
        if let Some(t) = obs.tau_interaction_nm {
            if t.x.abs() > p.max_interaction_torque_nm.x || t.y.abs() > p.max_interaction_torque_nm.y {
                return FaultCode::InteractionForce;
            }
        }
        if let Some(f) = obs.f_interaction_n {
            if f.x * f.x + f.y * f.y > p.max_interaction_force_n * p.max_interaction_force_n {
                return FaultCode::InteractionForce;
            }
        }
        if ![cmd.tau_nm, cmd.x, cmd.x_ref].iter().all(all_finite2) {
            return FaultCode::NonFiniteCommand;
        }
        let dx = cmd.x_ref - cmd.x;
        if dx.x * dx.x + dx.y * dx.y > p.max_ankle_deviation_m * p.max_ankle_deviation_m {
            return FaultCode::AnkleDeviation;
        }
        FaultCode::None
    }

    /// Check and limit one command at supervisor time `t_s` (s). Allocation free.
    #[inline]
    pub fn filter(&mut self, t_s: f64, obs: &GaitObservation, cmd: &GaitCommand) -> SafeCommand {
        let fault = self.detect(t_s, obs, cmd);
        if fault != FaultCode::None {
            self.state.fault_count = self.state.fault_count.saturating_add(1);
            if !self.state.latched {
                self.state.latched = true;
                self.state.fault = fault;
                self.state.latched_at_s = t_s;
            }
        } else {
            // no fault: the inputs passed the finiteness check, so obs.t_s is finite
            self.state.last_obs_t_s = obs.t_s;
        }
        if self.state.latched {
            return SafeCommand { tau_nm: Vec2::zeros(), safe_state: true, saturated: false, fault };
        }
        let lim = &self.params.tau_max_nm;
        let tau = Vec2::new(clamp_sym(cmd.tau_nm.x, lim.x), clamp_sym(cmd.tau_nm.y, lim.y));
        let saturated = tau != cmd.tau_nm;
        if saturated {
            self.state.saturation_count = self.state.saturation_count.saturating_add(1);
        }
        SafeCommand { tau_nm: tau, safe_state: false, saturated, fault }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::impedance::{ControlMode, GaitController, GaitControllerParams};
    use crate::gait::kinematics::LegGeometry;

    fn setup() -> (GaitController, Supervisor) {
        let g = LegGeometry::new(0.43, 0.45, Vec2::new(-0.05, -0.07), Vec2::new(0.15, -0.07)).unwrap();
        (GaitController::new(GaitControllerParams::new(ControlMode::Hybrid, g)).unwrap(), Supervisor::new(SupervisorParams::default()).unwrap())
    }

    fn obs(t: f64, q: Vec2) -> GaitObservation {
        GaitObservation::new(t, 0.7, true, q, Vec2::zeros(), Vec2::new(0.3, 0.6), Vec2::zeros())
    }

    #[test]
    fn nan_input_gives_zero_and_latches() {
        let (mut c, mut s) = setup();
        let o = obs(0.0, Vec2::new(f64::NAN, 0.5));
        let cmd = c.step(&o);
        let out = s.filter(0.0, &o, &cmd);
        assert!(out.safe_state && out.tau_nm == Vec2::zeros() && out.fault == FaultCode::NonFiniteInput);
        // stays latched with good input
        let o = obs(0.001, Vec2::new(0.3, 0.6));
        let out = s.filter(0.001, &o, &c.step(&o));
        assert!(out.safe_state && out.tau_nm == Vec2::zeros());
        assert_eq!(s.state.fault, FaultCode::NonFiniteInput);
        s.reset();
        let o = obs(0.002, Vec2::new(0.3, 0.6));
        assert!(!s.filter(0.002, &o, &c.step(&o)).safe_state);
    }

    #[test]
    fn saturation_and_deviation() {
        let (mut c, mut s) = setup();
        // 10° hip error in swing with Kx ≈ 7500 N/m saturates but is within the deviation limit
        let o = obs(0.0, Vec2::new(0.3 - 0.17, 0.6));
        let cmd = c.step(&o);
        let out = s.filter(0.0, &o, &cmd);
        assert!(!out.safe_state);
        assert!(out.tau_nm.x.abs() <= 100.0 && out.tau_nm.y.abs() <= 100.0);
        assert!(out.saturated == (cmd.tau_nm.x.abs() > 100.0 || cmd.tau_nm.y.abs() > 100.0));
        // a 30° deviation latches the safe state
        let o = obs(0.001, Vec2::new(0.3 - 0.52, 0.6));
        let out = s.filter(0.001, &o, &c.step(&o));
        assert!(out.safe_state && out.fault == FaultCode::JointDeviation && out.tau_nm == Vec2::zeros());
    }

    #[test]
    fn stale_and_huge_command() {
        let (mut c, mut s) = setup();
        let o = obs(0.0, Vec2::new(0.3, 0.6));
        let out = s.filter(0.5, &o, &c.step(&o));
        assert!(out.safe_state && out.fault == FaultCode::StaleInput);
        let (_, mut s) = setup();
        let mut cmd = c.step(&o);
        cmd.tau_nm = Vec2::new(1e300, -1e300);
        let out = s.filter(0.0, &o, &cmd);
        assert_eq!(out.tau_nm, Vec2::new(100.0, -100.0));
        cmd.tau_nm = Vec2::new(f64::INFINITY, 0.0);
        let out = s.filter(0.0005, &o, &cmd);
        assert!(out.safe_state && out.fault == FaultCode::NonFiniteCommand);
    }

    #[test]
    fn finite_values_whose_sum_overflows_are_not_non_finite() {
        // the fast finiteness test sums the inputs: finite values that overflow the sum must
        // still be classified by the exact test (as the deviation they are), and a NaN or ∞
        // anywhere, also next to huge values, as non-finite
        let (mut c, mut s) = setup();
        let mut o = obs(0.0, Vec2::new(1.5e308, 0.6));
        o.qd = Vec2::new(1.5e308, 1.5e308);
        let cmd = c.step(&o);
        assert_eq!(s.filter(0.0, &o, &cmd).fault, FaultCode::JointDeviation);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (_, mut s) = setup();
            let mut o = obs(0.0, Vec2::new(0.3, 0.6));
            o.xd_ref = Some(Vec2::new(1.5e308, bad));
            assert_eq!(s.filter(0.0, &o, &cmd).fault, FaultCode::NonFiniteInput);
            let (_, mut s) = setup();
            let o = obs(0.0, Vec2::new(0.3, 0.6));
            let mut cmd = c.step(&o);
            cmd.x = Vec2::new(-1.5e308, bad);
            cmd.tau_nm = Vec2::new(-1.5e308, 0.0);
            assert_eq!(s.filter(0.0, &o, &cmd).fault, FaultCode::NonFiniteCommand);
            // finite command values that overflow the sum: the ankle deviation, not non-finite
            let (_, mut s) = setup();
            cmd.x = Vec2::new(-1.5e308, 0.0);
            assert_eq!(s.filter(0.0, &o, &cmd).fault, FaultCode::AnkleDeviation);
        }
    }
}
