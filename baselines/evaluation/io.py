"""Results on disk: CSV rows and JSON summaries, written atomically, and the lock of a run.

The evaluation's JSON holds the resolved scenario once, under ``scenario`` (the arguments every
row shares), and in each summary row only what that row has of its own, under
``own_scenario`` (the team size, an algorithm's ``merge``, ...). :func:`row_scenario` gives a
row's full scenario back (also from files written before, which held it in every row).

Every file is written to a temporary file beside it and then renamed over the target
(``os.replace``), so a crash never leaves a truncated file that reads cleanly as fewer rows. A
failed write (a full disk) raises :class:`OSError` with ``filename`` set to the target.

:class:`OutputLock` keeps two commands from writing the same outputs at once: the second one
is refused at once, with the lock's file and the other command's process id.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import json
import math
import os
import socket
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "OutputLock",
    "OutputsBusy",
    "atomic_write",
    "file_digest",
    "jsonable",
    "own_scenario",
    "row_scenario",
    "write_csv",
    "write_json",
]


def jsonable(value: Any, nonfinite_as_str: bool = True) -> Any:
    """``value`` with tuples as lists, numpy scalars and arrays as Python numbers and lists, and
    inf/NaN as strings (strict JSON) unless ``nonfinite_as_str=False`` (then Python's ``json``
    writes ``Infinity``/``NaN`` and reads them back as floats: the journal's round trip)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, nonfinite_as_str) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, nonfinite_as_str) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), nonfinite_as_str)
    if isinstance(value, np.generic):
        value = value.item()
    if nonfinite_as_str and isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def own_scenario(scenario: Mapping[str, Any], shared: Mapping[str, Any]) -> dict[str, Any]:
    """What a row's resolved ``scenario`` has of its own: the arguments missing from
    ``shared`` or with another value (the row's ``own_scenario`` in the results JSON)."""
    return {k: v for k, v in scenario.items() if k not in shared or shared[k] != v}


def row_scenario(result: Mapping[str, Any], summary: Mapping[str, Any]) -> dict[str, Any]:
    """The full resolved scenario of one summary row of an evaluation's results JSON.

    The shared ``result["scenario"]`` updated with the row's ``own_scenario``; a row of a file
    written before the rows held only their own arguments keeps its whole ``scenario``, which is
    returned as it is. Works on the JSON as read back (lists for tuples) and on the dict the
    command wrote.

    Args:
        result: the whole results JSON (``json.load`` of ``<name>.json``).
        summary: one of ``result["summaries"]``.

    Raises:
        ValueError: ``result`` has no ``scenario`` mapping, or ``summary`` neither a
            ``own_scenario`` nor a ``scenario`` mapping.
    """
    if isinstance(summary.get("scenario"), Mapping):  # a file of an earlier version
        return dict(summary["scenario"])
    shared = result.get("scenario")
    if not isinstance(shared, Mapping):
        raise ValueError(f"result must hold the shared 'scenario' mapping, got {shared!r}")
    own = summary.get("own_scenario")
    if not isinstance(own, Mapping):
        raise ValueError(f"summary {summary.get('label', '')!r} has no 'own_scenario' mapping, "
                         f"got {own!r}")  # fmt: skip
    return {**shared, **own}


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs: Any) -> Iterator[Any]:
    """Open a temporary file beside ``path``; on success it replaces ``path`` (atomically on
    POSIX), on an error it is removed and ``path`` is untouched.

    Raises:
        OSError: writing failed (e.g. ``errno.ENOSPC``); its ``filename`` is ``path``.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise _naming(exc, path) from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give what open() would
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            _naming(exc, path)
        raise


def _naming(exc: OSError, path: Path) -> OSError:
    """``exc`` with ``filename`` the file being written (a failed write names none, or the
    temporary file)."""
    if exc.filename is None or Path(exc.filename).name.startswith(f".{path.name}."):
        exc.filename = str(path)
    return exc


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes (the JSON states the CSV's, to tie the two together)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_csv(path: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write rows (dicts; the union of their keys, in first-seen order) to ``path``."""
    import csv

    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row if k not in keys)
    with atomic_write(path, newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _csv_value(row.get(k)) for k in keys})


