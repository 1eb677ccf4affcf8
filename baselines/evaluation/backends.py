"""Where episodes run: local worker processes (the default) or Ray tasks.

:func:`run_episodes` cuts the episodes of all settings into chunks (a chunk is a unit of work;
the episodes of one scripted search setting in a chunk are stepped together on one batched
core, :func:`~.runner.run_chunk`) and hands them to a backend; rows are put back in setting
and run order, so every number is the same whatever ``jobs`` and the backend are.

* ``"local"``: a :class:`~concurrent.futures.ProcessPoolExecutor` of ``jobs`` processes. A
  worker that dies (killed, out of memory) breaks the pool: the chunks not finished are run
  again on a new pool, up to :data:`RESTARTS` times, then :class:`WorkerDied` says what was
  saved. Workers ignore Ctrl-C (the terminal sends it to every process of the command): the
  parent gets :class:`KeyboardInterrupt`, cancels the queued chunks and terminates the workers,
  so the command stops within a second or two. Workers also exit by themselves when the parent
  process is gone, so they never outlive it.
* ``"ray"``: every chunk is a Ray task, retried by Ray (``max_retries``) when its worker dies.
  Without an address a local Ray with ``jobs`` CPUs, listening on 127.0.0.1 only, is started
  (and stopped at the end); ``ray_address="auto"`` or an address joins a running cluster, and a
  cluster that cannot be joined is :class:`RayUnavailable` within about half a minute
  (:func:`~.ray_setup.init_ray`).

A :class:`~.journal.Journal` (optional) receives the rows of every finished chunk as they
arrive, so a killed run can be resumed (:meth:`~.journal.Journal.done`) to the same final
numbers. It is opened only once the backend is up, so a backend that fails to start leaves no
journal behind.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .journal import JOURNAL_VERSION, Done, Journal, JournalError, fingerprint  # noqa: F401
from .ray_setup import RayUnavailable, init_ray
from .runner import CHUNK_EPISODES, Setting, Task, run_chunk

__all__ = [
    "BACKENDS",
    "JOURNAL_VERSION",
    "RESTARTS",
    "Journal",
    "JournalError",
    "RayUnavailable",
    "WorkerDied",
    "init_ray",
    "run_episodes",
]

BACKENDS = ("local", "ray")
RESTARTS = 2
"""How often the local pool is rebuilt after a worker died, before giving up."""
RAY_RETRIES = 3
"""Ray's ``max_retries`` of a chunk whose worker died."""


class WorkerDied(RuntimeError):
    """A worker process died and the run could not be completed."""


def _progress_bar(total: int, desc: str, enabled: bool, initial: int = 0) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is optional (the eval extra)
        return None
    return tqdm(total=total, initial=initial, desc=desc, unit="ep", dynamic_ncols=True,
                leave=False)  # fmt: skip


def run_episodes(
    settings: Sequence[Setting],
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    *,
    progress: bool = False,
    desc: str = "episodes",
    backend: str = "local",
    ray_address: str | None = None,
) -> list[list[dict[str, Any]]]:
    """Run ``runs`` episodes of every setting on ``backend`` (module docstring).

    Episode ``i`` of every setting uses seed ``seed + i``; the rows are put back in order, so
    the result depends neither on ``jobs`` nor on the backend.

    Returns:
        One list of rows per setting, in run order; each row starts with the setting's tags and
        ``run``.
    """
    return execute(settings, runs, seed, jobs, progress=progress, desc=desc, backend=backend,
                   ray_address=ray_address)[0]  # fmt: skip


def check_counts(runs: int, jobs: int) -> None:
    """``runs`` and ``jobs`` checked (ValueError unless both are >= 1)."""
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")


def execute(
    settings: Sequence[Setting],
    runs: int,
    seed: int,
    jobs: int,
    *,
    progress: bool = False,
    desc: str = "episodes",
    backend: str = "local",
    ray_address: str | None = None,
    journal: Journal | None = None,
    resume: bool = False,
) -> tuple[list[list[dict[str, Any]]], list[float]]:
    """:func:`run_episodes`, plus the CPU seconds of each setting's episodes, with an optional
    journal (``resume``: skip the episodes it holds)."""
    check_counts(runs, jobs)
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    saved = journal.done() if (journal is not None and resume) else {}
    tasks: list[Task] = [
        (index, run, setting, seed + run)
        for index, setting in enumerate(settings)
        for run in range(runs)
        if (index, run) not in saved
    ]
    results: list[list[dict[str, Any] | None]] = [[None] * runs for _ in settings]
    cpu = [0.0] * len(settings)
    for (index, run), (row, seconds) in saved.items():
        results[index][run] = row
        cpu[index] += seconds
    bar: Any = None

    def collect(done: Done) -> None:
        if journal is not None:
            journal.add(done)
        for index, run, row, seconds in done:
            results[index][run] = row
            cpu[index] += seconds
        if bar is not None:
            bar.update(len(done))

    with _backend(backend, jobs, ray_address) as run_tasks:
        if journal is not None:  # only now: a backend that fails to start leaves no journal
            journal.open(resume)
        bar = _progress_bar(len(saved) + len(tasks), desc, progress, initial=len(saved))
        try:
            run_tasks(tasks, collect)
        finally:
            if bar is not None:
                bar.close()
            if journal is not None:
                journal.close(remove=False)
    return [[row for row in rows if row is not None] for rows in results], cpu


