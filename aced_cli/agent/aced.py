"""ACED, the actor-critic of the paper's Algorithm 1, and SAC, which is ACED with the entropy regularizer.

An ``ACED`` holds the actor, the twin critics with their targets (``critics.Critics``, K = 2),
log alpha, an Adam for each, and the regularizer F (``regularizers.py``: GED by default, SAC's
entropy with ``reg="entropy"``). ``update(batch, rng)`` is one gradient step of everything, in
Algorithm 1's order; F's kind is the regularizer object's business, never tested here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import ged, nn
from .base import Algorithm, SettingsError, mlp_params
from .buffer import Batch
from .critics import Critics
from .regularizers import REGULARIZERS, TARGETS_OF, Estimate, make_regularizer, regularizer_class
from .settings import Sentence, read_alpha, read_name, setting

# agent/actors.py is imported where it is used, not here: the command reads ACEDSettings (TrainConfig's
# fields) at its start, ``aced --help`` included, without loading the policies

MAX_TARGET_STD = 10.0  # of the target law tanh(std Z): ged.target_value's quadrature overflows from about 25
# what the critics' target adds for s': alpha F(s') (plain, the paper's eq. 8) or alpha (F(s') - T) (centred)
BONUSES = ("plain", "centred")


@dataclass(frozen=True)
class ACEDSettings:
    """ACED's own settings (SAC's too: ``reg="entropy"``); the defaults are the paper's (docs/reproduction.md).

    Each field is the one declaration of its setting (``settings.setting``): default, help,
    ``aced train`` flag and the reader of its text. ``training.config.TrainConfig`` takes them as its own.
    """

    policy: str = setting(
        "dm",
        "policy architecture: dm (Dirac mixture), sg (squashed Gaussian), nf (normalizing flow), "
        "nn (noisy net), gm (generator)",
    )
    reg: str = setting(
        "ged",
        "regularizer: ged, internal (pair term only), gmd (Gini mean difference), entropy (SAC; needs sg or nf), none",
    )
    phi: str = setting("power-0.25", "GED kernel phi: power-K (0<K<1), log, log1p-K, frac-K, exp-K (K>0)")
    joint: bool = setting(
        False,
        "the joint form -d_phi^2 of the regularizer (Table 2, row 1) instead of the "
        "per-dimension one (row 2, the paper's choice)",
    )
    joint_samples: int = setting(16, "with --joint: uniform draws per state of its Monte Carlo uniform term")
    atoms: int = setting(32, "atoms per action dimension of the dm policy")
    noise_dim: int = setting(0, "noise dimension of the gm policy (0: the action dimension)")
    n_samples: int = setting(
        2,
        "actions sampled per state for the regularizer and the Q averages (N >= 2)",
        flag="--n",  # the sample count N of the paper
    )
    n_q: int = setting(
        0,
        "of the N samples, how many the critics score in the actor objective and the target "
        "(0: all N, the paper's choice); fewer is also unbiased and cheaper, the regularizer always uses all N",
    )
    alpha: str = setting(
        "auto", "regularization weight: 'auto' (tuned towards the target) or a number >= 0", read=read_alpha
    )
    target_std: float = setting(0.09, "automatic alpha: target F is that of tanh(std * Z), Z ~ N(0, I)")
    target_of: str = setting(
        "regularizer",
        "automatic alpha holds at the target law's value: the regularizer F (the paper's), or its "
        "pair term alone (spread: how far apart the samples are, wherever they sit)",
        read=read_name,
    )
    init: str = setting(
        "torch",
        "aced: initialisation of the actor and critics: torch (PyTorch's nn.Linear default, uniform in "
        "+-1/sqrt(fan_in)) or fanin (the authors' code: He-uniform weights, gain sqrt(2) before a ReLU)",
        read=read_name,
    )
    bonus: str = setting(
        "plain",
        "aced: what the critics' target adds for s': plain, alpha F(s') (the paper's eq. 8), or centred, "
        "alpha (F(s') - T) with T the automatic alpha's target (about 0 a step once alpha is tuned)",
        read=read_name,
    )

    @property
    def q_samples(self) -> int:
        """How many of the N samples per state the critics score."""
        return self.n_q or self.n_samples

    @property
    def actor_options(self) -> dict:
        """The architecture's own settings, for ``actors.make_actor``."""
        return {"dm": {"atoms": self.atoms}, "gm": {"noise_dim": self.noise_dim}}.get(self.policy, {})

    @property
    def fixed_alpha(self) -> float | None:
        """The fixed alpha, or None when it is tuned automatically."""
        return None if self.alpha == "auto" else float(self.alpha)


