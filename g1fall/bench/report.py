"""``g1fall report``: the paper's figures from an evaluation folder, as PNGs and one self-contained HTML.

Reads what ``g1fall evaluate`` wrote (summary.json, metrics.csv or configs.csv, run.json, raw/…/*.npz) and draws:
aggregated damage per metric and algorithm; the cell view (:mod:`g1fall.bench.cells`: per pushed body and force,
per failed actuator and per push direction, each algorithm's mean and the learned policy's paired difference to the
others, the hardest cells marked); stance-push by pushed body and force, walk-push by speed and walk-break by broken
actuator (grouped bars); per-object damage against time (heatmaps); the distribution difference between two
algorithms (share of each object, element-wise). Every algorithm keeps one colour in every figure.

The folder is read as untrusted input. Names that become file names or page text (scenario groups, algorithms,
configs, bodies, actuators, shifts) must match :data:`NAME_CHARS`; every number the page draws must be finite;
a table cut short (no final newline, a short row, fewer configs than summary.json counts) is refused; raw files
are read only for the configs and algorithms of this run (run.json and the table), never by globbing, so the
files of an earlier run in the same folder do not enter the heatmaps. Each refusal is a :class:`ReportError`
(one line; the command line exits 2). Accepted as they are: values the report does not draw (``hands_first_rate``
is NaN in a summary where nothing fell) and a missing run.json (folders older than it).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import re
import zipfile
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from g1fall.bench import cells  # noqa: E402
from g1fall.bench.benchmark import LEARNED  # noqa: E402
from g1fall.bench.metrics import METRICS  # noqa: E402
from g1fall.bench.scenarios import SCENARIOS, WINDOW  # noqa: E402
from g1fall.bench.stats import bootstrap_ci  # noqa: E402

LABELS = {"contact_force": "Contact force (N)", "motion_energy": "Motion energy (J)",
          "actuation_impulse": "Actuation impulse (rad/s)"}
SHORT = {"contact_force": "CF (N)", "motion_energy": "E (J)", "actuation_impulse": "AI (rad/s)"}
ALG_ORDER = ("baseline", "ztc", "dpc", "crouch", "paper", "ours")
COLORS = {"baseline": "#7f7f7f", "ztc": "#d62728", "dpc": "#1f77b4", "crouch": "#ff7f0e", "paper": "#000000",
          "ours": "#2ca02c"}
# the other algorithms (ours-a0, named policies, @det/@hold triggers) take these in the order of the evaluation's
# sorted names, so each keeps its colour in every figure of one report; none is close to a built-in one
EXTRA_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#393b79", "#ad494a", "#637939",
                "#7b4173", "#e7ba52", "#3182bd", "#31a354")
CELL_RIVALS = ("crouch", "dpc")  # drawn beside the learned policy in the cell figures: what it is trained from / for
HARD_SHADE = "#fbe3e0"
DPI = 100

NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.@+-]{0,79}")
NAME_CHARS = ("letters, digits and _ . @ + -, starting with a letter or digit, at most 80 characters")
NAME_FIELDS = ("scenario", "config", "algorithm", "object", "body", "broken", "shift")  # table columns checked as names
NUMERIC_FIELDS = ("force", "direction", "speed")
RERUN = "rerun g1fall evaluate with --resume to rewrite it"


class ReportError(ValueError):
    """An evaluation folder that cannot be reported; the message says what is missing."""


def short_name(name: str) -> str:
    """Paper-style labels: l-/r- prefix, -r/-p/-y suffix (``left_hip_pitch_link`` -> ``l-hip-p``)."""
    n = name.removesuffix("_link").removesuffix("_joint")
    for side, p in (("left_", "l-"), ("right_", "r-")):
        if n.startswith(side):
            n = p + n[len(side) :]
    for word, s in (("_roll", "-r"), ("_pitch", "-p"), ("_yaw", "-y")):
        if n.endswith(word):
            n = n[: -len(word)] + s
    return n.replace("_", "-")


MEAN_OBJECT = ""  # the object of rows read from configs.csv: the mean over objects, no per-object values


def per_object(rows: list[dict]) -> bool:
    """Whether ``rows`` hold per-object values (metrics.csv), not only object means (configs.csv)."""
    return any(r["object"] != MEAN_OBJECT for r in rows)


# ---------------------------------------------------------------------------- reading, as untrusted input
def check_name(value, what: str, where: str) -> str:
    """``value`` when it is a name the report may turn into a file name or page text; else :class:`ReportError`."""
    if not isinstance(value, str) or not NAME.fullmatch(value):
        shown = ascii(value) if isinstance(value, str) else type(value).__name__
        raise ReportError(f"bad {what} {shown[:100]} in '{where}'; accepted: {NAME_CHARS}")
    return value


def check_group(group, where: str) -> str:
    """A summary group: a scenario, or ``scenario@shift`` for a shifted robot."""
    check_name(group, "scenario", where)
    if group.partition("@")[0] not in SCENARIOS:
        raise ReportError(f"unknown scenario {ascii(group)} in '{where}'; accepted: {', '.join(SCENARIOS)}, "
                          "each optionally @SHIFT")
    return group


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_summary(summary, where: str) -> None:
    """Every name a file or page label may take, and every number the report draws, before anything is drawn."""
    shape = "expected {scenario: {algorithm: {metric: value}}} as g1fall evaluate writes it"
    if not isinstance(summary, dict):
        raise ReportError(f"bad '{where}': {shape}")

    def number(path: str, value, optional: bool = False) -> None:
        if optional and value is None:
            return
        if not _finite(value):
            raise ReportError(f"bad '{where}': {path} is {json.dumps(value)[:40]}, not a finite number; {RERUN}")

    def interval(path: str, value) -> None:
        if value is None:
            return
        if not (isinstance(value, list) and len(value) == 2):
            raise ReportError(f"bad '{where}': {path} is {json.dumps(value)[:40]}, not [low, high]; {RERUN}")
        for i, v in enumerate(value):
            number(f"{path}[{i}]", v)

    for group, algs in summary.items():
        check_group(group, where)
        if not isinstance(algs, dict):
            raise ReportError(f"bad '{where}': {shape}")
        for alg, e in algs.items():
            check_name(alg, "algorithm", where)
            if not isinstance(e, dict) or not all(m in e for m in METRICS):
                raise ReportError(f"bad '{where}': {shape}")
            at = f"{group}/{alg}"
            for key in (*METRICS, "contact_force_floor", "contact_force_self", "fall_rate", "inverted_rate",
                        "n_rollouts", "n_configs"):
                number(f"{at}/{key}", e.get(key), optional=key not in METRICS)
            for m in METRICS:
                interval(f"{at}/{m}_ci95", e.get(f"{m}_ci95"))
            paired = e.get("paired", {})
            if not isinstance(paired, dict):
                raise ReportError(f"bad '{where}': {at}/paired is not a table; {RERUN}")
            for other, cmp in paired.items():
                check_name(other, "algorithm", where)
                if not isinstance(cmp, dict) or not all(isinstance(cmp.get(m), dict) for m in METRICS):
                    raise ReportError(f"bad '{where}': {at}/paired/{other} lacks a metric; {RERUN}")
                for m in METRICS:
                    c = cmp[m]
                    number(f"{at}/paired/{other}/{m}/diff", c.get("diff"))
                    number(f"{at}/paired/{other}/{m}/won", c.get("won"))
                    number(f"{at}/paired/{other}/{m}/rel", c.get("rel"), optional=True)
                    interval(f"{at}/paired/{other}/{m}/diff_ci95", c.get("diff_ci95"))


def read_table(path: Path, numbers: Sequence[str] = (), optional_numbers: Sequence[str] = ()) -> list[dict]:
    """The rows of a CSV that ``g1fall evaluate`` wrote, checked: whole (it ends with a newline, no row is short or
    long), names in :data:`NAME_CHARS`, known scenarios, ``numbers`` finite, ``optional_numbers`` empty or a
    number (NaN allowed: e.g. a hands-first rate where nothing fell)."""
    where = f"{path.parent}/{path.name}"
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ReportError(f"cannot read '{where}' ({exc}); {RERUN}") from None
    if text and not text.endswith("\n"):
        raise ReportError(f"'{where}' is cut short (its last row has no end); {RERUN}")
    try:
        reader = csv.DictReader(io.StringIO(text))
        rows = list(reader)
    except csv.Error as exc:
        raise ReportError(f"cannot read '{where}' ({exc}); {RERUN}") from None
    header = reader.fieldnames or []
    for i, r in enumerate(rows, start=2):
        if None in r or None in r.values():
            n = sum(v is not None for k, v in r.items() if k is not None) + len(r.get(None) or [])
            raise ReportError(f"'{where}' line {i} has {n} fields, the header {len(header)}: the file is cut or "
                              f"mixed; {RERUN}")
        for f in NAME_FIELDS:
            if r.get(f):
                check_name(r[f], f, where)
        if "scenario" in r and r["scenario"] not in SCENARIOS:
            raise ReportError(f"unknown scenario {ascii(r['scenario'])} in '{where}' line {i}; accepted: "
                              f"{', '.join(SCENARIOS)}")
        for f in (*numbers, *NUMERIC_FIELDS, *optional_numbers):
            value = r.get(f)
            if value is None or (value == "" and f not in numbers):
                continue
            try:
                x = float(value)
            except ValueError:
                x = math.nan
            if not math.isfinite(x) and not (f in optional_numbers and value.lower() == "nan"):
                raise ReportError(f"bad {f} {ascii(value)[:40]} in '{where}' line {i}; accepted: a finite number; "
                                  f"{RERUN}")
    return rows


CONFIG_NUMBERS = (*METRICS, "fall_rate")
CONFIG_OPTIONAL = ("contact_force_floor", "contact_force_self", "inverted_rate", "critical_contact_force",
                   "hands_first_rate", "achieved_speed")


def read_configs(path: Path) -> list[dict]:
    """configs.csv's rows, checked (:func:`read_table`)."""
    rows = read_table(path, CONFIG_NUMBERS, CONFIG_OPTIONAL)
    needed = ("scenario", "config", "algorithm", *CONFIG_NUMBERS)
    if rows and not set(needed) <= set(rows[0]):
        raise ReportError(f"'{path.parent}/{path.name}' lacks the columns "
                          f"{', '.join(c for c in needed if c not in rows[0])}; {RERUN}")
    return rows


