"""The elbow study of the thesis (E-Sec 3.1-3.3) in silico: six subjects × Exo / FES / Hybrid.

Every session (calibration, 30 flexions, post-trial test) runs in the Rust core, all sessions in
parallel; this module turns the per-repetition records into the thesis' tables (E-Sec 3.2),
statistics (E-Sec 3.3), figures and a report that puts every number next to the thesis' value.

>>> from aanlab.elbow.study import ElbowStudyConfig, run_study, write_study
>>> res = run_study(ElbowStudyConfig(subjects=[1, 2], n_reps=4))        # doctest: +SKIP
>>> write_study(res, "out/elbow-study")                                  # doctest: +SKIP
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Mapping

import numpy as np
import pandas as pd
from pydantic import Field, field_validator

from typing import Optional

from aanlab.config import Bool, ConfigModel, NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt, UnitInterval
from aanlab.elbow import metrics as M
from aanlab.elbow import stats as S
from aanlab.elbow.session import CONDITIONS, FAULT_CODES, ElbowSessionResult, run_sessions, session_spec
from aanlab.errors import field_error
from aanlab.recording import register_runner

__all__ = ["ElbowStudyConfig", "ElbowStudyResult", "run_study", "study_session_spec", "study_tables", "write_study",
           "run_study_runner", "TABLE_COLUMNS"]

#: Columns of the study's CSV files (the first ones are those of the issue; extra ones follow).
TABLE_COLUMNS = {
    "metrics": ["subject", "condition", "angle_deg", "rmse_angle_deg", "r2_angle", "rmse_torque_nm", "r2_torque",
                "n_samples"],
    "fatigue": ["subject", "condition", "fatigue_pct", "onset_rep", "tau_pre_nm", "tau_post_nm",
                "fatigue_capacity_pct", "fatigue_vs_rested_pct", "n_compensations"],
    "motor_work": ["subject", "condition", "work_j_per_kg", "work_total_j_per_kg", "max_motor_torque_nm"],
    "intention": ["subject", "requested_deg", "triggered_deg", "condition", "rep", "attempts"],
    "gains": ["subject", "rep", "gain_fes", "pw_offset_us", "gain_fes_next", "compensation", "fatigue_k"],
    "sessions": ["subject", "condition", "end", "reps_completed", "n_faults", "first_fault", "current_ma",
                 "table_current_ma", "curve_a_nm", "curve_b_per_us", "curve_c", "fit_rmse_nm", "tau_pre_nm",
                 "tau_post_nm", "max_pw_us", "max_motor_torque_nm", "trial_duration_s", "ticks"],
}

#: E-Table 3.1 currents (mA) for the sessions table.
TABLE_CURRENT_MA = {1: 24, 2: 27, 3: 18, 4: 18, 5: 18, 6: 14}


class ElbowStudyConfig(ConfigModel):
    """Config of ``aanlab elbow study`` (TOML keys; defaults reproduce the thesis protocol)."""

    #: Study seed: subject variability, angle orders and noise are split from it.
    seed: NonNegativeInt = 0
    #: Subjects of E-Table 3.1 (1-6).
    subjects: list[int] = [1, 2, 3, 4, 5, 6]
    #: Conditions (E-Sec 3.1).
    conditions: list[Literal["exo", "fes", "hybrid"]] = ["exo", "fes", "hybrid"]
    #: Flexions per condition (thesis: 30, half 60° and half 90°).
    n_reps: PositiveInt = 30
    #: Initial GainFES of the Hybrid condition (thesis: 0.8).
    gain_fes_initial: UnitInterval = 0.8
    #: GainFES floor of the E-Eq 2.12 rule (E-Sec 5.1.3, thesis 0.2): if fatigue is detected while
    #: GainFES <= this, the next flexion's GainFES is 0 (controller parameter ``gain_fes_min``).
    gain_fes_min: Annotated[NonNegativeFloat, Field(le=1)] = 0.2
    #: After a supervisor fault the operator clears it and the trial continues with the next flexion.
    resume_after_fault: Bool = True
    #: Most faults a session tolerates.
    max_faults: NonNegativeInt = 30
    #: Threads (0 = all cores).
    threads: NonNegativeInt = 0
    #: Write figures.
    figures: Bool = True
    #: Subject shown in the trajectory figure (E-Fig 5.1).
    representative_subject: int = 6
    #: Tick decimation of the recorded sessions of the representative subject.
    record_every: PositiveInt = 5
    #: Override of the study muscle's RV98 fatigue time constant T_fat, s (None: the core's value, calibrated to the thesis' FES-only fatigue; see ``study_muscle_spec`` in the core's elbow/study.rs).
    muscle_fitness_t_fat_s: Optional[PositiveFloat] = None
    #: Override of the study muscle's RV98 recovery time constant T_rec, s (None: the core's 600 s, cited range; see study_muscle_spec).
    muscle_fitness_t_rec_s: Optional[PositiveFloat] = None
    #: Override of the exponent n of the activation in the fitness fatigue term (μmin − μ) aⁿ/T_fat, in [1, 4] (None: the core's study value).
    muscle_fitness_activation_exponent: Optional[float] = Field(default=None, ge=1.0, le=4.0)
    #: Override of the fitness floor μmin of RV98, the least fraction of the rested force that fatigue leaves, in [0, 0.999] (None: the core's 0.2).
    muscle_fitness_min: Optional[float] = Field(default=None, ge=0.0, le=0.999)
    #: Recruitment layers K of the fitness state, 1-8 (None: the core's 4; 1 is one fitness for the whole muscle). Only the motor units a PW recruits fatigue (``Ding2007Spec::fitness_layers``); what K = 1 does to the fatigue onsets and indexes is measured in docs/elbow-study-preset.md and the report.
    muscle_fitness_layers: Optional[int] = Field(default=None, ge=1, le=8)
    #: Override of the train-to-train scatter of the FES torque (a coefficient of variation in [0, 0.5]; None: the core's study value 0, none; see ``STUDY_FES_TRAIN_CV`` in elbow/study.rs and docs/elbow-study-preset.md for what 0.04 and 0.08 do).
    fes_train_cv: Optional[float] = Field(default=None, ge=0.0, le=0.5)

    @field_validator("subjects")
    @classmethod
    def _subjects(cls, v: list[int]) -> list[int]:
        if not v:
            raise field_error("a non-empty list of subject numbers 1-6", v)
        for i, s in enumerate(v):
            if not isinstance(s, int) or isinstance(s, bool) or not 1 <= s <= 6:
                raise field_error("subject numbers in 1-6", s, f"[{i}]")
        if len(set(v)) != len(v):
            raise field_error("distinct subject numbers", v)
        return v

    @field_validator("conditions")
    @classmethod
    def _conditions(cls, v: list[str]) -> list[str]:
        if not v or len(set(v)) != len(v):
            raise field_error("a non-empty list of distinct conditions", v)
        return v

    @field_validator("n_reps")
    @classmethod
    def _n_reps(cls, v: int) -> int:
        if v > 256:
            raise field_error("<= 256", v)
        return v

    @field_validator("representative_subject")
    @classmethod
    def _rep(cls, v: int) -> int:
        if not 1 <= v <= 6:
            raise field_error("a subject number in 1-6", v)
        return v


@dataclass
class ElbowStudyResult:
    """Sessions (without ticks), the representative subject's recorded sessions and the tables."""

    config: ElbowStudyConfig
    sessions: list[ElbowSessionResult]
    figure_sessions: list[ElbowSessionResult]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)


