"""Sensor logs: who has heard of which sensor readings (sensed data merging, section 4.3.4).

Every UAV's observations form a log, one event per step: ``log_cell[b, o, t - 1]`` is the cell
UAV ``o`` observed at step ``t`` and ``log_det[b, o, t - 1]`` the outcome. A UAV's log only grows,
and information about it travels as whole prefixes, so what holder ``h`` knows of UAV ``o`` is
fully described by one number, ``known[b, h, o]``: the step up to which it has ``o``'s
observations. Merging takes, per origin, the newest prefix among the neighbours; the holder then
adds the events of the window ``(old, new]`` to its per-cell counts. No observation is ever
counted twice, however often and over however many hops records meet, and the work per step is
proportional to the number of newly learnt events, not to the size of the grid.

Counts are kept per *sensor class* (UAVs with the same ``(p, q)`` share a class) so that the
occupancy of sensed data merging, ``sum_k n_pos[k] * log(p_k/q_k) + n_neg[k] *
log((1-p_k)/(1-q_k))`` (repeated Eq. 4.1), is computed from integers in a fixed order and is
bit-identical for holders that know the same observations.
"""

from __future__ import annotations

import numpy as np


class SensorLog:
    """Growable per-episode logs of every UAV's observations.

    Args:
        n_envs: episodes N.
        n_uavs: UAVs A.
        capacity: initial number of steps stored (doubled when needed).
    """

    def __init__(self, n_envs: int, n_uavs: int, capacity: int) -> None:
        self.cell = np.zeros((n_envs, n_uavs, max(1, capacity)), dtype=np.int32)
        self.det = np.zeros((n_envs, n_uavs, max(1, capacity)), dtype=bool)
        self._n = np.arange(n_envs)[:, None]
        self._o = np.arange(n_uavs)[None, :]

    def reserve(self, need: int) -> None:
        """Room for ``need`` steps (doubling the capacity when it grows)."""
        if need > self.cell.shape[2]:
            cap = max(need, 2 * self.cell.shape[2])
            for name in ("cell", "det"):
                old = getattr(self, name)
                new = np.zeros((*old.shape[:2], cap), dtype=old.dtype)
                new[:, :, : old.shape[2]] = old
                setattr(self, name, new)

    def record(self, t: np.ndarray, cells: np.ndarray, detections: np.ndarray) -> None:
        """Store step ``t[b]``'s observations ``cells[b, o]``, ``detections[b, o]``."""
        self.reserve(int(t.max()))
        idx = (t - 1)[:, None]
        self.cell[self._n, self._o, idx] = cells
        self.det[self._n, self._o, idx] = detections

    def cell_counts(
        self, b: int, t: int, n_cells: int, until: np.ndarray | None = None
    ) -> np.ndarray:
        """Observations of each cell by all UAVs in episode ``b`` up to step ``t`` (UAV ``o``'s
        only up to step ``until[o]``: a lost UAV observes nothing after it is lost)."""
        if until is None or (until >= t).all():
            return np.bincount(self.cell[b, :, :t].ravel(), minlength=n_cells)
        valid = np.arange(t)[None, :] < np.asarray(until)[:, None]
        return np.bincount(self.cell[b, :, :t][valid], minlength=n_cells)


def newest_prefixes(known: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """Per holder and origin, the newest prefix among the neighbours: ``(N, H, A)``.

    Computed over the links (``adjacency`` without its diagonal), so memory grows with the
    number of links times ``A``, not with ``H^2 A``. Compiled twin (with :func:`learn`):
    ``stage_kernels.learn_prefixes``.
    """
    h = adjacency.shape[1]
    b, recv, send = np.nonzero(adjacency & ~np.eye(h, dtype=bool))
    out = known.copy()
    if b.size:
        np.maximum.at(out, (b, recv), known[b, send])
    return out


def learn(
    log: SensorLog,
    old: np.ndarray,
    new: np.ndarray,
    origin_class: np.ndarray,
    cnt_pos: np.ndarray,
    cnt_neg: np.ndarray,
    stamps: np.ndarray | None = None,
) -> None:
    """Add to each holder's counts the events in its windows ``(old, new]``, in place.

    Args:
        log: the observation logs.
        old, new: ``(N, H, A)`` prefixes known before and after.
        origin_class: ``(A,)`` sensor class of each UAV.
        cnt_pos, cnt_neg: ``(N, H, K, C)`` int counts per holder, sensor class and cell.
        stamps: optional ``(N, H, C)`` time stamps, raised to the newest learnt event per cell.
    """
    lengths = (new - old).ravel()
    pairs = np.flatnonzero(lengths > 0)
    if pairs.size == 0:
        return
    n_hold = old.shape[1]
    lengths = lengths[pairs]
    b, h, o = np.unravel_index(pairs, old.shape)
    tidx = old.ravel()[pairs]  # log index (= step - 1) of each window's first event
    if lengths.max() == 1:  # the common case: one new event per (holder, origin)
        be, he, oe = b, h, o
    else:
        rep = np.repeat(np.arange(pairs.size), lengths)
        offsets = np.arange(rep.size) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        tidx = tidx[rep] + offsets
        be, he, oe = b[rep], h[rep], o[rep]
    cells = log.cell[be, oe, tidx].astype(np.int64)
    dets = log.det[be, oe, tidx]
    k = origin_class[oe]
    n_cls, n_cells = cnt_pos.shape[2], cnt_pos.shape[3]
    flat = ((be * n_hold + he) * n_cls + k) * n_cells + cells
    np.add.at(cnt_pos.reshape(-1), flat[dets], 1)
    np.add.at(cnt_neg.reshape(-1), flat[~dets], 1)
    if stamps is not None:
        np.maximum.at(stamps.reshape(-1), (be * n_hold + he) * n_cells + cells, tidx + 1)
