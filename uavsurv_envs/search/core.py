"""Batched core of the cooperative search: ``N`` independent episodes stepped in one numpy call.

The :class:`SearchCore` holds the whole world state in arrays with a leading batch axis
(shapes are written as ``(N, ...)``); the PettingZoo env is its batch-of-one view and the vector
environment (:mod:`uavsurv_envs.vector`) a batch of many. There is no Python loop over cells;
the only per-episode loop draws random numbers from each episode's own generator.

One step (thesis Fig. 4.1 and section 3.2.3), for every UAV at once:

0. (chapter 7's missions, off by default) UAVs scheduled to fail at this step, or failing with
   ``uav_failure_prob``, are lost before they move (:func:`~uavsurv_envs.search.stages.losses`);
1. move by its action (:mod:`~uavsurv_envs.search.actions`; a move off the grid or into a cell
   that cannot be entered stays); with ``flight_time`` a step that starts and ends at the
   ground station is parked and recharges, any other step costs one unit of battery (never
   below 0), and a UAV whose battery is empty away from the station is lost here
   (:func:`~uavsurv_envs.search.stages.fly`);
2. take one binary reading of the cell it is in (Eq. 3.4; in an occluded cell with
   ``(occluded_p, occluded_q)``);
3. update its own map by Bayes' rule (Eq. 4.1 in log-odds,
   :mod:`~uavsurv_envs.search.occupancy`) and stamp the cell with the step;
4. communicate: one synchronous hop over the range-limited graph (section 3.2.6) and merge
   (section 4.3) -- :mod:`~uavsurv_envs.search.communication`;
5. declare cells with ``P >= theta_plus`` (Eq. 3.9) and end the episode when a holder (or, with
   ``termination="team"``, the team together) has declared ``n_targets`` cells --
   :mod:`~uavsurv_envs.search.reward`.

What the agents see is built by :mod:`~uavsurv_envs.search.views`.

The arrays are a :class:`~uavsurv_envs.search.state.SearchState` and the config's constants
:class:`~uavsurv_envs.search.state.SearchTables`; steps 0-3 are the functions of
:mod:`~uavsurv_envs.search.stages`. The core orchestrates them and gives their fields as its
attributes (``core.pos`` is ``core.search_state.pos``, ``core.gs_cell`` is
``core.tables.gs_cell``). The compiled step's bookkeeping is one
:class:`~uavsurv_envs.search.compiled.CompiledStep` (``core.compiled_step``).
"""

from __future__ import annotations

from operator import attrgetter
from typing import TYPE_CHECKING, Any

import numpy as np

from uavsurv_envs.search import actions, reward, stages, views
from uavsurv_envs.search.communication import Communication
from uavsurv_envs.search.compiled import CompiledStep, compilable
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.occupancy import prob_from_logodds
from uavsurv_envs.search.state import (
    STATE_FIELDS,
    SearchState,
    SearchTables,
    everyone_alive,
    losses_possible,
)

N_ACTIONS = actions.N_ACTIONS

__all__ = ["N_ACTIONS", "SearchCore", "compilable"]

TABLE_FIELDS = (
    "n_uavs", "n_holders", "rows", "cols", "n_cells", "p", "q", "l_pos", "l_neg", "origin_class",
    "class_l_pos", "class_l_neg", "theta_logodds", "n_active", "gs_cell", "fixed_targets",
    "fixed_start", "enterable", "occluded", "has_obstacles", "target_pool", "move_table",
    "mask_table", "stay_mask", "occ_l_pos", "occ_l_neg", "inv_max_cycles", "n_classes",
    "loss_features", "bi", "ai",
)  # fmt: skip
"""The :class:`SearchTables` attributes the core gives as its own (read only)."""


if TYPE_CHECKING:

    class _Fields(SearchState, SearchTables):
        """As type checkers see the core: it has the fields of its state and its tables."""

else:

    class _Fields:
        """The fields of the state and the tables are the core's properties (below the class)."""


