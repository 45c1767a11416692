# One-off probe. Finding: policies with a learned hold action (runs 14-17, 28-32) either release at once or hold everywhere, never holding only where a hold stands; the hold decision ships as the scripted fault gate instead.
"""Does a policy with the hold action use it? Where does a stiff hold keep the robot up?

Two read-outs, for checkpoints of a run trained with ``env.leg_gain_max`` > 0 (the hold action s = a[29]):

1. ``--steps N[,M]``: when the checkpoint (deterministic, as deployed) releases the hold — the first tick with
   s ≤ 0 after the takeover — on the configs where DPC's stiff hold can keep a robot up (walk-break at 0.15 m/s)
   and on a few 350 N stance pushes, beside DPC's and the policy's fall rates, contact force and motion energy
   (benchmark rollouts, seed ``--seed``, ``--rollouts`` each).
2. ``--episodes K``: how many of K training episodes (the run's recipe at p = 1, env seeds 1000...) end upright
   (pelvis above 0.55 m) under s = 1 for every step and under the first checkpoint of ``--steps`` as it is.
3. ``--decisions K`` (a run with ``env.hold_window``): the checkpoint's s where it counts in K training episodes,
   and their reward terms with s forced to hold and to release (``--no-benchmark`` skips read-out 1).

    python benchmarks/probes/hold_probe.py logs/ppo/G1Fall-v0_17 --steps 15195808,16195808 --episodes 20

(Run 14 ran this at commit 159cb69 as ``stiffness_probe.py``, when s scaled the leg gains only and s = 1 held the
knees at +0.2 rad instead of DPC's pose.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec
from g1fall.bench.scenarios import Grid, configs
from g1fall.contract import NJ
from g1fall.learn import config as config_mod
from g1fall.learn.env import G1FallEnv
from g1fall.learn.export import controller_of_module, load_run
from g1fall.learn.runs import run_actuation, run_config
from g1fall.sim.robot import CONTROL_DT, World

UPRIGHT = 0.55  # m: pelvis height that counts as still standing at the episode's end


def recording(run: Path, steps: int, force_s: float | None = None):
    """The checkpoint as a benchmark controller that appends, per rollout, the tick of its release (None: held to
    the window's end) to the list returned beside it; by s, or by the release rule after a hold window. ``force_s``:
    s replaced by this value on every tick (−1: released at the takeover, the checkpoint's joint actions from there)."""
    ctrl = controller_of_module(load_run(run, steps), run_actuation(run))
    act, reset, releases, tick = ctrl.act, ctrl.reset, [], [0]
    if force_s is not None:
        net = ctrl._run

        def forced(history):
            a = net(history)
            a[NJ] = force_s
            return a

        ctrl._run = forced

    def on_reset(world):  # every takeover
        reset(world)
        releases.append(None)
        tick[0] = 0

    def on_act(world):
        held = ctrl.latch.held
        command = act(world)
        if held and not ctrl.latch.held:
            releases[-1] = tick[0]
        tick[0] += 1
        return command

    ctrl.act, ctrl.reset = on_act, on_reset
    return ctrl, releases


def probe_checkpoint(run: Path, steps: int, rollouts: int, seed: int, force_s: float | None = None,
                     speeds: tuple[float, ...] = (0.15,)) -> None:
    world = World()
    cfgs = configs("walk-break", Grid(speeds=speeds)) + configs(
        "stance-push", Grid(forces=(350.0,), directions=(0.0, 90.0), bodies=("torso", "pelvis")))
    forced = "" if force_s is None else f", s forced to {force_s:g}"
    print(f"\n{run.name} at {steps} steps (seed {seed}, {rollouts} rollouts per config{forced})\n")
    print("| config | DPC falls | ours falls | CF DPC / ours (N) | E DPC / ours (J) | ours released after (s), "
          "per rollout |\n|---|---|---|---|---|---|")
    ctrl, releases = recording(run, steps, force_s)  # loaded once: run_config resets it at every takeover
    for cfg in cfgs:
        releases.clear()
        res = benchmark.run_config(cfg, [AlgorithmSpec("dpc"), AlgorithmSpec("ours", ctrl)], rollouts, seed=seed,
                                   world=world)
        after = ", ".join("held" if r is None else f"{r * CONTROL_DT:.2f}" for r in releases)
        name = f"{cfg.broken} {cfg.speed:g} m/s" if cfg.broken else f"{cfg.force:g} N {cfg.direction:g} deg {cfg.body}"
        d, o = res["dpc"], res["ours"]
        print(f"| {cfg.scenario} {name} | {np.mean(d['fell']):.0%} | {np.mean(o['fell']):.0%} | "
              f"{np.mean(d['contact_force']):.1f} / {np.mean(o['contact_force']):.1f} | "
              f"{np.mean(d['motion_energy']):.2f} / {np.mean(o['motion_energy']):.2f} | {after} |")


def probe_episodes(run: Path, steps: int, episodes: int) -> None:
    cfg = config_mod.parse(run_config(run))
    env = G1FallEnv(cfg.env_config(), seed=0)
    env.set_progress(1.0)
    module = load_run(run, steps).eval()
    kinds = {"s = 1 throughout (DPC's hold)": "hold", "checkpoint as it is": "net"}
    up = dict.fromkeys(kinds, 0)
    for ep in range(episodes):
        for kind, how in kinds.items():
            obs, _ = env.reset(seed=1000 + ep)
            for _ in range(env.n_ticks):
                with torch.no_grad():
                    a = module(torch.as_tensor(obs["history"][None])).numpy()[0].astype(np.float64)
                if how == "hold":
                    a[NJ] = 1.0
                obs, *_ = env.step(a)
            up[kind] += float(env.world.data.qpos[2]) > UPRIGHT
    print(f"\ntraining episodes (p = 1, env seeds 1000-{999 + episodes}) upright at the end, {run.name} at {steps}:\n")
    print("| controller | upright |\n|---|---|")
    for kind, n in up.items():
        print(f"| {kind} | {n} / {episodes} |")


def probe_decisions(run: Path, steps: int, episodes: int) -> None:
    """Read-out 3: in K training episodes (p = 1, env seeds 3000...), the checkpoint's s on the steps where it can
    release the hold (``hold_live``), and the episode's reward terms with s forced to hold (+1) and to release (−1)
    at the first of them, the checkpoint's joint actions otherwise: what PPO's advantage of the decision is made of."""
    cfg = config_mod.parse(run_config(run))
    env = G1FallEnv(cfg.env_config(), seed=0)
    env.set_progress(1.0)
    module = load_run(run, steps).eval()
    sums = {"hold": {}, "release": {}}
    print(f"\n{run.name} at {steps}: s on the steps it counts (deterministic), training episodes (env seeds 3000-"
          f"{2999 + episodes})\n")
    print("| episode | event | own s per counted step | upright at the end (own / hold / release) |\n|---|---|---|---|")
    for ep in range(episodes):
        upright = []
        for kind in ("own", "hold", "release"):
            obs, _ = env.reset(seed=3000 + ep)
            counted = []
            for _ in range(env.n_ticks):
                with torch.no_grad():
                    a = module(torch.as_tensor(obs["history"][None])).numpy()[0].astype(np.float64)
                if obs["hold_live"][0]:
                    counted.append(a[NJ])
                if kind != "own":
                    a[NJ] = 1.0 if kind == "hold" else -1.0
                obs, _, terminated, truncated, info = env.step(a)
                if terminated or truncated:
                    break
            upright.append("up" if float(env.world.data.qpos[2]) > UPRIGHT else "fell")
            if kind == "own":
                own = " ".join(f"{v:+.2f}" for v in counted)
            else:
                for name, value in info["episode_reward_terms"].items():
                    sums[kind][name] = sums[kind].get(name, 0.0) + value / episodes
        ev = env.event
        what = ev[1] if ev[0] == "break" else f"push {ev[2]:.0f} N"
        print(f"| {ep} | {what} | {own} | {' / '.join(upright)} |")
    print("\nmean episode reward terms (weighted), s forced:\n\n| term | hold | release | hold − release |\n|---|---|---|---|")
    names = sorted(sums["hold"], key=lambda k: sums["hold"][k] - sums["release"][k])
    for name in [*names, "total"]:
        h = sum(sums["hold"].values()) if name == "total" else sums["hold"][name]
        r = sum(sums["release"].values()) if name == "total" else sums["release"][name]
        print(f"| {name} | {h:.2f} | {r:.2f} | {h - r:+.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--steps", required=True, help="checkpoints, comma-separated")
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=0, help="training episodes for read-out 2 (0: skip it)")
    ap.add_argument("--decisions", type=int, default=0, help="training episodes for read-out 3 (0: skip it)")
    ap.add_argument("--no-benchmark", action="store_true", help="skip read-out 1")
    ap.add_argument("--force-s", type=float, default=None, help="read-out 1 with s replaced by this value")
    ap.add_argument("--speeds", default="0.15", help="read-out 1's walk-break speeds, comma-separated")
    args = ap.parse_args()
    steps = [int(s) for s in args.steps.split(",")]
    for n in steps:
        if not args.no_benchmark:
            probe_checkpoint(args.run, n, args.rollouts, args.seed, args.force_s,
                             tuple(float(v) for v in args.speeds.split(",")))
        if args.decisions:
            probe_decisions(args.run, n, args.decisions)
    if args.episodes:
        probe_episodes(args.run, steps[0], args.episodes)


if __name__ == "__main__":
    main()
