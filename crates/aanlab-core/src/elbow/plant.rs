//! The simulated elbow device: forearm + hand, FES-driven biceps (Ding 2007) behind a 40-Hz
//! stimulator, the cable exosuit (motor, Bowden cable, load cell), the stimulator's EMG channel
//! and the virtual subject, behind the [`Device`] seam.
//!
//! The controller sees only what the device's sensors give ([`ElbowObs`] from [`Device::read`])
//! and acts only through [`ElbowCommand`] ([`Device::write`]); [`SimulatedDevice::advance`] steps
//! the physics one control period with the last command held:
//! ```text
//! kinematics   θ → (sin θ, cos θ) once per tick (ElbowAngle), read by every model of the joint
//! stimulator   last received PW (link watchdog), a pulse every 1/f, per-train torque factor
//! muscle       Ding 2007 force (idle muscle in 50-ms steps), × f_v × biceps moment arm r(θ)
//! subject      relaxed tone torque, contraction attempts → activation
//! EMG          stimulator channel (blanked while stimulating and ≈ 3 s after)
//! exosuit      velocity loop, cable that only pulls, load cell (only while worn)
//! arm          E-Eq 2.9
//! ```
//! What a real device would not report (true torques, muscle states, cable tension) the record
//! stage of a session reads from the accessors here.
use crate::device::{Device, SimulatedDevice};
use crate::elbow::arm::{self, ArmInput, ArmState, ElbowAngle};
use crate::elbow::controller::{ElbowCommand, ElbowObs};
use crate::elbow::ding2007::{self, force_velocity_factor, AdvanceConsts, Ding2007Params, Ding2007State, Pulse};
use crate::elbow::emg::{self, EmgOutput, EmgState};
use crate::elbow::exosuit::{self, ExosuitInput, ExosuitOutput, ExosuitParams, ExosuitState};
use crate::elbow::fes_charge::{clamp_pw_us, PW_LIMIT_US};
use crate::elbow::noise::Gauss;
use crate::elbow::subject::{self, IntentLevel, SubjectOutput, SubjectParams, SubjectState};
use crate::rng::Rng;

/// Integration step of an idle muscle, s: with no pulse and CN, S, F negligible only its fatigue
/// states relax (time constants of tens of seconds), integrated in one step per 50 ms.
pub const IDLE_STEP_S: f64 = 0.05;

/// Validated parameters of the simulated device (everything but the controller).
#[derive(Debug, Clone, Copy)]
pub struct ElbowPlantParams {
    /// The subject (arm, EMG, tone, attempts).
    pub subject: SubjectParams,
    /// The biceps with the subject's scale factors.
    pub muscle: Ding2007Params,
    /// Decay factors of the muscle's one-tick step (its exact exponentials for step dt).
    pub muscle_k: AdvanceConsts,
    /// The exosuit hardware.
    pub exosuit: ExosuitParams,
    /// Control period, s.
    pub dt_s: f64,
    /// Ticks between two stimulation pulses (round(1/(f dt))).
    pub pulse_period_ticks: u64,
    /// Stimulation current, A.
    pub current_amp: f64,
    /// σ = sqrt(ln(1 + CV²)) of the lognormal per-train torque factor (0: no scatter).
    pub train_sigma: f64,
    /// The stimulator stops on its own this long after the last received command, s.
    pub stim_watchdog_s: f64,
    /// Biceps moment arm at full extension and at 90° and beyond, m.
    pub biceps_moment_arm_ext_m: f64,
    /// See `biceps_moment_arm_ext_m`.
    pub biceps_moment_arm_peak_m: f64,
    /// Maximum shortening velocity of the biceps for f_v, m/s (0 = no force–velocity effect).
    pub biceps_v_max_m_per_s: f64,
}

impl ElbowPlantParams {
    /// Biceps moment arm r(θ) = r_ext + (r_peak − r_ext) sin θ for 0 < θ < 90°, r_ext below,
    /// r_peak beyond, m.
    #[inline]
    pub fn biceps_moment_arm_m(&self, angle: &ElbowAngle) -> f64 {
        let (r0, r1) = (self.biceps_moment_arm_ext_m, self.biceps_moment_arm_peak_m);
        if r0 == r1 || angle.theta_rad <= 0.0 {
            r0
        } else if angle.theta_rad >= core::f64::consts::FRAC_PI_2 {
            r1
        } else {
            r0 + (r1 - r0) * angle.sin
        }
    }

