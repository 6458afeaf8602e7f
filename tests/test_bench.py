"""The benchmark's instruments (not its figures: speed is measured by `aced bench`, never asserted)."""

import numpy as np

from aced_cli.benchmark import bench
from aced_cli.training.config import TrainConfig

TINY = TrainConfig(hidden=(8, 8), batch_size=16, n_samples=2)  # dm, power-0.25, N = 2; 3 obs, 1 action below


def test_the_traced_matmuls_are_those_of_one_update():
    """Every matmul of one DM update, counted by hand (B = 16, N = 2, 3 obs, 1 action, 8x8, 32 atoms)."""
    B, N, m, n, h, atoms = 16, 2, 3, 1, 8, 32
    actor_fwd = 2 * B * (m * h + h * h + h * n * atoms)
    critic_fwd = lambda rows: 2 * 2 * rows * ((m + n) * h + h * h + h * 1)  # noqa: E731  (both members)
    # dW2, dW1, dx1, dW0 (no input gradient); dx2 of the one-output layer is a broadcast, and the
    # biases' gradients are row sums: neither is a matmul
    critic_bwd = 2 * 2 * B * (h * 1 + h * h + h * h + (m + n) * h)
    selected_dx = 2 * N * B * (h * h + h * (m + n))  # one member per row; the one-output layer is a broadcast
    # dW of every layer, dx of all but the first (no gradient w.r.t. the observations)
    actor_bwd = 2 * B * (2 * h * n * atoms + 2 * h * h + h * m)
    expected = (
        2 * actor_fwd + critic_fwd(N * B) + critic_fwd(B) + critic_bwd + critic_fwd(N * B) + selected_dx + actor_bwd
    )
    log = bench.trace_matmuls(TINY, m, n)
    flops = sum(2 * np.prod(np.broadcast_shapes(a[:-2], b[:-2]) or (1,)) * a[-2] * a[-1] * b[-1] for a, b, *_ in log)
    assert flops == expected
    assert all(dtype == np.float32 for _, _, dtype, _, _ in log)
    ceiling = bench.matmul_ceiling(TINY, m, n, repeats=3)
    assert ceiling["matmuls"] == len(log) and ceiling["gflop"] * 1e9 == expected and ceiling["seconds"] > 0


def test_update_rates_time_every_variant():
    configs = {"dm": TINY, "sac": TrainConfig(hidden=(8, 8), batch_size=16, policy="sg", reg="entropy")}
    rates = bench.update_rates(configs, 3, 1, updates=3, rounds=2)
    assert rates.keys() == configs.keys() and all(r > 0 for r in rates.values())


def test_the_training_loop_rate_is_after_the_warm_up():
    result = bench.env_steps_per_second(
        "Pendulum-v1", steps=30, warmup=20, config=TrainConfig(hidden=(8, 8), batch_size=16)
    )
    assert result["steps"] == 30 and result["warmup"] == 20 and result["steps_per_s"] > 0


def test_table4_ratios_from_rates_by_hand():
    rates = {"SAC nf": 50.0, "ACED nf N=2": 100.0, "SAC sg": 80.0, "ACED sg N=2": 100.0, "ACED sg N=32": 25.0}
    rows = {r["ratio"]: r for r in bench.table4(rates)}
    assert rows["time SAC nf / time ACED nf N=2"]["ours"] == 2.0  # half the updates/s: twice the time
    assert rows["time SAC nf / time ACED nf N=2"]["paper"] == 18.75 / 12.27
    assert rows["time ACED sg N=32 / time ACED sg N=2"]["ours"] == 4.0
    assert rows["time SAC sg / time ACED sg N=2"]["ours"] == 1.25
    assert {label for label, _ in bench.VARIANTS} >= set(bench.PAPER_TABLE4_HOURS)
