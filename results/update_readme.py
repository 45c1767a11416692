"""Fill the README's shipped-policy section (between its ``shipped:start`` / ``shipped:end`` markers) from
``results/shipped/`` and ``results/generalisation/``, and its paper-size baselines (``paper-size:start`` /
``paper-size:end``) from ``results/paper-size/`` and its robustness table from ``results/robustness/``, so
that no number there is typed by hand.

    python results/update_readme.py
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from g1fall.bench.report import bracing, bracing_markdown, paired_markdown, robustness_markdown, summary_markdown
from g1fall.bench.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parent.parent
GENERALISATION = (
    ("stance", "stance-push 450 / 650 N × 22.5°, 112.5°, 202.5°, 292.5° × 3 bodies (24 configs)"),
    ("walkpush", "walk-push 600 N × the same 4 directions × 3 bodies × 0.3 / 0.6 m/s (24 configs)"),
    ("walkbreak", "walk-break, right-leg failures (6 actuators × 3 speeds, 18 configs)"),
)


def generalisation_table() -> str:
    lines = ["| grid (4 rollouts per config, seed 0) | contact force (N), low to high | motion energy (J), low to high |",
             "|---|---|---|"]
    for name, label in GENERALISATION:
        path = ROOT / "results" / "generalisation" / f"{name}_summary.json"
        if not path.is_file():
            continue
        algs = next(iter(json.loads(path.read_text()).values()))

        def ranking(metric: str, digits: int) -> str:
            order = sorted(algs, key=lambda a: algs[a][metric])
            return " < ".join(f"{a} {algs[a][metric]:.{digits}f}" for a in order)

        lines.append(f"| {label} | {ranking('contact_force', 1)} | {ranking('motion_energy', 2)} |")
    return "\n".join(lines) + "\n"


def section() -> str:
    summary = json.loads((ROOT / "results" / "shipped" / "summary.json").read_text())
    return f"""<!-- shipped:start (filled from results/shipped/ and results/generalisation/) -->
{summary_markdown(summary)}
Ours minus each other algorithm on the same rollouts (negative = less damage): mean difference, relative
difference, 95 % interval over configs (bootstrap), and the share of configs in which ours has less:

{paired_markdown(summary)}
![aggregated damage, shipped policy](results/shipped/aggregate.png)

**Bracing** (`g1fall report` on the same run; push scenarios, falls grouped by push direction; "wrist/hand
first" = the share of falls in which a wrist or hand link touches the floor before torso, head or pelvis):

{bracing_markdown(bracing(ROOT / "results" / "shipped"))}
**Generalisation** to grids the policy was neither trained on as a benchmark grid nor selected on
(`g1fall evaluate` with grid overrides; commands in `results/generalisation/README.md`):

{generalisation_table()}<!-- shipped:end -->"""


def _claim(algs: dict, holds: bool, text: str, worst_of: str | None = None, metric: str = "") -> str:
    if holds:
        return f"holds ({text})"
    worst = max((a for a in algs if a != "ours"), key=lambda a: algs[a][metric]) if worst_of else None
    return f"**does not hold**: {worst} is worst ({text})" if worst else f"**does not hold** ({text})"


def claims_table(summary: dict) -> str:
    """The paper's ranking of the non-learned algorithms, claim by claim, from a summary."""
    rows = {"ZTC worst on contact force": [], "ZTC worst on motion energy": [], "ZTC worst on actuation impulse": [],
            "DPC lowest actuation impulse": [], "Baseline worse than DPC on contact force": [],
            "Baseline worse than DPC on actuation impulse": []}
    digits = {"contact_force": 1, "motion_energy": 2, "actuation_impulse": 3}
    scenarios = [sc for sc in SCENARIOS if sc in summary]
    for sc in scenarios:
        algs = {a: v for a, v in summary[sc].items() if a in ("baseline", "ztc", "dpc")}

        def v(a: str, m: str) -> str:
            return f"{algs[a][m]:.{digits[m]}f}"

        for m, label in (("contact_force", "contact force"), ("motion_energy", "motion energy"),
                         ("actuation_impulse", "actuation impulse")):
            others = [a for a in algs if a != "ztc"]
            holds = all(algs["ztc"][m] > algs[a][m] for a in others)
            rows[f"ZTC worst on {label}"].append(_claim(
                algs, holds, f"ZTC {v('ztc', m)} vs " + ", ".join(f"{a} {v(a, m)}" for a in others), True, m))
        ai = "actuation_impulse"
        rows["DPC lowest actuation impulse"].append(_claim(
            algs, all(algs["dpc"][ai] < algs[a][ai] for a in algs if a != "dpc"),
            f"DPC {v('dpc', ai)} vs " + ", ".join(f"{a} {v(a, ai)}" for a in algs if a != "dpc")))
        for m, label in (("contact_force", "contact force"), (ai, "actuation impulse")):
            rows[f"Baseline worse than DPC on {label}"].append(_claim(
                algs, algs["baseline"][m] > algs["dpc"][m], f"{v('baseline', m)} vs {v('dpc', m)}"))
    lines = ["| claim | " + " | ".join(scenarios) + " |", "|---" * (len(scenarios) + 1) + "|"]
    lines += [f"| {claim} | " + " | ".join(cells) + " |" for claim, cells in rows.items()]
    return "\n".join(lines) + "\n"


def paper_size_section() -> str:
    summary = json.loads((ROOT / "results" / "paper-size" / "summary.json").read_text())
    return f"""<!-- paper-size:start (filled from results/paper-size/) -->
{summary_markdown(summary)}
![aggregated damage](results/paper-size/aggregate.png)

**The paper's ranking, claim by claim** (what the physics gives here; the world was not tuned to match):

{claims_table(summary)}<!-- paper-size:end -->"""


def robustness_section() -> str:
    summary = json.loads((ROOT / "results" / "robustness" / "summary.json").read_text())
    return f"""<!-- robustness:start (filled from results/robustness/) -->
{robustness_markdown(summary)}
![robustness](results/robustness/robustness.png)
<!-- robustness:end -->"""


def _fill(text: str, marker: str, body: str) -> str:
    if f"<!-- {marker}:start" not in text:
        raise SystemExit(f"README.md has no <!-- {marker}:start --> marker")
    return re.sub(rf"<!-- {marker}:start.*?<!-- {marker}:end -->", lambda _m: body, text, flags=re.S)


def main() -> None:
    readme = ROOT / "README.md"
    text = _fill(readme.read_text(), "shipped", section())
    text = _fill(text, "paper-size", paper_size_section())
    if (ROOT / "results" / "robustness" / "summary.json").is_file():
        text = _fill(text, "robustness", robustness_section())
    readme.write_text(text)
    print("README.md: shipped-policy, paper-size and robustness sections updated")


if __name__ == "__main__":
    main()
