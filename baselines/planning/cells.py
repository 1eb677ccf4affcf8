"""The cells, metrics and distances of the TSP/MTSP solvers (:mod:`baselines.planning`):
argument checks, the distance matrices of section 5.2.1 and :func:`route_length`."""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from uavsurv_envs.validation import check_choice, check_float, check_int

Cell = tuple[int, int]
Metric = str | Callable[[np.ndarray, np.ndarray], Any]
"""A metric name of :data:`METRICS` or a function of two ``(n, 2)``/``(k, 2)`` cell arrays
returning their ``(n, k)`` distances."""

SOLVERS = ("builtin", "ortools")
"""Names accepted by the ``solver`` argument."""

METRICS = ("euclidean", "manhattan")
"""Names accepted by the ``metric`` argument."""


def _as_cell(name: str, value: Any) -> Cell:
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str) or len(value) != 2:
        raise ValueError(f"{name} must be a (row, col) pair of integers, got {value!r}")
    return (check_int(f"{name} row", value[0], 0), check_int(f"{name} col", value[1], 0))


def _plain_cells(cells: Any) -> bool:
    """Whether ``cells`` is a list or tuple of ``(row, col)`` tuples of non-negative Python
    ints: what :func:`_as_cell` accepts unchanged (checked without its messages, for speed)."""
    return isinstance(cells, list | tuple) and all(
        type(c) is tuple and len(c) == 2 and type(c[0]) is int and type(c[1]) is int
        and c[0] >= 0 and c[1] >= 0
        for c in cells
    )  # fmt: skip


def _as_cells(name: str, cells: Any, *, distinct: bool = True) -> list[Cell]:
    if _plain_cells(cells) and (not distinct or len(set(cells)) == len(cells)):
        return list(cells)
    if isinstance(cells, np.ndarray):
        if cells.size and (cells.ndim != 2 or cells.shape[1] != 2):
            raise ValueError(f"{name} must have shape (n, 2), got {cells.shape}")
        cells = cells.reshape(-1, 2)
    elif isinstance(cells, str) or not isinstance(cells, Sequence):
        raise ValueError(f"{name} must be a sequence of (row, col) cells, got {cells!r}")
    out = [_as_cell(f"{name}[{i}]", c) for i, c in enumerate(cells)]
    if distinct and len(set(out)) != len(out):
        seen: dict[Cell, int] = {}
        for i, c in enumerate(out):
            if c in seen:
                raise ValueError(
                    f"{name} must not contain the same cell twice, got {c} at indices "
                    f"{seen[c]} and {i}"
                )
            seen[c] = i
    return out


def _check_metric(metric: Any) -> None:
    if not callable(metric):
        check_choice("metric", metric, METRICS)


def _check_common(solver: Any, metric: Any, time_limit: Any, seed: Any) -> None:
    check_choice("solver", solver, SOLVERS)
    _check_metric(metric)
    check_float("time_limit", time_limit, 0.0, low_open=True)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ValueError(f"seed must be an integer, got {seed!r}")


def _pairwise(a: np.ndarray, b: np.ndarray, metric: Metric) -> np.ndarray:
    """Distances between the rows of ``a`` (n, 2) and ``b`` (k, 2): an (n, k) float64 array."""
    if callable(metric):
        out = np.array(metric(a.astype(np.int64), b.astype(np.int64)), dtype=np.float64)
        if out.shape != (len(a), len(b)):
            raise ValueError(
                f"metric returned an array of shape {out.shape}, expected {(len(a), len(b))}"
            )
        return out
    diff = np.abs(a[:, None, :].astype(np.float64) - b[None, :, :].astype(np.float64))
    if metric == "manhattan":
        return diff.sum(axis=-1)
    return np.hypot(diff[..., 0], diff[..., 1])


def _augmented_matrix(
    xy: np.ndarray, start: Cell | None, end: Cell | None, metric: Metric
) -> np.ndarray:
    """(n + 2, n + 2) distances over the cells plus two end nodes ``F = n`` and ``B = n + 1``.

    ``F`` is the start position (or, if ``start`` is None, a free end at distance 0 from every
    cell), ``B`` the end position (or a free end). A path is then ``F, cells..., B``.
    """
    n = len(xy)
    pts = np.vstack([xy, [start or (0, 0)], [end or (0, 0)]]).astype(np.float64)
    dist = _pairwise(pts, pts, metric)
    if start is None:
        dist[n, :] = dist[:, n] = 0.0
    if end is None:
        dist[n + 1, :] = dist[:, n + 1] = 0.0
    return dist


def route_length(
    route: Sequence[Sequence[int]],
    start: Sequence[int] | None = None,
    end: Sequence[int] | None = None,
    metric: Metric = "euclidean",
) -> float:
    """Length of the polyline ``start -> route... -> end`` (``None`` ends are left out).

    Args:
        route: cells in visiting order (repetitions allowed).
        start: position before the first cell, e.g. the depot, or None.
        end: position after the last cell, e.g. the depot for a closed tour, or None.
        metric: ``"euclidean"`` (thesis section 5.2.1), ``"manhattan"`` or a distance
            function (module docstring).

    Returns:
        The length in cells; 0.0 for a polyline of fewer than two points.
    """
    _check_metric(metric)
    points = _as_cells("route", route, distinct=False)
    if start is not None:
        points.insert(0, _as_cell("start", start))
    if end is not None:
        points.append(_as_cell("end", end))
    if len(points) < 2:
        return 0.0
    if callable(metric):
        xy = np.asarray(points, dtype=np.int64)
        return float(sum(_pairwise(xy[k : k + 1], xy[k + 1 : k + 2], metric)[0, 0]
                         for k in range(len(xy) - 1)))  # fmt: skip
    xy = np.asarray(points, dtype=np.float64)
    diff = np.abs(np.diff(xy, axis=0))
    legs = diff.sum(axis=1) if metric == "manhattan" else np.hypot(diff[:, 0], diff[:, 1])
    return float(legs.sum())
