"""The policies: the paper's four expressive architectures and SAC's squashed Gaussian (docs/maths.md §3).

Every actor has the same four calls, with parameters passed in and nothing stored:

    params = actor.init(rng)
    actions, cache = actor.sample(params, obs, n_samples, rng)   # obs (B, m) -> (N, B, n) in (-1, 1)
    grads = actor.backward(params, cache, d_actions)             # d(loss)/d(actions) -> d(loss)/d(params)
    actions = actor.mode(params, obs)                            # deterministic, (B, n)

``dm`` Dirac mixture (the default), ``sg`` squashed Gaussian (also the SAC actor:
``log_prob(cache)`` and a ``d_logp`` argument to ``backward``), ``nf`` normalizing flow
(the same two, with radial flows between the Gaussian and the tanh), ``nn`` noisy network,
``gm`` generator. The nf policy's four radial blocks (``NF_BLOCKS``) and the Dirac mixture's 32
atoms are the authors' (``mbrl/policies/normalizing_flow_policy.py`` and ``multi_head_policy.py``
of https://github.com/MIRALab-USTC/RL-ACED).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import nn
from .flows import radial_backward, radial_forward, radial_log_det, radial_params, sigmoid

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SAC's clip of the Gaussian's log std (Haarnoja et al., 2018)
DM_ATOMS = 32  # atoms per action dimension of the Dirac mixture (docs/maths.md §2)
NOISY_SIGMA0 = 0.5  # factorized noisy-net init sigma0 / sqrt(fan_in) (Fortunato et al., 2018, Sec. 3.2)

NF_BLOCKS = 4  # radial flow blocks of the nf policy, on the pre-tanh action (as the authors' NF policy)


def standard_normal(rng: np.random.Generator, shape: tuple, dtype=np.float32) -> np.ndarray:
    """N(0, 1) draws of ``shape`` from ``rng``: the actors' reparameterization noise.

    float32 draws come from the Box-Muller transform on NumPy's SIMD float32 log, sin and
    cos, which is cheaper than NumPy's float32 ziggurat at the sizes of N = 32 (measured in
    docs/performance.md). The radius comes from float64 uniforms, so draws reach 8.5
    standard deviations (float32 uniforms would stop them at 5.8). Other dtypes use
    ``rng.standard_normal``.
    """
    if np.dtype(dtype) != np.float32:
        return rng.standard_normal(shape, dtype=dtype)
    size = math.prod(shape)
    half = (size + 1) // 2
    out = np.empty(2 * half, dtype=np.float32)
    radius, second = out[:half], out[half:]
    np.subtract(1.0, rng.random(half), out=radius, casting="same_kind")  # 1 - u in (0, 1]: log is finite
    np.log(radius, out=radius)
    radius *= -2.0
    np.sqrt(radius, out=radius)  # R = sqrt(-2 log(1 - u))
    theta = rng.random(half, dtype=np.float32)
    theta *= np.float32(2.0 * np.pi)
    np.multiply(radius, np.sin(theta), out=second)  # R sin(theta) and R cos(theta): independent N(0, 1)
    radius *= np.cos(theta, out=theta)
    return out[:size].reshape(shape)


def _squash(pre: np.ndarray) -> np.ndarray:
    return np.tanh(pre)


def _unsquash_grad(a: np.ndarray, d_a: np.ndarray) -> np.ndarray:
    """d/d(pre) from d/d(a) for a = tanh(pre)."""
    return d_a * (1.0 - a * a)


def _repeat_rows(obs: np.ndarray, n_samples: int) -> np.ndarray:
    """(B, m) -> (N * B, m), sample-major, for architectures that need one row per sample."""
    return np.broadcast_to(obs, (n_samples,) + obs.shape).reshape(n_samples * obs.shape[0], obs.shape[1])


@dataclass(frozen=True)
class Actor:
    obs_dim: int
    act_dim: int
    hidden: tuple[int, ...] = (256, 256)
    dtype: type = np.float32
    weight_init: str = "torch"  # the networks' initialisation scheme (``nn.init_mlp``)

    kind = "?"

    def _obs(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=self.dtype)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"observations must have shape (B, {self.obs_dim}), got {obs.shape}")
        return obs

    def act(self, params, obs, rng: np.random.Generator | None = None, deterministic: bool = False) -> np.ndarray:
        """Actions in [-1, 1] for observations (B, m), or one (m,): the mode, or one sample from rng."""
        obs = np.asarray(obs, dtype=self.dtype)
        single = obs.ndim == 1
        batch = self._obs(obs[None] if single else obs)
        if deterministic:
            a = self.mode(params, batch)
        elif rng is None:
            raise ValueError("a stochastic action needs rng (a numpy Generator); or pass deterministic=True")
        else:
            a = self.sample(params, batch, 1, rng)[0][0]
        return a[0] if single else a

    def sample_blocks(self, params, obs_blocks, n_samples, rng) -> list:
        """``sample`` of several blocks of observations (an update's s and s'): a list of
        (actions, cache), with the same draws from rng, in block order, as calling
        ``sample`` on each block in turn."""
        return [self.sample(params, obs, n_samples, rng) for obs in obs_blocks]


@dataclass(frozen=True)
class _OneForwardPerState(Actor):
    """An actor whose network sees each state once; ``_draw`` makes the N samples from its output."""

    def sample(self, params, obs, n_samples, rng):
        out, net_cache = nn.forward(params, self._obs(obs))
        return self._draw(params, out, net_cache, n_samples, rng)

    def sample_blocks(self, params, obs_blocks, n_samples, rng) -> list:
        # one forward of all the blocks: one matmul of all their rows per layer instead of one per block
        blocks = [self._obs(obs) for obs in obs_blocks]
        out, net_cache = nn.forward(params, np.concatenate(blocks))
        samples, start = [], 0
        for block in blocks:
            rows = slice(start, start + block.shape[0])  # each block's rows of the output and cache (views)
            samples.append(self._draw(params, out[rows], [c[rows] for c in net_cache], n_samples, rng))
            start = rows.stop
        return samples


# ---------------------------------------------------------------------------
# DM: Dirac mixture


@dataclass(frozen=True)
class DiracMixtureActor(_OneForwardPerState):
    """K atoms per action dimension; a sample picks one atom per dimension uniformly
    and independently, so the policy is a product of K-atom mixtures. One network
    forward per state serves all N samples."""

    atoms: int = DM_ATOMS
    kind = "dm"

    def init(self, rng):
        return nn.init_mlp(
            rng, (self.obs_dim, *self.hidden, self.act_dim * self.atoms), dtype=self.dtype, scheme=self.weight_init
        )

    def _atoms(self, params, obs):
        out, net_cache = nn.forward(params, self._obs(obs))
        return out.reshape(obs.shape[0], self.act_dim, self.atoms), net_cache

    def _draw(self, params, out, net_cache, n_samples, rng):
        atoms = out.reshape(out.shape[0], self.act_dim, self.atoms)
        batch = atoms.shape[0]
        pick = rng.integers(self.atoms, size=(n_samples, batch, self.act_dim))
        # flat index of the picked atom of (state b, dimension d): (b * n + d) * K + k
        flat_index = (np.arange(batch * self.act_dim).reshape(batch, self.act_dim) * self.atoms) + pick
        a = _squash(atoms.reshape(-1)[flat_index])
        return a, (net_cache, flat_index, a, atoms.size)

    def backward(self, params, cache, d_actions):
        net_cache, flat_index, a, n_atoms = cache
        d_pre = _unsquash_grad(a, d_actions)
        # each picked atom receives the gradients of every sample that picked it
        d_atoms = np.bincount(flat_index.ravel(), weights=d_pre.ravel(), minlength=n_atoms)
        d_out = d_atoms.astype(self.dtype).reshape(flat_index.shape[1], -1)
        return nn.backward(params, net_cache, d_out, input_grad=False)[1]  # no gradient w.r.t. the observations

    def mode(self, params, obs):
        atoms, _ = self._atoms(params, obs)
        return _squash(atoms.mean(axis=-1))

    def atom_actions(self, params, obs):
        """The policy's exact law: the squashed atoms (B, n, K), each of weight 1/K per dimension."""
        return _squash(self._atoms(params, obs)[0])


