"""Figures and the Markdown report of the elbow study, every number next to the thesis' value.

Thesis values (mean ± SE over the six subjects) are copied from E-Table 4.1 and E-Sec 4.1-4.4 /
5.1 into :data:`THESIS`.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from aanlab.elbow import metrics as M

if TYPE_CHECKING:  # pragma: no cover
    from aanlab.elbow.study import ElbowStudyResult

__all__ = ["THESIS", "mean_se", "write_figures", "write_report"]

#: The thesis' results. Assistance: E-Table 4.1 (mean ± SE) and the ANOVA tables 4.2, 4.4, 4.6, 4.8
#: (F, p for conditions and angle amplitudes); fatigue, onset: E-Sec 4.2, Tables 4.10-4.11; motor
#: work: E-Sec 4.3, Table 4.12, and the reduction of E-Sec 5.1.3; intention: E-Sec 4.4.
THESIS = {
    "assistance": {  # (condition, angle) -> index -> (mean, se)
        ("hybrid", 60): {"rmse_angle_deg": (10.05, 1.52), "rmse_torque_nm": (0.44, 0.08), "r2_angle": (0.84, 0.02), "r2_torque": (0.86, 0.01)},
        ("hybrid", 90): {"rmse_angle_deg": (10.23, 0.99), "rmse_torque_nm": (0.36, 0.06), "r2_angle": (0.91, 0.01), "r2_torque": (0.93, 0.01)},
        ("fes", 60): {"rmse_angle_deg": (14.92, 1.04), "rmse_torque_nm": (0.63, 0.087), "r2_angle": (0.68, 0.04), "r2_torque": (0.71, 0.04)},
        ("fes", 90): {"rmse_angle_deg": (15.22, 1.27), "rmse_torque_nm": (0.55, 0.08), "r2_angle": (0.79, 0.03), "r2_torque": (0.83, 0.02)},
        ("exo", 60): {"rmse_angle_deg": (8.05, 0.92), "rmse_torque_nm": (0.36, 0.05), "r2_angle": (0.87, 0.03), "r2_torque": (0.90, 0.02)},
        ("exo", 90): {"rmse_angle_deg": (8.09, 0.75), "rmse_torque_nm": (0.27, 0.05), "r2_angle": (0.93, 0.01), "r2_torque": (0.95, 0.01)},
    },
    "anova": {  # index -> term -> (F, p); p "<0.000" written as 0.0005
        "rmse_angle_deg": {"condition": (17.35, 0.0005), "angle_deg": (0.03, 0.862)},
        "rmse_torque_nm": {"condition": (6.93, 0.003), "angle_deg": (1.57, 0.220)},
        "r2_angle": {"condition": (18.21, 0.0005), "angle_deg": (12.48, 0.001)},
        "r2_torque": {"condition": (20.49, 0.0005), "angle_deg": (15.33, 0.0005)},
    },
    "fatigue_pct": {"hybrid": (6.89, 2.90), "fes": (22.37, 4.17), "t": 2.77, "p": 0.024, "reduction_pct": (63.0, 11.6)},
    "onset_rep": {"hybrid": (14.50, 3.22), "fes": (5.50, 0.72), "t": -2.73, "p": 0.041},
    "work_j_per_kg": {"hybrid": (16.56, 2.10), "exo": (60.83, 5.45), "t": 7.57, "p": 0.005, "reduction_pct": (71.70, 5.44)},
    "intention": {"accuracy": 0.695, "correct_60": 0.644, "correct_90": 0.722},
    "min_gain_fes": 0.61,
    "trial_minutes": (6.57, 0.17),
}

INDEX_LABEL = {"rmse_angle_deg": "RMSE angle (°)", "rmse_torque_nm": "RMSE torque (N·m)", "r2_angle": "R² angle",
               "r2_torque": "R² torque"}


def mean_se(x) -> tuple[float, float]:
    """Mean and standard error (ddof = 1) of the finite values."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return float("nan"), float("nan")
    se = float(a.std(ddof=1) / np.sqrt(a.size)) if a.size > 1 else float("nan")
    return float(a.mean()), se


def _fmt(m: float, s: float, nd: int = 2) -> str:
    if not np.isfinite(m):
        return "n/a"
    return f"{m:.{nd}f} ± {s:.{nd}f}" if np.isfinite(s) else f"{m:.{nd}f}"


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return "<0.001" if p < 0.001 else f"{p:.3f}"


