"""The package's floors: each module imports only from its own floor and those below it.

sim (0) → contract (1) → bench (2) → learn (3), and robot (3) beside learn (the robot-side runtime and the sim bridge,
which never import the learning stack); the command line (``cli/``) stands on all of them. ``bench``
never loads torch or stable-baselines3, and no module imports a package module inside a function (an import
there used to close the circles this layout removed).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import g1fall

PACKAGE = Path(g1fall.__file__).parent
FLOORS = {"sim": 0, "contract": 1, "bench": 2, "learn": 3, "robot": 3}


def floor_of(module: str) -> int | None:
    """The floor of ``g1fall.<part>...``; None for ``g1fall`` itself (the package's __init__)."""
    parts = module.split(".")
    if parts[0] != "g1fall" or len(parts) == 1:
        return None
    if parts[1] not in FLOORS:
        raise AssertionError(f"{module}: not on any floor (sim, contract, bench, learn)")
    return FLOORS[parts[1]]


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    return ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)


def package_imports(tree: ast.AST, module: str) -> list[tuple[int, str, bool]]:
    """(line, imported g1fall module, whether inside a function) of every import of the package."""
    found = []
    in_function: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            in_function |= {id(sub) for sub in ast.walk(node) if sub is not node}
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = module.split(".")[: -node.level] if not module.endswith("__init__") else module.split(".")
                names = [".".join(base + ([node.module] if node.module else []))]
            elif node.module:
                # ``from g1fall.bench import benchmark`` imports the module g1fall.bench.benchmark
                names = [f"{node.module}.{a.name}" if node.module in ("g1fall", "g1fall.sim", "g1fall.bench",
                                                                         "g1fall.learn", "g1fall.robot") else node.module
                         for a in node.names]
        for name in names:
            if name == "g1fall" or name.startswith("g1fall."):
                found.append((node.lineno, name, id(node) in in_function))
    return found


def modules() -> list[tuple[str, str]]:
    """(module name, source) of every module of the package but its __init__ (which imports nothing of it)."""
    return [(module_name(p), p.read_text()) for p in sorted(PACKAGE.rglob("*.py")) if p != PACKAGE / "__init__.py"]


def violations(sources: list[tuple[str, str]]) -> list[str]:
    out = []
    for module, source in sources:
        mine = floor_of(module)
        for line, name, local in package_imports(ast.parse(source), module):
            theirs = floor_of(name) if name.split(".")[1] in FLOORS else None
            where = f"{module}:{line}"
            if local:
                out.append(f"{where}: function-local import of {name}")
            if theirs is None:
                out.append(f"{where}: imports {name}, which is on no floor (old module path?)")
            elif {module.split(".")[1], name.split(".")[1]} == {"learn", "robot"}:
                out.append(f"{where}: {module} imports {name}: learn and robot stand beside each other")
            elif theirs > mine:
                out.append(f"{where}: {module} (floor {mine}) imports {name} (floor {theirs}), above it")
    return out


def test_every_module_imports_only_its_floor_and_below():
    assert violations(modules()) == []


def test_the_check_fails_on_an_upward_import():
    """The check is not vacuous: the old layout's loop (a controller reading the training env's observation,
    bench → learn), a function-local import and an old top-level module path are all reported."""
    probe = ("from g1fall.learn.env import G1FallEnv\nfrom g1fall import controllers\n"
             "from g1fall.learn import env\n\n\n"
             "def f():\n    from g1fall.sim import robot\n")
    found = violations([("g1fall.bench.probe", probe)])
    assert violations([("g1fall.robot.probe", "from g1fall.learn import env\n")]) == [
        "g1fall.robot.probe:1: g1fall.robot.probe imports g1fall.learn.env: learn and robot stand beside each other"]
    assert any("g1fall.controllers, which is on no floor" in v for v in found)
    assert any("floor 2) imports g1fall.learn.env (floor 3)" in v for v in found)
    assert any("function-local import of g1fall.sim.robot" in v for v in found)


