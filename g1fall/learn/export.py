"""From a trained model to the deployment policy: history → action, VecNormalize statistics folded in.

The exported ONNX file takes ``history`` float32 [batch, 10, 92] (raw, unnormalised actor observations,
oldest first) and returns ``action`` [batch, 29] in [−1, 1]; PD target = nominal pose + action_scale · a with the
run's gains (:class:`g1fall.contract.Actuation`). The metadata carries all of that (:func:`g1fall.contract.onnx_metadata`;
README, "Robot-side interface"). The benchmark evaluates such files only: a run folder is exported first. A file
may carry a second network, for actuator faults (:data:`g1fall.contract.FAULT_OUTPUT`): :func:`export`'s ``fault``.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace

import onnx
import torch
from stable_baselines3.common.vec_env import VecNormalize

from g1fall.bench.controllers import LearnedPolicy, PolicyError
from g1fall.bench.detector import RELEASE_FILE, DetectorConfig, as_dict
from g1fall.bench.detector import load_config as load_detector_config
from g1fall.contract import (
    FAULT_OUTPUT,
    HISTORY,
    N_OBS,
    ONNX_INPUT,
    RECURRENT_INPUTS,
    RECURRENT_OUTPUTS,
    Actuation,
    FaultGate,
    gate_metadata,
    onnx_metadata,
)
from g1fall.learn.algo import FallPPO
from g1fall.learn.policy import DeploymentPolicy, ROAPolicy, deployment_module
from g1fall.learn.recurrent import FallLstmPolicy, FallRecurrentPPO, RecurrentDeployment, recurrent_deployment
from g1fall.learn.runs import (
    check_trusted,
    curriculum_p_at,
    load_model,
    load_statistics,
    model_data,
    run_actuation,
    run_config,
    run_files,
    run_train_config,
    start_command,
    write_atomic,
)

Deployment = DeploymentPolicy | RecurrentDeployment  # history → action, or (history, h, c) → (action, h, c)


def deployment_network(policy: ROAPolicy | FallLstmPolicy, obs_rms: dict | None = None,
                       clip_obs: float = 10.0) -> Deployment:
    """The deployment network of a trained policy of either algorithm, VecNormalize's ``obs_rms`` folded in."""
    if isinstance(policy, FallLstmPolicy):
        return recurrent_deployment(policy, obs_rms=obs_rms, clip_obs=clip_obs)
    return deployment_module(policy, obs_rms=obs_rms, clip_obs=clip_obs)


def _load_checkpoint(run_dir: Path, steps: int | None, trust_pickle: bool = False,
                     warn: Callable[[str], None] | None = None
                     ) -> tuple[FallPPO | FallRecurrentPPO, dict | None, float]:
    """(model, VecNormalize's ``obs_rms`` or None, clip_obs) of the run's checkpoint at ``steps`` (default: best),
    rebuilt from the run's config.yml and its weights (:func:`~g1fall.learn.runs.load_model`): no code the files
    hold runs. An old statistics pickle is read only with ``trust_pickle``."""
    model_file, stats_file = run_files(run_dir, steps)
    check_trusted([stats_file], trust_pickle)
    model = load_model(model_file, run_train_config(run_dir))
    space = model.observation_space
    shape = getattr(space, "spaces", {}).get("history")
    if shape is None or tuple(shape.shape) != (HISTORY, N_OBS):
        raise PolicyError(f"checkpoint '{model_file}' has observation {space}, expected history of shape "
                          f"({HISTORY}, {N_OBS})")
    obs_rms, clip = None, 10.0
    if stats_file:
        stats = load_statistics(stats_file, trust_pickle, warn)
        missing = [key for key in ("obs", "history") if key not in stats.obs]
        if missing:
            raise PolicyError(f"bad statistics file '{stats_file}': no statistics of {', '.join(missing)}")
        obs_rms, clip = stats.obs, stats.clip_obs
    return model, obs_rms, clip


