"""``aanlab bench``: our closed-loop simulations against MuJoCo, side by side in one process.

Comparisons (one printed line each)::

    gait  aanlab 150 ns/step  mujoco 3200 ns/step  ratio 21.3x
    gait-pyloop  aanlab 150 ns/step  mujoco 9000 ns/step  ratio 60.0x
    study  1 core 0.410 s  2 cores 0.230 s  speed-up 1.78x  (18 sessions, 1080000 ticks)
    elbow  aanlab … ns/sim-ms  mujoco … ns/sim-ms  ratio …x
    elbow-reps  aanlab … ns/sim-ms  mujoco … ns/sim-ms  ratio …x
    elbow-study  1 core 1.00 s  (18 sessions, 8130000 ticks)

- ``gait``: one closed-loop gait session of the Rust core (controller + virtual subject + leg +
  treadmill contact + supervisor, hybrid AAN, subject ``able1``, no tick recording) for
  ``cycles`` gait cycles, against MuJoCo stepping the *equivalent* leg (same segment masses,
  lengths, CoM and inertia, plant = human + orthosis; heel/toe spheres on a floor plane at the
  session's belt height; Euler, same time step) for the same number of steps with
  :func:`mujoco.rollout.rollout` (MuJoCo's native C++ loop, fair to MuJoCo). MuJoCo's controls are
  the open-loop inverse-dynamics torques of the reference gait (so the leg moves through a gait-like
  motion and meets the floor); MuJoCo computes physics only, no controller or subject. ratio =
  mujoco / aanlab (> 1: we are faster).
- ``gait-pyloop``: the same MuJoCo model stepped by ``mujoco.mj_step`` from a Python loop (for
  reference: what a Python-driven MuJoCo controller loop costs per step).
- ``study``: wall-clock of the simulations of the whole default ``gait study`` (6 subjects ×
  3 controllers × 50 steps, no recording, figures aside) on 1 worker thread and on all cores.
- ``elbow``: from :func:`aanlab.elbow.session.bench_elbow` (written by the elbow study; it times
  its own closed loop and MuJoCo's MyoSuite elbow for the same simulated time and returns
  ``aanlab_ns_per_sim_ms``, ``mujoco_ns_per_sim_ms``); a "skipped" note when it is missing or fails.
  The session is subject 6's hybrid session of the thesis protocol (calibration, 30 flexions,
  post-test); its 125-s calibration sweep (exosuit off, the cheapest part of the loop) is about a
  quarter of the simulated time. (A 5-flexion session, two thirds calibration, measured about
  1.6 times better: the session length matters, so it is the study's.)
- ``elbow-reps``: the same, flexion repetitions only (every model and the whole controller run;
  what the 30-repetition study mostly consists of), against the same MuJoCo timing.
- ``elbow-study``: wall-clock of the simulations of the default ``elbow study`` (18 sessions of
  30 flexions with calibrations and post-tests, no recording) on one core.

Each timing is the best (minimum) of ``repeat`` runs. Wall-clock numbers depend on the machine and
its load; they are reported, never asserted.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import typer

__all__ = ["Comparison", "bench_gait", "bench_study", "bench_elbow_line", "run_bench", "bench_command",
           "format_comparison", "format_study"]


@dataclass
class Comparison:
    """One side-by-side timing: ``aanlab_ns`` and ``mujoco_ns`` per ``unit``; ratio = mujoco / aanlab."""

    name: str
    aanlab_ns: float
    mujoco_ns: float
    unit: str = "step"
    steps: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def ratio(self) -> float:
        return self.mujoco_ns / self.aanlab_ns if self.aanlab_ns > 0 else float("nan")


def _num(x: float) -> str:
    """ns figure with 3 significant digits, no exponent."""
    if not math.isfinite(x):
        return "nan"
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def format_comparison(c: Comparison) -> str:
    """``<name>  aanlab <n> ns/<unit>  mujoco <n> ns/<unit>  ratio <r>x``."""
    return (f"{c.name}  aanlab {_num(c.aanlab_ns)} ns/{c.unit}  mujoco {_num(c.mujoco_ns)} ns/{c.unit}  "
            f"ratio {c.ratio:.1f}x")


def format_study(s: dict) -> str:
    """``study  1 core <t> s  <n> cores <t> s  speed-up <r>x  (<sessions> sessions, <ticks> ticks)``."""
    return (f"study  1 core {s['one_core_s']:.3f} s  {s['cores']} cores {s['all_cores_s']:.3f} s  "
            f"speed-up {s['one_core_s'] / s['all_cores_s']:.2f}x  ({s['sessions']} sessions, {s['ticks']} ticks)")


def _best(fn: Callable[[], Any], repeat: int) -> float:
    best = math.inf
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# ------------------------------------------------------------------------------------------ gait
#: PD gains of MuJoCo's position actuators (the joint AAN's maximum gains, aanlab.gait.control.JointAAN).
MJ_KP_NM_PER_RAD = 1000.0
MJ_KV_NMS_PER_RAD = 30.0


def _mujoco_inputs(plant: Any, reference: Any, belt_height_m: float, dt: float, n_steps: int) -> tuple:
    """MuJoCo model of ``plant`` with the floor at ``belt_height_m``, initial state (reference at
    t = 0) and the controls over ``n_steps`` steps: per joint a torque motor carrying the
    inverse-dynamics feed-forward of the reference and a position servo (PD, native in MuJoCo)
    on the reference angle, so that the leg walks the reference gait and meets the floor in stance."""
    import mujoco
    import numpy as np

    from aanlab.gait.leg import Treadmill
    from aanlab.gait.mujoco_leg import mjcf_leg, set_state

    xml = mjcf_leg(plant, floor=True, timestep=dt, integrator="Euler", treadmill=Treadmill(belt_height_m))
    servo = "".join(f'\n    <position name="{j}_pd" joint="{j}" kp="{MJ_KP_NM_PER_RAD}" kv="{MJ_KV_NMS_PER_RAD}"/>'
                    for j in ("hip", "knee"))
    xml = xml.replace("\n  </actuator>", servo + "\n  </actuator>")
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    period = float(reference.period_s)
    n_cyc = max(1, int(round(period / dt)))
    ev = reference.evaluate(t_s=np.arange(n_cyc) * dt)
    tau = np.asarray(plant.inverse_dynamics(ev["q"], ev["qd"], ev["qdd"]), dtype=float)
    one = np.concatenate([tau, ev["q"]], axis=1)
    ctrl = np.tile(one, (int(math.ceil(n_steps / n_cyc)), 1))[:n_steps]
    set_state(model, data, ev["q"][0], ev["qd"][0])
    state0 = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return model, data, state0, np.ascontiguousarray(ctrl)


def _time_mujoco_rollout(model: Any, data: Any, state0: Any, ctrl: Any, repeat: int) -> float:
    """Best wall time of one :func:`mujoco.rollout.rollout` over ``len(ctrl)`` steps (outputs
    preallocated, one warm-up run)."""
    import numpy as np
    from mujoco import rollout

    n = len(ctrl)
    ctrl3 = np.ascontiguousarray(ctrl[None, :, :])
    st = np.ascontiguousarray(state0[None, :])
    out_state = np.empty((1, n, len(state0)))
    out_sens = np.empty((1, n, max(0, model.nsensordata)))
    rollout.rollout(model, data, st, ctrl3, nstep=n, state=out_state, sensordata=out_sens)  # warm-up
    return _best(lambda: rollout.rollout(model, data, st, ctrl3, nstep=n, state=out_state, sensordata=out_sens), repeat)


def _time_mujoco_pyloop(model: Any, data: Any, state0: Any, ctrl: Any, repeat: int) -> tuple[float, float]:
    """Best wall time of ``len(ctrl)`` ``mj_step`` calls from Python, and the contact fraction."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    contacts = 0

    def loop() -> None:
        nonlocal contacts
        mujoco.mj_setState(model, data, state0, spec)
        c = 0
        step = mujoco.mj_step
        for u in ctrl:
            data.ctrl[:] = u
            step(model, data)
            c += data.ncon > 0
        contacts = c

    wall = _best(loop, repeat)
    return wall, contacts / max(1, len(ctrl))


