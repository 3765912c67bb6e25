//! Every fault of the gait safety supervisor (`aanlab_core::safety`) is tested by breaking it
//! (issue 11, item 6): one test per [`FaultCode`] drives [`Supervisor::filter`] into exactly that
//! fault and checks the latched code, the safe output (zero torque, `safe_state`) and the
//! latch; the negative side (a value on the bound is not a fault) pins every `>` against `>=`.
//! `make mutants` checks that each test fails when its check is removed (cargo-mutants).
//!
//! All construction of observations, commands and supervisors sits in the helpers at the top,
//! so that a change of `GaitObservation` / `GaitCommand` is fixed up in one place. The
//! observations set only what the supervisor reads.
use aanlab_core::gait::impedance::{ControlMode, GaitCommand, GaitController, GaitControllerParams, GaitObservation};
use aanlab_core::gait::kinematics::LegGeometry;
use aanlab_core::math::Vec2;
use aanlab_core::safety::{FaultCode, SafeCommand, Supervisor, SupervisorParams};

// ---------------------------------------------------------------- helpers (construction only)

/// Supervisor with the default limits.
fn supervisor() -> Supervisor {
    supervisor_with(SupervisorParams::default())
}

/// Supervisor with the given limits.
fn supervisor_with(p: SupervisorParams) -> Supervisor {
    Supervisor::new(p).unwrap()
}

/// A healthy observation sampled at `t_s`: measured = reference, every optional measurement
/// present and well inside its limit, every value non-zero.
fn obs(t_s: f64) -> GaitObservation {
    let mut o = GaitObservation::new(t_s, 0.7, true, Vec2::new(0.3, 0.6), Vec2::new(0.1, -0.2), Vec2::new(0.3, 0.6), Vec2::new(0.1, -0.2));
    o.x_ref = Some(Vec2::new(0.12, -0.81));
    o.xd_ref = Some(Vec2::new(0.4, 0.05));
    o.tau_interaction_nm = Some(Vec2::new(5.0, -4.0));
    o.f_interaction_n = Some(Vec2::new(10.0, -20.0));
    o
}

/// The observation's scalar slots the supervisor must check for finiteness, as setters.
/// (Slot 0 is the supervisor time, passed beside the observation.)
const OBS_SLOTS: usize = 19;
fn set_obs_slot(t: &mut f64, o: &mut GaitObservation, slot: usize, v: f64) {
    fn opt(x: &mut Option<Vec2>) -> &mut Vec2 {
        x.as_mut().unwrap()
    }
    match slot {
        0 => *t = v,
        1 => o.t_s = v,
        2 => o.phase = v,
        3 => o.q.x = v,
        4 => o.q.y = v,
        5 => o.qd.x = v,
        6 => o.qd.y = v,
        7 => o.q_ref.x = v,
        8 => o.q_ref.y = v,
        9 => o.qd_ref.x = v,
        10 => o.qd_ref.y = v,
        11 => opt(&mut o.x_ref).x = v,
        12 => opt(&mut o.x_ref).y = v,
        13 => opt(&mut o.xd_ref).x = v,
        14 => opt(&mut o.xd_ref).y = v,
        15 => opt(&mut o.tau_interaction_nm).x = v,
        16 => opt(&mut o.tau_interaction_nm).y = v,
        17 => opt(&mut o.f_interaction_n).x = v,
        18 => opt(&mut o.f_interaction_n).y = v,
        _ => unreachable!(),
    }
}

/// A controller command with the given torque, measured ankle `x` and reference ankle `x_ref`
/// (the fields the supervisor reads); the rest is what a real controller step produced.
fn command(tau_nm: Vec2, x: Vec2, x_ref: Vec2) -> GaitCommand {
    let g = LegGeometry::new(0.43, 0.45, Vec2::new(-0.05, -0.07), Vec2::new(0.15, -0.07)).unwrap();
    let mut c = GaitController::new(GaitControllerParams::new(ControlMode::Hybrid, g)).unwrap().step(&obs(0.0));
    c.tau_nm = tau_nm;
    c.x = x;
    c.x_ref = x_ref;
    c
}

