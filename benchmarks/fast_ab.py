"""Which compiled primitive earns its place: the update's thread CPU time with each one in turn
back on its NumPy function, against all compiled, in one process (docs/performance.md).

    python benchmarks/fast_ab.py [ROUNDS]

Needs numba (aced-cli[fast]). Thread CPU time does not count the waits for a busy core, and
the variants take turns in a shuffled order each round, so the ratios hold on a shared machine.
"""

import random
import sys
import time

import numpy as np

from aced_cli import fast, ged, nn
from aced_cli.agent import make_algorithm
from aced_cli.benchmark.bench import synthetic_batch
from aced_cli.training.config import TrainConfig
from aced_cli.training.runtime import flush_denormals, keep_freed_memory, set_blas_threads

OBS_DIM, ACT_DIM = 11, 3  # Hopper-v4
CONFIGS = {
    "dm N=2 (default)": dict(policy="dm"),
    "SAC sg": dict(policy="sg", reg="entropy", n_samples=1),
    "sg N=32": dict(policy="sg", n_samples=32),
}
MODULES = {"nn": nn, "ged": ged}


def cpu_seconds_per_update(agent, batches, rng, updates: int) -> float:
    t0 = time.thread_time()
    for i in range(updates):
        agent.update(batches[i % len(batches)], rng)
    return (time.thread_time() - t0) / updates


def main(rounds: int) -> None:
    if not fast.available():
        sys.exit("numba is not installed: pip install -e '.[fast]'")
    set_blas_threads(1)
    keep_freed_memory()
    dispatch = {key: getattr(MODULES[key.split(".")[0]], key.split(".")[1]) for key in fast._reference}

    def use_numpy_for(keys: set) -> None:
        for key, fn in dispatch.items():
            module, name = key.split(".")
            setattr(MODULES[module], name, fast._reference[key] if key in keys else fn)

    variants = {"all compiled": set(), "all NumPy": set(dispatch), **{f"{k} NumPy": {k} for k in dispatch}}
    agents = {}
    for label, settings in CONFIGS.items():
        rng = np.random.default_rng(0)
        agent = make_algorithm(TrainConfig(**settings), OBS_DIM, ACT_DIM, rng)
        agents[label] = (agent, [synthetic_batch(rng, 256, OBS_DIM, ACT_DIM) for _ in range(4)], rng)
    times = {(c, v): [] for c in CONFIGS for v in variants}
    order = list(variants)
    with flush_denormals():
        for label in agents:
            cpu_seconds_per_update(*agents[label], 20)
        for r in range(rounds):
            random.Random(r).shuffle(order)
            for v in order:
                use_numpy_for(variants[v])
                for label in CONFIGS:
                    times[(label, v)].append(cpu_seconds_per_update(*agents[label], 8 if "32" in label else 30))
    use_numpy_for(set())
    for label in CONFIGS:
        base = np.median(times[(label, "all compiled")])
        for v in variants:
            m = np.median(times[(label, v)])
            print(f"{label:18s} {v:26s} {m * 1e3:7.2f} ms  x{m / base:.3f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
