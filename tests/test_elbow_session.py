"""The closed elbow loop (aanlab_core::elbow::session) through the Python API.

Checks against independent truth: bitwise determinism, the recording of a faulted run equal to
the fault-free run up to the injection, the hardware limits (PW ≤ 500 µs, |motor torque| ≤ the
AK60-6 peak of 9 N·m), the supervisor's documented detection times, the protocol (15 × 60°,
15 × 90°), E-Eq 2.12 on the recorded gains, and the core's calibration fit against SciPy.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import curve_fit

from aanlab import _core
from aanlab.elbow.session import FAULT_CODES, run_session, run_sessions, session_spec

PW_MAX_US = 500.0        # stimulator limit of the thesis (E-Sec 2.2.3)
MOTOR_PEAK_NM = 9.0      # AK60-6 peak output torque (exosuit spec)
DT = 1e-3


@pytest.fixture(scope="module")
def base():
    return run_session(5, "hybrid", n_reps=3)


def _t_rel(res):
    return res.ticks["t_s"].to_numpy() - res.summary["t_trial_start_s"]


def test_deterministic_and_seeded(base):
    again = run_session(5, "hybrid", n_reps=3)
    for col in ("theta_rad", "pw_cmd_us", "tension_n", "emg_uv", "force_n"):
        assert np.array_equal(base.ticks[col].to_numpy(), again.ticks[col].to_numpy()), col
    pd.testing.assert_frame_equal(base.reps, again.reps)
    other = run_session(5, "hybrid", n_reps=3, study_seed=7)
    assert not np.array_equal(base.ticks["theta_rad"].to_numpy()[:5000], other.ticks["theta_rad"].to_numpy()[:5000])


def test_protocol_angle_order_balanced_and_per_subject():
    specs = [session_spec(s, c, 30, resume_after_fault=True, max_faults=30) for s in (0, 1) for c in ("exo", "fes")]
    res = run_sessions(specs, record_ticks=False)
    orders = {(r.subject, r.condition): r.reps["requested_deg"].to_numpy() for r in res}
    for req in orders.values():
        assert len(req) == 30 and (req == 60).sum() == 15 and (req == 90).sum() == 15  # E-Sec 3.1
    assert np.array_equal(orders[(0, "exo")], orders[(0, "fes")])  # one random order per subject
    assert not np.array_equal(orders[(0, "exo")], orders[(1, "exo")])


def test_recording_and_limits(base):
    tk = base.ticks
    t = tk["t_s"].to_numpy()
    assert np.allclose(np.diff(t), DT)  # every tick recorded, no gaps
    assert tk["pw_cmd_us"].between(0.0, PW_MAX_US).all() and tk["pw_stim_us"].between(0.0, PW_MAX_US).all()
    assert tk["motor_torque_n_m"].abs().max() <= MOTOR_PEAK_NM + 1e-9
    # 40 Hz pulses while stimulating (E-Sec 2.1.2): intervals between pulses are 25 ticks
    pulse_t = t[tk["pulse"].to_numpy(bool)]
    gaps = np.diff(pulse_t)
    assert np.allclose(gaps[gaps < 0.1], 0.025)
    # per-repetition angle RMSE equals the RMSE recomputed from the ticks (second method)
    for _, r in base.reps.iterrows():
        g = tk[(tk["rep"] == r["rep"]) & tk["in_trajectory"]]
        rm = np.degrees(np.sqrt(np.mean((g["theta_ref_rad"] - g["theta_rad"]) ** 2)))
        assert r["rmse_angle_deg"] == pytest.approx(rm, rel=1e-9)
        assert 0 < len(g) <= 3001  # the 3-s minimum-jerk window (E-Eq 2.13), shorter if θ_ref is passed early


def test_conditions_use_only_their_actuators():
    fes = run_session(2, "fes", n_reps=2)
    exo = run_session(2, "exo", n_reps=2)
    trial = fes.ticks[fes.ticks.segment == 1]
    assert (trial["tau_exo_n_m"] == 0.0).all() and (trial["motor_power_w"] == 0.0).all()  # motor off, cable slack
    assert (fes.reps["motor_work_j"] == 0.0).all()
    assert (exo.ticks["pw_cmd_us"] == 0.0).all() and not exo.ticks["pulse"].any()


def _faulted(condition, faults, n_reps=3):
    return run_session(5, condition, n_reps=n_reps, faults=faults)


def _check_safe_after(res, release_s=1.0):
    """Stimulation stopped and the cable released after the fault; everything before is recorded."""
    tk = res.ticks
    s = res.summary
    assert s["end"] == "fault" and s["fault_code"] != 0
    tf = s["fault_t_s"]
    after = tk[tk["t_s"] > tf + 1e-9]
    assert (after["pw_cmd_us"] == 0.0).all()
    # the stimulator's link watchdog (0.2 s) at the latest: no more pulses
    assert not after[after["t_s"] > tf + 0.2 + 1e-9]["pulse"].any()
    late = after[after["t_s"] > tf + release_s + 1e-9]
    assert not late["motor_enabled"].any()  # released, then zero torque
    assert tk["pw_stim_us"].max() <= PW_MAX_US and tk["motor_torque_n_m"].abs().max() <= MOTOR_PEAK_NM + 1e-9
    # the recording runs on for post_fault_s (2 s) after the fault, without gaps
    assert tk["t_s"].iloc[-1] == pytest.approx(tf + 2.0, abs=2e-3)
    assert np.allclose(np.diff(tk["t_s"].to_numpy()), DT)
    # the interrupted repetition is reported as incomplete
    assert not res.reps["complete"].iloc[-1]


def _same_until(res, base, t_rel):
    n = int(np.searchsorted(_t_rel(base), t_rel))
    for col in ("theta_rad", "pw_cmd_us", "tension_n", "motor_torque_n_m"):
        assert np.array_equal(res.ticks[col].to_numpy()[:n], base.ticks[col].to_numpy()[:n]), col


def _trigger_rel(base):
    return float(base.reps["t_trigger_s"].iloc[0] - base.summary["t_trial_start_s"])


def test_nan_angle_fault(base):
    t_inj = _trigger_rel(base) + 1.0
    res = _faulted("hybrid", {"nan_angle_at_s": t_inj})
    assert FAULT_CODES[res.summary["fault_code"]] == "non_finite_input"
    assert res.summary["fault_t_s"] - res.summary["t_trial_start_s"] == pytest.approx(t_inj, abs=2.5e-3)
    assert res.ticks["theta_meas_rad"].isna().any()
    _same_until(res, base, t_inj - 0.002)
    _check_safe_after(res)


def test_lost_stimulator_fault(base):
    t_inj = _trigger_rel(base) + 0.5  # while stimulating
    res = _faulted("hybrid", {"lost_stim_at_s": t_inj})
    assert FAULT_CODES[res.summary["fault_code"]] == "stimulator_ack_lost"
    # detected after the controller's acknowledgement timeout of 0.1 s (4 pulses at 40 Hz)
    assert res.summary["fault_t_s"] - res.summary["t_trial_start_s"] == pytest.approx(t_inj + 0.1, abs=3e-3)
    _same_until(res, base, t_inj - 0.002)
    _check_safe_after(res)


def test_stuck_load_cell_fault():
    exo = run_session(5, "exo", n_reps=2)
    t_inj = _trigger_rel(exo) + 0.5  # cable tensioned, elbow moving
    res = _faulted("exo", {"stuck_load_cell_at_s": t_inj})
    assert FAULT_CODES[res.summary["fault_code"]] == "load_cell_stuck"
    dt_detect = res.summary["fault_t_s"] - res.summary["t_trial_start_s"] - t_inj
    assert 0.5 - 2e-3 <= dt_detect < 2.0  # needs 0.5 s of constant reading while moving
    _same_until(res, exo, t_inj - 0.002)
    _check_safe_after(res)


def test_slack_cable_fault():
    exo = run_session(5, "exo", n_reps=2)
    t_inj = _trigger_rel(exo) + 0.2
    res = _faulted("exo", {"slack_cable_at_s": t_inj})
    assert FAULT_CODES[res.summary["fault_code"]] == "cable_slack"
    tk = res.ticks
    t = _t_rel(res)
    assert (tk.loc[t > t_inj + 1e-3, "tension_n"] == 0.0).all()  # a detached cable cannot pull
    dt_detect = res.summary["fault_t_s"] - res.summary["t_trial_start_s"] - t_inj
    assert 2.0 - 2e-3 <= dt_detect < 4.0  # slack for 2 s while the exosuit should pull
    _check_safe_after(res)


def test_spasm_during_flexion_keeps_limits(base):
    up = _faulted("hybrid", {"spasm_rep": 1, "spasm_torque_nm": 8.0, "spasm_duration_s": 0.5})
    assert (up.ticks["tau_spasm_n_m"] == 8.0).sum() == 500
    # the biceps spasm flings the arm faster than 6 rad/s: excessive-velocity fault, safe state
    assert FAULT_CODES[up.summary["fault_code"]] in ("excessive_velocity", "angle_out_of_range")
    _check_safe_after(up)
    down = _faulted("hybrid", {"spasm_rep": 1, "spasm_torque_nm": -8.0})
    tk = down.ticks
    assert tk["pw_stim_us"].max() <= PW_MAX_US and tk["motor_torque_n_m"].abs().max() <= MOTOR_PEAK_NM + 1e-9
    assert np.isfinite(tk["theta_rad"]).all()


def test_gain_update_follows_e_eq_2_12():
    res = run_session(0, "hybrid", n_reps=12)
    r = res.reps
    k = r["fatigue_k"].to_numpy()
    g, gn = r["gain_fes"].to_numpy(), r["gain_fes_next"].to_numpy()
    measured = np.isfinite(k) & (k > 0)
    assert np.allclose(gn[measured], np.clip((1 - np.minimum(k[measured], 1)) * g[measured], 0, 1))
    assert np.all(gn <= g + 1e-12)  # GainFES never increases
    # the next repetition uses the updated gain
    assert np.allclose(g[1:], gn[:-1])


def test_core_calibration_fit_matches_scipy():
    rng = np.random.default_rng(0)
    pw = np.arange(20.0, 501.0, 20.0)
    a, b, c = 0.09, 0.018, 0.012
    tau = a / (c + np.exp(-b * pw)) + rng.normal(0, 0.1, pw.size)

    def f(x, a, b, c):
        return a / (c + np.exp(-b * x))

    ref, _ = curve_fit(f, pw, tau, p0=(0.05, 0.02, 0.01), bounds=(0, np.inf), maxfev=20000)
    ours = _core.elbow_fit_fes_curve(list(pw), list(tau))
    assert ours is not None
    assert np.allclose(ours[:3], ref, rtol=1e-4)
    rms = np.sqrt(np.mean((f(pw, *ref) - tau) ** 2))
    assert ours[3] == pytest.approx(rms, rel=1e-6)


def test_bad_spec_is_one_line_error():
    with pytest.raises(ValueError, match=r"^condition: expected 'exo', 'fes' or 'hybrid', got 'walk'$"):
        run_session(0, "walk", n_reps=1)
    with pytest.raises(ValueError, match=r"^subject: expected an integer in \[0, 5\], got 7$"):
        run_session(7, "exo", n_reps=1)
    with pytest.raises(ValueError, match="unknown fault key"):
        run_session(0, "exo", n_reps=1, faults={"fire": 1.0})


def test_cable_only_pulls_and_goes_slack_without_fault():
    # slack episodes are occasional (they need FES to flex the arm faster than the motor reels in,
    # or the arm to drop faster than it pays out): look at a few hybrid sessions
    n_slack = 0
    for subject, n_reps in ((5, 4), (3, 8), (2, 8)):
        res = run_session(subject, "hybrid", n_reps=n_reps)
        tk = res.ticks[res.ticks.segment == 1]
        assert (tk["tension_n"] >= 0.0).all()  # a Bowden cable cannot push
        slack = tk["slack"].to_numpy(bool)
        n_slack += int(slack.sum())
        # no tension and no exosuit torque on slack ticks (design.md 4.1)
        assert (tk.loc[slack, "tension_n"] == 0.0).all() and (tk.loc[slack, "tau_exo_n_m"] == 0.0).all()
        # short slack episodes are normal operation, not a supervisor fault (that needs 2 s)
        if slack.any():
            run = np.diff(np.flatnonzero(np.diff(np.r_[0, slack.astype(int), 0]) != 0))[::2]
            assert res.summary["fault_code"] == 0 or run.max() >= 2000
    assert n_slack > 0


def test_subject_overrides_scale_the_muscle_and_replace_the_draw():
    # fixed E-Table current (no per-subject current tuning): the Ding 2007 force is linear in A
    # (dF/dt = A·CN/(Km+CN) − F/τ), so the rested 500-µs capacity scales exactly with the
    # strength factor applied to A_rest; an override REPLACES the factor drawn from the study
    # seed, so a drawn subject with strength 1 has the nominal subject's capacity.
    def spec(s, nominal=True):
        return session_spec(0, "fes", 0, study_seed=3, nominal_subject=nominal, tune_current=False,
                            subject_overrides={"muscle_strength_scale": s})
    full, half, drawn = run_sessions([spec(1.0), spec(0.5), spec(1.0, nominal=False)], record_ticks=False)
    c = full.summary["capacity_rested_nm"]
    assert c > 0
    assert half.summary["capacity_rested_nm"] == pytest.approx(0.5 * c, rel=1e-9)
    assert drawn.summary["capacity_rested_nm"] == pytest.approx(c, rel=1e-12)
    # without the override the drawn strength factor (log-normal, never exactly 1) shows
    plain = run_session(0, "fes", 0, study_seed=3, tune_current=False, record_ticks=False)
    assert plain.summary["capacity_rested_nm"] != pytest.approx(c, rel=1e-6)


def test_subject_overrides_fatigue_rate_speeds_fatigue():
    # T_fat of the fitness model is divided by the fatigue-rate factor: the same FES session with
    # a 3x faster-fatiguing muscle ends with less capacity left
    specs = [session_spec(0, "fes", 6, nominal_subject=True, subject_overrides={"fatigue_rate_scale": f})
             for f in (1.0, 3.0)]
    slow, fast = run_sessions(specs, record_ticks=False)
    assert slow.summary["capacity_rested_nm"] == pytest.approx(fast.summary["capacity_rested_nm"], rel=1e-12)
    assert fast.summary["capacity_post_nm"] < slow.summary["capacity_post_nm"]


def test_subject_overrides_and_gain_floor_errors_are_one_line():
    cases = [({"subject_overrides": {"muscle_strength_scale": 0.0}},
              r"^subject_overrides\.muscle_strength_scale: expected a finite number > 0, got 0$"),
             ({"subject_overrides": {"fatigue_rate_scale": -1.0}},
              r"^subject_overrides\.fatigue_rate_scale: expected a finite number > 0, got -1$"),
             ({"subject_overrides": {"mass_kg": 1.0}}, r"^subject_overrides\.mass_kg: unknown subject override"),
             ({"subject_overrides": 3}, r"^subject_overrides: expected a dict"),
             ({"gain_fes_min": 1.5}, r"^gain_fes_min: expected a number in \[0, 1\], got 1\.5$"),
             ({"gain_fes_min": float("nan")}, r"^gain_fes_min: expected a number in \[0, 1\], got NaN$")]
    for extra, msg in cases:
        with pytest.raises(ValueError, match=msg):
            run_session(0, "hybrid", 1, record_ticks=False, **extra)


def test_gain_fes_floor_reaches_the_controller():
    # E-Eq 2.12 with the E-Sec 5.1.3 floor: fatigue detected (k > 0) while GainFES <= floor sets
    # the next GainFES to 0, otherwise GainFES(n) = (1 − k)·GainFES(n−1). A fast-fatiguing muscle
    # (fatigue-rate factor 5) gets a measured k > 0 within 12 flexions; with the floor raised above
    # the initial 0.8 that first detection must zero the gain, with the thesis' 0.2 it must not.
    over = {"fatigue_rate_scale": 5.0, "muscle_strength_scale": 1.0}
    specs = [session_spec(0, "hybrid", 12, gain_fes_min=f, subject_overrides=over) for f in (0.2, 0.9)]
    low, high = run_sessions(specs, record_ticks=False)
    for res, floor in ((low, 0.2), (high, 0.9)):
        r = res.reps
        k, g, gn = r["fatigue_k"].to_numpy(), r["gain_fes"].to_numpy(), r["gain_fes_next"].to_numpy()
        det = np.isfinite(k) & (k > 0)
        assert det.any()
        expect = np.where(g <= floor + 1e-12, 0.0, np.clip((1 - np.minimum(k, 1)) * g, 0, 1))
        assert np.allclose(gn[det], expect[det])
        assert np.allclose(gn[~det], g[~det])
    first = int(np.flatnonzero(np.isfinite(low.reps["fatigue_k"]) & (low.reps["fatigue_k"] > 0))[0])
    # identical sessions up to the first gain update (the floor only acts there)
    pd.testing.assert_frame_equal(low.reps.iloc[:first + 1].drop(columns="gain_fes_next"),
                                  high.reps.iloc[:first + 1].drop(columns="gain_fes_next"))
    assert high.reps["gain_fes_next"].iloc[first] == 0.0
    assert low.reps["gain_fes_next"].iloc[first] > 0.0


def test_fitness_layers_reach_the_muscle_and_are_validated():
    # recruitment layers (Ding2007Spec::fitness_layers; the study muscle has 4): with one layer
    # the whole muscle shares one fitness, so the same flexions fatigue it differently
    kw = dict(record_ticks=False, run_calibration=False, post_test=False, fes_curve_abc=[0.107, 0.0168, 0.0148])
    four = run_session(0, "fes", 4, **kw)
    one = run_session(0, "fes", 4, fitness_layers=1, **kw)
    assert four.summary != one.summary
    for extra, msg in [({"fitness_layers": 0}, r"^fitness_layers: expected an integer in \[1, 8\], got 0$"),
                       ({"fitness_layers": 2, "muscle": "biceps"}, r"^fitness_layers: expected 1 unless fatigue_rate_scale = 0"),
                       ({"fatigue_rate_scale": 1.0}, r"^fitness_layers: expected 1 unless fatigue_rate_scale = 0")]:
        with pytest.raises(ValueError, match=msg):
            run_session(0, "fes", 1, record_ticks=False, **extra)
