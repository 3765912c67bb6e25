//! Every fault of the elbow controller's supervisor (the input checks of `ElbowController`)
//! is tested by breaking it (issue 11, item 6): one test per [`FaultCode`] drives the controller
//! into exactly that fault through its public API and checks the latched code, the Fault event,
//! the safe output (stimulation off; the cable paid out, then the motor disabled) and the latch;
//! the negative side (a reading on the bound, or a condition one tick too short, is not a fault)
//! pins the comparisons and the timers. `make mutants` checks that each test fails when its
//! check is removed (cargo-mutants).
//!
//! All construction of controller, parameters, curve and observations sits in the helpers at
//! the top ([`params`], [`controller`], [`limits`], [`obs`]), so that a restructuring of
//! `ElbowControllerParams` / `ElbowObs` is fixed up in one place.
use aanlab_core::elbow::controller::{Condition, ElbowCommand, ElbowController, ElbowControllerParams, ElbowObs, EventBuf, EventKind, FaultCode, Phase};
use aanlab_core::elbow::fes_charge::FesCurve;

// ---------------------------------------------------------------- helpers (construction only)

/// The stuck-load-cell band of these tests (N): a power of two, so that a reading exactly one
/// band away is exact in binary (the default 1e-6 N is not representable as a difference).
const STUCK_TOL_N: f64 = 1.0 / 1024.0;

/// The controller parameters of these tests: the defaults, with the stuck band above.
fn params() -> ElbowControllerParams {
    ElbowControllerParams { stuck_tol_n: STUCK_TOL_N, ..ElbowControllerParams::default() }
}

/// A controller in Break at t = 0 with [`params`] and the default FES curve.
fn controller(condition: Condition) -> ElbowController {
    controller_with(condition, |_| {})
}

/// [`controller`] with some parameters changed (a test that needs a bound it can hit exactly).
fn controller_with(condition: Condition, change: impl FnOnce(&mut ElbowControllerParams)) -> ElbowController {
    let mut p = params();
    change(&mut p);
    ElbowController::new(p, condition, FesCurve::default()).unwrap()
}

/// Cable length between the suit's anchors L(θ) (m), E-Eq 2.4's geometry.
fn cable_length_m(theta_rad: f64) -> f64 {
    params().cable.length_m(theta_rad)
}

/// The supervisor limits of [`params`] the tests use, durations in ticks.
struct Limits {
    dt_s: f64,
    theta_min_rad: f64,
    theta_max_rad: f64,
    theta_rest_rad: f64,
    velocity_fault_rad_s: f64,
    velocity_fault_ticks: usize,
    load_cell_max_n: f64,
    stuck_tol_n: f64,
    stuck_ticks: usize,
    stuck_motion_rad_s: f64,
    slack_force_n: f64,
    slack_ticks: usize,
    slack_min_ref_nm: f64,
    pulley_radius_m: f64,
    /// dt/(τ + dt) of the load-cell low-pass of the slack check.
    load_cell_alpha: f64,
    ack_ticks: usize,
    release_ticks: usize,
    release_velocity_rad_s: f64,
    motor_torque_limit_nm: f64,
}

fn limits() -> Limits {
    let p = params();
    let ticks = |d: f64| (d / p.dt_s).round() as usize;
    Limits {
        dt_s: p.dt_s,
        theta_min_rad: p.theta_min_rad,
        theta_max_rad: p.theta_max_rad,
        theta_rest_rad: p.theta_rest_rad,
        velocity_fault_rad_s: p.velocity_fault_rad_s,
        velocity_fault_ticks: ticks(p.velocity_fault_duration_s),
        load_cell_max_n: p.load_cell_max_n,
        stuck_tol_n: p.stuck_tol_n,
        stuck_ticks: ticks(p.stuck_duration_s),
        stuck_motion_rad_s: p.stuck_motion_rad_s,
        slack_force_n: p.slack_force_n,
        slack_ticks: ticks(p.slack_duration_s),
        slack_min_ref_nm: p.slack_min_ref_nm,
        pulley_radius_m: p.cable.pulley_radius_m,
        load_cell_alpha: p.dt_s / (p.load_cell_filter_tau_s + p.dt_s),
        ack_ticks: ticks(p.ack_timeout_s),
        release_ticks: ticks(p.release_duration_s),
        release_velocity_rad_s: p.release_velocity_rad_s,
        motor_torque_limit_nm: p.motor_torque_limit_nm,
    }
}

