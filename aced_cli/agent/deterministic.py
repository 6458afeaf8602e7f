"""The deterministic-policy actor-critics the paper compares with (its Figure 2): DDPG and TD3.

Both follow the public code of Fujimoto et al. (ICML 2018): a deterministic tanh actor with a
Polyak target, critics with Polyak targets (``critics.Critics``), Adam, and the deterministic
policy gradient through Q_1. DDPG is the authors' re-tuned DDPG ("OurDDPG"): one critic, every
network updated at every step. TD3 adds the three changes of its paper, each a few lines below:
twin critics with the clipped double-Q target, target policy smoothing, and the actor and the
targets updated every ``policy_delay`` critic updates (docs/baselines.md).

That code is https://github.com/sfujim/TD3, which "the authors' code" below means: ``TD3.py``,
``OurDDPG.py`` (the re-tuned DDPG followed here; its ``DDPG.py`` is Lillicrap et al.'s, which is
not) and ``main.py``, whose defaults these are (exploration noise 0.1, smoothing noise 0.2 clipped
to 0.5, policy delay 2, batch 256, tau 0.005) and where a time limit does not stop the bootstrap.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .. import nn
from .base import MAX_COUNT, Algorithm, SettingsError, mlp_params
from .buffer import Batch
from .critics import Critics
from .settings import Sentence, setting

# agent/actors.py is imported where it is used, not here: the command reads these settings (TrainConfig's
# fields) at its start, ``aced --help`` included, without loading the policies

# of a noise's std or clip, in units of half the action range: 500 times the width of the box [-1, 1], where
# a std of 1,000 leaves fewer than 0.1% of the noisy actions off a clip (from about 1e38 float32 overflows)
MAX_NOISE = 1000.0


@dataclass(frozen=True)
class DeterministicSettings:
    """The settings of DDPG, which TD3 has too: the exploration noise; the defaults are Fujimoto et al.'s.

    Each field is the one declaration of its setting (``settings.setting``); ``TrainConfig``
    takes them as its own.
    """

    exploration_noise: float = setting(
        0.1, "td3, ddpg: std of the Gaussian exploration noise on the actions, in units of half the action range"
    )


@dataclass(frozen=True)
class TD3Settings(DeterministicSettings):
    """TD3's settings: the exploration noise, and its target policy smoothing and its delay."""

    target_policy_noise: float = setting(
        0.2, "td3: std of the target policy smoothing noise, in units of half the action range"
    )
    target_noise_clip: float = setting(0.5, "td3: the smoothing noise is clipped to +-this, in the same units")
    policy_delay: int = setting(2, "td3: the actor and the target networks move every this many critic updates")


def _check_noise(name: str, value: float) -> None:
    """Refuse the noise setting ``name`` at ``value`` unless it is finite, >= 0 and at most MAX_NOISE."""
    if not (value >= 0 and math.isfinite(value)):
        raise SettingsError(
            "{" + name + "} must be a finite number >= 0 (in units of half the action range), got {got}", got=value
        )
    if value > MAX_NOISE:
        raise SettingsError(
            "{" + name + "} must be at most {most:,g} (in units of half the action range: 500 times the width of "
            "the action box), got {got:g}",
            most=MAX_NOISE,
            got=value,
        )


