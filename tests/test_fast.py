"""The optional fast loops (fast.py, numba) against the NumPy code they replace, bit for bit."""

import os
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

from aced_cli import fast, ged, nn
from aced_cli.benchmark import bench
from aced_cli.training import runtime
from aced_cli.training.config import TrainConfig

needs_numba = pytest.mark.skipif(not fast.available(), reason="numba is not installed (aced-cli[fast])")
LOOPS = ("adam", "bias_relu", "relu_backward_rows", "polyak", "power_pairs")


@pytest.fixture
def calls(monkeypatch):
    """Counts the calls of each compiled loop, switched on for the test (these are the loops'
    own tests: they run under ACED_NUMBA=0 too, wherever numba is installed)."""
    count = Counter()
    with fast.use(True):
        loaded = fast.get()
        for name in LOOPS:
            fn = getattr(loaded, name)

            def spy(*args, _fn=fn, _name=name):
                count[_name] += 1
                return _fn(*args)

            monkeypatch.setattr(loaded, name, spy)
        yield count


def both(fn, *arrays):
    """fn on copies of ``arrays`` with the fast loops on, then off: the two lists of (modified) copies."""
    out = []
    for on in (True, False):
        copies = [a.copy() for a in arrays]
        with fast.use(on), np.errstate(all="ignore"):  # the huge values overflow, alike in both
            fn(*copies)
        out.append(copies)
    return out


def assert_same_bits(fused, reference):
    for f, r in zip(fused, reference):
        assert f.dtype == r.dtype and f.shape == r.shape
        np.testing.assert_array_equal(f, r)  # NaN in the same places
        np.testing.assert_array_equal(np.signbit(f), np.signbit(r))  # -0 where NumPy gives -0


