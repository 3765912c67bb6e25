"""The elbow study on several drawn cohorts (study seeds), side by side with the thesis.

One seed is one virtual cohort of six subjects; its FES-only fatigue index alone lands anywhere
between about 9 % and 31 % (seeds 0-7). The study muscle's fatigue exponent
(`STUDY_FITNESS_ACTIVATION_EXPONENT`, with RV98's T_fat) and the subject's intention ratios were
chosen on the mean of seeds 0-3, which this script prints:

    .venv/bin/python examples/elbow_seed_spread.py            # seeds 0 1 2 3
    .venv/bin/python examples/elbow_seed_spread.py 4 5 6 7    # other cohorts
"""
import sys

import pandas as pd

from aanlab.elbow.study import ElbowStudyConfig, run_study

THESIS = {"fatigue FES %": 22.37, "fatigue hybrid %": 6.89, "lowest GainFES": 0.61,
          "onset FES rep": 5.5, "onset hybrid rep": 14.5, "accuracy %": 69.5, "accuracy 60 %": 64.4,
          "accuracy 90 %": 72.2, "motor-work reduction %": 71.7, "RMSE exo deg": 8.07, "RMSE FES deg": 15.07,
          "RMSE hybrid deg": 10.14}


def summary(seed: int) -> dict[str, float]:
    t = run_study(ElbowStudyConfig(seed=seed, figures=False)).tables
    fat = t["fatigue"].groupby("condition").fatigue_pct.mean()
    it = t["intention"]
    hit = it.requested_deg == it.triggered_deg
    work = t["motor_work"].groupby("condition").work_j_per_kg.mean()
    rmse = t["metrics"].groupby("condition").rmse_angle_deg.mean()
    gains = t["gains"]
    # as in the report: a subject that never entered Compensation counts as onset n_reps + 1 = 31
    onset = t["fatigue"].fillna({"onset_rep": 31}).groupby("condition").onset_rep.mean()
    return {"fatigue FES %": fat["fes"], "fatigue hybrid %": fat["hybrid"], "lowest GainFES": gains.gain_fes.min(),
            "onset FES rep": onset["fes"], "onset hybrid rep": onset["hybrid"],
            "accuracy %": 100 * hit.mean(),
            "accuracy 60 %": 100 * hit[it.requested_deg == 60].mean(),
            "accuracy 90 %": 100 * hit[it.requested_deg == 90].mean(),
            "motor-work reduction %": 100 * (1 - work["hybrid"] / work["exo"]),
            "RMSE exo deg": rmse["exo"], "RMSE FES deg": rmse["fes"], "RMSE hybrid deg": rmse["hybrid"]}


if __name__ == "__main__":
    seeds = [int(s) for s in sys.argv[1:]] or [0, 1, 2, 3]
    table = pd.DataFrame({f"seed {s}": summary(s) for s in seeds})
    table["mean"] = table.mean(axis=1)
    table["thesis"] = pd.Series(THESIS)
    print(table.round(1).to_string())
