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
  (:func:`init_ray`).

A :class:`Journal` (optional) receives the rows of every finished chunk as they arrive, so a
killed run can be resumed (:meth:`Journal.done`) to the same final numbers. It is opened only
once the backend is up, so a backend that fails to start leaves no journal behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import ipaddress
import json
import math
import multiprocessing
import os
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from .io import atomic_write, jsonable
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
JOURNAL_VERSION = 2
"""The journal's format: 2 has a checksum on every row (1, without, is refused)."""

Done = list[tuple[int, int, dict[str, Any], float]]  # (setting index, run, row, CPU seconds)


class WorkerDied(RuntimeError):
    """A worker process died and the run could not be completed."""


class JournalError(ValueError):
    """A journal that cannot be resumed from: another run's, an older format, a damaged line.
    The message names the file and the line and says what to do."""


class RayUnavailable(ConnectionError):
    """The Ray cluster at ``ray_address`` cannot be joined, or a local Ray cannot be kept on
    the loopback interface (the message says why)."""


def fingerprint(settings: Sequence[Setting], runs: int, seed: int) -> str:
    """What identifies a run: its settings, runs and first seed (not ``jobs`` or backend)."""
    data = [
        [s.algo, s.env_kwargs, s.policy_kwargs, s.env, s.tags, s.trace, s.premerge, s.record]
        for s in settings
    ]
    text = json.dumps(jsonable([data, runs, seed]), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


_ROW_KEYS = ("index", "run", "row", "cpu", "sha256")


def _row_digest(run_fingerprint: str, index: int, run: int, row: Any, cpu: float) -> str:
    """A row's checksum: its content and the run it belongs to (a row copied from another
    run's journal does not match)."""
    text = json.dumps([run_fingerprint, index, run, row, cpu])
    return hashlib.sha256(text.encode()).hexdigest()


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


_ROW_START = b'{"index": '
"""How every row line starts (``json.dumps`` of the entry)."""


def _cut_row(tail: bytes) -> bool:
    """Whether a last line without its newline is what a write stopped midway leaves: the start
    of a row line, maybe followed by the zeros a file system leaves after a power cut."""
    text = tail.rstrip(b"\0")
    if not text.isascii():
        return False
    try:
        json.loads(text)
    except ValueError:  # a row cut short is never whole JSON: its closing brace comes last
        return text.startswith(_ROW_START) or _ROW_START.startswith(text)
    return False


class Journal:
    """Rows appended to ``path`` (JSON lines) as chunks finish; a killed run resumes from it.

    The first line names the run (:func:`fingerprint`) and the format (:data:`JOURNAL_VERSION`);
    it is written atomically when the journal is created. Each later line is one episode: its
    setting index, run, row, CPU seconds and a SHA-256 of these and the run's fingerprint.
    Lines are appended with unbuffered writes and an ``fsync`` per chunk.

    When resuming, every line is checked (:meth:`done`): the header (this run's, this format), and
    per row the keys, the index and run in range, the CPU seconds and the checksum; a duplicate
    row must be identical. A line that fails is a :class:`JournalError` naming the file and the
    line number. One exception: a last line without its newline that is not a valid row is what
    a kill (or a full disk) in the middle of a write leaves; it is dropped (:attr:`dropped` holds
    its line number, for the caller's warning), cut off the file when it is reopened, and its
    episodes are run again. A journal of version 1 (no checksums) cannot be checked and is
    refused. The checksums detect damage and edits by hand, not a forger who recomputes them.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        settings: Sequence[Setting],
        runs: int,
        seed: int,
        on_open: Callable[[], None] | None = None,
    ):
        self.path = Path(path)
        self.on_open = on_open
        """Called when the journal is opened for writing, i.e. once the backend is up (the
        command removes an earlier run's outputs there, so a run that cannot start keeps them)."""
        self.fingerprint = fingerprint(settings, runs, seed)
        self.n_settings = len(settings)
        self.runs = runs
        self.episodes = 0
        """Episodes in the file (after :meth:`done`, :meth:`open` and each :meth:`add`)."""
        self.dropped: int | None = None
        """The line number of a cut last line that :meth:`done` dropped, else ``None``."""
        self._fd: int | None = None
        self._valid = 0  # bytes of the file that hold whole, valid lines (done())
        self._newline = False  # the valid part ends without a newline (a last row without it)
        self._checked = False  # done() read the file and nothing was written since
        self._saved: dict[tuple[int, int], tuple[dict[str, Any], float]] = {}

    def exists(self) -> bool:
        return self.path.exists()

    def done(self) -> dict[tuple[int, int], tuple[dict[str, Any], float]]:
        """The episodes saved so far, ``{(index, run): (row, cpu)}`` (empty if no journal).

        Raises:
            JournalError: the journal belongs to another run, is of an older format, or a line
                is damaged (the message names the file and the line).
        """
        if self._checked:  # read and checked, nothing written since
            return dict(self._saved)
        self.dropped, self._valid, self._newline, self.episodes = None, 0, False, 0
        if not self.path.exists():
            return {}
        data = self.path.read_bytes()
        if not data:  # nothing was written (an empty file holds no episode to lose)
            return {}
        lines = data.split(b"\n")
        tail = lines.pop()  # b"" when the file ends with a newline, else its cut last line
        if not lines:
            raise JournalError(f"{self.path} line 1: the header is cut short; the file holds no "
                               "episode: remove it and run again without --resume")  # fmt: skip
        self._check_header(lines[0])
        out: dict[tuple[int, int], tuple[dict[str, Any], float]] = {}
        valid = len(lines[0]) + 1
        for number, line in enumerate(lines[1:], start=2):
            self._keep(out, number, self._row(line, number))
            valid += len(line) + 1
        if tail:
            number = len(lines) + 1
            try:
                entry = self._row(tail, number)
            except JournalError:
                if not _cut_row(tail):
                    raise
                self.dropped = number
            else:
                self._keep(out, number, entry)
                valid += len(tail)
                self._newline = True
        self._valid = valid
        self.episodes = len(out)
        self._saved, self._checked = out, True
        return dict(out)

    def _check_header(self, line: bytes) -> None:
        where = f"{self.path} line 1"
        try:
            head = json.loads(line.decode("ascii"))
        except ValueError:  # JSONDecodeError and UnicodeDecodeError
            head = None
        if not isinstance(head, dict) or not isinstance(head.get("fingerprint"), str):
            raise JournalError(f"{where}: not the header of an evaluation journal: remove the "
                               "file and run again without --resume")  # fmt: skip
        if head.get("version") != JOURNAL_VERSION:
            if head.get("version") == 1:
                raise JournalError(
                    f"{self.path} is a journal of an older version of uavsurv (format 1, rows "
                    "without checksums) that cannot be checked: remove it and run again without "
                    "--resume"
                )
            raise JournalError(f"{where}: unknown journal format {head.get('version')!r} "
                               f"(this version writes {JOURNAL_VERSION}): remove the file and run "
                               "again without --resume")  # fmt: skip
        if head["fingerprint"] != self.fingerprint:
            raise JournalError(
                f"the journal {self.path} belongs to another run (other settings, runs or "
                "seed); remove it or choose another --name"
            )

    def _row(self, line: bytes, number: int) -> tuple[int, int, dict[str, Any], float]:
        """One row line, checked (:class:`JournalError` naming the line if it fails)."""

        def bad(problem: str) -> JournalError:
            return JournalError(f"{self.path} line {number}: {problem}; delete that line to "
                                "resume without it, or remove the file and run again without "
                                "--resume")  # fmt: skip

        try:
            entry = json.loads(line.decode("ascii"))  # the journal is written in ASCII
        except UnicodeDecodeError:
            raise bad("not text (binary data)") from None
        except ValueError:
            raise bad("not a JSON line") from None
        if not isinstance(entry, dict) or sorted(entry) != sorted(_ROW_KEYS):
            raise bad("not an episode row (an object with the keys " + ", ".join(_ROW_KEYS) + ")")
        index, run, row, cpu, digest = (entry[key] for key in _ROW_KEYS)
        if not _is_int(index) or not 0 <= index < self.n_settings:
            raise bad(f"index {index!r} is not a setting of this run (0 to {self.n_settings - 1})")
        if not _is_int(run) or not 0 <= run < self.runs:
            raise bad(f"run {run!r} is not a run of this evaluation (0 to {self.runs - 1})")
        if not isinstance(row, dict):
            raise bad("its row is not an object")
        number_ = isinstance(cpu, (int, float)) and not isinstance(cpu, bool)
        if not number_ or not math.isfinite(cpu) or cpu < 0:
            raise bad(f"cpu {cpu!r} is not a number of seconds")
        if digest != _row_digest(self.fingerprint, index, run, row, cpu):
            raise bad("its checksum does not match (the line was changed after it was written)")
        return index, run, row, float(cpu)

    def _keep(self, out: dict, number: int, entry: tuple[int, int, dict[str, Any], float]) -> None:
        index, run, row, cpu = entry
        if (index, run) in out and out[index, run] != (row, cpu):
            raise JournalError(f"{self.path} line {number}: a second, different row for setting "
                               f"{index}, run {run}: remove the file and run again without "
                               "--resume")  # fmt: skip
        out[index, run] = (row, cpu)

    def open(self, resume: bool) -> None:
        """Start writing: append to the journal when resuming (after cutting off a dropped last
        line), else start a new one (its header written atomically)."""
        if resume and self.path.exists() and not self._checked:
            self.done()  # what is valid now
        self._checked = False
        if self.on_open is not None:
            self.on_open()
        if resume and self._valid:
            os.truncate(self.path, self._valid)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
            if self._newline:
                self._append(b"\n")
                self._newline = False
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        header = {"fingerprint": self.fingerprint, "version": JOURNAL_VERSION}
        with atomic_write(self.path) as handle:
            handle.write(json.dumps(header) + "\n")
        self.episodes = 0
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def add(self, done: Done) -> None:
        """Append the rows of a finished chunk and ``fsync`` them.

        Raises:
            OSError: the write failed (``filename`` is the journal); the rows written before
                are intact, a line cut short is dropped when resuming.
        """
        lines = []
        for index, run, row, cpu in done:
            row, cpu = jsonable(row, False), float(cpu)
            digest = _row_digest(self.fingerprint, index, run, row, cpu)
            entry = {"index": index, "run": run, "row": row, "cpu": cpu, "sha256": digest}
            lines.append(json.dumps(entry) + "\n")
        self._checked = False
        self._append("".join(lines).encode("ascii"))
        self.episodes += len(done)

    def _append(self, data: bytes) -> None:
        try:
            self._write(data)
            os.fsync(self._fd)
        except OSError as exc:
            if exc.filename is None:
                exc.filename = str(self.path)
            raise

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:  # os.write may write part of the data (a full disk)
            view = view[os.write(self._fd, view) :]

    def close(self, remove: bool) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = None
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

RAY_REACH_TIMEOUT = 10.0
"""Seconds to wait for a TCP connection to the cluster's address before Ray is asked to join."""
_RAY_JOIN_ENV = {
    # Ray's attempts to reach the GCS when joining (20 by default, ~1 s apart; node.py).
    "RAY_gcs_server_port_wait_time_s": "1",
    # Ray's wait for the GCS in each attempt (30 s by default; a RayConfig value, read when
    # Ray is first imported: it applies only if Ray was not imported before).
    "RAY_py_gcs_connect_timeout_s": "10",
}
"""Ray's settings while joining a cluster, unless set in the environment: a port that answers
but not as a Ray head is given up on in about 20 s (measured) rather than after minutes of
retries; a head that refuses this driver's token fails in about 3 s."""
_RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's switch for a node on the loopback interface: ``0`` makes Ray take 127.0.0.1 as this
machine's address (the node's address and the one its servers bind to, and what ``localhost``
in a ``HOST:PORT`` becomes). Ray reads it when it is first imported."""
_RAY_SUPPORTED = "Ray 2.60 (the version of the ray extra: pip install 'uavsurv[ray]')"
_LOCALHOST = ("localhost", "127.0.0.1", "::1")
"""The hosts Ray replaces by this machine's address when it joins (``is_localhost``)."""


def init_ray(jobs: int, address: str | None) -> Any:
    """``ray.init``: a new local Ray of ``jobs`` CPUs that listens on the loopback interface only
    (``address=None``; never an existing cluster found through ``RAY_ADDRESS`` or Ray's
    ``/tmp/ray/ray_current_cluster``), or the cluster at ``address`` (``"auto"`` or
    ``host:port``).

    Ray would otherwise bind its servers on every interface even when started for one machine;
    its switch for a loopback-only node is ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, set here
    while the node starts (the processes it starts keep it) and restored afterwards. Ray reads
    it when first imported: if Ray is imported here for the first time, that is all (and Ray
    keeps the switch for the rest of the process); if it was imported before with the switch
    on, the value Ray read is replaced while the node starts (a private name of Ray's, in
    :data:`_RAY_SUPPORTED`; :func:`_loopback_node`). The dashboard is not started.

    Joining: the address is resolved as Ray documents it (:func:`_bootstrap_address`) and a TCP
    connection to it is tried first (:data:`RAY_REACH_TIMEOUT`), so that a closed port, an
    unknown host or a network that drops the packets fails within seconds; Ray's own retries
    are then bounded (:data:`_RAY_JOIN_ENV`), so a server that is not a Ray head, or refuses
    this driver (token authentication), fails in at most about half a minute. ``sys.argv[0]``
    and ``__main__.__file__`` are given strings if they are ``None`` (:func:`_name_the_script`).

    Raises:
        ValueError: Ray is not installed.
        RayUnavailable: the cluster at ``address`` cannot be joined, or ``address`` is not the
            address of one; or a local Ray cannot be kept on the loopback interface with this
            Ray version. The message says why and what to try.
    """
    _name_the_script()
    if address is not None:
        return _join_ray(address)
    with _environ({_RAY_LOOPBACK_ENV: "0"}):
        ray = _import_ray()
        with _loopback_node(ray):
            # "local": a new instance even when RAY_ADDRESS or /tmp/ray/ray_current_cluster
            # names a running one (without it Ray would try to join that and refuse num_cpus)
            ray.init(address="local", num_cpus=jobs, include_dashboard=False, log_to_driver=False)
    return ray


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ValueError("backend 'ray' needs Ray: pip install 'uavsurv[ray]'") from None
    return ray


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a host name
        return False


@contextlib.contextmanager
def _loopback_node(ray: Any) -> Iterator[None]:
    """While the block runs, Ray takes 127.0.0.1 as this machine's address for a new node.

    Nothing to do when Ray already does (``ray.util.get_node_ip_address``: Ray was first
    imported with ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, or the machine has no other
    address). Else Ray was imported before with the switch on and the value it read then is
    replaced, then restored: Ray has no public option for it (``ray.init(_node_ip_address=
    "127.0.0.1")`` and ``ray start --node-ip-address 127.0.0.1`` turn 127.0.0.1 into the
    machine's address unless the switch is off).

    Raises:
        RayUnavailable: this Ray has no such switch (not :data:`_RAY_SUPPORTED`).
    """
    if _is_loopback(ray.util.get_node_ip_address()):
        yield
        return
    constants = _ray_constants(ray)
    before = constants.ENABLE_RAY_CLUSTER
    constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = before


def _ray_constants(ray: Any) -> Any:
    """Ray's module that holds the value of the loopback switch it read at import."""
    try:
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER  # noqa: B018 (is it there)
    except (ImportError, AttributeError):
        raise RayUnavailable(
            f"Ray {getattr(ray, '__version__', '?')} was imported before the local Ray was "
            "started, and it has no switch (ray._private.ray_constants.ENABLE_RAY_CLUSTER) to "
            "keep a node on 127.0.0.1 once imported; supported: "
            f"{_RAY_SUPPORTED}; or set {_RAY_LOOPBACK_ENV}=0 before Ray is first imported"
        ) from None
    return ray_constants


def _name_the_script() -> None:
    """Give ``sys.argv[0]`` and ``__main__.__file__`` strings if they are ``None``, which
    ``python -m`` through a checkout's alias of the installed package (``baselines/_alias.py``:
    its module specs have no origin) leaves them: Ray's driver takes the script's folder from
    the one (``os.path.realpath``) and its name from the other, and fails on ``None``. ``"-m"``
    is what Python itself puts in ``sys.argv[0]`` while it looks for the module (Ray then adds
    no folder to the workers' path for it); the name is ``python -m <module>``."""
    if sys.argv and not isinstance(sys.argv[0], str):
        sys.argv[0] = "-m"
    main = sys.modules.get("__main__")
    if main is not None and hasattr(main, "__file__") and main.__file__ is None:
        spec = getattr(main, "__spec__", None)
        main.__file__ = f"python -m {spec.name}" if spec is not None else "-m"


@contextlib.contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``values`` set while the block runs (earlier values restored)."""
    before = {key: os.environ.get(key) for key in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _ray_temp_dir() -> Path:
    """Ray's folder for the files of its sessions: ``$RAY_TMPDIR/ray``, on Linux
    ``$TMPDIR/ray``, else ``/tmp/ray`` (Linux, macOS) or the system's temporary folder."""
    if "RAY_TMPDIR" in os.environ:
        return Path(os.environ["RAY_TMPDIR"], "ray")
    if sys.platform.startswith("linux") and "TMPDIR" in os.environ:
        return Path(os.environ["TMPDIR"], "ray")
    if sys.platform.startswith(("linux", "darwin")):
        return Path("/tmp/ray")
    return Path(tempfile.gettempdir(), "ray")


def _split_address(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` or ``[IPv6]:PORT``, else ``None``."""
    if address.startswith("["):
        host, close, port = address[1:].partition("]:")
        if not close:
            return None
    else:
        host, _, port = address.rpartition(":")
        if ":" in host:  # an IPv6 address needs its brackets
            return None
    if not host or "/" in host or not port.isascii() or not port.isdigit():
        return None
    if not 1 <= int(port) <= 65535:
        return None
    return host, int(port)


def _bootstrap_address(address: str, local_ip: Callable[[], str]) -> str | None:
    """The ``HOST:PORT`` that ``ray.init(address=address)`` connects to, as Ray documents it.

    ``"auto"`` is ``RAY_ADDRESS`` if it is set, else the address of the last head started on
    this machine (``ray_current_cluster`` in :func:`_ray_temp_dir`); ``None`` when neither
    names one (Ray then looks for the processes of a running head itself). A host that is this
    machine by name (``localhost``, ``127.0.0.1``, ``::1``) becomes ``local_ip()``, as in Ray
    (which joins it at the machine's address: 127.0.0.1 only with the loopback switch,
    :data:`_RAY_LOOPBACK_ENV`).

    Raises:
        RayUnavailable: the address (or ``RAY_ADDRESS``) is not ``HOST:PORT``,
            ``[IPv6]:PORT`` or ``auto``.
    """
    given, named = address, f"--ray-address {address!r}"
    if address == "auto":
        if os.environ.get("RAY_ADDRESS"):
            given = os.environ["RAY_ADDRESS"]
            named = f"RAY_ADDRESS={given!r} (read for --ray-address auto)"
        if given == "auto":
            head = _ray_temp_dir() / "ray_current_cluster"
            try:
                given = head.read_text().strip()
            except OSError:  # no head was started here (or the file cannot be read)
                return None
            named = f"the address {given!r} in {head} (read for --ray-address auto)"
            if not given:
                return None
    parsed = _split_address(given)
    if parsed is None:
        raise RayUnavailable(f"{named} is not the address of a Ray cluster: HOST:PORT (a port "
                             "from 1 to 65535), [IPv6]:PORT or auto")  # fmt: skip
    host, port = parsed
    if host in _LOCALHOST:
        host = local_ip()
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _join_ray(address: str) -> Any:
    """``ray.init(address)``, failing fast with :class:`RayUnavailable` (see :func:`init_ray`)."""
    with _environ({k: v for k, v in _RAY_JOIN_ENV.items() if k not in os.environ}):
        ray = _import_ray()
        target = _bootstrap_address(address, ray.util.get_node_ip_address)
        named = address if target is None or target == address else (
            f"{target} (--ray-address {address})")  # fmt: skip
        if target is not None:
            _reach(target, address, named)
        try:
            ray.init(address=address, log_to_driver=False)
        except Exception as exc:  # ConnectionError, RuntimeError, Ray's AuthenticationError
            text = " ".join(str(e) for e in (exc, exc.__cause__, exc.__context__) if e)
            if any(word in text for word in ("InvalidAuthToken", "Unauthenticated",
                                             "authentication token")):  # fmt: skip
                why = (
                    "the cluster uses token authentication and refused this driver: set "
                    "RAY_AUTH_MODE=token and the cluster's token (RAY_AUTH_TOKEN, "
                    "RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token; docs/scale-out.md)"
                )
            elif target is None and isinstance(exc, ConnectionError):
                raise RayUnavailable(f"--ray-address {address}: no Ray cluster to join "
                                     "(RAY_ADDRESS is not set and no head was started on this "
                                     "machine)") from None  # fmt: skip
            else:
                why = (f"{_first_line(exc)} (its port answers, but not as a Ray head that "
                       "accepts this driver)")  # fmt: skip
            raise RayUnavailable(f"cannot join the Ray cluster at {named}: {why}") from None
    return ray


def _reach(target: str, address: str, named: str) -> None:
    """A TCP connection to ``target`` (``HOST:PORT``), else :class:`RayUnavailable`."""
    host, _, port = target.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), RAY_REACH_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or "timed out"
        hint = "is a Ray head (ray start --head) running there?"
        given = address.rpartition(":")[0].strip("[]")
        if given in _LOCALHOST and host.strip("[]") != given:
            hint += (f" Ray joins {given} as this machine's address {host}: a head started "
                     f"with {_RAY_LOOPBACK_ENV}=0 listens on 127.0.0.1 only and is joined with "
                     "that variable set here too")  # fmt: skip
        raise RayUnavailable(f"cannot reach the Ray cluster at {named}: {reason}; "
                             f"{hint}") from None  # fmt: skip


def _first_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__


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
