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

With numba installed (``aced-cli[fast]``), the hidden layers' bias and ReLU, the
ReLU's backward mask, Adam and Polyak averaging run as fused loops (``kernels.py``)
that give bit-identical results; the NumPy code here is the reference they match.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels

Params = dict[str, np.ndarray]


# ---------------------------------------------------------------------------
# Initialisation


def init_mlp(
    rng: np.random.Generator,
    sizes: tuple[int, ...] | list[int],
    ensemble: int | None = None,
    dtype=np.float32,
) -> Params:
    """Parameters of an MLP with layer sizes ``(in, hidden..., out)``.

    Like PyTorch's default ``nn.Linear``: weights and biases uniform in
    +-1/sqrt(fan_in). ``ensemble=E`` stacks E independent members.
    """
    if len(sizes) < 2 or any(int(s) < 1 for s in sizes):
        raise ValueError(f"an MLP needs at least two positive layer sizes, got {tuple(sizes)}")
    lead = () if ensemble is None else (int(ensemble),)
    params: Params = {}
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        bound = 1.0 / np.sqrt(fan_in)
        params[f"W{i}"] = rng.uniform(-bound, bound, size=lead + (fan_in, fan_out)).astype(dtype)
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
# One dense layer: forward and backward side by side


def dense_forward(W: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = x W + b. x: (B, in) or (E, B, in); W: (in, out) or (E, in, out)."""
    y = np.matmul(x, W)
    y += b
    return y


def dense_backward(
    W: np.ndarray, x: np.ndarray, dy: np.ndarray, param_grads: bool = True, input_grad: bool = True
) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """Gradients of y = x W + b: returns (dx, dW, db).

    dx has the shape of x: an input shared by the members of an ensemble gets the
    sum of their contributions. ``param_grads=False`` skips dW and db, and
    ``input_grad=False`` skips dx (each is one matmul), returning None in their place.
    """
    dx = dW = db = None
    if input_grad:
        dx = _times_transpose(dy, W)
        if dx.ndim > x.ndim:  # input broadcast over the ensemble
            dx = dx.sum(axis=0)
    if param_grads:
        dW = np.matmul(np.swapaxes(x, -1, -2), dy)
        db = _sum_rows(dy, keepdims=W.ndim == 3)
    return dx, dW, db


def _sum_rows(dy: np.ndarray, keepdims: bool) -> np.ndarray:
    """dy summed over its rows (axis -2): a ones-vector matmul, 3x faster in BLAS than ``sum(axis=-2)``."""
    total = np.matmul(np.ones((1, dy.shape[-2]), dtype=dy.dtype), dy)  # (..., 1, out)
    return total if keepdims else total[..., 0, :]


def _times_transpose(dy: np.ndarray, W: np.ndarray) -> np.ndarray:
    """dy W^T. A single-output layer (a critic's last) makes it an outer product, which a
    broadcast multiply computes about 4x faster than a BLAS matmul with inner size 1."""
    if W.shape[-1] == 1:
        return dy * np.swapaxes(W, -1, -2)
    return np.matmul(dy, np.swapaxes(W, -1, -2))


def _times_transpose_relu(dy: np.ndarray, W: np.ndarray, h: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """relu_backward(h, dy W^T): the gradient at the pre-activation of the ReLU layer below,
    whose output h is this layer's input. With ``rows``, dy holds only those rows of h."""
    k = kernels.for_arrays(dy, W, h) if W.shape[-1] == 1 and h.ndim == W.ndim else None
    if k is not None and (rows is None or (rows.dtype == np.intp and rows.flags.c_contiguous)):
        # a one-output layer (a critic's last): the outer product and the ReLU mask in one pass
        members, (n_rows, n_in) = (W.shape[0] if W.ndim == 3 else 1), h.shape[-2:]
        picked = np.arange(dy.shape[-2]) if rows is None else rows
        dy2, w2, h3 = dy.reshape(members, -1), W.reshape(members, n_in), h.reshape(members, n_rows, n_in)
        out = np.empty((members, picked.size, n_in), dtype=np.float32)
        for e in range(members):
            k.outer_relu_rows(dy2[e], w2[e], h3[e], picked, out[e])
        return out.reshape(dy.shape[:-1] + (n_in,))
    d = _times_transpose(dy, W)
    if rows is None:
        return relu_backward(h, d)
    _relu_backward_rows(h, rows, d)
    return d


def bias_relu(y: np.ndarray, b: np.ndarray) -> np.ndarray:
    """y = relu(y + b) in place: a hidden layer after its matmul. y (B, out) or (E, B, out)."""
    members = y.shape[0] if y.ndim == 3 else 1
    k = kernels.for_arrays(y, b)
    if k is not None and b.size == members * y.shape[-1]:
        # one pass instead of two; as (E, B, out) and (E, 1, out) views
        k.bias_relu(y.reshape((members,) + y.shape[-2:]), b.reshape(members, 1, y.shape[-1]))
    else:
        y += b
        np.maximum(y, 0, out=y)
    return y


def relu_backward(h: np.ndarray, dh: np.ndarray) -> np.ndarray:
    """Gradient through h = relu(a), given the output h (in place on dh)."""
    k = kernels.for_arrays(h, dh) if h.shape == dh.shape else None
    if k is not None:
        k.relu_backward(h.reshape(-1), dh.reshape(-1))  # one pass, no boolean temporary
    else:
        dh *= h > 0
    return dh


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
        W = params[f"W{i}"]
        if i > 0:  # the input is the ReLU output cache[i]: dx goes through its mask
            _, dW, db = dense_backward(W, cache[i], d, param_grads, input_grad=False)
            d = _times_transpose_relu(d, W, cache[i])
        else:
            d, dW, db = dense_backward(W, cache[0], d, param_grads, input_grad=input_grad)
        if param_grads:
            grads[f"W{i}"], grads[f"b{i}"] = dW, db
    return d, grads


def backward_input_selected(params: Params, cache: list[np.ndarray], member: np.ndarray,
                            dy: np.ndarray) -> np.ndarray:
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
            W = params[f"W{i}"][e]
            # through the ReLU mask of this member's rows, down to the input
            d = _times_transpose_relu(d, W, cache[i][e], rows) if i > 0 else _times_transpose(d, W)
        dx[rows] = d
    return dx


def _relu_backward_rows(h: np.ndarray, rows: np.ndarray, d: np.ndarray) -> None:
    """d *= h[rows] > 0 in place: the ReLU backward of a subset of the rows of h (R, C)."""
    k = kernels.for_arrays(h, d) if rows.dtype == np.intp and rows.flags.c_contiguous else None
    if k is not None:
        k.relu_backward_rows(h, rows, d)  # reads h's rows in place: no gathered copy, no boolean temporary
    else:
        d *= h[rows] > 0


# ---------------------------------------------------------------------------
# Optimisation


class Adam:
    """Adam (Kingma & Ba, 2015) with bias correction, updating a params dict in place.

    The state is per-parameter first and second moments ``m``, ``v`` and the step
    count ``t``; ``state_dict`` turns it into plain arrays for checkpoints.
    """

    def __init__(self, params: Params, lr: float = 3e-4, beta1: float = 0.9,
                 beta2: float = 0.999, eps: float = 1e-8):
        self.lr, self.beta1, self.beta2, self.eps = lr, beta1, beta2, eps
        self.m = {k: np.zeros_like(p) for k, p in params.items()}
        self.v = {k: np.zeros_like(p) for k, p in params.items()}
        self.t = 0
        self._scratch: dict[str, np.ndarray] = {}

    def step(self, params: Params, grads: Params) -> None:
        """One descent step on ``params`` along ``grads`` (gradients of a loss)."""
        self.t += 1
        b1, b2 = self.beta1, self.beta2
        # Bias corrections folded into the step size and eps (Kingma & Ba, end of Sec. 2):
        # the same update as lr * m_hat / (sqrt(v_hat) + eps). Python floats, not NumPy
        # scalars, so that float32 arrays stay float32 (NEP 50).
        step_size = self.lr * math.sqrt(1.0 - b2**self.t) / (1.0 - b1**self.t)
        eps_hat = self.eps * math.sqrt(1.0 - b2**self.t)
        for k, g in grads.items():
            m, v, p = self.m[k], self.v[k], params[k]
            fused = kernels.for_arrays(p, g, m, v) if p.shape == g.shape else None
            if fused is not None:
                # the 12 passes below as one loop, same float32 operations in the same order
                f32 = np.float32
                fused.adam(p.reshape(-1), g.reshape(-1), m.reshape(-1), v.reshape(-1),
                           f32(1.0 - b1), f32(1.0 - b2), f32(step_size), f32(eps_hat))
                continue
            tmp = self._scratch.get(k)
            if tmp is None or tmp.shape != p.shape or tmp.dtype != p.dtype:
                tmp = self._scratch[k] = np.empty_like(p)
            # in place with one scratch array: no temporaries on the training hot path
            np.subtract(g, m, out=tmp)
            tmp *= 1.0 - b1
            m += tmp  # m = b1 m + (1 - b1) g
            np.multiply(g, g, out=tmp)
            tmp -= v
            tmp *= 1.0 - b2
            v += tmp  # v = b2 v + (1 - b2) g^2
            np.sqrt(v, out=tmp)
            tmp += eps_hat
            np.divide(m, tmp, out=tmp)
            tmp *= step_size
            p -= tmp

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


def polyak_update(target: Params, online: Params, tau: float) -> None:
    """target <- tau * online + (1 - tau) * target, in place."""
    for k, p in online.items():
        t = target[k]
        fused = kernels.for_arrays(t, p) if t.shape == p.shape else None
        if fused is not None:
            fused.polyak(t.reshape(-1), p.reshape(-1), np.float32(1.0 - tau))  # one pass, not three
            continue
        # as (1 - tau) (target - online) + online: three in-place passes, no temporary
        t -= p
        t *= 1.0 - tau
        t += p


# ---------------------------------------------------------------------------
# Flat dicts of plain arrays (the checkpoint format builds on these)


def flatten(prefix: str, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """{name: array} -> {"prefix/name": array}."""
    return {f"{prefix}/{k}": v for k, v in arrays.items()}


def unflatten(prefix: str, flat: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Inverse of ``flatten``: the entries under ``prefix/``, as copies."""
    head = prefix + "/"
    return {k[len(head):]: np.array(v) for k, v in flat.items() if k.startswith(head)}
