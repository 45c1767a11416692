"""Fill the generated parts of README.md and of the docs pages from the committed result files, between their
``<!-- NAME:start ... -->`` / ``<!-- NAME:end -->`` markers, so that no number there is typed by hand:

- ``headline`` (README.md, docs/index.md) and ``results-table`` (README.md): from ``results/shipped/``;
- ``shipped`` (the shipped policy's tables, figure, bracing and generalisation), ``findings`` and ``paper-size``
  (docs/results.md): from ``results/shipped/``, ``results/generalisation/`` and ``results/paper-size/``;
- ``robustness`` (docs/robustness.md): from ``results/robustness/``;
- ``deployed`` (docs/deployment.md): the oracle-against-detector table, from ``results/shipped/deployed/``;
- ``tune`` (docs/tuning.md): the tuning study's state and confirmation, from ``results/tune/reward-weights/``;
- ``metadata`` (docs/deviations.md): what the shipped file's metadata records beside the paper's recipe, from
  ``g1fall/data/ours.onnx`` and ``hyperparams/paper.yml``;
- ``hardest`` (docs/results.md): the cells where Baseline falls in ≥ 90 % and every push direction, ours against
  the crouch and DPC at seeds 0, 1, 2, from ``results/shipped/configs*.csv`` through the cell view.

A figure's path is written relative to the file it goes into (README.md at the root, the pages in docs/).

    python results/update_readme.py            # rewrite the files
    python results/update_readme.py --check    # exit 1, naming the files, if one differs from what it would write
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path

from g1fall.bench import cells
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


def section(prefix: str = "") -> str:
    """The shipped policy's tables and figure; ``prefix`` leads from the file they go into to the repository root."""
    summary = json.loads((ROOT / "results" / "shipped" / "summary.json").read_text())
    return f"""<!-- shipped:start (filled from results/shipped/ and results/generalisation/) -->

{summary_markdown(summary)}
Ours minus each other algorithm on the same rollouts (negative = less damage): mean difference, relative
difference, 95 % interval over configs (bootstrap), and the share of configs in which ours has less:

{paired_markdown(summary)}
![aggregated damage, shipped policy]({prefix}results/shipped/aggregate.png)

**Bracing** (`g1fall report` on the same run; push scenarios, falls grouped by push direction; "wrist/hand
first" = the share of falls in which a wrist or hand link touches the floor before torso, head or pelvis):

{bracing_markdown(bracing(ROOT / "results" / "shipped"))}
**Generalisation** to grids the policy was neither trained on as a benchmark grid nor selected on
(`g1fall evaluate` with grid overrides; commands in `results/generalisation/README.md`):

{generalisation_table()}
<!-- shipped:end -->"""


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


def results_table(summary: dict) -> str:
    """The README's one results table: every default algorithm in the three scenarios, with 95 % intervals."""
    return f"<!-- results-table:start (filled from results/shipped/) -->\n\n{summary_markdown(summary)}\n<!-- results-table:end -->"


def headline(summary: dict, link: str = "#results") -> str:
    """The first-screen sentence about the shipped policy, from results/shipped/summary.json; ``link`` leads to the
    results it sums up."""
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
            f" ([Results]({link})).<!-- headline:end -->")


def findings(summary: dict) -> str:
    """Where ours loses and how thin its margins are: every number from results/shipped/summary.json."""
    scen = [s for s in SCENARIOS if s in summary and "ours" in summary[s]]
    lines = ["<!-- findings:start (filled from results/shipped/) -->", ""]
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
    lines += ["", "<!-- findings:end -->"]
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


def paper_size_section(prefix: str = "") -> str:
    summary = json.loads((ROOT / "results" / "paper-size" / "summary.json").read_text())
    return f"""<!-- paper-size:start (filled from results/paper-size/) -->

{summary_markdown(summary)}
![aggregated damage]({prefix}results/paper-size/aggregate.png)

**The paper's ranking, claim by claim** (what the physics gives here; the world was not tuned to match):

{claims_table(summary)}
<!-- paper-size:end -->"""


def robustness_section(prefix: str = "") -> str:
    summary = json.loads((ROOT / "results" / "robustness" / "summary.json").read_text())
    return f"""<!-- robustness:start (filled from results/robustness/) -->

{robustness_markdown(summary)}
![robustness]({prefix}results/robustness/robustness.png)

<!-- robustness:end -->"""