def awkward(rng, shape):
    """float32 values with zeros of both signs, NaN, huge and tiny magnitudes mixed in."""
    x = rng.standard_normal(shape).astype(np.float32)
    flat = x.reshape(-1)
    picks = rng.choice(flat.size, size=6 * (flat.size // 20), replace=False).reshape(6, -1)
    flat[picks[0]], flat[picks[1]], flat[picks[2]] = 0.0, -0.0, np.nan
    flat[picks[3]], flat[picks[4]], flat[picks[5]] = 3e38, 1e-39, -1e-30
    return x


@needs_numba
@pytest.mark.parametrize("shape", [(37, 19), (2, 37, 19)])
def test_bias_relu_matches_numpy(calls, shape):
    rng = np.random.default_rng(0)
    y = awkward(rng, shape)
    b = rng.standard_normal((shape[0], 1, shape[-1]) if len(shape) == 3 else shape[-1:]).astype(np.float32)
    y.reshape(-1, shape[-1])[:5] = -b.reshape(-1, shape[-1])[0]  # rows where y + b is exactly 0
    fused, ref = both(nn.bias_relu, y, b)
    assert calls["bias_relu"] == 1
    assert_same_bits(fused, ref)


@needs_numba
def test_relu_backward_of_selected_rows_matches_numpy(calls):
    rng = np.random.default_rng(2)
    h = awkward(rng, (50, 17))
    rows = np.flatnonzero(rng.random(50) < 0.4)
    d = awkward(rng, (rows.size, 17))
    fused, ref = both(lambda h_, d_: nn.relu_backward_rows(h_, rows, d_), h, d)
    assert calls["relu_backward_rows"] == 1
    assert_same_bits(fused, ref)


@needs_numba
@pytest.mark.parametrize("selected", [False, True], ids=["all rows", "selected rows"])
def test_one_output_ensemble_backward_matches_numpy(calls, selected):
    """A critic pair's backward (all rows) and its per-member input gradient (selected rows)."""
    rng = np.random.default_rng(8)
    params = nn.init_mlp(rng, (7, 21, 13, 1), ensemble=2)
    x = awkward(rng, (40, 7))
    member = (rng.random(40) < 0.5).astype(np.intp)
    out = []
    for on in (True, False):
        with fast.use(on), np.errstate(all="ignore"):
            y, cache = nn.forward(params, x)
            dy = awkward(np.random.default_rng(9), (40, 1))
            if selected:
                out.append([y, nn.backward_input_selected(params, cache, member, dy)])
            else:
                dx, grads = nn.backward(params, cache, np.stack([dy, dy]))
                out.append([y, dx, *grads.values()])
    assert calls["bias_relu"] == 2 and calls["relu_backward_rows"] == (4 if selected else 0)
    assert_same_bits(*out)


@needs_numba
def test_adam_matches_numpy_over_many_steps(calls):
    """Ensemble weights, biases, a vector and a float64 scalar (which always takes the NumPy path)."""
    shapes = {"W": (2, 14, 9), "b": (2, 1, 9), "v": (9,)}
    runs = []
    for on in (True, False):
        params = {k: np.random.default_rng(4).standard_normal(s).astype(np.float32) for k, s in shapes.items()}
        params["log_alpha"] = np.zeros(1)
        opt = nn.Adam(params, lr=1e-3)
        grad_rng = np.random.default_rng(5)
        with fast.use(on):
            for step in range(60):
                grads = {
                    k: (grad_rng.standard_normal(p.shape) * 10.0 ** grad_rng.integers(-8, 3)).astype(p.dtype)
                    for k, p in params.items()
                }
                if step % 7 == 0:
                    grads["W"][0] = 0.0  # dead units: moments decay towards zero
                opt.step(params, grads)
        runs.append([*params.values(), *opt.m.values(), *opt.v.values()])
    assert calls["adam"] == 60 * 3  # the float64 log alpha is not fused
    assert_same_bits(*runs)


@needs_numba
def test_polyak_matches_numpy(calls):
    rng = np.random.default_rng(6)
    target = {"W": rng.standard_normal((2, 8, 5)).astype(np.float32), "b": rng.standard_normal(5).astype(np.float32)}
    online = {k: rng.standard_normal(v.shape).astype(np.float32) for k, v in target.items()}
    runs = []
    for on in (True, False):
        t = {k: v.copy() for k, v in target.items()}
        with fast.use(on):
            for _ in range(25):
                nn.polyak_update(t, online, 0.005)
        runs.append(list(t.values()))
    assert calls["polyak"] == 25 * 2
    assert_same_bits(*runs)


@needs_numba
@pytest.mark.parametrize(
    "overrides",
    [
        dict(policy="dm"),
        dict(policy="sg"),
        dict(policy="nn"),
        dict(policy="gm"),
        dict(policy="sg", reg="entropy"),
        dict(policy="sg", n_samples=8, n_q=2),
    ],
    ids=["dm", "sg", "nn", "gm", "sac", "sg-n8-nq2"],
)
def test_whole_updates_are_bit_identical_with_and_without_the_fast_loops(calls, overrides):
    """Same seed, same run, numba or not: every array of the agent after 8 full-size updates."""
    config = TrainConfig(**overrides)
    states = []
    for on in (True, False):
        with fast.use(on):
            agent, batches, rng = bench.algorithm_and_batches(config, 11, 3)
            for i in range(8):
                agent.update(batches[i % 4], rng)
        states.append(agent.state_dict())
    fused, ref = states
    assert fused.keys() == ref.keys()
    assert_same_bits([fused[k] for k in sorted(fused)], [ref[k] for k in sorted(ref)])
    no_ged = overrides.get("reg") == "entropy"  # SAC has no GED regularizer
    assert all(calls[name] > 0 for name in LOOPS if not (no_ged and name == "power_pairs"))


@needs_numba
@pytest.mark.parametrize("n_samples", [2, 3, 7, 32])
@pytest.mark.parametrize("phi", ["power-0.25", "power-0.5"])
@pytest.mark.parametrize("need_grad", [True, False])
def test_the_power_pair_term_matches_numpy(calls, n_samples, phi, need_grad):
    """The regularizer's value and gradient, with equal samples and samples at the bounds mixed in."""
    rng = np.random.default_rng(9)
    a = np.tanh(2.0 * rng.standard_normal((n_samples, 64, 3))).astype(np.float32)
    a[1, :4] = a[0, :4]  # equal pairs: z = eps
    a[-1, 4:8] = 1.0  # clipped before the uniform term
    a[0, 8, 0] = np.nan  # a diverged action: NaN for its state (alike in both), the others stay finite
    out = []
    for on in (True, False):
        with fast.use(on), np.errstate(invalid="ignore"):
            out.append(ged.regularizer_value_and_grad(a, phi, need_grad=need_grad, dtype=np.float32))
    assert calls["power_pairs"] == 1
    assert np.isnan(out[1][0][8]) and np.isfinite(out[1][0][9:]).all()
    assert_same_bits([out[0][0]], [out[1][0]])
    if need_grad:
        assert_same_bits([out[0][1]], [out[1][1]])
    else:
        assert out[0][1] is None and out[1][1] is None


@needs_numba
@pytest.mark.parametrize(
    "phi, per_dim, dtype",
    [
        ("log", True, np.float32),
        ("power-0.3", True, np.float32),
        ("power-0.25", False, np.float32),
        ("power-0.25", True, np.float64),
    ],
)
def test_other_pair_terms_take_the_numpy_path(calls, phi, per_dim, dtype):
    a = np.tanh(np.random.default_rng(10).standard_normal((4, 8, 2)))
    ged.regularizer_value_and_grad(a, phi, per_dim=per_dim, rng=np.random.default_rng(0), dtype=dtype)
    assert calls["power_pairs"] == 0


@needs_numba
def test_other_arrays_take_the_numpy_path(calls):
    """float64 and non-contiguous arrays are left to NumPy, with the same results as with the fast loops off."""
    rng = np.random.default_rng(7)
    y64, b64 = rng.standard_normal((2, 6, 5)), rng.standard_normal((2, 1, 5))
    h_t = rng.standard_normal((5, 6)).astype(np.float32).T  # a transposed view
    rows = np.array([0, 2, 5], dtype=np.intp)
    d = rng.standard_normal((3, 5)).astype(np.float32)
    y_t = rng.standard_normal((5, 6)).astype(np.float32).T
    b = rng.standard_normal(5).astype(np.float32)
    for fn, arrays in (
        (nn.bias_relu, (y64, b64)),
        (lambda h_, d_: nn.relu_backward_rows(h_, rows, d_), (h_t, d)),
        (nn.bias_relu, (y_t, b)),
    ):
        on, off = [], []
        for out, flag in ((on, True), (off, False)):
            copies = [np.array(a, order="K") if a.flags.c_contiguous else a.copy(order="F") for a in arrays]
            with fast.use(flag):
                fn(*copies)
            out.extend(copies)
        assert_same_bits(on, off)
    assert sum(calls.values()) == 0


def test_without_numba_everything_runs_on_numpy(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # "import numba" now raises ImportError
    monkeypatch.setattr(fast, "_tried", False)
    monkeypatch.setattr(fast, "_loaded", None)
    with fast.use(True):
        assert fast.get() is None and fast.backend() == "numpy" and not fast.available()
        agent, batches, rng = bench.algorithm_and_batches(TrainConfig(hidden=(8, 8), batch_size=16), 3, 1)
        metrics = agent.update(batches[0], rng)
    assert np.isfinite(metrics["q_loss"])


def test_the_environment_switch_turns_the_fast_loops_off():
    code = "from aced_cli import fast; print(fast.backend())"
    env = {**os.environ, fast.ENV_SWITCH: "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "numpy"


def test_runs_record_what_ran_the_elementwise_passes():
    assert runtime.library_versions()["kernels"] == fast.backend()
    assert fast.backend().startswith("numba ") == (fast.available() and fast.enabled())


@needs_numba
def test_bench_times_the_default_update_without_the_fast_loops_too():
    configs = {"dm": TrainConfig(hidden=(8, 8), batch_size=16), "dm numpy": TrainConfig(hidden=(8, 8), batch_size=16)}
    count = Counter()
    real = fast.get

    def counting_get():
        k = real()
        count["on" if k is not None else "off"] += 1
        return k

    with pytest.MonkeyPatch.context() as mp, fast.use(True):
        mp.setattr(fast, "get", counting_get)
        rates = bench.update_rates(configs, 3, 1, updates=2, rounds=1, numpy_only=("dm numpy",))
    assert rates.keys() == configs.keys() and count["on"] > 0 and count["off"] > 0


@needs_numba
def test_a_numba_that_cannot_compile_warns_and_leaves_numpy(monkeypatch):
    import numba

    def broken(*args, **kwargs):
        raise RuntimeError("no LLVM target for this CPU")

    monkeypatch.setattr(numba, "njit", broken)
    monkeypatch.setattr(fast, "_tried", False)
    monkeypatch.setattr(fast, "_loaded", None)
    with fast.use(True), pytest.warns(RuntimeWarning, match="could not compile the fused kernels.*no LLVM target"):
        assert fast.get() is None
    assert fast.backend() == "numpy"


def test_float64_work_never_loads_numba():
    """The bandit and the gradient checks run in float64: they must not pay numba's start-up."""
    code = (
        "import sys, numpy as np; from aced_cli import ged, nn\n"
        "p = nn.init_mlp(np.random.default_rng(0), (3, 4, 1), dtype=np.float64)\n"
        "y, cache = nn.forward(p, np.ones((2, 3)))\n"
        "_, grads = nn.backward(p, cache, np.ones((2, 1)))\n"
        "nn.Adam(p).step(p, grads); nn.polyak_update(p, grads, 0.5)\n"
        "ged.regularizer_value_and_grad(np.zeros((4, 2, 1)), 'power-0.25')\n"
        "print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_an_environment_switch_neither_on_nor_off_is_said_and_read_as_on(tmp_path):
    args = ["sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--dry-run", "--out"]
    proc = subprocess.run(
        [sys.executable, "-m", "aced_cli", *args, str(tmp_path / "sw")],
        env={**os.environ, fast.ENV_SWITCH: "maybe"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0 and "Pendulum-v1/sac/s0" in proc.stdout
    assert proc.stderr == (
        "aced: warning: ACED_NUMBA=maybe is neither off (0, false, no, off) nor on (1, true, yes, on): "
        "read as on, the numba kernels running where numba is installed\n"
    )
    code = "from aced_cli import fast; print(fast.enabled())"
    for value, on in (("maybe", True), ("Off", False), (" yes ", True)):
        env = {**os.environ, fast.ENV_SWITCH: value}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.strip() == str(on)