/// A healthy command: moderate torque, ankle on its reference.
fn good_command() -> GaitCommand {
    command(Vec2::new(12.5, -7.25), Vec2::new(0.12, -0.81), Vec2::new(0.12, -0.81))
}

/// The next representable value above `x` (away from zero for negative `x` too: |x| grows).
fn just_beyond(x: f64) -> f64 {
    f64::from_bits(x.to_bits() + 1)
}

// ---------------------------------------------------------------- assertions

/// The tick went to the safe state because of `code`, which latched at `t_s`.
fn assert_latched(s: &Supervisor, out: &SafeCommand, code: FaultCode, t_s: f64) {
    assert_eq!(out.fault, code, "{out:?}");
    assert!(out.safe_state, "{out:?}");
    assert_eq!(out.tau_nm, Vec2::zeros(), "safe state must command zero torque");
    assert!(!out.saturated);
    assert!(s.state.latched);
    assert_eq!(s.state.fault, code);
    assert!(s.state.latched_at_s == t_s || (t_s.is_nan() && s.state.latched_at_s.is_nan()), "latched at {}", s.state.latched_at_s);
    assert!(s.state.fault_count >= 1);
}

/// The tick passed: no fault, no safe state, the torque passed unchanged (no saturation).
fn assert_passes(s: &Supervisor, out: &SafeCommand, cmd: &GaitCommand) {
    assert_eq!(out.fault, FaultCode::None, "{out:?}");
    assert!(!out.safe_state && !s.state.latched && s.state.fault == FaultCode::None, "{out:?}");
    assert_eq!(out.tau_nm, cmd.tau_nm);
    assert_eq!(s.state.fault_count, 0);
}

/// One tick of a fresh supervisor with `p`, an observation and a command.
fn one_tick(p: SupervisorParams, t: f64, o: &GaitObservation, c: &GaitCommand) -> (Supervisor, SafeCommand) {
    let mut s = supervisor_with(p);
    let out = s.filter(t, o, c);
    (s, out)
}

// ---------------------------------------------------------------- healthy operation

#[test]
fn healthy_ticks_pass_the_command_unchanged() {
    let mut s = supervisor();
    let c = good_command();
    for i in 0..50 {
        // supervisor clock 1 s + i ms, samples 5 ms old
        let t = 1.0 + i as f64 * 1e-3;
        let out = s.filter(t, &obs(t - 0.005), &c);
        assert_passes(&s, &out, &c);
        assert!(!out.saturated);
    }
    assert_eq!(s.state.saturation_count, 0);
    assert!(s.state.latched_at_s.is_nan());
    // without the optional measurements too
    let mut o = GaitObservation::new(2.0, 0.2, false, Vec2::new(0.1, 0.2), Vec2::zeros(), Vec2::new(0.1, 0.2), Vec2::zeros());
    o.x_ref = None;
    let out = s.filter(2.0, &o, &c);
    assert_passes(&s, &out, &c);
}

#[test]
fn defaults_are_the_documented_limits() {
    let p = SupervisorParams::default();
    assert_eq!(p.tau_max_nm, Vec2::new(100.0, 100.0));
    assert_eq!(p.max_joint_deviation_rad, Vec2::new(20f64.to_radians(), 20f64.to_radians()));
    assert_eq!(p.max_ankle_deviation_m, 0.15);
    assert_eq!(p.max_interaction_torque_nm, Vec2::new(60.0, 60.0));
    assert_eq!(p.max_interaction_force_n, 300.0);
    assert_eq!(p.stale_timeout_s, 0.01);
    assert_eq!(supervisor().params, p);
}

