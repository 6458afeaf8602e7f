"""The contracts every algorithm of the registry keeps, each policy of ACED and SAC included: it builds and
updates, its state dict round-trips, half a run resumed is the full run bit for bit, and its checkpoint
loads for ``aced eval`` and ``load_policy``.

The cases come from the registries themselves (``agent.ALGORITHMS``; for an algorithm that reads
``--policy``, every entry of ``actors.POLICIES``), so that a new algorithm or policy is held to the
contracts without an edit here. What is particular to one algorithm (ACED's losses and gradients, TD3's
delay) is tested in its own file: tests/test_aced.py, tests/test_td3_ddpg.py.
"""

from __future__ import annotations

import csv
import json
import math

import gymnasium as gym
import numpy as np
import pytest
from helpers import assert_bit_identical, run

import aced_cli
from aced_cli.agent import ALGORITHMS, algorithm_class, algorithm_of, make_algorithm
from aced_cli.agent.actors import POLICIES
from aced_cli.agent.buffer import Batch
from aced_cli.training.checkpoint import load_npz
from aced_cli.training.config import TrainConfig

# SAC is ACED with the entropy regularizer, a squashed Gaussian and one sample per state
SAC = dict(algo="aced", policy="sg", reg="entropy", n_samples=1)


def registry_cases() -> list[tuple[str, dict]]:
    """(id, settings): each algorithm of the registry, once per policy where it reads ``--policy``; and SAC."""
    cases = []
    for name, cls in ALGORITHMS.items():
        if "policy" in cls.settings:
            cases += [(f"{name}-{policy}", dict(algo=name, policy=policy)) for policy in POLICIES]
        else:
            cases.append((name, dict(algo=name)))
    return [*cases, ("sac", SAC)]


CASES = registry_cases()
IDS = [case_id for case_id, _ in CASES]
SETTINGS = [settings for _, settings in CASES]
# and ACED's fanin init with the centred bonus: settings a checkpoint of an older version lacks and reads as
# their first values (training.config.BEFORE_IT_EXISTED), which a resume must take from the run instead
RESUME_CASES = [*CASES, ("aced-dm-fanin-centred", dict(algo="aced", policy="dm", init="fanin", bonus="centred"))]

TINY = dict(hidden=(16, 16), batch_size=32)
OBS_DIM, ACT_DIM = 3, 2
UPDATES = 3  # TD3's actor and targets move at every second update (--policy-delay 2): three updates move all
TIME_COLUMNS = ("time", "steps_per_s")  # the progress.csv columns that measure the machine, not the run


def test_the_cases_cover_every_algorithm_and_every_policy():
    assert {s["algo"] for s in SETTINGS} == set(ALGORITHMS)
    assert {s["policy"] for s in SETTINGS if "policy" in s} == set(POLICIES)
    assert len(set(IDS)) == len(IDS)


def build(settings: dict, seed: int = 0):
    return make_algorithm(TrainConfig(**TINY, **settings), OBS_DIM, ACT_DIM, np.random.default_rng(seed))


def make_batch(seed: int = 1, size: int = 32) -> Batch:
    """A minibatch as the replay buffer hands it out: float32, actions in [-1, 1], a few terminations."""
    rng = np.random.default_rng(seed)
    f32 = lambda a: np.asarray(a, dtype=np.float32)  # noqa: E731
    return Batch(
        f32(rng.normal(size=(size, OBS_DIM))),
        f32(rng.uniform(-1, 1, size=(size, ACT_DIM))),
        f32(rng.normal(size=size)),
        f32(rng.normal(size=(size, OBS_DIM))),
        f32(rng.random(size) < 0.2),
    )


def observations(seed: int = 5, rows: int = 6) -> np.ndarray:
    return (3.0 * np.random.default_rng(seed).normal(size=(rows, OBS_DIM))).astype(np.float32)


def moved(before: dict, after: dict) -> set[str]:
    """The names of the arrays that differ."""
    assert before.keys() == after.keys()
    return {k for k in before if not np.array_equal(before[k], after[k])}


# ---------------------------------------------------------------------------
# Builds and updates


