"""Where episodes run: local worker processes (the default) or Ray tasks.

:func:`run_episodes` cuts the episodes of all settings into chunks (a chunk is a unit of work;
the episodes of one scripted search setting in a chunk are stepped together on one batched
core, :func:`~.runner.run_chunk`) and hands them to a backend; rows are put back in setting
and run order, so every number is the same whatever ``jobs`` and the backend are.

* ``"local"``: a :class:`~concurrent.futures.ProcessPoolExecutor` of ``jobs`` processes. A
  worker that dies (killed, out of memory) breaks the pool: the chunks not finished are run
  again on a new pool, up to :data:`RESTARTS` times, then :class:`WorkerDied` says what was
  saved. Workers exit by themselves when the parent process is gone, so they never outlive it.
* ``"ray"``: every chunk is a Ray task, retried by Ray (``max_retries``) when its worker dies.
  Without an address a local Ray with ``jobs`` CPUs, listening on 127.0.0.1 only, is started
  (and stopped at the end);
  ``ray_address="auto"`` or an address joins a running cluster.

A :class:`Journal` (optional) receives the rows of every finished chunk as they arrive, so a
killed run can be resumed (:meth:`Journal.done`) to the same final numbers.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from .io import jsonable
from .runner import CHUNK_EPISODES, Setting, Task, run_chunk

__all__ = ["BACKENDS", "RESTARTS", "Journal", "WorkerDied", "init_ray", "run_episodes"]

BACKENDS = ("local", "ray")
RESTARTS = 2
"""How often the local pool is rebuilt after a worker died, before giving up."""
RAY_RETRIES = 3
"""Ray's ``max_retries`` of a chunk whose worker died."""

Done = list[tuple[int, int, dict[str, Any], float]]  # (setting index, run, row, CPU seconds)


class WorkerDied(RuntimeError):
    """A worker process died and the run could not be completed."""


def fingerprint(settings: Sequence[Setting], runs: int, seed: int) -> str:
    """What identifies a run: its settings, runs and first seed (not ``jobs`` or backend)."""
    data = [
        [s.algo, s.env_kwargs, s.policy_kwargs, s.env, s.tags, s.trace, s.premerge, s.record]
        for s in settings
    ]
    text = json.dumps(jsonable([data, runs, seed]), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


class Journal:
    """Rows appended to ``path`` (JSON lines) as chunks finish; a killed run resumes from it.

    The first line names the run (:func:`fingerprint`); resuming with other settings is
    refused. Each later line is one episode: its setting index, run, row and CPU seconds.
    """

    def __init__(self, path: str | os.PathLike, settings: Sequence[Setting], runs: int, seed: int):
        self.path = Path(path)
        self.fingerprint = fingerprint(settings, runs, seed)
        self._handle: Any = None

    def exists(self) -> bool:
        return self.path.exists()

    def done(self) -> dict[tuple[int, int], tuple[dict[str, Any], float]]:
        """The episodes saved so far, ``{(index, run): (row, cpu)}`` (empty if no journal).

        Raises:
            ValueError: the journal belongs to another run.
        """
        if not self.path.exists():
            return {}
        out: dict[tuple[int, int], tuple[dict[str, Any], float]] = {}
        with open(self.path) as handle:
            lines = handle.read().splitlines()
        if not lines:
            return {}
        head = json.loads(lines[0])
        if head.get("fingerprint") != self.fingerprint:
            raise ValueError(
                f"the journal {self.path} belongs to another run (other settings, runs or "
                "seed); remove it or choose another --name"
            )
        for line in lines[1:]:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:  # a line cut short by the crash
                continue
            out[entry["index"], entry["run"]] = (entry["row"], entry["cpu"])
        return out

    def open(self, resume: bool) -> None:
        """Start writing: append to the journal when resuming, else start a new one."""
        fresh = not (resume and self.path.exists())
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle = open(self.path, "w" if fresh else "a")  # kept open while the run lasts
        if fresh:
            self._handle.write(json.dumps({"fingerprint": self.fingerprint, "version": 1}) + "\n")
            self._flush()

    def add(self, done: Done) -> None:
        for index, run, row, cpu in done:
            entry = {"index": index, "run": run, "row": jsonable(row, False), "cpu": cpu}
            self._handle.write(json.dumps(entry) + "\n")
        self._flush()

    def _flush(self) -> None:
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self, remove: bool) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None
        if remove and self.path.exists():
            self.path.unlink()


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
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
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
    bar = _progress_bar(len(saved) + len(tasks), desc, progress, initial=len(saved))

    def collect(done: Done) -> None:
        if journal is not None:
            journal.add(done)
        for index, run, row, seconds in done:
            results[index][run] = row
            cpu[index] += seconds
        if bar is not None:
            bar.update(len(done))

    if journal is not None:
        journal.open(resume)
    try:
        if backend == "ray":
            with _ray_session(jobs, ray_address) as (ray, workers):
                _run_ray(ray, _chunks(tasks, workers), collect)
        elif jobs == 1 or len(tasks) <= 1:
            for chunk in _chunks(tasks, 1):
                collect(run_chunk(chunk))
        else:
            _run_local(_chunks(tasks, jobs), jobs, collect)
    finally:
        if bar is not None:
            bar.close()
        if journal is not None:
            journal.close(remove=False)
    return [[row for row in rows if row is not None] for rows in results], cpu


