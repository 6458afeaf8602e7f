"""The continuous-armed bandit of the paper (Sec. 3.4-3.5, Figure 1; DESIGN Sec. 4-5).

One state, actions on [-1, 1], a known reward r(a). The regularized optimum

    pi*_alpha = argmax_q  E_{a~q} r(a) + alpha F(q)

is found two ways:

- exactly, on a uniform grid x_1..x_K of [-1, 1]: for q = sum_k w_k delta(x_k), F is a
  concave quadratic in w (phi((x-y)^2) is conditionally negative definite), so the
  problem is a concave QP over the simplex, solved to a certified tolerance on the
  Frank-Wolfe duality gap;
- by learning: an actor of ``actors.py`` (DM, GM or SG) trained with Adam on the
  sample-based estimator of ``ged.py``, the same code the RL agent uses.

The three regularizers, for a discrete law (x, w), with A_kl = phi((x_k - x_l)^2 + eps)
(eps = ged.EPS, i = k included, as in ``ged.energy_distance2``), m = phi.uniform_mean,
C = phi.uniform_pair_mean():

    ged       F(w) = w'Aw - 2 w'm(x) + C  = -d_phi^2(q, u)   (1D: per-dim and joint coincide)
    internal  F(w) = w'Aw                 (the pair term alone, paper Sec. 5.3)
    gmd       F(w) = w'|x_k - x_l|w       (Gini mean difference, paper Sec. 3.5)

F(w) is exactly the expectation of the estimator ``ged.*_value_and_grad`` under iid
samples from w, so the exact and the learned policy maximize the same objective.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from . import actors, ged, nn

REGULARIZERS = ("ged", "gmd", "internal")
LEARNED_POLICIES = ("dm", "gm", "sg")

GAP_TOL = 1e-9  # stop when the Frank-Wolfe gap (an upper bound on the optimality gap) is below this
MAX_ITER = 20_000
POLISH_EVERY = 10  # try an exact KKT solve on the current support every this many iterations

LAW_SAMPLES = 2048  # samples that stand for a GM or SG policy's law (d_phi's O(M^2) pair term)
SHOWN_SAMPLES = 1000  # samples of the learned policy in the JSON output

UNIMODAL_PEAK, UNIMODAL_WIDTH = 0.4, 0.25
MULTIMODAL_PEAKS = ((-0.7, 1.0), (0.0, 0.6), (0.7, 1.0))  # (centre, height): optima at +-0.7, a lesser one at 0
MULTIMODAL_WIDTH = 0.1


# ---------------------------------------------------------------------------
# Rewards on [-1, 1]


def _bumps(a, peaks, width):
    """sum_j h_j exp(-(a - c_j)^2 / (2 width^2)) and its derivative."""
    a = np.asarray(a, dtype=np.float64)
    value, deriv = np.zeros_like(a), np.zeros_like(a)
    for centre, height in peaks:
        g = height * np.exp(-0.5 * ((a - centre) / width) ** 2)
        value += g
        deriv -= g * (a - centre) / width**2
    return value, deriv


def unimodal(a):
    """One smooth peak off-centre: r(a) = exp(-(a - 0.4)^2 / (2 0.25^2)). a: any shape."""
    return _bumps(a, ((UNIMODAL_PEAK, 1.0),), UNIMODAL_WIDTH)[0]


def multimodal(a):
    """Optimal actions at +-0.7 (r = 1) and a suboptimal one at 0 (r = 0.6), as in Figure 1d."""
    return _bumps(a, MULTIMODAL_PEAKS, MULTIMODAL_WIDTH)[0]


_DERIVS = {
    "unimodal": lambda a: _bumps(a, ((UNIMODAL_PEAK, 1.0),), UNIMODAL_WIDTH)[1],
    "multimodal": lambda a: _bumps(a, MULTIMODAL_PEAKS, MULTIMODAL_WIDTH)[1],
}
REWARDS = {"unimodal": unimodal, "multimodal": multimodal}


@dataclass(frozen=True)
class Reward:
    """r(a) on [-1, 1] with its derivative (central differences when none is given)."""

    name: str
    fn: Callable
    deriv: Callable | None = None

    def __call__(self, a) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        try:
            r = np.asarray(self.fn(a), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"the reward '{self.name}' must map an array of actions to an array of rewards ({exc})") from None
        if r.shape != a.shape or not np.all(np.isfinite(r)):
            raise ValueError(f"the reward '{self.name}' must return finite rewards of the actions' shape {a.shape}, got shape {r.shape}")
        return r

    def gradient(self, a) -> np.ndarray:
        """dr/da, elementwise."""
        a = np.asarray(a, dtype=np.float64)
        if self.deriv is not None:
            return np.asarray(self.deriv(a), dtype=np.float64)
        # central differences, kept inside [-1, 1] where the reward is defined
        h = 1e-5
        up, down = np.minimum(a + h, 1.0), np.maximum(a - h, -1.0)
        return (self(up) - self(down)) / (up - down)


def get_reward(reward: str | Callable | Reward) -> Reward:
    """A built-in reward by name (unimodal, multimodal), or any callable a -> r(a)."""
    if isinstance(reward, Reward):
        return reward
    if callable(reward):
        return Reward(getattr(reward, "__name__", "custom"), reward)
    if reward in REWARDS:
        return Reward(reward, REWARDS[reward], _DERIVS[reward])
    raise ValueError(f"unknown reward '{reward}': choose one of {', '.join(REWARDS)} (or pass a callable from Python)")


def _check_reg(reg: str) -> str:
    if reg not in REGULARIZERS:
        raise ValueError(f"unknown regularizer '{reg}': choose one of {', '.join(REGULARIZERS)}")
    return reg


# ---------------------------------------------------------------------------
# F of a discrete law


def pair_kernel(x, y, phi: str | ged.Phi, reg: str = "ged", eps: float = ged.EPS) -> np.ndarray:
    """k(x_k, y_l) of the pair term: phi((x - y)^2 + eps), or |x - y| for gmd. x: (K,), y: (L,) -> (K, L)."""
    d = np.asarray(x, dtype=np.float64)[:, None] - np.asarray(y, dtype=np.float64)[None, :]
    if _check_reg(reg) == "gmd":
        return np.abs(d)
    return ged.get_phi(phi)(d * d + eps)


def _linear_terms(x, phi: ged.Phi, reg: str) -> tuple[np.ndarray, float]:
    """(-2 m(x), C) for ged; zero for the pair-only regularizers."""
    if reg == "ged":
        return -2.0 * phi.uniform_mean(x), phi.uniform_pair_mean()
    return np.zeros(np.shape(x)), 0.0


def regularizer_value(points, weights, phi: str | ged.Phi = "power-0.25", reg: str = "ged",
                      eps: float = ged.EPS) -> float:
    """F of sum_k weights_k delta(points_k) on [-1, 1]. points, weights: (K,).

    ``eps=0`` gives the regularizer of the paper's phi itself (the theorems' form).
    """
    x = np.asarray(points, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    phi = ged.get_phi(phi)
    lin, const = _linear_terms(x, phi, _check_reg(reg))
    return float(w @ pair_kernel(x, x, phi, reg, eps) @ w + lin @ w + const)


def distance_to_uniform(points, weights, phi: str | ged.Phi = "power-0.25") -> float:
    """d_phi(q, u) = sqrt(-F_ged(q)), with the exact uniform terms m and C.

    The estimator's eps sits in the self term only, so -F can dip a hair below 0 on
    very fine grids (about -1e-5 at 401 points for power-0.25); it is read as 0.
    """
    return math.sqrt(max(-regularizer_value(points, weights, phi, "ged"), 0.0))


def objective(points, weights, reward, alpha: float, phi: str | ged.Phi = "power-0.25", reg: str = "ged",
              eps: float = ged.EPS) -> float:
    """E_q r + alpha F(q) for q = sum_k weights_k delta(points_k)."""
    r = get_reward(reward)(np.asarray(points, dtype=np.float64))
    return float(np.asarray(weights, dtype=np.float64) @ r) + alpha * regularizer_value(points, weights, phi, reg, eps)


# ---------------------------------------------------------------------------
# The exact optimum on a grid


@dataclass(frozen=True)
class GridProblem:
    """F(w) = w' Q w + lin' w + const on the grid x, with what the solver needs.

    ``curvature`` is the largest eigenvalue of -P Q P, P the projector onto {sum v = 0}:
    F's gradient is 2 curvature-Lipschitz along the simplex.
    """

    x: np.ndarray  # (K,)
    Q: np.ndarray  # (K, K)
    lin: np.ndarray  # (K,)
    const: float
    curvature: float
    phi: str
    reg: str

    def value(self, w: np.ndarray) -> np.ndarray:
        """F(w) for w: (..., K) -> (...)."""
        return np.einsum("...k,kl,...l->...", w, self.Q, w) + w @ self.lin + self.const

    def grad(self, w: np.ndarray) -> np.ndarray:
        """dF/dw: (..., K) -> (..., K) (Q is symmetric)."""
        return 2.0 * (w @ self.Q) + self.lin


@lru_cache(maxsize=32)
def grid_problem(phi: str = "power-0.25", grid: int = 201, reg: str = "ged") -> GridProblem:
    """The regularizer on ``grid`` uniform points of [-1, 1] (endpoints included)."""
    _check_reg(reg)
    phi_fn = ged.get_phi(phi)
    if int(grid) != grid or grid < 2:
        raise ValueError(f"the grid needs at least 2 points, got {grid}")
    x = np.linspace(-1.0, 1.0, int(grid))
    Q = pair_kernel(x, x, phi_fn, reg)
    lin, const = _linear_terms(x, phi_fn, reg)
    P = np.eye(x.size) - 1.0 / x.size
    curvature = float(np.linalg.eigvalsh(-(P @ Q @ P))[-1])
    for arr in (x, Q, lin):
        arr.flags.writeable = False  # shared by the cache
    return GridProblem(x, Q, lin, float(const), curvature, phi_fn.name, reg)


def project_simplex(y: np.ndarray) -> np.ndarray:
    """Euclidean projection of each row of y (..., K) onto the probability simplex.

    The sort-based exact algorithm (Held, Wolfe & Crowder 1974; Duchi et al. 2008):
    w = max(y - theta, 0) with theta set by the largest support that sums to 1.
    """
    y = np.asarray(y, dtype=np.float64)
    u = -np.sort(-y, axis=-1)
    css = np.cumsum(u, axis=-1) - 1.0
    k = np.arange(1, y.shape[-1] + 1)
    support = u - css / k > 0  # true for a prefix of the sorted coordinates
    rho = support.sum(axis=-1, keepdims=True)
    theta = np.take_along_axis(css, rho - 1, axis=-1) / rho
    return np.maximum(y - theta, 0.0)


@dataclass(frozen=True)
class Solution:
    """The solver's answer for B reward vectors: w (B, K); objective, gap (B,)."""

    w: np.ndarray
    objective: np.ndarray
    gap: np.ndarray  # Frank-Wolfe gap max_k g_k - g'w >= f* - f(w), g the objective's gradient
    iterations: int
    converged: bool


