"""Headless video of a policy: a MuJoCo GL backend that works here, frames, an MP4 or GIF file.

Gymnasium's MuJoCo renderer reads ``MUJOCO_GL`` when it makes its first GL context, so the
backend is chosen (by trying each in a short subprocess, where a failure cannot harm this
process, with the renderer the env uses) before an env renders. MP4 goes through imageio's ffmpeg plugin, GIF through
Pillow: the optional extra ``aced-cli[video]``.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from ..errors import AcedError
from .envs import ENV_CODE_ERRORS, call_env, env_failure, reset_env, step_env

MIN_SIDE, MAX_SIDE = 16, 4096  # pixels: every frame of every episode is held in memory until the file is written
MIN_FPS, MAX_FPS = 1, 240
BACKENDS = ("egl", "osmesa")  # headless, in the order tried (EGL is faster where it exists)
INSTALL_GL = (
    "no OpenGL backend for headless MuJoCo rendering works here: install OSMesa "
    "(Debian/Ubuntu: apt-get install libosmesa6) or Mesa's EGL (apt-get install libegl1 libegl-mesa0)"
)
# MuJoCo's own list (mujoco/rendering/classic/gl_context.py): any other value stops its import on Linux
MUJOCO_GL_VALUES = ("egl", "osmesa", "glfw", "glx", "enable", "enabled", "on", "true", "1")
MUJOCO_GL_OFF = ("disable", "disabled", "off", "false", "0")
# Gymnasium's MuJoCo renderer (gymnasium/envs/mujoco/mujoco_rendering.py) takes fewer, as written: not glx, not EGL
RENDERER_GL_VALUES = ("glfw", "egl", "osmesa")
# a frame of a one-geom model through that renderer: a backend that makes a GL context but no MuJoCo
# render context (glfw without a display) fails here, not in the first episode
_PROBE = (
    "import mujoco\n"
    "from gymnasium.envs.mujoco.mujoco_rendering import OffScreenViewer\n"
    "model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
    "viewer = OffScreenViewer(model, mujoco.MjData(model), 16, 16)\n"
    "viewer.render('rgb_array')\n"
    "viewer.close()\n"
)


class VideoError(AcedError, ValueError):
    """Video that cannot be made here, with one sentence saying what to do."""


def backend_works(name: str) -> bool:
    """Whether MuJoCo makes a GL context with ``MUJOCO_GL=name`` (and PyOpenGL's platform of that name)."""
    return _renders(dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name))


def _renders(env: dict) -> bool:
    """Whether MuJoCo makes a GL context in the environment ``env``, tried in a subprocess."""
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


def choose_gl_backend() -> str:
    """Set MUJOCO_GL to the first headless backend that renders; a value the user set is kept if
    it renders (tried like the others), else refused in one sentence."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        check_gl_variable()
        if chosen not in RENDERER_GL_VALUES:  # MuJoCo takes it, Gymnasium's renderer stops at it
            why = f"cannot render here (Gymnasium's MuJoCo renderer takes only {', '.join(RENDERER_GL_VALUES)})"
        elif not _renders(dict(os.environ)):  # tried as the user set it, PYOPENGL_PLATFORM too
            why = "cannot render here"
        else:
            return chosen
        working = next((b for b in BACKENDS if b != chosen and backend_works(b)), None)
        if working is None:
            raise VideoError(f"MUJOCO_GL={chosen} {why}, and {INSTALL_GL}")
        raise VideoError(f"MUJOCO_GL={chosen} {why}: unset it and aced picks {working}, which does")
    for name in BACKENDS:
        if backend_works(name):
            os.environ["MUJOCO_GL"] = name
            os.environ.setdefault("PYOPENGL_PLATFORM", name)
            return name
    raise VideoError(INSTALL_GL)


def check_gl_variable() -> None:
    """Refuse a MUJOCO_GL that MuJoCo does not know: it stops MuJoCo's import with a traceback."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    if value and value not in MUJOCO_GL_VALUES + MUJOCO_GL_OFF:
        raise VideoError(
            f"MUJOCO_GL={os.environ['MUJOCO_GL']} is not one of MuJoCo's GL backends "
            f"({', '.join(MUJOCO_GL_VALUES[:4])}): unset it and aced picks one that renders"
        )


@contextlib.contextmanager
def mujoco_gl_errors():
    """One sentence instead of the traceback of MuJoCo's import stopped by a MUJOCO_GL it does not know
    (any MuJoCo env makes it, rendering or not)."""
    try:
        yield
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):
            raise
        check_gl_variable()
        raise VideoError(f"MuJoCo cannot start with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {exc}") from None


def check_writer(path: Path) -> None:
    """Refuse early (before any episode runs) a file that cannot be written, a file type or a missing library."""
    from ..files import OutputError, check_output_file

    try:
        check_output_file(path, "--video", (".mp4", ".gif"))
    except OutputError as exc:
        raise VideoError(str(exc)) from None
    suffix = path.suffix.lower()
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


def record(act, env, scaler, episodes: int, every: int, seed: int | None = None, *, env_id: str):
    """Run ``episodes`` episodes with ``act(obs) -> action in [-1, 1]`` and render every ``every``-th
    step (the first and last frames always): (returns, lengths, frames). ``env_id`` names the env in
    the EnvFailure of an error its code raises."""
    import gymnasium as gym

    returns, lengths, frames = np.zeros(episodes), [], []
    for ep in range(episodes):
        obs, _ = reset_env(env_id, env, seed=seed if ep == 0 else None)
        try:
            first = env.render()
        except gym.error.Error as exc:  # e.g. a renderer's package that is not installed
            raise VideoError(f"cannot render frames: {exc}") from None
        except ENV_CODE_ERRORS as exc:
            raise env_failure(env_id, "render()", exc) from None
        if not isinstance(first, np.ndarray) or first.ndim != 3:
            raise VideoError("rendered no frames (it has no rgb_array render mode)")
        frames.append(first)
        done, t = False, 0
        while not done:
            obs, reward, terminated, truncated, _ = step_env(env_id, env, scaler.to_env(act(obs)))
            returns[ep] += float(reward)
            t += 1
            done = terminated or truncated
            if t % every == 0 or done:
                frames.append(call_env(env_id, env.render))
        lengths.append(t)
    return returns, lengths, frames


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise VideoError(f"--video-size takes WIDTHxHEIGHT such as 320x240, got '{text}'") from None
    if not (MIN_SIDE <= w <= MAX_SIDE and MIN_SIDE <= h <= MAX_SIDE) or w % 2 or h % 2:
        raise VideoError(
            f"--video-size {text}: both sides must be even and from {MIN_SIDE} to {MAX_SIDE} (H.264 needs even sides)"
        )
    return w, h


def check_fps(fps: float) -> None:
    if not MIN_FPS <= fps <= MAX_FPS:
        raise VideoError(f"--fps must be from {MIN_FPS} to {MAX_FPS} frames per second, got {fps:g}")
