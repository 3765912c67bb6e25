//! Bindings of the elbow controller (`aanlab_core::elbow::{controller, fes_charge, intention}`).
//! Thin: dicts/arrays of SI values in, dicts/arrays out. Use `aanlab.elbow.controller` instead.
use aanlab_core::elbow::controller::{
    self, Condition, ElbowController, ElbowControllerParams, ElbowControllerState, ElbowEvent, ElbowObs, EventKind,
};
use aanlab_core::elbow::fes_charge::{CalibrationParams, CalibrationSweep, FesCurve};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::param_err;

/// Flat names of (possibly nested) number fields: `name` is the field itself, `name => a.b` a
/// field of a sub-struct (the Python dicts stay flat).
macro_rules! fields {
    ($name:ident, $ty:ty, [$($f:ident $(=> $($path:ident).+)?),* $(,)?]) => {
        fn $name<'a>(p: &'a mut $ty, key: &str) -> Option<&'a mut f64> {
            match key { $(stringify!($f) => Some(fields!(@slot p, $f $(, $($path).+)?)),)* _ => None }
        }
        const _NAMES: &[&str] = &[$(stringify!($f)),*];
    };
    (@slot $p:ident, $f:ident) => { &mut $p.$f };
    (@slot $p:ident, $f:ident, $($path:ident).+) => { &mut $p.$($path).+ };
}

mod ctl_fields {
    use super::ElbowControllerParams;
    fields!(field_mut, ElbowControllerParams, [
        dt_s, stim_frequency_hz, arm_mass_kg => arm.mass_kg, arm_lc_m => arm.lc_m, arm_inertia_kgm2 => arm.inertia_kg_m2,
        g_m_s2 => arm.gravity_m_per_s2, anchor_prox_along_m => cable.proximal_m, anchor_prox_offset_m => cable.proximal_offset_m,
        anchor_dist_along_m => cable.distal_m, anchor_dist_offset_m => cable.distal_offset_m,
        kp_rad_s_per_nm, ki_rad_s2_per_nm, kd_s, motor_velocity_max_rad_s, motor_torque_limit_nm, velocity_ff_gain,
        gain_fes_initial_hybrid, gain_fes_min, emg_window_s, thr_low_factor, thr_high_factor,
        angle_low_rad, angle_high_rad, flexion_duration_s, flexion_wait_s, hold_s, extension_duration_s,
        extension_timeout_s, theta_rest_rad, break_gravity_fraction, reach_tol_rad, pw_ramp_us_per_s, exo_comp_ramp_nm_per_s,
        exo_comp_max_nm, compensation_timeout_s, qs_velocity_max_rad_s, qs_accel_max_rad_s2,
        accel_filter_tau_s, fatigue_window_s, fatigue_timeout_s, theta_min_rad,
        theta_max_rad, velocity_fault_rad_s, velocity_fault_duration_s, load_cell_max_n, stuck_tol_n, stuck_duration_s,
        stuck_motion_rad_s, slack_force_n, load_cell_filter_tau_s, tension_limit_n, pulley_radius_m => cable.pulley_radius_m, slack_excess_m, slack_duration_s, slack_min_ref_nm, ack_timeout_s,
        release_velocity_rad_s, release_duration_s,
    ]);
    pub const NAMES: &[&str] = _NAMES;
    pub fn get<'a>(p: &'a mut ElbowControllerParams, k: &str) -> Option<&'a mut f64> { field_mut(p, k) }
}

mod cal_fields {
    use super::CalibrationParams;
    fields!(field_mut, CalibrationParams, [
        dt_s, pw_start_us, pw_step_us, pw_end_us, stim_s, rest_s, settle_window_s, arm_mass_kg => arm.mass_kg,
        arm_lc_m => arm.lc_m, arm_inertia_kgm2 => arm.inertia_kg_m2, g_m_s2 => arm.gravity_m_per_s2,
    ]);
    pub const NAMES: &[&str] = _NAMES;
    pub fn get<'a>(p: &'a mut CalibrationParams, k: &str) -> Option<&'a mut f64> { field_mut(p, k) }
}