def _gait_session(subject: str, controller: str, cycles: int) -> dict:
    """One default-cohort session in the core's no-record mode: a ``run()`` thunk (the core call
    only, no table conversion), its plant, reference, belt height and time step."""
    from aanlab import _core
    from aanlab.gait.reference import ReferenceGait
    from aanlab.gait.session import run_jobs, session_job
    from aanlab.gait.subjects import default_cohort

    subj = default_cohort()[subject]
    ref = ReferenceGait.default()
    job = session_job(subj, controller, n_steps=cycles, seed=1, reference=ref, record=False)
    meta = run_jobs([session_job(subj, controller, n_steps=1, seed=1, reference=ref, record=False)], 1)[0].meta
    return {"run": lambda: _core.gait_run_sessions([job], 1), "plant": subj.plant(), "reference": ref,
            "belt_height_m": float(meta["treadmill"]["belt_height_m"]), "dt_s": float(meta["dt_s"]),
            "ticks_per_cycle": int(meta["ticks_per_cycle"])}


def bench_gait(cycles: int = 50, repeat: int = 3, subject: str = "able1", controller: str = "hybrid_aan",
               pyloop: bool = True, pyloop_steps: int | None = None) -> list[Comparison]:
    """The ``gait`` (and ``gait-pyloop``) comparisons; see the module docstring."""
    sess = _gait_session(subject, controller, int(cycles))
    n_ticks = int(sess["run"]()[0]["ticks_run"])  # ticks actually run (a supervisor stop ends a session early)
    if n_ticks < int(cycles) * int(sess["ticks_per_cycle"]):
        import warnings

        warnings.warn(f"bench session {subject}/{controller} stopped early ({n_ticks} ticks)", RuntimeWarning, stacklevel=2)
    ours = _best(sess["run"], repeat)
    model, data, state0, ctrl = _mujoco_inputs(sess["plant"], sess["reference"], sess["belt_height_m"], sess["dt_s"],
                                               n_ticks)
    mj = _time_mujoco_rollout(model, data, state0, ctrl, repeat)
    out = [Comparison("gait", ours / n_ticks * 1e9, mj / n_ticks * 1e9, "step", n_ticks,
                      {"cycles": int(cycles), "subject": subject, "controller": controller, "mujoco": "rollout",
                       "mujoco_version": _mujoco_version()})]
    if pyloop:
        m = int(pyloop_steps) if pyloop_steps else min(n_ticks, 20 * int(sess["ticks_per_cycle"]))
        py, contact_frac = _time_mujoco_pyloop(model, data, state0, ctrl[:m], max(1, min(repeat, 2)))
        out.append(Comparison("gait-pyloop", ours / n_ticks * 1e9, py / m * 1e9, "step", m,
                              {"mujoco": "python mj_step loop", "contact_fraction": contact_frac}))
    return out


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__


