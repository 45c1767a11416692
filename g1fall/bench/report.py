"""``g1fall report``: the paper's figures from an evaluation folder, as PNGs and one self-contained HTML.

Reads what ``g1fall evaluate`` wrote (summary.json, metrics.csv, raw/…/*.npz) and draws:
aggregated damage per metric and algorithm; stance-push by pushed body and force and walk-push by
speed (radar plots, as the paper); walk-break by broken actuator (bars); per-object damage against time
(heatmaps); the distribution difference between two algorithms (share of each object, element-wise).
"""

from __future__ import annotations

import base64
import csv
import html
import json
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from g1fall.bench.metrics import METRICS  # noqa: E402
from g1fall.bench.scenarios import SCENARIOS, WINDOW  # noqa: E402

LABELS = {"contact_force": "Contact force (N)", "motion_energy": "Motion energy (J)",
          "actuation_impulse": "Actuation impulse (rad/s)"}
ALG_ORDER = ("baseline", "ztc", "dpc", "crouch", "ours")
COLORS = {"baseline": "#7f7f7f", "ztc": "#d62728", "dpc": "#1f77b4", "crouch": "#ff7f0e", "ours": "#2ca02c"}
DPI = 100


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


def _rows_from_configs(path: Path) -> list[dict]:
    """metrics.csv-like rows, one per (config, algorithm, metric) with the object mean, from configs.csv: what a
    committed result folder keeps (.gitignore leaves out metrics.csv and raw/)."""
    factors = ("force", "direction", "body", "speed", "broken")
    with open(path, newline="") as f:
        return [{"scenario": r["scenario"], "config": r["config"], "algorithm": r["algorithm"], "object": MEAN_OBJECT,
                 "metric": m, "upper_mean": r[m], **{k: r.get(k, "") for k in factors}}
                for r in csv.DictReader(f) for m in METRICS if r.get(m)]


def load(eval_dir: Path) -> tuple[dict, list[dict]]:
    """summary.json and the rows of metrics.csv (per object), or of configs.csv (object means) without it."""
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
    except (OSError, ValueError) as exc:
        raise ReportError(f"cannot read '{eval_dir}/summary.json' ({exc}); rerun g1fall evaluate with --resume "
                          "to rewrite it") from None
    if not isinstance(summary, dict) or not all(
            isinstance(algs, dict) and all(isinstance(e, dict) and all(m in e for m in METRICS) for e in algs.values())
            for algs in summary.values()):
        raise ReportError(f"bad '{eval_dir}/summary.json': expected {{scenario: {{algorithm: {{metric: value}}}}}} "
                          "as g1fall evaluate writes it")
    summary = {k: summary[k] for k in _scenarios(summary)}  # the paper's order
    if not summary or not any(summary.values()):
        raise ReportError(f"'{eval_dir}/summary.json' holds no results")
    try:
        if table == "configs.csv":
            rows, header = _rows_from_configs(eval_dir / table), ["scenario", "config", "algorithm", "object",
                                                                  "metric", "upper_mean"]
        else:
            with open(eval_dir / table, newline="") as f:
                reader = csv.DictReader(f)
                rows = list(reader)
                header = reader.fieldnames or []
    except (OSError, UnicodeDecodeError, csv.Error, KeyError) as exc:
        raise ReportError(f"cannot read '{eval_dir}/{table}' ({exc}); rerun g1fall evaluate with --resume "
                          "to rewrite it") from None
    needed = ("scenario", "config", "algorithm", "object", "metric", "upper_mean")
    if not rows or not set(needed) <= set(header):
        raise ReportError(f"'{eval_dir}/{table}' holds no results (expected the columns {', '.join(needed)} "
                          "and a row per value); rerun g1fall evaluate with --resume to rewrite it")
    return summary, rows


def _algs(present) -> list[str]:
    return [a for a in ALG_ORDER if a in present] + sorted(a for a in present if a not in ALG_ORDER)


def _scenarios(present) -> list[str]:
    """The paper's scenarios in its order, then any other group (``scenario@shift``) in the order given."""
    return [s for s in SCENARIOS if s in present] + [s for s in present if s not in SCENARIOS]