fn apply_overrides<T>(
    target: &mut T,
    overrides: Option<&Bound<'_, PyDict>>,
    get: for<'a> fn(&'a mut T, &str) -> Option<&'a mut f64>,
    names: &[&str],
) -> PyResult<()> {
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let slot = get(target, &key).ok_or_else(|| {
                PyValueError::new_err(format!("{key}: unknown parameter; expected one of {}", names.join(", ")))
            })?;
            *slot = v.extract().map_err(|_| {
                PyValueError::new_err(format!("{key}: expected a number, got {}", v.repr().map(|r| r.to_string()).unwrap_or_default()))
            })?;
        }
    }
    Ok(())
}

fn to_dict<'py, T: Copy>(py: Python<'py>, p: &T, get: for<'a> fn(&'a mut T, &str) -> Option<&'a mut f64>, names: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mut c = *p;
    for n in names {
        d.set_item(*n, *get(&mut c, n).expect("known field"))?;
    }
    Ok(d)
}

fn parse_condition(c: &str) -> PyResult<Condition> {
    match c {
        "exo" => Ok(Condition::Exo),
        "fes" => Ok(Condition::Fes),
        "hybrid" => Ok(Condition::Hybrid),
        other => Err(PyValueError::new_err(format!("condition: expected 'exo', 'fes' or 'hybrid', got {other:?}"))),
    }
}

fn condition_name(c: Condition) -> &'static str {
    match c {
        Condition::Exo => "exo",
        Condition::Fes => "fes",
        Condition::Hybrid => "hybrid",
    }
}

/// Default controller parameters as a dict (SI; PW in µs).
#[pyfunction]
fn elbow_controller_defaults<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    to_dict(py, &ElbowControllerParams::default(), ctl_fields::get, ctl_fields::NAMES)
}

/// Default calibration-sweep parameters as a dict.
#[pyfunction]
fn calibration_defaults<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    to_dict(py, &CalibrationParams::default(), cal_fields::get, cal_fields::NAMES)
}

fn event_dict<'py>(py: Python<'py>, e: &ElbowEvent) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", e.t_s)?;
    match e.kind {
        EventKind::Phase { from, to } => {
            d.set_item("kind", "phase")?;
            d.set_item("from", from.name())?;
            d.set_item("to", to.name())?;
        }
        EventKind::Intention { triggered_rad, target_rad, peak, emg_mean } => {
            d.set_item("kind", "intention")?;
            d.set_item("triggered_rad", triggered_rad)?;
            d.set_item("target_rad", target_rad)?;
            d.set_item("peak", peak)?;
            d.set_item("emg_mean", emg_mean)?;
        }
        EventKind::Fatigue { k, tau_m_fes_nm, tau_ref_fes_nm } => {
            d.set_item("kind", "fatigue")?;
            d.set_item("k", k)?;
            d.set_item("tau_m_fes_nm", tau_m_fes_nm)?;
            d.set_item("tau_ref_fes_nm", tau_ref_fes_nm)?;
        }
        EventKind::FatigueNotMeasured => d.set_item("kind", "fatigue_not_measured")?,
        EventKind::GainUpdate { gain_fes_old, gain_fes_new } => {
            d.set_item("kind", "gain_update")?;
            d.set_item("gain_fes_old", gain_fes_old)?;
            d.set_item("gain_fes_new", gain_fes_new)?;
        }
        EventKind::PwOffset { delta_pw_us, pw_offset_us } => {
            d.set_item("kind", "pw_offset")?;
            d.set_item("delta_pw_us", delta_pw_us)?;
            d.set_item("pw_offset_us", pw_offset_us)?;
        }
        EventKind::PwSaturated => d.set_item("kind", "pw_saturated")?,
        EventKind::TargetNotReached => d.set_item("kind", "target_not_reached")?,
        EventKind::ExtensionTimeout => d.set_item("kind", "extension_timeout")?,
        EventKind::Fault { code } => {
            d.set_item("kind", "fault")?;
            d.set_item("code", code.name())?;
            d.set_item("code_int", code.code())?;
        }
    }
    Ok(d)
}