def study_session_spec(cfg: ElbowStudyConfig, subject: int, condition: str,
                       subject_overrides: Mapping[str, float] | None = None, **extra: Any) -> dict[str, Any]:
    """Session spec (a dict for :func:`aanlab.elbow.session.run_sessions`) of one session of the study.

    Every config field that concerns a session reaches it (study seed, ``n_reps``, GainFES initial
    value and floor, fault handling, muscle time constants).

    Parameters
    ----------
    cfg:
        The study config.
    subject:
        Subject number of E-Table 3.1, 1-6 (the study's numbering; the spec uses 0-5).
    condition:
        ``"exo"``, ``"fes"`` or ``"hybrid"``.
    subject_overrides:
        Optional per-subject muscle factors that replace those drawn from the study seed:
        ``muscle_strength_scale`` (A_rest of the Ding 2007 biceps) and ``fatigue_rate_scale``
        (its fatigue rates; T_fat divided by it), each a number > 0.
    extra:
        Further session keys (see :func:`aanlab.elbow.session.run_sessions`), e.g. ``record_every``.
    """
    if subject_overrides:
        extra["subject_overrides"] = {k: float(v) for k, v in subject_overrides.items()}
    return session_spec(subject - 1, condition, cfg.n_reps, cfg.seed, gain_fes_initial=cfg.gain_fes_initial,
                        gain_fes_min=cfg.gain_fes_min, resume_after_fault=cfg.resume_after_fault,
                        max_faults=cfg.max_faults, fitness_t_fat_s=cfg.muscle_fitness_t_fat_s,
                        fitness_t_rec_s=cfg.muscle_fitness_t_rec_s,
                        fitness_activation_exponent=cfg.muscle_fitness_activation_exponent,
                        fitness_min=cfg.muscle_fitness_min, fitness_layers=cfg.muscle_fitness_layers,
                        fes_train_cv=cfg.fes_train_cv, **extra)


