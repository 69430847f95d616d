"""The ``ray`` backend of ``alcon benchmark``: episodes as Ray tasks (SPEC §13 ``--backend ray``).

- **Cluster.** ``address=None`` starts a local Ray instance with ``num_cpus=workers`` (and shuts it
  down at the end); an address joins a running cluster, whose size decides the parallelism, and
  is left running. A Ray already initialised in this process is used as it is and left running.
  The time ``ray.init`` took is handed to ``started`` (the benchmark logs it apart from the run).
- **Work.** The :class:`~alcon.eval.runner.RunConfig` goes into the object store once
  (``ray.put``); each job is one task running :func:`alcon.eval.benchmark.run_job` on its
  reference (Ray resolves it to the value in the worker). At most ``2 × workers`` tasks are in
  flight, so a long run does not queue every job up front, and results are yielded as they finish
  (``ray.wait``), to the single writer of ``episodes.sqlite`` in the main process.
- **Identical results.** A job draws its episode from ``default_rng([seed, episode])`` and its
  streams from ``[seed, episode, 1|2]`` (see :mod:`alcon.eval.runner`), so rows do not depend on
  which worker runs them, or when; only ``decision_ms_median`` (wall clock) differs from serial.
- **Finding the package.** Local workers run the driver's interpreter with its environment, so an
  installed or editable ``alcon`` imports there, and they start in the driver's working folder
  (relative workspace paths resolve as in the driver). A remote cluster needs ``alcon`` and the map
  files installed on its nodes at the same paths. The run's plugin modules travel in the
  ``RunConfig`` and are imported by each worker's first task (:func:`~alcon.eval.benchmark.run_job`):
  a file by its absolute path (on a remote cluster, at that path on every node), a
  ``package.module`` by name (installed where the workers run).

Needs the ``ray`` extra (``pip install 'alcon[ray]'``).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from alcon._extras import require
from alcon.errors import AlconError
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig

Job = tuple[int, tuple[str, ...]]

IN_FLIGHT_PER_WORKER: int = 2
"""Tasks in flight per worker: enough to keep every worker busy while results are written."""


def _task(run: RunConfig, job: Job, cwd: str | None) -> tuple[int, list[EpisodeRow]]:
    """Body of one Ray task (a module-level function, so workers import it by name)."""
    if cwd is not None and os.getcwd() != cwd and os.path.isdir(cwd):
        os.chdir(cwd)  # relative workspace paths mean what they mean in the driver
    from alcon.eval.benchmark import run_job

    return run_job(run, job)


def _init(ray: Any, workers: int, address: str | None) -> bool:
    """Connect to or start Ray; return whether this call started it (and must shut it down)."""
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "logging_level": logging.WARNING,
        "log_to_driver": True,
    }
    if address is None and not os.environ.get("RAY_ADDRESS"):
        kwargs["num_cpus"] = workers  # a local instance of exactly this size
    try:
        ray.init(address=address, **kwargs)
    except ConnectionError as err:
        raise AlconError(f"cannot connect to the Ray cluster at {address!r}: {err}") from None
    return True


def cluster_cpus(ray: Any) -> int:
    try:
        return max(1, int(ray.cluster_resources().get("CPU", 1)))
    except Exception:  # pragma: no cover - defensive: resources unknown
        return 1


def run_ray(
    run: RunConfig, jobs: Sequence[Job], workers: int, address: str | None,
    started: Callable[[float], None] | None = None,
) -> Iterator[tuple[int, list[EpisodeRow]]]:
    """Run ``jobs`` as Ray tasks; yield ``(episode, rows)`` in completion order. ``started`` is
    told the seconds spent connecting to or starting Ray (0 when it was running in this process)."""
    if workers < 1:
        raise AlconError(f"--workers must be >= 1, got {workers}")
    jobs = list(jobs)
    if not jobs:
        return
    ray = require("ray", "ray")
    t0 = time.perf_counter()
    own = _init(ray, workers, address)
    if started is not None:
        started(time.perf_counter() - t0)
    pending: list[Any] = []
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_task)
        run_ref = ray.put(run)
        cwd = os.getcwd() if address is None else None
        capacity = IN_FLIGHT_PER_WORKER * (workers if address is None else max(workers, cluster_cpus(ray)))
        queue = iter(jobs)

        def submit() -> bool:
            job = next(queue, None)
            if job is None:
                return False
            pending.append(remote.remote(run_ref, job, cwd))
            return True

        while len(pending) < capacity and submit():
            pass
        while pending:
            done, rest = ray.wait(pending, num_returns=1)
            pending[:] = rest
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayTaskError as err:
                cause = getattr(err, "cause", None)
                if isinstance(cause, AlconError):
                    raise AlconError(cause.problem, cause.source) from None  # one line, as with serial
                raise
            submit()
            yield result
    finally:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # pragma: no cover - best effort on the way out
                pass
        if own:
            ray.shutdown()