    /// Steady isometric FES torque (N·m) at θ = 90° for a 2-s train of `pw_us` pulses at
    /// `current_amp`, with the fatigue states of `state` frozen: the peak of the force over the
    /// last 0.5 s (fused tetanus) × r(90°) ([`ding2007::frozen_train_peak_n`]).
    pub fn steady_fes_torque_nm(&self, state: &Ding2007State, pw_us: f64, current_amp: f64) -> f64 {
        let Ok(pulse) = Pulse::new(pw_us.clamp(0.0, PW_LIMIT_US) * 1e-6, current_amp) else { return f64::NAN };
        let n = crate::math::ceil(2.0 / self.dt_s) as u64;
        let peak = ding2007::frozen_train_peak_n(&self.muscle, state, &self.muscle_k, pulse, self.pulse_period_ticks, n, n * 3 / 4);
        peak * self.biceps_moment_arm_m(&ElbowAngle::new(core::f64::consts::FRAC_PI_2))
    }
}

/// An injected plant or sensor fault (the `a` value of its `Injected` event is [`Injection::code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injection {
    /// The IMU angle reads NaN from now on.
    NanAngle,
    /// The load cell repeats its last reading from now on.
    StuckLoadCell,
    /// The stimulator neither receives commands nor acknowledges them from now on.
    LostStimulator,
    /// The cable is detached (slack whatever the motor does) from now on.
    SlackCable,
    /// A spasm (involuntary torque) begins.
    Spasm,
}

impl Injection {
    /// Stable code (1 NaN angle, 2 stuck load cell, 3 lost stimulator, 4 slack cable, 5 spasm).
    pub fn code(self) -> u8 {
        match self {
            Injection::NanAngle => 1,
            Injection::StuckLoadCell => 2,
            Injection::LostStimulator => 3,
            Injection::SlackCable => 4,
            Injection::Spasm => 5,
        }
    }
}

/// The simulated elbow: the plant state of one session (on the stack, allocation-free).
#[derive(Debug, Clone, Copy)]
pub struct SimulatedElbow<'a> {
    p: &'a ElbowPlantParams,
    arm: ArmState,
    /// Kinematics of `arm.theta_rad` (updated after every arm step).
    angle: ElbowAngle,
    muscle: Ding2007State,
    exo: ExosuitState,
    exo_out: ExosuitOutput,
    exo_seed: u64,
    emg: EmgState,
    emg_out: EmgOutput,
    subj: SubjectState,
    subj_out: SubjectOutput,
    /// The exosuit is worn and the EMG channel read (the trial); off in calibration and post-test.
    worn: bool,
    /// Motor and load cell in use (Exo/Hybrid); in FES the cable is slack and the motor off.
    exo_powered: bool,
    command: ElbowCommand,
    stim_pw_us: f64,
    stim_since_cmd_s: f64,
    stim_link_lost: bool,
    /// The current train's torque factor (1 without scatter) and its stream.
    train_gain: f64,
    train_rng: Rng,
    train_gauss: Gauss,
    /// Time the idle muscle has not been integrated yet, s (see [`IDLE_STEP_S`]).
    idle_s: f64,
    nan_angle: bool,
    involuntary_torque_nm: f64,
    tau_fes_nm: f64,
    pulse: bool,
    tick: u64,
    /// `tick mod pulse_period_ticks`.
    pulse_phase: u64,
    t_s: f64,
}

impl<'a> SimulatedElbow<'a> {
    /// The device at rest at θ = 0 with a rested muscle, exosuit off; the four seeds drive the
    /// subject, the EMG, the load cell and the FES train scatter. `exo_powered`: the condition
    /// uses the motor (Exo, Hybrid).
    pub fn new(p: &'a ElbowPlantParams, seeds: [u64; 4], exo_powered: bool) -> Self {
        let [subj_seed, emg_seed, exo_seed, train_seed] = seeds;
        let theta0 = 0.0;
        Self {
            p,
            arm: ArmState::at_rest(theta0),
            angle: ElbowAngle::new(theta0),
            muscle: Ding2007State::rest(&p.muscle),
            exo: ExosuitState::new(&p.exosuit, theta0, 0.0, exo_seed),
            exo_out: ExosuitOutput::default(),
            exo_seed,
            emg: EmgState::new(emg_seed),
            emg_out: EmgOutput::default(),
            subj: SubjectState::new(subj_seed),
            subj_out: SubjectOutput::default(),
            worn: false,
            exo_powered,
            command: ElbowCommand::OFF,
            stim_pw_us: 0.0,
            stim_since_cmd_s: 0.0,
            stim_link_lost: false,
            train_gain: 1.0,
            train_rng: Rng::new(train_seed),
            train_gauss: Gauss::new(),
            idle_s: 0.0,
            nan_angle: false,
            involuntary_torque_nm: 0.0,
            tau_fes_nm: 0.0,
            pulse: false,
            tick: 0,
            pulse_phase: 0,
            t_s: 0.0,
        }
    }

