# One-off probe. Finding: with the stiff fall-protection PD, PPO's initial exploration noise (std 0.37 rad) costs 4x the a = 0 episode return (-11,201 against -2,741): early returns are mostly the cost of the noise.
"""What PPO's exploration noise alone costs under the reward: per-term episode sums of G1Fall-v0 with
a = 0 + N(0, std²) (a = 0 is DPC with the policy's gains), at the final curriculum (p = 1).

    python benchmarks/probes/exploration_noise.py [--episodes 12] [--stds 0,0.08,0.14,0.37] [--hyperparams FILE]
"""

from __future__ import annotations

import argparse

import numpy as np

from g1fall.learn import config as config_mod
from g1fall.learn.env import G1FallEnv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--stds", default="0,0.08,0.14,0.37")
    ap.add_argument("--hyperparams", default=None)
    args = ap.parse_args()
    cfg = config_mod.load(args.hyperparams)
    print("| action noise std (rad) | episode return | largest terms |\n|---|---|---|")
    for std in (float(x) for x in args.stds.split(",")):
        env = G1FallEnv(cfg.env_config(), seed=0)
        env.set_progress(1.0)
        rng = np.random.default_rng(0)
        sums: dict[str, list[float]] = {}
        for ep in range(args.episodes):
            env.reset(seed=ep)
            episode: dict[str, float] = {}
            done = False
            while not done:
                _, _, _, done, info = env.step(np.clip(rng.normal(0.0, std, 29), -1.0, 1.0))
                for k, v in info["reward_terms"].items():
                    episode[k] = episode.get(k, 0.0) + v
            for k, v in episode.items():
                sums.setdefault(k, []).append(v)
        means = {k: float(np.mean(v)) for k, v in sums.items()}
        top = sorted(means.items(), key=lambda kv: kv[1])[:4]
        print(f"| {std:g} | {sum(means.values()):.0f} | " + ", ".join(f"{k} {v:.0f}" for k, v in top) + " |", flush=True)


if __name__ == "__main__":
    main()
