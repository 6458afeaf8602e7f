"""Hand-written dense networks: init, forward, backward, Adam and Polyak averaging.

Parameters are plain dicts of named arrays (``W0, b0, W1, b1, ...``), so they are
also the checkpoint format. Nothing is stored on objects: ``forward`` returns the
cache that ``backward`` needs, and ``backward`` returns the input gradient apart
from the parameter gradients (the actor loss needs the critics' action gradient
without touching the critics).

A network can be a *stacked ensemble* of E independent members: weights of shape
(E, in, out), biases (E, 1, out), one batched matmul for all members. The twin
critics are E = 2. Input (B, in) is shared by every member; (E, B, in) gives each
member its own rows. Output is (E, B, out).

This is plain NumPy and the reference. With numba installed, ``aced_cli/fast.py`` replaces four
functions of this module at import (``fast.install``, run by ``aced_cli/__init__.py``):
``bias_relu``, ``relu_backward_rows``, ``adam_update`` and ``polyak_array``, each by a dispatcher
that sends float32 C-contiguous arrays to a compiled loop with the same results bit for bit and
anything else to the function here.
"""

from __future__ import annotations

import numpy as np

Params = dict[str, np.ndarray]
# ---------------------------------------------------------------------------
# Initialisation


INIT_SCHEMES = ("torch", "fanin")


def init_mlp(
    rng: np.random.Generator,
    sizes: tuple[int, ...] | list[int],
    ensemble: int | None = None,
    dtype=np.float32,
    scheme: str = "torch",
) -> Params:
    """Parameters of an MLP with layer sizes ``(in, hidden..., out)``.

    ``scheme="torch"``: PyTorch's default ``nn.Linear``, weights and biases uniform in
    +-1/sqrt(fan_in). ``scheme="fanin"``: the authors' released code (He-uniform weights;
    ``mbrl/torch_modules/linear.py`` and ``fanin_init`` in ``mbrl/torch_modules/utils.py`` of
    https://github.com/MIRALab-USTC/RL-ACED),
    uniform in +-gain sqrt(3 / fan_in) with gain sqrt(2) before a ReLU and 1 on the linear
    output layer, so a weight's std is gain / sqrt(fan_in); biases as in ``torch``
    (docs/maths.md, "Initialisation"). Both draw the same uniforms in the same order.
    ``ensemble=E`` stacks E independent members.
    """
    if scheme not in INIT_SCHEMES:
        raise ValueError(f"unknown initialisation '{scheme}': choose one of {', '.join(INIT_SCHEMES)}")
    if len(sizes) < 2 or any(int(s) < 1 for s in sizes):
        raise ValueError(f"an MLP needs at least two positive layer sizes, got {tuple(sizes)}")
    lead = () if ensemble is None else (int(ensemble),)
    last = len(sizes) - 2
    params: Params = {}
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        bound = 1.0 / np.sqrt(fan_in)
        weight_bound = bound
        if scheme == "fanin":
            gain = 1.0 if i == last else np.sqrt(2.0)  # ReLU follows every layer but the last
            weight_bound = gain * np.sqrt(3.0 / fan_in)
        params[f"W{i}"] = rng.uniform(-weight_bound, weight_bound, size=lead + (fan_in, fan_out)).astype(dtype)
        bias_shape = (fan_out,) if ensemble is None else lead + (1, fan_out)
        params[f"b{i}"] = rng.uniform(-bound, bound, size=bias_shape).astype(dtype)
    return params


def num_layers(params: Params) -> int:
    return sum(1 for k in params if k.startswith("W"))


def layer_sizes(params: Params) -> tuple[int, ...]:
    """``(in, hidden..., out)`` read back from the weight shapes."""
    n = num_layers(params)
    return (params["W0"].shape[-2],) + tuple(params[f"W{i}"].shape[-1] for i in range(n))


# ---------------------------------------------------------------------------
# One dense layer and the ReLU: forward and backward side by side


