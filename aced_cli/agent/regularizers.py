"""The regularizers F of the actor objective (paper eq. 9), a family of objects with a registry as
``ged.py``'s phi are: ``ged`` (the paper's), ``internal``, ``gmd``, ``entropy`` (SAC's) and ``none``.

Each estimates F^(s) from the N actions sampled per state and gives its gradient along the path it
acts on: the sample-based ones through the actions themselves (paper Sec. 3), SAC's entropy through
log pi of a density policy. Each also gives the target T at which automatic alpha holds it, and
which value it holds there (``held_value``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from .. import ged
from .base import SettingsError

# what automatic alpha holds at the target law's value: F itself (the paper's), or its pair term alone
TARGETS_OF = ("regularizer", "spread")


class Estimate(NamedTuple):
    """F^(s) from N samples per state and its gradients; a gradient is None where F^ does not act
    through that input (or where no gradient was asked for, as in the critic target)."""

    value: np.ndarray  # F^(s), (B,)
    d_actions: np.ndarray | None  # dF^/da^i, (N, B, n): the sample-based regularizers
    d_log_prob: np.ndarray | None  # dF^/d log pi(a^i|s), (N, B): SAC's entropy


class Regularizer(ABC):
    """One regularizer F, built from ACED's settings (``aced.ACEDSettings``) by ``make_regularizer``."""

    name: ClassVar[str]  # its --reg
    title: ClassVar[str]  # how a sentence names it
    weighted: ClassVar[bool] = True  # alpha weighs it (none: alpha is 0 and never tuned)
    needs_density: ClassVar[bool] = False  # acts through log pi: only a policy with a density has one
    needs_pairs: ClassVar[bool] = False  # its estimator needs N >= 2 samples per state
    has_kernel: ClassVar[bool] = False  # a GED kernel phi (--phi)
    has_joint_form: ClassVar[bool] = False  # a joint form (--joint, Table 2, row 1) beside the per-dimension one
    has_pair_term: ClassVar[bool] = False  # automatic alpha may hold its pair term (--target-of spread)

    def __init__(self, dtype=np.float32):
        self.dtype = dtype  # the precision of the estimate: the networks' one

    @classmethod
    def from_settings(cls, settings, actor, dtype=np.float32) -> Regularizer:
        """This regularizer with ACED's settings (its ``phi``, ``joint``, ...); ``actor`` is the policy it
        regularizes."""
        return cls(dtype=dtype)

    @abstractmethod
    def estimate(
        self, actions: np.ndarray, cache, rng: np.random.Generator | None = None, need_grad: bool = True
    ) -> Estimate:
        """F^(s) of actions (N, B, n) that the actor sampled (with ``cache``, its sample cache) and its
        gradients; ``rng`` gives the draws of a Monte Carlo term (the joint GED's)."""

    @abstractmethod
    def target_value(self, act_dim: int, std: float) -> float:
        """T of the automatic alpha, for actions of ``act_dim`` dimensions: for the sample-based
        regularizers, the held value (``held_value``) of the law of tanh(std Z), Z ~ N(0, I_n)
        (the authors' heuristic: ``get_recommended_target`` in ``mbrl/trainers/aceb_trainer.py`` of
        https://github.com/MIRALab-USTC/RL-ACED)."""

    def held_value(self, actions: np.ndarray, value: np.ndarray) -> np.ndarray:
        """What automatic alpha pushes towards T, per state (B,), from the samples (N, B, n) and their
        F^(s) ``value``: F^(s) itself unless the regularizer says otherwise."""
        return value


class _SampleBased(Regularizer):
    """A regularizer of the pairs of samples (paper Sec. 3), per dimension or jointly."""

    needs_pairs = True
    has_joint_form = True

    def __init__(self, per_dim: bool = True, dtype=np.float32):
        super().__init__(dtype)
        self.per_dim = per_dim  # the per-dimension form d~ (Table 2, row 2), else the joint one

    def _target(self, phi, act_dim: int, std: float, reg: str) -> float:
        if self.per_dim:
            return ged.target_value(phi, act_dim, std, reg=reg)
        return ged.joint_target_value(phi, act_dim, std, reg=reg)


class GEDRegularizer(_SampleBased):
    """F = -d~_phi^2(q, u), the generalized energy distance to the uniform law on the action box,
    by the unbiased estimator of paper eq. (4); jointly -d_phi^2, whose uniform term is a Monte
    Carlo over ``n_uniform`` uniform draws per state."""

    name, title = "ged", "GED regularizer"
    has_kernel = True
    has_pair_term = True

    def __init__(self, phi, per_dim: bool = True, n_uniform: int = 16, spread: bool = False, dtype=np.float32):
        super().__init__(per_dim, dtype)
        self.phi = ged.get_phi(phi)
        self.n_uniform = n_uniform
        self.spread = spread  # automatic alpha holds the pair term alone (--target-of spread)

    @classmethod
    def from_settings(cls, settings, actor, dtype=np.float32) -> GEDRegularizer:
        s = settings
        return cls(s.phi, not s.joint, s.joint_samples, s.target_of == "spread", dtype)

    def estimate(self, actions, cache, rng=None, need_grad=True) -> Estimate:
        value, d_actions = ged.regularizer_value_and_grad(
            actions,
            self.phi,
            per_dim=self.per_dim,
            n_uniform=self.n_uniform,
            rng=rng,
            need_grad=need_grad,
            dtype=self.dtype,
        )
        return Estimate(value, d_actions, None)

    def target_value(self, act_dim: int, std: float) -> float:
        return self._target(self.phi, act_dim, std, "internal" if self.spread else "ged")

    def held_value(self, actions, value):
        """F^(s), or with ``spread`` its pair term alone, which measures how spread the samples are
        wherever they sit (F^ of a concentrated law drops as the law moves towards the bounds: its
        uniform term grows)."""
        if not self.spread:
            return value
        return ged.internal_energy_value_and_grad(
            actions, self.phi, per_dim=self.per_dim, need_grad=False, dtype=self.dtype
        )[0]


