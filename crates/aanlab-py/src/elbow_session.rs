//! Bindings of the elbow session loop (`aanlab_core::elbow::session`). Thin: a list of session
//! specs (dicts) in, per-session dicts of NumPy columns out; sessions run in parallel over
//! `std::thread::scope` with the GIL released. Use `aanlab.elbow.session` instead.
use aanlab_core::elbow::controller::Condition;
use aanlab_core::elbow::ding2007::Ding2007Spec;
use aanlab_core::elbow::session::{
    ElbowEventRecord, ElbowRep, ElbowSession, ElbowSessionSpec, ElbowSink, ElbowSummary, ElbowTick, FaultSpec,
    NullElbowSink, SessionEnd, SummarySink, VecElbowSink, MAX_REPS,
};
use aanlab_core::elbow::subject::SubjectSpec;
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::param_err;

fn bad(field: &str, allowed: &str, got: String) -> PyErr {
    PyValueError::new_err(format!("{field}: expected {allowed}, got {got}"))
}

const KEYS: &[&str] = &[
    "subject", "condition", "n_reps", "study_seed", "angles_deg", "seed", "gain_fes_initial", "resume_after_fault",
    "max_faults", "tune_current", "run_calibration", "post_test", "fes_curve_abc", "record_calibration_ticks",
    "faults", "nominal_subject", "muscle", "motor_velocity_max_rad_s", "record_every", "fitness_t_fat_s",
    "fitness_t_rec_s", "fitness_activation_exponent", "fitness_min", "fitness_layers", "fatigue_rate_scale", "fitness_enabled", "tone_torque_sd_nm", "biceps_v_max_m_per_s",
    "subject_overrides", "gain_fes_min", "fes_train_cv",
];
const SUBJECT_OVERRIDE_KEYS: &[&str] = &["muscle_strength_scale", "fatigue_rate_scale"];
const FAULT_KEYS: &[&str] = &[
    "nan_angle_at_s", "stuck_load_cell_at_s", "lost_stim_at_s", "slack_cable_at_s", "spasm_rep", "spasm_delay_s",
    "spasm_torque_nm", "spasm_duration_s",
];

fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, allowed: &str) -> PyResult<Option<T>> {
    match d.get_item(key)? {
        None => Ok(None),
        Some(v) if v.is_none() => Ok(None),
        Some(v) => v.extract::<T>().map(Some).map_err(|_| {
            bad(key, allowed, v.repr().map(|r| r.to_string()).unwrap_or_default())
        }),
    }
}

use pyo3::conversion::FromPyObjectOwned;

