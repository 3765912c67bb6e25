"""``aanlab elbow cohorts``: the study over several seeds against the thesis.

The headline measures are checked on hand-made tables with hand-computed values; the command on a
reduced protocol, against the same study run directly, and through ``aanlab rerun``.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aanlab.elbow import metrics as M
from aanlab.elbow.cohorts import MEASURES, headline_measures, parse_seeds, summarize_cohorts
from aanlab.errors import UserError

AANLAB = Path(sys.executable).with_name("aanlab")


def test_parse_seeds_ranges_lists_and_errors():
    assert parse_seeds("0-3,7") == [0, 1, 2, 3, 7]
    assert parse_seeds(" 5 ") == [5]
    assert parse_seeds("2,2,1-2") == [2, 1]
    for bad in ("-1", "3-1", "a", "", "1,,2", "0-300", "1.5"):
        with pytest.raises(UserError, match="--seeds"):
            parse_seeds(bad)


def test_per_subject_reduction_by_hand():
    t = pd.DataFrame({"subject": [1, 2, 1, 2, 3], "condition": ["fes", "fes", "hybrid", "hybrid", "hybrid"],
                      "x": [10.0, 20.0, 5.0, 5.0, 1.0]})
    red = M.per_subject_reduction_pct(t, "x", "hybrid", "fes")
    # subject 3 has no FES row: dropped; 1 − 5/10 = 50 %, 1 − 5/20 = 75 %
    assert red.to_dict() == {1: 50.0, 2: 75.0}


def _tables(fes_fatigue=(10.0, 20.0)):
    fatigue = pd.DataFrame({"subject": [1, 2, 1, 2], "condition": ["fes", "fes", "hybrid", "hybrid"],
                            "fatigue_pct": [*fes_fatigue, 5.0, 5.0], "onset_rep": [4.0, np.nan, 10.0, 20.0]})
    work = pd.DataFrame({"subject": [1, 2, 1, 2], "condition": ["exo", "exo", "hybrid", "hybrid"],
                         "work_j_per_kg": [2.0, 4.0, 1.0, 1.0]})
    metrics = pd.DataFrame({"subject": [1, 1, 1, 1], "condition": ["exo", "exo", "fes", "hybrid"],
                            "rmse_angle_deg": [4.0, 6.0, 12.0, 9.0]})
    gains = pd.DataFrame({"gain_fes": [0.8, 0.8, 0.56]})
    intention = pd.DataFrame({"requested_deg": [60, 60, 90, 90], "triggered_deg": [60, 90, 90, 90]})
    return {"fatigue": fatigue, "motor_work": work, "metrics": metrics, "gains": gains, "intention": intention}


def test_headline_measures_by_hand():
    h = headline_measures(_tables(), n_reps=30)
    assert set(h) == set(MEASURES)
    assert h["fatigue_fes_pct"] == pytest.approx(15.0)
    assert h["fatigue_hybrid_pct"] == pytest.approx(5.0)
    assert h["fatigue_reduction_pct"] == pytest.approx(62.5)  # mean of 50 % and 75 %
    assert h["fatigue_reduction_of_means_pct"] == pytest.approx(100 * (1 - 5 / 15))
    assert h["onset_fes_rep"] == pytest.approx((4 + 31) / 2)  # "never" counts as n_reps + 1
    assert h["onset_hybrid_rep"] == pytest.approx(15.0)
    assert h["lowest_gain_fes"] == pytest.approx(0.56)
    assert h["intention_accuracy_pct"] == pytest.approx(75.0)
    assert h["intention_correct_60_pct"] == pytest.approx(50.0)
    assert h["intention_correct_90_pct"] == pytest.approx(100.0)
    assert h["work_reduction_pct"] == pytest.approx(62.5)  # 1 − 1/2 and 1 − 1/4
    assert h["rmse_angle_exo_deg"] == pytest.approx(5.0)
    assert (h["rmse_angle_fes_deg"], h["rmse_angle_hybrid_deg"]) == (pytest.approx(12.0), pytest.approx(9.0))
    # a non-positive FES fatigue makes the reduction meaningless (as in report.md)
    assert math.isnan(headline_measures(_tables(fes_fatigue=(0.0, 20.0)), n_reps=30)["fatigue_reduction_pct"])


def test_summary_statistics_and_thesis_range():
    per_seed = pd.DataFrame({"seed": [0, 1, 2], **{k: [1.0, 2.0, 6.0] for k in MEASURES}})
    per_seed["fatigue_fes_pct"] = [20.0, 22.0, 30.0]  # thesis 22.37 inside
    per_seed["onset_fes_rep"] = [9.0, np.nan, 11.0]   # thesis 5.5 outside; NaN not counted
    s = summarize_cohorts(per_seed).set_index("measure")
    r = s.loc["fatigue_fes_pct"]
    assert (r["n"], r["mean"], r["min"], r["max"]) == (3, pytest.approx(24.0), 20.0, 30.0)
    assert r["sd"] == pytest.approx(np.std([20.0, 22.0, 30.0], ddof=1))
    assert bool(r["thesis_in_range"]) and r["thesis"] == 22.37 and r["thesis_se"] == 4.17
    o = s.loc["onset_fes_rep"]
    assert (o["n"], o["mean"], bool(o["thesis_in_range"])) == (2, pytest.approx(10.0), False)
    assert math.isnan(s.loc["lowest_gain_fes", "thesis_se"])


def _cli(*args):
    env = dict(os.environ, NO_COLOR="1", COLUMNS="200")
    return subprocess.run([str(AANLAB), *args], capture_output=True, text=True, env=env, timeout=600)


def test_cohorts_command_matches_the_study_and_reruns(tmp_path):
    from aanlab.elbow.study import ElbowStudyConfig, run_study
    from aanlab.recording import rerun

    cfg = tmp_path / "small.toml"
    cfg.write_text("subjects = [2, 5]\nn_reps = 4\n")
    out = tmp_path / "coh"
    r = _cli("elbow", "cohorts", "--seeds", "3,1", "--config", str(cfg), "--out", str(out))
    assert r.returncode == 0, r.stderr
    for name in ("cohorts.csv", "cohorts_summary.csv", "cohorts.md", "cohorts.png", "manifest.json"):
        assert (out / name).is_file(), name
    per_seed = pd.read_csv(out / "cohorts.csv")
    assert per_seed.seed.tolist() == [3, 1]
    # each row is exactly the study of that seed, run directly
    direct = headline_measures(run_study(ElbowStudyConfig(seed=1, subjects=[2, 5], n_reps=4, figures=False)).tables, 4)
    row = per_seed[per_seed.seed == 1].iloc[0]
    for k, v in direct.items():
        assert (math.isnan(v) and math.isnan(row[k])) or row[k] == pytest.approx(v, rel=1e-9), k
    summary = pd.read_csv(out / "cohorts_summary.csv").set_index("measure")
    assert summary.loc["fatigue_fes_pct", "mean"] == pytest.approx(per_seed.fatigue_fes_pct.mean(), rel=1e-9)
    target, diff = rerun(out / "manifest.json")
    assert diff is None, diff


def test_cohorts_command_bad_seeds_one_line_exit_2(tmp_path):
    r = _cli("elbow", "cohorts", "--seeds", "4-2", "--out", str(tmp_path / "x"))
    assert r.returncode == 2
    assert "Traceback" not in r.stdout + r.stderr
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and "--seeds" in lines[0] and "4-2" in lines[0], r.stderr
    assert not (tmp_path / "x").exists()
