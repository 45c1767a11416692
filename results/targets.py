"""Issue #13's targets for the shipped policy, checked on the committed evaluations of results/shipped/.

    python results/targets.py            # prints the table; results/ship.sh writes it to results/shipped/targets.md
    python results/targets.py results/heldout > results/heldout/targets.md   # the same checks at held-out seeds

Reads ``summary.json`` + ``configs.csv`` (seed 0) and ``summary_seed<N>.json`` + ``configs_seed<N>.csv`` (the
other seeds). Per seed and scenario: ours' margin below the best other algorithm (every algorithm in the file,
the Baseline and the crouch included) for contact force (target ≥ 10 %) and motion energy (≥ 5 %); the share
of configs in which ours is the lowest of all (≥ 80 % / ≥ 70 %); walk-break falls against DPC, overall and per
broken actuator at 0.15 m/s; and the two stretch goals (actuation impulse ≤ DPC's, contact force ≥ 60 % below
ZTC's). The shares are split by Baseline's fall rate per config (the configs where the walker stays up are where
a controller that takes over at the event and falls cannot win). Then, per factor of each scenario (force,
direction, body, speed, broken actuator) and per level of it, ours' mean over that level's configs against the lowest other algorithm's mean there, at every seed: a
grand mean can hide a level that ours loses.

With ``deployed/`` beside them (``g1fall evaluate --scenario all --trigger both --rollouts 4 --seed 0``: every
algorithm with the oracle trigger and, for the fall controllers, with the fall detector), it also checks the
deployed system, ours@det (the walker keeps control until the detector fires), against every other entry of
that run, oracle and detector alike; there a config in which the detector never fires is a tie with Baseline
(the same rollouts), so the share is given both as "not beaten" (≤) and as strictly lowest.
"""

from __future__ import annotations

import csv
import json
import math
import re
import sys
from collections import defaultdict
from pathlib import Path

SHIPPED = Path(__file__).resolve().parent / "shipped"
PAPER_SIZE = Path(__file__).resolve().parent / "paper-size"
WINDOW_RUNS = Path(__file__).resolve().parent / "window"
SCENARIOS = ("stance-push", "walk-push", "walk-break")
TARGET = {"contact_force": (0.10, 0.80), "motion_energy": (0.05, 0.70)}  # (margin, share of configs)
SHORT = {"contact_force": "CF", "motion_energy": "E"}


def csv_rows(path: Path) -> list[dict]:
    """The rows of a ``configs.csv`` (one per scenario × config × algorithm)."""
    with path.open() as f:
        return list(csv.DictReader(f))


def seeds(folder: Path) -> list[tuple[int, dict, list[dict]]]:
    """[(seed, summary, config rows)] for every seed whose summary and configs.csv are both in ``folder``."""
    found = []
    for summary_file in sorted(folder.glob("summary*.json")):
        m = re.fullmatch(r"summary(?:_seed(\d+))?\.json", summary_file.name)
        if not m:
            continue
        csv_file = folder / ("configs.csv" if m[1] is None else f"configs_seed{m[1]}.csv")
        if not csv_file.is_file():
            continue
        found.append((int(m[1] or 0), json.loads(summary_file.read_text()), csv_rows(csv_file)))
    return sorted(found, key=lambda s: s[0])


def ours_lowest(vals: dict[str, float]) -> bool:
    """Whether ours has the strictly lowest of one config's values (algorithm → value)."""
    return vals["ours"] < min(v for a, v in vals.items() if a != "ours")


