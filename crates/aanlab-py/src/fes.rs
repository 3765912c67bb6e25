//! Bindings of `aanlab_core::elbow::ding2007`: the FES muscle model (Ding 2007 + Ding 2003 fatigue).
//! Thin: a dict of SI parameters in, NumPy arrays out; the simulation loop runs in Rust without the GIL.
use aanlab_core::elbow::ding2007::{self, Ding2007Params, Ding2007Spec, Ding2007State, Pulse};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::param_err;

/// Names of the float fields of `Ding2007Spec`, in declaration order.
const FLOAT_FIELDS: [&str; 21] = [
    "tau_c_s", "a_rest_n_per_s", "tau1_rest_s", "tau2_s", "km_rest", "r0_km_offset", "pd0_s", "pdt_s",
    "alpha_a_per_s2", "alpha_tau1_per_n", "alpha_km_per_s_n", "tau_fat_s", "fatigue_rate_scale",
    "current_ref_amp", "current_sat_amp", "recruit_slope_per_amp", "recruit_offset", "fitness_min",
    "fitness_t_fat_s", "fitness_t_rec_s", "fitness_activation_exponent",
];

/// Names of the integer fields of `Ding2007Spec`.
const INT_FIELDS: [&str; 1] = ["fitness_layers"];

/// Names of the bool fields of `Ding2007Spec`.
const BOOL_FIELDS: [&str; 2] = ["r0_uses_km_state", "fitness_enabled"];

fn field_mut<'a>(s: &'a mut Ding2007Spec, name: &str) -> Option<&'a mut f64> {
    Some(match name {
        "tau_c_s" => &mut s.tau_c_s,
        "a_rest_n_per_s" => &mut s.a_rest_n_per_s,
        "tau1_rest_s" => &mut s.tau1_rest_s,
        "tau2_s" => &mut s.tau2_s,
        "km_rest" => &mut s.km_rest,
        "r0_km_offset" => &mut s.r0_km_offset,
        "pd0_s" => &mut s.pd0_s,
        "pdt_s" => &mut s.pdt_s,
        "alpha_a_per_s2" => &mut s.alpha_a_per_s2,
        "alpha_tau1_per_n" => &mut s.alpha_tau1_per_n,
        "alpha_km_per_s_n" => &mut s.alpha_km_per_s_n,
        "tau_fat_s" => &mut s.tau_fat_s,
        "fatigue_rate_scale" => &mut s.fatigue_rate_scale,
        "current_ref_amp" => &mut s.current_ref_amp,
        "current_sat_amp" => &mut s.current_sat_amp,
        "recruit_slope_per_amp" => &mut s.recruit_slope_per_amp,
        "recruit_offset" => &mut s.recruit_offset,
        "fitness_min" => &mut s.fitness_min,
        "fitness_t_fat_s" => &mut s.fitness_t_fat_s,
        "fitness_t_rec_s" => &mut s.fitness_t_rec_s,
        "fitness_activation_exponent" => &mut s.fitness_activation_exponent,
        _ => return None,
    })
}

fn spec_to_dict<'py>(py: Python<'py>, s: &Ding2007Spec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mut copy = *s;
    for name in FLOAT_FIELDS {
        d.set_item(name, *field_mut(&mut copy, name).expect("known field"))?;
    }
    d.set_item("r0_uses_km_state", s.r0_uses_km_state)?;
    d.set_item("fitness_enabled", s.fitness_enabled)?;
    d.set_item("fitness_layers", s.fitness_layers)?;
    Ok(d)
}

/// Validated Ding 2007 muscle parameters (Rust core). Use `aanlab.fes.Ding2007` instead.
#[pyclass(name = "Ding2007Params", module = "aanlab._core", frozen)]
#[derive(Clone)]
pub struct PyDing2007Params {
    /// The core object.
    pub inner: Ding2007Params,
}

#[pymethods]
impl PyDing2007Params {
    /// Build from `preset` ("quadriceps" or "biceps") with SI overrides as keyword arguments.
    #[new]
    #[pyo3(signature = (preset = "quadriceps", **overrides))]
    fn new(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut spec = match preset {
            "quadriceps" => Ding2007Spec::quadriceps(),
            "biceps" => Ding2007Spec::biceps(),
            other => {
                return Err(PyValueError::new_err(format!(
                    "preset: expected 'quadriceps' or 'biceps', got {other:?}"
                )))
            }
        };
        if let Some(d) = overrides {
            for (k, v) in d.iter() {
                let key: String = k.extract()?;
                if BOOL_FIELDS.contains(&key.as_str()) {
                    let b: bool = v.extract().map_err(|_| {
                        PyValueError::new_err(format!("{key}: expected True or False, got {}", v.repr().map(|r| r.to_string()).unwrap_or_default()))
                    })?;
                    if key == "r0_uses_km_state" { spec.r0_uses_km_state = b } else { spec.fitness_enabled = b }
                } else if INT_FIELDS.contains(&key.as_str()) {
                    spec.fitness_layers = v.extract().map_err(|_| {
                        PyValueError::new_err(format!("{key}: expected an integer in [1, 8], got {}", v.repr().map(|r| r.to_string()).unwrap_or_default()))
                    })?;
                } else if let Some(slot) = field_mut(&mut spec, &key) {
                    *slot = v.extract().map_err(|_| {
                        PyValueError::new_err(format!("{key}: expected a number, got {}", v.repr().map(|r| r.to_string()).unwrap_or_default()))
                    })?;
                } else {
                    return Err(PyValueError::new_err(format!(
                        "{key}: unknown parameter; expected one of {}, {}, {}",
                        FLOAT_FIELDS.join(", "), INT_FIELDS.join(", "), BOOL_FIELDS.join(", ")
                    )));
                }
            }
        }
        Ok(Self { inner: Ding2007Params::new(spec).map_err(param_err)? })
    }

