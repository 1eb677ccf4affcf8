"""Property tests (hypothesis) of the search maps over random settings and action sequences."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import lockstep
from uavsurv_envs import search_v0

sensor = st.tuples(st.floats(0.51, 1.0), st.floats(0.0, 0.49))
common = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def scenario(draw, merges=("none", "bu", "avg", "wiog", "sdm")):
    rows, cols = draw(st.integers(1, 5)), draw(st.integers(1, 5))
    a = draw(st.integers(1, 4))
    return dict(
        grid_shape=(rows, cols),
        n_uavs=a,
        n_targets=draw(st.integers(0, min(2, rows * cols))),
        sensors=draw(st.lists(sensor, min_size=a, max_size=a)),
        merge=draw(st.sampled_from(merges)),
        comm_range=draw(st.sampled_from([0, 1, 1.5, 3, math.inf])),
        comm_topology=draw(st.sampled_from(["uav", "ground_station", "both"])),
        relay=draw(st.sampled_from(["none", "connected"])),
        packet_loss=draw(st.sampled_from([0.0, 0.3])),
        theta_plus=0.999999,
        max_cycles=60,
    )


def run(kw, seed, check):
    env = search_v0.parallel_env(**kw)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    holders = [*env.possible_agents, "ground_station"]
    before = {h: env.belief(h) for h in holders}
    while env.agents:
        *_, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
        after = {h: env.belief(h) for h in holders}
        check(env, before, after, infos)
        before = after


@common
@given(kw=scenario(), seed=st.integers(0, 10_000))
def test_probabilities_stay_in_unit_interval(kw, seed):
    def check(env, before, after, infos):
        for m in after.values():
            assert np.all(np.isfinite(m)) and np.all((m >= 0.0) & (m <= 1.0))

    run(kw, seed, check)


@common
@given(kw=scenario(merges=("bu", "sdm", "avg", "wiog")), seed=st.integers(0, 10_000))
def test_unlimited_range_keeps_maps_identical(kw, seed):
    # section 4.3: with unlimited communication the maps are consistent (for AVG and WIOG with
    # every holder merging, merge_receivers="all", and the option avg_unvisited="ignore": under
    # Eq. 4.4 as printed, the default, the observer averages and the others take its value)
    kw.update(comm_range=math.inf, packet_loss=0.0, comm_topology="uav", avg_unvisited="ignore")

    def check(env, before, after, infos):
        ref = after["uav_0"]
        for a in env.possible_agents[1:]:
            assert np.array_equal(after[a], ref)
            assert np.array_equal(env.timestamps(a), env.timestamps("uav_0"))

    run(kw, seed, check)


@common
@given(kw=scenario(), seed=st.integers(0, 10_000))
def test_range_zero_map_changes_only_where_the_uav_has_been(kw, seed):
    kw.update(comm_range=0)
    visited = {}

    def check(env, before, after, infos):
        for a in env.possible_agents:
            cell = tuple(int(x) for x in infos[a]["cell"])
            visited.setdefault(a, set()).add(cell)
            changed = np.argwhere(after[a] != before[a])
            assert {tuple(int(x) for x in c) for c in changed} <= visited[a]

    run(kw, seed, check)


@common
@given(
    kw=scenario(merges=("bu", "avg", "wiog")),
    unvisited=st.sampled_from(["ignore", "literal"]),
    receivers=st.sampled_from(["all", "outdated"]),
    simultaneous=st.sampled_from(["fuse", "lowest_index"]),
    seed=st.integers(0, 10_000),
)
def test_column_merge_equals_dense_merge(kw, unvisited, receivers, simultaneous, seed):
    # The general path merges, over neighbour lists, only the holders for which a cell
    # triggers; the dense merge over all cells (column_merge=False) must give the same whole
    # state, step by step (starting at the ground station: many simultaneous observations).
    kw.update(avg_unvisited=unvisited, merge_receivers=receivers, start="ground_station",
              merge_simultaneous=simultaneous)  # fmt: skip
    fast, dense = search_v0.parallel_env(**kw), search_v0.parallel_env(**kw)
    dense.core.comm.column_merge = False
    lockstep(fast, dense, seed, ("logodds", "stamps", "team_declared", "terminated"))
