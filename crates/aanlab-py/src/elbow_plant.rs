//! Bindings of the elbow plant: `aanlab_core::elbow::{arm, exosuit, emg, subject}`.
//! Thin: a dict of SI overrides in, NumPy arrays out; loops run in Rust without the GIL.
//! Use the curated `aanlab.elbow.plant` / `aanlab.elbow.subjects` modules instead.
use aanlab_core::elbow::arm::{self, ArmInput, ArmParams, ArmSpec, ArmState, ElbowAngle, Integrator};
use aanlab_core::elbow::emg::{self, EmgParams, EmgSpec, EmgState};
use aanlab_core::elbow::exosuit::{self, ExosuitInput, ExosuitParams, ExosuitSpec, ExosuitState};
use aanlab_core::elbow::subject::{self, IntentLevel, Sex, SubjectParams, SubjectSpec, SubjectState, VariabilitySpec, E_TABLE_3_1};
use aanlab_core::rng::Rng;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::param_err;

fn bad(field: &str, allowed: &str, v: &Bound<'_, PyAny>) -> PyErr {
    let shown = v.repr().map(|r| r.to_string()).unwrap_or_default();
    PyValueError::new_err(format!("{field}: expected {allowed}, got {shown}"))
}

/// Apply `overrides` to named float slots; other keys are handled by `extra` (returns false if unknown).
fn apply(
    overrides: Option<&Bound<'_, PyDict>>,
    prefix: &str,
    slots: &mut [(&'static str, &mut f64)],
    mut extra: impl FnMut(&str, &Bound<'_, PyAny>) -> PyResult<bool>,
) -> PyResult<()> {
    let Some(d) = overrides else { return Ok(()) };
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        if let Some((_, slot)) = slots.iter_mut().find(|(n, _)| *n == key) {
            **slot = v.extract().map_err(|_| bad(&format!("{prefix}.{key}"), "a number", &v))?;
        } else if !extra(&key, &v)? {
            let names: Vec<&str> = slots.iter().map(|(n, _)| *n).collect();
            return Err(PyValueError::new_err(format!(
                "{prefix}.{key}: unknown parameter; expected one of {}",
                names.join(", ")
            )));
        }
    }
    Ok(())
}

fn arr<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

fn check_len(field: &str, got: usize, want: usize) -> PyResult<()> {
    if got != want {
        return Err(PyValueError::new_err(format!("{field}: expected length {want}, got {got}")));
    }
    Ok(())
}

// ---------------------------------------------------------------- arm

fn arm_slots(s: &mut ArmSpec) -> [(&'static str, &mut f64); 11] {
    [
        ("mass_kg", &mut s.segment.mass_kg),
        ("lc_m", &mut s.segment.lc_m),
        ("inertia_kg_m2", &mut s.segment.inertia_kg_m2),
        ("forearm_length_m", &mut s.forearm_length_m),
        ("gravity_m_per_s2", &mut s.segment.gravity_m_per_s2),
        ("damping_nm_s_per_rad", &mut s.damping_nm_s_per_rad),
        ("theta_min_rad", &mut s.theta_min_rad),
        ("theta_max_rad", &mut s.theta_max_rad),
        ("end_stop_torque_nm", &mut s.end_stop_torque_nm),
        ("end_stop_width_rad", &mut s.end_stop_width_rad),
        ("end_stop_damping_s_per_rad", &mut s.end_stop_damping_s_per_rad),
    ]
}

/// Validated forearm + hand parameters (Rust core). Use `aanlab.elbow.plant.Arm` instead.
#[pyclass(name = "ArmParams", module = "aanlab._core", frozen)]
#[derive(Clone)]
pub struct PyArmParams {
    /// The core object.
    pub inner: ArmParams,
}

#[pymethods]
impl PyArmParams {
    /// Segment from anthropometry (Winter 2009 Table 4.1) with SI overrides as keyword arguments
    /// (`integrator` = "semi_implicit_euler" | "rk4", `substeps` = int).
    #[new]
    #[pyo3(signature = (body_mass_kg, height_m, **overrides))]
    fn new(body_mass_kg: f64, height_m: f64, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        aanlab_core::error::in_range("subject.body_mass_kg", body_mass_kg, 20.0, 250.0, "in [20, 250] kg").map_err(param_err)?;
        aanlab_core::error::in_range("subject.height_m", height_m, 1.0, 2.5, "in [1.0, 2.5] m").map_err(param_err)?;
        let mut spec = ArmSpec::from_anthropometry(body_mass_kg, height_m);
        let (mut integ, mut sub) = (spec.integrator, spec.substeps);
        apply(overrides, "arm", &mut arm_slots(&mut spec), |k, v| {
            match k {
                "integrator" => {
                    let s: String = v.extract().map_err(|_| bad("arm.integrator", "'semi_implicit_euler' or 'rk4'", v))?;
                    integ = match s.as_str() {
                        "semi_implicit_euler" => Integrator::SemiImplicitEuler,
                        "rk4" => Integrator::Rk4,
                        _ => return Err(bad("arm.integrator", "'semi_implicit_euler' or 'rk4'", v)),
                    };
                }
                "substeps" => sub = v.extract().map_err(|_| bad("arm.substeps", "an integer in [1, 1000]", v))?,
                _ => return Ok(false),
            }
            Ok(true)
        })?;
        spec.integrator = integ;
        spec.substeps = sub;
        Ok(Self { inner: ArmParams::new(spec).map_err(param_err)? })
    }

    /// All parameter values as a dict (SI).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let mut s = *self.inner.spec();
        for (k, v) in arm_slots(&mut s) {
            d.set_item(k, *v)?;
        }
        let sp = self.inner.spec();
        d.set_item("integrator", match sp.integrator { Integrator::SemiImplicitEuler => "semi_implicit_euler", Integrator::Rk4 => "rk4" })?;
        d.set_item("substeps", sp.substeps)?;
        Ok(d)
    }

    /// m g lc sin θ (N·m) for an array of θ (rad).
    fn gravity_torque<'py>(&self, py: Python<'py>, theta_rad: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr(py, theta_rad.as_slice()?.iter().map(|&t| self.inner.gravity_torque(t)).collect()))
    }

    /// E-Eq 2.2 inverse dynamics I θ̈ + m g lc sin θ (N·m).
    fn inverse_dynamics<'py>(
        &self, py: Python<'py>, theta_rad: PyReadonlyArray1<'py, f64>, theta_ddot_rad_per_s2: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, a) = (theta_rad.as_slice()?, theta_ddot_rad_per_s2.as_slice()?);
        check_len("theta_ddot_rad_per_s2", a.len(), q.len())?;
        Ok(arr(py, q.iter().zip(a).map(|(&q, &a)| self.inner.inverse_dynamics(q, a)).collect()))
    }

    /// Passive torque (damping + end-stops), N·m.
    fn passive_torque<'py>(
        &self, py: Python<'py>, theta_rad: PyReadonlyArray1<'py, f64>, theta_dot_rad_per_s: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, w) = (theta_rad.as_slice()?, theta_dot_rad_per_s.as_slice()?);
        check_len("theta_dot_rad_per_s", w.len(), q.len())?;
        Ok(arr(py, q.iter().zip(w).map(|(&q, &w)| self.inner.passive_torque(q, w)).collect()))
    }

    /// Small-angle pendulum period 2π sqrt(I/(m g lc)), s.
    fn small_angle_period_s(&self) -> f64 {
        self.inner.small_angle_period_s()
    }

    /// Simulate from (θ0, θ̇0) with one applied torque per step (N·m). Returns arrays of length
    /// n + 1: (theta_rad, theta_dot_rad_per_s, energy_j).
    #[allow(clippy::type_complexity)]
    fn simulate<'py>(
        &self, py: Python<'py>, torque_nm: PyReadonlyArray1<'py, f64>, dt_s: f64, theta0_rad: f64, theta_dot0_rad_per_s: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        aanlab_core::error::in_range("dt_s", dt_s, 1e-7, 0.1, "in [1e-7, 0.1] s").map_err(param_err)?;
        let tau = torque_nm.as_slice()?.to_vec();
        let p = self.inner;
        let (q, w, e) = py.detach(move || {
            let n = tau.len() + 1;
            let (mut q, mut w, mut e) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
            let mut st = ArmState { theta_rad: theta0_rad, theta_dot_rad_per_s: theta_dot0_rad_per_s, theta_ddot_rad_per_s2: 0.0 };
            q.push(st.theta_rad);
            w.push(st.theta_dot_rad_per_s);
            e.push(p.energy(&st));
            for &t in &tau {
                let angle = ElbowAngle::new(st.theta_rad);
                arm::step(&p, &mut st, &angle, &ArmInput { external_torque_nm: t, ..Default::default() }, dt_s);
                q.push(st.theta_rad);
                w.push(st.theta_dot_rad_per_s);
                e.push(p.energy(&st));
            }
            (q, w, e)
        });
        Ok((arr(py, q), arr(py, w), arr(py, e)))
    }
}