    /// All parameter values as a dict (SI).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_to_dict(py, self.inner.spec())
    }

    /// D07 pulse-width factor g(PW) for a width in s.
    fn pw_factor(&self, width_s: f64) -> f64 {
        self.inner.pw_factor(width_s)
    }

    /// Amplitude recruitment factor λ(I) for a current in A.
    fn current_factor(&self, current_amp: f64) -> f64 {
        self.inner.current_factor(current_amp)
    }

    /// Simulate from rest. Pulse widths in s, currents in A (arrays of the pulse count).
    /// Returns arrays (cn, force_n, a_n_per_s, tau1_s, km, fitness) sampled at `t_eval_s`.
    #[pyo3(signature = (pulse_times_s, pulse_widths_s, pulse_currents_amp, t_eval_s, max_dt_s))]
    #[allow(clippy::type_complexity)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        pulse_times_s: PyReadonlyArray1<'py, f64>,
        pulse_widths_s: PyReadonlyArray1<'py, f64>,
        pulse_currents_amp: PyReadonlyArray1<'py, f64>,
        t_eval_s: PyReadonlyArray1<'py, f64>,
        max_dt_s: f64,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let times = pulse_times_s.as_slice()?.to_vec();
        let widths = pulse_widths_s.as_slice()?;
        let currents = pulse_currents_amp.as_slice()?;
        if widths.len() != times.len() || currents.len() != times.len() {
            return Err(PyValueError::new_err(format!(
                "pulse_widths_s/pulse_currents_amp: expected length {} (as pulse_times_s), got {}/{}",
                times.len(), widths.len(), currents.len()
            )));
        }
        let pulses = widths
            .iter()
            .zip(currents)
            .map(|(&w, &c)| Pulse::new(w, c).map_err(param_err))
            .collect::<PyResult<Vec<_>>>()?;
        let t_eval = t_eval_s.as_slice()?.to_vec();
        let params = self.inner;
        let states = py
            .detach(move || {
                let mut state = Ding2007State::rest(&params);
                let mut out = vec![state; t_eval.len()];
                ding2007::simulate(&params, &mut state, &times, &pulses, &t_eval, max_dt_s, &mut out).map(|_| out)
            })
            .map_err(param_err)?;
        let col = |f: fn(&Ding2007State) -> f64| PyArray1::from_iter(py, states.iter().map(f));
        Ok((col(|s| s.cn), col(|s| s.force_n), col(|s| s.a_n_per_s), col(|s| s.tau1_s), col(|s| s.km),
            col(|s| s.fitness)))
    }
}

/// A muscle with its state, stepped from Python (for controllers that choose each pulse).
/// Use `aanlab.fes.Ding2007.stepper()` instead.
#[pyclass(name = "Ding2007Stepper", module = "aanlab._core")]
pub struct PyDing2007Stepper {
    params: Ding2007Params,
    state: Ding2007State,
}

#[pymethods]
impl PyDing2007Stepper {
    /// A rested muscle at t = 0.
    #[new]
    fn new(params: &PyDing2007Params) -> Self {
        Self { params: params.inner, state: Ding2007State::rest(&params.inner) }
    }

    /// Deliver one pulse now (width in s, current in A).
    fn pulse(&mut self, width_s: f64, current_amp: f64) -> PyResult<()> {
        let p = Pulse::new(width_s, current_amp).map_err(param_err)?;
        ding2007::apply_pulse(&self.params, &mut self.state, p);
        Ok(())
    }

    /// Advance by `duration_s` without pulses in sub-steps of at most `max_dt_s`.
    fn advance(&mut self, duration_s: f64, max_dt_s: f64) -> PyResult<()> {
        aanlab_core::error::non_negative("duration_s", duration_s, ">= 0 s").map_err(param_err)?;
        aanlab_core::error::positive("max_dt_s", max_dt_s, "> 0 s").map_err(param_err)?;
        ding2007::advance_by(&self.params, &mut self.state, duration_s, max_dt_s);
        Ok(())
    }

    /// Current state as a dict (t_s, cn, force_n, a_n_per_s, tau1_s, km, fitness, pulse_sum, drive,
    /// since_pulse_s).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.state;
        let d = PyDict::new(py);
        d.set_item("t_s", s.t_s)?;
        d.set_item("cn", s.cn)?;
        d.set_item("force_n", s.force_n)?;
        d.set_item("a_n_per_s", s.a_n_per_s)?;
        d.set_item("tau1_s", s.tau1_s)?;
        d.set_item("km", s.km)?;
        d.set_item("fitness", s.fitness)?;
        d.set_item("pulse_sum", s.pulse_sum)?;
        d.set_item("drive", s.drive)?;
        d.set_item("since_pulse_s", s.since_pulse_s)?;
        Ok(d)
    }
}

/// Register the FES classes on `aanlab._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDing2007Params>()?;
    m.add_class::<PyDing2007Stepper>()?;
    Ok(())
}
