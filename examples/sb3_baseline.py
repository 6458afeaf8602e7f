"""Env steps/s of Stable-Baselines3's SAC (or SBX's) on the same task, for `aced bench` to compare with.

Not a dependency of aced: run it in a throwaway virtual environment, in the same sitting
as `aced bench`, so both figures come from the same machine state:

    python -m venv /tmp/sb3 && /tmp/sb3/bin/pip install torch==2.13.0 stable-baselines3 "gymnasium[mujoco]"
    /tmp/sb3/bin/python examples/sb3_baseline.py --env Hopper-v4 --steps 2000 --warmup 2000

For SBX (JAX), install torch first, or sbx-rl's stable-baselines3 pulls a CUDA build of it:

    python -m venv /tmp/sbx && /tmp/sbx/bin/pip install torch==2.13.0
    /tmp/sbx/bin/pip install sbx-rl "gymnasium[mujoco]"
    /tmp/sbx/bin/python examples/sb3_baseline.py --env Hopper-v4 --steps 2000 --warmup 2000 --sbx

It times the steps after the warm-up (one update per step, batch 256, 256x256 networks:
SB3's SAC defaults, which are also the paper's), as `aced bench` does for ACED.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Hopper-v4")
    parser.add_argument("--steps", type=int, default=2000, help="steps timed after the warm-up")
    parser.add_argument("--warmup", type=int, default=2000, help="random steps before learning starts")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--sbx", action="store_true", help="time SBX (JAX) instead of SB3 (PyTorch)")
    args = parser.parse_args()
    try:
        import gymnasium as gym

        if args.sbx:
            from sbx import SAC
        else:
            import torch
            from stable_baselines3 import SAC

            if args.threads:
                torch.set_num_threads(args.threads)
    except ImportError as exc:
        print(
            f"sb3_baseline: {exc.name} is not installed; see the top of this file for the throwaway venv",
            file=sys.stderr,
        )
        return 2
    from stable_baselines3.common.callbacks import BaseCallback

    class Clock(BaseCallback):
        """Notes the time when learning starts."""

        def __init__(self):
            super().__init__()
            self.t_learning = None

        def _on_step(self) -> bool:
            if self.num_timesteps == args.warmup and self.t_learning is None:
                self.t_learning = time.perf_counter()
            return True

    model = SAC(
        "MlpPolicy",
        gym.make(args.env),
        learning_starts=args.warmup,
        batch_size=256,
        buffer_size=1_000_000,
        train_freq=1,
        gradient_steps=1,
        seed=0,
        device="cpu",
        verbose=0,
    )
    clock = Clock()
    model.learn(total_timesteps=args.warmup + args.steps, callback=clock)
    rate = args.steps / (time.perf_counter() - clock.t_learning)
    print(
        json.dumps(
            {
                "library": "sbx" if args.sbx else "stable-baselines3",
                "env": args.env,
                "steps": args.steps,
                "warmup": args.warmup,
                "steps_per_s": rate,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