#[test]
fn every_limit_must_be_positive() {
    type Set = fn(&mut SupervisorParams, f64);
    let fields: [(&str, Set); 9] = [
        ("supervisor.tau_max_nm", |p, v| p.tau_max_nm.x = v),
        ("supervisor.tau_max_nm", |p, v| p.tau_max_nm.y = v),
        ("supervisor.max_joint_deviation_rad", |p, v| p.max_joint_deviation_rad.x = v),
        ("supervisor.max_joint_deviation_rad", |p, v| p.max_joint_deviation_rad.y = v),
        ("supervisor.max_interaction_torque_nm", |p, v| p.max_interaction_torque_nm.x = v),
        ("supervisor.max_interaction_torque_nm", |p, v| p.max_interaction_torque_nm.y = v),
        ("supervisor.max_ankle_deviation_m", |p, v| p.max_ankle_deviation_m = v),
        ("supervisor.max_interaction_force_n", |p, v| p.max_interaction_force_n = v),
        ("supervisor.stale_timeout_s", |p, v| p.stale_timeout_s = v),
    ];
    for (name, set) in fields {
        for bad in [0.0, -1.0, f64::NAN] {
            let mut p = SupervisorParams::default();
            set(&mut p, bad);
            assert_eq!(Supervisor::new(p).unwrap_err().field, name);
        }
        // a valid non-default value is kept
        let mut p = SupervisorParams::default();
        set(&mut p, 0.5);
        assert_eq!(Supervisor::new(p).unwrap().params, p);
    }
}

// ---------------------------------------------------------------- torque saturation (not a fault)

#[test]
fn torque_is_saturated_per_joint_without_a_fault() {
    let lim = SupervisorParams::default().tau_max_nm;
    let mut s = supervisor();
    let cases = [
        (Vec2::new(150.0, 0.5), Vec2::new(lim.x, 0.5)),
        (Vec2::new(-150.0, 0.5), Vec2::new(-lim.x, 0.5)),
        (Vec2::new(0.5, 1e300), Vec2::new(0.5, lim.y)),
        (Vec2::new(0.5, -1e300), Vec2::new(0.5, -lim.y)),
        (Vec2::new(just_beyond(lim.x), -just_beyond(lim.y)), Vec2::new(lim.x, -lim.y)),
    ];
    for (i, (tau, expect)) in cases.iter().enumerate() {
        let t = 1.0 + i as f64 * 1e-3;
        let c = command(*tau, Vec2::new(0.12, -0.81), Vec2::new(0.12, -0.81));
        let out = s.filter(t, &obs(t), &c);
        assert_eq!(out.tau_nm, *expect, "{tau:?}");
        assert!(out.saturated && !out.safe_state && out.fault == FaultCode::None);
        assert_eq!(s.state.saturation_count, i as u32 + 1);
    }
    // on the limit and inside: unchanged, not counted
    for (i, tau) in [Vec2::new(lim.x, -lim.y), Vec2::new(-lim.x, lim.y), Vec2::new(99.0, -99.0), Vec2::zeros()].iter().enumerate() {
        let t = 2.0 + i as f64 * 1e-3;
        let c = command(*tau, Vec2::new(0.12, -0.81), Vec2::new(0.12, -0.81));
        let out = s.filter(t, &obs(t), &c);
        assert_eq!(out.tau_nm, *tau);
        assert!(!out.saturated && !out.safe_state);
    }
    assert_eq!(s.state.saturation_count, cases.len() as u32);
    assert_eq!(s.state.fault_count, 0);
}

// ---------------------------------------------------------------- FaultCode::NonFiniteInput

#[test]
fn non_finite_input_in_any_slot_latches_non_finite_input() {
    let c = good_command();
    for slot in 0..OBS_SLOTS {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (mut t, mut o) = (1.0, obs(0.995));
            set_obs_slot(&mut t, &mut o, slot, bad);
            let (s, out) = one_tick(SupervisorParams::default(), t, &o, &c);
            assert_latched(&s, &out, FaultCode::NonFiniteInput, t);
        }
    }
}