# ---------------------------------------------------------------------------
# SG: squashed Gaussian


@dataclass(frozen=True)
class SquashedGaussianActor(_OneForwardPerState):
    """a = tanh(mu + std * eps), eps ~ N(0, I); the SAC actor."""

    kind = "sg"

    def init(self, rng):
        return nn.init_mlp(
            rng, (self.obs_dim, *self.hidden, 2 * self.act_dim), dtype=self.dtype, scheme=self.weight_init
        )

    def _heads(self, out):
        mu, raw_log_std = out[:, : self.act_dim], out[:, self.act_dim :]
        log_std = np.clip(raw_log_std, LOG_STD_MIN, LOG_STD_MAX)
        return mu, log_std, raw_log_std

    def _gaussian(self, out, net_cache, n_samples, rng):
        """mu + std * eps (N, B, n) and the cache of the Gaussian part."""
        mu, log_std, raw_log_std = self._heads(out)
        std = np.exp(log_std)
        eps = standard_normal(rng, (n_samples,) + mu.shape, self.dtype)
        pre = mu + std * eps
        return pre, {
            "net": net_cache,
            "eps": eps,
            "pre": pre,
            "log_std": log_std,
            "std": std,
            "in_range": (raw_log_std >= LOG_STD_MIN) & (raw_log_std <= LOG_STD_MAX),
        }

    def _draw(self, params, out, net_cache, n_samples, rng):
        pre, cache = self._gaussian(out, net_cache, n_samples, rng)
        cache["a"] = a = _squash(pre)
        return a, cache

    @staticmethod
    def log_prob(cache) -> np.ndarray:
        """log pi(a|s) of each sample, (N, B), with the tanh Jacobian correction.

        log(1 - tanh(x)^2) = 2 (log 2 - x - softplus(-2x)) is the stable form
        (as in the SAC implementations of Stable-Baselines3 and CleanRL).
        """
        eps, pre, log_std = cache["eps"], cache["pre"], cache["log_std"]
        gauss = -0.5 * eps * eps - log_std - 0.5 * np.log(2.0 * np.pi)
        log_det = 2.0 * (np.log(2.0) - pre - np.logaddexp(0.0, -2.0 * pre))
        return (gauss - log_det).sum(axis=-1)

    def backward(self, params, cache, d_actions, d_logp=None):
        """Gradients from d(loss)/d(actions) (N, B, n) and optionally d(loss)/d(log pi) (N, B)."""
        d_pre = _unsquash_grad(cache["a"], d_actions)
        if d_logp is not None:
            # log pi = sum_d [-eps^2/2 - log_std - log(1 - tanh(pre)^2)] with eps held fixed:
            # d/d(pre) of -log(1 - tanh^2) is 2 tanh(pre)
            d_pre = d_pre + d_logp[..., None] * (2.0 * cache["a"])
        return self._gaussian_backward(params, cache, d_pre, d_logp)

    def _gaussian_backward(self, params, cache, d_pre, d_logp):
        """Gradients from d(loss)/d(mu + std * eps) and d(loss)/d(log pi) through its -log_std term."""
        d_log_std_direct = 0.0 if d_logp is None else -d_logp.sum(axis=0)[:, None]  # d/d(log_std) of it: -1
        d_mu = d_pre.sum(axis=0)
        d_log_std = (d_pre * cache["eps"]).sum(axis=0) * cache["std"] + d_log_std_direct
        d_log_std = d_log_std * cache["in_range"]  # the clip passes no gradient outside its range
        d_out = np.concatenate([d_mu, d_log_std], axis=1).astype(self.dtype)
        return nn.backward(params, cache["net"], d_out, input_grad=False)[1]

    def mode(self, params, obs):
        mu = self._heads(nn.forward(params, self._obs(obs))[0])[0]
        return _squash(mu)


