"""Whether a change of layout changed any number or any output: two versions of aced_cli, the same
seeded runs and the same commands, compared field by field (docs/architecture.md).

    python benchmarks/same_numbers.py OLD_TREE NEW_TREE RESULTS [--work DIR]

Each TREE is a folder holding an ``aced_cli`` package (a checkout, or ``git archive REV aced_cli``
unpacked); RESULTS is a results tree both read (e.g. ``git archive REV results`` unpacked, so that runs
committed in between change nothing). For each version, in a process of its own:

- short seeded runs of every algorithm and policy (Pendulum-v1, and Hopper-v4 for episodes that end
  early): every array of checkpoint.npz, best.npz and buffer.npz, the checkpoint's meta and every row
  of progress.csv, less what a clock writes (times, steps/s, dates, the folder's path);
- a run the OLD version trained to step 800 (an episode boundary) resumed by each version to 1,200,
  which must equal the old version's run straight through;
- the output (stdout, stderr, exit code) of ``aced report``, ``info``, ``plot`` (and the image's
  bytes), ``sweep --list`` and every ``--help`` on RESULTS, at a fixed terminal width.

It prints one line per difference and exits 1 if there is any. Both versions must run on the same
machine, BLAS kernels and thread count: another kernel agrees only to float32 rounding.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

SMALL = [
    "--env", "Pendulum-v1", "--steps", "1200", "--learning-starts", "400", "--eval-every", "400",
    "--eval-episodes", "1", "--checkpoint-every", "400", "--hidden", "16,16", "--batch-size", "32",
    "--seed", "3", "--threads", "1",
]  # fmt: skip
RUNS = {
    "aced-dm": [],
    "aced-sg": ["--policy", "sg"],
    "aced-nf": ["--policy", "nf"],
    "aced-nn": ["--policy", "nn"],
    "aced-gm": ["--policy", "gm"],
    "sac": ["--policy", "sg", "--reg", "entropy", "--n", "1"],
    "sac-nf": ["--policy", "nf", "--reg", "entropy", "--n", "1"],
    "aced-joint-log": ["--joint", "--phi", "log", "--n", "4", "--n-q", "2"],
    "aced-gmd-alpha": ["--reg", "gmd", "--alpha", "0.3"],
    "aced-spread": ["--target-of", "spread", "--n", "3"],
    "aced-authors": ["--init", "fanin", "--n", "8", "--bonus", "centred"],
    "td3": ["--algo", "td3"],
    "ddpg": ["--algo", "ddpg"],
}
HOPPER = [
    "--env", "Hopper-v4", "--steps", "1500", "--learning-starts", "500", "--eval-every", "500",
    "--eval-episodes", "1", "--hidden", "16,16", "--batch-size", "32", "--seed", "1", "--threads", "1",
]  # fmt: skip
HOPPER_RUNS = {"hopper-aced": [], "hopper-td3": ["--algo", "td3"]}
RESUMED = ("aced-dm", "sac", "aced-nf", "td3", "ddpg")  # trained to 800 by OLD, resumed to 1,200
COMMANDS = {  # name -> arguments of ``aced``; RESULTS is replaced by the results tree
    "help": ["--help"],
    **{
        f"{c}-help": [c, "--help"]
        for c in ("train", "eval", "bandit", "sweep", "report", "plot", "info", "collect", "bench")
    },
    "sweep-list": ["sweep", "--list"],
    "report": ["report", "RESULTS/table3"],
    "report-runs": ["report", "RESULTS/table3", "--runs", "--horizon", "100000"],
    "report-markdown": ["report", "RESULTS/table3", "--markdown"],
    "report-csv": ["report", "RESULTS/table3", "--csv"],
    "report-json": ["report", "RESULTS/table3", "--json", "--metric", "auc"],
    "report-aggregate": ["report", "RESULTS/table3", "--aggregate", "--reps", "200"],
    "report-authors": ["report", "RESULTS/authors", "RESULTS/table3", "--envs", "Hopper-v4,Walker2d-v4"],
    "report-all": ["report", "RESULTS"],
    "report-bad": ["report", "RESULTS/table3", "--variants", "nope"],
    "info-aced": ["info", "RESULTS/table3/Hopper-v4/dm-power-0.25/s0"],
    "info-sac": ["info", "RESULTS/table3/Hopper-v4/sac/s1"],
    "info-td3": ["info", "RESULTS/table3/Walker2d-v4/td3/s2"],
    "info-centred": ["info", "RESULTS/authors/Hopper-v4/dm-centred/s0"],
    "plot": ["plot", "RESULTS/table3", "--out", "OUT/plot.png"],
    "plot-alpha": ["plot", "RESULTS/table3", "--metric", "alpha", "--envs", "Hopper-v4", "--out", "OUT/alpha.png"],
    "plot-profile": ["plot", "RESULTS/table3", "--profile", "--reps", "200", "--out", "OUT/profile.png"],
    "train-bad": ["train", "--policy", "xx"],
    "train-inert": ["train", "--algo", "td3", "--phi", "log", "--steps", "0"],
    "sweep-dry": ["sweep", "--envs", "Hopper-v4", "--variants", "authors,sac-fanin", "--seeds", "2", "--dry-run",
                  "--out", "OUT/sweep"],
}  # fmt: skip
VOLATILE = {"time", "elapsed_s", "run_dir", "saved_at", "steps_per_s", "updates_per_s", "versions", "machines"}


def aced(tree: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(tree), "COLUMNS": "120", "OMP_NUM_THREADS": "1", "NO_COLOR": "1"}
    env.pop("FORCE_COLOR", None)
    return subprocess.run(
        [sys.executable, "-m", "aced_cli", *args], cwd=cwd, env=env, capture_output=True, text=True,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip


def train(tree: Path, args: list[str], out: Path, cwd: Path) -> None:
    done = aced(tree, ["train", *args, "--out", str(out), "--quiet"], cwd)
    if done.returncode != 0:
        sys.exit(f"{tree}: aced train {' '.join(args)} failed:\n{done.stderr[-2000:]}")


def without_clock(value):
    """``value`` (a checkpoint's meta, a config.json) less what a clock or a path writes."""
    if isinstance(value, dict):
        return {k: without_clock(v) for k, v in value.items() if k not in VOLATILE and "per_s" not in k}
    if isinstance(value, list):
        return [without_clock(v) for v in value]
    return value


def npz_digest(path: Path) -> dict:
    out = {}
    with np.load(path, allow_pickle=False) as data:
        for name in sorted(data.files):
            a = data[name]
            if name == "__meta__" or a.dtype.kind == "U":
                out[name] = without_clock(json.loads(str(a)))
            else:
                out[name] = f"{a.dtype} {a.shape} {hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()}"
    return out


def progress_rows(path: Path) -> list[dict]:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [dict(zip(header, line.split(","))) for line in lines[1:]]
    return [without_clock(row) for row in rows]


def run_digest(folder: Path) -> dict:
    out = {"progress": progress_rows(folder / "progress.csv")}
    out["config"] = without_clock(json.loads((folder / "config.json").read_text()))
    for name in ("checkpoint.npz", "best.npz", "buffer.npz"):
        if (folder / name).exists():
            out[name] = npz_digest(folder / name)
    return out


def record(tree: Path, old: Path, results: Path, work: Path) -> dict:
    """Everything one version computes and prints; ``old`` trains the runs that are resumed."""
    work.mkdir(parents=True, exist_ok=True)
    digest: dict = {}
    cases = {**{k: SMALL + v for k, v in RUNS.items()}, **{k: HOPPER + v for k, v in HOPPER_RUNS.items()}}
    for name, extra in cases.items():
        folder = work / "runs" / name
        shutil.rmtree(folder, ignore_errors=True)
        train(tree, extra, folder, work)
        digest[f"run {name}"] = run_digest(folder)
        print(f"  {tree.name}: {name}", file=sys.stderr, flush=True)
    for name in RESUMED:
        folder = work / "resumed" / name
        shutil.rmtree(folder, ignore_errors=True)
        train(old, [*SMALL, *RUNS[name], "--steps", "800"], folder, work)
        done = aced(tree, ["train", "--resume", str(folder), "--steps", "1200", "--quiet"], work)
        if done.returncode != 0:
            sys.exit(f"{tree}: the resume of {name} failed:\n{done.stderr[-2000:]}")
        digest[f"resumed {name}"] = run_digest(folder)
    for name, args in COMMANDS.items():
        args = [a.replace("RESULTS", str(results)).replace("OUT", str(work)) for a in args]
        for produced in ("plot.png", "alpha.png", "profile.png"):
            (work / produced).unlink(missing_ok=True)
        shutil.rmtree(work / "sweep", ignore_errors=True)
        done = aced(tree, args, work)
        text = (done.stdout + "\n--stderr--\n" + done.stderr).replace(str(work), "OUT").replace(str(results), "RESULTS")
        digest[f"aced {name}"] = {"exit": done.returncode, "output": text}
        for produced in ("plot.png", "alpha.png", "profile.png"):
            if (work / produced).exists():
                digest[f"aced {name}"]["image"] = hashlib.sha256((work / produced).read_bytes()).hexdigest()
    return digest


def differences(a, b, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b), key=str):
            if key not in a or key not in b:
                out.append(f"{where}/{key}: only in {'new' if key in b else 'old'}")
            else:
                out.extend(differences(a[key], b[key], f"{where}/{key}"))
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    if a != b:
        if isinstance(a, str) and "\n" in a:
            import difflib

            diff = "\n".join(difflib.unified_diff(a.splitlines(), b.splitlines(), "old", "new", lineterm="", n=1))
            return [f"{where}:\n{diff}"]
        return [f"{where}: {str(a)[:200]!r} != {str(b)[:200]!r}"]
    return []


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("results", type=Path)
    parser.add_argument("--work", type=Path, default=Path.home() / "same-numbers")
    args = parser.parse_args()
    old, new, results = args.old.resolve(), args.new.resolve(), args.results.resolve()
    cached = args.work / "old.json"
    key = hashlib.sha256("".join(sorted(p.read_text() for p in old.glob("aced_cli/**/*.py"))).encode()).hexdigest()
    if cached.exists() and json.loads(cached.read_text()).get("key") == key:
        before = json.loads(cached.read_text())["digest"]  # the old version's numbers, recorded before
    else:
        before = record(old, old, results, args.work / "old")
        cached.write_text(json.dumps({"key": key, "digest": before}))
    after = record(new, old, results, args.work / "new")
    found = False
    # the old run straight through is what each resume must give
    for name in RESUMED:
        straight = before[f"run {name}"]
        for version, digest in (("old", before), ("new", after)):
            for d in differences(straight, digest[f"resumed {name}"], f"resume {name} by {version}"):
                if "/config/" not in d:  # its config.json says --steps 800 was asked first
                    print(d)
                    found = True
    for d in differences(before, after):
        print(d)
        found = True
    print(f"{len(before)} digests compared: {'differences above' if found else 'all the same'}")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
