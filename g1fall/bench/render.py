"""``g1fall render``: offscreen videos of benchmark rollouts, algorithms side by side, and a snapshot strip.

Rendering runs in the main process only. Without a GPU it uses Mesa: ``MUJOCO_GL=egl`` (Debian's
libegl1, libegl-mesa0, libgl1-mesa-dri) or ``MUJOCO_GL=osmesa`` (libosmesa6). Shadows, reflections and
the skybox are switched off and offscreen multisampling is 0: ≈ 7× faster on llvmpipe.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from g1fall.bench.benchmark import AlgorithmSpec, replay
from g1fall.bench.scenarios import Config
from g1fall.sim.robot import World

GL_HINT = ("no OpenGL backend for offscreen rendering; install Debian's libegl1 libegl-mesa0 libgl1-mesa-dri "
           "(MUJOCO_GL=egl, the default here) or libosmesa6 (MUJOCO_GL=osmesa)")


class RenderError(RuntimeError):
    """Rendering is impossible here (no GL backend, bad output file); one-line message."""


class Camera:
    """A renderer following the pelvis from the side-front, with the costly effects off."""

    def __init__(self, world: World, width: int, height: int):
        world.model.vis.quality.offsamples = 0
        vis = world.model.vis.global_  # the offscreen buffer must hold the frame (the model's is 640 x 480)
        vis.offwidth, vis.offheight = max(vis.offwidth, width), max(vis.offheight, height)
        try:
            self.renderer = mujoco.Renderer(world.model, height, width)
        except Exception as exc:  # GL context creation failed
            raise RenderError(f"{GL_HINT} ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
        self.world = world
        self.cam = mujoco.MjvCamera()
        self.cam.distance, self.cam.azimuth, self.cam.elevation = 2.6, 135.0, -20.0

    def frame(self) -> np.ndarray:
        d = self.world.data
        self.cam.lookat[:] = (d.qpos[0], d.qpos[1], 0.5)
        self.renderer.update_scene(d, self.cam)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
            self.renderer.scene.flags[flag] = 0
        return self.renderer.render().copy()


def record(cfg: Config, spec: AlgorithmSpec, seed: int, rollout: int, seconds: float, before: float, fps: int,
           width: int, height: int) -> list[np.ndarray]:
    """Frames of one rollout: ``before`` s of the pre-event phase, then ``seconds`` s after the event."""
    world = World()
    cam = Camera(world, width, height)
    ticks_per_s = round(1.0 / world.control_dt)
    every = max(1, round(ticks_per_s / fps))
    frames: list[np.ndarray] = []

    def pre(k: int, n: int) -> None:
        if k >= n - round(before * ticks_per_s) and (n - k) % every == 0:
            frames.append(cam.frame())

    def win(k: int, n: int) -> None:
        if k % every == 0:
            frames.append(cam.frame())

    replay(cfg, spec, seed, rollout, world, on_pre_tick=pre, on_tick=win, window=seconds)
    return frames


def _label_layout(shape: tuple[int, ...], text: str):
    """(font, text origin, box (x0, y0, x1, y1)) of :func:`label` on an image of ``shape``: a font of a twelfth of
    the height (at least 10 px), the box around the text from the corner."""
    font = ImageFont.load_default(size=max(10, shape[0] // 12))
    pad = max(2, shape[0] // 60)
    _, _, right, bottom = ImageDraw.Draw(Image.new("RGB", (1, 1))).textbbox((pad, pad), text, font=font)
    return font, (pad, pad), (0, 0, min(right + pad, shape[1] - 1), min(bottom + pad, shape[0] - 1))


def label(image: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``image`` (H × W × 3, uint8) with ``text`` in its top-left corner, white on a black box."""
    font, origin, box = _label_layout(image.shape, text)
    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    draw.rectangle(box, fill=(0, 0, 0))
    draw.text(origin, text, font=font, fill=(255, 255, 255))
    return np.asarray(picture).copy()


def label_area(shape: tuple[int, ...], text: str) -> tuple[int, int]:
    """(height, width) in pixels of the corner box :func:`label` draws ``text`` in."""
    _, _, box = _label_layout(shape, text)
    return box[3] + 1, box[2] + 1


def snapshot_strip(videos: list[list[np.ndarray]], names: list[str], picks: np.ndarray) -> np.ndarray:
    """One row per algorithm of the frames ``picks``, each row's first snapshot labelled with its name."""
    rows = []
    for video, name in zip(videos, names):
        frames = [video[i] for i in picks]
        frames[0] = label(frames[0], name)
        rows.append(np.concatenate(frames, axis=1))
    return np.concatenate(rows, axis=0)


def render(cfg: Config, specs: list[AlgorithmSpec], out: Path, seed: int = 0, rollout: int = 0,
           seconds: float = 3.0, before: float = 0.5, fps: int = 25, width: int = 480, height: int = 360,
           progress=None) -> tuple[Path, Path]:
    """Write the side-by-side video to ``out`` (.mp4 or .gif) and a 6-snapshot strip beside it (PNG); each panel of
    the video and each row of the strip is labelled with its algorithm."""
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise RenderError(f"bad output file '{out}'; accepted: a .mp4 or .gif path")
    videos = []
    for spec in specs:
        videos.append(record(cfg, spec, seed, rollout, seconds, before, fps, width, height))
        if progress:
            progress(spec.name)
    n = min(len(v) for v in videos)
    names = [spec.label for spec in specs]
    side = [np.concatenate([label(v[i], name) for v, name in zip(videos, names)], axis=1) for i in range(n)]
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".mp4":
        imageio.mimwrite(out, side, fps=fps, codec="libx264", macro_block_size=8, quality=7)
    else:
        imageio.mimwrite(out, side, duration=1000 / fps, loop=0)
    # the strip: 6 moments from the event to the end, one row per algorithm
    first = n - round(seconds * fps)
    picks = np.linspace(max(first, 0), n - 1, 6).round().astype(int)
    strip = snapshot_strip(videos, names, picks)
    strip_path = out.with_name(out.stem + "_strip.png")
    imageio.imwrite(strip_path, strip)
    return out, strip_path
