"""Outcome measures of the elbow study (E-Sec 3.2), on NumPy arrays and session tables.

Definitions follow the thesis; where it is silent the choice is stated here.

Assistance (E-Sec 3.2.1, E-Eq 3.1)
    ``RMSE = sqrt(mean((y_ref - y_m)^2))`` and ``R^2 = corrcoef(y_ref, y_m)^2`` over *all*
    minimum-jerk trajectories of one subject (samples concatenated), per condition and per target
    angle (E-Table 4.1 reports them per angle). ``y`` is the elbow angle (reported in degrees) or
    the elbow torque (N·m). The reference torque is the Dynamic Arm Module output τ_ref^tot(θ_ref)
    (E-Eq 2.2); the "actual" torque is the same module evaluated on the actual kinematics,
    ``I θ̈_act + m g l_c sin θ_act`` — the thesis measured torque that way (IMU kinematics, no torque
    sensor). The trajectory window is the 3-s minimum-jerk segment (E-Eq 2.13) of each flexion.

Fatigue (E-Sec 3.2.2, E-Eq 3.2)
    ``Fatigue = 1 - τ_post^FES / τ_pre^FES`` in %, both torques elicited at PW = 500 µs with the
    subject's current, τ_pre from the calibration before the condition and τ_post right after it.
    Onset: the first repetition (1-based) in which the state machine entered *Compensation*;
    ``NaN`` when it never did (see :func:`fatigue_onset`).

Motor work (E-Sec 3.2.3, E-Eq 3.3)
    ``P_m = τ_m ω_m / m`` integrated over the trajectory windows. The thesis integrates "the motor
    mechanical power" without saying how negative power (the motor braking the arm) counts. We use
    the integral of ``|P_m|`` (``mode="abs"``, default): a motor spends energy both when driving and
    when braking, and a signed integral of a lift-and-hold would cancel the lowering against the
    lifting. ``mode="positive"`` (only driving power) and ``mode="signed"`` are available.

Intention (E-Sec 3.2.4)
    Confusion matrix: rows = requested (pre-set) angle, columns = triggered angle; accuracy = trace
    over total, per-row rates = diagonal over row sum.
"""
from __future__ import annotations

from typing import Iterable, Optional, Sequence

import numpy as np
import pandas as pd

__all__ = ["per_subject_reduction_pct", "rmse", "r_squared", "assistance_indexes", "assistance_from_reps", "fatigue_index_pct", "fatigue_onset",
           "motor_work_per_kg", "confusion_matrix", "intention_rates", "ANGLES_DEG"]

#: The two target angles of the protocol (E-Sec 3.1), degrees.
ANGLES_DEG = (60, 90)


def _pair(y_ref: Iterable[float], y_m: Iterable[float]) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(y_ref, dtype=float).ravel()
    b = np.asarray(y_m, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"y_m: expected the same length as y_ref ({a.size}), got {b.size}")
    return a, b


def rmse(y_ref: Iterable[float], y_m: Iterable[float]) -> float:
    """Root mean square error (E-Eq 3.1); NaN for empty input."""
    a, b = _pair(y_ref, y_m)
    if a.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def r_squared(y_ref: Iterable[float], y_m: Iterable[float]) -> float:
    """Coefficient of determination as the thesis defines it: ``corrcoef(y_ref, y_m)^2`` (E-Sec 3.2.1).

    NaN when either signal is constant or there are fewer than two samples.
    """
    a, b = _pair(y_ref, y_m)
    if a.size < 2:
        return float("nan")
    da, db = a - a.mean(), b - b.mean()
    den = np.sqrt(np.sum(da * da) * np.sum(db * db))
    if den == 0.0:
        return float("nan")
    return float((np.sum(da * db) / den) ** 2)