class DeterministicActorCritic(Algorithm):
    """What DDPG and TD3 share: the actor mu and its target, the K critics and their targets, the
    critic target y, the deterministic policy gradient step and the Polyak step. A subclass says
    how many critics it learns (``members``), which action the target takes at s' (``next_actions``)
    and in which order an update runs (``update``)."""

    members: ClassVar[int]
    Settings = DeterministicSettings
    logged = ("q_loss", "actor_loss")

    def __init__(
        self,
        settings: DeterministicSettings,
        obs_dim: int,
        act_dim: int,
        rng: np.random.Generator,
        dtype=np.float32,
        *,
        hidden: tuple[int, ...],
        lr: float,
        gamma: float,
        tau: float,
    ):
        from .actors import DeterministicActor

        self.check_settings(settings)
        self.options = settings
        self.gamma, self.tau = gamma, tau  # the shared sizes the update reads (hidden and lr built the networks)
        self.obs_dim, self.act_dim, self.dtype = int(obs_dim), int(act_dim), dtype
        self.actor = DeterministicActor(
            int(obs_dim), int(act_dim), tuple(int(h) for h in hidden), dtype, noise=settings.exploration_noise
        )
        self.actor_params = self.actor.init(rng)  # the actor draws first, then the critics (as ACED)
        self.actor_target = {k: v.copy() for k, v in self.actor_params.items()}  # the target starts equal
        self.critics = Critics(obs_dim, act_dim, hidden, rng, lr, members=self.members, dtype=dtype)
        self.actor_opt = nn.Adam(self.actor_params, lr=lr)

    @classmethod
    def check_values(cls, settings: DeterministicSettings) -> None:
        _check_noise("exploration_noise", settings.exploration_noise)

    @classmethod
    def update_nbytes(
        cls, settings: DeterministicSettings, obs_dim: int, act_dim: int, batch_size: int, hidden: tuple[int, ...]
    ) -> int:
        """The actor and its target, the K = ``members`` critics and their targets, one actor forward at
        s and at s', the critics at the batch, at s' and (Q_1) at mu(s)."""
        m, n, h, b, k = obs_dim, act_dim, hidden, batch_size, cls.members
        actor, critics = mlp_params((m, *h, n)), k * mlp_params((m + n, *h, 1))
        params = 5 * (actor + critics)  # weights, gradients, Adam's m and v, targets
        rows = 2 * b * (m + sum(h) + n) + 3 * b * k * (m + n + sum(h) + 1)
        return 4 * (params + rows)

    @abstractmethod
    def next_actions(self, next_obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The action at s' that the critic target scores, (B, n)."""

    # -- the parts of an update -----------------------------------------------

    def critic_target(self, batch: Batch, rng: np.random.Generator) -> np.ndarray:
        """y = r + gamma (1 - terminated) min_k Qtarget_k(s', a'), (B,), with a' of ``next_actions``
        (with one critic, the min is Qtarget_1 itself). Only ``terminated`` stops the bootstrap: at a
        time-limit truncation s' is the true last observation, as in the authors' code."""
        q_next, _ = self.critics.q(batch.next_obs, self.next_actions(batch.next_obs, rng), target=True)
        return (batch.rewards + self.gamma * (1.0 - batch.terminated) * q_next.min(axis=0)).astype(self.dtype)

    def critic_step(self, batch: Batch, rng: np.random.Generator) -> tuple[float, np.ndarray]:
        """One Adam step of every critic towards y; the loss and Q (K, B) before the step.

        The loss is sum_k mean_b 1/2 (Q_k - y)^2, half the authors' MSE: Adam's step does not
        depend on the scale of the loss (but for its epsilon), so the runs are the same."""
        return self.critics.step(batch.obs, batch.actions, self.critic_target(batch, rng))

    def actor_step(self, obs: np.ndarray) -> float:
        """One Adam step of the actor on J = -mean_b Q_1(s, mu(s)), the deterministic policy gradient
        (Silver et al., 2014): dJ/d(phi) = -mean_b dQ_1/da at a = mu(s) times d mu(s)/d(phi)."""
        a, cache = self.actor.forward(self.actor_params, obs)
        q, q_cache = self.critics.first_at(obs, a)
        d_q = np.full((a.shape[0], 1), -1.0 / a.shape[0], dtype=self.dtype)
        d_actions = self.critics.first_action_grad(q_cache, d_q)
        self.actor_opt.step(self.actor_params, self.actor.backward(self.actor_params, cache, d_actions))
        return -float(q.mean())

    def polyak_update(self) -> None:
        """Every target follows its network: targets <- tau * online + (1 - tau) * targets."""
        self.critics.polyak_update(self.tau)
        nn.polyak_update(self.actor_target, self.actor_params, self.tau)

    @staticmethod
    def critic_metrics(q_loss: float, q: np.ndarray) -> dict[str, float]:
        return {"q_loss": q_loss, "q_mean": float(q.mean())}

    # -- state as plain arrays ------------------------------------------------

    def networks(self) -> dict[str, dict[str, np.ndarray]]:
        return {"actor": self.actor_params, "actor_target": self.actor_target, **self.critics.networks()}

    def optimizers(self) -> dict[str, nn.Adam]:
        return {"actor_opt": self.actor_opt, **self.critics.optimizers()}


class DDPG(DeterministicActorCritic):
    """DDPG as re-tuned by Fujimoto et al. (2018): one critic; the critic, the actor and both
    targets take a step at every update."""

    name = "ddpg"
    members = 1

    def update(self, batch: Batch, rng: np.random.Generator, diagnostics: bool = False) -> dict[str, float]:
        """1. the critic towards r + gamma Qtarget(s', mu_target(s')); 2. the actor along dQ/da;
        3. the targets."""
        q_loss, q = self.critic_step(batch, rng)
        actor_loss = self.actor_step(batch.obs)
        self.polyak_update()
        return {**self.critic_metrics(q_loss, q), "actor_loss": actor_loss}

    def next_actions(self, next_obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """mu_target(s'): no smoothing, no draw from rng."""
        return self.actor.mode(self.actor_target, next_obs)


class TD3(DeterministicActorCritic):
    """TD3 (Fujimoto et al., 2018, Algorithm 1): twin critics, target policy smoothing, delayed
    actor and target updates."""

    name = "td3"
    members = 2
    Settings = TD3Settings

    def __init__(
        self, settings: TD3Settings, obs_dim: int, act_dim: int, rng: np.random.Generator, dtype=np.float32, **sizes
    ):
        super().__init__(settings, obs_dim, act_dim, rng, dtype, **sizes)  # sizes: hidden, lr, gamma, tau
        self.updates = np.zeros(1, dtype=np.int64)  # critic updates so far: the delay counts them

    @classmethod
    def check_values(cls, settings: TD3Settings) -> None:
        super().check_values(settings)
        _check_noise("target_policy_noise", settings.target_policy_noise)
        _check_noise("target_noise_clip", settings.target_noise_clip)
        if settings.policy_delay < 1:
            raise SettingsError(
                "{policy_delay} must be at least 1 (1: the actor moves at every update), got {got}",
                got=settings.policy_delay,
            )
        if settings.policy_delay > MAX_COUNT:  # the updates counter it divides is an int64
            raise SettingsError(
                "{policy_delay} must be at most {most:,} (the most updates a run counts), got {got:,}",
                most=MAX_COUNT,
                got=settings.policy_delay,
            )

    @classmethod
    def inert_settings(cls, settings: TD3Settings) -> dict[str, Sentence]:
        """``target_noise_clip`` without a smoothing noise to clip."""
        inert = {}
        if settings.target_policy_noise == 0:
            inert["target_noise_clip"] = Sentence(
                "{target_noise_clip} clips the target policy noise; it means nothing with {target_policy_noise} 0"
            )
        return inert

    def update(self, batch: Batch, rng: np.random.Generator, diagnostics: bool = False) -> dict[str, float]:
        """1. both critics towards the clipped double-Q target of the smoothed target action; every
        ``policy_delay``-th update only: 2. the actor along dQ_1/da, 3. the targets. The actor loss is
        among the metrics of those updates only."""
        self.updates += 1
        q_loss, q = self.critic_step(batch, rng)
        metrics = self.critic_metrics(q_loss, q)
        if self.updates[0] % self.options.policy_delay == 0:
            metrics["actor_loss"] = self.actor_step(batch.obs)
            self.polyak_update()
        return metrics

    def next_actions(self, next_obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Target policy smoothing: clip(mu_target(s') + clip(target_policy_noise * eps, -c, c), -1, 1)
        with c = target_noise_clip, eps ~ N(0, I) drawn from rng."""
        from .actors import standard_normal

        mu = self.actor.mode(self.actor_target, next_obs)
        noise = self.options.target_policy_noise * standard_normal(rng, mu.shape, self.dtype)
        clip = self.options.target_noise_clip
        return np.clip(mu + np.clip(noise, -clip, clip), -1.0, 1.0)

    def scalars(self) -> dict[str, np.ndarray]:
        return {"updates": self.updates}