/// Sensor readings: angle, velocity, load cell; motor feedback 0, no EMG, stimulator acknowledging.
fn obs(theta_rad: f64, theta_dot_rad_s: f64, load_cell_n: f64) -> ElbowObs {
    ElbowObs { theta_rad, theta_dot_rad_s, load_cell_n, stim_ack: true, ..Default::default() }
}

/// [`obs`] with EMG.
fn obs_emg(theta_rad: f64, load_cell_n: f64, emg: f64) -> ElbowObs {
    ElbowObs { emg, emg_valid: true, ..obs(theta_rad, 0.0, load_cell_n) }
}

/// [`obs`] without the stimulator's acknowledgement.
fn obs_no_ack(theta_rad: f64, load_cell_n: f64) -> ElbowObs {
    ElbowObs { stim_ack: false, ..obs(theta_rad, 0.0, load_cell_n) }
}

// ---------------------------------------------------------------- the rig

/// A tensioned, healthy cable reading (N).
const TENSION_N: f64 = 10.0;

/// Controller + the events of every tick.
struct Rig {
    c: ElbowController,
    buf: EventBuf,
    events: Vec<(f64, EventKind)>,
    last: ElbowCommand,
}

impl Rig {
    fn new(condition: Condition) -> Self {
        Self::with(controller(condition))
    }

    fn with(c: ElbowController) -> Self {
        Rig { c, buf: EventBuf::new(), events: Vec::new(), last: ElbowCommand::OFF }
    }

    fn tick(&mut self, o: &ElbowObs) -> ElbowCommand {
        self.last = self.c.step_into(o, &mut self.buf);
        self.events.extend(self.buf.as_slice().iter().map(|e| (e.t_s, e.kind)));
        self.last
    }

    /// `n` ticks of `o`; the 1-based tick on which a fault latched, if one did.
    fn run(&mut self, n: usize, o: &ElbowObs) -> Option<usize> {
        for i in 1..=n {
            self.tick(o);
            if self.c.state().fault.is_some() {
                return Some(i);
            }
        }
        None
    }

    fn fault(&self) -> Option<FaultCode> {
        self.c.state().fault
    }

    fn phase(&self) -> Phase {
        self.c.state().phase
    }

    /// Break → Flexion by the intention protocol: 2.5 s of EMG baseline at rest, then a
    /// contraction (the arm stays at θ_rest, the cable tensioned).
    fn to_flexion(&mut self) {
        let l = limits();
        let rest = l.theta_rest_rad;
        assert_eq!(self.run(2500, &obs_emg(rest, TENSION_N, 10.0)), None);
        for i in 0..2000 {
            let emg = 10.0 + 9.0 * (core::f64::consts::PI * i as f64 * l.dt_s).sin();
            self.tick(&obs_emg(rest, TENSION_N, emg));
            assert_eq!(self.fault(), None);
            if self.phase() == Phase::Flexion {
                return;
            }
        }
        panic!("no intention detected");
    }

    /// Flexion → Extension: the arm reaches θ_ref.
    fn to_extension(&mut self) {
        self.to_flexion();
        let target = self.c.state().theta_ref_rad;
        self.tick(&obs(target, 0.0, TENSION_N));
        assert_eq!((self.phase(), self.fault()), (Phase::Extension, None));
    }

    /// Flexion → Compensation: the arm stays short of θ_ref for the flexion and the wait.
    fn to_compensation(&mut self) {
        self.to_flexion();
        let stalled = obs(limits().theta_rest_rad + 0.1, 0.0, TENSION_N);
        for _ in 0..6000 {
            self.tick(&stalled);
            assert_eq!(self.fault(), None);
            if self.phase() == Phase::Compensation {
                return;
            }
        }
        panic!("no Compensation");
    }
}

// ---------------------------------------------------------------- assertions

/// `code` latched on the last tick: state, time, events, and the safe output of that tick.
fn assert_latched(r: &Rig, code: FaultCode) {
    let s = r.c.state();
    assert_eq!(s.fault, Some(code));
    assert_eq!(s.phase, Phase::Fault);
    assert_eq!(s.fault_t_s, s.t_s, "latched on this tick");
    let faults: Vec<_> = r.events.iter().filter(|(_, k)| matches!(k, EventKind::Fault { .. })).collect();
    assert_eq!(faults.len(), 1, "one Fault event: {:?}", r.events);
    assert_eq!(*faults[0], (s.t_s, EventKind::Fault { code }));
    let to_fault = r.events.iter().filter(|(_, k)| matches!(k, EventKind::Phase { to: Phase::Fault, .. })).count();
    assert_eq!(to_fault, 1);
    assert_eq!(r.last.pw_us, 0.0, "stimulation off on the fault tick");
    assert_eq!(s.command, r.last);
}