def test_bench_loads_no_torch_and_no_sb3():
    """The benchmark, its report, videos and detector run without the learning stack: learned policies are
    ONNX files."""
    code = ("import sys\nimport g1fall.bench.benchmark, g1fall.bench.report, g1fall.bench.render, g1fall.bench.deploy, "
            "g1fall.bench.rollout, g1fall.contract, g1fall.robot.runtime, g1fall.robot.bridge\n"
            "print(sorted(m for m in ('torch', 'stable_baselines3', 'sb3_contrib', 'optuna') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_the_policy_class_old_module_path_resolves_and_no_other():
    """``g1fall.policy`` (where the policy class lived before the floors) is the one old module path kept: checkpoints
    pickled then name it. The other old top-level modules are gone; ``g1fall.robot`` is now the robot-side package
    (g1fall deploy), which has nothing of the old module (the simulated robot, now ``g1fall.sim.robot``)."""
    import importlib

    from g1fall.learn.policy import ROAPolicy

    assert importlib.import_module("g1fall.policy").ROAPolicy is ROAPolicy
    for old in ("g1fall.benchmark", "g1fall.controllers", "g1fall.env"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(old)
    robot = importlib.import_module("g1fall.robot")
    assert robot.__path__ and not hasattr(robot, "World")


def _pickled_before_the_floors(model_zip: Path, out: Path) -> None:
    """``model_zip`` with its policy class pickled under the module path it had before the floors."""
    import base64
    import json
    import pickle
    import zipfile

    from g1fall.learn.policy import ROAPolicy

    with zipfile.ZipFile(model_zip) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            payload = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(payload)
                # protocol 2 names the class as text: "c<module>\n<name>\n"
                old = pickle.dumps(ROAPolicy, protocol=2).replace(b"cg1fall.learn.policy\n", b"cg1fall.policy\n")
                assert b"cg1fall.policy\nROAPolicy" in old
                data["policy_class"].update({":serialized:": base64.b64encode(old).decode(), "__module__": "g1fall.policy"})
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)


def test_a_checkpoint_pickled_before_the_floors_loads(tiny_runs, tmp_path, monkeypatch):
    """A checkpoint whose policy class is pickled as ``g1fall.policy.ROAPolicy`` (as the shipped lineage's base is)
    loads and acts as the same checkpoint pickled today. g1fall's loader rebuilds the model from config.yml and
    never unpickles that class, so it loads without the alias too; SB3's own ``FallPPO.load``, which unpickles it,
    needs the alias."""
    import shutil

    import numpy as np
    import torch

    from g1fall.contract import HISTORY, N_OBS
    from g1fall.learn.export import load_run

    run = tmp_path / "run"
    shutil.copytree(tiny_runs["push"], run)
    ckpt = run / "checkpoints" / "model_256_steps.zip"
    _pickled_before_the_floors(tiny_runs["push"] / "checkpoints" / ckpt.name, ckpt)
    history = torch.as_tensor(np.random.default_rng(0).normal(size=(1, HISTORY, N_OBS)), dtype=torch.float32)
    with torch.no_grad():
        old, new = load_run(run, 256)(history).numpy(), load_run(tiny_runs["push"], 256)(history).numpy()
    assert old.shape == (1, 29) and np.isfinite(old).all() and (np.abs(old) <= 1).all()
    np.testing.assert_array_equal(old, new)
    from g1fall.learn.algo import FallPPO

    assert FallPPO.load(ckpt, device="cpu").policy_class.__name__ == "ROAPolicy"
    monkeypatch.delitem(sys.modules, "g1fall.policy")
    monkeypatch.delattr(g1fall, "policy")
    with torch.no_grad():
        np.testing.assert_array_equal(load_run(run, 256)(history).numpy(), new)
    with pytest.raises(ImportError):
        FallPPO.load(ckpt, device="cpu")