def _objective_and_gap(problem: GridProblem, rewards, alpha, w):
    g = rewards + alpha * problem.grad(w)
    value = np.sum(rewards * w, axis=-1) + alpha * problem.value(w)
    gap = np.maximum(g.max(axis=-1) - np.sum(g * w, axis=-1), 0.0)  # >= 0 up to rounding
    return value, gap


def _kkt_polish(problem: GridProblem, r: np.ndarray, alpha: float, w: np.ndarray, rounds: int = 20):
    """The stationary point of the QP restricted to the support of w, if it is feasible.

    On a support S the optimum solves r_S + 2 alpha (Q_SS w_S + lin_S / 2) = lambda 1,
    1'w_S = 1; negative entries mean S is too large and are dropped. Accepted by the
    caller only if its gap is smaller, so this just speeds up the projected-gradient
    method once it has found the support (which it does long before it converges).
    """
    S = np.flatnonzero(w > 0)
    for _ in range(rounds):
        n = S.size
        kkt = np.zeros((n + 1, n + 1))
        kkt[:n, :n] = 2.0 * alpha * problem.Q[np.ix_(S, S)]
        kkt[:n, n] = -1.0
        kkt[n, :n] = 1.0
        rhs = np.concatenate([-r[S] - alpha * problem.lin[S], [1.0]])
        try:
            w_S = np.linalg.solve(kkt, rhs)[:n]
        except np.linalg.LinAlgError:
            return None
        if np.all(w_S >= 0.0):
            out = np.zeros_like(w)
            out[S] = w_S
            return out
        S = S[w_S > 0.0]
        if S.size == 0:
            return None
    return None


