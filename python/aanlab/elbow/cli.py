"""``aanlab elbow ...`` commands: study, calibrate, session (registered in :mod:`aanlab.cli`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Optional

import typer

from aanlab.config import Bool, ConfigModel, NonNegativeInt, PositiveInt, UnitInterval

__all__ = ["elbow_app", "ElbowSessionConfig", "ElbowCalibrateConfig"]

elbow_app = typer.Typer(help="Elbow exosuit + FES hybrid (the elbow thesis): study, calibration, single sessions.",
                        no_args_is_help=True)


def _progress():
    """A rich progress bar context and a callback ``(label, done, total)``."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    prog = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeElapsedColumn(), transient=True)
    task = {"id": None}

    def cb(label: str, done: int, total: int) -> None:
        if task["id"] is None:
            task["id"] = prog.add_task(label, total=total)
        prog.update(task["id"], description=label, completed=done, total=total)

    return prog, cb


def _status(text: str):
    """A transient rich spinner on stderr while a run lasts."""
    from rich.console import Console

    return Console(stderr=True).status(text)


@elbow_app.command("study")
def study_command(
    out: Path = typer.Option(..., "--out", help="Output folder (files appear only if the run succeeds)."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML config (keys of ElbowStudyConfig)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Study seed (overrides the config)."),
) -> None:
    """Six subjects × Exo/FES/Hybrid, 30 flexions each: tables, statistics, figures and report.md."""
    from aanlab.config import load_config
    from aanlab.elbow.study import ElbowStudyConfig, run_study, write_study
    from aanlab.errors import UserError
    from aanlab.outputs import check_output_dir
    from aanlab.recording import run_command

    if seed is not None and seed < 0:
        raise UserError("--seed", seed, ">= 0")
    cfg = load_config(config, ElbowStudyConfig, overrides={"seed": seed})
    check_output_dir(out)
    prog, cb = _progress()

    def runner(c: dict, tmp: Path) -> None:
        with prog:
            res = run_study(ElbowStudyConfig.model_validate(c), progress=cb)
            cb("figures and report", 1, 1)
            write_study(res, tmp)

    # the manifest names the plain runner (importable), so that `aanlab rerun` reproduces the run
    runner.__module__, runner.__qualname__ = "aanlab.elbow.study", "run_study_runner"
    run_command("elbow.study", cfg.to_dict(), out, runner=runner)
    typer.echo(f"elbow study written to {out} (report.md, metrics.csv, fatigue.csv, motor_work.csv, intention.csv, "
               "gains.csv, stats.csv, figures)")


@elbow_app.command("cohorts")
def cohorts_command(
    out: Path = typer.Option(..., "--out", help="Output folder (files appear only if the run succeeds)."),
    seeds: str = typer.Option("0-3", "--seeds", help="Study seeds, one virtual cohort each: ranges and lists, e.g. 0-7 or 0,2,5."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML config of the study (keys of ElbowStudyConfig; its seed is replaced)."),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Write cohorts.png."),
) -> None:
    """The whole study once per seed: the thesis' values against the spread of simulated cohorts
    (cohorts.csv, cohorts_summary.csv, cohorts.md, cohorts.png). About 2-6 s per cohort."""
    from aanlab.config import load_config
    from aanlab.elbow.cohorts import parse_seeds, run_cohorts_runner
    from aanlab.elbow.study import ElbowStudyConfig
    from aanlab.outputs import check_output_dir
    from aanlab.recording import run_command

    seed_list = parse_seeds(seeds)
    study = load_config(config, ElbowStudyConfig, overrides={"figures": False})
    check_output_dir(out)
    prog, cb = _progress()

    def runner(c: dict, tmp: Path) -> None:
        with prog:
            run_cohorts_runner(c, tmp, progress=cb)

    # the manifest names the plain runner (importable), so that `aanlab rerun` reproduces the run
    runner.__module__, runner.__qualname__ = "aanlab.elbow.cohorts", "run_cohorts_runner"
    run_command("elbow.cohorts", {"study": study.to_dict(), "seeds": seed_list, "figures": figures}, out, runner=runner)
    typer.echo(f"{len(seed_list)} cohort{'s' if len(seed_list) != 1 else ''} written to {out} (cohorts.csv, cohorts_summary.csv, cohorts.md"
               f"{', cohorts.png' if figures else ''})")


class ElbowSessionConfig(ConfigModel):
    """Config of ``aanlab elbow session``."""

    subject: int = 6
    condition: Literal["exo", "fes", "hybrid"] = "hybrid"
    n_reps: PositiveInt = 30
    seed: NonNegativeInt = 0
    gain_fes_initial: UnitInterval = 0.8
    resume_after_fault: Bool = True
    record_every: PositiveInt = 1


class ElbowCalibrateConfig(ConfigModel):
    """Config of ``aanlab elbow calibrate``."""

    subject: int = 6
    seed: NonNegativeInt = 0


def _check_subject(subject: int, option: str = "--subject") -> None:
    from aanlab.errors import UserError

    if not 1 <= subject <= 6:
        raise UserError(option, subject, "a subject number in 1-6 (E-Table 3.1)")


def run_session_outputs(cfg: dict[str, Any], out_dir: Path) -> None:
    """Runner of ``aanlab elbow session``: recording (Parquet), reps/events CSV, phases.png."""
    from aanlab.elbow.session import run_session

    c = ElbowSessionConfig.model_validate(cfg)
    res = run_session(c.subject - 1, c.condition, c.n_reps, c.seed, gain_fes_initial=c.gain_fes_initial,
                      resume_after_fault=c.resume_after_fault, record_every=c.record_every)
    res.recording().save(out_dir)
    res.reps.to_csv(out_dir / "reps.csv", index=False, float_format="%.10g")
    res.events.to_csv(out_dir / "events.csv", index=False, float_format="%.10g")
    import json

    (out_dir / "summary.json").write_text(json.dumps(res.summary, indent=2, default=float) + "\n", encoding="utf-8")
    res.plot_phases(out_dir / "phases.png")


def run_calibrate_outputs(cfg: dict[str, Any], out_dir: Path) -> None:
    """Runner of ``aanlab elbow calibrate``: the sweep, the fitted E-Eq 2.6 curve and its inverse."""
    import numpy as np
    import pandas as pd

    from aanlab.elbow.session import run_session

    c = ElbowCalibrateConfig.model_validate(cfg)
    res = run_session(c.subject - 1, "hybrid", n_reps=0, study_seed=c.seed, post_test=False)
    cal = res.calibration
    a, b, cc = res.summary["curve_abc"]
    cal = cal.assign(fitted_torque_nm=a / (cc + np.exp(-b * cal["pw_us"])))
    cal.to_csv(out_dir / "calibration.csv", index=False, float_format="%.10g")
    pd.DataFrame([{"subject": c.subject, "a_nm": a, "b_per_us": b, "c": cc, "fit_rmse_nm": res.summary["fit_rmse_nm"],
                   "current_ma": 1e3 * res.summary["current_amp"], "tau_max_nm": a / (cc + np.exp(-b * 500.0))}]
                 ).to_csv(out_dir / "curve.csv", index=False, float_format="%.10g")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    pw = np.linspace(0, 500, 501)
    tau = a / (cc + np.exp(-b * pw))
    axes[0].plot(cal["pw_us"], cal["torque_max_nm"], "ko", label="sweep (Dynamic Arm Module)")
    axes[0].plot(pw, tau, "r-", label=f"E-Eq 2.6: a={a:.3g}, b={b:.3g}, c={cc:.3g}")
    axes[0].set(xlabel="PW (µs)", ylabel="torque (N·m)", title="PW → torque (cf. E-Fig 2.5a)")
    axes[0].legend(fontsize=8)
    tq = np.linspace(tau.min() * 1.001, tau.max() * 0.999, 300)
    axes[1].plot(tq, -np.log(a / tq - cc) / b, "b-", label="E-Eq 2.7")
    axes[1].set(xlabel="torque (N·m)", ylabel="PW (µs)", title="inverse: torque → PW (cf. E-Fig 2.5b)")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"Subject {c.subject}: calibration sweep 20…500 µs")
    fig.tight_layout()
    fig.savefig(out_dir / "calibration.png", dpi=110)
    plt.close(fig)


