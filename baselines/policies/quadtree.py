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

Speed: a decision is compiled (numba, :mod:`.quadtree_kernels`, cached on disk; about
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

from uavsurv_envs.multiscale import targets as tgt
from uavsurv_envs.multiscale.quadtree import MOVE_STAY
from uavsurv_envs.validation import check_float

from ..interface import Policy, register_policy
from .quadtree_kernels import _NO_DRAWS, _NO_PICKS, _decide_kernel, _draw_counts

__all__ = [
    "QuadtreeGreedy",
    "QuadtreeGreedyMarginal",
    "StaticRoot",
]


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
        estimation = (
            self.estimates, self._last_z, self._last_t, meas.positions, meas.times, normal,
            self._noise_std, self.q_bar > 0.0, self._region, self._free, pick, uniform,
        )  # fmt: skip
        return _decide_kernel(
            marginal,
            estimation,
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