def _rows_from_configs(path: Path) -> list[dict]:
    """metrics.csv-like rows, one per (config, algorithm, metric) with the object mean, from configs.csv: what a
    committed result folder keeps (.gitignore leaves out metrics.csv and raw/)."""
    factors = ("force", "direction", "body", "speed", "broken", "shift")
    return [{"scenario": r["scenario"], "config": r["config"], "algorithm": r["algorithm"], "object": MEAN_OBJECT,
             "metric": m, "upper_mean": r[m], **{k: r.get(k, "") for k in factors}}
            for r in read_configs(path) for m in METRICS if r.get(m)]


def _group_of(row: Mapping) -> str:
    return row["scenario"] + (f"@{row['shift']}" if row.get("shift") else "")


def _check_rows(rows: list[dict], summary: dict, where: str) -> None:
    """The table holds what summary.json counts: every (config, algorithm) the same metrics, each with the same
    number of objects, and per group and algorithm as many configs as ``n_configs``. A table cut at a row boundary, or one left from
    another run, fails one of the two."""
    blocks: dict[tuple, int] = defaultdict(int)
    for r in rows:
        blocks[(r["scenario"], r["config"], r["algorithm"], r["metric"])] += 1
    per_metric: dict[str, set[int]] = defaultdict(set)
    configs: dict[tuple, set[str]] = defaultdict(set)
    metrics_of: dict[tuple, set[str]] = defaultdict(set)
    for (scen, cfg, alg, metric), n in blocks.items():
        per_metric[metric].add(n)
        metrics_of[(scen, cfg, alg)].add(metric)
    for r in rows:
        configs[(_group_of(r), r["algorithm"])].add(r["config"])
    uneven = [m for m, counts in per_metric.items() if len(counts) > 1]
    every = set().union(*metrics_of.values()) if metrics_of else set()
    partial = [k for k, ms in metrics_of.items() if ms != every]
    if uneven or partial:
        what = (f"{uneven[0]} has {' or '.join(str(n) for n in sorted(per_metric[uneven[0]]))} objects per config"
                if uneven else f"{'/'.join(partial[0])} lacks {', '.join(sorted(every - metrics_of[partial[0]]))}")
        raise ReportError(f"'{where}' is cut or mixed ({what}); {RERUN}")
    for group, algs in summary.items():
        for alg, e in algs.items():
            n = e.get("n_configs")
            have = len(configs.get((group, alg), ()))
            if n is not None and have != n:
                raise ReportError(f"'{where}' holds {have} configs of {alg} in {group}, summary.json {int(n)}: the "
                                  f"two are from different runs or the table is cut; {RERUN}")
    extra = sorted({k for k in configs if k[0] not in summary or k[1] not in summary[k[0]]})
    if extra:
        raise ReportError(f"'{where}' holds {extra[0][1]} in {extra[0][0]}, which summary.json does not: the two are "
                          f"from different runs; {RERUN}")


def load(eval_dir: Path) -> tuple[dict, list[dict]]:
    """summary.json and the rows of metrics.csv (per object), or of configs.csv (object means) without it;
    both checked as untrusted input (:class:`ReportError`, one line)."""
    if not eval_dir.is_dir():
        raise ReportError(f"evaluation folder '{eval_dir}' not found; run g1fall evaluate --out {eval_dir} first")
    table = "metrics.csv" if (eval_dir / "metrics.csv").is_file() or not (eval_dir / "configs.csv").is_file() \
        else "configs.csv"
    missing = [f for f in ("summary.json", table) if not (eval_dir / f).is_file()]
    if missing:
        raise ReportError(f"'{eval_dir}' is not a finished evaluation: missing {', '.join(missing)} "
                          "(rerun g1fall evaluate with --resume to finish it)")
    try:
        summary = json.loads((eval_dir / "summary.json").read_text())
    except (OSError, ValueError, RecursionError) as exc:
        raise ReportError(f"cannot read '{eval_dir}/summary.json' ({str(exc)[:120]}); {RERUN}") from None
    _check_summary(summary, f"{eval_dir}/summary.json")
    summary = {k: summary[k] for k in _scenarios(summary)}  # the paper's order
    if not summary or not any(summary.values()):
        raise ReportError(f"'{eval_dir}/summary.json' holds no results")
    if table == "configs.csv":
        rows = _rows_from_configs(eval_dir / table)
    else:
        rows = read_table(eval_dir / table, ("upper_mean",))
        for r in rows:
            if "shift" in r and r["shift"] is None:
                r["shift"] = ""
    needed = ("scenario", "config", "algorithm", "object", "metric", "upper_mean")
    if not rows or not set(needed) <= set(rows[0]):
        raise ReportError(f"'{eval_dir}/{table}' holds no results (expected the columns {', '.join(needed)} "
                          f"and a row per value); {RERUN}")
    rows = [r for r in rows if r["metric"] in METRICS]  # the extra metrics (floor / self) are in summary.json
    _check_rows(rows, summary, f"{eval_dir}/{table}")
    return summary, rows