# ------------------------------------------------------------------------------------------ study
def bench_study(repeat: int = 3, n_steps: int | None = None, subjects: list[str] | None = None) -> dict:
    """Wall-clock of the default study's simulations on 1 worker thread and on all cores: the
    core's cohort call (all sessions, no tick recording), without building the Python tables
    (``tables_s``: one :func:`aanlab.gait.study.simulate_study` call including them, all cores)."""
    from aanlab import _core
    from aanlab.gait.study import core_jobs, prepare_study, simulate_study
    from aanlab.gait.study_config import load_study_config

    over: dict[str, Any] = {}
    if n_steps is not None:
        over["n_steps"] = int(n_steps)
    if subjects is not None:
        over["subjects"] = list(subjects)
    prep = prepare_study(load_study_config(None, **over))
    jobs = core_jobs(prep, record_every=None)
    cores = os.cpu_count() or 1
    last: list[Any] = []
    one = _best(lambda: last.append(_core.gait_run_sessions(jobs, 1)), repeat)
    allc = _best(lambda: _core.gait_run_sessions(jobs, 0), repeat)
    t0 = time.perf_counter()
    simulate_study(prep, threads=0, record_every=None)
    tables = time.perf_counter() - t0
    per_cycle = int(round(prep.reference.period_s / prep.config.dt_s))
    return {"one_core_s": one, "all_cores_s": allc, "cores": cores, "sessions": len(jobs),
            "ticks": int(sum(int(o["ticks_run"]) for o in last[-1])),
            "planned_ticks": len(jobs) * prep.config.n_steps * per_cycle, "tables_s": tables}


