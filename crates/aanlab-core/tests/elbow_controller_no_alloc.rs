//! The elbow controller's step and the calibration sweep allocate nothing (design.md 2: "no heap
//! allocation inside step()"). A counting global allocator (own test binary) counts allocations
//! made by this thread while every phase of the state machine and a fault run.
use aanlab_core::elbow::controller::{Condition, ElbowController, ElbowControllerParams, ElbowObs, Phase};
use aanlab_core::elbow::fes_charge::{CalibrationParams, CalibrationSweep, FesCurve};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn controller_step_and_sweep_do_not_allocate() {
    let p = ElbowControllerParams::default();
    let mgl = p.arm.mass_kg * p.arm.gravity_m_per_s2 * p.arm.lc_m;
    for cond in [Condition::Exo, Condition::Fes, Condition::Hybrid] {
        let mut c = ElbowController::new(p, cond, FesCurve::default()).unwrap();
        let mut theta = p.theta_rest_rad;
        let mut seen = [false; 5];
        let before = allocations();
        for i in 0..25_000 {
            let t = i as f64 * p.dt_s;
            let s = *c.state();
            // crude plant: the arm settles where gravity balances half the requested torque
            let tau = 0.5 * s.tau_ref_tot_nm.max(0.0);
            let eq = libm::asin((tau / mgl).min(0.99));
            let new = theta + (eq - theta) * (p.dt_s / 0.2);
            let thd = (new - theta) / p.dt_s;
            theta = new;
            let tc = t - 3.0;
            let emg = 10.0 + if (0.0..1.0).contains(&tc) { 9.0 * libm::sin(core::f64::consts::PI * tc) } else { 0.0 };
            let o = ElbowObs {
                theta_rad: if i == 24_000 { f64::NAN } else { theta },
                theta_dot_rad_s: thd,
                load_cell_n: 20.0 + libm::sin(30.0 * t),
                motor_velocity_rad_s: s.command.motor_velocity_rad_s,
                emg,
                emg_valid: s.phase == Phase::Break,
                ..Default::default()
            };
            let out = c.step(&o);
            seen[c.state().phase.code() as usize] = true;
            assert!(out.command.pw_us <= 500.0);
        }
        let mut sweep = CalibrationSweep::new(CalibrationParams { stim_s: 0.2, rest_s: 0.1, settle_window_s: 0.1, ..Default::default() }).unwrap();
        while !sweep.done() {
            let _ = sweep.step(0.3, 0.0);
        }
        let after = allocations();
        assert_eq!(after - before, 0, "{cond:?} allocated");
        assert!(seen[Phase::Flexion.code() as usize] && seen[Phase::Fault.code() as usize], "{cond:?}: {seen:?}");
    }
}