def maximize(problem: GridProblem, rewards, alpha: float, tol: float = GAP_TOL, max_iter: int = MAX_ITER,
             w0=None) -> Solution:
    """max_w r'w + alpha F(w) over the simplex, for each row of rewards (B, K) (or one (K,)).

    Accelerated projected gradient (FISTA with the adaptive restart of O'Donoghue and
    Candes 2015), step 1/(2 alpha curvature), and an exact KKT solve on the current
    support every few iterations; stops when every row's Frank-Wolfe gap is <= tol.
    For a concave objective that gap bounds the distance to the optimal value.
    ``w0`` (B, K) warm-starts (value iteration passes the previous policy).
    """
    r = np.asarray(rewards, dtype=np.float64)
    single = r.ndim == 1
    r = np.atleast_2d(r)
    if r.ndim != 2 or r.shape[1] != problem.x.size:
        raise ValueError(f"rewards must have shape (B, {problem.x.size}), got {np.shape(rewards)}")
    if not (math.isfinite(alpha) and alpha >= 0.0):
        raise ValueError(f"alpha must be a finite number >= 0, got {alpha}")

    def result(w, iterations, converged):
        value, gap = _objective_and_gap(problem, r, alpha, w)
        if single:
            w, value, gap = w[0], value[0], gap[0]
        return Solution(w, value, gap, iterations, converged)

    if alpha == 0.0 or problem.curvature <= 0.0:
        # a linear objective (or a constant F): a vertex, the first best action
        w = np.zeros_like(r)
        w[np.arange(r.shape[0]), np.argmax(r + alpha * problem.grad(np.zeros_like(r)), axis=1)] = 1.0
        return result(w, 0, True)

    step = 1.0 / (2.0 * alpha * problem.curvature)
    w = project_simplex(np.broadcast_to(w0, r.shape)) if w0 is not None else np.full(r.shape, 1.0 / r.shape[1])
    w_prev, t = w.copy(), np.ones(r.shape[0])
    _, gap = _objective_and_gap(problem, r, alpha, w)
    for it in range(1, max_iter + 1):
        if np.all(gap <= tol):
            return result(w, it - 1, True)
        t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        y = w + ((t - 1.0) / t_next)[:, None] * (w - w_prev)
        g = r + alpha * problem.grad(y)
        w_new = project_simplex(y + step * g)
        # restart the momentum of a row whose step went against its gradient
        restart = np.sum(g * (w_new - w), axis=1) < 0.0
        t = np.where(restart, 1.0, t_next)
        w_prev, w = np.where(restart[:, None], w_new, w), w_new
        _, gap = _objective_and_gap(problem, r, alpha, w)
        if it % POLISH_EVERY == 0 or (it == 1 and w0 is not None):
            for b in np.flatnonzero(gap > tol):
                polished = _kkt_polish(problem, r[b], alpha, w[b])
                if polished is not None:
                    _, polished_gap = _objective_and_gap(problem, r[b:b + 1], alpha, polished[None])
                    if polished_gap[0] < gap[b]:
                        w[b], w_prev[b], t[b], gap[b] = polished, polished, 1.0, polished_gap[0]
    return result(w, max_iter, bool(np.all(gap <= tol)))


