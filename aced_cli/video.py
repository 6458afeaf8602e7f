"""Headless video of a policy: a MuJoCo GL backend that works here, frames, an MP4 or GIF file.

Gymnasium's MuJoCo renderer reads ``MUJOCO_GL`` when it makes its first GL context, so the
backend is chosen (by trying each in a short subprocess, where a failure cannot harm this
process) before an env renders. MP4 goes through imageio's ffmpeg plugin, GIF through
Pillow: the optional extra ``aced-cli[video]``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BACKENDS = ("egl", "osmesa")  # headless, in the order tried (EGL is faster where it exists)
INSTALL_GL = (
    "no OpenGL backend for headless MuJoCo rendering works here: install OSMesa "
    "(Debian/Ubuntu: apt-get install libosmesa6) or Mesa's EGL (apt-get install libegl1 libegl-mesa0)"
)
_PROBE = "import mujoco\nctx = mujoco.GLContext(16, 16)\nctx.make_current()\nctx.free()\n"


class VideoError(ValueError):
    """Video that cannot be made here, with one sentence saying what to do."""


def backend_works(name: str) -> bool:
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


def choose_gl_backend() -> str:
    """Set MUJOCO_GL to the first headless backend that renders (a value the user set is kept)."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    for name in BACKENDS:
        if backend_works(name):
            os.environ["MUJOCO_GL"] = name
            os.environ.setdefault("PYOPENGL_PLATFORM", name)
            return name
    raise VideoError(INSTALL_GL)


def check_writer(path: Path) -> None:
    """Refuse early (before any episode runs) a file type or a missing library."""
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise VideoError(f"--video {path}: give a .mp4 or .gif file")
    if not path.parent.is_dir():
        raise VideoError(f"--video {path}: the folder '{path.parent}' does not exist")
    try:
        if suffix == ".mp4":
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg  # noqa: F401
        else:
            import PIL.Image  # noqa: F401
    except ImportError:
        need = "imageio and imageio-ffmpeg" if suffix == ".mp4" else "Pillow"
        raise VideoError(f"--video {path.name} needs {need}: pip install 'aced-cli[video]'") from None


def write(path: Path, frames: list[np.ndarray], fps: float) -> None:
    """Frames (H, W, 3) uint8 to an MP4 (H.264) or a GIF."""
    if path.suffix.lower() == ".mp4":
        import imageio.v2 as imageio

        # macro_block_size=1: keep the frame size as given (H.264 with yuv420p needs even sides; sizes are checked)
        with imageio.get_writer(
            path, fps=fps, codec="libx264", quality=7, macro_block_size=1, pixelformat="yuv420p"
        ) as w:
            for f in frames:
                w.append_data(f)
    else:
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        # GIF delays are in hundredths of a second
        images[0].save(
            path,
            save_all=True,
            append_images=images[1:],
            duration=max(2, round(100 / fps)) * 10,
            loop=0,
            optimize=False,
        )


def record(act, env, scaler, episodes: int, every: int, seed: int | None = None):
    """Run ``episodes`` episodes with ``act(obs) -> action in [-1, 1]`` and render every ``every``-th
    step (the first and last frames always): (returns, lengths, frames)."""
    import gymnasium as gym

    returns, lengths, frames = np.zeros(episodes), [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        try:
            first = env.render()
        except gym.error.Error as exc:  # e.g. a renderer's package that is not installed
            raise VideoError(f"cannot render frames: {exc}") from None
        if not isinstance(first, np.ndarray) or first.ndim != 3:
            raise VideoError("rendered no frames (it has no rgb_array render mode)")
        frames.append(first)
        done, t = False, 0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(scaler.to_env(act(obs)))
            returns[ep] += float(reward)
            t += 1
            done = terminated or truncated
            if t % every == 0 or done:
                frames.append(env.render())
        lengths.append(t)
    return returns, lengths, frames


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise VideoError(f"--video-size takes WIDTHxHEIGHT such as 320x240, got '{text}'") from None
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise VideoError(f"--video-size {text}: both sides must be even and at least 16 (H.264 needs even sides)")
    return w, h