// ---------------------------------------------------------------- exosuit

fn exo_slots(s: &mut ExosuitSpec) -> [(&'static str, &mut f64); 20] {
    [
        ("gear_ratio", &mut s.gear_ratio),
        ("rotor_inertia_kg_m2", &mut s.rotor_inertia_kg_m2),
        ("output_extra_inertia_kg_m2", &mut s.output_extra_inertia_kg_m2),
        ("output_damping_nm_s_per_rad", &mut s.output_damping_nm_s_per_rad),
        ("peak_torque_nm", &mut s.peak_torque_nm),
        ("rated_torque_nm", &mut s.rated_torque_nm),
        ("no_load_speed_rad_per_s", &mut s.no_load_speed_rad_per_s),
        ("velocity_bandwidth_rad_per_s", &mut s.velocity_bandwidth_rad_per_s),
        ("pulley_radius_m", &mut s.cable.pulley_radius_m),
        ("cable_stiffness_n_per_m", &mut s.cable_stiffness_n_per_m),
        ("cable_damping_n_s_per_m", &mut s.cable_damping_n_s_per_m),
        ("sheath_friction_coeff", &mut s.sheath_friction_coeff),
        ("sheath_wrap_rad", &mut s.sheath_wrap_rad),
        ("sheath_slip_speed_m_per_s", &mut s.sheath_slip_speed_m_per_s),
        ("anchor_proximal_m", &mut s.cable.proximal_m),
        ("anchor_proximal_offset_m", &mut s.cable.proximal_offset_m),
        ("anchor_distal_m", &mut s.cable.distal_m),
        ("anchor_distal_offset_m", &mut s.cable.distal_offset_m),
        ("load_cell_range_n", &mut s.load_cell_range_n),
        ("load_cell_noise_n", &mut s.load_cell_noise_n),
    ]
}

/// Validated exosuit parameters (Rust core). Use `aanlab.elbow.plant.Exosuit` instead.
#[pyclass(name = "ExosuitParams", module = "aanlab._core", frozen)]
#[derive(Clone)]
pub struct PyExosuitParams {
    /// The core object.
    pub inner: ExosuitParams,
}

#[pymethods]
impl PyExosuitParams {
    /// Defaults (AK60-6 class, 35 mm pulley, …) with SI overrides as keyword arguments (`substeps` = int).
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut spec = ExosuitSpec::default();
        let mut sub = spec.substeps;
        apply(overrides, "exosuit", &mut exo_slots(&mut spec), |k, v| {
            if k == "substeps" {
                sub = v.extract().map_err(|_| bad("exosuit.substeps", "an integer in [1, 1000]", v))?;
                Ok(true)
            } else {
                Ok(false)
            }
        })?;
        spec.substeps = sub;
        Ok(Self { inner: ExosuitParams::new(spec).map_err(param_err)? })
    }

    /// All parameter values as a dict (SI), plus derived `output_inertia_kg_m2`, `kp`, `ki`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let mut s = *self.inner.spec();
        for (k, v) in exo_slots(&mut s) {
            d.set_item(k, *v)?;
        }
        d.set_item("substeps", self.inner.spec().substeps)?;
        let (kp, ki) = self.inner.velocity_gains();
        d.set_item("output_inertia_kg_m2", self.inner.output_inertia_kg_m2())?;
        d.set_item("kp", kp)?;
        d.set_item("ki", ki)?;
        Ok(d)
    }

    /// P(θ) (m) for an array of θ (rad), E-Eq 2.4.
    fn moment_arm_m<'py>(&self, py: Python<'py>, theta_rad: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr(py, theta_rad.as_slice()?.iter().map(|&t| self.inner.cable().moment_arm_m(t)).collect()))
    }

    /// L(θ) (m): straight cable length between the anchors.
    fn cable_length_m<'py>(&self, py: Python<'py>, theta_rad: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr(py, theta_rad.as_slice()?.iter().map(|&t| self.inner.cable().length_m(t)).collect()))
    }

    /// Anchor positions ((xp, yp), (xd, yd)) in m for one θ.
    fn anchors(&self, theta_rad: f64) -> ([f64; 2], [f64; 2]) {
        self.inner.cable().anchors(&ElbowAngle::new(theta_rad))
    }

    /// Simulate with per-step speed command, enable flag and arm angle/velocity. Returns a dict of
    /// arrays (one value per step).
    #[pyo3(signature = (speed_ref_rad_per_s, enabled, theta_rad, theta_dot_rad_per_s, dt_s, pretension_n, seed, load_cell_stuck_n, cable_detached))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self, py: Python<'py>, speed_ref_rad_per_s: PyReadonlyArray1<'py, f64>, enabled: PyReadonlyArray1<'py, bool>,
        theta_rad: PyReadonlyArray1<'py, f64>, theta_dot_rad_per_s: PyReadonlyArray1<'py, f64>, dt_s: f64, pretension_n: f64,
        seed: u64, load_cell_stuck_n: Option<f64>, cable_detached: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        aanlab_core::error::in_range("dt_s", dt_s, 1e-7, 0.1, "in [1e-7, 0.1] s").map_err(param_err)?;
        aanlab_core::error::non_negative("pretension_n", pretension_n, ">= 0 N").map_err(param_err)?;
        let w = speed_ref_rad_per_s.as_slice()?.to_vec();
        let n = w.len();
        let en = enabled.as_slice()?.to_vec();
        let q = theta_rad.as_slice()?.to_vec();
        let qd = theta_dot_rad_per_s.as_slice()?.to_vec();
        check_len("enabled", en.len(), n)?;
        check_len("theta_rad", q.len(), n)?;
        check_len("theta_dot_rad_per_s", qd.len(), n)?;
        let p = self.inner;
        let outs = py.detach(move || {
            let mut st = ExosuitState::new(&p, q.first().copied().unwrap_or(0.0), pretension_n, seed);
            st.load_cell_stuck_n = load_cell_stuck_n;
            st.cable_detached = cable_detached;
            (0..n)
                .map(|k| {
                    let inp = ExosuitInput { speed_ref_rad_per_s: w[k], enabled: en[k], angle: ElbowAngle::new(q[k]), theta_dot_rad_per_s: qd[k] };
                    let o = exosuit::step(&p, &mut st, &inp, dt_s);
                    (o, st.motor_angle_rad)
                })
                .collect::<Vec<_>>()
        });
        let d = PyDict::new(py);
        let col = |f: &dyn Fn(&(exosuit::ExosuitOutput, f64)) -> f64| arr(py, outs.iter().map(f).collect());
        d.set_item("tension_n", col(&|o| o.0.tension_n))?;
        d.set_item("tension_motor_side_n", col(&|o| o.0.tension_motor_side_n))?;
        d.set_item("load_cell_n", col(&|o| o.0.load_cell_n))?;
        d.set_item("moment_arm_m", col(&|o| o.0.moment_arm_m))?;
        d.set_item("elbow_torque_nm", col(&|o| o.0.elbow_torque_nm))?;
        d.set_item("motor_torque_nm", col(&|o| o.0.motor_torque_nm))?;
        d.set_item("motor_speed_rad_per_s", col(&|o| o.0.motor_speed_rad_per_s))?;
        d.set_item("motor_power_w", col(&|o| o.0.motor_power_w))?;
        d.set_item("motor_angle_rad", col(&|o| o.1))?;
        d.set_item("stretch_m", col(&|o| o.0.stretch_m))?;
        d.set_item("slack", numpy::PyArray1::from_iter(py, outs.iter().map(|o| o.0.slack)))?;
        Ok(d)
    }
}