def assistance_indexes(ticks: pd.DataFrame, reps: pd.DataFrame, window: str = "in_trajectory") -> pd.DataFrame:
    """RMSE and R² of angle and torque per target angle for one subject and condition.

    ``ticks`` needs ``rep``, ``theta_rad``, ``theta_ref_rad``, ``tau_ref_tot_n_m``, ``tau_act_n_m`` and
    the boolean ``window`` column; ``reps`` needs ``rep`` and ``requested_deg``. Returns one row per
    angle with ``angle_deg, rmse_angle_deg, r2_angle, rmse_torque_nm, r2_torque, n_samples``.
    """
    mask = ticks[window].to_numpy(dtype=bool)
    sel = ticks.loc[mask, ["rep", "theta_rad", "theta_ref_rad", "tau_ref_tot_n_m", "tau_act_n_m"]]
    angle_of_rep = reps.set_index("rep")["requested_deg"]
    sel = sel.assign(angle_deg=sel["rep"].map(angle_of_rep))
    rows = []
    for angle in sorted(reps["requested_deg"].unique()):
        g = sel[sel["angle_deg"] == angle]
        rows.append({
            "angle_deg": int(angle),
            "rmse_angle_deg": float(np.degrees(rmse(g["theta_ref_rad"], g["theta_rad"]))),
            "r2_angle": r_squared(g["theta_ref_rad"], g["theta_rad"]),
            "rmse_torque_nm": rmse(g["tau_ref_tot_n_m"], g["tau_act_n_m"]),
            "r2_torque": r_squared(g["tau_ref_tot_n_m"], g["tau_act_n_m"]),
            "n_samples": int(len(g)),
        })
    return pd.DataFrame(rows, columns=["angle_deg", "rmse_angle_deg", "r2_angle", "rmse_torque_nm", "r2_torque",
                                       "n_samples"])


def fatigue_index_pct(tau_pre_n_m: float, tau_post_n_m: float) -> float:
    """E-Eq 3.2 in percent: ``100 (1 - τ_post/τ_pre)``; NaN unless τ_pre > 0."""
    if not (np.isfinite(tau_pre_n_m) and tau_pre_n_m > 0.0 and np.isfinite(tau_post_n_m)):
        return float("nan")
    return float(100.0 * (1.0 - tau_post_n_m / tau_pre_n_m))


def fatigue_onset(compensation_entered: Sequence[bool], reps: Sequence[int] | None = None) -> float:
    """First repetition (1-based, or the matching entry of ``reps``) whose flexion needed a PW
    increase, i.e. entered *Compensation* (E-Sec 3.2.2). NaN when none did.

    The thesis does not say how subjects without any compensation were counted; we return NaN and
    let the statistics state how they treat it (:func:`aanlab.elbow.stats.censored_onsets`).
    """
    flags = np.asarray(compensation_entered, dtype=bool)
    idx = np.flatnonzero(flags)
    if idx.size == 0:
        return float("nan")
    if reps is None:
        return float(idx[0] + 1)
    return float(np.asarray(reps)[idx[0]])


def motor_work_per_kg(t_s: Iterable[float], motor_torque_n_m: Iterable[float], motor_speed_rad_s: Iterable[float],
                      body_mass_kg: float, mask: Iterable[bool] | None = None, mode: str = "abs") -> float:
    """∫ P_m dt with ``P_m = τ_m ω_m / m`` (E-Eq 3.3), J/kg, by the rectangle rule on the tick grid.

    ``mask`` selects the integration window (ticks outside contribute nothing). ``mode``: ``"abs"``
    integrates ``|P_m|`` (default), ``"positive"`` only ``max(P_m, 0)``, ``"signed"`` the net work.
    The tick length is taken from the median spacing of ``t_s``.
    """
    t = np.asarray(t_s, dtype=float)
    tau = np.asarray(motor_torque_n_m, dtype=float)
    w = np.asarray(motor_speed_rad_s, dtype=float)
    if not (body_mass_kg > 0):
        raise ValueError(f"body_mass_kg: expected > 0 kg, got {body_mass_kg}")
    if t.size < 2:
        return 0.0
    dt = float(np.median(np.diff(t)))
    p = tau * w / body_mass_kg
    if mode == "abs":
        p = np.abs(p)
    elif mode == "positive":
        p = np.maximum(p, 0.0)
    elif mode != "signed":
        raise ValueError(f"mode: expected one of 'abs', 'positive', 'signed', got {mode!r}")
    if mask is not None:
        p = np.where(np.asarray(mask, dtype=bool), p, 0.0)
    p = np.where(np.isfinite(p), p, 0.0)
    return float(np.sum(p) * dt)