@dataclass(frozen=True)
class ExactPolicy:
    """The exact regularized optimum on the grid; unpacks as ``x, w = optimal_policy(...)``."""

    x: np.ndarray  # (K,) grid points
    w: np.ndarray  # (K,) weights on the simplex
    objective: float
    expected_reward: float
    F: float
    gap: float  # certified: objective >= optimum - gap
    iterations: int
    converged: bool

    def __iter__(self):
        return iter((self.x, self.w))


def optimal_policy(reward, alpha: float, phi: str = "power-0.25", grid: int = 201, reg: str = "ged",
                   tol: float = GAP_TOL, max_iter: int = MAX_ITER) -> ExactPolicy:
    """The maximizer of sum_k w_k r(x_k) + alpha F(w) over the simplex on ``grid`` points of [-1, 1]."""
    problem = grid_problem(ged.get_phi(phi).name, grid, reg)
    r = get_reward(reward)(problem.x)
    sol = maximize(problem, r, alpha, tol, max_iter)
    return ExactPolicy(problem.x, sol.w, float(sol.objective), float(r @ sol.w), float(problem.value(sol.w)),
                       float(sol.gap), sol.iterations, sol.converged)


# ---------------------------------------------------------------------------
# The learned policy: an actor of actors.py, the estimator of ged.py, Adam