#[test]
fn non_finite_input_next_to_huge_finite_values_is_still_non_finite() {
    // the finiteness test's fast path sums the inputs; huge finite values overflow the sum and
    // must not hide (or fake) a non-finite one
    let c = good_command();
    for slot in 1..OBS_SLOTS {
        let (mut t, mut o) = (1.0, obs(0.995));
        o.qd = Vec2::new(1.5e308, 1.5e308);
        o.qd_ref = Vec2::new(1.5e308, 1.5e308);
        let (s, out) = one_tick(SupervisorParams::default(), t, &o, &c);
        assert_eq!(out.fault, FaultCode::None, "huge finite velocities are finite: {:?}", s.state);
        set_obs_slot(&mut t, &mut o, slot, if slot == 6 { f64::NAN } else { f64::INFINITY });
        let (s, out) = one_tick(SupervisorParams::default(), t, &o, &c);
        assert_latched(&s, &out, FaultCode::NonFiniteInput, t);
    }
}

#[test]
fn the_latch_holds_until_reset() {
    let c = good_command();
    let mut s = supervisor();
    let mut o = obs(1.0);
    o.q.x = f64::NAN;
    let out = s.filter(1.0, &o, &c);
    assert_latched(&s, &out, FaultCode::NonFiniteInput, 1.0);
    // healthy ticks: still the safe state, nothing new detected, the first fault kept
    for i in 1..5 {
        let t = 1.0 + i as f64 * 1e-3;
        let out = s.filter(t, &obs(t), &c);
        assert!(out.safe_state && out.tau_nm == Vec2::zeros() && out.fault == FaultCode::None);
        assert_eq!((s.state.fault, s.state.latched_at_s, s.state.fault_count), (FaultCode::NonFiniteInput, 1.0, 1));
    }
    // a second, different fault: counted, reported for the tick, but the first one stays latched
    let mut o = obs(1.01);
    o.q_ref.y += 1.0;
    let out = s.filter(1.01, &o, &c);
    assert!(out.safe_state && out.fault == FaultCode::JointDeviation && out.tau_nm == Vec2::zeros());
    assert_eq!((s.state.fault, s.state.latched_at_s, s.state.fault_count), (FaultCode::NonFiniteInput, 1.0, 2));
    // operator reset: un-latched, counters kept, healthy commands pass again
    s.reset();
    assert!(!s.state.latched && s.state.fault == FaultCode::None && s.state.latched_at_s.is_nan());
    assert_eq!(s.state.fault_count, 2);
    let out = s.filter(1.02, &obs(1.02), &c);
    assert!(!out.safe_state && out.tau_nm == c.tau_nm && out.fault == FaultCode::None);
}

// ---------------------------------------------------------------- FaultCode::StaleInput

#[test]
fn a_sample_older_than_the_timeout_latches_stale_input() {
    let p = SupervisorParams::default();
    let c = good_command();
    // exactly as old as the timeout: accepted
    let (s, out) = one_tick(p, p.stale_timeout_s, &obs(0.0), &c);
    assert_passes(&s, &out, &c);
    // one ulp older: stale
    let t = just_beyond(p.stale_timeout_s);
    let (s, out) = one_tick(p, t, &obs(0.0), &c);
    assert_latched(&s, &out, FaultCode::StaleInput, t);
    // a sample from half a second ago
    let (s, out) = one_tick(p, 10.5, &obs(10.0), &c);
    assert_latched(&s, &out, FaultCode::StaleInput, 10.5);
    // a fresh sample late in a session is not stale (the age, not the sum of the times)
    let (s, out) = one_tick(p, 100.005, &obs(100.0), &c);
    assert_passes(&s, &out, &c);
}

