"""Fill the README's shipped-policy section (between its ``shipped:start`` / ``shipped:end`` markers) from
``results/shipped/`` and ``results/generalisation/``, and its paper-size baselines (``paper-size:start`` /
``paper-size:end``) from ``results/paper-size/``, its robustness table from ``results/robustness/`` and its
oracle-against-detector table (``deployed:start`` / ``deployed:end``) from ``results/shipped/deployed/`` and the
tuning study's state and confirmation (``tune:start`` / ``tune:end``) from ``results/tune/reward-weights/``, so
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


SHORT = {"contact_force": "contact force", "motion_energy": "motion energy", "actuation_impulse": "actuation impulse"}


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %".replace("-", "−")


def _span(values: list[float], fmt: str = ".0%") -> str:
    lo, hi = min(values), max(values)
    return f"{lo:{fmt}}" if f"{lo:{fmt}}" == f"{hi:{fmt}}" else f"{lo:{fmt}}–{hi:{fmt}}"


def _best_other(algs: dict, metric: str) -> str:
    return min((a for a in algs if a != "ours"), key=lambda a: algs[a][metric])


def _against(entry: dict, other: str, metric: str) -> str:
    """"−5.5 % vs crouch, 95 % interval excludes 0, won 67 % of configs"."""
    c = entry["paired"][other][metric]
    ci = c["diff_ci95"]
    sure = "" if not ci else ", interval excludes 0" if ci[0] > 0 or ci[1] < 0 else ", interval includes 0"
    return f"{_pct(c['rel'])} against {other}{sure}, less in {100 * c['won']:.0f} % of configs"


def headline(summary: dict) -> str:
    """The README's first-screen sentence about the shipped policy, from results/shipped/summary.json."""
    scen = [s for s in SCENARIOS if s in summary and "ours" in summary[s]]
    parts = []
    for metric in ("contact_force", "motion_energy"):
        best = [_best_other(summary[s], metric) for s in scen]
        cmp = [summary[s]["ours"]["paired"][b][metric] for s, b in zip(scen, best)]
        lowest = sum(c["rel"] < 0 for c in cmp)
        sure = sum(bool(c["diff_ci95"]) and c["diff_ci95"][1] < 0 for c in cmp)
        rels = " / ".join(_pct(c["rel"]).removesuffix(" %") for c in cmp)
        parts.append(f"the lowest {SHORT[metric]} of all {len(summary[scen[0]])} algorithms in {lowest} of {len(scen)} "
                     f"scenarios ({rels} % in {' / '.join(scen)} against the next best, {', '.join(best)}; the 95 % "
                     f"interval of the paired difference lies below 0 in {sure} of {len(scen)})")
    ai = [summary[s]["ours"]["actuation_impulse"] / summary[s]["dpc"]["actuation_impulse"] for s in scen]
    inv = summary["walk-push"]["ours"].get("inverted_rate") if "walk-push" in scen else None
    tail = f", and it turns its torso over in {100 * inv:.0f} % of the walking pushes" if inv is not None else ""
    return (f"<!-- headline:start (filled from results/shipped/) -->Under the default push the shipped policy has "
            f"{parts[0]}, and {parts[1]}. Its actuation impulse is {_span(ai, '.1f')}× DPC's{tail}"
            " ([Results](#results)).<!-- headline:end -->")


