"""Reading a ``g1fall train`` run folder: its checkpoints, its model files and its resolved config.

Layout (rl-baselines3-zoo style, ``logs/ppo/G1Fall-v0_<n>/``): ``config.yml`` (the resolved hyperparameters),
``command.txt``, ``run.json`` (the run's seed), ``checkpoints/model_<steps>_steps.zip`` with
``model_vecnormalize_<steps>_steps.pkl``, ``best_model.zip`` + ``best_vecnormalize.pkl`` (by the selection
evaluation, ``eval.csv``), ``final_model.zip`` + ``vecnormalize.pkl``, TensorBoard events and ``progress.csv``.
"""

from __future__ import annotations

import csv
import json
import os
import re
import zipfile
from collections.abc import Callable
from pathlib import Path

import yaml

from g1fall.bench.controllers import PolicyError
from g1fall.contract import Actuation


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write`` to a temporary file beside ``path``, then rename it: ``path`` is complete or absent, never
    truncated (what a kill during a write would otherwise leave). The temporary name holds the process id, so
    that several processes may rewrite one file (a study's workers)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def checkpoints(run_dir: Path) -> list[tuple[Path, Path, int]]:
    """(model zip, VecNormalize pkl, steps) of every checkpoint with both files present, oldest first."""
    found = []
    for z in (run_dir / "checkpoints").glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", z.name)
        pkl = z.with_name(f"model_vecnormalize_{m.group(1)}_steps.pkl") if m else None
        if m and pkl.is_file():
            found.append((z, pkl, int(m.group(1))))
    return sorted(found, key=lambda t: t[2])


def _num_timesteps(model_file: Path) -> int | None:
    """The env steps a saved SB3 model was trained for (from the zip's ``data``), None if unreadable."""
    try:
        with zipfile.ZipFile(model_file) as z:
            return int(json.loads(z.read("data")).get("num_timesteps"))
    except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile):
        return None


def _evaluated_after_start(run_dir: Path) -> bool:
    """Whether eval.csv holds an evaluation after step 0, i.e. whether the best model was chosen by comparison."""
    try:
        with open(run_dir / "eval.csv", newline="") as f:
            return any(float(row.get("timesteps") or 0) > 0 for row in csv.DictReader(f))
    except (OSError, ValueError, csv.Error):
        return False


def run_files(run_dir: Path, steps: int | None = None) -> tuple[Path, Path | None]:
    """(model zip, VecNormalize pkl or None): the checkpoint at ``steps`` env steps if given, else the best
    model if present, else the final one, else the last checkpoint.

    The best model is the best of the evaluations, the first of which is at step 0 (the untrained policy). When
    no evaluation came after step 0 (a run shorter than ``eval_every``), that "best" won no comparison: the
    final model, trained, is taken instead.
    """
    if steps is not None:
        found = {n: (z, pkl) for z, pkl, n in checkpoints(run_dir)}
        if steps not in found:
            have = ", ".join(str(n) for n in found) or "none"
            raise PolicyError(f"no checkpoint at {steps} steps in '{run_dir / 'checkpoints'}'; available: {have}")
        return found[steps]
    pairs = [("best_model.zip", "best_vecnormalize.pkl"), ("final_model.zip", "vecnormalize.pkl")]
    best, final = run_dir / pairs[0][0], run_dir / pairs[1][0]
    if best.is_file() and final.is_file() and _num_timesteps(best) == 0 and not _evaluated_after_start(run_dir):
        pairs.reverse()
    for model, stats in pairs:
        if (run_dir / model).is_file():
            return run_dir / model, (run_dir / stats) if (run_dir / stats).is_file() else None
    found = checkpoints(run_dir)
    if found:
        return found[-1][0], found[-1][1]
    raise PolicyError(f"no model in '{run_dir}'; expected best_model.zip, final_model.zip or checkpoints/")


def start_command(run_dir: Path) -> str | None:
    """The command that started the run: the first line of its ``command.txt`` (each resume appends one), None
    without the file or with an empty first line."""
    try:
        lines = (run_dir / "command.txt").read_text().splitlines()
    except OSError:
        return None
    return (lines[0].strip() or None) if lines else None


def run_config(run_dir: Path) -> dict:
    """The run's resolved hyperparameters (its config.yml's one block), {} without the file; :class:`PolicyError`
    (one line) for a file that is not such YAML."""
    cfg_file = run_dir / "config.yml"
    if not cfg_file.is_file():
        return {}
    try:
        data = yaml.safe_load(cfg_file.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise PolicyError(f"cannot read '{cfg_file}' ({str(exc).splitlines()[0]}); accepted: the config.yml that "
                          "g1fall train writes") from None
    cfg = next(iter(data.values()), None) if isinstance(data, dict) and len(data) == 1 else None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("env", {}), dict):
        raise PolicyError(f"bad '{cfg_file}': expected one block of hyperparameters (G1Fall-v0: ...), as g1fall "
                          "train writes it")
    return cfg


def run_actuation(run_dir: Path) -> Actuation:
    """The run's action → PD mapping (its ``env:`` block), or the defaults without a config."""
    try:
        return Actuation.from_mapping(run_config(run_dir).get("env", {}))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, PolicyError):
            raise
        raise PolicyError(f"bad env block in '{run_dir / 'config.yml'}' ({exc}); accepted: numbers") from None