fn state_dict<'py>(py: Python<'py>, s: &ElbowControllerState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", s.t_s)?;
    d.set_item("phase", s.phase.name())?;
    d.set_item("phase_code", s.phase.code())?;
    d.set_item("t_phase_s", s.t_phase_s)?;
    d.set_item("rep", s.rep)?;
    d.set_item("gain_fes", s.gain_fes)?;
    d.set_item("gain_fes_next", s.gain_fes_next)?;
    d.set_item("pw_offset_us", s.pw_offset_us)?;
    d.set_item("theta_ref_rad", s.theta_ref_rad)?;
    d.set_item("theta_triggered_rad", s.theta_triggered_rad)?;
    d.set_item("theta_d_rad", s.theta_d_rad)?;
    d.set_item("theta_d_dot_rad_s", s.theta_d_dot_rad_s)?;
    d.set_item("theta_d_ddot_rad_s2", s.theta_d_ddot_rad_s2)?;
    d.set_item("tau_ref_tot_nm", s.tau_ref_tot_nm)?;
    d.set_item("tau_ref_fes_nm", s.tau_ref_fes_nm)?;
    d.set_item("tau_ref_exo_nm", s.tau_ref_exo_nm)?;
    d.set_item("tau_m_exo_nm", s.tau_m_exo_nm)?;
    d.set_item("tau_m_fes_nm", s.tau_m_fes_nm)?;
    d.set_item("k_fatigue", s.k_fatigue)?;
    d.set_item("theta_ddot_est_rad_s2", s.theta_ddot_est_rad_s2)?;
    d.set_item("quasi_static", s.quasi_static)?;
    d.set_item("fault", s.fault.map(|f| f.name()))?;
    d.set_item("fault_code", s.fault.map(|f| f.code()).unwrap_or(0))?;
    d.set_item("fault_t_s", s.fault_t_s)?;
    d.set_item("comp_pw_initial_us", s.comp_pw_initial_us)?;
    d.set_item("comp_pw_us", s.comp_pw_us)?;
    d.set_item("comp_exo_extra_nm", s.comp_exo_extra_nm)?;
    d.set_item("n_compensations", s.n_compensations)?;
    Ok(d)
}

fn command_dict<'py>(py: Python<'py>, c: &controller::ElbowCommand) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("pw_us", c.pw_us)?;
    d.set_item("stim_frequency_hz", c.stim_frequency_hz)?;
    d.set_item("motor_velocity_rad_s", c.motor_velocity_rad_s)?;
    d.set_item("motor_torque_limit_nm", c.motor_torque_limit_nm)?;
    d.set_item("motor_enabled", c.motor_enabled)?;
    Ok(d)
}

/// The PW–torque curve of E-Eq 2.6–2.8 (Rust core).
#[pyclass(name = "FesCurve", module = "aanlab._core", frozen)]
#[derive(Clone)]
pub struct PyFesCurve {
    inner: FesCurve,
}

#[pymethods]
impl PyFesCurve {
    /// From the fitted a (N·m), b (1/µs), c and the maximum PW (µs, ≤ 500).
    #[new]
    #[pyo3(signature = (a_nm, b_per_us, c, pw_max_us = 500.0))]
    fn new(a_nm: f64, b_per_us: f64, c: f64, pw_max_us: f64) -> PyResult<Self> {
        Ok(Self { inner: FesCurve::new(a_nm, b_per_us, c, pw_max_us).map_err(param_err)? })
    }
    /// The placeholder curve used before calibration.
    #[staticmethod]
    fn default_curve() -> Self { Self { inner: FesCurve::default() } }
    #[getter] fn a_nm(&self) -> f64 { self.inner.a_nm() }
    #[getter] fn b_per_us(&self) -> f64 { self.inner.b_per_us() }
    #[getter] fn c(&self) -> f64 { self.inner.c() }
    #[getter] fn pw_max_us(&self) -> f64 { self.inner.pw_max_us() }
    #[getter] fn tau_max_nm(&self) -> f64 { self.inner.tau_max_nm() }
    /// E-Eq 2.6 on an array of PW (µs).
    fn torque_nm<'py>(&self, py: Python<'py>, pw_us: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_iter(py, pw_us.as_slice()?.iter().map(|&x| self.inner.torque_nm(x))))
    }
    /// E-Eq 2.7 (unclamped; ±inf outside the domain) on an array of torques (N·m).
    fn inverse_pw_us<'py>(&self, py: Python<'py>, tau_nm: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_iter(py, tau_nm.as_slice()?.iter().map(|&x| self.inner.inverse_pw_us(x))))
    }
    /// E-Eq 2.8 with the [0, pw_max] clamp on an array of torques (N·m).
    fn pw_for_torque_us<'py>(&self, py: Python<'py>, tau_nm: PyReadonlyArray1<'py, f64>, pw_offset_us: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_iter(py, tau_nm.as_slice()?.iter().map(|&x| self.inner.pw_for_torque_us(x, pw_offset_us))))
    }
    /// E-Eq 2.14: PW_offset from a DeltaPW observed at τ_ref^FES.
    fn pw_offset_from_delta_us(&self, delta_pw_us: f64, tau_ref_fes_nm: f64) -> f64 {
        self.inner.pw_offset_from_delta_us(delta_pw_us, tau_ref_fes_nm)
    }
}