def findings(summary: dict) -> str:
    """Where ours loses and how thin its margins are: every number from results/shipped/summary.json."""
    scen = [s for s in SCENARIOS if s in summary and "ours" in summary[s]]
    lines = ["<!-- findings:start (filled from results/shipped/) -->"]
    # the policy's own a = 0 controller: ours-a0 where the file has one (a gated policy: the crouch behind its gate)
    own = "ours-a0" if any("ours-a0" in summary[s]["ours"].get("paired", {}) for s in scen) else "crouch"
    what = ("the crouch behind the same hold gate, ours-a0" if own == "ours-a0" else
            "the policy's own action mapping at a = 0")
    prior = [s for s in scen if own in summary[s]["ours"].get("paired", {})]
    if prior:
        lines.append(f"- **What learning adds beyond the crouch** ({what}): " + "; ".join(
            f"{s}: contact force {_against(summary[s]['ours'], own, 'contact_force')}, motion energy "
            f"{_against(summary[s]['ours'], own, 'motion_energy')}" for s in prior) + ".")
    for metric in ("contact_force", "motion_energy"):
        lines.append(f"- **{SHORT[metric].capitalize()} against the best other algorithm** per scenario: " + "; ".join(
            f"{s}: {_against(summary[s]['ours'], _best_other(summary[s], metric), metric)}" for s in scen) + ".")
    lines.append("- **Actuation impulse**: " + "; ".join(
        f"{s} {summary[s]['ours']['actuation_impulse']:.3f} rad/s, {summary[s]['ours']['actuation_impulse'] / summary[s]['dpc']['actuation_impulse']:.1f}× DPC's"
        for s in scen) + " (the stretch goal, not worse than DPC, is "
        + ("met" if all(summary[s]["ours"]["actuation_impulse"] <= summary[s]["dpc"]["actuation_impulse"] for s in scen)
           else "not met") + ").")
    if all("inverted_rate" in summary[s]["ours"] for s in scen):
        lines.append("- **Inversions** (torso up axis below −0.5): " + "; ".join(
            f"{s} ours {100 * summary[s]['ours']['inverted_rate']:.1f} %, DPC {100 * summary[s]['dpc']['inverted_rate']:.1f} %"
            for s in scen) + ".")
    lines.append("- **Falls**: " + "; ".join(
        f"{s} ours {100 * summary[s]['ours']['fall_rate']:.0f} %, DPC {100 * summary[s]['dpc']['fall_rate']:.0f} %"
        for s in scen)
        + " of the rollouts.")
    lines.append("- **Against ZTC**: contact force " + ", ".join(
        f"{_pct(summary[s]['ours']['paired']['ztc']['contact_force']['rel'])} ({s})" for s in scen)
        + " (the stretch goal is −60 %).")
    lines.append("<!-- findings:end -->")
    return "\n".join(lines)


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


def deployed_section() -> str:
    """Every algorithm with the oracle trigger against the same algorithm waiting for the fall detector."""
    summary = json.loads((ROOT / "results" / "shipped" / "deployed" / "summary.json").read_text())
    lines = ["<!-- deployed:start (filled from results/shipped/deployed/) -->",
             "| scenario | algorithm | contact force (N), oracle → detector | motion energy (J), oracle → detector "
             "| fall rate, oracle → detector | detector fired | median latency (s) |",
             "|---|---|---|---|---|---|---|"]
    for sc in SCENARIOS:
        algs = summary.get(sc, {})
        for name, entry in algs.items():
            if "@" in name:
                continue
            det = algs.get(f"{name}@det")
            if det is None:  # Baseline: its walker keeps control, there is nothing to hand over
                lines.append(f"| {sc} | {name} | {entry['contact_force']:.1f} | {entry['motion_energy']:.2f} | "
                             f"{100 * entry['fall_rate']:.0f} % | – | – |")
                continue
            latency = det.get("median_trigger_latency")
            lines.append(
                f"| {sc} | {name} | {entry['contact_force']:.1f} → {det['contact_force']:.1f} | "
                f"{entry['motion_energy']:.2f} → {det['motion_energy']:.2f} | {100 * entry['fall_rate']:.0f} → "
                f"{100 * det['fall_rate']:.0f} % | {100 * det['detected_rate']:.0f} % | "
                + ("–" if latency is None else f"{latency:.2f}") + " |")
    return "\n".join(lines) + "\n<!-- deployed:end -->"


TUNE_STUDY = ROOT / "results" / "tune" / "reward-weights" / "study.db"


