"""results/paper_method/claim.py on hand-made summaries: the verdict per scenario follows the paired intervals of
paper − X at all three seeds (below every claimed baseline: holds; above any: fails; an interval holding 0: not
shown), and actuation impulse holds only between DPC's and the other two."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CLAIM = ROOT / "results" / "paper_method" / "claim.py"
SCENARIOS = ("stance-push", "walk-push", "walk-break")
METRICS = ("contact_force", "motion_energy", "actuation_impulse")


def _entry(cf: float, e: float, ai: float) -> dict:
    return {"contact_force": cf, "motion_energy": e, "actuation_impulse": ai, "fall_rate": 1.0, "inverted_rate": 0.0}


def _summary(ci: dict[str, dict[str, tuple[float, float]]]) -> dict:
    """Every scenario alike: baseline / ztc / dpc with fixed means, paper with the given intervals of paper − X."""
    others = {"baseline": _entry(80, 5, 0.2), "ztc": _entry(120, 6, 0.9), "dpc": _entry(70, 5, 0.01)}
    paper = _entry(60, 4, 0.1)
    paper["paired"] = {x: {m: {"diff": sum(ci[x][m]) / 2, "diff_ci95": list(ci[x][m]), "won": 0.5,
                               "rel": (paper[m] - others[x][m]) / others[x][m]} for m in METRICS} for x in others}
    return {sc: {**others, "paper": paper} for sc in SCENARIOS}


def _claim(tmp_path: Path, summaries: list[dict]) -> str:
    files = []
    for i, s in enumerate(summaries):
        files.append(tmp_path / f"s{i}.json")
        files[-1].write_text(json.dumps(s))
    done = subprocess.run([sys.executable, str(CLAIM), *map(str, files)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


BELOW, ABOVE, TIE = (-2.0, -1.0), (1.0, 2.0), (-1.0, 1.0)


def _ci(cf: tuple, e: tuple, ai_dpc: tuple = ABOVE) -> dict:
    out = {x: {"contact_force": cf, "motion_energy": e, "actuation_impulse": BELOW} for x in ("baseline", "ztc")}
    out["dpc"] = {"contact_force": cf, "motion_energy": e, "actuation_impulse": ai_dpc}
    return out


def test_verdicts_follow_the_intervals_at_every_seed(tmp_path):
    text = _claim(tmp_path, [_summary(_ci(BELOW, BELOW))] * 3)
    assert text.count("| **holds** (below all three at every seed) | **holds** (below all three at every seed) | "
                      "**holds** (10.0–10.0× DPC's) |") == 3
    # one seed with a tie on motion energy: not shown; contact force above at one seed: fails
    mixed = [_summary(_ci(BELOW, BELOW)), _summary(_ci(ABOVE, TIE)), _summary(_ci(BELOW, BELOW))]
    text = _claim(tmp_path, mixed)
    assert "**fails** (above baseline, ztc, dpc)" in text and "**not shown** (a tie with baseline, ztc, dpc)" in text
    # actuation impulse below DPC's: the claim's "slightly above DPC's" fails
    text = _claim(tmp_path, [_summary(_ci(BELOW, BELOW, ai_dpc=BELOW))] * 3)
    assert text.count("**fails** (10.0–10.0× DPC's)") == 3


def test_a_summary_without_paper_is_one_line_and_exit_2(tmp_path):
    s = _summary(_ci(BELOW, BELOW))
    for sc in SCENARIOS:
        del s[sc]["paper"]
    files = [tmp_path / f"s{i}.json" for i in range(3)]
    for f in files:
        f.write_text(json.dumps(s))
    done = subprocess.run([sys.executable, str(CLAIM), *map(str, files)], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "lacks paper" in done.stderr
