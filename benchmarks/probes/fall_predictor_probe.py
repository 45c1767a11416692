# One-off probe. Finding: a learned fall predictor over the whole state does not beat the tilt-threshold detector: a logistic regression lies on the tilt rules' frontier, a small MLP fires early but in 42-75 of 239 standing rollouts (results/detector/fall_predictor_probe.md).
"""Can a learned fall predictor fire sooner than the deployment detector without more false alarms? An offline probe.

``benchmarks/probes/ideal_gate.py`` prices a perfect predictor (6-13 % contact force and 10-19 % motion energy below
ours@det), and ``release_probe.py --holder walker`` puts ``detector.yml`` on the frontier of tilt-threshold rules.
This probe records the walker's rollouts from the event (Baseline's: what a deployed robot's sensors read until
something says "falling") with what those sensors give — projected gravity and gyro of the pelvis IMU, joint
positions and velocities — and fits a logistic regression, per tick, on "this rollout falls" over the current and
the tick-before-last reading (``--model mlp``: a small network instead). It fires on the first of ``--consecutive`` ticks above a threshold chosen on the
training rollouts so that it fires in no more of the rollouts the walker rides out than ``detector.yml`` does there.

Training rollouts: off the paper's grid (forces 450 / 650 N, directions 67.5° + k·90°, walking at 0.3 / 0.6 m/s,
right-leg failures) at seeds 11 and 12; test: the paper's grid at seeds 3 and 4, plus unpushed standing and walking
(every false alarm there drops a robot that nothing pushed). Neither touches the README's seeds 0-2.

    python benchmarks/probes/fall_predictor_probe.py [--rollouts 2] [--workers 2] [--consecutive 2] [--model linear|mlp]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from typing import NamedTuple

import numpy as np
from release_probe import release_tick  # this folder's: the first tick a detector rule fires on

from g1fall.bench.benchmark import AlgorithmSpec, replay
from g1fall.bench.detector import load_config
from g1fall.bench.scenarios import PAPER_SPEEDS, SCENARIOS, Config, Grid, configs
from g1fall.sim.robot import CONTROL_DT, World

TRAIN_SEEDS, TEST_SEEDS = (11, 12), (3, 4)
TRAIN_GRIDS = {
    "stance-push": Grid(forces=(450.0, 650.0), directions=(67.5, 157.5, 247.5, 337.5)),
    "walk-push": Grid(forces=(600.0,), directions=(67.5, 157.5, 247.5, 337.5), speeds=(0.3, 0.6)),
    "walk-break": Grid(broken=("right_hip_pitch", "right_hip_roll", "right_hip_yaw", "right_knee",
                               "right_ankle_pitch", "right_ankle_roll")),
}
UNPUSHED = "unpushed"  # the test set's rollouts without an event: standing and walking at each paper speed


class Rollout(NamedTuple):
    """One walker rollout from the event; ``prob`` and ``detector`` are filled in once the predictor is fitted."""

    set: str  # its scenario, or UNPUSHED
    feats: np.ndarray  # (T, F): projected gravity (3), gyro (3), joint positions, joint velocities
    fell: bool
    prob: np.ndarray | None = None  # (T,): the predictor's P(fall) per tick
    detector: int | None = None  # the tick detector.yml's rule fires on (None: never)


def _record(args: tuple) -> list[Rollout]:
    """The walker's rollouts of one config from the event."""
    name, cfg, n_rollouts, seed = args
    world = World()
    out = []
    for r in range(n_rollouts):
        feats = []

        def on_tick(k: int, ticks: int) -> None:
            feats.append(np.concatenate([world.projected_gravity(), world.data.qvel[3:6], world.data.qpos[7:],
                                         world.data.qvel[6:]]))

        arrays = replay(cfg, AlgorithmSpec("baseline"), seed, r, world, on_tick=on_tick)
        out.append(Rollout(name, np.array(feats), bool(arrays["fell"])))
    return out


