"""The sweep baselines: the lawnmower mobility model with the thesis's initial randomness and
the policies ``sweep``, ``US`` (uncoordinated sweep) and ``CS`` (coordinated sweep).

Thesis section 3.2.5 defines the sweep: a UAV traverses a row from one boundary to the other,
steps to the next row and traverses it in the reverse order, and so on until every cell has been
visited. Section 5.4.1 adds initial randomness so that UAVs starting from the same cell do not
follow the same path at the same time: *"Each UAV starts from the ground station in a random
direction (either along the rows or along the columns of the search region) and follows that
direction for a random number of cells (less than L or W). Then the UAVs continue with the
traditional sweep pattern in the opposite direction."*

:class:`LawnmowerSweep` implements that reading exactly as follows (``rng`` is the policy's
generator; draws happen in this order, once per UAV):

1. **Axis.** Uniformly "along the rows" (moving east/west; lanes are rows) or "along the
   columns" (moving north/south; lanes are columns), among the axes longer than one cell.
2. **Initial direction.** Uniformly among the directions along that axis in which the UAV can
   move at all (from the ground station in a corner there is one).
3. **Initial leg.** ``k`` cells, uniform in ``1 .. n_free``, where ``n_free`` (< L or W) is the
   number of cells between the UAV and the boundary in that direction.
4. **Sweep.** The UAV turns round ("the opposite direction") and runs the boustrophedon with lanes
   along the same axis: it traverses its current lane to the boundary, steps one lane across,
   traverses that lane the other way, and so on. The across-lane direction is drawn uniformly
   among the feasible ones (forced from a corner). At the last lane the across direction
   reverses, so the sweep is repeated back and forth until the episode ends.

The cells of the first lane beyond the turning point are therefore first observed on the return
sweep; that is the price of the randomised start, as in the thesis. A single-lane grid (1 x W or
L x 1) is swept back and forth along its lane; a 1 x 1 grid is observed by staying.

Missions (off by default). The UAV flies to the sweep's cells in order, one step at a time
along a shortest path (:meth:`GridPaths.next_step <baselines.grid_paths.GridPaths.next_step>`),
skipping the cells it cannot reach (blocked by ``region_mask`` / ``no_fly_cells``, in another
part of the region, or beyond a full battery's round trip from the ground station). Without
obstacles every sweep cell is a neighbour of the last one, so this is the plain sweep, move for
move. After the battery guard has flown a UAV home to recharge, it heads from the ground station
for the sweep cell it was going to. A lost teammate changes nothing: every UAV sweeps the whole
grid on its own.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs.search.actions import Cell, action_towards

from ..interface import Actions, Infos, Observations, register_policy
from .common import SearchPolicy

__all__ = ["CSPolicy", "LawnmowerSweep", "SweepPolicy", "USPolicy"]


class LawnmowerSweep:
    """Infinite sweep path of one UAV; :meth:`next_cell` gives the cell to enter next.

    The state is explicit (no generator objects), so policies holding sweeps stay picklable.

    Attributes:
        axis: 0 along the rows (lanes are rows), 1 along the columns (lanes are columns).
        initial_dir: +1 or -1, direction of the initial leg along the axis (0 on a 1 x 1 grid).
        initial_leg_length: ``k``, cells of the initial leg.

    Args:
        grid_shape: ``(L, W)``.
        start: the UAV's cell when the sweep starts.
        rng: the policy's generator (used only here, in the constructor).
    """

    def __init__(self, grid_shape: tuple[int, int], start: Cell, rng: np.random.Generator) -> None:
        self.grid_shape = (int(grid_shape[0]), int(grid_shape[1]))
        n_rows, n_cols = self.grid_shape
        self.cell: Cell = (int(start[0]), int(start[1]))
        axes = [axis for axis, extent in ((0, n_cols), (1, n_rows)) if extent > 1]
        # axis 0: along the rows (lanes are rows, moves change the column);
        # axis 1: along the columns (lanes are columns, moves change the row).
        if not axes:
            self.axis = 0
            self.lane_dir = 0
            self.across_dir = 0
            self.initial_dir = 0
            self.initial_leg_length = 0
            self._leg_left = 0
            return
        self.axis = int(axes[int(rng.integers(len(axes)))])
        along, across = self._coords(self.cell)
        n_along, n_across = self._extents()
        directions = [d for d, free in ((1, n_along - 1 - along), (-1, along)) if free > 0]
        direction = directions[int(rng.integers(len(directions)))]
        n_free = n_along - 1 - along if direction == 1 else along
        self.initial_leg_length = int(rng.integers(1, n_free + 1))
        self._leg_left = self.initial_leg_length
        self.initial_dir = direction
        self.lane_dir = -direction
        across_options = [d for d, free in ((1, n_across - 1 - across), (-1, across)) if free > 0]
        self.across_dir = (
            across_options[int(rng.integers(len(across_options)))] if across_options else 0
        )

    def _extents(self) -> tuple[int, int]:
        n_rows, n_cols = self.grid_shape
        return (n_cols, n_rows) if self.axis == 0 else (n_rows, n_cols)

    def _coords(self, cell: Cell) -> tuple[int, int]:
        """(along-lane, across-lane) coordinates of ``cell``."""
        return (cell[1], cell[0]) if self.axis == 0 else (cell[0], cell[1])

    def _cell(self, along: int, across: int) -> Cell:
        return (across, along) if self.axis == 0 else (along, across)

    def next_cell(self) -> Cell:
        """Advance one step and return the cell the UAV enters (its current cell on a 1x1 grid)."""
        if self.lane_dir == 0:
            return self.cell
        along, across = self._coords(self.cell)
        n_along, n_across = self._extents()
        if self._leg_left > 0:
            self._leg_left -= 1
            along += self.initial_dir
        elif 0 <= along + self.lane_dir < n_along:
            along += self.lane_dir
        else:  # end of the lane: step across (reversing at the last lane), then turn round
            if self.across_dir == 0:
                self.lane_dir = -self.lane_dir
                along += self.lane_dir
            else:
                if not 0 <= across + self.across_dir < n_across:
                    self.across_dir = -self.across_dir
                across += self.across_dir
                self.lane_dir = -self.lane_dir
        self.cell = self._cell(along, across)
        return self.cell


class _SweepMoves:
    """The cells and moves of a :class:`LawnmowerSweep` past its initial leg, computed once and
    shared by every sweep in the same state (grid, cell, axis, lane and across directions, no
    leg left: they determine the rest of the path). ``cells[k]`` is where the UAV is after ``k``
    of these moves and ``actions[k]`` its next move (the
    :func:`~uavsurv_envs.search.actions.action_towards` of the next sweep cell); both grow on
    demand."""

    _table: ClassVar[dict[tuple, _SweepMoves]] = {}
    _stored: ClassVar[list[int]] = [0]  # moves held by the table
    _MAX_STORED = 1_000_000  # then the table is cleared (plans keep their own references)

    def __init__(self, sweep: LawnmowerSweep) -> None:
        self._sweep = copy.copy(sweep)  # advanced as the moves grow (its fields are values)
        self.cells: list[Cell] = [sweep.cell]
        self.actions: list[int] = []

    @classmethod
    def of(cls, sweep: LawnmowerSweep) -> _SweepMoves:
        """The shared moves from ``sweep``'s state (its initial leg done)."""
        key = (sweep.grid_shape, sweep.cell, sweep.axis, sweep.lane_dir, sweep.across_dir)
        moves = cls._table.get(key)
        if moves is None:
            moves = cls._table[key] = cls(sweep)
        return moves

    def arrays(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``actions[:n]`` and ``cells[:n]`` (row-major flat) as int64 arrays (at least ``n``
        long)."""
        if len(self.actions) < n:
            self.extend(n - 1)
        arrays = self.__dict__.get("_arrays")
        if arrays is None or len(arrays[0]) < n:
            cols = self._sweep.grid_shape[1]
            m = len(self.actions)
            arrays = self._arrays = (
                np.array(self.actions, dtype=np.int64),
                np.array([r * cols + c for r, c in self.cells[:m]], dtype=np.int64),
            )
        return arrays

    def extend(self, k: int) -> None:
        """Compute the moves up to ``actions[k]`` (in blocks of 64)."""
        sweep, cells, actions = self._sweep, self.cells, self.actions
        n = len(actions)
        while len(actions) <= k + 63:
            nxt = sweep.next_cell()
            actions.append(action_towards(cells[-1], nxt))
            cells.append(nxt)
        self._stored[0] += len(actions) - n
        if self._stored[0] > self._MAX_STORED:
            self._table.clear()
            self._stored[0] = 0


class _SweepPlan:
    """One UAV's sweep as moves (:meth:`SweepPolicy.fixed_moves`): its initial leg, then the
    shared :class:`_SweepMoves`; made from a copy, so the sweep itself does not move."""

    __slots__ = ("cols", "leg_actions", "leg_cells", "moves")

    def __init__(self, sweep: LawnmowerSweep) -> None:
        self.cols = sweep.grid_shape[1]
        walker = copy.copy(sweep)
        self.leg_cells: list[Cell] = [sweep.cell]
        self.leg_actions: list[int] = []
        for _ in range(sweep._leg_left):
            nxt = walker.next_cell()
            self.leg_actions.append(action_towards(self.leg_cells[-1], nxt))
            self.leg_cells.append(nxt)
        self.leg_cells.pop()  # the leg's end is the shared moves' first cell
        self.moves = _SweepMoves.of(walker)

    def window(self, start: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Moves ``start .. start + n - 1`` of the plan and the flat cells they start from."""
        actions = np.empty(n, dtype=np.int64)
        cells = np.empty(n, dtype=np.int64)
        n_leg = len(self.leg_actions)
        m = max(0, min(n_leg - start, n))  # still in the initial leg
        if m:
            actions[:m] = self.leg_actions[start : start + m]
            cells[:m] = [r * self.cols + c for r, c in self.leg_cells[start : start + m]]
        if m < n:
            j = max(0, start - n_leg)
            moves, at = self.moves.arrays(j + n - m)
            actions[m:] = moves[j : j + n - m]
            cells[m:] = at[j : j + n - m]
        return actions, cells


@register_policy("sweep")
class SweepPolicy(SearchPolicy):
    """Lawnmower sweep with the thesis's initial randomness (sections 3.2.5 and 5.4.1).

    Each UAV runs its own :class:`LawnmowerSweep` from the cell it is in at the first step; the
    sweep is repeated back and forth until the episode ends. ``sweep`` works with any merge
    strategy (chapter 4); ``US`` and ``CS`` fix it.
    """

    name = "sweep"

    def __init__(self, reference: bool = False) -> None:
        """Args:
        reference: give no :meth:`fixed_moves`, so that an evaluation steps :meth:`act` every
            step instead of replaying the moves (the replay's reference: the same episodes).
        """
        super().__init__()
        if not isinstance(reference, bool | np.bool_):
            raise ValueError(f"reference must be True or False, got {reference!r}")
        self.reference = bool(reference)

    def _reset(self) -> None:
        self._sweeps: dict[str, LawnmowerSweep] = {}
        self._goals: dict[str, Cell] = {}
        self._plans: dict[str, _SweepPlan] = {}  # fixed_moves's
        self._skip_limit = 2 * self._shape[0] * self._shape[1] + 4  # > one whole sweep
        self._ranged: np.ndarray | None = None
        if self._guard.active:
            self._ranged = self._mission_cells(self._guard.ground_station)

    def _goal(self, agent: str, cell: Cell) -> Cell:
        """The sweep cell the UAV heads for: its current goal until it gets there, then the
        next sweep cell it can reach (itself if none: a 1 x 1 grid, or a walled-in UAV)."""
        goal = self._goals.get(agent)
        sweep = self._sweeps[agent]
        for _ in range(self._skip_limit):
            if goal is not None and goal != cell and self._worth(cell, goal):
                break
            goal = sweep.next_cell()
        else:
            goal = cell
        self._goals[agent] = goal
        return goal

    def _worth(self, cell: Cell, goal: Cell) -> bool:
        if self._paths.obstacle_free and self._ranged is None:
            return True
        if self._ranged is not None and not self._ranged[goal]:
            return False
        return self._paths.reachable(cell, goal)

    def _act(self, agents: list[str], observations: Observations, infos: Infos) -> Actions:
        """The next sweep move of every live UAV."""
        if self._paths.obstacle_free and self._ranged is None:
            return self._open_act(agents, infos)
        actions = {}
        for agent in agents:
            cell = self._cell(infos, agent)
            if agent not in self._sweeps:
                self._sweeps[agent] = LawnmowerSweep(self._shape, cell, self._rng)
            goal = self._goal(agent, cell)
            nxt = self._paths.next_step(cell, goal)
            actions[agent] = action_towards(cell, cell if nxt is None else nxt)
        return actions

    def fixed_moves(
        self, infos: Mapping[str, Mapping[str, Any]] | None, start: int, n: int
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The sweep's moves are fixed in advance on an obstacle-free grid without the battery
        guard and without UAV loss (:meth:`SearchPolicy.fixed_moves`): at ``start = 0`` every
        UAV's :class:`LawnmowerSweep` is made as the first :meth:`act` would make it (the same
        draws, in the UAVs' order; :meth:`act` then steps them), and its moves are read from a
        :class:`_SweepPlan` of a copy. ``None`` otherwise, with ``reference=True``, or if
        :meth:`act` made the sweeps first."""
        cfg = self._config
        if (self.reference or not self._paths.obstacle_free or self._ranged is not None
                or cfg.uav_failure_prob > 0.0 or cfg.flight_time is not None):  # fmt: skip
            return None
        plans = self._plans
        if start == 0 and not plans and not self._sweeps:
            if infos is None or any(agent not in infos for agent in self._agents):
                return None
            for agent in self._agents:  # the sweeps act would make, and their plans
                row, col = infos[agent]["cell"]
                sweep = LawnmowerSweep(self._shape, (int(row), int(col)), self._rng)
                self._sweeps[agent] = sweep
                plans[agent] = _SweepPlan(sweep)
        if len(plans) != len(self._agents):
            return None
        actions = np.empty((len(self._agents), n), dtype=np.int64)
        cells = np.empty((len(self._agents), n), dtype=np.int64)
        for i, agent in enumerate(self._agents):
            actions[i], cells[i] = plans[agent].window(start, n)
        return actions, cells

    def _open_act(
        self, agents: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """:meth:`_act` on an obstacle-free grid without the battery guard's range, inlined
        (every goal is worth it, the step is the Manhattan route's first): the same moves."""
        actions = {}
        sweeps, goals = self._sweeps, self._goals
        for agent in agents:
            row, col = infos[agent]["cell"]
            cell = (int(row), int(col))
            sweep = sweeps.get(agent)
            if sweep is None:
                sweep = sweeps[agent] = LawnmowerSweep(self._shape, cell, self._rng)
            goal = goals.get(agent)
            for _ in range(self._skip_limit):  # as _goal
                if goal is not None and goal != cell:
                    break
                goal = sweep.next_cell()
            else:
                goal = cell
            goals[agent] = goal
            if goal[1] != cell[1]:  # GridPaths.next_step: the column first, then the row
                nxt = (cell[0], cell[1] + (1 if goal[1] > cell[1] else -1))
            elif goal[0] != cell[0]:
                nxt = (cell[0] + (1 if goal[0] > cell[0] else -1), cell[1])
            else:
                nxt = cell
            actions[agent] = action_towards(cell, nxt)
        return actions


@register_policy("US")
class USPolicy(SweepPolicy):
    """Uncoordinated sweep search (section 5.4.1): the sweep without information sharing."""

    name = "US"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "none"}


@register_policy("CS")
class CSPolicy(SweepPolicy):
    """Coordinated sweep search (section 5.4.1): the sweep with belief-update merging."""

    name = "CS"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "bu", "comm_topology": "uav"}
