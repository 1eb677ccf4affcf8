"""Waypoint following on the 4-neighbour grid (thesis section 3.2.5).

A UAV moves one cell per time step to one of its four neighbours (no diagonals) and observes the
cell it is in after every step, so a path of waypoints is executed as a sequence of single-cell
moves, and every cell entered on the way is observed once.

Conventions (shared by all planners in :mod:`baselines.policies.planners`):

* Cells are ``(row, col)`` tuples, 0-based; actions are those of ``uavsurv/search-v0``
  (:mod:`uavsurv_envs.search.actions`): 0 stay, 1 north (row - 1), 2 south (row + 1), 3 west
  (col - 1), 4 east (col + 1).
* Between two waypoints the UAV follows the shortest 4-neighbour route that first moves along the
  row (east/west, changing the column) and then along the column (north/south, changing the row).
  Every such route has the Manhattan length, so the traversal time of a path is the sum of the
  Manhattan distances between consecutive waypoints.
* A *visit* of a waypoint is the step at the end of which the UAV is in that cell: entering it, or
  staying in it when the UAV is already there (action 0 observes the same cell again). After a
  visit the planner may ask for ``dwell`` further observations, executed as ``dwell`` stay actions.
* With ``absorb_transit=True`` (the default) a waypoint that the UAV enters in transit, on its way
  to an earlier waypoint, counts as visited then and is dropped from the rest of the path: the
  observation of that cell has just been taken, and the observation-count rule (Alg. 3 lines 6-12)
  is applied to it at that moment rather than on a second, later visit.
* With a :class:`~baselines.grid_paths.GridPaths` (``paths=``) on a grid with blocked cells
  (``region_mask``, ``no_fly_cells``) the route between two waypoints is its shortest route on
  the enterable cells (:meth:`GridPaths.route <baselines.grid_paths.GridPaths.route>`; the same
  row-then-column route where that is free), and a waypoint that cannot be reached is dropped.
  Without obstacles the routes are exactly the Manhattan routes above.
* :meth:`WaypointFollower.resume` forgets the leg in progress after the UAV was moved by
  someone else (the battery guard of :mod:`baselines.policies.common`): the next step heads
  for the same waypoint from wherever the UAV is.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from uavsurv_envs.search.actions import (
    EAST,
    NORTH,
    SOUTH,
    STAY,
    WEST,
    Cell,
    action_towards,
    apply_action,
)

from .grid_paths import manhattan_route

if TYPE_CHECKING:
    from .grid_paths import GridPaths

__all__ = [
    "EAST",
    "NORTH",
    "SOUTH",
    "STAY",
    "WEST",
    "Cell",
    "WaypointFollower",
    "action_towards",
    "apply_action",
    "manhattan_route",
    "path_length",
]


def path_length(start: Cell, waypoints: Iterable[Cell]) -> int:
    """Number of moves needed to visit ``waypoints`` in order from ``start`` (Manhattan)."""
    length = 0
    current = start
    for cell in waypoints:
        length += abs(cell[0] - current[0]) + abs(cell[1] - current[1])
        current = cell
    return length


class WaypointFollower:
    """Executes an ordered list of waypoints for one UAV, one action per time step.

    Usage: :meth:`set_path` with the waypoints, then call :meth:`step` with the UAV's current cell
    every time step; it returns the action and, when the step will end in a waypoint, that
    waypoint (the caller records what it needs before the observation, for example the cell's
    occupancy probability, and may then set :attr:`dwell` once it has seen the observation).

    Attributes:
        dwell: number of further stay actions (observations of the current cell) to take before
            moving on; set by the planner after a visit.
        absorb_transit: see the module docstring.

    Args:
        absorb_transit: see the module docstring.
        paths: obstacle-aware routes (:class:`~baselines.grid_paths.GridPaths`), or None for
            the Manhattan routes of an obstacle-free grid.
    """

    def __init__(self, absorb_transit: bool = True, paths: GridPaths | None = None) -> None:
        self.absorb_transit = absorb_transit
        self._paths = None if paths is None or paths.obstacle_free else paths
        self.dwell = 0
        self._waypoints: deque[Cell] = deque()
        self._pending: dict[Cell, int] = {}
        self._route: deque[Cell] = deque()

    def set_path(self, waypoints: Iterable[Cell]) -> None:
        """Replace the path by ``waypoints`` (visited in order) and cancel any dwell."""
        self._waypoints = deque((int(r), int(c)) for r, c in waypoints)
        self._pending = {}
        for cell in self._waypoints:
            self._pending[cell] = self._pending.get(cell, 0) + 1
        self._route = deque()
        self.dwell = 0

    def clear(self) -> None:
        """Forget the path (the UAV then stays where it is)."""
        self.set_path(())

    def resume(self) -> None:
        """Forget the leg in progress and any dwell, keeping the waypoints: the UAV was moved
        off its route (e.g. home to recharge) and heads for its next waypoint from where it is
        at the next :meth:`step`."""
        self._route = deque()
        self.dwell = 0

    def _route_to(self, start: Cell, goal: Cell) -> list[Cell] | None:
        """Cells entered from ``start`` to ``goal``; None if ``goal`` cannot be reached."""
        if self._paths is None:
            return manhattan_route(start, goal)
        return self._paths.route(start, goal)

    @property
    def done(self) -> bool:
        """Whether every waypoint has been visited and every requested observation taken."""
        return self.dwell == 0 and not self._waypoints and not self._route

    @property
    def waypoints(self) -> tuple[Cell, ...]:
        """The waypoints not visited yet, in order."""
        return tuple(self._waypoints)

    def remaining_cells(self, cell: Cell) -> list[Cell]:
        """The cells the UAV will be in after each of its remaining steps from ``cell``."""
        cells = [cell] * self.dwell + list(self._route)
        waypoints = list(self._waypoints)
        current = cell
        if self._route:
            current = self._route[-1]
            waypoints = waypoints[1:]  # the first waypoint ends the current route
        for waypoint in waypoints:
            route = self._route_to(current, waypoint)
            if route is None:  # unreachable: dropped when its turn comes
                continue
            cells.extend(route or [waypoint])
            current = waypoint
        return cells

    @property
    def at_leg_start(self) -> bool:
        """Whether :meth:`prune` may drop a waypoint now: no dwell, no route in progress and a
        waypoint left."""
        return not self.dwell and not self._route and bool(self._waypoints)

    def prune(self, drop: Callable[[Cell], bool]) -> int:
        """Drop waypoints from the front of the path while ``drop(waypoint)`` is true.

        Only at the start of a leg (no dwell, no route in progress): the waypoint being
        approached is kept. Returns the number of waypoints dropped.
        """
        dropped = 0
        if self.dwell or self._route:
            return dropped
        while self._waypoints and drop(self._waypoints[0]):
            self._consume(self._waypoints[0])
            dropped += 1
        return dropped

    def _consume(self, cell: Cell) -> None:
        self._waypoints.remove(cell)
        self._pending[cell] -= 1
        if not self._pending[cell]:
            del self._pending[cell]

    def step(self, cell: Cell) -> tuple[int, Cell | None]:
        """The action for this time step from ``cell`` and the waypoint visited by it (or None).

        With no path left (and no dwell) the UAV stays; a waypoint that cannot be reached from
        ``cell`` (blocked cells, see ``paths``) is dropped without a visit.
        """
        if self.dwell > 0:
            self.dwell -= 1
            return STAY, None
        while not self._route:
            if not self._waypoints:
                return STAY, None
            target = self._waypoints[0]
            if target == cell:
                self._consume(target)
                return STAY, target
            route = self._route_to(cell, target)
            if route is None:
                self._consume(target)
                continue
            self._route = deque(route)
        nxt = self._route.popleft()
        action = action_towards(cell, nxt)
        if not self._route:  # nxt is the target waypoint
            self._consume(nxt)
            return action, nxt
        if self.absorb_transit and nxt in self._pending:
            self._consume(nxt)
            return action, nxt
        return action, None
