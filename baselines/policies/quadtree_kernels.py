"""The quad-tree baselines' compiled decisions (numba): the arithmetic of
:class:`~baselines.policies.quadtree.QuadtreeGreedy`'s and
:class:`~baselines.policies.quadtree.QuadtreeGreedyMarginal`'s reference methods (Algorithm 6),
in the same order, one call per decision (:func:`_decide_kernel`).

The random numbers are drawn by the policy with numpy (the same calls in the same order as the
reference) and passed in; the kernels only compute. No fastmath: the results are bit for bit
those of the numpy reference (``tests/baselines/test_fast_quadtree.py``). A propagated
estimate is reflected at the border by the envs' own compiled reflection (Eq. 3.2,
:func:`uavsurv_envs._core.reflection.reflect_scalar`).
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs._core.reflection import reflect_scalar

_NO_DRAWS = np.zeros((0, 4))
_NO_PICKS = np.zeros(0, dtype=np.int64)


@njit
def _draw_counts(
    nodes: np.ndarray,
    last_t: np.ndarray,
    times: np.ndarray,
    node_depth: np.ndarray,
    node_row: np.ndarray,
    node_col: np.ndarray,
    depth: int,
    free: np.ndarray,
) -> tuple[int, int, int]:
    """How many draws :meth:`QuadtreeGreedy.estimate` makes this step: ``(n_known, n_unknown,
    n_free)``, the targets propagated with noise, those never measured, and the leaves outside
    every FOV (all leaves if none), whose flat indices are written into ``free`` in increasing
    order (only when ``n_unknown > 0``)."""
    n_known = 0
    n_unknown = 0
    for j in range(last_t.size):
        if times[j] > last_t[j]:
            continue
        if last_t[j] >= 0:
            n_known += 1
        else:
            n_unknown += 1
    if n_unknown == 0:
        return n_known, 0, 0
    side = 1 << (depth - 1)
    covered = np.zeros((side, side), dtype=np.bool_)
    for k in nodes:
        span = 1 << (depth - node_depth[k])
        r0 = node_row[k] * span
        c0 = node_col[k] * span
        covered[r0 : r0 + span, c0 : c0 + span] = True
    n_free = 0
    for leaf in range(side * side):
        if not covered[leaf // side, leaf % side]:
            free[n_free] = leaf
            n_free += 1
    if n_free == 0:  # the team sees everything: uniform over the region
        for leaf in range(side * side):
            free[leaf] = leaf
        n_free = side * side
    return n_known, n_unknown, n_free


@njit
def _estimate_kernel(
    est: np.ndarray,
    last_z: np.ndarray,
    last_t: np.ndarray,
    z: np.ndarray,
    times: np.ndarray,
    normal: np.ndarray,
    noise_std: float,
    add_noise: bool,
    region: np.ndarray,
    free: np.ndarray,
    pick: np.ndarray,
    uniform: np.ndarray,
    n_leaf_side: int,
) -> np.ndarray:
    """Lines 16-20 of Algorithm 6 as :meth:`QuadtreeGreedy.estimate` (updates ``est``,
    ``last_z``, ``last_t`` in place); returns the ``(B, 2)`` estimated positions."""
    n = last_t.size
    kn = 0
    un = 0
    cell_x = region[0] / n_leaf_side
    cell_y = region[1] / n_leaf_side
    out = np.empty((n, 2))
    for j in range(n):
        if times[j] > last_t[j]:  # measured since the last call (Eq. 3.7)
            z0 = z[j, 0]
            z1 = z[j, 1]
            v0 = 0.0
            v1 = 0.0
            if last_t[j] >= 0:
                dt = float(max(times[j] - last_t[j], 1))
                v0 = (z0 - last_z[j, 0]) / dt
                v1 = (z1 - last_z[j, 1]) / dt
            est[j, 0] = z0
            est[j, 1] = v0
            est[j, 2] = z1
            est[j, 3] = v1
            last_z[j, 0] = z0
            last_z[j, 1] = z1
            last_t[j] = times[j]
        elif last_t[j] >= 0:  # Eq. 3.2 with Q = q_bar I, reflected at the border
            x = est[j, 0] + est[j, 1]
            vx = est[j, 1]
            y = est[j, 2] + est[j, 3]
            vy = est[j, 3]
            if add_noise:
                x += noise_std * normal[kn, 0]
                vx += noise_std * normal[kn, 1]
                y += noise_std * normal[kn, 2]
                vy += noise_std * normal[kn, 3]
            kn += 1
            x, vx = reflect_scalar(x, vx, region[0])
            y, vy = reflect_scalar(y, vy, region[1])
            est[j, 0] = x
            est[j, 1] = vx
            est[j, 2] = y
            est[j, 3] = vy
        else:  # never measured: a uniform point of a leaf outside every FOV
            leaf = free[pick[un]]
            row = leaf // n_leaf_side
            col = leaf % n_leaf_side
            est[j, 0] = (col + uniform[un, 0]) * cell_x
            est[j, 1] = 0.0
            est[j, 2] = (row + uniform[un, 1]) * cell_y
            est[j, 3] = 0.0
            un += 1
        out[j, 0] = est[j, 0]
        out[j, 1] = est[j, 2]
    return out


@njit
def _point_nodes(
    positions: np.ndarray, leaf_scale: np.ndarray, offsets: np.ndarray, depth: int
) -> np.ndarray:
    """:meth:`QuadTree.nodes_of_points` of ``(B, 2)`` positions: ``(B, ε)`` flat nodes."""
    n = positions.shape[0]
    side = 1 << (depth - 1)
    out = np.empty((n, depth), dtype=np.int64)
    for j in range(n):
        col = min(max(np.int64(positions[j, 0] * leaf_scale[0]), 0), side - 1)
        row = min(max(np.int64(positions[j, 1] * leaf_scale[1]), 0), side - 1)
        for d in range(1, depth + 1):
            shift = depth - d
            out[j, d - 1] = offsets[d] + (row >> shift) * (1 << (d - 1)) + (col >> shift)
    return out


@njit
def _first_max(v: np.ndarray) -> int:
    """``np.argmax`` of an array without NaN: the first maximum."""
    move = 0
    for m in range(1, v.size):
        if v[m] > v[move]:
            move = m
    return move


@njit
def _greedy_kernel(
    nodes: np.ndarray,
    tnode: np.ndarray,
    alpha: float,
    neighbours: np.ndarray,
    node_resolution: np.ndarray,
    moves: np.ndarray,
) -> np.ndarray:
    """Lines 15, 21-28 of Algorithm 6 as :meth:`QuadtreeGreedy._reference_act`: ``b_k`` from
    the targets' nodes ``tnode``, ``v_k`` (Eq. 6.3), the sequential assignment; the moves are
    written into ``moves``, the final ``v_k`` returned."""
    n_nodes = node_resolution.size
    b_k = np.zeros(n_nodes, dtype=np.int64)
    for j in range(tnode.shape[0]):
        for d in range(tnode.shape[1]):
            b_k[tnode[j, d]] += 1
    gain = np.empty(n_nodes)
    for k in range(n_nodes):
        gain[k] = alpha * b_k[k] + (1.0 - alpha) * b_k[k] * node_resolution[k]
    values = gain.copy()
    a_k = np.zeros(n_nodes, dtype=np.int64)
    v = np.empty(neighbours.shape[1])
    for i in range(nodes.size):
        cand = neighbours[nodes[i]]  # temp, in priority order
        for m in range(cand.size):
            v[m] = values[cand[m]] if cand[m] >= 0 else -np.inf
        move = _first_max(v)  # deeper first, then anti-clockwise
        k = cand[move]
        a_k[k] += 1
        values[k] = gain[k] / (1 + a_k[k])
        moves[i] = move
    return values


@njit
def _marginal_kernel(
    nodes: np.ndarray,
    tnode: np.ndarray,
    alpha: float,
    neighbours: np.ndarray,
    node_depth: np.ndarray,
    node_resolution: np.ndarray,
    moves: np.ndarray,
) -> None:
    """:meth:`QuadtreeGreedyMarginal._reference_act`'s loop; the moves written into ``moves``.
    Each candidate's score is summed over the targets in order (as numpy's ``sum(axis=0)``)."""
    n_targets = tnode.shape[0]
    covered = np.zeros(n_targets, dtype=np.bool_)
    best = np.zeros(n_targets)
    n_moves = neighbours.shape[1]
    score = np.empty(n_moves)
    for i in range(nodes.size):
        cand = neighbours[nodes[i]]
        for m in range(n_moves):
            safe = cand[m] if cand[m] >= 0 else 0
            col = node_depth[safe] - 1
            s = node_resolution[safe]
            total = 0.0
            for j in range(n_targets):
                per_target = alpha * (not covered[j]) + (1.0 - alpha) * max(s - best[j], 0.0)
                total += per_target if tnode[j, col] == safe else 0.0
            score[m] = total if cand[m] >= 0 else -np.inf
        move = _first_max(score)
        k = cand[move] if cand[move] >= 0 else 0
        col = node_depth[k] - 1
        s = node_resolution[k]
        for j in range(n_targets):
            if tnode[j, col] == k:
                covered[j] = True
                best[j] = max(best[j], s)
        moves[i] = move


@njit
def _decide_kernel(
    marginal: bool,
    estimation: tuple,
    leaf_scale: np.ndarray,
    offsets: np.ndarray,
    nodes: np.ndarray,
    alpha: float,
    neighbours: np.ndarray,
    node_depth: np.ndarray,
    node_resolution: np.ndarray,
    moves: np.ndarray,
) -> np.ndarray:
    """One compiled decision (one call: the dispatch costs as much as a kernel's work):
    :func:`_estimate_kernel` on ``estimation`` (its arguments but the last, in order),
    :func:`_point_nodes`, then :func:`_marginal_kernel` if ``marginal`` (an empty array
    returned) or :func:`_greedy_kernel` (its ``v_k`` returned)."""
    depth = offsets.size - 2
    positions = _estimate_kernel(*estimation, 1 << (depth - 1))
    tnode = _point_nodes(positions, leaf_scale, offsets, depth)
    if marginal:
        _marginal_kernel(nodes, tnode, alpha, neighbours, node_depth, node_resolution, moves)
        return np.empty(0)
    return _greedy_kernel(nodes, tnode, alpha, neighbours, node_resolution, moves)