#[test]
fn a_timestamp_going_backwards_latches_stale_input() {
    let c = good_command();
    let mut s = supervisor();
    let out = s.filter(1.000, &obs(1.000), &c);
    assert_passes(&s, &out, &c);
    assert_eq!(s.state.last_obs_t_s, 1.0);
    // the same sample again (a held sample within the timeout) is accepted
    let out = s.filter(1.001, &obs(1.000), &c);
    assert_passes(&s, &out, &c);
    let out = s.filter(1.002, &obs(1.002), &c);
    assert_passes(&s, &out, &c);
    // an older one is not
    let out = s.filter(1.003, &obs(1.001), &c);
    assert_latched(&s, &out, FaultCode::StaleInput, 1.003);
    // after an operator reset the device clock may start again
    s.reset();
    let out = s.filter(0.001, &obs(0.0), &c);
    assert!(!out.safe_state && out.fault == FaultCode::None);
}

// ---------------------------------------------------------------- FaultCode::JointDeviation

#[test]
fn joint_deviation_beyond_its_limit_latches_joint_deviation() {
    let p = SupervisorParams::default();
    let c = good_command();
    let d = p.max_joint_deviation_rad;
    for joint in 0..2 {
        for sign in [1.0, -1.0] {
            // q = 0 so that q_ref − q is exactly the chosen value
            let mut o = obs(1.0);
            o.q = Vec2::zeros();
            o.q_ref = Vec2::zeros();
            o.q_ref[joint] = sign * d[joint];
            let (s, out) = one_tick(p, 1.0, &o, &c);
            assert_passes(&s, &out, &c);
            o.q_ref[joint] = sign * just_beyond(d[joint]);
            let (s, out) = one_tick(p, 1.0, &o, &c);
            assert_latched(&s, &out, FaultCode::JointDeviation, 1.0);
            // the same deviation with the measurement moved instead of the reference
            let mut o = obs(1.0);
            o.q[joint] = o.q_ref[joint] - sign * (d[joint] + 1e-3);
            let (s, out) = one_tick(p, 1.0, &o, &c);
            assert_latched(&s, &out, FaultCode::JointDeviation, 1.0);
        }
    }
}

// ---------------------------------------------------------------- FaultCode::InteractionForce

#[test]
fn interaction_torque_beyond_its_limit_latches_interaction_force() {
    let p = SupervisorParams::default();
    let c = good_command();
    let lim = p.max_interaction_torque_nm;
    for joint in 0..2 {
        for sign in [1.0, -1.0] {
            let mut o = obs(1.0);
            let mut tau = Vec2::new(1.0, -1.0);
            tau[joint] = sign * lim[joint];
            o.tau_interaction_nm = Some(tau);
            let (s, out) = one_tick(p, 1.0, &o, &c);
            assert_passes(&s, &out, &c);
            tau[joint] = sign * just_beyond(lim[joint]);
            o.tau_interaction_nm = Some(tau);
            let (s, out) = one_tick(p, 1.0, &o, &c);
            assert_latched(&s, &out, FaultCode::InteractionForce, 1.0);
        }
    }
}

#[test]
fn interaction_force_beyond_its_limit_latches_interaction_force() {
    // the limit is on the magnitude |f|; 180-240-300 is exact in binary
    let p = SupervisorParams::default();
    assert_eq!(p.max_interaction_force_n, 300.0);
    let c = good_command();
    let on_bound = [Vec2::new(300.0, 0.0), Vec2::new(0.0, -300.0), Vec2::new(180.0, 240.0), Vec2::new(-240.0, 180.0)];
    let inside = [Vec2::new(200.0, 200.0), Vec2::new(-299.0, 0.0), Vec2::new(0.0, 299.0)];
    let beyond = [Vec2::new(just_beyond(300.0), 0.0), Vec2::new(0.0, -just_beyond(300.0)), Vec2::new(181.0, 240.0), Vec2::new(-180.0, -241.0), Vec2::new(250.0, 250.0)];
    for f in on_bound.iter().chain(inside.iter()) {
        let mut o = obs(1.0);
        o.f_interaction_n = Some(*f);
        let (s, out) = one_tick(p, 1.0, &o, &c);
        assert_passes(&s, &out, &c);
    }
    for f in beyond {
        let mut o = obs(1.0);
        o.f_interaction_n = Some(f);
        let (s, out) = one_tick(p, 1.0, &o, &c);
        assert_latched(&s, &out, FaultCode::InteractionForce, 1.0);
    }
}

