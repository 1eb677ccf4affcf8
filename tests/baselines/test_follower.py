"""Waypoint follower (baselines.follower): routes, actions, visits, dwell, transit visits."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from baselines.follower import (
    EAST,
    NORTH,
    SOUTH,
    STAY,
    WEST,
    WaypointFollower,
    action_towards,
    apply_action,
    manhattan_route,
    path_length,
)

GRID = (3, 5)  # non-square: rows != columns


def run(follower: WaypointFollower, cell, steps: int, grid=GRID):
    """Execute ``steps`` actions; return the visited cells and the reported visits."""
    cells, visits = [], []
    for _ in range(steps):
        action, visit = follower.step(cell)
        cell = apply_action(cell, action, grid)
        cells.append(cell)
        if visit is not None:
            assert visit == cell  # a visit is reported for the cell the step ends in
            visits.append(visit)
    return cells, visits


def test_actions_match_the_env_convention():
    assert action_towards((1, 1), (1, 1)) == STAY
    assert action_towards((1, 1), (0, 1)) == NORTH
    assert action_towards((1, 1), (2, 1)) == SOUTH
    assert action_towards((1, 1), (1, 0)) == WEST
    assert action_towards((1, 1), (1, 2)) == EAST
    with pytest.raises(ValueError, match="not a 4-neighbour"):
        action_towards((1, 1), (2, 2))
    assert apply_action((0, 4), EAST, GRID) == (0, 4)  # off-grid: stays
    assert apply_action((2, 0), SOUTH, GRID) == (2, 0)
    assert apply_action((2, 0), NORTH, GRID) == (1, 0)


def test_route_goes_along_the_row_first():
    assert manhattan_route((0, 0), (2, 3)) == [(0, 1), (0, 2), (0, 3), (1, 3), (2, 3)]
    assert manhattan_route((2, 3), (0, 1)) == [(2, 2), (2, 1), (1, 1), (0, 1)]
    assert manhattan_route((1, 1), (1, 1)) == []


@given(
    st.tuples(st.integers(0, 6), st.integers(0, 9)),
    st.tuples(st.integers(0, 6), st.integers(0, 9)),
)
def test_route_is_a_shortest_4_neighbour_walk(a, b):
    route = manhattan_route(a, b)
    assert len(route) == abs(a[0] - b[0]) + abs(a[1] - b[1]) == path_length(a, [b])
    previous = a
    for cell in route:
        action_towards(previous, cell)  # raises unless a 4-neighbour
        previous = cell
    assert previous == b


def test_follower_visits_waypoints_in_order_observing_every_cell():
    follower = WaypointFollower(absorb_transit=False)
    waypoints = [(0, 3), (2, 4), (2, 0)]
    follower.set_path(waypoints)
    cells, visits = run(follower, (0, 0), path_length((0, 0), waypoints))
    assert visits == waypoints
    assert cells[:3] == [(0, 1), (0, 2), (0, 3)]
    assert follower.done
    assert follower.step((2, 0)) == (STAY, None)  # nothing left: hover


def test_waypoint_at_the_current_cell_is_visited_by_staying():
    follower = WaypointFollower()
    follower.set_path([(1, 1), (1, 2)])
    assert follower.step((1, 1)) == (STAY, (1, 1))
    assert follower.step((1, 1)) == (EAST, (1, 2))
    assert follower.done


def test_dwell_adds_stays_before_moving_on():
    follower = WaypointFollower()
    follower.set_path([(0, 1), (0, 2)])
    action, visit = follower.step((0, 0))
    assert (action, visit) == (EAST, (0, 1))
    follower.dwell = 3
    assert not follower.done
    assert [follower.step((0, 1))[0] for _ in range(3)] == [STAY] * 3
    assert follower.step((0, 1)) == (EAST, (0, 2))
    follower.dwell = 1
    assert not follower.done
    follower.step((0, 2))
    assert follower.done


def test_transit_through_a_later_waypoint_counts_as_its_visit():
    follower = WaypointFollower(absorb_transit=True)
    follower.set_path([(0, 3), (0, 1), (2, 2)])
    cells, visits = run(follower, (0, 0), 3 + 3)
    # (0, 1) is entered on the way to (0, 3): visited then, and not approached again.
    assert visits == [(0, 1), (0, 3), (2, 2)]
    assert cells == [(0, 1), (0, 2), (0, 3), (0, 2), (1, 2), (2, 2)]
    assert follower.done
    plain = WaypointFollower(absorb_transit=False)
    plain.set_path([(0, 3), (0, 1), (2, 2)])
    _, visits = run(plain, (0, 0), 3 + 2 + 3)
    assert visits == [(0, 3), (0, 1), (2, 2)]


def test_remaining_cells_and_clear():
    follower = WaypointFollower()
    follower.set_path([(0, 2), (1, 2)])
    assert follower.remaining_cells((0, 0)) == [(0, 1), (0, 2), (1, 2)]
    follower.step((0, 0))
    assert follower.remaining_cells((0, 1)) == [(0, 2), (1, 2)]
    assert follower.waypoints == ((0, 2), (1, 2))
    follower.clear()
    assert follower.done and follower.waypoints == ()


def test_prune_drops_leading_waypoints_only_between_legs():
    follower = WaypointFollower()
    follower.set_path([(0, 1), (0, 2), (0, 3), (1, 3)])
    resolved = {(0, 1), (0, 2), (1, 3)}
    assert follower.prune(resolved.__contains__) == 2
    assert follower.waypoints == ((0, 3), (1, 3))
    follower.step((0, 0))  # on the way to (0, 3): the target is kept
    assert follower.prune(lambda c: True) == 0
    follower.dwell = 1
    assert follower.prune(lambda c: True) == 0