#: Former private name of :func:`study_session_spec`.
_spec = study_session_spec


def run_study(cfg: ElbowStudyConfig, progress: Callable[[str, int, int], None] | None = None) -> ElbowStudyResult:
    """Run every session of the study (parallel in the core) and build the tables."""
    specs = [_spec(cfg, s, c) for c in cfg.conditions for s in cfg.subjects]
    total = len(cfg.conditions) + (1 if cfg.figures else 0)
    sessions: list[ElbowSessionResult] = []
    for k, cond in enumerate(cfg.conditions):
        if progress:
            progress(f"condition {cond}", k, total)
        sessions += run_sessions([s for s in specs if s["condition"] == cond], record_ticks=False, threads=cfg.threads)
    figure_sessions: list[ElbowSessionResult] = []
    if cfg.figures:
        if progress:
            progress("recorded sessions for the figures", total - 1, total)
        rep = cfg.representative_subject if cfg.representative_subject in cfg.subjects else cfg.subjects[-1]
        figure_sessions = run_sessions([_spec(cfg, rep, c, record_every=cfg.record_every) for c in cfg.conditions],
                                       record_ticks=True, threads=cfg.threads)
    if progress:
        progress("done", total, total)
    res = ElbowStudyResult(config=cfg, sessions=sessions, figure_sessions=figure_sessions)
    res.tables = study_tables(res)
    return res


