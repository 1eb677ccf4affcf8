"""The merge rules of section 4.3 over whole ``(N, H, C)`` maps: the reference implementation
(``MergeRule.dense``; :mod:`~uavsurv_envs.search.merging` states the rules, its module docstring
the trigger, the newest value, simultaneous observations, and the fast path ``full``).

Every function takes the maps before this step's merge, the ``(N, H, H)`` neighbour sets
(diagonal True) and what was observed in this step, and returns the merged maps. Sums over
neighbours run in a fixed order (ascending holder index for the log-likelihood ratios,
ascending value for the averages), with ``accumulate``, so that any selection of columns merges
bit for bit like the whole map. The same rules over neighbour lists are
:mod:`~uavsurv_envs.search.merge_groups`; compiled, :mod:`~uavsurv_envs.search.merge_kernels`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uavsurv_envs.search.occupancy import LOGODDS_CAP, log_sigmoid

UNVISITED_RULES = ("literal", "ignore")
"""Readings of Eq. 4.4's unvisited cells: ``"literal"`` (the printed equation, the default) or
``"ignore"`` (unvisited 0.5 values left out of the mean)."""
RECEIVER_RULES = ("all", "outdated")
SIMULTANEOUS_RULES = ("fuse", "lowest_index")
"""Readings of simultaneous observations (equal newest stamps): ``"fuse"`` (ours, the default)
or ``"lowest_index"`` (Eq. 4.3's set resolved by the lowest index, nothing fused)."""


class _Neighbourhood(NamedTuple):
    """Per receiver and cell, ``(N, R, C)``: newest and oldest stamp among the neighbours, the
    newest value ``ν``, whether simultaneous observations were fused into it, and the
    lowest-index simultaneous observer (``first``; meaningful where ``simultaneous``);
    ``fresh`` ``(N, R, H, C)`` marks the neighbours that observed the cell in this step."""

    tmax: np.ndarray
    tmin: np.ndarray
    newest: np.ndarray
    simultaneous: np.ndarray
    fresh: np.ndarray
    first: np.ndarray

    @property
    def fused(self) -> np.ndarray:
        """``(N, R, H, C)``: the simultaneous observers of each receiver and cell."""
        return self.fresh & self.simultaneous[:, :, None, :]


def _views(values: np.ndarray, adjacency: np.ndarray, fill, full: np.ndarray | None) -> np.ndarray:
    """Neighbour views ``(N, R, H, C)``: entry ``[b, r, u]`` is holder u's value as received by
    receiver r (``fill`` where u is not a neighbour). ``R = H`` in general; with ``full`` a single
    receiver stands for all participants."""
    if full is None:
        return np.where(adjacency[..., None], values[:, None, :, :], fill)
    return np.where(full[None, None, :, None], values[:, None, :, :], fill)


def _linked(adjacency: np.ndarray, full: np.ndarray | None) -> np.ndarray:
    """``(N, R, H, 1)`` bool: u is a neighbour of receiver r."""
    if full is None:
        return adjacency[..., None]
    return np.broadcast_to(full[None, None, :, None], (adjacency.shape[0], 1, full.size, 1))


def _sequential_sum(values: np.ndarray, axis: int) -> np.ndarray:
    """Sum along ``axis`` strictly in index order (``accumulate``, never pairwise)."""
    return np.take(np.add.accumulate(values, axis=axis), -1, axis=axis)


def _neighbourhood(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    now: np.ndarray | None,
    fresh_llr: np.ndarray | None,
    full: np.ndarray | None,
) -> _Neighbourhood:
    n, h, c = logodds.shape
    st = _views(stamps, adjacency, -1, full)  # (N, R, H, C)
    r = st.shape[1]
    tmax = st.max(axis=2)
    tmin = np.where(_linked(adjacency, full), stamps[:, None, :, :], np.iinfo(np.int64).max).min(
        axis=2
    )
    b_idx = np.arange(n)[:, None, None]
    c_idx = np.arange(c)[None, None, :]
    newest = logodds[b_idx, np.argmax(st, axis=2), c_idx]  # first holder with the newest stamp
    if now is None:
        fresh = np.zeros(st.shape, dtype=bool)
    else:
        fresh = st == np.asarray(now, dtype=np.int64).reshape(n, 1, 1, 1)
    simultaneous = fresh.sum(axis=2) >= 2  # (N, R, C)
    first = np.argmax(fresh, axis=2)  # lowest-index simultaneous observer
    if simultaneous.any():
        others = np.zeros((n, r, c))
        if fresh_llr is not None:
            index = np.arange(h)[None, None, :, None]
            extra = fresh & (index != first[:, :, None, :])
            others = _sequential_sum(np.where(extra, fresh_llr[:, None, :, :], 0.0), axis=2)
        fused = np.clip(logodds[b_idx, first, c_idx] + others, -LOGODDS_CAP, LOGODDS_CAP)
        newest = np.where(simultaneous, fused, newest)
    return _Neighbourhood(tmax, tmin, newest, simultaneous, fresh, first)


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


def newest_stamps(
    stamps: np.ndarray, adjacency: np.ndarray, full: np.ndarray | None = None
) -> np.ndarray:
    """The newest time stamp among each holder's neighbours, per cell (every rule's new stamp)."""
    return _scatter(np.max(_views(stamps, adjacency, -1, full), axis=2), stamps, full)


def merge_belief_update(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    full: np.ndarray | None = None,
    *,
    now: np.ndarray | None = None,
    fresh_llr: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Belief update (BU, Eq. 4.3): an outdated holder takes the newest value (module docstring).

    Args:
        logodds, stamps: ``(N, H, C)`` maps before the merge.
        adjacency: ``(N, H, H)`` neighbour sets (diagonal True).
        full: participants mask for the complete-graph fast path.
        now: ``(N,)`` current step (``None``: nobody observed in this step).
        fresh_llr: ``(N, H, C)`` log-likelihood ratio of each holder's own observation of this
            step (read where ``stamps == now``).
    """
    hood = _neighbourhood(logodds, stamps, adjacency, now, fresh_llr, full)
    own_st = _own(stamps, full)
    take = (own_st < hood.tmax) | hood.simultaneous
    new_lo = np.where(take, hood.newest, _own(logodds, full))
    return _scatter(new_lo, logodds, full), _scatter(hood.tmax, stamps, full)


def _members(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    hood: _Neighbourhood,
    unvisited: str,
    full: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of ``P`` per receiver, sorted: ``(values, mask)`` of shape
    ``(N, R, H, C)``, ``values`` sorted along axis 2 (NaN for non-members, sorted last) and
    ``mask`` True on the first occurrence of each distinct member value."""
    h = logodds.shape[1]
    index = np.arange(h)[None, None, :, None]
    participate = np.broadcast_to(_linked(adjacency, full), hood.fused.shape)
    # A group of simultaneous observers is one member, carrying the fused value.
    stand_in = hood.fused & (index == hood.first[:, :, None, :])
    participate = participate & (~hood.fused | stand_in)
    values = np.where(stand_in, hood.newest[:, :, None, :], logodds[:, None, :, :])
    if unvisited == "ignore":
        # Values of never-updated cells (stamp 0, P = 0.5) are left out whenever an informed value
        # exists: the symmetric generalisation of Eq. 4.4's special case.
        informed = stamps[:, None, :, :] > 0  # (N, 1, H, C)
        any_informed = np.any(participate & informed, axis=2, keepdims=True)
        participate = participate & (informed | ~any_informed)
    values = np.sort(np.where(participate, values, np.nan), axis=2)
    mask = ~np.isnan(values)
    mask[:, :, 1:, :] &= values[:, :, 1:, :] != values[:, :, :-1, :]
    return values, mask


def log_counts(n: np.ndarray) -> np.ndarray:
    """``log(max(n, 1))`` through a table, identical whatever the array's layout."""
    return np.log(np.arange(1, max(int(n.max(initial=1)), 1) + 1, dtype=np.float64))[
        np.maximum(n, 1) - 1
    ]


def _log_mean_probs(values: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``log(mean P)`` and ``log(1 - mean P)`` over the masked entries of axis 2, computed with
    log-sum-exp (in the order of axis 2) so that probabilities next to 0 or 1 keep their
    precision."""
    safe = np.where(mask, values, 0.0)
    log_n = log_counts(mask.sum(axis=2))
    acc = np.logaddexp.accumulate
    log_p = acc(np.where(mask, log_sigmoid(safe), -np.inf), axis=2)[:, :, -1] - log_n
    log_q = acc(np.where(mask, log_sigmoid(-safe), -np.inf), axis=2)[:, :, -1] - log_n
    return log_p, log_q


def _take(
    logodds: np.ndarray,
    stamps: np.ndarray,
    hood: _Neighbourhood,
    merged: np.ndarray,
    receivers: str,
    full: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Which holders take the merged value ``merged`` ``(N, R, C)`` (module docstring)."""
    own_st, own_lo = _own(stamps, full), _own(logodds, full)
    merged = np.clip(merged, -LOGODDS_CAP, LOGODDS_CAP)
    if receivers == "all":
        trigger = (own_st != hood.tmax) | (own_st != hood.tmin) | hood.simultaneous
        new_lo = np.where(trigger, merged, own_lo)
    elif receivers == "outdated":
        new_lo = np.where(
            own_st < hood.tmax, merged, np.where(hood.simultaneous, hood.newest, own_lo)
        )
    else:
        raise ValueError(f"receivers must be one of {RECEIVER_RULES}, got {receivers!r}")
    return _scatter(new_lo, logodds, full), _scatter(hood.tmax, stamps, full)


def merge_average(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    unvisited: str = "literal",
    full: np.ndarray | None = None,
    *,
    receivers: str = "all",
    now: np.ndarray | None = None,
    fresh_llr: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Average (AVG, Eq. 4.4): arithmetic mean of the distinct neighbour probabilities.

    Args:
        unvisited: how Eq. 4.4's unvisited cells are read.
            ``"literal"`` (default): exactly Eq. 4.4 as printed -- a holder whose own P is 0.5
            and that sees n = 2 distinct values takes the other one; otherwise the mean of all
            the distinct values, unvisited 0.5 values included.
            ``"ignore"`` (an option): never-updated values (P = 0.5, stamp 0) take no part when
            an informed value exists, for every holder alike (so a UAV that just observed a cell
            keeps its value instead of averaging it with the others' 0.5).
        receivers: ``"all"`` or ``"outdated"`` (module docstring).
        full, now, fresh_llr: as in :func:`merge_belief_update`.
    """
    hood = _neighbourhood(logodds, stamps, adjacency, now, fresh_llr, full)
    values, mask = _members(logodds, stamps, adjacency, hood, unvisited, full)
    log_p, log_q = _log_mean_probs(values, mask)
    merged = log_p - log_q  # (N, R, C)
    if unvisited == "literal":
        # With n = 2 distinct values of which the holder's own is 0 (P = 0.5), their sum is the
        # other value.
        n = mask.sum(axis=2)
        other = _sequential_sum(np.where(mask, values, 0.0), axis=2)
        merged = np.where((n == 2) & (_own(logodds, full) == 0.0), other, merged)
    return _take(logodds, stamps, hood, merged, receivers, full)


def merge_wiog(
    logodds: np.ndarray,
    stamps: np.ndarray,
    adjacency: np.ndarray,
    weight: float,
    unvisited: str = "literal",
    full: np.ndarray | None = None,
    *,
    receivers: str = "all",
    now: np.ndarray | None = None,
    fresh_llr: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted integration of occupancy grids (WIOG, Eq. 4.5-4.9).

    ``P = w * P_avg + (1 - w) * P_iog`` with ``P_iog`` the product of odds (Eq. 4.5-4.7, a sum of
    log-odds) and ``P_avg`` the mean (Eq. 4.9) over the distinct participating values.
    ``weight = 0`` is plain IOG, which gets stuck as in Table 4.1. ``unvisited`` selects which
    values take part in the average, as in :func:`merge_average` (0.5 has odds 1, so it never
    changes the IOG product); ``receivers``, ``full``, ``now``, ``fresh_llr`` as there.
    """
    hood = _neighbourhood(logodds, stamps, adjacency, now, fresh_llr, full)
    values, mask = _members(logodds, stamps, adjacency, hood, unvisited, full)
    log_pa, log_qa = _log_mean_probs(values, mask)
    iog = _sequential_sum(np.where(mask, values, 0.0), axis=2)
    iog = np.clip(iog, -LOGODDS_CAP, LOGODDS_CAP)
    return _take(logodds, stamps, hood, wiog_mix(log_pa, log_qa, iog, weight), receivers, full)


def wiog_mix(log_pa: np.ndarray, log_qa: np.ndarray, iog: np.ndarray, weight: float) -> np.ndarray:
    """WIOG's log-odds (Eq. 4.8) from the average's ``log(P_avg)``, ``log(1 - P_avg)`` and the
    IOG log-odds ``iog`` (Eq. 4.5-4.7, saturated): ``log(w P_avg + (1 - w) P_iog)`` minus
    ``log(w (1 - P_avg) + (1 - w) (1 - P_iog))``, each a log-sum-exp."""
    with np.errstate(divide="ignore"):
        log_w, log_1w = np.log(weight), np.log1p(-weight)
    log_p = np.logaddexp(log_w + log_pa, log_1w + log_sigmoid(iog))
    log_q = np.logaddexp(log_w + log_qa, log_1w + log_sigmoid(-iog))
    return log_p - log_q
