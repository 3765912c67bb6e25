//! The simulated gait trainer behind the device seam ([`crate::device`]): the leg + orthosis on
//! the treadmill, the body-weight support and the virtual subject inside the orthosis
//! (design.md 3.2–3.3).
//!
//! - [`Device::read`] gives what a real gait trainer's sensors give: the time and the joint
//!   angles and velocities ([`GaitSensors`]; with an injected sensor fault the hip angle reads
//!   NaN, [`FaultInjection`]).
//! - [`Device::write`] takes the joint torque command ([`GaitTorqueCommand`], the supervisor's
//!   output), held until the next write.
//! - [`SimulatedDevice::advance`] integrates the physics over one control period:
//!
//! ```text
//! M(q) q̈ + C(q, q̇) q̇ + G(q) = τ_robot + τ_subject + τ_contact(q, q̇) + β G_h(q)
//! ```
//!
//! with the human + orthosis lump `M, C, G` ([`crate::gait::leg`], the plant's [`LegParams`]),
//! the treadmill contact `τ_contact` ([`treadmill_contact`]) and the body-weight support `β G_h`
//! acting on the weight of the *human* part only (`β` = the subject's support fraction, `G_h` the
//! gravity torque of the subject's own leg; the orthosis weight is the device's business,
//! [`BodyWeightSupport`]). The subject torque `τ_subject` ([`subject::torque`]) is evaluated at the
//! state at the start of the period and held over it, like the robot torque. Integration is
//! **semi-implicit (symplectic) Euler**, `q̇ ← q̇ + h q̈(q, q̇)`, `q ← q + h q̇`, `h = dt / substeps`,
//! the contact re-evaluated every substep (the choice of integrator: [`crate::gait::session`]).
//!
//! What a recording needs but a real device would not report (the subject's torque and its
//! spastic part, the intended angles, the belt forces and the foot clearance) is read after the
//! step from [`SimulatedGaitTrainer::last_step`], never handed to the controller.
use crate::device::{Device, SimulatedDevice};
use crate::gait::contact::{treadmill_contact, BodyWeightSupport, ContactOutput, TreadmillParams};
use crate::gait::kinematics::{LegPose, Pose};
use crate::gait::leg::{forward_dynamics, LegParams};
use crate::gait::reference::ReferenceGait;
use crate::gait::session::{FaultInjection, GaitSessionParams};
use crate::gait::subject::{self, SubjectParams, SubjectState, SubjectTorques};
use crate::math::Vec2;

/// One reading of the gait trainer's sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSensors {
    /// Time stamp of the reading (s).
    pub t_s: f64,
    /// Measured joint angles [hip, knee] (rad).
    pub q: Vec2,
    /// Measured joint velocities (rad/s).
    pub qd: Vec2,
}

/// The joint torque command of the gait trainer's motors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitTorqueCommand {
    /// Joint torques [hip, knee] (N·m), flexion positive.
    pub tau_nm: Vec2,
}

/// What the physics held over the last [`SimulatedDevice::advance`]: the true state at the start
/// of the period and the torques and contact that acted (for the recording only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantStep {
    /// Time at the start of the period (s).
    pub t_s: f64,
    /// True pose at the start of the period (joint angles, rad, and their kinematics stage).
    pub pose: LegPose,
    /// True joint velocities at the start of the period (rad/s).
    pub qd: Vec2,
    /// Robot torque held over the period (N·m).
    pub tau_robot: Vec2,
    /// Subject torque held over the period (N·m).
    pub tau_subject: Vec2,
    /// Components of the subject torque and the intended angles.
    pub subject: SubjectTorques,
    /// Treadmill contact at the start of the period (heights NaN without treadmill).
    pub contact: ContactOutput,
}

/// Contact output without a treadmill: no forces, heights NaN.
pub const NO_CONTACT: ContactOutput = ContactOutput {
    joint_torque_nm: Vec2::new(0.0, 0.0),
    heel_force_n: Vec2::new(0.0, 0.0),
    toe_force_n: Vec2::new(0.0, 0.0),
    heel_in_contact: false,
    toe_in_contact: false,
    heel_height_m: f64::NAN,
    toe_height_m: f64::NAN,
};

