"""The baselines on the missions beyond the thesis (its chapter 7): obstacle-aware paths
(baselines.grid_paths), blocked cells, UAV loss, the battery guard, occluded cells, delays."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from baselines import make_policy
from baselines.follower import WaypointFollower, apply_action, manhattan_route
from baselines.grid_paths import GridPaths
from baselines.planning import route_length, solve_mtsp, solve_tsp
from baselines.policies.common import BATTERY_MARGIN, BatteryGuard
from baselines.policies.entropy import entropy_reduction_table
from uavsurv_envs import search_v0
from uavsurv_envs.search.actions import EAST, SOUTH, STAY, WEST

ALGOS = ["US", "CS", "sweep", "CCT", "CDI", "DDI", "DCI", "DCS", "auction", "random"]
SMALL = {"grid_shape": (6, 6), "n_uavs": 3, "start": "ground_station", "max_cycles": 80}
WALL = [(r, 2) for r in range(4)]  # column 2 blocked but for its last two rows


def parallel_env(**kwargs):
    """The search env with Python-value infos (cells as tuples, neighbours by name, the episode
    statistics in the last infos), which these tests read; the policies' decisions under the
    default array infos are the same (test_policies_decide_alike_under_both_info_formats)."""
    return search_v0.parallel_env(**{"info_format": "python", **kwargs})


def wall_mask(shape=(5, 5), gap=True):
    """Column 2 blocked, with a gap in the last row if ``gap``."""
    mask = np.ones(shape, dtype=bool)
    mask[: shape[0] - 1 if gap else shape[0], 2] = False
    return mask


def run(name, seed=0, options=None, policy_kwargs=None, **env_kwargs):
    """One episode with the checks every step; returns (policy, env, episode stats, cells)."""
    policy = make_policy(name, **(policy_kwargs or {}))
    env = parallel_env(**policy.env_kwargs(env_kwargs))
    obs, infos = env.reset(seed=seed, options=options)
    policy.reset(env, seed=seed)
    visited = []
    while env.agents:
        actions = policy.act(obs, infos)
        assert set(actions) == set(env.agents), (name, actions, env.agents)  # never a lost UAV
        for agent, action in actions.items():
            assert infos[agent]["action_mask"][action] == 1, (name, agent, action)
        obs, _, _, _, infos = env.step(actions)
        visited.extend(info["cell"] for a, info in infos.items() if a in env.agents)
    return policy, env, env.last_episode, visited


# --- GridPaths --------------------------------------------------------------------------------


def test_grid_paths_without_obstacles_are_manhattan_and_the_follower_convention():
    for enterable in (None, np.ones(15, dtype=bool)):
        paths = GridPaths((3, 5), enterable)
        assert paths.obstacle_free
        cells = [(r, c) for r in range(3) for c in range(5)]
        for a, b in itertools.product(cells, cells):
            assert paths.distance(a, b) == abs(a[0] - b[0]) + abs(a[1] - b[1])
            assert paths.route(a, b) == manhattan_route(a, b)
            assert paths.next_step(a, b) == (manhattan_route(a, b) or [a])[0]
        assert np.array_equal(
            paths.matrix(cells, cells),
            [[abs(a[0] - b[0]) + abs(a[1] - b[1]) for b in cells] for a in cells],
        )


def test_grid_paths_around_a_wall_with_a_gap():
    paths = GridPaths((5, 5), wall_mask())
    assert not paths.obstacle_free
    assert paths.distance((0, 0), (0, 4)) == 12  # down to row 4, through the gap, up again
    assert paths.distance((0, 0), (4, 0)) == 4  # the Manhattan route is free
    route = paths.route((0, 0), (0, 4))
    assert len(route) == 12 and (4, 2) in route and route[-1] == (0, 4)
    for a, b in zip([(0, 0), *route], route, strict=False):
        assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 and paths.is_enterable(b)
    assert route[0] == (0, 1)  # column first where that is on a shortest path
    assert paths.next_step((0, 1), (0, 3)) == (1, 1)  # then around the wall
    assert paths.route((0, 0), (3, 0)) == manhattan_route((0, 0), (3, 0))
    assert paths.distances_from((0, 0))[1, 2] == np.inf  # blocked cells are never entered
    matrix = paths.matrix([(0, 0), (0, 4)], [(0, 4), (4, 2)])
    assert np.array_equal(matrix, [[12, 6], [0, 6]])


def test_grid_paths_unreachable_cells():
    paths = GridPaths((5, 5), wall_mask(gap=False))  # the wall splits the grid
    assert not paths.reachable((0, 0), (0, 4))
    assert paths.distance((0, 0), (0, 4)) == np.inf
    assert paths.next_step((0, 0), (0, 4)) is None
    assert paths.route((0, 0), (0, 4)) is None
    assert paths.next_step((0, 0), (0, 2)) is None  # a blocked goal
    reach = paths.reachable_from((0, 0))
    assert reach[:, :2].all() and not reach[:, 2:].any()
    assert paths.route((3, 3), (3, 3)) == [] and paths.next_step((3, 3), (3, 3)) == (3, 3)


def test_grid_paths_are_shared_per_config_and_read_only():
    env = parallel_env(grid_shape=(5, 5), no_fly_cells=WALL)
    a, b = GridPaths.for_config(env.config), GridPaths.for_config(env.config)
    assert a is b and not a.obstacle_free
    with pytest.raises(ValueError):
        a.distances_from((0, 0))[0, 0] = 3.0
    plain = GridPaths.for_config(parallel_env(grid_shape=(5, 5)).config)
    assert plain.obstacle_free


def test_solvers_take_a_distance_function():
    cells = [(0, 4), (4, 4), (2, 0), (4, 0), (0, 1)]
    free = GridPaths((5, 5))
    assert solve_tsp(cells, start=(0, 0), metric=free.matrix) == solve_tsp(
        cells, start=(0, 0), metric="manhattan"
    )
    walled = GridPaths((5, 5), wall_mask())
    tour = solve_tsp(cells, start=(0, 0), end=(0, 0), metric=walled.matrix)
    assert sorted(tour) == sorted(cells)
    assert route_length([(0, 0), (0, 4)], metric=walled.matrix) == 12
    routes = solve_mtsp(cells, 2, depot=(0, 0), metric=walled.matrix)
    assert sorted(c for r in routes for c in r) == sorted(cells)


def test_follower_routes_around_blocked_cells_and_drops_unreachable_waypoints():
    shape = (5, 5)
    paths = GridPaths(shape, wall_mask())
    follower = WaypointFollower(paths=paths)
    follower.set_path([(0, 4), (2, 3)])
    cell, cells = (0, 0), []
    for _ in range(20):
        action, _ = follower.step(cell)
        cell = apply_action(cell, action, shape, paths.enterable.reshape(-1))
        cells.append(cell)
    assert cells[11] == (0, 4) and cells[14] == (2, 3) and follower.done
    assert all(paths.is_enterable(c) for c in cells)
    split = WaypointFollower(paths=GridPaths(shape, wall_mask(gap=False)))
    split.set_path([(0, 4), (1, 0)])  # (0, 4) is on the other side: dropped
    assert split.step((0, 0)) == (SOUTH, (1, 0))
    follower.set_path([(0, 4)])
    follower.step((0, 0))
    follower.resume()  # moved elsewhere by someone else: head for the same waypoint from there
    assert follower.step((4, 0))[0] == EAST


# --- the battery guard ------------------------------------------------------------------------


def test_battery_guard_sends_home_parks_until_full_and_hands_back():
    env = parallel_env(grid_shape=(4, 6), n_uavs=1, flight_time=10, recharge_steps=2)
    env.reset(seed=0)
    guard = BatteryGuard(env)
    assert guard.active and BATTERY_MARGIN == 1

    def info(cell, battery):
        return {"uav_0": {"cell": cell, "battery": battery}}

    assert guard.update(["uav_0"], info((0, 3), 4.5)) == ({}, [])  # 4.5 > 3 + 1
    assert guard.update(["uav_0"], info((0, 3), 4.0)) == ({"uav_0": WEST}, ["uav_0"])
    assert guard.busy and guard.mode("uav_0") == "return"
    assert guard.update(["uav_0"], info((0, 1), 2.0)) == ({"uav_0": WEST}, [])
    assert guard.update(["uav_0"], info((0, 0), 1.0)) == ({"uav_0": STAY}, [])
    assert guard.mode("uav_0") == "charge"
    assert guard.update(["uav_0"], info((0, 0), 6.0)) == ({"uav_0": STAY}, [])
    assert guard.update(["uav_0"], info((0, 0), 10.0)) == ({}, [])  # full: the policy's again
    assert not guard.busy
    assert guard.update(["uav_0"], info((0, 0), 10.0)) == ({}, [])
    assert not BatteryGuard(parallel_env(grid_shape=(4, 6))).active


@pytest.mark.parametrize("name", ALGOS)
def test_no_uav_is_lost_to_an_empty_battery(name):
    # flight_time 2-3 x the grid's diameter (10); fractional charges with recharge_steps = 3
    for seed in range(20):
        kw = {**SMALL, "flight_time": (20, 25, 30)[seed % 3], "recharge_steps": 1 + 2 * (seed % 2)}
        if seed % 4 == 3:
            kw["no_fly_cells"] = WALL
        _, _, episode, _ = run(name, seed=seed, **kw)
        assert episode["lost_uavs"] == {}, (name, seed, kw)


def test_guard_takes_over_and_the_planner_resumes():
    kw = {**SMALL, "n_uavs": 2, "flight_time": 14, "max_cycles": 150}
    _, _, episode, visited = run("CDI", seed=3, **kw)
    assert episode["lost_uavs"] == {}
    assert visited.count((0, 0)) > 4  # home to recharge, repeatedly
    # cells a full battery cannot reach and return from (2 d - 1 >= 14) are never visited
    assert all(r + c <= 7 for r, c in visited)


# --- blocked cells ----------------------------------------------------------------------------

BLOCKED = {
    "no_fly": {"no_fly_cells": WALL},
    "region": {"region_mask": [[not (r >= 3 and c >= 4) for c in range(6)] for r in range(6)]},
}


@pytest.mark.parametrize("name", ALGOS)
@pytest.mark.parametrize("feature", sorted(BLOCKED))
def test_blocked_cells_are_never_entered(name, feature):
    for seed in range(2):
        _, env, episode, visited = run(name, seed=seed, **SMALL, **BLOCKED[feature])
        enterable = env.config.enterable_cells.reshape(env.grid_shape)
        assert all(enterable[cell] for cell in visited)
        assert episode["search_time"] >= 1


def test_planners_plan_on_the_enterable_cells():
    kw = {**SMALL, "no_fly_cells": WALL}
    for name in ("CDI", "DDI", "DCI"):
        policy = make_policy(name)
        env = parallel_env(**policy.env_kwargs(kw))
        env.reset(seed=0)
        policy.reset(env, seed=0)
        cells = [c for route in policy.initial_routes for c in route]
        assert sorted(cells) == sorted(c for c in np.ndindex(6, 6) if c not in WALL)
    policy = make_policy("CCT")
    env = parallel_env(**policy.env_kwargs(kw))
    env.reset(seed=0)
    policy.reset(env, seed=0)
    assert not any(c in WALL for route in policy.routes for c in route)
    assert not policy.candidates[tuple(np.array(WALL).T)].any()


def test_sweep_covers_every_enterable_cell_around_obstacles():
    kw = {**SMALL, "n_uavs": 1, "n_targets": 0, "max_cycles": 120, "no_fly_cells": WALL}
    _, _, _, visited = run("US", seed=0, **kw)
    assert set(visited) == {c for c in np.ndindex(6, 6) if c not in WALL}


# --- UAV loss ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ALGOS)
def test_episodes_finish_with_lost_uavs(name):
    _, _, episode, _ = run(name, seed=1, options={"failures": {"uav_1": 4}}, **SMALL)
    assert episode["lost_uavs"] == {"uav_1": 4}
    for seed in range(3):
        _, _, episode, _ = run(name, seed=seed, uav_failure_prob=0.03, **SMALL)
        assert episode["search_time"] >= 1


def test_centralised_planners_redistribute_a_lost_uav_s_work():
    for name in ("CDI", "DCI"):
        policy = make_policy(name)
        env = parallel_env(**policy.env_kwargs({**SMALL, "n_targets": 0}))
        obs, infos = env.reset(seed=0, options={"failures": {"uav_1": 3}})
        policy.reset(env, seed=0)
        lost_cluster = policy.clusters[1]
        while env.t < 4:
            obs, _, _, _, infos = env.step(policy.act(obs, infos))
        policy.act(obs, infos)  # the policy notices the loss
        clusters = policy.clusters
        assert not clusters[1].any()
        assert (clusters[0] | clusters[2])[lost_cluster].all()
        assert not (clusters[0] & clusters[2]).any()  # each cell goes to one UAV
    # CCT: the next iteration's MTSP is over the UAVs left
    kw = {**SMALL, "max_cycles": 60, "target_cells": [(5, 5)]}
    policy, _, episode, _ = run("CCT", seed=0, options={"failures": {"uav_1": 3}}, **kw)
    assert policy.iterations > 1 and policy.routes[1] == []
    assert episode["lost_uavs"] == {"uav_1": 3}


# --- occluded cells, delays -------------------------------------------------------------------


@pytest.mark.parametrize("name", ALGOS)
def test_occluded_cells_and_delayed_links(name):
    occluded = {"occluded_cells": [(2, 3), (3, 3), (5, 5)]}
    run(name, seed=0, **SMALL, **occluded)
    if name != "DCI":  # DCI needs relay="connected", which has no delay model
        run(name, seed=0, **SMALL, comm_delay=2, comm_range=3.0)


def test_dcs_uses_the_occluded_sensor():
    policy = make_policy("DCS")
    env = parallel_env(**policy.env_kwargs({**SMALL, "occluded_cells": [(1, 1)]}))
    env.reset(seed=0)
    policy.reset(env, seed=0)
    belief = np.full(36, 0.5)
    table = policy._table(belief, 3, 0.9, 0.2)
    assert np.allclose(table[:, 7], entropy_reduction_table([0.5], 3, 0.7, 0.3)[:, 0])
    assert np.allclose(table[:, 0], entropy_reduction_table([0.5], 3, 0.9, 0.2)[:, 0])
    assert table[1, 7] < table[1, 0]  # an occluded reading tells less