# ---------------------------------------------------------------------------
# NF: normalizing flow (a squashed Gaussian with radial flows before the tanh)


@dataclass(frozen=True)
class NormalizingFlowActor(SquashedGaussianActor):
    """a = tanh(f_K(...f_1(mu + std * eps))), eps ~ N(0, I): a state-conditioned Gaussian, then
    ``blocks`` radial flows whose parameters (z0, alpha_raw, beta_raw per block) are shared by
    all states, then the tanh. Each block is invertible for any raw values (``radial_params``);
    at init beta = 0, so the flow starts as the identity and the actor as ``sg``."""

    blocks: int = NF_BLOCKS
    kind = "nf"

    def init(self, rng):
        params = super().init(rng)
        for k in range(self.blocks):
            params[f"flow{k}_z0"] = rng.normal(0.0, 0.5, self.act_dim).astype(self.dtype)
            params[f"flow{k}_alpha"] = np.zeros(1, dtype=self.dtype)  # alpha = log 2
            params[f"flow{k}_beta"] = np.zeros(1, dtype=self.dtype)  # beta = -alpha + log 2 = 0
        return params

    def _block(self, params, k):
        return radial_params(params[f"flow{k}_z0"], params[f"flow{k}_alpha"], params[f"flow{k}_beta"])

    def _flow(self, params, x):
        """x through every block; the caches, with each block's alpha and beta, for log_prob and backward."""
        caches = []
        for k in range(self.blocks):
            z0, alpha, beta = self._block(params, k)
            x, c = radial_forward(x, z0, alpha, beta)
            caches.append((c, alpha, beta))
        return x, caches

    def _draw(self, params, out, net_cache, n_samples, rng):
        pre_flow, cache = self._gaussian(out, net_cache, n_samples, rng)
        x, flow_cache = self._flow(params, pre_flow)
        cache.update(pre_flow=pre_flow, pre=x, a=_squash(x), flow=flow_cache)
        return cache["a"], cache

    @staticmethod
    def log_prob(cache) -> np.ndarray:
        """log pi(a|s), (N, B): the Gaussian's log density minus every block's log |det| and the tanh's.

        Computed only when asked (SAC-NF): ACED never needs the density, nor pays for it.
        """
        log_det = sum(radial_log_det(c, alpha, beta) for c, alpha, beta in cache["flow"])
        return SquashedGaussianActor.log_prob(cache) - log_det

    def backward(self, params, cache, d_actions, d_logp=None):
        """Gradients from d(loss)/d(actions) (N, B, n) and optionally d(loss)/d(log pi) (N, B)."""
        a = cache["a"]
        d_x = _unsquash_grad(a, d_actions)
        if d_logp is not None:
            d_x = d_x + d_logp[..., None] * (2.0 * a)  # -log(1 - tanh(x)^2), as in sg
        d_log_det = None if d_logp is None else -d_logp  # log pi holds -sum of the blocks' log |det|
        grads = {}
        for k in reversed(range(self.blocks)):
            block_cache, alpha, beta = cache["flow"][k]
            d_x, d_z0, d_alpha, d_beta = radial_backward(d_x, d_log_det, block_cache, alpha, beta)
            alpha_raw, beta_raw = params[f"flow{k}_alpha"], params[f"flow{k}_beta"]
            grads[f"flow{k}_z0"] = d_z0.astype(self.dtype)
            grads[f"flow{k}_alpha"] = ((d_alpha - d_beta) * sigmoid(alpha_raw)).astype(self.dtype)
            grads[f"flow{k}_beta"] = (d_beta * sigmoid(beta_raw)).astype(self.dtype)
        # d_x is now the gradient at the Gaussian sample: the sg backward from there
        grads.update(self._gaussian_backward(params, cache, d_x, d_logp))
        return grads

    def mode(self, params, obs):
        """tanh of the flow of the Gaussian's mean (as sg's mode is tanh(mu))."""
        mu = self._heads(nn.forward(params, self._obs(obs))[0])[0]
        return _squash(self._flow(params, mu)[0])


