"""The compiled step of the :class:`~uavsurv_envs.search.core.SearchCore` (``kernel="numba"``).

One :func:`step` call runs steps 1-5 of a search step (thesis Fig. 4.1) for every episode of the
batch in a single compiled pass: the move, the reading (Eq. 3.4), the own update (Eq. 4.1 in
log-odds) and stamp, the sensor log, the links of section 3.2.6 (range, topology, packet loss,
``relay="connected"``), the prefixes of the sensor logs (section 4.3.4), the merge of section
4.3 on the (holder, cell) pairs that trigger (BU Eq. 4.3, AVG Eq. 4.4, WIOG Eq. 4.5-4.9, SDM) and
the declarations (Eq. 3.8, 3.9). :func:`observations` fills the RL observation except its belief
channel.

:func:`step` is a composition of per-stage helpers, each the compiled twin of a numpy stage
and standing beside it by name: :mod:`~uavsurv_envs.search.stage_kernels` (the twins of
:mod:`~uavsurv_envs.search.stages`, the links of :mod:`~uavsurv_envs.search.communication`,
:mod:`~uavsurv_envs.search.sensor_log`, :mod:`~uavsurv_envs.search.reward` and
:mod:`~uavsurv_envs.search.views`) and :mod:`~uavsurv_envs.search.merge_kernels` (the twins of
:mod:`~uavsurv_envs.search.merging`'s rules), each helper's docstring naming its twin.

The numpy implementation (:mod:`~uavsurv_envs.search.core`,
:mod:`~uavsurv_envs.search.communication`, :mod:`~uavsurv_envs.search.merging`) is the
reference; the compiled step reproduces it bit for bit
(``tests/envs/search/test_compiled.py``):

* random numbers are the reference's generator calls, in its order (one ``rng.random(A)`` per
  episode and step, then one ``rng.random((H, H))`` with packet loss): for numpy's PCG64 (every
  generator the envs make) drawn in compiled code through the bit generator's ``next_double``
  (:func:`draw_uniforms`, through :mod:`uavsurv_envs._core.pcg64`: the values
  ``Generator.random`` returns), otherwise by ``rng.random`` in Python, and passed in;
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
memory, with one warning (:mod:`uavsurv_envs._core.jit`). numba (0.68) checks a cached
function against its own file only, and :func:`step` inlines helpers of ``stage_kernels.py``
and ``merge_kernels.py``: :mod:`uavsurv_envs._core.jit` therefore stamps every cache with the
package's compiled modules too, so an edit of a helper compiles :func:`step` again.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs._core.pcg64 import NEXT_DOUBLE, call_double
from uavsurv_envs.search.merge_kernels import (
    RULE_AVG,
    RULE_BU,
    RULE_NONE,
    RULE_SDM,
    RULE_WIOG,
    arriving_prefixes,
    merge_arriving,
    merge_cell,
)
from uavsurv_envs.search.merging import MERGE_CODES
from uavsurv_envs.search.stage_kernels import (
    declare,
    gather_dirty,
    learn_prefixes,
    link_graph,
    move_sense_update,
    neighbour_lists,
    observations,
    sdm_cells,
    triggered_cells,
    write_merged,
)

__all__ = [
    "RULE_AVG", "RULE_BU", "RULE_CODES", "RULE_NONE", "RULE_SDM", "RULE_WIOG",
    "arriving_prefixes", "draw_uniforms", "gather_dirty", "merge_arriving", "observations",
    "step",
]  # fmt: skip

RULE_CODES = MERGE_CODES
"""The integer code of each ``merge`` value in the compiled step (the registry's,
``merging.MERGE_CODES``); the kernels compare with ``RULE_NONE`` ... ``RULE_SDM``."""

_JIT = dict(nogil=True, fastmath=False)


def draw_uniforms(states: np.ndarray, u: np.ndarray, drops: np.ndarray | None) -> None:
    """Fill ``u`` ``(N, A)`` and then ``drops`` ``(N, H, H)`` (if given) from the PCG64
    generators whose state addresses are ``states`` ``(N,)``: exactly the values (and the
    generator states after) of ``u[b] = rng_b.random(A)`` for every ``b``, then ``drops[b] =
    rng_b.random((H, H))`` for every ``b`` (the reference's calls, in its order)."""
    _draw(NEXT_DOUBLE, states, u, np.empty((0, 0, 0)) if drops is None else drops)


@njit(**_JIT)
def _draw(next_double, states, u, drops):
    for b in range(u.shape[0]):
        for i in range(u.shape[1]):
            u[b, i] = call_double(next_double, states[b])
    for b in range(drops.shape[0]):
        for i in range(drops.shape[1]):
            for j in range(drops.shape[2]):
                drops[b, i, j] = call_double(next_double, states[b])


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
    step changes (``stage_kernels.mark_dirty``; the caller empties the lists when it has read
    them).
    """
    comm_range, packet_loss, log_w, log_1w = fpar[0], fpar[1], fpar[2], fpar[3]
    cap, theta = fpar[4], fpar[5]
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
        move_sense_update(
            b, now, actions, u, targets, pos, logodds, stamps, log_cell, log_det, detection,
            obs_llr, move_table, p, q, l_pos, l_neg, cap, merges_values, dirty, dirty_n,
        )  # fmt: skip
        # 4. links (section 3.2.6) and neighbour sets
        link_graph(
            b, pos, links, adjacency, drops, hpos, topology, gs_cell, cols, comm_range,
            packet_loss, same_cell_at_zero, relay_connected, enabled,
        )  # fmt: skip
        # sensor-log prefixes (sensor_log.newest_prefixes) and the windows learnt
        n_changed = learn_prefixes(
            b, now, known, new_known, log_cell, log_det, origin_class, cnt_pos, cnt_neg, stamps,
            adjacency, enabled, merges_values, mark, trig_h, trig_c,
        )  # fmt: skip
        # 4b. merge (section 4.3)
        if not merges_values:  # SDM: occupancy from the counts of the cells learnt
            sdm_cells(
                b, n_changed, trig_h, trig_c, mark, cnt_pos, cnt_neg, class_l_pos, class_l_neg,
                logodds, cap, n_uavs, dirty, dirty_n,
            )  # fmt: skip
        elif enabled:
            neighbour_lists(b, adjacency, nbr, deg)
            n_trig = triggered_cells(
                b, now, stamps, adjacency, pos, w_cells, w_n, w_valid, prev_adj, mark, trig_h,
                trig_c,
            )  # fmt: skip
            # the step as the merge sees it (-1: no stamp equals it, nothing is simultaneous);
            # the triggers above may list more receivers, which then keep their values
            now_merge = now if fuse_simultaneous else -1
            for g in range(n_trig):
                v, s = merge_cell(
                    rule, b, trig_h[g], trig_c[g], logodds, stamps, nbr, deg, pos, obs_llr,
                    now_merge, n_uavs, cap, unvisited_literal, receivers_all, log_w, log_1w,
                    log_table, buf_lo, buf_st, buf_fr, buf_val,
                )  # fmt: skip
                res_lo[g] = v
                res_st[g] = s
            write_merged(
                b, n_trig, trig_h, trig_c, res_lo, res_st, mark, logodds, stamps, pos, adjacency,
                w_cells, w_n, w_valid, prev_adj, dirty, dirty_n,
            )  # fmt: skip
        # 5. declarations (Eq. 3.9), the end of the search (Eq. 3.8)
        rewards[b], terminated[b], truncated[b] = declare(
            b, now, logodds, theta, team_declared, targets, new_cell, n_active, n_targets,
            termination_team, max_cycles, reward_correct, penalty_false, penalty_time,
        )  # fmt: skip