# Per architecture: hidden layers and Adam's step. The bandit has one state, fed as a
# constant 0, so a DM or SG without hidden layers is its output biases: free atoms, or a
# free (mu, log std). A generator needs hidden layers to shape the noise.
LEARNER_DEFAULTS = {"dm": ((), 0.05), "sg": ((), 0.05), "gm": ((64, 64), 3e-3)}
SMOOTHING_END = 0.7  # the reward smoothing reaches 0 at this fraction of the steps


def _estimator(reg: str, phi: ged.Phi):
    if reg == "ged":
        return lambda a: ged.regularizer_value_and_grad(a, phi)
    if reg == "internal":
        return lambda a: ged.internal_energy_value_and_grad(a, phi)
    return lambda a: ged.gmd_value_and_grad(a)


@dataclass(frozen=True)
class LearnedPolicy:
    """A trained bandit policy and its law: sum_k weights_k delta(points_k).

    For a DM the law is exact (its atoms, equal weights); for GM and SG it is
    ``LAW_SAMPLES`` samples. ``samples``: draws from the policy, for display.
    """

    policy: str
    points: np.ndarray
    weights: np.ndarray
    samples: np.ndarray


def learn_policy(reward, alpha: float, phi: str = "power-0.25", reg: str = "ged", policy: str = "gm",
                 steps: int = 3000, n_samples: int = 64, atoms: int = 64, smoothing: float = 0.3,
                 lr: float | None = None, rng: np.random.Generator | None = None) -> LearnedPolicy:
    """Train an actor on the bandit: maximize mean_i r(a^i) + alpha F^ with Adam, N samples per step.

    The RL agent's actor step with the critic replaced by the known reward. ``smoothing``
    is the std of a Gaussian perturbation of the actions at which the reward gradient is
    taken, decayed linearly to 0 at 70% of the steps (0: off). It follows the gradient of
    a Gaussian-smoothed reward first (a homotopy continuation, Mobahi & Fisher 2015):
    gradient steps alone cannot carry samples across a valley of r, so a policy started
    inside the basin of the suboptimal peak of ``multimodal`` would stay there. The last
    30% of the steps optimize the true objective.
    """
    reward, phi_fn, reg = get_reward(reward), ged.get_phi(phi), _check_reg(reg)
    if policy not in LEARNED_POLICIES:
        raise ValueError(f"unknown policy '{policy}' for the bandit: choose one of {', '.join(LEARNED_POLICIES)}")
    if rng is None:
        raise ValueError("learn_policy draws samples: pass rng, a numpy Generator")
    if steps < 1 or n_samples < 2:
        raise ValueError(f"learning needs steps >= 1 and n_samples >= 2, got {steps} and {n_samples}")
    hidden, default_lr = LEARNER_DEFAULTS[policy]
    options = {"atoms": int(atoms)} if policy == "dm" else {}
    actor = actors.make_actor(policy, obs_dim=1, act_dim=1, hidden=hidden, dtype=np.float64, **options)
    lr = default_lr if lr is None else lr
    estimate = _estimator(reg, phi_fn)
    obs = np.zeros((1, 1))
    params = actor.init(rng)
    opt = nn.Adam(params, lr=lr)
    for step in range(steps):
        # a linear decay of the step to 0 averages out the sampling noise of the last steps
        opt.lr = lr * (1.0 - step / steps)
        sigma = smoothing * max(0.0, 1.0 - step / (SMOOTHING_END * steps))
        a, cache = actor.sample(params, obs, n_samples, rng)  # (N, 1, 1)
        _, dF = estimate(a)
        at = a if sigma == 0.0 else np.clip(a + sigma * rng.standard_normal(a.shape), -1.0, 1.0)
        d_actions = -(reward.gradient(at) / n_samples + alpha * dF)  # d(loss)/d(a), loss = -(mean r + alpha F^)
        opt.step(params, actor.backward(params, cache, d_actions))
    samples = actor.sample(params, obs, SHOWN_SAMPLES, rng)[0].reshape(-1)
    if policy == "dm":
        points = actor.atom_actions(params, obs).reshape(-1)  # the DM's law is its atoms
    else:
        points = actor.sample(params, obs, LAW_SAMPLES, rng)[0].reshape(-1)
    return LearnedPolicy(policy, points, np.full(points.size, 1.0 / points.size), samples)