def read_run(eval_dir: Path) -> dict:
    """run.json, or ``{}`` when it is missing or unreadable (older folders; the report then trusts the table)."""
    try:
        run = json.loads((eval_dir / "run.json").read_text())
    except (OSError, ValueError, RecursionError):
        return {}
    return run if isinstance(run, dict) else {}


def _algs(present) -> list[str]:
    return [a for a in ALG_ORDER if a in present] + sorted(a for a in present if a not in ALG_ORDER)


def _scenarios(present) -> list[str]:
    """The paper's scenarios in its order, then any other group (``scenario@shift``) in the order given."""
    return [s for s in SCENARIOS if s in present] + [s for s in present if s not in SCENARIOS]


def colors_for(algorithms) -> dict[str, str]:
    """One colour per algorithm: the built-ins' own, the others :data:`EXTRA_COLORS` in sorted order (past those,
    evenly spaced hues)."""
    others = sorted(a for a in set(algorithms) if a not in COLORS)
    extra = list(EXTRA_COLORS)
    if len(others) > len(extra):
        cmap = plt.get_cmap("hsv")
        extra += [matplotlib.colors.to_hex(cmap(i / (len(others) - len(extra) + 1)))
                  for i in range(len(others) - len(extra))]
    return {**{a: c for a, c in COLORS.items() if a in set(algorithms)}, **dict(zip(others, extra))}


def _colors(colors: Mapping | None, algs) -> Mapping:
    return colors if colors is not None else colors_for(algs)


def _legend(fig, algs: Sequence[str], colors: Mapping, extra: Sequence = ()) -> None:
    """One legend per figure, below the panels: never over the data."""
    handles = [Patch(color=colors[a], label=a) for a in algs] + list(extra)
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 8), frameon=False)


def _figure(*args, **kwargs):
    return plt.subplots(*args, layout="constrained", **kwargs)


# ---------------------------------------------------------------------------- figures
def fig_aggregate(summary: dict, out: Path, colors: Mapping | None = None) -> Path:
    scenarios = list(summary)
    algs = _algs({a for s in summary.values() for a in s})
    colors = _colors(colors, algs)
    fig, axes = _figure(1, 3, figsize=(15, 4.6))
    groups = scenarios + (["all"] if len(scenarios) > 1 else [])
    width = 0.8 / len(algs)
    for ax, metric in zip(axes, METRICS):
        for i, alg in enumerate(algs):
            vals = [summary[s][alg][metric] if alg in summary[s] else np.nan for s in scenarios]
            # 95 % intervals over configs (summary.json); none for the "all" bar or older summaries
            cis = [summary[s].get(alg, {}).get(f"{metric}_ci95") for s in scenarios]
            if len(scenarios) > 1:
                vals.append(np.nanmean(vals))
                cis.append(None)
            err = np.array([[v - ci[0], ci[1] - v] if ci else [np.nan, np.nan] for v, ci in zip(vals, cis)]).T
            ax.bar(np.arange(len(groups)) + i * width, vals, width, color=colors[alg],
                   yerr=err if np.isfinite(err).any() else None, capsize=2, error_kw={"lw": 0.8})
        ax.set_xticks(np.arange(len(groups)) + width * (len(algs) - 1) / 2, groups)
        ax.set_title(LABELS[metric])
        ax.grid(axis="y", alpha=0.3)
        ax.set_axisbelow(True)
    _legend(fig, algs, colors)
    fig.suptitle("Aggregated falling damage: upper mean of the top 5 %, mean over objects and configs "
                 "(bars: 95 % interval over configs; \"all\": mean of the scenarios)")
    return _save(fig, out / "aggregate.png")


def shifted_changes(summary: dict) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """{scenario: {shift: {algorithm: {metric: relative change vs the same algorithm at nominal}}}} for the
    ``scenario@shift`` groups of a robustness run whose nominal group is present."""
    out: dict = {}
    for group, algs in summary.items():
        scenario, _, shift = group.partition("@")
        if not shift or scenario not in summary:
            continue
        for alg, e in algs.items():
            ref = summary[scenario].get(alg)
            if ref:
                out.setdefault(scenario, {}).setdefault(shift, {})[alg] = {
                    m: e[m] / ref[m] - 1 if ref[m] > 0 else float("nan") for m in METRICS}
    return out


def fig_robustness(summary: dict, out: Path, colors: Mapping | None = None) -> Path:
    changes = shifted_changes(summary)
    scenarios = _scenarios(changes)
    every = _algs({a for sc in changes.values() for v in sc.values() for a in v})
    colors = _colors(colors, every)
    fig, axes = _figure(len(scenarios), 2, figsize=(16, 3.8 * len(scenarios) + 0.6), squeeze=False)
    for row, scenario in zip(axes, scenarios):
        shifts = list(changes[scenario])
        algs = _algs({a for v in changes[scenario].values() for a in v})
        width = 0.8 / len(algs)
        for ax, metric in zip(row, ("contact_force", "motion_energy")):
            for i, alg in enumerate(algs):
                vals = [100 * changes[scenario][sh].get(alg, {}).get(metric, np.nan) for sh in shifts]
                ax.bar(np.arange(len(shifts)) + i * width, vals, width, color=colors[alg])
            ax.axhline(0, color="k", lw=0.6)
            ax.set_xticks(np.arange(len(shifts)) + width * (len(algs) - 1) / 2, shifts, rotation=30, ha="right")
            ax.set_ylabel("% vs nominal")
            ax.set_title(f"{scenario}: {LABELS[metric]}")
    _legend(fig, every, colors)
    return _save(fig, out / "robustness.png")


def robustness_markdown(summary: dict) -> str:
    """Per scenario: CF and E of every algorithm on the nominal robot, then on each shifted robot relative to
    itself at nominal, and whether ours is below DPC and the crouch on that robot; empty without shifts."""
    changes = shifted_changes(summary)
    if not changes:
        return ""
    algs = _algs({a for sc in changes.values() for v in sc.values() for a in v})
    lines = [f"| scenario | robot | CF: {' / '.join(algs)} | E: {' / '.join(algs)} "
             "| ours below DPC and crouch (CF, E) |", "|---|---|---|---|---|"]

    def below(group: dict) -> str:
        out = []
        for m in ("contact_force", "motion_energy"):
            rivals = [group[a][m] for a in ("dpc", "crouch") if a in group]
            out.append("yes" if "ours" in group and rivals and group["ours"][m] < min(rivals) else "no")
        return ", ".join(out)

    for scenario in _scenarios(changes):
        nominal = summary[scenario]

        def absolute(metric: str, fmt: str) -> str:
            return " / ".join(format(nominal[a][metric], fmt) if a in nominal else "–" for a in algs)

        lines.append(f"| {scenario} | nominal (N, J) | {absolute('contact_force', '.1f')} | "
                     f"{absolute('motion_energy', '.2f')} | {below(nominal)} |")
        for shift, per in changes[scenario].items():

            def cells(metric: str) -> str:
                return " / ".join(f"{100 * per[a][metric]:+.0f}%" if a in per else "–" for a in algs)

            lines.append(f"| {scenario} | {shift} | {cells('contact_force')} | {cells('motion_energy')} | "
                         f"{below(summary[f'{scenario}@{shift}'])} |")
    return "\n".join(lines) + "\n"


def _factor_values(rows: list[dict], scenario: str, factor: str) -> dict:
    """{metric: {alg: {level: [per-config mean over objects]}}} on the nominal robot."""
    acc: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(lambda: defaultdict(list))))
    for r in rows:
        if r["scenario"] == scenario and r["metric"] in METRICS and not r.get("shift"):
            acc[r["metric"]][r["algorithm"]][r[factor]][r["config"]].append(float(r["upper_mean"]))
    return {m: {a: {lvl: [float(np.mean(v)) for v in per.values()] for lvl, per in d.items()}
                for a, d in algs.items()} for m, algs in acc.items()}


