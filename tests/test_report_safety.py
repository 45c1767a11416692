"""g1fall report reads an evaluation folder as untrusted input: names that would become file names or page text are
checked against one character set, everything on the page is escaped, and a folder with NaN, an unknown scenario,
a cut table or another run's raw files is one line and exit 2 (or, where accepting is right, reported as it is).

Every folder here is written by the test itself (no simulation): summary.json, metrics.csv, configs.csv, run.json
and raw/ npz files, consistent with each other, then broken one way at a time.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.bench import report as rep
from g1fall.bench.metrics import METRICS

runner = CliRunner()
CONFIGS = ("550N_0deg_torso", "550N_180deg_torso")
OBJECTS = {"contact_force": ("pelvis", "torso_link"), "motion_energy": ("pelvis", "torso_link"),
           "actuation_impulse": ("left_knee_joint",)}
STEPS = 8


def _value(alg_index: int, cfg_index: int, metric_index: int) -> float:
    return 10.0 + 5 * alg_index + cfg_index + 0.5 * metric_index


def make_eval(folder: Path, algs=("dpc", "ours"), scenario: str = "stance-push") -> Path:
    """A finished two-config evaluation of ``algs`` as g1fall evaluate lays it out."""
    folder.mkdir(parents=True)
    summary: dict = {scenario: {}}
    metric_rows, config_rows = [], []
    for a, alg in enumerate(algs):
        per_cfg = {c: {m: _value(a, i, k) for k, m in enumerate(METRICS)} for i, c in enumerate(CONFIGS)}
        entry = {m: float(np.mean([v[m] for v in per_cfg.values()])) for m in METRICS}
        entry.update({f"{m}_ci95": [entry[m] - 1, entry[m] + 1] for m in METRICS})
        entry.update(contact_force_floor=entry["contact_force"], contact_force_self=0.0, fall_rate=1.0,
                     inverted_rate=0.0, hands_first_rate=0.5, n_rollouts=2, n_configs=len(CONFIGS))
        summary[scenario][alg] = entry
        for cfg in CONFIGS:
            factors = {"force": "550.0", "direction": cfg.split("_")[1].removesuffix("deg") + ".0", "body": "torso",
                       "speed": "0.0", "broken": ""}
            for m in METRICS:
                for obj in OBJECTS[m]:
                    metric_rows.append({"scenario": scenario, "config": cfg, "algorithm": alg, "object": obj,
                                        "metric": m, "upper_mean": f"{per_cfg[cfg][m]:.6g}", **factors})
            config_rows.append({"scenario": scenario, "config": cfg, "algorithm": alg,
                                **{m: f"{per_cfg[cfg][m]:.6g}" for m in METRICS},
                                "contact_force_floor": "1", "contact_force_self": "0", "fall_rate": "1",
                                "inverted_rate": "0", "critical_contact_force": "5", "hands_first_rate": "nan",
                                "achieved_speed": "0", **factors})
            raw = folder / "raw" / scenario / cfg
            raw.mkdir(parents=True, exist_ok=True)
            np.savez(raw / f"{alg}.npz", **{f"{m}_per_step": np.full((STEPS, len(OBJECTS[m])), per_cfg[cfg][m])
                                            for m in METRICS})
    ours = summary[scenario].get("ours")
    if ours:
        ours["paired"] = {o: {m: {"diff": ours[m] - e[m], "diff_ci95": [ours[m] - e[m] - 1, ours[m] - e[m] + 1],
                                  "rel": ours[m] / e[m] - 1, "won": 0.0, "n_configs": 2} for m in METRICS}
                          for o, e in summary[scenario].items() if o != "ours"}
    (folder / "summary.json").write_text(json.dumps(summary))
    for name, rows in (("metrics.csv", metric_rows), ("configs.csv", config_rows)):
        with open(folder / name, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    (folder / "run.json").write_text(json.dumps({
        "n_rollouts": {scenario: 2}, "seed": 0, "window": 3.0, "configs": [f"{scenario}/{c}" for c in CONFIGS],
        "algorithms": {a: {"trigger": "oracle", "role": a if a in ("dpc", "ours") else "learned",
                           "policy_sha256": ""} for a in algs}}))
    return folder


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


def refused(args: list[str], expected: str) -> str:
    """The command line's answer: exit 2, one line naming ``expected``, no traceback."""
    result = runner.invoke(app, ["report", *args])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert expected in lines[0], lines[0]
    assert "Traceback" not in result.output
    return lines[0]


