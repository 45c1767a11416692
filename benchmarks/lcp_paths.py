"""How smooth is the network that is deployed, against the one that LCP penalises in training?

FallPPO's LCP penalty is ‖∇ log π(a|o)‖² over the actor's inputs. With ``lcp.path: acting`` it is taken on the path
a rollout acted with: mostly [obs, z] with z from the privileged encoder, which bounds ∂a/∂obs only, the history
reaching it only in the rollouts acted with ẑ (every ``roa.estimate_every``-th). With ``lcp.path: deployed`` (the
default) it is taken on the deployed path, [obs, φ(history)], on every rollout. This script measures, on
observations of a run's own rollouts at p = 1 (its recipe, the policy acting as deployed), the squared Frobenius
norm of the mean action's Jacobian on both paths (normalised inputs) and the LCP quantity itself, one table row
per path:

    python benchmarks/lcp_paths.py RUN_DIR [--steps N] [--samples 1024] [--seed 0] [--trust-pickle]

``results/lcp_path/run.sh`` runs it before and after a fine-tune with each ``lcp.path``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch as th

from g1fall.bench.controllers import PolicyError
from g1fall.learn import config as config_mod
from g1fall.learn.algo import FallPPO
from g1fall.learn.env import G1FallEnv
from g1fall.learn.runs import load_model, load_statistics, run_files


def collect(model: FallPPO, cfg: config_mod.TrainConfig, stats, n: int, seed: int) -> dict[str, th.Tensor]:
    """``n`` normalised observation dicts from the deployed policy's own episodes at p = 1."""
    env = G1FallEnv(cfg.env_config(), seed=seed)
    env.set_progress(1.0)
    keys = ("obs", "history", "privileged")
    out: dict[str, list] = {k: [] for k in keys}
    obs, _ = env.reset(seed=seed)
    model.policy.use_estimate = True  # act as deployed
    while len(out["obs"]) < n:
        norm = stats.normalize_obs({k: v[None] for k, v in obs.items()}) if stats else {k: v[None] for k, v in obs.items()}
        for k in keys:
            out[k].append(norm[k][0])
        action, _ = model.predict(norm, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action[0])
        if terminated or truncated:
            obs, _ = env.reset()
    return {k: th.as_tensor(np.stack(v), dtype=th.float32) for k, v in out.items()}


def jacobian_norms(model: FallPPO, batch: dict[str, th.Tensor], use_estimate: bool) -> dict[str, float]:
    """Mean over samples of ‖∂μ/∂obs‖²_F and ‖∂μ/∂history‖²_F of the mean action μ, and of the LCP quantity
    ‖∇ log π(μ + σε)‖² over both inputs, for the actor on z (training) or on ẑ (deployed)."""
    policy = model.policy
    policy.use_estimate = use_estimate
    inputs = {k: v.clone().requires_grad_(k in ("obs", "history")) for k, v in batch.items()}
    dist = policy.get_distribution(inputs)
    mean = dist.distribution.mean
    sq = {"obs": 0.0, "history": 0.0}
    for j in range(mean.shape[1]):
        grads = th.autograd.grad(mean[:, j].sum(), [inputs["obs"], inputs["history"]], retain_graph=True,
                                 allow_unused=True)
        for key, g in zip(("obs", "history"), grads):
            if g is not None:
                sq[key] += g.pow(2).flatten(1).sum(1)
    actions = dist.get_actions(deterministic=False)
    lp = dist.log_prob(actions.detach())
    grads = th.autograd.grad(lp.sum(), [inputs["obs"], inputs["history"]], allow_unused=True)
    lcp = sum(g.pow(2).flatten(1).sum(1) for g in grads if g is not None)
    return {"jac_obs": float(th.as_tensor(sq["obs"]).mean()), "jac_history": float(th.as_tensor(sq["history"]).mean()),
            "lcp": float(lcp.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--steps", type=int, default=None, help="a checkpoint (default: best model, else final)")
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trust-pickle", action="store_true",
                    help="read the run's VecNormalize pickles (.pkl, before g1fall wrote .npz): only for a run you made")
    args = ap.parse_args()
    if args.samples < 1:
        ap.exit(2, f"error: bad --samples {args.samples}; accepted: an integer >= 1\n")
    try:
        cfg = config_mod.load(args.run / "config.yml")
        model_file, stats_file = run_files(args.run, args.steps)
        stats = load_statistics(stats_file, args.trust_pickle) if stats_file else None
        model = load_model(model_file, cfg)  # rebuilt from config.yml: nothing in the zip is unpickled
    except (config_mod.ConfigError, PolicyError) as exc:
        ap.exit(2, f"error: {exc}\n")
    th.manual_seed(args.seed)
    batch = collect(model, cfg, stats, args.samples, args.seed)
    print(f"{model_file.name}: {args.samples} observations of its own rollouts at p = 1 (seed {args.seed})")
    print("| actor path | ‖∂μ/∂obs‖² | ‖∂μ/∂history‖² | LCP ‖∇ log π‖² (obs + history) |\n|---|---|---|---|")
    for name, est in (("training: [obs, z(privileged)]", False), ("deployed: [obs, φ(history)]", True)):
        r = jacobian_norms(model, batch, est)
        print(f"| {name} | {r['jac_obs']:.3g} | {r['jac_history']:.3g} | {r['lcp']:.3g} |")


if __name__ == "__main__":
    main()