def fig_bars(rows: list[dict], scenario: str, factor: str, out: Path, colors: Mapping | None = None) -> Path | None:
    """Per level of ``factor``, each algorithm's mean over the level's configs, with its 95 % interval over them."""
    data = _factor_values(rows, scenario, factor)
    if not data:
        return None
    levels = sorted({lvl for algs in data.values() for d in algs.values() for lvl in d}, key=_level_key)
    algs = _algs({a for d in data.values() for a in d})
    colors = _colors(colors, algs)
    fig, axes = _figure(1, 3, figsize=(15, 4.6))
    width = 0.8 / max(1, len(algs))
    for ax, metric in zip(axes, METRICS):
        for i, alg in enumerate(algs):
            per = data.get(metric, {}).get(alg, {})
            vals = [float(np.mean(per[lvl])) if lvl in per else np.nan for lvl in levels]
            cis = [bootstrap_ci(per[lvl]) if lvl in per else None for lvl in levels]
            err = np.array([[v - ci[0], ci[1] - v] if ci else [np.nan, np.nan] for v, ci in zip(vals, cis)]).T
            ax.bar(np.arange(len(levels)) + i * width, vals, width, color=colors[alg],
                   yerr=err if np.isfinite(err).any() else None, capsize=2, error_kw={"lw": 0.8})
        ax.set_xticks(np.arange(len(levels)) + width * (len(algs) - 1) / 2,
                      [_level_label(factor, lvl) for lvl in levels], rotation=30 if len(levels) > 4 else 0)
        ax.set_title(LABELS[metric])
        ax.grid(axis="y", alpha=0.3)
        ax.set_axisbelow(True)
    _legend(fig, algs, colors)
    fig.suptitle(f"{scenario} by {factor}: mean over configs and objects (bars: 95 % interval over configs)")
    return _save(fig, out / f"{scenario}_by_{factor}.png")


def _level_key(level: str):
    try:
        return (0, float(level))
    except ValueError:
        return (1, level)


def _level_label(factor: str, level: str) -> str:
    if factor in ("force", "speed", "direction"):
        try:
            value = f"{float(level):g}"
        except ValueError:
            value = level
        return {"force": f"{value} N", "speed": f"{value} m/s", "direction": f"{value}°"}[factor]
    return short_name(level)


def _run_configs(run: Mapping) -> set[str] | None:
    """``scenario/config`` of every config run.json lists; None when it lists none readable."""
    listed = run.get("configs")
    if not isinstance(listed, list) or not all(isinstance(c, str) for c in listed):
        return None
    return set(listed)


def heatmap_data(eval_dir: Path, scenario: str, alg: str, metric: str,
                 configs: Sequence[str] | None = None) -> np.ndarray | None:
    """(T, objects) per-step means averaged over ``configs`` (ids in ``scenario``; default: those the folder's
    table and run.json give for ``alg``). Only those files are read: raw files of an earlier run stay out."""
    if configs is None:
        _, rows = load(eval_dir)
        configs = _configs_of(rows, read_run(eval_dir), scenario, alg)
    arrays = []
    for cfg in configs:
        f = eval_dir / "raw" / scenario / check_name(cfg, "config", str(eval_dir)) / f"{alg}.npz"
        if not f.is_file():
            continue
        try:
            with np.load(f) as z:
                a = np.asarray(z[f"{metric}_per_step"], dtype=np.float64)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise ReportError(f"cannot read '{f}' ({str(exc)[:100]}); {RERUN}") from None
        if a.ndim != 2 or (arrays and a.shape != arrays[0].shape) or not np.isfinite(a).all():
            raise ReportError(f"bad '{f}': {metric}_per_step has shape {a.shape}"
                              f"{'' if np.isfinite(a).all() else ' and non-finite values'}, the others "
                              f"{arrays[0].shape if arrays else '(T, objects)'}; {RERUN}")
        arrays.append(a)
    return np.mean(arrays, axis=0) if arrays else None


def _configs_of(rows: list[dict], run: Mapping, scenario: str, alg: str) -> list[str]:
    """The nominal configs of ``alg`` in ``scenario`` that the table holds and run.json lists (when it does)."""
    listed = _run_configs(run)
    algs = run.get("algorithms")
    if isinstance(algs, dict) and alg not in algs:
        return []
    out = dict.fromkeys(r["config"] for r in rows if r["scenario"] == scenario and r["algorithm"] == alg
                        and not r.get("shift"))
    return [c for c in out if listed is None or f"{scenario}/{c}" in listed]


def fig_heatmap(eval_dir: Path, scenario: str, alg: str, metric: str, names: list[str], out: Path,
                configs: Sequence[str] | None = None) -> Path | None:
    data = heatmap_data(eval_dir, scenario, alg, metric, configs)
    if data is None:
        return None
    if data.shape[1] != len(names):
        raise ReportError(f"raw/{scenario}/*/{alg}.npz hold {data.shape[1]} objects of {metric}, the table "
                          f"{len(names)}; {RERUN}")
    fig, ax = _figure(figsize=(12, 6))
    im = ax.imshow(data.T, aspect="auto", cmap="magma", extent=(0, data.shape[0] * 0.005, len(names) - 0.5, -0.5))
    ax.set_yticks(range(len(names)), [short_name(n) for n in names], fontsize=7)
    ax.set_xlabel("time after the event (s)")
    fig.colorbar(im, ax=ax, label=LABELS[metric])
    ax.set_title(f"{scenario}, {alg}: {LABELS[metric]} per object against time (mean over configs)")
    return _save(fig, out / f"heatmap_{scenario}_{alg}_{metric}.png")


def distribution_difference(rows: list[dict], scenario: str, a: str, b: str, metric: str) -> dict[str, float]:
    """Share of each object in algorithm a's total minus its share in b's (the paper's D_a − D_b)."""
    per: dict[str, dict[str, list[float]]] = {a: defaultdict(list), b: defaultdict(list)}
    for r in rows:
        if r["scenario"] == scenario and r["metric"] == metric and r["algorithm"] in per and not r.get("shift"):
            per[r["algorithm"]][r["object"]].append(float(r["upper_mean"]))
    shares = {}
    for alg, objs in per.items():
        means = {o: float(np.mean(v)) for o, v in objs.items()}
        total = sum(means.values()) or 1.0
        shares[alg] = {o: v / total for o, v in means.items()}
    return {o: shares[a].get(o, 0.0) - shares[b].get(o, 0.0) for o in shares[a]}


def fig_distribution(rows: list[dict], scenario: str, a: str, b: str, out: Path) -> Path:
    fig, axes = _figure(3, 1, figsize=(14, 10))
    for ax, metric in zip(axes, METRICS):
        diff = distribution_difference(rows, scenario, a, b, metric)
        names = list(diff)
        vals = np.array([diff[n] for n in names])
        ax.bar(range(len(names)), vals, color=np.where(vals > 0, "#d62728", "#2ca02c"))
        ax.set_xticks(range(len(names)), [short_name(n) for n in names], rotation=90, fontsize=7)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel(f"Δ share, {metric.split('_')[0]}")
    axes[0].set_title(f"{scenario}: distribution difference D_{a} − D_{b} (share of each object; "
                      f"red: a larger share for {a})")
    return _save(fig, out / f"distribution_{scenario}_{a}_minus_{b}.png")


# ---------------------------------------------------------------------------- the cell view, drawn
def _cell_label(e: Mapping) -> str:
    if e.get("direction") not in (None, ""):
        return _level_label("direction", e["direction"])
    parts = [short_name(e[f]) for f in ("body", "broken") if e.get(f)]
    if e.get("force"):
        parts.append(_level_label("force", e["force"]))
    return "\n".join(parts)