/// After the latch: the fault stays through healthy readings, the stimulation stays off, the
/// cable is paid out for the release time if the motor was on (else the motor is off at once),
/// then the motor is disabled with zero torque. An operator reset returns to Break.
fn assert_safe_state_then_reset(r: &mut Rig, code: FaultCode, motor_was_on: bool) {
    let l = limits();
    let healthy = obs(l.theta_rest_rad, 0.0, TENSION_N);
    let mut releasing = if motor_was_on { 1 } else { 0 }; // the fault tick itself paid out
    let check = |c: &ElbowCommand, releasing: bool| {
        assert_eq!(c.pw_us, 0.0);
        if releasing {
            assert!(c.motor_enabled && c.motor_velocity_rad_s == -l.release_velocity_rad_s, "{c:?}");
            assert!(c.motor_torque_limit_nm == l.motor_torque_limit_nm);
        } else {
            assert!(!c.motor_enabled && c.motor_torque_limit_nm == 0.0 && c.motor_velocity_rad_s == 0.0, "{c:?}");
        }
    };
    check(&r.last, motor_was_on);
    for _ in 0..l.release_ticks + 50 {
        let c = r.tick(&healthy);
        assert_eq!(r.fault(), Some(code));
        assert_eq!(r.phase(), Phase::Fault);
        let rel = motor_was_on && releasing < l.release_ticks;
        check(&c, rel);
        if rel {
            releasing += 1;
        }
    }
    assert_eq!(releasing, if motor_was_on { l.release_ticks } else { 0 });
    let ev = r.c.reset_fault();
    assert_eq!(ev.as_slice().len(), 1);
    assert!(matches!(ev.as_slice()[0].kind, EventKind::Phase { from: Phase::Fault, to: Phase::Break }));
    assert_eq!((r.fault(), r.phase()), (None, Phase::Break));
    assert!(r.c.state().fault_t_s.is_nan());
    assert_eq!(r.run(100, &healthy), None);
}

// ---------------------------------------------------------------- healthy operation

#[test]
fn healthy_readings_never_fault() {
    for cond in [Condition::Exo, Condition::Fes, Condition::Hybrid] {
        let mut r = Rig::new(cond);
        let l = limits();
        // Break with the arm moving moderately and a live (noisy) load cell
        for i in 0..3000 {
            let t = i as f64 * l.dt_s;
            let theta = l.theta_rest_rad + 0.2 * (1.0 - (2.0 * t).cos());
            let o = obs(theta, 0.4 * (2.0 * t).sin(), TENSION_N + 0.01 * (37.0 * t).sin());
            r.tick(&o);
            assert_eq!(r.fault(), None, "{cond:?} t {t}");
        }
        let mut r = Rig::new(cond);
        r.to_flexion();
        // a whole flexion and wait with the arm stalled: no fault
        assert_eq!(r.run(3000, &obs(l.theta_rest_rad + 0.1, 0.0, TENSION_N)), None);
        assert!(r.events.iter().all(|(_, k)| !matches!(k, EventKind::Fault { .. })));
    }
}

// ---------------------------------------------------------------- FaultCode::NonFiniteInput

#[test]
fn non_finite_reading_latches_non_finite_input() {
    type Set = fn(&mut ElbowObs, f64);
    let slots: [Set; 5] = [
        |o, v| o.theta_rad = v,
        |o, v| o.theta_dot_rad_s = v,
        |o, v| o.load_cell_n = v,
        |o, v| o.motor_velocity_rad_s = v,
        |o, v| o.motor_torque_nm = v,
    ];
    let l = limits();
    for (i, set) in slots.iter().enumerate() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut r = Rig::new(Condition::Hybrid);
            let mut o = obs(l.theta_rest_rad, 0.2, TENSION_N);
            o.motor_velocity_rad_s = 1.0;
            o.motor_torque_nm = 0.3;
            assert_eq!(r.run(20, &o), None);
            set(&mut o, bad);
            assert_eq!(r.run(1, &o), Some(1), "slot {i} = {bad}");
            assert_latched(&r, FaultCode::NonFiniteInput);
            assert!(r.last.motor_velocity_rad_s.is_finite() && r.last.motor_torque_limit_nm.is_finite());
            assert_safe_state_then_reset(&mut r, FaultCode::NonFiniteInput, true);
        }
    }
}