    /// Put the exosuit on at the current angle with `pretension_n` (Exo/Hybrid) or slack and
    /// detached (FES: "the exosuit cable was slack and the motor turned off", E-Sec 3.1).
    pub fn don_exosuit(&mut self, pretension_n: f64) {
        let pre = if self.exo_powered { pretension_n } else { 0.0 };
        self.exo = ExosuitState::new(&self.p.exosuit, self.arm.theta_rad, pre, self.exo_seed);
        self.exo.cable_detached = !self.exo_powered;
        self.exo_out = ExosuitOutput::default();
        self.worn = true;
    }

    /// Take the exosuit off (calibration, rest, post-test): no exosuit outputs, EMG not read.
    pub fn doff_exosuit(&mut self) {
        self.worn = false;
        self.exo_out = ExosuitOutput::default();
        self.emg_out = EmgOutput::default();
    }

    /// Inject a fault (spasms go through [`Self::set_involuntary_torque`]).
    pub fn inject(&mut self, fault: Injection) {
        match fault {
            Injection::NanAngle => self.nan_angle = true,
            Injection::StuckLoadCell => self.exo.load_cell_stuck_n = Some(self.exo_out.load_cell_n),
            Injection::LostStimulator => self.stim_link_lost = true,
            Injection::SlackCable => self.exo.cable_detached = true,
            Injection::Spasm => {}
        }
    }

    /// End the injected sensor and link faults (after the trial: the post-test measures with a
    /// healthy IMU and stimulator link, no spasm).
    pub fn clear_injections(&mut self) {
        self.nan_angle = false;
        self.stim_link_lost = false;
        self.involuntary_torque_nm = 0.0;
    }

    /// Involuntary (spasm) torque acting from now on, N·m.
    #[inline]
    pub fn set_involuntary_torque(&mut self, torque_nm: f64) {
        self.involuntary_torque_nm = torque_nm;
    }

    /// The subject starts an isometric contraction attempt at `level`; returns the EMG ratio aimed at.
    pub fn begin_attempt(&mut self, level: IntentLevel) -> f64 {
        subject::begin_attempt(&self.p.subject, &mut self.subj, level)
    }

    /// The subject relaxes.
    pub fn relax(&mut self) {
        subject::relax(&mut self.subj);
    }

    /// An attempt is in progress.
    #[inline]
    pub fn attempting(&self) -> bool {
        matches!(self.subj.mode, subject::SubjectMode::Attempt { .. })
    }

    /// Integrate the idle muscle's pending time now (before reading its fatigue states).
    #[inline]
    pub fn sync_muscle(&mut self) {
        if self.idle_s > 0.0 {
            ding2007::advance(&self.p.muscle, &mut self.muscle, self.idle_s);
            self.idle_s = 0.0;
        }
    }

    /// True arm state.
    pub fn arm(&self) -> &ArmState { &self.arm }
    /// Muscle state.
    pub fn muscle(&self) -> &Ding2007State { &self.muscle }
    /// Exosuit outputs of the last step (default while not worn).
    pub fn exosuit(&self) -> &ExosuitOutput { &self.exo_out }
    /// EMG channel outputs of the last step (default while not read).
    pub fn emg(&self) -> &EmgOutput { &self.emg_out }
    /// Subject outputs of the last step.
    pub fn subject(&self) -> &SubjectOutput { &self.subj_out }
    /// PW the stimulator is delivering, µs.
    pub fn stim_pw_us(&self) -> f64 { self.stim_pw_us }
    /// True FES torque of the last step (force × f_v × r(θ) × train factor), N·m.
    pub fn fes_torque_nm(&self) -> f64 { self.tau_fes_nm }
    /// A pulse was delivered in the last step.
    pub fn pulse_delivered(&self) -> bool { self.pulse }
    /// Involuntary torque, N·m.
    pub fn involuntary_torque_nm(&self) -> f64 { self.involuntary_torque_nm }
    /// The motor is enabled by the last command (and powered in this condition).
    #[inline]
    pub fn motor_enabled(&self) -> bool { self.command.motor_enabled && self.exo_powered }
    /// Ticks simulated.
    pub fn ticks(&self) -> u64 { self.tick }
    /// Dynamic Arm Module on the true kinematics, I θ̈ + m g l_c sin θ (E-Eq 2.2), N·m.
    #[inline]
    pub fn dynamic_arm_torque_nm(&self) -> f64 {
        self.p.subject.arm().segment().inverse_dynamics_nm(&self.angle, self.arm.theta_ddot_rad_per_s2)
    }