fn build_spec(d: &Bound<'_, PyDict>) -> PyResult<ElbowSessionSpec> {
    for (k, _) in d.iter() {
        let key: String = k.extract()?;
        if !KEYS.contains(&key.as_str()) {
            return Err(PyValueError::new_err(format!("{key}: unknown session key; expected one of {}", KEYS.join(", "))));
        }
    }
    let subject: i64 = get(d, "subject", "an integer in [0, 5]")?.ok_or_else(|| bad("subject", "an integer in [0, 5]", "nothing".into()))?;
    if !(0..=5).contains(&subject) {
        return Err(bad("subject", "an integer in [0, 5]", subject.to_string()));
    }
    let cond: String = get(d, "condition", "'exo', 'fes' or 'hybrid'")?.unwrap_or_else(|| "hybrid".into());
    let condition = match cond.as_str() {
        "exo" => Condition::Exo,
        "fes" => Condition::Fes,
        "hybrid" => Condition::Hybrid,
        other => return Err(bad("condition", "'exo', 'fes' or 'hybrid'", format!("'{other}'"))),
    };
    let n_reps: i64 = get(d, "n_reps", "an integer in [0, 256]")?.unwrap_or(30);
    if !(0..=MAX_REPS as i64).contains(&n_reps) {
        return Err(bad("n_reps", "an integer in [0, 256]", n_reps.to_string()));
    }
    let study_seed: u64 = get(d, "study_seed", "an integer >= 0")?.unwrap_or(0);
    let mut spec = ElbowSessionSpec::for_study(study_seed, subject as usize, condition, n_reps as u32);
    if get::<bool>(d, "nominal_subject", "true or false")?.unwrap_or(false) {
        spec.subject = SubjectSpec::nominal(subject as usize);
    }
    if let Some(a) = get::<Vec<i64>>(d, "angles_deg", "a list of 60/90")? {
        if a.len() < n_reps as usize {
            return Err(bad("angles_deg", &format!("{n_reps} angles"), format!("{} angles", a.len())));
        }
        for (i, x) in a.iter().enumerate().take(MAX_REPS) {
            if *x != 60 && *x != 90 {
                return Err(bad(&format!("angles_deg[{i}]"), "60 or 90", x.to_string()));
            }
            spec.angles_deg[i] = *x as u8;
        }
    }
    if let Some(s) = get::<u64>(d, "seed", "an integer >= 0")? {
        spec.seed = s;
    }
    if let Some(g) = get::<f64>(d, "gain_fes_initial", "a number in (0, 1]")? {
        spec.controller.gain_fes_initial_hybrid = g;
    }
    if let Some(w) = get::<f64>(d, "motor_velocity_max_rad_s", "a number > 0")? {
        spec.controller.motor_velocity_max_rad_s = w;
    }
    if let Some(b) = get::<bool>(d, "resume_after_fault", "true or false")? {
        spec.resume_after_fault = b;
    }
    if let Some(m) = get::<u32>(d, "max_faults", "an integer >= 0")? {
        spec.max_faults = m;
    }
    if let Some(b) = get::<bool>(d, "tune_current", "true or false")? {
        spec.tune_current = b;
    }
    if let Some(b) = get::<bool>(d, "run_calibration", "true or false")? {
        spec.run_calibration = b;
    }
    if let Some(b) = get::<bool>(d, "post_test", "true or false")? {
        spec.post_test = b;
    }
    if let Some(n) = get::<u32>(d, "record_every", "an integer >= 1")? {
        spec.record_every = n;
    }
    if let Some(b) = get::<bool>(d, "record_calibration_ticks", "true or false")? {
        spec.record_calibration_ticks = b;
    }
    if let Some(abc) = get::<[f64; 3]>(d, "fes_curve_abc", "three numbers [a, b, c]")? {
        spec.fes_curve_abc = abc;
    }
    if let Some(m) = get::<String>(d, "muscle", "'study' or 'biceps'")? {
        spec.muscle = match m.as_str() {
            "study" => spec.muscle,
            "biceps" => Ding2007Spec::biceps(),
            other => return Err(bad("muscle", "'study' or 'biceps'", format!("'{other}'"))),
        };
    }
    if let Some(v) = get::<f64>(d, "biceps_v_max_m_per_s", "a number >= 0 m/s (0 = no force-velocity effect)")? {
        spec.biceps_v_max_m_per_s = v;
    }
    if let Some(v) = get::<f64>(d, "fes_train_cv", "a number in [0, 0.5] (0 = no train-to-train scatter)")? {
        spec.fes_train_cv = v;
    }
    if let Some(v) = get::<f64>(d, "tone_torque_sd_nm", "a number >= 0 N m")? {
        spec.subject.tone_torque_sd_nm = v;
    }
    if let Some(v) = get::<f64>(d, "fitness_t_fat_s", "a number > 0 s")? {
        spec.muscle.fitness_t_fat_s = v;
    }
    if let Some(v) = get::<f64>(d, "fitness_t_rec_s", "a number > 0 s")? {
        spec.muscle.fitness_t_rec_s = v;
    }
    if let Some(v) = get::<f64>(d, "fitness_activation_exponent", "a number in [1, 4]")? {
        spec.muscle.fitness_activation_exponent = v;
    }
    if let Some(v) = get::<u32>(d, "fitness_layers", "an integer in [1, 8]")? {
        spec.muscle.fitness_layers = v;
    }
    if let Some(v) = get::<f64>(d, "fitness_min", "a number in [0, 0.999]")? {
        spec.muscle.fitness_min = v;
    }
    if let Some(v) = get::<f64>(d, "fatigue_rate_scale", "a number >= 0")? {
        spec.muscle.fatigue_rate_scale = v;
    }
    if let Some(v) = get::<bool>(d, "fitness_enabled", "true or false")? {
        spec.muscle.fitness_enabled = v;
    }
    if let Some(g) = get::<f64>(d, "gain_fes_min", "a number in [0, 1]")? {
        if !(0.0..=1.0).contains(&g) {
            return Err(bad("gain_fes_min", "a number in [0, 1]", g.to_string()));
        }
        spec.controller.gain_fes_min = g;
    }
    // Per-subject muscle factors (SubjectSpec fields; the session applies them to the muscle:
    // A_rest × strength, fatigue rates × and T_fat ÷ fatigue-rate scale). They REPLACE the factors
    // drawn from the study seed (and those of `nominal_subject`).
    if let Some(od) = d.get_item("subject_overrides")?.filter(|v| !v.is_none()) {
        let od = od.cast::<PyDict>().map_err(|_| bad("subject_overrides", "a dict", "another type".into()))?;
        for (k, v) in od.iter() {
            let key: String = k.extract()?;
            let field = format!("subject_overrides.{key}");
            if !SUBJECT_OVERRIDE_KEYS.contains(&key.as_str()) {
                return Err(PyValueError::new_err(format!("{field}: unknown subject override; expected one of {}", SUBJECT_OVERRIDE_KEYS.join(", "))));
            }
            // > 0, also for the fatigue-rate scale: at 0 the session would zero the Ding rates but
            // leave the fitness T_fat unscaled (see ElbowSession::new), i.e. not "no fatigue".
            let allowed = "a finite number > 0";
            let x = v.extract::<f64>().map_err(|_| bad(&field, allowed, v.repr().map(|r| r.to_string()).unwrap_or_default()))?;
            if !(x.is_finite() && x > 0.0) {
                return Err(bad(&field, allowed, x.to_string()));
            }
            match key.as_str() {
                "muscle_strength_scale" => spec.subject.muscle_strength_scale = x,
                "fatigue_rate_scale" => spec.subject.fatigue_rate_scale = x,
                _ => unreachable!("checked above"),
            }
        }
    }
    if let Some(fd) = d.get_item("faults")? {
        let fd = fd.cast::<PyDict>().map_err(|_| bad("faults", "a dict", "another type".into()))?;
        let mut f = FaultSpec::default();
        for (k, v) in fd.iter() {
            let key: String = k.extract()?;
            let field = format!("faults.{key}");
            let num = || -> PyResult<f64> { v.extract::<f64>().map_err(|_| bad(&field, "a number", v.repr().map(|r| r.to_string()).unwrap_or_default())) };
            match key.as_str() {
                "nan_angle_at_s" => f.nan_angle_at_s = num()?,
                "stuck_load_cell_at_s" => f.stuck_load_cell_at_s = num()?,
                "lost_stim_at_s" => f.lost_stim_at_s = num()?,
                "slack_cable_at_s" => f.slack_cable_at_s = num()?,
                "spasm_rep" => f.spasm_rep = v.extract::<u32>().map_err(|_| bad(&field, "an integer >= 0", v.repr().map(|r| r.to_string()).unwrap_or_default()))?,
                "spasm_delay_s" => f.spasm_delay_s = num()?,
                "spasm_torque_nm" => f.spasm_torque_nm = num()?,
                "spasm_duration_s" => f.spasm_duration_s = num()?,
                _ => return Err(PyValueError::new_err(format!("{field}: unknown fault key; expected one of {}", FAULT_KEYS.join(", ")))),
            }
        }
        spec.faults = f;
    }
    Ok(spec)
}