@pytest.mark.parametrize("settings", SETTINGS, ids=IDS)
def test_it_builds_from_the_registry_and_an_update_moves_it_with_finite_declared_metrics(settings):
    name = settings["algo"]
    cls = ALGORITHMS[name]
    assert algorithm_class(name) is cls and cls.name == name
    assert algorithm_of(TrainConfig(**TINY, **settings)) is cls
    agent = build(settings)
    assert type(agent) is cls
    # the networks are drawn from the Generator it is given, and from nothing else
    assert_bit_identical(agent.state_dict(), build(settings).state_dict(), "the same seed")
    assert moved(agent.parameters(), build(settings, seed=1).parameters()), "another seed draws other networks"

    batch, rng = make_batch(), np.random.default_rng(2)
    before = {k: v.copy() for k, v in agent.parameters().items()}
    keys = set()
    for i in range(UPDATES):
        metrics = agent.update(batch, rng)
        assert metrics and all(isinstance(v, float) and math.isfinite(v) for v in metrics.values()), metrics
        keys |= set(metrics)
        if i == 0:
            assert moved(before, agent.parameters()), "the first update moved no parameter"
    assert keys >= set(cls.logged)  # every column it logs is among the metrics of its updates
    # every network and learned scalar (the actor, the critics, their targets, ACED's log alpha) has moved
    after = agent.parameters()
    for prefix, params in agent.networks().items():
        assert any(f"{prefix}/{k}" in moved(before, after) for k in params), f"{prefix} never moved"
    learned = {k for k, v in agent.scalars().items() if v.dtype.kind == "f"}  # not TD3's update counter
    assert learned <= moved(before, after)
    # where the loop asks for them, diagnostics of those it declares (SAC's entropy has no action_grad_ratio);
    # the progress row holds exactly the columns it declares
    metrics = agent.update(batch, rng, diagnostics=True)
    diagnostics = set(metrics) - keys
    assert diagnostics <= set(cls.diagnostics) and bool(diagnostics) == bool(cls.diagnostics)
    assert all(math.isfinite(v) for v in metrics.values()), metrics
    assert list(agent.progress(metrics)) == [*cls.logged, *cls.diagnostics]
    assert set(cls.shown) <= set(cls.logged)


@pytest.mark.parametrize("settings", SETTINGS, ids=IDS)
def test_act_gives_actions_in_the_box_the_mode_when_deterministic_and_a_sample_otherwise(settings):
    agent = build(settings)
    agent.update(make_batch(), np.random.default_rng(2))
    obs = observations()
    mode = agent.act(obs, deterministic=True)
    assert mode.shape == (len(obs), ACT_DIM) and mode.dtype == np.float32
    np.testing.assert_array_equal(mode, agent.act(obs, deterministic=True))
    np.testing.assert_array_equal(mode, agent.actor.mode(agent.actor_params, obs))
    sample = agent.act(obs, np.random.default_rng(3))
    assert sample.shape == mode.shape and sample.dtype == np.float32
    np.testing.assert_array_equal(sample, agent.act(obs, np.random.default_rng(3)))  # the rng decides it
    assert not np.array_equal(sample, mode)  # the policy explores
    single = agent.act(obs[0], np.random.default_rng(3))
    assert single.shape == (ACT_DIM,)
    for actions in (mode, sample, single):
        assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)


# ---------------------------------------------------------------------------
# The state dict


@pytest.mark.parametrize("settings", SETTINGS, ids=IDS)
def test_the_state_dict_loaded_into_another_build_gives_the_same_arrays_and_the_same_updates(settings):
    batch = make_batch()
    a = build(settings, seed=0)
    rng = np.random.default_rng(9)
    for _ in range(UPDATES):  # Adam's moments and counters away from zero; TD3 between two actor steps
        a.update(batch, rng)
    b = build(settings, seed=1)
    assert moved(a.parameters(), b.parameters())
    b.load_state_dict(a.state_dict())
    assert_bit_identical(a.state_dict(), b.state_dict(), "loaded")
    for seed in (4, 5):  # one update with TD3's actor step and one without
        ma = a.update(batch, np.random.default_rng(seed), diagnostics=seed == 5)
        mb = b.update(batch, np.random.default_rng(seed), diagnostics=seed == 5)
        assert ma == mb
        assert a.progress(ma) == b.progress(mb)
    assert_bit_identical(a.state_dict(), b.state_dict(), "after the same updates")
    obs = observations()
    np.testing.assert_array_equal(a.act(obs, np.random.default_rng(6)), b.act(obs, np.random.default_rng(6)))
    assert a.facts() == b.facts()
    # the state dict is a snapshot, and what was loaded a copy: an update of one leaves the other alone
    state = a.state_dict()
    a.update(batch, np.random.default_rng(7))
    assert_bit_identical(state, b.state_dict(), "b, after a's update")
    assert moved(state, a.state_dict())


# ---------------------------------------------------------------------------
# Bit-identical resume


EPISODE = 200  # Pendulum-v1's time limit
N = EPISODE  # steps of the half run, which then stops on an episode boundary
RUN = dict(env="Pendulum-v1", learning_starts=99, eval_every=100, eval_episodes=1, seed=7, quiet=True, **TINY)


