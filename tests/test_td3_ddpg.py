"""Tests of aced_cli.agent.deterministic: TD3 and DDPG (Fujimoto et al., 2018), the paper's Figure 2 baselines.

The critic target against a hand computation (own forward of the target networks, the smoothing
noise drawn from a copy of the run's Generator), the deterministic policy gradient against float64
central finite differences of J = -mean_b Q_1(s, mu(s)), the delay against the update counter,
exploration against its formula; then runs: the actor loss a resume logs, the CLI (train, eval, info,
load_policy, warnings and refusals) and the presets.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import dataclasses
import io
import json

import numpy as np
import pytest
from helpers import assert_float32_close, assert_grads_close, fd_param_grads

import aced_cli
from aced_cli import agent as agents
from aced_cli.agent.actors import standard_normal
from aced_cli.agent.buffer import Batch
from aced_cli.cli import main
from aced_cli.results.info import run_facts
from aced_cli.runs.variants import GROUPS, PRESETS, label
from aced_cli.training.checkpoint import load_npz, load_policy
from aced_cli.training.config import DEFAULTS, TrainConfig, canonical, inert_settings
from aced_cli.training.folder import LOOP_COLUMNS
from aced_cli.training.resume import resume

OBS_DIM, ACT_DIM = 3, 2


# ---------------------------------------------------------------------------
# Helpers: an algorithm in float64, a batch, and the networks written out layer by layer


def make(algo="td3", seed=0, **cfg):
    cfg.setdefault("hidden", (6, 5))
    built = agents.make_algorithm(
        TrainConfig(algo=algo, **cfg), OBS_DIM, ACT_DIM, np.random.default_rng(seed), dtype=np.float64
    )
    assert type(built) is agents.ALGORITHMS[algo]
    return built


def make_batch(seed=0, batch=8, terminated=None) -> Batch:
    rng = np.random.default_rng(seed)
    term = (rng.random(batch) < 0.4) if terminated is None else np.asarray(terminated)
    return Batch(
        rng.normal(size=(batch, OBS_DIM)),
        rng.uniform(-1, 1, size=(batch, ACT_DIM)),
        rng.normal(size=batch),
        rng.normal(size=(batch, OBS_DIM)),
        term.astype(np.float64),
    )


def mlp_ref(params, x, member=None):
    """ReLU hidden layers, linear output, from the param dict; ``member`` picks one of a stacked ensemble."""
    n = sum(1 for k in params if k.startswith("W"))
    h = np.asarray(x, dtype=np.float64)
    for i in range(n):
        W, b = params[f"W{i}"], params[f"b{i}"]
        if member is not None:
            W, b = W[member], b[member, 0]
        h = h @ W + b
        if i < n - 1:
            h = np.maximum(h, 0.0)
    return h


def mu_ref(params, obs):
    """The deterministic actor tanh(MLP(s)), (B, n)."""
    return np.tanh(mlp_ref(params, obs))


def q_ref(params, obs, actions):
    """Every critic member at (s, a), (K, B)."""
    x = np.concatenate([obs, actions], axis=1)
    return np.stack([mlp_ref(params, x, member=k)[:, 0] for k in range(params["W0"].shape[0])])


def jiggle(params, rng, scale=0.3):
    """Move every array of a param dict in place: targets that differ from their networks."""
    for v in params.values():
        v += scale * rng.normal(size=v.shape)


def snapshot(algorithm):
    return {name: {k: v.copy() for k, v in p.items()} for name, p in algorithm.networks().items()}


def moved(before, after):
    return {name: any(not np.array_equal(before[name][k], after[name][k]) for k in before[name]) for name in before}


# ---------------------------------------------------------------------------
# The critic target


def test_the_td3_target_is_the_clipped_double_q_of_the_smoothed_target_action():
    """y = r + gamma (1 - d) min_k Qtarget_k(s', clip(mu_target(s') + clip(sigma eps, -c, c), -1, 1)),
    with both clips biting on some entries and not on others."""
    sigma, c, gamma = 0.6, 0.25, 0.9
    td3 = make("td3", seed=1, gamma=gamma, target_policy_noise=sigma, target_noise_clip=c)
    rng = np.random.default_rng(11)
    jiggle(td3.actor_target, rng)
    jiggle(td3.critics.target_params, rng)
    td3.actor_target["b2"] += np.array([2.0, -2.0])  # the target actor near both bounds: the outer clip bites
    batch = make_batch(3, terminated=[1, 0, 0, 1, 0, 0, 0, 1])

    mine, theirs = np.random.default_rng(5), np.random.default_rng(5)
    eps = standard_normal(mine, (8, ACT_DIM), np.float64)
    mu = mu_ref(td3.actor_target, batch.next_obs)
    noise = sigma * eps
    smoothed = mu + np.clip(noise, -c, c)
    a_next = np.clip(smoothed, -1.0, 1.0)
    q_next = q_ref(td3.critics.target_params, batch.next_obs, a_next)
    y_ref = batch.rewards + gamma * (1 - batch.terminated) * q_next.min(axis=0)

    # the clips bite on some entries and not on others; each critic is the minimum on some rows
    assert (np.abs(noise) > c).any() and (np.abs(noise) < c).any()
    assert (np.abs(smoothed) > 1).any() and (np.abs(smoothed) < 1).any()
    assert (q_next[0] < q_next[1]).any() and (q_next[1] < q_next[0]).any()

    before = copy.deepcopy(td3)
    y = td3.critic_target(batch, theirs)
    np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(y[batch.terminated == 1], batch.rewards[batch.terminated == 1])
    assert theirs.bit_generator.state == mine.bit_generator.state  # one (B, n) draw, nothing more
    # the targets matter: the online networks would give another y
    online = q_ref(td3.critics.params, batch.next_obs, mu_ref(td3.actor_params, batch.next_obs))
    assert not np.allclose(batch.rewards + gamma * (1 - batch.terminated) * online.min(axis=0), y_ref)

    # and an update steps both critics towards this y, drawn from the same stream
    expected = copy.deepcopy(before)
    expected.critics.step(batch.obs, batch.actions, y_ref)
    before.update(batch, np.random.default_rng(5))
    for k, v in expected.critics.params.items():
        np.testing.assert_allclose(before.critics.params[k], v, rtol=1e-12, atol=1e-14, err_msg=k)


def test_the_ddpg_target_is_the_one_target_critic_at_the_target_action_and_draws_nothing():
    gamma = 0.9
    # target_policy_noise is TD3's: DDPG must not smooth with it
    ddpg = make("ddpg", seed=2, gamma=gamma, target_policy_noise=0.6, target_noise_clip=0.25)
    rng = np.random.default_rng(12)
    jiggle(ddpg.actor_target, rng)
    jiggle(ddpg.critics.target_params, rng)
    batch = make_batch(4, terminated=[0, 1, 0, 0, 1, 0, 0, 0])
    q_next = q_ref(ddpg.critics.target_params, batch.next_obs, mu_ref(ddpg.actor_target, batch.next_obs))
    assert q_next.shape == (1, 8)
    y_ref = batch.rewards + gamma * (1 - batch.terminated) * q_next[0]

    draws = np.random.default_rng(5)
    state = copy.deepcopy(draws.bit_generator.state)
    y = ddpg.critic_target(batch, draws)
    np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(y[batch.terminated == 1], batch.rewards[batch.terminated == 1])
    assert draws.bit_generator.state == state
    ddpg.update(batch, draws)  # a whole update draws nothing either
    assert draws.bit_generator.state == state


# ---------------------------------------------------------------------------
# The deterministic policy gradient


def applied_actor_grads(algorithm, obs, monkeypatch):
    """The loss of ``actor_step`` and the gradients it hands the actor's Adam (which then does nothing)."""
    captured = {}
    monkeypatch.setattr(algorithm.actor_opt, "step", lambda params, grads: captured.update(copy.deepcopy(grads)))
    loss = algorithm.actor_step(obs)
    monkeypatch.undo()
    return loss, captured


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_the_actor_gradient_is_that_of_minus_the_mean_of_q1_at_mu_by_finite_differences(algo, monkeypatch):
    algorithm = make(algo, seed=3)
    for v in algorithm.critics.params.values():
        v *= 2.5  # a steeper Q: gradients well above the differences' rounding
    jiggle(algorithm.critics.target_params, np.random.default_rng(0))  # the actor follows the online Q_1
    obs = np.random.default_rng(6).normal(size=(5, OBS_DIM))

    def objective():
        return -q_ref(algorithm.critics.params, obs, mu_ref(algorithm.actor_params, obs))[0].mean()

    loss, grads = applied_actor_grads(algorithm, obs, monkeypatch)
    assert loss == pytest.approx(objective(), rel=1e-12)
    numeric = fd_param_grads(objective, algorithm.actor_params)
    assert_grads_close(grads, numeric)
    for k in ("W0", "W1", "W2"):  # every layer carries a gradient
        assert np.abs(numeric[k]).max() > 1e-3, k

    if algo == "td3":  # Q_2 plays no part
        for v in algorithm.critics.params.values():
            v[1] += np.random.default_rng(1).normal(size=v[1].shape)
        loss2, grads2 = applied_actor_grads(algorithm, obs, monkeypatch)
        assert loss2 == loss
        for k in grads:
            np.testing.assert_array_equal(grads2[k], grads[k], err_msg=k)
        for v in algorithm.critics.params.values():  # while Q_1 does
            v[0] += 0.1
        assert not np.allclose(applied_actor_grads(algorithm, obs, monkeypatch)[1]["W0"], grads["W0"])