// ---------------------------------------------------------------- FaultCode::AngleOutOfRange

#[test]
fn angle_outside_its_range_latches_angle_out_of_range() {
    let l = limits();
    // on the bounds: plausible
    for theta in [l.theta_min_rad, l.theta_max_rad] {
        let mut r = Rig::new(Condition::Exo);
        assert_eq!(r.run(200, &obs(theta, 0.0, TENSION_N)), None);
    }
    // one ulp beyond: a fault on that tick
    let below = -f64::from_bits(l.theta_min_rad.abs().to_bits() + 1);
    let above = f64::from_bits(l.theta_max_rad.to_bits() + 1);
    for theta in [below, above, -1.0, 3.5] {
        let mut r = Rig::new(Condition::Exo);
        assert_eq!(r.run(20, &obs(l.theta_rest_rad, 0.0, TENSION_N)), None);
        assert_eq!(r.run(1, &obs(theta, 0.0, TENSION_N)), Some(1), "θ {theta}");
        assert_latched(&r, FaultCode::AngleOutOfRange);
        assert_safe_state_then_reset(&mut r, FaultCode::AngleOutOfRange, true);
    }
}

// ---------------------------------------------------------------- FaultCode::ExcessiveVelocity

#[test]
fn fast_flexion_in_break_latches_excessive_velocity_after_its_duration() {
    let l = limits();
    let n = l.velocity_fault_ticks;
    let v = l.velocity_fault_rad_s;
    let fast = obs(1.0, v + 0.01, TENSION_N);
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(20, &obs(1.0, 0.0, TENSION_N)), None);
    assert_eq!(r.run(n, &fast), Some(n), "latched on the {n}th fast tick");
    assert_latched(&r, FaultCode::ExcessiveVelocity);
    assert_safe_state_then_reset(&mut r, FaultCode::ExcessiveVelocity, true);
    // interrupted bursts one tick short are glitches (the timer restarts)
    let mut r = Rig::new(Condition::Exo);
    for _ in 0..5 {
        assert_eq!(r.run(n - 1, &fast), None);
        assert_eq!(r.run(1, &obs(1.0, 0.0, TENSION_N)), None);
    }
    // exactly on the bound, for long: not a fault
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(300, &obs(1.0, v, TENSION_N)), None); // (shorter than the stuck-cell time)
}

#[test]
fn fast_extension_is_a_fault_only_while_driving_the_flexion() {
    let l = limits();
    let n = l.velocity_fault_ticks;
    let v = l.velocity_fault_rad_s;
    // Break and Extension: the arm falling under gravity is not a fault, a spasm is
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(300, &obs(1.0, -(v + 5.0), TENSION_N)), None);
    let mut r = Rig::new(Condition::Hybrid);
    r.to_extension();
    let theta = r.c.state().theta_ref_rad;
    assert_eq!(r.run(300, &obs(theta, -(v + 5.0), TENSION_N)), None);
    assert_eq!(r.phase(), Phase::Extension);
    assert_eq!(r.run(n, &obs(theta, v + 0.01, TENSION_N)), Some(n));
    assert_latched(&r, FaultCode::ExcessiveVelocity);
    // Flexion and Compensation: any fast motion
    for to_compensation in [false, true] {
        let mut r = Rig::new(Condition::Hybrid);
        if to_compensation {
            r.to_compensation();
        } else {
            r.to_flexion();
        }
        let theta = l.theta_rest_rad + 0.1;
        assert_eq!(r.run(300, &obs(theta, -v, TENSION_N)), None, "on the bound");
        assert_eq!(r.run(n - 1, &obs(theta, -(v + 0.01), TENSION_N)), None);
        assert_eq!(r.run(1, &obs(theta, -(v + 0.01), TENSION_N)), Some(1));
        assert_latched(&r, FaultCode::ExcessiveVelocity);
        assert_safe_state_then_reset(&mut r, FaultCode::ExcessiveVelocity, true);
    }
    let mut r = Rig::new(Condition::Hybrid);
    r.to_flexion();
    assert_eq!(r.run(n, &obs(l.theta_rest_rad + 0.1, v + 0.01, TENSION_N)), Some(n));
    assert_latched(&r, FaultCode::ExcessiveVelocity);
}