/// E-Eq 2.13 on an array of times: returns (θ, θ̇, θ̈).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn min_jerk<'py>(
    py: Python<'py>,
    theta_i: f64,
    theta_f: f64,
    duration_s: f64,
    t_s: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    aanlab_core::error::positive("duration_s", duration_s, "> 0 s").map_err(param_err)?;
    let v: Vec<(f64, f64, f64)> = t_s.as_slice()?.iter().map(|&t| controller::min_jerk(theta_i, theta_f, duration_s, t)).collect();
    Ok((
        PyArray1::from_iter(py, v.iter().map(|x| x.0)),
        PyArray1::from_iter(py, v.iter().map(|x| x.1)),
        PyArray1::from_iter(py, v.iter().map(|x| x.2)),
    ))
}

/// E-Eq 2.12 with the 0.2 floor.
#[pyfunction]
fn gain_update(gain_prev: f64, k: f64, gain_min: f64) -> f64 {
    controller::gain_update(gain_prev, k, gain_min)
}

/// E-Eq 2.11.
#[pyfunction]
fn fatigue_index(tau_m_fes_nm: f64, tau_ref_fes_nm: f64) -> f64 {
    controller::fatigue_index(tau_m_fes_nm, tau_ref_fes_nm)
}

/// The hybrid elbow controller (Rust core). Use `aanlab.elbow.controller.ElbowController`.
#[pyclass(name = "ElbowController", module = "aanlab._core")]
pub struct PyElbowController {
    inner: ElbowController,
}

fn obs_from_dict(d: &Bound<'_, PyDict>) -> PyResult<ElbowObs> {
    let mut o = ElbowObs::default();
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        let num = |v: &Bound<'_, PyAny>| -> PyResult<f64> {
            v.extract::<f64>().map_err(|_| PyValueError::new_err(format!("obs.{key}: expected a number, got {}", v.repr().map(|r| r.to_string()).unwrap_or_default())))
        };
        match key.as_str() {
            "theta_rad" => o.theta_rad = num(&v)?,
            "theta_dot_rad_s" => o.theta_dot_rad_s = num(&v)?,
            "load_cell_n" => o.load_cell_n = num(&v)?,
            "motor_velocity_rad_s" => o.motor_velocity_rad_s = num(&v)?,
            "motor_torque_nm" => o.motor_torque_nm = num(&v)?,
            "emg" => o.emg = num(&v)?,
            "emg_valid" => o.emg_valid = v.extract::<bool>()?,
            "stim_ack" => o.stim_ack = v.extract::<bool>()?,
            other => {
                return Err(PyValueError::new_err(format!(
                    "obs.{other}: unknown key; expected theta_rad, theta_dot_rad_s, load_cell_n, motor_velocity_rad_s, motor_torque_nm, emg, emg_valid, stim_ack"
                )))
            }
        }
    }
    Ok(o)
}

#[pymethods]
impl PyElbowController {
    /// `condition` ∈ {"exo", "fes", "hybrid"}; `curve` the calibrated FesCurve (default placeholder);
    /// any parameter of `elbow_controller_defaults()` as a keyword override.
    #[new]
    #[pyo3(signature = (condition = "hybrid", curve = None, **overrides))]
    fn new(condition: &str, curve: Option<PyFesCurve>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cond = parse_condition(condition)?;
        let mut p = ElbowControllerParams::default();
        apply_overrides(&mut p, overrides, ctl_fields::get, ctl_fields::NAMES)?;
        let curve = curve.map(|c| c.inner).unwrap_or_default();
        Ok(Self { inner: ElbowController::new(p, cond, curve).map_err(param_err)? })
    }