# ---------------------------------------------------------------------------- figures
def fig_aggregate(summary: dict, out: Path) -> Path:
    scenarios = list(summary)
    algs = _algs({a for s in summary.values() for a in s})
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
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
            ax.bar(np.arange(len(groups)) + i * width, vals, width, label=alg, color=COLORS.get(alg),
                   yerr=err if np.isfinite(err).any() else None, capsize=2, error_kw={"lw": 0.8})
        ax.set_xticks(np.arange(len(groups)) + width * (len(algs) - 1) / 2, groups)
        ax.set_title(LABELS[metric])
    axes[0].legend()
    fig.suptitle("Aggregated falling damage (upper mean of the top 5 %, mean over objects and configs; "
                 "bars: 95 % interval over configs)")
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


def fig_robustness(summary: dict, out: Path) -> Path:
    changes = shifted_changes(summary)
    scenarios = _scenarios(changes)
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(16, 3.6 * len(scenarios)), squeeze=False)
    for row, scenario in zip(axes, scenarios):
        shifts = list(changes[scenario])
        algs = _algs({a for v in changes[scenario].values() for a in v})
        width = 0.8 / len(algs)
        for ax, metric in zip(row, ("contact_force", "motion_energy")):
            for i, alg in enumerate(algs):
                vals = [100 * changes[scenario][sh].get(alg, {}).get(metric, np.nan) for sh in shifts]
                ax.bar(np.arange(len(shifts)) + i * width, vals, width, label=alg, color=COLORS.get(alg))
            ax.axhline(0, color="k", lw=0.6)
            ax.set_xticks(np.arange(len(shifts)) + width * (len(algs) - 1) / 2, shifts, rotation=30, ha="right")
            ax.set_ylabel("% vs nominal")
            ax.set_title(f"{scenario}: {LABELS[metric]}")
    axes[0][0].legend(fontsize=8)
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


def _factor_means(rows: list[dict], scenario: str, factor: str) -> dict:
    """{metric: {alg: {level: mean over configs and objects}}}."""
    acc: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in rows:
        if r["scenario"] == scenario and r["metric"] in METRICS and not r.get("shift"):
            acc[r["metric"]][r["algorithm"]][r[factor]].append(float(r["upper_mean"]))
    return {m: {a: {lvl: float(np.mean(v)) for lvl, v in d.items()} for a, d in algs.items()} for m, algs in acc.items()}


def fig_radar(rows: list[dict], scenario: str, factor: str, out: Path) -> Path | None:
    data = _factor_means(rows, scenario, factor)
    if not data:
        return None
    levels = sorted({lvl for algs in data.values() for d in algs.values() for lvl in d}, key=_level_key)
    if len(levels) < 3:  # a radar needs three spokes; bars otherwise
        return fig_bars(rows, scenario, factor, out)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), subplot_kw={"projection": "polar"})
    angles = np.linspace(0, 2 * np.pi, len(levels), endpoint=False)
    for ax, metric in zip(axes, METRICS):
        for alg in _algs(data.get(metric, {})):
            vals = [data[metric][alg].get(lvl, np.nan) for lvl in levels]
            ax.plot(np.append(angles, angles[0]), vals + vals[:1], label=alg, color=COLORS.get(alg))
        ax.set_xticks(angles, [_level_label(factor, lvl) for lvl in levels])
        ax.set_title(LABELS[metric], pad=18)
    axes[0].legend(loc="lower left", bbox_to_anchor=(-0.3, -0.15))
    fig.suptitle(f"{scenario} by {factor}")
    return _save(fig, out / f"{scenario}_by_{factor}.png")


def fig_bars(rows: list[dict], scenario: str, factor: str, out: Path) -> Path | None:
    data = _factor_means(rows, scenario, factor)
    if not data:
        return None
    levels = sorted({lvl for algs in data.values() for d in algs.values() for lvl in d}, key=_level_key)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, metric in zip(axes, METRICS):
        algs = _algs(data.get(metric, {}))
        width = 0.8 / max(1, len(algs))
        for i, alg in enumerate(algs):
            ax.bar(np.arange(len(levels)) + i * width, [data[metric][alg].get(lvl, np.nan) for lvl in levels],
                   width, label=alg, color=COLORS.get(alg))
        ax.set_xticks(np.arange(len(levels)) + width * (len(algs) - 1) / 2,
                      [_level_label(factor, lvl) for lvl in levels], rotation=30)
        ax.set_title(LABELS[metric])
    axes[0].legend()
    fig.suptitle(f"{scenario} by {factor}")
    return _save(fig, out / f"{scenario}_by_{factor}.png")


