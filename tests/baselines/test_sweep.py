"""Lawnmower sweep with the thesis's initial randomness (baselines.sweep, section 5.4.1)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.follower import action_towards
from baselines.policies.sweep import LawnmowerSweep


def walk(shape, start, seed, steps):
    sweep = LawnmowerSweep(shape, start, np.random.default_rng(seed))
    cells = [sweep.next_cell() for _ in range(steps)]
    return sweep, cells


def test_from_the_ground_station_corner():
    # 3 x 5 (non-square): from (0, 0) the initial leg goes east along row 0 or south along
    # column 0, k < W or k < L cells, then back and the boustrophedon over that axis's lanes.
    seen = set()
    for seed in range(40):
        sweep, cells = walk((3, 5), (0, 0), seed, 40)
        k = sweep.initial_leg_length
        if sweep.axis == 0:  # along the rows
            assert 1 <= k < 5
            assert cells[:k] == [(0, c) for c in range(1, k + 1)]
            assert cells[k : 2 * k] == [(0, c) for c in range(k - 1, -1, -1)]
            assert cells[2 * k] == (1, 0)  # next lane, traversed the other way
            assert cells[2 * k : 2 * k + 5] == [(1, c) for c in range(5)]
        else:  # along the columns
            assert 1 <= k < 3
            assert cells[:k] == [(r, 0) for r in range(1, k + 1)]
            assert cells[k : 2 * k] == [(r, 0) for r in range(k - 1, -1, -1)]
            assert cells[2 * k : 2 * k + 3] == [(r, 1) for r in range(3)]
        seen.add((sweep.axis, k))
    assert {axis for axis, _ in seen} == {0, 1}  # both directions occur
    assert len(seen) > 3  # and several leg lengths


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 7),
    st.integers(1, 7),
    st.integers(0, 48),
    st.integers(0, 2**16),
)
def test_moves_are_legal_and_the_sweep_covers_the_grid_repeatedly(n_rows, n_cols, start, seed):
    shape = (n_rows, n_cols)
    start_cell = (start % n_rows, (start // n_rows) % n_cols)
    n = n_rows * n_cols
    _, cells = walk(shape, start_cell, seed, 6 * n + 2 * (n_rows + n_cols))
    previous = start_cell
    for cell in cells:
        assert 0 <= cell[0] < n_rows and 0 <= cell[1] < n_cols
        action_towards(previous, cell)  # 4-neighbour (or stay on a 1 x 1 grid)
        previous = cell
    if n > 1:
        assert all(a != b for a, b in itertools.pairwise(cells))  # never hovers
    # Every cell within the first three grid sizes of steps, and again in the next three.
    half = len(cells) // 2
    assert len(set(cells[:half])) == n
    assert len(set(cells[half:])) == n


def test_deterministic_given_the_generator():
    assert walk((4, 6), (0, 0), 7, 50)[1] == walk((4, 6), (0, 0), 7, 50)[1]
    assert any(walk((4, 6), (0, 0), 1, 50)[1] != walk((4, 6), (0, 0), s, 50)[1] for s in (2, 3))


def test_degenerate_grids():
    _, cells = walk((1, 1), (0, 0), 0, 3)
    assert cells == [(0, 0)] * 3
    _, cells = walk((1, 4), (0, 0), 0, 12)
    assert set(cells) == {(0, c) for c in range(4)}
    sweep, cells = walk((5, 1), (0, 0), 0, 12)
    assert sweep.axis == 1 and set(cells) == {(r, 0) for r in range(5)}


def _sweep_episode(policy, env, seed, perturb=None):
    """The actions of ``policy`` over one episode (a perturbing ``perturb(rng, actions)`` may
    replace some before they reach the env)."""
    obs, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    while env.agents:
        actions = policy.act(obs, infos)
        out.append(dict(actions))
        if perturb is not None:
            actions = perturb(rng, actions)
        obs, _, _, _, infos = env.step(actions)
    return out


shapes = st.sampled_from([(1, 1), (1, 4), (4, 1), (3, 5), (6, 6)])


@settings(max_examples=40, deadline=None)
@given(shape=shapes, n_uavs=st.integers(1, 4), seed=st.integers(0, 10_000),
       algo=st.sampled_from(["sweep", "US", "CS"]))  # fmt: skip
def test_replayed_moves_equal_the_reference_sweep(shape, n_uavs, seed, algo):
    # act with and without reference=True gives the same moves, and fixed_moves (the shared
    # move tables, _SweepPlan) gives them in advance (windows of any size)
    from baselines import make_policy
    from uavsurv_envs import search_v0

    kw = {"grid_shape": shape, "n_uavs": n_uavs, "max_cycles": 30, "n_targets": 0}
    if algo == "CS":
        kw["comm_range"] = 2.0
    env = search_v0.parallel_env(**make_policy(algo).env_kwargs(kw))
    ref = _sweep_episode(make_policy(algo, reference=True), env, seed)
    assert _sweep_episode(make_policy(algo), env, seed) == ref
    policy = make_policy(algo)
    _, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    actions, cells = [], []
    for start in range(0, 30, 7):
        a, c = policy.fixed_moves(infos if start == 0 else None, start, 7)
        actions.append(a)
        cells.append(c)
    actions = np.concatenate(actions, axis=1)[:, :30]
    agents = env.possible_agents
    assert actions.tolist() == [[step[agent] for step in ref] for agent in agents]
    cols = shape[1]
    env.reset(seed=seed)
    for k, step in enumerate(ref):  # the cells: where each UAV is before each move
        for i in range(len(agents)):
            r, c = env.unwrapped.core.pos[0, i] // cols, env.unwrapped.core.pos[0, i] % cols
            assert cells[k // 7][i, k % 7] == r * cols + c
        env.step(step)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(1, 3))
def test_a_uav_moved_off_its_plan_continues_as_the_reference(seed, n_uavs):
    # a wrapper that sometimes replaces an action: act follows the UAV wherever it is, as the
    # reference does, and once act has made the sweeps there are no fixed moves to replay
    from baselines import make_policy
    from uavsurv_envs import search_v0

    def perturb(rng, actions):
        return {a: int(rng.integers(5)) if rng.random() < 0.1 else v for a, v in actions.items()}

    env = search_v0.parallel_env(grid_shape=(5, 4), n_uavs=n_uavs, max_cycles=60, n_targets=0)
    ref = _sweep_episode(make_policy("sweep", reference=True), env, seed, perturb)
    assert _sweep_episode(make_policy("sweep"), env, seed, perturb) == ref

    def hold_uav_0(rng, actions):  # uav_0 stays at step 3: certainly off its plan
        hold_uav_0.k += 1
        return {**actions, "uav_0": 0} if hold_uav_0.k == 3 else actions

    hold_uav_0.k = 0
    ref = _sweep_episode(make_policy("sweep", reference=True), env, seed, hold_uav_0)
    hold_uav_0.k = 0
    policy = make_policy("sweep")
    assert _sweep_episode(policy, env, seed, hold_uav_0) == ref
    assert "uav_0" in policy._sweeps and "uav_0" not in policy._plans  # act's sweeps only
    assert policy.fixed_moves(None, 0, 4) is None  # no longer fixed


def test_fixed_moves_only_where_the_moves_are_fixed():
    from baselines import make_policy
    from uavsurv_envs import search_v0

    for kw, algo, fixed in [
        ({}, "sweep", True),
        ({"no_fly_cells": [(1, 1)]}, "sweep", False),  # routes around obstacles
        ({"uav_failure_prob": 0.01}, "sweep", False),
        ({}, "DDI", False),
    ]:
        policy = make_policy(algo)
        env = search_v0.parallel_env(**policy.env_kwargs({"grid_shape": (4, 4), "n_uavs": 2, **kw}))
        _, infos = env.reset(seed=0)
        policy.reset(env, seed=0)
        assert (policy.fixed_moves(infos, 0, 5) is not None) == fixed, (kw, algo)
    with pytest.raises(ValueError, match="reference must be True or False"):
        make_policy("sweep", reference="yes")
