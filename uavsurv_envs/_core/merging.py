"""Map-merging rules of section 4.3, synchronous and vectorised over episodes, holders and cells.

Every rule takes the maps *before* this step's merge, ``logodds`` and ``stamps`` of shape
``(N, H, C)`` (episodes, holders, flattened cells), and the ``(N, H, H)`` adjacency with True
diagonal (:mod:`uavsurv_envs._core.comms`), and returns the merged maps; no holder sees another's
merged value in the same step (one hop per step).

Common conventions, following section 4.3:

* Time stamps: ``stamps[b, h, c]`` is the step of the newest information in the cell
  (``0`` = never updated). A merged cell takes the newest time stamp among its contributors.
* Only cells where the neighbours' information differs are touched: a cell is merged when some
  neighbour's time stamp differs from the holder's, or its value does (the latter happens when two
  UAVs observed the same cell in the same step). Untouched cells keep their exact value.
* Ties are broken the same way by every holder (lowest holder index first), so that with
  unlimited range the maps of ``"bu"`` stay identical, as section 4.3 states.
* For ``"avg"`` and ``"wiog"`` the set ``P`` of Eq. 4.2 holds the *distinct* values among the
  neighbours (section 4.3.2: "n is equal to the number of UAVs with different values"), so a
  value shared by many UAVs through earlier merges counts once.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.occupancy import LOGODDS_CAP, log_sigmoid

UNVISITED_RULES = ("ignore", "literal")


def _gather_neighbours(values: np.ndarray, adjacency: np.ndarray, fill) -> np.ndarray:
    """``(N, H, C)`` values -> ``(N, H, H, C)``: entry ``[b, h, u]`` is holder u's value as seen
    by holder h, or ``fill`` where u is not h's neighbour."""
    return np.where(adjacency[..., None], values[:, None, :, :], fill)


