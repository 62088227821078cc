"""Execution engines: fan work out over local processes or a Ray cluster (DESIGN §9).

Both engines have one method, `map(fn, items)`, which yields `fn(item)` for every item **in the order of
`items`**, whatever order the workers finish in. `fn` must be a picklable module-level function; it should
return its failures as values rather than raise when the caller wants the other items to go on.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol, TypeVar

from sensorimotor.errors import UsageError

T = TypeVar("T")
R = TypeVar("R")

#: The valid engine names, for `--engine` and `get_engine`.
ENGINE_NAMES = ("local", "ray")


class Engine(Protocol):
    """What every engine provides."""

    jobs: int

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        """Yield `fn(item)` for each item, in the order of `items`."""
        ...


def check_jobs(jobs: int | None) -> None:
    """Refuse a negative `--jobs` (0 or None: one per CPU)."""
    if jobs is not None and jobs < 0:
        raise UsageError(f"invalid --jobs {jobs}: use a positive number of workers, or 0 for one per CPU")


#: set in each worker process to the number of workers: how many recordings may run at once (a recording
#: then keeps its log's compression on its own thread when no core is free for a second one)
WORKERS_ENV = "SENSORIMOTOR_WORKERS"


def _worker_init(parent: int, workers: int) -> None:
    """Worker initialiser: the workers' count in `SENSORIMOTOR_WORKERS`, and `_die_with_parent`."""
    os.environ[WORKERS_ENV] = str(workers)
    _die_with_parent(parent)


def _die_with_parent(parent: int) -> None:
    """Worker initialiser: on Linux, a worker gets SIGKILL when its parent dies (`PR_SET_PDEATHSIG`), so a
    killed command leaves no orphans that go on writing its outputs.

    A worker ignores SIGINT: a Ctrl-C at the terminal reaches the whole process group, and the parent, not each
    worker, decides what it stops (`_stop`: SIGTERM, then SIGKILL); an interrupted idle
    worker would otherwise print a traceback, and an MLP fit would swallow it."""
    import signal
    import sys

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the call: nothing would signal us
        os._exit(1)


#: Seconds a worker sent SIGTERM gets to exit (code that handles SIGTERM may close its files) before it is killed.
STOP_GRACE_S = 5.0


def _stop(pool: ProcessPoolExecutor, grace_s: float = STOP_GRACE_S) -> None:
    """Shut `pool` down now: queued items cancelled, workers sent SIGTERM, those still alive after `grace_s`
    killed. A plain `shutdown(wait=True)` would run every item already handed to a worker to its end: minutes of
    recording or MLP training after a Ctrl-C."""
    import time

    # private, but 3.11 has no terminate_workers; taken before shutdown, which forgets them
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + grace_s
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
    for proc in procs:
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
    # Let the pool's manager thread see its workers gone and close its wake-up pipe: otherwise the interpreter's
    # exit hook (`concurrent.futures.process._python_exit`) can write to that pipe while the thread closes it,
    # and print "Exception ignored ... Bad file descriptor" after our one-line message.
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(grace_s)


class LocalEngine:
    """Local processes (`concurrent.futures.ProcessPoolExecutor`); `jobs=1` runs in this process. Each worker
    process has `SENSORIMOTOR_WORKERS` set to the number of workers (a recording then leaves its log's
    compression on its own thread when no core is free for a second one: `chunk_worker.use_thread`).

    Args:
        jobs: number of worker processes (>= 1); 0 or None means one per CPU.
    """

    def __init__(self, jobs: int | None = 1) -> None:
        if jobs is None or jobs == 0:
            jobs = os.cpu_count() or 1
        check_jobs(jobs)
        self.jobs = int(jobs)

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        items = list(items)
        if self.jobs == 1 or len(items) <= 1:
            # No pool: cheaper, and exceptions/tracebacks stay in this process.
            for item in items:
                yield fn(item)
            return
        workers = min(self.jobs, len(items))
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(os.getpid(), workers))
        try:
            # Executor.map keeps the input order.
            yield from pool.map(fn, items)
        except BaseException:  # Ctrl-C, a failed item, or a caller that stopped reading
            _stop(pool)
            raise
        pool.shutdown(wait=True)


class RayEngine:
    """Ray tasks: connects to `RAY_ADDRESS` if set, else starts a local runtime (`sensorimotor.ray_runtime`:
    node address 127.0.0.1, its temp files and token in a private temp folder, its listeners printed once).

    Ray is imported only when the engine is created, so it stays an optional extra (`pip install
    sensorimotor[ray]`). A task whose worker dies is retried by Ray (`max_retries`).

    Args:
        jobs: maximum number of tasks in flight (>= 1); with a local runtime also its CPUs. 0 or None: no
            limit beyond the cluster's, which needs `RAY_ADDRESS` (a local runtime needs a number).
    """

    def __init__(self, jobs: int | None = None, max_retries: int = 3) -> None:
        if jobs is not None and jobs < 0:
            raise UsageError(f"invalid --jobs {jobs}: use a positive number")
        try:
            import ray
        except ModuleNotFoundError as exc:
            raise UsageError("--engine ray needs the optional dependency ray: "
                             "pip install 'sensorimotor[ray]' (or use --engine local)") from exc
        self._ray = ray
        self.jobs = int(jobs) if jobs else 0
        self.max_retries = max_retries
        if not ray.is_initialized():
            if os.environ.get("RAY_ADDRESS"):
                ray.init(address=os.environ["RAY_ADDRESS"])
            else:
                if not self.jobs:
                    raise UsageError(f"--jobs {jobs} with --engine ray needs a cluster: set RAY_ADDRESS, or give "
                                     "--jobs N (>= 1) for a local Ray runtime of N CPUs")
                from sensorimotor import ray_runtime

                ray_runtime.start(ray, self.jobs)

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        ray = self._ray
        remote = ray.remote(max_retries=self.max_retries)(fn)
        items = list(items)
        limit = self.jobs or len(items) or 1
        refs: list[Any] = []
        next_out = 0
        for item in items:
            refs.append(remote.remote(item))
            # Bound the tasks in flight; results still come out in input order.
            while len(refs) - next_out >= limit:
                yield ray.get(refs[next_out])
                next_out += 1
        while next_out < len(refs):
            yield ray.get(refs[next_out])
            next_out += 1


def get_engine(name: str, jobs: int | None = 1) -> Engine:
    """The engine called `name` ("local" or "ray") with `jobs` workers.

    Raises:
        UsageError: `name` is not a known engine (the message lists the valid names).
    """
    if name == "local":
        return LocalEngine(jobs)
    if name == "ray":
        return RayEngine(jobs)
    raise UsageError(f"unknown engine {name!r}: valid engines are {', '.join(ENGINE_NAMES)}")
