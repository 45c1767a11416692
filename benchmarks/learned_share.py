"""Who controls the robot in the benchmark's window: the share of window ticks a learned network acts in.

A gated policy (``ours``) does not meet every event with its network: after an ankle failure the walker keeps the
robot until the fall detector fires, after another failure at a low commanded speed DPC's stiff hold acts until its
release rule fires, and only then does a network act. Each rollout's result file records that moment as
``trigger_time`` (0: the network acts from the event; t > 0: from t s after it; NaN: never in the window). This tool
reads an evaluation folder's ``raw/`` files and prints, per scenario, the share of window ticks under the network,
the rollouts it never controls and the rollouts it controls from the event::

    .venv/bin/g1fall evaluate --scenario all -a ours --rollouts 4 --out eval/ours
    .venv/bin/python benchmarks/learned_share.py eval/ours            # --algorithm NAME for another learned one
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from g1fall.bench.scenarios import SCENARIOS, WINDOW


def shares(eval_dir: Path, algorithm: str) -> dict[str, dict[str, float]]:
    """Per scenario: configs, rollouts, the mean share of window ticks under the network, the share of rollouts it
    never controls and of those it controls from the event."""
    try:
        window = float(json.loads((eval_dir / "run.json").read_text()).get("window") or WINDOW)
    except (OSError, ValueError, TypeError, AttributeError):  # a folder of several windows: the default
        window = WINDOW
    out: dict[str, dict[str, float]] = {}
    for scenario in SCENARIOS:
        files = sorted((eval_dir / "raw" / scenario).glob(f"*/{algorithm}.npz"))
        if not files:
            continue
        times = []
        for path in files:
            with np.load(path, allow_pickle=False) as data:
                if "trigger_time" not in data:
                    raise SystemExit(f"learned_share: '{path}' records no trigger_time (written by an older g1fall)")
                times.append(np.atleast_1d(data["trigger_time"]).astype(float))
        t = np.concatenate(times)
        share = np.where(np.isfinite(t), np.clip((window - t) / window, 0.0, 1.0), 0.0)
        out[scenario] = {"configs": len(files), "rollouts": int(t.size), "tick_share": float(share.mean()),
                         "never": float(np.mean(~np.isfinite(t))), "from_event": float(np.mean(t == 0.0))}
    return out


def markdown(table: dict[str, dict[str, float]], algorithm: str) -> str:
    lines = [f"| scenario | configs | rollouts | window ticks under {algorithm}'s network | rollouts it never "
             "controls | rollouts it controls from the event |", "|---|---|---|---|---|---|"]
    for scenario, r in table.items():
        lines.append(f"| {scenario} | {r['configs']} | {r['rollouts']} | {100 * r['tick_share']:.1f} % | "
                     f"{100 * r['never']:.1f} % | {100 * r['from_event']:.1f} % |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("eval_dir", type=Path, help="a g1fall evaluate folder with raw/ files")
    parser.add_argument("--algorithm", default="ours", help="the learned algorithm's label (default: ours)")
    args = parser.parse_args(argv)
    if not (args.eval_dir / "raw").is_dir():
        print(f"learned_share: no raw/ folder in '{args.eval_dir}'; accepted: a g1fall evaluate output folder "
              "(a committed one without raw/ cannot be read)", file=sys.stderr)
        return 2
    table = shares(args.eval_dir, args.algorithm)
    if not table:
        print(f"learned_share: no results of '{args.algorithm}' in '{args.eval_dir}/raw'", file=sys.stderr)
        return 2
    print(markdown(table, args.algorithm))
    return 0


if __name__ == "__main__":
    sys.exit(main())