# ---------------------------------------------------------------------------
# NN: noisy network (factorized Gaussian weight noise, fresh per sample)


def _noise_scale(e: np.ndarray) -> np.ndarray:
    """f(e) = sign(e) sqrt(|e|) of factorized noisy nets."""
    return np.copysign(np.sqrt(np.abs(e)), e)


def noisy_dense_forward(layer: dict, x: np.ndarray, f_in: np.ndarray | None, f_out: np.ndarray | None):
    """y = x mu_W + mu_b + ((x * f_in) sigma_W + sigma_b) * f_out, one noise row per input row.

    This is x W_r + b_r with W_r = mu_W + sigma_W * outer(f_in_r, f_out_r), computed
    with two matmuls instead of a weight matrix per row. f_in=None gives the mean net.
    """
    y = x @ layer["mu_W"] + layer["mu_b"]
    if f_in is not None:
        y += ((x * f_in) @ layer["sigma_W"] + layer["sigma_b"]) * f_out
    return y


def noisy_dense_backward(layer: dict, x: np.ndarray, f_in: np.ndarray, f_out: np.ndarray, dy: np.ndarray):
    """(dx, grads) of ``noisy_dense_forward``."""
    g = dy * f_out
    grads = {"mu_W": x.T @ dy, "mu_b": dy.sum(axis=0), "sigma_W": (x * f_in).T @ g, "sigma_b": g.sum(axis=0)}
    dx = dy @ layer["mu_W"].T + (g @ layer["sigma_W"].T) * f_in
    return dx, grads


