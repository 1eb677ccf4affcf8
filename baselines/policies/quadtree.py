"""The multi-scale observation env's baselines (``uavsurv/observation-v0``): Algorithm 6.

* ``quadtree-greedy``: Algorithm 6 of the thesis as written (centralized ground station).
* ``quadtree-greedy-marginal``: the same sequential loop, scoring a node by what it adds beyond
  the UAVs assigned before it (our variant; the reproduction measures whether it helps).
* ``static-root``: every UAV stays at the root (needs ``start="root"``).
* ``random`` (:mod:`baselines.policies.random_policy`, also registered as
  ``quadtree-random``): a uniformly random available move; the same policy serves the search
  env.

How Algorithm 6 is read here (the thesis is ambiguous on these points):

* Lines 16-20 (estimation) do not depend on ``i`` once "``O_ij^t == 0``" is read as "no UAV
  observes ``T_j``" (Eq. 3.6), so they run once per step before the loop over UAVs. A target
  observed now is placed at its measurement ``z`` (Eq. 3.7); a target seen before is propagated
  from its last estimate with ``Φ`` and noise ``N(0, Q̄)``, ``Q̄ = q_bar·I₄`` (Eq. 3.2), and
  reflected at the border like the true targets; its velocity is estimated by the finite
  difference of its last two measurements (0 after the first). A target never measured is put
  at a uniformly random point of the leaves outside every UAV's current FOV, redrawn each step
  (it carries no information), with the policy's own generator.
* ``b_k`` counts the estimated positions inside ``F_k`` (by arithmetic on leaf cells and one
  ``np.bincount`` over all depths). ``A_k`` counts the UAVs already assigned to node ``k`` for
  the next step (UAVs ``1 .. i-1``), starting from 0 each step, so it spreads the team.
* ``temp`` (lines 25-26) is ``[w1, w2, w3, w4, w, w1-, ..., w8-, w0]``: the children NW, NE,
  SE, SW, the current node, the eight same-level neighbours anti-clockwise from the east, the
  parent, i.e. deeper first and then anti-clockwise, which is the env's action order. The node
  chosen is the first maximum of ``v`` over the available entries of ``temp``.

Speed: a decision is compiled (numba, :func:`_decide_kernel`, cached on disk; about
5 s to compile once per checkout). The policy draws its random numbers with numpy, the same
calls in the same order as the reference, and passes them in; the kernels do the reference's
arithmetic in its order, without fastmath, so the actions, the estimates and the generator's
state are those of the numpy reference (``reference=True``) bit for bit
(``tests/baselines/test_fast_quadtree.py``). Plain vectorised numpy was not the way: the
reference is already vectorised, and its cost is dozens of small array operations per decision
(``benchmarks/bench_observation_policies.py``: the compiled one is 5-7x faster for
``quadtree-greedy``, 8-10x for ``quadtree-greedy-marginal``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs.multiscale import targets as tgt
from uavsurv_envs.multiscale.quadtree import MOVE_STAY
from uavsurv_envs.validation import check_float

from ..interface import Policy, register_policy

__all__ = [
    "QuadtreeGreedy",
    "QuadtreeGreedyMarginal",
    "StaticRoot",
]

_NO_DRAWS = np.zeros((0, 4))
_NO_PICKS = np.zeros(0, dtype=np.int64)

# -- compiled decisions: the arithmetic of the reference methods, in the same order --------------
# The random numbers are drawn by the policy with numpy (the same calls in the same order as the
# reference) and passed in; the kernels only compute. No fastmath: the results are bit for bit
# those of the numpy reference (tests/baselines/test_fast_quadtree.py).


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
def _reflect(pos: float, vel: float, size: float) -> tuple[float, float]:
    """:func:`uavsurv_envs.multiscale.targets.reflect` of one coordinate (a float ``%`` is
    Python's and numpy's ``remainder``: ``fmod``, then the divisor's sign)."""
    m = pos % (2.0 * size)
    if m > size:
        vel = -vel
    return size - abs(m - size), vel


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
            x, vx = _reflect(x, vx, region[0])
            y, vy = _reflect(y, vy, region[1])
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
    :func:`_estimate_kernel`, :func:`_point_nodes`, then :func:`_marginal_kernel` if
    ``marginal`` (an empty array returned) or :func:`_greedy_kernel` (its ``v_k`` returned)."""
    depth = offsets.size - 2
    positions = _estimate_kernel(
        est, last_z, last_t, z, times, normal, noise_std, add_noise, region, free, pick,
        uniform, 1 << (depth - 1),
    )  # fmt: skip
    tnode = _point_nodes(positions, leaf_scale, offsets, depth)
    if marginal:
        _marginal_kernel(nodes, tnode, alpha, neighbours, node_depth, node_resolution, moves)
        return np.empty(0)
    return _greedy_kernel(nodes, tnode, alpha, neighbours, node_resolution, moves)


class ObservationPolicy(Policy):
    """Common part of the observation-env policies: binds the env in :meth:`reset`."""

    env_name: ClassVar[str] = "observation"
    reads_node_infos_only: ClassVar[bool] = True
    """The decisions read the agents' names of the observations, ``infos[agent]["node"]`` and
    the env's documented accessors only (``config``, ``tree``, ``possible_agents``,
    ``measurements()``), so the runner may step many episodes of them on one batched core
    (:func:`baselines.evaluation.runner.run_observation_batch`)."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Bind ``env`` (already reset) and seed the policy's own generator."""
        self.check_env(env)
        self.env = env
        self.config = env.config
        self.tree = env.tree
        self.agents = list(env.possible_agents)
        self.rng = self.make_rng(seed)

    def _nodes(self, infos: Mapping[str, Mapping[str, Any]]) -> np.ndarray:
        """Flat node of every UAV, from ``infos[agent]["node"]``."""
        return np.array([self.tree.index(*infos[a]["node"]) for a in self.agents], dtype=np.int64)


