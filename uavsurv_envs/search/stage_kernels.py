"""The compiled twins of steps 1-5 but the merge rules, one episode ``b`` at a time, composed by
:func:`uavsurv_envs.search.kernels.step`, and of the observation.

Pairs, function by function (numpy reference <- compiled twin):

* :func:`~uavsurv_envs.search.stages.move`, :func:`~uavsurv_envs.search.stages.sense`,
  :func:`~uavsurv_envs.search.stages.own_update` (steps 1-3: move, Eq. 3.4, Eq. 4.1, stamp,
  sensor log) <- :func:`move_sense_update`;
* ``Communication.links`` and ``Communication.adjacency`` (section 3.2.6:
  :func:`~uavsurv_envs.search.comms.in_range`, ``drop_links``, ``connected_closure``) <-
  :func:`link_graph`;
* :func:`~uavsurv_envs.search.sensor_log.newest_prefixes` and
  :func:`~uavsurv_envs.search.sensor_log.learn` (section 4.3.4) <- :func:`learn_prefixes`;
* ``Communication.sdm_logodds`` on the cells learnt (SDM) <- :func:`sdm_cells`;
* the receivers of ``Communication._merge_triggered`` <- :func:`neighbour_lists`,
  :func:`triggered_cells` (with :func:`trigger`), the merge of each
  (:func:`~uavsurv_envs.search.merge_kernels.merge_cell`) and :func:`write_merged`;
* :func:`~uavsurv_envs.search.reward.declare` (step 5: Eq. 3.8, 3.9, the reward) <-
  :func:`declare`;
* :func:`~uavsurv_envs.search.views.observations` (all channels but the belief's ``tanh``) <-
  :func:`observations`; the belief's incremental ``tanh`` reads :func:`gather_dirty`.

The helpers of the step are inlined into it (``inline="always"``); each can also be called on
its own (the unit tests of ``tests/envs/search/test_stage_kernels.py`` do).
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs.search.merge_kernels import clip

_JIT = dict(nogil=True, fastmath=False)


@njit(inline="always", **_JIT)
def mark_dirty(dirty, dirty_n, b, i, c, n_cells):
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
def trigger(stamps, b, i, j, c, now, mark, trig_h, trig_c, n_trig):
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


@njit(inline="always", **_JIT)
def move_sense_update(
    b, now, actions, u, targets, pos, logodds, stamps, log_cell, log_det, detection, obs_llr,
    move_table, p, q, l_pos, l_neg, cap, merges_values, dirty, dirty_n,
):  # fmt: skip
    """Steps 1-3 of episode ``b`` at step ``now``, in place: each UAV moves by its action, reads
    its cell (a detection where ``u < p`` over a target, ``u < q`` over an empty cell, Eq. 3.4),
    adds the reading's log-likelihood ratio to its map (Eq. 4.1, saturated at ``cap``; not under
    SDM, ``merges_values=False``), stamps the cell and records the reading in its sensor log."""
    n_uavs = pos.shape[1]
    n_cells = logodds.shape[2]
    for i in range(n_uavs):
        cell = move_table[pos[b, i], actions[b, i]]
        pos[b, i] = cell
        thr = p[i] if targets[b, cell] else q[i]
        det = u[b, i] < thr
        detection[b, i] = 1 if det else 0
        llr = l_pos[i] if det else l_neg[i]
        obs_llr[b, i] = llr
        if merges_values:
            logodds[b, i, cell] = clip(logodds[b, i, cell] + llr, cap)
            mark_dirty(dirty, dirty_n, b, i, cell, n_cells)
        stamps[b, i, cell] = now
        log_cell[b, i, now - 1] = cell
        log_det[b, i, now - 1] = det


@njit(inline="always", **_JIT)
def link_graph(
    b, pos, links, adjacency, drops, hpos, topology, gs_cell, cols, comm_range, packet_loss,
    same_cell_at_zero, relay_connected, enabled,
):  # fmt: skip
    """The links of episode ``b`` (section 3.2.6), in place: holders in range (squared grid
    distance ``<= r^2``; at ``r = 0`` only with ``same_cell_at_zero``) that the ``topology``
    allows, each pair dropped where ``drops[b, i, j] < packet_loss`` (``i < j``); then the
    neighbour sets (diagonal True; their transitive closure with ``relay_connected``).
    ``hpos`` ``(H,)`` is work space."""
    n_uavs = pos.shape[1]
    h = links.shape[1]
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


@njit(inline="always", **_JIT)
def learn_prefixes(
    b, now, known, new_known, log_cell, log_det, origin_class, cnt_pos, cnt_neg, stamps,
    adjacency, enabled, merges_values, mark, trig_h, trig_c,
):  # fmt: skip
    """The sensor-log prefixes of episode ``b`` (section 4.3.4), in place: each holder takes,
    per origin, the newest prefix among its neighbours (a UAV's own log is known up to ``now``)
    and counts the readings of the windows it learns per sensor class and cell; under SDM
    (``merges_values=False``) it raises the cells' stamps and lists each learnt (holder, cell)
    once in ``trig_h``, ``trig_c`` (``mark`` set). ``new_known`` ``(H, A)`` is work space.
    Returns how many (holder, cell) pairs were listed."""
    h, n_uavs = new_known.shape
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
    return n_changed


@njit(inline="always", **_JIT)
def sdm_cells(
    b, n_changed, trig_h, trig_c, mark, cnt_pos, cnt_neg, class_l_pos, class_l_neg, logodds,
    cap, n_uavs, dirty, dirty_n,
):  # fmt: skip
    """SDM's maps of episode ``b`` in the (holder, cell) pairs listed by
    :func:`learn_prefixes`: ``sum_k n_pos[k] l_pos[k] + n_neg[k] l_neg[k]`` over the sensor
    classes in ascending order (repeated Eq. 4.1), saturated at ``cap``; ``mark`` is cleared."""
    n_cls = cnt_pos.shape[2]
    n_cells = logodds.shape[2]
    for g in range(n_changed):
        i = trig_h[g]
        cell = trig_c[g]
        mark[i, cell] = 0
        v = 0.0
        for k in range(n_cls):
            v += cnt_pos[b, i, k, cell] * class_l_pos[k]
            v += cnt_neg[b, i, k, cell] * class_l_neg[k]
        logodds[b, i, cell] = clip(v, cap)
        if i < n_uavs:
            mark_dirty(dirty, dirty_n, b, i, cell, n_cells)


@njit(inline="always", **_JIT)
def neighbour_lists(b, adjacency, nbr, deg):
    """Each holder's neighbours in episode ``b``, ascending (itself included):
    ``nbr[i, :deg[i]]``."""
    h = adjacency.shape[1]
    for i in range(h):
        m = 0
        for j in range(h):
            if adjacency[b, i, j]:
                nbr[i, m] = j
                m += 1
        deg[i] = m


@njit(inline="always", **_JIT)
def triggered_cells(
    b, now, stamps, adjacency, pos, w_cells, w_n, w_valid, prev_adj, mark, trig_h, trig_c,
):  # fmt: skip
    """The (holder, cell) pairs of episode ``b`` that trigger a merge (the receivers of
    ``Communication._merge_triggered``): for each linked pair, the cells whose stamps differ
    or that both observed ``now`` (:func:`trigger`). A pair linked in the last compiled step
    too (``prev_adj``, ``w_valid``) is compared only on the cells either wrote since
    (``w_cells``, and each UAV's own cell); other pairs on their whole rows. Returns how many
    pairs were listed."""
    n_uavs = pos.shape[1]
    h = stamps.shape[1]
    n_cells = stamps.shape[2]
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
                            n_trig = trigger(stamps, b, i, j, c, now, mark, trig_h, trig_c,
                                             n_trig)  # fmt: skip
            else:
                for c in range(n_cells):  # the whole rows (a tight loop)
                    si = stamps[b, i, c]
                    sj = stamps[b, j, c]
                    if si != sj or (si == now and sj == now):
                        n_trig = trigger(stamps, b, i, j, c, now, mark, trig_h, trig_c,
                                         n_trig)  # fmt: skip
    return n_trig


@njit(inline="always", **_JIT)
def write_merged(
    b, n_trig, trig_h, trig_c, res_lo, res_st, mark, logodds, stamps, pos, adjacency, w_cells,
    w_n, w_valid, prev_adj, dirty, dirty_n,
):  # fmt: skip
    """Write the merged ``(res_lo, res_st)`` of the listed pairs into episode ``b``'s maps and
    remember what this step wrote (each UAV's own cell, then its merged cells) and its
    neighbour sets, for :func:`triggered_cells` in the next step; ``mark`` is cleared."""
    n_uavs = pos.shape[1]
    h = logodds.shape[1]
    n_cells = logodds.shape[2]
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
            mark_dirty(dirty, dirty_n, b, i, c, n_cells)
        stamps[b, i, c] = res_st[g]
        w_cells[b, i, w_n[b, i]] = c
        w_n[b, i] += 1
    for i in range(h):
        for j in range(h):
            prev_adj[b, i, j] = adjacency[b, i, j]
    w_valid[b] = True


@njit(inline="always", **_JIT)
def declare(
    b, now, logodds, theta, team_declared, targets, new_cell, n_active, n_targets,
    termination_team, max_cycles, reward_correct, penalty_false, penalty_time,
):  # fmt: skip
    """Step 5 of episode ``b``: cells with log-odds ``>= theta`` are declared (Eq. 3.9) by each
    active holder; the newly declared ones join ``team_declared``; the search ends when a
    holder (or with ``termination_team`` the team) has declared ``n_targets`` cells (Eq. 3.8).
    ``new_cell`` ``(C,)`` is all False work space (left so). Returns ``(reward, terminated,
    truncated)``: ``reward_correct`` per new target cell, ``- penalty_false`` per new empty
    one, ``- penalty_time``."""
    n_cells = logodds.shape[2]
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
    reward = reward_correct * n_true - penalty_false * n_false - penalty_time
    return reward, finished, (not finished) and now >= max_cycles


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