from aanlab.recording import register_runner  # noqa: E402

register_runner("elbow.session", run_session_outputs)
register_runner("elbow.calibrate", run_calibrate_outputs)


@elbow_app.command("session")
def session_command(
    out: Path = typer.Option(..., "--out", help="Output folder."),
    condition: str = typer.Option("hybrid", "--condition", help="exo, fes or hybrid."),
    subject: int = typer.Option(6, "--subject", help="Subject of E-Table 3.1 (1-6)."),
    n_reps: int = typer.Option(30, "--n-reps", help="Flexions."),
    seed: int = typer.Option(0, "--seed", help="Study seed."),
) -> None:
    """One subject, one condition: recording, per-repetition table, events and a phase plot."""
    from aanlab.config import validate_config
    from aanlab.errors import UserError
    from aanlab.outputs import check_output_dir
    from aanlab.recording import run_command

    if condition not in ("exo", "fes", "hybrid"):
        raise UserError("--condition", condition, "one of exo, fes, hybrid")
    _check_subject(subject)
    if n_reps < 1 or n_reps > 256:
        raise UserError("--n-reps", n_reps, "an integer in 1-256")
    if seed < 0:
        raise UserError("--seed", seed, ">= 0")
    cfg = validate_config({"subject": subject, "condition": condition, "n_reps": n_reps, "seed": seed},
                          ElbowSessionConfig)
    check_output_dir(out)
    with _status(f"simulating subject {subject}, {condition}, {n_reps} flexions"):
        run_command("elbow.session", cfg.to_dict(), out)
    typer.echo(f"elbow session written to {out} (recording.parquet, reps.csv, events.csv, phases.png)")


@elbow_app.command("calibrate")
def calibrate_command(
    out: Path = typer.Option(Path("out/elbow-calibrate"), "--out", help="Output folder."),
    subject: int = typer.Option(6, "--subject", help="Subject of E-Table 3.1 (1-6)."),
    seed: int = typer.Option(0, "--seed", help="Study seed."),
) -> None:
    """One subject's calibration sweep, the fitted E-Eq 2.6 curve and its inverse (E-Fig 2.5)."""
    from aanlab.config import validate_config
    from aanlab.errors import UserError
    from aanlab.outputs import check_output_dir
    from aanlab.recording import run_command

    _check_subject(subject)
    if seed < 0:
        raise UserError("--seed", seed, ">= 0")
    cfg = validate_config({"subject": subject, "seed": seed}, ElbowCalibrateConfig)
    check_output_dir(out)
    with _status(f"calibration sweep of subject {subject}"):
        run_command("elbow.calibrate", cfg.to_dict(), out)
    typer.echo(f"elbow calibration written to {out} (calibration.csv, curve.csv, calibration.png)")
