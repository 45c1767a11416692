"""The LSTM policy's update, old and new paths side by side on one collected rollout (hyperparams/recurrent.yml's
sizes: 16 envs × 256 steps, 1,024-sample minibatches, 5 epochs, hidden 256):

- sb3-contrib's RecurrentPPO.train with its per-tick LSTM loop (the old path) against the same update with
  FallLstmPolicy's one-call pass (the rollout buffer cuts sequences at episode starts, so a reset only ever falls
  on a sequence's first tick);
- the LCP update (FallRecurrentPPO._train_update) with the per-tick loops (the LSTM pass and the states before
  each tick) against the one-call paths.

Each pair starts from the same parameters, optimiser state and minibatch order, so their parameters after the
update must agree (printed: the largest difference); the times are printed as ratios, ABAB over ``--rounds``.

    python benchmarks/lstm_update.py [--rounds 2] [--threads 1]
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable

import numpy as np
import torch as th
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from g1fall.learn import config as config_mod
from g1fall.learn import recurrent
from g1fall.learn.env import G1FallEnv
from g1fall.learn.runs import make_model
from g1fall.sim.assets import HYPERPARAMS_DIR

ONE_CALL_PASS = recurrent.FallLstmPolicy.__dict__["_process_sequence"]
ONE_CALL_STATES = recurrent._one_layer_states


def per_tick(on: bool) -> None:
    """Switch the policy's LSTM pass and the LCP's states to sb3-contrib's per-tick loops (on) or back."""
    if on:
        recurrent.FallLstmPolicy._process_sequence = RecurrentActorCriticPolicy.__dict__["_process_sequence"]
        recurrent._one_layer_states = lambda lstm, feats, first, h, c: recurrent._per_tick_states(
            lstm, feats, th.cat([first.unsqueeze(0), th.zeros_like(feats[1:, :, 0])]), h, c)
    else:
        recurrent.FallLstmPolicy._process_sequence = ONE_CALL_PASS
        recurrent._one_layer_states = ONE_CALL_STATES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="torch threads during the update")
    args = ap.parse_args()
    cfg = config_mod.load(HYPERPARAMS_DIR / "recurrent.yml")
    venv = VecNormalize(DummyVecEnv([lambda: G1FallEnv(cfg.env_config())] * cfg.n_envs))
    model = make_model(cfg, venv, seed=0)
    _, callback = model._setup_learn(model.n_steps * model.n_envs, None)
    callback.on_training_start(locals(), globals())
    print(f"collecting one rollout ({model.n_steps * model.n_envs} env steps) ...", flush=True)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    params = copy.deepcopy(model.policy.state_dict())
    optimiser = copy.deepcopy(model.policy.optimizer.state_dict())
    th.set_num_threads(args.threads)

    def timed(update: Callable[[], None], loop: bool) -> tuple[float, dict[str, th.Tensor]]:
        per_tick(loop)
        model.policy.load_state_dict(params)
        model.policy.optimizer.load_state_dict(optimiser)
        np.random.seed(0)
        th.manual_seed(0)
        start = time.perf_counter()
        update()
        seconds = time.perf_counter() - start
        per_tick(False)
        return seconds, {k: v.clone() for k, v in model.policy.state_dict().items()}

    pairs = {"RecurrentPPO.train": lambda: RecurrentPPO.train(model), "LCP update": model._train_update}
    for name, update in pairs.items():
        ratios, diff = [], 0.0
        for _ in range(args.rounds):
            old, old_params = timed(update, loop=True)
            new, new_params = timed(update, loop=False)
            ratios.append(old / new)
            diff = max(diff, max((old_params[k] - new_params[k]).abs().max().item() for k in old_params))
            print(f"{name}: per-tick loops {old:.2f} s, one call {new:.2f} s", flush=True)
        print(f"{name}: old / new time {' / '.join(f'{r:.2f}' for r in ratios)}; largest parameter difference "
              f"{diff:.1e}")


if __name__ == "__main__":
    main()