class SearchCore(_Fields):
    """World state and dynamics of ``n_envs`` cooperative-search episodes.

    Args:
        config: the validated configuration.
        n_envs: number of episodes in the batch.

    Attributes:
        search_state: the :class:`~uavsurv_envs.search.state.SearchState` (its fields, with
            the batch axis first, are also attributes of the core: ``pos``, ``targets``,
            ``logodds``, ``stamps``, ``log``, ``known``, ``cnt_pos``, ``cnt_neg``,
            ``team_declared``, ``links``, ``adjacency``, ``detection``, ``obs_llr``, ``t``,
            ``alive``, ``lost_at``, ``battery``, ``terminated``, ``truncated``, ``rngs``,
            ``scheduled``, ``in_flight``).
        tables: the :class:`~uavsurv_envs.search.state.SearchTables` (sizes, sensor constants,
            move tables: ``n_uavs``, ``gs_cell``, ``enterable``, ``occluded``, ... are also
            attributes of the core).
        comm: the :class:`~uavsurv_envs.search.communication.Communication` stage.
        compiled: the compiled step (:mod:`~uavsurv_envs.search.kernels`) is used; it is
            bypassed for a step in which a UAV may be lost (scheduled failures) or with
            ``comm.column_merge`` off.
        compiled_step: its bookkeeping (:class:`~uavsurv_envs.search.compiled.CompiledStep`),
            or None.
    """

    def __init__(self, config: SearchConfig, n_envs: int = 1) -> None:
        self.config = cfg = config
        self.n_envs = n = int(n_envs)
        self.tables = SearchTables(cfg, n)
        self.search_state = SearchState.zeros(self.tables)
        self.comm = Communication(cfg, n)
        self.obs_channels = len(views.channels(cfg))
        self.compiled = cfg.kernel == "numba" and compilable(cfg)
        self.compiled_step = CompiledStep(self.tables, self.comm) if self.compiled else None

    @property
    def _dirty(self) -> np.ndarray:
        """The compiled step's list of changed log-odds (``compiled_step.dirty``; settable, so
        that a test can give it another capacity)."""
        assert self.compiled_step is not None
        return self.compiled_step.dirty

    @_dirty.setter
    def _dirty(self, value: np.ndarray) -> None:
        assert self.compiled_step is not None
        self.compiled_step.dirty = value

    def flat(self, cell: tuple[int, int]) -> int:
        """Flat index ``row * W + col`` of a ``(row, col)`` cell."""
        return self.tables.flat(cell)

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        slots: np.ndarray | list[int],
        rngs: list[np.random.Generator],
        failures: list[dict[int, int]] | None = None,
    ) -> None:
        """Start new episodes in ``slots``; ``rngs[k]`` becomes the generator of ``slots[k]``;
        ``failures[k]`` (optional) maps UAV indices of ``slots[k]`` to the step at which each is
        lost (validated by the caller)."""
        tables, state = self.tables, self.search_state
        slots = np.asarray(slots, dtype=np.int64)
        if self.compiled_step is not None:
            self.compiled_step.update_rng_states(slots, rngs)
            self.compiled_step.forget(slots)  # a new map: recompute it all
        stages.reset(tables, state, slots, rngs, failures)
        self.comm.reset(tables, state, slots)

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every episode by one step (module docstring).

        Args:
            actions: ``(N, A)`` integer actions in ``[0, 5)`` (validated by the caller).

        Returns:
            ``(rewards, terminated, truncated)``, each of shape ``(N,)``.
        """
        tables, state, comm = self.tables, self.search_state, self.comm
        state.t += 1
        compiled = self.compiled_step
        losing = losses_possible(tables, state)
        if compiled is not None and comm.column_merge and not losing:
            return compiled.step(tables, state, comm, actions)
        if compiled is not None:
            compiled.reference_stepped = True
            compiled.forget(slice(None))  # the next compiled step compares whole maps
        # 0. losses at the start of the step (only with a loss feature on)
        if losing:
            stages.losses(tables, state)
            actions = np.where(state.alive, actions, actions.dtype.type(0))
        # 1. move (a lost UAV stays where it was lost), battery
        stages.move(tables, state, actions)
        # 2. read the sensor (Eq. 3.4): one uniform per UAV from each episode's generator
        detect, l_pos, l_neg = stages.sense(tables, state, stages.uniforms(tables, state))
        # 3. own update (Eq. 4.1), stamp, sensor log
        merges_values = comm.rule is None or comm.rule.merges_values
        stages.own_update(tables, state, detect, l_pos, l_neg, merges_values)
        # 4. communicate and merge (section 4.3)
        comm.run(tables, state, detect)
        # 5. declarations (Eq. 3.9), the end of the search (Eq. 3.8), rewards
        return reward.declare(tables, state)

    # ------------------------------------------------------------------ losses
    @property
    def losses_possible(self) -> bool:
        """A UAV may be lost: ``uav_failure_prob``, ``flight_time`` or scheduled failures."""
        return losses_possible(self.tables, self.search_state)

    def alive_holders(self) -> np.ndarray:
        """``(N, H)`` bool: the UAVs not lost, and the ground station (never lost)."""
        return self.search_state.alive_holders()

    # ------------------------------------------------------------------ views
    def action_masks(self, slot: int | None = None) -> np.ndarray:
        """``(N, A, 5)`` int8: which moves stay on the grid and enter enterable cells (stay is
        always available; a lost UAV may only stay); with ``slot``, episode ``slot``'s
        ``(A, 5)`` only."""
        tables, state = self.tables, self.search_state
        masks = tables.mask_table[state.pos if slot is None else state.pos[slot]]
        if everyone_alive(tables, state):
            return masks
        alive = state.alive if slot is None else state.alive[slot]
        return np.where(alive[..., None], masks, tables.stay_mask)

    def probabilities(self) -> np.ndarray:
        """``(N, H, C)`` float64 occupancy probabilities of all holders."""
        return prob_from_logodds(self.search_state.logodds)

    def staleness(self) -> np.ndarray:
        """``(N, H, C)`` float32 normalised age of each cell's information (views.staleness)."""
        state = self.search_state
        return views.staleness(state.t, state.stamps, self.config.max_cycles)

    def observations(self, slots: np.ndarray | list[int] | None = None) -> np.ndarray:
        """``(N, A, 5, L, W)`` float32 observations of every UAV (:func:`views.observations`)."""
        return views.observations(self.tables, self.search_state, slots, self.compiled_step)

    def state_channels(self) -> int:
        return views.state_channels(self.config)

    def state(self, slots: np.ndarray | list[int] | None = None) -> np.ndarray:
        """``(N, S, L, W)`` float32 global view (:func:`views.state`)."""
        return views.state(self.tables, self.search_state, slots)

    def declared_by(self, b: int) -> np.ndarray:
        """``(Ha, C)`` bool cells each active holder of episode ``b`` currently declares."""
        return reward.declared_by(self.tables, self.search_state, b)

    def episode_stats(self, b: int) -> dict[str, Any]:
        """Metrics of episode ``b`` (:func:`reward.episode_stats`)."""
        return reward.episode_stats(self.tables, self.search_state, b)


def _state_field(name: str) -> property:
    def set_field(core: SearchCore, value: Any) -> None:
        setattr(core.search_state, name, value)

    return property(attrgetter(f"search_state.{name}"), set_field, doc=f"``search_state.{name}``")


FORWARDED_STATE_FIELDS = STATE_FIELDS
"""The :class:`SearchState` fields the core gives as its own (read and written)."""

for _name in FORWARDED_STATE_FIELDS:
    setattr(SearchCore, _name, _state_field(_name))
for _name in TABLE_FIELDS:
    setattr(SearchCore, _name, property(attrgetter(f"tables.{_name}"), doc=f"``tables.{_name}``"))
del _name
