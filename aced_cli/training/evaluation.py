"""Evaluating a policy: the returns of whole episodes, during training and of a saved checkpoint (``aced eval``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AcedError
from .envs import ActionScaler, call_env, make_env, reset_env, space_signature, step_env

MAX_EPISODES = 100_000  # of one aced eval: more is days of simulation, and a typo more likely than a plan


class EvaluationError(AcedError, ValueError):
    """An evaluation that cannot run as asked, with one sentence saying why."""


def evaluate(act, env, scaler: ActionScaler, episodes: int, seed: int | None = None, *, env_id: str) -> np.ndarray:
    """Returns of ``episodes`` full episodes with ``act(obs) -> action in [-1, 1]``.

    ``seed`` seeds the env's first reset; later resets continue its own RNG. ``env_id`` names the env
    in the EnvFailure of an error its code raises.
    """
    returns = np.zeros(episodes)
    for ep in range(episodes):
        obs, _ = reset_env(env_id, env, seed=seed if ep == 0 else None)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = step_env(env_id, env, scaler.to_env(act(obs)))
            returns[ep] += float(reward)
            done = terminated or truncated
    return returns


@dataclass(frozen=True)
class VideoRequest:
    """What ``aced eval --video`` records: the file, the episodes (0: all), the frame size, the frames/s."""

    path: Path
    episodes: int = 0
    width: int = 320
    height: int = 240
    fps: float = 30.0

    def check(self) -> None:
        """Every check before the first episode: a video is the slow part."""
        from . import video

        if not 0 <= self.episodes <= MAX_EPISODES:
            raise EvaluationError(
                f"--video-episodes must be from 0 (all --episodes) to {MAX_EPISODES:,}, got {self.episodes:,}"
            )
        video.check_writer(self.path)
        video.check_fps(self.fps)


def evaluate_checkpoint(
    checkpoint: str | Path,
    episodes: int = 10,
    seed: int = 0,
    stochastic: bool = False,
    env_id: str | None = None,
    video: VideoRequest | None = None,
) -> dict:
    """Evaluate the policy of a checkpoint on its env (or ``env_id``, whose spaces must match).

    Returns ``env``, ``episodes``, ``mean_return``, ``std_return``, ``returns``, and with ``video``
    a ``video`` entry (the file, its frames, size, fps, the steps between frames, the GL backend);
    the returns are then those of the recorded episodes.
    """
    from . import video as vd
    from .checkpoint import load_policy

    if not 1 <= episodes <= MAX_EPISODES:
        raise EvaluationError(f"--episodes must be from 1 to {MAX_EPISODES:,}, got {episodes:,}")
    if seed < 0:
        raise EvaluationError(f"--seed must be a non-negative integer, got {seed}")
    if env_id is not None and not env_id.strip():
        raise EvaluationError("--env is empty: give an env id, or leave it out for the checkpoint's own")
    if video is not None:
        video.check()
    policy = load_policy(checkpoint, deterministic=not stochastic, seed=seed)
    env_id = env_id or policy.env_id
    with vd.mujoco_gl_errors():
        if video is not None:
            backend = vd.choose_gl_backend()  # before anything imports MuJoCo
            episodes = video.episodes or episodes
            try:
                env = make_env(env_id, render_mode="rgb_array", width=video.width, height=video.height)
            except TypeError:  # not a MuJoCo env: its own frame size
                env = make_env(env_id, render_mode="rgb_array")
        else:
            env = make_env(env_id)
    if space_signature(env) != policy.spaces:
        raise EvaluationError(
            f"environment '{env_id}' has spaces {space_signature(env)}, "
            f"but the checkpoint was trained on {policy.spaces}"
        )
    scaler = ActionScaler(env.action_space.low, env.action_space.high)
    recorded = None
    if video is not None:
        render_fps = env.metadata.get("render_fps") or video.fps
        every = max(1, round(render_fps / video.fps))
        try:
            returns, lengths, frames = vd.record(policy.normalized, env, scaler, episodes, every, seed, env_id=env_id)
        except vd.VideoError as exc:
            raise vd.VideoError(f"environment '{env_id}' {exc}") from None
        call_env(env_id, env.close)  # frees the GL context now, while the modules its finalizer needs are alive
        vd.write(video.path, frames, render_fps / every)
        recorded = {
            "file": str(video.path),
            "frames": len(frames),
            "width": int(frames[0].shape[1]),
            "height": int(frames[0].shape[0]),
            "fps": render_fps / every,
            "every": every,
            "gl": backend,
            "lengths": lengths,
        }
    else:
        returns = evaluate(policy.normalized, env, scaler, episodes, seed, env_id=env_id)
    result = {
        "env": env_id,
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "returns": [float(r) for r in returns],
    }
    if recorded is not None:
        result["video"] = recorded
    return result
