"""FES-driven muscle force: Ding et al. 2007 pulse-width/frequency model with Ding et al. 2003 fatigue.

The model and its integration loop live in the Rust core (``aanlab_core::elbow::ding2007``); this
module validates user input, converts units at the edge (pulse width in µs, current in mA) and
returns pandas DataFrames.

States: ``cn`` (normalised Ca²⁺-troponin complex), ``force_n`` (N), ``a_n_per_s`` (force scaling
factor A, N/s), ``tau1_s`` (τ1, s), ``km`` (Km). Equations, parameter sources and every "chosen"
value are documented in the Rust module; in short::

    dCN/dt = (1/τc) Σ R_i exp(-(t - t_i)/τc) - CN/τc,  R_i = 1 + (R0 - 1) exp(-(t_i - t_{i-1})/τc),
    R0 = Km + 1.04                                                        (Ding 2003, Eq. 1)
    dF/dt  = A_eff CN/(Km + CN) - F/(τ1 + τ2 CN/(Km + CN))                (Ding 2003, Eq. 2)
    A_eff  = A (1 - exp(-(PW - pd0)/pdt)) λ(I)   (0 for PW <= pd0)        (Ding 2007)
    dA/dt  = -(A - A_rest)/τfat + αA F,  dτ1/dt = -(τ1 - τ1_rest)/τfat + ατ1 F,
    dKm/dt = -(Km - Km_rest)/τfat + αKm F                                 (Ding 2003, Eq. 5, 9, 11)

Example
-------
>>> from aanlab.fes import Ding2007, pulse_train
>>> muscle = Ding2007.biceps()
>>> times, widths = pulse_train(40.0, 1.0, 300.0)
>>> df = muscle.simulate(times, widths, [0.5, 1.0])
>>> list(df.columns)
['t_s', 'force_n', 'a_n_per_s', 'tau1_s', 'km', 'cn']
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from aanlab import _core
from aanlab.arrays import as_1d as _as_1d
from aanlab.arrays import bad_value as _bad
from aanlab.arrays import require_finite as _finite

__all__ = ["Ding2007", "Ding2007Stepper", "pulse_train", "ProtocolFatigue", "fes_only_protocol", "PARAMETER_NAMES", "DEFAULT_MAX_DT_S"]

#: Longest integration sub-step used by :meth:`Ding2007.simulate` unless told otherwise, s.
DEFAULT_MAX_DT_S = 2.5e-4

#: Keyword arguments accepted by :class:`Ding2007` (SI units, names as in the Rust ``Ding2007Spec``).
PARAMETER_NAMES = tuple(_core.Ding2007Params().to_dict().keys())

_MAX_PW_US = 10_000.0  # the core accepts pulse widths in [0, 0.01] s


def _per_pulse(name: str, values: Any, n: int) -> np.ndarray:
    arr = _as_1d(name, values)
    if arr.size == 1 and n != 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise _bad(name, f"length {arr.size}", f"a scalar or length {n} (as pulse_times_s)")
    return arr


class Ding2007:
    """Ding 2007 muscle model with Ding 2003 fatigue (A, τ1, Km).

    Parameters
    ----------
    preset:
        ``"quadriceps"`` (published values, the default) or ``"biceps"`` (derived, see
        :meth:`biceps`).
    **params:
        Overrides in SI units, names from :data:`PARAMETER_NAMES`: ``tau_c_s``, ``a_rest_n_per_s``,
        ``tau1_rest_s``, ``tau2_s``, ``km_rest``, ``r0_km_offset``, ``r0_uses_km_state``, ``pd0_s``,
        ``pdt_s``, ``alpha_a_per_s2``, ``alpha_tau1_per_n``, ``alpha_km_per_s_n``, ``tau_fat_s``,
        ``fatigue_rate_scale``, ``current_ref_amp``, ``current_sat_amp``,
        ``recruit_slope_per_amp``, ``recruit_offset``, and the optional Riener & Veltink 1998
        fitness state: ``fitness_enabled`` (default False), ``fitness_min``, ``fitness_t_fat_s``,
        ``fitness_t_rec_s``, ``fitness_activation_exponent`` and ``fitness_layers`` (an integer
        1-8: recruitment layers, each with its own fitness, of which a pulse fatigues only those
        it recruits; > 1 needs ``fatigue_rate_scale=0``). A bad value raises a one-line
        ``ValueError`` naming the field, e.g. ``tau_c_s: expected > 0 s, got -1``.
    """

    def __init__(self, preset: str = "quadriceps", **params: Any):
        self._core = _core.Ding2007Params(preset, **params)
        self.preset = preset

    @classmethod
    def quadriceps(cls, **params: Any) -> "Ding2007":
        """Published quadriceps parameters (Ding 2007 force model, Ding 2003 fatigue rates)."""
        return cls("quadriceps", **params)

    @classmethod
    def biceps(cls, **params: Any) -> "Ding2007":
        """Biceps brachii set derived from the quadriceps one (all scalings *chosen*, cited):

        - A_rest × 0.157 × 4.827 ≈ 3734 N/s: CSA ratio (biceps 12.7 cm², Klein et al. 2002 /
          quadriceps 80.8 cm², Wu et al. 2021) times a recruitment factor chosen so that the rested
          muscle gives 80 N at 250 µs, 40 Hz (the thesis calibrates the current so that 250 µs
          flexes the elbow to 90°; 80 N ≈ 3.22 N·m gravity torque of the mean subject / 0.04 m);
        - αA × 1.214, ατ1 and αKm × 1.214/0.759: force-normalised fatigue rates (the Ding 2003
          laws are per newton) times the type II fibre ratio 0.607 (biceps, Dahmane et al. 2005)
          / 0.50 (quadriceps, commonly reported value);
        - τc, τ1, τ2, Km, pd0, pdt unchanged;
        - current-amplitude curve of Hmed et al. 2018 with its current axis scaled so that the
          reference amplitude is 20 mA (mean current of the thesis' E-Table 3.1).
        """
        return cls("biceps", **params)

    @property
    def params(self) -> dict[str, Any]:
        """All parameter values (SI) as a dict."""
        return dict(self._core.to_dict())

    def __repr__(self) -> str:
        return f"Ding2007(preset={self.preset!r}, a_rest_n_per_s={self.params['a_rest_n_per_s']:.6g})"

    def pw_factor(self, pw_us: float) -> float:
        """Ding 2007 pulse-width factor ``1 - exp(-(PW - pd0)/pdt)``, 0 at or below pd0."""
        return self._core.pw_factor(float(pw_us) * 1e-6)

    def current_factor(self, current_ma: float) -> float:
        """Amplitude recruitment factor λ(I) (1 at the reference amplitude, 0 below threshold)."""
        return self._core.current_factor(float(current_ma) * 1e-3)

    def stepper(self) -> "Ding2007Stepper":
        """A rested muscle to be stepped pulse by pulse (for controllers choosing each pulse)."""
        return Ding2007Stepper(self)

    def simulate(
        self,
        pulse_times_s: Any,
        pulse_widths_us: Any,
        t_eval_s: Any,
        *,
        current_ma: Any = None,
        max_dt_s: float = DEFAULT_MAX_DT_S,
    ) -> pd.DataFrame:
        """Simulate from rest through a pulse train.

        Parameters
        ----------
        pulse_times_s:
            Pulse times, s, strictly increasing, ≥ 0.
        pulse_widths_us:
            Pulse widths, µs, ≥ 0 (scalar or one per pulse). Widths at or below pd0 (131.4 µs by
            default) produce no force.
        t_eval_s:
            Sample times, s, non-decreasing, ≥ 0. A pulse at exactly a sample time is delivered
            before the sample.
        current_ma:
            Pulse amplitude, mA (scalar or one per pulse); ``None`` = the reference amplitude
            (λ = 1: the published model unchanged).
        max_dt_s:
            Longest integration sub-step, s, in (0, 0.002].

        Returns
        -------
        DataFrame with columns ``t_s``, ``force_n``, ``a_n_per_s``, ``tau1_s``, ``km``, ``cn``
        (plus ``fitness`` when ``fitness_enabled``: with ``fitness_layers`` > 1 the mean over the
        layers, i.e. the fitness of the whole recruitable pool).
        """
        times = _as_1d("pulse_times_s", pulse_times_s)
        _finite("pulse_times_s", times)
        if times.size and times[0] < 0:
            raise _bad("pulse_times_s[0]", times[0], ">= 0 s")
        steps = np.flatnonzero(np.diff(times) <= 0)
        if steps.size:
            i = steps[0] + 1
            raise _bad(f"pulse_times_s[{i}]", times[i], f"strictly increasing (> {times[i - 1]} s)")
        widths = _per_pulse("pulse_widths_us", pulse_widths_us, times.size)
        _finite("pulse_widths_us", widths)
        out_of_range = np.flatnonzero((widths < 0) | (widths > _MAX_PW_US))
        if out_of_range.size:
            i = out_of_range[0]
            raise _bad(f"pulse_widths_us[{i}]", widths[i], f"in [0, {_MAX_PW_US:g}] µs")
        if current_ma is None:
            currents_amp = np.full(times.size, self.params["current_ref_amp"])
        else:
            currents = _per_pulse("current_ma", current_ma, times.size)
            _finite("current_ma", currents)
            neg = np.flatnonzero(currents < 0)
            if neg.size:
                raise _bad(f"current_ma[{neg[0]}]", currents[neg[0]], ">= 0 mA")
            currents_amp = currents * 1e-3
        t_eval = _as_1d("t_eval_s", t_eval_s)
        _finite("t_eval_s", t_eval)
        if t_eval.size and t_eval[0] < 0:
            raise _bad("t_eval_s[0]", t_eval[0], ">= 0 s")
        back = np.flatnonzero(np.diff(t_eval) < 0)
        if back.size:
            i = back[0] + 1
            raise _bad(f"t_eval_s[{i}]", t_eval[i], f"non-decreasing (>= {t_eval[i - 1]} s)")
        if not (np.isfinite(max_dt_s) and 0 < max_dt_s <= 2e-3):
            raise _bad("max_dt_s", max_dt_s, "in (0, 0.002] s")
        cn, force, a, tau1, km, fitness = self._core.simulate(
            times, np.ascontiguousarray(widths * 1e-6), np.ascontiguousarray(currents_amp), t_eval, float(max_dt_s)
        )
        df = pd.DataFrame({"t_s": t_eval, "force_n": force, "a_n_per_s": a, "tau1_s": tau1, "km": km, "cn": cn})
        if self.params["fitness_enabled"]:
            df["fitness"] = fitness
        return df


class Ding2007Stepper:
    """A muscle with state, stepped pulse by pulse; the integration runs in the Rust core.

    >>> m = Ding2007.biceps().stepper()
    >>> m.pulse(300.0); m.advance(0.025)
    >>> round(m.state["t_s"], 3)
    0.025
    """

    def __init__(self, model: Ding2007, max_dt_s: float = DEFAULT_MAX_DT_S):
        self._core = _core.Ding2007Stepper(model._core)
        self._ref_amp = model.params["current_ref_amp"]
        if not (np.isfinite(max_dt_s) and 0 < max_dt_s <= 2e-3):
            raise _bad("max_dt_s", max_dt_s, "in (0, 0.002] s")
        self.max_dt_s = float(max_dt_s)

    def pulse(self, pw_us: float, current_ma: float | None = None) -> None:
        """Deliver one pulse now: width in µs (>= 0), amplitude in mA (``None`` = reference)."""
        pw_us = float(pw_us)
        if not (np.isfinite(pw_us) and 0 <= pw_us <= _MAX_PW_US):
            raise _bad("pw_us", pw_us, f"in [0, {_MAX_PW_US:g}] µs")
        amp = self._ref_amp if current_ma is None else float(current_ma) * 1e-3
        if not (np.isfinite(amp) and amp >= 0):
            raise _bad("current_ma", current_ma, ">= 0 mA")
        self._core.pulse(pw_us * 1e-6, amp)

    def advance(self, duration_s: float) -> None:
        """Advance by ``duration_s`` (>= 0) without pulses."""
        duration_s = float(duration_s)
        if not (np.isfinite(duration_s) and duration_s >= 0):
            raise _bad("duration_s", duration_s, ">= 0 s")
        self._core.advance(duration_s, self.max_dt_s)

    @property
    def state(self) -> dict[str, float]:
        """``t_s``, ``cn``, ``force_n``, ``a_n_per_s``, ``tau1_s``, ``km`` (+ internal ``pulse_sum``,
        ``drive``, ``since_pulse_s``)."""
        return dict(self._core.state())


def pulse_train(
    frequency_hz: float = 40.0,
    duration_s: float = 1.0,
    pw_us: Any = 500.0,
    start_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Regular pulse train: times ``start_s + k / frequency_hz`` in ``[start_s, start_s + duration_s)``.

    The thesis stimulates at 40 Hz (E-Sec 3.1), the default. ``pw_us`` is a scalar or one width per
    pulse (µs, ≥ 0). Returns ``(pulse_times_s, pulse_widths_us)``.
    """
    if not (np.isfinite(frequency_hz) and 0 < frequency_hz <= 1000):
        raise _bad("frequency_hz", frequency_hz, "in (0, 1000] Hz")
    if not (np.isfinite(duration_s) and duration_s >= 0):
        raise _bad("duration_s", duration_s, ">= 0 s")
    if not (np.isfinite(start_s) and start_s >= 0):
        raise _bad("start_s", start_s, ">= 0 s")
    n = int(np.ceil(duration_s * frequency_hz - 1e-9))
    times = start_s + np.arange(n) / frequency_hz
    widths = _per_pulse("pw_us", pw_us, n)
    _finite("pw_us", widths)
    neg = np.flatnonzero(widths < 0)
    if neg.size:
        raise _bad(f"pw_us[{neg[0]}]", widths[neg[0]], ">= 0 µs")
    return times, widths


@dataclass(frozen=True)
class ProtocolFatigue:
    """Result of :func:`fes_only_protocol`.

    Attributes
    ----------
    force_pre_n, force_post_n:
        Peak force of the 500-µs test train before (rested) and right after the protocol, N.
    fatigue_pct:
        ``100 (1 - force_post_n / force_pre_n)`` (E-Eq 3.2 with force in place of torque: the
        moment arm is the same before and after).
    saturated_pulses:
        Pulses of the protocol that needed the 500-µs ceiling (force demand not met).
    reps:
        One row per repetition: ``rep``, ``angle_deg``, state at the end of the repetition
        (``a_n_per_s``, ``tau1_s``, ``km``, ``fitness``), ``max_pw_us`` and ``rms_force_error_n``.
    """

    force_pre_n: float
    force_post_n: float
    fatigue_pct: float
    saturated_pulses: int
    reps: pd.DataFrame


def _test_peak(st: Ding2007Stepper, pw_us: float, duration_s: float, frequency_hz: float) -> float:
    peak, dt = 0.0, 1.0 / frequency_hz
    for _ in range(int(round(duration_s * frequency_hz))):
        st.pulse(pw_us)
        for _ in range(5):
            st.advance(dt / 5)
            peak = max(peak, st.state["force_n"])
    return peak


def fes_only_protocol(
    model: Ding2007,
    *,
    reps: int = 30,
    seed: int = 0,
    rep_period_s: float = 13.14,
    flexion_s: float = 3.0,
    hold_s: float = 1.0,
    extension_s: float = 2.0,
    force_at_90_n: float = 80.0,
    theta_rest_deg: float = 0.0,
    frequency_hz: float = 40.0,
    test_pw_us: float = 500.0,
    test_duration_s: float = 2.0,
) -> ProtocolFatigue:
    """Fatigue of the muscle over the thesis' FES-only protocol (a standalone estimate, not the study).

    Assumptions (from the thesis where it gives them, else *chosen*):

    - 30 flexions, 15 × 60° and 15 × 90° in a seeded random order (E-Sec 3.1);
    - one repetition every ``rep_period_s`` = 13.14 s: the mean trial lasted 6.57 min for 30
      repetitions (E-Sec 5);
    - stimulation per repetition: a 3-s minimum-jerk flexion from ``theta_rest_deg`` (E-Eq 2.13),
      ``hold_s`` = 1 s at the target (the 1-s wait before Compensation, E-Sec 2.2.4; FES-alone
      fatigue onset was at repetition 5.5, so most repetitions reach it), then a linear ramp-down
      over ``extension_s`` = 2 s (Extension; duration *chosen*); the rest of the period is Break
      (≥ 3 s without stimulation are needed for the EMG anyway). Duty cycle ≈ 6/13.14 = 46 %;
    - stimulation at 40 Hz, reference current; each pulse width chosen so that the muscle force
      follows ``force_at_90_n · sin θ(t)`` (gravity torque of the forearm / constant moment arm,
      inertia neglected: < 0.1 N·m for a 3-s min-jerk movement), i.e. an ideal version of the
      thesis' open-loop charge module plus Compensation, clamped to [0, 500] µs;
    - fatigue index from the peak force of a ``test_duration_s`` = 2 s, 500-µs, 40-Hz train on the
      rested muscle (pre; the thesis uses the calibration, E-Sec 3.2.2) and right after the last
      repetition (post).
    """
    if reps < 1:
        raise _bad("reps", reps, ">= 1")
    rng = np.random.default_rng(seed)
    angles = np.array([60.0] * 15 + [90.0] * 15)
    rng.shuffle(angles)
    angles = np.resize(angles, reps)
    p = model.params
    pd0_us, pdt_us = p["pd0_s"] * 1e6, p["pdt_s"] * 1e6
    dt = 1.0 / frequency_hz
    force_pre = _test_peak(model.stepper(), test_pw_us, test_duration_s, frequency_hz)
    st = model.stepper()
    integral, saturated, rows = 0.0, 0, []
    cn_mean = 0.3  # mean CN of a 40-Hz train (feed-forward only; the integral term corrects it)
    for rep, angle in enumerate(angles):
        t0 = st.state["t_s"]
        n = int(round((flexion_s + hold_s + extension_s) / dt))
        max_pw, sq_err, n_err = 0.0, 0.0, 0
        for k in range(n):
            t = k * dt
            if t < flexion_s:
                u = t / flexion_s
                theta = theta_rest_deg + (angle - theta_rest_deg) * (10 * u**3 - 15 * u**4 + 6 * u**5)
                target = force_at_90_n * np.sin(np.radians(theta))
            elif t < flexion_s + hold_s:
                target = force_at_90_n * np.sin(np.radians(angle))
            else:
                target = force_at_90_n * np.sin(np.radians(angle)) * (1 - (t - flexion_s - hold_s) / extension_s)
            s = st.state
            x = cn_mean / (s["km"] + cn_mean)
            capacity = max(s["a_n_per_s"], 0.0) * s["fitness"] * x * (s["tau1_s"] + p["tau2_s"] * x)
            g = (target + integral) / capacity if capacity > 0 else 1.0
            pw = 0.0 if target <= 0 or g <= 0 else (500.0 if g >= 1 else pd0_us - pdt_us * np.log1p(-g))
            pw = float(np.clip(pw, 0.0, 500.0))
            saturated += pw >= 500.0
            max_pw = max(max_pw, pw)
            st.pulse(pw)
            st.advance(dt)
            err = target - st.state["force_n"]
            if target > 0:
                integral = float(np.clip(integral + 0.3 * err, -0.5 * force_at_90_n, force_at_90_n))
                sq_err += err * err
                n_err += 1
        st.advance(max(t0 + rep_period_s - st.state["t_s"], 0.0))
        s = st.state
        rows.append({"rep": rep + 1, "angle_deg": angle, "a_n_per_s": s["a_n_per_s"], "tau1_s": s["tau1_s"],
                     "km": s["km"], "fitness": s["fitness"], "max_pw_us": max_pw,
                     "rms_force_error_n": float(np.sqrt(sq_err / max(n_err, 1)))})
    force_post = _test_peak(st, test_pw_us, test_duration_s, frequency_hz)
    return ProtocolFatigue(force_pre, force_post, 100.0 * (1.0 - force_post / force_pre), int(saturated),
                           pd.DataFrame(rows))
