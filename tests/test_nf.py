"""The normalizing-flow policy (nf): radial blocks against finite differences and a written-out
Jacobian, the density against histograms of its own samples, invertibility for any raw values."""

import numpy as np
import pytest
from helpers import assert_grads_close, fd_param_grads, numerical_grad

from aced_cli.agent import actors, flows

HIDDEN = (5, 4)


def nf_setup(obs_dim, act_dim, seed, strong=True):
    actor = actors.make_actor("nf", obs_dim, act_dim, hidden=HIDDEN, dtype=np.float64)
    rng = np.random.default_rng(seed)
    params = actor.init(rng)
    if strong:  # away from the identity of the init: beta of both signs, z0 near the samples
        for k in range(actor.blocks):
            params[f"flow{k}_alpha"][:] = rng.normal(0.0, 1.0, 1)
            params[f"flow{k}_beta"][:] = rng.normal(0.0, 1.5, 1)
            params[f"flow{k}_z0"][:] = rng.normal(0.0, 0.5, act_dim)
    return actor, params, rng


@pytest.mark.parametrize("n", [1, 2, 3])
def test_radial_log_det_is_the_log_det_of_the_jacobian(n):
    rng = np.random.default_rng(n)
    z0, alpha, beta = flows.radial_params(rng.normal(size=n), rng.normal(size=1), rng.normal(size=1))
    for _ in range(5):
        x = rng.normal(size=n)
        y, cache = flows.radial_forward(x[None], z0, alpha, beta)
        log_det = flows.radial_log_det(cache, alpha, beta)
        jac = np.stack(
            [
                numerical_grad(lambda v, i=i: flows.radial_forward(v[None], z0, alpha, beta)[0][0, i], x)
                for i in range(n)
            ]
        )
        assert log_det[0] == pytest.approx(np.log(abs(np.linalg.det(jac))), abs=1e-6)


def test_radial_blocks_are_invertible_for_any_raw_values():
    """For beta > -alpha, r -> r (1 + beta h(r)) is strictly increasing: no two inputs on a ray meet."""
    rng = np.random.default_rng(0)
    for alpha_raw, beta_raw in [(-8.0, -8.0), (8.0, -8.0), (-8.0, 8.0), (0.0, -30.0), (3.0, 0.0)]:
        z0, alpha, beta = flows.radial_params(np.zeros(2), np.array([alpha_raw]), np.array([beta_raw]))
        assert alpha > 0 and beta > -alpha
        radii = np.linspace(0.0, 20.0, 20001)[:, None]
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        y, cache = flows.radial_forward(radii * direction, z0, alpha, beta)
        log_det = flows.radial_log_det(cache, alpha, beta)
        assert np.all(np.diff(np.linalg.norm(y, axis=1)) > 0) and np.all(np.isfinite(log_det))


@pytest.mark.parametrize("seed,n_samples,batch,obs_dim,act_dim", [(0, 1, 1, 1, 1), (1, 3, 2, 3, 2), (2, 4, 3, 2, 3)])
def test_backward_with_and_without_d_logp_matches_finite_differences(seed, n_samples, batch, obs_dim, act_dim):
    actor, params, rng = nf_setup(obs_dim, act_dim, seed)
    obs = rng.normal(size=(batch, obs_dim))
    W = rng.normal(size=(n_samples, batch, act_dim))
    V = rng.normal(size=(n_samples, batch))

    def loss(with_logp):
        a, c = actor.sample(params, obs, n_samples, np.random.default_rng(7))
        return np.sum(W * a) + (np.sum(V * actor.log_prob(c)) if with_logp else 0.0)

    _, cache = actor.sample(params, obs, n_samples, np.random.default_rng(7))
    for with_logp in (True, False):
        analytic = actor.backward(params, cache, W, V if with_logp else None)
        numeric = fd_param_grads(lambda: loss(with_logp), params)
        assert_grads_close(analytic, numeric, rtol=1e-5, atol=1e-7)
        # every block's parameters matter here (the check is not vacuous)
        for k in range(actor.blocks):
            assert np.abs(numeric[f"flow{k}_z0"]).max() > 1e-4 and abs(numeric[f"flow{k}_beta"][0]) > 1e-4


