"""How spread a trained policy is, and where: per state and action dimension, the std of its
actions, binned by where the policy sits (|median action|), beside the std a tanh-Gaussian at
that place needs for its F to reach the automatic-alpha target T (docs/reproduction.md,
"Closing the learning gap").

    python examples/policy_spread.py RUN [RUN ...]

A RUN is a run folder with checkpoint.npz and buffer.npz (what ``aced train --out`` writes); the
states come from its replay buffer. The target comparison needs the ged regularizer with a phi.
"""

import sys
from pathlib import Path

import numpy as np

from aced_cli import ged
from aced_cli.training import checkpoint

BINS = ((0.0, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 1.0))


def std_reaching(target: float, phi, center: float, rng: np.random.Generator) -> float:
    """The action std of tanh(mu + s Z), tanh(mu) = center, whose per-dimension F is ``target``."""
    mu, lo, hi = np.arctanh(min(center, 0.995)), 0.005, 4.0
    z = rng.standard_normal((4000, 1, 1))
    for _ in range(30):  # F grows with s: bisect
        s = (lo + hi) / 2
        value = ged.regularizer_value_and_grad(np.tanh(mu + s * z), phi, need_grad=False)[0][0]
        lo, hi = (s, hi) if value < target else (lo, s)
    return float(np.tanh(mu + s * z).std())


def main(runs: list[str]) -> None:
    for run in map(Path, runs):
        agent, meta = checkpoint.load_algorithm_checkpoint(run / "checkpoint.npz")
        buffer, _ = checkpoint.load_npz(run / "buffer.npz", kind="aced-buffer")
        rng = np.random.default_rng(0)
        obs = buffer["obs"][rng.choice(len(buffer["obs"]), min(500, len(buffer["obs"])), replace=False)]
        a = agent.actor.sample(agent.actor_params, obs, 256, rng)[0]  # (256, B, n)
        std, center = a.std(axis=0).ravel(), np.abs(np.median(a, axis=0)).ravel()
        cfg = agent.options  # its ACEDSettings
        print(
            f"{run}: step {meta['step']}, {cfg.policy} {cfg.reg}, alpha {agent.alpha:.2f}, action std per state "
            f"and dimension: median {np.median(std):.3f}"
        )
        target = ged.target_value(cfg.phi, 1, cfg.target_std) if cfg.reg == "ged" and not cfg.joint else None
        for lo, hi in BINS:
            inside = (center >= lo) & (center < hi + (hi == 1.0))
            if inside.sum() < 10:
                continue
            needs = (
                ""
                if target is None
                else f"; F reaches T there at std {std_reaching(target, cfg.phi, (lo + hi) / 2, rng):.3f}"
            )
            print(
                f"  |median action| in [{lo:.1f}, {hi:.1f}): {inside.mean():4.0%} of them, "
                f"std {np.median(std[inside]):.3f}{needs}"
            )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
