"""Results on disk: CSV rows and JSON summaries, written atomically.

Every file is written to a temporary file beside it and then renamed over the target
(``os.replace``), so a crash never leaves a truncated file that reads cleanly as fewer rows.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_write", "file_digest", "jsonable", "write_csv", "write_json"]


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


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs: Any) -> Iterator[Any]:
    """Open a temporary file beside ``path``; on success it replaces ``path`` (atomically on
    POSIX), on an error it is removed and ``path`` is untouched."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give what open() would
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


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
