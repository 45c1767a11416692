"""From a run folder to the deployment policy: history → action, VecNormalize statistics folded in.

The exported ONNX file takes ``history`` float32 [batch, 10, 92] (raw, unnormalised actor observations,
oldest first) and returns ``action`` [batch, 29] in [−1, 1]; PD target = nominal pose + action_scale · a with the
run's gains (:class:`g1fall.controllers.Actuation`). The metadata carries all of that (README, "Robot-side interface").
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import zipfile
from pathlib import Path

import yaml

from g1fall.controllers import Actuation, PolicyError
from g1fall.robot import DEFAULT_POSE, JOINT_NAMES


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
    from g1fall.train import checkpoints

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


def load_run(run_dir: Path, steps: int | None = None):
    """The DeploymentPolicy of a ``g1fall train`` run folder (of its checkpoint at ``steps``, if given)."""
    from g1fall.algo import FallPPO
    from g1fall.env import HISTORY, N_OBS
    from g1fall.policy import deployment_module

    model_file, stats_file = run_files(run_dir, steps)
    try:
        model = FallPPO.load(model_file, device="cpu")
    except Exception as exc:  # a zip that is not ours, or of another SB3 algorithm
        raise PolicyError(f"cannot load '{model_file}' as a g1fall policy: {str(exc).splitlines()[0]}") from None
    space = model.observation_space
    shape = getattr(space, "spaces", {}).get("history")
    if shape is None or tuple(shape.shape) != (HISTORY, N_OBS):
        raise PolicyError(f"checkpoint '{model_file}' has observation {space}, expected history of shape "
                          f"({HISTORY}, {N_OBS})")
    obs_rms, clip = None, 10.0
    if stats_file:
        try:
            with open(stats_file, "rb") as f:
                vecnorm = pickle.load(f)
            obs_rms, clip = vecnorm.obs_rms, vecnorm.clip_obs
        except Exception as exc:  # truncated (a kill during the write) or not a VecNormalize pickle
            raise PolicyError(f"cannot load '{stats_file}' as VecNormalize statistics ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else 'no detail'}); export another "
                              "checkpoint with --steps") from None
    return deployment_module(model.policy, obs_rms=obs_rms, clip_obs=clip)


def policy_of_model(model):
    """The deployment policy of a model in training (its VecNormalize statistics folded in), as a controller."""
    from stable_baselines3.common.vec_env import VecNormalize

    from g1fall.controllers import LearnedPolicy
    from g1fall.policy import deployment_module

    venv = model.get_env()
    rms = venv.obs_rms if isinstance(venv, VecNormalize) else None
    module = deployment_module(model.policy, obs_rms=rms, clip_obs=getattr(venv, "clip_obs", 10.0))
    return LearnedPolicy.from_module(module, Actuation.from_mapping(model._g1fall_cfg.get("env", {})))


def _provenance(run_dir: Path, steps: int | None) -> dict[str, str]:
    """Where the policy came from: the model file, its env steps, the training command and reward weights."""
    out = {}
    try:
        model_file, _ = run_files(run_dir, steps)
        out["model_file"] = model_file.name
        with zipfile.ZipFile(model_file) as z:
            out["num_timesteps"] = str(json.loads(z.read("data")).get("num_timesteps", ""))
    except (PolicyError, OSError, KeyError, ValueError, zipfile.BadZipFile):
        pass
    if (run_dir / "command.txt").is_file():
        out["train_command"] = (run_dir / "command.txt").read_text().strip()
    if (run_dir / "config.yml").is_file():
        out["reward_weights"] = json.dumps(run_config(run_dir).get("reward_weights", {}))
    return out


def export(run_dir: Path, onnx_path: Path, steps: int | None = None) -> Path:
    """Write the deployment policy of ``run_dir`` (or of its checkpoint at ``steps``) as ONNX, with its
    interface and provenance in the metadata."""
    from g1fall.env import HISTORY, N_OBS
    from g1fall.policy import export_onnx

    module = load_run(run_dir, steps)
    actuation = run_actuation(run_dir)
    kp, kd = actuation.gains()
    metadata = {
        **actuation.metadata(),
        "g1fall_version": "1",
        "default_pose": json.dumps(DEFAULT_POSE.tolist()),
        "nominal_pose": json.dumps(actuation.nominal().tolist()),
        "joint_names": json.dumps(list(JOINT_NAMES)),
        "kp": json.dumps(kp.tolist()),
        "kd": json.dumps(kd.tolist()),
        "observation": "ang_vel_torso(3), pelvis_roll, pelvis_pitch, q-default(29), qd(29), last_action(29)",
        "history": str(HISTORY),
        "policy_rate_hz": "50",
        "pd_rate_hz": "200",
        **_provenance(run_dir, steps),
    }
    try:
        onnx_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = onnx_path.with_name(onnx_path.name + ".tmp")
        export_onnx(module, tmp, n_obs=N_OBS, history_len=HISTORY, metadata=metadata)
        os.replace(tmp, onnx_path)  # never a half-written policy under the final name
    except OSError as exc:
        raise PolicyError(f"cannot write '{onnx_path}': {exc.strerror or exc}") from None
    return onnx_path
