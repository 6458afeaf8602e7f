"""Where a sweep's ``aced train`` command lines run: a local pool of processes (``--jobs``), or Ray
tasks (``--ray ADDRESS``, ``auto`` or ``local``) on a cluster whose workers share the folder.

Both answer the same calls: ``submit(spec, cmd)``, ``pending()``, ``started()`` (the runs begun
since the last call), ``poll(timeout)`` (the runs ended, as (spec, exit code, last error line)),
``stop()`` (every running run saves and exits) and ``close()``.
"""

from __future__ import annotations

import sys
import threading

from ..runs.grid import SweepError
from .launch import execute, last_error
from .plan import RunSpec


class LocalBackend:
    """A pool of ``jobs`` threads, each waiting on one ``aced train`` process at a time."""

    def __init__(self, jobs: int):
        from concurrent.futures import ThreadPoolExecutor

        self.pool = ThreadPoolExecutor(max_workers=jobs)
        self.stop_event = threading.Event()
        self.futures = {}
        self.begun: list[RunSpec] = []
        self.lock = threading.Lock()
        self.stopping = False

    def submit(self, spec: RunSpec, cmd: list[str]) -> None:
        def task():
            if self.stop_event.is_set():
                return None
            with self.lock:
                self.begun.append(spec)
            return execute(cmd, str(spec.log), self.stop_event)

        self.futures[self.pool.submit(task)] = spec

    def pending(self) -> bool:
        return bool(self.futures)

    def started(self) -> list[RunSpec]:
        with self.lock:
            out, self.begun = self.begun, []
        return out

    def poll(self, timeout: float):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(list(self.futures), timeout=timeout, return_when=FIRST_COMPLETED)
        out = []
        for fut in done:
            spec = self.futures.pop(fut)
            res = fut.result()
            if res is not None:
                out.append((spec, *res))
        return out

    def stop(self) -> None:
        self.stopping = True
        self.stop_event.set()

    def close(self) -> None:
        self.stop_event.set()
        self.pool.shutdown(wait=True)


def _ray_task(cmd: list[str], log: str) -> tuple[int, str]:
    """One run on a Ray worker: the same ``aced train`` command, with this worker's Python."""
    cmd = [sys.executable] + cmd[1:]
    return execute(cmd, log)


class RayBackend:
    """Each run a Ray task with ``num_cpus = threads``; ``local`` starts (and stops) a Ray instance here."""

    def __init__(self, address: str, jobs: int, threads: int):
        try:
            import ray
        except ImportError:
            raise SweepError("--ray needs Ray: pip install 'aced-cli[ray]'") from None
        self.ray = ray
        self.own = address == "local"
        try:
            if self.own:
                ray.init(num_cpus=jobs * threads, include_dashboard=False, log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise SweepError(f"cannot reach a Ray cluster at '{address}': {str(exc).splitlines()[0]}") from None
        self.remote = ray.remote(num_cpus=threads, max_retries=0)(_ray_task)
        self.refs = {}
        self.log_size: dict = {}  # a task has started once its run's log grows (the folders are shared)
        self.seen: set = set()
        self.stopping = False

    def submit(self, spec: RunSpec, cmd: list[str]) -> None:
        self.log_size[spec.name] = spec.log.stat().st_size if spec.log.exists() else -1
        self.refs[self.remote.remote(cmd, str(spec.log))] = spec

    def pending(self) -> bool:
        return bool(self.refs)

    def started(self) -> list[RunSpec]:
        out = []
        for ref, spec in self.refs.items():
            if (
                ref not in self.seen
                and spec.started is None
                and spec.log.exists()
                and spec.log.stat().st_size > self.log_size[spec.name]
            ):
                self.seen.add(ref)
                out.append(spec)
        return out

    def poll(self, timeout: float):
        ready, _ = self.ray.wait(list(self.refs), num_returns=1, timeout=timeout)
        out = []
        for ref in ready:
            spec = self.refs.pop(ref)
            try:
                out.append((spec, *self.ray.get(ref)))
            except (
                self.ray.exceptions.TaskCancelledError,
                self.ray.exceptions.RayTaskError,
                self.ray.exceptions.WorkerCrashedError,
            ) as exc:
                code = 130 if self.stopping else 1
                out.append((spec, code, last_error(spec.log) or str(exc).splitlines()[0]))
        return out

    def stop(self) -> None:
        self.stopping = True
        for ref in self.refs:
            self.ray.cancel(ref)  # a running task gets KeyboardInterrupt: its run saves and exits

    def close(self) -> None:
        if self.own:
            self.ray.shutdown()