    /// Stimulator: the last received PW (clamped), a watchdog when the link is lost; a new train's
    /// torque factor, lognormal with mean 1 (E[e^{σz − σ²/2}] = 1). Returns the pulse to deliver.
    #[inline]
    fn stimulate(&mut self, dt: f64) -> Option<Pulse> {
        // a train starts when the delivered PW goes from 0 to > 0
        let was_on = self.stim_pw_us > 0.0;
        if !self.stim_link_lost {
            self.stim_pw_us = clamp_pw_us(self.command.pw_us);
            self.stim_since_cmd_s = 0.0;
        } else {
            self.stim_since_cmd_s += dt;
            if self.stim_since_cmd_s >= self.p.stim_watchdog_s {
                self.stim_pw_us = 0.0;
            }
        }
        let stim_on = self.stim_pw_us > 0.0;
        let sigma = self.p.train_sigma;
        if stim_on && !was_on && sigma > 0.0 {
            let z = self.train_gauss.next(&mut self.train_rng);
            self.train_gain = crate::math::exp(sigma * z - 0.5 * sigma * sigma);
        }
        if stim_on && self.pulse_phase == 0 { Pulse::new(self.stim_pw_us * 1e-6, self.p.current_amp).ok() } else { None }
    }

    /// Muscle: one tick with `pulse`, or the idle muscle in steps of [`IDLE_STEP_S`] (an exact CN
    /// decay and one RK4 step, as `ding2007::advance`).
    #[inline]
    fn muscle_step(&mut self, pulse: Option<Pulse>, dt: f64) {
        let m = &self.muscle;
        let idle = pulse.is_none() && m.pulse_sum < 1e-12 && m.cn < 1e-12 && m.force_n < 1e-9;
        if idle {
            self.idle_s += dt;
            if self.idle_s >= IDLE_STEP_S - 0.5 * dt {
                self.sync_muscle();
            }
        } else {
            self.sync_muscle();
            ding2007::step_with(&self.p.muscle, &mut self.muscle, &self.p.muscle_k, pulse);
        }
    }
}

impl Device for SimulatedElbow<'_> {
    type Observation = ElbowObs;
    type Command = ElbowCommand;

    /// IMU angle and rate, load cell (not read in the FES condition), motor feedback, the
    /// stimulator's EMG and its acknowledgement.
    #[inline]
    fn read(&mut self) -> ElbowObs {
        ElbowObs {
            theta_rad: if self.nan_angle { f64::NAN } else { self.arm.theta_rad },
            theta_dot_rad_s: self.arm.theta_dot_rad_per_s,
            load_cell_n: if self.exo_powered { self.exo_out.load_cell_n } else { 0.0 },
            motor_velocity_rad_s: self.exo_out.motor_speed_rad_per_s,
            motor_torque_nm: self.exo_out.motor_torque_nm,
            emg: self.emg_out.emg_uv,
            emg_valid: self.emg_out.available,
            stim_ack: !self.stim_link_lost,
        }
    }

    #[inline]
    fn write(&mut self, command: &ElbowCommand) {
        self.command = *command;
    }
}

