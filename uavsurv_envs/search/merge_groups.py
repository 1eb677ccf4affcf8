"""The merge rules of section 4.3 over neighbour lists: the receivers for which a cell triggers,
each with its neighbours (``MergeRule.groups``, the general fast path of
:class:`~uavsurv_envs.search.communication.Communication`), bit for bit the dense reference of
:mod:`~uavsurv_envs.search.merge_dense` (the rules: :mod:`~uavsurv_envs.search.merging`). The
compiled twin of one group is ``merge_kernels.merge_group``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uavsurv_envs.search.merge_dense import log_counts, wiog_mix
from uavsurv_envs.search.occupancy import LOGODDS_CAP, log_sigmoid


class Groups(NamedTuple):
    """Neighbourhoods of ``G`` (receiver, cell) pairs as one flat list of ``T`` neighbours.

    Group ``g`` is one receiver in one cell; its neighbours (the receiver itself included) are
    the entries ``starts[g] <= k < starts[g + 1]``, in ascending holder index. Built by the
    core for the cells where something triggers; memory grows with the number of links, not
    with ``H^2``.

    Attributes:
        starts: ``(G,)`` int64 first entry of each group (``starts[0] == 0``, non-decreasing).
        group: ``(T,)`` int64 group of each entry.
        sender: ``(T,)`` int64 holder index of each neighbour.
        logodds, stamps, fresh_llr: ``(T,)`` the neighbour's value, stamp and this step's
            observation log-likelihood ratio in the group's cell.
        own_logodds, own_stamps, now: ``(G,)`` the receiver's value and stamp, the step.
    """

    starts: np.ndarray
    group: np.ndarray
    sender: np.ndarray
    logodds: np.ndarray
    stamps: np.ndarray
    fresh_llr: np.ndarray
    own_logodds: np.ndarray
    own_stamps: np.ndarray
    now: np.ndarray


class _GroupHood(NamedTuple):
    """Per group ``(G,)``: as :class:`_Neighbourhood`, over neighbour lists."""

    tmax: np.ndarray
    tmin: np.ndarray
    newest: np.ndarray
    simultaneous: np.ndarray
    fresh: np.ndarray  # (T,)
    first: np.ndarray  # entry index of the first simultaneous observer (big where none)


def _group_hood(g: Groups) -> _GroupHood:
    reduce_at = g.starts
    tmax = np.maximum.reduceat(g.stamps, reduce_at)
    tmin = np.minimum.reduceat(g.stamps, reduce_at)
    fresh = g.stamps == g.now[g.group]
    simultaneous = np.add.reduceat(fresh.astype(np.int64), reduce_at) >= 2
    entry = np.arange(g.group.size)
    big = np.iinfo(np.int64).max
    first = np.minimum.reduceat(np.where(fresh, entry, big), reduce_at)
    newest_entry = np.minimum.reduceat(np.where(g.stamps == tmax[g.group], entry, big), reduce_at)
    others = np.zeros(g.starts.size)
    extra = fresh & (entry != first[g.group])
    np.add.at(others, g.group[extra], g.fresh_llr[extra])
    base = g.logodds[np.where(simultaneous, first, newest_entry)]
    fused = np.clip(base + others, -LOGODDS_CAP, LOGODDS_CAP)
    newest = np.where(simultaneous, fused, g.logodds[newest_entry])
    return _GroupHood(tmax, tmin, newest, simultaneous, fresh, first)


def _group_members(
    g: Groups, hood: _GroupHood, unvisited: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct member values of every group: ``(group, value)`` of each member, sorted by
    group then ascending value, and the number of members per group."""
    n_groups = g.starts.size
    entry = np.arange(g.group.size)
    sim_entry = hood.simultaneous[g.group]
    # A group of simultaneous observers is one member carrying the fused value.
    stand_in = hood.fresh & sim_entry & (entry == hood.first[g.group])
    member = ~(hood.fresh & sim_entry) | stand_in
    values = np.where(stand_in, hood.newest[g.group], g.logodds)
    if unvisited == "ignore":
        informed = g.stamps > 0
        any_informed = np.zeros(n_groups, dtype=bool)
        np.logical_or.at(any_informed, g.group[member & informed], True)
        member &= informed | ~any_informed[g.group]
    idx = np.flatnonzero(member)
    order = idx[np.lexsort((values[idx], g.group[idx]))]  # by group, then ascending value
    grp, val = g.group[order], values[order]
    distinct = np.ones(order.size, dtype=bool)
    distinct[1:] = (grp[1:] != grp[:-1]) | (val[1:] != val[:-1])
    grp, val = grp[distinct], val[distinct]
    return grp, val, np.bincount(grp, minlength=n_groups)


