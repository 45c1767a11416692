"""Choose a checkpoint honestly: candidates of one or more runs on seeds and grids the README does not report.

The README's tables use seeds 0, 1 and 2 on the paper's grids; selection uses other seeds (default 3 and 4)
on the paper's grids, plus the off-grid training selection subset that ``eval.csv`` already scores. Each
candidate (a run's checkpoint, or an .onnx file such as the shipped policy) is exported to ONNX and run
beside DPC and the crouch on the same rollouts; the table gives, per seed and scenario, ours / best of the
two scripted controllers for contact force and motion energy (< 1: ours lower), ``worst`` = the largest of
those ratios (< 1: lowest on everything), and the walk-break fall rates of the candidate and of DPC.

    python benchmarks/select_checkpoints.py logs/ppo/G1Fall-v0_2 --steps 8000000,9000000 \\
        --candidate shipped=g1fall/data/ours.onnx [--seeds 3,4] [--rollouts 1] [--workers 2] [--out DIR] \\
        [--trigger detector]   # every algorithm takes over when the fall detector fires, as deployed
        [--hold-gate hyperparams/hold_gate.yml]   # checkpoints exported behind the shipped file's fault hold gate
        [--resume --out DIR]   # add candidates to an earlier screen in DIR; its rollouts are not run again

The shipped file carries a fault hold gate: to compare a run's checkpoints with it like for like, export them
behind the same gate (``--hold-gate``); the crouch behind that gate (``RUN_STEPS-a0``, the a = 0 controller of the
first checkpoint) then joins DPC and the crouch as a rival.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

from g1fall.bench import benchmark, scenarios
from g1fall.bench.controllers import PolicyError

SCRIPTED = ("dpc", "crouch")
HEADLINE = ("contact_force", "motion_energy")


def ratios(summary: dict, name: str, label: dict[str, str] | None = None,
           rivals: tuple[str, ...] = SCRIPTED) -> dict[str, float]:
    """{"<scenario> CF|E": ours / best of ``rivals``} and "worst"; ``label``: the name each algorithm's results are
    stored under (``AlgorithmSpec.label``: ``dpc@det`` when triggered by the detector), default its name."""
    label = label or {}
    out = {}
    for sc in scenarios.SCENARIOS:
        if sc not in summary:
            continue
        for m, short in zip(HEADLINE, ("CF", "E")):
            best = min(summary[sc][label.get(a, a)][m] for a in rivals)
            out[f"{sc} {short}"] = summary[sc][label.get(name, name)][m] / best
    out["worst"] = max(out.values())
    # not a ratio, and not in "worst": how often ours falls where DPC's hold may keep the robot up (issue #13)
    if "walk-break" in summary:
        out["walk-break falls"] = summary["walk-break"][label.get(name, name)]["fall_rate"]
        out["DPC walk-break falls"] = summary["walk-break"][label.get("dpc", "dpc")]["fall_rate"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, nargs="?", help="a g1fall train run folder")
    ap.add_argument("--steps", default="", help="checkpoints of RUN, comma-separated (default: all)")
    ap.add_argument("--candidate", action="append", default=[], help="NAME=FILE.onnx, e.g. the shipped policy")
    ap.add_argument("--seeds", default="3,4")
    ap.add_argument("--rollouts", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--trigger", choices=benchmark.TRIGGERS, default="oracle",
                    help="every algorithm takes over at the event (oracle) or when the fall detector fires (detector: "
                         "as deployed; hold: DPC holding from the event until hyperparams/release.yml fires)")
    ap.add_argument("--every", type=int, default=1, help="every N-th config of each scenario (1: all; for quick checks)")
    ap.add_argument("--out", type=Path, default=None, help="evaluation folders and selection.json (default: a temp dir)")
    ap.add_argument("--hold-gate", type=Path, default=None, help="export RUN's checkpoints behind this hold gate file")
    ap.add_argument("--trust-pickle", action="store_true",
                    help="read RUN's VecNormalize pickles (.pkl, before g1fall wrote .npz): only for a run you made")
    ap.add_argument("--resume", action="store_true",
                    help="keep the rollouts already in --out (the same seeds, rollouts and grid; candidates may be "
                         "added): screen a run's checkpoints as they are written, each rollout run once")
    args = ap.parse_args()

    def fail(message: str) -> None:
        ap.exit(2, f"error: {message}\n")

    def integers(text: str, option: str) -> list[int]:
        try:
            return [int(s) for s in text.split(",") if s]
        except ValueError:
            fail(f"bad {option} {text!r}; accepted: integers separated by commas, e.g. 3,4")

    seeds, steps = integers(args.seeds, "--seeds"), integers(args.steps, "--steps")
    if not seeds:
        fail(f"bad --seeds {args.seeds!r}; accepted: integers separated by commas, e.g. 3,4")
    if args.every < 1 or args.rollouts < 1 or args.workers < 1:
        fail(f"bad --every {args.every} / --rollouts {args.rollouts} / --workers {args.workers}; accepted: integers >= 1")
    if args.resume and not args.out:
        fail("--resume needs the --out folder of the earlier screen; accepted: --resume --out DIR")
    gate = None
    if args.hold_gate:
        from g1fall.bench.detector import load_gate

        try:
            gate = load_gate(args.hold_gate)
        except ValueError as exc:
            fail(str(exc))
        if not args.run:
            fail("--hold-gate applies to RUN's checkpoints; accepted: RUN with --hold-gate")
    out = args.out or Path(tempfile.mkdtemp(prefix="g1fall-select-"))
    out.mkdir(parents=True, exist_ok=True)
    bad = [c for c in args.candidate if "=" not in c or not c.split("=", 1)[1]]
    if bad:
        fail(f"bad --candidate {bad[0]!r}; accepted: NAME=FILE.onnx")
    candidates = dict(c.split("=", 1) for c in args.candidate)
    if args.run:
        # the learning stack (torch, SB3) only where a run's checkpoints are exported: screening ONNX files needs none
        from g1fall.learn.export import export
        from g1fall.learn.runs import checkpoints

        have = [n for _, _, n in checkpoints(args.run)]
        wanted = steps or have
        for n in wanted:
            if n not in have:
                fail(f"no checkpoint at {n} steps in {args.run}; available: {have}")
            try:
                candidates[f"{args.run.name}_{n}"] = str(export(args.run, out / "onnx" / f"{args.run.name}_{n}.onnx",
                                                                n, hold_gate=gate, trust_pickle=args.trust_pickle))
            except PolicyError as exc:
                fail(str(exc))
    if not candidates:
        fail("nothing to select: give RUN and/or --candidate NAME=FILE.onnx")
    cfgs = [c for s in scenarios.SCENARIOS for c in scenarios.configs(s)[:: args.every]]
    names = [*SCRIPTED, *(f"{k}={v}" for k, v in candidates.items())]
    rivals = SCRIPTED
    if gate:  # the crouch behind the same gate: the first gated checkpoint's a = 0 controller
        rivals = (*SCRIPTED, f"{next(k for k in candidates if k.startswith(args.run.name))}{benchmark.A0_SUFFIX}")
        names.append(rivals[-1])
    specs = [dataclasses.replace(spec, trigger=args.trigger) for spec in benchmark.parse_algorithms(names)]
    label = {spec.name: spec.label for spec in specs}
    table = {}
    for seed in seeds:
        try:
            summary = benchmark.evaluate(cfgs, specs, args.rollouts, seed, out / f"seed{seed}", workers=args.workers,
                                         resume=args.resume)
        except benchmark.BenchmarkError as exc:
            fail(str(exc))
        for name in candidates:
            table.setdefault(name, {})[seed] = ratios(summary, name, label, rivals)
    (out / "selection.json").write_text(json.dumps(table, indent=1))
    cols = [k for k in next(iter(next(iter(table.values())).values()))]
    lines = ["| candidate | seed | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
    for name, per_seed in sorted(table.items(), key=lambda kv: max(r["worst"] for r in kv[1].values())):
        for seed, r in per_seed.items():
            lines.append(f"| {name} | {seed} | " + " | ".join(f"{r[c]:.3f}" for c in cols) + " |")
    print("\n".join(lines))
    # the table beside selection.json, with what wrote it (a run folder's results outlive the terminal)
    rivals_text = ", ".join(rivals)
    (out / "selection.md").write_text(
        "# Checkpoint selection (`benchmarks/select_checkpoints.py`)\n\n"
        f"    python benchmarks/select_checkpoints.py {' '.join(sys.argv[1:])}\n\n"
        f"Ratio = the candidate / the lowest of {rivals_text} (per scenario and metric; < 1: the candidate is "
        f"lower); `worst` = the largest of the six; {args.rollouts} rollout(s) per config, seeds {args.seeds}, "
        "lowest worst first.\n\n" + "\n".join(lines) + "\n")
    print(f"files: {out}")


if __name__ == "__main__":
    main()