// ---------------------------------------------------------------- EMG

fn emg_slots(s: &mut EmgSpec) -> [(&'static str, &mut f64); 4] {
    [
        ("amplitude_uv", &mut s.amplitude_uv),
        ("baseline_uv", &mut s.baseline_uv),
        ("rms_window_s", &mut s.rms_window_s),
        ("blank_after_stim_s", &mut s.blank_after_stim_s),
    ]
}

/// Validated EMG parameters (Rust core). Use `aanlab.elbow.plant.Emg` instead.
#[pyclass(name = "EmgParams", module = "aanlab._core", frozen)]
#[derive(Clone)]
pub struct PyEmgParams {
    /// The core object.
    pub inner: EmgParams,
}

#[pymethods]
impl PyEmgParams {
    /// Defaults with overrides (µV, s) as keyword arguments.
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut spec = EmgSpec::default();
        apply(overrides, "emg", &mut emg_slots(&mut spec), |_, _| Ok(false))?;
        Ok(Self { inner: EmgParams::new(spec).map_err(param_err)? })
    }

    /// All parameter values as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let mut s = *self.inner.spec();
        for (k, v) in emg_slots(&mut s) {
            d.set_item(k, *v)?;
        }
        Ok(d)
    }

    /// Expected envelope A u + e0 (µV) at constant activation u.
    fn expected_rms_uv(&self, activation: f64) -> f64 {
        self.inner.expected_rms_uv(activation)
    }

    /// Simulate one sample per step. Returns (raw_uv, emg_uv, new_sample, available).
    #[allow(clippy::type_complexity)]
    fn simulate<'py>(
        &self, py: Python<'py>, activation: PyReadonlyArray1<'py, f64>, stim_on: PyReadonlyArray1<'py, bool>, dt_s: f64, seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>)> {
        aanlab_core::error::in_range("dt_s", dt_s, 1e-6, 0.1, "in [1e-6, 0.1] s").map_err(param_err)?;
        let u = activation.as_slice()?.to_vec();
        let s = stim_on.as_slice()?.to_vec();
        check_len("stim_on", s.len(), u.len())?;
        let p = self.inner;
        let outs = py.detach(move || {
            let mut st = EmgState::new(seed);
            u.iter().zip(&s).map(|(&u, &s)| emg::step(&p, &mut st, u, s, dt_s)).collect::<Vec<_>>()
        });
        Ok((
            arr(py, outs.iter().map(|o| o.raw_uv).collect()),
            arr(py, outs.iter().map(|o| o.emg_uv).collect()),
            PyArray1::from_iter(py, outs.iter().map(|o| o.new_sample)),
            PyArray1::from_iter(py, outs.iter().map(|o| o.available)),
        ))
    }
}

