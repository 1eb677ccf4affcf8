"""Map-merging rules of section 4.3, synchronous and vectorised over episodes, holders and cells.

Every rule takes the maps *before* this step's merge, ``logodds`` and ``stamps`` of shape
``(N, H, C)`` (episodes, holders, flattened cells), the ``(N, H, H)`` adjacency with True
diagonal (:mod:`uavsurv_envs.search.comms`; ``adjacency[b, h]`` is the neighbour set
``N_h`` of holder ``h``, itself included) and what was observed in this step (``now``, ``(N,)``
the current step, and ``fresh_llr``, ``(N, H, C)`` the log-likelihood ratio of each holder's own
observation of a cell in this step, read only where ``stamps == now``), and returns the merged
maps. No holder sees another's merged value in the same step (one hop per step).

The rules, for one holder ``h`` and one cell, following section 4.3:

* **Trigger.** "Map merging is only performed in those cells that have different time stamps
  with respect to the neighboring UAVs": a holder merges a cell when some neighbour's time
  stamp differs from its own. Equal stamps with different values (a value shared and averaged
  since) are left alone, so information that is already shared is never fused again. The one
  case the thesis does not discuss is handled below (simultaneous observations).
* **Time stamp.** The merged cell takes the newest stamp among the contributors, ``max(t)``.
* **The newest value** ``ν`` of a neighbourhood. Normally the value whose stamp is ``max(t)``.
  *Simultaneous observations* (ours): before the merge only a holder's own observation of this
  step gives a stamp equal to ``now``, so when two or more neighbours (``h`` included) hold
  stamp ``now`` they observed the cell in the same step, each knowing only its own observation
  of it. Then ``ν`` is the value of the lowest-index of them plus the log-likelihood ratios of the
  others' observations of this step (Eq. 4.1 applied once per observation): no observation is
  dropped and none is fused twice, and the holders that observed together trigger a merge even
  though their stamps are equal. If several neighbours share an *older* newest stamp with
  different values (possible only where a simultaneous observation reached holders partially:
  packet loss, the ground-station topology), the lowest index is taken: a time stamp cannot
  tell which of them knows more.
* **Simultaneous observations, the other reading** (``simultaneous="lowest_index"``): the
  thesis's rules with no special case. Eq. 4.3 is a set when several stamps equal ``max(t)``;
  it is resolved by the lowest index (``ν`` is the lowest-index newest holder's value, the
  others' observations of this step are not fused into it), and holders with equal stamps do
  not merge with each other (section 4.3: merging "is only performed in those cells that have
  different time stamps"). Under BU an outdated holder takes that value and every
  simultaneous observer keeps its own; under AVG / WIOG the observers' values are distinct
  values of ``P``. The thesis does not discuss the case; its statement that with unlimited
  communication BU "is sufficient to perform as good as sharing all observations" (section
  4.4) holds only with ``"fuse"``, the default.
* **BU** (Eq. 4.3): a holder whose stamp is outdated (``τ_h < max(t)``, section 4.3.1) takes
  ``ν``; a holder with the newest stamp keeps its value (simultaneous observers take ``ν``).
* **AVG** (Eq. 4.4) and **WIOG** (Eq. 4.5-4.9): the set ``P`` of Eq. 4.2 holds the *distinct*
  neighbour values (section 4.3.2: "n is equal to the number of UAVs with different values"),
  a group of simultaneous observers counting as the one value ``ν``. Eq. 4.4 as printed
  (``unvisited="literal"``, the default): a holder whose own P is 0.5 and that sees n = 2
  distinct values takes the other one; otherwise every holder takes the mean of all n
  distinct values, unvisited 0.5 values included. WIOG's mean (Eq. 4.9) has no special case.
  ``unvisited="ignore"`` (an option, not the printed equation): never-updated values (stamp 0,
  P = 0.5) are left out of the mean whenever an informed value exists, for every holder.
  Who takes the result is a reading (``receivers``): ``"all"`` (default) -- every holder for
  which the cell triggers merges ("the UAV U_i then overwrites P_i,c by this mean value");
  ``"outdated"`` -- only holders with an older stamp merge, as section 4.3.1 defines
  "outdated", and holders with the newest stamp keep their value (simultaneous observers take
  ``ν``).

Untouched cells keep their exact value. With unlimited range the maps of ``"bu"`` (and of
``"avg"``/``"wiog"`` with ``receivers="all"``, ``unvisited="ignore"``) stay identical, with
``simultaneous="fuse"``.

Fast path: when the graph among the communicating holders is complete in every episode
(unlimited range, the common case), pass ``full=participants`` (an ``(H,)`` bool mask of the
holders that communicate): every participant then has the same neighbour set, so the
neighbourhood's quantities are computed once per cell, in ``O(H C)`` instead of ``O(H^2 C)``;
non-participants are untouched. Both paths give identical results.

Floating-point order: sums over neighbours run in a fixed order (ascending holder index for the
log-likelihood ratios, ascending value for the averages), with ``accumulate``, so that any
selection of columns merges bit for bit like the whole map.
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


def _log_counts(n: np.ndarray) -> np.ndarray:
    """``log(max(n, 1))`` through a table, identical whatever the array's layout."""
    return np.log(np.arange(1, max(int(n.max(initial=1)), 1) + 1, dtype=np.float64))[
        np.maximum(n, 1) - 1
    ]


