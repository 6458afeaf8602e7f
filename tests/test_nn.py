"""Tests of aced_cli.nn: init, dense and MLP forward/backward, Adam, Polyak, flatten.

Every gradient is checked against float64 central finite differences; forward
passes against a loop-based reference written here; Adam against the textbook
bias-corrected update written out with Python scalars.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from helpers import numerical_grad
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from aced_cli import nn

# ---------------------------------------------------------------------------
# Independent references


def loop_forward(Ws, bs, x):
    """Plain MLP by explicit loops: ReLU hidden layers, linear output. x: (B, in)."""
    h = [list(row) for row in np.asarray(x, dtype=np.float64)]
    for layer, (W, b) in enumerate(zip(Ws, bs)):
        fan_in, fan_out = W.shape
        out = []
        for row in h:
            vals = []
            for o in range(fan_out):
                s = float(b[o])
                for k in range(fan_in):
                    s += row[k] * float(W[k, o])
                if layer < len(Ws) - 1:
                    s = s if s > 0.0 else 0.0
                vals.append(s)
            out.append(vals)
        h = out
    return np.array(h)


def member(params, e):
    """Member e of a stacked ensemble as a plain MLP (biases back to shape (out,))."""
    return {k: (v[e].reshape(-1) if k.startswith("b") else v[e]) for k, v in params.items()}


def hidden_preactivations(params, x):
    """All hidden pre-activations (members stacked), to keep FD away from ReLU kinks."""
    n = nn.num_layers(params)
    h, pre = np.asarray(x, dtype=np.float64), []
    for i in range(n - 1):
        a = np.matmul(h, params[f"W{i}"]) + params[f"b{i}"]
        pre.append(a.ravel())
        h = np.where(a > 0, a, 0.0)
    return np.concatenate(pre) if pre else np.array([1.0])


# ---------------------------------------------------------------------------
# Strategies

finite = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def mlp_case(draw, mode):
    """(params float64, x, dy) for mode 'plain' x (B,in), 'shared' E=2 x (B,in), 'member' E=2 x (E,B,in)."""
    sizes = draw(st.lists(st.integers(1, 8), min_size=3, max_size=5))  # 1-3 hidden layers
    batch = draw(st.integers(1, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    ensemble = None if mode == "plain" else 2
    x_shape = (2, batch, sizes[0]) if mode == "member" else (batch, sizes[0])
    x = draw(hnp.arrays(np.float64, x_shape, elements=finite))
    rng = np.random.default_rng(seed)
    params = nn.init_mlp(rng, sizes, ensemble=ensemble, dtype=np.float64)
    out_shape = (batch, sizes[-1]) if ensemble is None else (2, batch, sizes[-1])
    dy = rng.standard_normal(out_shape)
    return params, x, dy


# ---------------------------------------------------------------------------
# One dense layer


@pytest.mark.parametrize(
    "w_shape,b_shape,x_shape",
    [((4, 3), (3,), (5, 4)), ((4, 3), (3,), (1, 4)), ((2, 4, 3), (2, 1, 3), (5, 4)), ((2, 4, 3), (2, 1, 3), (2, 5, 4))],
    ids=["plain", "plain-B1", "ensemble-shared-x", "ensemble-per-member-x"],
)
def test_dense_forward_backward_match_finite_differences(w_shape, b_shape, x_shape):
    rng = np.random.default_rng(0)
    W, b, x = rng.standard_normal(w_shape), rng.standard_normal(b_shape), rng.standard_normal(x_shape)
    y = nn.dense_forward(W, b, x)
    dy = rng.standard_normal(y.shape)

    # forward against the definition, member by member
    Ws = W if W.ndim == 3 else W[None]
    bs = b.reshape(Ws.shape[0], -1)
    xs = x if x.ndim == 3 else np.broadcast_to(x, (Ws.shape[0],) + x.shape)
    ref = np.stack([loop_forward([Ws[e]], [bs[e]], xs[e]) for e in range(Ws.shape[0])])
    np.testing.assert_allclose(y, ref if W.ndim == 3 else ref[0], rtol=1e-12, atol=1e-12)

    def loss(W_, b_, x_):
        return float(np.sum(nn.dense_forward(W_, b_, x_) * dy))

    dx, dW, db = nn.dense_backward(W, x, dy)
    assert dx.shape == x.shape and dW.shape == W.shape and db.shape == b.shape
    np.testing.assert_allclose(dx, numerical_grad(lambda v: loss(W, b, v), x), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(dW, numerical_grad(lambda v: loss(v, b, x), W), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(db, numerical_grad(lambda v: loss(W, v, x), b), rtol=1e-7, atol=1e-8)

    dx_only, none_w, none_b = nn.dense_backward(W, x, dy, param_grads=False)
    assert none_w is None and none_b is None
    np.testing.assert_array_equal(dx_only, dx)


def test_relu_backward_masks_by_output():
    h = np.array([[0.0, 1.5, 0.0, 2.0]])
    dh = np.array([[3.0, -1.0, 4.0, 5.0]])
    np.testing.assert_array_equal(nn.relu_backward(h, dh.copy()), [[0.0, -1.0, 0.0, 5.0]])


# ---------------------------------------------------------------------------
# The MLP: gradients against finite differences


def check_mlp_gradients(params, x, dy):
    assume(np.abs(hidden_preactivations(params, x)).min() > 1e-4)  # FD must not cross a ReLU kink

    def loss(p, x_):
        return float(np.sum(nn.forward(p, x_)[0] * dy))

    y, cache = nn.forward(params, x)
    assert y.shape == dy.shape
    dx, grads = nn.backward(params, cache, dy)
    assert dx.shape == x.shape
    assert sorted(grads) == sorted(params)
    np.testing.assert_allclose(dx, numerical_grad(lambda v: loss(params, v), x), rtol=1e-6, atol=1e-7)
    for k in params:
        assert grads[k].shape == params[k].shape, k
        fd = numerical_grad(lambda v: loss({**params, k: v}, x), params[k])
        np.testing.assert_allclose(grads[k], fd, rtol=1e-6, atol=1e-7, err_msg=k)

    dx_only, empty = nn.backward(params, cache, dy, param_grads=False)
    assert empty == {}
    np.testing.assert_allclose(dx_only, dx, rtol=1e-14, atol=1e-14)


@given(mlp_case("plain"))
def test_mlp_gradients_plain(case):
    check_mlp_gradients(*case)


@given(mlp_case("shared"))
def test_mlp_gradients_ensemble_shared_input(case):
    check_mlp_gradients(*case)


@given(mlp_case("member"))
def test_mlp_gradients_ensemble_per_member_input(case):
    check_mlp_gradients(*case)


def test_mlp_forward_matches_loop_reference():
    rng = np.random.default_rng(1)
    params = nn.init_mlp(rng, (3, 5, 4, 2), dtype=np.float64)
    x = rng.standard_normal((6, 3))
    y, cache = nn.forward(params, x)
    ref = loop_forward([params["W0"], params["W1"], params["W2"]], [params["b0"], params["b1"], params["b2"]], x)
    np.testing.assert_allclose(y, ref, rtol=1e-12, atol=1e-12)
    assert len(cache) == 3  # the input of every layer
    np.testing.assert_array_equal(cache[0], x)


def test_single_layer_mlp_is_affine():
    rng = np.random.default_rng(2)
    params = nn.init_mlp(rng, (3, 2), dtype=np.float64)
    x = rng.standard_normal((4, 3))
    y, _ = nn.forward(params, x)
    np.testing.assert_allclose(y, x @ params["W0"] + params["b0"], rtol=1e-13, atol=1e-13)


def test_backward_leaves_dy_and_cache_intact():
    # The update reuses forward caches (docs/maths.md §6), so backward must not corrupt them.
    rng = np.random.default_rng(3)
    params = nn.init_mlp(rng, (4, 6, 6, 3), ensemble=2, dtype=np.float64)
    x = rng.standard_normal((5, 4))
    _, cache = nn.forward(params, x)
    cache_before = [c.copy() for c in cache]
    dy = rng.standard_normal((2, 5, 3))
    dy_before = dy.copy()
    dx1, g1 = nn.backward(params, cache, dy)
    np.testing.assert_array_equal(dy, dy_before)
    for c, c0 in zip(cache, cache_before):
        np.testing.assert_array_equal(c, c0)
    dx2, g2 = nn.backward(params, cache, dy)
    np.testing.assert_array_equal(dx1, dx2)
    for k in g1:
        np.testing.assert_array_equal(g1[k], g2[k])


# ---------------------------------------------------------------------------
# Ensembles


@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 8), min_size=2, max_size=5), st.integers(1, 5))
def test_ensemble_members_are_independent_networks(seed, sizes, batch):
    rng = np.random.default_rng(seed)
    params = nn.init_mlp(rng, sizes, ensemble=2, dtype=np.float64)
    x_shared = rng.standard_normal((batch, sizes[0]))
    x_member = rng.standard_normal((2, batch, sizes[0]))
    y_shared, _ = nn.forward(params, x_shared)
    y_member, _ = nn.forward(params, x_member)
    assert y_shared.shape == y_member.shape == (2, batch, sizes[-1])
    for e in range(2):
        plain = member(params, e)
        np.testing.assert_allclose(y_shared[e], nn.forward(plain, x_shared)[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(y_member[e], nn.forward(plain, x_member[e])[0], rtol=1e-12, atol=1e-12)
    # the members are drawn independently, not copies of each other
    assert not np.array_equal(params["W0"][0], params["W0"][1])


def test_ensemble_parameter_gradients_are_per_member():
    # Member e's parameter gradient is the plain gradient of member e's own output.
    rng = np.random.default_rng(4)
    params = nn.init_mlp(rng, (3, 5, 2), ensemble=2, dtype=np.float64)
    x = rng.standard_normal((4, 3))
    dy = rng.standard_normal((2, 4, 2))
    _, cache = nn.forward(params, x)
    dx, grads = nn.backward(params, cache, dy)
    dx_sum = np.zeros_like(x)
    for e in range(2):
        plain = member(params, e)
        _, c = nn.forward(plain, x)
        dxe, ge = nn.backward(plain, c, dy[e])
        dx_sum += dxe
        for k in params:
            np.testing.assert_allclose(grads[k][e].reshape(-1), ge[k].reshape(-1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dx, dx_sum, rtol=1e-12, atol=1e-12)  # a shared input sums the members


# ---------------------------------------------------------------------------
# Initialisation (PyTorch nn.Linear default)


@pytest.mark.parametrize("ensemble", [None, 3])
def test_init_shapes_and_bounds(ensemble):
    sizes = (3, 7, 5, 2)
    params = nn.init_mlp(np.random.default_rng(5), sizes, ensemble=ensemble)
    assert sorted(params) == ["W0", "W1", "W2", "b0", "b1", "b2"]
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        W, b = params[f"W{i}"], params[f"b{i}"]
        if ensemble is None:
            assert W.shape == (fan_in, fan_out) and b.shape == (fan_out,)
        else:
            assert W.shape == (ensemble, fan_in, fan_out) and b.shape == (ensemble, 1, fan_out)
        bound = 1.0 / math.sqrt(fan_in)
        assert np.all(np.abs(W) <= bound) and np.all(np.abs(b) <= bound)
    assert nn.num_layers(params) == 3
    assert nn.layer_sizes(params) == sizes


def test_init_bound_uses_fan_in_for_weights_and_biases():
    rng = np.random.default_rng(6)
    wide = nn.init_mlp(rng, (1, 20000))  # fan_in 1: bound 1, although fan_out is huge
    assert 0.99 < np.abs(wide["W0"]).max() <= 1.0
    assert 0.99 < np.abs(wide["b0"]).max() <= 1.0
    deep = nn.init_mlp(rng, (400, 3000))  # bound 0.05
    assert 0.0499 < np.abs(deep["W0"]).max() <= 0.05
    assert 0.049 < np.abs(deep["b0"]).max() <= 0.05


def test_init_is_uniform_on_a_big_layer():
    W = nn.init_mlp(np.random.default_rng(7), (400, 300), dtype=np.float64)["W0"].ravel()
    bound = 1.0 / 20.0
    assert W.size == 120000
    # std of U(-b, b) is b / sqrt(3); the relative standard error of the sample std is ~0.13% here
    assert abs(W.std() / (bound / math.sqrt(3.0)) - 1.0) < 0.01
    assert abs(W.mean()) < 5 * bound / math.sqrt(3.0 * W.size)
    counts, _ = np.histogram(W, bins=10, range=(-bound, bound))
    np.testing.assert_allclose(counts / W.size, 0.1, atol=0.005)  # SE of each bin fraction ~0.0009


def test_init_same_seed_same_params_different_seed_different():
    a = nn.init_mlp(np.random.default_rng(8), (4, 6, 2), ensemble=2)
    b = nn.init_mlp(np.random.default_rng(8), (4, 6, 2), ensemble=2)
    c = nn.init_mlp(np.random.default_rng(9), (4, 6, 2), ensemble=2)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert any(not np.array_equal(a[k], c[k]) for k in a)


def test_init_dtype_default_float32_and_float64_works():
    p32 = nn.init_mlp(np.random.default_rng(10), (3, 4, 2))
    assert all(v.dtype == np.float32 for v in p32.values())
    y32, _ = nn.forward(p32, np.ones((2, 3), dtype=np.float32))
    assert y32.dtype == np.float32  # the networks stay float32 (docs/maths.md §6)

    p64 = nn.init_mlp(np.random.default_rng(10), (3, 4, 2), dtype=np.float64)
    assert all(v.dtype == np.float64 for v in p64.values())
    x = np.linspace(-1, 1, 6).reshape(2, 3)
    y64, cache = nn.forward(p64, x)
    assert y64.dtype == np.float64
    dx, grads = nn.backward(p64, cache, np.ones_like(y64))
    assert dx.dtype == np.float64 and all(g.dtype == np.float64 for g in grads.values())
    # same draws, so float32 is the rounded float64 network
    for k in p64:
        np.testing.assert_array_equal(p32[k], p64[k].astype(np.float32))


def test_fanin_init_is_he_uniform_with_gain_sqrt2_before_a_relu_and_1_on_the_output():
    """The authors' scheme: weights U(+-gain sqrt(3 / fan_in)), so std gain / sqrt(fan_in); biases as torch's."""
    sizes = (400, 300, 200)
    params = nn.init_mlp(np.random.default_rng(11), sizes, dtype=np.float64, scheme="fanin")
    for i, gain in ((0, math.sqrt(2.0)), (1, 1.0)):  # layer 0 feeds a ReLU, layer 1 is the linear output
        W, fan_in = params[f"W{i}"].ravel(), sizes[i]
        bound = gain * math.sqrt(3.0 / fan_in)
        assert np.abs(W).max() <= bound and np.abs(W).max() > 0.999 * bound
        assert abs(W.std() / (gain / math.sqrt(fan_in)) - 1.0) < 0.01  # relative SE of the std ~0.15% here
        counts, _ = np.histogram(W, bins=10, range=(-bound, bound))
        np.testing.assert_allclose(counts / W.size, 0.1, atol=0.006)
        b = params[f"b{i}"]
        assert np.abs(b).max() <= 1.0 / math.sqrt(fan_in) and np.abs(b).max() > 0.9 / math.sqrt(fan_in)


@pytest.mark.parametrize("ensemble", [None, 2])
def test_fanin_init_draws_the_same_uniforms_as_torch_scaled_by_its_bounds(ensemble):
    sizes = (5, 8, 8, 3)
    torch_ = nn.init_mlp(np.random.default_rng(12), sizes, ensemble=ensemble, dtype=np.float64)
    fanin = nn.init_mlp(np.random.default_rng(12), sizes, ensemble=ensemble, dtype=np.float64, scheme="fanin")
    for i in range(3):
        gain = 1.0 if i == 2 else math.sqrt(2.0)
        # U(-b, b) = b (2u - 1): the same u, another b; the widths differ by gain sqrt(3)
        np.testing.assert_allclose(fanin[f"W{i}"], torch_[f"W{i}"] * gain * math.sqrt(3.0), rtol=1e-12)
        np.testing.assert_array_equal(fanin[f"b{i}"], torch_[f"b{i}"])


def test_an_unknown_init_scheme_is_refused():
    with pytest.raises(ValueError, match="unknown initialisation 'xavier': choose one of torch, fanin"):
        nn.init_mlp(np.random.default_rng(0), (3, 2), scheme="xavier")


@pytest.mark.parametrize("sizes", [(3,), (), (3, 0), (0, 2), (2, -1, 2)])
def test_init_rejects_bad_sizes(sizes):
    with pytest.raises(ValueError):
        nn.init_mlp(np.random.default_rng(0), sizes)


# ---------------------------------------------------------------------------
# Adam


def adam_by_hand(p0, grads, lr, beta1, beta2, eps):
    """Textbook Adam (Kingma & Ba, Algorithm 1) on one scalar parameter; the iterates."""
    p, m, v, out = p0, 0.0, 0.0, []
    for t, g in enumerate(grads, start=1):
        m = beta1 * m + (1.0 - beta1) * g
        v = beta2 * v + (1.0 - beta2) * g * g
        m_hat = m / (1.0 - beta1**t)
        v_hat = v / (1.0 - beta2**t)
        p = p - lr * m_hat / (math.sqrt(v_hat) + eps)
        out.append(p)
    return out


@pytest.mark.parametrize("eps", [1e-8, 0.05])  # a large eps checks where eps enters the update
def test_adam_first_steps_match_hand_computation(eps):
    lr, b1, b2 = 0.1, 0.9, 0.999
    params = {"w": np.array([1.0, -2.0]), "b": np.array([[0.5]])}
    steps = [
        {"w": np.array([0.5, -0.03]), "b": np.array([[0.02]])},
        {"w": np.array([-1.0, -0.01]), "b": np.array([[0.04]])},
        {"w": np.array([0.25, 0.02]), "b": np.array([[-0.01]])},
    ]
    opt = nn.Adam(params, lr=lr, beta1=b1, beta2=b2, eps=eps)
    got = []
    for g in steps:
        opt.step(params, g)
        got.append({k: v.copy() for k, v in params.items()})
    assert opt.t == 3
    for name, idx, p0 in (("w", (0,), 1.0), ("w", (1,), -2.0), ("b", (0, 0), 0.5)):
        expected = adam_by_hand(p0, [g[name][idx] for g in steps], lr, b1, b2, eps)
        for t in range(3):
            assert got[t][name][idx] == pytest.approx(expected[t], rel=1e-12, abs=1e-14), (name, idx, t)
    # step 1 by hand: m_hat = g, v_hat = g^2, so p1 = p0 - lr g / (|g| + eps)
    assert got[0]["w"][0] == pytest.approx(1.0 - 0.1 * 0.5 / (0.5 + eps), rel=1e-13)
    assert got[0]["w"][1] == pytest.approx(-2.0 + 0.1 * 0.03 / (0.03 + eps), rel=1e-13)


def test_adam_keeps_float32_params_float32():
    params = nn.init_mlp(np.random.default_rng(11), (3, 4, 2))
    opt = nn.Adam(params)
    grads = {k: np.ones_like(v) for k, v in params.items()}
    ids = {k: id(v) for k, v in params.items()}
    opt.step(params, grads)
    assert all(v.dtype == np.float32 for v in params.values())
    assert ids == {k: id(v) for k, v in params.items()}  # in place


def test_adam_state_dict_round_trip_gives_identical_steps():
    rng = np.random.default_rng(12)
    params = nn.init_mlp(rng, (3, 5, 2), ensemble=2, dtype=np.float64)
    grads_seq = [{k: rng.standard_normal(v.shape) for k, v in params.items()} for _ in range(7)]
    opt = nn.Adam(params, lr=0.01)
    for g in grads_seq[:4]:
        opt.step(params, g)

    buf = io.BytesIO()  # through an .npz, as a checkpoint would
    np.savez(buf, **opt.state_dict())
    buf.seek(0)
    with np.load(buf) as f:
        state = {k: f[k] for k in f.files}

    clone = {k: v.copy() for k, v in params.items()}
    restored = nn.Adam(clone, lr=0.01)
    restored.load_state_dict(state)
    fresh_params = {k: v.copy() for k, v in params.items()}
    fresh = nn.Adam(fresh_params, lr=0.01)
    assert restored.t == 4
    for g in grads_seq[4:]:
        opt.step(params, g)
        restored.step(clone, g)
        fresh.step(fresh_params, g)
    for k in params:
        np.testing.assert_array_equal(clone[k], params[k])
    # the moments matter: an optimizer without the loaded state takes other steps
    assert any(not np.allclose(fresh_params[k], params[k], rtol=1e-6, atol=0) for k in params)


def test_adam_load_state_dict_rejects_mismatched_state():
    params = nn.init_mlp(np.random.default_rng(13), (3, 4, 2))
    state = nn.Adam(params).state_dict()
    other = nn.Adam(nn.init_mlp(np.random.default_rng(13), (3, 5, 2)))
    with pytest.raises(ValueError):
        other.load_state_dict(state)  # shapes differ
    deeper = nn.Adam(nn.init_mlp(np.random.default_rng(13), (3, 4, 4, 2)))
    with pytest.raises(ValueError):
        deeper.load_state_dict(state)  # keys differ


def test_adam_minimizes_a_quadratic():
    target = np.array([0.7, -1.3, 2.0, 0.0])
    curvature = np.array([1.0, 10.0, 0.1, 3.0])
    params = {"x": np.zeros(4)}

    def loss(x):
        return 0.5 * float(np.sum(curvature * (x - target) ** 2))

    opt = nn.Adam(params, lr=0.05)
    start = loss(params["x"])
    for t in range(3000):
        lr_scale = 1.0 if t < 2000 else 0.1
        opt.lr = 0.05 * lr_scale
        opt.step(params, {"x": curvature * (params["x"] - target)})
    assert loss(params["x"]) < 1e-6 * start
    np.testing.assert_allclose(params["x"], target, atol=1e-3)


# ---------------------------------------------------------------------------
# Polyak averaging and flat dicts


@pytest.mark.parametrize("tau", [0.005, 0.3, 1.0, 0.0])
def test_polyak_update_formula_in_place(tau):
    rng = np.random.default_rng(14)
    target = {"W0": rng.standard_normal((3, 2)), "b0": rng.standard_normal(2)}
    online = {"W0": rng.standard_normal((3, 2)), "b0": rng.standard_normal(2)}
    before = {k: v.copy() for k, v in target.items()}
    online_before = {k: v.copy() for k, v in online.items()}
    ids = {k: id(v) for k, v in target.items()}
    nn.polyak_update(target, online, tau)
    for k in target:
        for idx in np.ndindex(target[k].shape):
            expected = tau * online_before[k][idx] + (1.0 - tau) * before[k][idx]
            assert target[k][idx] == pytest.approx(expected, rel=1e-14, abs=1e-15)
        np.testing.assert_array_equal(online[k], online_before[k])
    assert ids == {k: id(v) for k, v in target.items()}


def test_polyak_update_keeps_float32_and_converges():
    target = {"W": np.zeros(3, dtype=np.float32)}
    online = {"W": np.array([1.0, -2.0, 4.0], dtype=np.float32)}
    for _ in range(200):
        nn.polyak_update(target, online, 0.05)
    assert target["W"].dtype == np.float32
    np.testing.assert_allclose(target["W"], online["W"] * (1 - 0.95**200), rtol=1e-4)


def test_flatten_unflatten_round_trip():
    arrays = {"W0": np.arange(6.0).reshape(2, 3), "b0": np.array([1.0, 2.0])}
    flat = nn.flatten("actor", arrays)
    assert sorted(flat) == ["actor/W0", "actor/b0"]
    back = nn.unflatten("actor", flat)
    assert sorted(back) == sorted(arrays)
    for k in arrays:
        np.testing.assert_array_equal(back[k], arrays[k])
    back["W0"][0, 0] = 99.0  # copies, not views
    assert arrays["W0"][0, 0] == 0.0


def test_flatten_unflatten_nested_prefixes():
    params = nn.init_mlp(np.random.default_rng(15), (3, 4, 2))
    opt = nn.Adam(params)
    opt.step(params, {k: np.ones_like(v) for k, v in params.items()})
    flat = {**nn.flatten("actor", params), **nn.flatten("actor_opt", opt.state_dict())}
    assert "actor_opt/m/W0" in flat and "actor_opt/v/b1" in flat and "actor_opt/t" in flat
    state = nn.unflatten("actor_opt", flat)
    assert sorted(state) == sorted(["t"] + [f"m/{k}" for k in params] + [f"v/{k}" for k in params])
    m = nn.unflatten("m", state)
    for k in params:
        np.testing.assert_array_equal(m[k], opt.m[k])
    # "actor/" must not capture "actor_opt/..."
    assert sorted(nn.unflatten("actor", flat)) == sorted(params)
    assert nn.unflatten("critic", flat) == {}


@pytest.mark.parametrize("sizes", [(4, 6, 1), (3, 5, 4, 2)])
def test_backward_input_selected_matches_the_masked_full_backward(sizes):
    """One member per row: the same dx as a full backward whose other member gets a zero gradient."""
    rng = np.random.default_rng(11)
    params = nn.init_mlp(rng, sizes, ensemble=2, dtype=np.float64)
    x = rng.normal(size=(9, sizes[0]))
    _, cache = nn.forward(params, x)
    member = rng.integers(2, size=9)
    member[:2] = [0, 1]  # both members in use
    dy = rng.normal(size=(9, sizes[-1]))
    dy_full = np.zeros((2, 9, sizes[-1]))
    dy_full[member, np.arange(9)] = dy
    expected, _ = nn.backward(params, cache, dy_full, param_grads=False)
    np.testing.assert_allclose(nn.backward_input_selected(params, cache, member, dy), expected, rtol=1e-12, atol=1e-14)

    # and against finite differences of sum(dy * y[member, row])
    def loss(xv):
        y, _ = nn.forward(params, xv)
        return float(np.sum(dy * y[member, np.arange(9)]))

    np.testing.assert_allclose(
        nn.backward_input_selected(params, cache, member, dy), numerical_grad(loss, x), rtol=1e-6, atol=1e-8
    )


def test_backward_without_input_grad_skips_dx_only():
    rng = np.random.default_rng(12)
    params = nn.init_mlp(rng, (3, 5, 2), ensemble=2, dtype=np.float64)
    x = rng.normal(size=(4, 3))
    y, cache = nn.forward(params, x)
    dy = rng.normal(size=y.shape)
    dx, grads = nn.backward(params, cache, dy)
    none, grads_no_dx = nn.backward(params, cache, dy, input_grad=False)
    assert none is None and dx.shape == x.shape
    assert grads.keys() == grads_no_dx.keys()
    for k in grads:
        np.testing.assert_array_equal(grads[k], grads_no_dx[k])