def study_tables(res: ElbowStudyResult) -> dict[str, pd.DataFrame]:
    """metrics, fatigue, motor_work, intention, gains, sessions and stats tables."""
    cfg = res.config
    metrics_rows, fatigue_rows, work_rows, intent_rows, gain_rows, sess_rows = [], [], [], [], [], []
    for r in res.sessions:
        subj = r.subject + 1
        cond = r.condition
        reps = r.reps
        sm = r.summary
        if len(reps):
            a = M.assistance_from_reps(reps)
            for _, row in a.iterrows():
                metrics_rows.append({"subject": subj, "condition": cond, **row.to_dict()})
            for _, rr in reps.iterrows():
                intent_rows.append({"subject": subj, "requested_deg": rr["requested_deg"], "triggered_deg": rr["triggered_deg"],
                                    "condition": cond, "rep": int(rr["rep"]), "attempts": int(rr["attempts"])})
        mass = float(sm["body_mass_kg"])
        if cond in ("fes", "hybrid"):
            comp = reps["compensation"].to_numpy(bool) if len(reps) else np.zeros(0, bool)
            onset = M.fatigue_onset(comp, reps["rep"].to_numpy() if len(reps) else None)
            fatigue_rows.append({
                "subject": subj, "condition": cond,
                "fatigue_pct": M.fatigue_index_pct(sm["tau_pre_nm"], sm["tau_post_nm"]),
                "onset_rep": onset, "tau_pre_nm": sm["tau_pre_nm"], "tau_post_nm": sm["tau_post_nm"],
                "fatigue_capacity_pct": M.fatigue_index_pct(sm["capacity_pre_nm"], sm["capacity_post_nm"]),
                "fatigue_vs_rested_pct": M.fatigue_index_pct(sm["capacity_rested_nm"], sm["capacity_post_nm"]),
                "n_compensations": int(comp.sum()),
            })
        if cond in ("exo", "hybrid"):
            work_rows.append({"subject": subj, "condition": cond,
                              "work_j_per_kg": float(reps["motor_work_j"].sum()) / mass if len(reps) else 0.0,
                              "work_total_j_per_kg": float(reps["motor_work_total_j"].sum()) / mass if len(reps) else 0.0,
                              "max_motor_torque_nm": sm["max_motor_torque_nm"]})
        if cond == "hybrid":
            for _, rr in reps.iterrows():
                gain_rows.append({"subject": subj, "rep": int(rr["rep"]), "gain_fes": rr["gain_fes"],
                                  "pw_offset_us": rr["pw_offset_us"], "gain_fes_next": rr["gain_fes_next"],
                                  "compensation": bool(rr["compensation"]), "fatigue_k": rr["fatigue_k"]})
        a_, b_, c_ = sm["curve_abc"]
        sess_rows.append({"subject": subj, "condition": cond, "end": sm["end"], "reps_completed": sm["reps_completed"],
                          "n_faults": sm["n_faults"], "first_fault": FAULT_CODES.get(int(sm["fault_code"]), "?"),
                          "current_ma": 1e3 * sm["current_amp"], "table_current_ma": TABLE_CURRENT_MA[subj],
                          "curve_a_nm": a_, "curve_b_per_us": b_, "curve_c": c_, "fit_rmse_nm": sm["fit_rmse_nm"],
                          "tau_pre_nm": sm["tau_pre_nm"], "tau_post_nm": sm["tau_post_nm"], "max_pw_us": sm["max_pw_us"],
                          "max_motor_torque_nm": sm["max_motor_torque_nm"], "trial_duration_s": sm["trial_duration_s"],
                          "ticks": sm["ticks"]})
    t = {
        "metrics": pd.DataFrame(metrics_rows, columns=TABLE_COLUMNS["metrics"]),
        "fatigue": pd.DataFrame(fatigue_rows, columns=TABLE_COLUMNS["fatigue"]),
        "motor_work": pd.DataFrame(work_rows, columns=TABLE_COLUMNS["motor_work"]),
        "intention": pd.DataFrame(intent_rows, columns=TABLE_COLUMNS["intention"]),
        "gains": pd.DataFrame(gain_rows, columns=TABLE_COLUMNS["gains"]),
        "sessions": pd.DataFrame(sess_rows, columns=TABLE_COLUMNS["sessions"]),
    }
    for k in ("metrics", "fatigue", "motor_work", "intention", "gains", "sessions"):
        t[k] = t[k].sort_values([c for c in ("subject", "condition", "angle_deg", "rep") if c in t[k].columns],
                                kind="stable").reset_index(drop=True)
    t["stats"] = S.study_stats(t["metrics"], t["fatigue"], t["motor_work"], n_reps=cfg.n_reps)
    return t


def write_study(res: ElbowStudyResult, out_dir: str | Path) -> list[Path]:
    """Write the CSV tables, figures and ``report.md`` into ``out_dir`` (an existing directory)."""
    from aanlab.elbow import report

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in ("metrics", "fatigue", "motor_work", "intention", "gains", "stats", "sessions"):
        p = out / f"{name}.csv"
        res.tables[name].to_csv(p, index=False, float_format="%.10g")
        paths.append(p)
    if res.config.figures:
        paths += report.write_figures(res, out)
    paths.append(report.write_report(res, out))
    return paths


@register_runner("elbow.study")
def run_study_runner(config: dict, out_dir: Path) -> None:
    """Runner of ``aanlab elbow study`` (for ``aanlab rerun``)."""
    cfg = ElbowStudyConfig.model_validate(config)
    write_study(run_study(cfg), out_dir)
