"""g1fall report on a tiny evaluation: every figure, the HTML, tables equal to summary.json."""

import json
import re

import pytest
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.bench.benchmark import AlgorithmSpec, evaluate
from g1fall.bench.report import ReportError, distribution_difference, load, short_name
from g1fall.bench.scenarios import Grid, configs


@pytest.fixture(scope="module")
def eval_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    cfgs = (configs("stance-push", Grid(forces=(550.0, 750.0), directions=(0.0, 90.0, 180.0), bodies=("torso", "head")))
            + configs("walk-push", Grid(directions=(0.0,), bodies=("torso",), speeds=(0.15, 0.4, 0.75)))
            + configs("walk-break", Grid(broken=("left_knee", "left_hip_pitch"), speeds=(0.4,))))
    evaluate(cfgs, [AlgorithmSpec(a) for a in ("ztc", "dpc")], 1, seed=0, out=out, workers=2)
    return out


def test_report_draws_every_figure_and_html(eval_dir, tmp_path):
    result = CliRunner().invoke(app, ["report", str(eval_dir), "--out", str(tmp_path / "r"), "--compare", "dpc:ztc"])
    assert result.exit_code == 0, result.output
    pngs = {p.name: p for p in (tmp_path / "r").glob("*.png")}
    expected = {"aggregate.png", "stance-push_by_body.png", "stance-push_by_force.png", "walk-push_by_speed.png",
                "walk-break_by_broken.png"}
    expected |= {f"heatmap_{s}_dpc_{m}.png" for s in ("stance-push", "walk-push", "walk-break")
                 for m in ("contact_force", "motion_energy", "actuation_impulse")}
    expected |= {f"distribution_{s}_dpc_minus_ztc.png" for s in ("stance-push", "walk-push", "walk-break")}
    assert expected <= set(pngs)
    from PIL import Image

    for name in expected:
        with Image.open(pngs[name]) as im:
            assert im.size[0] >= 1000 and im.size[1] >= 400, name
    page = (tmp_path / "r" / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(pngs)  # self-contained: every figure drawn is in the page
    summary = json.loads((eval_dir / "summary.json").read_text())
    for scenario, algs in summary.items():
        for alg, e in algs.items():
            row = re.search(rf"<tr><td>{scenario}</td><td>{alg}</td>(.*?)</tr>", page).group(1)
            cells = re.findall(r"<td>(.*?)</td>", row)
            half = {m: (e[f"{m}_ci95"][1] - e[f"{m}_ci95"][0]) / 2 for m in ("contact_force", "motion_energy")}
            assert cells[0] == f"{e['contact_force']:.1f} ±{half['contact_force']:.1f}"
            assert cells[3] == f"{e['motion_energy']:.2f} ±{half['motion_energy']:.2f}"
            assert cells[4].startswith(f"{e['actuation_impulse']:.3f}") and cells[5] == f"{e['fall_rate']:.1%}"
            assert cells[6] == f"{e['inverted_rate']:.1%}" and cells[7] == str(e["n_rollouts"])


def test_distribution_difference_sums_to_zero(eval_dir):
    _, rows = load(eval_dir)
    diff = distribution_difference(rows, "stance-push", "dpc", "ztc", "contact_force")
    assert len(diff) == 30 and abs(sum(diff.values())) < 1e-9


def test_missing_or_partial_folder_says_what_is_missing(tmp_path):
    with pytest.raises(ReportError, match="not found"):
        load(tmp_path / "none")
    (tmp_path / "partial").mkdir()
    (tmp_path / "partial" / "summary.json").write_text("{}")
    with pytest.raises(ReportError, match="missing metrics.csv"):
        load(tmp_path / "partial")
    result = CliRunner().invoke(app, ["report", str(tmp_path / "none")])
    assert result.exit_code == 2 and "not found" in result.output


def test_short_names_follow_the_paper():
    assert short_name("left_hip_pitch_link") == "l-hip-p"
    assert short_name("right_wrist_yaw_link") == "r-wrist-y"
    assert short_name("torso_link") == "torso" and short_name("waist_roll") == "waist-r"


def test_bracing_table_matches_configs_csv(eval_dir):
    import csv

    from g1fall.bench.report import bracing

    table = bracing(eval_dir)
    assert set(table) == {"forward", "sideways", "backward"}
    rows = [r for r in csv.DictReader(open(eval_dir / "configs.csv"))
            if r["scenario"] != "walk-break" and r["algorithm"] == "dpc" and float(r["direction"]) == 90.0]
    e = table["sideways"]["dpc"]
    assert e["configs"] == len(rows) == 4  # 2 forces × 2 bodies at 90°; 270° is not in this grid
    assert e["critical_cf"] == pytest.approx(sum(float(r["critical_contact_force"]) for r in rows) / 4)
    assert 0.0 <= e["hands_first"] <= 1.0


def test_a_folder_as_committed_can_be_reported(eval_dir, tmp_path):
    """.gitignore leaves metrics.csv and raw/ out of results/: report works from summary.json and configs.csv,
    leaving out only the figures that need per-object values."""
    import shutil

    assert (eval_dir / "metrics.csv").is_file()
    folder = tmp_path / "committed"
    shutil.copytree(eval_dir, folder, ignore=shutil.ignore_patterns("metrics.csv", "raw", "report"))  # as committed
    assert not (folder / "metrics.csv").exists() and not (folder / "raw").exists()
    result = CliRunner().invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    made = {p.name for p in (folder / "report").iterdir()}
    assert {"report.html", "aggregate.png", "stance-push_by_body.png", "walk-push_by_speed.png",
            "walk-break_by_broken.png"} <= made
    # the heatmaps need per-object values, which only metrics.csv holds (test_report_draws_every_figure_and_html
    # draws them from the same evaluation with it)
    assert not any(name.startswith("heatmap_") for name in made)
