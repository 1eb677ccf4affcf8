"""Communication graphs (thesis section 3.2.6): who hears whom in a step.

Holders of search maps are the UAVs ``0 .. A-1`` and, if present, the ground station at index
``A``. ``adjacency[b, h, u]`` is True when holder ``h`` receives holder ``u``'s information in
episode ``b``; the diagonal is always True (a holder always "hears" itself), so the neighbour set
``N_h`` of the thesis is the row ``adjacency[b, h]``.
"""

from __future__ import annotations

import numpy as np


def topology_mask(n_uavs: int, has_ground_station: bool, topology: str) -> np.ndarray:
    """Which holder pairs may ever talk, as an ``(H, H)`` bool array without the diagonal.

    Args:
        n_uavs: number of UAVs A.
        has_ground_station: whether holder ``A`` (the ground station) exists.
        topology: ``"uav"`` (UAV to UAV), ``"ground_station"`` (each UAV only with the ground
            station, the DCI setting of section 5.3.4) or ``"both"``.
    """
    h = n_uavs + int(has_ground_station)
    mask = np.zeros((h, h), dtype=bool)
    if topology in ("uav", "both"):
        mask[:n_uavs, :n_uavs] = True
    if topology in ("ground_station", "both") and has_ground_station:
        mask[:n_uavs, n_uavs] = True
        mask[n_uavs, :n_uavs] = True
    np.fill_diagonal(mask, False)
    return mask


def range_covers_grid(comm_range: float, zero_range: str, grid_shape: tuple[int, int]) -> bool:
    """Whether a range links every pair of holders wherever they are on the grid: ``r`` at least
    the grid's diagonal -- except ``r = 0``, which links nobody under the thesis's reading
    (``zero_range="none"``, section 3.2.6), even on a 1 x 1 grid."""
    if comm_range == 0 and zero_range != "same_cell":
        return False
    return comm_range >= float(np.hypot(grid_shape[0] - 1, grid_shape[1] - 1))


def in_range(
    rows: np.ndarray, cols: np.ndarray, comm_range: float, same_cell_at_zero: bool = False
) -> np.ndarray:
    """Pairs within Euclidean range ``r`` (``<=`` counts as in range), diagonal excluded.

    Args:
        rows, cols: ``(N, H)`` integer cell coordinates of the holders.
        comm_range: ``r`` in cells; ``0`` means no communication, ``inf`` unlimited.
        same_cell_at_zero: with ``r = 0``, still link holders in the same cell (distance
            ``0 <= r``) instead of none (the env's ``zero_range="same_cell"``).

    Returns:
        ``(N, H, H)`` bool.
    """
    n, h = rows.shape
    if comm_range == 0 and not same_cell_at_zero:
        return np.zeros((n, h, h), dtype=bool)
    if np.isinf(comm_range):
        out = np.ones((n, h, h), dtype=bool)
    else:
        dr = rows[:, :, None] - rows[:, None, :]
        dc = cols[:, :, None] - cols[:, None, :]
        # Integer squared distances compared with r^2: exact at the boundary.
        out = dr * dr + dc * dc <= comm_range * comm_range
    idx = np.arange(h)
    out[:, idx, idx] = False
    return out


def drop_links(links: np.ndarray, loss: float, rngs: list[np.random.Generator]) -> np.ndarray:
    """Drop each undirected link independently with probability ``loss`` (one draw per link).

    ``rngs[b]`` is episode ``b``'s generator; each draws an ``(H, H)`` block per step.
    """
    if loss <= 0.0:
        return links
    h = links.shape[-1]
    upper = np.triu(np.ones((h, h), dtype=bool), 1)
    drops = np.empty_like(links)
    for b, rng in enumerate(rngs):
        d = (rng.random((h, h)) < loss) & upper
        drops[b] = d | d.T
    return links & ~drops


def connected_closure(adjacency: np.ndarray) -> np.ndarray:
    """Transitive closure of an ``(N, H, H)`` adjacency with True diagonal (relay="connected")."""
    reach = adjacency.copy()
    h = reach.shape[-1]
    steps = 1
    while steps < h:
        reach = np.matmul(reach.astype(np.int32), reach.astype(np.int32)) > 0
        steps *= 2
    return reach
