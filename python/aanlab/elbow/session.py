"""Elbow sessions: one subject, one condition, the thesis protocol, simulated in the Rust core.

A session (``aanlab_core::elbow::session``) runs the calibration sweep (E-Sec 2.2.5, fit of
E-Eq 2.6), ``n_reps`` flexions (15 × 60°, 15 × 90° in a per-subject seeded order, E-Sec 3.1) and
the post-trial 500-µs test (E-Eq 3.2) at 1 kHz, with the plant (arm, Ding 2007 biceps, exosuit,
EMG), the subject and the device controller (state machine, E-Eq 2.1-2.14) in the loop.

>>> from aanlab.elbow.session import run_session
>>> res = run_session(subject=5, condition="hybrid", n_reps=2)      # doctest: +SKIP
>>> res.reps[["rep", "requested_deg", "triggered_deg", "gain_fes"]]  # doctest: +SKIP

Many sessions run in parallel over all cores with :func:`run_sessions` (the GIL is released).
:func:`bench_elbow` times our loop against MuJoCo stepping MyoSuite's ``myoelbow_1dof6muscles``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd

from aanlab import _core

__all__ = ["CONDITIONS", "PHASES", "EVENT_KINDS", "FAULT_CODES", "SEGMENTS", "ElbowSessionResult", "session_spec",
           "run_sessions", "run_session", "bench_elbow", "bench_elbow_study", "format_bench_line", "plot_phases", "myoelbow_xml_path"]

#: Conditions of E-Sec 3.1.
CONDITIONS = ("exo", "fes", "hybrid")
#: Phase codes of the state machine (E-Fig 2.9) plus the latched fault state.
PHASES = {0: "break", 1: "flexion", 2: "compensation", 3: "extension", 4: "fault"}
#: Segment codes of a session.
SEGMENTS = {0: "calibration", 1: "trial", 2: "post_test"}
#: Event kinds (``aanlab_core::elbow::session::ElbowEventCode``) and the meaning of a, b, c.
EVENT_KINDS = {1: "phase", 2: "intention", 3: "fatigue", 4: "fatigue_not_measured", 5: "gain_update",
               6: "pw_offset", 7: "pw_saturated", 8: "target_not_reached", 9: "extension_timeout", 10: "fault",
               11: "calibration_done", 12: "post_test", 13: "attempt", 14: "injected"}
#: Supervisor fault codes (``aanlab_core::elbow::controller::FaultCode``).
FAULT_CODES = {0: "none", 1: "non_finite_input", 2: "angle_out_of_range", 3: "excessive_velocity",
               4: "load_cell_overload", 5: "load_cell_stuck", 6: "stimulator_ack_lost", 7: "cable_slack"}
#: Injected fault kinds (event ``injected``, value a).
INJECTED = {1: "nan_angle", 2: "stuck_load_cell", 3: "lost_stimulator", 4: "slack_cable", 5: "spasm"}


@dataclass
class ElbowSessionResult:
    """Recording of one session.

    Attributes
    ----------
    ticks:
        One row per control tick (SI; ``pw_*_us`` in µs), empty when not recorded.
    reps:
        One row per repetition (``rep`` 1-based, ``requested_deg``, ``triggered_deg``, ``gain_fes``,
        ``pw_offset_us``, ``compensation``, ``motor_work_j`` ...).
    events:
        State-machine transitions and other events (``kind``, ``from_phase``/``to_phase`` for
        transitions, values ``a``, ``b``, ``c``).
    calibration:
        The calibration levels (``pw_us``, ``torque_max_nm``, ``torque_steady_nm``, ...).
    summary:
        Scalars: ``end``, ``curve_abc``, ``tau_pre_nm``, ``tau_post_nm``, ``n_faults``, ...
    spec:
        The session spec it ran with.
    """

    ticks: pd.DataFrame
    reps: pd.DataFrame
    events: pd.DataFrame
    calibration: pd.DataFrame
    summary: dict[str, Any]
    spec: dict[str, Any] = field(default_factory=dict)

    @property
    def subject(self) -> int:
        return int(self.spec.get("subject", -1))

    @property
    def condition(self) -> str:
        return str(self.spec.get("condition", ""))

    def recording(self):
        """The session as an :class:`aanlab.recording.Recording` (ticks + reps/events/calibration tables)."""
        from aanlab.recording import Recording

        return Recording(ticks=self.ticks, cycles={"reps": self.reps, "events": self.events,
                                                   "calibration": self.calibration})

    def plot_phases(self, path: str | Path | None = None):
        """Plot angle, torques, PW and the state-machine phases over the trial (returns the figure)."""
        return plot_phases(self, path)


def session_spec(subject: int, condition: str, n_reps: int = 30, study_seed: int = 0, **overrides: Any) -> dict[str, Any]:
    """Spec dict of one session (keys of ``aanlab_core``'s session binding); see :func:`run_sessions`."""
    spec = {"subject": int(subject), "condition": str(condition), "n_reps": int(n_reps), "study_seed": int(study_seed)}
    spec.update({k: v for k, v in overrides.items() if v is not None})
    return spec


def _frame(cols: Mapping[str, np.ndarray]) -> pd.DataFrame:
    return pd.DataFrame({k: np.asarray(v) for k, v in cols.items()})


def _events(cols: Mapping[str, np.ndarray]) -> pd.DataFrame:
    ev = _frame(cols)
    if ev.empty:
        return pd.DataFrame(columns=["t_s", "segment", "rep", "kind", "from_phase", "to_phase", "a", "b", "c"])
    ev["kind"] = ev.pop("code").map(EVENT_KINDS)
    is_phase = ev["kind"] == "phase"
    ev["from_phase"] = np.where(is_phase, ev["a"].round().map(PHASES), None)
    ev["to_phase"] = np.where(is_phase, ev["b"].round().map(PHASES), None)
    return ev[["t_s", "segment", "rep", "kind", "from_phase", "to_phase", "a", "b", "c"]]


def run_sessions(specs: Iterable[Mapping[str, Any]], record_ticks: bool = True, threads: int = 0) -> list[ElbowSessionResult]:
    """Run sessions in parallel in the Rust core (``threads = 0``: all cores).

    Each spec is a dict (see :func:`session_spec`): ``subject`` (0-5, E-Table 3.1), ``condition``
    (``exo``/``fes``/``hybrid``), ``n_reps``, ``study_seed``, and optional ``angles_deg``, ``seed``,
    ``gain_fes_initial``, ``resume_after_fault``, ``max_faults``, ``tune_current``,
    ``run_calibration``, ``post_test``, ``fes_curve_abc``, ``record_calibration_ticks``,
    ``nominal_subject``, ``muscle`` (``study``/``biceps``), ``motor_velocity_max_rad_s``,
    ``record_every``, muscle overrides ``fitness_enabled``, ``fitness_t_fat_s``, ``fitness_t_rec_s``,
    ``fitness_activation_exponent``, ``fitness_min`` (RV98 μmin), ``fitness_layers`` (recruitment layers K, 1-8),
    ``fatigue_rate_scale`` (Ding 2003 rates; 0 in the study muscle), ``tone_torque_sd_nm`` (subject),
    ``biceps_v_max_m_per_s`` (force–velocity factor; 0 = off), ``fes_train_cv`` (train-to-train
    scatter of the FES torque, a CV in [0, 0.5]; the study's 0 by default), ``gain_fes_min`` (GainFES floor of
    the E-Eq 2.12 rule, in [0, 1], thesis 0.2), ``subject_overrides`` (a dict replacing the
    subject's drawn muscle factors: ``muscle_strength_scale`` × A_rest, ``fatigue_rate_scale`` ×
    fatigue rates / ÷ fitness T_fat, each > 0) and
    ``faults`` (``nan_angle_at_s``, ``stuck_load_cell_at_s``, ``lost_stim_at_s``,
    ``slack_cable_at_s``, ``spasm_rep``, ``spasm_delay_s``, ``spasm_torque_nm``,
    ``spasm_duration_s``). A bad value raises ``ValueError("field: expected ..., got ...")``.
    """
    specs = [dict(s) for s in specs]
    raw = _core.elbow_run_sessions(specs, record_ticks=record_ticks, threads=threads)
    out = []
    for spec, r in zip(specs, raw):
        ticks = _frame(r["ticks"])
        reps = _frame(r["reps"])
        summary = dict(r["summary"])
        summary["fault_name"] = FAULT_CODES.get(int(summary["fault_code"]), "unknown")
        out.append(ElbowSessionResult(ticks=ticks, reps=reps, events=_events(r["events"]),
                                      calibration=_frame(r["calibration"]), summary=summary, spec=spec))
    return out


def run_session(subject: int = 5, condition: str = "hybrid", n_reps: int = 30, study_seed: int = 0,
                record_ticks: bool = True, **overrides: Any) -> ElbowSessionResult:
    """Run one session (see :func:`run_sessions` for the options)."""
    return run_sessions([session_spec(subject, condition, n_reps, study_seed, **overrides)], record_ticks=record_ticks)[0]


def plot_phases(res: ElbowSessionResult, path: str | Path | None = None):
    """Figure of one session's trial: angle and reference, torques, PW and GainFES, phases as bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res.ticks[res.ticks["segment"] == 1]
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    colors = {0: "#dddddd", 1: "#cfe8ff", 2: "#ffd6a5", 3: "#d8f3dc", 4: "#ffadad"}
    if not t.empty:
        ph = t["phase"].to_numpy()
        ts = t["t_s"].to_numpy()
        edges = np.flatnonzero(np.diff(ph)) + 1
        starts = np.r_[0, edges]
        ends = np.r_[edges, len(ph) - 1]
        for ax in axes:
            for s0, s1 in zip(starts, ends):
                ax.axvspan(ts[s0], ts[s1], color=colors.get(int(ph[s0]), "white"), lw=0)
        axes[0].plot(ts, np.degrees(t["theta_rad"]), "k", lw=1, label="θ")
        axes[0].plot(ts, np.degrees(t["theta_ref_rad"]), "b--", lw=1, label="θ_d (min-jerk)")
        axes[0].set_ylabel("angle (deg)")
        axes[1].plot(ts, t["tau_ref_tot_n_m"], "b--", lw=1, label="τ_ref^tot")
        axes[1].plot(ts, t["tau_fes_n_m"], "r", lw=1, label="τ FES")
        axes[1].plot(ts, t["tau_exo_n_m"], "g", lw=1, label="τ exo")
        axes[1].set_ylabel("torque (N·m)")
        axes[2].plot(ts, t["pw_cmd_us"], "r", lw=1, label="PW")
        axes[2].set_ylabel("PW (µs)")
        axes[3].plot(ts, t["gain_fes"], "m", lw=1, label="GainFES")
        axes[3].plot(ts, t["emg_uv"] / max(1e-9, float(t["emg_uv"].max())), "c", lw=0.6, label="EMG (norm.)")
        axes[3].set_ylabel("gain / EMG")
        axes[3].set_xlabel("time (s)")
        for ax in axes:
            ax.legend(loc="upper right", fontsize=7)
    from matplotlib.patches import Patch

    fig.suptitle(f"subject {res.subject + 1}, {res.condition}: state-machine phases", y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.legend(handles=[Patch(color=c, label=PHASES[k]) for k, c in colors.items()], loc="upper center", ncol=5,
               fontsize=8, bbox_to_anchor=(0.5, 0.965))
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


# ---------------------------------------------------------------------------- benchmark
def myoelbow_xml_path() -> Path:
    """Path of MyoSuite's ``myoelbow_1dof6muscles.xml`` from the ``myo-sim`` package (Apache-2.0,
    an optional dependency: ``pip install myo-sim``)."""
    try:
        import myo_sim  # type: ignore
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("bench_elbow needs the 'myo-sim' package (pip install myo-sim)") from exc
    p = Path(myo_sim.__file__).parent / "models" / "legacy" / "elbow" / "myoelbow_1dof6muscles.xml"
    if not p.is_file():  # pragma: no cover
        matches = list(Path(myo_sim.__file__).parent.rglob("myoelbow_1dof6muscles.xml"))
        if not matches:
            raise FileNotFoundError("myoelbow_1dof6muscles.xml not found in the myo-sim package")
        p = matches[0]
    return p


def bench_elbow(n_reps: int = 30, repeats: int = 3) -> dict[str, float]:
    """Time our elbow loop against MuJoCo stepping MyoSuite's ``myoelbow_1dof6muscles`` model for the
    same simulated time, on one core; returns ns per simulated ms for each and the ratios.

    Ours, two measurements of subject 6 in the hybrid condition, without recording, the whole closed
    loop at 1 kHz (arm, Ding 2007 biceps, exosuit, EMG, subject, controller, stimulator):

    - a session of the thesis protocol: calibration sweep (125 s, exosuit off; about a quarter of
      the simulated time with the default 30 flexions), ``n_reps`` flexions and the post-test
      (keys ``aanlab_ns_per_sim_ms``, ``ratio``, ``sim_s``);
    - the flexion repetitions alone (no calibration, no post-test; keys ``reps_*``): the part of
      the loop where every model and the whole controller run, and what the 30-repetition study
      mostly consists of.

    MuJoCo: ``mj_step`` of the myo-sim model (6 muscles, 1 DoF) at its own timestep (2 ms) with a
    constant excitation, the step loop inside MuJoCo's C code (``nstep``), for the simulated
    duration of the session; physics only (no controller). Best of ``repeats`` interleaved rounds
    (each round times all three once).
    """
    import mujoco  # test/bench extra

    session = session_spec(5, "hybrid", n_reps=n_reps, study_seed=0)
    reps_only = session_spec(5, "hybrid", n_reps=n_reps, study_seed=0, run_calibration=False, post_test=False,
                             fes_curve_abc=[0.107, 0.0168, 0.0148])
    model = mujoco.MjModel.from_xml_path(str(myoelbow_xml_path()))
    data = mujoco.MjData(model)
    best_ours = best_reps = best_mj = float("inf")
    ticks = reps_ticks = n = 0
    # interleaved (ours, ours reps-only, MuJoCo) rounds, best of each: on a shared machine whose
    # speed drifts, back-to-back blocks of one side would skew the ratio
    for _ in range(repeats):
        ticks, wall = _core.elbow_time_sessions([session], threads=1)
        best_ours = min(best_ours, wall * 1e9 / ticks)  # 1 tick = 1 simulated ms
        reps_ticks, wall = _core.elbow_time_sessions([reps_only], threads=1)
        best_reps = min(best_reps, wall * 1e9 / reps_ticks)
        n = max(1, int(round(ticks * 1e-3 / model.opt.timestep)))
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.3
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=n)
        wall = time.perf_counter() - t0
        best_mj = min(best_mj, wall * 1e9 / (n * model.opt.timestep * 1e3))
    sim_s = ticks * 1e-3
    return {"aanlab_ns_per_sim_ms": best_ours, "mujoco_ns_per_sim_ms": best_mj, "ratio": best_mj / best_ours,
            "sim_s": sim_s, "mujoco_timestep_s": float(model.opt.timestep),
            "reps_aanlab_ns_per_sim_ms": best_reps, "reps_ratio": best_mj / best_reps, "reps_sim_s": reps_ticks * 1e-3}


def bench_elbow_study(repeats: int = 3) -> dict[str, float]:
    """Wall-clock of the simulations of the default ``aanlab elbow study`` (6 subjects × 3 conditions ×
    30 flexions with calibrations and post-tests, no recording, figures and statistics aside) on
    one core, best of ``repeats``: keys ``wall_s``, ``sessions``, ``ticks``."""
    from aanlab.elbow.study import ElbowStudyConfig, study_session_spec

    cfg = ElbowStudyConfig()
    specs = [study_session_spec(cfg, subj, cond) for subj in cfg.subjects for cond in cfg.conditions]
    best, ticks = float("inf"), 0
    for _ in range(repeats):
        ticks, wall = _core.elbow_time_sessions(specs, threads=1)
        best = min(best, wall)
    return {"wall_s": best, "sessions": len(specs), "ticks": ticks}


def format_bench_line(r: Mapping[str, float]) -> str:
    """``elbow  aanlab … ns/sim-ms  mujoco … ns/sim-ms  ratio …x`` (for ``aanlab bench``)."""
    return (f"elbow  aanlab {r['aanlab_ns_per_sim_ms']:.0f} ns/sim-ms  mujoco {r['mujoco_ns_per_sim_ms']:.0f} ns/sim-ms  "
            f"ratio {r['ratio']:.1f}x")
