"""The ablation's tooling on small fixtures: picks.md is written only once all 12 runs reached the budget, with
each run's pick by the rule; the table's values are the means over evaluation and training seeds, and a difference
inside the seed spread is called so."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
ABLATION = ROOT / "results" / "ablation"
VARIANTS = list(yaml.safe_load((ABLATION / "variants.yml").read_text()))


def _root(tmp_path: Path) -> Path:
    (tmp_path / "results" / "ablation").mkdir(parents=True)
    shutil.copy(ABLATION / "variants.yml", tmp_path / "results" / "ablation" / "variants.yml")
    return tmp_path


def _snapshot(root: Path, variant: str, seed: int, scores: dict[int, float], candidates: list[int]) -> None:
    snap = root / "results" / "ablation" / "snapshot" / f"{variant}_seed{seed}"
    (snap / "checkpoints").mkdir(parents=True)
    with open(snap / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["timesteps", "score_vs_scripted"])
        w.writerows(scores.items())
    for step in candidates:
        (snap / f"candidate_{step}.onnx").write_bytes(b"")


def _run(script: str, root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ABLATION / script), "--root", str(root)], capture_output=True,
                          text=True, cwd=ROOT)


def test_picks_wait_for_every_run_then_follow_the_rule(tmp_path):
    root = _root(tmp_path)
    scores = {2_000_000: 0.5, 2_500_000: 0.9, 3_000_000: 0.8, 4_000_000: 0.8, 5_000_000: 0.95}
    for v in VARIANTS:
        for s in (0, 1):
            if (v, s) != ("lstm", 1):
                _snapshot(root, v, s, scores, [3_000_000, 4_000_000])
    done = _run("picks.py", root)
    assert done.returncode == 1 and "lstm seed 1" in done.stderr
    assert not (root / "results" / "ablation" / "picks.md").exists()
    _snapshot(root, "lstm", 1, {**scores, 5_000_000: 0.7}, [3_000_000])  # 5M scores best but has no model
    done = _run("picks.py", root)
    assert done.returncode == 0, done.stderr
    text = (root / "results" / "ablation" / "picks.md").read_text()
    # 2M is before p = 1, 5M has no model: the lowest candidate is 3M and 4M's tie, which goes to the later step
    assert text.count("| 4,000,000 | 0.8000 |") == 11 and "| lstm | 1 | 3,000,000 | 0.8000 |" in text


def _summary(value_of) -> dict:
    return {sc: {f"{v}_seed{k}": {"contact_force": value_of(sc, v, k), "motion_energy": 1.0, "actuation_impulse": 0.1,
                                  "fall_rate": 1.0}
                 for v in VARIANTS for k in (0, 1)} for sc in ("stance-push", "walk-push", "walk-break")}


def test_the_table_averages_seeds_and_names_only_differences_beyond_the_spread(tmp_path):
    root = _root(tmp_path)
    (root / "results" / "ablation" / "eval").mkdir()
    for s in (0, 1, 2):
        # full: 60 + s at training seed 0, 62 + s at seed 1 -> 62, spread 2; no_lcp 70 ± 0.5; others equal full
        def cf(sc, v, k, s=s):
            if v == "no_lcp":
                return 69.5 + k
            return 60.0 + 2 * k + s
        (root / "results" / "ablation" / "eval" / f"summary_seed{s}.json").write_text(json.dumps(_summary(cf)))
    with open(root / "results" / "ablation" / "throughput.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "round", "env_steps", "seconds", "env_steps_per_s"])
        w.writerows([["full", 1, 4096, 1, 100.0], ["no_lcp", 1, 4096, 1, 150.0], ["lstm", 1, 4096, 1, 25.0]])
    done = _run("table.py", root)
    assert done.returncode == 0, done.stderr
    text = (root / "results" / "ablation" / "ablation.md").read_text()
    assert "| stance-push | full | 62.0 ± 1.0 |" in text
    assert "| stance-push | no_lcp | 70.0 ± 0.5 |" in text and "| 1.50 |" in text and "| 0.25 |" in text
    lcp = next(line for line in text.splitlines() if line.startswith("- **LCP**"))
    assert "stance-push CF 11.4% lower with it" in lcp and "stance-push E inside the seed spread" in lcp
    roa = next(line for line in text.splitlines() if line.startswith("- **ROA"))
    assert "CF inside the seed spread" in roa


def test_the_table_refuses_without_the_evaluation(tmp_path):
    done = _run("table.py", _root(tmp_path))
    assert done.returncode == 2 and "summary_seed0.json not found" in done.stderr