# ------------------------------------------------------------------------------------------ elbow
def bench_elbow_line(repeat: int = 3) -> tuple[Optional[Comparison], str]:
    """(comparison, line) from :func:`aanlab.elbow.session.bench_elbow` if it exists, else (None, note)."""
    try:
        from aanlab.elbow import session as es  # type: ignore[attr-defined]
    except Exception as exc:  # noqa: BLE001 - optional part, any import problem is a skip
        return None, f"elbow  skipped: aanlab.elbow.session not importable ({type(exc).__name__})"
    fn = getattr(es, "bench_elbow", None)
    if fn is None:
        return None, "elbow  skipped: aanlab.elbow.session.bench_elbow() not available"
    import inspect

    try:
        params = inspect.signature(fn).parameters
        kw = {k: repeat for k in ("repeats", "repeat") if k in params}
        r = fn(**kw)
    except Exception as exc:  # noqa: BLE001 - optional part: report and go on
        return None, f"elbow  skipped: bench_elbow() failed ({type(exc).__name__}: {exc})"
    if isinstance(r, str):
        return None, r.strip()
    if isinstance(r, Comparison):
        c = r
    else:
        d = dict(r)
        a = d.get("aanlab_ns_per_sim_ms", d.get("aanlab_ns"))
        m = d.get("mujoco_ns_per_sim_ms", d.get("mujoco_ns"))
        if a is None or m is None:
            return None, f"elbow  skipped: bench_elbow() returned unknown keys {sorted(d)}"
        c = Comparison("elbow", float(a), float(m), "sim-ms",
                       extra={k: v for k, v in d.items() if isinstance(v, (int, float, str))})
    return c, format_comparison(c)


# ------------------------------------------------------------------------------------------ all
def _status(enabled: bool, text: str):
    """A transient rich spinner on stderr while a measurement runs (no-op when disabled)."""
    import contextlib

    if not enabled:
        return contextlib.nullcontext()
    from rich.console import Console

    return Console(stderr=True).status(text)


def _one_cpu():
    """Pin the process to one CPU while a single-core comparison runs (Linux; a no-op elsewhere).

    Both sides of a comparison run in this process, so both are pinned alike. Unpinned, a run on
    the 2-vCPU development machine landed in a ≈ 40 % slower mode in about one process of three
    (the same binary pinned to either CPU was always in the fast mode), which made the ratios
    jump between runs."""
    import contextlib

    if not hasattr(os, "sched_setaffinity"):
        return contextlib.nullcontext()

    @contextlib.contextmanager
    def pinned():
        old = os.sched_getaffinity(0)
        try:
            os.sched_setaffinity(0, {max(old)})
            yield
        finally:
            os.sched_setaffinity(0, old)

    return pinned()


