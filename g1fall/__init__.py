"""g1fall: a MuJoCo fall-protection benchmark and training stack for the Unitree G1.

The package has four floors; each imports only from those below it (``tests/test_architecture.py``):

- ``g1fall.sim``: the simulated world (assets, the G1 model, the PD law, pushes, failures, physics shifts);
- ``g1fall.contract``: the observation/action contract a robot-side runtime must reproduce;
- ``g1fall.bench``: scenarios, metrics, the controllers under test, the rollout loop, the benchmark, the fall
  detector, reports and videos (no torch, no SB3; learned policies are ONNX files);
- ``g1fall.learn``: the training env, rewards, curriculum, policy, PPO, vec env, config, run folders, export and
  tuning (it selects checkpoints and scores trials with the benchmark).

``import g1fall`` registers the training env with gymnasium (``gymnasium.make("G1Fall-v0")``), as users of
gymnasium packages expect; the env module itself (MuJoCo, the walker) is imported only when an env is made.
"""

import importlib
import sys
import types

from g1fall.learn import ENV_ID  # noqa: F401  (defines and registers the training env's id, lazily)

# The policy class's module before the package had floors: SB3 model zips pickle the class by module path, and the
# base checkpoint of the shipped lineage (the one fine-tunes resume from) names ``g1fall.policy.ROAPolicy``. That one
# name stays valid, resolving on first use to ``g1fall.learn.policy`` (nothing heavy is imported before).
MOVED = {"policy": "learn.policy"}


class _Moved(types.ModuleType):
    """``g1fall.<old>``: attribute access goes to ``g1fall.<new>`` (imported then)."""

    def __init__(self, old: str, new: str):
        super().__init__(f"{__name__}.{old}", f"moved to {__name__}.{new}")
        self.__dict__["_target"] = f"{__name__}.{new}"

    def __getattr__(self, attr: str):
        if attr.startswith("__"):  # inspect, pickle and copy probe dunders of every module: no import for those
            raise AttributeError(attr)
        return getattr(importlib.import_module(self.__dict__["_target"]), attr)

    def __dir__(self) -> list[str]:
        return dir(importlib.import_module(self.__dict__["_target"]))


for _old, _new in MOVED.items():
    globals()[_old] = sys.modules.setdefault(f"{__name__}.{_old}", _Moved(_old, _new))