struct Output {
    ticks: Vec<ElbowTick>,
    reps: Vec<ElbowRep>,
    events: Vec<ElbowEventRecord>,
    summary: ElbowSummary,
}

fn run_one(session: &ElbowSession, record_ticks: bool) -> Output {
    if record_ticks {
        let mut sink = VecElbowSink::default();
        let summary = session.run(&mut sink);
        Output { ticks: sink.ticks, reps: sink.reps, events: sink.events, summary }
    } else {
        let mut sink = SummarySink::default();
        let summary = session.run(&mut sink);
        Output { ticks: Vec::new(), reps: sink.reps, events: sink.events, summary }
    }
}

macro_rules! cols {
    ($py:expr, $d:expr, $rows:expr, $( $name:ident : $ty:ty ),* $(,)?) => {
        $( $d.set_item(stringify!($name), $rows.iter().map(|r| r.$name as $ty).collect::<Vec<$ty>>().into_pyarray($py))?; )*
    };
}

fn to_py<'py>(py: Python<'py>, o: &Output) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let t = PyDict::new(py);
    let ticks = &o.ticks;
    cols!(py, t, ticks, t_s: f64, segment: u8, rep: u32, phase: u8, in_trajectory: bool, theta_rad: f64, theta_dot_rad_s: f64,
          theta_meas_rad: f64, theta_ref_rad: f64, theta_target_rad: f64, tau_ref_tot_n_m: f64, tau_ref_fes_n_m: f64,
          tau_ref_exo_n_m: f64, tau_act_n_m: f64, tau_fes_n_m: f64, tau_exo_n_m: f64, tau_vol_n_m: f64, tau_spasm_n_m: f64,
          tau_m_exo_n_m: f64, tau_m_fes_n_m: f64, pw_cmd_us: f64, pw_stim_us: f64, pulse: bool, force_n: f64,
          a_n_per_s: f64, tau1_s: f64, km: f64, fitness: f64, gain_fes: f64, pw_offset_us: f64, tension_n: f64,
          load_cell_n: f64, slack: bool, motor_cmd_rad_s: f64, motor_enabled: bool, motor_torque_n_m: f64,
          motor_speed_rad_s: f64, motor_power_w: f64, emg_uv: f64, emg_available: bool, activation: f64, fault_code: u8);
    out.set_item("ticks", t)?;
    let r = PyDict::new(py);
    let reps = &o.reps;
    cols!(py, r, reps, rep: u32, requested_deg: f64, triggered_deg: f64, attempts: u32, t_start_s: f64, t_trigger_s: f64,
          t_end_s: f64, gain_fes: f64, gain_fes_next: f64, pw_offset_us: f64, delta_pw_us: f64, fatigue_k: f64,
          compensation: bool, pw_saturated: bool, target_reached: bool, rmse_angle_deg: f64, rmse_torque_nm: f64,
          max_pw_us: f64, motor_work_j: f64, motor_work_total_j: f64, complete: bool, traj_n: u64);
    for (k, name) in ["sx", "sy", "sxx", "syy", "sxy"].iter().enumerate() {
        r.set_item(format!("angle_{name}"), reps.iter().map(|x| x.angle_sums[k]).collect::<Vec<f64>>().into_pyarray(py))?;
        r.set_item(format!("torque_{name}"), reps.iter().map(|x| x.torque_sums[k]).collect::<Vec<f64>>().into_pyarray(py))?;
    }
    out.set_item("reps", r)?;
    let e = PyDict::new(py);
    let ev = &o.events;
    cols!(py, e, ev, t_s: f64, segment: u8, rep: u32, a: f64, b: f64, c: f64);
    e.set_item("code", ev.iter().map(|x| x.code as u8).collect::<Vec<u8>>().into_pyarray(py))?;
    out.set_item("events", e)?;
    let s = &o.summary;
    let sd = PyDict::new(py);
    sd.set_item("end", match s.end { SessionEnd::Completed => "completed", SessionEnd::Fault => "fault", SessionEnd::Timeout => "timeout" })?;
    sd.set_item("reps_completed", s.reps_completed)?;
    sd.set_item("ticks", s.ticks)?;
    sd.set_item("t_end_s", s.t_end_s)?;
    sd.set_item("t_trial_start_s", s.t_trial_start_s)?;
    sd.set_item("fault_code", s.fault_code)?;
    sd.set_item("fault_t_s", s.fault_t_s)?;
    sd.set_item("n_faults", s.n_faults)?;
    sd.set_item("current_amp", s.current_amp)?;
    sd.set_item("curve_abc", s.curve_abc.to_vec())?;
    sd.set_item("fit_ok", s.fit_ok)?;
    sd.set_item("fit_rmse_nm", s.fit_rmse_nm)?;
    sd.set_item("tau_pre_nm", s.tau_pre_nm)?;
    sd.set_item("tau_post_nm", s.tau_post_nm)?;
    sd.set_item("capacity_rested_nm", s.capacity_rested_nm)?;
    sd.set_item("capacity_pre_nm", s.capacity_pre_nm)?;
    sd.set_item("capacity_post_nm", s.capacity_post_nm)?;
    sd.set_item("max_pw_us", s.max_pw_us)?;
    sd.set_item("max_motor_torque_nm", s.max_motor_torque_nm)?;
    sd.set_item("motor_torque_limit_nm", s.motor_torque_limit_nm)?;
    sd.set_item("body_mass_kg", s.body_mass_kg)?;
    sd.set_item("trial_duration_s", s.trial_duration_s)?;
    out.set_item("summary", sd)?;
    let levels = &s.levels[..s.n_levels];
    let c = PyDict::new(py);
    cols!(py, c, levels, pw_us: f64, torque_steady_nm: f64, torque_max_nm: f64, theta_steady_rad: f64, n_samples: u32);
    out.set_item("calibration", c)?;
    Ok(out)
}

