"""Two versions of aced_cli in one process, their updates interleaved round by round, so that a
shared machine's drift hits both alike (docs/performance.md): thread CPU time per update.

    python benchmarks/versions_ab.py OLD_TREE NEW_TREE [ROUNDS]

Each TREE is a folder holding an ``aced_cli`` package (a checkout, or ``git archive REV aced_cli``
unpacked); both are copied under other names into a temporary folder and imported side by side.
"""

import dataclasses
import importlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CASES = {
    "ACED default (dm, N = 2)": dict(policy="dm"),
    "SAC (sg, entropy, N = 1)": dict(policy="sg", reg="entropy", samples=1),
    "ACED sg N = 32 --n-q 2": dict(policy="sg", samples=32, n_q=2),
}


def load(tree: Path, name: str, into: Path):
    shutil.copytree(tree / "aced_cli", into / name, ignore=shutil.ignore_patterns("__pycache__"))
    return importlib.import_module(name)


def module(package, *names: str):
    """The first of ``names`` that the package has: the newest layout's name, then older ones'."""
    for name in names:
        try:
            return importlib.import_module(f"{package.__name__}.{name}")
        except ModuleNotFoundError:
            continue
    raise ModuleNotFoundError(f"{package.__name__} has none of {', '.join(names)}")


def make(package, settings: dict):
    agent_mod = module(package, "agent.aced", "agent")
    config_mod = module(package, "training.config", "config")
    bench = module(package, "benchmark.bench", "experiments.bench", "bench")  # experiments/: the layout before
    fields = {f.name for f in dataclasses.fields(config_mod.TrainConfig)}
    settings = dict(settings)
    samples = settings.pop("samples", None)
    if samples is not None:  # the sample count was "n" before it was "n_samples"
        settings["n_samples" if "n_samples" in fields else "n"] = samples
    rng = np.random.default_rng(0)
    config = config_mod.TrainConfig(**settings)
    agents = module(package, "agent")
    make = getattr(agents, "make_algorithm", None) or getattr(agents, "make_agent", None)  # its older name
    if make is not None:  # the one place an algorithm is built from a TrainConfig
        agent = make(config, 11, 3, rng)
    else:  # the flat layout: ACED took the TrainConfig itself
        agent = agent_mod.Agent(config, 11, 3, rng)
    return agent, [bench.synthetic_batch(rng, 256, 11, 3) for _ in range(4)], rng


def main(old: Path, new: Path, rounds: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        sys.path.insert(0, tmp)
        packages = {"before": load(old, "aced_before", Path(tmp)), "after": load(new, "aced_after", Path(tmp))}
        runtime = module(packages["after"], "training.runtime", "runtime")
        runtime.set_blas_threads(1)
        runtime.keep_freed_memory()
        cases = {(c, side): make(p, s) for c, s in CASES.items() for side, p in packages.items()}
        times = {k: [] for k in cases}
        with runtime.flush_denormals():
            for agent, batches, rng in cases.values():
                for i in range(200):
                    agent.update(batches[i % 4], rng)
            for r in range(rounds):
                for key in list(cases) if r % 2 == 0 else list(reversed(list(cases))):
                    agent, batches, rng = cases[key]
                    t0 = time.thread_time()
                    for i in range(30):
                        agent.update(batches[i % 4], rng)
                    times[key].append((time.thread_time() - t0) / 30)
    for c in CASES:
        b, a = np.array(times[(c, "before")]), np.array(times[(c, "after")])
        q1, q3 = np.percentile(a / b, [25, 75])
        print(
            f"{c:26s} before {np.median(b) * 1e3:6.2f} ms  after {np.median(a) * 1e3:6.2f} ms  "
            f"after/before {np.median(a) / np.median(b):.3f} (per round: median {np.median(a / b):.3f}, "
            f"quartiles {q1:.3f}-{q3:.3f})"
        )


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 20)