def confusion_matrix(requested_deg: Iterable[float], triggered_deg: Iterable[float],
                     labels: Sequence[int] = ANGLES_DEG) -> pd.DataFrame:
    """Counts with rows = requested angle, columns = triggered angle (E-Fig 4.4). Repetitions whose
    trigger is not one of ``labels`` (e.g. NaN: never triggered) are not counted."""
    req = np.asarray(requested_deg, dtype=float)
    trg = np.asarray(triggered_deg, dtype=float)
    m = np.zeros((len(labels), len(labels)), dtype=int)
    for i, a in enumerate(labels):
        for j, b in enumerate(labels):
            m[i, j] = int(np.sum((req == a) & (trg == b)))
    return pd.DataFrame(m, index=pd.Index(list(labels), name="requested_deg"),
                        columns=pd.Index(list(labels), name="triggered_deg"))


def intention_rates(cm: pd.DataFrame) -> dict[str, float]:
    """Accuracy (trace / total) and the correct rate per requested angle, as fractions."""
    m = cm.to_numpy(dtype=float)
    total = m.sum()
    out = {"accuracy": float(np.trace(m) / total) if total else float("nan")}
    for i, label in enumerate(cm.index):
        row = m[i].sum()
        out[f"correct_{label}"] = float(m[i, i] / row) if row else float("nan")
    return out


def _from_sums(n: float, sx: float, sy: float, sxx: float, syy: float, sxy: float) -> tuple[float, float]:
    """(RMSE, R²) of y against x from the five running sums."""
    if n <= 0:
        return float("nan"), float("nan")
    mse = (sxx - 2.0 * sxy + syy) / n
    rmse_ = float(np.sqrt(max(mse, 0.0)))
    vx = sxx - sx * sx / n
    vy = syy - sy * sy / n
    cxy = sxy - sx * sy / n
    r2 = float(cxy * cxy / (vx * vy)) if vx > 0 and vy > 0 else float("nan")
    return rmse_, r2


def assistance_from_reps(reps: pd.DataFrame) -> pd.DataFrame:
    """E-Sec 3.2.1 indexes per target angle from the per-repetition sums the core records
    (``traj_n``, ``angle_sx`` … ``torque_sxy``): the same numbers as :func:`assistance_indexes` on
    the concatenated trajectory samples, without keeping the ticks."""
    rows = []
    for angle in sorted(reps["requested_deg"].unique()):
        g = reps[reps["requested_deg"] == angle]
        n = float(g["traj_n"].sum())
        ra, r2a = _from_sums(n, *(float(g[f"angle_{k}"].sum()) for k in ("sx", "sy", "sxx", "syy", "sxy")))
        rt, r2t = _from_sums(n, *(float(g[f"torque_{k}"].sum()) for k in ("sx", "sy", "sxx", "syy", "sxy")))
        rows.append({"angle_deg": int(angle), "rmse_angle_deg": float(np.degrees(ra)), "r2_angle": r2a,
                     "rmse_torque_nm": rt, "r2_torque": r2t, "n_samples": int(n)})
    return pd.DataFrame(rows, columns=["angle_deg", "rmse_angle_deg", "r2_angle", "rmse_torque_nm", "r2_torque",
                                       "n_samples"])


def per_subject_reduction_pct(table: pd.DataFrame, column: str, reduced: str, baseline: str) -> pd.Series:
    """Per subject 100·(1 − x_reduced / x_baseline) of ``column`` between two conditions of a
    study table (``subject``, ``condition``, ``column``); subjects missing either are dropped."""
    a = table[table.condition == reduced].set_index("subject")[column]
    b = table[table.condition == baseline].set_index("subject")[column]
    j = pd.concat({"a": a, "b": b}, axis=1).dropna()
    return 100.0 * (1.0 - j["a"] / j["b"])


def per_subject_fatigue_reduction_pct(fatigue: pd.DataFrame) -> Optional[pd.Series]:
    """Per-subject fatigue reduction Hybrid vs FES (E-Sec 4.2) of a ``fatigue.csv`` table, or None
    when some subject's FES-only fatigue is not positive (the ratio then means nothing)."""
    if not (fatigue.loc[fatigue.condition == "fes", "fatigue_pct"] > 0).all():
        return None
    return per_subject_reduction_pct(fatigue, "fatigue_pct", "hybrid", "fes")