/// Run elbow sessions (list of spec dicts) in parallel; returns one dict per session with
/// `ticks`, `reps`, `events`, `calibration` (dicts of arrays) and `summary`.
#[pyfunction]
#[pyo3(signature = (specs, record_ticks = true, threads = 0))]
fn elbow_run_sessions<'py>(py: Python<'py>, specs: &Bound<'py, PyList>, record_ticks: bool, threads: usize) -> PyResult<Bound<'py, PyList>> {
    let mut sessions = Vec::with_capacity(specs.len());
    for (i, item) in specs.iter().enumerate() {
        let d = item.cast::<PyDict>().map_err(|_| bad(&format!("specs[{i}]"), "a dict", "another type".into()))?;
        let spec = build_spec(d)?;
        sessions.push(ElbowSession::new(spec).map_err(param_err)?);
    }
    let n_threads = if threads == 0 {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    } else {
        threads
    }
    .max(1)
    .min(sessions.len().max(1));
    let outputs: Vec<Output> = py.detach(|| {
        let next = std::sync::atomic::AtomicUsize::new(0);
        let results: Vec<std::sync::Mutex<Option<Output>>> = (0..sessions.len()).map(|_| std::sync::Mutex::new(None)).collect();
        std::thread::scope(|scope| {
            for _ in 0..n_threads {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= sessions.len() {
                        break;
                    }
                    let o = run_one(&sessions[i], record_ticks);
                    *results[i].lock().expect("no poisoning") = Some(o);
                });
            }
        });
        results.into_iter().map(|m| m.into_inner().expect("no poisoning").expect("every session ran")).collect()
    });
    let out = PyList::empty(py);
    for o in &outputs {
        out.append(to_py(py, o)?)?;
    }
    Ok(out)
}