// ---------------------------------------------------------------- FaultCode::NonFiniteCommand

#[test]
fn non_finite_command_latches_non_finite_command() {
    type Set = fn(&mut GaitCommand, f64);
    let slots: [Set; 6] = [|c, v| c.tau_nm.x = v, |c, v| c.tau_nm.y = v, |c, v| c.x.x = v, |c, v| c.x.y = v, |c, v| c.x_ref.x = v, |c, v| c.x_ref.y = v];
    for set in slots {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut c = good_command();
            set(&mut c, bad);
            let (s, out) = one_tick(SupervisorParams::default(), 1.0, &obs(1.0), &c);
            assert_latched(&s, &out, FaultCode::NonFiniteCommand, 1.0);
            // next to huge finite values (the fast path's sum overflows)
            let mut c = command(Vec2::new(-1.5e308, 1.5e308), Vec2::new(1.5e308, -1.5e308), Vec2::new(1.5e308, -1.5e308));
            set(&mut c, bad);
            let (s, out) = one_tick(SupervisorParams::default(), 1.0, &obs(1.0), &c);
            assert_latched(&s, &out, FaultCode::NonFiniteCommand, 1.0);
        }
    }
    // huge but finite: saturated, not a fault (also when the fast path's sum overflows)
    for huge in [Vec2::new(-1.5e308, 1.5e308), Vec2::new(1.5e308, 1.5e308)] {
        let c = command(huge, huge, huge);
        let (_, out) = one_tick(SupervisorParams::default(), 1.0, &obs(1.0), &c);
        assert!(!out.safe_state && out.fault == FaultCode::None && out.saturated, "{out:?}");
    }
}

// ---------------------------------------------------------------- FaultCode::AnkleDeviation

#[test]
fn ankle_deviation_beyond_its_limit_latches_ankle_deviation() {
    // the limit is on |x_ref − x|; with x = 0 the deviation is exactly x_ref, and with the
    // limit 0.625 m the 0.375-0.5-0.625 triangle is exact in binary
    let x = Vec2::zeros();
    let tau = Vec2::new(12.5, -7.25);
    for (lim, on_bound, inside, beyond) in [
        (0.15, vec![Vec2::new(0.15, 0.0), Vec2::new(0.0, -0.15)], vec![Vec2::new(0.1, 0.1), Vec2::new(-0.149, 0.0)], vec![Vec2::new(just_beyond(0.15), 0.0), Vec2::new(0.0, -just_beyond(0.15)), Vec2::new(0.11, 0.11), Vec2::new(-0.14, 0.14)]),
        (0.625, vec![Vec2::new(0.375, 0.5), Vec2::new(-0.5, -0.375)], vec![Vec2::new(0.375, 0.49)], vec![Vec2::new(0.375, just_beyond(0.5)), Vec2::new(-just_beyond(0.5), 0.375)]),
    ] {
        let p = SupervisorParams { max_ankle_deviation_m: lim, ..SupervisorParams::default() };
        for x_ref in on_bound.iter().chain(inside.iter()) {
            let c = command(tau, x, *x_ref);
            let (s, out) = one_tick(p, 1.0, &obs(1.0), &c);
            assert_passes(&s, &out, &c);
        }
        for x_ref in beyond {
            let c = command(tau, x, x_ref);
            let (s, out) = one_tick(p, 1.0, &obs(1.0), &c);
            assert_latched(&s, &out, FaultCode::AnkleDeviation, 1.0);
            // a deviation 1 % beyond, with the measured ankle moved instead, away from the origin
            let c = command(tau, Vec2::new(0.3, -0.8) - 1.01 * x_ref, Vec2::new(0.3, -0.8));
            let (s, out) = one_tick(p, 1.0, &obs(1.0), &c);
            assert_latched(&s, &out, FaultCode::AnkleDeviation, 1.0);
        }
    }
}