# ---------------------------------------------------------------------------
# The delay


@pytest.mark.parametrize("algo, delay", [("td3", 2), ("td3", 3), ("ddpg", 2)])
def test_the_actor_and_the_targets_move_every_policy_delay_critic_updates(algo, delay):
    """TD3: the critics at every update, the actor and every target at updates k * delay only;
    DDPG (no delay, whatever --policy-delay says): everything at every update."""
    tau = 0.1
    algorithm = make(algo, seed=4, policy_delay=delay, tau=tau, lr=1e-2)
    rng = np.random.default_rng(0)
    actor_losses = []
    for i in range(1, 3 * delay + 2):
        before = snapshot(algorithm)
        metrics = algorithm.update(make_batch(i), rng)
        after = snapshot(algorithm)
        acts = algo == "ddpg" or i % delay == 0
        assert moved(before, after) == {"actor": acts, "actor_target": acts, "qf": True, "qf_target": acts}, i
        if acts:  # the targets take their Polyak step after the networks' steps
            for name, online in (("actor_target", "actor"), ("qf_target", "qf")):
                for k, v in before[name].items():
                    np.testing.assert_allclose(after[name][k], tau * after[online][k] + (1 - tau) * v, rtol=1e-12)
            actor_losses.append(metrics["actor_loss"])
        # the actor loss comes with the updates that make an actor step only (the loop keeps its last value)
        assert ("actor_loss" in metrics) == acts
        assert algorithm.critics.opt.t == i
        assert algorithm.actor_opt.t == (i if algo == "ddpg" else i // delay)
        state = algorithm.state_dict()
        if algo == "td3":
            assert algorithm.updates.dtype == np.int64 and algorithm.updates.shape == (1,)
            np.testing.assert_array_equal(state["updates"], [i])
        else:
            assert "updates" not in state


def test_a_td3_state_dict_taken_between_actor_steps_keeps_the_phase_of_the_delay():
    batch = make_batch(1)
    a = make("td3", seed=0, policy_delay=2)
    a.update(batch, np.random.default_rng(9))  # one critic update: the next one moves the actor
    b = make("td3", seed=1, policy_delay=2)
    b.load_state_dict(a.state_dict())
    assert b.updates[0] == 1
    before = snapshot(b)
    a.update(batch, np.random.default_rng(3))
    b.update(batch, np.random.default_rng(3))
    assert moved(before, snapshot(b))["actor"]
    for k, v in a.state_dict().items():
        np.testing.assert_array_equal(b.state_dict()[k], v, err_msg=k)
    state = a.state_dict()
    state["updates"] = np.zeros(2, dtype=np.int64)
    with pytest.raises(ValueError, match=r"'updates' has shape \(2,\), expected \(1,\)"):
        b.load_state_dict(state)


# ---------------------------------------------------------------------------
# Exploration


@pytest.mark.parametrize("noise", [0.1, 0.3])
@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_exploration_is_the_clipped_gaussian_around_mu_and_deterministic_is_mu(algo, noise):
    algorithm = make(algo, seed=5, exploration_noise=noise)
    algorithm.actor_params["b2"] += np.array([2.5, -2.5])  # mu near both bounds: the clip bites
    obs = np.random.default_rng(7).normal(size=(16, OBS_DIM))
    mu = mu_ref(algorithm.actor_params, obs)
    assert np.abs(mu).min() > 0.9

    mode = algorithm.act(obs, deterministic=True)
    np.testing.assert_allclose(mode, mu, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(mode, algorithm.actor.mode(algorithm.actor_params, obs))
    np.testing.assert_array_equal(algorithm.act(obs[0], deterministic=True), mode[0])

    mine, theirs = np.random.default_rng(8), np.random.default_rng(8)
    eps = standard_normal(mine, (1, 16, ACT_DIM), np.float64)[0]
    explored = algorithm.act(obs, theirs)
    unclipped = mu + noise * eps
    np.testing.assert_allclose(explored, np.clip(unclipped, -1, 1), rtol=1e-12, atol=1e-14)
    assert theirs.bit_generator.state == mine.bit_generator.state
    assert (np.abs(unclipped) > 1).any() and (np.abs(unclipped) < 1).any()
    assert explored.min() >= -1 and explored.max() <= 1 and (np.abs(explored) == 1).any()
    assert algorithm.act(obs[0], np.random.default_rng(0)).shape == (ACT_DIM,)
    with pytest.raises(ValueError, match="needs rng"):
        algorithm.act(obs)


def test_exploration_in_float32_draws_the_actors_noise():
    """The training loop's dtype: the same formula with the float32 draws of ``standard_normal``."""
    td3 = agents.make_algorithm(TrainConfig(algo="td3", hidden=(6, 5)), OBS_DIM, ACT_DIM, np.random.default_rng(0))
    obs = np.random.default_rng(7).normal(size=(16, OBS_DIM)).astype(np.float32)
    mu = td3.act(obs, deterministic=True)
    assert mu.dtype == np.float32
    assert_float32_close(mu, mu_ref(td3.actor_params, obs))
    eps = standard_normal(np.random.default_rng(8), (1, 16, ACT_DIM), np.float32)[0]
    assert_float32_close(td3.act(obs, np.random.default_rng(8)), np.clip(mu + 0.1 * eps, -1, 1))


# ---------------------------------------------------------------------------
# Resume (half a run resumed is the full run bit for bit: tests/test_algorithms.py)


def test_a_resume_logs_the_last_actor_loss_of_before_the_checkpoint(tmp_path):
    """A delay longer than the evaluation interval: the row after a resume has no actor step of its
    own since the checkpoint, and shows the actor loss the uninterrupted run shows, the one saved."""
    common = dict(
        env="Pendulum-v1", algo="td3", policy_delay=300, learning_starts=100, eval_every=200, seed=3,
        quiet=True, hidden=(16, 16), batch_size=32, eval_episodes=1,
    )  # fmt: skip
    aced_cli.train(steps=800, out=tmp_path / "full", **common)
    aced_cli.train(steps=400, out=tmp_path / "half", **common)
    resume(tmp_path / "half", steps=800, quiet=True)
    rows = {run: list(csv.DictReader(open(tmp_path / run / "progress.csv"))) for run in ("full", "half")}
    # actor steps at updates 300 and 600 (steps 400 and 700): the row at step 600 has the loss of step 400
    assert rows["full"][2]["step"] == "600" and rows["full"][2]["actor_loss"] == rows["full"][1]["actor_loss"] != ""
    assert [r["actor_loss"] for r in rows["half"]] == [r["actor_loss"] for r in rows["full"]]


# ---------------------------------------------------------------------------
# Through the CLI

TINY = (
    "--env Pendulum-v1 --steps 400 --learning-starts 200 --eval-every 200 --eval-episodes 1 "
    "--hidden 16,16 --batch-size 32 --quiet"
).split()
TD3_FLAGS = "--policy-delay 3 --target-policy-noise 0.3 --target-noise-clip 0.4 --exploration-noise 0.2".split()


@pytest.fixture(scope="module")
def td3_run(tmp_path_factory):
    """aced train --algo td3 with its own settings, and --phi and --target-std, which mean nothing for it
    (valid values: a wrong one is refused whichever algorithm reads it)."""
    run = tmp_path_factory.mktemp("td3") / "run"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(
            ["train", "--algo", "td3", "--phi", "log", "--target-std", "0.3", *TD3_FLAGS, *TINY, "--out", str(run)]
        )
    return code, err.getvalue(), run


def test_a_td3_run_saves_its_algorithm_its_settings_and_its_networks(td3_run):
    code, _, run = td3_run
    assert code == 0
    config = json.loads((run / "config.json").read_text())["config"]
    saved = dict(algo="td3", policy_delay=3, target_policy_noise=0.3, target_noise_clip=0.4, exploration_noise=0.2)
    assert {k: config[k] for k in saved} == saved
    arrays, meta = load_npz(run / "checkpoint.npz")
    assert meta["config"] == config
    assert {k.split("/")[0] for k in arrays} == {
        "actor", "actor_target", "qf", "qf_target", "actor_opt", "qf_opt", "updates",
    }  # fmt: skip
    assert arrays["qf/W0"].shape == (2, 3 + 1, 16) and arrays["actor/W2"].shape == (16, 1)
    assert arrays["updates"].dtype == np.int64 and arrays["updates"][0] == arrays["qf_opt/t"] > 0
    assert arrays["actor_opt/t"] == arrays["updates"][0] // 3


def test_a_td3_run_logs_the_loops_columns_and_its_losses(td3_run):
    _, _, run = td3_run
    with open(run / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [*LOOP_COLUMNS, "q_loss", "actor_loss", "steps_per_s"]
    assert [int(r["step"]) for r in rows] == [200, 400]
    assert rows[0]["q_loss"] == rows[0]["actor_loss"] == ""  # no update before learning starts
    assert np.isfinite(float(rows[1]["q_loss"])) and np.isfinite(float(rows[1]["actor_loss"]))


def test_an_aced_setting_given_to_td3_is_one_warning_and_the_run_goes_on(td3_run):
    code, err, _ = td3_run
    assert code == 0
    assert err == "".join(
        f"aced: warning: {flag} is a setting of --algo aced; it means nothing with --algo td3 (ignored)\n"
        for flag in ("--phi", "--target-std")
    )


def test_a_td3_run_is_evaluated_described_and_loaded(td3_run, capsys):
    _, _, run = td3_run
    capsys.readouterr()
    assert main(["eval", str(run / "best.npz"), "--episodes", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["env"] == "Pendulum-v1" and result["episodes"] == 1 and len(result["returns"]) == 1

    assert main(["info", str(run)]) == 0
    assert "td3" in capsys.readouterr().out
    facts = dict(run_facts(run))
    assert facts["variant"].startswith("td3 ") and "phi" not in facts["variant"]
    assert "policy-delay=3" in facts["variant"] and "--algo td3" in facts["settings"]
    assert "--phi" not in facts["settings"] and "--target-std" not in facts["settings"]  # they changed nothing

    policy = load_policy(run / "checkpoint.npz")
    arrays = load_npz(run / "checkpoint.npz")[0]
    obs = np.random.default_rng(0).normal(size=(5, 3))
    assert policy(np.zeros(3)).shape == (1,) and policy(obs).shape == (5, 1)
    actor = {k.split("/")[1]: v for k, v in arrays.items() if k.startswith("actor/")}
    assert_float32_close(policy.normalized(obs), mu_ref(actor, obs))  # the deterministic actor's mu
    assert np.abs(policy(obs)).max() <= 2.0  # Pendulum's torque bound


BAD = [
    (["--algo", "td3", "--policy-delay", "0"], "--policy-delay must be at least 1"),
    (["--algo", "td3", "--exploration-noise", "-1"], "--exploration-noise must be a finite number >= 0"),
    (["--algo", "ddpg", "--exploration-noise", "inf"], "--exploration-noise must be a finite number >= 0"),
    (["--algo", "td3", "--target-noise-clip", "nan"], "--target-noise-clip must be a finite number >= 0"),
    (["--algo", "td3", "--target-policy-noise", "-0.1"], "--target-policy-noise must be a finite number >= 0"),
    (["--algo", "ppo"], "unknown algorithm 'ppo': choose one of aced, td3, ddpg"),
    # a bad value is refused even where the setting would change nothing: it is still wrong
    (["--policy-delay", "0"], "--policy-delay must be at least 1"),
    (["--algo", "ddpg", "--target-noise-clip", "-1"], "--target-noise-clip must be a finite number >= 0"),
    (["--algo", "td3", "--policy", "bogus"], "unknown policy 'bogus'"),
    (["--algo", "td3", "--n", "0"], "--n must be at least 1"),
    (["--algo", "td3", "--target-std", "20"], "--target-std must be in (0, 10]"),
    (["--reg", "entropy", "--policy", "sg", "--phi", "bogus"], "unknown phi 'bogus'"),
]


def test_a_combination_that_only_another_algorithm_forbids_is_not_refused():
    """ACED's pair regularizer needs --n 2 or more; TD3 reads no --n, so --n 1 is inert for it, not wrong."""
    config = dataclasses.replace(PRESETS["td3"].config(), n_samples=1)
    agents.check_settings(config)
    assert "n_samples" in inert_settings(config)
    with pytest.raises(agents.SettingsError, match="^n_samples must be at least 2"):
        agents.check_settings(dataclasses.replace(config, algo="aced"))


@pytest.mark.parametrize("args, message", BAD)
def test_a_bad_value_is_one_sentence_whichever_algorithm_reads_it(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default run folder, if one were made, lands here
    code = main(["train", "--env", "Pendulum-v1", *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("aced: error: ") and err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------
# The presets


def test_the_td3_and_ddpg_presets_are_their_algorithms_and_label_as_such():
    for name in ("td3", "ddpg"):
        config = PRESETS[name].config()
        assert config.algo == name and label(config) == name
        assert name in GROUPS["figure2"]
    # --phi means nothing for TD3: it does not split the variant
    assert label(dataclasses.replace(PRESETS["td3"].config(), phi="log")) == "td3"
    assert "phi" in inert_settings(dataclasses.replace(PRESETS["td3"].config(), phi="log"))
    # a TD3 setting of TD3 does; for ACED, and for DDPG's smoothing, it means nothing
    assert label(dataclasses.replace(PRESETS["td3"].config(), policy_delay=3)) == "td3 policy-delay=3"
    assert label(dataclasses.replace(DEFAULTS, policy_delay=3)) == label(DEFAULTS)
    assert label(dataclasses.replace(PRESETS["ddpg"].config(), target_noise_clip=0.1)) == "ddpg"


def _after_two_updates(config):
    """The state after two updates on fixed batches from one seed: what an inert setting must leave alone."""
    rng = np.random.default_rng(3)
    algorithm = agents.make_algorithm(config, OBS_DIM, ACT_DIM, rng)
    for seed in (1, 2):
        b = make_batch(seed, batch=16)
        algorithm.update(Batch(*(np.asarray(x, dtype=np.float32) for x in b)), rng)
    return algorithm.state_dict()


@pytest.mark.parametrize(
    "algo, name, other",
    [("td3", "phi", "log"), ("td3", "atoms", 4), ("ddpg", "target_policy_noise", 0.6), ("ddpg", "policy_delay", 3)],
)
def test_a_setting_another_algorithm_owns_changes_nothing_the_run_computes(algo, name, other):
    """The oracle for inert_settings: the same seed with either value gives the same arrays after two updates."""
    given = dataclasses.replace(DEFAULTS, algo=algo, hidden=(8, 8), batch_size=16)
    changed = dataclasses.replace(given, **{name: other})
    assert name in inert_settings(changed) and canonical(changed) == canonical(given)

    a, b = _after_two_updates(given), _after_two_updates(changed)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), name


# ---------------------------------------------------------------------------
# Values no run can use, from the command line or a checkpoint


@pytest.mark.parametrize(
    "args, message",
    [
        (["--policy-delay", "100000000000000000000"], "--policy-delay must be at most 9,223,372,036,854,775,807"),
        (["--target-policy-noise", "1e300"], "--target-policy-noise must be at most 1,000"),
        (["--target-noise-clip", "1e308"], "--target-noise-clip must be at most 1,000"),
        (["--exploration-noise", "1e300"], "--exploration-noise must be at most 1,000"),
    ],
)
def test_a_td3_value_beyond_any_run_is_one_sentence_before_the_run(args, message, tmp_path, capsys):
    """1e20 overflowed the delay's counter inside the first update; 1e300 leaked numpy's overflow warning."""
    code = main(["train", "--algo", "td3", *args, *TINY, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("aced: error: ") and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "run").exists()


def _damaged_copy(td3_run, tmp_path, damage) -> tuple:
    """A copy of the TD3 run whose checkpoint.npz ``damage(arrays, meta)`` edited."""
    import shutil

    from aced_cli.training.checkpoint import save_npz

    run = tmp_path / "run"
    shutil.copytree(td3_run[2], run)
    arrays, meta = load_npz(run / "checkpoint.npz")
    damage(arrays, meta)
    save_npz(run / "checkpoint.npz", arrays, meta)
    return run, meta["step"]


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("target_noise_clip", "abc", 'has unreadable settings: the setting "target_noise_clip" is "abc", not a number'),
        ("policy_delay", 2.5, 'the setting "policy_delay" is 2.5, not a whole number'),
        ("policy_delay", 10**20, "cannot build: --policy-delay must be at most 9,223,372,036,854,775,807"),
        ("policy_delay", 0, "cannot build: --policy-delay must be at least 1"),
        ("target_policy_noise", 1e300, "cannot build: --target-policy-noise must be at most 1,000"),
        ("algo", "ppo", "cannot build: unknown algorithm 'ppo'"),
    ],
)
def test_a_checkpoint_setting_no_run_can_use_is_one_sentence_naming_the_file(
    key, value, message, td3_run, tmp_path, capsys
):
    run, step = _damaged_copy(td3_run, tmp_path, lambda arrays, meta: meta["config"].update({key: value}))
    for args in (["train", "--resume", run, "--steps", step + 10, "--quiet"], ["eval", run / "checkpoint.npz"]):
        code = main([str(a) for a in args])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (args, err)
        assert err.startswith(f"aced: error: {run / 'checkpoint.npz'} ") and message in err, (args, err)


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda arrays: arrays.pop("updates"), "'updates' is missing"),
        (lambda arrays: arrays.update(updates=arrays["updates"].astype(np.float64)), "'updates' holds float64 values"),
        (lambda arrays: arrays.update({"qf_opt/t": arrays["qf_opt/t"].astype(float)}), "'qf_opt/t' holds float64"),
    ],
    ids=["updates-missing", "updates-float", "adam-t-float"],
)
def test_a_td3_counter_missing_or_stored_as_a_float_is_refused_on_resume(damage, message, td3_run, tmp_path, capsys):
    """Read as int(...) before, a float counter resumed without a word; a missing one read as "shape ()"."""
    run, step = _damaged_copy(td3_run, tmp_path, lambda arrays, meta: damage(arrays))
    code = main(["train", "--resume", str(run), "--steps", str(step + 10), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"--resume {run}: its checkpoint.npz does not match its own metadata: {message}" in err, err


# ---------------------------------------------------------------------------
# TD3's own option that changes nothing


def test_the_noise_clip_without_smoothing_noise_changes_nothing_and_is_warned(tmp_path, capsys):
    given = dataclasses.replace(
        DEFAULTS, algo="td3", target_policy_noise=0.0, hidden=(8, 8), batch_size=16, policy_delay=1
    )
    changed = dataclasses.replace(given, target_noise_clip=0.05)
    assert "target_noise_clip" in inert_settings(changed) and canonical(changed) == canonical(given)
    assert "target_noise_clip" not in inert_settings(dataclasses.replace(changed, target_policy_noise=0.2))

    a, b = _after_two_updates(given), _after_two_updates(changed)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)

    code = main(
        ["train", "--algo", "td3", "--target-policy-noise", "0", "--target-noise-clip", "0.05", *TINY,
         "--out", str(tmp_path / "run")]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0 and err == (
        "aced: warning: --target-noise-clip clips the target policy noise; it means nothing with "
        "--target-policy-noise 0 (ignored)\n"
    )