def _level_key(level: str):
    try:
        return (0, float(level))
    except ValueError:
        return (1, level)


def _level_label(factor: str, level: str) -> str:
    return {"force": f"{level} N", "speed": f"{level} m/s"}.get(factor, short_name(level))


def heatmap_data(eval_dir: Path, scenario: str, alg: str, metric: str) -> np.ndarray | None:
    """(T, objects) per-step means averaged over the scenario's configs."""
    files = sorted((eval_dir / "raw" / scenario).glob(f"*/{alg}.npz"))
    if not files:
        return None
    arrays = []
    for f in files:
        with np.load(f) as z:
            arrays.append(z[f"{metric}_per_step"])
    return np.mean(arrays, axis=0)


def fig_heatmap(eval_dir: Path, scenario: str, alg: str, metric: str, names: list[str], out: Path) -> Path | None:
    data = heatmap_data(eval_dir, scenario, alg, metric)
    if data is None:
        return None
    fig, ax = plt.subplots(figsize=(12, 6))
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
    fig, axes = plt.subplots(3, 1, figsize=(14, 10))
    for ax, metric in zip(axes, METRICS):
        diff = distribution_difference(rows, scenario, a, b, metric)
        names = list(diff)
        vals = np.array([diff[n] for n in names])
        ax.bar(range(len(names)), vals, color=np.where(vals > 0, "#d62728", "#2ca02c"))
        ax.set_xticks(range(len(names)), [short_name(n) for n in names], rotation=90, fontsize=7)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel(f"Δ share, {metric.split('_')[0]}")
    axes[0].set_title(f"{scenario}: distribution difference D_{a} − D_{b} (share of each object)")
    return _save(fig, out / f"distribution_{scenario}_{a}_minus_{b}.png")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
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
    head = ("<h2>Learned minus other, same rollouts (difference, relative, 95 % interval over configs, configs won)"
            "</h2><table><tr><th>scenario</th><th>comparison</th><th>contact force (N)</th><th>motion energy (J)</th>"
            "<th>actuation impulse (rad/s)</th></tr>")
    body = [f"<tr><td>{scen}</td><td>{html.escape(name)}</td><td>{_paired_cell(c['contact_force'], '.1f')}</td>"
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
                f"<tr><td>{scenario}</td><td>{alg}</td><td>{_pm(e, 'contact_force', '.1f')}</td>"
                f"<td>{e['contact_force_floor']:.1f}</td><td>{e['contact_force_self']:.1f}</td>"
                f"<td>{_pm(e, 'motion_energy', '.2f')}</td><td>{_pm(e, 'actuation_impulse', '.3f')}</td>"
                f"<td>{e['fall_rate']:.1%}</td><td>{_rate(e, 'inverted_rate')}</td><td>{e['n_rollouts']}</td></tr>"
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
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["scenario"] != "walk-break" and r.get("hands_first_rate")
                and not r.get("shift")]  # the nominal robot only
    out: dict[str, dict[str, dict[str, float]]] = {}
    for side, dirs in FALL_SIDES.items():
        acc: dict[str, list[tuple[float, float]]] = defaultdict(list)
        for r in rows:
            if float(r["direction"]) % 360 in dirs:
                acc[r["algorithm"]].append((float(r["hands_first_rate"]), float(r["critical_contact_force"])))
        for alg in _algs(acc):
            vals = np.array(acc[alg])
            out.setdefault(side, {})[alg] = {"hands_first": float(np.nanmean(vals[:, 0])),
                                             "critical_cf": float(vals[:, 1].mean()), "configs": len(vals)}
    return out


def bracing_markdown(table: dict) -> str:
    lines = ["| push-scenario falls | algorithm | wrist/hand first | pelvis + torso contact force (N) | configs |",
             "|---|---|---|---|---|"]
    for side, algs in table.items():
        for alg, e in algs.items():
            lines.append(f"| {side} | {alg} | {e['hands_first']:.0%} | {e['critical_cf']:.1f} | {e['configs']} |")
    return "\n".join(lines) + "\n"