/// Simulate sessions without any recording (speed runs); returns (ticks simulated, wall seconds).
#[pyfunction]
#[pyo3(signature = (specs, threads = 1))]
fn elbow_time_sessions(py: Python<'_>, specs: &Bound<'_, PyList>, threads: usize) -> PyResult<(u64, f64)> {
    let mut sessions = Vec::with_capacity(specs.len());
    for (i, item) in specs.iter().enumerate() {
        let d = item.cast::<PyDict>().map_err(|_| bad(&format!("specs[{i}]"), "a dict", "another type".into()))?;
        sessions.push(ElbowSession::new(build_spec(d)?).map_err(param_err)?);
    }
    let n_threads = threads.max(1).min(sessions.len().max(1));
    Ok(py.detach(|| {
        let t0 = std::time::Instant::now();
        let next = std::sync::atomic::AtomicUsize::new(0);
        let total = std::sync::atomic::AtomicU64::new(0);
        std::thread::scope(|scope| {
            for _ in 0..n_threads {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= sessions.len() {
                        break;
                    }
                    let mut sink = NullElbowSink;
                    let s = sessions[i].run(&mut sink);
                    total.fetch_add(s.ticks, std::sync::atomic::Ordering::Relaxed);
                });
            }
        });
        (total.load(std::sync::atomic::Ordering::Relaxed), t0.elapsed().as_secs_f64())
    }))
}

/// Rust Levenberg–Marquardt fit of E-Eq 2.6 (used inside the session); returns (a, b, c, rmse) or None.
#[pyfunction]
fn elbow_fit_fes_curve(pw_us: Vec<f64>, tau_nm: Vec<f64>) -> Option<(f64, f64, f64, f64)> {
    aanlab_core::elbow::fes_charge::fit_fes_curve(&pw_us, &tau_nm)
}

#[allow(dead_code)]
fn _assert_sink<S: ElbowSink>() {}

/// Register the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(elbow_run_sessions, m)?)?;
    m.add_function(wrap_pyfunction!(elbow_time_sessions, m)?)?;
    m.add_function(wrap_pyfunction!(elbow_fit_fes_curve, m)?)?;
    Ok(())
}