def radial_inverse(y, z0, alpha, beta):
    """x with radial_forward(x) = y, written out: along the ray from z0, ||y - z0|| = r (1 + beta / (alpha + r)),
    a quadratic in r = ||x - z0|| with one non-negative root."""
    d = y - z0
    ry = np.linalg.norm(d, axis=-1, keepdims=True)
    b = alpha + beta - ry
    r = (-b + np.sqrt(b * b + 4.0 * ry * alpha)) / 2.0
    return z0 + d * (r / np.maximum(ry, 1e-300))


def reference_log_density(actor, params, obs, a, log_dets=True):
    """log q(a) for one state from the action alone: arctanh, the blocks inverted, the Gaussian."""
    out = actors.nn.forward(params, obs)[0]
    mu, log_std = out[0, : actor.act_dim], np.clip(out[0, actor.act_dim :], -20, 2)
    x = np.arctanh(a)
    log_q = -np.log(1.0 - a * a).sum(axis=-1)
    for k in reversed(range(actor.blocks)):
        z0, alpha, beta = flows.radial_params(params[f"flow{k}_z0"], params[f"flow{k}_alpha"], params[f"flow{k}_beta"])
        x = radial_inverse(x, z0, alpha, beta)
        log_q -= flows.radial_log_det(flows.radial_forward(x, z0, alpha, beta)[1], alpha, beta) if log_dets else 0.0
    gauss = -0.5 * ((x - mu) / np.exp(log_std)) ** 2 - log_std - 0.5 * np.log(2 * np.pi)
    return log_q + gauss.sum(axis=-1), x


@pytest.mark.parametrize("act_dim", [1, 2, 3])
def test_log_prob_is_the_density_through_the_inverse_flow(act_dim):
    actor, params, rng = nf_setup(2, act_dim, seed=act_dim)
    obs = rng.normal(size=(1, 2))
    a, cache = actor.sample(params, obs, 200, rng)
    expected, x0 = reference_log_density(actor, params, obs, a[:, 0])
    np.testing.assert_allclose(x0, cache["pre_flow"][:, 0], atol=1e-6)  # the inverse is right
    np.testing.assert_allclose(actor.log_prob(cache)[:, 0], expected, atol=1e-6)


@pytest.mark.parametrize("act_dim,bins", [(1, 40), (2, 16)])
def test_the_density_is_the_density_of_the_samples(act_dim, bins):
    """Histogram of 400k samples against the density integrated over each bin (a sub-grid of midpoints)."""
    actor, params, rng = nf_setup(2, act_dim, seed=3 + act_dim)
    obs = rng.normal(size=(1, 2))
    a, cache = actor.sample(params, obs, 400_000, rng)
    edges = np.linspace(-1, 1, bins + 1)
    counts, _ = np.histogramdd(a[:, 0], bins=[edges] * act_dim)
    sub = 8  # midpoints per bin and dimension
    mids = -1 + (np.arange(bins * sub) + 0.5) * (2.0 / (bins * sub))
    grid = np.stack(np.meshgrid(*[mids] * act_dim, indexing="ij"), axis=-1).reshape(-1, act_dim)
    q = np.exp(reference_log_density(actor, params, obs, grid)[0]).reshape((bins * sub,) * act_dim)
    cell = (2.0 / (bins * sub)) ** act_dim
    full = counts > 2000
    assert full.sum() >= (15 if act_dim == 1 else 40)
    assert q.sum() * cell == pytest.approx(1.0, abs=0.01)  # a density: it integrates to one over the box

    def off(density):  # counts beyond 4 binomial standard deviations (plus 1% for the midpoint rule)
        m = density.reshape(sum(((bins, sub),) * act_dim, ())).sum(axis=tuple(range(1, 2 * act_dim, 2))) * cell
        expected = a.shape[0] * m[full]
        return np.sum(np.abs(counts[full] - expected) > 4 * np.sqrt(expected) + 0.01 * expected)

    assert off(q) == 0
    # not a loose check: the density without the blocks' log-determinants fails it in many bins
    wrong = np.exp(reference_log_density(actor, params, obs, grid, log_dets=False)[0])
    assert off(wrong) >= 5


