"""From a run folder to the deployment policy: history → action, VecNormalize statistics folded in.

The exported ONNX file takes ``history`` float32 [batch, 10, 92] (raw, unnormalised actor observations,
oldest first) and returns ``action`` [batch, 29] in [−1, 1]; PD target = nominal pose + action_scale · a with the
run's gains (:class:`g1fall.controllers.Actuation`). The metadata carries all of that (README, "Robot-side interface").
"""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import yaml

from g1fall.controllers import Actuation, PolicyError
from g1fall.robot import DEFAULT_POSE, JOINT_NAMES


def run_files(run_dir: Path, steps: int | None = None) -> tuple[Path, Path | None]:
    """(model zip, VecNormalize pkl or None): the checkpoint at ``steps`` env steps if given, else the best
    model if present, else the final one, else the last checkpoint."""
    from g1fall.train import checkpoints

    if steps is not None:
        found = {n: (z, pkl) for z, pkl, n in checkpoints(run_dir)}
        if steps not in found:
            have = ", ".join(str(n) for n in found) or "none"
            raise PolicyError(f"no checkpoint at {steps} steps in '{run_dir / 'checkpoints'}'; available: {have}")
        return found[steps]
    for model, stats in (("best_model.zip", "best_vecnormalize.pkl"), ("final_model.zip", "vecnormalize.pkl")):
        if (run_dir / model).is_file():
            return run_dir / model, (run_dir / stats) if (run_dir / stats).is_file() else None
    found = checkpoints(run_dir)
    if found:
        return found[-1][0], found[-1][1]
    raise PolicyError(f"no model in '{run_dir}'; expected best_model.zip, final_model.zip or checkpoints/")


def run_actuation(run_dir: Path) -> Actuation:
    """The run's action → PD mapping (its ``env:`` block), or the defaults without a config."""
    cfg_file = run_dir / "config.yml"
    if not cfg_file.is_file():
        return Actuation()
    cfg = next(iter(yaml.safe_load(cfg_file.read_text()).values()))
    return Actuation.from_mapping(cfg.get("env", {}))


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
        with open(stats_file, "rb") as f:
            vecnorm = pickle.load(f)
        obs_rms, clip = vecnorm.obs_rms, vecnorm.clip_obs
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
        cfg = next(iter(yaml.safe_load((run_dir / "config.yml").read_text()).values()))
        out["reward_weights"] = json.dumps(cfg.get("reward_weights", {}))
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
    onnx_path.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(module, onnx_path, n_obs=N_OBS, history_len=HISTORY, metadata=metadata)
    return onnx_path