@register_policy("static-root")
class StaticRoot(ObservationPolicy):
    """Every UAV stays at the root: all targets observed at the lowest resolution."""

    name: ClassVar[str] = "static-root"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"start": "root"}

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Stay (action 4) for every live agent."""
        return dict.fromkeys(observations, MOVE_STAY)


@register_policy("quadtree-greedy")
class QuadtreeGreedy(ObservationPolicy):
    """Algorithm 6 (UAVs movement): sequential greedy assignment on ``v_k`` (Eq. 6.3).

    Args:
        q_bar: ``Q̄ = q_bar·I₄``, the process noise used to propagate unobserved targets
            (1.0 in section 6.3; larger than the env's Q).
        reference: decide with the plain numpy implementation (:meth:`_reference_act`)
            instead of the compiled one (:func:`_decide_kernel`).
            Both take the same decisions bit for bit, with the same draws from the policy's
            generator in the same order.
    """

    name: ClassVar[str] = "quadtree-greedy"
    centralized: ClassVar[bool] = True

    def __init__(self, q_bar: float = 1.0, reference: bool = False) -> None:
        self.q_bar = check_float("q_bar", q_bar, 0.0)
        if not isinstance(reference, bool | np.bool_):
            raise ValueError(f"reference must be True or False, got {reference!r}")
        self.reference = bool(reference)
        self.values: np.ndarray | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Bind the env, seed the generator, forget all target estimates."""
        super().reset(env, seed)
        b = self.config.n_targets
        self.estimates = np.zeros((b, 4))  # (B, 4) x, vx, y, vy as in Eq. 3.1
        self._last_z = np.zeros((b, 2))
        self._last_t = np.full(b, -1, dtype=np.int64)
        self._region = np.asarray(self.config.region_size, dtype=np.float64)
        tree = self.tree
        width, height = tree.region_size
        self._leaf_scale = np.array([tree.n_leaf_side / width, tree.n_leaf_side / height])
        self._free = np.empty(tree.n_leaf_side**2, dtype=np.int64)
        self._moves = np.empty(len(self.agents), dtype=np.int64)
        self._noise_std = math.sqrt(self.q_bar)
        self._index_offsets = tree.offsets.tolist()  # flat index = offsets[d] + row * side[d] + col
        self._index_sides = [2 ** max(d - 1, 0) for d in range(tree.depth + 2)]

    # -- lines 16-20: estimates of every target --------------------------------------------------

    def estimate(self, nodes: np.ndarray) -> np.ndarray:
        """Update and return the ``(B, 2)`` estimated target positions for this step."""
        meas = self.env.measurements()
        est = self.estimates
        new = meas.times > self._last_t  # measured since the last call (Eq. 3.7)
        known = (self._last_t >= 0) & ~new
        if known.any():
            normal = self.rng.standard_normal((int(known.sum()), 4))
            est[known] = tgt.propagate(est[known], normal, self.config.region_size, self.q_bar)
        if new.any():
            z, tz = meas.positions[new], meas.times[new]
            had = self._last_t[new] >= 0
            dt = np.maximum(tz - self._last_t[new], 1)[:, None]
            vel = np.where(had[:, None], (z - self._last_z[new]) / dt, 0.0)
            est[new] = np.stack([z[:, 0], vel[:, 0], z[:, 1], vel[:, 1]], axis=1)
            self._last_z[new] = z
            self._last_t[new] = tz
        unknown = self._last_t < 0
        if unknown.any():
            est[unknown] = self._random_unobserved(nodes, int(unknown.sum()))
        return est[:, ::2].copy()

    def _random_unobserved(self, nodes: np.ndarray, count: int) -> np.ndarray:
        """``count`` states at uniform points outside the UAVs' FOVs (zero velocity)."""
        tree = self.tree
        free = np.flatnonzero(~tree.leaf_coverage(nodes).ravel())
        if free.size == 0:  # the team sees everything: uniform over the region
            free = np.arange(tree.n_leaf_side**2)
        leaf = free[self.rng.integers(free.size, size=count)]
        row, col = np.divmod(leaf, tree.n_leaf_side)
        cell = self._region / tree.n_leaf_side
        u = self.rng.random((count, 2))
        out = np.zeros((count, 4))
        out[:, 0] = (col + u[:, 0]) * cell[0]
        out[:, 2] = (row + u[:, 1]) * cell[1]
        return out

    def target_counts(self, positions: np.ndarray) -> np.ndarray:
        """``b_k`` for every node: estimated positions inside each FOV, ``(K,)`` int64."""
        nodes = self.tree.nodes_of_points(positions[:, 0], positions[:, 1])  # (B, ε)
        return np.bincount(nodes.ravel(), minlength=self.tree.n_nodes)

    # -- lines 15, 21-28 -------------------------------------------------------------------------

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Assign UAVs ``U_1 .. U_A`` in turn to the best of their 14 neighbours (Alg. 6)."""
        if self.reference:
            return self._reference_act(observations, infos)
        self.values = self._decide(infos, marginal=False)
        return self._action_dict(observations)

    # -- the compiled path's steps (same draws, same arithmetic as the reference) ---------------

    def _fast_nodes(self, infos: Mapping[str, Mapping[str, Any]]) -> np.ndarray:
        """:meth:`_nodes` by integer arithmetic on the ``(depth, row, column)`` of the infos."""
        offsets, sides = self._index_offsets, self._index_sides
        flat = []
        for agent in self.agents:
            d, row, col = infos[agent]["node"]
            flat.append(offsets[d] + row * sides[d] + col)
        return np.array(flat, dtype=np.int64)

    def _decide(self, infos: Mapping[str, Mapping[str, Any]], marginal: bool) -> np.ndarray:
        """The compiled decision (:func:`_decide_kernel`), its moves written into ``_moves``.
        The draws are :meth:`estimate`'s, with the same calls in the same order."""
        tree, rng = self.tree, self.rng
        nodes = self._fast_nodes(infos)
        meas = self.env.measurements()
        n_known, n_unknown, n_free = _draw_counts(
            nodes,
            self._last_t,
            meas.times,
            tree.node_depth,
            tree.node_row,
            tree.node_col,
            tree.depth,
            self._free,
        )
        normal = rng.standard_normal((n_known, 4)) if n_known else _NO_DRAWS
        if n_unknown:
            pick = rng.integers(n_free, size=n_unknown)
            uniform = rng.random((n_unknown, 2))
        else:
            pick, uniform = _NO_PICKS, _NO_DRAWS
        return _decide_kernel(
            marginal,
            self.estimates,
            self._last_z,
            self._last_t,
            meas.positions,
            meas.times,
            normal,
            self._noise_std,
            self.q_bar > 0.0,
            self._region,
            self._free,
            pick,
            uniform,
            self._leaf_scale,
            tree.offsets,
            nodes,
            self.config.alpha,
            tree.neighbours,
            tree.node_depth,
            tree.node_resolution,
            self._moves,
        )

    def _action_dict(self, observations: Mapping[str, Any]) -> dict[str, int]:
        """The moves of the live agents (every agent, in this env, but after the end)."""
        actions = dict(zip(self.agents, self._moves.tolist(), strict=True))
        if observations.keys() == actions.keys():
            return actions
        return {agent: actions[agent] for agent in observations}

    def _reference_act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """The plain numpy :meth:`act` (the reference of the compiled path)."""
        tree, alpha = self.tree, self.config.alpha
        nodes = self._nodes(infos)
        b_k = self.target_counts(self.estimate(nodes))
        gain = alpha * b_k + (1.0 - alpha) * b_k * tree.node_resolution  # numerator of Eq. 6.3
        a_k = np.zeros(tree.n_nodes, dtype=np.int64)
        values = gain / (1 + a_k)
        actions = {}
        for i, agent in enumerate(self.agents):
            cand = tree.neighbours[nodes[i]]  # temp, in priority order
            v = np.where(cand >= 0, values[cand], -np.inf)
            move = int(np.argmax(v))  # first maximum: deeper first, then anti-clockwise
            k = cand[move]
            a_k[k] += 1
            values[k] = gain[k] / (1 + a_k[k])
            actions[agent] = move
        self.values = values
        return {agent: actions[agent] for agent in observations}


@register_policy("quadtree-greedy-marginal")
class QuadtreeGreedyMarginal(QuadtreeGreedy):
    """Algorithm 6's loop with marginal scores (our variant).

    UAV ``U_i`` scores a candidate node ``k`` at depth ``d`` by
    ``Σ_{j in F_k} α·[T_j not yet covered] + (1 − α)·max(0, s_d − ŝ_j)``, where coverage and the
    best resolution ``ŝ_j`` come from the UAVs ``U_1 .. U_{i-1}`` already assigned this step (on
    the same estimated positions as Algorithm 6). The sum of the scores is the team's
    predicted ``B·g_t``, so the loop is a greedy maximisation of the predicted reward.
    Ties are broken in the same order as Algorithm 6.
    """

    name: ClassVar[str] = "quadtree-greedy-marginal"

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Assign UAVs in turn to the candidate with the largest marginal gain."""
        if self.reference:
            return self._reference_act(observations, infos)
        self._decide(infos, marginal=True)
        return self._action_dict(observations)

    def _reference_act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """The plain numpy :meth:`act` (the reference of the compiled path)."""
        tree, alpha = self.tree, self.config.alpha
        nodes = self._nodes(infos)
        positions = self.estimate(nodes)
        tnode = tree.nodes_of_points(positions[:, 0], positions[:, 1])  # (B, ε)
        covered = np.zeros(len(positions), dtype=bool)
        best = np.zeros(len(positions))
        actions = {}
        for i, agent in enumerate(self.agents):
            cand = tree.neighbours[nodes[i]]  # (14,)
            ok = cand >= 0
            safe = np.where(ok, cand, 0)
            depth = tree.node_depth[safe]
            member = tnode[:, depth - 1] == safe  # (B, 14)
            s = tree.node_resolution[safe]
            per_target = alpha * ~covered[:, None] + (1.0 - alpha) * np.maximum(
                s - best[:, None], 0
            )
            score = np.where(ok, (member * per_target).sum(axis=0), -np.inf)
            move = int(np.argmax(score))
            covered |= member[:, move]
            best = np.maximum(best, np.where(member[:, move], s[move], 0.0))
            actions[agent] = move
        return {agent: actions[agent] for agent in observations}


# -- episodes and summaries ----------------------------------------------------------------------