def _log_mean_probs(values: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``log(mean P)`` and ``log(1 - mean P)`` over the masked entries of axis 2, computed with
    log-sum-exp (in the order of axis 2) so that probabilities next to 0 or 1 keep their
    precision."""
    safe = np.where(mask, values, 0.0)
    log_n = _log_counts(mask.sum(axis=2))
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
    with np.errstate(divide="ignore"):
        log_w, log_1w = np.log(weight), np.log1p(-weight)
    log_p = np.logaddexp(log_w + log_pa, log_1w + log_sigmoid(iog))
    log_q = np.logaddexp(log_w + log_qa, log_1w + log_sigmoid(-iog))
    return _take(logodds, stamps, hood, log_p - log_q, receivers, full)


# -- the same rules over neighbour lists ----------------------------------------------------------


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


def _group_log_mean(grp: np.ndarray, val: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per group ``log(mean P)``, ``log(1 - mean P)`` (log-sum-exp in ascending value order)
    and the sum of the members' log-odds (the IOG product, Eq. 4.6)."""
    log_p = np.full(n.size, -np.inf)
    log_q = np.full(n.size, -np.inf)
    np.logaddexp.at(log_p, grp, log_sigmoid(val))
    np.logaddexp.at(log_q, grp, log_sigmoid(-val))
    log_n = _log_counts(n)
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


# -- the rules as strategies ----------------------------------------------------------------------


class MergeRule:
    """A merging rule of section 4.3 with its two implementations: :meth:`dense` over whole
    ``(N, H, C)`` maps (the reference) and :meth:`groups` over the neighbour lists of the
    receivers for which something triggers (:class:`Groups`; the general fast path). They agree
    bit for bit.

    Args:
        simultaneous: ``"fuse"`` (default) or ``"lowest_index"``: the reading of simultaneous
            observations (module docstring, :data:`SIMULTANEOUS_RULES`).

    Attributes:
        name: the env's ``merge`` value.
        merges_values: False for SDM, whose maps are computed from the sensor logs.
        fuse_simultaneous: ``simultaneous == "fuse"``.
        identical_under_full_graph: with a complete communication graph every step, every
            participant ends each merge with the same map (which permits the core's
            "observed cells only" fast path).
    """

    name = ""
    merges_values = True
    identical_under_full_graph = True
    fuse_simultaneous = True

    def __init__(self, simultaneous: str = "fuse") -> None:
        if simultaneous not in SIMULTANEOUS_RULES:
            raise ValueError(f"simultaneous must be one of {SIMULTANEOUS_RULES}, got "
                             f"{simultaneous!r}")  # fmt: skip
        self.simultaneous = simultaneous
        self.fuse_simultaneous = simultaneous == "fuse"
        # Unfused simultaneous observers keep different values under any rule.
        self.identical_under_full_graph = self.fuse_simultaneous

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        """The rule from the env's merge settings (each rule takes the ones it reads)."""
        return cls(simultaneous)

    def _now(self, now: np.ndarray | None) -> np.ndarray | None:
        """The step as the rules see it: ``None`` (nobody observed simultaneously) when
        simultaneous observations are not fused."""
        return now if self.fuse_simultaneous else None

    def _groups(self, groups: Groups) -> Groups:
        """``groups`` as the rules see them: with ``"lowest_index"`` no stamp equals the step
        (stamps are >= 0), so no group holds simultaneous observers."""
        if self.fuse_simultaneous:
            return groups
        return groups._replace(now=np.full_like(groups.now, -1))

    def dense(
        self,
        logodds: np.ndarray,
        stamps: np.ndarray,
        adjacency: np.ndarray,
        full: np.ndarray | None,
        now: np.ndarray,
        fresh_llr: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Merged ``(logodds, stamps)`` of ``(N, H, C)`` maps (module docstring)."""
        raise NotImplementedError

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        """Merged ``(logodds, stamps)`` of the receivers of ``groups``, ``(G,)`` each."""
        raise NotImplementedError


class BeliefUpdate(MergeRule):
    """BU (Eq. 4.3): an outdated holder takes the newest value.

    Args:
        simultaneous: as :class:`MergeRule`.
    """

    name = "bu"

    def dense(self, logodds, stamps, adjacency, full, now, fresh_llr):
        return merge_belief_update(logodds, stamps, adjacency, full, now=self._now(now),
                                   fresh_llr=fresh_llr)  # fmt: skip

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        groups = self._groups(groups)
        hood = _group_hood(groups)
        take = (groups.own_stamps < hood.tmax) | hood.simultaneous
        return np.where(take, hood.newest, groups.own_logodds), hood.tmax


class Average(MergeRule):
    """AVG (Eq. 4.4): the mean of the distinct neighbour probabilities.

    Args:
        unvisited: ``"literal"`` (default, Eq. 4.4 as printed) or ``"ignore"``
            (:func:`merge_average`).
        receivers: ``"all"`` or ``"outdated"`` (module docstring).
        simultaneous: as :class:`MergeRule`.
    """

    name = "avg"

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        return cls(unvisited, receivers, simultaneous)

    def __init__(
        self, unvisited: str = "literal", receivers: str = "all", simultaneous: str = "fuse"
    ) -> None:
        super().__init__(simultaneous)
        self.unvisited, self.receivers = unvisited, receivers
        self.identical_under_full_graph = (
            unvisited == "ignore" and receivers == "all" and self.fuse_simultaneous
        )

    def dense(self, logodds, stamps, adjacency, full, now, fresh_llr):
        return merge_average(logodds, stamps, adjacency, self.unvisited, full,
                             receivers=self.receivers, now=self._now(now),
                             fresh_llr=fresh_llr)  # fmt: skip

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        groups = self._groups(groups)
        hood = _group_hood(groups)
        grp, val, n = _group_members(groups, hood, self.unvisited)
        log_p, log_q, total = _group_log_mean(grp, val, n)
        merged = log_p - log_q
        if self.unvisited == "literal":
            merged = np.where((n == 2) & (groups.own_logodds == 0.0), total, merged)
        return _group_take(groups, hood, merged, self.receivers), hood.tmax


class WeightedIOG(MergeRule):
    """WIOG (Eq. 4.5-4.9): ``w P_avg + (1 - w) P_iog`` over the distinct neighbour values.

    Args:
        weight: ``w`` of Eq. 4.8 (0 is plain IOG).
        unvisited, receivers, simultaneous: as :class:`Average`.
    """

    name = "wiog"

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        return cls(weight, unvisited, receivers, simultaneous)

    def __init__(
        self,
        weight: float,
        unvisited: str = "literal",
        receivers: str = "all",
        simultaneous: str = "fuse",
    ) -> None:
        super().__init__(simultaneous)
        self.weight, self.unvisited, self.receivers = weight, unvisited, receivers
        self.identical_under_full_graph = (
            unvisited == "ignore" and receivers == "all" and self.fuse_simultaneous
        )

    def dense(self, logodds, stamps, adjacency, full, now, fresh_llr):
        return merge_wiog(logodds, stamps, adjacency, self.weight, self.unvisited, full,
                          receivers=self.receivers, now=self._now(now),
                          fresh_llr=fresh_llr)  # fmt: skip

    def groups(self, groups: Groups) -> tuple[np.ndarray, np.ndarray]:
        groups = self._groups(groups)
        hood = _group_hood(groups)
        grp, val, n = _group_members(groups, hood, self.unvisited)
        log_pa, log_qa, total = _group_log_mean(grp, val, n)
        iog = np.clip(total, -LOGODDS_CAP, LOGODDS_CAP)
        with np.errstate(divide="ignore"):
            log_w, log_1w = np.log(self.weight), np.log1p(-self.weight)
        merged = np.logaddexp(log_w + log_pa, log_1w + log_sigmoid(iog)) - np.logaddexp(
            log_w + log_qa, log_1w + log_sigmoid(-iog)
        )
        return _group_take(groups, hood, merged, self.receivers), hood.tmax


class SensedDataMerging(MergeRule):
    """SDM (section 4.3.4): the holders exchange sensor logs
    (:mod:`~uavsurv_envs.search.sensor_log`) and compute P from every reading they know of, so
    no map values are merged."""

    name = "sdm"
    merges_values = False

    @classmethod
    def from_settings(
        cls, weight: float, unvisited: str, receivers: str, simultaneous: str
    ) -> MergeRule:
        return cls()  # the logs hold every reading: no value to choose between observers


MERGE_RULES: dict[str, type[MergeRule] | None] = {
    "none": None,
    "bu": BeliefUpdate,
    "avg": Average,
    "wiog": WeightedIOG,
    "sdm": SensedDataMerging,
}
"""The one registry of the env's ``merge`` values: each name and its rule class (``None``: no
communication). The config's choices (``config.MERGES``), :func:`rule_for`, the compiled step's
codes (``kernels.RULE_CODES``: a rule's position here) and the parameter's documentation are
read from it."""

MERGE_CODES: dict[str, int] = {name: code for code, name in enumerate(MERGE_RULES)}
"""The compiled step's integer code of each ``merge`` value (its position in
:data:`MERGE_RULES`)."""


def rule_for(
    merge: str, weight: float, unvisited: str, receivers: str, simultaneous: str = "fuse"
) -> MergeRule | None:
    """The rule of the env's ``merge`` setting (``None`` for ``"none"``: no communication)."""
    if merge not in MERGE_RULES:
        raise ValueError(f"merge must be one of {tuple(MERGE_RULES)}, got {merge!r}")
    cls = MERGE_RULES[merge]
    if cls is None:
        return None
    return cls.from_settings(weight, unvisited, receivers, simultaneous)