// ---------------------------------------------------------------- subjects

/// E-Table 3.1 as a list of dicts (id, sex, age_years, body_mass_kg, height_m, current_ma).
#[pyfunction]
fn elbow_subject_table<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
    E_TABLE_3_1
        .iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("id", s.id)?;
            d.set_item("sex", if s.sex == Sex::Male { "male" } else { "female" })?;
            d.set_item("age_years", s.age_years)?;
            d.set_item("body_mass_kg", s.body_mass_kg)?;
            d.set_item("height_m", s.height_m)?;
            d.set_item("current_ma", s.current_ma)?;
            Ok(d)
        })
        .collect()
}

fn subject_slots(s: &mut SubjectSpec) -> [(&'static str, &mut f64); 17] {
    [
        ("muscle_strength_scale", &mut s.muscle_strength_scale),
        ("fatigue_rate_scale", &mut s.fatigue_rate_scale),
        ("emg_amplitude_uv", &mut s.emg.amplitude_uv),
        ("emg_baseline_uv", &mut s.emg.baseline_uv),
        ("emg_rms_window_s", &mut s.emg.rms_window_s),
        ("emg_blank_after_stim_s", &mut s.emg.blank_after_stim_s),
        ("tone_activation", &mut s.tone_activation),
        ("tone_torque_sd_nm", &mut s.tone_torque_sd_nm),
        ("tone_time_constant_s", &mut s.tone_time_constant_s),
        ("max_voluntary_torque_nm", &mut s.max_voluntary_torque_nm),
        ("attempt_torque_fraction", &mut s.attempt_torque_fraction),
        ("target_ratio_60", &mut s.target_ratio_60),
        ("target_ratio_90", &mut s.target_ratio_90),
        ("ratio_log_sd", &mut s.ratio_log_sd),
        ("attempt_rise_s", &mut s.attempt_rise_s),
        ("attempt_hold_s", &mut s.attempt_hold_s),
        ("attempt_fall_s", &mut s.attempt_fall_s),
    ]
}

/// Validated virtual subject (Rust core). Use `aanlab.elbow.subjects.Subject` instead.
#[pyclass(name = "ElbowSubjectParams", module = "aanlab._core", frozen)]
#[derive(Clone)]
pub struct PyElbowSubjectParams {
    /// The core object.
    pub inner: SubjectParams,
}

#[pymethods]
impl PyElbowSubjectParams {
    /// Subject `index` (0–5) of E-Table 3.1. With `seed` the scale factors are drawn from
    /// `Rng::new(seed).split(index)` (log-normal σ as keyword `*_log_sd`); without, all are 1.
    /// Other keyword arguments override fields (SI / µV).
    #[new]
    #[pyo3(signature = (index, seed = None, **overrides))]
    fn new(index: usize, seed: Option<u64>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        if index > 5 {
            return Err(PyValueError::new_err(format!("subject.index: expected an integer in [0, 5], got {index}")));
        }
        let mut var = VariabilitySpec::default();
        // variability keys first (they shape the draw), then field overrides
        let mut rest = Vec::new();
        if let Some(d) = overrides {
            for (k, v) in d.iter() {
                let key: String = k.extract()?;
                let slot = match key.as_str() {
                    "strength_log_sd" => Some(&mut var.strength_log_sd),
                    "fatigue_rate_log_sd" => Some(&mut var.fatigue_rate_log_sd),
                    "emg_amplitude_log_sd" => Some(&mut var.emg_amplitude_log_sd),
                    "emg_baseline_log_sd" => Some(&mut var.emg_baseline_log_sd),
                    _ => None,
                };
                match slot {
                    Some(s) => {
                        let x: f64 = v.extract().map_err(|_| bad(&format!("subject.{key}"), "a number >= 0", &v))?;
                        aanlab_core::error::in_range("subject.log_sd", x, 0.0, 2.0, "in [0, 2]").map_err(|e| {
                            PyValueError::new_err(format!("subject.{key}: expected {}, got {}", e.allowed, e.value))
                        })?;
                        *s = x;
                    }
                    None => rest.push((key, v)),
                }
            }
        }
        let mut spec = match seed {
            Some(s) => SubjectSpec::draw(index, &var, &mut Rng::new(s).split(index as u64)),
            None => SubjectSpec::nominal(index),
        };
        let py = overrides.map(|d| d.py());
        if let Some(py) = py {
            let d = PyDict::new(py);
            for (k, v) in rest {
                d.set_item(k, v)?;
            }
            apply(Some(&d), "subject", &mut subject_slots(&mut spec), |_, _| Ok(false))?;
        }
        Ok(Self { inner: SubjectParams::new(spec).map_err(param_err)? })
    }

    /// All values as a flat dict (table row + model fields + derived `resting_emg_uv`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let mut s = *self.inner.spec();
        let info = s.info;
        d.set_item("id", info.id)?;
        d.set_item("sex", if info.sex == Sex::Male { "male" } else { "female" })?;
        d.set_item("age_years", info.age_years)?;
        d.set_item("body_mass_kg", info.body_mass_kg)?;
        d.set_item("height_m", info.height_m)?;
        d.set_item("current_ma", info.current_ma)?;
        for (k, v) in subject_slots(&mut s) {
            d.set_item(k, *v)?;
        }
        d.set_item("resting_emg_uv", self.inner.resting_emg_uv())?;
        Ok(d)
    }

    /// This subject's arm parameters.
    fn arm(&self) -> PyArmParams {
        PyArmParams { inner: *self.inner.arm() }
    }

    /// This subject's EMG parameters.
    fn emg(&self) -> PyEmgParams {
        PyEmgParams { inner: *self.inner.emg() }
    }

    /// Simulate `n_steps` of length `dt_s`; an attempt at level 60 or 90 starts at each step index
    /// in `attempt_steps`. Returns (activation, voluntary_torque_nm, attempting, ratios per attempt).
    #[allow(clippy::type_complexity)]
    fn simulate<'py>(
        &self, py: Python<'py>, n_steps: usize, dt_s: f64, attempt_steps: Vec<usize>, attempt_levels: Vec<u32>, seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<f64>>)> {
        aanlab_core::error::in_range("dt_s", dt_s, 1e-6, 0.1, "in [1e-6, 0.1] s").map_err(param_err)?;
        check_len("attempt_levels", attempt_levels.len(), attempt_steps.len())?;
        let mut levels = Vec::with_capacity(attempt_levels.len());
        for &l in &attempt_levels {
            levels.push(match l {
                60 => IntentLevel::Deg60,
                90 => IntentLevel::Deg90,
                other => return Err(PyValueError::new_err(format!("attempt_levels: expected 60 or 90, got {other}"))),
            });
        }
        let p = self.inner;
        let (outs, ratios) = py.detach(move || {
            let mut st = SubjectState::new(seed);
            let mut ratios = Vec::new();
            let mut next = 0usize;
            let mut order: Vec<usize> = (0..attempt_steps.len()).collect();
            order.sort_by_key(|&i| attempt_steps[i]);
            let outs = (0..n_steps)
                .map(|k| {
                    while next < order.len() && attempt_steps[order[next]] == k {
                        ratios.push(subject::begin_attempt(&p, &mut st, levels[order[next]]));
                        next += 1;
                    }
                    subject::step(&p, &mut st, dt_s)
                })
                .collect::<Vec<_>>();
            (outs, ratios)
        });
        Ok((
            arr(py, outs.iter().map(|o| o.activation).collect()),
            arr(py, outs.iter().map(|o| o.voluntary_torque_nm).collect()),
            PyArray1::from_iter(py, outs.iter().map(|o| o.attempting)),
            arr(py, ratios),
        ))
    }
}

/// Register the elbow plant classes on `aanlab._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyArmParams>()?;
    m.add_class::<PyExosuitParams>()?;
    m.add_class::<PyEmgParams>()?;
    m.add_class::<PyElbowSubjectParams>()?;
    m.add_function(wrap_pyfunction!(elbow_subject_table, m)?)?;
    Ok(())
}