# ---------------------------------------------------------------------------
# One run of ``aced bandit``: settings, panels, output


@dataclass(frozen=True)
class BanditConfig:
    """Every setting of ``aced bandit`` (the CLI's defaults are these)."""

    reward: str = "multimodal"  # unimodal, or multimodal (optima at +-0.7, a lesser one at 0)
    phi: str = "power-0.25"  # the GED kernel, any name of ged.get_phi
    reg: str = "ged"  # ged (-d_phi^2 to the uniform), gmd (Gini mean difference), internal (pair term)
    alphas: tuple[float, ...] = (0.5,)  # one panel per alpha
    policy: str = "gm"  # the learned policy: gm, dm or sg (gm moves mass between modes best)
    steps: int = 3000  # Adam steps of the learned policy
    n_samples: int = 64  # actions sampled per step for the estimator (N >= 2)
    smoothing: float = 0.3  # std of the reward-gradient smoothing at the start of learning (0: off)
    atoms: int = 64  # atoms of the Dirac-mixture policy
    grid: int = 201  # points of the exact solver's grid on [-1, 1]
    seed: int = 0  # seed of the one Generator of the run

    def __post_init__(self):
        get_reward(self.reward)
        object.__setattr__(self, "phi", ged.get_phi(self.phi).name)
        _check_reg(self.reg)
        if not self.alphas or not all(math.isfinite(a) and a >= 0 for a in self.alphas):
            raise ValueError(f"alpha must be one or more finite numbers >= 0, got {list(self.alphas)}")
        if self.policy not in LEARNED_POLICIES:
            raise ValueError(f"unknown policy '{self.policy}' for the bandit: choose one of {', '.join(LEARNED_POLICIES)}")
        if self.steps < 1:
            raise ValueError(f"steps must be at least 1, got {self.steps}")
        if self.n_samples < 2:
            raise ValueError(f"the estimator needs at least 2 samples per step, got {self.n_samples}")
        if not (math.isfinite(self.smoothing) and self.smoothing >= 0):
            raise ValueError(f"the smoothing std must be a finite number >= 0, got {self.smoothing}")
        if self.atoms < 1:
            raise ValueError(f"the Dirac mixture needs at least 1 atom, got {self.atoms}")
        if not 2 <= self.grid <= 2001:
            raise ValueError(f"the grid takes 2 to 2001 points, got {self.grid}")

    def describe(self) -> str:
        alphas = ",".join(f"{a:g}" for a in self.alphas)
        return (f"reward={self.reward} reg={self.reg} phi={self.phi} alpha={alphas} policy={self.policy} "
                f"steps={self.steps} N={self.n_samples} atoms={self.atoms} smoothing={self.smoothing:g} "
                f"grid={self.grid} seed={self.seed}")