class ACED(Algorithm):
    """ACED (and SAC) from its ``ACEDSettings``."""

    name = "aced"
    Settings = ACEDSettings
    logged = ("alpha", "regularizer", "q_loss", "actor_loss")
    diagnostics = ("action_grad_ratio", "param_grad_ratio", "action_std")
    shown = ("alpha", "regularizer")

    def __init__(
        self,
        settings: ACEDSettings,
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
        self.check_settings(settings)  # one sentence (a SettingsError, a ValueError) for settings that cannot work
        from .actors import make_actor

        self.options = settings
        self.gamma, self.tau = gamma, tau  # the shared sizes the update reads (hidden and lr built the networks)
        self.obs_dim, self.act_dim, self.dtype = int(obs_dim), int(act_dim), dtype
        self.actor = make_actor(
            settings.policy, obs_dim, act_dim, hidden, dtype, weight_init=settings.init, **settings.actor_options
        )
        self.actor_params = self.actor.init(rng)  # the actor draws first, then the critics
        self.critics = Critics(obs_dim, act_dim, hidden, rng, lr, members=2, dtype=dtype, init=settings.init)
        self.log_alpha = {"log_alpha": np.zeros(1)}  # alpha = exp(log_alpha) starts at 1
        self.actor_opt = nn.Adam(self.actor_params, lr=lr)
        self.alpha_opt = nn.Adam(self.log_alpha, lr=lr)
        self.regularizer = make_regularizer(settings, self.actor, dtype)
        tuned = self.regularizer.weighted and settings.fixed_alpha is None
        # T of the automatic alpha (None: alpha is not tuned)
        self.alpha_target = self.regularizer.target_value(self.act_dim, settings.target_std) if tuned else None

    @classmethod
    def check_values(cls, settings: ACEDSettings) -> None:
        """Refuse a policy, regularizer, kernel or target name it does not know, and a count, a
        target or a weight out of range, one sentence each."""
        from .actors import POLICIES

        s = settings
        if s.policy not in POLICIES:
            raise SettingsError(
                "unknown policy '{got}': choose one of {known}", got=s.policy, known=", ".join(POLICIES)
            )
        regularizer_class(s.reg)
        if s.atoms < 1:
            raise SettingsError("{atoms} must be at least 1, got {got}", got=s.atoms)
        if s.noise_dim < 0:
            raise SettingsError("{noise_dim} must be >= 0 (0: the action dimension), got {got}", got=s.noise_dim)
        if s.joint_samples < 1:
            raise SettingsError("{joint_samples} must be at least 1, got {got}", got=s.joint_samples)
        try:
            ged.get_phi(s.phi)
        except ValueError as exc:
            raise SettingsError("{why}", why=str(exc)) from None  # ged's sentence names the kernel phi
        if s.n_samples < 1:
            raise SettingsError("{n_samples} must be at least 1, got {got}", got=s.n_samples)
        if s.n_q < 0:
            raise SettingsError("{n_q} must be between 1 and {n_samples}, or 0 for all N; got {got}", got=s.n_q)
        if s.target_of not in TARGETS_OF:
            raise SettingsError(
                "{target_of} must be one of {known}, got '{got}'", known=", ".join(TARGETS_OF), got=s.target_of
            )
        if not 0 < s.target_std <= MAX_TARGET_STD:
            raise SettingsError(
                "{target_std} must be in (0, {most:g}] (tanh({most:g} Z) sits at the bounds already, and the "
                "target's quadrature overflows beyond), got {got}",
                most=MAX_TARGET_STD,
                got=s.target_std,
            )
        if s.init not in nn.INIT_SCHEMES:
            raise SettingsError(
                "{init} must be one of {known}, got '{got}'", known=", ".join(nn.INIT_SCHEMES), got=s.init
            )
        if s.bonus not in BONUSES:
            raise SettingsError("{bonus} must be one of {known}, got '{got}'", known=", ".join(BONUSES), got=s.bonus)
        if s.alpha != "auto":
            try:
                value = float(s.alpha)
            except ValueError:
                raise SettingsError("{alpha} must be 'auto' or a number >= 0, got '{got}'", got=s.alpha) from None
            if not (value >= 0 and math.isfinite(value)):
                raise SettingsError("{alpha} must be 'auto' or a number >= 0, got {got}", got=s.alpha)

    @classmethod
    def check_settings(cls, settings: ACEDSettings) -> None:
        """Refuse the settings of the policy, the samples, the regularizer and its weight that cannot
        make an update together, one sentence each."""
        from .actors import DENSITY_POLICIES

        cls.check_values(settings)
        s = settings
        reg = regularizer_class(s.reg)
        if reg.needs_density and s.policy not in DENSITY_POLICIES:
            raise SettingsError(
                "the {title} needs a density: use it with {policy} {known}",
                title=reg.title,
                known=" or ".join(DENSITY_POLICIES),
            )
        if s.joint and not reg.has_joint_form:
            joint = [name for name, other in REGULARIZERS.items() if other.has_joint_form]
            raise SettingsError(
                "{joint} is a form of the {forms} regularizers, not of '{got}'",
                forms=f"{', '.join(joint[:-1])} and {joint[-1]}",
                got=s.reg,
            )
        if s.n_samples < 2 and reg.needs_pairs:
            raise SettingsError(
                "{n_samples} must be at least 2 (the regularizer needs a pair of samples per state), got {got}",
                got=s.n_samples,
            )
        if s.n_q > s.n_samples:
            raise SettingsError(
                "{n_q} must be between 1 and {n_samples} ({n}), or 0 for all N; got {got}", n=s.n_samples, got=s.n_q
            )
        if s.target_of == "spread" and (not reg.has_pair_term or s.alpha != "auto"):
            raise SettingsError(
                "{target_of} spread tunes alpha on the pair term of the GED regularizer: it needs "
                "{reg} ged (or internal) and {alpha} auto"
            )
        if s.bonus == "centred" and reg.weighted and (s.alpha != "auto" or s.target_of != "regularizer"):
            raise SettingsError(
                "{bonus} centred subtracts from F the target T that the automatic alpha holds F at: it needs "
                "{alpha} auto and {target_of} regularizer"
            )

    @classmethod
    def inert_settings(cls, settings: ACEDSettings) -> dict[str, Sentence]:
        """``atoms`` of a policy other than dm, ``phi`` of a regularizer without a kernel, ...,
        each with the sentence that says why."""
        s = settings
        inert = {}
        if s.policy != "dm":
            inert["atoms"] = Sentence(
                "{atoms} sets the atoms of the dm policy; it means nothing with {policy} {got}", got=s.policy
            )
        if s.policy != "gm":
            inert["noise_dim"] = Sentence(
                "{noise_dim} sets the noise of the gm policy; it means nothing with {policy} {got}", got=s.policy
            )
        reg = REGULARIZERS.get(s.reg)
        if reg is not None and not reg.has_kernel:
            kernels = " and ".join(name for name, other in REGULARIZERS.items() if other.has_kernel)
            inert["phi"] = Sentence(
                "{phi} is the kernel of {reg} {kernels}; it means nothing with {reg} {got}", kernels=kernels, got=s.reg
            )
        if not (s.joint and s.reg == "ged"):
            inert["joint_samples"] = Sentence(
                "{joint_samples} sets the uniform draws of {joint} with {reg} ged; it needs both"
            )
        if s.n_q == s.n_samples:
            inert["n_q"] = Sentence(
                "{n_q} {got} equals {n_samples}: the critics score all N samples, as without it", got=s.n_q
            )
        weighted = reg is None or reg.weighted
        if not weighted:
            inert["alpha"] = Sentence("{alpha} weighs the regularizer; it means nothing with {reg} {got}", got=s.reg)
            inert["bonus"] = Sentence(
                "{bonus} shapes the regularizer's term of the target; it means nothing with {reg} {got}", got=s.reg
            )
        tuned = weighted and s.alpha == "auto"
        if not tuned or s.reg == "entropy":
            why = "{reg} entropy tunes alpha towards -dim(A)" if tuned else "alpha is not tuned"
            inert["target_std"] = Sentence(
                "{target_std} sets the automatic alpha's target law; it means nothing here (" + why + ")"
            )
        if not tuned or s.reg != "ged":
            why = "{reg} {got} has no pair term of its own" if tuned else "alpha is not tuned"
            inert["target_of"] = Sentence(
                "{target_of} says what the automatic alpha holds; it means nothing here (" + why + ")", got=s.reg
            )
        return inert

    @classmethod
    def update_nbytes(
        cls, settings: ACEDSettings, obs_dim: int, act_dim: int, batch_size: int, hidden: tuple[int, ...]
    ) -> int:
        """The actor's and both critics' layers for every row the update feeds them, and the
        regularizer's (N, N, B, n) pairs."""
        s = settings
        m, n, h, b, k = obs_dim, act_dim, hidden, batch_size, s.n_samples
        out = {"dm": n * s.atoms, "sg": 2 * n, "nf": 2 * n}.get(s.policy, n)
        z = (s.noise_dim or n) if s.policy == "gm" else 0
        actor = mlp_params((m + z, *h, out)) * (2 if s.policy == "nn" else 1)  # nn: a mean and a sigma
        critics = 2 * mlp_params((m + n, *h, 1))
        params = 4 * actor + 5 * critics  # weights, gradients, Adam's m and v; the critics' targets too
        # one actor forward at s and s' (one row per sample for nn and gm), the critics at B pairs for
        # their loss and at q_samples actions per state at s (actor step) and at s' (target)
        per_sample = s.policy in ("nn", "gm")
        actor_rows = 2 * b * (k if per_sample else 1)
        actor_width = (m + z + sum(h) + out) * (3 if s.policy == "nn" else 1)  # nn: its noise too
        critic_rows = b * (1 + 2 * s.q_samples)
        critic_width = 2 * (m + n + sum(h) + 1)
        # the regularizer's differences, kernel values and derivatives live together
        pairs = 4 * (k * k * b * n + (k * s.joint_samples * b * n if s.joint else 0))
        return 4 * (params + actor_rows * actor_width + critic_rows * critic_width + pairs)

    @property
    def alpha(self) -> float:
        """This update's weight of F: 0 without a regularizer, the fixed one, or exp(log_alpha)."""
        if not self.regularizer.weighted:
            return 0.0
        if self.options.fixed_alpha is not None:
            return self.options.fixed_alpha
        return float(np.exp(self.log_alpha["log_alpha"][0]))

    @property
    def qf_params(self) -> dict[str, np.ndarray]:
        """Both critics' parameters (members 0 and 1 of one stacked MLP)."""
        return self.critics.params

    @property
    def qf_target_params(self) -> dict[str, np.ndarray]:
        return self.critics.target_params

    # -- the update -----------------------------------------------------------

    def update(self, batch: Batch, rng: np.random.Generator, diagnostics: bool = False) -> dict[str, float]:
        """One update from a minibatch, in Algorithm 1's order (lines 9-12): critics, actor,
        alpha, Polyak; returns its metrics (with ``diagnostics``, also the gradient ratios of
        ``actor_loss_and_grads`` and the policy's ``action_std``).

        Where it departs from Algorithm 1, and why:
        - the actor's N samples at s and the target's at s' come from one actor forward drawn
          first, and the actor step reuses the samples at s: the actor has not moved in
          between, so they have the law Algorithm 1 samples from, for one forward instead of two;
        - every step uses this update's alpha, the one from before alpha's own step (the
          critics' and the actor's alpha are the same in Algorithm 1, which leaves open
          whether the alpha step sees the new actor; it uses the F^(s) of the samples above).
        """
        alpha = self.alpha
        # 0. N reparameterized actions per state at s and at s', and F^(s) with its gradients
        (a_pi, pi_cache), next_sample = self.actor.sample_blocks(
            self.actor_params, (batch.obs, batch.next_obs), self.options.n_samples, rng
        )
        f_s = self.regularizer.estimate(a_pi, pi_cache, rng)
        q_loss, q = self.critic_step(batch, alpha, rng, next_sample)
        actor_loss, extra = self.actor_step(batch.obs, a_pi, pi_cache, f_s, alpha, diagnostics)
        if diagnostics:
            extra["action_std"] = self.action_std(batch.obs)
        alpha_loss = self.alpha_step(self.regularizer.held_value(a_pi, f_s.value))
        self.critics.polyak_update(self.tau)  # 4. the targets follow the critics
        return {
            "q_loss": q_loss,
            "actor_loss": actor_loss,
            "alpha": alpha,
            "alpha_loss": alpha_loss,
            "regularizer": float(np.mean(f_s.value)),
            "q_mean": float(q.mean()),
            **extra,
        }

    def critic_step(
        self, batch: Batch, alpha: float, rng: np.random.Generator, next_sample
    ) -> tuple[float, np.ndarray]:
        """1. One Adam step of both critics on the regularized Bellman residual (paper eq. 8)."""
        y = self.critic_target(batch, alpha, rng, next_sample)
        return self.critics.step(batch.obs, batch.actions, y)

    def actor_step(self, obs, a_pi, pi_cache, f_s: Estimate, alpha: float, diagnostics: bool) -> tuple[float, dict]:
        """2. One Adam step of the actor on the paper's eq. (9), through the critics just updated."""
        extra: dict = {}
        actor_loss, actor_grads = self.actor_loss_and_grads(
            obs, a_pi, pi_cache, f_s, alpha, extra if diagnostics else None
        )
        self.actor_opt.step(self.actor_params, actor_grads)
        return actor_loss, extra

    def alpha_step(self, held: np.ndarray) -> float:
        """3. One Adam step of log alpha on log_alpha * mean(held - T), pushing the mean of the held
        value (the regularizer's ``held_value``: F^(s) by default) towards the target T (nothing to
        do for a fixed alpha or no regularizer); returns that loss."""
        if self.alpha_target is None:
            return 0.0
        gap = float(np.mean(held) - self.alpha_target)
        alpha_loss = float(self.log_alpha["log_alpha"][0]) * gap
        self.alpha_opt.step(self.log_alpha, {"log_alpha": np.array([gap])})
        return alpha_loss

    def critic_target(
        self, batch: Batch, alpha: float, rng: np.random.Generator, next_sample: tuple | None = None
    ) -> np.ndarray:
        """y = r + gamma (1 - terminated) (mean_i Qtarget_min(s', a'^i) + alpha F^(s')), (B,).

        The a'^i are N fresh actor samples at s' (drawn from rng here unless ``next_sample``
        gives them: the (actions, cache) of ``actor.sample``); the mean runs over the first
        n_q of them (all N by default), F^ over all N. Only ``terminated`` stops the
        bootstrap: at a time-limit truncation s' is the true last observation.
        With ``bonus="centred"`` the bonus is alpha (F^(s') - T): F <= 0, so the paper's bonus is
        a cost on every step, which on a task that ends when the body falls is a cost of staying
        alive; T is what automatic alpha holds the mean of F at, so the centred bonus is about 0 a
        step on average. The actor's gradient and alpha's loss do not change (T is a constant).
        """
        if next_sample is None:
            next_sample = self.actor.sample(self.actor_params, batch.next_obs, self.options.n_samples, rng)
        a_next, next_cache = next_sample
        f_next = self.regularizer.estimate(a_next, next_cache, rng, need_grad=False).value if alpha else 0.0
        if self.options.bonus == "centred" and alpha:
            f_next = f_next - self.alpha_target
        q_next, _ = self.critics.min_at_samples(batch.next_obs, a_next[: self.options.q_samples], target=True)
        v_next = q_next.mean(axis=0) + alpha * f_next
        return (batch.rewards + self.gamma * (1.0 - batch.terminated) * v_next).astype(self.dtype)

    def critic_loss_and_grads(self, batch: Batch, y: np.ndarray) -> tuple[float, dict, np.ndarray]:
        """J_Q = sum over qf1, qf2 of mean_b 1/2 (Q_k(s, a) - y)^2; its gradient; Q (2, B)."""
        return self.critics.loss_and_grads(batch.obs, batch.actions, y)

    def actor_loss_and_grads(
        self, obs, a_pi, pi_cache, f_s: Estimate, alpha: float, diagnostics: dict | None = None
    ) -> tuple[float, dict]:
        """J_pi = -mean_b [mean_i min(Q1, Q2)(s, a^i) + alpha F^(s)] and its gradient w.r.t. the actor.

        The Q mean runs over the first n_q samples (all N by default), F^ over all N.
        The gradient reaches the actions through the input gradient of the critic that
        attains the minimum (the other one's output gradient is zero, so it is skipped)
        and through the regularizer (on the actions, or on log pi for the entropy), then the
        actor's parameters by reparameterization.
        A ``diagnostics`` dict receives ``action_grad_ratio``: over the critic-scored samples,
        the median of |regularizer part| / |critic part| of J_pi's gradient w.r.t. each action
        (which of the two decides where a sample moves; SAC's entropy acts through log pi instead);
        and ``param_grad_ratio``: |regularizer part| / |critic part| of J_pi's gradient w.r.t. the
        actor's parameters (all of them as one vector), which SAC's entropy has too.
        """
        n_samples, batch, act_dim = a_pi.shape
        n_q = self.options.q_samples
        q_pi, selected = self.critics.min_at_samples(obs, a_pi[:n_q])
        d_qmin = np.full((n_q * batch, 1), -1.0 / (batch * n_q), dtype=self.dtype)
        d_actions = np.zeros(a_pi.shape, dtype=self.dtype)
        d_actions[:n_q] = self.critics.action_grad(selected, d_qmin).reshape(n_q, batch, act_dim)
        critic_part = d_actions.copy() if diagnostics is not None else None
        if f_s.d_actions is not None and alpha:
            d_reg = (alpha / batch) * f_s.d_actions
            if diagnostics is not None:
                critic_norm = np.linalg.norm(d_actions[:n_q], axis=-1)
                reg_norm = np.linalg.norm(d_reg[:n_q], axis=-1)
                diagnostics["action_grad_ratio"] = float(np.median(reg_norm / np.maximum(critic_norm, 1e-30)))
            d_actions -= d_reg
        d_logp = None if f_s.d_log_prob is None else -(alpha / batch) * f_s.d_log_prob
        grads = self._actor_backward(pi_cache, d_actions, d_logp)
        if diagnostics is not None:
            # the backward is linear in its output gradients: each part on its own
            critic_grads = self._actor_backward(pi_cache, critic_part, None)
            reg_grads = self._actor_backward(pi_cache, d_actions - critic_part, d_logp)
            diagnostics["param_grad_ratio"] = _norm(reg_grads) / max(_norm(critic_grads), 1e-30)
        loss = -float(np.mean(q_pi.mean(axis=0) + alpha * f_s.value))
        return loss, grads

    def _actor_backward(self, pi_cache, d_actions, d_logp):
        if d_logp is None:  # only the density policies take a gradient w.r.t. log pi
            return self.actor.backward(self.actor_params, pi_cache, d_actions)
        return self.actor.backward(self.actor_params, pi_cache, d_actions, d_logp)

    # -- what the loop logs ---------------------------------------------------

    def progress(self, metrics: dict[str, float]) -> dict[str, float | None]:
        """The declared columns; ``alpha`` is the one the next update uses (after this update's alpha
        step), where the metrics hold the one this update used."""
        return {**super().progress(metrics), "alpha": self.alpha if metrics else None}

    def facts(self) -> dict[str, float | None]:
        return {"alpha_target": self.alpha_target}

    # -- a diagnostic ---------------------------------------------------------

    def action_std(self, obs: np.ndarray, samples: int = 16) -> float:
        """How spread the policy is: over states (B, m) and action dimensions, the median std of
        ``samples`` actions per state, drawn in one ``actor.sample``. A diagnostic: its draws come
        from a Generator of its own, so the run's stream is left as it was."""
        a = self.actor.sample(self.actor_params, obs, samples, np.random.default_rng(0))[0]
        return float(np.median(a.std(axis=0, ddof=1)))

    # -- state as plain arrays ------------------------------------------------

    def networks(self) -> dict[str, dict[str, np.ndarray]]:
        return {"actor": self.actor_params, **self.critics.networks()}

    def optimizers(self) -> dict[str, nn.Adam]:
        return {"actor_opt": self.actor_opt, **self.critics.optimizers(), "alpha_opt": self.alpha_opt}

    def scalars(self) -> dict[str, np.ndarray]:
        return {"log_alpha": self.log_alpha["log_alpha"]}


def _norm(grads: dict[str, np.ndarray]) -> float:
    """The Euclidean norm of a gradient dict taken as one vector."""
    return math.sqrt(sum(float(np.sum(np.square(g, dtype=np.float64))) for g in grads.values()))