def _recorded_window(eval_dir: Path) -> str:
    """The seconds recorded from the event, as ``run.json`` has them (3 when it predates the key or is missing)."""
    try:
        window = json.loads((eval_dir / "run.json").read_text()).get("window", WINDOW)
    except (OSError, ValueError, AttributeError):
        window = WINDOW
    return ", ".join(f"{w:g}" for w in window) if isinstance(window, list) else f"{window:g}"


def report(eval_dir: Path, out: Path | None = None, compare: tuple[str, str] | None = None) -> Path:
    """Draw every figure into ``out`` (default ``EVAL_DIR/report``) and write ``report.html``."""
    summary, rows = load(eval_dir)
    present = _algs({a for s in summary.values() for a in s})
    if compare is None:
        compare = ("ours", "dpc") if {"ours", "dpc"} <= set(present) else tuple(present[:2])  # type: ignore[assignment]
    elif not set(compare) <= set(present):
        bad = [c for c in compare if c not in present]
        raise ReportError(f"--compare names {', '.join(bad)}, not in this evaluation; present: {', '.join(present)}")
    out = out or eval_dir / "report"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"cannot write to the report folder '{out}': {exc.strerror or exc}") from None
    nominal = {k: v for k, v in summary.items() if "@" not in k}  # "scenario@shift": a robustness run's robots
    figures: list[tuple[str, Path]] = [("Aggregated damage", fig_aggregate(nominal or summary, out))]
    if len(nominal) < len(summary):
        figures.append(("Robustness: each metric on shifted physics, relative to the same algorithm at nominal",
                        fig_robustness(summary, out)))
    breakdowns = {"stance-push": [("body", fig_radar), ("force", fig_radar)], "walk-push": [("speed", fig_radar)],
                  "walk-break": [("broken", fig_bars)]}
    for scenario in nominal:
        for factor, fn in breakdowns.get(scenario, []):
            path = fn(rows, scenario, factor, out)
            if path:
                figures.append((f"{scenario} by {factor}", path))
    objects = {m: [r["object"] for r in rows if r["metric"] == m and r["config"] == rows[0]["config"]
                   and r["algorithm"] == rows[0]["algorithm"] and r["scenario"] == rows[0]["scenario"]]
               for m in METRICS}
    focus = compare[0] if compare else present[0]
    for scenario in nominal if per_object(rows) else ():  # the heatmaps need per-object names and raw/
        for metric in METRICS:
            path = fig_heatmap(eval_dir, scenario, focus, metric, objects[metric], out)
            if path:
                figures.append((f"Heatmap: {scenario}, {focus}, {metric}", path))
    if len(compare) == 2 and per_object(rows):  # shares of objects need per-object values
        for scenario in nominal:
            figures.append((f"Distribution difference {compare[0]} − {compare[1]}: {scenario}",
                            fig_distribution(rows, scenario, compare[0], compare[1], out)))
    sections = "".join(
        f"<h2>{html.escape(title)}</h2><img src='data:image/png;base64,"
        f"{base64.b64encode(path.read_bytes()).decode()}' alt='{html.escape(title)}'>"
        for title, path in figures
    )
    window = _recorded_window(eval_dir)
    page = (
        "<!doctype html><html><head><meta charset='utf-8'><title>g1fall report</title><style>"
        "body{font-family:sans-serif;max-width:1500px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}img{max-width:100%}</style></head><body>"
        f"<h1>g1fall report: {html.escape(str(eval_dir))}</h1>"
        "<p>Upper mean = mean of the top 5 % of an object's values over rollouts × time (200 Hz, "
        f"{window} s after the event); scenario figures average over objects and configs.</p>"
        f"{summary_table_html(summary)}{paired_table_html(summary)}{sections}</body></html>"
    )
    brace = bracing(eval_dir)
    paired = paired_markdown(summary)
    robust = robustness_markdown(summary)
    (out / "summary.md").write_text(summary_markdown(summary) + ("\n" + paired if paired else "")
                                    + ("\n" + robust if robust else "")
                                    + ("\n" + bracing_markdown(brace) if brace else ""))
    path = out / "report.html"
    path.write_text(page)
    return path