def parse_alphas(text: str) -> tuple[float, ...]:
    """'0.1,0.5,2' -> (0.1, 0.5, 2.0)."""
    try:
        alphas = tuple(float(a) for a in str(text).split(",") if a.strip())
    except ValueError:
        raise ValueError(f"--alpha takes a number or a comma list of numbers such as 0.1,0.5,2, got '{text}'") from None
    if not alphas:
        raise ValueError(f"--alpha takes a number or a comma list of numbers such as 0.1,0.5,2, got '{text}'")
    return alphas


@dataclass(frozen=True)
class Panel:
    """One alpha: the exact optimum, the learned policy and the numbers of the table."""

    alpha: float
    exact: ExactPolicy
    learned: LearnedPolicy
    d_uniform: float  # d_phi(pi*, u)
    learned_reward: float
    learned_F: float
    learned_d_uniform: float
    d_learned_exact: float


def run(config: BanditConfig) -> list[Panel]:
    """The exact and the learned policy for every alpha of the config (one Generator for all)."""
    rng = np.random.default_rng(config.seed)
    reward = get_reward(config.reward)
    panels = []
    for alpha in config.alphas:
        exact = optimal_policy(reward, alpha, config.phi, config.grid, config.reg)
        learned = learn_policy(reward, alpha, config.phi, config.reg, config.policy, config.steps,
                               config.n_samples, config.atoms, config.smoothing, rng=rng)
        d2 = ged.energy_distance2(learned.points, learned.weights, exact.x, exact.w, config.phi)
        panels.append(Panel(
            alpha=alpha, exact=exact, learned=learned,
            d_uniform=distance_to_uniform(exact.x, exact.w, config.phi),
            learned_reward=float(learned.weights @ reward(learned.points)),
            learned_F=regularizer_value(learned.points, learned.weights, config.phi, config.reg),
            learned_d_uniform=distance_to_uniform(learned.points, learned.weights, config.phi),
            d_learned_exact=math.sqrt(max(d2, 0.0)),
        ))
    return panels


def to_json(config: BanditConfig, panels: list[Panel]) -> dict | list[dict]:
    """One object per alpha (a list for several alphas), plain floats and lists."""
    objs = [{
        "alpha": p.alpha, "phi": config.phi, "reward": config.reward, "reg": config.reg, "policy": config.policy,
        "x": p.exact.x.tolist(), "weights": p.exact.w.tolist(),
        "learned_samples": p.learned.samples.tolist(),
        "mean_reward": p.exact.expected_reward, "F": p.exact.F, "d_uniform": p.d_uniform,
        "learned_mean_reward": p.learned_reward, "learned_F": p.learned_F,
        "d_learned_exact": p.d_learned_exact, "gap": p.exact.gap, "iterations": p.exact.iterations,
        "settings": {**dataclasses.asdict(config), "alphas": list(config.alphas)},
    } for p in panels]
    return objs[0] if len(objs) == 1 else objs


