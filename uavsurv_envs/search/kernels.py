"""The compiled step of the :class:`~uavsurv_envs.search.core.SearchCore` (``kernel="numba"``).

One :func:`step` call runs steps 1-5 of a search step (thesis Fig. 4.1) for every episode of the
batch in a single compiled pass: the move, the reading (Eq. 3.4), the own update (Eq. 4.1 in
log-odds) and stamp, the sensor log, the links of section 3.2.6 (range, topology, packet loss,
``relay="connected"``), the prefixes of the sensor logs (section 4.3.4), the merge of section
4.3 on the (holder, cell) pairs that trigger (BU Eq. 4.3, AVG Eq. 4.4, WIOG Eq. 4.5-4.9, SDM) and
the declarations (Eq. 3.8, 3.9). :func:`observations` fills the RL observation except its belief
channel.

The numpy implementation (:mod:`~uavsurv_envs.search.core`,
:mod:`~uavsurv_envs.search.communication`, :mod:`~uavsurv_envs.search.merging`) is the
reference; this module reproduces it bit for bit (``tests/envs/search/test_compiled.py``):

* random numbers are the reference's generator calls, in its order (one ``rng.random(A)`` per
  episode and step, then one ``rng.random((H, H))`` with packet loss): for numpy's PCG64 (every
  generator the envs make) drawn in compiled code through the bit generator's ``next_double``
  (:func:`draw_uniforms`, the values ``Generator.random`` returns), otherwise by ``rng.random``
  in Python, and passed in;
* sums run in the reference's order (ascending holder index, ascending member value), no
  fastmath; ``logaddexp`` is numpy's formula (``max + log1p(exp(-|x - y|))``, libm's ``exp`` and
  ``log1p`` as numpy's scalar loop calls them); the logarithms of numpy's SIMD loops
  (``log(n)`` of the averages, ``log(w)``) come from tables computed with numpy; the belief
  channel's ``tanh`` stays in numpy.

Not compiled (the core falls back to the numpy reference for the whole step, exactly): UAV loss
(``uav_failure_prob``, scheduled failures), ``flight_time``, ``occluded_cells``, ``comm_delay``,
and the dense merge (``column_merge=False``, a test switch). Regions and no-fly cells are
compiled (they only change the move table). With ``comm_delay`` the reference step calls two
kernels of its own for the delayed links (:func:`arriving_prefixes`, :func:`merge_arriving`;
bit for bit the numpy code they replace), whose numpy form scales with ``links x C``
elements of fancy indexing and grouping per step.

The compiled code is cached on disk (``cache=True``, in ``__pycache__`` beside this file, in
``NUMBA_CACHE_DIR`` or the user's cache directory); where none is writable it is compiled in
memory, with one warning (:mod:`uavsurv_envs._core.jit`).
"""

from __future__ import annotations

import ctypes

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs.search.merging import MERGE_CODES

LOGE2 = float(np.log(2.0))

_PCG64_NEXT_DOUBLE = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_uint64)(
    ctypes.cast(np.random.PCG64(0).ctypes.next_double, ctypes.c_void_p).value
)
"""numpy's PCG64 ``next_double`` (what ``Generator.random`` calls once per value), callable
from compiled code with a bit generator's ``ctypes.state_address``."""

RULE_CODES = MERGE_CODES
"""The integer code of each ``merge`` value in the compiled step (the registry's,
``merging.MERGE_CODES``); the kernels compare with the constants below."""
RULE_NONE, RULE_BU, RULE_AVG, RULE_WIOG, RULE_SDM = (
    MERGE_CODES[name] for name in ("none", "bu", "avg", "wiog", "sdm")
)

_JIT = dict(nogil=True, fastmath=False)


def draw_uniforms(states: np.ndarray, u: np.ndarray, drops: np.ndarray | None) -> None:
    """Fill ``u`` ``(N, A)`` and then ``drops`` ``(N, H, H)`` (if given) from the PCG64
    generators whose state addresses are ``states`` ``(N,)``: exactly the values (and the
    generator states after) of ``u[b] = rng_b.random(A)`` for every ``b``, then ``drops[b] =
    rng_b.random((H, H))`` for every ``b`` (the reference's calls, in its order)."""
    _draw(_PCG64_NEXT_DOUBLE, states, u, np.empty((0, 0, 0)) if drops is None else drops)