    /// One tick: `obs` dict (keys of ElbowObs) → (command dict, list of event dicts).
    fn step<'py>(&mut self, py: Python<'py>, obs: &Bound<'py, PyDict>) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
        let o = obs_from_dict(obs)?;
        let out = self.inner.step(&o);
        let evs = PyList::empty(py);
        for e in out.events.as_slice() {
            evs.append(event_dict(py, e)?)?;
        }
        Ok((command_dict(py, &out.command)?, evs))
    }

    /// Step over arrays of observations (equal length; bool arrays as 0/1 floats). Returns
    /// (dict of per-tick arrays: commands and key state signals, list of event dicts).
    #[pyo3(signature = (theta_rad, theta_dot_rad_s, load_cell_n, motor_velocity_rad_s, motor_torque_nm, emg, emg_valid, stim_ack))]
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        theta_rad: PyReadonlyArray1<'py, f64>,
        theta_dot_rad_s: PyReadonlyArray1<'py, f64>,
        load_cell_n: PyReadonlyArray1<'py, f64>,
        motor_velocity_rad_s: PyReadonlyArray1<'py, f64>,
        motor_torque_nm: PyReadonlyArray1<'py, f64>,
        emg: PyReadonlyArray1<'py, f64>,
        emg_valid: PyReadonlyArray1<'py, f64>,
        stim_ack: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
        let cols = [
            theta_rad.as_slice()?, theta_dot_rad_s.as_slice()?, load_cell_n.as_slice()?, motor_velocity_rad_s.as_slice()?,
            motor_torque_nm.as_slice()?, emg.as_slice()?, emg_valid.as_slice()?, stim_ack.as_slice()?,
        ];
        let n = cols[0].len();
        if cols.iter().any(|c| c.len() != n) {
            return Err(PyValueError::new_err(format!("obs arrays: expected equal lengths, got {:?}", cols.iter().map(|c| c.len()).collect::<Vec<_>>())));
        }
        const NCOL: usize = 16;
        let mut out: Vec<Vec<f64>> = (0..NCOL).map(|_| Vec::with_capacity(n)).collect();
        let mut events = Vec::new();
        for i in 0..n {
            let o = ElbowObs {
                theta_rad: cols[0][i], theta_dot_rad_s: cols[1][i], load_cell_n: cols[2][i], motor_velocity_rad_s: cols[3][i],
                motor_torque_nm: cols[4][i], emg: cols[5][i], emg_valid: cols[6][i] != 0.0, stim_ack: cols[7][i] != 0.0,
            };
            let st = self.inner.step(&o);
            events.extend_from_slice(st.events.as_slice());
            let s = self.inner.state();
            let c = st.command;
            let row = [
                s.t_s, c.pw_us, c.motor_velocity_rad_s, c.motor_torque_limit_nm, if c.motor_enabled { 1.0 } else { 0.0 },
                s.phase.code() as f64, s.theta_d_rad, s.theta_ref_rad, s.tau_ref_tot_nm, s.tau_ref_fes_nm, s.tau_ref_exo_nm,
                s.tau_m_exo_nm, s.gain_fes, s.pw_offset_us, s.fault.map(|f| f.code()).unwrap_or(0) as f64,
                if s.quasi_static { 1.0 } else { 0.0 },
            ];
            for (k, v) in row.iter().enumerate() {
                out[k].push(*v);
            }
        }
        let names = [
            "t_s", "pw_us", "motor_velocity_rad_s", "motor_torque_limit_nm", "motor_enabled", "phase_code", "theta_d_rad",
            "theta_ref_rad", "tau_ref_tot_nm", "tau_ref_fes_nm", "tau_ref_exo_nm", "tau_m_exo_nm", "gain_fes", "pw_offset_us",
            "fault_code", "quasi_static",
        ];
        let d = PyDict::new(py);
        for (k, name) in names.iter().enumerate() {
            d.set_item(*name, PyArray1::from_vec(py, std::mem::take(&mut out[k])))?;
        }
        let evs = PyList::empty(py);
        for e in &events {
            evs.append(event_dict(py, e)?)?;
        }
        Ok((d, evs))
    }

    /// Current state as a dict.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, self.inner.state())
    }

    /// Validated parameters as a dict.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        to_dict(py, self.inner.params(), ctl_fields::get, ctl_fields::NAMES)
    }

    /// Condition name.
    #[getter]
    fn condition(&self) -> &'static str { condition_name(self.inner.condition()) }

    /// The FES curve in use.
    #[getter]
    fn curve(&self) -> PyFesCurve { PyFesCurve { inner: *self.inner.curve() } }

    /// (Thr_60, Thr_90) of the current Break (NaN until the baseline is complete).
    fn thresholds(&self) -> (f64, f64) { self.inner.thresholds() }

    /// Replace the FES curve (resets PW_offset).
    fn set_fes_curve(&mut self, curve: PyFesCurve) { self.inner.set_fes_curve(curve.inner) }

    /// Override θ_ref (rad) of the next repetitions (None: use the detected angle).
    #[pyo3(signature = (theta_rad = None))]
    fn set_target_override(&mut self, theta_rad: Option<f64>) { self.inner.set_target_override(theta_rad) }

    /// Clear a latched fault; returns the events (phase change to break).
    fn reset_fault<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let ev = self.inner.reset_fault();
        let evs = PyList::empty(py);
        for e in ev.as_slice() {
            evs.append(event_dict(py, e)?)?;
        }
        Ok(evs)
    }

    /// P(θ) (m) of the controller's anchor geometry (E-Eq 2.4).
    fn moment_arm_m(&self, theta_rad: f64) -> f64 { self.inner.params().cable.moment_arm_m(theta_rad) }

    /// Dynamic Arm Module τ = I·θ̈ + m·g·l_c·sin θ (E-Eq 2.2), N·m.
    fn arm_torque_nm(&self, theta_rad: f64, theta_ddot_rad_s2: f64) -> f64 {
        self.inner.params().arm.inverse_dynamics_nm(&aanlab_core::elbow::arm::ElbowAngle::new(theta_rad), theta_ddot_rad_s2)
    }
}