RunTasks = Callable[[list[Task], Callable[[Done], None]], None]


@contextlib.contextmanager
def _backend(backend: str, jobs: int, ray_address: str | None) -> Iterator[RunTasks]:
    """The backend, up (Ray started or joined), as a function that runs tasks."""
    if backend == "ray":
        with _ray_session(jobs, ray_address) as (ray, workers):
            yield lambda tasks, collect: _run_ray(ray, _chunks(tasks, workers), collect)
        return

    def run_local(tasks: list[Task], collect: Callable[[Done], None]) -> None:
        if jobs == 1 or len(tasks) <= 1:
            for chunk in _chunks(tasks, 1):
                collect(run_chunk(chunk))
        else:
            _run_local(_chunks(tasks, jobs), jobs, collect)

    yield run_local


def _chunks(tasks: list[Task], workers: int) -> list[list[Task]]:
    """About eight chunks per worker (load balance), each at most :data:`CHUNK_EPISODES`."""
    size = max(1, min(CHUNK_EPISODES, math.ceil(len(tasks) / (workers * 8)))) if tasks else 1
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


# -- local processes ----------------------------------------------------------------------------


def _start_worker(parent: int) -> None:
    """In a worker: ignore Ctrl-C, which the terminal sends to every process of the command (the
    parent stops the workers), and leave as soon as the parent process is gone (it cannot tell
    us when it is killed), so that no worker outlives the command."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # terminate() ends a worker at once

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


@contextlib.contextmanager
def _pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A process pool that, when its block fails (Ctrl-C, a failed write, a dead worker), drops
    the queued chunks and terminates its workers instead of waiting for their chunks."""
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker,
                               initargs=(os.getpid(),))  # fmt: skip
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        _stop(set(multiprocessing.active_children()) - before)  # the pool's workers
        raise
    pool.shutdown(wait=True)


def _stop(processes: set[Any]) -> None:
    """Terminate processes (SIGTERM), then kill those still running after a few seconds."""
    for process in processes:
        with contextlib.suppress(OSError):
            process.terminate()
    deadline = time.monotonic() + 5
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            with contextlib.suppress(OSError):
                process.kill()
            process.join(1)


def _run_local(chunks: list[list[Task]], jobs: int, collect: Callable[[Done], None]) -> None:
    pending = list(range(len(chunks)))
    for attempt in range(RESTARTS + 1):
        try:
            with _pool(min(jobs, len(pending))) as pool:
                futures = {pool.submit(run_chunk, chunks[k]): k for k in pending}
                for future in as_completed(futures):
                    collect(future.result())
                    pending.remove(futures[future])
            return
        except BrokenProcessPool:
            episodes = sum(len(chunks[k]) for k in pending)
            if attempt < RESTARTS:
                print(f"a worker process died; running its {episodes} unfinished episodes again "
                      f"on a new pool (restart {attempt + 1} of {RESTARTS})",
                      file=sys.stderr)  # fmt: skip
            if attempt == RESTARTS:
                raise WorkerDied(
                    f"a worker process died {RESTARTS + 1} times; {episodes} episodes were not "
                    "run (the finished ones are in the journal: rerun with --resume)"
                ) from None


# -- Ray ----------------------------------------------------------------------------------------
@contextlib.contextmanager
def _ray_session(jobs: int, address: str | None) -> Iterator[tuple[Any, int]]:
    """Ray, initialised here unless it already is (:func:`init_ray`), and the number of CPUs
    the tasks can use; shut down at the end only if started here."""
    ray = sys.modules.get("ray")  # not imported before init_ray: it sets Ray's options first
    started = ray is None or not ray.is_initialized()
    if started:
        ray = init_ray(jobs, address)
    try:
        workers = max(1, int(ray.cluster_resources().get("CPU", jobs)))
        yield ray, workers
    finally:
        if started:
            ray.shutdown()


def _run_ray(ray: Any, chunks: list[list[Task]], collect: Callable[[Done], None]) -> None:
    """Every chunk a task; a task whose worker dies is run again by Ray (``max_retries``). On
    Ctrl-C (or a failed write) the tasks not finished are cancelled."""
    remote = ray.remote(max_retries=RAY_RETRIES, retry_exceptions=False)(run_chunk)
    waiting = [remote.remote(chunk) for chunk in chunks]
    try:
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            for ref in ready:
                try:
                    collect(ray.get(ref))
                except ray.exceptions.WorkerCrashedError as exc:  # retries used up
                    raise WorkerDied(f"a Ray worker died {RAY_RETRIES + 1} times: {exc}") from None
    except BaseException:
        for ref in waiting:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise
