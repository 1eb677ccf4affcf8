"""Batched core of the multi-scale observation environment (no PettingZoo here).

:class:`MultiScaleCore` steps ``n_envs`` independent episodes at once; every state array has a
leading batch axis. Each episode (slot) owns one ``np.random.Generator``, made by the caller
from its seed and given to :meth:`~MultiScaleCore.reset`, used for everything random in that
episode in a fixed order per step (:mod:`.draws`), so that slot ``i`` of a batch and a batch of
one (the ParallelEnv) with the same seed and actions follow identical trajectories.

One step, for every slot (section 6.2, Fig. 6.2), each a stage of :mod:`.stages` and
:mod:`.reward` on the :class:`~uavsurv_envs.multiscale.state.MultiScaleState`:

1. each UAV moves to the node given by its action (an unavailable move keeps it in place);
2. targets move (Eq. 3.2) and reflect at the border;
3. UAVs observe the targets inside their FOV (Eq. 3.5, optionally with missed detections),
   the team's resolution of each target is the best observer's (Eq. 3.12, 3.13, 6.2), and each
   observation yields a noisy measurement (Eq. 3.7) that updates the pictures;
4. the team reward ``g_t`` (Eq. 6.4 with OR/max) and the episode sums Υ, Ψ, C (Eq. 3.11, 3.14,
   6.6) are updated.

The draws per step and slot are, in this order: one standard-normal block of ``4 B`` (process
noise) + ``2 A B`` (measurement noise per UAV and target) values, then, if detection errors are
on, one uniform block of ``A B`` (missed detections) + ``4 A`` (false alarms) values.

``config.kernel`` selects the implementation of the step, the sensing and the observations:
``"numba"`` (compiled, :mod:`.kernels` through :class:`.compiled.CompiledStep`) or ``"numpy"``
(the reference: :mod:`.stages`, :mod:`.reward`, :mod:`.features`); both draw the same numbers
and give bit-identical episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from uavsurv_envs._core.validation import check_action_array
from uavsurv_envs.multiscale import features, reward, stages
from uavsurv_envs.multiscale.compiled import CompiledStep
from uavsurv_envs.multiscale.config import MultiScaleConfig
from uavsurv_envs.multiscale.draws import StepDraws
from uavsurv_envs.multiscale.quadtree import N_MOVES
from uavsurv_envs.multiscale.state import MultiScaleState, MultiScaleTables
from uavsurv_envs.multiscale.views import OWN_FEATURES as OWN_FEATURES
from uavsurv_envs.multiscale.views import TARGET_FEATURES as TARGET_FEATURES
from uavsurv_envs.multiscale.views import TEAMMATE_FEATURES as TEAMMATE_FEATURES


def _state_array(name: str, doc: str) -> property:
    """The state's array ``name`` as an attribute of the core."""
    return property(
        lambda self: getattr(self.multiscale_state, name),
        lambda self, value: setattr(self.multiscale_state, name, value),
        doc=doc,
    )


