"""The speed benchmark (``aced bench``): updates/s of the ACED variants, SAC, TD3 and DDPG, env steps/s of
the training loop, the matmul ceiling of one update, and peak memory. All in one process and
one sitting, so that the ratios between the figures mean something on a shared, noisy machine.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

from .. import fast
from ..agent import make_algorithm
from ..agent.buffer import Batch
from ..training.config import TrainConfig
from ..training.memory import check_update_memory
from ..training.runtime import get_blas_threads, process_settings

# (label, overrides of the paper's settings): the Table 4 analogue and the other architectures
VARIANTS = [
    ("ACED sg N=2", dict(policy="sg")),
    ("ACED sg N=32", dict(policy="sg", n_samples=32)),
    ("ACED sg N=32 --n-q 2", dict(policy="sg", n_samples=32, n_q=2)),
    ("ACED nf N=2", dict(policy="nf")),
    ("ACED dm N=2 (default)", dict(policy="dm")),
    ("ACED nn N=2", dict(policy="nn")),
    ("ACED gm N=2", dict(policy="gm")),
    ("SAC sg", dict(policy="sg", reg="entropy")),
    ("SAC nf", dict(policy="nf", reg="entropy")),
    ("TD3", dict(algo="td3")),  # the deterministic baselines of Figure 2
    ("DDPG", dict(algo="ddpg")),
]
# the paper's Table 4 (HalfCheetah-v2, 2M steps on one RTX 2080Ti, hours): the columns we time too
PAPER_TABLE4_HOURS = {
    "ACED sg N=2": 9.80,
    "ACED sg N=32": 11.14,
    "ACED nf N=2": 12.27,
    "SAC sg": 10.05,
    "SAC nf": 18.75,
}
MAX_STEPS, MAX_UPDATES = 1_000_000, 100_000  # of the options: a bench is one sitting of minutes
BASELINE = "SAC sg"
DEFAULT_VARIANT = "ACED dm N=2 (default)"
NUMPY_VARIANT = "ACED dm N=2, NumPy only"  # the default with the fast loops off (when numba is there)


def synthetic_batch(rng: np.random.Generator, batch: int, obs_dim: int, act_dim: int) -> Batch:
    return Batch(
        rng.standard_normal((batch, obs_dim)).astype(np.float32),
        rng.uniform(-1, 1, (batch, act_dim)).astype(np.float32),
        rng.standard_normal(batch).astype(np.float32),
        rng.standard_normal((batch, obs_dim)).astype(np.float32),
        (rng.random(batch) < 0.01).astype(np.float32),
    )


def algorithm_and_batches(config: TrainConfig, obs_dim: int, act_dim: int, seed: int = 0):
    """An agent of ``config`` with four synthetic minibatches and the Generator that drew them."""
    rng = np.random.default_rng(seed)
    agent = make_algorithm(config, obs_dim, act_dim, rng)
    batches = [synthetic_batch(rng, config.batch_size, obs_dim, act_dim) for _ in range(4)]
    return agent, batches, rng


def update_rates(
    configs: dict[str, TrainConfig],
    obs_dim: int,
    act_dim: int,
    updates: int = 20,
    rounds: int = 5,
    numpy_only: tuple[str, ...] = (),
) -> dict[str, float]:
    """Updates/s of each config: the median over ``rounds`` of timing ``updates`` updates.

    The configs take turns within every round, so a slow spell of a shared machine
    falls on all of them alike and the ratios between them stay meaningful. The
    labels in ``numpy_only`` run with the fast loops (``aced_cli/fast.py``) switched off.
    """
    setups = {label: algorithm_and_batches(config, obs_dim, act_dim) for label, config in configs.items()}
    fused = {label: fast.enabled() and label not in numpy_only for label in configs}
    for label, (agent, batches, rng) in setups.items():
        with fast.use(fused[label]):
            for i in range(3):  # warm caches and the allocator
                agent.update(batches[i % 4], rng)
    rates: dict[str, list[float]] = {label: [] for label in configs}
    for _ in range(rounds):
        for label, (agent, batches, rng) in setups.items():
            with fast.use(fused[label]):
                t0 = time.perf_counter()
                for i in range(updates):
                    agent.update(batches[i % 4], rng)
                rates[label].append(updates / (time.perf_counter() - t0))
    return {label: float(np.median(r)) for label, r in rates.items()}


# ---------------------------------------------------------------------------
# The matmul ceiling


class _Traced(np.ndarray):
    """An array that records the shapes and layouts of every matmul it takes part in."""

    log: list = []

    def __array_ufunc__(self, ufunc, method, *inputs, out=None, **kwargs):
        plain = [np.asarray(x) if isinstance(x, _Traced) else x for x in inputs]
        if ufunc is np.matmul and method == "__call__":
            a, b = plain[0], plain[1]
            _Traced.log.append((a.shape, b.shape, a.dtype, a.flags.c_contiguous, b.flags.c_contiguous))
        if out is not None:
            kwargs["out"] = tuple(np.asarray(o) for o in out)
        result = getattr(ufunc, method)(*plain, **kwargs)
        if isinstance(result, np.ndarray) and result.dtype != object:
            return result.view(_Traced)
        return result


def trace_matmuls(config: TrainConfig, obs_dim: int, act_dim: int) -> list[tuple]:
    """The matmuls of one update, in order: (shape_a, shape_b, dtype, a_contiguous, b_contiguous)."""
    agent, batches, rng = algorithm_and_batches(config, obs_dim, act_dim)
    agent.update(batches[0], rng)
    for params in (agent.actor_params, agent.qf_params, agent.qf_target_params):
        for k in params:
            params[k] = params[k].view(_Traced)
    traced = Batch(*(x.view(_Traced) for x in batches[1]))
    _Traced.log = []
    agent.update(traced, rng)
    log, _Traced.log = _Traced.log, []
    return log


def _operand(rng, shape, dtype, contiguous):
    if contiguous or len(shape) < 2:
        return rng.standard_normal(shape).astype(dtype)
    swapped = shape[:-2] + (shape[-1], shape[-2])  # a transposed view, as the backward pass uses
    return np.swapaxes(rng.standard_normal(swapped).astype(dtype), -1, -2)


def matmul_ceiling(config: TrainConfig, obs_dim: int, act_dim: int, repeats: int = 30) -> dict:
    """Seconds per update spent in its matmuls alone (same shapes, layouts, dtype; outputs preallocated)."""
    log = trace_matmuls(config, obs_dim, act_dim)
    rng = np.random.default_rng(0)
    ops = []
    flops = 0.0
    for shape_a, shape_b, dtype, ca, cb in log:
        a, b = _operand(rng, shape_a, dtype, ca), _operand(rng, shape_b, dtype, cb)
        out = np.matmul(a, b)
        ops.append((a, b, out))
        flops += 2.0 * out.size * shape_a[-1]
    for a, b, out in ops:
        np.matmul(a, b, out=out)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a, b, out in ops:
            np.matmul(a, b, out=out)
        best = min(best, time.perf_counter() - t0)
    return {"seconds": best, "matmuls": len(ops), "gflop": flops / 1e9}


# ---------------------------------------------------------------------------
# The whole training loop


def env_steps_per_second(env_id: str, steps: int, warmup: int, config: TrainConfig | None = None) -> dict:
    """Env steps/s of the real training loop (evaluation off) after ``warmup`` random steps."""
    from rich.console import Console

    from ..training.trainer import Trainer

    config = replace(
        config or TrainConfig(),
        env=env_id,
        steps=warmup + steps,
        learning_starts=warmup,
        eval_every=0,
        checkpoint_every=0,
    )
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(config, tmp, Console(quiet=True), quiet=True, keep=False)  # a folder deleted after
        result = trainer.run()
    return {"steps_per_s": result.learning_steps_per_s, "steps": steps, "warmup": warmup}


def peak_rss_of_run(env_id: str, steps: int, warmup: int, buffer_size: int = 1_000_000) -> dict:
    """Peak RSS (MiB) of an ``aced train`` process with a ``buffer_size`` buffer, run as a child."""
    from ..agent.buffer import ReplayBuffer
    from ..training.envs import make_env, space_signature

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            *"-m aced_cli train --env".split(),
            env_id,
            "--steps",
            str(warmup + steps),
            "--learning-starts",
            str(warmup),
            *"--eval-every 0 --checkpoint-every 0 --buffer-size".split(),
            str(buffer_size),
            "--out",
            os.path.join(tmp, "run"),
            "--quiet",
        ]
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    spaces = space_signature(make_env(env_id))
    full = ReplayBuffer.nbytes_for(buffer_size, spaces["obs_dim"], spaces["act_dim"])
    return {"peak_rss_mib": max(peak_kib, before) / 1024, "steps": warmup + steps, "buffer_full_mib": full / 2**20}


# ---------------------------------------------------------------------------
# Everything, in one sitting


def run(
    env_id: str = "Hopper-v4",
    steps: int = 2000,
    warmup: int = 2000,
    threads: int = 0,
    updates: int = 20,
    memory: bool = True,
    progress=None,
) -> dict:
    """All the figures of ``aced bench``, under the process settings of ``aced train``
    (``runtime.process_settings``); ``progress(label)`` is told what is being measured."""
    from ..training.envs import make_env, space_signature

    with process_settings(threads):
        spaces = space_signature(make_env(env_id))
        obs_dim, act_dim = spaces["obs_dim"], spaces["act_dim"]
        say = progress or (lambda label: None)
        results = {
            "env": env_id,
            "obs_dim": obs_dim,
            "act_dim": act_dim,
            "blas_threads": get_blas_threads(),
            "kernels": fast.backend(),
        }
        configs = {label: replace(TrainConfig(), **overrides) for label, overrides in VARIANTS}
        for config in configs.values():  # an env of very many observations makes wide first layers
            check_update_memory(config, obs_dim, act_dim)
        numpy_only = ()
        if fast.get() is not None:  # what the fast loops buy, in the same sitting
            configs[NUMPY_VARIANT], numpy_only = TrainConfig(), (NUMPY_VARIANT,)
        say(f"updates/s of {len(configs)} variants, taking turns")
        results["updates"] = update_rates(configs, obs_dim, act_dim, updates, numpy_only=numpy_only)
        say("matmul ceiling of the default update")
        ceiling = matmul_ceiling(TrainConfig(), obs_dim, act_dim)
        ceiling["updates_per_s"] = 1.0 / ceiling["seconds"]
        results["ceiling"] = ceiling
        say(f"env steps/s of the training loop on {env_id}")
        results["loop"] = env_steps_per_second(env_id, steps, warmup)
        if memory:
            say(f"peak memory of a {env_id} run with a 1M-capacity buffer")
            results["memory"] = peak_rss_of_run(env_id, steps=min(steps, 1000), warmup=warmup)
        base = results["updates"][BASELINE]
        results["ratios"] = {
            "vs_sac": {k: v / base for k, v in results["updates"].items()},
            "vs_ceiling": {k: v / ceiling["updates_per_s"] for k, v in results["updates"].items()},
            "loop_vs_ceiling": results["loop"]["steps_per_s"] / ceiling["updates_per_s"],
            "n32_nq2_vs_n2": results["updates"]["ACED sg N=2"] / results["updates"]["ACED sg N=32 --n-q 2"],
            "n32_vs_n2": results["updates"]["ACED sg N=2"] / results["updates"]["ACED sg N=32"],
        }
        results["table4"] = table4(results["updates"])
        if numpy_only:
            rates = results["updates"]
            results["ratios"]["fused_vs_numpy"] = rates[DEFAULT_VARIANT] / rates[NUMPY_VARIANT]
        return results


def table4(rates: dict) -> list[dict]:
    """The ratios the paper's Table 4 shows, ours (from updates/s) beside the paper's (from hours):
    a ratio > 1 says the first costs more time than the second."""
    h = PAPER_TABLE4_HOURS
    rows = []
    for first, second in (
        ("SAC nf", "ACED nf N=2"),
        ("SAC sg", "ACED sg N=2"),
        ("ACED sg N=32", "ACED sg N=2"),
        ("ACED nf N=2", "ACED sg N=2"),
    ):
        rows.append(
            {
                "ratio": f"time {first} / time {second}",
                "ours": rates[second] / rates[first],
                "paper": h[first] / h[second],
            }
        )
    return rows


def table(results: dict):
    from rich.table import Table

    t = Table(
        title=f"aced bench: {results['env']} ({results['obs_dim']} obs, {results['act_dim']} actions), "
        f"BLAS threads {results['blas_threads']}, kernels: {results['kernels']}"
    )
    t.add_column("what", no_wrap=True)
    t.add_column("rate", justify="right")
    t.add_column("vs SAC sg", justify="right")
    t.add_column("vs ceiling", justify="right")
    ratios = results["ratios"]
    for label, rate in results["updates"].items():
        t.add_row(
            f"updates/s {label}", f"{rate:.1f}", f"{ratios['vs_sac'][label]:.2f}x", f"{ratios['vs_ceiling'][label]:.0%}"
        )
    c = results["ceiling"]
    t.add_row(
        "matmul ceiling, default update",
        f"{c['updates_per_s']:.1f}",
        "",
        f"{c['seconds'] * 1e3:.2f} ms, {c['gflop']:.2f} GFLOP",
    )
    loop = results["loop"]
    t.add_row(
        "env steps/s, default training loop", f"{loop['steps_per_s']:.1f}", "", f"{ratios['loop_vs_ceiling']:.0%}"
    )
    if "memory" in results:
        m = results["memory"]
        t.add_row(
            f"peak RSS, {m['steps']}-step run, 1M buffer",
            f"{m['peak_rss_mib']:.0f} MiB",
            "",
            f"full buffer {m['buffer_full_mib']:.0f} MiB",
        )
    t.add_row("cost N=32 / N=2 (sg)", f"{ratios['n32_vs_n2']:.2f}x", "", "")
    t.add_row("cost N=32 --n-q 2 / N=2 (sg)", f"{ratios['n32_nq2_vs_n2']:.2f}x", "", "")
    if "fused_vs_numpy" in ratios:
        t.add_row("default update, fused kernels / NumPy only", f"{ratios['fused_vs_numpy']:.2f}x", "", "")
    for row in results.get("table4", []):
        t.add_row(f"Table 4: {row['ratio']}", f"{row['ours']:.2f}x", f"paper {row['paper']:.2f}x", "")
    return t