def test_the_fixture_folder_reports(tmp_path):
    """The folder the other tests break is a good one: the report draws it, heatmaps and cell view included."""
    ev = make_eval(tmp_path / "ev")
    result = runner.invoke(app, ["report", str(ev), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    made = {p.name for p in (tmp_path / "r").iterdir()}
    assert {"report.html", "aggregate.png", "cells_stance-push.png", "directions_stance-push.png",
            "heatmap_stance-push_ours_contact_force.png"} <= made


@pytest.mark.parametrize("bad", ["<img src=x onerror=alert(1)>", "x/../../../../elsewhere/TRAV", "../up", "a b",
                                 "é", "x" * 81, "-leading", ""])
def test_an_algorithm_name_outside_the_character_set_is_refused_before_anything_is_written(tmp_path, bad):
    ev = make_eval(tmp_path / "ev", algs=("dpc", "ours"))
    summary = json.loads((ev / "summary.json").read_text())
    summary["stance-push"][bad] = summary["stance-push"].pop("dpc")
    (ev / "summary.json").write_text(json.dumps(summary))
    before = _files(tmp_path)
    line = refused([str(ev), "--out", str(tmp_path / "r")], "bad algorithm")
    assert rep.NAME_CHARS in line and ascii(bad)[:60] in line
    assert _files(tmp_path) == before  # no report folder, no PNG above it
    assert not (tmp_path / "elsewhere").exists() and not (tmp_path.parent / "elsewhere").exists()


@pytest.mark.parametrize("column, bad", [("algorithm", "x/../../TRAV"), ("config", "../../../etc"),
                                         ("object", "a$b$"), ("body", "<b>torso</b>"), ("shift", "s/../x")])
def test_a_name_in_the_table_outside_the_character_set_is_refused(tmp_path, column, bad):
    ev = make_eval(tmp_path / "ev")
    text = (ev / "metrics.csv").read_text().splitlines()
    header = text[0].split(",") + ([] if column in text[0].split(",") else [column])
    rows = list(csv.DictReader(text))
    rows[0][column] = bad
    with open(ev / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=header)
        writer.writeheader()
        writer.writerows(rows)
    before = _files(tmp_path)
    refused([str(ev), "--out", str(tmp_path / "r")], f"bad {column} {ascii(bad)}")
    assert _files(tmp_path) == before


def test_a_scenario_name_that_would_leave_the_folder_is_refused(tmp_path):
    ev = make_eval(tmp_path / "ev")
    summary = json.loads((ev / "summary.json").read_text())
    summary["stance-push@../../x"] = summary["stance-push"]
    (ev / "summary.json").write_text(json.dumps(summary))
    refused([str(ev), "--out", str(tmp_path / "r")], "bad scenario 'stance-push@../../x'")


def test_every_label_on_the_page_is_escaped():
    """Names are checked before they reach the page; the page escapes them all the same."""
    entry = {m: 1.0 for m in METRICS} | {"fall_rate": 1.0, "n_rollouts": 1, "contact_force_floor": 1.0,
                                         "contact_force_self": 0.0}
    page = rep.summary_table_html({"<s>": {"<img src=x onerror=alert(1)>": entry}})
    assert "<img" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page and "&lt;s&gt;" in page
    cell = {"scenario": "<s>", "shift": "", "body": "<b>", "broken": "", "force": "550", "algorithm": "<i>",
            "n_configs": 1, **{m: 1.0 for m in METRICS}, "fall_rate": 1.0, "baseline_fall_rate": None,
            "hardest": None, "reference": "<r>", "n_paired": 1,
            **{f"{m}_{s}": 0.5 for m in METRICS for s in ("diff", "diff_lo", "diff_hi", "won")}}
    ref = {**cell, "algorithm": "<r>", "n_paired": 0, **{f"{m}_{s}": None for m in METRICS
                                                        for s in ("diff", "diff_lo", "diff_hi", "won")}}
    colors = {"<i>": "#000", "<r>": "#111"}
    for html_ in (rep.cells_table_html([cell, ref], colors), rep.cells_compact_html([cell, ref], colors)):
        assert "<i>" not in html_ and "<r>" not in html_ and "<b>" not in html_ and "<s>" not in html_
        assert "&lt;i&gt;" in html_ or "&lt;r&gt;" in html_


def test_nan_in_a_drawn_value_is_refused_naming_where(tmp_path):
    ev = make_eval(tmp_path / "ev")
    text = (ev / "summary.json").read_text()
    summary = json.loads(text)
    summary["stance-push"]["ours"]["contact_force"] = float("nan")
    (ev / "summary.json").write_text(json.dumps(summary))  # json writes NaN, as a broken run would
    assert "NaN" in (ev / "summary.json").read_text()
    refused([str(ev)], "stance-push/ours/contact_force is NaN, not a finite number")
    summary["stance-push"]["ours"]["contact_force"] = 1.0
    summary["stance-push"]["ours"]["paired"]["dpc"]["motion_energy"]["diff_ci95"] = [0.0, float("inf")]
    (ev / "summary.json").write_text(json.dumps(summary))
    refused([str(ev)], "stance-push/ours/paired/dpc/motion_energy/diff_ci95[1] is Infinity")
    assert not (ev / "report").exists()


def test_nan_where_the_report_draws_nothing_is_accepted(tmp_path):
    """hands_first_rate is NaN in a summary where nothing fell (g1fall evaluate writes it so): not drawn, accepted."""
    ev = make_eval(tmp_path / "ev")
    summary = json.loads((ev / "summary.json").read_text())
    summary["stance-push"]["ours"]["hands_first_rate"] = float("nan")
    (ev / "summary.json").write_text(json.dumps(summary))
    result = runner.invoke(app, ["report", str(ev), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output


def test_a_bad_number_in_the_table_is_refused(tmp_path):
    ev = make_eval(tmp_path / "ev")
    path = ev / "metrics.csv"
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = lines[1].replace(",10,", ",abc,", 1)
    assert ",abc," in lines[1]
    path.write_text("".join(lines))
    refused([str(ev)], "bad upper_mean 'abc'")


@pytest.mark.parametrize("where", ["summary.json", "metrics.csv"])
def test_an_unknown_scenario_is_refused(tmp_path, where):
    ev = make_eval(tmp_path / "ev")
    path = ev / where
    path.write_text(path.read_text().replace("stance-push", "moon-walk"))
    refused([str(ev)], "unknown scenario 'moon-walk'")
    assert "accepted: stance-push, walk-push, walk-break" in refused([str(ev)], "moon-walk")


@pytest.mark.parametrize("table", ["metrics.csv", "configs.csv"])
@pytest.mark.parametrize("cut, expected", [("mid-row", "is cut short"), ("row", "is cut or mixed"),
                                           ("config", "holds 1 configs of ours in stance-push, summary.json 2"),
                                           ("short row", "fields, the header")])
def test_a_cut_table_is_refused(tmp_path, table, cut, expected):
    ev = make_eval(tmp_path / "ev")
    if table == "configs.csv":  # as committed: the report reads configs.csv when metrics.csv is not there
        (ev / "metrics.csv").unlink()
        if cut == "row":  # configs.csv has one row per (config, algorithm): a lost row is a lost config
            cut, expected = "config", "holds 1 configs of ours"
    path = ev / table
    lines = path.read_text().splitlines(keepends=True)
    if cut == "mid-row":
        text = "".join(lines)[:-7]
    elif cut == "row":
        text = "".join(lines[:-1])
    elif cut == "config":
        text = "".join(line for line in lines if not (",ours," in line and CONFIGS[1] in line))
    else:
        text = "".join(lines[:-1]) + ",".join(lines[-1].split(",")[:4]) + "\n"
    path.write_text(text)
    refused([str(ev), "--out", str(tmp_path / "r")], expected)


def test_raw_files_of_an_earlier_run_stay_out_of_the_heatmaps(tmp_path):
    """A folder reused with another grid keeps the earlier run's raw files; only this run's configs (run.json and
    the table) and algorithms enter the heatmaps."""
    ev = make_eval(tmp_path / "ev")
    clean = {m: rep.heatmap_data(ev, "stance-push", "ours", m) for m in METRICS}
    for cfg, alg in (("750N_90deg_head", "ours"), (CONFIGS[0], "ztc")):  # a config, an algorithm not in run.json
        raw = ev / "raw" / "stance-push" / cfg
        raw.mkdir(parents=True, exist_ok=True)
        np.savez(raw / f"{alg}.npz", **{f"{m}_per_step": np.full((STEPS, len(OBJECTS[m])), 1e6) for m in METRICS})
    for m in METRICS:
        np.testing.assert_array_equal(rep.heatmap_data(ev, "stance-push", "ours", m), clean[m])
        assert rep.heatmap_data(ev, "stance-push", "ztc", m) is None
    expected = np.mean([_value(1, i, METRICS.index("contact_force")) for i in range(len(CONFIGS))])
    np.testing.assert_allclose(clean["contact_force"], expected)
    # a config the table holds but run.json does not list (run.json of a later, smaller run): left out too
    run = json.loads((ev / "run.json").read_text())
    run["configs"] = run["configs"][:1]
    (ev / "run.json").write_text(json.dumps(run))
    np.testing.assert_allclose(rep.heatmap_data(ev, "stance-push", "ours", "contact_force"),
                               _value(1, 0, METRICS.index("contact_force")))
    result = runner.invoke(app, ["report", str(ev), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "r" / "heatmap_stance-push_ztc_contact_force.png").exists()


def test_a_corrupt_raw_file_is_one_line(tmp_path):
    ev = make_eval(tmp_path / "ev")
    (ev / "raw" / "stance-push" / CONFIGS[1] / "ours.npz").write_bytes(b"not a zip")
    refused([str(ev), "--out", str(tmp_path / "r")], f"cannot read '{ev}/raw/stance-push/{CONFIGS[1]}/ours.npz'")
    np.savez(ev / "raw" / "stance-push" / CONFIGS[1] / "ours.npz",
             **{f"{m}_per_step": np.zeros((STEPS + 1, len(OBJECTS[m]))) for m in METRICS})
    refused([str(ev), "--out", str(tmp_path / "r")], "has shape (9, 2)")


def test_a_folder_without_run_json_is_reported_from_its_table(tmp_path):
    """Folders older than run.json: accepted, the table says which configs belong to the run."""
    ev = make_eval(tmp_path / "ev")
    (ev / "run.json").unlink()
    result = runner.invoke(app, ["report", str(ev), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "r" / "heatmap_stance-push_ours_contact_force.png").is_file()