def touched_cells(logodds: np.ndarray, stamps: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """``(N, H, C)`` bool: cells where some neighbour's time stamp or value differs."""
    diff = (stamps[:, None, :, :] != stamps[:, :, None, :]) | (
        logodds[:, None, :, :] != logodds[:, :, None, :]
    )
    # diff[b, h, u, c]: neighbour u differs from holder h in cell c.
    return np.any(diff & adjacency[..., None], axis=2)


def merge_belief_update(
    logodds: np.ndarray, stamps: np.ndarray, adjacency: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Belief update (BU, Eq. 4.3): take the value with the newest time stamp.

    Among equally new values the lowest holder index wins (``argmax`` returns the first maximum),
    which every holder applies identically.
    """
    masked = _gather_neighbours(stamps, adjacency, -1)  # (N, H, H, C)
    best = np.argmax(masked, axis=2)  # (N, H, C)
    new_stamps = np.take_along_axis(masked, best[:, :, None, :], axis=2)[:, :, 0, :]
    new_logodds = np.take_along_axis(logodds[:, None, :, :], best[:, :, None, :], axis=2)[
        :, :, 0, :
    ]
    return new_logodds, new_stamps


def _distinct_participants(
    logodds: np.ndarray, stamps: np.ndarray, adjacency: np.ndarray, unvisited: str
) -> tuple[np.ndarray, np.ndarray]:
    """Sorted neighbour values with a mask of the distinct participating ones.

    Returns ``(values, mask)`` of shape ``(N, H, H, C)``: ``values`` sorted along axis 2 (NaN
    for non-participants, sorted last) and ``mask`` True on the first occurrence of each distinct
    participating value.
    """
    participate = np.broadcast_to(adjacency[..., None], (*adjacency.shape, logodds.shape[-1]))
    if unvisited == "ignore":
        # Values of never-updated cells (stamp 0, P = 0.5) are left out whenever an informed value
        # exists: the symmetric generalisation of Eq. 4.4's special case.
        informed = stamps[:, None, :, :] > 0  # (N, 1, H, C)
        any_informed = np.any(participate & informed, axis=2, keepdims=True)
        participate = participate & (informed | ~any_informed)
    values = np.where(participate, logodds[:, None, :, :], np.nan)
    values = np.sort(values, axis=2)
    mask = ~np.isnan(values)
    mask[:, :, 1:, :] &= values[:, :, 1:, :] != values[:, :, :-1, :]
    return values, mask


def _log_mean_probs(values: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``log(mean P)`` and ``log(1 - mean P)`` over the masked entries of axis 2, computed with
    log-sum-exp so that probabilities next to 0 or 1 keep their precision."""
    safe = np.where(mask, values, 0.0)
    n = mask.sum(axis=2)
    log_n = np.log(np.maximum(n, 1))
    log_p = np.logaddexp.reduce(np.where(mask, log_sigmoid(safe), -np.inf), axis=2) - log_n
    log_q = np.logaddexp.reduce(np.where(mask, log_sigmoid(-safe), -np.inf), axis=2) - log_n
    return log_p, log_q


def merge_average(
    logodds: np.ndarray, stamps: np.ndarray, adjacency: np.ndarray, unvisited: str = "ignore"
) -> tuple[np.ndarray, np.ndarray]:
    """Average (AVG, Eq. 4.4): arithmetic mean of the distinct neighbour probabilities.

    Args:
        unvisited: how Eq. 4.4's special case for an unvisited cell is read.
            ``"ignore"`` (default): never-updated values (P = 0.5, stamp 0) take no part when
            an informed value exists, for every holder alike (so a UAV that just observed a cell
            keeps its value instead of averaging it with the others' 0.5).
            ``"literal"``: exactly Eq. 4.4 — a holder whose own P is 0.5 and that sees n = 2
            distinct values takes the other one; otherwise the mean of the distinct values.
    """
    values, mask = _distinct_participants(logodds, stamps, adjacency, unvisited)
    log_p, log_q = _log_mean_probs(values, mask)
    merged = log_p - log_q
    if unvisited == "literal":
        # With n = 2 distinct values of which the holder's own is 0 (P = 0.5), their sum is the
        # other value.
        n = mask.sum(axis=2)
        other = np.where(mask, values, 0.0).sum(axis=2)
        merged = np.where((n == 2) & (logodds == 0.0), other, merged)
    return _finish(logodds, stamps, adjacency, merged)


def merge_wiog(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    weight: float,
    unvisited: str = "ignore",
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted integration of occupancy grids (WIOG, Eq. 4.5-4.9).

    ``P = w * P_avg + (1 - w) * P_iog`` with ``P_iog`` the product of odds (Eq. 4.5-4.7, a sum of
    log-odds) and ``P_avg`` the mean (Eq. 4.9) over the distinct participating values.
    ``weight = 0`` is plain IOG, which gets stuck as in Table 4.1. ``unvisited`` selects which
    values take part in the average, as in :func:`merge_average` (0.5 has odds 1, so it never
    changes the IOG product).
    """
    values, mask = _distinct_participants(logodds, stamps, adjacency, unvisited)
    log_pa, log_qa = _log_mean_probs(values, mask)
    iog = np.clip(np.where(mask, values, 0.0).sum(axis=2), -LOGODDS_CAP, LOGODDS_CAP)
    with np.errstate(divide="ignore"):
        log_w, log_1w = np.log(weight), np.log1p(-weight)
    log_p = np.logaddexp(log_w + log_pa, log_1w + log_sigmoid(iog))
    log_q = np.logaddexp(log_w + log_qa, log_1w + log_sigmoid(-iog))
    return _finish(logodds, stamps, adjacency, log_p - log_q)


def _finish(
    logodds: np.ndarray, stamps: np.ndarray, adjacency: np.ndarray, merged: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    touched = touched_cells(logodds, stamps, adjacency)
    new_logodds = np.where(touched, np.clip(merged, -LOGODDS_CAP, LOGODDS_CAP), logodds)
    new_stamps = newest_stamps(stamps, adjacency)
    return new_logodds, new_stamps


def newest_stamps(stamps: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """The newest time stamp among each holder's neighbours, per cell."""
    return np.max(_gather_neighbours(stamps, adjacency, -1), axis=2)


def merge_records(
    known: np.ndarray, rec_pos: np.ndarray, rec_neg: np.ndarray, adjacency: np.ndarray
) -> bool:
    """Exchange observation records (sensed data merging, SDM, section 4.3.4), in place.

    Each holder keeps, for every originating UAV ``o``, a copy of ``o``'s per-cell counts of
    positive and negative observations (``rec_pos``/``rec_neg`` of shape ``(N, H, A, C)``) and
    the time ``known[b, h, o]`` up to which that copy is complete. A UAV's record only grows, so
    any copy is a snapshot of a prefix of its history, identified by that time; merging takes,
    per origin, the newest snapshot among the neighbours. No observation is ever counted twice,
    however often and over however many hops the records meet.

    Returns:
        Whether any record changed.
    """
    masked = np.where(adjacency[..., None], known[:, None, :, :], -1)  # (N, H, H, A)
    src = np.argmax(masked, axis=2)  # (N, H, A)
    newest = np.take_along_axis(masked, src[:, :, None, :], axis=2)[:, :, 0, :]
    b, h, o = np.nonzero(newest > known)
    if b.size == 0:
        return False
    s = src[b, h, o]
    rec_pos[b, h, o] = rec_pos[b, s, o]
    rec_neg[b, h, o] = rec_neg[b, s, o]
    known[...] = newest
    return True