# ---------------------------------------------------------------------------
# Text and PNG plots

BLOCKS = " ▁▂▃▄▅▆▇█"
PLOT_WIDTH = 67  # columns over [-1, 1]: 201 grid points make 3 per column
PLOT_ROWS = 3


def bar_rows(heights, rows: int = PLOT_ROWS) -> list[str]:
    """Columns of heights in [0, 1] as ``rows`` lines of eighth blocks, top line first."""
    eighths = np.rint(np.clip(np.asarray(heights, dtype=np.float64), 0.0, 1.0) * rows * 8).astype(int)
    lines = []
    for row in range(rows - 1, -1, -1):
        fill = np.clip(eighths - 8 * row, 0, 8)
        lines.append("".join(BLOCKS[f] for f in fill))
    return lines


def column_mass(points, weights, width: int = PLOT_WIDTH) -> np.ndarray:
    """Mass of sum_k weights_k delta(points_k) in each of ``width`` equal columns of [-1, 1]."""
    return np.histogram(np.clip(points, -1.0, 1.0), bins=width, range=(-1.0, 1.0), weights=weights)[0]


def text_panel(panel: Panel, reward, width: int = PLOT_WIDTH, rows: int = PLOT_ROWS) -> list[str]:
    """The reward, the exact density and the learned histogram over [-1, 1], as lines of text."""
    centres = -1.0 + (np.arange(width) + 0.5) * (2.0 / width)
    r = get_reward(reward)(centres)
    r_span = r.max() - r.min()
    exact = column_mass(panel.exact.x, panel.exact.w, width)
    learned = column_mass(panel.learned.points, panel.learned.weights, width)
    top = max(exact.max(), learned.max())  # one scale for both densities, so heights compare
    out = [f"alpha = {panel.alpha:g}"]
    curves = (("reward", (r - r.min()) / r_span if r_span > 0 else np.full(width, 0.5)),
              ("exact", exact / top), (f"learned {panel.learned.policy}", learned / top))
    for label, heights in curves:
        for i, line in enumerate(bar_rows(heights, rows)):
            out.append(f"{label if i == rows - 1 else '':>10} {line}")
    axis = [" "] * width
    for pos, tick in ((0, "-1"), (width // 2, "0"), (width - 1, "1")):
        start = min(max(pos - len(tick) // 2, 0), width - len(tick))
        axis[start:start + len(tick)] = tick
    out.append(" " * 11 + "".join(axis))
    return out


def save_plot(panels: list[Panel], reward, path, title: str = "") -> None:
    """One matplotlib panel per alpha: reward (dashed), exact density, learned histogram."""
    try:
        from matplotlib.figure import Figure  # the OO API: no pyplot, no backend state
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install 'aced-cli[plot]'") from None
    reward = get_reward(reward)
    fig = Figure(figsize=(4.0 * len(panels), 3.2), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, p in zip(axes, panels):
        dx = p.exact.x[1] - p.exact.x[0]
        ax.plot(p.exact.x, p.exact.w / dx, color="C0", label="exact")
        ax.hist(p.learned.points, bins=50, range=(-1, 1), weights=p.learned.weights * 25.0,
                color="C1", alpha=0.4, label=f"learned {p.learned.policy}")
        ax.set(title=f"alpha = {p.alpha:g}", xlabel="a", xlim=(-1, 1))
        twin = ax.twinx()
        twin.plot(p.exact.x, reward(p.exact.x), "k--", lw=1, label="reward")
        twin.set_yticks([])
    axes[0].set_ylabel("density")
    axes[0].legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=100)
