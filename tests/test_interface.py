"""The documented robot-side interface table (README.md or docs/) equals what the code does."""

import re
from pathlib import Path

import numpy as np

from g1fall.contract import HISTORY, N_OBS, actor_obs, fall_pd_gains
from g1fall.sim.robot import DEFAULT_POSE, JOINT_NAMES, NJ, World

ROOT = Path(__file__).resolve().parent.parent


def _interface_section() -> str:
    """The "Robot-side interface" section, from its heading on: in README.md or in a page of docs/."""
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        text = page.read_text() if page.is_file() else ""
        heading = re.search(r"^#+ .*[Rr]obot-side interface", text, re.M)
        if heading:
            return text[heading.start():]
    raise AssertionError("no page of README.md or docs/ has a 'Robot-side interface' section")


SECTION = _interface_section()


def test_joint_table_matches_the_code():
    rows = re.findall(r"^\| (\d+) \| (\w+) \| (-?[\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|$", SECTION, re.M)
    assert [r[1] for r in rows] == list(JOINT_NAMES)
    kp, kd = fall_pd_gains()
    effort = World().effort_limit
    for i, (idx, _, q0, p, d, e) in enumerate(rows):
        assert int(idx) == i
        assert abs(float(q0) - DEFAULT_POSE[i]) < 5e-4
        assert abs(float(p) - kp[i]) < 0.05 and abs(float(d) - kd[i]) < 0.005
        assert float(e) == effort[i]


def test_observation_layout_matches_actor_obs():
    assert f"[1, {HISTORY}, {N_OBS}]" in SECTION and f"[1, {NJ}]" in SECTION
    rows = dict(re.findall(r"^\| (\d+(?:–\d+)?) \| ([^|]+) \|", SECTION, re.M))
    w = World()
    w.reset()
    w.data.qvel[6:] = np.arange(NJ) * 0.01
    w.q[:] = DEFAULT_POSE + 0.1
    last = np.linspace(-1, 1, NJ)
    obs = actor_obs(w, last)
    spans = {k: tuple(int(x) for x in k.split("–")) if "–" in k else (int(k), int(k)) for k in rows}
    q_span = next(s for k, s in spans.items() if "q − q₀" in rows[k])
    qd_span = next(s for k, s in spans.items() if "q̇" in rows[k] and "q − q₀" not in rows[k])
    a_span = next(s for k, s in spans.items() if "previous action" in rows[k])
    np.testing.assert_allclose(obs[q_span[0] : q_span[1] + 1], 0.1, atol=1e-6)
    np.testing.assert_allclose(obs[qd_span[0] : qd_span[1] + 1], np.arange(NJ) * 0.01, atol=1e-6)
    np.testing.assert_allclose(obs[a_span[0] : a_span[1] + 1], last, atol=1e-6)
    assert a_span[1] + 1 == N_OBS
