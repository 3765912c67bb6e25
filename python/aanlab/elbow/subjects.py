"""The six virtual subjects of the elbow study (E-Table 3.1) and their behaviour.

- :func:`table` — E-Table 3.1 (sex, age, body mass, height, stimulation current), copied exactly.
- :func:`cohort` — one row per subject with the drawn inter-subject scale factors
  (``muscle_strength_scale`` and ``fatigue_rate_scale`` for the FES muscle model,
  ``emg_amplitude_uv``, ``emg_baseline_uv``), deterministic in ``seed``
  (``Rng::new(seed).split(index)`` in the core).
- :class:`Subject` — one subject: its arm (:class:`~aanlab.elbow.plant.Arm`), its EMG
  (:class:`~aanlab.elbow.plant.Emg`) and a simulation of relaxed tone and isometric contraction
  attempts for the 60° / 90° thresholds (E-Eq 2.1) with human imprecision.

The behaviour model and every *chosen* value are documented in ``aanlab_core::elbow::subject``:
an attempt aims at an EMG ratio r* (1.70 for 60°, 2.40 for 90°) and reaches r = r* e^{0.24 z};
with the thresholds 1.2 / 1.7 and the downward-trend trigger of E-Eq 2.1 on the processed EMG
values this gives about the 64 % / 72 % per-level accuracy of E-Sec 4.4.

Note: E-Sec 3.1 states body weight 83 ± 21.16 kg; the sample SD of the table's masses is 21.44 kg.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import pandas as pd

from aanlab import _core
from aanlab.elbow.plant import Arm, Emg

__all__ = ["table", "cohort", "Subject", "N_SUBJECTS", "THRESHOLD_RATIOS"]

#: Number of subjects in E-Table 3.1.
N_SUBJECTS = 6

#: E-Eq 2.1 threshold ratios (Thr / EMG_mean) for 60° and 90°.
THRESHOLD_RATIOS = {60: 1.2, 90: 1.7}


def _bad(field: str, value: Any, allowed: str) -> ValueError:
    return ValueError(f"{field}: expected {allowed}, got {value}")


def _index(index: Any) -> int:
    if not (isinstance(index, (int, np.integer)) and 0 <= int(index) < N_SUBJECTS):
        raise _bad("subject.index", index, f"an integer in [0, {N_SUBJECTS - 1}]")
    return int(index)


def _seed(seed: Any, field: str = "seed") -> int:
    if not (isinstance(seed, (int, np.integer)) and 0 <= int(seed) < 2**64):
        raise _bad(field, seed, "an integer in [0, 2^64)")
    return int(seed)


def table() -> pd.DataFrame:
    """E-Table 3.1: ``id, sex, age_years, body_mass_kg, height_m, current_ma`` (6 rows)."""
    return pd.DataFrame(_core.elbow_subject_table())


class Subject:
    """One subject of E-Table 3.1 (``index`` 0–5).

    Parameters
    ----------
    index:
        Row of E-Table 3.1 (0 = "Subject 1").
    seed:
        Draw the inter-subject scale factors from this seed (``None``: all factors 1).
    **overrides:
        Log-normal spreads ``strength_log_sd, fatigue_rate_log_sd, emg_amplitude_log_sd,
        emg_baseline_log_sd`` and any model field (``tone_activation``, ``target_ratio_60``,
        ``ratio_log_sd``, ``attempt_rise_s``, ``emg_amplitude_uv``, …).
    """

    def __init__(self, index: int, seed: int | None = None, **overrides: Any):
        self.index = _index(index)
        self._core = _core.ElbowSubjectParams(self.index, None if seed is None else _seed(seed), **overrides)

    @property
    def params(self) -> dict[str, Any]:
        """Table row, model fields and derived ``resting_emg_uv``."""
        return self._core.to_dict()

    def __repr__(self) -> str:
        p = self.params
        return (f"Subject({p['id']}, {p['sex']}, {p['body_mass_kg']} kg, {p['height_m']} m, "
                f"{p['current_ma']} mA, strength x{p['muscle_strength_scale']:.2f})")

    @property
    def arm(self) -> Arm:
        """Forearm + hand of this subject (Winter 2009 Table 4.1)."""
        return Arm(self._core.arm())

    @property
    def emg(self) -> Emg:
        """This subject's biceps EMG model."""
        e = Emg.__new__(Emg)
        e._core = self._core.emg()
        return e

    def simulate(self, duration_s: float, dt_s: float = 1e-3, attempts: Sequence[tuple[float, int]] = (),
                 seed: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
        """Relaxed tone plus contraction attempts.

        ``attempts`` is a sequence of ``(start_s, level_deg)`` with level 60 or 90. Returns
        ``(samples, attempts)``: samples has ``t_s, activation, voluntary_torque_nm, attempting``;
        attempts has ``start_s, level_deg, ratio`` (the EMG ratio r reached on average).
        """
        dt = float(dt_s)
        if not (np.isfinite(dt) and 0 < dt <= 0.1):
            raise _bad("dt_s", dt_s, "a number in (0, 0.1] s")
        dur = float(duration_s)
        if not (np.isfinite(dur) and 0 < dur <= 1e5):
            raise _bad("duration_s", duration_s, "a number in (0, 1e5] s")
        n = int(round(dur / dt))
        att = sorted((float(t), int(l)) for t, l in attempts)
        for i, (t, l) in enumerate(att):
            if not (0 <= t < dur):
                raise _bad(f"attempts[{i}].start_s", t, f"in [0, {dur}) s")
            if l not in (60, 90):
                raise _bad(f"attempts[{i}].level_deg", l, "60 or 90")
        steps = [int(round(t / dt)) for t, _ in att]
        act, tau, on, ratios = self._core.simulate(n, dt, steps, [l for _, l in att], _seed(seed))
        samples = pd.DataFrame({"t_s": np.arange(n) * dt, "activation": act, "voluntary_torque_nm": tau,
                                "attempting": on})
        attempts_df = pd.DataFrame({"start_s": [t for t, _ in att], "level_deg": [l for _, l in att],
                                    "ratio": ratios})
        return samples, attempts_df


def cohort(seed: int = 0, **overrides: Any) -> pd.DataFrame:
    """All six subjects with drawn scale factors: E-Table 3.1 columns plus
    ``muscle_strength_scale, fatigue_rate_scale, emg_amplitude_uv, emg_baseline_uv, resting_emg_uv``
    and the other model fields. Deterministic in ``seed``."""
    s = _seed(seed)
    rows = [Subject(i, s, **overrides).params for i in range(N_SUBJECTS)]
    return pd.DataFrame(rows)