def _stats_files(sources: list[tuple[Path, int | None]]) -> list[Path | None]:
    """The statistics files of (run folder, steps) pairs that name one (the loaders refuse the others)."""
    found = []
    for run_dir, steps in sources:
        try:
            found.append(run_files(run_dir, steps)[1])
        except PolicyError:
            pass
    return found


def load_run(run_dir: Path, steps: int | None = None, trust_pickle: bool = False,
             warn: Callable[[str], None] | None = None) -> Deployment:
    """The deployment network of a ``g1fall train`` run folder (of its checkpoint at ``steps``, if given); an old
    statistics pickle only with ``trust_pickle`` (``warn`` gets one line)."""
    model, obs_rms, clip = _load_checkpoint(run_dir, steps, trust_pickle, warn)
    return deployment_network(model.policy, obs_rms=obs_rms, clip_obs=clip)


def load_average(run_dir: Path, steps: list[int], trust_pickle: bool = False,
                 warn: Callable[[str], None] | None = None) -> Deployment:
    """The deployment network whose weights, and observation statistics, are the uniform average of the run's
    checkpoints at ``steps`` (stochastic weight averaging, Izmailov et al. 2018): late checkpoints of one run lie
    in one basin, and their mean is meant to smooth the noise between them (the average of four late checkpoints
    of one run landed between them). The statistics are averaged too (after millions of steps they barely move, so each
    checkpoint's network sees nearly the same scaling)."""
    if len(set(steps)) < 2:
        raise PolicyError(f"bad --average '{','.join(map(str, steps))}'; accepted: two or more distinct checkpoint "
                          "steps, e.g. 1000000,1500000")
    check_trusted([run_files(run_dir, n)[1] for n in steps], trust_pickle)
    loaded = [_load_checkpoint(run_dir, n, trust_pickle, warn) for n in steps]
    if len({rms is None for _, rms, _ in loaded}) > 1:  # some with statistics, some without
        raise PolicyError(f"checkpoints {steps} of '{run_dir}' do not all have VecNormalize statistics")
    states = [model.policy.state_dict() for model, _, _ in loaded]
    mean = {k: sum(s[k] for s in states) / len(states) if states[0][k].is_floating_point() else states[-1][k]
            for k in states[0]}
    policy = loaded[-1][0].policy
    policy.load_state_dict(mean)
    obs_rms = None
    if loaded[0][1] is not None:
        obs_rms = {key: SimpleNamespace(mean=sum(r[key].mean for _, r, _ in loaded) / len(loaded),
                                        var=sum(r[key].var for _, r, _ in loaded) / len(loaded))
                   for key in loaded[0][1]}
    return deployment_network(policy, obs_rms=obs_rms, clip_obs=loaded[-1][2])


def controller_of_module(module: torch.nn.Module, actuation: Actuation = Actuation()) -> LearnedPolicy:
    """An in-memory deployment module as a benchmark controller (training's selection and tuning's trials:
    no file is written for every evaluation); a recurrent one carries its state and resets it at every takeover,
    as the exported file's runtime does."""
    module.eval()
    if isinstance(module, RecurrentDeployment):
        state = list(module.initial_state())

        def step(history):
            with torch.no_grad():
                action, state[0], state[1] = module(torch.as_tensor(history), *state)
            return action.numpy()[0].astype("float64")

        def reset() -> None:
            state[:] = module.initial_state()

        return LearnedPolicy(step, actuation, reset_state=reset)

    def run(history):
        with torch.no_grad():
            return module(torch.as_tensor(history)).numpy()[0].astype("float64")

    return LearnedPolicy(run, actuation)


def policy_of_model(model: FallPPO | FallRecurrentPPO, actuation: Actuation) -> LearnedPolicy:
    """The deployment policy of a model in training (its VecNormalize statistics folded in), as a controller
    with the run's action mapping."""
    venv = model.get_env()
    rms = venv.obs_rms if isinstance(venv, VecNormalize) else None
    module = deployment_network(model.policy, obs_rms=rms, clip_obs=getattr(venv, "clip_obs", 10.0))
    return controller_of_module(module, actuation)