@dataclass(frozen=True)
class NoisyNetActor(Actor):
    """Every linear layer noisy (Fortunato et al., 2018), tanh output; N rows per state."""

    kind = "nn"

    def _sizes(self):
        return (self.obs_dim, *self.hidden, self.act_dim)

    def init(self, rng):
        mean = nn.init_mlp(rng, self._sizes(), dtype=self.dtype, scheme=self.weight_init)
        params = {}
        for i, fan_in in enumerate(self._sizes()[:-1]):
            params[f"mu_W{i}"], params[f"mu_b{i}"] = mean[f"W{i}"], mean[f"b{i}"]
            sigma = NOISY_SIGMA0 / np.sqrt(fan_in)
            params[f"sigma_W{i}"] = np.full_like(mean[f"W{i}"], sigma)
            params[f"sigma_b{i}"] = np.full_like(mean[f"b{i}"], sigma)
        return params

    @staticmethod
    def _layer(params, i):
        return {k: params[f"{k}{i}"] for k in ("mu_W", "mu_b", "sigma_W", "sigma_b")}

    def _run(self, params, x, rng):
        sizes = self._sizes()
        layers_cache = []
        h = x
        for i in range(len(sizes) - 1):
            f_in = f_out = None
            if rng is not None:
                f_in = _noise_scale(standard_normal(rng, (h.shape[0], sizes[i]), self.dtype))
                f_out = _noise_scale(standard_normal(rng, (h.shape[0], sizes[i + 1]), self.dtype))
            layers_cache.append((h, f_in, f_out))
            h = noisy_dense_forward(self._layer(params, i), h, f_in, f_out)
            if i < len(sizes) - 2:
                np.maximum(h, 0, out=h)
        return _squash(h), layers_cache

    def sample(self, params, obs, n_samples, rng):
        obs = self._obs(obs)
        a, layers_cache = self._run(params, _repeat_rows(obs, n_samples), rng)
        a = a.reshape(n_samples, obs.shape[0], self.act_dim)
        return a, (layers_cache, a)

    def backward(self, params, cache, d_actions):
        layers_cache, a = cache
        d = _unsquash_grad(a, d_actions).reshape(-1, self.act_dim).astype(self.dtype)
        grads = {}
        for i in reversed(range(len(layers_cache))):
            x, f_in, f_out = layers_cache[i]
            d, layer_grads = noisy_dense_backward(self._layer(params, i), x, f_in, f_out, d)
            for k, g in layer_grads.items():
                grads[f"{k}{i}"] = g
            if i > 0:
                nn.relu_backward(x, d)
        return grads

    def mode(self, params, obs):
        return self._run(params, self._obs(obs), None)[0]


# ---------------------------------------------------------------------------
# GM: generator (implicit policy)


