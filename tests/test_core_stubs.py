"""The type stubs `python/aanlab/_core.pyi` agree with the compiled module `aanlab._core`.

`mypy.stubtest` imports the module and compares, both ways, every public name (functions,
classes, methods, properties, constants) and every argument's name, kind and default: PyO3
gives each function, method and constructor a `__text_signature__`. Run it by hand with

    python -m mypy.stubtest aanlab._core --allowlist tests/core_stubs_allowlist.txt

The allowlist's `__all__` entry makes that run fail if stubtest does not find the stub (it then
prints "Success" without checking anything). The last test feeds stubtest a wrong stub and checks
that it reports each kind of disagreement. stubtest does not look at return types, so the
`TypedDict`s of the stub are compared with the keys of dicts the module returns.
"""
import ast
import inspect
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np

import aanlab._core

ALLOWLIST = Path(__file__).with_name("core_stubs_allowlist.txt")
STUB = Path(aanlab._core.__file__).with_name("_core.pyi")


def stubtest(cwd: Path, mypy_path: Path | None = None) -> subprocess.CompletedProcess[str]:
    """`python -m mypy.stubtest aanlab._core` from `cwd` (no repository config in the way)."""
    env = dict(os.environ)
    env.pop("MYPYPATH", None)
    if mypy_path is not None:
        env["MYPYPATH"] = str(mypy_path)  # searched before the installed package
    cmd = [sys.executable, "-m", "mypy.stubtest", "aanlab._core", "--allowlist", str(ALLOWLIST)]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_stub_and_marker_ship_beside_the_module():
    # maturin puts every file of python/aanlab in the wheel and the editable install
    assert STUB.is_file(), f"missing {STUB}"
    assert STUB.with_name("py.typed").is_file(), "missing py.typed: mypy would ignore the stub"


def test_stub_matches_the_compiled_module(tmp_path):
    r = stubtest(tmp_path)
    assert r.returncode == 0, (
        "aanlab._core and python/aanlab/_core.pyi disagree; update the stub (grouped by binding"
        f" file) until this passes:\n{r.stdout}{r.stderr}"
    )


def broken_stub() -> tuple[str, dict[str, str]]:
    """A stub that gets one runtime function's first argument wrong, lacks every other name and
    adds one the module lacks (no NumPy: a third of a full run); and what stubtest must print."""
    funcs = [
        (name, inspect.signature(f))
        for name, f in vars(aanlab._core).items()
        if isinstance(f, types.BuiltinFunctionType) and f.__text_signature__
    ]
    name, sig = next((n, s) for n, s in funcs if s.parameters)
    first, *rest = sig.parameters
    params = ", ".join([f"{first}_renamed: object", *(f"{p}: object" for p in rest)])
    missing = next(n for n, _ in funcs if n != name)
    text = f"__version__: str\ndef {name}({params}) -> object: ...\ndef stub_only_function() -> None: ...\n"
    expected = {
        "name missing from the stub": f"aanlab._core.{missing} is not present in stub",
        "name missing from the module": "aanlab._core.stub_only_function is not present at runtime",
        "wrong argument name": f'stub parameter "{first}_renamed" differs from runtime parameter "{first}"',
    }
    return text, expected


def test_stubtest_reports_a_broken_stub(tmp_path):
    stubs = tmp_path / "stubs" / "aanlab"
    stubs.mkdir(parents=True)
    (stubs / "__init__.pyi").write_text("__version__: str\n")
    text, expected = broken_stub()
    (stubs / "_core.pyi").write_text(text)
    r = stubtest(tmp_path, mypy_path=tmp_path / "stubs")
    out = r.stdout + r.stderr
    assert r.returncode != 0, f"stubtest passed a broken stub:\n{out}"
    missed = [what for what, message in expected.items() if message not in out]
    assert not missed, f"stubtest did not report: {missed}\n{out}"


def stub_typed_dicts() -> dict[str, set[str]]:
    """Keys of each `TypedDict` class of the stub."""
    tree = ast.parse(STUB.read_text())
    return {
        node.name: {f.target.id for f in node.body if isinstance(f, ast.AnnAssign) and isinstance(f.target, ast.Name)}
        for node in tree.body
        if isinstance(node, ast.ClassDef) and any(isinstance(b, ast.Name) and b.id == "TypedDict" for b in node.bases)
    }


def returned_dicts() -> dict[str, dict]:
    """One dict the module returns for each `TypedDict` of the stub (small, fast calls)."""
    c = aanlab._core
    leg = c.LegParams.from_anthropometry(70.0, 1.75)
    q, z = np.zeros((1, 2)), [0.0, 0.0]
    hybrid = c.HybridAan()
    job = {"plant": leg, "human": leg, "body_mass_kg": 70.0, "reference": c.ReferenceGait.schwartz2008_free(1.2),
           "controller": "hybrid_aan", "n_cycles": 0}
    gait = c.gait_run_sessions([job])[0]
    elbow = c.elbow_run_sessions([{"subject": 0, "n_reps": 0, "run_calibration": False, "post_test": False}],
                                 record_ticks=False)[0]
    one = np.zeros(1)
    return {
        "_TreadmillContact": c.leg_treadmill_contact(leg, c.TreadmillParams(-0.9), q, q),
        "_HybridAanRecords": hybrid.last_records(),
        "_HybridAanSnapshot": hybrid.snapshot(),
        "_JointAanSnapshot": c.JointAan().snapshot(),
        "_GaitCommand": c.GaitController("hybrid", leg).step(0.0, 0.0, False, z, z, z, z),
        "_SupervisedCommand": c.Supervisor().filter(0.0, 0.0, 0.0, z, z, z, z, z, z, z),
        "_Ding2007State": c.Ding2007Stepper(c.Ding2007Params()).state(),
        "_GaitAanSnapshot": gait["aan_final"],
        "_GaitSessionResult": gait,
        "_GaitProbe": c.gait_session_probe(job, one, q, q, q),
        "_ExosuitRun": c.ExosuitParams().simulate(one, np.ones(1, bool), one, one, 1e-3, 5.0, 0, None, False),
        "_ElbowCommand": c.ElbowController().step({})[0],
        "_CalibrationLevels": c.CalibrationSweep().levels(),
        "_ElbowSummary": elbow["summary"],
        "_ElbowSessionResult": elbow,
    }


def test_stub_typed_dicts_have_the_returned_keys():
    stub, runtime = stub_typed_dicts(), returned_dicts()
    assert set(stub) == set(runtime), "add a producer above for each TypedDict of the stub"
    wrong = {
        name: {"stub only": sorted(keys - set(runtime[name])), "runtime only": sorted(set(runtime[name]) - keys)}
        for name, keys in stub.items()
        if keys != set(runtime[name])
    }
    assert not wrong, f"update these TypedDicts in python/aanlab/_core.pyi: {wrong}"