/// The simulated gait trainer: leg + orthosis, treadmill, body-weight support, virtual subject.
#[derive(Debug, Clone)]
pub struct SimulatedGaitTrainer {
    /// Human leg + orthosis lumped (the plant's inertia, gravity and geometry).
    plant: LegParams,
    subject_params: SubjectParams,
    support: BodyWeightSupport,
    treadmill: Option<TreadmillParams>,
    /// The displayed reference the subject follows.
    reference: ReferenceGait,
    dt_s: f64,
    substeps: u32,
    fault_injection: Option<FaultInjection>,
    subject: SubjectState,
    q: Vec2,
    qd: Vec2,
    /// Control periods advanced (the clock: `t = ticks · dt`).
    ticks: u64,
    tau_robot: Vec2,
    last: PlantStep,
}

impl SimulatedGaitTrainer {
    /// The device of a session at t = 0, the subject's first step drawn. `p` must be validated
    /// ([`GaitSessionParams::validate`]).
    pub fn new(p: &GaitSessionParams) -> Self {
        let r = &p.reference;
        let mut subject = SubjectState::new(&p.subject, r, p.seed);
        subject::start_cycle(&p.subject, &mut subject, r, 0.0);
        let s0 = r.sample(0.0);
        let q = p.initial_q.unwrap_or(s0.q);
        let qd = p.initial_qd.unwrap_or(s0.qd);
        Self {
            plant: p.plant,
            subject_params: p.subject,
            support: BodyWeightSupport { fraction: p.subject.body_weight_support },
            treadmill: p.treadmill,
            reference: p.reference,
            dt_s: p.dt_s,
            substeps: p.substeps,
            fault_injection: p.fault_injection,
            subject,
            q,
            qd,
            ticks: 0,
            tau_robot: Vec2::zeros(),
            last: PlantStep { t_s: 0.0, pose: LegPose::new(&q), qd, tau_robot: Vec2::zeros(), tau_subject: Vec2::zeros(), subject: subject.last, contact: NO_CONTACT },
        }
    }

    /// True plant state `(q, q̇)` (simulation only).
    pub fn state(&self) -> (Vec2, Vec2) {
        (self.q, self.qd)
    }

    /// What the physics held over the last period (simulation only: for the recording).
    pub fn last_step(&self) -> &PlantStep {
        &self.last
    }

    /// The virtual subject's state (its step draws, for the cycle records).
    pub fn subject(&self) -> &SubjectState {
        &self.subject
    }

    /// The subject starts its next step (gait cycle) at the current time.
    pub fn start_subject_step(&mut self) {
        let t0 = self.time_s();
        subject::start_cycle(&self.subject_params, &mut self.subject, &self.reference, t0);
    }

    /// The plant's acceleration and treadmill contact at `(q, q̇)` under an external joint torque
    /// `tau` (robot + subject): the equation of motion of the module docs.
    #[inline]
    pub fn acceleration(&self, q: &impl Pose, qd: &Vec2, tau: &Vec2) -> (Vec2, ContactOutput) {
        // one kinematics stage of the pose for the contact, the support and the dynamics
        let pose = q.pose();
        let contact = match &self.treadmill {
            Some(t) => treadmill_contact(t, &self.plant.geometry, &pose, qd),
            None => NO_CONTACT,
        };
        let support = self.support.support_torque(&self.subject_params.leg, &pose);
        let qdd = forward_dynamics(&self.plant, &pose, qd, &(tau + contact.joint_torque_nm + support));
        (qdd, contact)
    }

    /// The subject's torque at `(t, q, q̇)` from its current state, without advancing the device
    /// (the subject's record of the last torque is updated on a copy).
    pub fn subject_torque(&self, t: f64, q: &Vec2, qd: &Vec2) -> (Vec2, SubjectTorques) {
        let mut st = self.subject;
        let tau = subject::torque(&self.subject_params, &mut st, t, q, qd, &self.reference);
        (tau, st.last)
    }
}

impl Device for SimulatedGaitTrainer {
    type Observation = GaitSensors;
    type Command = GaitTorqueCommand;

    /// The encoders: the true state, except the hip angle reads NaN from the injected fault's
    /// time on.
    #[inline]
    fn read(&mut self) -> GaitSensors {
        let t_s = self.time_s();
        let mut q = self.q;
        if let Some(f) = &self.fault_injection {
            if t_s >= f.at_s {
                q.x = f64::NAN;
            }
        }
        GaitSensors { t_s, q, qd: self.qd }
    }

    fn write(&mut self, command: &GaitTorqueCommand) {
        self.tau_robot = command.tau_nm;
    }
}

