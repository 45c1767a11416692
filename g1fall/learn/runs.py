"""Reading and writing a ``g1fall train`` run folder: its checkpoints, its model and statistics files and its
resolved config, without running any code the files hold.

Layout (rl-baselines3-zoo style, ``logs/ppo/G1Fall-v0_<n>/``): ``config.yml`` (the resolved hyperparameters),
``command.txt``, ``run.json`` (the run's seed), ``checkpoints/model_<steps>_steps.zip`` with
``model_vecnormalize_<steps>_steps.npz``, ``best_model.zip`` + ``best_vecnormalize.npz`` (by the selection
evaluation, ``eval.csv``), ``final_model.zip`` + ``vecnormalize.npz``, TensorBoard events and ``progress.csv``.

A model is rebuilt from the run's ``config.yml`` and the env's spaces, and its weights are read from the zip's
``.pth`` entries (``torch.load(weights_only=True)``); of the zip's ``data`` only plain JSON values are read (step
counts), never its ``:serialized:`` (cloudpickle) entries. The VecNormalize statistics are an ``.npz`` of arrays
(:class:`Statistics`, read with ``allow_pickle=False``). Folders written before that hold the statistics as a
VecNormalize pickle (``.pkl``), which can run any code when read: those are read only with ``trust_pickle``
(the commands' ``--trust-pickle``), for files one made oneself.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import pickle
import re
import shlex
import sys
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from g1fall.bench.controllers import PolicyError
from g1fall.contract import Actuation
from g1fall.learn import config as config_mod
from g1fall.learn.algo import FallPPO
from g1fall.learn.config import TrainConfig
from g1fall.learn.env import env_spaces
from g1fall.learn.policy import ACTIVATION_FNS, ROAPolicy
from g1fall.learn.recurrent import FallLstmPolicy, FallRecurrentPPO
from g1fall.sim.files import write_atomic

STATS_SUFFIX = ".npz"
PICKLE_SUFFIX = ".pkl"  # the statistics' format before .npz: read only with trust_pickle
TRUST_PICKLE = "--trust-pickle"


def stats_file(stem: Path) -> Path | None:
    """The statistics file of ``stem`` (a path without suffix): the .npz, else an old .pkl, else None."""
    for suffix in (STATS_SUFFIX, PICKLE_SUFFIX):
        if stem.with_suffix(suffix).is_file():
            return stem.with_suffix(suffix)
    return None


def checkpoints(run_dir: Path) -> list[tuple[Path, Path, int]]:
    """(model zip, statistics file, steps) of every checkpoint with both files present, oldest first; the
    statistics file is the .npz where there is one, else the .pkl of a run written before the .npz."""
    found = []
    for z in (run_dir / "checkpoints").glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", z.name)
        stats = stats_file(z.with_name(f"model_vecnormalize_{m.group(1)}_steps")) if m else None
        if m and stats is not None:
            found.append((z, stats, int(m.group(1))))
    return sorted(found, key=lambda t: t[2])


def checkpoint_stats(run_dir: Path, steps: int) -> Path:
    """Where the statistics of the checkpoint at ``steps`` are written."""
    return run_dir / "checkpoints" / f"model_vecnormalize_{steps}_steps{STATS_SUFFIX}"


def model_data(model_file: Path) -> dict:
    """The plain JSON values of a saved SB3 model's ``data`` (step counts, hyperparameters); its serialized
    (cloudpickle) entries are left out, never decoded. :class:`PolicyError` for a file that is no such zip."""
    try:
        with zipfile.ZipFile(model_file) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, RuntimeError) as exc:
        raise PolicyError(f"cannot load '{model_file}' as a g1fall policy: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    if not isinstance(data, dict):
        raise PolicyError(f"cannot load '{model_file}' as a g1fall policy: its data is not a mapping")
    return {k: v for k, v in data.items() if not (isinstance(v, dict) and ":serialized:" in v)} | {
        k: {kk: vv for kk, vv in v.items() if not kk.startswith(":")}
        for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}


def _num_timesteps(model_file: Path) -> int | None:
    """The env steps a saved SB3 model was trained for (from the zip's ``data``), None if unreadable."""
    try:
        steps = model_data(model_file).get("num_timesteps")
    except PolicyError:
        return None
    return steps if isinstance(steps, int) and not isinstance(steps, bool) and steps >= 0 else None


def _evaluated_after_start(run_dir: Path) -> bool:
    """Whether eval.csv holds an evaluation after step 0, i.e. whether the best model was chosen by comparison."""
    try:
        with open(run_dir / "eval.csv", newline="") as f:
            return any(float(row.get("timesteps") or 0) > 0 for row in csv.DictReader(f))
    except (OSError, ValueError, csv.Error):
        return False


def run_files(run_dir: Path, steps: int | None = None) -> tuple[Path, Path | None]:
    """(model zip, statistics file or None): the checkpoint at ``steps`` env steps if given, else the best
    model if present, else the final one, else the last checkpoint.

    The best model is the best of the evaluations, the first of which is at step 0 (the untrained policy). When
    no evaluation came after step 0 (a run shorter than ``eval_every``), that "best" won no comparison: the
    final model, trained, is taken instead.
    """
    if steps is not None:
        found = {n: (z, stats) for z, stats, n in checkpoints(run_dir)}
        if steps not in found:
            have = ", ".join(str(n) for n in found) or "none"
            raise PolicyError(f"no checkpoint at {steps} steps in '{run_dir / 'checkpoints'}'; available: {have}")
        return found[steps]
    pairs = [("best_model.zip", "best_vecnormalize"), ("final_model.zip", "vecnormalize")]
    best, final = run_dir / pairs[0][0], run_dir / pairs[1][0]
    if best.is_file() and final.is_file() and _num_timesteps(best) == 0 and not _evaluated_after_start(run_dir):
        pairs.reverse()
    for model, stats in pairs:
        if (run_dir / model).is_file():
            return run_dir / model, stats_file(run_dir / stats)
    found = checkpoints(run_dir)
    if found:
        return found[-1][0], found[-1][1]
    raise PolicyError(f"no model in '{run_dir}'; expected best_model.zip, final_model.zip or checkpoints/")


# ---------------------------------------------------------------------------- VecNormalize statistics
@dataclass
class Statistics:
    """VecNormalize's running statistics and settings, as the .npz beside a model holds them: per normalised
    observation key its mean, variance and count, the return's, and clip_obs, clip_reward, gamma, epsilon,
    norm_obs, norm_reward."""

    obs: dict[str, RunningMeanStd]
    ret: RunningMeanStd
    clip_obs: float = 10.0
    clip_reward: float = 10.0
    gamma: float = 0.99
    epsilon: float = 1e-8
    norm_obs: bool = True
    norm_reward: bool = True

    @classmethod
    def of(cls, venv: VecNormalize) -> Statistics:
        obs = venv.obs_rms if isinstance(venv.obs_rms, dict) else {"obs": venv.obs_rms}
        return cls(dict(obs), venv.ret_rms, float(venv.clip_obs), float(venv.clip_reward), float(venv.gamma),
                   float(venv.epsilon), bool(venv.norm_obs), bool(venv.norm_reward))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {"format": np.array(1), "norm_obs_keys": np.array(list(self.obs), dtype=str)}
        for key, rms in self.obs.items():
            out.update({f"obs.{key}.mean": np.asarray(rms.mean), f"obs.{key}.var": np.asarray(rms.var),
                        f"obs.{key}.count": np.asarray(rms.count, dtype=np.float64)})
        out.update({"ret.mean": np.asarray(self.ret.mean), "ret.var": np.asarray(self.ret.var),
                    "ret.count": np.asarray(self.ret.count, dtype=np.float64)})
        out.update({name: np.asarray(getattr(self, name)) for name in
                    ("clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs", "norm_reward")})
        return out

    def normalize_obs(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``obs`` normalised as VecNormalize.normalize_obs does (the keys with statistics; float32)."""
        if not self.norm_obs:
            return dict(obs)
        return {k: (np.clip((v - self.obs[k].mean) / np.sqrt(self.obs[k].var + self.epsilon), -self.clip_obs,
                            self.clip_obs).astype(np.float32) if k in self.obs else v) for k, v in obs.items()}

    def vecnormalize(self, venv: VecEnv) -> VecNormalize:
        """A VecNormalize around ``venv`` that goes on from these statistics (a resumed run)."""
        norm = VecNormalize(venv, norm_obs=self.norm_obs, norm_reward=self.norm_reward, clip_obs=self.clip_obs,
                            clip_reward=self.clip_reward, gamma=self.gamma, epsilon=self.epsilon,
                            norm_obs_keys=list(self.obs))
        for key, rms in self.obs.items():
            target = norm.obs_rms[key]
            if target.mean.shape != np.shape(rms.mean):
                raise PolicyError(f"statistics of '{key}' have shape {np.shape(rms.mean)}, the env's observation "
                                  f"{target.mean.shape}")
            target.mean, target.var, target.count = np.array(rms.mean), np.array(rms.var), float(rms.count)
        norm.ret_rms.mean, norm.ret_rms.var = np.array(self.ret.mean), np.array(self.ret.var)
        norm.ret_rms.count = float(self.ret.count)
        return norm


def save_statistics(venv: VecNormalize, path: Path) -> None:
    """``venv``'s statistics as an .npz of arrays (:class:`Statistics`), written atomically."""
    _write_arrays(path, Statistics.of(venv).arrays())


def _write_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    write_atomic(path, write)


def _rms(arrays, prefix: str, path: Path) -> RunningMeanStd:
    mean, var, count = (np.asarray(arrays[f"{prefix}.{part}"]) for part in ("mean", "var", "count"))
    if mean.dtype.kind != "f" or var.shape != mean.shape or count.shape != ():
        raise PolicyError(f"bad statistics file '{path}': {prefix} mean {mean.shape} and var {var.shape} differ "
                          "or are not numbers")
    if not (np.isfinite(mean).all() and np.isfinite(var).all() and (var >= 0).all() and float(count) > 0):
        raise PolicyError(f"bad statistics file '{path}': {prefix} holds non-finite or negative values")
    rms = RunningMeanStd(shape=mean.shape)
    rms.mean, rms.var, rms.count = mean.astype(np.float64), var.astype(np.float64), float(count)
    return rms


def _read_npz(path: Path) -> Statistics:
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
        keys = [str(k) for k in arrays["norm_obs_keys"].reshape(-1)]
        scalars = {name: arrays[name].item() for name in
                   ("clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs", "norm_reward")}
        stats = Statistics({k: _rms(arrays, f"obs.{k}", path) for k in keys}, _rms(arrays, "ret", path),
                           **{k: (bool(v) if k.startswith("norm") else float(v)) for k, v in scalars.items()})
    except PolicyError:
        raise
    except Exception as exc:  # not an npz (truncated by a kill, another file), a missing key, an object array
        raise PolicyError(f"cannot load '{path}' as VecNormalize statistics ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else 'no detail'}); export another checkpoint "
                          "with --steps") from None
    if not all(np.isfinite([stats.clip_obs, stats.clip_reward, stats.gamma, stats.epsilon])) or stats.clip_obs <= 0:
        raise PolicyError(f"bad statistics file '{path}': clip_obs, clip_reward, gamma or epsilon out of range")
    return stats


def pickle_refused(path: Path) -> str:
    """The one line for a statistics pickle read without trust."""
    return (f"'{path}' holds VecNormalize statistics as a pickle (the format before .npz), which can run any code "
            f"when read; accepted: a run folder with .npz statistics, or {TRUST_PICKLE} for a folder you made "
            "yourself")


def load_statistics(path: Path, trust_pickle: bool = False,
                    warn: Callable[[str], None] | None = None) -> Statistics:
    """The statistics in ``path``: an .npz (:class:`Statistics`), or, with ``trust_pickle``, an old VecNormalize
    pickle (``warn`` gets one line; default: stderr). :class:`PolicyError` (one line) for a pickle without
    ``trust_pickle``, an unreadable file or values out of range."""
    path = Path(path)
    if path.suffix != PICKLE_SUFFIX:
        return _read_npz(path)
    if not trust_pickle:
        raise PolicyError(pickle_refused(path))
    (warn or (lambda line: print(f"warning: {line}", file=sys.stderr)))(
        f"reading '{path}' with pickle ({TRUST_PICKLE}): a pickle runs whatever code it holds; only for files "
        "you made")
    try:
        with open(path, "rb") as f:
            vecnorm = pickle.load(f)
        stats = Statistics.of(vecnorm)
    except Exception as exc:  # truncated (a kill during the write) or not a VecNormalize pickle
        raise PolicyError(f"cannot load '{path}' as VecNormalize statistics ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else 'no detail'}); export another checkpoint "
                          "with --steps") from None
    return stats


def check_trusted(files: list[Path | None], trust_pickle: bool) -> None:
    """:class:`PolicyError` (one line) where one of ``files`` is a pickle and ``trust_pickle`` is not given:
    what a command checks before it writes anything."""
    for path in files:
        if path is not None and path.suffix == PICKLE_SUFFIX and not trust_pickle:
            raise PolicyError(pickle_refused(path))


# ---------------------------------------------------------------------------- models
def make_model(cfg: TrainConfig, venv: VecEnv | None, seed: int, device: str = "cpu"
               ) -> FallPPO | FallRecurrentPPO:
    """A fresh model of ``cfg`` on ``venv`` (``algo``: FallPPO, or RecurrentPPO with :class:`FallLstmPolicy`);
    without a venv, on the spaces of ``cfg``'s env (one env: a model to load weights into and export, whose rollout
    buffer is never filled)."""
    pk = dataclasses.asdict(cfg.policy_kwargs)
    pk["activation_fn"] = ACTIVATION_FNS[pk["activation_fn"]]
    roa, lcp = cfg.roa, cfg.lcp
    if cfg.algo == "recurrent_ppo":  # the actor's arguments that are FallPPO's own (ROA, the history) do not apply
        pk = {k: pk[k] for k in ("net_arch", "activation_fn", "log_std_init")} | dataclasses.asdict(cfg.recurrent)
        model = FallRecurrentPPO(FallLstmPolicy, venv, policy_kwargs=pk, seed=seed, device=device, verbose=0,
                                 train_threads=cfg.train.learner_threads, lcp_enabled=lcp.enabled,
                                 lcp_coef=lcp.coef, lcp_subsample=lcp.subsample,
                                 _init_setup_model=venv is not None, **dataclasses.asdict(cfg.ppo))
    else:
        model = FallPPO(
            ROAPolicy, venv, policy_kwargs=pk, seed=seed, device=device, verbose=0,
            roa_enabled=roa.enabled, roa_lambda_start=roa.lambda_start, roa_lambda_end=roa.lambda_end,
            roa_delay=roa.delay, roa_ramp=roa.ramp, adaptation_lr=roa.adaptation_lr,
            estimate_every=roa.estimate_every, lcp_enabled=lcp.enabled, lcp_coef=lcp.coef,
            lcp_subsample=lcp.subsample, lcp_path=lcp.path, train_threads=cfg.train.learner_threads,
            _init_setup_model=venv is not None, **dataclasses.asdict(cfg.ppo),
        )
    if venv is None:
        model.observation_space, model.action_space = env_spaces(cfg.env.actuation)
        model.n_envs = 1
        model._setup_model()
    return model


# what a resumed model takes from its zip beyond the weights: the counters training goes on from
RESUMED_STATE = ("num_timesteps", "_n_updates", "_train_iterations", "_episode_num", "_current_progress_remaining")


def _same_policy_kwargs(data: dict, cfg: TrainConfig, model_file: Path) -> None:
    """Refuse a model whose saved policy_kwargs (their plain JSON copy) differ from the config it is rebuilt
    from: same shapes with another activation would load and act otherwise."""
    saved = data.get("policy_kwargs")
    if not isinstance(saved, dict):
        return
    ours = json.loads(json.dumps(dataclasses.asdict(cfg.policy_kwargs)))
    differ = []
    for key, theirs in saved.items():
        if key not in ours:
            continue
        if key == "activation_fn":
            same = isinstance(theirs, str) and f".{ACTIVATION_FNS[ours[key]].__name__}'" in theirs
        else:
            same = theirs == ours[key]
        if not same:
            differ.append(f"{key} {theirs} vs {ours[key]}")
    if differ:
        raise PolicyError(f"'{model_file}' was saved with other policy_kwargs than its run's config.yml "
                          f"({'; '.join(differ)}); accepted: the config.yml the run was trained with")


def load_model(model_file: Path, cfg: TrainConfig, venv: VecEnv | None = None, seed: int | None = None,
               device: str = "cpu") -> FallPPO | FallRecurrentPPO:
    """The model in ``model_file``, rebuilt from ``cfg`` (:func:`make_model`) with the zip's weights and step
    counters; nothing in the zip is unpickled. ``seed`` defaults to the one the zip records. :class:`PolicyError`
    (one line) for a zip that is not a model of ``cfg``."""
    data = model_data(model_file)
    _same_policy_kwargs(data, cfg, model_file)
    saved_seed = data.get("seed")
    if seed is None:
        seed = saved_seed if isinstance(saved_seed, int) and not isinstance(saved_seed, bool) else 0
    try:
        _, params, _ = load_from_zip_file(model_file, load_data=False, device=device)
        with warnings.catch_warnings():  # a venv of fewer envs than training's: its rollout buffer is not used here
            warnings.filterwarnings("ignore", message="You have specified a mini-batch size")
            model = make_model(cfg, venv, seed, device)
        model.set_parameters(params, exact_match=True, device=device)
    except Exception as exc:  # weights of another network, a truncated zip, an unpicklable .pth (weights_only)
        raise PolicyError(f"cannot load '{model_file}' as a g1fall policy of its run's config.yml: "
                          f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'no detail'}") from None
    for name in RESUMED_STATE:
        value = data.get(name)
        if hasattr(model, name) and isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and value >= 0:
            setattr(model, name, type(getattr(model, name))(value))
    return model


def typed_command(argv: list[str]) -> str:
    """``argv`` as the command a user types: the ``g1fall`` entry point by its name, not by the path of the
    virtual environment it ran from (command.txt, and through it an exported file's provenance, travel to other
    machines)."""
    head = "g1fall" if argv and Path(argv[0]).name == "g1fall" else (argv[0] if argv else "g1fall")
    return shlex.join([head, *argv[1:]])


def start_command(run_dir: Path) -> str | None:
    """The command that started the run: the first line of its ``command.txt`` (each resume appends one), as
    typed (:func:`typed_command`: a line written before command.txt did so names the venv's entry point by its
    path); None without the file or with an empty first line."""
    try:
        lines = (run_dir / "command.txt").read_text().splitlines()
    except OSError:
        return None
    first = lines[0].strip() if lines else ""
    if not first:
        return None
    head, sep, rest = first.partition(" ")
    return f"g1fall{sep}{rest}" if Path(head).name == "g1fall" else first


def curriculum_p_at(run_dir: Path, steps: int) -> float | None:
    """From the run's progress logs (``progress.csv`` and a resume's ``progress_<steps>.csv``): the curriculum's p
    of the last rollout logged at or before ``steps`` (set at the rollout's start: the p the checkpoint at
    ``steps`` last trained under), None where none is logged. Rows logged after ``steps`` do not count, so a
    resume leaves the value of an earlier checkpoint as it was."""
    p_at: tuple[int, float] | None = None
    for f in sorted(run_dir.glob("progress*.csv")):
        try:
            with open(f, newline="") as fh:
                rows = list(csv.DictReader(fh))
        except (OSError, csv.Error, UnicodeDecodeError):
            continue
        for row in rows:
            try:
                t = int(float(row.get("time/total_timesteps") or "nan"))
            except ValueError:
                continue
            p = row.get("curriculum/p")
            if p and t <= steps and (p_at is None or t >= p_at[0]):
                p_at = (t, float(p))
    return None if p_at is None else p_at[1]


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


def run_train_config(run_dir: Path) -> TrainConfig:
    """The run's config.yml as a :class:`TrainConfig` (what its models are rebuilt from), the defaults
    (hyperparams/ppo.yml) without one; :class:`PolicyError` (one line) for one the schema refuses."""
    cfg_file = run_dir / "config.yml"
    run_config(run_dir)  # its one-line refusal of a file that is no such YAML
    try:
        return config_mod.load(cfg_file if cfg_file.is_file() else None)
    except config_mod.ConfigError as exc:
        raise PolicyError(f"cannot read '{cfg_file}' ({exc}); accepted: the config.yml that g1fall train "
                          "writes") from None


def convert_statistics(run_dir: Path, warn: Callable[[str], None] | None = None) -> list[Path]:
    """Write the .npz beside every statistics pickle of ``run_dir`` that has none (best, final and checkpoints),
    reading the pickles with trust: for a run folder one made oneself, written before the .npz. Returns the files
    written; the pickles stay (delete them once the .npz files are in place)."""
    stems = [run_dir / "best_vecnormalize", run_dir / "vecnormalize",
             *(p.with_suffix("") for p in (run_dir / "checkpoints").glob(f"model_vecnormalize_*_steps{PICKLE_SUFFIX}"))]
    written = []
    for stem in stems:
        pkl, npz = stem.with_suffix(PICKLE_SUFFIX), stem.with_suffix(STATS_SUFFIX)
        if pkl.is_file() and not npz.is_file():
            _write_arrays(npz, load_statistics(pkl, trust_pickle=True, warn=warn).arrays())
            written.append(npz)
    return written
