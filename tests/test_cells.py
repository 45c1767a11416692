"""The cell view (g1fall.bench.cells): per pushed body and force, failed actuator and push direction, each
algorithm's mean, the paired difference to ours with its interval, the configs won and the hardest cells; written
by g1fall evaluate, drawn by g1fall report (also from a committed folder's configs.csv), and the page opens in a
browser with every image."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from g1fall.bench import cells
from g1fall.bench.benchmark import AlgorithmSpec, evaluate
from g1fall.bench.report import colors_for, learned_labels, read_configs
from g1fall.bench.report import report as make_report
from g1fall.bench.scenarios import Grid, configs
from g1fall.bench.stats import bootstrap_ci

# The shipped policy's committed evaluation (results/shipped/ at seed 0, 4 rollouts: summary.json, configs.csv,
# run.json) as it stood for issue 51's table, copied so that the test does not follow later evaluations.
SHIPPED = Path(__file__).resolve().parent / "data" / "shipped_seed0"


@pytest.fixture(scope="module")
def shipped_rows():
    return read_configs(SHIPPED / "configs.csv")


def _at(view, **key) -> dict:
    """{algorithm: entry} of the group matching ``key``."""
    out = {e["algorithm"]: e for e in view if all(e.get(k) == v for k, v in key.items())}
    assert out, key
    return out


# issue 51's table: SHIPPED/configs.csv, seed 0, 4 rollouts. (scenario, body, force): Baseline falls,
# CF ours / crouch / DPC, configs where ours < crouch (CF), E ours / crouch / DPC
ISSUE_51 = [
    ("stance-push", "head", "350", 0.62, (58.8, 69.1, 69.3), (7, 8), (3.12, 3.52, 4.40)),
    ("stance-push", "head", "550", 1.00, (69.2, 59.5, 70.3), (2, 8), (4.80, 5.83, 5.29)),
    ("stance-push", "head", "750", 1.00, (76.5, 71.0, 81.9), (3, 8), (7.05, 7.62, 6.51)),
    ("stance-push", "torso", "550", 0.31, (56.8, 61.0, 67.7), (6, 8), (3.71, 4.08, 4.79)),
    ("stance-push", "torso", "750", 1.00, (67.4, 56.9, 70.2), (1, 8), (4.94, 5.78, 5.52)),
    ("walk-push", "head", "750", 1.00, (76.2, 84.8, 84.3), (17, 24), (7.55, 7.92, 7.03)),
    ("walk-push", "torso", "750", 1.00, (67.1, 62.4, 78.8), (7, 24), (5.25, 6.16, 5.86)),
    ("walk-push", "pelvis", "750", 0.09, (59.6, 84.5, 79.4), (23, 24), (3.26, 3.41, 4.96)),
]


@pytest.mark.parametrize("scenario, body, force, falls, cf, won, energy", ISSUE_51,
                         ids=[f"{s}-{b}-{f}" for s, b, f, *_ in ISSUE_51])
def test_the_shipped_cells_are_issue_51s_table(shipped_rows, scenario, body, force, falls, cf, won, energy):
    g = _at(cells.view(shipped_rows, "cells"), scenario=scenario, body=body, force=force)
    assert round(g["baseline"]["fall_rate"], 2) == pytest.approx(falls)
    assert g["ours"]["baseline_fall_rate"] == g["baseline"]["fall_rate"]
    assert g["ours"]["hardest"] is (falls >= 0.9)
    for alg, c, e in zip(("ours", "crouch", "dpc"), cf, energy):
        assert round(g[alg]["contact_force"], 1) == pytest.approx(c)
        assert round(g[alg]["motion_energy"], 2) == pytest.approx(e)
    assert g["crouch"]["n_paired"] == won[1] == g["crouch"]["n_configs"]
    assert round(g["crouch"]["contact_force_won"] * won[1]) == won[0]
    assert g["ours"]["contact_force_diff"] is None and g["ours"]["reference"] == "ours"


def test_the_shipped_directions_are_issue_51s(shipped_rows):
    """By push direction over all bodies and forces (issue 51's text)."""
    d = cells.view(shipped_rows, "directions")
    for scenario, direction, want in (("stance-push", "90", {"ours": 77.3, "dpc": 66.2}),
                                      ("stance-push", "0", {"ours": 58.6, "crouch": 55.9}),
                                      ("stance-push", "180", {"ours": 55.0, "crouch": 52.3, "dpc": 51.8}),
                                      ("walk-push", "180", {"ours": 58.2, "crouch": 56.5})):
        g = _at(d, scenario=scenario, direction=direction)
        assert g["ours"]["n_configs"] == 9
        for alg, cf in want.items():
            assert round(g[alg]["contact_force"], 1) == pytest.approx(cf)
    assert not any(e["scenario"] == "walk-break" for e in d)  # one direction: no direction view


def _rows(values: dict[str, dict[str, float]], falls: dict[str, float] | None = None) -> list[dict]:
    """configs.csv-like rows of one stance-push cell: {algorithm: {config: contact force}}."""
    out = []
    for alg, per in values.items():
        for i, (cfg, cf) in enumerate(per.items()):
            out.append({"scenario": "stance-push", "config": cfg, "algorithm": alg, "contact_force": str(cf),
                        "motion_energy": str(cf / 10), "actuation_impulse": "0.1",
                        "fall_rate": str((falls or {}).get(alg, 1.0)), "force": "550.0", "body": "head",
                        "direction": str(45.0 * i), "speed": "0.0", "broken": ""})
    return out


def test_paired_columns_are_the_summarys_paired_comparison_by_hand():
    ours = {"a": 50.0, "b": 60.0, "c": 70.0, "d": 40.0}
    crouch = {"a": 55.0, "b": 58.0, "c": 80.0}  # one config fewer: paired on the three both ran
    g = _at(cells.view(_rows({"ours": ours, "crouch": crouch})), body="head")
    d = np.array([ours[c] - crouch[c] for c in crouch])
    e = g["crouch"]
    assert e["n_configs"] == e["n_paired"] == 3 and g["ours"]["n_configs"] == 4
    assert e["contact_force"] == pytest.approx(np.mean(list(crouch.values())))
    assert e["contact_force_diff"] == pytest.approx(d.mean())
    assert [e["contact_force_diff_lo"], e["contact_force_diff_hi"]] == bootstrap_ci(d)
    assert e["contact_force_won"] == pytest.approx(2 / 3)
    assert e["motion_energy_diff"] == pytest.approx(d.mean() / 10)


def test_one_config_gives_no_interval_and_no_reference_no_differences():
    g = _at(cells.view(_rows({"ours": {"a": 1.0}, "dpc": {"a": 2.0}})), body="head")
    assert g["dpc"]["contact_force_diff"] == -1.0 and g["dpc"]["contact_force_diff_lo"] is None
    g = _at(cells.view(_rows({"ztc": {"a": 1.0, "b": 2.0}, "dpc": {"a": 2.0, "b": 1.0}}), reference=None), body="head")
    assert all(e["contact_force_diff"] is None and e["reference"] is None for e in g.values())


@pytest.mark.parametrize("falls, hardest", [(0.9, True), (1.0, True), (0.875, False), (None, None)])
def test_hardest_is_baseline_falling_in_at_least_90_percent(falls, hardest):
    values = {"ours": {"a": 1.0, "b": 2.0}}
    if falls is not None:
        values["baseline"] = {"a": 3.0, "b": 4.0}
    g = _at(cells.view(_rows(values, {"baseline": falls or 0.0})), body="head")
    assert g["ours"]["hardest"] is hardest
    assert g["ours"]["baseline_fall_rate"] == (None if falls is None else pytest.approx(falls))


def test_the_reference_is_ours_else_the_first_learned_policy():
    assert cells.reference_of(["dpc", "mine", "ours"], ["mine"]) == "ours"
    assert cells.reference_of(["dpc", "mine", "theirs"], ["theirs", "mine"]) == "theirs"
    assert cells.reference_of(["dpc", "ztc"], ["gone"]) is None
    run = {"algorithms": {"dpc": {"role": "dpc"}, "mine": {"role": "learned"}, "mine-a0": {"role": "prior"}}}
    assert learned_labels(run) == ["mine"] and learned_labels({"algorithms": []}) == []


def test_the_views_round_trip_through_their_csv(tmp_path, shipped_rows):
    views = cells.write_views(tmp_path, shipped_rows)
    for kind in cells.VIEWS:
        with open(tmp_path / f"{kind}.csv", newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
        assert reader.fieldnames == cells.columns(kind) and len(rows) == len(views[kind])
        for row, e in zip(rows, views[kind]):
            assert float(row["contact_force"]) == pytest.approx(e["contact_force"], rel=1e-5)
            assert row["hardest"] == {True: "1", False: "0", None: ""}[e["hardest"]]
            assert row["contact_force_won"] == ("" if e["contact_force_won"] is None else f"{e['contact_force_won']:.6g}")
    assert len(views["cells"]) == 6 * (9 + 3 + 6)  # six algorithms × (stance-push, walk-push, walk-break) cells


def test_evaluate_writes_the_cell_views_beside_configs_csv(tmp_path):
    cfgs = configs("stance-push", Grid(forces=(550.0,), directions=(0.0, 180.0), bodies=("torso",)))
    evaluate(cfgs, [AlgorithmSpec(a) for a in ("baseline", "dpc", "ours")], 1, seed=0, out=tmp_path, workers=2)
    expected = cells.view(read_configs(tmp_path / "configs.csv"), "cells", "ours")
    with open(tmp_path / "cells.csv", newline="") as f:
        written = list(csv.DictReader(f))
    assert [r["algorithm"] for r in written] == ["baseline", "dpc", "ours"]
    for row, e in zip(written, expected):
        assert row["body"] == "torso" and row["force"] == "550" and row["n_configs"] == "2"
        assert float(row["contact_force"]) == pytest.approx(e["contact_force"], rel=1e-5)
    assert written[1]["reference"] == "ours" and written[1]["contact_force_diff"] != ""
    with open(tmp_path / "directions.csv", newline="") as f:
        assert {r["direction"] for r in csv.DictReader(f)} == {"0", "180"}


def test_every_algorithm_has_its_own_colour_in_every_figure():
    algs = ["baseline", "ztc", "dpc", "crouch", "ours", "ours-a0", "mine", "mine@det", *[f"p{i}" for i in range(20)]]
    colors = colors_for(algs)
    assert len(set(colors.values())) == len(algs)
    assert colors["dpc"] != colors["ours-a0"]
    assert colors_for(["dpc", "ours"]) == {"dpc": colors["dpc"], "ours": colors["ours"]}  # the built-ins' own


@pytest.fixture(scope="module")
def shipped_report(tmp_path_factory):
    """The report of the committed evaluation (summary.json, configs.csv, run.json), written elsewhere."""
    folder = tmp_path_factory.mktemp("shipped") / "shipped"
    folder.mkdir()
    for name in ("summary.json", "configs.csv", "run.json"):
        shutil.copy(SHIPPED / name, folder / name)
    return folder, make_report(folder, folder.parent / "report")


def test_the_committed_results_report_their_cell_view(shipped_report):
    folder, page_path = shipped_report
    page = page_path.read_text()
    out = page_path.parent
    assert {f"cells_{s}.png" for s in ("stance-push", "walk-push", "walk-break")} | {
        "directions_stance-push.png", "directions_walk-push.png"} <= {p.name for p in out.iterdir()}
    # the hardest cells' row of issue 51 (stance-push head 550 N), shaded
    row = re.search(r"<tr class='hard'><td>stance-push</td><td>head 550 N</td><td>100%</td><td>8</td>"
                    r"<td>69.2 / 59.5 / 70.3</td><td>\+9.6 \[[^<]*<br><span class='won'>won 2/8</span>", page)
    assert row, "the head 550 N cell is not in the page"
    assert "<tr><td>stance-push</td><td>pelvis 350 N</td><td>0%</td>" in page  # not shaded
    assert str(folder.resolve()) not in page and "<title>Falling damage of 6 algorithms" in page
    md = (out / "summary.md").read_text()
    assert "| stance-push | head 550 N | 100% | 69.2 / 59.5 / 70.3 | 2/8 / 5/8 | 4.80 / 5.83 / 5.29 |" in md


def _chromium() -> str | None:
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


def test_the_page_opens_in_headless_chromium_with_every_image(request, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium not installed (Debian: apt-get install chromium): the page is not rendered")
    _, page_path = request.getfixturevalue("shipped_report")
    page = page_path.read_text()
    n_images = page.count("<img ")
    assert n_images == len(list(page_path.parent.glob("*.png"))) >= 10
    probe = ("<script>window.addEventListener('load',()=>{const i=[...document.images];document.body.setAttribute("
             "'data-loaded',i.filter(x=>x.complete&&x.naturalWidth>0).length+'/'+i.length)})</script>")
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("</body>", probe + "</body>"))
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--virtual-time-budget=20000"]
    dom = subprocess.run([browser, *flags, "--dump-dom", probed.as_uri()], capture_output=True, text=True,
                         timeout=180).stdout
    assert re.search(r'data-loaded="(\d+)/(\d+)"', dom).groups() == (str(n_images), str(n_images))
    shot = tmp_path / "page.png"
    subprocess.run([browser, *flags, f"--screenshot={shot}", "--window-size=1400,3000", page_path.as_uri()],
                   capture_output=True, timeout=180)
    from PIL import Image

    with Image.open(shot) as im:
        pixels = np.asarray(im.convert("L"))
    assert pixels.shape == (3000, 1400) and (pixels < 128).mean() > 0.01  # drawn, not a blank page
