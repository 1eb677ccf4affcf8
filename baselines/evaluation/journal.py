"""The journal of a run: the rows of every finished chunk, appended as they arrive
(:class:`Journal`), so a killed run can be resumed (:meth:`Journal.done`) to the same final
numbers. :func:`~.backends.execute` opens it only once the backend is up, so a backend that
fails to start leaves no journal behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .io import atomic_write, jsonable
from .settings import Setting

__all__ = ["JOURNAL_VERSION", "Done", "Journal", "JournalError", "fingerprint"]

JOURNAL_VERSION = 2
"""The journal's format: 2 has a checksum on every row (1, without, is refused)."""

Done = list[tuple[int, int, dict[str, Any], float]]  # (setting index, run, row, CPU seconds)


class JournalError(ValueError):
    """A journal that cannot be resumed from: another run's, an older format, a damaged line.
    The message names the file and the line and says what to do."""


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