def _groups(entries: Sequence[Mapping]) -> dict[tuple, dict[str, Mapping]]:
    """{(scenario, shift, levels…): {algorithm: entry}} in the view's order."""
    out: dict[tuple, dict[str, Mapping]] = {}
    for e in entries:
        key = (e["scenario"], e["shift"], e.get("body", ""), e.get("broken", ""), e.get("force", ""),
               e.get("direction", ""))
        out.setdefault(key, {})[e["algorithm"]] = e
    return out


def cell_rivals(reference: str | None, algorithms: Sequence[str]) -> list[str]:
    """The algorithms drawn against the reference: :data:`CELL_RIVALS` present, else every other one."""
    rivals = [a for a in CELL_RIVALS if a in algorithms and a != reference]
    return rivals or [a for a in _algs(algorithms) if a != reference]


def fig_cells(entries: Sequence[Mapping], scenario: str, kind: str, out: Path, colors: Mapping) -> Path | None:
    """One scenario's cells (or push directions): each drawn algorithm's mean CF and E per group, and the
    reference's paired difference to each rival with its 95 % interval and the configs won; the hardest groups
    (Baseline falls ≥ 90 %) shaded."""
    mine = [e for e in entries if e["scenario"] == scenario and not e["shift"]]
    if not mine:
        return None
    groups = list(_groups(mine).values())
    reference = next((e["reference"] for e in mine if e.get("reference")), None)
    present = list(dict.fromkeys(e["algorithm"] for e in mine))
    rivals = cell_rivals(reference, present)
    drawn = ([reference] if reference else []) + rivals
    paired = reference is not None
    fig, axes = _figure(2, 2 if paired else 1, figsize=(16 if paired else 11, 7.6), squeeze=False,
                        width_ratios=[3, 2] if paired else None)
    x = np.arange(len(groups))
    hard = [any(e.get("hardest") for e in g.values()) for g in groups]
    labels = [_cell_label(next(iter(g.values()))) for g in groups]
    width = 0.8 / len(drawn)
    for row, metric in zip(axes, ("contact_force", "motion_energy")):
        for ax in row:
            for i, h in enumerate(hard):
                if h:
                    ax.axvspan(i - 0.5, i + 0.5, color=HARD_SHADE, zorder=0, lw=0)
            ax.set_xticks(x, labels, fontsize=8)
            ax.set_xlim(-0.5, len(groups) - 0.5)
            ax.grid(axis="y", alpha=0.3)
            ax.set_axisbelow(True)
        ax = row[0]
        for i, alg in enumerate(drawn):
            vals = [g[alg][metric] if alg in g else np.nan for g in groups]
            ax.bar(x - 0.4 + width * (i + 0.5), vals, width, color=colors[alg], zorder=2)
        ax.set_title(f"{LABELS[metric]}: mean over the {'cell' if kind == 'cells' else 'direction'}'s configs")
        if paired:
            ax = row[1]
            step = 0.6 / max(1, len(rivals))
            for i, alg in enumerate(rivals):
                xs = x - 0.3 + step * (i + 0.5)
                d = np.array([g[alg][f"{metric}_diff"] if alg in g and g[alg][f"{metric}_diff"] is not None
                              else np.nan for g in groups])
                lo = np.array([g[alg][f"{metric}_diff_lo"] if alg in g and g[alg][f"{metric}_diff_lo"] is not None
                               else np.nan for g in groups])
                hi = np.array([g[alg][f"{metric}_diff_hi"] if alg in g and g[alg][f"{metric}_diff_hi"] is not None
                               else np.nan for g in groups])
                err = np.vstack([d - lo, hi - d])
                ax.errorbar(xs, d, yerr=np.where(np.isfinite(err), err, 0), fmt="o", color=colors[alg], ms=5,
                            capsize=3, lw=1.2, zorder=3)
                for xi, g in zip(xs, groups):
                    e = g.get(alg)
                    if e and e[f"{metric}_won"] is not None and e["n_paired"]:
                        won = round(e[f"{metric}_won"] * e["n_paired"])
                        ax.annotate(f"{won}/{e['n_paired']}", (xi, 0), xytext=(0, -11), textcoords="offset points",
                                    ha="center", fontsize=6.5, color=colors[alg], annotation_clip=False,
                                    xycoords=("data", "axes fraction"))
            ax.axhline(0, color="k", lw=0.8, zorder=1)
            ax.set_title(f"{reference} − other, paired: mean difference, 95 % interval, configs won", fontsize=10)
            ax.set_ylabel(f"{reference} − other, {SHORT[metric]}\n(below 0: {reference} lower)")
            ax.tick_params(axis="x", pad=12)
    extra = [Patch(color=HARD_SHADE, label="hardest: Baseline falls ≥ 90 %")] if any(hard) else []
    _legend(fig, drawn, colors, extra)
    what = "pushed body and force" if scenario != "walk-break" else "failed actuator"
    fig.suptitle(f"{scenario}: per {what if kind == 'cells' else 'push direction'}"
                 + (f" (pooling {'directions and speeds' if scenario == 'walk-push' else 'directions'})"
                    if kind == "cells" and scenario != "walk-break" else
                    " (pooling speeds)" if kind == "cells" else " (pooling bodies, forces and speeds)"))
    return _save(fig, out / f"{kind}_{scenario}.png")


def _fmt(value, fmt: str) -> str:
    return "–" if value is None or (isinstance(value, float) and not math.isfinite(value)) else format(value, fmt)


def _diff_text(e: Mapping, metric: str, fmt: str, sep: str = ", ") -> str:
    """``+9.6 [−7.0, 25.5], won 2/8`` for the reference minus ``e``'s algorithm."""
    if e.get(f"{metric}_diff") is None:
        return "–"
    ci = (f" [{e[f'{metric}_diff_lo']:{fmt}}, {e[f'{metric}_diff_hi']:{fmt}}]"
          if e.get(f"{metric}_diff_lo") is not None else "")
    won = round(e[f"{metric}_won"] * e["n_paired"])
    return f"{e[f'{metric}_diff']:+{fmt}}{ci}{sep}won {won}/{e['n_paired']}"


def _cell_name(e: Mapping) -> str:
    return _cell_label(e).replace("\n", " ")


def cells_markdown(entries: Sequence[Mapping], only_hardest: bool = False) -> str:
    """The cell view as a Markdown table (issue 51's layout): per group the Baseline's fall rate, CF of the
    reference and its rivals, the configs where the reference is below each rival, and E; empty without groups."""
    groups = [g for g in _groups(entries).values() if not only_hardest or any(e.get("hardest") for e in g.values())]
    if not groups:
        return ""
    reference = next((e["reference"] for e in entries if e.get("reference")), None)
    present = list(dict.fromkeys(e["algorithm"] for e in entries))
    drawn = ([reference] if reference else []) + cell_rivals(reference, present)
    names = " / ".join(drawn)
    won = (f" | configs where {reference} < {' / '.join(cell_rivals(reference, present))} (CF)" if reference else "")
    lines = [f"| scenario | cell | Baseline falls | CF {names} (N){won} | E {names} (J) |",
             "|---|---|---|---|" + ("---|" if reference else "") + "---|"]
    for g in groups:
        first = next(iter(g.values()))
        scen = first["scenario"] + (f"@{first['shift']}" if first["shift"] else "")
        falls = _fmt(first.get("baseline_fall_rate"), ".0%")
        cf = " / ".join(_fmt(g[a]["contact_force"], ".1f") if a in g else "–" for a in drawn)
        e = " / ".join(_fmt(g[a]["motion_energy"], ".2f") if a in g else "–" for a in drawn)
        wins = ""
        if reference:
            wins = " | " + " / ".join(
                f"{round(g[a]['contact_force_won'] * g[a]['n_paired'])}/{g[a]['n_paired']}"
                if a in g and g[a]["contact_force_won"] is not None else "–" for a in cell_rivals(reference, present))
        lines.append(f"| {scen} | {_cell_name(first)} | {falls} | {cf}{wins} | {e} |")
    return "\n".join(lines) + "\n"