def test_init_is_the_squashed_gaussian_and_mode_follows_the_flow():
    nf, params, rng = nf_setup(3, 2, seed=0, strong=False)
    sg = actors.make_actor("sg", 3, 2, hidden=HIDDEN, dtype=np.float64)
    obs = rng.normal(size=(4, 3))
    mlp = {k: v for k, v in params.items() if not k.startswith("flow")}
    a_nf, c_nf = nf.sample(params, obs, 3, np.random.default_rng(1))
    a_sg, c_sg = sg.sample(mlp, obs, 3, np.random.default_rng(1))
    np.testing.assert_allclose(a_nf, a_sg, atol=1e-12)  # beta = 0: every block is the identity
    np.testing.assert_allclose(nf.log_prob(c_nf), sg.log_prob(c_sg), atol=1e-9)
    np.testing.assert_allclose(nf.mode(params, obs), sg.mode(mlp, obs), atol=1e-12)
    nf, params, rng = nf_setup(3, 2, seed=0)
    mu = sg.mode(mlp, obs)  # tanh(mu): the flow moves it
    assert np.abs(nf.mode(params, obs) - mu).max() > 1e-3


# ---------------------------------------------------------------------------
# Runs: nf and the settings --joint, --atoms, --noise-dim through train, checkpoints, eval and resume

from aced_cli.cli import main  # noqa: E402
from aced_cli.training.checkpoint import load_npz, load_policy, save_npz  # noqa: E402

TINY = (
    "--env Pendulum-v1 --steps 400 --learning-starts 200 --eval-every "
    "200 --eval-episodes 1 --hidden 16,16 --batch-size 32 --quiet"
).split()


@pytest.mark.parametrize(
    "flags, saved, check",
    [
        (["--policy", "nf"], {"policy": "nf"}, lambda a: a["actor/flow3_beta"].shape == (1,)),
        (["--policy", "nf", "--reg", "entropy"], {"policy": "nf", "reg": "entropy"}, lambda a: "actor/flow0_z0" in a),
        (["--atoms", "4"], {"atoms": 4}, lambda a: a["actor/W2"].shape == (16, 4)),
        (["--policy", "gm", "--noise-dim", "5"], {"noise_dim": 5}, lambda a: a["actor/W0"].shape == (3 + 5, 16)),
        (["--joint", "--joint-samples", "4"], {"joint": True, "joint_samples": 4}, lambda a: True),
    ],
    ids=["nf", "sac-nf", "atoms", "noise-dim", "joint"],
)
def test_a_setting_is_saved_and_rebuilt_by_eval_and_resume(flags, saved, check, tmp_path, capsys):
    import json

    run = tmp_path / "run"
    assert main(["train", *TINY, *flags, "--out", str(run)]) == 0
    arrays, meta = load_npz(run / "checkpoint.npz")
    assert check(arrays)
    config = json.loads((run / "config.json").read_text())["config"]
    assert {k: config[k] for k in saved} == saved and config == meta["config"]
    assert main(["eval", str(run / "best.npz"), "--episodes", "1", "--json"]) == 0
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--steps", "450", "--quiet"]) == 0
    assert load_npz(run / "checkpoint.npz")[1]["step"] == 450
    policy = load_policy(run / "checkpoint.npz")
    assert policy(np.zeros(3)).shape == (1,)


def test_a_checkpoint_this_version_cannot_build_is_one_sentence(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--out", str(run)]) == 0
    arrays, meta = load_npz(run / "best.npz")
    save_npz(tmp_path / "newer.npz", arrays, dict(meta, config=dict(meta["config"], flow_blocks=8)))
    save_npz(tmp_path / "unknown.npz", arrays, dict(meta, config=dict(meta["config"], policy="diffusion")))
    capsys.readouterr()
    assert main(["eval", str(tmp_path / "newer.npz")]) == 2
    assert capsys.readouterr().err == (
        f"aced: error: {tmp_path / 'newer.npz'} has settings this version of aced does "
        "not know (flow_blocks); it was written by a newer aced-cli\n"
    )
    assert main(["eval", str(tmp_path / "unknown.npz")]) == 2
    err = capsys.readouterr().err
    assert "holds a run this version of aced cannot build: unknown policy 'diffusion'" in err and err.count("\n") == 1


def test_entropy_needs_a_density_and_joint_a_sample_regularizer(tmp_path, capsys):
    assert main(["train", *TINY, "--reg", "entropy", "--policy", "dm", "--out", str(tmp_path / "a")]) == 2
    assert "needs a density: use it with --policy sg or nf" in capsys.readouterr().err
    assert main(["train", *TINY, "--reg", "entropy", "--policy", "sg", "--joint", "--out", str(tmp_path / "b")]) == 2
    assert "--joint is a form of the ged, internal and gmd regularizers" in capsys.readouterr().err