def tune_section(sqlite_file: Path = TUNE_STUDY, name: str = "reward-weights") -> str:
    """The project's study: trial counts, the spread of the complete trials' scores, the confirmation table and
    how the confirmed best's reward weights differ from the hand-made recipe the study started from."""
    import statistics

    import numpy as np
    from optuna.trial import TrialState

    from g1fall.learn.tune import read_study, state_counts

    trials, attrs = read_study(sqlite_file, name)
    settings, done = attrs["settings"], attrs.get("confirm", {})
    n = state_counts(trials)
    complete = sorted((t for t in trials if t.state == TrialState.COMPLETE), key=lambda t: t.value)
    scores = [t.value for t in complete]
    seed = settings["selection_seed"]
    confirm_seeds = sorted({int(s) for scored in done.values() for s in scored})
    rows = []
    for t in complete:
        if str(t.number) in done and all(str(s) in done[str(t.number)] for s in confirm_seeds):
            per_seed = [t.value, *(done[str(t.number)][str(s)] for s in confirm_seeds)]
            rows.append((t, per_seed, float(np.mean(per_seed)), float(np.std(per_seed, ddof=1))))
    rows.sort(key=lambda r: r[2])
    lines = [f"<!-- tune:start (filled from {sqlite_file.relative_to(ROOT)}) -->",
             f"It holds {n[TrialState.COMPLETE] + n[TrialState.PRUNED]} finished trials: {n[TrialState.COMPLETE]} "
             f"complete and {n[TrialState.PRUNED]} pruned ({n[TrialState.FAIL]} FAIL, which do not count). The complete "
             f"trials score {min(scores):.3f}–{max(scores):.3f} at subset seed {seed} (median "
             f"{statistics.median(scores):.3f}, sd {statistics.stdev(scores):.3f}; 1.0 = as good as the best scripted "
             "controller on every metric)."]
    if rows:
        lines += ["", f"The confirmation rescored the {len(rows)} best at subset seeds "
                  f"{', '.join(map(str, confirm_seeds))}:", "",
                  "| trial | " + " | ".join(f"seed {s}" for s in [seed, *confirm_seeds]) + " | mean | sd |",
                  "|---" * (len(confirm_seeds) + 4) + "|"]
        for i, (t, per_seed, mean, sd) in enumerate(rows):
            label = f"**{t.number}** (`best.yml`)" if i == 0 else str(t.number)
            mean_txt = f"**{mean:.3f}**" if i == 0 else f"{mean:.3f}"
            lines.append(f"| {label} | " + " | ".join(f"{x:.3f}" for x in per_seed) + f" | {mean_txt} | {sd:.3f} |")
        best, runner_up = rows[0], rows[1] if len(rows) > 1 else None
        if runner_up:
            gap = runner_up[2] - best[2]
            sds = [r[3] for r in rows]
            # the standard error of a 4-seed mean: sd / √4
            verdict = "a tie" if gap < 2 * max(sds) / np.sqrt(len(best[1])) else "ahead"
            lines += ["", f"Trial {best[0].number} and trial {runner_up[0].number} are {verdict}: {gap:.3f} apart, "
                      f"against an sd of {min(sds):.3f}–{max(sds):.3f} for each trial's {len(best[1])} scores."]
        ua = best[0].user_attrs
        lines += ["", f"At seed {seed} trial {best[0].number}'s policy (500k steps) has contact force "
                  f"{ua['contact_force_vs_scripted']:.3f}, motion energy {ua['motion_energy_vs_scripted']:.3f} and "
                  f"actuation impulse {ua['actuation_impulse_vs_scripted']:.2f} × the best scripted controller's."]
        base = settings["base"]["reward_weights"]
        weights = {k.removeprefix("w_"): v for k, v in best[0].params.items() if k.startswith("w_")}
        # the study samples magnitudes (the sign is the paper's); compare magnitudes
        ratios = sorted(((k, abs(v / base[k])) for k, v in weights.items() if base.get(k)),
                        key=lambda kv: -abs(np.log(kv[1])))
        lines += ["", f"Trial {best[0].number}'s reward weights against the hand-made recipe the study started from "
                  "(`hyperparams/ppo.yml`): " + ", ".join(f"{k} ×{r:.2g}" for k, r in ratios) + "."]
    return "\n".join(lines) + "\n<!-- tune:end -->"


def _fill(text: str, marker: str, body: str) -> str:
    if f"<!-- {marker}:start" not in text:
        raise SystemExit(f"README.md has no <!-- {marker}:start --> marker")
    return re.sub(rf"<!-- {marker}:start.*?<!-- {marker}:end -->", lambda _m: body, text, flags=re.S)


def main() -> None:
    readme = ROOT / "README.md"
    shipped = json.loads((ROOT / "results" / "shipped" / "summary.json").read_text())
    text = _fill(readme.read_text(), "shipped", section())
    text = _fill(text, "headline", headline(shipped))
    text = _fill(text, "findings", findings(shipped))
    text = _fill(text, "paper-size", paper_size_section())
    if (ROOT / "results" / "robustness" / "summary.json").is_file():
        text = _fill(text, "robustness", robustness_section())
    text = _fill(text, "deployed", deployed_section())
    if TUNE_STUDY.is_file():
        text = _fill(text, "tune", tune_section())
    readme.write_text(text)
    print("README.md: headline, shipped-policy, findings, paper-size, robustness, deployed and tune sections updated")


if __name__ == "__main__":
    main()
