"""g1fall render: a 1-second video with the expected number of frames, where a GL backend exists."""

import os
import subprocess
import sys

import pytest


def test_one_second_render_has_the_expected_frames(tmp_path):
    out = tmp_path / "fall.mp4"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, "-m", "g1fall_cli.main", "render", "--scenario", "stance-push", "--config", "0",
           "-a", "ztc", "-a", "dpc", "--seconds", "1", "--before", "0", "--fps", "10", "--width", "160",
           "--height", "120", "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    if result.returncode == 2 and "no OpenGL backend" in result.stderr:
        pytest.skip(f"no offscreen GL backend here: {result.stderr.strip()}")
    assert result.returncode == 0, result.stderr
    import imageio.v2 as imageio

    reader = imageio.get_reader(out)
    frames = [f for f in reader]
    assert len(frames) == 10  # 1 s at 10 fps after the event
    assert frames[0].shape == (120, 320, 3)  # two algorithms side by side
    strip = imageio.imread(tmp_path / "fall_strip.png")
    assert strip.shape == (240, 960, 3)  # 6 snapshots × 2 algorithms
    assert frames[0].std() > 5  # not a blank image


def test_bad_config_is_one_line_error():
    from g1fall_cli.main import app
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["render", "--config", "999"])
    assert result.exit_code == 2 and "unknown config '999'" in result.output