# ---------------------------------------------------------------------------- figures
def write_figures(res: "ElbowStudyResult", out: Path) -> list[Path]:
    """trajectories.png (E-Fig 5.1), assistance.png (E-Fig 4.1), fatigue.png (E-Fig 4.2),
    motor_work.png (E-Fig 4.3), gains.png (E-Fig 5.2), confusion.png (E-Fig 4.4), phases.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res.tables
    paths: list[Path] = []
    colors = {"hybrid": "tab:purple", "fes": "tab:red", "exo": "tab:green"}

    # E-Fig 5.1: six 90° trajectories of the representative subject per condition
    if res.figure_sessions:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        for r in res.figure_sessions:
            tk = r.ticks[(r.ticks["segment"] == 1) & r.ticks["in_trajectory"].astype(bool)]
            reps90 = r.reps[r.reps["requested_deg"] == 90]["rep"].to_numpy()[:6]
            for k, rep in enumerate(reps90):
                g = tk[tk["rep"] == rep]
                if g.empty:
                    continue
                tt = g["t_s"].to_numpy() - g["t_s"].to_numpy()[0]
                lab = r.condition if k == 0 else None
                axes[0].plot(tt, np.degrees(g["theta_rad"]), color=colors[r.condition], lw=0.9, label=lab)
                axes[1].plot(tt, g["tau_act_n_m"], color=colors[r.condition], lw=0.9, label=lab)
                if k == 0 and r is res.figure_sessions[0]:
                    axes[0].plot(tt, np.degrees(g["theta_ref_rad"]), "k--", lw=1.2, label="reference")
                    axes[1].plot(tt, g["tau_ref_tot_n_m"], "k--", lw=1.2, label="reference")
        axes[0].set(xlabel="time in trajectory (s)", ylabel="elbow angle (°)", title="angle, 90° trajectories")
        axes[1].set(xlabel="time in trajectory (s)", ylabel="elbow torque (N·m)", title="torque (Dynamic Arm Module)")
        for ax in axes:
            ax.legend(fontsize=8)
        fig.suptitle(f"Subject {res.figure_sessions[0].subject + 1}: tracking examples (cf. E-Fig 5.1)")
        fig.tight_layout()
        p = out / "trajectories.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
        from aanlab.elbow.session import plot_phases

        hyb = [r for r in res.figure_sessions if r.condition == "hybrid"] or res.figure_sessions
        p = out / "phases.png"
        plot_phases(hyb[0], p)
        paths.append(p)

    # E-Fig 4.1: assistance indexes
    m = t["metrics"]
    if len(m):
        fig, axes = plt.subplots(1, 4, figsize=(16, 4))
        conds = [c for c in ("hybrid", "fes", "exo") if c in set(m["condition"])]
        for ax, idx in zip(axes, INDEX_LABEL):
            for j, ang in enumerate((60, 90)):
                for i, c in enumerate(conds):
                    mu, se = mean_se(m[(m.condition == c) & (m.angle_deg == ang)][idx])
                    th = THESIS["assistance"][(c, ang)][idx]
                    x = j * (len(conds) + 1) + i
                    ax.bar(x, mu, yerr=se, color=colors[c], alpha=0.8, capsize=3, label=c if j == 0 else None)
                    ax.plot([x - 0.4, x + 0.4], [th[0]] * 2, "k-", lw=2, label="thesis" if (i == 0 and j == 0) else None)
            ax.set_xticks([(len(conds) - 1) / 2, len(conds) + 1 + (len(conds) - 1) / 2], ["60°", "90°"])
            ax.set_title(INDEX_LABEL[idx])
        axes[0].legend(fontsize=8)
        fig.suptitle("Assistance indexes, mean ± SE (bars: simulation; black: thesis E-Table 4.1)")
        fig.tight_layout()
        p = out / "assistance.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    # E-Fig 4.2 fatigue + onset, E-Fig 4.3 motor work
    f = t["fatigue"]
    if len(f):
        fig, axes = plt.subplots(1, 2, figsize=(9, 4))
        for i, c in enumerate(("hybrid", "fes")):
            g = f[f.condition == c]
            if g.empty:
                continue
            for ax, col, key in ((axes[0], "fatigue_pct", "fatigue_pct"), (axes[1], "onset_rep", "onset_rep")):
                vals = g[col].to_numpy(float)
                if col == "onset_rep":
                    from aanlab.elbow.stats import censored_onsets
                    vals = censored_onsets(vals, res.config.n_reps)
                mu, se = mean_se(vals)
                ax.bar(i, mu, yerr=se, color=colors[c], capsize=4, alpha=0.8)
                ax.plot([i - 0.4, i + 0.4], [THESIS[key][c][0]] * 2, "k-", lw=2)
        axes[0].set(xticks=[0, 1], xticklabels=["Hybrid", "FES"], ylabel="fatigue (%)", title="post-trial fatigue (E-Eq 3.2)")
        axes[1].set(xticks=[0, 1], xticklabels=["Hybrid", "FES"], ylabel="repetition", title="fatigue onset")
        fig.suptitle("Fatigue, mean ± SE (black: thesis)")
        fig.tight_layout()
        p = out / "fatigue.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    w = t["motor_work"]
    if len(w):
        fig, ax = plt.subplots(figsize=(4.5, 4))
        for i, c in enumerate(("hybrid", "exo")):
            g = w[w.condition == c]
            if g.empty:
                continue
            mu, se = mean_se(g["work_j_per_kg"])
            ax.bar(i, mu, yerr=se, color=colors[c], capsize=4, alpha=0.8)
            ax.plot([i - 0.4, i + 0.4], [THESIS["work_j_per_kg"][c][0]] * 2, "k-", lw=2)
        ax.set(xticks=[0, 1], xticklabels=["Hybrid", "Exo"], ylabel="motor work (J/kg)", yscale="log",
               title="Motor work per kg (E-Eq 3.3); black: thesis")
        fig.tight_layout()
        p = out / "motor_work.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    # E-Fig 5.2 gains
    g = t["gains"]
    if len(g):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for subj, gg in g.groupby("subject"):
            axes[0].plot(gg["rep"], gg["gain_fes"], marker=".", label=f"S{subj}")
            axes[1].plot(gg["rep"], gg["pw_offset_us"], marker=".", label=f"S{subj}")
        axes[0].set(xlabel="repetition", ylabel="GainFES", title="GainFES (Hybrid)")
        axes[1].set(xlabel="repetition", ylabel="PW_offset (µs)", title="PW_offset (Hybrid)")
        axes[0].legend(fontsize=7)
        fig.suptitle("Re-allocation of the assistance (cf. E-Fig 5.2)")
        fig.tight_layout()
        p = out / "gains.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    # E-Fig 4.4 confusion matrix
    it = t["intention"]
    if len(it):
        cm = M.confusion_matrix(it["requested_deg"], it["triggered_deg"])
        fig, ax = plt.subplots(figsize=(4.5, 4))
        mat = cm.to_numpy()
        ax.imshow(mat, cmap="Blues")
        for i in range(2):
            for j in range(2):
                ax.text(j, i, str(mat[i, j]), ha="center", va="center")
        ax.set(xticks=[0, 1], yticks=[0, 1], xticklabels=["60°", "90°"], yticklabels=["60°", "90°"],
               xlabel="triggered", ylabel="requested", title="Intention detection (cf. E-Fig 4.4)")
        fig.tight_layout()
        p = out / "confusion.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


# ---------------------------------------------------------------------------- report
def _stat(stats: pd.DataFrame, test: str, metric: str, term: str) -> tuple[float, float]:
    r = stats[(stats.test == test) & (stats.metric == metric) & (stats.term == term)]
    if r.empty:
        return float("nan"), float("nan")
    return float(r.iloc[0]["statistic"]), float(r.iloc[0]["p_value"])


def write_report(res: "ElbowStudyResult", out: Path) -> Path:
    """``report.md``: simulated numbers next to the thesis', with the reasons for differences."""
    from aanlab.elbow.stats import censored_onsets

    t = res.tables
    cfg = res.config
    m, f, w, st, sess = t["metrics"], t["fatigue"], t["motor_work"], t["stats"], t["sessions"]
    L: list[str] = []
    L.append("# Elbow study: simulation vs thesis\n")
    L.append(f"Subjects {cfg.subjects}, conditions {cfg.conditions}, {cfg.n_reps} flexions each "
             f"(half 60°, half 90°, per-subject random order), seed {cfg.seed}, initial GainFES {cfg.gain_fes_initial}. "
             "Values are mean ± SE over subjects, as in the thesis (E-Sec 3.3). Every session: calibration sweep "
             "20…500 µs (fit of E-Eq 2.6), the flexions, a post-trial 500-µs test; fully rested muscle at the start "
             "of every condition. The subjects are one drawn cohort: `aanlab elbow cohorts --seeds 0-7 --out DIR` "
             "puts the thesis' values next to the spread of eight.\n")
    # sessions
    nf = int(sess["n_faults"].sum()) if len(sess) else 0
    L.append("## Sessions\n")
    L.append(f"{len(sess)} sessions; {int((sess['end'] == 'completed').sum())} completed; "
             f"{nf} supervisor faults in total (cleared by the operator and the trial resumed with the next flexion"
             f"{'' if cfg.resume_after_fault else ' — disabled'}). Faults per condition: "
             + ", ".join(f"{c} {int(g['n_faults'].sum())}" for c, g in sess.groupby('condition')) + ". "
             f"Mean trial duration {_fmt(*mean_se(sess['trial_duration_s'] / 60.0))} min "
             f"(thesis {THESIS['trial_minutes'][0]} ± {THESIS['trial_minutes'][1]} min).\n")
    L.append("Currents: selected as in E-Sec 2.2.5 (250 µs flexes to 90°): "
             + ", ".join(f"S{int(r.subject)} {r.current_ma:.1f} mA (E-Table 3.1: {r.table_current_ma} mA)"
                         for r in sess.drop_duplicates('subject').itertuples()) + ".\n")
    # assistance
    L.append("## Assistance (E-Table 4.1)\n")
    L.append("| index | condition | angle | simulation | thesis |")
    L.append("|---|---|---|---|---|")
    for idx, lab in INDEX_LABEL.items():
        for c in ("hybrid", "fes", "exo"):
            for a in (60, 90):
                g = m[(m.condition == c) & (m.angle_deg == a)]
                if g.empty:
                    continue
                th = THESIS["assistance"][(c, a)][idx]
                L.append(f"| {lab} | {c} | {a}° | {_fmt(*mean_se(g[idx]))} | {th[0]} ± {th[1]} |")
    L.append("")
    L.append("Two-way ANOVA (condition × angle; thesis Tables 4.2, 4.4, 4.6, 4.8):\n")
    L.append("| index | term | F (sim) | p (sim) | F (thesis) | p (thesis) |")
    L.append("|---|---|---|---|---|---|")
    for idx in INDEX_LABEL:
        for term in ("condition", "angle_deg", "condition:angle_deg"):
            fv, pv = _stat(st, "anova2", idx, term)
            th = THESIS["anova"][idx].get(term)
            L.append(f"| {INDEX_LABEL[idx]} | {term} | {fv:.2f} | {_p(pv)} | "
                     f"{th[0] if th else '—'} | {('<0.001' if th and th[1] < 0.001 else th[1]) if th else '—'} |")
    L.append("")
    lsd = st[(st.test == "fisher_lsd") & st.significant]
    L.append(f"Fisher LSD: {len(lsd)} significant pairs of {int((st.test == 'fisher_lsd').sum())} (all in stats.csv).\n")
    # fatigue
    L.append("## Fatigue (E-Sec 4.2)\n")
    fh, ff = f[f.condition == "hybrid"], f[f.condition == "fes"]
    tv, pv = _stat(st, "t_test_2sample", "fatigue_pct", "fes - hybrid")
    L.append("| measure | Hybrid (sim) | FES (sim) | t, p (sim) | Hybrid (thesis) | FES (thesis) | t, p (thesis) |")
    L.append("|---|---|---|---|---|---|---|")
    th = THESIS["fatigue_pct"]
    L.append(f"| fatigue 1 − τpost/τpre (%) | {_fmt(*mean_se(fh.fatigue_pct))} | {_fmt(*mean_se(ff.fatigue_pct))} | "
             f"{tv:.2f}, {_p(pv)} | {th['hybrid'][0]} ± {th['hybrid'][1]} | {th['fes'][0]} ± {th['fes'][1]} | {th['t']}, {th['p']} |")
    L.append(f"| model-truth capacity loss at 90°, trial start → end (%) | {_fmt(*mean_se(fh.fatigue_capacity_pct))} | "
             f"{_fmt(*mean_se(ff.fatigue_capacity_pct))} | | | | |")
    L.append(f"| model-truth capacity loss at 90°, rested → trial end (%) | {_fmt(*mean_se(fh.fatigue_vs_rested_pct))} | "
             f"{_fmt(*mean_se(ff.fatigue_vs_rested_pct))} | | | | |")
    tv, pv = _stat(st, "t_test_2sample", "onset_rep", "hybrid - fes")
    th = THESIS["onset_rep"]
    L.append(f"| onset (first Compensation, rep) | {_fmt(*mean_se(censored_onsets(fh.onset_rep, cfg.n_reps)))} | "
             f"{_fmt(*mean_se(censored_onsets(ff.onset_rep, cfg.n_reps)))} | {tv:.2f}, {_p(pv)} | "
             f"{th['hybrid'][0]} ± {th['hybrid'][1]} | {th['fes'][0]} ± {th['fes'][1]} | {th['t']}, {th['p']} |")
    if len(fh) and len(ff):
        red = M.per_subject_fatigue_reduction_pct(f)
        red_txt = (f"{_fmt(*mean_se(red), 1)} %" if red is not None
                   else "not meaningful here (the simulated FES fatigue is not positive for every subject)")
        L.append(f"\nPer-subject fatigue reduction Hybrid vs FES: {red_txt} "
                 f"(thesis {THESIS['fatigue_pct']['reduction_pct'][0]} ± {THESIS['fatigue_pct']['reduction_pct'][1]} %). "
                 "Subjects that never entered Compensation count as onset "
                 f"{cfg.n_reps + 1} (the thesis does not say how it counted them).\n")
    # motor work
    L.append("## Motor work (E-Sec 4.3)\n")
    wh, we = w[w.condition == "hybrid"], w[w.condition == "exo"]
    tv, pv = _stat(st, "t_test_2sample", "work_j_per_kg", "exo - hybrid")
    th = THESIS["work_j_per_kg"]
    L.append(f"| | Hybrid | Exo | t, p |\n|---|---|---|---|\n| simulation (J/kg) | {_fmt(*mean_se(wh.work_j_per_kg), 3)} | "
             f"{_fmt(*mean_se(we.work_j_per_kg), 3)} | {tv:.2f}, {_p(pv)} |\n| thesis (J/kg) | {th['hybrid'][0]} ± {th['hybrid'][1]} | "
             f"{th['exo'][0]} ± {th['exo'][1]} | {th['t']}, {th['p']} |")
    if len(wh) and len(we):
        red = M.per_subject_reduction_pct(w, "work_j_per_kg", "hybrid", "exo")
        L.append(f"\nPer-subject motor-work reduction Hybrid vs Exo: {_fmt(*mean_se(red), 1)} % "
                 f"(thesis {th['reduction_pct'][0]} ± {th['reduction_pct'][1]} %). Work = ∫|τ_m ω_m| dt / m over the "
                 "3-s trajectory windows (E-Eq 3.3; |P| is our reading, see metrics.py).\n")
    # gains
    g = t["gains"]
    if len(g):
        L.append(f"Lowest GainFES in the Hybrid condition: {g['gain_fes'].min():.2f} (thesis: 0.61, E-Sec 5.1.3).\n")
    # intention
    it = t["intention"]
    if len(it):
        cm = M.confusion_matrix(it["requested_deg"], it["triggered_deg"])
        r = M.intention_rates(cm)
        thi = THESIS["intention"]
        L.append("## Intention detection (E-Sec 4.4)\n")
        L.append("| | simulation | thesis |\n|---|---|---|")
        L.append(f"| accuracy | {100 * r['accuracy']:.1f} % | {100 * thi['accuracy']:.1f} % |")
        L.append(f"| correct when 60° requested | {100 * r['correct_60']:.1f} % | {100 * thi['correct_60']:.1f} % |")
        L.append(f"| correct when 90° requested | {100 * r['correct_90']:.1f} % | {100 * thi['correct_90']:.1f} % |")
        L.append("\nConfusion matrix (rows requested, columns triggered):\n")
        L.append("| | 60° | 90° |\n|---|---|---|")
        for a in (60, 90):
            L.append(f"| {a}° | {cm.loc[a, 60]} | {cm.loc[a, 90]} |")
        L.append("")
    L.append("## Where and why the simulation differs\n")
    L.append(DIFFERENCES)
    p = out / "report.md"
    p.write_text("\n".join(L) + "\n", encoding="utf-8")
    return p