// ---------------------------------------------------------------- FaultCode::LoadCellOverload

#[test]
fn load_cell_above_its_rated_load_latches_load_cell_overload() {
    let l = limits();
    let max = l.load_cell_max_n;
    for cond in [Condition::Exo, Condition::Fes, Condition::Hybrid] {
        // on the rated load: not a fault
        let mut r = Rig::new(cond);
        assert_eq!(r.run(300, &obs(1.0, 0.0, max)), None);
        // one ulp above: a fault on that very tick
        let mut r = Rig::new(cond);
        assert_eq!(r.run(20, &obs(1.0, 0.0, TENSION_N)), None);
        assert_eq!(r.run(1, &obs(1.0, 0.0, f64::from_bits(max.to_bits() + 1))), Some(1), "{cond:?}");
        assert_latched(&r, FaultCode::LoadCellOverload);
        assert_safe_state_then_reset(&mut r, FaultCode::LoadCellOverload, cond != Condition::Fes);
    }
    // during a stimulated flexion too
    let mut r = Rig::new(Condition::Hybrid);
    r.to_flexion();
    assert_eq!(r.run(1, &obs(l.theta_rest_rad, 0.0, 2.0 * max)), Some(1));
    assert_latched(&r, FaultCode::LoadCellOverload);
}

// ---------------------------------------------------------------- FaultCode::StimulatorAckLost

#[test]
fn lost_stimulator_acknowledgement_while_stimulating_latches_stimulator_ack_lost() {
    let l = limits();
    let n = l.ack_ticks;
    for cond in [Condition::Fes, Condition::Hybrid] {
        let mut r = Rig::new(cond);
        r.to_flexion();
        let rest = l.theta_rest_rad;
        assert_eq!(r.run(5, &obs(rest, 0.0, TENSION_N)), None);
        assert!(r.last.pw_us > 0.0, "stimulating: {:?}", r.last);
        // one tick short, acknowledged again, one tick short: not a fault
        for _ in 0..3 {
            assert_eq!(r.run(n - 1, &obs_no_ack(rest, TENSION_N)), None, "{cond:?}");
            assert!(r.last.pw_us > 0.0);
            assert_eq!(r.run(1, &obs(rest, 0.0, TENSION_N)), None);
        }
        assert_eq!(r.run(n, &obs_no_ack(rest, TENSION_N)), Some(n), "{cond:?}: latched on the {n}th unacknowledged tick");
        assert_latched(&r, FaultCode::StimulatorAckLost);
        assert_safe_state_then_reset(&mut r, FaultCode::StimulatorAckLost, cond != Condition::Fes);
    }
}

#[test]
fn no_acknowledgement_without_stimulation_is_not_a_fault() {
    let l = limits();
    for cond in [Condition::Exo, Condition::Fes, Condition::Hybrid] {
        // Break: no stimulation, so no acknowledgement expected
        let mut r = Rig::new(cond);
        assert_eq!(r.run(1000, &obs_no_ack(l.theta_rest_rad, TENSION_N)), None, "{cond:?}");
        assert_eq!(r.last.pw_us, 0.0);
    }
    // the exosuit-only flexion does not stimulate either
    let mut r = Rig::new(Condition::Exo);
    r.to_flexion();
    assert_eq!(r.run(1000, &obs_no_ack(l.theta_rest_rad, TENSION_N)), None);
    assert_eq!(r.last.pw_us, 0.0);
}

// ---------------------------------------------------------------- FaultCode::LoadCellStuck

#[test]
fn constant_load_cell_while_the_elbow_moves_latches_load_cell_stuck() {
    let l = limits();
    let n = l.stuck_ticks;
    let moving = l.stuck_motion_rad_s + 0.4;
    for cond in [Condition::Exo, Condition::Hybrid] {
        let mut r = Rig::new(cond);
        assert_eq!(r.run(20, &obs(0.8, 0.0, 20.0)), None);
        assert_eq!(r.run(n, &obs(0.8, moving, 20.0)), Some(n), "{cond:?}: latched after the stuck duration");
        assert_latched(&r, FaultCode::LoadCellStuck);
        assert_safe_state_then_reset(&mut r, FaultCode::LoadCellStuck, true);
        // within the band (on its edge) still counts as constant
        let mut r = Rig::new(cond);
        assert_eq!(r.run(20, &obs(0.8, 0.0, 20.0)), None);
        let mut latched = None;
        for i in 1..=n {
            let f = if i % 2 == 1 { 20.0 + l.stuck_tol_n } else { 20.0 };
            r.tick(&obs(0.8, moving, f));
            if r.fault().is_some() {
                latched = Some(i);
                break;
            }
        }
        assert_eq!(latched, Some(n));
        assert_latched(&r, FaultCode::LoadCellStuck);
    }
}