def _group_log_mean(
    grp: np.ndarray, val: np.ndarray, n: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per group ``log(mean P)``, ``log(1 - mean P)`` (log-sum-exp in ascending value order)
    and the sum of the members' log-odds (the IOG product, Eq. 4.6)."""
    log_p = np.full(n.size, -np.inf)
    log_q = np.full(n.size, -np.inf)
    np.logaddexp.at(log_p, grp, log_sigmoid(val))
    np.logaddexp.at(log_q, grp, log_sigmoid(-val))
    log_n = log_counts(n)
    total = np.zeros(n.size)
    np.add.at(total, grp, val)
    return log_p - log_n, log_q - log_n, total


def _group_take(g: Groups, hood: _GroupHood, merged: np.ndarray, receivers: str) -> np.ndarray:
    merged = np.clip(merged, -LOGODDS_CAP, LOGODDS_CAP)
    if receivers == "all":
        trigger = (g.own_stamps != hood.tmax) | (g.own_stamps != hood.tmin) | hood.simultaneous
        return np.where(trigger, merged, g.own_logodds)
    return np.where(
        g.own_stamps < hood.tmax, merged, np.where(hood.simultaneous, hood.newest, g.own_logodds)
    )


def groups_belief_update(g: Groups) -> tuple[np.ndarray, np.ndarray]:
    """BU (Eq. 4.3) of every group: ``(logodds, stamps)``, ``(G,)`` each (as
    :func:`~uavsurv_envs.search.merge_dense.merge_belief_update`)."""
    hood = _group_hood(g)
    take = (g.own_stamps < hood.tmax) | hood.simultaneous
    return np.where(take, hood.newest, g.own_logodds), hood.tmax


def _group_means(
    g: Groups, unvisited: str
) -> tuple[_GroupHood, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The neighbourhoods and, per group, the number of distinct members, ``log(mean P)``,
    ``log(1 - mean P)`` and the members' sum."""
    hood = _group_hood(g)
    grp, val, n = _group_members(g, hood, unvisited)
    log_p, log_q, total = _group_log_mean(grp, val, n)
    return hood, n, log_p, log_q, total


def groups_average(g: Groups, unvisited: str, receivers: str) -> tuple[np.ndarray, np.ndarray]:
    """AVG (Eq. 4.4) of every group (as :func:`~uavsurv_envs.search.merge_dense.merge_average`)."""
    hood, n, log_p, log_q, total = _group_means(g, unvisited)
    merged = log_p - log_q
    if unvisited == "literal":
        merged = np.where((n == 2) & (g.own_logodds == 0.0), total, merged)
    return _group_take(g, hood, merged, receivers), hood.tmax


def groups_wiog(
    g: Groups, weight: float, unvisited: str, receivers: str
) -> tuple[np.ndarray, np.ndarray]:
    """WIOG (Eq. 4.5-4.9) of every group (as
    :func:`~uavsurv_envs.search.merge_dense.merge_wiog`)."""
    hood, _n, log_pa, log_qa, total = _group_means(g, unvisited)
    iog = np.clip(total, -LOGODDS_CAP, LOGODDS_CAP)
    return _group_take(g, hood, wiog_mix(log_pa, log_qa, iog, weight), receivers), hood.tmax