DIFFERENCES = """\
- **FES alone tracks better than in the thesis** and about as well as the hybrid: the simulated
  biceps answers the calibrated PW–torque curve deterministically (no electrode shift, no
  spasticity, no voluntary interference, no day-to-day change), whereas real FES is notoriously
  variable (E-Sec 5.1.1 and E-Fig 5.1: "sometimes overshooting and sometimes being incapable").
  The ordering Exo < FES in RMSE holds; Hybrid < FES holds only on some cohorts (mean of the
  studies of seeds 0–7: hybrid 10.6°, FES 11.2°; thesis 10.1° and 15.1°).
- **Hybrid start-up lag.** When a flexion starts, the exosuit's share drops to 1 − GainFES = 20 %
  at once while the stimulated force builds up over 0.1-0.3 s (Ding's τc, τ1), so the arm first
  sags (trajectories.png); this is most of the hybrid's RMSE.
- **Angle amplitude** matters for the simulated RMSE (90° > 60°), not in the thesis: at 90° the
  gravity torque stops growing with the angle, so the open-loop torque references (FES and
  exosuit) have no restoring "spring" left and the arm creeps or overshoots there.
- **Muscle fatigue model.** The published Ding 2003 fatigue states make the stimulated biceps
  *stronger* over this protocol (τ1 grows faster than A falls), so the study muscle uses the
  Riener–Veltink 1998 fitness state instead (D03 rates off; `study_muscle_spec` in the core) with
  a slow recovery, T_rec = 600 s (within the cited range: D03's 127 s for FES-fatigued quadriceps
  up to 1/R ≈ 595 s for the upper limb in Frey-Law et al. 2012, J Biomech 45:1803; the thesis' ≥ 2 h
  rest between conditions) and RV98's own T_fat = 30 s, with two additions. (1) *Recruitment
  layers*: surface FES recruits a spatially fixed set of motor units, more as the PW grows, and
  only those fatigue (Maffiuletti 2010, Eur J Appl Physiol 110:223; Bickel et al. 2011, Eur J
  Appl Physiol 111:2399); the muscle's fitness is kept for 4 layers of the recruitment range, and
  the 500-µs test of E-Eq 3.2 reaches deeper, fresher units than the flexions use. (2) A
  recruited unit fatigues with its own activation times the muscle's relative intensity
  (*chosen*; RV98 is linear): fatigue grows more than linearly with intensity, as muscle's
  intensity–endurance curves do (Rohmert 1960; Frey-Law & Avin 2010, Ergonomics 53:109). Nothing
  is fitted to the thesis beyond choosing these two mechanisms. Means over the studies of seeds
  0–7 (`aanlab elbow cohorts --seeds 0-7`): fatigue 24.9 % FES-only and 7.3 % Hybrid (thesis
  22.37 / 6.89 %), onset rep 5.6 and 10.9 (5.5 / 14.5). Each addition alone reproduces half of
  it: without layers the contrast stays (21.1 / 6.2 %) but the FES-only onset comes at rep 14;
  layers with the linear term give the onset (7.0) but a Hybrid fatigue of 11.2 %. A single seed's
  cohort lands anywhere between about 14 % and 36 % FES-only. The Hybrid's lower fatigue and later
  onset come from the controller (80 % initial share, GainFES falling after each Compensation)
  acting on that muscle.
- **Fatigue estimate k (E-Eq 2.10–2.11)** needs a quasi-static arm, for which the thesis gives no
  test. The controller averages τ_m^FES over 0.5-s windows from the end of the trajectory on and
  accepts a window when its *mean* velocity and acceleration are small (the bias of the average
  is then bounded, however the arm wobbles inside the window). A stalled simulated arm wobbles on
  its tone, so the earlier test on instantaneous values measured k in only 30 % of the FES-only
  Compensations (seeds 0–3, one-pool muscle) and left GainFES at 0.8 in the default study; the
  window test measured 65 %. The rest end without k after the 2-s limit: the arm swings ±5°
  around its stall angle (a lightly damped pendulum under constant FES torque), where the
  thesis' real arm, with the stimulated muscle's own damping, presumably settled.
- **Fatigue onset** (first Compensation). The open-loop FES starts with a margin: over the last
  0.5 s of the first flexions the delivered FES torque was 2–9 % above τ_ref^FES (seed 0, five of
  six subjects, measured with the one-pool muscle), because the calibrated curve is conservative
  above ≈ 220 µs, where the calibration's kinematic torque estimate saturates near m g l_c (see
  "Torque from the Dynamic Arm Module" below). With one fitness for the whole muscle, fatigue of
  the size of the 500-µs index used that margin up only after a dozen flexions (FES-only onset rep
  14 over seeds 0–7, thesis 5.5); the units a flexion recruits fatigue faster than the index,
  which also counts deeper, fresher units, shows, and with recruitment layers the simulated onset
  comes at rep 5.6. The Hybrid's onset (10.9) is earlier than the thesis' 14.5 ± 3.2 but within
  the cohorts' spread (1.8–20.3). A random train-to-train scatter of the FES torque (study config
  key `fes_train_cv`, off here) was the other candidate; with the one-pool muscle a CV of 8 %
  brought the onsets near the thesis' but drowned the fatigue contrast (see `STUDY_FES_TRAIN_CV`).
- **τ_pre comes from the calibration** (E-Sec 3.2.2), whose 500-µs level is its last: the sweep
  (≈ 25 s of stimulation in 2 min) already costs part of the rested isometric capacity (compare
  the two model-truth rows above: rested → trial end against trial start → end), and E-Eq 3.2,
  which starts at τ_pre, sees only the trial's share. The kinematic
  index and the isometric capacity differ because a 500-µs train flexes the arm into its end stop,
  where m g l_c sin θ + I θ̈ no longer measures the muscle (next item).
- **Torque from the Dynamic Arm Module.** Calibration torques, τ_pre/τ_post and the "actual"
  torque of the assistance indexes are m g l_c sin θ + I θ̈ of the arm kinematics (as in the
  thesis). Above 90° gravity opposes less and a strong train flexes the arm to its end stop, so
  the estimate saturates near m g l_c — the same artefact the thesis' curves may carry.
- **Feed-forward control above 90°.** The controller's references are torques; beyond 90° the
  gravity torque no longer grows with the angle, so an arm that passes 90° keeps flexing until the
  reference falls (or the end stop). The real subjects' tone and passive tissue add stiffness the
  model lacks; overshoot and the supervisor faults listed above come from here.
- **End stops and ringing.** The arm's end stops are damped in the Hunt–Crossley form (an impact
  dissipates instead of rebounding; `arm.rs`). A Hill force–velocity factor of the biceps exists
  (`biceps_v_max_m_per_s`) but is off in the study: with it the open-loop FES flexions fall short
  of the calibrated curve and Compensation starts at once; without it the arm still oscillates a
  little after an FES flexion stops at its target.
- **Break phase: 80 % gravity compensation.** The thesis' exosuit "compensates for the gravity" in
  Break (E-Sec 2.2.4) while the arm rests extended at θ_rest. Compensating all of it leaves the
  relaxed simulated forearm in neutral equilibrium: its random tone torque (sd 0.1 N·m) against
  0.2 N·m·s/rad of passive damping let it float far up before the trigger (in a version with full
  compensation, to a median 25°). The controller therefore compensates 80 %
  (`break_gravity_fraction`, *chosen*), which keeps the arm near the extension stop in Break.
- **Motor work** is orders of magnitude below the thesis' 60.83 J/kg: the simulated motor only does
  the mechanical work of lifting a 1-2.4 kg forearm (≈ 3-5 J per 90° flexion), while the real
  motor's τ·ω (CAN-bus values, velocity-loop oscillation, friction, cable stretch) integrated to
  ≈ 5 kJ per trial. The Hybrid/Exo ratio, not the absolute value, is the comparable quantity.
- **Intention detection**: the subject model aims at EMG ratios chosen to reproduce the thesis'
  accuracies; the trigger fires on the first downward EMG sample after Thr_60, so noisy envelopes
  tend to map to 60°.
- **Statistics**: the thesis used Minitab (Welch t with truncated df); we reproduce its procedures
  (stats.py) but our samples are simulated subjects with drawn variability, not the six volunteers.
"""