def _csv_value(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return json.dumps(jsonable(value))
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_json(path: str, data: Any) -> None:
    """Write ``data`` as indented JSON (inf and NaN as strings)."""
    with atomic_write(path) as handle:
        json.dump(jsonable(data), handle, indent=2)
        handle.write("\n")


class OutputsBusy(RuntimeError):
    """Another command holds the :class:`OutputLock` of the same outputs."""


class OutputLock:
    """An exclusive lock on ``path`` (``<out>/<name>.lock``), held while a command writes the
    outputs ``<out>/<name>.*`` and their journal; a second command is refused at once.

    The lock is :mod:`filelock`'s (``flock`` on POSIX: the system releases it when the process
    ends, however it ends, so a killed run never leaves a stale lock). The holder writes its
    process id, host, start time and ``command`` into the file, for the message of the one
    refused, which reads it before trying the lock (filelock before 4 empties the file when it
    opens it). With filelock 4 the file is removed on release, while still locked (a command
    that meanwhile took the lock of the removed file gives it up: filelock checks); older
    versions leave it, unlocked. On a file system without ``flock`` filelock's soft lock (a
    file that exists while held) is used, unsigned.

    Raises:
        OutputsBusy: on entering, when another command holds the lock.
        ImportError: on entering, when filelock is not installed (the ``eval`` extra).
    """

    def __init__(self, path: str | os.PathLike, command: str = ""):
        self.path = Path(path)
        self.command = command
        self._lock: Any = None
        self._remove = False

    def __enter__(self) -> OutputLock:
        import filelock

        holder = self._holder()
        try:
            self._acquire(filelock)
        except filelock.Timeout:
            holder = holder or self._holder() or "its process is not recorded"
            raise OutputsBusy(
                f"another run ({holder}) is writing these outputs and holds the lock "
                f"{self.path}: wait for it to finish, or choose another --name or --out"
            ) from None
        return self

    def _acquire(self, filelock: Any) -> None:
        path = str(self.path)
        if "on_acquired" in inspect.signature(filelock.FileLock.__init__).parameters:  # >= 4
            try:
                self._lock = filelock.FileLock(path, timeout=0, on_acquired=self._sign)
                self._lock.acquire()
                self._remove = True
            except filelock.Timeout:  # a TimeoutError, hence an OSError: not the case below
                raise
            except OSError:  # no flock on this file system (on_acquired needs it)
                self._lock = filelock.FileLock(path, timeout=0)  # the soft lock
                self._lock.acquire()
            return
        try:
            self._lock = filelock.FileLock(path, timeout=0)
            self._lock.acquire()
        except NotImplementedError:  # no flock on this file system
            self._lock = filelock.SoftFileLock(path, timeout=0)
            self._lock.acquire()
            return
        with contextlib.suppress(OSError):  # the lock holds without it
            fd = os.open(path, os.O_WRONLY)
            try:
                self._sign(fd)
            finally:
                os.close(fd)

    def __exit__(self, *exc: object) -> None:
        if self._remove:
            with contextlib.suppress(OSError):
                self.path.unlink()
        self._lock.release()

    def _sign(self, fd: int) -> None:
        """Write who holds the lock into its file (open as ``fd``)."""
        owner = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "command": self.command,
        }
        with contextlib.suppress(OSError):  # the lock holds without it
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(owner).encode(), 0)

    def _holder(self) -> str:
        """Who holds the lock, as its file says ("" if it says nothing readable)."""
        try:
            owner = json.loads(self.path.read_text())
            text = f"pid {int(owner['pid'])} on {owner['host']}, started {owner['started']}"
        except (OSError, ValueError, KeyError, TypeError):
            return ""
        command = owner.get("command")
        return f"{text}: {command}" if isinstance(command, str) and command else text
