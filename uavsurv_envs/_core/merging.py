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

Fast path: when the graph among the communicating holders is complete in every episode
(unlimited range, the common case), pass ``full=participants`` (an ``(H,)`` bool mask of the
holders that communicate) instead of relying on the ``(N, H, H, C)`` neighbour views: every
participant then has the same neighbour set, so the merge is computed once per cell and
broadcast, in ``O(H C)`` instead of ``O(H^2 C)``. Both paths give identical results.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.occupancy import LOGODDS_CAP, log_sigmoid

UNVISITED_RULES = ("ignore", "literal")


def _views(values: np.ndarray, adjacency: np.ndarray, fill, full: np.ndarray | None) -> np.ndarray:
    """Neighbour views ``(N, R, H, C)``: entry ``[b, r, u]`` is holder u's value as received by
    receiver r (``fill`` where u is not a neighbour). ``R = H`` in general; with ``full`` a single
    receiver stands for all participants."""
    if full is None:
        return np.where(adjacency[..., None], values[:, None, :, :], fill)
    return np.where(full[None, None, :, None], values[:, None, :, :], fill)


def _own(values: np.ndarray, full: np.ndarray | None) -> np.ndarray:
    """Each receiver's own values, shaped like the receivers of :func:`_views` ``(N, R', C)``."""
    return values if full is None else values[:, full]


def _scatter(result: np.ndarray, old: np.ndarray, full: np.ndarray | None) -> np.ndarray:
    """Receivers' results back to all holders ``(N, H, C)``."""
    if full is None:
        return result
    out = old.copy()
    out[:, full] = result
    return out


def touched_cells(
    logodds: np.ndarray, stamps: np.ndarray, adjacency: np.ndarray, full: np.ndarray | None = None
) -> np.ndarray:
    """Cells where some neighbour's time stamp or value differs from the receiver's:
    ``(N, H, C)`` bool, or ``(N, 1, C)`` with ``full``."""
    if full is not None:
        lo, st = logodds[:, full], stamps[:, full]
        same = np.all((lo == lo[:, :1]) & (st == st[:, :1]), axis=1, keepdims=True)
        return ~same
    diff = (stamps[:, None, :, :] != stamps[:, :, None, :]) | (
        logodds[:, None, :, :] != logodds[:, :, None, :]
    )
    # diff[b, h, u, c]: neighbour u differs from holder h in cell c.
    return np.any(diff & adjacency[..., None], axis=2)


def merge_belief_update(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    full: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Belief update (BU, Eq. 4.3): take the value with the newest time stamp.

    Among equally new values the lowest holder index wins (``argmax`` returns the first maximum),
    which every holder applies identically.
    """
    masked = _views(stamps, adjacency, -1, full)  # (N, R, H, C)
    best = np.argmax(masked, axis=2)  # (N, R, C)
    n, _, c = logodds.shape
    b_idx = np.arange(n)[:, None, None]
    c_idx = np.arange(c)[None, None, :]
    new_lo = _scatter(logodds[b_idx, best, c_idx], logodds, full)
    new_st = _scatter(stamps[b_idx, best, c_idx], stamps, full)
    return new_lo, new_st


def _distinct_participants(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    unvisited: str,
    full: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sorted neighbour values with a mask of the distinct participating ones.

    Returns ``(values, mask)`` of shape ``(N, R, H, C)``: ``values`` sorted along axis 2 (NaN
    for non-participants, sorted last) and ``mask`` True on the first occurrence of each distinct
    participating value.
    """
    participate = _views(np.ones(stamps.shape, dtype=bool), adjacency, False, full)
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
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    unvisited: str = "ignore",
    full: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Average (AVG, Eq. 4.4): arithmetic mean of the distinct neighbour probabilities.

    Args:
        unvisited: how Eq. 4.4's special case for an unvisited cell is read.
            ``"ignore"`` (default): never-updated values (P = 0.5, stamp 0) take no part when
            an informed value exists, for every holder alike (so a UAV that just observed a cell
            keeps its value instead of averaging it with the others' 0.5).
            ``"literal"``: exactly Eq. 4.4 -- a holder whose own P is 0.5 and that sees n = 2
            distinct values takes the other one; otherwise the mean of the distinct values.
        full: participants mask for the complete-graph fast path (see module docstring).
    """
    values, mask = _distinct_participants(logodds, stamps, adjacency, unvisited, full)
    log_p, log_q = _log_mean_probs(values, mask)
    merged = log_p - log_q  # (N, R, C)
    if unvisited == "literal":
        # With n = 2 distinct values of which the holder's own is 0 (P = 0.5), their sum is the
        # other value.
        n = mask.sum(axis=2)
        other = np.where(mask, values, 0.0).sum(axis=2)
        merged = np.where((n == 2) & (_own(logodds, full) == 0.0), other, merged)
    return _finish(logodds, stamps, adjacency, merged, full)


def merge_wiog(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    weight: float,
    unvisited: str = "ignore",
    full: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted integration of occupancy grids (WIOG, Eq. 4.5-4.9).

    ``P = w * P_avg + (1 - w) * P_iog`` with ``P_iog`` the product of odds (Eq. 4.5-4.7, a sum of
    log-odds) and ``P_avg`` the mean (Eq. 4.9) over the distinct participating values.
    ``weight = 0`` is plain IOG, which gets stuck as in Table 4.1. ``unvisited`` selects which
    values take part in the average, as in :func:`merge_average` (0.5 has odds 1, so it never
    changes the IOG product).
    """
    values, mask = _distinct_participants(logodds, stamps, adjacency, unvisited, full)
    log_pa, log_qa = _log_mean_probs(values, mask)
    iog = np.clip(np.where(mask, values, 0.0).sum(axis=2), -LOGODDS_CAP, LOGODDS_CAP)
    with np.errstate(divide="ignore"):
        log_w, log_1w = np.log(weight), np.log1p(-weight)
    log_p = np.logaddexp(log_w + log_pa, log_1w + log_sigmoid(iog))
    log_q = np.logaddexp(log_w + log_qa, log_1w + log_sigmoid(-iog))
    return _finish(logodds, stamps, adjacency, log_p - log_q, full)


def _finish(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    merged: np.ndarray,
    full: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    touched = touched_cells(logodds, stamps, adjacency, full)
    own = _own(logodds, full)
    new_lo = np.where(touched, np.clip(merged, -LOGODDS_CAP, LOGODDS_CAP), own)
    return _scatter(new_lo, logodds, full), newest_stamps(stamps, adjacency, full)


def newest_stamps(
    stamps: np.ndarray, adjacency: np.ndarray, full: np.ndarray | None = None
) -> np.ndarray:
    """The newest time stamp among each holder's neighbours, per cell."""
    return _scatter(np.max(_views(stamps, adjacency, -1, full), axis=2), stamps, full)