class InternalEnergy(_SampleBased):
    """The pair term of F alone, E_{a,a'~q} g(a, a') ("internal energy", paper Sec. 5.3): how spread
    the samples are, wherever they sit; its held value is its pair term already."""

    name, title = "internal", "internal energy"
    has_kernel = True
    has_pair_term = True

    def __init__(self, phi, per_dim: bool = True, dtype=np.float32):
        super().__init__(per_dim, dtype)
        self.phi = ged.get_phi(phi)

    @classmethod
    def from_settings(cls, settings, actor, dtype=np.float32) -> InternalEnergy:
        return cls(settings.phi, not settings.joint, dtype)

    def estimate(self, actions, cache, rng=None, need_grad=True) -> Estimate:
        value, d_actions = ged.internal_energy_value_and_grad(
            actions, self.phi, per_dim=self.per_dim, need_grad=need_grad, dtype=self.dtype
        )
        return Estimate(value, d_actions, None)

    def target_value(self, act_dim: int, std: float) -> float:
        return self._target(self.phi, act_dim, std, "internal")


class GiniMeanDifference(_SampleBased):
    """The Gini mean difference E|a - a'| (paper Sec. 3.5): sum_d E|a_d - a'_d|, or E||a - a'|| jointly."""

    name, title = "gmd", "Gini mean difference"
    # ged.target_value takes a kernel, which the value of E|a - a'| does not use: any valid one does
    target_phi: ClassVar[str] = "power-0.5"

    @classmethod
    def from_settings(cls, settings, actor, dtype=np.float32) -> GiniMeanDifference:
        return cls(not settings.joint, dtype)

    def estimate(self, actions, cache, rng=None, need_grad=True) -> Estimate:
        value, d_actions = ged.gmd_value_and_grad(actions, per_dim=self.per_dim, dtype=self.dtype)
        return Estimate(value, d_actions if need_grad else None, None)

    def target_value(self, act_dim: int, std: float) -> float:
        return self._target(self.target_phi, act_dim, std, "gmd")


class Entropy(Regularizer):
    """SAC's entropy H(pi(.|s)) (Haarnoja et al., 2018), estimated by F^ = -(1/N) sum_i log pi(a^i|s);
    it acts through log pi, so it needs a policy with a density (sg, nf)."""

    name, title = "entropy", "entropy regularizer (SAC)"
    needs_density = True

    def __init__(self, actor, dtype=np.float32):
        super().__init__(dtype)
        self.actor = actor  # whose log_prob(cache) gives log pi of its samples

    @classmethod
    def from_settings(cls, settings, actor, dtype=np.float32) -> Entropy:
        return cls(actor, dtype)

    def estimate(self, actions, cache, rng=None, need_grad=True) -> Estimate:
        logp = self.actor.log_prob(cache)
        d_log_prob = np.full(logp.shape, -1.0 / logp.shape[0]) if need_grad else None
        return Estimate(-logp.mean(axis=0), None, d_log_prob)

    def target_value(self, act_dim: int, std: float) -> float:
        """SAC's target entropy -dim(A) (Haarnoja et al., "Soft Actor-Critic Algorithms and
        Applications", 2018); ``std`` is not used."""
        return -float(act_dim)


class NoRegularizer(Regularizer):
    """No regularizer: F = 0, so alpha has nothing to weigh (it is 0 and never tuned)."""

    name, title = "none", "no regularizer"
    weighted = False

    def estimate(self, actions, cache, rng=None, need_grad=True) -> Estimate:
        return Estimate(np.zeros(actions.shape[1]), None, None)

    def target_value(self, act_dim: int, std: float) -> float:
        """0: F is 0 for every law."""
        return 0.0


REGULARIZERS: dict[str, type[Regularizer]] = {
    cls.name: cls for cls in (GEDRegularizer, InternalEnergy, GiniMeanDifference, Entropy, NoRegularizer)
}


def regularizer_class(name: str) -> type[Regularizer]:
    """The regularizer named ``name`` (a --reg)."""
    if name not in REGULARIZERS:
        raise SettingsError(
            "unknown regularizer '{got}': choose one of {known}", got=name, known=", ".join(REGULARIZERS)
        )
    return REGULARIZERS[name]


def make_regularizer(settings, actor, dtype=np.float32) -> Regularizer:
    """The regularizer of ACED's settings (an ``aced.ACEDSettings``: its ``reg``, ``phi``, ``joint``, ...) for
    the policy ``actor``."""
    return regularizer_class(settings.reg).from_settings(settings, actor, dtype)
