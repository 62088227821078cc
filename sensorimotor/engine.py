"""Execution engines: fan work out over local processes or a Ray cluster (DESIGN §9).

Both engines have one method, `map(fn, items)`, which yields `fn(item)` for every item **in the order of
`items`**, whatever order the workers finish in. `fn` must be a picklable module-level function; it should
return its failures as values rather than raise when the caller wants the other items to go on.
"""

from __future__ import annotations

import os
import tempfile
import warnings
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


class LocalEngine:
    """Local processes (`concurrent.futures.ProcessPoolExecutor`); `jobs=1` runs in this process.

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
        with ProcessPoolExecutor(max_workers=min(self.jobs, len(items))) as pool:
            # Executor.map keeps the input order.
            yield from pool.map(fn, items)


class RayEngine:
    """Ray tasks: connects to `RAY_ADDRESS` if set, else starts a local runtime bound to 127.0.0.1.

    Ray is imported only when the engine is created, so it stays an optional extra (`pip install
    sensorimotor[ray]`).

    Args:
        jobs: maximum number of tasks in flight (>= 1); 0 or None means no limit beyond Ray's.
    """

    def __init__(self, jobs: int | None = None) -> None:
        try:
            import ray
        except ModuleNotFoundError as exc:
            raise UsageError("--engine ray needs the optional dependency ray: "
                             "pip install 'sensorimotor[ray]' (or use --engine local)") from exc
        self._ray = ray
        self.jobs = int(jobs) if jobs else 0
        if not ray.is_initialized():
            if os.environ.get("RAY_ADDRESS"):
                ray.init(address=os.environ["RAY_ADDRESS"])
            else:
                # Measured with Ray 2.60: even with the node address 127.0.0.1, its GCS, raylet and worker gRPC
                # servers listen on all interfaces and its runtime-env agent on the host's address; Ray offers no
                # setting to confine them. Say so, since it departs from the project's loopback-only rule.
                warnings.warn("a local Ray runtime listens beyond 127.0.0.1 (Ray's own services); set RAY_ADDRESS "
                              "to use an existing cluster, or use --engine local", RuntimeWarning, stacklevel=2)
                ray.init(_node_ip_address="127.0.0.1", include_dashboard=False,
                         _temp_dir=os.path.join(tempfile.gettempdir(), "ray"))

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        ray = self._ray
        remote = ray.remote(fn)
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