@njit(**_JIT)
def _draw(next_double, states, u, drops):
    for b in range(u.shape[0]):
        for i in range(u.shape[1]):
            u[b, i] = next_double(states[b])
    for b in range(drops.shape[0]):
        for i in range(drops.shape[1]):
            for j in range(drops.shape[2]):
                drops[b, i, j] = next_double(states[b])


@njit(**_JIT)
def _logaddexp(x, y):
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
def _log_sigmoid(x):
    return -_logaddexp(0.0, -x)


@njit(**_JIT)
def _clip(x, cap):
    if x < -cap:
        return -cap
    if x > cap:
        return cap
    return x


@njit(inline="always", **_JIT)
def _merge_cell(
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
    return _merge_group(
        rule, m, lo[b, i, c], st[b, i, c], now, cap, unvisited_literal, receivers_all, log_w,
        log_1w, log_table, buf_lo, buf_st, buf_fr, buf_val,
    )  # fmt: skip


@njit(inline="always", **_JIT)
def _merge_group(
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
        newest = _clip(buf_lo[first] + others, cap)
    else:
        newest = buf_lo[newest_e]
    if rule == RULE_BU:
        if own_st < tmax or sim:
            return newest, tmax
        return own_lo, tmax
    # AVG / WIOG: the distinct member values, ascending (merging._group_members)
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
        log_p = _logaddexp(log_p, _log_sigmoid(v))
        log_q = _logaddexp(log_q, _log_sigmoid(-v))
        total += v
    return _mean_result(
        rule, n, log_p, log_q, total, own_lo, own_st, tmax, tmin, sim, newest, cap,
        unvisited_literal, receivers_all, log_w, log_1w, log_table,
    )  # fmt: skip


@njit(inline="always", **_JIT)
def _mean_result(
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
        iog = _clip(total, cap)
        merged = _logaddexp(log_w + log_p, log_1w + _log_sigmoid(iog)) - _logaddexp(
            log_w + log_q, log_1w + _log_sigmoid(-iog)
        )
    merged = _clip(merged, cap)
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
def _mark_dirty(dirty, dirty_n, b, i, c, n_cells):
    """Note that UAV ``i``'s log-odds of cell ``c`` changed in episode ``b`` (the belief's
    ``tanh`` is recomputed there, :func:`uavsurv_envs.search.views._belief_tanh`); a full list
    marks the whole episode (``dirty_n[b] > capacity``)."""
    k = dirty_n[b]
    if k < dirty.shape[1]:
        dirty[b, k] = i * n_cells + c
        dirty_n[b] = k + 1
    else:
        dirty_n[b] = dirty.shape[1] + 1


@njit(inline="always", **_JIT)
def _trigger(stamps, b, i, j, c, now, mark, trig_h, trig_c, n_trig):
    """Cell ``c`` triggers for the linked pair ``(i, j)`` (different stamps, or both observed
    it now): list ``(i, c)`` and ``(j, c)`` once each; the new list length."""
    si = stamps[b, i, c]
    sj = stamps[b, j, c]
    if si != sj or (si == now and sj == now):
        if mark[i, c] == 0:
            mark[i, c] = 1
            trig_h[n_trig] = i
            trig_c[n_trig] = c
            n_trig += 1
        if mark[j, c] == 0:
            mark[j, c] = 1
            trig_h[n_trig] = j
            trig_c[n_trig] = c
            n_trig += 1
    return n_trig


@njit(**_JIT)
def step(
    actions, u, drops, targets, pos, logodds, stamps, log_cell, log_det, known, cnt_pos,
    cnt_neg, links, adjacency, detection, obs_llr, t, team_declared, rewards, terminated,
    truncated, move_table, p, q, l_pos, l_neg, origin_class, class_l_pos, class_l_neg,
    topology, log_table, fpar, ipar, w_cells, w_n, w_valid, prev_adj, dirty, dirty_n,
):  # fmt: skip
    """Steps 1-5 of every episode, in place (module docstring); ``t`` is already this step.

    ``fpar``: comm_range, packet_loss, log(w), log(1 - w), the log-odds cap, the declaration
    threshold in log-odds, reward_correct, penalty_false, penalty_time. ``ipar``: the
    ground-station cell (-1: none), W, zero_range == "same_cell", relay == "connected", the
    rule code, avg_unvisited == "literal", merge_receivers == "all", the active holders,
    n_targets, termination == "team", max_cycles, merge_simultaneous == "fuse" (otherwise the
    merge sees no stamp equal to the step: ``merging.MergeRule._groups``).

    ``w_cells[b, h, :w_n[b, h]]`` the cells holder ``h`` wrote in the last step (its own
    reading and its merged cells), ``prev_adj`` that step's neighbour sets, ``w_valid[b]``
    whether they describe episode ``b``'s last step (False after a reset or a reference step):
    a pair linked in both steps is compared on those cells only.

    ``dirty[b, :dirty_n[b]]`` collects the flat ``(UAV, cell)`` indices whose log-odds this
    step changes (:func:`_mark_dirty`; the caller empties the lists when it has read them).
    """
    comm_range, packet_loss, log_w, log_1w, cap, theta = (
        fpar[0],
        fpar[1],
        fpar[2],
        fpar[3],
        fpar[4],
        fpar[5],
    )
    reward_correct, penalty_false, penalty_time = fpar[6], fpar[7], fpar[8]
    gs_cell, cols = ipar[0], ipar[1]
    same_cell_at_zero, relay_connected = ipar[2] != 0, ipar[3] != 0
    rule, unvisited_literal, receivers_all = ipar[4], ipar[5] != 0, ipar[6] != 0
    n_active, n_targets, termination_team, max_cycles = ipar[7], ipar[8], ipar[9] != 0, ipar[10]
    fuse_simultaneous = ipar[11] != 0
    n_envs, n_uavs = pos.shape
    h = logodds.shape[1]
    n_cells = logodds.shape[2]
    enabled = rule != RULE_NONE
    merges_values = rule != RULE_SDM
    hpos = np.empty(h, dtype=np.int64)
    new_known = np.empty((h, n_uavs), dtype=np.int64)
    mark = np.zeros((h, n_cells), dtype=np.uint8)
    trig_h = np.empty(h * n_cells, dtype=np.int64)
    trig_c = np.empty(h * n_cells, dtype=np.int64)
    res_lo = np.empty(h * n_cells)
    res_st = np.empty(h * n_cells, dtype=np.int64)
    buf_lo = np.empty(h)
    buf_st = np.empty(h, dtype=np.int64)
    buf_fr = np.empty(h)
    buf_val = np.empty(h)
    nbr = np.empty((h, h), dtype=np.int64)
    deg = np.empty(h, dtype=np.int64)
    new_cell = np.zeros(n_cells, dtype=np.bool_)
    for b in range(n_envs):
        now = t[b]
        # 1-3. move, read (Eq. 3.4), own update (Eq. 4.1) and stamp, sensor log
        for i in range(n_uavs):
            cell = move_table[pos[b, i], actions[b, i]]
            pos[b, i] = cell
            thr = p[i] if targets[b, cell] else q[i]
            det = u[b, i] < thr
            detection[b, i] = 1 if det else 0
            llr = l_pos[i] if det else l_neg[i]
            obs_llr[b, i] = llr
            if merges_values:
                logodds[b, i, cell] = _clip(logodds[b, i, cell] + llr, cap)
                _mark_dirty(dirty, dirty_n, b, i, cell, n_cells)
            stamps[b, i, cell] = now
            log_cell[b, i, now - 1] = cell
            log_det[b, i, now - 1] = det
        # 4. links (section 3.2.6) and neighbour sets
        for j in range(h):
            hpos[j] = pos[b, j] if j < n_uavs else gs_cell
        for i in range(h):
            for j in range(h):
                linked = False
                if enabled and i != j and topology[i, j]:
                    if comm_range == np.inf:
                        linked = True
                    elif comm_range == 0 and not same_cell_at_zero:
                        linked = False
                    else:
                        dr = hpos[i] // cols - hpos[j] // cols
                        dc = hpos[i] % cols - hpos[j] % cols
                        linked = dr * dr + dc * dc <= comm_range * comm_range
                links[b, i, j] = linked
        if enabled and packet_loss > 0.0:
            for i in range(h):
                for j in range(i + 1, h):
                    if drops[b, i, j] < packet_loss:
                        links[b, i, j] = False
                        links[b, j, i] = False
        for i in range(h):
            for j in range(h):
                adjacency[b, i, j] = links[b, i, j] or i == j
        if relay_connected:
            for k in range(h):
                for i in range(h):
                    if adjacency[b, i, k]:
                        for j in range(h):
                            if adjacency[b, k, j]:
                                adjacency[b, i, j] = True
        # sensor-log prefixes (sensor_log.newest_prefixes) and the windows learnt
        for i in range(h):
            for o in range(n_uavs):
                new_known[i, o] = known[b, i, o]
            if i < n_uavs:
                new_known[i, i] = now
        if enabled:
            for i in range(h):
                for j in range(h):
                    if i != j and adjacency[b, i, j]:
                        for o in range(n_uavs):
                            v = now if (j == o) else known[b, j, o]
                            if v > new_known[i, o]:
                                new_known[i, o] = v
        n_changed = 0
        for i in range(h):
            for o in range(n_uavs):
                old = known[b, i, o]
                new = new_known[i, o]
                if new > old:
                    k = origin_class[o]
                    for tidx in range(old, new):
                        cell = log_cell[b, o, tidx]
                        if log_det[b, o, tidx]:
                            cnt_pos[b, i, k, cell] += 1
                        else:
                            cnt_neg[b, i, k, cell] += 1
                        if not merges_values:
                            if tidx + 1 > stamps[b, i, cell]:
                                stamps[b, i, cell] = tidx + 1
                            if mark[i, cell] == 0:
                                mark[i, cell] = 1
                                trig_h[n_changed] = i
                                trig_c[n_changed] = cell
                                n_changed += 1
                known[b, i, o] = new
        # 4b. merge (section 4.3)
        if not merges_values:  # SDM: occupancy from the counts of the cells learnt
            n_cls = cnt_pos.shape[2]
            for g in range(n_changed):
                i = trig_h[g]
                cell = trig_c[g]
                mark[i, cell] = 0
                v = 0.0
                for k in range(n_cls):
                    v += cnt_pos[b, i, k, cell] * class_l_pos[k]
                    v += cnt_neg[b, i, k, cell] * class_l_neg[k]
                logodds[b, i, cell] = _clip(v, cap)
                if i < n_uavs:
                    _mark_dirty(dirty, dirty_n, b, i, cell, n_cells)
        elif enabled:
            for i in range(h):  # neighbour lists, ascending
                m = 0
                for j in range(h):
                    if adjacency[b, i, j]:
                        nbr[i, m] = j
                        m += 1
                deg[i] = m
            n_trig = 0
            valid = w_valid[b]
            for i in range(h):
                for j in range(i + 1, h):
                    if not (adjacency[b, i, j] or adjacency[b, j, i]):
                        continue
                    few = 8 * (w_n[b, i] + w_n[b, j] + 2) < n_cells  # else a row scan is cheaper
                    if valid and few and (prev_adj[b, i, j] or prev_adj[b, j, i]):
                        # linked in the last step too: only cells either wrote since then can
                        # differ (the last step merged every other difference of the pair)
                        for src in (i, j):
                            for e in range(w_n[b, src] + (1 if src < n_uavs else 0)):
                                c = w_cells[b, src, e] if e < w_n[b, src] else pos[b, src]
                                si = stamps[b, i, c]
                                sj = stamps[b, j, c]
                                if si != sj or (si == now and sj == now):
                                    n_trig = _trigger(stamps, b, i, j, c, now, mark, trig_h,
                                                      trig_c, n_trig)  # fmt: skip
                    else:
                        for c in range(n_cells):  # the whole rows (a tight loop)
                            si = stamps[b, i, c]
                            sj = stamps[b, j, c]
                            if si != sj or (si == now and sj == now):
                                n_trig = _trigger(stamps, b, i, j, c, now, mark, trig_h,
                                                  trig_c, n_trig)  # fmt: skip
            # the step as the merge sees it (-1: no stamp equals it, nothing is simultaneous);
            # the triggers above may list more receivers, which then keep their values
            now_merge = now if fuse_simultaneous else -1
            for g in range(n_trig):
                v, s = _merge_cell(
                    rule, b, trig_h[g], trig_c[g], logodds, stamps, nbr, deg, pos, obs_llr,
                    now_merge, n_uavs, cap, unvisited_literal, receivers_all, log_w, log_1w,
                    log_table, buf_lo, buf_st, buf_fr, buf_val,
                )  # fmt: skip
                res_lo[g] = v
                res_st[g] = s
            for i in range(h):  # the cells written in this step, for the next one
                w_n[b, i] = 0
                if i < n_uavs:
                    w_cells[b, i, 0] = pos[b, i]
                    w_n[b, i] = 1
            for g in range(n_trig):
                i = trig_h[g]
                c = trig_c[g]
                mark[i, c] = 0
                logodds[b, i, c] = res_lo[g]
                if i < n_uavs:
                    _mark_dirty(dirty, dirty_n, b, i, c, n_cells)
                stamps[b, i, c] = res_st[g]
                w_cells[b, i, w_n[b, i]] = c
                w_n[b, i] += 1
            for i in range(h):
                for j in range(h):
                    prev_adj[b, i, j] = adjacency[b, i, j]
            w_valid[b] = True
        # 5. declarations (Eq. 3.9), the end of the search (Eq. 3.8)
        n_true = 0
        n_false = 0
        best = 0
        for i in range(n_active):
            count = 0
            for c in range(n_cells):
                if logodds[b, i, c] >= theta:
                    count += 1
                    if not team_declared[b, c] and not new_cell[c]:
                        new_cell[c] = True
                        if targets[b, c]:
                            n_true += 1
                        else:
                            n_false += 1
            if count > best:
                best = count
        team = 0
        for c in range(n_cells):
            if new_cell[c]:
                team_declared[b, c] = True
                new_cell[c] = False
            if team_declared[b, c]:
                team += 1
        if n_targets == 0:
            finished = False
        elif termination_team:
            finished = team >= n_targets
        else:
            finished = best >= n_targets
        rewards[b] = reward_correct * n_true - penalty_false * n_false - penalty_time
        terminated[b] = finished
        truncated[b] = (not finished) and now >= max_cycles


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
def _add_member(v, sig_v, sig_neg_v, n, last, log_p, log_q, total):
    """One member value ``v`` (with ``_log_sigmoid(v)``, ``_log_sigmoid(-v)``), in ascending
    order, into a group's distinct ones: their count ``n``, the last ``last``, and the
    accumulations of :func:`_mean_result`."""
    if n > 0 and v == last:
        return n, last, log_p, log_q, total
    return n + 1, v, _logaddexp(log_p, sig_v), _logaddexp(log_q, sig_neg_v), total + v


@njit(inline="always", **_JIT)
def _merge_sorted(
    rule, b, i, c, own_lo, own_st, arriving, senders, m, lo_t, st_t, order, sig_t, cap,
    unvisited_literal, receivers_all, log_w, log_1w, log_table,
):  # fmt: skip
    """AVG / WIOG of receiver ``i``'s group in cell ``c`` (its own entry, then the ``m``
    ``senders``' ``lo_t[c]``, ``st_t[c]``), as :func:`_merge_group` computes it when no sender
    observed the cell in this step: the members are walked in ascending value through
    ``order[c]``, the cell's senders sorted once for all receivers (stable: equal values in
    ascending sender, after the receiver's own), ``O(H)`` a group instead of the insertion's
    ``O(m^2)``; ``sig_t[c, j]`` holds ``_log_sigmoid`` of ``lo_t[c, j]`` and of its negation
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
            n, last, log_p, log_q, total = _add_member(
                own_lo, _log_sigmoid(own_lo), _log_sigmoid(-own_lo), n, last, log_p, log_q, total
            )
        n, last, log_p, log_q, total = _add_member(
            v, sig_t[c, j, 0], sig_t[c, j, 1], n, last, log_p, log_q, total
        )
    if own_pending:
        n, last, log_p, log_q, total = _add_member(
            own_lo, _log_sigmoid(own_lo), _log_sigmoid(-own_lo), n, last, log_p, log_q, total
        )
    return _mean_result(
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
                            sig_t[c, j, 0] = _log_sigmoid(lo_t[c, j])
                            sig_t[c, j, 1] = _log_sigmoid(-lo_t[c, j])
                        ordered[c] = True
                    v, s = _merge_sorted(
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
                    v, s = _merge_group(
                        rule, m + 1, own_lo, own_st, now, cap, unvisited_literal,
                        receivers_all, log_w, log_1w, log_table, buf_lo, buf_st, buf_fr, buf_val,
                    )  # fmt: skip
                logodds[b, i, c] = v
                stamps[b, i, c] = s


@njit(**_JIT)
def gather_dirty(logodds, n_uavs, dirty, dirty_n, index, values):
    """The UAVs' log-odds listed as changed by :func:`step` (``dirty``/``dirty_n``; a full list
    means every cell of the episode): their flat indices into ``(N, A, C)`` go to ``index``
    and half their values to ``values`` (the input of the belief's ``tanh``); the lists are
    emptied. Returns how many (a cell may be listed twice)."""
    n_envs = dirty.shape[0]
    n_cells = logodds.shape[2]
    cap = dirty.shape[1]
    k = 0
    for b in range(n_envs):
        m = dirty_n[b]
        if m > cap:
            for i in range(n_uavs):
                for c in range(n_cells):
                    index[k] = (b * n_uavs + i) * n_cells + c
                    values[k] = logodds[b, i, c] * 0.5
                    k += 1
        else:
            for e in range(m):
                flat = dirty[b, e]
                i = flat // n_cells
                c = flat - i * n_cells
                index[k] = (b * n_uavs + i) * n_cells + c
                values[k] = logodds[b, i, c] * 0.5
                k += 1
        dirty_n[b] = 0
    return k


@njit(**_JIT)
def observations(obs, pos, links, t, stamps, gs_cell, inv_max_cycles, tanh, clear):
    """The channels of :func:`uavsurv_envs.search.views.observations` into the zeroed float32
    ``obs`` ``(N, A, K, C)``: the belief ``(float32(tanh) + 1) * 0.5`` from numpy's float64
    ``tanh(l / 2)`` ``(N, A, C)`` (skipped when ``tanh`` has no cells), position, linked
    teammates, staleness ``(t - stamp) / max_cycles`` (1 where never updated), ground-station
    cell; with ``clear``, ``obs`` may hold anything: the position, teammates and ground-station
    channels are zeroed first."""
    n_envs, n_uavs = pos.shape
    n_cells = stamps.shape[2]
    with_belief = tanh.shape[2] == n_cells
    one, half = np.float32(1.0), np.float32(0.5)
    for b in range(n_envs):
        now = t[b]
        for i in range(n_uavs):
            if clear:
                obs[b, i, 1] = 0.0
                obs[b, i, 2] = 0.0
                obs[b, i, 4] = 0.0
            if with_belief:
                for c in range(n_cells):
                    obs[b, i, 0, c] = (np.float32(tanh[b, i, c]) + one) * half
            obs[b, i, 1, pos[b, i]] = 1.0
            for j in range(n_uavs):
                if links[b, i, j]:
                    obs[b, i, 2, pos[b, j]] = 1.0
            for c in range(n_cells):
                s = stamps[b, i, c]
                if s == 0:
                    obs[b, i, 3, c] = 1.0
                else:
                    obs[b, i, 3, c] = np.float32(now - s) * inv_max_cycles
            if gs_cell >= 0:
                obs[b, i, 4, gs_cell] = 1.0