def _chunks(tasks: list[Task], workers: int) -> list[list[Task]]:
    """About eight chunks per worker (load balance), each at most :data:`CHUNK_EPISODES`."""
    size = max(1, min(CHUNK_EPISODES, math.ceil(len(tasks) / (workers * 8)))) if tasks else 1
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


# -- local processes ----------------------------------------------------------------------------


def _exit_with_parent(parent: int) -> None:
    """In a worker: leave as soon as the parent process is gone (it cannot tell us when it is
    killed), so that no worker outlives the command."""

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


def _run_local(chunks: list[list[Task]], jobs: int, collect: Callable[[Done], None]) -> None:
    pending = list(range(len(chunks)))
    for attempt in range(RESTARTS + 1):
        try:
            with ProcessPoolExecutor(
                max_workers=min(jobs, len(pending)),
                initializer=_exit_with_parent,
                initargs=(os.getpid(),),
            ) as pool:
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


def init_ray(jobs: int, address: str | None) -> Any:
    """``ray.init``: a new local Ray of ``jobs`` CPUs that listens on the loopback interface only
    (``address=None``; never an existing cluster found through ``RAY_ADDRESS`` or Ray's
    ``/tmp/ray/ray_current_cluster``), or the cluster at ``address`` (``"auto"`` or
    ``host:port``).

    Ray would otherwise bind its servers on every interface even when started for one machine;
    its switch for a loopback-only node is ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, set here
    while the node starts (the processes it starts keep it) and restored afterwards.
    """
    try:
        import ray
        from ray._private import ray_constants
    except ImportError:
        raise ValueError("backend 'ray' needs Ray: pip install 'uavsurv[ray]'") from None
    if address is not None:
        ray.init(address=address, log_to_driver=False)
        return ray
    key = ray_constants.ENABLE_RAY_CLUSTERS_ENV_VAR
    before_env, before = os.environ.get(key), ray_constants.ENABLE_RAY_CLUSTER
    os.environ[key], ray_constants.ENABLE_RAY_CLUSTER = "0", False
    try:
        # "local": a new instance even when RAY_ADDRESS or /tmp/ray/ray_current_cluster names
        # a running one (without it Ray would try to join that and refuse num_cpus)
        ray.init(address="local", num_cpus=jobs, include_dashboard=False, log_to_driver=False)
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = before
        if before_env is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = before_env
    return ray


@contextlib.contextmanager
def _ray_session(jobs: int, address: str | None) -> Iterator[tuple[Any, int]]:
    """Ray, initialised here unless it already is (:func:`init_ray`), and the number of CPUs
    the tasks can use; shut down at the end only if started here."""
    try:
        import ray
    except ImportError:
        raise ValueError("backend 'ray' needs Ray: pip install 'uavsurv[ray]'") from None
    started = not ray.is_initialized()
    if started:
        init_ray(jobs, address)
    try:
        workers = max(1, int(ray.cluster_resources().get("CPU", jobs)))
        yield ray, workers
    finally:
        if started:
            ray.shutdown()


def _run_ray(ray: Any, chunks: list[list[Task]], collect: Callable[[Done], None]) -> None:
    """Every chunk a task; a task whose worker dies is run again by Ray (``max_retries``)."""
    remote = ray.remote(max_retries=RAY_RETRIES, retry_exceptions=False)(run_chunk)
    waiting = [remote.remote(chunk) for chunk in chunks]
    while waiting:
        ready, waiting = ray.wait(waiting, num_returns=1)
        for ref in ready:
            try:
                collect(ray.get(ref))
            except ray.exceptions.WorkerCrashedError as exc:  # retries used up
                raise WorkerDied(f"a Ray worker died {RAY_RETRIES + 1} times: {exc}") from None