impl SimulatedDevice for SimulatedElbow<'_> {
    #[inline]
    fn advance(&mut self, dt_s: f64) {
        let p = self.p;
        let dt = dt_s;
        let pulse = self.stimulate(dt);
        let stim_on = self.stim_pw_us > 0.0;
        let force_before = self.muscle.force_n;
        self.muscle_step(pulse, dt);
        // force → elbow torque: F · f_v(shortening speed r θ̇) · r(θ) · train factor
        let r = p.biceps_moment_arm_m(&self.angle);
        let fv = if p.biceps_v_max_m_per_s > 0.0 && force_before > 0.0 {
            force_velocity_factor(r * self.arm.theta_dot_rad_per_s, p.biceps_v_max_m_per_s)
        } else {
            1.0
        };
        self.tau_fes_nm = force_before * fv * r * self.train_gain;
        self.pulse = pulse.is_some();
        self.subj_out = subject::step(&p.subject, &mut self.subj, dt);
        let tau_exo = if self.worn {
            self.emg_out = emg::step(p.subject.emg(), &mut self.emg, self.subj_out.activation, stim_on, dt);
            let input = ExosuitInput {
                speed_ref_rad_per_s: self.command.motor_velocity_rad_s,
                enabled: self.motor_enabled(),
                angle: self.angle,
                theta_dot_rad_per_s: self.arm.theta_dot_rad_per_s,
            };
            self.exo_out = exosuit::step(&p.exosuit, &mut self.exo, &input, dt);
            self.exo_out.elbow_torque_nm
        } else {
            // nobody reads the EMG: keep only the stimulation clock that decides when the
            // stimulator delivers EMG again (≈ 3 s after stimulation)
            self.emg.time_since_stim_s = if stim_on { 0.0 } else { self.emg.time_since_stim_s + dt };
            0.0
        };
        let input = ArmInput {
            fes_torque_nm: self.tau_fes_nm,
            exo_torque_nm: tau_exo,
            voluntary_torque_nm: self.subj_out.voluntary_torque_nm,
            external_torque_nm: self.involuntary_torque_nm,
        };
        arm::step(p.subject.arm(), &mut self.arm, &self.angle, &input, dt);
        self.angle = ElbowAngle::new(self.arm.theta_rad); // kinematics of the new state
        self.tick += 1;
        self.pulse_phase += 1;
        if self.pulse_phase == p.pulse_period_ticks {
            self.pulse_phase = 0;
        }
        self.t_s = self.tick as f64 * dt;
    }

    fn time_s(&self) -> f64 {
        self.t_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::elbow::session::{ElbowSession, ElbowSessionSpec};
    use crate::elbow::controller::Condition;

    fn params() -> ElbowPlantParams {
        *ElbowSession::new(ElbowSessionSpec::for_study(0, 5, Condition::Hybrid, 1)).unwrap().plant()
    }

    /// Through the seam: `read` reports the sensors (the true angle until the NaN-angle fault,
    /// which changes only the reading), `write` + `advance` move the physics: a stimulation
    /// train flexes the relaxed arm (exosuit off), a zero command lets it settle back.
    #[test]
    fn the_device_reads_its_sensors_and_advances_its_physics() {
        let p = params();
        let mut d = SimulatedElbow::new(&p, [1, 2, 3, 4], true);
        let cmd = ElbowCommand { pw_us: 400.0, ..ElbowCommand::OFF };
        let mut peak: f64 = 0.0;
        for _ in 0..1500 {
            let obs = d.read();
            assert_eq!(obs.theta_rad.to_bits(), d.arm().theta_rad.to_bits());
            assert!(obs.stim_ack);
            d.write(&cmd);
            d.advance(p.dt_s);
            peak = peak.max(d.arm().theta_rad);
        }
        assert_eq!(d.ticks(), 1500);
        assert!((d.time_s() - 1.5).abs() < 1e-12);
        assert!(peak > 0.5, "a 400-µs train flexes the arm: peak {peak} rad");
        assert!(d.fes_torque_nm() > 0.0 && d.stim_pw_us() == 400.0);
        d.inject(Injection::NanAngle);
        d.inject(Injection::LostStimulator);
        let obs = d.read();
        assert!(obs.theta_rad.is_nan() && d.arm().theta_rad.is_finite() && !obs.stim_ack);
        // the link is lost: the stimulator keeps the last PW until its watchdog stops it
        d.write(&ElbowCommand::OFF);
        for _ in 0..(p.stim_watchdog_s / p.dt_s) as usize + 2 {
            d.advance(p.dt_s);
        }
        assert_eq!(d.stim_pw_us(), 0.0);
        d.clear_injections();
        assert!(d.read().theta_rad.is_finite() && d.read().stim_ack);
    }

    /// The exosuit acts only while worn, and in the FES condition its cable is slack (no torque,
    /// the load cell reads 0).
    #[test]
    fn the_exosuit_pulls_only_when_worn_and_powered() {
        let p = params();
        let pull = ElbowCommand { motor_velocity_rad_s: 3.0, motor_enabled: true, motor_torque_limit_nm: 9.0, ..ElbowCommand::OFF };
        for powered in [true, false] {
            let mut d = SimulatedElbow::new(&p, [1, 2, 3, 4], powered);
            d.write(&pull);
            d.advance(p.dt_s);
            assert_eq!(d.exosuit().elbow_torque_nm, 0.0, "not worn");
            d.don_exosuit(2.0);
            for _ in 0..500 {
                d.write(&pull);
                d.advance(p.dt_s);
            }
            if powered {
                assert!(d.exosuit().elbow_torque_nm > 0.1 && d.read().load_cell_n > 1.0);
            } else {
                assert_eq!(d.exosuit().elbow_torque_nm, 0.0);
                assert_eq!(d.read().load_cell_n, 0.0);
            }
        }
    }
}