def cells_compact_html(entries: Sequence[Mapping], colors: Mapping) -> str:
    """One row per group (the hardest shaded): the Baseline's fall rate, the CF and E means of the reference and its
    rivals, and the reference minus each rival with its interval and the configs won."""
    groups = list(_groups(entries).values())
    if not groups:
        return ""
    esc = html.escape
    reference = next((e["reference"] for e in entries if e.get("reference")), None)
    present = list(dict.fromkeys(e["algorithm"] for e in entries))
    rivals = cell_rivals(reference, present)
    drawn = ([reference] if reference else []) + rivals

    def swatches(algs: Sequence[str]) -> str:
        return " / ".join(f"<span class='sw' style='background:{esc(colors.get(a, '#000'))}'></span>{esc(a)}"
                          for a in algs)

    head = ("<tr><th>scenario</th><th>cell</th><th>Baseline falls</th><th>configs</th>"
            + "".join(f"<th>{SHORT[m]}: {swatches(drawn)}</th>"
                      + "".join(f"<th>{esc(reference)} − {esc(r)}, {SHORT[m]}</th>" for r in rivals if reference)
                      for m in ("contact_force", "motion_energy")) + "</tr>")
    body = []
    for g in groups:
        first = next(iter(g.values()))
        cls = " class='hard'" if first.get("hardest") else ""
        cols = [esc(first["scenario"] + ("@" + first["shift"] if first["shift"] else "")), esc(_cell_name(first)),
                _fmt(first.get("baseline_fall_rate"), ".0%"), str(max(e["n_configs"] for e in g.values()))]
        for m, fmt in (("contact_force", ".1f"), ("motion_energy", ".2f")):
            cols.append(" / ".join(_fmt(g[a][m], fmt) if a in g else "–" for a in drawn))
            if reference:
                cols += [_diff_text(g[r], m, fmt, "<br><span class='won'>") + "</span>" if r in g else "–"
                         for r in rivals]
        body.append(f"<tr{cls}>" + "".join(f"<td>{c}</td>" for c in cols) + "</tr>")
    return f"<table class='cells'>{head}{''.join(body)}</table>"


def cells_table_html(entries: Sequence[Mapping], colors: Mapping, only_hardest: bool = False) -> str:
    """Per group and algorithm: CF, E, AI and fall rate, and the reference minus the algorithm (CF, E)."""
    groups = [g for g in _groups(entries).values() if not only_hardest or any(e.get("hardest") for e in g.values())]
    if not groups:
        return ""
    reference = next((e["reference"] for e in entries if e.get("reference")), None)
    esc = html.escape
    head = ("<tr><th>scenario</th><th>cell</th><th>Baseline falls</th><th>algorithm</th><th>configs</th>"
            "<th>contact force (N)</th><th>motion energy (J)</th><th>actuation impulse (rad/s)</th><th>fall rate</th>"
            + (f"<th>{esc(reference)} − algorithm, CF (N)</th><th>{esc(reference)} − algorithm, E (J)</th>"
               if reference else "") + "</tr>")
    body = []
    for g in groups:
        algs = _algs(g)
        for i, alg in enumerate(algs):
            e = g[alg]
            cls = " class='hard'" if e.get("hardest") else ""
            lead = (f"<td rowspan='{len(algs)}'>{esc(e['scenario'] + ('@' + e['shift'] if e['shift'] else ''))}</td>"
                    f"<td rowspan='{len(algs)}'>{esc(_cell_name(e))}</td>"
                    f"<td rowspan='{len(algs)}'>{_fmt(e.get('baseline_fall_rate'), '.0%')}</td>") if i == 0 else ""
            swatch = f"<span class='sw' style='background:{esc(colors.get(alg, '#000'))}'></span>"
            paired = (f"<td>{_diff_text(e, 'contact_force', '.1f')}</td><td>{_diff_text(e, 'motion_energy', '.2f')}</td>"
                      if reference else "")
            body.append(f"<tr{cls}>{lead}<td class='alg'>{swatch}{esc(alg)}</td><td>{e['n_configs']}</td>"
                        f"<td>{e['contact_force']:.1f}</td><td>{e['motion_energy']:.2f}</td>"
                        f"<td>{e['actuation_impulse']:.3f}</td><td>{e['fall_rate']:.0%}</td>{paired}</tr>")
    return f"<table class='cells'>{head}{''.join(body)}</table>"


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------- the report
def _rate(entry: dict, key: str) -> str:
    """A rate as a percentage; "–" for a summary written before the figure existed."""
    return f"{entry[key]:.1%}" if entry.get(key) is not None else "–"


def _pm(e: dict, metric: str, fmt: str) -> str:
    """``value ±h`` with h half the 95 % interval over configs (summary.json); the bare value without one."""
    ci = e.get(f"{metric}_ci95")
    return f"{e[metric]:{fmt}} ±{(ci[1] - ci[0]) / 2:{fmt}}" if ci else format(e[metric], fmt)


def paired_rows(summary: dict) -> list[tuple[str, str, dict]]:
    """(scenario, "learned − other", {metric: comparison}) for every learned policy's paired comparisons."""
    return [(scen, f"{alg} − {other}", summary[scen][alg]["paired"][other]) for scen in _scenarios(summary)
            for alg in _algs(summary[scen]) for other in _algs(summary[scen][alg].get("paired", {}))]


def _paired_cell(c: dict, fmt: str) -> str:
    ci = c["diff_ci95"]
    rel = f" ({c['rel']:+.1%})" if c.get("rel") is not None else ""
    interval = f" [{ci[0]:{fmt}}, {ci[1]:{fmt}}]" if ci else ""
    return f"{c['diff']:+{fmt}}{rel}{interval}, won {c['won']:.0%}"


def paired_markdown(summary: dict) -> str:
    """Learned minus each other algorithm on the same rollouts: difference (relative), 95 % interval over
    configs, share of configs won; empty when the summary has no learned policy."""
    rows = paired_rows(summary)
    if not rows:
        return ""
    lines = ["| scenario | comparison | contact force (N) | motion energy (J) | actuation impulse (rad/s) |",
             "|---|---|---|---|---|"]
    for scen, name, cmp in rows:
        lines.append(f"| {scen} | {name} | {_paired_cell(cmp['contact_force'], '.1f')} | "
                     f"{_paired_cell(cmp['motion_energy'], '.2f')} | {_paired_cell(cmp['actuation_impulse'], '.3f')} |")
    return "\n".join(lines) + "\n"


def paired_table_html(summary: dict) -> str:
    rows = paired_rows(summary)
    if not rows:
        return ""
    head = ("<h2>Learned minus other, same rollouts</h2><p class='note'>Mean difference (relative), its 95 % interval "
            "over configs, and the share of configs won; below 0 the learned policy has less.</p><table><tr>"
            "<th>scenario</th><th>comparison</th><th>contact force (N)</th><th>motion energy (J)</th>"
            "<th>actuation impulse (rad/s)</th></tr>")
    body = [f"<tr><td>{html.escape(scen)}</td><td>{html.escape(name)}</td>"
            f"<td>{_paired_cell(c['contact_force'], '.1f')}</td>"
            f"<td>{_paired_cell(c['motion_energy'], '.2f')}</td><td>{_paired_cell(c['actuation_impulse'], '.3f')}</td>"
            "</tr>" for scen, name, c in rows]
    return head + "".join(body) + "</table>"


