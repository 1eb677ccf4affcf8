"""The compiled twins of the merge rules (section 4.3; :mod:`~uavsurv_envs.search.merging`),
one group or one cell at a time, for :func:`uavsurv_envs.search.kernels.step` and the delayed
links' kernels.

Pairs, function by function (numpy reference <- compiled twin):

* ``np.logaddexp``, :func:`~uavsurv_envs.search.occupancy.log_sigmoid`, ``np.clip`` <-
  :func:`logaddexp` (numpy's scalar formula), :func:`log_sigmoid`, :func:`clip`;
* ``merging.MergeRule.groups`` on one group (:class:`~uavsurv_envs.search.merging.Groups`:
  BU Eq. 4.3, AVG Eq. 4.4, WIOG Eq. 4.5-4.9) <- :func:`merge_group`, whose averages end in
  :func:`mean_result`;
* one receiver's group of ``Communication._merge_triggered`` <- :func:`merge_cell`;
* ``Communication._merge_arriving`` (delayed links) <- :func:`merge_arriving` (with
  :func:`merge_sorted`, :func:`add_member`); the ``np.maximum.at`` of their prefixes <-
  :func:`arriving_prefixes`.

Bit for bit (``tests/envs/search/test_compiled.py``): sums in the reference's order, no
fastmath, the logarithms of numpy's SIMD loops passed in as tables (module docstring of
:mod:`~uavsurv_envs.search.kernels`).
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs.search.merging import MERGE_CODES

LOGE2 = float(np.log(2.0))

RULE_NONE, RULE_BU, RULE_AVG, RULE_WIOG, RULE_SDM = (
    MERGE_CODES[name] for name in ("none", "bu", "avg", "wiog", "sdm")
)
"""The compiled code of each ``merge`` value (the registry's, ``merging.MERGE_CODES``)."""

_JIT = dict(nogil=True, fastmath=False)


@njit(**_JIT)
def logaddexp(x, y):
    """numpy's ``npy_logaddexp`` (the scalar loop of ``np.logaddexp``)."""
    if x == y:
        return x + LOGE2
    tmp = x - y
    if tmp > 0:
        return x + np.log1p(np.exp(-tmp))
    if tmp <= 0:
        return y + np.log1p(np.exp(tmp))
    return tmp


@njit(**_JIT)
def log_sigmoid(x):
    return -logaddexp(0.0, -x)


@njit(**_JIT)
def clip(x, cap):
    if x < -cap:
        return -cap
    if x > cap:
        return cap
    return x


@njit(inline="always", **_JIT)
def merge_group(
    rule, m, own_lo, own_st, now, cap, unvisited_literal, receivers_all, log_w, log_1w,
    log_table, buf_lo, buf_st, buf_fr, buf_val,
):  # fmt: skip
    """Merged ``(value, stamp)`` of one group of ``merging.Groups``: its ``m`` entries'
    values, stamps and own readings of this step in ``buf_lo``, ``buf_st``, ``buf_fr`` (in the
    group's order), the receiver's own value and stamp ``own_lo``, ``own_st``; ``buf_val`` is
    work space."""
    tmax = buf_st[0]
    tmin = buf_st[0]
    newest_e = 0
    first = -1
    n_fresh = 0
    for e in range(m):
        s = buf_st[e]
        if s > tmax:
            tmax = s
            newest_e = e
        if s < tmin:
            tmin = s
        if s == now:
            n_fresh += 1
            if first < 0:
                first = e
    sim = n_fresh >= 2
    if sim:
        others = 0.0
        for e in range(m):
            if buf_st[e] == now and e != first:
                others += buf_fr[e]
        newest = clip(buf_lo[first] + others, cap)
    else:
        newest = buf_lo[newest_e]
    if rule == RULE_BU:
        if own_st < tmax or sim:
            return newest, tmax
        return own_lo, tmax
    # AVG / WIOG: the distinct member values, ascending (merging's group members)
    any_informed = False
    for e in range(m):
        member = not (buf_st[e] == now and sim) or e == first
        if member and buf_st[e] > 0:
            any_informed = True
    k = 0
    for e in range(m):
        fresh_sim = buf_st[e] == now and sim
        stand_in = fresh_sim and e == first
        member = not fresh_sim or stand_in
        if not unvisited_literal and not (buf_st[e] > 0 or not any_informed):
            member = False
        if member:
            v = newest if stand_in else buf_lo[e]
            # stable insertion into the sorted prefix
            p = k
            while p > 0 and buf_val[p - 1] > v:
                buf_val[p] = buf_val[p - 1]
                p -= 1
            buf_val[p] = v
            k += 1
    n = 0
    log_p = -np.inf
    log_q = -np.inf
    total = 0.0
    for e in range(k):
        v = buf_val[e]
        if e > 0 and v == buf_val[n - 1]:
            continue
        buf_val[n] = v
        n += 1
        log_p = logaddexp(log_p, log_sigmoid(v))
        log_q = logaddexp(log_q, log_sigmoid(-v))
        total += v
    return mean_result(
        rule, n, log_p, log_q, total, own_lo, own_st, tmax, tmin, sim, newest, cap,
        unvisited_literal, receivers_all, log_w, log_1w, log_table,
    )  # fmt: skip


@njit(inline="always", **_JIT)
def mean_result(
    rule, n, log_p, log_q, total, own_lo, own_st, tmax, tmin, sim, newest, cap,
    unvisited_literal, receivers_all, log_w, log_1w, log_table,
):  # fmt: skip
    """AVG / WIOG's ``(value, stamp)`` of a group from its ``n`` distinct member values'
    log-sum-exps ``log_p`` (of P), ``log_q`` (of 1 - P) and their sum ``total``, accumulated
    in ascending value; ``tmax``, ``tmin``, ``sim``, ``newest`` of the neighbourhood."""
    log_n = log_table[max(n, 1) - 1]
    log_p -= log_n
    log_q -= log_n
    if rule == RULE_AVG:
        merged = log_p - log_q
        if unvisited_literal and n == 2 and own_lo == 0.0:
            merged = total
    else:
        iog = clip(total, cap)
        merged = logaddexp(log_w + log_p, log_1w + log_sigmoid(iog)) - logaddexp(
            log_w + log_q, log_1w + log_sigmoid(-iog)
        )
    merged = clip(merged, cap)
    if receivers_all:
        if own_st != tmax or own_st != tmin or sim:
            return merged, tmax
        return own_lo, tmax
    if own_st < tmax:
        return merged, tmax
    if sim:
        return newest, tmax
    return own_lo, tmax


@njit(inline="always", **_JIT)
def merge_cell(
    rule, b, i, c, lo, st, nbr, deg, pos, obs_llr, now, n_uavs, cap, unvisited_literal,
    receivers_all, log_w, log_1w, log_table, buf_lo, buf_st, buf_fr, buf_val,
):  # fmt: skip
    """Merged ``(value, stamp)`` of receiver ``i`` in cell ``c`` of episode ``b`` from the
    pre-merge maps: ``merging.Groups`` semantics (one group; ``nbr[i, :deg[i]]`` the neighbours
    in ascending index, ``i`` included)."""
    m = deg[i]
    for e in range(m):
        j = nbr[i, e]
        buf_lo[e] = lo[b, j, c]
        buf_st[e] = st[b, j, c]
        fr = 0.0
        if j < n_uavs and pos[b, j] == c:
            fr = obs_llr[b, j]
        buf_fr[e] = fr
    return merge_group(
        rule, m, lo[b, i, c], st[b, i, c], now, cap, unvisited_literal, receivers_all, log_w,
        log_1w, log_table, buf_lo, buf_st, buf_fr, buf_val,
    )  # fmt: skip


@njit(**_JIT)
def arriving_prefixes(arriving, known, known_d):
    """The delayed links' sensor-log prefixes, in place: ``known[b, i, o]`` becomes the newest
    of its own and ``known_d[b, j, o]`` over the senders ``j`` with ``arriving[b, i, j]``
    (``np.maximum.at`` of :meth:`Communication._run_delayed
    <uavsurv_envs.search.communication.Communication._run_delayed>`)."""
    n_envs, h, n_uavs = known.shape
    for b in range(n_envs):
        for i in range(h):
            for j in range(h):
                if arriving[b, i, j]:
                    for o in range(n_uavs):
                        if known_d[b, j, o] > known[b, i, o]:
                            known[b, i, o] = known_d[b, j, o]


@njit(inline="always", **_JIT)
def add_member(v, sig_v, sig_neg_v, n, last, log_p, log_q, total):
    """One member value ``v`` (with ``log_sigmoid(v)``, ``log_sigmoid(-v)``), in ascending
    order, into a group's distinct ones: their count ``n``, the last ``last``, and the
    accumulations of :func:`mean_result`."""
    if n > 0 and v == last:
        return n, last, log_p, log_q, total
    return n + 1, v, logaddexp(log_p, sig_v), logaddexp(log_q, sig_neg_v), total + v


@njit(inline="always", **_JIT)
def merge_sorted(
    rule, b, i, c, own_lo, own_st, arriving, senders, m, lo_t, st_t, order, sig_t, cap,
    unvisited_literal, receivers_all, log_w, log_1w, log_table,
):  # fmt: skip
    """AVG / WIOG of receiver ``i``'s group in cell ``c`` (its own entry, then the ``m``
    ``senders``' ``lo_t[c]``, ``st_t[c]``), as :func:`merge_group` computes it when no sender
    observed the cell in this step: the members are walked in ascending value through
    ``order[c]``, the cell's senders sorted once for all receivers (stable: equal values in
    ascending sender, after the receiver's own), ``O(H)`` a group instead of the insertion's
    ``O(m^2)``; ``sig_t[c, j]`` holds ``log_sigmoid`` of ``lo_t[c, j]`` and of its negation
    (the same function of the same value: computed once a cell, not once a group)."""
    tmax = own_st
    tmin = own_st
    newest = own_lo
    any_informed = own_st > 0
    for e in range(m):
        j = senders[e]
        st_j = st_t[c, j]
        if st_j > tmax:
            tmax = st_j
            newest = lo_t[c, j]
        if st_j < tmin:
            tmin = st_j
        if st_j > 0:
            any_informed = True
    own_pending = unvisited_literal or own_st > 0 or not any_informed  # own is a member
    n, last, log_p, log_q, total = 0, 0.0, -np.inf, -np.inf, 0.0
    for r in range(order.shape[1]):
        j = order[c, r]
        if not arriving[b, i, j]:
            continue
        if not (unvisited_literal or st_t[c, j] > 0 or not any_informed):
            continue
        v = lo_t[c, j]
        if own_pending and own_lo <= v:
            own_pending = False
            n, last, log_p, log_q, total = add_member(
                own_lo, log_sigmoid(own_lo), log_sigmoid(-own_lo), n, last, log_p, log_q, total
            )
        n, last, log_p, log_q, total = add_member(
            v, sig_t[c, j, 0], sig_t[c, j, 1], n, last, log_p, log_q, total
        )
    if own_pending:
        n, last, log_p, log_q, total = add_member(
            own_lo, log_sigmoid(own_lo), log_sigmoid(-own_lo), n, last, log_p, log_q, total
        )
    return mean_result(
        rule, n, log_p, log_q, total, own_lo, own_st, tmax, tmin, False, newest, cap,
        unvisited_literal, receivers_all, log_w, log_1w, log_table,
    )  # fmt: skip


@njit(**_JIT)
def merge_arriving(
    arriving, logodds, stamps, lo_d, st_d, pos, obs_llr, t, rule, cap, unvisited_literal,
    receivers_all, log_w, log_1w, log_table,
):  # fmt: skip
    """The merge of the delayed links' arriving maps, in place: bit for bit
    :meth:`Communication._merge_arriving
    <uavsurv_envs.search.communication.Communication._merge_arriving>` (the reference).

    Receiver ``i`` of episode ``b`` merges cell ``c`` where the stamp ``st_d[b, j, c]`` sent by
    some ``j`` with ``arriving[b, i, j]`` differs from its own; its group is its own entry
    (``logodds``, ``stamps``, its reading of this step), then what arrived (``lo_d``,
    ``st_d``), in ascending sender. A group reads only its receiver's own cell of the current
    maps, so writing each result at once is exact. The arriving maps are transposed per
    episode (a cell's senders contiguous); the work is ``O(links C)`` stamp compares and
    ``O(H)`` per merged cell (BU: ``O(m)``, m senders).
    """
    n_envs, h, n_cells = logodds.shape
    n_uavs = pos.shape[1]
    senders = np.empty(h, dtype=np.int64)
    lo_t = np.empty((n_cells, h))
    st_t = np.empty((n_cells, h), dtype=np.int64)
    order = np.empty((n_cells, h), dtype=np.int64)
    sig_t = np.empty((n_cells, h, 2))
    ordered = np.zeros(n_cells, dtype=np.bool_)
    buf_lo = np.empty(h + 1)
    buf_st = np.empty(h + 1, dtype=np.int64)
    buf_fr = np.zeros(h + 1)
    buf_val = np.empty(h + 1)
    for b in range(n_envs):
        now = t[b]
        transposed = False
        ordered[:] = False
        for i in range(h):
            m = 0
            for j in range(h):
                if arriving[b, i, j]:
                    senders[m] = j
                    m += 1
            if m == 0:
                continue
            if not transposed:
                for j in range(h):
                    for c in range(n_cells):
                        lo_t[c, j] = lo_d[b, j, c]
                        st_t[c, j] = st_d[b, j, c]
                transposed = True
            for c in range(n_cells):
                own_st = stamps[b, i, c]
                trigger = False
                late = False  # a sender's stamp of this step (never: sent stamps <= now - d)
                for e in range(m):
                    st_j = st_t[c, senders[e]]
                    if st_j != own_st:
                        trigger = True
                    if st_j >= now:
                        late = True
                if not trigger:
                    continue
                own_lo = logodds[b, i, c]
                if rule != RULE_BU and not late:
                    if not ordered[c]:
                        order[c] = np.argsort(lo_t[c], kind="mergesort")
                        for j in range(h):
                            sig_t[c, j, 0] = log_sigmoid(lo_t[c, j])
                            sig_t[c, j, 1] = log_sigmoid(-lo_t[c, j])
                        ordered[c] = True
                    v, s = merge_sorted(
                        rule, b, i, c, own_lo, own_st, arriving, senders, m, lo_t, st_t, order,
                        sig_t, cap, unvisited_literal, receivers_all, log_w, log_1w, log_table,
                    )  # fmt: skip
                else:
                    buf_lo[0] = own_lo
                    buf_st[0] = own_st
                    buf_fr[0] = obs_llr[b, i] if i < n_uavs and pos[b, i] == c else 0.0
                    for e in range(m):
                        j = senders[e]
                        buf_lo[e + 1] = lo_t[c, j]
                        buf_st[e + 1] = st_t[c, j]
                        buf_fr[e + 1] = 0.0
                    v, s = merge_group(
                        rule, m + 1, own_lo, own_st, now, cap, unvisited_literal,
                        receivers_all, log_w, log_1w, log_table, buf_lo, buf_st, buf_fr, buf_val,
                    )  # fmt: skip
                logodds[b, i, c] = v
                stamps[b, i, c] = s