def config_shares(rows: list[dict], scenario: str, metric: str, name: str = "ours", rivals: list[str] | None = None,
                  tol: float = 0.0) -> tuple[float, float]:
    """(not beaten, strictly lowest): the shares of the scenario's configs in which no rival has a lower value than
    ``name`` (ties included: where the gate leaves the robot to the walker, ours is Baseline's rollout, bit for bit)
    and in which ``name``'s is below every rival's. ``rivals``: every other algorithm unless given; ``tol``: the
    relative margin a difference must exceed to count."""
    vals = list(config_values(rows, scenario, metric).values())
    best = [min(v for a, v in c.items() if a != name and (rivals is None or a in rivals)) for c in vals]
    mine = [c[name] for c in vals]
    not_beaten = sum(o <= b * (1 + tol) for o, b in zip(mine, best)) / len(mine)
    lowest = sum(o < b * (1 - tol) for o, b in zip(mine, best)) / len(mine)
    return not_beaten, lowest


def falls_at_slow_walk(rows: list[dict]) -> dict[str, tuple[float, float]]:
    """{broken actuator: (ours' fall rate, DPC's)} in the walk-break configs at 0.15 m/s."""
    rates: dict[str, dict[str, float]] = defaultdict(dict)
    for r in rows:
        if r["scenario"] == "walk-break" and abs(float(r["speed"]) - 0.15) < 1e-6:
            rates[r["broken"]][r["algorithm"]] = float(r["fall_rate"])
    return {b: (v["ours"], v["dpc"]) for b, v in sorted(rates.items())}


def seed_run_json(folder: Path) -> Path:
    """The run.json of the tables' first seed in ``folder`` (``run.json``, or ``run_seed<N>.json``)."""
    if (folder / "run.json").is_file():
        return folder / "run.json"
    found = sorted(folder.glob("run_seed*.json"))
    return found[0] if found else folder / "run.json"