def summary_table_html(summary: dict) -> str:
    head = ("<tr><th>scenario</th><th>algorithm</th><th>contact force (N)</th><th>floor</th><th>self</th>"
            "<th>motion energy (J)</th><th>actuation impulse (rad/s)</th><th>fall rate</th><th>inverted</th>"
            "<th>rollouts</th></tr>")
    body = []
    for scenario, algs in summary.items():
        for alg in _algs(algs):
            e = algs[alg]
            body.append(
                f"<tr><td>{html.escape(scenario)}</td><td>{html.escape(alg)}</td>"
                f"<td>{_pm(e, 'contact_force', '.1f')}</td>"
                f"<td>{_fmt(e.get('contact_force_floor'), '.1f')}</td><td>{_fmt(e.get('contact_force_self'), '.1f')}</td>"
                f"<td>{_pm(e, 'motion_energy', '.2f')}</td><td>{_pm(e, 'actuation_impulse', '.3f')}</td>"
                f"<td>{_rate(e, 'fall_rate')}</td><td>{_rate(e, 'inverted_rate')}</td>"
                f"<td>{_fmt(e.get('n_rollouts'), 'g')}</td></tr>"
            )
    return f"<table>{head}{''.join(body)}</table>"


def summary_markdown(summary: dict) -> str:
    """The summary as a Markdown table (best of each metric per scenario in bold)."""
    lines = ["| scenario | algorithm | contact force (N) | floor / self | motion energy (J) | actuation impulse (rad/s) "
             "| fall rate | inverted | rollouts |", "|---|---|---|---|---|---|---|---|---|"]
    for scenario in _scenarios(summary):
        algs = summary[scenario]  # scenarios in the order g1fall evaluate prints them
        best = {m: min(e[m] for e in algs.values()) for m in METRICS}
        for alg in _algs(algs):
            e = algs[alg]

            def cell(m: str, fmt: str) -> str:
                text = _pm(e, m, fmt)
                return f"**{text}**" if len(algs) > 1 and e[m] == best[m] else text

            lines.append(f"| {scenario} | {alg} | {cell('contact_force', '.1f')} | {e['contact_force_floor']:.1f} / "
                         f"{e['contact_force_self']:.1f} | {cell('motion_energy', '.2f')} | "
                         f"{cell('actuation_impulse', '.3f')} | {e['fall_rate']:.1%} | {_rate(e, 'inverted_rate')} | "
                         f"{e['n_rollouts']} |")
    return "\n".join(lines) + "\n"


FALL_SIDES = {"forward": (0.0, 45.0, 315.0), "sideways": (90.0, 270.0), "backward": (135.0, 180.0, 225.0)}


def bracing(eval_dir: Path) -> dict[str, dict[str, dict[str, float]]]:
    """{side: {algorithm: {hands_first, critical_cf, configs}}} over the push scenarios' configs.

    ``hands_first``: mean share of falls in which a wrist/hand link touches the floor before torso, head or
    pelvis; ``critical_cf``: mean upper-mean contact force of pelvis and torso (with the head). The push
    direction is in the world frame, 0° = the robot's initial forward, so 0° pushes make forward falls.
    """
    path = eval_dir / "configs.csv"
    if not path.is_file():
        return {}
    rows = [r for r in read_configs(path) if r["scenario"] != "walk-break" and r.get("hands_first_rate")
            and r.get("critical_contact_force") and not r.get("shift")]  # the nominal robot only
    out: dict[str, dict[str, dict[str, float]]] = {}
    for side, dirs in FALL_SIDES.items():
        acc: dict[str, list[tuple[float, float]]] = defaultdict(list)
        for r in rows:
            if float(r["direction"]) % 360 in dirs:
                acc[r["algorithm"]].append((float(r["hands_first_rate"]), float(r["critical_contact_force"])))
        for alg in _algs(acc):
            vals = np.array(acc[alg])
            first = vals[np.isfinite(vals[:, 0]), 0]  # NaN: no rollout of the config touched the floor
            out.setdefault(side, {})[alg] = {"hands_first": float(first.mean()) if first.size else float("nan"),
                                             "critical_cf": float(vals[:, 1].mean()), "configs": len(vals)}
    return out


def bracing_markdown(table: dict) -> str:
    lines = ["| push-scenario falls | algorithm | wrist/hand first | pelvis + torso contact force (N) | configs |",
             "|---|---|---|---|---|"]
    for side, algs in table.items():
        for alg, e in algs.items():
            lines.append(f"| {side} | {alg} | {e['hands_first']:.0%} | {e['critical_cf']:.1f} | {e['configs']} |")
    return "\n".join(lines) + "\n"


def _recorded_window(run: Mapping) -> str:
    """The seconds recorded from the event, as ``run.json`` has them (3 when it predates the key or is missing)."""
    window = run.get("window", WINDOW)
    if isinstance(window, list) and window and all(_finite(w) for w in window):
        return ", ".join(f"{w:g}" for w in window)
    return f"{window:g}" if _finite(window) else f"{WINDOW:g}"


def learned_labels(run: Mapping) -> list[str]:
    """The learned policies' labels that ``run.json`` records (``{"algorithms": {label: {"role": ...}}}``)."""
    algs = run.get("algorithms") if isinstance(run, Mapping) else None
    if not isinstance(algs, Mapping):
        return []
    return [label for label, v in algs.items() if isinstance(v, Mapping) and v.get("role") in LEARNED]


def cell_views(eval_dir: Path, run: Mapping) -> dict[str, list[dict]]:
    """The cell and direction views of the folder's configs.csv ({} without one), paired against ``ours`` or the
    first learned policy run.json names."""
    path = eval_dir / "configs.csv"
    if not path.is_file():
        return {}
    rows = read_configs(path)
    reference = cells.reference_of(dict.fromkeys(r["algorithm"] for r in rows), learned_labels(run))
    return {kind: cells.view(rows, kind, reference) for kind in cells.VIEWS}