PAPER_CLAIM = ROOT / "results" / "paper_method" / "claim.md"


def paper_claim_section() -> str:
    """The paper's claim per scenario for the paper's own method, copied from results/paper_method/claim.md (which
    results/paper_method/claim.py writes from the seeds 0-2 summaries beside it)."""
    text = PAPER_CLAIM.read_text()
    table = re.search(r"## The claim, per scenario\n\n(\|.*?)\n\n", text, flags=re.S)
    if table is None:
        raise SystemExit(f"{PAPER_CLAIM.relative_to(ROOT)}: no '## The claim, per scenario' table")
    return f"<!-- paper-claim:start (filled from results/paper_method/claim.md) -->\n\n{table.group(1)}\n\n<!-- paper-claim:end -->"


def deployed_section() -> str:
    """Every algorithm with the oracle trigger against the same algorithm waiting for the fall detector."""
    summary = json.loads((ROOT / "results" / "shipped" / "deployed" / "summary.json").read_text())
    lines = ["<!-- deployed:start (filled from results/shipped/deployed/) -->", "",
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
    return "\n".join(lines) + "\n\n<!-- deployed:end -->"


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
    lines = [f"<!-- tune:start (filled from {sqlite_file.relative_to(ROOT)}) -->", "",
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
    return "\n".join(lines) + "\n\n<!-- tune:end -->"


def _weights_unlike(weights: dict, table: dict) -> str:
    """The reward weights of ``weights`` that Table I (``table``) lacks or sets otherwise."""
    def same(a: float, b: float) -> bool:
        return abs(a - b) <= 1e-4 * max(abs(a), abs(b))
    diff = [f"`{k}` {v:g}" + ("" if k not in table else f" (Table I: {table[k]:g})") for k, v in weights.items()
            if k not in table or not same(v, table[k])]
    diff += [f"`{k}` 0 (Table I: {v:g})" for k, v in table.items() if k not in weights]
    return ", ".join(diff) or "none"


ROW_LABELS = ("networks", "action centre (`crouch`, rad)", "leg PD gains (`leg_gain_scale` × the fall-protection PD)",
              "reward weights unlike Table I", "scripted gate", "curriculum p at the network's step; the run's env steps",
              "training command")


def _metadata_column(meta: dict, table: dict) -> list[str]:
    """A packaged file's metadata in the rows of ROW_LABELS."""
    two = "fault_output" in meta
    nets = (f"2: `action` after a push ({meta['model_file']}, {int(meta['num_timesteps']):,} env steps) and "
            f"`{meta['fault_output']}` once an actuator has failed ({meta['fault_model_file']}, "
            f"{int(meta['fault_num_timesteps']):,} env steps)") if two else \
        f"1 ({meta['model_file']}, {int(meta['num_timesteps']):,} env steps)"
    weights = _weights_unlike(json.loads(meta["reward_weights"]), table)
    if two:
        weights = f"push network: {weights}; fault network: " + _weights_unlike(
            json.loads(meta["fault_reward_weights"]), table)
    gate = json.loads(meta["hold_gate"]) if "hold_gate" in meta else None
    gate_text = "none" if gate is None else (
        f"after a fault of {', '.join(gate.get('walker_faults', [])) or 'no actuator'}: the walker until the fall "
        f"detector fires; after another fault at a commanded speed ≤ {gate['max_speed']} m/s: DPC's stiff hold "
        f"until the release rule `{meta['hold_release_rule']}` fires; otherwise the network at once")

    def record(prefix: str = "") -> str:
        p, total = meta.get(f"{prefix}curriculum_p"), meta.get(f"{prefix}run_timesteps")
        return f"p {p or 'not recorded'}; " + (f"{int(total):,} env steps" if total else "run length not recorded")
    curriculum = record() + (f" (fault network: {record('fault_')})" if two else "")
    command = f"`{meta['train_command']}`" + (f"; `{meta['fault_train_command']}`" if two else "")
    return [nets, meta["crouch"], meta["leg_gain_scale"], weights, gate_text, curriculum, command]


def shipped_metadata() -> str:
    """What the packaged files' metadata (g1fall/data/ours.onnx, and paper.onnx once it ships) says about how they
    were made, beside the paper's recipe (hyperparams/paper.yml): the facts the Deviations page stands on."""
    import onnxruntime as ort
    import yaml

    from g1fall.sim.assets import paper_policy_file, shipped_policy

    paper = next(iter(yaml.safe_load((ROOT / "hyperparams" / "paper.yml").read_text()).values()))
    table, env = paper["reward_weights"], paper["env"]
    files = [("the shipped file's metadata (`ours`)", shipped_policy())]
    if paper_policy_file().is_file():
        files.append(("`paper`'s file's metadata", paper_policy_file()))
    columns = [_metadata_column(ort.InferenceSession(str(f)).get_modelmeta().custom_metadata_map, table)
               for _, f in files]
    recipe = ["1", f"{env['crouch']:g}", f"{env['leg_gain_scale']:g}", "none", "none",
              f"p = 1 at {paper['curriculum']['progress_fraction']:g} of the run; {int(paper['n_timesteps']):,} env "
              "steps", "`g1fall train --hyperparams hyperparams/paper.yml`"]
    lines = ["<!-- metadata:start (filled from g1fall/data/ and hyperparams/paper.yml) -->", "",
             "| | " + " | ".join(name for name, _ in files) + " | the paper's recipe (`hyperparams/paper.yml`) |",
             "|---|" + "---|" * (len(files) + 1)]
    for i, label in enumerate(ROW_LABELS):
        lines.append(f"| {label} | " + " | ".join(c[i] for c in columns) + f" | {recipe[i]} |")
    return "\n".join(lines) + "\n\n<!-- metadata:end -->"


SEED_CONFIGS = (("0", "configs.csv"), ("1", "configs_seed1.csv"), ("2", "configs_seed2.csv"))
RIVALS = ("crouch", "dpc")


def _views(kind: str) -> dict[str, dict[tuple, dict[str, dict]]]:
    """Per seed: {group key: {algorithm: cell-view entry}} of results/shipped's configs files."""
    import csv

    out = {}
    for seed, name in SEED_CONFIGS:
        with open(ROOT / "results" / "shipped" / name, newline="") as f:
            entries = cells.view(csv.DictReader(f), kind)
        groups: dict[tuple, dict[str, dict]] = {}
        for e in entries:
            groups.setdefault(tuple(e[c] for c in cells.KEY_COLUMNS[kind]), {})[e["algorithm"]] = e
        out[seed] = groups
    return out


def _over_seeds(per_seed: dict, key: tuple, alg: str, metric: str) -> list[float]:
    return [per_seed[s][key][alg][metric] for s, _ in SEED_CONFIGS]


def hardest_section() -> str:
    """The hardest cells (Baseline falls in ≥ 90 % at seed 0) and the push directions: ours, the crouch and DPC at
    seeds 0, 1, 2 (mean, and ours' range over the seeds); whether ours is below both at every seed (cells) or
    above either by more than its own range (directions)."""
    cell_view, dir_view = _views("cells"), _views("directions")
    lines = ["<!-- hardest:start (filled from results/shipped/configs*.csv) -->", "",
             "| scenario | cell | Baseline falls | CF ours (range) / crouch / DPC (N) | E ours (range) / crouch / DPC (J) "
             "| ours below both at seeds 0–2 |", "|---|---|---|---|---|---|"]
    for key, algs in cell_view["0"].items():
        if not algs["ours"]["hardest"]:
            continue
        e = algs["ours"]
        label = " ".join(str(v) for v in (e["body"] or e["broken"], f"{e['force']} N" if e["force"] else "") if v)
        row, below = [], []
        for metric, fmt in (("contact_force", ".1f"), ("motion_energy", ".2f")):
            ours = _over_seeds(cell_view, key, "ours", metric)
            rivals = [_over_seeds(cell_view, key, r, metric) for r in RIVALS]
            row.append(f"{sum(ours) / 3:{fmt}} ({min(ours):{fmt}}–{max(ours):{fmt}}) / "
                       + " / ".join(f"{sum(v) / 3:{fmt}}" for v in rivals))
            below.append(all(o < min(r[i] for r in rivals) for i, o in enumerate(ours)))
        verdict = {(True, True): "yes", (True, False): "CF only", (False, True): "E only"}.get(tuple(below), "no")
        falls = _over_seeds(cell_view, key, "ours", "baseline_fall_rate")
        fell = f"{min(falls):.0%}" if min(falls) == max(falls) else f"{min(falls):.0%}–{max(falls):.0%}"
        lines.append(f"| {e['scenario']} | {label} | {fell} | {row[0]} | {row[1]} | "
                     f"{verdict} |")
    lines += ["", "| scenario | push direction | CF ours (range) / crouch / DPC (N) | ours above a rival by more than "
              "its range |", "|---|---|---|---|"]
    for key, algs in dir_view["0"].items():
        e = algs["ours"]
        ours = _over_seeds(dir_view, key, "ours", "contact_force")
        spread = max(ours) - min(ours)
        rivals = {r: sum(_over_seeds(dir_view, key, r, "contact_force")) / 3 for r in RIVALS}
        worse = [f"{r} (+{sum(ours) / 3 - v:.1f} N)" for r, v in rivals.items() if sum(ours) / 3 - v > spread]
        lines.append(f"| {e['scenario']} | {float(e['direction']):g}° | {sum(ours) / 3:.1f} ({min(ours):.1f}–"
                     f"{max(ours):.1f}) / " + " / ".join(f"{v:.1f}" for v in rivals.values())
                     + f" | {', '.join(worse) or 'no'} |")
    return "\n".join(lines + ["", "<!-- hardest:end -->"])


def _fill(text: str, marker: str, body: str) -> str:
    return re.sub(rf"<!-- {marker}:start.*?<!-- {marker}:end -->", lambda _m: body, text, flags=re.S)


# the files that hold generated parts; each marker must be in at least one of them
TARGETS = ("README.md", "docs/index.md", "docs/results.md", "docs/robustness.md", "docs/deployment.md",
           "docs/tuning.md", "docs/deviations.md")


def bodies() -> dict[str, Callable[[str], str]]:
    """marker -> its body for a file whose path to the repository root is the given prefix ("" or "../")."""
    shipped = json.loads((ROOT / "results" / "shipped" / "summary.json").read_text())
    out: dict[str, Callable[[str], str]] = {
        "headline": lambda prefix: headline(shipped, "results.md" if prefix else "#results"),
        "results-table": lambda prefix: results_table(shipped),
        "shipped": section,
        "findings": lambda prefix: findings(shipped),
        "paper-size": paper_size_section,
        "deployed": lambda prefix: deployed_section(),
        "metadata": lambda prefix: shipped_metadata(),
        "hardest": lambda prefix: hardest_section(),
    }
    if (ROOT / "results" / "robustness" / "summary.json").is_file():
        out["robustness"] = robustness_section
    if PAPER_CLAIM.is_file():
        out["paper-claim"] = lambda prefix: paper_claim_section()
    if TUNE_STUDY.is_file():
        out["tune"] = lambda prefix: tune_section()
    return out


def rendered() -> dict[Path, str]:
    """Each target file as this script writes it (every marker it holds filled)."""
    makers, found, out = bodies(), set(), {}
    for name in TARGETS:
        path = ROOT / name
        text = path.read_text()
        prefix = os.path.relpath(ROOT, path.parent)
        prefix = "" if prefix == "." else prefix + "/"
        for marker, make in makers.items():
            if f"<!-- {marker}:start" in text:
                if f"<!-- {marker}:end -->" not in text:
                    raise SystemExit(f"{name}: <!-- {marker}:start --> without its <!-- {marker}:end -->")
                text = _fill(text, marker, make(prefix))
                found.add(marker)
        out[path] = text
    missing = sorted(set(makers) - found)
    if missing:
        raise SystemExit(f"no file of {', '.join(TARGETS)} has the marker(s) {', '.join(missing)}")
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv not in ([], ["--check"]):
        raise SystemExit(f"unknown arguments {' '.join(argv)}; accepted: none or --check")
    files = rendered()
    stale = [p for p, text in files.items() if p.read_text() != text]
    if argv == ["--check"]:
        for p in stale:
            print(f"{p.relative_to(ROOT)} differs from what results/update_readme.py writes")
        return 1 if stale else 0
    for p in stale:
        p.write_text(files[p])
    print(f"generated parts updated in {len(files)} files ({len(stale)} changed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