@dataclass(frozen=True)
class GeneratorActor(Actor):
    """a = tanh(MLP([s, z])), z ~ N(0, I_noise_dim); N rows per state."""

    noise_dim: int = 0  # 0: the action dimension

    @property
    def z_dim(self) -> int:
        return self.noise_dim or self.act_dim

    kind = "gm"

    def init(self, rng):
        return nn.init_mlp(
            rng, (self.obs_dim + self.z_dim, *self.hidden, self.act_dim), dtype=self.dtype, scheme=self.weight_init
        )

    def _run(self, params, obs, z):
        out, net_cache = nn.forward(params, np.concatenate([obs, z], axis=1))
        return _squash(out), net_cache

    def sample(self, params, obs, n_samples, rng):
        obs = self._obs(obs)
        z = standard_normal(rng, (n_samples * obs.shape[0], self.z_dim), self.dtype)
        a, net_cache = self._run(params, _repeat_rows(obs, n_samples), z)
        a = a.reshape(n_samples, obs.shape[0], self.act_dim)
        return a, (net_cache, a)

    def backward(self, params, cache, d_actions):
        net_cache, a = cache
        d_out = _unsquash_grad(a, d_actions).reshape(-1, self.act_dim).astype(self.dtype)
        return nn.backward(params, net_cache, d_out, input_grad=False)[1]  # no gradient w.r.t. the observations

    def mode(self, params, obs):
        obs = self._obs(obs)
        return self._run(params, obs, np.zeros((obs.shape[0], self.z_dim), dtype=self.dtype))[0]


# ---------------------------------------------------------------------------
# Deterministic: the actor of TD3 and DDPG (not a policy of ACED's: it has no spread to regularize)


@dataclass(frozen=True)
class DeterministicActor(Actor):
    """a = tanh(MLP(s)); its samples are the exploration policy clip(a + noise * eps, -1, 1),
    eps ~ N(0, I) (Gaussian exploration in units of half the action range, as in Fujimoto et
    al., 2018), so ``act(..., deterministic=False)`` is the action the training loop takes."""

    noise: float = 0.1
    kind = "deterministic"

    def init(self, rng):
        return nn.init_mlp(
            rng, (self.obs_dim, *self.hidden, self.act_dim), dtype=self.dtype
        )  # PyTorch's, as TD3's code

    def forward(self, params, obs) -> tuple[np.ndarray, tuple]:
        """mu(s) (B, n) and the cache ``backward`` needs."""
        out, net_cache = nn.forward(params, self._obs(obs))
        a = _squash(out)
        return a, (net_cache, a)

    def backward(self, params, cache, d_actions):
        """d(loss)/d(params) from d(loss)/d(mu(s)) (B, n)."""
        net_cache, a = cache
        d_out = _unsquash_grad(a, d_actions).astype(self.dtype, copy=False)
        return nn.backward(params, net_cache, d_out, input_grad=False)[1]  # no gradient w.r.t. the observations

    def mode(self, params, obs):
        return self.forward(params, obs)[0]

    def sample(self, params, obs, n_samples, rng):
        """N exploration actions per state, (N, B, n), and no cache: nothing backpropagates through them."""
        mu = self.mode(params, obs)
        eps = standard_normal(rng, (n_samples,) + mu.shape, self.dtype)
        return np.clip(mu + self.noise * eps, -1.0, 1.0), None


_ACTORS = {
    "dm": DiracMixtureActor,
    "sg": SquashedGaussianActor,
    "nf": NormalizingFlowActor,
    "nn": NoisyNetActor,
    "gm": GeneratorActor,
}
POLICIES = tuple(_ACTORS)
DENSITY_POLICIES = tuple(name for name, cls in _ACTORS.items() if hasattr(cls, "log_prob"))  # for SAC's entropy


def make_actor(policy: str, obs_dim: int, act_dim: int, hidden=(256, 256), dtype=np.float32, **options) -> Actor:
    """The actor of architecture ``policy`` (one of dm, sg, nf, nn, gm); ``options`` are its own
    fields, e.g. ``atoms=64`` for dm, ``noise_dim=4`` for gm or ``blocks=2`` for nf."""
    if policy not in _ACTORS:
        raise ValueError(f"unknown policy '{policy}': choose one of {', '.join(POLICIES)}")
    return _ACTORS[policy](
        obs_dim=int(obs_dim), act_dim=int(act_dim), hidden=tuple(int(h) for h in hidden), dtype=dtype, **options
    )
