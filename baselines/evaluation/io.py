"""Results on disk: CSV rows and JSON summaries."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["jsonable", "write_csv", "write_json"]


def jsonable(value: Any) -> Any:
    """``value`` with tuples as lists, numpy scalars as Python numbers and inf/NaN as strings."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def write_csv(path: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write rows (dicts; the union of their keys, in first-seen order) to ``path``."""
    import csv

    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row if k not in keys)
    with open(path, "w", newline="") as handle:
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
    with open(path, "w") as handle:
        json.dump(jsonable(data), handle, indent=2)
        handle.write("\n")