/// The automatic calibration sweep (E-Sec 2.2.5), stepped from Python.
#[pyclass(name = "CalibrationSweep", module = "aanlab._core")]
pub struct PyCalibrationSweep {
    inner: CalibrationSweep,
}

#[pymethods]
impl PyCalibrationSweep {
    /// Parameters of `calibration_defaults()` as keyword overrides.
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut p = CalibrationParams::default();
        apply_overrides(&mut p, overrides, cal_fields::get, cal_fields::NAMES)?;
        Ok(Self { inner: CalibrationSweep::new(p).map_err(param_err)? })
    }
    /// One tick: measured θ (rad), θ̇ (rad/s) → PW (µs) for the next tick.
    fn step(&mut self, theta_rad: f64, theta_dot_rad_s: f64) -> f64 { self.inner.step(theta_rad, theta_dot_rad_s) }
    /// True when all levels are collected.
    #[getter] fn done(&self) -> bool { self.inner.done() }
    /// Total sweep duration (s).
    #[getter] fn duration_s(&self) -> f64 { self.inner.duration_s() }
    /// Index of the current level.
    #[getter] fn level(&self) -> usize { self.inner.level }
    /// Parameters as a dict.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        to_dict(py, self.inner.params(), cal_fields::get, cal_fields::NAMES)
    }
    /// Collected levels as arrays: pw_us, torque_steady_nm, torque_max_nm, theta_steady_rad, n_samples.
    fn levels<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.inner.levels();
        let d = PyDict::new(py);
        d.set_item("pw_us", PyArray1::from_iter(py, l.iter().map(|x| x.pw_us)))?;
        d.set_item("torque_steady_nm", PyArray1::from_iter(py, l.iter().map(|x| x.torque_steady_nm)))?;
        d.set_item("torque_max_nm", PyArray1::from_iter(py, l.iter().map(|x| x.torque_max_nm)))?;
        d.set_item("theta_steady_rad", PyArray1::from_iter(py, l.iter().map(|x| x.theta_steady_rad)))?;
        d.set_item("n_samples", PyArray1::from_iter(py, l.iter().map(|x| x.n_samples as f64)))?;
        Ok(d)
    }
}

/// Register the elbow-controller classes and functions on `aanlab._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyElbowController>()?;
    m.add_class::<PyFesCurve>()?;
    m.add_class::<PyCalibrationSweep>()?;
    m.add_function(wrap_pyfunction!(elbow_controller_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(calibration_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(min_jerk, m)?)?;
    m.add_function(wrap_pyfunction!(gain_update, m)?)?;
    m.add_function(wrap_pyfunction!(fatigue_index, m)?)?;
    Ok(())
}