def without_timing(run_dir) -> list[dict]:
    with open(run_dir / "progress.csv") as f:
        return [{k: v for k, v in row.items() if k not in TIME_COLUMNS} for row in csv.DictReader(f)]


@pytest.mark.parametrize("settings", [s for _, s in RESUME_CASES], ids=[i for i, _ in RESUME_CASES])
def test_half_a_run_resumed_equals_the_full_run_bit_for_bit(settings, tmp_path):
    """Train to N on an episode boundary, resume to 2N: every array of the checkpoint and of the replay
    buffer, the progress rows (less the time columns) and the settings are those of the run trained to
    2N at once. The first half makes an odd number of updates, so that a resume that lost TD3's delay
    phase would move the actor at other updates."""
    assert (N - RUN["learning_starts"]) % 2 == 1  # updates at the steps after learning_starts
    full = aced_cli.train(steps=2 * N, out=tmp_path / "full", **RUN, **settings)
    half = aced_cli.train(steps=N, out=tmp_path / "half", **RUN, **settings)
    assert half.steps == N and (tmp_path / "half" / "buffer.npz").exists()
    written = json.loads((tmp_path / "half" / "config.json").read_text())
    written["versions"]["numpy"] = "as it started"  # a resume keeps the versions a run started with
    (tmp_path / "half" / "config.json").write_text(json.dumps(written))

    resumed = aced_cli.resume(tmp_path / "half", steps=2 * N, quiet=True)
    assert resumed.steps == 2 * N and resumed.episodes == full.episodes == 2 * N // EPISODE
    # config.json now says what the run is, 2N steps, as the full run's does
    after = json.loads((tmp_path / "half" / "config.json").read_text())
    assert after["config"] == json.loads((tmp_path / "full" / "config.json").read_text())["config"]
    assert after["versions"]["numpy"] == "as it started"
    for name, kind in (("checkpoint.npz", "aced-checkpoint"), ("buffer.npz", "aced-buffer")):
        a, meta = load_npz(tmp_path / "full" / name, kind=kind)
        b, meta_b = load_npz(tmp_path / "half" / name, kind=kind)
        assert meta["step"] == meta_b["step"] == 2 * N
        assert_bit_identical(a, b, name)
    rows = without_timing(tmp_path / "full")
    assert [int(r["step"]) for r in rows] == list(range(100, 2 * N + 1, 100))
    assert without_timing(tmp_path / "half") == rows


# ---------------------------------------------------------------------------
# A checkpoint for aced eval and load_policy


@pytest.mark.parametrize("settings", SETTINGS, ids=IDS)
def test_a_short_runs_checkpoint_is_evaluated_by_aced_eval_and_loaded_by_load_policy(settings, tmp_path, capsys):
    short = {**RUN, "learning_starts": 150, "eval_every": 0, "seed": 3, **settings}
    result = aced_cli.train(steps=200, out=tmp_path / "run", **short)
    checkpoint = tmp_path / "run" / "checkpoint.npz"
    code, out, err = run(capsys, "eval", checkpoint, "--episodes", "1", "--json")
    assert code == 0, err
    evaluated = json.loads(out)
    assert evaluated["env"] == "Pendulum-v1" and evaluated["episodes"] == 1 and len(evaluated["returns"]) == 1
    assert math.isfinite(evaluated["mean_return"]) and evaluated["mean_return"] == evaluated["returns"][0]
    assert json.loads(run(capsys, "eval", checkpoint, "--episodes", "1", "--json")[1]) == evaluated  # deterministic

    env = gym.make("Pendulum-v1")
    space = env.action_space
    env.close()
    obs = observations()  # OBS_DIM = 3 is Pendulum-v1's
    policy = aced_cli.load_policy(checkpoint)
    assert policy.env_id == "Pendulum-v1"
    actions = policy(obs)
    assert actions.shape == (len(obs), 1) and np.all((space.low <= actions) & (actions <= space.high))
    np.testing.assert_array_equal(actions, policy(obs))
    np.testing.assert_array_equal(actions, aced_cli.load_policy(checkpoint)(obs))
    assert policy(obs[0]).shape == (1,)
    # the run's own policy, deterministic, in the agent's units
    np.testing.assert_array_equal(policy.normalized(obs), result.algorithm.act(obs, deterministic=True))
    sampled = aced_cli.load_policy(checkpoint, deterministic=False, seed=4)(obs)
    assert np.all((space.low <= sampled) & (sampled <= space.high)) and not np.array_equal(sampled, actions)
    np.testing.assert_array_equal(sampled, aced_cli.load_policy(checkpoint, deterministic=False, seed=4)(obs))
