"""g1fall deploy over DDS against g1fall deploy-sim on the same configs (docs/robot.md, "Measured").

For each config and rollout: ``g1fall sim-bridge`` (lockstep, or real time with --realtime) and ``g1fall deploy
--arm`` as two processes on the loopback interface; then ``g1fall deploy-sim -a ours`` on the same configs and
rollouts; then one table of the damage metrics (deploy against ours@det for pushes, against the gated ``ours`` for
actuator failures, the route the runtime's gate takes) and the runtime's tick figures from its tick logs.

    python benchmarks/deploy_dds.py --out logs/deploy_dds --rollouts 3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from g1fall.bench.metrics import METRICS
from g1fall.bench.scenarios import find_config
from g1fall.robot.runtime import log_metrics, read_log

CONFIGS = (("walk-push", "0"), ("walk-push", "27"), ("walk-push", "50"), ("walk-break", "8"))
G1FALL = str(Path(sys.executable).with_name("g1fall"))


def play(scenario: str, config: str, rollout: int, out: Path, domain: int, realtime: bool) -> Path:
    """One bridge + runtime pair; returns the runtime's tick log folder."""
    cfg = find_config(scenario, config)
    logs = out / "ticks" / f"{scenario}_{cfg.id}_{rollout}"
    bridge = subprocess.Popen([G1FALL, "sim-bridge", "--scenario", scenario, "--config", config, "--rollout",
                               str(rollout), "--domain-id", str(domain), "--out", str(out / "bridge"),
                               *([] if realtime else ["--lockstep"])], stdout=subprocess.PIPE, text=True)
    time.sleep(2.0)
    runtime = subprocess.Popen([G1FALL, "deploy", "--network-interface", "lo", "--domain-id", str(domain), "--arm",
                                "--speed", f"{cfg.speed:g}", "--seconds", "60", "--stale-ms", "200", "--log", str(logs)],
                               stdout=subprocess.PIPE, text=True)
    said, _ = bridge.communicate(timeout=180)
    runtime.terminate()  # SIGTERM: it ends in damping
    runtime.communicate(timeout=30)
    print(said.strip().splitlines()[-1], flush=True)
    return next(logs.iterdir())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("logs/deploy_dds"))
    ap.add_argument("--rollouts", type=int, default=3)
    ap.add_argument("--domain-id", type=int, default=61)
    ap.add_argument("--realtime", action="store_true")
    args = ap.parse_args()
    tick_logs = []
    for scenario, config in CONFIGS:
        for r in range(args.rollouts):
            tick_logs.append(play(scenario, config, r, args.out, args.domain_id, args.realtime))
    rows = []
    for scenario, config in CONFIGS:
        cfg = find_config(scenario, config)
        sim_out = args.out / "deploy_sim" / f"{scenario}_{config}"
        subprocess.run([G1FALL, "deploy-sim", "--scenario", scenario, "--config", config, "-a", "ours",
                        "--rollouts", str(args.rollouts), "--out", str(sim_out)], check=True, capture_output=True)
        sim = json.loads((sim_out / "summary.json").read_text())[scenario]
        dep = json.loads((args.out / "bridge" / "summary.json").read_text())
        with np.load(args.out / "bridge" / "raw" / scenario / cfg.id / "deploy.npz") as f:
            d = {m: float(f[m].mean()) for m in METRICS} | {"fell": float(f["fell"].mean()),
                                                            "trigger": float(np.nanmedian(f["trigger_time"]))}
        del dep
        ref = "ours@det" if cfg.is_push else "ours"
        s = sim[ref]
        rows.append(f"| {scenario} {cfg.id} | {ref} | " + " | ".join(
            f"{d[m]:.3g} / {s[m]:.3g}" for m in METRICS) + f" | {d['fell']:.2f} / {s['fall_rate']:.2f} | "
            f"{d['trigger']:.3f} / {s.get('median_trigger_latency') or float('nan'):.3f} |")
    print("| config | deploy-sim | contact force | motion energy | actuation impulse | fall rate | takeover (s) |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    all_rows = np.concatenate([read_log(p)[1] for p in tick_logs])
    live = np.isin(all_rows["route"], [2, 3, 4])
    figures = log_metrics(all_rows[live])
    print(json.dumps({k: figures[k] for k in ("ticks", "compute_ms", "period_ms")}, indent=1))
    per = [log_metrics(read_log(p)[1]) for p in tick_logs]
    print("takeover after the walker started (s):", [round(p.get("takeover_after_walk_start_s", np.nan), 3)
                                                    for p in per])


if __name__ == "__main__":
    main()