def _and(items: Sequence[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def page_title(summary: dict) -> str:
    """What the page shows: the algorithms and scenarios (no folder path: the page travels without it)."""
    algs = _algs({a for s in summary.values() for a in s})
    scen = [s for s in SCENARIOS if any(g.partition("@")[0] == s for g in summary)]
    shifted = any("@" in g for g in summary)
    return (f"Falling damage of {len(algs)} algorithm{'s' if len(algs) > 1 else ''} in {_and(scen)}"
            + (", nominal and shifted robots" if shifted else ""))


def _run_line(eval_dir: Path, run: Mapping, summary: dict) -> str:
    """Seed, rollouts and configs as run.json records them, and the folder's own name."""
    parts = [f"evaluation “{eval_dir.resolve().name}”"]
    if _finite(run.get("seed")):
        parts.append(f"seed {run['seed']:g}")
    rollouts = run.get("n_rollouts")
    if isinstance(rollouts, dict) and rollouts and all(_finite(v) for v in rollouts.values()):
        values = sorted({f"{v:g}" for v in rollouts.values()})
        parts.append(f"{'/'.join(values)} rollouts per config")
    configs = _run_configs(run)
    if configs:
        parts.append(f"{len(configs)} configs")
    parts.append(f"{_recorded_window(run)} s recorded from the event")
    return " · ".join(parts)


CSS = (
    "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;max-width:1500px;margin:0 auto;padding:8px 28px 40px;"
    "color:#1f2328;line-height:1.45}"
    "h1{font-size:26px;margin:18px 0 4px}h2{font-size:20px;margin:34px 0 6px;border-bottom:2px solid #e5e7eb;"
    "padding-bottom:4px}h3{font-size:16px;margin:20px 0 4px}"
    "p.sub{color:#57606a;margin:0 0 10px}p.note{color:#57606a;font-size:13px;margin:2px 0 8px}"
    "table{border-collapse:collapse;margin:6px 0 18px;font-size:13px}"
    "th{background:#2f3e4e;color:#fff;font-weight:600;padding:6px 10px;text-align:center}"
    "td{padding:4px 10px;border-bottom:1px solid #e5e7eb;text-align:right;font-variant-numeric:tabular-nums;"
    "white-space:nowrap}"
    "td:nth-child(-n+2){text-align:left}tr:nth-child(even) td{background:#f6f8fa}"
    "table.cells td{vertical-align:top}table.cells td.alg{text-align:left}"
    "tr.hard td{background:#fbe3e0 !important}span.won{color:#57606a;font-size:12px}"
    ".sw{display:inline-block;width:11px;height:11px;border-radius:2px;margin-right:6px;vertical-align:-1px}"
    ".key span.k{margin-right:16px;white-space:nowrap}"
    "img{max-width:100%;display:block;margin:6px 0 4px}details{margin:4px 0 16px}summary{cursor:pointer;color:#0969da}"
)


def report(eval_dir: Path, out: Path | None = None, compare: tuple[str, str] | None = None) -> Path:
    """Draw every figure into ``out`` (default ``EVAL_DIR/report``) and write ``report.html``."""
    summary, rows = load(eval_dir)
    run = read_run(eval_dir)
    present = _algs({a for s in summary.values() for a in s})
    if compare is None:
        compare = ("ours", "dpc") if {"ours", "dpc"} <= set(present) else tuple(present[:2])  # type: ignore[assignment]
    elif not set(compare) <= set(present):
        bad = [c for c in compare if c not in present]
        raise ReportError(f"--compare names {', '.join(ascii(b)[1:-1] for b in bad)}, not in this evaluation; present: "
                          f"{', '.join(present)}")
    views = cell_views(eval_dir, run)
    colors = colors_for(present + [e["algorithm"] for v in views.values() for e in v])
    out = out or eval_dir / "report"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"cannot write to the report folder '{out}': {exc.strerror or exc}") from None
    nominal = {k: v for k, v in summary.items() if "@" not in k}  # "scenario@shift": a robustness run's robots
    figures: list[tuple[str, str, Path]] = [("", "Aggregated damage", fig_aggregate(nominal or summary, out, colors))]
    if len(nominal) < len(summary):
        figures.append(("", "Robustness: each metric on shifted physics, relative to the same algorithm at nominal",
                        fig_robustness(summary, out, colors)))
    cell_figures = []
    for kind in cells.VIEWS:
        for scenario in nominal:
            path = fig_cells(views.get(kind, []), scenario, kind, out, colors)
            if path:
                cell_figures.append((kind, f"{scenario}, per {'cell' if kind == 'cells' else 'push direction'}", path))
    breakdowns = {"stance-push": ("body", "force"), "walk-push": ("speed",), "walk-break": ("broken",)}
    factor_figures = []
    for scenario in nominal:
        for factor in breakdowns.get(scenario, ()):
            path = fig_bars(rows, scenario, factor, out, colors)
            if path:
                factor_figures.append(("", f"{scenario} by {factor}", path))
    objects = {m: [r["object"] for r in rows if r["metric"] == m and r["config"] == rows[0]["config"]
                   and r["algorithm"] == rows[0]["algorithm"] and r["scenario"] == rows[0]["scenario"]]
               for m in METRICS}
    focus = compare[0] if compare else present[0]
    detail_figures = []
    for scenario in nominal if per_object(rows) else ():  # the heatmaps need per-object names and raw/
        configs = _configs_of(rows, run, scenario, focus)
        for metric in METRICS:
            path = fig_heatmap(eval_dir, scenario, focus, metric, objects[metric], out, configs)
            if path:
                detail_figures.append(("", f"Heatmap: {scenario}, {focus}, {metric}", path))
    if len(compare) == 2 and per_object(rows):  # shares of objects need per-object values
        for scenario in nominal:
            detail_figures.append(("", f"Distribution difference {compare[0]} − {compare[1]}: {scenario}",
                                   fig_distribution(rows, scenario, compare[0], compare[1], out)))

    def img(title: str, path: Path) -> str:
        return (f"<h3>{html.escape(title)}</h3><img src='data:image/png;base64,"
                f"{base64.b64encode(path.read_bytes()).decode()}' alt='{html.escape(title)}'>")

    esc = html.escape
    title = page_title(summary)
    key = "".join(f"<span class='k'><span class='sw' style='background:{esc(colors[a])}'></span>{esc(a)}</span>"
                  for a in present)
    cell_section = ""
    if views:
        entries = views["cells"]
        reference = next((e["reference"] for e in entries if e.get("reference")), None)
        cell_section = (
            "<h2>Where the damage is: per cell and per push direction</h2><p class='note'>A cell is what was pushed "
            "or broken and how hard; each bar is the mean over the cell's configs (directions and walking speeds "
            "pooled). Shaded: the hardest cells, where the Baseline (the walker alone) falls in ≥ 90 % of rollouts. "
            + (f"Right: {esc(reference)} minus each other controller on the same rollouts, with its 95 % interval "
               "over the cell's configs; the fraction under each point is the configs where "
               f"{esc(reference)} is lower." if reference else "") + "</p>"
            + cells_compact_html(entries, colors)
            + "".join(img(t, p) for k, t, p in cell_figures if k == "cells")
            + (f"<h3>Per push direction</h3>{cells_compact_html(views['directions'], colors)}"
               if views.get("directions") else "")
            + "".join(img(t, p) for k, t, p in cell_figures if k == "directions")
            + f"<details><summary>Every cell, every algorithm</summary>{cells_table_html(entries, colors)}</details>"
            + (f"<details><summary>Every push direction, every algorithm</summary>"
               f"{cells_table_html(views['directions'], colors)}</details>" if views.get("directions") else ""))
    sections = (
        "<h2>Scenario means</h2>" + summary_table_html(summary) + paired_table_html(summary)
        + "".join(img(t, p) for _, t, p in figures[:1])
        + cell_section
        + ("<h2>By factor</h2>" + "".join(img(t, p) for _, t, p in factor_figures) if factor_figures else "")
        + ("<h2>Robustness</h2>" + "".join(img(t, p) for _, t, p in figures[1:]) if len(figures) > 1 else "")
        + ("<h2>Per object</h2>" + "".join(img(t, p) for _, t, p in detail_figures) if detail_figures else ""))
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}</title><style>{CSS}</style></head>"
        f"<body><h1>{esc(title)}</h1><p class='sub'>{esc(_run_line(eval_dir, run, summary))}</p>"
        f"<p class='key'>{key}</p>"
        "<p class='note'>Upper mean = mean of the top 5 % of an object's values over rollouts × time (200 Hz, "
        f"{esc(_recorded_window(run))} s after the event); scenario figures average over objects and configs; "
        "± and brackets: 95 % intervals over configs.</p>"
        f"{sections}</body></html>"
    )
    brace = bracing(eval_dir)
    paired = paired_markdown(summary)
    robust = robustness_markdown(summary)
    cell_md = cells_markdown(views["cells"]) if views else ""
    (out / "summary.md").write_text(summary_markdown(summary) + ("\n" + paired if paired else "")
                                    + ("\n" + robust if robust else "")
                                    + ("\n" + bracing_markdown(brace) if brace else "")
                                    + ("\n" + cell_md if cell_md else ""))
    path = out / "report.html"
    path.write_text(page)
    return path
