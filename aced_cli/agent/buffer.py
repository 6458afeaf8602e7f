"""The replay buffer: a preallocated float32 ring (as Stable-Baselines3's ReplayBuffer)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Batch(NamedTuple):
    obs: np.ndarray  # (B, m)
    actions: np.ndarray  # (B, n), in [-1, 1]
    rewards: np.ndarray  # (B,)
    next_obs: np.ndarray  # (B, m), the true next observation, also at a time-limit truncation
    terminated: np.ndarray  # (B,), 1.0 only where the MDP really ended: truncation still bootstraps


FIELDS = Batch._fields


class ReplayBuffer:
    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        self.capacity = int(capacity)
        self.obs = np.zeros((self.capacity, obs_dim), dtype=np.float32)
        self.actions = np.zeros((self.capacity, act_dim), dtype=np.float32)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.next_obs = np.zeros((self.capacity, obs_dim), dtype=np.float32)
        self.terminated = np.zeros(self.capacity, dtype=np.float32)
        self.pos = 0
        self.full = False

    @staticmethod
    def nbytes_for(capacity: int, obs_dim: int, act_dim: int) -> int:
        return 4 * int(capacity) * (2 * obs_dim + act_dim + 2)

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    def add(self, obs, action, reward, next_obs, terminated) -> None:
        i = self.pos
        self.obs[i] = obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_obs[i] = next_obs
        self.terminated[i] = float(terminated)
        self.pos = (i + 1) % self.capacity
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        idx = rng.integers(len(self), size=batch_size)
        return Batch(self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx], self.terminated[idx])

    def state_dict(self) -> dict[str, np.ndarray]:
        """The filled part only, oldest first (copies), and the ring position ``pos``."""
        n = len(self)
        order = np.arange(n) if not self.full else (np.arange(n) + self.pos) % self.capacity
        out = {name: getattr(self, name)[order] for name in FIELDS}
        out["pos"] = np.array(self.pos, dtype=np.int64)
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore ``state_dict``. A full ring of the same capacity gets its rows back where they
        were (so a seeded ``sample`` draws the same transitions); otherwise rows go oldest first."""
        n = state["obs"].shape[0]
        if n > self.capacity:
            raise ValueError(f"the saved buffer holds {n} transitions, more than the capacity {self.capacity}")
        for name in FIELDS:
            target = getattr(self, name)
            if state[name].shape[1:] != target.shape[1:] or state[name].shape[0] != n:
                raise ValueError(
                    f"the saved buffer's '{name}' has shape {state[name].shape}, "
                    f"expected ({n}, {', '.join(map(str, target.shape[1:]))})"
                )
            if state[name].dtype != target.dtype:  # cast on load, a run would go on from other numbers
                raise ValueError(
                    f"the saved buffer's '{name}' holds {state[name].dtype} values, expected {target.dtype}"
                )
        if "pos" in state and state["pos"].dtype.kind not in "iu":
            raise ValueError(f"the saved buffer's 'pos' holds {state['pos'].dtype} values, expected int64")
        full = n == self.capacity
        pos = int(state["pos"]) % self.capacity if full and "pos" in state else 0
        rows = (np.arange(n) + pos) % self.capacity
        for name in FIELDS:
            getattr(self, name)[rows] = state[name]
        self.pos = pos if full else n
        self.full = full