impl SimulatedDevice for SimulatedGaitTrainer {
    /// One control period of semi-implicit Euler with `substeps` substeps (module docs), the
    /// robot and subject torques held. The clock counts periods, `t = ticks · dt_s`, so `dt_s`
    /// is the device's control period (the session's `dt_s`).
    #[inline]
    fn advance(&mut self, dt_s: f64) {
        let t = self.time_s();
        let (q, qd) = (self.q, self.qd);
        let tau_subject = subject::torque(&self.subject_params, &mut self.subject, t, &q, &qd, &self.reference);
        let tau_held = self.tau_robot + tau_subject;
        let h = dt_s / self.substeps as f64;
        let pose = LegPose::new(&q);
        let (qdd, contact) = self.acceleration(&pose, &qd, &tau_held);
        let (mut qs, mut qds) = (q, qd + qdd * h);
        qs += qds * h;
        for _ in 1..self.substeps {
            let (qdd, _) = self.acceleration(&qs, &qds, &tau_held);
            qds += qdd * h;
            qs += qds * h;
        }
        self.last = PlantStep { t_s: t, pose, qd, tau_robot: self.tau_robot, tau_subject, subject: self.subject.last, contact };
        self.q = qs;
        self.qd = qds;
        self.ticks += 1;
    }

    fn time_s(&self) -> f64 {
        self.ticks as f64 * self.dt_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::leg::AnthropometryInput;
    use crate::gait::session::SessionController;

    fn params() -> GaitSessionParams {
        let human = LegParams::from_anthropometry(&AnthropometryInput::new(75.0, 1.78)).unwrap();
        let mut a = AnthropometryInput::new(75.0, 1.78);
        a.orthosis_thigh_mass_kg = 3.0;
        a.orthosis_shank_mass_kg = 2.0;
        let plant = LegParams::from_anthropometry(&a).unwrap();
        let subject = SubjectParams::sci_motor_complete(human, 75.0).unwrap();
        let r = ReferenceGait::schwartz2008_free(1.1, 0.6).unwrap();
        GaitSessionParams::new(plant, subject, r, SessionController::HybridAan, 5).unwrap()
    }

    #[test]
    fn sensors_report_the_state_and_the_injected_fault() {
        let mut p = params();
        p.fault_injection = Some(FaultInjection { at_s: 0.002 });
        let mut d = SimulatedGaitTrainer::new(&p);
        for k in 0..4 {
            let s = d.read();
            let (q, qd) = d.state();
            assert_eq!(s.t_s, k as f64 * p.dt_s);
            assert_eq!(s.qd, qd);
            assert_eq!(s.q.y, q.y);
            assert_eq!(s.q.x.is_nan(), k >= 2, "tick {k}");
            d.advance(p.dt_s);
        }
    }

    #[test]
    fn advance_is_one_semi_implicit_euler_step_with_the_torques_held() {
        // by hand: subject torque at the start state, held with the written robot torque;
        // M q̈ + C q̇ + G = τ + τ_contact + β G_h; q̇ ← q̇ + h q̈, q ← q + h q̇
        let p = params();
        let mut d = SimulatedGaitTrainer::new(&p);
        let (q, qd) = d.state();
        let tau_robot = Vec2::new(3.0, -2.0);
        let (tau_subject, _) = d.subject_torque(0.0, &q, &qd);
        let t = p.treadmill.unwrap();
        let c = treadmill_contact(&t, &p.plant.geometry, &q, &qd);
        let bws = crate::gait::leg::gravity_torque(&p.subject.leg, &q) * p.subject.body_weight_support;
        let qdd = forward_dynamics(&p.plant, &q, &qd, &(tau_robot + tau_subject + c.joint_torque_nm + bws));
        let qd1 = qd + qdd * p.dt_s;
        let q1 = q + qd1 * p.dt_s;
        d.write(&GaitTorqueCommand { tau_nm: tau_robot });
        d.advance(p.dt_s);
        let (qa, qda) = d.state();
        assert!((qa - q1).norm() < 1e-15 && (qda - qd1).norm() < 1e-12, "{qa} vs {q1}, {qda} vs {qd1}");
        let step = d.last_step();
        assert_eq!((step.pose.q, step.qd, step.tau_robot, step.tau_subject), (q, qd, tau_robot, tau_subject));
        assert_eq!(step.contact.toe_height_m, c.toe_height_m);
        assert_eq!(d.time_s(), p.dt_s);
    }
}