def stacked(feats: np.ndarray) -> np.ndarray:
    """Each tick's reading beside the one two ticks before it (the first ticks repeat the first reading)."""
    before = np.concatenate([feats[:1], feats[:1], feats[:-2]])
    return np.concatenate([feats, feats - before], axis=1)


def fit(x: np.ndarray, y: np.ndarray, l2: float = 1e-3, steps: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standardised logistic regression by full-batch gradient descent: (mean, scale, weights with bias last)."""
    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-6
    z = np.concatenate([(x - mean) / scale, np.ones((len(x), 1))], axis=1)
    w = np.zeros(z.shape[1])
    for _ in range(steps):
        p = 1.0 / (1.0 + np.exp(-z @ w))
        w -= 0.5 * (z.T @ (p - y) / len(y) + l2 * np.r_[w[:-1], 0.0])
    return mean, scale, w


def logistic(x: np.ndarray, model: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """P(fall) per row of ``x`` under ``model``, the (mean, scale, weights) that :func:`fit` returns."""
    mean, scale, w = model
    return 1.0 / (1.0 + np.exp(-(((x - mean) / scale) @ w[:-1] + w[-1])))


def fit_mlp(x: np.ndarray, y: np.ndarray, seed: int = 0, epochs: int = 30):
    """Standardised inputs, two hidden layers of 64 (ELU), binary cross-entropy, Adam; returns x -> P(fall)."""
    import torch

    torch.manual_seed(seed)
    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-6
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 64), torch.nn.ELU(), torch.nn.Linear(64, 64),
                              torch.nn.ELU(), torch.nn.Linear(64, 1))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
    xt = torch.as_tensor((x - mean) / scale, dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for idx in torch.randperm(len(xt), generator=gen).split(256):
            loss = torch.nn.functional.binary_cross_entropy_with_logits(net(xt[idx]).squeeze(1), yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()

    def predict(z: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return torch.sigmoid(net(torch.as_tensor((z - mean) / scale, dtype=torch.float32))).squeeze(1).numpy()

    return predict


def fire_tick(prob: np.ndarray, threshold: float, consecutive: int) -> int | None:
    """The first tick at which ``prob`` has been above ``threshold`` for ``consecutive`` ticks (None: never)."""
    run = 0
    for k, p in enumerate(prob):
        run = run + 1 if p > threshold else 0
        if run >= consecutive:
            return k
    return None


def report(rows: list[Rollout], fire) -> dict[str, tuple[int, int, float]]:
    """Per set: (standing rollouts fired on, standing rollouts, median latency in falls in s)."""
    out = {}
    for name in dict.fromkeys(r.set for r in rows):
        stood = [fire(r) for r in rows if r.set == name and not r.fell]
        fell = [fire(r) for r in rows if r.set == name and r.fell]
        latency = np.median([CONTROL_DT * t if t is not None else np.inf for t in fell]) if fell else np.nan
        out[name] = (sum(t is not None for t in stood), len(stood), float(latency))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--consecutive", type=int, default=2)
    ap.add_argument("--model", default="linear", help="linear (logistic regression) or mlp")
    args = ap.parse_args()
    if args.model not in ("linear", "mlp"):
        print(f"error: bad --model '{args.model}'; accepted: linear, mlp", file=sys.stderr)
        sys.exit(2)
    if args.rollouts < 1 or args.workers < 1 or args.consecutive < 1:
        print(f"error: bad --rollouts {args.rollouts}, --workers {args.workers} or --consecutive {args.consecutive}; "
              "accepted: integers >= 1", file=sys.stderr)
        sys.exit(2)
    train = [(sc, c, args.rollouts, s) for s in TRAIN_SEEDS for sc in SCENARIOS for c in configs(sc, TRAIN_GRIDS[sc])]
    test = [(sc, c, args.rollouts, s) for s in TEST_SEEDS for sc in SCENARIOS for c in configs(sc)]
    # no event: a push of 0 N standing and at each speed (the walker just stands or walks on)
    test += [(UNPUSHED, Config("walk-push" if v else "stance-push", speed=v), 4, s)
             for s in TEST_SEEDS for v in (0.0, *PAPER_SPEEDS)]
    with mp.Pool(args.workers) as pool:
        train_rows = [x for chunk in pool.imap(_record, train) for x in chunk]
        test_rows = [x for chunk in pool.imap(_record, test) for x in chunk]
    x = np.concatenate([stacked(r.feats) for r in train_rows])
    y = np.concatenate([np.full(len(r.feats), float(r.fell)) for r in train_rows])
    if args.model == "mlp":
        predict = fit_mlp(x, y)

        def prob(feats: np.ndarray) -> np.ndarray:
            return predict(stacked(feats))
    else:
        model = fit(x, y)

        def prob(feats: np.ndarray) -> np.ndarray:
            return logistic(stacked(feats), model)

    rule = load_config()  # detector.yml
    for rows in (train_rows, test_rows):
        for i, r in enumerate(rows):
            rows[i] = r._replace(prob=prob(r.feats), detector=release_tick(rule, r.feats[:, :3], r.feats[:, 3:6]))
    # the threshold: the lowest at which the predictor fires in no more standing training rollouts than detector.yml
    budget = sum(r.detector is not None for r in train_rows if not r.fell)

    def standing_fired(t: float) -> int:
        return sum(fire_tick(r.prob, t, args.consecutive) is not None for r in train_rows if not r.fell)

    threshold = next((t for t in np.linspace(0.5, 0.999, 200) if standing_fired(t) <= budget), 0.999)
    print(f"`python benchmarks/probes/fall_predictor_probe.py --rollouts {args.rollouts} --consecutive {args.consecutive} "
          f"--model {args.model}`\n")
    print(f"Training: {len(train_rows)} walker rollouts off the grid (seeds {TRAIN_SEEDS}), {len(x)} ticks, "
          f"{x.shape[1]} features; threshold {threshold:.3f} (detector.yml fires in {budget} standing training "
          f"rollouts). Test: the paper's grid at seeds {TEST_SEEDS}, and unpushed standing / walking.\n")
    det = report(test_rows, lambda r: r.detector)
    learned = report(test_rows, lambda r: fire_tick(r.prob, threshold, args.consecutive))
    print("| test set | detector.yml: fired in standing rollouts / median latency in falls | "
          "learned: fired in standing rollouts / median latency in falls |\n|---|---|---|")
    for name in det:
        d, s = det[name], learned[name]
        print(f"| {name} | {d[0]}/{d[1]} / {d[2]:.2f} s | {s[0]}/{s[1]} / {s[2]:.2f} s |")
    # the learned predictor's whole frontier on the test set: does any threshold beat detector.yml everywhere?
    names = [n for n in det if n != UNPUSHED]
    print("\nEvery threshold on the test set (fired in standing rollouts / median latency in falls; **bold**: no more "
          "false alarms than detector.yml and a shorter latency):\n")
    print(f"| threshold | {' | '.join(names)} | {UNPUSHED} |\n|---|{'---|' * (len(names) + 1)}")
    print(f"| detector.yml | {' | '.join(f'{det[n][0]} / {det[n][2]:.2f}' for n in names)} | {det[UNPUSHED][0]} |")
    for t in (0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.98, 0.99, 0.995):
        got = report(test_rows, lambda r, t=t: fire_tick(r.prob, t, args.consecutive))
        cells = []
        for n in names:
            cell = f"{got[n][0]} / {got[n][2]:.2f}"
            cells.append(f"**{cell}**" if got[n][0] <= det[n][0] and got[n][2] < det[n][2] else cell)
        print(f"| {t:g} | {' | '.join(cells)} | {got[UNPUSHED][0]} |")


if __name__ == "__main__":
    main()