#[test]
fn a_live_slack_or_resting_load_cell_is_not_stuck() {
    let l = limits();
    let moving = l.stuck_motion_rad_s + 0.4;
    let long = 3 * l.stuck_ticks;
    // a live cell: readings change by more than the band
    let mut r = Rig::new(Condition::Exo);
    for i in 0..long {
        let f = 20.0 + if i % 2 == 0 { 2.0 * l.stuck_tol_n } else { 0.0 };
        r.tick(&obs(0.8, moving, f));
        assert_eq!(r.fault(), None);
    }
    // the elbow not moving (on the motion bound): a constant reading is expected
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(long, &obs(0.8, l.stuck_motion_rad_s, 20.0)), None);
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(long, &obs(0.8, -l.stuck_motion_rad_s, 20.0)), None);
    // the cable not tensioned (on the slack bound): a constant reading is expected
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(long, &obs(0.8, moving, l.slack_force_n)), None);
    // FES only: the motor is off, the cable slack, nothing to check
    let mut r = Rig::new(Condition::Fes);
    assert_eq!(r.run(long, &obs(0.8, moving, 20.0)), None);
    // a moving elbow in the extension direction counts as moving
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(20, &obs(0.8, 0.0, 20.0)), None);
    assert_eq!(r.run(l.stuck_ticks, &obs(0.8, -moving, 20.0)), Some(l.stuck_ticks));
    assert_latched(&r, FaultCode::LoadCellStuck);
}

// ---------------------------------------------------------------- FaultCode::CableSlack

#[test]
fn slack_cable_while_the_exosuit_should_pull_latches_cable_slack() {
    let l = limits();
    // 30° in Break: the exosuit holds 80 % of gravity (≈ 1.3 N·m), the cable reads 0
    let theta = 30f64.to_radians();
    for cond in [Condition::Exo, Condition::Hybrid] {
        let mut r = Rig::new(cond);
        assert_eq!(r.run(20, &obs(theta, 0.0, TENSION_N)), None);
        let t0 = r.c.state().t_s;
        let at = r.run(3 * l.slack_ticks, &obs(theta, 0.0, 0.0));
        assert!(at.is_some(), "{cond:?}: no slack fault");
        // the low-passed reading (first order, from 10 N) falls below the slack force after
        // `below` ticks, then the slack must last its duration
        let below = (1..).find(|&n| TENSION_N * (1.0 - l.load_cell_alpha).powi(n) < l.slack_force_n).unwrap() as usize;
        let ticks = ((r.c.state().t_s - t0) / l.dt_s).round() as usize;
        assert_eq!(at, Some(ticks));
        assert!(ticks.abs_diff(below + l.slack_ticks) <= 1, "{cond:?}: slack fault after {ticks} ticks, expected {below} + {}", l.slack_ticks);
        assert_latched(&r, FaultCode::CableSlack);
        assert_safe_state_then_reset(&mut r, FaultCode::CableSlack, true);
    }
}

#[test]
fn a_cable_that_is_not_slack_or_not_needed_is_not_a_fault() {
    let l = limits();
    let theta = 30f64.to_radians();
    let long = 2 * l.slack_ticks;
    // on the slack bound: tensioned
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(long, &obs(theta, 0.0, l.slack_force_n)), None);
    // the exosuit need not pull (arm extended: no gravity torque)
    let mut r = Rig::new(Condition::Exo);
    assert_eq!(r.run(long, &obs(0.0, 0.0, 0.0)), None);
    // FES only: the motor is off, the cable slack by design
    let mut r = Rig::new(Condition::Fes);
    assert_eq!(r.run(long, &obs(theta, 0.0, 0.0)), None);
    // slack interrupted by tension before its duration: the timer restarts
    let mut r = Rig::new(Condition::Exo);
    for _ in 0..3 {
        assert_eq!(r.run(l.slack_ticks - 50, &obs(theta, 0.0, 0.0)), None);
        assert_eq!(r.run(300, &obs(theta, 0.0, TENSION_N)), None);
    }
}

