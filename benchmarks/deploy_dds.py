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
from pathlib import Path

import numpy as np

from g1fall.bench.metrics import METRICS
from g1fall.bench.scenarios import find_config
from g1fall.robot.runtime import ROUTES, log_metrics, read_log

CONFIGS = (("walk-push", "0"), ("walk-push", "27"), ("walk-push", "50"), ("walk-break", "8"))
G1FALL = str(Path(sys.executable).with_name("g1fall"))
PAIR_LIMIT = 300  # s one bridge + runtime pair may take before both are killed (a pair needs well under a minute)


def play(scenario: str, config: str, rollout: int, out: Path, domain: int, realtime: bool, stale_ms: float) -> Path | None:
    """One bridge + runtime pair; returns the runtime's tick log folder (None where the bridge did not finish)."""
    cfg = find_config(scenario, config)
    logs = out / "ticks" / f"{scenario}_{cfg.id}_{rollout}"
    bridge = subprocess.Popen([G1FALL, "sim-bridge", "--scenario", scenario, "--config", config, "--rollout",
                               str(rollout), "--domain-id", str(domain), "--out", str(out / "bridge"),
                               *([] if realtime else ["--lockstep"])], stdout=subprocess.PIPE, text=True)
    runtime = subprocess.Popen([G1FALL, "deploy", "--network-interface", "lo", "--domain-id", str(domain), "--arm",
                                "--speed", f"{cfg.speed:g}", "--seconds", str(PAIR_LIMIT + 60), "--stale-ms",
                                f"{stale_ms:g}", "--log", str(logs)], stdout=subprocess.PIPE, text=True)
    try:
        said, _ = bridge.communicate(timeout=PAIR_LIMIT)
    except subprocess.TimeoutExpired:
        said = f"the bridge did not finish within {PAIR_LIMIT} s"
    finally:
        runtime.terminate()  # SIGTERM: it ends in damping
        try:
            runtime.communicate(timeout=30)
        finally:
            for proc in (bridge, runtime):
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
    print(f"{scenario} {cfg.id} rollout {rollout}: {said.strip().splitlines()[-1]}", flush=True)
    return next(logs.iterdir()) if bridge.returncode == 0 else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("logs/deploy_dds"))
    ap.add_argument("--rollouts", type=int, default=3)
    ap.add_argument("--domain-id", type=int, default=61)
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--stale-ms", type=float, default=200.0,
                    help="the runtime's stale limit: a machine loaded beside the pair leaves 50 ms between states")
    args = ap.parse_args()
    tick_logs = []
    for scenario, config in CONFIGS:
        for r in range(args.rollouts):
            tick_logs.append(play(scenario, config, r, args.out, args.domain_id, args.realtime, args.stale_ms))
    tick_logs = [p for p in tick_logs if p is not None]
    rows = []
    for scenario, config in CONFIGS:
        cfg = find_config(scenario, config)
        sim_out = args.out / "deploy_sim" / f"{scenario}_{config}"
        subprocess.run([G1FALL, "deploy-sim", "--scenario", scenario, "--config", config, "-a", "ours",
                        "--rollouts", str(args.rollouts), "--out", str(sim_out)], check=True, capture_output=True)
        sim = json.loads((sim_out / "summary.json").read_text())[scenario]
        raw = args.out / "bridge" / "raw" / scenario / cfg.id / "deploy.npz"
        if not raw.exists():
            rows.append(f"| {scenario} {cfg.id} | no rollout played |")
            continue
        with np.load(raw) as f:
            d = {m: float(f[m].mean()) for m in METRICS} | {"fell": float(f["fell"].mean()), "n": len(f["fell"]),
                                                            "trigger": np.round(f["trigger_time"], 3).tolist()}
        ref = "ours@det" if cfg.is_push else "ours"  # an actuator failure: the gated policy, the runtime's route
        s = sim[ref]
        rows.append(f"| {scenario} {cfg.id} | {ref} | {d['n']} of {args.rollouts} | " + " | ".join(
            f"{d[m]:.3g} / {s[m]:.3g}" for m in METRICS) + f" | {d['fell']:.2f} / {s['fall_rate']:.2f} | "
            f"{d['trigger']} / {s.get('median_trigger_latency') or float('nan'):.3f} |")
    print("| config | deploy-sim | deploy rollouts | contact force | motion energy | actuation impulse | fall rate | "
          "takeover (s) |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    all_rows = np.concatenate([read_log(p)[1] for p in tick_logs])
    live = np.isin(all_rows["route"], [ROUTES.index(r) for r in ("walker", "hold", "network")])
    figures = log_metrics(all_rows[live])
    print(json.dumps({k: figures[k] for k in ("ticks", "compute_ms", "period_ms")}, indent=1))
    per = [log_metrics(read_log(p)[1]) for p in tick_logs]
    print("takeover after the walker started (s):", [round(p.get("takeover_after_walk_start_s", np.nan), 3)
                                                    for p in per])
    print("routes per pair:", [list(p["route_start_s"]) for p in per])


if __name__ == "__main__":
    main()
