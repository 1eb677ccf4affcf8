"""Shortest 4-neighbour paths on the cells a UAV may enter (obstacle-aware path planning).

The search env's UAVs move one cell per step to one of the four neighbours (thesis section
3.2.5); with ``region_mask`` or ``no_fly_cells`` some cells cannot be entered (a move into one
leaves the UAV in place). :class:`GridPaths` gives the walking distances and shortest routes on
the enterable cells, by breadth-first search (BFS), cached per source cell.

Conventions:

* Cells are ``(row, col)`` tuples, 0-based; the flat index of a cell is ``row * W + col``.
* Distances are float64 numbers of moves, ``inf`` for a cell that cannot be reached (blocked,
  or in another connected part of the region). A blocked cell is never entered, so the distance
  *to* it is ``inf``; the distance *from* a blocked cell is the walk that leaves it.
* Without obstacles (``enterable`` None or all True) the distance is the Manhattan distance and
  :meth:`GridPaths.next_step` / :meth:`GridPaths.route` are exactly
  :func:`manhattan_route`: first along the row (changing the column), then along the column.
  That is the convention of :mod:`baselines.follower`, so every obstacle-free plan is the same
  as before obstacles existed.
* With obstacles the next step is, among the neighbours on a shortest path, the first in the
  order: the column move towards the goal, the row move towards the goal, then east, west,
  south, north. Where the Manhattan route is free this is the Manhattan route.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from uavsurv_envs.search.actions import D_COL, D_ROW, EAST, NORTH, SOUTH, WEST, Cell, move_table

__all__ = ["GridPaths", "manhattan_route"]


def manhattan_route(start: Cell, goal: Cell) -> list[Cell]:
    """Cells entered on the shortest 4-neighbour route from ``start`` to ``goal``.

    The route first changes the column (moving east/west along the start row), then the row.
    ``start`` is not included, ``goal`` is (an empty list when ``start == goal``).
    """
    route: list[Cell] = []
    row, col = start
    step = 1 if goal[1] > col else -1
    while col != goal[1]:
        col += step
        route.append((row, col))
    step = 1 if goal[0] > row else -1
    while row != goal[0]:
        row += step
        route.append((row, col))
    return route


class GridPaths:
    """Walking distances and shortest routes on the enterable cells of an ``(L, W)`` grid.

    Args:
        grid_shape: ``(L, W)``.
        enterable: ``(C,)`` (flat, ``row * W + col``) or ``(L, W)`` bool array of the cells a
            UAV may enter (``env.config.enterable_cells``), or None for every cell.

    Attributes:
        grid_shape: ``(L, W)``.
        obstacle_free: every cell is enterable (distances are Manhattan distances).
        enterable: ``(L, W)`` bool, read-only.
    """

    def __init__(self, grid_shape: Sequence[int], enterable: Any = None) -> None:
        self.grid_shape: tuple[int, int] = (int(grid_shape[0]), int(grid_shape[1]))
        rows, cols = self.grid_shape
        if enterable is None:
            mask = np.ones(rows * cols, dtype=bool)
        else:
            mask = np.asarray(enterable, dtype=bool).reshape(-1).copy()
            if mask.size != rows * cols:
                raise ValueError(
                    f"enterable must have {rows * cols} cells for grid_shape {self.grid_shape}, "
                    f"got {mask.size}"
                )
        self._flat_enterable = mask
        self._flat_enterable.flags.writeable = False
        self.enterable = mask.reshape(self.grid_shape)
        self.obstacle_free = bool(mask.all())
        self._moves = move_table(self.grid_shape, None if self.obstacle_free else mask)
        self._rows, self._cols = np.divmod(np.arange(rows * cols), cols)
        self._cache: dict[int, np.ndarray] = {}

    @classmethod
    def for_config(cls, config: Any) -> GridPaths:
        """The (shared, cached) paths of a search env's config (``env.config``): its grid and
        ``enterable_cells`` when ``has_obstacles``."""
        shape = tuple(int(x) for x in config.grid_shape)
        if getattr(config, "has_obstacles", False):
            mask = np.asarray(config.enterable_cells, dtype=bool)
            return _shared(shape, mask.tobytes())
        return _shared(shape, None)

    # ------------------------------------------------------------------ queries
    def _flat(self, cell: Sequence[int]) -> int:
        return int(cell[0]) * self.grid_shape[1] + int(cell[1])

    def is_enterable(self, cell: Sequence[int]) -> bool:
        """Whether ``cell`` is on the grid and may be entered."""
        row, col = int(cell[0]), int(cell[1])
        rows, cols = self.grid_shape
        return 0 <= row < rows and 0 <= col < cols and bool(self.enterable[row, col])

    def distances_from(self, a: Sequence[int]) -> np.ndarray:
        """``(L, W)`` float64, read-only: moves from ``a`` to every cell (``inf``: unreachable)."""
        src = self._flat(a)
        out = self._cache.get(src)
        if out is None:
            if self.obstacle_free:
                flat = np.abs(self._rows - int(a[0])) + np.abs(self._cols - int(a[1]))
                out = flat.astype(np.float64)
            else:
                out = self._bfs(src)
            out = out.reshape(self.grid_shape)
            out.flags.writeable = False
            self._cache[src] = out
        return out

    def _bfs(self, src: int) -> np.ndarray:
        dist = np.full(self._moves.shape[0], np.inf)
        dist[src] = 0.0
        frontier = np.array([src], dtype=np.int64)
        depth = 0.0
        while frontier.size:
            depth += 1.0
            nbrs = self._moves[frontier, 1:].ravel()
            nbrs = np.unique(nbrs[np.isinf(dist[nbrs])])
            dist[nbrs] = depth
            frontier = nbrs
        return dist

    def distance(self, a: Sequence[int], b: Sequence[int]) -> float:
        """Moves on a shortest path from ``a`` to ``b`` (``inf`` if ``b`` cannot be reached)."""
        return float(self.distances_from(a)[int(b[0]), int(b[1])])

    def reachable(self, a: Sequence[int], b: Sequence[int]) -> bool:
        """Whether a UAV in ``a`` can get to ``b``."""
        return bool(np.isfinite(self.distance(a, b)))

    def reachable_from(self, a: Sequence[int]) -> np.ndarray:
        """``(L, W)`` bool: the cells a UAV in ``a`` can get to (``a`` included)."""
        return np.isfinite(self.distances_from(a))

    def matrix(self, cells_a: Any, cells_b: Any) -> np.ndarray:
        """``(n, k)`` float64 distances from each of ``cells_a`` (n cells, an (n, 2) array or
        a list of pairs) to each of ``cells_b``. Usable as the ``metric`` of
        :func:`baselines.planning.solve_tsp` / :func:`~baselines.planning.solve_mtsp`."""
        a = np.asarray(cells_a, dtype=np.int64).reshape(-1, 2)
        b = np.asarray(cells_b, dtype=np.int64).reshape(-1, 2)
        if self.obstacle_free:
            diff = np.abs(a[:, None, :] - b[None, :, :])
            return diff.sum(axis=-1).astype(np.float64)
        flat_b = b[:, 0] * self.grid_shape[1] + b[:, 1]
        out = np.empty((len(a), len(b)))
        for k, cell in enumerate(a):
            out[k] = self.distances_from(cell).reshape(-1)[flat_b]
        return out

    def next_step(self, a: Sequence[int], b: Sequence[int]) -> Cell | None:
        """The cell a UAV in ``a`` enters next on a shortest path to ``b`` (module docstring
        for the tie-break); ``a`` itself if ``a == b``; None if ``b`` cannot be reached."""
        a = (int(a[0]), int(a[1]))
        b = (int(b[0]), int(b[1]))
        if a == b:
            return a
        if self.obstacle_free:
            if a[1] != b[1]:
                return (a[0], a[1] + (1 if b[1] > a[1] else -1))
            return (a[0] + (1 if b[0] > a[0] else -1), a[1])
        if not self.is_enterable(b):
            return None
        to_b = self.distances_from(b)  # symmetric between enterable cells
        here = to_b[a]
        if not np.isfinite(here):
            return None
        order = []
        if b[1] != a[1]:
            order.append(EAST if b[1] > a[1] else WEST)
        if b[0] != a[0]:
            order.append(SOUTH if b[0] > a[0] else NORTH)
        order += [m for m in (EAST, WEST, SOUTH, NORTH) if m not in order]
        for move in order:
            cell = (a[0] + int(D_ROW[move]), a[1] + int(D_COL[move]))
            if self.is_enterable(cell) and to_b[cell] == here - 1.0:
                return cell
        return None  # pragma: no cover - a finite distance always has a predecessor

    def route(self, a: Sequence[int], b: Sequence[int]) -> list[Cell] | None:
        """Cells entered on the shortest route from ``a`` to ``b`` (``a`` excluded, ``b``
        included; empty if ``a == b``), by repeated :meth:`next_step`; None if ``b`` cannot be
        reached. Without obstacles this is :func:`manhattan_route`."""
        a = (int(a[0]), int(a[1]))
        b = (int(b[0]), int(b[1]))
        if self.obstacle_free:
            return manhattan_route(a, b)
        if a != b and not self.reachable(a, b):
            return None
        out: list[Cell] = []
        cell = a
        while cell != b:
            nxt = self.next_step(cell, b)
            if nxt is None:  # pragma: no cover - reachable was checked
                return None
            out.append(nxt)
            cell = nxt
        return out

    def path_length(self, start: Sequence[int], waypoints: Iterable[Sequence[int]]) -> float:
        """Moves needed to visit ``waypoints`` in order from ``start`` (``inf`` if one cannot
        be reached)."""
        total = 0.0
        current = start
        for cell in waypoints:
            total += self.distance(current, cell)
            current = cell
        return total


@functools.lru_cache(maxsize=16)
def _shared(shape: tuple[int, int], mask: bytes | None) -> GridPaths:
    """One :class:`GridPaths` per grid and obstacle layout (policies are rebuilt per episode)."""
    enterable = None if mask is None else np.frombuffer(mask, dtype=bool)
    return GridPaths(shape, enterable)