class TwoNetworks(torch.nn.Module):
    """Two deployment networks on one history, exported as one graph with two outputs: (``action``, the push
    network's; :data:`~g1fall.contract.FAULT_OUTPUT`, the fault network's). One file, one input, one history
    buffer on the robot: the runtime reads the second output once an actuator has failed."""

    def __init__(self, push: torch.nn.Module, fault: torch.nn.Module):
        super().__init__()
        self.push, self.fault = push, fault

    def forward(self, history: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.push(history), self.fault(history)


def export_onnx(
    module: torch.nn.Module, path: str | Path, n_obs: int, history_len: int = 10, metadata: dict[str, str] | None = None,
    outputs: tuple[str, ...] = ("action",),
) -> Path:
    """Export a deployment network to ONNX (input ``history`` (B, H, n_obs), output ``action``; a module that
    returns several actions: one output each, named by ``outputs``), with metadata. A recurrent network
    (:class:`~g1fall.learn.recurrent.RecurrentDeployment`) takes its state h, c beside the history and returns the
    next one after the action (:class:`~g1fall.contract.RecurrentState`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    args: tuple[torch.Tensor, ...] = (torch.zeros(1, history_len, n_obs, dtype=torch.float32),)
    inputs, names, axes = [ONNX_INPUT], list(outputs), {ONNX_INPUT: {0: "batch"}, **{n: {0: "batch"} for n in outputs}}
    if isinstance(module, RecurrentDeployment):
        args += module.initial_state()
        inputs += RECURRENT_INPUTS
        names += RECURRENT_OUTPUTS
        axes.update({name: {1: "batch"} for name in (*RECURRENT_INPUTS, *RECURRENT_OUTPUTS)})
    # The legacy (TorchScript) exporter is deprecated but dependency-free and exact for this small MLP/conv/LSTM net.
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        # the LSTM's notes on tracing its size checks and on batch sizes other than the example's (the state's
        # batch axis is dynamic, and the equivalence over batches is tested)
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(
            module.eval(),
            args,
            str(path),
            input_names=inputs,
            output_names=names,
            dynamic_axes=axes,
            opset_version=17,
            dynamo=False,
        )
    if metadata:
        model = onnx.load(str(path))
        for key, value in metadata.items():
            entry = model.metadata_props.add()
            entry.key, entry.value = str(key), str(value)
        onnx.save(model, str(path))
    return path


def _provenance(run_dir: Path, steps: int | None) -> dict[str, str]:
    """Where the policy came from: the model file, its env steps, the curriculum's p at that step
    (:func:`curriculum_p_at`), the env steps the run trained in all once it ended (its final model's; absent while
    it runs), the command that started the run and its reward weights. Not the resumes appended to
    ``command.txt``: they would make the same checkpoint export to a different file each time its run is resumed
    (and a screen's ``--resume`` refuse the new hash)."""
    out = {}
    try:
        model_file, _ = run_files(run_dir, steps)
        out["model_file"] = model_file.name
        num_timesteps = model_data(model_file).get("num_timesteps", "")
        out["num_timesteps"] = str(num_timesteps)
        if isinstance(num_timesteps, int) and (p := curriculum_p_at(run_dir, num_timesteps)) is not None:
            out["curriculum_p"] = f"{p:g}"
    except PolicyError:
        pass
    final = run_dir / "final_model.zip"  # written when the run ends (again only if it is extended past its end)
    try:
        if final.is_file() and isinstance(total := model_data(final).get("num_timesteps"), int):
            out["run_timesteps"] = str(total)
    except PolicyError:
        pass
    command = start_command(run_dir)
    if command:
        out["train_command"] = command
    if (run_dir / "config.yml").is_file():
        out["reward_weights"] = json.dumps(run_config(run_dir).get("reward_weights", {}))
    return out


def export(
    run_dir: Path, onnx_path: Path, steps: int | None = None, average: list[int] | None = None,
    hold_gate: tuple[FaultGate, DetectorConfig] | None = None, fault: tuple[Path, int | None] | None = None,
    trust_pickle: bool = False, warn: Callable[[str], None] | None = None,
) -> Path:
    """Write the deployment policy of ``run_dir`` (or of its checkpoint at ``steps``, or the average of its
    checkpoints at ``average``: :func:`load_average`) as ONNX, with its interface and provenance in the metadata;
    with ``hold_gate`` (a gate and the rule that ends its hold: :func:`g1fall.bench.detector.load_gate`) the file
    carries both. With ``fault`` (a run folder and its checkpoint's steps, None: its best model) the file carries
    that run's network too, as the fault network (:class:`TwoNetworks`): the action once an actuator has failed,
    whatever the gate's route; both runs must map actions alike (one :class:`Actuation` per file). Nothing the
    run folders hold is unpickled, but old statistics pickles with ``trust_pickle`` (``warn`` gets a line each):
    without it, such a folder is refused before anything is read or written."""
    sources = [(run_dir, n) for n in average] if average else [(run_dir, steps)]
    check_trusted(_stats_files(sources + ([fault] if fault is not None else [])), trust_pickle)
    if average:
        module = load_average(run_dir, average, trust_pickle, warn)
        provenance = {**_provenance(run_dir, max(average)), "averaged_checkpoints": ",".join(map(str, average))}
    else:
        module = load_run(run_dir, steps, trust_pickle, warn)
        provenance = _provenance(run_dir, steps)
    actuation = run_actuation(run_dir)
    if hold_gate is not None and actuation.has_hold:
        raise PolicyError(f"run '{run_dir}' has a hold action (env.leg_gain_max {actuation.leg_gain_max:g}); a "
                          "hold gate is for policies without one; accepted: no --hold-gate for this run")
    recurrent = module.state if isinstance(module, RecurrentDeployment) else None
    metadata = {**onnx_metadata(actuation, recurrent), **provenance}
    if actuation.releases_by_rule:  # the rule a robot-side runtime applies after the hold window
        metadata["hold_release_rule"] = json.dumps(as_dict(load_detector_config(RELEASE_FILE)))
    if hold_gate is not None:  # the gate, its release rule and the hold's command
        metadata.update(gate_metadata(hold_gate[0], as_dict(hold_gate[1])))
    outputs: tuple[str, ...] = ("action",)
    if fault is not None:
        fault_dir, fault_steps = fault
        if recurrent is not None:
            raise PolicyError(f"run '{run_dir}' is recurrent (algo recurrent_ppo); a fault network is for policies "
                              "of one input, the history; accepted: no --fault-run for this run")
        if actuation.has_hold:
            raise PolicyError(f"run '{run_dir}' has a hold action (env.leg_gain_max {actuation.leg_gain_max:g}); a "
                              "fault network is for policies without one; accepted: no fault network for this run")
        fault_actuation = run_actuation(fault_dir)
        if fault_actuation != actuation:
            ours, theirs = asdict(actuation), asdict(fault_actuation)
            differ = ", ".join(f"{k} {ours[k]:g} vs {theirs[k]:g}" for k in ours if ours[k] != theirs[k])
            raise PolicyError(f"fault run '{fault_dir}' maps actions otherwise than '{run_dir}' ({differ}); "
                              "accepted: a fault network with the same action mapping (env keys)")
        fault_module = load_run(fault_dir, fault_steps, trust_pickle, warn)
        if isinstance(fault_module, RecurrentDeployment):
            raise PolicyError(f"fault run '{fault_dir}' is recurrent (algo recurrent_ppo); accepted: a fault network "
                              "of one input, the history (algo fall_ppo)")
        module = TwoNetworks(module, fault_module)
        outputs = ("action", FAULT_OUTPUT)
        metadata["fault_output"] = FAULT_OUTPUT
        metadata.update({f"fault_{key}": value for key, value in _provenance(fault_dir, fault_steps).items()})
    try:
        onnx_path.parent.mkdir(parents=True, exist_ok=True)
        # never a half-written policy under the final name
        write_atomic(onnx_path, lambda tmp: export_onnx(module, tmp, n_obs=N_OBS, history_len=HISTORY,
                                                        metadata=metadata, outputs=outputs))
    except OSError as exc:
        raise PolicyError(f"cannot write '{onnx_path}': {exc.strerror or exc}") from None
    return onnx_path