#[test]
fn slack_latches_once_the_reel_in_exceeds_the_cable_the_motion_took_up() {
    // With a 2 m excess the reel-in, not the duration, decides when the slack latches. The
    // reel-in is the commanded motor velocity (seen in the commands) times the pulley radius,
    // summed over the slack; the take-up is L(θ at the slack's start) − L(θ): the arm flexes
    // slowly, shortening the cable path.
    let l = limits();
    let excess = 2.0;
    let mut r = Rig::with(controller_with(Condition::Exo, |p| p.slack_excess_m = excess));
    let theta0 = 30f64.to_radians();
    let omega = 0.2;
    assert_eq!(r.run(20, &obs(theta0, 0.0, TENSION_N)), None);
    let mut lc = TENSION_N;
    let (mut slack_ticks, mut reel, mut len0) = (0usize, 0.0, 0.0);
    for i in 1..=9000 {
        let theta = theta0 + omega * i as f64 * l.dt_s;
        let (tau_ref_exo, last) = (r.c.state().tau_ref_exo_nm, r.last);
        lc += l.load_cell_alpha * (0.0 - lc);
        if tau_ref_exo > l.slack_min_ref_nm && lc < l.slack_force_n {
            if slack_ticks == 0 {
                reel = 0.0;
                len0 = cable_length_m(theta);
            }
            slack_ticks += 1;
            reel += last.motor_velocity_rad_s * l.pulley_radius_m * l.dt_s;
        } else {
            slack_ticks = 0;
        }
        let expect = slack_ticks >= l.slack_ticks && reel - (len0 - cable_length_m(theta)) >= excess;
        r.tick(&obs(theta, omega, 0.0));
        if expect || r.fault().is_some() {
            assert!(expect && r.fault().is_some(), "tick {i}: expected {expect}, fault {:?} (slack {slack_ticks} ticks, reel {reel} m, take-up {} m)", r.fault(), len0 - cable_length_m(theta));
            assert!(slack_ticks > l.slack_ticks + 100, "precondition: the excess decided ({slack_ticks} ticks)");
            assert!(len0 - cable_length_m(theta) > 0.02, "precondition: the motion took up cable");
            assert_latched(&r, FaultCode::CableSlack);
            return;
        }
    }
    panic!("no slack fault (reel {reel} m)");
}

#[test]
fn slack_needs_the_exosuit_to_pull_more_than_the_bound() {
    // the bound is strict: with `slack_min_ref_nm` set to exactly the reference the static arm
    // at 30° gets (80 % of its gravity torque, the same every tick), the slack is not a fault;
    // with the bound just below, it is
    let l = limits();
    let theta = 30f64.to_radians();
    let mut probe = Rig::new(Condition::Exo);
    probe.run(2, &obs(theta, 0.0, TENSION_N));
    let tau_ref = probe.c.state().tau_ref_exo_nm;
    assert!(tau_ref > 1.0, "{tau_ref}");
    let mut r = Rig::with(controller_with(Condition::Exo, |p| p.slack_min_ref_nm = tau_ref));
    assert_eq!(r.run(2 * l.slack_ticks, &obs(theta, 0.0, 0.0)), None);
    assert_eq!(r.c.state().tau_ref_exo_nm, tau_ref);
    let mut r = Rig::with(controller_with(Condition::Exo, |p| p.slack_min_ref_nm = tau_ref * (1.0 - 1e-9)));
    assert!(r.run(2 * l.slack_ticks, &obs(theta, 0.0, 0.0)).is_some());
    assert_latched(&r, FaultCode::CableSlack);
}

#[test]
fn the_slack_filter_starts_at_the_first_reading() {
    // a cable tensioned just above the slack force from the first tick is never slack, also
    // with a slow (1 s) filter that would take seconds to rise from 0 to the reading
    let l = limits();
    let mut r = Rig::with(controller_with(Condition::Exo, |p| p.load_cell_filter_tau_s = 1.0));
    let f = l.slack_force_n + 0.02;
    assert_eq!(r.run(2 * l.slack_ticks, &obs(30f64.to_radians(), 0.0, f)), None);
}