def policy_hash(run_file: Path) -> str | None:
    """The sha256 of the file ``ours`` ran in a run (its ``run.json``), None where it is not recorded."""
    try:
        return json.loads(run_file.read_text())["algorithms"]["ours"]["policy_sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def same_policy(run_file: Path, reference: Path) -> bool:
    """Whether a run beside the tables evaluated the same ``ours`` file as the tables' own run: after a new policy
    is shipped, a longer-window or paper-size run of the old one must not be read as the new one's."""
    found = policy_hash(run_file)
    return found is not None and found == policy_hash(reference)


FALLS_HEADER = ("| seed | ours | DPC | Baseline | overall ≤ DPC | actuators at 0.15 m/s where ours falls more (ours vs "
                "DPC) | configs where the walker never falls and ours does |")


def walker_stands_ours_falls(rows: list[dict]) -> list[str]:
    """The walk-break configs in which Baseline (the walker left in control) never falls and ours falls at least once:
    the robots that ours drops and the robot's own walking policy keeps up."""
    rates = config_values(rows, "walk-break", "fall_rate")
    return [c for c, v in rates.items() if v.get("baseline") == 0 and v.get("ours", 0) > 0]  # no Baseline: none


def falls_row(seed: int, summary: dict, rows: list[dict]) -> str:
    """One row of the walk-break falls table: ours, DPC and Baseline overall, the actuators at 0.15 m/s where ours
    falls more often than DPC, and the configs where the walker never falls and ours does."""
    wb = summary["walk-break"]
    slow = falls_at_slow_walk(rows)
    worse = [b for b, (o, d) in slow.items() if o > d]
    dropped = walker_stands_ours_falls(rows)
    base = f"{100 * wb['baseline']['fall_rate']:.0f} %" if "baseline" in wb else "–"
    return (f"| {seed} | {100 * wb['ours']['fall_rate']:.0f} % | {100 * wb['dpc']['fall_rate']:.0f} % "
            f"| {base} | {mark(wb['ours']['fall_rate'] <= wb['dpc']['fall_rate'])} | "
            + ("none" if not worse else ", ".join(f"{b} ({100 * slow[b][0]:.0f} vs {100 * slow[b][1]:.0f} %)"
                                                  for b in worse))
            + f" | {len(dropped)}" + (f": {', '.join(dropped)}" if dropped else "") + " |")


def window_falls_table(folder: Path = WINDOW_RUNS, reference: Path | None = None) -> list[str]:
    """The walk-break falls table again for the runs recorded longer (``g1fall evaluate --scenario walk-break
    --window 6``, one folder per seed: ``walk-break_<W>s_seed<S>/``), the same rollouts as the 3 s ones; with a
    ``reference`` run.json, only the runs of the same policy file (a line says how many others were left out)."""
    runs, stale = [], 0
    for run in sorted(folder.glob("walk-break_*s_seed*")):
        if reference is not None and not same_policy(run / "run.json", reference):
            stale += 1
            continue
        m = re.fullmatch(r"walk-break_([\d.]+)s_seed(\d+)", run.name)
        if m and (run / "summary.json").is_file() and (run / "configs.csv").is_file():
            runs.append((float(m[1]), int(m[2]), json.loads((run / "summary.json").read_text()),
                         csv_rows(run / "configs.csv")))
    note = (["", f"({stale} longer-window run(s) in `{folder.name}/` evaluated another policy file and are left out: "
             "rerun them for the shipped one.)"] if stale else [])
    if not runs:
        return note
    windows = ", ".join(sorted({f"{w:g} s" for w, _, _, _ in runs}))
    where = ("[`results/window/`](../window/README.md)" if folder == WINDOW_RUNS else
             "the `walk-break_<W>s_seed<S>/` folders beside this file")
    return ["", f"The same rollouts recorded for {windows} (`g1fall evaluate --scenario walk-break --window 6 "
            f"--rollouts 4 --seed S`, {where}):", "",
            FALLS_HEADER, "|---|---|---|---|---|---|---|", *(falls_row(seed, summary, rows) for _, seed, summary, rows in sorted(runs, key=lambda r: r[1])),
            *note]


def config_values(rows: list[dict], scenario: str, metric: str) -> dict[str, dict[str, float]]:
    by_config: dict[str, dict[str, float]] = defaultdict(dict)
    for r in rows:
        if r["scenario"] == scenario:
            by_config[r["config"]][r["algorithm"]] = float(r[metric])
    return by_config


def deployed_table(folder: Path, name: str = "ours@det") -> list[str]:
    """Ours with the detector trigger against every other entry of a ``--trigger both`` run."""
    summary = json.loads((folder / "summary.json").read_text())
    rows = csv_rows(folder / "configs.csv")
    run = json.loads((folder / "run.json").read_text())
    own = name.split("@")[0]  # ours with the oracle trigger is the same policy: not a rival
    lines = ["", f"The deployed system, {name}, against every other algorithm's entries in `{folder.name}/` (seed "
             f"{run['seed']}, {max(run['n_rollouts'].values())} rollouts per config; oracle and detector entries alike):", "",
             "| scenario | CF margin | E margin | CF: configs not beaten / strictly lowest | "
             "E: configs not beaten / strictly lowest | fall rate: ours@det / dpc / dpc@det / baseline |",
             "|---|---|---|---|---|---|"]
    for sc in SCENARIOS:
        if sc not in summary or name not in summary[sc]:
            continue
        algs = summary[sc]
        rivals = [a for a in algs if a.split("@")[0] != own]
        cells = []
        for metric in ("contact_force", "motion_energy"):
            best = min(rivals, key=lambda a: algs[a][metric])
            cells.append(f"{100 * (1 - algs[name][metric] / algs[best][metric]):+.1f} % vs {best}")
        for metric in ("contact_force", "motion_energy"):
            le, lt = config_shares(rows, sc, metric, name, rivals, tol=1e-9)
            cells.append(f"{100 * le:.0f} % / {100 * lt:.0f} %")
        cells.append(" / ".join(f"{100 * algs[a]['fall_rate']:.0f} %" for a in (name, "dpc", "dpc@det", "baseline")))
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    return lines


def standing_split_table(found: list[tuple], intro: str = "") -> list[str]:
    """Where the per-config shares are lost: the configs split by how often Baseline (the walker, which keeps
    control through the event) stays up in them, and in how many of each group ours is the lowest."""
    lines = ["", intro or "Per-config shares by Baseline's fall rate in the config: the walker keeps control through "
             "the event and stays up in some configs, where every fall controller that takes over at the event falls. "
             "Configs in the group, and in how many of them ours is the lowest of all (CF / E):", "",
             "| seed | scenario | Baseline never falls | Baseline falls in some rollouts | Baseline always falls |",
             "|---|---|---|---|---|"]
    for seed, _, rows in found:
        for sc in SCENARIOS:
            falls = config_values(rows, sc, "fall_rate")
            if not falls or not all({"ours", "baseline"} <= set(v) for v in falls.values()):
                continue
            values = {m: config_values(rows, sc, m) for m in ("contact_force", "motion_energy")}
            groups: dict[str, list[str]] = {"never": [], "some": [], "always": []}
            for config, rates in falls.items():
                b = rates["baseline"]
                groups["never" if b == 0 else "always" if b == 1 else "some"].append(config)
            cells = [f"{len(g)}: " + " / ".join(str(sum(ours_lowest(values[m][c]) for c in g)) for m in values)
                     for g in groups.values()]
            lines.append(f"| {seed} | {sc} | " + " | ".join(cells) + " |")
    return lines


def consistency_table(found: list[tuple[int, dict, list[dict]]]) -> list[str]:
    """Per scenario and metric, in how many configs ours is the lowest of all at every seed, at some seeds and at
    none (a config lost at every seed is a loss, one won at some seeds a margin inside the rollout noise), split
    into the configs where Baseline never falls at any seed and the rest; with the share a controller that wins
    every other config could reach."""
    if len(found) < 2:
        return []
    names = ", ".join(str(s) for s, _, _ in found)
    lines = ["", f"Per config across seeds {names}: configs in which ours is the lowest of all at every seed / at some "
             "seeds / at none. \"Walker stands\": Baseline never falls in the config at any seed (4 rollouts each); "
             "\"ceiling\": the share ours would reach by winning every config at every seed but those where it wins "
             "at no seed and the walker stands.", "",
             "| scenario | metric | walker stands: every / some / none | the rest: every / some / none "
             "| share won at every seed | ceiling |", "|---|---|---|---|---|---|"]
    for sc in SCENARIOS:
        falls = [config_values(rows, sc, "fall_rate") for _, _, rows in found]
        if not falls[0] or not all("ours" in v for f in falls for v in f.values()):
            continue
        configs = sorted(falls[0])
        stands = {c for c in configs if all(f[c]["baseline"] == 0 for f in falls)}
        for metric in ("contact_force", "motion_energy"):
            values = [config_values(rows, sc, metric) for _, _, rows in found]
            wins = {c: sum(ours_lowest(v[c]) for v in values) for c in configs}
            kind = {c: "every" if n == len(found) else "none" if n == 0 else "some" for c, n in wins.items()}
            rest = [c for c in configs if c not in stands]
            cells = [" / ".join(str(sum(kind[c] == k for c in g)) for k in ("every", "some", "none"))
                     for g in (sorted(stands), rest)]
            every = sum(kind[c] == "every" for c in configs) / len(configs)
            ceiling = 1 - sum(1 for c in stands if wins[c] == 0) / len(configs)
            lines.append(f"| {sc} | {SHORT[metric]} | {cells[0]} | {cells[1]} | {100 * every:.0f} % "
                         f"| {100 * ceiling:.0f} % |")
    return lines


FACTORS = ("force", "direction", "body", "speed", "broken")


def _level_order(level: str):
    try:
        return (0, float(level), "")
    except ValueError:
        return (1, 0.0, level)


def level_ratios(
    rows: list[dict], scenario: str, factor: str, metric: str, skip: tuple[str, ...] = (),
) -> dict[str, tuple[float, str, float]]:
    """{level: (ours' mean / the lowest other algorithm's mean over the level's configs, that algorithm, the share
    of the level's configs in which ours is the strictly lowest of all)}; the algorithms in ``skip`` left out."""
    sums: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    won: dict[str, list[bool]] = defaultdict(list)
    levels = {r["config"]: r[factor] for r in rows if r["scenario"] == scenario}
    for r in rows:
        if r["scenario"] == scenario and r["algorithm"] not in skip:
            sums[r[factor]][r["algorithm"]].append(float(r[metric]))
    for config, vals in config_values(rows, scenario, metric).items():
        won[levels[config]].append(ours_lowest({a: v for a, v in vals.items() if a not in skip}))
    out = {}
    for level, algs in sums.items():
        means = {a: sum(v) / len(v) for a, v in algs.items()}
        best = min((a for a in means if a != "ours"), key=means.get)
        # nothing on the critical bodies for the best (a walker that walks on): a tie if ours has nothing either
        ratio = means["ours"] / means[best] if means[best] > 0 else (1.0 if means["ours"] == 0 else math.inf)
        out[level] = (ratio, best, sum(won[level]) / len(won[level]))
    return out


def _range(values: list[float], fmt: str) -> str:
    low, high = f"{min(values):{fmt}}", f"{max(values):{fmt}}"
    return low if low == high else f"{low}–{high}"


def factor_table(found: list[tuple[int, dict, list[dict]]]) -> list[str]:
    """Per scenario, factor and level: ours / the lowest other and the share of configs ours wins, the range over
    seeds; bold where ours is not the lowest at some seed. Beside them the same ratio for the pelvis and torso
    alone (``critical_contact_force``) against the fall controllers (Baseline left out: where the walker stands its
    pelvis and torso touch nothing): a level lost on the all-body mean may be one where ours moves the force off
    the critical bodies onto the hands and feet."""
    names = ", ".join(str(s) for s, _, _ in found)
    lines = ["", f"Per factor (ours' mean over a level's configs / the lowest other algorithm's mean there, and the "
             f"share of the level's configs in which ours is the lowest of all; range over seeds {names}; **bold**: "
             "ours is not the lowest at some seed; the rival is the one lowest most often, ties to the lowest seed's; "
             "\"pelvis + torso\": the "
             "same ratio for the contact force of the critical bodies alone, the head included, against the fall "
             "controllers only, since Baseline's pelvis and torso touch nothing where the walker stands):", "",
             "| scenario | factor | level | CF: ours / lowest other | configs won (CF) | E: ours / lowest other "
             "| configs won (E) | rival (CF, E) | pelvis + torso CF: ours / lowest other |",
             "|---|---|---|---|---|---|---|---|---|"]
    metrics = ("contact_force", "motion_energy", "critical_contact_force")
    for sc in SCENARIOS:
        if not any(r["scenario"] == sc for _, _, rows in found for r in rows):
            continue
        first = [r for r in found[0][2] if r["scenario"] == sc]
        for factor in FACTORS:
            levels = sorted({r[factor] for r in first}, key=_level_order)
            if len(levels) < 2:
                continue
            per_seed = {m: [level_ratios(rows, sc, factor, m, ("baseline",) if m == "critical_contact_force" else ())
                            for _, _, rows in found] for m in metrics}
            for level in levels:
                cells, rivals = [], []
                for m in metrics:
                    ratios = [seed[level][0] for seed in per_seed[m]]
                    text = _range(ratios, ".3f")
                    cells.append(f"**{text}**" if max(ratios) >= 1 else text)
                    if m != "critical_contact_force":
                        cells.append(_range([100 * seed[level][2] for seed in per_seed[m]], ".0f") + " %")
                        names_ = [seed[level][1] for seed in per_seed[m]]
                        rivals.append(max(names_, key=names_.count))  # ties: the lowest seed's
                lines.append(f"| {sc} | {factor} | {level} | {' | '.join(cells[:4])} | {rivals[0]}, {rivals[1]} "
                             f"| {cells[4]} |")
    return lines


def mark(ok: bool) -> str:
    return "yes" if ok else "**no**"


def table(folder: Path = SHIPPED) -> str:
    found = seeds(folder)
    if not found:
        raise SystemExit(f"no summary.json with its configs.csv in {folder}")
    lines = [f"# Issue #13's targets for the shipped policy ({', '.join(f'seed {s}' for s, _, _ in found)})", "",
             "Written by `python results/targets.py` from the files beside it (4 rollouts per config, all 162 "
             "configs). Margin = 1 − ours / the lowest other algorithm's value (every algorithm of the file, "
             "Baseline and crouch included); share = configs in which ours is the strictly lowest of all (in brackets: "
             "configs in which no algorithm is lower, ties included).", "",
             "| seed | scenario | CF margin (≥ 10 %) | E margin (≥ 5 %) | lowest CF in configs (≥ 80 %) "
             "| lowest E in configs (≥ 70 %) | AI / DPC's (stretch ≤ 1) | CF below ZTC (stretch ≥ 60 %) |",
             "|---|---|---|---|---|---|---|---|"]
    falls = []
    for seed, summary, rows in found:
        for sc in SCENARIOS:
            if sc not in summary or "ours" not in summary[sc]:
                continue
            algs = summary[sc]
            cells = []
            for metric in ("contact_force", "motion_energy"):
                best_name = min((a for a in algs if a != "ours"), key=lambda a: algs[a][metric])
                margin = 1 - algs["ours"][metric] / algs[best_name][metric]
                cells.append(f"{100 * margin:+.2f} % vs {best_name} {mark(margin >= TARGET[metric][0])}")
            for metric in ("contact_force", "motion_energy"):
                not_beaten, share = config_shares(rows, sc, metric)
                cells.append(f"{100 * share:.0f} % {mark(share >= TARGET[metric][1])} ({100 * not_beaten:.0f} %)")
            ai = algs["ours"]["actuation_impulse"] / algs["dpc"]["actuation_impulse"]
            below_ztc = 1 - algs["ours"]["contact_force"] / algs["ztc"]["contact_force"]
            cells.append(f"{ai:.1f} {mark(ai <= 1)}")
            cells.append(f"{100 * below_ztc:.1f} % {mark(below_ztc >= 0.6)}")
            lines.append(f"| {seed} | {sc} | " + " | ".join(cells) + " |")
        if "walk-break" in summary and "ours" in summary["walk-break"]:
            falls.append(falls_row(seed, summary, rows))
    lines += ["", "Walk-break falls (target: ours ≤ DPC overall and for every broken actuator at 0.15 m/s):", "",
              FALLS_HEADER, "|---|---|---|---|---|---|---|", *falls,
              "", "The window is 3 s: a rollout DPC rides out to its end may be a slow topple that lies on the floor a "
              "moment later. `benchmarks/late_falls.py` replays DPC, with a longer window, in every rollout that ours "
              "falls in and DPC does not ([`results/hold_gate/late_falls.md`](../hold_gate/late_falls.md))."]
    lines += window_falls_table(WINDOW_RUNS if folder == SHIPPED else folder, reference=seed_run_json(folder))
    lines += standing_split_table(found)
    if folder == SHIPPED and (PAPER_SIZE / "configs.csv").is_file() \
            and same_policy(PAPER_SIZE / "run.json", seed_run_json(folder)):
        lines += standing_split_table([("0, paper size", None, csv_rows(PAPER_SIZE / "configs.csv"))], intro=(
            "The same split at paper size (`results/paper-size/`, 98 / 98 / 112 rollouts per config, seed 0): with "
            "25–28 times the rollouts of the tables above a config's win or loss is far less noisy. Configs in the group, "
            "and in how many of them ours is the lowest of all (CF / E):"))
    lines += consistency_table(found)
    lines += factor_table(found)
    if (folder / "deployed" / "summary.json").is_file():
        lines += deployed_table(folder / "deployed")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(table(Path(sys.argv[1]) if len(sys.argv) > 1 else SHIPPED))
