"""The five moves of the search env on the 4-neighbour grid (thesis section 3.2.5).

``Discrete(5)``: 0 stay (observe the same cell again), 1 north (row - 1), 2 south (row + 1),
3 west (col - 1), 4 east (col + 1); no diagonals ("to synchronize the time and distance of
movements"). A move off the grid leaves the UAV in place. This module is the one definition
of the moves, for the env's core and for the planners alike.
"""

from __future__ import annotations

import numpy as np

Cell = tuple[int, int]

STAY, NORTH, SOUTH, WEST, EAST = 0, 1, 2, 3, 4
N_ACTIONS = 5

D_ROW = np.array([0, -1, 1, 0, 0], dtype=np.int64)
"""Row change of each action."""
D_COL = np.array([0, 0, 0, -1, 1], dtype=np.int64)
"""Column change of each action."""

_ACTION_OF_DELTA: dict[Cell, int] = {
    (int(dr), int(dc)): a for a, (dr, dc) in enumerate(zip(D_ROW, D_COL, strict=True))
}


def _allowed(grid_shape: tuple[int, int], enterable: np.ndarray | None) -> np.ndarray:
    """``(C, 5)`` bool: the action keeps the UAV on the grid and in an enterable cell."""
    rows, cols = grid_shape
    row, col = np.divmod(np.arange(rows * cols), cols)
    new_row, new_col = row[:, None] + D_ROW, col[:, None] + D_COL
    inside = (new_row >= 0) & (new_row < rows) & (new_col >= 0) & (new_col < cols)
    if enterable is not None:
        target = np.where(inside, new_row * cols + new_col, 0)
        inside &= np.asarray(enterable, dtype=bool)[target]
    inside[:, STAY] = True
    return inside


def move_table(grid_shape: tuple[int, int], enterable: np.ndarray | None = None) -> np.ndarray:
    """``(C, 5)`` int64: the flat cell ``row * W + col`` each action leads to from each cell
    (the cell itself for a move off the grid or into a cell that ``enterable``, ``(C,)`` bool,
    forbids)."""
    rows, cols = grid_shape
    row, col = np.divmod(np.arange(rows * cols), cols)
    new = (row[:, None] + D_ROW) * cols + (col[:, None] + D_COL)
    return np.where(_allowed(grid_shape, enterable), new, np.arange(rows * cols)[:, None])


def mask_table(grid_shape: tuple[int, int], enterable: np.ndarray | None = None) -> np.ndarray:
    """``(C, 5)`` int8: 1 where the action stays on the grid and, given ``enterable``, leads to
    an enterable cell (stay always)."""
    return _allowed(grid_shape, enterable).astype(np.int8)


def action_towards(cell: Cell, target: Cell) -> int:
    """The action that takes a UAV from ``cell`` to the neighbouring (or same) cell ``target``.

    Raises:
        ValueError: if ``target`` is neither ``cell`` nor one of its four neighbours.
    """
    delta = (target[0] - cell[0], target[1] - cell[1])
    try:
        return _ACTION_OF_DELTA[delta]
    except KeyError:
        raise ValueError(f"cell {target} is not a 4-neighbour of {cell}") from None


def apply_action(
    cell: Cell, action: int, grid_shape: tuple[int, int], enterable: np.ndarray | None = None
) -> Cell:
    """The cell reached from ``cell`` by ``action``; off-grid moves (and, given ``enterable``,
    moves into forbidden cells) leave the UAV in place."""
    row, col = cell[0] + int(D_ROW[action]), cell[1] + int(D_COL[action])
    if 0 <= row < grid_shape[0] and 0 <= col < grid_shape[1]:
        if enterable is None or np.asarray(enterable)[row * grid_shape[1] + col]:
            return (row, col)
    return cell
