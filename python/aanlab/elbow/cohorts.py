"""The elbow study on several virtual cohorts (study seeds), side by side with the thesis.

One study seed draws one cohort of six subjects (muscle strength and fatigue factors, angle
orders, noise); a single cohort's FES-only fatigue index alone lands anywhere between about 9 %
and 31 %. The thesis measured one cohort of six volunteers, so the honest comparison is the thesis'
value against the *spread* of simulated cohorts. ``aanlab elbow cohorts --seeds 0-7 --out DIR``
runs the study (simulations and tables, no figures) once per seed and writes:

- ``cohorts.csv``: one row per seed, one column per headline measure (:data:`MEASURES`);
- ``cohorts_summary.csv``: per measure the mean, SD, min and max over the cohorts, the thesis'
  value and whether it lies within the simulated range;
- ``cohorts.png``: one panel per measure, the cohorts as dots, their mean, the thesis' value;
- ``cohorts.md``: the summary as a table.

The measures are computed from the study tables exactly as ``report.md`` computes them (onsets
with "never" counted as ``n_reps + 1``, per-subject reductions, the confusion matrix).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional

import numpy as np
import pandas as pd

from aanlab.elbow import metrics as M
from aanlab.elbow.report import THESIS
from aanlab.elbow.stats import censored_onsets
from aanlab.errors import UserError
from aanlab.recording import register_runner

__all__ = ["MEASURES", "parse_seeds", "headline_measures", "run_cohorts",
           "summarize_cohorts", "write_cohorts", "plot_cohorts", "run_cohorts_runner"]

#: Most cohorts one call runs (each is a whole 18-session study).
MAX_COHORTS = 256
_NAN = float("nan")


def _thesis_rmse(condition: str) -> float:
    a = THESIS["assistance"]
    return 0.5 * (a[(condition, 60)]["rmse_angle_deg"][0] + a[(condition, 90)]["rmse_angle_deg"][0])


#: Headline measure → (label, the thesis' value, its SE where the thesis gives one, else NaN).
#: Thesis: E-Sec 4.2-4.4 and 5.1.3 (see :data:`aanlab.elbow.report.THESIS`); the RMSE values are
#: the means of the 60° and 90° rows of E-Table 4.1.
MEASURES: dict[str, tuple[str, float, float]] = {
    "fatigue_fes_pct": ("fatigue FES (%)", *THESIS["fatigue_pct"]["fes"]),
    "fatigue_hybrid_pct": ("fatigue Hybrid (%)", *THESIS["fatigue_pct"]["hybrid"]),
    "fatigue_reduction_pct": ("fatigue reduction Hybrid vs FES (%)", *THESIS["fatigue_pct"]["reduction_pct"]),
    "fatigue_reduction_of_means_pct": ("fatigue reduction of the means (%)",
                                       100.0 * (1.0 - THESIS["fatigue_pct"]["hybrid"][0] / THESIS["fatigue_pct"]["fes"][0]), _NAN),
    "onset_fes_rep": ("onset FES (rep)", *THESIS["onset_rep"]["fes"]),
    "onset_hybrid_rep": ("onset Hybrid (rep)", *THESIS["onset_rep"]["hybrid"]),
    "lowest_gain_fes": ("lowest GainFES", THESIS["min_gain_fes"], _NAN),
    "intention_accuracy_pct": ("intention accuracy (%)", 100.0 * THESIS["intention"]["accuracy"], _NAN),
    "intention_correct_60_pct": ("correct at 60° (%)", 100.0 * THESIS["intention"]["correct_60"], _NAN),
    "intention_correct_90_pct": ("correct at 90° (%)", 100.0 * THESIS["intention"]["correct_90"], _NAN),
    "work_reduction_pct": ("motor-work reduction Hybrid vs Exo (%)", *THESIS["work_j_per_kg"]["reduction_pct"]),
    "rmse_angle_exo_deg": ("RMSE angle Exo (°)", _thesis_rmse("exo"), _NAN),
    "rmse_angle_fes_deg": ("RMSE angle FES (°)", _thesis_rmse("fes"), _NAN),
    "rmse_angle_hybrid_deg": ("RMSE angle Hybrid (°)", _thesis_rmse("hybrid"), _NAN),
}


def parse_seeds(text: str, option: str = "--seeds") -> list[int]:
    """``"0-3,7"`` → ``[0, 1, 2, 3, 7]`` (ranges inclusive, order kept, duplicates dropped).

    Raises :class:`aanlab.errors.UserError` naming ``option`` for anything else (negative seeds,
    empty items, a range that runs backwards, more than :data:`MAX_COHORTS` seeds)."""
    allowed = f"seeds >= 0 as a list like 0-3 or 0,2,5 (at most {MAX_COHORTS})"
    seeds: list[int] = []
    for item in str(text).split(","):
        item = item.strip()
        lo, sep, hi = item.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise UserError(option, text, allowed) from None
        if a < 0 or b < a or b - a >= MAX_COHORTS:
            raise UserError(option, text, allowed)
        seeds += [s for s in range(a, b + 1) if s not in seeds]
        if len(seeds) > MAX_COHORTS:
            raise UserError(option, text, allowed)
    return seeds


def headline_measures(tables: Mapping[str, pd.DataFrame], n_reps: int) -> dict[str, float]:
    """The :data:`MEASURES` of one study (its tables, :func:`aanlab.elbow.study.study_tables`);
    NaN where the study lacks the conditions a measure needs. The per-subject fatigue reduction
    (the thesis' measure) is NaN when some subject's FES-only fatigue is not positive (the ratio is
    then meaningless, as in the report), and it is unstable when one is small (one subject at 1 %
    FES-only and 3 % Hybrid contributes −200 %); the reduction of the two conditions' means
    (thesis: 1 − 6.89/22.37 = 69.2 %) is the robust companion."""
    fat, work, m, gains, it = (tables[k] for k in ("fatigue", "motor_work", "metrics", "gains", "intention"))

    def cond_mean(df: pd.DataFrame, cond: str, col: str) -> float:
        x = df.loc[df.condition == cond, col]
        return float(x.mean()) if len(x) else _NAN

    def onset(cond: str) -> float:
        x = fat.loc[fat.condition == cond, "onset_rep"]
        return float(censored_onsets(x, n_reps).mean()) if len(x) else _NAN

    red_fat = M.per_subject_fatigue_reduction_pct(fat)
    red_work = M.per_subject_reduction_pct(work, "work_j_per_kg", "hybrid", "exo")
    rates = M.intention_rates(M.confusion_matrix(it["requested_deg"], it["triggered_deg"])) if len(it) else {}
    return {
        "fatigue_fes_pct": cond_mean(fat, "fes", "fatigue_pct"),
        "fatigue_hybrid_pct": cond_mean(fat, "hybrid", "fatigue_pct"),
        "fatigue_reduction_pct": float(red_fat.mean()) if red_fat is not None and len(red_fat) else _NAN,
        "fatigue_reduction_of_means_pct": 100.0 * (1.0 - cond_mean(fat, "hybrid", "fatigue_pct") / cond_mean(fat, "fes", "fatigue_pct")),
        "onset_fes_rep": onset("fes"),
        "onset_hybrid_rep": onset("hybrid"),
        "lowest_gain_fes": float(gains["gain_fes"].min()) if len(gains) else _NAN,
        "intention_accuracy_pct": 100.0 * rates.get("accuracy", _NAN),
        "intention_correct_60_pct": 100.0 * rates.get("correct_60", _NAN),
        "intention_correct_90_pct": 100.0 * rates.get("correct_90", _NAN),
        "work_reduction_pct": float(red_work.mean()) if len(red_work) else _NAN,
        "rmse_angle_exo_deg": cond_mean(m, "exo", "rmse_angle_deg"),
        "rmse_angle_fes_deg": cond_mean(m, "fes", "rmse_angle_deg"),
        "rmse_angle_hybrid_deg": cond_mean(m, "hybrid", "rmse_angle_deg"),
    }


def run_cohorts(study: Any, seeds: Iterable[int],
                progress: Optional[Callable[[str, int, int], None]] = None) -> pd.DataFrame:
    """Run the study of config ``study`` (an :class:`aanlab.elbow.study.ElbowStudyConfig`; its
    ``seed`` is replaced, figures are off) once per seed; one row per seed (``seed`` + measures)."""
    from aanlab.elbow.study import run_study

    seeds = list(seeds)
    rows = []
    for i, seed in enumerate(seeds):
        if progress:
            progress(f"cohort of seed {seed}", i, len(seeds))
        cfg = study.model_copy(update={"seed": int(seed), "figures": False})
        rows.append({"seed": int(seed), **headline_measures(run_study(cfg).tables, cfg.n_reps)})
    if progress:
        progress("done", len(seeds), len(seeds))
    return pd.DataFrame(rows, columns=["seed", *MEASURES])


def summarize_cohorts(per_seed: pd.DataFrame) -> pd.DataFrame:
    """Per measure: label, n (cohorts with a value), mean, sd (ddof 1; NaN for one cohort), min,
    max, the thesis' value and SE (NaN where it gives none) and ``thesis_in_range`` (min ≤ thesis ≤ max)."""
    rows = []
    for key, (label, thesis, thesis_se) in MEASURES.items():
        x = per_seed[key].dropna().to_numpy(float)
        n = len(x)
        lo, hi = (float(x.min()), float(x.max())) if n else (_NAN, _NAN)
        rows.append({"measure": key, "label": label, "n": n, "mean": float(x.mean()) if n else _NAN,
                     "sd": float(x.std(ddof=1)) if n > 1 else _NAN, "min": lo, "max": hi,
                     "thesis": thesis, "thesis_se": thesis_se, "thesis_in_range": bool(n and lo <= thesis <= hi)})
    return pd.DataFrame(rows)


def plot_cohorts(per_seed: pd.DataFrame, path: str | Path) -> Path:
    """``cohorts.png``: per measure the cohorts (dots), their mean (bar) and the thesis (red line,
    its ± SE band where it reports one)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(MEASURES)
    ncol = 4
    nrow = -(-len(keys) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        label, thesis, thesis_se = MEASURES[key]
        x = per_seed[key].to_numpy(float)
        ok = np.isfinite(x)
        jitter = np.linspace(-0.15, 0.15, max(1, len(x)))
        ax.scatter(jitter[ok], x[ok], s=18, color="tab:blue", zorder=3, label="cohort (seed)")
        if ok.any():
            ax.hlines(x[ok].mean(), -0.3, 0.3, color="tab:blue", lw=2, label="mean of cohorts")
        ax.axhline(thesis, color="tab:red", ls="--", lw=1.2, label="thesis (± SE)")
        if np.isfinite(thesis_se):
            ax.axhspan(thesis - thesis_se, thesis + thesis_se, color="tab:red", alpha=0.12, lw=0)
        ax.set_title(label, fontsize=9)
        ax.set_xticks([])
        ax.set_xlim(-0.5, 0.5)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Simulated cohorts (seeds {', '.join(str(s) for s in per_seed.seed)}) vs the thesis", fontsize=11)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _markdown(summary: pd.DataFrame, seeds: list[int]) -> str:
    L = [f"# Elbow study over {len(seeds)} simulated cohorts (seeds {', '.join(map(str, seeds))})\n",
         "Each cohort is the whole default study (six subjects × Exo/FES/Hybrid × 30 flexions) with its own "
         "drawn subjects and noise. The thesis measured one cohort of six volunteers: its value is compared "
         "with the simulated spread.\n",
         "| measure | mean | SD | min | max | thesis (± SE) | thesis within the range |", "|---|---|---|---|---|---|---|"]
    for r in summary.itertuples():
        se = f" ± {r.thesis_se:.2f}" if np.isfinite(r.thesis_se) else ""
        L.append(f"| {r.label} | {r.mean:.2f} | {r.sd:.2f} | {r.min:.2f} | {r.max:.2f} | {r.thesis:.2f}{se} | "
                 f"{'yes' if r.thesis_in_range else 'no'} |")
    return "\n".join(L) + "\n"


def write_cohorts(per_seed: pd.DataFrame, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write ``cohorts.csv``, ``cohorts_summary.csv``, ``cohorts.md`` (and ``cohorts.png``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize_cohorts(per_seed)
    paths = [out / "cohorts.csv", out / "cohorts_summary.csv", out / "cohorts.md"]
    per_seed.to_csv(paths[0], index=False, float_format="%.10g")
    summary.to_csv(paths[1], index=False, float_format="%.10g")
    paths[2].write_text(_markdown(summary, [int(s) for s in per_seed.seed]), encoding="utf-8")
    if figures:
        paths.append(plot_cohorts(per_seed, out / "cohorts.png"))
    return paths


@register_runner("elbow.cohorts")
def run_cohorts_runner(config: dict, out_dir: Path, progress: Optional[Callable[[str, int, int], None]] = None) -> None:
    """Runner of ``aanlab elbow cohorts`` (for ``aanlab rerun``): ``config`` = ``{"study": <ElbowStudyConfig
    keys>, "seeds": [...], "figures": bool}``."""
    from aanlab.elbow.study import ElbowStudyConfig

    study = ElbowStudyConfig.model_validate(config.get("study", {}))
    seeds = [int(s) for s in config["seeds"]]
    per_seed = run_cohorts(study, seeds, progress=progress)
    write_cohorts(per_seed, out_dir, figures=bool(config.get("figures", True)))
