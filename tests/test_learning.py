"""Learning that actually happens: ACED and SAC (each also with the flow policy), TD3 and DDPG solve Pendulum-v1
within 12,000 steps.

A random policy scores about -1200 on Pendulum-v1; -400 needs a policy that swings up
and balances from most starts. Each run stops at its first evaluation at or above the
threshold (the callback), so a passing test is much shorter than 12,000 steps.

The networks are 64 x 64 instead of the paper's 256 x 256; all else is the defaults. An
update is then much cheaper: on an AMD EPYC host with one BLAS thread, ACED's first 4,000
steps took 16.6 CPU seconds against 244. Over seeds 0, 1 and 2 (a check by hand, 2026-12-17) every
case but TD3 solved it at 5,000-7,000 steps. TD3 took 7,000-10,000 steps at 64 x 64 and
6,000-7,000 at 128 x 128, so it gets 128 x 128 to stay well inside the budget when another CPU's
rounding moves its run.
"""

import pytest

import aced_cli

THRESHOLD = -400.0

pytestmark = pytest.mark.long


@pytest.mark.parametrize(
    "overrides",
    [
        dict(),  # ACED with the paper's defaults: DM policy, GED with power-0.25, N = 2, automatic alpha
        dict(reg="entropy", policy="sg"),  # SAC
        dict(policy="nf"),  # ACED-NF: the flow policy without its density
        dict(reg="entropy", policy="nf"),  # SAC-NF: the flow's density and log-determinants in the entropy
        dict(algo="td3", hidden=(128, 128)),  # the deterministic baselines of Figure 2
        dict(algo="ddpg"),
    ],
    ids=["aced-dm-power0.25", "sac", "aced-nf", "sac-nf", "td3", "ddpg"],
)
def test_pendulum_is_solved_within_12000_steps(overrides, tmp_path):
    evaluations = []

    def stop_when_solved(row):
        evaluations.append(row["eval_return_mean"])
        return row["eval_return_mean"] < THRESHOLD

    result = aced_cli.train(
        env="Pendulum-v1",
        steps=12_000,
        learning_starts=1_000,
        eval_every=1_000,
        eval_episodes=5,
        seed=0,
        quiet=True,
        out=tmp_path / "run",
        callback=stop_when_solved,
        **{"hidden": (64, 64), **overrides},
    )
    assert max(evaluations) >= THRESHOLD, f"eval returns {evaluations}"
    # it really learned: the first evaluations (near-random policy) were far below
    assert min(evaluations) < -900
    assert result.best_eval_return == max(evaluations)