def run_bench(repeat: int = 3, cycles: int = 50, study: bool = True, elbow: bool = True, pyloop: bool = True,
              echo: Callable[[str], None] = print, study_steps: int | None = None,
              study_subjects: list[str] | None = None, progress: bool = False) -> dict:
    """Run every comparison, echo one line each, return the numbers (JSON-compatible).
    ``progress`` shows a spinner on stderr during each measurement."""
    res: dict[str, Any] = {"repeat": repeat, "cycles": cycles, "comparisons": []}
    with _status(progress, f"timing the gait session and MuJoCo ({cycles} cycles, best of {repeat}) ..."), _one_cpu():
        comps = bench_gait(cycles=cycles, repeat=repeat, pyloop=pyloop)
    for c in comps:
        echo(format_comparison(c))
        res["comparisons"].append({**asdict(c), "ratio": c.ratio})
    if study:
        with _status(progress, "timing the default gait study on 1 core and on all cores ..."):
            s = bench_study(repeat=repeat, n_steps=study_steps, subjects=study_subjects)
        echo(format_study(s))
        res["study"] = s
    if elbow:
        with _status(progress, "timing the elbow session ..."), _one_cpu():
            c, line = bench_elbow_line(repeat=repeat)
        echo(line)
        if c is not None:
            res["comparisons"].append({**asdict(c), "ratio": c.ratio})
            reps = c.extra.get("reps_aanlab_ns_per_sim_ms")
            if reps is not None:
                cr = Comparison("elbow-reps", float(reps), c.mujoco_ns, "sim-ms",
                                extra={"sim_s": c.extra.get("reps_sim_s")})
                echo(format_comparison(cr))
                res["comparisons"].append({**asdict(cr), "ratio": cr.ratio})
            with _status(progress, "timing the elbow study on 1 core ..."), _one_cpu():
                from aanlab.elbow.session import bench_elbow_study

                st = bench_elbow_study(repeats=repeat)
            echo(f"elbow-study  1 core {st['wall_s']:.3f} s  ({st['sessions']} sessions, {st['ticks']} ticks)")
            res["elbow_study"] = st
        else:
            res["elbow_note"] = line
    return res


def bench_command(
    repeat: int = typer.Option(3, "--repeat", help="Timed repetitions per measurement (the best is kept), >= 1."),
    cycles: int = typer.Option(50, "--cycles", help="Gait cycles of the gait comparison, >= 1."),
    json_file: Optional[Path] = typer.Option(None, "--json", help="Also save the numbers to this JSON file."),
    no_study: bool = typer.Option(False, "--no-study", help="Skip the study timing."),
    no_elbow: bool = typer.Option(False, "--no-elbow", help="Skip the elbow comparison."),
    no_pyloop: bool = typer.Option(False, "--no-pyloop", help="Skip the Python mj_step loop."),
    study_steps: Optional[int] = typer.Option(None, "--study-steps", help="Steps of the timed study (default: the study's 50)."),
) -> None:
    """Time our closed-loop simulations against MuJoCo (ns per step, ratio) and the gait study (1 core vs all)."""
    from aanlab.errors import UserError

    if repeat < 1:
        raise UserError("--repeat", repeat, "an integer >= 1")
    if cycles < 1:
        raise UserError("--cycles", cycles, "an integer >= 1")
    if study_steps is not None and study_steps < 1:
        raise UserError("--study-steps", study_steps, "an integer >= 1")
    if json_file is not None:
        if json_file.exists() and json_file.is_dir():
            raise UserError("--json", str(json_file), "a file path (not a directory)")
        if not json_file.parent.exists():
            raise UserError("--json", str(json_file), "a path in an existing directory")
    res = run_bench(repeat=repeat, cycles=cycles, study=not no_study, elbow=not no_elbow, pyloop=not no_pyloop,
                    echo=typer.echo, study_steps=study_steps, progress=True)
    if json_file is not None:
        tmp = json_file.with_name(json_file.name + ".tmp")
        tmp.write_text(json.dumps(res, indent=2, default=float) + "\n", encoding="utf-8")
        os.replace(tmp, json_file)
        typer.echo(f"wrote {json_file}")