def dense_forward(W: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = x W + b. x: (B, in) or (E, B, in); W: (in, out) or (E, in, out)."""
    return np.matmul(x, W) + b


def dense_backward(
    W: np.ndarray, x: np.ndarray, dy: np.ndarray, param_grads: bool = True, input_grad: bool = True
) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """Gradients of y = x W + b: returns (dx, dW, db) = (dy W^T, x^T dy, sum of dy's rows).

    dx has the shape of x: an input shared by the members of an ensemble gets the
    sum of their contributions. ``param_grads=False`` skips dW and db, and
    ``input_grad=False`` skips dx (each is one matmul), returning None in their place.
    """
    dx = dW = db = None
    if input_grad:
        dx = times_transpose(dy, W)
        if dx.ndim > x.ndim:  # input broadcast over the ensemble
            dx = dx.sum(axis=0)
    if param_grads:
        dW = np.matmul(np.swapaxes(x, -1, -2), dy)
        db = dy.sum(axis=-2, keepdims=W.ndim == 3)
    return dx, dW, db


def times_transpose(dy: np.ndarray, W: np.ndarray) -> np.ndarray:
    """dy W^T. For a one-output layer (a critic's last) that is an outer product, which a
    broadcast multiply computes faster than a matmul of inner size 1."""
    if W.shape[-1] == 1:
        return dy * np.swapaxes(W, -1, -2)
    return np.matmul(dy, np.swapaxes(W, -1, -2))


def bias_relu(y: np.ndarray, b: np.ndarray) -> np.ndarray:
    """relu(y + b), in place on y: a hidden layer after its matmul. y (B, out) or (E, B, out)."""
    y += b
    return np.maximum(y, 0, out=y)


def relu_backward(h: np.ndarray, dh: np.ndarray) -> np.ndarray:
    """Gradient through h = relu(a), given the output h: dh * (h > 0), in place on dh."""
    dh *= h > 0
    return dh


def relu_backward_rows(h: np.ndarray, rows: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``relu_backward(h[rows], d)``: the ReLU backward of a subset ``rows`` of the rows of h."""
    d *= h[rows] > 0
    return d


# ---------------------------------------------------------------------------
# The MLP: ReLU hidden layers, linear output


def forward(params: Params, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """y = MLP(x) and the cache for ``backward`` (the input of every layer)."""
    n = num_layers(params)
    cache = [x]
    h = x
    for i in range(n - 1):
        h = bias_relu(np.matmul(h, params[f"W{i}"]), params[f"b{i}"])
        cache.append(h)
    return dense_forward(params[f"W{n - 1}"], params[f"b{n - 1}"], h), cache


def backward(
    params: Params, cache: list[np.ndarray], dy: np.ndarray, param_grads: bool = True, input_grad: bool = True
) -> tuple[np.ndarray | None, Params]:
    """Backpropagate dL/dy: returns (dL/dx, {name: dL/dparam}).

    With ``param_grads=False`` the dict is empty and only dx is computed; with
    ``input_grad=False`` dx is None and the first layer's input matmul is skipped
    (a critic's own update needs no gradient w.r.t. its input).
    """
    grads: Params = {}
    d = dy
    for i in reversed(range(num_layers(params))):
        d, dW, db = dense_backward(params[f"W{i}"], cache[i], d, param_grads, input_grad=i > 0 or input_grad)
        if i > 0:  # this layer's input is the ReLU output cache[i]
            d = relu_backward(cache[i], d)
        if param_grads:
            grads[f"W{i}"], grads[f"b{i}"] = dW, db
    return d, grads


def backward_input_selected(params: Params, cache: list[np.ndarray], member: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """dL/dx of a stacked ensemble whose output gradient is nonzero for one member per row.

    x: (R, in), shared by the E members; member: (R,) ints, the member whose output
    row r receives dy[r] (R, out); every other member's output gradient is zero.
    Each row is backpropagated through its own member only: R rows of matmuls
    instead of E * R (the actor's gradient through min(Q1, Q2) needs no more).
    """
    n = num_layers(params)
    dx = np.empty((dy.shape[0], params["W0"].shape[-2]), dtype=dy.dtype)
    for e in range(params["W0"].shape[0]):
        rows = np.flatnonzero(member == e)
        d = dy[rows]
        for i in reversed(range(n)):
            d = times_transpose(d, params[f"W{i}"][e])
            if i > 0:  # through the ReLU mask of this member's rows
                d = relu_backward_rows(cache[i][e], rows, d)
        dx[rows] = d
    return dx


# ---------------------------------------------------------------------------
# Optimisation


class Adam:
    """Adam (Kingma & Ba, 2015, Algorithm 1) with bias correction, updating a params dict in place.

    The state is per-parameter first and second moments ``m``, ``v`` and the step
    count ``t``; ``state_dict`` turns it into plain arrays for checkpoints.
    """

    def __init__(self, params: Params, lr: float = 3e-4, beta1: float = 0.9, beta2: float = 0.999, eps: float = 1e-8):
        self.lr, self.beta1, self.beta2, self.eps = lr, beta1, beta2, eps
        self.m = {k: np.zeros_like(p) for k, p in params.items()}
        self.v = {k: np.zeros_like(p) for k, p in params.items()}
        self.t = 0

    def step(self, params: Params, grads: Params) -> None:
        """One descent step on ``params`` along ``grads`` (gradients of a loss)."""
        self.t += 1
        for k, g in grads.items():
            adam_update(params[k], g, self.m[k], self.v[k], self.t, self.lr, self.beta1, self.beta2, self.eps)

    def state_dict(self) -> dict[str, np.ndarray]:
        """A snapshot (copies) of t, m and v as flat plain arrays."""
        out = {"t": np.array(self.t, dtype=np.int64)}
        out.update(flatten("m", {k: v.copy() for k, v in self.m.items()}))
        out.update(flatten("v", {k: v.copy() for k, v in self.v.items()}))
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        for name, target in (("m", self.m), ("v", self.v)):
            loaded = unflatten(name, state)
            if loaded.keys() != target.keys():
                raise ValueError(f"optimizer state '{name}' has keys {sorted(loaded)}, expected {sorted(target)}")
            for k, arr in loaded.items():
                if arr.shape != target[k].shape:
                    raise ValueError(f"optimizer state '{name}/{k}' has shape {arr.shape}, expected {target[k].shape}")
                target[k][...] = arr
        self.t = int(state["t"])


def adam_update(
    p: np.ndarray,
    g: np.ndarray,
    m: np.ndarray,
    v: np.ndarray,
    t: int,
    lr: float,
    beta1: float,
    beta2: float,
    eps: float,
) -> None:
    """Adam's step t on one parameter array p with gradient g, in place on p, m and v.

    The scalars are Python floats, so that float32 arrays stay float32 (NEP 50).
    """
    m[...] = beta1 * m + (1 - beta1) * g
    v[...] = beta2 * v + (1 - beta2) * g * g
    m_hat = m / (1 - beta1**t)
    v_hat = v / (1 - beta2**t)
    p -= lr * m_hat / (np.sqrt(v_hat) + eps)


def polyak_update(target: Params, online: Params, tau: float) -> None:
    """target <- tau * online + (1 - tau) * target, in place, for every array."""
    for k, p in online.items():
        polyak_array(target[k], p, tau)


def polyak_array(target: np.ndarray, online: np.ndarray, tau: float) -> None:
    """target <- tau * online + (1 - tau) * target for one array, in place."""
    target[...] = tau * online + (1 - tau) * target


# ---------------------------------------------------------------------------
# Flat dicts of plain arrays (the checkpoint format builds on these)


def flatten(prefix: str, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """{name: array} -> {"prefix/name": array}."""
    return {f"{prefix}/{k}": v for k, v in arrays.items()}


def unflatten(prefix: str, flat: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Inverse of ``flatten``: the entries under ``prefix/``, as copies."""
    head = prefix + "/"
    return {k[len(head) :]: np.array(v) for k, v in flat.items() if k.startswith(head)}