class MultiScaleCore:
    """``n_envs`` episodes of the multi-scale observation problem, stepped together.

    The core holds the :class:`~uavsurv_envs.multiscale.state.MultiScaleTables` (``tables``),
    the :class:`~uavsurv_envs.multiscale.state.MultiScaleState` (``multiscale_state``), the
    generators and
    draw buffers (``draws``) and, with ``kernel="numba"``, the compiled path (``compiled``).

    State arrays (read them, do not write them; the state's arrays, documented there):
        uav_node, targets, t, seen, observed, best_resolution, team_z, team_t, uav_z, uav_t,
        in_range, upsilon, psi, cost, obs_counts.
    """

    def __init__(self, config: MultiScaleConfig, n_envs: int = 1) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        self.config = config
        self.n_envs = int(n_envs)
        self.tables = tables = MultiScaleTables(config, self.n_envs)
        self.tree = tables.tree
        self.n_uavs, self.n_targets = tables.n_uavs, tables.n_targets
        self.obs_dim, self.state_dim = tables.obs_dim, tables.state_dim
        self.multiscale_state = MultiScaleState.zeros(config, self.n_envs)
        self.draws = StepDraws(tables)
        self.compiled = CompiledStep(tables) if config.kernel == "numba" else None

    uav_node = _state_array("uav_node", "``(n_envs, A)`` int64 flat node of each UAV.")
    targets = _state_array("targets", "``(n_envs, B, 4)`` float64 true states (x, ẋ, y, ẏ).")
    t = _state_array("t", "``(n_envs,)`` int64 steps taken in the episode.")
    seen = _state_array("seen", "``(n_envs, A, B)`` bool, O_ij^t (Eq. 3.5).")
    observed = _state_array("observed", "``(n_envs, B)`` bool, the team's OR (Eq. 3.6).")
    best_resolution = _state_array("best_resolution", "``(n_envs, B)`` ŝ_j^t (Eq. 3.13).")
    team_z = _state_array("team_z", "``(n_envs, B, 2)`` the ground station's measurements.")
    team_t = _state_array("team_t", "``(n_envs, B)`` int64 their times (-1: never).")
    uav_z = _state_array("uav_z", "``(n_envs, A, B, 2)`` each UAV's picture.")
    uav_t = _state_array("uav_t", "``(n_envs, A, B)`` int64 its times.")
    in_range = _state_array("in_range", "``(n_envs, A, A)`` bool UAV pairs within range.")
    upsilon = _state_array("upsilon", "``(n_envs,)`` float64 running Υ (Eq. 3.11).")
    psi = _state_array("psi", "``(n_envs,)`` float64 running Ψ (Eq. 3.14).")
    cost = _state_array("cost", "``(n_envs,)`` int64 running C (Eq. 6.5, 6.6).")
    obs_counts = _state_array("obs_counts", "``(n_envs, B, ε)`` int64 (Fig. 6.4).")
    _uav_depth = _state_array("uav_depth", "``(n_envs, A, ε)`` int64 UAV-steps per depth.")
    _best_uav = _state_array("best_uav", "``(n_envs, B)`` int64 each target's best observer.")

    @property
    def rngs(self) -> list[np.random.Generator | None]:
        """Each slot's generator (None before its first reset)."""
        return self.draws.rngs

    def draw_ahead(self, steps: int) -> None:
        """Let each slot draw the step noise of ``steps`` steps in one generator call
        (:meth:`.draws.StepDraws.draw_ahead`: the same episodes; only for generators that are
        discarded at the end of their episode)."""
        self.draws.draw_ahead(steps)

    # -- episode control ------------------------------------------------------------------------

    def reset(self, slots: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Start new episodes in ``slots``; ``rngs[k]`` becomes the generator of ``slots[k]``
        (as :meth:`uavsurv_envs.search.core.SearchCore.reset`)."""
        slots_arr = np.asarray(slots, dtype=np.int64).reshape(-1)
        if slots_arr.size and (slots_arr.min() < 0 or slots_arr.max() >= self.n_envs):
            raise ValueError(f"slots must be indices in [0, {self.n_envs - 1}], got {slots!r}")
        a, b = self.n_uavs, self.n_targets
        n_start = 3 * b + (2 * a if self.config.start == "random_leaves" else 0)
        uni_start, normal, uni_sense = self.draws.start(slots_arr, rngs, n_start, 2 * a * b)
        s = slots_arr
        tables, state, compiled = self.tables, self.multiscale_state, self.compiled
        stages.start(tables, state, s, uni_start)
        if compiled is not None:
            compiled.sense(state, s, normal, uni_sense)
        else:
            stages.sense(tables, state, s, normal.reshape(-1, a, b, 2), uni_sense)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every slot by one step.

        Slots whose episode has ended (``t >= max_cycles``) keep running and accumulating; the
        caller resets them.

        Args:
            actions: ``(n_envs, A)`` integer moves in ``[0, 14)`` (see :mod:`.quadtree`).

        Returns:
            ``(rewards, terminated, truncated)``, each ``(n_envs,)``: the team reward ``g_t``
            (float64), always-False termination and truncation at ``max_cycles``.

        Raises:
            ValueError: wrong shape or a move outside ``[0, 14)``.
        """
        actions = check_action_array(actions, (self.n_envs, self.n_uavs), N_MOVES)
        if None in self.rngs:
            raise RuntimeError("reset() must be called before step()")
        return self._advance(actions)

    def _advance(
        self, actions: np.ndarray, obs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step` without argument checks (for callers that validated the actions); with
        ``obs`` (``(n_envs, A, obs_dim)`` float32) also writes :meth:`observations` into it."""
        tables, state, draws, compiled = (
            self.tables,
            self.multiscale_state,
            self.draws,
            self.compiled,
        )
        n, a, b = self.n_envs, self.n_uavs, self.n_targets
        draws.step()
        if compiled is not None:
            rewards = compiled.advance(state, actions, draws.normal, draws.uniform, obs)
        else:
            stages.move_uavs(tables, state, actions)
            stages.move_targets(tables, state, draws.normal[:, : 4 * b].reshape(n, b, 4))
            state.t += 1
            normal = draws.normal[:, 4 * b :].reshape(n, a, b, 2)
            stages.sense(tables, state, slice(None), normal, draws.uniform)
            rewards = reward.score(tables, state)
            if obs is not None:
                obs[...] = self.observations()
        return rewards, np.zeros(n, dtype=bool), state.t >= self.config.max_cycles

    # -- views ----------------------------------------------------------------------------------

    def action_masks(self, slot: int | None = None) -> np.ndarray:
        """``(n_envs, A, 14)`` int8, 1 where a move is available (:attr:`QuadTree.masks`);
        with ``slot``, episode ``slot``'s ``(A, 14)`` only."""
        return self.tree.masks[self.uav_node if slot is None else self.uav_node[slot]]

    def picture_features(self) -> np.ndarray:
        """``(n_envs, A, B, 4)`` float32 per UAV and target: known, x/width, y/height, age/E
        (:func:`.features.picture_features`)."""
        return features.picture_features(self.tables, self.multiscale_state)

    def observations(self, slots: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """``(n_envs, A, obs_dim)`` float32 in [0, 1] (layout in :mod:`.views`); with
        ``slots``, of those episodes only."""
        if slots is not None:
            return self.observations()[np.asarray(slots, dtype=np.int64)]
        if self.compiled is not None:
            draws = self.draws
            return self.compiled.observations(self.multiscale_state, draws.normal, draws.uniform)
        return features.observations(self.tables, self.multiscale_state)

    def state(self, slots: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """``(n_envs, state_dim)`` float32 global state (layout in :mod:`.views`); with
        ``slots``, of those episodes only (:func:`.features.global_state`)."""
        if slots is not None:
            return self.state()[np.asarray(slots, dtype=np.int64)]
        return features.global_state(self.tables, self.multiscale_state)

    @property
    def uav_depth_counts(self) -> np.ndarray:
        """``(n_envs, ε)`` int64, UAV-steps spent at each depth in the episode."""
        return self.multiscale_state.uav_depth.sum(axis=1)

    def episode_stats(self, slot: int = 0) -> dict[str, Any]:
        """The episode's objective and statistics so far, for slot ``slot``
        (:func:`.reward.episode_stats`: ``g``, ``upsilon``, ``psi``, ``cost``, ...)."""
        return reward.episode_stats(self.tables, self.multiscale_state, slot)


ObservationCore = MultiScaleCore
"""Alias of :class:`MultiScaleCore`, its name up to uavsurv 0.3.0 (code and pickles use it)."""
